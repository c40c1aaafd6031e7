//! Polygon rasterization at pixel centres.
//!
//! A pixel `(row j, col i)` is inside a set of closed polygons when its centre `(x, y) = (i, j)`
//! is inside by the even-odd rule, so nested polygons make holes. Scanline fill: for every row
//! the crossings of the line `y = j` with the polygon edges are sorted and the spans between
//! pairs are filled. Edges are treated half-open in `y` so that a vertex on a scanline is
//! counted once. An edge table keeps only the edges that cross the current row, so the cost is
//! O(edges log edges + crossings + pixels filled).

use crate::{Grid2, Point2};

/// Fills `polys` (closed, any orientation, even-odd rule) on a `rows × cols` grid of pixel centres.
pub fn fill_polygons(rows: usize, cols: usize, polys: &[Vec<Point2>]) -> Grid2<bool> {
    let mut out = Grid2::new(rows, cols, false);
    fill_spans(rows, cols, polys, |r, c0, c1| {
        for v in &mut out.row_mut(r)[c0..=c1] {
            *v = true;
        }
    });
    out
}

/// The spans [`fill_polygons`] fills, as `span(row, first column, last column)`, row by row
/// from the top, each row's spans from the left.
pub fn fill_spans(
    rows: usize,
    cols: usize,
    polys: &[Vec<Point2>],
    mut span: impl FnMut(usize, usize, usize),
) {
    let (ymin, ymax) = polys
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    if !ymin.is_finite() || rows == 0 || cols == 0 {
        return;
    }
    let r0 = ymin.ceil().max(0.0) as usize;
    let r1 = (ymax.floor().min(rows as f64 - 1.0)).max(-1.0);
    if r1 < 0.0 {
        return;
    }
    let r1 = r1 as usize;
    // Edge table: each edge with the rows `[first, end)` whose line `y = row` it crosses
    // (`lo <= y < hi`), sorted by `first`; edges with a non-finite end are tested on every row.
    let mut table: Vec<(usize, usize, Point2, Point2)> = Vec::new();
    let mut odd: Vec<(Point2, Point2)> = Vec::new();
    for poly in polys {
        let n = poly.len();
        for k in 0..n {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            if !(a.y.is_finite() && b.y.is_finite()) {
                odd.push((a, b));
                continue;
            }
            let (lo, hi) = (a.y.min(b.y), a.y.max(b.y));
            let first = lo.ceil().max(r0 as f64) as usize;
            let end = (hi.ceil().min(r1 as f64 + 1.0)).max(0.0) as usize;
            if first < end {
                table.push((first, end, a, b));
            }
        }
    }
    table.sort_by_key(|e| e.0);
    let mut next = 0;
    let mut active: Vec<usize> = Vec::new();
    let mut xs: Vec<f64> = Vec::new();
    for r in r0..=r1 {
        let y = r as f64;
        while next < table.len() && table[next].0 <= r {
            active.push(next);
            next += 1;
        }
        active.retain(|&e| table[e].1 > r);
        xs.clear();
        for &e in &active {
            let (_, _, a, b) = table[e];
            xs.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
        }
        for &(a, b) in &odd {
            if (a.y <= y) != (b.y <= y) {
                xs.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
            }
        }
        xs.sort_by(|a, b| a.total_cmp(b));
        for pair in xs.chunks_exact(2) {
            let c0 = pair[0].ceil().max(0.0);
            let c1 = pair[1].floor().min(cols as f64 - 1.0);
            if c1 >= c0 {
                span(r, c0 as usize, c1 as usize);
            }
        }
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

    #[test]
    fn disk_area_matches_pi_r2() {
        let m = fill_polygons(200, 200, &[circle(100.3, 99.7, 60.0, 720)]);
        let n = m.as_slice().iter().filter(|&&v| v).count() as f64;
        let exact = std::f64::consts::PI * 60.0 * 60.0;
        assert!((n - exact).abs() / exact < 0.005, "{n} vs {exact}");
    }

    #[test]
    fn nested_polygon_is_a_hole() {
        let m = fill_polygons(
            100,
            100,
            &[circle(50.0, 50.0, 40.0, 360), circle(50.0, 50.0, 20.0, 360)],
        );
        assert!(!m[(50, 50)]);
        assert!(m[(50, 20)]);
        assert!(!m[(50, 5)]);
    }

    #[test]
    fn square_pixel_centres_exact() {
        let sq = vec![
            Point2::new(1.5, 1.5),
            Point2::new(4.5, 1.5),
            Point2::new(4.5, 3.5),
            Point2::new(1.5, 3.5),
        ];
        let m = fill_polygons(6, 6, &[sq]);
        let n = m.as_slice().iter().filter(|&&v| v).count();
        assert_eq!(n, 3 * 2);
        assert!(m[(2, 2)] && m[(3, 4)] && !m[(1, 2)] && !m[(4, 2)]);
    }

    /// The plain scanline: every edge tested on every row.
    fn every_edge_every_row(rows: usize, cols: usize, polys: &[Vec<Point2>]) -> Grid2<bool> {
        let mut out = Grid2::new(rows, cols, false);
        let ys = polys.iter().flatten().map(|p| p.y);
        let ymin = ys.clone().fold(f64::INFINITY, f64::min);
        let ymax = ys.fold(f64::NEG_INFINITY, f64::max);
        if !ymin.is_finite() {
            return out;
        }
        let r1 = ymax.floor().min(rows as f64 - 1.0);
        if r1 < 0.0 {
            return out;
        }
        for r in (ymin.ceil().max(0.0) as usize)..=(r1 as usize) {
            let y = r as f64;
            let mut xs = Vec::new();
            for poly in polys {
                for k in 0..poly.len() {
                    let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                    if (a.y <= y) != (b.y <= y) {
                        xs.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
                    }
                }
            }
            xs.sort_by(|a, b| a.total_cmp(b));
            for pair in xs.chunks_exact(2) {
                let c0 = pair[0].ceil().max(0.0);
                let c1 = pair[1].floor().min(cols as f64 - 1.0);
                if c1 >= c0 {
                    for c in c0 as usize..=c1 as usize {
                        out[(r, c)] = true;
                    }
                }
            }
        }
        out
    }

    #[test]
    fn the_edge_table_fills_what_every_edge_on_every_row_fills() {
        // Random polygons, vertices on and off the scanlines, partly outside the grid.
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut next = |m: f64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 10_000) as f64 / 10_000.0 * m
        };
        for case in 0..60 {
            let (rows, cols) = (5 + case % 31, 4 + (case * 5) % 29);
            let polys: Vec<Vec<Point2>> = (0..1 + case % 3)
                .map(|_| {
                    (0..3 + case % 9)
                        .map(|_| {
                            let (px, py) =
                                (next(cols as f64 + 6.0) - 3.0, next(rows as f64 + 6.0) - 3.0);
                            if case % 4 == 0 {
                                Point2::new(px.round(), py.round())
                            } else {
                                Point2::new(px, py)
                            }
                        })
                        .collect()
                })
                .collect();
            assert_eq!(
                fill_polygons(rows, cols, &polys).as_slice(),
                every_edge_every_row(rows, cols, &polys).as_slice(),
                "case {case}"
            );
        }
    }

    #[test]
    fn polygon_outside_grid_is_empty() {
        let m = fill_polygons(10, 10, &[circle(-50.0, -50.0, 5.0, 16)]);
        assert!(m.as_slice().iter().all(|&v| !v));
    }
}
