//! The analyses' figures: the wall's displacement over the meridional section in a colour
//! ramp, and the cornea's profile before and after inflation (plotters, with the embedded font).

use super::*;

pub(super) static FONT: std::sync::Once = std::sync::Once::new();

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
