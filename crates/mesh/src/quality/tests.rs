//! Tests of the quality measures on single regular, degenerate and inverted elements, and of
//! the quadratic wedge's and pyramid's shape functions.

use super::elements::P;
use super::quadratic::{pyr13_shape, wedge15_shape};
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
