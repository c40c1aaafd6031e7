//! The demo model (built from the default phantom's segmentation, not a schematic eye):
//! its mesh converges — as the element size shrinks, every tissue's mesh volume approaches
//! the model's exact Pappus volume, in the axisymmetric section (the Pappus volume of the
//! triangles) and in the revolved 3D mesh — and its STEP export read by gmsh's OpenCASCADE
//! kernel has one volume per tissue, each within 0.5 % of the Pappus volume (issue 4, §5).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use eyeforge_pipeline::demo::{run_demo_with, DemoOptions};
use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::mesh::{mesh_model, run_file, MeshFormat, MeshSpec};
use eyeforge_pipeline::model::Model;
use eyeforge_pipeline::output::OutputRules;
use eyeforge_pipeline::phantom_gen::PhantomParams;

fn demo_model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("demo");
        let report = run_demo_with(
            &PhantomParams::default(),
            &out,
            &DemoOptions::default(),
            &mut |_| Control::Continue,
        )
        .unwrap();
        report.model.expect("the demo builds its model").model
    })
}

#[test]
fn demo_model_step_volumes_in_opencascade() {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = std::env::var_os("EYEFORGE_INTEROP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| ws.join("interop/.venv/bin/python"));
    if !py.exists() {
        assert!(
            std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() != Ok("1"),
            "no interop python at {}",
            py.display()
        );
        println!(
            "skipped: no interop python at {} (run interop/setup.sh)",
            py.display()
        );
        return;
    }
    let model = demo_model();
    let tmp = tempfile::tempdir().unwrap();
    let model_path = tmp.path().join("model.json");
    std::fs::write(&model_path, serde_json::to_vec(model).unwrap()).unwrap();
    let spec = MeshSpec {
        formats: Some(vec![MeshFormat::Step]),
        size: 2.0,
        ..Default::default()
    };
    let out = run_file(
        &model_path,
        &tmp.path().join("m"),
        &spec,
        &OutputRules::new("mesh"),
    )
    .unwrap();
    assert!(out.files.contains(&"model.step".to_string()));
    let o = Command::new(&py)
        .arg(ws.join("interop/step_volumes.py"))
        .arg(out.dir.join("model.step"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let vols = v["volumes"].as_array().unwrap();
    assert_eq!(vols.len(), model.tissues.len(), "{v}");
    for t in &model.tissues {
        let got = vols
            .iter()
            .find(|x| x["name"].as_str().unwrap().rsplit('/').next() == Some(&t.name))
            .unwrap_or_else(|| panic!("no volume named {} in {v}", t.name))["volume"]
            .as_f64()
            .unwrap();
        let rel = (got - t.volume_mm3) / t.volume_mm3;
        println!(
            "{:13} OCC {got:12.5} Pappus {:12.5} {rel:+.2e}",
            t.name, t.volume_mm3
        );
        assert!(
            rel.abs() < 5e-3,
            "{}: {got} vs Pappus {}",
            t.name,
            t.volume_mm3
        );
    }
}

#[test]
fn demo_model_mesh_volumes_converge_to_pappus() {
    let model = demo_model();
    for (dim, sizes) in [(2usize, [1.0, 0.5, 0.25]), (3, [1.0, 0.6, 0.35])] {
        let mut errors: Vec<Vec<(String, f64)>> = Vec::new();
        for size in sizes {
            let spec = MeshSpec {
                size,
                dim,
                ..Default::default()
            };
            let r = mesh_model(model, &spec).unwrap();
            let e: Vec<(String, f64)> = r
                .report
                .tissues
                .iter()
                .map(|t| (t.name.clone(), t.volume_error.unwrap().abs()))
                .collect();
            println!("{dim}D size {size}: {e:?}");
            errors.push(e);
        }
        let coarse = &errors[0];
        let fine = &errors[errors.len() - 1];
        for (i, (name, e_fine)) in fine.iter().enumerate() {
            let e_coarse = coarse[i].1;
            // Approaches: the finest mesh is closer than the coarsest, or both are within
            // 0.1 % (signed errors of the 2D chords and the angular segments can cancel on
            // a coarse mesh), and close in absolute terms.
            assert!(
                *e_fine <= e_coarse.max(1e-3),
                "{dim}D {name}: |error| {e_fine:.2e} at {} mm vs {e_coarse:.2e} at {} mm",
                sizes[2],
                sizes[0]
            );
            assert!(
                *e_fine < 0.005,
                "{dim}D {name}: |error| {e_fine:.2e} at {} mm",
                sizes[2]
            );
        }
        // The largest error over tissues shrinks at every step.
        let worst: Vec<f64> = errors
            .iter()
            .map(|e| e.iter().map(|x| x.1).fold(0.0, f64::max))
            .collect();
        assert!(
            worst.windows(2).all(|w| w[1] <= w[0]),
            "{dim}D worst |error| per size {sizes:?}: {worst:?}"
        );
        // And so does the sum over tissues.
        let sum: Vec<f64> = errors.iter().map(|e| e.iter().map(|x| x.1).sum()).collect();
        assert!(
            sum.windows(2).all(|w| w[1] <= w[0]),
            "{dim}D sum of |error| per size {sizes:?}: {sum:?}"
        );
    }
}

/// The demo model's quadratic meshes have no inverted element, in 2D and in 3D tetrahedra and
/// wedges: at the sclera's indent (1 mm) and in the vitreous (0.5 mm) the true curve's
/// midpoint turned one small triangle inside out, and its mid-side nodes are pulled back
/// toward the chord until its Jacobian is positive.
#[test]
fn demo_model_quadratic_meshes_have_no_inverted_element() {
    let model = demo_model();
    for (dim, size, wedges) in [
        (2, 1.0, false),
        (2, 0.5, false),
        (3, 1.0, false),
        (3, 1.0, true),
    ] {
        let spec = MeshSpec {
            size,
            dim,
            order: 2,
            wedges,
            segments: Some(16),
            ..Default::default()
        };
        let r = mesh_model(model, &spec).unwrap();
        let t = &r.report.total;
        println!(
            "{dim}D {size} mm wedges {wedges}: {} elements, {} inverted, volume error {:.2e}",
            t.elements,
            t.inverted,
            t.volume_error.unwrap()
        );
        assert_eq!(t.inverted, 0, "{dim}D {size} mm wedges {wedges}");
        assert!(t.volume_error.unwrap().abs() < 2e-3);
    }
}
