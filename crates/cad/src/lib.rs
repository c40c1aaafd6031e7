//! CAD and Gmsh exports of an eyeforge model (`model.json`, [`eyeforge_model::Model`]).
//!
//! | function | output | reference |
//! | --- | --- | --- |
//! | [`write_step`] | STEP (ISO 10303-21, AP214): one solid of revolution per tissue, exact B-spline profiles | [`step`] |
//! | [`write_geo`] | Gmsh .geo script (OpenCASCADE kernel): exact profiles, revolution, fragments, physical groups, sizes | [`geo`] |
//!
//! The profiles of every tissue are first converted exactly into B-spline curves
//! ([`profile`]); every export starts from those, so the STEP solids, the .geo script and the
//! exact volumes ([`profile::TissueProfile::volume_mm3`]) describe the same geometry.
//!
//! This crate is pure except for [`gmsh`], which runs the external `gmsh` program.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod bench;
mod error;
pub mod geo;
pub mod gmsh;
pub mod msh;
pub mod profile;
pub mod quality;
pub mod step;

pub use error::CadError;
pub use geo::{boundary_name, write_geo, GeoOptions};
pub use gmsh::{mesh_with_gmsh, run_gmsh, GmshCommand, GmshRun, RunOptions};
pub use msh::{read_msh41, MshMesh};
pub use step::{write_step, write_step_filtered, write_step_tissue};
