//! One triangle swept about the axis: its case (prism, finer rings, vertices on the axis), the
//! node ids of the rings, the conforming rule for lateral faces and the elements of each
//! segment (prisms split after Dompierre, Labbé, Vallet & Camarero, 8th International Meshing
//! Roundtable, 1999), as described in the parent module's docs.

/// How one triangle is swept: its vertices reordered as the case names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Case {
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
    pub(super) fn per_segment(self, wedge_mode: bool) -> [usize; 3] {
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
pub(super) struct Sweep {
    pub(super) case: Case,
    pub(super) v: [u32; 3],
    pub(super) segments: usize,
}

pub(super) fn classify(tri: [u32; 3], count: &[u32]) -> Result<Sweep, String> {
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
pub(super) struct Rings {
    pub(super) full: bool,
    pub(super) count: Vec<u32>,
    pub(super) base: Vec<u32>,
}

impl Rings {
    /// Nodes of the ring of 2D node `v`: one on the axis, `n` closed, `n + 1` over a sector.
    pub(super) fn len(&self, v: usize) -> usize {
        match self.count[v] as usize {
            0 => 1,
            n if self.full => n,
            n => n + 1,
        }
    }

    /// Node `i` of the ring of 2D node `v` (the axis node itself for a node on the axis).
    pub(super) fn node(&self, v: u32, i: usize) -> u32 {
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
    pub(super) fn span(&self, v: u32, j: usize, m: usize) -> Span {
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
pub(super) enum Span {
    Axis(u32),
    Coarse([u32; 2]),
    Fine([u32; 3]),
}

impl Span {
    pub(super) fn first(self) -> u32 {
        match self {
            Span::Axis(a) => a,
            Span::Coarse(c) => c[0],
            Span::Fine(f) => f[0],
        }
    }
    pub(super) fn last(self) -> u32 {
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
pub(super) fn lateral_faces(
    rings: &Rings,
    p: u32,
    q: u32,
    j: usize,
    m: usize,
    wedge: bool,
) -> Vec<Vec<u32>> {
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
pub(super) struct Out {
    pub(super) conn: [Vec<u32>; 3],
    pub(super) tissue: [Vec<u16>; 3],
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
    pub(super) fn segment(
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
