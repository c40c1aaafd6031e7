//! Feature points on contours and the snapping rules of Dai et al. (2010).
//!
//! # Algorithm
//!
//! In the paper the user picks feature points on each contour (corners where tissues meet,
//! the points where a profile reaches the axis) and the program snaps them: a pick near the
//! contour moves onto it, a pick near the axis moves to its perpendicular foot (Eq. 11–13). The
//! spline of Eq. 14 then runs through the feature points. [`feature_points`] proposes such
//! points automatically, in two steps:
//!
//! 1. **Corners** (curvature extrema). The discrete curvature at vertex `i` is measured by the
//!    turning angle over an arc-length window, `Θᵢ = Σ φⱼ` over the vertices `j` within arc
//!    distance `window` of `i`, where `φⱼ` is the exterior (turning) angle at `j`. Summing over
//!    the window smooths the pixel-step noise of segmentation contours; `Θᵢ / (2 · window)` is
//!    the mean curvature over the window. Each maximal run of vertices with `|Θ| ≥ min_turn` (one
//!    sign) is one corner, placed at the vertex where the run's turning (the positive part of
//!    `±φⱼ`) reaches half its total: the apex of a rounded corner, the vertex of a sharp one (the
//!    curvature extremum for a symmetric peak, and free of the ties a plateau of a constant
//!    curvature arc would cause).
//! 2. **Adaptive sampling**. Douglas–Peucker-style insertion between consecutive corners (and
//!    the endpoints of an open polyline): the vertex farthest from the chord is inserted while
//!    that distance exceeds `tol`. Every input vertex is then within `tol` of the polyline through
//!    the features, hence (distance to a segment is convex) every point of the input polyline is.
//!
//! # Limitations
//!
//! Two corners closer than about `window` merge into one (the sampling step then adds the
//! missing vertex when it matters at `tol`). A closed curve whose windowed turning exceeds the
//! threshold everywhere (a small circle) has no distinct corners and is sampled only.

use eyeforge_core::Point2;

use crate::axis::Axis;
use crate::nearest::{nearest_on_polyline, segment_distance};

/// Parameters of [`feature_points_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureParams {
    /// Maximum distance of the input from the polyline through the feature points (input units).
    pub tol: f64,
    /// Half-length of the arc-length window over which turning is summed (input units).
    pub window: f64,
    /// Minimum windowed turning, in degrees, for a corner.
    pub min_turn_deg: f64,
}

impl FeatureParams {
    /// Defaults for a tolerance: `window = max(4 · tol, 2 · median segment length)` (at least
    /// two segments on either side), `min_turn_deg = 30`. The median segment length is taken
    /// from `poly` (the polyline the parameters are meant for).
    pub fn from_tol(tol: f64, poly: &[Point2], closed: bool) -> Self {
        let mut seg: Vec<f64> = segment_lengths(poly, closed)
            .into_iter()
            .filter(|l| l.is_finite())
            .collect();
        seg.sort_by(f64::total_cmp);
        let median = seg.get(seg.len() / 2).copied().unwrap_or(0.0);
        Self {
            tol,
            window: (4.0 * tol).max(2.0 * median),
            min_turn_deg: 30.0,
        }
    }
}

fn segment_lengths(poly: &[Point2], closed: bool) -> Vec<f64> {
    let n = poly.len();
    let nseg = if n < 2 {
        0
    } else if closed {
        n
    } else {
        n - 1
    };
    (0..nseg)
        .map(|i| (poly[(i + 1) % n] - poly[i]).norm())
        .collect()
}

/// Feature points of an open or closed polyline with [`FeatureParams::from_tol`] defaults: corners
/// (curvature extrema of the windowed turning angle) plus Douglas–Peucker-style insertion so
/// that the polyline through the features deviates from the input by at most `tol`.
///
/// Returns sorted, distinct indices into `poly`; for an open polyline both endpoints are included.
/// See the [module documentation](self) for the algorithm. Never panics: an empty input gives an
/// empty list, a negative or NaN `tol` counts as 0, vertices with NaN coordinates are never
/// chosen as corners.
pub fn feature_points(poly: &[Point2], closed: bool, tol: f64) -> Vec<usize> {
    feature_points_with(poly, closed, &FeatureParams::from_tol(tol, poly, closed))
}

/// [`feature_points`] with explicit parameters.
pub fn feature_points_with(poly: &[Point2], closed: bool, params: &FeatureParams) -> Vec<usize> {
    let n = poly.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let tol = if params.tol.is_finite() {
        params.tol.max(0.0)
    } else {
        0.0
    };
    let mut seeds = corners(poly, closed, params);
    if !closed {
        seeds.push(0);
        seeds.push(n - 1);
    }
    seeds.sort_unstable();
    seeds.dedup();
    if closed && seeds.len() < 2 {
        let a = seeds.first().copied().unwrap_or(0);
        let far = (0..n)
            .filter(|&i| i != a)
            .max_by(|&i, &j| {
                (poly[i] - poly[a])
                    .norm()
                    .total_cmp(&(poly[j] - poly[a]).norm())
            })
            .unwrap_or(a);
        seeds = vec![a, far];
        seeds.sort_unstable();
        seeds.dedup();
    }
    let mut keep = vec![false; n];
    for &s in &seeds {
        keep[s] = true;
    }
    // Spans between consecutive seeds, in "unrolled" indices (b may exceed n for the closing span).
    let mut stack: Vec<(usize, usize)> = seeds.windows(2).map(|w| (w[0], w[1])).collect();
    if closed {
        let (first, last) = (seeds[0], seeds[seeds.len() - 1]);
        stack.push((last, first + n));
    }
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (pa, pb) = (poly[a % n], poly[b % n]);
        let mut best = (0.0, a);
        for k in (a + 1)..b {
            let d = segment_distance(poly[k % n], pa, pb);
            if d > best.0 {
                best = (d, k);
            }
        }
        if best.0 > tol {
            keep[best.1 % n] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// Corner indices (step 1 of the module algorithm).
fn corners(poly: &[Point2], closed: bool, params: &FeatureParams) -> Vec<usize> {
    let n = poly.len();
    let min_turn = params.min_turn_deg.to_radians();
    if !(min_turn.is_finite() && params.window.is_finite() && params.window >= 0.0) {
        return Vec::new();
    }
    let finite = |p: &Point2| p.x.is_finite() && p.y.is_finite();
    if !poly.iter().all(finite) {
        return Vec::new();
    }
    // Turning angle φ at each vertex, between the previous and next distinct points.
    let mut phi = vec![0.0; n];
    for (i, slot) in phi.iter_mut().enumerate() {
        let prev_same = if i > 0 {
            Some(i - 1)
        } else if closed {
            Some(n - 1)
        } else {
            None
        };
        if prev_same.is_some_and(|j| poly[j] == poly[i]) {
            continue; // a repeated vertex: its turn is counted once, at the first copy
        }
        let find = |step: isize| -> Option<usize> {
            let mut j = i as isize;
            for _ in 1..n {
                j += step;
                if !closed && (j < 0 || j >= n as isize) {
                    return None;
                }
                let k = j.rem_euclid(n as isize) as usize;
                if poly[k] != poly[i] {
                    return Some(k);
                }
            }
            None
        };
        if let (Some(p), Some(q)) = (find(-1), find(1)) {
            let (u, v) = (poly[i] - poly[p], poly[q] - poly[i]);
            *slot = u.perp(&v).atan2(u.dot(&v));
        }
    }
    // Arc positions and windowed sums via prefix sums over an unrolled copy.
    let seg = segment_lengths(poly, closed);
    let total: f64 = seg.iter().sum();
    if !(total > 0.0 && total.is_finite()) {
        return Vec::new();
    }
    let copies = if closed { 3 } else { 1 };
    let mut s = Vec::with_capacity(copies * n);
    let mut acc = if closed { -total } else { 0.0 };
    for c in 0..copies {
        for i in 0..n {
            s.push(acc);
            if i + 1 < n || c + 1 < copies {
                acc += seg.get(i).copied().unwrap_or(0.0);
            }
        }
    }
    let mut prefix = vec![0.0; copies * n + 1];
    for k in 0..copies * n {
        prefix[k + 1] = prefix[k] + phi[k % n];
    }
    let window = if closed {
        params.window.min(0.5 * total * (1.0 - 1e-9))
    } else {
        params.window
    };
    let offset = if closed { n } else { 0 };
    let theta: Vec<f64> = (0..n)
        .map(|i| {
            let si = s[i + offset];
            let lo = s.partition_point(|&x| x < si - window);
            let hi = s.partition_point(|&x| x <= si + window);
            prefix[hi] - prefix[lo]
        })
        .collect();
    let sign = |i: usize| {
        if theta[i] >= min_turn {
            1
        } else if theta[i] <= -min_turn {
            -1
        } else {
            0
        }
    };
    // Maximal runs of one non-zero sign; for a closed curve start at a run boundary.
    let start = if closed {
        match (0..n).find(|&i| sign(i) != sign((i + n - 1) % n)) {
            Some(i) => i,
            None => return Vec::new(), // uniform sign everywhere: no distinct corner
        }
    } else {
        0
    };
    let mut out = Vec::new();
    let mut k = 0;
    while k < n {
        let i0 = (start + k) % n;
        let sg = sign(i0);
        let mut len = 1;
        while k + len < n && sign((start + k + len) % n) == sg {
            len += 1;
        }
        if sg != 0 {
            let idx: Vec<usize> = (0..len).map(|m| (i0 + m) % n).collect();
            let mass: Vec<f64> = idx.iter().map(|&j| (sg as f64 * phi[j]).max(0.0)).collect();
            let half = 0.5 * mass.iter().sum::<f64>();
            let mut cum = 0.0;
            let mut pick = idx[len / 2];
            if half > 0.0 {
                for (m, &j) in idx.iter().enumerate() {
                    cum += mass[m];
                    if cum >= half {
                        pick = j;
                        break;
                    }
                }
            }
            out.push(pick);
        }
        k += len;
    }
    out
}

/// Snap rule of Dai et al. (2010): a picked point within `radius` of the polyline moves to the
/// nearest point on it (on a segment, not only at vertices; orthogonal projection as in
/// Eq. 11–13, clamped to the segment); a point farther away is kept as given (the user's
/// correction of a locally deformed contour). Returns the point and whether it snapped.
///
/// `closed` includes the segment from the last vertex to the first. An empty polyline, a NaN
/// point or a NaN radius never snaps. Use [`nearest_on_polyline`] to also get the segment index
/// (e.g. to split the contour there).
pub fn snap_to_polyline(p: Point2, poly: &[Point2], closed: bool, radius: f64) -> (Point2, bool) {
    match nearest_on_polyline(p, poly, closed) {
        Some(n) if n.distance <= radius => (n.point, true),
        _ => (p, false),
    }
}

/// Replaces every point within `axis_snap` of the axis (`|s| ≤ axis_snap`, see
/// [`Axis::to_axial`]) by its perpendicular foot ([`Axis::foot`], Dai et al. 2010, Eq. 11–13).
/// Returns the number of points that changed (points with `s == 0` exactly are left as they are).
///
/// The foot is on the axis up to rounding (`|s|` ~ 1e−16 of the coordinates); when converting a
/// snapped point to the model frame, set `r = 0` exactly.
pub fn snap_to_axis(points: &mut [Point2], axis: &Axis, axis_snap: f64) -> usize {
    let mut moved = 0;
    for p in points.iter_mut() {
        let s = axis.to_axial(*p).1;
        if s != 0.0 && s.abs() <= axis_snap {
            let f = axis.foot(*p);
            if f != *p {
                *p = f;
                moved += 1;
            }
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_core::Vector2;

    /// Square of half-side `h` centred at the origin with corners rounded to radius `rho`,
    /// sampled about every `step`; also returns the arc midpoints (corner apices).
    fn rounded_square(h: f64, rho: f64, step: f64) -> (Vec<Point2>, Vec<Point2>) {
        let mut pts = Vec::new();
        let mut apex = Vec::new();
        let centres = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)];
        for (q, &(cx, cy)) in centres.iter().enumerate() {
            let c = Point2::new(cx * (h - rho), cy * (h - rho));
            let a0 = std::f64::consts::FRAC_PI_2 * q as f64;
            if rho > 0.0 {
                let m = ((std::f64::consts::FRAC_PI_2 * rho / step).ceil() as usize).max(1);
                for k in 0..=m {
                    let a = a0 + std::f64::consts::FRAC_PI_2 * k as f64 / m as f64;
                    pts.push(c + Vector2::new(a.cos(), a.sin()) * rho);
                }
            } else {
                pts.push(c);
            }
            let a = a0 + std::f64::consts::FRAC_PI_4;
            apex.push(c + Vector2::new(a.cos(), a.sin()) * rho);
            // straight side to the next corner, excluding both ends
            let (nx, ny) = centres[(q + 1) % 4];
            let a1 = a0 + std::f64::consts::FRAC_PI_2;
            let from = c + Vector2::new(a1.cos(), a1.sin()) * rho;
            let to = Point2::new(nx * (h - rho), ny * (h - rho))
                + Vector2::new(a1.cos(), a1.sin()) * rho;
            let m = ((to - from).norm() / step).ceil() as usize;
            for k in 1..m {
                pts.push(from + (to - from) * (k as f64 / m as f64));
            }
        }
        (pts, apex)
    }

    fn max_deviation(poly: &[Point2], closed: bool, idx: &[usize]) -> f64 {
        let sub: Vec<Point2> = idx.iter().map(|&i| poly[i]).collect();
        poly.iter()
            .map(|&p| nearest_on_polyline(p, &sub, closed).unwrap().distance)
            .fold(0.0, f64::max)
    }

    #[test]
    fn rounded_square_corners_are_picked() {
        let (pts, apex) = rounded_square(50.0, 5.0, 1.0);
        for tol in [0.5, 2.0, 10.0] {
            let idx = feature_points(&pts, true, tol);
            for a in &apex {
                let d = idx
                    .iter()
                    .map(|&i| (pts[i] - a).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(d < 0.6, "tol {tol}: corner {a} missed by {d}");
            }
            assert!(max_deviation(&pts, true, &idx) <= tol + 1e-12);
            assert!(idx.windows(2).all(|w| w[0] < w[1]));
        }
    }

    #[test]
    fn sharp_square_gives_exactly_its_corners() {
        let (pts, _) = rounded_square(20.0, 0.0, 1.0);
        let idx = feature_points(&pts, true, 0.25);
        let corners: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
        assert_eq!(corners.len(), 4, "{corners:?}");
        for c in corners {
            assert_eq!((c.x.abs(), c.y.abs()), (20.0, 20.0));
        }
    }

    #[test]
    fn open_polyline_keeps_endpoints_and_tolerance() {
        let pts: Vec<Point2> = (0..200)
            .map(|k| Point2::new(k as f64, 10.0 * (k as f64 * 0.05).sin()))
            .collect();
        for tol in [0.01, 0.1, 1.0] {
            let idx = feature_points(&pts, false, tol);
            assert_eq!(idx[0], 0);
            assert_eq!(*idx.last().unwrap(), 199);
            assert!(max_deviation(&pts, false, &idx) <= tol + 1e-12);
        }
        assert_eq!(feature_points(&[], false, 1.0), Vec::<usize>::new());
        assert_eq!(feature_points(&pts[..1], true, 1.0), vec![0]);
        let line: Vec<Point2> = (0..10).map(|k| Point2::new(k as f64, 0.0)).collect();
        assert_eq!(feature_points(&line, false, 0.1), vec![0, 9]);
    }

    #[test]
    fn snap_rule() {
        let poly = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
        ];
        assert_eq!(
            snap_to_polyline(Point2::new(3.0, 0.5), &poly, false, 1.0),
            (Point2::new(3.0, 0.0), true)
        );
        assert_eq!(
            snap_to_polyline(Point2::new(3.0, 1.5), &poly, false, 1.0),
            (Point2::new(3.0, 1.5), false)
        );
        // The closing segment (10,10)–(0,0) only counts for a closed polyline.
        assert!(!snap_to_polyline(Point2::new(4.0, 5.0), &poly, false, 1.0).1);
        let (q, ok) = snap_to_polyline(Point2::new(4.0, 5.0), &poly, true, 1.0);
        assert!(ok && (q - Point2::new(4.5, 4.5)).norm() < 1e-12);
        assert!(!snap_to_polyline(Point2::new(f64::NAN, 0.0), &poly, true, 1.0).1);
        assert!(!snap_to_polyline(Point2::new(1.0, 0.0), &[], true, 1.0).1);
    }

    #[test]
    fn axis_snap_moves_near_points_to_their_foot() {
        let axis = Axis::new(Point2::new(0.0, 0.0), Vector2::new(1.0, 1.0)).unwrap();
        let mut pts = [
            Point2::new(5.0, 5.5),
            Point2::new(5.0, 9.0),
            Point2::new(2.0, 2.0),
        ];
        assert_eq!(snap_to_axis(&mut pts, &axis, 1.0), 1);
        assert!((pts[0] - Point2::new(5.25, 5.25)).norm() < 1e-12);
        assert_eq!(pts[1], Point2::new(5.0, 9.0));
    }
}
