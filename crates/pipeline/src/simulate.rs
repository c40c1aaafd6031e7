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
            let name = tissue.as_deref().unwrap_or("lens");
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

fn bbox(m: &TriMesh) -> (V3, V3) {
    let mut lo = V3::repeat(f64::INFINITY);
    let mut hi = V3::repeat(f64::NEG_INFINITY);
    for p in &m.vertices {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (lo, hi)
}

/// One row of `energy.csv`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FrameRow {
    /// Frame index.
    pub frame: usize,
    /// Time, ms.
    pub time_ms: f64,
    /// Kinetic energy, mJ.
    pub kinetic_mj: f64,
    /// Elastic energy, mJ.
    pub elastic_mj: f64,
    /// External-load potential, mJ.
    pub external_mj: f64,
    /// Total, mJ.
    pub total_mj: f64,
    /// Largest displacement, mm.
    pub max_displacement_mm: f64,
}

fn row(sim: &Simulator, frame: usize) -> FrameRow {
    let e = sim.energies();
    FrameRow {
        frame,
        time_ms: sim.time(),
        kinetic_mj: e.kinetic,
        elastic_mj: e.elastic,
        external_mj: e.external,
        total_mj: e.total(),
        max_displacement_mm: sim.max_displacement(),
    }
}

/// A surface with its per-vertex fields (displacement, velocity, constrained) as VTK XML
/// UnstructuredGrid (`.vtu`, ASCII, triangles = cell type 5), readable by ParaView and
/// meshio: the one VTU writer ([`eyeforge_mesh::write::write_vtu_with`]).
pub fn write_vtu(
    w: &mut impl std::io::Write,
    x: &[V3],
    tris: &[[u32; 3]],
    rest: &[V3],
    vel: &[V3],
    constrained: &[bool],
) -> std::io::Result<()> {
    use eyeforge_mesh::write::{write_vtu_with, VtuField};
    let mut blk = eyeforge_mesh::CellBlock::new(eyeforge_mesh::CellKind::Tri3);
    blk.conn = tris.iter().flatten().copied().collect();
    blk.tissue = vec![0; tris.len()];
    let surface = eyeforge_mesh::Mesh {
        dim: 3,
        nodes: x.iter().map(|p| [p.x, p.y, p.z]).collect(),
        blocks: vec![blk],
        tissues: vec!["surface".into()],
        boundaries: Vec::new(),
        warnings: Vec::new(),
    };
    let disp: Vec<f64> = x
        .iter()
        .zip(rest)
        .flat_map(|(a, b)| {
            let d = a - b;
            [d.x, d.y, d.z]
        })
        .collect();
    let v: Vec<f64> = vel.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let c: Vec<f64> = constrained
        .iter()
        .map(|&c| f64::from(u8::from(c)))
        .collect();
    write_vtu_with(
        &surface,
        &[
            VtuField {
                name: "displacement",
                components: 3,
                values: &disp,
            },
            VtuField {
                name: "velocity",
                components: 3,
                values: &v,
            },
            VtuField {
                name: "constrained",
                components: 1,
                values: &c,
            },
        ],
        &[],
        w,
    )
}

/// A VTK `.pvd` collection of `(time, file)` frames.
pub fn pvd(frames: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, f) in frames {
        s.push_str(&format!(
            "<DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
        ));
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Segments `((x₀, z₀), (x₁, z₁))` of the cut of a surface with the plane `y = 0`.
pub fn section_segments(x: &[V3], tris: &[[u32; 3]]) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for t in tris {
        let p = t.map(|i| x[i as usize]);
        let mut pts = Vec::with_capacity(2);
        for e in 0..3 {
            let (a, b) = (p[e], p[(e + 1) % 3]);
            if (a.y < 0.0) != (b.y < 0.0) {
                let s = a.y / (a.y - b.y);
                let q = a + (b - a) * s;
                pts.push((q.x, q.z));
            }
        }
        if pts.len() == 2 {
            out.push([pts[0], pts[1]]);
        }
    }
    out
}

use crate::figures::{plot_err, register_font};

/// Energies and maximum displacement over time, as an RGB8 image.
pub fn energy_plot(samples: &[FrameRow], w: u32, h: u32) -> std::io::Result<Vec<u8>> {
    use plotters::prelude::*;
    register_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, bottom) = root.split_vertically(h * 3 / 5);
        let t1 = samples.last().map_or(1.0, |r| r.time_ms).max(1e-9);
        let emax = samples
            .iter()
            .flat_map(|r| [r.kinetic_mj, r.elastic_mj, r.total_mj, r.external_mj])
            .fold(0.0f64, |a, b| a.max(b.abs()))
            .max(1e-30);
        let emin = samples
            .iter()
            .flat_map(|r| [r.kinetic_mj, r.elastic_mj, r.total_mj, r.external_mj])
            .fold(0.0f64, f64::min);
        let mut c = ChartBuilder::on(&top)
            .caption("energies", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t1, (emin * 1.05)..(emax * 1.05))
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("t (ms)")
            .y_desc("energy (mJ)")
            .y_label_formatter(&|v| format!("{v:.2e}"))
            .draw()
            .map_err(plot_err)?;
        type Series<'a> = (&'a str, RGBColor, fn(&FrameRow) -> f64);
        let series: [Series; 4] = [
            ("kinetic", RGBColor(220, 50, 50), |r| r.kinetic_mj),
            ("elastic", RGBColor(40, 90, 220), |r| r.elastic_mj),
            ("external", RGBColor(40, 160, 60), |r| r.external_mj),
            ("total", BLACK, |r| r.total_mj),
        ];
        for (name, col, f) in series {
            c.draw_series(LineSeries::new(
                samples.iter().map(|r| (r.time_ms, f(r))),
                col.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        let dmax = samples
            .iter()
            .map(|r| r.max_displacement_mm)
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut c = ChartBuilder::on(&bottom)
            .caption("maximum displacement", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t1, 0.0..dmax * 1.05)
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("t (ms)")
            .y_desc("mm")
            .draw()
            .map_err(plot_err)?;
        c.draw_series(LineSeries::new(
            samples.iter().map(|r| (r.time_ms, r.max_displacement_mm)),
            RGBColor(120, 60, 160).stroke_width(2),
        ))
        .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// The visible edges of a surface seen along an oblique direction: each vertex rotated by `β`
/// about the `z` axis, then tilted by `α` about the screen's horizontal axis, and projected
/// orthographically to (screen x, screen y). `α = 0` looks along the `z` axis (the lens from
/// the front), `α = 90°` from the side. Only the edges of triangles facing the viewer
/// (positive projected area, for an outward-oriented surface) are kept: the hidden lines of a
/// convex surface are removed.
pub fn view_segments(
    x: &[V3],
    tris: &[[u32; 3]],
    alpha_deg: f64,
    beta_deg: f64,
) -> Vec<[(f64, f64); 2]> {
    let (sa, ca) = alpha_deg.to_radians().sin_cos();
    let (sb, cb) = beta_deg.to_radians().sin_cos();
    let proj = |p: &V3| {
        let (px, py) = (cb * p.x - sb * p.y, sb * p.x + cb * p.y);
        (px, ca * py - sa * p.z)
    };
    let q: Vec<(f64, f64)> = x.iter().map(proj).collect();
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(tris.len() * 3);
    for t in tris {
        let [a, b, c] = t.map(|i| q[i as usize]);
        let area2 = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area2 > 0.0 {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                edges.push((i.min(j), i.max(j)));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
        .iter()
        .map(|&(a, b)| [q[a as usize], q[b as usize]])
        .collect()
}

/// Bounds `(ulo, uhi, vlo, vhi)` of segment end points, or a unit box when empty.
fn seg_bounds<'a>(segs: impl Iterator<Item = &'a [(f64, f64); 2]>) -> (f64, f64, f64, f64) {
    let (mut ulo, mut uhi, mut vlo, mut vhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in segs {
        for &(u, v) in s {
            if u.is_finite() && v.is_finite() {
                ulo = ulo.min(u);
                uhi = uhi.max(u);
                vlo = vlo.min(v);
                vhi = vhi.max(v);
            }
        }
    }
    if ulo < uhi && vlo < vhi {
        (ulo, uhi, vlo, vhi)
    } else {
        (-1.0, 1.0, -1.0, 1.0)
    }
}

/// Undeformed (grey) and deformed (red) surface, after Dai et al. 2010, Figure 9, as an RGB8
/// image of `w × h`: on the left the meridional section (`y = 0` plane) with `z` (the axis,
/// anterior up) and `x` across, on the right the wireframe of both surfaces seen obliquely
/// ([`view_segments`], 70° from the axis, hidden lines removed); equal scales in each panel.
pub fn section_plot(
    rest: &[V3],
    deformed: &[V3],
    tris: &[[u32; 3]],
    title: &str,
    w: u32,
    h: u32,
) -> std::io::Result<Vec<u8>> {
    use plotters::prelude::*;
    register_font();
    // Section: (x, z) pairs; drawn as (x across, −z up) so the anterior (smaller z) is on top.
    let flip = |v: Vec<[(f64, f64); 2]>| -> Vec<[(f64, f64); 2]> {
        v.into_iter().map(|s| s.map(|(x, z)| (x, -z))).collect()
    };
    let sec = [
        flip(section_segments(rest, tris)),
        flip(section_segments(deformed, tris)),
    ];
    let view = [
        view_segments(rest, tris, 70.0, 20.0),
        view_segments(deformed, tris, 70.0, 20.0),
    ];
    let grey = RGBColor(150, 150, 150);
    let red = RGBColor(220, 30, 30);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(plot_err)?;
        let (rw, rh) = root.dim_in_pixel();
        let (left, right) = root.split_horizontally(rw * 2 / 5);
        type Segs = [Vec<[(f64, f64); 2]>; 2];
        let panels: [(_, &Segs, &str, &str, &str, u32); 2] = [
            (
                left,
                &sec,
                "section y = 0",
                "x (mm)",
                "z (mm), anterior up",
                rw * 2 / 5,
            ),
            (
                right,
                &view,
                "visible edges, seen 70 deg from the axis",
                "",
                "",
                rw - rw * 2 / 5,
            ),
        ];
        for (area, segs, caption, xd, yd, pw) in panels {
            let (ulo, uhi, vlo, vhi) = seg_bounds(segs.iter().flatten());
            // Equal scales: widen the shorter range to the panel's plotting area.
            let (aw, ah) = ((pw as f64 - 80.0).max(10.0), (rh as f64 - 90.0).max(10.0));
            let (cu, cv) = ((ulo + uhi) / 2.0, (vlo + vhi) / 2.0);
            let scale = ((uhi - ulo) / aw).max((vhi - vlo) / ah) * 1.08;
            let (ur, vr) = (scale * aw / 2.0, scale * ah / 2.0);
            let mut c = ChartBuilder::on(&area)
                .caption(caption, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(if xd.is_empty() { 0 } else { 35 })
                .y_label_area_size(if yd.is_empty() { 0 } else { 45 })
                .build_cartesian_2d((cu - ur)..(cu + ur), (cv - vr)..(cv + vr))
                .map_err(plot_err)?;
            if !xd.is_empty() {
                c.configure_mesh()
                    .x_desc(xd)
                    .y_desc(yd)
                    .y_label_formatter(&|v| format!("{:.1}", -v + 0.0))
                    .light_line_style(WHITE)
                    .draw()
                    .map_err(plot_err)?;
            }
            let (wr, wd) = if xd.is_empty() { (1, 1) } else { (2, 2) };
            c.draw_series(
                segs[0]
                    .iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], grey.stroke_width(wr))),
            )
            .map_err(plot_err)?
            .label("undeformed")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            c.draw_series(
                segs[1]
                    .iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], red.stroke_width(wd))),
            )
            .map_err(plot_err)?
            .label("deformed")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
            if xd.is_empty() {
                c.configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// RGB8 as PNG at the best compression (line plots: a few hundred KB at the default level,
/// a third of that here; they are small, so the time does not matter).
fn png_best(f: &mut impl std::io::Write, w: u32, h: u32, rgb: &[u8]) -> image::ImageResult<()> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    PngEncoder::new_with_quality(f, CompressionType::Best, FilterType::Adaptive).write_image(
        rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
}

struct Writer<'a> {
    out: &'a OutputDir,
    frames: Vec<(f64, String)>,
    rows: Vec<FrameRow>,
    samples: Vec<FrameRow>,
    constrained: Vec<bool>,
    last_x: Vec<V3>,
}

impl Writer<'_> {
    fn frame(&mut self, sim: &Simulator) -> Result<()> {
        let k = self.frames.len();
        let name = format!("frames/frame_{k:04}");
        let sys = sim.system();
        let x = sim.positions();
        self.out.write_with(&format!("{name}.vtu"), |w| {
            write_vtu(
                w,
                x,
                &sys.triangles,
                &sys.rest,
                sim.velocities(),
                &self.constrained,
            )
        })?;
        let mesh = TriMesh {
            vertices: x.iter().map(|p| eyeforge_core::Point3::from(*p)).collect(),
            triangles: sys.triangles.clone(),
        };
        self.out
            .write_with(&format!("{name}.ply"), |w| mesh.write_ply_binary(w))?;
        self.frames.push((sim.time(), format!("{name}.vtu")));
        self.rows.push(row(sim, k));
        self.last_x.clear();
        self.last_x.extend_from_slice(x);
        Ok(())
    }

    fn finish(&self, sys: &SpringSystem, title: &str) -> Result<()> {
        self.out
            .write("simulation.pvd", pvd(&self.frames).as_bytes())?;
        let mut csv = String::from(
            "frame,time_ms,kinetic_mJ,elastic_mJ,external_mJ,total_mJ,max_displacement_mm\n",
        );
        for r in &self.rows {
            csv.push_str(&format!(
                "{},{},{:e},{:e},{:e},{:e},{:e}\n",
                r.frame,
                r.time_ms,
                r.kinetic_mj,
                r.elastic_mj,
                r.external_mj,
                r.total_mj,
                r.max_displacement_mm
            ));
        }
        self.out.write("energy.csv", csv.as_bytes())?;
        let (w, h) = (900, 700);
        let img = energy_plot(&self.samples, w, h)
            .map_err(|e| Error::io(self.out.target().join("energy.png"), e))?;
        self.out
            .write_with("energy.png", |f| png_best(f, w, h, &img))?;
        let (w, h) = (900, 520);
        let img = section_plot(&sys.rest, &self.last_x, &sys.triangles, title, w, h)
            .map_err(|e| Error::io(self.out.target().join("section.png"), e))?;
        self.out
            .write_with("section.png", |f| png_best(f, w, h, &img))
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_core::Point2;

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
        eyeforge_geometry::revolve_region(&region, 32).unwrap()
    }

    fn pts(m: &TriMesh) -> Vec<V3> {
        m.vertices.iter().map(|p| p.coords).collect()
    }

    #[test]
    fn section_of_a_sphere_is_a_closed_ring_on_it() {
        let m = sphere(2.0);
        let segs = section_segments(&pts(&m), &m.triangles);
        assert!(segs.len() >= 40, "{}", segs.len());
        for s in &segs {
            for &(x, z) in s {
                let r = x.hypot(z);
                assert!((r - 2.0).abs() < 0.05, "{r}");
            }
        }
        // Closed: every end point is shared by exactly two segments.
        let key = |p: (f64, f64)| ((p.0 * 1e9).round() as i64, (p.1 * 1e9).round() as i64);
        let mut ends: Vec<_> = segs.iter().flat_map(|s| [key(s[0]), key(s[1])]).collect();
        ends.sort_unstable();
        for w in ends.chunks(2) {
            assert_eq!(w[0], w[1]);
        }
    }

    #[test]
    fn view_keeps_the_front_half_of_a_sphere() {
        let m = sphere(2.0);
        let x = pts(&m);
        let all: std::collections::BTreeSet<(u32, u32)> = m
            .triangles
            .iter()
            .flat_map(|t| (0..3).map(move |e| (t[e].min(t[(e + 1) % 3]), t[e].max(t[(e + 1) % 3]))))
            .collect();
        for (alpha, beta) in [(0.0, 0.0), (70.0, 20.0), (90.0, 45.0)] {
            let v = view_segments(&x, &m.triangles, alpha, beta);
            let frac = v.len() as f64 / all.len() as f64;
            assert!((0.45..0.6).contains(&frac), "{alpha} {beta}: {frac}");
            // Projection is orthographic and a rotation: every point stays within r = 2.
            for s in &v {
                for &(u, w) in s {
                    assert!(u.hypot(w) <= 2.0 + 1e-9);
                }
            }
        }
        // α = β = 0 looks down the z axis from +z: the visible edges are those of the
        // triangles whose outward normal has a positive z.
        let v = view_segments(&x, &m.triangles, 0.0, 0.0);
        let front: std::collections::BTreeSet<(u32, u32)> = m
            .triangles
            .iter()
            .filter(|t| {
                let [a, b, c] = t.map(|i| x[i as usize]);
                (b - a).cross(&(c - a)).z > 0.0
            })
            .flat_map(|t| (0..3).map(move |e| (t[e].min(t[(e + 1) % 3]), t[e].max(t[(e + 1) % 3]))))
            .collect();
        assert_eq!(v.len(), front.len());
        for (s, &(a, b)) in v.iter().zip(&front) {
            assert_eq!(s[0], (x[a as usize].x, x[a as usize].y));
            assert_eq!(s[1], (x[b as usize].x, x[b as usize].y));
        }
    }

    #[test]
    fn section_plot_draws_both_surfaces() {
        let m = sphere(2.0);
        let rest = pts(&m);
        let moved: Vec<V3> = rest
            .iter()
            .map(|p| p * 0.7 + V3::new(0.0, 0.0, 0.3))
            .collect();
        let (w, h) = (600, 400);
        let img = section_plot(&rest, &moved, &m.triangles, "t", w, h).unwrap();
        assert_eq!(img.len(), (w * h * 3) as usize);
        // Both panels (section on the left 2/5, wireframe on the right) show both surfaces.
        let count = |c: [u8; 3], right: bool| {
            img.chunks(3)
                .enumerate()
                .filter(|(k, p)| *p == c && ((*k as u32 % w) >= w * 2 / 5) == right)
                .count()
        };
        for right in [false, true] {
            let (red, grey) = (count([220, 30, 30], right), count([150, 150, 150], right));
            assert!(
                red > 300 && grey > 300,
                "right {right}: red {red}, grey {grey}"
            );
        }
        // The section's rings: the undeformed one reaches r = 2 mm, the deformed 1.4 mm.
        let segs = section_segments(&moved, &m.triangles);
        let rmax = segs
            .iter()
            .flatten()
            .map(|&(x, z)| x.hypot(z - 0.3))
            .fold(0.0, f64::max);
        assert!((rmax - 1.4).abs() < 1e-9, "{rmax}");
    }

    #[test]
    fn energy_plot_and_pvd() {
        let rows: Vec<FrameRow> = (0..50)
            .map(|k| {
                let t = k as f64;
                let ke = (t * 0.3).sin().powi(2);
                FrameRow {
                    frame: k,
                    time_ms: t,
                    kinetic_mj: ke,
                    elastic_mj: 1.0 - ke,
                    external_mj: 0.0,
                    total_mj: 1.0,
                    max_displacement_mm: 0.1 * t,
                }
            })
            .collect();
        let img = energy_plot(&rows, 500, 400).unwrap();
        assert_eq!(img.len(), 500 * 400 * 3);
        let kinetic = img.chunks(3).filter(|p| *p == [220, 50, 50]).count();
        assert!(kinetic > 100, "{kinetic}");
        let p = pvd(&[(0.0, "frames/a.vtu".into()), (1.5, "frames/b.vtu".into())]);
        assert_eq!(p.matches("<DataSet ").count(), 2);
        assert!(p.contains("timestep=\"1.5\"") && p.contains("file=\"frames/b.vtu\""));
    }
}
