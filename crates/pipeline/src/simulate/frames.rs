//! What a simulation writes: the frames (VTU, PLY) and their collection (PVD), the energy
//! table and plot, and the meridional section of the undeformed and last surfaces (Dai et al.
//! 2010, Figure 9), streamed by [`Writer`] as the run goes.

use super::*;

pub(super) fn bbox(m: &TriMesh) -> (V3, V3) {
    let mut lo = V3::repeat(f64::INFINITY);
    let mut hi = V3::repeat(f64::NEG_INFINITY);
    for p in &m.vertices {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (lo, hi)
}

/// One row of `energy.csv`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FrameRow {
    /// Frame index.
    pub frame: usize,
    /// Time, ms.
    pub time_ms: f64,
    /// Kinetic energy, mJ.
    pub kinetic_mj: f64,
    /// Elastic energy, mJ.
    pub elastic_mj: f64,
    /// External-load potential, mJ.
    pub external_mj: f64,
    /// Total, mJ.
    pub total_mj: f64,
    /// Largest displacement, mm.
    pub max_displacement_mm: f64,
}

pub(super) fn row(sim: &Simulator, frame: usize) -> FrameRow {
    let e = sim.energies();
    FrameRow {
        frame,
        time_ms: sim.time(),
        kinetic_mj: e.kinetic,
        elastic_mj: e.elastic,
        external_mj: e.external,
        total_mj: e.total(),
        max_displacement_mm: sim.max_displacement(),
    }
}

/// A surface with its per-vertex fields (displacement, velocity, constrained) as VTK XML
/// UnstructuredGrid (`.vtu`, ASCII, triangles = cell type 5), readable by ParaView and
/// meshio: the one VTU writer ([`eyeforge_mesh::write::write_vtu_with`]).
pub fn write_vtu(
    w: &mut impl std::io::Write,
    x: &[V3],
    tris: &[[u32; 3]],
    rest: &[V3],
    vel: &[V3],
    constrained: &[bool],
) -> std::io::Result<()> {
    use eyeforge_mesh::write::{write_vtu_with, VtuField};
    let mut blk = eyeforge_mesh::CellBlock::new(eyeforge_mesh::CellKind::Tri3);
    blk.conn = tris.iter().flatten().copied().collect();
    blk.tissue = vec![0; tris.len()];
    let surface = eyeforge_mesh::Mesh {
        dim: 3,
        nodes: x.iter().map(|p| [p.x, p.y, p.z]).collect(),
        blocks: vec![blk],
        tissues: vec!["surface".into()],
        boundaries: Vec::new(),
        warnings: Vec::new(),
    };
    let disp: Vec<f64> = x
        .iter()
        .zip(rest)
        .flat_map(|(a, b)| {
            let d = a - b;
            [d.x, d.y, d.z]
        })
        .collect();
    let v: Vec<f64> = vel.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let c: Vec<f64> = constrained
        .iter()
        .map(|&c| f64::from(u8::from(c)))
        .collect();
    write_vtu_with(
        &surface,
        &[
            VtuField {
                name: "displacement",
                components: 3,
                values: &disp,
            },
            VtuField {
                name: "velocity",
                components: 3,
                values: &v,
            },
            VtuField {
                name: "constrained",
                components: 1,
                values: &c,
            },
        ],
        &[],
        w,
    )
}

/// A VTK `.pvd` collection of `(time, file)` frames.
pub fn pvd(frames: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, f) in frames {
        s.push_str(&format!(
            "<DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
        ));
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

/// Segments `((x₀, z₀), (x₁, z₁))` of the cut of a surface with the plane `y = 0`.
pub fn section_segments(x: &[V3], tris: &[[u32; 3]]) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for t in tris {
        let p = t.map(|i| x[i as usize]);
        let mut pts = Vec::with_capacity(2);
        for e in 0..3 {
            let (a, b) = (p[e], p[(e + 1) % 3]);
            if (a.y < 0.0) != (b.y < 0.0) {
                let s = a.y / (a.y - b.y);
                let q = a + (b - a) * s;
                pts.push((q.x, q.z));
            }
        }
        if pts.len() == 2 {
            out.push([pts[0], pts[1]]);
        }
    }
    out
}

use crate::figures::{plot_err, register_font};

/// Energies and maximum displacement over time, as an RGB8 image.
pub fn energy_plot(samples: &[FrameRow], w: u32, h: u32) -> std::io::Result<Vec<u8>> {
    use plotters::prelude::*;
    register_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let (top, bottom) = root.split_vertically(h * 3 / 5);
        let t1 = samples.last().map_or(1.0, |r| r.time_ms).max(1e-9);
        let emax = samples
            .iter()
            .flat_map(|r| [r.kinetic_mj, r.elastic_mj, r.total_mj, r.external_mj])
            .fold(0.0f64, |a, b| a.max(b.abs()))
            .max(1e-30);
        let emin = samples
            .iter()
            .flat_map(|r| [r.kinetic_mj, r.elastic_mj, r.total_mj, r.external_mj])
            .fold(0.0f64, f64::min);
        let mut c = ChartBuilder::on(&top)
            .caption("energies", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t1, (emin * 1.05)..(emax * 1.05))
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("t (ms)")
            .y_desc("energy (mJ)")
            .y_label_formatter(&|v| format!("{v:.2e}"))
            .draw()
            .map_err(plot_err)?;
        type Series<'a> = (&'a str, RGBColor, fn(&FrameRow) -> f64);
        let series: [Series; 4] = [
            ("kinetic", RGBColor(220, 50, 50), |r| r.kinetic_mj),
            ("elastic", RGBColor(40, 90, 220), |r| r.elastic_mj),
            ("external", RGBColor(40, 160, 60), |r| r.external_mj),
            ("total", BLACK, |r| r.total_mj),
        ];
        for (name, col, f) in series {
            c.draw_series(LineSeries::new(
                samples.iter().map(|r| (r.time_ms, f(r))),
                col.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        let dmax = samples
            .iter()
            .map(|r| r.max_displacement_mm)
            .fold(0.0, f64::max)
            .max(1e-12);
        let mut c = ChartBuilder::on(&bottom)
            .caption("maximum displacement", ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t1, 0.0..dmax * 1.05)
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc("t (ms)")
            .y_desc("mm")
            .draw()
            .map_err(plot_err)?;
        c.draw_series(LineSeries::new(
            samples.iter().map(|r| (r.time_ms, r.max_displacement_mm)),
            RGBColor(120, 60, 160).stroke_width(2),
        ))
        .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// The visible edges of a surface seen along an oblique direction: each vertex rotated by `β`
/// about the `z` axis, then tilted by `α` about the screen's horizontal axis, and projected
/// orthographically to (screen x, screen y). `α = 0` looks along the `z` axis (the lens from
/// the front), `α = 90°` from the side. Only the edges of triangles facing the viewer
/// (positive projected area, for an outward-oriented surface) are kept: the hidden lines of a
/// convex surface are removed.
pub fn view_segments(
    x: &[V3],
    tris: &[[u32; 3]],
    alpha_deg: f64,
    beta_deg: f64,
) -> Vec<[(f64, f64); 2]> {
    let (sa, ca) = alpha_deg.to_radians().sin_cos();
    let (sb, cb) = beta_deg.to_radians().sin_cos();
    let proj = |p: &V3| {
        let (px, py) = (cb * p.x - sb * p.y, sb * p.x + cb * p.y);
        (px, ca * py - sa * p.z)
    };
    let q: Vec<(f64, f64)> = x.iter().map(proj).collect();
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(tris.len() * 3);
    for t in tris {
        let [a, b, c] = t.map(|i| q[i as usize]);
        let area2 = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
        if area2 > 0.0 {
            for e in 0..3 {
                let (i, j) = (t[e], t[(e + 1) % 3]);
                edges.push((i.min(j), i.max(j)));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
        .iter()
        .map(|&(a, b)| [q[a as usize], q[b as usize]])
        .collect()
}

/// Bounds `(ulo, uhi, vlo, vhi)` of segment end points, or a unit box when empty.
pub(super) fn seg_bounds<'a>(
    segs: impl Iterator<Item = &'a [(f64, f64); 2]>,
) -> (f64, f64, f64, f64) {
    let (mut ulo, mut uhi, mut vlo, mut vhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in segs {
        for &(u, v) in s {
            if u.is_finite() && v.is_finite() {
                ulo = ulo.min(u);
                uhi = uhi.max(u);
                vlo = vlo.min(v);
                vhi = vhi.max(v);
            }
        }
    }
    if ulo < uhi && vlo < vhi {
        (ulo, uhi, vlo, vhi)
    } else {
        (-1.0, 1.0, -1.0, 1.0)
    }
}

/// Undeformed (grey) and deformed (red) surface, after Dai et al. 2010, Figure 9, as an RGB8
/// image of `w × h`: on the left the meridional section (`y = 0` plane) with `z` (the axis,
/// anterior up) and `x` across, on the right the wireframe of both surfaces seen obliquely
/// ([`view_segments`], 70° from the axis, hidden lines removed); equal scales in each panel.
pub fn section_plot(
    rest: &[V3],
    deformed: &[V3],
    tris: &[[u32; 3]],
    title: &str,
    w: u32,
    h: u32,
) -> std::io::Result<Vec<u8>> {
    use plotters::prelude::*;
    register_font();
    // Section: (x, z) pairs; drawn as (x across, −z up) so the anterior (smaller z) is on top.
    let flip = |v: Vec<[(f64, f64); 2]>| -> Vec<[(f64, f64); 2]> {
        v.into_iter().map(|s| s.map(|(x, z)| (x, -z))).collect()
    };
    let sec = [
        flip(section_segments(rest, tris)),
        flip(section_segments(deformed, tris)),
    ];
    let view = [
        view_segments(rest, tris, 70.0, 20.0),
        view_segments(deformed, tris, 70.0, 20.0),
    ];
    let grey = RGBColor(150, 150, 150);
    let red = RGBColor(220, 30, 30);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(plot_err)?;
        let (rw, rh) = root.dim_in_pixel();
        let (left, right) = root.split_horizontally(rw * 2 / 5);
        type Segs = [Vec<[(f64, f64); 2]>; 2];
        let panels: [(_, &Segs, &str, &str, &str, u32); 2] = [
            (
                left,
                &sec,
                "section y = 0",
                "x (mm)",
                "z (mm), anterior up",
                rw * 2 / 5,
            ),
            (
                right,
                &view,
                "visible edges, seen 70 deg from the axis",
                "",
                "",
                rw - rw * 2 / 5,
            ),
        ];
        for (area, segs, caption, xd, yd, pw) in panels {
            let (ulo, uhi, vlo, vhi) = seg_bounds(segs.iter().flatten());
            // Equal scales: widen the shorter range to the panel's plotting area.
            let (aw, ah) = ((pw as f64 - 80.0).max(10.0), (rh as f64 - 90.0).max(10.0));
            let (cu, cv) = ((ulo + uhi) / 2.0, (vlo + vhi) / 2.0);
            let scale = ((uhi - ulo) / aw).max((vhi - vlo) / ah) * 1.08;
            let (ur, vr) = (scale * aw / 2.0, scale * ah / 2.0);
            let mut c = ChartBuilder::on(&area)
                .caption(caption, ("sans-serif", 15))
                .margin(8)
                .x_label_area_size(if xd.is_empty() { 0 } else { 35 })
                .y_label_area_size(if yd.is_empty() { 0 } else { 45 })
                .build_cartesian_2d((cu - ur)..(cu + ur), (cv - vr)..(cv + vr))
                .map_err(plot_err)?;
            if !xd.is_empty() {
                c.configure_mesh()
                    .x_desc(xd)
                    .y_desc(yd)
                    .y_label_formatter(&|v| format!("{:.1}", -v + 0.0))
                    .light_line_style(WHITE)
                    .draw()
                    .map_err(plot_err)?;
            }
            let (wr, wd) = if xd.is_empty() { (1, 1) } else { (2, 2) };
            c.draw_series(
                segs[0]
                    .iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], grey.stroke_width(wr))),
            )
            .map_err(plot_err)?
            .label("undeformed")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            c.draw_series(
                segs[1]
                    .iter()
                    .map(|s| PathElement::new(vec![s[0], s[1]], red.stroke_width(wd))),
            )
            .map_err(plot_err)?
            .label("deformed")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], red));
            if xd.is_empty() {
                c.configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    Ok(buf)
}

/// RGB8 as PNG at the best compression (line plots: a few hundred KB at the default level,
/// a third of that here; they are small, so the time does not matter).
pub(super) fn png_best(
    f: &mut impl std::io::Write,
    w: u32,
    h: u32,
    rgb: &[u8],
) -> image::ImageResult<()> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    PngEncoder::new_with_quality(f, CompressionType::Best, FilterType::Adaptive).write_image(
        rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
}

pub(super) struct Writer<'a> {
    pub(super) out: &'a OutputDir,
    pub(super) frames: Vec<(f64, String)>,
    pub(super) rows: Vec<FrameRow>,
    pub(super) samples: Vec<FrameRow>,
    pub(super) constrained: Vec<bool>,
    pub(super) last_x: Vec<V3>,
}

impl Writer<'_> {
    pub(super) fn frame(&mut self, sim: &Simulator) -> Result<()> {
        let k = self.frames.len();
        let name = format!("frames/frame_{k:04}");
        let sys = sim.system();
        let x = sim.positions();
        self.out.write_with(&format!("{name}.vtu"), |w| {
            write_vtu(
                w,
                x,
                &sys.triangles,
                &sys.rest,
                sim.velocities(),
                &self.constrained,
            )
        })?;
        let mesh = TriMesh {
            vertices: x.iter().map(|p| eyeforge_core::Point3::from(*p)).collect(),
            triangles: sys.triangles.clone(),
        };
        self.out
            .write_with(&format!("{name}.ply"), |w| mesh.write_ply_binary(w))?;
        self.frames.push((sim.time(), format!("{name}.vtu")));
        self.rows.push(row(sim, k));
        self.last_x.clear();
        self.last_x.extend_from_slice(x);
        Ok(())
    }

    pub(super) fn finish(&self, sys: &SpringSystem, title: &str) -> Result<()> {
        self.out
            .write("simulation.pvd", pvd(&self.frames).as_bytes())?;
        let mut csv = String::from(
            "frame,time_ms,kinetic_mJ,elastic_mJ,external_mJ,total_mJ,max_displacement_mm\n",
        );
        for r in &self.rows {
            csv.push_str(&format!(
                "{},{},{:e},{:e},{:e},{:e},{:e}\n",
                r.frame,
                r.time_ms,
                r.kinetic_mj,
                r.elastic_mj,
                r.external_mj,
                r.total_mj,
                r.max_displacement_mm
            ));
        }
        self.out.write("energy.csv", csv.as_bytes())?;
        let (w, h) = (900, 700);
        let img = energy_plot(&self.samples, w, h)
            .map_err(|e| Error::io(self.out.target().join("energy.png"), e))?;
        self.out
            .write_with("energy.png", |f| png_best(f, w, h, &img))?;
        let (w, h) = (900, 520);
        let img = section_plot(&sys.rest, &self.last_x, &sys.triangles, title, w, h)
            .map_err(|e| Error::io(self.out.target().join("section.png"), e))?;
        self.out
            .write_with("section.png", |f| png_best(f, w, h, &img))
    }
}
