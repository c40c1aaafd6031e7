//! Tissue cut off the outer wall (the any-slice issue §4), end to end on a phantom with
//! extraocular tissue: the cuts are in contours.json as data, their ends where the attached
//! tissue meets the true wall, and overlay.png and the figures on the image draw them.

use eyeforge_pipeline::core::Point2;
use eyeforge_pipeline::figures::{ImageView, CUT_END_FILL};
use eyeforge_pipeline::output::{write_segmentation, OutputDir, OutputRules};
use eyeforge_pipeline::phantom::{generate, segment_generated_with, InitMode};
use eyeforge_pipeline::phantom_gen::Phantom;
use eyeforge_pipeline::phantom_gen::PhantomParams;
use eyeforge_pipeline::segment::Segmentation;
use eyeforge_pipeline::wall::WallCutKind;

/// Distance from `p` to the nearest edge of the closed polygons `polys`.
fn distance(p: Point2, polys: &[Vec<Point2>]) -> f64 {
    polys
        .iter()
        .flat_map(|poly| (0..poly.len()).map(move |i| (poly[i], poly[(i + 1) % poly.len()])))
        .map(|(a, b)| {
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            (p - (a + ab * t)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The phantom's true polygons of the structure or tissue `name`.
fn truth(ph: &Phantom, name: &str) -> Vec<Vec<Point2>> {
    let t = &ph.truth;
    t.structures
        .iter()
        .filter(|r| r.name == name)
        .flat_map(|r| &r.polygons)
        .chain(
            t.tissues
                .iter()
                .filter(|r| r.name == name)
                .flat_map(|r| &r.polygons),
        )
        .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
        .collect()
}

/// The RGB of pixel `(x, y)` (rounded) of an RGB8 image `width` wide.
fn pixel(rgb: &[u8], width: u32, p: Point2, k: f64) -> [u8; 3] {
    let (x, y) = (
        ((p.x + 0.5) * k - 0.5).round() as usize,
        ((p.y + 0.5) * k - 0.5).round() as usize,
    );
    let i = 3 * (y * width as usize + x);
    [rgb[i], rgb[i + 1], rgb[i + 2]]
}

/// Seed 2 (histology, muscle, fat and the optic nerve on the globe), segmented from the image
/// alone: the outer wall ran over two pieces of attached tissue, which were cut. Each cut is in
/// contours.json with its two ends on the true wall beside the extraocular tissue, its centre
/// inside that tissue, its area in mm² at the segmentation's scale, and one warning; the
/// overlay and the figures mark both ends, where the same image without the cuts does not.
#[test]
fn wall_cuts_are_reported_as_data_and_drawn() {
    let ph = generate(&PhantomParams {
        seed: 2,
        ..PhantomParams::default()
    })
    .unwrap();
    let seg = segment_generated_with(&ph, InitMode::Auto).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = OutputDir::create(&dir.path().join("seg"), &OutputRules::new("test")).unwrap();
    write_segmentation(&out, "", &ph.rgb, &seg).unwrap();
    let at = out.commit().unwrap();

    // contours.json as written, read back.
    let text = std::fs::read_to_string(at.join("contours.json")).unwrap();
    let back: Segmentation = serde_json::from_str(&text).unwrap();
    let outer = back.structure("globe_outer").unwrap();
    let cuts = &outer.wall_cuts;
    assert!(!cuts.is_empty(), "no wall cuts in contours.json");
    let cut_warnings = outer
        .warnings
        .iter()
        .filter(|w| w.contains("cut off"))
        .count();
    assert_eq!(
        cut_warnings,
        cuts.len(),
        "one warning per cut: {:?}",
        outer.warnings
    );
    for s in back
        .structures
        .iter()
        .filter(|s| s.name.as_str() != "globe_outer")
    {
        assert!(s.wall_cuts.is_empty(), "{} has wall cuts", s.name);
    }
    assert_eq!(
        text.matches("\"wall_cuts\"").count(),
        1,
        "only globe_outer writes its cuts; an empty list is left out"
    );
    let wall = truth(&ph, "globe_outer");
    let extra = truth(&ph, "extraocular");
    assert!(!extra.is_empty());
    let ppm = back
        .px_per_mm
        .expect("the automatic spec estimates the scale");
    let local: Vec<_> = cuts
        .iter()
        .filter(|c| c.kind == WallCutKind::Local)
        .collect();
    assert!(!local.is_empty(), "{cuts:?}");
    for c in cuts {
        let mm2 = c.area_mm2.expect("the scale is known");
        assert!((mm2 - c.area_px as f64 / (ppm * ppm)).abs() < 1e-9, "{c:?}");
        assert!(c.area_px > 0, "{c:?}");
    }
    for c in &local {
        assert_eq!(c.ends.len(), 2, "{c:?}");
        for &e in &c.ends {
            let (dw, dx) = (distance(e, &wall), distance(e, &extra));
            assert!(dw < 5.0, "end {e:?} is {dw:.1} px from the true wall");
            assert!(
                dx < 5.0,
                "end {e:?} is {dx:.1} px from any extraocular tissue"
            );
        }
        assert!(
            extra
                .iter()
                .any(|p| eyeforge_pipeline::core::point_in_polygon(c.centre, p)),
            "the centre {:?} of what was cut is not in extraocular tissue",
            c.centre
        );
    }

    // overlay.png: a white marker at every end, not there without the cuts.
    let img =
        eyeforge_pipeline::imageio::load(&at.join("overlay.png"), &Default::default()).unwrap();
    let eyeforge_pipeline::imageio::Pixels::Rgb8(drawn) = &img.pixels else {
        panic!("overlay.png is not RGB8");
    };
    let mut bare = back.clone();
    for s in &mut bare.structures {
        s.wall_cuts.clear();
    }
    let plain = eyeforge_pipeline::output::overlay(&ph.rgb, ph.width, ph.height, &bare);
    for e in local.iter().flat_map(|c| &c.ends) {
        assert_eq!(
            pixel(drawn, img.width, *e, 1.0),
            CUT_END_FILL,
            "overlay at {e:?}"
        );
        assert_ne!(
            pixel(&plain, ph.width, *e, 1.0),
            CUT_END_FILL,
            "bare at {e:?}"
        );
    }
    // The legend in the top-left corner: black text on white where the bare overlay has the
    // slide's background.
    let corner = |rgb: &[u8]| -> usize {
        (0..40)
            .flat_map(|y| (0..200).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let i = 3 * (y * ph.width as usize + x);
                rgb[i] < 60 && rgb[i + 1] < 60 && rgb[i + 2] < 60
            })
            .count()
    };
    assert!(
        corner(drawn) > corner(&plain) + 100,
        "no legend: {} dark pixels in the corner, {} without the cuts",
        corner(drawn),
        corner(&plain)
    );

    // The figures on the image (axis.png, model_error.png) draw them the same way.
    let view = ImageView {
        rgb: &ph.rgb,
        width: ph.width,
        height: ph.height,
    };
    let fig = eyeforge_pipeline::figures::model_error_figure(&view, &back, &[]).unwrap();
    let fig_bare = eyeforge_pipeline::figures::model_error_figure(&view, &bare, &[]).unwrap();
    let k = f64::from(fig.width) / f64::from(ph.width);
    for e in local.iter().flat_map(|c| &c.ends) {
        assert_eq!(
            pixel(&fig.rgb, fig.width, *e, k),
            CUT_END_FILL,
            "figure at {e:?}"
        );
        assert_ne!(pixel(&fig_bare.rgb, fig.width, *e, k), CUT_END_FILL);
    }
}
