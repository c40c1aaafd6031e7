//! Benchmark of gmsh meshing the model's .geo at several global sizes, with the quality of
//! what it returns, for the table that puts it next to eyeforge's own mesher.

use std::path::Path;

use eyeforge_cad::geo::GeoOptions;
use eyeforge_cad::gmsh::{mesh_with_gmsh, GmshCommand, RunOptions};
use eyeforge_cad::quality::{tet_quality, volumes_by_group};
use eyeforge_cad::CadError;
use eyeforge_pipeline::model::Model;

/// One row of [`bench_gmsh`].
#[derive(Clone, Debug, PartialEq)]
pub struct GmshBenchRow {
    /// Global element size, mm.
    pub size_mm: f64,
    /// Element order.
    pub order: u8,
    /// Median wall time of the gmsh process over the runs, s (geometry, 1D–3D meshing,
    /// optimisation, writing the MSH file).
    pub wall_s: f64,
    /// All wall times, s.
    pub wall_all_s: Vec<f64>,
    /// Median CPU time gmsh reports for itself, s (less sensitive to a busy machine).
    pub cpu_s: f64,
    /// Nodes.
    pub nodes: usize,
    /// Tetrahedra.
    pub tets: usize,
    /// Tetrahedra per second (`tets / wall_s`).
    pub tets_per_s: f64,
    /// Smallest dihedral angle, degrees (corner tetrahedra).
    pub min_dihedral_deg: f64,
    /// Largest dihedral angle, degrees.
    pub max_dihedral_deg: f64,
    /// Worst aspect ratio ([`eyeforge_cad::quality::tet_aspect_ratio`]).
    pub worst_aspect: f64,
    /// Smallest tetrahedron volume, mm³.
    pub min_tet_volume: f64,
    /// Largest relative difference of a tissue's mesh volume from its Pappus volume.
    pub max_volume_error: f64,
    /// Tetrahedra per tissue, in the model's order.
    pub tets_per_tissue: Vec<(String, usize)>,
    /// Per tissue: (name, tets, relative volume error, min dihedral °, worst aspect).
    pub per_tissue: Vec<TissueRow>,
}

/// Per-tissue figures of a [`GmshBenchRow`].
#[derive(Clone, Debug, PartialEq)]
pub struct TissueRow {
    /// Tissue name.
    pub name: String,
    /// Tetrahedra.
    pub tets: usize,
    /// (mesh volume − Pappus volume) / Pappus volume.
    pub volume_error: f64,
    /// Smallest dihedral angle, degrees.
    pub min_dihedral_deg: f64,
    /// Worst aspect ratio.
    pub worst_aspect: f64,
}

/// Meshes `model` with gmsh at each size (`repeats` runs each, the last one's mesh kept for
/// the quality figures), in `dir`.
///
/// # Errors
/// As [`mesh_with_gmsh`]; a physical volume missing for a tissue.
pub fn bench_gmsh(
    model: &Model,
    sizes: &[f64],
    order: u8,
    repeats: usize,
    cmd: &GmshCommand,
    run: &RunOptions,
    dir: &Path,
) -> Result<Vec<GmshBenchRow>, CadError> {
    let mut rows = Vec::new();
    for &size_mm in sizes {
        let opt = GeoOptions {
            size_mm,
            order,
            ..Default::default()
        };
        let mut walls = Vec::new();
        let mut cpus = Vec::new();
        let mut last = None;
        for _ in 0..repeats.max(1) {
            let (mesh, r) = mesh_with_gmsh(model, &opt, cmd, run, dir)?;
            walls.push(r.wall_s);
            cpus.push(r.reported_times().map_or(f64::NAN, |t| t.1));
            last = Some(mesh);
        }
        cpus.sort_by(f64::total_cmp);
        let cpu_s = cpus[cpus.len() / 2];
        let mesh = last.expect("at least one run");
        let mut sorted = walls.clone();
        sorted.sort_by(f64::total_cmp);
        let wall_s = sorted[sorted.len() / 2];
        let q = tet_quality(&mesh, |_| true);
        let vols = volumes_by_group(&mesh);
        let per = mesh.tets_per_volume();
        let mut max_err: f64 = 0.0;
        let mut tets_per_tissue = Vec::new();
        let mut per_tissue = Vec::new();
        for t in &model.tissues {
            let g = mesh
                .volume_names
                .iter()
                .position(|n| *n == t.name)
                .ok_or_else(|| CadError::Msh {
                    line: 0,
                    message: format!("no physical volume {}", t.name),
                })?;
            let rel = (vols[g] - t.volume_mm3) / t.volume_mm3;
            max_err = max_err.max(rel.abs());
            tets_per_tissue.push((t.name.to_string(), per[g]));
            let tq = tet_quality(&mesh, |i| mesh.tet_volume[i] == Some(g));
            per_tissue.push(TissueRow {
                name: t.name.to_string(),
                tets: per[g],
                volume_error: rel,
                min_dihedral_deg: tq.min_dihedral_deg,
                worst_aspect: tq.worst_aspect,
            });
        }
        rows.push(GmshBenchRow {
            size_mm,
            order,
            wall_s,
            wall_all_s: walls,
            cpu_s,
            nodes: mesh.nodes.len(),
            tets: mesh.tets.len(),
            tets_per_s: mesh.tets.len() as f64 / wall_s,
            min_dihedral_deg: q.min_dihedral_deg,
            max_dihedral_deg: q.max_dihedral_deg,
            worst_aspect: q.worst_aspect,
            min_tet_volume: q.min_volume,
            max_volume_error: max_err,
            tets_per_tissue,
            per_tissue,
        });
    }
    Ok(rows)
}

/// Per-tissue figures of the rows as a Markdown table.
pub fn bench_tissue_table(rows: &[GmshBenchRow]) -> String {
    let mut s = String::from(
        "| size mm | tissue | tets | vol. err | min dihedral ° | worst aspect |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        for t in &r.per_tissue {
            s.push_str(&format!(
                "| {} | {} | {} | {:+.2e} | {:.2} | {:.2} |\n",
                r.size_mm, t.name, t.tets, t.volume_error, t.min_dihedral_deg, t.worst_aspect
            ));
        }
    }
    s
}

/// The rows as a Markdown table.
pub fn bench_table(rows: &[GmshBenchRow]) -> String {
    let mut s = String::from(
        "| size mm | order | gmsh wall s (median) | gmsh CPU s | nodes | tets | tets/s (wall) | min dihedral ° | max dihedral ° | worst aspect | max vol. err |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} | {} | {} | {:.0} | {:.2} | {:.1} | {:.2} | {:.2e} |\n",
            r.size_mm,
            r.order,
            r.wall_s,
            r.cpu_s,
            r.nodes,
            r.tets,
            r.tets_per_s,
            r.min_dihedral_deg,
            r.max_dihedral_deg,
            r.worst_aspect,
            r.max_volume_error
        ));
    }
    s
}
