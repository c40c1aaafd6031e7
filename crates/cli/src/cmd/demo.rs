//! `eyeforge demo --out DIR`: the whole pipeline on a generated phantom.

use std::path::PathBuf;

use anyhow::Result;

use super::phantom::PhantomOpts;
use crate::progress::SegmentProgress;

/// `eyeforge demo` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "demo-out")]
    out: PathBuf,
    #[command(flatten)]
    phantom: PhantomOpts,
}

/// Runs `eyeforge demo`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let mut progress = SegmentProgress::new(quiet);
    let report = eyeforge_pipeline::demo::run_demo(&a.phantom.params(), &a.out, &mut |ev| {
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
        println!("written to {}", a.out.display());
    }
    Ok(())
}
