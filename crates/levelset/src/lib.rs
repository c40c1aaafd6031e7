//! Distance-regularized level set evolution (DRLSE, Li et al. 2010), reference and production modes.
#![deny(missing_docs)]

mod params;
pub mod reference;

pub use params::{DrlseParams, Padding, ParamError, Potential};

use thiserror::Error;

/// Why an evolution could not run.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum LevelSetError {
    /// Invalid DRLSE parameters.
    #[error(transparent)]
    Params(#[from] ParamError),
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
