//! The model stage of eyeforge: segmented contours (pixels) to a model of every eye tissue in
//! millimetres, following Dai, Wang, Bao & Ju (2010) and going beyond it where noted.
//!
//! | step | paper | here |
//! | --- | --- | --- |
//! | symmetry axis | PCA through the centroid (Eq. 10) | [`frame`]: weighted PCA, robust AP choice, orientation, mirror-symmetry refinement |
//! | scale | equatorial circumference (Eq. 15–16) | [`ScaleMethod`]: circumference, axial length, diameter or given |
//! | half profiles | one half | [`profile`]: `upper`, `lower` or `mean` of both |
//! | feature points, foot on the axis | interactive, Eq. 11–13 | automatic ([`eyeforge_geometry::feature_points`]) or manual ([`Features`]) |
//! | splines | Eq. 14 | one spline per shared boundary chain ([`region`]) |
//! | tissues | cornea, sclera, iris, ciliary body, lens, vitreous | plus aqueous; regions share boundaries exactly ([`region`]) |
//! | missing tissues | solid modelling | [`mod@schematic`] eyes and `[tissue.X] source = "navarro"` |
//!
//! [`build`] is the entry point for image models, [`schematic()`] for schematic eyes; both
//! return a [`Model`] (serialized: `model.json`), from which [`Model::surfaces`] revolves
//! conforming triangle surfaces. This crate is pure: values in, values out, typed
//! [`ModelError`]s; files, flags and figures are the pipeline's.
//!
//! # Frame
//!
//! Millimetres, origin at the anterior corneal apex, `+z` along the symmetry axis toward the
//! posterior pole, `r ≥ 0`; one [`eyeforge_geometry::ModelFrame`] converts between image pixels
//! and the model.
//!
//! # Example
//!
//! ```
//! use eyeforge_model::{schematic, SchematicEye};
//! let m = schematic(SchematicEye::Gullstrand, None).unwrap();
//! let lens = m.tissue("lens").unwrap();
//! assert!(lens.volume_mm3 > 100.0);
//! let surfaces = m.surfaces(0.5).unwrap();
//! assert_eq!(surfaces.len(), m.tissues.len());
//! ```
//!
//! # References
//!
//! Dai, Wang, Bao, Ju, "Constructing a Computer Model of the Human Eye Based on Tissue Slice
//! Images", Int. J. Biomed. Imaging 2010, 921469, [doi:10.1155/2010/921469].
//!
//! [doi:10.1155/2010/921469]: https://doi.org/10.1155/2010/921469

#![deny(missing_docs)]
// `!(x > y)` is used on purpose: it is true for NaN, which is how inputs are rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod error;
mod eyes;
mod fit;
pub mod frame;
pub mod materials;
mod model;
pub mod profile;
pub mod region;
pub mod schematic;
mod spec;

use std::collections::BTreeMap;

use eyeforge_core::{Point2, Structure, StructureName};
use eyeforge_geometry::nearest_on_polyline;

pub use error::ModelError;
pub use frame::ScaleInfo;
pub use model::{Frame, ImageAxis, Measurements, Model, NormRow, SurfaceInput, Tissue};
pub use region::{outer_surface_name, Chain, ChainKind, ChainRef, TISSUES};
pub use schematic::{
    conic_sag, schematic, schematic_profiles, HalfProfiles, SchematicEye, SchematicParams,
};
pub use spec::{
    Anatomy, AnteriorHint, AxisSpec, Features, HalfChoice, LimbusSpec, ModelOptions, ModelSpec,
    Placement, ScaleMethod, ScaleSpec, TissueSpec, Weighting, STRUCTURES,
};

use frame::{estimate_frame, usable};
use model::{make_tissue, measure, CONVENTION};
use profile::{axial_profile, blob_profile, self_intersection};
use region::{
    finish, trace_section, AssembledSection, LimbusChoice, RegionOptions, Section, Target, Traced,
};

/// Contours smaller than this fraction of their structure's largest contour (by area) are
/// ignored as segmentation specks by [`build`].
const SPECK_FRACTION: f64 = 0.01;

/// Builds the model of a slice from its contours (pixels, per structure name: closed
/// polygons, the closing edge implied) and the spec.
///
/// Required: `globe_outer` and `globe_inner`; optional: `lens`, `iris`, `ciliary_body` (a
/// missing one is absent from the model, and so are the measurements that need it). Other
/// names are ignored with a warning, and so are specks (contours smaller than 1 % of their
/// structure's largest).
///
/// # Errors
/// The spec is invalid ([`ModelSpec::validate`]); a required structure is missing or empty; a
/// contour has a non-finite point or intersects itself; too few points for the axis; a
/// structure does not reach the axis where it must; impossible configurations (lens outside
/// the globe, no cavity); tissues that cannot be assembled. Each error names the structure or
/// tissue and what to fix.
pub fn build(
    contours: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    spec: &ModelSpec,
) -> Result<Model, ModelError> {
    build_prepared(&prepare(contours, spec)?, spec)
}

/// What [`build`] computes before it reads any feature point: the contours without specks,
/// checked (finite, not self-intersecting, the required structures present), the frame
/// (symmetry axis, orientation and scale, [`frame`]), the half profiles and the section
/// painted and traced into its boundary chains ([`region`], steps 1–5).
///
/// That is nearly all of [`build`]'s cost (the symmetry scan and the raster). An interactive
/// editor prepares once per segmentation and spec, then calls [`build_prepared`] after every
/// feature-point edit; the model is the same, bit for bit, as [`build`] gives.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The contours as given (to prepare again for another spec).
    input: BTreeMap<StructureName, Vec<Vec<Point2>>>,
    /// Without specks.
    kept: BTreeMap<StructureName, Vec<Vec<Point2>>>,
    /// The spec prepared for, without its feature points.
    spec: ModelSpec,
    /// Warnings so far, in the order [`build`] gives them.
    warnings: Vec<String>,
    est: frame::FrameEstimate,
    /// Tissues taken from a schematic eye, and which.
    sources: BTreeMap<&'static str, String>,
    opt: RegionOptions,
    traced: Traced,
}

impl Prepared {
    /// Whether this was prepared with the same spec as `spec` but for its feature points (so
    /// that [`build_prepared`] can reuse it).
    pub fn matches(&self, spec: &ModelSpec) -> bool {
        let p = &self.spec;
        p.model == spec.model
            && p.axis == spec.axis
            && p.scale == spec.scale
            && p.tissue == spec.tissue
    }
}

/// The checked contours without specks, the frame estimate and the half profiles of
/// `globe_outer` and `globe_inner`: the start of [`prepare`], shared with
/// [`frame_and_limbus`].
type Walls = (
    BTreeMap<StructureName, Vec<Vec<Point2>>>,
    frame::FrameEstimate,
    Vec<Point2>,
    Vec<Point2>,
);

fn checked_walls(
    input: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    spec: &ModelSpec,
    warnings: &mut Vec<String>,
) -> Result<Walls, ModelError> {
    spec.validate()?;
    // Specks: contours much smaller than their structure's largest are segmentation debris
    // (never used: the model takes the largest contour, or the largest per side for the iris
    // and ciliary body); they are dropped before any check.
    let mut kept: BTreeMap<StructureName, Vec<Vec<Point2>>> = BTreeMap::new();
    for (name, polys) in input {
        let area = |p: &Vec<Point2>| {
            if p.iter().all(|q| q.x.is_finite() && q.y.is_finite()) {
                eyeforge_core::signed_area(p).abs()
            } else {
                f64::INFINITY // kept, so that the non-finite check below reports it
            }
        };
        let largest = polys.iter().map(area).fold(0.0, f64::max);
        let (big, small): (Vec<_>, Vec<_>) = polys
            .iter()
            .cloned()
            .partition(|p| !(area(p) < SPECK_FRACTION * largest));
        if !small.is_empty() && name.known().is_some() {
            warnings.push(format!(
                "{name}: {} speck contour(s) smaller than {} % of its largest ignored",
                small.len(),
                100.0 * SPECK_FRACTION
            ));
        }
        kept.insert(name.clone(), big);
    }
    let contours = &kept;
    for (name, polys) in contours {
        if name.known().is_none() {
            warnings.push(format!(
                "structure `{name}` is not used by the model and was ignored"
            ));
            continue;
        }
        for (c, p) in polys.iter().enumerate() {
            if let Some(index) = p.iter().position(|q| !(q.x.is_finite() && q.y.is_finite())) {
                return Err(ModelError::NonFinite {
                    name: name.to_string(),
                    contour: c,
                    index,
                });
            }
            if p.len() >= 4 {
                if let Some((i, j)) = self_intersection(p) {
                    return Err(ModelError::BadProfile {
                        name: name.to_string(),
                        message: format!(
                            "contour {c} intersects itself (edges {i} and {j}); clean or re-segment it"
                        ),
                    });
                }
            }
        }
    }
    for s in [Structure::GlobeOuter, Structure::GlobeInner] {
        let name = s.name();
        if !contours.contains_key(name) {
            return Err(ModelError::MissingStructure {
                name: name.into(),
                hint: "the model needs the outer and inner wall surfaces; segment it".into(),
            });
        }
        if usable(contours, s).is_empty() {
            return Err(ModelError::EmptyStructure { name: name.into() });
        }
    }
    for s in [Structure::Lens, Structure::Iris, Structure::CiliaryBody] {
        let name = s.name();
        if contours.contains_key(name) && usable(contours, s).is_empty() {
            return Err(ModelError::EmptyStructure { name: name.into() });
        }
    }
    let est = estimate_frame(&kept, spec, warnings)?;
    let frame = est.frame;
    let half = spec.model.half;
    let largest = |s: Structure| largest_contour(contours, s);
    let outer = axial_profile(
        Structure::GlobeOuter,
        largest(Structure::GlobeOuter).unwrap(),
        &frame,
        half,
        warnings,
    )?;
    let inner = axial_profile(
        Structure::GlobeInner,
        largest(Structure::GlobeInner).unwrap(),
        &frame,
        half,
        warnings,
    )?;
    Ok((kept, est, outer, inner))
}

/// The usable contour of `s` that encloses the largest area.
fn largest_contour(
    contours: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    s: Structure,
) -> Option<&Vec<Point2>> {
    usable(contours, s).into_iter().max_by(|a, b| {
        eyeforge_core::signed_area(a)
            .abs()
            .total_cmp(&eyeforge_core::signed_area(b).abs())
    })
}

/// The limbus choice of `spec` in the frame `frame`.
fn limbus_choice(spec: &ModelSpec, frame: &eyeforge_geometry::ModelFrame) -> LimbusChoice {
    match &spec.model.limbus {
        None => LimbusChoice::Auto,
        Some(LimbusSpec { r_mm: Some(r), .. }) => LimbusChoice::Radius(*r),
        Some(LimbusSpec {
            point_px: Some(p), ..
        }) => LimbusChoice::Near(frame.to_model(Point2::new(p[0], p[1]))),
        Some(_) => LimbusChoice::Auto,
    }
}

/// The frame (symmetry axis, orientation, scale) and the corneoscleral segment
/// `[outer limbus, inner limbus]` (`(r, z)` mm) that [`build`] would find for `input` and
/// `spec`, without building any tissue: the checks, the frame and the two wall profiles of
/// [`prepare`] and the limbus of [`region`], step 3, on them, so the values are the model's
/// own. About a fifth of [`build`]'s cost; for a guide that needs to know where the cornea
/// ends before the model can be built (the segmentation's edge refinement behind the
/// limbus).
///
/// # Errors
/// As [`prepare`] up to its frame and wall profiles.
pub fn frame_and_limbus(
    input: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    spec: &ModelSpec,
) -> Result<(eyeforge_geometry::ModelFrame, [Point2; 2]), ModelError> {
    let mut warnings = Vec::new();
    let (_, est, outer, inner) = checked_walls(input, spec, &mut warnings)?;
    let choice = limbus_choice(spec, &est.frame);
    let limbus = region::limbus_segment(&outer, &inner, &choice, &mut warnings);
    Ok((est.frame, limbus))
}

/// The first half of [`build`]: everything but the feature points ([`Prepared`]).
///
/// # Errors
/// As [`build`], but for the errors of the splines and tissue polygons.
pub fn prepare(
    input: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    spec: &ModelSpec,
) -> Result<Prepared, ModelError> {
    let mut warnings = Vec::new();
    let (kept, est, outer, inner) = checked_walls(input, spec, &mut warnings)?;
    let contours = &kept;
    let frame = est.frame;
    let ppm = frame.px_per_mm;
    let half = spec.model.half;
    let largest = |s: Structure| largest_contour(contours, s);
    let mut lens = match largest(Structure::Lens) {
        Some(p) => Some(axial_profile(
            Structure::Lens,
            p,
            &frame,
            half,
            &mut warnings,
        )?),
        None => None,
    };
    let mut iris = blob_profile(
        Structure::Iris,
        &usable(contours, Structure::Iris),
        &frame,
        half,
        &mut warnings,
    )?;
    let mut ciliary = blob_profile(
        Structure::CiliaryBody,
        &usable(contours, Structure::CiliaryBody),
        &frame,
        half,
        &mut warnings,
    )?;
    // Schematic replacements.
    let mut sources: BTreeMap<&str, String> = BTreeMap::new();
    for (name, t) in &spec.tissue {
        if t.source == "image" {
            continue;
        }
        let eye: SchematicEye = t.source.parse()?;
        let sec = schematic::section(eye, None)?;
        let k = match t.placement {
            Placement::Apex => 1.0,
            Placement::AxialLength => outer.last().unwrap().y / sec.outer.last().unwrap().y,
        };
        let scale = |v: &Option<Vec<Point2>>| {
            v.as_ref().map(|p| {
                p.iter()
                    .map(|q| Point2::new(q.x * k, q.y * k))
                    .collect::<Vec<_>>()
            })
        };
        // validate() let only the lens, the iris and the ciliary body be replaced.
        let replaced = match name.known() {
            Some(eyeforge_core::Tissue::Lens) => {
                lens = scale(&sec.lens);
                eyeforge_core::Tissue::Lens
            }
            Some(eyeforge_core::Tissue::Iris) => {
                iris = scale(&sec.iris);
                eyeforge_core::Tissue::Iris
            }
            _ => {
                ciliary = scale(&sec.ciliary);
                eyeforge_core::Tissue::CiliaryBody
            }
        };
        sources.insert(replaced.name(), eye.name().to_string());
        warnings.push(format!(
            "{name}: taken from the {} schematic eye (placement {:?}, scale {k:.4})",
            eye.name(),
            t.placement
        ));
    }
    let limbus = limbus_choice(spec, &frame);
    let sec = Section {
        outer,
        inner,
        lens,
        iris,
        ciliary,
        limbus,
        manual: Vec::new(),
    };
    let opt = RegionOptions {
        raster_mm: spec.model.raster_mm,
        sample_mm: spec.model.sample_mm,
        tol_mm: spec.model.feature_tolerance_mm,
        refine_splines: true,
        axis_snap_mm: spec.model.axis_snap_px / ppm,
    };
    let traced = trace_section(&sec, &opt, &mut warnings).map_err(|e| e.placed(&frame))?;
    let mut prepared_for = spec.clone();
    prepared_for.features = Features::default();
    Ok(Prepared {
        input: input.clone(),
        kept,
        spec: prepared_for,
        warnings,
        est,
        sources,
        opt,
        traced,
    })
}

/// The second half of [`build`]: the manual feature points, the splines through them and the
/// tissues, on a [`Prepared`] section. When `prep` was prepared with another spec than
/// `spec` (but for the feature points: [`Prepared::matches`]), it is prepared again, so the
/// result is always what [`build`] gives for `spec`.
///
/// # Errors
/// As [`build`].
pub fn build_prepared(prep: &Prepared, spec: &ModelSpec) -> Result<Model, ModelError> {
    if !prep.matches(spec) {
        return build_prepared(&prepare(&prep.input, spec)?, spec);
    }
    spec.validate()?;
    let contours = &prep.kept;
    let est = &prep.est;
    let frame = est.frame;
    let ppm = frame.px_per_mm;
    let half = spec.model.half;
    let sources = &prep.sources;
    let mut warnings = prep.warnings.clone();
    // Manual features: snap in pixels (Dai's rule), then fold into (r, z).
    let mut manual = Vec::new();
    for (name, pts) in &spec.features.0 {
        // validate() admitted only known structures.
        let Some(structure) = name.known() else {
            continue;
        };
        let polys = usable(contours, structure);
        for (i, p) in pts.iter().enumerate() {
            let p = Point2::new(p[0], p[1]);
            // The nearest contour point over the structure's contours: the pick snaps onto it
            // within snap_radius_px (snap_to_polyline's rule) and is refused beyond the limit.
            let nearest = polys
                .iter()
                .filter_map(|poly| nearest_on_polyline(p, poly, true))
                .min_by(|a, b| a.distance.total_cmp(&b.distance));
            let nearest_d = nearest.map_or(f64::INFINITY, |n| n.distance);
            let limit = spec.model.max_correction_mm * ppm;
            if !polys.is_empty() && !(nearest_d <= limit) {
                return Err(ModelError::BadSpec {
                    field: format!("features.json {name}[{i}]"),
                    message: format!(
                        "point ({:.1}, {:.1}) is {:.1} px ({:.2} mm) from the {name} contour, farther than [model] max_correction_mm = {} mm; pick it on or near the outline (within snap_radius_px it snaps onto it; farther, it corrects a locally deformed stretch)",
                        p.x,
                        p.y,
                        nearest_d,
                        nearest_d / ppm,
                        spec.model.max_correction_mm
                    ),
                });
            }
            let q = match nearest {
                Some(n) if n.distance <= spec.model.snap_radius_px => n.point,
                _ => p,
            };
            let (s, z) = frame.to_model_signed(q);
            let r = if s.abs() * ppm <= spec.model.axis_snap_px {
                0.0
            } else {
                s.abs()
            };
            let rz = Point2::new(r, z);
            let target = match structure {
                Structure::GlobeOuter => Target::Outer,
                Structure::GlobeInner => Target::Inner,
                Structure::Lens => Target::Lens,
                Structure::Iris => Target::Iris,
                Structure::CiliaryBody => Target::Ciliary,
            };
            manual.push((target, rz));
        }
    }
    let AssembledSection {
        assembled: asm,
        limbus,
        divider: zonule,
    } = finish(&prep.traced, &manual, &prep.opt, &mut warnings)?;
    let tissues: Vec<Tissue> = asm
        .tissues
        .into_iter()
        .map(|t| {
            let src = sources
                .get(t.name.as_str())
                .cloned()
                .unwrap_or_else(|| "image".into());
            make_tissue(&t.name, &src, t.polygon, t.chains)
        })
        .collect();
    let measurements = measure(&tissues, &asm.chains);
    let has_iris = tissues
        .iter()
        .any(|t| t.name == eyeforge_core::Tissue::Iris);
    warnings.extend(model::check_anatomy(
        &measurements,
        has_iris,
        spec.model.anatomy,
    )?);
    let ax = frame.axis;
    Ok(Model {
        units: "mm".into(),
        source: "image".into(),
        frame: Frame {
            convention: CONVENTION.into(),
            axis: Some(ImageAxis {
                point: [ax.point.x, ax.point.y],
                direction: [ax.direction.x, ax.direction.y],
                angle_deg: ax.angle_deg(),
                method: est.method.clone(),
            }),
            apex_px: Some([ax.point.x, ax.point.y]),
            posterior_pole_px: Some([est.pole_px.x, est.pole_px.y]),
            px_per_mm: Some(ppm),
            scale: Some(est.scale.clone()),
            half,
        },
        tissues,
        chains: asm.chains,
        measurements,
        asymmetry_mm: est.residual_px.is_finite().then(|| est.residual_px / ppm),
        limbus,
        zonule,
        warnings,
    })
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
