//! `bench init`: the automatic initialisation and the whole build from it on a large phantom
//! (issue 19's speed targets: the initialisation ≤ 1 s and `build` from `init = "auto"` ≤ 5 s
//! on a 4096² slice). Each timed run is a fresh child process: `bench run-init` for the
//! initialisation alone (the image decoded first, outside the timing), `eyeforge init` and
//! `eyeforge build` as a user runs them, timed from outside.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};

use super::{median, LargePhantom};

/// The child of `bench init`: decodes `image`, then times [`eyeforge_pipeline::init::auto_init`]
/// alone, and prints both times as a JSON line.
pub(super) fn run_init(image: &Path) -> Result<()> {
    let t0 = Instant::now();
    let (img, _) = eyeforge_pipeline::imageio::load_noted(
        image,
        &eyeforge_pipeline::imageio::LoadOptions::default(),
    )?;
    let t_load = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let auto = eyeforge_pipeline::init::auto_init(&img, None)
        .map_err(|e| anyhow::anyhow!("{}: {e}", image.display()))?;
    let t_init = t1.elapsed().as_secs_f64();
    println!(
        "{{\"load_seconds\":{t_load:.4},\"init_seconds\":{t_init:.4},\"structures\":{}}}",
        auto.structures.len()
    );
    Ok(())
}

/// Runs `exe args…` in `dir` and returns its wall time, failing with its stderr.
fn timed(exe: &Path, dir: &Path, args: &[&str]) -> Result<(f64, Vec<u8>)> {
    let t0 = Instant::now();
    let out = Command::new(exe)
        .args(args)
        .current_dir(dir)
        .output()
        .with_context(|| format!("running {args:?}"))?;
    let secs = t0.elapsed().as_secs_f64();
    if !out.status.success() {
        bail!(
            "{args:?} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok((secs, out.stdout))
}

pub(super) fn bench_init(on: &LargePhantom, quiet: bool) -> Result<()> {
    let tmp = tempfile::tempdir()?;
    // The phantom of `bench segment`.
    let (dir_path, _) = on.write(tmp.path())?;
    let (size, px_per_mm, runs) = (on.size, on.px_per_mm, on.runs());
    // A spec a user writes who draws nothing: the image, the scale left to the initialisation.
    std::fs::write(dir_path.join("auto.toml"), "image = \"slice.png\"\n")?;
    if !quiet {
        eprintln!("phantom {size}×{size} at {px_per_mm} px/mm written; timing {runs} run(s)…");
    }
    let exe = std::env::current_exe()?;
    let (mut load, mut init, mut cli_init, mut build) = (vec![], vec![], vec![], vec![]);
    for _ in 0..runs {
        let (_, out) = timed(&exe, &dir_path, &["bench", "run-init", "slice.png"])?;
        let v: serde_json::Value =
            serde_json::from_slice(&out).context("reading the child's report")?;
        load.push(v["load_seconds"].as_f64().unwrap_or(f64::NAN));
        init.push(v["init_seconds"].as_f64().unwrap_or(f64::NAN));
        let (t, _) = timed(
            &exe,
            &dir_path,
            &["init", "slice.png", "--out", "init.toml", "--force", "-q"],
        )?;
        cli_init.push(t);
        let (t, _) = timed(
            &exe,
            &dir_path,
            &["build", "auto.toml", "--out", "build", "--force", "-q"],
        )?;
        build.push(t);
    }
    println!("| quantity | median of {runs} | target |");
    println!("|---|---|---|");
    println!("| image | {size}×{size} px, {px_per_mm} px/mm | |");
    println!("| image decode (PNG) | {:.3} s | |", median(&mut load));
    println!(
        "| automatic initialisation (`auto_init`, the image decoded) | {:.3} s | ≤ 1 s |",
        median(&mut init)
    );
    println!(
        "| `eyeforge init` (decode, initialisation, spec and init.png written) | {:.3} s | |",
        median(&mut cli_init)
    );
    println!(
        "| `eyeforge build` from `init = \"auto\"` (decode to the model and its outputs) | {:.3} s | ≤ 5 s |",
        median(&mut build)
    );
    Ok(())
}
