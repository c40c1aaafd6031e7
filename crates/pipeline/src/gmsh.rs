//! `eyeforge mesh --mesher gmsh`: unstructured tetrahedra from the external Gmsh program on
//! eyeforge's .geo ([`eyeforge_cad::write_geo`]: exact spline profiles, revolution, boolean
//! fragments, one physical volume per tissue), read back into an [`eyeforge_mesh::Mesh`] so
//! that the quality report, the boundary sets and every writer are the ones of eyeforge's own
//! meshes.
//!
//! Gmsh is GPL and is only ever run as a separate program ([`eyeforge_cad::GmshCommand`]:
//! `EYEFORGE_GMSH`, else `gmsh` on `PATH`).

use eyeforge_core::Tissue;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use eyeforge_cad::{run_gmsh, write_geo, GeoOptions, GmshCommand, MshMesh, RunOptions};
use eyeforge_mesh::adjacency::boundaries_from_adjacency;
use eyeforge_mesh::quality::quality;
use eyeforge_mesh::{CellBlock, CellKind, Mesh, MeshError};
use eyeforge_model::Model;

use crate::error::{Error, Result};
use crate::mesh::{reference_volumes, MeshResult, MeshSpec};

/// The Gmsh to run: `path` when given, else `EYEFORGE_GMSH`, else `gmsh` on `PATH`.
///
/// # Errors
/// [`Error::Cad`] saying how to install it.
pub fn find_gmsh(path: Option<&Path>) -> Result<GmshCommand> {
    match path {
        Some(p) => GmshCommand::at(p),
        None => GmshCommand::find(),
    }
    .map_err(|e| Error::cad("--mesher gmsh", e))
}

/// Tissues given `layers` elements through their thickness, as in the 2D mesher.
const THIN: [Tissue; 3] = [Tissue::Cornea, Tissue::Sclera, Tissue::Iris];

/// Global size divisors of the curved tissues for Gmsh (see [`geo_options`]).
const CURVED: [(Tissue, f64); 3] = [
    (Tissue::Lens, 2.5),
    (Tissue::CiliaryBody, 4.0),
    (Tissue::Iris, 4.0),
];

/// Elements per 2π radius of curvature asked of Gmsh (`Mesh.MeshSizeFromCurvature`): off.
/// At 20, Gmsh's curvature of the surfaces of revolution put 2.8 million triangles on the
/// demo model at 1 mm (226 000 without) and took 3 minutes for the surfaces alone; the
/// curved tissues get their own sizes instead ([`geo_options`]).
pub const CURVATURE_ELEMENTS: u32 = 0;

/// The .geo options for `spec`: its global and per-tissue sizes, and for the thin tissues
/// (cornea, sclera, iris) at most their mean thickness `2A/P` (area over half the perimeter
/// of the meridional region) divided by `spec.layers`, so Gmsh also puts about `layers`
/// elements through them; the lens, ciliary body and iris finer for their curved outlines;
/// every size times `spec.gmsh_size_factor` (`Mesh.MeshSizeFactor`, for equal element counts
/// in the benchmark). Returns the options and a note per size the thin-layer rule set.
pub fn geo_options(model: &Model, spec: &MeshSpec) -> (GeoOptions, Vec<String>) {
    let mut sizes: BTreeMap<String, f64> = spec.tissue_size.iter().cloned().collect();
    let mut notes = Vec::new();
    for t in &model.tissues {
        if !t.name.known().is_some_and(|n| THIN.contains(&n)) {
            continue;
        }
        let n = t.region.len();
        let perimeter: f64 = (0..n)
            .map(|i| (t.region[(i + 1) % n] - t.region[i]).norm())
            .sum();
        if perimeter <= 0.0 {
            continue;
        }
        let thickness = 2.0 * t.area_mm2 / perimeter;
        let h = thickness / spec.layers.max(1) as f64;
        let current = sizes.get(t.name.as_str()).copied().unwrap_or(spec.size);
        if h < current {
            sizes.insert(t.name.to_string(), h);
            notes.push(format!(
                "gmsh: {} meshed at {h:.3} mm ({} layers through its mean thickness {thickness:.3} mm)",
                t.name, spec.layers
            ));
        }
    }
    // Tissues with a strongly curved outline whose linear tetrahedra lose volume at the
    // global size: the lens's rounded equator and the tapering ciliary body and iris tips
    // (factors from the gmsh interop test of the .geo, crates/cad/tests/interop_gmsh.rs,
    // which brings every tissue within 0.31 % of its Pappus volume).
    for (tissue, f) in CURVED {
        let name = tissue.name();
        if model.tissue(name).is_none() || spec.tissue_size.iter().any(|(t, _)| t == name) {
            continue;
        }
        let h = spec.size / f;
        if h < sizes.get(name).copied().unwrap_or(spec.size) {
            sizes.insert(name.to_string(), h);
            notes.push(format!(
                "gmsh: {name} meshed at {h:.3} mm (global size / {f} for its curved outline)"
            ));
        }
    }
    let opt = GeoOptions {
        size_mm: spec.size,
        tissue_size_mm: sizes,
        order: spec.order as u8,
        curvature_elements: CURVATURE_ELEMENTS,
        size_factor: spec.gmsh_size_factor,
        ..Default::default()
    };
    (opt, notes)
}

/// A rough count of the tetrahedra Gmsh makes at these sizes: each tissue's volume over
/// that of a regular tetrahedron of its size (`h³/(6√2)`), times 1.5 for an unstructured
/// mesh. Used only to refuse a run far over the element limit before starting Gmsh.
pub fn estimate_tets(model: &Model, opt: &GeoOptions) -> f64 {
    model
        .tissues
        .iter()
        .map(|t| {
            let h = opt
                .tissue_size_mm
                .get(t.name.as_str())
                .copied()
                .unwrap_or(opt.size_mm)
                * opt.size_factor;
            1.5 * t.volume_mm3 / (h.powi(3) / (6.0 * 2f64.sqrt()))
        })
        .sum()
}

/// Converts a Gmsh tetrahedral mesh whose physical volumes are named after `model`'s tissues
/// into an [`eyeforge_mesh::Mesh`]: node order of 10-node tetrahedra permuted from Gmsh's
/// (mid-edges 01, 12, 20, 30, 23, 31) to eyeforge's (01, 12, 02, 03, 13, 23), every element
/// oriented positively, boundary sets from adjacency.
///
/// # Errors
/// [`MeshError::Internal`] when a tetrahedron has no physical volume or one that is not a
/// tissue of the model, or the mesh has no tetrahedra.
pub fn mesh_from_msh(model: &Model, m: &MshMesh) -> std::result::Result<Mesh, MeshError> {
    let tissues: Vec<eyeforge_core::TissueName> =
        model.tissues.iter().map(|t| t.name.clone()).collect();
    let map: Vec<Option<u16>> = m
        .volume_names
        .iter()
        .map(|n| tissues.iter().position(|t| t == n).map(|i| i as u16))
        .collect();
    if m.tets.is_empty() {
        return Err(MeshError::Internal("gmsh wrote no tetrahedra".into()));
    }
    let quadratic = !m.tets10.is_empty();
    let mut blk = CellBlock::new(if quadratic {
        CellKind::Tet10
    } else {
        CellKind::Tet4
    });
    for (i, t) in m.tets.iter().enumerate() {
        let tissue = m.tet_volume[i].and_then(|v| map[v]).ok_or_else(|| {
            MeshError::Internal(format!(
                "gmsh tetrahedron {i} is in no tissue's physical volume (volumes: {})",
                m.volume_names.join(", ")
            ))
        })?;
        let p = |k: usize| m.nodes[t[k]];
        let a = p(0);
        let d = |q: [f64; 3]| [q[0] - a[0], q[1] - a[1], q[2] - a[2]];
        let (u, v, w) = (d(p(1)), d(p(2)), d(p(3)));
        let det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]);
        let mut nodes: Vec<usize> = if quadratic {
            let g = m.tets10[i];
            vec![g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[9], g[8]]
        } else {
            t.to_vec()
        };
        if det < 0.0 {
            // Swap corners 1 and 2: edges 01 <-> 02 and 13 <-> 23 swap too.
            nodes.swap(1, 2);
            if quadratic {
                nodes.swap(4, 6);
                nodes.swap(8, 9);
            }
        }
        blk.conn.extend(nodes.iter().map(|&n| n as u32));
        blk.tissue.push(tissue);
    }
    let mut mesh = Mesh {
        dim: 3,
        nodes: m.nodes.clone(),
        blocks: vec![blk],
        tissues,
        boundaries: Vec::new(),
        warnings: Vec::new(),
    };
    mesh.boundaries = boundaries_from_adjacency(&mesh)?;
    let sets = eyeforge_mesh::sets::analysis_sets(&mesh);
    mesh.boundaries.extend(sets);
    Ok(mesh)
}

/// Meshes `model` with Gmsh in `dir` (which receives `mesh.geo`, the script Gmsh ran): checks
/// the element limit on [`estimate_tets`], runs Gmsh with `timeout`, converts and reports.
///
/// # Errors
/// Gmsh missing (the message says how to install it), failing or timing out; a mesh over the
/// limit ([`Error::Mesh`]); a bad model.
pub fn mesh_with_gmsh(
    model: &Model,
    model_path: &Path,
    spec: &MeshSpec,
    dir: &Path,
    timeout: Duration,
) -> Result<MeshResult> {
    spec.validate()?;
    let cmd = find_gmsh(spec.gmsh.as_deref())?;
    let (opt, notes) = geo_options(model, spec);
    let est = estimate_tets(model, &opt);
    if est > spec.max_elements as f64 {
        return Err(Error::mesh(
            model_path.display(),
            MeshError::TooLarge {
                estimate: est as u64,
                limit: spec.max_elements as u64,
            },
        ));
    }
    let geo = dir.join("mesh.geo");
    let cad = |e: eyeforge_cad::CadError| {
        // Gmsh missing, failing or out of time: the user fixes it (another gmsh, a coarser
        // size, a longer --gmsh-timeout), so exit 2. The .geo named in the error is in the
        // staging directory, which is removed: name the model instead.
        if let eyeforge_cad::CadError::GmshFailed {
            exe,
            status,
            last_lines,
            ..
        } = &e
        {
            return Error::Usage(format!(
                "{}: gmsh {} failed ({status}) on the model's .geo{}",
                model_path.display(),
                exe.display(),
                if last_lines.is_empty() {
                    String::new()
                } else {
                    format!(": {last_lines}")
                }
            ));
        }
        if e.is_bad_input() {
            Error::cad(model_path.display(), e)
        } else {
            Error::cad(geo.display(), e)
        }
    };
    let mut buf = Vec::new();
    write_geo(model, &opt, &mut buf).map_err(cad)?;
    std::fs::write(&geo, buf).map_err(|e| Error::io(&geo, e))?;
    let raw = dir.join("gmsh-raw.msh");
    let run = run_gmsh(
        &cmd,
        &geo,
        &raw,
        &RunOptions {
            timeout,
            threads: Some(1),
        },
    )
    .map_err(cad)?;
    let msh = eyeforge_cad::read_msh41_file(&raw).map_err(cad)?;
    let _ = std::fs::remove_file(&raw);
    let mut mesh = mesh_from_msh(model, &msh)
        .map_err(|e| Error::io(&geo, std::io::Error::other(e.to_string())))?;
    mesh.warnings = notes;
    if mesh.num_elements() > spec.max_elements {
        return Err(Error::mesh(
            model_path.display(),
            MeshError::TooLarge {
                estimate: mesh.num_elements() as u64,
                limit: spec.max_elements as u64,
            },
        ));
    }
    let report = quality(&mesh, Some(&reference_volumes(model, spec)));
    Ok(MeshResult {
        mesh,
        report,
        seconds_2d: 0.0,
        seconds_3d: run.wall_s,
    })
}
