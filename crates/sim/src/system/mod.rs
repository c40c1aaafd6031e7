//! The mass-spring model of Dai et al. (2010), Eq. 17:
//! `m_i a_i = Σ_j g_ij − d_i v_i + f_ext,i`, with the surface vertices as particles and the
//! surface edges as linear viscous springs.
//!
//! # Units
//!
//! Millimetres, grams and milliseconds throughout. Then force is g·mm/ms² = **1 N**, stiffness
//! N/mm, pressure and Young's modulus N/mm² = **MPa** (1 kPa = 1e−3), energy N·mm = **mJ**,
//! density g/mm³ (1.1 g/cm³ = 1.1e−3 g/mm³), damping g/ms = N·ms/mm, acceleration mm/ms²
//! (1 m/s² = 1e−3 mm/ms²; gravity 9.81e−3).
//!
//! # Terms
//!
//! * **Structural springs** on every edge `(i, j)`: `g_ij = −[k_ij (L − L₀) + c_ij (v_i − v_j)·u] u`
//!   with `u = (x_i − x_j)/L`, rest length `L₀` from the undeformed surface, and a dashpot `c_ij`
//!   acting along the spring (internal: it conserves momentum).
//! * **Bending springs** (optional) between the two vertices opposite each edge, stiffness
//!   `bending_ratio × k_ij` of that edge: they resist folding about the edge.
//! * **Volume term** (optional, closed surfaces): `E_V = ½ K (V − V₀)² / V₀` with `K` a bulk
//!   modulus, force `−K (V − V₀)/V₀ ∂V/∂x_i` (∂V/∂x_a = (x_b × x_c)/6 summed over the triangles
//!   `(a, b, c)` at `a`); a closed spring network otherwise has no resistance to volume change.
//! * **Particle damping** `d_i = α m_i` (mass-proportional, `α` in 1/ms).
//!
//! # From material constants
//!
//! [`Material`] derives the parameters from a density and a Young's modulus by the rule of
//! shared/reference/eye-anatomy.md, `k_edge = Σ E V_e / L²` over the volume elements `e`
//! sharing the edge (a heuristic, not an equivalence). For a closed surface the elements are the
//! tetrahedra obtained by **coning each triangle to the centroid of the vertices**, so each edge
//! collects the two tetrahedra of its two triangles; for an open surface with a thickness `t`
//! they are the prisms `t × area` of its triangles. Masses: density × element volume, each
//! element's volume split equally among its three surface vertices (the cone apex is not a
//! particle), so the total mass is `ρ V` (closed) or `ρ A t` (open); if coning gives a vertex a
//! non-positive share (a surface far from star-shaped about its centroid) the closed-surface
//! mass is distributed by vertex area share instead. Spring damping `c_ij = 2 ζ √(k_ij m_ij)`
//! with the reduced mass `m_ij = m_i m_j / (m_i + m_j)` and a damping ratio `ζ`.

mod linear;
mod material;
#[cfg(test)]
mod tests;

use eyeforge_geometry::TriMesh;
use serde::{Deserialize, Serialize};

use crate::SimError;

pub(crate) use eyeforge_core::Vector3 as V3;
pub(crate) use linear::LinearSystem;
pub use material::{lens_density_g_cm3, lens_youngs_modulus_kpa, Material, Stiffness};

/// A linear viscous spring.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spring {
    /// First particle.
    pub i: u32,
    /// Second particle.
    pub j: u32,
    /// Stiffness, N/mm.
    pub k: f64,
    /// Rest length, mm.
    pub rest: f64,
    /// Dashpot along the spring, N·ms/mm.
    pub c: f64,
}
fn nonneg(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            key,
            format!("{v} must be finite and >= 0"),
        ))
    }
}

fn positive(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::invalid(
            key,
            format!("{v} must be finite and > 0"),
        ))
    }
}

/// `v` at most `max` (after the sign checks above): beyond it no material is meant, and the
/// stable-step estimate and energies overflow.
fn at_most(key: &str, v: f64, max: f64) -> Result<(), SimError> {
    if v <= max {
        Ok(())
    } else {
        Err(SimError::invalid(
            key,
            format!("{v:e} is more than {max:e}"),
        ))
    }
}

/// The volume-preserving term `E_V = ½ K (V − V₀)² / V₀`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VolumeTerm {
    /// Bulk modulus `K`, MPa.
    pub bulk_modulus: f64,
    /// Rest volume `V₀`, mm³.
    pub rest_volume: f64,
}

/// What [`SpringSystem::scale_masses`] did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MassScaling {
    /// Added mass over the original total mass.
    pub added_mass_fraction: f64,
    /// Particles whose mass was increased.
    pub scaled_particles: usize,
}

/// Energies of a state, mJ.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Energies {
    /// `½ Σ m v²`.
    pub kinetic: f64,
    /// Springs (structural and bending) and the volume term.
    pub elastic: f64,
    /// Potential of the conservative external loads (gravity, pull forces at their current
    /// value): `−Σ f·(x − x₀)`. Pressure (a follower load) has none.
    pub external: f64,
}

impl Energies {
    /// `kinetic + elastic + external`.
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.external
    }
}

/// A particle system: rest positions, masses, springs, optional volume term and damping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpringSystem {
    /// Undeformed positions, mm.
    pub rest: Vec<V3>,
    /// Lumped masses, g.
    pub mass: Vec<f64>,
    /// Particle damping `d_i`, g/ms.
    pub damping: Vec<f64>,
    /// Structural then bending springs.
    pub springs: Vec<Spring>,
    /// How many of `springs` are structural (the rest are bending springs).
    pub structural: usize,
    /// Triangles of the surface (for the volume term, pressure loads and output).
    pub triangles: Vec<[u32; 3]>,
    /// The volume term, if any (needs a closed surface).
    pub volume: Option<VolumeTerm>,
}

/// Signed volume `Σ x_a·(x_b × x_c)/6` of a closed, outward-oriented surface.
pub(crate) fn volume_of(x: &[V3], tris: &[[u32; 3]]) -> f64 {
    let mut acc = 0.0;
    for t in tris {
        let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
        acc += a.dot(&b.cross(&c));
    }
    acc / 6.0
}

/// Unique undirected edges of a triangle list, with the one or two triangles on each.
pub(crate) fn edges_of(tris: &[[u32; 3]]) -> Vec<((u32, u32), [u32; 2], u8)> {
    let mut half: Vec<(u32, u32, u32)> = Vec::with_capacity(tris.len() * 3);
    for (k, t) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            half.push((a.min(b), a.max(b), k as u32));
        }
    }
    half.sort_unstable();
    let mut out: Vec<((u32, u32), [u32; 2], u8)> = Vec::with_capacity(half.len() / 2 + 1);
    for (a, b, k) in half {
        match out.last_mut() {
            Some(((x, y), ts, n)) if *x == a && *y == b => {
                if (*n as usize) < 2 {
                    ts[*n as usize] = k;
                }
                *n = n.saturating_add(1);
            }
            _ => out.push(((a, b), [k, u32::MAX], 1)),
        }
    }
    out
}

impl SpringSystem {
    /// A system from its parts (for tests and custom networks). No triangles, no volume term.
    ///
    /// # Errors
    /// [`SimError::Invalid`] for a non-finite position, a non-positive mass, a negative
    /// damping, a spring with an out-of-range or repeated end, a negative or non-finite
    /// stiffness, rest length or dashpot.
    pub fn from_parts(
        rest: Vec<V3>,
        mass: Vec<f64>,
        damping: Vec<f64>,
        springs: Vec<Spring>,
    ) -> Result<Self, SimError> {
        let n = rest.len();
        let structural = springs.len();
        let s = Self {
            rest,
            mass,
            damping,
            springs,
            structural,
            triangles: Vec::new(),
            volume: None,
        };
        if s.mass.len() != n || s.damping.len() != n {
            return Err(SimError::invalid(
                "mass",
                format!("need one mass and one damping per particle ({n})"),
            ));
        }
        s.validate()?;
        Ok(s)
    }

    /// Checks positions, masses, damping, springs and the volume term.
    ///
    /// # Errors
    /// See [`SpringSystem::from_parts`].
    pub fn validate(&self) -> Result<(), SimError> {
        let n = self.rest.len();
        for (i, p) in self.rest.iter().enumerate() {
            if !p.iter().all(|x| x.is_finite()) {
                return Err(SimError::invalid(
                    format!("vertex {i}"),
                    "non-finite position",
                ));
            }
        }
        for (i, &m) in self.mass.iter().enumerate() {
            if !(m.is_finite() && m > 0.0) {
                return Err(SimError::invalid(
                    format!("mass of vertex {i}"),
                    format!("{m} g: masses must be finite and > 0"),
                ));
            }
        }
        for (i, &d) in self.damping.iter().enumerate() {
            nonneg(&format!("damping of vertex {i}"), d)?;
        }
        for (k, s) in self.springs.iter().enumerate() {
            if s.i as usize >= n || s.j as usize >= n || s.i == s.j {
                return Err(SimError::invalid(
                    format!("spring {k}"),
                    format!("ends {} and {} must be distinct vertices < {n}", s.i, s.j),
                ));
            }
            nonneg(&format!("spring {k} stiffness"), s.k)?;
            nonneg(&format!("spring {k} rest length"), s.rest)?;
            nonneg(&format!("spring {k} damping"), s.c)?;
        }
        if let Some(v) = self.volume {
            nonneg("bulk modulus", v.bulk_modulus)?;
            positive("rest volume", v.rest_volume)?;
        }
        Ok(())
    }

    /// The system of a tissue surface with the constants of `material` (see the module
    /// documentation for every rule).
    ///
    /// # Errors
    /// [`SimError::Mesh`] when the surface is not a closed manifold and no thickness is given
    /// (or a volume term is asked for), has non-finite or degenerate geometry (an edge of zero
    /// length, a non-positive volume); [`SimError::Invalid`] for bad constants.
    pub fn from_surface(mesh: &TriMesh, material: &Material) -> Result<Self, SimError> {
        material.validate()?;
        let n = mesh.vertices.len();
        if n < 3 || mesh.triangles.is_empty() {
            return Err(SimError::Mesh(
                "fewer than 3 vertices or no triangles".into(),
            ));
        }
        let x: Vec<V3> = mesh.vertices.iter().map(|p| p.coords).collect();
        if let Some(i) = x.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(SimError::Mesh(format!(
                "vertex {i} has a non-finite coordinate"
            )));
        }
        let closed = mesh.check_closed_manifold();
        let bulk = material.bulk_modulus_mpa();
        let shell = material.thickness_mm;
        match (&closed, shell) {
            (Err(e), None) => {
                return Err(SimError::Mesh(format!(
                    "a closed manifold surface is needed (or give material.thickness_mm for an open shell): {e}"
                )))
            }
            (Err(e), Some(_)) if bulk > 0.0 && material.bulk_modulus_kpa.is_some() => {
                return Err(SimError::Mesh(format!(
                    "the volume term needs a closed manifold surface: {e}"
                )))
            }
            (Err(_), Some(_)) => {
                // An open shell: check indices at least.
                for (k, t) in mesh.triangles.iter().enumerate() {
                    if t.iter().any(|&i| i as usize >= n) || t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                        return Err(SimError::Mesh(format!(
                            "triangle {k} has an out-of-range or repeated vertex"
                        )));
                    }
                }
                // A shell may have boundary edges, but no edge shared by three or more
                // triangles (a non-manifold edge has no well-defined bending pair or normal).
                if let Some(((a, b), _, c)) =
                    edges_of(&mesh.triangles).into_iter().find(|e| e.2 > 2)
                {
                    return Err(SimError::Mesh(format!(
                        "non-manifold edge {a}-{b} is shared by {c} triangles (at most 2 allowed, even for an open shell)"
                    )));
                }
            }
            _ => {}
        }
        let is_closed = closed.is_ok() && shell.is_none();
        let rho = material.density_g_cm3 * 1e-3;
        let tris = mesh.triangles.clone();
        // Element volumes per triangle: coned tetrahedra or prisms.
        let centroid = x.iter().sum::<V3>() / n as f64;
        let elem: Vec<f64> = tris
            .iter()
            .map(|t| {
                let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
                match shell {
                    None => (a - centroid).dot(&(b - centroid).cross(&(c - centroid))) / 6.0,
                    Some(th) => 0.5 * (b - a).cross(&(c - a)).norm() * th,
                }
            })
            .collect();
        let mut mass = vec![0.0; n];
        for (t, v) in tris.iter().zip(&elem) {
            for &i in t {
                mass[i as usize] += rho * v / 3.0;
            }
        }
        if mass.iter().any(|&m| !(m > 0.0)) {
            if !is_closed {
                return Err(SimError::Mesh(
                    "a vertex has no positive area (unused vertex or degenerate triangles)".into(),
                ));
            }
            let total = rho * volume_of(&x, &tris);
            if !(total > 0.0) {
                return Err(SimError::Mesh(format!(
                    "enclosed volume {:.6e} mm³ is not positive (inward-oriented triangles?)",
                    total / rho
                )));
            }
            let mut area = vec![0.0; n];
            for t in &tris {
                let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
                let ar = 0.5 * (b - a).cross(&(c - a)).norm();
                for &i in t {
                    area[i as usize] += ar / 3.0;
                }
            }
            let atot: f64 = area.iter().sum();
            for i in 0..n {
                mass[i] = total * area[i] / atot;
            }
            if let Some(i) = mass.iter().position(|&m| !(m > 0.0)) {
                return Err(SimError::Mesh(format!("vertex {i} has zero area")));
            }
        }
        let edges = edges_of(&tris);
        let mut springs = Vec::with_capacity(edges.len() * 2);
        let zeta = material.spring_damping_ratio;
        let dashpot = |k: f64, i: usize, j: usize| {
            let mr = mass[i] * mass[j] / (mass[i] + mass[j]);
            2.0 * zeta * (k * mr).sqrt()
        };
        for &((a, b), ts, cnt) in &edges {
            let l = (x[a as usize] - x[b as usize]).norm();
            if !(l > 0.0) {
                return Err(SimError::Mesh(format!(
                    "edge {a}-{b} has zero length (coincident vertices)"
                )));
            }
            let k = match material.stiffness {
                Stiffness::SpringNPerMm(k) => k,
                Stiffness::YoungsModulusKpa(e) => {
                    let ev: f64 = ts[..(cnt.min(2) as usize)]
                        .iter()
                        .map(|&t| elem[t as usize].abs())
                        .sum();
                    e * 1e-3 * ev / (l * l)
                }
            };
            springs.push(Spring {
                i: a,
                j: b,
                k,
                rest: l,
                c: dashpot(k, a as usize, b as usize),
            });
        }
        let structural = springs.len();
        if material.bending_ratio > 0.0 {
            for (e, &((a, b), ts, cnt)) in edges.iter().enumerate() {
                if cnt != 2 {
                    continue;
                }
                let opp = |t: u32| {
                    tris[t as usize]
                        .iter()
                        .copied()
                        .find(|&w| w != a && w != b)
                        .unwrap_or(a)
                };
                let (p, q) = (opp(ts[0]), opp(ts[1]));
                let l = (x[p as usize] - x[q as usize]).norm();
                if p == q || !(l > 0.0) {
                    continue;
                }
                let k = material.bending_ratio * springs[e].k;
                springs.push(Spring {
                    i: p.min(q),
                    j: p.max(q),
                    k,
                    rest: l,
                    c: dashpot(k, p as usize, q as usize),
                });
            }
        }
        let volume = if is_closed && bulk > 0.0 {
            let v0 = volume_of(&x, &tris);
            if !(v0 > 0.0) {
                return Err(SimError::Mesh(format!(
                    "enclosed volume {v0:.6e} mm³ is not positive (inward-oriented triangles?)"
                )));
            }
            Some(VolumeTerm {
                bulk_modulus: bulk,
                rest_volume: v0,
            })
        } else {
            None
        };
        let damping = mass
            .iter()
            .map(|m| material.particle_damping_per_ms * m)
            .collect();
        let s = Self {
            rest: x,
            mass,
            damping,
            springs,
            structural,
            triangles: tris,
            volume,
        };
        s.validate()?;
        Ok(s)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.rest.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }

    /// **Selective mass scaling** (as in Abaqus/Explicit's "fixed mass scaling" to a target
    /// time increment, Abaqus Analysis User's Guide §11.7.1): adds mass to the particles of the
    /// springs whose two-particle frequency `ω_s² = k (1/m_i + 1/m_j)` exceeds `omega2_max`,
    /// until none does, so that an explicit integrator can take a longer stable step. Each
    /// pass multiplies both masses of every offending spring by `ω_s² / omega2_max` (the
    /// largest factor over the springs at a particle); a few passes settle the shared particles.
    /// The particle damping `d_i = α m_i` is scaled with the mass; spring dashpots are kept.
    ///
    /// This changes the physics (inertia of the scaled particles; static equilibria are
    /// unchanged): it is opt-in, and the returned [`MassScaling`] tells how much mass was added.
    ///
    /// # Errors
    /// [`SimError::Invalid`] for a non-finite or non-positive `omega2_max`.
    pub fn scale_masses(&mut self, omega2_max: f64) -> Result<MassScaling, SimError> {
        positive("omega2_max", omega2_max)?;
        let before = self.total_mass();
        let alpha: Vec<f64> = self
            .damping
            .iter()
            .zip(&self.mass)
            .map(|(d, m)| d / m)
            .collect();
        let mut scaled = vec![false; self.len()];
        for _ in 0..50 {
            let mut factor = vec![1.0f64; self.len()];
            for s in &self.springs {
                let (i, j) = (s.i as usize, s.j as usize);
                let w2 = s.k * (1.0 / self.mass[i] + 1.0 / self.mass[j]);
                if w2 > omega2_max {
                    let f = w2 / omega2_max;
                    factor[i] = factor[i].max(f);
                    factor[j] = factor[j].max(f);
                }
            }
            if factor.iter().all(|&f| f == 1.0) {
                break;
            }
            for (i, f) in factor.iter().enumerate() {
                if *f > 1.0 {
                    self.mass[i] *= f;
                    scaled[i] = true;
                }
            }
        }
        for ((d, m), a) in self.damping.iter_mut().zip(&self.mass).zip(&alpha) {
            *d = a * m;
        }
        Ok(MassScaling {
            added_mass_fraction: self.total_mass() / before - 1.0,
            scaled_particles: scaled.iter().filter(|&&b| b).count(),
        })
    }

    /// Total mass, g.
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Internal forces (springs, dashpots, volume term, particle damping) at positions `x` and
    /// velocities `v`, written into `f` (overwritten); returns the elastic energy.
    pub fn internal_forces(&self, x: &[V3], v: &[V3], f: &mut [V3], grad: &mut Vec<V3>) -> f64 {
        for (fi, (vi, d)) in f.iter_mut().zip(v.iter().zip(&self.damping)) {
            *fi = -vi * *d;
        }
        let dashpots = self.springs.iter().any(|s| s.c != 0.0);
        let mut e = if dashpots {
            self.spring_forces::<true>(x, v, f)
        } else {
            self.spring_forces::<false>(x, v, f)
        };
        if let Some(vt) = self.volume {
            // One pass for V and 6 ∂V/∂x, one for the forces. On a closed surface
            // 6 ∂V/∂x_a = Σ_{t ∋ a} x_b × x_c equals Σ_{t ∋ a} n_t with the area vector
            // n_t = (x_b − x_a) × (x_c − x_a) (the extra terms x_a × (x_b − x_c) cancel around
            // each one-ring), and 6V = Σ_t x_a·n_t: one cross product per triangle, not three.
            grad.clear();
            grad.resize(x.len(), V3::zeros());
            let mut vol6 = 0.0;
            for t in &self.triangles {
                let (ia, ib, ic) = (t[0] as usize, t[1] as usize, t[2] as usize);
                let a = x[ia];
                let n = (x[ib] - a).cross(&(x[ic] - a));
                vol6 += a.dot(&n);
                grad[ia] += n;
                grad[ib] += n;
                grad[ic] += n;
            }
            let dv = vol6 / 6.0 - vt.rest_volume;
            e += 0.5 * vt.bulk_modulus * dv * dv / vt.rest_volume;
            let p = vt.bulk_modulus * dv / vt.rest_volume / 6.0;
            for (fi, g) in f.iter_mut().zip(grad.iter()) {
                *fi -= g * p;
            }
        }
        e
    }

    /// Spring and dashpot forces added to `f`; returns the spring energy. Consecutive springs
    /// that share their first end (the edge list is sorted) accumulate that end's force in a
    /// register rather than through memory.
    #[inline]
    fn spring_forces<const DASHPOTS: bool>(&self, x: &[V3], v: &[V3], f: &mut [V3]) -> f64 {
        let mut e = 0.0;
        let Some(first) = self.springs.first() else {
            return 0.0;
        };
        let mut cur = first.i as usize;
        let mut acc = V3::zeros();
        for s in &self.springs {
            let (i, j) = (s.i as usize, s.j as usize);
            if i != cur {
                f[cur] += acc;
                acc = V3::zeros();
                cur = i;
            }
            let d = x[i] - x[j];
            let l2 = d.norm_squared();
            if !(l2 > 0.0) {
                continue;
            }
            let l = l2.sqrt();
            let inv = 1.0 / l;
            let stretch = l - s.rest;
            e += s.k * stretch * stretch;
            let mut mag = s.k * stretch;
            if DASHPOTS {
                mag += s.c * (v[i] - v[j]).dot(&d) * inv;
            }
            let fv = d * (mag * inv);
            acc -= fv;
            f[j] += fv;
        }
        f[cur] += acc;
        0.5 * e
    }

    /// Elastic energy at `x` (springs and volume term).
    pub fn elastic_energy(&self, x: &[V3]) -> f64 {
        let mut e: f64 = self
            .springs
            .iter()
            .map(|s| {
                let st = (x[s.i as usize] - x[s.j as usize]).norm() - s.rest;
                0.5 * s.k * st * st
            })
            .sum();
        if let Some(vt) = self.volume {
            let dv = volume_of(x, &self.triangles) - vt.rest_volume;
            e += 0.5 * vt.bulk_modulus * dv * dv / vt.rest_volume;
        }
        e
    }

    /// `∂V/∂x` into `grad` (resized), returns `V`.
    pub(crate) fn volume_gradient(&self, x: &[V3], grad: &mut Vec<V3>) -> f64 {
        grad.clear();
        grad.resize(x.len(), V3::zeros());
        let mut vol = 0.0;
        for t in &self.triangles {
            let (ia, ib, ic) = (t[0] as usize, t[1] as usize, t[2] as usize);
            let (a, b, c) = (x[ia], x[ib], x[ic]);
            let bc = b.cross(&c);
            vol += a.dot(&bc);
            grad[ia] += bc;
            grad[ib] += c.cross(&a);
            grad[ic] += a.cross(&b);
        }
        for g in grad.iter_mut() {
            *g /= 6.0;
        }
        vol / 6.0
    }

    /// Kinetic energy `½ Σ m v²`.
    pub fn kinetic_energy(&self, v: &[V3]) -> f64 {
        0.5 * v
            .iter()
            .zip(&self.mass)
            .map(|(v, m)| m * v.norm_squared())
            .sum::<f64>()
    }

    /// Linear momentum `Σ m v`, g·mm/ms.
    pub fn momentum(&self, v: &[V3]) -> V3 {
        v.iter().zip(&self.mass).map(|(v, m)| v * *m).sum()
    }
}
