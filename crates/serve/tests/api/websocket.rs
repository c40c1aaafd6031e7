//! The WebSocket stream of a running segmentation.

use std::time::Duration;

use axum::http::StatusCode;
use eyeforge_serve::{app, ServeOptions};
use serde_json::{json, Value};

use crate::support::{assert_err, call, phantom, shared, workdir};

/// The WebSocket streams frames while a segmentation runs, and stops it on request.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn websocket_streams_frames_and_stops() {
    let _gate = shared().await;
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::Message;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(eyeforge_serve::serve(listener, app.clone()));
    let id = phantom(&app).await;
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/api/sessions/{id}/ws"))
        .await
        .unwrap();
    let first: Value =
        serde_json::from_str(ws.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
    assert_eq!(first["type"], "hello");
    assert_eq!(
        call(&app, "POST", &format!("/api/sessions/{id}/segment"), None)
            .await
            .status,
        StatusCode::ACCEPTED
    );
    // A second start while running is a conflict.
    assert_err(
        &call(&app, "POST", &format!("/api/sessions/{id}/segment"), None).await,
        StatusCode::CONFLICT,
    );
    let (mut frames, mut finished, mut done) = (0, 0, None);
    while let Some(Ok(m)) = tokio::time::timeout(Duration::from_secs(120), ws.next())
        .await
        .unwrap()
    {
        let Message::Text(t) = m else { continue };
        let v: Value = serde_json::from_str(t.as_str()).unwrap();
        match v["type"].as_str().unwrap() {
            "frame" => {
                frames += 1;
                assert!(!v["contours"].as_array().unwrap().is_empty());
            }
            "finished" => finished += 1,
            "done" => {
                done = Some(v);
                break;
            }
            "error" => panic!("{v}"),
            _ => {}
        }
    }
    let done = done.unwrap();
    assert_eq!(finished, 5);
    assert_eq!(done["frames"], frames);
    let fps = done["frames_per_second"].as_f64().unwrap();
    eprintln!(
        "segmentation streamed {frames} frames in {:.2} s: {fps:.1} frames/s",
        done["seconds"].as_f64().unwrap()
    );
    // The rate itself is measured by `cargo bench -p eyeforge-serve --bench edit` (no timed
    // assertions in tests); here: frames arrived while it ran, and the count is consistent.
    assert!(frames >= 1 && fps > 0.0);
    assert_eq!(done["model"], true);
    // Again, and stop it at the first frame.
    assert_eq!(
        call(&app, "POST", &format!("/api/sessions/{id}/segment"), None)
            .await
            .status,
        StatusCode::ACCEPTED
    );
    let mut stopped = false;
    while let Some(Ok(m)) = tokio::time::timeout(Duration::from_secs(120), ws.next())
        .await
        .unwrap()
    {
        let Message::Text(t) = m else { continue };
        let v: Value = serde_json::from_str(t.as_str()).unwrap();
        match v["type"].as_str().unwrap() {
            "frame" => ws
                .send(Message::Text(json!({"type": "stop"}).to_string().into()))
                .await
                .unwrap(),
            "stopped" => {
                stopped = true;
                break;
            }
            "done" => panic!("not stopped"),
            _ => {}
        }
    }
    assert!(stopped);
    let s = call(&app, "GET", &format!("/api/sessions/{id}"), None)
        .await
        .json();
    assert_eq!(s["running"], false);
    // The earlier results are kept.
    assert_eq!(s["model"], true);
}
