//! The error type of the simulator.

/// Why a surface, a scenario or a simulation was refused or stopped.
///
/// Messages are one lower-case line that names the file (when there is one) and what to fix.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A surface or scenario file does not parse.
    #[error("{file}: {}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Parse {
        /// The file (or a label such as `--load`).
        file: String,
        /// 1-based line, when the format has lines.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// The surface cannot be simulated (open, non-manifold, degenerate, too small…).
    #[error("surface: {0}")]
    Mesh(String),
    /// A parameter or load is out of range (negative stiffness, bad vertex id, non-finite dt…).
    #[error("{key}: {why}")]
    Invalid {
        /// The parameter's name, e.g. `load[2].vertices` or `dt_ms`.
        key: String,
        /// What is wrong and what is allowed.
        why: String,
    },
    /// Simplification could not reach the target.
    #[error("simplification: {0}")]
    Simplify(String),
    /// The requested explicit step exceeds the stability limit.
    #[error("time step {dt_ms} ms exceeds the stable step {stable_ms:.6} ms of the {integrator} integrator (estimate 2/omega_max x 0.9); use a smaller --dt, --substep, or the implicit integrator")]
    Unstable {
        /// Integrator name.
        integrator: String,
        /// The requested step, ms.
        dt_ms: f64,
        /// The stable step estimate, ms.
        stable_ms: f64,
    },
    /// Positions became non-finite.
    #[error("simulation diverged at step {step} (t = {time_ms} ms): vertex {vertex} has a non-finite (or overflowing) position or velocity; reduce the time step, stiffness or loads")]
    Diverged {
        /// The step (1-based) whose result was non-finite.
        step: u64,
        /// Time at the end of that step, ms.
        time_ms: f64,
        /// A vertex with a non-finite coordinate.
        vertex: usize,
    },
    /// A linear or nonlinear solve did not converge.
    #[error("{0}")]
    Solver(String),
}

impl SimError {
    pub(crate) fn invalid(key: impl Into<String>, why: impl Into<String>) -> Self {
        SimError::Invalid {
            key: key.into(),
            why: why.into(),
        }
    }
}
