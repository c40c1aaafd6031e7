//! Segmentation: a [`SegmentSpec`] resolved into a [`SegmentPlan`] (image loaded, initial
//! regions rasterized, parameters in pixels), then run structure by structure.
//!
//! The spec is "as typed"; the plan is "resolved" — once a plan exists, nothing in the run
//! depends on the file system, so the CLI, the workbench and the tests run the same thing.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_contour::Contour;
use eyeforge_core::{Grid2, Point2};
use eyeforge_imageio::{Channel, Image, LoadOptions};
use eyeforge_levelset as ls;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::spec::{EdgeRefineMethod, EdgeRefineZone, Evolve, InitShape, Mode, Params, SegmentSpec};

/// Default parameters of production mode, in pixels, before a spec overrides them.
///
/// τ = 5, μ = 0.2/τ (the reference demos' rule), λ = 5, |α| = 1.5, ε = 1.5, c0 = 2, σ = 1.5,
/// double-well potential, as in the reference twocells demo.
pub fn default_params() -> Params {
    use crate::spec::{DrlseKeys, EngineKeys, ReferenceKeys};
    Params {
        mode: Some(Mode::Production),
        channel: Some(Channel::Gray),
        drlse: DrlseKeys {
            timestep: Some(5.0),
            lambda: Some(5.0),
            alpha: Some(1.5),
            epsilon: Some(1.5),
            sigma: Some(1.5),
            c0: Some(2.0),
            potential: Some(ls::Potential::DoubleWell),
            ..DrlseKeys::default()
        },
        engine: EngineKeys {
            max_iterations: Some(3000),
            check_every: Some(10),
            narrow_band: Some(true),
            coarse_to_fine: Some(0),
            padding: Some(ls::Padding::Replicate),
            ..EngineKeys::default()
        },
        reference: ReferenceKeys {
            inner_iterations: Some(5),
            ..ReferenceKeys::default()
        },
        ..Params::default()
    }
}

/// Largest `edge_refine_median`, vertices.
pub const MAX_EDGE_REFINE_MEDIAN: usize = 200;

/// How one structure will be evolved.
#[derive(Clone, Debug)]
pub enum Method {
    /// Production mode with its parameters (pixels), then `refine` iterations with α = 0.
    Production {
        /// Balloon-phase parameters.
        params: ls::ProductionParams,
        /// Refinement iterations with α = 0.
        refine: usize,
        /// Largest sub-pixel edge-localisation shift of the final contour, pixels (0 = off;
        /// [`eyeforge_contour::refine_to_edges`]).
        edge_refine_px: f64,
        /// Which stretch of the contour the edge localisation moves.
        edge_refine_zone: EdgeRefineZone,
        /// Half-width of the median filter of its shifts, vertices.
        edge_refine_median: usize,
        /// How it locates each edge.
        edge_refine_method: EdgeRefineMethod,
        /// The channel of a second refinement of the stretch nearest the axis.
        pupil_margin_channel: Option<Channel>,
    },
    /// Reference mode: `outer` calls of `inner` iterations, then `inner` more with α = 0.
    Reference {
        /// DRLSE parameters.
        params: ls::DrlseParams,
        /// The demos' `iter_inner`.
        inner: usize,
        /// The demos' `iter_outer`.
        outer: usize,
    },
}

impl Method {
    /// The DRLSE parameters of either mode.
    pub fn drlse(&self) -> &ls::DrlseParams {
        match self {
            Method::Production { params, .. } => &params.drlse,
            Method::Reference { params, .. } => params,
        }
    }

    /// The number of iterations the run may take.
    pub fn max_iterations(&self) -> usize {
        match self {
            Method::Production { params, refine, .. } => params.max_iterations + refine,
            Method::Reference { inner, outer, .. } => inner * (outer + 1),
        }
    }
}

/// One structure, resolved.
#[derive(Clone, Debug)]
pub struct StructurePlan {
    /// Its name.
    pub name: String,
    /// Shrink or grow.
    pub evolve: Evolve,
    /// Image channel.
    pub channel: Channel,
    /// Edge contrast k (the channel is divided by k before the edge indicator).
    pub edge_contrast: f64,
    /// The initial region.
    pub init: InitRegion,
    /// Mode and parameters, in pixels.
    pub method: Method,
    /// Indices (in the plan) of the structures inside this one: its final region is the union
    /// of its own and theirs (the spec's `contains`).
    pub contains: Vec<usize>,
}

/// A spec resolved against its image.
#[derive(Debug)]
pub struct SegmentPlan {
    /// The spec file (for messages), or a label for in-memory specs.
    pub spec_path: PathBuf,
    /// The image file.
    pub image_path: PathBuf,
    /// The image.
    pub image: Image,
    /// Pixels per millimetre when the spec gives it.
    pub px_per_mm: Option<f64>,
    /// The structures, in spec order.
    pub structures: Vec<StructurePlan>,
    /// What was done to the image's stored pixels on loading, for the log (the EXIF
    /// orientation applied, alpha composited).
    pub notes: Vec<String>,
}

/// Reads, validates and resolves the spec file at `spec_path`.
pub fn plan_file(spec_path: &Path, max_pixels: Option<u64>) -> Result<SegmentPlan> {
    let text = crate::input::read_text(spec_path)?;
    let spec = SegmentSpec::from_toml_str(&text).map_err(|source| Error::Spec {
        path: spec_path.to_path_buf(),
        source,
    })?;
    let base = spec_path.parent().unwrap_or(Path::new("."));
    let image_path = base.join(&spec.image);
    let opts = LoadOptions {
        max_pixels: max_pixels
            .or(spec.max_pixels)
            .unwrap_or(LoadOptions::default().max_pixels),
        memory: crate::memory::memory_budget(),
        ignore_orientation: spec.ignore_orientation,
    };
    let (image, notes) = eyeforge_imageio::load_noted(&image_path, &opts)?;
    let mut p = plan(&spec, spec_path, base, image_path, image)?;
    p.notes = notes;
    Ok(p)
}

/// Resolves a validated spec against an already loaded image. `base` is where relative
/// mask paths are found; `spec_path` names the spec in messages.
pub fn plan(
    spec: &SegmentSpec,
    spec_path: &Path,
    base: &Path,
    image_path: PathBuf,
    image: Image,
) -> Result<SegmentPlan> {
    spec.validate().map_err(|source| Error::Spec {
        path: spec_path.to_path_buf(),
        source,
    })?;
    let resolved;
    let spec = if needs_auto(spec) {
        resolved = resolve_auto(spec, spec_path, &image)?;
        &resolved
    } else {
        spec
    };
    if crate::init::is_blank(&image) {
        return Err(Error::Spec {
            path: spec_path.to_path_buf(),
            source: crate::error::SpecError::Invalid {
                key: "image".into(),
                why: format!(
                    "{}: no tissue found: the image is blank or uniform (nothing differs from its background colour)",
                    image_path.display()
                ),
            },
        });
    }
    let (w, h) = (image.width as usize, image.height as usize);
    let defaults = spec.defaults.or(&default_params());
    let mut structures = Vec::with_capacity(spec.structures.len());
    for s in &spec.structures {
        let fail = |why: String| Error::Structure {
            path: spec_path.to_path_buf(),
            structure: s.name.clone(),
            why,
        };
        let p = s.params.or(&defaults);
        let parts = s
            .init
            .as_slice()
            .iter()
            .map(|shape| resolve_shape(shape, base, w, h, &fail))
            .collect::<Result<Vec<_>>>()?;
        let init = InitRegion {
            rows: h,
            cols: w,
            parts,
        };
        if s.evolve() == Evolve::Shrink && init.mask().as_slice().iter().all(|&v| v) {
            return Err(fail("the initial region covers the whole image, so there is no contour to shrink; draw it inside the frame".into()));
        }
        let method = resolve_method(&p, s.evolve(), spec.px_per_mm).map_err(fail)?;
        let channel = p.channel.unwrap_or(Channel::Gray);
        // Saturation and the Lab colour axes are zero on a grey image: no edge to find.
        if image.is_grey() && matches!(channel, Channel::Saturation | Channel::LabA | Channel::LabB)
        {
            return Err(fail(format!(
                "channel {channel} is empty on a grey (single-channel) image; use gray, lab_l or background_distance"
            )));
        }
        structures.push(StructurePlan {
            name: s.name.clone(),
            evolve: s.evolve(),
            channel: p.channel.unwrap_or(Channel::Gray),
            edge_contrast: p.drlse.edge_contrast.unwrap_or(1.0),
            init,
            method,
            contains: s
                .contains
                .iter()
                .filter_map(|c| spec.structures.iter().position(|t| &t.name == c))
                .collect(),
        });
    }
    Ok(SegmentPlan {
        spec_path: spec_path.to_path_buf(),
        image_path,
        image,
        px_per_mm: spec.px_per_mm,
        structures,
        notes: Vec::new(),
    })
}

/// Whether `spec` leaves any initial region to the automatic initialisation: no structure at
/// all, or one with `init = "auto"`.
fn needs_auto(spec: &SegmentSpec) -> bool {
    spec.structures.is_empty()
        || spec
            .structures
            .iter()
            .any(|s| s.init.as_slice().contains(&InitShape::Auto))
}

/// `spec` with its automatic initial regions filled in from `image` ([`crate::init`]): all five
/// structures when it names none, else each `init = "auto"` replaced by the proposed region of
/// that structure (its direction of evolution, and its channel unless the spec sets one).
///
/// # Errors
/// The image is not an eye section the initialisation can read, or it found no region for a
/// structure that asks for one: a spec error naming the structure.
fn resolve_auto(spec: &SegmentSpec, spec_path: &Path, image: &Image) -> Result<SegmentSpec> {
    let auto = crate::init::auto_init(image, spec.px_per_mm).map_err(|e| Error::Spec {
        path: spec_path.to_path_buf(),
        source: crate::error::SpecError::Invalid {
            key: "init".into(),
            why: format!("automatic initialisation: {e}"),
        },
    })?;
    let proposed = auto.spec(&spec.image.to_string_lossy());
    let mut out = spec.clone();
    if out.structures.is_empty() {
        out.structures = proposed.structures;
        return Ok(out);
    }
    for s in &mut out.structures {
        if !s.init.as_slice().contains(&InitShape::Auto) {
            continue;
        }
        let Some(p) = proposed.structures.iter().find(|p| p.name == s.name) else {
            return Err(Error::Structure {
                path: spec_path.to_path_buf(),
                structure: s.name.clone(),
                why: format!(
                    "init = \"auto\": the automatic initialisation found no {} in the image; draw its initial region",
                    s.name
                ),
            });
        };
        let mut shapes: Vec<InitShape> = s
            .init
            .as_slice()
            .iter()
            .filter(|sh| **sh != InitShape::Auto)
            .cloned()
            .collect();
        shapes.extend(p.init.as_slice().iter().cloned());
        s.init = crate::spec::OneOrMany::Many(shapes);
        s.evolve = p.evolve;
        if s.params.channel.is_none() {
            s.params.channel = p.params.channel;
        }
    }
    Ok(out)
}

/// One resolved initial shape, pixels.
#[derive(Clone, Debug)]
pub enum InitPart {
    /// Rectangle `[x0, y0, x1, y1]`, corners inclusive.
    Rect([f64; 4]),
    /// Closed polygon (circles are resolved to polygons).
    Polygon(Vec<Point2>),
    /// A loaded mask image, true inside.
    Mask(Grid2<bool>),
}

impl InitPart {
    /// Sets the pixels whose centres lie inside this shape.
    fn fill_into(&self, m: &mut Grid2<bool>) {
        let (h, w) = m.shape();
        match self {
            InitPart::Rect([x0, y0, x1, y1]) => {
                // Corners inclusive: the pixel centres with x0 ≤ x ≤ x1 and y0 ≤ y ≤ y1.
                let (c0, r0) = (x0.ceil().max(0.0), y0.ceil().max(0.0));
                let (c1, r1) = (
                    x1.floor().min(w as f64 - 1.0),
                    y1.floor().min(h as f64 - 1.0),
                );
                if c1 >= c0 && r1 >= r0 {
                    for r in r0 as usize..=r1 as usize {
                        m.row_mut(r)[c0 as usize..=c1 as usize].fill(true);
                    }
                }
            }
            InitPart::Polygon(poly) => {
                let f = eyeforge_core::raster::fill_polygons(h, w, std::slice::from_ref(poly));
                for (a, b) in m.as_mut_slice().iter_mut().zip(f.as_slice()) {
                    *a |= *b;
                }
            }
            InitPart::Mask(g) => {
                for (a, b) in m.as_mut_slice().iter_mut().zip(g.as_slice()) {
                    *a |= *b;
                }
            }
        }
    }
}

/// A structure's initial region: the union of its shapes. Kept as shapes and rasterized when
/// the structure runs, so that a plan holds at most one full-size mask at a time.
#[derive(Clone, Debug)]
pub struct InitRegion {
    rows: usize,
    cols: usize,
    parts: Vec<InitPart>,
}

impl InitRegion {
    /// The region as a mask, true inside.
    pub fn mask(&self) -> Grid2<bool> {
        let mut m = Grid2::new(self.rows, self.cols, false);
        for p in &self.parts {
            p.fill_into(&mut m);
        }
        m
    }

    /// The resolved shapes.
    pub fn parts(&self) -> &[InitPart] {
        &self.parts
    }
}

fn resolve_shape(
    shape: &InitShape,
    base: &Path,
    w: usize,
    h: usize,
    fail: &dyn Fn(String) -> Error,
) -> Result<InitPart> {
    let part = match shape {
        InitShape::Rect(r) => InitPart::Rect(*r),
        InitShape::Circle([cx, cy, r]) => {
            let n = ((std::f64::consts::TAU * r).ceil() as usize).clamp(16, 4096);
            InitPart::Polygon(
                (0..n)
                    .map(|k| {
                        let t = std::f64::consts::TAU * k as f64 / n as f64;
                        Point2::new(cx + r * t.cos(), cy + r * t.sin())
                    })
                    .collect(),
            )
        }
        InitShape::Polygon(pts) => {
            InitPart::Polygon(pts.iter().map(|p| Point2::new(p[0], p[1])).collect())
        }
        InitShape::Mask(rel) => {
            let path = base.join(rel);
            let img = eyeforge_imageio::load(&path, &LoadOptions::default())?;
            if (img.width as usize, img.height as usize) != (w, h) {
                return Err(fail(format!(
                    "mask {} is {}×{} but the image is {w}×{h}",
                    path.display(),
                    img.width,
                    img.height
                )));
            }
            InitPart::Mask(img.channel(Channel::Gray).map(|&v| v > 0.0))
        }
        // `plan` replaces it by the automatic region first.
        InitShape::Auto => return Err(fail("init = \"auto\" was not resolved".into())),
    };
    let mut m = Grid2::new(h, w, false);
    part.fill_into(&mut m);
    if m.as_slice().iter().all(|&v| !v) {
        return Err(fail(format!(
            "initial shape {} lies outside the {w}×{h} image (no pixel inside)",
            describe(shape)
        )));
    }
    Ok(part)
}

fn describe(shape: &InitShape) -> String {
    match shape {
        InitShape::Rect(r) => format!("rect {r:?}"),
        InitShape::Circle(c) => format!("circle {c:?}"),
        InitShape::Polygon(p) => format!("polygon of {} vertices", p.len()),
        InitShape::Mask(m) => format!("mask {}", m.display()),
        InitShape::Auto => "auto".into(),
    }
}

/// Turns merged parameters into a level-set method, converting millimetres to pixels.
fn resolve_method(
    p: &Params,
    evolve: Evolve,
    px_per_mm: Option<f64>,
) -> std::result::Result<Method, String> {
    let mm = |v: Option<f64>| v.zip(px_per_mm).map(|(v, s)| v * s);
    let timestep = p.drlse.timestep.unwrap_or(5.0);
    let alpha = p.drlse.alpha.unwrap_or(1.5).abs();
    let drlse = ls::DrlseParams {
        timestep,
        mu: p.drlse.mu.unwrap_or(0.2 / timestep),
        lambda: p.drlse.lambda.unwrap_or(5.0),
        alpha: match evolve {
            Evolve::Shrink => alpha,
            Evolve::Grow => -alpha,
        },
        epsilon: mm(p.drlse.epsilon_mm).or(p.drlse.epsilon).unwrap_or(1.5),
        sigma: mm(p.drlse.sigma_mm).or(p.drlse.sigma).unwrap_or(1.5),
        c0: p.drlse.c0.unwrap_or(2.0),
        potential: p.drlse.potential.unwrap_or(ls::Potential::DoubleWell),
    };
    drlse.validate().map_err(|e| e.to_string())?;
    match p.mode.unwrap_or_default() {
        Mode::Reference => {
            let inner = p.reference.inner_iterations.unwrap_or(5);
            let outer = p
                .reference
                .outer_iterations
                .unwrap_or_else(|| p.engine.max_iterations.unwrap_or(200) / inner);
            Ok(Method::Reference {
                params: drlse,
                inner,
                outer,
            })
        }
        Mode::Production => {
            let base = ls::ProductionParams::default();
            let max_area_px = p
                .engine
                .max_area_mm2
                .zip(px_per_mm)
                .map(|(a, s)| a * s * s)
                .or(p.engine.max_area_px);
            let refine = p.engine.refine_iterations.unwrap_or(0);
            let edge_refine_px = p.edge.edge_refine_px.unwrap_or(0.0);
            if !(edge_refine_px.is_finite() && (0.0..=5.0).contains(&edge_refine_px)) {
                return Err(format!(
                    "edge_refine_px = {edge_refine_px}: must be between 0 and 5 pixels"
                ));
            }
            let edge_refine_zone = p.edge.edge_refine_zone.unwrap_or_default();
            let edge_refine_median = p
                .edge
                .edge_refine_median
                .unwrap_or(eyeforge_contour::EdgeRefine::default().median_half_window);
            if !(1..=MAX_EDGE_REFINE_MEDIAN).contains(&edge_refine_median) {
                return Err(format!(
                    "edge_refine_median = {edge_refine_median}: must be between 1 and {MAX_EDGE_REFINE_MEDIAN} vertices"
                ));
            }
            // The keys that only shape the edge refinement need it on.
            for (set, key) in [
                (edge_refine_zone != EdgeRefineZone::All, "edge_refine_zone"),
                (p.edge.edge_refine_median.is_some(), "edge_refine_median"),
                (p.edge.edge_refine_method.is_some(), "edge_refine_method"),
                (
                    p.edge.pupil_margin_channel.is_some(),
                    "pupil_margin_channel",
                ),
            ] {
                if set && edge_refine_px == 0.0 {
                    return Err(format!(
                        "{key} is set but edge_refine_px is 0: give the largest shift (for example edge_refine_px = 1)"
                    ));
                }
            }
            Ok(Method::Production {
                refine,
                edge_refine_px,
                edge_refine_zone,
                edge_refine_median,
                edge_refine_method: p.edge.edge_refine_method.unwrap_or_default(),
                pupil_margin_channel: p.edge.pupil_margin_channel,
                params: ls::ProductionParams {
                    drlse,
                    max_iterations: p.engine.max_iterations.unwrap_or(base.max_iterations),
                    check_every: p.engine.check_every.unwrap_or(base.check_every),
                    area_tolerance: p.engine.area_tolerance.unwrap_or(base.area_tolerance),
                    narrow_band: p.engine.narrow_band.unwrap_or(base.narrow_band),
                    coarse_to_fine: p.engine.coarse_to_fine.unwrap_or(base.coarse_to_fine),
                    max_area_px,
                    padding: p.engine.padding.unwrap_or(base.padding),
                    fine_iterations: p.engine.fine_iterations.unwrap_or(base.fine_iterations),
                    fine_alpha: p.engine.fine_alpha.unwrap_or(base.fine_alpha),
                },
            })
        }
    }
}

/// What the segmentation of one structure produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StructureResult {
    /// The structure's name.
    pub name: String,
    /// Shrink or grow.
    pub evolve: Evolve,
    /// `production` or `reference`.
    pub mode: Mode,
    /// The image channel used.
    pub channel: Channel,
    /// Zero-level contours in pixels: closed, outer boundaries counter-clockwise in (x, y), holes clockwise.
    pub contours: Vec<Contour>,
    /// Number of pixels with φ < 0.
    pub area_px: f64,
    /// Area enclosed by the contours (outer minus holes), pixels².
    pub enclosed_area_px: f64,
    /// Iterations run (at full resolution; coarse levels included in the count).
    pub iterations: usize,
    /// Why the evolution stopped.
    pub stopped_by: ls::StopReason,
    /// Leak and other warnings, as sentences naming the structure.
    pub warnings: Vec<String>,
    /// Wall time of this structure, seconds.
    pub seconds: f64,
    /// The final level-set function (kept only when asked).
    #[serde(skip)]
    pub phi: Option<Grid2<f32>>,
    /// Hand corrections made to the contours since the level set ran ([`StructureResult::edited`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub hand_edits: u32,
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A hand correction of one structure's contours ([`eyeforge_contour::edit`]).
#[derive(Clone, Debug, PartialEq)]
pub enum ContourEdit {
    /// A brush (or eraser) stroke: a disc swept along the stroke added to (cut from) the region.
    Brush {
        /// Paint or erase.
        mode: eyeforge_contour::edit::BrushMode,
        /// The stroke, image pixels.
        stroke: eyeforge_contour::edit::Stroke,
    },
    /// The stretch of boundary within `radius_px` of `from` dragged to `to`.
    Drag {
        /// The pressed point, image pixels.
        from: Point2,
        /// Where it was released.
        to: Point2,
        /// The fall-off radius, pixels.
        radius_px: f64,
    },
}

impl StructureResult {
    /// This structure with `edit` applied to its contours on a `width × height` image: the
    /// contours, areas and the count of hand edits change, the rest is kept.
    ///
    /// # Errors
    /// What [`eyeforge_contour::edit::brush`] or [`eyeforge_contour::edit::drag`] refuse.
    pub fn edited(
        &self,
        width: u32,
        height: u32,
        edit: &ContourEdit,
    ) -> std::result::Result<StructureResult, eyeforge_contour::edit::EditError> {
        let (rows, cols) = (height as usize, width as usize);
        let contours = match edit {
            ContourEdit::Brush { mode, stroke } => {
                eyeforge_contour::edit::brush(&self.contours, rows, cols, stroke, *mode)?
            }
            ContourEdit::Drag {
                from,
                to,
                radius_px,
            } => eyeforge_contour::edit::drag(&self.contours, rows, cols, *from, *to, *radius_px)?,
        };
        let inside = eyeforge_contour::inside_mask(rows, cols, &contours);
        Ok(StructureResult {
            enclosed_area_px: eyeforge_contour::enclosed_area(&contours),
            area_px: inside.as_slice().iter().filter(|&&v| v).count() as f64,
            contours,
            phi: None,
            hand_edits: self.hand_edits + 1,
            ..self.clone()
        })
    }
}

/// The result of a whole segmentation run (`contours.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Segmentation {
    /// The image file, as the spec names it.
    pub image: PathBuf,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Pixels per millimetre when known.
    pub px_per_mm: Option<f64>,
    /// Coordinate convention of every point in this file.
    pub coordinates: String,
    /// One entry per structure, in spec order.
    pub structures: Vec<StructureResult>,
}

impl Segmentation {
    /// The structure named `name`.
    pub fn structure(&self, name: &str) -> Option<&StructureResult> {
        self.structures.iter().find(|s| s.name == name)
    }

    /// This segmentation with the structure named `name` corrected by hand
    /// ([`StructureResult::edited`]); `None` when it has no such structure.
    ///
    /// # Errors
    /// What the edit refuses.
    pub fn edited(
        &self,
        name: &str,
        edit: &ContourEdit,
    ) -> Option<std::result::Result<Segmentation, eyeforge_contour::edit::EditError>> {
        let i = self.structures.iter().position(|s| s.name == name)?;
        Some(
            self.structures[i]
                .edited(self.width, self.height, edit)
                .map(|r| {
                    let mut out = self.clone();
                    out.structures[i] = r;
                    out
                }),
        )
    }
}

/// What a run reports while it works.
pub enum Event<'a> {
    /// A structure starts.
    Started {
        /// Its index in the plan.
        index: usize,
        /// Number of structures.
        total: usize,
        /// Its name.
        name: &'a str,
        /// Iteration budget.
        max_iterations: usize,
    },
    /// Periodic progress of the current structure (the level set's convergence checks).
    Progress {
        /// Index of the structure.
        index: usize,
        /// The level set's progress record (iteration, area, φ).
        progress: &'a ls::Progress<'a>,
    },
    /// A structure is done.
    Finished {
        /// Index of the structure.
        index: usize,
        /// Its result.
        result: &'a StructureResult,
    },
    /// A structure's contours were refined after every structure had run, in the model's frame
    /// ([`crate::refine::run`]: [`EdgeRefineZone::Sclera`], `pupil_margin_channel`); this
    /// result replaces the one of its `Finished`.
    Refined {
        /// Index of the structure.
        index: usize,
        /// Its result.
        result: &'a StructureResult,
    },
}

/// Plan indices in the order the structures run: first the structures that another one
/// contains (their level sets are needed for its union), then the others, each group in spec
/// order. Moving the contained ones to the front (rather than deferring their container) keeps
/// the structures that share a channel or an edge map next to each other, so each is freed as
/// early as in spec order (`bench segment`: 37.8 bytes/pixel at peak, against 41.5 when the
/// `background_distance` channel of the globe and lens had to outlive the iris and ciliary
/// body).
pub(crate) fn run_order(structures: &[StructurePlan]) -> Vec<usize> {
    let n = structures.len();
    let contained = contained_flags(structures);
    let mut order: Vec<usize> = (0..n)
        .filter(|&i| contained[i])
        .chain((0..n).filter(|&i| !contained[i]))
        .collect();
    // The outer wall is cut to a band around the cavity (`wall::cut_to_wall`): the cavity first.
    let at = |name: &str, order: &[usize]| order.iter().position(|&i| structures[i].name == name);
    // A structure runs after those it gives up (`GIVES_UP`), unless a structure one of them
    // lies in has to come first.
    let pairs = GIVES_UP
        .iter()
        .flat_map(|(later, firsts)| firsts.iter().map(move |first| (*later, *first)));
    for (later, first) in pairs {
        if let (Some(l), Some(f)) = (at(later, &order), at(first, &order)) {
            if l < f && contained[order[l]] == contained[order[f]] {
                let x = order.remove(f);
                order.insert(l, x);
            }
        }
    }
    if let (Some(o), Some(i)) = (at("globe_outer", &order), at("globe_inner", &order)) {
        if o < i {
            let inner = order.remove(i);
            order.insert(o, inner);
        }
    }
    order
}

/// Fronts do not overlap: each structure here gives up the regions of those it names
/// (φ ← max(φ, −φ_other)). The iris and the ciliary body give up the lens (a crack can leave a
/// piece of it beside them), and the ciliary body, grown along the iris it joins, the iris.
const GIVES_UP: [(&str, &[&str]); 2] = [("iris", &["lens"]), ("ciliary_body", &["lens", "iris"])];

/// Per plan index: whether another structure contains it.
fn contained_flags(structures: &[StructurePlan]) -> Vec<bool> {
    (0..structures.len())
        .map(|i| structures.iter().any(|s| s.contains.contains(&i)))
        .collect()
}

/// A level-set function cut to the bounding box of one outer contour, plus a margin: all a
/// union needs of a contained structure (its blobs are small, but can lie on both sides of the
/// globe, so one box around all of them could hold most of the image).
struct PhiCrop {
    r0: usize,
    c0: usize,
    phi: Grid2<f32>,
}

impl PhiCrop {
    /// Margin around a contour's bounding box, pixels: more than the φ < 1 band around the zero
    /// level set, so the union's zero crossings near the contour are those of the full φ.
    const MARGIN: usize = 3;

    /// One crop per outer (non-hole) contour of `phi` (its [`eyeforge_contour::zero_contours`]).
    fn around(phi: &Grid2<f32>, contours: &[Contour]) -> Vec<PhiCrop> {
        let (rows, cols) = phi.shape();
        if rows == 0 || cols == 0 {
            return Vec::new();
        }
        contours
            .iter()
            .filter(|c| !c.hole && !c.points.is_empty())
            .map(|c| {
                let (mut x0, mut y0, mut x1, mut y1) = (
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                );
                for p in &c.points {
                    x0 = x0.min(p.x);
                    y0 = y0.min(p.y);
                    x1 = x1.max(p.x);
                    y1 = y1.max(p.y);
                }
                let lo = |v: f64| (v.floor().max(0.0) as usize).saturating_sub(Self::MARGIN);
                let hi =
                    |v: f64, n: usize| ((v.ceil().max(0.0) as usize) + Self::MARGIN).min(n - 1);
                let (r0, c0) = (lo(y0).min(rows - 1), lo(x0).min(cols - 1));
                let (r1, c1) = (hi(y1, rows).max(r0), hi(x1, cols).max(c0));
                PhiCrop {
                    r0,
                    c0,
                    phi: Grid2::from_fn(r1 - r0 + 1, c1 - c0 + 1, |r, c| phi[(r0 + r, c0 + c)]),
                }
            })
            .collect()
    }

    /// φ ← max(φ, −φ_crop) over the crop: the region less the crop's (φ < 0 inside), the
    /// zero level set still sub-pixel.
    fn subtract_from(&self, phi: &mut Grid2<f32>) {
        let (rows, cols) = self.phi.shape();
        for r in 0..rows {
            for c in 0..cols {
                let v = &mut phi[(self.r0 + r, self.c0 + c)];
                *v = v.max(-self.phi[(r, c)]);
            }
        }
    }

    /// φ ← min(φ, φ_crop) over the crop: the union of the two regions (φ < 0 inside), with
    /// its zero level set still sub-pixel where either function crosses zero.
    fn union_into(&self, phi: &mut Grid2<f32>) {
        let (rows, cols) = self.phi.shape();
        for r in 0..rows {
            for c in 0..cols {
                let v = &mut phi[(self.r0 + r, self.c0 + c)];
                *v = v.min(self.phi[(r, c)]);
            }
        }
    }
}

/// What makes two structures' edge maps identical: channel, contrast, σ, padding, levels.
type PyramidKey = (Channel, u64, u32, u8, usize);

fn pyramid_key(s: &StructurePlan) -> Option<PyramidKey> {
    match &s.method {
        Method::Production { params: p, .. } => Some((
            s.channel,
            s.edge_contrast.to_bits(),
            (p.drlse.sigma as f32).to_bits(),
            p.padding as u8,
            p.coarse_to_fine,
        )),
        Method::Reference { .. } => None,
    }
}

/// Options of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Keep the final φ of every structure in the result.
    pub keep_phi: bool,
    /// Re-run only some structures and keep the others' results from an earlier run.
    pub rerun: Option<Rerun>,
}

/// Which structures a run segments again, and the earlier segmentation it keeps the others
/// from. The rules between structures use the kept contours where the re-run structure needs
/// them: what it `contains` is joined to it, what it gives up is cut from it, and the outer
/// wall is cut to the band around the kept cavity. A kept structure is not changed, even
/// one that contains the re-run structure.
#[derive(Clone, Debug)]
pub struct Rerun {
    /// The structures to segment again.
    pub structures: Vec<String>,
    /// The earlier segmentation of the same image.
    pub previous: std::sync::Arc<Segmentation>,
}

/// Runs every structure of `plan` in order; channels and edge maps are computed once per
/// (channel, σ, padding, levels) and shared between structures.
pub fn run(
    plan: &SegmentPlan,
    opts: &RunOptions,
    observer: &mut dyn FnMut(Event<'_>) -> ls::Control,
) -> Result<Segmentation> {
    let mut channels: HashMap<Channel, Grid2<f32>> = HashMap::new();
    let mut pyramids: HashMap<PyramidKey, ls::EdgePyramid> = HashMap::new();
    // Channels and edge maps are dropped after their last use to bound peak memory.
    let mut last_channel: HashMap<Channel, usize> = HashMap::new();
    let mut last_pyramid: HashMap<PyramidKey, usize> = HashMap::new();
    let order = run_order(&plan.structures);
    let mut reuse = kept_results(plan, opts.rerun.as_ref())?;
    for &i in &order {
        let s = &plan.structures[i];
        if reuse[i].is_some() {
            continue;
        }
        last_channel.insert(s.channel, i);
        if let Some(k) = pyramid_key(s) {
            last_pyramid.insert(k, i);
        }
    }
    let contained = contained_flags(&plan.structures);
    // The level sets of contained structures, cropped to where they are near or inside.
    let mut kept: HashMap<usize, Vec<PhiCrop>> = HashMap::new();
    let total = plan.structures.len();
    let mut results: Vec<Option<StructureResult>> = (0..total).map(|_| None).collect();
    for &index in &order {
        let s = &plan.structures[index];
        let given_up = GIVES_UP
            .iter()
            .any(|(_, others)| others.contains(&s.name.as_str()));
        if let Some(r) = reuse[index].take() {
            if contained[index] || given_up {
                let (rows, cols) = (plan.image.height as usize, plan.image.width as usize);
                let phi = eyeforge_contour::edit::signed_distance(rows, cols, &r.contours);
                kept.insert(index, PhiCrop::around(&phi, &r.contours));
            }
            results[index] = Some(r);
            continue;
        }
        let t0 = Instant::now();
        if observer(Event::Started {
            index,
            total,
            name: &s.name,
            max_iterations: s.method.max_iterations(),
        }) == ls::Control::Stop
        {
            return Err(Error::Cancelled);
        }
        let chan = channels
            .entry(s.channel)
            .or_insert_with(|| plan.image.channel(s.channel));
        let (phi, iterations, stop, warnings) = match &s.method {
            Method::Reference {
                params,
                inner,
                outer,
            } => {
                let k = s.edge_contrast;
                let img = chan.map(|&v| v as f64 / k);
                let phi = ls::reference::run_demo(&img, &s.init.mask(), params, *inner, *outer);
                let phi = phi.map(|&v| v as f32);
                (
                    phi,
                    inner * (outer + 1),
                    ls::StopReason::MaxIterations,
                    Vec::new(),
                )
            }
            Method::Production {
                params: p, refine, ..
            } => {
                let k = s.edge_contrast;
                let sigma = p.drlse.sigma as f32;
                let key = pyramid_key(s).expect("production structures have a pyramid");
                let pyr = pyramids.entry(key).or_insert_with(|| {
                    if k == 1.0 {
                        ls::EdgePyramid::new(chan, sigma, p.coarse_to_fine, p.padding)
                    } else {
                        let (rows, cols) = chan.shape();
                        let kf = k as f32;
                        let v = chan.as_slice().par_iter().map(|&v| v / kf).collect();
                        let scaled = Grid2::from_vec(rows, cols, v).expect("one value per pixel");
                        ls::EdgePyramid::new(&scaled, sigma, p.coarse_to_fine, p.padding)
                    }
                });
                let mut cb = |pr: &ls::Progress<'_>| {
                    observer(Event::Progress {
                        index,
                        progress: pr,
                    })
                };
                let fail = |e: ls::LevelSetError| Error::Structure {
                    path: plan.spec_path.clone(),
                    structure: s.name.clone(),
                    why: e.to_string(),
                };
                let mut ev = ls::evolve(pyr, &s.init.mask(), p, &mut cb).map_err(fail)?;
                if ev.stop == ls::StopReason::Cancelled {
                    return Err(Error::Cancelled);
                }
                let settled = matches!(
                    ev.stop,
                    ls::StopReason::Converged | ls::StopReason::MaxIterations
                );
                if *refine > 0 && settled {
                    // Li et al. 2010's demos end with α = 0: the edge term alone moves the front
                    // onto the minimum of g, i.e. the middle of the blurred edge.
                    let inside = ev.phi.map(|&v| v < 0.0);
                    let mut q = p.clone();
                    q.drlse.alpha = 0.0;
                    q.max_iterations = *refine;
                    q.check_every = *refine;
                    q.coarse_to_fine = 0;
                    q.max_area_px = None;
                    if inside.as_slice().iter().any(|&v| v) {
                        ev.phi = Grid2::new(0, 0, 0.0); // free it before the new buffers exist
                        let r = ls::evolve(pyr, &inside, &q, &mut |_| ls::Control::Continue)
                            .map_err(fail)?;
                        ev.phi = r.phi;
                        ev.iterations += r.iterations;
                    }
                }
                let warnings = ev
                    .warnings
                    .iter()
                    .map(|w| format!("{}: {w}", s.name))
                    .collect();
                (ev.phi, ev.iterations, ev.stop, warnings)
            }
        };
        let mut phi = phi;
        let mut warnings = warnings;
        for k in &s.contains {
            for c in kept.get(k).into_iter().flatten() {
                c.union_into(&mut phi);
            }
        }
        let gives_up = GIVES_UP.iter().filter(|(n, _)| *n == s.name);
        for other in gives_up.flat_map(|(_, others)| others.iter()) {
            if let Some(i) = plan.structures.iter().position(|t| t.name == *other) {
                for c in kept.get(&i).into_iter().flatten() {
                    c.subtract_from(&mut phi);
                }
            }
        }
        let mut contours = eyeforge_contour::zero_contours(&phi);
        if s.name == "globe_outer" {
            let inner = plan
                .structures
                .iter()
                .position(|t| t.name == "globe_inner")
                .and_then(|i| results[i].as_ref());
            if let Some(inner) = inner {
                let cuts =
                    crate::wall::cut_to_wall(&mut phi, &contours, &inner.contours, plan.px_per_mm);
                if !cuts.is_empty() {
                    warnings.extend(cuts);
                    contours = eyeforge_contour::zero_contours(&phi);
                }
            }
        }
        if contained[index] || given_up {
            kept.insert(index, PhiCrop::around(&phi, &contours));
        }
        if let Method::Production {
            edge_refine_px,
            edge_refine_zone,
            edge_refine_median,
            edge_refine_method,
            ..
        } = s.method
        {
            if edge_refine_px > 0.0 && edge_refine_zone == EdgeRefineZone::All {
                if let Some(chan) = channels.get(&s.channel) {
                    let er = eyeforge_contour::EdgeRefine {
                        max_shift_px: edge_refine_px,
                        median_half_window: edge_refine_median,
                        locator: edge_refine_method.locator(),
                        ..eyeforge_contour::EdgeRefine::default()
                    };
                    eyeforge_contour::refine_to_edges(&mut contours, chan, &er);
                }
            }
        }
        if last_channel.get(&s.channel) == Some(&index) {
            channels.remove(&s.channel);
        }
        if let Some(k) = pyramid_key(s) {
            if last_pyramid.get(&k) == Some(&index) {
                pyramids.remove(&k);
            }
        }
        let area_px = phi.as_slice().iter().filter(|&&v| v < 0.0).count() as f64;
        let result = StructureResult {
            name: s.name.clone(),
            evolve: s.evolve,
            mode: match s.method {
                Method::Production { .. } => Mode::Production,
                Method::Reference { .. } => Mode::Reference,
            },
            channel: s.channel,
            enclosed_area_px: eyeforge_contour::enclosed_area(&contours),
            contours,
            area_px,
            iterations,
            stopped_by: stop,
            warnings,
            seconds: t0.elapsed().as_secs_f64(),
            phi: opts.keep_phi.then_some(phi),
            hand_edits: 0,
        };
        observer(Event::Finished {
            index,
            result: &result,
        });
        results[index] = Some(result);
    }
    let results: Vec<StructureResult> = results.into_iter().flatten().collect();
    Ok(Segmentation {
        image: plan.image_path.clone(),
        width: plan.image.width,
        height: plan.image.height,
        px_per_mm: plan.px_per_mm,
        coordinates:
            "pixels; x right, y down; the centre of the pixel in column i, row j is (i, j)".into(),
        structures: results,
    })
}

/// Per structure of `plan`, its result kept from `rerun`'s earlier segmentation (`None`: it
/// is segmented); all `None` without a re-run.
fn kept_results(plan: &SegmentPlan, rerun: Option<&Rerun>) -> Result<Vec<Option<StructureResult>>> {
    let n = plan.structures.len();
    let Some(r) = rerun else {
        return Ok(vec![None; n]);
    };
    let fail = |structure: &str, why: String| Error::Structure {
        path: plan.spec_path.clone(),
        structure: structure.to_string(),
        why,
    };
    for name in &r.structures {
        if !plan.structures.iter().any(|s| &s.name == name) {
            return Err(fail(
                name,
                "is not in the spec, so it cannot be segmented again".into(),
            ));
        }
    }
    let (w, h) = (plan.image.width, plan.image.height);
    if (r.previous.width, r.previous.height) != (w, h) {
        return Err(Error::Usage(format!(
            "the earlier segmentation is of a {}×{} image, this one is {w}×{h}: segment all structures",
            r.previous.width, r.previous.height
        )));
    }
    plan.structures
        .iter()
        .map(|s| {
            if r.structures.contains(&s.name) {
                return Ok(None);
            }
            match r.previous.structure(&s.name) {
                Some(k) => Ok(Some(k.clone())),
                None => Err(fail(
                    &s.name,
                    "was not segmented before, so it cannot be kept: segment it too".into(),
                )),
            }
        })
        .collect()
}

#[cfg(test)]
mod union_tests {

    use super::*;

    /// Signed distance to a circle, negative inside.
    fn disk(rows: usize, cols: usize, cx: f64, cy: f64, r: f64) -> Grid2<f32> {
        Grid2::from_fn(rows, cols, |y, x| {
            (((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt() - r) as f32
        })
    }

    #[test]
    fn the_union_of_two_disks_has_the_area_of_the_lens_formula() {
        let (rows, cols) = (120, 160);
        let (r1, r2, d) = (30.0f64, 15.0f64, 35.0f64);
        let mut a = disk(rows, cols, 60.0, 60.0, r1);
        // Two blobs far apart (as the two ciliary bodies): one small crop each.
        let b = Grid2::from_fn(rows, cols, |y, x| {
            let d1 = ((x as f64 - 60.0 - d).powi(2) + (y as f64 - 60.0).powi(2)).sqrt() - r2;
            let d2 = ((x as f64 - 10.0).powi(2) + (y as f64 - 110.0).powi(2)).sqrt() - 5.0;
            d1.min(d2) as f32
        });
        let crops = PhiCrop::around(&b, &eyeforge_contour::zero_contours(&b));
        assert_eq!(crops.len(), 2);
        for c in &crops {
            assert!(
                c.phi.shape().0 < 40 && c.phi.shape().1 < 40,
                "{:?}",
                c.phi.shape()
            );
            c.union_into(&mut a);
        }
        let small = std::f64::consts::PI * 25.0;
        // Area of the union = both disks minus their lens-shaped intersection.
        let lens = |r: f64, s: f64| r * r * ((d * d + r * r - s * s) / (2.0 * d * r)).acos();
        let k = 0.5 * ((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)).sqrt();
        let inter = lens(r1, r2) + lens(r2, r1) - k;
        let exact = std::f64::consts::PI * (r1 * r1 + r2 * r2) - inter + small;
        let contours = eyeforge_contour::zero_contours(&a);
        assert_eq!(contours.len(), 2, "the union and the far blob, no crack");
        let area = eyeforge_contour::enclosed_area(&contours);
        assert!((area - exact).abs() / exact < 2e-3, "{area} vs {exact}");
        // Far from the second disk nothing changed.
        assert_eq!(a[(60, 10)], disk(rows, cols, 60.0, 60.0, r1)[(60, 10)]);
        // A level set with nothing inside gives no crop.
        assert!(PhiCrop::around(&Grid2::new(5, 5, 2.0f32), &[]).is_empty());
    }

    #[test]
    fn contained_structures_run_first() {
        let plan = |contains: Vec<Vec<usize>>| -> Vec<StructurePlan> {
            contains
                .into_iter()
                .enumerate()
                .map(|(i, c)| StructurePlan {
                    name: format!("s{i}"),
                    evolve: Evolve::Grow,
                    channel: Channel::Gray,
                    edge_contrast: 1.0,
                    init: InitRegion {
                        rows: 1,
                        cols: 1,
                        parts: Vec::new(),
                    },
                    method: Method::Reference {
                        params: ls::DrlseParams::default(),
                        inner: 1,
                        outer: 1,
                    },
                    contains: c,
                })
                .collect()
        };
        assert_eq!(run_order(&plan(vec![vec![], vec![], vec![]])), [0, 1, 2]);
        // The phantom spec: globe_outer, globe_inner ⊃ {iris, ciliary_body}, lens, iris,
        // ciliary_body.
        assert_eq!(
            run_order(&plan(vec![vec![], vec![3, 4], vec![], vec![], vec![]])),
            [3, 4, 0, 1, 2]
        );
        assert_eq!(run_order(&plan(vec![vec![2], vec![2], vec![]])), [2, 0, 1]);
        assert_eq!(run_order(&plan(vec![vec![], vec![0], vec![]])), [0, 1, 2]);
    }
}
