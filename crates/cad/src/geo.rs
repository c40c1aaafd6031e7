//! Gmsh `.geo` script of the model: exact spline profiles, revolution, boolean fragments,
//! physical groups, mesh sizes.
//!
//! The script uses the OpenCASCADE kernel (`SetFactory("OpenCASCADE")`; Gmsh reference
//! manual, §5 "Gmsh scripting language", §5.2 "Geometry module": *Points*, *Curves* —
//! `Nurbs ( expression ) = { points } Knots { knots } Order expression;` —, *Surfaces*,
//! *Extrusions*, *Boolean operations*; §5.3 "Mesh module", *Specifying mesh element sizes*,
//! *Fields*; §5.2 / §5.3 physical groups):
//!
//! 1. every boundary chain is written once: a `spline` chain as one cubic `Nurbs` curve with
//!    the control points and the full knot vector of its exact B-spline form
//!    ([`crate::profile::BSpline2::from_cubic_spline`]: the same curve, knots `t₀..tₙ` of the
//!    model spline), a `polyline` or `axis` chain as `Line`s; junctions are shared points, so
//!    neighbouring tissues share their profile curves;
//! 2. every tissue is a `Plane Surface` in the `y = 0` half-plane `(x, z) = (r, z)`, revolved
//!    by `Extrude {{0, 0, 1}, {0, 0, 0}, 2*Pi}` into one volume;
//! 3. `BooleanFragments { Volume{:}; Delete; }{}` makes the volumes conforming (one shared face
//!    per interface; `Geometry.OCCBooleanPreserveNumbering` keeps each tissue's volume tag);
//! 4. `Physical Volume("<tissue>")` per tissue, and `Physical Surface`s computed in the script
//!    from the volumes' boundaries: `<a>_<b>` for the faces shared by tissues `a` and `b`
//!    (named in the model's tissue order, e.g. `cornea_aqueous`, `lens_aqueous`,
//!    `lens_vitreous`), and for the faces of `a` on no other tissue the name every export
//!    uses ([`eyeforge_model::outer_surface_name`]: `anterior_cornea`, `outer_sclera`).
//!    [`boundary_name`] gives the same names;
//! 5. mesh options: `Mesh.MeshSizeMax` (global size), a `Constant` field per tissue with its own
//!    size combined by a `Min` field as the background field, the Delaunay surface algorithm
//!    (`Mesh.Algorithm = 5`: the default Frontal-Delaunay hung on a ciliary-body surface),
//!    `Mesh.MeshSizeFactor` when asked, `Mesh.ElementOrder` 1 or 2,
//!    `Mesh.MshFileVersion = 4.1`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;

use eyeforge_core::{Point2, Side};
use eyeforge_model::Model;

use crate::profile::{chain_curves, tissue_profiles, BSpline2, JUNCTION_TOL_MM};
use crate::CadError;

/// Options of the .geo script.
#[derive(Clone, Debug, PartialEq)]
pub struct GeoOptions {
    /// Global element size, mm (`Mesh.MeshSizeMax`).
    pub size_mm: f64,
    /// Per-tissue element sizes, mm (tissue name → size); others use `size_mm`.
    pub tissue_size_mm: BTreeMap<String, f64>,
    /// Element order: 1 (4-node tetrahedra) or 2 (10-node).
    pub order: u8,
    /// `Mesh.MeshSizeFromCurvature` (elements per 2π radius of curvature), 0 = off.
    pub curvature_elements: u32,
    /// `Mesh.Algorithm3D` (1 Delaunay, 4 Frontal, 10 HXT); `None` = gmsh's default (1).
    pub algorithm_3d: Option<u8>,
    /// `Mesh.OptimizeNetgen` after the default optimisation.
    pub optimize_netgen: bool,
    /// `Mesh.Algorithm` (surfaces: 5 Delaunay, 6 Frontal-Delaunay); `None` = gmsh's default.
    pub algorithm_2d: Option<u8>,
    /// `Mesh.MeshSizeFactor`: every size times this (1 = as given).
    pub size_factor: f64,
}

impl Default for GeoOptions {
    fn default() -> Self {
        Self {
            size_mm: 0.5,
            tissue_size_mm: BTreeMap::new(),
            order: 1,
            curvature_elements: 0,
            algorithm_3d: None,
            optimize_netgen: false,
            algorithm_2d: Some(5),
            size_factor: 1.0,
        }
    }
}

impl GeoOptions {
    /// Checks the values.
    ///
    /// # Errors
    /// A size that is not finite and > 0, an order other than 1 or 2.
    pub fn validate(&self, model: &Model) -> Result<(), CadError> {
        let bad = |name: &str, message: String| CadError::BadOption {
            name: name.into(),
            message,
        };
        if !(self.size_mm.is_finite() && self.size_mm > 0.0) {
            return Err(bad(
                "size",
                format!("{} must be finite and > 0 mm", self.size_mm),
            ));
        }
        for (t, &h) in &self.tissue_size_mm {
            if model.tissue(t).is_none() {
                return Err(bad(
                    &format!("size.{t}"),
                    format!("the model has no tissue {t}"),
                ));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(bad(
                    &format!("size.{t}"),
                    format!("{h} must be finite and > 0 mm"),
                ));
            }
        }
        if !(self.order == 1 || self.order == 2) {
            return Err(bad("order", format!("{} must be 1 or 2", self.order)));
        }
        if !(self.size_factor.is_finite() && self.size_factor > 0.0) {
            return Err(bad(
                "size_factor",
                format!("{} must be finite and > 0", self.size_factor),
            ));
        }
        Ok(())
    }
}

/// Name of the boundary between tissue `a` and `b`: the two names joined by `_`, in the order
/// of `model.tissues`, e.g. `cornea_aqueous`, `lens_vitreous`; with `b = "outside"` the
/// outer surface's name ([`eyeforge_model::outer_surface_name`]: `outer_sclera`).
pub fn boundary_name(model: &Model, a: &str, b: &str) -> String {
    if b == "outside" {
        return eyeforge_model::outer_surface_name(a);
    }
    let rank = |n: &str| {
        model
            .tissues
            .iter()
            .position(|t| t.name == n)
            .unwrap_or(usize::MAX)
    };
    if rank(a) <= rank(b) {
        format!("{a}_{b}")
    } else {
        format!("{b}_{a}")
    }
}

/// `x` with enough digits to round-trip.
fn num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("{x:?}")
}

struct Points {
    junctions: Vec<(Point2, usize)>,
    next: usize,
    text: String,
    free: Vec<usize>,
}

impl Points {
    fn add(&mut self, p: Point2) -> usize {
        let id = self.next;
        self.next += 1;
        let _ = writeln!(
            self.text,
            "Point({id}) = {{{}, 0, {}}};",
            num(p.x),
            num(p.y)
        );
        id
    }

    fn junction(&mut self, p: Point2) -> (usize, Point2) {
        if let Some(&(q, id)) = self
            .junctions
            .iter()
            .find(|(q, _)| (q - p).norm() <= JUNCTION_TOL_MM)
        {
            return (id, q);
        }
        let id = self.add(p);
        self.junctions.push((p, id));
        (id, p)
    }
}

/// Writes the .geo script of `model` (module documentation).
///
/// # Errors
/// Bad options ([`GeoOptions::validate`]), a model whose profiles cannot be built
/// ([`tissue_profiles`]), or a write error. Nothing is written on a model or option error.
pub fn write_geo(model: &Model, opt: &GeoOptions, out: &mut impl Write) -> Result<(), CadError> {
    opt.validate(model)?;
    let profiles = tissue_profiles(model)?; // validates every tissue's loop
    let mut pts = Points {
        junctions: Vec::new(),
        next: 1,
        text: String::new(),
        free: Vec::new(),
    };
    let mut curves = String::new();
    // chain index -> curve tags of its pieces, in the chain's direction.
    let mut chain_tags: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    let mut next_curve = 1;
    let used: std::collections::BTreeSet<usize> = model
        .tissues
        .iter()
        .flat_map(|t| t.chains.iter().map(|c| c.chain))
        .collect();
    for &ci in &used {
        let chain = &model.chains[ci];
        let pieces = chain_curves(chain)?;
        let mut tags = Vec::new();
        for c in pieces {
            let (a, _) = pts.junction(c.start());
            let (b, _) = pts.junction(c.end());
            let id = next_curve;
            next_curve += 1;
            if c.degree == 1 && c.poles.len() == 2 {
                let _ = writeln!(curves, "Line({id}) = {{{a}, {b}}};");
            } else {
                let mut ids = vec![a];
                for &p in &c.poles[1..c.poles.len() - 1] {
                    let q = pts.add(p);
                    pts.free.push(q);
                    ids.push(q);
                }
                ids.push(b);
                write_nurbs(&mut curves, id, &ids, &c);
            }
            tags.push(id);
        }
        chain_tags.insert(ci, tags);
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// eyeforge eye model ({}): {} tissues revolved from exact spline profiles.",
        model.source,
        model.tissues.len()
    );
    let _ = writeln!(
        s,
        "// Written by eyeforge-cad {}; mesh with: gmsh -3 THIS.geo -o out.msh -format msh41",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(s, "SetFactory(\"OpenCASCADE\");");
    let _ = writeln!(s, "Geometry.OCCBooleanPreserveNumbering = 1;");
    let _ = writeln!(s, "\n// Junctions and control points (r, 0, z), mm");
    s.push_str(&pts.text);
    let _ = writeln!(
        s,
        "\n// Profile curves: one per chain (polylines: one per segment)"
    );
    s.push_str(&curves);
    if !pts.free.is_empty() {
        let _ = writeln!(s, "Delete {{ Point{{{}}}; }}", ranges(&pts.free));
    }
    let _ = writeln!(s, "\n// Tissue profiles and their revolution");
    let n = profiles.len();
    for (i, t) in model.tissues.iter().enumerate() {
        let k = i + 1;
        let mut loop_tags: Vec<String> = Vec::new();
        for cr in &t.chains {
            let tags = &chain_tags[&cr.chain];
            if cr.reversed {
                loop_tags.extend(tags.iter().rev().map(|c| format!("-{c}")));
            } else {
                loop_tags.extend(tags.iter().map(|c| c.to_string()));
            }
        }
        let _ = writeln!(s, "// {}", t.name);
        let _ = writeln!(s, "cl{k} = newcl;");
        let _ = writeln!(s, "Curve Loop(cl{k}) = {{{}}};", loop_tags.join(", "));
        let _ = writeln!(s, "Plane Surface({k}) = {{cl{k}}};");
    }
    for k in 1..=n {
        let _ = writeln!(
            s,
            "ex{k}[] = Extrude {{{{0, 0, 1}}, {{0, 0, 0}}, 2*Pi}} {{ Surface{{{k}}}; }};"
        );
        let _ = writeln!(s, "v{k} = ex{k}[1];");
    }
    // The profile surfaces stay behind as free surfaces inside the solids: remove them.
    let _ = writeln!(s, "Delete {{ Surface{{1:{n}}}; }}");
    let vols: Vec<String> = (1..=n).map(|k| format!("v{k}")).collect();
    let _ = writeln!(
        s,
        "\n// Conforming volumes: one shared face per interface\nBooleanFragments {{ Volume{{{}}}; Delete; }}{{}}",
        vols.join(", ")
    );
    let _ = writeln!(s, "\n// Physical groups");
    for (i, t) in model.tissues.iter().enumerate() {
        let k = i + 1;
        let _ = writeln!(s, "Physical Volume(\"{}\", {k}) = {{v{k}}};", t.name);
        let _ = writeln!(s, "b{k}() = Abs(Boundary{{ Volume{{v{k}}}; }});");
    }
    // Pairs of tissues that share a chain, and tissues with an outside chain.
    let idx = |name: &str| model.tissues.iter().position(|t| t.name == name);
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut outside: Vec<usize> = Vec::new();
    for &ci in &used {
        let c = &model.chains[ci];
        match (idx(&c.left), idx(&c.right)) {
            (Some(a), Some(b)) if a != b => {
                let p = (a.min(b), a.max(b));
                if !pairs.contains(&p) {
                    pairs.push(p);
                }
            }
            (Some(a), None) | (None, Some(a))
                if (c.left == Side::Outside || c.right == Side::Outside)
                    && !outside.contains(&a) =>
            {
                outside.push(a);
            }
            _ => {}
        }
    }
    pairs.sort_unstable();
    outside.sort_unstable();
    let mut group = 100;
    for &(a, b) in &pairs {
        let (ka, kb) = (a + 1, b + 1);
        group += 1;
        let name = boundary_name(model, &model.tissues[a].name, &model.tissues[b].name);
        let _ = writeln!(s, "s() = {{}};");
        let _ = writeln!(s, "For i In {{0:#b{ka}()-1}}");
        let _ = writeln!(s, "  For j In {{0:#b{kb}()-1}}");
        let _ = writeln!(s, "    If (b{ka}(i) == b{kb}(j))");
        let _ = writeln!(s, "      s() += b{ka}(i);");
        let _ = writeln!(s, "    EndIf");
        let _ = writeln!(s, "  EndFor");
        let _ = writeln!(s, "EndFor");
        let _ = writeln!(s, "Physical Surface(\"{name}\", {group}) = s();");
    }
    for &a in &outside {
        let ka = a + 1;
        group += 1;
        let name = boundary_name(model, &model.tissues[a].name, "outside");
        let _ = writeln!(s, "s() = {{}};");
        let _ = writeln!(s, "For i In {{0:#b{ka}()-1}}");
        let _ = writeln!(s, "  shared = 0;");
        for kb in (1..=n).filter(|&kb| kb != ka) {
            let _ = writeln!(s, "  For j In {{0:#b{kb}()-1}}");
            let _ = writeln!(s, "    If (b{ka}(i) == b{kb}(j))");
            let _ = writeln!(s, "      shared = 1;");
            let _ = writeln!(s, "    EndIf");
            let _ = writeln!(s, "  EndFor");
        }
        let _ = writeln!(s, "  If (shared == 0)");
        let _ = writeln!(s, "    s() += b{ka}(i);");
        let _ = writeln!(s, "  EndIf");
        let _ = writeln!(s, "EndFor");
        let _ = writeln!(s, "Physical Surface(\"{name}\", {group}) = s();");
    }
    let _ = writeln!(s, "\n// Mesh options");
    let _ = writeln!(s, "Mesh.MeshSizeMax = {};", num(opt.size_mm));
    let _ = writeln!(s, "Mesh.MeshSizeFromPoints = 0;");
    let _ = writeln!(
        s,
        "Mesh.MeshSizeFromCurvature = {};",
        opt.curvature_elements
    );
    if !opt.tissue_size_mm.is_empty() {
        let mut fields = Vec::new();
        for (i, t) in model.tissues.iter().enumerate() {
            let h = opt
                .tissue_size_mm
                .get(t.name.as_str())
                .copied()
                .unwrap_or(opt.size_mm);
            let f = i + 1;
            let _ = writeln!(s, "Field[{f}] = Constant;");
            let _ = writeln!(s, "Field[{f}].VIn = {};", num(h));
            let _ = writeln!(s, "Field[{f}].VolumesList = {{v{f}}};");
            let _ = writeln!(s, "Field[{f}].IncludeBoundary = 1;");
            fields.push(f);
        }
        let m = n + 1;
        let _ = writeln!(s, "Field[{m}] = Min;");
        let _ = writeln!(s, "Field[{m}].FieldsList = {{1:{n}}};");
        let _ = writeln!(s, "Background Field = {m};");
        let hmax = opt
            .tissue_size_mm
            .values()
            .copied()
            .fold(opt.size_mm, f64::max);
        let _ = writeln!(s, "Mesh.MeshSizeMax = {};", num(hmax));
    }
    if let Some(a) = opt.algorithm_3d {
        let _ = writeln!(s, "Mesh.Algorithm3D = {a};");
    }
    if opt.optimize_netgen {
        let _ = writeln!(s, "Mesh.OptimizeNetgen = 1;");
    }
    if let Some(a) = opt.algorithm_2d {
        let _ = writeln!(s, "Mesh.Algorithm = {a};");
    }
    if opt.size_factor != 1.0 {
        let _ = writeln!(s, "Mesh.MeshSizeFactor = {};", num(opt.size_factor));
    }
    let _ = writeln!(s, "Mesh.ElementOrder = {};", opt.order);
    let _ = writeln!(s, "Mesh.MshFileVersion = 4.1;");
    let _ = writeln!(s, "Mesh.Binary = 0;");
    out.write_all(s.as_bytes())?;
    Ok(())
}

fn write_nurbs(out: &mut String, id: usize, ids: &[usize], c: &BSpline2) {
    let ids: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
    let knots: Vec<String> = c.knot_vector().iter().map(|&k| num(k)).collect();
    let _ = writeln!(
        out,
        "Nurbs({id}) = {{{}}} Knots {{{}}} Order {};",
        ids.join(", "),
        knots.join(", "),
        c.degree
    );
}

/// `a:b` ranges of sorted integers, comma separated (`1:4, 7, 9:10`).
fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if j > i {
            format!("{}:{}", v[i], v[j])
        } else {
            v[i].to_string()
        });
        i = j + 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use eyeforge_model::{schematic, SchematicEye};

    #[test]
    fn navarro_geo_has_every_group() {
        let m = schematic(SchematicEye::Navarro, None).unwrap();
        let mut opt = GeoOptions {
            size_mm: 1.0,
            order: 2,
            ..Default::default()
        };
        opt.tissue_size_mm.insert("cornea".into(), 0.2);
        let mut buf = Vec::new();
        write_geo(&m, &opt, &mut buf).unwrap();
        let g = String::from_utf8(buf).unwrap();
        assert!(g.contains("SetFactory(\"OpenCASCADE\");"));
        for t in &m.tissues {
            assert!(
                g.contains(&format!("Physical Volume(\"{}\"", t.name)),
                "{}",
                t.name
            );
        }
        for name in [
            "anterior_cornea",
            "outer_sclera",
            "cornea_aqueous",
            "lens_aqueous",
            "lens_vitreous",
            "cornea_sclera",
            "iris_aqueous",
        ] {
            assert!(
                g.contains(&format!("Physical Surface(\"{name}\"")),
                "{name}"
            );
        }
        let spline_chains = m
            .chains
            .iter()
            .filter(|c| c.kind == eyeforge_model::ChainKind::Spline)
            .count();
        assert_eq!(g.matches("Nurbs(").count(), spline_chains);
        assert!(g.contains("Mesh.ElementOrder = 2;"));
        assert!(g.contains("Field[1].VIn = 0.2;"));
        assert_eq!(ranges(&[1, 2, 3, 5, 7, 8]), "1:3, 5, 7:8");
    }

    #[test]
    fn bad_options_are_refused() {
        let m = schematic(SchematicEye::Navarro, None).unwrap();
        for opt in [
            GeoOptions {
                size_mm: 0.0,
                ..Default::default()
            },
            GeoOptions {
                size_mm: f64::NAN,
                ..Default::default()
            },
            GeoOptions {
                order: 3,
                ..Default::default()
            },
            GeoOptions {
                tissue_size_mm: [("retina".to_string(), 0.1)].into(),
                ..Default::default()
            },
            GeoOptions {
                tissue_size_mm: [("lens".to_string(), -1.0)].into(),
                ..Default::default()
            },
        ] {
            let mut buf = Vec::new();
            let e = write_geo(&m, &opt, &mut buf).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            assert!(buf.is_empty());
        }
    }
}
