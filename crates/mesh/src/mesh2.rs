//! 2D axisymmetric mesh of the meridional half-section: chain discretisation with a local
//! size, constrained Delaunay triangulation and Ruppert/Chew refinement per tissue (the
//! `spade` crate), conforming interfaces, linear or quadratic triangles.
//!
//! # Algorithm
//!
//! 1. **Size on the boundary.** Every chain sample gets a target spacing
//!    `h = min(global size, size of the tissues on both sides, t / N)` where `t` is the local
//!    thickness of a thin tissue (cornea, sclera, iris by default) on either side and `N` the
//!    number of layers, and at most `√(8 ε / κ)` where the chain's curvature is `κ` (chord error
//!    `ε`, 1 % of the size by default). The thickness at a boundary point `p` of a tissue is the distance to
//!    the nearest point `q` of the same tissue's boundary that is "across" it: one whose
//!    distance along the boundary exceeds `1.6 |p − q|` (a convex corner of angle ≥ 90°
//!    gives at most `√2`, so neighbours around corners are never taken for the opposite
//!    side). The spacing is limited to grow by at most `grading` per unit length along the
//!    chain (a Lipschitz envelope, two sweeps), and the end points (junctions) take the
//!    smallest target of every chain that meets there.
//! 2. **Nodes on the chains.** Nodes are equidistributed in `∫ ds / h(s)` along each chain
//!    and placed on the chain's smooth interpolant ([`crate::domain::Curve`]); a chain is
//!    discretised once, so the two tissues sharing it share its nodes bit for bit, and axis
//!    chains stay on `r = 0`.
//! 3. **Triangulation.** Each tissue's loop of chain nodes is the constraint polygon of a CDT
//!    refined with a minimum angle and a maximum area (that of the equilateral triangle of
//!    the tissue's size) while keeping the constraint edges (Ruppert 1995; Chew 1989;
//!    Shewchuk 2002 — spade's `refine`). Constraint edges are never split, so every interface
//!    keeps exactly the nodes of step 2 and the tissues conform without a global
//!    triangulation; tissues are meshed in parallel.
//! 4. **Quadratic triangles.** Mid-side nodes of chain edges lie on the chain's interpolant
//!    at the mid arc length; interior mid-side nodes at the straight midpoint.
//!
//! Input angles below the minimum angle (wedge tips of the iris, the limbus) cannot be
//! improved while keeping the boundary; the quality report shows them.

use std::collections::HashMap;

use eyeforge_core::{Point2, Side, Tissue, TissueName};
use rayon::prelude::*;
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, HasPosition, RefinementParameters, Triangulation,
};

use crate::domain::Domain;
use crate::types::{boundary_name, Boundary, CellBlock, CellKind, Face, Mesh};
use crate::MeshError;

/// Options of the 2D mesher.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh2Options {
    /// Global element size, mm.
    pub size: f64,
    /// Per-tissue sizes, mm (each at most the global size in effect).
    pub tissue_size: Vec<(String, f64)>,
    /// Minimum triangle angle of the refinement, degrees.
    pub min_angle_deg: f64,
    /// Elements through the thickness of thin tissues.
    pub layers: usize,
    /// Tissues the thickness rule applies to.
    pub thin_tissues: Vec<TissueName>,
    /// Largest growth of the spacing per unit length along a chain.
    pub grading: f64,
    /// Largest chord error (sagitta) of a boundary edge, as a fraction of `size`: the spacing
    /// at a sample of curvature `κ` is at most `√(8 ε / κ)`.
    pub chord_tolerance: f64,
    /// Polynomial order, 1 or 2.
    pub order: usize,
    /// Element limit (checked on an estimate before triangulating).
    pub max_elements: usize,
}

impl Default for Mesh2Options {
    fn default() -> Self {
        Self {
            size: 0.5,
            tissue_size: Vec::new(),
            min_angle_deg: 25.0,
            layers: 3,
            thin_tissues: [Tissue::Cornea, Tissue::Sclera, Tissue::Iris]
                .map(TissueName::from)
                .to_vec(),
            grading: 0.3,
            chord_tolerance: 0.01,
            order: 1,
            max_elements: 20_000_000,
        }
    }
}

impl Mesh2Options {
    /// Checks the values.
    ///
    /// # Errors
    /// [`MeshError::BadOption`] naming the option.
    pub fn validate(&self, domain: Option<&Domain>) -> Result<(), MeshError> {
        let opt = |name: &str, why: String| MeshError::BadOption {
            option: name.into(),
            why,
        };
        if !(self.size.is_finite() && self.size > 0.0) {
            return Err(opt(
                "size",
                format!("{} must be a finite size > 0 mm", self.size),
            ));
        }
        for (n, s) in &self.tissue_size {
            if !(s.is_finite() && *s > 0.0) {
                return Err(opt("tissue-size", format!("{n}={s} must be > 0 mm")));
            }
            if let Some(d) = domain {
                if d.tissue_index(n).is_none() {
                    let known: Vec<&str> = d.tissues.iter().map(|t| t.name.as_str()).collect();
                    return Err(opt(
                        "tissue-size",
                        format!(
                            "no tissue `{n}` in the model (tissues: {})",
                            known.join(", ")
                        ),
                    ));
                }
            }
        }
        if !(self.min_angle_deg.is_finite()
            && self.min_angle_deg >= 0.0
            && self.min_angle_deg <= 33.0)
        {
            return Err(opt(
                "min-angle",
                format!(
                    "{} must be between 0 and 33 degrees (Delaunay refinement does not terminate much above 30)",
                    self.min_angle_deg
                ),
            ));
        }
        if self.layers == 0 || self.layers > 100 {
            return Err(opt("layers", format!("{} must be 1..=100", self.layers)));
        }
        if !(self.chord_tolerance.is_finite() && self.chord_tolerance > 0.0) {
            return Err(opt(
                "chord-tolerance",
                format!("{} must be > 0", self.chord_tolerance),
            ));
        }
        if !(self.grading.is_finite() && self.grading > 0.0) {
            return Err(opt("grading", format!("{} must be > 0", self.grading)));
        }
        if self.order != 1 && self.order != 2 {
            return Err(opt("order", format!("{} must be 1 or 2", self.order)));
        }
        if self.max_elements == 0 {
            return Err(opt("max-elements", "must be at least 1".into()));
        }
        Ok(())
    }

    fn tissue_h(&self, name: &str) -> f64 {
        self.tissue_size
            .iter()
            .filter(|(n, _)| n == name)
            .map(|(_, s)| *s)
            .fold(self.size, f64::min)
    }
}

/// The chains discretised for meshing: node positions and their arc lengths per chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Discretisation {
    /// Per chain: `(arc length, point)` of each node, first and last the chain's ends.
    pub chains: Vec<Vec<(f64, Point2)>>,
}

/// Largest loop whose thickness [`loop_thickness`] computes vertex by vertex (all pairs); a
/// longer loop is resampled to this many points first.
const MAX_THICKNESS_POINTS: usize = 4096;

/// Local thickness at every vertex of a closed loop (module documentation, step 1).
///
/// The search is over all pairs of vertices, so a loop of more than [`MAX_THICKNESS_POINTS`]
/// (a model.json with a chain sampled far more densely than the mesh needs) is resampled to
/// that many points evenly in arc length, and each vertex takes the thickness of the resampled
/// point nearest it in arc length: quadratic time in a bounded count instead of the vertex
/// count (a 40 000-sample chain took 2.4 s, and the time grew fourfold with each doubling).
fn loop_thickness(pts: &[Point2]) -> Vec<f64> {
    let n = pts.len();
    let mut cum = vec![0.0; n + 1];
    for i in 0..n {
        cum[i + 1] = cum[i] + (pts[(i + 1) % n] - pts[i]).norm();
    }
    let total = cum[n];
    if n > MAX_THICKNESS_POINTS && total > 0.0 {
        let m = MAX_THICKNESS_POINTS;
        let mut coarse = Vec::with_capacity(m);
        let mut seg = 0;
        for k in 0..m {
            let s = total * k as f64 / m as f64;
            while seg + 1 < n && cum[seg + 1] < s {
                seg += 1;
            }
            let len = cum[seg + 1] - cum[seg];
            let t = if len > 0.0 { (s - cum[seg]) / len } else { 0.0 };
            let (a, b) = (pts[seg], pts[(seg + 1) % n]);
            coarse.push(a + (b - a) * t);
        }
        let th = loop_thickness(&coarse);
        return (0..n)
            .map(|i| th[((cum[i] / total * m as f64).round() as usize) % m])
            .collect();
    }
    (0..n)
        .into_par_iter()
        .map(|i| {
            let mut best = f64::INFINITY;
            for j in 0..n {
                if i == j {
                    continue;
                }
                let d = (pts[j] - pts[i]).norm();
                if d >= best {
                    continue;
                }
                let a = (cum[i] - cum[j]).abs();
                let arc = a.min(total - a);
                if arc > 1.6 * d {
                    best = d;
                }
            }
            best
        })
        .collect()
}

/// Discretises every chain of `domain` with the local size of the module documentation.
pub fn discretise(domain: &Domain, opt: &Mesh2Options) -> Discretisation {
    let nc = domain.chains.len();
    // Raw targets per chain sample.
    let mut target: Vec<Vec<f64>> = domain
        .chains
        .iter()
        .map(|c| {
            let mut h = opt.size;
            for side in [&c.left, &c.right] {
                if let Some(t) = side.tissue() {
                    h = h.min(opt.tissue_h(t));
                }
            }
            // Chord error: h ≤ √(8 ε / κ) with κ the turning angle over the mean adjacent
            // segment length (corners excluded: they are nodes).
            let p = c.curve.points();
            let eps = opt.chord_tolerance * opt.size;
            let mut t = vec![h; p.len()];
            for i in 1..p.len().saturating_sub(1) {
                if c.curve.is_corner(i) {
                    continue;
                }
                let (a, b) = (p[i] - p[i - 1], p[i + 1] - p[i]);
                let turn = a.perp(&b).atan2(a.dot(&b)).abs();
                let kappa = turn / (0.5 * (a.norm() + b.norm()));
                if kappa > 0.0 {
                    t[i] = t[i].min((8.0 * eps / kappa).sqrt());
                }
            }
            t
        })
        .collect();
    let floor = opt.size.min(1.0) * 1e-3;
    for t in &domain.tissues {
        // Thin tissues get `layers` elements through their thickness, every other tissue at
        // least one (so narrow gaps such as the chamber angle are not spanned by one sliver).
        let layers = if opt.thin_tissues.contains(&t.name) {
            opt.layers
        } else {
            1
        };
        let mut pts = Vec::new();
        let mut owner = Vec::new();
        for &(c, rev) in &t.chains {
            let p = domain.chains[c].curve.points();
            let m = p.len();
            for k in 0..m - 1 {
                let k = if rev { m - 1 - k } else { k };
                pts.push(p[k]);
                owner.push((c, k));
            }
        }
        let th = loop_thickness(&pts);
        // Chains that cross the layer (its axis edge, the limbus, the iris root) are about as
        // long as the layer is thick: they get `layers` elements along them.
        let mut finite: Vec<f64> = th.iter().copied().filter(|t| t.is_finite()).collect();
        finite.sort_by(|a, b| a.total_cmp(b));
        if let Some(&median) = finite.get(finite.len() / 2) {
            for &(c, _) in &t.chains {
                let len = domain.chains[c].curve.length();
                if len < 2.0 * median {
                    let h = (len / layers as f64).max(floor);
                    for x in target[c].iter_mut() {
                        *x = x.min(h);
                    }
                }
            }
        }
        for (i, &(c, k)) in owner.iter().enumerate() {
            if th[i].is_finite() {
                let h = (th[i] / layers as f64).max(floor);
                target[c][k] = target[c][k].min(h);
            }
        }
        // Last sample of each chain (dropped in the loop) takes the next chain's first.
        for (c, _) in &t.chains {
            let m = target[*c].len();
            let (a, b) = (target[*c][m - 2], target[*c][m - 1]);
            target[*c][m - 1] = a.min(b);
        }
    }
    // Junction sizes: the smallest target of any chain end there.
    let key = |p: Point2| (p.x.to_bits(), p.y.to_bits());
    let mut junction: HashMap<(u64, u64), f64> = HashMap::new();
    for (c, ch) in domain.chains.iter().enumerate() {
        let p = ch.curve.points();
        for (k, q) in [(0, p[0]), (p.len() - 1, p[p.len() - 1])] {
            let e = junction.entry(key(q)).or_insert(f64::INFINITY);
            *e = e.min(target[c][k]);
        }
    }
    let chains = (0..nc)
        .into_par_iter()
        .map(|c| {
            let ch = &domain.chains[c];
            let p = ch.curve.points();
            let cum = ch.curve.cumulative();
            let m = p.len();
            let mut h = target[c].clone();
            h[0] = h[0].min(junction[&key(p[0])]);
            h[m - 1] = h[m - 1].min(junction[&key(p[m - 1])]);
            // Lipschitz envelope: h_i <= h_j + g |s_i - s_j|.
            for i in 1..m {
                h[i] = h[i].min(h[i - 1] + opt.grading * (cum[i] - cum[i - 1]));
            }
            for i in (0..m - 1).rev() {
                h[i] = h[i].min(h[i + 1] + opt.grading * (cum[i + 1] - cum[i]));
            }
            // ∫ ds / h by the trapezoidal rule.
            let mut w = vec![0.0; m];
            for i in 1..m {
                w[i] = w[i - 1] + 0.5 * (cum[i] - cum[i - 1]) * (1.0 / h[i - 1] + 1.0 / h[i]);
            }
            // Corners of the chain are nodes: equidistribute between consecutive corners.
            // A corner closer than half the local spacing to the previous node or the chain's
            // end is not kept (the chain's curve stays sharp there, the nodes round it off).
            let mut breaks = vec![0usize];
            for i in 1..m - 1 {
                let last = *breaks.last().unwrap();
                if ch.curve.is_corner(i)
                    && cum[i] - cum[last] >= 0.5 * h[i]
                    && cum[m - 1] - cum[i] >= 0.5 * h[i]
                {
                    breaks.push(i);
                }
            }
            breaks.push(m - 1);
            let mut out = Vec::new();
            out.push((0.0, p[0]));
            for pair in breaks.windows(2) {
                let (i0, i1) = (pair[0], pair[1]);
                let total = w[i1] - w[i0];
                let n = (total.round() as usize).max(1);
                let mut j = i0;
                for k in 1..n {
                    let target = w[i0] + total * k as f64 / n as f64;
                    while w[j + 1] < target {
                        j += 1;
                    }
                    let f = (target - w[j]) / (w[j + 1] - w[j]);
                    let s = cum[j] + f * (cum[j + 1] - cum[j]);
                    let q = ch.curve.eval(s);
                    let q = if ch.on_axis() {
                        Point2::new(0.0, q.y)
                    } else {
                        q
                    };
                    out.push((s, q));
                }
                out.push((cum[i1], p[i1]));
            }
            out
        })
        .collect();
    Discretisation { chains }
}

/// A lower bound on the triangles of any 2D mesh of `domain` under `opt`, from the areas
/// alone (no discretisation): per tissue, its area over that of an equilateral triangle of
/// 1.5 × its size (no triangle whose edges are all at most that long is larger). For the
/// element limit before [`discretise`], whose boundary samples a size far below the model's
/// scale would not fit in memory.
pub fn min_triangles(domain: &Domain, opt: &Mesh2Options) -> f64 {
    domain
        .tissues
        .iter()
        .map(|t| {
            let h = 1.5 * opt.tissue_h(&t.name);
            t.area_mm2 / (0.25 * 3f64.sqrt() * h * h)
        })
        .sum()
}

/// Boundary samples (a lower bound) beyond which [`discretise`] is not attempted.
const MAX_BOUNDARY_SAMPLES: f64 = 5e7;

/// [`MeshError::TooFine`] when the asked sizes are far below the model's scale, checked
/// before [`discretise`] (whose boundary samples might not fit in memory): when even
/// [`min_triangles`] × `per_triangle` (the elements each triangle becomes: 1 in 2D,
/// segments × elements per prism in 3D) exceeds 100 × `limit`, or the chains' length over the
/// smallest size exceeds 5 × 10⁷ samples. Closer to the limit, the estimate after the
/// discretisation decides ([`MeshError::TooLarge`]).
///
/// # Errors
/// As above.
pub fn check_min_elements(
    domain: &Domain,
    opt: &Mesh2Options,
    per_triangle: f64,
    limit: usize,
) -> Result<(), MeshError> {
    let est = min_triangles(domain, opt) * per_triangle;
    let h_min = domain
        .tissues
        .iter()
        .map(|t| opt.tissue_h(&t.name))
        .fold(opt.size, f64::min);
    let length: f64 = domain
        .chains
        .iter()
        .map(|c| {
            c.curve
                .points()
                .windows(2)
                .map(|w| (w[1] - w[0]).norm())
                .sum::<f64>()
        })
        .sum();
    if est > 100.0 * limit as f64 || length / h_min > MAX_BOUNDARY_SAMPLES {
        return Err(MeshError::TooFine {
            at_least: est,
            limit: limit as u64,
        });
    }
    Ok(())
}

/// Growth of the refined triangles' size per unit distance from a boundary (Ruppert's
/// refinement under the minimum angle grades from the boundary spacing to the tissue size),
/// fitted with [`ESTIMATE_AREA_FACTOR`] and [`ESTIMATE_PER_BOUNDARY_NODE`] on the five
/// schematic eyes at 0.2–2 mm (docs/meshing.md: within 3 % there and on the demo model).
const ESTIMATE_GRADING: f64 = 1.45;
/// Triangles per equilateral-triangle area (refined triangles are smaller than the bound).
const ESTIMATE_AREA_FACTOR: f64 = 1.5;
/// Triangles per boundary node beyond the area's count.
const ESTIMATE_PER_BOUNDARY_NODE: f64 = 0.2;

/// Estimated number of triangles of the 2D mesh (before triangulating), per tissue: its
/// boundary's `nb` nodes of mean spacing `s` (perimeter `P = nb·s`), the size growing as
/// `s + g·d` with the distance `d` from the boundary up to the tissue size `h`, over a band
/// no deeper than half the tissue's mean thickness `2A/P`. The band holds
/// `P/(0.433 g)·(1/s − 1/(s + g·D))` equilateral triangles of the local size, the rest of
/// the area `A − P·D` those of size `h`.
pub fn estimate_triangles(domain: &Domain, disc: &Discretisation, opt: &Mesh2Options) -> f64 {
    const EQUILATERAL: f64 = 0.433; // area of the equilateral triangle of side 1
    domain
        .tissues
        .iter()
        .map(|t| {
            let h = opt.tissue_h(&t.name);
            let nb: usize = t
                .chains
                .iter()
                .map(|(c, _)| disc.chains[*c].len() - 1)
                .sum();
            let nb = nb.max(3) as f64;
            let perimeter: f64 = t
                .chains
                .iter()
                .map(|(c, _)| domain.chains[*c].curve.length())
                .sum();
            let s = (perimeter / nb).clamp(h * 1e-3, h);
            let area = t.area_mm2.max(0.0);
            let g = ESTIMATE_GRADING;
            let depth = (area / perimeter.max(f64::MIN_POSITIVE)).min((h - s) / g);
            let band = perimeter / (EQUILATERAL * g) * (1.0 / s - 1.0 / (s + g * depth));
            let rest = (area - perimeter * depth).max(0.0) / (EQUILATERAL * h * h);
            ESTIMATE_AREA_FACTOR * (band + rest) + ESTIMATE_PER_BOUNDARY_NODE * nb
        })
        .sum()
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct V(spade::Point2<f64>);

impl HasPosition for V {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.0
    }
}

impl From<spade::Point2<f64>> for V {
    fn from(p: spade::Point2<f64>) -> Self {
        V(p)
    }
}

struct TissueTri {
    /// Interior nodes (new).
    interior: Vec<Point2>,
    /// Triangles: indices < loop length are loop nodes, the rest interior nodes (offset by
    /// the loop length).
    tris: Vec<[u32; 3]>,
    complete: bool,
}

fn triangulate_tissue(
    name: &str,
    loop_pts: &[Point2],
    h: f64,
    min_angle: f64,
) -> Result<TissueTri, MeshError> {
    let n = loop_pts.len();
    let verts: Vec<V> = loop_pts
        .iter()
        .map(|p| V(spade::Point2::new(p.x, p.y)))
        .collect();
    let edges: Vec<[usize; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
    let mut conflict = false;
    let mut cdt: ConstrainedDelaunayTriangulation<V> =
        ConstrainedDelaunayTriangulation::try_bulk_load_cdt(verts, edges, |_| conflict = true)
            .map_err(|e| {
                MeshError::BadDomain(format!("tissue `{name}`: triangulation failed: {e:?}"))
            })?;
    if conflict || cdt.num_vertices() != n {
        return Err(MeshError::BadDomain(format!(
            "tissue `{name}`: its boundary touches itself after discretisation (a region thinner than the element size allows?); try a smaller --size"
        )));
    }
    let area = 3f64.sqrt() / 4.0 * h * h;
    let region_area = eyeforge_core::signed_area(loop_pts).abs();
    let budget = ((region_area / area) * 20.0) as usize + 20 * n + 1000;
    let params = RefinementParameters::<f64>::new()
        .exclude_outer_faces(true)
        .keep_constraint_edges()
        .with_angle_limit(AngleLimit::from_deg(min_angle))
        .with_max_allowed_area(area)
        .with_min_required_area(area * 1e-6)
        .with_max_additional_vertices(budget);
    let result = cdt.refine(params);
    let excluded: std::collections::HashSet<_> = result.excluded_faces.into_iter().collect();
    if cdt.num_constraints() != n {
        return Err(MeshError::Internal(format!(
            "tissue `{name}`: refinement split a boundary edge"
        )));
    }
    let mut interior = Vec::with_capacity(cdt.num_vertices() - n);
    let mut map = vec![u32::MAX; cdt.num_vertices()];
    for (i, m) in map.iter_mut().enumerate().take(n) {
        *m = i as u32;
    }
    let mut tris = Vec::new();
    for f in cdt.inner_faces() {
        if excluded.contains(&f.fix()) {
            continue;
        }
        let vs = f.vertices();
        let mut t = [0u32; 3];
        for (k, v) in vs.iter().enumerate() {
            let i = v.fix().index();
            if map[i] == u32::MAX {
                let p = v.position();
                map[i] = (n + interior.len()) as u32;
                interior.push(Point2::new(p.x, p.y));
            }
            t[k] = map[i];
        }
        tris.push(t);
    }
    Ok(TissueTri {
        interior,
        tris,
        complete: result.refinement_complete,
    })
}

/// A 2D mesh with what the 3D revolution needs besides the [`Mesh`].
#[derive(Clone, Debug)]
pub struct Mesh2 {
    /// The mesh (nodes `(r, z, 0)`).
    pub mesh: Mesh,
    /// Corner nodes come first: `nodes[..corner_nodes]`; mid-side nodes after them.
    pub corner_nodes: usize,
    /// Per triangle, the node index of the mid-side node of edges (0,1), (1,2), (2,0)
    /// (quadratic meshes; for linear ones the same positions are computed, not stored as
    /// nodes: see [`Mesh2::edge_mid`]).
    pub tri_edges: Vec<[u32; 3]>,
    /// Mid-side positions `(r, z)` per edge index of `tri_edges`.
    pub edge_mid: Vec<[f64; 2]>,
    /// Edge end nodes per edge index.
    pub edge_nodes: Vec<[u32; 2]>,
    /// Per boundary: `(triangle, local edge)` of each face (same order as the mesh's faces).
    pub boundary_edges: Vec<Vec<(u32, u8)>>,
}

/// Meshes the half-section (module documentation).
///
/// # Errors
/// Bad options, an estimate above the element limit, or a tissue that cannot be
/// triangulated.
pub fn mesh2(domain: &Domain, opt: &Mesh2Options) -> Result<Mesh2, MeshError> {
    opt.validate(Some(domain))?;
    check_min_elements(domain, opt, 1.0, opt.max_elements)?;
    let disc = discretise(domain, opt);
    let est = estimate_triangles(domain, &disc, opt);
    if est > opt.max_elements as f64 {
        return Err(MeshError::TooLarge {
            estimate: est as u64,
            limit: opt.max_elements as u64,
        });
    }
    // Global chain nodes: junctions shared by exact coordinates.
    let key = |p: Point2| (p.x.to_bits(), p.y.to_bits());
    let mut nodes: Vec<Point2> = Vec::new();
    let mut junction: HashMap<(u64, u64), u32> = HashMap::new();
    let mut chain_ids: Vec<Vec<u32>> = Vec::with_capacity(disc.chains.len());
    for ch in &disc.chains {
        let m = ch.len();
        let mut ids = Vec::with_capacity(m);
        for (k, &(_, p)) in ch.iter().enumerate() {
            let id = if k == 0 || k == m - 1 {
                *junction.entry(key(p)).or_insert_with(|| {
                    nodes.push(p);
                    (nodes.len() - 1) as u32
                })
            } else {
                nodes.push(p);
                (nodes.len() - 1) as u32
            };
            ids.push(id);
        }
        chain_ids.push(ids);
    }
    // Curved mid-side points of chain edges.
    let mut chain_mid: HashMap<(u32, u32), Point2> = HashMap::new();
    let mut chain_of_edge: HashMap<(u32, u32), usize> = HashMap::new();
    for (c, ch) in disc.chains.iter().enumerate() {
        let ids = &chain_ids[c];
        for k in 0..ch.len() - 1 {
            let (a, b) = (ids[k], ids[k + 1]);
            let e = (a.min(b), a.max(b));
            let s = 0.5 * (ch[k].0 + ch[k + 1].0);
            let mut q = domain.chains[c].curve.eval(s);
            if domain.chains[c].on_axis() {
                q = Point2::new(0.0, q.y);
            }
            chain_mid.insert(e, q);
            chain_of_edge.insert(e, c);
        }
    }
    // Tissue loops.
    let loops: Vec<Vec<u32>> = domain
        .tissues
        .iter()
        .map(|t| {
            let mut l = Vec::new();
            for &(c, rev) in &t.chains {
                let ids = &chain_ids[c];
                let m = ids.len();
                for k in 0..m - 1 {
                    l.push(if rev { ids[m - 1 - k] } else { ids[k] });
                }
            }
            l
        })
        .collect();
    let results: Vec<Result<TissueTri, MeshError>> = domain
        .tissues
        .par_iter()
        .zip(loops.par_iter())
        .map(|(t, l)| {
            let pts: Vec<Point2> = l.iter().map(|&i| nodes[i as usize]).collect();
            triangulate_tissue(&t.name, &pts, opt.tissue_h(&t.name), opt.min_angle_deg)
        })
        .collect();
    let mut warnings = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let mut tissue_of: Vec<u16> = Vec::new();
    for (ti, r) in results.into_iter().enumerate() {
        let r = r?;
        if !r.complete {
            warnings.push(format!(
                "{}: refinement stopped at its vertex budget; some triangles may miss the angle or size target",
                domain.tissues[ti].name
            ));
        }
        let l = &loops[ti];
        let base = nodes.len() as u32;
        nodes.extend(r.interior.iter().copied());
        for t in r.tris {
            let g = t.map(|i| {
                if (i as usize) < l.len() {
                    l[i as usize]
                } else {
                    base + i - l.len() as u32
                }
            });
            // Counter-clockwise in (r, z).
            let (a, b, c) = (
                nodes[g[0] as usize],
                nodes[g[1] as usize],
                nodes[g[2] as usize],
            );
            let o = (b - a).perp(&(c - a));
            tris.push(if o > 0.0 { g } else { [g[0], g[2], g[1]] });
            tissue_of.push(ti as u16);
        }
    }
    if tris.len() > opt.max_elements {
        return Err(MeshError::TooLarge {
            estimate: tris.len() as u64,
            limit: opt.max_elements as u64,
        });
    }
    let corner_nodes = nodes.len();
    // Edges.
    let mut edge_index: HashMap<(u32, u32), u32> = HashMap::with_capacity(tris.len() * 2);
    let mut edge_nodes: Vec<[u32; 2]> = Vec::new();
    let mut tri_edges = Vec::with_capacity(tris.len());
    for t in &tris {
        let mut te = [0u32; 3];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = (a.min(b), a.max(b));
            let id = *edge_index.entry(e).or_insert_with(|| {
                edge_nodes.push([e.0, e.1]);
                (edge_nodes.len() - 1) as u32
            });
            te[k] = id;
        }
        tri_edges.push(te);
    }
    let straight: Vec<[f64; 2]> = edge_nodes
        .iter()
        .map(|&[a, b]| {
            let q = nodes[a as usize] + (nodes[b as usize] - nodes[a as usize]) * 0.5;
            [q.x, q.y]
        })
        .collect();
    let mut edge_mid: Vec<[f64; 2]> = edge_nodes
        .iter()
        .zip(&straight)
        .map(|(&[a, b], m)| chain_mid.get(&(a, b)).map_or(*m, |q| [q.x, q.y]))
        .collect();
    untangle_curved_edges(&tris, &tri_edges, &nodes, &straight, &mut edge_mid);
    // Boundaries: one per side pair, faces from the first-named side.
    let mut edge_owner: HashMap<(u32, u32), (u32, u8)> = HashMap::with_capacity(tris.len() * 3);
    for (i, t) in tris.iter().enumerate() {
        for k in 0..3 {
            // Directed edge (a, b) with triangle i on its left.
            edge_owner.insert((t[k], t[(k + 1) % 3]), (i as u32, k as u8));
        }
    }
    let mut bnames: Vec<(String, String, Side)> = Vec::new();
    let mut bedges: Vec<Vec<(u32, u8)>> = Vec::new();
    for (c, ch) in domain.chains.iter().enumerate() {
        let (name, first, second) = boundary_name(&ch.left, &ch.right);
        if first.tissue().is_none() {
            continue;
        }
        let bi = match bnames.iter().position(|b| b.0 == name) {
            Some(i) => i,
            None => {
                // The axis set gathers the axis edges of every tissue that touches it.
                let owner = if second == Side::Axis {
                    "*".to_string()
                } else {
                    first.to_string()
                };
                bnames.push((name, owner, second));
                bedges.push(Vec::new());
                bnames.len() - 1
            }
        };
        let ids = &chain_ids[c];
        for k in 0..ids.len() - 1 {
            // The first-named side is on the left when it is `left`.
            let (a, b) = if ch.left == first {
                (ids[k], ids[k + 1])
            } else {
                (ids[k + 1], ids[k])
            };
            match edge_owner.get(&(a, b)) {
                Some(&f) => bedges[bi].push(f),
                None => {
                    return Err(MeshError::Internal(format!(
                        "chain {c} edge {k} has no triangle of `{first}` on it"
                    )))
                }
            }
        }
    }
    // Quadratic nodes.
    let order2 = opt.order == 2;
    let mut all_nodes: Vec<[f64; 3]> = nodes.iter().map(|p| [p.x, p.y, 0.0]).collect();
    let conn: Vec<u32> = if order2 {
        let base = all_nodes.len() as u32;
        all_nodes.extend(edge_mid.iter().map(|m| [m[0], m[1], 0.0]));
        tris.iter()
            .zip(&tri_edges)
            .flat_map(|(t, e)| [t[0], t[1], t[2], base + e[0], base + e[1], base + e[2]])
            .collect()
    } else {
        tris.iter().flatten().copied().collect()
    };
    let kind = if order2 {
        CellKind::Tri6
    } else {
        CellKind::Tri3
    };
    let block = CellBlock {
        kind: Some(kind),
        conn,
        tissue: tissue_of,
    };
    let mut mesh = Mesh {
        dim: 2,
        nodes: all_nodes,
        blocks: vec![block],
        tissues: domain.tissues.iter().map(|t| t.name.clone()).collect(),
        boundaries: Vec::new(),
        warnings,
    };
    let mut boundary_edges = Vec::new();
    for ((name, owner, other), edges) in bnames.into_iter().zip(bedges) {
        let mut edges = edges;
        edges.sort_unstable();
        let faces: Vec<Face> = edges
            .iter()
            .map(|&(t, k)| Face {
                element: t,
                side: k,
            })
            .collect();
        let bn = mesh.nodes_of_faces(&faces);
        mesh.boundaries.push(Boundary {
            name,
            owner,
            other,
            faces,
            nodes: bn,
        });
        boundary_edges.push(edges);
    }
    Ok(Mesh2 {
        mesh,
        corner_nodes,
        tri_edges,
        edge_mid,
        edge_nodes,
        boundary_edges,
    })
}

/// Pulls the curved mid-side nodes of every 6-node triangle whose Jacobian is not positive
/// (at its corners, centroid and integration points: [`crate::quality`]'s test) back toward
/// the straight midpoints, by halving their offset up to 8 times and then straight. A small
/// triangle on a strongly curved boundary (an indent of the sclera) is inverted by the true
/// curve's midpoint; a straight-sided triangle of positive area never is.
fn untangle_curved_edges(
    tris: &[[u32; 3]],
    tri_edges: &[[u32; 3]],
    nodes: &[Point2],
    straight: &[[f64; 2]],
    mid: &mut [[f64; 2]],
) {
    let positive = |t: usize, mid: &[[f64; 2]]| {
        let c = tris[t].map(|i| [nodes[i as usize].x, nodes[i as usize].y, 0.0]);
        let m = tri_edges[t].map(|e| [mid[e as usize][0], mid[e as usize][1], 0.0]);
        crate::quality::quadratic_positive(CellKind::Tri6, &[c[0], c[1], c[2], m[0], m[1], m[2]])
    };
    // A neighbour across a pulled edge is checked again (a second pass has never been needed).
    for _pass in 0..4 {
        let bad: Vec<usize> = (0..tris.len()).filter(|&t| !positive(t, mid)).collect();
        if bad.is_empty() {
            return;
        }
        for t in bad {
            let curved: Vec<usize> = tri_edges[t]
                .iter()
                .map(|&e| e as usize)
                .filter(|&e| mid[e] != straight[e])
                .collect();
            let full: Vec<[f64; 2]> = curved.iter().map(|&e| mid[e]).collect();
            let mut f = 1.0;
            for _ in 0..=8 {
                if positive(t, mid) {
                    break;
                }
                f *= 0.5;
                for (&e, q) in curved.iter().zip(&full) {
                    mid[e] = [
                        straight[e][0] + f * (q[0] - straight[e][0]),
                        straight[e][1] + f * (q[1] - straight[e][1]),
                    ];
                }
            }
            if !positive(t, mid) {
                for &e in &curved {
                    mid[e] = straight[e];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 0.5 rectangle's outline, `n` vertices evenly along it.
    fn strip(n: usize) -> Vec<Point2> {
        let corners = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 0.5),
            Point2::new(0.0, 0.5),
        ];
        let per = 21.0 / n as f64;
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let mut s = k as f64 * per;
            let mut e = 0;
            loop {
                let (a, b) = (corners[e], corners[(e + 1) % 4]);
                let len = (b - a).norm();
                if s <= len || e == 3 {
                    out.push(a + (b - a) * (s / len).min(1.0));
                    break;
                }
                s -= len;
                e += 1;
            }
        }
        out
    }

    /// The thickness of a thin strip is its width along its long sides, whether the loop is
    /// searched pair by pair (2 000 vertices) or resampled first (20 000, above
    /// MAX_THICKNESS_POINTS).
    #[test]
    fn a_strip_is_as_thick_as_it_is_wide_at_any_sampling() {
        for n in [2_000, 20_000] {
            let pts = strip(n);
            let th = loop_thickness(&pts);
            assert_eq!(th.len(), n);
            for (p, t) in pts.iter().zip(&th) {
                if p.x > 1.0 && p.x < 9.0 {
                    assert!((t - 0.5).abs() < 0.02, "n {n}: thickness {t} at {p:?}");
                }
            }
        }
    }
}
