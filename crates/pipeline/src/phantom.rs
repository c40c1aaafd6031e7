//! Phantom slices on disk: `slice.png`, `labels.png`, `truth.json` and a ready `spec.toml`,
//! and the accuracy of a segmentation against the phantom's truth.

use eyeforge_contour::metrics;
use eyeforge_core::{Point2, Structure, StructureName, Tissue};
use eyeforge_imageio::Channel;
use eyeforge_phantom::{Evolve as PEvolve, InitShape as PShape, Phantom, PhantomParams, Style};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::output::OutputDir;
use crate::segment::Segmentation;
use crate::spec::{
    DrlseKeys, EdgeRefineKeys, EdgeRefineMethod, EdgeRefineZone, Evolve, InitShape, OneOrMany,
    Params, SegmentSpec, StructureSpec,
};

/// Generates a phantom; errors name the parameter out of range.
pub fn generate(p: &PhantomParams) -> Result<Phantom> {
    Ok(eyeforge_phantom::generate(p)?)
}

/// File name of the slice image. Always a lossless PNG: with `jpeg_quality` the phantom's
/// pixels have already been through a JPEG round trip, so its artefacts are in the PNG and a
/// second lossy encoding is avoided.
pub fn slice_file_name(_p: &PhantomParams) -> &'static str {
    "slice.png"
}

/// Per-structure DRLSE parameters for phantoms, tuned on phantoms of both styles with the
/// phantom's own initial regions (`eyeforge bench accuracy` measures the result): σ = 0.04 mm
/// (0.015 mm for the inner wall, 0.025 mm for the iris and the ciliary body), the defaults
/// otherwise, and a balloon weight |α| per structure and style — strong enough to
/// carry the front across texture and pigment layers inside a tissue, weak enough not to leak
/// through its outer edge. The measurements behind each value are in docs/phantom-tuning.md.
fn phantom_params(name: Structure, style: Style) -> Params {
    // Cryosection's outer wall is weaker: an extraocular muscle on the sclera is farther from
    // the background colour than the sclera is, and a stronger balloon bulges into it.
    let alpha = match (name, style) {
        (Structure::GlobeOuter, Style::Histology) => 4.0,
        (Structure::GlobeOuter, Style::Cryosection) => 1.5,
        (Structure::GlobeInner, Style::Histology) => 3.0,
        (Structure::GlobeInner, Style::Cryosection) => 5.0,
        (Structure::CiliaryBody, Style::Cryosection) => 3.0,
        (Structure::CiliaryBody, Style::Histology) => 4.0,
        _ => 5.0,
    };
    let channel = match (name, style) {
        (Structure::Iris, Style::Histology) => Some(Channel::Saturation),
        (Structure::Iris, Style::Cryosection) => Some(Channel::G),
        _ => None,
    };
    // The outer wall is found from inside the sclera, whose fibre clefts make weak edges
    // parallel to the front: a contrast scale lets the front cross them (the paler
    // cryosection sclera has a weaker outer edge, so less there).
    let edge_contrast = match (name, style) {
        (Structure::GlobeOuter, Style::Histology) => Some(2.0),
        (Structure::GlobeOuter, Style::Cryosection) => Some(1.5),
        // From the cavity side, k < 1 makes the faint retina an edge the balloon stops at.
        (Structure::GlobeInner, Style::Histology) => Some(0.5),
        (Structure::GlobeInner, Style::Cryosection) => Some(0.15),
        // k > 1 carries the front over the weak edges of the processes and pigment.
        (Structure::CiliaryBody, Style::Histology) => Some(1.5),
        (Structure::CiliaryBody, Style::Cryosection) => Some(1.25),
        _ => None,
    };
    // Enough smoothing that the empty cavity's noise makes no edge; less for the thin uvea.
    let sigma_mm = match (name, style) {
        (Structure::GlobeInner, Style::Histology) => 0.04,
        (Structure::GlobeInner, Style::Cryosection) => 0.08,
        (Structure::Iris | Structure::CiliaryBody, _) => 0.025,
        _ => 0.04,
    };
    // Sub-pixel edges help the thin, strongly bounded structures; the walls' texture skews
    // the edge profile, so of the inner wall only histology's posterior cornea is refined.
    let edge_refine_px = (matches!(
        name,
        Structure::Iris | Structure::CiliaryBody | Structure::GlobeOuter | Structure::Lens
    ) || (name == Structure::GlobeInner && style == Style::Histology))
        .then_some(1.0);
    // Where the refined edge lies nearer the truth than the level set: all of histology's
    // outer wall, cryosection's behind the limbus only, histology's posterior cornea.
    let edge_refine_zone = match (name, style) {
        (Structure::GlobeOuter, Style::Histology) => Some(EdgeRefineZone::All),
        (Structure::GlobeOuter, Style::Cryosection) => Some(EdgeRefineZone::Sclera),
        (Structure::GlobeInner, Style::Histology) => Some(EdgeRefineZone::Cornea),
        _ => None,
    };
    // A wide median moves the outline by its offset without following each vertex's noise.
    let edge_refine_median = if name == Structure::Lens {
        Some(15)
    } else {
        (matches!(name, Structure::GlobeOuter | Structure::GlobeInner) && style == Style::Histology)
            .then_some(30)
    };
    // A step fitted across the lens outline finds its edge closer than the level set does.
    let edge_refine_method = (name == Structure::Lens).then_some(EdgeRefineMethod::Step);
    // The iris's dark pigment rim pulls the colour channels' edge inside the pupil margin;
    // the grey level's edge lies on it.
    let pupil_margin_channel = (name == Structure::Iris).then_some(Channel::Gray);
    Params {
        channel,
        drlse: DrlseKeys {
            sigma_mm: Some(sigma_mm),
            alpha: Some(alpha),
            edge_contrast,
            ..DrlseKeys::default()
        },
        edge: EdgeRefineKeys {
            edge_refine_px,
            edge_refine_zone,
            edge_refine_median,
            edge_refine_method,
            pupil_margin_channel,
        },
        ..Params::default()
    }
}

/// Coarse-to-fine levels for a phantom at `px_per_mm`: enough halvings that the coarsest level
/// is at most about 20 px/mm, where the tuned parameters converge in a few hundred iterations.
fn pyramid_levels(px_per_mm: f64) -> usize {
    (px_per_mm / 20.0).log2().ceil().max(0.0) as usize
}

/// The segmentation spec that segments `ph` (its suggested initial regions, tuned parameters).
pub fn spec_for(ph: &Phantom, image: &str) -> SegmentSpec {
    let inits = ph.suggested_inits();
    let names: Vec<Structure> = inits.iter().map(|s| s.name).collect();
    let structures = inits
        .into_iter()
        .map(|s| {
            let mut params = phantom_params(s.name, ph.truth.params.style);
            let levels = pyramid_levels(ph.truth.px_per_mm);
            if levels > 0 {
                params.engine.coarse_to_fine = Some(levels);
            }
            if params.channel.is_none() {
                params.channel = s.channel.parse::<Channel>().ok();
            }
            StructureSpec {
                init: OneOrMany::Many(
                    s.shapes
                        .into_iter()
                        .map(|sh| match sh {
                            PShape::Rect(r) => InitShape::Rect(r),
                            PShape::Circle(c) => InitShape::Circle(c),
                            PShape::Polygon(p) => InitShape::Polygon(p),
                        })
                        .collect(),
                ),
                evolve: Some(match s.evolve {
                    PEvolve::Shrink => Evolve::Shrink,
                    PEvolve::Grow => Evolve::Grow,
                }),
                // The cavity holds the iris and the ciliary body: where the inner wall runs
                // behind them, it is their outline.
                contains: crate::spec::cavity_contains(
                    s.name,
                    &[Structure::CiliaryBody, Structure::Iris],
                    &names,
                ),
                name: s.name.into(),
                params,
                snap: false,
            }
        })
        .collect();
    SegmentSpec {
        image: image.into(),
        px_per_mm: Some(ph.truth.px_per_mm),
        max_pixels: None,
        ignore_orientation: false,
        defaults: Params::default(),
        structures,
    }
}

/// Writes `slice.png`, `labels.png`, `truth.json` and `spec.toml` into `out`
/// under `prefix` (`""` or `"phantom/"`). Returns the spec written.
pub fn write_phantom(out: &OutputDir, prefix: &str, ph: &Phantom) -> Result<SegmentSpec> {
    write_phantom_with(out, prefix, ph, InitMode::Oracle)
}

/// [`write_phantom`] with the spec of `mode` ([`spec_with`]).
///
/// # Errors
/// As [`spec_with`], or a write failure.
pub fn write_phantom_with(
    out: &OutputDir,
    prefix: &str,
    ph: &Phantom,
    mode: InitMode,
) -> Result<SegmentSpec> {
    let name = slice_file_name(&ph.truth.params);
    let (w, h) = (ph.width, ph.height);
    out.write_with(&format!("{prefix}{name}"), |f| {
        eyeforge_imageio::write_png_rgb8(f, w, h, &ph.rgb)
    })?;
    out.write_with(&format!("{prefix}labels.png"), |f| {
        eyeforge_imageio::write_png_gray8(f, w, h, ph.labels.as_slice())
    })?;
    out.write_json(&format!("{prefix}truth.json"), &ph.truth)?;
    let spec = spec_with(ph, mode)?;
    let text = format!(
        "# Segmentation spec for this phantom (eyeforge phantom, seed {}, init {}). Run: eyeforge segment spec.toml --out seg\n{}",
        ph.truth.params.seed,
        mode.name(),
        spec.to_toml_string()
    );
    out.write(&format!("{prefix}spec.toml"), text.as_bytes())?;
    Ok(spec)
}

/// Accuracy of one segmented structure against the phantom's truth.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StructureAccuracy {
    /// Structure name.
    pub name: StructureName,
    /// Dice coefficient of the φ < 0 pixels against the truth mask.
    pub dice: f64,
    /// Symmetric mean boundary distance, pixels.
    pub mean_boundary_px: f64,
    /// Symmetric Hausdorff distance, pixels.
    pub hausdorff_px: f64,
    /// Mean signed offset of the segmented boundary from the truth, pixels: the enclosed area
    /// of the segmentation minus the truth's, over the truth's perimeter (positive: the
    /// segmentation is too large, its boundary lies outside the truth on average). A bias
    /// the unsigned distances do not show; it is what a thickness between two structures
    /// inherits.
    #[serde(default)]
    pub mean_offset_px: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Warnings raised while segmenting.
    pub warnings: Vec<String>,
}

/// Compares a segmentation with the truth of the phantom it was run on.
///
/// Dice uses the pixel masks (segmentation: pixels inside the zero contours; truth: the
/// structure's label set); distances use the sub-pixel contours and truth polygons.
pub fn accuracy(ph: &Phantom, seg: &Segmentation) -> Vec<StructureAccuracy> {
    let (rows, cols) = ph.labels.shape();
    seg.structures
        .iter()
        .filter_map(|s| {
            let truth_mask = ph.structure_mask(&s.name)?;
            let truth_polys: Vec<Vec<Point2>> = ph
                .truth
                .structures
                .iter()
                .find(|r| r.name == s.name)?
                .polygons
                .iter()
                .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
                .collect();
            let seg_mask = eyeforge_contour::inside_mask(rows, cols, &s.contours);
            let seg_polys: Vec<Vec<Point2>> = s.contours.iter().map(|c| c.points.clone()).collect();
            let d = metrics::boundary_distance(&seg_polys, &truth_polys);
            // The truth's area is its pixel count (an unbiased estimate of its polygons' area
            // whatever their orientation and nesting).
            let truth_area = truth_mask.as_slice().iter().filter(|&&b| b).count() as f64;
            let perimeter: f64 = truth_polys.iter().map(|p| closed_length(p)).sum();
            let seg_area = eyeforge_contour::enclosed_area(&s.contours);
            Some(StructureAccuracy {
                name: s.name.clone(),
                dice: metrics::dice(&seg_mask, &truth_mask),
                mean_boundary_px: d.mean,
                hausdorff_px: d.hausdorff,
                mean_offset_px: if perimeter > 0.0 {
                    (seg_area - truth_area) / perimeter
                } else {
                    0.0
                },
                iterations: s.iterations,
                warnings: s.warnings.clone(),
            })
        })
        .collect()
}

/// Length of a closed polyline (the closing edge included).
fn closed_length(p: &[Point2]) -> f64 {
    if p.len() < 2 {
        return 0.0;
    }
    (0..p.len())
        .map(|i| (p[(i + 1) % p.len()] - p[i]).norm())
        .sum()
}

/// Generates the phantom of `params`, segments it with its own spec (in memory, the same
/// spec `eyeforge phantom` writes), and scores the result against its truth.
pub fn segment_phantom(params: &PhantomParams) -> Result<(Segmentation, Vec<StructureAccuracy>)> {
    segment_phantom_with(params, InitMode::Oracle)
}

/// [`segment_phantom`] with the initial regions of `mode`.
pub fn segment_phantom_with(
    params: &PhantomParams,
    mode: InitMode,
) -> Result<(Segmentation, Vec<StructureAccuracy>)> {
    let ph = generate(params)?;
    let seg = segment_generated_with(&ph, mode)?;
    let acc = accuracy(&ph, &seg);
    Ok((seg, acc))
}

/// The phantom's slice as an in-memory image (what loading its written PNG gives).
pub fn image_of(ph: &Phantom) -> eyeforge_imageio::Image {
    eyeforge_imageio::Image {
        width: ph.width,
        height: ph.height,
        pixels: eyeforge_imageio::Pixels::Rgb8(ph.rgb.clone()),
    }
}

/// Where the initial regions of a phantom's segmentation come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum InitMode {
    /// From the image alone ([`crate::init::auto_init`], scale estimated), with the channels
    /// it chooses and the library's parameters otherwise: what a user with no drawing gets.
    #[default]
    Auto,
    /// The automatic regions, with the parameters tuned per phantom style: separates the
    /// regions' effect from the parameters'. An oracle for the parameters.
    AutoTuned,
    /// What a person draws in a minute ([`rough_shapes`]): a box around the globe, a small
    /// off-centre circle in the vitreous and in the lens, a short stroke along each iris and
    /// ciliary body; the parameters and channels chosen from the image as in `Auto`.
    Rough,
    /// The phantom's own spec ([`spec_for`]): the true outlines inset by a fraction of a
    /// millimetre and the tuned parameters. An oracle, kept as an upper reference.
    Oracle,
}

impl InitMode {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InitMode::Auto => "auto",
            InitMode::AutoTuned => "auto-tuned",
            InitMode::Rough => "rough",
            InitMode::Oracle => "oracle",
        }
    }
}

/// The segmentation spec of `ph` under `mode`.
///
/// # Errors
/// The automatic initialisation found no eye ([`crate::Error::Init`]).
pub fn spec_with(ph: &Phantom, mode: InitMode) -> Result<SegmentSpec> {
    let name = slice_file_name(&ph.truth.params);
    if mode == InitMode::Oracle {
        return Ok(spec_for(ph, name));
    }
    let auto = crate::init::auto_init(&image_of(ph), None).map_err(|e| crate::Error::Init {
        at: "automatic initialisation".into(),
        source: e,
        hint: String::new(),
    });
    if mode == InitMode::Rough {
        // The shapes drawn; each structure's channel and parameters from the automatic
        // initialisation where it found the structure, else the library's defaults.
        let auto_spec = auto.ok().map(|a| a.spec(name));
        let shapes = rough_shapes(ph);
        let names: Vec<Structure> = shapes.iter().map(|s| s.0).collect();
        let structures = shapes
            .into_iter()
            .map(|(n, init, evolve)| {
                let found = auto_spec
                    .as_ref()
                    .and_then(|sp| sp.structures.iter().find(|s| s.name == n));
                // A click in the vitreous and a stroke along the iris or the ciliary body
                // snap to the proposal they touch, at segmentation (the lens grows from its
                // click alone: snapped, its mean boundary distance on seeds 41–80 went from
                // 0.15 to 0.22 px); the channel is the one found.
                let snap = found.is_some()
                    && matches!(
                        n,
                        Structure::Iris | Structure::CiliaryBody | Structure::GlobeInner
                    );
                let mut params = match found.and_then(|s| s.params.channel) {
                    Some(ch) if snap => Params {
                        channel: Some(ch),
                        ..Params::default()
                    },
                    Some(ch) => crate::init::drawn_start_params(n.name(), ch),
                    None => Params::default(),
                };
                crate::init::scale_levels(
                    &mut params,
                    auto_spec.as_ref().and_then(|sp| sp.px_per_mm),
                );
                StructureSpec {
                    // Grown from the vitreous, the cavity stops at the lens: it holds it too.
                    contains: crate::spec::cavity_contains(
                        n,
                        &[Structure::CiliaryBody, Structure::Iris, Structure::Lens],
                        &names,
                    ),
                    // The image's parameters for the channel found, without the proposal's
                    // own (its start lies on the outline; a drawn box far outside it), unless
                    // the drawing snaps to the proposal.
                    params,
                    name: n.into(),
                    init: OneOrMany::Many(init),
                    evolve: Some(evolve),
                    snap,
                }
            })
            .collect();
        return Ok(SegmentSpec {
            image: name.into(),
            px_per_mm: auto_spec.and_then(|s| s.px_per_mm),
            max_pixels: None,
            ignore_orientation: false,
            defaults: Params::default(),
            structures,
        });
    }
    let mut spec = auto?.spec(name);
    if mode == InitMode::AutoTuned {
        let tuned = spec_for(ph, name);
        spec.px_per_mm = tuned.px_per_mm;
        for s in &mut spec.structures {
            if let Some(t) = tuned.structures.iter().find(|t| t.name == s.name) {
                s.params = t.params.clone();
            }
        }
    }
    Ok(spec)
}

/// A small seeded generator for the rough shapes (splitmix64): each seed its own hand.
struct Hand(u64);

impl Hand {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn between(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn to_points(poly: &[[f64; 2]]) -> Vec<Point2> {
    poly.iter().map(|p| Point2::new(p[0], p[1])).collect()
}

/// Distance from `p` to the closed polygon's boundary.
fn boundary_distance(p: Point2, poly: &[Point2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            (a + ab * t - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The point of `inside` farthest from its boundary and from every polygon of `avoid`, and
/// that distance (a grid search at 1/40 of the polygon's size, then a finer one around it).
fn deepest(inside: &[Point2], avoid: &[Vec<Point2>]) -> (Point2, f64) {
    let depth = |p: Point2| {
        if !eyeforge_core::point_in_polygon(p, inside)
            || avoid.iter().any(|a| eyeforge_core::point_in_polygon(p, a))
        {
            return -1.0;
        }
        avoid
            .iter()
            .map(|a| boundary_distance(p, a))
            .fold(boundary_distance(p, inside), f64::min)
    };
    let (mut lo, mut hi) = (inside[0], inside[0]);
    for p in inside {
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let mut best = ((lo + hi.coords) * 0.5, -1.0);
    let mut step = (hi - lo).max() / 40.0;
    let mut centre = best.0;
    let mut half = (hi - lo).max() / 2.0;
    for _ in 0..3 {
        let k = (half / step).ceil() as i64;
        for i in -k..=k {
            for j in -k..=k {
                let p = centre + eyeforge_core::Vector2::new(i as f64 * step, j as f64 * step);
                let d = depth(p);
                if d > best.1 {
                    best = (p, d);
                }
            }
        }
        centre = best.0;
        half = 2.0 * step;
        step /= 8.0;
    }
    best
}

/// The shapes a person draws on `ph` in a minute, from its truth but only coarsely (the
/// any-slice issue's `rough` start), varied per seed: a box 5–20 % larger than the globe, off
/// centre; a circle of 20–40 % of the largest inscribed radius in the vitreous (and one in the
/// anterior chamber, which the lens and iris close off) and in the lens, placed off-centre; a stroke 2–6 px wide along the middle 40–70 % of each iris and
/// ciliary body blob, through its deepest point along its longest direction.
pub fn rough_shapes(ph: &Phantom) -> Vec<(Structure, Vec<InitShape>, Evolve)> {
    let mut hand = Hand(ph.truth.params.seed ^ 0x5EED_0FAB_0A0D);
    let polys = |s: Structure| -> Vec<Vec<Point2>> {
        ph.truth
            .structures
            .iter()
            .filter(|r| r.name == s.name())
            .flat_map(|r| r.polygons.iter().map(|p| to_points(p)))
            .filter(|p| p.len() >= 3)
            .collect()
    };
    let (w, h) = (f64::from(ph.width), f64::from(ph.height));
    let mut out = Vec::new();
    let globe = polys(Structure::GlobeOuter);
    if let Some(g) = globe.iter().max_by(|a, b| {
        eyeforge_core::signed_area(a)
            .abs()
            .total_cmp(&eyeforge_core::signed_area(b).abs())
    }) {
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in g {
            (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
        }
        let grow = hand.between(0.05, 0.20);
        let (gw, gh) = ((x1 - x0) * grow, (y1 - y0) * grow);
        let (sx, sy) = (hand.next(), hand.next());
        let rect = [
            (x0 - gw * sx).max(0.0),
            (y0 - gh * sy).max(0.0),
            (x1 + gw * (1.0 - sx)).min(w - 1.0),
            (y1 + gh * (1.0 - sy)).min(h - 1.0),
        ];
        out.push((
            Structure::GlobeOuter,
            vec![InitShape::Rect(rect)],
            Evolve::Shrink,
        ));
    }
    let lens = polys(Structure::Lens);
    let circle_in = |inside: &[Vec<Point2>], avoid: &[Vec<Point2>], hand: &mut Hand| {
        let poly = inside.iter().max_by(|a, b| {
            eyeforge_core::signed_area(a)
                .abs()
                .total_cmp(&eyeforge_core::signed_area(b).abs())
        })?;
        let (c, depth) = deepest(poly, avoid);
        if depth <= 2.0 {
            return None;
        }
        let r = (hand.between(0.2, 0.4) * depth).max(1.5);
        let off = hand.next() * 0.5 * (depth - r);
        let a = hand.between(0.0, std::f64::consts::TAU);
        Some(InitShape::Circle([
            c.x + off * a.cos(),
            c.y + off * a.sin(),
            r,
        ]))
    };
    // The cavity holds the anterior chamber too, which the lens and the iris close off from
    // the vitreous: a second click there, as the workbench's rule for globe_inner asks.
    let aqueous: Vec<Vec<Point2>> = ph
        .truth
        .tissues
        .iter()
        .filter(|r| r.name == Tissue::Aqueous.name())
        .flat_map(|r| r.polygons.iter().map(|p| to_points(p)))
        .collect();
    let inner: Vec<InitShape> = [
        circle_in(&polys(Structure::GlobeInner), &lens, &mut hand),
        circle_in(&aqueous, &[], &mut hand),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !inner.is_empty() {
        out.push((Structure::GlobeInner, inner, Evolve::Grow));
    }
    if let Some(c) = circle_in(&lens, &[], &mut hand) {
        out.push((Structure::Lens, vec![c], Evolve::Grow));
    }
    for name in [Structure::Iris, Structure::CiliaryBody] {
        let mut strokes = Vec::new();
        for blob in polys(name) {
            let (c, depth) = deepest(&blob, &[]);
            if depth <= 0.5 {
                continue;
            }
            // The blob's longest direction: the principal axis of its outline.
            let n = blob.len() as f64;
            let m = blob.iter().fold(Point2::origin(), |a, p| a + p.coords / n);
            let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
            for p in &blob {
                let d = p - m;
                (sxx, sxy, syy) = (sxx + d.x * d.x, sxy + d.x * d.y, syy + d.y * d.y);
            }
            let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
            let dir = eyeforge_core::Vector2::new(theta.cos(), theta.sin());
            // How far the line through the deepest point stays inside, each way.
            let reach = |sign: f64| {
                let mut t = 0.0;
                while eyeforge_core::point_in_polygon(c + dir * (sign * (t + 0.5)), &blob) {
                    t += 0.5;
                }
                t
            };
            let (back, fwd) = (reach(-1.0), reach(1.0));
            let frac = hand.between(0.4, 0.7);
            let centre = hand.between(-0.15, 0.15) * (back + fwd);
            let mid = (fwd - back) / 2.0 + centre;
            let half = frac * (back + fwd) / 2.0;
            let (mut a, mut b) = (
                c + dir * (mid - half).max(-back),
                c + dir * (mid + half).min(fwd),
            );
            let nrm = eyeforge_core::Vector2::new(-dir.y, dir.x);
            // A brush a few pixels wide, as a drawing tool makes, kept inside the blob: where
            // a corner sticks out (the blob narrows), the stroke is shortened, then thinned.
            let mut wdt = (0.4 * depth).clamp(1.0, 3.0);
            let corners =
                |a: Point2, b: Point2, w: f64| [a + nrm * w, b + nrm * w, b - nrm * w, a - nrm * w];
            for _ in 0..40 {
                if corners(a, b, wdt)
                    .iter()
                    .all(|q| eyeforge_core::point_in_polygon(*q, &blob))
                {
                    break;
                }
                if (b - a).norm() > 4.0 {
                    let m = Point2::from((a.coords + b.coords) * 0.5);
                    (a, b) = (a + (m - a) * 0.1, b + (m - b) * 0.1);
                } else {
                    wdt *= 0.8;
                }
            }
            strokes.push(InitShape::Polygon(
                corners(a, b, wdt).iter().map(|p| [p.x, p.y]).collect(),
            ));
        }
        if !strokes.is_empty() {
            out.push((name, strokes, Evolve::Grow));
        }
    }
    out
}

/// Segments a generated phantom in memory with its own spec ([`spec_for`]).
pub fn segment_generated(ph: &Phantom) -> Result<Segmentation> {
    segment_generated_with(ph, InitMode::Oracle)
}

/// Segments a generated phantom in memory with the spec of `mode` ([`spec_with`]).
pub fn segment_generated_with(ph: &Phantom, mode: InitMode) -> Result<Segmentation> {
    let params = &ph.truth.params;
    let name = slice_file_name(params);
    let spec = spec_with(ph, mode)?;
    let image = image_of(ph);
    let here = std::path::Path::new(".");
    let plan = crate::segment::plan(&spec, &here.join("spec.toml"), here, here.join(name), image)?;
    let go = &mut |_: crate::segment::Event<'_>| eyeforge_levelset::Control::Continue;
    let mut seg = crate::segment::run(&plan, &Default::default(), go)?;
    let model_spec = crate::demo::phantom_model_spec(&ph.truth);
    crate::refine::run(&mut seg, &plan, None, Some(&model_spec), go);
    Ok(seg)
}

#[cfg(test)]
mod init_tests {
    use super::*;

    /// From the image alone (no truth, no drawing, the scale estimated), the automatic
    /// initialisation gives the globe's outer surface and the lens within the targets of the
    /// any-slice issue on a histology and a cryosection phantom (attached tissue and dust
    /// included), and the globe's diameter within 4 % of the truth's.
    #[test]
    fn automatic_initialisation_segments_the_globe_and_the_lens() {
        // Seed 12 with a dented wall and a cracked lens: a piece of the lens that the iris
        // touches must not be proposed as ciliary body.
        let cracked = eyeforge_phantom::Damage {
            wall_deformation: true,
            lens_cracks: true,
            ..Default::default()
        };
        for (seed, style, damage) in [
            (5, Style::Histology, Default::default()),
            (8, Style::Cryosection, Default::default()),
            (12, Style::Histology, cracked),
        ] {
            let ph = generate(&PhantomParams {
                seed,
                style,
                damage,
                ..PhantomParams::default()
            })
            .unwrap();
            let auto = crate::init::auto_init(&image_of(&ph), None).unwrap();
            // The globe's size in pixels (the scale's estimate assumes 24 mm for it).
            let truth_px = ph.truth.measurements.equatorial_diameter * ph.truth.px_per_mm;
            assert!(
                (auto.globe_diameter_px / truth_px - 1.0).abs() < 0.04,
                "seed {seed}: {} px across, truth {truth_px}",
                auto.globe_diameter_px
            );
            let seg = segment_generated_with(&ph, InitMode::Auto).unwrap();
            let acc = accuracy(&ph, &seg);
            for name in ["globe_outer", "lens"] {
                let a = acc.iter().find(|a| a.name == name).unwrap();
                assert!(a.dice >= 0.97, "seed {seed} {name}: Dice {}", a.dice);
            }
            let lens = acc.iter().find(|a| a.name == "lens").unwrap();
            assert!(lens.mean_boundary_px <= 1.0, "seed {seed}: {lens:?}");
            // The iris is the thin tissue in front of the lens, the whole strip from the pupil
            // to its root, and the ciliary body gives it up where it grew along it.
            for (name, least) in [("iris", 0.9), ("ciliary_body", 0.75)] {
                let a = acc.iter().find(|a| a.name == name).unwrap();
                eprintln!("seed {seed} {name}: Dice {:.3}", a.dice);
                assert!(a.dice >= least, "seed {seed} {name}: {a:?}");
            }
        }
    }
}

#[cfg(test)]
mod rough_tests {
    use super::*;

    /// The rough shapes lie where a person puts them: the box around the whole globe, the
    /// circles inside the vitreous, the anterior chamber and the lens, each stroke inside its
    /// blob; and two seeds draw differently.
    #[test]
    fn rough_shapes_are_coarse_but_in_place() {
        let mut boxes = Vec::new();
        for seed in [1, 2, 3] {
            let ph = generate(&PhantomParams {
                seed,
                ..PhantomParams::default()
            })
            .unwrap();
            let truth = |name: &str| -> Vec<Vec<Point2>> {
                ph.truth
                    .structures
                    .iter()
                    .filter(|r| r.name == name)
                    .flat_map(|r| r.polygons.iter().map(|p| to_points(p)))
                    .collect()
            };
            let inside = |p: Point2, name: &str| {
                truth(name)
                    .iter()
                    .any(|poly| eyeforge_core::point_in_polygon(p, poly))
            };
            let shapes = rough_shapes(&ph);
            let names: Vec<&str> = shapes.iter().map(|s| s.0.name()).collect();
            assert_eq!(
                names,
                ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"],
                "seed {seed}"
            );
            for (name, init, _) in &shapes {
                for sh in init {
                    match sh {
                        InitShape::Rect(r) => {
                            for p in truth("globe_outer").iter().flatten() {
                                assert!(
                                    p.x >= r[0] && p.x <= r[2] && p.y >= r[1] && p.y <= r[3],
                                    "seed {seed}: the box misses the globe at {p:?}"
                                );
                            }
                            boxes.push(*r);
                        }
                        InitShape::Circle([x, y, rad]) => {
                            let c = Point2::new(*x, *y);
                            assert!(inside(c, name.name()) && *rad >= 1.5, "seed {seed} {name}");
                        }
                        InitShape::Polygon(p) => {
                            for q in p {
                                assert!(
                                    inside(Point2::new(q[0], q[1]), name.name()),
                                    "seed {seed} {name}"
                                );
                            }
                        }
                        other => panic!("seed {seed} {name}: {other:?}"),
                    }
                }
            }
            let inner = &shapes[1].1;
            assert_eq!(inner.len(), 2, "vitreous and anterior chamber");
        }
        assert!(boxes[0] != boxes[1], "every seed its own hand");
    }
}

#[cfg(test)]
mod auto_spec_tests {
    use super::*;

    fn plan_of(ph: &Phantom, toml: &str) -> Result<crate::segment::SegmentPlan> {
        let spec = SegmentSpec::from_toml_str(toml).unwrap();
        let here = std::path::Path::new(".");
        crate::segment::plan(
            &spec,
            &here.join("spec.toml"),
            here,
            here.join("slice.png"),
            image_of(ph),
        )
    }

    /// A spec that names only the image segments all five structures from automatic regions;
    /// `init = "auto"` fills one structure's region and direction and keeps the spec's own
    /// parameters; a structure the initialisation cannot propose is an error naming it.
    #[test]
    fn init_auto_and_a_spec_without_structures() {
        let ph = generate(&PhantomParams {
            seed: 5,
            ..PhantomParams::default()
        })
        .unwrap();
        let plan = plan_of(&ph, "image = \"slice.png\"\n").unwrap();
        let names: Vec<&str> = plan.structures.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"]
        );
        let toml = "image = \"slice.png\"\n[[structure]]\nname = \"globe_outer\"\nevolve = \"grow\"\nchannel = \"gray\"\ninit = \"auto\"\n";
        let plan = plan_of(&ph, toml).unwrap();
        assert_eq!(plan.structures.len(), 1);
        let s = &plan.structures[0];
        assert_eq!(s.evolve, Evolve::Shrink);
        assert_eq!(s.channel, Channel::Gray);
        let truth = ph
            .labels
            .as_slice()
            .iter()
            .filter(|&&l| l != 0 && l != 9)
            .count() as f64;
        let init = s.init.mask().as_slice().iter().filter(|&&b| b).count() as f64;
        assert!(init > truth && init < 1.2 * truth, "{init} vs {truth}");
        let toml = "image = \"slice.png\"\n[[structure]]\nname = \"retina\"\nevolve = \"grow\"\ninit = \"auto\"\n";
        let e = plan_of(&ph, toml).unwrap_err().to_string();
        assert!(e.contains("retina") && e.contains("found no retina"), "{e}");
    }
}

/// The spec of [`detached_iris_slice`]; its image is `eye.png`.
pub const DETACHED_IRIS_SPEC: &str = r#"image = "eye.png"
px_per_mm = 10.0
[[structure]]
name = "globe_outer"
evolve = "shrink"
channel = "gray"
init = { circle = [200.0, 200.0, 156.0] }
[[structure]]
name = "globe_inner"
evolve = "grow"
channel = "gray"
contains = ["lens", "iris"]
init = { circle = [200.0, 200.0, 128.0] }
[[structure]]
name = "lens"
evolve = "grow"
channel = "gray"
init = { circle = [200.0, 95.0, 10.0] }
[[structure]]
name = "iris"
evolve = "grow"
channel = "gray"
init = [{ circle = [260.0, 290.0, 3.0] }, { circle = [140.0, 290.0, 3.0] }]
"#;

/// A drawn eye that segments as drawn but whose model cannot be assembled, for the tests of
/// model errors: a 400 × 400 grey slice (the wall 135–150 px from the centre, a lens, and an
/// iris of two squares floating in the vitreous 3 mm from the wall, with no ciliary body to
/// join), row-major, one byte per pixel. With [`DETACHED_IRIS_SPEC`] the model fails with the
/// iris a hole in the vitreous, at pixels (140, 290) and (260, 290).
pub fn detached_iris_slice() -> (u32, u32, Vec<u8>) {
    let (w, h) = (400u32, 400u32);
    let mut grey = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let (x, y) = (x as f64, y as f64);
            let r = ((x - 200.0).powi(2) + (y - 200.0).powi(2)).sqrt();
            let lens = ((x - 200.0) / 45.0).powi(2) + ((y - 95.0) / 18.0).powi(2) < 1.0;
            let iris = (x - 260.0).abs() < 6.0 && (y - 290.0).abs() < 6.0
                || (x - 140.0).abs() < 6.0 && (y - 290.0).abs() < 6.0;
            grey.push(if r > 150.0 {
                250
            } else if r > 135.0 {
                90
            } else if lens || iris {
                40
            } else {
                200
            });
        }
    }
    (w, h, grey)
}
