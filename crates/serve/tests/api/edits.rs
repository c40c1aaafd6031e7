//! Editing a session: a model error's place, finding the structures from the image alone,
//! restoring the whole spec at once (undo and redo), and hand corrections.

use std::time::Duration;

use axum::http::StatusCode;
use eyeforge_serve::{app, ServeOptions};
use serde_json::{json, Value};

use crate::support::{
    assert_err, assert_ok, call, create, open_spec, phantom, png, schematic, segment_and_wait,
    segment_until_done, shared, workdir,
};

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
    // The iris redrawn as a stroke along it, snapping to the proposal it lies on: kept in the
    // spec (the stroke and `snap`), refused for a shrinking start.
    let (_, stroke, _) = eyeforge_pipeline::phantom::rough_shapes(&ph)
        .into_iter()
        .find(|s| s.0 == eyeforge_pipeline::core::Structure::Iris)
        .unwrap();
    let iris = |evolve: &str| json!({"init": stroke, "evolve": evolve, "params": {}, "snap": true});
    let r = call(
        &app,
        "PUT",
        &format!("/api/sessions/{id}/structures/iris"),
        Some(iris("grow")),
    )
    .await;
    assert_ok(&r);
    let s = call(&app, "GET", &format!("/api/sessions/{id}"), None)
        .await
        .json();
    let st = s["structures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "iris")
        .unwrap()
        .clone();
    assert_eq!(st["snap"], true, "{st}");
    assert_eq!(st["init"].as_array().unwrap().len(), stroke.len(), "{st}");
    let t = call(&app, "GET", &format!("/api/sessions/{id}/spec.toml"), None).await;
    assert!(String::from_utf8_lossy(&t.body).contains("snap = true"));
    let m = assert_err(
        &call(
            &app,
            "PUT",
            &format!("/api/sessions/{id}/structures/iris"),
            Some(iris("shrink")),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    );
    assert!(m.contains("snap"), "{m}");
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
