//! `eyeforge simulate [MODEL.json | SURFACE.stl/obj/ply] --out DIR`: mass-spring deformation of
//! a tissue surface (Dai et al. 2010, Eq. 17) under the loads of a scenario.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::sim::IntegratorKind;
use eyeforge_pipeline::simulate::{simulate, SimulateRequest};

/// `eyeforge simulate` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model.json (its --tissue is revolved and simplified) or a closed surface file
    /// (.stl, .obj, .ply).
    input: PathBuf,
    /// Tissue of the model.json [default: lens].
    #[arg(long)]
    tissue: Option<String>,
    /// Simplify to exactly this many vertices (0: keep the surface) [default: 420].
    #[arg(long, value_name = "N")]
    target_vertices: Option<usize>,
    /// Longest edge when revolving the model's surface before simplification, mm [default: 0.15,
    /// or finer (0.8× at a time) until the surface has more than 4× the target vertices].
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    max_edge_mm: Option<f64>,
    /// Integrator [default: verlet].
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(
        ["verlet", "symplectic", "implicit", "static"]))]
    integrator: Option<String>,
    /// Time step, ms [default: 0.1; static: duration / frames].
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    dt: Option<f64>,
    /// Simulated time, ms [default: 100].
    #[arg(long, value_name = "MS", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Output frames after the initial one [default: 50].
    #[arg(long, value_name = "N")]
    frames: Option<usize>,
    /// Scenario TOML ([surface], [material], [run], [[load]]); flags override it.
    #[arg(long, value_name = "FILE.toml")]
    scenario: Option<PathBuf>,
    /// A load as an inline TOML table, repeatable, e.g.
    /// '{kind = "pull", region = {anterior_pole = true}, force_n = [0, 0, -1e-4], ramp_ms = 20}'.
    /// Kinds: fix, pull, pressure, drag, gravity. Without any load (here or in the scenario):
    /// equator fixed, anterior cap pressed with 0.01 kPa, posterior pole pulled with 10 uN.
    #[arg(long = "load", value_name = "TOML")]
    loads: Vec<String>,
    /// Sub-step the explicit integrators when --dt exceeds their stable step (otherwise refused).
    #[arg(long)]
    substep: bool,
    /// Output directory (simulation.pvd, frames/, energy.csv, energy.png, section.png, summary.json).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
}

/// Runs `eyeforge simulate`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let integrator = match &a.integrator {
        Some(s) => Some(
            s.parse::<IntegratorKind>()
                .map_err(|e| eyeforge_pipeline::Error::Usage(format!("--integrator: {e}")))?,
        ),
        None => None,
    };
    let req = SimulateRequest {
        input: a.input,
        tissue: a.tissue,
        target_vertices: a.target_vertices,
        max_edge_mm: a.max_edge_mm,
        integrator,
        dt_ms: a.dt,
        duration_ms: a.duration,
        frames: a.frames,
        scenario: a.scenario,
        loads: a.loads,
        substep: a.substep,
        out: a.out.clone(),
        force: a.force,
    };
    let bar = if !quiet && std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(0)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let s = simulate(&req, &mut |k, n| {
        bar.set_length(n);
        bar.set_position(k);
    });
    bar.finish_and_clear();
    let s = s?;
    if !quiet {
        if let Some(simp) = &s.simplification {
            println!(
                "simplified {} -> {} vertices, {} -> {} triangles (closed, manifold); Hausdorff {:.4} mm (sampled every {:.3} mm); volume {:.3} -> {:.3} mm3",
                simp.report.vertices_before,
                simp.report.vertices,
                simp.report.triangles_before,
                simp.report.triangles,
                simp.hausdorff_mm,
                simp.hausdorff_spacing_mm,
                simp.volume_before_mm3,
                simp.volume_mm3
            );
        }
        println!(
            "{} vertices, {} springs, mass {:.4e} g, k {:.3e}..{:.3e} N/mm, {} constrained",
            s.vertices,
            s.structural_springs + s.bending_springs,
            s.mass_g,
            s.stiffness_n_per_mm[0],
            s.stiffness_n_per_mm[1],
            s.constrained_vertices
        );
        if let Some(st) = s.stable_dt_ms {
            println!(
                "stable explicit step {st:.4} ms (omega_max {:.3} rad/ms); dt {} ms in {} sub-step(s)",
                s.omega_max_per_ms, s.dt_ms, s.substeps
            );
        }
        println!(
            "{}: {} steps, {:.3} ms simulated in {:.3} s ({:.3}x real time); max displacement {:.4} mm; {} frames written to {}",
            s.integrator,
            s.steps,
            s.simulated_ms,
            s.stepping_seconds,
            s.real_time_factor,
            s.final_max_displacement_mm,
            s.frames_written,
            a.out.display()
        );
    }
    Ok(())
}
