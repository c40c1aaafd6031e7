//! The plain HTTP surface: the static assets, the health check and the OpenAPI document,
//! and the bad requests, each a one-line JSON error.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use eyeforge_serve::{app, ServeOptions};
use serde_json::json;

use crate::support::{assert_err, assert_ok, call, phantom, png, send, shared, workdir};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn static_assets_health_and_openapi() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let r = call(&app, "GET", "/", None).await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.ctype.starts_with("text/html"));
    assert!(String::from_utf8_lossy(&r.body).contains("eyeforge workbench"));
    for f in ["/app.js", "/gl.js", "/style.css"] {
        assert_eq!(
            call(&app, "GET", f, None).await.status,
            StatusCode::OK,
            "{f}"
        );
    }
    assert_eq!(
        call(&app, "GET", "/api/health", None).await.json()["ok"],
        true
    );
    let doc = call(&app, "GET", "/api/openapi.json", None).await.json();
    assert_eq!(doc["openapi"], "3.0.3");
    let paths = doc["paths"].as_object().unwrap();
    for p in [
        "/api/sessions",
        "/api/sessions/upload",
        "/api/sessions/{id}/ws",
        "/api/sessions/{id}/features/{structure}/{index}",
        "/api/sessions/{id}/structures/{name}/contour",
        "/api/sessions/{id}/save",
        "/api/sessions/{id}/surfaces",
        "/api/sessions/{id}/surfaces/{file}",
        "/api/sessions/{id}/mesh",
        "/api/sessions/{id}/mesh/{file}",
        "/api/sessions/{id}/sim",
        "/api/sessions/{id}/sim/command",
    ] {
        assert!(paths.contains_key(p), "{p}");
    }
    let params = call(&app, "GET", "/api/parameters", None).await.json();
    assert!(params
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["key"] == "sigma" && p["unit"] == "px"));
    let eyes = call(&app, "GET", "/api/schematic-eyes", None).await.json();
    assert!(eyes.as_array().unwrap().contains(&json!("navarro")));
    // Unknown API paths and static files: JSON 404, traversal in the URL finds nothing.
    assert_err(
        &call(&app, "GET", "/api/nope", None).await,
        StatusCode::NOT_FOUND,
    );
    for u in [
        "/nope.js",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/../Cargo.toml",
        "/..%2fCargo.toml",
    ] {
        let r = call(&app, "GET", u, None).await;
        assert_eq!(r.status, StatusCode::NOT_FOUND, "{u}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_are_json_errors() {
    let _gate = shared().await;
    let dir = workdir();
    std::fs::write(
        dir.path().join("broken.png"),
        b"\x89PNG\r\n\x1a\nthis is not a png",
    )
    .unwrap();
    std::fs::write(dir.path().join("big.png"), png(300, 300)).unwrap();
    std::fs::write(dir.path().join("ok.png"), png(40, 30)).unwrap();
    let outside = workdir();
    std::fs::write(outside.path().join("secret.png"), png(8, 8)).unwrap();
    std::os::unix::fs::symlink(outside.path(), dir.path().join("escape")).unwrap();
    let opts = ServeOptions {
        max_upload_bytes: 64 * 1024,
        max_pixels: 200 * 200,
        max_sessions: 4,
        allow_any_host: false,
        token: None,
        autosave: true,
    };
    let app = app(dir.path(), opts).unwrap();
    // Malformed JSON, wrong type, unknown field, no content type.
    let r = send(
        &app,
        Request::post("/api/sessions")
            .header("content-type", "application/json")
            .body(Body::from("{not json"))
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::BAD_REQUEST);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "phantom", "seed": "x"})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "file", "path": "ok.png", "extra": 1})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    let r = send(
        &app,
        Request::post("/api/sessions")
            .body(Body::from("{}"))
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::UNSUPPORTED_MEDIA_TYPE);
    // Unknown session on every kind of route.
    for (m, u) in [
        ("GET", "/api/sessions/0123456789abcdef0123456789abcdef"),
        ("GET", "/api/sessions/nope/overlay"),
        ("POST", "/api/sessions/nope/segment"),
        ("GET", "/api/sessions/nope/model.json"),
        ("DELETE", "/api/sessions/nope"),
        ("GET", "/api/sessions/nope/ws"),
    ] {
        let r = call(&app, m, u, None).await;
        if u.ends_with("/ws") {
            // Without upgrade headers axum rejects before the handler; still no success.
            assert!(r.status.is_client_error(), "{u}: {}", r.status);
        } else {
            assert_err(&r, StatusCode::NOT_FOUND);
        }
    }
    // Path traversal in every form, and a symlink escape.
    for p in [
        "../x.png",
        "a/../../x.png",
        "/etc/passwd",
        "%2e%2e%2fx.png",
        "..%2fx.png",
        "escape/secret.png",
        "..\\x.png",
    ] {
        let r = call(
            &app,
            "POST",
            "/api/sessions",
            Some(json!({"source": "file", "path": p})),
        )
        .await;
        let m = assert_err(&r, StatusCode::FORBIDDEN);
        assert!(
            m.contains("working directory") || m.contains("refused"),
            "{p}: {m}"
        );
    }
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "spec", "path": "../spec.toml"})),
    )
    .await;
    assert_err(&r, StatusCode::FORBIDDEN);
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "file", "path": "missing.png"})),
    )
    .await;
    assert_err(&r, StatusCode::NOT_FOUND);
    // An image that does not decode, from the directory and by upload.
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "file", "path": "broken.png"})),
    )
    .await;
    let m = assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(m.contains("broken.png"), "{m}");
    let r = send(
        &app,
        Request::post("/api/sessions/upload?name=x.png")
            .header("content-type", "image/png")
            .body(Body::from("GIF89a-garbage"))
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    // Too many pixels (300 × 300 > 200 × 200) and too many bytes.
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "file", "path": "big.png"})),
    )
    .await;
    assert_err(&r, StatusCode::PAYLOAD_TOO_LARGE);
    let r = send(
        &app,
        Request::post("/api/sessions/upload?name=big.png")
            .header("content-type", "image/png")
            .body(Body::from(vec![0u8; 100 * 1024]))
            .unwrap(),
    )
    .await;
    let m = assert_err(&r, StatusCode::PAYLOAD_TOO_LARGE);
    assert!(m.contains("limit"), "{m}");
    // Bad upload names.
    for n in ["../x.png", "x.exe", ".hidden.png", "a%2fb.png"] {
        let r = send(
            &app,
            Request::post(format!("/api/sessions/upload?name={n}"))
                .header("content-type", "image/png")
                .body(Body::from(png(8, 8)))
                .unwrap(),
        )
        .await;
        assert_err(&r, StatusCode::BAD_REQUEST);
    }
    // A good upload, then bad edits on it.
    let r = send(
        &app,
        Request::post("/api/sessions/upload?name=ok.png")
            .header("content-type", "image/png")
            .body(Body::from(png(40, 30)))
            .unwrap(),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED);
    let id = r.json()["id"].as_str().unwrap().to_string();
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    let r = call(
        &app,
        "PUT",
        &u("/structures/lens"),
        Some(json!({"init": [{"circle": [500, 500, 3]}], "evolve": "grow"})),
    )
    .await;
    let m = assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(m.contains("outside"), "{m}");
    let r = call(
        &app,
        "PUT",
        &u("/structures/lens"),
        Some(json!({"init": [{"circle": [20, 15, 5]}], "evolve": "grow", "params": {"sigma": -1}})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    let r = call(
        &app,
        "PUT",
        &u("/structures/bad%20name"),
        Some(json!({"init": [{"circle": [20, 15, 5]}], "evolve": "grow"})),
    )
    .await;
    assert_err(&r, StatusCode::BAD_REQUEST);
    let r = call(
        &app,
        "POST",
        &u("/features"),
        Some(json!({"structure": "lens", "x": 1, "y": 1})),
    )
    .await;
    assert_err(&r, StatusCode::CONFLICT);
    assert_err(
        &call(&app, "GET", &u("/model.json"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "GET", &u("/surfaces"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "GET", &u("/segmentation"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "POST", &u("/segment"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "POST", &u("/save"), Some(json!({"dir": "s"}))).await,
        StatusCode::CONFLICT,
    );
    let r = call(
        &app,
        "PUT",
        &u("/structures/lens"),
        Some(json!({"init": [{"circle": [20, 15, 5]}], "evolve": "grow"})),
    )
    .await;
    assert_ok(&r);
    assert_err(
        &call(&app, "DELETE", &u("/structures/iris"), None).await,
        StatusCode::NOT_FOUND,
    );
    assert_err(
        &call(&app, "GET", &u("/surfaces?max_edge_mm=abc"), None).await,
        StatusCode::BAD_REQUEST,
    );
    // DNS rebinding and cross-site requests: a foreign Host or Origin is refused.
    let r = send(
        &app,
        Request::get("/api/files")
            .header("host", "evil.example:8765")
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::FORBIDDEN);
    let r = send(
        &app,
        Request::get("/api/files")
            .header("host", "127.0.0.1:8765")
            .header("origin", "http://evil.example")
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::FORBIDDEN);
    let r = send(
        &app,
        Request::get("/api/files")
            .header("host", "localhost:8765")
            .header("origin", "http://localhost:8765")
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    // The server is still fine.
    assert_eq!(
        call(&app, "GET", "/api/health", None).await.status,
        StatusCode::OK
    );
    // Session limit: the least recently used idle session is dropped, never an error.
    for _ in 0..6 {
        let r = send(
            &app,
            Request::post("/api/sessions/upload?name=ok.png")
                .header("content-type", "image/png")
                .body(Body::from(png(40, 30)))
                .unwrap(),
        )
        .await;
        assert_eq!(r.status, StatusCode::CREATED);
    }
    assert_err(
        &call(&app, "GET", &u(""), None).await,
        StatusCode::NOT_FOUND,
    );
}

/// Issue 21 §2's minor probes: every error is the documented JSON, a name too long for the
/// file system is a 400 that does not show where the working directory lies, and scales
/// outside what a slide can have are refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn errors_are_json_and_out_of_range_inputs_are_refused() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let r = call(&app, "DELETE", "/api/files", None).await;
    assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED);
    assert!(
        r.json()["error"]
            .as_str()
            .unwrap()
            .contains("DELETE is not a method of /api/files"),
        "{:?}",
        r.json()
    );
    let req = Request::builder()
        .method("POST")
        .uri("/api/sessions")
        .header("content-type", "application/json")
        .body(Body::from("{\"source\": "))
        .unwrap();
    let r = send(&app, req).await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST);
    assert!(r.ctype.starts_with("application/json"), "{}", r.ctype);
    assert!(r.json()["error"].is_string());

    let id = phantom(&app).await;
    let long = "n".repeat(300);
    let r = call(
        &app,
        "POST",
        &format!("/api/sessions/{id}/save"),
        Some(json!({"dir": long})),
    )
    .await;
    assert_eq!(r.status, StatusCode::BAD_REQUEST, "{:?}", r.json());
    let msg = r.json()["error"].as_str().unwrap().to_string();
    let root = dir.path().canonicalize().unwrap();
    assert!(!msg.contains(&*root.to_string_lossy()), "{msg}");
    for ppm in [1e-300, 1e300, 0.0] {
        let r = call(
            &app,
            "PUT",
            &format!("/api/sessions/{id}/defaults"),
            Some(json!({"params": {}, "px_per_mm": ppm})),
        )
        .await;
        assert!(r.status.is_client_error(), "px_per_mm {ppm}: {}", r.status);
        assert!(
            r.json()["error"].as_str().unwrap().contains("px_per_mm"),
            "{:?}",
            r.json()
        );
    }
}
