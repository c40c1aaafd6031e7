//! Figures and the HTML report of a build, drawn with tiny-skia (after Dai et al. 2010):
//!
//! * [`axis_figure`] — the symmetry axis on the image (Fig. 6);
//! * [`features_figure`] — feature points and spline profiles on the image (Fig. 7);
//! * [`section_figure`] — a sectional view of the revolved model, tissues in colour (Fig. 8f);
//! * [`report_html`] — one self-contained page (figures embedded as base64 PNG) with the
//!   frame, the measurements beside the schematic-eye norms ([`Model::norms_comparison`]),
//!   tissue areas and volumes, surfaces and warnings.
//!
//! Figures on the image are scaled by an integer factor so that their longer side lies
//! between [`MIN_FIGURE_SIDE`] and [`MAX_FIGURE_SIDE`] pixels where possible.

use eyeforge_core::{Point2, Vector2};
use eyeforge_geometry::{Axis, ModelFrame};
use eyeforge_model::{ChainKind, HalfChoice, Model, SchematicEye};
use serde::{Deserialize, Serialize};
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform};

use crate::build::SurfaceFile;
use crate::output::structure_colour;
use crate::segment::Segmentation;

/// Longest side of a figure drawn on the image, pixels (larger images are shrunk).
pub const MAX_FIGURE_SIDE: u32 = 1600;

/// Smaller images are enlarged by pixel replication until their longer side reaches this.
pub const MIN_FIGURE_SIDE: u32 = 1000;

/// An RGB8 image to draw on.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a> {
    /// Interleaved RGB, `3 × width × height` bytes.
    pub rgb: &'a [u8],
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// A rendered figure (RGB8).
#[derive(Clone, Debug)]
pub struct Figure {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Interleaved RGB.
    pub rgb: Vec<u8>,
}

impl Figure {
    /// PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>, eyeforge_imageio::ImageError> {
        let mut v = Vec::new();
        eyeforge_imageio::write_png_rgb8(&mut v, self.width, self.height, &self.rgb)?;
        Ok(v)
    }

    fn from_pixmap(pm: &Pixmap) -> Self {
        Self {
            width: pm.width(),
            height: pm.height(),
            rgb: pm
                .data()
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect(),
        }
    }
}

/// Fill colour of a tissue in [`section_figure`] and the report.
pub fn tissue_colour(name: &str) -> [u8; 3] {
    match name {
        "cornea" => [110, 170, 225],
        "sclera" => [225, 215, 190],
        "iris" => [135, 80, 40],
        "ciliary_body" => [200, 85, 70],
        "lens" => [240, 200, 60],
        "aqueous" => [185, 235, 245],
        "vitreous" => [210, 225, 250],
        _ => [160, 160, 160],
    }
}

/// The image as a pixmap scaled by an integer factor so that its longer side is at most
/// [`MAX_FIGURE_SIDE`] (box filter when shrinking) and, for small images, at least
/// [`MIN_FIGURE_SIDE`] (pixel replication when enlarging), with the scale (figure pixels per
/// image pixel).
fn background(img: &ImageView<'_>) -> Option<(Pixmap, f32)> {
    let (w, h) = (img.width as usize, img.height as usize);
    if img.rgb.len() != 3 * w * h || w == 0 || h == 0 {
        return None;
    }
    let side = img.width.max(img.height);
    if side < MIN_FIGURE_SIDE {
        let u = MIN_FIGURE_SIDE.div_ceil(side) as usize;
        let (fw, fh) = (w * u, h * u);
        let mut pm = Pixmap::new(fw as u32, fh as u32)?;
        let data = pm.data_mut();
        for fy in 0..fh {
            for fx in 0..fw {
                let i = 3 * ((fy / u) * w + fx / u);
                let o = 4 * (fy * fw + fx);
                data[o..o + 3].copy_from_slice(&img.rgb[i..i + 3]);
                data[o + 3] = 255;
            }
        }
        return Some((pm, u as f32));
    }
    let k = side.div_ceil(MAX_FIGURE_SIDE).max(1) as usize;
    let (fw, fh) = (w.div_ceil(k), h.div_ceil(k));
    let mut pm = Pixmap::new(fw as u32, fh as u32)?;
    let data = pm.data_mut();
    for fy in 0..fh {
        for fx in 0..fw {
            let mut sum = [0u32; 3];
            let mut n = 0u32;
            for y in fy * k..((fy + 1) * k).min(h) {
                for x in fx * k..((fx + 1) * k).min(w) {
                    let i = 3 * (y * w + x);
                    for (acc, &v) in sum.iter_mut().zip(&img.rgb[i..i + 3]) {
                        *acc += u32::from(v);
                    }
                    n += 1;
                }
            }
            let o = 4 * (fy * fw + fx);
            for (d, acc) in data[o..o + 3].iter_mut().zip(sum) {
                *d = ((acc + n / 2) / n.max(1)) as u8;
            }
            data[o + 3] = 255;
        }
    }
    Some((pm, 1.0 / k as f32))
}

fn paint(c: [u8; 3], alpha: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(c[0], c[1], c[2], alpha);
    p.anti_alias = true;
    p
}

fn polyline(pts: &[(f32, f32)], closed: bool) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (i, &(x, y)) in pts.iter().enumerate() {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        if i == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    if closed {
        pb.close();
    }
    pb.finish()
}

fn stroke(pm: &mut Pixmap, pts: &[(f32, f32)], closed: bool, c: [u8; 3], width: f32) {
    if let Some(path) = polyline(pts, closed) {
        let s = Stroke {
            width,
            ..Default::default()
        };
        pm.stroke_path(&path, &paint(c, 255), &s, Transform::identity(), None);
    }
}

fn dashed(pm: &mut Pixmap, a: (f32, f32), b: (f32, f32), c: [u8; 3], width: f32) {
    if let Some(path) = polyline(&[a, b], false) {
        let s = Stroke {
            width,
            dash: StrokeDash::new(vec![4.0 * width, 3.0 * width], 0.0),
            ..Default::default()
        };
        pm.stroke_path(&path, &paint(c, 255), &s, Transform::identity(), None);
    }
}

fn dot(pm: &mut Pixmap, (x, y): (f32, f32), r: f32, fill: [u8; 3], ring: [u8; 3]) {
    if let Some(path) = PathBuilder::from_circle(x, y, r) {
        pm.fill_path(
            &path,
            &paint(fill, 255),
            FillRule::Winding,
            Transform::identity(),
            None,
        );
        let s = Stroke {
            width: (r / 3.0).max(1.0),
            ..Default::default()
        };
        pm.stroke_path(&path, &paint(ring, 255), &s, Transform::identity(), None);
    }
}

/// The model frame of an image model (None for schematic eyes or a degenerate axis).
fn image_frame(model: &Model) -> Option<ModelFrame> {
    let ax = model.frame.axis.as_ref()?;
    let ppm = model.frame.px_per_mm?;
    let p = Point2::new(ax.point[0], ax.point[1]);
    let axis = Axis::new(p, Vector2::new(ax.direction[0], ax.direction[1])).ok()?;
    ModelFrame::new(&axis, p, ppm).ok()
}

/// The image as a figure's background with every structure's contours drawn on it: the
/// pixmap, its scale from image pixels and the line width.
fn contours_on(img: &ImageView<'_>, seg: &Segmentation) -> Option<(Pixmap, f32, f32)> {
    let (mut pm, k) = background(img)?;
    let to = |p: Point2| ((p.x as f32 + 0.5) * k, (p.y as f32 + 0.5) * k);
    let lw = (pm.width().max(pm.height()) as f32 / 600.0).clamp(1.0, 4.0);
    for (i, s) in seg.structures.iter().enumerate() {
        let c = structure_colour(&s.name, i);
        for ct in &s.contours {
            let pts: Vec<_> = ct.points.iter().map(|&p| to(p)).collect();
            stroke(&mut pm, &pts, true, c, lw);
        }
    }
    Some((pm, k, lw))
}

/// The symmetry axis on the image (Dai et al. 2010, Fig. 6): the segmented contours, the
/// axis across the image (dashed white), the anterior corneal apex (green), the posterior
/// pole (red) and the equatorial diameter of the outer surface (orange). None for models
/// without an image axis or an image that does not match its size.
pub fn axis_figure(img: &ImageView<'_>, seg: &Segmentation, model: &Model) -> Option<Figure> {
    let frame = image_frame(model)?;
    let (mut pm, k, lw) = contours_on(img, seg)?;
    let to = |p: Point2| ((p.x as f32 + 0.5) * k, (p.y as f32 + 0.5) * k);
    // The axis across the whole image.
    let a = frame.axis;
    let (w, h) = (img.width as f64, img.height as f64);
    let ts: Vec<f64> = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .iter()
        .map(|&(x, y)| a.to_axial(Point2::new(x, y)).0)
        .collect();
    let t0 = ts.iter().copied().fold(f64::INFINITY, f64::min);
    let t1 = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    dashed(
        &mut pm,
        to(a.from_axial(t0, 0.0)),
        to(a.from_axial(t1, 0.0)),
        [255, 255, 255],
        lw * 1.5,
    );
    // The equatorial diameter (largest r of the outer surface).
    let eq = ["cornea", "sclera"]
        .iter()
        .flat_map(|t| model.interface(t, "outside"))
        .max_by(|p, q| p.x.total_cmp(&q.x));
    if let Some(e) = eq {
        let pts = [to(frame.to_image(-e.x, e.y)), to(frame.to_image(e.x, e.y))];
        stroke(&mut pm, &pts, false, [255, 140, 0], lw);
    }
    let r = 3.0 * lw;
    dot(&mut pm, to(a.point), r, [0, 220, 0], [0, 0, 0]);
    if let Some(p) = model.frame.posterior_pole_px {
        dot(
            &mut pm,
            to(Point2::new(p[0], p[1])),
            r,
            [230, 0, 0],
            [0, 0, 0],
        );
    }
    Some(Figure::from_pixmap(&pm))
}

/// Where the model could not be assembled (`model_error.png`, issue 19 §5): the segmented
/// contours on the image and a red ring around each place of the error (`at_px`, both sides
/// of the axis). None for an image that cannot be drawn on.
pub fn model_error_figure(
    img: &ImageView<'_>,
    seg: &Segmentation,
    at_px: &[Point2],
) -> Option<Figure> {
    let (mut pm, k, lw) = contours_on(img, seg)?;
    let to = |p: Point2| ((p.x as f32 + 0.5) * k, (p.y as f32 + 0.5) * k);
    let radius = 0.04 * pm.width().max(pm.height()) as f32;
    for &p in at_px {
        let (x, y) = to(p);
        if let Some(circle) = PathBuilder::from_circle(x, y, radius) {
            let mut paint = Paint::default();
            paint.set_color_rgba8(230, 0, 0, 255);
            paint.anti_alias = true;
            let ring = Stroke {
                width: 2.0 * lw,
                ..Default::default()
            };
            pm.stroke_path(&circle, &paint, &ring, Transform::identity(), None);
        }
    }
    Some(Figure::from_pixmap(&pm))
}

/// Feature points and spline profiles on the image (Dai et al. 2010, Fig. 7): every boundary
/// chain's samples mapped back through the model frame, on the half the profiles come from
/// (both halves for `mean`), its feature points as red dots. None for models without an
/// image axis.
pub fn features_figure(img: &ImageView<'_>, model: &Model) -> Option<Figure> {
    let frame = image_frame(model)?;
    let (mut pm, k) = background(img)?;
    let to = |p: Point2| ((p.x as f32 + 0.5) * k, (p.y as f32 + 0.5) * k);
    let lw = (pm.width().max(pm.height()) as f32 / 700.0).clamp(1.0, 3.0);
    let sides: &[f64] = match model.frame.half {
        HalfChoice::Upper => &[1.0],
        HalfChoice::Lower => &[-1.0],
        HalfChoice::Mean => &[1.0, -1.0],
    };
    let ends: Vec<f64> = model
        .tissues
        .iter()
        .flat_map(|t| t.region.iter().map(|p| p.y))
        .collect();
    let z0 = ends.iter().copied().fold(0.0, f64::min) - 1.0;
    let z1 = ends.iter().copied().fold(0.0, f64::max) + 1.0;
    dashed(
        &mut pm,
        to(frame.to_image(0.0, z0)),
        to(frame.to_image(0.0, z1)),
        [255, 255, 255],
        lw,
    );
    for c in &model.chains {
        if c.kind == ChainKind::Axis {
            continue;
        }
        let tissue = if c.left == "outside" || c.left == "axis" {
            &c.right
        } else {
            &c.left
        };
        let col = tissue_colour(tissue);
        let bright = [
            col[0].saturating_add(20),
            col[1].saturating_add(20),
            col[2].saturating_add(20),
        ];
        for &s in sides {
            let pts: Vec<_> = c
                .samples
                .iter()
                .map(|p| to(frame.to_image(s * p.x, p.y)))
                .collect();
            stroke(&mut pm, &pts, false, [0, 0, 0], lw * 2.2);
            stroke(&mut pm, &pts, false, bright, lw);
        }
    }
    let r = 1.8 * lw;
    for c in &model.chains {
        if c.kind == ChainKind::Axis {
            continue;
        }
        for &s in sides {
            for p in &c.features {
                dot(
                    &mut pm,
                    to(frame.to_image(s * p.x, p.y)),
                    r,
                    [230, 20, 20],
                    [255, 255, 255],
                );
            }
        }
    }
    Some(Figure::from_pixmap(&pm))
}

/// A sectional view of the revolved model (Dai et al. 2010, Fig. 8f): every tissue's `(r, z)`
/// region and its mirror image filled in [`tissue_colour`], boundaries dark, the axis dashed,
/// anterior to the left, with a 5 mm scale bar (1 mm ticks) under the section.
pub fn section_figure(model: &Model) -> Figure {
    let pts = model.tissues.iter().flat_map(|t| t.region.iter());
    let (mut rmax, mut zmin, mut zmax) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts {
        rmax = rmax.max(p.x);
        zmin = zmin.min(p.y);
        zmax = zmax.max(p.y);
    }
    if !(zmax > zmin && rmax > 0.0) {
        (rmax, zmin, zmax) = (1.0, 0.0, 1.0);
    }
    let k = (1400.0 / (zmax - zmin)).min(1000.0 / (2.0 * rmax));
    let m = 40.0;
    let w = ((zmax - zmin) * k + 2.0 * m).ceil() as u32;
    let h = (2.0 * rmax * k + 2.0 * m + 40.0).ceil() as u32;
    let Some(mut pm) = Pixmap::new(w, h) else {
        return Figure {
            width: 1,
            height: 1,
            rgb: vec![255; 3],
        };
    };
    pm.fill(tiny_skia::Color::WHITE);
    let to = |s: f64, z: f64| ((m + (z - zmin) * k) as f32, (m + (rmax - s) * k) as f32);
    for t in &model.tissues {
        for side in [1.0, -1.0] {
            let poly: Vec<_> = t.region.iter().map(|p| to(side * p.x, p.y)).collect();
            if let Some(path) = polyline(&poly, true) {
                pm.fill_path(
                    &path,
                    &paint(tissue_colour(&t.name), 255),
                    FillRule::EvenOdd,
                    Transform::identity(),
                    None,
                );
                let s = Stroke {
                    width: 1.0,
                    ..Default::default()
                };
                pm.stroke_path(
                    &path,
                    &paint([50, 50, 50], 255),
                    &s,
                    Transform::identity(),
                    None,
                );
            }
        }
    }
    dashed(
        &mut pm,
        to(0.0, zmin - 0.5),
        to(0.0, zmax + 0.5),
        [90, 90, 90],
        1.0,
    );
    // Scale bar: 5 mm, ticks every millimetre.
    let y = (m + 2.0 * rmax * k + 20.0) as f32;
    let x0 = m as f32;
    let mm = k as f32;
    stroke(
        &mut pm,
        &[(x0, y), (x0 + 5.0 * mm, y)],
        false,
        [0, 0, 0],
        3.0,
    );
    for i in 0..=5 {
        let x = x0 + i as f32 * mm;
        stroke(
            &mut pm,
            &[(x, y - 6.0), (x, y + 6.0)],
            false,
            [0, 0, 0],
            1.5,
        );
    }
    Figure::from_pixmap(&pm)
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= c.len() {
                out.push(A[((n >> (18 - 6 * i)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A known true value of a measurement (phantoms), shown in the report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthRow {
    /// Measurement name (as in [`eyeforge_model::Measurements::entries`]).
    pub quantity: String,
    /// True value, mm.
    pub value: f64,
}

/// A figure embedded in the report.
#[derive(Clone, Debug)]
pub struct Embedded {
    /// File name next to the report.
    pub file: String,
    /// Caption.
    pub caption: String,
    /// PNG bytes.
    pub png: Vec<u8>,
}

/// What [`report_html`] shows.
pub struct Report<'a> {
    /// Title.
    pub title: &'a str,
    /// The model.
    pub model: &'a Model,
    /// Surface files written.
    pub surfaces: &'a [SurfaceFile],
    /// Figures.
    pub figures: &'a [Embedded],
    /// The segmentation, for image models.
    pub segmentation: Option<&'a Segmentation>,
    /// True values (phantoms).
    pub truth: Option<&'a [TruthRow]>,
}

/// Short definitions of the measurements (from which surface to which), after
/// [`eyeforge_model::Measurements`].
pub fn measurement_definition(q: &str) -> &'static str {
    match q {
        "axial_length" => {
            "anterior corneal apex to the posterior outer scleral surface, on the axis"
        }
        "equatorial_diameter" => {
            "twice the largest distance of the outer globe surface from the axis (robust ellipse fit)"
        }
        "equatorial_circumference" => "π × equatorial diameter (Dai et al. Eq. 15)",
        "central_corneal_thickness" => {
            "anterior to posterior corneal surface on the axis (robust fits over r ≤ 1.5 mm)"
        }
        "anterior_chamber_depth" => {
            "posterior corneal surface to the anterior lens surface, on the axis"
        }
        "lens_thickness" => "anterior to posterior lens surface, on the axis",
        "lens_diameter" => "twice the largest distance of the lens from the axis",
        "vitreous_depth" => "posterior lens surface to the inner wall surface, on the axis",
        "pupil_diameter" => "twice the smallest distance of the iris from the axis",
        "cornea_anterior_radius" => "best-fit sphere (centre on the axis) over r ≤ 1.5 mm",
        "cornea_posterior_radius" => "the same fit on the cornea/aqueous boundary",
        "lens_anterior_radius" => {
            "the same fit on the lens/aqueous boundary, over r ≤ min(1.5, pupil radius − 0.25) mm"
        }
        "lens_posterior_radius" => "apex radius of the lens/vitreous boundary, same fit (negative)",
        "sclera_thickness_equator" => {
            "wall (sclera + lining) at the equator: radial gap between robust ellipse fits of both surfaces"
        }
        "sclera_thickness_posterior" => {
            "wall (sclera + lining) at the posterior pole: both surfaces' axis crossings, robust fits over r ≤ 3 mm"
        }
        _ => "",
    }
}

fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "—".into(),
    }
}

/// The report: one self-contained HTML page (figures as base64 `data:` URLs).
pub fn report_html(r: &Report<'_>) -> String {
    let m = r.model;
    let mut h = String::new();
    h += "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">";
    h += &format!("<title>{}</title>", esc(r.title));
    h += "<style>body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}\
th{background:#f2f2f2}td.l,th.l{text-align:left}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}\
.sw{display:inline-block;width:1em;height:1em;vertical-align:middle;border:1px solid #555;margin-right:0.3em}\
.out{color:#b00}</style></head><body>\n";
    h += &format!("<h1>{}</h1>\n", esc(r.title));
    h += &format!(
        "<p>eyeforge model report (Dai et al., Int J Biomed Imaging 2010). Source: <b>{}</b>. Units: {}. Frame: {}.</p>\n",
        esc(&m.source),
        esc(&m.units),
        esc(&m.frame.convention)
    );
    // Frame.
    h += "<h2>Frame and scale</h2>\n<table>";
    let row =
        |k: &str, v: String| format!("<tr><th class=\"l\">{k}</th><td class=\"l\">{v}</td></tr>");
    if let Some(ax) = &m.frame.axis {
        h += &row(
            "symmetry axis",
            format!(
                "through ({:.2}, {:.2}) px, direction ({:.5}, {:.5}), angle {:.3}°; {}",
                ax.point[0],
                ax.point[1],
                ax.direction[0],
                ax.direction[1],
                ax.angle_deg,
                esc(&ax.method)
            ),
        );
    }
    if let Some(p) = m.frame.posterior_pole_px {
        h += &row("posterior pole", format!("({:.2}, {:.2}) px", p[0], p[1]));
    }
    if let Some(s) = &m.frame.scale {
        h += &row(
            "scale",
            format!(
                "{:.4} px/mm, method {:?}{}{}",
                s.px_per_mm,
                s.method,
                s.measured_px
                    .map(|v| format!(", measured {v:.1} px"))
                    .unwrap_or_default(),
                s.reference_mm
                    .map(|v| format!(" / {v:.3} mm"))
                    .unwrap_or_default()
            ),
        );
    }
    h += &row(
        "half profiles",
        format!("{:?}", m.frame.half).to_lowercase(),
    );
    if let Some(a) = m.asymmetry_mm {
        h += &row("mirror residual (asymmetry)", format!("{a:.4} mm"));
    }
    h += &row(
        "limbus (outer, inner)",
        format!(
            "({:.3}, {:.3}), ({:.3}, {:.3}) mm",
            m.limbus[0].x, m.limbus[0].y, m.limbus[1].x, m.limbus[1].y
        ),
    );
    h += "</table>\n";
    // Measurements.
    let eyes: Vec<&str> = SchematicEye::ALL.iter().map(|e| e.name()).collect();
    h += "<h2>Measurements (mm)</h2>\n<table><tr><th class=\"l\">quantity</th><th>model</th>";
    if r.truth.is_some() {
        h += "<th>truth</th><th>error</th>";
    }
    for e in &eyes {
        h += &format!("<th>{e}</th>");
    }
    h += "<th class=\"l\">other references</th><th>normal range</th><th class=\"l\">definition</th></tr>\n";
    for n in m.norms_comparison() {
        let cls = if n.within_range == Some(false) {
            " class=\"out\""
        } else {
            ""
        };
        h += &format!(
            "<tr><td class=\"l\">{}</td><td{cls}>{}</td>",
            esc(&n.quantity),
            num(n.value, 3)
        );
        if let Some(t) = r.truth {
            let tv = t.iter().find(|x| x.quantity == n.quantity).map(|x| x.value);
            let err = n.value.zip(tv).map(|(a, b)| a - b);
            h += &format!("<td>{}</td><td>{}</td>", num(tv, 3), num(err, 3));
        }
        for e in &eyes {
            let v = n.norms.iter().find(|x| x.0 == *e).map(|x| x.1);
            h += &format!("<td>{}</td>", num(v, 3));
        }
        let others: Vec<String> = n
            .norms
            .iter()
            .filter(|x| !eyes.contains(&x.0.as_str()))
            .map(|x| format!("{} {}", esc(&x.0), x.1))
            .collect();
        h += &format!(
            "<td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td></tr>\n",
            others.join("; "),
            n.range
                .map(|[a, b]| format!("{a}–{b}"))
                .unwrap_or_else(|| "—".into()),
            esc(measurement_definition(&n.quantity))
        );
    }
    h += "</table>\n<p>A value outside the normal anatomical range is shown in red. A dash: the tissues the measurement needs are missing.</p>\n";
    // Tissues.
    h += "<h2>Tissues</h2>\n<table><tr><th class=\"l\">tissue</th><th class=\"l\">source</th><th>area (mm²)</th><th>volume (mm³)</th><th>surface area (mm²)</th><th>triangles</th><th>mesh volume (mm³)</th><th class=\"l\">files</th></tr>\n";
    for t in &m.tissues {
        let c = tissue_colour(&t.name);
        let s = r.surfaces.iter().find(|s| s.tissue == t.name);
        h += &format!(
            "<tr><td class=\"l\"><span class=\"sw\" style=\"background:rgb({},{},{})\"></span>{}</td><td class=\"l\">{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>\n",
            c[0],
            c[1],
            c[2],
            esc(&t.name),
            esc(&t.source),
            t.area_mm2,
            t.volume_mm3,
            t.surface_area_mm2,
            s.map(|s| s.triangles.to_string()).unwrap_or_else(|| "—".into()),
            num(s.map(|s| s.mesh_volume_mm3), 3),
            s.map(|s| {
                s.files
                    .iter()
                    .map(|f| format!("<a href=\"{0}\">{0}</a>", esc(f)))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
        );
    }
    h += "</table>\n<p>Volumes and surface areas by Pappus's theorems on the (r, z) regions; the mesh volume is that of the written surface.</p>\n";
    // Figures.
    h += "<h2>Figures</h2>\n";
    for f in r.figures {
        h += &format!(
            "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption><b>{0}</b>: {2}</figcaption></figure>\n",
            esc(&f.file),
            base64(&f.png),
            esc(&f.caption)
        );
    }
    // Segmentation.
    if let Some(seg) = r.segmentation {
        h += "<h2>Segmentation</h2>\n<p>Contours in <a href=\"segmentation/contours.json\">segmentation/contours.json</a>, overlay in <a href=\"segmentation/overlay.png\">segmentation/overlay.png</a>.</p>\n<table><tr><th class=\"l\">structure</th><th>area (px)</th><th>contours</th><th>iterations</th><th class=\"l\">stopped by</th><th>seconds</th></tr>\n";
        for s in &seg.structures {
            h += &format!(
                "<tr><td class=\"l\">{}</td><td>{:.0}</td><td>{}</td><td>{}</td><td class=\"l\">{:?}</td><td>{:.2}</td></tr>\n",
                esc(&s.name),
                s.area_px,
                s.contours.len(),
                s.iterations,
                s.stopped_by,
                s.seconds
            );
        }
        h += "</table>\n";
    }
    // Warnings.
    let mut warnings: Vec<&str> = m.warnings.iter().map(String::as_str).collect();
    if let Some(seg) = r.segmentation {
        warnings.extend(
            seg.structures
                .iter()
                .flat_map(|s| s.warnings.iter().map(String::as_str)),
        );
    }
    h += "<h2>Warnings</h2>\n";
    if warnings.is_empty() {
        h += "<p>None.</p>\n";
    } else {
        h += "<ul>\n";
        for w in warnings {
            h += &format!("<li>{}</li>\n", esc(w));
        }
        h += "</ul>\n";
    }
    h += "</body></html>\n";
    h
}

static FONT: std::sync::Once = std::sync::Once::new();

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` (no system fonts needed).
pub(crate) fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

pub(crate) fn plot_err(e: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::other(format!("plot: {e}"))
}

/// A perceptually ordered ramp (viridis's five stops, linearly between them), `t ∈ [0, 1]`.
pub fn ramp(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    } * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    std::array::from_fn(|c| (STOPS[i][c] + f * (STOPS[i + 1][c] - STOPS[i][c])).round() as u8)
}

/// The wall's half-section (z across, r up) coloured by displacement magnitude, with the
/// outline of the deformed wall magnified so that the largest displacement shows as 0.5 mm.
/// `wall` is the wall mesh, `used[k]` the full-mesh index of its node `k`, `u` the full-mesh
/// displacement.
pub fn displacement_figure(wall: &eyeforge_mesh::Mesh, used: &[u32], u: &[[f64; 2]]) -> Figure {
    let um: Vec<[f64; 2]> = used.iter().map(|&n| u[n as usize]).collect();
    let mag: Vec<f64> = um.iter().map(|v| v[0].hypot(v[1]) * 1e3).collect();
    let umax = mag.iter().copied().fold(0.0f64, f64::max);
    let k = if umax > 0.0 { 500.0 / umax } else { 0.0 };
    let caption = format!("displacement magnitude (µm); black: the outline deformed ×{k:.1}");
    section_map(wall, &mag, &caption, Some((&um, k)))
}

/// A half-section (z across, r up) of `mesh` coloured by a per-node `value` (viridis, its
/// range in the caption), with the outline of the section and, when `deformed` gives a
/// displacement per node and a magnification, the deformed outline in black.
pub fn section_map(
    mesh: &eyeforge_mesh::Mesh,
    value: &[f64],
    caption: &str,
    deformed: Option<(&[[f64; 2]], f64)>,
) -> Figure {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (1200u32, 760u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let finite = value.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let (mut zmin, mut zmax, mut rmax) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for p in &mesh.nodes {
        zmin = zmin.min(p[1]);
        zmax = zmax.max(p[1]);
        rmax = rmax.max(p[0]);
    }
    if !(zmax > zmin && rmax > 0.0) {
        (zmin, zmax, rmax) = (0.0, 1.0, 1.0);
    }
    let draw = |buf: &mut [u8]| -> std::result::Result<(), std::io::Error> {
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let caption = format!("{caption}: {lo:.3} (purple) to {hi:.3} (yellow)");
        let mut c = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d((zmin - 1.0)..(zmax + 1.0), 0.0..(rmax + 1.5))
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("z (mm, anterior to posterior)")
            .y_desc("r (mm)")
            .disable_mesh()
            .draw()
            .map_err(plot_err)?;
        let mut edges: std::collections::HashMap<(u32, u32), usize> = Default::default();
        for blk in &mesh.blocks {
            let kind = blk.kind();
            for e in 0..blk.len() {
                let el = blk.element(e);
                let v = el[..3].iter().map(|&n| value[n as usize]).sum::<f64>() / 3.0;
                let col = ramp((v - lo) / span);
                let pts: Vec<(f64, f64)> = el[..3]
                    .iter()
                    .map(|&n| (mesh.nodes[n as usize][1], mesh.nodes[n as usize][0]))
                    .collect();
                c.draw_series(std::iter::once(Polygon::new(
                    pts,
                    RGBColor(col[0], col[1], col[2]).filled(),
                )))
                .map_err(plot_err)?;
                for side in 0..3 {
                    let f = kind.face(side);
                    let chain: Vec<u32> = if f.len() == 3 {
                        vec![el[f[0]], el[f[2]], el[f[1]]]
                    } else {
                        vec![el[f[0]], el[f[1]]]
                    };
                    for p in chain.windows(2) {
                        *edges.entry((p[0].min(p[1]), p[0].max(p[1]))).or_default() += 1;
                    }
                }
            }
        }
        let at = |n: u32, s: f64| {
            let p = mesh.nodes[n as usize];
            let d = deformed.map_or([0.0, 0.0], |(u, _)| u[n as usize]);
            (p[1] + s * d[1], p[0] + s * d[0])
        };
        for (&(a, b), &count) in &edges {
            if count != 1 {
                continue;
            }
            c.draw_series(std::iter::once(PathElement::new(
                vec![at(a, 0.0), at(b, 0.0)],
                RGBColor(120, 120, 120).stroke_width(1),
            )))
            .map_err(plot_err)?;
            if let Some((_, k)) = deformed {
                c.draw_series(std::iter::once(PathElement::new(
                    vec![at(a, k), at(b, k)],
                    BLACK.stroke_width(2),
                )))
                .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
        Ok(())
    };
    if draw(&mut buf).is_err() {
        buf.fill(255);
    }
    Figure {
        width: w,
        height: h,
        rgb: buf,
    }
}

/// The anterior cornea's forward displacement (µm) against radius, one line per pressure, as
/// PNG bytes.
///
/// # Errors
/// Drawing or encoding failures.
pub fn profile_plot(profile: &crate::analyze::Profile, w: u32, h: u32) -> std::io::Result<Vec<u8>> {
    use plotters::prelude::*;
    register_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let pts = profile.curves.iter().flat_map(|(_, c)| c.iter());
        let (mut rmax, mut lo, mut hi) = (0.0f64, 0.0f64, 0.0f64);
        for &(r, d) in pts {
            rmax = rmax.max(r);
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let pad = 0.05 * (hi - lo).max(1e-9);
        let mut c = ChartBuilder::on(&root)
            .caption("anterior cornea: forward displacement", ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..rmax.max(1e-6), (lo - pad)..(hi + pad))
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("r (mm)")
            .y_desc("forward displacement (µm)")
            .draw()
            .map_err(plot_err)?;
        let n = profile.curves.len().max(2) as f64 - 1.0;
        for (i, (p, curve)) in profile.curves.iter().enumerate() {
            let col = ramp(0.15 + 0.7 * i as f64 / n);
            let col = RGBColor(col[0], col[1], col[2]);
            c.draw_series(LineSeries::new(curve.iter().copied(), col.stroke_width(2)))
                .map_err(plot_err)?
                .label(format!("{p} mmHg"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    let mut v = Vec::new();
    eyeforge_imageio::write_png_rgb8(&mut v, w, h, &buf)
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_error_figure_rings_the_place() {
        let (w, h) = (200u32, 150u32);
        let rgb = vec![128u8; (3 * w * h) as usize];
        let img = ImageView {
            rgb: &rgb,
            width: w,
            height: h,
        };
        let seg = Segmentation {
            image: "slice.png".into(),
            width: w,
            height: h,
            px_per_mm: None,
            coordinates: String::new(),
            structures: Vec::new(),
        };
        let at = Point2::new(60.0, 70.0);
        let fig = model_error_figure(&img, &seg, &[at]).unwrap();
        let k = fig.width as f64 / w as f64;
        assert!(fig.width >= MIN_FIGURE_SIDE, "{}", fig.width);
        let px = |x: f64, y: f64| {
            let i = 3 * (y as usize * fig.width as usize + x as usize);
            [fig.rgb[i], fig.rgb[i + 1], fig.rgb[i + 2]]
        };
        let (cx, cy) = ((at.x + 0.5) * k, (at.y + 0.5) * k);
        let radius = 0.04 * fig.width.max(fig.height) as f64;
        let ring = px(cx + radius, cy);
        assert!(ring[0] > 200 && ring[1] < 80, "{ring:?}");
        assert_eq!(
            px(cx, cy),
            [128, 128, 128],
            "the place itself is left visible"
        );
    }

    #[test]
    fn base64_matches_rfc4648() {
        for (a, b) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(a.as_bytes()), b);
        }
    }

    #[test]
    fn section_of_a_schematic_eye_has_every_tissue_colour() {
        let m = eyeforge_model::schematic(SchematicEye::Navarro, None).unwrap();
        let f = section_figure(&m);
        assert!(f.width > 1000 && f.height > 500);
        for t in &m.tissues {
            let c = tissue_colour(&t.name);
            assert!(
                f.rgb.chunks_exact(3).any(|p| p == c),
                "{} not drawn",
                t.name
            );
        }
        let html = report_html(&Report {
            title: "navarro <test>",
            model: &m,
            surfaces: &[],
            figures: &[],
            segmentation: None,
            truth: None,
        });
        assert!(html.contains("navarro &lt;test&gt;"));
        assert!(html.contains("anterior_chamber_depth"));
        assert!(html.contains("3.050"));
    }
}
