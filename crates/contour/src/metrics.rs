//! Agreement between two segmentations: region overlap and boundary distances.

use eyeforge_core::{Grid2, Point2};

use crate::polyline::{point_segment_distance, resample_closed};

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
    let (mean_ab, max_ab) = directed(&samples(&a), &SegmentGrid::new(&b));
    let (mean_ba, max_ba) = directed(&samples(&b), &SegmentGrid::new(&a));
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
        let d = grid.nearest(p);
        sum += d;
        max = max.max(d);
    }
    (sum / pts.len().max(1) as f64, max)
}

/// The segments (closing edges included) of a set of closed polylines, bucketed in a
/// uniform grid. Row-major buckets in CSR layout: bucket `k` holds
/// `items[start[k]..start[k + 1]]`.
struct SegmentGrid {
    segs: Vec<(Point2, Point2)>,
    origin: Point2,
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<usize>,
    items: Vec<u32>,
}

impl SegmentGrid {
    fn new(set: &[Vec<Point2>]) -> Self {
        let mut segs = Vec::new();
        for p in set {
            let n = p.len();
            for i in 0..n {
                segs.push((p[i], p[(i + 1) % n]));
            }
        }
        let m = segs.len().max(1) as f64;
        let (mut lo, mut hi) = (
            Point2::new(f64::INFINITY, f64::INFINITY),
            Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        let mut total = 0.0;
        for &(p, q) in &segs {
            for r in [p, q] {
                lo = Point2::new(lo.x.min(r.x), lo.y.min(r.y));
                hi = Point2::new(hi.x.max(r.x), hi.y.max(r.y));
            }
            total += (q - p).norm();
        }
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        // About one bucket per segment, never thinner than the mean segment, never more
        // buckets along a side than segments.
        let mut cell = (total / m).max((w * h / m).sqrt()).max(w.max(h) / m);
        let (nx, ny) = if cell > 0.0 && cell.is_finite() && w.is_finite() && h.is_finite() {
            ((w / cell) as usize + 1, (h / cell) as usize + 1)
        } else {
            // Degenerate (all points equal) or overflowing extents: one bucket.
            cell = f64::INFINITY;
            (1, 1)
        };
        let mut grid = SegmentGrid {
            segs,
            origin: lo,
            cell,
            nx,
            ny,
            start: Vec::new(),
            items: Vec::new(),
        };
        let mut pairs: Vec<(usize, u32)> = Vec::new();
        let max_pieces = 2.0 * (nx + ny) as f64;
        for (k, &(p, q)) in grid.segs.iter().enumerate() {
            // Pieces of at most half a bucket touch at most 2×2 buckets each.
            let pieces = ((q - p).norm() / (0.5 * cell))
                .ceil()
                .clamp(1.0, max_pieces) as usize;
            for i in 0..pieces {
                let a = p + (q - p) * (i as f64 / pieces as f64);
                let b = p + (q - p) * ((i + 1) as f64 / pieces as f64);
                let (ax, ay) = grid.bucket(a);
                let (bx, by) = grid.bucket(b);
                for y in ay.min(by)..=ay.max(by) {
                    for x in ax.min(bx)..=ax.max(bx) {
                        pairs.push((y * nx + x, k as u32));
                    }
                }
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut start = vec![0usize; nx * ny + 1];
        for &(c, _) in &pairs {
            start[c + 1] += 1;
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        grid.items = pairs.into_iter().map(|(_, s)| s).collect();
        grid.start = start;
        grid
    }

    /// The bucket of `p`, clamped into the grid.
    fn bucket(&self, p: Point2) -> (usize, usize) {
        let f = |v: f64, o: f64, n: usize| {
            let i = ((v - o) / self.cell).floor();
            if i > 0.0 {
                (i as usize).min(n - 1)
            } else {
                0
            }
        };
        (
            f(p.x, self.origin.x, self.nx),
            f(p.y, self.origin.y, self.ny),
        )
    }

    /// Distance from `p` to the nearest segment.
    ///
    /// Rings of buckets at Chebyshev distance `k` from `p`'s (clamped) bucket are searched in
    /// turn. Every point of a bucket in ring `k + 1` is at least `k · cell` from `p` (also
    /// when `p` lies outside the grid: projecting onto the grid's box only shortens
    /// distances), so the search stops once the best distance is within that bound.
    fn nearest(&self, p: Point2) -> f64 {
        let (cx, cy) = self.bucket(p);
        let (cx, cy) = (cx as isize, cy as isize);
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        let mut best = f64::INFINITY;
        let visit = |x: isize, y: isize, best: &mut f64| {
            if x < 0 || y < 0 || x >= nx || y >= ny {
                return;
            }
            let c = y as usize * self.nx + x as usize;
            for &s in &self.items[self.start[c]..self.start[c + 1]] {
                let (a, b) = self.segs[s as usize];
                *best = best.min(point_segment_distance(p, a, b));
            }
        };
        let last = nx.max(ny);
        for k in 0..=last {
            if k == 0 {
                visit(cx, cy, &mut best);
            } else {
                for x in cx - k..=cx + k {
                    visit(x, cy - k, &mut best);
                    visit(x, cy + k, &mut best);
                }
                for y in cy - k + 1..=cy + k - 1 {
                    visit(cx - k, y, &mut best);
                    visit(cx + k, y, &mut best);
                }
            }
            if best <= k as f64 * self.cell {
                break;
            }
        }
        best
    }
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
            .map(|(a, b)| point_segment_distance(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn bucket_search_matches_brute_force() {
        let set = vec![
            circle(10.0, 20.0, 15.0, 300),
            circle(60.0, 5.0, 3.0, 7),
            vec![Point2::new(-40.0, 90.0)],
        ];
        let grid = SegmentGrid::new(&set);
        for k in 0..500 {
            let t = k as f64;
            let p = Point2::new((t * 7.31).sin() * 120.0, (t * 3.17).cos() * 130.0);
            let (d, e) = (grid.nearest(p), brute(p, &set));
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
