//! Step 5 of the [module doc](super): **geometry**. Each chain vertex is moved to the nearest
//! point of the curve that defines that boundary (the higher-priority tissue's half profile,
//! the limbus or the aqueous/vitreous segment) when within 3 cells and still in a cell of one
//! of the chain's two labels (where source curves overlap, the nearest curve point can lie in
//! a third tissue; the raster vertex is kept then), decided by the majority of the vertex and
//! its two neighbours on either side, so that a raster edge about 3 cells from its curve does
//! not zigzag between the two (a vertex that cannot snap inside a snapped run is left out);
//! runs that stay on the raster (no curve defines them: repaired cells) are smoothed, so that
//! their staircase does not become spline knots; junctions go to the intersection of their
//! curves (alternating projections), and points on the axis to the profile's exact axis
//! crossing, with `r = 0` exactly. Vertices within `axis_snap` of the axis are replaced by the
//! chain's end on the axis (their perpendicular foot, Dai et al. 2010, Eq. 11–13).

use std::collections::HashMap;

use eyeforge_core::Point2;

use super::raster::{rank, Label, Raster};
use super::trace::RawChain;
use super::{RegionOptions, Section};

/// The curve that defines a boundary, and the index of its [`Projector`] in
/// [`snap_chains`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Curve {
    /// `globe_outer` and `globe_inner`.
    Wall = 0,
    /// The lens profile.
    Lens = 1,
    /// The iris profile.
    Iris = 2,
    /// The ciliary body's profile.
    Ciliary = 3,
    /// The corneoscleral segment.
    Limbus = 4,
    /// The aqueous/vitreous segment.
    Divider = 5,
}

/// How far from a curve its nearest points are looked for, cells: beyond the snapping
/// distance and a junction's move.
const PROJECTOR_RADIUS_CELLS: f64 = 5.0;

/// A vertex snaps to its curve within this many cells (and a junction on the axis to a
/// profile's axis crossing): a raster boundary is within a cell of its curve but where the
/// raster was repaired.
const SNAP_CELLS: f64 = 3.0;

/// A junction is moved at most this many cells to the intersection of its curves: farther,
/// the curves do not meet there and the raster vertex is kept.
const JUNCTION_MOVE_CELLS: f64 = 4.0;

/// Rounds of alternating projections onto a junction's curves: they converge in a few where
/// the curves cross at a fair angle.
const JUNCTION_ROUNDS: usize = 60;

/// A junction's projections have converged when a round moves it less than this, mm.
const JUNCTION_TOL_MM: f64 = 1e-13;

/// A [`Projector`] bucket is this many query radii wide: a segment enters few buckets, and a
/// query's bucket lists few segments beyond its radius.
const BUCKET_RADII: f64 = 4.0;

/// Vertices on either side of a chain vertex whose raster edge gives the chain's local
/// direction (the snapped points must progress along it).
const DIRECTION_SPAN: usize = 4;

/// Snapped points closer than this many cells to the previous point or the chain's end are
/// left out: they would make knots closer than the raster resolves.
const MIN_SPACING_CELLS: f64 = 0.25;

/// Vertices on either side whose snapping decides a chain vertex's (step 5).
const SNAP_RUN: usize = 2;
/// Passes of the `[1/4, 1/2, 1/4]` filter over a chain's raster runs (σ = 2 vertices): a
/// staircase of cell corners would otherwise be kept corner by corner as spline knots.
const RASTER_SMOOTHING_PASSES: usize = 8;

/// Smooths every run of raster vertices (`raster[i]`) of a chain, its neighbours held (step 5).
fn smooth_raster_runs(pts: &mut [Point2], raster: &[bool]) {
    let n = pts.len();
    let mut i = 0;
    while i < n {
        if !raster[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && raster[i] {
            i += 1;
        }
        // Run start..i, held by start − 1 and i (never raster: the chain's ends are not).
        if start == 0 || i >= n {
            continue;
        }
        for _ in 0..RASTER_SMOOTHING_PASSES {
            let prev: Vec<Point2> = pts[start - 1..=i].to_vec();
            for (q, w) in pts[start..i].iter_mut().zip(prev.windows(3)) {
                *q = Point2::from(0.25 * w[0].coords + 0.5 * w[1].coords + 0.25 * w[2].coords);
            }
        }
    }
}

/// The curve that defines the boundary between labels `l` and `r`; none on the axis.
pub(super) fn pair_source(l: Label, r: Label) -> Option<Curve> {
    if l == Label::Axis || r == Label::Axis {
        return None;
    }
    let (a, b) = (l.min(r), l.max(r));
    if (a, b) == (Label::Cornea, Label::Sclera) {
        return Some(Curve::Limbus);
    }
    if (a, b) == (Label::Aqueous, Label::Vitreous) {
        return Some(Curve::Divider);
    }
    // The ciliary body wins over the wall where they overlap, so their common boundary is the
    // ciliary body's profile.
    if (l == Label::Ciliary && rank(r) == 0) || (r == Label::Ciliary && rank(l) == 0) {
        return Some(Curve::Ciliary);
    }
    let hi = if rank(l) <= rank(r) { l } else { r };
    Some(match hi {
        Label::Lens => Curve::Lens,
        Label::Iris => Curve::Iris,
        Label::Ciliary => Curve::Ciliary,
        _ => Curve::Wall,
    })
}

/// Moves the vertices of the chains `raw` of `r` onto their curves (see the module doc):
/// each chain's points, from junction to junction.
pub(super) fn snap_chains(
    r: &Raster,
    raw: &[RawChain],
    sec: &Section,
    limbus: &[Point2; 2],
    divider: Option<&[Point2; 2]>,
    opt: &RegionOptions,
) -> Vec<Vec<Point2>> {
    let proj = projectors(sec, limbus, divider, r.h);
    let jpos = junction_positions(r, raw, &proj);
    chain_points(r, raw, &proj, &jpos, opt)
}

/// The [`Projector`] of each [`Curve`], in its order, for cells of `h` mm.
fn projectors(
    sec: &Section,
    limbus: &[Point2; 2],
    divider: Option<&[Point2; 2]>,
    h: f64,
) -> [Projector; 6] {
    // In the order of `Curve`.
    let rad = PROJECTOR_RADIUS_CELLS * h;
    let empty: Vec<Point2> = Vec::new();
    let lens = sec.lens.as_ref().unwrap_or(&empty);
    let iris = sec.iris.as_ref().unwrap_or(&empty);
    let cil = sec.ciliary.as_ref().unwrap_or(&empty);
    let div: Vec<Point2> = divider.map(|d| d.to_vec()).unwrap_or_default();
    [
        Projector::new(&[(&sec.outer, false), (&sec.inner, false)], rad),
        Projector::new(&[(lens, false)], rad),
        Projector::new(&[(iris, true)], rad),
        Projector::new(&[(cil, true)], rad),
        Projector::new(&[(&limbus[..], false)], rad),
        Projector::new(&[(&div, false)], rad),
    ]
}

/// Where each chain end goes (see the module doc): to its curves' intersection, on the axis
/// to a profile's axis crossing, else it stays on its grid vertex.
fn junction_positions(
    r: &Raster,
    raw: &[RawChain],
    proj: &[Projector; 6],
) -> HashMap<(usize, usize), Point2> {
    let h = r.h;
    let mut jpos: HashMap<(usize, usize), Point2> = HashMap::new();
    let mut incident: HashMap<(usize, usize), Vec<Curve>> = HashMap::new();
    for c in raw {
        if let Some(s) = pair_source(c.left, c.right) {
            for v in [c.verts[0], *c.verts.last().unwrap()] {
                let e = incident.entry(v).or_default();
                if !e.contains(&s) {
                    e.push(s);
                }
            }
        } else {
            for v in [c.verts[0], *c.verts.last().unwrap()] {
                incident.entry(v).or_default();
            }
        }
    }
    for (v, srcs) in &incident {
        let raster = r.vertex(v.0, v.1);
        let p = if v.0 == 0 {
            let cand = srcs
                .iter()
                .flat_map(|&s| proj[s as usize].axis_points.iter().copied())
                .filter(|q| (q - raster).norm() <= SNAP_CELLS * h)
                .min_by(|a, b| (a - raster).norm().total_cmp(&(b - raster).norm()));
            match cand {
                Some(q) => q,
                None => srcs
                    .iter()
                    .find_map(|&s| proj[s as usize].nearest(raster))
                    .map_or(raster, |q| Point2::new(0.0, q.point.y)),
            }
        } else if srcs.is_empty() {
            raster
        } else {
            let mut p = raster;
            let mut ok = true;
            for _ in 0..JUNCTION_ROUNDS {
                let before = p;
                for &s in srcs {
                    match proj[s as usize].nearest(p) {
                        Some(q) => p = q.point,
                        None => ok = false,
                    }
                }
                if !ok || (p - before).norm() < JUNCTION_TOL_MM {
                    break;
                }
            }
            if ok && (p - raster).norm() <= JUNCTION_MOVE_CELLS * h {
                p
            } else {
                raster
            }
        };
        jpos.insert(*v, p);
    }
    jpos
}

/// The points of each chain of `raw`: its ends at `jpos`, its vertices snapped onto its curve
/// by majority or kept on the raster and smoothed (see the module doc).
fn chain_points(
    r: &Raster,
    raw: &[RawChain],
    proj: &[Projector; 6],
    jpos: &HashMap<(usize, usize), Point2>,
    opt: &RegionOptions,
) -> Vec<Vec<Point2>> {
    let h = r.h;
    let mut pts_of: Vec<Vec<Point2>> = Vec::with_capacity(raw.len());
    for c in raw {
        let a = jpos[&c.verts[0]];
        let b = jpos[c.verts.last().unwrap()];
        let mut pts = vec![a];
        let mut raster = vec![false];
        if let Some(s) = pair_source(c.left, c.right) {
            let axis_end = a.x == 0.0 || b.x == 0.0;
            let nv = c.verts.len();
            // The projection must stay in a cell of one of the chain's two labels: where
            // two source curves overlap (segmentation overlaps, carved channels), the
            // nearest curve point can lie inside a third tissue.
            let snapped: Vec<Option<Point2>> = c
                .verts
                .iter()
                .map(|v| {
                    let p0 = r.vertex(v.0, v.1);
                    match proj[s as usize].nearest(p0) {
                        Some(q)
                            if q.distance <= SNAP_CELLS * h
                                && r.label_at(q.point, (c.left, c.right)) =>
                        {
                            Some(q.point)
                        }
                        _ => None,
                    }
                })
                .collect();
            for k in 1..nv - 1 {
                let v = c.verts[k];
                let p0 = r.vertex(v.0, v.1);
                // Snap or keep by the majority of the vertex and its neighbours: a raster
                // edge that runs about 3 cells from its curve would otherwise alternate
                // between the two and zigzag (a sliver of cells per step in the mesh).
                let (lo, hi) = (k.saturating_sub(SNAP_RUN), (k + SNAP_RUN).min(nv - 1));
                let votes = (lo..=hi).filter(|&i| snapped[i].is_some()).count();
                let (q, kept) = match (2 * votes > hi - lo + 1, snapped[k]) {
                    (true, Some(q)) => (q, false),
                    // Within a snapped run, a vertex that cannot snap is left out.
                    (true, None) => continue,
                    (false, _) => (p0, true),
                };
                let last = *pts.last().unwrap();
                let keep_r = if axis_end {
                    q.x >= opt.axis_snap_mm.max(1e-9)
                } else {
                    q.x > 0.0
                };
                // Progress along the chain: the projection onto a noisy source must not step
                // backwards relative to the local direction of the raster boundary (which is
                // simple), or the chain could fold onto itself.
                let (u0, u1) = (
                    c.verts[k.saturating_sub(DIRECTION_SPAN)],
                    c.verts[(k + DIRECTION_SPAN).min(nv - 1)],
                );
                let dir = r.vertex(u1.0, u1.1) - r.vertex(u0.0, u0.1);
                let ahead = (q - last).dot(&dir) > 0.0
                    && ((q - b).norm() > SNAP_CELLS * h || (b - q).dot(&dir) > 0.0);
                let gap = MIN_SPACING_CELLS * h;
                if keep_r && ahead && (q - last).norm() > gap && (q - b).norm() > gap {
                    pts.push(q);
                    raster.push(kept);
                }
            }
        }
        pts.push(b);
        raster.push(false);
        smooth_raster_runs(&mut pts, &raster);
        pts_of.push(pts);
    }
    pts_of
}

/// A [`Projector`]'s answer: the nearest curve point and its distance, mm.
#[derive(Clone, Copy)]
struct Nearest {
    point: Point2,
    distance: f64,
}

/// Uniform-bucket index of the segments of a few polylines, for nearest-point queries within
/// a fixed radius.
pub(super) struct Projector {
    segs: Vec<(Point2, Point2)>,
    buckets: HashMap<(i64, i64), Vec<u32>>,
    cs: f64,
    radius: f64,
    /// Vertices on the axis (`r == 0`), the exact axis crossings of the profiles.
    axis_points: Vec<Point2>,
}

impl Projector {
    /// The index of the segments of `curves` (each closed or not) for queries within
    /// `radius`.
    fn new(curves: &[(&[Point2], bool)], radius: f64) -> Self {
        let cs = (BUCKET_RADII * radius).max(1e-6);
        let mut segs = Vec::new();
        let mut axis_points = Vec::new();
        for (c, closed) in curves {
            let n = c.len();
            for (k, p) in c.iter().enumerate() {
                if p.x == 0.0 {
                    axis_points.push(*p);
                }
                if k + 1 < n {
                    segs.push((*p, c[k + 1]));
                } else if *closed && n > 2 {
                    segs.push((*p, c[0]));
                }
            }
            if n == 1 {
                segs.push((c[0], c[0]));
            }
        }
        let mut buckets: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (id, (a, b)) in segs.iter().enumerate() {
            let (x0, x1) = (a.x.min(b.x) - radius, a.x.max(b.x) + radius);
            let (y0, y1) = (a.y.min(b.y) - radius, a.y.max(b.y) + radius);
            for bx in (x0 / cs).floor() as i64..=(x1 / cs).floor() as i64 {
                for by in (y0 / cs).floor() as i64..=(y1 / cs).floor() as i64 {
                    buckets.entry((bx, by)).or_default().push(id as u32);
                }
            }
        }
        Self {
            segs,
            buckets,
            cs,
            radius,
            axis_points,
        }
    }

    /// Nearest point within the radius.
    fn nearest(&self, p: Point2) -> Option<Nearest> {
        let key = (
            (p.x / self.cs).floor() as i64,
            (p.y / self.cs).floor() as i64,
        );
        let mut best: Option<Nearest> = None;
        for &id in self.buckets.get(&key)? {
            let (a, b) = self.segs[id as usize];
            let ab = b - a;
            let l2 = ab.norm_squared();
            let t = if l2 > 0.0 {
                ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = a + ab * t;
            let d = (p - q).norm();
            if d <= self.radius && best.is_none_or(|x| d < x.distance) {
                best = Some(Nearest {
                    point: q,
                    distance: d,
                });
            }
        }
        best
    }
}
