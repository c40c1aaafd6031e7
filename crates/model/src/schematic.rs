//! Schematic eyes as complete models, and schematic tissues for image models.
//!
//! The optical surfaces (radius `R`, conic constant `Q`, sag
//! `z = c r² / (1 + √(1 − (1+Q) c² r²))`, `c = 1/R`) and axial thicknesses are those of the
//! table in shared/reference/eye-anatomy.md (Gullstrand–Le Grand, Navarro 1985 /
//! Escudero-Sanz 1999, Liou–Brennan 1997, Atchison 2006, Arizona at A = 0). The schematic eyes
//! describe only the optical zone, so the rest of each tissue follows the anatomical
//! dimensions of the same reference:
//!
//! * **Cornea**: the anterior conic out to the limbus at `r = 5.85` (corneal diameter 11.7,
//!   Rüfer et al. 2005); the posterior conic from `z = CCT` out to the corneoscleral segment,
//!   which leaves the outer limbus along the anterior surface's inward normal.
//! * **Wall** (sclera plus choroid/retina lining, as in image models): the outer surface is an
//!   ellipse of revolution through the outer limbus and the posterior pole, with equatorial
//!   diameter 24.2 (Bekerman et al. 2014); the wall thickness along the outer normal is a
//!   quadratic in the ellipse parameter's cosine through 0.50 at the limbus, 0.42 + 0.3 at the
//!   equator and 0.94 + 0.3 at the posterior pole (sclera: Vurgese et al. 2012; lining 0.3), and
//!   the inner surface is blended into the inner limbus over 1.5 mm. The inner posterior pole
//!   is at the schematic eye's axial length (`CCT + ACD + LT + VD`, the apex-to-retina
//!   length the table calls "axial length"), so the model's `axial_length` (to the outer
//!   sclera) is that plus 1.24 mm. The schematic retina radius is not imposed (the inner wall
//!   is the offset ellipse; its apex radius is ≈ 11 mm).
//! * **Lens**: both conics exact within `r ≤ 0.35 · d/2` (the optical zone, which contains
//!   the central 3 mm of the radius measurements), blended (quintic smoothstep in `z` at equal
//!   `r`) into two half-ellipses that meet at a rounded equator of diameter `d = 9.5`
//!   (Rosen et al. 2006), on the plane at 41 % of the thickness (anterior/posterior ratio
//!   0.7). This is the construction of the eyeforge phantom.
//! * **Ciliary body**: along the inner wall from the scleral spur (0.6 mm behind the inner
//!   limbus) over 5.5 mm (Duane's 4.6–6.3), up to 1.0 thick at 17 % of its length (the
//!   processes, whose tip bounds the aqueous), tapering to 0.05 mm at its posterior end.
//! * **Iris**: 0.5 thick (0.35 at root and margin), from the middle of the ciliary body's
//!   anterior face to a pupil of 3.5 (Sanchis-Gimeno 2012: 3.0–4.7), bowed 0.12 anteriorly,
//!   its margin 0.05 in front of the lens.
//!
//! The section then goes through the same region assembly as an image model
//! ([`crate::region`]), with the profiles' exact axis crossings as junctions, so the axial
//! measurements reproduce the published thicknesses to rounding.
//!
//! We do not depend on `eyeforge-phantom` for this: its section builder is private and
//! renders whole photographs; the few formulas shared with it are repeated here.

use std::f64::consts::FRAC_PI_2;

use eyeforge_core::{Point2, Vector2};

pub use crate::eyes::{SchematicEye, SchematicParams};
use crate::model::{make_tissue, measure, Frame, Model, CONVENTION};
use crate::region::{assemble, AssembledSection, LimbusChoice, RegionOptions, Section};
use crate::spec::HalfChoice;
use crate::ModelError;

/// Anatomical constants of the schematic wall, iris and ciliary body (module doc).
const LIMBUS_R: f64 = 5.85;
const GLOBE_DIAMETER: f64 = 24.2;
const SCLERA_LIMBUS: f64 = 0.50;
const SCLERA_EQUATOR: f64 = 0.42;
const SCLERA_POSTERIOR: f64 = 0.94;
const LINING: f64 = 0.30;
const LENS_DIAMETER: f64 = 9.5;
const IRIS_THICKNESS: f64 = 0.5;
const PUPIL: f64 = 3.5;
const CILIARY_LENGTH: f64 = 5.5;
const CILIARY_THICKNESS: f64 = 1.0;

/// Posterior wall thickness of a schematic model (sclera + lining at the pole).
pub const SCHEMATIC_POSTERIOR_WALL: f64 = SCLERA_POSTERIOR + LINING;

/// Conic sag `z = c r² / (1 + √(1 − (1+Q) c² r²))`, `c = 1/R` (eye-anatomy.md); NaN beyond
/// the conic's extent.
pub fn conic_sag(r: f64, radius: f64, q: f64) -> f64 {
    eyeforge_core::optics::conic_sag(r, radius, q).unwrap_or(f64::NAN)
}

fn conic_slope(r: f64, radius: f64, q: f64) -> f64 {
    let c = 1.0 / radius;
    c * r / (1.0 - (1.0 + q) * c * c * r * r).sqrt()
}

use eyeforge_core::optics::smoother;

fn sample(f: &dyn Fn(f64) -> Point2, a: f64, b: f64, step: f64) -> Vec<Point2> {
    // Adaptive enough: uniform in the parameter with a chord bound estimated on a pilot pass.
    let pilot = 64;
    let mut len = 0.0;
    for k in 0..pilot {
        let t0 = a + (b - a) * k as f64 / pilot as f64;
        let t1 = a + (b - a) * (k + 1) as f64 / pilot as f64;
        len += (f(t1) - f(t0)).norm();
    }
    let n = ((len / step).ceil() as usize).max(4) * 2;
    (0..=n)
        .map(|k| f(a + (b - a) * k as f64 / n as f64))
        .collect()
}

fn push_all(v: &mut Vec<Point2>, w: impl IntoIterator<Item = Point2>) {
    for p in w {
        if v.last() != Some(&p) {
            v.push(p);
        }
    }
}

/// The half profiles of a schematic eye (mm), with the outer axial length `al` (apex to the
/// outer posterior sclera).
pub(crate) fn section(eye: SchematicEye, al: Option<f64>) -> Result<Section, ModelError> {
    let p = eye.params();
    let inner_pole = match al {
        Some(a) => a - SCHEMATIC_POSTERIOR_WALL,
        None => p.axial_length_to_retina(),
    };
    let anterior = p.cct + p.acd + p.lt;
    if !(inner_pole - anterior >= 8.0 && inner_pole.is_finite() && inner_pole <= 40.0) {
        let (lo, hi) = (
            anterior + 8.0 + SCHEMATIC_POSTERIOR_WALL,
            40.0 + SCHEMATIC_POSTERIOR_WALL,
        );
        let given = al.unwrap_or(inner_pole);
        let why = if inner_pole - anterior < 8.0 {
            format!(
                "leaves a vitreous depth of {:.2} mm for {}, under the 8 mm the model needs behind the lens",
                inner_pole - anterior,
                eye.name()
            )
        } else {
            format!(
                "is longer than any eye the {} model is scaled to",
                eye.name()
            )
        };
        return Err(ModelError::BadSpec {
            field: "axial_length".into(),
            message: format!("{given} mm {why}; give {lo:.2}–{hi:.2} mm"),
        });
    }
    let al = inner_pole + SCHEMATIC_POSTERIOR_WALL;
    let h = 0.01;
    let (ra, qa) = p.cornea_ant;
    let (rp, qp) = p.cornea_post;
    // --- cornea ---------------------------------------------------------------------------
    let rl = LIMBUS_R;
    let lo = Point2::new(rl, conic_sag(rl, ra, qa));
    let slope = conic_slope(rl, ra, qa);
    let n_in = Vector2::new(-slope, 1.0).normalize();
    let post = |r: f64| p.cct + conic_sag(r, rp, qp);
    // Inner limbus: where the normal line from lo meets the posterior conic (bisection on u).
    let g = |u: f64| {
        let q = lo + n_in * u;
        q.y - post(q.x)
    };
    let (mut u0, mut u1) = (0.0, 3.0);
    if !(g(u0) < 0.0 && g(u1) > 0.0) {
        return Err(ModelError::Impossible(format!(
            "{}: the posterior cornea does not meet the limbus",
            eye.name()
        )));
    }
    for _ in 0..100 {
        let m = 0.5 * (u0 + u1);
        if g(m) < 0.0 {
            u0 = m;
        } else {
            u1 = m;
        }
    }
    let pci = lo + n_in * (0.5 * (u0 + u1));
    let cor_ant = sample(&|r| Point2::new(r, conic_sag(r, ra, qa)), 0.0, rl, h);
    let mut cor_post = sample(&|r| Point2::new(r, post(r)), 0.0, pci.x, h);
    *cor_post.last_mut().unwrap() = pci;
    // --- wall -------------------------------------------------------------------------------
    let ar = 0.5 * GLOBE_DIAMETER;
    let k = (1.0 - (rl / ar).powi(2)).sqrt();
    let az = (al - lo.y) / (1.0 + k);
    let zc = al - az;
    let tl = (-k).acos();
    let outer = move |t: f64| Point2::new(ar * t.sin(), zc + az * t.cos());
    let nout = move |t: f64| Vector2::new(t.sin() / ar, t.cos() / az).normalize();
    let (te, tp, tlim) = (
        SCLERA_EQUATOR + LINING,
        SCLERA_POSTERIOR + LINING,
        SCLERA_LIMBUS,
    );
    let qb = ((tlim - te) + k * (tp - te)) / (k * k + k);
    let qa_ = tp - te - qb;
    let th = move |t: f64| {
        let u = t.cos();
        te + qa_ * u + qb * u * u
    };
    let inner0 = move |t: f64| outer(t) - nout(t) * th(t);
    let dlim = pci - inner0(tl);
    let dt = 1.5 / ar;
    let inner = move |t: f64| inner0(t) + dlim * (1.0 - smoother((tl - t) / dt));
    let mut o = cor_ant.clone();
    let mut so = sample(&|u| outer(tl - u), 0.0, tl, h);
    so[0] = lo;
    *so.last_mut().unwrap() = Point2::new(0.0, al);
    push_all(&mut o, so);
    let mut i_prof = cor_post.clone();
    // inner wall from the limbus to the pole, as a function of arc length σ
    let nf = 20000;
    let mut tab: Vec<(f64, Point2)> = Vec::with_capacity(nf + 1);
    let mut sig = 0.0;
    let mut prev = inner(tl);
    for i in 0..=nf {
        let t = tl * (1.0 - i as f64 / nf as f64);
        let q = inner(t);
        sig += (q - prev).norm();
        prev = q;
        tab.push((sig, q));
    }
    let at = |s: f64| -> Point2 {
        let j = tab.partition_point(|x| x.0 < s).clamp(1, tab.len() - 1);
        let (s0, p0) = tab[j - 1];
        let (s1, p1) = tab[j];
        let f = if s1 > s0 {
            ((s - s0) / (s1 - s0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p0 + (p1 - p0) * f
    };
    let nrm = |s: f64| {
        let e = 1e-4;
        let t = (at(s + e) - at(s - e)).normalize();
        Vector2::new(-t.y, t.x)
    };
    let sig_total = tab.last().unwrap().0;
    let mut si = sample(&at, 0.0, sig_total, h);
    si[0] = pci;
    *si.last_mut().unwrap() = Point2::new(0.0, inner_pole);
    push_all(&mut i_prof, si);
    // --- lens --------------------------------------------------------------------------------
    let za = p.cct + p.acd;
    let zp = za + p.lt;
    let req = 0.5 * LENS_DIAMETER;
    let (lra, lqa) = p.lens_ant;
    let (lrp, lqp) = p.lens_post;
    let la = move |r: f64| za + conic_sag(r, lra, lqa);
    let lp = move |r: f64| zp + conic_sag(r, lrp, lqp);
    if !(la(req).is_finite() && lp(req).is_finite()) {
        return Err(ModelError::Impossible(format!(
            "{}: lens conics undefined at the equator",
            eye.name()
        )));
    }
    let blend = eyeforge_core::optics::LensBlend {
        za,
        thickness: p.lt,
        req,
        anterior: p.lens_ant,
        posterior: p.lens_post,
    };
    let cz = blend.equator_z();
    let ant_t = move |t: f64| {
        let (r, z) = blend.anterior_at(t);
        Point2::new(r, z)
    };
    let post_t = move |t: f64| {
        let (r, z) = blend.posterior_at(t);
        Point2::new(r, z)
    };
    let mut lens = sample(&ant_t, 0.0, FRAC_PI_2, 0.5 * h);
    let mut lpost = sample(&|u| post_t(FRAC_PI_2 - u), 0.0, FRAC_PI_2, 0.5 * h);
    lens[0] = Point2::new(0.0, za);
    *lens.last_mut().unwrap() = Point2::new(req, cz);
    lpost[0] = Point2::new(req, cz);
    *lpost.last_mut().unwrap() = Point2::new(0.0, zp);
    push_all(&mut lens, lpost);
    // --- ciliary body ---------------------------------------------------------------------
    let (lcb, hmax) = (CILIARY_LENGTH, CILIARY_THICKNESS);
    let sig_s = 0.6;
    let spk = 0.17 * lcb;
    let w = 0.33 * (lcb - spk);
    let hcb = move |sp: f64| -> f64 {
        if sp <= spk {
            hmax * (1.0 - 0.3 * ((spk - sp) / spk).powi(2))
        } else {
            let hmin = 0.05;
            hmin + (hmax - hmin)
                * (-((sp - spk) / w).powi(2)).exp()
                * (1.0 - smoother((sp - (lcb - 1.0)) / 1.0))
        }
    };
    let cbp = |sp: f64| at(sig_s + sp) + nrm(sig_s + sp) * hcb(sp);
    let mut cil: Vec<Point2> = sample(&|sp| at(sig_s + sp), 0.0, lcb, h);
    let mut face: Vec<Point2> = sample(&cbp, 0.0, lcb, h);
    face.reverse();
    push_all(&mut cil, face);
    cil.dedup();
    let spur = at(sig_s);
    let face_end = cbp(0.0);
    // --- iris -------------------------------------------------------------------------------
    let lface = (face_end - spur).norm();
    let dirf = (face_end - spur).normalize();
    let t_root = (0.7 * IRIS_THICKNESS).min(0.6 * lface);
    let a0 = spur + dirf * (0.5 * lface - 0.5 * t_root);
    let p0 = spur + dirf * (0.5 * lface + 0.5 * t_root);
    let rpup = 0.5 * PUPIL;
    let tm = 0.7 * IRIS_THICKNESS;
    let tmax = IRIS_THICKNESS;
    let m1 = {
        let r = rpup + 0.5 * tm;
        Point2::new(r, la(r) - 0.05 - 0.5 * tm)
    };
    let mr = a0 + (p0 - a0) * 0.5;
    let mc = {
        let d = (m1 - mr).normalize();
        let pp = Vector2::new(-d.y, d.x);
        let pp = if pp.y < 0.0 { pp } else { -pp };
        mr + (m1 - mr) * 0.5 + pp * 0.12
    };
    let mid = move |u: f64| {
        Point2::from(
            mr.coords * ((1.0 - u) * (1.0 - u))
                + mc.coords * (2.0 * u * (1.0 - u))
                + m1.coords * (u * u),
        )
    };
    let tan = move |u: f64| ((mc - mr) * (2.0 * (1.0 - u)) + (m1 - mc) * (2.0 * u)).normalize();
    let thick = move |u: f64| {
        if u <= 0.6 {
            t_root + (tmax - t_root) * (FRAC_PI_2 * u / 0.6).sin()
        } else {
            tmax + (tm - tmax) * smoother((u - 0.6) / 0.4)
        }
    };
    let h0 = (a0 - p0) * 0.5;
    let off = move |u: f64| {
        let b = smoother(u / 0.15);
        let t = tan(u);
        h0 * (1.0 - b) + Vector2::new(-t.y, t.x) * (0.5 * thick(u) * b)
    };
    let t1 = tan(1.0);
    let na1 = Vector2::new(-t1.y, t1.x);
    let cap = move |th_: f64| m1 + (na1 * th_.cos() + t1 * th_.sin()) * (0.5 * tm);
    let mut iris = sample(&|u| mid(u) + off(u), 0.0, 1.0, h);
    iris[0] = a0;
    let capv = sample(&cap, 0.0, std::f64::consts::PI, 0.5 * h);
    push_all(&mut iris, capv.into_iter().skip(1));
    let mut back = sample(&|u| mid(1.0 - u) - off(1.0 - u), 0.0, 1.0, h);
    *back.last_mut().unwrap() = p0;
    push_all(&mut iris, back.into_iter().skip(1));
    if iris.first() == iris.last() {
        iris.pop();
    }
    // Orient blobs counter-clockwise.
    for b in [&mut cil, &mut iris] {
        if eyeforge_core::signed_area(b) < 0.0 {
            b.reverse();
        }
    }
    Ok(Section {
        outer: o,
        inner: i_prof,
        lens: Some(lens),
        iris: Some(iris),
        ciliary: Some(cil),
        limbus: LimbusChoice::Segment([lo, pci]),
        manual: Vec::new(),
    })
}

/// A complete model of a schematic eye (module documentation), optionally with the outer
/// axial length (apex to the outer posterior sclera, as [`crate::Measurements::axial_length`])
/// changed to `axial_length` mm by lengthening or shortening the vitreous chamber.
///
/// # Errors
/// [`ModelError::BadSpec`] when `axial_length` leaves less than 8 mm of vitreous.
///
/// ```
/// use eyeforge_model::{schematic, SchematicEye};
/// let m = schematic(SchematicEye::Navarro, None).unwrap();
/// let cct = m.measurements.central_corneal_thickness.unwrap();
/// assert!((cct - 0.55).abs() < 1e-5);
/// ```
pub fn schematic(eye: SchematicEye, axial_length: Option<f64>) -> Result<Model, ModelError> {
    let sec = section(eye, axial_length)?;
    let mut warnings = Vec::new();
    let opt = RegionOptions {
        raster_mm: 0.01,
        sample_mm: 0.05,
        tol_mm: 0.002,
        // The profiles are smooth analytic curves sampled finely; refining the splines would
        // only crowd features at the sharp corners of the schematic iris and ciliary body
        // (Navarro's: 39 -> 47 and 29 -> 33 on two chains), where quadratic elements of
        // 1.5 mm then inverted (Gmsh's Jacobian check in the pipeline's mesh_interop test).
        refine_splines: false,
        axis_snap_mm: 0.005,
    };
    let AssembledSection {
        assembled: asm,
        limbus,
        divider: zonule,
    } = assemble(&sec, &opt, &mut warnings)?;
    let tissues: Vec<_> = asm
        .tissues
        .into_iter()
        .map(|t| make_tissue(&t.name, eye.name(), t.polygon, t.chains))
        .collect();
    let measurements = measure(&tissues, &asm.chains);
    Ok(Model {
        units: "mm".into(),
        source: eye.name().into(),
        frame: Frame {
            convention: CONVENTION.into(),
            axis: None,
            apex_px: None,
            posterior_pole_px: None,
            px_per_mm: None,
            scale: None,
            half: HalfChoice::Mean,
        },
        tissues,
        chains: asm.chains,
        measurements,
        asymmetry_mm: None,
        limbus,
        zonule,
        warnings,
    })
}

/// The half profiles of a section in the model frame (mm): axial curves from `(0, z_a)` to
/// `(0, z_p)` (`outer`, `inner`, `lens`), closed counter-clockwise polygons (`iris`,
/// `ciliary`).
#[derive(Clone, Debug, PartialEq)]
pub struct HalfProfiles {
    /// `globe_outer`, apex to posterior pole.
    pub outer: Vec<Point2>,
    /// `globe_inner`, posterior corneal apex to the inner posterior pole.
    pub inner: Vec<Point2>,
    /// The lens, anterior to posterior pole.
    pub lens: Option<Vec<Point2>>,
    /// The iris.
    pub iris: Option<Vec<Point2>>,
    /// The ciliary body.
    pub ciliary: Option<Vec<Point2>>,
}

/// The half profiles a schematic model is built from (module documentation), e.g. to draw
/// them or to synthesize contours.
///
/// # Errors
/// As [`schematic`].
pub fn schematic_profiles(
    eye: SchematicEye,
    axial_length: Option<f64>,
) -> Result<HalfProfiles, ModelError> {
    let s = section(eye, axial_length)?;
    Ok(HalfProfiles {
        outer: s.outer,
        inner: s.inner,
        lens: s.lens,
        iris: s.iris,
        ciliary: s.ciliary,
    })
}

#[cfg(test)]
mod anatomy_tests {
    use super::*;
    use crate::model::check_anatomy;
    use crate::spec::Anatomy;

    /// Every published schematic eye passes the check without a warning; the probe's lens that
    /// filled the cavity (19.72 mm in a 24 mm globe) and a zero chamber depth in front of an
    /// iris are errors naming the measurement; a cornea 3 mm thick is a warning.
    #[test]
    fn impossible_anatomy_is_an_error_and_far_values_are_warnings() {
        for eye in SchematicEye::ALL {
            let m = schematic(eye, None).unwrap().measurements;
            assert_eq!(
                check_anatomy(&m, true, Anatomy::Human).unwrap(),
                Vec::<String>::new(),
                "{eye:?}"
            );
        }
        let normal = schematic(SchematicEye::Navarro, None).unwrap().measurements;
        let mut m = normal.clone();
        m.lens_thickness = Some(19.72);
        let e = check_anatomy(&m, true, Anatomy::Human)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("lens_thickness 19.72 mm is more than half"),
            "{e}"
        );
        let mut m = normal.clone();
        m.anterior_chamber_depth = Some(0.0);
        let e = check_anatomy(&m, true, Anatomy::Human)
            .unwrap_err()
            .to_string();
        assert!(e.contains("anterior_chamber_depth"), "{e}");
        assert!(check_anatomy(&m, false, Anatomy::Human).is_ok());
        let mut m = normal;
        m.central_corneal_thickness = Some(3.0);
        let w = check_anatomy(&m, true, Anatomy::Human).unwrap();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("central_corneal_thickness: 3.000 mm is far outside"),
            "{w:?}"
        );
        // Another species' eye: no range warnings, the impossible still refused.
        assert!(check_anatomy(&m, true, Anatomy::Any).unwrap().is_empty());
        m.lens_thickness = Some(19.72);
        assert!(check_anatomy(&m, true, Anatomy::Any).is_err());
    }
}
