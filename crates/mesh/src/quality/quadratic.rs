//! The sign of a quadratic element's Jacobian at its corners, centroid and integration points,
//! from the shape functions of each kind (a mid node pushed through the element inverts it
//! although its corners alone look valid).

use super::elements::{det3, P};
use crate::types::CellKind;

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
pub(super) fn wedge15_shape(x: P, n: &mut [f64]) {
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
pub(super) fn pyr13_shape(x: P, n: &mut [f64]) {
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
