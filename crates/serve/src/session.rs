//! One workbench session: its image, build spec, manual feature points, segmentation and
//! model. Everything here calls the library ([`eyeforge_pipeline`], [`eyeforge_pipeline::model`],
//! [`eyeforge_pipeline::geometry`]); the browser only draws what these functions return.
//!
//! The session keeps its spec in the form `eyeforge build` will read it back: after every
//! change the spec is written as TOML ([`Session::spec_toml`]) and parsed again with
//! [`BuildSpec::from_toml_str`], and the feature points go through the same JSON round trip
//! as `features.json` (rounded to 0.001 px), so the model the workbench shows is bit for bit
//! the model `eyeforge build` writes for the saved session.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use eyeforge_pipeline::build::{
    build_prepared_model, prepare_model, BuildSpec, PreparedModel, SurfaceSpec,
};
use eyeforge_pipeline::core::Point2;
use eyeforge_pipeline::geometry::{snap_to_polyline, Axis, ModelFrame};
use eyeforge_pipeline::imageio::{Image, LoadOptions};
use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::model::{Features, HalfChoice, Model, ModelSpec, SchematicEye, STRUCTURES};
use eyeforge_pipeline::phantom_gen::{PhantomParams, Style};
use eyeforge_pipeline::segment::{self, Event, RunOptions, Segmentation};
use eyeforge_pipeline::spec::{Evolve, InitShape, OneOrMany, Params, SegmentSpec, StructureSpec};
use serde::{Deserialize, Serialize};
use tokio::sync::broadcast;

use crate::error::{ApiError, ApiResult};

/// Name under which the spec is saved and which errors mention.
pub const SPEC_NAME: &str = "spec.toml";
/// Name of the saved feature points.
pub const FEATURES_NAME: &str = "features.json";
/// The segmentation a saved session keeps, so that reopening it does not segment again.
pub const CONTOURS_NAME: &str = "contours.json";

/// Least time between two streamed frames of a running segmentation (25 frames/s at most).
pub const FRAME_INTERVAL: std::time::Duration = std::time::Duration::from_millis(40);

/// Largest number of points per streamed contour (longer ones are thinned for display).
pub const MAX_FRAME_POINTS: usize = 1500;

/// Where the session started from.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Origin {
    /// An image file of the working directory.
    File {
        /// Its path, relative to the working directory.
        path: String,
    },
    /// An uploaded image.
    Upload {
        /// Its file name.
        name: String,
    },
    /// A generated phantom.
    Phantom {
        /// Seed.
        seed: u64,
        /// Style.
        style: Style,
        /// Scale, px/mm.
        px_per_mm: f64,
    },
    /// A saved session (a build spec) of the working directory.
    Spec {
        /// Its path, relative to the working directory.
        path: String,
    },
    /// A schematic eye (no image).
    Schematic {
        /// The eye.
        eye: SchematicEye,
        /// Outer axial length, mm, when changed.
        axial_length: Option<f64>,
    },
}

/// The session's slice image.
#[derive(Clone, Debug)]
pub struct ImageData {
    /// The file name it is saved under, next to the spec.
    pub name: String,
    /// The file's bytes (written unchanged on save, so `eyeforge build` decodes the same
    /// pixels).
    pub bytes: Arc<Vec<u8>>,
    /// The decoded image.
    pub image: Arc<Image>,
    /// A PNG of it for the browser.
    pub png: Arc<Vec<u8>>,
}

impl ImageData {
    /// Decodes `bytes` (named `name`) with the image crate of the pipeline.
    ///
    /// # Errors
    /// The bytes do not decode, or the image has more than `max_pixels` pixels.
    pub fn decode(name: &str, bytes: Vec<u8>, max_pixels: u64) -> ApiResult<Self> {
        let image = eyeforge_pipeline::imageio::decode(
            &bytes,
            &LoadOptions {
                max_pixels,
                ..LoadOptions::default()
            },
        )
        .map_err(|e| ApiError::from(e).prefixed(name))?;
        let png = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            Arc::new(bytes.clone())
        } else {
            let mut out = Vec::new();
            eyeforge_pipeline::imageio::write_png_rgb8(
                &mut out,
                image.width,
                image.height,
                &image.to_rgb8(),
            )
            .map_err(|e| ApiError::internal(format!("{name}: {e}")))?;
            Arc::new(out)
        };
        Ok(Self {
            name: name.to_string(),
            bytes: Arc::new(bytes),
            image: Arc::new(image),
            png,
        })
    }
}

impl ApiError {
    /// The message prefixed by `what: ` unless it already names it.
    pub fn prefixed(mut self, what: &str) -> Self {
        if !self.message.starts_with(what) {
            self.message = format!("{what}: {}", self.message);
        }
        self
    }
}

/// Refuses mask shapes: the page draws and shows rectangles, circles and polygons only.
fn refuse_masks(shapes: &[InitShape]) -> ApiResult<()> {
    if shapes.iter().any(|s| matches!(s, InitShape::Mask(_))) {
        return Err(ApiError::bad(
            "mask shapes are not supported by the workbench; use rect, circle or polygon",
        ));
    }
    Ok(())
}

/// One workbench session.
#[derive(Debug)]
pub struct Session {
    /// Where it started.
    pub origin: Origin,
    /// The slice (absent for schematic eyes).
    pub image: Option<ImageData>,
    /// The segmentation part of the spec (structures, their init regions and parameters).
    pub segment: Option<SegmentSpec>,
    /// The model part (`[model]`, `[axis]`, `[scale]`, `[tissue.X]`); `features` unused here.
    pub model_spec: ModelSpec,
    /// `[surfaces]`.
    pub surfaces: SurfaceSpec,
    /// Manual feature points, pixels, as picked (the model snaps them).
    pub features: Features,
    /// The last segmentation.
    pub segmentation: Option<Arc<Segmentation>>,
    /// The model of the last segmentation with the current spec and features.
    pub model: Option<Arc<Model>>,
    /// Why the model could not be built, when it could not.
    pub model_error: Option<String>,
    /// Where, image pixels, when one place is to blame (both sides of the axis).
    pub model_error_at: Vec<[f64; 2]>,
    /// Set while a segmentation runs; storing `true` stops it.
    pub cancel: Option<Arc<AtomicBool>>,
    /// Streamed events (JSON text) for the session's WebSockets.
    pub events: broadcast::Sender<Arc<str>>,
    /// Last request, for evicting idle sessions.
    pub last_used: Instant,
    /// Time of the last model build, ms.
    pub last_build_ms: Option<f64>,
    /// The segmentation prepared for the model (frame and traced section), kept so that a
    /// feature-point edit does not repeat it: valid while the segmentation (the same `Arc`)
    /// and the model spec but for its feature points are unchanged.
    prepared: Option<(Arc<Segmentation>, PreparedModel)>,
    /// The 3D view's surfaces of the current model, computed on its first request.
    view: Option<crate::view::ViewSurfaces>,
    /// The last mesh of the current model (dropped when the model changes).
    pub mesh: Option<Arc<crate::mesh::MeshArtifacts>>,
    /// The live simulation, if one was started. The slot itself is shared with the session's
    /// WebSockets, which send it drag commands without waiting for the session's lock.
    pub live: LiveSlot,
    /// What the session last autosaved (`None`: not autosaved).
    pub autosave: Option<crate::autosave::Mark>,
    /// The latest segmentations (runs and hand edits) by revision number, oldest first, for
    /// undo and redo through `PUT …/spec`; at most [`KEPT_REVISIONS`].
    revisions: std::collections::VecDeque<(u64, Arc<Segmentation>)>,
    /// The number the next revision gets.
    next_revision: u64,
}

/// How many segmentations a session keeps for undo (a phantom's five contours take tens of
/// kilobytes; a 4096² slide's a few megabytes).
pub const KEPT_REVISIONS: usize = 24;

/// Where a session keeps its live simulation.
pub type LiveSlot = Arc<std::sync::Mutex<Option<Arc<crate::live::LiveSim>>>>;

/// Rounds to 0.001 px: such values survive the JSON text round trip exactly.
fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// `features` after the round trip through features.json text.
pub fn canonical_features(f: &Features) -> ApiResult<Features> {
    let rounded = Features(
        f.0.iter()
            .filter(|(_, v)| !v.is_empty())
            .map(|(k, v)| {
                (
                    k.clone(),
                    v.iter().map(|p| [round3(p[0]), round3(p[1])]).collect(),
                )
            })
            .collect(),
    );
    let text =
        serde_json::to_string_pretty(&rounded).map_err(|e| ApiError::internal(e.to_string()))?;
    let back = Features::from_json(&text).map_err(|e| ApiError::internal(e.to_string()))?;
    back.validate().map_err(|e| ApiError::bad(e.to_string()))?;
    Ok(back)
}

/// A feature point as the API shows it.
#[derive(Clone, Debug, Serialize)]
pub struct ManualPoint {
    /// Structure whose contour it belongs to.
    pub structure: String,
    /// Index among that structure's manual points.
    pub index: usize,
    /// The point as picked, px.
    pub picked: [f64; 2],
    /// Where the model uses it: on the contour when snapped, else as picked, px.
    pub position: [f64; 2],
    /// Whether it snapped (within the snap radius of the contour).
    pub snapped: bool,
    /// Distance from the picked point to the nearest contour of the structure, px (absent
    /// before segmentation).
    pub distance_px: Option<f64>,
}

/// The symmetry axis on the image.
#[derive(Clone, Debug, Serialize)]
pub struct AxisView {
    /// Anterior corneal apex, px.
    pub apex: [f64; 2],
    /// Posterior pole, px.
    pub pole: [f64; 2],
    /// Unit direction toward the posterior pole.
    pub direction: [f64; 2],
    /// Angle of `direction`, degrees.
    pub angle_deg: f64,
    /// How it was found.
    pub method: String,
    /// Whether it was set by the user (`[axis] points`).
    pub manual: bool,
}

/// One boundary chain of the model drawn on the image.
#[derive(Clone, Debug, Serialize)]
pub struct ChainView {
    /// Index in the model's chains.
    pub id: usize,
    /// Tissue on one side.
    pub left: String,
    /// Tissue on the other side.
    pub right: String,
    /// `spline`, `axis` or `polyline`.
    pub kind: eyeforge_pipeline::model::ChainKind,
    /// Sampled spline, px, on each drawn side of the axis.
    pub sides: Vec<Vec<[f64; 2]>>,
    /// The spline's knots (feature points), px, on each drawn side.
    pub knots: Vec<Vec<[f64; 2]>>,
}

/// What is drawn over the image after a model build: axis, splines, feature points.
#[derive(Clone, Debug, Serialize)]
pub struct Overlay {
    /// The axis (absent without a model).
    pub axis: Option<AxisView>,
    /// Scale, px/mm.
    pub px_per_mm: Option<f64>,
    /// Which half the profiles come from.
    pub half: Option<HalfChoice>,
    /// The boundary chains mapped into the image.
    pub chains: Vec<ChainView>,
    /// The manual feature points with their snapping.
    pub manual: Vec<ManualPoint>,
    /// Snap radius, px.
    pub snap_radius_px: f64,
    /// Why there is no model, when there is none.
    pub model_error: Option<String>,
    /// Where, image pixels, when one place is to blame (the page rings it).
    pub model_error_at: Vec<[f64; 2]>,
    /// The model's warnings.
    pub warnings: Vec<String>,
    /// Time of the last model build, ms.
    pub build_ms: Option<f64>,
}

/// A structure as the API takes it.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StructureInput {
    /// Initial shapes (their union): `{"rect": [x0, y0, x1, y1]}`, `{"circle": [cx, cy, r]}`,
    /// `{"polygon": [[x, y], …]}`.
    pub init: Vec<InitShape>,
    /// `grow` (init inside the object) or `shrink` (outside).
    pub evolve: Evolve,
    /// Parameter overrides (keys of docs/spec.md).
    #[serde(default)]
    pub params: Params,
}

impl Session {
    /// A new session.
    pub fn new(origin: Origin, image: Option<ImageData>) -> Self {
        let (events, _) = broadcast::channel(256);
        Self {
            origin,
            image,
            segment: None,
            model_spec: ModelSpec::default(),
            surfaces: SurfaceSpec::default(),
            features: Features::default(),
            segmentation: None,
            model: None,
            model_error: None,
            model_error_at: Vec::new(),
            cancel: None,
            events,
            last_used: Instant::now(),
            last_build_ms: None,
            prepared: None,
            view: None,
            mesh: None,
            live: LiveSlot::default(),
            autosave: None,
            revisions: std::collections::VecDeque::new(),
            next_revision: 1,
        }
    }

    /// The revision number of the current segmentation (registered on first ask), `None`
    /// before any.
    pub fn revision(&mut self) -> Option<u64> {
        let seg = self.segmentation.clone()?;
        if let Some((r, _)) = self.revisions.iter().find(|(_, s)| Arc::ptr_eq(s, &seg)) {
            return Some(*r);
        }
        let r = self.next_revision;
        self.next_revision += 1;
        self.revisions.push_back((r, seg));
        while self.revisions.len() > KEPT_REVISIONS {
            self.revisions.pop_front();
        }
        Some(r)
    }

    /// Makes `seg` the current segmentation (a new revision); the mesh is dropped.
    pub fn set_segmentation(&mut self, seg: Segmentation) {
        self.segmentation = Some(Arc::new(seg));
        self.mesh = None;
        self.revision();
    }

    /// Makes the kept revision `rev` current again (undo and redo); returns whether it changed.
    ///
    /// # Errors
    /// 409 when that revision is no longer kept.
    pub fn restore_revision(&mut self, rev: u64) -> ApiResult<bool> {
        if self.revision() == Some(rev) {
            return Ok(false);
        }
        let seg = self
            .revisions
            .iter()
            .find(|(r, _)| *r == rev)
            .map(|(_, s)| s.clone())
            .ok_or_else(|| {
                ApiError::conflict(format!(
                    "segmentation revision {rev} is no longer kept (the last {KEPT_REVISIONS} are); \
                     segment again"
                ))
            })?;
        self.segmentation = Some(seg);
        self.mesh = None;
        Ok(true)
    }

    /// Corrects one structure's contours by hand (a brush or eraser stroke, or a dragged
    /// stretch: [`Segmentation::edited`]) and rebuilds the model.
    ///
    /// # Errors
    /// 409 while running or before segmentation; 404 unknown structure; 422 an edit the
    /// library refuses (its message says what to do instead).
    pub fn edit_contour(
        &mut self,
        structure: &str,
        edit: &eyeforge_pipeline::segment::ContourEdit,
    ) -> ApiResult<()> {
        self.not_running()?;
        let seg = self
            .segmentation
            .clone()
            .ok_or_else(|| ApiError::conflict("not segmented yet: segment the image first"))?;
        let edited = seg
            .edited(structure, edit)
            .ok_or_else(|| {
                ApiError::not_found(format!(
                    "the segmentation has no structure {structure:?}; segment it first"
                ))
            })?
            .map_err(|e| ApiError::unprocessable(format!("{structure}: {e}")))?;
        self.set_segmentation(edited);
        self.rebuild();
        Ok(())
    }

    /// Whether a page holds the session open: a WebSocket of it is connected (each holds a
    /// receiver of the session's events for as long as it is open).
    pub fn attached(&self) -> bool {
        self.events.receiver_count() > 0
    }

    /// Whether a segmentation is running.
    pub fn running(&self) -> bool {
        self.cancel.is_some()
    }

    fn not_running(&self) -> ApiResult<()> {
        if self.running() {
            Err(ApiError::conflict(
                "a segmentation is running; stop it or wait for it to finish",
            ))
        } else {
            Ok(())
        }
    }

    fn image(&self) -> ApiResult<&ImageData> {
        self.image
            .as_ref()
            .ok_or_else(|| ApiError::conflict("this session is a schematic eye and has no image"))
    }

    /// The build spec as `eyeforge build` reads it (`spec.toml`).
    ///
    /// # Errors
    /// 409 for sessions without an image or structures.
    pub fn spec_toml(&self) -> ApiResult<String> {
        let seg = self.segment.as_ref().ok_or_else(|| {
            ApiError::conflict(
                "the session has no structures yet; add one with PUT …/structures/NAME",
            )
        })?;
        let mut text = String::from(
            "# eyeforge workbench session. Reproduce: eyeforge build spec.toml --out build\n",
        );
        text += &format!("features = \"{FEATURES_NAME}\"\n");
        text += &seg.to_toml_string();
        let model = toml::to_string(&self.model_spec)
            .map_err(|e| ApiError::internal(format!("model spec: {e}")))?;
        text += "\n";
        text += &model;
        #[derive(Serialize)]
        struct S<'a> {
            surfaces: &'a SurfaceSpec,
        }
        let surf = toml::to_string(&S {
            surfaces: &self.surfaces,
        })
        .map_err(|e| ApiError::internal(format!("surfaces: {e}")))?;
        text += "\n";
        text += &surf;
        Ok(text)
    }

    /// Replaces the structures by the automatic initialisation's proposals from the image
    /// alone ([`eyeforge_pipeline::init::auto_init`], what `eyeforge init` writes): the
    /// globe's two walls, the lens, the iris and the ciliary body, with their channels and
    /// parameters. A scale already set is kept; otherwise the one estimated from the globe's
    /// size is taken. Returns what the initialisation found, a line each.
    ///
    /// # Errors
    /// 409 while segmenting or without an image; 422 when the image is not a section it can
    /// read (no tissue, no closed globe, no lens), the session unchanged.
    pub fn auto_structures(&mut self) -> ApiResult<Vec<String>> {
        self.not_running()?;
        let img = self.image()?.clone();
        let given = self.segment.as_ref().and_then(|s| s.px_per_mm);
        let auto = eyeforge_pipeline::init::auto_init(&img.image, given)
            .map_err(|e| ApiError::unprocessable(format!("{}: {e}", img.name)))?;
        let before = self.segment.clone();
        let mut spec = auto.spec(&img.name);
        if let Some(old) = &before {
            spec.defaults = old.defaults.clone();
            spec.max_pixels = old.max_pixels;
            spec.ignore_orientation = old.ignore_orientation;
        }
        self.segment = Some(spec);
        if let Err(e) = self
            .validate_against_image()
            .and_then(|()| self.canonicalize())
        {
            self.segment = before;
            return Err(e);
        }
        Ok(auto.notes)
    }

    /// The features.json text.
    pub fn features_json(&self) -> String {
        serde_json::to_string_pretty(&self.features).unwrap_or_else(|_| "{}".into())
    }

    /// Re-reads the spec from its own TOML text (as `eyeforge build` will), keeping the
    /// parsed values. Returns whether it is a complete build spec (else only a segmentation
    /// spec: `globe_outer` or `globe_inner` is still missing).
    ///
    /// # Errors
    /// 422 with the parser's message when the spec is invalid.
    pub fn canonicalize(&mut self) -> ApiResult<bool> {
        let text = self.spec_toml()?;
        match BuildSpec::from_toml_str(&text) {
            Ok(b) => {
                self.segment = Some(b.segment);
                self.model_spec = b.model;
                self.surfaces = b.surfaces;
                Ok(true)
            }
            Err(e) => {
                let seg = self
                    .segment
                    .as_ref()
                    .map(|s| s.to_toml_string())
                    .unwrap_or_default();
                let s = SegmentSpec::from_toml_str(&seg)
                    .map_err(|e2| ApiError::unprocessable(format!("{SPEC_NAME}: {e2}")))?;
                let missing = eyeforge_pipeline::build::REQUIRED_STRUCTURES
                    .iter()
                    .any(|n| !s.structures.iter().any(|x| &x.name == n));
                if !missing {
                    return Err(ApiError::unprocessable(format!("{SPEC_NAME}: {e}")));
                }
                self.segment = Some(s);
                Ok(false)
            }
        }
    }

    /// Sets (creates or replaces) a structure; the spec is validated by the library.
    ///
    /// # Errors
    /// 409 while running or without an image; 422 for invalid shapes or parameters.
    pub fn set_structure(&mut self, name: &str, input: StructureInput) -> ApiResult<()> {
        self.not_running()?;
        let img = self.image()?.clone();
        refuse_masks(&input.init)?;
        let before = self.segment.clone();
        let spec = self.segment.get_or_insert_with(|| SegmentSpec {
            image: img.name.clone().into(),
            px_per_mm: None,
            max_pixels: None,
            ignore_orientation: false,
            defaults: Params::default(),
            structures: Vec::new(),
        });
        // An edit keeps what the structure contains (set by a loaded spec.toml).
        let contains = spec
            .structures
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.contains.clone())
            .unwrap_or_default();
        let st = StructureSpec {
            name: name.to_string(),
            init: OneOrMany::Many(input.init),
            evolve: Some(input.evolve),
            contains,
            params: input.params,
        };
        match spec.structures.iter_mut().find(|s| s.name == name) {
            Some(s) => *s = st,
            None => spec.structures.push(st),
        }
        if let Err(e) = self.validate_against_image() {
            self.segment = before;
            return Err(e);
        }
        if let Err(e) = self.canonicalize() {
            self.segment = before;
            return Err(e);
        }
        Ok(())
    }

    /// Resolves the spec against the image (shapes inside the image, parameters in pixels).
    fn validate_against_image(&self) -> ApiResult<()> {
        let img = self.image()?;
        let spec = self
            .segment
            .as_ref()
            .ok_or_else(|| ApiError::conflict("no structures"))?;
        spec.validate()
            .map_err(|e| ApiError::unprocessable(format!("{SPEC_NAME}: {e}")))?;
        segment::plan(
            spec,
            Path::new(SPEC_NAME),
            Path::new("."),
            img.name.clone().into(),
            (*img.image).clone(),
        )?;
        Ok(())
    }

    /// Removes a structure.
    ///
    /// # Errors
    /// 404 unknown structure, 409 while running.
    pub fn remove_structure(&mut self, name: &str) -> ApiResult<()> {
        self.not_running()?;
        let spec = self
            .segment
            .as_mut()
            .ok_or_else(|| ApiError::not_found(format!("no structure {name:?}")))?;
        let n = spec.structures.len();
        spec.structures.retain(|s| s.name != name);
        for s in &mut spec.structures {
            s.contains.retain(|c| c != name);
        }
        if spec.structures.len() == n {
            return Err(ApiError::not_found(format!(
                "no structure {name:?} in the spec"
            )));
        }
        if spec.structures.is_empty() {
            self.segment = None;
            return Ok(());
        }
        self.canonicalize().map(|_| ())
    }

    /// Replaces the whole editable spec at once: the structures with `[defaults]` and
    /// `px_per_mm`, the model part (`[model]`, `[axis]`, `[scale]`, `[tissue.X]`) and the
    /// feature points, then rebuilds the model. The workbench's undo and redo restore a
    /// state with it. The image stays the session's own, whatever `segment.image` says.
    ///
    /// # Errors
    /// 409 while running, or structures for a session without an image; 422 for invalid
    /// shapes, parameters, model spec or points (and nothing changes).
    pub fn set_spec(
        &mut self,
        segment: Option<SegmentSpec>,
        model: ModelSpec,
        features: Features,
        revision: Option<u64>,
    ) -> ApiResult<()> {
        self.not_running()?;
        if let Some(r) = revision {
            if self.revision() != Some(r) && !self.revisions.iter().any(|(k, _)| *k == r) {
                return Err(ApiError::conflict(format!(
                    "segmentation revision {r} is no longer kept (the last {KEPT_REVISIONS} are); \
                     segment again"
                )));
            }
        }
        let segment = match segment.filter(|s| !s.structures.is_empty()) {
            Some(mut seg) => {
                let img = self.image()?;
                for st in &seg.structures {
                    refuse_masks(st.init.as_slice())?;
                }
                seg.image = img.name.clone().into();
                let cur = self.segment.as_ref();
                seg.max_pixels = cur.and_then(|c| c.max_pixels);
                seg.ignore_orientation = cur.is_some_and(|c| c.ignore_orientation);
                Some(seg)
            }
            None => None,
        };
        model
            .validate()
            .map_err(|e| ApiError::unprocessable(e.to_string()))?;
        let features = canonical_features(&features)?;
        let before = (
            self.segment.clone(),
            self.model_spec.clone(),
            self.features.clone(),
        );
        self.segment = segment;
        self.model_spec = model;
        self.features = features;
        if self.segment.is_some() {
            let r = self
                .validate_against_image()
                .and_then(|_| self.canonicalize());
            if let Err(e) = r {
                (self.segment, self.model_spec, self.features) = before;
                return Err(e);
            }
        }
        if let Some(r) = revision {
            self.restore_revision(r)?;
        }
        self.rebuild();
        Ok(())
    }

    /// Sets `[defaults]` and `px_per_mm`.
    ///
    /// # Errors
    /// 422 invalid values.
    pub fn set_defaults(&mut self, defaults: Params, px_per_mm: Option<f64>) -> ApiResult<()> {
        self.not_running()?;
        let before = self.segment.clone();
        let spec = self
            .segment
            .as_mut()
            .ok_or_else(|| ApiError::conflict("add a structure first"))?;
        spec.defaults = defaults;
        spec.px_per_mm = px_per_mm;
        let r = self
            .validate_against_image()
            .and_then(|_| self.canonicalize());
        if let Err(e) = r {
            self.segment = before;
            return Err(e);
        }
        Ok(())
    }

    /// Replaces the model part of the spec and rebuilds the model.
    ///
    /// # Errors
    /// 422 invalid spec.
    pub fn set_model_spec(&mut self, spec: ModelSpec) -> ApiResult<()> {
        self.not_running()?;
        spec.validate()
            .map_err(|e| ApiError::unprocessable(e.to_string()))?;
        let before = self.model_spec.clone();
        self.model_spec = spec;
        if self.segment.is_some() {
            if let Err(e) = self.canonicalize() {
                self.model_spec = before;
                return Err(e);
            }
        }
        self.rebuild();
        Ok(())
    }

    /// The model spec with the session's feature points, as `eyeforge build` resolves it.
    pub fn model_spec_with_features(&self) -> ModelSpec {
        let mut m = self.model_spec.clone();
        m.features = self.features.clone();
        m
    }

    /// Keeps a build's model, or its error and the place it names.
    fn take_model(&mut self, built: eyeforge_pipeline::Result<Model>) {
        self.model_error_at.clear();
        match built {
            Ok(m) => {
                self.model = Some(Arc::new(m));
                self.model_error = None;
            }
            Err(e) => {
                if let eyeforge_pipeline::Error::ModelAt { at_px, .. } = &e {
                    self.model_error_at = at_px.iter().map(|p| [p.x, p.y]).collect();
                }
                self.model = None;
                self.model_error = Some(e.to_string());
            }
        }
    }

    /// Rebuilds the model of the current segmentation
    /// ([`eyeforge_pipeline::build::build_model`], the frame reused), timing it.
    pub fn rebuild(&mut self) {
        let Some(seg) = self.segmentation.clone() else {
            self.model = None;
            self.model_error = None;
            return;
        };
        let t0 = Instant::now();
        self.mesh = None;
        let built = self.build_cached(&seg, &self.model_spec_with_features());
        self.take_model(built);
        self.last_build_ms = Some(t0.elapsed().as_secs_f64() * 1e3);
        // The 3D view asks for them as soon as the edit's reply is in: start them now.
        let _ = self.view_surfaces();
    }

    /// The 3D view's surfaces of the current model ([`crate::view`]): those computed for it
    /// already, or started now.
    pub fn view_surfaces(
        &mut self,
    ) -> Option<Arc<std::sync::OnceLock<ApiResult<crate::view::EncodedSurfaces>>>> {
        let m = self.model.as_ref()?;
        if !self.view.as_ref().is_some_and(|v| v.is_of(m)) {
            self.view = Some(crate::view::ViewSurfaces::spawn(
                m.clone(),
                self.view.as_ref(),
            ));
        }
        self.view.as_ref().map(|v| v.handle())
    }

    /// [`eyeforge_pipeline::build::build_model`] of `seg` with `spec`, reusing the prepared
    /// section when `seg` and the spec but for its feature points are those it was prepared for
    /// ([`build_prepared_model`] gives the same model, bit for bit).
    fn build_cached(
        &mut self,
        seg: &Arc<Segmentation>,
        spec: &ModelSpec,
    ) -> eyeforge_pipeline::Result<Model> {
        let path = Path::new(SPEC_NAME);
        let fresh = match &self.prepared {
            Some((s, p)) => !(Arc::ptr_eq(s, seg) && p.matches(spec)),
            None => true,
        };
        if fresh {
            self.prepared = None;
            self.prepared = Some((seg.clone(), prepare_model(seg, spec, path)?));
        }
        let (_, prep) = self.prepared.as_ref().expect("prepared above");
        build_prepared_model(prep, spec, path)
    }

    fn structure_polys(&self, structure: &str) -> Vec<Vec<Point2>> {
        self.segmentation
            .as_ref()
            .and_then(|s| s.structure(structure))
            .map(|s| {
                s.contours
                    .iter()
                    .filter(|c| !c.hole && c.points.len() >= 3)
                    .map(|c| c.points.clone())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Dai et al.'s snapping rule for a picked point, as [`eyeforge_pipeline::model::build`] applies it:
    /// [`snap_to_polyline`] against each contour of the structure within the snap radius;
    /// the nearest snapped position wins, else the point stays where it was picked.
    pub fn snap(&self, structure: &str, p: [f64; 2]) -> ([f64; 2], bool, Option<f64>) {
        let p = Point2::new(p[0], p[1]);
        let radius = self.model_spec.model.snap_radius_px;
        let mut best: Option<(Point2, f64)> = None;
        let mut nearest: Option<f64> = None;
        for poly in self.structure_polys(structure) {
            if let Some(n) = eyeforge_pipeline::geometry::nearest_on_polyline(p, &poly, true) {
                nearest = Some(nearest.map_or(n.distance, |d: f64| d.min(n.distance)));
            }
            let (q, snapped) = snap_to_polyline(p, &poly, true, radius);
            let d = (q - p).norm();
            if snapped && best.is_none_or(|b| d < b.1) {
                best = Some((q, d));
            }
        }
        match best {
            Some((q, _)) => ([q.x, q.y], true, nearest),
            None => ([p.x, p.y], false, nearest),
        }
    }

    /// The manual points with their snapping.
    pub fn manual_points(&self) -> Vec<ManualPoint> {
        let mut out = Vec::new();
        for (name, pts) in &self.features.0 {
            for (i, p) in pts.iter().enumerate() {
                let (position, snapped, distance_px) = self.snap(name, *p);
                out.push(ManualPoint {
                    structure: name.clone(),
                    index: i,
                    picked: *p,
                    position,
                    snapped,
                    distance_px,
                });
            }
        }
        out
    }

    fn check_point(&self, structure: &str, p: [f64; 2]) -> ApiResult<()> {
        if !STRUCTURES.contains(&structure) {
            return Err(ApiError::bad(format!(
                "unknown structure {structure:?}; known: {}",
                STRUCTURES.join(", ")
            )));
        }
        let img = self.image()?;
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(ApiError::bad(
                "the point is not finite; give x and y in pixels",
            ));
        }
        let (w, h) = (img.image.width as f64, img.image.height as f64);
        if p[0] < -0.5 || p[1] < -0.5 || p[0] > w - 0.5 || p[1] > h - 0.5 {
            return Err(ApiError::bad(format!(
                "point ({}, {}) lies outside the {w}×{h} image",
                p[0], p[1]
            )));
        }
        Ok(())
    }

    /// Adds a manual feature point and rebuilds the model; returns the point's index.
    ///
    /// # Errors
    /// 400 unknown structure or point outside the image; 409 while running.
    pub fn add_feature(&mut self, structure: &str, p: [f64; 2]) -> ApiResult<usize> {
        self.not_running()?;
        self.check_point(structure, p)?;
        let mut f = self.features.clone();
        let list = f.0.entry(structure.to_string()).or_default();
        list.push(p);
        let index = list.len() - 1;
        self.apply_features(canonical_features(&f)?, "added")?;
        Ok(index)
    }

    /// Takes `features` and rebuilds; when that breaks a model that was being built (a point
    /// far off its contour), the edit is undone and refused at once, instead of every later
    /// model request answering 409 until the point is deleted.
    fn apply_features(&mut self, features: Features, what: &str) -> ApiResult<()> {
        let had_model = self.model.is_some();
        let before = std::mem::replace(&mut self.features, features);
        self.rebuild();
        if let (true, Some(e)) = (had_model, self.model_error.clone()) {
            self.features = before;
            self.rebuild();
            return Err(ApiError::unprocessable(format!(
                "the point was not {what}: {e}"
            )));
        }
        Ok(())
    }

    /// Moves a manual feature point and rebuilds the model.
    ///
    /// # Errors
    /// 404 unknown point; as [`Session::add_feature`].
    pub fn move_feature(&mut self, structure: &str, index: usize, p: [f64; 2]) -> ApiResult<()> {
        self.not_running()?;
        self.check_point(structure, p)?;
        let mut f = self.features.clone();
        let slot = f
            .0
            .get_mut(structure)
            .and_then(|v| v.get_mut(index))
            .ok_or_else(|| ApiError::not_found(format!("no feature point {structure}/{index}")))?;
        *slot = p;
        self.apply_features(canonical_features(&f)?, "moved")
    }

    /// Deletes a manual feature point and rebuilds the model.
    ///
    /// # Errors
    /// 404 unknown point; 409 while running.
    pub fn delete_feature(&mut self, structure: &str, index: usize) -> ApiResult<()> {
        self.not_running()?;
        let mut f = self.features.clone();
        let list = f
            .0
            .get_mut(structure)
            .filter(|v| index < v.len())
            .ok_or_else(|| ApiError::not_found(format!("no feature point {structure}/{index}")))?;
        list.remove(index);
        self.features = canonical_features(&f)?;
        self.rebuild();
        Ok(())
    }

    /// Fixes the axis through two image points (`[axis] points`, anterior first), or back to
    /// the automatic axis with `None`; rebuilds the model.
    ///
    /// # Errors
    /// 422 invalid points; 409 while running.
    pub fn set_axis(&mut self, points: Option<[[f64; 2]; 2]>) -> ApiResult<()> {
        let mut m = self.model_spec.clone();
        m.axis.points = points.map(|p| p.map(|q| [round3(q[0]), round3(q[1])]));
        if points.is_some() {
            m.axis.angle_deg = None;
            m.axis.anterior = None;
        }
        self.set_model_spec(m)
    }

    /// The overlay of the current model.
    pub fn overlay(&self) -> Overlay {
        let mut ov = Overlay {
            axis: None,
            px_per_mm: None,
            half: None,
            chains: Vec::new(),
            manual: self.manual_points(),
            snap_radius_px: self.model_spec.model.snap_radius_px,
            model_error: self.model_error.clone(),
            model_error_at: self.model_error_at.clone(),
            warnings: Vec::new(),
            build_ms: self.last_build_ms,
        };
        let Some(model) = &self.model else { return ov };
        ov.warnings = model.warnings.clone();
        let f = &model.frame;
        ov.half = Some(f.half);
        ov.px_per_mm = f.px_per_mm;
        let (Some(ax), Some(ppm)) = (&f.axis, f.px_per_mm) else {
            return ov;
        };
        let apex = Point2::new(ax.point[0], ax.point[1]);
        let Ok(axis) = Axis::new(
            apex,
            eyeforge_pipeline::core::Vector2::new(ax.direction[0], ax.direction[1]),
        ) else {
            return ov;
        };
        let Ok(frame) = ModelFrame::new(&axis, apex, ppm) else {
            return ov;
        };
        ov.axis = Some(AxisView {
            apex: ax.point,
            pole: f.posterior_pole_px.unwrap_or(ax.point),
            direction: ax.direction,
            angle_deg: ax.angle_deg,
            method: ax.method.clone(),
            manual: self.model_spec.axis.points.is_some(),
        });
        let signs: &[f64] = match f.half {
            HalfChoice::Upper => &[1.0],
            HalfChoice::Lower => &[-1.0],
            HalfChoice::Mean => &[1.0, -1.0],
        };
        let map = |pts: &[Point2], s: f64| -> Vec<[f64; 2]> {
            pts.iter()
                .map(|q| {
                    let p = frame.to_image(s * q.x, q.y);
                    [p.x, p.y]
                })
                .collect()
        };
        for c in &model.chains {
            ov.chains.push(ChainView {
                id: c.id,
                left: c.left.clone(),
                right: c.right.clone(),
                kind: c.kind,
                sides: signs.iter().map(|&s| map(&c.samples, s)).collect(),
                knots: signs.iter().map(|&s| map(&c.features, s)).collect(),
            });
        }
        ov
    }

    /// Starts a segmentation of the current spec in a new thread; events go to the session's
    /// WebSockets; the results are stored in the session when it ends.
    ///
    /// # Errors
    /// 409 already running / no structures; 422 invalid spec.
    pub fn start_segmentation(
        &mut self,
        me: Arc<std::sync::Mutex<Session>>,
        only: Option<Vec<String>>,
    ) -> ApiResult<()> {
        self.not_running()?;
        let img = self.image()?.clone();
        let is_build = self.canonicalize()?;
        let spec = self
            .segment
            .clone()
            .ok_or_else(|| ApiError::conflict("no structures"))?;
        let rerun = match only {
            None => None,
            Some(names) => {
                let previous = self.segmentation.clone().ok_or_else(|| {
                    ApiError::conflict("nothing to keep: segment all structures first")
                })?;
                for n in &names {
                    if !spec.structures.iter().any(|s| &s.name == n) {
                        return Err(ApiError::not_found(format!(
                            "no structure {n:?} in the spec"
                        )));
                    }
                }
                for st in &spec.structures {
                    if !names.contains(&st.name) && previous.structure(&st.name).is_none() {
                        return Err(ApiError::conflict(format!(
                            "{} was not segmented before, so it cannot be kept: segment it too, \
                             or segment all structures",
                            st.name
                        )));
                    }
                }
                Some(segment::Rerun {
                    structures: names,
                    previous,
                })
            }
        };
        let plan = segment::plan(
            &spec,
            Path::new(SPEC_NAME),
            Path::new("."),
            img.name.clone().into(),
            (*img.image).clone(),
        )?;
        let cancel = Arc::new(AtomicBool::new(false));
        self.cancel = Some(cancel.clone());
        let tx = self.events.clone();
        let model_spec = self.model_spec_with_features();
        std::thread::Builder::new()
            .name("eyeforge-segment".into())
            .spawn(move || run_job(plan, model_spec, rerun, is_build, cancel, tx, me))
            .map_err(|e| {
                ApiError::internal(format!("cannot start the segmentation thread: {e}"))
            })?;
        Ok(())
    }

    /// Asks a running segmentation to stop; returns whether one was running.
    pub fn stop(&self) -> bool {
        match &self.cancel {
            Some(c) => {
                c.store(true, Ordering::Relaxed);
                true
            }
            None => false,
        }
    }
}

fn send(tx: &broadcast::Sender<Arc<str>>, v: serde_json::Value) {
    let _ = tx.send(Arc::from(v.to_string()));
}

/// Contours as arrays of `[x, y]`, thinned to at most [`MAX_FRAME_POINTS`] points each and
/// scaled by `scale` (pyramid levels).
pub fn contour_arrays(
    contours: &[eyeforge_pipeline::contour::Contour],
    scale: f64,
) -> Vec<serde_json::Value> {
    contours
        .iter()
        .map(|c| {
            let step = c.points.len().div_ceil(MAX_FRAME_POINTS).max(1);
            let pts: Vec<[f64; 2]> = c
                .points
                .iter()
                .step_by(step)
                .map(|p| [round3(p.x * scale), round3(p.y * scale)])
                .collect();
            serde_json::json!({ "hole": c.hole, "points": pts })
        })
        .collect()
}

fn run_job(
    plan: segment::SegmentPlan,
    model_spec: ModelSpec,
    rerun: Option<segment::Rerun>,
    is_build: bool,
    cancel: Arc<AtomicBool>,
    tx: broadcast::Sender<Arc<str>>,
    me: Arc<std::sync::Mutex<Session>>,
) {
    let t0 = Instant::now();
    let mut last = t0 - 2 * FRAME_INTERVAL;
    let mut frames = 0usize;
    let mut current = String::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let opts = RunOptions {
            rerun,
            ..RunOptions::default()
        };
        let mut observer = |ev: Event<'_>| {
            if cancel.load(Ordering::Relaxed) {
                return Control::Stop;
            }
            match ev {
                Event::Started {
                    index,
                    total,
                    name,
                    max_iterations,
                } => {
                    current = name.to_string();
                    send(
                        &tx,
                        serde_json::json!({
                            "type": "started", "index": index, "total": total,
                            "structure": name, "max_iterations": max_iterations,
                        }),
                    );
                }
                Event::Progress { index, progress } => {
                    if last.elapsed() >= FRAME_INTERVAL {
                        last = Instant::now();
                        frames += 1;
                        let scale = (1u64 << progress.level.min(16)) as f64;
                        let contours = eyeforge_pipeline::contour::zero_contours(progress.phi);
                        send(
                            &tx,
                            serde_json::json!({
                                "type": "frame", "index": index, "structure": current,
                                "level": progress.level, "iteration": progress.iteration,
                                "max_iterations": progress.max_iterations,
                                "area_px": progress.area_px,
                                "elapsed_s": t0.elapsed().as_secs_f64(),
                                "frames": frames,
                                "contours": contour_arrays(&contours, scale),
                            }),
                        );
                    }
                }
                Event::Finished { index, result } => {
                    send(
                        &tx,
                        serde_json::json!({
                            "type": "finished", "index": index, "structure": result.name,
                            "iterations": result.iterations, "stopped_by": result.stopped_by,
                            "seconds": result.seconds, "warnings": result.warnings,
                            "contours": contour_arrays(&result.contours, 1.0),
                        }),
                    );
                }
                Event::Refined { index, result } => {
                    send(
                        &tx,
                        serde_json::json!({
                            "type": "refined", "index": index, "structure": result.name,
                            "warnings": result.warnings,
                            "contours": contour_arrays(&result.contours, 1.0),
                        }),
                    );
                }
            }
            Control::Continue
        };
        let mut seg = segment::run(&plan, &opts, &mut observer)?;
        // The refinements placed in the model's frame, by this session's model spec.
        eyeforge_pipeline::refine::run(
            &mut seg,
            &plan,
            opts.rerun.as_ref(),
            Some(&model_spec),
            &mut observer,
        );
        Ok::<_, eyeforge_pipeline::Error>(seg)
    }));
    let seconds = t0.elapsed().as_secs_f64();
    let fps = if seconds > 0.0 {
        frames as f64 / seconds
    } else {
        0.0
    };
    let mut s = me.lock().unwrap_or_else(|e| e.into_inner());
    s.cancel = None;
    match result {
        Ok(Ok(seg)) => {
            s.set_segmentation(seg);
            if is_build {
                // The model `eyeforge build` makes (build_model), its frame kept for edits.
                let t1 = Instant::now();
                let seg = s.segmentation.clone().unwrap();
                let built = s.build_cached(&seg, &model_spec);
                s.take_model(built);
                s.last_build_ms = Some(t1.elapsed().as_secs_f64() * 1e3);
            } else {
                s.model = None;
                s.model_error =
                    Some("the model needs structures named globe_outer and globe_inner".into());
            }
            // Saved before "done" goes out, so that a reload right after finds it.
            crate::autosave::autosave(&mut s);
            send(
                &tx,
                serde_json::json!({
                    "type": "done", "seconds": seconds, "frames": frames,
                    "frames_per_second": fps, "model": s.model.is_some(),
                    "model_error": s.model_error,
                    "model_error_at": s.model_error_at,
                }),
            );
        }
        Ok(Err(eyeforge_pipeline::Error::Cancelled)) => {
            send(
                &tx,
                serde_json::json!({ "type": "stopped", "seconds": seconds, "frames": frames }),
            );
        }
        Ok(Err(e)) => {
            send(
                &tx,
                serde_json::json!({ "type": "error", "error": e.to_string() }),
            );
        }
        Err(_) => {
            send(
                &tx,
                serde_json::json!({ "type": "error", "error": "internal error: the segmentation panicked" }),
            );
        }
    }
}

/// Per-structure summary of a segmentation, for the API.
pub fn segmentation_json(seg: &Segmentation) -> serde_json::Value {
    let structures: Vec<serde_json::Value> = seg
        .structures
        .iter()
        .map(|s| {
            serde_json::json!({
                "name": s.name, "iterations": s.iterations, "stopped_by": s.stopped_by,
                "area_px": s.area_px, "enclosed_area_px": s.enclosed_area_px,
                "seconds": s.seconds, "warnings": s.warnings,
                "contours": contour_arrays(&s.contours, 1.0),
            })
        })
        .collect();
    serde_json::json!({ "width": seg.width, "height": seg.height, "px_per_mm": seg.px_per_mm, "structures": structures })
}

/// Parameters of the segmentation with their defaults and units, for the parameter form.
pub fn parameter_docs() -> serde_json::Value {
    let d = segment::default_params();
    let v = |x: Option<f64>| serde_json::json!(x);
    serde_json::json!([
        { "key": "sigma", "unit": "px", "default": v(d.drlse.sigma), "doc": "Gaussian pre-smoothing σ of the edge map" },
        { "key": "sigma_mm", "unit": "mm", "default": null, "doc": "σ in millimetres (needs px_per_mm); overrides sigma" },
        { "key": "alpha", "unit": "1", "default": v(d.drlse.alpha), "doc": "balloon weight |α|; its sign comes from grow/shrink" },
        { "key": "lambda", "unit": "1", "default": v(d.drlse.lambda), "doc": "weighted-length weight λ" },
        { "key": "timestep", "unit": "1", "default": v(d.drlse.timestep), "doc": "time step τ" },
        { "key": "mu", "unit": "1", "default": null, "doc": "distance-regularization weight μ (default 0.2/τ)" },
        { "key": "epsilon", "unit": "px", "default": v(d.drlse.epsilon), "doc": "width ε of the smoothed Dirac function" },
        { "key": "c0", "unit": "1", "default": v(d.drlse.c0), "doc": "height of the initial binary step" },
        { "key": "edge_contrast", "unit": "intensity", "default": 1.0, "doc": "edge contrast k (the channel is divided by k)" },
        { "key": "max_iterations", "unit": "iterations", "default": d.engine.max_iterations, "doc": "iteration cap" },
        { "key": "check_every", "unit": "iterations", "default": d.engine.check_every, "doc": "convergence check period" },
        { "key": "coarse_to_fine", "unit": "levels", "default": d.engine.coarse_to_fine, "doc": "coarse pyramid levels evolved first" },
        { "key": "max_area_mm2", "unit": "mm²", "default": null, "doc": "leak limit (needs px_per_mm)" },
        { "key": "channel", "unit": "", "default": "gray", "doc": "image channel: gray, r, g, b, saturation, background_distance …" },
    ])
}

/// The phantom's build spec parts: its segmentation spec and the demo's model spec.
pub fn phantom_session(params: &PhantomParams, max_pixels: u64) -> ApiResult<Session> {
    let ph = eyeforge_pipeline::phantom::generate(params)?;
    let name = eyeforge_pipeline::phantom::slice_file_name(params);
    let mut png = Vec::new();
    eyeforge_pipeline::imageio::write_png_rgb8(&mut png, ph.width, ph.height, &ph.rgb)
        .map_err(|e| ApiError::internal(e.to_string()))?;
    let img = ImageData::decode(name, png, max_pixels)?;
    let mut s = Session::new(
        Origin::Phantom {
            seed: params.seed,
            style: params.style,
            px_per_mm: params.px_per_mm,
        },
        Some(img),
    );
    s.segment = Some(eyeforge_pipeline::phantom::spec_for(&ph, name));
    s.model_spec = eyeforge_pipeline::demo::phantom_model_spec(&ph.truth);
    s.canonicalize()?;
    Ok(s)
}

/// A session of an image file of the working directory (`rel`), of at most `max_bytes`.
pub fn image_session(
    root: &crate::paths::Root,
    rel: &str,
    max_bytes: u64,
    max_pixels: u64,
) -> ApiResult<Session> {
    let (p, bytes) = root.read(rel, max_bytes)?;
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "slice.png".into());
    let img = ImageData::decode(&name, bytes, max_pixels).map_err(|e| e.prefixed(rel))?;
    Ok(Session::new(
        Origin::File {
            path: rel.to_string(),
        },
        Some(img),
    ))
}

/// A session of a schematic eye: a model and no image.
pub fn schematic_session(eye: SchematicEye, axial_length: Option<f64>) -> ApiResult<Session> {
    let m = eyeforge_pipeline::build::schematic_model(eye, axial_length)?;
    let mut s = Session::new(Origin::Schematic { eye, axial_length }, None);
    s.model = Some(Arc::new(m));
    Ok(s)
}

/// Which `contours.json` beside a spec a reopened session takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contours {
    /// Only one at least as new as the spec (a spec edited since was not segmented): a
    /// session saved by the user, whose spec may have been edited by hand.
    IfNewer,
    /// The one there (matching the image and the structures): an autosave, which the server
    /// alone writes, the segmentation as the session had it.
    Always,
}

/// A session reopened from a saved build spec (`spec.toml` + `features.json` + image).
pub fn spec_session(root: &crate::paths::Root, rel: &str, max_pixels: u64) -> ApiResult<Session> {
    spec_session_with(root, rel, max_pixels, Contours::IfNewer)
}

/// [`spec_session`], taking the saved segmentation as `contours` says.
pub fn spec_session_with(
    root: &crate::paths::Root,
    rel: &str,
    max_pixels: u64,
    contours: Contours,
) -> ApiResult<Session> {
    // Text inputs are small; an image may be as large as an upload.
    const MAX_TEXT: u64 = 16 << 20;
    const MAX_IMAGE: u64 = 1 << 30;
    let (path, bytes) = root.read(rel, MAX_TEXT)?;
    let text =
        String::from_utf8(bytes).map_err(|_| ApiError::bad(format!("{rel}: is not UTF-8 text")))?;
    let spec = BuildSpec::from_toml_str(&text)
        .map_err(|e| ApiError::unprocessable(format!("{rel}: {e}")))?;
    let base = path.parent().unwrap_or(root.dir()).to_path_buf();
    let features = match &spec.features {
        Some(f) => {
            let name = f.to_string_lossy();
            let (fp, bytes) = root.read_from(&base, &name, MAX_TEXT)?;
            let text = String::from_utf8_lossy(&bytes);
            let feats = eyeforge_pipeline::build::parse_features(&fp, &text)
                .map_err(|e| ApiError::unprocessable(root_relative(root, &e.to_string())))?;
            canonical_features(&feats)?
        }
        None => Features::default(),
    };
    let image_name = spec.segment.image.to_string_lossy().into_owned();
    let (ip, bytes) = root.read_from(&base, &image_name, MAX_IMAGE)?;
    let file_name = ip
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or(image_name);
    let img = ImageData::decode(
        &file_name,
        bytes,
        spec.segment
            .max_pixels
            .unwrap_or(max_pixels)
            .min(max_pixels),
    )?;
    let mut s = Session::new(
        Origin::Spec {
            path: rel.to_string(),
        },
        Some(img),
    );
    let mut seg = spec.segment;
    seg.image = file_name.into();
    if seg.structures.iter().any(|st| {
        st.init
            .as_slice()
            .iter()
            .any(|i| matches!(i, InitShape::Mask(_)))
    }) {
        return Err(ApiError::unprocessable(format!(
            "{rel}: mask init shapes are not supported by the workbench"
        )));
    }
    s.segment = Some(seg);
    s.model_spec = spec.model;
    s.surfaces = spec.surfaces;
    s.features = features;
    s.canonicalize()?;
    if let Some(seg) = saved_segmentation(root, &base, &path, &s, contours) {
        s.set_segmentation(seg);
        s.rebuild();
    }
    Ok(s)
}

/// The segmentation saved beside a session's spec, when it is that spec's: written with it or
/// after it (a spec edited since was not segmented), of the same image size and structures.
fn saved_segmentation(
    root: &crate::paths::Root,
    base: &std::path::Path,
    spec_path: &std::path::Path,
    s: &Session,
    contours: Contours,
) -> Option<Segmentation> {
    let (path, bytes) = root.read_from(base, CONTOURS_NAME, 256 << 20).ok()?;
    let modified = |p: &std::path::Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if contours == Contours::IfNewer && modified(&path)? < modified(spec_path)? {
        return None;
    }
    let seg: Segmentation = serde_json::from_slice(&bytes).ok()?;
    let img = s.image().ok()?;
    let spec_names: std::collections::BTreeSet<&str> = s
        .segment
        .as_ref()?
        .structures
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    let seg_names: std::collections::BTreeSet<&str> =
        seg.structures.iter().map(|t| t.name.as_str()).collect();
    ((seg.width, seg.height) == (img.image.width, img.image.height) && spec_names == seg_names)
        .then_some(seg)
}

pub(crate) fn root_relative(root: &crate::paths::Root, msg: &str) -> String {
    let d = format!("{}/", root.dir().display());
    msg.replace(&d, "")
}

/// The session's files as `save` writes them: `(name, bytes)`.
pub fn saved_files(s: &Session) -> ApiResult<Vec<(String, Arc<Vec<u8>>)>> {
    let img = s.image()?;
    let spec = s.spec_toml()?;
    BuildSpec::from_toml_str(&spec).map_err(|e| {
        ApiError::conflict(format!("the session is not a complete build spec yet: {e}"))
    })?;
    Ok(vec![
        (SPEC_NAME.to_string(), Arc::new(spec.into_bytes())),
        (
            FEATURES_NAME.to_string(),
            Arc::new(s.features_json().into_bytes()),
        ),
        (img.name.clone(), img.bytes.clone()),
    ]
    .into_iter()
    .chain(s.segmentation.as_ref().map(|seg| {
        let json = serde_json::to_vec_pretty(seg.as_ref()).unwrap_or_default();
        (CONTOURS_NAME.to_string(), Arc::new(json))
    }))
    .collect())
}

/// Measurement rows for the table: value, norms, range and definition.
pub fn measurements_json(m: &Model) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = m
        .norms_comparison()
        .into_iter()
        .map(|r| {
            let def = eyeforge_pipeline::figures::measurement_definition(&r.quantity);
            serde_json::json!({
                "quantity": r.quantity, "value_mm": r.value, "norms": r.norms,
                "range_mm": r.range, "within_range": r.within_range, "definition": def,
            })
        })
        .collect();
    let tissues: BTreeMap<&str, serde_json::Value> = m
        .tissues
        .iter()
        .map(|t| {
            (
                t.name.as_str(),
                serde_json::json!({
                    "source": t.source, "colour": eyeforge_pipeline::figures::tissue_colour(&t.name),
                "area_mm2": t.area_mm2, "volume_mm3": t.volume_mm3,
                    "surface_area_mm2": t.surface_area_mm2,
                }),
            )
        })
        .collect();
    serde_json::json!({ "measurements": rows, "tissues": tissues, "scale": m.frame.scale, "asymmetry_mm": m.asymmetry_mm })
}
