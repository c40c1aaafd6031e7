//! The eye's classic finite-element analyses on the model's own axisymmetric mesh (issue 22
//! §3): intraocular-pressure inflation ([`iop`]), solved by eyeforge's own quadratic-triangle
//! solver ([`fem`]) with a sparse direct factorisation, and written as a runnable CalculiX
//! deck ([`calculix`]) so that the same problem can be checked by an independent solver.
//!
//! Units are the decks' consistent set: mm, N, MPa, tonne/mm³, s.

pub mod calculix;
pub mod fem;
pub mod heat;
pub mod iop;
pub mod neo_hookean;

/// What can go wrong in an analysis.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The mesh cannot carry the analysis (wrong kind, no wall, no support, inverted element).
    #[error("{0}")]
    BadMesh(String),
    /// The solve failed: a factorisation, or Newton's method that did not converge.
    #[error("the solve failed: {0}")]
    Solve(String),
}
