//! The outer wall's cuts on the image (the any-slice issue §4): where tissue attached to the
//! globe was cut off, each cut's two ends (where the outline leaves and rejoins the wall, the
//! paper's correction points placed automatically) and its centre, with a legend, so that a
//! cut is seen where it was made and not only read in a warning.

use super::*;

/// Fill of the markers at a cut's two ends (black ring): white stands out on stained tissue
/// and on every structure's colour.
pub const CUT_END_FILL: [u8; 3] = [255, 255, 255];

/// Colour of the cross at a cut's centre (black outline).
pub const CUT_CENTRE_COLOUR: [u8; 3] = [230, 0, 0];

/// Draws every structure's wall cuts on `pm`, whose pixels are `k` image pixels (pixel centre
/// `(i, j)` at `((i + 0.5) k, (j + 0.5) k)`), with markers sized from the line width `lw`, and
/// a legend in the top-left corner when there is any. Returns the number of cuts drawn.
pub(crate) fn draw_wall_cuts(pm: &mut Pixmap, seg: &Segmentation, k: f32, lw: f32) -> usize {
    let to = |p: Point2| ((p.x as f32 + 0.5) * k, (p.y as f32 + 0.5) * k);
    let r = (3.0 * lw).max(4.0);
    let mut n = 0;
    for cut in seg.structures.iter().flat_map(|s| &s.wall_cuts) {
        cross(pm, to(cut.centre), 1.4 * r, lw);
        for &e in &cut.ends {
            dot(pm, to(e), r, CUT_END_FILL, [0, 0, 0]);
        }
        n += 1;
    }
    if n > 0 {
        legend(pm, n, r, lw);
    }
    n
}

/// A red × of half-size `h` at `c`, outlined in black so that it shows on red tissue too.
fn cross(pm: &mut Pixmap, (x, y): (f32, f32), h: f32, lw: f32) {
    for (width, colour) in [
        (3.0 * lw.max(1.0), [0, 0, 0]),
        (1.5 * lw.max(1.0), CUT_CENTRE_COLOUR),
    ] {
        stroke(pm, &[(x - h, y - h), (x + h, y + h)], false, colour, width);
        stroke(pm, &[(x - h, y + h), (x + h, y - h)], false, colour, width);
    }
}

/// The legend of the cut markers, top left: a white box with the end marker and the centre's
/// cross, each with its meaning. Drawn with plotters' embedded font into a buffer of its own,
/// then copied in; nothing is drawn if the text cannot be laid out.
fn legend(pm: &mut Pixmap, n: usize, r: f32, lw: f32) {
    use plotters::prelude::*;
    register_font();
    let side = pm.width().max(pm.height()) as f32;
    let size = (side / 55.0).clamp(12.0, 28.0);
    let lines = [
        format!(
            "where the outline leaves and rejoins the wall: attached tissue cut off ({n} cut{})",
            if n == 1 { "" } else { "s" }
        ),
        "centre of the tissue cut off".to_string(),
    ];
    let font = ("sans-serif", f64::from(size)).into_font();
    let Ok(sizes) = lines
        .iter()
        .map(|l| font.box_size(l))
        .collect::<std::result::Result<Vec<_>, _>>()
    else {
        return;
    };
    let pad = (0.6 * size) as u32;
    let mark = (3.0 * r).max(size) as u32;
    let line_h = (1.5 * size).max(3.0 * r) as u32;
    let w = (pad * 3 + mark + sizes.iter().map(|s| s.0).max().unwrap_or(0)).min(pm.width());
    let h = (pad * 2 + line_h * lines.len() as u32).min(pm.height());
    if w < 2 || h < 2 {
        return;
    }
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let drawn = (|| -> std::result::Result<(), std::io::Error> {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.draw(&Rectangle::new(
            [(0, 0), (w as i32 - 1, h as i32 - 1)],
            BLACK.stroke_width(1),
        ))
        .map_err(plot_err)?;
        let style = font.color(&BLACK);
        for (i, l) in lines.iter().enumerate() {
            let y = (pad + line_h * i as u32 + (line_h - sizes[i].1) / 2) as i32;
            root.draw(&Text::new(
                l.as_str(),
                ((pad * 2 + mark) as i32, y),
                style.clone(),
            ))
            .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)
    })()
    .is_ok();
    if !drawn {
        return;
    }
    let (pw, m) = (pm.width(), (0.5 * size) as u32);
    let data = pm.data_mut();
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x + m, y + m);
            if fx >= pw || (fy * pw + fx) as usize * 4 + 3 >= data.len() {
                continue;
            }
            let o = 4 * (fy * pw + fx) as usize;
            let i = 3 * (y * w + x) as usize;
            data[o..o + 3].copy_from_slice(&buf[i..i + 3]);
            data[o + 3] = 255;
        }
    }
    // The symbols, as they are drawn on the image.
    let cx = (m + pad) as f32 + 0.5 * mark as f32;
    let row = |i: u32| (m + pad + line_h * i) as f32 + 0.5 * line_h as f32;
    dot(pm, (cx, row(0)), r, CUT_END_FILL, [0, 0, 0]);
    cross(pm, (cx, row(1)), 1.4 * r, lw);
}
