//! Every eyeforge benchmark, in one place (bench/README.md lists them with their commands).
//!
//! Speed and accuracy live in benchmarks that print tables, never in timed tests:
//!
//! * [`command`] — `eyeforge bench`: `segment` (a 4096² phantom, peak memory), `mesh` (beside
//!   Gmsh and TetGen at equal element count), `accuracy` and `model` (phantoms from the image
//!   alone, rough starts and the oracle), `simulate` ([`simulate`]: steps per second per
//!   integrator), `throughput`;
//! * [`gmsh`] — gmsh meshing the model's .geo at several sizes, with the quality it returns;
//! * `benches/` — criterion-style micro-benchmarks (`cargo bench -p eyeforge-bench`): DRLSE
//!   throughput, the workbench's feature-point edit;
//! * `examples/` — speed diagnostics (the simulator's, phantom generation) and the gmsh table;
//! * the scripts beside this crate (`analysis/`, `gmsh/`, `peers/`, `radius_bound/`), which
//!   run the CLI or peer tools and print their tables.
//!
//! The CLI's `bench` subcommand is [`command::Args`] and [`command::execute`]; the CLI only
//! forwards to them.

pub mod command;
pub mod gmsh;
pub mod simulate;
