//! The inflation with a compressible neo-Hookean wall at finite strain: the same problem as
//! [`crate::iop`] (wall, cavity pressure, supports), solved by Newton's method in the total
//! Lagrangian form of the axisymmetric solid.
//!
//! * **Material**: CalculiX's and Abaqus's `*HYPERELASTIC, NEO HOOKE`,
//!   `W = C10 (J^(−2/3) I1 − 3) + (J − 1)² / D1` (Abaqus Theory Manual §4.6.1; Holzapfel,
//!   "Nonlinear Solid Mechanics", 2000, §6.5), with `C10 = μ / 2` and `D1 = 2 / K` from the
//!   tissue's `E` and `ν`, so that at small strain it is the linear material of the linear
//!   solve.
//! * **Kinematics**: in `(r, z, θ)` the deformation gradient of an axisymmetric motion has
//!   five components, `F_rr, F_rz, F_zr, F_zz` (`I + ∂u/∂X`) and `F_θθ = 1 + u_r / R`
//!   (Bonet & Wood, "Nonlinear Continuum Mechanics for Finite Element Analysis", 2nd ed.,
//!   §9.4). The internal force is `∫ Gᵀ P dV₀` with `P = ∂W/∂F` (first Piola–Kirchhoff),
//!   the tangent `∫ Gᵀ (∂P/∂F) G dV₀` (`G` maps the element's displacements to `F`).
//! * **Load**: the pressure follows the wall (it acts on the deformed faces, as CalculiX's
//!   `*DSLOAD` under `NLGEOM`), and its load stiffness is in the tangent
//!   (`Inflation::pressure_tangent_on`), which makes it unsymmetric: an LU factorisation.
//!   Without it Newton's method converges only linearly, at a rate of order `p r / (E t)`,
//!   and on a soft thin cornea (Navarro's at 15 mmHg) not at all.

use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};

use crate::fem::{integrate, map};
use crate::iop::{Elastic, Field, Inflation};
use crate::AnalysisError;

/// `C10` and `D1` of the neo-Hookean material with the small-strain `E`, `ν` of `m`
/// (`μ = E / 2(1 + ν)`, `K = E / 3(1 − 2ν)`).
pub fn neo_hookean_constants(m: Elastic) -> (f64, f64) {
    let mu = m.e_mpa / (2.0 * (1.0 + m.nu));
    let k = m.e_mpa / (3.0 * (1.0 - 2.0 * m.nu));
    (0.5 * mu, 2.0 / k)
}

/// `F` as `[F_rr, F_rz, F_zr, F_zz, F_θθ]`.
type Def = [f64; 5];

fn jacobian(f: &Def) -> (f64, Def) {
    let det2 = f[0] * f[3] - f[1] * f[2];
    let j = f[4] * det2;
    // ∂J/∂F: the cofactors.
    (
        j,
        [f[4] * f[3], -f[4] * f[2], -f[4] * f[1], f[4] * f[0], det2],
    )
}

/// First Piola–Kirchhoff stress `P = ∂W/∂F` of the module's `W`, in the order of [`Def`];
/// `None` where `J ≤ 0`.
fn piola(c10: f64, d1: f64, f: &Def) -> Option<Def> {
    let (j, dj) = jacobian(f);
    if j.is_nan() || j <= 0.0 {
        return None;
    }
    let i1: f64 = f.iter().map(|x| x * x).sum();
    let a = c10 * j.powf(-2.0 / 3.0);
    let b = -c10 * (2.0 / 3.0) * j.powf(-5.0 / 3.0) * i1 + 2.0 / d1 * (j - 1.0);
    Some(std::array::from_fn(|k| 2.0 * a * f[k] + b * dj[k]))
}

/// `∂P/∂F` by central differences of [`piola`] (symmetric: `P` is a gradient), relative step
/// 1e-6: its error, of order 1e-12 of the modulus, does not slow Newton's method.
fn tangent(c10: f64, d1: f64, f: &Def) -> Option<[[f64; 5]; 5]> {
    let h = 1e-6;
    let mut a = [[0.0; 5]; 5];
    for j in 0..5 {
        let (mut fp, mut fm) = (*f, *f);
        fp[j] += h;
        fm[j] -= h;
        let (pp, pm) = (piola(c10, d1, &fp)?, piola(c10, d1, &fm)?);
        for i in 0..5 {
            a[i][j] = (pp[i] - pm[i]) / (2.0 * h);
        }
    }
    // Its symmetric part (the diagonal as it is).
    Some(std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            if i == j {
                a[i][i]
            } else {
                0.5 * (a[i][j] + a[j][i])
            }
        })
    }))
}

/// `F = I + G u` of an element's displacements `ue`.
fn deformation(g: &[[f64; 12]; 5], ue: &[f64]) -> Def {
    let mut f: Def = [1.0, 0.0, 0.0, 1.0, 1.0];
    for (i, fi) in f.iter_mut().enumerate() {
        *fi += (0..12).map(|j| g[i][j] * ue[j]).sum::<f64>();
    }
    f
}

/// `G` (5 × 12): `∂F/∂u_e` at a point with shape functions `n`, reference gradients `g` and
/// radius `r`.
fn g_matrix(n: [f64; 6], g: [[f64; 2]; 6], r: f64) -> [[f64; 12]; 5] {
    let mut m = [[0.0; 12]; 5];
    for k in 0..6 {
        m[0][2 * k] = g[k][0];
        m[1][2 * k] = g[k][1];
        m[2][2 * k + 1] = g[k][0];
        m[3][2 * k + 1] = g[k][1];
        m[4][2 * k] = n[k] / r;
    }
    m
}

/// Largest Newton iterations per load step before the step is halved.
const MAX_ITER: usize = 30;
/// Converged when the correction's largest component is below this fraction of the
/// displacement's.
const TOL: f64 = 1e-10;

impl Inflation {
    /// Solves the finite-strain neo-Hookean inflation ([`crate::neo_hookean`]) at each
    /// pressure (MPa), in the order given, each from the last solution (the pressures of one
    /// loading path, as CalculiX's consecutive `NLGEOM` steps); a step that does not converge
    /// is halved, down to 1/64 of it.
    ///
    /// # Errors
    /// [`AnalysisError::BadMesh`] for an inverted element, [`AnalysisError::Solve`] when the
    /// factorisation fails or Newton's method does not converge (the wall buckles or a
    /// material is near ν = 0.5).
    pub fn solve_neo_hookean(&self, pressures: &[f64]) -> Result<Vec<Field>, AnalysisError> {
        let (dof, n) = self.dofs();
        let mut u = vec![[0.0; 2]; self.x.len()];
        let mut p_now = 0.0;
        let mut out = Vec::with_capacity(pressures.len());
        for &target in pressures {
            let mut step = target - p_now;
            let mut halvings = 0;
            while (target - p_now).abs() > 0.0 {
                let p = if (target - p_now).abs() <= step.abs() {
                    target
                } else {
                    p_now + step
                };
                match self.newton(&dof, n, &u, p)? {
                    Some(next) => {
                        u = next;
                        p_now = p;
                    }
                    None if halvings < 6 => {
                        step *= 0.5;
                        halvings += 1;
                    }
                    None => {
                        return Err(AnalysisError::Solve(format!(
                            "Newton's method did not converge at {p} MPa"
                        )))
                    }
                }
            }
            out.push(Field {
                pressure_mpa: target,
                von_mises: self.von_mises_finite(&u),
                u: u.clone(),
                unknowns: n,
            });
        }
        Ok(out)
    }

    /// Newton's method from `u0` at pressure `p`; `None` when it does not converge.
    fn newton(
        &self,
        dof: &[usize],
        n: usize,
        u0: &[[f64; 2]],
        p: f64,
    ) -> Result<Option<Vec<[f64; 2]>>, AnalysisError> {
        let mut u = u0.to_vec();
        for _ in 0..MAX_ITER {
            let (mut trip, mut rhs) = self.assemble(dof, n, &u)?;
            for (node, f) in self.pressure_forces_on(p, &u) {
                for k in 0..2 {
                    let d = dof[2 * node as usize + k];
                    if d != usize::MAX {
                        rhs[d] += f[k];
                    }
                }
            }
            // The material tangent is symmetric (its lower triangle is assembled); the load
            // stiffness of the follower pressure is not, so the whole matrix goes to LU.
            let lower = trip.len();
            for k in 0..lower {
                let t = trip[k];
                if t.row != t.col {
                    trip.push(Triplet::new(t.col, t.row, t.val));
                }
            }
            for (i, a, j, b, v) in self.pressure_tangent_on(p, &u) {
                let (gi, gj) = (dof[2 * i as usize + a], dof[2 * j as usize + b]);
                if gi != usize::MAX && gj != usize::MAX {
                    trip.push(Triplet::new(gi, gj, -v));
                }
            }
            let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip)
                .map_err(|e| AnalysisError::Solve(format!("{e:?}")))?;
            let Ok(llt) = a.sp_lu() else {
                return Ok(None);
            };
            let mut b = Mat::<f64>::zeros(n, 1);
            for (i, v) in rhs.iter().enumerate() {
                b[(i, 0)] = *v;
            }
            let du = llt.solve(&b);
            let (mut big_du, mut big_u) = (0.0f64, 0.0f64);
            for (node, un) in u.iter_mut().enumerate() {
                for k in 0..2 {
                    let d = dof[2 * node + k];
                    if d != usize::MAX {
                        un[k] += du[(d, 0)];
                        big_du = big_du.max(du[(d, 0)].abs());
                        big_u = big_u.max(un[k].abs());
                    }
                }
            }
            if !big_du.is_finite() {
                return Ok(None);
            }
            if big_du <= TOL * big_u.max(1e-300) {
                return Ok(Some(u));
            }
        }
        Ok(None)
    }

    /// The tangent (lower triangle, as triplets) and `−f_int` at `u`.
    #[allow(clippy::type_complexity)]
    fn assemble(
        &self,
        dof: &[usize],
        n: usize,
        u: &[[f64; 2]],
    ) -> Result<(Vec<Triplet<usize, usize, f64>>, Vec<f64>), AnalysisError> {
        let mut trip = Vec::with_capacity(self.cells.len() * 78);
        let mut rhs = vec![0.0; n];
        for (cell, el) in self.cells.iter().zip(&self.wall.elements) {
            let (c10, d1) = neo_hookean_constants(el.material);
            let x = cell.map(|k| self.x[k as usize]);
            let ue: Vec<f64> = cell.iter().flat_map(|&k| u[k as usize]).collect();
            let mut k_e = [[0.0; 12]; 12];
            let mut f_e = [0.0; 12];
            let mut bad = false;
            integrate(&x, |pt, w| {
                let g = g_matrix(pt.n, pt.grad, pt.x[0]);
                let f = deformation(&g, &ue);
                let (Some(pk), Some(a)) = (piola(c10, d1, &f), tangent(c10, d1, &f)) else {
                    bad = true;
                    return;
                };
                for i in 0..12 {
                    f_e[i] += w * (0..5).map(|m| g[m][i] * pk[m]).sum::<f64>();
                }
                let mut ag = [[0.0; 12]; 5];
                for m in 0..5 {
                    for j in 0..12 {
                        ag[m][j] = (0..5).map(|l| a[m][l] * g[l][j]).sum();
                    }
                }
                for i in 0..12 {
                    for j in 0..=i {
                        k_e[i][j] += w * (0..5).map(|m| g[m][i] * ag[m][j]).sum::<f64>();
                    }
                }
            })
            .ok_or_else(|| {
                AnalysisError::BadMesh(format!(
                    "element {} ({}) is inverted or degenerate",
                    el.element + 1,
                    self.tissues[el.tissue]
                ))
            })?;
            if bad {
                return Err(AnalysisError::Solve(format!(
                    "element {} ({}) turned inside out (J ≤ 0)",
                    el.element + 1,
                    self.tissues[el.tissue]
                )));
            }
            let ids: Vec<usize> = cell
                .iter()
                .flat_map(|&k| [dof[2 * k as usize], dof[2 * k as usize + 1]])
                .collect();
            for i in 0..12 {
                if ids[i] == usize::MAX {
                    continue;
                }
                rhs[ids[i]] -= f_e[i];
                for j in 0..12 {
                    let (gi, gj) = (ids[i], ids[j]);
                    if gj != usize::MAX && gi >= gj {
                        let v = if j <= i { k_e[i][j] } else { k_e[j][i] };
                        trip.push(Triplet::new(gi, gj, v));
                    }
                }
            }
        }
        Ok((trip, rhs))
    }

    /// The von Mises stress of the Cauchy stress `σ = P Fᵀ / J` at each wall element's
    /// centroid, MPa.
    pub fn von_mises_finite(&self, u: &[[f64; 2]]) -> Vec<f64> {
        self.cells
            .iter()
            .zip(&self.wall.elements)
            .map(|(cell, el)| {
                let x = cell.map(|k| self.x[k as usize]);
                let Some(pt) = map(&x, [1.0 / 3.0; 3]) else {
                    return f64::NAN;
                };
                let g = g_matrix(pt.n, pt.grad, pt.x[0]);
                let ue: Vec<f64> = cell.iter().flat_map(|&k| u[k as usize]).collect();
                let f = deformation(&g, &ue);
                let (c10, d1) = neo_hookean_constants(el.material);
                let Some(pk) = piola(c10, d1, &f) else {
                    return f64::NAN;
                };
                let (j, _) = jacobian(&f);
                // σ = P Fᵀ / J in (r, z) and θθ.
                let s_rr = (pk[0] * f[0] + pk[1] * f[1]) / j;
                let s_rz = (pk[0] * f[2] + pk[1] * f[3]) / j;
                let s_zz = (pk[2] * f[2] + pk[3] * f[3]) / j;
                let s_tt = pk[4] * f[4] / j;
                crate::iop::von_mises_axisymmetric([s_rr, s_zz, s_tt, s_rz])
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stress_free_at_rest_and_linear_at_small_strain() {
        let m = Elastic {
            e_mpa: 3.0,
            nu: 0.45,
        };
        let (c10, d1) = neo_hookean_constants(m);
        let rest = piola(c10, d1, &[1.0, 0.0, 0.0, 1.0, 1.0]).unwrap();
        assert!(rest.iter().all(|v| v.abs() < 1e-15), "{rest:?}");
        // A small uniaxial stretch with free lateral faces is not computed here; instead the
        // tangent at rest is the isotropic D: λ + 2μ on the diagonal, λ off it, μ in shear.
        let a = tangent(c10, d1, &[1.0, 0.0, 0.0, 1.0, 1.0]).unwrap();
        let mu = m.e_mpa / (2.0 * (1.0 + m.nu));
        let lam = m.e_mpa * m.nu / ((1.0 + m.nu) * (1.0 - 2.0 * m.nu));
        let close = |x: f64, y: f64| (x - y).abs() < 1e-6 * (lam + 2.0 * mu);
        for (i, j) in [(0, 0), (3, 3), (4, 4)] {
            assert!(close(a[i][j], lam + 2.0 * mu), "{i}{j}: {}", a[i][j]);
        }
        for (i, j) in [(0, 3), (0, 4), (3, 4)] {
            assert!(close(a[i][j], lam), "{i}{j}: {}", a[i][j]);
        }
        // Shear: ∂P_rz/∂F_rz = μ; ∂P_rz/∂F_zr = μ (the symmetric part at rest).
        assert!(close(a[1][1], mu) && close(a[1][2], mu), "{:?}", a[1]);
        // Inside out: no stress.
        assert!(piola(c10, d1, &[1.0, 0.0, 0.0, 1.0, -0.1]).is_none());
    }
}
