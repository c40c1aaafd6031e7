//! Mass-spring simulation of eye-tissue surfaces for virtual eye surgery (Dai, Wang, Bao & Ju
//! 2010, §4, Eq. 17: `m_i a_i = Σ_j g_ij − d_i v_i + f_ext,i`).
//!
//! | step | module | main items |
//! | --- | --- | --- |
//! | read a surface (STL, OBJ, PLY) | [`io`] | [`io::read_surface`] |
//! | simplify to a vertex count (Garland & Heckbert 1997) | [`mod@simplify`] | [`simplify()`], [`distance::hausdorff`] |
//! | particles, springs, volume term from material constants | [`system`] | [`SpringSystem`], [`Material`] |
//! | loads, constraints, scenario files | [`loads`] | [`LoadSpec`], [`Loads`], [`Scenario`] |
//! | integrate (symplectic Euler, Verlet, implicit Euler, static) | [`simulator`] | [`Simulator`] |
//!
//! Units: mm, g, ms (force N, stiffness N/mm, pressure MPa, energy mJ); see [`system`].
//!
//! # The paper's 420 vertices and 762 triangles
//!
//! Dai et al. simplify the lens surface to 420 vertices and 762 triangles. A closed surface of
//! genus 0 with `V` vertices has exactly `2V − 4` triangles (Euler's formula with `3F = 2E`),
//! so a closed 420-vertex lens has **836** triangles; 762 triangles on 420 vertices means their
//! lens mesh was not closed (it had boundary edges, or holes). This crate keeps the surface
//! closed, which the volume term and the pressure loads need: 420 vertices, 836 triangles.
//!
//! # Example
//!
//! ```
//! use eyeforge_sim::{simplify, Material, SpringSystem, Loads, LoadSpec, Region, Simulator, SimOptions, IntegratorKind};
//! # use eyeforge_core::Point2;
//! # let region: Vec<Point2> = (0..=32).map(|k| { let p = std::f64::consts::PI * k as f64 / 32.0;
//! #     Point2::new(if k == 0 || k == 32 { 0.0 } else { 4.5 * p.sin() }, -2.0 * p.cos()) }).collect();
//! # let lens = eyeforge_geometry::revolve_region(&region, 64).unwrap();
//! let (coarse, report) = simplify(&lens, 420).unwrap();
//! assert_eq!((report.vertices, report.triangles), (420, 836));
//! let sys = SpringSystem::from_surface(&coarse, &Material::default()).unwrap();
//! let specs = [LoadSpec::Fix { region: Region { equator_band_mm: Some(0.2), ..Region::default() } }];
//! let loads = Loads::resolve(&specs, &sys).unwrap();
//! let opts = SimOptions { integrator: IntegratorKind::Implicit, dt_ms: 1.0, ..SimOptions::default() };
//! let mut sim = Simulator::new(sys, loads, opts).unwrap();
//! sim.set_prescribed(0, sim.positions()[0] + nalgebra::Vector3::new(0.0, 0.0, -0.1)).unwrap();
//! for _ in 0..10 { sim.step().unwrap(); }
//! assert!(sim.max_displacement() > 0.05);
//! ```

#![deny(missing_docs)]
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod amg;
pub mod distance;
mod error;
pub mod io;
pub mod loads;
pub mod simplify;
pub mod simulator;
pub mod system;

pub use error::SimError;
pub use loads::{parse_inline_load, IntegratorKind, LoadSpec, Loads, Ramp, Region, Scenario};
pub use simplify::{simplify, SimplifyReport};
pub use simulator::{scale_masses_to_step, Preconditioner, SimOptions, Simulator, StepStats};
pub use system::{Energies, MassScaling, Material, Spring, SpringSystem, Stiffness, VolumeTerm};
