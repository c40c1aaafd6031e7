//! Tests of the automatic initialisation: the raster steps on analytic masks, the proposal on
//! phantoms.

use super::*;

#[test]
fn distance_transform_is_exact_on_a_point_and_a_line() {
    let mut src = Grid2::new(7, 9, false);
    src[(3, 4)] = true;
    let d = distance_to(&src);
    assert_eq!(d[(3, 4)], 0.0);
    assert!((d[(0, 0)] - (9.0f32 + 16.0).sqrt()).abs() < 1e-6);
    assert!((d[(6, 8)] - (9.0f32 + 16.0).sqrt()).abs() < 1e-6);
    let line = Grid2::from_fn(5, 5, |_, c| c == 0);
    let d = distance_to(&line);
    for r in 0..5 {
        for c in 0..5 {
            assert_eq!(d[(r, c)], c as f32);
        }
    }
    assert!(distance_to(&Grid2::new(3, 3, false))[(1, 1)].is_infinite());
}

/// Against brute force on a scattered mask whose sides are no multiple of the column block.
#[test]
fn distance_transform_matches_brute_force() {
    let (rows, cols) = (23usize, 37usize);
    let src = Grid2::from_fn(rows, cols, |r, c| (r * 7 + c * 13) % 29 == 0);
    let d = distance_to(&src);
    for r in 0..rows {
        for c in 0..cols {
            let want = (0..rows)
                .flat_map(|i| (0..cols).map(move |j| (i, j)))
                .filter(|&(i, j)| src[(i, j)])
                .map(|(i, j)| {
                    ((i as f64 - r as f64).powi(2) + (j as f64 - c as f64).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                (f64::from(d[(r, c)]) - want).abs() < 1e-5,
                "({r}, {c}): {} vs {want}",
                d[(r, c)]
            );
        }
    }
}

#[test]
fn holes_are_filled_and_components_counted() {
    // A ring with a hole, and a separate dot.
    let ring = Grid2::from_fn(20, 20, |r, c| {
        let d = ((r as f64 - 8.0).powi(2) + (c as f64 - 8.0).powi(2)).sqrt();
        (4.0..6.0).contains(&d) || (r == 17 && c == 17)
    });
    let (_, sizes) = label(&ring, true);
    assert_eq!(sizes.len(), 3);
    let filled = fill_holes(&ring);
    assert!(filled[(8, 8)] && !ring[(8, 8)]);
    assert!(!filled[(0, 0)]);
}

/// A drawn eye: a pink ring on a grey slide around a pale cavity, a pink lens island at its
/// top: the globe, the lens, the axis (vertical, posterior down) and the wall thickness
/// are found, and the scale is estimated from the size.
#[test]
fn a_drawn_eye_is_found() {
    let (w, h) = (300usize, 320usize);
    let (cx, cy, ro, ri) = (150.0, 170.0, 120.0, 110.0);
    let mut rgb = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
            let lens = ((x as f64 - cx) / 40.0).powi(2) + ((y as f64 - 85.0) / 16.0).powi(2) <= 1.0;
            let px = if (ri..=ro).contains(&d) || lens {
                [220, 120, 170]
            } else {
                [235, 235, 235]
            };
            rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&px);
        }
    }
    let img = Image {
        width: w as u32,
        height: h as u32,
        pixels: eyeforge_imageio::Pixels::Rgb8(rgb),
    };
    let a = auto_init(&img, None).unwrap();
    assert!((a.axis_point[0] - 150.0).abs() < 2.0, "{:?}", a.axis_point);
    assert!((a.axis_point[1] - 85.0).abs() < 2.0, "{:?}", a.axis_point);
    assert!(a.axis_direction[1] > 0.99, "{:?}", a.axis_direction);
    assert!(
        (a.globe_diameter_px - 240.0).abs() < 8.0,
        "{}",
        a.globe_diameter_px
    );
    assert!(
        (a.wall_thickness_px - 10.0).abs() < 2.0,
        "{}",
        a.wall_thickness_px
    );
    assert!(a.scale_estimated);
    assert!((a.px_per_mm - 10.0).abs() < 0.4);
    let names: Vec<&str> = a.structures.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(&names[..3], &["globe_outer", "globe_inner", "lens"]);
    // The lens's initial region lies inside the lens.
    for p in &a.points("lens")[0] {
        let e = ((p.x - cx) / 40.0).powi(2) + ((p.y - 85.0) / 16.0).powi(2);
        assert!(e < 1.0, "{p:?}");
    }
}

#[test]
fn blank_and_ring_without_lens_are_refused() {
    let img = |f: &dyn Fn(usize, usize) -> u8| Image {
        width: 200,
        height: 200,
        pixels: eyeforge_imageio::Pixels::Gray8(
            (0..200 * 200).map(|i| f(i % 200, i / 200)).collect(),
        ),
    };
    assert!(matches!(
        auto_init(&img(&|_, _| 200), None),
        Err(InitError::Blank)
    ));
    let ring = |x: usize, y: usize| {
        let d = ((x as f64 - 100.0).powi(2) + (y as f64 - 100.0).powi(2)).sqrt();
        if (60.0..70.0).contains(&d) {
            40
        } else {
            200
        }
    };
    assert!(matches!(
        auto_init(&img(&ring), None),
        Err(InitError::NoLens)
    ));
    let bar = |x: usize, _y: usize| if (80..120).contains(&x) { 40 } else { 200 };
    assert!(matches!(
        auto_init(&img(&bar), None),
        Err(InitError::NoGlobe)
    ));
}

/// A phone's photograph (corners a third darker, a colour cast, JPEG) of a stained and of
/// a frozen section: the globe is found, its size within 5 % of the truth's (before the
/// vignette was modelled both were "blank"; modelled in pass 1 only, seed 42's globe came
/// out 15 % too small).
#[test]
fn a_phone_photograph_is_read() {
    use eyeforge_phantom::{Camera, PhantomParams, Style};
    for (seed, style) in [(42, Style::Histology), (47, Style::Cryosection)] {
        let ph = eyeforge_phantom::generate(&PhantomParams {
            seed,
            style,
            camera: Camera::Phone,
            ..PhantomParams::default()
        })
        .unwrap();
        let img = crate::phantom::image_of(&ph);
        let a = auto_init(&img, None).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let truth_px = ph.truth.measurements.equatorial_diameter * ph.truth.px_per_mm;
        let rel = a.globe_diameter_px / truth_px - 1.0;
        assert!(
            rel.abs() < 0.05,
            "seed {seed}: {:.0} px, truth {truth_px:.0} px",
            a.globe_diameter_px
        );
    }
}

/// Pale walls: a frozen section's ivory sclera on its blue-grey slide, whose lens and uvea are
/// far darker (Otsu's split then lies above the wall, and pass 1 boxed the lens alone), and a
/// thin torn one, whose wall differs from the slide mainly in hue. Each was "no globe found"
/// before the retries; now the globe is found, its size within 10 % of the truth's (seed 37's
/// outline takes in the muscle on its wall: 513 px against 478), and the notes say how.
#[test]
fn a_pale_wall_is_found_by_the_retries() {
    use eyeforge_phantom::{Damage, PhantomParams, Style};
    let cases = [
        PhantomParams {
            seed: 37,
            style: Style::Cryosection,
            jpeg_quality: Some(85),
            damage: Damage {
                lens_tilt: true,
                lens_cracks: true,
                ..Damage::default()
            },
            ..PhantomParams::default()
        },
        PhantomParams {
            seed: 46,
            style: Style::Cryosection,
            section_thickness: Some(0.5),
            damage: Damage {
                lens_tilt: true,
                wall_tear: true,
                ..Damage::default()
            },
            ..PhantomParams::default()
        },
    ];
    for p in cases {
        let ph = eyeforge_phantom::generate(&p).unwrap();
        let img = crate::phantom::image_of(&ph);
        let a = auto_init(&img, None).unwrap_or_else(|e| panic!("seed {}: {e}", p.seed));
        let truth_px = ph.truth.measurements.equatorial_diameter * ph.truth.px_per_mm;
        let rel = a.globe_diameter_px / truth_px - 1.0;
        assert!(
            rel.abs() < 0.10,
            "seed {}: {:.0} px, truth {truth_px:.0} px",
            p.seed,
            a.globe_diameter_px
        );
        assert!(
            a.notes
                .iter()
                .any(|n| n.contains("noise level") || n.contains("per channel")),
            "seed {}: {:?}",
            p.seed,
            a.notes
        );
        assert_eq!(a.structures.len(), 5, "seed {}", p.seed);
    }
}

/// Share of the pixels inside `polygons` (even-odd) whose truth label is one of `labels`.
fn share_in(polygons: &[Vec<Point2>], ph: &eyeforge_phantom::Phantom, labels: &[u8]) -> f64 {
    let inside = |x: f64, y: f64, poly: &[Point2]| {
        let mut odd = false;
        for (i, a) in poly.iter().enumerate() {
            let b = poly[(i + 1) % poly.len()];
            if (a.y > y) != (b.y > y) && x < a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y) {
                odd = !odd;
            }
        }
        odd
    };
    let (mut hit, mut all) = (0usize, 0usize);
    for poly in polygons {
        let x0 = poly
            .iter()
            .map(|p| p.x)
            .fold(f64::INFINITY, f64::min)
            .floor() as usize;
        let x1 = poly.iter().map(|p| p.x).fold(0.0, f64::max).ceil() as usize;
        let y0 = poly
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min)
            .floor() as usize;
        let y1 = poly.iter().map(|p| p.y).fold(0.0, f64::max).ceil() as usize;
        for y in y0..=y1.min(ph.height as usize - 1) {
            for x in x0..=x1.min(ph.width as usize - 1) {
                if inside(x as f64, y as f64, poly) {
                    all += 1;
                    if labels.contains(&ph.labels[(y, x)]) {
                        hit += 1;
                    }
                }
            }
        }
    }
    hit as f64 / all.max(1) as f64
}

/// A frozen section whose cornea is thicker than its sclera (seed 7 of the benches): the back
/// of the cornea lies as deep as the uvea. Before the iris had to hang free in the aqueous and
/// the ciliary body to be darker than the wall over it, both proposals lay on the cornea
/// (their level sets then took the whole cornea, and the model had none).
#[test]
fn the_back_of_a_thick_cornea_is_neither_iris_nor_ciliary_body() {
    use eyeforge_phantom::{Damage, PhantomParams, Style};
    let ph = eyeforge_phantom::generate(&PhantomParams {
        seed: 7,
        style: Style::Cryosection,
        damage: Damage {
            lens_tilt: true,
            lens_cracks: true,
            retina_fold: true,
            ..Damage::default()
        },
        ..PhantomParams::default()
    })
    .unwrap();
    let img = crate::phantom::image_of(&ph);
    let a = auto_init(&img, None).unwrap();
    let label = |name: &str| {
        ph.truth
            .legend
            .iter()
            .find(|l| l.name.as_str() == name)
            .map(|l| l.label)
            .unwrap()
    };
    let (cornea, iris, ciliary) = (label("cornea"), label("iris"), label("ciliary_body"));
    let in_iris = share_in(&a.points("iris"), &ph, &[iris]);
    assert!(in_iris > 0.8, "{in_iris}");
    let on_cornea = share_in(&a.points("ciliary_body"), &ph, &[cornea]);
    assert!(on_cornea < 0.05, "{on_cornea}");
    let in_ciliary = share_in(&a.points("ciliary_body"), &ph, &[ciliary]);
    assert!(in_ciliary > 0.5, "{in_ciliary}");
}

/// A stroke a person draws along the middle of the iris (the rough bench's) takes the
/// proposal it lies on, which runs the iris's length; a circle in the vitreous takes none.
#[test]
fn a_stroke_on_the_iris_takes_the_proposal_it_lies_on() {
    let ph = eyeforge_phantom::generate(&eyeforge_phantom::PhantomParams {
        seed: 4,
        ..eyeforge_phantom::PhantomParams::default()
    })
    .unwrap();
    let a = auto_init(&crate::phantom::image_of(&ph), None).unwrap();
    let (rows, cols) = (ph.height as usize, ph.width as usize);
    let shapes = crate::phantom::rough_shapes(&ph);
    let shape = |s: Structure| shapes.iter().find(|x| x.0 == s).unwrap().1.clone();
    let stroke = shape(Structure::Iris);
    let snapped = a.snap(Structure::Iris, &stroke, rows, cols).unwrap();
    assert_eq!(snapped[..stroke.len()], stroke[..]);
    let polys = |v: &[InitShape]| -> Vec<Vec<Point2>> {
        v.iter()
            .filter_map(|s| match s {
                InitShape::Polygon(p) => Some(p.iter().map(|q| Point2::new(q[0], q[1])).collect()),
                _ => None,
            })
            .collect()
    };
    let area =
        |p: &[Vec<Point2>]| -> f64 { p.iter().map(|p| eyeforge_core::signed_area(p).abs()).sum() };
    let added = polys(&snapped[stroke.len()..]);
    assert!(!added.is_empty());
    let iris = ph
        .truth
        .legend
        .iter()
        .find(|l| l.name.as_str() == "iris")
        .unwrap()
        .label;
    let in_iris = share_in(&added, &ph, &[iris]);
    assert!(in_iris > 0.8, "{in_iris}");
    let (a_added, a_stroke) = (area(&added), area(&polys(&stroke)));
    assert!(a_added > 1.5 * a_stroke, "{a_added} vs {a_stroke}");
    let vitreous = shape(Structure::GlobeInner);
    let Some(InitShape::Circle([cx, cy, _])) = vitreous.first() else {
        panic!("the rough cavity start is a circle: {vitreous:?}")
    };
    let click = [InitShape::Circle([*cx, *cy, 10.0])];
    assert!(a.snap(Structure::Iris, &click, rows, cols).is_none());
}
