//! The linearised system of the implicit and static solvers: per-spring 3 × 3 blocks, the
//! volume term's rank-one part and the follower pressure's linearisation, with the
//! matrix–vector products and block-Jacobi blocks the conjugate gradients need.

use crate::loads::Pressure;

use super::{SpringSystem, V3};

/// The linearised system `A = M + h (D + C) + h² K` of a Baraff–Witkin step (or `K + μ M` for
/// the static solve), assembled per spring as `B_e = a_e I + b_e u_e u_eᵀ` plus the rank-one
/// volume term `h² (K_V / V₀) g gᵀ`.
///
/// `K_e = k [u uᵀ + max(0, 1 − L₀/L)(I − u uᵀ)]` is the spring's stiffness matrix with the
/// negative transverse part of a compressed spring dropped (so `A` stays positive definite,
/// Baraff & Witkin 1998 §5 / Choi & Ko 2002), and the volume term keeps only its Gauss–Newton
/// part (the `(V − V₀) ∂²V` curvature term is dropped). Follower (pressure) loads are
/// linearised only for the static solve ([`LinearSystem::add_pressure`]).
#[derive(Clone, Debug, Default)]
pub(crate) struct LinearSystem {
    pub diag: Vec<f64>,
    /// One packed block per spring (32 bytes: the matrix–vector product is memory-bound).
    pub blk: Vec<Block>,
    pub vol_coef: f64,
    pub vol_grad: Vec<V3>,
    /// `h² K (V − V₀)/V₀ / 6` for the curvature part of the volume term (exact Hessians only).
    pub vol_curv: f64,
    pub vol_x: Vec<V3>,
    /// Pressure triangles with `p / 6` each, for the symmetric linearisation of follower
    /// pressure (static solve, exact Hessians only; positions in `vol_x`).
    pub pres: Vec<([u32; 3], f64)>,
}

/// A spring's block `B = a I + (bk + bc) u uᵀ` (stiffness part `a I + bk u uᵀ`), stored in
/// `f32` (the operator stays exactly symmetric; CG and Newton residuals are in `f64`).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Block {
    pub i: u32,
    pub j: u32,
    pub a: f32,
    pub bk: f32,
    pub bc: f32,
    pub u: [f32; 3],
}

impl Block {
    #[inline]
    fn u(&self) -> V3 {
        V3::new(self.u[0] as f64, self.u[1] as f64, self.u[2] as f64)
    }
}

impl LinearSystem {
    /// Whether some spring block has a negative isotropic part (exact Hessian, compressed).
    pub fn has_negative(&self) -> bool {
        self.blk.iter().any(|b| b.a < 0.0)
    }

    /// Whether the operator may be indefinite (exact Hessians: compressed springs, the volume
    /// term's curvature, the pressure linearisation).
    pub fn may_be_indefinite(&self) -> bool {
        self.vol_curv != 0.0 || !self.pres.is_empty() || self.has_negative()
    }

    /// Adds the linearisation of follower pressure at `x` to the operator (after
    /// [`LinearSystem::assemble_with`], exact Hessians, `h² = 1`): the loaded triangles'
    /// forces `−p ∂V_t/∂x` with `V_t = a·(b×c)/6` the cone volume of triangle `t` from the
    /// origin (on a closed loaded surface the same sum as the area-vector forces of
    /// `Loads::add_forces`; on an open patch it differs by a boundary term), whose Jacobian
    /// `−p ∂²V_t` is symmetric, so `p ∂²V_t` joins the stiffness.
    pub fn add_pressure(&mut self, pressures: &[Pressure], t: f64, x: &[V3]) {
        self.pres.clear();
        for pr in pressures {
            let p = pr.pressure * pr.ramp.at(t);
            if p != 0.0 {
                self.pres
                    .extend(pr.triangles.iter().map(|tri| (*tri, p / 6.0)));
            }
        }
        if !self.pres.is_empty() && self.vol_x.is_empty() {
            self.vol_x.extend_from_slice(x);
        }
    }

    /// Assembles `mass_coef·M + h (D + C) + h2·K` at positions `x` (the projected,
    /// positive semi-definite `K`).
    pub fn assemble(&mut self, sys: &SpringSystem, x: &[V3], mass_coef: f64, h: f64, h2: f64) {
        self.assemble_with(sys, x, mass_coef, h, h2, false);
    }

    /// As [`LinearSystem::assemble`]; with `exact`, the full stiffness matrix (compressed
    /// springs' negative transverse stiffness and the volume term's curvature kept), which may
    /// be indefinite away from a stable equilibrium.
    pub fn assemble_with(
        &mut self,
        sys: &SpringSystem,
        x: &[V3],
        mass_coef: f64,
        h: f64,
        h2: f64,
        exact: bool,
    ) {
        let n = sys.len();
        self.diag.clear();
        self.diag.extend(
            sys.mass
                .iter()
                .zip(&sys.damping)
                .map(|(m, d)| mass_coef * m + h * d),
        );
        self.blk.resize(sys.springs.len(), Block::default());
        for (k, s) in sys.springs.iter().enumerate() {
            let d = x[s.i as usize] - x[s.j as usize];
            let l = d.norm();
            let (u, alpha) = if l > 0.0 {
                let a = 1.0 - s.rest / l;
                (d / l, if exact { a } else { a.max(0.0) })
            } else {
                (V3::zeros(), 0.0)
            };
            self.blk[k] = Block {
                i: s.i,
                j: s.j,
                a: (h2 * s.k * alpha) as f32,
                bk: (h2 * s.k * (1.0 - alpha)) as f32,
                bc: (h * s.c) as f32,
                u: [u.x as f32, u.y as f32, u.z as f32],
            };
        }
        self.vol_curv = 0.0;
        self.vol_x.clear();
        self.pres.clear();
        match sys.volume {
            Some(vt) => {
                let vol = sys.volume_gradient(x, &mut self.vol_grad);
                self.vol_coef = h2 * vt.bulk_modulus / vt.rest_volume;
                if exact {
                    self.vol_curv =
                        h2 * vt.bulk_modulus * (vol - vt.rest_volume) / vt.rest_volume / 6.0;
                    self.vol_x.extend_from_slice(x);
                }
            }
            None => {
                self.vol_coef = 0.0;
                self.vol_grad.clear();
            }
        }
        debug_assert_eq!(self.diag.len(), n);
    }

    /// `y = A p`.
    pub fn apply(&self, sys: &SpringSystem, p: &[V3], y: &mut [V3]) {
        for ((yi, pi), d) in y.iter_mut().zip(p).zip(&self.diag) {
            *yi = pi * *d;
        }
        self.scatter_blocks(p, y, |b| (b.a as f64, (b.bk + b.bc) as f64));
        self.apply_volume(sys, p, y);
    }

    /// `y += Σ_e B_e (p_i − p_j)` at `i`, `− …` at `j`, with `B_e = α I + β u uᵀ` and
    /// `(α, β) = coef(block)`. A run of blocks with the same first end (the springs are sorted
    /// by it) keeps that end's sum in registers (no store-to-load chain through `y[i]`; correct
    /// in any order, fastest sorted).
    #[inline]
    fn scatter_blocks(&self, p: &[V3], y: &mut [V3], coef: impl Fn(&Block) -> (f64, f64)) {
        let Some(first) = self.blk.first() else {
            return;
        };
        let mut cur = first.i as usize;
        let mut acc = V3::zeros();
        let mut pc = p[cur];
        for b in &self.blk {
            let (i, j) = (b.i as usize, b.j as usize);
            if i != cur {
                y[cur] += acc;
                acc = V3::zeros();
                cur = i;
                pc = p[i];
            }
            let dp = pc - p[j];
            let u = b.u();
            let (alpha, beta) = coef(b);
            let w = dp * alpha + u * (beta * u.dot(&dp));
            acc += w;
            y[j] -= w;
        }
        y[cur] += acc;
    }

    /// `y = A p` without the volume term and with the negative isotropic parts of compressed
    /// springs dropped (the positive-definite operator of the multigrid preconditioner).
    pub fn apply_springs(&self, p: &[V3], y: &mut [V3]) {
        for ((yi, pi), d) in y.iter_mut().zip(p).zip(&self.diag) {
            *yi = pi * *d;
        }
        self.scatter_blocks(p, y, |b| (b.a.max(0.0) as f64, (b.bk + b.bc) as f64));
    }

    /// `y = h² K p` (the stiffness part alone).
    pub fn apply_stiffness(&self, sys: &SpringSystem, p: &[V3], y: &mut [V3]) {
        y.iter_mut().for_each(|v| *v = V3::zeros());
        self.scatter_blocks(p, y, |b| (b.a as f64, b.bk as f64));
        self.apply_volume(sys, p, y);
    }

    fn apply_volume(&self, sys: &SpringSystem, p: &[V3], y: &mut [V3]) {
        let x = &self.vol_x;
        for &(t, s) in &self.pres {
            cone_hessian_product(t, s, x, p, y);
        }
        if self.vol_curv != 0.0 {
            for &t in &sys.triangles {
                cone_hessian_product(t, self.vol_curv, x, p, y);
            }
        }
        if self.vol_coef > 0.0 {
            let gp: f64 = self.vol_grad.iter().zip(p).map(|(g, p)| g.dot(p)).sum();
            let c = self.vol_coef * gp;
            for (yi, g) in y.iter_mut().zip(&self.vol_grad) {
                *yi += g * c;
            }
        }
    }

    /// The 3×3 diagonal blocks of `A`, inverted (block-Jacobi preconditioner).
    pub fn block_jacobi(&self, _sys: &SpringSystem, out: &mut Vec<nalgebra::Matrix3<f64>>) {
        out.clear();
        out.extend(self.diag.iter().map(|d| nalgebra::Matrix3::identity() * *d));
        for b in &self.blk {
            let u = b.u();
            let blk = nalgebra::Matrix3::identity() * (b.a as f64).max(0.0)
                + u * u.transpose() * (b.bk + b.bc) as f64;
            out[b.i as usize] += blk;
            out[b.j as usize] += blk;
        }
        if self.vol_coef > 0.0 {
            for (o, g) in out.iter_mut().zip(&self.vol_grad) {
                *o += g * g.transpose() * self.vol_coef;
            }
        }
        for m in out.iter_mut() {
            *m = m.try_inverse().unwrap_or_else(|| {
                let d = m.diagonal();
                nalgebra::Matrix3::from_diagonal(&d.map(|x| if x > 0.0 { 1.0 / x } else { 0.0 }))
            });
        }
    }
}

/// `y += 6 s ∂²V_t · p` for the cone volume `V_t = a·(b×c)/6` of triangle `t` at positions
/// `x` (the Hessian of a triple product: `∂(b×c)/∂b · db = db×c`, and so on).
#[inline]
fn cone_hessian_product(t: [u32; 3], s: f64, x: &[V3], p: &[V3], y: &mut [V3]) {
    let (ia, ib, ic) = (t[0] as usize, t[1] as usize, t[2] as usize);
    let (a, b, c) = (x[ia], x[ib], x[ic]);
    let (da, db, dc) = (p[ia], p[ib], p[ic]);
    y[ia] += (db.cross(&c) + b.cross(&dc)) * s;
    y[ib] += (dc.cross(&a) + c.cross(&da)) * s;
    y[ic] += (da.cross(&b) + a.cross(&db)) * s;
}
