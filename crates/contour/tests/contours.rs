//! Marching squares on analytic and random level sets.

use std::f64::consts::PI;

use eyeforge_contour::metrics::boundary_distance;
use eyeforge_contour::{
    enclosed_area, inside_mask, resample_closed, simplify, zero_contours, Contour, Grid2, Point2,
};
use proptest::prelude::*;

fn sdf(rows: usize, cols: usize, f: impl Fn(f64, f64) -> f64) -> Grid2<f32> {
    Grid2::from_fn(rows, cols, |r, c| f(c as f64, r as f64) as f32)
}

fn disk(cx: f64, cy: f64, r: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - r
}

/// Each closed polyline's steps (closing step included) stay within one grid cell.
fn assert_closed(c: &Contour) {
    let n = c.points.len();
    assert!(n >= 3, "{n} points");
    for i in 0..n {
        let (p, q) = (c.points[i], c.points[(i + 1) % n]);
        let d = (q - p).norm();
        assert!(
            d > 0.0 && d <= 2f64.sqrt() + 1e-9,
            "step {i}: {p:?} → {q:?}"
        );
    }
}

#[test]
fn circle_is_accurate() {
    let (cx, cy, r) = (40.37, 38.81, 20.3);
    let phi = sdf(80, 84, disk(cx, cy, r));
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 1);
    let c = &cs[0];
    assert!(!c.hole);
    assert_closed(c);
    for p in &c.points {
        let e = ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt() - r;
        assert!(e.abs() < 0.02, "{p:?} is {e} px off");
    }
    let area = enclosed_area(&cs);
    let exact = PI * r * r;
    assert!(area > 0.0);
    assert!((area - exact).abs() / exact < 0.005, "{area} vs {exact}");
    assert!(c.points.len() > 100);
}

#[test]
fn outer_boundary_is_counter_clockwise_in_xy() {
    // In (x, y) with y down, counter-clockwise means: going from the rightmost point the
    // next points have *larger* y (downwards on screen = clockwise on screen)… as numbers,
    // the shoelace sum is positive.
    let cs = zero_contours(&sdf(40, 40, disk(20.0, 20.0, 10.0)));
    let pts = &cs[0].points;
    let i = (0..pts.len())
        .max_by(|&a, &b| pts[a].x.total_cmp(&pts[b].x))
        .unwrap();
    let next = pts[(i + 1) % pts.len()];
    assert!(
        next.y > pts[i].y,
        "from the rightmost point the contour goes towards +y"
    );
    assert!(eyeforge_core::signed_area(pts) > 0.0);
}

#[test]
fn annulus_has_outer_and_hole() {
    let (cx, cy) = (30.4, 29.6);
    let phi = sdf(60, 60, move |x, y| {
        let d = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
        (d - 20.0).max(8.0 - d)
    });
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 2);
    assert!(!cs[0].hole && cs[0].signed_area() > 0.0);
    assert!(cs[1].hole && cs[1].signed_area() < 0.0);
    assert!((cs[0].signed_area() - PI * 400.0).abs() / (PI * 400.0) < 0.005);
    assert!((cs[1].signed_area() + PI * 64.0).abs() / (PI * 64.0) < 0.01);
    let exact = PI * (400.0 - 64.0);
    assert!((enclosed_area(&cs) - exact).abs() / exact < 0.005);
    let m = inside_mask(60, 60, &cs);
    assert!(!m[(30, 30)] && m[(30, 45)] && !m[(30, 55)]);
}

#[test]
fn region_touching_the_border_closes_on_the_image_edge() {
    // Half plane x < 5.3 on a 8×10 grid: exactly the rectangle [−0.5, 5.3] × [−0.5, 7.5].
    let phi = sdf(8, 10, |x, _| x - 5.3);
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 1);
    assert_closed(&cs[0]);
    assert!(
        (enclosed_area(&cs) - 5.8 * 8.0).abs() < 1e-5,
        "{}",
        enclosed_area(&cs)
    );
    for p in &cs[0].points {
        let on = p.x == -0.5 || p.y == -0.5 || p.y == 7.5 || (p.x - 5.3).abs() < 1e-5;
        assert!(on, "{p:?}");
    }
    assert!(
        cs[0].points.contains(&Point2::new(-0.5, -0.5)),
        "goes round the image corner"
    );

    // A disk cut by the left border.
    let phi = sdf(60, 60, disk(2.2, 30.5, 10.0));
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 1);
    assert!(!cs[0].hole);
    assert_closed(&cs[0]);
    assert!(cs[0].points.iter().all(|p| p.x >= -0.5));
    assert!(cs[0].points.iter().filter(|p| p.x == -0.5).count() >= 10);
    // Area of the disk right of x = −0.5.
    let (r, d) = (10.0f64, 2.7f64);
    let cut = r * r * (d / r).acos() - d * (r * r - d * d).sqrt();
    let exact = PI * r * r - cut;
    assert!(
        (enclosed_area(&cs) - exact).abs() / exact < 0.02,
        "{} vs {exact}",
        enclosed_area(&cs)
    );
}

#[test]
fn two_disjoint_disks() {
    let (a, b) = (disk(15.5, 20.2, 9.0), disk(45.1, 22.7, 6.0));
    let phi = sdf(40, 60, move |x, y| a(x, y).min(b(x, y)));
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 2);
    assert!(cs.iter().all(|c| !c.hole && c.signed_area() > 0.0));
    assert!(
        (cs[0].signed_area() - PI * 81.0).abs() < 1.0,
        "larger first"
    );
    assert!((cs[1].signed_area() - PI * 36.0).abs() < 1.0);
    assert!(cs[0].points.iter().all(|p| p.x < 30.0) && cs[1].points.iter().all(|p| p.x > 30.0));
}

fn checker(offset: f32) -> Grid2<f32> {
    Grid2::from_fn(4, 4, |r, c| {
        if (r + c) % 2 == 0 {
            -1.0 + offset
        } else {
            1.0 + offset
        }
    })
}

#[test]
fn checkerboard_with_zero_centres_separates() {
    // Every interior cell is a saddle with centre mean 0, which is not < 0: the inside
    // pixels stay separate. 8 inside pixels → 8 contours. Interior pixels are diamonds of
    // area 0.5; a pixel on the image edge also owns the half-cell band between its centre and
    // the edge line, split at the crossings (x ± 0.5): 0.25 + 0.5 = 0.75; the two image-corner
    // pixels own their corner quarter too: 0.125 + 0.75 = 0.875.
    let cs = zero_contours(&checker(0.0));
    assert_eq!(cs.len(), 8);
    assert!(cs.iter().all(|c| !c.hole));
    let areas: Vec<f64> = cs.iter().map(Contour::signed_area).collect();
    let expect = [0.875, 0.875, 0.75, 0.75, 0.75, 0.75, 0.5, 0.5];
    assert!(
        areas.iter().zip(expect).all(|(a, e)| (a - e).abs() < 1e-12),
        "{areas:?}"
    );
    assert!((enclosed_area(&cs) - 5.75).abs() < 1e-12);
    // Deterministic: the same input gives the same output, point for point.
    assert_eq!(zero_contours(&checker(0.0)), cs);
    // The corner pixel (0, 0) comes first (ties keep scan order).
    assert!(cs[0].points.contains(&Point2::new(-0.5, -0.5)));
}

#[test]
fn checkerboard_with_negative_centres_joins() {
    // Values −1.5 / +0.5: centre means are −0.5 < 0, so inside pixels join diagonally into
    // one region; the two interior outside pixels, (1, 2) and (2, 1), become holes: diamonds
    // with crossings 0.25 px from their centres (area 0.125).
    let phi = checker(-0.5);
    let cs = zero_contours(&phi);
    assert_eq!(cs.len(), 3, "{cs:?}");
    assert!(!cs[0].hole);
    for h in &cs[1..] {
        assert!(h.hole);
        assert!(
            (h.signed_area() + 0.125).abs() < 1e-12,
            "{}",
            h.signed_area()
        );
    }
    let m = inside_mask(4, 4, &cs);
    for r in 0..4 {
        for c in 0..4 {
            assert_eq!(m[(r, c)], phi[(r, c)] < 0.0, "({r}, {c})");
        }
    }
}

#[test]
fn contours_serialize() {
    let cs = zero_contours(&sdf(20, 20, disk(10.0, 10.0, 4.0)));
    let json = serde_json::to_string(&cs).unwrap();
    let back: Vec<Contour> = serde_json::from_str(&json).unwrap();
    assert_eq!(back.len(), cs.len());
    for (b, c) in back.iter().zip(&cs) {
        assert_eq!(b.hole, c.hole);
        assert_eq!(b.points.len(), c.points.len());
        assert!(b
            .points
            .iter()
            .zip(&c.points)
            .all(|(p, q)| (p - q).norm() < 1e-12));
    }
    assert!(json.contains("\"hole\":false"));
}

#[test]
fn mask_of_a_smooth_random_field_matches_exactly() {
    let phi = sdf(120, 140, |x, y| {
        (x * 0.21).sin() + (y * 0.17 + 1.0).cos() * 0.8 + (0.05 * x * y).sin() * 0.3 + 0.1
    });
    let cs = zero_contours(&phi);
    assert!(cs.len() > 5);
    assert!(cs.iter().any(|c| c.hole));
    let m = inside_mask(120, 140, &cs);
    let wrong = (0..120)
        .flat_map(|r| (0..140).map(move |c| (r, c)))
        .filter(|&(r, c)| m[(r, c)] != (phi[(r, c)] < 0.0))
        .count();
    assert_eq!(wrong, 0);
}

#[test]
fn simplify_and_resample_a_contour() {
    let (cx, cy, r) = (50.2, 49.7, 30.0);
    let cs = zero_contours(&sdf(100, 100, disk(cx, cy, r)));
    let pts = &cs[0].points;
    let s = simplify(pts, 0.2);
    assert!(s.len() < pts.len() / 3, "{} of {}", s.len(), pts.len());
    let d = boundary_distance(std::slice::from_ref(pts), std::slice::from_ref(&s));
    assert!(d.hausdorff <= 0.2 + 1e-9, "{d:?}");
    let rs = resample_closed(pts, 0.5);
    let perim: f64 = (0..pts.len())
        .map(|i| (pts[(i + 1) % pts.len()] - pts[i]).norm())
        .sum();
    assert_eq!(rs.len(), (perim / 0.5).ceil() as usize);
    assert!((perim - 2.0 * PI * r).abs() < 0.5, "{perim}");
    assert!((eyeforge_core::signed_area(&rs) - cs[0].signed_area()).abs() < 0.5);
}

#[test]
fn boundary_distance_is_fast_on_long_polylines() {
    // Two wiggly closed curves with 20 000 vertices each: bucket search, not O(n²).
    let curve = |n: usize, amp: f64| -> Vec<Point2> {
        (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / n as f64;
                let rad = 2000.0 + amp * (40.0 * t).sin();
                Point2::new(2500.0 + rad * t.cos(), 2500.0 + rad * t.sin())
            })
            .collect()
    };
    let a = vec![curve(20_000, 5.0)];
    let b = vec![curve(20_000, 5.5)];
    let t0 = std::time::Instant::now();
    let d = boundary_distance(&a, &b);
    let dt = t0.elapsed();
    // Radial offset 0.5 |sin 40t|: mean ≈ 0.5 · 2/π.
    assert!((d.mean - 1.0 / PI).abs() < 0.03, "{d:?}");
    assert!((d.hausdorff - 0.5).abs() < 0.05, "{d:?}");
    assert!(dt.as_secs_f64() < 20.0, "{dt:?}");
}

/// Random φ grids: small shapes, values in −1..1 with some exact zeros.
fn grid_strategy(values: BoxedStrategy<f32>) -> impl Strategy<Value = Grid2<f32>> {
    (1usize..12, 1usize..12).prop_flat_map(move |(rows, cols)| {
        prop::collection::vec(values.clone(), rows * cols)
            .prop_map(move |v| Grid2::from_vec(rows, cols, v).unwrap())
    })
}

fn any_values() -> BoxedStrategy<f32> {
    prop_oneof![4 => -1.0f32..1.0, 1 => Just(0.0f32), 1 => prop::sample::select(vec![-1.0f32, 1.0])]
        .boxed()
}

/// Values bounded away from zero, so that no crossing falls on a sample.
fn clear_values() -> BoxedStrategy<f32> {
    prop_oneof![-1.0f32..-0.01, 0.01f32..1.0].boxed()
}

fn check_invariants(phi: &Grid2<f32>) -> (Grid2<bool>, Vec<Contour>) {
    let (rows, cols) = phi.shape();
    let cs = zero_contours(phi);
    let mut total_abs = 0.0;
    for c in &cs {
        assert_closed(c);
        let a = c.signed_area();
        assert!(a.is_finite());
        assert_eq!(c.hole, a < 0.0);
        total_abs += a.abs();
        for p in &c.points {
            assert!(
                p.x >= -0.5 && p.x <= cols as f64 - 0.5 && p.y >= -0.5 && p.y <= rows as f64 - 0.5,
                "{p:?}"
            );
        }
    }
    assert!(total_abs.is_finite());
    let area = enclosed_area(&cs);
    assert!(
        area >= -1e-9 && area <= (rows * cols) as f64 + 1e-9,
        "{area}"
    );
    for w in cs.windows(2) {
        assert!(w[0].signed_area().abs() >= w[1].signed_area().abs());
    }
    (inside_mask(rows, cols, &cs), cs)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// Pixels whose in-grid 4-neighbours all have the pixel's own class (φ < 0 or not) are
    /// away from every crossing, so the mask must agree with φ < 0 there exactly.
    #[test]
    fn random_grids_stable_pixels_agree(phi in grid_strategy(any_values())) {
        let (rows, cols) = phi.shape();
        let (mask, _) = check_invariants(&phi);
        let inside = |r: usize, c: usize| phi[(r, c)] < 0.0;
        for r in 0..rows {
            for c in 0..cols {
                let me = inside(r, c);
                let stable = [(r.wrapping_sub(1), c), (r + 1, c), (r, c.wrapping_sub(1)), (r, c + 1)]
                    .iter()
                    .filter(|&&(i, j)| i < rows && j < cols)
                    .all(|&(i, j)| inside(i, j) == me);
                if stable {
                    prop_assert_eq!(mask[(r, c)], me, "pixel ({}, {})", r, c);
                }
            }
        }
    }

    /// With every |φ| ≥ 0.01 the crossings lie strictly between samples, and the mask
    /// reproduces φ < 0 on every pixel.
    #[test]
    fn random_grids_clear_of_zero_agree_everywhere(phi in grid_strategy(clear_values())) {
        let (rows, cols) = phi.shape();
        let (mask, _) = check_invariants(&phi);
        for r in 0..rows {
            for c in 0..cols {
                prop_assert_eq!(mask[(r, c)], phi[(r, c)] < 0.0, "pixel ({}, {})", r, c);
            }
        }
    }

    /// NaN, infinities and extreme values: no panic, finite points, consistent flags.
    #[test]
    fn hostile_values_do_not_panic(phi in grid_strategy(prop_oneof![
        Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(f32::MAX), Just(f32::MIN),
        Just(-0.0f32), Just(f32::MIN_POSITIVE), Just(-f32::MIN_POSITIVE), -1.0f32..1.0,
    ].boxed())) {
        let cs = zero_contours(&phi);
        for c in &cs {
            prop_assert!(c.points.len() >= 3);
            prop_assert!(c.points.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
            prop_assert_eq!(c.hole, c.signed_area() < 0.0);
        }
        let _ = inside_mask(phi.rows(), phi.cols(), &cs);
    }
}
