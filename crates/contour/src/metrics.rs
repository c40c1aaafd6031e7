//! Agreement between two segmentations: region overlap and boundary distances.

use eyeforge_core::nearest::SegmentGrid;
use eyeforge_core::{Grid2, Point2};

use crate::polyline::resample_closed;

/// Sørensen–Dice coefficient `2 |A ∩ B| / (|A| + |B|)` of two masks; 1.0 when both are empty.
///
/// The masks are sets of `(row, col)` pixels: when their shapes differ, `|A|` and `|B|` count
/// each whole mask and the intersection is taken over the rows and columns they share.
pub fn dice(a: &Grid2<bool>, b: &Grid2<bool>) -> f64 {
    let count = |m: &Grid2<bool>| m.as_slice().iter().filter(|&&v| v).count();
    let (na, nb) = (count(a), count(b));
    if na + nb == 0 {
        return 1.0;
    }
    let (rows, cols) = (a.rows().min(b.rows()), a.cols().min(b.cols()));
    let both: usize = (0..rows)
        .map(|r| {
            a.row(r)[..cols]
                .iter()
                .zip(&b.row(r)[..cols])
                .filter(|(&x, &y)| x && y)
                .count()
        })
        .sum();
    2.0 * both as f64 / (na + nb) as f64
}

/// Symmetric distances between two boundaries, in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundaryDistance {
    /// Average of the two directed mean distances.
    pub mean: f64,
    /// Hausdorff distance: the larger of the two directed maximum distances.
    pub hausdorff: f64,
}

/// Arc-length spacing of the boundary samples, in pixels.
const SAMPLE_SPACING: f64 = 0.25;

/// Symmetric boundary distances between two sets of closed polylines: each boundary is
/// sampled at ≤ 0.25 px arc-length spacing, distance from each sample to the nearest segment
/// of the other set; mean = average of the two directed means; hausdorff = max of the two
/// directed maxima.
///
/// Each polyline is resampled on its own ([`resample_closed`], equal steps of at most
/// 0.25 px), and a directed mean is the plain average over all samples of one set. Points
/// with non-finite coordinates are dropped first; a polyline with one point is a point.
/// Both sets empty: `{ mean: 0, hausdorff: 0 }`; exactly one empty: both infinite.
///
/// Nearest segments are found through a uniform grid of buckets sized to the segments
/// (about one bucket per segment) searched in rings of growing radius, so the cost is
/// roughly linear in the number of samples when the boundaries are near each other.
pub fn boundary_distance(a: &[Vec<Point2>], b: &[Vec<Point2>]) -> BoundaryDistance {
    let clean = |set: &[Vec<Point2>]| -> Vec<Vec<Point2>> {
        set.iter()
            .map(|p| {
                p.iter()
                    .copied()
                    .filter(|q| q.x.is_finite() && q.y.is_finite())
                    .collect::<Vec<_>>()
            })
            .filter(|p| !p.is_empty())
            .collect()
    };
    let (a, b) = (clean(a), clean(b));
    match (a.is_empty(), b.is_empty()) {
        (true, true) => {
            return BoundaryDistance {
                mean: 0.0,
                hausdorff: 0.0,
            }
        }
        (true, false) | (false, true) => {
            return BoundaryDistance {
                mean: f64::INFINITY,
                hausdorff: f64::INFINITY,
            }
        }
        (false, false) => {}
    }
    let (Some(grid_a), Some(grid_b)) = (SegmentGrid::new(&a, true), SegmentGrid::new(&b, true))
    else {
        return BoundaryDistance {
            mean: f64::INFINITY,
            hausdorff: f64::INFINITY,
        };
    };
    let (mean_ab, max_ab) = directed(&samples(&a), &grid_b);
    let (mean_ba, max_ba) = directed(&samples(&b), &grid_a);
    BoundaryDistance {
        mean: 0.5 * (mean_ab + mean_ba),
        hausdorff: max_ab.max(max_ba),
    }
}

fn samples(set: &[Vec<Point2>]) -> Vec<Point2> {
    set.iter()
        .flat_map(|p| resample_closed(p, SAMPLE_SPACING))
        .collect()
}

/// Mean and maximum distance from `pts` to the nearest segment of `grid`.
fn directed(pts: &[Point2], grid: &SegmentGrid) -> (f64, f64) {
    let (mut sum, mut max) = (0.0, 0.0f64);
    for &p in pts {
        let d = grid.distance(p);
        sum += d;
        max = max.max(d);
    }
    (sum / pts.len().max(1) as f64, max)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(cx: f64, cy: f64, r: f64, n: usize) -> Vec<Point2> {
        (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / n as f64;
                Point2::new(cx + r * t.cos(), cy + r * t.sin())
            })
            .collect()
    }

    /// Brute-force reference for the bucket search.
    fn brute(p: Point2, set: &[Vec<Point2>]) -> f64 {
        set.iter()
            .flat_map(|q| (0..q.len()).map(move |i| (q[i], q[(i + 1) % q.len()])))
            .map(|(a, b)| eyeforge_core::nearest::segment_distance(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn bucket_search_matches_brute_force() {
        let set = vec![
            circle(10.0, 20.0, 15.0, 300),
            circle(60.0, 5.0, 3.0, 7),
            vec![Point2::new(-40.0, 90.0)],
        ];
        let grid = SegmentGrid::new(&set, true).unwrap();
        for k in 0..500 {
            let t = k as f64;
            let p = Point2::new((t * 7.31).sin() * 120.0, (t * 3.17).cos() * 130.0);
            let (d, e) = (grid.distance(p), brute(p, &set));
            assert!((d - e).abs() < 1e-9, "{p:?}: {d} vs {e}");
        }
    }

    #[test]
    fn dice_basics() {
        let a = Grid2::from_fn(10, 10, |r, _| r < 5);
        let b = Grid2::from_fn(10, 10, |r, _| r >= 5);
        assert_eq!(dice(&a, &a), 1.0);
        assert_eq!(dice(&a, &b), 0.0);
        let c = Grid2::from_fn(10, 10, |r, _| r < 3);
        assert!((dice(&a, &c) - 2.0 * 30.0 / 80.0).abs() < 1e-12);
        let e = Grid2::new(4, 4, false);
        assert_eq!(dice(&e, &e), 1.0);
        assert_eq!(dice(&a, &e), 0.0);
        // Different shapes: the shared corner is compared.
        let big = Grid2::from_fn(20, 12, |r, c| r < 5 && c < 10);
        assert_eq!(dice(&a, &big), 1.0);
    }

    #[test]
    fn concentric_circles_are_one_pixel_apart() {
        let a = vec![circle(50.3, 40.7, 30.0, 2000)];
        let b = vec![circle(50.3, 40.7, 31.0, 2000)];
        let d = boundary_distance(&a, &b);
        assert!((d.mean - 1.0).abs() < 0.01, "{d:?}");
        assert!((d.hausdorff - 1.0).abs() < 0.01, "{d:?}");
        assert_eq!(boundary_distance(&b, &a), d, "symmetric");
    }

    #[test]
    fn identical_polylines_are_zero_apart() {
        let a = vec![circle(0.0, 0.0, 12.0, 97), circle(40.0, 0.0, 5.0, 31)];
        let d = boundary_distance(&a, &a);
        assert!(d.mean.abs() < 1e-12 && d.hausdorff.abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn hausdorff_sees_the_outlier() {
        // A square and the same square with one side pushed out by 3 px in the middle.
        let sq = vec![vec![
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
            Point2::new(0.0, 10.0),
        ]];
        let bump = vec![vec![
            Point2::new(0.0, 0.0),
            Point2::new(5.0, -3.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
            Point2::new(0.0, 10.0),
        ]];
        let d = boundary_distance(&sq, &bump);
        // The apex (5, −3) is 3 px from the square; samples come within 0.125 px of it.
        assert!(d.hausdorff <= 3.0 + 1e-9 && d.hausdorff > 2.85, "{d:?}");
        assert!(d.mean > 0.1 && d.mean < 1.0, "{d:?}");
    }

    #[test]
    fn empty_and_degenerate_sets() {
        let a = vec![circle(0.0, 0.0, 5.0, 20)];
        assert_eq!(
            boundary_distance(&[], &[]),
            BoundaryDistance {
                mean: 0.0,
                hausdorff: 0.0
            }
        );
        assert_eq!(boundary_distance(&a, &[]).hausdorff, f64::INFINITY);
        assert_eq!(boundary_distance(&[vec![]], &a).mean, f64::INFINITY);
        let p = vec![vec![Point2::new(0.0, 0.0)]];
        let d = boundary_distance(&p, &a);
        assert!((d.hausdorff - 5.0).abs() < 0.1, "{d:?}");
        let nan = vec![vec![
            Point2::new(f64::NAN, 1.0),
            Point2::new(1e308, -1e308),
            Point2::new(-1e308, 1e308),
        ]];
        let d = boundary_distance(&nan, &a);
        assert!(d.hausdorff > 1e300, "{d:?}");
        let same = vec![vec![Point2::new(2.0, 2.0); 5]];
        assert_eq!(boundary_distance(&same, &same).hausdorff, 0.0);
    }
}
