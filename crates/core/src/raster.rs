//! Polygon rasterization at pixel centres.
//!
//! A pixel `(row j, col i)` is inside a set of closed polygons when its centre `(x, y) = (i, j)`
//! is inside by the even-odd rule, so nested polygons make holes. Scanline fill: for every row
//! the crossings of the line `y = j` with the polygon edges are sorted and the spans between
//! pairs are filled. Edges are treated half-open in `y` so that a vertex on a scanline is
//! counted once. Cost is O(rows × edges-per-row + pixels filled).

use crate::{Grid2, Point2};

/// Fills `polys` (closed, any orientation, even-odd rule) on a `rows × cols` grid of pixel centres.
pub fn fill_polygons(rows: usize, cols: usize, polys: &[Vec<Point2>]) -> Grid2<bool> {
    let mut out = Grid2::new(rows, cols, false);
    let mut xs: Vec<f64> = Vec::new();
    let (ymin, ymax) = polys
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    if !ymin.is_finite() || rows == 0 || cols == 0 {
        return out;
    }
    let r0 = ymin.ceil().max(0.0) as usize;
    let r1 = (ymax.floor().min(rows as f64 - 1.0)).max(-1.0);
    if r1 < 0.0 {
        return out;
    }
    for r in r0..=(r1 as usize) {
        let y = r as f64;
        xs.clear();
        for poly in polys {
            let n = poly.len();
            for k in 0..n {
                let a = poly[k];
                let b = poly[(k + 1) % n];
                if (a.y <= y) != (b.y <= y) {
                    xs.push(a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y));
                }
            }
        }
        xs.sort_by(|a, b| a.total_cmp(b));
        let row = out.row_mut(r);
        for pair in xs.chunks_exact(2) {
            let c0 = pair[0].ceil().max(0.0);
            let c1 = pair[1].floor().min(cols as f64 - 1.0);
            if c1 >= c0 {
                for v in &mut row[c0 as usize..=c1 as usize] {
                    *v = true;
                }
            }
        }
    }
    out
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

    #[test]
    fn polygon_outside_grid_is_empty() {
        let m = fill_polygons(10, 10, &[circle(-50.0, -50.0, 5.0, 16)]);
        assert!(m.as_slice().iter().all(|&v| !v));
    }
}
