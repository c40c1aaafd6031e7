//! Quality and volume of tetrahedral meshes (for meshes read back from gmsh).
//!
//! Definitions (per tetrahedron with corners `p₀..p₃`; for 10-node tetrahedra the corners):
//!
//! * **signed volume** `V = (p₁ − p₀) · ((p₂ − p₀) × (p₃ − p₀)) / 6` (positive for gmsh's
//!   node ordering);
//! * **dihedral angles**: the six interior angles between the two faces meeting at each
//!   edge, `θ = π − ∠(n_a, n_b)` with `n_a`, `n_b` the outward face normals (a regular
//!   tetrahedron has `arccos(1/3) ≈ 70.53°` everywhere);
//! * **aspect ratio** `ℓ_max / (2√6 · r_in)`: longest edge over the inradius
//!   `r_in = 3V / Σ face areas`, normalised so that the regular tetrahedron has 1 (the
//!   "edge ratio to inradius" measure, cf. Verdict: P. Knupp, *Algebraic mesh quality
//!   metrics*, SIAM J. Sci. Comput. 23 (2001), and the VERDICT library manual's tetrahedron
//!   *aspect ratio* family). Degenerate tetrahedra give `∞`.

use crate::msh::MshMesh;

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Signed volume of a tetrahedron.
pub fn tet_volume(p: [[f64; 3]; 4]) -> f64 {
    dot(sub(p[1], p[0]), cross(sub(p[2], p[0]), sub(p[3], p[0]))) / 6.0
}

/// The six dihedral angles, degrees, at edges 01, 02, 03, 12, 13, 23 (module documentation).
pub fn tet_dihedral_angles_deg(p: [[f64; 3]; 4]) -> [f64; 6] {
    // Face k is opposite vertex k; its normal oriented away from vertex k.
    let faces = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];
    let normals: Vec<[f64; 3]> = faces
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let n = cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]]));
            let s = if dot(n, sub(p[k], p[f[0]])) > 0.0 {
                -1.0
            } else {
                1.0
            };
            let l = norm(n);
            [s * n[0] / l, s * n[1] / l, s * n[2] / l]
        })
        .collect();
    // Edge (i, j) is shared by the faces opposite the two other vertices.
    let edges = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let mut out = [0.0; 6];
    for (e, &(i, j)) in edges.iter().enumerate() {
        let others: Vec<usize> = (0..4).filter(|&k| k != i && k != j).collect();
        let c = dot(normals[others[0]], normals[others[1]]).clamp(-1.0, 1.0);
        out[e] = 180.0 - c.acos().to_degrees();
    }
    out
}

/// Aspect ratio `ℓ_max / (2√6 · r_in)` (1 for the regular tetrahedron; module documentation).
pub fn tet_aspect_ratio(p: [[f64; 3]; 4]) -> f64 {
    let v = tet_volume(p).abs();
    let faces = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];
    let area: f64 = faces
        .iter()
        .map(|f| 0.5 * norm(cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]]))))
        .sum();
    let lmax = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
        .iter()
        .map(|&(i, j)| norm(sub(p[i], p[j])))
        .fold(0.0, f64::max);
    if !(v > 0.0) {
        return f64::INFINITY;
    }
    let r_in = 3.0 * v / area;
    lmax / (2.0 * 6f64.sqrt() * r_in)
}

/// Quality summary of a set of tetrahedra.
#[derive(Clone, Debug, PartialEq)]
pub struct TetQuality {
    /// Number of tetrahedra.
    pub count: usize,
    /// Smallest dihedral angle, degrees.
    pub min_dihedral_deg: f64,
    /// Largest dihedral angle, degrees.
    pub max_dihedral_deg: f64,
    /// Largest aspect ratio.
    pub worst_aspect: f64,
    /// Smallest signed volume, mm³ (≤ 0 means an inverted or flat element).
    pub min_volume: f64,
    /// Sum of the (signed) volumes, mm³.
    pub volume: f64,
}

/// Quality of the tetrahedra `tets` of `mesh` selected by `keep(index)` (corner nodes).
pub fn tet_quality(mesh: &MshMesh, keep: impl Fn(usize) -> bool) -> TetQuality {
    let mut q = TetQuality {
        count: 0,
        min_dihedral_deg: f64::INFINITY,
        max_dihedral_deg: 0.0,
        worst_aspect: 0.0,
        min_volume: f64::INFINITY,
        volume: 0.0,
    };
    for (i, t) in mesh.tets.iter().enumerate() {
        if !keep(i) {
            continue;
        }
        let p = t.map(|k| mesh.nodes[k]);
        let v = tet_volume(p);
        let d = tet_dihedral_angles_deg(p);
        q.count += 1;
        q.volume += v;
        q.min_volume = q.min_volume.min(v);
        q.worst_aspect = q.worst_aspect.max(tet_aspect_ratio(p));
        for a in d {
            q.min_dihedral_deg = q.min_dihedral_deg.min(a);
            q.max_dihedral_deg = q.max_dihedral_deg.max(a);
        }
    }
    q
}

/// Volume of every physical volume of `mesh` (same order as `mesh.volume_names`), mm³: the
/// sum of its straight-sided tetrahedra, or for 10-node tetrahedra the exact integral of the
/// Jacobian of the quadratic map (a cubic polynomial, integrated with the degree-3 Keast
/// rule: weight −4/5 at the centroid and 9/20 at the four points with barycentric
/// coordinates (1/2, 1/6, 1/6, 1/6) and permutations; P. Keast, Comput. Methods Appl. Mech.
/// Engrg. 55 (1986)).
pub fn volumes_by_group(mesh: &MshMesh) -> Vec<f64> {
    let mut v = vec![0.0; mesh.volume_names.len()];
    for (i, g) in mesh.tet_volume.iter().enumerate() {
        let Some(g) = *g else { continue };
        v[g] += if mesh.tets10.is_empty() {
            tet_volume(mesh.tets[i].map(|k| mesh.nodes[k]))
        } else {
            tet10_volume(mesh.tets10[i].map(|k| mesh.nodes[k]))
        };
    }
    v
}

/// Volume of a 10-node tetrahedron (gmsh ordering), exact (see [`volumes_by_group`]).
pub fn tet10_volume(p: [[f64; 3]; 10]) -> f64 {
    let pts: [([f64; 4], f64); 5] = [
        ([0.25, 0.25, 0.25, 0.25], -0.8),
        ([0.5, 1.0 / 6.0, 1.0 / 6.0, 1.0 / 6.0], 0.45),
        ([1.0 / 6.0, 0.5, 1.0 / 6.0, 1.0 / 6.0], 0.45),
        ([1.0 / 6.0, 1.0 / 6.0, 0.5, 1.0 / 6.0], 0.45),
        ([1.0 / 6.0, 1.0 / 6.0, 1.0 / 6.0, 0.5], 0.45),
    ];
    // gmsh 10-node edge order: 4:(0,1) 5:(1,2) 6:(2,0) 7:(3,0) 8:(3,2) 9:(3,1).
    let edges = [(0, 1), (1, 2), (2, 0), (3, 0), (3, 2), (3, 1)];
    let mut vol = 0.0;
    for (l, w) in pts {
        // x(L) = Σ_i L_i(2L_i − 1) p_i + Σ_e 4 L_a L_b p_e, with L_0 = 1 − ξ − η − ζ.
        // dx/dξ_k = ∂x/∂L_k − ∂x/∂L_0 for k = 1..3.
        let dl = |k: usize| -> [f64; 3] {
            let mut g = [0.0; 3];
            for c in 0..3 {
                g[c] = (4.0 * l[k] - 1.0) * p[k][c];
                for (e, &(a, b)) in edges.iter().enumerate() {
                    if a == k {
                        g[c] += 4.0 * l[b] * p[4 + e][c];
                    }
                    if b == k {
                        g[c] += 4.0 * l[a] * p[4 + e][c];
                    }
                }
            }
            g
        };
        let d0 = dl(0);
        let j: Vec<[f64; 3]> = (1..4).map(|k| sub(dl(k), d0)).collect();
        let det = dot(j[0], cross(j[1], j[2]));
        vol += w * det / 6.0;
    }
    vol
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn regular() -> [[f64; 3]; 4] {
        [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ]
    }

    #[test]
    fn regular_tetrahedron() {
        let mut p = regular();
        if tet_volume(p) < 0.0 {
            p.swap(0, 1);
        }
        assert_relative_eq!(tet_volume(p), 8.0 / 3.0, epsilon = 1e-14);
        for a in tet_dihedral_angles_deg(p) {
            assert_relative_eq!(a, (1.0f64 / 3.0).acos().to_degrees(), epsilon = 1e-10);
        }
        assert_relative_eq!(tet_aspect_ratio(p), 1.0, epsilon = 1e-12);
    }

    #[test]
    fn corner_tetrahedron() {
        // Right corner: dihedral angles 90° at the three edges at the origin, and
        // arccos(1/√3) ≈ 54.74° at the others.
        let p = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert_relative_eq!(tet_volume(p), 1.0 / 6.0, epsilon = 1e-15);
        let d = tet_dihedral_angles_deg(p);
        for a in &d[..3] {
            assert_relative_eq!(*a, 90.0, epsilon = 1e-10);
        }
        for a in &d[3..] {
            assert_relative_eq!(*a, (1.0 / 3f64.sqrt()).acos().to_degrees(), epsilon = 1e-10);
        }
        assert!(tet_aspect_ratio(p) > 1.0);
        let flat = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        assert_eq!(tet_aspect_ratio(flat), f64::INFINITY);
    }

    #[test]
    fn quadratic_volume() {
        let c = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let mid = |a: usize, b: usize| {
            [
                0.5 * (c[a][0] + c[b][0]),
                0.5 * (c[a][1] + c[b][1]),
                0.5 * (c[a][2] + c[b][2]),
            ]
        };
        let mut p = [[0.0; 3]; 10];
        p[..4].copy_from_slice(&c);
        let edges = [(0, 1), (1, 2), (2, 0), (3, 0), (3, 2), (3, 1)];
        for (e, &(a, b)) in edges.iter().enumerate() {
            p[4 + e] = mid(a, b);
        }
        assert_relative_eq!(tet10_volume(p), 1.0 / 6.0, epsilon = 1e-14);
        let q = p.map(|x| [2.0 * x[0], 2.0 * x[1], 2.0 * x[2]]);
        assert_relative_eq!(tet10_volume(q), 8.0 / 6.0, epsilon = 1e-13);
        // A quadratic map F(x) = (x + εx², y, z) is reproduced exactly by the 10-node element,
        // so the volume is ∫ det DF = ∫ (1 + 2εx) dV = V (1 + 2ε x̄) = (1 + ε/2) / 6.
        let eps = 0.3;
        let f = p.map(|x| [x[0] + eps * x[0] * x[0], x[1], x[2]]);
        assert_relative_eq!(tet10_volume(f), (1.0 + eps / 2.0) / 6.0, epsilon = 1e-14);
    }
}
