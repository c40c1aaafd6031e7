//! The model stage on *segmented* contours (eyeforge's own DRLSE output on phantoms), saved as
//! small golden files in `tests/data/` (polylines simplified to 0.1 px and rounded to 0.1 px),
//! with the phantom's true axis.
//!
//! Each of these failed before the robustness fixes of the model stage:
//! - `segmented_cryosection_10`: the iris touches the lens, so the anterior chamber was cut
//!   off from the cavity, merged into the wall as a "detached fragment", and the limbus could
//!   not split the wall ("sclera lies entirely inside it (a hole)"); the PCA axis was 2° off.
//! - `segmented_cryosection_2`: the same cut; once reconnected, the aqueous boundary folded
//!   where the lens and iris curves overlap ("aqueous … not a simple polygon").
//! - `segmented_histology_2` (simplified to 0.02 px only): `globe_inner` has a 4-point speck
//!   contour besides the wall, which intersects itself once rounded ("contour 1 intersects
//!   itself"; specks are ignored now). On the full-precision demo contours the inner sclera
//!   boundary also folded near the ciliary body even as a feature polyline (fixed by the
//!   raster-boundary fallback); this rounded golden does not reproduce that fold.
//! - `segmented_histology_4`: the `mean` half profile of `globe_inner` folded into a small
//!   loop ("half profile intersects itself"); the PCA axis was 1.2° off.
//! - `segmented_histology_18` (simplified to 0.02 px and rounded to 0.01 px only, coarser does
//!   not reproduce it; wall damage, the pupil margin refined on grey): the iris's root does not
//!   reach the wall and its tip rests on the lens; the bridge that attaches the iris closed the
//!   chamber angle, so the anterior chamber was cut off, merged into the wall as an 11 mm²
//!   "detached fragment", and the limbus could not split the wall ("sclera lies entirely
//!   inside it (a hole)"). The cavity is now reconnected after the bridge.

use std::collections::BTreeMap;

use eyeforge_core::{Point2, StructureName, Vector2};
use eyeforge_model::{build, ModelSpec};
use serde_json::Value;

struct Case {
    circumference_mm: Option<f64>,
    contours: BTreeMap<StructureName, Vec<Vec<Point2>>>,
    axis_point: Point2,
    axis_dir: Vector2,
    apex: Point2,
    pole: Point2,
}

fn load(name: &str) -> Case {
    let path = format!("{}/tests/data/{name}.json", env!("CARGO_MANIFEST_DIR"));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let pt = |q: &Value| Point2::new(q[0].as_f64().unwrap(), q[1].as_f64().unwrap());
    let contours = v["contours"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, polys)| {
            let polys = polys
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p.as_array().unwrap().iter().map(pt).collect())
                .collect();
            (StructureName::from(k.as_str()), polys)
        })
        .collect();
    let ax = &v["truth_axis"];
    Case {
        circumference_mm: v["circumference_mm"].as_f64(),
        contours,
        axis_point: pt(&ax["point"]),
        axis_dir: {
            let d = pt(&ax["direction"]);
            Vector2::new(d.x, d.y)
        },
        apex: pt(&v["truth_anterior_apex_px"]),
        pole: pt(&v["truth_posterior_pole_px"]),
    }
}

fn check(name: &str) {
    let c = load(name);
    let mut spec = ModelSpec::default();
    if let Some(cm) = c.circumference_mm {
        spec.scale.circumference_mm = cm; // as the demo: π × the phantom's equatorial diameter
    }
    let m =
        build(&c.contours, &spec).unwrap_or_else(|e| panic!("{name}: the model stage failed: {e}"));
    let names: Vec<&str> = m.tissues.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        eyeforge_model::TISSUES.to_vec(),
        "{name}: every tissue is assembled"
    );
    let ax = m.frame.axis.as_ref().unwrap();
    let d = Vector2::new(ax.direction[0], ax.direction[1]);
    let angle = d
        .perp(&c.axis_dir)
        .atan2(d.dot(&c.axis_dir))
        .abs()
        .to_degrees();
    let p0 = Point2::new(ax.point[0], ax.point[1]);
    let n = Vector2::new(-d.y, d.x);
    let off = ((c.apex - p0).dot(&n).abs()).max((c.pole - p0).dot(&n).abs());
    let _ = c.axis_point;
    println!(
        "{name}: axis {angle:.4}° off, offset {off:.3} px, asymmetry {:?} mm; warnings: {:#?}",
        m.asymmetry_mm, m.warnings
    );
    assert!(angle <= 0.5, "{name}: axis angle error {angle}° > 0.5°");
    assert!(off <= 1.0, "{name}: axis offset {off} px > 1 px");
    for t in &m.tissues {
        assert!(t.volume_mm3 > 0.0, "{name}: {} has a volume", t.name);
    }
    // Without building the tissues, the same frame and limbus as the model's.
    let (frame, limbus) = eyeforge_model::frame_and_limbus(&c.contours, &spec).unwrap();
    assert_eq!(Some(frame.px_per_mm), m.frame.px_per_mm, "{name}: scale");
    assert_eq!(limbus, m.limbus, "{name}: limbus");
    let apex = m.frame.apex_px.unwrap();
    let at_apex = frame.to_model(Point2::new(apex[0], apex[1]));
    assert!(at_apex.coords.norm() < 1e-9, "{name}: apex at {at_apex}");
    let dir = frame.axis.direction;
    assert!(
        (dir.x - ax.direction[0]).abs() < 1e-12 && (dir.y - ax.direction[1]).abs() < 1e-12,
        "{name}: axis direction {dir} against {:?}",
        ax.direction
    );
}

#[test]
fn segmented_cryosection_10_assembles_with_the_right_axis() {
    check("segmented_cryosection_10");
}

#[test]
fn segmented_histology_4_assembles_with_the_right_axis() {
    check("segmented_histology_4");
}

#[test]
fn segmented_cryosection_2_assembles_with_the_right_axis() {
    check("segmented_cryosection_2");
}

#[test]
fn segmented_histology_18_assembles_with_the_right_axis() {
    check("segmented_histology_18");
}

#[test]
fn segmented_histology_2_assembles_with_the_right_axis() {
    check("segmented_histology_2");
}

/// The symmetry search never ends with a larger mirror residual than the paper's PCA axis,
/// and the `[axis]` options still work on segmented contours.
#[test]
fn symmetry_search_never_worsens_the_residual_and_axis_options_work() {
    use eyeforge_model::Weighting;
    let c = load("segmented_histology_4");
    let angle = |m: &eyeforge_model::Model| {
        let ax = m.frame.axis.as_ref().unwrap();
        let d = Vector2::new(ax.direction[0], ax.direction[1]);
        d.perp(&c.axis_dir)
            .atan2(d.dot(&c.axis_dir))
            .abs()
            .to_degrees()
    };
    let default = build(&c.contours, &ModelSpec::default()).unwrap();
    for w in [
        Weighting::EqualStructures,
        Weighting::ArcLength,
        Weighting::Points,
    ] {
        let mut spec = ModelSpec::default();
        spec.axis.weighting = w;
        let searched = build(&c.contours, &spec).unwrap();
        spec.axis.refine_symmetry = false;
        let pca = build(&c.contours, &spec).unwrap();
        assert!(
            searched.asymmetry_mm.unwrap() <= pca.asymmetry_mm.unwrap() + 1e-12,
            "{w:?}: symmetry search residual {:?} > PCA {:?}",
            searched.asymmetry_mm,
            pca.asymmetry_mm
        );
        assert!(angle(&searched) <= 0.5, "{w:?}: {}°", angle(&searched));
        assert!(!pca.frame.axis.as_ref().unwrap().method.contains("symmetry"));
    }
    // The PCA alone on the anisotropic structures (the documented advice without the search).
    let mut spec = ModelSpec::default();
    spec.axis.refine_symmetry = false;
    spec.axis.structures = vec!["lens".into(), "iris".into()];
    let m = build(&c.contours, &spec).unwrap();
    assert!(angle(&m) <= 0.5, "lens + iris PCA: {}°", angle(&m));
    assert!(angle(&default) <= 0.05, "default: {}°", angle(&default));
}
