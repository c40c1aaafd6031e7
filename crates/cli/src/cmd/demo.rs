//! `eyeforge demo --out DIR`: the whole pipeline on a generated phantom.

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::build::SurfaceSpec;
use eyeforge_pipeline::demo::DemoOptions;
use eyeforge_pipeline::mesh::MeshSpec;

use super::phantom::PhantomOpts;
use crate::progress::SegmentProgress;

/// `eyeforge demo` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// Longest surface triangle edge of the model's surfaces, mm.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "MM",
        default_value_t = 0.5
    )]
    max_edge_mm: f64,
    /// Leave out the model's surfaces (STL, OBJ, PLY per tissue under surfaces/).
    #[arg(long)]
    no_surfaces: bool,
    /// Global element size of the model's finite-element mesh (under mesh/), mm (thin layers
    /// get 3 elements through their thickness whatever the size: about 0.6 M tetrahedra and
    /// 140 MB of mesh files at 1 mm).
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "MM",
        default_value_t = 1.0
    )]
    mesh_size: f64,
    /// Leave out the finite-element mesh (mesh/: msh, vtu, inp, feb, STEP, quality.json).
    #[arg(long)]
    no_mesh: bool,
    #[command(flatten)]
    phantom: PhantomOpts,
}

/// Runs `eyeforge demo`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let mut progress = SegmentProgress::new(quiet);
    let opts = DemoOptions {
        surfaces: SurfaceSpec {
            max_edge_mm: a.max_edge_mm,
            formats: if !a.no_surfaces {
                SurfaceSpec::default().formats
            } else {
                Vec::new()
            },
        },
        mesh: (!a.no_mesh).then(|| MeshSpec {
            size: a.mesh_size,
            ..MeshSpec::default()
        }),
        force: a.force,
    };
    if let Some(m) = &opts.mesh {
        m.validate().map_err(|e| {
            eyeforge_pipeline::Error::Usage(e.to_string().replace("--size", "--mesh-size"))
        })?;
    }
    let report =
        eyeforge_pipeline::demo::run_demo_with(&a.phantom.params(), &a.out, &opts, &mut |ev| {
            progress.on_event(ev)
        })?;
    if !quiet {
        println!("| structure | Dice | mean boundary (px) | Hausdorff (px) | iterations |");
        println!("|---|---|---|---|---|");
        for s in &report.accuracy {
            println!(
                "| {} | {:.4} | {:.3} | {:.2} | {} |",
                s.name, s.dice, s.mean_boundary_px, s.hausdorff_px, s.iterations
            );
        }
        match &report.model {
            Err(e) => {
                println!("written to {}", a.out.display());
                eprintln!(
                    "warning: the model stage failed on this phantom (see model_error.txt): {e}"
                );
            }
            Ok(dm) => {
                let m = &dm.model_accuracy;
                println!();
                println!(
                    "model: scale {} px/mm (truth {}, error {}), axis angle error {}°, offset {} px",
                    fmt(m.px_per_mm, 4),
                    m.truth_px_per_mm,
                    pct(m.px_per_mm_relative_error),
                    fmt(m.axis_angle_error_deg, 3),
                    fmt(m.axis_offset_px, 2)
                );
                println!("| measurement | model (mm) | truth (mm) | error | within tolerance |");
                println!("|---|---|---|---|---|");
                for r in &m.measurements {
                    println!(
                        "| {} | {} | {:.4} | {} | {} |",
                        r.name,
                        fmt(r.model, 4),
                        r.truth,
                        pct(r.relative_error),
                        if r.within_tolerance { "yes" } else { "no" }
                    );
                }
                println!("| tissue | region Dice | half A | half B | required |");
                println!("|---|---|---|---|---|");
                for r in &m.region_dice {
                    println!(
                        "| {} | {:.4} | {:.4} | {:.4} | {}{} |",
                        r.tissue,
                        r.dice,
                        r.dice_half_a,
                        r.dice_half_b,
                        r.required,
                        if r.passed { "" } else { " (not met)" }
                    );
                }
                match &dm.mesh {
                    None => {}
                    Some(Ok(r)) => {
                        println!();
                        println!(
                            "mesh (mesh/): {} elements, {} nodes, {:.2} s",
                            r.mesh.num_elements(),
                            r.mesh.nodes.len(),
                            r.seconds_2d + r.seconds_3d
                        );
                        print!("{}", r.report.table());
                    }
                    Some(Err(e)) => eprintln!(
                        "warning: the mesh could not be made (see mesh/mesh_error.txt): {e}"
                    ),
                }
                println!(
                    "{} of {} measurements within tolerance; written to {}",
                    m.within_tolerance,
                    m.measurements.len(),
                    a.out.display()
                );
            }
        }
    }
    Ok(())
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{x:.digits$}"))
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "—".into(), |x| format!("{:+.2} %", 100.0 * x))
}
