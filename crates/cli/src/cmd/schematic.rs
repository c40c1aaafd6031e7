//! `eyeforge schematic --model NAME [--axial-length MM] --out DIR`: a complete model of a
//! published schematic eye.

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::build::{write_schematic, SurfaceSpec};
use eyeforge_pipeline::model::SchematicEye;
use eyeforge_pipeline::output::OutputRules;

/// `eyeforge schematic` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The schematic eye.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(
        ["gullstrand", "navarro", "liou-brennan", "atchison", "arizona"]))]
    model: String,
    /// Outer axial length (corneal apex to the outer posterior sclera), mm; the vitreous
    /// chamber is lengthened or shortened to reach it.
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    axial_length: Option<f64>,
    /// Longest surface triangle edge, mm.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "MM",
        default_value_t = 0.2
    )]
    max_edge_mm: f64,
    /// Output directory (model.json, surfaces/, section.png, report.html).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
}

/// Runs `eyeforge schematic`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let eye: SchematicEye = a
        .model
        .parse()
        .map_err(|e| eyeforge_pipeline::Error::Usage(format!("--model: {e}")))?;
    let spec = SurfaceSpec {
        max_edge_mm: a.max_edge_mm,
        ..SurfaceSpec::default()
    };
    if !(a.max_edge_mm.is_finite() && a.max_edge_mm > 0.0) {
        return Err(eyeforge_pipeline::Error::Usage(format!(
            "--max-edge-mm {}: must be a positive number of millimetres",
            a.max_edge_mm
        ))
        .into());
    }
    let (model, files) = write_schematic(
        eye,
        a.axial_length,
        &spec,
        &a.out,
        &OutputRules::new("schematic").force(a.force),
    )?;
    if !quiet {
        for (name, v) in model.measurements.entries() {
            if let Some(v) = v {
                println!("{name:<28} {v:>9.4} mm");
            }
        }
        let tri: usize = files.iter().map(|f| f.triangles).sum();
        println!(
            "{} schematic eye: {} tissues, {} surface triangles; written to {}",
            eye.name(),
            model.tissues.len(),
            tri,
            a.out.display()
        );
    }
    Ok(())
}
