//! The 6-node triangle in the meridional `(r, z)` plane: shape functions, the isoparametric
//! map and the quadrature rules the analyses integrate with (Zienkiewicz, Taylor & Zhu, "The
//! Finite Element Method: Its Basis and Fundamentals", 7th ed., §6.5 (quadratic triangle) and
//! §6.8 (axisymmetric solids: every integral carries `2π r`)).

/// Dunavant's 7-point rule, exact to degree 5 on the triangle (Dunavant, "High degree
/// efficient symmetrical Gaussian quadrature rules for the triangle", Int J Numer Meth Eng
/// 21:1129, 1985, table I): area coordinates and weights summing to 1. Its points are inside
/// the triangle, so the `u_r / r` of the hoop strain is never evaluated on the axis.
pub const TRI_RULE: [([f64; 3], f64); 7] = {
    const A1: f64 = 0.059_715_871_789_770;
    const B1: f64 = 0.470_142_064_105_115;
    const A2: f64 = 0.797_426_985_353_087;
    const B2: f64 = 0.101_286_507_323_456;
    const W1: f64 = 0.132_394_152_788_506;
    const W2: f64 = 0.125_939_180_544_827;
    [
        ([1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0], 0.225),
        ([A1, B1, B1], W1),
        ([B1, A1, B1], W1),
        ([B1, B1, A1], W1),
        ([A2, B2, B2], W2),
        ([B2, A2, B2], W2),
        ([B2, B2, A2], W2),
    ]
};

/// 3-point Gauss–Legendre on `[0, 1]` (exact to degree 5): positions and weights summing to 1.
pub const EDGE_RULE: [(f64, f64); 3] = [
    (0.112_701_665_379_258_3, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

/// 5-point Gauss–Legendre on `[0, 1]` (exact to degree 9: the `h N_i N_j 2π r` of a film
/// condition on a curved quadratic edge, and the radiation term to good accuracy).
pub const EDGE_RULE5: [(f64, f64); 5] = [
    (0.046_910_077_030_668, 0.118_463_442_528_095),
    (0.230_765_344_947_158, 0.239_314_335_249_683),
    (0.5, 0.284_444_444_444_444),
    (0.769_234_655_052_842, 0.239_314_335_249_683),
    (0.953_089_922_969_332, 0.118_463_442_528_095),
];

/// Shape functions of the 6-node triangle at area coordinates `l` (corners 0–2, then the
/// mid-side nodes of edges (0,1), (1,2), (2,0), as [`eyeforge_mesh::CellKind::Tri6`]) and
/// their derivatives with respect to the reference coordinates `(ξ, η) = (l₁, l₂)`.
pub fn tri6_shape(l: [f64; 3]) -> ([f64; 6], [[f64; 2]; 6]) {
    let [a, b, c] = l;
    let n = [
        a * (2.0 * a - 1.0),
        b * (2.0 * b - 1.0),
        c * (2.0 * c - 1.0),
        4.0 * a * b,
        4.0 * b * c,
        4.0 * c * a,
    ];
    let dn = [
        [1.0 - 4.0 * a, 1.0 - 4.0 * a],
        [4.0 * b - 1.0, 0.0],
        [0.0, 4.0 * c - 1.0],
        [4.0 * (a - b), -4.0 * b],
        [4.0 * c, 4.0 * b],
        [-4.0 * c, 4.0 * (a - c)],
    ];
    (n, dn)
}

/// The isoparametric map of one element at one point.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    /// Shape function values.
    pub n: [f64; 6],
    /// Their derivatives `(∂/∂r, ∂/∂z)`.
    pub grad: [[f64; 2]; 6],
    /// Position `(r, z)`, mm.
    pub x: [f64; 2],
    /// `det ∂(r, z)/∂(ξ, η)` (twice the area of a straight triangle).
    pub det: f64,
}

/// The map of the element with nodes `x` at area coordinates `l`; `None` where it is not
/// positive (an inverted or degenerate element).
pub fn map(x: &[[f64; 2]; 6], l: [f64; 3]) -> Option<Point> {
    let (n, dn) = tri6_shape(l);
    let mut j = [[0.0; 2]; 2]; // j[a][b] = ∂x_a/∂ξ_b
    let mut p = [0.0; 2];
    for k in 0..6 {
        for a in 0..2 {
            p[a] += n[k] * x[k][a];
            for b in 0..2 {
                j[a][b] += x[k][a] * dn[k][b];
            }
        }
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    // Inverted, degenerate or NaN (non-finite coordinates).
    if det.is_nan() || det <= 0.0 {
        return None;
    }
    let mut grad = [[0.0; 2]; 6];
    for k in 0..6 {
        // [∂N/∂r, ∂N/∂z] = [∂N/∂ξ, ∂N/∂η] · J⁻¹
        grad[k][0] = (dn[k][0] * j[1][1] - dn[k][1] * j[1][0]) / det;
        grad[k][1] = (-dn[k][0] * j[0][1] + dn[k][1] * j[0][0]) / det;
    }
    Some(Point { n, grad, x: p, det })
}

/// Shape functions of a 3-node edge `(a, b, mid)` at `s ∈ [0, 1]` and their `d/ds`.
pub fn edge3_shape(s: f64) -> ([f64; 3], [f64; 3]) {
    (
        [
            (1.0 - s) * (1.0 - 2.0 * s),
            s * (2.0 * s - 1.0),
            4.0 * s * (1.0 - s),
        ],
        [4.0 * s - 3.0, 4.0 * s - 1.0, 4.0 - 8.0 * s],
    )
}

/// `∫ f 2π r dA` over the element with nodes `x` ([`TRI_RULE`]); `None` for an inverted one.
pub fn integrate(x: &[[f64; 2]; 6], mut f: impl FnMut(&Point, f64)) -> Option<()> {
    for (l, w) in TRI_RULE {
        let p = map(x, l)?;
        // Reference triangle area 1/2; 2π r for the revolution.
        f(&p, w * 0.5 * p.det * std::f64::consts::TAU * p.x[0]);
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(c: [[f64; 2]; 3]) -> [[f64; 2]; 6] {
        let mid = |a: [f64; 2], b: [f64; 2]| [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        [
            c[0],
            c[1],
            c[2],
            mid(c[0], c[1]),
            mid(c[1], c[2]),
            mid(c[2], c[0]),
        ]
    }

    /// Partition of unity, the Kronecker property at the nodes, and gradients that sum to zero.
    #[test]
    fn shape_functions_interpolate() {
        let nodes = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.0],
            [0.0, 0.5, 0.5],
            [0.5, 0.0, 0.5],
        ];
        for (i, l) in nodes.iter().enumerate() {
            let (n, _) = tri6_shape(*l);
            for (k, v) in n.iter().enumerate() {
                assert!((v - if k == i { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
        let (n, dn) = tri6_shape([0.2, 0.3, 0.5]);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for d in 0..2 {
            assert!(dn.iter().map(|g| g[d]).sum::<f64>().abs() < 1e-14);
        }
    }

    /// Pappus: a triangle revolved about the axis has volume `2π r̄ A`, and the map's
    /// gradient reproduces a quadratic field exactly.
    #[test]
    fn integration_gives_pappus_and_exact_gradients() {
        let x = straight([[1.0, 0.0], [3.0, 0.5], [2.0, 2.0]]);
        let mut v = 0.0;
        integrate(&x, |_, w| v += w).unwrap();
        let area = 0.5 * ((2.0f64) * 2.0 - 0.5 * 1.0);
        let rbar = (1.0 + 3.0 + 2.0) / 3.0;
        assert!((v - std::f64::consts::TAU * rbar * area).abs() < 1e-12);
        let f = |p: [f64; 2]| p[0] * p[0] - 2.0 * p[0] * p[1] + 3.0 * p[1];
        let vals: Vec<f64> = x.iter().map(|&p| f(p)).collect();
        let p = map(&x, [0.1, 0.6, 0.3]).unwrap();
        let g = (0..6).fold([0.0, 0.0], |acc, k| {
            [
                acc[0] + p.grad[k][0] * vals[k],
                acc[1] + p.grad[k][1] * vals[k],
            ]
        });
        let (r, z) = (p.x[0], p.x[1]);
        assert!((g[0] - (2.0 * r - 2.0 * z)).abs() < 1e-12);
        assert!((g[1] - (-2.0 * r + 3.0)).abs() < 1e-12);
        // Both edge rules integrate s⁴ exactly and sum to 1.
        for rule in [&EDGE_RULE[..], &EDGE_RULE5[..]] {
            let w: f64 = rule.iter().map(|p| p.1).sum();
            let m: f64 = rule.iter().map(|p| p.1 * p.0.powi(4)).sum();
            assert!((w - 1.0).abs() < 1e-12 && (m - 0.2).abs() < 1e-12);
        }
        // Clockwise nodes are refused.
        let inverted = straight([[1.0, 0.0], [2.0, 2.0], [3.0, 0.5]]);
        assert!(map(&inverted, [0.2, 0.3, 0.5]).is_none());
    }
}
