//! CAD and Gmsh exports of an eyeforge model (`model.json`, [`eyeforge_model::Model`]).
//!
//! | function | does | reference |
//! | --- | --- | --- |
//! | [`write_step`], [`write_step_tissue`] | STEP (ISO 10303-21, AP214): one named B-rep solid of revolution per tissue, exact B-spline profiles | [`step`] |
//! | [`write_geo`] | Gmsh .geo script (OpenCASCADE kernel): exact `Nurbs` profiles, revolution, boolean fragments, a physical volume per tissue, physical surfaces per interface and outer surface, sizes, order | [`geo`] |
//! | [`GmshCommand::find`], [`run_gmsh`], [`mesh_with_gmsh`] | find and run the external gmsh (timeout, log, no partial output) | [`gmsh`] |
//! | [`read_msh41`] | MSH 4.1 ASCII → [`MshMesh`] (nodes, 4/10-node tets with their tissue, boundary triangles by name) | [`msh`] |
//! | [`quality::tet_quality`], [`quality::volumes_by_group`] | dihedral angles, aspect ratio, volumes | [`quality`] |
//!
//! The profiles of every tissue are first converted exactly into B-spline curves
//! ([`profile`]); every export starts from those, so the STEP solids, the .geo script and the
//! exact volumes ([`profile::TissueProfile::volume_mm3`]) describe the same geometry.
//!
//! Boundary names (the .geo's physical surfaces, [`boundary_name`]): those of every export,
//! `anterior_cornea` and `outer_sclera` for the outer surfaces
//! ([`eyeforge_model::outer_surface_name`]), `<a>_<b>` in the model's tissue order for the
//! interfaces (`cornea_aqueous`, `lens_aqueous`, `lens_vitreous`, …).
//!
//! Everything here is pure except [`gmsh`], which runs the external `gmsh` program; gmsh is
//! never linked. Its benchmark (gmsh's time and quality beside eyeforge's mesher) is in the
//! workspace's `bench/` (`eyeforge_bench::gmsh`).

#![allow(clippy::neg_cmp_op_on_partial_ord)]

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
pub use msh::{read_msh41, read_msh41_file, MshMesh};
pub use step::{write_step, write_step_filtered, write_step_tissue};
