//! Step 3 of the [module doc](super): **split** the wall into cornea and sclera at the
//! limbus, and the cavity into aqueous and vitreous, each by a barrier and a flood fill.
//!
//! The corneoscleral boundary is the segment from the outer limbus along the inward normal of
//! the outer surface to `globe_inner`; the outer limbus is where `globe_outer` changes from the
//! corneal to the scleral curvature (the split of its first 15 mm of arc into two arcs that
//! minimises the summed squared residuals of a circle fitted to each, the corneal one centred
//! on the axis; fallback and override: the spec's `limbus`). The aqueous/vitreous boundary is
//! the segment from the lens equator (the lens point farthest from the axis) to the ciliary
//! body's point nearest to it (the inner tip of the ciliary processes, bridged by the zonule),
//! the barrier continuing through the ciliary body to the wall. The aqueous is what the flood
//! fill reaches from just behind the cornea on the axis (anterior and posterior chamber,
//! through the pupil); the rest of the cavity is vitreous. Without a lens the whole cavity is
//! vitreous (warned).

use eyeforge_core::polyline::resample_open;
use eyeforge_core::{Point2, Tissue, Vector2};
use eyeforge_geometry::nearest_on_polyline;

use super::paint::r_max;
use super::raster::{Label, Raster};
use super::{LimbusChoice, Section};
use crate::fit::{circle_sse, fit_circle};
use crate::ModelError;

/// A barrier reaches this many cells past the ends of its segment, so that it cuts into the
/// labels on either side and no flood fill slips round an end.
const BARRIER_OVERHANG_CELLS: f64 = 3.0;

/// A barrier is sampled every this many cells: consecutive samples then lie in the same or
/// neighbouring cells.
const BARRIER_STEP_CELLS: f64 = 0.25;

/// Longer than any chord of a globe (adult axial length about 24 mm): a ray or barrier this
/// long from inside meets the wall if anything.
const GLOBE_REACH_MM: f64 = 30.0;

/// Arc step at which the outer profile is resampled to find the limbus, mm.
const LIMBUS_STEP_MM: f64 = 0.05;

/// The outer profile's arc from the apex searched for the limbus, mm: well beyond the
/// limbus (about 6–7 mm of arc), short of the equator.
const LIMBUS_SEARCH_ARC_MM: f64 = 15.0;

/// At most this share of the outer profile's arc is searched, on a small or partial profile.
const LIMBUS_SEARCH_SHARE: f64 = 0.6;

/// The least corneal arc, mm, so that the corneal circle is fitted to more than the apex.
const LIMBUS_MIN_CORNEA_ARC_MM: f64 = 2.5;

/// The least scleral arc in the search, mm, so that the scleral circle is fitted to more
/// than a few points.
const LIMBUS_MIN_SCLERA_ARC_MM: f64 = 4.0;

/// The limbus's distance from the axis when no curvature change is found, mm: half the
/// corneal diameter of 11.7 mm (Rüfer et al. 2005).
const DEFAULT_LIMBUS_R_MM: f64 = 5.85;

/// The chord back along the outer profile that gives the limbus's tangent, mm: long enough
/// to smooth the profile's noise.
const TANGENT_CHORD_MM: f64 = 0.3;

/// How far along the inward normal the inner limbus is looked for, mm: a few wall
/// thicknesses (0.5–1 mm at the limbus).
const LIMBUS_DEPTH_MM: f64 = 3.0;

/// A division of the cells of one label in two ([`Raster::split`]).
pub(super) struct Split<'a> {
    /// The label divided.
    pub from: Label,
    /// The cells that the flood fill does not cross.
    pub barrier: &'a [usize],
    /// Where the flood fill of `first` starts; none: only barrier cells become `first`.
    pub seed: Option<usize>,
    /// The dividing segment `a → b`: a barrier cell whose centre lies on `side_ref`'s side
    /// of it becomes `first`, the others `second`.
    pub line: [Point2; 2],
    /// A point on the `first` side of `line`.
    pub side_ref: Point2,
    /// The label of the cells reached from `seed`.
    pub first: Label,
    /// The label of the rest.
    pub second: Label,
}

/// The cells that a [`Split`] gave to each of its labels.
pub(super) struct Halves {
    /// Cells labelled `first`.
    pub first: usize,
    /// Cells labelled `second`.
    pub second: usize,
}

/// Splits the wall into cornea and sclera at the limbus (see the module doc); returns the
/// corneoscleral segment `[outer limbus, inner limbus]`.
pub(super) fn split_wall(
    r: &mut Raster,
    sec: &Section,
    warnings: &mut Vec<String>,
) -> Result<[Point2; 2], ModelError> {
    let h = r.h;
    let limbus = limbus_segment(&sec.outer, &sec.inner, &sec.limbus, warnings);
    let d = (limbus[1] - limbus[0]).normalize();
    let reach = BARRIER_OVERHANG_CELLS * h;
    let cells = r.segment_cells(limbus[0] - d * reach, limbus[1] + d * reach);
    let seed = r.axis_seed(Label::Wall, &cells);
    let apex = sec.outer[0];
    let Halves {
        first: nc,
        second: ns,
    } = r.split(Split {
        from: Label::Wall,
        barrier: &cells,
        seed,
        line: limbus,
        side_ref: apex,
        first: Label::Cornea,
        second: Label::Sclera,
    });
    if nc == 0 || ns == 0 {
        return Err(ModelError::Assembly {
            tissue: if nc == 0 {
                Tissue::Cornea
            } else {
                Tissue::Sclera
            }
            .name()
            .into(),
            message:
                "the limbus does not divide the wall into cornea and sclera; give [model] limbus"
                    .into(),
            at: Some(Point2::from((limbus[0].coords + limbus[1].coords) * 0.5)),
            at_px: Vec::new(),
        });
    }
    Ok(limbus)
}

/// Splits the cavity into aqueous and vitreous (see the module doc); returns the
/// aqueous/vitreous segment `[ciliary point, lens equator]`, none without a lens.
pub(super) fn split_cavity(
    r: &mut Raster,
    sec: &Section,
    warnings: &mut Vec<String>,
) -> Result<Option<[Point2; 2]>, ModelError> {
    let h = r.h;
    let mut divider = None;
    match &sec.lens {
        None => {
            warnings.push("no lens: the whole cavity is vitreous".into());
            for l in r.lab.iter_mut() {
                if *l == Label::Cavity {
                    *l = Label::Vitreous;
                }
            }
        }
        Some(lens) => {
            let e = *lens.iter().max_by(|a, b| a.x.total_cmp(&b.x)).unwrap();
            let t = match &sec.ciliary {
                Some(c) => *c
                    .iter()
                    .min_by(|a, b| (*a - e).norm().total_cmp(&(*b - e).norm()))
                    .unwrap(),
                None => {
                    warnings.push("no ciliary body: aqueous and vitreous are divided by the lens equatorial plane".into());
                    let hit = ray_hit(e, Vector2::new(1.0, 0.0), &sec.inner, GLOBE_REACH_MM);
                    hit.unwrap_or(Point2::new(r_max(&sec.outer, h), e.y))
                }
            };
            let dir = if (t - e).norm() > 0.0 {
                (t - e).normalize()
            } else {
                Vector2::new(1.0, 0.0)
            };
            let mut cells = Vec::new();
            let tlen = (t - e).norm();
            let mut u = -BARRIER_OVERHANG_CELLS * h;
            while u < tlen + GLOBE_REACH_MM {
                let p = e + dir * u;
                match r.cell(p) {
                    Some(k) => {
                        let l = r.lab[k];
                        if u > tlen && matches!(l, Label::Cornea | Label::Sclera | Label::Out) {
                            break;
                        }
                        if cells.last() != Some(&k) {
                            cells.push(k);
                        }
                    }
                    None => break,
                }
                u += BARRIER_STEP_CELLS * h;
            }
            let seed = r.axis_seed(Label::Cavity, &cells);
            let aq_ref = sec.inner[0];
            let Halves {
                first: na,
                second: nv,
            } = r.split(Split {
                from: Label::Cavity,
                barrier: &cells,
                seed,
                line: [e, t],
                side_ref: aq_ref,
                first: Label::Aqueous,
                second: Label::Vitreous,
            });
            if na == 0 || nv == 0 {
                return Err(ModelError::Assembly {
                    tissue: if na == 0 { Tissue::Aqueous } else { Tissue::Vitreous }
                        .name()
                        .into(),
                    message: "the line from the lens equator to the ciliary body does not divide the cavity; check that the ciliary body touches globe_inner and the lens lies behind the iris".into(),
                    at: Some(Point2::from((t.coords + e.coords) * 0.5)),
                    at_px: Vec::new(),
                });
            }
            divider = Some([t, e]);
        }
    }
    Ok(divider)
}

/// The outer limbus and the inward normal of the outer profile there.
#[derive(Clone, Copy)]
struct OuterLimbus {
    point: Point2,
    inward: Vector2,
}

/// Outer limbus point and the inward normal there; see the [module doc](self).
fn auto_limbus(outer: &[Point2], warnings: &mut Vec<String>) -> OuterLimbus {
    let step = LIMBUS_STEP_MM;
    let len: f64 = outer.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let m = ((len / step).ceil() as usize).max(3);
    let q = resample_open(outer, m + 1);
    let step = len / m as f64;
    let kmax_arc = LIMBUS_SEARCH_ARC_MM.min(LIMBUS_SEARCH_SHARE * len);
    let kend = ((kmax_arc / step) as usize).min(q.len() - 1);
    let (k0, k1) = (
        (LIMBUS_MIN_CORNEA_ARC_MM / step) as usize,
        ((kmax_arc - LIMBUS_MIN_SCLERA_ARC_MM) / step) as usize,
    );
    let mut best: Option<(f64, usize)> = None;
    for k in k0..k1.min(kend) {
        let mut left: Vec<Point2> = q[..=k].to_vec();
        left.extend(q[1..=k].iter().map(|p| Point2::new(-p.x, p.y)));
        let right = &q[k..=kend];
        let (Some((cl, rl)), Some((cr, rr))) = (fit_circle(&left), fit_circle(right)) else {
            continue;
        };
        if rl >= rr {
            continue;
        }
        let cost = circle_sse(&left, cl, rl) * 0.5 + circle_sse(right, cr, rr);
        if best.is_none_or(|b| cost < b.0) {
            best = Some((cost, k));
        }
    }
    let k = match best {
        Some((_, k)) => k,
        None => {
            warnings.push(
                "limbus: no change from corneal to scleral curvature found; placed at r = 5.85 mm (corneal diameter 11.7 mm, Rüfer et al. 2005)"
                    .into(),
            );
            return limbus_at_radius(outer, DEFAULT_LIMBUS_R_MM);
        }
    };
    OuterLimbus {
        point: q[k],
        inward: inward_normal(&q, k, step),
    }
}

/// The inward normal of the profile `q` (arc step `step`) at its vertex `k`.
fn inward_normal(q: &[Point2], k: usize, step: f64) -> Vector2 {
    let back = ((TANGENT_CHORD_MM / step).ceil() as usize).max(1);
    let a = q[k.saturating_sub(back)];
    let b = q[k];
    let t = if (b - a).norm() > 0.0 {
        (b - a).normalize()
    } else {
        Vector2::new(1.0, 0.0)
    };
    // The outer profile runs counter-clockwise around the globe region: the interior is left.
    Vector2::new(-t.y, t.x)
}

/// The outer limbus at distance `r` from the axis and the inward normal there.
fn limbus_at_radius(outer: &[Point2], r: f64) -> OuterLimbus {
    for k in 0..outer.len() - 1 {
        let (a, b) = (outer[k], outer[k + 1]);
        if a.x <= r && b.x > r {
            let f = (r - a.x) / (b.x - a.x);
            let p = a + (b - a) * f;
            let t = (b - a).normalize();
            return OuterLimbus {
                point: p,
                inward: Vector2::new(-t.y, t.x),
            };
        }
    }
    let k = outer.len() / 4;
    OuterLimbus {
        point: outer[k],
        inward: inward_normal(outer, k, LIMBUS_STEP_MM),
    }
}

/// The first intersection of the ray `p + u d`, `0 < u ≤ umax`, with the polyline.
fn ray_hit(p: Point2, d: Vector2, poly: &[Point2], umax: f64) -> Option<Point2> {
    let mut best: Option<f64> = None;
    for w in poly.windows(2) {
        let (a, b) = (w[0], w[1]);
        let e = b - a;
        let den = d.perp(&e);
        if den.abs() < 1e-300 {
            continue;
        }
        let u = (a - p).perp(&e) / den;
        let v = (a - p).perp(&d) / den;
        if u > 0.0 && u <= umax && (0.0..=1.0).contains(&v) && best.is_none_or(|x| u < x) {
            best = Some(u);
        }
    }
    best.map(|u| p + d * u)
}

/// The corneoscleral segment `[outer limbus, inner limbus]`.
pub(crate) fn limbus_segment(
    outer: &[Point2],
    inner: &[Point2],
    choice: &LimbusChoice,
    warnings: &mut Vec<String>,
) -> [Point2; 2] {
    let OuterLimbus {
        point: lo,
        inward: n,
    } = match choice {
        LimbusChoice::Segment(s) => return *s,
        LimbusChoice::Auto => auto_limbus(outer, warnings),
        LimbusChoice::Radius(r) => limbus_at_radius(outer, *r),
        LimbusChoice::Near(p) => match nearest_on_polyline(*p, outer, false) {
            Some(np) if np.segment + 1 < outer.len() => {
                let k = np.segment;
                let t = (outer[k + 1] - outer[k]).normalize();
                OuterLimbus {
                    point: np.point,
                    inward: Vector2::new(-t.y, t.x),
                }
            }
            _ => {
                warnings.push(
                    "limbus: no point of globe_outer is nearest to the given limbus point; the automatic limbus is used".into(),
                );
                auto_limbus(outer, warnings)
            }
        },
    };
    let pci = ray_hit(lo, n, inner, LIMBUS_DEPTH_MM).unwrap_or_else(|| {
        warnings.push(
            "limbus: the inward normal misses globe_inner; the nearest inner point is used".into(),
        );
        nearest_on_polyline(lo, inner, false).map_or(lo, |q| q.point)
    });
    [lo, pci]
}

impl Raster {
    /// Splits the cells labelled `s.from` into `s.first` (reachable from `s.seed` without
    /// crossing the barrier) and `s.second`; barrier cells go to the side of `s.line` that
    /// `s.side_ref` is on.
    pub(super) fn split(&mut self, s: Split) -> Halves {
        let Split {
            from,
            barrier,
            seed,
            line: [a, b],
            side_ref,
            first,
            second,
        } = s;
        let n = self.lab.len();
        let mut block = vec![false; n];
        for &k in barrier {
            if self.lab[k] == from {
                block[k] = true;
            }
        }
        let mut reached = vec![false; n];
        if let Some(s) = seed {
            let mut stack = vec![s];
            reached[s] = true;
            while let Some(k) = stack.pop() {
                for q in self.neighbours(k) {
                    if !reached[q] && !block[q] && self.lab[q] == from {
                        reached[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        let side = |p: Point2| (b - a).perp(&(p - a)) >= 0.0;
        let ref_side = side(side_ref);
        let (mut c1, mut c2) = (0, 0);
        for k in 0..n {
            if self.lab[k] != from {
                continue;
            }
            let to_first = if block[k] {
                side(self.centre(k)) == ref_side
            } else {
                reached[k]
            };
            self.lab[k] = if to_first { first } else { second };
            if to_first {
                c1 += 1;
            } else {
                c2 += 1;
            }
        }
        Halves {
            first: c1,
            second: c2,
        }
    }

    /// The cell of label `l` in column 0 with the smallest `z` that is not blocked.
    pub(super) fn axis_seed(&self, l: Label, barrier: &[usize]) -> Option<usize> {
        (0..self.nz)
            .map(|j| j * self.nr)
            .find(|k| self.lab[*k] == l && !barrier.contains(k))
    }

    /// Cells along `a → b` (sampled every h/4), 4-connected.
    pub(super) fn segment_cells(&self, a: Point2, b: Point2) -> Vec<usize> {
        let len = (b - a).norm();
        let m = ((len / (BARRIER_STEP_CELLS * self.h)).ceil() as usize).max(1);
        let mut v: Vec<usize> = (0..=m)
            .filter_map(|k| self.cell(a + (b - a) * (k as f64 / m as f64)))
            .collect();
        v.dedup();
        // A diagonal step would let a 4-connected flood fill through: close it.
        let mut out = Vec::with_capacity(v.len() * 2);
        for w in v.windows(2) {
            out.push(w[0]);
            let (i0, j0) = (w[0] % self.nr, w[0] / self.nr);
            let (i1, j1) = (w[1] % self.nr, w[1] / self.nr);
            if i0 != i1 && j0 != j1 {
                out.push(j0 * self.nr + i1);
            }
        }
        out.extend(v.last());
        out
    }
}
