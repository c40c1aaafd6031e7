//! STEP export: every tissue a B-rep solid of revolution of its exact B-spline profile.
//!
//! The file is an ISO 10303-21 exchange structure ("clear text encoding", the `.step`/`.stp`
//! format) under the AP214 schema `AUTOMOTIVE_DESIGN` (ISO 10303-214; the geometry and
//! topology entities are those of the integrated resources ISO 10303-42, shared with AP203).
//! Each tissue is one product (`PRODUCT` named after the tissue, with its
//! `PRODUCT_DEFINITION` and `PRODUCT_DEFINITION_SHAPE`) whose `ADVANCED_BREP_SHAPE_REPRESENTATION`
//! holds one `MANIFOLD_SOLID_BREP`:
//!
//! * every profile curve that is not on the axis is a `B_SPLINE_CURVE_WITH_KNOTS` in the
//!   `y = 0` half-plane `(x, z) = (r, z)` (cubic with the model spline's knots, or degree 1
//!   for straight segments; [`crate::profile`]), swept by a `SURFACE_OF_REVOLUTION` about the
//!   `z` axis into one `ADVANCED_FACE`;
//! * the face is bounded by one `EDGE_LOOP`: the circle (`CIRCLE`) of its start junction, the
//!   profile curve itself as the seam edge, the circle of its end junction reversed, and the
//!   seam reversed — the counter-clockwise boundary of its `(u, v) ∈ [0, 2π] × [t₀, tₙ]`
//!   parameter rectangle. A junction on the axis (a pole) has no circle; its edge is
//!   degenerate and left out, as OpenCASCADE's own writer does for spheres;
//! * with the profile walked counter-clockwise (tissue on the left), the surface normal
//!   `∂σ/∂u × ∂σ/∂v` of ISO 10303-42's surface of revolution
//!   `σ(u, v) = (r(v) cos u, r(v) sin u, z(v))` points out of the tissue, so every face has
//!   `same_sense = .T.` and the faces form a `CLOSED_SHELL` oriented outward;
//! * units are millimetres and radians, with a length uncertainty of 1e-7 mm.
//!
//! Adjacent tissues have geometrically identical faces (the same curve, reversed), each in its
//! own solid; a mesher that needs a conforming multi-material mesh fragments them (as the .geo
//! writer of [`crate::geo`] does).

use std::fmt::Write as _;
use std::io::Write;

use eyeforge_core::Point2;
use eyeforge_model::Model;

use crate::profile::{tissue_profiles, BSpline2, TissueProfile};
use crate::CadError;

/// A STEP real: Rust's shortest round-trip form with the decimal point ISO 10303-21 requires
/// (`1.`, `0.25`, `1.5E-07`).
fn real(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x }; // no "-0."
    let s = format!("{x:?}");
    let (mant, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], Some(&s[i + 1..])),
        None => (s.as_str(), None),
    };
    let mut m = mant.to_string();
    if !m.contains('.') {
        m.push('.');
    }
    if m.ends_with(".0") {
        m.pop();
    }
    match exp {
        Some(e) => format!("{m}E{e}"),
        None => m,
    }
}

/// A STEP string literal (apostrophes doubled, non-printable or non-ASCII replaced by `_`).
fn string(s: &str) -> String {
    let clean: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_graphic() || c == ' ' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("'{}'", clean.replace('\'', "''").replace('\\', "\\\\"))
}

struct Writer {
    data: String,
    next: usize,
}

impl Writer {
    fn add(&mut self, entity: impl AsRef<str>) -> usize {
        let id = self.next;
        self.next += 1;
        let _ = writeln!(self.data, "#{id}={};", entity.as_ref());
        id
    }

    fn point3(&mut self, x: f64, y: f64, z: f64) -> usize {
        self.add(format!(
            "CARTESIAN_POINT('',({},{},{}))",
            real(x),
            real(y),
            real(z)
        ))
    }

    fn profile_point(&mut self, p: Point2) -> usize {
        self.point3(p.x, 0.0, p.y)
    }

    fn bspline(&mut self, c: &BSpline2) -> usize {
        let pts: Vec<String> = c
            .poles
            .iter()
            .map(|&p| format!("#{}", self.profile_point(p)))
            .collect();
        let mults: Vec<String> = c.mults.iter().map(|m| m.to_string()).collect();
        let knots: Vec<String> = c.knots.iter().map(|&k| real(k)).collect();
        self.add(format!(
            "B_SPLINE_CURVE_WITH_KNOTS('',{},({}),.UNSPECIFIED.,.F.,.F.,({}),({}),.UNSPECIFIED.)",
            c.degree,
            pts.join(","),
            mults.join(","),
            knots.join(",")
        ))
    }
}

/// Shared entities: contexts, units, axis directions.
struct Common {
    product_context: usize,
    definition_context: usize,
    geometric_context: usize,
    origin: usize,
    dir_z: usize,
    dir_x: usize,
    axis1: usize,
    placement: usize,
}

fn common(w: &mut Writer) -> Common {
    let app = w.add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')");
    w.add(format!(
        "APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{app})"
    ));
    let product_context = w.add(format!("PRODUCT_CONTEXT('',#{app},'mechanical')"));
    let definition_context = w.add(format!(
        "PRODUCT_DEFINITION_CONTEXT('part definition',#{app},'design')"
    ));
    let mm = w.add("(LENGTH_UNIT()NAMED_UNIT(*)SI_UNIT(.MILLI.,.METRE.))");
    let rad = w.add("(NAMED_UNIT(*)PLANE_ANGLE_UNIT()SI_UNIT($,.RADIAN.))");
    let sr = w.add("(NAMED_UNIT(*)SI_UNIT($,.STERADIAN.)SOLID_ANGLE_UNIT())");
    let unc = w.add(format!(
        "UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#{mm},'distance_accuracy_value','confusion accuracy')"
    ));
    let geometric_context = w.add(format!(
        "(GEOMETRIC_REPRESENTATION_CONTEXT(3)GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{unc}))GLOBAL_UNIT_ASSIGNED_CONTEXT((#{mm},#{rad},#{sr}))REPRESENTATION_CONTEXT('eyeforge','3D'))"
    ));
    let origin = w.point3(0.0, 0.0, 0.0);
    let dir_z = w.add("DIRECTION('',(0.,0.,1.))");
    let dir_x = w.add("DIRECTION('',(1.,0.,0.))");
    let axis1 = w.add(format!("AXIS1_PLACEMENT('',#{origin},#{dir_z})"));
    let placement = w.add(format!(
        "AXIS2_PLACEMENT_3D('',#{origin},#{dir_z},#{dir_x})"
    ));
    Common {
        product_context,
        definition_context,
        geometric_context,
        origin,
        dir_z,
        dir_x,
        axis1,
        placement,
    }
}

/// Writes one tissue: its B-rep and its product.
fn tissue(w: &mut Writer, c: &Common, prof: &TissueProfile) {
    let _ = c.origin;
    let m = prof.edges.len();
    // Junction i = start of edge i.
    let junction: Vec<Point2> = prof.edges.iter().map(|e| e.curve.start()).collect();
    let vertex: Vec<usize> = junction
        .iter()
        .map(|&p| {
            let pt = w.profile_point(p);
            w.add(format!("VERTEX_POINT('',#{pt})"))
        })
        .collect();
    // Circles only at junctions off the axis that bound a revolved face.
    let mut circle: Vec<Option<usize>> = vec![None; m];
    for i in 0..m {
        let prev = &prof.edges[(i + m - 1) % m];
        let next = &prof.edges[i];
        let p = junction[i];
        if p.x > 0.0 && !(prev.on_axis && next.on_axis) {
            let centre = w.point3(0.0, 0.0, p.y);
            let ax = w.add(format!(
                "AXIS2_PLACEMENT_3D('',#{centre},#{},#{})",
                c.dir_z, c.dir_x
            ));
            let circ = w.add(format!("CIRCLE('',#{ax},{})", real(p.x)));
            circle[i] = Some(w.add(format!(
                "EDGE_CURVE('',#{},#{},#{circ},.T.)",
                vertex[i], vertex[i]
            )));
        }
    }
    let mut faces = Vec::new();
    for (i, e) in prof.edges.iter().enumerate() {
        if e.on_axis {
            continue;
        }
        let j = (i + 1) % m;
        let curve = w.bspline(&e.curve);
        let seam = w.add(format!(
            "EDGE_CURVE('',#{},#{},#{curve},.T.)",
            vertex[i], vertex[j]
        ));
        let mut oes = Vec::new();
        if let Some(ci) = circle[i] {
            oes.push(w.add(format!("ORIENTED_EDGE('',*,*,#{ci},.T.)")));
        }
        oes.push(w.add(format!("ORIENTED_EDGE('',*,*,#{seam},.T.)")));
        if let Some(cj) = circle[j] {
            oes.push(w.add(format!("ORIENTED_EDGE('',*,*,#{cj},.F.)")));
        }
        oes.push(w.add(format!("ORIENTED_EDGE('',*,*,#{seam},.F.)")));
        let list: Vec<String> = oes.iter().map(|o| format!("#{o}")).collect();
        let lp = w.add(format!("EDGE_LOOP('',({}))", list.join(",")));
        let bound = w.add(format!("FACE_BOUND('',#{lp},.T.)"));
        let surf = w.add(format!("SURFACE_OF_REVOLUTION('',#{curve},#{})", c.axis1));
        let label = format!("{}/{}", prof.name, e.other);
        faces.push(w.add(format!(
            "ADVANCED_FACE({},(#{bound}),#{surf},.T.)",
            string(&label)
        )));
    }
    let list: Vec<String> = faces.iter().map(|f| format!("#{f}")).collect();
    let shell = w.add(format!("CLOSED_SHELL('',({}))", list.join(",")));
    let name = string(&prof.name);
    let brep = w.add(format!("MANIFOLD_SOLID_BREP({name},#{shell})"));
    let rep = w.add(format!(
        "ADVANCED_BREP_SHAPE_REPRESENTATION({name},(#{},#{brep}),#{})",
        c.placement, c.geometric_context
    ));
    let product = w.add(format!(
        "PRODUCT({name},{name},{},(#{}))",
        string(&format!("eyeforge tissue {}", prof.name)),
        c.product_context
    ));
    w.add(format!(
        "PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{product}))"
    ));
    let pdf = w.add(format!("PRODUCT_DEFINITION_FORMATION('','',#{product})"));
    let pd = w.add(format!(
        "PRODUCT_DEFINITION('design','',#{pdf},#{})",
        c.definition_context
    ));
    let pds = w.add(format!("PRODUCT_DEFINITION_SHAPE('','',#{pd})"));
    w.add(format!("SHAPE_DEFINITION_REPRESENTATION(#{pds},#{rep})"));
}

/// `YYYY-MM-DDThh:mm:ss` (UTC) of now, for the header's time stamp.
fn timestamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant, "chrono-compatible low-level date
    // algorithms").
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let mth = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(mth <= 2);
    format!(
        "{y:04}-{mth:02}-{d:02}T{:02}:{:02}:{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Writes the STEP file (AP214) of the tissues of `model` selected by `keep` (by name), one
/// solid per tissue.
///
/// # Errors
/// No tissue selected, a tissue whose profile cannot be built ([`tissue_profiles`]), or a
/// write error. Nothing is written on a model error.
pub fn write_step_filtered(
    model: &Model,
    keep: impl Fn(&str) -> bool,
    out: &mut impl Write,
) -> Result<(), CadError> {
    let profiles: Vec<TissueProfile> = tissue_profiles(model)?
        .into_iter()
        .filter(|p| keep(&p.name))
        .collect();
    if profiles.is_empty() {
        return Err(CadError::model("model", "no tissue selected for STEP"));
    }
    let mut w = Writer {
        data: String::new(),
        next: 1,
    };
    let c = common(&mut w);
    for p in &profiles {
        tissue(&mut w, &c, p);
    }
    let names: Vec<&str> = profiles.iter().map(|p| p.name.as_str()).collect();
    let mut text = String::new();
    let _ = writeln!(text, "ISO-10303-21;");
    let _ = writeln!(text, "HEADER;");
    let _ = writeln!(
        text,
        "FILE_DESCRIPTION(({}),'2;1');",
        string(&format!(
            "eyeforge eye model ({}): solids of revolution of {}",
            model.source,
            names.join(", ")
        ))
    );
    let _ = writeln!(
        text,
        "FILE_NAME('eye.step','{}',('eyeforge'),(''),'eyeforge-cad {}','eyeforge','');",
        timestamp(),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(
        text,
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN {{ 1 0 10303 214 1 1 1 1 }}'));"
    );
    let _ = writeln!(text, "ENDSEC;");
    let _ = writeln!(text, "DATA;");
    text.push_str(&w.data);
    let _ = writeln!(text, "ENDSEC;");
    let _ = writeln!(text, "END-ISO-10303-21;");
    out.write_all(text.as_bytes())?;
    Ok(())
}

/// Writes the STEP file (AP214) of every tissue of `model`: one named solid (product) per
/// tissue, B-spline surfaces of revolution (module documentation).
///
/// # Errors
/// As [`write_step_filtered`].
///
/// ```
/// let m = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
/// let mut buf = Vec::new();
/// eyeforge_cad::write_step(&m, &mut buf).unwrap();
/// let text = String::from_utf8(buf).unwrap();
/// assert_eq!(text.matches("MANIFOLD_SOLID_BREP(").count(), m.tissues.len());
/// ```
pub fn write_step(model: &Model, out: &mut impl Write) -> Result<(), CadError> {
    write_step_filtered(model, |_| true, out)
}

/// Writes the STEP file of the one tissue called `name`.
///
/// # Errors
/// No such tissue, or as [`write_step_filtered`].
pub fn write_step_tissue(model: &Model, name: &str, out: &mut impl Write) -> Result<(), CadError> {
    if model.tissue(name).is_none() {
        return Err(CadError::model("model", format!("no tissue {name}")));
    }
    write_step_filtered(model, |n| n == name, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_model::{schematic, SchematicEye};

    #[test]
    fn reals_have_a_decimal_point() {
        assert_eq!(real(1.0), "1.");
        assert_eq!(real(0.0), "0.");
        assert_eq!(real(-0.0), "0.");
        assert_eq!(real(0.25), "0.25");
        assert_eq!(real(-2.5), "-2.5");
        assert_eq!(real(1e-7), "1.E-7");
        assert_eq!(real(1.5e20), "1.5E20");
        assert_eq!(real(123456.0), "123456.");
        let x = 5.209239558021121;
        assert_eq!(real(x).parse::<f64>().unwrap(), x);
        assert_eq!(string("it's"), "'it''s'");
    }

    #[test]
    fn navarro_step_structure() {
        let m = schematic(SchematicEye::Navarro, None).unwrap();
        let mut buf = Vec::new();
        write_step(&m, &mut buf).unwrap();
        let t = String::from_utf8(buf).unwrap();
        assert!(t.starts_with("ISO-10303-21;\nHEADER;"));
        assert!(t.trim_end().ends_with("END-ISO-10303-21;"));
        assert_eq!(t.matches("MANIFOLD_SOLID_BREP(").count(), 7);
        assert_eq!(t.matches("PRODUCT('").count(), 7);
        assert!(t.contains("MANIFOLD_SOLID_BREP('lens',"));
        // Faces: one per non-axis chain side; a chain between two tissues appears twice.
        let faces: usize = m
            .tissues
            .iter()
            .flat_map(|ti| &ti.chains)
            .filter(|c| m.chains[c.chain].kind != eyeforge_model::ChainKind::Axis)
            .count();
        assert_eq!(t.matches("ADVANCED_FACE(").count(), faces);
        assert!(t.matches("B_SPLINE_CURVE_WITH_KNOTS(").count() >= faces);
        // Every entity reference points to a defined entity.
        let defined: std::collections::HashSet<&str> = t
            .lines()
            .filter_map(|l| l.strip_prefix('#'))
            .filter_map(|l| l.split('=').next())
            .collect();
        for l in t.lines().filter(|l| l.starts_with('#')) {
            let body = &l[l.find('=').unwrap()..];
            for r in body.split('#').skip(1) {
                let id: String = r.chars().take_while(|c| c.is_ascii_digit()).collect();
                assert!(defined.contains(id.as_str()), "{l}: #{id} undefined");
            }
        }
        let mut one = Vec::new();
        write_step_tissue(&m, "lens", &mut one).unwrap();
        let one = String::from_utf8(one).unwrap();
        assert_eq!(one.matches("MANIFOLD_SOLID_BREP(").count(), 1);
        assert!(write_step_tissue(&m, "retina", &mut Vec::new()).is_err());
    }
}
