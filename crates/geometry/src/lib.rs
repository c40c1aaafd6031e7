//! Geometric primitives of the eyeforge model stage.
//!
//! The segmentation stage delivers closed contours in pixels; the model stage (tissues as
//! regions of the meridional half-plane, `model.json`) is built on the functions here:
//!
//! | step (Dai et al. 2010) | module | main items |
//! | --- | --- | --- |
//! | symmetry axis by PCA through the centroid (Eq. 10) | [`axis`] | [`pca_axis`], [`Axis`], [`refine_axis_by_symmetry`] |
//! | feature points, snapped to the contour / to the axis (Eq. 11–13) | [`features`] | [`feature_points`], [`snap_to_polyline`], [`snap_to_axis`] |
//! | cubic splines through the feature points (Eq. 14) | [`spline`] | [`CubicSpline2`], [`CubicSpline1`], [`EndCondition`] |
//! | revolution about the axis; volumes and areas by Pappus | [`revolve`], [`mesh`] | [`revolve_region`], [`pappus_volume`], [`TriMesh`] |
//!
//! # Conventions
//!
//! * **Image space**: pixels, `x` right, `y` down; the centre of the pixel in column `i`, row `j`
//!   is `(i, j)` (as in [`eyeforge_core`]).
//! * **Axis**: an oriented line in image space, unit `direction` pointing posterior. Axial
//!   coordinates `(t, s)`: `t` along the direction, `s` signed along `n = (−d_y, d_x)`; the
//!   meridional radius is `r = |s|`.
//! * **Model frame**: millimetres, origin at the anterior corneal apex, `+z` along the axis toward
//!   the posterior pole, `r ≥ 0`. Profile curves and regions are [`Point2`](eyeforge_core::Point2)
//!   values holding `(r, z)` in `(x, y)`. Revolving maps `(r, z)` at angle `θ` to
//!   `(r cos θ, r sin θ, z)`, so the model's `z` axis is the symmetry axis.
//! * Polylines are slices of points; "closed" means the segment from the last point back to the
//!   first is implied (the first point is not repeated).
//!
//! # Errors
//!
//! Fits and constructions return `Result<_, GeometryError>` after validating their whole input;
//! they never panic (NaN, empty and degenerate inputs included) and never return a half-built
//! value. Infallible helpers (residuals, feature points, Pappus sums) document what they return
//! for degenerate input.
//!
//! # Example
//!
//! ```
//! use eyeforge_core::Point2;
//! use eyeforge_geometry::{pappus_volume, revolve_region, segments_for};
//!
//! // A half-disk of radius 2 in the (r, z) half-plane, closed along the axis.
//! let n = 64;
//! let region: Vec<Point2> = (0..=n)
//!     .map(|k| {
//!         let phi = std::f64::consts::PI * k as f64 / n as f64;
//!         Point2::new(if k == 0 || k == n { 0.0 } else { 2.0 * phi.sin() }, -2.0 * phi.cos())
//!     })
//!     .collect();
//! let sphere = 4.0 / 3.0 * std::f64::consts::PI * 8.0;
//! assert!((pappus_volume(&region) - sphere).abs() / sphere < 1e-3);
//!
//! let mesh = revolve_region(&region, segments_for(0.2, 2.0)).unwrap();
//! let topo = mesh.check_closed_manifold().unwrap();
//! assert_eq!((topo.euler_characteristic, topo.components), (2, 1));
//! assert!((mesh.volume() - sphere).abs() / sphere < 5e-3);
//! ```
//!
//! # References
//!
//! * Dai, Wang, Bao, Ju, "Constructing a Computer Model of the Human Eye Based on Tissue Slice
//!   Images", Int. J. Biomed. Imaging 2010, 921469, [doi:10.1155/2010/921469].
//! * Pappus's centroid theorems: the volume of a solid of revolution is the generating area times
//!   the distance travelled by its centroid, the area of a surface of revolution is the
//!   generating length times the distance travelled by its centroid.
//!
//! [doi:10.1155/2010/921469]: https://doi.org/10.1155/2010/921469

#![deny(missing_docs)]
// `!(x > y)` is used on purpose: it is true for NaN, which is how inputs are rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod axis;
mod error;
pub mod features;
pub mod mesh;
mod nearest;
pub mod revolve;
pub mod spline;

pub use axis::{
    arc_length_weights, arc_length_weights_open, mirror_residual, pca_axis,
    refine_axis_by_symmetry, Axis, MirrorProblem, ModelFrame, PcaAxis,
};
pub use error::GeometryError;
pub use features::{
    feature_points, feature_points_with, snap_to_axis, snap_to_polyline, FeatureParams,
};
pub use mesh::{MeshTopology, TriMesh};
pub use nearest::{nearest_on_polyline, NearestPoint};
pub use revolve::{
    pappus_area, pappus_volume, polygon_area_centroid, revolve_region, revolve_region_with_rings,
    ring_vertex, segments_for, ProfileRing, MAX_COORDINATE, MAX_REVOLVE_VERTICES,
};
pub use spline::{CubicSpline1, CubicSpline2, EndCondition};

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
