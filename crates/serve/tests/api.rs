//! API tests: every endpoint, the bad inputs, the WebSocket stream, and the round trip
//! session → save → `eyeforge build` (the library's build) → the same model.json.

use std::path::Path;
use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use axum::Router;
use eyeforge_serve::{app, ServeOptions};
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

struct Resp {
    status: StatusCode,
    ctype: String,
    body: Vec<u8>,
}

impl Resp {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
}

async fn send(app: &Router, req: Request<Body>) -> Resp {
    let r = app.clone().oneshot(req).await.unwrap();
    let status = r.status();
    let ctype = r
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    let body = r.into_body().collect().await.unwrap().to_bytes().to_vec();
    Resp {
        status,
        ctype,
        body,
    }
}

async fn call(app: &Router, method: &str, uri: &str, body: Option<Value>) -> Resp {
    let b = Request::builder().method(method).uri(uri);
    let req = match body {
        Some(v) => b
            .header("content-type", "application/json")
            .body(Body::from(v.to_string()))
            .unwrap(),
        // State changes are JSON even when the body is empty (as the front end sends them).
        None if method == "POST" || method == "PUT" => b
            .header("content-type", "application/json")
            .body(Body::empty())
            .unwrap(),
        None => b.body(Body::empty()).unwrap(),
    };
    send(app, req).await
}

/// A 200 reply, or the body that says why not.
fn assert_ok(r: &Resp) {
    assert_eq!(
        r.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
}

/// Every error is JSON with the status in it.
fn assert_err(r: &Resp, status: StatusCode) -> String {
    assert_eq!(r.status, status, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.ctype.starts_with("application/json"), "{}", r.ctype);
    let v = r.json();
    assert_eq!(v["status"], status.as_u16());
    let m = v["error"].as_str().unwrap().to_string();
    assert!(!m.is_empty() && !m.contains('\n'));
    m
}

/// The browser test measures the workbench's speed; it runs alone (write lock) while the other
/// tests of this file share the machine among themselves (read locks).
static GATE: tokio::sync::RwLock<()> = tokio::sync::RwLock::const_new(());

async fn shared() -> tokio::sync::RwLockReadGuard<'static, ()> {
    GATE.read().await
}

fn workdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn png(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, 90])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// A new session from `source` (the body of `POST /api/sessions`); the reply.
async fn create(app: &Router, source: Value) -> Value {
    let r = call(app, "POST", "/api/sessions", Some(source)).await;
    assert_eq!(
        r.status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
    r.json()
}

async fn phantom(app: &Router) -> String {
    let v = create(app, json!({"source": "phantom", "seed": 1})).await;
    assert_eq!(v["structures"].as_array().unwrap().len(), 5);
    v["id"].as_str().unwrap().to_string()
}

/// A session opened from the spec at `path` of the working directory; its id.
async fn open_spec(app: &Router, path: &str) -> String {
    let v = create(app, json!({"source": "spec", "path": path})).await;
    v["id"].as_str().unwrap().to_string()
}

/// Segments session `id` and waits until it is segmented; the session's state then.
async fn segment_until_done(app: &Router, id: &str) -> Value {
    let r = call(app, "POST", &format!("/api/sessions/{id}/segment"), None).await;
    assert_eq!(r.status, StatusCode::ACCEPTED);
    for _ in 0..600 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let s = call(app, "GET", &format!("/api/sessions/{id}"), None)
            .await
            .json();
        if s["running"] == false {
            assert_eq!(s["segmented"], true, "{s}");
            return s;
        }
    }
    panic!("segmentation did not finish");
}

async fn segment_and_wait(app: &Router, id: &str) {
    let s = segment_until_done(app, id).await;
    assert_eq!(s["model"], true, "{s}");
}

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

/// The whole session on a phantom through the API, and `eyeforge build` (the library call
/// the CLI makes) on the saved session gives the same model.json.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn phantom_session_end_to_end_and_build_reproduces_it() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = phantom(&app).await;
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    let r = call(&app, "GET", &u("/image"), None).await;
    assert_eq!(r.ctype, "image/png");
    assert!(r.body.starts_with(b"\x89PNG"));
    let spec = call(&app, "GET", &u("/spec"), None).await.json();
    assert!(spec["toml"]
        .as_str()
        .unwrap()
        .contains("features = \"features.json\""));
    segment_and_wait(&app, &id).await;
    let seg = call(&app, "GET", &u("/segmentation"), None).await.json();
    let lens = seg["structures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "lens")
        .unwrap();
    let pts = lens["contours"][0]["points"].as_array().unwrap();
    let on = &pts[pts.len() / 3];
    let (x, y) = (on[0].as_f64().unwrap(), on[1].as_f64().unwrap());
    // The segmented model meshes; the mesh belongs to that model and goes when it changes.
    let r = call(
        &app,
        "POST",
        &u("/mesh"),
        Some(json!({"size": 1.0, "dim": 2})),
    )
    .await;
    assert_ok(&r);
    assert_eq!(r.json()["report"]["tissues"].as_array().unwrap().len(), 7);
    // A point 2 px off the lens contour snaps; the lens centre (far from it) does not.
    let r = call(
        &app,
        "POST",
        &u("/features"),
        Some(json!({"structure": "lens", "x": x + 2.0, "y": y})),
    )
    .await;
    assert_ok(&r);
    let v = r.json();
    assert_eq!(v["point"]["snapped"], true, "{}", v["point"]);
    let d = v["point"]["distance_px"].as_f64().unwrap();
    assert!(d <= 2.0 + 1e-9, "{d}");
    let pos = &v["point"]["position"];
    assert!(
        (pos[0].as_f64().unwrap() - (x + 2.0)).abs() + (pos[1].as_f64().unwrap() - y).abs() > 0.0
    );
    assert!(v["server_ms"].as_f64().unwrap() > 0.0);
    assert_err(
        &call(&app, "GET", &u("/mesh"), None).await,
        StatusCode::CONFLICT,
    );
    assert!(!v["overlay"]["chains"].as_array().unwrap().is_empty());
    assert!(v["measurements"]["measurements"].as_array().unwrap().len() >= 10);
    let (cxs, cys): (Vec<f64>, Vec<f64>) = pts
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .unzip();
    let cx = cxs.iter().sum::<f64>() / cxs.len() as f64;
    let cy = cys.iter().sum::<f64>() / cys.len() as f64;
    let r = call(
        &app,
        "POST",
        &u("/features"),
        Some(json!({"structure": "lens", "x": cx, "y": cy})),
    )
    .await;
    let v = r.json();
    assert_eq!(v["point"]["snapped"], false, "{}", v["point"]);
    assert_eq!(v["point"]["index"], 1);
    // Move the correction point next to the contour: it snaps now. Then delete it.
    let r = call(
        &app,
        "PUT",
        &u("/features/lens/1"),
        Some(json!({"x": x + 1.0, "y": y + 1.0})),
    )
    .await;
    assert_eq!(r.json()["point"]["snapped"], true);
    let r = call(&app, "DELETE", &u("/features/lens/1"), None).await;
    assert_eq!(r.status, StatusCode::OK);
    assert_eq!(r.json()["overlay"]["manual"].as_array().unwrap().len(), 1);
    assert_err(
        &call(&app, "DELETE", &u("/features/lens/5"), None).await,
        StatusCode::NOT_FOUND,
    );
    assert_err(
        &call(
            &app,
            "POST",
            &u("/features"),
            Some(json!({"structure": "lenz", "x": 1, "y": 1})),
        )
        .await,
        StatusCode::BAD_REQUEST,
    );
    assert_err(
        &call(
            &app,
            "POST",
            &u("/features"),
            Some(json!({"structure": "lens", "x": -50, "y": 1})),
        )
        .await,
        StatusCode::BAD_REQUEST,
    );
    // A lens point far from the lens (the image's corner) is refused at the click, and the
    // model stays: before, it was kept and every model request answered 409 until deleted.
    let m = assert_err(
        &call(
            &app,
            "POST",
            &u("/features"),
            Some(json!({"structure": "lens", "x": 3, "y": 3})),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("not added") && m.contains("lens"), "{m}");
    let ov = call(&app, "GET", &u("/overlay"), None).await.json();
    assert_eq!(ov["overlay"]["manual"].as_array().unwrap().len(), 1);
    assert_eq!(
        call(&app, "GET", &u("/model.json"), None).await.status,
        StatusCode::OK
    );
    // Axis: the automatic one, a manual one, reset.
    let ov = call(&app, "GET", &u("/overlay"), None).await.json()["overlay"].clone();
    let ax = ov["axis"].clone();
    assert_eq!(ax["manual"], false);
    let apex = [
        ax["apex"][0].as_f64().unwrap(),
        ax["apex"][1].as_f64().unwrap(),
    ];
    let pole = [
        ax["pole"][0].as_f64().unwrap() + 1.5,
        ax["pole"][1].as_f64().unwrap(),
    ];
    let r = call(
        &app,
        "PUT",
        &u("/axis"),
        Some(json!({"apex": apex, "pole": pole})),
    )
    .await;
    assert_ok(&r);
    let v = r.json();
    assert_eq!(v["overlay"]["axis"]["manual"], true);
    assert_ne!(v["overlay"]["axis"]["angle_deg"], ax["angle_deg"]);
    let r = call(
        &app,
        "PUT",
        &u("/axis"),
        Some(json!({"apex": apex, "pole": apex})),
    )
    .await;
    assert_err(&r, StatusCode::UNPROCESSABLE_ENTITY);
    let r = call(&app, "DELETE", &u("/axis"), None).await;
    assert_eq!(r.json()["overlay"]["axis"]["angle_deg"], ax["angle_deg"]);
    // Measurements with norms; surfaces in both formats; report.
    let m = call(&app, "GET", &u("/measurements"), None).await.json();
    let al = m["measurements"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["quantity"] == "axial_length")
        .unwrap()
        .clone();
    assert!(
        (al["value_mm"].as_f64().unwrap() - 24.7).abs() < 0.5,
        "{al}"
    );
    assert!(!al["norms"].as_array().unwrap().is_empty());
    let r = call(
        &app,
        "GET",
        &u("/surfaces?format=bin&max_edge_mm=1.0"),
        None,
    )
    .await;
    assert_eq!(&r.body[..4], b"EFS4");
    let n = u32::from_le_bytes(r.body[4..8].try_into().unwrap());
    let j = call(
        &app,
        "GET",
        &u("/surfaces?format=json&max_edge_mm=1.0"),
        None,
    )
    .await
    .json();
    let surfaces = j["surfaces"].as_array().unwrap();
    assert_eq!(surfaces.len() as u32, n);
    assert!(n >= 6);
    let vcount: usize = surfaces
        .iter()
        .map(|s| s["vertices"].as_array().unwrap().len())
        .sum();
    let tcount: usize = surfaces
        .iter()
        .map(|s| s["triangles"].as_array().unwrap().len())
        .sum();
    let name_bytes: usize = surfaces
        .iter()
        .map(|s| s["tissue"].as_str().unwrap().len().div_ceil(4) * 4)
        .sum();
    // Per tissue the index width, 24 bytes of box, 6 per vertex (u16 x, y, z) padded to 4, and
    // 6 per triangle (i16 differences, which fit on these surfaces) padded to 4.
    let data = |s: &Value| {
        let (nv, nt) = (
            s["vertices"].as_array().unwrap().len(),
            s["triangles"].as_array().unwrap().len(),
        );
        4 + 24 + (6 * nv).div_ceil(4) * 4 + (6 * nt).div_ceil(4) * 4
    };
    assert!(vcount > 0 && tcount > 0);
    assert_eq!(
        r.body.len(),
        8 + surfaces.len() * 20 + name_bytes + surfaces.iter().map(data).sum::<usize>()
    );
    // Positions within half a grid step of the JSON's, and the same triangles.
    {
        let s0 = &surfaces[0];
        let o = 8 + 4 + s0["tissue"].as_str().unwrap().len().div_ceil(4) * 4 + 16;
        assert_eq!(
            r.body[o..o + 4],
            2u32.to_le_bytes(),
            "two-byte index differences"
        );
        let o = o + 4;
        let f = |k: usize| f32::from_le_bytes(r.body[o + 4 * k..o + 4 * k + 4].try_into().unwrap());
        let (lo, step) = ([f(0), f(1), f(2)], [f(3), f(4), f(5)]);
        let vs = s0["vertices"].as_array().unwrap();
        let q0 = o + 24;
        let mut q = [0u16; 3];
        for (i, v) in vs.iter().enumerate() {
            for k in 0..3 {
                let at = q0 + 2 * (3 * i + k);
                let d = u16::from_le_bytes(r.body[at..at + 2].try_into().unwrap());
                q[k] = q[k].wrapping_add(d);
                let x = lo[k] + f32::from(q[k]) * step[k];
                assert!((x - v[k].as_f64().unwrap() as f32).abs() <= 0.51 * step[k] + 1e-6);
            }
        }
        let d0 = q0 + (6 * vs.len()).div_ceil(4) * 4;
        let mut acc = 0i64;
        for (j, t) in s0["triangles"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .take(50)
        {
            for k in 0..3 {
                let at = d0 + 2 * (3 * j + k);
                acc += i64::from(i16::from_le_bytes(r.body[at..at + 2].try_into().unwrap()));
                assert_eq!(acc, t[k].as_i64().unwrap());
            }
        }
    }
    // A client that takes gzip gets the same bytes compressed.
    let zr = send(
        &app,
        Request::builder()
            .uri(u("/surfaces?format=bin&max_edge_mm=1.0"))
            .header("accept-encoding", "gzip, deflate, br")
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(zr.status, StatusCode::OK);
    let mut unzipped = Vec::new();
    std::io::Read::read_to_end(
        &mut flate2::read::GzDecoder::new(&zr.body[..]),
        &mut unzipped,
    )
    .unwrap();
    assert_eq!(unzipped, r.body);
    assert!(
        zr.body.len() * 3 < r.body.len(),
        "{} of {}",
        zr.body.len(),
        r.body.len()
    );
    // The hashes of the reply: asking again with all of them gets no data, with all but one
    // gets that one's data only; a bad hash list is a 400.
    let mut hashes = Vec::new();
    let mut o = 8;
    for s in surfaces {
        o += 4 + s["tissue"].as_str().unwrap().len().div_ceil(4) * 4;
        let h = u64::from_le_bytes(r.body[o..o + 8].try_into().unwrap());
        let nv = u32::from_le_bytes(r.body[o + 8..o + 12].try_into().unwrap()) as usize;
        let nt = u32::from_le_bytes(r.body[o + 12..o + 16].try_into().unwrap()) as usize;
        assert_eq!(nv, s["vertices"].as_array().unwrap().len());
        hashes.push(format!("{h:016x}"));
        let w = u32::from_le_bytes(r.body[o + 16..o + 20].try_into().unwrap()) as usize;
        assert!(w == 2 || w == 4, "index width {w}");
        o += 20 + 24 + (6 * nv).div_ceil(4) * 4 + (w * 3 * nt).div_ceil(4) * 4;
    }
    let again = call(
        &app,
        "GET",
        &u(&format!(
            "/surfaces?max_edge_mm=1.0&have={}",
            hashes.join(",")
        )),
        None,
    )
    .await;
    assert_eq!(again.body.len(), 8 + surfaces.len() * 20 + name_bytes);
    assert!(again.body[8..].windows(8).any(|w| w == [0xff; 8]));
    let first = &surfaces[0];
    let but_first = call(
        &app,
        "GET",
        &u(&format!(
            "/surfaces?max_edge_mm=1.0&have={}",
            hashes[1..].join(",")
        )),
        None,
    )
    .await;
    assert_eq!(
        but_first.body.len(),
        8 + surfaces.len() * 20 + name_bytes + data(first)
    );
    for bad in [
        "xyz",
        "0123",
        "0123456789abcdefg",
        &"0123456789abcdef,".repeat(65),
    ] {
        assert_err(
            &call(&app, "GET", &u(&format!("/surfaces?have={bad}")), None).await,
            StatusCode::BAD_REQUEST,
        );
    }
    assert_err(
        &call(&app, "GET", &u("/surfaces?format=stl"), None).await,
        StatusCode::BAD_REQUEST,
    );
    assert_err(
        &call(&app, "GET", &u("/surfaces?max_edge_mm=0.001"), None).await,
        StatusCode::BAD_REQUEST,
    );
    let r = call(&app, "GET", &u("/report.html"), None).await;
    assert!(r.ctype.starts_with("text/html"));
    assert!(String::from_utf8_lossy(&r.body).contains("<table"));
    // Save: traversal refused, a foreign directory kept, then saved.
    for d in ["../out", "/tmp/out", "%2e%2e", "a/../../b"] {
        assert_err(
            &call(&app, "POST", &u("/save"), Some(json!({"dir": d}))).await,
            StatusCode::FORBIDDEN,
        );
    }
    std::fs::create_dir(dir.path().join("mine")).unwrap();
    std::fs::write(dir.path().join("mine/keep.txt"), b"x").unwrap();
    assert_err(
        &call(&app, "POST", &u("/save"), Some(json!({"dir": "mine"}))).await,
        StatusCode::CONFLICT,
    );
    assert!(dir.path().join("mine/keep.txt").is_file());
    let r = call(&app, "POST", &u("/save"), Some(json!({"dir": "saved/s1"}))).await;
    assert_ok(&r);
    let model_json = call(&app, "GET", &u("/model.json"), None).await;
    assert_eq!(model_json.status, StatusCode::OK);
    // The CLI's path: plan_file + run + the model.json writer.
    let spec_path = dir.path().join("saved/s1/spec.toml");
    let plan = eyeforge_pipeline::build::plan_file(&spec_path, None).unwrap();
    assert_eq!(plan.model.features.0["lens"].len(), 1);
    let edge = plan.surfaces.max_edge_mm;
    let built = tokio::task::spawn_blocking(move || {
        eyeforge_pipeline::build::run(&plan, &Default::default(), &mut |_| {
            eyeforge_pipeline::levelset::Control::Continue
        })
        .unwrap()
    })
    .await
    .unwrap();
    let cli = serde_json::to_string_pretty(&built.model).unwrap();
    assert!(
        cli == String::from_utf8(model_json.body.clone()).unwrap(),
        "model.json differs from eyeforge build's"
    );
    // A tissue's surface download is the file eyeforge build writes (same resolution and
    // writer); bad file names and resolutions are refused.
    let meshes = built.model.surfaces(edge).unwrap();
    let (_, lens) = meshes.iter().find(|(n, _)| n == "lens").unwrap();
    for (ext, want) in [
        ("stl", {
            let mut b = Vec::new();
            lens.write_stl_binary(&mut b).unwrap();
            b
        }),
        ("obj", {
            let mut b = Vec::new();
            lens.write_obj(&mut b).unwrap();
            b
        }),
        ("ply", {
            let mut b = Vec::new();
            lens.write_ply_binary(&mut b).unwrap();
            b
        }),
    ] {
        let r = call(&app, "GET", &u(&format!("/surfaces/lens.{ext}")), None).await;
        assert_eq!(r.status, StatusCode::OK, "{ext}");
        assert!(r.body == want, "lens.{ext} differs from eyeforge build's");
    }
    for (bad, status) in [
        ("/surfaces/lens.xyz", StatusCode::BAD_REQUEST),
        ("/surfaces/lens", StatusCode::BAD_REQUEST),
        ("/surfaces/retina.stl", StatusCode::NOT_FOUND),
        ("/surfaces/lens.stl?max_edge_mm=0", StatusCode::BAD_REQUEST),
        (
            "/surfaces/lens.stl?max_edge_mm=nan",
            StatusCode::BAD_REQUEST,
        ),
        ("/surfaces/lens.stl?foo=1", StatusCode::BAD_REQUEST),
        ("/surfaces/..%2f..%2fCargo.toml", StatusCode::BAD_REQUEST),
    ] {
        assert_err(&call(&app, "GET", &u(bad), None).await, status);
    }
    // Downloads of the spec and features equal the saved files.
    let t = call(&app, "GET", &u("/spec.toml"), None).await;
    assert_eq!(t.body, std::fs::read(&spec_path).unwrap());
    let f = call(&app, "GET", &u("/features.json"), None).await;
    assert_eq!(
        f.body,
        std::fs::read(dir.path().join("saved/s1/features.json")).unwrap()
    );
    // Reopen it: same spec and features.
    let id2 = open_spec(&app, "saved/s1/spec.toml").await;
    assert_ne!(id2, id);
    let t2 = call(&app, "GET", &format!("/api/sessions/{id2}/spec.toml"), None).await;
    assert_eq!(t2.body, t.body);
    let f2 = call(
        &app,
        "GET",
        &format!("/api/sessions/{id2}/features.json"),
        None,
    )
    .await;
    assert_eq!(f2.body, f.body);
    // It kept its segmentation (contours.json): the model is there without segmenting again.
    assert!(dir.path().join("saved/s1/contours.json").is_file());
    assert_eq!(
        call(
            &app,
            "GET",
            &format!("/api/sessions/{id2}/segmentation"),
            None
        )
        .await
        .status,
        StatusCode::OK
    );
    assert_eq!(
        call(
            &app,
            "GET",
            &format!("/api/sessions/{id2}/model.json"),
            None
        )
        .await
        .status,
        StatusCode::OK
    );
    // A spec edited after the save was not segmented: its saved contours are not reused.
    std::thread::sleep(Duration::from_millis(20));
    std::fs::write(&spec_path, std::fs::read(&spec_path).unwrap()).unwrap();
    let r = call(
        &app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "spec", "path": "saved/s1/spec.toml"})),
    )
    .await;
    let id3 = r.json()["id"].as_str().unwrap().to_string();
    assert_err(
        &call(
            &app,
            "GET",
            &format!("/api/sessions/{id3}/segmentation"),
            None,
        )
        .await,
        StatusCode::CONFLICT,
    );
    // Saving again over a saved session is refused, naming what it holds, and the user's file
    // in it is kept; with overwrite it is replaced.
    std::fs::write(dir.path().join("saved/s1/NOTES.txt"), b"mine").unwrap();
    let r = call(&app, "POST", &u("/save"), Some(json!({"dir": "saved/s1"}))).await;
    assert_eq!(r.status, StatusCode::CONFLICT);
    let m = r.json()["error"].as_str().unwrap().to_string();
    assert!(m.contains("NOTES.txt") && m.contains("overwrite"), "{m}");
    assert_eq!(
        std::fs::read(dir.path().join("saved/s1/NOTES.txt")).unwrap(),
        b"mine"
    );
    // The reopened session's own spec is never replaced, not even with overwrite.
    let r = call(
        &app,
        "POST",
        &format!("/api/sessions/{id2}/save"),
        Some(json!({"dir": "saved/s1", "overwrite": true})),
    )
    .await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(String::from_utf8_lossy(&r.body).contains("an input"));
    assert!(dir.path().join("saved/s1/NOTES.txt").is_file());
    let r = call(
        &app,
        "POST",
        &u("/save"),
        Some(json!({"dir": "saved/s1", "overwrite": true})),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    assert!(r.json()["replaced"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f == "NOTES.txt"));
    assert!(!dir.path().join("saved/s1/NOTES.txt").exists());
    let files = call(&app, "GET", "/api/files", None).await.json();
    assert!(files["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f["path"] == "saved/s1/spec.toml" && f["kind"] == "spec"));
    // Sessions are separate: deleting the first leaves the reopened one and its model.
    assert_eq!(
        call(&app, "DELETE", &u(""), None).await.status,
        StatusCode::NO_CONTENT
    );
    assert_err(
        &call(&app, "GET", &u(""), None).await,
        StatusCode::NOT_FOUND,
    );
    assert_eq!(
        call(
            &app,
            "GET",
            &format!("/api/sessions/{id2}/model.json"),
            None
        )
        .await
        .status,
        StatusCode::OK
    );
}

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

async fn schematic(app: &Router) -> String {
    let r = call(
        app,
        "POST",
        "/api/sessions",
        Some(json!({"source": "schematic", "eye": "navarro"})),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED);
    r.json()["id"].as_str().unwrap().to_string()
}

/// Meshing in the workbench: the quality report per tissue, the files for download, and the
/// bad inputs (4xx with a one-line error, the server keeps answering).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mesh_reports_quality_and_serves_the_files() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = schematic(&app).await;
    let u = |p: &str| format!("/api/sessions/{id}{p}");
    assert_err(
        &call(&app, "GET", &u("/mesh"), None).await,
        StatusCode::CONFLICT,
    );
    assert_err(
        &call(&app, "GET", &u("/mesh/mesh.msh"), None).await,
        StatusCode::CONFLICT,
    );
    // Bad options: each a 400 naming the field.
    for (body, want) in [
        (json!({"size": 0}), "size"),
        (json!({"size": -1.0}), "size"),
        (json!({"dim": 4}), "dim 4"),
        (json!({"order": 3}), "order 3"),
        (json!({"elements": "hex"}), "elements"),
        (json!({"segments": 1}), "segments"),
        (json!({"max_elements": 10_000_000}), "max_elements"),
        (json!({"dim": 2, "formats": ["feb"]}), "feb"),
        // Too many elements: refused on the estimate, before any meshing.
        (json!({"size": 0.01}), "elements"),
        (json!({"size": 0.3, "max_elements": 1000}), "limit of 1000"),
    ] {
        let m = assert_err(
            &call(&app, "POST", &u("/mesh"), Some(body.clone())).await,
            StatusCode::BAD_REQUEST,
        );
        assert!(m.contains(want), "{body}: {m}");
        assert!(!m.contains("--"), "{body}: {m}");
    }
    let r = send(
        &app,
        Request::post(u("/mesh"))
            .header("content-type", "application/json")
            .body(Body::from("{\"size\": "))
            .unwrap(),
    )
    .await;
    assert_err(&r, StatusCode::BAD_REQUEST);
    assert_err(
        &call(&app, "POST", &u("/mesh"), Some(json!({"bogus": 1}))).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert_err(
        &call(&app, "POST", "/api/sessions/nope/mesh", Some(json!({}))).await,
        StatusCode::NOT_FOUND,
    );
    assert_eq!(
        call(&app, "GET", "/api/health", None).await.status,
        StatusCode::OK
    );
    // A coarse 3D mesh: every tissue of the model meshed, none inverted, volumes close.
    let r = call(
        &app,
        "POST",
        &u("/mesh"),
        Some(json!({"size": 1.0, "segments": 16})),
    )
    .await;
    assert_ok(&r);
    let m = r.json();
    let model = call(&app, "GET", &u("/model.json"), None).await.json();
    let tissues = m["report"]["tissues"].as_array().unwrap();
    assert_eq!(tissues.len(), model["tissues"].as_array().unwrap().len());
    assert_eq!(tissues.len(), 7);
    for t in tissues {
        assert!(t["elements"].as_u64().unwrap() > 0, "{t}");
        assert_eq!(t["inverted"], 0, "{t}");
        assert!(t["volume_error"].as_f64().unwrap().abs() < 0.1, "{t}");
    }
    assert_eq!(m["report"]["dim"], 3);
    assert_eq!(m["report"]["kinds"], json!(["tet4"]));
    assert!(m["table"].as_str().unwrap().contains("lens"));
    let names: Vec<&str> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    for f in [
        "mesh.msh",
        "mesh.vtu",
        "mesh.inp",
        "mesh.feb",
        "quality.json",
    ] {
        assert!(names.contains(&f), "{f} in {names:?}");
    }
    // The files: what was listed, with the listed sizes.
    for f in m["files"].as_array().unwrap() {
        let r = call(&app, "GET", f["url"].as_str().unwrap(), None).await;
        assert_eq!(r.status, StatusCode::OK, "{f}");
        assert_eq!(r.body.len() as u64, f["bytes"].as_u64().unwrap(), "{f}");
    }
    let msh = call(&app, "GET", &u("/mesh/mesh.msh"), None).await;
    assert!(msh.body.starts_with(b"$MeshFormat\n4.1"));
    let q = call(&app, "GET", &u("/mesh/quality.json"), None)
        .await
        .json();
    assert_eq!(q["report"], m["report"]);
    assert_eq!(
        call(&app, "GET", &u("/mesh"), None).await.json()["report"],
        m["report"]
    );
    for bad in [
        "nope.msh",
        "..%2fspec.toml",
        "%2e%2e%2fmodel.json",
        "mesh.step",
    ] {
        assert_err(
            &call(&app, "GET", &u(&format!("/mesh/{bad}")), None).await,
            StatusCode::NOT_FOUND,
        );
    }
    // 2D, quadratic: triangles of 6 nodes, no FEBio file.
    let r = call(
        &app,
        "POST",
        &u("/mesh"),
        Some(json!({"size": 1.0, "dim": 2, "order": 2})),
    )
    .await;
    assert_ok(&r);
    let m2 = r.json();
    assert_eq!(m2["report"]["kinds"], json!(["tri6"]));
    assert!(!m2["files"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f["name"] == "mesh.feb"));
    assert_err(
        &call(&app, "GET", &u("/mesh/mesh.feb"), None).await,
        StatusCode::NOT_FOUND,
    );
    // The same as the library gives for the same model and options.
    let lib = eyeforge_pipeline::mesh::mesh_model(
        &eyeforge_pipeline::build::schematic_model(
            eyeforge_pipeline::model::SchematicEye::Navarro,
            None,
        )
        .unwrap(),
        &eyeforge_pipeline::mesh::MeshSpec {
            size: 1.0,
            dim: 2,
            order: 2,
            max_elements: eyeforge_serve::mesh::MAX_ELEMENTS,
            ..Default::default()
        },
    )
    .unwrap();
    // (serde_json's float parsing is not exact in the last bit: counts exactly, values to 1e-12.)
    let want = serde_json::to_value(&lib.report).unwrap();
    let (got, want) = (
        m2["report"]["tissues"].as_array().unwrap(),
        want["tissues"].as_array().unwrap(),
    );
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        for k in ["name", "elements", "nodes", "inverted"] {
            assert_eq!(g[k], w[k], "{k}");
        }
        for k in ["min_angle_deg", "worst_scaled_jacobian", "volume_mm3"] {
            let (a, b) = (g[k].as_f64().unwrap(), w[k].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0), "{k}: {a} vs {b}");
        }
    }
}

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

/// `EYEFORGE_REQUIRE_E2E=1` runs the browser test (crates/serve/e2e/run.sh); otherwise it is
/// skipped with a message.
#[test]
fn browser_end_to_end() {
    let _alone = GATE.blocking_write();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("e2e/run.sh");
    if std::env::var("EYEFORGE_REQUIRE_E2E").as_deref() != Ok("1") {
        eprintln!(
            "skipped: browser end-to-end test (set EYEFORGE_REQUIRE_E2E=1 to run {})",
            script.display()
        );
        return;
    }
    let st = std::process::Command::new("bash")
        .arg(&script)
        .status()
        .unwrap();
    assert!(st.success(), "{} failed", script.display());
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

/// The page's default mesh settings (read from index.html, so that the two cannot drift
/// apart) mesh the Navarro eye within the workbench's element limit: issue 21 §4 found
/// 0.5 mm / 24 segments refused on an estimate 6-8 times too high. (Since the rings are
/// graded, 0.5 mm gives 1.25 million elements, so the page's default is 1 mm.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pages_default_mesh_settings_mesh() {
    let _gate = shared().await;
    let page = include_str!("../assets/index.html");
    let value_of = |id: &str| -> f64 {
        let at = page.find(&format!("id=\"{id}\"")).expect(id);
        let rest = &page[at..];
        let v = rest.find("value=\"").expect("value") + 7;
        rest[v..rest[v..].find('"').unwrap() + v].parse().unwrap()
    };
    let (size, segments) = (value_of("mesh-size"), value_of("mesh-segments"));
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = schematic(&app).await;
    for size in [size, 1.0] {
        let r = call(
            &app,
            "POST",
            &format!("/api/sessions/{id}/mesh"),
            Some(json!({"size": size, "segments": segments as u64, "dim": 3})),
        )
        .await;
        assert_eq!(
            r.status,
            StatusCode::OK,
            "{size} mm / {segments}: {}",
            String::from_utf8_lossy(&r.body)
        );
        let total: u64 = r.json()["report"]["tissues"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["elements"].as_u64().unwrap())
            .sum();
        assert!(total > 10_000, "{size} mm: {total} elements");
    }
}

/// A model that fails at one place names it: after the segmentation, the overlay carries the
/// place in image pixels (both sides of the axis), which the page rings. Here an iris floats in
/// the vitreous, 3 mm from the wall, with no ciliary body to join.
#[tokio::test]
async fn a_model_error_carries_its_place() {
    let _g = shared().await;
    let dir = workdir();
    let (w, h, grey) = eyeforge_pipeline::phantom::detached_iris_slice();
    image::GrayImage::from_raw(w, h, grey)
        .unwrap()
        .save(dir.path().join("eye.png"))
        .unwrap();
    std::fs::write(
        dir.path().join("spec.toml"),
        eyeforge_pipeline::phantom::DETACHED_IRIS_SPEC,
    )
    .unwrap();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = open_spec(&app, "spec.toml").await;
    let s = segment_until_done(&app, &id).await;
    assert_eq!(s["model"], false, "{s}");
    let ov = call(&app, "GET", &format!("/api/sessions/{id}/overlay"), None)
        .await
        .json();
    let e = ov["overlay"]["model_error"].as_str().unwrap();
    assert!(e.contains("iris lies entirely inside it"), "{e}");
    let at = ov["overlay"]["model_error_at"].as_array().unwrap();
    assert_eq!(at.len(), 2, "{ov}");
    let mut xs: Vec<f64> = at.iter().map(|p| p[0].as_f64().unwrap()).collect();
    xs.sort_by(f64::total_cmp);
    assert!(
        (xs[0] - 140.0).abs() < 5.0 && (xs[1] - 260.0).abs() < 5.0,
        "{at:?}"
    );
    assert!(
        at.iter()
            .all(|p| (p[1].as_f64().unwrap() - 290.0).abs() < 5.0),
        "{at:?}"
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

/// "Find structures": an image opened from the directory gets every structure from the image
/// alone in one request, and segments into a model; an image that is no eye section is a 422
/// naming it, and the session keeps what it had.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn find_structures_from_the_image_alone_then_segment() {
    let _gate = shared().await;
    let dir = workdir();
    let ph = eyeforge_pipeline::phantom::generate(&eyeforge_pipeline::phantom_gen::PhantomParams {
        seed: 2,
        ..Default::default()
    })
    .unwrap();
    let mut png_bytes = Vec::new();
    eyeforge_pipeline::imageio::write_png_rgb8(&mut png_bytes, ph.width, ph.height, &ph.rgb)
        .unwrap();
    std::fs::write(dir.path().join("slice.png"), png_bytes).unwrap();
    std::fs::write(dir.path().join("gradient.png"), png(120, 120)).unwrap();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let v = create(&app, json!({"source": "file", "path": "slice.png"})).await;
    let id = v["id"].as_str().unwrap().to_string();
    assert_eq!(v["structures"].as_array().unwrap().len(), 0);
    let r = call(&app, "POST", &format!("/api/sessions/{id}/auto-init"), None).await;
    assert_ok(&r);
    let v = r.json();
    let names: Vec<&str> = v["structures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    for want in ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"] {
        assert!(names.contains(&want), "{want} not in {names:?}");
    }
    assert!(!v["notes"].as_array().unwrap().is_empty(), "{v}");
    let ppm = v["px_per_mm"].as_f64().unwrap();
    assert!((ppm / ph.truth.px_per_mm - 1.0).abs() < 0.1, "{ppm} px/mm");
    segment_and_wait(&app, &id).await;

    let v = create(&app, json!({"source": "file", "path": "gradient.png"})).await;
    let id = v["id"].as_str().unwrap().to_string();
    let m = assert_err(
        &call(&app, "POST", &format!("/api/sessions/{id}/auto-init"), None).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("gradient.png"), "{m}");
    let s = call(&app, "GET", &format!("/api/sessions/{id}"), None)
        .await
        .json();
    assert_eq!(s["structures"].as_array().unwrap().len(), 0);
}

/// `PUT …/spec` restores the whole editable state at once (the page's undo and redo): a scale
/// set, a structure redrawn and a feature point added all come back to what `GET …/spec`
/// answered before them, and the measurements with them. The image stays the session's own;
/// an invalid state is refused and changes nothing. `GET …/channel/NAME` shows the image in
/// the channel the segmentation sees.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_whole_spec_is_restored_at_once_and_channels_are_shown() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = phantom(&app).await;
    segment_and_wait(&app, &id).await;
    let url = |p: &str| format!("/api/sessions/{id}{p}");
    let editable = |v: &Value| json!({"segment": v["segment"], "model_spec": v["model_spec"], "features": v["features"]});
    let before = editable(&call(&app, "GET", &url("/spec"), None).await.json());
    let m0 = call(&app, "GET", &url("/measurements"), None).await.json();
    assert_eq!(m0["scale"]["method"], "circumference", "{}", m0["scale"]);
    let ppm0 = m0["scale"]["px_per_mm"].as_f64().unwrap();
    let first = |m: &Value| {
        m["measurements"]
            .as_array()
            .unwrap()
            .iter()
            .find_map(|r| r["value_mm"].as_f64())
            .unwrap()
    };

    // The slide's own scale: every length scales by the ratio of the two.
    let mut scaled = before.clone();
    scaled["model_spec"]["scale"]["method"] = json!("px_per_mm");
    scaled["model_spec"]["scale"]["px_per_mm"] = json!(20.0);
    scaled["segment"]["px_per_mm"] = json!(20.0);
    let r = call(&app, "PUT", &url("/spec"), Some(scaled)).await;
    assert_ok(&r);
    let v = r.json();
    let sc = &v["measurements"]["scale"];
    assert_eq!(sc["method"], "px_per_mm");
    assert_eq!(sc["px_per_mm"], 20.0);
    let ratio = first(&v["measurements"]) / first(&m0);
    assert!(
        (ratio - ppm0 / 20.0).abs() < 1e-9,
        "{ratio} against {}",
        ppm0 / 20.0
    );
    assert_eq!(v["summary"]["px_per_mm"], 20.0);

    // More edits: a redrawn lens and a feature point.
    let r = call(
        &app,
        "PUT",
        &url("/structures/lens"),
        Some(json!({"init": [{"circle": [300.0, 300.0, 20.0]}], "evolve": "grow", "params": {}})),
    )
    .await;
    assert_ok(&r);
    let ov = call(&app, "GET", &url("/overlay"), None).await.json();
    let knot = ov["overlay"]["chains"][0]["knots"][0][0].clone();
    let r = call(
        &app,
        "POST",
        &url("/features"),
        Some(json!({"structure": "globe_outer", "x": knot[0], "y": knot[1]})),
    )
    .await;
    assert_ok(&r);

    // Undo all of it at once.
    let r = call(&app, "PUT", &url("/spec"), Some(before.clone())).await;
    assert_ok(&r);
    let now = editable(&call(&app, "GET", &url("/spec"), None).await.json());
    assert_eq!(now, before);
    let m1 = call(&app, "GET", &url("/measurements"), None).await.json();
    assert_eq!(m1, m0);

    // The image is the session's own whatever the body names; bad states change nothing.
    let mut other = before.clone();
    other["segment"]["image"] = json!("../../elsewhere.png");
    let r = call(&app, "PUT", &url("/spec"), Some(other)).await;
    assert_ok(&r);
    let now = call(&app, "GET", &url("/spec"), None).await.json();
    assert_eq!(now["segment"]["image"], before["segment"]["image"]);
    let mut bad = before.clone();
    bad["model_spec"]["scale"] = json!({"method": "px_per_mm", "px_per_mm": 1e-300});
    let m = assert_err(
        &call(&app, "PUT", &url("/spec"), Some(bad)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("px_per_mm"), "{m}");
    let mut bad = before.clone();
    bad["segment"]["structure"][0]["evolve"] = json!("sideways");
    assert_err(
        &call(&app, "PUT", &url("/spec"), Some(bad)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    let mut bad = before.clone();
    bad["segment"]["structure"][0]["name"] = json!("../x");
    assert_err(
        &call(&app, "PUT", &url("/spec"), Some(bad)).await,
        StatusCode::BAD_REQUEST,
    );
    assert_eq!(
        editable(&call(&app, "GET", &url("/spec"), None).await.json()),
        before
    );
    let m = assert_err(
        &call(
            &app,
            "PUT",
            &url("/spec"),
            Some(json!({"model_spec": before["model_spec"], "toml": ""})),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("toml"), "{m}");

    // Channels: a grey PNG of the slide's size; an unknown name lists the known ones.
    let info = call(&app, "GET", &url(""), None).await.json();
    let (w, h) = (
        info["image"]["width"].as_u64().unwrap(),
        info["image"]["height"].as_u64().unwrap(),
    );
    for ch in ["gray", "lab_b", "background_distance"] {
        let r = call(&app, "GET", &url(&format!("/channel/{ch}")), None).await;
        assert_eq!(r.status, StatusCode::OK);
        assert_eq!(r.ctype, "image/png");
        let img = image::load_from_memory(&r.body).unwrap();
        assert_eq!((u64::from(img.width()), u64::from(img.height())), (w, h));
        assert_eq!(img.color(), image::ColorType::L8);
    }
    let m = assert_err(
        &call(&app, "GET", &url("/channel/purple"), None).await,
        StatusCode::NOT_FOUND,
    );
    assert!(m.contains("lab_b"), "{m}");
    let sid = schematic(&app).await;
    assert_err(
        &call(
            &app,
            "GET",
            &format!("/api/sessions/{sid}/channel/gray"),
            None,
        )
        .await,
        StatusCode::CONFLICT,
    );
}

/// The lens's contours of a `GET …/segmentation` reply.
fn lens_of(seg: &Value) -> Value {
    seg["structures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "lens")
        .unwrap()
        .clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hand_corrections_undo_and_one_structure_segmented_again() {
    let _gate = shared().await;
    let dir = workdir();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let id = phantom(&app).await;
    segment_and_wait(&app, &id).await;
    let url = |p: &str| format!("/api/sessions/{id}{p}");
    let seg0 = call(&app, "GET", &url("/segmentation"), None).await.json();
    let lens0 = lens_of(&seg0);
    let spec0 = call(&app, "GET", &url("/spec"), None).await.json();
    let rev0 = spec0["segmentation_revision"].as_u64().unwrap();
    let m0 = call(&app, "GET", &url("/measurements"), None).await.json();

    // A brush stroke across the lens's rim, outward: the lens grows, the model follows.
    let pts = lens0["contours"][0]["points"].as_array().unwrap();
    let (cx, cy) = pts.iter().fold((0.0, 0.0), |(x, y), p| {
        (x + p[0].as_f64().unwrap(), y + p[1].as_f64().unwrap())
    });
    let (cx, cy) = (cx / pts.len() as f64, cy / pts.len() as f64);
    let rim = &pts[pts.len() / 3];
    let (rx, ry) = (rim[0].as_f64().unwrap(), rim[1].as_f64().unwrap());
    let out = |t: f64| json!([rx + t * (rx - cx) / 10.0, ry + t * (ry - cy) / 10.0]);
    let r = call(
        &app,
        "POST",
        &url("/structures/lens/contour"),
        Some(json!({"brush": {"mode": "add", "radius_px": 6.0, "stroke": [out(0.0), out(0.5), out(1.0)]}})),
    )
    .await;
    assert_ok(&r);
    let v = r.json();
    let a0 = lens0["enclosed_area_px"].as_f64().unwrap();
    let a1 = v["structure"]["enclosed_area_px"].as_f64().unwrap();
    assert!(a1 > a0 + 30.0, "painted {a0} -> {a1}");
    assert_eq!(v["structure"]["hand_edits"], 1);
    assert!(
        v["measurements"].is_object(),
        "{}",
        v["overlay"]["model_error"]
    );
    let rev1 = v["segmentation_revision"].as_u64().unwrap();
    assert_ne!(rev1, rev0);
    let spec1 = call(&app, "GET", &url("/spec"), None).await.json();
    assert_eq!(spec1["segmentation_revision"], rev1);

    // A dragged stretch of it, then refusals that say what to do.
    let r = call(
        &app,
        "POST",
        &url("/structures/lens/contour"),
        Some(json!({"drag": {"from": [rx, ry], "to": [rx - 2.0, ry], "radius_px": 10.0}})),
    )
    .await;
    assert_ok(&r);
    let m = assert_err(
        &call(
            &app,
            "POST",
            &url("/structures/lens/contour"),
            Some(json!({"drag": {"from": [cx, cy], "to": [cx + 3.0, cy], "radius_px": 5.0}})),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("press within"), "{m}");
    let m = assert_err(
        &call(
            &app,
            "POST",
            &url("/structures/lens/contour"),
            Some(json!({"brush": {"mode": "erase", "radius_px": 5000.0, "stroke": [[cx, cy]]}})),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("nothing of the structure"), "{m}");
    assert_err(
        &call(
            &app,
            "POST",
            &url("/structures/nothing/contour"),
            Some(json!({"brush": {"mode": "add", "radius_px": 5.0, "stroke": [[cx, cy]]}})),
        )
        .await,
        StatusCode::NOT_FOUND,
    );
    assert_err(
        &call(
            &app,
            "POST",
            &url("/structures/lens/contour"),
            Some(json!({"brush": {"mode": "smudge", "radius_px": 5.0, "stroke": [[cx, cy]]}})),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );

    // Undo (the spec of before the edits, with its revision): the contours and the model
    // come back exactly.
    let editable = |v: &Value| {
        json!({"segment": v["segment"], "model_spec": v["model_spec"], "features": v["features"],
               "segmentation_revision": v["segmentation_revision"]})
    };
    let r = call(&app, "PUT", &url("/spec"), Some(editable(&spec0))).await;
    assert_ok(&r);
    assert_eq!(lens_of(&r.json()["segmentation"]), lens0);
    let m1 = call(&app, "GET", &url("/measurements"), None).await.json();
    assert_eq!(m1, m0);
    // Redo.
    let r = call(&app, "PUT", &url("/spec"), Some(editable(&spec1))).await;
    assert_ok(&r);
    let l1 = lens_of(&r.json()["segmentation"]);
    assert_eq!(l1["enclosed_area_px"].as_f64().unwrap(), a1);
    let m = assert_err(
        &call(
            &app,
            "PUT",
            &url("/spec"),
            Some(
                json!({"segment": spec0["segment"], "model_spec": spec0["model_spec"],
                        "features": spec0["features"], "segmentation_revision": 999_999}),
            ),
        )
        .await,
        StatusCode::CONFLICT,
    );
    assert!(m.contains("no longer kept"), "{m}");

    // The lens segmented again alone: the hand edit is gone, the lens is what the first run
    // gave (the same spec), and the other structures keep their contours.
    let r = call(
        &app,
        "POST",
        &url("/segment"),
        Some(json!({"structures": ["lens"]})),
    )
    .await;
    assert_eq!(
        r.status,
        StatusCode::ACCEPTED,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
    for _ in 0..600 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let s = call(&app, "GET", &url(""), None).await.json();
        if s["running"] == false {
            break;
        }
    }
    let seg2 = call(&app, "GET", &url("/segmentation"), None).await.json();
    let strip = |s: &Value| {
        let mut s = s.clone();
        s["seconds"] = json!(0);
        s
    };
    assert_eq!(strip(&lens_of(&seg2)), strip(&lens0));
    for (a, b) in seg0["structures"]
        .as_array()
        .unwrap()
        .iter()
        .zip(seg2["structures"].as_array().unwrap())
    {
        assert_eq!(strip(a), strip(b), "{}", a["name"]);
    }
    assert_eq!(
        call(&app, "GET", &url("/measurements"), None).await.json(),
        m0
    );
    // The cavity and the iris again: what they cover (the lens) and give up (the lens) come
    // from the kept contours, as close to the first run's as the traced distance allows.
    let r = call(
        &app,
        "POST",
        &url("/segment"),
        Some(json!({"structures": ["globe_inner", "iris"]})),
    )
    .await;
    assert_eq!(r.status, StatusCode::ACCEPTED);
    for _ in 0..600 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        if call(&app, "GET", &url(""), None).await.json()["running"] == false {
            break;
        }
    }
    let seg3 = call(&app, "GET", &url("/segmentation"), None).await.json();
    for (a, b) in seg0["structures"]
        .as_array()
        .unwrap()
        .iter()
        .zip(seg3["structures"].as_array().unwrap())
    {
        let (x, y) = (
            a["enclosed_area_px"].as_f64().unwrap(),
            b["enclosed_area_px"].as_f64().unwrap(),
        );
        assert!((x - y).abs() <= 1e-3 * x, "{}: {x} then {y}", a["name"]);
    }
    // A hand-corrected session saved: `eyeforge build --contours` (the reply's reproduce
    // command) gives its model.
    let r = call(
        &app,
        "POST",
        &url("/structures/lens/contour"),
        Some(json!({"brush": {"mode": "add", "radius_px": 6.0, "stroke": [out(0.0), out(1.0)]}})),
    )
    .await;
    assert_ok(&r);
    let r = call(&app, "POST", &url("/save"), Some(json!({"dir": "fixed"}))).await;
    assert_ok(&r);
    let reproduce = r.json()["reproduce"].as_str().unwrap().to_string();
    assert!(
        reproduce.contains("--contours fixed/contours.json"),
        "{reproduce}"
    );
    let want = call(&app, "GET", &url("/model.json"), None).await.body;
    let root = dir.path().to_path_buf();
    let built = tokio::task::spawn_blocking(move || {
        let plan =
            eyeforge_pipeline::build::plan_file(&root.join("fixed/spec.toml"), None).unwrap();
        let path = root.join("fixed/contours.json");
        let text = std::fs::read_to_string(&path).unwrap();
        let seg =
            eyeforge_pipeline::build::parse_segmentation(&path, &text, &plan.segment).unwrap();
        eyeforge_pipeline::build::run_from(&plan, seg).unwrap()
    })
    .await
    .unwrap();
    assert!(
        serde_json::to_string_pretty(&built.model)
            .unwrap()
            .into_bytes()
            == want
    );
    // Bad re-runs.
    for (body, status) in [
        (json!({"structures": []}), StatusCode::UNPROCESSABLE_ENTITY),
        (json!({"structures": ["nothing"]}), StatusCode::NOT_FOUND),
        (json!({"only": ["lens"]}), StatusCode::UNPROCESSABLE_ENTITY),
    ] {
        assert_err(
            &call(&app, "POST", &url("/segment"), Some(body)).await,
            status,
        );
    }
}
