//! Intraocular-pressure inflation of the eye wall: linear axisymmetric elasticity on the
//! model's quadratic (r, z) mesh (Zienkiewicz, Taylor & Zhu, 7th ed., §6.8: strains
//! `ε_rr = ∂u_r/∂r`, `ε_zz = ∂u_z/∂z`, `ε_θθ = u_r / r`, `γ_rz = ∂u_r/∂z + ∂u_z/∂r`, and the
//! isotropic `D` of eq. 6.77), solved by a sparse Cholesky factorisation (faer).
//!
//! The problem is the inflation test of the ocular-biomechanics literature:
//!
//! * **The wall** is every tissue with a solid material ([`wall_material`]: cornea, sclera,
//!   ciliary body, iris). **The contents** (aqueous, vitreous) and the lens floating in them
//!   are not meshed as solids: at a set intraocular pressure a fluid cavity is exactly a
//!   pressure on every face of the wall it wets, so the pressure acts on every boundary face
//!   of the wall that is neither the outer surface nor the axis (both faces of the iris, the
//!   ciliary body, the inner shell). This is the constant-pressure fluid cavity; a solid
//!   "fluid" with a small bulk modulus would add a stiffness no liquid has (the 9 %
//!   at the equator).
//! * **Supports**: `u_r = 0` on the axis (symmetry) and `u_z = 0` at the posterior pole,
//!   which removes the one rigid motion an axisymmetric body has. A closed cavity's pressure
//!   has no resultant, so the pole carries no load ([`Inflation::resultant_z`]).
//! * A part of the wall that touches the supported part nowhere (a detached iris in a
//!   hand-made model) would float; it is left out with a warning.

use std::collections::{BTreeMap, HashMap};

use eyeforge_core::{Tissue, TissueName};
use eyeforge_mesh::{CellKind, Mesh};
use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};
use faer::Side;

use crate::fem::{edge3_shape, integrate, map, EDGE_RULE};
use crate::AnalysisError;

/// One millimetre of mercury in MPa (133.322 387 415 Pa, the conventional mmHg).
pub const MMHG_MPA: f64 = 133.322_387_415e-6;

/// An isotropic linear elastic material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Elastic {
    /// Young's modulus, MPa.
    pub e_mpa: f64,
    /// Poisson's ratio.
    pub nu: f64,
}

impl Elastic {
    /// The axisymmetric `D` in the order (rr, zz, θθ, rz) (ZTZ eq. 6.77).
    pub fn d(&self) -> [[f64; 4]; 4] {
        let (e, v) = (self.e_mpa, self.nu);
        let f = e / ((1.0 + v) * (1.0 - 2.0 * v));
        let (a, b, g) = (f * (1.0 - v), f * v, f * (1.0 - 2.0 * v) / 2.0);
        [
            [a, b, b, 0.0],
            [b, a, b, 0.0],
            [b, b, a, 0.0],
            [0.0, 0.0, 0.0, g],
        ]
    }
}

/// The wall's constitutive law.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Law {
    /// Linear elasticity at small strain ([`Inflation::solve`]).
    #[default]
    Linear,
    /// The compressible neo-Hookean solid at finite strain, with the same small-strain `E`
    /// and `ν` ([`crate::neo_hookean`], [`Inflation::solve_neo_hookean`]).
    NeoHookean,
}

/// Tissues that fill the cavity rather than bound it: the pressure acts on their faces.
pub const CONTENTS: [Tissue; 3] = [Tissue::Aqueous, Tissue::Vitreous, Tissue::Lens];

/// Whether the tissue called `name` is one of the [`CONTENTS`].
pub fn is_content(name: &str) -> bool {
    Tissue::from_name(name).is_some_and(|t| CONTENTS.contains(&t))
}

/// The wall material of `tissue` from the one table ([`eyeforge_model::materials`]; the
/// Ogden iris and ciliary body by their small-strain modulus), `None` for the contents.
pub fn wall_material(tissue: &str) -> Option<Elastic> {
    if is_content(tissue) {
        return None;
    }
    let m = eyeforge_model::materials::material(tissue);
    Some(Elastic {
        e_mpa: m.e_mpa,
        nu: m.nu,
    })
}

/// A wall element: global element index, nodes, tissue index and material.
#[derive(Clone, Debug)]
pub struct WallElement {
    /// Global element index in the mesh.
    pub element: usize,
    /// Its kind.
    pub kind: CellKind,
    /// Its nodes (the mesh's order).
    pub nodes: Vec<u32>,
    /// Tissue index into the mesh's tissues.
    pub tissue: usize,
    /// Its material.
    pub material: Elastic,
}

/// A face the pressure acts on: the wall element, its side, and the face's nodes in
/// [`CellKind::face_outward`] order (2D: `(a, b, mid)` with the element on the left walking
/// from `a` to `b`).
#[derive(Clone, Debug)]
pub struct LoadedFace {
    /// Index into [`Wall::elements`].
    pub element: usize,
    /// Side, 0-based (Abaqus `S1` = 0).
    pub side: usize,
    /// Face nodes.
    pub nodes: Vec<u32>,
}

/// A support: a node set and the degrees of freedom (1-based, Abaqus numbering) held at zero.
#[derive(Clone, Debug, PartialEq)]
pub struct Support {
    /// Node set name in the decks.
    pub name: String,
    /// Its nodes.
    pub nodes: Vec<u32>,
    /// First and last fixed degree of freedom.
    pub dofs: (usize, usize),
}

/// The loaded wall of a 2D or 3D mesh: its elements, the faces its contents wet, and the
/// read-out nodes.
#[derive(Clone, Debug)]
pub struct Wall {
    /// 2 or 3.
    pub dim: usize,
    /// Node coordinates of the whole mesh, mm.
    pub x: Vec<[f64; 3]>,
    /// Wall elements.
    pub elements: Vec<WallElement>,
    /// Faces under pressure.
    pub loaded: Vec<LoadedFace>,
    /// The posterior pole.
    pub pole: u32,
    /// The corneal apex, when the mesh has a cornea.
    pub apex: Option<u32>,
    /// The equator's node(s) on the outer surface.
    pub equator: Vec<u32>,
    /// Tissue names of the mesh.
    pub tissues: Vec<TissueName>,
    /// What was left out and why.
    pub warnings: Vec<String>,
}

/// A face's corner nodes, sorted (padded with `u32::MAX`): the same key from every element
/// that has the face. `nodes` is the face's node list (corners first): 2D edges have 2
/// corners, 3D faces 3 or 4 (6 and 8 nodes when quadratic).
fn face_key(dim: usize, nodes: &[u32]) -> [u32; 4] {
    let n = match (dim, nodes.len()) {
        (2, _) => 2,
        (_, 4 | 8) => 4,
        (_, n) => n.min(3),
    };
    let mut k = [u32::MAX; 4];
    k[..n].copy_from_slice(&nodes[..n]);
    k.sort_unstable();
    k
}

impl Wall {
    /// The wall of `mesh` (elements of the kinds `kinds`) with its analysis sets
    /// ([`eyeforge_mesh::sets::analysis_sets`]), materials from `material` (`None`: the
    /// contents): the elements connected to the posterior pole, and their boundary faces that
    /// are neither the outer surface, the axis nor a sector cut.
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] for an element kind not in `kinds`, no posterior pole, no
    /// wall, or nothing to load.
    pub fn select(
        mesh: &Mesh,
        kinds: &[CellKind],
        material: impl Fn(&str) -> Option<Elastic>,
    ) -> Result<Self, AnalysisError> {
        let bad = |m: String| Err(AnalysisError::BadMesh(m));
        let mut elements = Vec::new();
        let offsets = mesh.block_offsets();
        for (b, blk) in mesh.blocks.iter().enumerate() {
            if !kinds.contains(&blk.kind()) {
                return bad(format!(
                    "the inflation analysis takes elements of the kinds {kinds:?}, the mesh has {:?}",
                    blk.kind()
                ));
            }
            for e in 0..blk.len() {
                let t = blk.tissue[e] as usize;
                let Some(m) = material(&mesh.tissues[t]) else {
                    continue;
                };
                elements.push(WallElement {
                    element: offsets[b] + e,
                    kind: blk.kind(),
                    nodes: blk.element(e).to_vec(),
                    tissue: t,
                    material: m,
                });
            }
        }
        if elements.is_empty() {
            return bad("the mesh has no wall tissue (cornea, sclera, …) to load".into());
        }
        let set_nodes = |name: &str| mesh.boundary(name).map(|b| b.nodes.clone());
        let Some(pole) = set_nodes("posterior_pole").and_then(|n| n.first().copied()) else {
            return bad("the mesh has no posterior_pole set (no outer_sclera surface)".into());
        };
        let apex = set_nodes("corneal_apex").and_then(|n| n.first().copied());
        let equator = set_nodes("equator").unwrap_or_default();

        // Keep the wall's parts that are connected (through shared nodes) to the pole.
        let mut parent: Vec<usize> = (0..elements.len()).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            let mut i = i;
            while p[i] != r {
                let n = p[i];
                p[i] = r;
                i = n;
            }
            r
        }
        let mut first_at: HashMap<u32, usize> = HashMap::new();
        for (k, el) in elements.iter().enumerate() {
            for &n in &el.nodes[..el.kind.corners()] {
                if let Some(&j) = first_at.get(&n) {
                    let (a, b) = (find(&mut parent, k), find(&mut parent, j));
                    parent[a] = b;
                } else {
                    first_at.insert(n, k);
                }
            }
        }
        let Some(&pole_el) = first_at.get(&pole) else {
            return bad("the posterior pole is not on a wall tissue".into());
        };
        let root = find(&mut parent, pole_el);
        let mut warnings = Vec::new();
        let mut dropped: BTreeMap<String, usize> = BTreeMap::new();
        let mut kept = Vec::with_capacity(elements.len());
        for (k, el) in elements.iter().enumerate() {
            if find(&mut parent, k) == root {
                kept.push(el.clone());
            } else {
                *dropped
                    .entry(mesh.tissues[el.tissue].to_string())
                    .or_default() += 1;
            }
        }
        for (t, n) in dropped {
            warnings.push(format!(
                "{n} element(s) of `{t}` touch the supported wall nowhere and were left out (they would float)"
            ));
        }
        let elements = kept;

        // Faces: wall boundary faces that are neither the outer surface, the axis nor a cut.
        let dim = mesh.dim;
        let mut exposed: HashMap<[u32; 4], ()> = HashMap::new();
        for b in &mesh.boundaries {
            if b.other.tissue().is_none() || b.name == "axis" {
                for &f in &b.faces {
                    exposed.insert(face_key(dim, &mesh.face_nodes(f)), ());
                }
            }
        }
        let mut count: HashMap<[u32; 4], usize> = HashMap::new();
        let faces_of = |el: &WallElement, s: usize| -> Vec<u32> {
            el.kind
                .face_outward(s)
                .iter()
                .map(|&i| el.nodes[i])
                .collect()
        };
        for el in &elements {
            for s in 0..el.kind.sides() {
                *count.entry(face_key(dim, &faces_of(el, s))).or_default() += 1;
            }
        }
        let on_axis = |n: u32| mesh.dim == 2 && mesh.nodes[n as usize][0].abs() <= 1e-12;
        let mut loaded = Vec::new();
        for (k, el) in elements.iter().enumerate() {
            for s in 0..el.kind.sides() {
                let f = faces_of(el, s);
                let key = face_key(dim, &f);
                if count[&key] == 1
                    && !exposed.contains_key(&key)
                    && !key.iter().filter(|&&n| n != u32::MAX).all(|&n| on_axis(n))
                {
                    loaded.push(LoadedFace {
                        element: k,
                        side: s,
                        nodes: f,
                    });
                }
            }
        }
        if loaded.is_empty() {
            return bad("no face of the wall borders the eye's contents: nothing to load".into());
        }
        Ok(Self {
            dim: mesh.dim,
            x: mesh.nodes.clone(),
            elements,
            loaded,
            pole,
            apex,
            equator,
            tissues: mesh.tissues.clone(),
            warnings,
        })
    }

    /// The nodes of the wall, sorted.
    pub fn nodes(&self) -> Vec<u32> {
        let mut used: Vec<u32> = self
            .elements
            .iter()
            .flat_map(|e| e.nodes.iter().copied())
            .collect();
        used.sort_unstable();
        used.dedup();
        used
    }

    /// The wall as a mesh of its own (nodes renumbered), with the boundary `wetted` (the
    /// loaded faces), a node set per support and the read-out sets `corneal_apex`,
    /// `posterior_pole` and `equator`; and for each of its nodes the index in the full mesh.
    pub fn submesh(&self) -> (Mesh, Vec<u32>) {
        let used = self.nodes();
        let mut new = vec![u32::MAX; self.x.len()];
        for (k, &n) in used.iter().enumerate() {
            new[n as usize] = k as u32;
        }
        let renum = |v: &[u32]| -> Vec<u32> {
            let mut out: Vec<u32> = v.iter().map(|&n| new[n as usize]).collect();
            out.sort_unstable();
            out.dedup();
            out
        };
        // One block per kind, in the order of first appearance; the faces' element indices
        // follow the blocks.
        let mut blocks: Vec<eyeforge_mesh::CellBlock> = Vec::new();
        let mut index = vec![(0usize, 0usize); self.elements.len()];
        for (k, e) in self.elements.iter().enumerate() {
            let b = match blocks.iter().position(|b| b.kind() == e.kind) {
                Some(b) => b,
                None => {
                    blocks.push(eyeforge_mesh::CellBlock::new(e.kind));
                    blocks.len() - 1
                }
            };
            let blk = &mut blocks[b];
            index[k] = (b, blk.len());
            blk.conn.extend(e.nodes.iter().map(|&n| new[n as usize]));
            blk.tissue.push(e.tissue as u16);
        }
        let mut offsets = vec![0usize; blocks.len()];
        for b in 1..blocks.len() {
            offsets[b] = offsets[b - 1] + blocks[b - 1].len();
        }
        let faces: Vec<eyeforge_mesh::Face> = self
            .loaded
            .iter()
            .map(|f| {
                let (b, e) = index[f.element];
                eyeforge_mesh::Face {
                    element: (offsets[b] + e) as u32,
                    side: f.side as u8,
                }
            })
            .collect();
        let mut faces = faces;
        faces.sort_unstable();
        let node_set = |name: &str, nodes: Vec<u32>| eyeforge_mesh::Boundary {
            name: name.into(),
            owner: "*".into(),
            other: eyeforge_mesh::sets::SET.into(),
            faces: Vec::new(),
            nodes,
        };
        let mut boundaries = vec![eyeforge_mesh::Boundary {
            name: "wetted".into(),
            owner: "*".into(),
            other: "contents".into(),
            nodes: renum(
                &self
                    .loaded
                    .iter()
                    .flat_map(|f| f.nodes.iter().copied())
                    .collect::<Vec<_>>(),
            ),
            faces,
        }];
        for s in self.supports() {
            boundaries.push(node_set(
                &format!("fix_{}", s.name.to_lowercase()),
                renum(&s.nodes),
            ));
        }
        boundaries.push(node_set("posterior_pole", renum(&[self.pole])));
        if let Some(a) = self.apex {
            boundaries.push(node_set("corneal_apex", renum(&[a])));
        }
        if !self.equator.is_empty() {
            boundaries.push(node_set("equator", renum(&self.equator)));
        }
        let mesh = Mesh {
            dim: self.dim,
            nodes: used.iter().map(|&n| self.x[n as usize]).collect(),
            blocks,
            tissues: self.tissues.clone(),
            boundaries,
            warnings: Vec::new(),
        };
        (mesh, used)
    }

    /// The supports of the inflation test, which hold only what symmetry already gives:
    /// 2D `u_r = 0` on the axis and `u_z = 0` at the pole; 3D the pole fixed, the apex held
    /// on the axis (`u_x = u_y = 0`) and one equator node on the x axis held against turning
    /// about it (`u_y = 0`).
    pub fn supports(&self) -> Vec<Support> {
        let mut out = Vec::new();
        if self.dim == 2 {
            let axis: Vec<u32> = self
                .nodes()
                .into_iter()
                .filter(|&n| self.x[n as usize][0].abs() <= 1e-12)
                .collect();
            out.push(Support {
                name: "AXIS".into(),
                nodes: axis,
                dofs: (1, 1),
            });
            out.push(Support {
                name: "POSTERIOR_POLE".into(),
                nodes: vec![self.pole],
                dofs: (2, 2),
            });
        } else {
            out.push(Support {
                name: "POSTERIOR_POLE".into(),
                nodes: vec![self.pole],
                dofs: (1, 3),
            });
            if let Some(a) = self.apex {
                out.push(Support {
                    name: "CORNEAL_APEX".into(),
                    nodes: vec![a],
                    dofs: (1, 2),
                });
            }
            if let Some(&e) = self
                .equator
                .iter()
                .max_by(|&&a, &&b| self.x[a as usize][0].total_cmp(&self.x[b as usize][0]))
            {
                out.push(Support {
                    name: "EQUATOR_X".into(),
                    nodes: vec![e],
                    dofs: (2, 2),
                });
            }
        }
        out
    }
}

/// The axisymmetric inflation problem: the [`Wall`] of a 2D Tri6 mesh, solved here.
#[derive(Clone, Debug)]
pub struct Inflation {
    /// The wall.
    pub wall: Wall,
    /// Node coordinates `(r, z)` of the whole mesh.
    pub x: Vec<[f64; 2]>,
    /// Wall elements' nodes.
    pub(crate) cells: Vec<[u32; 6]>,
    /// Loaded edges `(a, b, mid)`.
    edges: Vec<[u32; 3]>,
    /// Nodes on the axis (`u_r = 0`).
    pub axis_nodes: Vec<u32>,
    /// The posterior pole (`u_z = 0`).
    pub pole: u32,
    /// The corneal apex, when the mesh has a cornea.
    pub apex: Option<u32>,
    /// The equator's node(s) on the outer surface.
    pub equator: Vec<u32>,
    /// Tissue names of the mesh.
    pub tissues: Vec<TissueName>,
    /// What was left out and why.
    pub warnings: Vec<String>,
}

impl Inflation {
    /// Sets up the problem on a 2D quadratic mesh ([`Wall::select`]).
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] when the mesh is not 2D quadratic, or as [`Wall::select`].
    pub fn new(
        mesh: &Mesh,
        material: impl Fn(&str) -> Option<Elastic>,
    ) -> Result<Self, AnalysisError> {
        if mesh.dim != 2 {
            return Err(AnalysisError::BadMesh(
                "the built-in inflation solver needs the axisymmetric (2D) mesh".into(),
            ));
        }
        let wall = Wall::select(mesh, &[CellKind::Tri6], material)?;
        let x = mesh.nodes.iter().map(|p| [p[0], p[1]]).collect();
        let cells = wall
            .elements
            .iter()
            .map(|e| std::array::from_fn(|k| e.nodes[k]))
            .collect();
        let edges = wall
            .loaded
            .iter()
            .map(|f| [f.nodes[0], f.nodes[1], f.nodes[2]])
            .collect();
        let axis_nodes = wall.supports()[0].nodes.clone();
        Ok(Self {
            x,
            cells,
            edges,
            axis_nodes,
            pole: wall.pole,
            apex: wall.apex,
            equator: wall.equator.clone(),
            tissues: wall.tissues.clone(),
            warnings: wall.warnings.clone(),
            wall,
        })
    }

    /// Wall elements.
    pub fn elements(&self) -> &[WallElement] {
        &self.wall.elements
    }

    /// Consistent nodal forces of pressure `p` (MPa) per node, N: `−p ∫ N n 2π r ds` over the
    /// loaded faces (`n` the wall's outward normal).
    pub fn pressure_forces(&self, p: f64) -> BTreeMap<u32, [f64; 2]> {
        self.pressure_forces_at(p, None)
    }

    /// [`Self::pressure_forces`] on the wall displaced by `u` (the follower load of a finite
    /// deformation: the pressure on the deformed faces).
    pub fn pressure_forces_on(&self, p: f64, u: &[[f64; 2]]) -> BTreeMap<u32, [f64; 2]> {
        self.pressure_forces_at(p, Some(u))
    }

    fn pressure_forces_at(&self, p: f64, u: Option<&[[f64; 2]]>) -> BTreeMap<u32, [f64; 2]> {
        // Ordered by node, so that sums over it (the resultant) are the same every run.
        let mut f: BTreeMap<u32, [f64; 2]> = BTreeMap::new();
        self.edge_quadrature_on(u, |lf, n, w, [r, tr, tz]| {
            // Walking a→b with the wall on the left, the outward normal × ds is (tz, −tr).
            let c = -p * w * std::f64::consts::TAU * r;
            for k in 0..3 {
                let e = f.entry(lf[k]).or_default();
                e[0] += c * n[k] * tz;
                e[1] += c * n[k] * -tr;
            }
        });
        f
    }

    /// The derivative of [`Self::pressure_forces_on`] with respect to the nodal positions:
    /// `(node i, component a, node j, component b, ∂f_ia/∂x_jb)`. A follower pressure's
    /// load stiffness (Bonet & Wood 2008, §8.4.1, in the axisymmetric form): without it,
    /// Newton's method converges only linearly, and not at all on a soft flap.
    pub(crate) fn pressure_tangent_on(
        &self,
        p: f64,
        u: &[[f64; 2]],
    ) -> Vec<(u32, usize, u32, usize, f64)> {
        let mut out = Vec::with_capacity(self.edges.len() * EDGE_RULE.len() * 27);
        self.edge_quadrature_with(Some(u), |lf, n, dn, w, [r, tr, tz]| {
            // f_k = −p w 2π N_k r (t_z, −t_r), differentiated through r, t_r and t_z.
            let c = p * w * std::f64::consts::TAU;
            for k in 0..3 {
                for j in 0..3 {
                    let (i, jn) = (lf[k], lf[j]);
                    out.push((i, 0, jn, 0, -c * n[k] * n[j] * tz));
                    out.push((i, 0, jn, 1, -c * n[k] * r * dn[j]));
                    out.push((i, 1, jn, 0, c * n[k] * (n[j] * tr + r * dn[j])));
                }
            }
        });
        out
    }

    /// Calls `f(nodes, N, weight, [r, dr/ds, dz/ds])` at each [`EDGE_RULE`] point of each
    /// loaded edge.
    fn edge_quadrature(&self, f: impl FnMut(&[u32; 3], [f64; 3], f64, [f64; 3])) {
        self.edge_quadrature_on(None, f);
    }

    /// [`Self::edge_quadrature`] on the edges displaced by `u`.
    fn edge_quadrature_on(
        &self,
        u: Option<&[[f64; 2]]>,
        mut f: impl FnMut(&[u32; 3], [f64; 3], f64, [f64; 3]),
    ) {
        self.edge_quadrature_with(u, |lf, n, _, w, geo| f(lf, n, w, geo));
    }

    /// [`Self::edge_quadrature_on`] with the shape functions' derivatives `dN/ds` as well.
    fn edge_quadrature_with(
        &self,
        u: Option<&[[f64; 2]]>,
        mut f: impl FnMut(&[u32; 3], [f64; 3], [f64; 3], f64, [f64; 3]),
    ) {
        for lf in &self.edges {
            let xs = lf.map(|n| {
                let x = self.x[n as usize];
                u.map_or(x, |u| [x[0] + u[n as usize][0], x[1] + u[n as usize][1]])
            });
            for (s, w) in EDGE_RULE {
                let (n, dn) = edge3_shape(s);
                let (mut r, mut tr, mut tz) = (0.0, 0.0, 0.0);
                for k in 0..3 {
                    r += n[k] * xs[k][0];
                    tr += dn[k] * xs[k][0];
                    tz += dn[k] * xs[k][1];
                }
                f(lf, n, dn, w, [r, tr, tz]);
            }
        }
    }

    /// The axial resultant of pressure `p` on the wall, N (zero for a closed cavity).
    pub fn resultant_z(&self, p: f64) -> f64 {
        self.pressure_forces(p).values().map(|v| v[1]).sum()
    }

    /// Cavity volume change of displacement `u` (per node), mm³ = µL: `−∫ u·n 2π r ds` over
    /// the loaded faces (a wall moving away from the contents enlarges the cavity).
    pub fn cavity_volume_change(&self, u: &[[f64; 2]]) -> f64 {
        let mut dv = 0.0;
        self.edge_quadrature(|lf, n, w, [r, tr, tz]| {
            let (mut ur, mut uz) = (0.0, 0.0);
            for k in 0..3 {
                ur += n[k] * u[lf[k] as usize][0];
                uz += n[k] * u[lf[k] as usize][1];
            }
            dv -= w * std::f64::consts::TAU * r * (ur * tz - uz * tr);
        });
        dv
    }

    /// Number of unknowns after the supports.
    pub(crate) fn dofs(&self) -> (Vec<usize>, usize) {
        const FIXED: usize = usize::MAX;
        let mut map = vec![FIXED; 2 * self.x.len()];
        let mut used = vec![false; self.x.len()];
        for cell in &self.cells {
            for &n in cell {
                used[n as usize] = true;
            }
        }
        let mut next = 0;
        for (n, &u) in used.iter().enumerate() {
            if !u {
                continue;
            }
            for c in 0..2 {
                map[2 * n + c] = next;
                next += 1;
            }
        }
        let mut fixed: Vec<usize> = self.axis_nodes.iter().map(|&n| 2 * n as usize).collect();
        fixed.push(2 * self.pole as usize + 1);
        fixed.sort_unstable();
        // Renumber without the fixed ones.
        let mut next = 0;
        for (d, slot) in map.iter_mut().enumerate() {
            if *slot == FIXED {
                continue;
            }
            if fixed.binary_search(&d).is_ok() {
                *slot = FIXED;
            } else {
                *slot = next;
                next += 1;
            }
        }
        (map, next)
    }

    /// The element stiffness `∫ Bᵀ D B 2π r dA` (12 × 12, dofs `(u_r, u_z)` per node).
    fn stiffness(&self, cell: &[u32; 6], material: Elastic) -> Option<[[f64; 12]; 12]> {
        let x = cell.map(|n| self.x[n as usize]);
        let d = material.d();
        let mut k = [[0.0; 12]; 12];
        integrate(&x, |p, w| {
            let b = b_matrix(p.n, p.grad, p.x[0]);
            // db = D B (4 × 12)
            let mut db = [[0.0; 12]; 4];
            for i in 0..4 {
                for j in 0..12 {
                    db[i][j] = (0..4).map(|m| d[i][m] * b[m][j]).sum();
                }
            }
            for i in 0..12 {
                for j in 0..=i {
                    let v: f64 = (0..4).map(|m| b[m][i] * db[m][j]).sum();
                    k[i][j] += w * v;
                }
            }
        })?;
        // The upper triangle from the lower one.
        Some(std::array::from_fn(|i| {
            std::array::from_fn(|j| k[i.max(j)][i.min(j)])
        }))
    }

    /// Solves for each pressure (MPa) with one factorisation.
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] for an inverted element, [`AnalysisError::Solve`] when the
    /// factorisation fails.
    pub fn solve(&self, pressures: &[f64]) -> Result<Vec<Field>, AnalysisError> {
        let (map, n) = self.dofs();
        let mut trip: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(self.cells.len() * 78);
        for (cell, el) in self.cells.iter().zip(&self.wall.elements) {
            let k = self.stiffness(cell, el.material).ok_or_else(|| {
                AnalysisError::BadMesh(format!(
                    "element {} ({}) is inverted or degenerate",
                    el.element + 1,
                    self.tissues[el.tissue]
                ))
            })?;
            let dofs: Vec<usize> = cell
                .iter()
                .flat_map(|&nd| [map[2 * nd as usize], map[2 * nd as usize + 1]])
                .collect();
            for i in 0..12 {
                for j in 0..12 {
                    let (gi, gj) = (dofs[i], dofs[j]);
                    if gi != usize::MAX && gj != usize::MAX && gi >= gj {
                        trip.push(Triplet::new(gi, gj, k[i][j]));
                    }
                }
            }
        }
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
            .map_err(|e| AnalysisError::Solve(format!("{e:?}")))?;
        let llt = a.sp_cholesky(Side::Lower).map_err(|e| {
            AnalysisError::Solve(format!(
                "{e:?} (is the wall supported? a wall part not tied to the posterior pole floats)"
            ))
        })?;
        let mut rhs = Mat::<f64>::zeros(n, pressures.len());
        for (c, &p) in pressures.iter().enumerate() {
            for (node, f) in self.pressure_forces(p) {
                for k in 0..2 {
                    let d = map[2 * node as usize + k];
                    if d != usize::MAX {
                        rhs[(d, c)] += f[k];
                    }
                }
            }
        }
        let sol = llt.solve(&rhs);
        let mut out = Vec::with_capacity(pressures.len());
        for (c, &p) in pressures.iter().enumerate() {
            let mut u = vec![[0.0; 2]; self.x.len()];
            for (node, un) in u.iter_mut().enumerate() {
                for k in 0..2 {
                    let d = map[2 * node + k];
                    if d != usize::MAX {
                        un[k] = sol[(d, c)];
                    }
                }
            }
            if u.iter().any(|v| !(v[0].is_finite() && v[1].is_finite())) {
                return Err(AnalysisError::Solve(
                    "the solution is not finite (a material with ν = 0.5 or E = 0?)".into(),
                ));
            }
            let von_mises = self.von_mises(&u);
            out.push(Field {
                pressure_mpa: p,
                u,
                von_mises,
                unknowns: n,
            });
        }
        Ok(out)
    }

    /// The von Mises stress at each wall element's centroid, MPa.
    pub fn von_mises(&self, u: &[[f64; 2]]) -> Vec<f64> {
        self.cells
            .iter()
            .zip(&self.wall.elements)
            .map(|(cell, el)| {
                let x = cell.map(|n| self.x[n as usize]);
                let Some(p) = map(&x, [1.0 / 3.0; 3]) else {
                    return f64::NAN;
                };
                let b = b_matrix(p.n, p.grad, p.x[0]);
                let ue: Vec<f64> = cell.iter().flat_map(|&n| u[n as usize]).collect();
                let eps: [f64; 4] = std::array::from_fn(|i| (0..12).map(|j| b[i][j] * ue[j]).sum());
                let d = el.material.d();
                let s: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| d[i][j] * eps[j]).sum());
                von_mises_axisymmetric(s)
            })
            .collect()
    }
}

/// `B` (4 × 12) at a point: rows ε_rr, ε_zz, ε_θθ, γ_rz; columns `(u_r, u_z)` per node.
fn b_matrix(n: [f64; 6], g: [[f64; 2]; 6], r: f64) -> [[f64; 12]; 4] {
    let mut b = [[0.0; 12]; 4];
    for k in 0..6 {
        b[0][2 * k] = g[k][0];
        b[1][2 * k + 1] = g[k][1];
        b[2][2 * k] = n[k] / r;
        b[3][2 * k] = g[k][1];
        b[3][2 * k + 1] = g[k][0];
    }
    b
}

/// A solution at one pressure.
#[derive(Clone, Debug)]
pub struct Field {
    /// The pressure, MPa.
    pub pressure_mpa: f64,
    /// Displacement `(u_r, u_z)` per mesh node, mm (zero off the wall).
    pub u: Vec<[f64; 2]>,
    /// Von Mises stress per wall element (centroid), MPa.
    pub von_mises: Vec<f64>,
    /// Unknowns solved for.
    pub unknowns: usize,
}

/// The von Mises stress of an axisymmetric stress `[σ_rr, σ_zz, σ_θθ, σ_rz]`.
pub(crate) fn von_mises_axisymmetric(s: [f64; 4]) -> f64 {
    (0.5 * ((s[0] - s[1]).powi(2) + (s[1] - s[2]).powi(2) + (s[2] - s[0]).powi(2))
        + 3.0 * s[3] * s[3])
        .sqrt()
}
