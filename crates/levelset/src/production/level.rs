//! One level of the evolution: φ on the level's grid, the fused kernel over the whole grid or
//! over the narrow band's active tiles, the per-tile area statistics that keep the band and
//! the convergence test current, and the check loop with its stopping rules and warnings.

use eyeforge_core::Grid2;
use rayon::prelude::*;

use super::resample::Frame;
use super::{
    step, Control, ProductionParams, Progress, StopReason, Warning, BAND_TILE_COLS, BAND_TILE_ROWS,
};
use crate::edge::EdgeMap;
use crate::kernel::{grad_matches, update_rect, Coeffs, Scratch};

/// Rows per parallel work item of the dense update.
const DENSE_STRIP_ROWS: usize = 64;
/// Columns per block of the dense update (the kernel's row rings then stay in L1).
const DENSE_BLOCK_COLS: usize = 512;
/// Width of the dense update's blocks along the left and right borders.
const DENSE_BORDER_COLS: usize = 8;

/// Per-tile bookkeeping of the narrow band.
pub(super) struct Band {
    trows: usize,
    tcols: usize,
    /// Tiles updated in the current iteration: the front tiles dilated by one tile.
    active: Vec<bool>,
    /// The indices of the `active` tiles.
    pub(super) active_list: Vec<u32>,
    /// The tiles active in the previous iteration.
    prev_list: Vec<u32>,
    /// Iteration at which each tile was last active (−∞ as `i64::MIN / 2`).
    last_active: Vec<i64>,
    /// Pixels with φ < 0 per tile.
    neg: Vec<u32>,
    /// Boundary pixels per tile.
    boundary: Vec<u32>,
    /// Fixed-point sub-pixel area per tile.
    frac: Vec<u64>,
}

impl Band {
    /// The new active set: the tiles of `front` dilated by one tile (3 × 3). The current active
    /// set becomes the previous one.
    fn set_active_around(&mut self, front: &[u32]) {
        for &t in &self.active_list {
            self.active[t as usize] = false;
        }
        let mut list = std::mem::take(&mut self.prev_list);
        list.clear();
        let (trows, tcols) = (self.trows, self.tcols);
        for &t in front {
            let (ti, tj) = (t as usize / tcols, t as usize % tcols);
            for a in ti.saturating_sub(1)..(ti + 2).min(trows) {
                for b in tj.saturating_sub(1)..(tj + 2).min(tcols) {
                    let u = a * tcols + b;
                    if !self.active[u] {
                        self.active[u] = true;
                        list.push(u as u32);
                    }
                }
            }
        }
        self.prev_list = std::mem::replace(&mut self.active_list, list);
    }
}

pub(super) struct Level<'a> {
    edge: &'a EdgeMap,
    coeffs: Coeffs,
    c0: f32,
    pub(super) cur: Grid2<f32>,
    next: Grid2<f32>,
    pub(super) band: Option<Band>,
    iter: i64,
    /// ∇g is recomputed from g in the kernel (saves streaming v_x, v_y from memory).
    grad_from_g: bool,
}

/// Statistics of one tile: pixels with φ < 0, boundary pixels, whether it is a front tile, and
/// the fixed-point sub-pixel area.
///
/// A boundary pixel is inside with a 4-neighbour outside. A front tile holds a pixel whose
/// 4-neighbour has the other sign, or a pixel in the Dirac support (|φ| ≤ ε, and |φ| < c0 so
/// that clamped far-field pixels never count).
fn tile_stats(
    phi: &Grid2<f32>,
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
    eps: f32,
    cap: f32,
) -> TileStats {
    let (rows, cols) = phi.shape();
    let mut neg = 0u32;
    let mut boundary = 0u32;
    let mut front = false;
    let mut frac = 0u64;
    let one = SUBPIXEL_ONE as f32;
    for r in r0..r1 {
        let row = phi.row(r);
        // A missing neighbour (outside the grid) never differs: use the pixel's own row.
        let up = if r > 0 { phi.row(r - 1) } else { row };
        let down = if r + 1 < rows { phi.row(r + 1) } else { row };
        // Branch-free over the tile's columns so the loop vectorizes; u32 sums per row
        // (≤ BAND_TILE_COLS × 2^16 fits).
        let mut fr = 0u32;
        let mut fnt = false;
        for c in c0..c1 {
            let v = row[c];
            let inside = v < 0.0;
            let l = row[c.saturating_sub(1)] < 0.0;
            let rt = row[(c + 1).min(cols - 1)] < 0.0;
            let cross = (l != inside)
                | (rt != inside)
                | ((up[c] < 0.0) != inside)
                | ((down[c] < 0.0) != inside);
            neg += inside as u32;
            fr += ((0.5 - v).clamp(0.0, 1.0) * one) as u32;
            boundary += (inside & cross) as u32;
            fnt |= cross | ((v.abs() <= eps) & (v.abs() < cap));
        }
        frac += fr as u64;
        front |= fnt;
    }
    TileStats {
        neg,
        boundary,
        front,
        frac,
    }
}

/// Fixed-point unit of the sub-pixel area (integer sums are exact, so the area does not depend
/// on the order of summation or on the number of threads).
pub(super) const SUBPIXEL_ONE: u64 = 1 << 16;

#[derive(Clone, Copy, Debug, Default)]
struct TileStats {
    neg: u32,
    boundary: u32,
    front: bool,
    /// Σ clamp(½ − φ, 0, 1) in units of 1/SUBPIXEL_ONE.
    frac: u64,
}

/// Area measures of a level.
#[derive(Clone, Copy, Debug)]
pub(super) struct Measure {
    /// Pixels with φ < 0.
    pub(super) area: u64,
    /// Inside pixels with a 4-neighbour outside.
    boundary: u64,
    /// Sub-pixel area Σ clamp(½ − φ, 0, 1), exact for a signed distance φ and a straight front.
    pub(super) subpixel: f64,
}

impl<'a> Level<'a> {
    pub(super) fn new(
        edge: &'a EdgeMap,
        mask: &Grid2<bool>,
        coeffs: &Coeffs,
        c0: f32,
        narrow_band: bool,
    ) -> Self {
        // Both buffers straight from the mask (cheaper than copying the first).
        let cur = step(mask, c0);
        let next = step(mask, c0);
        let (rows, cols) = cur.shape();
        let band = narrow_band.then(|| {
            let trows = rows.div_ceil(BAND_TILE_ROWS);
            let tcols = cols.div_ceil(BAND_TILE_COLS);
            let n = trows * tcols;
            Band {
                trows,
                tcols,
                active: vec![false; n],
                active_list: Vec::new(),
                prev_list: Vec::new(),
                last_active: vec![i64::MIN / 2; n],
                neg: vec![0; n],
                boundary: vec![0; n],
                frac: vec![0; n],
            }
        });
        let grad_from_g = grad_matches(edge);
        let mut lv = Self {
            edge,
            coeffs: *coeffs,
            c0,
            cur,
            next,
            band,
            iter: 0,
            grad_from_g,
        };
        if let Some(band) = lv.band.as_mut() {
            let front = Self::initial_stats(mask, &lv.cur, band, lv.coeffs.eps, c0);
            band.set_active_around(&front);
        }
        lv
    }

    /// The statistics of every tile of the step φ = ±c0 made from `mask` ([`step`]); returns
    /// the front tiles. A tile whose mask is uniform over the tile and its one-pixel rim gets
    /// them without reading φ (what [`tile_stats`] would find there: no boundary, no front, and
    /// every pixel's sub-pixel share of ∓c0); the others are scanned.
    fn initial_stats(
        mask: &Grid2<bool>,
        phi: &Grid2<f32>,
        band: &mut Band,
        eps: f32,
        c0: f32,
    ) -> Vec<u32> {
        let (rows, cols) = phi.shape();
        let tcols = band.tcols;
        let one = SUBPIXEL_ONE as f32;
        let share = |v: f32| ((0.5 - v).clamp(0.0, 1.0) * one) as u32 as u64;
        let (in_share, out_share) = (share(-c0), share(c0));
        let stats: Vec<Vec<TileStats>> = (0..band.trows)
            .into_par_iter()
            .map(|ti| {
                let r0 = ti * BAND_TILE_ROWS;
                let r1 = (r0 + BAND_TILE_ROWS).min(rows);
                (0..tcols)
                    .map(|tj| {
                        let c0_ = tj * BAND_TILE_COLS;
                        let c1 = (c0_ + BAND_TILE_COLS).min(cols);
                        let first = mask[(r0, c0_)];
                        let uniform = (r0.saturating_sub(1)..(r1 + 1).min(rows)).all(|r| {
                            mask.row(r)[c0_.saturating_sub(1)..(c1 + 1).min(cols)]
                                .iter()
                                .all(|&v| v == first)
                        });
                        if uniform {
                            let n = ((r1 - r0) * (c1 - c0_)) as u64;
                            TileStats {
                                neg: if first { n as u32 } else { 0 },
                                boundary: 0,
                                front: false,
                                frac: n * if first { in_share } else { out_share },
                            }
                        } else {
                            tile_stats(phi, r0, r1, c0_, c1, eps, c0)
                        }
                    })
                    .collect()
            })
            .collect();
        let mut front = Vec::new();
        for (t, s) in stats.into_iter().flatten().enumerate() {
            band.neg[t] = s.neg;
            band.boundary[t] = s.boundary;
            band.frac[t] = s.frac;
            if s.front {
                front.push(t as u32);
            }
        }
        front
    }

    /// Recomputes the statistics of the tiles listed in `which`; returns those of them that are
    /// front tiles (a tile not recomputed did not change, and a new sign change next to it is
    /// seen by the recomputed neighbour).
    fn refresh_stats(
        phi: &Grid2<f32>,
        band: &mut Band,
        which: &[u32],
        eps: f32,
        c0: f32,
    ) -> Vec<u32> {
        let (rows, cols) = phi.shape();
        let tcols = band.tcols;
        let stats: Vec<TileStats> = which
            .par_iter()
            .with_min_len(16)
            .map(|&t| {
                let (ti, tj) = (t as usize / tcols, t as usize % tcols);
                let r0 = ti * BAND_TILE_ROWS;
                let c0_ = tj * BAND_TILE_COLS;
                tile_stats(
                    phi,
                    r0,
                    (r0 + BAND_TILE_ROWS).min(rows),
                    c0_,
                    (c0_ + BAND_TILE_COLS).min(cols),
                    eps,
                    c0,
                )
            })
            .collect();
        let mut front = Vec::new();
        for (&t, s) in which.iter().zip(stats) {
            let i = t as usize;
            band.neg[i] = s.neg;
            band.boundary[i] = s.boundary;
            band.frac[i] = s.frac;
            if s.front {
                front.push(t);
            }
        }
        front
    }

    pub(super) fn iterate(&mut self) {
        let (rows, cols) = self.cur.shape();
        let (cur, edge, co, grad) = (&self.cur, self.edge, &self.coeffs, self.grad_from_g);
        match &mut self.band {
            None => {
                self.next
                    .as_mut_slice()
                    .par_chunks_mut(DENSE_STRIP_ROWS * cols)
                    .enumerate()
                    .for_each_init(Scratch::default, |sc, (i, strip)| {
                        let r0 = i * DENSE_STRIP_ROWS;
                        let r1 = (r0 + DENSE_STRIP_ROWS).min(rows);
                        // Column blocks keep the row rings in L1; narrow blocks along the left
                        // and right borders take the mirrored ghost columns.
                        let edge_w = DENSE_BORDER_COLS.min(cols);
                        update_rect(cur, edge, co, r0, r1, 0, edge_w, strip, sc, grad);
                        let last = cols.saturating_sub(DENSE_BORDER_COLS).max(edge_w);
                        let mut a = edge_w;
                        while a < last {
                            let b = (a + DENSE_BLOCK_COLS).min(last);
                            update_rect(cur, edge, co, r0, r1, a, b, strip, sc, grad);
                            a = b;
                        }
                        update_rect(cur, edge, co, r0, r1, last, cols, strip, sc, grad);
                    });
                std::mem::swap(&mut self.cur, &mut self.next);
            }
            Some(band) => {
                let it = self.iter;
                let c0 = self.c0;
                let tcols = band.tcols;
                let (active, last) = (&band.active, &band.last_active);
                self.next
                    .as_mut_slice()
                    .par_chunks_mut(BAND_TILE_ROWS * cols)
                    .enumerate()
                    .for_each_init(Scratch::default, |sc, (ti, strip)| {
                        let r0 = ti * BAND_TILE_ROWS;
                        let r1 = (r0 + BAND_TILE_ROWS).min(rows);
                        let mut tj = 0;
                        while tj < tcols {
                            let t = ti * tcols + tj;
                            if active[t] {
                                let start = tj;
                                while tj < tcols && active[ti * tcols + tj] {
                                    tj += 1;
                                }
                                let c1 = (tj * BAND_TILE_COLS).min(cols);
                                update_rect(
                                    cur,
                                    edge,
                                    co,
                                    r0,
                                    r1,
                                    start * BAND_TILE_COLS,
                                    c1,
                                    strip,
                                    sc,
                                    grad,
                                );
                            } else {
                                if it - last[t] <= 2 {
                                    // Left the band in the last two iterations: clamp to the flat
                                    // far-field value ±c0 and bring this buffer up to date.
                                    let a = tj * BAND_TILE_COLS;
                                    let b = (a + BAND_TILE_COLS).min(cols);
                                    for r in r0..r1 {
                                        let o = (r - r0) * cols;
                                        for (d, &s) in
                                            strip[o + a..o + b].iter_mut().zip(&cur.row(r)[a..b])
                                        {
                                            *d = if s < 0.0 { -c0 } else { c0 };
                                        }
                                    }
                                }
                                tj += 1;
                            }
                        }
                    });
                std::mem::swap(&mut self.cur, &mut self.next);
                // Changed this iteration: the tiles updated and those clamped on leaving the
                // band (active in the previous iteration, not now).
                let mut changed = band.active_list.clone();
                changed.extend(
                    band.prev_list
                        .iter()
                        .copied()
                        .filter(|&t| !band.active[t as usize]),
                );
                for &t in &band.active_list {
                    band.last_active[t as usize] = it;
                }
                let front = Self::refresh_stats(&self.cur, band, &changed, co.eps, c0);
                band.set_active_around(&front);
            }
        }
        self.iter += 1;
    }

    /// Area measures at this level (integer sums: independent of the thread count).
    pub(super) fn measure(&self) -> Measure {
        let (area, boundary, frac) = match &self.band {
            Some(b) => (
                b.neg.iter().map(|&v| v as u64).sum(),
                b.boundary.iter().map(|&v| v as u64).sum(),
                b.frac.iter().sum(),
            ),
            None => {
                let (rows, cols) = self.cur.shape();
                let phi = &self.cur;
                (0..rows)
                    .into_par_iter()
                    .map(|r| {
                        let s = tile_stats(phi, r, r + 1, 0, cols, 0.0, 0.0);
                        (s.neg as u64, s.boundary as u64, s.frac)
                    })
                    .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2))
            }
        };
        Measure {
            area,
            boundary,
            subpixel: frac as f64 / SUBPIXEL_ONE as f64,
        }
    }

    /// Whether a frame pixel is inside but was outside the initial region.
    fn touches_border(&self, init: &Frame) -> bool {
        let (rows, cols) = self.cur.shape();
        let hit = |r: usize, c: usize, was: bool| self.cur[(r, c)] < 0.0 && !was;
        (0..cols).any(|c| hit(0, c, init.top[c]) || hit(rows - 1, c, init.bottom[c]))
            || (0..rows).any(|r| hit(r, 0, init.left[r]) || hit(r, cols - 1, init.right[r]))
    }

    pub(super) fn run(
        &mut self,
        level: usize,
        cap: usize,
        p: &ProductionParams,
        init: &Frame,
        warnings: &mut Vec<Warning>,
        observer: &mut dyn FnMut(&Progress) -> Control,
    ) -> (StopReason, usize) {
        let scale = (1u64 << (2 * level)) as f64;
        let mut done = 0usize;
        let mut prev: Option<f64> = None;
        loop {
            if done >= cap {
                return (StopReason::MaxIterations, done);
            }
            let n = p.check_every.min(cap - done);
            for _ in 0..n {
                self.iterate();
            }
            done += n;
            let Measure {
                area,
                boundary,
                subpixel,
            } = self.measure();
            let area_px = area as f64 * scale;
            if !warnings.contains(&Warning::ReachedBorder) && self.touches_border(init) {
                warnings.push(Warning::ReachedBorder);
            }
            let progress = Progress {
                level,
                iteration: done,
                max_iterations: cap,
                area_px,
                area_subpx: subpixel * scale,
                phi: &self.cur,
            };
            if observer(&progress) == Control::Stop {
                return (StopReason::Cancelled, done);
            }
            if area == 0 {
                warnings.push(Warning::Vanished);
                return (StopReason::Vanished, done);
            }
            if let Some(limit_px) = p.max_area_px {
                if area_px > limit_px {
                    warnings.push(Warning::AreaLimit { area_px, limit_px });
                    return (StopReason::AreaLimit, done);
                }
            }
            if let Some(prev) = prev {
                if (subpixel - prev).abs() <= p.area_tolerance * boundary.max(1) as f64 {
                    return (StopReason::Converged, done);
                }
            }
            prev = Some(subpixel);
        }
    }

    pub(super) fn into_phi(self) -> Grid2<f32> {
        self.cur
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcut for uniform tiles gives what scanning every tile of the step φ gives.
    #[test]
    fn initial_stats_equal_a_full_scan() {
        for (rows, cols, c0) in [(3, 5, 2.0f32), (17, 35, 2.0), (40, 50, 0.3), (64, 33, 1.0)] {
            let mask = Grid2::from_fn(rows, cols, |r, c| {
                let (y, x) = (r as f64 - rows as f64 / 2.0, c as f64 - cols as f64 / 3.0);
                x * x + 1.7 * y * y < (rows * cols) as f64 / 9.0 || (r * 7 + c * 3) % 41 == 0
            });
            let phi = step(&mask, c0);
            let (trows, tcols) = (rows.div_ceil(BAND_TILE_ROWS), cols.div_ceil(BAND_TILE_COLS));
            let n = trows * tcols;
            let band = || Band {
                trows,
                tcols,
                active: vec![false; n],
                active_list: Vec::new(),
                prev_list: Vec::new(),
                last_active: vec![0; n],
                neg: vec![7; n],
                boundary: vec![7; n],
                frac: vec![7; n],
            };
            let (mut a, mut b) = (band(), band());
            let fa = Level::initial_stats(&mask, &phi, &mut a, 0.5, c0);
            let all: Vec<u32> = (0..n as u32).collect();
            let fb = Level::refresh_stats(&phi, &mut b, &all, 0.5, c0);
            assert_eq!(fa, fb, "{rows}×{cols}");
            assert_eq!(a.neg, b.neg);
            assert_eq!(a.boundary, b.boundary);
            assert_eq!(a.frac, b.frac);
            assert!(!fa.is_empty());
        }
    }

    /// The active set is the 3 × 3 dilation of the front tiles, and the previous one is kept.
    #[test]
    fn active_set_is_the_dilated_front() {
        let (trows, tcols) = (5, 7);
        let n = trows * tcols;
        let mut b = Band {
            trows,
            tcols,
            active: vec![false; n],
            active_list: Vec::new(),
            prev_list: Vec::new(),
            last_active: vec![0; n],
            neg: vec![0; n],
            boundary: vec![0; n],
            frac: vec![0; n],
        };
        b.set_active_around(&[0, 8]);
        let mut got = b.active_list.clone();
        got.sort_unstable();
        assert_eq!(got, vec![0, 1, 2, 7, 8, 9, 14, 15, 16]);
        b.set_active_around(&[34]);
        assert_eq!(b.prev_list.len(), 9);
        let mut got = b.active_list.clone();
        got.sort_unstable();
        assert_eq!(got, vec![26, 27, 33, 34]);
        assert_eq!(b.active.iter().filter(|&&v| v).count(), 4);
    }
}
