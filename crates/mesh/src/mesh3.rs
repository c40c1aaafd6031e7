//! 3D mesh by revolving the 2D half-section mesh about the axis.
//!
//! # Algorithm
//!
//! Every 2D corner node off the axis becomes a ring of nodes at the angles
//! `θ_k = k Δ` (`Δ = sector / N`; a full revolution closes the ring, a sector keeps both cut
//! planes); a node on the axis stays one node. Every triangle swept over one angular segment
//! gives, by how many of its vertices lie on the axis:
//!
//! * none — a prism: kept as a wedge, or split into three tetrahedra;
//! * one — a pyramid (apex on the axis): kept as a pyramid next to wedges (so the
//!   quadrilateral face it shares with a wedge stays whole), or split into two tetrahedra;
//! * two — one tetrahedron.
//!
//! Quadrilateral faces are split along the diagonal from their smallest global node index,
//! and each prism into the three tetrahedra compatible with its three diagonals (Dompierre,
//! Labbé, Vallet & Camarero, "How to subdivide pyramids, prisms and hexahedra into
//! tetrahedra", 8th International Meshing Roundtable, 1999): the rule depends on the shared
//! face alone, so neighbouring elements split it the same way and the mesh is conforming; the
//! smallest vertex of a prism is on two of its diagonals, so no cyclic (unsplittable)
//! configuration arises. No element has zero volume and no axis node is duplicated.
//!
//! Quadratic tetrahedra (C3D10) take their mid-edge nodes on the true geometry: edges in a
//! meridional plane at the 2D mid-side node revolved (on the boundary curve for chain edges);
//! edges along a ring at the mid angle on the circle `r = const`; quadrilateral-face
//! diagonals at the 2D mid-side node revolved to the mid angle (on the surface of revolution).

use rayon::prelude::*;

use crate::mesh2::Mesh2;
use crate::types::{Boundary, CellBlock, CellKind, Face, Mesh};
use crate::MeshError;

/// Element type of the revolved mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elements {
    /// Tetrahedra only.
    Tet,
    /// Wedges, with pyramids (one vertex on the axis) and tetrahedra (an edge on the axis)
    /// where a triangle touches the axis, so that every quadrilateral face stays whole.
    Wedge,
}

/// Options of the revolution.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh3Options {
    /// Angular segments (None: from `size`, so the arc at the largest radius is about `size`).
    pub segments: Option<usize>,
    /// Element size used to choose the segments, mm.
    pub size: f64,
    /// Revolved angle, degrees (360: closed).
    pub sector_deg: f64,
    /// Tetrahedra or wedges.
    pub elements: Elements,
    /// 1 or 2 (quadratic tetrahedra only).
    pub order: usize,
    /// Element limit.
    pub max_elements: usize,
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
        if self.order == 2 && self.elements == Elements::Wedge {
            return Err(opt(
                "order",
                "quadratic elements are tetrahedra only (use --elements tet)".into(),
            ));
        }
        Ok(())
    }

    /// Whether the revolution is closed (360°).
    pub fn full(&self) -> bool {
        self.sector_deg >= 360.0
    }

    /// The number of segments for a section whose largest radius is `max_radius`: given, or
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

    /// Tetrahedra (or wedges) per triangle and segment, by axis vertices `(0, 1, 2)`.
    pub fn per_segment(&self) -> [usize; 3] {
        match self.elements {
            Elements::Tet => [3, 2, 1],
            Elements::Wedge => [1, 1, 1],
        }
    }
}

/// Number of 3D elements the revolution of `m2` gives (exact, computed before revolving).
pub fn count_elements(m2: &Mesh2, opt: &Mesh3Options) -> u64 {
    let r_max = m2.mesh.nodes.iter().map(|p| p[0]).fold(0.0, f64::max);
    let n = opt.segments_for(r_max) as u64;
    let per = opt.per_segment();
    let blk = &m2.mesh.blocks[0];
    let nn = blk.kind().nodes();
    let mut total = 0u64;
    for e in 0..blk.len() {
        let t = &blk.conn[e * nn..e * nn + 3];
        let m = t
            .iter()
            .filter(|&&v| m2.mesh.nodes[v as usize][0] == 0.0)
            .count();
        total += per[m.min(2)] as u64 * n;
    }
    total
}

struct Layout {
    nseg: usize,
    full: bool,
    /// Per 2D corner node: first 3D id and whether on the axis.
    base: Vec<u32>,
    axis: Vec<bool>,
    /// Mid nodes: per 2D edge (type A ring or single), per corner (type B), per edge (type C).
    a_base: Vec<u32>,
    a_single: Vec<bool>,
    b_base: Vec<u32>,
    c_base: Vec<u32>,
}

impl Layout {
    fn ring(&self, k: usize) -> usize {
        if self.full {
            k % self.nseg
        } else {
            k
        }
    }
    fn node(&self, v: u32, k: usize) -> u32 {
        let v = v as usize;
        if self.axis[v] {
            self.base[v]
        } else {
            self.base[v] + self.ring(k) as u32
        }
    }
    fn mid_a(&self, e: u32, k: usize) -> u32 {
        let e = e as usize;
        if self.a_single[e] {
            self.a_base[e]
        } else {
            self.a_base[e] + self.ring(k) as u32
        }
    }
    fn mid_b(&self, v: u32, k: usize) -> u32 {
        self.b_base[v as usize] + k as u32
    }
    fn mid_c(&self, e: u32, k: usize) -> u32 {
        self.c_base[e as usize] + k as u32
    }
}

/// One corner of a 3D element: 2D node and ring.
#[derive(Clone, Copy)]
struct Corner {
    v: u32,
    k: usize,
}

/// Revolves a 2D mesh (module documentation). For `order = 2` the 2D mesh's mid-side
/// positions are used (a linear 2D mesh works too: [`Mesh2::edge_mid`] is always filled).
///
/// # Errors
/// Bad options, or more elements than the limit.
pub fn revolve(m2: &Mesh2, opt: &Mesh3Options) -> Result<Mesh, MeshError> {
    opt.validate()?;
    let count = count_elements(m2, opt);
    if count > opt.max_elements as u64 {
        return Err(MeshError::TooLarge {
            estimate: count,
            limit: opt.max_elements as u64,
        });
    }
    let mesh2 = &m2.mesh;
    let nc = m2.corner_nodes;
    let rz: Vec<[f64; 2]> = mesh2.nodes[..nc].iter().map(|p| [p[0], p[1]]).collect();
    let r_max = rz.iter().map(|p| p[0]).fold(0.0, f64::max);
    let nseg = opt.segments_for(r_max);
    let full = opt.full();
    let nring = if full { nseg } else { nseg + 1 };
    let dtheta = opt.sector_deg.to_radians() / nseg as f64;
    let quadratic = opt.order == 2;
    let pos = |r: f64, z: f64, th: f64| [r * th.cos(), r * th.sin(), z];
    // Layout of node ids.
    let axis: Vec<bool> = rz.iter().map(|p| p[0] == 0.0).collect();
    let mut base = Vec::with_capacity(nc);
    let mut next: u64 = 0;
    for &a in &axis {
        base.push(next as u32);
        next += if a { 1 } else { nring as u64 };
    }
    let ne = m2.edge_nodes.len();
    let (mut a_base, mut a_single, mut b_base, mut c_base) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    if quadratic {
        for e in 0..ne {
            let single = m2.edge_mid[e][0] == 0.0;
            a_base.push(next as u32);
            a_single.push(single);
            next += if single { 1 } else { nring as u64 };
        }
        for &a in &axis {
            b_base.push(next as u32);
            if !a {
                next += nseg as u64;
            }
        }
        for e in 0..ne {
            let [p, q] = m2.edge_nodes[e];
            c_base.push(next as u32);
            if !axis[p as usize] && !axis[q as usize] {
                next += nseg as u64;
            }
        }
    }
    if next > u32::MAX as u64 {
        return Err(MeshError::TooLarge {
            estimate: count,
            limit: opt.max_elements as u64,
        });
    }
    let lay = Layout {
        nseg,
        full,
        base,
        axis,
        a_base,
        a_single,
        b_base,
        c_base,
    };
    // Node coordinates.
    let mut nodes = vec![[0.0; 3]; next as usize];
    {
        let mut rings: Vec<(usize, [f64; 2], f64, usize)> = Vec::new(); // (first id, rz, θ0, count)
        for v in 0..nc {
            let n = if lay.axis[v] { 1 } else { nring };
            rings.push((lay.base[v] as usize, rz[v], 0.0, n));
        }
        if quadratic {
            for e in 0..ne {
                let n = if lay.a_single[e] { 1 } else { nring };
                rings.push((lay.a_base[e] as usize, m2.edge_mid[e], 0.0, n));
            }
            for v in 0..nc {
                if !lay.axis[v] {
                    rings.push((lay.b_base[v] as usize, rz[v], 0.5 * dtheta, nseg));
                }
            }
            for e in 0..ne {
                let [p, q] = m2.edge_nodes[e];
                if !lay.axis[p as usize] && !lay.axis[q as usize] {
                    rings.push((lay.c_base[e] as usize, m2.edge_mid[e], 0.5 * dtheta, nseg));
                }
            }
        }
        // Fill in parallel: split `nodes` into the rings' disjoint ranges.
        rings.sort_by_key(|r| r.0);
        let mut rest: &mut [[f64; 3]] = &mut nodes;
        let mut at = 0;
        let mut jobs = Vec::with_capacity(rings.len());
        for (first, p, th0, n) in rings {
            let (_, tail) = rest.split_at_mut(first - at);
            let (mine, tail) = tail.split_at_mut(n);
            jobs.push((mine, p, th0));
            rest = tail;
            at = first + n;
        }
        jobs.into_par_iter().for_each(|(mine, p, th0)| {
            for (k, out) in mine.iter_mut().enumerate() {
                *out = if p[0] == 0.0 {
                    [0.0, 0.0, p[1]]
                } else {
                    pos(p[0], p[1], th0 + k as f64 * dtheta)
                };
            }
        });
    }
    // Triangles by class.
    let blk2 = &mesh2.blocks[0];
    let nn2 = blk2.kind().nodes();
    let ntri = blk2.len();
    let mut class: [Vec<u32>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    for t in 0..ntri {
        let c = &blk2.conn[t * nn2..t * nn2 + 3];
        let m = c.iter().filter(|&&v| lay.axis[v as usize]).count();
        if m > 2 {
            return Err(MeshError::Internal(format!(
                "triangle {t} has all vertices on the axis"
            )));
        }
        class[m].push(t as u32);
    }
    let per = opt.per_segment();
    let tet_kind = if quadratic {
        CellKind::Tet10
    } else {
        CellKind::Tet4
    };
    // Blocks: 0 wedges, 1 pyramids, 2 tetrahedra (empty ones dropped at the end).
    let wedge_mode = opt.elements == Elements::Wedge;
    let kinds = [CellKind::Wedge6, CellKind::Pyr5, tet_kind];
    let mut bl: Vec<CellBlock> = kinds.iter().map(|&k| CellBlock::new(k)).collect();
    // Per class: (block, element offset in block).
    let mut offsets = [(0usize, 0usize); 3];
    {
        let mut at = [0usize; 3];
        for m in 0..3 {
            let n = class[m].len() * per[m] * nseg;
            let b = match (wedge_mode, m) {
                (true, 0) => 0,
                (true, 1) => 1,
                _ => 2,
            };
            offsets[m] = (b, at[b]);
            at[b] += n;
        }
        for b in 0..3 {
            bl[b].conn = vec![0; at[b] * kinds[b].nodes()];
            bl[b].tissue = vec![0; at[b]];
        }
    }
    let coords = |c: Corner| -> [f64; 3] { nodes[lay.node(c.v, c.k) as usize] };
    let tri_edges = &m2.tri_edges;
    // The edge id of 2D nodes (p, q) within triangle t.
    let edge_of = |t: usize, p: u32, q: u32| -> u32 {
        let c = &blk2.conn[t * nn2..t * nn2 + 3];
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            if (a == p && b == q) || (a == q && b == p) {
                return tri_edges[t][k];
            }
        }
        u32::MAX
    };
    let mid = |t: usize, s: usize, p: Corner, q: Corner| -> u32 {
        if p.v == q.v {
            return lay.mid_b(p.v, s);
        }
        let e = edge_of(t, p.v, q.v);
        let (ap, aq) = (lay.axis[p.v as usize], lay.axis[q.v as usize]);
        if ap || aq || p.k == q.k {
            let k = if ap { q.k } else { p.k };
            lay.mid_a(e, k)
        } else {
            lay.mid_c(e, s)
        }
    };
    let orient_tet = |c: &mut [Corner; 4]| {
        let p: Vec<[f64; 3]> = c.iter().map(|&x| coords(x)).collect();
        let d = |i: usize| [p[i][0] - p[0][0], p[i][1] - p[0][1], p[i][2] - p[0][2]];
        let (a, b, e) = (d(1), d(2), d(3));
        let det = a[0] * (b[1] * e[2] - b[2] * e[1]) - a[1] * (b[0] * e[2] - b[2] * e[0])
            + a[2] * (b[0] * e[1] - b[1] * e[0]);
        if det < 0.0 {
            c.swap(2, 3);
        }
    };
    let write_tet = |out: &mut [u32], c: [Corner; 4], t: usize, s: usize| {
        for i in 0..4 {
            out[i] = lay.node(c[i].v, c[i].k);
        }
        if quadratic {
            let pairs = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)];
            for (j, (a, b)) in pairs.iter().enumerate() {
                out[4 + j] = mid(t, s, c[*a], c[*b]);
            }
        }
    };
    let tissue2 = &blk2.tissue;
    for m in 0..3 {
        let (bidx, off) = offsets[m];
        let is_wedge = bidx == 0;
        let is_pyr = bidx == 1;
        let cnt = per[m] * nseg;
        let tris = &class[m];
        if tris.is_empty() {
            continue;
        }
        let nper = kinds[bidx].nodes();
        let blk = &mut bl[bidx];
        let conn = &mut blk.conn[off * nper..(off + tris.len() * cnt) * nper];
        let tis = &mut blk.tissue[off..off + tris.len() * cnt];
        conn.par_chunks_mut(cnt * nper)
            .zip(tis.par_chunks_mut(cnt))
            .zip(tris.par_iter())
            .for_each(|((out, tout), &t)| {
                let t = t as usize;
                tout.fill(tissue2[t]);
                let c = &blk2.conn[t * nn2..t * nn2 + 3];
                // Rotate so that axis vertices come first (m = 1: a on the axis; m = 2: a, b).
                let rot = match m {
                    1 => (0..3).find(|&i| lay.axis[c[i] as usize]).unwrap(),
                    2 => (0..3).find(|&i| !lay.axis[c[i] as usize]).unwrap() + 1,
                    _ => 0,
                };
                let (a, b, cc) = (c[rot % 3], c[(rot + 1) % 3], c[(rot + 2) % 3]);
                for s in 0..nseg {
                    let o = &mut out[s * per[m] * nper..(s + 1) * per[m] * nper];
                    match m {
                        0 => {
                            // Positive wedge: bottom (a, c, b) at ring s, top at s + 1.
                            let w = [
                                Corner { v: a, k: s },
                                Corner { v: cc, k: s },
                                Corner { v: b, k: s },
                                Corner { v: a, k: s + 1 },
                                Corner { v: cc, k: s + 1 },
                                Corner { v: b, k: s + 1 },
                            ];
                            if is_wedge {
                                for i in 0..6 {
                                    o[i] = lay.node(w[i].v, w[i].k);
                                }
                            } else {
                                let id = |i: usize| lay.node(w[i].v, w[i].k);
                                // Canonical form: smallest vertex at position 0.
                                let mn = (0..6).min_by_key(|&i| id(i)).unwrap();
                                let flip = |i: usize| -> usize {
                                    // (b0,b1,b2,t0,t1,t2) -> (t0,t2,t1,b0,b2,b1)
                                    [3, 5, 4, 0, 2, 1][i]
                                };
                                let mut perm: [usize; 6] = [0, 1, 2, 3, 4, 5];
                                if mn >= 3 {
                                    perm = perm.map(flip);
                                }
                                let pos0 = perm.iter().position(|&x| x == mn).unwrap();
                                let r = pos0 % 3;
                                let rotp = |i: usize| -> usize {
                                    let (lvl, j) = (i / 3, i % 3);
                                    lvl * 3 + (j + r) % 3
                                };
                                let q: [usize; 6] = std::array::from_fn(|i| perm[rotp(i)]);
                                let v = |i: usize| w[q[i]];
                                let iv = |i: usize| id(q[i]);
                                let tets: [[usize; 4]; 3] = if iv(1).min(iv(5)) < iv(2).min(iv(4)) {
                                    [[0, 1, 2, 5], [0, 1, 5, 4], [0, 4, 5, 3]]
                                } else {
                                    [[0, 1, 2, 4], [0, 4, 2, 5], [0, 4, 5, 3]]
                                };
                                for (j, tt) in tets.iter().enumerate() {
                                    let mut cs = [v(tt[0]), v(tt[1]), v(tt[2]), v(tt[3])];
                                    orient_tet(&mut cs);
                                    write_tet(&mut o[j * nper..(j + 1) * nper], cs, t, s);
                                }
                            }
                        }
                        1 => {
                            let apex = Corner { v: a, k: s };
                            let q = [
                                Corner { v: b, k: s },
                                Corner { v: cc, k: s },
                                Corner { v: cc, k: s + 1 },
                                Corner { v: b, k: s + 1 },
                            ];
                            if is_pyr {
                                // Base with its right-hand normal toward the apex:
                                // tet (q0, q1, q2, apex) positive.
                                let mut cs = [q[0], q[1], q[2], apex];
                                orient_tet(&mut cs);
                                let base = if cs[3].v == apex.v {
                                    q
                                } else {
                                    [q[0], q[3], q[2], q[1]]
                                };
                                for i in 0..4 {
                                    o[i] = lay.node(base[i].v, base[i].k);
                                }
                                o[4] = lay.node(apex.v, apex.k);
                                continue;
                            }
                            let ids: Vec<u32> = q.iter().map(|x| lay.node(x.v, x.k)).collect();
                            let mn = (0..4).min_by_key(|&i| ids[i]).unwrap();
                            let tets = if mn % 2 == 0 {
                                [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
                            } else {
                                [[q[0], q[1], q[3]], [q[1], q[2], q[3]]]
                            };
                            for (j, tr) in tets.iter().enumerate() {
                                let mut cs = [apex, tr[0], tr[1], tr[2]];
                                orient_tet(&mut cs);
                                write_tet(&mut o[j * nper..(j + 1) * nper], cs, t, s);
                            }
                        }
                        _ => {
                            let mut cs = [
                                Corner { v: a, k: s },
                                Corner { v: b, k: s },
                                Corner { v: cc, k: s },
                                Corner { v: cc, k: s + 1 },
                            ];
                            orient_tet(&mut cs);
                            write_tet(&mut o[..nper], cs, t, s);
                        }
                    }
                }
            });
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
    // Element range of triangle t at segment s: (global first, count).
    let mut tri_slot = vec![(0u8, 0u32); ntri]; // (class, index in class)
    for m in 0..3 {
        for (i, &t) in class[m].iter().enumerate() {
            tri_slot[t as usize] = (m as u8, i as u32);
        }
    }
    let block_off = mesh.block_offsets();
    let global_of = |t: usize, s: usize| -> (usize, usize) {
        let (m, i) = tri_slot[t];
        let m = m as usize;
        let (b, off) = offsets[m];
        let first = block_off[block_pos[b]] + off + (i as usize * nseg + s) * per[m];
        (first, per[m])
    };
    let find_face = |mesh: &Mesh, t: usize, s: usize, corners: &[u32]| -> Option<Face> {
        let mut want: Vec<u32> = corners.to_vec();
        want.sort_unstable();
        let (first, n) = global_of(t, s);
        for e in first..first + n {
            let (b, le) = mesh.locate(e);
            let blk = &mesh.blocks[b];
            let kind = blk.kind();
            let el = blk.element(le);
            for side in 0..kind.sides() {
                let f = kind.face(side);
                let nc = if f.len() == 4 || f.len() == 8 { 4 } else { 3 };
                if nc != want.len() {
                    continue;
                }
                let mut got: Vec<u32> = f[..nc].iter().map(|&i| el[i]).collect();
                got.sort_unstable();
                if got == want {
                    return Some(Face {
                        element: e as u32,
                        side: side as u8,
                    });
                }
            }
        }
        None
    };
    let mut boundaries = Vec::new();
    for (bi, b2) in mesh2.boundaries.iter().enumerate() {
        let mut faces = Vec::new();
        let mut extra_nodes = Vec::new();
        for &(t, l) in &m2.boundary_edges[bi] {
            let t = t as usize;
            let c = &blk2.conn[t * nn2..t * nn2 + 3];
            let (p, q) = (c[l as usize], c[(l as usize + 1) % 3]);
            let (ap, aq) = (lay.axis[p as usize], lay.axis[q as usize]);
            if ap && aq {
                // On the axis: a line in 3D, only nodes.
                extra_nodes.push(lay.node(p, 0));
                extra_nodes.push(lay.node(q, 0));
                if quadratic {
                    extra_nodes.push(lay.mid_a(tri_edges[t][l as usize], 0));
                }
                continue;
            }
            for s in 0..nseg {
                let quad = [
                    lay.node(p, s),
                    lay.node(q, s),
                    lay.node(q, s + 1),
                    lay.node(p, s + 1),
                ];
                let mut wanted: Vec<Vec<u32>> = Vec::new();
                if ap || aq {
                    let mut tri: Vec<u32> = quad.to_vec();
                    tri.sort_unstable();
                    tri.dedup();
                    wanted.push(tri);
                } else if wedge_mode {
                    wanted.push(quad.to_vec());
                } else {
                    let mn = (0..4).min_by_key(|&i| quad[i]).unwrap();
                    let (d0, d2) = (quad[mn], quad[(mn + 2) % 4]);
                    wanted.push(vec![d0, quad[(mn + 1) % 4], d2]);
                    wanted.push(vec![d0, d2, quad[(mn + 3) % 4]]);
                }
                for w in wanted {
                    match find_face(&mesh, t, s, &w) {
                        Some(f) => faces.push(f),
                        None => {
                            return Err(MeshError::Internal(format!(
                                "boundary {}: face of triangle {t} segment {s} not found",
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
        for (name, s, ring) in [("sector_start", 0, 0), ("sector_end", nseg - 1, nseg)] {
            let mut faces = Vec::with_capacity(ntri);
            for t in 0..ntri {
                let c = &blk2.conn[t * nn2..t * nn2 + 3];
                let w: Vec<u32> = c.iter().map(|&v| lay.node(v, ring)).collect();
                match find_face(&mesh, t, s, &w) {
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
        let mut nodes: Vec<u32> = faces.iter().flat_map(|f| mesh.face_nodes(*f)).collect();
        nodes.extend(extra);
        nodes.sort_unstable();
        nodes.dedup();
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
