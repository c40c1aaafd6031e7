//! Meshing in the workbench: the quality report, the files, the page's default settings.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use eyeforge_serve::{app, ServeOptions};
use serde_json::json;

use crate::support::{assert_err, assert_ok, call, schematic, send, shared, workdir};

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

/// The page's default mesh settings (read from index.html, so that the two cannot drift
/// apart) mesh the Navarro eye within the workbench's element limit: issue 21 §4 found
/// 0.5 mm / 24 segments refused on an estimate 6-8 times too high. (Since the rings are
/// graded, 0.5 mm gives 1.25 million elements, so the page's default is 1 mm.)
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pages_default_mesh_settings_mesh() {
    let _gate = shared().await;
    let page = include_str!("../../assets/index.html");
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
