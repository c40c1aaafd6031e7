//! Closed-polyline simplification and resampling.

use eyeforge_core::Point2;

/// Upper bound on the number of points [`resample_closed`] returns; past it the spacing is
/// larger than requested (2^24 points is 4 200 km of boundary at 0.25 px).
pub const MAX_RESAMPLE_POINTS: usize = 1 << 24;

pub(crate) use eyeforge_core::nearest::segment_distance as point_segment_distance;

/// Douglas–Peucker simplification of a closed polyline (closing edge implied).
///
/// The polyline is split at its first point and at the vertex farthest from it; each of the
/// two chains is simplified so that every removed vertex lies within `tolerance` of the
/// segment that replaces it. When that leaves only the two anchors, the vertex farthest from
/// their chord is kept too, so a polygon with area stays a polygon (3 points). A tolerance
/// that is negative or NaN counts as 0 (only exactly collinear vertices are removed).
/// Fewer than 4 points, or all points equal: returned unchanged.
pub fn simplify(points: &[Point2], tolerance: f64) -> Vec<Point2> {
    let n = points.len();
    if n < 4 {
        return points.to_vec();
    }
    let tol = if tolerance > 0.0 { tolerance } else { 0.0 };
    let far = (1..n)
        .map(|i| (i, (points[i] - points[0]).norm_squared()))
        .fold(
            (0, 0.0),
            |best, (i, d)| if d > best.1 { (i, d) } else { best },
        );
    if far.1 <= 0.0 || far.1.is_nan() {
        return points.to_vec();
    }
    let k = far.0;
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[k] = true;
    // Chains as index ranges in the unrolled sequence 0..=n (index n is point 0 again).
    let at = |i: usize| points[i % n];
    let mut stack = vec![(0usize, k), (k, n)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (a, b) = (at(i), at(j));
        let (mut worst, mut dmax) = (i, -1.0);
        for m in i + 1..j {
            let d = point_segment_distance(at(m), a, b);
            if d > dmax {
                (worst, dmax) = (m, d);
            }
        }
        if dmax > tol {
            keep[worst % n] = true;
            stack.push((i, worst));
            stack.push((worst, j));
        }
    }
    if keep.iter().filter(|&&v| v).count() < 3 {
        let (a, b) = (points[0], points[k]);
        let (m, d) = (0..n)
            .map(|m| (m, point_segment_distance(points[m], a, b)))
            .fold(
                (0, 0.0),
                |best, (m, d)| if d > best.1 { (m, d) } else { best },
            );
        if d > 0.0 {
            keep[m] = true;
        }
    }
    points
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .map(|(p, _)| *p)
        .collect()
}

/// Resamples a closed polyline (closing edge implied) at equal arc-length spacing.
///
/// The perimeter `L` is divided into `m = max(3, ⌈L / spacing⌉)` equal steps (so the actual
/// spacing `L / m` is at most `spacing`, and capped by [`MAX_RESAMPLE_POINTS`]); the output
/// starts at `points[0]` and has `m` points. Returned unchanged: fewer than 2 points, a
/// perimeter that is zero or not finite, a `spacing` that is not a positive finite number.
pub fn resample_closed(points: &[Point2], spacing: f64) -> Vec<Point2> {
    let n = points.len();
    if n < 2 || !(spacing > 0.0 && spacing.is_finite()) {
        return points.to_vec();
    }
    let seg = |i: usize| (points[i], points[(i + 1) % n]);
    let perimeter: f64 = (0..n).map(|i| (seg(i).1 - seg(i).0).norm()).sum();
    if !(perimeter > 0.0 && perimeter.is_finite()) {
        return points.to_vec();
    }
    let m = (perimeter / spacing)
        .ceil()
        .clamp(3.0, MAX_RESAMPLE_POINTS as f64) as usize;
    let step = perimeter / m as f64;
    let mut out = Vec::with_capacity(m);
    let (mut i, mut s0) = (0usize, 0.0f64); // current segment and arc length at its start
    for k in 0..m {
        let s = k as f64 * step;
        let (mut a, mut b) = seg(i);
        let mut len = (b - a).norm();
        while s > s0 + len && i + 1 < n {
            s0 += len;
            i += 1;
            (a, b) = seg(i);
            len = (b - a).norm();
        }
        let t = if len > 0.0 {
            ((s - s0) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(a + (b - a) * t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<Point2> {
        // 10×10 square with extra vertices on its sides.
        let mut v = Vec::new();
        for i in 0..10 {
            v.push(Point2::new(f64::from(i), 0.0));
        }
        for i in 0..10 {
            v.push(Point2::new(10.0, f64::from(i)));
        }
        for i in 0..10 {
            v.push(Point2::new(f64::from(10 - i), 10.0));
        }
        for i in 0..10 {
            v.push(Point2::new(0.0, f64::from(10 - i)));
        }
        v
    }

    #[test]
    fn simplify_square_to_corners() {
        let s = simplify(&square(), 0.01);
        assert_eq!(
            s,
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(10.0, 0.0),
                Point2::new(10.0, 10.0),
                Point2::new(0.0, 10.0)
            ]
        );
        assert_eq!(
            simplify(&square(), -1.0).len(),
            4,
            "collinear points go even at tolerance 0"
        );
    }

    #[test]
    fn simplify_keeps_a_triangle() {
        let s = simplify(&square(), 1e9);
        assert_eq!(s.len(), 3);
        assert!(eyeforge_core::signed_area(&s).abs() > 10.0);
    }

    #[test]
    fn simplify_circle_within_tolerance() {
        let c: Vec<Point2> = (0..1000)
            .map(|k| {
                let t = std::f64::consts::TAU * f64::from(k) / 1000.0;
                Point2::new(30.0 * t.cos(), 30.0 * t.sin())
            })
            .collect();
        let s = simplify(&c, 0.1);
        assert!(s.len() < 100 && s.len() > 10, "{}", s.len());
        for p in &c {
            let d = (0..s.len())
                .map(|i| point_segment_distance(*p, s[i], s[(i + 1) % s.len()]))
                .fold(f64::INFINITY, f64::min);
            assert!(d <= 0.1 + 1e-12, "{d}");
        }
    }

    #[test]
    fn resample_square_evenly() {
        let sq = vec![
            Point2::new(0.0, 0.0),
            Point2::new(4.0, 0.0),
            Point2::new(4.0, 4.0),
            Point2::new(0.0, 4.0),
        ];
        let r = resample_closed(&sq, 0.3);
        assert_eq!(r.len(), 54); // ceil(16 / 0.3)
        let step = 16.0 / 54.0;
        for i in 0..r.len() {
            let d = (r[(i + 1) % r.len()] - r[i]).norm();
            // Steps across a corner are chords, shorter than the arc length.
            assert!(
                d <= step + 1e-9 && d >= step / 2f64.sqrt() - 1e-9,
                "{i}: {d}"
            );
        }
        assert_eq!(r[0], sq[0]);
        assert!((r[27] - Point2::new(4.0, 4.0)).norm() < 1e-9);
    }

    #[test]
    fn resample_degenerate_inputs() {
        let p = vec![Point2::new(1.0, 1.0)];
        assert_eq!(resample_closed(&p, 0.5), p);
        let same = vec![Point2::new(1.0, 1.0); 3];
        assert_eq!(resample_closed(&same, 0.5), same);
        let sq = vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0),
        ];
        assert_eq!(resample_closed(&sq, 0.0), sq);
        assert_eq!(resample_closed(&sq, f64::NAN), sq);
        assert_eq!(resample_closed(&sq, 100.0).len(), 3);
        assert_eq!(resample_closed(&sq, 1e-300).len(), MAX_RESAMPLE_POINTS);
        let nan = vec![
            Point2::new(f64::NAN, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0),
        ];
        assert_eq!(resample_closed(&nan, 0.1).len(), 3);
        assert_eq!(simplify(&[Point2::new(0.0, 0.0); 6], 1.0).len(), 6);
    }
}
