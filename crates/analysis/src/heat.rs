//! Steady heat conduction in the eye, axisymmetric: `∇·(k ∇T) + Q = 0` in every tissue with
//! continuous temperature and flux across their interfaces, and on the outer surfaces
//! `−k ∂T/∂n = h (T − T∞) + εσ (T⁴ − T∞⁴) + E` (Ng & Ooi, "FEM simulation of the eye
//! structure with bioheat analysis", Comput Methods Programs Biomed 82:268, 2006, eqs. 3–5:
//! convection, radiation and tear evaporation at the cornea; convection to the blood at the
//! sclera). Quadratic triangles ([`crate::fem`]); the radiation term by Newton's method, each
//! step one sparse Cholesky solve (the Jacobian `K + H + 4εσ T³ M` is symmetric positive
//! definite as long as one surface has a film or radiation).
//!
//! Lengths are the model's millimetres and are converted to metres here, so conductivities,
//! film coefficients and fluxes keep their SI numbers (W/(m·K), W/(m²·K), W/m²).

use eyeforge_mesh::{CellKind, Mesh};
use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};
use faer::Side;

use crate::fem::{edge3_shape, integrate, EDGE_RULE5};
use crate::AnalysisError;

/// Stefan–Boltzmann constant, W/(m²·K⁴).
pub const STEFAN_BOLTZMANN: f64 = 5.670_374_419e-8;

/// 0 °C in kelvin.
pub const ZERO_CELSIUS: f64 = 273.15;

/// The condition on one outer surface: `−k ∂T/∂n = h (T − T∞) + εσ (T⁴ − T∞⁴) + E`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SurfaceCondition {
    /// Film coefficient `h`, W/(m²·K).
    pub h: f64,
    /// Sink (ambient or blood) temperature `T∞`, °C.
    pub sink_c: f64,
    /// Emissivity `ε` (0: no radiation).
    pub emissivity: f64,
    /// Outward flux `E` (tear evaporation), W/m².
    pub outward_flux: f64,
}

/// Ng & Ooi 2006's cornea: `h_amb = 10`, `T_amb = 25 °C`, `ε = 0.975`, `E = 40 W/m²`
/// (shared/reference/eye-anatomy.md).
pub const CORNEA_TO_AIR: SurfaceCondition = SurfaceCondition {
    h: 10.0,
    sink_c: 25.0,
    emissivity: 0.975,
    outward_flux: 40.0,
};

/// Ng & Ooi 2006's sclera: `h_bl = 65`, `T_bl = 37 °C`.
pub const SCLERA_TO_BLOOD: SurfaceCondition = SurfaceCondition {
    h: 65.0,
    sink_c: 37.0,
    emissivity: 0.0,
    outward_flux: 0.0,
};

/// The conduction problem on one 2D quadratic mesh.
#[derive(Clone, Debug)]
pub struct Conduction {
    /// Node positions `(r, z)`, m.
    x: Vec<[f64; 2]>,
    /// Elements: nodes, conductivity W/(m·K), source W/m³.
    elements: Vec<([u32; 6], f64, f64)>,
    /// Boundary edges `(a, b, mid)` with the index of their condition.
    edges: Vec<([u32; 3], usize)>,
    conditions: Vec<SurfaceCondition>,
    /// Solve the section as a planar 2D body (unit depth) instead of a body of revolution.
    planar: bool,
}

/// One quadrature point of a boundary face: the face's nodes `(a, b, mid)`, their shape
/// functions there, the weight and the condition's index.
#[derive(Clone, Copy, Debug)]
struct EdgePoint {
    nodes: [u32; 3],
    n: [f64; 3],
    w: f64,
    c: usize,
}

impl EdgePoint {
    /// A nodal field interpolated at the point.
    fn value(&self, f: &[f64]) -> f64 {
        (0..3).map(|k| self.n[k] * f[self.nodes[k] as usize]).sum()
    }
}

/// A temperature field.
#[derive(Clone, Debug)]
pub struct Temperature {
    /// Per mesh node, °C.
    pub t_c: Vec<f64>,
    /// Newton iterations.
    pub iterations: usize,
    /// Largest temperature change of the last iteration, K.
    pub last_change_k: f64,
}

impl Conduction {
    /// Sets up the problem on `mesh` (2D, Tri6; lengths in mm): conductivity and volumetric
    /// source per tissue name, and a condition per named boundary (its faces; boundaries
    /// not named are insulated, interfaces are continuous by construction).
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] for a mesh that is not 2D quadratic, a boundary that does
    /// not exist, or a conductivity that is not positive.
    pub fn new(
        mesh: &Mesh,
        conductivity: impl Fn(&str) -> f64,
        source: impl Fn(&str) -> f64,
        conditions: &[(&str, SurfaceCondition)],
    ) -> Result<Self, AnalysisError> {
        let bad = |m: String| Err(AnalysisError::BadMesh(m));
        if mesh.dim != 2 {
            return bad("the heat analysis needs the axisymmetric (2D) mesh".into());
        }
        let x = mesh
            .nodes
            .iter()
            .map(|p| [p[0] * 1e-3, p[1] * 1e-3])
            .collect();
        let mut elements = Vec::with_capacity(mesh.num_elements());
        for blk in &mesh.blocks {
            if blk.kind() != CellKind::Tri6 {
                return bad(format!(
                    "the heat analysis needs quadratic triangles (Tri6), the mesh has {:?}",
                    blk.kind()
                ));
            }
            for e in 0..blk.len() {
                let name = &mesh.tissues[blk.tissue[e] as usize];
                let k = conductivity(name);
                if !(k.is_finite() && k > 0.0) {
                    return bad(format!("tissue `{name}`: conductivity {k} must be > 0"));
                }
                let el = blk.element(e);
                elements.push(([el[0], el[1], el[2], el[3], el[4], el[5]], k, source(name)));
            }
        }
        let mut edges = Vec::new();
        let mut list = Vec::new();
        for (i, (name, c)) in conditions.iter().enumerate() {
            let Some(b) = mesh.boundary(name) else {
                return bad(format!("the mesh has no `{name}` surface"));
            };
            for &f in &b.faces {
                let n = mesh.face_nodes(f);
                edges.push(([n[0], n[1], n[2]], i));
            }
            list.push(*c);
        }
        Ok(Self {
            x,
            elements,
            edges,
            conditions: list,
            planar: false,
        })
    }

    /// The same section solved as a planar 2D body of unit depth (the axis insulated, as a
    /// plane of symmetry): the setting of Ng & Ooi 2006's and Scott 1988's 2D models, to
    /// compare with their published planar results.
    #[must_use]
    pub fn planar(mut self) -> Self {
        self.planar = true;
        self
    }

    /// The integration weight of an element point: `2π r` (revolution) or 1 (planar).
    fn volume_weight(&self, w: f64, r: f64) -> f64 {
        if self.planar {
            w / (std::f64::consts::TAU * r)
        } else {
            w
        }
    }

    /// The length factor of a boundary point: `2π r` (revolution) or 1 (planar).
    fn ring(&self, r: f64) -> f64 {
        if self.planar {
            1.0
        } else {
            std::f64::consts::TAU * r
        }
    }

    /// Solves by Newton's method from a uniform start at the mean sink temperature, until
    /// the largest change is below 1e-9 K.
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] for an inverted element, [`AnalysisError::Solve`] when a
    /// factorisation fails or Newton does not converge in 50 steps.
    pub fn solve(&self) -> Result<Temperature, AnalysisError> {
        let n = self.x.len();
        let mut used = vec![false; n];
        for (el, _, _) in &self.elements {
            for &v in el {
                used[v as usize] = true;
            }
        }
        let mut map = vec![usize::MAX; n];
        let mut m = 0;
        for (i, &u) in used.iter().enumerate() {
            if u {
                map[i] = m;
                m += 1;
            }
        }
        // The linear part: conduction, films, sources and the fixed outward fluxes.
        let mut lin: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(self.elements.len() * 21);
        let mut rhs0 = vec![0.0; m];
        for (el, k, q) in &self.elements {
            let xs = el.map(|v| self.x[v as usize]);
            let mut ke = [[0.0; 6]; 6];
            let mut fe = [0.0; 6];
            integrate(&xs, |p, w| {
                let w = self.volume_weight(w, p.x[0]);
                for i in 0..6 {
                    fe[i] += w * q * p.n[i];
                    for (j, kij) in ke[i][..=i].iter_mut().enumerate() {
                        *kij += w * k * (p.grad[i][0] * p.grad[j][0] + p.grad[i][1] * p.grad[j][1]);
                    }
                }
            })
            .ok_or_else(|| AnalysisError::BadMesh("an element is inverted or degenerate".into()))?;
            for i in 0..6 {
                let gi = map[el[i] as usize];
                rhs0[gi] += fe[i];
                for j in 0..=i {
                    let gj = map[el[j] as usize];
                    let (a, b) = if gi >= gj { (gi, gj) } else { (gj, gi) };
                    lin.push(Triplet::new(a, b, ke[i][j]));
                }
            }
        }
        // Edge quadrature points: (global dofs, N, 2π r ds weight, condition).
        // The boundary's quadrature points with their unknowns.
        let qps: Vec<([usize; 3], EdgePoint)> = self
            .edge_points()
            .into_iter()
            .map(|q| (q.nodes.map(|v| map[v as usize]), q))
            .collect();
        for (dofs, q) in &qps {
            let c = &self.conditions[q.c];
            for i in 0..3 {
                rhs0[dofs[i]] += q.w * q.n[i] * (c.h * c.sink_c - c.outward_flux);
                for j in 0..3 {
                    if dofs[i] >= dofs[j] {
                        lin.push(Triplet::new(dofs[i], dofs[j], q.w * c.h * q.n[i] * q.n[j]));
                    }
                }
            }
        }
        let sinks: Vec<f64> = self.conditions.iter().map(|c| c.sink_c).collect();
        let start = sinks.iter().sum::<f64>() / sinks.len().max(1) as f64;
        let mut t = vec![start; m];
        let radiating = self.conditions.iter().any(|c| c.emissivity > 0.0);
        // The linear part's product with T (for the residual), from the same triplets.
        let k_lin = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, &lin)
            .map_err(|e| AnalysisError::Solve(format!("{e:?}")))?;
        let apply = |t: &[f64]| -> Vec<f64> {
            // Lower triangle stored: y = L t + Lᵀ t − diag t.
            let mut y = vec![0.0; m];
            let cp = k_lin.col_ptr();
            let ri = k_lin.row_idx();
            let v = k_lin.val();
            for j in 0..m {
                for p in cp[j]..cp[j + 1] {
                    let i = ri[p];
                    y[i] += v[p] * t[j];
                    if i != j {
                        y[j] += v[p] * t[i];
                    }
                }
            }
            y
        };
        let mut last = f64::INFINITY;
        for it in 1..=50 {
            let mut jac = lin.clone();
            let mut res: Vec<f64> = apply(&t).iter().zip(&rhs0).map(|(a, b)| a - b).collect();
            if radiating {
                for (dofs, q) in &qps {
                    let c = &self.conditions[q.c];
                    if c.emissivity <= 0.0 {
                        continue;
                    }
                    let th = (0..3).map(|i| q.n[i] * t[dofs[i]]).sum::<f64>() + ZERO_CELSIUS;
                    let ts = c.sink_c + ZERO_CELSIUS;
                    let es = c.emissivity * STEFAN_BOLTZMANN;
                    for i in 0..3 {
                        res[dofs[i]] += q.w * q.n[i] * es * (th.powi(4) - ts.powi(4));
                        for j in 0..3 {
                            if dofs[i] >= dofs[j] {
                                jac.push(Triplet::new(
                                    dofs[i],
                                    dofs[j],
                                    q.w * 4.0 * es * th.powi(3) * q.n[i] * q.n[j],
                                ));
                            }
                        }
                    }
                }
            }
            let a = SparseColMat::<usize, f64>::try_new_from_triplets(m, m, &jac)
                .map_err(|e| AnalysisError::Solve(format!("{e:?}")))?;
            let llt = a.sp_cholesky(Side::Lower).map_err(|e| {
                AnalysisError::Solve(format!(
                    "{e:?} (no surface exchanges heat: give a film or radiation somewhere)"
                ))
            })?;
            let mut b = Mat::<f64>::zeros(m, 1);
            for (i, r) in res.iter().enumerate() {
                b[(i, 0)] = -r;
            }
            let dt = llt.solve(&b);
            last = 0.0;
            for (i, ti) in t.iter_mut().enumerate() {
                *ti += dt[(i, 0)];
                last = last.max(dt[(i, 0)].abs());
            }
            if !last.is_finite() {
                return Err(AnalysisError::Solve("the temperature is not finite".into()));
            }
            if last < 1e-9 || !radiating {
                let mut t_c = vec![f64::NAN; n];
                for (i, &g) in map.iter().enumerate() {
                    if g != usize::MAX {
                        t_c[i] = t[g];
                    }
                }
                return Ok(Temperature {
                    t_c,
                    iterations: it,
                    last_change_k: last,
                });
            }
        }
        Err(AnalysisError::Solve(format!(
            "Newton's method did not converge in 50 steps (last change {last:.3e} K)"
        )))
    }

    /// The boundary's quadrature points ([`EDGE_RULE5`] on each face of a condition), their
    /// weights holding the ring (`2π r`, or 1 planar) and the length element.
    fn edge_points(&self) -> Vec<EdgePoint> {
        let mut out = Vec::with_capacity(self.edges.len() * EDGE_RULE5.len());
        for (e, c) in &self.edges {
            let xs = e.map(|v| self.x[v as usize]);
            for (s, w) in EDGE_RULE5 {
                let (nn, dn) = edge3_shape(s);
                let (mut r, mut tr, mut tz) = (0.0, 0.0, 0.0);
                for k in 0..3 {
                    r += nn[k] * xs[k][0];
                    tr += dn[k] * xs[k][0];
                    tz += dn[k] * xs[k][1];
                }
                out.push(EdgePoint {
                    nodes: *e,
                    n: nn,
                    w: w * self.ring(r) * tr.hypot(tz),
                    c: *c,
                });
            }
        }
        out
    }

    /// Heat leaving through each condition's faces, W (positive out), at temperature `t`.
    pub fn outflow(&self, t_c: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.conditions.len()];
        for q in self.edge_points() {
            let c = &self.conditions[q.c];
            let th = q.value(t_c);
            let rad = c.emissivity
                * STEFAN_BOLTZMANN
                * ((th + ZERO_CELSIUS).powi(4) - (c.sink_c + ZERO_CELSIUS).powi(4));
            out[q.c] += q.w * (c.h * (th - c.sink_c) + rad + c.outward_flux);
        }
        out
    }

    /// Area-weighted mean temperature over condition `i`'s faces, °C.
    pub fn surface_mean(&self, i: usize, t_c: &[f64]) -> f64 {
        let (mut a, mut s) = (0.0, 0.0);
        for q in self.edge_points().into_iter().filter(|q| q.c == i) {
            a += q.w;
            s += q.w * q.value(t_c);
        }
        s / a
    }

    /// Total source, W.
    pub fn total_source(&self) -> f64 {
        let mut s = 0.0;
        for (el, _, q) in &self.elements {
            if *q != 0.0 {
                let xs = el.map(|v| self.x[v as usize]);
                let _ = integrate(&xs, |p, w| s += self.volume_weight(w, p.x[0]) * q);
            }
        }
        s
    }
}

/// The conductivity of `tissue` from the one table, W/(m·K).
pub fn tissue_conductivity(tissue: &str) -> f64 {
    eyeforge_model::materials::material(tissue).conductivity
}
