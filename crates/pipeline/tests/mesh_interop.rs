//! Interop: eyeforge's mesh exports read back by meshio and gmsh's Python API
//! (interop/check_mesh.py in the interop venv, see interop/README.md). Counts must equal
//! eyeforge's report, gmsh's Jacobians must be positive, per-tissue volumes of linear 3D
//! meshes within 1 % of the model's Pappus volumes.

use std::path::{Path, PathBuf};
use std::process::Command;

use eyeforge_pipeline::mesh::{run_file, MeshSpec, Mesher};
use eyeforge_pipeline::model::{schematic, SchematicEye};
use eyeforge_pipeline::output::OutputRules;
use serde_json::Value;

fn python() -> Option<PathBuf> {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let p = std::env::var_os("EYEFORGE_INTEROP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| ws.join("interop/.venv/bin/python"));
    if p.exists() {
        return Some(p);
    }
    if std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() == Ok("1") {
        panic!(
            "interop python {} not found (run interop/setup.sh)",
            p.display()
        );
    }
    eprintln!(
        "skipped: no interop python at {} (run interop/setup.sh)",
        p.display()
    );
    None
}

fn check(py: &Path, dir: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../interop/check_mesh.py");
    let o = Command::new(py)
        .arg(&script)
        .arg(dir)
        .output()
        .expect("run python");
    assert!(
        o.status.success(),
        "check_mesh.py failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("json from check_mesh.py")
}

#[test]
fn meshio_and_gmsh_read_every_export() {
    let Some(py) = python() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let model = schematic(SchematicEye::Navarro, None).unwrap();
    let model_path = tmp.path().join("model.json");
    std::fs::write(&model_path, serde_json::to_vec(&model).unwrap()).unwrap();
    let cases = [
        (
            "tet1",
            MeshSpec {
                size: 1.5,
                sector_deg: 90.0,
                ..Default::default()
            },
        ),
        (
            "tet2",
            MeshSpec {
                size: 2.0,
                order: 2,
                sector_deg: 60.0,
                ..Default::default()
            },
        ),
        (
            "wedge",
            MeshSpec {
                size: 1.5,
                wedges: true,
                sector_deg: 90.0,
                ..Default::default()
            },
        ),
        (
            "wedge2",
            MeshSpec {
                size: 2.0,
                order: 2,
                wedges: true,
                sector_deg: 60.0,
                ..Default::default()
            },
        ),
        (
            "tet_sector",
            MeshSpec {
                size: 1.5,
                sector_deg: 30.0,
                msh_version: "2.2".into(),
                ..Default::default()
            },
        ),
        (
            "ax1",
            MeshSpec {
                size: 0.5,
                dim: 2,
                ..Default::default()
            },
        ),
        (
            "ax2",
            MeshSpec {
                size: 0.5,
                dim: 2,
                order: 2,
                msh_version: "2.2".into(),
                ..Default::default()
            },
        ),
    ];
    // The same checks on Gmsh's unstructured tetrahedra read back by eyeforge (the pip gmsh
    // of the interop venv), one thin layer so that the run stays short.
    let gmsh = py.with_file_name("gmsh");
    let mut cases = cases.to_vec();
    if gmsh.is_file() {
        cases.push((
            "gmsh",
            MeshSpec {
                size: 1.5,
                layers: 1,
                mesher: Mesher::Gmsh,
                gmsh: Some(gmsh),
                ..Default::default()
            },
        ));
    } else if std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() == Ok("1") {
        panic!("no gmsh next to {}", py.display());
    }
    for (name, spec) in cases {
        let dir = tmp.path().join(name);
        let out = run_file(&model_path, &dir, &spec, &OutputRules::new("mesh")).unwrap();
        let mesh = &out.result.mesh;
        let report = &out.result.report;
        let v = check(&py, &dir);
        let readers = if spec.dim == 3 {
            vec![
                "meshio_msh",
                "meshio_vtu",
                "meshio_inp",
                "gmsh_msh",
                "feb_xml",
            ]
        } else {
            vec!["meshio_msh", "meshio_vtu", "meshio_inp", "gmsh_msh"]
        };
        for r in &readers {
            let x = &v[*r];
            assert!(x.get("error").is_none(), "{name} {r}: {}", x["error"]);
            assert_eq!(
                x["nodes"].as_u64(),
                Some(mesh.nodes.len() as u64),
                "{name} {r} nodes"
            );
            assert_eq!(
                x["elements"].as_u64(),
                Some(mesh.num_elements() as u64),
                "{name} {r} elements"
            );
        }
        for r in ["meshio_msh", "meshio_vtu", "meshio_inp"] {
            for t in &report.tissues {
                assert_eq!(
                    v[r]["tissue_elements"][&t.name].as_u64(),
                    Some(t.elements as u64),
                    "{name} {r} {}",
                    t.name
                );
            }
            assert!(
                v[r]["min_measure"].as_f64().unwrap() > 0.0,
                "{name} {r}: inverted element"
            );
        }
        let gm = &v["gmsh_msh"];
        assert!(
            gm["min_det_jacobian"].as_f64().unwrap() > 0.0,
            "{name}: gmsh Jacobian"
        );
        for t in &report.tissues {
            assert_eq!(
                gm["physical"][&t.name]["elements"].as_u64(),
                Some(t.elements as u64)
            );
            assert_eq!(
                gm["physical"][&t.name]["dim"].as_u64(),
                Some(spec.dim as u64)
            );
        }
        for b in mesh.boundaries.iter().filter(|b| !b.faces.is_empty()) {
            assert_eq!(
                gm["physical"][&b.name]["elements"].as_u64(),
                Some(b.faces.len() as u64),
                "{name}: boundary {}",
                b.name
            );
        }
        for must in [
            "anterior_cornea",
            "outer_sclera",
            "cornea_aqueous",
            "lens_aqueous",
            "lens_vitreous",
        ] {
            assert!(
                gm["physical"].get(must).is_some(),
                "{name}: no physical group {must}"
            );
        }
        if spec.dim == 3 {
            let feb = &v["feb_xml"];
            assert_eq!(feb["version"], "4.0");
            for b in mesh.boundaries.iter().filter(|b| !b.faces.is_empty()) {
                assert_eq!(
                    feb["surfaces"][&b.name].as_u64(),
                    Some(b.faces.len() as u64)
                );
            }
            assert!(feb["domains"].as_array().unwrap().len() >= model.tissues.len());
            for b in &mesh.boundaries {
                assert_eq!(
                    feb["nodesets"][&b.name].as_u64(),
                    Some(b.nodes.len() as u64),
                    "{name}: feb NodeSet {}",
                    b.name
                );
            }
        }
        if spec.dim == 3 && spec.order == 1 {
            // Volumes as the readers compute them, against the model's Pappus volumes.
            for r in ["meshio_msh", "meshio_vtu"] {
                for t in &model.tissues {
                    let got = v[r]["tissue_measure"][t.name.as_str()].as_f64().unwrap();
                    if spec.mesher == Mesher::Gmsh {
                        // Gmsh's own sizing decides how close it gets to the Pappus volume
                        // (the bench reports it); here the readers must see the volumes
                        // eyeforge's report gives for the mesh it read back.
                        let want = report.tissues.iter().find(|q| q.name == t.name).unwrap();
                        assert!(
                            ((got - want.volume_mm3) / want.volume_mm3).abs() < 1e-6,
                            "{name} {r} {}: {got} vs {}",
                            t.name,
                            want.volume_mm3
                        );
                        continue;
                    }
                    let want = t.volume_mm3 * spec.sector_deg / 360.0;
                    assert!(
                        ((got - want) / want).abs() < 0.01,
                        "{name} {r} {}: {got} vs {want}",
                        t.name
                    );
                }
            }
        }
    }
}
