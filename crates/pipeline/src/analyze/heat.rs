//! `eyeforge analyze heat MODEL --out DIR`: steady bioheat of the whole eye
//! ([`eyeforge_analysis::heat`]) with the corneal and scleral conditions of Ng & Ooi (2006),
//! the published corneal-centre temperature and trends beside the computed ones, and the
//! same problem as a CalculiX deck (`--solver calculix` runs it).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_analysis::calculix::{read_dat_temperatures, write_heat_deck};
use eyeforge_analysis::fem::integrate;
use eyeforge_analysis::heat::{
    tissue_conductivity, Conduction, SurfaceCondition, CORNEA_TO_AIR, SCLERA_TO_BLOOD,
};
use eyeforge_core::Side;
use eyeforge_mesh::write::{write_vtu_with, VtuField};
use eyeforge_mesh::Mesh;
use eyeforge_model::Model;
use serde::{Deserialize, Serialize};

use super::{by_node, run_deck, Solver};
use crate::error::{Error, Result};
use crate::mesh::{mesh_model, read_model, MeshSpec};
use crate::output::{OutputDir, OutputRules};

/// The corneal-centre temperature of Ng & Ooi's 3D model, °C ("Ocular surface temperature: a
/// 3D FEM prediction using bioheat equation", Comput Biol Med 37:829, 2007): the comparison
/// for an axisymmetric model with their parameters (shared/reference/eye-anatomy.md).
pub const NG_OOI_2007_CORNEAL_CENTRE_C: f64 = 34.48;

/// The corneal-centre temperature of Ng & Ooi's planar 2D model, °C ("FEM simulation of the
/// eye structure with bioheat analysis", Comput Methods Programs Biomed 82:268, 2006), whose
/// sensitivities are the published trends.
pub const NG_OOI_2006_PLANAR_CORNEAL_CENTRE_C: f64 = 33.64;

/// The four sensitivities of the corneal-centre temperature to Ng & Ooi 2006's parameters,
/// each by a second solve: `(what, the changed spec, per, published)`.
fn trend_cases(spec: &HeatSpec) -> Vec<(&'static str, HeatSpec, f64, f64)> {
    let mut amb = spec.clone();
    amb.cornea.sink_c += 1.0;
    let mut blood = spec.clone();
    blood.sclera.sink_c += 1.0;
    let mut evap = spec.clone();
    evap.cornea.outward_flux += 10.0;
    let mut film = spec.clone();
    film.cornea.h = 100.0;
    vec![
        ("ambient temperature, K/K", amb, 1.0, 0.23),
        ("blood temperature, K/K", blood, 1.0, 0.77),
        ("tear evaporation, K per W/m²", evap, 10.0, -0.014),
        (
            "ambient film coefficient to 100 W/(m²·K), K",
            film,
            1.0,
            -5.0,
        ),
    ]
}

fn trends(
    mesh: &Mesh,
    spec: &HeatSpec,
    planar: bool,
    base: f64,
    centre: &dyn Fn(&[f64]) -> f64,
) -> Result<Vec<Trend>> {
    trend_cases(spec)
        .into_iter()
        .map(|(change, s, per, published)| {
            let (_, t, _) = solve_with(mesh, &s, planar)?;
            let computed = (centre(&t) - base) / per;
            Ok(Trend {
                change: change.into(),
                computed,
                published,
                relative_difference: (computed - published) / published.abs(),
            })
        })
        .collect()
}

/// Options of `eyeforge analyze heat`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatSpec {
    /// Element size of the quadratic 2D mesh, mm.
    pub size: f64,
    /// The anterior cornea's condition (air, radiation, tear evaporation).
    pub cornea: SurfaceCondition,
    /// The outer sclera's condition (blood).
    pub sclera: SurfaceCondition,
    /// Who solves.
    pub solver: Solver,
    /// The ccx executable (default: `EYEFORGE_CCX`, else `ccx` on `PATH`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ccx: Option<PathBuf>,
    /// CalculiX is stopped after this many seconds.
    pub ccx_timeout_s: f64,
}

impl Default for HeatSpec {
    fn default() -> Self {
        Self {
            size: 0.5,
            cornea: CORNEA_TO_AIR,
            sclera: SCLERA_TO_BLOOD,
            solver: Solver::Eyeforge,
            ccx: None,
            ccx_timeout_s: 600.0,
        }
    }
}

impl HeatSpec {
    /// Checks the options (no I/O).
    ///
    /// # Errors
    /// [`Error::Usage`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let usage = |m: String| Err(Error::Usage(m));
        if !(self.size.is_finite() && self.size >= 0.05 && self.size <= 5.0) {
            return usage(format!(
                "--size: {} must be between 0.05 and 5 mm",
                self.size
            ));
        }
        for (who, c) in [("ambient", &self.cornea), ("blood", &self.sclera)] {
            if !(c.h.is_finite() && (0.0..=1e4).contains(&c.h)) {
                return usage(format!(
                    "--h-{who}: {} must be between 0 and 10000 W/(m²·K)",
                    c.h
                ));
            }
            if !(c.sink_c.is_finite() && (-50.0..=100.0).contains(&c.sink_c)) {
                return usage(format!(
                    "--{who}: {} must be between −50 and 100 °C",
                    c.sink_c
                ));
            }
        }
        let c = &self.cornea;
        if !(c.emissivity.is_finite() && (0.0..=1.0).contains(&c.emissivity)) {
            return usage(format!(
                "--emissivity: {} must be between 0 and 1",
                c.emissivity
            ));
        }
        if !(c.outward_flux.is_finite() && c.outward_flux.abs() <= 1e4) {
            return usage(format!(
                "--evaporation: {} must be between −10000 and 10000 W/m²",
                c.outward_flux
            ));
        }
        if self.sclera.h == 0.0 && c.h == 0.0 && c.emissivity == 0.0 {
            return usage(
                "--h-ambient, --h-blood, --emissivity: with no film and no radiation the eye exchanges no heat and has no steady temperature".into(),
            );
        }
        if !(self.ccx_timeout_s.is_finite() && self.ccx_timeout_s > 0.0) {
            return usage(format!(
                "--ccx-timeout: {} must be finite and > 0 s",
                self.ccx_timeout_s
            ));
        }
        Ok(())
    }

    fn conditions(&self) -> [(&'static str, SurfaceCondition); 2] {
        [
            ("anterior_cornea", self.cornea),
            ("outer_sclera", self.sclera),
        ]
    }
}

/// A sensitivity of the corneal-centre temperature beside its published value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    /// What changes.
    pub change: String,
    /// Computed, K per unit of the change (or K for a step).
    pub computed: f64,
    /// Ng & Ooi 2006's.
    pub published: f64,
    /// `(computed − published) / |published|`.
    pub relative_difference: f64,
}

/// The section solved as a planar body beside Ng & Ooi 2006's planar model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanarCheck {
    /// Corneal-centre temperature, °C.
    pub corneal_centre_c: f64,
    /// Ng & Ooi 2006's, °C.
    pub published_corneal_centre_c: f64,
    /// The trends of the planar solve beside theirs.
    pub trends: Vec<Trend>,
}

/// CalculiX on the same deck.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatCalculix {
    /// The executable run.
    pub ccx: String,
    /// CalculiX's corneal-centre temperature, °C.
    pub corneal_centre_c: f64,
    /// Largest nodal difference from eyeforge's field, K.
    pub max_difference_k: f64,
    /// Seconds CalculiX ran.
    pub seconds: f64,
}

/// The `results.json` document of `eyeforge analyze heat`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeatResults {
    /// `heat`.
    pub analysis: String,
    /// The model file.
    pub model: String,
    /// Units.
    pub units: String,
    /// The options.
    pub spec: HeatSpec,
    /// How the problem is posed.
    pub problem: String,
    /// Conductivity per tissue, W/(m·K).
    pub conductivity: BTreeMap<String, f64>,
    /// Temperature at the corneal apex, °C.
    pub corneal_centre_c: f64,
    /// Ng & Ooi 2007's, °C.
    pub published_corneal_centre_c: f64,
    /// Area-weighted mean over the anterior cornea, °C.
    pub anterior_cornea_mean_c: f64,
    /// Temperature at the posterior pole, °C.
    pub posterior_pole_c: f64,
    /// Volume-weighted mean temperature per tissue, °C.
    pub tissue_mean_c: BTreeMap<String, f64>,
    /// Heat leaving through the anterior cornea and the outer sclera, W (positive out).
    pub heat_out_w: BTreeMap<String, f64>,
    /// Sensitivities, each by a second solve.
    pub trends: Vec<Trend>,
    /// The same section solved as a planar 2D body, Ng & Ooi 2006's own setting: the check
    /// that the trends' published values belong to that model, not to this one.
    pub planar_section: PlanarCheck,
    /// Newton steps of the radiation term.
    pub newton_iterations: usize,
    /// Elements of the mesh.
    pub elements: usize,
    /// Nodes.
    pub nodes: usize,
    /// CalculiX on the same deck (`--solver calculix`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calculix: Option<HeatCalculix>,
    /// Seconds of the mesh.
    pub seconds_mesh: f64,
    /// Seconds of the solve (the trends' solves not included).
    pub seconds_solve: f64,
    /// Notes.
    pub warnings: Vec<String>,
}

/// The problem's statement in results.json.
pub const PROBLEM: &str = "steady conduction in every tissue (Ng & Ooi 2006), axisymmetric, quadratic triangles; anterior cornea: film to the ambient air, radiation and tear evaporation; outer sclera: film to the blood; the axis insulated by symmetry";

/// A finished heat analysis (no files).
#[derive(Clone, Debug)]
pub struct HeatRun {
    /// The quadratic 2D mesh.
    pub mesh: Mesh,
    /// Temperature per node, °C.
    pub t_c: Vec<f64>,
    /// The results document.
    pub results: HeatResults,
}

fn solve_with(mesh: &Mesh, spec: &HeatSpec, planar: bool) -> Result<(Conduction, Vec<f64>, usize)> {
    let conditions = spec.conditions();
    let mut p = Conduction::new(mesh, tissue_conductivity, |_| 0.0, &conditions)?;
    if planar {
        p = p.planar();
    }
    let t = p.solve()?;
    Ok((p, t.t_c, t.iterations))
}

fn node_of(mesh: &Mesh, set: &str) -> Option<usize> {
    mesh.boundary(set)
        .and_then(|b| b.nodes.first())
        .map(|&n| n as usize)
}

/// Meshes `model` and solves, with the trends.
///
/// # Errors
/// [`Error::Mesh`] or [`Error::Analysis`] naming `model_path` for a model that cannot be meshed
/// or analysed.
pub fn heat_model(model: &Model, model_path: &Path, spec: &HeatSpec) -> Result<HeatRun> {
    spec.validate()?;
    let at = model_path.display().to_string();
    let named = |e: Error| e.within(&at);
    let ms = MeshSpec {
        size: spec.size,
        order: 2,
        dim: 2,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mesh = mesh_model(model, &ms)
        .map_err(|e| Error::mesh(&at, e))?
        .mesh;
    let seconds_mesh = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (problem, t_c, iterations) = solve_with(&mesh, spec, false).map_err(named)?;
    let seconds_solve = t1.elapsed().as_secs_f64();
    let Some(apex) = node_of(&mesh, "corneal_apex") else {
        return Err(Error::Usage(format!(
            "{}: the model has no anterior cornea on the axis",
            model_path.display()
        )));
    };
    let centre = |t: &[f64]| t[apex];
    let pole = node_of(&mesh, "posterior_pole").map_or(f64::NAN, |n| t_c[n]);
    let mut warnings = Vec::new();
    for b in &mesh.boundaries {
        if b.other == Side::Outside && b.name != "anterior_cornea" && b.name != "outer_sclera" {
            warnings.push(format!(
                "`{}` touches the outside and is insulated (only the cornea and the sclera exchange heat)",
                b.owner
            ));
        }
    }
    let mut sums: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for blk in &mesh.blocks {
        for e in 0..blk.len() {
            let el = blk.element(e);
            let x: [[f64; 2]; 6] = std::array::from_fn(|k| {
                let p = mesh.nodes[el[k] as usize];
                [p[0], p[1]]
            });
            let s = sums
                .entry(mesh.tissues[blk.tissue[e] as usize].to_string())
                .or_default();
            let _ = integrate(&x, |p, w| {
                s.0 += w;
                s.1 += w * (0..6).map(|k| p.n[k] * t_c[el[k] as usize]).sum::<f64>();
            });
        }
    }
    let tissue_mean_c = sums.into_iter().map(|(k, (v, s))| (k, s / v)).collect();
    let out = problem.outflow(&t_c);
    let heat_out_w = [
        ("anterior_cornea".to_string(), out[0]),
        ("outer_sclera".to_string(), out[1]),
    ]
    .into_iter()
    .collect();
    let base = centre(&t_c);
    let axisymmetric_trends = trends(&mesh, spec, false, base, &centre).map_err(named)?;
    let (_, t_planar, _) = solve_with(&mesh, spec, true).map_err(named)?;
    let planar_base = centre(&t_planar);
    let planar_section = PlanarCheck {
        corneal_centre_c: planar_base,
        published_corneal_centre_c: NG_OOI_2006_PLANAR_CORNEAL_CENTRE_C,
        trends: trends(&mesh, spec, true, planar_base, &centre).map_err(named)?,
    };
    let conductivity = mesh
        .tissues
        .iter()
        .map(|t| (t.to_string(), tissue_conductivity(t)))
        .collect();
    let results = HeatResults {
        analysis: "heat".into(),
        model: model_path.display().to_string(),
        units:
            "°C; conductivity W/(m·K), film W/(m²·K), flux W/m², heat W (lengths mm in the mesh)"
                .into(),
        spec: spec.clone(),
        problem: PROBLEM.into(),
        conductivity,
        corneal_centre_c: base,
        published_corneal_centre_c: NG_OOI_2007_CORNEAL_CENTRE_C,
        anterior_cornea_mean_c: problem.surface_mean(0, &t_c),
        posterior_pole_c: pole,
        tissue_mean_c,
        heat_out_w,
        trends: axisymmetric_trends,
        planar_section,
        newton_iterations: iterations,
        elements: mesh.num_elements(),
        nodes: mesh.nodes.len(),
        calculix: None,
        seconds_mesh,
        seconds_solve,
        warnings,
    };
    Ok(HeatRun { mesh, t_c, results })
}

/// A finished `eyeforge analyze heat`.
#[derive(Clone, Debug)]
pub struct HeatOutput {
    /// The directory written.
    pub dir: PathBuf,
    /// Files, relative to it.
    pub files: Vec<String>,
    /// The results.
    pub results: HeatResults,
}

/// `eyeforge analyze heat MODEL --out DIR`: writes `results.json`, `temperature.vtu`,
/// `analysis.inp` and `temperature.png` (and `calculix/` with [`Solver::Calculix`]) into
/// `DIR`, whole or not at all.
///
/// # Errors
/// Bad options or model ([`Error::Usage`]), CalculiX missing or failing, I/O.
pub fn run_heat_file(
    model_path: &Path,
    out_dir: &Path,
    spec: &HeatSpec,
    rules: &OutputRules,
) -> Result<HeatOutput> {
    spec.validate()?;
    let ccx = spec.solver.ccx(spec.ccx.as_deref())?;
    let rules = rules.clone().input(model_path);
    let model = read_model(model_path)?;
    let mut run = heat_model(&model, model_path, spec)?;
    let out = OutputDir::create(out_dir, &rules)?;
    let mut files = Vec::new();
    let mut deck = Vec::new();
    write_heat_deck(
        &run.mesh,
        tissue_conductivity,
        &spec.conditions(),
        &mut deck,
    )
    .map_err(|e| Error::io(out.target().join("analysis.inp"), e))?;
    out.write("analysis.inp", &deck)?;
    files.push("analysis.inp".to_string());
    if let Some(ccx) = &ccx {
        let (dat, dat_path, seconds) = run_deck(&out, "calculix", &deck, ccx, spec.ccx_timeout_s)?;
        let blocks = read_dat_temperatures(&dat)
            .map_err(|e| Error::Usage(format!("{}: {e}", dat_path.display())))?;
        let t = by_node(&dat_path, blocks, 1, run.mesh.nodes.len())?.remove(0);
        let apex = node_of(&run.mesh, "corneal_apex").unwrap_or(0);
        let max_difference_k = t
            .iter()
            .zip(&run.t_c)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        run.results.calculix = Some(HeatCalculix {
            ccx: ccx.display().to_string(),
            corneal_centre_c: t[apex],
            max_difference_k,
            seconds,
        });
        files.push("calculix/".to_string());
    }
    out.write_with("temperature.vtu", |w| {
        write_vtu_with(
            &run.mesh,
            &[VtuField {
                name: "temperature_C",
                components: 1,
                values: &run.t_c,
            }],
            &[],
            w,
        )
    })?;
    files.push("temperature.vtu".to_string());
    let fig = crate::figures::section_map(&run.mesh, &run.t_c, "temperature (°C)", None);
    let png = fig.png().map_err(|e| {
        Error::io(
            out.target().join("temperature.png"),
            std::io::Error::other(e.to_string()),
        )
    })?;
    out.write("temperature.png", &png)?;
    files.push("temperature.png".to_string());
    out.write_json("results.json", &run.results)?;
    files.push("results.json".to_string());
    let dir = out.commit()?;
    Ok(HeatOutput {
        dir,
        files,
        results: run.results,
    })
}
