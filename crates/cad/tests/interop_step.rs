//! The STEP export read by a real CAD kernel: gmsh's OpenCASCADE importer
//! (interop/step_volumes.py) finds one named volume per tissue, each within 0.5 % of the
//! tissue's Pappus volume (model.json) and within 2e-5 of the exact volume of the B-spline
//! profile; the geometry of the .geo script (built by gmsh, not meshed) gives the same.

mod common;

use eyeforge_cad::profile::tissue_profiles;
use eyeforge_model::{schematic, SchematicEye};

fn check(eye: SchematicEye) {
    check_model(schematic(eye, None).unwrap(), 5e-3);
}

/// `pappus_tol`: allowed relative difference from the model's Pappus volumes (of the sampled
/// regions).
fn check_model(m: eyeforge_model::Model, pappus_tol: f64) {
    let Some(py) = common::interop_python("STEP import by gmsh/OpenCASCADE") else {
        return;
    };
    let exact: Vec<f64> = tissue_profiles(&m)
        .unwrap()
        .iter()
        .map(|p| p.volume_mm3())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("eye.step");
    let mut f = std::fs::File::create(&path).unwrap();
    eyeforge_cad::write_step(&m, &mut f).unwrap();
    drop(f);
    let out = common::run_script(&py, "step_volumes.py", &[path.as_os_str()]);
    let vols = out["volumes"].as_array().unwrap();
    assert_eq!(vols.len(), m.tissues.len(), "{out}");
    assert!(out["log_errors"].as_array().unwrap().is_empty(), "{out}");
    println!(
        "{}: tissue, gmsh/OCC volume, Pappus, rel. error, exact spline volume, occ getMass",
        m.source
    );
    for (t, want) in m.tissues.iter().zip(&exact) {
        let v = vols
            .iter()
            .find(|v| v["name"].as_str().unwrap().rsplit('/').next() == Some(&t.name))
            .unwrap_or_else(|| panic!("no volume named {} in {out}", t.name));
        let got = v["volume"].as_f64().unwrap();
        let rel = (got - t.volume_mm3) / t.volume_mm3;
        println!(
            "  {:13} {got:12.5} {:12.5} {rel:+.2e} {want:12.5} {:12.5}",
            t.name,
            t.volume_mm3,
            v["occ_mass"].as_f64().unwrap()
        );
        assert!(
            rel.abs() < pappus_tol,
            "{}: {got} vs Pappus {}",
            t.name,
            t.volume_mm3
        );
        assert!(
            ((got - want) / want).abs() < 2e-5,
            "{}: {got} vs exact {want}",
            t.name
        );
        assert!(v["volume_spread"].as_f64().unwrap() < 1e-4, "{v}");
        assert_eq!(v["faces_without_orientation"].as_u64(), Some(0), "{v}");
    }
}

#[test]
fn navarro_step_volumes_in_opencascade() {
    check(SchematicEye::Navarro);
}

#[test]
fn gullstrand_step_volumes_in_opencascade() {
    check(SchematicEye::Gullstrand);
}

#[test]
fn polyline_chains_export_as_straight_faces() {
    // The fallback representation of image models: a chain kept as the polyline through its
    // feature points (one degree-1 B-spline face per segment).
    let mut m = schematic(SchematicEye::Navarro, None).unwrap();
    for c in m
        .chains
        .iter_mut()
        .filter(|c| c.left == "iris" || c.right == "iris")
    {
        c.kind = eyeforge_model::ChainKind::Polyline;
        c.spline = None;
    }
    // The regions still hold the spline samples, so only the exact profile volume is tight.
    check_model(m, 2e-2);
}

#[test]
fn geo_geometry_is_the_exact_profiles() {
    // gmsh builds the .geo's OpenCASCADE geometry (Nurbs profiles with the spline knots,
    // revolution, fragments): every physical volume's exact volume equals the B-spline
    // profile's, as for the STEP file.
    let Some(py) = common::interop_python("gmsh geometry of the .geo") else {
        return;
    };
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("eye.geo");
    let mut buf = Vec::new();
    eyeforge_cad::write_geo(&m, &eyeforge_cad::GeoOptions::default(), &mut buf).unwrap();
    std::fs::write(&path, buf).unwrap();
    let out = common::run_script(&py, "step_volumes.py", &[path.as_os_str()]);
    let vols = out["volumes"].as_array().unwrap();
    assert_eq!(vols.len(), m.tissues.len(), "{out}");
    for p in tissue_profiles(&m).unwrap() {
        let v = vols
            .iter()
            .find(|v| v["name"].as_str() == Some(&p.name))
            .unwrap_or_else(|| panic!("no physical volume {} in {out}", p.name));
        let got = v["volume"].as_f64().unwrap();
        let want = p.volume_mm3();
        println!("  {:13} .geo geometry {got:12.5} exact {want:12.5}", p.name);
        assert!(
            ((got - want) / want).abs() < 2e-5,
            "{}: {got} vs {want}",
            p.name
        );
        assert_eq!(v["faces_without_orientation"].as_u64(), Some(0), "{v}");
    }
}
