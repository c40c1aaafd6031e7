//! Time integration: symplectic Euler, velocity Verlet, linearised backward Euler (Baraff &
//! Witkin 1998) and a static solve, behind one steppable [`Simulator`].
//!
//! * **Symplectic Euler** (semi-implicit): `v ← v + h M⁻¹ f(x, v, t)`, then `x ← x + h v`.
//! * **Velocity Verlet**: `x ← x + h v + ½ h² a`, `a' = M⁻¹ f(x', v + h a, t + h)` (the velocity
//!   for the dashpots is predicted), `v ← v + ½ h (a + a')`. Symplectic and second order for
//!   the undamped system, so it conserves energy to `O(h²)` with no drift.
//! * **Implicit**: one Newton step of backward Euler, `(M + h C + h² K) Δv = h (f₀ − h K v₀)`
//!   (Baraff & Witkin, "Large Steps in Cloth Simulation", SIGGRAPH 1998, Eq. 6 and 18), solved by
//!   their modified preconditioned conjugate gradients (§5.3: constrained vertices are filtered
//!   out of the search directions and get their velocity change prescribed), block-Jacobi
//!   preconditioner; `K` and `C` as assembled by the crate's linear system (positive definite).
//!   Unconditionally stable, numerically damped.
//! * **Static**: Newton's method on `f_int(x) + f_ext(x, t) = 0` with the full stiffness
//!   matrix and the symmetric linearisation of follower pressure (the loaded triangles' cone
//!   volumes, `p ∂²V`; falling back to the projected `K` alone when CG meets negative
//!   curvature), shifted by a Levenberg–Marquardt term `μ M` (Levenberg 1944, Marquardt 1963;
//!   Nocedal & Wright, *Numerical Optimization*, §10.3): the full step is tried first and
//!   taken if it passes the acceptance test of the line search below at step length 1; if it
//!   does not, `μ` is raised (to at least `1e−6 λ_max`, else ×10) and the step solved again; each
//!   accepted step lowers it (÷3) back toward `1e−9 λ_max`, which only keeps unconstrained rigid
//!   modes from making the system singular. From rest, a membrane has almost no stiffness
//!   across its surface, so plain Newton steps are orders of magnitude too long; the shift turns
//!   them toward `M⁻¹ f` and shortens them until the surface has taken up the load. Only once
//!   `μ` passes `100 λ_max` does a backtracking line search on the step take over (Armijo on the
//!   elastic energy with the loads frozen; for follower pressure any decrease of the residual
//!   norm); a step it accepts lowers `μ` as well. CG for each Newton step; converged at `‖r‖ ≤ 1e−8 × ‖f_ext‖` (or springs at 1e−3
//!   strain when unloaded), or at `‖r‖ ≤ 1e−6 × ‖f_ext‖` once five Newton steps in a row have
//!   each reduced the residual by less than half (the rate left by the open patch's boundary
//!   term, which the linearisation leaves out). At most 500 accepted and 100 rejected steps.
//!   Each step solves the equilibrium for the loads at the step's end time, starting from the
//!   previous one (load continuation).
//!
//! Constrained vertices (fixed, dragged, or set live with [`Simulator::set_prescribed`]) move
//! kinematically: at the end of each step they are at their target and their velocity is the
//! target's displacement over the step.
//!
//! **Stability** of the explicit integrators: `h ≤ 0.9 × 2/ω_max × (√(1 + ζ²) − ζ)` (the
//! central-difference limit for a mode of frequency `ω` and damping ratio `ζ`), `ω_max² ≈ λ_max`
//! of `M⁻¹ K` at rest by power iteration (150 iterations, M-inner product, Rayleigh
//! quotient), `ζ = max(spring damping ratio, α / 2ω_max)`. A step beyond that is refused, or
//! divided into `⌈dt / h_stable⌉` sub-steps when asked. `K` and `M` are restricted to the
//! particles that are free when the simulator is made (the fixed and dragged ones move
//! kinematically and do not oscillate; with the lens equator fixed, the stiff short springs of
//! the equator rim drop out). Holding more vertices later with [`Simulator::set_prescribed`]
//! only shrinks the free set, and a principal submatrix has no larger largest eigenvalue
//! (Cauchy interlacing), so the estimate stays an upper bound; releasing a vertex that was
//! not free at construction adds it to the set and re-estimates (sub-stepping if the step is
//! then beyond the limit).

mod cg;
mod dynamic;
mod static_solve;

use crate::loads::{IntegratorKind, Loads};
use crate::system::{Energies, LinearSystem, SpringSystem, V3};
use crate::SimError;
use cg::{dot, CgWork};

/// Integration settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SimOptions {
    /// The integrator.
    pub integrator: IntegratorKind,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Sub-step explicit integrators beyond their stable step instead of refusing.
    pub substep: bool,
    /// Relative residual of the conjugate gradients (`‖r‖ ≤ tol ‖b‖` in the preconditioner's
    /// norm).
    pub cg_tolerance: f64,
    /// Iteration limit of one conjugate-gradient solve.
    pub cg_max_iterations: usize,
    /// Preconditioner of the conjugate gradients.
    pub preconditioner: Preconditioner,
    /// Damping ratio of the dashpots (for the stability estimate; taken from the material).
    pub damping_ratio: f64,
    /// Mass-proportional particle damping, 1/ms (for the stability estimate).
    pub particle_damping_per_ms: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            integrator: IntegratorKind::Verlet,
            dt_ms: 0.1,
            substep: false,
            cg_tolerance: 1e-4,
            cg_max_iterations: 5000,
            preconditioner: Preconditioner::Auto,
            damping_ratio: 0.0,
            particle_damping_per_ms: 0.0,
        }
    }
}

/// Selective mass scaling ([`SpringSystem::scale_masses`]) until an explicit integrator with
/// the damping of `opts` has a stable step of at least `target_dt_ms` (the estimate of
/// [`Simulator::stable_dt`], by power iteration on the scaled system: the two-particle bound
/// is tightened by `0.9 (h_stable / target)²` and the scaling redone from the original masses
/// until the estimate passes, at most 30 times). Returns the scaled system, what was added and
/// the stable step reached.
///
/// # Errors
/// [`SimError::Invalid`] for a bad target; [`SimError::Solver`] if 30 rounds do not reach it.
pub fn scale_masses_to_step(
    sys: &SpringSystem,
    opts: &SimOptions,
    target_dt_ms: f64,
) -> Result<(SpringSystem, crate::MassScaling, f64), SimError> {
    if !(target_dt_ms.is_finite() && target_dt_ms > 0.0) {
        return Err(SimError::invalid(
            "target_dt_ms",
            format!("{target_dt_ms} must be finite and > 0"),
        ));
    }
    let probe = |s: &SpringSystem| -> Result<f64, SimError> {
        let o = SimOptions {
            integrator: IntegratorKind::Verlet,
            dt_ms: target_dt_ms,
            substep: true,
            ..opts.clone()
        };
        let sim = Simulator::new(s.clone(), Loads::default(), o)?;
        Ok(sim.stable_dt().unwrap_or(f64::INFINITY))
    };
    let z = opts.damping_ratio;
    let mut w = 0.9 * 2.0 / target_dt_ms * ((1.0 + z * z).sqrt() - z);
    let mut omega2 = w * w;
    for _ in 0..30 {
        let mut scaled = sys.clone();
        let report = scaled.scale_masses(omega2)?;
        let stable = probe(&scaled)?;
        if stable >= target_dt_ms {
            return Ok((scaled, report, stable));
        }
        w = (stable / target_dt_ms).powi(2) * 0.9;
        omega2 *= w;
    }
    Err(SimError::Solver(format!(
        "mass scaling did not reach a stable step of {target_dt_ms} ms in 30 rounds"
    )))
}

/// Preconditioner of the conjugate gradients (implicit and static solves).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Preconditioner {
    /// The inverted 3 × 3 diagonal blocks (Baraff & Witkin 1998 §5.3 use the diagonal).
    BlockJacobi,
    /// Aggregation multigrid V-cycle (see the crate's `amg` module: Vaněk, Mandel & Brezina
    /// 1996 aggregates, unsmoothed prolongator, Galerkin coarse operators, block-Jacobi
    /// smoothing).
    Multigrid,
    /// Multigrid from [`AUTO_MULTIGRID_PARTICLES`] free particles on, block Jacobi below.
    #[default]
    Auto,
}

/// Free particles from which [`Preconditioner::Auto`] chooses multigrid. The crossover was not
/// measured: the value keeps block Jacobi on the 420-vertex lens (9 iterations a step) and
/// multigrid on the 100 000-vertex one, where at the default tolerance 1e-4 it is about 10%
/// cheaper (`eyeforge bench simulate --big-only --only implicit [--preconditioner block-jacobi]`;
/// at 1e-2 block Jacobi is the cheaper one, docs/simulate.md).
pub const AUTO_MULTIGRID_PARTICLES: usize = 5000;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Constraint {
    Free,
    Fixed,
    Drag(usize),
    Live(V3),
}

/// Statistics of the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepStats {
    /// Conjugate-gradient iterations (implicit, static: summed over Newton iterations).
    pub cg_iterations: usize,
    /// Newton iterations (static).
    pub newton_iterations: usize,
}

/// A steppable simulation: a [`SpringSystem`], its [`Loads`], a state and an integrator.
#[derive(Clone, Debug)]
pub struct Simulator {
    sys: SpringSystem,
    loads: Loads,
    opts: SimOptions,
    x: Vec<V3>,
    v: Vec<V3>,
    acc: Vec<V3>,
    acc_valid: bool,
    t: f64,
    t0: f64,
    steps: u64,
    cons: Vec<Constraint>,
    free: Vec<u32>,
    constrained: Vec<u32>,
    h: f64,
    substeps: usize,
    stable: Option<f64>,
    lambda_max: f64,
    f: Vec<V3>,
    grad: Vec<V3>,
    lin: LinearSystem,
    cg: CgWork,
    last: StepStats,
    dv_prev: Vec<V3>,
    /// Particles free at construction or released since: the stability estimate's set.
    oscillating: Vec<bool>,
}

impl Simulator {
    /// A simulator at rest at `t = 0`.
    ///
    /// # Errors
    /// [`SimError::Invalid`] for a non-finite or non-positive time step or bad solver
    /// settings; [`SimError::Unstable`] for an explicit step beyond the stability limit
    /// without `substep`; [`SimError::Invalid`] for an invalid system.
    pub fn new(sys: SpringSystem, loads: Loads, opts: SimOptions) -> Result<Self, SimError> {
        sys.validate()?;
        if !(opts.dt_ms.is_finite() && opts.dt_ms > 0.0) {
            return Err(SimError::invalid(
                "dt_ms",
                format!("{} must be a finite number of milliseconds > 0", opts.dt_ms),
            ));
        }
        if !(opts.cg_tolerance > 0.0 && opts.cg_tolerance < 1.0) || opts.cg_max_iterations == 0 {
            return Err(SimError::invalid(
                "cg",
                "tolerance must be in (0, 1) and the iteration limit > 0",
            ));
        }
        let n = sys.len();
        let mut cons = vec![Constraint::Free; n];
        for &i in &loads.fixed {
            cons[i as usize] = Constraint::Fixed;
        }
        for (k, d) in loads.drags.iter().enumerate() {
            for &i in &d.vertices {
                cons[i as usize] = Constraint::Drag(k);
            }
        }
        let mut s = Self {
            x: sys.rest.clone(),
            v: vec![V3::zeros(); n],
            acc: vec![V3::zeros(); n],
            acc_valid: false,
            t: 0.0,
            t0: 0.0,
            steps: 0,
            cons,
            free: Vec::new(),
            constrained: Vec::new(),
            h: opts.dt_ms,
            substeps: 1,
            stable: None,
            lambda_max: 0.0,
            f: vec![V3::zeros(); n],
            grad: Vec::new(),
            lin: LinearSystem::default(),
            cg: CgWork::default(),
            last: StepStats::default(),
            dv_prev: Vec::new(),
            oscillating: Vec::new(),
            sys,
            loads,
            opts,
        };
        s.refresh_sets();
        s.oscillating = s.cg.mask.clone();
        s.update_stability(true)?;
        Ok(s)
    }

    /// `λ_max` over the particles that may oscillate, the stable step and the sub-steps.
    /// With `strict`, a step beyond the limit without sub-stepping is an error; otherwise (a
    /// vertex fixed since construction released later) it is sub-stepped.
    fn update_stability(&mut self, strict: bool) -> Result<(), SimError> {
        self.lambda_max = self.power_iteration();
        if self.opts.integrator.is_explicit() {
            let w = self.lambda_max.sqrt();
            let zeta = self
                .opts
                .damping_ratio
                .max(self.opts.particle_damping_per_ms / (2.0 * w.max(f64::MIN_POSITIVE)));
            let stable = if w > 0.0 {
                0.9 * 2.0 / w * ((1.0 + zeta * zeta).sqrt() - zeta)
            } else {
                f64::INFINITY
            };
            self.stable = Some(stable);
            self.substeps = 1;
            self.h = self.opts.dt_ms;
            if self.opts.dt_ms > stable {
                if strict && !self.opts.substep {
                    return Err(SimError::Unstable {
                        integrator: self.opts.integrator.name().into(),
                        dt_ms: self.opts.dt_ms,
                        stable_ms: stable,
                    });
                }
                self.substeps = (self.opts.dt_ms / stable).ceil() as usize;
                self.h = self.opts.dt_ms / self.substeps as f64;
            }
        }
        Ok(())
    }

    fn refresh_sets(&mut self) {
        self.free.clear();
        self.constrained.clear();
        for (i, c) in self.cons.iter().enumerate() {
            if *c == Constraint::Free {
                self.free.push(i as u32);
            } else {
                self.constrained.push(i as u32);
            }
        }
        self.cg.mask = self.cons.iter().map(|c| *c == Constraint::Free).collect();
        self.acc_valid = false;
    }

    /// `λ_max` of `M⁻¹ K` at rest restricted to the free particles (power iteration in the
    /// M-inner product, the constrained particles' components zeroed).
    fn power_iteration(&mut self) -> f64 {
        let n = self.sys.len();
        if n == 0 || (self.sys.springs.is_empty() && self.sys.volume.is_none()) {
            return 0.0;
        }
        let rest = self.sys.rest.clone();
        self.lin.assemble(&self.sys, &rest, 0.0, 0.0, 1.0);
        // Deterministic pseudo-random start (a Weyl sequence).
        let mut p: Vec<V3> = (0..n)
            .map(|i| {
                let g = |k: f64| ((i as f64 * 0.618_033_988_749 + k) * 12.9898).sin();
                V3::new(g(0.1), g(0.37), g(0.73))
            })
            .collect();
        let mut y = vec![V3::zeros(); n];
        let mut lambda = 0.0;
        let mnorm = |p: &[V3], m: &[f64]| -> f64 {
            p.iter()
                .zip(m)
                .map(|(p, m)| m * p.norm_squared())
                .sum::<f64>()
                .sqrt()
        };
        // Constrained particles move kinematically: only the free ones oscillate.
        let mask = self.oscillating.clone();
        let filter = |p: &mut [V3]| {
            for (q, &m) in p.iter_mut().zip(&mask) {
                if !m {
                    *q = V3::zeros();
                }
            }
        };
        filter(&mut p);
        for _ in 0..150 {
            let nm = mnorm(&p, &self.sys.mass);
            if !(nm > 0.0) {
                return 0.0;
            }
            for q in p.iter_mut() {
                *q /= nm;
            }
            self.lin.apply(&self.sys, &p, &mut y);
            // Rayleigh quotient pᵀKp / pᵀMp with pᵀMp = 1.
            lambda = dot(&p, &y);
            for ((q, yi), m) in p.iter_mut().zip(&y).zip(&self.sys.mass) {
                *q = yi / *m;
            }
            filter(&mut p);
        }
        lambda.max(0.0)
    }

    /// The system.
    pub fn system(&self) -> &SpringSystem {
        &self.sys
    }

    /// The loads.
    pub fn loads(&self) -> &Loads {
        &self.loads
    }

    /// The settings.
    pub fn options(&self) -> &SimOptions {
        &self.opts
    }

    /// Current positions, mm.
    pub fn positions(&self) -> &[V3] {
        &self.x
    }

    /// Current velocities, mm/ms.
    pub fn velocities(&self) -> &[V3] {
        &self.v
    }

    /// Current time, ms.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Stable step estimate of an explicit integrator, ms.
    pub fn stable_dt(&self) -> Option<f64> {
        self.stable
    }

    /// `ω_max = √λ_max(M⁻¹K)` at rest, rad/ms.
    pub fn omega_max(&self) -> f64 {
        self.lambda_max.sqrt()
    }

    /// Sub-steps per step (1 unless sub-stepping).
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Statistics of the last step.
    pub fn last_stats(&self) -> StepStats {
        self.last
    }

    /// Sets positions and velocities (e.g. an initial perturbation); constrained vertices keep
    /// their targets at the next step.
    ///
    /// # Errors
    /// [`SimError::Invalid`] for wrong lengths or non-finite values.
    pub fn set_state(&mut self, x: Vec<V3>, v: Vec<V3>) -> Result<(), SimError> {
        let n = self.sys.len();
        if x.len() != n || v.len() != n {
            return Err(SimError::invalid(
                "state",
                format!("need {n} positions and velocities"),
            ));
        }
        if x.iter().chain(&v).any(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SimError::invalid("state", "non-finite value"));
        }
        self.x = x;
        self.v = v;
        self.acc_valid = false;
        Ok(())
    }

    /// Prescribes the position of `vertex` from the next step on (a tool holding it); it moves
    /// there during the next step and stays until [`Simulator::release`].
    ///
    /// # Errors
    /// [`SimError::Invalid`] for an id out of range or a non-finite position.
    pub fn set_prescribed(&mut self, vertex: usize, position: V3) -> Result<(), SimError> {
        if vertex >= self.sys.len() {
            return Err(SimError::invalid(
                "vertex",
                format!("{vertex} out of range (0..{})", self.sys.len()),
            ));
        }
        if !position.iter().all(|c| c.is_finite()) {
            return Err(SimError::invalid("position", "non-finite"));
        }
        let was_free = self.cons[vertex] == Constraint::Free;
        self.cons[vertex] = Constraint::Live(position);
        if was_free {
            self.refresh_sets();
        }
        Ok(())
    }

    /// Releases a vertex set with [`Simulator::set_prescribed`] (fixed and dragged vertices of
    /// the loads are not affected). Returns whether it was held.
    pub fn release(&mut self, vertex: usize) -> bool {
        if matches!(self.cons.get(vertex), Some(Constraint::Live(_))) {
            self.cons[vertex] = Constraint::Free;
            self.refresh_sets();
            if !self.oscillating[vertex] {
                // A vertex fixed at construction joins the oscillating set: re-estimate (and
                // sub-step if the step is now beyond the limit).
                self.oscillating[vertex] = true;
                let _ = self.update_stability(false);
            }
            true
        } else {
            false
        }
    }

    fn target(&self, i: usize, t: f64) -> V3 {
        match self.cons[i] {
            Constraint::Free | Constraint::Fixed => self.sys.rest[i],
            Constraint::Drag(k) => {
                let d = &self.loads.drags[k];
                self.sys.rest[i] + d.displacement * d.ramp.at(t)
            }
            Constraint::Live(p) => p,
        }
    }

    /// Total force at `(x, v, t)` into `self.f`.
    fn total_force(&mut self, t: f64) -> (f64, f64) {
        let e = self
            .sys
            .internal_forces(&self.x, &self.v, &mut self.f, &mut self.grad);
        let p = self.loads.add_forces(&self.sys, &self.x, t, &mut self.f);
        (e, p)
    }

    fn place_constrained(&mut self, t1: f64, h: f64) {
        for k in 0..self.constrained.len() {
            let i = self.constrained[k] as usize;
            let p = self.target(i, t1);
            self.v[i] = (p - self.x[i]) / h;
            self.x[i] = p;
        }
    }

    /// [`SimError::Diverged`] when a position or velocity is non-finite, or so large that
    /// its square (and so the energies) overflows.
    fn check_finite(&self) -> Result<(), SimError> {
        let s: f64 = self
            .x
            .iter()
            .zip(&self.v)
            .map(|(p, v)| p.norm_squared() + v.norm_squared())
            .sum();
        if s.is_finite() {
            return Ok(());
        }
        let bad = |p: &V3| !p.norm_squared().is_finite();
        let vertex = (0..self.x.len())
            .find(|&i| bad(&self.x[i]) || bad(&self.v[i]))
            .unwrap_or(0);
        Err(SimError::Diverged {
            step: self.steps,
            time_ms: self.t,
            vertex,
        })
    }

    /// Advances one step of `dt_ms` (explicit integrators possibly in sub-steps; the static
    /// integrator solves the equilibrium at the new time).
    ///
    /// # Errors
    /// [`SimError::Diverged`] when a position becomes non-finite (the state is then invalid);
    /// [`SimError::Solver`] when CG or Newton fail.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.last = StepStats::default();
        match self.opts.integrator {
            IntegratorKind::Symplectic => {
                for _ in 0..self.substeps {
                    self.symplectic(self.h);
                }
            }
            IntegratorKind::Verlet => {
                for _ in 0..self.substeps {
                    self.verlet(self.h);
                }
            }
            IntegratorKind::Implicit => self.implicit(self.opts.dt_ms)?,
            IntegratorKind::Static => self.static_step(self.opts.dt_ms)?,
        }
        self.steps += 1;
        // Whole steps land on exact multiples of dt (no drift from summing sub-steps).
        self.t = self.t0 + self.steps as f64 * self.opts.dt_ms;
        self.check_finite()
    }

    /// Energies of the current state, mJ.
    pub fn energies(&self) -> Energies {
        let mut f = vec![V3::zeros(); self.sys.len()];
        let external = self.loads.add_forces(&self.sys, &self.x, self.t, &mut f);
        Energies {
            kinetic: self.sys.kinetic_energy(&self.v),
            elastic: self.sys.elastic_energy(&self.x),
            external,
        }
    }

    /// Largest displacement from the rest positions, mm.
    pub fn max_displacement(&self) -> f64 {
        self.x
            .iter()
            .zip(&self.sys.rest)
            .map(|(x, r)| (x - r).norm())
            .fold(0.0, f64::max)
    }

    /// Linear momentum, g·mm/ms.
    pub fn momentum(&self) -> V3 {
        self.sys.momentum(&self.v)
    }
}
