//! `report.html`: one self-contained page (figures embedded as base64 PNG) with the frame,
//! the measurements beside the schematic-eye norms, tissue areas and volumes, surfaces and
//! warnings.

use super::*;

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

pub(super) fn esc(s: &str) -> String {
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

pub(super) fn num(v: Option<f64>, digits: usize) -> String {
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
