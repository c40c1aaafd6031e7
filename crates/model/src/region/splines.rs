//! Step 6 of the [module doc](super): **splines**. One parametric cubic spline per chain (Dai
//! et al. 2010, Eq. 14, chord-length parameter) through its feature points
//! ([`eyeforge_geometry::feature_points`], or the manual ones), clamped with a tangent
//! perpendicular to the axis where it meets the axis (smooth revolved poles); chains on the axis
//! are straight. The spline is sampled at `sample_mm`, knots included bit for bit.

use eyeforge_core::{Point2, Vector2};
use eyeforge_geometry::{feature_points, nearest_on_polyline, CubicSpline2, EndCondition};

use super::raster::Label;
use super::snap::{pair_source, Curve};
use super::trace::RawChain;
use super::{Chain, ChainKind, RegionOptions, Target};

/// Rounds of [`spline_features`]: each adds the worst point of every interval still out of
/// tolerance, and a few leave none on the profiles met.
const FEATURE_ROUNDS: usize = 12;

/// The spline between two features is checked on chords of at most this many `tol`: they
/// are within `tol / 100` of the spline wherever its radius of curvature exceeds 0.3 mm.
const PIECE_TOLS: f64 = 5.0;

/// The fewest chords per knot interval, so that a short interval is still checked inside.
const MIN_PIECES: f64 = 8.0;

/// The most chords per knot interval, which bounds the cost on a long one.
const MAX_PIECES: f64 = 4096.0;

/// Smallest arc between a feature that [`spline_features`] adds and its neighbours, mm.
const MIN_KNOT_GAP_MM: f64 = 0.1;

/// Feature points of a chain (indices into its points `pts`, mm) whose interpolating spline
/// (Dai et al. 2010, Eq. 14, with the chain's end conditions) stays within `tol` of every point
/// of `pts`. [`feature_points`] only bounds the *polyline* through the features; a cubic
/// spline through sparse features on a noisy profile bows between them, by several times
/// `tol` where short and long knot intervals alternate. So the spline is checked: in every knot
/// interval whose points are farther than `tol` from it, the farthest point at least
/// [`MIN_KNOT_GAP_MM`] of arc from both knots becomes a feature, and the spline is made again,
/// until none is (at most [`FEATURE_ROUNDS`]). Near a sharp turn the tolerance may then stay exceeded
/// within that gap.
fn spline_features(pts: &[Point2], tol: f64, start: EndCondition, end: EndCondition) -> Vec<usize> {
    let mut idx = feature_points(pts, false, tol);
    if !(tol > 0.0) {
        return idx;
    }
    let mut arc = Vec::with_capacity(pts.len());
    let mut acc = 0.0;
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            acc += (p - pts[i - 1]).norm();
        }
        arc.push(acc);
    }
    for _ in 0..FEATURE_ROUNDS {
        let knots: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
        let Ok(s) = CubicSpline2::interpolate(&knots, start, end) else {
            break;
        };
        let t = s.knots();
        let mut add = Vec::new();
        for (m, w) in idx.windows(2).enumerate() {
            let (i0, i1) = (w[0], w[1]);
            if i1 <= i0 + 1 {
                continue;
            }
            let n = ((t[m + 1] - t[m]) / (PIECE_TOLS * tol))
                .ceil()
                .clamp(MIN_PIECES, MAX_PIECES) as usize;
            let dense: Vec<Point2> = (0..=n)
                .map(|q| s.eval(t[m] + (t[m + 1] - t[m]) * q as f64 / n as f64))
                .collect();
            // A new feature leaves at least MIN_KNOT_GAP_MM of arc to either knot: knots
            // crowding where a profile turns sharply make surfaces of revolution that Gmsh's
            // surface meshers do not finish.
            let (a0, a1) = (arc[i0], arc[i1]);
            let far = (i0 + 1..i1)
                .filter(|&i| arc[i] - a0 >= MIN_KNOT_GAP_MM && a1 - arc[i] >= MIN_KNOT_GAP_MM)
                .filter_map(|i| nearest_on_polyline(pts[i], &dense, false).map(|d| (d.distance, i)))
                .max_by(|x, y| x.0.total_cmp(&y.0));
            if let Some((d, i)) = far {
                if d > tol {
                    add.push(i);
                }
            }
        }
        if add.is_empty() {
            break;
        }
        idx.extend(add);
        idx.sort_unstable();
        idx.dedup();
    }
    idx
}

/// The curve of a chain that manual feature points of `Target` fall on; none for the limbus,
/// the divider and the axis.
fn target_of(c: &RawChain) -> Option<Target> {
    match pair_source(c.left, c.right)? {
        Curve::Wall => Some(if c.left == Label::Out || c.right == Label::Out {
            Target::Outer
        } else {
            Target::Inner
        }),
        Curve::Lens => Some(Target::Lens),
        Curve::Iris => Some(Target::Iris),
        Curve::Ciliary => Some(Target::Ciliary),
        Curve::Limbus | Curve::Divider => None,
    }
}

/// The `manual_points` of each chain, by the arc at which they fall on its points `pts_of`
/// (a point goes to the nearest chain of its target curve).
fn manual_features(
    raw: &[RawChain],
    pts_of: &[Vec<Point2>],
    manual_points: &[(Target, Point2)],
    opt: &RegionOptions,
) -> Vec<Vec<(f64, Point2)>> {
    let mut manual: Vec<Vec<(f64, Point2)>> = vec![Vec::new(); raw.len()];
    for &(t, p) in manual_points {
        if p.x < opt.axis_snap_mm {
            continue; // its foot on the axis is the chain's end (Dai Eq. 11–13)
        }
        let best = raw
            .iter()
            .enumerate()
            .filter(|(_, c)| target_of(c) == Some(t))
            .filter_map(|(k, _)| nearest_on_polyline(p, &pts_of[k], false).map(|n| (k, n)))
            .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance));
        if let Some((k, n)) = best {
            let pts = &pts_of[k];
            let mut arc: f64 = pts[..=n.segment]
                .windows(2)
                .map(|w| (w[1] - w[0]).norm())
                .sum();
            arc += n.fraction * (pts[n.segment + 1] - pts[n.segment]).norm();
            manual[k].push((arc, p));
        }
    }
    manual
}

/// The chains of `raw`, with points `pts_of`, as splines through their automatic or
/// `manual_points` (see the module doc); `h` is the raster's cell, the least distance of a
/// manual point from a chain's ends.
pub(super) fn splines(
    raw: &[RawChain],
    pts_of: &[Vec<Point2>],
    manual_points: &[(Target, Point2)],
    opt: &RegionOptions,
    h: f64,
) -> Vec<Chain> {
    let tol = opt.tol_mm;
    let manual = manual_features(raw, pts_of, manual_points, opt);
    let mut chains: Vec<Chain> = Vec::with_capacity(raw.len());
    for (k, c) in raw.iter().enumerate() {
        let pts = &pts_of[k];
        let (a, b) = (pts[0], *pts.last().unwrap());
        let on_axis = c.left == Label::Axis || c.right == Label::Axis;
        let (kind, features, spline, samples) = if on_axis || pts.len() < 2 {
            (ChainKind::Axis, vec![a, b], None, vec![a, b])
        } else {
            let start = if a.x == 0.0 {
                EndCondition::unit_tangent(Vector2::new(1.0, 0.0))
            } else {
                EndCondition::Natural
            };
            let end = if b.x == 0.0 {
                EndCondition::unit_tangent(Vector2::new(-1.0, 0.0))
            } else {
                EndCondition::Natural
            };
            let mut knots: Vec<Point2> = if manual[k].is_empty() {
                if opt.refine_splines {
                    spline_features(pts, tol, start, end)
                } else {
                    feature_points(pts, false, tol)
                }
                .into_iter()
                .map(|i| pts[i])
                .collect()
            } else {
                let mut m = manual[k].clone();
                m.sort_by(|x, y| x.0.total_cmp(&y.0));
                let mut v = vec![a];
                v.extend(
                    m.into_iter()
                        .map(|x| x.1)
                        .filter(|q| (q - a).norm() > h && (q - b).norm() > h),
                );
                v.push(b);
                v
            };
            knots.dedup();
            match CubicSpline2::interpolate(&knots, start, end) {
                Ok(s) => {
                    let mut smp = s.sample(opt.sample_mm);
                    let last = smp.len() - 1;
                    let sm: Vec<Point2> = smp
                        .drain(..)
                        .enumerate()
                        .filter(|(i, p)| *i == 0 || *i == last || p.x > 0.0)
                        .map(|(_, p)| p)
                        .collect();
                    (ChainKind::Spline, knots, Some(s), sm)
                }
                Err(_) => (ChainKind::Polyline, knots.clone(), None, knots),
            }
        };
        chains.push(Chain {
            id: k,
            left: c.left.side(),
            right: c.right.side(),
            kind,
            features,
            spline,
            samples,
        });
    }
    chains
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A corneal profile from the axis (7.8 mm radius, 0.01 mm steps) with a segmentation's
    /// ripple of ±0.006 mm: the spline through the plain feature points bows away from the
    /// points; through [`spline_features`] it stays within the tolerance of every one.
    #[test]
    fn the_spline_through_the_features_stays_within_the_tolerance() {
        let tol = 0.004;
        let pts: Vec<Point2> = (0..=300)
            .map(|k| {
                let r = 0.01 * k as f64;
                let ripple = 0.006 * (r * 9.0).sin() * (r * 2.3).cos();
                Point2::new(r, 7.8 - (7.8f64 * 7.8 - r * r).sqrt() + ripple)
            })
            .collect();
        let start = EndCondition::unit_tangent(Vector2::new(1.0, 0.0));
        let worst = |idx: &[usize]| -> f64 {
            let knots: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
            let s = CubicSpline2::interpolate(&knots, start, EndCondition::Natural).unwrap();
            let dense = s.sample(0.001);
            pts.iter()
                .map(|p| nearest_on_polyline(*p, &dense, false).unwrap().distance)
                .fold(0.0, f64::max)
        };
        let plain = feature_points(&pts, false, tol);
        let refined = spline_features(&pts, tol, start, EndCondition::Natural);
        assert!(worst(&plain) > 1.5 * tol, "{}", worst(&plain));
        assert!(worst(&refined) <= 1.01 * tol, "{}", worst(&refined));
        assert!(refined.len() < pts.len() / 4, "{} features", refined.len());
        // Every plain feature is kept, in order, and an added one keeps its distance.
        assert!(plain.iter().all(|i| refined.contains(i)));
        assert!(refined.windows(2).all(|w| w[0] < w[1]));
        for w in refined.windows(2) {
            if !(plain.contains(&w[0]) && plain.contains(&w[1])) {
                assert!(
                    (pts[w[1]].x - pts[w[0]].x) >= MIN_KNOT_GAP_MM - 1e-9,
                    "{w:?}"
                );
            }
        }
    }
}
