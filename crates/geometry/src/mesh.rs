//! Triangle meshes: measures, a closed-manifold check and STL / OBJ / PLY writers.
//!
//! Vertices are model-frame points in millimetres (`x = r cos θ`, `y = r sin θ`, `z` along the
//! axis) and triangles are counter-clockwise seen from outside (outward normals by the
//! right-hand rule), as [`revolve_region`](crate::revolve_region) builds them.

use std::io::{self, Write};

use eyeforge_core::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::GeometryError;

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<Point3>,
    /// Triangles as indices into `vertices`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Topology of a closed manifold mesh, from [`TriMesh::check_closed_manifold`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MeshTopology {
    /// Number of vertices `V`.
    pub vertices: usize,
    /// Number of (undirected) edges `E`.
    pub edges: usize,
    /// Number of triangles `F`.
    pub faces: usize,
    /// Euler characteristic `χ = V − E + F` (2 per sphere-like component, 0 per torus-like one).
    pub euler_characteristic: i64,
    /// Number of connected components.
    pub components: usize,
}

impl TriMesh {
    fn corners(&self, t: &[u32; 3]) -> Option<[Point3; 3]> {
        let g = |i: u32| self.vertices.get(i as usize).copied();
        Some([g(t[0])?, g(t[1])?, g(t[2])?])
    }

    /// Signed enclosed volume by the divergence theorem, `V = Σ v₀ · (v₁ × v₂) / 6` (vertices
    /// taken relative to the first vertex, for precision). Positive for a closed mesh with
    /// outward-oriented triangles; meaningless for an open mesh. Triangles with out-of-range
    /// indices are skipped.
    pub fn volume(&self) -> f64 {
        let Some(o) = self.vertices.first() else {
            return 0.0;
        };
        let mut acc = 0.0;
        for t in &self.triangles {
            if let Some([a, b, c]) = self.corners(t) {
                acc += (a - o).dot(&(b - o).cross(&(c - o)));
            }
        }
        acc / 6.0
    }

    /// Total triangle area `Σ |(v₁ − v₀) × (v₂ − v₀)| / 2`. Triangles with out-of-range indices are
    /// skipped.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .filter_map(|t| self.corners(t))
            .map(|[a, b, c]| 0.5 * (b - a).cross(&(c - a)).norm())
            .sum()
    }

    /// Checks that the mesh is a closed, consistently oriented 2-manifold: every index is in
    /// range, no triangle repeats a vertex, every edge is used exactly once in each direction
    /// (two triangles, opposite orientations), every vertex is used and its triangles form a
    /// single fan (no pinch points). Returns `V`, `E`, `F`, `χ = V − E + F` and the number of
    /// connected components.
    ///
    /// # Errors
    /// The first violation found, in triangle order.
    pub fn check_closed_manifold(&self) -> Result<MeshTopology, GeometryError> {
        let nv = self.vertices.len();
        for (k, t) in self.triangles.iter().enumerate() {
            for &v in t {
                if v as usize >= nv {
                    return Err(GeometryError::BadVertexIndex {
                        triangle: k,
                        vertex: v,
                        count: nv,
                    });
                }
            }
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return Err(GeometryError::DegenerateTriangle(k));
            }
        }
        // Directed edges as sorted u64 keys (a << 32 | b); counts by binary search.
        let key = |a: u32, b: u32| (a as u64) << 32 | b as u64;
        let mut directed: Vec<u64> = Vec::with_capacity(self.triangles.len() * 3);
        for t in &self.triangles {
            for e in 0..3 {
                directed.push(key(t[e], t[(e + 1) % 3]));
            }
        }
        directed.sort_unstable();
        let count = |k: u64| {
            let lo = directed.partition_point(|&x| x < k);
            directed[lo..].iter().take_while(|&&x| x == k).count()
        };
        let has_repeat = directed.windows(2).any(|w| w[0] == w[1]);
        for t in &self.triangles {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                let (c, r) = if has_repeat {
                    (count(key(a, b)), count(key(b, a)))
                } else {
                    (1, count(key(b, a)))
                };
                if c != 1 || r != 1 {
                    return Err(GeometryError::NonManifoldEdge {
                        a,
                        b,
                        count: c,
                        reverse: r,
                    });
                }
            }
        }
        // Fans: for vertex v, triangle (v, a, b) maps a -> b; the map must be one cycle.
        // CSR lists of (a, b) per vertex, each sorted by a.
        let mut start = vec![0usize; nv + 1];
        for t in &self.triangles {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for v in 0..nv {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut fan = vec![(0u32, 0u32); start[nv]];
        for t in &self.triangles {
            for e in 0..3 {
                let v = t[e] as usize;
                fan[fill[v]] = (t[(e + 1) % 3], t[(e + 2) % 3]);
                fill[v] += 1;
            }
        }
        for v in 0..nv {
            let list = &mut fan[start[v]..start[v + 1]];
            if list.is_empty() {
                return Err(GeometryError::UnusedVertex(v as u32));
            }
            list.sort_unstable();
            let (first, mut cur) = list[0];
            let mut steps = 1;
            while cur != first && steps <= list.len() {
                match list.binary_search_by_key(&cur, |&(a, _)| a) {
                    Ok(i) => cur = list[i].1,
                    Err(_) => break,
                }
                steps += 1;
            }
            if cur != first || steps != list.len() {
                return Err(GeometryError::NonManifoldVertex(v as u32));
            }
        }
        // Components by union-find over edges.
        let mut parent: Vec<usize> = (0..nv).collect();
        fn root(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        for t in &self.triangles {
            for e in 0..3 {
                let (a, b) = (
                    root(&mut parent, t[e] as usize),
                    root(&mut parent, t[(e + 1) % 3] as usize),
                );
                if a != b {
                    parent[a] = b;
                }
            }
        }
        let components = (0..nv).filter(|&i| root(&mut parent, i) == i).count();
        let edges = directed.len() / 2;
        let faces = self.triangles.len();
        Ok(MeshTopology {
            vertices: nv,
            edges,
            faces,
            euler_characteristic: nv as i64 - edges as i64 + faces as i64,
            components,
        })
    }

    fn checked_corners(&self, t: &[u32; 3]) -> io::Result<[Point3; 3]> {
        self.corners(t).ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidData,
                "triangle vertex index out of range",
            )
        })
    }

    /// Binary STL: 80-byte header (not starting with `solid`), `u32` triangle count, then per
    /// triangle the unit normal (zero for a degenerate triangle), three vertices as `f32` and a
    /// zero `u16`; `84 + 50 F` bytes. Coordinates are rounded to `f32`.
    ///
    /// # Errors
    /// Write errors; `InvalidData` for out-of-range indices, `InvalidInput` for more than
    /// `u32::MAX` triangles.
    pub fn write_stl_binary(&self, w: &mut impl Write) -> io::Result<()> {
        let count = u32::try_from(self.triangles.len()).map_err(|_| {
            io::Error::new(io::ErrorKind::InvalidInput, "too many triangles for STL")
        })?;
        let mut w = io::BufWriter::new(w);
        let mut header = [b' '; 80];
        let tag = b"eyeforge-geometry binary STL, model frame, mm";
        header[..tag.len()].copy_from_slice(tag);
        w.write_all(&header)?;
        w.write_all(&count.to_le_bytes())?;
        for t in &self.triangles {
            let [a, b, c] = self.checked_corners(t)?;
            let n = (b - a).cross(&(c - a));
            let len = n.norm();
            let n = if len > 0.0 && len.is_finite() {
                n / len
            } else {
                Vector3::zeros()
            };
            for v in [n, a.coords, b.coords, c.coords] {
                for x in v.iter() {
                    w.write_all(&(*x as f32).to_le_bytes())?;
                }
            }
            w.write_all(&0u16.to_le_bytes())?;
        }
        w.flush()
    }

    /// Wavefront OBJ: `v x y z` lines (shortest round-trip decimal form of each `f64`, so
    /// coordinates are exact) and `f i j k` lines with 1-based indices.
    ///
    /// # Errors
    /// Write errors; `InvalidData` for out-of-range indices.
    pub fn write_obj(&self, w: &mut impl Write) -> io::Result<()> {
        let mut w = io::BufWriter::new(w);
        writeln!(
            w,
            "# eyeforge-geometry: {} vertices, {} triangles",
            self.vertices.len(),
            self.triangles.len()
        )?;
        for v in &self.vertices {
            writeln!(w, "v {} {} {}", v.x, v.y, v.z)?;
        }
        for t in &self.triangles {
            self.checked_corners(t)?;
            writeln!(
                w,
                "f {} {} {}",
                t[0] as u64 + 1,
                t[1] as u64 + 1,
                t[2] as u64 + 1
            )?;
        }
        w.flush()
    }

    /// Binary little-endian PLY: `element vertex` with `double x, y, z` (exact coordinates),
    /// `element face` with `property list uchar int vertex_indices`.
    ///
    /// # Errors
    /// Write errors; `InvalidData` for out-of-range indices, `InvalidInput` for indices beyond
    /// `i32::MAX`.
    pub fn write_ply_binary(&self, w: &mut impl Write) -> io::Result<()> {
        if self.vertices.len() > i32::MAX as usize {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "too many vertices for PLY int indices",
            ));
        }
        let mut w = io::BufWriter::new(w);
        write!(
            w,
            "ply\nformat binary_little_endian 1.0\ncomment eyeforge-geometry, model frame, mm\n\
             element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
             element face {}\nproperty list uchar int vertex_indices\nend_header\n",
            self.vertices.len(),
            self.triangles.len()
        )?;
        for v in &self.vertices {
            for x in [v.x, v.y, v.z] {
                w.write_all(&x.to_le_bytes())?;
            }
        }
        for t in &self.triangles {
            self.checked_corners(t)?;
            w.write_all(&[3u8])?;
            for &i in t {
                w.write_all(&(i as i32).to_le_bytes())?;
            }
        }
        w.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> TriMesh {
        TriMesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        }
    }

    #[test]
    fn tetrahedron_measures_and_topology() {
        let m = tetra();
        assert!((m.volume() - 1.0 / 6.0).abs() < 1e-15);
        let area = 1.5 + 0.5 * 3f64.sqrt();
        assert!((m.area() - area).abs() < 1e-14);
        let t = m.check_closed_manifold().unwrap();
        assert_eq!(
            (
                t.vertices,
                t.edges,
                t.faces,
                t.euler_characteristic,
                t.components
            ),
            (4, 6, 4, 2, 1)
        );
    }

    #[test]
    fn manifold_violations_are_reported() {
        let mut m = tetra();
        m.triangles.pop();
        assert!(matches!(
            m.check_closed_manifold(),
            Err(GeometryError::NonManifoldEdge { .. })
        ));
        let mut m = tetra();
        m.triangles[0] = [0, 1, 2];
        assert!(matches!(
            m.check_closed_manifold(),
            Err(GeometryError::NonManifoldEdge { .. })
        ));
        let mut m = tetra();
        m.triangles[0] = [0, 2, 9];
        assert!(matches!(
            m.check_closed_manifold(),
            Err(GeometryError::BadVertexIndex { .. })
        ));
        let mut m = tetra();
        m.vertices.push(Point3::origin());
        assert_eq!(
            m.check_closed_manifold(),
            Err(GeometryError::UnusedVertex(4))
        );
        // Two tetrahedra sharing one vertex: edge-manifold but pinched.
        let mut m = tetra();
        let off: Vec<Point3> = tetra().vertices[1..]
            .iter()
            .map(|p| Point3::new(-p.x, -p.y, -p.z))
            .collect();
        m.vertices.extend(off);
        for t in tetra().triangles {
            let map = |i: u32| if i == 0 { 0 } else { i + 3 };
            m.triangles.push([map(t[0]), map(t[1]), map(t[2])]);
        }
        assert!(matches!(
            m.check_closed_manifold(),
            Err(GeometryError::NonManifoldVertex(0))
        ));
        let m = TriMesh {
            vertices: vec![],
            triangles: vec![[0, 1, 2]],
        };
        assert!(m.write_obj(&mut Vec::new()).is_err());
        assert_eq!(m.volume(), 0.0);
    }
}
