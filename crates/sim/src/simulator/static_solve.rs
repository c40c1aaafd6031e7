//! The static solve: Newton's method on `f_int(x) + f_ext(x, t) = 0`, shifted by a
//! Levenberg–Marquardt term `μ M` (Levenberg 1944, Marquardt 1963; Nocedal & Wright,
//! *Numerical Optimization*, §10.3) with a backtracking line search once the shift reaches its
//! bound, as described in the parent module's docs.

use super::cg::dot;
use super::{Constraint, Simulator, StepStats};
use crate::system::{SpringSystem, V3};
use crate::SimError;

/// Smallest Levenberg–Marquardt shift of the static solve, `μ / λ_max` (it only keeps
/// unconstrained rigid modes from making the system singular).
const STATIC_MU_MIN: f64 = 1e-9;
/// The shift after the first rejected full step, `μ / λ_max`, if larger than `STATIC_MU_UP μ`.
const STATIC_MU_FIRST: f64 = 1e-6;
/// Factor on μ after a rejected full step.
const STATIC_MU_UP: f64 = 10.0;
/// Factor on μ after an accepted full step.
const STATIC_MU_DOWN: f64 = 1.0 / 3.0;
/// Largest shift, `μ / λ_max`: from there on a rejected step goes to the line search.
const STATIC_MU_MAX: f64 = 1e2;
/// Whether the static solve's exact Newton system carries the follower pressure's symmetric
/// linearisation ([`crate::system`]'s `LinearSystem::add_pressure`).
const STATIC_LINEARISE_PRESSURE: bool = true;
/// Newton iterations (accepted steps) of one static step before it gives up. The
/// 100 000-vertex surface of `eyeforge bench simulate` under the default loads needs 229 (its
/// residual falls by about 2 % per iteration from the 120th to the 224th, then quadratically);
/// the 20 000-vertex lens 116, the 2000-vertex one of the tests 38.
const STATIC_MAX_NEWTON: usize = 500;
/// Rejected full steps of one static step before it gives up.
const STATIC_MAX_REJECTED: usize = 100;
impl Simulator {
    /// Residual `f_int(x, 0) + f_ext(x, t)` (filtered) into `self.f`; returns its norm.
    fn residual(&mut self, t: f64, zero: &[V3]) -> f64 {
        let v = std::mem::replace(&mut self.v, zero.to_vec());
        self.total_force(t);
        self.v = v;
        let mut s = 0.0;
        for i in 0..self.f.len() {
            if self.cons[i] == Constraint::Free {
                s += self.f[i].norm_squared();
            } else {
                self.f[i] = V3::zeros();
            }
        }
        s.sqrt()
    }

    pub(super) fn static_step(&mut self, h: f64) -> Result<(), SimError> {
        let n = self.sys.len();
        let t1 = self.t + h;
        for k in 0..self.constrained.len() {
            let i = self.constrained[k] as usize;
            self.x[i] = self.target(i, t1);
        }
        let zero = vec![V3::zeros(); n];
        // Force scale for the tolerance: external loads, or springs at 1e-3 strain.
        let mut fext = vec![V3::zeros(); n];
        self.loads.add_forces(&self.sys, &self.x, t1, &mut fext);
        let fscale = dot(&fext, &fext).sqrt().max(
            1e-3 * self
                .sys
                .springs
                .iter()
                .map(|s| s.k * s.rest)
                .fold(0.0, f64::max),
        );
        if !fscale.is_finite() {
            return Err(SimError::Solver(format!(
                "static solve: the loads at t = {t1} ms are not finite in size (too large)"
            )));
        }
        let tol = 1e-8 * fscale.max(f64::MIN_POSITIVE);
        // Levenberg–Marquardt regularisation `μ M` (see the module documentation): the
        // smallest μ keeps unconstrained rigid modes from making the system singular; a
        // rejected full step raises μ (a shorter step, turned toward M⁻¹ f), an accepted
        // one lowers it back toward Newton's.
        let mu_min = STATIC_MU_MIN * self.lambda_max;
        let mu_max = STATIC_MU_MAX * self.lambda_max;
        let mut mu = mu_min;
        let mut rejected = 0;
        let mut res = self.residual(t1, &zero);
        let mut newton = 0;
        let mut cg_total = 0;
        let mut slow = 0;
        while res > tol {
            // A stalled iteration near equilibrium (the Picard rate of an unlinearised follower
            // pressure, or the f32 blocks of the operator): accept at 1e-6 of the force scale.
            if slow >= 5 && res <= 1e-6 * fscale {
                break;
            }
            if newton >= STATIC_MAX_NEWTON || rejected >= STATIC_MAX_REJECTED {
                return Err(SimError::Solver(format!(
                    "static solve: Newton did not converge in {newton} iterations ({rejected} rejected steps) at t = {t1} ms (residual {res:.3e} N, tolerance {tol:.1e} N); is the body held (fix or drag a region)?"
                )));
            }
            let res_before = res;
            let x0 = self.x.clone();
            // Full Hessian first (quadratic convergence near a stable equilibrium); the
            // projected one when CG meets negative curvature.
            let mut dx = vec![V3::zeros(); n];
            let mut solved = false;
            for exact in [true, false] {
                self.lin.assemble_with(&self.sys, &x0, mu, 0.0, 1.0, exact);
                if exact && STATIC_LINEARISE_PRESSURE {
                    self.lin.add_pressure(&self.loads.pressures, t1, &x0);
                }
                self.cg.b.clear();
                self.cg.b.extend_from_slice(&self.f);
                self.cg.z.clear();
                self.cg.z.resize(n, V3::zeros());
                // Inexact Newton (Eisenstat & Walker 1996, choice 2 flavour): a loose linear
                // tolerance far from equilibrium, tight near it.
                let eta = (res / fscale).clamp(self.opts.cg_tolerance, 1e-2);
                dx.iter_mut().for_each(|v| *v = V3::zeros());
                match self.pcg(&mut dx, eta) {
                    Ok(it) => {
                        cg_total += it;
                        // The full Hessian may give an ascent direction away from a stable
                        // equilibrium: then use the projected one.
                        if exact && !(dot(&self.f, &dx) > 0.0) {
                            continue;
                        }
                        solved = true;
                        break;
                    }
                    Err(_) if exact => continue,
                    Err(e) => return Err(e),
                }
            }
            debug_assert!(solved);
            // Line search: Armijo on Π(x) = E_elastic(x) − f_ext(x₀)·(x − x₀), the potential
            // with the external loads frozen at x₀ (exact for the dead loads; for follower
            // pressure a Picard linearisation). The direction solves a positive-definite system
            // with right-hand side −∇Π(x₀), so it descends Π. Any decrease of the residual norm
            // is accepted too.
            let slope = dot(&self.f, &dx);
            let mut fext0 = vec![V3::zeros(); n];
            self.loads.add_forces(&self.sys, &x0, t1, &mut fext0);
            let frozen = |x: &[V3], sys: &SpringSystem| {
                sys.elastic_energy(x) - (0..n).map(|i| fext0[i].dot(&(x[i] - x0[i]))).sum::<f64>()
            };
            let pi0 = frozen(&x0, &self.sys);
            // Dead loads only (a true potential): the longest step (halving from 1) that
            // satisfies Armijo on Π. With follower pressure: the longest that lowers the
            // residual norm, else the longest satisfying Armijo on the frozen-load Π.
            let conservative = self.loads.pressures.is_empty();
            // The step of length α: positions x₀ + α dx, the residual there (in `self.f`) and
            // whether it satisfies Armijo on Π.
            let trial = |sim: &mut Self, alpha: f64| {
                for i in 0..n {
                    sim.x[i] = x0[i] + dx[i] * alpha;
                }
                let r = sim.residual(t1, &zero);
                let armijo = r.is_finite()
                    && slope > 0.0
                    && frozen(&sim.x, &sim.sys) <= pi0 - 1e-4 * alpha * slope;
                (r, armijo)
            };
            // The full step first: taken if it passes the test below at α = 1; if not, μ is
            // raised and the step solved again, until μ reaches its bound and the line search
            // below takes over.
            if mu < mu_max {
                let f0 = self.f.clone();
                let (r, armijo) = trial(self, 1.0);
                if r.is_finite() && (armijo || (!conservative && r < res)) {
                    res = r;
                    newton += 1;
                    slow = if res > 0.5 * res_before { slow + 1 } else { 0 };
                    mu = (mu * STATIC_MU_DOWN).max(mu_min);
                    continue;
                }
                self.x.copy_from_slice(&x0);
                self.f = f0;
                mu = (mu * STATIC_MU_UP).max(STATIC_MU_FIRST * self.lambda_max);
                rejected += 1;
                continue;
            }
            let mut alpha = 1.0;
            let mut accepted = false;
            let mut armijo_alpha = None;
            for _ in 0..40 {
                let (r, armijo) = trial(self, alpha);
                if r.is_finite() && ((conservative && armijo) || (!conservative && r < res)) {
                    res = r;
                    accepted = true;
                    break;
                }
                if armijo_alpha.is_none() && armijo {
                    armijo_alpha = Some(alpha);
                }
                alpha *= 0.5;
            }
            if let (false, Some(a)) = (accepted, armijo_alpha) {
                res = trial(self, a).0;
                accepted = true;
            }
            if !accepted {
                self.x = x0;
                res = self.residual(t1, &zero);
                if res <= 1e-6 * fscale {
                    break; // stagnated at round-off level, close enough
                }
                return Err(SimError::Solver(format!(
                    "static solve: line search failed at t = {t1} ms (residual {res:.3e} N); is the body held (fix or drag a region)?"
                )));
            }
            newton += 1;
            slow = if res > 0.5 * res_before { slow + 1 } else { 0 };
            // A step the line search accepted lowers the shift too, so that full steps are
            // tried again once the system allows them.
            mu = (mu * STATIC_MU_DOWN).max(mu_min);
        }
        self.v.iter_mut().for_each(|v| *v = V3::zeros());
        self.last = StepStats {
            cg_iterations: cg_total,
            newton_iterations: newton,
        };
        self.acc_valid = false;
        self.t = t1;
        Ok(())
    }
}
