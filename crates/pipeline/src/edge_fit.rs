//! How well the slice image itself fixes the model's radius measurements: a step-edge fit
//! started *at the true boundary* (`eyeforge bench model`, second table).
//!
//! The radius measurements of issue 3 §8 are tight for what a 20 px/mm image carries. A
//! best-fit sphere over the central 3 mm of a surface of radius `R` sees a sag of
//! `1.5² / 2R` mm, about 3.5 px for the posterior cornea (`R ≈ 6.5 mm`); a 2 % radius error is a
//! 2 % error of that sag, 0.07 px. To tell what the image allows, independently of the level
//! set, this module fits an ideal blurred step to the image across every vertex of the truth
//! polygon of the surface and measures the edge points it finds with the model's own fit:
//!
//! 1. At each truth vertex, the image (RGB, bilinear) is sampled along the polygon normal,
//!    `s ∈ [−3, 3]` px in 0.25 px steps, and each colour is projected onto the difference of
//!    the mean colours beyond ±1.5 px (the linear discriminant of the two sides).
//! 2. The Gaussian-blurred step `a + b Φ((s − s₀)/w)` is fitted by Levenberg–Marquardt to
//!    the projected profile ([`eyeforge_contour::fit_step`]), starting from `s₀ = 0`: the fit
//!    is *told* where the edge is, to within the blur. Vertices whose fit does not converge,
//!    or whose `s₀` leaves ±2 px, are dropped.
//! 3. The edge points `vertex + s₀ n`, in the true frame (true apex, axis and scale), give the
//!    radius by [`eyeforge_core::fit::axial_sphere_radius`] over the model's zones
//!    ([`eyeforge_core::fit::radius_zone`]), both halves together.
//!
//! The scatter of `s₀` about the truth (its standard deviation over the vertices, px) is the
//! image's own edge noise (texture inside the tissue, pixel noise, JPEG), which no edge
//! estimator removes by itself. This is a reference, not a bound: a detector with a prior on
//! the texture could do better, and a level set without the truth's starting point does worse.
//! Only the radii are scored so: a radius does not see a constant offset of the edge, while a
//! thickness does, and a single ideal step is biased wherever a tissue's edge is layered (the
//! cryosection cornea's pale epithelium, the lining at the posterior pole).

use eyeforge_core::fit::{axial_sphere_radius, radius_zone};
use eyeforge_core::{Point2, Structure};
use eyeforge_phantom::Phantom;

use crate::model_accuracy::{tolerance_mm, truth_values};

/// One measurement from the step fit at the true boundary.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EdgeFitMeasurement {
    /// Measurement name, as in [`eyeforge_model::Measurements`].
    pub name: &'static str,
    /// The value measured on the fitted edge points, mm; `None` when a fit failed.
    pub value: Option<f64>,
    /// The true value, mm (as in `model_accuracy`).
    pub truth: f64,
    /// Allowed |error|, mm (as in `model_accuracy`).
    pub tolerance_mm: f64,
    /// Standard deviation of the fitted edge offsets `s₀` about the true boundary over the
    /// vertices used, px.
    pub scatter_px: f64,
}

impl EdgeFitMeasurement {
    /// Whether |value − truth| ≤ tolerance.
    pub fn within_tolerance(&self) -> bool {
        self.value
            .is_some_and(|v| (v - self.truth).abs() <= self.tolerance_mm)
    }
}

/// Which part of a truth structure's outline a measurement reads.
#[derive(Clone, Copy)]
enum End {
    /// The crossing of the axis nearest the cornea.
    Front,
    /// The crossing farthest from it.
    Back,
}

/// Edge points found on one surface, (r, z) mm in the true frame, with the scatter (px).
struct Surface {
    points: Vec<Point2>,
    scatter_px: f64,
}

/// The four radius measurements of `ph` from the step fit at its true boundaries (module
/// documentation): `cornea_anterior_radius`, `cornea_posterior_radius`,
/// `lens_anterior_radius` and `lens_posterior_radius`.
pub fn edge_fit_measurements(ph: &Phantom) -> Vec<EdgeFitMeasurement> {
    let t = &ph.truth;
    let truth = truth_values(t);
    let pupil = t.measurements.pupil_diameter;
    let zone = radius_zone(false, None);
    let lens_zone = radius_zone(true, Some(0.5 * pupil));
    let surf = |s: Structure, end: End, zone: f64| surface(ph, s, end, zone);
    let outer_front = surf(Structure::GlobeOuter, End::Front, zone);
    let inner_front = surf(Structure::GlobeInner, End::Front, zone);
    let lens_front = surf(Structure::Lens, End::Front, lens_zone);
    let lens_back = surf(Structure::Lens, End::Back, zone);
    [
        ("cornea_anterior_radius", outer_front),
        ("cornea_posterior_radius", inner_front),
        ("lens_anterior_radius", lens_front),
        ("lens_posterior_radius", lens_back),
    ]
    .into_iter()
    .filter_map(|(name, surface)| {
        let tv = truth.iter().find(|x| x.0 == name)?.1;
        tv.is_finite().then(|| EdgeFitMeasurement {
            name,
            value: surface
                .as_ref()
                .and_then(|s| axial_sphere_radius(&s.points)),
            truth: tv,
            tolerance_mm: tolerance_mm(name, tv, t.px_per_mm),
            scatter_px: surface.as_ref().map_or(f64::NAN, |s| s.scatter_px),
        })
    })
    .collect()
}

/// The edge points of the part `end` of structure `name`'s outline within `|r| ≤ zone` mm.
fn surface(ph: &Phantom, s: Structure, end: End, zone: f64) -> Option<Surface> {
    let t = &ph.truth;
    let poly = t
        .structures
        .iter()
        .find(|r| r.name == s.name())?
        .polygons
        .iter()
        .max_by_key(|p| p.len())?;
    let n = poly.len();
    if n < 8 {
        return None;
    }
    let rz: Vec<Point2> = poly.iter().map(|&q| t.meridional_mm(q)).collect();
    let central = |p: &Point2| p.x.abs() <= zone;
    // The crossing: the extreme z among the central vertices; the surface is the central
    // vertices within 1.5 mm of it (the deepest sag read here, the globe's over 3 mm, is 0.4 mm).
    let zs = rz.iter().filter(|p| central(p)).map(|p| p.y);
    let z_end = match end {
        End::Front => zs.fold(f64::INFINITY, f64::min),
        End::Back => zs.fold(f64::NEG_INFINITY, f64::max),
    };
    if !z_end.is_finite() {
        return None;
    }
    let mut points = Vec::new();
    let mut offsets = Vec::new();
    for i in 0..n {
        let p = rz[i];
        if !central(&p) || (p.y - z_end).abs() > 1.5 {
            continue;
        }
        let (a, b) = (poly[(i + n - 1) % n], poly[(i + 1) % n]);
        let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
        let len = tx.hypot(ty);
        if len == 0.0 {
            continue;
        }
        let normal = [-ty / len, tx / len];
        if let Some(s0) = step_offset(ph, poly[i], normal) {
            offsets.push(s0);
            points
                .push(t.meridional_mm([poly[i][0] + s0 * normal[0], poly[i][1] + s0 * normal[1]]));
        }
    }
    if offsets.len() < 8 {
        return None;
    }
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    let var = offsets.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / offsets.len() as f64;
    Some(Surface {
        points,
        scatter_px: var.sqrt(),
    })
}

/// Half-width of the profile sampled across a vertex, px.
const HALF_WIDTH_PX: f64 = 3.0;
/// Step of the samples along the normal, px.
const STEP_PX: f64 = 0.25;

/// The offset `s₀` (px, along `normal`) of the step edge across `p`, by the fit of steps 1–2
/// of the module documentation; `None` off the image, for a flat profile, or when the fit
/// fails or leaves ±2 px.
fn step_offset(ph: &Phantom, p: [f64; 2], normal: [f64; 2]) -> Option<f64> {
    let m = (2.0 * HALF_WIDTH_PX / STEP_PX).round() as usize;
    let s: Vec<f64> = (0..=m)
        .map(|k| -HALF_WIDTH_PX + k as f64 * STEP_PX)
        .collect();
    let mut rgb = Vec::with_capacity(s.len());
    for &si in &s {
        rgb.push(bilinear(ph, p[0] + si * normal[0], p[1] + si * normal[1])?);
    }
    let side = |keep: &dyn Fn(f64) -> bool| {
        let (mut c, mut k) = ([0.0; 3], 0.0);
        for (si, v) in s.iter().zip(&rgb) {
            if keep(*si) {
                for j in 0..3 {
                    c[j] += v[j];
                }
                k += 1.0;
            }
        }
        c.map(|x| x / k)
    };
    let lo = side(&|x| x <= -1.5);
    let hi = side(&|x| x >= 1.5);
    let d = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if dd < 1.0 {
        return None; // under one grey level of contrast
    }
    let x: Vec<f64> = rgb
        .iter()
        .map(|v| ((v[0] - lo[0]) * d[0] + (v[1] - lo[1]) * d[1] + (v[2] - lo[2]) * d[2]) / dd)
        .collect();
    let (s0, _) = eyeforge_contour::fit_step(&s, &x)?;
    (s0.abs() <= 2.0).then_some(s0)
}

/// Bilinear RGB of the phantom image at pixel coordinates `(x, y)` (pixel centres at
/// integers); `None` outside.
fn bilinear(ph: &Phantom, x: f64, y: f64) -> Option<[f64; 3]> {
    let (w, h) = (ph.width as usize, ph.height as usize);
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let (i, j) = (
        (x.floor() as usize).min(w - 2),
        (y.floor() as usize).min(h - 2),
    );
    let (fx, fy) = (x - i as f64, y - j as f64);
    let at = |i: usize, j: usize, c: usize| f64::from(ph.rgb[3 * (j * w + i) + c]);
    Some(std::array::from_fn(|c| {
        (1.0 - fy) * ((1.0 - fx) * at(i, j, c) + fx * at(i + 1, j, c))
            + fy * ((1.0 - fx) * at(i, j + 1, c) + fx * at(i + 1, j + 1, c))
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seed 4 of the histology style, without damage.
    fn histology_phantom() -> Phantom {
        eyeforge_phantom::generate(&eyeforge_phantom::PhantomParams {
            seed: 4,
            style: eyeforge_phantom::Style::Histology,
            ..Default::default()
        })
        .unwrap()
    }

    /// On a histology phantom (the clean style), every radius comes out within 5 % of the
    /// truth and the edge scatter under 0.2 px: the fit does find the image's edges, at the true
    /// boundary. (Within the 2 % tolerance it is not always: the point of the table.)
    #[test]
    fn edge_fit_on_a_histology_phantom() {
        let ph = histology_phantom();
        let rows = edge_fit_measurements(&ph);
        assert_eq!(rows.len(), 4);
        for r in &rows {
            let v = r.value.unwrap_or(f64::NAN);
            assert!(
                (v - r.truth).abs() < 0.05 * r.truth.abs(),
                "{}: {v} vs {}",
                r.name,
                r.truth
            );
            assert!(
                r.scatter_px < 0.2,
                "{}: scatter {} px",
                r.name,
                r.scatter_px
            );
        }
    }

    /// The fit finds the edge from a wrong start: with every vertex of the corneal outlines
    /// moved 0.8 px off the true boundary along its normal, alternately out and in, the edge
    /// offsets it reports undo the zigzag (scatter about 0.8 px) and the radii stay within 5 %.
    /// (An estimator that returned the starting point would report no scatter and a jagged
    /// surface.)
    #[test]
    fn the_step_fit_undoes_a_displaced_start() {
        let mut ph = histology_phantom();
        for r in ph.truth.structures.iter_mut() {
            if !matches!(r.name.as_str(), "globe_outer" | "globe_inner") {
                continue;
            }
            for poly in r.polygons.iter_mut() {
                let n = poly.len();
                let orig = poly.clone();
                for i in 0..n {
                    let (a, b) = (orig[(i + n - 1) % n], orig[(i + 1) % n]);
                    let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
                    let len = tx.hypot(ty);
                    let k = if i % 2 == 0 { 0.8 } else { -0.8 };
                    poly[i] = [orig[i][0] - k * ty / len, orig[i][1] + k * tx / len];
                }
            }
        }
        let rows = edge_fit_measurements(&ph);
        for name in ["cornea_anterior_radius", "cornea_posterior_radius"] {
            let r = rows.iter().find(|r| r.name == name).unwrap();
            let v = r.value.unwrap_or(f64::NAN);
            assert!(
                (v - r.truth).abs() < 0.05 * r.truth.abs(),
                "{name}: {v} vs {}",
                r.truth
            );
            assert!(
                (0.6..1.0).contains(&r.scatter_px),
                "{name}: scatter {} px",
                r.scatter_px
            );
        }
    }
}
