//! `eyeforge bench`: speed and accuracy tables (never timed tests).
//!
//! * `bench segment` — a full production-mode segmentation of a large phantom (default
//!   4096×4096) with all structures: median wall time over runs and peak memory. The phantom is
//!   generated first; each timed run happens in a fresh child process so that its peak
//!   resident memory (VmHWM) counts the segmentation alone.
//! * `bench init` — the automatic initialisation and `eyeforge init` and `eyeforge build` from
//!   `init = "auto"` on the same phantom: median times against issue 19's targets.
//! * `bench mesh` — the 2D mesh and 3D revolution of the Navarro schematic eye (or any
//!   model.json) at several sizes: median times, elements, minimum dihedral angle, worst
//!   aspect ratio, volume error and peak memory (VmHWM of a fresh child per run).
//! * `bench accuracy` — segment phantoms over many seeds, both styles, poses, noise and damage
//!   with their own spec.toml, and print Dice / boundary distances per structure.
//!
//! The code: this file holds the arguments, the dispatch and the shared helpers (peak memory,
//! medians, the end of a many-phantom table); `segment.rs` the segmentation's time and memory,
//! `mesh.rs` the meshing beside Gmsh and TetGen, `accuracy.rs` the segmentation's accuracy
//! (and `bench score`), `model.rs` the model's accuracy with its step-edge fit table.

mod accuracy;
mod init;
mod mesh;
mod model;
mod segment;

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use eyeforge_pipeline::phantom_gen::Style;

pub use accuracy::{accuracy_params, InitArg, TUNED_LOOK_SEEDS, TUNING_SEEDS};
pub use model::ScaleArg;

use accuracy::{bench_accuracy, score};
use init::{bench_init, run_init};
use mesh::{bench_mesh, run_mesh};
use model::bench_model_accuracy;
use segment::{bench_segment, run_spec};

/// `eyeforge bench` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand, Debug)]
enum What {
    /// Full segmentation of a large phantom: wall time and peak memory.
    Segment(LargePhantom),
    /// The automatic initialisation and the whole build from it on a large phantom: median
    /// times against the targets (init ≤ 1 s, build from `init = "auto"` ≤ 5 s on 4096²).
    Init(LargePhantom),
    /// Segmentation accuracy over many phantoms.
    Accuracy {
        /// Number of seeds (each alternates style, pose, damage).
        #[arg(long, default_value_t = 20)]
        seeds: u64,
        /// Phantom scale, px/mm.
        #[arg(allow_negative_numbers = true, long, default_value_t = 20.0)]
        px_per_mm: f64,
        /// Write the per-phantom rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Where the initial regions come from: `auto` (the image alone), `auto-tuned` (the
        /// automatic regions with the per-style tuned parameters) or `oracle` (the phantom's
        /// inset true outlines and tuned parameters, an upper reference). Repeat or
        /// comma-separate for a table per mode.
        #[arg(long, value_delimiter = ',', default_value = "auto")]
        init: Vec<InitArg>,
    },
    /// Model accuracy over many phantoms (issue 3 §8): the demo's model of each phantom (its
    /// spec, the circumference scale) against the truth: axis, scale, every measurement and
    /// every tissue's region Dice.
    Model {
        /// Number of seeds (each alternates style, pose, damage, as `bench accuracy`).
        #[arg(long, default_value_t = 20)]
        seeds: u64,
        /// Phantom scale, px/mm.
        #[arg(allow_negative_numbers = true, long, default_value_t = 20.0)]
        px_per_mm: f64,
        /// Write the per-phantom rows (model_accuracy.json of each) as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// How the model takes its scale: `circumference` (the demo's, from the truth's
        /// equatorial circumference), or `px-per-mm` (the phantom's true scale given, so that
        /// the region Dice and the measurements score the shapes without the scale's error),
        /// `axial-length` or `vertical-diameter` (the truth's value as the known length).
        #[arg(long, value_enum, default_value_t = ScaleArg::Circumference)]
        scale: ScaleArg,
        /// Where the segmentation's initial regions come from, as in `bench accuracy`: `auto`
        /// (the default: the image alone), `rough`, `auto-tuned` or `oracle` (the inset true
        /// outlines, an upper reference).
        #[arg(long, value_enum, default_value_t = InitArg::Auto)]
        init: InitArg,
    },
    /// Score a segmentation (contours.json) against the truth of the phantom it was run on.
    Score {
        /// Directory of `eyeforge phantom` (truth.json).
        #[arg(long)]
        phantom: PathBuf,
        /// Directory of `eyeforge segment` (contours.json).
        #[arg(long)]
        seg: PathBuf,
    },
    /// Meshing: the 2D CDT and the 3D revolution of a model at several sizes (time, elements,
    /// quality, peak memory of a fresh child process per run).
    Mesh {
        /// Global sizes, mm.
        #[arg(long, value_delimiter = ',', default_values_t = [1.0, 0.5, 0.25])]
        sizes: Vec<f64>,
        /// Model: `demo` (the model the demo builds from its default phantom), `navarro` (the
        /// schematic eye) or a model.json path.
        #[arg(long, default_value = "demo")]
        model: String,
        /// Timed runs per size (medians reported).
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Also mesh with Gmsh (same .geo sizes, thin-layer rule included) side by side:
        /// `auto` when gmsh is found (EYEFORGE_GMSH or PATH), `on`, `off`.
        #[arg(long, default_value = "auto", value_parser = clap::builder::PossibleValuesParser::new(["auto", "on", "off"]))]
        gmsh: String,
        /// Timed Gmsh runs per size (medians reported).
        #[arg(long, default_value_t = 1)]
        gmsh_runs: usize,
        /// Also mesh eyeforge's boundary surface with TetGen (-pq1.414/10, the volume bound
        /// set for the same element count): `auto` when tetgen is found (EYEFORGE_TETGEN or
        /// PATH), `on`, `off`.
        #[arg(long, default_value = "auto", value_parser = clap::builder::PossibleValuesParser::new(["auto", "on", "off"]))]
        tetgen: String,
        /// Sizes meshed by the peers (Gmsh, TetGen) too (default: all of --sizes; Gmsh takes
        /// minutes per size on the demo model).
        #[arg(long, value_delimiter = ',')]
        gmsh_sizes: Option<Vec<f64>>,
        /// 3D element type.
        #[arg(long, default_value = "tet", value_parser = clap::builder::PossibleValuesParser::new(["tet", "wedge"]))]
        elements: String,
        /// Polynomial order.
        #[arg(long, default_value_t = 1)]
        order: usize,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// (internal) Mesh one case in this process and print its bench row as JSON.
    #[command(hide = true)]
    RunMesh {
        /// `navarro` or a model.json path.
        #[arg(long)]
        model: String,
        /// Global size, mm.
        #[arg(allow_negative_numbers = true, long)]
        size: f64,
        /// Wedges instead of tetrahedra.
        #[arg(long)]
        wedges: bool,
        /// Polynomial order.
        #[arg(long, default_value_t = 1)]
        order: usize,
        /// `eyeforge`, `gmsh` or `tetgen` (on the boundary surface of eyeforge's mesh).
        #[arg(long, default_value = "eyeforge")]
        mesher: String,
        /// Gmsh: every size times this.
        #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
        gmsh_size_factor: f64,
        /// TetGen: the volume bound, mm³.
        #[arg(allow_negative_numbers = true, long, default_value_t = 1.0)]
        tetgen_volume: f64,
    },
    /// Mass-spring simulation: steps/s and real-time factor per integrator (420-vertex lens and
    /// a large lens surface, 1 ms step).
    Simulate {
        /// Timed runs (the median is reported).
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Vertices of the large surface (0: skip it).
        #[arg(long, default_value_t = 100_000)]
        big: usize,
        /// Time only these integrators (comma-separated; default all).
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// Skip the 420-vertex lens.
        #[arg(long)]
        big_only: bool,
        /// Simplify the large surface from a revolution with more than this many times its
        /// vertices (1: from the first revolution finer than it, whose 792 angular segments,
        /// those of the whole eye, leave thin slivers near the axis).
        #[arg(allow_negative_numbers = true, long, default_value_t = 4.0)]
        big_oversample: f64,
        /// Relative CG tolerance of the implicit and static solvers.
        #[arg(allow_negative_numbers = true, long, default_value_t = eyeforge_pipeline::sim::SimOptions::default().cg_tolerance)]
        cg_tolerance: f64,
        /// CG preconditioner: auto, multigrid or block-jacobi.
        #[arg(long, default_value = "auto")]
        preconditioner: String,
        /// Also time the explicit integrators of the small surface with selective mass scaling
        /// to this stable step, ms (0: not).
        #[arg(allow_negative_numbers = true, long, default_value_t = 0.5)]
        mass_scale_dt: f64,
    },
    /// (internal) Time one segmentation of SPEC in this process and print a JSON line.
    #[command(hide = true)]
    RunSpec {
        /// The spec.
        spec: PathBuf,
    },
    /// (internal) Time the automatic initialisation of IMAGE in this process and print a JSON
    /// line.
    #[command(hide = true)]
    RunInit {
        /// The image.
        image: PathBuf,
    },
}

/// The large phantom that `bench segment` and `bench init` time their runs on, and how many.
#[derive(clap::Args, Debug)]
struct LargePhantom {
    /// Image side in pixels.
    #[arg(long, default_value_t = 4096)]
    size: u32,
    /// Phantom scale, px/mm.
    #[arg(allow_negative_numbers = true, long, default_value_t = 60.0)]
    px_per_mm: f64,
    /// Timed runs (the median is reported).
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Where to keep the phantom (default: a temporary directory).
    #[arg(long)]
    keep: Option<PathBuf>,
}

impl LargePhantom {
    /// At least one run.
    fn runs(&self) -> usize {
        self.runs.max(1)
    }

    /// Generates the phantom (seed 7, the default look) and writes it as `eyeforge phantom`
    /// does, into `keep` or under `tmp`; returns its directory and the generation time, s.
    fn write(&self, tmp: &std::path::Path) -> Result<(PathBuf, f64)> {
        use eyeforge_pipeline::output::{OutputDir, OutputRules};
        let dir_path = self.keep.clone().unwrap_or_else(|| tmp.join("phantom"));
        let params = eyeforge_pipeline::phantom_gen::PhantomParams {
            seed: 7,
            size: Some((self.size, self.size)),
            px_per_mm: self.px_per_mm,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let ph = eyeforge_pipeline::phantom::generate(&params)?;
        let t_gen = t0.elapsed().as_secs_f64();
        let dir = OutputDir::create(&dir_path, &OutputRules::new("phantom"))?;
        eyeforge_pipeline::phantom::write_phantom(&dir, "", &ph)?;
        Ok((dir.commit()?, t_gen))
    }
}

/// Runs `eyeforge bench`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    match a.what {
        What::Segment(on) => bench_segment(&on, quiet),
        What::Accuracy {
            init,
            seeds,
            px_per_mm,
            json,
        } => bench_accuracy(seeds, px_per_mm, json, &init),
        What::Model {
            seeds,
            px_per_mm,
            json,
            scale,
            init,
        } => bench_model_accuracy(seeds, px_per_mm, json, scale, init),
        What::RunSpec { spec } => run_spec(&spec),
        What::RunInit { image } => run_init(&image),
        What::Init(on) => bench_init(&on, quiet),
        What::Mesh {
            sizes,
            model,
            runs,
            gmsh,
            gmsh_runs,
            tetgen,
            gmsh_sizes,
            elements,
            order,
            json,
        } => bench_mesh(
            &sizes,
            gmsh_sizes.as_deref(),
            &model,
            (runs.max(1), gmsh_runs.max(1)),
            (&gmsh, &tetgen),
            elements == "wedge",
            order,
            json,
        ),
        What::RunMesh {
            model,
            size,
            wedges,
            order,
            mesher,
            gmsh_size_factor,
            tetgen_volume,
        } => run_mesh(
            &model,
            size,
            wedges,
            order,
            &mesher,
            (gmsh_size_factor, tetgen_volume),
        ),
        What::Simulate {
            runs,
            big,
            only,
            big_only,
            big_oversample,
            cg_tolerance,
            preconditioner,
            mass_scale_dt,
        } => {
            use eyeforge_pipeline::sim::Preconditioner;
            let pc = match preconditioner.as_str() {
                "auto" => Preconditioner::Auto,
                "multigrid" => Preconditioner::Multigrid,
                "block-jacobi" => Preconditioner::BlockJacobi,
                other => {
                    bail!("--preconditioner {other}: expected auto, multigrid or block-jacobi")
                }
            };
            crate::simulate::bench_simulate(
                runs.max(1),
                big,
                &only,
                big_only,
                big_oversample,
                cg_tolerance,
                pc,
                mass_scale_dt,
                quiet,
            )
        }
        What::Score { phantom, seg } => score(&phantom, &seg),
    }
}

fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The median of `v` (NaN when empty).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The end of a many-phantom benchmark: the median time per phantom, and the rows
/// `(seed, style, seconds, result)` as JSON under `key` when asked.
fn phantom_rows_end<T>(
    rows: &[(u64, Style, f64, T)],
    what: &str,
    key: &str,
    to_json: impl Fn(usize, &T) -> serde_json::Value,
    json: Option<PathBuf>,
) -> Result<()> {
    let mut secs: Vec<f64> = rows.iter().map(|r| r.2).collect();
    println!(
        "\nmedian time per phantom ({what}): {:.2} s",
        median(&mut secs)
    );
    if let Some(path) = json {
        let v: Vec<_> = rows
            .iter()
            .enumerate()
            .map(|(i, (seed, style, s, r))| {
                let mut row =
                    serde_json::json!({"seed": seed, "style": format!("{style:?}"), "seconds": s});
                row[key] = to_json(i, r);
                row
            })
            .collect();
        std::fs::write(&path, serde_json::to_string_pretty(&v)?)
            .with_context(|| path.display().to_string())?;
    }
    Ok(())
}
