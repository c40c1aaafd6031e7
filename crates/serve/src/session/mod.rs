//! One workbench session: its image, build spec, manual feature points, segmentation and
//! model. Everything here calls the library ([`eyeforge_pipeline`], [`eyeforge_pipeline::model`],
//! [`eyeforge_pipeline::geometry`]); the browser only draws what these functions return.
//!
//! The session keeps its spec in the form `eyeforge build` will read it back: after every
//! change the spec is written as TOML ([`Session::spec_toml`]) and parsed again with
//! [`BuildSpec::from_toml_str`], and the feature points go through the same JSON round trip
//! as `features.json` (rounded to 0.001 px), so the model the workbench shows is bit for bit
//! the model `eyeforge build` writes for the saved session.
//!
//! The session's inputs and history are here; the spec's edits in `spec`, the model and what
//! is made from it in `derived`, feature points and the overlay in `overlay`, a segmentation
//! run in `job`, sessions opened from files and saved as files in `open`.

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
use eyeforge_pipeline::phantom::InitMode;
use eyeforge_pipeline::phantom_gen::{PhantomParams, Style};
use eyeforge_pipeline::segment::{self, RunOptions, Segmentation};
use eyeforge_pipeline::spec::{Evolve, InitShape, OneOrMany, Params, SegmentSpec, StructureSpec};
use serde::{Deserialize, Serialize};
use tokio::sync::broadcast;

use crate::error::{ApiError, ApiResult};

mod derived;
mod job;
mod open;
mod overlay;
mod spec;

pub use job::contour_arrays;
pub(crate) use open::root_relative;
pub use open::{
    image_session, phantom_session, phantom_session_with, saved_files, schematic_session,
    spec_session, spec_session_with, Contours,
};
pub use overlay::{AxisView, ChainView, ManualPoint, Overlay};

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
        /// What its spec started from. Absent in autosaves from before the workbench's
        /// phantoms started from the rough spec: those started from the oracle.
        #[serde(default = "PhantomInit::oracle")]
        init: PhantomInit,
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

/// What a phantom session's spec starts from (`init` of `POST /api/sessions`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhantomInit {
    /// What a person draws in a minute, with the parameters chosen from the image: the spec
    /// `eyeforge phantom` writes ([`InitMode::Rough`]), so a phantom behaves like a user's slide.
    #[default]
    Rough,
    /// The true outlines inset, with parameters tuned per phantom style ([`InitMode::Oracle`]):
    /// an upper reference no user has, only when asked for by name.
    Oracle,
}

impl PhantomInit {
    /// The library's mode of the same name.
    pub fn mode(self) -> InitMode {
        match self {
            PhantomInit::Rough => InitMode::Rough,
            PhantomInit::Oracle => InitMode::Oracle,
        }
    }

    /// [`PhantomInit::Oracle`], what phantom origins saved without `init` started from.
    fn oracle() -> Self {
        PhantomInit::Oracle
    }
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

/// One workbench session: what the user gave ([`Inputs`]), the segmentations, what is
/// derived from both (the model and what is made from it, rebuilt by [`Session::rebuild`])
/// and the plumbing of a run (its stop flag, the event stream, the live simulation).
#[derive(Debug)]
pub struct Session {
    /// Where it started.
    origin: Origin,
    /// The image, the spec and the feature points.
    inputs: Inputs,
    /// The current segmentation and those kept for undo.
    history: History,
    /// The model of the current segmentation and inputs, and what is made from it.
    derived: derived::Derived,
    /// Set while a segmentation runs; storing `true` stops it.
    cancel: Option<Arc<AtomicBool>>,
    /// Streamed events ([`crate::events::Event`] as JSON text) for the session's WebSockets.
    events: broadcast::Sender<Arc<str>>,
    /// The live simulation, if one was started. The slot itself is shared with the session's
    /// WebSockets, which send it drag commands without waiting for the session's lock.
    live: LiveSlot,
    /// Last request, for evicting idle sessions.
    pub(crate) last_used: Instant,
    /// What the session last autosaved (`None`: not autosaved).
    pub(crate) autosave: Option<crate::autosave::Mark>,
}

/// What the user gives a session; changed only through [`Session`]'s methods, which rebuild
/// what derives from it.
#[derive(Clone, Debug)]
pub struct Inputs {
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
}

/// The segmentations of a session: the current one and the latest ones (runs and hand edits)
/// by revision number, oldest first, for undo and redo through `PUT …/spec`.
#[derive(Debug)]
struct History {
    /// The current segmentation.
    current: Option<Arc<Segmentation>>,
    /// At most [`KEPT_REVISIONS`].
    kept: std::collections::VecDeque<(u64, Arc<Segmentation>)>,
    /// The number the next revision gets.
    next: u64,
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
    /// Snap the drawn shapes to the automatic initialisation's proposal they touch (the
    /// spec's `snap`).
    #[serde(default)]
    pub snap: bool,
}

impl Session {
    /// A new session.
    pub fn new(origin: Origin, image: Option<ImageData>) -> Self {
        let (events, _) = broadcast::channel(256);
        Self {
            origin,
            inputs: Inputs {
                image,
                segment: None,
                model_spec: ModelSpec::default(),
                surfaces: SurfaceSpec::default(),
                features: Features::default(),
            },
            history: History {
                current: None,
                kept: std::collections::VecDeque::new(),
                next: 1,
            },
            derived: derived::Derived::default(),
            cancel: None,
            events,
            live: LiveSlot::default(),
            last_used: Instant::now(),
            autosave: None,
        }
    }

    /// Where it started.
    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    /// Says where it started (an autosave reopened keeps its first origin).
    pub(crate) fn set_origin(&mut self, origin: Origin) {
        self.origin = origin;
    }

    /// The image, spec and feature points.
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// The current segmentation.
    pub fn segmentation(&self) -> Option<&Arc<Segmentation>> {
        self.history.current.as_ref()
    }

    /// The streamed events, for a WebSocket to subscribe to or a simulation to send on.
    pub fn events(&self) -> &broadcast::Sender<Arc<str>> {
        &self.events
    }

    /// The live simulation's slot.
    pub fn live(&self) -> &LiveSlot {
        &self.live
    }

    /// Stops what the session runs: its segmentation and its live simulation (whose slot a
    /// connected WebSocket may still hold).
    pub fn end(&self) {
        self.stop();
        *self.live.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }

    /// The revision number of the current segmentation (registered on first ask), `None`
    /// before any.
    pub fn revision(&mut self) -> Option<u64> {
        let h = &mut self.history;
        let seg = h.current.clone()?;
        if let Some((r, _)) = h.kept.iter().find(|(_, s)| Arc::ptr_eq(s, &seg)) {
            return Some(*r);
        }
        let r = h.next;
        h.next += 1;
        h.kept.push_back((r, seg));
        while h.kept.len() > KEPT_REVISIONS {
            h.kept.pop_front();
        }
        Some(r)
    }

    /// Whether revision `rev` is current or kept.
    fn has_revision(&mut self, rev: u64) -> bool {
        self.revision() == Some(rev) || self.history.kept.iter().any(|(k, _)| *k == rev)
    }

    /// Makes `seg` the current segmentation (a new revision) and rebuilds the model.
    pub fn set_segmentation(&mut self, seg: Segmentation) {
        self.push_segmentation(seg);
        self.rebuild();
    }

    /// Makes `seg` the current segmentation (a new revision); the caller replaces the model.
    fn push_segmentation(&mut self, seg: Segmentation) {
        self.history.current = Some(Arc::new(seg));
        self.revision();
    }

    /// Makes the kept revision `rev` current again (undo and redo), without rebuilding;
    /// returns whether it changed.
    ///
    /// # Errors
    /// 409 when that revision is no longer kept.
    fn restore_revision(&mut self, rev: u64) -> ApiResult<bool> {
        if self.revision() == Some(rev) {
            return Ok(false);
        }
        let seg = self
            .history
            .kept
            .iter()
            .find(|(r, _)| *r == rev)
            .map(|(_, s)| s.clone())
            .ok_or_else(|| no_revision(rev))?;
        self.history.current = Some(seg);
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
            .history
            .current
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

    fn need_image(&self) -> ApiResult<&ImageData> {
        self.inputs
            .image
            .as_ref()
            .ok_or_else(|| ApiError::conflict("this session is a schematic eye and has no image"))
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

/// 409: revision `rev` is no longer kept.
fn no_revision(rev: u64) -> ApiError {
    ApiError::conflict(format!(
        "segmentation revision {rev} is no longer kept (the last {KEPT_REVISIONS} are); segment again"
    ))
}
