//! Tests of the spring system: masses and rest forces, forces against the energy gradient, the
//! exact Hessian against finite differences, and refused constants and surfaces.

use super::*;
use eyeforge_core::Point2;
use eyeforge_geometry::revolve_region;

fn sphere(r: f64) -> TriMesh {
    let n = 24;
    let region: Vec<Point2> = (0..=n)
        .map(|k| {
            let phi = std::f64::consts::PI * k as f64 / n as f64;
            Point2::new(
                if k == 0 || k == n { 0.0 } else { r * phi.sin() },
                -r * phi.cos(),
            )
        })
        .collect();
    revolve_region(&region, 32).unwrap()
}

#[test]
fn masses_sum_to_density_times_volume_and_forces_vanish_at_rest() {
    let m = sphere(2.0);
    let s = SpringSystem::from_surface(&m, &Material::default()).unwrap();
    let expect = 1.1e-3 * m.volume();
    assert!((s.total_mass() - expect).abs() / expect < 1e-12);
    let zero = vec![V3::zeros(); s.len()];
    let mut f = zero.clone();
    let e = s.internal_forces(&s.rest, &zero, &mut f, &mut Vec::new());
    assert!(e.abs() < 1e-20);
    assert!(f.iter().all(|f| f.norm() < 1e-15));
    assert_eq!(s.structural, 3 * s.len() - 6);
}

#[test]
fn forces_are_minus_the_energy_gradient() {
    let m = sphere(2.0);
    let mat = Material {
        bending_ratio: 0.3,
        ..Material::default()
    };
    let s = SpringSystem::from_surface(&m, &mat).unwrap();
    let x: Vec<V3> = s
        .rest
        .iter()
        .enumerate()
        .map(|(i, p)| p * 1.02 + V3::new((i as f64).sin(), (i as f64 * 0.7).cos(), 0.3) * 0.05)
        .collect();
    let zero = vec![V3::zeros(); s.len()];
    let mut f = zero.clone();
    s.internal_forces(&x, &zero, &mut f, &mut Vec::new());
    for i in [0usize, 7, 100] {
        for a in 0..3 {
            let h = 1e-6;
            let mut xp = x.clone();
            xp[i][a] += h;
            let mut xm = x.clone();
            xm[i][a] -= h;
            let g = (s.elastic_energy(&xp) - s.elastic_energy(&xm)) / (2.0 * h);
            assert!(
                (f[i][a] + g).abs() < 1e-6 * (1.0 + g.abs()) + 1e-12,
                "{} {}",
                f[i][a],
                g
            );
        }
    }
}

#[test]
fn exact_hessian_matches_finite_differences_of_the_forces() {
    let m = sphere(2.0);
    let s = SpringSystem::from_surface(&m, &Material::default()).unwrap();
    let x: Vec<V3> = s
        .rest
        .iter()
        .enumerate()
        .map(|(i, p)| p * 0.97 + V3::new((i as f64).sin(), (i as f64 * 0.3).cos(), 0.1) * 0.05)
        .collect();
    let p: Vec<V3> = (0..s.len())
        .map(|i| V3::new((i as f64 * 1.7).cos(), (i as f64 * 0.9).sin(), 0.5))
        .collect();
    let mut lin = LinearSystem::default();
    lin.assemble_with(&s, &x, 0.0, 0.0, 1.0, true);
    let mut kp = vec![V3::zeros(); s.len()];
    lin.apply(&s, &p, &mut kp);
    let zero = vec![V3::zeros(); s.len()];
    let eps = 1e-6;
    let force = |sign: f64| {
        let xe: Vec<V3> = x
            .iter()
            .zip(&p)
            .map(|(a, b)| a + b * (sign * eps))
            .collect();
        let mut f = zero.clone();
        s.internal_forces(&xe, &zero, &mut f, &mut Vec::new());
        f
    };
    let (fp, fm) = (force(1.0), force(-1.0));
    let scale = kp.iter().map(|v| v.norm()).fold(0.0, f64::max);
    for i in 0..s.len() {
        let fd = -(fp[i] - fm[i]) / (2.0 * eps);
        assert!(
            (fd - kp[i]).norm() < 1e-5 * scale,
            "{i}: {fd:?} vs {:?}",
            kp[i]
        );
    }
}

#[test]
fn bad_constants_and_surfaces_are_refused() {
    let m = sphere(1.0);
    let bad = Material {
        density_g_cm3: -1.0,
        ..Material::default()
    };
    assert!(matches!(
        SpringSystem::from_surface(&m, &bad),
        Err(SimError::Invalid { .. })
    ));
    let bad = Material {
        stiffness: Stiffness::SpringNPerMm(f64::NAN),
        ..Material::default()
    };
    assert!(SpringSystem::from_surface(&m, &bad).is_err());
    // Beyond any material: the stable step and energies would overflow.
    for bad in [
        Material {
            stiffness: Stiffness::YoungsModulusKpa(1e300),
            ..Material::default()
        },
        Material {
            density_g_cm3: 1e-300,
            ..Material::default()
        },
    ] {
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("material.") && e.contains("1e"), "{e}");
    }
    let mut open = m.clone();
    open.triangles.pop();
    assert!(matches!(
        SpringSystem::from_surface(&open, &Material::default()),
        Err(SimError::Mesh(_))
    ));
    let shell = Material {
        thickness_mm: Some(0.1),
        ..Material::default()
    };
    let s = SpringSystem::from_surface(&open, &shell).unwrap();
    assert!(s.volume.is_none());
    // Three triangles on one edge: refused, closed or not.
    let fin = TriMesh {
        vertices: [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
        ]
        .iter()
        .map(|p| eyeforge_core::Point3::new(p[0], p[1], p[2]))
        .collect(),
        triangles: vec![[0, 1, 2], [0, 3, 1], [0, 1, 4]],
    };
    let e = SpringSystem::from_surface(&fin, &shell)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("non-manifold edge 0-1 is shared by 3 triangles"),
        "{e}"
    );
    let e = SpringSystem::from_surface(&fin, &Material::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("closed manifold"), "{e}");
    let e = SpringSystem::from_parts(
        vec![V3::zeros(), V3::x()],
        vec![1.0, -1.0],
        vec![0.0, 0.0],
        vec![],
    )
    .unwrap_err();
    assert!(e.to_string().contains("mass of vertex 1"), "{e}");
    let e = SpringSystem::from_parts(
        vec![V3::zeros(), V3::x()],
        vec![1.0, 1.0],
        vec![0.0, 0.0],
        vec![Spring {
            i: 0,
            j: 5,
            k: 1.0,
            rest: 1.0,
            c: 0.0,
        }],
    )
    .unwrap_err();
    assert!(e.to_string().contains("spring 0"), "{e}");
}
