//! Extraocular tissue left on the globe: an optic nerve stub with its dural sheath at the
//! posterior pole, fat lobules and a rectus muscle fragment along the posterior/equatorial
//! sclera.
//!
//! The nerve sheath, fat and muscle are separated from the sclera by a pale gap (Tenon's
//! capsule / loose fascia; for the nerve the plane where the stub was cut free) of
//! `max(0.12 mm, 2.5 px)`, so the globe boundary stays visible; the nerve's base follows the
//! outer sclera at that distance. Items never overlap each other (rejection sampling, ≥ 0.25 mm apart).

use rand::Rng;

use crate::damage::polar_angle;
use crate::eye::Section;
use crate::geom::*;

/// Kind of an extraocular item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum ExtraKind {
    Nerve,
    Fat,
    Muscle,
}

/// One extraocular item (mm).
#[derive(Clone, Debug)]
pub(crate) struct ExtraItem {
    pub kind: ExtraKind,
    pub poly: Vec<V2>,
    /// Nerve tissue inside the sheath (render overlay), nerve only.
    pub core: Option<Vec<V2>>,
    /// Origin and unit direction of the nerve axis (texture frame).
    pub origin: V2,
    pub dir: V2,
}

fn uni<R: Rng + ?Sized>(rng: &mut R, a: f64, b: f64) -> f64 {
    a + (b - a) * rng.random::<f64>()
}

fn min_vertex_dist(a: &[V2], b: &[V2]) -> f64 {
    let mut m = f64::INFINITY;
    for p in a.iter().step_by(2) {
        for q in b.iter().step_by(2) {
            let d = (p.x - q.x).abs().max((p.y - q.y).abs());
            if d < m {
                m = d;
            }
        }
    }
    m
}

fn overlaps(a: &[V2], b: &[V2], margin: f64) -> bool {
    min_vertex_dist(a, b) < margin || inside(a[0], b) || inside(b[0], a)
}

/// Builds the extraocular items around `sec` (after wall damage). `gap` is the fascia gap, mm.
pub(crate) fn build<R: Rng + ?Sized>(sec: &Section, rng: &mut R, gap: f64) -> Vec<ExtraItem> {
    let c = sec.centre;
    let outer_poly = sec.globe_outer();
    let scl = sec.scl_out_full();
    let mut nrm = normals(&scl, false);
    for (n, p) in nrm.iter_mut().zip(&scl) {
        if n.dot(*p - c) < 0.0 {
            *n = -*n;
        }
    }
    let h = sec.h;
    let mut items: Vec<ExtraItem> = Vec::new();

    // --- optic nerve ---------------------------------------------------------------------
    let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
    let sn = side * uni(rng, 1.0, 3.0);
    let rn = 0.5 * uni(rng, 2.8, 3.3);
    let sheath = uni(rng, 0.3, 0.45);
    let len = uni(rng, 3.0, 6.0);
    let beta = side * uni(rng, 0.0, 12.0).to_radians();
    let u = v2(beta.sin(), beta.cos());
    let v = u.perp();
    // Attachment of the centre line on the outer sclera (posterior crossing of s = sn).
    let mut q0 = None;
    for w in scl.windows(2) {
        if (w[0].x - sn) * (w[1].x - sn) <= 0.0 && w[0].y > c.y {
            let t = (sn - w[0].x) / (w[1].x - w[0].x);
            q0 = Some(w[0].lerp(w[1], t));
        }
    }
    if let Some(q0) = q0 {
        let flare = 0.45;
        let hw = move |t: f64| rn + sheath + flare * (-(t.max(0.0)) / 0.5).exp();
        let wob_seed = rng.random::<u32>();
        let wob = move |x: f64| 0.18 * crate::noise::value(x * 2.0, 0.5, wob_seed) as f64;
        // Sides: sample from inside the globe outward; keep from the first outside point.
        let side_curve = |sgn: f64| -> (usize, Vec<V2>) {
            let n = ((len + 2.0) / h).ceil() as usize;
            let pts: Vec<V2> = (0..=n)
                .map(|k| -2.0 + (len + 2.0) * k as f64 / n as f64)
                .map(|t| q0 + u * t + v * (sgn * hw(t)))
                .collect();
            let last_in = pts
                .iter()
                .rposition(|p| inside(*p, &outer_poly) || poly_dist(*p, &outer_poly, true) < gap)
                .map(|i| i + 1)
                .unwrap_or(0);
            let kept: Vec<V2> = pts[last_in.min(pts.len() - 1)..].to_vec();
            let first = kept[0];
            let attach = (0..scl.len())
                .min_by(|&i, &j| scl[i].dist(first).total_cmp(&scl[j].dist(first)))
                .unwrap_or(0);
            (attach, kept)
        };
        let (ia, sa) = side_curve(1.0);
        let (ib, sb) = side_curve(-1.0);
        // The chain runs from +s to −s over the pole; the side with the smaller index starts.
        let ((i_lo, s_lo), (i_hi, s_hi)) = if ia <= ib {
            ((ia, sa), (ib, sb))
        } else {
            ((ib, sb), (ia, sa))
        };
        if i_hi > i_lo + 2 {
            // The dura fuses with the sclera, but the nerve stub left on a slice is cut free
            // of it by the same thin pale plane as the other items, so the globe stays visible.
            let mut poly: Vec<V2> = (i_lo..=i_hi).map(|i| scl[i] + nrm[i] * gap).collect();
            // out along the side attached at i_hi, across the cut end, back along the other side
            poly.extend(s_hi.iter().copied());
            let e0 = *s_hi.last().unwrap();
            let e1 = *s_lo.last().unwrap();
            let m = ((e0.dist(e1) / h).ceil() as usize).max(4);
            for k in 1..m {
                let t = k as f64 / m as f64;
                let p = e0.lerp(e1, t);
                let x = (p - q0).dot(v);
                poly.push(p + u * wob(x));
            }
            poly.extend(s_lo.iter().rev().copied());
            // Nerve core: half width rn, starting where both edges are clear of the globe.
            let clear = |t: f64| {
                [1.0, -1.0].iter().all(|s| {
                    let p = q0 + u * t + v * (*s * rn);
                    !inside(p, &outer_poly) && poly_dist(p, &outer_poly, true) > 0.08
                })
            };
            let mut t0 = -1.0;
            while t0 < len && !clear(t0) {
                t0 += 0.02;
            }
            let t1 = len - 0.12;
            let core = (t0 < t1 - 0.5).then(|| {
                let n = (((t1 - t0) / h).ceil() as usize).max(2);
                let mut c: Vec<V2> = (0..=n)
                    .map(|k| q0 + u * (t0 + (t1 - t0) * k as f64 / n as f64) + v * rn)
                    .collect();
                let mc = 12;
                for k in 1..mc {
                    let x = rn - 2.0 * rn * k as f64 / mc as f64;
                    c.push(q0 + u * (t1 + wob(x)) + v * x);
                }
                c.extend(
                    (0..=n)
                        .rev()
                        .map(|k| q0 + u * (t0 + (t1 - t0) * k as f64 / n as f64) - v * rn),
                );
                c
            });
            items.push(ExtraItem {
                kind: ExtraKind::Nerve,
                poly,
                core,
                origin: q0,
                dir: u,
            });
        }
    }

    // --- fat lobules and a muscle fragment ------------------------------------------------
    let phis: Vec<f64> = scl.iter().map(|p| polar_angle(c, *p)).collect();
    let n_fat = rng.random_range(2..=4);
    let plan: Vec<ExtraKind> = std::iter::once(ExtraKind::Muscle)
        .chain(std::iter::repeat_n(ExtraKind::Fat, n_fat))
        .collect();
    for kind in plan {
        for _attempt in 0..30 {
            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
            let (arc, thick, lo, hi): (f64, f64, f64, f64) = match kind {
                ExtraKind::Muscle => (uni(rng, 5.0, 8.0), uni(rng, 0.6, 1.0), 50.0, 115.0),
                _ => (uni(rng, 2.0, 5.0), uni(rng, 0.8, 2.2), 15.0, 115.0),
            };
            let hwa = 0.5 * arc / 12.0;
            let phi0 = side * uni(rng, lo.to_radians() + hwa, hi.to_radians() - hwa);
            let idx: Vec<usize> = (0..scl.len())
                .filter(|&i| (phis[i] - phi0).abs() <= hwa)
                .collect();
            if idx.len() < 8 {
                continue;
            }
            let m = idx.len();
            let seed = rng.random::<u32>();
            let lob = rng.random::<f64>();
            let thick_at = |k: usize| -> f64 {
                let t = k as f64 / (m - 1) as f64;
                match kind {
                    ExtraKind::Muscle => {
                        let e = (smoother(t / 0.06) * smoother((1.0 - t) / 0.06)).sqrt();
                        thick * e * (1.0 + 0.08 * crate::noise::value(t * 6.0, 1.0, seed) as f64)
                    }
                    _ => {
                        let e = (std::f64::consts::PI * t).sin().max(0.0).powf(0.6);
                        let l = 1.0
                            + 0.28 * crate::noise::value(t * (3.0 + 3.0 * lob), 2.0, seed) as f64;
                        thick * e * l
                    }
                }
            };
            let inner: Vec<V2> = idx.iter().map(|&i| scl[i] + nrm[i] * gap).collect();
            let mut poly = inner.clone();
            for k in (1..m - 1).rev() {
                poly.push(inner[k] + nrm[idx[k]] * thick_at(k).max(0.02));
            }
            let poly = poly;
            if items.iter().any(|it| overlaps(&poly, &it.poly, 0.25)) {
                continue;
            }
            // Muscle fibres run along the wall: use the tangent as the texture direction.
            let dir = (scl[idx[m - 1]] - scl[idx[0]]).unit();
            items.push(ExtraItem {
                kind,
                poly,
                core: None,
                origin: scl[idx[m / 2]],
                dir,
            });
            break;
        }
    }
    items
}
