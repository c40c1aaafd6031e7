//! Random valid (and invalid) inputs never panic; results keep their invariants.

use eyeforge_core::Point2;
use eyeforge_geometry::{
    arc_length_weights, feature_points, nearest_on_polyline, pappus_volume, pca_axis,
    refine_axis_by_symmetry, revolve_region, CubicSpline2, EndCondition, GeometryError,
};
use proptest::prelude::*;

fn point() -> impl Strategy<Value = Point2> {
    prop_oneof![
        8 => (-1e3..1e3f64, -1e3..1e3f64).prop_map(|(x, y)| Point2::new(x, y)),
        1 => (-3i32..3, -3i32..3).prop_map(|(x, y)| Point2::new(x as f64, y as f64)),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, 0.0, 1e300]).prop_map(|v| Point2::new(v, 1.0)),
    ]
}

/// Star-shaped polygon about `(cr, cz)`: `n` vertices at increasing angles with radii in
/// `[0.2, 1] · scale`. With `half`, the centre is on the axis and the angles span the right half
/// only, closed by the axis edge.
fn star(half: bool) -> impl Strategy<Value = Vec<Point2>> {
    (
        3usize..40,
        prop::collection::vec((0.0..1.0f64, 0.2..1.0f64), 40),
        0.1..50.0f64,
        -20.0..20.0f64,
        1.0..3.0f64,
    )
        .prop_map(move |(n, raw, scale, cz, offset)| {
            let mut ang: Vec<f64> = raw[..n].iter().map(|a| a.0).collect();
            ang.sort_by(f64::total_cmp);
            ang.dedup();
            let rad: Vec<f64> = raw[..ang.len()].iter().map(|a| a.1 * scale).collect();
            if half {
                let mut pts = vec![Point2::new(0.0, cz - scale)];
                for (a, r) in ang.iter().zip(&rad) {
                    let th =
                        -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * (0.02 + 0.96 * a);
                    pts.push(Point2::new(r * th.cos(), cz + r * th.sin()));
                }
                pts.push(Point2::new(0.0, cz + scale));
                pts
            } else {
                // Jittered angles keep every angular gap below π, so the star is simple.
                let cr = offset * scale;
                let m = ang.len() as f64;
                raw[..ang.len()]
                    .iter()
                    .zip(&rad)
                    .enumerate()
                    .map(|(k, (a, r))| {
                        let th = std::f64::consts::TAU * (k as f64 + 0.4 * a.0) / m;
                        Point2::new(cr + r * th.cos(), cz + r * th.sin())
                    })
                    .collect()
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn pca_never_panics(pts in prop::collection::vec(point(), 0..30), w in prop::collection::vec(-1.0..5.0f64, 0..30)) {
        let weights = (w.len() == pts.len()).then_some(&w[..]);
        if let Ok(p) = pca_axis(&pts, weights) {
            prop_assert!((p.major.norm() - 1.0).abs() < 1e-9);
            prop_assert!(p.eigenvalues[0] >= p.eigenvalues[1]);
            prop_assert!(p.centroid.x.is_finite() && p.centroid.y.is_finite());
        }
        let _ = arc_length_weights(&pts);
    }

    #[test]
    fn spline_never_panics_and_interpolates(pts in prop::collection::vec(point(), 0..25), clamp in any::<bool>()) {
        let end = if clamp { EndCondition::unit_tangent(eyeforge_core::Vector2::new(1.0, 0.5)) } else { EndCondition::Natural };
        match CubicSpline2::interpolate(&pts, end, EndCondition::Natural) {
            Ok(s) => {
                for (t, p) in s.knots().iter().zip(&pts) {
                    prop_assert_eq!(s.eval(*t), *p);
                }
                let len = s.length();
                prop_assert!(len.is_finite() && len >= 0.0);
                let (t0, t1) = s.t_range();
                let _ = s.eval((t0 + t1) * 0.5);
                let _ = s.derivative(f64::NAN);
                let sample = s.sample(len / 50.0 + 1e-9);
                prop_assert_eq!(sample[0], pts[0]);
                prop_assert_eq!(*sample.last().unwrap(), *pts.last().unwrap());
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn revolve_random_star_regions(region in star(false), segments in 3usize..40) {
        check_revolve(&region, segments, 0)?;
    }

    #[test]
    fn revolve_random_half_stars_on_the_axis(region in star(true), segments in 3usize..40) {
        check_revolve(&region, segments, 2)?;
    }

    #[test]
    fn revolve_arbitrary_polygons_never_panic(region in prop::collection::vec(point(), 0..12), segments in 0usize..12) {
        if let Ok(mesh) = revolve_region(&region, segments) {
            prop_assert!(mesh.check_closed_manifold().is_ok());
            prop_assert!(mesh.volume() > 0.0);
        }
    }

    #[test]
    fn feature_points_invariants(pts in prop::collection::vec(point(), 0..60), closed in any::<bool>(), tol in prop_oneof![0.0..20.0f64, Just(f64::NAN), Just(-1.0)]) {
        let idx = feature_points(&pts, closed, tol);
        prop_assert!(idx.windows(2).all(|w| w[0] < w[1]));
        prop_assert!(idx.iter().all(|&i| i < pts.len()));
        if !closed && !pts.is_empty() {
            prop_assert_eq!(idx[0], 0);
            prop_assert_eq!(*idx.last().unwrap(), pts.len() - 1);
        }
        let finite = pts.iter().all(|p| p.x.is_finite() && p.y.is_finite() && p.x.abs() < 1e10);
        if finite && tol >= 0.0 && pts.len() >= 2 {
            let sub: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
            for p in &pts {
                let d = nearest_on_polyline(*p, &sub, closed).unwrap().distance;
                prop_assert!(d <= tol + 1e-9, "deviation {} > tol {}", d, tol);
            }
        }
    }

    #[test]
    fn refine_never_panics(pts in prop::collection::vec(point(), 0..20), a in -10.0..10.0f64, s in -10.0..10.0f64) {
        let axis = eyeforge_geometry::Axis::new(Point2::new(1.0, 2.0), eyeforge_core::Vector2::new(0.3, 1.0)).unwrap();
        let (out, r) = refine_axis_by_symmetry(&axis, &[pts], a, s);
        prop_assert!((out.direction.norm() - 1.0).abs() < 1e-9);
        prop_assert!(r.is_nan() || r >= 0.0);
    }
}

fn check_revolve(region: &[Point2], segments: usize, euler: i64) -> Result<(), TestCaseError> {
    match revolve_region(region, segments) {
        Ok(mesh) => {
            let t = mesh
                .check_closed_manifold()
                .map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(t.euler_characteristic, euler);
            prop_assert_eq!(t.components, 1);
            let n = segments as f64;
            let factor = n * (std::f64::consts::TAU / n).sin() / std::f64::consts::TAU;
            let want = factor * pappus_volume(region);
            prop_assert!(
                (mesh.volume() - want).abs() <= 1e-9 * want,
                "{} vs {}",
                mesh.volume(),
                want
            );
        }
        // Star-shaped polygons are simple; only a (measure-zero) flat star could fail.
        Err(GeometryError::ZeroArea) => {}
        Err(e) => return Err(TestCaseError::fail(format!("unexpected error {e}"))),
    }
    Ok(())
}
