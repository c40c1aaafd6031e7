//! The model of a phantom against the phantom's truth (`model_accuracy.json` of the demo).
//!
//! Measurements are compared with `truth.measurements` under the definitions of
//! [`eyeforge_model::Measurements`], with one adjustment: the model's wall is `globe_outer` −
//! `globe_inner`, i.e. sclera plus the choroid/retina lining, so its
//! `sclera_thickness_equator` and `sclera_thickness_posterior` are compared with the true
//! *wall* thickness computed from the truth polygons with the same functions
//! ([`eyeforge_phantom::Truth::wall_thickness`]); truth.json's sclera-only values are given in
//! the note.
//! Tolerances are those of issue 3 §8: 2 % or half a pixel, whichever is larger (1 % for the
//! axial length, the equatorial diameter and circumference).
//!
//! Region Dice: each truth tissue polygon (pixels) is mapped into the true meridional frame
//! (true axis, true apex, true scale) and split into its two halves, each folded onto
//! `r ≥ 0`; the model's region (its own frame) and each true half are rasterized on a common
//! 0.01 mm grid of the half-plane, and the tissue's Dice is the mean over the two halves. The
//! Dice of the two truth halves against each other is reported beside it: where the phantom
//! is not a solid of revolution (a tilted lens), no model of revolution can match both halves. The
//! model's wall lining is part of its sclera, so the truth's `choroid_retina` counts as sclera.
//! Required (issue 3 §8): 0.95, or 0.85 for the cornea, iris and ciliary body.

use eyeforge_core::raster::fill_polygons;
use eyeforge_core::{Point2, Tissue, Vector2};
use eyeforge_model::Model;
use eyeforge_phantom::Truth;
use serde::{Deserialize, Serialize};

use crate::figures::TruthRow;

/// One measurement against its true value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasurementAccuracy {
    /// Measurement name.
    pub name: String,
    /// The model's value, mm (absent when the model could not measure it).
    pub model: Option<f64>,
    /// The true value, mm.
    pub truth: f64,
    /// `model − truth`, mm.
    pub error_mm: Option<f64>,
    /// `(model − truth) / |truth|`.
    pub relative_error: Option<f64>,
    /// Allowed |error|, mm.
    pub tolerance_mm: f64,
    /// Whether |error| ≤ tolerance.
    pub within_tolerance: bool,
    /// How the true value was obtained, when not copied from truth.json.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Axis, scale and measurements of a phantom's model against its truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelAccuracy {
    /// The model's scale, px/mm.
    pub px_per_mm: Option<f64>,
    /// The phantom's scale, px/mm.
    pub truth_px_per_mm: f64,
    /// `(model − truth) / truth` of the scale.
    pub px_per_mm_relative_error: Option<f64>,
    /// Angle between the model's and the true axis direction, degrees.
    pub axis_angle_error_deg: Option<f64>,
    /// Largest distance of the true apex and posterior pole from the model's axis line, px.
    pub axis_offset_px: Option<f64>,
    /// Per measurement.
    pub measurements: Vec<MeasurementAccuracy>,
    /// How many measurements are within tolerance.
    pub within_tolerance: usize,
    /// Region Dice per tissue.
    pub region_dice: Vec<RegionDice>,
}

/// Dice of one tissue's model region against the truth (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionDice {
    /// The tissue.
    pub tissue: Tissue,
    /// Dice against the truth half with `s > 0` (left of the posterior-pointing axis in the
    /// image, `y` down) folded onto `r ≥ 0`.
    pub dice_half_a: f64,
    /// Dice against the other truth half.
    pub dice_half_b: f64,
    /// Mean of the two.
    pub dice: f64,
    /// Dice of the two truth halves against each other: how far the specimen itself is from
    /// a solid of revolution (a tilted lens, a dented wall). A model of revolution matching
    /// one half exactly scores `(1 + this) / 2`.
    pub truth_halves_dice: f64,
    /// The required value.
    pub required: f64,
    /// `dice ≥ required`.
    pub passed: bool,
}

/// Grid step of the region Dice, mm.
const DICE_STEP_MM: f64 = 0.01;

/// Region Dice of every tissue of `model` against the truth tissues of `t`.
pub fn region_dice(t: &Truth, model: &Model) -> Vec<RegionDice> {
    let sz = |q: &[f64; 2]| t.meridional_mm(*q);
    let tm = &t.measurements;
    let h = DICE_STEP_MM;
    let rmax = 0.5 * tm.equatorial_diameter + 1.0;
    let (z0, z1) = (-1.0, tm.axial_length + 1.0);
    let (nr, nz) = ((rmax / h).ceil() as usize, ((z1 - z0) / h).ceil() as usize);
    let raster = |polys: &[Vec<Point2>]| -> Vec<bool> {
        let p: Vec<Vec<Point2>> = polys
            .iter()
            .map(|p| {
                p.iter()
                    .map(|q| Point2::new(q.x / h - 0.5, (q.y - z0) / h - 0.5))
                    .collect()
            })
            .collect();
        fill_polygons(nz, nr, &p).into_vec()
    };
    let dice = |a: &[bool], b: &[bool]| {
        let (mut i, mut na, mut nb) = (0usize, 0usize, 0usize);
        for (x, y) in a.iter().zip(b) {
            i += usize::from(*x && *y);
            na += usize::from(*x);
            nb += usize::from(*y);
        }
        2.0 * i as f64 / (na + nb).max(1) as f64
    };
    let truth_half = |names: &[&str], sign: f64| -> Vec<Vec<Point2>> {
        t.tissues
            .iter()
            .filter(|r| names.contains(&r.name.as_str()))
            .flat_map(|r| {
                r.polygons.iter().map(move |p| {
                    p.iter()
                        .map(|q| {
                            let a = sz(q);
                            Point2::new(sign * a.x, a.y)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect()
    };
    let mut out = Vec::new();
    // Each tissue is its own phantom label; the phantom's choroid and retina are also part of
    // the model's sclera (the wall).
    for (tissue, extra, required) in [
        (Tissue::Cornea, None, 0.85),
        (Tissue::Sclera, Some("choroid_retina"), 0.95),
        (Tissue::Iris, None, 0.85),
        (Tissue::CiliaryBody, None, 0.85),
        (Tissue::Lens, None, 0.95),
        (Tissue::Aqueous, None, 0.95),
        (Tissue::Vitreous, None, 0.95),
    ] {
        let names: Vec<&str> = std::iter::once(tissue.name()).chain(extra).collect();
        let names = names.as_slice();
        let Some(m) = model.tissue(tissue.name()) else {
            continue;
        };
        // Model regions are in the model's own (r, z) frame, which is the true frame up to the
        // model's axis and scale errors: that is what the Dice measures.
        let b = raster(std::slice::from_ref(&m.region));
        let (ta, tb) = (
            raster(&truth_half(names, 1.0)),
            raster(&truth_half(names, -1.0)),
        );
        let da = dice(&ta, &b);
        let db = dice(&tb, &b);
        let dm = 0.5 * (da + db);
        out.push(RegionDice {
            tissue,
            dice_half_a: da,
            dice_half_b: db,
            dice: dm,
            truth_halves_dice: dice(&ta, &tb),
            required,
            passed: dm >= required,
        });
    }
    out
}

/// The true values of the model's measurements (wall thicknesses as in the module
/// documentation), with notes where they are not truth.json's values.
pub(crate) fn truth_values(t: &Truth) -> Vec<(&'static str, f64, Option<String>)> {
    let m = &t.measurements;
    let wall = t.wall_thickness();
    let mut v = vec![
        ("axial_length", m.axial_length, None),
        ("equatorial_diameter", m.equatorial_diameter, None),
        (
            "equatorial_circumference",
            std::f64::consts::PI * m.equatorial_diameter,
            Some("π × truth equatorial_diameter".to_string()),
        ),
        (
            "central_corneal_thickness",
            m.central_corneal_thickness,
            None,
        ),
        ("anterior_chamber_depth", m.anterior_chamber_depth, None),
        ("lens_thickness", m.lens_thickness, None),
        ("lens_diameter", m.lens_diameter, None),
        ("vitreous_depth", m.vitreous_depth, None),
        ("pupil_diameter", m.pupil_diameter, None),
        ("cornea_anterior_radius", m.cornea_anterior_radius, None),
        ("cornea_posterior_radius", m.cornea_posterior_radius, None),
        ("lens_anterior_radius", m.lens_anterior_radius, None),
        ("lens_posterior_radius", m.lens_posterior_radius, None),
    ];
    if let Some((eq, post)) = wall {
        v.push((
            "sclera_thickness_equator",
            eq,
            Some(format!(
                "true wall (sclera + lining) thickness from the truth polygons; truth.json's sclera-only value is {:.4}",
                m.sclera_thickness_equator
            )),
        ));
        v.push((
            "sclera_thickness_posterior",
            post,
            Some(format!(
                "true wall (sclera + lining) thickness from the truth polygons; truth.json's sclera-only value is {:.4}",
                m.sclera_thickness_posterior
            )),
        ));
    }
    v
}

/// The true values as report rows.
pub fn truth_rows(t: &Truth) -> Vec<TruthRow> {
    truth_values(t)
        .into_iter()
        .filter(|x| x.1.is_finite())
        .map(|(q, v, _)| TruthRow {
            quantity: q.into(),
            value: v,
        })
        .collect()
}

/// The allowed |error| of measurement `name` with true value `truth` at `px_per_mm` (issue 3
/// §8): 2 % or half a pixel, whichever is larger; 1 % for the axial length and the equatorial
/// diameter and circumference.
pub(crate) fn tolerance_mm(name: &str, truth: f64, px_per_mm: f64) -> f64 {
    let rel = if matches!(
        name,
        "axial_length" | "equatorial_diameter" | "equatorial_circumference"
    ) {
        0.01
    } else {
        0.02
    };
    (rel * truth.abs()).max(0.5 / px_per_mm)
}

/// Compares `model` with the truth of the phantom it was built from.
pub fn model_accuracy(t: &Truth, model: &Model) -> ModelAccuracy {
    let entries = model.measurements.entries();
    let measurements: Vec<MeasurementAccuracy> = truth_values(t)
        .into_iter()
        .filter(|x| x.1.is_finite())
        .map(|(name, truth, note)| {
            let value = entries.iter().find(|e| e.0 == name).and_then(|e| e.1);
            let tol = tolerance_mm(name, truth, t.px_per_mm);
            let err = value.map(|v| v - truth);
            MeasurementAccuracy {
                name: name.into(),
                model: value,
                truth,
                error_mm: err,
                relative_error: err.map(|e| e / truth.abs()),
                tolerance_mm: tol,
                within_tolerance: err.is_some_and(|e| e.abs() <= tol),
                note,
            }
        })
        .collect();
    let (angle, offset) = match &model.frame.axis {
        Some(ax) => {
            let d = Vector2::new(ax.direction[0], ax.direction[1]);
            let td = Vector2::new(t.axis.direction[0], t.axis.direction[1]);
            let angle = d.perp(&td).atan2(d.dot(&td)).abs().to_degrees();
            let p0 = Point2::new(ax.point[0], ax.point[1]);
            let n = Vector2::new(-d.y, d.x);
            let off = |q: [f64; 2]| (Point2::new(q[0], q[1]) - p0).dot(&n).abs();
            (
                Some(angle),
                Some(off(t.anterior_apex_px).max(off(t.posterior_pole_px))),
            )
        }
        None => (None, None),
    };
    let ppm = model.frame.px_per_mm;
    ModelAccuracy {
        px_per_mm: ppm,
        truth_px_per_mm: t.px_per_mm,
        px_per_mm_relative_error: ppm.map(|p| (p - t.px_per_mm) / t.px_per_mm),
        axis_angle_error_deg: angle,
        axis_offset_px: offset,
        within_tolerance: measurements.iter().filter(|m| m.within_tolerance).count(),
        measurements,
        region_dice: region_dice(t, model),
    }
}
