//! `assets/openapi.json` against the code: the router's routes and methods, the WebSocket's
//! messages ([`crate::events`]), the parameter rows ([`crate::params`]) and every JSON
//! reply's properties ([`crate::replies`]).

use std::collections::{BTreeMap, BTreeSet};

use axum::body::Body;
use axum::http::{Method, Request, StatusCode};
use serde_json::Value;
use tower::ServiceExt;

use eyeforge_pipeline::build::SurfaceSpec;
use eyeforge_pipeline::core::{Side, StructureName, TissueName};
use eyeforge_pipeline::model::{
    ChainKind, Features, HalfChoice, ModelSpec, ScaleInfo, ScaleMethod, SchematicEye,
};
use eyeforge_pipeline::phantom_gen::Style;
use eyeforge_pipeline::spec::{Evolve, InitShape, Params, SegmentSpec};

use crate::events::{ContourView, Event, SimFrame, CLIENT_MESSAGES};
use crate::replies::*;
use crate::session::{AxisView, ChainView, ManualPoint, Origin, Overlay};

fn doc() -> Value {
    serde_json::from_str(include_str!("../../../assets/openapi.json")).expect("openapi.json parses")
}

/// The document's paths with their methods (upper case).
fn doc_paths() -> BTreeMap<String, BTreeSet<String>> {
    doc()["paths"]
        .as_object()
        .expect("paths")
        .iter()
        .map(|(p, ops)| {
            let methods = ops
                .as_object()
                .expect("operations")
                .keys()
                .filter(|m| !m.starts_with("x-") && *m != "parameters")
                .map(|m| m.to_ascii_uppercase())
                .collect();
            (p.clone(), methods)
        })
        .collect()
}

#[test]
fn every_route_is_documented_and_every_documented_path_routed() {
    let routed: BTreeSet<String> = super::api_routes(1)
        .into_iter()
        .map(|(p, _)| format!("/api{p}"))
        .collect();
    let documented: BTreeSet<String> = doc_paths().into_keys().collect();
    let undocumented: Vec<_> = routed.difference(&documented).collect();
    let unrouted: Vec<_> = documented.difference(&routed).collect();
    assert!(
        undocumented.is_empty(),
        "routes missing from openapi.json: {undocumented:?}"
    );
    assert!(
        unrouted.is_empty(),
        "openapi.json paths the router lacks: {unrouted:?}"
    );
}

/// A request to `path` with `method` as the page would send it (JSON bodies, an image for the
/// upload), on a session id that does not exist.
fn request(method: &Method, path: &str) -> Request<Body> {
    let uri = path
        .replace("{id}", &"0".repeat(32))
        .replace("{name}", "lens")
        .replace("{structure}", "lens")
        .replace("{index}", "0")
        .replace("{file}", "lens.stl");
    let ctype = if path.ends_with("/upload") {
        "image/png"
    } else {
        "application/json"
    };
    Request::builder()
        .method(method.clone())
        .uri(uri)
        .header("content-type", ctype)
        .body(Body::from("{}"))
        .expect("request")
}

/// Each documented operation reaches a handler (whatever it answers a made-up session), and
/// every other method of a documented path is 405: the document's methods are the router's.
#[tokio::test]
async fn documented_methods_are_the_routed_ones() {
    let dir = tempfile::tempdir().unwrap();
    let app = crate::app(
        dir.path(),
        crate::ServeOptions {
            autosave: false,
            ..crate::ServeOptions::default()
        },
    )
    .unwrap();
    let methods = [
        Method::GET,
        Method::POST,
        Method::PUT,
        Method::DELETE,
        Method::PATCH,
    ];
    for (path, documented) in doc_paths() {
        for m in &methods {
            let resp = app.clone().oneshot(request(m, &path)).await.unwrap();
            let status = resp.status();
            let body = axum::body::to_bytes(resp.into_body(), 1 << 20)
                .await
                .unwrap_or_default();
            let text = String::from_utf8_lossy(&body);
            if documented.contains(m.as_str()) {
                assert_ne!(status, StatusCode::METHOD_NOT_ALLOWED, "{m} {path}: {text}");
                assert!(
                    !text.contains("no such API endpoint"),
                    "{m} {path} is documented but not routed: {text}"
                );
            } else {
                assert_eq!(
                    status,
                    StatusCode::METHOD_NOT_ALLOWED,
                    "{m} {path} is routed but not documented: {text}"
                );
            }
        }
    }
}

/// A wall cut as the library reports it ([`eyeforge_pipeline::wall::WallCut`]).
fn sample_cut() -> eyeforge_pipeline::wall::WallCut {
    use eyeforge_pipeline::core::Point2;
    eyeforge_pipeline::wall::WallCut {
        kind: eyeforge_pipeline::wall::WallCutKind::Local,
        ends: vec![Point2::new(1.0, 2.0), Point2::new(3.0, 4.0)],
        centre: Point2::new(2.0, 5.0),
        area_px: 12,
        area_mm2: Some(0.03),
        length_px: 6.0,
        excess_px: 2.5,
    }
}

/// `components.schemas.WallCut` names every field of a wall cut, each required, and the two
/// kinds; the segmentation's structures carry them as documented.
#[test]
fn wall_cuts_are_the_documented_ones() {
    let doc = doc();
    let schema = &doc["components"]["schemas"]["WallCut"];
    let documented: BTreeSet<String> = schema["properties"]
        .as_object()
        .expect("WallCut properties")
        .keys()
        .cloned()
        .collect();
    let required: BTreeSet<String> = schema["required"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(documented, required);
    let v = serde_json::to_value(sample_cut()).unwrap();
    let keys: BTreeSet<String> = v.as_object().unwrap().keys().cloned().collect();
    assert_eq!(
        keys, documented,
        "WallCut: the code's (left) against openapi.json's"
    );
    let kinds: BTreeSet<String> = schema["properties"]["kind"]["enum"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_str().unwrap().to_string())
        .collect();
    let band = eyeforge_pipeline::wall::WallCut {
        kind: eyeforge_pipeline::wall::WallCutKind::Band,
        ..sample_cut()
    };
    let made: BTreeSet<String> = [v, serde_json::to_value(band).unwrap()]
        .iter()
        .map(|c| c["kind"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(kinds, made);
    // The segmentation's structures list it, by reference to the schema.
    let reply = &doc["paths"]["/api/sessions/{id}/segmentation"]["get"]["responses"]["200"]
        ["content"]["application/json"]["schema"];
    assert_eq!(reply["$ref"], "#/components/schemas/Segmentation");
    let seg = &doc["components"]["schemas"]["Segmentation"];
    assert_eq!(
        seg["properties"]["structures"]["items"]["properties"]["wall_cuts"]["items"]["$ref"],
        "#/components/schemas/WallCut"
    );
}

/// One message of each kind.
fn every_event() -> Vec<Event> {
    let contours = vec![ContourView {
        hole: false,
        points: vec![[1.0, 2.0]],
    }];
    let all = vec![
        Event::Hello { running: false },
        Event::Lagged { skipped: 3 },
        Event::Stopping { stopping: true },
        Event::Error { error: "e".into() },
        Event::SimError {
            error: "e".into(),
            status: 400,
        },
        Event::Started {
            index: 0,
            total: 2,
            structure: "lens".into(),
            max_iterations: 10,
        },
        Event::Frame {
            index: 0,
            structure: "lens".into(),
            level: 1,
            iteration: 5,
            max_iterations: 10,
            area_px: 12.5,
            elapsed_s: 0.25,
            frames: 1,
            contours: contours.clone(),
        },
        Event::Finished {
            index: 0,
            structure: "lens".into(),
            iterations: 10,
            stopped_by: eyeforge_pipeline::levelset::StopReason::Converged,
            seconds: 1.0,
            warnings: vec!["w".into()],
            contours: contours.clone(),
            wall_cuts: vec![sample_cut()],
        },
        Event::Refined {
            index: 0,
            structure: "lens".into(),
            warnings: Vec::new(),
            contours,
        },
        Event::Done {
            seconds: 1.0,
            frames: 4,
            frames_per_second: 4.0,
            model: false,
            model_error: Some("no axis".into()),
            model_error_at: vec![[3.0, 4.0]],
        },
        Event::Stopped {
            seconds: 1.0,
            frames: 4,
        },
        Event::SimFrame(SimFrame {
            held: Some(3),
            positions: vec![0.0, 1.0, 2.0],
            ..SimFrame::default()
        }),
    ];
    // A new kind of message fails to compile here: give it a sample above and a line in
    // openapi.json's x-messages.
    for e in &all {
        match e {
            Event::Hello { .. }
            | Event::Lagged { .. }
            | Event::Stopping { .. }
            | Event::Error { .. }
            | Event::SimError { .. }
            | Event::Started { .. }
            | Event::Frame { .. }
            | Event::Finished { .. }
            | Event::Refined { .. }
            | Event::Done { .. }
            | Event::Stopped { .. }
            | Event::SimFrame(_) => {}
        }
    }
    all
}

#[test]
fn websocket_messages_are_the_documented_ones() {
    let doc = doc();
    let listed = &doc["paths"]["/api/sessions/{id}/ws"]["get"]["x-messages"];
    let fields = |v: &Value| -> BTreeSet<String> {
        v.as_array()
            .expect("a list of field names")
            .iter()
            .map(|f| f.as_str().expect("a field name").to_string())
            .collect()
    };
    let server: BTreeMap<String, BTreeSet<String>> = listed["server"]
        .as_object()
        .expect("x-messages.server")
        .iter()
        .map(|(k, v)| (k.clone(), fields(v)))
        .collect();
    let mut sent = BTreeMap::new();
    for e in every_event() {
        let v = serde_json::to_value(&e).unwrap();
        let obj = v.as_object().unwrap();
        let kind = obj["type"].as_str().expect("a type").to_string();
        let keys: BTreeSet<String> = obj.keys().filter(|k| *k != "type").cloned().collect();
        // What the page parses back is the same message.
        let back: Event = serde_json::from_value(v.clone()).unwrap();
        assert_eq!(back, e, "{kind}");
        sent.insert(kind, keys);
    }
    assert_eq!(
        sent, server,
        "server messages: the code's (left) against openapi.json's"
    );
    let client: BTreeSet<&str> = listed["client"]
        .as_object()
        .expect("x-messages.client")
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(client, CLIENT_MESSAGES.into_iter().collect::<BTreeSet<_>>());
    // The summary names every message too.
    let summary = doc["paths"]["/api/sessions/{id}/ws"]["get"]["summary"]
        .as_str()
        .unwrap();
    for kind in server.keys() {
        assert!(
            summary.contains(&format!("{kind} ")),
            "summary lacks {kind}"
        );
    }
}

/// The wire form of a message: the tag first, then its fields.
#[test]
fn messages_are_tagged_by_type() {
    assert_eq!(
        Event::Hello { running: true }.to_json(),
        r#"{"type":"hello","running":true}"#
    );
    assert_eq!(
        Event::SimError {
            error: "x".into(),
            status: 409
        }
        .to_json(),
        r#"{"type":"sim_error","error":"x","status":409}"#
    );
    let v: Value = serde_json::from_str(&Event::SimFrame(SimFrame::default()).to_json()).unwrap();
    assert_eq!(v["type"], "sim_frame");
    assert_eq!(v["held"], Value::Null);
    assert_eq!(v["error"], Value::Null);
}

#[test]
fn parameter_rows_are_the_documented_ones() {
    let schema = doc()["paths"]["/api/parameters"]["get"]["responses"]["200"]["content"]
        ["application/json"]["schema"]
        .clone();
    assert_eq!(schema["type"], "array");
    let documented: BTreeSet<String> = schema["items"]["properties"]
        .as_object()
        .unwrap()
        .keys()
        .cloned()
        .collect();
    let required: BTreeSet<String> = schema["items"]["required"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect();
    assert_eq!(documented, required);
    let rows = serde_json::to_value(crate::params::parameter_docs()).unwrap();
    for row in rows.as_array().unwrap() {
        let keys: BTreeSet<String> = row.as_object().unwrap().keys().cloned().collect();
        assert_eq!(keys, documented, "{row}");
    }
}

mod replies;
