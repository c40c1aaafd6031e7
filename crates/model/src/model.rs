//! The model value (`model.json`): frame, tissues, chains, measurements.

use std::collections::BTreeMap;

use eyeforge_core::fit::radius_zone;
use eyeforge_core::polyline::resample_open;
use eyeforge_core::Point2;
use eyeforge_geometry::{
    pappus_area, pappus_volume, polygon_area_centroid, revolve_region, segments_for, TriMesh,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::eyes::SchematicEye;
use crate::frame::ScaleInfo;
use crate::region::{Chain, ChainKind, ChainRef};
use crate::spec::HalfChoice;
use crate::ModelError;

/// One tissue: a closed region of the meridional half-plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tissue {
    /// Tissue name (`cornea`, `sclera`, `iris`, `ciliary_body`, `lens`, `aqueous`, `vitreous`).
    pub name: eyeforge_core::TissueName,
    /// `image`, or the schematic eye it was taken from.
    pub source: String,
    /// The closed region boundary, `(r, z)` mm, counter-clockwise, `r ≥ 0`; the closing edge is
    /// implied. The concatenation of its chains' samples (each chain's last point dropped).
    pub region: Vec<Point2>,
    /// The chains of the boundary, in order.
    pub chains: Vec<ChainRef>,
    /// Area of the region, mm².
    pub area_mm2: f64,
    /// Volume of the solid of revolution, mm³ (Pappus: `2π A r̄`).
    pub volume_mm3: f64,
    /// Area of the revolved boundary surface, mm² (Pappus: `2π ∮ r ds`; axis edges add 0).
    pub surface_area_mm2: f64,
}

/// The axis in the image.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageAxis {
    /// A point of the axis: the anterior corneal apex, px.
    pub point: [f64; 2],
    /// Unit direction toward the posterior pole (image `x` right, `y` down).
    pub direction: [f64; 2],
    /// Angle of `direction` from `+x` toward `+y`, degrees, `(−180, 180]`.
    pub angle_deg: f64,
    /// How it was found (`pca (Dai Eq. 10) + symmetry refinement`, `points`, …).
    pub method: String,
}

/// The model frame and its relation to the image.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// The convention, in words.
    pub convention: String,
    /// The axis in image pixels (absent for schematic eyes).
    pub axis: Option<ImageAxis>,
    /// Anterior corneal apex, px.
    pub apex_px: Option<[f64; 2]>,
    /// Posterior pole (outer surface), px.
    pub posterior_pole_px: Option<[f64; 2]>,
    /// Scale, px/mm.
    pub px_per_mm: Option<f64>,
    /// How the scale was obtained.
    pub scale: Option<ScaleInfo>,
    /// Which half of the section the profiles come from.
    pub half: HalfChoice,
}

pub(crate) const CONVENTION: &str = "millimetres; origin at the anterior corneal apex; +z along the symmetry axis toward the posterior pole; r >= 0 the distance from the axis; regions are (r, z) polygons, counter-clockwise; image pixels x right, y down, pixel (col i, row j) centred at (i, j)";

/// Dimensions of the model, mm. Each is absent when a tissue it needs is missing. "On the
/// axis" means at `r = 0`, where every tissue touching the axis has an exact straight edge.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Anterior corneal apex (`z = 0`) to the posterior outer scleral surface, on the axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axial_length: Option<f64>,
    /// Twice the equator radius of the outer globe surface: its largest distance from the
    /// axis, taken from an axis-aligned ellipse fitted by least trimmed squares around the
    /// largest-`r` point ([`eyeforge_core::fit::equator`]), so tissue stuck to the wall does
    /// not count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equatorial_diameter: Option<f64>,
    /// `π × equatorial_diameter` (the circumference of the revolved equator; Dai et al. Eq. 15).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equatorial_circumference: Option<f64>,
    /// Anterior to posterior corneal surface, on the axis: the difference of the two surfaces'
    /// axis crossings, each from a robust fit over the central 3 mm
    /// ([`eyeforge_core::fit::pole`], the zone of [`eyeforge_core::fit::radius_zone`]), so a
    /// pocket or bump of an outline at the apex does not count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub central_corneal_thickness: Option<f64>,
    /// Posterior corneal surface to the anterior lens surface, on the axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anterior_chamber_depth: Option<f64>,
    /// Anterior to posterior lens surface, on the axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lens_thickness: Option<f64>,
    /// Twice the largest distance of the lens from the axis (the equator).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lens_diameter: Option<f64>,
    /// Posterior lens surface to the inner wall surface (retina, `globe_inner`), on the axis.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vitreous_depth: Option<f64>,
    /// Twice the smallest distance of the iris from the axis (the pupil margin).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pupil_diameter: Option<f64>,
    /// Radius of the anterior corneal surface (cornea/outside boundary): the best-fit sphere,
    /// centred on the axis, over the central 3 mm (`r ≤ 1.5`), outliers trimmed
    /// ([`eyeforge_core::fit::axial_sphere_radius`], the keratometric definition); positive
    /// when the centre of curvature is posterior.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cornea_anterior_radius: Option<f64>,
    /// Radius of the posterior corneal surface (cornea/aqueous boundary), same fit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cornea_posterior_radius: Option<f64>,
    /// Radius of the anterior lens surface (lens/aqueous boundary), same fit over the central
    /// zone clear of the iris, `r ≤ min(1.5, pupil radius − 0.25)`
    /// ([`eyeforge_core::fit::radius_zone`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lens_anterior_radius: Option<f64>,
    /// Radius of the posterior lens surface (lens/vitreous boundary), same fit; negative.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lens_posterior_radius: Option<f64>,
    /// Wall thickness at the equator: the radial gap between the outer wall surface at its
    /// equator (the [`eyeforge_core::fit::equator`] of the outer boundary, as for
    /// `equatorial_diameter`) and the inner wall surface at the same `z`, both from robust
    /// ellipse fits ([`eyeforge_core::fit::equator_thickness`]). The wall is `globe_outer` −
    /// `globe_inner`, so it includes the choroid/retina lining when that is not segmented
    /// separately.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sclera_thickness_equator: Option<f64>,
    /// Wall thickness at the posterior pole (sclera plus lining, as above): the difference of
    /// the outer and inner wall surfaces' crossings of the axis, each from a robust fit over
    /// `r ≤` [`eyeforge_core::fit::POLE_ZONE_MM`] ([`eyeforge_core::fit::pole`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sclera_thickness_posterior: Option<f64>,
}

impl Measurements {
    /// `(name, value)` of every measurement, in declaration order.
    pub fn entries(&self) -> Vec<(&'static str, Option<f64>)> {
        vec![
            ("axial_length", self.axial_length),
            ("equatorial_diameter", self.equatorial_diameter),
            ("equatorial_circumference", self.equatorial_circumference),
            ("central_corneal_thickness", self.central_corneal_thickness),
            ("anterior_chamber_depth", self.anterior_chamber_depth),
            ("lens_thickness", self.lens_thickness),
            ("lens_diameter", self.lens_diameter),
            ("vitreous_depth", self.vitreous_depth),
            ("pupil_diameter", self.pupil_diameter),
            ("cornea_anterior_radius", self.cornea_anterior_radius),
            ("cornea_posterior_radius", self.cornea_posterior_radius),
            ("lens_anterior_radius", self.lens_anterior_radius),
            ("lens_posterior_radius", self.lens_posterior_radius),
            ("sclera_thickness_equator", self.sclera_thickness_equator),
            (
                "sclera_thickness_posterior",
                self.sclera_thickness_posterior,
            ),
        ]
    }
}

/// One row of [`Model::norms_comparison`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormRow {
    /// Measurement name.
    pub quantity: String,
    /// The model's value, mm.
    pub value: Option<f64>,
    /// Published values `(source, mm)`: the schematic eyes and anatomical references of
    /// shared/reference/eye-anatomy.md.
    pub norms: Vec<(String, f64)>,
    /// Normal anatomical range, mm, when one is published.
    pub range: Option<[f64; 2]>,
    /// Whether `value` lies within `range`.
    pub within_range: Option<bool>,
}

/// A model of every eye tissue in millimetres; serialized, this is `model.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Always `mm`.
    pub units: String,
    /// `image`, or the schematic eye's name.
    pub source: String,
    /// The frame.
    pub frame: Frame,
    /// The tissues, in the order cornea, sclera, iris, ciliary_body, lens, aqueous, vitreous
    /// (absent ones skipped).
    pub tissues: Vec<Tissue>,
    /// Every boundary chain; tissues refer to them by index.
    pub chains: Vec<Chain>,
    /// Dimensions.
    pub measurements: Measurements,
    /// Mirror residual of the contours about the final axis, mm (absent for schematic eyes).
    pub asymmetry_mm: Option<f64>,
    /// The corneoscleral segment used, `[outer limbus, inner limbus]`, `(r, z)` mm.
    pub limbus: [Point2; 2],
    /// The aqueous/vitreous segment used, `[ciliary tip, lens equator]`, `(r, z)` mm.
    pub zonule: Option<[Point2; 2]>,
    /// What was repaired or assumed on the way.
    pub warnings: Vec<String>,
}

pub(crate) fn make_tissue(
    name: &str,
    source: &str,
    region: Vec<Point2>,
    chains: Vec<ChainRef>,
) -> Tissue {
    let mut closed = region.clone();
    closed.push(region[0]);
    Tissue {
        name: name.into(),
        source: source.into(),
        area_mm2: polygon_area_centroid(&region).map_or(0.0, |a| a.0.abs()),
        volume_mm3: pappus_volume(&region).abs(),
        surface_area_mm2: pappus_area(&closed),
        region,
        chains,
    }
}

/// A chain as points at most `step` apart (mm): its spline evaluated at even parameter steps
/// (the parameter is the chord length, so about `step` of arc) when it has one, else its
/// samples resampled at equal arc length. Both ends exact.
fn dense_samples(c: &Chain, step: f64) -> Vec<Point2> {
    match &c.spline {
        Some(sp) => {
            let (t0, t1) = sp.t_range();
            let n = (((t1 - t0) / step).ceil() as usize).clamp(1, 1_000_000);
            (0..=n)
                .map(|k| sp.eval(t0 + (t1 - t0) * k as f64 / n as f64))
                .collect()
        }
        None if c.samples.len() >= 2 => {
            let len: f64 = c.samples.windows(2).map(|e| (e[1] - e[0]).norm()).sum();
            let n = ((len / step).ceil() as usize).clamp(1, 1_000_000);
            resample_open(&c.samples, n + 1)
        }
        None => c.samples.clone(),
    }
}

/// Indices of the Ramer–Douglas–Peucker simplification of the open polyline `p` under `tol`
/// (Douglas & Peucker 1973), iterative, ends always kept.
pub(crate) fn rdp(p: &[Point2], tol: f64) -> Vec<usize> {
    let mut keep = vec![false; p.len()];
    keep[0] = true;
    keep[p.len() - 1] = true;
    let mut stack = vec![(0usize, p.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut far, mut dmax) = (a, 0.0);
        for (i, q) in p.iter().enumerate().take(b).skip(a + 1) {
            let d = eyeforge_core::nearest::segment_distance(*q, p[a], p[b]);
            if d > dmax {
                (far, dmax) = (i, d);
            }
        }
        if dmax > tol {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    (0..p.len()).filter(|&i| keep[i]).collect()
}

/// A chain's samples at the surface resolution: the chain simplified under a chord tolerance of
/// `min(max_edge / 100, 0.002 mm)` (so curved, sharp and thin parts keep their vertices and the
/// mesh volume stays within about 0.1 % of Pappus), then every edge longer than
/// `max_edge` split evenly along the original samples. The junctions are kept exactly; axis
/// chains keep only their ends. Computed from the chain alone, so the two tissues that share
/// it get bit-identical points.
fn coarse_chain(c: &Chain, max_edge: f64) -> Vec<Point2> {
    let p = &c.samples;
    if p.len() < 2 || c.kind == ChainKind::Axis {
        return p.iter().copied().take(1).chain(p.last().copied()).collect();
    }
    let idx = rdp(p, (0.01 * max_edge).min(0.002));
    let mut out = Vec::new();
    for w in idx.windows(2) {
        let piece = &p[w[0]..=w[1]];
        let len: f64 = piece.windows(2).map(|e| (e[1] - e[0]).norm()).sum();
        let n = ((len / max_edge).ceil() as usize).max(1);
        let pts = resample_open(piece, n + 1);
        out.extend(pts.iter().take(n));
    }
    out.push(p[p.len() - 1]);
    out
}

/// The profile one tissue's surface of revolution is made from ([`Model::surface_inputs`]):
/// its coarse region polygon from the resampled chains (when usable), its full region polygon
/// (the fallback), and the angular segments.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceInput {
    /// The tissue's name.
    pub name: String,
    segments: usize,
    coarse: Option<Vec<Point2>>,
    region: Vec<Point2>,
}

impl SurfaceInput {
    /// The surface ([`revolve_region`]) of the coarse polygon, or of the full region polygon
    /// when the coarse one is not simple (a feature thinner than the edge length).
    ///
    /// # Errors
    /// A region [`revolve_region`] rejects.
    pub fn revolve(&self) -> Result<TriMesh, ModelError> {
        let mesh = match self
            .coarse
            .as_ref()
            .map(|r| revolve_region(r, self.segments))
        {
            Some(Ok(m)) => Ok(m),
            _ => revolve_region(&self.region, self.segments),
        };
        mesh.map_err(|e| ModelError::geometry(format!("surface of {}", self.name), e))
    }
}

impl Model {
    /// `Err` with a one-line message when `units` is not `mm`: every length of a model is in
    /// millimetres, and a model.json that says otherwise was not written by eyeforge (or was
    /// edited), so its numbers cannot be trusted to mean what the meshes and simulations take.
    pub fn check_units(&self) -> Result<(), String> {
        if self.units == "mm" {
            Ok(())
        } else {
            Err(format!(
                "units = {:?}: eyeforge models are in millimetres; give \"mm\" (and the lengths in mm)",
                self.units
            ))
        }
    }

    /// The tissue called `name`.
    pub fn tissue(&self, name: &str) -> Option<&Tissue> {
        self.tissues.iter().find(|t| t.name == name)
    }

    /// Samples of the chains between tissues `a` and `b` (`outside`, `axis` allowed).
    pub fn interface(&self, a: &str, b: &str) -> Vec<Point2> {
        self.chains
            .iter()
            .filter(|c| (c.left == a && c.right == b) || (c.left == b && c.right == a))
            .flat_map(|c| c.samples.iter().copied())
            .collect()
    }

    /// Surfaces of revolution of every tissue (via [`eyeforge_geometry::revolve_region`]):
    /// closed, manifold, outward oriented. Each boundary chain is resampled at equal arc
    /// length with steps of at most `max_edge_mm` between its junctions, and all tissues use
    /// the same angular segments (the arc edge at the largest radius at most `max_edge_mm`),
    /// so the resolution is set in millimetres and adjacent tissues share their interface
    /// vertices bit for bit. A tissue whose coarse profile is not a simple polygon (a feature
    /// thinner than `max_edge_mm`) falls back to its full region polygon.
    ///
    /// # Errors
    /// A non-positive `max_edge_mm`, or a region [`revolve_region`] rejects.
    pub fn surfaces(&self, max_edge_mm: f64) -> Result<Vec<(String, TriMesh)>, ModelError> {
        // One tissue per task (rayon), in the tissues' order.
        self.surface_inputs(max_edge_mm)?
            .par_iter()
            .map(|s| s.revolve().map(|m| (s.name.clone(), m)))
            .collect()
    }

    /// What each tissue's surface in [`Model::surfaces`] is made from, in the tissues' order:
    /// two equal [`SurfaceInput`]s revolve to the same surface, so a viewer that kept the
    /// surfaces of an earlier model revolves again only the tissues whose input changed.
    ///
    /// # Errors
    /// A non-positive `max_edge_mm`.
    pub fn surface_inputs(&self, max_edge_mm: f64) -> Result<Vec<SurfaceInput>, ModelError> {
        let n = self.surface_segments(max_edge_mm)?;
        let coarse: Vec<Vec<Point2>> = self
            .chains
            .iter()
            .map(|c| coarse_chain(c, max_edge_mm))
            .collect();
        Ok(self
            .tissues
            .iter()
            .map(|t| SurfaceInput {
                name: t.name.to_string(),
                segments: n,
                coarse: self.coarse_region(t, &coarse),
                region: t.region.clone(),
            })
            .collect())
    }

    /// The surface of the one tissue `name`, exactly as [`Model::surfaces`] makes it (the same
    /// angular segments and chain samples, so the same vertices), without revolving the others;
    /// `None` when the model has no such tissue.
    ///
    /// # Errors
    /// As [`Model::surfaces`].
    pub fn surface(&self, name: &str, max_edge_mm: f64) -> Result<Option<TriMesh>, ModelError> {
        let n = self.surface_segments(max_edge_mm)?;
        let Some(t) = self.tissue(name) else {
            return Ok(None);
        };
        // Only the chains this tissue uses are sampled.
        let coarse: Vec<Vec<Point2>> = self
            .chains
            .iter()
            .enumerate()
            .map(|(k, c)| {
                if t.chains.iter().any(|r| r.chain == k) {
                    coarse_chain(c, max_edge_mm)
                } else {
                    Vec::new()
                }
            })
            .collect();
        self.tissue_surface(t, n, &coarse).map(|(_, m)| Some(m))
    }

    /// The angular segments of every surface at `max_edge_mm` (the arc edge at the largest
    /// radius of any tissue at most `max_edge_mm`).
    fn surface_segments(&self, max_edge_mm: f64) -> Result<usize, ModelError> {
        if !(max_edge_mm.is_finite() && max_edge_mm > 0.0) {
            return Err(ModelError::BadSpec {
                field: "max_edge_mm".into(),
                message: format!("{max_edge_mm} must be finite and > 0"),
            });
        }
        let rmax = self
            .tissues
            .iter()
            .flat_map(|t| t.region.iter().map(|p| p.x))
            .fold(0.0, f64::max);
        Ok(segments_for(max_edge_mm, rmax))
    }

    /// The surface of `t` with `n` segments from the chain samples `coarse`.
    fn tissue_surface(
        &self,
        t: &Tissue,
        n: usize,
        coarse: &[Vec<Point2>],
    ) -> Result<(String, TriMesh), ModelError> {
        let input = SurfaceInput {
            name: t.name.to_string(),
            segments: n,
            coarse: self.coarse_region(t, coarse),
            region: t.region.clone(),
        };
        input.revolve().map(|m| (input.name, m))
    }

    /// The region of `t` from its chains' coarse samples (each chain's last point dropped), or
    /// `None` when its chain references are unusable.
    fn coarse_region(&self, t: &Tissue, coarse: &[Vec<Point2>]) -> Option<Vec<Point2>> {
        if t.chains.is_empty() {
            return None;
        }
        let mut out = Vec::new();
        for cr in &t.chains {
            let pts = coarse.get(cr.chain)?;
            if cr.reversed {
                out.extend(pts.iter().rev().take(pts.len().saturating_sub(1)));
            } else {
                out.extend(pts.iter().take(pts.len().saturating_sub(1)));
            }
        }
        (out.len() >= 3).then_some(out)
    }

    /// The measurements next to the schematic-eye values and anatomical norms of
    /// shared/reference/eye-anatomy.md.
    pub fn norms_comparison(&self) -> Vec<NormRow> {
        norm_rows(&self.measurements)
    }
}

/// The rows of [`Model::norms_comparison`] for measurements `m`.
fn norm_rows(m: &Measurements) -> Vec<NormRow> {
    let eyes = SchematicEye::ALL;
    let published = |q: &str| -> Vec<(String, f64)> {
        eyes.iter()
            .filter_map(|e| {
                let p = e.params();
                let v = match q {
                    "central_corneal_thickness" => Some(p.cct),
                    "anterior_chamber_depth" => Some(p.acd),
                    "lens_thickness" => Some(p.lt),
                    "vitreous_depth" => Some(p.vd),
                    "cornea_anterior_radius" => Some(p.cornea_ant.0),
                    "cornea_posterior_radius" => Some(p.cornea_post.0),
                    "lens_anterior_radius" => Some(p.lens_ant.0),
                    "lens_posterior_radius" => Some(p.lens_post.0),
                    _ => None,
                };
                v.map(|v| (e.name().to_string(), v))
            })
            .collect()
    };
    let anat = |q: &str| -> (Vec<(String, f64)>, Option<[f64; 2]>) {
        match q {
            "axial_length" => (
                vec![("Bekerman 2014 (CT)".into(), 23.4)],
                Some([22.0, 24.8]),
            ),
            "equatorial_diameter" => (
                vec![("Bekerman 2014 transverse".into(), 24.2)],
                Some([23.0, 25.5]),
            ),
            "equatorial_circumference" => (vec![("Dai et al. 2010".into(), 74.5)], None),
            "central_corneal_thickness" => (vec![], Some([0.52, 0.54])),
            "pupil_diameter" => (vec![], Some([3.0, 4.7])),
            "lens_diameter" => (vec![("Rosen 2006".into(), 9.5)], Some([9.0, 10.0])),
            "sclera_thickness_equator" => (
                vec![("Vurgese 2012 sclera".into(), 0.42)],
                Some([0.27, 0.57]),
            ),
            "sclera_thickness_posterior" => (
                vec![("Vurgese 2012 sclera".into(), 0.94)],
                Some([0.76, 1.12]),
            ),
            _ => (vec![], None),
        }
    };
    m.entries()
        .into_iter()
        .map(|(q, v)| {
            let mut norms = published(q);
            let (extra, range) = anat(q);
            norms.extend(extra);
            NormRow {
                quantity: q.into(),
                value: v,
                norms,
                range,
                within_range: match (v, range) {
                    (Some(x), Some([lo, hi])) => Some(x >= lo && x <= hi),
                    _ => None,
                },
            }
        })
        .collect()
}

/// Checks the anatomy of an image's model (issue 20 §3): `Err` for what no eye can have, of any
/// species (a lens thicker than half the globe's axial length, no anterior chamber in front of
/// an iris), with its likely cause; warnings for a measurement far outside the human norms, the
/// range of shared/reference/eye-anatomy.md ([`Model::norms_comparison`]) or of the published
/// schematic eyes, widened on each side by half the range's centre. So widened, the ranges hold
/// real adult specimens and the eyes of other large mammals; a value outside says "look at the
/// segmentation", not "wrong".
///
/// # Errors
/// [`ModelError::Implausible`] naming the measurement.
pub(crate) fn check_anatomy(
    m: &Measurements,
    has_iris: bool,
    anatomy: crate::spec::Anatomy,
) -> Result<Vec<String>, ModelError> {
    if let (Some(lt), Some(al)) = (m.lens_thickness, m.axial_length) {
        if lt > 0.5 * al {
            return Err(ModelError::Implausible {
                measurement: "lens_thickness".into(),
                why: format!("{lt:.2} mm is more than half the axial length ({al:.2} mm)"),
                cause: "the lens's level set probably ran out of the lens into the cavity (a background or a cavity of the lens's colour); look at segmentation/overlay.png and start the lens inside it, on a channel where its edge shows".into(),
            });
        }
    }
    if let Some(acd) = m.anterior_chamber_depth {
        if has_iris && acd <= 0.05 {
            return Err(ModelError::Implausible {
                measurement: "anterior_chamber_depth".into(),
                why: format!("{acd:.3} mm with an iris in front of the lens"),
                cause: "the lens or the inner wall probably reaches the cornea; look at segmentation/overlay.png (the lens's outline, and globe_inner's in front of the iris)".into(),
            });
        }
    }
    let mut warnings = Vec::new();
    if anatomy == crate::spec::Anatomy::Any {
        return Ok(warnings);
    }
    for row in norm_rows(m) {
        let Some(v) = row.value else { continue };
        let [lo, hi] = match row.range {
            Some(r) => r,
            None if !row.norms.is_empty() => {
                let vals = row.norms.iter().map(|n| n.1.abs());
                let lo = vals.clone().fold(f64::INFINITY, f64::min);
                [lo, vals.fold(f64::NEG_INFINITY, f64::max)]
            }
            None => continue,
        };
        let margin = 0.25 * (lo + hi);
        if v.abs() < lo - margin || v.abs() > hi + margin {
            warnings.push(format!(
                "{}: {:.3} mm is far outside the usual {lo:.2}-{hi:.2} mm of an adult human eye; check the segmentation there",
                row.quantity, v
            ));
        }
    }
    Ok(warnings)
}

/// Axis interval `(z_min, z_max)` of a region (its vertices with `r == 0`).
fn axis_interval(t: &Tissue) -> Option<(f64, f64)> {
    let zs: Vec<f64> = t
        .region
        .iter()
        .filter(|p| p.x == 0.0)
        .map(|p| p.y)
        .collect();
    if zs.len() < 2 {
        return None;
    }
    Some((
        zs.iter().copied().fold(f64::INFINITY, f64::min),
        zs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ))
}

/// Computes the measurements of the tissues (definitions on [`Measurements`]).
pub(crate) fn measure(tissues: &[Tissue], chains: &[Chain]) -> Measurements {
    use eyeforge_core::{Side, Tissue as T};
    let by: BTreeMap<&str, &Tissue> = tissues.iter().map(|t| (t.name.as_str(), t)).collect();
    let tissue = |t: T| by.get(t.name()).copied();
    let iv = |t: T| tissue(t).and_then(axis_interval);
    let between = |a: T, b: Side| {
        let a = Side::from(a);
        chains
            .iter()
            .filter(move |c| (c.left == a && c.right == b) || (c.left == b && c.right == a))
    };
    let iface = |a: T, b: Side| -> Vec<Point2> {
        between(a, b)
            .flat_map(|c| c.samples.iter().copied())
            .collect()
    };
    // The radius fits see each boundary at an even 0.01 mm spacing: the spline itself where
    // the chain has one (its samples are sparse on smooth arcs, a handful inside a small
    // zone), else the samples resampled. Even spacing also weights the fit by arc length.
    let iface_dense = |a: T, b: Side| -> Vec<Point2> {
        between(a, b).flat_map(|c| dense_samples(c, 0.01)).collect()
    };
    let pupil_radius =
        tissue(T::Iris).map(|t| t.region.iter().map(|p| p.x).fold(f64::INFINITY, f64::min));
    let radius = |pts: Vec<Point2>, zone: f64| -> Option<f64> {
        let central: Vec<Point2> = pts.into_iter().filter(|p| p.x <= zone).collect();
        if central.iter().all(|p| p.x > 0.0) {
            return None; // the surface must reach the axis
        }
        eyeforge_core::fit::axial_sphere_radius(&central)
    };
    let cornea = iv(T::Cornea);
    let lens = iv(T::Lens);
    let outer_all: Vec<Point2> = [T::Cornea, T::Sclera]
        .into_iter()
        .flat_map(|t| iface(t, Side::Outside))
        .collect();
    let eq = eyeforge_core::fit::equator(&outer_all).map(|(r, z)| Point2::new(r, z));
    let axial = tissues
        .iter()
        .filter_map(axis_interval)
        .map(|x| x.1)
        .fold(None, |m: Option<f64>, z| Some(m.map_or(z, |v| v.max(z))));
    // The inner wall surface: the sclera against everything inside the globe.
    let inner_wall: Vec<Point2> = [T::Aqueous, T::Vitreous, T::CiliaryBody, T::Iris, T::Lens]
        .into_iter()
        .flat_map(|t| iface_dense(T::Sclera, t.into()))
        .collect();
    let ste = eyeforge_core::fit::equator_thickness(&outer_all, &inner_wall);
    let stp = iv(T::Sclera).and_then(|_| {
        let zone = eyeforge_core::fit::POLE_ZONE_MM;
        let outer = eyeforge_core::fit::pole(&iface_dense(T::Sclera, Side::Outside), zone)?;
        let inner = eyeforge_core::fit::pole(&inner_wall, zone)?;
        (outer > inner).then_some(outer - inner)
    });
    let d = eq.map(|p| 2.0 * p.x);
    Measurements {
        axial_length: axial,
        equatorial_diameter: d,
        equatorial_circumference: d.map(|d| std::f64::consts::PI * d),
        central_corneal_thickness: cornea.and_then(|_| {
            let zone = radius_zone(false, None);
            let a = eyeforge_core::fit::pole(&iface_dense(T::Cornea, Side::Outside), zone)?;
            let p = eyeforge_core::fit::pole(&iface_dense(T::Cornea, T::Aqueous.into()), zone)?;
            (p > a).then_some(p - a)
        }),
        anterior_chamber_depth: match (cornea, lens, tissue(T::Aqueous).is_some()) {
            (Some(c), Some(l), true) => Some(l.0 - c.1),
            _ => None,
        },
        lens_thickness: lens.map(|l| l.1 - l.0),
        lens_diameter: tissue(T::Lens)
            .map(|t| 2.0 * t.region.iter().map(|p| p.x).fold(0.0, f64::max)),
        vitreous_depth: match (lens, iv(T::Vitreous)) {
            (Some(_), Some(v)) => Some(v.1 - v.0),
            _ => None,
        },
        pupil_diameter: pupil_radius.map(|r| 2.0 * r),
        cornea_anterior_radius: radius(
            iface_dense(T::Cornea, Side::Outside),
            radius_zone(false, None),
        ),
        cornea_posterior_radius: radius(
            iface_dense(T::Cornea, T::Aqueous.into()),
            radius_zone(false, None),
        ),
        lens_anterior_radius: radius(
            iface_dense(T::Lens, T::Aqueous.into()),
            radius_zone(true, pupil_radius),
        ),
        lens_posterior_radius: radius(
            iface_dense(T::Lens, T::Vitreous.into()),
            radius_zone(false, None),
        ),
        sclera_thickness_equator: ste,
        sclera_thickness_posterior: stp,
    }
}
