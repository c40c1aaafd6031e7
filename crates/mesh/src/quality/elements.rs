//! The measures of one element from its corner nodes: angles, aspect ratio, scaled Jacobian
//! (Knupp, IJNME 48, 2000), area or volume, and the distance from the axis, as listed in the
//! parent module's docs; quadratic elements also get the sign check of
//! [`quadratic_positive`].

use super::quadratic::quadratic_positive;
use crate::types::CellKind;

#[derive(Clone, Copy)]
pub(super) struct ElemQ {
    /// Distance of the centroid from the axis.
    pub(super) axis_r: f64,
    pub(super) min_angle: f64,
    pub(super) max_angle: f64,
    pub(super) aspect: f64,
    pub(super) sj: f64,
    pub(super) inverted: bool,
    pub(super) area: f64,
    pub(super) volume: f64,
}

pub(super) type P = [f64; 3];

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
pub(super) fn det3(a: P, b: P, c: P) -> f64 {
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

pub(super) fn element_quality(kind: CellKind, p: &[P]) -> ElemQ {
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
