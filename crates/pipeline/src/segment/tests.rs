//! Tests of the rules between structures: what a structure contains is joined to it, what it
//! gives up is cut from it.

use super::*;

/// Signed distance to a circle, negative inside.
fn disk(rows: usize, cols: usize, cx: f64, cy: f64, r: f64) -> Grid2<f32> {
    Grid2::from_fn(rows, cols, |y, x| {
        (((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt() - r) as f32
    })
}

#[test]
fn the_union_of_two_disks_has_the_area_of_the_lens_formula() {
    let (rows, cols) = (120, 160);
    let (r1, r2, d) = (30.0f64, 15.0f64, 35.0f64);
    let mut a = disk(rows, cols, 60.0, 60.0, r1);
    // Two blobs far apart (as the two ciliary bodies): one small crop each.
    let b = Grid2::from_fn(rows, cols, |y, x| {
        let d1 = ((x as f64 - 60.0 - d).powi(2) + (y as f64 - 60.0).powi(2)).sqrt() - r2;
        let d2 = ((x as f64 - 10.0).powi(2) + (y as f64 - 110.0).powi(2)).sqrt() - 5.0;
        d1.min(d2) as f32
    });
    let crops = PhiCrop::around(&b, &eyeforge_contour::zero_contours(&b));
    assert_eq!(crops.len(), 2);
    for c in &crops {
        assert!(
            c.phi.shape().0 < 40 && c.phi.shape().1 < 40,
            "{:?}",
            c.phi.shape()
        );
        c.union_into(&mut a);
    }
    let small = std::f64::consts::PI * 25.0;
    // Area of the union = both disks minus their lens-shaped intersection.
    let lens = |r: f64, s: f64| r * r * ((d * d + r * r - s * s) / (2.0 * d * r)).acos();
    let k = 0.5 * ((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)).sqrt();
    let inter = lens(r1, r2) + lens(r2, r1) - k;
    let exact = std::f64::consts::PI * (r1 * r1 + r2 * r2) - inter + small;
    let contours = eyeforge_contour::zero_contours(&a);
    assert_eq!(contours.len(), 2, "the union and the far blob, no crack");
    let area = eyeforge_contour::enclosed_area(&contours);
    assert!((area - exact).abs() / exact < 2e-3, "{area} vs {exact}");
    // Far from the second disk nothing changed.
    assert_eq!(a[(60, 10)], disk(rows, cols, 60.0, 60.0, r1)[(60, 10)]);
    // A level set with nothing inside gives no crop.
    assert!(PhiCrop::around(&Grid2::new(5, 5, 2.0f32), &[]).is_empty());
}

#[test]
fn contained_structures_run_first() {
    let plan = |contains: Vec<Vec<usize>>| -> Vec<StructurePlan> {
        contains
            .into_iter()
            .enumerate()
            .map(|(i, c)| StructurePlan {
                name: format!("s{i}").into(),
                evolve: Evolve::Grow,
                channel: Channel::Gray,
                edge_contrast: 1.0,
                init: InitRegion {
                    rows: 1,
                    cols: 1,
                    parts: Vec::new(),
                },
                method: Method::Reference {
                    params: ls::DrlseParams::default(),
                    inner: 1,
                    outer: 1,
                },
                contains: c,
            })
            .collect()
    };
    assert_eq!(run_order(&plan(vec![vec![], vec![], vec![]])), [0, 1, 2]);
    // The phantom spec: globe_outer, globe_inner ⊃ {iris, ciliary_body}, lens, iris,
    // ciliary_body.
    assert_eq!(
        run_order(&plan(vec![vec![], vec![3, 4], vec![], vec![], vec![]])),
        [3, 4, 0, 1, 2]
    );
    assert_eq!(run_order(&plan(vec![vec![2], vec![2], vec![]])), [2, 0, 1]);
    assert_eq!(run_order(&plan(vec![vec![], vec![0], vec![]])), [0, 1, 2]);
}

/// A 200 × 200 slide of `bg` with `fg` inside the disk of radius `r` about the centre, and the
/// plan of `spec` (TOML) on it.
fn slide_plan(bg: [u8; 3], fg: [u8; 3], r: f64, spec: &str) -> SegmentPlan {
    let n = 200usize;
    let rgb = (0..n * n)
        .flat_map(|i| {
            let (y, x) = ((i / n) as f64 - 100.0, (i % n) as f64 - 100.0);
            if x.hypot(y) <= r {
                fg
            } else {
                bg
            }
        })
        .collect();
    let image = Image {
        width: n as u32,
        height: n as u32,
        pixels: eyeforge_imageio::Pixels::Rgb8(rgb),
    };
    let spec = SegmentSpec::from_toml_str(spec).expect("a valid spec");
    let here = Path::new(".");
    plan(
        &spec,
        &here.join("spec.toml"),
        here,
        here.join("slice.png"),
        image,
    )
    .expect("a plan")
}

fn run_all(plan: &SegmentPlan) -> Segmentation {
    run(plan, &RunOptions::default(), &mut |_| ls::Control::Continue).expect("a segmentation")
}

#[test]
fn a_lens_that_runs_out_on_its_channel_is_segmented_on_another() {
    // The same grey level as the slide (Rec. 601: 0.299·160 + 0.587·70 + 0.114·118 ≈ 102),
    // far from it in colour: on `gray` the lens has no edge and its front runs to the frame.
    let plan = slide_plan(
        [100, 100, 100],
        [160, 70, 118],
        40.0,
        "image = \"slice.png\"\npx_per_mm = 20\n[[structure]]\nname = \"lens\"\nevolve = \"grow\"\nchannel = \"gray\"\ninit = { circle = [100, 100, 10] }\n",
    );
    let seg = run_all(&plan);
    let lens = seg.structure("lens").expect("the lens");
    assert_eq!(lens.channel, Channel::BackgroundDistance);
    let exact = std::f64::consts::PI * 40.0 * 40.0;
    let area = eyeforge_contour::enclosed_area(&lens.contours);
    assert!((area - exact).abs() / exact < 0.05, "{area} vs {exact}");
    assert!(
        lens.warnings
            .iter()
            .any(|w| w.contains("on gray the region ran out") && w.contains("background_distance")),
        "{:?}",
        lens.warnings
    );
}

#[test]
fn a_content_that_runs_out_everywhere_is_not_joined_to_the_cavity() {
    // An iris started outside the disk (the cavity) has no edge to stop at on any channel.
    let spec = "image = \"slice.png\"\npx_per_mm = 20\n\
        [[structure]]\nname = \"globe_inner\"\nevolve = \"grow\"\nchannel = \"background_distance\"\ncontains = [\"iris\"]\ninit = { circle = [100, 100, 10] }\n\
        [[structure]]\nname = \"iris\"\nevolve = \"grow\"\nchannel = \"gray\"\ninit = { circle = [20, 20, 6] }\n";
    let plan = slide_plan([100, 100, 100], [40, 40, 40], 50.0, spec);
    let seg = run_all(&plan);
    let iris = seg.structure("iris").expect("the iris");
    assert!(
        iris.warnings
            .iter()
            .any(|w| w.contains("on every other channel")),
        "{:?}",
        iris.warnings
    );
    let inner = seg.structure("globe_inner").expect("the cavity");
    let exact = std::f64::consts::PI * 50.0 * 50.0;
    let area = eyeforge_contour::enclosed_area(&inner.contours);
    assert!((area - exact).abs() / exact < 0.05, "{area} vs {exact}");
    assert!(
        inner
            .warnings
            .iter()
            .any(|w| w.contains("iris ran out of the globe")),
        "{:?}",
        inner.warnings
    );
}

/// `snap = true`: a stroke along the iris is joined by the proposal it lies on, whose
/// parameters fill the keys the spec leaves unset; the same stroke without `snap` stays a
/// stroke. On a slide with no eye the stroke stands alone, and the log says so.
#[test]
fn a_snapping_stroke_takes_the_proposal_it_lies_on() {
    let ph = eyeforge_phantom::generate(&eyeforge_phantom::PhantomParams {
        seed: 4,
        ..eyeforge_phantom::PhantomParams::default()
    })
    .unwrap();
    let shapes = crate::phantom::rough_shapes(&ph);
    let (_, stroke, _) = shapes
        .iter()
        .find(|s| s.0 == eyeforge_core::Structure::Iris)
        .unwrap();
    let spec_of = |snap: bool| SegmentSpec {
        image: "slice.png".into(),
        px_per_mm: None,
        max_pixels: None,
        ignore_orientation: false,
        defaults: Params::default(),
        structures: vec![crate::spec::StructureSpec {
            name: "iris".into(),
            init: crate::spec::OneOrMany::Many(stroke.clone()),
            evolve: Some(crate::spec::Evolve::Grow),
            contains: Vec::new(),
            params: Params::default(),
            snap,
        }],
    };
    let here = Path::new(".");
    let plan_of = |spec: &SegmentSpec, image: Image| {
        plan(
            spec,
            &here.join("spec.toml"),
            here,
            here.join("slice.png"),
            image,
        )
        .unwrap()
    };
    let image = crate::phantom::image_of(&ph);
    let count = |p: &SegmentPlan| {
        p.structures[0]
            .init
            .mask()
            .as_slice()
            .iter()
            .filter(|v| **v)
            .count()
    };
    let drawn = plan_of(&spec_of(false), image.clone());
    let snapped = plan_of(&spec_of(true), image);
    assert!(
        count(&snapped) > 2 * count(&drawn),
        "{} vs {}",
        count(&snapped),
        count(&drawn)
    );
    assert!(
        snapped.notes.iter().any(|n| n.contains("snapped")),
        "{:?}",
        snapped.notes
    );
    // The proposal's channel and smoothing, where the drawn start has the library's.
    assert_ne!(snapped.structures[0].channel, drawn.structures[0].channel);
    let blank = Image {
        width: 200,
        height: 200,
        pixels: eyeforge_imageio::Pixels::Rgb8(
            (0..200 * 200 * 3)
                .map(|i| if (i / 3) % 200 < 100 { 200 } else { 90 })
                .collect(),
        ),
    };
    let mut spec = spec_of(true);
    spec.structures[0].init =
        crate::spec::OneOrMany::Many(vec![crate::spec::InitShape::Circle([50.0, 50.0, 10.0])]);
    let alone = plan_of(&spec, blank.clone());
    assert!(
        alone.notes.iter().any(|n| n.contains("segmented alone")),
        "{:?}",
        alone.notes
    );
    spec.structures[0].snap = false;
    assert_eq!(count(&alone), count(&plan_of(&spec, blank)));
}
