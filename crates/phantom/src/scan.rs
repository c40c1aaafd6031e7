//! Scanline rasterization of polygon sets with edges bucketed per pixel row.
//!
//! [`EdgeTable::fill_row`] reproduces `eyeforge_core::raster::fill_polygons` bit for bit (same
//! crossing formula, half-open edges in `y`, even-odd pairing, spans `[⌈x₀⌉, ⌊x₁⌋]`), so labels
//! painted here equal the core fill of the truth polygons; [`EdgeTable::add_coverage`] gives
//! exact horizontal coverage on sub-scanlines for anti-aliased rendering.

use eyeforge_core::Grid2;
use rayon::prelude::*;

/// The edges of a polygon set, bucketed by the pixel rows `j` whose band `[j − ½, j + ½]`
/// they touch.
pub(crate) struct EdgeTable {
    edges: Vec<[f64; 4]>,
    start: Vec<u32>,
    idx: Vec<u32>,
    rows: usize,
}

impl EdgeTable {
    /// Builds the table for `polys` (closed, pixel coordinates) on a grid of `rows` rows.
    pub fn new(polys: &[Vec<[f64; 2]>], rows: usize) -> Self {
        let mut edges = Vec::new();
        for p in polys {
            let n = p.len();
            for k in 0..n {
                let a = p[k];
                let b = p[(k + 1) % n];
                if a[1] != b[1] {
                    edges.push([a[0], a[1], b[0], b[1]]);
                }
            }
        }
        let range = |e: &[f64; 4]| -> Option<(usize, usize)> {
            let (lo, hi) = (e[1].min(e[3]), e[1].max(e[3]));
            let j0 = (lo - 0.5).ceil().max(0.0);
            let j1 = (hi + 0.5).floor().min(rows as f64 - 1.0);
            (rows > 0 && j1 >= j0).then_some((j0 as usize, j1 as usize))
        };
        let mut count = vec![0u32; rows + 1];
        for e in &edges {
            if let Some((j0, j1)) = range(e) {
                for c in &mut count[j0..=j1] {
                    *c += 1;
                }
            }
        }
        let mut start = vec![0u32; rows + 1];
        for j in 0..rows {
            start[j + 1] = start[j] + count[j];
        }
        let mut fill = start.clone();
        let mut idx = vec![0u32; start[rows] as usize];
        for (i, e) in edges.iter().enumerate() {
            if let Some((j0, j1)) = range(e) {
                for f in &mut fill[j0..=j1] {
                    idx[*f as usize] = i as u32;
                    *f += 1;
                }
            }
        }
        Self {
            edges,
            start,
            idx,
            rows,
        }
    }

    /// Sorted crossings of the line `y` (which must lie in the band of `row`).
    #[inline]
    pub fn crossings(&self, row: usize, y: f64, xs: &mut Vec<f64>) {
        xs.clear();
        if row >= self.rows {
            return;
        }
        for &i in &self.idx[self.start[row] as usize..self.start[row + 1] as usize] {
            let [ax, ay, bx, by] = self.edges[i as usize];
            if (ay <= y) != (by <= y) {
                xs.push(ax + (y - ay) * (bx - ax) / (by - ay));
            }
        }
        xs.sort_by(|a, b| a.total_cmp(b));
    }

    /// Calls `f(c0, c1)` for each filled span of row `row` at pixel centres, as
    /// `fill_polygons` does.
    #[inline]
    pub fn fill_row(
        &self,
        row: usize,
        cols: usize,
        xs: &mut Vec<f64>,
        mut f: impl FnMut(usize, usize),
    ) {
        self.crossings(row, row as f64, xs);
        for pair in xs.chunks_exact(2) {
            let c0 = pair[0].ceil().max(0.0);
            let c1 = pair[1].floor().min(cols as f64 - 1.0);
            if c1 >= c0 {
                f(c0 as usize, c1 as usize);
            }
        }
    }

    /// Adds `w ×` the horizontal coverage of the spans on the line `y` to `cov` (one value per
    /// pixel `i`, extent `[i − ½, i + ½]`); returns the touched column range.
    #[inline]
    pub fn add_coverage(
        &self,
        row: usize,
        y: f64,
        w: f32,
        cov: &mut [f32],
        xs: &mut Vec<f64>,
    ) -> Option<(usize, usize)> {
        self.crossings(row, y, xs);
        let cols = cov.len();
        let mut touched: Option<(usize, usize)> = None;
        for pair in xs.chunks_exact(2) {
            let x0 = pair[0].max(-0.5);
            let x1 = pair[1].min(cols as f64 - 0.5);
            if x1 <= x0 {
                continue;
            }
            let i0 = (x0 + 0.5).floor() as usize;
            let i1 = ((x1 + 0.5).ceil() as usize).saturating_sub(1).min(cols - 1);
            for (i, c) in cov.iter_mut().enumerate().take(i1 + 1).skip(i0) {
                let lo = x0.max(i as f64 - 0.5);
                let hi = x1.min(i as f64 + 0.5);
                if hi > lo {
                    *c += w * (hi - lo) as f32;
                }
            }
            touched = Some(match touched {
                None => (i0, i1),
                Some((a, b)) => (a.min(i0), b.max(i1)),
            });
        }
        touched
    }
}

/// Paints `labels` from per-tissue tables; returns the grid and the number of pixels that two
/// tissues both claimed (0 for a valid partition).
pub(crate) fn paint_labels(
    tables: &[(u8, EdgeTable)],
    rows: usize,
    cols: usize,
) -> (Grid2<u8>, usize) {
    let mut data = vec![0u8; rows * cols];
    let conflicts: usize = data
        .par_chunks_mut(cols.max(1))
        .enumerate()
        .map_init(Vec::new, |xs, (j, row)| {
            let mut c = 0usize;
            for (label, t) in tables {
                t.fill_row(j, cols, xs, |c0, c1| {
                    for v in &mut row[c0..=c1] {
                        if *v != 0 {
                            c += 1;
                        }
                        *v = *label;
                    }
                });
            }
            c
        })
        .sum();
    (Grid2::from_vec(rows, cols, data).expect("size"), conflicts)
}

/// The filled mask of one table (identical to `fill_polygons`).
pub(crate) fn fill_mask(t: &EdgeTable, rows: usize, cols: usize) -> Grid2<bool> {
    let mut data = vec![false; rows * cols];
    data.par_chunks_mut(cols.max(1))
        .enumerate()
        .for_each_init(Vec::new, |xs, (j, row)| {
            t.fill_row(j, cols, xs, |c0, c1| row[c0..=c1].fill(true));
        });
    Grid2::from_vec(rows, cols, data).expect("size")
}

/// Number of pixels where the fill of `t` differs from `labels ∈ set`.
pub(crate) fn mismatch(t: &EdgeTable, labels: &Grid2<u8>, set: &[u8]) -> usize {
    let (rows, cols) = labels.shape();
    (0..rows)
        .into_par_iter()
        .map_init(
            || (Vec::new(), vec![false; cols]),
            |(xs, m), j| {
                m.fill(false);
                t.fill_row(j, cols, xs, |c0, c1| m[c0..=c1].fill(true));
                labels
                    .row(j)
                    .iter()
                    .zip(m.iter())
                    .filter(|(l, f)| set.contains(l) != **f)
                    .count()
            },
        )
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_core::{raster::fill_polygons, Point2};

    #[test]
    fn matches_core_fill() {
        let poly: Vec<[f64; 2]> = (0..97)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 97.0;
                let r = 20.0 + 6.0 * (5.0 * t).sin();
                [40.3 + r * t.cos(), 35.0 + r * t.sin()]
            })
            .collect();
        let hole: Vec<[f64; 2]> = vec![[35.0, 30.0], [45.5, 31.0], [44.0, 40.0], [36.0, 39.0]];
        let polys = vec![poly, hole];
        let t = EdgeTable::new(&polys, 70);
        let ours = fill_mask(&t, 70, 80);
        let pp: Vec<Vec<Point2>> = polys
            .iter()
            .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
            .collect();
        assert_eq!(ours, fill_polygons(70, 80, &pp));
    }

    #[test]
    fn coverage_of_a_square_is_its_area() {
        let sq = vec![vec![[2.2, 3.1], [7.7, 3.1], [7.7, 6.3], [2.2, 6.3]]];
        let t = EdgeTable::new(&sq, 10);
        let mut total = 0.0f32;
        let mut xs = Vec::new();
        for j in 0..10 {
            let mut cov = vec![0.0f32; 12];
            for k in 0..4 {
                let y = j as f64 - 0.375 + 0.25 * k as f64;
                t.add_coverage(j, y, 0.25, &mut cov, &mut xs);
            }
            total += cov.iter().sum::<f32>();
        }
        assert!((total - 5.5 * 3.2).abs() < 0.5, "{total}");
    }
}
