//! Conservation laws: a simplified lens stays closed, Verlet conserves energy, momentum is
//! conserved without an external force.

use eyeforge_core::Vector3 as V3;
use eyeforge_sim::{
    distance::hausdorff, simplify, IntegratorKind, Loads, Material, Simulator, SpringSystem,
};

use crate::support::{lens420, navarro_lens, opts};

#[test]
fn simplified_lens_hits_the_target_and_stays_closed() {
    let fine = navarro_lens(0.15);
    let (s, r) = simplify(&fine, 420).unwrap();
    assert_eq!((s.vertices.len(), r.vertices), (420, 420));
    assert_eq!(s.triangles.len(), 836);
    let topo = s.check_closed_manifold().unwrap();
    assert_eq!((topo.euler_characteristic, topo.components), (2, 1));
    let dv = (s.volume() - fine.volume()).abs() / fine.volume();
    assert!(dv < 0.01, "volume change {dv}");
    let h = hausdorff(&fine, &s, 0.02);
    eprintln!("simplified lens: Hausdorff {h:.4} mm, volume change {dv:.3e}");
    assert!(h < 0.1, "Hausdorff {h} mm");
    // No flipped triangle: every outward normal points away from the lens centre direction
    // on average (positive volume already), and no triangle is degenerate.
    for t in &s.triangles {
        let [a, b, c] = t.map(|i| s.vertices[i as usize].coords);
        assert!((b - a).cross(&(c - a)).norm() > 1e-8);
    }
}

fn perturbed(sim: &Simulator, amp: f64) -> (Vec<V3>, Vec<V3>) {
    let x: Vec<V3> = sim
        .positions()
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let g = |k: f64| ((i as f64 + k) * 12.9898).sin();
            p + V3::new(g(0.1), g(0.5), g(0.9)) * amp
        })
        .collect();
    let v: Vec<V3> = (0..x.len())
        .map(|i| {
            let g = |k: f64| ((i as f64 + k) * 78.233).sin();
            V3::new(g(0.2), g(0.6), g(0.3)) * amp * 0.01
        })
        .collect();
    (x, v)
}

#[test]
fn verlet_conserves_energy_undamped_unloaded() {
    let mat = Material {
        spring_damping_ratio: 0.0,
        bending_ratio: 0.2,
        ..Material::default()
    };
    let sys = SpringSystem::from_surface(&lens420(), &mat).unwrap();
    // Find the stable step, then run at half of it.
    let probe = Simulator::new(
        sys.clone(),
        Loads::default(),
        opts(IntegratorKind::Verlet, 1e-6),
    )
    .unwrap();
    let dt = 0.05 * probe.stable_dt().unwrap();
    let mut sim = Simulator::new(sys, Loads::default(), opts(IntegratorKind::Verlet, dt)).unwrap();
    let (x, v) = perturbed(&sim, 0.05);
    sim.set_state(x, v).unwrap();
    let e0 = sim.energies().total();
    assert!(e0 > 0.0);
    let mut half = [0.0f64; 2];
    for k in 0..10_000 {
        sim.step().unwrap();
        if k % 10 == 0 {
            let err = (sim.energies().total() - e0).abs() / e0;
            half[k / 5000] = half[k / 5000].max(err);
        }
    }
    let worst = half[0].max(half[1]);
    eprintln!(
        "verlet energy: dt = {dt:.3e} ms (0.05 x stable), 10^4 steps, worst relative error {worst:.3e} (first half {:.3e}, second half {:.3e})",
        half[0], half[1]
    );
    assert!(worst < 1e-3, "relative energy error {worst}");
    // Bounded, not drifting: the second half's error is no larger than the first's (± noise).
    assert!(half[1] < 2.0 * half[0] + 1e-12, "drift: {half:?}");
    // The elastic energy did exchange with kinetic energy (the test is not trivial).
    assert!(sim.energies().kinetic > 0.01 * e0);
}

#[test]
fn momentum_is_conserved_without_external_force() {
    // Spring dashpots are internal forces: momentum stays, energy decays.
    let mat = Material {
        spring_damping_ratio: 0.3,
        ..Material::default()
    };
    let sys = SpringSystem::from_surface(&lens420(), &mat).unwrap();
    for integ in [IntegratorKind::Symplectic, IntegratorKind::Verlet] {
        let probe = Simulator::new(sys.clone(), Loads::default(), {
            let mut o = opts(integ, 1e-6);
            o.damping_ratio = 0.3;
            o
        })
        .unwrap();
        let dt = 0.8 * probe.stable_dt().unwrap();
        let mut sim = Simulator::new(sys.clone(), Loads::default(), opts(integ, dt)).unwrap();
        let (x, mut v) = perturbed(&sim, 0.05);
        for vi in v.iter_mut() {
            *vi += V3::new(0.01, -0.02, 0.005);
        }
        sim.set_state(x, v).unwrap();
        let p0 = sim.momentum();
        let e0 = sim.energies().total();
        for _ in 0..2000 {
            sim.step().unwrap();
        }
        let p1 = sim.momentum();
        eprintln!(
            "{integ:?} momentum: |p1 - p0| / |p0| = {:.3e} over 2000 steps",
            (p1 - p0).norm() / p0.norm()
        );
        assert!(
            (p1 - p0).norm() < 1e-12 * p0.norm(),
            "{integ:?}: {p0:?} -> {p1:?}"
        );
        assert!(sim.energies().total() < e0);
    }
}
