//! Production mode: `f32`, mirrored (Neumann) ghost cells, fused multi-threaded kernel,
//! narrow band, convergence test, leak warnings and coarse-to-fine evolution.

use std::fmt;

use eyeforge_core::Grid2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::edge::{EdgeMap, EdgePyramid};
use crate::kernel::{grad_matches, update_rect, Coeffs, Scratch};
use crate::params::{DrlseParams, Padding};
use crate::LevelSetError;

/// Rows per tile of the narrow band.
pub const BAND_TILE_ROWS: usize = 8;
/// Columns per tile of the narrow band.
pub const BAND_TILE_COLS: usize = 16;
/// Rows per parallel work item of the dense update.
const DENSE_STRIP_ROWS: usize = 64;
/// Columns per block of the dense update (the kernel's row rings then stay in L1).
const DENSE_BLOCK_COLS: usize = 512;
/// Width of the dense update's blocks along the left and right borders.
const DENSE_BORDER_COLS: usize = 8;

/// Parameters of [`evolve`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProductionParams {
    /// The DRLSE model parameters (pixels of the full-resolution image).
    pub drlse: DrlseParams,
    /// Iteration cap of the full-resolution level, or of the coarsest level when coarse-to-fine
    /// is on (finer levels then get [`ProductionParams::fine_iterations`]).
    pub max_iterations: usize,
    /// Convergence check period in iterations (≥ 1). The observer is called at every check.
    pub check_every: usize,
    /// Convergence tolerance, in pixels of mean front displacement per check period:
    /// converged when |Ã − Ã_prev| ≤ `area_tolerance` × L between two consecutive checks,
    /// where Ã = Σ clamp(½ − φ, 0, 1) is the sub-pixel area (φ is close to a signed distance
    /// at the front) and L the number of boundary pixels (inside pixels with a 4-neighbour
    /// outside), both at the current level. Since ΔÃ/L is the mean normal displacement of the
    /// front, the rule does not depend on the image size. The sub-pixel area matters: a front
    /// creeping at a fraction of a pixel per period often leaves the pixel count unchanged.
    pub area_tolerance: f64,
    /// Update only a narrow band of tiles around the front (default `true`).
    pub narrow_band: bool,
    /// Number of coarse pyramid levels to evolve on before the full resolution (0 = off).
    /// Limited to the levels the [`EdgePyramid`] holds.
    pub coarse_to_fine: usize,
    /// Leak limit: when the region holds more than this many (full-resolution) pixels, the
    /// evolution stops with [`StopReason::AreaLimit`] and [`Warning::AreaLimit`].
    pub max_area_px: Option<f64>,
    /// Border padding of the edge map's Gaussian (default [`Padding::Replicate`]); the evolution
    /// itself always uses mirrored ghost cells (∂φ/∂n = 0).
    pub padding: Padding,
    /// Coarse-to-fine: iteration cap of every level finer than the coarsest (default 60, at
    /// most `max_iterations`). The
    /// coarsest level does the travelling; finer levels only settle the upsampled front
    /// (about 2 px from its edge) onto the finer edge map.
    pub fine_iterations: usize,
    /// Coarse-to-fine: the balloon weight at levels finer than the coarsest, as a fraction of α
    /// (default 0: the edge term alone settles the front, as in the α = 0 refinement of
    /// Li et al.'s demos; a balloon tuned at the coarse scale leaks at the fine one).
    pub fine_alpha: f64,
}

impl Default for ProductionParams {
    fn default() -> Self {
        Self {
            drlse: DrlseParams::default(),
            max_iterations: 3000,
            check_every: 10,
            area_tolerance: 0.02,
            narrow_band: true,
            coarse_to_fine: 0,
            max_area_px: None,
            padding: Padding::Replicate,
            fine_iterations: 60,
            fine_alpha: 0.0,
        }
    }
}

impl ProductionParams {
    /// Validates the DRLSE parameters, `check_every ≥ 1`, `area_tolerance` finite and ≥ 0, and
    /// `max_area_px` finite and positive when set.
    pub fn validate(&self) -> Result<(), LevelSetError> {
        self.drlse.validate()?;
        if !(self.fine_alpha.is_finite() && self.fine_alpha >= 0.0) {
            return Err(LevelSetError::InvalidSetting {
                name: "fine_alpha",
                value: self.fine_alpha.to_string(),
                requirement: "finite and ≥ 0",
            });
        }
        if self.check_every == 0 {
            return Err(LevelSetError::InvalidSetting {
                name: "check_every",
                value: "0".into(),
                requirement: "at least 1",
            });
        }
        if !(self.area_tolerance.is_finite() && self.area_tolerance >= 0.0) {
            return Err(LevelSetError::InvalidSetting {
                name: "area_tolerance",
                value: self.area_tolerance.to_string(),
                requirement: "finite and non-negative",
            });
        }
        if let Some(a) = self.max_area_px {
            if !(a.is_finite() && a > 0.0) {
                return Err(LevelSetError::InvalidSetting {
                    name: "max_area_px",
                    value: a.to_string(),
                    requirement: "finite and positive",
                });
            }
        }
        Ok(())
    }
}

/// What the observer tells [`evolve`] to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Keep going.
    Continue,
    /// Stop now ([`StopReason::Cancelled`]).
    Stop,
}

/// The state of an evolution at a convergence check.
#[derive(Debug)]
pub struct Progress<'a> {
    /// Pyramid level being evolved (0 = full resolution).
    pub level: usize,
    /// Iterations done at this level.
    pub iteration: usize,
    /// Iteration cap of this level.
    pub max_iterations: usize,
    /// Pixels with φ < 0, in full-resolution pixels (level pixels × 4^level).
    pub area_px: f64,
    /// Sub-pixel area Σ clamp(½ − φ, 0, 1), in full-resolution pixels.
    pub area_subpx: f64,
    /// φ at this level.
    pub phi: &'a Grid2<f32>,
}

/// Why an evolution stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The enclosed area stopped changing (see [`ProductionParams::area_tolerance`]).
    Converged,
    /// The iteration cap was reached.
    MaxIterations,
    /// The observer returned [`Control::Stop`].
    Cancelled,
    /// The region grew past [`ProductionParams::max_area_px`].
    AreaLimit,
    /// No pixel is inside any more.
    Vanished,
}

/// Something the caller should know about the result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Warning {
    /// The region reached the image frame outside the initial region (a likely leak).
    ReachedBorder,
    /// The region grew past the area limit.
    AreaLimit {
        /// The area reached, full-resolution pixels.
        area_px: f64,
        /// The limit, full-resolution pixels.
        limit_px: f64,
    },
    /// The region shrank to nothing.
    Vanished,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Warning::ReachedBorder => {
                write!(f, "the contour reached the image border, so the region has probably leaked out of the object")
            }
            Warning::AreaLimit { area_px, limit_px } => write!(
                f,
                "the region grew to {area_px:.0} pixels, past the limit of {limit_px:.0} pixels, so the evolution was stopped as a likely leak"
            ),
            Warning::Vanished => write!(f, "the region shrank to nothing: no pixel is inside the contour any more"),
        }
    }
}

/// The result of [`evolve`].
#[derive(Clone, Debug)]
pub struct Evolution {
    /// Final φ at full resolution (φ < 0 inside). When the evolution stopped at a coarse level,
    /// this is the c0-step of the upsampled region.
    pub phi: Grid2<f32>,
    /// Iterations run, all levels together.
    pub iterations: usize,
    /// Why it stopped.
    pub stop: StopReason,
    /// Warnings, each at most once.
    pub warnings: Vec<Warning>,
    /// Number of full-resolution pixels with φ < 0.
    pub area_px: f64,
    /// Sub-pixel area Σ clamp(½ − φ, 0, 1) of the final φ (exact for a signed-distance φ
    /// across a straight front).
    pub area_subpx: f64,
}

/// Evolves the DRLSE edge model (Li et al. 2010, Eq. (30)) from the region `init` (true inside,
/// the shape of the pyramid's level 0) until convergence, the iteration cap, a leak stop or
/// cancellation by `observer`, which is called at every check (every `check_every` iterations).
///
/// With `coarse_to_fine = K > 0` the evolution starts on level K with `init` box-downsampled
/// (a coarse pixel is inside when at least half of it is); at the end of each level φ is
/// bilinearly upsampled, thresholded at 0, and re-initialized as the c0-step of Li et al. 2010,
/// Eq. (32), on the next finer level.
///
/// The result is bit-identical whatever the number of rayon threads.
pub fn evolve(
    edges: &EdgePyramid,
    init: &Grid2<bool>,
    p: &ProductionParams,
    observer: &mut dyn FnMut(&Progress) -> Control,
) -> Result<Evolution, LevelSetError> {
    p.validate()?;
    let base = edges.level(0);
    for (vx, vy) in base.grad.iter() {
        for got in [vx.shape(), vy.shape()] {
            if got != base.shape() {
                return Err(LevelSetError::ShapeMismatch {
                    expected: base.shape(),
                    found: got,
                });
            }
        }
    }
    if init.shape() != base.shape() {
        return Err(LevelSetError::ShapeMismatch {
            expected: base.shape(),
            found: init.shape(),
        });
    }
    let (rows, cols) = base.shape();
    if rows < 3 || cols < 3 {
        return Err(LevelSetError::TooSmall { rows, cols });
    }
    if !init.as_slice().iter().any(|&v| v) {
        return Err(LevelSetError::EmptyInit);
    }
    let top = p.coarse_to_fine.min(edges.levels() - 1);
    let coeffs = Coeffs::new(&p.drlse);
    let c0 = p.drlse.c0 as f32;
    let mut warnings = Vec::new();
    let mut total = 0usize;
    let (mut mask, top_major) = downsample_mask(init, edges, top);
    let mut outcome = None;
    for k in (0..=top).rev() {
        let edge = edges.level(k);
        if mask.shape() != edge.shape() {
            return Err(LevelSetError::ShapeMismatch {
                expected: edge.shape(),
                found: mask.shape(),
            });
        }
        let cap = if k == top {
            p.max_iterations
        } else {
            p.fine_iterations.clamp(1, p.max_iterations)
        };
        // The initial region at this level (for the border-leak test); at the coarsest level
        // it is the mask the level starts from.
        let init_k = if k == 0 {
            Frame::of(init)
        } else if k == top {
            Frame::of(&mask)
        } else if top_major {
            // A majority cell at the coarsest level has a majority sub-cell at every finer
            // level (the sub-cells partition it), so level k uses the majority rule too and
            // only its frame cells are needed.
            downsample_frame(init, edges, k)
        } else {
            Frame::of(&downsample_mask(init, edges, k).0)
        };
        let fine_coeffs;
        let coeffs_k = if k == top {
            &coeffs
        } else {
            let mut d = p.drlse.clone();
            d.alpha *= p.fine_alpha;
            fine_coeffs = Coeffs::new(&d);
            &fine_coeffs
        };
        let mut lv = Level::new(edge, &mask, coeffs_k, c0, p.narrow_band);
        let (stop, iters) = lv.run(k, cap, p, &init_k, &mut warnings, observer);
        total += iters;
        // The level's area sums are current (kept per tile as the front moves).
        let sums = lv.measure();
        let phi = lv.into_phi();
        let terminal = matches!(
            stop,
            StopReason::Cancelled | StopReason::AreaLimit | StopReason::Vanished
        );
        if k == 0 {
            outcome = Some((phi, stop, Some(sums)));
            break;
        }
        let finer = if terminal { 0 } else { k - 1 };
        let shape = edges.level(finer).shape();
        mask = upsample_sign(&phi, shape, k - finer);
        if terminal {
            let phi = step(&mask, c0);
            outcome = Some((phi, stop, None));
            break;
        }
    }
    let (phi, stop, sums) = outcome.expect("level 0 is always evolved or an earlier level stops");
    let (area_px, area_subpx) = match sums {
        Some(m) => (m.area as f64, m.subpixel),
        None => {
            // One pass for both sums (integers: independent of the thread count).
            let (neg, frac): (u64, u64) = phi
                .as_slice()
                .par_iter()
                .map(|&v| {
                    (
                        u64::from(v < 0.0),
                        ((0.5 - v).clamp(0.0, 1.0) * SUBPIXEL_ONE as f32) as u64,
                    )
                })
                .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
            (neg as f64, frac as f64 / SUBPIXEL_ONE as f64)
        }
    };
    Ok(Evolution {
        phi,
        iterations: total,
        stop,
        warnings,
        area_px,
        area_subpx,
    })
}

/// The c0-step φ of Li et al. 2010, Eq. (32): −c0 inside, +c0 outside.
pub fn step(inside: &Grid2<bool>, c0: f32) -> Grid2<f32> {
    let (rows, cols) = inside.shape();
    // Written once, by both cores (at 4096² this is 64 MB).
    let v: Vec<f32> = inside
        .as_slice()
        .par_iter()
        .with_min_len(1 << 14)
        .map(|&v| if v { -c0 } else { c0 })
        .collect();
    Grid2::from_vec(rows, cols, v).expect("one value per mask pixel")
}

/// The fine rows (or columns) `[i f, (i + 1) f)` that coarse cell `i` of `cn` covers, the last
/// one also the remainder up to `n`.
fn cell_span(i: usize, f: usize, n: usize, cn: usize) -> (usize, usize) {
    (i * f, if i + 1 == cn { n } else { ((i + 1) * f).min(n) })
}

/// `init` at pyramid level `k`: a coarse pixel is inside when at least half of the
/// full-resolution pixels it covers are; when that leaves nothing inside, when any is. Also
/// returns whether the majority rule was used.
fn downsample_mask(init: &Grid2<bool>, edges: &EdgePyramid, k: usize) -> (Grid2<bool>, bool) {
    if k == 0 {
        return (init.clone(), true);
    }
    let (rows, cols) = init.shape();
    let (cr, cc) = edges.level(k).shape();
    let f = 1usize << k;
    // Coarse cell (i, j) covers fine rows and columns [i f, (i + 1) f), the last ones also
    // the remainder; counted row by row in parallel.
    let span = |i: usize, n: usize, cn: usize| cell_span(i, f, n, cn);
    // Per coarse row: the inside pixels of each fine column over the rows it covers, summed
    // over each coarse cell's columns; a cell is inside when the rule `inside(count, area)` says.
    let classify = |inside: &(dyn Fn(u32, u32) -> bool + Sync)| {
        let mut out = Grid2::new(cr, cc, false);
        let any = out
            .as_mut_slice()
            .par_chunks_mut(cc)
            .enumerate()
            .map_init(Vec::new, |col: &mut Vec<u32>, (i, o)| {
                let (r0, r1) = span(i, rows, cr);
                col.clear();
                col.resize(cols, 0);
                for r in r0..r1 {
                    for (s, &v) in col.iter_mut().zip(init.row(r)) {
                        *s += u32::from(v);
                    }
                }
                let mut any = false;
                for (j, o) in o.iter_mut().enumerate() {
                    let (c0, c1) = span(j, cols, cc);
                    let count: u32 = col[c0..c1].iter().sum();
                    *o = inside(count, ((r1 - r0) * (c1 - c0)) as u32);
                    any |= *o;
                }
                any
            })
            .reduce(|| false, |a, b| a | b);
        (out, any)
    };
    let (major, any) = classify(&|count, area| 2 * count >= area && count > 0);
    if any {
        (major, true)
    } else {
        (classify(&|count, _| count > 0).0, false)
    }
}

/// The initial region on the frame of a level: the only pixels the border-leak test reads.
struct Frame {
    top: Vec<bool>,
    bottom: Vec<bool>,
    left: Vec<bool>,
    right: Vec<bool>,
}

impl Frame {
    fn of(mask: &Grid2<bool>) -> Self {
        let (rows, cols) = mask.shape();
        Self {
            top: mask.row(0).to_vec(),
            bottom: mask.row(rows - 1).to_vec(),
            left: (0..rows).map(|r| mask[(r, 0)]).collect(),
            right: (0..rows).map(|r| mask[(r, cols - 1)]).collect(),
        }
    }
}

/// The frame of [`downsample_mask`]`(init, edges, k)` when it uses the majority rule, from the
/// full-resolution pixels under the frame cells only.
fn downsample_frame(init: &Grid2<bool>, edges: &EdgePyramid, k: usize) -> Frame {
    let (rows, cols) = init.shape();
    let (cr, cc) = edges.level(k).shape();
    let f = 1usize << k;
    let cell = |i: usize, j: usize| {
        let (r0, r1) = cell_span(i, f, rows, cr);
        let (c0, c1) = cell_span(j, f, cols, cc);
        let count: usize = (r0..r1)
            .map(|r| init.row(r)[c0..c1].iter().filter(|&&v| v).count())
            .sum();
        2 * count >= (r1 - r0) * (c1 - c0) && count > 0
    };
    Frame {
        top: (0..cc).map(|j| cell(0, j)).collect(),
        bottom: (0..cc).map(|j| cell(cr - 1, j)).collect(),
        left: (0..cr).map(|i| cell(i, 0)).collect(),
        right: (0..cr).map(|i| cell(i, cc - 1)).collect(),
    }
}

/// The region φ < 0 of a level, bilinearly upsampled by 2^`factor_log2` to `shape`.
fn upsample_sign(phi: &Grid2<f32>, shape: (usize, usize), factor_log2: usize) -> Grid2<bool> {
    let (cr, cc) = phi.shape();
    let f = (1usize << factor_log2) as f32;
    // Column weights are the same on every row: tabulate them once.
    let xs: Vec<(usize, usize, f32)> = (0..shape.1)
        .map(|c| {
            let x = ((c as f32 + 0.5) / f - 0.5).clamp(0.0, (cc - 1) as f32);
            let x0 = (x.floor() as usize).min(cc - 1);
            (x0, (x0 + 1).min(cc - 1), x - x0 as f32)
        })
        .collect();
    let mut out = Grid2::new(shape.0, shape.1, false);
    out.as_mut_slice()
        .par_chunks_mut(shape.1.max(1))
        .enumerate()
        .for_each_init(Vec::new, |v: &mut Vec<f32>, (r, row)| {
            let y = ((r as f32 + 0.5) / f - 0.5).clamp(0.0, (cr - 1) as f32);
            let y0 = (y.floor() as usize).min(cr - 1);
            let y1 = (y0 + 1).min(cr - 1);
            let wy = y - y0 as f32;
            // Interpolate between the two coarse rows first, then along the row.
            v.clear();
            v.extend(
                phi.row(y0)
                    .iter()
                    .zip(phi.row(y1))
                    .map(|(a, b)| a * (1.0 - wy) + b * wy),
            );
            for (o, &(x0, x1, wx)) in row.iter_mut().zip(&xs) {
                *o = v[x0] * (1.0 - wx) + v[x1] * wx < 0.0;
            }
        });
    out
}

/// Per-tile bookkeeping of the narrow band.
struct Band {
    trows: usize,
    tcols: usize,
    /// Tiles updated in the current iteration: the front tiles dilated by one tile.
    active: Vec<bool>,
    /// The indices of the `active` tiles.
    active_list: Vec<u32>,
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

struct Level<'a> {
    edge: &'a EdgeMap,
    coeffs: Coeffs,
    c0: f32,
    cur: Grid2<f32>,
    next: Grid2<f32>,
    band: Option<Band>,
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
const SUBPIXEL_ONE: u64 = 1 << 16;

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
struct Measure {
    /// Pixels with φ < 0.
    area: u64,
    /// Inside pixels with a 4-neighbour outside.
    boundary: u64,
    /// Sub-pixel area Σ clamp(½ − φ, 0, 1), exact for a signed distance φ and a straight front.
    subpixel: f64,
}

impl<'a> Level<'a> {
    fn new(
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

    fn iterate(&mut self) {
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
    fn measure(&self) -> Measure {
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

    fn run(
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

    fn into_phi(self) -> Grid2<f32> {
        self.cur
    }
}

/// A single-level DRLSE stepper without stopping rules, for benchmarks, previews and
/// custom drivers: the same kernel and narrow band as [`evolve`].
pub struct Evolver<'a> {
    level: Level<'a>,
}

impl<'a> Evolver<'a> {
    /// φ₀ = the c0-step of `init` (Li et al. 2010, Eq. (32)) on the grid of `edge`.
    pub fn new(
        edge: &'a EdgeMap,
        init: &Grid2<bool>,
        p: &DrlseParams,
        narrow_band: bool,
    ) -> Result<Self, LevelSetError> {
        p.validate()?;
        let grads = edge
            .grad
            .iter()
            .flat_map(|(vx, vy)| [vx.shape(), vy.shape()]);
        for got in grads.chain([init.shape()]) {
            if got != edge.shape() {
                return Err(LevelSetError::ShapeMismatch {
                    expected: edge.shape(),
                    found: got,
                });
            }
        }
        let (rows, cols) = edge.shape();
        if rows < 3 || cols < 3 {
            return Err(LevelSetError::TooSmall { rows, cols });
        }
        Ok(Self {
            level: Level::new(edge, init, &Coeffs::new(p), p.c0 as f32, narrow_band),
        })
    }

    /// Runs `n` iterations of Li et al. 2010, Eq. (30).
    pub fn step(&mut self, n: usize) {
        for _ in 0..n {
            self.level.iterate();
        }
    }

    /// The current φ.
    pub fn phi(&self) -> &Grid2<f32> {
        &self.level.cur
    }

    /// Pixels with φ < 0.
    pub fn area_px(&self) -> f64 {
        self.level.measure().area as f64
    }

    /// Pixels updated by the last iteration's band (all pixels when dense).
    pub fn band_px(&self) -> usize {
        let (rows, cols) = self.level.cur.shape();
        match &self.level.band {
            None => rows * cols,
            Some(b) => b.active_list.len() * BAND_TILE_ROWS * BAND_TILE_COLS,
        }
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

    /// The frame computed alone equals the frame of the whole downsampled mask, at every level
    /// below one that used the majority rule.
    #[test]
    fn downsampled_frame_equals_the_frame_of_the_downsampled_mask() {
        for (rows, cols) in [(37, 45), (64, 64), (50, 29)] {
            let init = Grid2::from_fn(rows, cols, |r, c| {
                (r as f64 - 0.3 * rows as f64).abs() + (c as f64 - 0.2 * cols as f64).abs()
                    < 0.6 * rows as f64
            });
            let img = Grid2::new(rows, cols, 1.0f32);
            let pyr = EdgePyramid::new(&img, 1.0, 3, Padding::Replicate);
            let (_, top_major) = downsample_mask(&init, &pyr, pyr.levels() - 1);
            assert!(top_major);
            for k in 1..pyr.levels() {
                let (m, major) = downsample_mask(&init, &pyr, k);
                assert!(major, "level {k}");
                let (a, b) = (Frame::of(&m), downsample_frame(&init, &pyr, k));
                assert_eq!(a.top, b.top, "{rows}×{cols} level {k}");
                assert_eq!(a.bottom, b.bottom);
                assert_eq!(a.left, b.left);
                assert_eq!(a.right, b.right);
                assert!(
                    a.top.iter().chain(&a.left).any(|&v| v),
                    "the region reaches the frame"
                );
            }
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
