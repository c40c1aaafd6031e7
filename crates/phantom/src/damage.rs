//! Sectioning damage: wall dent/bulge, lens tilt, lens cracks, detached retina fold, tears
//! into the wall.
//!
//! Wall deformation is a smooth displacement field applied to every vertex of the section, so
//! shared boundaries stay shared; the other kinds edit only the chains they concern.

use rand::Rng;

use crate::eye::Section;
use crate::geom::*;
use crate::PhantomError;

/// Angle from the posterior pole around the globe centre (`+` toward `+s`).
pub(crate) fn polar_angle(c: V2, p: V2) -> f64 {
    p.x.atan2(p.y - c.y)
}

fn uni<R: Rng + ?Sized>(rng: &mut R, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.random::<f64>()
}

fn sign<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    if rng.random::<bool>() {
        1.0
    } else {
        -1.0
    }
}

/// A smooth dent (inward) or bulge of the wall over 3–6 mm of arc, 0.2–0.6 mm, on one side at
/// 30°–110° from the posterior pole. The field moves everything within 0.3 mm of the wall by
/// the full amount along the radial direction from the globe centre and fades to zero over
/// 1.5 mm inside and outside, so both wall surfaces move together.
pub(crate) fn wall_deformation<R: Rng + ?Sized>(sec: &mut Section, rng: &mut R) {
    let c = sec.centre;
    let side = sign(rng);
    let width = uni(rng, 3.0, 6.0);
    let amp = sign(rng) * uni(rng, 0.2, 0.6);
    let hw = 0.5 * width / 11.5;
    let phi0 = side * uni(rng, 30f64.to_radians() + hw, 110f64.to_radians() - hw);
    let outer = sec.globe_outer();
    let inner = sec.globe_inner();
    let in_arc = |p: &&V2| (polar_angle(c, **p) - phi0).abs() <= hw * 1.2;
    let rho_b = outer
        .iter()
        .filter(in_arc)
        .map(|p| p.dist(c))
        .fold(0.0, f64::max)
        + 0.3;
    let rho_a = inner
        .iter()
        .filter(in_arc)
        .map(|p| p.dist(c))
        .fold(f64::INFINITY, f64::min)
        - 0.3;
    let field = move |p: V2| {
        let d = p - c;
        let rho = d.norm();
        if rho < 1e-9 {
            return p;
        }
        let dphi = (polar_angle(c, p) - phi0).abs();
        if dphi >= hw {
            return p;
        }
        let w = 1.0 - smoother(dphi / hw);
        let f = if rho < rho_a {
            1.0 - smoother((rho_a - rho) / 1.5)
        } else if rho > rho_b {
            1.0 - smoother((rho - rho_b) / 1.5)
        } else {
            1.0
        };
        p + d * (amp * w * f / rho)
    };
    sec.right.map_all(field);
    sec.left.map_all(field);
}

/// Rotates the lens by 2–6° about its centre; moves it back along the axis until it clears
/// the iris and the ciliary body by ≥ 0.03 mm. Returns an error if it cannot.
pub(crate) fn lens_tilt<R: Rng + ?Sized>(
    sec: &mut Section,
    rng: &mut R,
) -> Result<(), PhantomError> {
    let ang = sign(rng) * uni(rng, 2.0, 6.0).to_radians();
    let orig = sec.clone();
    let c = sec.lens_centre;
    for step in 0..60 {
        let shift = v2(0.0, 0.03 * step as f64);
        let f = |p: V2| c + (p - c).rotate(ang) + shift;
        let mut s = orig.clone();
        let hstep = s.h;
        for (h, o) in [(&mut s.right, &orig.right), (&mut s.left, &orig.left)] {
            h.lens_ant = o.lens_ant.iter().map(|p| f(*p)).collect();
            h.lens_post = o.lens_post.iter().map(|p| f(*p)).collect();
            h.equator = f(o.equator);
            h.zonule = segment(h.tip, h.equator, hstep);
        }
        s.lens_centre = c + shift;
        s.lens_rot = ang;
        let lens = s.lens();
        let clear = [&s.right, &s.left].iter().all(|h| {
            let iris = h.iris_free.iter().chain(&h.cb_in_front);
            iris.clone().all(|p| poly_dist(*p, &lens, true) >= 0.03)
        });
        if clear && s.check("lens_tilt").is_ok() {
            *sec = s;
            return Ok(());
        }
    }
    Err(PhantomError::Anatomy(
        "damage.lens_tilt: the tilted lens does not fit between iris and vitreous".into(),
    ))
}

/// Lifts the retina off the choroid over 2–4 mm of arc by 0.15–0.4 mm on one side. Returns
/// the subretinal gap polygon (render overlay, inside the lining label).
pub(crate) fn retina_fold<R: Rng + ?Sized>(sec: &mut Section, rng: &mut R) -> Vec<V2> {
    let c = sec.centre;
    let right = rng.random::<bool>();
    let arc = uni(rng, 2.0, 4.0);
    let lift = uni(rng, 0.15, 0.4);
    let skew = uni(rng, -0.3, 0.3);
    let hw = 0.5 * arc / 11.0;
    let phi0 = uni(rng, 25f64.to_radians() + hw, 100f64.to_radians() - hw)
        * if right { 1.0 } else { -1.0 };
    let h = if right { &mut sec.right } else { &mut sec.left };
    let nrm = normals(&h.lin_in, false);
    let mut idx = Vec::new();
    for (i, p) in h.lin_in.iter().enumerate() {
        let u = (polar_angle(c, *p) - phi0) / hw;
        if u.abs() < 1.0 {
            let t = 0.5 * (u + 1.0);
            let t = t + skew * t * (1.0 - t);
            let l = lift * (std::f64::consts::PI * t).sin().powi(2);
            let mut n = nrm[i];
            if n.dot(c - *p) < 0.0 {
                n = -n;
            }
            idx.push((i, n * l));
        }
    }
    let before: Vec<V2> = idx.iter().map(|(i, _)| h.lin_mid[*i]).collect();
    for (i, d) in &idx {
        h.lin_in[*i] = h.lin_in[*i] + *d;
        h.lin_mid[*i] = h.lin_mid[*i] + *d;
    }
    let mut gap = before;
    gap.extend(idx.iter().rev().map(|(i, _)| h.lin_mid[*i]));
    gap
}

/// 1–3 thin cracks inside the lens, staying ≥ 30 % of the lens thickness away from its
/// surface (so they lie inside the suggested lens init). `width` mm. Returns the crack
/// ribbons and, per crack, whether it is background-coloured (else dark).
pub(crate) fn lens_cracks<R: Rng + ?Sized>(
    sec: &Section,
    rng: &mut R,
    width: f64,
) -> Vec<(Vec<V2>, bool)> {
    let lens = sec.lens();
    let thick = sec.lens_half[1] + sec.lens_half[2];
    let min_d = 0.3 * thick;
    let ok = |p: V2| inside(p, &lens) && poly_dist(p, &lens, true) >= min_d;
    let n = rng.random_range(1..=3);
    let mut out = Vec::new();
    let (c, rot) = (sec.lens_centre, sec.lens_rot);
    let mut tries = 0;
    while out.len() < n && tries < 200 {
        tries += 1;
        let start = c + v2(
            uni(rng, -0.6, 0.6) * sec.lens_half[0],
            uni(rng, -0.2, 0.2) * thick,
        )
        .rotate(rot);
        if !ok(start) {
            continue;
        }
        let mut dir = uni(rng, 0.0, std::f64::consts::TAU);
        let len = uni(rng, 1.5, 4.5);
        let curv = uni(rng, -0.25, 0.25);
        let step = 0.03;
        let mut pts = vec![start];
        let mut p = start;
        while (pts.len() as f64) * step < len {
            dir += curv * step + 0.15 * (rng.random::<f64>() - 0.5);
            let q = p + v2(dir.cos(), dir.sin()) * step;
            if !ok(q) {
                break;
            }
            pts.push(q);
            p = q;
        }
        if pts.len() < 15 {
            continue;
        }
        let m = pts.len();
        let nr = normals(&pts, false);
        let wid = |i: usize| {
            let t = i as f64 / (m - 1) as f64;
            0.5 * width * (4.0 * t * (1.0 - t)).sqrt().max(0.15)
        };
        let mut rib: Vec<V2> = (0..m).map(|i| pts[i] + nr[i] * wid(i)).collect();
        rib.extend((0..m).rev().map(|i| pts[i] - nr[i] * wid(i)));
        out.push((rib, rng.random::<f64>() < 0.5));
    }
    out
}

/// 1–2 tears into the sclera from its outer surface, as a microtome or a dissection tears a
/// fixed wall: each a narrow jagged wedge, its mouth 0.15–0.4 mm wide (at least `min_mouth`
/// mm) on the outer surface between the equator and the pole, reaching 40–85 % of the way
/// through the wall, tilted up to ±25° from the globe's radius. Returns the wedges, each a
/// closed polygon inside the sclera whose mouth lies on its outer surface. The labels keep
/// the intact wall: a tear is an artefact that the model should bridge, as the paper's
/// correction points do.
pub(crate) fn wall_tears<R: Rng + ?Sized>(
    sec: &Section,
    rng: &mut R,
    min_mouth: f64,
) -> Vec<Vec<V2>> {
    let outer = sec.globe_outer();
    let inner = sec.sclera_inner();
    let in_wall = |q: V2| inside(q, &outer) && !inside(q, &inner);
    let n = rng.random_range(1..=2);
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < n && tries < 100 {
        tries += 1;
        let half = if rng.random::<bool>() {
            &sec.right
        } else {
            &sec.left
        };
        let surf = &half.scl_out;
        let m = surf.len();
        if m < 8 {
            break;
        }
        let i = ((uni(rng, 0.35, 0.9) * (m - 1) as f64) as usize).clamp(1, m - 2);
        let p0 = surf[i];
        let thick = poly_dist(p0, &inner, true);
        let depth = uni(rng, 0.4, 0.85) * thick;
        let mouth = uni(rng, 0.15, 0.4).max(min_mouth);
        // The mouth's two ends: half its width along the surface either way.
        let walk = |step: isize| {
            let (mut k, mut len) = (i as isize, 0.0);
            while len < 0.5 * mouth && k + step >= 0 && ((k + step) as usize) < m {
                len += surf[k as usize].dist(surf[(k + step) as usize]);
                k += step;
            }
            k as usize
        };
        let (ia, ib) = (walk(-1), walk(1));
        if ia == ib {
            continue;
        }
        let dir = (sec.centre - p0)
            .unit()
            .rotate(uni(rng, -25.0, 25.0).to_radians());
        let steps = 12;
        let spine: Vec<V2> = (0..=steps)
            .map(|k| {
                let t = k as f64 / steps as f64;
                let wobble = if k == 0 || k == steps {
                    0.0
                } else {
                    0.15 * mouth * (rng.random::<f64>() - 0.5)
                };
                p0 + dir * (depth * t) + dir.perp() * wobble
            })
            .collect();
        let (a, b) = (surf[ia], surf[ib]);
        let mut side = |end: V2, k: usize| {
            let t = k as f64 / steps as f64;
            // The wedge narrows from the mouth to its tip; jagged edges about the spine.
            let from = end + (spine[steps] - end) * t;
            let jag = 1.0 + 0.4 * (rng.random::<f64>() - 0.5);
            spine[k] + (from - spine[k]) * jag
        };
        let mut poly: Vec<V2> = surf[ia..=ib].to_vec();
        poly.extend((1..steps).map(|k| side(b, k)));
        poly.push(spine[steps]);
        poly.extend((1..steps).rev().map(|k| side(a, k)));
        // Inside the wall apart from the mouth on the surface.
        let interior = poly[ib - ia + 1..].iter().all(|&q| in_wall(q));
        if interior && area(&poly).abs() > 0.0 {
            out.push(poly);
        }
    }
    out
}
