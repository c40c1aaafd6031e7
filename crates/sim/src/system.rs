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

use eyeforge_geometry::TriMesh;
use eyeforge_model::materials::MASS_SPRING_VOLUME_NU;
use serde::{Deserialize, Serialize};

use crate::loads::Pressure;
use crate::SimError;

pub(crate) use eyeforge_core::Vector3 as V3;

/// Density of the lens, g/cm³ (the tissue table, [`eyeforge_model::materials`]).
pub fn lens_density_g_cm3() -> f64 {
    eyeforge_model::materials::material("lens").density_g_cm3()
}

/// Young's modulus of the lens, kPa (the tissue table).
pub fn lens_youngs_modulus_kpa() -> f64 {
    eyeforge_model::materials::material("lens").e_mpa * 1e3
}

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

/// How spring stiffness is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Stiffness {
    /// From a Young's modulus in kPa by `k_edge = Σ E V_e / L²` (see the module docs).
    YoungsModulusKpa(f64),
    /// The same stiffness for every structural spring, N/mm.
    SpringNPerMm(f64),
}

/// Material constants of a simulated tissue surface (units in the field names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// Density, g/cm³ (lens 1.1).
    pub density_g_cm3: f64,
    /// Structural spring stiffness.
    pub stiffness: Stiffness,
    /// Bending springs across every edge with `bending_ratio × k_edge` (0: none).
    pub bending_ratio: f64,
    /// Bulk modulus of the volume term, kPa (0: no volume term). Default: `E / (3 (1 − 2ν))`
    /// with `ν = 0.45` for a Young's modulus, i.e. 3.33 E
    /// ([`eyeforge_model::materials::MASS_SPRING_VOLUME_NU`]).
    pub bulk_modulus_kpa: Option<f64>,
    /// Shell thickness, mm, for an open surface (masses `ρ A t`, prisms in the stiffness rule).
    pub thickness_mm: Option<f64>,
    /// Mass-proportional particle damping `α`, 1/ms (`d_i = α m_i`).
    pub particle_damping_per_ms: f64,
    /// Damping ratio `ζ` of each spring's dashpot (`c = 2 ζ √(k m_red)`).
    pub spring_damping_ratio: f64,
}

impl Default for Material {
    /// The lens of the tissue table ([`eyeforge_model::materials`], which the FE decks use
    /// too): 1.1 g/cm³, `E = 1 kPa` (young lens substance, 0.5–3 kPa in eye-anatomy.md),
    /// volume term with `ν = 0.45` (the table's [`MASS_SPRING_VOLUME_NU`], not the FE lens's
    /// 0.49), no bending springs, spring damping ratio
    /// 0.05, particle damping 0.
    fn default() -> Self {
        Self {
            density_g_cm3: lens_density_g_cm3(),
            stiffness: Stiffness::YoungsModulusKpa(lens_youngs_modulus_kpa()),
            bending_ratio: 0.0,
            bulk_modulus_kpa: None,
            thickness_mm: None,
            particle_damping_per_ms: 0.0,
            spring_damping_ratio: 0.05,
        }
    }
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

impl Material {
    /// Checks every constant (finite, positive where needed, and within the bounds of any
    /// material: density in [1e-3, 1e3] g/cm³, Young's modulus at most 1e10 kPa (diamond:
    /// about 1.2e9), …).
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        positive("material.density_g_cm3", self.density_g_cm3)?;
        at_most("material.density_g_cm3", self.density_g_cm3, 1e3)?;
        if self.density_g_cm3 < 1e-3 {
            return Err(SimError::invalid(
                "material.density_g_cm3",
                format!("{:e} is less than 1e-3", self.density_g_cm3),
            ));
        }
        match self.stiffness {
            Stiffness::YoungsModulusKpa(e) => {
                positive("material.stiffness.youngs_modulus_kpa", e)?;
                at_most("material.stiffness.youngs_modulus_kpa", e, 1e10)?;
            }
            Stiffness::SpringNPerMm(k) => {
                positive("material.stiffness.spring_n_per_mm", k)?;
                at_most("material.stiffness.spring_n_per_mm", k, 1e9)?;
            }
        }
        nonneg("material.bending_ratio", self.bending_ratio)?;
        at_most("material.bending_ratio", self.bending_ratio, 1e3)?;
        if let Some(k) = self.bulk_modulus_kpa {
            nonneg("material.bulk_modulus_kpa", k)?;
            at_most("material.bulk_modulus_kpa", k, 1e11)?;
        }
        if let Some(t) = self.thickness_mm {
            positive("material.thickness_mm", t)?;
            at_most("material.thickness_mm", t, 1e3)?;
        }
        nonneg(
            "material.particle_damping_per_ms",
            self.particle_damping_per_ms,
        )?;
        at_most(
            "material.particle_damping_per_ms",
            self.particle_damping_per_ms,
            1e6,
        )?;
        nonneg("material.spring_damping_ratio", self.spring_damping_ratio)?;
        at_most(
            "material.spring_damping_ratio",
            self.spring_damping_ratio,
            1e3,
        )?;
        Ok(())
    }

    /// The bulk modulus in MPa that applies (explicit, or 3.33 E by default; 0 for given
    /// spring stiffness without an explicit value).
    pub fn bulk_modulus_mpa(&self) -> f64 {
        match (self.bulk_modulus_kpa, self.stiffness) {
            (Some(k), _) => k * 1e-3,
            (None, Stiffness::YoungsModulusKpa(e)) => {
                e * 1e-3 / (3.0 * (1.0 - 2.0 * MASS_SPRING_VOLUME_NU))
            }
            (None, Stiffness::SpringNPerMm(_)) => 0.0,
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_core::Point2;
    use eyeforge_geometry::revolve_region;

    fn sphere(r: f64) -> TriMesh {
        let n = 24;
        let region: Vec<Point2> = (0..=n)
            .map(|k| {
                let phi = std::f64::consts::PI * k as f64 / n as f64;
                Point2::new(
                    if k == 0 || k == n { 0.0 } else { r * phi.sin() },
                    -r * phi.cos(),
                )
            })
            .collect();
        revolve_region(&region, 32).unwrap()
    }

    #[test]
    fn masses_sum_to_density_times_volume_and_forces_vanish_at_rest() {
        let m = sphere(2.0);
        let s = SpringSystem::from_surface(&m, &Material::default()).unwrap();
        let expect = 1.1e-3 * m.volume();
        assert!((s.total_mass() - expect).abs() / expect < 1e-12);
        let zero = vec![V3::zeros(); s.len()];
        let mut f = zero.clone();
        let e = s.internal_forces(&s.rest, &zero, &mut f, &mut Vec::new());
        assert!(e.abs() < 1e-20);
        assert!(f.iter().all(|f| f.norm() < 1e-15));
        assert_eq!(s.structural, 3 * s.len() - 6);
    }

    #[test]
    fn forces_are_minus_the_energy_gradient() {
        let m = sphere(2.0);
        let mat = Material {
            bending_ratio: 0.3,
            ..Material::default()
        };
        let s = SpringSystem::from_surface(&m, &mat).unwrap();
        let x: Vec<V3> = s
            .rest
            .iter()
            .enumerate()
            .map(|(i, p)| p * 1.02 + V3::new((i as f64).sin(), (i as f64 * 0.7).cos(), 0.3) * 0.05)
            .collect();
        let zero = vec![V3::zeros(); s.len()];
        let mut f = zero.clone();
        s.internal_forces(&x, &zero, &mut f, &mut Vec::new());
        for i in [0usize, 7, 100] {
            for a in 0..3 {
                let h = 1e-6;
                let mut xp = x.clone();
                xp[i][a] += h;
                let mut xm = x.clone();
                xm[i][a] -= h;
                let g = (s.elastic_energy(&xp) - s.elastic_energy(&xm)) / (2.0 * h);
                assert!(
                    (f[i][a] + g).abs() < 1e-6 * (1.0 + g.abs()) + 1e-12,
                    "{} {}",
                    f[i][a],
                    g
                );
            }
        }
    }

    #[test]
    fn exact_hessian_matches_finite_differences_of_the_forces() {
        let m = sphere(2.0);
        let s = SpringSystem::from_surface(&m, &Material::default()).unwrap();
        let x: Vec<V3> = s
            .rest
            .iter()
            .enumerate()
            .map(|(i, p)| p * 0.97 + V3::new((i as f64).sin(), (i as f64 * 0.3).cos(), 0.1) * 0.05)
            .collect();
        let p: Vec<V3> = (0..s.len())
            .map(|i| V3::new((i as f64 * 1.7).cos(), (i as f64 * 0.9).sin(), 0.5))
            .collect();
        let mut lin = LinearSystem::default();
        lin.assemble_with(&s, &x, 0.0, 0.0, 1.0, true);
        let mut kp = vec![V3::zeros(); s.len()];
        lin.apply(&s, &p, &mut kp);
        let zero = vec![V3::zeros(); s.len()];
        let eps = 1e-6;
        let force = |sign: f64| {
            let xe: Vec<V3> = x
                .iter()
                .zip(&p)
                .map(|(a, b)| a + b * (sign * eps))
                .collect();
            let mut f = zero.clone();
            s.internal_forces(&xe, &zero, &mut f, &mut Vec::new());
            f
        };
        let (fp, fm) = (force(1.0), force(-1.0));
        let scale = kp.iter().map(|v| v.norm()).fold(0.0, f64::max);
        for i in 0..s.len() {
            let fd = -(fp[i] - fm[i]) / (2.0 * eps);
            assert!(
                (fd - kp[i]).norm() < 1e-5 * scale,
                "{i}: {fd:?} vs {:?}",
                kp[i]
            );
        }
    }

    #[test]
    fn bad_constants_and_surfaces_are_refused() {
        let m = sphere(1.0);
        let bad = Material {
            density_g_cm3: -1.0,
            ..Material::default()
        };
        assert!(matches!(
            SpringSystem::from_surface(&m, &bad),
            Err(SimError::Invalid { .. })
        ));
        let bad = Material {
            stiffness: Stiffness::SpringNPerMm(f64::NAN),
            ..Material::default()
        };
        assert!(SpringSystem::from_surface(&m, &bad).is_err());
        // Beyond any material: the stable step and energies would overflow.
        for bad in [
            Material {
                stiffness: Stiffness::YoungsModulusKpa(1e300),
                ..Material::default()
            },
            Material {
                density_g_cm3: 1e-300,
                ..Material::default()
            },
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains("material.") && e.contains("1e"), "{e}");
        }
        let mut open = m.clone();
        open.triangles.pop();
        assert!(matches!(
            SpringSystem::from_surface(&open, &Material::default()),
            Err(SimError::Mesh(_))
        ));
        let shell = Material {
            thickness_mm: Some(0.1),
            ..Material::default()
        };
        let s = SpringSystem::from_surface(&open, &shell).unwrap();
        assert!(s.volume.is_none());
        // Three triangles on one edge: refused, closed or not.
        let fin = TriMesh {
            vertices: [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0],
                [0.0, 0.0, 1.0],
            ]
            .iter()
            .map(|p| eyeforge_core::Point3::new(p[0], p[1], p[2]))
            .collect(),
            triangles: vec![[0, 1, 2], [0, 3, 1], [0, 1, 4]],
        };
        let e = SpringSystem::from_surface(&fin, &shell)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("non-manifold edge 0-1 is shared by 3 triangles"),
            "{e}"
        );
        let e = SpringSystem::from_surface(&fin, &Material::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("closed manifold"), "{e}");
        let e = SpringSystem::from_parts(
            vec![V3::zeros(), V3::x()],
            vec![1.0, -1.0],
            vec![0.0, 0.0],
            vec![],
        )
        .unwrap_err();
        assert!(e.to_string().contains("mass of vertex 1"), "{e}");
        let e = SpringSystem::from_parts(
            vec![V3::zeros(), V3::x()],
            vec![1.0, 1.0],
            vec![0.0, 0.0],
            vec![Spring {
                i: 0,
                j: 5,
                k: 1.0,
                rest: 1.0,
                c: 0.0,
            }],
        )
        .unwrap_err();
        assert!(e.to_string().contains("spring 0"), "{e}");
    }
}

#[cfg(test)]
mod table_tests {
    /// The simulator's lens is the FE decks' lens: 1.1 g/cm³ and 1 kPa.
    #[test]
    fn the_default_lens_comes_from_the_tissue_table() {
        let m = super::Material::default();
        assert!((m.density_g_cm3 - 1.1).abs() < 1e-12);
        assert_eq!(m.stiffness, super::Stiffness::YoungsModulusKpa(1.0));
        let fe = eyeforge_model::materials::material("lens");
        assert_eq!(m.density_g_cm3, fe.density_g_cm3());
        assert_eq!(
            m.stiffness,
            super::Stiffness::YoungsModulusKpa(fe.e_mpa * 1e3)
        );
    }

    /// The volume term's bulk modulus is 3.33 E, from the table's named mass-spring ν (0.45),
    /// not the FE lens's 0.49.
    #[test]
    fn the_volume_term_uses_the_named_mass_spring_poisson_ratio() {
        use eyeforge_model::materials::{material, MASS_SPRING_VOLUME_NU};
        assert_eq!(MASS_SPRING_VOLUME_NU, 0.45);
        assert_ne!(MASS_SPRING_VOLUME_NU, material("lens").nu);
        let k = super::Material::default().bulk_modulus_mpa();
        assert!((k / 1e-3 - 1.0 / 0.3).abs() < 1e-12, "{k}");
    }
}
