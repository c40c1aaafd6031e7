//! `bench segment`: one production-mode segmentation of a large phantom, timed in fresh child
//! processes (`bench run-spec`) so that each one's peak resident memory (VmHWM) is the
//! segmentation's alone; the median wall time, the load time and the peak memory per pixel.

use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::segment::{plan_file, run, RunOptions};

use super::{median, peak_rss_bytes, LargePhantom};

pub(super) fn run_spec(spec: &std::path::Path) -> Result<()> {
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

pub(super) fn bench_segment(on: &LargePhantom, quiet: bool) -> Result<()> {
    let tmp = tempfile::tempdir()?;
    let (dir_path, t_gen) = on.write(tmp.path())?;
    let (size, px_per_mm, runs) = (on.size, on.px_per_mm, on.runs());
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
