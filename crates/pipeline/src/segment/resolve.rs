//! A [`SegmentSpec`] resolved against its image: the library's defaults, the automatic
//! regions where the spec asks for them, each structure's initial region rasterised and its
//! parameters in pixels ([`SegmentPlan`]).

use super::*;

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
    pub name: eyeforge_core::StructureName,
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
    let mut notes = Vec::new();
    let spec = if needs_auto(spec) {
        (resolved, notes) = resolve_auto(spec, spec_path, &image)?;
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
            structure: s.name.to_string(),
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
        notes,
    })
}

/// Whether `spec` leaves any initial region to the automatic initialisation: no structure at
/// all, one with `init = "auto"`, or one that snaps to its proposal.
pub(super) fn needs_auto(spec: &SegmentSpec) -> bool {
    spec.structures.is_empty()
        || spec
            .structures
            .iter()
            .any(|s| s.snap || s.init.as_slice().contains(&InitShape::Auto))
}

/// `spec` with its automatic initial regions filled in from `image` ([`crate::init`]): all five
/// structures when it names none, else each `init = "auto"` replaced by the proposed region of
/// that structure (its direction of evolution, and its channel unless the spec sets one), and
/// each `snap = true` structure's drawn shapes joined by the proposals they touch
/// ([`crate::init::AutoInit::snap`]). Also returns the log's lines about the snaps.
///
/// # Errors
/// The image is not an eye section the initialisation can read, or it found no region for a
/// structure that asks for one: a spec error naming the structure.
pub(super) fn resolve_auto(
    spec: &SegmentSpec,
    spec_path: &Path,
    image: &Image,
) -> Result<(SegmentSpec, Vec<String>)> {
    let mut notes = Vec::new();
    // Snapping is a help: without an eye to propose from, the drawings stand alone.
    let only_snaps = !spec.structures.is_empty()
        && !spec
            .structures
            .iter()
            .any(|s| s.init.as_slice().contains(&InitShape::Auto));
    let auto = match crate::init::auto_init(image, spec.px_per_mm) {
        Ok(a) => Some(a),
        Err(e) if only_snaps => {
            notes.push(format!(
                "snap: the automatic initialisation found nothing to snap to ({e}); the drawn starts are segmented alone"
            ));
            None
        }
        Err(e) => {
            return Err(Error::Spec {
                path: spec_path.to_path_buf(),
                source: crate::error::SpecError::Invalid {
                    key: "init".into(),
                    why: format!("automatic initialisation: {e}"),
                },
            })
        }
    };
    let proposed = auto
        .as_ref()
        .map(|a| a.spec(&spec.image.to_string_lossy()).structures)
        .unwrap_or_default();
    let mut out = spec.clone();
    if out.structures.is_empty() {
        out.structures = proposed;
        return Ok((out, notes));
    }
    let (rows, cols) = (image.height as usize, image.width as usize);
    for s in &mut out.structures {
        if let (true, Some(name)) = (s.snap, s.name.known()) {
            let found = proposed.iter().find(|p| p.name == s.name);
            let snapped = auto
                .as_ref()
                .and_then(|a| a.snap(name, s.init.as_slice(), rows, cols));
            match (snapped, found) {
                (Some(shapes), Some(p)) => {
                    notes.push(format!(
                        "{}: the drawn start snapped to {} proposed region(s) it touches",
                        s.name,
                        shapes.len() - s.init.as_slice().len()
                    ));
                    s.init = crate::spec::OneOrMany::Many(shapes);
                    s.params = s.params.or(&p.params);
                }
                _ => {
                    if auto.is_some() {
                        notes.push(format!(
                            "{}: snap: the drawn start touches no proposed region; it is segmented from the drawing alone",
                            s.name
                        ));
                    }
                    let channel = s
                        .params
                        .channel
                        .or(found.and_then(|p| p.params.channel))
                        .or(spec.defaults.channel)
                        .unwrap_or(Channel::Gray);
                    let mut drawn = crate::init::drawn_start_params(s.name.as_str(), channel);
                    crate::init::scale_levels(
                        &mut drawn,
                        spec.px_per_mm.or(auto.as_ref().map(|a| a.px_per_mm)),
                    );
                    s.params = s.params.or(&drawn);
                }
            }
            continue;
        }
        if !s.init.as_slice().contains(&InitShape::Auto) {
            continue;
        }
        let Some(p) = proposed.iter().find(|p| p.name == s.name) else {
            return Err(Error::Structure {
                path: spec_path.to_path_buf(),
                structure: s.name.to_string(),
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
    Ok((out, notes))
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
    pub(super) fn fill_into(&self, m: &mut Grid2<bool>) {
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
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) parts: Vec<InitPart>,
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

/// The pixels of the drawn `shapes` (rectangles, circles, polygons, as a plan rasterises them)
/// in a `rows × cols` image; mask files and `"auto"` are left out, as are shapes with no pixel
/// inside.
pub(crate) fn drawn_mask(shapes: &[InitShape], rows: usize, cols: usize) -> Grid2<bool> {
    let mut m = Grid2::new(rows, cols, false);
    let fail = |why: String| Error::Usage(why);
    for sh in shapes {
        if matches!(sh, InitShape::Mask(_) | InitShape::Auto) {
            continue;
        }
        if let Ok(part) = resolve_shape(sh, Path::new("."), cols, rows, &fail) {
            part.fill_into(&mut m);
        }
    }
    m
}

pub(super) fn resolve_shape(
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

pub(super) fn describe(shape: &InitShape) -> String {
    match shape {
        InitShape::Rect(r) => format!("rect {r:?}"),
        InitShape::Circle(c) => format!("circle {c:?}"),
        InitShape::Polygon(p) => format!("polygon of {} vertices", p.len()),
        InitShape::Mask(m) => format!("mask {}", m.display()),
        InitShape::Auto => "auto".into(),
    }
}

/// Turns merged parameters into a level-set method, converting millimetres to pixels.
pub(super) fn resolve_method(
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
