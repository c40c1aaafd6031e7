//! `eyeforge init`'s outputs: the commented spec, `init.png` with the proposal (or, when no eye
//! is found, the tissue that was), each written whole or not at all.

use super::*;

/// `eyeforge init IMAGE --out SPEC`: proposes the initial regions of `image_path`, writes the
/// build spec `spec_out` (commented, with what was found) and `init.png` beside it. Neither
/// file is replaced unless `force`, and the image never is; both appear whole or not at all.
///
/// # Errors
/// [`crate::Error::Init`] naming the image when it cannot be read as an eye section;
/// [`crate::Error::Usage`] naming an output that exists; I/O errors naming the output.
pub fn write_init(
    image_path: &std::path::Path,
    spec_out: &std::path::Path,
    px_per_mm: Option<f64>,
    force: bool,
) -> crate::Result<AutoInit> {
    use crate::Error;
    if let Some(s) = px_per_mm {
        let (lo, hi) = eyeforge_core::PX_PER_MM_RANGE;
        if !(s.is_finite() && (lo..=hi).contains(&s)) {
            return Err(Error::Usage(format!(
                "--px-per-mm {s}: must be between {lo} and {hi}"
            )));
        }
    }
    let (image, load_notes) =
        eyeforge_imageio::load_noted(image_path, &eyeforge_imageio::LoadOptions::default())?;
    let dir = match spec_out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let fig_out = dir.join("init.png");
    let same = |a: &std::path::Path, b: &std::path::Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y);
    for out in [spec_out, fig_out.as_path()] {
        if same(out, image_path) {
            return Err(Error::Usage(format!(
                "{}: is the input image, which is never replaced",
                out.display()
            )));
        }
        if out.exists() && !force {
            return Err(Error::Usage(format!(
                "{}: exists; use --force to replace it",
                out.display()
            )));
        }
        if out.is_dir() {
            return Err(Error::Usage(format!("{}: is a directory", out.display())));
        }
    }
    let mut auto = match auto_init(&image, px_per_mm) {
        Ok(a) => a,
        Err(e) => {
            // Tissue was found but not read as an eye section: init.png shows what was found
            // (the spec is not written). Nothing is shown of a blank or tiny image.
            let shown = matches!(e, InitError::NoGlobe | InitError::NoLens)
                && write_figure_atomically(&fig_out, &image, &failure_figure(&image)).is_ok();
            return Err(Error::Init {
                at: image_path.display().to_string(),
                source: e,
                hint: if shown {
                    format!("; {} shows the tissue found", fig_out.display())
                } else {
                    String::new()
                },
            });
        }
    };
    auto.notes
        .extend(load_notes.into_iter().map(|n| format!("the image: {n}")));
    let image_ref = match (dir.canonicalize(), image_path.canonicalize()) {
        (Ok(d), Ok(i)) if i.parent() == Some(d.as_path()) => {
            std::path::PathBuf::from(i.file_name().unwrap_or_default())
        }
        (_, Ok(i)) => i,
        _ => image_path.to_path_buf(),
    };
    let spec = auto.spec(&image_ref.to_string_lossy());
    let mut text = format!(
        "# Build spec proposed by `eyeforge init` from {} alone.\n\
         # Check init.png: each structure's initial region (filled) and the first axis (dashed).\n\
         # Run: eyeforge build {} --out build\n",
        image_path.display(),
        spec_out.display()
    );
    for n in &auto.notes {
        text += &format!("# {n}\n");
    }
    for s in &auto.structures {
        text += &format!(
            "# {}: channel {} (contrast {:.1} × the background noise)\n",
            s.name, s.channel, s.contrast
        );
    }
    text += &spec.to_toml_string();
    let fig = init_figure(&image.to_rgb8(), image.width, image.height, &auto);
    if !dir.is_dir() {
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(spec_out, e))?;
    }
    // The spec is staged first and renamed last, so that it never stands without its figure.
    let spec_tmp = staging_path(spec_out);
    let written = (|| -> crate::Result<()> {
        std::fs::write(&spec_tmp, text.as_bytes()).map_err(|e| Error::io(spec_out, e))?;
        write_figure_atomically(&fig_out, &image, &fig)?;
        std::fs::rename(&spec_tmp, spec_out).map_err(|e| Error::io(spec_out, e))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&spec_tmp);
    }
    written.map(|()| auto)
}

/// `final_path` with `.tmp-<pid>` appended: where it is written before the rename.
pub(super) fn staging_path(final_path: &std::path::Path) -> std::path::PathBuf {
    let mut name = final_path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    final_path.with_file_name(name)
}

/// Writes `fig` (RGB8 of `image`'s size) to `fig_out` through a temporary file beside it,
/// creating its directory.
pub(super) fn write_figure_atomically(
    fig_out: &std::path::Path,
    image: &Image,
    fig: &[u8],
) -> crate::Result<()> {
    use crate::Error;
    let dir = match fig_out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !dir.is_dir() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(fig_out, e))?;
    }
    let tmp = staging_path(fig_out);
    let written = (|| -> crate::Result<()> {
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(fig_out, e))?;
        eyeforge_imageio::write_png_rgb8(
            std::io::BufWriter::new(f),
            image.width,
            image.height,
            fig,
        )
        .map_err(|e| Error::io(fig_out, std::io::Error::other(e.to_string())))?;
        std::fs::rename(&tmp, fig_out).map_err(|e| Error::io(fig_out, e))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `init.png` when the image cannot be read as an eye section: what differs from the
/// background colour (by more than Otsu's split of that difference, as the first pass of
/// [`auto_init`] finds tissue) tinted magenta, the rest dimmed, so that a user sees whether
/// the wall is broken, the globe cut, or the lens missing. RGB8.
pub fn failure_figure(image: &Image) -> Vec<u8> {
    let rgb = image.to_rgb8();
    let bg = image.background_colour();
    let d: Vec<f32> = rgb
        .chunks_exact(3)
        .map(|p| {
            (0..3)
                .map(|k| (f32::from(p[k]) - bg[k]).powi(2))
                .sum::<f32>()
                .sqrt()
                .min(255.0)
        })
        .collect();
    let hi = d.iter().copied().fold(0.0f32, f32::max);
    let t = otsu(&d, 0.0, hi);
    let mut out = Vec::with_capacity(rgb.len());
    for (p, &v) in rgb.chunks_exact(3).zip(&d) {
        if v > t {
            out.extend_from_slice(&[
                ((u16::from(p[0]) + 255) / 2) as u8,
                (u16::from(p[1]) / 2) as u8,
                ((u16::from(p[2]) + 255) / 2) as u8,
            ]);
        } else {
            out.extend(p.iter().map(|&c| c / 3));
        }
    }
    out
}

/// `init.png`: the proposed regions (each structure's colour, as in the overlays) and the
/// first axis (white, the lens's centre marked) over the image. RGB8.
pub fn init_figure(rgb: &[u8], width: u32, height: u32, init: &AutoInit) -> Vec<u8> {
    let Some(mut pm) = tiny_skia::Pixmap::new(width, height) else {
        return rgb.to_vec();
    };
    for (px, src) in pm.data_mut().chunks_exact_mut(4).zip(rgb.chunks_exact(3)) {
        px.copy_from_slice(&[src[0], src[1], src[2], 255]);
    }
    let stroke = tiny_skia::Stroke {
        width: (width.max(height) as f32 / 400.0).clamp(1.0, 10.0),
        ..Default::default()
    };
    let id = tiny_skia::Transform::identity();
    for (i, s) in init.structures.iter().enumerate() {
        let [r, g, b] = crate::output::structure_colour(&s.name, i);
        let mut paint = tiny_skia::Paint {
            anti_alias: true,
            ..Default::default()
        };
        for poly in &s.polygons {
            if let Some(path) = crate::output::closed_path(poly.iter().map(|p| (p[0], p[1]))) {
                paint.set_color_rgba8(r, g, b, 70);
                pm.fill_path(&path, &paint, tiny_skia::FillRule::EvenOdd, id, None);
                paint.set_color_rgba8(r, g, b, 255);
                pm.stroke_path(&path, &paint, &stroke, id, None);
            }
        }
    }
    let [px, py] = init.axis_point;
    let [dx, dy] = init.axis_direction;
    let half = init.globe_diameter_px * 0.6;
    let mut pb = tiny_skia::PathBuilder::new();
    pb.move_to((px - dx * half * 0.5) as f32, (py - dy * half * 0.5) as f32);
    pb.line_to((px + dx * half * 1.5) as f32, (py + dy * half * 1.5) as f32);
    let mut paint = tiny_skia::Paint {
        anti_alias: true,
        ..Default::default()
    };
    paint.set_color_rgba8(255, 255, 255, 255);
    if let Some(path) = pb.finish() {
        let dash = tiny_skia::Stroke {
            dash: tiny_skia::StrokeDash::new(vec![12.0, 8.0], 0.0),
            ..stroke.clone()
        };
        pm.stroke_path(&path, &paint, &dash, id, None);
    }
    if let Some(c) = tiny_skia::PathBuilder::from_circle(px as f32, py as f32, stroke.width * 3.0) {
        pm.fill_path(&c, &paint, tiny_skia::FillRule::Winding, id, None);
    }
    pm.data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}
