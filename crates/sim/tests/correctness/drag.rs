//! A prescribed (dragged) vertex, as the workbench's live lens drives it: the surface
//! follows, and hard fast drags and a reset after a drag all solve.

use eyeforge_core::Vector3 as V3;
use eyeforge_sim::{IntegratorKind, LoadSpec, Loads, Material, Region, Simulator, SpringSystem};

use crate::support::{lens420, opts};

/// The 420-vertex lens held at its equator (a 0.2 mm band), with `kind` at 1 ms steps, and the
/// id of its pole (the vertex of least z).
fn held_lens(kind: IntegratorKind) -> (Simulator, usize) {
    let sys = SpringSystem::from_surface(&lens420(), &Material::default()).unwrap();
    let specs = vec![LoadSpec::Fix {
        region: Region {
            equator_band_mm: Some(0.2),
            ..Region::default()
        },
    }];
    let loads = Loads::resolve(&specs, &sys).unwrap();
    let pole = (0..sys.len())
        .min_by(|&a, &b| sys.rest[a].z.total_cmp(&sys.rest[b].z))
        .unwrap();
    (Simulator::new(sys, loads, opts(kind, 1.0)).unwrap(), pole)
}

#[test]
fn live_prescribed_vertex_drags_the_surface() {
    let (mut sim, pole) = held_lens(IntegratorKind::Implicit);
    let target = sim.positions()[pole] + V3::new(0.0, 0.0, -0.3);
    sim.set_prescribed(pole, target).unwrap();
    for _ in 0..50 {
        sim.step().unwrap();
    }
    assert_eq!(sim.positions()[pole], target);
    // Neighbours follow.
    let moved = sim
        .positions()
        .iter()
        .zip(&sim.system().rest)
        .filter(|(x, r)| (*x - *r).norm() > 0.01)
        .count();
    assert!(moved > 5, "{moved}");
    assert!(sim.release(pole));
    assert!(sim.set_prescribed(10_000, target).is_err());
}

/// The workbench's live lens failed during a drag with "conjugate gradients did not converge
/// in 5000 iterations (relative residual inf …)": from rest with no load the free
/// vertices' right-hand side is zero, and the stopping test relative to it asked for an exact
/// zero residual. A hard, fast drag of the pole back and forth, from rest, with the implicit
/// and the static integrators, must solve every step and keep the surface finite.
#[test]
fn a_hard_fast_drag_from_rest_converges() {
    for kind in [IntegratorKind::Implicit, IntegratorKind::Static] {
        let (mut sim, pole) = held_lens(kind);
        let start = sim.positions()[pole];
        for k in 0..20 {
            // 1.5 mm jumps, alternating, every step: far faster than the surface can follow.
            let d = if k % 2 == 0 { 1.5 } else { -1.5 };
            sim.set_prescribed(pole, start + V3::new(0.3 * d, 0.0, d))
                .unwrap();
            sim.step()
                .unwrap_or_else(|e| panic!("{kind:?}, step {k}: {e}"));
            assert!(sim
                .positions()
                .iter()
                .all(|p| p.iter().all(|c| c.is_finite())));
        }
        // Released, it comes back to rest without a failing solve.
        assert!(sim.release(pole));
        for k in 0..20 {
            sim.step()
                .unwrap_or_else(|e| panic!("{kind:?}, released step {k}: {e}"));
        }
    }
}

/// After a drag, the workbench resets the surface to its rest shape and holds the vertex where
/// it is: the free right-hand side is then exactly zero while the warm start from the drag is
/// not, so a stopping test relative to the right-hand side alone can never be met ("relative
/// residual inf"). The step must solve it (to zero motion).
#[test]
fn a_reset_after_a_drag_solves_from_a_zero_right_hand_side() {
    for kind in [IntegratorKind::Implicit, IntegratorKind::Static] {
        let (mut sim, pole) = held_lens(kind);
        let rest = sim.system().rest.clone();
        sim.set_prescribed(pole, rest[pole] + V3::new(0.0, 0.0, -0.5))
            .unwrap();
        sim.step().unwrap();
        sim.set_state(rest.clone(), vec![V3::zeros(); rest.len()])
            .unwrap();
        sim.set_prescribed(pole, rest[pole]).unwrap();
        sim.step().unwrap_or_else(|e| panic!("{kind:?}: {e}"));
        let moved = sim
            .positions()
            .iter()
            .zip(&rest)
            .map(|(x, r)| (x - r).norm())
            .fold(0.0, f64::max);
        assert!(moved < 1e-9, "{kind:?}: moved {moved}");
    }
}
