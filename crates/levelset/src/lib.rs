//! Distance-regularized level set evolution (DRLSE) of Li, Xu, Gui and Fox, "Distance
//! Regularized Level Set Evolution and Its Application to Image Segmentation", IEEE TIP
//! 19(12):3243, 2010, in a reference and a production mode.
//!
//! # The model
//! A region is the set φ < 0 of a level-set function φ on the pixel grid. DRLSE minimises
//! E(φ) = μ R_p(φ) + λ L_g(φ) + α A_g(φ) (Li et al. 2010, Eq. (26)) by the gradient flow
//! (Eq. (30))
//!
//! ```text
//! ∂φ/∂t = μ div(d_p(|∇φ|)∇φ) + λ δ_ε(φ) div(g ∇φ/|∇φ|) + α g δ_ε(φ)
//! ```
//!
//! where g = 1/(1 + |∇(G_σ * I)|²) is the edge indicator (Eq. (23)), δ_ε the smoothed Dirac
//! (Eq. (31)) and d_p(s) = p'(s)/s the diffusion rate of the distance-regularization potential
//! p ([`Potential`]: single-well Eq. (11) or double-well Eq. (16)). The regularizer keeps φ a
//! signed distance near the front (|∇φ| = 1) and flat far from it, so no re-initialization
//! is needed. Explicit time stepping with step τ is stable for τμ < 1/4 ([`DrlseParams::validate`]).
//!
//! # Sign convention
//! φ < 0 inside, φ > 0 outside. The initial φ is the binary step −c0 inside the initial region
//! and +c0 outside (Eq. (32)). α > 0 shrinks the region ("shrink": start with a contour outside
//! the object), α < 0 grows it ("grow": start inside the object). The *area* of a result is
//! the number of pixels with φ < 0.
//!
//! # Reference and production modes
//! [`mod@reference`] reproduces Chunming Li's MATLAB `DRLSE_v0` operation by operation in `f64`,
//! including its zero-padded smoothing, its `NeumannBoundCond` and `del2` border rules: with the
//! demos' parameters the final regions hold exactly 1153 (gourd) and 1067 (twocells) pixels, as
//! published. It is dense, single-threaded and slow; it serves validation.
//!
//! Production mode ([`edge_indicator`], [`EdgePyramid`], [`evolve`]) is the default:
//!
//! * `f32`, separable Gaussian of radius ⌈3σ⌉ with replicate or reflect [`Padding`] (no
//!   artificial edge along the frame), mirrored ghost cells for φ (∂φ/∂n = 0).
//! * The same discretization as the reference inside the image (central differences for ∇φ,
//!   div by nested central differences, 5-point Laplacian, the split
//!   div((d_p − 1)∇φ) + Δφ for the double well), fused into one pass per iteration over row
//!   strips in parallel (rayon), reading φ and g and writing φ once per pixel (∇g is recomputed
//!   from g: [`edge_indicator`] stores only g; an explicit gradient that differs from
//!   [`gradient`] of g is read instead). p₂'(s) = sin(2πs)/(2π) and δ_ε are evaluated by
//!   range-reduced polynomials accurate to 1e-6 in `f32` (no libm calls, so the loops
//!   vectorize).
//! * **Narrow band** (default): the grid is cut into tiles of [`BAND_TILE_ROWS`] ×
//!   [`BAND_TILE_COLS`] pixels. A *front tile* holds a pixel whose 4-neighbour has the other
//!   sign, or a pixel in the Dirac support (|φ| ≤ ε, |φ| < c0). Only the front tiles and their 8
//!   neighbour tiles are updated, so every updated pixel is at least one tile (8 px) from the
//!   front's far side and the cost scales with the front length. The band is rebuilt after
//!   every iteration from the new φ. A tile that leaves the band is clamped to ±c0 (by the
//!   sign of φ), the flat far-field value, so the band edge cannot create spurious fronts.
//!   Dense and narrow-band results differ only by that clamping, far from the front; the tests
//!   bound the difference at 0.5 % of the area.
//! * **Convergence**: every `check_every` iterations the sub-pixel area Ã = Σ clamp(½ − φ, 0, 1)
//!   and the boundary length L (inside pixels with a 4-neighbour outside) are measured; the
//!   evolution has converged when |Ã − Ã_prev| ≤ `area_tolerance` · L, i.e. the front moved on
//!   average less than `area_tolerance` pixels since the previous check (independent of the
//!   image size). The sub-pixel area is summed in fixed point, so the decision is deterministic;
//!   the pixel count alone is not usable: a slowly creeping front leaves it unchanged for many
//!   iterations.
//!   The iteration cap, cancellation by the observer, the area limit and a vanished region
//!   also stop it ([`StopReason`]).
//! * **Leak detection**: [`Warning::ReachedBorder`] when the region reaches the image frame
//!   outside the initial region (the evolution continues); [`Warning::AreaLimit`] and a stop
//!   when the area exceeds `max_area_px`.
//! * **Coarse to fine**: with `coarse_to_fine = K` the evolution runs on pyramid level K first
//!   (image box-averaged by 2^K, σ scaled by 2^−K), then upsamples the region to each finer
//!   level, re-initializes φ as a c0-step and refines with a small iteration budget.
//! * **Determinism**: each output pixel is a pure function of the previous φ; the only
//!   reductions are integer counts. Results are bit-identical for any number of threads.
//!
//! # Limitations
//! * Parameters are in pixels and g depends on the absolute intensity scale: the same values
//!   do not transfer across resolutions or contrasts; pyramid levels use the same τ, μ, λ, α, ε.
//! * The iteration cap acts as a regularizer of DRLSE on weak edges (the front keeps creeping);
//!   the convergence test and leak warnings mitigate but do not remove this.
//! * Production and reference results are close but not identical (different padding,
//!   border rules and `f32`).
//! * The narrow band assumes c0 > ε (a flat far field outside the Dirac support), as in the
//!   paper's recommended settings.
#![deny(missing_docs)]

mod edge;
mod kernel;
mod params;
mod production;
pub mod reference;

pub use edge::{
    edge_indicator, gaussian_smooth, gaussian_taps, gradient, EdgeMap, EdgePyramid, MIN_LEVEL_SIDE,
};
pub use params::{DrlseParams, Padding, ParamError, Potential};
pub use production::{
    evolve, step, Control, Evolution, Evolver, ProductionParams, Progress, StopReason, Warning,
    BAND_TILE_COLS, BAND_TILE_ROWS,
};

use thiserror::Error;

/// Why an evolution could not run.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum LevelSetError {
    /// Invalid DRLSE parameters.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// An invalid production setting.
    #[error("invalid setting: {name} = {value} must be {requirement}")]
    InvalidSetting {
        /// The field name.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
    /// Two grids that must have the same shape do not.
    #[error("shape mismatch: expected {expected:?} (rows, cols), found {found:?}")]
    ShapeMismatch {
        /// The shape required (rows, cols).
        expected: (usize, usize),
        /// The shape given.
        found: (usize, usize),
    },
    /// The grid is too small for the stencils.
    #[error("grid of {rows}×{cols} pixels is too small: at least 3×3 is needed")]
    TooSmall {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
    },
    /// The initial region has no pixel inside.
    #[error("the initial region is empty")]
    EmptyInit,
}
