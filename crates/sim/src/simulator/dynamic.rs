//! The dynamic integrators: symplectic Euler, velocity Verlet and one Newton step of backward
//! Euler (Baraff & Witkin, "Large Steps in Cloth Simulation", SIGGRAPH 1998, Eq. 6 and 18), as
//! described in the parent module's docs.

use super::Simulator;
use crate::system::V3;
use crate::SimError;

impl Simulator {
    pub(super) fn symplectic(&mut self, h: f64) {
        let t1 = self.t + h;
        self.total_force(self.t);
        for &i in &self.free {
            let i = i as usize;
            self.v[i] += self.f[i] * (h / self.sys.mass[i]);
            self.x[i] += self.v[i] * h;
        }
        self.place_constrained(t1, h);
        self.t = t1;
    }

    pub(super) fn verlet(&mut self, h: f64) {
        let t1 = self.t + h;
        if !self.acc_valid {
            self.total_force(self.t);
            for i in 0..self.x.len() {
                self.acc[i] = self.f[i] / self.sys.mass[i];
            }
            self.acc_valid = true;
        }
        for &i in &self.free {
            let i = i as usize;
            self.x[i] += self.v[i] * h + self.acc[i] * (0.5 * h * h);
            self.v[i] += self.acc[i] * h; // predicted, for the dashpots
        }
        self.place_constrained(t1, h);
        self.total_force(t1);
        for &i in &self.free {
            let i = i as usize;
            let a1 = self.f[i] / self.sys.mass[i];
            // v was advanced by h a₀ above; the Verlet update is v₀ + h (a₀ + a₁)/2.
            self.v[i] += (a1 - self.acc[i]) * (0.5 * h);
            self.acc[i] = a1;
        }
        self.t = t1;
    }

    pub(super) fn implicit(&mut self, h: f64) -> Result<(), SimError> {
        let n = self.sys.len();
        let t1 = self.t + h;
        self.total_force(t1);
        let x0 = std::mem::take(&mut self.x);
        self.lin.assemble(&self.sys, &x0, 1.0, h, h * h);
        // b = h f₀ − h² K v₀ (the assembled stiffness part already carries h²).
        let mut kv = vec![V3::zeros(); n];
        self.lin.apply_stiffness(&self.sys, &self.v, &mut kv);
        self.cg.b.clear();
        self.cg.b.extend((0..n).map(|i| self.f[i] * h - kv[i]));
        self.cg.z.clear();
        self.cg.z.resize(n, V3::zeros());
        self.x = x0;
        for k in 0..self.constrained.len() {
            let i = self.constrained[k] as usize;
            let p = self.target(i, t1);
            self.cg.z[i] = (p - self.x[i]) / h - self.v[i];
        }
        // Warm start from the previous step's velocity change (smooth motion changes it little).
        let mut dv = std::mem::take(&mut self.dv_prev);
        let it = self.pcg(&mut dv, self.opts.cg_tolerance)?;
        self.last.cg_iterations = it;
        for ((v, x), d) in self.v.iter_mut().zip(self.x.iter_mut()).zip(&dv) {
            *v += d;
            *x += *v * h;
        }
        for k in 0..self.constrained.len() {
            let i = self.constrained[k] as usize;
            self.x[i] = self.target(i, t1);
        }
        self.dv_prev = dv;
        self.t = t1;
        Ok(())
    }
}
