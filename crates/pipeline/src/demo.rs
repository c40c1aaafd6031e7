//! `eyeforge demo`: the whole pipeline on an embedded default — a generated phantom slice,
//! segmented with its own spec, scored against its truth, then built into a model
//! ([`crate::build`]) whose measurements are compared with the phantom's
//! (`model_accuracy.json`).
//!
//! The model's scale uses the paper's circumference method (Dai et al. 2010, Eq. 15–16) with
//! `circumference_mm = π × truth.measurements.equatorial_diameter` ([`phantom_model_spec`]),
//! not the phantom's known `px_per_mm`: the scale is then *estimated from the image*, as for
//! a real slice, so its error (and the segmentation's effect on it) shows in
//! `model_accuracy.json`, while the individual phantom's true circumference replaces the
//! population constant 74.5 mm, which would otherwise bias every length by the individual's
//! deviation from it.

use std::path::Path;

use eyeforge_levelset::Control;
use eyeforge_model::{Model, ModelSpec, ScaleMethod};
use eyeforge_phantom::{Phantom, PhantomParams, Truth};

use crate::build::{build_model, write_model_outputs, ReportContext, SurfaceFile, SurfaceSpec};
use crate::error::{Error, Result};
use crate::figures::ImageView;
use crate::mesh::{mesh_model, mesh_size_message, write_mesh_files, MeshResult, MeshSpec};
use crate::model_accuracy::{model_accuracy, truth_rows, ModelAccuracy};
use crate::output::{write_segmentation, OutputDir, OutputRules};
use crate::phantom::{accuracy, slice_file_name, write_phantom, StructureAccuracy};
use crate::segment::{plan, run, Event, RunOptions, Segmentation};

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    /// The segmentation.
    pub segmentation: Segmentation,
    /// Its accuracy against the phantom's truth.
    pub accuracy: Vec<StructureAccuracy>,
    /// The model stage: the model, its surfaces and its accuracy, or why it failed.
    pub model: std::result::Result<DemoModel, String>,
}

/// The model part of a demo run.
#[derive(Debug)]
pub struct DemoModel {
    /// The model built from the segmentation.
    pub model: Model,
    /// The model's surfaces.
    pub surfaces: Vec<SurfaceFile>,
    /// The model against the phantom's truth.
    pub model_accuracy: ModelAccuracy,
    /// The finite-element mesh under `mesh/` (when asked for): its result, or why it failed.
    pub mesh: Option<std::result::Result<MeshResult, String>>,
}

/// Options of [`run_demo_with`].
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// How the model's surfaces are written (default: none, which keeps the demo's output
    /// small; `eyeforge demo --surfaces` writes STL, OBJ and PLY).
    pub surfaces: SurfaceSpec,
    /// The finite-element mesh of the model written under `mesh/` (`None`: no mesh).
    pub mesh: Option<MeshSpec>,
    /// Replace whatever the output directory holds ([`OutputRules::force`]).
    pub force: bool,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            surfaces: SurfaceSpec {
                formats: Vec::new(),
                ..SurfaceSpec::default()
            },
            mesh: None,
            force: false,
        }
    }
}

/// The demo's model of a phantom, in memory: generate, segment with the phantom's spec, build
/// with [`phantom_model_spec`] and score against the truth (what `model_accuracy.json` holds),
/// with the segmentation's scores. Used by `eyeforge bench model`.
pub fn score_phantom_model(
    params: &PhantomParams,
) -> Result<(Vec<StructureAccuracy>, Model, ModelAccuracy)> {
    score_phantom_model_scaled(params, ScaleMethod::Circumference)
}

/// [`score_phantom_model`] with the scale taken by `method`: `Circumference` as the demo
/// ([`phantom_model_spec`]), `PxPerMm` the phantom's true scale given (as from a ruler in the
/// photograph), which leaves the tissue shapes alone to be scored; other methods use the
/// truth's axial length or equatorial diameter as the known length.
pub fn score_phantom_model_scaled(
    params: &PhantomParams,
    method: ScaleMethod,
) -> Result<(Vec<StructureAccuracy>, Model, ModelAccuracy)> {
    let ph = crate::phantom::generate(params)?;
    score_generated_model(&ph, method)
}

/// [`score_phantom_model_scaled`] of a phantom already generated (`eyeforge bench model` also
/// reads its image, [`crate::edge_fit`]).
pub fn score_generated_model(
    ph: &Phantom,
    method: ScaleMethod,
) -> Result<(Vec<StructureAccuracy>, Model, ModelAccuracy)> {
    score_generated_model_with(ph, method, crate::phantom::InitMode::Oracle)
}

/// [`score_generated_model`] from the initial regions of `mode`
/// ([`crate::phantom::spec_with`]).
///
/// # Errors
/// As [`score_generated_model`], or no automatic initialisation.
pub fn score_generated_model_with(
    ph: &Phantom,
    method: ScaleMethod,
    mode: crate::phantom::InitMode,
) -> Result<(Vec<StructureAccuracy>, Model, ModelAccuracy)> {
    let seg = crate::phantom::segment_generated_with(ph, mode)?;
    let acc = accuracy(ph, &seg);
    let mut spec = phantom_model_spec(&ph.truth);
    spec.scale.method = method;
    match method {
        ScaleMethod::Circumference => {}
        ScaleMethod::PxPerMm => spec.scale.px_per_mm = Some(ph.truth.px_per_mm),
        ScaleMethod::AxialLength => {
            spec.scale.axial_length_mm = Some(ph.truth.measurements.axial_length)
        }
        ScaleMethod::VerticalDiameter => {
            spec.scale.diameter_mm = Some(ph.truth.measurements.equatorial_diameter)
        }
    }
    let model = build_model(&seg, &spec, Path::new("spec.toml"))?;
    let m = model_accuracy(&ph.truth, &model);
    Ok((acc, model, m))
}

/// The model spec of the demo for a phantom: defaults, with the circumference scale and
/// `circumference_mm = π × truth equatorial diameter` (module documentation).
pub fn phantom_model_spec(truth: &Truth) -> ModelSpec {
    let mut spec = ModelSpec::default();
    spec.scale.method = ScaleMethod::Circumference;
    spec.scale.circumference_mm = std::f64::consts::PI * truth.measurements.equatorial_diameter;
    spec
}

/// Runs the demo into `out` with the default options: `phantom/` (slice, labels, truth,
/// spec), `segmentation/` (contours.json, overlay.png), `accuracy.json`, and the model:
/// `model.json`, `surfaces/`, `axis.png`, `features.png`, `section.png`, `report.html`,
/// `model_accuracy.json`, and with [`DemoOptions::mesh`] the finite-element meshes and their
/// `quality.json` under `mesh/`.
pub fn run_demo(
    params: &PhantomParams,
    out: &Path,
    observer: &mut dyn FnMut(Event<'_>) -> Control,
) -> Result<DemoReport> {
    run_demo_with(params, out, &DemoOptions::default(), observer)
}

/// [`run_demo`] with options.
pub fn run_demo_with(
    params: &PhantomParams,
    out: &Path,
    opts: &DemoOptions,
    observer: &mut dyn FnMut(Event<'_>) -> Control,
) -> Result<DemoReport> {
    opts.surfaces
        .validate()
        .map_err(|e| crate::Error::Usage(e.to_string()))?;
    let dir = OutputDir::create(out, &OutputRules::new("demo").force(opts.force))?;
    let ph = crate::phantom::generate(params)?;
    let spec = write_phantom(&dir, "phantom/", &ph)?;
    let image = crate::phantom::image_of(&ph);
    let spec_path = out.join("phantom/spec.toml");
    let image_path = out.join("phantom").join(slice_file_name(params));
    let plan = plan(
        &spec,
        &spec_path,
        &dir.path().join("phantom"),
        image_path,
        image,
    )?;
    let mut seg = run(&plan, &RunOptions::default(), observer)?;
    let model_spec = phantom_model_spec(&ph.truth);
    crate::refine::run(&mut seg, &plan, None, Some(&model_spec), observer);
    seg.image = Path::new("../phantom").join(slice_file_name(params));
    write_segmentation(&dir, "segmentation/", &ph.rgb, &seg)?;
    let acc = accuracy(&ph, &seg);
    dir.write_json("accuracy.json", &acc)?;
    // The model stage (issue 3) is still being made robust: when it cannot assemble the
    // tissues of this phantom's segmentation, the demo keeps the segmentation results and
    // records why in `model_error.txt` instead of failing whole.
    let model = match build_model(&seg, &phantom_model_spec(&ph.truth), &spec_path) {
        Ok(model) => {
            let rows = truth_rows(&ph.truth);
            let surfaces = write_model_outputs(
                &dir,
                "",
                &model,
                &opts.surfaces,
                &ReportContext {
                    title: format!(
                        "eyeforge demo: phantom seed {} ({:?})",
                        ph.truth.params.seed, ph.truth.params.style
                    ),
                    image: Some((
                        ImageView {
                            rgb: &ph.rgb,
                            width: ph.width,
                            height: ph.height,
                        },
                        &seg,
                    )),
                    truth: Some(&rows),
                },
            )?;
            let macc = model_accuracy(&ph.truth, &model);
            dir.write_json("model_accuracy.json", &macc)?;
            // Like the model, a mesh that cannot be made leaves the rest of the demo standing
            // and says why in `mesh/mesh_error.txt`; but a size that gives more elements than
            // the limit is the caller's option, refused like any bad option (nothing written).
            let mesh = match &opts.mesh {
                None => None,
                Some(spec) => Some(match mesh_model(&model, spec) {
                    Ok(r) => {
                        write_mesh_files(
                            &dir,
                            "mesh/",
                            &model,
                            Path::new("../model.json"),
                            spec,
                            &r,
                        )?;
                        Ok(r)
                    }
                    Err(e) => {
                        if let Some(m) = mesh_size_message(spec.size, &e) {
                            return Err(Error::Usage(m));
                        }
                        let msg = e.to_string();
                        dir.write("mesh/mesh_error.txt", format!("{msg}\n").as_bytes())?;
                        Err(msg)
                    }
                }),
            };
            Ok(DemoModel {
                model,
                surfaces,
                model_accuracy: macc,
                mesh,
            })
        }
        Err(e) => {
            let msg = e.to_string();
            dir.write("model_error.txt", format!("{msg}\n").as_bytes())?;
            Err(msg)
        }
    };
    dir.commit()?;
    Ok(DemoReport {
        segmentation: seg,
        accuracy: acc,
        model,
    })
}
