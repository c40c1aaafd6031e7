//! Production mode: `f32`, mirrored (Neumann) ghost cells, fused multi-threaded kernel,
//! narrow band, convergence test, leak warnings and coarse-to-fine evolution.

use std::fmt;

use eyeforge_core::Grid2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod level;
mod resample;

use crate::edge::{EdgeMap, EdgePyramid};
use crate::kernel::Coeffs;
use crate::params::{DrlseParams, Padding};
use crate::LevelSetError;
use level::{Level, SUBPIXEL_ONE};
use resample::{downsample_frame, downsample_mask, upsample_sign, Frame};

/// Rows per tile of the narrow band.
pub const BAND_TILE_ROWS: usize = 8;
/// Columns per tile of the narrow band.
pub const BAND_TILE_COLS: usize = 16;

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
