//! TetGen (Si, "TetGen, a Delaunay-based quality tetrahedral mesh generator", ACM TOMS 41(2),
//! 2015) as an external program, for the side-by-side mesh benchmark (`eyeforge bench mesh`).
//!
//! TetGen is AGPL and is only ever run as a separate program (`EYEFORGE_TETGEN`, else
//! `tetgen` on `PATH`; Debian's `tetgen` package). It meshes eyeforge's own geometry: the
//! boundary surface of one of eyeforge's linear tetrahedral meshes (its outer surfaces and
//! every tissue interface, the faces whose two sides differ) written as a piecewise linear
//! complex (`.smesh`) with one region seed per tissue (the centroid of one of its
//! tetrahedra), meshed by `tetgen -pYq1.414/10 -a<volume> -A` (quality: radius-edge ratio
//! 1.414 and dihedral angles of at least 10°; the volume bound sets the element count) and
//! read back (`.1.node`, `.1.ele` with the region attribute) into an [`eyeforge_mesh::Mesh`],
//! so that the same quality report measures it.
//!
//! `-Y` keeps the boundary triangles as they are (no Steiner points on them), so that TetGen
//! meshes exactly eyeforge's discretised surfaces: allowed to split them, its quality bound
//! refined the fine rings of the thin layers of the Navarro eye at 1 mm to 5.3 million
//! tetrahedra in 3.6 minutes, for eyeforge's 958 000.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use eyeforge_mesh::{CellBlock, CellKind, Mesh};

use eyeforge_mesh::quality::quality;

use crate::error::{Error, Result};
use crate::mesh::{mesh_model, reference_volumes, MeshResult, MeshSpec};

/// The TetGen to run: `EYEFORGE_TETGEN`, else `tetgen` on `PATH`.
///
/// # Errors
/// [`Error::Usage`] saying how to install it.
pub fn find_tetgen() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("EYEFORGE_TETGEN") {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        return Err(Error::Usage(format!(
            "EYEFORGE_TETGEN={}: no such file",
            p.display()
        )));
    }
    std::env::var_os("PATH")
        .iter()
        .flat_map(std::env::split_paths)
        .map(|d| d.join("tetgen"))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Error::Usage(
                "tetgen not found: install it (apt install tetgen) or set EYEFORGE_TETGEN".into(),
            )
        })
}

/// A closed piecewise linear complex: the boundary triangles of a tetrahedral mesh and a seed
/// point per tissue.
#[derive(Clone, Debug, Default)]
pub struct Surface {
    /// Vertices (only those of the triangles).
    pub nodes: Vec<[f64; 3]>,
    /// Triangles (indices into `nodes`).
    pub triangles: Vec<[u32; 3]>,
    /// Per tissue index: a point inside it.
    pub seeds: Vec<(u16, [f64; 3])>,
}

/// The outer and interface triangles of the linear tetrahedra of `mesh` (faces in one element,
/// or in two of different tissues) and one seed per tissue.
pub fn boundary_surface(mesh: &Mesh) -> Surface {
    let mut faces: HashMap<[u32; 3], (u16, u8)> = HashMap::new();
    let mut seeds: Vec<Option<[f64; 3]>> = vec![None; mesh.tissues.len()];
    for blk in mesh.blocks.iter().filter(|b| b.kind() == CellKind::Tet4) {
        for (e, &t) in blk.tissue.iter().enumerate() {
            let el = blk.element(e);
            if seeds[t as usize].is_none() {
                let mut c = [0.0; 3];
                for &v in el {
                    for (ck, &x) in c.iter_mut().zip(&mesh.nodes[v as usize]) {
                        *ck += 0.25 * x;
                    }
                }
                seeds[t as usize] = Some(c);
            }
            for f in [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]] {
                let mut key = f.map(|i| el[i]);
                key.sort_unstable();
                let slot = faces.entry(key).or_insert((t, 0));
                if slot.0 != t {
                    // Shared by two tissues: an interface, whatever the count says after.
                    slot.1 = 2;
                    slot.0 = u16::MAX;
                } else {
                    slot.1 += 1;
                }
            }
        }
    }
    let mut index: HashMap<u32, u32> = HashMap::new();
    let mut out = Surface::default();
    let mut keys: Vec<([u32; 3], (u16, u8))> = faces
        .into_iter()
        .filter(|(_, (t, n))| *n == 1 || *t == u16::MAX)
        .collect();
    keys.sort_unstable();
    for (key, _) in keys {
        let tri = key.map(|v| {
            *index.entry(v).or_insert_with(|| {
                out.nodes.push(mesh.nodes[v as usize]);
                (out.nodes.len() - 1) as u32
            })
        });
        out.triangles.push(tri);
    }
    out.seeds = seeds
        .iter()
        .enumerate()
        .filter_map(|(t, s)| s.map(|p| (t as u16, p)))
        .collect();
    out
}

/// `surface` as a TetGen `.smesh` file: nodes, facets, no holes, the regions (attribute =
/// tissue index + 1, volume bound `max_volume`).
pub fn smesh(surface: &Surface, max_volume: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# eyeforge boundary surface: nodes, facets, holes, regions"
    );
    let _ = writeln!(s, "{} 3 0 0", surface.nodes.len());
    for (i, p) in surface.nodes.iter().enumerate() {
        let _ = writeln!(s, "{i} {:.17e} {:.17e} {:.17e}", p[0], p[1], p[2]);
    }
    let _ = writeln!(s, "{} 0", surface.triangles.len());
    for t in &surface.triangles {
        let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
    }
    let _ = writeln!(s, "0");
    let _ = writeln!(s, "{}", surface.seeds.len());
    for (i, (t, p)) in surface.seeds.iter().enumerate() {
        let _ = writeln!(
            s,
            "{i} {:.17e} {:.17e} {:.17e} {} {:.17e}",
            p[0],
            p[1],
            p[2],
            t + 1,
            max_volume
        );
    }
    s
}

/// The numbers of a TetGen output file, header first, comments dropped.
fn records(path: &Path) -> Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|w| {
                    w.parse::<f64>().map_err(|_| {
                        Error::io(path, std::io::Error::other(format!("not a number: {w}")))
                    })
                })
                .collect()
        })
        .collect()
}

/// Reads `<stem>.1.node` and `<stem>.1.ele` (region attribute = tissue index + 1) into a mesh
/// with `tissues`, every tetrahedron positively oriented.
///
/// # Errors
/// A file that is missing or not TetGen's format.
pub fn read_tetgen(stem: &Path, tissues: &[eyeforge_core::TissueName]) -> Result<Mesh> {
    let bad = |p: &Path, why: String| Error::io(p, std::io::Error::other(why));
    let node_path = stem.with_extension("1.node");
    let ele_path = stem.with_extension("1.ele");
    let nodes = records(&node_path)?;
    let ele = records(&ele_path)?;
    let (Some(nh), Some(eh)) = (nodes.first(), ele.first()) else {
        return Err(bad(&node_path, "empty".into()));
    };
    let nn = nh.first().copied().unwrap_or(0.0) as usize;
    let ne = eh.first().copied().unwrap_or(0.0) as usize;
    if nodes.len() != nn + 1 || ele.len() != ne + 1 || eh.get(1) != Some(&4.0) {
        return Err(bad(&ele_path, "counts do not match the header".into()));
    }
    let first = nodes.get(1).and_then(|r| r.first()).copied().unwrap_or(0.0) as usize;
    let mut mesh = Mesh {
        dim: 3,
        tissues: tissues.to_vec(),
        ..Default::default()
    };
    for r in &nodes[1..] {
        if r.len() < 4 {
            return Err(bad(
                &node_path,
                "a node has fewer than 3 coordinates".into(),
            ));
        }
        mesh.nodes.push([r[1], r[2], r[3]]);
    }
    let mut blk = CellBlock::new(CellKind::Tet4);
    for r in &ele[1..] {
        if r.len() < 6 {
            return Err(bad(
                &ele_path,
                "a tetrahedron has no region attribute (-A)".into(),
            ));
        }
        let mut t = [0u32; 4];
        for k in 0..4 {
            let v = (r[1 + k] as usize)
                .checked_sub(first)
                .filter(|&v| v < nn)
                .ok_or_else(|| bad(&ele_path, format!("node {} out of range", r[1 + k])))?;
            t[k] = v as u32;
        }
        let tissue = (r[5].round() as usize)
            .checked_sub(1)
            .filter(|&i| i < tissues.len())
            .ok_or_else(|| bad(&ele_path, format!("region {} is no tissue", r[5])))?;
        let p = |k: usize| mesh.nodes[t[k] as usize];
        let d = |q: [f64; 3]| [q[0] - p(0)[0], q[1] - p(0)[1], q[2] - p(0)[2]];
        let (u, v, w) = (d(p(1)), d(p(2)), d(p(3)));
        let det = u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
            + u[2] * (v[0] * w[1] - v[1] * w[0]);
        if det < 0.0 {
            t.swap(2, 3);
        }
        blk.conn.extend_from_slice(&t);
        blk.tissue.push(tissue as u16);
    }
    mesh.blocks.push(blk);
    Ok(mesh)
}

/// One TetGen run on `surface` in `dir`: the mesh and TetGen's wall time (the process,
/// reading and writing its files included).
///
/// # Errors
/// TetGen missing, failing or out of time, or unreadable output.
pub fn mesh_with_tetgen(
    surface: &Surface,
    tissues: &[eyeforge_core::TissueName],
    max_volume: f64,
    dir: &Path,
    timeout: Duration,
) -> Result<(Mesh, f64)> {
    let exe = find_tetgen()?;
    let stem = dir.join("surface");
    let input = stem.with_extension("smesh");
    std::fs::write(&input, smesh(surface, max_volume)).map_err(|e| Error::io(&input, e))?;
    let t0 = Instant::now();
    let mut child = Command::new(&exe)
        .arg(format!("-pYq1.414/10a{max_volume:e}AQF"))
        .arg(&input)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| Error::io(&exe, e))?;
    let status = crate::process::wait_or_kill(&mut child, "tetgen", &exe, t0, timeout)?;
    let seconds = t0.elapsed().as_secs_f64();
    if !status.success() {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        return Err(Error::Usage(format!(
            "tetgen {} failed ({status}): {}",
            exe.display(),
            err.lines().last().unwrap_or("")
        )));
    }
    Ok((read_tetgen(&stem, tissues)?, seconds))
}

/// TetGen on the boundary surface of eyeforge's own linear mesh of `model` at `spec`, with
/// volume bound `max_volume` (mm³), in `dir`, reported against the model's Pappus volumes
/// like eyeforge's meshes. `seconds_3d` is TetGen's wall time; eyeforge's mesh is not timed.
///
/// # Errors
/// A bad model or spec, TetGen missing or failing.
pub fn mesh_model_with_tetgen(
    model: &eyeforge_model::Model,
    spec: &MeshSpec,
    max_volume: f64,
    dir: &Path,
    timeout: Duration,
) -> Result<MeshResult> {
    let mut own_spec = spec.clone();
    own_spec.order = 1;
    own_spec.wedges = false;
    own_spec.dim = 3;
    let own = mesh_model(model, &own_spec)?;
    let surface = boundary_surface(&own.mesh);
    let (mesh, seconds) = mesh_with_tetgen(&surface, &own.mesh.tissues, max_volume, dir, timeout)?;
    let report = quality(&mesh, Some(&reference_volumes(model, &own_spec)));
    Ok(MeshResult {
        mesh,
        report,
        seconds_2d: 0.0,
        seconds_3d: seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two unit tetrahedra of two tissues sharing a face: the surface has the 6 outer faces
    /// and the interface, 5 vertices and a seed in each.
    #[test]
    fn the_surface_keeps_outer_faces_and_interfaces() {
        let mut blk = CellBlock::new(CellKind::Tet4);
        blk.conn = vec![0, 1, 2, 3, 0, 2, 1, 4];
        blk.tissue = vec![0, 1];
        let mesh = Mesh {
            dim: 3,
            nodes: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
            ],
            blocks: vec![blk],
            tissues: vec!["a".into(), "b".into()],
            ..Default::default()
        };
        let s = boundary_surface(&mesh);
        assert_eq!(s.nodes.len(), 5);
        assert_eq!(s.triangles.len(), 7);
        assert_eq!(s.seeds.len(), 2);
        let text = smesh(&s, 0.5);
        assert!(text.contains("\n7 0\n"), "{text}");
        // The same two tissues as a single one: the shared face is interior.
        let mut one = mesh.clone();
        one.blocks[0].tissue = vec![0, 0];
        assert_eq!(boundary_surface(&one).triangles.len(), 6);
    }

    #[test]
    fn tetgen_output_is_read_with_regions_and_orientation() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("surface");
        std::fs::write(
            stem.with_extension("1.node"),
            "4 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n# done\n",
        )
        .unwrap();
        std::fs::write(stem.with_extension("1.ele"), "1 4 1\n1 1 3 2 4 2\n").unwrap();
        let m = read_tetgen(&stem, &["a".into(), "b".into()]).unwrap();
        assert_eq!(m.blocks[0].tissue, vec![1]);
        let q = eyeforge_mesh::quality::quality(&m, None);
        assert_eq!(q.total.inverted, 0);
        assert!((q.total.volume_mm3 - 1.0 / 6.0).abs() < 1e-12);
        std::fs::write(stem.with_extension("1.ele"), "1 4 1\n1 1 3 2 9 2\n").unwrap();
        assert!(read_tetgen(&stem, &["a".into(), "b".into()]).is_err());
    }
}
