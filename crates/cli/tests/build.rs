//! End-to-end tests of `eyeforge build` and `eyeforge schematic`: a phantom built into a
//! model, the Navarro eye's published dimensions, and bad build input.

use std::path::Path;

mod common;
use common::{assert_bad_input, eyeforge, stderr};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{path:?}: {e}")))
        .unwrap()
}

/// Writes a phantom into `dir/p` and returns its truth. Its spec starts from the inset true
/// outlines (`--init oracle`), so that these tests check the build's plumbing and measurements
/// on a segmentation known to be right; `init.rs` builds from the rough and automatic starts.
fn phantom(dir: &Path, seed: &str, px_per_mm: &str) -> serde_json::Value {
    let o = eyeforge(
        &[
            "phantom",
            "--init",
            "oracle",
            "--seed",
            seed,
            "--px-per-mm",
            px_per_mm,
            "--out",
            "p",
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    json(&dir.join("p/truth.json"))
}

/// The phantom's spec.toml plus model tables: the circumference scale with the phantom's true
/// circumference, coarse sampling and STL only, so that the test stays fast.
fn build_spec(dir: &Path, truth: &serde_json::Value, extra: &str) -> String {
    let seg = std::fs::read_to_string(dir.join("p/spec.toml")).unwrap();
    let d = truth["measurements"]["equatorial_diameter"]
        .as_f64()
        .unwrap();
    format!(
        "{seg}\n[model]\nsample_mm = 0.1\n\n[scale]\nmethod = \"circumference\"\ncircumference_mm = {}\n\n[surfaces]\nmax_edge_mm = 0.8\nformats = [\"stl\"]\n{extra}",
        std::f64::consts::PI * d
    )
}

const LOST_LENS: &str =
    "name = \"lens\"\nevolve = \"shrink\"\ninit = [{ circle = [6.0, 6.0, 4.0] }]\n";

/// The spec text with the `[[structure]]` named `name` replaced by `with` (or removed); the
/// tables after the last structure are kept.
fn replace_structure(text: &str, name: &str, with: Option<&str>) -> String {
    let mut blocks: Vec<String> = text
        .split("\n[[structure]]\n")
        .map(str::to_string)
        .collect();
    let i = blocks
        .iter()
        .position(|b| b.contains(&format!("name = \"{name}\"")))
        .expect("structure in the spec");
    let tail = blocks[i]
        .find("\n[model]")
        .map(|k| blocks[i][k..].to_string())
        .unwrap_or_default();
    match with {
        Some(w) => blocks[i] = format!("{w}{tail}"),
        None => {
            blocks.remove(i);
            if let Some(last) = blocks.last_mut() {
                if !last.contains("\n[model]") {
                    last.push_str(&tail);
                }
            }
        }
    }
    blocks.join("\n[[structure]]\n")
}

#[test]
fn build_and_schematic_have_help() {
    let tmp = tempfile::tempdir().unwrap();
    for sub in [["build", "--help"], ["schematic", "--help"]] {
        let o = eyeforge(&sub, tmp.path());
        assert!(o.status.success(), "{sub:?}");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
}

#[test]
fn phantom_then_build() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let truth = phantom(dir, "2", "14");
    std::fs::write(dir.join("p/build.toml"), build_spec(dir, &truth, "")).unwrap();
    let o = eyeforge(&["build", "p/build.toml", "--out", "b", "--quiet"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = dir.join("b");
    for f in [
        "segmentation/contours.json",
        "segmentation/overlay.png",
        "model.json",
        "axis.png",
        "features.png",
        "section.png",
        "report.html",
    ] {
        assert!(b.join(f).is_file(), "{f} missing");
    }
    let model = json(&b.join("model.json"));
    assert_eq!(model["units"], "mm");
    let tissues: Vec<&str> = model["tissues"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["name"].as_str().unwrap())
        .collect();
    for t in [
        "cornea",
        "sclera",
        "iris",
        "ciliary_body",
        "lens",
        "aqueous",
        "vitreous",
    ] {
        assert!(tissues.contains(&t), "{t} missing from {tissues:?}");
        // Binary STL: 80-byte header, triangle count, 50 bytes per triangle.
        let stl = std::fs::read(b.join(format!("surfaces/{t}.stl"))).unwrap();
        let n = u32::from_le_bytes(stl[80..84].try_into().unwrap()) as usize;
        assert!(n > 100, "{t}: {n} triangles");
        assert_eq!(stl.len(), 84 + 50 * n, "{t}");
        assert!(!b.join(format!("surfaces/{t}.obj")).exists());
    }
    // Measurements within a generous tolerance of the truth: 5 % or 1.5 px for lengths on the
    // axis and diameters; the apex radii (fits over the central 3 mm, where a tenth of a pixel
    // of flattening at the apex changes the radius by tens of per cent at 14 px/mm) only
    // within 50 % and with the right sign.
    let ppm = truth["px_per_mm"].as_f64().unwrap();
    let scale = model["frame"]["px_per_mm"].as_f64().unwrap();
    assert!((scale - ppm).abs() < 0.01 * ppm, "scale {scale} vs {ppm}");
    let m = &model["measurements"];
    let t = &truth["measurements"];
    for (q, rel) in [
        ("axial_length", 0.05),
        ("equatorial_diameter", 0.05),
        ("central_corneal_thickness", 0.05),
        ("anterior_chamber_depth", 0.05),
        ("lens_thickness", 0.05),
        ("lens_diameter", 0.05),
        ("vitreous_depth", 0.05),
        ("pupil_diameter", 0.05),
        ("cornea_anterior_radius", 0.5),
        ("cornea_posterior_radius", 0.5),
        ("lens_anterior_radius", 0.5),
        ("lens_posterior_radius", 0.5),
    ] {
        let (v, tv) = (m[q].as_f64().unwrap(), t[q].as_f64().unwrap());
        let tol = (rel * tv.abs()).max(1.5 / ppm);
        assert!(
            (v - tv).abs() <= tol,
            "{q}: model {v}, truth {tv}, tol {tol}"
        );
    }
    let html = std::fs::read_to_string(b.join("report.html")).unwrap();
    for needle in [
        "axial_length",
        "anterior_chamber_depth",
        "lens_thickness",
        "navarro",
        "data:image/png;base64,",
        "vitreous",
    ] {
        assert!(html.contains(needle), "report lacks {needle}");
    }
}

#[test]
fn schematic_navarro_reproduces_its_published_dimensions() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let o = eyeforge(
        &[
            "schematic",
            "--model",
            "navarro",
            "--max-edge-mm",
            "1.0",
            "--out",
            "n",
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let n = dir.join("n");
    for f in [
        "model.json",
        "section.png",
        "report.html",
        "surfaces/lens.stl",
    ] {
        assert!(n.join(f).is_file(), "{f} missing");
    }
    let model = json(&n.join("model.json"));
    assert_eq!(model["source"], "navarro");
    let m = &model["measurements"];
    let g = |q: &str| m[q].as_f64().unwrap_or_else(|| panic!("{q} missing"));
    // Navarro 1985 / Escudero-Sanz 1999 (unaccommodated): thicknesses exact; the radii are the
    // best-fit spheres over the central 3 mm of its conic surfaces (apex radii 7.72, 6.50, 10.2,
    // -6.0 with Q = -0.26, 0, -3.1316, -1), computed independently with scipy's least_squares
    // on 301 samples of each exact conic. The corneal thickness is the difference of two fitted
    // axis crossings (`fit::pole`), within a few 1e-6 mm of the surfaces' own.
    for (q, v, tol) in [
        ("central_corneal_thickness", 0.55, 1e-5),
        ("anterior_chamber_depth", 3.05, 1e-6),
        ("lens_thickness", 4.0, 1e-6),
        ("vitreous_depth", 16.3203, 1e-6),
        ("axial_length", 0.55 + 3.05 + 4.0 + 16.3203 + 1.24, 1e-6),
        ("equatorial_diameter", 24.2, 1e-4),
        ("lens_diameter", 9.5, 1e-3),
        ("cornea_anterior_radius", 7.7364, 0.01),
        ("cornea_posterior_radius", 6.50, 0.01),
        ("lens_anterior_radius", 10.3470, 0.01),
        ("lens_posterior_radius", -6.0804, 0.01),
    ] {
        assert!((g(q) - v).abs() <= tol, "{q}: {} vs {v}", g(q));
    }
    let stl = std::fs::read(n.join("surfaces/cornea.stl")).unwrap();
    let f = u32::from_le_bytes(stl[80..84].try_into().unwrap()) as usize;
    assert_eq!(stl.len(), 84 + 50 * f);
    let html = std::fs::read_to_string(n.join("report.html")).unwrap();
    assert!(html.contains("anterior_chamber_depth") && html.contains("3.050"));

    // A longer eye: the vitreous chamber takes the difference.
    let o = eyeforge(
        &[
            "schematic",
            "--model",
            "navarro",
            "--axial-length",
            "26",
            "--max-edge-mm",
            "2",
            "--out",
            "n26",
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let m26 = json(&dir.join("n26/model.json"))["measurements"].clone();
    assert!((m26["axial_length"].as_f64().unwrap() - 26.0).abs() < 1e-6);
    assert!((m26["anterior_chamber_depth"].as_f64().unwrap() - 3.05).abs() < 1e-6);

    let o = eyeforge(
        &[
            "schematic",
            "--model",
            "navarro",
            "--axial-length",
            "10",
            "--out",
            "bad",
        ],
        dir,
    );
    assert_bad_input(&o, &dir.join("bad"), &["--axial-length"]);
    let o = eyeforge(&["schematic", "--model", "emsley", "--out", "bad"], dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.join("bad").exists());
}

#[test]
fn bad_build_input_exits_2_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let truth = phantom(dir, "4", "12");
    let spec = |name: &str, extra: &str| {
        std::fs::write(dir.join("p").join(name), build_spec(dir, &truth, extra)).unwrap();
        format!("p/{name}")
    };
    let out = dir.join("out");

    // features.json naming an unknown structure.
    std::fs::write(dir.join("p/feat.json"), r#"{"lenz": [[10.0, 20.0]]}"#).unwrap();
    let top = |extra: &str| {
        // `features` is a top-level key: put it before the first table.
        let text = build_spec(dir, &truth, "");
        format!("{extra}\n{text}")
    };
    std::fs::write(dir.join("p/a.toml"), top("features = \"feat.json\"")).unwrap();
    let o = eyeforge(&["build", "p/a.toml", "--out", "out"], dir);
    assert_bad_input(&o, &out, &["feat.json", "lenz"]);

    // features.json that does not parse.
    std::fs::write(dir.join("p/feat.json"), "{\"lens\": [[1.0, 2.0],, }").unwrap();
    let o = eyeforge(&["build", "p/a.toml", "--out", "out"], dir);
    assert_bad_input(&o, &out, &["feat.json", "does not parse"]);

    // A features file that is missing.
    std::fs::write(dir.join("p/b.toml"), top("features = \"nope.json\"")).unwrap();
    let o = eyeforge(&["build", "p/b.toml", "--out", "out"], dir);
    assert_bad_input(&o, &out, &["nope.json"]);

    // A model table with an unknown key: the spec, the line and the key.
    let s = spec("c.toml", "[axis]\nrefine = false\n");
    let o = eyeforge(&["build", &s, "--out", "out"], dir);
    assert_bad_input(&o, &out, &["c.toml", "line", "refine"]);

    // A model value out of range, checked before any segmentation.
    let s = spec("d.toml", "[tissue.lens]\nsource = \"emsley\"\n");
    let o = eyeforge(&["build", &s, "--out", "out"], dir);
    assert_bad_input(&o, &out, &["d.toml", "emsley"]);

    // A structure that fails to segment: the lens's initial circle lies in the background and
    // shrinks away. The model stage names the structure and the fix.
    let text = replace_structure(&build_spec(dir, &truth, ""), "lens", Some(LOST_LENS));
    std::fs::write(dir.join("p/f.toml"), text).unwrap();
    let o = eyeforge(&["build", "p/f.toml", "--out", "out"], dir);
    assert_bad_input(&o, &out, &["f.toml", "lens", "failed to segment"]);

    // Features for a structure the spec does not segment.
    // (globe_inner's `contains` must not name it either: that is an error of its own.)
    let text = replace_structure(&build_spec(dir, &truth, ""), "ciliary_body", None).replace(
        r#"contains = ["ciliary_body", "iris"]"#,
        r#"contains = ["iris"]"#,
    );
    std::fs::write(
        dir.join("p/g.toml"),
        format!("features = \"feat.json\"\n{text}"),
    )
    .unwrap();
    std::fs::write(
        dir.join("p/feat.json"),
        r#"{"ciliary_body": [[10.0, 20.0]]}"#,
    )
    .unwrap();
    let o = eyeforge(&["build", "p/g.toml", "--out", "out"], dir);
    assert_bad_input(&o, &out, &["feat.json", "ciliary_body", "does not segment"]);

    // A bad --max-edge-mm.
    let s = spec("e.toml", "");
    let o = eyeforge(&["build", &s, "--out", "out", "--max-edge-mm", "0"], dir);
    assert_bad_input(&o, &out, &["--max-edge-mm"]);
}

/// A model that cannot be assembled at a place writes only `model_error.png` (the contours on
/// the image, the place ringed), and the one-line error names the place in millimetres and
/// pixels: here an iris that floats in the vitreous, 3 mm from the wall, with no ciliary body.
#[test]
fn a_model_error_at_a_place_writes_only_its_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (w, h, grey) = eyeforge_pipeline::phantom::detached_iris_slice();
    image::GrayImage::from_raw(w, h, grey)
        .unwrap()
        .save(dir.join("eye.png"))
        .unwrap();
    std::fs::write(
        dir.join("spec.toml"),
        eyeforge_pipeline::phantom::DETACHED_IRIS_SPEC,
    )
    .unwrap();
    let o = eyeforge(&["build", "spec.toml", "--out", "b", "-q"], dir);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(e.contains("iris lies entirely inside it"), "{e}");
    // The two blobs are the place, at (140, 290) and (260, 290) px.
    assert!(
        e.contains("image pixels (") && e.matches(", 290)").count() == 2,
        "{e}"
    );
    assert!(e.contains("model_error.png shows where"), "{e}");
    let names: Vec<String> = std::fs::read_dir(dir.join("b"))
        .unwrap()
        .map(|f| f.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != ".eyeforge-output.json") // the marker that lets a re-run replace it
        .collect();
    assert_eq!(names, ["model_error.png"], "{e}");
    let fig = image::open(dir.join("b/model_error.png")).unwrap();
    assert!(fig.width() >= 1000);
}

#[test]
fn build_from_saved_contours_gives_the_same_model_and_refuses_bad_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let truth = phantom(dir, "2", "14");
    std::fs::write(dir.join("p/build.toml"), build_spec(dir, &truth, "")).unwrap();
    let o = eyeforge(&["build", "p/build.toml", "--out", "b", "--quiet"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = eyeforge(
        &[
            "build",
            "p/build.toml",
            "--contours",
            "b/segmentation/contours.json",
            "--out",
            "c",
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: &str| std::fs::read(dir.join(p)).unwrap();
    assert!(read("b/model.json") == read("c/model.json"));

    let seg: serde_json::Value =
        serde_json::from_slice(&read("b/segmentation/contours.json")).unwrap();
    let out = dir.join("out");
    let from = |name: &str| {
        eyeforge(
            &["build", "p/build.toml", "--contours", name, "--out", "out"],
            dir,
        )
    };
    let bad = |name: &str, v: &serde_json::Value| {
        std::fs::write(dir.join(name), serde_json::to_vec(v).unwrap()).unwrap();
        from(name)
    };
    let mut wide = seg.clone();
    wide["width"] = serde_json::json!(seg["width"].as_u64().unwrap() + 1);
    assert_bad_input(&bad("wide.json", &wide), &out, &["wide.json", "image"]);
    let mut fewer = seg.clone();
    fewer["structures"].as_array_mut().unwrap().pop();
    assert_bad_input(
        &bad("fewer.json", &fewer),
        &out,
        &["fewer.json", "structures"],
    );
    std::fs::write(dir.join("junk.json"), "{\"width\": 3,").unwrap();
    assert_bad_input(
        &from("junk.json"),
        &out,
        &["junk.json", "not a segmentation"],
    );
    assert_bad_input(&from("none.json"), &out, &["none.json"]);
    let o = eyeforge(
        &[
            "build",
            "p/build.toml",
            "--contours",
            "b/segmentation/contours.json",
            "--save-phi",
            "--out",
            "out",
        ],
        dir,
    );
    assert_bad_input(&o, &out, &["--save-phi", "--contours"]);
}
