//! The analytic test geometry: a spherical shell around a ball, meshed with Tri6.

#![allow(dead_code)]

use eyeforge_core::{Point2, Side};
use eyeforge_mesh::domain::Domain;
use eyeforge_mesh::mesh2::{mesh2, Mesh2Options};

fn arc(rad: f64, n: usize) -> Vec<Point2> {
    (0..=n)
        .map(|i| {
            let phi = std::f64::consts::PI * i as f64 / n as f64;
            let (s, c) = phi.sin_cos();
            Point2::new(if i == 0 || i == n { 0.0 } else { rad * s }, -rad * c)
        })
        .collect()
}

/// A spherical shell (`sclera`, radii a and b) around a `vitreous` ball, meshed with Tri6.
pub fn shell(a: f64, b: f64, size: f64) -> eyeforge_mesh::Mesh {
    let mut m = shell2(a, b, size).mesh;
    let sets = eyeforge_mesh::sets::analysis_sets(&m);
    m.boundaries.extend(sets);
    m
}

/// The same shell as a [`eyeforge_mesh::mesh2::Mesh2`], to revolve.
pub fn shell2(a: f64, b: f64, size: f64) -> eyeforge_mesh::mesh2::Mesh2 {
    let p = |x: f64, y: f64| Point2::new(x, y);
    let chains = vec![
        (Side::from("sclera"), Side::Outside, arc(b, 360)),
        (Side::from("vitreous"), Side::from("sclera"), arc(a, 360)),
        (Side::from("sclera"), Side::Axis, vec![p(0.0, b), p(0.0, a)]),
        (
            Side::from("sclera"),
            Side::Axis,
            vec![p(0.0, -a), p(0.0, -b)],
        ),
        (
            Side::from("vitreous"),
            Side::Axis,
            vec![p(0.0, a), p(0.0, -a)],
        ),
    ];
    let tissues = vec![
        (
            "sclera".into(),
            vec![(0, false), (2, false), (1, true), (3, false)],
            None,
        ),
        ("vitreous".into(), vec![(1, false), (4, false)], None),
    ];
    let domain = Domain::new(tissues, chains).unwrap();
    let opt = Mesh2Options {
        size,
        order: 2,
        thin_tissues: Vec::new(),
        ..Default::default()
    };
    mesh2(&domain, &opt).unwrap()
}
