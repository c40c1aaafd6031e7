//! Loads and constraints, and the scenario file that declares them.
//!
//! A load acts on a **region** of the surface, chosen by exactly one selector:
//!
//! | selector | vertices |
//! | --- | --- |
//! | `vertices = [i, …]` | those ids (0-based) |
//! | `equator_band_mm = b` | distance from the `z` axis `r ≥ r_max − b` (the lens equator ring, where the zonules hold it) |
//! | `anterior_cap_mm = d` / `posterior_cap_mm = d` | `z ≤ z_min + d` / `z ≥ z_max − d` |
//! | `anterior_pole = true` / `posterior_pole = true` | the one vertex of smallest / largest `z` |
//! | `nearest = [x, y, z]` | the one vertex nearest the point, mm |
//! | `sphere = { center = [x, y, z], radius_mm = r }` | within the ball |
//!
//! Kinds (`kind = …`), each with an optional linear ramp `s(t) = clamp((t − start_ms) /
//! ramp_ms, 0, 1)` (`ramp_ms = 0`: a step at `start_ms`):
//!
//! * `fix`: the region's vertices stay at their rest positions;
//! * `pull`: a total force `force_n = [fx, fy, fz]` N, shared equally by the region's vertices,
//!   times `s(t)` (the paper's pull);
//! * `pressure`: `pressure_kpa` on the triangles with all three vertices in the region, along
//!   the inward normal (positive presses in, the paper's press); a follower load (it turns with
//!   the surface), `s(t)` times;
//! * `drag`: prescribed displacement `s(t) × displacement_mm` of every region vertex from its
//!   rest position (a surgical tool dragging the tissue);
//! * `gravity`: body force `m_i s(t) × acceleration_m_s2` (default `[0, 0, 9.81]`, along `+z`).
//!
//! A scenario file (TOML, unknown keys are errors, errors name the line):
//!
//! ```toml
//! [surface]                 # optional: which surface and how coarse
//! tissue = "lens"
//! target_vertices = 420
//! [material]                # optional, see Material
//! density_g_cm3 = 1.1
//! stiffness = { youngs_modulus_kpa = 1.0 }
//! [run]                     # optional
//! integrator = "implicit"   # symplectic | verlet | implicit | static
//! dt_ms = 1.0
//! duration_ms = 200.0
//! frames = 20
//! [[load]]
//! kind = "fix"
//! region = { equator_band_mm = 0.15 }
//! [[load]]
//! kind = "pull"
//! region = { anterior_pole = true }
//! force_n = [0.0, 0.0, -1e-4]
//! ramp_ms = 50.0
//! ```

use serde::{Deserialize, Serialize};

use crate::system::{SpringSystem, V3};
use crate::SimError;

/// A region selector (exactly one field set).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Explicit vertex ids.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vertices: Option<Vec<i64>>,
    /// Vertices with `r ≥ r_max − band`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equator_band_mm: Option<f64>,
    /// Vertices with `z ≤ z_min + d`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anterior_cap_mm: Option<f64>,
    /// Vertices with `z ≥ z_max − d`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub posterior_cap_mm: Option<f64>,
    /// The vertex of smallest `z`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub anterior_pole: Option<bool>,
    /// The vertex of largest `z`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub posterior_pole: Option<bool>,
    /// The vertex nearest this point.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nearest: Option<[f64; 3]>,
    /// Vertices within a ball.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sphere: Option<Ball>,
}

/// A ball `{ center = [x, y, z], radius_mm = r }`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ball {
    /// Centre, mm.
    pub center: [f64; 3],
    /// Radius, mm.
    pub radius_mm: f64,
}

/// A linear ramp `s(t) = clamp((t − start) / ramp, 0, 1)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ramp {
    /// Start, ms.
    pub start_ms: f64,
    /// Duration of the rise, ms (0: a step).
    pub ramp_ms: f64,
}

impl Ramp {
    /// The load factor at `t` ms.
    pub fn at(&self, t: f64) -> f64 {
        if t < self.start_ms {
            0.0
        } else if self.ramp_ms > 0.0 {
            ((t - self.start_ms) / self.ramp_ms).min(1.0)
        } else {
            1.0
        }
    }
}

/// One load as written in a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadSpec {
    /// Fixed vertices.
    Fix {
        /// Where.
        region: Region,
    },
    /// A total force shared by the region's vertices.
    Pull {
        /// Where.
        region: Region,
        /// Total force, N.
        force_n: [f64; 3],
        /// Ramp start, ms.
        #[serde(default)]
        start_ms: f64,
        /// Ramp duration, ms.
        #[serde(default)]
        ramp_ms: f64,
    },
    /// Pressure on the region's triangles, along the inward normal.
    Pressure {
        /// Where.
        region: Region,
        /// Pressure, kPa (positive presses in).
        pressure_kpa: f64,
        /// Ramp start, ms.
        #[serde(default)]
        start_ms: f64,
        /// Ramp duration, ms.
        #[serde(default)]
        ramp_ms: f64,
    },
    /// Prescribed displacement.
    Drag {
        /// Where.
        region: Region,
        /// Displacement at full ramp, mm.
        displacement_mm: [f64; 3],
        /// Ramp start, ms.
        #[serde(default)]
        start_ms: f64,
        /// Ramp duration, ms.
        #[serde(default)]
        ramp_ms: f64,
    },
    /// Gravity.
    Gravity {
        /// Acceleration, m/s².
        #[serde(default = "default_gravity")]
        acceleration_m_s2: [f64; 3],
        /// Ramp start, ms.
        #[serde(default)]
        start_ms: f64,
        /// Ramp duration, ms.
        #[serde(default)]
        ramp_ms: f64,
    },
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, 9.81]
}

/// The integrators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Semi-implicit (symplectic) Euler.
    Symplectic,
    /// Velocity Verlet.
    Verlet,
    /// Linearised backward Euler (Baraff & Witkin 1998).
    Implicit,
    /// Static equilibrium (Newton).
    Static,
}

impl IntegratorKind {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Symplectic => "symplectic",
            Self::Verlet => "verlet",
            Self::Implicit => "implicit",
            Self::Static => "static",
        }
    }
    /// Whether the integrator is explicit (has a stability limit).
    pub fn is_explicit(self) -> bool {
        matches!(self, Self::Symplectic | Self::Verlet)
    }
}

impl std::str::FromStr for IntegratorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "symplectic" => Self::Symplectic,
            "verlet" => Self::Verlet,
            "implicit" => Self::Implicit,
            "static" => Self::Static,
            _ => {
                return Err(format!(
                    "unknown integrator {s:?} (symplectic, verlet, implicit, static)"
                ))
            }
        })
    }
}

/// `[surface]` of a scenario.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSection {
    /// Tissue of a model.json.
    pub tissue: Option<String>,
    /// Target vertex count of the simplification.
    pub target_vertices: Option<usize>,
    /// Longest edge when revolving the model's surfaces, mm.
    pub max_edge_mm: Option<f64>,
}

/// `[run]` of a scenario.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// The integrator.
    pub integrator: Option<IntegratorKind>,
    /// Time step, ms.
    pub dt_ms: Option<f64>,
    /// Simulated time, ms.
    pub duration_ms: Option<f64>,
    /// Output frames (besides the initial one).
    pub frames: Option<usize>,
    /// Sub-step explicit integrators beyond their stable step instead of refusing.
    pub substep: Option<bool>,
}

/// A scenario file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[surface]`.
    #[serde(default)]
    pub surface: SurfaceSection,
    /// `[material]`.
    pub material: Option<crate::Material>,
    /// `[run]`.
    #[serde(default)]
    pub run: RunSection,
    /// `[[load]]`.
    #[serde(default, rename = "load")]
    pub loads: Vec<LoadSpec>,
}

fn toml_err(file: &str, text: &str, e: &toml::de::Error) -> SimError {
    let line = e
        .span()
        .map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count());
    SimError::Parse {
        file: file.into(),
        line,
        message: eyeforge_core::text::one_line(e.message()),
    }
}

impl Scenario {
    /// Parses a scenario; `file` names it in errors.
    ///
    /// # Errors
    /// [`SimError::Parse`] with the line for syntax errors, unknown keys and wrong types.
    pub fn from_toml(file: &str, text: &str) -> Result<Self, SimError> {
        toml::from_str(text).map_err(|e| toml_err(file, text, &e))
    }
}

/// Parses one load given inline as a TOML table, e.g.
/// `{kind = "pull", region = {anterior_pole = true}, force_n = [0, 0, -1e-4]}` (the `--load`
/// flag).
///
/// # Errors
/// [`SimError::Parse`] labelled `--load`.
pub fn parse_inline_load(text: &str) -> Result<LoadSpec, SimError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct One {
        load: LoadSpec,
    }
    let doc = format!("load = {text}");
    toml::from_str::<One>(&doc)
        .map(|o| o.load)
        .map_err(|e| SimError::Parse {
            file: format!("--load {text:?}"),
            line: None,
            message: eyeforge_core::text::one_line(e.message()),
        })
}

/// A pull load, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Pull {
    /// Vertices.
    pub vertices: Vec<u32>,
    /// Force on each, N (at full ramp).
    pub force: V3,
    /// Ramp.
    pub ramp: Ramp,
}

/// The default loads of `eyeforge simulate` when neither a scenario nor `--load` gives any:
/// the lens equator held (where the zonules attach, a 0.15 mm band), the anterior surface
/// pressed (0.01 kPa on the 1 mm anterior cap) and the posterior pole pulled back (10 µN along
/// +z), both ramped over 20 ms: the paper's press and pull.
pub fn default_loads() -> Vec<LoadSpec> {
    vec![
        LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(0.15),
                ..Region::default()
            },
        },
        LoadSpec::Pressure {
            region: Region {
                anterior_cap_mm: Some(1.0),
                ..Region::default()
            },
            pressure_kpa: 0.01,
            start_ms: 0.0,
            ramp_ms: 20.0,
        },
        LoadSpec::Pull {
            region: Region {
                posterior_pole: Some(true),
                ..Region::default()
            },
            force_n: [0.0, 0.0, 1e-5],
            start_ms: 0.0,
            ramp_ms: 20.0,
        },
    ]
}

/// A pressure load, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Pressure {
    /// Loaded triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Pressure, MPa.
    pub pressure: f64,
    /// Ramp.
    pub ramp: Ramp,
}

/// A prescribed-displacement load, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Drag {
    /// Vertices.
    pub vertices: Vec<u32>,
    /// Displacement at full ramp, mm.
    pub displacement: V3,
    /// Ramp.
    pub ramp: Ramp,
}

/// Loads resolved against a surface (vertex ids checked).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loads {
    /// Fixed vertices, sorted.
    pub fixed: Vec<u32>,
    /// Prescribed displacements.
    pub drags: Vec<Drag>,
    /// Point / region forces.
    pub pulls: Vec<Pull>,
    /// Pressures.
    pub pressures: Vec<Pressure>,
    /// Gravity, mm/ms², with its ramp.
    pub gravity: Vec<(V3, Ramp)>,
}

fn finite3(key: &str, v: [f64; 3]) -> Result<V3, SimError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(V3::new(v[0], v[1], v[2]))
    } else {
        Err(SimError::invalid(key, "values must be finite"))
    }
}

fn ramp(key: &str, start_ms: f64, ramp_ms: f64) -> Result<Ramp, SimError> {
    if !(start_ms.is_finite() && start_ms >= 0.0) {
        return Err(SimError::invalid(
            format!("{key}.start_ms"),
            format!("{start_ms} must be finite and >= 0"),
        ));
    }
    if !(ramp_ms.is_finite() && ramp_ms >= 0.0) {
        return Err(SimError::invalid(
            format!("{key}.ramp_ms"),
            format!("{ramp_ms} must be finite and >= 0"),
        ));
    }
    Ok(Ramp { start_ms, ramp_ms })
}

impl Region {
    /// The vertices selected on rest positions `x` (sorted, unique, non-empty).
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming `key` when no or several selectors are set, an id is out of
    /// range, a size is negative or not finite, or the region is empty.
    pub fn select(&self, key: &str, x: &[V3]) -> Result<Vec<u32>, SimError> {
        let set = [
            self.vertices.is_some(),
            self.equator_band_mm.is_some(),
            self.anterior_cap_mm.is_some(),
            self.posterior_cap_mm.is_some(),
            self.anterior_pole == Some(true),
            self.posterior_pole == Some(true),
            self.nearest.is_some(),
            self.sphere.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if set != 1 {
            return Err(SimError::invalid(
                format!("{key}.region"),
                format!("set exactly one selector (vertices, equator_band_mm, anterior_cap_mm, posterior_cap_mm, anterior_pole, posterior_pole, nearest, sphere); {set} given"),
            ));
        }
        let n = x.len();
        let size = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(SimError::invalid(
                    format!("{key}.region.{name}"),
                    format!("{v} must be finite and >= 0"),
                ))
            }
        };
        let argmin = |f: &dyn Fn(&V3) -> f64| -> Vec<u32> {
            (0..n)
                .min_by(|&a, &b| f(&x[a]).total_cmp(&f(&x[b])))
                .map(|i| vec![i as u32])
                .unwrap_or_default()
        };
        let filter = |f: &dyn Fn(&V3) -> bool| -> Vec<u32> {
            (0..n).filter(|&i| f(&x[i])).map(|i| i as u32).collect()
        };
        let zmin = x.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let zmax = x.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
        let mut out = if let Some(ids) = &self.vertices {
            let mut v = Vec::with_capacity(ids.len());
            for &i in ids {
                if i < 0 || i as usize >= n {
                    return Err(SimError::invalid(
                        format!("{key}.region.vertices"),
                        format!("vertex id {i} out of range (0..{n})"),
                    ));
                }
                v.push(i as u32);
            }
            v
        } else if let Some(b) = self.equator_band_mm {
            let b = size("equator_band_mm", b)?;
            let r = |p: &V3| p.x.hypot(p.y);
            let rmax = x.iter().map(r).fold(0.0, f64::max);
            filter(&|p| r(p) >= rmax - b)
        } else if let Some(d) = self.anterior_cap_mm {
            let d = size("anterior_cap_mm", d)?;
            filter(&|p| p.z <= zmin + d)
        } else if let Some(d) = self.posterior_cap_mm {
            let d = size("posterior_cap_mm", d)?;
            filter(&|p| p.z >= zmax - d)
        } else if self.anterior_pole == Some(true) {
            argmin(&|p| p.z)
        } else if self.posterior_pole == Some(true) {
            argmin(&|p| -p.z)
        } else if let Some(q) = self.nearest {
            let q = finite3(&format!("{key}.region.nearest"), q)?;
            argmin(&|p| (p - q).norm_squared())
        } else if let Some(b) = self.sphere {
            let c = finite3(&format!("{key}.region.sphere.center"), b.center)?;
            let r = size("sphere.radius_mm", b.radius_mm)?;
            filter(&|p| (p - c).norm() <= r)
        } else {
            unreachable!("one selector is set")
        };
        out.sort_unstable();
        out.dedup();
        if out.is_empty() {
            return Err(SimError::invalid(
                format!("{key}.region"),
                "selects no vertex",
            ));
        }
        Ok(out)
    }
}

impl Loads {
    /// Resolves load specs against a system (`key` prefix `load[i]` in errors).
    ///
    /// # Errors
    /// [`SimError::Invalid`] for bad regions or values, a vertex both fixed and dragged (or
    /// dragged twice), a pressure region without triangles.
    pub fn resolve(specs: &[LoadSpec], sys: &SpringSystem) -> Result<Self, SimError> {
        let x = &sys.rest;
        let mut l = Loads::default();
        for (k, s) in specs.iter().enumerate() {
            let key = format!("load[{k}]");
            match s {
                LoadSpec::Fix { region } => l.fixed.extend(region.select(&key, x)?),
                LoadSpec::Pull {
                    region,
                    force_n,
                    start_ms,
                    ramp_ms,
                } => {
                    let v = region.select(&key, x)?;
                    let f = finite3(&format!("{key}.force_n"), *force_n)? / v.len() as f64;
                    l.pulls.push(Pull {
                        vertices: v,
                        force: f,
                        ramp: ramp(&key, *start_ms, *ramp_ms)?,
                    });
                }
                LoadSpec::Pressure {
                    region,
                    pressure_kpa,
                    start_ms,
                    ramp_ms,
                } => {
                    let v = region.select(&key, x)?;
                    if !pressure_kpa.is_finite() {
                        return Err(SimError::invalid(
                            format!("{key}.pressure_kpa"),
                            "must be finite",
                        ));
                    }
                    let mut inside = vec![false; x.len()];
                    for &i in &v {
                        inside[i as usize] = true;
                    }
                    let tris: Vec<[u32; 3]> = sys
                        .triangles
                        .iter()
                        .copied()
                        .filter(|t| t.iter().all(|&i| inside[i as usize]))
                        .collect();
                    if tris.is_empty() {
                        return Err(SimError::invalid(
                            format!("{key}.region"),
                            "contains no whole triangle to press on (widen it)",
                        ));
                    }
                    l.pressures.push(Pressure {
                        triangles: tris,
                        pressure: pressure_kpa * 1e-3,
                        ramp: ramp(&key, *start_ms, *ramp_ms)?,
                    });
                }
                LoadSpec::Drag {
                    region,
                    displacement_mm,
                    start_ms,
                    ramp_ms,
                } => {
                    l.drags.push(Drag {
                        vertices: region.select(&key, x)?,
                        displacement: finite3(&format!("{key}.displacement_mm"), *displacement_mm)?,
                        ramp: ramp(&key, *start_ms, *ramp_ms)?,
                    });
                }
                LoadSpec::Gravity {
                    acceleration_m_s2,
                    start_ms,
                    ramp_ms,
                } => l.gravity.push((
                    finite3(&format!("{key}.acceleration_m_s2"), *acceleration_m_s2)? * 1e-3,
                    ramp(&key, *start_ms, *ramp_ms)?,
                )),
            }
        }
        l.fixed.sort_unstable();
        l.fixed.dedup();
        let mut owner = vec![usize::MAX; x.len()];
        for &i in &l.fixed {
            owner[i as usize] = usize::MAX - 1;
        }
        for (k, d) in l.drags.iter().enumerate() {
            for &i in &d.vertices {
                if owner[i as usize] != usize::MAX {
                    return Err(SimError::invalid(
                        "load",
                        format!("vertex {i} is constrained twice (fixed and/or dragged; drag {k})"),
                    ));
                }
                owner[i as usize] = k;
            }
        }
        Ok(l)
    }

    /// Whether any vertex is fixed or dragged.
    pub fn has_constraints(&self) -> bool {
        !self.fixed.is_empty() || !self.drags.is_empty()
    }

    /// Adds the external forces at time `t` and positions `x` to `f`; returns the potential of
    /// the conservative ones relative to the rest positions.
    pub fn add_forces(&self, sys: &SpringSystem, x: &[V3], t: f64, f: &mut [V3]) -> f64 {
        let mut pot = 0.0;
        for (g, r) in &self.gravity {
            let g = g * r.at(t);
            if g == V3::zeros() {
                continue;
            }
            for i in 0..x.len() {
                let fi = g * sys.mass[i];
                f[i] += fi;
                pot -= fi.dot(&(x[i] - sys.rest[i]));
            }
        }
        for p in &self.pulls {
            let fv = p.force * p.ramp.at(t);
            for &i in &p.vertices {
                f[i as usize] += fv;
                pot -= fv.dot(&(x[i as usize] - sys.rest[i as usize]));
            }
        }
        for p in &self.pressures {
            let pr = p.pressure * p.ramp.at(t);
            if pr == 0.0 {
                continue;
            }
            for t in &p.triangles {
                let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
                // Area vector (outward normal × area); the force presses inward.
                let fv = (b - a).cross(&(c - a)) * (-pr / 6.0);
                for &i in t {
                    f[i as usize] += fv;
                }
            }
        }
        pot
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        #[test]
        fn scenario_parsing_never_panics(text in "(\\[run\\]|\\[\\[load\\]\\]|kind = \"(fix|pull|drag|pressure|gravity)\"|region = \\{ ?(vertices = \\[[0-9, -]*\\]|equator_band_mm = -?[0-9.e]+|nearest = \\[1, 2\\]) ?\\}|force_n = \\[[0-9., e-]*\\]|dt_ms = [0-9.a-z-]*|[a-z_]+ = [0-9\"]+|\n|#.*){0,12}") {
            match Scenario::from_toml("s.toml", &text) {
                Ok(sc) => {
                    // Resolving against a small system must not panic either.
                    let sys = SpringSystem::from_parts(
                        (0..5).map(|i| V3::new(i as f64, (i * i) as f64, 0.5 * i as f64)).collect(),
                        vec![1.0; 5],
                        vec![0.0; 5],
                        vec![],
                    )
                    .unwrap();
                    let _ = Loads::resolve(&sc.loads, &sys);
                }
                Err(e) => prop_assert!(e.to_string().starts_with("s.toml: "), "{e}"),
            }
        }

        #[test]
        fn inline_loads_never_panic(text in "\\PC{0,80}") {
            if let Err(e) = parse_inline_load(&text) {
                prop_assert!(e.to_string().starts_with("--load "));
            }
        }
    }

    #[test]
    fn scenario_parses_and_names_bad_lines() {
        let text = r#"
[run]
integrator = "verlet"
dt_ms = 0.5
[[load]]
kind = "fix"
region = { equator_band_mm = 0.1 }
[[load]]
kind = "pull"
region = { vertices = [3] }
force_n = [0, 0, 1e-3]
ramp_ms = 10
"#;
        let s = Scenario::from_toml("s.toml", text).unwrap();
        assert_eq!(s.run.integrator, Some(IntegratorKind::Verlet));
        assert_eq!(s.loads.len(), 2);
        let bad = "[run]\ndt_ms = 1\n[[load]]\nkind = \"pull\"\nregion = { vertices = [1] }\nforce_n = [0, 0, 1]\nforse = 3\n";
        let e = Scenario::from_toml("s.toml", bad).unwrap_err().to_string();
        assert!(e.starts_with("s.toml: line "), "{e}");
        assert!(e.contains("forse"), "{e}");
        let e = Scenario::from_toml("s.toml", "[run]\nspeed = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("s.toml: line 2: "), "{e}");
        let l = parse_inline_load("{kind = \"gravity\"}").unwrap();
        assert!(matches!(l, LoadSpec::Gravity { .. }));
        assert!(parse_inline_load("{kind = \"twist\"}").is_err());
    }

    #[test]
    fn regions_select_and_refuse() {
        let x: Vec<V3> = (0..10)
            .map(|i| V3::new((i as f64 * 0.6).cos() * i as f64, 0.0, i as f64))
            .collect();
        let r = Region {
            anterior_pole: Some(true),
            ..Region::default()
        };
        assert_eq!(r.select("l", &x).unwrap(), vec![0]);
        let r = Region {
            posterior_cap_mm: Some(1.5),
            ..Region::default()
        };
        assert_eq!(r.select("l", &x).unwrap(), vec![8, 9]);
        let r = Region {
            vertices: Some(vec![2, 10]),
            ..Region::default()
        };
        let e = r.select("load[0]", &x).unwrap_err().to_string();
        assert_eq!(
            e,
            "load[0].region.vertices: vertex id 10 out of range (0..10)"
        );
        let r = Region::default();
        assert!(r.select("l", &x).is_err());
        assert_eq!(
            Ramp {
                start_ms: 1.0,
                ramp_ms: 2.0
            }
            .at(2.0),
            0.5
        );
    }
}
