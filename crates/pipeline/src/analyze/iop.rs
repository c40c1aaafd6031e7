//! `eyeforge analyze iop MODEL --out DIR`: the intraocular-pressure inflation of a model
//! ([`eyeforge_analysis::iop`]) on its quadratic axisymmetric mesh, by eyeforge's own solver or
//! by an installed CalculiX on the deck eyeforge writes, with `results.json`, a VTU of the
//! wall's displacement and stress, the CalculiX deck and two figures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_analysis::calculix::{read_dat_displacements, write_inflation_deck_with};
pub use eyeforge_analysis::iop::Law;
use eyeforge_analysis::iop::{is_content, wall_material, Field, Inflation, Wall, MMHG_MPA};
use eyeforge_mesh::write::{write_feb_analysis, write_vtu_with, FebAnalysis, VtuField, UNITS};
use eyeforge_mesh::{CellKind, Mesh};
use eyeforge_model::Model;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::mesh::{mesh_model, read_model, MeshSpec};

use super::{by_node, relative, run_deck, Solver};
use crate::output::{OutputDir, OutputRules};

/// Options of `eyeforge analyze iop`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IopSpec {
    /// Element size of the quadratic 2D mesh, mm.
    pub size: f64,
    /// Pressures, mmHg (two or more distinct ones give Friedenwald's rigidity).
    pub pressures_mmhg: Vec<f64>,
    /// Who solves.
    pub solver: Solver,
    /// The wall's law: linear elastic, or neo-Hookean at finite strain (the pressures then
    /// one loading path, in the order given).
    #[serde(default)]
    pub law: Law,
    /// The ccx executable (default: `EYEFORGE_CCX`, else `ccx` on `PATH`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ccx: Option<PathBuf>,
    /// CalculiX is stopped after this many seconds.
    pub ccx_timeout_s: f64,
    /// Also write the problem on the revolved quadratic mesh (analysis3d.inp, analysis.feb).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deck_3d: Option<Deck3d>,
}

/// The 3D decks' mesh: the model revolved, quadratic tetrahedra or wedges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Deck3d {
    /// Element size, mm.
    pub size: f64,
    /// Elements through the thin layers.
    pub layers: usize,
    /// A uniform revolution of this many segments (a coarse check) instead of graded rings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segments: Option<usize>,
    /// Quadratic wedges (C3D15) through the layered walls, 13-node pyramids (collapsed C3D20)
    /// and tetrahedra where the rings change or meet the axis; false: quadratic tetrahedra.
    #[serde(default)]
    pub wedges: bool,
}

impl Default for Deck3d {
    fn default() -> Self {
        Self {
            size: 1.0,
            layers: 2,
            segments: None,
            wedges: false,
        }
    }
}

impl Default for IopSpec {
    fn default() -> Self {
        Self {
            size: 0.5,
            pressures_mmhg: vec![15.0, 30.0],
            solver: Solver::Eyeforge,
            law: Law::Linear,
            ccx: None,
            ccx_timeout_s: 600.0,
            deck_3d: None,
        }
    }
}

/// Highest pressure accepted, mmHg: above it the linear model means nothing (acute glaucoma
/// reaches about 70; the globe ruptures in the hundreds).
pub const MAX_PRESSURE_MMHG: f64 = 200.0;

impl IopSpec {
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
        if self.pressures_mmhg.is_empty() {
            return usage("--pressure: give at least one pressure in mmHg".into());
        }
        for &p in &self.pressures_mmhg {
            if !(p.is_finite() && p > 0.0 && p <= MAX_PRESSURE_MMHG) {
                return usage(format!(
                    "--pressure: {p} mmHg must be > 0 and at most {MAX_PRESSURE_MMHG}"
                ));
            }
        }
        if !(self.ccx_timeout_s.is_finite() && self.ccx_timeout_s > 0.0) {
            return usage(format!(
                "--ccx-timeout: {} must be finite and > 0 s",
                self.ccx_timeout_s
            ));
        }
        if let Some(d) = &self.deck_3d {
            if !(d.size.is_finite() && (0.1..=10.0).contains(&d.size)) {
                return usage(format!(
                    "--size-3d: {} must be between 0.1 and 10 mm",
                    d.size
                ));
            }
            if !(1..=10).contains(&d.layers) {
                return usage(format!(
                    "--layers-3d: {} must be between 1 and 10",
                    d.layers
                ));
            }
            if let Some(n) = d.segments {
                if !(4..=720).contains(&n) {
                    return usage(format!("--segments-3d: {n} must be between 4 and 720"));
                }
            }
        }
        Ok(())
    }
}

/// The read-outs at one pressure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PressureRow {
    /// Intraocular pressure, mmHg.
    pub pressure_mmhg: f64,
    /// Axial displacement of the corneal apex, mm (+z is posterior: forward is negative).
    pub apex_uz_mm: Option<f64>,
    /// Radial displacement of the outer equator, mm.
    pub equator_ur_mm: Option<f64>,
    /// Volume change of the cavity the wall encloses, µL (= mm³).
    pub cavity_volume_change_ul: f64,
    /// Largest von Mises stress per wall tissue (element centroids), kPa.
    pub max_von_mises_kpa: BTreeMap<String, f64>,
}

/// Per mmHg of pressure, from the first pressure (the problem is linear).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerMmHg {
    /// Forward movement of the corneal apex, µm/mmHg.
    pub apex_forward_um: Option<f64>,
    /// Equatorial expansion (radius), µm/mmHg.
    pub equator_um: Option<f64>,
    /// Cavity volume change, µL/mmHg.
    pub volume_ul: f64,
}

/// One wall material as solved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialRow {
    /// Tissue.
    pub tissue: String,
    /// Young's modulus, MPa.
    pub e_mpa: f64,
    /// Poisson's ratio.
    pub nu: f64,
    /// Where the numbers come from.
    pub source: String,
}

/// What CalculiX gave on the same deck, and how far eyeforge's solver is from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalculixComparison {
    /// The executable run.
    pub ccx: String,
    /// CalculiX's read-outs (von Mises left empty: not read back).
    pub pressures: Vec<PressureRow>,
    /// `|eyeforge − CalculiX| / |CalculiX|` of the apex displacement, at the first pressure.
    pub apex_relative_difference: Option<f64>,
    /// The same for the equatorial expansion.
    pub equator_relative_difference: Option<f64>,
    /// Largest nodal displacement difference over the largest displacement, all pressures.
    pub field_relative_difference: f64,
    /// Seconds CalculiX ran.
    pub seconds: f64,
}

/// CalculiX on the 3D deck against eyeforge's axisymmetric solution, at the first pressure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calculix3d {
    /// Elements of the 3D wall.
    pub elements: usize,
    /// CalculiX's apex displacement, mm.
    pub apex_uz_mm: Option<f64>,
    /// CalculiX's mean radial displacement of the equator ring, mm.
    pub equator_ur_mm: Option<f64>,
    /// `|eyeforge 2D − CalculiX 3D| / |CalculiX 3D|` at the apex.
    pub apex_relative_difference: Option<f64>,
    /// The same at the equator.
    pub equator_relative_difference: Option<f64>,
    /// Seconds CalculiX ran.
    pub seconds: f64,
}

/// The `results.json` document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IopResults {
    /// `iop`.
    pub analysis: String,
    /// The model file.
    pub model: String,
    /// Unit system.
    pub units: String,
    /// The options.
    pub spec: IopSpec,
    /// How the problem is posed.
    pub problem: String,
    /// Wall materials.
    pub materials: Vec<MaterialRow>,
    /// Tissues treated as the pressurised contents.
    pub contents: Vec<eyeforge_core::TissueName>,
    /// Mesh elements (all tissues), wall elements, nodes, unknowns, loaded faces.
    pub elements: usize,
    /// Elements of the wall.
    pub wall_elements: usize,
    /// Nodes of the mesh.
    pub nodes: usize,
    /// Unknowns solved for.
    pub unknowns: usize,
    /// Faces under pressure.
    pub loaded_faces: usize,
    /// Axial pressure resultant over the pressure times the limbal-free area `π R²` of the
    /// equator: zero for a closed cavity (a check of the loaded faces).
    pub relative_pressure_resultant: f64,
    /// eyeforge's read-outs per pressure.
    pub pressures: Vec<PressureRow>,
    /// Per mmHg.
    pub per_mmhg: PerMmHg,
    /// Friedenwald's coefficient of ocular rigidity `K = log₁₀(P₂/P₁) / (V₂ − V₁)`, 1/µL,
    /// from the first two distinct pressures (Friedenwald, "Contribution to the theory and
    /// practice of tonometry", Am J Ophthalmol 20:985, 1937).
    pub friedenwald_k_per_ul: Option<f64>,
    /// CalculiX on the same deck (`--solver calculix`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calculix: Option<CalculixComparison>,
    /// Elements of the 3D decks' wall (`deck_3d`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_elements_3d: Option<usize>,
    /// CalculiX on the 3D deck (`deck_3d` and `--solver calculix`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calculix_3d: Option<Calculix3d>,
    /// Seconds: meshing, eyeforge's solve.
    pub seconds_mesh: f64,
    /// Seconds of eyeforge's set-up and solve.
    pub seconds_solve: f64,
    /// Notes (left-out parts, …).
    pub warnings: Vec<String>,
}

/// A finished inflation analysis (no files).
#[derive(Clone, Debug)]
pub struct IopRun {
    /// The quadratic 2D mesh.
    pub mesh: Mesh,
    /// The problem.
    pub problem: Inflation,
    /// eyeforge's solution per pressure.
    pub fields: Vec<Field>,
    /// The results document (without CalculiX).
    pub results: IopResults,
}

fn row(problem: &Inflation, pressure_mmhg: f64, u: &[[f64; 2]], vm: Option<&[f64]>) -> PressureRow {
    let mut max_vm: BTreeMap<String, f64> = BTreeMap::new();
    if let Some(vm) = vm {
        for (el, s) in problem.elements().iter().zip(vm) {
            let e = max_vm
                .entry(problem.tissues[el.tissue].to_string())
                .or_insert(0.0);
            *e = e.max(s * 1e3);
        }
    }
    let equator = (!problem.equator.is_empty()).then(|| {
        problem
            .equator
            .iter()
            .map(|&n| u[n as usize][0])
            .sum::<f64>()
            / problem.equator.len() as f64
    });
    PressureRow {
        pressure_mmhg,
        apex_uz_mm: problem.apex.map(|a| u[a as usize][1]),
        equator_ur_mm: equator,
        cavity_volume_change_ul: problem.cavity_volume_change(u),
        max_von_mises_kpa: max_vm,
    }
}

fn friedenwald(rows: &[PressureRow]) -> Option<f64> {
    let a = rows.first()?;
    let b = rows
        .iter()
        .find(|r| (r.pressure_mmhg - a.pressure_mmhg).abs() > 1e-9)?;
    let dv = b.cavity_volume_change_ul - a.cavity_volume_change_ul;
    (dv.abs() > 0.0).then(|| (b.pressure_mmhg / a.pressure_mmhg).log10() / dv)
}

/// The problem's statement in results.json (after the law's name).
pub const PROBLEM: &str = "inflation of the eye wall (every tissue but the contents), axisymmetric, quadratic triangles; the intraocular pressure on every face of the wall the contents wet (a constant-pressure fluid cavity); u_r = 0 on the axis, u_z = 0 at the posterior pole";

fn problem_statement(law: Law) -> String {
    match law {
        Law::Linear => format!("linear elastic {PROBLEM}"),
        Law::NeoHookean => format!(
            "finite-strain compressible neo-Hookean (C10 = mu/2, D1 = 2/K of each tissue's E and nu; the pressure follows the deformed wall; the pressures one loading path in the order given) {PROBLEM}"
        ),
    }
}

/// Meshes `model` (quadratic, 2D, `spec.size`) and solves the inflation at every pressure.
///
/// # Errors
/// [`Error::Usage`] for bad options, [`Error::Mesh`] or [`Error::Analysis`] for a model that
/// cannot be meshed or analysed (naming `model_path`).
pub fn iop_model(model: &Model, model_path: &Path, spec: &IopSpec) -> Result<IopRun> {
    spec.validate()?;
    let at = model_path.display();
    let ms = MeshSpec {
        size: spec.size,
        order: 2,
        dim: 2,
        ..Default::default()
    };
    let t0 = Instant::now();
    let meshed = mesh_model(model, &ms).map_err(|e| Error::mesh(&at, e))?;
    let seconds_mesh = t0.elapsed().as_secs_f64();
    let mesh = meshed.mesh;
    let t1 = Instant::now();
    let problem = Inflation::new(&mesh, wall_material).map_err(|e| Error::analysis(&at, e))?;
    let pressures: Vec<f64> = spec.pressures_mmhg.iter().map(|p| p * MMHG_MPA).collect();
    let fields = match spec.law {
        Law::Linear => problem.solve(&pressures),
        Law::NeoHookean => problem.solve_neo_hookean(&pressures),
    }
    .map_err(|e| Error::analysis(&at, e))?;
    let seconds_solve = t1.elapsed().as_secs_f64();
    let rows: Vec<PressureRow> = spec
        .pressures_mmhg
        .iter()
        .zip(&fields)
        .map(|(&p, f)| row(&problem, p, &f.u, Some(&f.von_mises)))
        .collect();
    let first = &rows[0];
    let per_mmhg = PerMmHg {
        apex_forward_um: first.apex_uz_mm.map(|u| -u * 1e3 / first.pressure_mmhg),
        equator_um: first.equator_ur_mm.map(|u| u * 1e3 / first.pressure_mmhg),
        volume_ul: first.cavity_volume_change_ul / first.pressure_mmhg,
    };
    let r_eq = problem
        .equator
        .first()
        .map_or(1.0, |&n| problem.x[n as usize][0]);
    let p0 = pressures[0];
    let relative_pressure_resultant =
        problem.resultant_z(p0) / (p0 * std::f64::consts::PI * r_eq * r_eq);
    let mut wall: Vec<usize> = problem.elements().iter().map(|e| e.tissue).collect();
    wall.sort_unstable();
    wall.dedup();
    let materials = wall
        .iter()
        .map(|&t| {
            let name = &mesh.tissues[t];
            let m = eyeforge_model::materials::material(name);
            let e = problem.elements().iter().find(|e| e.tissue == t).unwrap();
            MaterialRow {
                tissue: name.to_string(),
                e_mpa: e.material.e_mpa,
                nu: e.material.nu,
                source: m.source.to_string(),
            }
        })
        .collect();
    let contents = mesh
        .tissues
        .iter()
        .filter(|t| is_content(t))
        .cloned()
        .collect();
    let results = IopResults {
        analysis: "iop".into(),
        model: model_path.display().to_string(),
        units: UNITS.into(),
        spec: spec.clone(),
        problem: problem_statement(spec.law),
        materials,
        contents,
        elements: mesh.num_elements(),
        wall_elements: problem.elements().len(),
        nodes: mesh.nodes.len(),
        unknowns: fields[0].unknowns,
        loaded_faces: problem.wall.loaded.len(),
        relative_pressure_resultant,
        friedenwald_k_per_ul: friedenwald(&rows),
        pressures: rows,
        per_mmhg,
        calculix: None,
        wall_elements_3d: None,
        calculix_3d: None,
        seconds_mesh,
        seconds_solve,
        warnings: problem.warnings.clone(),
    };
    Ok(IopRun {
        mesh,
        problem,
        fields,
        results,
    })
}

/// The wall of `model` revolved for the 3D decks (quadratic tetrahedra, or wedges).
fn wall_3d(model: &Model, model_path: &Path, d3: &Deck3d) -> Result<Wall> {
    let ms = MeshSpec {
        size: d3.size,
        order: 2,
        dim: 3,
        layers: d3.layers,
        segments: d3.segments,
        graded: d3.segments.is_none(),
        wedges: d3.wedges,
        ..Default::default()
    };
    let at = model_path.display();
    ms.validate()?;
    let mesh = mesh_model(model, &ms)
        .map_err(|e| Error::mesh(&at, e))?
        .mesh;
    Wall::select(
        &mesh,
        &[CellKind::Tet10, CellKind::Wedge15, CellKind::Pyr13],
        wall_material,
    )
    .map_err(|e| Error::analysis(&at, e))
}

/// A finished `eyeforge analyze iop`.
#[derive(Clone, Debug)]
pub struct IopOutput {
    /// The directory written.
    pub dir: PathBuf,
    /// Files, relative to it.
    pub files: Vec<String>,
    /// The results.
    pub results: IopResults,
}

/// `eyeforge analyze iop MODEL --out DIR`: solves, and with [`Solver::Calculix`] also runs
/// CalculiX on the deck; writes `results.json`, `displacement.vtu` (the wall, the last
/// pressure), `analysis.inp`, `displacement.png` and `cornea_profile.png` into `DIR` (whole
/// or not at all).
///
/// # Errors
/// Bad options or model ([`Error::Usage`]), CalculiX missing or failing, I/O.
pub fn run_iop_file(
    model_path: &Path,
    out_dir: &Path,
    spec: &IopSpec,
    rules: &OutputRules,
) -> Result<IopOutput> {
    spec.validate()?;
    let ccx = spec.solver.ccx(spec.ccx.as_deref())?;
    let rules = rules.clone().input(model_path);
    let model = read_model(model_path)?;
    let mut run = iop_model(&model, model_path, spec)?;
    let out = OutputDir::create(out_dir, &rules)?;
    let mut files = Vec::new();
    let mut deck = Vec::new();
    write_inflation_deck_with(&run.problem.wall, &spec.pressures_mmhg, spec.law, &mut deck)
        .map_err(|e| Error::io(out.target().join("analysis.inp"), e))?;
    out.write("analysis.inp", &deck)?;
    files.push("analysis.inp".to_string());
    if let Some(ccx) = &ccx {
        let (dat, dat_path, seconds) = run_deck(&out, "calculix", &deck, ccx, spec.ccx_timeout_s)?;
        let blocks = read_dat_displacements(&dat)
            .map_err(|e| Error::Usage(format!("{}: {e}", dat_path.display())))?;
        let blocks = blocks
            .into_iter()
            .map(|b| b.into_iter().map(|(id, u)| (id, [u[0], u[1]])).collect())
            .collect();
        let us = by_node(
            &dat_path,
            blocks,
            spec.pressures_mmhg.len(),
            run.mesh.nodes.len(),
        )?;
        let rows: Vec<PressureRow> = spec
            .pressures_mmhg
            .iter()
            .zip(&us)
            .map(|(&p, u)| row(&run.problem, p, u, None))
            .collect();
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for (f, u) in run.fields.iter().zip(&us) {
            for el in run.problem.elements() {
                for &n in &el.nodes {
                    let (a, b) = (f.u[n as usize], u[n as usize]);
                    scale = scale.max(b[0].hypot(b[1]));
                    worst = worst.max((a[0] - b[0]).hypot(a[1] - b[1]));
                }
            }
        }
        let own = &run.results.pressures[0];
        run.results.calculix = Some(CalculixComparison {
            ccx: ccx.display().to_string(),
            apex_relative_difference: relative(own.apex_uz_mm, rows[0].apex_uz_mm),
            equator_relative_difference: relative(own.equator_ur_mm, rows[0].equator_ur_mm),
            field_relative_difference: if scale > 0.0 { worst / scale } else { 0.0 },
            pressures: rows,
            seconds,
        });
        files.push("calculix/".to_string());
    }
    if let Some(d3) = &spec.deck_3d {
        let wall3 = wall_3d(&model, model_path, d3)?;
        run.results.wall_elements_3d = Some(wall3.elements.len());
        let mut deck = Vec::new();
        write_inflation_deck_with(&wall3, &spec.pressures_mmhg, spec.law, &mut deck)
            .map_err(|e| Error::io(out.target().join("analysis3d.inp"), e))?;
        out.write("analysis3d.inp", &deck)?;
        files.push("analysis3d.inp".to_string());
        let (sub, _) = wall3.submesh();
        let feb = FebAnalysis {
            title: format!(
                "eyeforge analyze iop: the wall under {} mmHg",
                spec.pressures_mmhg[0]
            ),
            materials: sub
                .tissues
                .iter()
                .map(|t| wall_material(t).map_or((1.0, 0.3), |m| (m.e_mpa, m.nu)))
                .collect(),
            neo_hookean: spec.law == Law::NeoHookean,
            fixed: wall3
                .supports()
                .iter()
                .map(|s| {
                    let mut d = [false; 3];
                    for k in s.dofs.0..=s.dofs.1 {
                        d[k - 1] = true;
                    }
                    (format!("fix_{}", s.name.to_lowercase()), d)
                })
                .collect(),
            pressure_surface: "wetted".into(),
            pressure_mpa: spec.pressures_mmhg[0] * MMHG_MPA,
            log_node_sets: vec!["corneal_apex".into(), "equator".into()],
        };
        out.write_with("analysis.feb", |w| write_feb_analysis(&sub, &feb, w))?;
        files.push("analysis.feb".to_string());
        if let Some(ccx) = &ccx {
            let (dat, dat_path, seconds) =
                run_deck(&out, "calculix3d", &deck, ccx, spec.ccx_timeout_s)?;
            let blocks = read_dat_displacements(&dat)
                .map_err(|e| Error::Usage(format!("{}: {e}", dat_path.display())))?;
            let u = by_node(&dat_path, blocks, 1, wall3.x.len())?.remove(0);
            let apex = wall3.apex.map(|a| u[a as usize][2]);
            let equator = (!wall3.equator.is_empty()).then(|| {
                wall3
                    .equator
                    .iter()
                    .map(|&n| {
                        let p = wall3.x[n as usize];
                        let r = p[0].hypot(p[1]);
                        (u[n as usize][0] * p[0] + u[n as usize][1] * p[1]) / r
                    })
                    .sum::<f64>()
                    / wall3.equator.len() as f64
            });
            let own = &run.results.pressures[0];
            run.results.calculix_3d = Some(Calculix3d {
                elements: wall3.elements.len(),
                apex_uz_mm: apex,
                equator_ur_mm: equator,
                apex_relative_difference: relative(own.apex_uz_mm, apex),
                equator_relative_difference: relative(own.equator_ur_mm, equator),
                seconds,
            });
            files.push("calculix3d/".to_string());
        }
    }
    let (wall, used) = run.problem.wall.submesh();
    let last = run.fields.last().expect("one pressure at least");
    let disp: Vec<f64> = used
        .iter()
        .flat_map(|&n| {
            let u = last.u[n as usize];
            [u[0], u[1], 0.0]
        })
        .collect();
    let vm: Vec<f64> = last.von_mises.iter().map(|s| s * 1e3).collect();
    out.write_with("displacement.vtu", |w| {
        write_vtu_with(
            &wall,
            &[VtuField {
                name: "displacement_mm",
                components: 3,
                values: &disp,
            }],
            &[VtuField {
                name: "von_mises_kPa",
                components: 1,
                values: &vm,
            }],
            w,
        )
    })?;
    files.push("displacement.vtu".to_string());
    let fig = crate::figures::displacement_figure(&wall, &used, &last.u);
    let png = fig.png().map_err(|e| {
        Error::io(
            out.target().join("displacement.png"),
            std::io::Error::other(e.to_string()),
        )
    })?;
    out.write("displacement.png", &png)?;
    files.push("displacement.png".to_string());
    if let Some(profile) = cornea_profile(&run) {
        let png = crate::figures::profile_plot(&profile, 900, 500)
            .map_err(|e| Error::io(out.target().join("cornea_profile.png"), e))?;
        out.write("cornea_profile.png", &png)?;
        files.push("cornea_profile.png".to_string());
    }
    out.write_json("results.json", &run.results)?;
    files.push("results.json".to_string());
    let dir = out.commit()?;
    Ok(IopOutput {
        dir,
        files,
        results: run.results,
    })
}

/// A corneal profile: per pressure, `(r, forward displacement µm)` along the anterior
/// cornea, sorted by r.
#[derive(Clone, Debug)]
pub struct Profile {
    /// `(pressure mmHg, points)`.
    pub curves: Vec<(f64, Vec<(f64, f64)>)>,
}

fn cornea_profile(run: &IopRun) -> Option<Profile> {
    let b = run.mesh.boundary("anterior_cornea")?;
    let mut nodes: Vec<u32> = b.nodes.clone();
    nodes.sort_by(|&a, &c| run.mesh.nodes[a as usize][0].total_cmp(&run.mesh.nodes[c as usize][0]));
    let curves = run
        .results
        .pressures
        .iter()
        .zip(&run.fields)
        .map(|(r, f)| {
            (
                r.pressure_mmhg,
                nodes
                    .iter()
                    .map(|&n| (run.mesh.nodes[n as usize][0], -f.u[n as usize][1] * 1e3))
                    .collect(),
            )
        })
        .collect();
    Some(Profile { curves })
}
