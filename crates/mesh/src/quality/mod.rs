//! Mesh quality per tissue, computed from a [`Mesh`] alone (so a mesh read back from another
//! mesher is reported the same way).
//!
//! Measures (on the corner nodes; quadratic elements also get the sign of their Jacobian at
//! the corners, the centroid and the integration points):
//!
//! * **angles** — triangles: interior angles; tetrahedra and wedges: dihedral angles between
//!   faces (planar face normals; a wedge's quadrilateral face uses the normal of its
//!   diagonals' cross product);
//! * **aspect ratio** — triangles `R / (2 r)`, tetrahedra `R / (3 r)` (circumradius over
//!   inradius, normalised so the equilateral element is 1); wedges and pyramids longest over
//!   shortest edge;
//! * **scaled Jacobian** — the smallest corner value `det(e₁, e₂, e₃) / (|e₁||e₂||e₃|)` (2D:
//!   `sin` of the corner angle), divided by its value for the regular element (tetrahedron
//!   `1/√2`, triangle and right equilateral wedge `sin 60°`) and capped at 1; negative means
//!   inverted (Knupp, "Achieving finite element mesh quality via optimization of the Jacobian
//!   matrix norm and associated quantities", IJNME 48, 2000);
//! * **distribution** — the elements below 5°, 10° and 15° and below a scaled Jacobian of 0.1
//!   and 0.2, for all of them and for those within 1 mm of the axis (where a revolved mesh's
//!   worst elements gather), since the single worst element says little about a mesh;
//! * **volume** — 3D: the sum of element volumes; 2D: area and the Pappus volume
//!   `2π Σ A r̄` of the triangles, each compared with the reference when given.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::types::{CellKind, Mesh};

/// Quality of one tissue (or of the whole mesh).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TissueQuality {
    /// Tissue name (`all` for the total).
    pub name: String,
    /// Elements.
    pub elements: usize,
    /// Nodes used by those elements (corner and mid-side).
    pub nodes: usize,
    /// Smallest angle, degrees (triangle angle in 2D, dihedral angle in 3D).
    pub min_angle_deg: f64,
    /// Largest angle, degrees.
    pub max_angle_deg: f64,
    /// Worst (largest) aspect ratio.
    pub worst_aspect_ratio: f64,
    /// Worst (smallest) scaled Jacobian.
    pub worst_scaled_jacobian: f64,
    /// Elements whose Jacobian is not positive somewhere it was checked.
    pub inverted: usize,
    /// Elements whose smallest angle is below 5°, 10° and 15°.
    #[serde(default)]
    pub below_deg: [usize; 3],
    /// Elements whose scaled Jacobian is below 0.1 and 0.2.
    #[serde(default)]
    pub scaled_jacobian_below: [usize; 2],
    /// Elements whose centroid lies within 1 mm of the axis ([`NEAR_AXIS_MM`]).
    #[serde(default)]
    pub near_axis: usize,
    /// Of those, below 5°, 10° and 15°.
    #[serde(default)]
    pub near_axis_below_deg: [usize; 3],
    /// 2D: area, mm².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub area_mm2: Option<f64>,
    /// Volume, mm³ (3D: of the elements; 2D: Pappus volume of the triangles).
    pub volume_mm3: f64,
    /// Reference volume, mm³ (the model's Pappus volume for the meshed angle), when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_volume_mm3: Option<f64>,
    /// `(volume − reference) / reference`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_error: Option<f64>,
}

/// The angle thresholds of [`TissueQuality::below_deg`], degrees.
pub const ANGLE_THRESHOLDS_DEG: [f64; 3] = [5.0, 10.0, 15.0];
/// The scaled-Jacobian thresholds of [`TissueQuality::scaled_jacobian_below`].
pub const JACOBIAN_THRESHOLDS: [f64; 2] = [0.1, 0.2];
/// Elements this close to the axis (centroid radius, mm) are counted apart, since a
/// revolved mesh's worst elements gather there.
pub const NEAR_AXIS_MM: f64 = 1.0;

impl TissueQuality {
    /// Share of the elements below each of [`ANGLE_THRESHOLDS_DEG`].
    pub fn share_below_deg(&self) -> [f64; 3] {
        self.below_deg
            .map(|n| n as f64 / self.elements.max(1) as f64)
    }
    /// Share of the elements below each of [`JACOBIAN_THRESHOLDS`].
    pub fn share_scaled_jacobian_below(&self) -> [f64; 2] {
        self.scaled_jacobian_below
            .map(|n| n as f64 / self.elements.max(1) as f64)
    }
    /// Share of the elements near the axis below each of [`ANGLE_THRESHOLDS_DEG`].
    pub fn near_axis_share_below_deg(&self) -> [f64; 3] {
        self.near_axis_below_deg
            .map(|n| n as f64 / self.near_axis.max(1) as f64)
    }
}

/// The report: one row per tissue and a total.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QualityReport {
    /// 2 or 3.
    pub dim: usize,
    /// Element kinds present.
    pub kinds: Vec<CellKind>,
    /// Total nodes of the mesh.
    pub nodes: usize,
    /// Total elements.
    pub elements: usize,
    /// Per tissue, in mesh order.
    pub tissues: Vec<TissueQuality>,
    /// All tissues together.
    pub total: TissueQuality,
}

#[derive(Clone, Copy)]
struct ElemQ {
    /// Distance of the centroid from the axis.
    axis_r: f64,
    min_angle: f64,
    max_angle: f64,
    aspect: f64,
    sj: f64,
    inverted: bool,
    area: f64,
    volume: f64,
}

type P = [f64; 3];

fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: P, b: P) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: P, b: P) -> P {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: P) -> f64 {
    dot(a, a).sqrt()
}
fn det3(a: P, b: P, c: P) -> f64 {
    dot(a, cross(b, c))
}

fn tri_quality(p: [P; 3]) -> ElemQ {
    let (a, b, c) = (p[0], p[1], p[2]);
    let l = [norm(sub(b, c)), norm(sub(c, a)), norm(sub(a, b))];
    let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    let area = 0.5 * area2;
    let mut angles = [0.0; 3];
    let mut sj = f64::INFINITY;
    for k in 0..3 {
        let (o, u, v) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
        let (e1, e2) = (sub(u, o), sub(v, o));
        let cosv = (dot(e1, e2) / (norm(e1) * norm(e2))).clamp(-1.0, 1.0);
        angles[k] = cosv.acos().to_degrees();
        let s = area2 / (norm(e1) * norm(e2));
        sj = sj.min(s / (60f64.to_radians().sin()));
    }
    let s = 0.5 * (l[0] + l[1] + l[2]);
    let inr = area.abs() / s;
    let circ = l[0] * l[1] * l[2] / (4.0 * area.abs());
    ElemQ {
        axis_r: 0.0,
        min_angle: angles.iter().copied().fold(f64::INFINITY, f64::min),
        max_angle: angles.iter().copied().fold(0.0, f64::max),
        aspect: circ / (2.0 * inr),
        sj: sj.min(1.0),
        inverted: area <= 0.0,
        area,
        // Pappus: 2π A r̄ (r = first coordinate).
        volume: 2.0 * std::f64::consts::PI * area * (a[0] + b[0] + c[0]) / 3.0,
    }
}

/// Dihedral angle (degrees) at the edge shared by two faces with outward normals `n1`, `n2`.
fn dihedral(n1: P, n2: P) -> f64 {
    let c = -dot(n1, n2) / (norm(n1) * norm(n2));
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

fn tet_quality(p: [P; 4]) -> ElemQ {
    let (a, b, c, d) = (p[0], p[1], p[2], p[3]);
    let det = det3(sub(b, a), sub(c, a), sub(d, a));
    let vol = det / 6.0;
    // Outward normals of the faces opposite each vertex.
    let faces = [(b, d, c), (a, c, d), (a, d, b), (a, b, c)];
    let normals: Vec<P> = faces
        .iter()
        .map(|&(u, v, w)| {
            let n = cross(sub(v, u), sub(w, u));
            if det < 0.0 {
                [-n[0], -n[1], -n[2]]
            } else {
                n
            }
        })
        .collect();
    let mut min_a = f64::INFINITY;
    let mut max_a: f64 = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            let t = dihedral(normals[i], normals[j]);
            min_a = min_a.min(t);
            max_a = max_a.max(t);
        }
    }
    let area_sum: f64 = normals.iter().map(|n| 0.5 * norm(*n)).sum();
    let inr = 3.0 * vol.abs() / area_sum;
    // Circumradius: |a² (b×c) + b² (c×a) + c² (a×b)| / (12 V) with edges from vertex a.
    let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
    let num = {
        let t1 = cross(v, w);
        let t2 = cross(w, u);
        let t3 = cross(u, v);
        let (su, sv, sw) = (dot(u, u), dot(v, v), dot(w, w));
        norm([
            su * t1[0] + sv * t2[0] + sw * t3[0],
            su * t1[1] + sv * t2[1] + sw * t3[1],
            su * t1[2] + sv * t2[2] + sw * t3[2],
        ])
    };
    let circ = num / (12.0 * vol.abs());
    let mut sj = f64::INFINITY;
    let corners = [(a, b, c, d), (b, c, a, d), (c, a, b, d), (d, a, c, b)];
    for &(o, x, y, z) in &corners {
        let (e1, e2, e3) = (sub(x, o), sub(y, o), sub(z, o));
        let s = det3(e1, e2, e3) / (norm(e1) * norm(e2) * norm(e3));
        sj = sj.min(s * std::f64::consts::SQRT_2);
    }
    ElemQ {
        axis_r: 0.0,
        min_angle: min_a,
        max_angle: max_a,
        aspect: circ / (3.0 * inr),
        sj: sj.min(1.0),
        inverted: det <= 0.0,
        area: 0.0,
        volume: vol,
    }
}

fn wedge_quality(p: [P; 6]) -> ElemQ {
    // Volume: three tetrahedra of a fixed split.
    let t = |i: usize, j: usize, k: usize, l: usize| {
        det3(sub(p[j], p[i]), sub(p[k], p[i]), sub(p[l], p[i])) / 6.0
    };
    let vol = t(0, 1, 2, 3) + t(1, 2, 3, 4) + t(2, 3, 4, 5);
    // Faces with outward normals (Abaqus faces reversed).
    let fs: [&[usize]; 5] = [
        &[0, 2, 1],
        &[3, 4, 5],
        &[0, 1, 4, 3],
        &[1, 2, 5, 4],
        &[2, 0, 3, 5],
    ];
    let normal = |f: &[usize]| -> P {
        if f.len() == 3 {
            cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]]))
        } else {
            cross(sub(p[f[2]], p[f[0]]), sub(p[f[3]], p[f[1]]))
        }
    };
    let ns: Vec<P> = fs.iter().map(|f| normal(f)).collect();
    // Face pairs sharing an edge: bottom/top with each side, neighbouring sides.
    let pairs = [
        (0, 2),
        (0, 3),
        (0, 4),
        (1, 2),
        (1, 3),
        (1, 4),
        (2, 3),
        (3, 4),
        (4, 2),
    ];
    let mut min_a = f64::INFINITY;
    let mut max_a: f64 = 0.0;
    for (i, j) in pairs {
        let d = dihedral(ns[i], ns[j]);
        min_a = min_a.min(d);
        max_a = max_a.max(d);
    }
    let lens: Vec<f64> = CellKind::Wedge6
        .edges()
        .iter()
        .map(|&(i, j)| norm(sub(p[i], p[j])))
        .collect();
    let aspect = lens.iter().copied().fold(0.0, f64::max)
        / lens.iter().copied().fold(f64::INFINITY, f64::min);
    let corners = [
        (0, 1, 2, 3),
        (1, 2, 0, 4),
        (2, 0, 1, 5),
        (3, 5, 4, 0),
        (4, 3, 5, 1),
        (5, 4, 3, 2),
    ];
    let mut sj = f64::INFINITY;
    for (o, x, y, z) in corners {
        let (e1, e2, e3) = (sub(p[x], p[o]), sub(p[y], p[o]), sub(p[z], p[o]));
        let s = det3(e1, e2, e3) / (norm(e1) * norm(e2) * norm(e3));
        sj = sj.min(s / 60f64.to_radians().sin());
    }
    ElemQ {
        axis_r: 0.0,
        min_angle: min_a,
        max_angle: max_a,
        aspect,
        sj: sj.min(1.0),
        inverted: sj <= 0.0,
        area: 0.0,
        volume: vol,
    }
}

fn pyramid_quality(p: [P; 5]) -> ElemQ {
    let t = |i: usize, j: usize, k: usize, l: usize| {
        det3(sub(p[j], p[i]), sub(p[k], p[i]), sub(p[l], p[i])) / 6.0
    };
    let vol = t(0, 1, 2, 4) + t(0, 2, 3, 4);
    // Outward faces: base reversed, triangles reversed.
    let fs: [&[usize]; 5] = [
        &[0, 3, 2, 1],
        &[0, 1, 4],
        &[1, 2, 4],
        &[2, 3, 4],
        &[3, 0, 4],
    ];
    let normal = |f: &[usize]| -> P {
        if f.len() == 3 {
            cross(sub(p[f[1]], p[f[0]]), sub(p[f[2]], p[f[0]]))
        } else {
            cross(sub(p[f[2]], p[f[0]]), sub(p[f[3]], p[f[1]]))
        }
    };
    let ns: Vec<P> = fs.iter().map(|f| normal(f)).collect();
    let pairs = [
        (0, 1),
        (0, 2),
        (0, 3),
        (0, 4),
        (1, 2),
        (2, 3),
        (3, 4),
        (4, 1),
    ];
    let mut min_a = f64::INFINITY;
    let mut max_a: f64 = 0.0;
    for (i, j) in pairs {
        let d = dihedral(ns[i], ns[j]);
        min_a = min_a.min(d);
        max_a = max_a.max(d);
    }
    let lens: Vec<f64> = CellKind::Pyr5
        .edges()
        .iter()
        .map(|&(i, j)| norm(sub(p[i], p[j])))
        .collect();
    let aspect = lens.iter().copied().fold(0.0, f64::max)
        / lens.iter().copied().fold(f64::INFINITY, f64::min);
    let mut sj = f64::INFINITY;
    for (o, x, y) in [(0, 1, 3), (1, 2, 0), (2, 3, 1), (3, 0, 2)] {
        let (e1, e2, e3) = (sub(p[x], p[o]), sub(p[y], p[o]), sub(p[4], p[o]));
        let s = det3(e1, e2, e3) / (norm(e1) * norm(e2) * norm(e3));
        // Regular square pyramid corner: 1/√2.
        sj = sj.min(s * std::f64::consts::SQRT_2);
    }
    ElemQ {
        axis_r: 0.0,
        min_angle: min_a,
        max_angle: max_a,
        aspect,
        sj: sj.min(1.0),
        inverted: sj <= 0.0,
        area: 0.0,
        volume: vol,
    }
}

/// The 4-point tetrahedron rule's barycentric coordinates `(5 ± 3√5) / 20`.
const GA: f64 = 0.585_410_196_624_968_5;
const GB: f64 = 0.138_196_601_125_010_5;

/// Whether the quadratic element's Jacobian is positive at its corners, centroid and
/// integration points.
pub(crate) fn quadratic_positive(kind: CellKind, p: &[P]) -> bool {
    match kind {
        CellKind::Tri6 => {
            // dN/dξ, dN/dη of the 6-node triangle at (ξ, η).
            let jac = |x: f64, y: f64| {
                let l0 = 1.0 - x - y;
                let dx = [
                    -(4.0 * l0 - 1.0),
                    4.0 * x - 1.0,
                    0.0,
                    4.0 * (l0 - x),
                    4.0 * y,
                    -4.0 * y,
                ];
                let dy = [
                    -(4.0 * l0 - 1.0),
                    0.0,
                    4.0 * y - 1.0,
                    -4.0 * x,
                    4.0 * x,
                    4.0 * (l0 - y),
                ];
                let (mut a, mut b, mut c, mut d) = (0.0, 0.0, 0.0, 0.0);
                for k in 0..6 {
                    a += dx[k] * p[k][0];
                    b += dy[k] * p[k][0];
                    c += dx[k] * p[k][1];
                    d += dy[k] * p[k][1];
                }
                a * d - b * c
            };
            // Corners, centroid and the 3-point rule's integration points.
            [
                (0.0, 0.0),
                (1.0, 0.0),
                (0.0, 1.0),
                (1.0 / 3.0, 1.0 / 3.0),
                (1.0 / 6.0, 1.0 / 6.0),
                (2.0 / 3.0, 1.0 / 6.0),
                (1.0 / 6.0, 2.0 / 3.0),
            ]
            .iter()
            .all(|&(x, y)| jac(x, y) > 0.0)
        }
        CellKind::Tet10 => {
            let jac = |x: f64, y: f64, z: f64| {
                let l0 = 1.0 - x - y - z;
                // Derivatives of N0..N9 w.r.t. (x, y, z); mid nodes (0,1),(1,2),(0,2),(0,3),(1,3),(2,3).
                let d = |i: usize| -> P {
                    match i {
                        0 => {
                            let v = -(4.0 * l0 - 1.0);
                            [v, v, v]
                        }
                        1 => [4.0 * x - 1.0, 0.0, 0.0],
                        2 => [0.0, 4.0 * y - 1.0, 0.0],
                        3 => [0.0, 0.0, 4.0 * z - 1.0],
                        4 => [4.0 * (l0 - x), -4.0 * x, -4.0 * x],
                        5 => [4.0 * y, 4.0 * x, 0.0],
                        6 => [-4.0 * y, 4.0 * (l0 - y), -4.0 * y],
                        7 => [-4.0 * z, -4.0 * z, 4.0 * (l0 - z)],
                        8 => [4.0 * z, 0.0, 4.0 * x],
                        _ => [0.0, 4.0 * z, 4.0 * y],
                    }
                };
                let mut j = [[0.0; 3]; 3];
                for (k, pk) in p.iter().enumerate().take(10) {
                    let g = d(k);
                    for r in 0..3 {
                        for c in 0..3 {
                            j[r][c] += pk[r] * g[c];
                        }
                    }
                }
                det3(
                    [j[0][0], j[1][0], j[2][0]],
                    [j[0][1], j[1][1], j[2][1]],
                    [j[0][2], j[1][2], j[2][2]],
                )
            };
            [
                (0.0, 0.0, 0.0),
                (1.0, 0.0, 0.0),
                (0.0, 1.0, 0.0),
                (0.0, 0.0, 1.0),
                (0.25, 0.25, 0.25),
                // The 4-point rule's integration points.
                (GB, GB, GB),
                (GA, GB, GB),
                (GB, GA, GB),
                (GB, GB, GA),
            ]
            .iter()
            .all(|&(x, y, z)| jac(x, y, z) > 0.0)
        }
        CellKind::Wedge15 => {
            let g = 0.6f64.sqrt();
            let mut at: Vec<P> = vec![
                [0.0, 0.0, -1.0],
                [1.0, 0.0, -1.0],
                [0.0, 1.0, -1.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 1.0],
                [0.0, 1.0, 1.0],
                [1.0 / 3.0, 1.0 / 3.0, 0.0],
            ];
            // The 3-point triangle rule times Gauss' 3 points (CalculiX's and FEBio's rules).
            for (r, s) in [
                (1.0 / 6.0, 1.0 / 6.0),
                (2.0 / 3.0, 1.0 / 6.0),
                (1.0 / 6.0, 2.0 / 3.0),
            ] {
                for t in [-g, 0.0, g] {
                    at.push([r, s, t]);
                }
            }
            at.iter()
                .all(|&x| mapped_jacobian(wedge15_shape, p, x) > 0.0)
        }
        CellKind::Pyr13 => {
            let (g2, g3) = (1.0 / 3f64.sqrt(), 0.6f64.sqrt());
            let mut at: Vec<P> = vec![
                [-1.0, -1.0, -1.0],
                [1.0, -1.0, -1.0],
                [1.0, 1.0, -1.0],
                [-1.0, 1.0, -1.0],
                [0.0, 0.0, -0.5],
            ];
            // 2×2×2 and 3×3×3 Gauss points of the collapsed brick (FEBio's pyra13 rule,
            // CalculiX's C3D20R and C3D20); the apex itself has a zero Jacobian by construction.
            for g in [[-g2, g2].as_slice(), [-g3, 0.0, g3].as_slice()] {
                for &r in g {
                    for &s in g {
                        for &t in g {
                            at.push([r, s, t]);
                        }
                    }
                }
            }
            at.iter().all(|&x| mapped_jacobian(pyr13_shape, p, x) > 0.0)
        }
        _ => true,
    }
}

/// Shape functions of the 15-node wedge at `(r, s, t)`, `r, s` the triangle's coordinates and
/// `t ∈ [−1, 1]` from the bottom to the top triangle (Zienkiewicz & Taylor, "The Finite
/// Element Method", vol. 1, 6th ed., §8.9; FEBio's penta15).
fn wedge15_shape(x: P, n: &mut [f64]) {
    let [r, s, t] = x;
    let u = 1.0 - r - s;
    let (lo, hi, mid) = (1.0 - t, 1.0 + t, 1.0 - t * t);
    for (k, l) in [u, r, s].into_iter().enumerate() {
        n[k] = 0.5 * l * (2.0 * l - 1.0) * lo - 0.5 * l * mid;
        n[k + 3] = 0.5 * l * (2.0 * l - 1.0) * hi - 0.5 * l * mid;
        n[k + 12] = l * mid;
    }
    for (k, (a, b)) in [(u, r), (r, s), (s, u)].into_iter().enumerate() {
        n[6 + k] = 2.0 * a * b * lo;
        n[9 + k] = 2.0 * a * b * hi;
    }
}

/// Shape functions of the 13-node pyramid at `(r, s, t) ∈ [−1, 1]³`, the 20-node serendipity
/// brick with its top face collapsed onto the apex at `t = 1` (FEBio's pyra13; what
/// CalculiX's collapsed C3D20 interpolates).
fn pyr13_shape(x: P, n: &mut [f64]) {
    let [r, s, t] = x;
    let q = |a: f64, b: f64| 0.25 * a * b;
    n[5] = q((1.0 - r * r) * (1.0 - s), 1.0 - t);
    n[6] = q((1.0 - s * s) * (1.0 + r), 1.0 - t);
    n[7] = q((1.0 - r * r) * (1.0 + s), 1.0 - t);
    n[8] = q((1.0 - s * s) * (1.0 - r), 1.0 - t);
    n[9] = q((1.0 - t * t) * (1.0 - r), 1.0 - s);
    n[10] = q((1.0 - t * t) * (1.0 + r), 1.0 - s);
    n[11] = q((1.0 - t * t) * (1.0 + r), 1.0 + s);
    n[12] = q((1.0 - t * t) * (1.0 - r), 1.0 + s);
    let c = |a: f64, b: f64| 0.125 * a * b * (1.0 - t);
    n[0] = c(1.0 - r, 1.0 - s) - 0.5 * (n[5] + n[8] + n[9]);
    n[1] = c(1.0 + r, 1.0 - s) - 0.5 * (n[5] + n[6] + n[10]);
    n[2] = c(1.0 + r, 1.0 + s) - 0.5 * (n[6] + n[7] + n[11]);
    n[3] = c(1.0 - r, 1.0 + s) - 0.5 * (n[7] + n[8] + n[12]);
    n[4] = 0.5 * t * (1.0 + t);
}

/// `det(∂x/∂ξ)` of the map `ξ ↦ Σ N_k(ξ) p_k` at `xi`, by central differences (the shape
/// functions are polynomials of degree ≤ 3, so a step of 1e-5 leaves an error near 1e-10 of
/// the element's size cubed).
fn mapped_jacobian(shape: fn(P, &mut [f64]), p: &[P], xi: P) -> f64 {
    let h = 1e-5;
    let mut n = [0.0; 20];
    let mut at = |x: P| -> P {
        shape(x, &mut n[..p.len()]);
        let mut y = [0.0; 3];
        for (k, pk) in p.iter().enumerate() {
            for d in 0..3 {
                y[d] += n[k] * pk[d];
            }
        }
        y
    };
    let mut col = [[0.0; 3]; 3];
    for (d, c) in col.iter_mut().enumerate() {
        let (mut a, mut b) = (xi, xi);
        a[d] += h;
        b[d] -= h;
        let (ya, yb) = (at(a), at(b));
        *c = [0, 1, 2].map(|i| (ya[i] - yb[i]) / (2.0 * h));
    }
    det3(col[0], col[1], col[2])
}

fn element_quality(kind: CellKind, p: &[P]) -> ElemQ {
    let mut q = match kind {
        CellKind::Tri3 | CellKind::Tri6 => tri_quality([p[0], p[1], p[2]]),
        CellKind::Tet4 | CellKind::Tet10 => tet_quality([p[0], p[1], p[2], p[3]]),
        CellKind::Wedge6 | CellKind::Wedge15 => wedge_quality([p[0], p[1], p[2], p[3], p[4], p[5]]),
        CellKind::Pyr5 | CellKind::Pyr13 => pyramid_quality([p[0], p[1], p[2], p[3], p[4]]),
    };
    if kind.quadratic() && !quadratic_positive(kind, p) {
        q.inverted = true;
    }
    let nc = kind.corners();
    let (mut x, mut y) = (0.0, 0.0);
    for c in &p[..nc] {
        x += c[0];
        y += c[1];
    }
    let (x, y) = (x / nc as f64, y / nc as f64);
    q.axis_r = if kind.dim() == 2 { x.abs() } else { x.hypot(y) };
    q
}

#[derive(Clone, Copy)]
struct Acc {
    n: usize,
    below: [usize; 3],
    sj_below: [usize; 2],
    near: usize,
    near_below: [usize; 3],
    min_a: f64,
    max_a: f64,
    aspect: f64,
    sj: f64,
    inverted: usize,
    area: f64,
    volume: f64,
}

impl Default for Acc {
    fn default() -> Self {
        Self {
            n: 0,
            below: [0; 3],
            sj_below: [0; 2],
            near: 0,
            near_below: [0; 3],
            min_a: f64::INFINITY,
            max_a: 0.0,
            aspect: 0.0,
            sj: f64::INFINITY,
            inverted: 0,
            area: 0.0,
            volume: 0.0,
        }
    }
}

impl Acc {
    fn add(&mut self, q: ElemQ) {
        self.n += 1;
        let near = q.axis_r < NEAR_AXIS_MM;
        self.near += usize::from(near);
        for (k, &t) in ANGLE_THRESHOLDS_DEG.iter().enumerate() {
            let b = usize::from(q.min_angle < t);
            self.below[k] += b;
            if near {
                self.near_below[k] += b;
            }
        }
        for (k, &t) in JACOBIAN_THRESHOLDS.iter().enumerate() {
            self.sj_below[k] += usize::from(q.sj < t);
        }
        self.min_a = self.min_a.min(q.min_angle);
        self.max_a = self.max_a.max(q.max_angle);
        self.aspect = self.aspect.max(q.aspect);
        self.sj = self.sj.min(q.sj);
        self.inverted += usize::from(q.inverted);
        self.area += q.area;
        self.volume += q.volume;
    }
    fn merge(mut self, o: Acc) -> Acc {
        self.n += o.n;
        self.near += o.near;
        for k in 0..3 {
            self.below[k] += o.below[k];
            self.near_below[k] += o.near_below[k];
        }
        for k in 0..2 {
            self.sj_below[k] += o.sj_below[k];
        }
        self.min_a = self.min_a.min(o.min_a);
        self.max_a = self.max_a.max(o.max_a);
        self.aspect = self.aspect.max(o.aspect);
        self.sj = self.sj.min(o.sj);
        self.inverted += o.inverted;
        self.area += o.area;
        self.volume += o.volume;
        self
    }
}

/// The quality report of `mesh`; `reference` gives the expected volume (mm³) per tissue name
/// (for a 2D mesh the volume of the full revolution; for a 3D sector the sector's share).
pub fn quality(mesh: &Mesh, reference: Option<&BTreeMap<String, f64>>) -> QualityReport {
    use rayon::prelude::*;
    let nt = mesh.tissues.len();
    let mut accs = vec![Acc::default(); nt];
    let mut used: Vec<Vec<bool>> = vec![vec![false; mesh.nodes.len()]; nt];
    let mut kinds = Vec::new();
    for blk in &mesh.blocks {
        let kind = blk.kind();
        if !kinds.contains(&kind) {
            kinds.push(kind);
        }
        let nn = kind.nodes();
        let part: Vec<Acc> = blk
            .conn
            .par_chunks(nn * 4096)
            .zip(blk.tissue.par_chunks(4096))
            .map(|(conn, tis)| {
                let mut a = vec![Acc::default(); nt];
                let mut p = [[0.0; 3]; 15];
                for (e, &t) in tis.iter().enumerate() {
                    let el = &conn[e * nn..(e + 1) * nn];
                    for (k, &i) in el.iter().enumerate() {
                        p[k] = mesh.nodes[i as usize];
                    }
                    a[t as usize].add(element_quality(kind, &p[..nn]));
                }
                a
            })
            .reduce(
                || vec![Acc::default(); nt],
                |x, y| x.into_iter().zip(y).map(|(a, b)| a.merge(b)).collect(),
            );
        for (a, b) in accs.iter_mut().zip(part) {
            *a = a.merge(b);
        }
        for (e, &t) in blk.tissue.iter().enumerate() {
            for &i in blk.element(e) {
                used[t as usize][i as usize] = true;
            }
        }
    }
    let row = |name: &str, a: &Acc, nodes: usize, refv: Option<f64>| TissueQuality {
        name: name.to_string(),
        elements: a.n,
        nodes,
        min_angle_deg: if a.n > 0 { a.min_a } else { 0.0 },
        max_angle_deg: a.max_a,
        worst_aspect_ratio: a.aspect,
        worst_scaled_jacobian: if a.n > 0 { a.sj } else { 0.0 },
        inverted: a.inverted,
        below_deg: a.below,
        scaled_jacobian_below: a.sj_below,
        near_axis: a.near,
        near_axis_below_deg: a.near_below,
        area_mm2: (mesh.dim == 2).then_some(a.area),
        volume_mm3: a.volume,
        reference_volume_mm3: refv,
        volume_error: refv.map(|r| (a.volume - r) / r),
    };
    let mut tissues = Vec::with_capacity(nt);
    let mut total = Acc::default();
    let mut ref_total = Some(0.0);
    for (t, a) in accs.iter().enumerate() {
        let name = &mesh.tissues[t];
        let refv = reference.and_then(|r| r.get(name).copied());
        ref_total = match (ref_total, refv) {
            (Some(s), Some(v)) => Some(s + v),
            _ => None,
        };
        tissues.push(row(name, a, used[t].iter().filter(|u| **u).count(), refv));
        total = total.merge(*a);
    }
    let all_used = (0..mesh.nodes.len())
        .filter(|&i| used.iter().any(|u| u[i]))
        .count();
    QualityReport {
        dim: mesh.dim,
        kinds,
        nodes: mesh.nodes.len(),
        elements: mesh.num_elements(),
        total: row(
            "all",
            &total,
            all_used,
            ref_total.filter(|_| reference.is_some()),
        ),
        tissues,
    }
}

impl QualityReport {
    /// The report as a text table (one row per tissue and the total).
    pub fn table(&self) -> String {
        let angle = if self.dim == 2 { "angle" } else { "dihedral" };
        let mut s = format!(
            "{:<13} {:>10} {:>10} {:>8} {:>8} {:>8} {:>8} {:>12} {:>12} {:>9}\n",
            "tissue",
            "elements",
            "nodes",
            format!("min {angle}").chars().take(8).collect::<String>(),
            format!("max {angle}").chars().take(8).collect::<String>(),
            "aspect",
            "s.jac",
            "volume mm3",
            "Pappus mm3",
            "error %"
        );
        for t in self.tissues.iter().chain(std::iter::once(&self.total)) {
            s.push_str(&format!(
                "{:<13} {:>10} {:>10} {:>8.2} {:>8.2} {:>8.3} {:>8.3} {:>12.4} {:>12} {:>9}\n",
                t.name,
                t.elements,
                t.nodes,
                t.min_angle_deg,
                t.max_angle_deg,
                t.worst_aspect_ratio,
                t.worst_scaled_jacobian,
                t.volume_mm3,
                t.reference_volume_mm3
                    .map_or("-".into(), |v| format!("{v:.4}")),
                t.volume_error
                    .map_or("-".into(), |v| format!("{:.4}", 100.0 * v)),
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::types::{CellBlock, Mesh};

    fn one(kind: CellKind, nodes: Vec<[f64; 3]>) -> TissueQuality {
        let n = nodes.len() as u32;
        let mesh = Mesh {
            dim: kind.dim(),
            nodes,
            blocks: vec![CellBlock {
                kind: Some(kind),
                conn: (0..n).collect(),
                tissue: vec![0],
            }],
            tissues: vec!["t".into()],
            ..Default::default()
        };
        quality(&mesh, None).total
    }

    #[test]
    fn regular_elements_score_one_and_inverted_ones_are_flagged() {
        let s3 = 3f64.sqrt();
        let q = one(
            CellKind::Tri3,
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, s3 / 2.0, 0.0]],
        );
        assert!((q.min_angle_deg - 60.0).abs() < 1e-9 && (q.max_angle_deg - 60.0).abs() < 1e-9);
        assert!((q.worst_aspect_ratio - 1.0).abs() < 1e-12);
        assert!((q.worst_scaled_jacobian - 1.0).abs() < 1e-12);
        assert_eq!(q.inverted, 0);
        // Pappus volume of the triangle: 2π A r̄.
        let a = s3 / 4.0;
        assert!((q.volume_mm3 - 2.0 * std::f64::consts::PI * a * 0.5).abs() < 1e-12);
        // Regular tetrahedron: dihedral acos(1/3), aspect 1, scaled Jacobian 1, V = 1/(6√2).
        let t = [
            [1.0, 1.0, 1.0],
            [1.0, -1.0, -1.0],
            [-1.0, 1.0, -1.0],
            [-1.0, -1.0, 1.0],
        ];
        let q = one(CellKind::Tet4, vec![t[0], t[2], t[1], t[3]]);
        let dih = (1.0f64 / 3.0).acos().to_degrees();
        assert!((q.min_angle_deg - dih).abs() < 1e-9 && (q.max_angle_deg - dih).abs() < 1e-9);
        assert!(
            (q.worst_aspect_ratio - 1.0).abs() < 1e-9,
            "{}",
            q.worst_aspect_ratio
        );
        assert!((q.worst_scaled_jacobian - 1.0).abs() < 1e-9);
        let edge = 8f64.sqrt();
        assert!((q.volume_mm3 - edge.powi(3) / (6.0 * 2f64.sqrt())).abs() < 1e-9);
        let q = one(CellKind::Tet4, t.to_vec());
        assert_eq!(q.inverted, 1);
        assert!(q.worst_scaled_jacobian < 0.0);
        // Right equilateral wedge of height 1: dihedrals 60 and 90, volume A h.
        let w = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, s3 / 2.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [0.5, s3 / 2.0, 1.0],
        ];
        let q = one(CellKind::Wedge6, w);
        assert!((q.min_angle_deg - 60.0).abs() < 1e-9 && (q.max_angle_deg - 90.0).abs() < 1e-9);
        assert!((q.volume_mm3 - s3 / 4.0).abs() < 1e-12);
        assert!((q.worst_scaled_jacobian - 1.0).abs() < 1e-12);
        // Square pyramid with unit edges: volume 1/(3√2).
        let h = 0.5f64.sqrt();
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 0.5, h],
        ];
        let q = one(CellKind::Pyr5, p);
        assert!((q.volume_mm3 - h / 3.0).abs() < 1e-12);
        assert!((q.worst_scaled_jacobian - 1.0).abs() < 1e-9);
        assert_eq!(q.inverted, 0);
        // A quadratic triangle whose mid-node is pushed across the opposite side is inverted.
        let mut t6 = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.5, 0.0, 0.0],
            [0.5, 0.5, 0.0],
            [0.0, 0.5, 0.0],
        ];
        assert_eq!(one(CellKind::Tri6, t6.clone()).inverted, 0);
        t6[3] = [0.5, 0.9, 0.0];
        assert_eq!(one(CellKind::Tri6, t6).inverted, 1);
    }

    /// Reference positions of the quadratic wedge's and pyramid's nodes, in their orders.
    fn reference(kind: CellKind) -> Vec<P> {
        let corners: Vec<P> = match kind {
            CellKind::Wedge15 => vec![
                [0.0, 0.0, -1.0],
                [1.0, 0.0, -1.0],
                [0.0, 1.0, -1.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 1.0],
                [0.0, 1.0, 1.0],
            ],
            _ => vec![
                [-1.0, -1.0, -1.0],
                [1.0, -1.0, -1.0],
                [1.0, 1.0, -1.0],
                [-1.0, 1.0, -1.0],
                [0.0, 0.0, 1.0],
            ],
        };
        let mut v = corners.clone();
        for &(a, b) in kind.edges() {
            let (pa, pb) = (corners[a], corners[b]);
            v.push([0, 1, 2].map(|i| 0.5 * (pa[i] + pb[i])));
        }
        v
    }

    #[test]
    fn quadratic_wedge_and_pyramid_interpolate_their_nodes() {
        for (kind, shape) in [
            (CellKind::Wedge15, wedge15_shape as fn(P, &mut [f64])),
            (CellKind::Pyr13, pyr13_shape),
        ] {
            let at = reference(kind);
            assert_eq!(at.len(), kind.nodes());
            for (j, &x) in at.iter().enumerate() {
                // The collapsed brick's mid nodes of the vertical edges sit at t = 0.
                let mut x = x;
                if kind == CellKind::Pyr13 && j >= 9 {
                    x = [at[j - 9][0], at[j - 9][1], 0.0];
                }
                let mut n = vec![0.0; kind.nodes()];
                shape(x, &mut n);
                for (k, &v) in n.iter().enumerate() {
                    let want = if k == j { 1.0 } else { 0.0 };
                    assert!((v - want).abs() < 1e-12, "{kind:?} N{k} at node {j}: {v}");
                }
            }
            // A straight-sided element is valid; a mid node pushed through it is not.
            let mut p = if kind == CellKind::Wedge15 {
                let b: Vec<P> = vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.0, 0.0, 1.0],
                    [1.0, 0.0, 1.0],
                    [0.0, 1.0, 1.0],
                ];
                b
            } else {
                vec![
                    [0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0],
                    [1.0, 1.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.5, 0.5, 0.7],
                ]
            };
            let nc = p.len();
            for &(a, b) in kind.edges() {
                let (pa, pb) = (p[a], p[b]);
                p.push([0, 1, 2].map(|i| 0.5 * (pa[i] + pb[i])));
            }
            assert_eq!(one(kind, p.clone()).inverted, 0, "{kind:?}");
            let q = one(kind, p.clone());
            assert!(q.volume_mm3 > 0.0);
            // The first mid node (edge 0–1) pushed past the far side of the element.
            p[nc] = if kind == CellKind::Wedge15 {
                [0.5, 1.6, 0.0]
            } else {
                [0.5, 1.8, 0.0]
            };
            assert_eq!(one(kind, p).inverted, 1, "{kind:?}");
        }
    }
}
