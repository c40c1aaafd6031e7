//! `eyeforge build`: a build spec (a segmentation spec plus the model tables) run through
//! segmentation and the model stage into one output directory.
//!
//! A build spec is one TOML file: every key of a segmentation spec ([`SegmentSpec`],
//! `docs/spec.md`) plus the model stage's tables `[model]`, `[axis]`, `[scale]`,
//! `[tissue.X]` ([`eyeforge_model::ModelSpec`]), `features = "features.json"` (manual feature
//! points, relative to the spec) and `[surfaces]` ([`SurfaceSpec`]). Each part keeps its own
//! unknown-key check, and errors carry the line of the spec.
//!
//! The flow: [`plan_file`] (spec, features, image, segmentation plan) → [`run`] (segmentation,
//! then [`eyeforge_model::build`] on the outer contours of every structure) → [`write_build`]
//! (`segmentation/`, `model.json`, `surfaces/`, `axis.png`, `features.png`, `section.png`,
//! `report.html`). Model errors become pipeline errors that name the spec and the structure,
//! so the CLI exits with code 2 and, because everything is written into an [`OutputDir`],
//! nothing is left behind.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use eyeforge_core::{Point2, Structure, StructureName};
use eyeforge_imageio::{Image, LoadOptions};
use eyeforge_levelset::Control;
use eyeforge_model::{Features, Model, ModelError, ModelSpec, SchematicEye};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use toml::de::DeTable;

use crate::error::{Error, Result, SpecError};
use crate::figures::{self, ImageView, TruthRow};
use crate::output::{write_segmentation, OutputDir, OutputRules};
use crate::segment::{self, Event, RunOptions, SegmentPlan, Segmentation};
use crate::spec::SegmentSpec;

/// Top-level tables of a build spec that belong to [`ModelSpec`].
pub const MODEL_TABLES: [&str; 4] = ["model", "axis", "scale", "tissue"];

/// Structures a build spec must segment (the model needs both wall surfaces).
pub const REQUIRED_STRUCTURES: [Structure; 2] = [Structure::GlobeOuter, Structure::GlobeInner];

/// Refuse surface resolutions that would produce more triangles than this over all tissues.
pub const MAX_TRIANGLES: f64 = 2.0e7;

/// A surface file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SurfaceFormat {
    /// Binary STL (84-byte header and count, 50 bytes per triangle).
    Stl,
    /// Wavefront OBJ (text).
    Obj,
    /// Binary little-endian PLY.
    Ply,
}

impl SurfaceFormat {
    /// The file extension (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            SurfaceFormat::Stl => "stl",
            SurfaceFormat::Obj => "obj",
            SurfaceFormat::Ply => "ply",
        }
    }
}

/// `[surfaces]` of a build spec: how the surfaces of revolution are written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurfaceSpec {
    /// Longest edge of the surface triangles, mm: the profile is subdivided to it and the
    /// angular step is chosen so that the arc edge at the largest radius is at most this
    /// (default 0.2; `--max-edge-mm` overrides).
    pub max_edge_mm: f64,
    /// Formats written per tissue (default all three; an empty list writes no surfaces).
    pub formats: Vec<SurfaceFormat>,
}

impl Default for SurfaceSpec {
    fn default() -> Self {
        Self {
            max_edge_mm: 0.2,
            formats: vec![SurfaceFormat::Stl, SurfaceFormat::Obj, SurfaceFormat::Ply],
        }
    }
}

impl SurfaceSpec {
    /// Checks `max_edge_mm`.
    pub fn validate(&self) -> std::result::Result<(), SpecError> {
        let v = self.max_edge_mm;
        if !(v.is_finite() && v > 0.0) {
            return Err(SpecError::Invalid {
                key: "surfaces.max_edge_mm".into(),
                why: format!("must be a positive number of millimetres, got {v}"),
            });
        }
        Ok(())
    }
}

/// Keys of a build spec that are neither segmentation nor [`ModelSpec`] keys.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct BuildExtras {
    #[serde(default)]
    features: Option<PathBuf>,
    #[serde(default)]
    surfaces: SurfaceSpec,
}

/// A build spec, "as typed".
#[derive(Clone, Debug, PartialEq)]
pub struct BuildSpec {
    /// The segmentation part (every key of `docs/spec.md`).
    pub segment: SegmentSpec,
    /// The model part (`[model]`, `[axis]`, `[scale]`, `[tissue.X]`); `features` is empty
    /// until [`plan`] loads the file.
    pub model: ModelSpec,
    /// `features = "features.json"`, relative to the spec.
    pub features: Option<PathBuf>,
    /// `[surfaces]`.
    pub surfaces: SurfaceSpec,
}

fn toml_error(text: &str, e: &toml::de::Error) -> SpecError {
    let line = e
        .span()
        .map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count());
    SpecError::Syntax {
        line,
        message: eyeforge_core::text::one_line(e.message()),
    }
}

fn part<T: DeserializeOwned>(
    text: &str,
    table: DeTable<'_>,
    span: std::ops::Range<usize>,
) -> std::result::Result<T, SpecError> {
    T::deserialize(toml::de::Deserializer::from(toml::Spanned::new(
        span, table,
    )))
    .map_err(|e| toml_error(text, &e))
}

/// A [`ModelSpec::validate`] error as a spec error naming the key.
fn model_spec_error(e: ModelError) -> SpecError {
    match e {
        ModelError::BadSpec { field, message } => SpecError::Invalid {
            key: field,
            why: message,
        },
        ModelError::UnknownName {
            context,
            what,
            name,
            known,
        } => SpecError::Invalid {
            key: context,
            why: format!("unknown {what} `{name}`; known: {known}"),
        },
        other => SpecError::Invalid {
            key: "model".into(),
            why: other.to_string(),
        },
    }
}

impl BuildSpec {
    /// Parses and validates a build spec from TOML text. Errors carry the line and the key at
    /// fault, on one line.
    ///
    /// ```
    /// let spec = eyeforge_pipeline::build::BuildSpec::from_toml_str(r#"
    /// image = "slice.png"
    /// features = "features.json"
    /// [[structure]]
    /// name = "globe_outer"
    /// init = { rect = [1.0, 1.0, 300.0, 300.0] }
    /// evolve = "shrink"
    /// [[structure]]
    /// name = "globe_inner"
    /// init = { circle = [150.0, 150.0, 60.0] }
    /// evolve = "grow"
    /// [scale]
    /// method = "px_per_mm"
    /// px_per_mm = 12.0
    /// [surfaces]
    /// max_edge_mm = 0.5
    /// "#).unwrap();
    /// assert_eq!(spec.model.scale.px_per_mm, Some(12.0));
    /// assert_eq!(spec.surfaces.max_edge_mm, 0.5);
    /// ```
    pub fn from_toml_str(text: &str) -> std::result::Result<Self, SpecError> {
        let root = DeTable::parse(text).map_err(|e| toml_error(text, &e))?;
        let span = root.span();
        let mut seg = root.into_inner();
        let mut model = DeTable::new();
        let mut extras = DeTable::new();
        for key in MODEL_TABLES {
            if let Some((k, v)) = seg.remove_entry(key) {
                model.insert(k, v);
            }
        }
        for key in ["features", "surfaces"] {
            if let Some((k, v)) = seg.remove_entry(key) {
                extras.insert(k, v);
            }
        }
        let segment: SegmentSpec = part(text, seg, span.clone())?;
        segment.validate()?;
        let model: ModelSpec = part(text, model, span.clone())?;
        model.validate().map_err(model_spec_error)?;
        let extras: BuildExtras = part(text, extras, span)?;
        extras.surfaces.validate()?;
        if let Some(f) = &extras.features {
            if f.as_os_str().is_empty() {
                return Err(SpecError::Invalid {
                    key: "features".into(),
                    why: "the path is empty; name a features.json or remove the key".into(),
                });
            }
        }
        // No [[structure]] at all: the automatic initialisation proposes all five.
        for name in REQUIRED_STRUCTURES {
            if !segment.structures.is_empty() && !segment.structures.iter().any(|s| s.name == name)
            {
                return Err(SpecError::Invalid {
                    key: "structure".into(),
                    why: format!(
                        "a build needs a [[structure]] named \"{name}\" (the model is built from both wall surfaces, globe_outer and globe_inner)"
                    ),
                });
            }
        }
        Ok(Self {
            segment,
            model,
            features: extras.features,
            surfaces: extras.surfaces,
        })
    }
}

/// A build spec resolved against its image and its features file.
#[derive(Debug)]
pub struct BuildPlan {
    /// The segmentation plan.
    pub segment: SegmentPlan,
    /// The model spec, with the manual features loaded.
    pub model: ModelSpec,
    /// The features file, when the spec names one.
    pub features_path: Option<PathBuf>,
    /// How surfaces are written.
    pub surfaces: SurfaceSpec,
}

/// Reads `features.json` at `path` with the model crate's [`Features`] and validates it.
///
/// # Errors
/// The file cannot be read, does not parse, names an unknown structure or has a non-finite
/// point: a one-line error that names the file.
pub fn load_features(path: &Path) -> Result<Features> {
    parse_features(path, &crate::input::read_text(path)?)
}

/// [`load_features`] on text already read from `path` (which names it in errors).
///
/// # Errors
/// As [`load_features`], but for reading.
pub fn parse_features(path: &Path, text: &str) -> Result<Features> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let f = Features::from_json(text).map_err(|e| features_error(path, e))?;
    f.validate().map_err(|e| features_error(path, e))?;
    Ok(f)
}

fn features_error(path: &Path, e: ModelError) -> Error {
    let source = match e {
        ModelError::FeaturesParse(m) => SpecError::Syntax {
            line: None,
            message: format!(
                "does not parse as feature points ({}); expected {{\"structure\": [[x, y], …], …}} in pixels",
                eyeforge_core::text::one_line(&m)
            ),
        },
        ModelError::UnknownName { name, known, .. } => SpecError::Syntax {
            line: None,
            message: format!("names unknown structure `{name}`; known: {known}"),
        },
        ModelError::BadSpec { field, message } => SpecError::Invalid {
            key: field,
            why: message,
        },
        other => SpecError::Syntax {
            line: None,
            message: other.to_string(),
        },
    };
    Error::Spec {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads, validates and resolves the build spec at `spec_path`: the features file it names,
/// the image, and the segmentation plan. `max_pixels` overrides the spec's image limit.
pub fn plan_file(spec_path: &Path, max_pixels: Option<u64>) -> Result<BuildPlan> {
    let text = crate::input::read_text(spec_path)?;
    let spec = BuildSpec::from_toml_str(&text).map_err(|source| Error::Spec {
        path: spec_path.to_path_buf(),
        source,
    })?;
    let base = spec_path.parent().unwrap_or(Path::new("."));
    let features = match &spec.features {
        Some(rel) => {
            let p = base.join(rel);
            let f = load_features(&p)?;
            Some((p, f))
        }
        None => None,
    };
    let image_path = base.join(&spec.segment.image);
    let opts = LoadOptions {
        max_pixels: max_pixels
            .or(spec.segment.max_pixels)
            .unwrap_or(LoadOptions::default().max_pixels),
        memory: crate::memory::memory_budget(),
        ignore_orientation: spec.segment.ignore_orientation,
    };
    let (image, notes) = eyeforge_imageio::load_noted(&image_path, &opts)?;
    let mut p = plan(spec, features, spec_path, base, image_path, image)?;
    p.segment.notes = notes;
    Ok(p)
}

/// Resolves a parsed build spec against a loaded image and features file. `base` is where
/// relative mask paths are found; `spec_path` names the spec in messages.
pub fn plan(
    spec: BuildSpec,
    features: Option<(PathBuf, Features)>,
    spec_path: &Path,
    base: &Path,
    image_path: PathBuf,
    image: Image,
) -> Result<BuildPlan> {
    let segment = segment::plan(&spec.segment, spec_path, base, image_path, image)?;
    let mut model = spec.model;
    let mut features_path = None;
    if let Some((path, f)) = features {
        for name in f.0.keys() {
            if !segment.structures.iter().any(|s| &s.name == name) {
                return Err(Error::Spec {
                    path,
                    source: SpecError::Syntax {
                        line: None,
                        message: format!(
                            "has points for structure `{name}`, which the build spec does not segment; add a [[structure]] named {name:?} or remove its points"
                        ),
                    },
                });
            }
        }
        model.features = f;
        features_path = Some(path);
    }
    Ok(BuildPlan {
        segment,
        model,
        features_path,
        surfaces: spec.surfaces,
    })
}

/// What a build produced.
#[derive(Clone, Debug)]
pub struct BuildOutput {
    /// The segmentation (`segmentation/contours.json`).
    pub segmentation: Segmentation,
    /// The model (`model.json`).
    pub model: Model,
}

/// The model stage's input: per structure, the outer boundaries of its contours (pixels,
/// closed, the closing edge implied). Holes are left out — the model takes the region a
/// structure's outer boundary encloses — and reported in the returned notes.
pub fn model_input(seg: &Segmentation) -> (BTreeMap<StructureName, Vec<Vec<Point2>>>, Vec<String>) {
    let mut notes = Vec::new();
    let map = seg
        .structures
        .iter()
        .map(|s| {
            let holes = s.contours.iter().filter(|c| c.hole).count();
            if holes > 0 {
                notes.push(format!(
                    "{}: {holes} hole(s) in the segmentation ignored (the model uses outer boundaries)",
                    s.name
                ));
            }
            let polys = s
                .contours
                .iter()
                .filter(|c| !c.hole)
                .map(|c| c.points.clone())
                .collect();
            (s.name.clone(), polys)
        })
        .collect();
    (map, notes)
}

/// A model-stage error as a pipeline error naming the spec, the structure and what to fix.
pub fn model_error(spec_path: &Path, e: ModelError) -> Error {
    let structure = |name: String, why: String| Error::Structure {
        path: spec_path.to_path_buf(),
        structure: name,
        why,
    };
    match e {
        ModelError::MissingStructure { name, hint } => {
            structure(name, format!("is missing from the segmentation; {hint}"))
        }
        ModelError::EmptyStructure { name } => structure(
            name,
            "has no contour with at least 3 points (it failed to segment); adjust its init or parameters in the spec".into(),
        ),
        ModelError::NonFinite {
            name,
            contour,
            index,
        } => structure(
            name,
            format!("contour {contour}, point {index} is NaN or infinite; repair the contour"),
        ),
        ModelError::BadProfile { name, message } => structure(name, message),
        ModelError::BadSpec { .. } | ModelError::UnknownName { .. } => Error::Spec {
            path: spec_path.to_path_buf(),
            source: model_spec_error(e),
        },
        ModelError::Assembly { ref at_px, .. } if !at_px.is_empty() => Error::ModelAt {
            at_px: at_px.clone(),
            message: format!("{}: model: {e}", spec_path.display()),
            segmentation: None,
        },
        other => Error::model(format_args!("{}: model", spec_path.display()), other),
    }
}

/// Builds the model of a segmentation with `spec` ([`eyeforge_model::build`]); notes about
/// the input (ignored holes) are prepended to the model's warnings.
pub fn build_model(seg: &Segmentation, spec: &ModelSpec, spec_path: &Path) -> Result<Model> {
    build_prepared_model(&prepare_model(seg, spec, spec_path)?, spec, spec_path)
}

/// A segmentation prepared for the model: contours checked, frame estimated, section traced
/// ([`eyeforge_model::Prepared`]), with the notes about the input; see [`prepare_model`].
#[derive(Clone, Debug)]
pub struct PreparedModel {
    prep: eyeforge_model::Prepared,
    notes: Vec<String>,
}

impl PreparedModel {
    /// Whether this was prepared with `spec`, but for its feature points.
    pub fn matches(&self, spec: &ModelSpec) -> bool {
        self.prep.matches(spec)
    }
}

/// The first half of [`build_model`] ([`eyeforge_model::prepare`]): what does not depend on
/// the feature points, so that an interactive editor computes it once per segmentation and
/// spec.
///
/// # Errors
/// As [`build_model`].
pub fn prepare_model(
    seg: &Segmentation,
    spec: &ModelSpec,
    spec_path: &Path,
) -> Result<PreparedModel> {
    let (contours, notes) = model_input(seg);
    let prep = eyeforge_model::prepare(&contours, spec).map_err(|e| model_error(spec_path, e))?;
    Ok(PreparedModel { prep, notes })
}

/// The second half of [`build_model`] ([`eyeforge_model::build_prepared`]): the same model,
/// bit for bit, as [`build_model`] gives for `spec`.
///
/// # Errors
/// As [`build_model`].
pub fn build_prepared_model(
    prep: &PreparedModel,
    spec: &ModelSpec,
    spec_path: &Path,
) -> Result<Model> {
    let mut model =
        eyeforge_model::build_prepared(&prep.prep, spec).map_err(|e| model_error(spec_path, e))?;
    if !prep.notes.is_empty() {
        model.warnings.splice(0..0, prep.notes.iter().cloned());
    }
    Ok(model)
}

/// Parses a segmentation (`contours.json`, as `eyeforge segment`, `eyeforge build` and the
/// workbench write it) read from `path`, checked against the plan: an image of the same size
/// and the spec's structures, each with finite points.
///
/// # Errors
/// [`Error::Usage`] naming `path` and what is wrong.
pub fn parse_segmentation(
    path: &Path,
    text: &str,
    plan: &segment::SegmentPlan,
) -> Result<Segmentation> {
    let bad = |why: String| Error::Usage(format!("{}: {why}", path.display()));
    let seg: Segmentation = serde_json::from_str(text)
        .map_err(|e| bad(format!("not a segmentation (contours.json): {e}")))?;
    let (w, h) = (plan.image.width, plan.image.height);
    if (seg.width, seg.height) != (w, h) {
        return Err(bad(format!(
            "a segmentation of a {}×{} image, but {} is {w}×{h}",
            seg.width,
            seg.height,
            plan.image_path.display()
        )));
    }
    let mut have: Vec<&str> = seg.structures.iter().map(|s| s.name.as_str()).collect();
    let mut want: Vec<&str> = plan.structures.iter().map(|s| s.name.as_str()).collect();
    have.sort_unstable();
    want.sort_unstable();
    if have != want {
        return Err(bad(format!(
            "has the structures {have:?}, but {} segments {want:?}",
            plan.spec_path.display()
        )));
    }
    for st in &seg.structures {
        let finite = st
            .contours
            .iter()
            .flat_map(|c| &c.points)
            .all(|p| p.x.is_finite() && p.y.is_finite());
        if !finite {
            return Err(bad(format!("{}: a contour point is not finite", st.name)));
        }
    }
    Ok(seg)
}

/// Builds the model of `plan` from a segmentation made before (the workbench's
/// `contours.json`, hand corrections included) instead of segmenting.
///
/// # Errors
/// As [`build_model`].
pub fn run_from(plan: &BuildPlan, segmentation: Segmentation) -> Result<BuildOutput> {
    model_of(plan, segmentation)
}

/// Segments and builds the model of `plan`.
pub fn run(
    plan: &BuildPlan,
    opts: &RunOptions,
    observer: &mut dyn FnMut(Event<'_>) -> Control,
) -> Result<BuildOutput> {
    let mut segmentation = segment::run(&plan.segment, opts, observer)?;
    // The zones of the refinement in the model's frame are placed by this build's model spec.
    crate::refine::run(
        &mut segmentation,
        &plan.segment,
        opts.rerun.as_ref(),
        Some(&plan.model),
        observer,
    );
    model_of(plan, segmentation)
}

fn model_of(plan: &BuildPlan, segmentation: Segmentation) -> Result<BuildOutput> {
    let model = match build_model(&segmentation, &plan.model, &plan.segment.spec_path) {
        Ok(m) => m,
        Err(Error::ModelAt { message, at_px, .. }) => {
            return Err(Error::ModelAt {
                message,
                at_px,
                segmentation: Some(Box::new(segmentation)),
            })
        }
        Err(e) => return Err(e),
    };
    Ok(BuildOutput {
        segmentation,
        model,
    })
}

/// One tissue's surface files.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SurfaceFile {
    /// Tissue name.
    pub tissue: String,
    /// Triangles.
    pub triangles: usize,
    /// Vertices.
    pub vertices: usize,
    /// Enclosed volume of the mesh, mm³ (compare the tissue's Pappus volume).
    pub mesh_volume_mm3: f64,
    /// Whether the mesh is closed and manifold (every edge shared by two triangles).
    pub closed_manifold: bool,
    /// Files written, relative to the output directory.
    pub files: Vec<String>,
}

/// Estimated triangle count of [`Model::surfaces`] at `max_edge_mm` (the same angular step
/// and profile subdivision).
pub fn estimate_triangles(model: &Model, max_edge_mm: f64) -> f64 {
    let rmax = model
        .tissues
        .iter()
        .flat_map(|t| t.region.iter().map(|p| p.x))
        .fold(0.0, f64::max);
    let n = eyeforge_geometry::segments_for(max_edge_mm, rmax) as f64;
    // Profile vertices: every chain is resampled with steps of at most max_edge_mm.
    let vertices: f64 = model
        .tissues
        .iter()
        .flat_map(|t| t.chains.iter())
        .filter_map(|cr| model.chains.get(cr.chain))
        .map(|c| {
            let len: f64 = c.samples.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            (len / max_edge_mm).ceil().max(1.0)
        })
        .sum();
    2.0 * n * vertices
}

/// Whether `spec`'s resolution stays within [`MAX_TRIANGLES`] for `model`; the message
/// says what the edge would do, for the caller to name the spec or the flag it came from.
///
/// # Errors
/// `would make about … million triangles …`.
pub fn check_surfaces(model: &Model, spec: &SurfaceSpec) -> std::result::Result<(), String> {
    let est = estimate_triangles(model, spec.max_edge_mm);
    if est > MAX_TRIANGLES {
        return Err(format!(
            "would make about {:.1} million triangles (limit {:.0} million); use a larger max_edge_mm",
            est / 1e6,
            MAX_TRIANGLES / 1e6
        ));
    }
    Ok(())
}

/// Writes the surfaces of revolution of every tissue into `surfaces/` under `prefix`, in the
/// formats of `spec`.
///
/// # Errors
/// A resolution that would exceed [`MAX_TRIANGLES`] (bad input), a surface the model
/// cannot revolve, or a write failure.
pub fn write_surfaces(
    out: &OutputDir,
    prefix: &str,
    model: &Model,
    spec: &SurfaceSpec,
) -> Result<Vec<SurfaceFile>> {
    let mut formats = spec.formats.clone();
    formats.sort();
    formats.dedup();
    if formats.is_empty() {
        return Ok(Vec::new());
    }
    check_surfaces(model, spec)
        .map_err(|m| Error::Usage(format!("surfaces: max_edge_mm = {} {m}", spec.max_edge_mm)))?;
    let meshes = model
        .surfaces(spec.max_edge_mm)
        .map_err(|e| Error::model("surfaces", e))?;
    use rayon::prelude::*;
    // A tissue's volume and manifold check, or one file written.
    enum Done {
        Checks(f64, bool),
        File(String),
    }
    // Every file, and every tissue's checks, on its own task: the sclera's OBJ alone is tens
    // of megabytes of formatted text at 60 px/mm.
    let jobs: Vec<(usize, Option<SurfaceFormat>)> = (0..meshes.len())
        .flat_map(|i| std::iter::once((i, None)).chain(formats.iter().map(move |f| (i, Some(*f)))))
        .collect();
    let done: Vec<(usize, Done)> = jobs
        .into_par_iter()
        .map(|(i, f)| -> Result<_> {
            let (name, mesh) = &meshes[i];
            let Some(f) = f else {
                let ok = mesh.check_closed_manifold().is_ok();
                return Ok((i, Done::Checks(mesh.volume(), ok)));
            };
            let rel = format!("surfaces/{name}.{}", f.extension());
            let file = format!("{prefix}{rel}");
            match f {
                SurfaceFormat::Stl => out.write_with(&file, |w| mesh.write_stl_binary(w))?,
                SurfaceFormat::Obj => out.write_with(&file, |w| mesh.write_obj(w))?,
                SurfaceFormat::Ply => out.write_with(&file, |w| mesh.write_ply_binary(w))?,
            }
            Ok((i, Done::File(rel)))
        })
        .collect::<Result<_>>()?;
    let files = meshes
        .iter()
        .enumerate()
        .map(|(i, (name, mesh))| {
            let mine = || done.iter().filter(move |d| d.0 == i).map(|d| &d.1);
            let (mesh_volume_mm3, closed_manifold) = mine()
                .find_map(|d| match d {
                    Done::Checks(v, ok) => Some((*v, *ok)),
                    Done::File(_) => None,
                })
                .unwrap_or((f64::NAN, false));
            SurfaceFile {
                tissue: name.clone(),
                triangles: mesh.triangles.len(),
                vertices: mesh.vertices.len(),
                mesh_volume_mm3,
                closed_manifold,
                // In the formats' order, as before.
                files: mine()
                    .filter_map(|d| match d {
                        Done::File(f) => Some(f.clone()),
                        Done::Checks(..) => None,
                    })
                    .collect(),
            }
        })
        .collect();
    Ok(files)
}

/// What the figures and the report are drawn from besides the model.
pub struct ReportContext<'a> {
    /// Title of the report.
    pub title: String,
    /// The slice image (RGB8) and its segmentation, for image models.
    pub image: Option<(ImageView<'a>, &'a Segmentation)>,
    /// Known true values of measurements (phantoms), shown next to the model's.
    pub truth: Option<&'a [TruthRow]>,
}

/// Writes `model.json`, `surfaces/`, the figures (`axis.png` and `features.png` for image
/// models, `section.png` always) and `report.html` under `prefix`.
pub fn write_model_outputs(
    out: &OutputDir,
    prefix: &str,
    model: &Model,
    surfaces: &SurfaceSpec,
    ctx: &ReportContext<'_>,
) -> Result<Vec<SurfaceFile>> {
    out.write_json(&format!("{prefix}model.json"), model)?;
    let files = write_surfaces(out, prefix, model, surfaces)?;
    let mut figs = Vec::new();
    let png = |name: &str, f: &figures::Figure| -> Result<Vec<u8>> {
        let bytes = f.png().map_err(|e| {
            Error::io(
                out.target().join(format!("{prefix}{name}")),
                std::io::Error::other(e.to_string()),
            )
        })?;
        out.write(&format!("{prefix}{name}"), &bytes)?;
        Ok(bytes)
    };
    if let Some((view, seg)) = &ctx.image {
        if let Some(f) = figures::axis_figure(view, seg, model) {
            figs.push(figures::Embedded {
                file: "axis.png".into(),
                caption: "The symmetry axis on the image (cf. Dai et al. 2010, Fig. 6): the segmented contours, the axis (dashed, white), the anterior corneal apex (green), the posterior pole (red) and the equatorial diameter that sets the circumference scale (orange); where tissue attached to the globe was cut off the outer wall, white dots where the outline leaves and rejoins the wall and a red × at the centre of what was cut.".into(),
                png: png("axis.png", &f)?,
            });
        }
        if let Some(f) = figures::features_figure(view, model) {
            figs.push(figures::Embedded {
                file: "features.png".into(),
                caption: "Feature points (red) and the spline profiles of every tissue boundary, mapped back onto the image (cf. Fig. 7); with the `mean` half both sides show the averaged profile.".into(),
                png: png("features.png", &f)?,
            });
        }
    }
    let sec = figures::section_figure(model);
    figs.push(figures::Embedded {
        file: "section.png".into(),
        caption: "Sectional view of the revolved model, the (r, z) regions mirrored to both sides of the axis (cf. Fig. 8f); anterior to the left, scale bar 5 mm with 1 mm ticks.".into(),
        png: png("section.png", &sec)?,
    });
    let html = figures::report_html(&figures::Report {
        title: &ctx.title,
        model,
        surfaces: &files,
        figures: &figs,
        segmentation: ctx.image.as_ref().map(|x| x.1),
        truth: ctx.truth,
    });
    out.write(&format!("{prefix}report.html"), html.as_bytes())?;
    Ok(files)
}

/// Writes a whole build under `prefix`: `segmentation/` (contours.json, overlay.png, φ when
/// kept), then [`write_model_outputs`].
pub fn write_build(
    out: &OutputDir,
    prefix: &str,
    rgb: &[u8],
    build: &BuildOutput,
    surfaces: &SurfaceSpec,
    title: &str,
) -> Result<Vec<SurfaceFile>> {
    let seg = &build.segmentation;
    write_segmentation(out, &format!("{prefix}segmentation/"), rgb, seg)?;
    let view = ImageView {
        rgb,
        width: seg.width,
        height: seg.height,
    };
    write_model_outputs(
        out,
        prefix,
        &build.model,
        surfaces,
        &ReportContext {
            title: title.into(),
            image: Some((view, seg)),
            truth: None,
        },
    )
}

/// The model of a schematic eye (`eyeforge schematic`), optionally with the outer axial length
/// changed to `axial_length` mm.
///
/// # Errors
/// [`Error::Usage`] naming `--axial-length` when it leaves too little vitreous; [`Error::Model`]
/// when the schematic eye cannot be built.
pub fn schematic_model(eye: SchematicEye, axial_length: Option<f64>) -> Result<Model> {
    if let Some(a) = axial_length {
        if !(a.is_finite() && a > 0.0) {
            return Err(Error::Usage(format!(
                "--axial-length {a}: must be a positive number of millimetres"
            )));
        }
    }
    eyeforge_model::schematic(eye, axial_length).map_err(|e| match e {
        ModelError::BadSpec { message, .. } => Error::Usage(format!(
            "--axial-length {}: {message}",
            axial_length.unwrap_or(f64::NAN)
        )),
        other => Error::model(format_args!("schematic eye {}", eye.name()), other),
    })
}

/// Writes a schematic eye into `out` (`model.json`, `surfaces/`, `section.png`,
/// `report.html`), whole or not at all.
pub fn write_schematic(
    eye: SchematicEye,
    axial_length: Option<f64>,
    surfaces: &SurfaceSpec,
    out: &Path,
    rules: &OutputRules,
) -> Result<(Model, Vec<SurfaceFile>)> {
    surfaces
        .validate()
        .map_err(|e| Error::Usage(e.to_string()))?;
    let model = schematic_model(eye, axial_length)?;
    let dir = OutputDir::create(out, rules)?;
    let title = match axial_length {
        Some(a) => format!("{} schematic eye, axial length {a} mm", eye.name()),
        None => format!("{} schematic eye", eye.name()),
    };
    let files = write_model_outputs(
        &dir,
        "",
        &model,
        surfaces,
        &ReportContext {
            title,
            image: None,
            truth: None,
        },
    )?;
    dir.commit()?;
    Ok((model, files))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEG: &str = r#"
image = "slice.png"
px_per_mm = 12.0
[[structure]]
name = "globe_outer"
init = { rect = [1.0, 1.0, 300.0, 300.0] }
evolve = "shrink"
[[structure]]
name = "globe_inner"
init = { circle = [150.0, 150.0, 60.0] }
evolve = "grow"
"#;

    fn err(text: &str) -> String {
        BuildSpec::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn a_segmentation_spec_is_a_build_spec() {
        let b = BuildSpec::from_toml_str(SEG).unwrap();
        assert_eq!(b.segment, SegmentSpec::from_toml_str(SEG).unwrap());
        assert_eq!(b.model, ModelSpec::default());
        assert_eq!(b.surfaces, SurfaceSpec::default());
        assert!(b.features.is_none());
    }

    #[test]
    fn model_tables_parse_and_unknown_keys_stay_errors() {
        let text = format!(
            "{SEG}\n[model]\nhalf = \"upper\"\n[axis]\nanterior = \"-x\"\n[scale]\nmethod = \"axial_length\"\naxial_length_mm = 24.0\n[tissue.lens]\nsource = \"navarro\"\n[surfaces]\nformats = [\"stl\"]\n"
        );
        let b = BuildSpec::from_toml_str(&text).unwrap();
        assert_eq!(b.model.model.half, eyeforge_model::HalfChoice::Upper);
        assert_eq!(b.model.tissue["lens"].source, "navarro");
        assert_eq!(b.surfaces.formats, vec![SurfaceFormat::Stl]);
        // Unknown keys in every part, with the line.
        let e = err(&format!("{SEG}[model]\nhalff = 1\n"));
        assert!(e.contains("halff") && e.starts_with("line 13"), "{e}");
        let e = err(&format!("{SEG}[surfaces]\nmax_edge = 1.0\n"));
        assert!(e.contains("max_edge"), "{e}");
        let e = err(&format!("bogus = 1\n{SEG}"));
        assert!(e.contains("bogus") && e.starts_with("line 1"), "{e}");
        let e = err(&SEG.replace("evolve = \"grow\"", "evolve = \"grow\"\nsgima = 1"));
        assert!(e.contains("sgima"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn bad_model_values_name_the_key() {
        let e = err(&format!("{SEG}[scale]\nmethod = \"px_per_mm\"\n"));
        assert!(e.contains("[scale] px_per_mm"), "{e}");
        let e = err(&format!("{SEG}[axis]\nstructures = [\"lenz\"]\n"));
        assert!(e.contains("lenz") && e.contains("[axis] structures"), "{e}");
        let e = err(&format!("{SEG}[tissue.cornea]\nsource = \"navarro\"\n"));
        assert!(e.contains("[tissue.cornea] source"), "{e}");
        let e = err(&format!("{SEG}[surfaces]\nmax_edge_mm = 0.0\n"));
        assert!(e.contains("max_edge_mm"), "{e}");
        let e = err(&format!("{SEG}features = \"\"\n"));
        assert!(e.contains("features"), "{e}");
        let e = err(&SEG.replace("globe_inner", "lens"));
        assert!(e.contains("globe_inner"), "{e}");
    }

    #[test]
    fn features_files_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.json");
        std::fs::write(&p, r#"{"lens": [[1.0, 2.0]]}"#).unwrap();
        assert_eq!(load_features(&p).unwrap().0["lens"], vec![[1.0, 2.0]]);
        std::fs::write(&p, r#"{"lenz": [[1.0, 2.0]]}"#).unwrap();
        let e = load_features(&p).unwrap_err().to_string();
        assert!(e.contains("f.json") && e.contains("lenz"), "{e}");
        std::fs::write(&p, "{not json").unwrap();
        let e = load_features(&p).unwrap_err().to_string();
        assert!(e.contains("f.json") && e.contains("does not parse"), "{e}");
        assert!(!e.contains('\n'));
        let e = load_features(&dir.path().join("missing.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.json"), "{e}");
    }

    #[test]
    fn schematic_surfaces_are_closed_and_counted() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("eye");
        let spec = SurfaceSpec {
            max_edge_mm: 1.0,
            formats: vec![SurfaceFormat::Stl, SurfaceFormat::Stl],
        };
        let (model, files) = write_schematic(
            SchematicEye::Gullstrand,
            None,
            &spec,
            &out,
            &OutputRules::new("schematic"),
        )
        .unwrap();
        assert_eq!(files.len(), model.tissues.len());
        for f in &files {
            assert!(f.closed_manifold, "{}", f.tissue);
            assert_eq!(f.files.len(), 1);
            let len = std::fs::metadata(out.join(&f.files[0])).unwrap().len();
            assert_eq!(len, 84 + 50 * f.triangles as u64);
            let t = model.tissue(&f.tissue).unwrap();
            assert!((f.mesh_volume_mm3 - t.volume_mm3).abs() < 0.01 * t.volume_mm3);
        }
        for f in ["model.json", "section.png", "report.html"] {
            assert!(out.join(f).is_file(), "{f}");
        }
        let e = write_schematic(
            SchematicEye::Navarro,
            Some(5.0),
            &spec,
            &out,
            &OutputRules::new("schematic"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("--axial-length"), "{e}");
        let tiny = SurfaceSpec {
            max_edge_mm: 0.001,
            ..SurfaceSpec::default()
        };
        let e = write_schematic(
            SchematicEye::Navarro,
            None,
            &tiny,
            &dir.path().join("x"),
            &OutputRules::new("schematic"),
        )
        .unwrap_err();
        assert!(e.to_string().contains("million triangles"), "{e}");
        assert!(!dir.path().join("x").exists());
    }
}
