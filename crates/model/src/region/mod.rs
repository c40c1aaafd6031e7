//! Tissue regions of the half-plane that share their boundaries exactly.
//!
//! # Algorithm
//!
//! Steps 1–4 work on a label [`raster`] of the `(r, z)` half-plane; each step's module holds
//! its detail.
//!
//! 1. **Paint** ([`paint`]) the half profiles (mm) by priority on a raster of square cells of
//!    `raster_mm`: cavity < ciliary body < iris < lens < wall < outside, but the ciliary body
//!    over the wall (it lies on the sclera's inner face). Overlaps are warned; a lens outside
//!    `globe_inner`, a `globe_inner` outside `globe_outer`, or no cavity is an
//!    [`ModelError::Impossible`] error. Then repair what segmented contours leave:
//!    **reconnect** a cavity cut in two by the iris touching the lens, **reclaim** wall deeper
//!    than the wall band, **close** the gaps on the faces of the ciliary body, and **attach**
//!    an iris whose root stops short of the ciliary body (each warned).
//! 2. **Clean** ([`clean`]): every label keeps its largest 4-connected component; smaller
//!    ones join the label they border most.
//! 3. **Split** ([`split`]) the wall into cornea and sclera at the limbus, and the cavity into
//!    aqueous and vitreous along the segment from the lens equator to the ciliary body, each
//!    by a barrier and a flood fill.
//! 4. **Chains** ([`trace`]): the boundary between two labels (the axis counting as a label)
//!    is traced on the cell edges as chains between junctions (grid vertices where three or
//!    more labels meet), diagonal contacts removed first so every region is a simple polygon.
//! 5. **Geometry** ([`snap`]): each chain vertex is moved onto the curve that defines that
//!    boundary (a half profile, the limbus or the aqueous/vitreous segment), junctions to the
//!    intersection of their curves and points on the axis to the profile's exact axis
//!    crossing, with `r = 0` exactly (Dai et al. 2010, Eq. 11–13).
//! 6. **Splines** ([`splines`]): one parametric cubic spline per chain (Dai et al. 2010,
//!    Eq. 14) through its feature points ([`eyeforge_geometry::feature_points`], or the manual
//!    ones), sampled at `sample_mm`.
//! 7. **Regions** ([`polygons`]): each tissue's polygon is the cycle of its chains' samples,
//!    oriented counter-clockwise in `(r, z)`, so two tissues sharing a chain share its vertices
//!    exactly; a polygon that is not simple falls back to straight chains, then to the raster
//!    boundary, else it is an [`ModelError::Assembly`] error.
//!
//! `assemble` runs them all; `trace_section` runs steps 1–5, which do not depend on the
//! manual feature points, and `finish` steps 6–7.

pub mod clean;
pub mod paint;
pub mod polygons;
pub mod raster;
pub mod snap;
pub mod splines;
pub mod split;
pub mod trace;

use eyeforge_core::{Point2, Side, Tissue};
use eyeforge_geometry::CubicSpline2;
use serde::{Deserialize, Serialize};

use crate::ModelError;
use raster::Raster;
use trace::RawChain;

pub use crate::spec::TISSUES;
pub(crate) use split::limbus_segment;

/// The name of a tissue's surface on no other tissue, the same in every export: the
/// anterior corneal surface and the outer scleral surface (`<tissue>_outside` otherwise).
pub fn outer_surface_name(tissue: &str) -> String {
    match Tissue::from_name(tissue) {
        Some(Tissue::Cornea) => "anterior_cornea".into(),
        Some(Tissue::Sclera) => "outer_sclera".into(),
        _ => format!("{tissue}_outside"),
    }
}

/// How a chain's geometry is represented.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainKind {
    /// A parametric cubic spline through the feature points (Dai et al. 2010, Eq. 14).
    Spline,
    /// A straight segment on the axis (`r = 0`).
    Axis,
    /// The straight polyline through the feature points (fallback when the spline boundary of
    /// a tissue was not simple).
    Polyline,
}

/// A boundary between two tissues (or a tissue and the outside or the axis), shared by both.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chain {
    /// Index in [`crate::Model::chains`].
    pub id: usize,
    /// Tissue on the left walking from the first to the last sample (`outside`, `axis` or a
    /// tissue name). Left in `(r, z)` with `r` to the right and `z` up.
    pub left: Side,
    /// Tissue on the right.
    pub right: Side,
    /// Representation.
    pub kind: ChainKind,
    /// Feature points (the spline's knots), `(r, z)` mm; the first and last are the chain's
    /// junctions.
    pub features: Vec<Point2>,
    /// The spline (knots, per-segment coefficients), for `kind = spline`.
    pub spline: Option<CubicSpline2>,
    /// The sampled boundary, `(r, z)` mm, first and last point the junctions.
    pub samples: Vec<Point2>,
}

/// A chain used by a tissue's region, in the direction that leaves the tissue on the left.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChainRef {
    /// Index in [`crate::Model::chains`].
    pub chain: usize,
    /// Whether the chain's samples are walked backwards.
    pub reversed: bool,
}

/// Where the limbus comes from.
#[derive(Clone, Debug)]
pub(crate) enum LimbusChoice {
    /// Curvature change of the outer profile.
    Auto,
    /// The outer limbus at this distance from the axis, mm.
    Radius(f64),
    /// The outer limbus nearest to this `(r, z)` point.
    Near(Point2),
    /// A given corneoscleral segment (outer point, inner point).
    Segment([Point2; 2]),
}

/// Which curve a manual feature point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Target {
    Outer,
    Inner,
    Lens,
    Iris,
    Ciliary,
}

/// The half profiles of one section (mm), the input of [`assemble`].
#[derive(Clone, Debug)]
pub(crate) struct Section {
    pub outer: Vec<Point2>,
    pub inner: Vec<Point2>,
    pub lens: Option<Vec<Point2>>,
    pub iris: Option<Vec<Point2>>,
    pub ciliary: Option<Vec<Point2>>,
    pub limbus: LimbusChoice,
    /// Manual feature points, `(r, z)` mm.
    pub manual: Vec<(Target, Point2)>,
}

/// Resolution parameters of [`assemble`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct RegionOptions {
    pub raster_mm: f64,
    pub sample_mm: f64,
    pub tol_mm: f64,
    /// Whether the automatic features are refined until the spline itself is within `tol_mm`
    /// ([`splines::spline_features`]); else the polyline through them is.
    pub refine_splines: bool,
    pub axis_snap_mm: f64,
}

/// One tissue's region as assembled.
#[derive(Clone, Debug)]
pub(crate) struct TissueRegion {
    /// The tissue's name, one of [`TISSUES`].
    pub name: String,
    /// Its polygon, counter-clockwise, the closing edge implied.
    pub polygon: Vec<Point2>,
    /// The chains of its boundary, in order.
    pub chains: Vec<ChainRef>,
}

/// The assembled tissues.
#[derive(Clone, Debug)]
pub(crate) struct Assembled {
    /// The tissues present, in [`TISSUES`] order.
    pub tissues: Vec<TissueRegion>,
    /// Every boundary chain; tissues refer to them by index.
    pub chains: Vec<Chain>,
}

/// A section assembled ([`assemble`], [`finish`]).
#[derive(Clone, Debug)]
pub(crate) struct AssembledSection {
    /// The tissues and their chains.
    pub assembled: Assembled,
    /// The corneoscleral segment `[outer limbus, inner limbus]`.
    pub limbus: [Point2; 2],
    /// The aqueous/vitreous segment `[ciliary point, lens equator]`, none without a lens.
    pub divider: Option<[Point2; 2]>,
}

/// Builds the tissue regions of a section (module documentation): [`trace_section`], then
/// [`finish`] with the section's manual feature points.
pub(crate) fn assemble(
    sec: &Section,
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<AssembledSection, ModelError> {
    let traced = trace_section(sec, opt, warnings)?;
    finish(&traced, &sec.manual, opt, warnings)
}

/// A section painted, split and traced into boundary chains with their geometry (steps 1–5
/// of the module documentation): all that does not depend on the manual feature points, so
/// that [`finish`] can be run again after each feature-point edit.
#[derive(Clone, Debug)]
pub(crate) struct Traced {
    r: Raster,
    raw: Vec<RawChain>,
    /// Each chain's vertices on its source curve (step 5).
    pts_of: Vec<Vec<Point2>>,
    limbus: [Point2; 2],
    divider: Option<[Point2; 2]>,
}

/// Steps 6–7 of the module documentation on a [`Traced`] section: the splines through the
/// automatic or `manual` feature points, and the tissue polygons.
pub(crate) fn finish(
    t: &Traced,
    manual: &[(Target, Point2)],
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<AssembledSection, ModelError> {
    let mut chains = splines::splines(&t.raw, &t.pts_of, manual, opt, t.r.h);
    let tissues = polygons::polygons(&t.r, &t.raw, &mut chains, warnings)?;
    Ok(AssembledSection {
        assembled: Assembled { tissues, chains },
        limbus: t.limbus,
        divider: t.divider,
    })
}

/// Steps 1–5 of the module documentation ([`Traced`]); `sec.manual` is not used.
pub(crate) fn trace_section(
    sec: &Section,
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<Traced, ModelError> {
    let mut r = paint::paint(sec, opt.raster_mm, warnings)?;
    paint::repair(&mut r, sec, warnings);
    clean::clean_fragments(&mut r, warnings)?;
    let limbus = split::split_wall(&mut r, sec, warnings)?;
    let divider = split::split_cavity(&mut r, sec, warnings)?;
    trace::settle(&mut r);
    let raw = trace::trace_chains(&r)?;
    let pts_of = snap::snap_chains(&r, &raw, sec, &limbus, divider.as_ref(), opt);
    Ok(Traced {
        r,
        raw,
        pts_of,
        limbus,
        divider,
    })
}
