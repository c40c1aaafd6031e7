//! Sessions: a schematic eye's, eviction while a page is open, and the autosave that
//! reopens them after a restart or an eviction.

use axum::http::StatusCode;
use eyeforge_serve::{app, ServeOptions};
use serde_json::json;

use crate::support::{
    assert_err, assert_ok, call, create, phantom, segment_and_wait, shared, workdir,
};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn schematic_session_has_a_model_and_no_image() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "schematic", "eye": "navarro"})),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED);
    let id = r.json()["id"].as_str().unwrap().to_string();
    let m = call(
        &app,
        "GET",
        &format!("/api/sessions/{id}/measurements"),
        None,
    )
    .await
    .json();
    let acd = m["measurements"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["quantity"] == "anterior_chamber_depth")
        .unwrap()
        .clone();
    assert!(
        (acd["value_mm"].as_f64().unwrap() - 3.05).abs() < 0.01,
        "{acd}"
    );
    let j = call(&app, "GET", &format!("/api/sessions/{id}/model.json"), None).await;
    let want = serde_json::to_string_pretty(
        &eyeforge_pipeline::build::schematic_model(
            eyeforge_pipeline::model::SchematicEye::Navarro,
            None,
        )
        .unwrap(),
    )
    .unwrap();
    assert!(
        j.body == want.as_bytes(),
        "model.json differs from eyeforge schematic's"
    );
    assert_err(
        &call(&app, "GET", &format!("/api/sessions/{id}/image"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "POST", &format!("/api/sessions/{id}/segment"), None).await,
        StatusCode::CONFLICT,
    );
    let r = call(
        &app,
        "GET",
        &format!("/api/sessions/{id}/report.html"),
        None,
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "schematic", "eye": "nope"})),
    )
    .await;
    assert_err(&r, StatusCode::BAD_REQUEST);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "schematic", "eye": "navarro", "axial_length": 3.0})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "phantom", "px_per_mm": 500.0})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
}

/// A phantom session starts from the spec `eyeforge phantom` writes by default (the rough
/// shapes a person draws: a box around the globe, small circles, strokes), not the oracle;
/// the oracle (the inset true outlines) only when `init` names it, and its origin says so.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_phantom_session_starts_from_the_rough_spec_and_the_oracle_only_by_name() {
    use eyeforge_pipeline::phantom::{generate, spec_with, InitMode};
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let params = eyeforge_pipeline::phantom_gen::PhantomParams {
        seed: 3,
        ..Default::default()
    };
    let ph = generate(&params).unwrap();
    for (body, mode, name) in [
        (
            json!({"source": "phantom", "seed": 3}),
            InitMode::Rough,
            "rough",
        ),
        (
            json!({"source": "phantom", "seed": 3, "init": "rough"}),
            InitMode::Rough,
            "rough",
        ),
        (
            json!({"source": "phantom", "seed": 3, "init": "oracle"}),
            InitMode::Oracle,
            "oracle",
        ),
    ] {
        let v = create(&app, body).await;
        assert_eq!(v["origin"]["init"], name, "{}", v["origin"]);
        let id = v["id"].as_str().unwrap();
        let spec = call(&app, "GET", &format!("/api/sessions/{id}/spec"), None)
            .await
            .json();
        // The spec as `eyeforge phantom --init <mode>` writes it into spec.toml.
        let written = spec_with(&ph, mode).unwrap().to_toml_string();
        let want = serde_json::to_value(
            eyeforge_pipeline::spec::SegmentSpec::from_toml_str(&written).unwrap(),
        )
        .unwrap();
        let got = &spec["segment"]["structure"];
        assert_eq!(
            got.as_array().unwrap().len(),
            want["structure"].as_array().unwrap().len()
        );
        for (g, w) in got
            .as_array()
            .unwrap()
            .iter()
            .zip(want["structure"].as_array().unwrap())
        {
            assert_eq!(g["name"], w["name"]);
            for key in ["init", "evolve", "params", "contains"] {
                assert_eq!(g[key], w[key], "{name}: {} {key}", g["name"]);
            }
        }
        let globe = got
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == "globe_outer")
            .unwrap();
        let first = globe["init"].as_array().map_or(&globe["init"], |a| &a[0]);
        // The rough start is a drawn box; the oracle's, the true outline inset (a polygon).
        let key = if mode == InitMode::Rough {
            "rect"
        } else {
            "polygon"
        };
        assert!(
            first.get(key).is_some(),
            "{name}: globe_outer starts from {first}"
        );
    }
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "phantom", "init": "truth"})),
    )
    .await;
    let m = assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(m.contains("`rough` or `oracle`"), "{m}");
    // An autosave from before `init` existed started from the oracle, and reopens saying so.
    let old: eyeforge_serve::session::Origin = serde_json::from_value(
        json!({"kind": "phantom", "seed": 1, "style": "histology", "px_per_mm": 20.0}),
    )
    .unwrap();
    assert!(matches!(
        old,
        eyeforge_serve::session::Origin::Phantom {
            init: eyeforge_serve::session::PhantomInit::Oracle,
            ..
        }
    ));
}

/// A session whose page is open (its WebSocket connected) is never evicted, however many
/// sessions are created after it; once its page is closed, it may be.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_with_an_open_page_is_never_evicted() {
    let _gate = shared().await;
    use futures_util::StreamExt;
    let dir = workdir();
    let opts = ServeOptions {
        max_sessions: 3,
        ..ServeOptions::default()
    };
    let app = app(dir.path(), opts).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(eyeforge_serve::serve(listener, app.clone()));
    let schematic = || async {
        let r = call(
            &app,
            "POST",
            "/api/sessions",
            Some(json!({"source": "schematic", "eye": "navarro"})),
        )
        .await;
        (r.status, r.json()["id"].as_str().unwrap_or("").to_string())
    };
    let (_, kept) = schematic().await;
    let (mut ws, _) =
        tokio_tungstenite::connect_async(format!("ws://{addr}/api/sessions/{kept}/ws"))
            .await
            .unwrap();
    assert!(ws.next().await.unwrap().unwrap().is_text());
    for _ in 0..10 {
        assert_eq!(schematic().await.0, StatusCode::CREATED);
    }
    let path = format!("/api/sessions/{kept}");
    assert_eq!(call(&app, "GET", &path, None).await.status, StatusCode::OK);
    // Every session held open: a new one is refused (503), none is dropped.
    let mut held = vec![ws];
    for _ in 0..2 {
        let (_, id) = schematic().await;
        let (mut w, _) =
            tokio_tungstenite::connect_async(format!("ws://{addr}/api/sessions/{id}/ws"))
                .await
                .unwrap();
        assert!(w.next().await.unwrap().unwrap().is_text());
        held.push(w);
    }
    let (status, _) = schematic().await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    assert_eq!(call(&app, "GET", &path, None).await.status, StatusCode::OK);
    // Closed, it becomes evictable like any other.
    for mut w in held {
        w.close(None).await.unwrap();
        while w.next().await.is_some() {}
    }
    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    for _ in 0..3 {
        assert_eq!(schematic().await.0, StatusCode::CREATED);
    }
    assert_eq!(
        call(&app, "GET", &path, None).await.status,
        StatusCode::NOT_FOUND
    );
}

/// Sessions are autosaved: after a restart of the server (a new app on the same directory) or
/// an eviction, a session is listed and reopened under its id with its segmentation, feature
/// points and model, without segmenting again; nothing outside `.eyeforge/sessions/` is written.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sessions_are_autosaved_and_reopen_after_a_restart_or_an_eviction() {
    let _gate = shared().await;
    let dir = workdir();
    std::fs::write(dir.path().join("NOTES.txt"), "mine").unwrap();
    let opts = ServeOptions {
        max_sessions: 2,
        ..ServeOptions::default()
    };
    let first = app(dir.path(), opts.clone()).unwrap();
    let id = phantom(&first).await;
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    segment_and_wait(&first, &id).await;
    let seg = call(&first, "GET", &u("/segmentation"), None).await.json();
    let lens = seg["structures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "lens")
        .unwrap();
    let pts = lens["contours"][0]["points"].as_array().unwrap();
    let on = &pts[pts.len() / 3];
    let r = call(
        &first,
        "POST",
        &u("/features"),
        Some(json!({"structure": "lens", "x": on[0], "y": on[1]})),
    )
    .await;
    assert_ok(&r);
    let model = call(&first, "GET", &u("/model.json"), None).await.body;
    let features = call(&first, "GET", &u("/features.json"), None).await.body;

    // A restarted server lists it, not live, and reopens it as it was.
    let second = app(dir.path(), opts.clone()).unwrap();
    let list = call(&second, "GET", "/api/sessions", None).await.json();
    let row = list["sessions"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["id"] == id.as_str())
        .unwrap_or_else(|| panic!("{list}"))
        .clone();
    assert_eq!(row["live"], false, "{row}");
    assert_eq!(row["segmented"], true, "{row}");
    assert_eq!(row["origin"]["kind"], "phantom", "{row}");
    let r = call(
        &second,
        "POST",
        "/api/sessions",
        Some(json!({"source": "autosave", "id": id})),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
    let v = r.json();
    assert_eq!(v["id"], id.as_str());
    assert_eq!(v["segmented"], true, "{v}");
    assert_eq!(v["model"], true, "{v}");
    assert_eq!(v["origin"]["kind"], "phantom", "{v}");
    assert_eq!(
        call(&second, "GET", &u("/features.json"), None).await.body,
        features
    );
    // Bit for bit: the contours' JSON round trip is exact (serde_json's float_roundtrip).
    let again = call(&second, "GET", &u("/model.json"), None).await.body;
    assert!(again == model, "model.json differs after reopening");
    // Asked again while it is in memory, it is answered as it is (200, same id).
    let r = call(
        &second,
        "POST",
        "/api/sessions",
        Some(json!({"source": "autosave", "id": id})),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);

    // Evicted by two newer sessions (the cap is 2), it comes back from its autosave.
    for _ in 0..2 {
        create(&second, json!({"source": "schematic", "eye": "navarro"})).await;
    }
    assert_eq!(
        call(&second, "GET", &u(""), None).await.status,
        StatusCode::NOT_FOUND
    );
    let r = call(
        &second,
        "POST",
        "/api/sessions",
        Some(json!({"source": "autosave", "id": id})),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
    assert!(call(&second, "GET", &u("/model.json"), None).await.body == model);

    // Bad and unknown ids.
    for (bad, status) in [
        ("../../etc", StatusCode::BAD_REQUEST),
        ("0123456789abcdef0123456789abcdef", StatusCode::NOT_FOUND),
    ] {
        let r = call(
            &second,
            "POST",
            "/api/sessions",
            Some(json!({"source": "autosave", "id": bad})),
        )
        .await;
        assert_err(&r, status);
    }
    // The user's own file is untouched and the server wrote only its hidden folder.
    assert_eq!(
        std::fs::read_to_string(dir.path().join("NOTES.txt")).unwrap(),
        "mine"
    );
    let mut top: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    top.sort();
    assert_eq!(top, [".eyeforge", "NOTES.txt"]);

    // Without autosave nothing is written.
    let bare = workdir();
    let off = app(
        bare.path(),
        ServeOptions {
            autosave: false,
            ..ServeOptions::default()
        },
    )
    .unwrap();
    create(&off, json!({"source": "schematic", "eye": "navarro"})).await;
    assert_eq!(std::fs::read_dir(bare.path()).unwrap().count(), 0);
}
