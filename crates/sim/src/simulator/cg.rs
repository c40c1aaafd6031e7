//! The modified preconditioned conjugate gradients of the implicit and static solves (Baraff
//! & Witkin, "Large Steps in Cloth Simulation", SIGGRAPH 1998, §5.3): constrained vertices are
//! filtered out of the search directions and get their value prescribed; block-Jacobi or
//! multigrid preconditioning.

use nalgebra::Matrix3;

use super::{Preconditioner, Simulator, AUTO_MULTIGRID_PARTICLES};
use crate::amg::Amg;
use crate::system::V3;
use crate::SimError;

#[derive(Clone, Debug, Default)]
pub(super) struct CgWork {
    pub(super) r: Vec<V3>,
    pub(super) c: Vec<V3>,
    pub(super) q: Vec<V3>,
    pub(super) s: Vec<V3>,
    pub(super) b: Vec<V3>,
    pub(super) z: Vec<V3>,
    pub(super) pre: Vec<Matrix3<f64>>,
    pub(super) mask: Vec<bool>,
    pub(super) amg: Amg,
}

pub(super) fn dot(a: &[V3], b: &[V3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

impl Simulator {
    /// Modified PCG (Baraff & Witkin 1998, §5.3) for `A y = b`, `y = z` on constrained
    /// vertices. `self.lin` holds `A`; `b` in `cg.b`, `z` in `cg.z`; the solution in `y`.
    /// Preconditioned by block Jacobi or the multigrid V-cycle
    /// ([`SimOptions::preconditioner`](super::SimOptions::preconditioner)).
    pub(super) fn pcg(&mut self, y: &mut Vec<V3>, tol: f64) -> Result<usize, SimError> {
        let n = self.sys.len();
        let multigrid = match self.opts.preconditioner {
            Preconditioner::BlockJacobi => false,
            Preconditioner::Multigrid => true,
            Preconditioner::Auto => self.free.len() >= AUTO_MULTIGRID_PARTICLES,
        };
        let CgWork {
            r,
            c,
            q,
            s,
            b,
            z,
            pre,
            mask,
            amg,
        } = &mut self.cg;
        r.resize(n, V3::zeros());
        c.resize(n, V3::zeros());
        q.resize(n, V3::zeros());
        s.resize(n, V3::zeros());
        self.lin.block_jacobi(&self.sys, pre);
        if multigrid {
            amg.setup(&self.sys, &self.lin, mask);
        }
        let sys = &self.sys;
        let lin = &self.lin;
        // s = B v (v zero on constrained vertices; s too).
        let mut precondition = |v: &[V3], s: &mut [V3]| {
            if multigrid {
                amg.apply(lin, pre, v, s);
            } else {
                for i in 0..n {
                    s[i] = if mask[i] { pre[i] * v[i] } else { V3::zeros() };
                }
            }
        };
        // Initial guess: the caller's `y` on free vertices (warm start), `z` on constrained ones.
        if y.len() != n {
            y.clear();
            y.resize(n, V3::zeros());
        }
        for i in 0..n {
            if !mask[i] {
                y[i] = z[i];
            }
        }
        let filter = |v: &mut [V3]| {
            for (x, &m) in v.iter_mut().zip(mask.iter()) {
                if !m {
                    *x = V3::zeros();
                }
            }
        };
        // δ₀ from the filtered right-hand side, in the block-Jacobi norm whatever the
        // preconditioner (so that a tolerance means the same accuracy with either).
        for i in 0..n {
            s[i] = if mask[i] { pre[i] * b[i] } else { V3::zeros() };
        }
        let fb: f64 = (0..n).filter(|&i| mask[i]).map(|i| b[i].dot(&s[i])).sum();
        if !fb.is_finite() {
            return Err(SimError::Solver(
                "the linear system's right-hand side is not finite (loads, displacements or velocities too large)".into(),
            ));
        }
        lin.apply(sys, y, q);
        for i in 0..n {
            r[i] = b[i] - q[i];
        }
        filter(r);
        precondition(r, c);
        let mut delta = dot(r, c);
        let jacobi_norm = |r: &[V3]| -> f64 {
            (0..n)
                .filter(|&i| mask[i])
                .map(|i| r[i].dot(&(pre[i] * r[i])))
                .sum()
        };
        let eps2 = tol * tol;
        let mut rr = if multigrid { jacobi_norm(r) } else { delta };
        // Relative to the right-hand side; when that is exactly zero (at rest, nothing held
        // moving) but the warm start is not, relative to the first residual, or the test
        // would ask for an exact zero and report a relative residual of infinity.
        let reference = if fb > 0.0 { fb } else { rr };
        let stop = eps2 * reference;
        let mut it = 0;
        while rr > stop && delta > 0.0 {
            if it >= self.opts.cg_max_iterations {
                return Err(SimError::Solver(format!(
                    "conjugate gradients did not converge in {it} iterations (relative residual {:.3e}, tolerance {:.1e})",
                    (rr / reference).sqrt(),
                    tol
                )));
            }
            lin.apply(sys, c, q);
            // `c` is zero on constrained vertices, so `c·q` needs no filtered `q`.
            let cq = dot(c, q);
            if !(cq > 0.0) {
                if lin.may_be_indefinite() {
                    return Err(SimError::Solver("negative curvature".into()));
                }
                break; // search direction lost positive curvature (round-off): stop here
            }
            let alpha = delta / cq;
            for i in 0..n {
                if mask[i] {
                    y[i] += c[i] * alpha;
                    r[i] -= q[i] * alpha;
                }
            }
            precondition(r, s);
            let dnew = dot(r, s);
            let beta = dnew / delta;
            delta = dnew;
            rr = if multigrid { jacobi_norm(r) } else { delta };
            for i in 0..n {
                c[i] = s[i] + c[i] * beta;
            }
            it += 1;
        }
        Ok(it)
    }
}
