//! Nearest distances to line segments: the closest point on one segment, and a uniform-grid
//! index of the segments of several polylines for many distance queries (the symmetry
//! residual of the model stage, the boundary distances of the segmentation metrics).

use crate::Point2;

/// Closest point to `p` on the segment `a`–`b`, as `(point, fraction in [0, 1])`.
///
/// Orthogonal projection of `p` onto the line through `a` and `b` (the perpendicular foot of
/// Dai et al. 2010, Eq. 11–13, in vector form), clamped to the segment. A zero-length segment
/// gives `a` with fraction 0.
pub fn closest_on_segment(p: Point2, a: Point2, b: Point2) -> (Point2, f64) {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= 0.0 || !len2.is_finite() {
        return (a, 0.0);
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    let t = if t.is_nan() { 0.0 } else { t };
    (a + ab * t, t)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: Point2, a: Point2, b: Point2) -> f64 {
    (p - closest_on_segment(p, a, b).0).norm()
}

/// A uniform grid over the segments of several polylines, for nearest-distance queries.
///
/// Each segment is registered in every cell its bounding box overlaps; a query searches rings of
/// cells around the query's (clamped) cell until the best distance found is no larger than the
/// lower bound for the next ring, so the answer equals the brute-force minimum.
pub struct SegmentGrid {
    segs: Vec<(Point2, Point2)>,
    origin: Point2,
    cell: f64,
    nx: usize,
    ny: usize,
    /// CSR layout: cell c holds `items[start[c]..start[c + 1]]`.
    start: Vec<usize>,
    items: Vec<u32>,
}

impl SegmentGrid {
    /// Index of the segments of `curves`, each a closed polyline when `closed`. Non-finite
    /// segments are skipped. `None` when there is no finite segment.
    pub fn new(curves: &[Vec<Point2>], closed: bool) -> Option<Self> {
        let mut segs = Vec::new();
        for c in curves {
            let n = c.len();
            let nseg = match n {
                0 => 0,
                1 => 1,
                _ if closed => n,
                _ => n - 1,
            };
            for i in 0..nseg {
                let (a, b) = (c[i], c[(i + 1) % n]);
                if a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite() {
                    segs.push((a, b));
                }
            }
        }
        if segs.is_empty() || segs.len() > u32::MAX as usize {
            return None;
        }
        let (mut lo, mut hi) = (segs[0].0, segs[0].0);
        for &(a, b) in &segs {
            for p in [a, b] {
                lo.x = lo.x.min(p.x);
                lo.y = lo.y.min(p.y);
                hi.x = hi.x.max(p.x);
                hi.y = hi.y.max(p.y);
            }
        }
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        let scale = w.max(h);
        // About one segment per cell for curves that fill their box, capped at 512 × 512 cells.
        let mut cell = (w * h / segs.len() as f64).sqrt().max(scale / 512.0);
        if !(cell.is_finite() && cell > 0.0) {
            cell = if scale > 0.0 && scale.is_finite() {
                scale
            } else {
                1.0
            };
        }
        let nx = ((w / cell).floor() as usize).min(512) + 1;
        let ny = ((h / cell).floor() as usize).min(512) + 1;
        let mut counts = vec![0usize; nx * ny + 1];
        let range =
            |v: f64, o: f64, n: usize| (((v - o) / cell).floor().max(0.0) as usize).min(n - 1);
        let bbox = |&(a, b): &(Point2, Point2)| {
            let (x0, x1) = (range(a.x.min(b.x), lo.x, nx), range(a.x.max(b.x), lo.x, nx));
            let (y0, y1) = (range(a.y.min(b.y), lo.y, ny), range(a.y.max(b.y), lo.y, ny));
            (x0, x1, y0, y1)
        };
        for s in &segs {
            let (x0, x1, y0, y1) = bbox(s);
            for j in y0..=y1 {
                for i in x0..=x1 {
                    counts[j * nx + i + 1] += 1;
                }
            }
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let start = counts.clone();
        let mut fill = counts;
        let mut items = vec![0u32; start[nx * ny]];
        for (k, s) in segs.iter().enumerate() {
            let (x0, x1, y0, y1) = bbox(s);
            for j in y0..=y1 {
                for i in x0..=x1 {
                    let c = j * nx + i;
                    items[fill[c]] = k as u32;
                    fill[c] += 1;
                }
            }
        }
        Some(Self {
            segs,
            origin: lo,
            cell,
            nx,
            ny,
            start,
            items,
        })
    }

    /// Distance from `p` to the nearest indexed segment (NaN for a non-finite `p`).
    pub fn distance(&self, p: Point2) -> f64 {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return f64::NAN;
        }
        let ci = (((p.x - self.origin.x) / self.cell).floor().max(0.0) as usize).min(self.nx - 1)
            as isize;
        let cj = (((p.y - self.origin.y) / self.cell).floor().max(0.0) as usize).min(self.ny - 1)
            as isize;
        let mut best = f64::INFINITY;
        let max_ring = self.nx.max(self.ny) as isize;
        let visit = |i: isize, j: isize, best: &mut f64| {
            if i < 0 || j < 0 || i >= self.nx as isize || j >= self.ny as isize {
                return;
            }
            let c = j as usize * self.nx + i as usize;
            for &k in &self.items[self.start[c]..self.start[c + 1]] {
                let (a, b) = self.segs[k as usize];
                let d = segment_distance(p, a, b);
                if d < *best {
                    *best = d;
                }
            }
        };
        for ring in 0..=max_ring {
            if ring == 0 {
                visit(ci, cj, &mut best);
            } else {
                for i in (ci - ring)..=(ci + ring) {
                    visit(i, cj - ring, &mut best);
                    visit(i, cj + ring, &mut best);
                }
                for j in (cj - ring + 1)..=(cj + ring - 1) {
                    visit(ci - ring, j, &mut best);
                    visit(ci + ring, j, &mut best);
                }
            }
            // Every cell of ring `ring + 1` or beyond is at least `ring * cell` away from the
            // clamped point, hence from `p` (projection onto the box is non-expansive).
            if best <= ring as f64 * self.cell {
                break;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_matches_brute_force() {
        let curves: Vec<Vec<Point2>> = (0..3)
            .map(|c| {
                (0..50)
                    .map(|k| {
                        let t = k as f64 * 0.13 + c as f64;
                        Point2::new(
                            40.0 * t.cos() + 7.0 * c as f64,
                            25.0 * (1.7 * t).sin() - 3.0 * c as f64,
                        )
                    })
                    .collect()
            })
            .collect();
        let g = SegmentGrid::new(&curves, true).unwrap();
        for k in 0..400 {
            let p = Point2::new(
                (k as f64 * 0.731).sin() * 120.0,
                (k as f64 * 1.37).cos() * 90.0,
            );
            let brute = curves
                .iter()
                .flat_map(|c| {
                    (0..c.len()).map(move |i| segment_distance(p, c[i], c[(i + 1) % c.len()]))
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                (g.distance(p) - brute).abs() < 1e-12,
                "{p} {} {brute}",
                g.distance(p)
            );
        }
    }
}
