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

mod grading;
mod quadratic;
mod sweep;

use rayon::prelude::*;

use crate::mesh2::Mesh2;
use crate::types::{Boundary, CellBlock, CellKind, Face, Mesh};
use crate::MeshError;
pub use grading::{ring_counts, FINER_LEVELS, MAX_ARC_OVER_EDGE};
use quadratic::quadratic;
use sweep::{classify, lateral_faces, Out, Rings, Sweep};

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
