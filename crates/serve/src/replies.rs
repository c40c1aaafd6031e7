//! The bodies of the HTTP API's JSON replies, a type each, so that every reply's shape is
//! the compiler's to check; `assets/openapi.json` documents each one's properties, and a test
//! (`api/doc_check.rs`) compares samples of these types with the document. The WebSocket's
//! messages are in [`crate::events`], an error's body is [`crate::error::ErrorBody`].

use std::collections::BTreeMap;
use std::time::Instant;

use eyeforge_pipeline::build::SurfaceSpec;
use eyeforge_pipeline::core::{StructureName, TissueName};
use eyeforge_pipeline::levelset::StopReason;
use eyeforge_pipeline::mesh::{MeshSpec, QualityReport};
use eyeforge_pipeline::model::{Features, Model, ModelSpec, ScaleInfo};
use eyeforge_pipeline::segment::Segmentation;
use eyeforge_pipeline::sim::Material;
use eyeforge_pipeline::spec::{Evolve, InitShape, Params, SegmentSpec};
use serde::Serialize;

use crate::autosave::Meta;
use crate::events::{ContourView, Event};
use crate::session::{contour_arrays, ManualPoint, Origin, Overlay, Session};

/// `GET /api/health`.
#[derive(Clone, Debug, Serialize)]
pub struct Health {
    /// Always `true`: the server answers.
    pub ok: bool,
    /// The server's version.
    pub version: &'static str,
}

/// `GET /api/files`: what the working directory offers to open.
#[derive(Clone, Debug, Serialize)]
pub struct FileList {
    /// The files, in directory order.
    pub files: Vec<FileEntry>,
}

/// One file of [`FileList`].
#[derive(Clone, Debug, Serialize)]
pub struct FileEntry {
    /// Relative to the working directory.
    pub path: String,
    /// `image` or `spec` ([`crate::paths::Root::list`]).
    pub kind: &'static str,
}

/// A session's state as most replies about it give it.
#[derive(Clone, Debug, Serialize)]
pub struct SessionSummary {
    /// Where it started.
    pub origin: Origin,
    /// Its image (none for a schematic eye).
    pub image: Option<ImageSummary>,
    /// The spec's scale, px/mm, when it sets one.
    pub px_per_mm: Option<f64>,
    /// The spec's structures, in order.
    pub structures: Vec<StructureSummary>,
    /// Whether a segmentation is running.
    pub running: bool,
    /// Whether it has a segmentation.
    pub segmented: bool,
    /// Whether it has a model.
    pub model: bool,
    /// Why it has no model, when it has none.
    pub model_error: Option<String>,
    /// Number of manual feature points.
    pub features: usize,
}

impl SessionSummary {
    /// The summary of `s`.
    pub fn of(s: &Session) -> Self {
        let inputs = s.inputs();
        let structures = inputs
            .segment
            .as_ref()
            .map(|sp| {
                sp.structures
                    .iter()
                    .map(|st| StructureSummary {
                        name: st.name.clone(),
                        evolve: st.evolve,
                        init: st.init.as_slice().to_vec(),
                        params: st.params.clone(),
                        snap: st.snap,
                    })
                    .collect()
            })
            .unwrap_or_default();
        Self {
            origin: s.origin().clone(),
            image: inputs.image.as_ref().map(|i| ImageSummary {
                name: i.name.clone(),
                width: i.image.width,
                height: i.image.height,
            }),
            px_per_mm: inputs.segment.as_ref().and_then(|x| x.px_per_mm),
            structures,
            running: s.running(),
            segmented: s.segmentation().is_some(),
            model: s.model().is_some(),
            model_error: s.model_error().map(str::to_string),
            features: inputs.features.0.values().map(Vec::len).sum(),
        }
    }
}

/// The image of a [`SessionSummary`].
#[derive(Clone, Debug, Serialize)]
pub struct ImageSummary {
    /// File name.
    pub name: String,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// A structure of a [`SessionSummary`], as the spec has it.
#[derive(Clone, Debug, Serialize)]
pub struct StructureSummary {
    /// Its name.
    pub name: StructureName,
    /// `shrink` or `grow` (null when `init` is `auto` and chooses it).
    pub evolve: Option<Evolve>,
    /// The initial shapes (their union).
    pub init: Vec<InitShape>,
    /// Its parameter overrides.
    pub params: Params,
    /// Whether its drawn shapes snap to the automatic initialisation's proposal.
    pub snap: bool,
}

/// `POST /api/sessions` and `POST /api/sessions/upload`: the new (or reopened) session.
#[derive(Clone, Debug, Serialize)]
pub struct Created {
    /// The session's id, for its URLs.
    pub id: String,
    /// Its state.
    #[serde(flatten)]
    pub summary: SessionSummary,
}

/// `GET /api/sessions`: the autosaved sessions.
#[derive(Clone, Debug, Serialize)]
pub struct SessionList {
    /// The autosave folder, relative to the working directory.
    pub autosave: &'static str,
    /// Newest first.
    pub sessions: Vec<SessionRow>,
}

/// One autosaved session of [`SessionList`].
#[derive(Clone, Debug, Serialize)]
pub struct SessionRow {
    /// What its folder says of it.
    #[serde(flatten)]
    pub meta: Meta,
    /// Whether it is in memory.
    pub live: bool,
}

/// `GET …/spec`: the spec as TOML and as JSON.
#[derive(Clone, Debug, Serialize)]
pub struct SpecReply {
    /// `spec.toml` as it would be saved (null when the spec cannot be written yet).
    pub toml: Option<String>,
    /// The segmentation part.
    pub segment: Option<SegmentSpec>,
    /// The model part.
    pub model_spec: ModelSpec,
    /// `[surfaces]`.
    pub surfaces: SurfaceSpec,
    /// The manual feature points.
    pub features: Features,
    /// The current segmentation's revision, for `PUT …/spec` (null before segmentation).
    pub segmentation_revision: Option<u64>,
}

/// The reply to an edit that rebuilds the model (axis, feature points, and with more,
/// `PUT …/spec` and a contour correction).
#[derive(Clone, Debug, Serialize)]
pub struct EditReply {
    /// The feature point added or moved, with its snapping (null for other edits).
    pub point: Option<ManualPoint>,
    /// What is drawn over the image now.
    pub overlay: Overlay,
    /// The model's measurements (null without a model).
    pub measurements: Option<MeasurementTable>,
    /// Time the server took, ms.
    pub server_ms: f64,
}

impl EditReply {
    /// The reply for `s` after an edit begun at `t0`, with the manual point `point`
    /// (structure, index) when the edit placed one.
    pub fn of(s: &Session, point: Option<(String, usize)>, t0: Instant) -> Self {
        let overlay = s.overlay();
        let point = point.and_then(|(n, i)| {
            overlay
                .manual
                .iter()
                .find(|p| p.structure == n && p.index == i)
                .cloned()
        });
        Self {
            point,
            overlay,
            measurements: s.model().map(|m| MeasurementTable::of(m)),
            server_ms: t0.elapsed().as_secs_f64() * 1e3,
        }
    }
}

/// `PUT …/spec`: an edit's reply with the session's summary, and the segmentation when
/// another one became current.
#[derive(Clone, Debug, Serialize)]
pub struct SpecEdit {
    /// As for any edit.
    #[serde(flatten)]
    pub edit: EditReply,
    /// The session's state.
    pub summary: SessionSummary,
    /// The segmentation made current again (absent when it stayed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segmentation: Option<SegmentationReply>,
}

/// `POST …/structures/NAME/contour`: an edit's reply with the corrected structure.
#[derive(Clone, Debug, Serialize)]
pub struct ContourEditReply {
    /// As for any edit.
    #[serde(flatten)]
    pub edit: EditReply,
    /// The structure as corrected.
    pub structure: EditedStructure,
    /// The corrected segmentation's revision (what `PUT …/spec` names to return to it).
    pub segmentation_revision: Option<u64>,
}

/// The structure of a [`ContourEditReply`].
#[derive(Clone, Debug, Serialize)]
pub struct EditedStructure {
    /// Its name.
    pub name: StructureName,
    /// Its contours now.
    pub contours: Vec<ContourView>,
    /// Area they enclose, px².
    pub enclosed_area_px: f64,
    /// Hand corrections made since the level set ran.
    pub hand_edits: u32,
}

/// `GET …/overlay`, `GET …/features` and `PUT …/model-spec`.
#[derive(Clone, Debug, Serialize)]
pub struct OverlayReply {
    /// What is drawn over the image.
    pub overlay: Overlay,
}

/// `POST …/auto-init`: the session's state and what the initialisation found.
#[derive(Clone, Debug, Serialize)]
pub struct AutoInit {
    /// The session with its proposed structures.
    #[serde(flatten)]
    pub summary: SessionSummary,
    /// What was found, a line each.
    pub notes: Vec<String>,
}

/// `POST …/segment` (202): the run began.
#[derive(Clone, Debug, Serialize)]
pub struct Started {
    /// Always `true`.
    pub started: bool,
}

/// `POST …/segment/stop`.
#[derive(Clone, Debug, Serialize)]
pub struct Stopping {
    /// Whether a segmentation was running.
    pub stopping: bool,
}

/// `POST …/sim/command`.
#[derive(Clone, Debug, Serialize)]
pub struct Accepted {
    /// Always `true` (a refused command is an error).
    pub accepted: bool,
}

/// `GET …/segmentation`: the last segmentation, a row per structure.
#[derive(Clone, Debug, Serialize)]
pub struct SegmentationReply {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Scale, px/mm, when known.
    pub px_per_mm: Option<f64>,
    /// In spec order.
    pub structures: Vec<StructureRun>,
}

impl SegmentationReply {
    /// The reply for `seg`, its contours thinned as streamed ([`contour_arrays`]).
    pub fn of(seg: &Segmentation) -> Self {
        Self {
            width: seg.width,
            height: seg.height,
            px_per_mm: seg.px_per_mm,
            structures: seg
                .structures
                .iter()
                .map(|s| StructureRun {
                    name: s.name.clone(),
                    iterations: s.iterations,
                    stopped_by: s.stopped_by,
                    area_px: s.area_px,
                    enclosed_area_px: s.enclosed_area_px,
                    seconds: s.seconds,
                    warnings: s.warnings.clone(),
                    contours: contour_arrays(&s.contours, 1.0),
                    wall_cuts: s.wall_cuts.clone(),
                })
                .collect(),
        }
    }
}

/// One structure of a [`SegmentationReply`].
#[derive(Clone, Debug, Serialize)]
pub struct StructureRun {
    /// Its name.
    pub name: StructureName,
    /// Iterations run.
    pub iterations: usize,
    /// Why it stopped.
    pub stopped_by: StopReason,
    /// Pixels inside the front.
    pub area_px: f64,
    /// Area the contours enclose, px².
    pub enclosed_area_px: f64,
    /// Time taken, s.
    pub seconds: f64,
    /// Its warnings.
    pub warnings: Vec<String>,
    /// Its contours, px.
    pub contours: Vec<ContourView>,
    /// Tissue cut off the outer wall, with where the outline leaves and rejoins it (empty but
    /// for `globe_outer`).
    pub wall_cuts: Vec<eyeforge_pipeline::wall::WallCut>,
}

/// `GET …/measurements`: the measurement table with its norms, and the tissues.
#[derive(Clone, Debug, Serialize)]
pub struct MeasurementTable {
    /// A row per measurement ([`Model::norms_comparison`]).
    pub measurements: Vec<MeasurementRow>,
    /// Each tissue's sizes and colour, by name.
    pub tissues: BTreeMap<TissueName, TissueRow>,
    /// How the scale was found (null without one).
    pub scale: Option<ScaleInfo>,
    /// Mirror residual of the contours about the axis, mm (null for schematic eyes).
    pub asymmetry_mm: Option<f64>,
}

impl MeasurementTable {
    /// The table of `m`.
    pub fn of(m: &Model) -> Self {
        let measurements = m
            .norms_comparison()
            .into_iter()
            .map(|r| MeasurementRow {
                definition: eyeforge_pipeline::figures::measurement_definition(&r.quantity),
                quantity: r.quantity,
                value_mm: r.value,
                norms: r.norms,
                range_mm: r.range,
                within_range: r.within_range,
            })
            .collect();
        let tissues = m
            .tissues
            .iter()
            .map(|t| {
                (
                    t.name.clone(),
                    TissueRow {
                        source: t.source.clone(),
                        colour: eyeforge_pipeline::figures::tissue_colour(&t.name),
                        area_mm2: t.area_mm2,
                        volume_mm3: t.volume_mm3,
                        surface_area_mm2: t.surface_area_mm2,
                    },
                )
            })
            .collect();
        Self {
            measurements,
            tissues,
            scale: m.frame.scale.clone(),
            asymmetry_mm: m.asymmetry_mm,
        }
    }
}

/// One row of a [`MeasurementTable`].
#[derive(Clone, Debug, Serialize)]
pub struct MeasurementRow {
    /// Measurement name.
    pub quantity: String,
    /// The model's value, mm (null when it cannot be measured).
    pub value_mm: Option<f64>,
    /// Published values, `[source, mm]`.
    pub norms: Vec<(String, f64)>,
    /// Normal anatomical range, mm, when one is published.
    pub range_mm: Option<[f64; 2]>,
    /// Whether the value lies within the range.
    pub within_range: Option<bool>,
    /// How it is measured, a sentence.
    pub definition: &'static str,
}

/// One tissue of a [`MeasurementTable`].
#[derive(Clone, Debug, Serialize)]
pub struct TissueRow {
    /// `image` or the schematic eye it came from.
    pub source: String,
    /// Its colour in the figures and the 3D view, RGB.
    pub colour: [u8; 3],
    /// Section area, mm².
    pub area_mm2: f64,
    /// Volume of revolution, mm³.
    pub volume_mm3: f64,
    /// Surface of revolution, mm².
    pub surface_area_mm2: f64,
}

/// `GET …/surfaces?format=json`.
#[derive(Clone, Debug, Serialize)]
pub struct SurfacesJson {
    /// Always `mm`.
    pub units: &'static str,
    /// A surface per tissue.
    pub surfaces: Vec<SurfaceJson>,
}

/// One tissue's surface of [`SurfacesJson`].
#[derive(Clone, Debug, Serialize)]
pub struct SurfaceJson {
    /// The tissue.
    pub tissue: TissueName,
    /// `[x, y, z]` positions, mm, rounded to f32 but written as f64 (as they always were:
    /// the digits of the f64 nearest each f32, not the f32's shortest form).
    pub vertices: Vec<[f64; 3]>,
    /// Vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// `POST …/save`: what was written.
#[derive(Clone, Debug, Serialize)]
pub struct Saved {
    /// The directory, as asked.
    pub dir: String,
    /// The saved spec's path.
    pub spec: String,
    /// Files written.
    pub files: Vec<String>,
    /// What the directory held before (replaced).
    pub replaced: Vec<String>,
    /// The command line that builds this session's model from the saved files.
    pub reproduce: String,
}

/// `POST …/mesh` and `GET …/mesh`: the mesh's options, quality and files.
#[derive(Clone, Debug, Serialize)]
pub struct MeshReply {
    /// The options it was made with.
    pub spec: MeshSpec,
    /// Its quality, per tissue and in total.
    pub report: QualityReport,
    /// The report as text, as `eyeforge mesh` prints it.
    pub table: String,
    /// Seconds of the 2D mesh.
    pub seconds_2d: f64,
    /// Seconds of the revolution (0 in 2D).
    pub seconds_3d: f64,
    /// The mesher's warnings.
    pub warnings: Vec<String>,
    /// The files to download.
    pub files: Vec<MeshFile>,
}

/// One file of a [`MeshReply`].
#[derive(Clone, Debug, Serialize)]
pub struct MeshFile {
    /// File name.
    pub name: String,
    /// Size, bytes.
    pub bytes: usize,
    /// Where to download it.
    pub url: String,
}

/// `POST …/sim` and `GET …/sim`: the live simulation's set-up and its current state.
#[derive(Clone, Debug, Serialize)]
pub struct SimReply {
    /// The set-up.
    pub info: SimInfo,
    /// Rest positions, mm, flat (`x0, y0, z0, x1, …`), rounded to 0.1 µm.
    pub rest: Vec<f64>,
    /// Triangles, vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Vertices held (the equator band).
    pub fixed: Vec<u32>,
    /// The current state, a `sim_frame` message.
    pub state: Event,
}

/// The set-up of a live simulation ([`crate::live::LiveSim`]).
#[derive(Clone, Debug, Serialize)]
pub struct SimInfo {
    /// The tissue simulated.
    pub tissue: TissueName,
    /// Vertices of its surface as simulated.
    pub vertices: usize,
    /// Triangles of it.
    pub triangles: usize,
    /// Vertices before simplification (null when it was not simplified).
    pub simplified_from: Option<usize>,
    /// Vertices held.
    pub fixed: usize,
    /// Time integration, `implicit`.
    pub integrator: &'static str,
    /// Step, ms.
    pub dt_ms: f64,
    /// Least time between streamed frames, ms.
    pub frame_interval_ms: f64,
    /// Farthest a vertex may be dragged from rest, mm.
    pub max_drag_mm: f64,
    /// Total mass, g.
    pub mass_g: f64,
    /// The springs' material.
    pub material: Material,
    /// Time the set-up took, s.
    pub setup_seconds: f64,
}

/// A row of `GET /api/parameters` ([`crate::params::parameter_docs`]).
#[derive(Clone, Debug, Serialize)]
pub struct ParameterRow {
    /// Its key in `[defaults]` and `[[structure]]`.
    pub key: &'static str,
    /// Its unit (`1` for none, empty for a name).
    pub unit: &'static str,
    /// A number or a name (any JSON value a parameter takes); null when it follows from
    /// other parameters.
    pub default: serde_json::Value,
    /// One line for the form.
    pub doc: &'static str,
}
