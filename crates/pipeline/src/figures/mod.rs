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

use eyeforge_core::{Point2, Tissue, Vector2};
use eyeforge_geometry::{Axis, ModelFrame};
use eyeforge_model::{ChainKind, HalfChoice, Model, SchematicEye};
use serde::{Deserialize, Serialize};
use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform};

use crate::build::SurfaceFile;
use crate::output::structure_colour;
use crate::segment::Segmentation;

mod analysis;
mod cuts;
mod report;
#[cfg(test)]
mod tests;

pub use analysis::*;
pub(crate) use cuts::draw_wall_cuts;
pub use cuts::{CUT_CENTRE_COLOUR, CUT_END_FILL};
pub use report::*;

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
    use eyeforge_core::Tissue;
    match Tissue::from_name(name) {
        Some(Tissue::Cornea) => [110, 170, 225],
        Some(Tissue::Sclera) => [225, 215, 190],
        Some(Tissue::Iris) => [135, 80, 40],
        Some(Tissue::CiliaryBody) => [200, 85, 70],
        Some(Tissue::Lens) => [240, 200, 60],
        Some(Tissue::Aqueous) => [185, 235, 245],
        Some(Tissue::Vitreous) => [210, 225, 250],
        None => [160, 160, 160],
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

/// The image as a figure's background with every structure's contours drawn on it, and where
/// tissue was cut off the outer wall ([`draw_wall_cuts`]): the pixmap, its scale from image
/// pixels and the line width.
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
    draw_wall_cuts(&mut pm, seg, k, lw);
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
    let eq = [Tissue::Cornea, Tissue::Sclera]
        .iter()
        .flat_map(|t| model.interface(t.name(), "outside"))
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
        let tissue = c.left.tissue().map_or(&c.right, |_| &c.left);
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
