//! The symmetry axis, the corneal apex and the scale: image pixels to the model frame.
//!
//! # Axis (Dai et al. 2010, Eq. 10, plus a robust choice of direction)
//!
//! 1. The contour points of the `[axis] structures` enter a weighted PCA through their
//!    weighted centroid ([`eyeforge_geometry::pca_axis`], Eq. 10). With the default
//!    `equal_structures` weighting each point carries its arc-length weight
//!    ([`eyeforge_geometry::arc_length_weights`]) and every structure is scaled to the same total
//!    weight, so a long or densely sampled contour does not dominate.
//! 2. A globe is nearly round and the lens, iris and ciliary body spread across the axis, so the
//!    anteroposterior axis is not always the major eigenvector. Both principal directions are
//!    tried and the one about which the contours are most mirror-symmetric
//!    ([`eyeforge_geometry::mirror_residual`]) wins; the reflection about the equatorial line maps
//!    the cornea onto the posterior pole, which is never symmetric. Ties fall back to the major
//!    direction.
//! 3. The anterior end is the side of the lens centroid seen from the globe centroid; without a
//!    lens (or when the two centroids project within 1 % of the globe diameter), the end where
//!    `globe_outer` is more curved (the cornea: smaller fitted circle at the axis crossing).
//! 4. With [`crate::AxisSpec::refine_symmetry`] (the default) the axis is then found by its
//!    mirror symmetry, because the PCA direction is ill-conditioned: a globe is nearly round,
//!    so on segmented contours a little noise or a poorly segmented iris/ciliary blob turns the
//!    PCA direction by several degrees (1–23° on eyeforge's segmented phantoms, whatever the
//!    weighting), far outside any local refinement. A **global scan** evaluates the mirror
//!    residual of lines through the arc-length centroid of `globe_outer` (on the axis of any
//!    mirror-symmetric globe) every 2° over 180°, each shifted laterally by 0, ±2 % and ±4 %
//!    of the globe's diameter, plus the PCA line itself (on curves decimated to 400 vertices);
//!    the best line is kept when its residual is smaller than the PCA line's. The cornea and the
//!    lens make the reflection about the equatorial line clearly worse, so the scan does not
//!    confuse the two directions. Then the **local refinement**
//!    ([`eyeforge_geometry::refine_axis_by_symmetry`], within `refine_max_angle_deg` and
//!    `refine_max_shift_px` of the scan's line) polishes it; its result is checked and accepted
//!    only when its residual is smaller and its rotation and shift lie within the bounds, so
//!    the refinement never worsens the residual. The final residual is `asymmetry_mm`. The
//!    residual is an arc-length-weighted mean over all curves of the `[axis] structures`, so
//!    the long, well-segmented globe contours dominate it. With `refine_symmetry = false` the
//!    axis is the paper's PCA alone (steps 1–3).
//!
//! Overrides: `points` fixes the line and its orientation; `angle_deg` fixes the posterior
//! direction (the line passes through the centroid; no scan, the refinement only shifts it);
//! `anterior` fixes only the orientation.
//!
//! # Apex and scale (Dai et al. 2010, Eq. 15–16)
//!
//! The apex is the anterior crossing of the axis with `globe_outer` (the crossing with the
//! smallest axial coordinate), the posterior pole the last one. The equatorial diameter in
//! pixels is `D_px = max s − min s` over `globe_outer` (its extent perpendicular to the axis).
//! The paper divides the slice's "equatorial circumference" in pixels by the circumference of a
//! normal eye: we read the slice's circumference as `π · D_px` (the circumference of the
//! equator of the revolved globe), so `px_per_mm = π D_px / C_mm`; the paper's example
//! 881.4 px / 74.5 mm = 11.83 px/mm corresponds to `D_px` = 280.6 px and a 23.71 mm diameter.

use std::collections::BTreeMap;

use eyeforge_core::{Point2, Structure, StructureName, Vector2};
use eyeforge_geometry::{
    arc_length_weights, mirror_residual, pca_axis, refine_axis_by_symmetry, Axis, GeometryError,
    MirrorProblem, ModelFrame,
};
use serde::{Deserialize, Serialize};

use crate::fit::fit_circle;
use crate::spec::{method_name, AnteriorHint, ModelSpec, ScaleMethod, Weighting};
use crate::ModelError;

/// How the scale was obtained (part of model.json's `frame`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScaleInfo {
    /// The method.
    pub method: ScaleMethod,
    /// The resulting scale, pixels per millimetre.
    pub px_per_mm: f64,
    /// The length measured in the image, px (`π D_px`, the axial length or `D_px`; absent for
    /// a given px_per_mm).
    pub measured_px: Option<f64>,
    /// The reference length it was divided by, mm.
    pub reference_mm: Option<f64>,
}

/// What the frame estimate found, in pixels.
#[derive(Clone, Debug)]
pub(crate) struct FrameEstimate {
    pub frame: ModelFrame,
    pub method: String,
    pub residual_px: f64,
    pub pole_px: Point2,
    pub scale: ScaleInfo,
}

/// The polygons of a structure with at least 3 points.
pub(crate) fn usable(
    contours: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    s: Structure,
) -> Vec<&Vec<Point2>> {
    contours
        .get(s.name())
        .map(|v| v.iter().filter(|p| p.len() >= 3).collect())
        .unwrap_or_default()
}

fn geo(context: &str) -> impl FnOnce(GeometryError) -> ModelError + '_ {
    move |e| ModelError::geometry(context, e)
}

/// Axial coordinates `t` of the crossings of the closed polygon `poly` with the axis line.
pub(crate) fn axis_crossings(axis: &Axis, poly: &[Point2]) -> Vec<f64> {
    let n = poly.len();
    let ts: Vec<(f64, f64)> = poly.iter().map(|p| axis.to_axial(*p)).collect();
    let mut out = Vec::new();
    for i in 0..n {
        let (t0, s0) = ts[i];
        let (t1, s1) = ts[(i + 1) % n];
        if (s0 <= 0.0 && s1 > 0.0) || (s0 > 0.0 && s1 <= 0.0) {
            let f = s0 / (s0 - s1);
            out.push(t0 + f * (t1 - t0));
        }
    }
    out
}

fn centroid_of(polys: &[&Vec<Point2>]) -> Option<Point2> {
    let (mut acc, mut w) = (Vector2::zeros(), 0.0);
    for p in polys {
        for (q, wi) in p.iter().zip(arc_length_weights(p)) {
            acc += q.coords * wi;
            w += wi;
        }
    }
    (w > 0.0).then(|| Point2::from(acc / w))
}

/// Radius of the circle fitted to the points of `poly` within `radius` of `at`.
fn local_radius(poly: &[Point2], at: Point2, radius: f64) -> f64 {
    let near: Vec<Point2> = poly
        .iter()
        .copied()
        .filter(|p| (p - at).norm() <= radius)
        .collect();
    fit_circle(&near).map_or(f64::INFINITY, |(_, r)| r)
}

/// Smallest axial length a scale may give, mm (a mouse eye is about 3 mm).
const MIN_AXIAL_MM: f64 = 0.5;
/// Largest axial length a scale may give, mm (a whale's eye is about 150 mm).
const MAX_AXIAL_MM: f64 = 500.0;

/// Estimates the axis, apex and scale (module documentation).
pub(crate) fn estimate_frame(
    contours: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    spec: &ModelSpec,
    warnings: &mut Vec<String>,
) -> Result<FrameEstimate, ModelError> {
    let a = &spec.axis;
    let outer = usable(contours, Structure::GlobeOuter);
    let outer_main = outer
        .iter()
        .max_by(|p, q| {
            eyeforge_core::signed_area(p)
                .abs()
                .total_cmp(&eyeforge_core::signed_area(q).abs())
        })
        .copied()
        .ok_or_else(|| ModelError::EmptyStructure {
            name: Structure::GlobeOuter.name().into(),
        })?;
    // Curves used for the mirror residual and the refinement.
    let mut curves: Vec<Vec<Point2>> = Vec::new();
    let mut pts = Vec::new();
    let mut wts = Vec::new();
    for s in &a.structures {
        // validate() admitted only known structures.
        let polys = s.known().map(|s| usable(contours, s)).unwrap_or_default();
        let mut w_s: Vec<f64> = Vec::new();
        let start = pts.len();
        for p in &polys {
            curves.push(decimate(p));
            pts.extend(p.iter().copied());
            match a.weighting {
                Weighting::Points => w_s.extend(std::iter::repeat_n(1.0, p.len())),
                _ => w_s.extend(arc_length_weights(p)),
            }
        }
        if a.weighting == Weighting::EqualStructures {
            let tot: f64 = w_s.iter().sum();
            if tot > 0.0 {
                w_s.iter_mut().for_each(|w| *w /= tot);
            }
        }
        debug_assert_eq!(pts.len() - start, w_s.len());
        wts.extend(w_s);
    }
    let (axis, method) = if let Some([p0, p1]) = a.points {
        let (p0, p1) = (Point2::new(p0[0], p0[1]), Point2::new(p1[0], p1[1]));
        (
            Axis::new(p0, p1 - p0).map_err(geo("[axis] points"))?,
            "points".to_string(),
        )
    } else {
        if pts.len() < 3 {
            return Err(ModelError::TooFewPoints {
                structures: a.structures.join(", "),
                needed: 3,
                got: pts.len(),
            });
        }
        let pca = pca_axis(&pts, Some(&wts)).map_err(geo("PCA axis (Dai Eq. 10)"))?;
        let pca_line = if let Some(deg) = a.angle_deg {
            let r = deg.to_radians();
            Axis::new(pca.centroid, Vector2::new(r.cos(), r.sin()))
                .map_err(geo("[axis] angle_deg"))?
        } else {
            let (maj, min) = (pca.major_axis(), pca.minor_axis());
            let (rm, rn) = (
                mirror_residual(&maj, &curves),
                mirror_residual(&min, &curves),
            );
            if rn < rm {
                min
            } else {
                maj
            }
        };
        let (_, diam) = lateral_extent(&pca_line, outer_main);
        let mut method = if a.angle_deg.is_some() {
            "pca centroid, angle_deg"
        } else {
            "pca (Dai Eq. 10)"
        }
        .to_string();
        let mut axis = pca_line;
        if a.refine_symmetry && a.angle_deg.is_none() {
            let pivot = centroid_of(&[outer_main]).unwrap_or(pca.centroid);
            let found = symmetry_scan(
                &[pca_line, pca_line.reanchored(pivot)],
                pivot,
                &curves,
                diam,
            );
            if found.1 < mirror_residual(&axis, &curves) {
                axis = found.0;
                method = "symmetry scan (pca start)".to_string();
            }
        }
        if a.angle_deg.is_none() {
            if let Some(h) = a.anterior {
                let v = match h {
                    AnteriorHint::PlusX => Vector2::new(1.0, 0.0),
                    AnteriorHint::MinusX => Vector2::new(-1.0, 0.0),
                    AnteriorHint::PlusY => Vector2::new(0.0, 1.0),
                    AnteriorHint::MinusY => Vector2::new(0.0, -1.0),
                };
                if axis.direction.dot(&v) > 0.0 {
                    axis = axis.flipped();
                }
            } else {
                axis = orient_posterior(&axis, contours, outer_main, warnings);
            }
        }
        if a.refine_symmetry {
            let shift = a.refine_max_shift_px.unwrap_or(0.02 * diam);
            let ang = if a.angle_deg.is_some() {
                0.0
            } else {
                a.refine_max_angle_deg
            };
            if let Some(refined) = refine_checked(&axis, &curves, ang, shift) {
                axis = refined;
                method.push_str(" + symmetry refinement");
            }
        }
        (axis, method)
    };
    let residual_px = mirror_residual(&axis, &curves);
    let ts = axis_crossings(&axis, outer_main);
    if ts.len() < 2 {
        return Err(ModelError::BadProfile {
            name: Structure::GlobeOuter.name().into(),
            message:
                "does not cross the symmetry axis twice; check the contour or give [axis] points"
                    .into(),
        });
    }
    let t0 = ts.iter().copied().fold(f64::INFINITY, f64::min);
    let t1 = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let apex = axis.from_axial(t0, 0.0);
    let pole_px = axis.from_axial(t1, 0.0);
    let d_px = equatorial_diameter(&axis, outer_main);
    let s = &spec.scale;
    let (measured, reference) = match s.method {
        ScaleMethod::Circumference => (Some(std::f64::consts::PI * d_px), Some(s.circumference_mm)),
        ScaleMethod::AxialLength => (Some(t1 - t0), s.axial_length_mm),
        ScaleMethod::VerticalDiameter => (Some(d_px), s.diameter_mm),
        ScaleMethod::PxPerMm => (None, None),
    };
    let px_per_mm = match (measured, reference) {
        (Some(m), Some(r)) => ModelFrame::scale_from_length(m, r),
        _ => s.px_per_mm.unwrap_or(f64::NAN),
    };
    if !(px_per_mm.is_finite() && px_per_mm > 0.0) {
        return Err(ModelError::BadSpec {
            field: "[scale]".into(),
            message: format!(
                "method \"{}\" gave no valid scale ({px_per_mm}); check the reference length",
                method_name(s.method)
            ),
        });
    }
    // A scale that makes the globe far larger or smaller than any eye is a wrong reference
    // length (every later stage samples the profiles in millimetres, so a globe a kilometre
    // across would not fit in memory).
    let axial_mm = (t1 - t0) / px_per_mm;
    if !(MIN_AXIAL_MM..=MAX_AXIAL_MM).contains(&axial_mm) {
        return Err(ModelError::BadSpec {
            field: "[scale]".into(),
            message: format!(
                "method \"{}\" gives {px_per_mm:.4e} px/mm, an axial length of {axial_mm:.4e} mm, outside [{MIN_AXIAL_MM}, {MAX_AXIAL_MM}] mm; check the reference length",
                method_name(s.method)
            ),
        });
    }
    let frame = ModelFrame::new(&axis, apex, px_per_mm).map_err(geo("model frame"))?;
    Ok(FrameEstimate {
        frame,
        method,
        residual_px,
        pole_px,
        scale: ScaleInfo {
            method: s.method,
            px_per_mm,
            measured_px: measured,
            reference_mm: reference,
        },
    })
}

/// The closed polygon with vertices at least `max(0.5 px, perimeter / 2000)` apart (greedy), so
/// that the mirror residual and its refinement cost O(2000) per contour however densely a
/// contour is sampled; the residual is measured to segments, so this changes it by well under
/// a pixel.
fn decimate(poly: &[Point2]) -> Vec<Point2> {
    decimate_to(poly, 2000)
}

/// [`decimate`] to at most about `m` vertices (spacing `max(0.5 px, perimeter / m)`).
fn decimate_to(poly: &[Point2], m: usize) -> Vec<Point2> {
    let n = poly.len();
    let per: f64 = (0..n).map(|i| (poly[(i + 1) % n] - poly[i]).norm()).sum();
    let step = (per / m as f64).max(0.5);
    let mut out = vec![poly[0]];
    for p in &poly[1..] {
        if (p - out.last().unwrap()).norm() >= step {
            out.push(*p);
        }
    }
    out
}

/// Directions of the symmetry scan, degrees apart (module documentation, step 4).
const SCAN_STEP_DEG: f64 = 2.0;
/// Lateral shifts of the symmetry scan, fractions of the globe's diameter.
const SCAN_SHIFTS: [f64; 5] = [-0.04, -0.02, 0.0, 0.02, 0.04];

/// The global symmetry scan (module documentation, step 4): the line of smallest mirror
/// residual among `starts` and the lines through `pivot` every [`SCAN_STEP_DEG`] over 180°,
/// each shifted laterally by [`SCAN_SHIFTS`] × `diam`. The residuals are those of coarser
/// curves (at most 400 vertices each), so the scan costs about 450 coarse residuals; the
/// returned residual is that of `curves`.
fn symmetry_scan(starts: &[Axis], pivot: Point2, curves: &[Vec<Point2>], diam: f64) -> (Axis, f64) {
    let coarse: Vec<Vec<Point2>> = curves.iter().map(|c| decimate_to(c, 400)).collect();
    let mut cands: Vec<Axis> = starts.to_vec();
    let n = (180.0 / SCAN_STEP_DEG).round() as usize;
    for k in 0..n {
        let th = (k as f64 * SCAN_STEP_DEG).to_radians();
        let d = Vector2::new(th.cos(), th.sin());
        for f in SCAN_SHIFTS {
            let nrm = Vector2::new(-d.y, d.x);
            cands.push(Axis {
                point: pivot + nrm * (f * diam),
                direction: d,
            });
        }
    }
    // The first of the smallest finite residuals; a candidate whose partial sum already
    // exceeds the best so far is dropped early (the same choice as evaluating every one).
    let mut best: Option<(Axis, f64)> = None;
    if let Some(problem) = MirrorProblem::new(&coarse) {
        for c in &cands {
            let bound = best.map_or(f64::INFINITY, |b| b.1);
            if let Some(r) = problem.residual_below(c, bound) {
                if r.is_finite() && best.is_none_or(|b| r < b.1) {
                    best = Some((*c, r));
                }
            }
        }
    }
    let best = best.map_or(starts[0], |b| b.0);
    (best, mirror_residual(&best, curves))
}

/// [`refine_axis_by_symmetry`] with its result checked: the refined axis is returned only when
/// its mirror residual (recomputed) is smaller than the input's and its rotation and lateral
/// shift stay within the bounds; otherwise `None` (the input is kept).
fn refine_checked(
    axis: &Axis,
    curves: &[Vec<Point2>],
    max_angle_deg: f64,
    max_shift: f64,
) -> Option<Axis> {
    let (refined, _) = refine_axis_by_symmetry(axis, curves, max_angle_deg, max_shift);
    let (r0, r1) = (
        mirror_residual(axis, curves),
        mirror_residual(&refined, curves),
    );
    let rot = axis
        .direction
        .perp(&refined.direction)
        .atan2(axis.direction.dot(&refined.direction))
        .abs()
        .to_degrees();
    let shift = (refined.point - axis.point).dot(&axis.normal()).abs();
    let ok = r1 < r0
        && rot <= max_angle_deg.abs() + 1e-9
        && shift <= max_shift.abs() * (1.0 + 1e-9) + 1e-9;
    ok.then_some(refined)
}

/// The equatorial diameter of the outer globe contour, pixels: the sum of the two sides'
/// equator radii ([`eyeforge_core::fit::equator`], robust to tissue stuck to the wall), or the
/// plain lateral extent when a side has too few points for the fit.
pub(crate) fn equatorial_diameter(axis: &Axis, poly: &[Point2]) -> f64 {
    let side = |sign: f64| -> Option<f64> {
        let half: Vec<Point2> = poly
            .iter()
            .map(|p| {
                let (t, s) = axis.to_axial(*p);
                Point2::new(sign * s, t)
            })
            .filter(|p| p.x > 0.0)
            .collect();
        eyeforge_core::fit::equator(&half).map(|e| e.0)
    };
    match (side(1.0), side(-1.0)) {
        (Some(a), Some(b)) => a + b,
        _ => lateral_extent(axis, poly).1,
    }
}

/// `(min s, max s − min s)` of the polygon about the axis.
pub(crate) fn lateral_extent(axis: &Axis, poly: &[Point2]) -> (f64, f64) {
    let (lo, hi) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let s = axis.to_axial(*p).1;
            (lo.min(s), hi.max(s))
        });
    (lo, hi - lo)
}

/// Orients `axis` posterior (module documentation, step 3).
fn orient_posterior(
    axis: &Axis,
    contours: &BTreeMap<StructureName, Vec<Vec<Point2>>>,
    outer: &[Point2],
    warnings: &mut Vec<String>,
) -> Axis {
    let (_, d) = lateral_extent(axis, outer);
    let globe = centroid_of(&[&outer.to_vec()]);
    let lens = centroid_of(&usable(contours, Structure::Lens));
    if let (Some(g), Some(l)) = (globe, lens) {
        let proj = (l - g).dot(&axis.direction);
        if proj.abs() > 0.01 * d {
            return if proj > 0.0 { axis.flipped() } else { *axis };
        }
    }
    let ts = axis_crossings(axis, outer);
    if ts.len() >= 2 {
        let t0 = ts.iter().copied().fold(f64::INFINITY, f64::min);
        let t1 = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let r0 = local_radius(outer, axis.from_axial(t0, 0.0), 0.25 * d);
        let r1 = local_radius(outer, axis.from_axial(t1, 0.0), 0.25 * d);
        warnings.push(format!(
            "anterior end chosen by curvature of globe_outer (radii {r0:.1} and {r1:.1} px): no lens to orient the axis"
        ));
        if r1 < r0 {
            return axis.flipped();
        }
    }
    *axis
}
