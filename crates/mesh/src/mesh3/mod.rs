//! 3D mesh by revolving the 2D half-section mesh about the axis.
//!
//! # Algorithm
//!
//! Every 2D corner node off the axis becomes a ring of `n_v` nodes at the angles
//! `θ_i = i · sector / n_v` (a full revolution closes the ring, a sector keeps both cut
//! planes); a node on the axis stays one node.
//!
//! **Graded rings.** A uniform `n` would give arcs `2πr/n` that shrink to nothing at the
//! axis, so that the prisms there are slivers and the tetrahedra on the axis have a dihedral
//! angle of `360°/n`; and around a small 2D element (the tip of the ciliary body, the lens
//! equator) it gives needles. Instead each ring takes one of the levels `…, N/4, N/2, N, 2N,
//! …` (`N` the segments at the largest radius, rounded up to `m·2^k` so that it halves down
//! to 4–7 segments for a full revolution, to 60° a segment or less for a sector):
//!
//! * up to `N`, the one whose arc `sector · r / n_v` is nearest in ratio to the mean length
//!   of the node's 2D edges;
//! * finer where an arc would be longer than 3 times the node's shortest 2D edge (prisms up
//!   to three times as tall as wide keep their tetrahedra above 16°, and thin layers keep
//!   elements long along the layer).
//!
//! The levels of the two ends of a 2D edge then differ by at most one (finer wins), so every
//! triangle has rings of `M` or `2M` segments. `Mesh3Options::graded = false` keeps `N`
//! everywhere.
//!
//! Every triangle swept over one of its `M` segments gives, by its vertices on the axis and
//! its vertices with the finer ring (index `2j, 2j+1, 2j+2` against `j, j+1`):
//!
//! * none on the axis, all rings equal — a prism: kept as a wedge, or split into three
//!   tetrahedra (Dompierre, Labbé, Vallet & Camarero, "How to subdivide pyramids, prisms and
//!   hexahedra into tetrahedra", 8th International Meshing Roundtable, 1999);
//! * one finer vertex `c` — four tetrahedra from its middle node `c_m`: to the two end
//!   triangles and to the two halves of the coarse quadrilateral (a pyramid in wedge mode);
//! * two finer vertices `b, c`, coarse `a` — the tetrahedron `(a_j, a_{j+1}, b_m, c_m)` and
//!   the pyramids from `a_j` and `a_{j+1}` over the two fine quadrilaterals of `b c`;
//! * one vertex on the axis — a pyramid (apex on the axis) over the quadrilateral, or, when
//!   the other two differ, three tetrahedra from the axis node;
//! * two on the axis — one tetrahedron per segment of the third vertex's ring.
//!
//! Each lateral face is divided by a rule of that face alone, so that the two elements
//! sharing it divide it alike and the mesh conforms: a quadrilateral along its diagonal from
//! its smallest global node index (kept whole in wedge mode), the pentagon between a coarse
//! and a fine ring fanned from the fine ring's middle node. No element has zero volume and no
//! axis node is duplicated.
//!
//! Quadratic elements (C3D10 tetrahedra, C3D15 wedges, 13-node pyramids) take their mid-edge
//! nodes on the true geometry, by a rule of the edge alone, so that elements of different
//! kinds sharing an edge share its mid node: an edge between two nodes of one ring at the mid angle on the circle
//! `r = const`; an edge between the rings of two 2D nodes at the 2D mid-side node (on the
//! boundary curve for chain edges) revolved to the mid angle of its ends.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::mesh2::Mesh2;
use crate::types::{Boundary, CellBlock, CellKind, Face, Mesh};
use crate::MeshError;

/// Element type of the revolved mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elements {
    /// Tetrahedra only.
    Tet,
    /// Wedges, with pyramids and tetrahedra where a triangle touches the axis or its rings
    /// change level, so that every quadrilateral face stays whole.
    Wedge,
}

/// Options of the revolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh3Options {
    /// Angular segments at the largest radius (None: from `size`, so that the arc there is
    /// about `size`).
    pub segments: Option<usize>,
    /// Element size used to choose the segments, mm.
    pub size: f64,
    /// Revolved angle, degrees (360: closed).
    pub sector_deg: f64,
    /// Tetrahedra or wedges.
    pub elements: Elements,
    /// 1 or 2 (quadratic tetrahedra, wedges and pyramids).
    pub order: usize,
    /// Element limit.
    pub max_elements: usize,
    /// Fewer segments toward the axis (module documentation); false: the same everywhere.
    pub graded: bool,
}

impl Default for Mesh3Options {
    fn default() -> Self {
        Self {
            segments: None,
            size: 0.5,
            sector_deg: 360.0,
            elements: Elements::Tet,
            order: 1,
            max_elements: 20_000_000,
            graded: true,
        }
    }
}

impl Mesh3Options {
    /// Checks the values.
    ///
    /// # Errors
    /// [`MeshError::BadOption`] naming the option.
    pub fn validate(&self) -> Result<(), MeshError> {
        let opt = |name: &str, why: String| MeshError::BadOption {
            option: name.into(),
            why,
        };
        if !(self.sector_deg.is_finite() && self.sector_deg > 0.0 && self.sector_deg <= 360.0) {
            return Err(opt(
                "sector",
                format!("{} must be in (0, 360] degrees", self.sector_deg),
            ));
        }
        if !(self.size.is_finite() && self.size > 0.0) {
            return Err(opt("size", format!("{} must be > 0 mm", self.size)));
        }
        if let Some(n) = self.segments {
            let min = if self.full() { 3 } else { 1 };
            if n < min || n > 1 << 20 {
                return Err(opt(
                    "segments",
                    format!("{n} must be in {min}..=1048576 for this sector"),
                ));
            }
            if self.sector_deg / n as f64 >= 180.0 {
                return Err(opt(
                    "segments",
                    format!(
                        "{n} segments over {} degrees leave a segment of 180 degrees or more",
                        self.sector_deg
                    ),
                ));
            }
        }
        if self.order != 1 && self.order != 2 {
            return Err(opt("order", format!("{} must be 1 or 2", self.order)));
        }
        Ok(())
    }

    /// Whether the revolution is closed (360°).
    pub fn full(&self) -> bool {
        self.sector_deg >= 360.0
    }

    /// The number of segments at the largest radius `max_radius`: given, or
    /// `⌈sector · max_radius / size⌉`, at least one per 30° (and 3 for a full revolution).
    pub fn segments_for(&self, max_radius: f64) -> usize {
        if let Some(n) = self.segments {
            return n;
        }
        let rad = self.sector_deg.to_radians();
        let by_size = (rad * max_radius / self.size).ceil();
        let by_angle = (self.sector_deg / 30.0).ceil();
        let n = by_size
            .max(by_angle)
            .max(if self.full() { 3.0 } else { 1.0 });
        n.min((1u64 << 20) as f64) as usize
    }

    /// Tetrahedra (or wedges) per triangle and segment of a uniform revolution, by axis
    /// vertices `(0, 1, 2)`: an upper bound per segment of the graded one's.
    pub fn per_segment(&self) -> [usize; 3] {
        match self.elements {
            Elements::Tet => [3, 2, 1],
            Elements::Wedge => [1, 1, 1],
        }
    }

    /// The fewest segments of a ring: 4 for a full revolution, at most 60° a segment for a
    /// sector.
    fn coarsest(&self) -> usize {
        if self.full() {
            4
        } else {
            ((self.sector_deg / 60.0).ceil() as usize).max(1)
        }
    }

    /// The ring levels, coarsest first: `N/2^k` while even and at least [`Self::coarsest`]
    /// segments, `N`, and `N·2^k` up to
    /// [`FINER_LEVELS`] (rings of small 2D elements).
    fn levels(&self, nmax: usize) -> (Vec<usize>, usize) {
        let min = self.coarsest();
        let mut v = vec![nmax];
        let mut last = nmax;
        while self.graded && last.is_multiple_of(2) && last / 2 >= min {
            last /= 2;
            v.push(last);
        }
        v.reverse();
        let at = v.len() - 1;
        if self.graded {
            for k in 1..=FINER_LEVELS {
                let n = nmax << k;
                if n > 1 << 20 {
                    break;
                }
                v.push(n);
            }
        }
        (v, at)
    }
}

/// Levels above `N` a ring may take (×2 each).
pub const FINER_LEVELS: usize = 6;
/// Longest arc of a ring segment over the node's 2D edge length: the prisms of equilateral
/// triangles split into tetrahedra keep dihedral angles above 16° up to this height.
pub const MAX_ARC_OVER_EDGE: f64 = 3.0;

/// `n` rounded up to the nearest `m · 2^k` with `coarsest ≤ m < 2 coarsest`, so that the
/// rings can halve toward the axis down to `m` segments (full revolution, coarsest 4:
/// 76 → 80 → 40 → 20 → 10 → 5).
fn halvable(n: usize, coarsest: usize) -> usize {
    let coarsest = coarsest.max(1);
    (0..21)
        .filter_map(|k| {
            let m = n.div_ceil(1 << k).max(coarsest);
            (m < 2 * coarsest).then_some(m << k)
        })
        .min()
        .unwrap_or(n)
}

/// Segments of every 2D corner node's ring (0 for a node on the axis): the graded levels of
/// the module documentation.
pub fn ring_counts(m2: &Mesh2, opt: &Mesh3Options) -> Vec<u32> {
    let nc = m2.corner_nodes;
    let rz = &m2.mesh.nodes[..nc];
    let r_max = rz.iter().map(|p| p[0]).fold(0.0, f64::max);
    let mut nmax = opt.segments_for(r_max);
    if opt.graded && opt.segments.is_none() {
        nmax = halvable(nmax, opt.coarsest()).min(1 << 20);
    }
    let (levels, at_n) = opt.levels(nmax);
    let on_axis = |v: usize| rz[v][0] == 0.0;
    // Mean and shortest length of the 2D edges at each node.
    let mut len = vec![(0.0f64, 0u32); nc];
    let mut shortest = vec![f64::INFINITY; nc];
    for &[p, q] in &m2.edge_nodes {
        let (p, q) = (p as usize, q as usize);
        if p >= nc || q >= nc {
            continue;
        }
        let l = (rz[p][0] - rz[q][0]).hypot(rz[p][1] - rz[q][1]);
        for v in [p, q] {
            len[v].0 += l;
            len[v].1 += 1;
            shortest[v] = shortest[v].min(l);
        }
    }
    let sector = opt.sector_deg.to_radians();
    let mut level: Vec<usize> = (0..nc)
        .map(|v| {
            if on_axis(v) || len[v].1 == 0 || !opt.graded {
                return at_n;
            }
            let h = len[v].0 / f64::from(len[v].1);
            let target = sector * rz[v][0] / h;
            // Up to N: the level nearest in ratio (the finer on a tie).
            let near = (0..=at_n)
                .min_by(|&a, &b| {
                    let da = (levels[a] as f64 / target).ln().abs();
                    let db = (levels[b] as f64 / target).ln().abs();
                    da.total_cmp(&db).then(b.cmp(&a))
                })
                .unwrap_or(at_n);
            // Beyond: as fine as an arc of MAX_ARC_OVER_EDGE shortest edges needs.
            let needle = sector * rz[v][0] / (MAX_ARC_OVER_EDGE * shortest[v]);
            let enough = (0..levels.len())
                .find(|&i| levels[i] as f64 >= needle)
                .unwrap_or(levels.len() - 1);
            near.max(enough)
        })
        .collect();
    // Neighbours differ by one level at most: raise (refine) the coarser end until stable.
    loop {
        let mut changed = false;
        for &[p, q] in &m2.edge_nodes {
            let (p, q) = (p as usize, q as usize);
            if p >= nc || q >= nc || on_axis(p) || on_axis(q) {
                continue;
            }
            if level[p] + 1 < level[q] {
                level[p] = level[q] - 1;
                changed = true;
            } else if level[q] + 1 < level[p] {
                level[q] = level[p] - 1;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    (0..nc)
        .map(|v| {
            if on_axis(v) {
                0
            } else {
                levels[level[v]] as u32
            }
        })
        .collect()
}

/// How one triangle is swept: its vertices reordered as the case names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Case {
    /// No vertex on the axis, equal rings.
    Prism,
    /// `c` has the finer ring.
    OneFine,
    /// `b` and `c` have the finer ring.
    TwoFine,
    /// `a` on the axis, equal rings.
    Pyramid,
    /// `a` on the axis, `c` finer than `b`.
    AxisFine,
    /// `a` and `b` on the axis.
    AxisEdge,
}

impl Case {
    /// Elements per segment: (wedges, pyramids, tetrahedra).
    fn per_segment(self, wedge_mode: bool) -> [usize; 3] {
        match (self, wedge_mode) {
            (Case::Prism, false) => [0, 0, 3],
            (Case::Prism, true) => [1, 0, 0],
            (Case::OneFine, false) => [0, 0, 4],
            (Case::OneFine, true) => [0, 1, 2],
            (Case::TwoFine, false) => [0, 0, 5],
            (Case::TwoFine, true) => [0, 2, 1],
            (Case::Pyramid, false) => [0, 0, 2],
            (Case::Pyramid, true) => [0, 1, 0],
            (Case::AxisFine, _) => [0, 0, 3],
            (Case::AxisEdge, _) => [0, 0, 1],
        }
    }
}

/// A triangle's sweep: case, vertices `(a, b, c)` in the case's roles, segments.
#[derive(Clone, Copy, Debug)]
struct Sweep {
    case: Case,
    v: [u32; 3],
    segments: usize,
}

fn classify(tri: [u32; 3], count: &[u32]) -> Result<Sweep, String> {
    let n = |v: u32| count[v as usize];
    let axis = tri.iter().filter(|&&v| n(v) == 0).count();
    let rot = |k: usize| [tri[k % 3], tri[(k + 1) % 3], tri[(k + 2) % 3]];
    match axis {
        0 => {
            let m = tri.iter().map(|&v| n(v)).min().unwrap_or(0);
            let fine: Vec<usize> = (0..3).filter(|&k| n(tri[k]) != m).collect();
            if tri.iter().any(|&v| n(v) != m && n(v) != 2 * m) {
                return Err(format!(
                    "rings {:?} differ by more than one level",
                    tri.map(n)
                ));
            }
            let (case, v) = match fine.len() {
                0 => (Case::Prism, tri),
                // The finer vertex last (c).
                1 => (Case::OneFine, rot(fine[0] + 1)),
                // The coarse vertex first (a).
                _ => {
                    let coarse = (0..3).find(|k| !fine.contains(k)).unwrap_or(0);
                    (Case::TwoFine, rot(coarse))
                }
            };
            Ok(Sweep {
                case,
                v,
                segments: m as usize,
            })
        }
        1 => {
            let k = (0..3).find(|&k| n(tri[k]) == 0).unwrap_or(0);
            let [a, mut b, mut c] = rot(k);
            if n(b) > n(c) {
                std::mem::swap(&mut b, &mut c);
            }
            let m = n(b);
            if n(c) != m && n(c) != 2 * m {
                return Err(format!(
                    "rings {:?} differ by more than one level",
                    tri.map(n)
                ));
            }
            Ok(Sweep {
                case: if n(c) == m {
                    Case::Pyramid
                } else {
                    Case::AxisFine
                },
                v: [a, b, c],
                segments: m as usize,
            })
        }
        2 => {
            let k = (0..3).find(|&k| n(tri[k]) != 0).unwrap_or(0);
            let [c, a, b] = rot(k);
            Ok(Sweep {
                case: Case::AxisEdge,
                v: [a, b, c],
                segments: n(c) as usize,
            })
        }
        _ => Err("all its vertices are on the axis".into()),
    }
}

/// Node ids of the rings.
struct Rings {
    full: bool,
    count: Vec<u32>,
    base: Vec<u32>,
}

impl Rings {
    /// Nodes of the ring of 2D node `v`: one on the axis, `n` closed, `n + 1` over a sector.
    fn len(&self, v: usize) -> usize {
        match self.count[v] as usize {
            0 => 1,
            n if self.full => n,
            n => n + 1,
        }
    }

    /// Node `i` of the ring of 2D node `v` (the axis node itself for a node on the axis).
    fn node(&self, v: u32, i: usize) -> u32 {
        let v = v as usize;
        let n = self.count[v] as usize;
        if n == 0 {
            self.base[v]
        } else if self.full {
            self.base[v] + (i % n) as u32
        } else {
            self.base[v] + i as u32
        }
    }

    /// The nodes of `v` within coarse segment `j` of a sweep with `m` segments: 2 (a ring of
    /// `m`), 3 (a ring of `2m`), or the axis node.
    fn span(&self, v: u32, j: usize, m: usize) -> Span {
        let n = self.count[v as usize] as usize;
        if n == 0 {
            Span::Axis(self.base[v as usize])
        } else if n == m {
            Span::Coarse([self.node(v, j), self.node(v, j + 1)])
        } else {
            Span::Fine([
                self.node(v, 2 * j),
                self.node(v, 2 * j + 1),
                self.node(v, 2 * j + 2),
            ])
        }
    }
}

#[derive(Clone, Copy)]
enum Span {
    Axis(u32),
    Coarse([u32; 2]),
    Fine([u32; 3]),
}

impl Span {
    fn first(self) -> u32 {
        match self {
            Span::Axis(a) => a,
            Span::Coarse(c) => c[0],
            Span::Fine(f) => f[0],
        }
    }
    fn last(self) -> u32 {
        match self {
            Span::Axis(a) => a,
            Span::Coarse(c) => c[1],
            Span::Fine(f) => f[2],
        }
    }
}

/// A quadrilateral split along the diagonal from its smallest node (the conforming rule).
fn split_quad(q: [u32; 4]) -> [[u32; 3]; 2] {
    let mn = (0..4).min_by_key(|&i| q[i]).unwrap_or(0);
    if mn % 2 == 0 {
        [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    } else {
        [[q[0], q[1], q[3]], [q[1], q[2], q[3]]]
    }
}

/// The faces (node lists) that the sweep of 2D edge `(p, q)` has within coarse segment `j`
/// of a sweep of `m` segments: the face rule of the module documentation.
fn lateral_faces(rings: &Rings, p: u32, q: u32, j: usize, m: usize, wedge: bool) -> Vec<Vec<u32>> {
    let quad = |out: &mut Vec<Vec<u32>>, q4: [u32; 4]| {
        if wedge {
            out.push(q4.to_vec());
        } else {
            out.extend(split_quad(q4).iter().map(|t| t.to_vec()));
        }
    };
    let mut out = Vec::new();
    match (rings.span(p, j, m), rings.span(q, j, m)) {
        (Span::Axis(_), Span::Axis(_)) => {}
        (Span::Axis(a), other) | (other, Span::Axis(a)) => match other {
            Span::Coarse(c) => out.push(vec![a, c[0], c[1]]),
            Span::Fine(f) => {
                out.push(vec![a, f[0], f[1]]);
                out.push(vec![a, f[1], f[2]]);
            }
            Span::Axis(_) => {}
        },
        (Span::Coarse(u), Span::Coarse(v)) => quad(&mut out, [u[0], v[0], v[1], u[1]]),
        (Span::Fine(u), Span::Fine(v)) => {
            quad(&mut out, [u[0], v[0], v[1], u[1]]);
            quad(&mut out, [u[1], v[1], v[2], u[2]]);
        }
        (Span::Coarse(u), Span::Fine(f)) | (Span::Fine(f), Span::Coarse(u)) => {
            out.push(vec![f[1], f[0], u[0]]);
            out.push(vec![f[1], u[0], u[1]]);
            out.push(vec![f[1], u[1], f[2]]);
        }
    }
    out
}

/// Elements of one sweep, by kind: wedges, pyramids, tetrahedra (corner nodes).
#[derive(Default)]
struct Out {
    conn: [Vec<u32>; 3],
    tissue: [Vec<u16>; 3],
}

fn det_of(nodes: &[[f64; 3]], t: [u32; 4]) -> f64 {
    let p = |i: usize| nodes[t[i] as usize];
    let d = |i: usize| [p(i)[0] - p(0)[0], p(i)[1] - p(0)[1], p(i)[2] - p(0)[2]];
    let (a, b, e) = (d(1), d(2), d(3));
    a[0] * (b[1] * e[2] - b[2] * e[1]) - a[1] * (b[0] * e[2] - b[2] * e[0])
        + a[2] * (b[0] * e[1] - b[1] * e[0])
}

impl Out {
    fn tet(&mut self, nodes: &[[f64; 3]], mut t: [u32; 4], tissue: u16) {
        if det_of(nodes, t) < 0.0 {
            t.swap(2, 3);
        }
        self.conn[2].extend_from_slice(&t);
        self.tissue[2].push(tissue);
    }
    /// A tetrahedron from `apex` to each triangle.
    fn cone(&mut self, nodes: &[[f64; 3]], apex: u32, tris: &[[u32; 3]], tissue: u16) {
        for t in tris {
            self.tet(nodes, [apex, t[0], t[1], t[2]], tissue);
        }
    }
    /// Pyramid over quadrilateral `q` (cyclic) to `apex`; tetrahedra when not kept whole.
    fn pyramid(&mut self, nodes: &[[f64; 3]], q: [u32; 4], apex: u32, whole: bool, tissue: u16) {
        if !whole {
            self.cone(nodes, apex, &split_quad(q), tissue);
            return;
        }
        let base = if det_of(nodes, [q[0], q[1], q[2], apex]) >= 0.0 {
            q
        } else {
            [q[0], q[3], q[2], q[1]]
        };
        self.conn[1].extend_from_slice(&base);
        self.conn[1].push(apex);
        self.tissue[1].push(tissue);
    }
    /// Prism with bottom `(a, c, b)` and top above it (node `i + 3` above node `i`).
    fn prism(&mut self, nodes: &[[f64; 3]], w: [u32; 6], whole: bool, tissue: u16) {
        if whole {
            self.conn[0].extend_from_slice(&w);
            self.tissue[0].push(tissue);
            return;
        }
        // Canonical form: smallest vertex at position 0 (Dompierre et al. 1999).
        let mn = (0..6).min_by_key(|&i| w[i]).unwrap_or(0);
        let mut perm: [usize; 6] = [0, 1, 2, 3, 4, 5];
        if mn >= 3 {
            // (b0,b1,b2,t0,t1,t2) -> (t0,t2,t1,b0,b2,b1)
            perm = perm.map(|i| [3, 5, 4, 0, 2, 1][i]);
        }
        let r = perm.iter().position(|&x| x == mn).unwrap_or(0) % 3;
        let q: [usize; 6] = std::array::from_fn(|i| perm[(i / 3) * 3 + (i % 3 + r) % 3]);
        let v = |i: usize| w[q[i]];
        let tets: [[usize; 4]; 3] = if v(1).min(v(5)) < v(2).min(v(4)) {
            [[0, 1, 2, 5], [0, 1, 5, 4], [0, 4, 5, 3]]
        } else {
            [[0, 1, 2, 4], [0, 4, 2, 5], [0, 4, 5, 3]]
        };
        for tt in tets {
            self.tet(nodes, tt.map(v), tissue);
        }
    }

    /// The elements of coarse segment `j` of sweep `s`.
    fn segment(
        &mut self,
        nodes: &[[f64; 3]],
        rings: &Rings,
        s: &Sweep,
        j: usize,
        wedge: bool,
        tissue: u16,
    ) {
        let [a, b, c] = s.v;
        let node = |v: u32, i: usize| rings.node(v, i);
        match s.case {
            Case::Prism => {
                let w = [
                    node(a, j),
                    node(c, j),
                    node(b, j),
                    node(a, j + 1),
                    node(c, j + 1),
                    node(b, j + 1),
                ];
                self.prism(nodes, w, wedge, tissue);
            }
            Case::OneFine => {
                let (c0, cm, c2) = (node(c, 2 * j), node(c, 2 * j + 1), node(c, 2 * j + 2));
                let (a0, a1, b0, b1) = (node(a, j), node(a, j + 1), node(b, j), node(b, j + 1));
                self.tet(nodes, [cm, a0, b0, c0], tissue);
                self.tet(nodes, [cm, a1, b1, c2], tissue);
                self.pyramid(nodes, [a0, b0, b1, a1], cm, wedge, tissue);
            }
            Case::TwoFine => {
                let (a0, a1) = (node(a, j), node(a, j + 1));
                let bf = [node(b, 2 * j), node(b, 2 * j + 1), node(b, 2 * j + 2)];
                let cf = [node(c, 2 * j), node(c, 2 * j + 1), node(c, 2 * j + 2)];
                self.tet(nodes, [a0, a1, bf[1], cf[1]], tissue);
                self.pyramid(nodes, [bf[0], cf[0], cf[1], bf[1]], a0, wedge, tissue);
                self.pyramid(nodes, [bf[1], cf[1], cf[2], bf[2]], a1, wedge, tissue);
            }
            Case::Pyramid => {
                let q = [node(b, j), node(c, j), node(c, j + 1), node(b, j + 1)];
                self.pyramid(nodes, q, node(a, 0), wedge, tissue);
            }
            Case::AxisFine => {
                let apex = node(a, 0);
                let (b0, b1) = (node(b, j), node(b, j + 1));
                let (c0, cm, c2) = (node(c, 2 * j), node(c, 2 * j + 1), node(c, 2 * j + 2));
                self.cone(
                    nodes,
                    apex,
                    &[[cm, c0, b0], [cm, b0, b1], [cm, b1, c2]],
                    tissue,
                );
            }
            Case::AxisEdge => {
                self.tet(
                    nodes,
                    [node(a, 0), node(b, 0), node(c, j), node(c, j + 1)],
                    tissue,
                );
            }
        }
    }
}

/// Number of 3D elements the revolution of `m2` gives (exact, computed before revolving).
pub fn count_elements(m2: &Mesh2, opt: &Mesh3Options) -> u64 {
    let count = ring_counts(m2, opt);
    let wedge = opt.elements == Elements::Wedge;
    let blk = &m2.mesh.blocks[0];
    let nn = blk.kind().nodes();
    (0..blk.len())
        .map(|e| {
            let t = &blk.conn[e * nn..e * nn + 3];
            classify([t[0], t[1], t[2]], &count).map_or(0, |s| {
                (s.segments * s.case.per_segment(wedge).iter().sum::<usize>()) as u64
            })
        })
        .sum()
}

/// Revolves a 2D mesh (module documentation). For `order = 2` the 2D mesh's mid-side
/// positions are used (a linear 2D mesh works too: [`Mesh2::edge_mid`] is always filled).
///
/// # Errors
/// Bad options, or more elements than the limit.
pub fn revolve(m2: &Mesh2, opt: &Mesh3Options) -> Result<Mesh, MeshError> {
    opt.validate()?;
    let count = ring_counts(m2, opt);
    let wedge = opt.elements == Elements::Wedge;
    let full = opt.full();
    let mesh2 = &m2.mesh;
    let nc = m2.corner_nodes;
    let rz: Vec<[f64; 2]> = mesh2.nodes[..nc].iter().map(|p| [p[0], p[1]]).collect();
    let blk2 = &mesh2.blocks[0];
    let nn2 = blk2.kind().nodes();
    let ntri = blk2.len();
    let tri = |t: usize| -> [u32; 3] {
        let c = &blk2.conn[t * nn2..t * nn2 + 3];
        [c[0], c[1], c[2]]
    };
    let sweeps: Vec<Sweep> = (0..ntri)
        .map(|t| {
            classify(tri(t), &count).map_err(|e| MeshError::Internal(format!("triangle {t}: {e}")))
        })
        .collect::<Result<_, _>>()?;
    // Elements per kind before each triangle.
    let mut first = vec![[0usize; 3]; ntri + 1];
    for t in 0..ntri {
        let per = sweeps[t].case.per_segment(wedge);
        for k in 0..3 {
            first[t + 1][k] = first[t][k] + per[k] * sweeps[t].segments;
        }
    }
    let total: usize = first[ntri].iter().sum();
    if total as u64 > opt.max_elements as u64 {
        return Err(MeshError::TooLarge {
            estimate: total as u64,
            limit: opt.max_elements as u64,
        });
    }
    // Node layout: the rings, one after the other.
    let mut rings = Rings {
        full,
        count,
        base: Vec::with_capacity(nc),
    };
    let mut next: u64 = 0;
    for v in 0..nc {
        rings.base.push(next as u32);
        next += rings.len(v) as u64;
    }
    if next > u64::from(u32::MAX) {
        return Err(MeshError::TooLarge {
            estimate: total as u64,
            limit: opt.max_elements as u64,
        });
    }
    let sector = opt.sector_deg.to_radians();
    let angle = |v: usize, i: usize| sector * i as f64 / f64::from(rings.count[v]);
    let mut nodes = vec![[0.0; 3]; next as usize];
    {
        let mut rest: &mut [[f64; 3]] = &mut nodes;
        let mut jobs = Vec::with_capacity(nc);
        for v in 0..nc {
            let (mine, tail) = rest.split_at_mut(rings.len(v));
            jobs.push((v, mine));
            rest = tail;
        }
        jobs.into_par_iter().for_each(|(v, mine)| {
            let [r, z] = rz[v];
            for (i, out) in mine.iter_mut().enumerate() {
                *out = if rings.count[v] == 0 {
                    [0.0, 0.0, z]
                } else {
                    let th = angle(v, i);
                    [r * th.cos(), r * th.sin(), z]
                };
            }
        });
    }
    // The elements, triangle by triangle (chunks in order, so `first` holds).
    const CHUNK: usize = 2048;
    let tissue2 = &blk2.tissue;
    let parts: Vec<Out> = (0..ntri.div_ceil(CHUNK))
        .into_par_iter()
        .map(|ci| {
            let mut o = Out::default();
            for t in ci * CHUNK..((ci + 1) * CHUNK).min(ntri) {
                let s = &sweeps[t];
                for j in 0..s.segments {
                    o.segment(&nodes, &rings, s, j, wedge, tissue2[t]);
                }
            }
            o
        })
        .collect();
    let kinds = [CellKind::Wedge6, CellKind::Pyr5, CellKind::Tet4];
    let mut bl: Vec<CellBlock> = kinds.iter().map(|&k| CellBlock::new(k)).collect();
    for k in 0..3 {
        bl[k].conn.reserve(first[ntri][k] * kinds[k].nodes());
        bl[k].tissue.reserve(first[ntri][k]);
    }
    for p in parts {
        for k in 0..3 {
            bl[k].conn.extend_from_slice(&p.conn[k]);
            bl[k].tissue.extend_from_slice(&p.tissue[k]);
        }
    }
    for k in 0..3 {
        if bl[k].tissue.len() != first[ntri][k] {
            return Err(MeshError::Internal(format!(
                "{:?}: {} elements made, {} counted",
                kinds[k],
                bl[k].tissue.len(),
                first[ntri][k]
            )));
        }
    }
    let mut mids: Vec<u64> = Vec::new();
    let corner_nodes = nodes.len();
    if opt.order == 2 {
        let (quad, extra) = quadratic(&bl, &mut nodes, m2, &rings, sector, &rz)?;
        bl = quad;
        mids = extra;
    }
    // Drop empty blocks, remembering where the others went.
    let mut block_pos = [usize::MAX; 3];
    let mut blocks = Vec::new();
    for (b, blk) in bl.into_iter().enumerate() {
        if !blk.is_empty() {
            block_pos[b] = blocks.len();
            blocks.push(blk);
        }
    }
    let mut mesh = Mesh {
        dim: 3,
        nodes,
        blocks,
        tissues: mesh2.tissues.clone(),
        boundaries: Vec::new(),
        warnings: mesh2.warnings.clone(),
    };
    let block_off = mesh.block_offsets();
    // The face with corner nodes `corners` among the elements of segment `j` of triangle `t`.
    let find_face = |mesh: &Mesh, t: usize, j: usize, corners: &[u32]| -> Option<Face> {
        let mut want: Vec<u32> = corners.to_vec();
        want.sort_unstable();
        let per = sweeps[t].case.per_segment(wedge);
        for k in 0..3 {
            if per[k] == 0 {
                continue;
            }
            let b = block_pos[k];
            let blk = &mesh.blocks[b];
            let kind = blk.kind();
            let from = first[t][k] + j * per[k];
            for le in from..from + per[k] {
                let el = blk.element(le);
                for side in 0..kind.sides() {
                    let f = kind.face(side);
                    let n = if f.len() == 4 || f.len() == 8 { 4 } else { 3 };
                    if n != want.len() {
                        continue;
                    }
                    let mut got: Vec<u32> = f[..n].iter().map(|&i| el[i]).collect();
                    got.sort_unstable();
                    if got == want {
                        return Some(Face {
                            element: (block_off[b] + le) as u32,
                            side: side as u8,
                        });
                    }
                }
            }
        }
        None
    };
    let mid_of = |p: u32, q: u32| -> Option<u32> {
        let key = (u64::from(p.min(q)) << 32) | u64::from(p.max(q));
        mids.binary_search(&key)
            .ok()
            .map(|i| (corner_nodes + i) as u32)
    };
    let mut boundaries = Vec::new();
    for (bi, b2) in mesh2.boundaries.iter().enumerate() {
        let mut faces = Vec::new();
        let mut extra_nodes = Vec::new();
        for &(t, l) in &m2.boundary_edges[bi] {
            let t = t as usize;
            let c = tri(t);
            let (p, q) = (c[l as usize], c[(l as usize + 1) % 3]);
            if rings.count[p as usize] == 0 && rings.count[q as usize] == 0 {
                // On the axis: a line in 3D, only nodes.
                let (np, nq) = (rings.node(p, 0), rings.node(q, 0));
                extra_nodes.extend([np, nq]);
                extra_nodes.extend(mid_of(np, nq));
                continue;
            }
            let s = &sweeps[t];
            for j in 0..s.segments {
                for w in lateral_faces(&rings, p, q, j, s.segments, wedge) {
                    match find_face(&mesh, t, j, &w) {
                        Some(f) => faces.push(f),
                        None => {
                            return Err(MeshError::Internal(format!(
                                "boundary {}: face of triangle {t} segment {j} not found",
                                b2.name
                            )))
                        }
                    }
                }
            }
        }
        boundaries.push((
            b2.name.clone(),
            b2.owner.clone(),
            b2.other.clone(),
            faces,
            extra_nodes,
        ));
    }
    if !full {
        for (name, end) in [("sector_start", false), ("sector_end", true)] {
            let mut faces = Vec::with_capacity(ntri);
            for t in 0..ntri {
                let s = &sweeps[t];
                let j = if end { s.segments - 1 } else { 0 };
                let w: Vec<u32> =
                    s.v.iter()
                        .map(|&v| {
                            let sp = rings.span(v, j, s.segments);
                            if end {
                                sp.last()
                            } else {
                                sp.first()
                            }
                        })
                        .collect();
                match find_face(&mesh, t, j, &w) {
                    Some(f) => faces.push(f),
                    None => {
                        return Err(MeshError::Internal(format!(
                            "{name}: face of triangle {t} not found"
                        )))
                    }
                }
            }
            boundaries.push((name.into(), "*".into(), "cut".into(), faces, Vec::new()));
        }
    }
    for (name, owner, other, mut faces, extra) in boundaries {
        faces.sort_unstable();
        let mut nodes = mesh.nodes_of_faces(&faces);
        if !extra.is_empty() {
            nodes.extend(extra);
            nodes.sort_unstable();
            nodes.dedup();
        }
        mesh.boundaries.push(Boundary {
            name,
            owner,
            other,
            faces,
            nodes,
        });
    }
    Ok(mesh)
}

/// Quadratic blocks (Wedge15, Pyr13, Tet10) from the linear ones: one mid-edge node per
/// distinct edge of any element, placed by the rule of the module documentation, so that
/// elements of every kind that share an edge share its mid node; returns the blocks and the
/// sorted edge keys (`min << 32 | max`), whose index `i` is node `corner nodes + i`.
fn quadratic(
    linear: &[CellBlock],
    nodes: &mut Vec<[f64; 3]>,
    m2: &Mesh2,
    rings: &Rings,
    sector: f64,
    rz: &[[f64; 2]],
) -> Result<(Vec<CellBlock>, Vec<u64>), MeshError> {
    let key = |p: u32, q: u32| (u64::from(p.min(q)) << 32) | u64::from(p.max(q));
    let mut keys: Vec<u64> = linear
        .iter()
        .flat_map(|blk| {
            let (nn, pairs) = (blk.kind().nodes(), blk.kind().edges());
            blk.conn
                .par_chunks(nn)
                .flat_map_iter(move |t| pairs.iter().map(move |&(a, b)| key(t[a], t[b])))
                .collect::<Vec<u64>>()
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    let corner = nodes.len();
    if (corner + keys.len()) as u64 > u64::from(u32::MAX) {
        return Err(MeshError::TooLarge {
            estimate: linear.iter().map(|b| b.len() as u64).sum(),
            limit: u32::MAX as u64,
        });
    }
    // 3D node -> 2D node and angle.
    let nc = rz.len();
    let mut owner = vec![0u32; corner];
    for v in 0..nc {
        let b = rings.base[v] as usize;
        owner[b..b + rings.len(v)].fill(v as u32);
    }
    let theta = |id: u32| -> Option<f64> {
        let v = owner[id as usize] as usize;
        let n = rings.count[v];
        (n != 0).then(|| sector * f64::from(id - rings.base[v]) / f64::from(n))
    };
    let edge2: HashMap<u64, usize> = m2
        .edge_nodes
        .iter()
        .enumerate()
        .map(|(e, &[p, q])| (key(p, q), e))
        .collect();
    let mid_angle = |a: f64, b: f64| {
        let d = (b - a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        a + 0.5 * d
    };
    let placed: Vec<Result<[f64; 3], String>> = keys
        .par_iter()
        .map(|&k| {
            let (p, q) = ((k >> 32) as u32, k as u32);
            let (vp, vq) = (owner[p as usize], owner[q as usize]);
            let (tp, tq) = (theta(p), theta(q));
            let (r, z) = if vp == vq {
                (rz[vp as usize][0], rz[vp as usize][1])
            } else {
                let e = edge2
                    .get(&key(vp, vq))
                    .ok_or_else(|| format!("nodes {vp} and {vq} share no 2D edge"))?;
                let m = m2.edge_mid[*e];
                (m[0], m[1])
            };
            let th = match (tp, tq) {
                (Some(a), Some(b)) => mid_angle(a, b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => 0.0,
            };
            Ok([r * th.cos(), r * th.sin(), z])
        })
        .collect();
    for p in placed {
        nodes.push(p.map_err(MeshError::Internal)?);
    }
    let blocks = linear
        .iter()
        .map(|blk| {
            let kind = blk.kind();
            let (nc, pairs) = (kind.nodes(), kind.edges());
            let mut out = CellBlock::new(kind.quadratic_of());
            out.conn = blk
                .conn
                .par_chunks(nc)
                .flat_map_iter(|t| {
                    t.iter().copied().chain(pairs.iter().map(|&(a, b)| {
                        let i = keys.binary_search(&key(t[a], t[b])).unwrap_or(0);
                        (corner + i) as u32
                    }))
                })
                .collect();
            out.tissue = blk.tissue.clone();
            out
        })
        .collect();
    Ok((blocks, keys))
}
