//! Ground truth of a phantom (`truth.json`) and the measurements taken from its geometry.

use eyeforge_core::{Structure, Tissue};
use serde::{Deserialize, Serialize};

use crate::anatomy::Anatomy;
use crate::eye::Section;
use crate::geom::*;
use crate::params::PhantomParams;

/// Labels of the `labels` image, with their names.
/// Labels 1–8 are the model's tissues but for 3, the choroid and retina (part of the model's
/// sclera, the wall); 0 and 9 are what lies outside the globe.
pub const LEGEND: [(u8, &str); 10] = [
    (0, "background"),
    (1, Tissue::Cornea.name()),
    (2, Tissue::Sclera.name()),
    (3, "choroid_retina"),
    (4, Tissue::Iris.name()),
    (5, Tissue::CiliaryBody.name()),
    (6, Tissue::Lens.name()),
    (7, Tissue::Aqueous.name()),
    (8, Tissue::Vitreous.name()),
    (9, "extraocular"),
];

/// The symmetry axis in the image.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisTruth {
    /// A point of the axis: the anterior corneal apex, px.
    pub point: [f64; 2],
    /// Unit direction toward the posterior pole (image `x` right, `y` down).
    pub direction: [f64; 2],
    /// Angle of `direction` from `+x` toward `+y`, degrees, in `[0, 360)`.
    pub angle_deg: f64,
}

/// One entry of the label legend.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LegendEntry {
    /// Label value in the labels image.
    pub label: u8,
    /// Tissue name.
    pub name: String,
}

/// A named region given by closed polygons in pixels (even-odd rule, pixel centres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Name (`cornea`, …, or a structure name such as `globe_outer`).
    pub name: String,
    /// Label of the tissue; 0 for composite structures.
    pub label: u8,
    /// Closed polygons `[[x, y], …]`, px; the closing edge is implied.
    pub polygons: Vec<Vec<[f64; 2]>>,
}

/// Dimensions measured on the generated geometry (after damage), mm. "Along the axis" means
/// on the line through the anterior apex in the axis direction, between the crossings of the
/// named surfaces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Anterior corneal apex to the posterior outer scleral surface, along the axis.
    pub axial_length: f64,
    /// Extent of the globe outer surface perpendicular to the axis: the sum of the two sides'
    /// equator radii, [`eyeforge_core::fit::equator`] (the plain largest extent, unless a wall
    /// bulge sits at the equator).
    pub equatorial_diameter: f64,
    /// Anterior to posterior corneal surface, along the axis.
    pub central_corneal_thickness: f64,
    /// Posterior corneal surface to the lens anterior surface, along the axis.
    pub anterior_chamber_depth: f64,
    /// Lens anterior to posterior surface, along the axis.
    pub lens_thickness: f64,
    /// Distance between the two lens equator points (invariant under lens tilt).
    pub lens_diameter: f64,
    /// Lens posterior surface to the inner surface of the lining (retina), along the axis.
    pub vitreous_depth: f64,
    /// Sum of the distances from the axis of the two pupil margins (innermost iris points).
    pub pupil_diameter: f64,
    /// Distance from the outer equator point ([`eyeforge_core::fit::equator`] of each side) to
    /// the inner scleral surface, mean of both sides.
    pub sclera_thickness_equator: f64,
    /// Outer to inner scleral surface at the posterior pole, along the axis.
    pub sclera_thickness_posterior: f64,
    /// Radius of the best-fit sphere (centre on the axis) to the anterior corneal surface over
    /// the central 3 mm (`|s| ≤ 1.5`), [`eyeforge_core::fit::axial_sphere_radius`]: the same
    /// definition as the model's measurement.
    pub cornea_anterior_radius: f64,
    /// Best-fit sphere radius of the posterior corneal surface (same fit).
    pub cornea_posterior_radius: f64,
    /// Best-fit sphere radius of the lens anterior surface (same fit, over the zone clear of the
    /// iris of [`eyeforge_core::fit::radius_zone`], with half of `pupil_diameter` as the pupil
    /// radius; positive = centre posterior).
    pub lens_anterior_radius: f64,
    /// Best-fit sphere radius of the lens posterior surface (same fit; negative = centre anterior).
    pub lens_posterior_radius: f64,
}

/// Everything known about a phantom; serialized as `truth.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Scale, pixels per millimetre.
    pub px_per_mm: f64,
    /// The symmetry axis.
    pub axis: AxisTruth,
    /// Anterior corneal apex, px.
    pub anterior_apex_px: [f64; 2],
    /// Posterior pole on the outer sclera, px.
    pub posterior_pole_px: [f64; 2],
    /// Label legend.
    pub legend: Vec<LegendEntry>,
    /// Every tissue (labels 1–9) with its boundary polygons, px; filling them at pixel centres
    /// gives exactly the labels image.
    pub tissues: Vec<Region>,
    /// Segmentation targets: `globe_outer` (labels 1–8), `globe_inner` (labels 4–8), `lens`,
    /// `iris` (two polygons), `ciliary_body` (two polygons).
    pub structures: Vec<Region>,
    /// Dimensions actually used, mm.
    pub anatomy: Anatomy,
    /// Dimensions measured on the generated geometry, mm.
    pub measurements: Measurements,
    /// Effective parameters, with every seed-drawn default filled in, so that
    /// `generate(&truth.params)` reproduces the phantom.
    pub params: PhantomParams,
}

impl Truth {
    /// The meridional coordinates `(r, z)`, mm, of image point `q` (px) in the true frame: `r`
    /// the signed distance from the axis, `z` the distance along it from the anterior apex.
    pub fn meridional_mm(&self, q: [f64; 2]) -> eyeforge_core::Point2 {
        let [ax, ay] = self.anterior_apex_px;
        let [dx, dy] = self.axis.direction;
        let (vx, vy) = (q[0] - ax, q[1] - ay);
        eyeforge_core::Point2::new(
            (vy * dx - vx * dy) / self.px_per_mm,
            (vx * dx + vy * dy) / self.px_per_mm,
        )
    }

    /// The wall (sclera + lining, `globe_outer` − `globe_inner`) thickness at the equator and at
    /// the posterior pole, mm, by the model's definitions on the truth polygons:
    /// [`eyeforge_core::fit::equator_thickness`] on each half of the section (the mean of both),
    /// and the difference of the two surfaces' [`eyeforge_core::fit::pole`] behind the middle
    /// of the axial length (both halves together). `None` when a structure is missing or a fit
    /// fails.
    pub fn wall_thickness(&self) -> Option<(f64, f64)> {
        use eyeforge_core::{fit, Point2};
        let poly = |name: &str| -> Option<Vec<Point2>> {
            let p = self
                .structures
                .iter()
                .find(|r| r.name == name)?
                .polygons
                .first()?;
            Some(p.iter().map(|&q| self.meridional_mm(q)).collect())
        };
        let (o, i) = (
            poly(Structure::GlobeOuter.name())?,
            poly(Structure::GlobeInner.name())?,
        );
        let half = |pts: &[Point2], sign: f64| -> Vec<Point2> {
            pts.iter()
                .filter(|p| sign * p.x > 0.0)
                .map(|p| Point2::new(sign * p.x, p.y))
                .collect()
        };
        let side = |sign: f64| fit::equator_thickness(&half(&o, sign), &half(&i, sign));
        // Only the posterior crossings: the outer outline also crosses the axis at the apex.
        let zmid = 0.5 * self.measurements.axial_length;
        let back = |pts: &[Point2]| -> Vec<Point2> {
            pts.iter().copied().filter(|p| p.y > zmid).collect()
        };
        let post =
            fit::pole(&back(&o), fit::POLE_ZONE_MM)? - fit::pole(&back(&i), fit::POLE_ZONE_MM)?;
        Some((0.5 * (side(1.0)? + side(-1.0)?), post))
    }
}

fn pair_gap(zs: &[f64], i: usize, j: usize) -> f64 {
    match (zs.get(i), zs.get(j)) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    }
}

/// Measures the section (mm).
pub(crate) fn measure(sec: &Section) -> Measurements {
    let t = sec.tissues();
    let outer = sec.globe_outer();
    let inner = sec.globe_inner();
    let zo = axis_crossings(&outer);
    let zi = axis_crossings(&inner);
    let zc = axis_crossings(&t[0][0]);
    let zs = axis_crossings(&t[1][0]);
    let zl = axis_crossings(&t[5][0]);
    let axial = pair_gap(&zo, 0, zo.len().saturating_sub(1));
    let cct = pair_gap(&zc, 0, 1);
    let acd = match (zc.get(1), zl.first()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let lt = pair_gap(&zl, 0, zl.len().saturating_sub(1));
    let vd = match (zl.last(), zi.last()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let n = zs.len();
    let stp = if n >= 2 {
        zs[n - 1] - zs[n - 2]
    } else {
        f64::NAN
    };
    // The equator of each side, [`eyeforge_core::fit::equator`] (as the model measures it).
    let equator = |sign: f64| -> V2 {
        let side: Vec<eyeforge_core::Point2> = outer
            .iter()
            .filter(|p| sign * p.x > 0.0)
            .map(|p| eyeforge_core::Point2::new(sign * p.x, p.y))
            .collect();
        let (r, z) = eyeforge_core::fit::equator(&side).unwrap_or((f64::NAN, f64::NAN));
        v2(sign * r, z)
    };
    let (eq_right, eq_left) = (equator(1.0), equator(-1.0));
    let (smax, smin) = (eq_right.x, eq_left.x);
    let eq_thick = |sign: f64, h: &crate::eye::Half| {
        let p = if sign > 0.0 { eq_right } else { eq_left };
        let chain: Vec<V2> = h
            .scl_in_front
            .iter()
            .chain(&h.scl_in_cb)
            .chain(&h.scl_in_back)
            .copied()
            .collect();
        poly_dist(p, &chain, false)
    };
    let ste = 0.5 * (eq_thick(1.0, &sec.right) + eq_thick(-1.0, &sec.left));
    let pupil = [&t[3][0], &t[3][1]]
        .iter()
        .map(|p| p.iter().map(|q| q.x.abs()).fold(f64::INFINITY, f64::min))
        .sum();
    let both = |a: &[V2], b: &[V2]| -> Vec<V2> { a.iter().chain(b).copied().collect() };
    let shift =
        |v: Vec<V2>, z0: f64| -> Vec<V2> { v.into_iter().map(|p| v2(p.x, p.y - z0)).collect() };
    let zone =
        |lens_anterior: bool| eyeforge_core::fit::radius_zone(lens_anterior, Some(0.5 * pupil));
    let radius = |pts: Vec<V2>, zone: f64| {
        let central: Vec<eyeforge_core::Point2> = pts
            .iter()
            .filter(|p| p.x.abs() <= zone)
            .map(|p| eyeforge_core::Point2::new(p.x, p.y))
            .collect();
        eyeforge_core::fit::axial_sphere_radius(&central).unwrap_or(f64::NAN)
    };
    Measurements {
        axial_length: axial,
        equatorial_diameter: smax - smin,
        central_corneal_thickness: cct,
        anterior_chamber_depth: acd,
        lens_thickness: lt,
        lens_diameter: sec.right.equator.dist(sec.left.equator),
        vitreous_depth: vd,
        pupil_diameter: pupil,
        sclera_thickness_equator: ste,
        sclera_thickness_posterior: stp,
        cornea_anterior_radius: radius(both(&sec.right.cor_ant, &sec.left.cor_ant), zone(false)),
        cornea_posterior_radius: radius(
            shift(both(&sec.right.cor_post, &sec.left.cor_post), cct),
            zone(false),
        ),
        lens_anterior_radius: radius(both(&sec.right.lens_ant, &sec.left.lens_ant), zone(true)),
        lens_posterior_radius: radius(both(&sec.right.lens_post, &sec.left.lens_post), zone(false)),
    }
}
