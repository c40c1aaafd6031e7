//! Correctness of the simulator against analytic solutions and conservation laws.
//!
//! One test binary (`cargo test -p eyeforge-sim --test correctness`), one module per area;
//! the lenses, options and loads they share are in `support`.

mod conservation;
mod drag;
mod forces;
mod integrators;
mod springs;
mod support;
