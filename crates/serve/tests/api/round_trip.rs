//! The whole session on a phantom through the API, saved and built again by the library.

use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use eyeforge_serve::{app, ServeOptions};
use serde_json::{json, Value};

use crate::support::{
    assert_err, assert_ok, call, open_spec, phantom, segment_and_wait, send, shared, workdir,
};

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
    // The rough start's outer wall ran over tissue attached to the globe, which was cut: each
    // cut comes as data with the segmentation (and as one of its warnings), its two ends on
    // the outer wall's contour, its area in mm² at the segmentation's scale.
    let outer = seg["structures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "globe_outer")
        .unwrap();
    let cuts = outer["wall_cuts"].as_array().unwrap();
    assert!(!cuts.is_empty(), "{}", outer["warnings"]);
    let noted = outer["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|w| w.as_str().unwrap().contains("cut off"))
        .count();
    assert_eq!(noted, cuts.len());
    let wall: Vec<[f64; 2]> = outer["contours"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|c| c["points"].as_array().unwrap())
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect();
    let ppm = seg["px_per_mm"].as_f64().unwrap();
    let mut ends = 0;
    for c in cuts {
        let mm2 = c["area_mm2"].as_f64().unwrap();
        let px = c["area_px"].as_f64().unwrap();
        assert!((mm2 - px / (ppm * ppm)).abs() < 1e-9, "{c}");
        for e in c["ends"].as_array().unwrap() {
            let (x, y) = (e[0].as_f64().unwrap(), e[1].as_f64().unwrap());
            let d = wall
                .iter()
                .map(|p| (p[0] - x).hypot(p[1] - y))
                .fold(f64::INFINITY, f64::min);
            assert!(
                d < 3.0,
                "cut end ({x}, {y}) is {d:.1} px from the outer wall"
            );
            ends += 1;
        }
    }
    assert!(ends >= 2, "{cuts:?}");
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
    // per triangle 3 index differences of the width the surface's own triangles need: i16
    // when every difference fits, else i32 (how close consecutive indices are depends on the
    // contours the surfaces were revolved from).
    let data = |s: &Value| {
        let (nv, nt) = (
            s["vertices"].as_array().unwrap().len(),
            s["triangles"].as_array().unwrap().len(),
        );
        4 + 24 + (6 * nv).div_ceil(4) * 4 + (index_width(s) * 3 * nt).div_ceil(4) * 4
    };
    assert!(vcount > 0 && tcount > 0);
    assert_eq!(
        r.body.len(),
        8 + surfaces.len() * 20 + name_bytes + surfaces.iter().map(data).sum::<usize>()
    );
    // Every tissue read back from the bytes: its width the one its triangles need, positions
    // within half a grid step of the JSON's, and the same triangles. The hashes are kept for
    // the requests below.
    let mut hashes = Vec::new();
    let mut o = 8;
    for s in surfaces {
        o += 4 + s["tissue"].as_str().unwrap().len().div_ceil(4) * 4;
        let word = |at: usize| u32::from_le_bytes(r.body[at..at + 4].try_into().unwrap()) as usize;
        let h = u64::from_le_bytes(r.body[o..o + 8].try_into().unwrap());
        hashes.push(format!("{h:016x}"));
        let (nv, nt, w) = (word(o + 8), word(o + 12), word(o + 16));
        let vs = s["vertices"].as_array().unwrap();
        let ts = s["triangles"].as_array().unwrap();
        assert_eq!((nv, nt), (vs.len(), ts.len()), "{}", s["tissue"]);
        assert_eq!(w, index_width(s), "index width of {}", s["tissue"]);
        let b = o + 20;
        let f = |k: usize| f32::from_le_bytes(r.body[b + 4 * k..b + 4 * k + 4].try_into().unwrap());
        let (lo, step) = ([f(0), f(1), f(2)], [f(3), f(4), f(5)]);
        let q0 = b + 24;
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
        let d0 = q0 + (6 * nv).div_ceil(4) * 4;
        let mut acc = 0i64;
        for (j, t) in ts.iter().enumerate().take(50) {
            for k in 0..3 {
                let at = d0 + w * (3 * j + k);
                acc += match w {
                    2 => i64::from(i16::from_le_bytes(r.body[at..at + 2].try_into().unwrap())),
                    _ => i64::from(i32::from_le_bytes(r.body[at..at + 4].try_into().unwrap())),
                };
                assert_eq!(acc, t[k].as_i64().unwrap(), "{} triangle {j}", s["tissue"]);
            }
        }
        o = d0 + (w * 3 * nt).div_ceil(4) * 4;
    }
    assert_eq!(o, r.body.len(), "the tissues fill the reply");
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

/// The width in bytes of a surface's index differences in the binary reply: 2 when every
/// difference of its JSON triangles' indices fits an `i16`, else 4 (what the encoder must pick).
fn index_width(s: &Value) -> usize {
    let mut prev = 0i64;
    let narrow = s["triangles"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|t| t.as_array().unwrap().iter().map(|i| i.as_i64().unwrap()))
        .all(|i| {
            let d = i - prev;
            prev = i;
            i16::try_from(d).is_ok()
        });
    if narrow {
        2
    } else {
        4
    }
}
