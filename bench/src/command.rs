//! `eyeforge bench`: speed and accuracy tables (never timed tests).
//!
//! * `bench segment` — a full production-mode segmentation of a large phantom (default
//!   4096×4096) with all structures: median wall time over runs and peak memory. The phantom is
//!   generated first; each timed run happens in a fresh child process so that its peak
//!   resident memory (VmHWM) counts the segmentation alone.
//! * `bench mesh` — the 2D mesh and 3D revolution of the Navarro schematic eye (or any
//!   model.json) at several sizes: median times, elements, minimum dihedral angle, worst
//!   aspect ratio, volume error and peak memory (VmHWM of a fresh child per run).
//! * `bench accuracy` — segment phantoms over many seeds, both styles, poses, noise and damage
//!   with their own spec.toml, and print Dice / boundary distances per structure.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::output::{OutputDir, OutputRules};
use eyeforge_pipeline::phantom_gen::{Camera, Damage, PhantomParams, Style};
use eyeforge_pipeline::segment::{plan_file, run, RunOptions};

/// `eyeforge bench` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(clap::Subcommand, Debug)]
enum What {
    /// Full segmentation of a large phantom: wall time and peak memory.
    Segment {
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
    },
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
}

/// Runs `eyeforge bench`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    match a.what {
        What::Segment {
            size,
            px_per_mm,
            runs,
            keep,
        } => bench_segment(size, px_per_mm, runs.max(1), keep, quiet),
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

fn bench_model(model: &str) -> Result<(String, eyeforge_pipeline::model::Model)> {
    if model == "navarro" {
        let m = eyeforge_pipeline::model::schematic(
            eyeforge_pipeline::model::SchematicEye::Navarro,
            None,
        )?;
        return Ok(("navarro".into(), m));
    }
    let path = std::path::Path::new(model);
    let m = eyeforge_pipeline::mesh::read_model(path)?;
    let name = path
        .parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    Ok((name, m))
}

fn run_mesh(
    model: &str,
    size: f64,
    wedges: bool,
    order: usize,
    mesher: &str,
    (gmsh_size_factor, tetgen_volume): (f64, f64),
) -> Result<()> {
    let (case, m) = bench_model(model)?;
    let mut spec = eyeforge_pipeline::mesh::MeshSpec {
        size,
        wedges,
        order,
        // The estimate before meshing is conservative; the bench measures, not guards.
        max_elements: 60_000_000,
        gmsh_size_factor,
        ..Default::default()
    };
    if mesher == "tetgen" {
        let dir = tempfile::tempdir()?;
        let r = eyeforge_pipeline::tetgen::mesh_model_with_tetgen(
            &m,
            &spec,
            tetgen_volume,
            dir.path(),
            std::time::Duration::from_secs(3600),
        )?;
        let mut row = eyeforge_pipeline::mesh::bench_row(&case, "tetgen", &spec, &r);
        row.matched_by = tetgen_volume;
        println!("{}", serde_json::to_string(&row)?);
        return Ok(());
    }
    let mesher: eyeforge_pipeline::mesh::Mesher =
        mesher.parse().map_err(eyeforge_pipeline::Error::Usage)?;
    spec.mesher = mesher;
    let mut row = match mesher {
        eyeforge_pipeline::mesh::Mesher::Eyeforge => {
            let mut r = eyeforge_pipeline::mesh::bench_case(&case, &m, &spec)
                .map_err(|e| eyeforge_pipeline::Error::mesh(model, e))?;
            r.peak_rss_bytes = peak_rss_bytes().unwrap_or(0);
            r
        }
        eyeforge_pipeline::mesh::Mesher::Gmsh => {
            let dir = tempfile::tempdir()?;
            let r = eyeforge_pipeline::gmsh::mesh_with_gmsh(
                &m,
                std::path::Path::new(model),
                &spec,
                dir.path(),
                std::time::Duration::from_secs(3600),
            )?;
            // Gmsh's memory is that of its own process, not ours: not measured here.
            let mut row = eyeforge_pipeline::mesh::bench_row(&case, "gmsh", &spec, &r);
            row.matched_by = gmsh_size_factor;
            row
        }
    };
    row.mesher = format!("{mesher:?}").to_lowercase();
    println!("{}", serde_json::to_string(&row)?);
    Ok(())
}

/// One timed child run of `bench run-mesh`; its row.
fn child_row(
    exe: &std::path::Path,
    model_arg: &str,
    size: f64,
    order: usize,
    wedges: bool,
    mesher: &str,
    (factor, volume): (f64, f64),
) -> Result<eyeforge_pipeline::mesh::BenchRow> {
    let mut cmd = Command::new(exe);
    cmd.args(["bench", "run-mesh", "--model", model_arg, "--size"])
        .arg(size.to_string())
        .args(["--order", &order.to_string(), "--mesher", mesher])
        .args(["--gmsh-size-factor", &factor.to_string()])
        .args(["--tetgen-volume", &volume.to_string()]);
    if wedges {
        cmd.arg("--wedges");
    }
    let out = cmd.output().context("running the timed child process")?;
    if !out.status.success() {
        bail!(
            "timed {mesher} run failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    serde_json::from_slice(&out.stdout).context("reading the child's row")
}

/// Whether a peer is used: `off`, `on` (must be found), `auto` (when found).
fn peer_wanted(setting: &str, found: Result<()>, name: &str) -> Result<bool> {
    match (setting, found) {
        ("off", _) => Ok(false),
        (_, Ok(())) => Ok(true),
        ("on", Err(e)) => Err(e),
        (_, Err(e)) => {
            eprintln!("note: no side-by-side {name} rows: {e}");
            Ok(false)
        }
    }
}

/// Tries of a peer to come within [`MATCH_TOLERANCE`] of eyeforge's element count.
const MATCH_TRIES: usize = 4;
/// Relative element-count difference accepted as equal work.
const MATCH_TOLERANCE: f64 = 0.08;

#[allow(clippy::too_many_arguments)]
fn bench_mesh(
    sizes: &[f64],
    gmsh_sizes: Option<&[f64]>,
    model: &str,
    (runs, gmsh_runs): (usize, usize),
    (gmsh, tetgen): (&str, &str),
    wedges: bool,
    order: usize,
    json: Option<PathBuf>,
) -> Result<()> {
    use eyeforge_pipeline::mesh::{bench_table, BenchRow};
    let exe = std::env::current_exe()?;
    // The demo's model is built once, here, and handed to every timed child as a file.
    let demo_dir = tempfile::tempdir()?;
    let model_arg = if model == "demo" {
        let out = demo_dir.path().join("demo");
        eyeforge_pipeline::demo::run_demo(
            &eyeforge_pipeline::phantom_gen::PhantomParams::default(),
            &out,
            &mut |_| eyeforge_pipeline::levelset::Control::Continue,
        )?;
        let p = out.join("model.json");
        if !p.is_file() {
            bail!("the demo built no model (see {})", out.display());
        }
        p.display().to_string()
    } else {
        model.to_string()
    };
    let (_, parsed) = bench_model(&model_arg)?;
    let with_gmsh = peer_wanted(
        gmsh,
        eyeforge_pipeline::gmsh::find_gmsh(None)
            .map(|_| ())
            .map_err(Into::into),
        "Gmsh",
    )? && !wedges;
    let with_tetgen = peer_wanted(
        tetgen,
        eyeforge_pipeline::tetgen::find_tetgen()
            .map(|_| ())
            .map_err(Into::into),
        "TetGen",
    )? && !wedges;
    let total_volume: f64 = parsed.tissues.iter().map(|t| t.volume_mm3).sum();
    let mut rows = Vec::new();
    for &size in sizes {
        let peers_here = gmsh_sizes.is_none_or(|g| g.contains(&size));
        // eyeforge: the median of `runs`.
        let mut got: Vec<BenchRow> = Vec::new();
        for _ in 0..runs {
            got.push(child_row(
                &exe,
                &model_arg,
                size,
                order,
                wedges,
                "eyeforge",
                (1.0, 1.0),
            )?);
        }
        let med = |got: &[BenchRow], f: &dyn Fn(&BenchRow) -> f64| {
            let mut v: Vec<f64> = got.iter().map(f).collect();
            median(&mut v)
        };
        let mut row = got[0].clone();
        row.case = if model == "demo" {
            "demo".into()
        } else {
            row.case
        };
        row.seconds_2d = med(&got, &|r| r.seconds_2d);
        row.seconds_3d = med(&got, &|r| r.seconds_3d);
        row.elements_per_second_3d = row.elements as f64 / row.seconds_3d.max(1e-12);
        row.peak_rss_bytes = med(&got, &|r| r.peak_rss_bytes as f64) as u64;
        let target = row.elements as f64;
        let case = row.case.clone();
        eprintln!(
            "eyeforge {size} mm: {} elements, {:.3} s",
            row.elements,
            row.seconds_2d + row.seconds_3d
        );
        rows.push(row);
        if !peers_here {
            continue;
        }
        // Peers at eyeforge's element count: Gmsh by a factor on every size (elements go as
        // its inverse cube), TetGen by its volume bound (elements go as its inverse).
        let mut peers: Vec<(&str, f64)> = Vec::new();
        if with_gmsh {
            let spec = eyeforge_pipeline::mesh::MeshSpec {
                size,
                ..Default::default()
            };
            let (opt, _) = eyeforge_pipeline::gmsh::geo_options(&parsed, &spec);
            let est = eyeforge_pipeline::gmsh::estimate_tets(&parsed, &opt);
            peers.push(("gmsh", (est / target).cbrt()));
        }
        if with_tetgen {
            peers.push(("tetgen", 1.2 * total_volume / target));
        }
        for (peer, mut knob) in peers {
            let mut best: Option<BenchRow> = None;
            for _ in 0..MATCH_TRIES {
                let args = if peer == "gmsh" {
                    (knob, 1.0)
                } else {
                    (1.0, knob)
                };
                let r = child_row(&exe, &model_arg, size, order, false, peer, args)?;
                let ratio = r.elements as f64 / target;
                eprintln!(
                    "{peer} {size} mm ({} {knob:.4}): {} elements ({ratio:.3} of eyeforge's), {:.3} s",
                    if peer == "gmsh" { "size factor" } else { "volume bound" },
                    r.elements,
                    r.seconds_2d + r.seconds_3d
                );
                let closer = best
                    .as_ref()
                    .is_none_or(|b| (b.elements as f64 / target - 1.0).abs() > (ratio - 1.0).abs());
                if closer {
                    best = Some(r);
                }
                if (ratio - 1.0).abs() <= MATCH_TOLERANCE {
                    break;
                }
                knob *= if peer == "gmsh" { ratio.cbrt() } else { ratio };
            }
            let Some(mut r) = best else { continue };
            // Gmsh: the median of `gmsh_runs` at the matched factor.
            if peer == "gmsh" && gmsh_runs > 1 {
                let mut more = vec![r.clone()];
                for _ in 1..gmsh_runs {
                    more.push(child_row(
                        &exe,
                        &model_arg,
                        size,
                        order,
                        false,
                        peer,
                        (r.matched_by, 1.0),
                    )?);
                }
                r.seconds_2d = med(&more, &|x| x.seconds_2d);
                r.seconds_3d = med(&more, &|x| x.seconds_3d);
            }
            r.case = case.clone();
            r.elements_per_second_3d = r.elements as f64 / (r.seconds_2d + r.seconds_3d).max(1e-12);
            rows.push(r);
        }
    }
    println!(
        "eyeforge mesh benchmark ({} {}, order {order}; eyeforge: median of {runs} runs; peers at eyeforge's element count (within {:.0} %, else the closest of {MATCH_TRIES} tries), gmsh median of {gmsh_runs}; each in a fresh process, one thread for the peers):",
        model,
        if wedges { "wedges" } else { "tetrahedra" },
        100.0 * MATCH_TOLERANCE
    );
    print!("{}", bench_table(&rows));
    if let Some(p) = json {
        std::fs::write(&p, serde_json::to_vec_pretty(&rows)?)
            .with_context(|| p.display().to_string())?;
    }
    Ok(())
}

fn run_spec(spec: &std::path::Path) -> Result<()> {
    let t0 = Instant::now();
    let plan = plan_file(spec, None)?;
    let t_load = t0.elapsed().as_secs_f64();
    let go = &mut |_: eyeforge_pipeline::segment::Event<'_>| Control::Continue;
    let mut seg = run(&plan, &RunOptions::default(), go)?;
    eyeforge_pipeline::refine::run(&mut seg, &plan, None, None, go);
    let total = t0.elapsed().as_secs_f64();
    let per: Vec<String> = seg
        .structures
        .iter()
        .map(|s| {
            format!(
                "{{\"name\":\"{}\",\"seconds\":{:.4},\"iterations\":{}}}",
                s.name, s.seconds, s.iterations
            )
        })
        .collect();
    println!(
        "{{\"load_seconds\":{t_load:.4},\"total_seconds\":{total:.4},\"peak_rss\":{},\"pixels\":{},\"structures\":[{}]}}",
        peak_rss_bytes().unwrap_or(0),
        plan.image.pixel_count(),
        per.join(",")
    );
    Ok(())
}

fn score(phantom: &std::path::Path, seg: &std::path::Path) -> Result<()> {
    // A missing or malformed input is bad input (exit 2), named with what it should be.
    let read = |p: &PathBuf| std::fs::read(p).map_err(|e| eyeforge_pipeline::Error::read(p, e));
    let bad = |p: &PathBuf, what: &str, e: serde_json::Error| {
        eyeforge_pipeline::Error::Usage(format!("{}: not {what}: {e}", p.display()))
    };
    let tp = phantom.join("truth.json");
    let truth: eyeforge_pipeline::phantom_gen::Truth =
        serde_json::from_slice(&read(&tp)?).map_err(|e| bad(&tp, "a phantom's truth.json", e))?;
    let sp = seg.join("contours.json");
    let seg: eyeforge_pipeline::segment::Segmentation = serde_json::from_slice(&read(&sp)?)
        .map_err(|e| bad(&sp, "a segmentation's contours.json", e))?;
    let ph = eyeforge_pipeline::phantom::generate(&truth.params)?;
    println!("| structure | Dice | mean boundary (px) | Hausdorff (px) | iterations |");
    println!("|---|---|---|---|---|");
    for a in eyeforge_pipeline::phantom::accuracy(&ph, &seg) {
        println!(
            "| {} | {:.4} | {:.3} | {:.2} | {} |",
            a.name, a.dice, a.mean_boundary_px, a.hausdorff_px, a.iterations
        );
    }
    Ok(())
}

/// The median of `v` (NaN when empty).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn bench_segment(
    size: u32,
    px_per_mm: f64,
    runs: usize,
    keep: Option<PathBuf>,
    quiet: bool,
) -> Result<()> {
    let tmp = tempfile::tempdir()?;
    let dir_path = keep.unwrap_or_else(|| tmp.path().join("phantom"));
    let params = PhantomParams {
        seed: 7,
        size: Some((size, size)),
        px_per_mm,
        ..PhantomParams::default()
    };
    let t0 = Instant::now();
    let ph = eyeforge_pipeline::phantom::generate(&params)?;
    let t_gen = t0.elapsed().as_secs_f64();
    let dir = OutputDir::create(&dir_path, &OutputRules::new("phantom"))?;
    eyeforge_pipeline::phantom::write_phantom(&dir, "", &ph)?;
    let dir_path = dir.commit()?;
    drop(ph);
    if !quiet {
        eprintln!("phantom {size}×{size} at {px_per_mm} px/mm generated in {t_gen:.2} s; timing {runs} run(s)…");
    }
    let exe = std::env::current_exe()?;
    let mut totals = Vec::new();
    let mut loads = Vec::new();
    let mut rss = Vec::new();
    let mut last = serde_json::Value::Null;
    for _ in 0..runs {
        let out = Command::new(&exe)
            .args(["bench", "run-spec"])
            .arg(dir_path.join("spec.toml"))
            .output()
            .context("running the timed child process")?;
        if !out.status.success() {
            bail!(
                "timed run failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let v: serde_json::Value =
            serde_json::from_slice(&out.stdout).context("reading the child's report")?;
        totals.push(v["total_seconds"].as_f64().unwrap_or(f64::NAN));
        loads.push(v["load_seconds"].as_f64().unwrap_or(f64::NAN));
        rss.push(v["peak_rss"].as_f64().unwrap_or(f64::NAN));
        last = v;
    }
    let px = last["pixels"].as_f64().unwrap_or(1.0);
    let rss_med = median(&mut rss);
    println!("| quantity | value |");
    println!("|---|---|");
    println!(
        "| image | {size}×{size} px, {px_per_mm} px/mm, {} structures |",
        last["structures"].as_array().map_or(0, |a| a.len())
    );
    println!("| runs | {runs} (median reported) |");
    println!(
        "| wall time, load + segment all structures | {:.3} s |",
        median(&mut totals)
    );
    println!(
        "| of which image load + plan | {:.3} s |",
        median(&mut loads)
    );
    println!(
        "| peak resident memory | {:.0} MiB = {:.1} bytes/pixel |",
        rss_med / 1048576.0,
        rss_med / px
    );
    if let Some(arr) = last["structures"].as_array() {
        for s in arr {
            println!(
                "| structure {} (last run) | {:.3} s, {} it |",
                s["name"].as_str().unwrap_or("?"),
                s["seconds"].as_f64().unwrap_or(0.0),
                s["iterations"]
            );
        }
    }
    Ok(())
}

/// Truth halves whose Dice against each other reaches this are counted as a solid of
/// revolution in `bench model`'s region table.
const SYMMETRIC: f64 = 0.99;

/// The tissues whose shape a model measurement reads (its definitions: docs/spec.md).
fn measurement_tissues(name: &str) -> &'static [&'static str] {
    match name {
        "axial_length" | "equatorial_diameter" | "equatorial_circumference" => {
            &["cornea", "sclera"]
        }
        "central_corneal_thickness" | "cornea_anterior_radius" | "cornea_posterior_radius" => {
            &["cornea"]
        }
        "anterior_chamber_depth" => &["cornea", "lens"],
        "lens_thickness" | "lens_diameter" | "lens_anterior_radius" | "lens_posterior_radius" => {
            &["lens"]
        }
        "vitreous_depth" => &["lens", "sclera"],
        "pupil_diameter" => &["iris"],
        "sclera_thickness_equator" | "sclera_thickness_posterior" => &["sclera"],
        _ => &eyeforge_pipeline::model::TISSUES,
    }
}

/// Whether the phantom scored in `m` is a solid of revolution for the tissues that measurement
/// `name` reads: the two truth halves of each agree (Dice ≥ [`SYMMETRIC`]; no tilted lens, no
/// dented wall there).
fn truth_symmetric_for(m: &eyeforge_pipeline::model_accuracy::ModelAccuracy, name: &str) -> bool {
    let tissues = measurement_tissues(name);
    m.region_dice
        .iter()
        .filter(|d| tissues.contains(&d.tissue.as_str()))
        .all(|d| d.truth_halves_dice >= SYMMETRIC)
}

/// The phantom of accuracy-benchmark row `seed`. Up to [`TUNED_LOOK_SEEDS`] the two looks the
/// parameters were chosen on alternate (histology on even seeds, cryosection on odd, both from
/// a scanner); later seeds cycle through looks never tuned on: a gross photograph, then
/// histology, cryosection and gross from a phone. Damage follows the seed in every look.
pub fn accuracy_params(seed: u64, px_per_mm: f64) -> PhantomParams {
    let (style, camera) = if seed <= TUNED_LOOK_SEEDS {
        let style = if seed.is_multiple_of(2) {
            Style::Histology
        } else {
            Style::Cryosection
        };
        (style, Camera::Scanner)
    } else {
        match (seed - TUNED_LOOK_SEEDS - 1) % 4 {
            0 => (Style::Gross, Camera::Scanner),
            1 => (Style::Histology, Camera::Phone),
            2 => (Style::Cryosection, Camera::Phone),
            _ => (Style::Gross, Camera::Phone),
        }
    };
    PhantomParams {
        seed,
        px_per_mm,
        style,
        camera,
        damage: Damage {
            wall_deformation: seed.is_multiple_of(3),
            lens_tilt: seed % 3 == 1,
            lens_cracks: seed % 5 == 2,
            retina_fold: seed % 4 == 3,
        },
        jpeg_quality: (seed % 4 == 1).then_some(85),
        ..PhantomParams::default()
    }
}

/// `--init` of `bench accuracy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InitArg {
    /// From the image alone.
    Auto,
    /// The automatic regions with the tuned parameters.
    AutoTuned,
    /// What a person draws in a minute (a box, two small circles, strokes), with the
    /// parameters chosen from the image.
    Rough,
    /// The phantom's inset true outlines (an oracle).
    Oracle,
}

impl InitArg {
    /// The pipeline's mode.
    pub fn mode(self) -> eyeforge_pipeline::phantom::InitMode {
        use eyeforge_pipeline::phantom::InitMode as M;
        match self {
            InitArg::Auto => M::Auto,
            InitArg::AutoTuned => M::AutoTuned,
            InitArg::Rough => M::Rough,
            InitArg::Oracle => M::Oracle,
        }
    }
}

/// The scale method of `bench model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScaleArg {
    /// The equatorial circumference (Dai et al. Eq. 15–16), the demo's method.
    Circumference,
    /// The phantom's true px/mm, given.
    PxPerMm,
    /// The truth's axial length as the known length.
    AxialLength,
    /// The truth's equatorial diameter as the known length.
    VerticalDiameter,
}

impl ScaleArg {
    fn method(self) -> eyeforge_pipeline::model::ScaleMethod {
        use eyeforge_pipeline::model::ScaleMethod as M;
        match self {
            ScaleArg::Circumference => M::Circumference,
            ScaleArg::PxPerMm => M::PxPerMm,
            ScaleArg::AxialLength => M::AxialLength,
            ScaleArg::VerticalDiameter => M::VerticalDiameter,
        }
    }

    fn label(self) -> &'static str {
        match self {
            ScaleArg::Circumference => "circumference method",
            ScaleArg::PxPerMm => "given px_per_mm",
            ScaleArg::AxialLength => "axial-length method",
            ScaleArg::VerticalDiameter => "vertical-diameter method",
        }
    }
}

fn bench_model_accuracy(
    seeds: u64,
    px_per_mm: f64,
    json: Option<PathBuf>,
    scale: ScaleArg,
    init: InitArg,
) -> Result<()> {
    use eyeforge_pipeline::edge_fit::{edge_fit_measurements, EdgeFitMeasurement};
    use eyeforge_pipeline::model_accuracy::ModelAccuracy;
    let mut rows: Vec<(u64, Style, f64, ModelAccuracy)> = Vec::new();
    // The step fit at the true boundary of each phantom in `rows` (eyeforge_pipeline::edge_fit).
    let mut edges: Vec<Vec<EdgeFitMeasurement>> = Vec::new();
    let mut failed = Vec::new();
    for seed in 1..=seeds {
        let params = accuracy_params(seed, px_per_mm);
        let t0 = Instant::now();
        let scored = eyeforge_pipeline::phantom::generate(&params).and_then(|ph| {
            let (_, _, m) = eyeforge_pipeline::demo::score_generated_model_with(
                &ph,
                scale.method(),
                init.mode(),
            )?;
            Ok((ph, m))
        });
        match scored {
            Ok((ph, m)) => {
                rows.push((seed, params.style, t0.elapsed().as_secs_f64(), m));
                edges.push(edge_fit_measurements(&ph));
            }
            Err(e) => failed.push(format!("seed {seed}: {e}")),
        }
    }
    if rows.is_empty() {
        anyhow::bail!("no phantom gave a model: {}", failed.join("; "));
    }
    let maxabs = |f: &dyn Fn(&ModelAccuracy) -> Option<f64>| {
        rows.iter()
            .filter_map(|r| f(&r.3))
            .map(f64::abs)
            .fold(0.0, f64::max)
    };
    println!(
        "{} phantoms at {px_per_mm} px/mm (seeds 1–{seeds}, styles alternating, damage and JPEG as in `bench accuracy`; init {}){}",
        rows.len(),
        init.mode().name(),
        if failed.is_empty() {
            String::new()
        } else {
            format!("; no model for {}", failed.join("; "))
        }
    );
    println!("\n| frame | max over phantoms | target |\n|---|---|---|");
    println!(
        "| axis angle error | {:.3}° | ≤ 0.5° |",
        maxabs(&|m| m.axis_angle_error_deg)
    );
    println!(
        "| axis offset (apex and pole from the model's axis) | {:.2} px | ≤ 1 px |",
        maxabs(&|m| m.axis_offset_px)
    );
    println!(
        "| px_per_mm error ({}) | {:.2} % | ≤ 1 % |",
        scale.label(),
        100.0 * maxabs(&|m| m.px_per_mm_relative_error)
    );
    println!("\n| measurement | within tolerance | within tolerance where the truth halves of its tissues agree (Dice ≥ {SYMMETRIC}) | median \\|error\\| | max \\|error\\| | median \\|error\\| mm | tolerance (median) mm |\n|---|---|---|---|---|---|---|");
    let names: Vec<String> = rows[0]
        .3
        .measurements
        .iter()
        .map(|m| m.name.clone())
        .collect();
    let (mut ok_all, mut n_all) = (0, 0);
    for name in &names {
        let ms: Vec<_> = rows
            .iter()
            .filter_map(|r| r.3.measurements.iter().find(|m| &m.name == name))
            .collect();
        let ok = ms.iter().filter(|m| m.within_tolerance).count();
        // The phantoms whose truth is a solid of revolution for the tissues this measurement
        // reads (no tilted lens, no dented wall there).
        let sym: Vec<bool> = rows
            .iter()
            .filter_map(|r| {
                let m = r.3.measurements.iter().find(|m| &m.name == name)?;
                truth_symmetric_for(&r.3, name).then_some(m.within_tolerance)
            })
            .collect();
        let sym_cell = format!("{}/{}", sym.iter().filter(|&&b| b).count(), sym.len());
        let mut rel: Vec<f64> = ms
            .iter()
            .filter_map(|m| m.relative_error.map(|e| 100.0 * e.abs()))
            .collect();
        let mut mm: Vec<f64> = ms.iter().filter_map(|m| m.error_mm.map(f64::abs)).collect();
        let mut tol: Vec<f64> = ms.iter().map(|m| m.tolerance_mm).collect();
        ok_all += ok;
        n_all += ms.len();
        if rel.is_empty() {
            println!("| {name} | 0/{} | {sym_cell} | – | – | – | – |", ms.len());
            continue;
        }
        let max = rel.iter().copied().fold(0.0, f64::max);
        println!(
            "| {name} | {ok}/{} | {sym_cell} | {:.2} % | {max:.2} % | {:.4} | {:.4} |",
            ms.len(),
            median(&mut rel),
            median(&mut mm),
            median(&mut tol)
        );
    }
    println!(
        "\nwithin tolerance: {ok_all} of {n_all} ({:.0} %)",
        100.0 * ok_all as f64 / n_all.max(1) as f64
    );
    print_edge_fit_table(&rows, &edges);
    println!("\n| tissue | region Dice min | median | required | passing | passing where the truth halves agree (their Dice ≥ {SYMMETRIC}) | truth halves Dice min |\n|---|---|---|---|---|---|---|");
    let tissues: Vec<String> = rows[0]
        .3
        .region_dice
        .iter()
        .map(|d| d.tissue.clone())
        .collect();
    for t in &tissues {
        let ds: Vec<_> = rows
            .iter()
            .filter_map(|r| r.3.region_dice.iter().find(|d| &d.tissue == t))
            .collect();
        let mut v: Vec<f64> = ds.iter().map(|d| d.dice).collect();
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let sym: Vec<_> = ds
            .iter()
            .filter(|d| d.truth_halves_dice >= SYMMETRIC)
            .collect();
        let halves = ds
            .iter()
            .map(|d| d.truth_halves_dice)
            .fold(f64::INFINITY, f64::min);
        println!(
            "| {t} | {min:.3} | {:.3} | {} | {}/{} | {}/{} | {halves:.3} |",
            median(&mut v),
            ds[0].required,
            ds.iter().filter(|d| d.passed).count(),
            ds.len(),
            sym.iter().filter(|d| d.passed).count(),
            sym.len()
        );
    }
    phantom_rows_end(
        &rows,
        "generate + segment + build",
        "model_accuracy",
        |i, m| {
            let mut v = serde_json::json!(m);
            v["edge_fit"] = serde_json::json!(edges[i]);
            v
        },
        json,
    )
}

/// The second table of `bench model`: the model's within-tolerance counts beside those of a
/// step-edge fit started at the true boundary on the same images
/// ([`eyeforge_pipeline::edge_fit`]), for the measurements that read curvature or a thin wall.
fn print_edge_fit_table(
    rows: &[(
        u64,
        Style,
        f64,
        eyeforge_pipeline::model_accuracy::ModelAccuracy,
    )],
    edges: &[Vec<eyeforge_pipeline::edge_fit::EdgeFitMeasurement>],
) {
    println!("\nWhat the image allows: a step-edge fit started at the true boundary on the same images (the truth polygon's normals, ±3 px; docs/spec.md, \"Measurements\").\n");
    println!("| measurement | model within tolerance | step fit within tolerance | both, where the truth halves agree | step fit median \\|error\\| | step fit max \\|error\\| | edge scatter sd (median) px |\n|---|---|---|---|---|---|---|");
    let Some(first) = edges.first() else {
        return;
    };
    for name in first.iter().map(|e| e.name) {
        let (mut model_ok, mut fit_ok, mut n) = (0, 0, 0);
        let (mut sym_model, mut sym_fit, mut n_sym) = (0, 0, 0);
        let (mut err, mut scatter) = (Vec::new(), Vec::new());
        for (r, e) in rows.iter().zip(edges) {
            let (Some(m), Some(f)) = (
                r.3.measurements.iter().find(|m| m.name == name),
                e.iter().find(|f| f.name == name),
            ) else {
                continue;
            };
            n += 1;
            model_ok += usize::from(m.within_tolerance);
            fit_ok += usize::from(f.within_tolerance());
            if truth_symmetric_for(&r.3, name) {
                n_sym += 1;
                sym_model += usize::from(m.within_tolerance);
                sym_fit += usize::from(f.within_tolerance());
            }
            if let Some(v) = f.value {
                err.push(100.0 * (v - f.truth).abs() / f.truth.abs());
            }
            scatter.push(f.scatter_px);
        }
        let max = err.iter().copied().fold(0.0, f64::max);
        println!(
            "| {name} | {model_ok}/{n} | {fit_ok}/{n} | model {sym_model}/{n_sym}, step fit {sym_fit}/{n_sym} | {:.2} % | {max:.2} % | {:.2} |",
            if err.is_empty() { f64::NAN } else { median(&mut err) },
            median(&mut scatter)
        );
    }
}

fn bench_accuracy(
    seeds: u64,
    px_per_mm: f64,
    json: Option<PathBuf>,
    init: &[InitArg],
) -> Result<()> {
    let mut all = Vec::new();
    for (k, mode) in init.iter().map(|m| m.mode()).enumerate() {
        let mut rows = Vec::new();
        let mut failed = Vec::new();
        for seed in 1..=seeds {
            let params = accuracy_params(seed, px_per_mm);
            let t0 = Instant::now();
            match eyeforge_pipeline::phantom::segment_phantom_with(&params, mode) {
                Ok((_, acc)) => rows.push((seed, params.style, t0.elapsed().as_secs_f64(), acc)),
                Err(e) => failed.push(format!("seed {seed}: {e}")),
            }
        }
        if k > 0 {
            println!();
        }
        println!(
            "--init {}: {} of {seeds} phantoms segmented{}",
            mode.name(),
            rows.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(" (failed: {})", failed.join("; "))
            }
        );
        println!();
        accuracy_table(&rows);
        println!();
        subset_table(&rows);
        let mut secs: Vec<f64> = rows.iter().map(|r| r.2).collect();
        println!(
            "\nmedian time per phantom (generate + initialise + segment all structures): {:.2} s",
            median(&mut secs)
        );
        for (seed, style, s, acc) in rows {
            all.push(serde_json::json!({
                "init": mode.name(), "seed": seed, "style": format!("{style:?}"),
                "seconds": s, "structures": acc,
            }));
        }
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&all)?)
            .with_context(|| path.display().to_string())?;
    }
    Ok(())
}

/// One phantom of `bench accuracy`: seed, style, seconds, and each structure's accuracy.
type AccuracyRow = (
    u64,
    Style,
    f64,
    Vec<eyeforge_pipeline::phantom::StructureAccuracy>,
);

/// The structures `bench accuracy` scores, in its tables' order.
const SCORED: [&str; 5] = ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"];

/// Seeds up to this one are those the segmentation's parameters were chosen on; later seeds
/// are held out, and `bench accuracy` scores them apart (the any-slice issue §6).
pub const TUNING_SEEDS: u64 = 20;

/// Seeds up to this one have the looks the parameters were chosen on; later ones have looks
/// never tuned on ([`accuracy_params`]).
pub const TUNED_LOOK_SEEDS: u64 = 40;

/// The medians of `bench accuracy` per subset of `rows`: the tuning seeds, the held-out
/// seeds, and each look. Cells: Dice median / mean boundary distance median (px).
fn subset_table(rows: &[AccuracyRow]) {
    let names = SCORED;
    println!(
        "| subset | phantoms | {} |",
        names
            .map(|n| format!("{n} Dice / mean boundary px"))
            .join(" | ")
    );
    println!("|---|---|{}", "---|".repeat(names.len()));
    type Keep = fn(&AccuracyRow) -> bool;
    let subsets: [(String, Keep); 7] = [
        (format!("seeds 1–{TUNING_SEEDS} (tuned on)"), |r| {
            r.0 <= TUNING_SEEDS
        }),
        (
            format!(
                "seeds {}–{TUNED_LOOK_SEEDS} (held out, looks tuned on)",
                TUNING_SEEDS + 1
            ),
            |r| r.0 > TUNING_SEEDS && r.0 <= TUNED_LOOK_SEEDS,
        ),
        (
            format!("seeds {}+ (looks never tuned on)", TUNED_LOOK_SEEDS + 1),
            |r| r.0 > TUNED_LOOK_SEEDS,
        ),
        ("histology look, scanner".into(), |r| {
            r.1 == Style::Histology && accuracy_params(r.0, 20.0).camera == Camera::Scanner
        }),
        ("cryosection look, scanner".into(), |r| {
            r.1 == Style::Cryosection && accuracy_params(r.0, 20.0).camera == Camera::Scanner
        }),
        ("gross look (any camera)".into(), |r| r.1 == Style::Gross),
        ("phone camera (any look)".into(), |r| {
            accuracy_params(r.0, 20.0).camera == Camera::Phone
        }),
    ];
    for (label, keep) in subsets {
        let sub: Vec<_> = rows.iter().filter(|r| keep(r)).collect();
        if sub.is_empty() {
            continue;
        }
        let cells: Vec<String> = names
            .iter()
            .map(|name| {
                let (mut dice, mut mbd) = (Vec::new(), Vec::new());
                for a in sub
                    .iter()
                    .flat_map(|r| r.3.iter())
                    .filter(|a| a.name == *name)
                {
                    dice.push(a.dice);
                    mbd.push(a.mean_boundary_px);
                }
                if dice.is_empty() {
                    "–".into()
                } else {
                    format!("{:.3} / {:.2}", median(&mut dice), median(&mut mbd))
                }
            })
            .collect();
        println!("| {label} | {} | {} |", sub.len(), cells.join(" | "));
    }
}

/// The per-structure table of `bench accuracy` over `rows`.
fn accuracy_table(rows: &[AccuracyRow]) {
    let names = SCORED;
    println!("| structure | phantoms | Dice min | Dice median | mean boundary max (px) | mean boundary median (px) | Hausdorff max (px) | Hausdorff median (px) | signed offset min / median / max (px) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for name in names {
        let mut dice = Vec::new();
        let mut mbd = Vec::new();
        let mut hd = Vec::new();
        let mut off = Vec::new();
        for (_, _, _, acc) in rows {
            if let Some(a) = acc.iter().find(|a| a.name == name) {
                dice.push(a.dice);
                mbd.push(a.mean_boundary_px);
                hd.push(a.hausdorff_px);
                off.push(a.mean_offset_px);
            }
        }
        if dice.is_empty() {
            continue;
        }
        let min = dice.iter().copied().fold(f64::INFINITY, f64::min);
        let mmax = mbd.iter().copied().fold(0.0, f64::max);
        let hmax = hd.iter().copied().fold(0.0, f64::max);
        let omin = off.iter().copied().fold(f64::INFINITY, f64::min);
        let omax = off.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "| {name} | {} | {min:.4} | {:.4} | {mmax:.3} | {:.3} | {hmax:.2} | {:.2} | {omin:+.2} / {:+.2} / {omax:+.2} |",
            dice.len(),
            median(&mut dice),
            median(&mut mbd),
            median(&mut hd),
            median(&mut off)
        );
    }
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
