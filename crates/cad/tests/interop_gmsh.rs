//! gmsh meshes the .geo of a schematic eye: one physical volume per tissue, every tissue's
//! mesh volume within 1 % of its Pappus volume at a fine enough size, named boundary
//! surfaces present, every tetrahedron positive; our MSH 4.1 reader agrees with meshio.

mod common;

use std::path::PathBuf;

use eyeforge_cad::quality::{tet_quality, volumes_by_group};
use eyeforge_cad::{mesh_with_gmsh, GeoOptions, GmshCommand, RunOptions};
use eyeforge_model::{schematic, SchematicEye};

/// gmsh from EYEFORGE_GMSH, else the `gmsh` next to the interop python, else PATH; `None` (skipped) when absent
/// unless EYEFORGE_REQUIRE_INTEROP=1.
fn gmsh() -> Option<GmshCommand> {
    if std::env::var_os("EYEFORGE_GMSH").is_none() {
        // The pip gmsh next to the interop python (EYEFORGE_INTEROP_PYTHON or the venv's).
        let py = std::env::var_os("EYEFORGE_INTEROP_PYTHON")
            .map(PathBuf::from)
            .unwrap_or_else(|| common::workspace().join("interop/.venv/bin/python"));
        let venv = py.with_file_name("gmsh");
        if venv.is_file() {
            return GmshCommand::at(&venv).ok();
        }
    }
    match GmshCommand::find() {
        Ok(c) => Some(c),
        Err(e) => {
            if std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() == Ok("1") {
                panic!("{e} but EYEFORGE_REQUIRE_INTEROP=1");
            }
            println!("skipped: gmsh interop: {e}");
            None
        }
    }
}

#[test]
fn navarro_geo_meshes_with_one_volume_per_tissue() {
    let Some(cmd) = gmsh() else { return };
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let size: f64 = std::env::var("EYEFORGE_GMSH_TEST_SIZE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    let mut opt = GeoOptions {
        size_mm: size,
        // 20 elements per 2π radius of curvature: the rounded lens equator and the iris tips.
        curvature_elements: 20,
        ..Default::default()
    };
    // The thin tissues get finer elements (as the native mesher's thin-layer rule does).
    for t in ["cornea", "iris", "ciliary_body"] {
        opt.tissue_size_mm.insert(t.into(), size / 4.0);
    }
    // The lens equator is rounded to ~1 mm: linear tetrahedra need ~0.3 mm there for 1 %.
    opt.tissue_size_mm.insert("lens".into(), size / 2.5);
    let dir = tempfile::tempdir().unwrap();
    let (mesh, run) = mesh_with_gmsh(&m, &opt, &cmd, &RunOptions::default(), dir.path()).unwrap();
    println!(
        "gmsh wall {:.2} s, {} nodes, {} tets",
        run.wall_s,
        mesh.nodes.len(),
        mesh.tets.len()
    );
    let names: Vec<&str> = m.tissues.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(mesh.volume_names, names);
    assert!(mesh.tet_volume.iter().all(|g| g.is_some()));
    let vols = volumes_by_group(&mesh);
    let per = mesh.tets_per_volume();
    for (i, t) in m.tissues.iter().enumerate() {
        let rel = (vols[i] - t.volume_mm3) / t.volume_mm3;
        println!(
            "  {:13} tets {:7} volume {:10.4} Pappus {:10.4} rel {rel:+.3e}",
            t.name, per[i], vols[i], t.volume_mm3
        );
        assert!(per[i] > 0, "{}", t.name);
        assert!(
            rel.abs() < 0.01,
            "{}: {} vs {}",
            t.name,
            vols[i],
            t.volume_mm3
        );
    }
    let q = tet_quality(&mesh, |_| true);
    println!("  quality: {q:?}");
    assert!(q.min_volume > 0.0, "inverted tetrahedron: {q:?}");
    for s in [
        "anterior_cornea",
        "outer_sclera",
        "cornea_aqueous",
        "lens_aqueous",
        "lens_vitreous",
        "iris_aqueous",
        "aqueous_vitreous",
    ] {
        let tris = mesh.surfaces.get(s).map_or(0, |v| v.len());
        println!("  surface {s}: {tris} triangles");
        assert!(tris > 0, "no triangles in {s}");
    }
    // meshio reads the same file with the same counts.
    if let Some(py) = common::interop_python("meshio read of the gmsh mesh") {
        let msh: PathBuf = dir.path().join("eye.msh");
        let out = common::run_script(&py, "msh_counts.py", &[msh.as_os_str()]);
        assert_eq!(
            out["points"].as_u64().unwrap() as usize,
            mesh.nodes.len(),
            "{out}"
        );
        assert_eq!(
            out["tetra"].as_u64().unwrap() as usize,
            mesh.tets.len(),
            "{out}"
        );
    }
}

#[test]
fn quadratic_gmsh_mesh_reads_back() {
    let Some(cmd) = gmsh() else { return };
    let m = schematic(SchematicEye::Gullstrand, None).unwrap();
    let opt = GeoOptions {
        size_mm: 1.5,
        order: 2,
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = mesh_with_gmsh(&m, &opt, &cmd, &RunOptions::default(), dir.path()).unwrap();
    assert_eq!(mesh.tets10.len(), mesh.tets.len());
    assert_eq!(mesh.volume_names.len(), m.tissues.len());
    let vols = volumes_by_group(&mesh);
    for (i, t) in m.tissues.iter().enumerate() {
        let rel = (vols[i] - t.volume_mm3) / t.volume_mm3;
        println!(
            "  {:13} quadratic volume {:10.4} Pappus {:10.4} rel {rel:+.3e}",
            t.name, vols[i], t.volume_mm3
        );
        // Curved 10-node elements: within 2 % even at 1 mm (the 0.05 mm ciliary tail is the
        // worst), the total within 0.1 %.
        assert!(
            rel.abs() < 0.02,
            "{}: {} vs {}",
            t.name,
            vols[i],
            t.volume_mm3
        );
    }
    let total: f64 = vols.iter().sum();
    let want: f64 = m.tissues.iter().map(|t| t.volume_mm3).sum();
    assert!(((total - want) / want).abs() < 1e-3, "{total} vs {want}");
}
