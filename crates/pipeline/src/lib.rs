//! The one API over the eyeforge stages.
//!
//! eyeforge turns a photograph of a meridional eye-tissue slice into a 3D eye model
//! (Dai et al., Int J Biomed Imaging 2010). This crate is the facade that the CLI, the
//! workbench and the end-to-end tests share, so the three cannot disagree:
//!
//! * [`spec`] — the segmentation spec as typed (`spec.toml`), validated without I/O;
//! * [`segment`] — the spec resolved against its image ([`segment::SegmentPlan`]) and run:
//!   image → contours;
//! * [`refine`] — the edge refinements placed in the model's frame, after segmentation;
//! * [`phantom`] — synthetic slices with exact truth, their spec, and accuracy scoring;
//! * [`output`] — output directories that appear whole or not at all, overlays, φ dumps;
//! * [`build`] — a build spec (segmentation spec plus model tables) → segmentation → model
//!   ([`eyeforge_model`]) → model.json, surfaces, figures and report; schematic eyes;
//! * [`figures`] — the build's figures (axis, feature points, section) and `report.html`;
//! * [`model_accuracy`] — a phantom's model measurements against its truth;
//! * [`demo`] — the whole chain on an embedded default;
//! * [`simulate`] — mass-spring deformation of a tissue surface ([`eyeforge_sim`]): VTK, PLY,
//!   energy CSV and plots.
//!
//! Data flows one way: image → level set → contours (→ model → meshes in later stages).

#![deny(missing_docs)]

pub mod analyze;
pub mod build;
pub mod demo;
pub mod edge_fit;
pub mod error;
pub mod figures;
pub mod gmsh;
pub mod init;
pub mod input;
pub mod memory;
pub mod mesh;
pub mod model_accuracy;
pub mod output;
pub mod phantom;
mod process;
pub mod refine;
pub mod segment;
pub mod simulate;
pub mod spec;
pub mod tetgen;
pub mod wall;

// The stages below, re-exported: the CLI and the workbench depend on this crate alone.
pub use error::{Error, Result};
pub use eyeforge_contour as contour;
pub use eyeforge_core as core;
pub use eyeforge_geometry as geometry;
pub use eyeforge_imageio as imageio;
pub use eyeforge_levelset as levelset;
pub use eyeforge_model as model;
pub use eyeforge_phantom as phantom_gen;
pub use eyeforge_sim as sim;

/// Sets the number of worker threads of the global pool (call once, before any work).
pub fn set_threads(n: usize) -> std::result::Result<(), rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
}
