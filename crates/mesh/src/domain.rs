//! The meshing input: tissue regions of the meridional half-plane bounded by shared chains.
//!
//! A [`Domain`] is what the mesher needs from a `model.json` ([`eyeforge_model::Model`]):
//! every tissue as a closed loop of chains (each chain walked so that the tissue is on its
//! left), every chain a polyline of `(r, z)` samples in mm that both neighbours share. It is
//! validated once ([`Domain::from_model`]) so that the mesher can rely on:
//!
//! * finite samples, `r ≥ 0`, chains on the axis exactly at `r = 0`;
//! * each tissue loop closed (consecutive chains meet bit for bit), counter-clockwise;
//! * each chain used once by each tissue that borders it, on the side it names;
//! * no two chains crossing or touching except at shared end points (so regions do not
//!   overlap and are simple polygons).

use std::collections::{BTreeMap, HashMap};

use eyeforge_core::{Point2, Side, Tissue, TissueName};
use eyeforge_model::Model;

use crate::MeshError;

/// A chain's geometry: the polyline through its samples and a smooth interpolant.
///
/// The interpolant is the cubic Hermite curve through the samples with the chord-length
/// parameter and three-point (Bessel) tangents (de Boor, *A Practical Guide to Splines*,
/// ch. IV), so points placed on it lie on a smooth curve through every sample, not on the
/// polygon's chords; two samples give the straight segment. A sample where the polyline turns
/// by more than [`CORNER_DEG`] is a corner: each side takes its own chord direction there, so
/// corners stay sharp and straight pieces stay straight.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    points: Vec<Point2>,
    cum: Vec<f64>,
    /// Tangent arriving at / leaving each sample.
    t_in: Vec<Point2>,
    t_out: Vec<Point2>,
    corners: Vec<bool>,
}

/// Turn angle above which a chain sample is a corner, degrees.
pub const CORNER_DEG: f64 = 20.0;

impl Curve {
    /// The curve through `points` (at least 2, consecutive points distinct).
    pub fn new(points: Vec<Point2>) -> Self {
        let n = points.len();
        let mut cum = vec![0.0; n];
        for i in 1..n {
            cum[i] = cum[i - 1] + (points[i] - points[i - 1]).norm();
        }
        let d = |i: usize| {
            let h = cum[i + 1] - cum[i];
            (points[i + 1] - points[i]) / h
        };
        let mut tangents = vec![Point2::origin(); n];
        let corner = |i: usize| {
            i > 0 && i < n - 1 && {
                let (a, b) = (d(i - 1), d(i));
                a.perp(&b).atan2(a.dot(&b)).abs() > CORNER_DEG.to_radians()
            }
        };
        if n >= 3 {
            for (i, t) in tangents.iter_mut().enumerate() {
                let v = if i == 0 {
                    // One-sided: the parabola through the first three points.
                    let (h0, h1) = (cum[1] - cum[0], cum[2] - cum[1]);
                    d(0) * ((2.0 * h0 + h1) / (h0 + h1)) - d(1) * (h0 / (h0 + h1))
                } else if i == n - 1 {
                    let (h0, h1) = (cum[n - 2] - cum[n - 3], cum[n - 1] - cum[n - 2]);
                    d(n - 2) * ((2.0 * h1 + h0) / (h0 + h1)) - d(n - 3) * (h1 / (h0 + h1))
                } else {
                    let (h0, h1) = (cum[i] - cum[i - 1], cum[i + 1] - cum[i]);
                    (d(i - 1) * h1 + d(i) * h0) / (h0 + h1)
                };
                *t = Point2::new(v.x, v.y);
            }
        }
        let corners: Vec<bool> = (0..n).map(corner).collect();
        let mut t_in = tangents.clone();
        let mut t_out = tangents;
        if n >= 3 {
            let is_corner = &corners;
            for i in 0..n - 1 {
                // A segment next to a corner uses chord directions at its corner ends (and a
                // segment between two corners is straight).
                let c = d(i);
                if is_corner[i] || (i == 0 && is_corner[1] && n == 3) {
                    t_out[i] = Point2::new(c.x, c.y);
                }
                if is_corner[i + 1] || (i + 1 == n - 1 && is_corner[i] && n == 3) {
                    t_in[i + 1] = Point2::new(c.x, c.y);
                }
            }
            // Ends next to a corner: one-sided parabolas through a corner would bend the end
            // segment, use the chord there too.
            if is_corner[1] {
                let c = d(0);
                t_out[0] = Point2::new(c.x, c.y);
            }
            if is_corner[n - 2] {
                let c = d(n - 2);
                t_in[n - 1] = Point2::new(c.x, c.y);
            }
        }
        Self {
            points,
            cum,
            t_in,
            t_out,
            corners,
        }
    }

    /// Whether sample `i` is a corner (see the type documentation).
    pub fn is_corner(&self, i: usize) -> bool {
        self.corners.get(i).copied().unwrap_or(false)
    }

    /// Length of the polyline, mm.
    pub fn length(&self) -> f64 {
        *self.cum.last().unwrap_or(&0.0)
    }

    /// The samples.
    pub fn points(&self) -> &[Point2] {
        &self.points
    }

    /// Cumulative polyline length at each sample.
    pub fn cumulative(&self) -> &[f64] {
        &self.cum
    }

    /// The point at polyline arc length `s` (clamped to `[0, length]`) on the interpolant; the
    /// end points are the first and last samples exactly.
    pub fn eval(&self, s: f64) -> Point2 {
        let n = self.points.len();
        if s <= 0.0 {
            return self.points[0];
        }
        if s >= self.length() {
            return self.points[n - 1];
        }
        let i = match self
            .cum
            .binary_search_by(|c| c.partial_cmp(&s).unwrap_or(std::cmp::Ordering::Less))
        {
            Ok(i) => return self.points[i],
            Err(i) => i - 1,
        };
        let h = self.cum[i + 1] - self.cum[i];
        let u = (s - self.cum[i]) / h;
        let (p0, p1) = (self.points[i], self.points[i + 1]);
        let p = if n < 3 {
            p0 + (p1 - p0) * u
        } else {
            let (m0, m1) = (self.t_out[i].coords * h, self.t_in[i + 1].coords * h);
            let (u2, u3) = (u * u, u * u * u);
            let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
            let h10 = u3 - 2.0 * u2 + u;
            let h01 = -2.0 * u3 + 3.0 * u2;
            let h11 = u3 - u2;
            Point2::from(p0.coords * h00 + m0 * h10 + p1.coords * h01 + m1 * h11)
        };
        // The axis is a hard boundary: an interpolant never crosses it.
        Point2::new(p.x.max(0.0), p.y)
    }
}

/// A boundary between two sides (tissue names, `outside` or `axis`).
#[derive(Clone, Debug, PartialEq)]
pub struct DomainChain {
    /// Side on the left walking from the first to the last sample.
    pub left: Side,
    /// Side on the right.
    pub right: Side,
    /// The geometry.
    pub curve: Curve,
}

impl DomainChain {
    /// Whether the chain lies on the axis (`r = 0`).
    pub fn on_axis(&self) -> bool {
        self.left == Side::Axis || self.right == Side::Axis
    }
}

/// One tissue: a loop of chains, each walked forward (`false`) or backward (`true`).
#[derive(Clone, Debug, PartialEq)]
pub struct DomainTissue {
    /// Name.
    pub name: TissueName,
    /// The loop, `(chain index, reversed)`.
    pub chains: Vec<(usize, bool)>,
    /// Reference volume of the solid of revolution (Pappus), mm³.
    pub volume_mm3: f64,
    /// Reference area of the region, mm².
    pub area_mm2: f64,
}

/// Tissue regions bounded by shared chains, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Domain {
    /// Tissues, in model order.
    pub tissues: Vec<DomainTissue>,
    /// Chains.
    pub chains: Vec<DomainChain>,
}

/// Largest relative difference between a tissue's `region` area and the area its chains bound
/// that [`Domain::from_model`] accepts: the two are the same polygon in a model eyeforge wrote,
/// up to the rounding of its JSON numbers.
pub const REGION_AREA_TOLERANCE: f64 = 1e-3;

/// Tissues a model must have for the named boundaries of an eye mesh.
pub const REQUIRED_TISSUES: [Tissue; 2] = [Tissue::Cornea, Tissue::Sclera];

fn bad(msg: impl Into<String>) -> MeshError {
    MeshError::BadDomain(msg.into())
}

impl Domain {
    /// The domain of a model (validated, see the module documentation); the tissues of
    /// [`REQUIRED_TISSUES`] must be present.
    ///
    /// # Errors
    /// [`MeshError::BadDomain`] naming the tissue or chain and what is wrong.
    pub fn from_model(model: &Model) -> Result<Self, MeshError> {
        for name in REQUIRED_TISSUES {
            if model.tissue(name.name()).is_none() {
                return Err(bad(format!("the model has no `{name}` tissue")));
            }
        }
        Self::of_model(model)
    }

    /// The domain of a model with any set of tissues: the validation every command that reads
    /// a model.json shares (names unique and not reserved, chains bordering tissues that
    /// exist, samples finite at r ≥ 0, each region the one its chains bound).
    ///
    /// # Errors
    /// [`MeshError::BadDomain`] naming the tissue or chain and what is wrong.
    pub fn of_model(model: &Model) -> Result<Self, MeshError> {
        let mut chains = Vec::with_capacity(model.chains.len());
        for (i, c) in model.chains.iter().enumerate() {
            if c.id != i {
                return Err(bad(format!("chain {i} has id {}", c.id)));
            }
            chains.push((c.left.clone(), c.right.clone(), c.samples.clone()));
        }
        let tissues = model
            .tissues
            .iter()
            .map(|t| {
                (
                    t.name.clone(),
                    t.chains.iter().map(|r| (r.chain, r.reversed)).collect(),
                    Some((t.volume_mm3, t.area_mm2)),
                )
            })
            .collect();
        let domain = Self::new(tissues, chains)?;
        // The mesh is made from the chains; a region that says otherwise (edited by hand, or
        // from another model) would be silently ignored.
        for (t, dt) in model.tissues.iter().zip(&domain.tissues) {
            let from_chains = eyeforge_core::signed_area(&domain.loop_polygon(dt));
            let region = eyeforge_core::signed_area(&t.region).abs();
            if (region - from_chains).abs() > REGION_AREA_TOLERANCE * from_chains + 1e-6 {
                return Err(bad(format!(
                    "tissue `{}`: its region ({region:.4} mm²) is not the region its chains bound ({from_chains:.4} mm²); the mesh is made from the chains, so both must describe the same region (write the model again with `eyeforge build`, or edit both)",
                    t.name
                )));
            }
        }
        Ok(domain)
    }

    /// The closed polygon of tissue `t`: its chains' samples in loop order, each junction once.
    pub fn loop_polygon(&self, t: &DomainTissue) -> Vec<Point2> {
        let mut poly = Vec::new();
        for &(c, rev) in &t.chains {
            let mut seq: Vec<Point2> = self.chains[c].curve.points().to_vec();
            if rev {
                seq.reverse();
            }
            seq.pop();
            poly.extend(seq);
        }
        poly
    }

    /// A domain from raw parts: tissues `(name, loop of (chain, reversed), reference
    /// (volume, area) or None to compute them by Pappus)` and chains `(left, right, samples)`.
    ///
    /// # Errors
    /// [`MeshError::BadDomain`] as [`Domain::from_model`] (without the required tissues).
    #[allow(clippy::type_complexity)]
    pub fn new(
        tissues: Vec<(TissueName, Vec<(usize, bool)>, Option<(f64, f64)>)>,
        chains: Vec<(Side, Side, Vec<Point2>)>,
    ) -> Result<Self, MeshError> {
        if tissues.is_empty() {
            return Err(bad("the model has no tissues"));
        }
        let mut names: BTreeMap<&str, usize> = BTreeMap::new();
        for (k, (n, _, _)) in tissues.iter().enumerate() {
            if n == "outside" || n == "axis" || n.is_empty() {
                return Err(bad(format!("tissue {k} has the reserved name `{n}`")));
            }
            if names.insert(n.as_str(), k).is_some() {
                return Err(bad(format!("tissue `{n}` appears twice")));
            }
        }
        let mut out_chains = Vec::with_capacity(chains.len());
        for (i, (l, r, s)) in chains.iter().enumerate() {
            for side in [l, r] {
                let known = side.tissue().is_none_or(|t| names.contains_key(t.as_str()));
                if side == &Side::Cut || !known {
                    return Err(bad(format!(
                        "chain {i} borders tissue `{side}`, which is missing from the tissues"
                    )));
                }
            }
            if l == r {
                return Err(bad(format!("chain {i} has `{l}` on both sides")));
            }
            if s.len() < 2 {
                return Err(bad(format!("chain {i} has {} sample(s), needs 2", s.len())));
            }
            for (k, p) in s.iter().enumerate() {
                if !(p.x.is_finite() && p.y.is_finite()) {
                    return Err(bad(format!("chain {i}: sample {k} is not finite")));
                }
                if p.x < 0.0 {
                    return Err(bad(format!(
                        "chain {i}: sample {k} has r = {} < 0 (regions lie in r >= 0)",
                        p.x
                    )));
                }
                if k > 0 && s[k - 1] == *p {
                    return Err(bad(format!(
                        "chain {i}: samples {} and {k} coincide",
                        k - 1
                    )));
                }
            }
            let axis = *l == Side::Axis || *r == Side::Axis;
            if axis && s.iter().any(|p| p.x != 0.0) {
                return Err(bad(format!("chain {i} borders the axis but leaves r = 0")));
            }
            out_chains.push(DomainChain {
                left: l.clone(),
                right: r.clone(),
                curve: Curve::new(s.clone()),
            });
        }
        // Each chain side naming a tissue is used exactly once by it, on that side.
        let mut uses: HashMap<(usize, bool), usize> = HashMap::new();
        let mut out_tissues = Vec::with_capacity(tissues.len());
        for (name, loop_, reference) in &tissues {
            if loop_.is_empty() {
                return Err(bad(format!("tissue `{name}` has no boundary chains")));
            }
            let mut poly: Vec<Point2> = Vec::new();
            for (k, &(c, rev)) in loop_.iter().enumerate() {
                let Some(ch) = out_chains.get(c) else {
                    return Err(bad(format!(
                        "tissue `{name}` refers to chain {c}, which does not exist"
                    )));
                };
                let side = if rev { &ch.right } else { &ch.left };
                if side != name {
                    return Err(bad(format!(
                        "tissue `{name}`: chain {c} has `{side}` on the tissue's side"
                    )));
                }
                *uses.entry((c, rev)).or_default() += 1;
                let pts = ch.curve.points();
                let (a, b) = if rev {
                    (pts[pts.len() - 1], pts[0])
                } else {
                    (pts[0], pts[pts.len() - 1])
                };
                let (nc, nrev) = loop_[(k + 1) % loop_.len()];
                let next = out_chains.get(nc).map(|n| {
                    let p = n.curve.points();
                    if nrev {
                        p[p.len() - 1]
                    } else {
                        p[0]
                    }
                });
                if next != Some(b) {
                    return Err(bad(format!(
                        "tissue `{name}` is open: chain {c} ends at ({:.4}, {:.4}) but the next chain does not start there",
                        b.x, b.y
                    )));
                }
                let _ = a;
                let mut seq: Vec<Point2> = pts.to_vec();
                if rev {
                    seq.reverse();
                }
                seq.pop();
                poly.extend(seq);
            }
            if poly.len() < 3 {
                return Err(bad(format!("tissue `{name}` has fewer than 3 vertices")));
            }
            let area = eyeforge_core::signed_area(&poly);
            if !(area > 0.0) {
                return Err(bad(format!(
                    "tissue `{name}` is not counter-clockwise in (r, z) (signed area {area:.4e} mm²)"
                )));
            }
            let (volume_mm3, area_mm2) =
                reference.unwrap_or((eyeforge_geometry::pappus_volume(&poly).abs(), area));
            out_tissues.push(DomainTissue {
                name: name.clone(),
                chains: loop_.clone(),
                volume_mm3,
                area_mm2,
            });
        }
        for (i, ch) in out_chains.iter().enumerate() {
            for (rev, side) in [(false, &ch.left), (true, &ch.right)] {
                let n = uses.get(&(i, rev)).copied().unwrap_or(0);
                let expected = usize::from(side.tissue().is_some());
                if n != expected {
                    return Err(bad(format!(
                        "chain {i} is used {n} time(s) by tissue `{side}`, expected {expected}"
                    )));
                }
            }
        }
        check_crossings(&out_chains)?;
        Ok(Self {
            tissues: out_tissues,
            chains: out_chains,
        })
    }

    /// A one-tissue domain from a closed counter-clockwise polygon: maximal runs of edges on
    /// the axis become `axis` chains, the other runs `outside` chains.
    ///
    /// # Errors
    /// As [`Domain::new`].
    pub fn from_polygon(name: &str, poly: &[Point2]) -> Result<Self, MeshError> {
        let n = poly.len();
        if n < 3 {
            return Err(bad(format!("tissue `{name}` has fewer than 3 vertices")));
        }
        let on_axis = |i: usize| poly[i].x == 0.0 && poly[(i + 1) % n].x == 0.0;
        // Start at a vertex where the edge kind changes (or 0 when all edges are alike).
        let start = (0..n)
            .find(|&i| on_axis(i) != on_axis((i + n - 1) % n))
            .unwrap_or(0);
        let mut chains = Vec::new();
        let mut refs = Vec::new();
        let mut i = 0;
        while i < n {
            let e = (start + i) % n;
            let kind = on_axis(e);
            let mut pts = vec![poly[e]];
            let mut j = i;
            while j < n && on_axis((start + j) % n) == kind {
                pts.push(poly[(start + j + 1) % n]);
                j += 1;
            }
            refs.push((chains.len(), false));
            chains.push((
                Side::from(name),
                if kind { Side::Axis } else { Side::Outside },
                pts,
            ));
            i = j;
        }
        Self::new(vec![(name.into(), refs, None)], chains)
    }

    /// The index of tissue `name`.
    pub fn tissue_index(&self, name: &str) -> Option<usize> {
        self.tissues.iter().position(|t| t.name == name)
    }

    /// The largest distance of any sample from the axis, mm.
    pub fn max_radius(&self) -> f64 {
        self.chains
            .iter()
            .flat_map(|c| c.curve.points().iter().map(|p| p.x))
            .fold(0.0, f64::max)
    }
}

/// Errors when two segments of different chains (or non-adjacent segments of one chain)
/// intersect anywhere but at shared end points. Uniform-grid bucketing, O(n) expected.
fn check_crossings(chains: &[DomainChain]) -> Result<(), MeshError> {
    struct Seg {
        a: Point2,
        b: Point2,
        chain: usize,
        k: usize,
    }
    let mut segs = Vec::new();
    for (c, ch) in chains.iter().enumerate() {
        let p = ch.curve.points();
        for k in 0..p.len() - 1 {
            segs.push(Seg {
                a: p[k],
                b: p[k + 1],
                chain: c,
                k,
            });
        }
    }
    let (mut lo, mut hi) = (
        Point2::new(f64::MAX, f64::MAX),
        Point2::new(f64::MIN, f64::MIN),
    );
    let mut total = 0.0;
    for s in &segs {
        for p in [s.a, s.b] {
            lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        total += (s.b - s.a).norm();
    }
    let cell = (total / segs.len().max(1) as f64 * 2.0).max(1e-9);
    let nx = (((hi.x - lo.x) / cell).ceil() as usize).clamp(1, 4096);
    let ny = (((hi.y - lo.y) / cell).ceil() as usize).clamp(1, 4096);
    let cx = |x: f64| (((x - lo.x) / (hi.x - lo.x).max(1e-300)) * nx as f64) as usize;
    let cy = |y: f64| (((y - lo.y) / (hi.y - lo.y).max(1e-300)) * ny as f64) as usize;
    let mut grid: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (i, s) in segs.iter().enumerate() {
        let (x0, x1) = (
            cx(s.a.x.min(s.b.x)).min(nx - 1),
            cx(s.a.x.max(s.b.x)).min(nx - 1),
        );
        let (y0, y1) = (
            cy(s.a.y.min(s.b.y)).min(ny - 1),
            cy(s.a.y.max(s.b.y)).min(ny - 1),
        );
        for x in x0..=x1 {
            for y in y0..=y1 {
                grid.entry((x, y)).or_default().push(i);
            }
        }
    }
    let orient = |a: Point2, b: Point2, c: Point2| (b - a).perp(&(c - a));
    for bucket in grid.values() {
        for (u, &i) in bucket.iter().enumerate() {
            for &j in &bucket[u + 1..] {
                let (s, t) = (&segs[i], &segs[j]);
                if s.chain == t.chain && s.k.abs_diff(t.k) <= 1 {
                    // Neighbours share a vertex; they only fail if they fold back.
                    if s.k.abs_diff(t.k) == 1 {
                        let (p, q) = if s.k < t.k { (s, t) } else { (t, s) };
                        let d1 = p.b - p.a;
                        let d2 = q.b - q.a;
                        if d1.perp(&d2) == 0.0 && d1.dot(&d2) < 0.0 {
                            return Err(bad(format!(
                                "chain {} folds back on itself at ({:.4}, {:.4})",
                                s.chain, p.b.x, p.b.y
                            )));
                        }
                    }
                    continue;
                }
                let shared = [s.a, s.b].iter().any(|p| *p == t.a || *p == t.b);
                let d1 = orient(s.a, s.b, t.a);
                let d2 = orient(s.a, s.b, t.b);
                let d3 = orient(t.a, t.b, s.a);
                let d4 = orient(t.a, t.b, s.b);
                let proper = ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
                    && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0));
                let on = |o: f64, p: Point2, a: Point2, b: Point2| {
                    o == 0.0
                        && p.x >= a.x.min(b.x)
                        && p.x <= a.x.max(b.x)
                        && p.y >= a.y.min(b.y)
                        && p.y <= a.y.max(b.y)
                };
                let touching = on(d1, t.a, s.a, s.b)
                    || on(d2, t.b, s.a, s.b)
                    || on(d3, s.a, t.a, t.b)
                    || on(d4, s.b, t.a, t.b);
                if proper || (touching && !shared) {
                    let p = s.a;
                    return Err(bad(format!(
                        "chains {} and {} cross or touch near ({:.4}, {:.4}): regions overlap",
                        s.chain, t.chain, p.x, p.y
                    )));
                }
                if shared && touching {
                    // Sharing an end point is fine unless the segments overlap collinearly.
                    let col = d1 == 0.0 && d2 == 0.0;
                    if col {
                        let dir = s.b - s.a;
                        let proj = |p: Point2| (p - s.a).dot(&dir) / dir.norm_squared();
                        let (u0, u1) = (proj(t.a), proj(t.b));
                        let (m0, m1) = (u0.min(u1), u0.max(u1));
                        if m1 > 1e-12 && m0 < 1.0 - 1e-12 && (m1 - m0) > 1e-12 {
                            let overlap = m0.max(0.0) < m1.min(1.0) - 1e-12;
                            if overlap {
                                return Err(bad(format!(
                                    "chains {} and {} overlap near ({:.4}, {:.4})",
                                    s.chain, t.chain, s.a.x, s.a.y
                                )));
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_passes_through_samples_and_is_smooth_on_a_circle() {
        let pts: Vec<Point2> = (0..=20)
            .map(|k| {
                let a = std::f64::consts::PI * k as f64 / 20.0;
                Point2::new(a.sin() * 5.0, -a.cos() * 5.0)
            })
            .collect();
        let c = Curve::new(pts.clone());
        for (k, p) in pts.iter().enumerate() {
            assert_eq!(c.eval(c.cumulative()[k]), *p);
        }
        // Midpoints of the arcs: the interpolant is much closer to the circle than the chord.
        let mut worst: f64 = 0.0;
        for k in 0..20 {
            let s = 0.5 * (c.cumulative()[k] + c.cumulative()[k + 1]);
            worst = worst.max((c.eval(s).coords.norm() - 5.0).abs());
        }
        let chord_err = 5.0 * (1.0 - (std::f64::consts::PI / 40.0).cos());
        assert!(worst < chord_err / 20.0, "{worst} vs chord {chord_err}");
    }

    #[test]
    fn polygon_domain_and_validation() {
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        let d = Domain::from_polygon("t", &sq).unwrap();
        assert_eq!(d.chains.len(), 2);
        assert!((d.tissues[0].volume_mm3 - std::f64::consts::PI).abs() < 1e-12);
        // Clockwise is rejected.
        let mut cw = sq.to_vec();
        cw.reverse();
        assert!(Domain::from_polygon("t", &cw).is_err());
        // A bow tie crosses itself.
        let bow = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0),
        ];
        assert!(Domain::from_polygon("t", &bow).is_err());
    }
}
