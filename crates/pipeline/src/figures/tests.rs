//! Tests of the figures and the report.

use super::*;

#[test]
fn the_model_error_figure_rings_the_place() {
    let (w, h) = (200u32, 150u32);
    let rgb = vec![128u8; (3 * w * h) as usize];
    let img = ImageView {
        rgb: &rgb,
        width: w,
        height: h,
    };
    let seg = Segmentation {
        image: "slice.png".into(),
        width: w,
        height: h,
        px_per_mm: None,
        coordinates: String::new(),
        structures: Vec::new(),
    };
    let at = Point2::new(60.0, 70.0);
    let fig = model_error_figure(&img, &seg, &[at]).unwrap();
    let k = fig.width as f64 / w as f64;
    assert!(fig.width >= MIN_FIGURE_SIDE, "{}", fig.width);
    let px = |x: f64, y: f64| {
        let i = 3 * (y as usize * fig.width as usize + x as usize);
        [fig.rgb[i], fig.rgb[i + 1], fig.rgb[i + 2]]
    };
    let (cx, cy) = ((at.x + 0.5) * k, (at.y + 0.5) * k);
    let radius = 0.04 * fig.width.max(fig.height) as f64;
    let ring = px(cx + radius, cy);
    assert!(ring[0] > 200 && ring[1] < 80, "{ring:?}");
    assert_eq!(
        px(cx, cy),
        [128, 128, 128],
        "the place itself is left visible"
    );
}

#[test]
fn base64_matches_rfc4648() {
    for (a, b) in [
        ("", ""),
        ("f", "Zg=="),
        ("fo", "Zm8="),
        ("foo", "Zm9v"),
        ("foob", "Zm9vYg=="),
        ("fooba", "Zm9vYmE="),
        ("foobar", "Zm9vYmFy"),
    ] {
        assert_eq!(base64(a.as_bytes()), b);
    }
}

#[test]
fn section_of_a_schematic_eye_has_every_tissue_colour() {
    let m = eyeforge_model::schematic(SchematicEye::Navarro, None).unwrap();
    let f = section_figure(&m);
    assert!(f.width > 1000 && f.height > 500);
    for t in &m.tissues {
        let c = tissue_colour(&t.name);
        assert!(
            f.rgb.chunks_exact(3).any(|p| p == c),
            "{} not drawn",
            t.name
        );
    }
    let html = report_html(&Report {
        title: "navarro <test>",
        model: &m,
        surfaces: &[],
        figures: &[],
        segmentation: None,
        truth: None,
    });
    assert!(html.contains("navarro &lt;test&gt;"));
    assert!(html.contains("anterior_chamber_depth"));
    assert!(html.contains("3.050"));
}
