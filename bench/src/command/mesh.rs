//! `bench mesh`: the 2D mesh and 3D revolution of a model at several sizes, each run in a
//! fresh child process (`bench run-mesh`): median times, elements, quality and peak memory;
//! beside them Gmsh and TetGen, their knobs tuned to eyeforge's element count (equal work).

use std::path::PathBuf;
use std::process::Command;

use anyhow::{bail, Context, Result};

use super::{median, peak_rss_bytes};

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

pub(super) fn run_mesh(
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
pub(super) fn bench_mesh(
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
