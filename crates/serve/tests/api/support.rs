//! What the API tests share: requests to the app, the checks of a reply, the gate that
//! lets the browser test run alone, and sessions made ready (a phantom, a spec, a schematic
//! eye, segmented).

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use axum::Router;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

pub struct Resp {
    pub status: StatusCode,
    pub ctype: String,
    pub body: Vec<u8>,
}

impl Resp {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
}

pub async fn send(app: &Router, req: Request<Body>) -> Resp {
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

pub async fn call(app: &Router, method: &str, uri: &str, body: Option<Value>) -> Resp {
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
pub fn assert_ok(r: &Resp) {
    assert_eq!(
        r.status,
        StatusCode::OK,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
}

/// Every error is JSON with the status in it.
pub fn assert_err(r: &Resp, status: StatusCode) -> String {
    assert_eq!(r.status, status, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.ctype.starts_with("application/json"), "{}", r.ctype);
    let v = r.json();
    assert_eq!(v["status"], status.as_u16());
    let m = v["error"].as_str().unwrap().to_string();
    assert!(!m.is_empty() && !m.contains('\n'));
    m
}

/// The browser test measures the workbench's speed; it runs alone (write lock) while the other
/// tests of this binary share the machine among themselves (read locks).
pub static GATE: tokio::sync::RwLock<()> = tokio::sync::RwLock::const_new(());

pub async fn shared() -> tokio::sync::RwLockReadGuard<'static, ()> {
    GATE.read().await
}

pub fn workdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

pub fn png(w: u32, h: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, 90])
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// A new session from `source` (the body of `POST /api/sessions`); the reply.
pub async fn create(app: &Router, source: Value) -> Value {
    let r = call(app, "POST", "/api/sessions", Some(source)).await;
    assert_eq!(
        r.status,
        StatusCode::CREATED,
        "{}",
        String::from_utf8_lossy(&r.body)
    );
    r.json()
}

pub async fn phantom(app: &Router) -> String {
    let v = create(app, json!({"source": "phantom", "seed": 1})).await;
    assert_eq!(v["structures"].as_array().unwrap().len(), 5);
    v["id"].as_str().unwrap().to_string()
}

/// A session opened from the spec at `path` of the working directory; its id.
pub async fn open_spec(app: &Router, path: &str) -> String {
    let v = create(app, json!({"source": "spec", "path": path})).await;
    v["id"].as_str().unwrap().to_string()
}

/// Segments session `id` and waits until it is segmented; the session's state then.
pub async fn segment_until_done(app: &Router, id: &str) -> Value {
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

pub async fn segment_and_wait(app: &Router, id: &str) {
    let s = segment_until_done(app, id).await;
    assert_eq!(s["model"], true, "{s}");
}

pub async fn schematic(app: &Router) -> String {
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
