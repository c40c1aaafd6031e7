//! `eyeforge init`: a build spec proposed from the image alone.

mod common;

use common::{eyeforge, stderr};

/// On a phantom's image: the spec and init.png are written, the spec segments, an existing
/// spec is not replaced without --force, and a blank image is refused with one line and
/// nothing written.
#[test]
fn init_proposes_a_spec_that_segments() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let o = eyeforge(&["phantom", "--seed", "5", "--out", "ph", "-q"], p);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::create_dir(p.join("mine")).unwrap();
    std::fs::copy(p.join("ph/slice.png"), p.join("mine/slice.png")).unwrap();
    let o = eyeforge(&["init", "mine/slice.png", "--out", "mine/spec.toml"], p);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("scale estimated from the globe's size"),
        "{out}"
    );
    let spec = std::fs::read_to_string(p.join("mine/spec.toml")).unwrap();
    assert!(spec.contains("image = \"slice.png\""), "{spec}");
    for name in ["globe_outer", "globe_inner", "lens"] {
        assert!(
            spec.contains(&format!("name = \"{name}\"")),
            "{name}: {spec}"
        );
    }
    let fig = image::open(p.join("mine/init.png")).unwrap();
    assert_eq!((fig.width(), fig.height()), (649, 751));
    // Not replaced without --force; the image never.
    let o = eyeforge(&["init", "mine/slice.png", "--out", "mine/spec.toml"], p);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("exists; use --force"), "{}", stderr(&o));
    let o = eyeforge(
        &[
            "init",
            "mine/slice.png",
            "--out",
            "mine/slice.png",
            "--force",
        ],
        p,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("never replaced"), "{}", stderr(&o));
    assert!(image::open(p.join("mine/slice.png")).is_ok());
    // The proposed spec segments.
    let o = eyeforge(&["segment", "mine/spec.toml", "--out", "seg", "-q"], p);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(p.join("seg/contours.json").is_file());
    // A blank image: one line, exit 2, nothing written.
    image::RgbImage::from_pixel(300, 300, image::Rgb([230, 230, 230]))
        .save(p.join("blank.png"))
        .unwrap();
    std::fs::create_dir(p.join("b")).unwrap();
    let o = eyeforge(&["init", "blank.png", "--out", "b/spec.toml"], p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(stderr(&o).trim_end().lines().count(), 1);
    assert!(
        stderr(&o).contains("blank.png: no tissue found"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_dir(p.join("b")).unwrap().count(), 0);
    // Tissue but no globe (a solid disc, no cavity): one line naming the figure, exit 2,
    // init.png showing the tissue found, and no spec.
    let disc = image::RgbImage::from_fn(300, 300, |x, y| {
        let (dx, dy) = (x as f64 - 150.0, y as f64 - 150.0);
        if dx.hypot(dy) < 90.0 {
            image::Rgb([180, 60, 120])
        } else {
            image::Rgb([230, 230, 230])
        }
    });
    disc.save(p.join("disc.png")).unwrap();
    let o = eyeforge(&["init", "disc.png", "--out", "d/spec.toml"], p);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(stderr(&o).trim_end().lines().count(), 1, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no globe found")
            && stderr(&o).contains("init.png shows the tissue found"),
        "{}",
        stderr(&o)
    );
    let fig = image::open(p.join("d/init.png")).unwrap().to_rgb8();
    // The disc is tinted (magenta), the background dimmed.
    let (centre, corner) = (fig.get_pixel(150, 150), fig.get_pixel(5, 5));
    assert!(centre[0] > 200 && centre[1] < 60, "{centre:?}");
    assert!(corner[0] < 100, "{corner:?}");
    assert!(!p.join("d/spec.toml").exists());
}

/// `eyeforge phantom` writes by default what a person draws (a box, circles, strokes) with no
/// parameter tuned per style; that spec segments every structure and builds a model.
#[test]
fn a_rough_phantom_spec_segments_and_builds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = eyeforge(&["phantom", "--seed", "3", "--out", "r"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let spec = std::fs::read_to_string(d.join("r/spec.toml")).unwrap();
    assert!(spec.contains("init rough"), "{spec}");
    assert!(spec.contains("rect = ") && spec.contains("circle = ") && spec.contains("polygon = "));
    // No parameter is keyed by style: a cryosection of the same seed gets the same ones (only
    // the channels, chosen from the image, may differ).
    let o = eyeforge(
        &[
            "phantom",
            "--seed",
            "3",
            "--style",
            "cryosection",
            "--out",
            "c",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let other = std::fs::read_to_string(d.join("c/spec.toml")).unwrap();
    let params = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| {
                let k = l.split('=').next().unwrap_or("").trim();
                [
                    "alpha",
                    "sigma_mm",
                    "sigma",
                    "edge_contrast",
                    "lambda",
                    "timestep",
                ]
                .contains(&k)
                    || k.starts_with("edge_refine")
            })
            .map(str::to_owned)
            .collect()
    };
    assert!(
        params(&spec)
            .iter()
            .any(|l| l.starts_with("edge_refine_px")),
        "{spec}"
    );
    assert_eq!(params(&spec), params(&other), "{spec}\n{other}");
    assert!(
        !spec.contains("edge_contrast = 2"),
        "a style's tuning: {spec}"
    );
    let o = eyeforge(&["segment", "r/spec.toml", "--out", "s"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let contours = std::fs::read_to_string(d.join("s/contours.json")).unwrap();
    for name in ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"] {
        assert!(contours.contains(&format!("\"{name}\"")), "{name}");
    }
    let o = eyeforge(&["build", "r/spec.toml", "--out", "b", "-q"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let model = std::fs::read_to_string(d.join("b/model.json")).unwrap();
    for t in eyeforge_pipeline::model::TISSUES {
        assert!(
            model.contains(&format!("\"{t}\"")),
            "{t} missing from the model"
        );
    }
}
