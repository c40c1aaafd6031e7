//! `eyeforge build SPEC.toml --out DIR`: segmentation, then the model, surfaces, figures and
//! report, into one output directory.

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::build::{plan_file, run, write_build};
use eyeforge_pipeline::figures::ImageView;
use eyeforge_pipeline::mesh::{mesh_model, write_mesh_files, MeshSpec};
use eyeforge_pipeline::output::{OutputDir, OutputRules};
use eyeforge_pipeline::segment::RunOptions;

use crate::progress::SegmentProgress;

/// `eyeforge build` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The build spec: a segmentation spec plus [model], [axis], [scale], [tissue.X],
    /// features and [surfaces] (keys in docs/spec.md).
    spec: PathBuf,
    /// Output directory (segmentation/, model.json, surfaces/, figures, report.html).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// Longest surface triangle edge in mm (default: the spec's [surfaces] max_edge_mm, 0.2).
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    max_edge_mm: Option<f64>,
    /// Also write the final level-set function of every structure as segmentation/phi/NAME.npy.
    #[arg(long)]
    save_phi: bool,
    /// Refuse images above this many pixels (default 200 million, or the spec's max_pixels).
    #[arg(long)]
    max_pixels: Option<u64>,
    /// Also mesh the model for finite-element analysis at this global element size (mm):
    /// mesh/ gets mesh.msh, .vtu, .inp, .feb, model.step and quality.json (the options of
    /// `eyeforge mesh` at their defaults; use `eyeforge mesh model.json` for the others).
    #[arg(allow_negative_numbers = true, long, value_name = "MM")]
    mesh_size: Option<f64>,
    /// Not an adult human eye (another species, an infant's, a pathological specimen): no
    /// warnings for measurements outside the human range; impossible anatomy is still an
    /// error. Same as `[model] anatomy = "any"` in the spec.
    #[arg(long)]
    any_species: bool,
    /// Take the contours from this segmentation (contours.json of `eyeforge segment`, of an
    /// earlier build's segmentation/, or of a workbench session with its hand corrections)
    /// instead of segmenting: it must be of the spec's image and structures.
    #[arg(long, value_name = "FILE")]
    contours: Option<PathBuf>,
}

/// Runs `eyeforge build`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    if let Some(e) = a.max_edge_mm {
        if !(e.is_finite() && e > 0.0) {
            return Err(eyeforge_pipeline::Error::Usage(format!(
                "--max-edge-mm {e}: must be a positive number of millimetres"
            ))
            .into());
        }
    }
    if a.save_phi && a.contours.is_some() {
        return Err(eyeforge_pipeline::Error::Usage(
            "--save-phi needs a segmentation run, and --contours skips it: use one of the two"
                .into(),
        )
        .into());
    }
    let mesh_spec = a.mesh_size.map(|size| MeshSpec {
        size,
        ..MeshSpec::default()
    });
    if let Some(m) = &mesh_spec {
        m.validate().map_err(|e| {
            eyeforge_pipeline::Error::Usage(e.to_string().replace("--size", "--mesh-size"))
        })?;
    }
    let mut plan = plan_file(&a.spec, a.max_pixels)?;
    if let Some(e) = a.max_edge_mm {
        plan.surfaces.max_edge_mm = e;
    }
    if a.any_species {
        plan.model.model.anatomy = eyeforge_pipeline::model::Anatomy::Any;
    }
    let mut rules = OutputRules::new("build")
        .force(a.force)
        .input(&a.spec)
        .input(&plan.segment.image_path);
    if let Some(f) = &plan.features_path {
        rules.add_input(f);
    }
    // Read and checked before the output directory exists: a bad file leaves nothing behind.
    let given = match &a.contours {
        Some(p) => {
            rules.add_input(p);
            let text =
                std::fs::read_to_string(p).map_err(|e| eyeforge_pipeline::Error::read(p, e))?;
            Some(eyeforge_pipeline::build::parse_segmentation(
                p,
                &text,
                &plan.segment,
            )?)
        }
        None => None,
    };
    let dir = OutputDir::create(&a.out, &rules)?;
    if !quiet {
        for n in &plan.segment.notes {
            eprintln!("note: {}: {n}", plan.segment.image_path.display());
        }
    }
    let mut progress = SegmentProgress::new(quiet);
    let result = match given {
        Some(seg) => eyeforge_pipeline::build::run_from(&plan, seg),
        None => run(
            &plan,
            &RunOptions {
                keep_phi: a.save_phi,
                ..RunOptions::default()
            },
            &mut |ev| progress.on_event(ev),
        ),
    };
    let built = match result {
        Ok(b) => b,
        Err(eyeforge_pipeline::Error::ModelAt {
            message,
            at_px,
            segmentation: Some(seg),
        }) => {
            // The one output of a model that failed at a place: the figure of that place.
            let rgb = plan.segment.image.to_rgb8();
            let view = ImageView {
                rgb: &rgb,
                width: plan.segment.image.width,
                height: plan.segment.image.height,
            };
            if let Some(fig) = eyeforge_pipeline::figures::model_error_figure(&view, &seg, &at_px) {
                let png = fig.png()?;
                dir.write("model_error.png", &png)?;
                dir.commit()?;
                return Err(eyeforge_pipeline::Error::Usage(format!(
                    "{message}; {} shows where",
                    a.out.join("model_error.png").display()
                ))
                .into());
            }
            return Err(eyeforge_pipeline::Error::Usage(message).into());
        }
        Err(e) => return Err(e.into()),
    };
    let rgb = plan.segment.image.to_rgb8();
    let title = format!("eyeforge build of {}", a.spec.display());
    // Name where a bad surface resolution came from: the flag, or the spec's [surfaces].
    let spec_label = a.spec.display().to_string();
    eyeforge_pipeline::build::check_surfaces(&built.model, &plan.surfaces).map_err(|m| {
        eyeforge_pipeline::Error::Usage(match a.max_edge_mm {
            Some(e) => format!("--max-edge-mm {e}: {m}"),
            None => format!(
                "{spec_label}: [surfaces] max_edge_mm = {} {m}",
                plan.surfaces.max_edge_mm
            ),
        })
    })?;
    let files = write_build(&dir, "", &rgb, &built, &plan.surfaces, &title)
        .map_err(|e| e.within(&spec_label))?;
    let mesh = match &mesh_spec {
        Some(spec) => {
            let r = mesh_model(&built.model, spec).map_err(|e| {
                if let Some(m) = eyeforge_pipeline::mesh::mesh_size_message(spec.size, &e) {
                    eyeforge_pipeline::Error::Usage(format!("{}: {m}", a.spec.display()))
                } else if e.is_bad_input() {
                    eyeforge_pipeline::Error::mesh(
                        format_args!("{}: the model cannot be meshed", a.spec.display()),
                        e,
                    )
                } else {
                    eyeforge_pipeline::Error::mesh(a.out.join("mesh").display(), e)
                }
            })?;
            write_mesh_files(
                &dir,
                "mesh/",
                &built.model,
                std::path::Path::new("../model.json"),
                spec,
                &r,
            )?;
            Some(r)
        }
        None => None,
    };
    let out = dir.commit()?;
    if !quiet {
        let m = &built.model;
        if let Some(s) = &m.frame.scale {
            println!("scale {:.4} px/mm ({:?})", s.px_per_mm, s.method);
        }
        for (name, v) in m.measurements.entries() {
            if let Some(v) = v {
                println!("{name:<28} {v:>9.4} mm");
            }
        }
        if let Some(r) = &mesh {
            print!("{}", r.report.table());
            println!(
                "mesh (mesh/): {} elements, {} nodes",
                r.mesh.num_elements(),
                r.mesh.nodes.len()
            );
        }
        let tri: usize = files.iter().map(|f| f.triangles).sum();
        println!(
            "{} tissues, {} surface triangles; written to {}",
            m.tissues.len(),
            tri,
            out.display()
        );
    }
    for s in &built.segmentation.structures {
        for w in &s.warnings {
            eprintln!("warning: {w}");
        }
    }
    for w in &built.model.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}
