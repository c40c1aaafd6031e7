//! `eyeforge init IMAGE --out SPEC.toml`: a build spec proposed from the image alone.

use std::path::PathBuf;

use anyhow::Result;

/// `eyeforge init` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The slice image (PNG, JPEG, TIFF, BMP, WebP).
    image: PathBuf,
    /// The spec to write; `init.png` (the proposed regions and axis) is written beside it.
    #[arg(long, default_value = "spec.toml")]
    out: PathBuf,
    /// Pixels per millimetre, when known (default: estimated from the globe's size, 24 mm).
    #[arg(allow_negative_numbers = true, long, value_name = "S")]
    px_per_mm: Option<f64>,
    /// Replace an existing spec and init.png.
    #[arg(long)]
    force: bool,
}

/// Runs `eyeforge init`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let auto = eyeforge_pipeline::init::write_init(&a.image, &a.out, a.px_per_mm, a.force)?;
    if !quiet {
        for n in &auto.notes {
            println!("{n}");
        }
        for s in &auto.structures {
            println!(
                "{:<14} {} region(s), {}, channel {} (contrast {:.1})",
                s.name,
                s.polygons.len(),
                match s.evolve {
                    eyeforge_pipeline::spec::Evolve::Grow => "grow",
                    eyeforge_pipeline::spec::Evolve::Shrink => "shrink",
                },
                s.channel,
                s.contrast
            );
        }
        println!(
            "written {} and init.png; run: eyeforge build {} --out build",
            a.out.display(),
            a.out.display()
        );
    }
    Ok(())
}
