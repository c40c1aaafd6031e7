//! Mass-spring simulation of eye-tissue surfaces (Dai et al. 2010, Eq. 17).

#![deny(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod distance;
mod error;
pub mod io;
pub mod simplify;

pub use error::SimError;
pub use simplify::{simplify, SimplifyReport};
