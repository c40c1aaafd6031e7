//! Finite-element meshes of the eyeforge model.
//!
//! `model.json` ([`eyeforge_model::Model`]) describes every tissue as a region of the
//! meridional `(r, z)` half-plane bounded by shared chains. This crate turns it into
//! conforming multi-material meshes, with the same numerics for every consumer:
//!
//! * [`domain`] — the validated input (tissue loops of shared chains);
//! * [`mesh2`] — the 2D axisymmetric triangle mesh (constrained Delaunay refinement,
//!   thin-layer sizing, linear or quadratic triangles);
//! * [`mesh3`] — the 3D mesh by revolution (wedges or tetrahedra by consistent prism
//!   splitting, linear or quadratic tetrahedra, 360° or a sector);
//! * [`adjacency`] — named boundary sets of any mesh (e.g. Gmsh's) from element adjacency;
//! * [`quality`] — per-tissue quality and volume report of any [`Mesh`];
//! * [`sets`] — the node and face sets an analysis needs (apex, pole, equator, optic nerve
//!   head, the inner wall of the corneo-scleral shell);
//! * [`mod@write`] — Gmsh MSH 4.1/2.2, VTK `.vtu`, Abaqus `.inp`, FEBio `.feb` 4.0.
//!
//! The crate is pure: values in, values out (writers take any [`std::io::Write`]).
//!
//! ```
//! use eyeforge_mesh::{domain::Domain, mesh2::{mesh2, Mesh2Options}, quality::quality};
//! let model = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
//! let d = Domain::from_model(&model).unwrap();
//! let m = mesh2(&d, &Mesh2Options { size: 1.0, ..Default::default() }).unwrap();
//! let q = quality(&m.mesh, None);
//! assert_eq!(q.tissues.len(), model.tissues.len());
//! ```

// `!(x > y)` is used on purpose: it is true for NaN, which is how inputs are rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over parallel arrays (2D node, ring, class) read better than zipped iterators.
#![allow(clippy::needless_range_loop)]

pub mod adjacency;
pub mod domain;
pub mod mesh2;
pub mod mesh3;
pub mod quality;
pub mod sets;
pub mod types;
pub mod write;

pub use types::{boundary_name, Boundary, CellBlock, CellKind, Face, Mesh};

/// Errors of the mesher. All but [`MeshError::Internal`] are bad input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The tissue regions are unusable (open, overlapping, missing tissues…).
    #[error("{0}")]
    BadDomain(String),
    /// An option value is out of range.
    #[error("--{option}: {why}")]
    BadOption {
        /// The option.
        option: String,
        /// What is wrong.
        why: String,
    },
    /// The mesh would exceed the element limit.
    #[error("the mesh would have about {estimate} elements, more than the limit {limit}; use a larger --size or raise --max-elements")]
    TooLarge {
        /// Estimated (or counted) elements.
        estimate: u64,
        /// The limit.
        limit: u64,
    },
    /// Even the fewest elements a mesh at the asked sizes could have (from the tissue areas,
    /// [`mesh2::min_triangles`]) exceed the element limit: the size is far below the model's
    /// scale.
    #[error("the mesh would have at least {at_least:.3e} elements, more than the limit {limit}; use a larger --size (or --tissue-size) or raise --max-elements")]
    TooFine {
        /// The lower bound on the elements.
        at_least: f64,
        /// The limit.
        limit: u64,
    },
    /// A bug: an invariant of the mesher failed.
    #[error("internal meshing error: {0}")]
    Internal(String),
}

impl MeshError {
    /// Whether the user can fix this by changing the input or options.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, MeshError::Internal(_))
    }
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
