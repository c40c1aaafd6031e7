//! `eyeforge mesh MODEL.json --out DIR [options]`: finite-element meshes of a model
//! (2D axisymmetric or 3D by revolution, or unstructured tetrahedra by an installed Gmsh) in
//! Gmsh, VTK, Abaqus and FEBio formats, the model as STEP solids, with a per-tissue quality
//! report (printed and written as quality.json).

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::mesh::{run_file, MeshFormat, MeshSpec};
use eyeforge_pipeline::output::OutputRules;
use eyeforge_pipeline::Error;

/// `eyeforge mesh` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The model (model.json of `eyeforge build` or `eyeforge schematic`).
    model: PathBuf,
    /// Output directory (mesh.msh, mesh.vtu, mesh.inp, mesh.feb, model.step, quality.json).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// Global element size, mm.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "MM",
        default_value_t = 0.5
    )]
    size: f64,
    /// Element size of one tissue, mm (repeatable), e.g. `--tissue-size lens=0.2`.
    #[arg(long, value_name = "NAME=MM")]
    tissue_size: Vec<String>,
    /// Minimum triangle angle of the 2D refinement, degrees.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "DEG",
        default_value_t = 25.0
    )]
    min_angle: f64,
    /// Elements through the thickness of thin layers (cornea, sclera, iris).
    #[arg(long, value_name = "N", default_value_t = 3)]
    layers: usize,
    /// Polynomial order: 2 quadratic (the default: the mesh is for an analysis, and linear
    /// tetrahedra give the wrong corneal shape under load, not only a stiffer one), 1 linear
    /// (a quarter of the nodes, for looking at or remeshing).
    #[arg(long, default_value_t = 2)]
    order: usize,
    /// 2: axisymmetric half-section (CAX elements); 3: revolved volume mesh.
    #[arg(long, default_value_t = 3)]
    dim: usize,
    /// 3D element type.
    #[arg(long, default_value = "tet", value_parser = clap::builder::PossibleValuesParser::new(["tet", "wedge"]))]
    elements: String,
    /// Angular segments of the revolution (default: from --size at the equator).
    #[arg(long, value_name = "N")]
    segments: Option<usize>,
    /// Revolved angle, degrees (360: full eye; less: a sector for cyclic symmetry).
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "DEG",
        default_value_t = 360.0
    )]
    sector: f64,
    /// Formats, comma separated: msh, vtu, inp, feb, step (the model's B-rep solids), geo (the
    /// Gmsh script). Default: msh,vtu,inp,feb,step; without feb in 2D.
    #[arg(long, value_delimiter = ',')]
    formats: Option<Vec<String>>,
    /// Gmsh MSH version.
    #[arg(long, default_value = "4.1", value_parser = clap::builder::PossibleValuesParser::new(["4.1", "2.2"]))]
    msh_version: String,
    /// Largest number of elements (estimated before meshing).
    #[arg(long, value_name = "N", default_value_t = 20_000_000)]
    max_elements: usize,
    /// Who makes the 3D mesh: `eyeforge` (the 2D mesh revolved) or `gmsh` (unstructured
    /// tetrahedra by the external Gmsh on eyeforge's .geo; found as EYEFORGE_GMSH or `gmsh`
    /// on PATH).
    #[arg(long, default_value = "eyeforge", value_parser = clap::builder::PossibleValuesParser::new(["eyeforge", "gmsh"]))]
    mesher: String,
    /// Stop Gmsh after this many seconds.
    #[arg(
        allow_negative_numbers = true,
        long,
        value_name = "S",
        default_value_t = 600.0
    )]
    gmsh_timeout: f64,
    /// The gmsh executable or pip `gmsh` script (default: EYEFORGE_GMSH, else PATH).
    #[arg(long, value_name = "PATH")]
    gmsh: Option<PathBuf>,
}

/// Runs `eyeforge mesh`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let mut tissue_size = Vec::new();
    for s in &a.tissue_size {
        let (n, v) = s.split_once('=').ok_or_else(|| {
            Error::Usage(format!(
                "--tissue-size {s}: expected NAME=MM, e.g. lens=0.2"
            ))
        })?;
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| Error::Usage(format!("--tissue-size {s}: `{v}` is not a number of mm")))?;
        tissue_size.push((n.trim().to_string(), v));
    }
    let formats = match &a.formats {
        Some(f) => Some(
            f.iter()
                .map(|s| s.parse::<MeshFormat>())
                .collect::<std::result::Result<Vec<_>, _>>()
                .map_err(|e| Error::Usage(format!("--formats: {e}")))?,
        ),
        None => None,
    };
    let spec = MeshSpec {
        size: a.size,
        tissue_size,
        min_angle_deg: a.min_angle,
        layers: a.layers,
        order: a.order,
        dim: a.dim,
        wedges: a.elements == "wedge",
        segments: a.segments,
        sector_deg: a.sector,
        formats,
        msh_version: a.msh_version.clone(),
        max_elements: a.max_elements,
        mesher: a.mesher.parse().map_err(Error::Usage)?,
        gmsh_timeout_s: a.gmsh_timeout,
        gmsh: a.gmsh.clone(),
        ..Default::default()
    };
    let out = run_file(
        &a.model,
        &a.out,
        &spec,
        &OutputRules::new("mesh").force(a.force),
    )?;
    if !quiet {
        print!("{}", out.result.report.table());
        for w in &out.result.mesh.warnings {
            println!("warning: {w}");
        }
        println!(
            "{}D mesh: {} elements, {} nodes, {} named boundaries ({:.3} s 2D, {:.3} s 3D); written to {}: {}",
            spec.dim,
            out.result.mesh.num_elements(),
            out.result.mesh.nodes.len(),
            out.result.mesh.boundaries.len(),
            out.result.seconds_2d,
            out.result.seconds_3d,
            out.dir.display(),
            out.files.join(", ")
        );
    }
    Ok(())
}
