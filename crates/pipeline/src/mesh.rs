//! `eyeforge mesh`: a `model.json` to finite-element meshes ([`eyeforge_mesh`]) and their
//! quality report, written into one output directory that appears whole or not at all.
//!
//! [`MeshSpec`] holds the options (validated without I/O), [`mesh_model`] meshes a model
//! value (pure), [`run_file`] reads the model file and writes `mesh.msh`, `mesh.vtu`,
//! `mesh.inp`, `mesh.feb` (as requested) and `quality.json`. [`bench_case`] times one mesh
//! for `eyeforge bench mesh`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_mesh::domain::Domain;
use eyeforge_mesh::mesh2::{self, Mesh2Options};
use eyeforge_mesh::mesh3::{self, Elements, Mesh3Options};
use eyeforge_mesh::quality::quality;
pub use eyeforge_mesh::quality::QualityReport;
pub use eyeforge_mesh::MeshError;
use eyeforge_mesh::{write, Mesh};
use eyeforge_model::Model;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::output::{OutputDir, OutputRules};

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// Gmsh MSH (4.1 or 2.2).
    Msh,
    /// VTK XML unstructured grid.
    Vtu,
    /// Abaqus input file.
    Inp,
    /// FEBio 4.0 input file (3D only).
    Feb,
    /// STEP AP214 of the model itself: one B-rep solid of revolution per tissue with its
    /// exact B-spline profile (`model.step`; independent of the mesh).
    Step,
    /// The Gmsh .geo script of the model (`mesh.geo`: spline profiles, revolution, boolean
    /// fragments, physical groups, the sizes of this run), to mesh it with Gmsh yourself.
    Geo,
}

impl MeshFormat {
    /// Every format.
    pub const ALL: [MeshFormat; 6] = [
        MeshFormat::Msh,
        MeshFormat::Vtu,
        MeshFormat::Inp,
        MeshFormat::Feb,
        MeshFormat::Step,
        MeshFormat::Geo,
    ];

    /// The formats written when none are asked for: every mesh format that applies to
    /// `dim` (FEBio has no axisymmetric elements) and the STEP model.
    pub fn defaults(dim: usize) -> Vec<MeshFormat> {
        let mut v = vec![MeshFormat::Msh, MeshFormat::Vtu, MeshFormat::Inp];
        if dim == 3 {
            v.push(MeshFormat::Feb);
        }
        v.push(MeshFormat::Step);
        v
    }

    /// The file this format is written to.
    pub fn file_name(self) -> &'static str {
        match self {
            MeshFormat::Msh => "mesh.msh",
            MeshFormat::Vtu => "mesh.vtu",
            MeshFormat::Inp => "mesh.inp",
            MeshFormat::Feb => "mesh.feb",
            MeshFormat::Step => "model.step",
            MeshFormat::Geo => "mesh.geo",
        }
    }

    /// File extension.
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Msh => "msh",
            MeshFormat::Vtu => "vtu",
            MeshFormat::Inp => "inp",
            MeshFormat::Feb => "feb",
            MeshFormat::Step => "step",
            MeshFormat::Geo => "geo",
        }
    }
}

impl std::str::FromStr for MeshFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "msh" => Ok(MeshFormat::Msh),
            "vtu" => Ok(MeshFormat::Vtu),
            "inp" => Ok(MeshFormat::Inp),
            "feb" => Ok(MeshFormat::Feb),
            "step" | "stp" => Ok(MeshFormat::Step),
            "geo" => Ok(MeshFormat::Geo),
            other => Err(format!(
                "unknown mesh format `{other}` (known: msh, vtu, inp, feb, step, geo)"
            )),
        }
    }
}

/// Which program makes the 3D mesh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mesher {
    /// eyeforge's own: the 2D constrained Delaunay mesh revolved ([`eyeforge_mesh`]).
    #[default]
    Eyeforge,
    /// Unstructured tetrahedra by the external Gmsh program ([`crate::gmsh`]).
    Gmsh,
}

impl std::str::FromStr for Mesher {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "eyeforge" => Ok(Mesher::Eyeforge),
            "gmsh" => Ok(Mesher::Gmsh),
            other => Err(format!("unknown mesher `{other}` (known: eyeforge, gmsh)")),
        }
    }
}

/// Options of `eyeforge mesh`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeshSpec {
    /// Global element size, mm.
    pub size: f64,
    /// Per-tissue sizes, mm.
    pub tissue_size: Vec<(String, f64)>,
    /// Minimum triangle angle of the 2D refinement, degrees.
    pub min_angle_deg: f64,
    /// Elements through thin layers (cornea, sclera, iris).
    pub layers: usize,
    /// 1 or 2.
    pub order: usize,
    /// 2 (axisymmetric section) or 3 (revolved).
    pub dim: usize,
    /// `tet` or `wedge` (3D).
    pub wedges: bool,
    /// Angular segments (3D), from the size when absent.
    pub segments: Option<usize>,
    /// Revolved angle, degrees (3D).
    pub sector_deg: f64,
    /// Formats to write (None: all that apply to `dim`).
    pub formats: Option<Vec<MeshFormat>>,
    /// MSH version: `"4.1"` or `"2.2"`.
    pub msh_version: String,
    /// Element limit, checked on an estimate before meshing.
    pub max_elements: usize,
    /// Who meshes in 3D.
    #[serde(default)]
    pub mesher: Mesher,
    /// Gmsh is stopped after this many seconds.
    #[serde(default = "default_gmsh_timeout")]
    pub gmsh_timeout_s: f64,
    /// The gmsh executable or pip script (default: `EYEFORGE_GMSH`, else `gmsh` on `PATH`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gmsh: Option<PathBuf>,
    /// `--mesher gmsh`: every Gmsh size times this (the benchmark's equal element counts).
    #[serde(default = "one")]
    pub gmsh_size_factor: f64,
    /// Graded rings ([`eyeforge_mesh::mesh3`]); `false`: every ring of `segments` (a coarse
    /// uniform revolution, for quick 3D checks; poor elements at the axis).
    #[serde(default = "yes")]
    pub graded: bool,
}

fn yes() -> bool {
    true
}

fn default_gmsh_timeout() -> f64 {
    600.0
}

impl Default for MeshSpec {
    fn default() -> Self {
        Self {
            size: 0.5,
            tissue_size: Vec::new(),
            min_angle_deg: 25.0,
            layers: 3,
            order: 1,
            dim: 3,
            wedges: false,
            segments: None,
            sector_deg: 360.0,
            formats: None,
            msh_version: "4.1".into(),
            max_elements: 20_000_000,
            mesher: Mesher::Eyeforge,
            gmsh_timeout_s: default_gmsh_timeout(),
            gmsh: None,
            gmsh_size_factor: 1.0,
            graded: true,
        }
    }
}

fn one() -> f64 {
    1.0
}

impl MeshSpec {
    fn opt2(&self) -> Mesh2Options {
        Mesh2Options {
            size: self.size,
            tissue_size: self.tissue_size.clone(),
            min_angle_deg: self.min_angle_deg,
            layers: self.layers,
            order: self.order,
            max_elements: self.max_elements,
            ..Default::default()
        }
    }

    fn opt3(&self) -> Mesh3Options {
        Mesh3Options {
            segments: self.segments,
            size: self.size,
            sector_deg: self.sector_deg,
            elements: if self.wedges {
                Elements::Wedge
            } else {
                Elements::Tet
            },
            order: self.order,
            max_elements: self.max_elements,
            graded: self.graded,
        }
    }

    /// The formats to write.
    pub fn formats(&self) -> Vec<MeshFormat> {
        match &self.formats {
            Some(f) => f.clone(),
            None => MeshFormat::defaults(self.dim),
        }
    }

    /// Checks the options (no I/O).
    ///
    /// # Errors
    /// [`Error::Usage`] or [`Error::Mesh`] naming the option.
    pub fn validate(&self) -> Result<()> {
        let usage = |m: String| Err(Error::Usage(m));
        if self.dim != 2 && self.dim != 3 {
            return usage(format!("--dim: {} must be 2 or 3", self.dim));
        }
        if self.msh_version != "4.1" && self.msh_version != "2.2" {
            return usage(format!(
                "--msh-version: {} must be 4.1 or 2.2",
                self.msh_version
            ));
        }
        if self.dim == 2 && self.formats().contains(&MeshFormat::Feb) {
            return usage(
                "--formats: feb needs a 3D mesh (FEBio has no axisymmetric elements); use --dim 3"
                    .into(),
            );
        }
        if self.formats().is_empty() {
            return usage("--formats: give at least one of msh, vtu, inp, feb, step, geo".into());
        }
        if self.mesher == Mesher::Gmsh && (self.dim != 3 || self.wedges || self.sector_deg != 360.0)
        {
            return usage(
                "--mesher gmsh makes full 3D tetrahedral meshes: use it without --dim 2, --elements wedge or --sector".into(),
            );
        }
        if !(self.gmsh_timeout_s.is_finite() && self.gmsh_timeout_s > 0.0) {
            return usage(format!(
                "--gmsh-timeout: {} must be finite and > 0 s",
                self.gmsh_timeout_s
            ));
        }
        self.opt2().validate(None)?;
        if self.dim == 3 {
            self.opt3().validate()?;
        }
        Ok(())
    }
}

/// A mesh with its report and timings.
#[derive(Clone, Debug)]
pub struct MeshResult {
    /// The mesh (2D or 3D as asked).
    pub mesh: Mesh,
    /// Its quality report, against the model's Pappus volumes.
    pub report: QualityReport,
    /// Seconds spent on the 2D mesh.
    pub seconds_2d: f64,
    /// Seconds spent revolving (0 for 2D).
    pub seconds_3d: f64,
}

/// Reference volume per tissue for a mesh of `spec` (the sector's share in 3D).
pub fn reference_volumes(model: &Model, spec: &MeshSpec) -> BTreeMap<String, f64> {
    let f = if spec.dim == 3 {
        spec.sector_deg / 360.0
    } else {
        1.0
    };
    model
        .tissues
        .iter()
        .map(|t| (t.name.to_string(), t.volume_mm3 * f))
        .collect()
}

/// The fewest 3D elements a 2D triangle revolves into: one per segment of the coarsest ring
/// (4 in a full revolution, [`Mesh3Options`]' graded rings).
fn least_per_triangle(o3: &Mesh3Options) -> f64 {
    if o3.full() {
        4.0
    } else {
        1.0
    }
}

/// Meshes `model` as `spec` says. In 3D the 2D mesh is made first (bounded by what the
/// element limit allows even at the coarsest ring) and the revolution's elements are then
/// counted exactly ([`mesh3::count_elements`]) before revolving: a refusal names the real
/// count, not an estimate (graded rings give 0.7–4.3 times a uniform revolution's elements,
/// which no estimate before the 2D mesh can know).
///
/// # Errors
/// [`MeshError`] for a bad model or options, or a mesh over the limit.
pub fn mesh_model(model: &Model, spec: &MeshSpec) -> std::result::Result<MeshResult, MeshError> {
    let domain = Domain::from_model(model)?;
    let mut o2 = spec.opt2();
    let o3 = spec.opt3();
    if spec.dim == 3 {
        let least = least_per_triangle(&o3);
        o2.max_elements = ((spec.max_elements as f64) / least).floor().max(1.0) as usize;
        mesh2::check_min_elements(&domain, &o2, least, spec.max_elements)?;
    }
    let t0 = Instant::now();
    let m2 = match mesh2::mesh2(&domain, &o2) {
        // The 2D estimate alone is over: the 3D mesh would have at least `least` times it.
        Err(MeshError::TooLarge { estimate, .. }) if spec.dim == 3 => {
            return Err(MeshError::TooFine {
                at_least: estimate as f64 * least_per_triangle(&o3),
                limit: spec.max_elements as u64,
            })
        }
        r => r?,
    };
    if spec.dim == 3 {
        let exact = mesh3::count_elements(&m2, &o3);
        if exact > spec.max_elements as u64 {
            return Err(MeshError::TooLarge {
                estimate: exact,
                limit: spec.max_elements as u64,
            });
        }
    }
    let seconds_2d = t0.elapsed().as_secs_f64();
    let (mut mesh, seconds_3d) = if spec.dim == 3 {
        let t1 = Instant::now();
        let m3 = mesh3::revolve(&m2, &o3)?;
        (m3, t1.elapsed().as_secs_f64())
    } else {
        (m2.mesh, 0.0)
    };
    let sets = eyeforge_mesh::sets::analysis_sets(&mesh);
    mesh.boundaries.extend(sets);
    let report = quality(&mesh, Some(&reference_volumes(model, spec)));
    Ok(MeshResult {
        mesh,
        report,
        seconds_2d,
        seconds_3d,
    })
}

/// Reads and parses a `model.json`.
///
/// # Errors
/// [`Error::Read`] when the file cannot be read, [`Error::Usage`] naming the file when it is
/// not a model.
pub fn read_model(path: &Path) -> Result<Model> {
    let text = crate::input::read_text(path)?;
    parse_model(&text).map_err(|e| Error::Usage(format!("{}: {e}", path.display())))
}

/// Parses the text of a `model.json` (a one-line message on failure).
pub fn parse_model(text: &str) -> std::result::Result<Model, String> {
    let model =
        serde_json::from_str::<Model>(text).map_err(|e| format!("not a valid model.json: {e}"))?;
    model.check_units()?;
    // One validation for every command that reads a model (mesh, simulate, the workbench).
    eyeforge_mesh::domain::Domain::of_model(&model).map_err(|e| e.to_string())?;
    Ok(model)
}

/// For `eyeforge build` and `demo`, whose element size is `--mesh-size`: the message of a mesh
/// over the element limit ([`MeshError::TooLarge`], [`MeshError::TooFine`]), which is the
/// option's fault; `None` for any other error.
pub fn mesh_size_message(size: f64, e: &MeshError) -> Option<String> {
    let would = match e {
        MeshError::TooLarge { estimate, limit } => {
            format!("about {estimate} elements, more than the limit {limit}")
        }
        MeshError::TooFine { at_least, limit } => {
            format!("at least {at_least:.3e} elements, more than the limit {limit}")
        }
        _ => return None,
    };
    Some(format!(
        "--mesh-size {size}: the mesh would have {would}; use a larger --mesh-size"
    ))
}

/// What `eyeforge mesh` wrote.
#[derive(Clone, Debug)]
pub struct MeshOutput {
    /// The final directory.
    pub dir: PathBuf,
    /// Files written, relative to `dir`.
    pub files: Vec<String>,
    /// The result.
    pub result: MeshResult,
}

/// The `quality.json` document.
#[derive(Serialize)]
struct QualityFile<'a> {
    model: String,
    units: &'static str,
    spec: &'a MeshSpec,
    report: &'a QualityReport,
    boundaries: Vec<BoundaryRow>,
    seconds_2d: f64,
    seconds_3d: f64,
    warnings: &'a [String],
}

#[derive(Serialize)]
struct BoundaryRow {
    name: String,
    owner: String,
    other: eyeforge_core::Side,
    faces: usize,
    nodes: usize,
}

/// Writes the requested mesh files of `result` and `quality.json` into `out`, each name
/// prefixed with `prefix` (e.g. `mesh/`).
///
/// # Errors
/// I/O errors.
pub fn write_mesh_files(
    out: &OutputDir,
    prefix: &str,
    model: &Model,
    model_path: &Path,
    spec: &MeshSpec,
    result: &MeshResult,
) -> Result<Vec<String>> {
    let mut files = Vec::new();
    let mesh = &result.mesh;
    for f in spec.formats() {
        let name = format!("{prefix}{}", f.file_name());
        match f {
            MeshFormat::Step => {
                let mut buf = Vec::new();
                eyeforge_cad::write_step(model, &mut buf).map_err(|e| {
                    Error::io(
                        out.target().join(&name),
                        std::io::Error::other(e.to_string()),
                    )
                })?;
                out.write(&name, &buf)?;
            }
            MeshFormat::Geo if out.path().join(&name).is_file() => {} // written by the gmsh run
            MeshFormat::Geo => {
                let (opt, _) = crate::gmsh::geo_options(model, spec);
                let mut buf = Vec::new();
                eyeforge_cad::write_geo(model, &opt, &mut buf).map_err(|e| {
                    Error::io(
                        out.target().join(&name),
                        std::io::Error::other(e.to_string()),
                    )
                })?;
                out.write(&name, &buf)?;
            }
            MeshFormat::Msh if spec.msh_version == "2.2" => {
                out.write_with(&name, |w| write::write_msh22(mesh, w))?
            }
            MeshFormat::Msh => out.write_with(&name, |w| write::write_msh41(mesh, w))?,
            MeshFormat::Vtu => out.write_with(&name, |w| write::write_vtu(mesh, w))?,
            MeshFormat::Inp => out.write_with(&name, |w| write::write_inp(mesh, w))?,
            MeshFormat::Feb => out.write_with(&name, |w| write::write_feb(mesh, w))?,
        }
        files.push(name);
    }
    let q = QualityFile {
        model: model_path.display().to_string(),
        units: eyeforge_mesh::write::UNITS,
        spec,
        report: &result.report,
        boundaries: mesh
            .boundaries
            .iter()
            .map(|b| BoundaryRow {
                name: b.name.clone(),
                owner: b.owner.clone(),
                other: b.other.clone(),
                faces: b.faces.len(),
                nodes: b.nodes.len(),
            })
            .collect(),
        seconds_2d: result.seconds_2d,
        seconds_3d: result.seconds_3d,
        warnings: &mesh.warnings,
    };
    let name = format!("{prefix}quality.json");
    out.write_json(&name, &q)?;
    files.push(name);
    Ok(files)
}

/// `eyeforge mesh MODEL --out DIR`: reads the model, meshes it, writes everything into `DIR`
/// (whole or not at all; what `DIR` may replace is `rules`', and never the model file).
///
/// # Errors
/// Bad options ([`Error::Usage`]), a bad model ([`Error::Mesh`], [`Error::Cad`], naming the
/// file), an unreadable file, I/O.
pub fn run_file(
    model_path: &Path,
    out_dir: &Path,
    spec: &MeshSpec,
    rules: &OutputRules,
) -> Result<MeshOutput> {
    spec.validate()?;
    let rules = rules.clone().input(model_path);
    let model = read_model(model_path)?;
    // Check that the model can be exported before meshing (the STEP and .geo need exact
    // profiles), so a bad model fails fast and says so.
    if spec.formats().contains(&MeshFormat::Step) || spec.mesher == Mesher::Gmsh {
        eyeforge_cad::profile::tissue_profiles(&model)
            .map_err(|e| Error::cad(model_path.display(), e))?;
    }
    let (out, result) = match spec.mesher {
        Mesher::Eyeforge => {
            let result =
                mesh_model(&model, spec).map_err(|e| Error::mesh(model_path.display(), e))?;
            (OutputDir::create(out_dir, &rules)?, result)
        }
        Mesher::Gmsh => {
            let out = OutputDir::create(out_dir, &rules)?;
            let result = crate::gmsh::mesh_with_gmsh(
                &model,
                model_path,
                spec,
                out.path(),
                std::time::Duration::from_secs_f64(spec.gmsh_timeout_s),
            )?;
            if !spec.formats().contains(&MeshFormat::Geo) {
                let _ = std::fs::remove_file(out.path().join(MeshFormat::Geo.file_name()));
            }
            (out, result)
        }
    };
    let files = write_mesh_files(&out, "", &model, model_path, spec, &result)?;
    let dir = out.commit()?;
    Ok(MeshOutput { dir, files, result })
}

/// One row of `eyeforge bench mesh`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchRow {
    /// Case label (model name).
    pub case: String,
    /// `eyeforge` or `gmsh`.
    #[serde(default)]
    pub mesher: String,
    /// Global size, mm.
    pub size: f64,
    /// Seconds for the 2D mesh.
    pub seconds_2d: f64,
    /// Seconds for the revolution.
    pub seconds_3d: f64,
    /// 3D elements.
    pub elements: usize,
    /// Nodes.
    pub nodes: usize,
    /// Revolution throughput, elements per second.
    pub elements_per_second_3d: f64,
    /// Smallest dihedral angle, degrees.
    pub min_dihedral_deg: f64,
    /// Worst aspect ratio.
    pub worst_aspect_ratio: f64,
    /// Largest |volume error| over tissues.
    pub worst_volume_error: f64,
    /// Peak resident memory of the process that meshed, bytes (filled by the caller that
    /// runs the case in a child process; 0 when unknown).
    pub peak_rss_bytes: u64,
    /// Shares of the elements below 5°, 10° and 15° dihedral.
    #[serde(default)]
    pub share_below_deg: [f64; 3],
    /// Shares below a scaled Jacobian of 0.1 and 0.2.
    #[serde(default)]
    pub share_scaled_jacobian_below: [f64; 2],
    /// Worst scaled Jacobian.
    #[serde(default)]
    pub worst_scaled_jacobian: f64,
    /// Within 1 mm of the axis: the elements' shares below 5°, 10° and 15°.
    #[serde(default)]
    pub near_axis_share_below_deg: [f64; 3],
    /// The size factor Gmsh was given, or TetGen's volume bound (mm³), to reach the element
    /// count of eyeforge's row; 0 for eyeforge.
    #[serde(default)]
    pub matched_by: f64,
}

/// Meshes `model` at `spec` once and returns its timing row (the hook for a side-by-side
/// table with other meshers: run it in a fresh process to read its peak memory).
///
/// # Errors
/// As [`mesh_model`].
pub fn bench_case(
    case: &str,
    model: &Model,
    spec: &MeshSpec,
) -> std::result::Result<BenchRow, MeshError> {
    let r = mesh_model(model, spec)?;
    Ok(bench_row(case, "eyeforge", spec, &r))
}

/// The bench row of a mesh result (from either mesher).
pub fn bench_row(case: &str, mesher: &str, spec: &MeshSpec, r: &MeshResult) -> BenchRow {
    BenchRow {
        case: case.to_string(),
        mesher: mesher.to_string(),
        size: spec.size,
        seconds_2d: r.seconds_2d,
        seconds_3d: r.seconds_3d,
        elements: r.mesh.num_elements(),
        nodes: r.mesh.nodes.len(),
        elements_per_second_3d: if r.seconds_3d > 0.0 {
            r.mesh.num_elements() as f64 / r.seconds_3d
        } else {
            0.0
        },
        min_dihedral_deg: r.report.total.min_angle_deg,
        worst_aspect_ratio: r.report.total.worst_aspect_ratio,
        worst_volume_error: r
            .report
            .tissues
            .iter()
            .filter_map(|t| t.volume_error)
            .fold(0.0, |a: f64, b| a.max(b.abs())),
        peak_rss_bytes: 0,
        share_below_deg: r.report.total.share_below_deg(),
        share_scaled_jacobian_below: r.report.total.share_scaled_jacobian_below(),
        worst_scaled_jacobian: r.report.total.worst_scaled_jacobian,
        near_axis_share_below_deg: r.report.total.near_axis_share_below_deg(),
        matched_by: 0.0,
    }
}

/// Formats bench rows as Markdown tables: time and size, then the quality distribution (one
/// row per mesher and size; `total s` is 2D + 3D for eyeforge and the wall time of the
/// external program for Gmsh and TetGen), followed by each peer's time over eyeforge's at
/// each size where both ran.
pub fn bench_table(rows: &[BenchRow]) -> String {
    let name = |r: &BenchRow| -> String {
        if r.mesher.is_empty() {
            "eyeforge".into()
        } else {
            r.mesher.clone()
        }
    };
    let mut s = String::from(
        "| case | mesher | size mm | 2D s | 3D s | total s | elements | nodes | Mel/s 3D | max vol. err % | peak MB |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let mb = if r.peak_rss_bytes > 0 {
            format!("{:.0}", r.peak_rss_bytes as f64 / 1e6)
        } else {
            "n/a".into()
        };
        s.push_str(&format!(
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {} | {} | {:.2} | {:.3} | {} |\n",
            r.case,
            name(r),
            r.size,
            r.seconds_2d,
            r.seconds_3d,
            r.seconds_2d + r.seconds_3d,
            r.elements,
            r.nodes,
            r.elements_per_second_3d / 1e6,
            100.0 * r.worst_volume_error,
            mb
        ));
    }
    s.push_str(
        "\n| case | mesher | size mm | elements | min dihedral ° | < 5° % | < 10° % | < 15° % | worst s.jac | s.jac < 0.1 % | s.jac < 0.2 % | within 1 mm of the axis: < 5° % | < 10° % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let pct = |x: f64| format!("{:.3}", 100.0 * x);
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {} | {} | {} | {:.3} | {} | {} | {} | {} |\n",
            r.case,
            name(r),
            r.size,
            r.elements,
            r.min_dihedral_deg,
            pct(r.share_below_deg[0]),
            pct(r.share_below_deg[1]),
            pct(r.share_below_deg[2]),
            r.worst_scaled_jacobian,
            pct(r.share_scaled_jacobian_below[0]),
            pct(r.share_scaled_jacobian_below[1]),
            pct(r.near_axis_share_below_deg[0]),
            pct(r.near_axis_share_below_deg[1]),
        ));
    }
    let mut ratios = Vec::new();
    for e in rows.iter().filter(|r| name(r) == "eyeforge") {
        for peer in ["gmsh", "tetgen"] {
            if let Some(g) = rows
                .iter()
                .find(|g| g.mesher == peer && g.size == e.size && g.case == e.case)
            {
                let te = e.seconds_2d + e.seconds_3d;
                let tg = g.seconds_2d + g.seconds_3d;
                ratios.push(format!(
                    "size {} mm: {peer} / eyeforge time {:.1}x at {:.2}x the elements; elements per second {:.1}x",
                    e.size,
                    tg / te.max(1e-12),
                    g.elements as f64 / e.elements.max(1) as f64,
                    (e.elements as f64 / te.max(1e-12)) / (g.elements as f64 / tg.max(1e-12))
                ));
            }
        }
    }
    if !ratios.is_empty() {
        s.push('\n');
        for r in ratios {
            s.push_str(&r);
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_model::{schematic, SchematicEye};
    use proptest::prelude::*;
    use std::sync::OnceLock;

    fn navarro_json() -> &'static String {
        static J: OnceLock<String> = OnceLock::new();
        J.get_or_init(|| {
            serde_json::to_string(&schematic(SchematicEye::Navarro, None).unwrap()).unwrap()
        })
    }

    fn mesh_quietly(text: &str) {
        // Never panics: every stage either accepts or returns an error.
        if let Ok(model) = parse_model(text) {
            let spec = MeshSpec {
                size: 2.0,
                dim: 2,
                ..Default::default()
            };
            let _ = mesh_model(&model, &spec);
        }
    }

    /// Prints the estimate over the meshed count of the 2D mesh for every schematic eye at
    /// 0.2–2 mm (`cargo test --release -p eyeforge-pipeline --lib estimate_table -- --nocapture`),
    /// and holds each within 30 %.
    #[test]
    fn estimate_table_of_the_schematic_eyes() {
        let sizes = [2.0, 1.0, 0.7, 0.5, 0.3, 0.2];
        println!("| eye | {} |", sizes.map(|s| format!("{s} mm")).join(" | "));
        println!("|---|{}", "---|".repeat(sizes.len()));
        for eye in SchematicEye::ALL {
            let model = schematic(eye, None).unwrap();
            let domain = Domain::from_model(&model).unwrap();
            let mut row = Vec::new();
            for size in sizes {
                let spec = MeshSpec {
                    size,
                    dim: 2,
                    ..Default::default()
                };
                let o2 = spec.opt2();
                let est = mesh2::estimate_triangles(&domain, &mesh2::discretise(&domain, &o2), &o2);
                let got = mesh_model(&model, &spec).unwrap().mesh.blocks[0].len() as f64;
                assert!((est / got - 1.0).abs() < 0.3, "{eye:?} at {size} mm");
                row.push(format!("{:.2}", est / got));
            }
            println!("| {eye:?} | {} |", row.join(" | "));
        }
    }

    /// The 2D estimate is within 30 % of the triangles meshed, and the 3D count before the
    /// revolution is exact.
    #[test]
    fn the_element_estimate_is_within_30_percent() {
        for eye in [
            SchematicEye::Navarro,
            SchematicEye::Gullstrand,
            SchematicEye::Arizona,
        ] {
            let model = schematic(eye, None).unwrap();
            let domain = Domain::from_model(&model).unwrap();
            for (size, dim) in [(2.0, 3), (1.0, 3), (0.5, 3), (0.3, 2), (0.2, 2)] {
                let spec = MeshSpec {
                    size,
                    dim,
                    ..Default::default()
                };
                let o2 = spec.opt2();
                let est = mesh2::estimate_triangles(&domain, &mesh2::discretise(&domain, &o2), &o2);
                let m2 = mesh2::mesh2(&domain, &o2).unwrap();
                let got = m2.mesh.blocks[0].len() as f64;
                assert!(
                    (est / got - 1.0).abs() < 0.3,
                    "{eye:?} at {size} mm: estimated {est:.0} triangles, meshed {got}"
                );
                if dim == 3 {
                    let counted = mesh3::count_elements(&m2, &spec.opt3());
                    let made = mesh_model(&model, &spec).unwrap().mesh.num_elements() as u64;
                    assert_eq!(counted, made, "{eye:?} at {size} mm");
                    // A limit one below refuses, naming the real count (the workbench's
                    // message), not an estimate.
                    let tight = MeshSpec {
                        max_elements: made as usize - 1,
                        ..spec.clone()
                    };
                    match mesh_model(&model, &tight) {
                        Err(MeshError::TooLarge { estimate, .. }) => {
                            assert_eq!(estimate, made, "{eye:?} at {size} mm")
                        }
                        other => panic!("{eye:?} at {size} mm: {:?}", other.map(|_| ())),
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        #[test]
        fn truncated_or_corrupted_model_json_never_panics(cut in 0.0f64..1.0, pos in 0.0f64..1.0, byte in 32u8..127) {
            let j = navarro_json();
            let n = (cut * j.len() as f64) as usize;
            mesh_quietly(&j[..n]);
            let mut b = j.clone().into_bytes();
            let k = ((pos * b.len() as f64) as usize).min(b.len() - 1);
            b[k] = byte;
            if let Ok(s) = String::from_utf8(b) {
                mesh_quietly(&s);
            }
        }

        #[test]
        fn perturbed_samples_are_meshed_or_rejected(chain in 0usize..64, at in 0.0f64..1.0, dr in -2.0f64..2.0, dz in -2.0f64..2.0) {
            let mut m = parse_model(navarro_json()).unwrap();
            let c = chain % m.chains.len();
            let s = &mut m.chains[c].samples;
            let k = ((at * s.len() as f64) as usize).min(s.len() - 1);
            s[k].x += dr;
            s[k].y += dz;
            let spec = MeshSpec { size: 2.0, dim: 2, ..Default::default() };
            match mesh_model(&m, &spec) {
                Ok(r) => prop_assert_eq!(r.report.total.inverted, 0),
                Err(e) => prop_assert!(e.is_bad_input(), "{}", e),
            }
        }
    }
}
