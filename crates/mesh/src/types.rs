//! The mesh value: nodes, element blocks with a tissue per element, named boundary sets.

use eyeforge_core::{Side, TissueName};
use serde::{Deserialize, Serialize};

/// Element kinds, with eyeforge's (= Gmsh's) corner ordering and positive orientation.
///
/// Local node order (0-based): `Tri3` counter-clockwise in `(r, z)`; `Tri6` corners then
/// mid-side nodes of edges (0,1), (1,2), (2,0); `Tet4` with `det(p1−p0, p2−p0, p3−p0) > 0`;
/// `Tet10` corners then mid-edge nodes of (0,1), (1,2), (0,2), (0,3), (1,3), (2,3) (the
/// Abaqus/VTK order; writers permute for Gmsh); `Wedge6` bottom triangle (0,1,2) whose
/// right-hand normal points toward the top triangle (3,4,5), node `i + 3` above node `i`;
/// `Wedge15` its corners then mid-edge nodes of (0,1), (1,2), (2,0), (3,4), (4,5), (5,3),
/// (0,3), (1,4), (2,5) (Abaqus C3D15, FEBio penta15); `Pyr13` the pyramid's corners then
/// mid-edge nodes of (0,1), (1,2), (2,3), (3,0), (0,4), (1,4), (2,4), (3,4) (VTK, FEBio
/// pyra13).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    /// 3-node triangle.
    Tri3,
    /// 6-node triangle.
    Tri6,
    /// 4-node tetrahedron.
    Tet4,
    /// 10-node tetrahedron.
    Tet10,
    /// 6-node wedge (prism).
    Wedge6,
    /// 5-node pyramid: base quadrilateral (0,1,2,3) whose right-hand normal points toward the
    /// apex 4 (the wedge mode's elements at the axis).
    Pyr5,
    /// 15-node wedge.
    Wedge15,
    /// 13-node pyramid.
    Pyr13,
}

impl CellKind {
    /// Nodes per element.
    pub fn nodes(self) -> usize {
        match self {
            CellKind::Tri3 => 3,
            CellKind::Tri6 => 6,
            CellKind::Tet4 => 4,
            CellKind::Tet10 => 10,
            CellKind::Wedge6 => 6,
            CellKind::Pyr5 => 5,
            CellKind::Wedge15 => 15,
            CellKind::Pyr13 => 13,
        }
    }

    /// Corner nodes per element.
    pub fn corners(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Tri6 => 3,
            CellKind::Tet4 | CellKind::Tet10 => 4,
            CellKind::Wedge6 | CellKind::Wedge15 => 6,
            CellKind::Pyr5 | CellKind::Pyr13 => 5,
        }
    }

    /// The linear kind with the same corners.
    pub fn linear(self) -> CellKind {
        match self {
            CellKind::Tri6 => CellKind::Tri3,
            CellKind::Tet10 => CellKind::Tet4,
            CellKind::Wedge15 => CellKind::Wedge6,
            CellKind::Pyr13 => CellKind::Pyr5,
            k => k,
        }
    }

    /// The quadratic kind with the same corners.
    pub fn quadratic_of(self) -> CellKind {
        match self {
            CellKind::Tri3 => CellKind::Tri6,
            CellKind::Tet4 => CellKind::Tet10,
            CellKind::Wedge6 => CellKind::Wedge15,
            CellKind::Pyr5 => CellKind::Pyr13,
            k => k,
        }
    }

    /// The element's edges as pairs of local corner nodes, in the order of its mid-edge
    /// nodes (quadratic kinds: edge `i` has mid node `corners() + i`).
    pub fn edges(self) -> &'static [(usize, usize)] {
        match self.linear() {
            CellKind::Tri3 => &[(0, 1), (1, 2), (2, 0)],
            CellKind::Tet4 => &[(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)],
            CellKind::Wedge6 => &[
                (0, 1),
                (1, 2),
                (2, 0),
                (3, 4),
                (4, 5),
                (5, 3),
                (0, 3),
                (1, 4),
                (2, 5),
            ],
            _ => &[
                (0, 1),
                (1, 2),
                (2, 3),
                (3, 0),
                (0, 4),
                (1, 4),
                (2, 4),
                (3, 4),
            ],
        }
    }

    /// Dimension of the element.
    pub fn dim(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Tri6 => 2,
            _ => 3,
        }
    }

    /// Whether the element is quadratic.
    pub fn quadratic(self) -> bool {
        matches!(
            self,
            CellKind::Tri6 | CellKind::Tet10 | CellKind::Wedge15 | CellKind::Pyr13
        )
    }

    /// Local nodes of face (3D) or edge (2D) `side`, in the Abaqus side numbering (`S1` = 0)
    /// and node order: corners first, then mid-side nodes (quadratic). Abaqus lists each face
    /// so that its right-hand normal points into the element; [`CellKind::face_outward`]
    /// reverses it.
    ///
    /// Tri: S1 (0,1), S2 (1,2), S3 (2,0). Tet: S1 (0,1,2), S2 (0,3,1), S3 (1,3,2),
    /// S4 (2,3,0). Wedge: S1 (0,1,2), S2 (3,5,4), S3 (0,3,4,1), S4 (1,4,5,2), S5 (2,5,3,0).
    /// Pyramid: S1 (0,1,2,3), S2 (0,4,1), S3 (1,4,2), S4 (2,4,3), S5 (3,4,0). Quadratic
    /// faces list the mid-edge nodes of their edges in the same cyclic order.
    pub fn face(self, side: usize) -> Vec<usize> {
        match self {
            CellKind::Tri3 => [[0, 1], [1, 2], [2, 0]][side].to_vec(),
            CellKind::Tri6 => [[0, 1, 3], [1, 2, 4], [2, 0, 5]][side].to_vec(),
            CellKind::Tet4 => [[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]][side].to_vec(),
            CellKind::Tet10 => [
                [0, 1, 2, 4, 5, 6],
                [0, 3, 1, 7, 8, 4],
                [1, 3, 2, 8, 9, 5],
                [2, 3, 0, 9, 7, 6],
            ][side]
                .to_vec(),
            CellKind::Pyr5 => match side {
                0 => vec![0, 1, 2, 3],
                1 => vec![0, 4, 1],
                2 => vec![1, 4, 2],
                3 => vec![2, 4, 3],
                _ => vec![3, 4, 0],
            },
            CellKind::Wedge6 => match side {
                0 => vec![0, 1, 2],
                1 => vec![3, 5, 4],
                2 => vec![0, 3, 4, 1],
                3 => vec![1, 4, 5, 2],
                _ => vec![2, 5, 3, 0],
            },
            CellKind::Wedge15 => match side {
                0 => vec![0, 1, 2, 6, 7, 8],
                1 => vec![3, 5, 4, 11, 10, 9],
                2 => vec![0, 3, 4, 1, 12, 9, 13, 6],
                3 => vec![1, 4, 5, 2, 13, 10, 14, 7],
                _ => vec![2, 5, 3, 0, 14, 11, 12, 8],
            },
            CellKind::Pyr13 => match side {
                0 => vec![0, 1, 2, 3, 5, 6, 7, 8],
                1 => vec![0, 4, 1, 9, 10, 5],
                2 => vec![1, 4, 2, 10, 11, 6],
                3 => vec![2, 4, 3, 11, 12, 7],
                _ => vec![3, 4, 0, 12, 9, 8],
            },
        }
    }

    /// Number of faces (3D) or edges (2D).
    pub fn sides(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Tri6 => 3,
            CellKind::Tet4 | CellKind::Tet10 => 4,
            CellKind::Wedge6 | CellKind::Pyr5 | CellKind::Wedge15 | CellKind::Pyr13 => 5,
        }
    }

    /// Local nodes of `side` ordered so that the right-hand normal points out of the element
    /// (2D: the element on the left walking along the edge); mid-side nodes follow the corners
    /// in the matching order.
    pub fn face_outward(self, side: usize) -> Vec<usize> {
        let f = self.face(side);
        match (self, f.len()) {
            // Triangles: (0,1) already has the element on its left (counter-clockwise).
            (CellKind::Tri3 | CellKind::Tri6, _) => f,
            (_, 3) => vec![f[0], f[2], f[1]],
            (_, 4) => vec![f[0], f[3], f[2], f[1]],
            // Quadratic triangle face (a, b, c, ab, bc, ca) reversed: (a, c, b, ca, bc, ab).
            (_, 6) => vec![f[0], f[2], f[1], f[5], f[4], f[3]],
            // Quadratic quadrilateral (a, b, c, d, ab, bc, cd, da): (a, d, c, b, da, cd, bc, ab).
            (_, 8) => vec![f[0], f[3], f[2], f[1], f[7], f[6], f[5], f[4]],
            _ => f,
        }
    }
}

/// Elements of one kind, with the tissue index of each.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CellBlock {
    /// Kind (all elements of the block).
    pub kind: Option<CellKind>,
    /// Connectivity, `kind.nodes()` node indices per element, flat.
    pub conn: Vec<u32>,
    /// Tissue index (into [`Mesh::tissues`]) per element.
    pub tissue: Vec<u16>,
}

impl CellBlock {
    /// An empty block of `kind`.
    pub fn new(kind: CellKind) -> Self {
        Self {
            kind: Some(kind),
            conn: Vec::new(),
            tissue: Vec::new(),
        }
    }

    /// The kind.
    pub fn kind(&self) -> CellKind {
        self.kind.expect("cell block without a kind")
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.tissue.len()
    }

    /// Whether the block is empty.
    pub fn is_empty(&self) -> bool {
        self.tissue.is_empty()
    }

    /// Nodes of element `e` (block-local index).
    pub fn element(&self, e: usize) -> &[u32] {
        let n = self.kind().nodes();
        &self.conn[e * n..(e + 1) * n]
    }
}

/// One face (3D) or edge (2D) of an element: `element` is the global element index (blocks in
/// order), `side` the Abaqus side number minus one ([`CellKind::face`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Face {
    /// Global element index.
    pub element: u32,
    /// Local side, 0-based.
    pub side: u8,
}

/// A named boundary: its faces (from the side of the first tissue in its name) and nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Boundary {
    /// Name (`anterior_cornea`, `outer_sclera`, `cornea_aqueous`, `axis`, `sector_start`…).
    pub name: String,
    /// The tissue whose elements own the faces (`*` for the axis and sector cuts, whose faces
    /// belong to every tissue there).
    pub owner: String,
    /// What is on the other side.
    pub other: Side,
    /// Faces (2D: edges), sorted.
    pub faces: Vec<Face>,
    /// Every node on those faces (corners and mid-side nodes), sorted, unique.
    pub nodes: Vec<u32>,
}

/// A conforming multi-material mesh.
///
/// 2D meshes are the meridional half-section: nodes `(r, z, 0)` mm, triangles
/// counter-clockwise. 3D meshes: nodes `(x, y, z)` mm with `z` the eye axis,
/// `x = r cos θ`, `y = r sin θ`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// 2 or 3.
    pub dim: usize,
    /// Node coordinates.
    pub nodes: Vec<[f64; 3]>,
    /// Element blocks; the global element index runs through the blocks in order.
    pub blocks: Vec<CellBlock>,
    /// Tissue names, indexed by [`CellBlock::tissue`].
    pub tissues: Vec<TissueName>,
    /// Named boundaries.
    pub boundaries: Vec<Boundary>,
    /// Notes from meshing (refinement limits hit, …).
    pub warnings: Vec<String>,
}

impl Mesh {
    /// Total number of elements.
    pub fn num_elements(&self) -> usize {
        self.blocks.iter().map(|b| b.len()).sum()
    }

    /// `(block, block-local index)` of global element `e`.
    pub fn locate(&self, e: usize) -> (usize, usize) {
        let mut e = e;
        for (b, blk) in self.blocks.iter().enumerate() {
            if e < blk.len() {
                return (b, e);
            }
            e -= blk.len();
        }
        panic!("element index out of range")
    }

    /// Global index of the first element of each block.
    pub fn block_offsets(&self) -> Vec<usize> {
        let mut off = Vec::with_capacity(self.blocks.len());
        let mut acc = 0;
        for b in &self.blocks {
            off.push(acc);
            acc += b.len();
        }
        off
    }

    /// Node indices of `face`, in [`CellKind::face_outward`] order.
    pub fn face_nodes(&self, face: Face) -> Vec<u32> {
        let (b, e) = self.locate(face.element as usize);
        let blk = &self.blocks[b];
        let el = blk.element(e);
        blk.kind()
            .face_outward(face.side as usize)
            .into_iter()
            .map(|i| el[i])
            .collect()
    }

    /// The nodes of `faces`, sorted, each once.
    pub fn nodes_of_faces(&self, faces: &[Face]) -> Vec<u32> {
        let mut nodes: Vec<u32> = faces.iter().flat_map(|&f| self.face_nodes(f)).collect();
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }

    /// The boundary called `name`.
    pub fn boundary(&self, name: &str) -> Option<&Boundary> {
        self.boundaries.iter().find(|b| b.name == name)
    }
}

/// Name of the boundary between sides `a` and `b`, and which side owns its faces:
/// `anterior_cornea` (cornea/outside), `outer_sclera` (sclera/outside), `<t>_outside`, `axis`,
/// else `<a>_<b>` with `a` the earlier tissue in [`eyeforge_model::TISSUES`] order (then by
/// name). Returns `(name, first, second)`, the first side the faces' owner.
pub fn boundary_name(a: &Side, b: &Side) -> (String, Side, Side) {
    let rank = |s: &Side| -> (usize, String) {
        match s {
            Side::Tissue(t) => (
                t.known()
                    .and_then(|k| eyeforge_core::Tissue::ALL.iter().position(|x| *x == k))
                    .unwrap_or(50),
                t.to_string(),
            ),
            Side::Outside => (100, String::new()),
            Side::Axis => (101, String::new()),
            Side::Cut => (102, String::new()),
        }
    };
    let (first, second) = if rank(a) <= rank(b) { (a, b) } else { (b, a) };
    let name = match (first, second) {
        (t, Side::Outside) => eyeforge_model::outer_surface_name(t),
        (_, Side::Axis) => "axis".to_string(),
        _ => format!("{first}_{second}"),
    };
    (name, first.clone(), second.clone())
}
