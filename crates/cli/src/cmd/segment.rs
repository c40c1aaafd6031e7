//! `eyeforge segment SPEC.toml --out DIR`.

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::output::{write_segmentation, OutputDir, OutputRules};
use eyeforge_pipeline::segment::{plan_file, run, Event, RunOptions};

use crate::progress::SegmentProgress;

/// `eyeforge segment` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The segmentation spec (TOML; keys in docs/spec.md).
    spec: PathBuf,
    /// Output directory (contours.json, overlay.png, phi/ with --save-phi).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// Also write the final level-set function of every structure as phi/NAME.npy.
    #[arg(long)]
    save_phi: bool,
    /// Refuse images above this many pixels (default 200 million, or the spec's max_pixels).
    #[arg(long)]
    max_pixels: Option<u64>,
}

/// Runs `eyeforge segment`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let plan = plan_file(&a.spec, a.max_pixels)?;
    let rules = OutputRules::new("segment")
        .force(a.force)
        .input(&a.spec)
        .input(&plan.image_path);
    let dir = OutputDir::create(&a.out, &rules)?;
    if !quiet {
        for n in &plan.notes {
            eprintln!("note: {}: {n}", plan.image_path.display());
        }
    }
    let mut progress = SegmentProgress::new(quiet);
    let observer: &mut dyn FnMut(Event<'_>) -> Control = &mut |ev| progress.on_event(ev);
    let opts = RunOptions {
        keep_phi: a.save_phi,
        ..RunOptions::default()
    };
    let mut seg = run(&plan, &opts, observer)?;
    // The zones placed in the model's frame, by the default model spec at the spec's scale.
    eyeforge_pipeline::refine::run(&mut seg, &plan, None, None, observer);
    let rgb = plan.image.to_rgb8();
    write_segmentation(&dir, "", &rgb, &seg)?;
    let out = dir.commit()?;
    if !quiet {
        for s in &seg.structures {
            println!(
                "{:<14} {:>9.0} px  {:>5} it  {:?}  {} contour(s)",
                s.name,
                s.area_px,
                s.iterations,
                s.stopped_by,
                s.contours.len()
            );
        }
        println!("written to {}", out.display());
    }
    for s in &seg.structures {
        for w in &s.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(())
}
