//! `eyeforge simulate`: a tissue surface (from a model.json or an STL / OBJ / PLY file),
//! simplified to a vertex count, deformed by the mass-spring model of [`eyeforge_sim`] under
//! the loads of a scenario, written as a VTK time series, PLY frames, an energy CSV and plots.
//!
//! # Output directory
//!
//! | file | content |
//! | --- | --- |
//! | `simulation.pvd` | VTK collection of the frames (open in ParaView) |
//! | `frames/frame_NNNN.vtu` | the surface at each frame (triangles), point data `displacement` (mm), `velocity` (mm/ms), `constrained` |
//! | `frames/frame_NNNN.ply` | the same surfaces as binary PLY |
//! | `energy.csv` | one row per frame: time, kinetic, elastic, external, total energy (mJ), max displacement (mm) |
//! | `energy.png` | energies and maximum displacement over time (every step, at most 2000 samples) |
//! | `section.png` | undeformed versus last frame's surface (Dai et al. 2010, Figure 9): the meridional section (`y = 0` plane) and both wireframes seen 70° from the axis |
//! | `surface.ply` | the simplified, undeformed surface |
//! | `summary.json` | simplification (counts, Hausdorff distance), system, stability, run statistics |
//!
//! Bad input is refused before anything is written (exit code 2, no output). A run that
//! diverges or whose solver fails stops at that step: the frames written so far, the CSV, the
//! plots and `simulation.pvd` listing exactly those frames are committed, and the error names
//! the step.

use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_geometry::TriMesh;
use eyeforge_model::Model;
use eyeforge_sim::io::{read_surface, SurfaceFormat};
use eyeforge_sim::{
    distance::hausdorff, parse_inline_load, simplify, IntegratorKind, Loads, Material, Scenario,
    SimError, SimOptions, SimplifyReport, Simulator, SpringSystem,
};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::output::{OutputDir, OutputRules};

mod frames;
#[cfg(test)]
mod tests;

pub use frames::*;

use eyeforge_core::Vector3 as V3;

/// Default target vertex count (the paper's 420).
pub const DEFAULT_TARGET_VERTICES: usize = 420;
/// Default longest edge when revolving a model's surfaces before simplification, mm.
pub const DEFAULT_MAX_EDGE_MM: f64 = 0.15;
/// Without an explicit `max_edge_mm`, a model's tissue is revolved finer (0.8 × the edge at a
/// time) until its surface has more than this many times the target vertices, so that the
/// simplification reaches the target and has room to shape its triangles: the revolution keeps
/// the eye's angular segments at every radius, so near the axis its triangles are slivers.
/// `eyeforge bench simulate` on the 100 000-vertex lens: simplified from 4 × the vertices, a
/// median smallest angle of 42.6° and 32 CG iterations per implicit step; from 1.2 ×, 23.0° and
/// 79 (docs/simulate.md).
pub const REVOLVE_OVERSAMPLE: f64 = 4.0;
/// Most frames one run may write.
pub const MAX_FRAMES: usize = 10_000;
/// Most steps one run may take.
pub const MAX_STEPS: u64 = 100_000_000;

/// What to simulate; `None` fields fall back to the scenario's value, then to the default.
#[derive(Clone, Debug, Default)]
pub struct SimulateRequest {
    /// A model.json or a surface file (`.stl`, `.obj`, `.ply`).
    pub input: PathBuf,
    /// Tissue of a model.json (default `lens`).
    pub tissue: Option<String>,
    /// Target vertex count (default 420; 0: no simplification).
    pub target_vertices: Option<usize>,
    /// Longest edge when revolving a model's surfaces, mm (default 0.15, or finer until the
    /// surface has more than [`REVOLVE_OVERSAMPLE`] × the target vertices).
    pub max_edge_mm: Option<f64>,
    /// Integrator (default `verlet`).
    pub integrator: Option<IntegratorKind>,
    /// Time step, ms (default 0.1; for `static`, the duration divided by the frames).
    pub dt_ms: Option<f64>,
    /// Simulated time, ms (default 100).
    pub duration_ms: Option<f64>,
    /// Output frames after the initial one (default 50).
    pub frames: Option<usize>,
    /// A scenario TOML file.
    pub scenario: Option<PathBuf>,
    /// Inline loads (`--load`), TOML tables.
    pub loads: Vec<String>,
    /// Sub-step explicit integrators beyond their stable step.
    pub substep: bool,
    /// Output directory.
    pub out: PathBuf,
    /// Replace whatever the output directory holds ([`OutputRules::force`]).
    pub force: bool,
}

/// The default loads of `eyeforge simulate` (see [`eyeforge_sim::loads::default_loads`]).
pub use eyeforge_sim::loads::default_loads;

/// The simplification part of the summary.
#[derive(Clone, Debug, Serialize)]
pub struct SimplifySummary {
    /// Counts before and after.
    #[serde(flatten)]
    pub report: SimplifyReport,
    /// Sampled symmetric Hausdorff distance to the input surface, mm.
    pub hausdorff_mm: f64,
    /// Sample spacing of that distance (its error bound), mm.
    pub hausdorff_spacing_mm: f64,
    /// Enclosed volume before and after, mm³.
    pub volume_before_mm3: f64,
    /// After.
    pub volume_mm3: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct SimulateSummary {
    /// The input file.
    pub input: String,
    /// The tissue (model.json input).
    pub tissue: Option<String>,
    /// Longest edge the tissue was revolved at, mm (model.json input).
    pub revolved_max_edge_mm: Option<f64>,
    /// Vertices of the revolved (model.json) or read surface, before simplification.
    pub input_vertices: usize,
    /// Simplification, when done.
    pub simplification: Option<SimplifySummary>,
    /// Simulated vertices.
    pub vertices: usize,
    /// Simulated triangles.
    pub triangles: usize,
    /// Structural springs.
    pub structural_springs: usize,
    /// Bending springs.
    pub bending_springs: usize,
    /// Total mass, g.
    pub mass_g: f64,
    /// Spring stiffness range, N/mm.
    pub stiffness_n_per_mm: [f64; 2],
    /// Bulk modulus of the volume term, MPa (absent: no volume term).
    pub bulk_modulus_mpa: Option<f64>,
    /// The material.
    pub material: Material,
    /// Integrator.
    pub integrator: String,
    /// Time step, ms.
    pub dt_ms: f64,
    /// Sub-steps per step (explicit integrators).
    pub substeps: usize,
    /// `ω_max` at rest, rad/ms.
    pub omega_max_per_ms: f64,
    /// Stable explicit step estimate, ms.
    pub stable_dt_ms: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, ms.
    pub simulated_ms: f64,
    /// Frames written (including frame 0).
    pub frames_written: usize,
    /// Wall time of the stepping alone, s.
    pub stepping_seconds: f64,
    /// Simulated time over wall time of the stepping.
    pub real_time_factor: f64,
    /// Largest displacement at the last frame, mm.
    pub final_max_displacement_mm: f64,
    /// Vertices fixed or dragged.
    pub constrained_vertices: usize,
    /// The error that stopped the run early, if any.
    pub stopped: Option<String>,
}

/// A simulator error, at `label` unless it names its file itself.
fn sim_err(label: &str, e: SimError) -> Error {
    match e {
        SimError::Parse { .. } => Error::from(e),
        other => Error::sim(label, other),
    }
}

/// A simulation input: a surface, or a model to revolve a tissue of.
enum Input {
    Surface(TriMesh),
    Model(Box<Model>),
}

/// Reads `input` (a surface file by its extension, or a model.json); `tissue` is only for a
/// model.
fn load_input(input: &Path, tissue: Option<&str>) -> Result<Input> {
    let label = input.display().to_string();
    let bytes = crate::input::read_bytes(input)?;
    if let Some(f) = SurfaceFormat::from_path(input) {
        if tissue.is_some() {
            return Err(Error::Usage(format!(
                "{label}: --tissue applies to a model.json input, not a surface file"
            )));
        }
        let m = read_surface(&label, &bytes, f).map_err(|e| sim_err(&label, e))?;
        return Ok(Input::Surface(m));
    }
    let is_json = input
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if !is_json {
        return Err(Error::Usage(format!(
            "{label}: unknown input type (expected a model .json or a .stl, .obj or .ply surface)"
        )));
    }
    let text = std::str::from_utf8(crate::input::strip_bom(&bytes)).map_err(|e| {
        Error::Usage(format!(
            "{label}: is not UTF-8 text (invalid byte at offset {})",
            e.valid_up_to()
        ))
    })?;
    // The same validation as `eyeforge mesh`: a model one command refuses, none accepts.
    let model =
        crate::mesh::parse_model(text).map_err(|e| Error::Usage(format!("{label}: {e}")))?;
    Ok(Input::Model(Box::new(model)))
}

/// The surface of tissue `name` of `model` (read from `label`) revolved at `max_edge_mm`.
///
/// # Errors
/// A bad edge, an edge far too fine for the model, a missing tissue.
fn model_surface(model: &Model, label: &str, name: &str, max_edge_mm: f64) -> Result<TriMesh> {
    if !(max_edge_mm.is_finite() && max_edge_mm > 0.0) {
        return Err(Error::Usage(format!(
            "--max-edge-mm {max_edge_mm}: must be a positive number of millimetres"
        )));
    }
    let t = model.tissue(name).ok_or_else(|| {
        let names: Vec<&str> = model.tissues.iter().map(|t| t.name.as_str()).collect();
        Error::Usage(format!(
            "{label}: no tissue {name:?} (has {})",
            names.join(", ")
        ))
    })?;
    let rmax = t.region.iter().map(|p| p.x).fold(0.0, f64::max);
    let est = crate::build::estimate_triangles(model, max_edge_mm);
    if est > 2e7 || rmax / max_edge_mm > 1e5 {
        return Err(Error::Usage(format!(
            "--max-edge-mm {max_edge_mm}: far too fine for this model (about {:.0} million triangles)",
            est / 1e6
        )));
    }
    model
        .surface(name, max_edge_mm)
        .map_err(|e| Error::model(format_args!("{label}: surfaces"), e))?
        .ok_or_else(|| Error::Usage(format!("{label}: no surface for tissue {name:?}")))
}

/// The surface to simulate of tissue `name` of `model` (read from `label`): revolved at
/// `max_edge_mm` when given, else at [`DEFAULT_MAX_EDGE_MM`] or finer (0.8 × at a time) until
/// it has more than `oversample` × `target` vertices (or the next revolution would be too fine
/// for the model). `eyeforge simulate` uses [`REVOLVE_OVERSAMPLE`]. Returns the surface and the
/// edge it was revolved at.
///
/// # Errors
/// A bad edge, an edge far too fine for the model or a missing tissue, for the first
/// revolution.
pub fn surface_for_target(
    model: &Model,
    label: &str,
    name: &str,
    max_edge_mm: Option<f64>,
    target: usize,
    oversample: f64,
) -> Result<(TriMesh, f64)> {
    let mut edge = max_edge_mm.unwrap_or(DEFAULT_MAX_EDGE_MM);
    let mut mesh = model_surface(model, label, name, edge)?;
    if max_edge_mm.is_none() && target > 0 {
        let need = target as f64 * oversample;
        while (mesh.vertices.len() as f64) <= need {
            match model_surface(model, label, name, edge * 0.8) {
                Ok(m) => {
                    mesh = m;
                    edge *= 0.8;
                }
                Err(_) => break,
            }
        }
    }
    Ok((mesh, edge))
}

/// Everything resolved and validated, before any output.
struct Prepared {
    summary: SimulateSummary,
    sim: Simulator,
    steps: u64,
    frames: usize,
    mesh: TriMesh,
}

fn prepare(req: &SimulateRequest) -> Result<Prepared> {
    let scenario = match &req.scenario {
        Some(p) => {
            let text = crate::input::read_text(p)?;
            Scenario::from_toml(&p.display().to_string(), &text)?
        }
        None => Scenario::default(),
    };
    let scen_label = req
        .scenario
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| "--load".into());
    let tissue = req.tissue.clone().or(scenario.surface.tissue.clone());
    let explicit_edge = req.max_edge_mm.or(scenario.surface.max_edge_mm);
    let target = req
        .target_vertices
        .or(scenario.surface.target_vertices)
        .unwrap_or(DEFAULT_TARGET_VERTICES);
    let integrator = req
        .integrator
        .or(scenario.run.integrator)
        .unwrap_or(IntegratorKind::Verlet);
    let duration = req
        .duration_ms
        .or(scenario.run.duration_ms)
        .unwrap_or(100.0);
    let frames = req.frames.or(scenario.run.frames).unwrap_or(50);
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Error::Usage(format!(
            "duration {duration} ms: must be a finite number of milliseconds > 0"
        )));
    }
    if frames == 0 || frames > MAX_FRAMES {
        return Err(Error::Usage(format!(
            "frames {frames}: must be between 1 and {MAX_FRAMES}"
        )));
    }
    let dt = req
        .dt_ms
        .or(scenario.run.dt_ms)
        .unwrap_or(match integrator {
            IntegratorKind::Static => duration / frames as f64,
            _ => 0.1,
        });
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Usage(format!(
            "dt {dt} ms: must be a finite number of milliseconds > 0"
        )));
    }
    let steps_f = (duration / dt - 1e-9).ceil().max(1.0);
    if steps_f > MAX_STEPS as f64 {
        return Err(Error::Usage(format!(
            "duration {duration} ms at dt {dt} ms is {steps_f:.0} steps (limit {MAX_STEPS})"
        )));
    }
    let steps = steps_f as u64;
    let frames = frames.min(steps as usize);
    let substep = req.substep || scenario.run.substep.unwrap_or(false);
    let material = scenario.material.clone().unwrap_or_default();
    material.validate().map_err(|e| sim_err(&scen_label, e))?;
    let mut specs = scenario.loads.clone();
    for l in &req.loads {
        specs.push(parse_inline_load(l)?);
    }
    if specs.is_empty() {
        specs = default_loads();
    }

    let input_label = req.input.display().to_string();
    let (fine, tissue, revolved_at) = match load_input(&req.input, tissue.as_deref())? {
        Input::Surface(m) => (m, None, None),
        Input::Model(model) => {
            let name = tissue
                .as_deref()
                .unwrap_or(eyeforge_core::Tissue::Lens.name());
            let (m, edge) = surface_for_target(
                &model,
                &input_label,
                name,
                explicit_edge,
                target,
                REVOLVE_OVERSAMPLE,
            )?;
            (m, Some(name.to_string()), Some(edge))
        }
    };
    let input_vertices = fine.vertices.len();
    let (mesh, simplification) = if target > 0 && fine.vertices.len() > target {
        let (m, report) = simplify(&fine, target).map_err(|e| sim_err(&input_label, e))?;
        let (lo, hi) = bbox(&fine);
        let spacing = (hi - lo).norm() / 200.0;
        let h = hausdorff(&fine, &m, spacing);
        let s = SimplifySummary {
            report,
            hausdorff_mm: h,
            hausdorff_spacing_mm: spacing,
            volume_before_mm3: fine.volume(),
            volume_mm3: m.volume(),
        };
        (m, Some(s))
    } else {
        (fine, None)
    };
    let sys = SpringSystem::from_surface(&mesh, &material).map_err(|e| sim_err(&input_label, e))?;
    let loads = Loads::resolve(&specs, &sys).map_err(|e| sim_err(&scen_label, e))?;
    let opts = SimOptions {
        integrator,
        dt_ms: dt,
        substep,
        damping_ratio: material.spring_damping_ratio,
        particle_damping_per_ms: material.particle_damping_per_ms,
        ..SimOptions::default()
    };
    let kmin = sys
        .springs
        .iter()
        .map(|s| s.k)
        .fold(f64::INFINITY, f64::min);
    let kmax = sys.springs.iter().map(|s| s.k).fold(0.0, f64::max);
    let constrained =
        loads.fixed.len() + loads.drags.iter().map(|d| d.vertices.len()).sum::<usize>();
    let summary_base = SimulateSummary {
        input: input_label.clone(),
        tissue,
        revolved_max_edge_mm: revolved_at,
        input_vertices,
        simplification,
        vertices: sys.len(),
        triangles: sys.triangles.len(),
        structural_springs: sys.structural,
        bending_springs: sys.springs.len() - sys.structural,
        mass_g: sys.total_mass(),
        stiffness_n_per_mm: [kmin, kmax],
        bulk_modulus_mpa: sys.volume.map(|v| v.bulk_modulus),
        material,
        integrator: integrator.name().into(),
        dt_ms: dt,
        substeps: 1,
        omega_max_per_ms: 0.0,
        stable_dt_ms: None,
        steps: 0,
        simulated_ms: 0.0,
        frames_written: 0,
        stepping_seconds: 0.0,
        real_time_factor: 0.0,
        final_max_displacement_mm: 0.0,
        constrained_vertices: constrained,
        stopped: None,
    };
    let sim = Simulator::new(sys, loads, opts).map_err(|e| match e {
        SimError::Unstable { .. } => Error::from(e),
        e => sim_err(&input_label, e),
    })?;
    let substeps = steps as f64 * sim.substeps() as f64;
    if substeps > MAX_STEPS as f64 {
        return Err(Error::Usage(format!(
            "duration {duration} ms at dt {dt} ms is {steps} steps of {} sub-steps each ({substeps:.3e} in all, limit {MAX_STEPS}): use a smaller --dt or the implicit integrator",
            sim.substeps()
        )));
    }
    let summary = SimulateSummary {
        substeps: sim.substeps(),
        omega_max_per_ms: sim.omega_max(),
        stable_dt_ms: sim.stable_dt(),
        ..summary_base
    };
    Ok(Prepared {
        summary,
        sim,
        steps,
        frames,
        mesh,
    })
}

/// Runs `eyeforge simulate`; `progress(step, steps)` is called now and then.
///
/// # Errors
/// Bad input before any output ([`Error::is_bad_input`]); a run stopped by divergence or a
/// solver failure returns [`Error::Usage`] naming the step *after* committing the frames so
/// far.
pub fn simulate(
    req: &SimulateRequest,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<SimulateSummary> {
    let Prepared {
        mut summary,
        mut sim,
        steps,
        frames,
        mesh,
    } = prepare(req)?;
    let mut rules = OutputRules::new("simulate")
        .force(req.force)
        .input(&req.input);
    if let Some(s) = &req.scenario {
        rules.add_input(s);
    }
    let out = OutputDir::create(&req.out, &rules)?;
    out.write_with("surface.ply", |w| mesh.write_ply_binary(w))?;
    let n = sim.system().len();
    let mut constrained = vec![false; n];
    for &i in &sim.loads().fixed {
        constrained[i as usize] = true;
    }
    for d in &sim.loads().drags {
        for &i in &d.vertices {
            constrained[i as usize] = true;
        }
    }
    let mut wr = Writer {
        out: &out,
        frames: Vec::new(),
        rows: Vec::new(),
        samples: Vec::new(),
        constrained,
        last_x: Vec::new(),
    };
    wr.frame(&sim)?;
    wr.samples.push(wr.rows[0]);
    let sample_every = (steps / 2000).max(1);
    let mut next_frame = 1usize;
    let frame_step = |k: usize| ((k as u128 * steps as u128) / frames as u128) as u64;
    let mut stepping = 0.0f64;
    let mut stopped = None;
    for s in 1..=steps {
        let t0 = Instant::now();
        let r = sim.step();
        stepping += t0.elapsed().as_secs_f64();
        if let Err(e) = r {
            stopped = Some(e);
            break;
        }
        if s % sample_every == 0 {
            wr.samples.push(row(&sim, 0));
        }
        if next_frame <= frames && s == frame_step(next_frame) {
            wr.frame(&sim)?;
            next_frame += 1;
        }
        if s % 1000 == 0 || s == steps {
            progress(s, steps);
        }
    }
    let title = format!(
        "{}: undeformed (grey) and at t = {:.1} ms (red), max displacement {:.3} mm",
        summary.tissue.as_deref().unwrap_or("surface"),
        wr.frames.last().map_or(0.0, |f| f.0),
        wr.rows.last().map_or(0.0, |r| r.max_displacement_mm)
    );
    summary.stopped = stopped.as_ref().map(|e| e.to_string());
    summary.steps = sim.steps();
    summary.simulated_ms = sim.time();
    summary.frames_written = wr.frames.len();
    summary.stepping_seconds = stepping;
    summary.real_time_factor = if stepping > 0.0 {
        summary.simulated_ms * 1e-3 / stepping
    } else {
        f64::INFINITY
    };
    summary.final_max_displacement_mm = wr.rows.last().map_or(0.0, |r| r.max_displacement_mm);
    // Samples past a failure may be non-finite; the plots show what was valid.
    wr.samples.retain(|r| r.total_mj.is_finite());
    wr.finish(sim.system(), &title)?;
    out.write_json("summary.json", &summary)?;
    let dir = out.commit()?;
    if let Some(e) = stopped {
        return Err(Error::Usage(format!(
            "{e}; the {} frames before it are in {}",
            summary.frames_written,
            dir.display()
        )));
    }
    Ok(summary)
}
