//! The live simulation over the WebSocket: drags, releases, refused messages, and a hard
//! fast drag of a segmented lens.

use std::time::Duration;

use axum::http::StatusCode;
use eyeforge_serve::{app, ServeOptions};
use serde_json::{json, Value};

use crate::support::{
    assert_err, assert_ok, call, phantom, schematic, segment_and_wait, shared, workdir,
};

fn frame_pos(f: &Value, i: usize) -> [f64; 3] {
    let p = f["positions"].as_array().unwrap();
    [0, 1, 2].map(|k| p[3 * i + k].as_f64().unwrap())
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The live simulation: a dragged vertex goes to its target and its neighbours follow;
/// released, the surface relaxes back toward its rest shape; bad messages are refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn live_simulation_drag_and_release() {
    let _gate = shared().await;
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::Message;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(eyeforge_serve::serve(listener, app.clone()));
    let id = schematic(&app).await;
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    assert_err(
        &call(&app, "GET", &u("/sim"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(
            &app,
            "POST",
            &u("/sim/command"),
            Some(json!({"type": "release"})),
        )
        .await,
        StatusCode::CONFLICT,
    );
    let m = assert_err(
        &call(&app, "POST", &u("/sim"), Some(json!({"vertices": 3}))).await,
        StatusCode::BAD_REQUEST,
    );
    assert!(m.contains("vertices 3"), "{m}");
    let m = assert_err(
        &call(&app, "POST", &u("/sim"), Some(json!({"tissue": "nope"}))).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("lens"), "{m}");
    let r = call(&app, "POST", &u("/sim"), None).await;
    assert_ok(&r);
    let s = r.json();
    assert_eq!(s["info"]["vertices"], 420);
    assert_eq!(s["info"]["triangles"], 836);
    let rest: Vec<f64> = s["rest"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(rest.len(), 3 * 420);
    let restp = |i: usize| [rest[3 * i], rest[3 * i + 1], rest[3 * i + 2]];
    let fixed: Vec<u64> = s["fixed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(!fixed.is_empty());
    // The anterior pole, pulled 0.3 mm forward.
    let pole = (0..420)
        .min_by(|&a, &b| restp(a)[2].total_cmp(&restp(b)[2]))
        .unwrap();
    let r0 = restp(pole);
    let target = [r0[0], r0[1], r0[2] - 0.3];

    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/api/sessions/{id}/ws"))
        .await
        .unwrap();
    let hello: Value =
        serde_json::from_str(ws.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
    assert_eq!(hello["type"], "hello");
    let say = |v: Value| Message::Text(v.to_string().into());
    // Refused messages: one sim_error each, nothing moves.
    for (bad, want) in [
        (
            json!({"type": "drag", "vertex": 99999, "target": target}),
            "out of range",
        ),
        (
            json!({"type": "drag", "vertex": pole, "target": "here"}),
            "target",
        ),
        (
            json!({"type": "drag", "vertex": pole, "target": [0, 0, 1e300]}),
            "at most",
        ),
        (
            json!({"type": "drag", "vertex": fixed[0], "target": restp(fixed[0] as usize)}),
            "equator",
        ),
        (json!({"type": "drag", "target": target}), "vertex"),
    ] {
        ws.send(say(bad.clone())).await.unwrap();
        let v: Value = loop {
            let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
                .await
                .unwrap()
                .unwrap()
                .unwrap();
            let v: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
            if v["type"] != "sim_frame" {
                break v;
            }
        };
        assert_eq!(v["type"], "sim_error", "{bad}: {v}");
        assert_eq!(v["status"], 400);
        let e = v["error"].as_str().unwrap();
        assert!(e.contains(want) && !e.contains('\n'), "{bad}: {e}");
    }
    ws.send(say(json!({"type": "nope"}))).await.unwrap();
    ws.send(say(
        json!({"type": "drag", "vertex": pole, "target": target}),
    ))
    .await
    .unwrap();
    // Held for 300 ms of simulated time.
    let t0 = std::time::Instant::now();
    let (mut frames, mut held_frame) = (0usize, None);
    let mut unknown_reply = false;
    while t0.elapsed() < Duration::from_secs(60) {
        let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        let v: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
        if v["type"] == "error" {
            unknown_reply = true;
            continue;
        }
        assert_eq!(v["type"], "sim_frame", "{v}");
        assert!(v["error"].is_null(), "{v}");
        frames += 1;
        if v["held"] == pole && v["t_ms"].as_f64().unwrap() >= 300.0 {
            held_frame = Some(v);
            break;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    assert!(
        unknown_reply,
        "an unknown message is answered with an error"
    );
    let f = held_frame.expect("frames while holding the vertex");
    eprintln!(
        "live drag: {frames} frames in {wall:.2} s ({:.1} frames/s received), server {:.1} frames/s, {:.2}x real time",
        frames as f64 / wall,
        f["frames_per_second"].as_f64().unwrap(),
        f["real_time_factor"].as_f64().unwrap()
    );
    // The dragged vertex is at its target (positions are streamed to 0.1 µm, as f32).
    assert!(
        dist(frame_pos(&f, pole), target) < 1e-3,
        "{:?}",
        frame_pos(&f, pole)
    );
    // Its neighbours follow; the held equator does not move.
    let disp: Vec<f64> = (0..420).map(|i| dist(frame_pos(&f, i), restp(i))).collect();
    let moved = disp.iter().filter(|d| **d > 0.01).count();
    assert!(moved > 5 && moved < 420, "{moved} vertices moved");
    for &i in &fixed {
        assert!(
            disp[i as usize] < 1e-3,
            "fixed vertex {i} moved {}",
            disp[i as usize]
        );
    }
    let held_max = f["max_displacement_mm"].as_f64().unwrap();
    assert!((held_max - 0.3).abs() < 0.05, "{held_max}");
    // Released: it relaxes back toward the rest shape and the stream pauses at rest.
    ws.send(say(json!({"type": "release"}))).await.unwrap();
    let mut last = None;
    while t0.elapsed() < Duration::from_secs(120) {
        let m = tokio::time::timeout(Duration::from_secs(30), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        let v: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
        if v["type"] != "sim_frame" || !v["held"].is_null() {
            continue;
        }
        if v["resting"] == true {
            last = Some(v);
            break;
        }
    }
    let rested = last.expect("the surface comes to rest after the release");
    let after = dist(frame_pos(&rested, pole), r0);
    assert!(after < 0.25 * 0.3, "the pole is still {after} mm from rest");
    assert!(rested["max_displacement_mm"].as_f64().unwrap() < 0.25 * held_max);
    let st = call(&app, "GET", &u("/sim"), None).await.json();
    assert_eq!(st["state"]["resting"], true);
    assert_eq!(st["state"]["frame"], rested["frame"]);
    // Over HTTP: drag, then reset to the rest shape exactly.
    let r = call(
        &app,
        "POST",
        &u("/sim/command"),
        Some(json!({"type": "drag", "vertex": pole, "target": target})),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    let m = assert_err(
        &call(
            &app,
            "POST",
            &u("/sim/command"),
            Some(json!({"type": "drag", "vertex": pole, "target": [1, 2]})),
        )
        .await,
        StatusCode::BAD_REQUEST,
    );
    assert!(m.contains("target"), "{m}");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        call(
            &app,
            "POST",
            &u("/sim/command"),
            Some(json!({"type": "reset"}))
        )
        .await
        .status,
        StatusCode::OK
    );
    let mut reset = None;
    for _ in 0..100 {
        tokio::time::sleep(Duration::from_millis(50)).await;
        let st = call(&app, "GET", &u("/sim"), None).await.json();
        if st["state"]["t_ms"] == 0.0 {
            reset = Some(st);
            break;
        }
    }
    let st = reset.expect("reset to t = 0");
    assert_eq!(st["state"]["max_displacement_mm"], 0.0);
    assert!(st["state"]["held"].is_null());
    assert_eq!(
        call(&app, "DELETE", &u("/sim"), None).await.status,
        StatusCode::NO_CONTENT
    );
    assert_err(
        &call(&app, "GET", &u("/sim"), None).await,
        StatusCode::CONFLICT,
    );
    ws.send(say(json!({"type": "release"}))).await.unwrap();
    let v: Value = loop {
        let m = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        let v: Value = serde_json::from_str(m.to_text().unwrap()).unwrap();
        if v["type"] != "sim_frame" {
            break v;
        }
    };
    assert_eq!(v["type"], "sim_error");
    assert_eq!(v["status"], 409);
}

/// The live lens of a segmented phantom (not a schematic eye), dragged hard and fast: forty
/// drags of changing vertices, each to a target up to 2.9 mm from rest, every 15 ms, then a
/// release. Every frame is solved (no conjugate-gradient failure, no reset
/// to rest) and the positions stay finite and near the lens.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_segmented_lens_survives_a_hard_fast_drag() {
    let _gate = shared().await;
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::Message;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(eyeforge_serve::serve(listener, app.clone()));
    let id = phantom(&app).await;
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    segment_and_wait(&app, &id).await;
    let r = call(&app, "POST", &u("/sim"), None).await;
    assert_ok(&r);
    let s = r.json();
    let rest: Vec<f64> = s["rest"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let nv = rest.len() / 3;
    let fixed: std::collections::BTreeSet<u64> = s["fixed"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let free: Vec<usize> = (0..nv).filter(|i| !fixed.contains(&(*i as u64))).collect();
    assert!(free.len() > 20, "{} free vertices", free.len());
    let restp = |i: usize| [rest[3 * i], rest[3 * i + 1], rest[3 * i + 2]];
    let span = (0..3)
        .map(|k| {
            let v = (0..nv).map(|i| rest[3 * i + k]);
            v.clone().fold(f64::MIN, f64::max) - v.fold(f64::MAX, f64::min)
        })
        .fold(0.0, f64::max);

    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/api/sessions/{id}/ws"))
        .await
        .unwrap();
    let say = |v: Value| Message::Text(v.to_string().into());
    // Deterministic "random" vertices and directions.
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..40 {
        let v = free[(next() * free.len() as f64) as usize % free.len()];
        let p = restp(v);
        let dir = [next() - 0.5, next() - 0.5, next() - 0.5];
        let n = dir.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-9);
        let reach = 2.9 * next();
        let target = [0, 1, 2].map(|k| p[k] + reach * dir[k] / n);
        ws.send(say(json!({"type": "drag", "vertex": v, "target": target})))
            .await
            .unwrap();
        // Faster than the frames (40 ms): several drags land within one frame.
        tokio::time::sleep(Duration::from_millis(15)).await;
    }
    ws.send(say(json!({"type": "release"}))).await.unwrap();
    // Frames until 300 ms of simulated time after the release, or rest.
    let t0 = std::time::Instant::now();
    let (mut frames, mut released_at) = (0usize, None::<f64>);
    loop {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "{frames} frames in 120 s"
        );
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .expect("a frame within 20 s")
            .unwrap()
            .unwrap();
        let Ok(text) = m.to_text() else { continue };
        let v: Value = serde_json::from_str(text).unwrap();
        match v["type"].as_str() {
            Some("sim_frame") => {}
            Some("sim_error") => panic!("{v}"),
            _ => continue,
        }
        assert!(v["error"].is_null(), "frame {frames}: {v}");
        frames += 1;
        if let Some(pos) = v["positions"].as_array() {
            for (i, x) in pos.iter().enumerate() {
                let x = x.as_f64().unwrap();
                assert!(x.is_finite(), "frame {frames}: position {i} is {x}");
                assert!(
                    (x - rest[i]).abs() < 3.0 + span,
                    "frame {frames}: coordinate {i} at {x}, rest {}",
                    rest[i]
                );
            }
        }
        let t = v["t_ms"].as_f64().unwrap_or(0.0);
        if v["held"].is_null() && released_at.is_none() {
            released_at = Some(t);
        }
        // Released, it relaxes until 300 ms later or until it rests (then no more frames).
        if released_at.is_some_and(|t1| t >= t1 + 300.0 || v["resting"] == true) {
            break;
        }
    }
    eprintln!("segmented lens, hard fast drag: {frames} frames, all solved");
}
