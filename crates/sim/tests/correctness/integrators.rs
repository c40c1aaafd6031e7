//! The integrators: implicit against static, step limits, divergence and overflow as
//! errors, the stable step estimate, the linear solvers, mass scaling, and the static solve
//! from rest of a finer lens.

use eyeforge_core::Vector3 as V3;
use eyeforge_sim::{
    simplify, IntegratorKind, LoadSpec, Loads, Material, Region, SimOptions, Simulator, Spring,
    SpringSystem,
};

use crate::support::{chain, default_lens_loads, fixed_top, lens420, navarro_lens, opts};

/// One static solve of `dt_ms` from rest, which must succeed and move the lens by more than
/// 0.05 mm; the simulator and its largest displacement.
fn static_solve(sys: &SpringSystem, loads: &Loads, dt_ms: f64) -> (Simulator, f64) {
    let mut st = Simulator::new(
        sys.clone(),
        loads.clone(),
        opts(IntegratorKind::Static, dt_ms),
    )
    .unwrap();
    if let Err(e) = st.step() {
        panic!("{e}")
    }
    let dmax = st.max_displacement();
    assert!(dmax > 0.05, "the load deforms the lens: {dmax} mm");
    (st, dmax)
}

#[test]
fn implicit_to_rest_agrees_with_static_on_a_loaded_lens() {
    let mat = Material {
        particle_damping_per_ms: 0.05,
        ..Material::default()
    };
    let sys = SpringSystem::from_surface(&lens420(), &mat).unwrap();
    let specs = vec![
        LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(0.2),
                ..Region::default()
            },
        },
        LoadSpec::Pull {
            region: Region {
                anterior_cap_mm: Some(0.3),
                ..Region::default()
            },
            force_n: [0.0, 0.0, -2e-4],
            start_ms: 0.0,
            ramp_ms: 20.0,
        },
        LoadSpec::Pressure {
            region: Region {
                posterior_cap_mm: Some(0.8),
                ..Region::default()
            },
            pressure_kpa: 0.2,
            start_ms: 0.0,
            ramp_ms: 20.0,
        },
    ];
    let loads = Loads::resolve(&specs, &sys).unwrap();
    let (st, dmax) = static_solve(&sys, &loads, 100.0);
    let mut im = Simulator::new(sys, loads, opts(IntegratorKind::Implicit, 1.0)).unwrap();
    for _ in 0..2000 {
        im.step().unwrap();
    }
    let diff = im
        .positions()
        .iter()
        .zip(st.positions())
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    eprintln!("lens implicit-to-rest vs static: max difference {diff:.3e} mm of {dmax:.4} mm");
    assert!(diff < 1e-3 * dmax, "max difference {diff} mm of {dmax} mm");
}

#[test]
fn explicit_steps_beyond_the_limit_are_refused_or_substepped() {
    let sys = SpringSystem::from_surface(&lens420(), &Material::default()).unwrap();
    let e = Simulator::new(
        sys.clone(),
        Loads::default(),
        opts(IntegratorKind::Verlet, 50.0),
    )
    .unwrap_err();
    assert!(e.to_string().contains("exceeds the stable step"), "{e}");
    let mut o = opts(IntegratorKind::Verlet, 50.0);
    o.substep = true;
    let sim = Simulator::new(sys.clone(), Loads::default(), o).unwrap();
    assert!(sim.substeps() > 1);
    assert!(50.0 / sim.substeps() as f64 <= sim.stable_dt().unwrap());
    let e = Simulator::new(
        sys,
        Loads::default(),
        opts(IntegratorKind::Implicit, f64::NAN),
    )
    .unwrap_err();
    assert!(e.to_string().starts_with("dt_ms: "), "{e}");
}

#[test]
fn divergence_names_the_step() {
    // Run symplectic Euler far beyond its limit by faking the options through sub-stepping off
    // and a tiny mass on a stiff spring found only after construction: use set_state to blow up.
    let (m, k): (f64, f64) = (1e-3, 1.0);
    let sys = chain(1, m, k, 1.0);
    let loads = fixed_top(&sys, vec![]);
    let w = (k / m).sqrt();
    let mut o = opts(IntegratorKind::Symplectic, 1.0 / w);
    o.substep = false;
    let mut sim = Simulator::new(sys, loads, o).unwrap();
    // Huge initial velocity: stays finite for a while, then a deliberate NaN appears.
    sim.set_state(
        vec![V3::zeros(), V3::new(0.0, 0.0, 1.0)],
        vec![V3::zeros(), V3::new(0.0, 0.0, f64::MAX / 1e10)],
    )
    .unwrap();
    let mut err = None;
    for _ in 0..100 {
        if let Err(e) = sim.step() {
            err = Some(e);
            break;
        }
    }
    let e = err.expect("diverges").to_string();
    assert!(e.starts_with("simulation diverged at step "), "{e}");
    assert!(e.contains("vertex 1"), "{e}");
}

#[test]
fn overflowing_states_are_errors_not_silent_results() {
    // A velocity whose square overflows (the energies would be inf): the explicit step
    // reports divergence at once, the implicit one a non-finite right-hand side (its CG
    // stopped at once before and returned a zero velocity change, exit 0).
    for (kind, what) in [
        (IntegratorKind::Symplectic, "simulation diverged at step 1"),
        (IntegratorKind::Implicit, "right-hand side is not finite"),
    ] {
        let (m, k): (f64, f64) = (1e-3, 1.0);
        let sys = chain(1, m, k, 1.0);
        let loads = fixed_top(&sys, vec![]);
        let mut o = opts(kind, 0.01);
        o.substep = true;
        let mut sim = Simulator::new(sys, loads, o).unwrap();
        sim.set_state(
            vec![V3::zeros(), V3::new(0.0, 0.0, 1.0)],
            vec![V3::zeros(), V3::new(0.0, 0.0, 1e200)],
        )
        .unwrap();
        let e = sim.step().unwrap_err().to_string();
        assert!(e.contains(what), "{kind:?}: {e}");
    }
}

#[test]
fn stable_step_estimate_is_the_real_limit() {
    // Two free masses on one spring: ω = √(2k/m), the undamped central-difference limit 2/ω;
    // the estimate is 0.9 of it. Verlet just under the true limit stays bounded, just over it
    // grows without bound.
    let (m, k): (f64, f64) = (1e-3, 0.5);
    let sys = SpringSystem::from_parts(
        vec![V3::zeros(), V3::new(0.0, 0.0, 1.0)],
        vec![m; 2],
        vec![0.0; 2],
        vec![Spring {
            i: 0,
            j: 1,
            k,
            rest: 1.0,
            c: 0.0,
        }],
    )
    .unwrap();
    let limit = 2.0 / (2.0 * k / m).sqrt();
    let probe = Simulator::new(
        sys.clone(),
        Loads::default(),
        opts(IntegratorKind::Verlet, 1e-6),
    )
    .unwrap();
    let est = probe.stable_dt().unwrap();
    assert!((est - 0.9 * limit).abs() < 1e-9 * limit, "{est} vs {limit}");
    let amplitude = |dt: f64, substep: bool| {
        let mut o = opts(IntegratorKind::Verlet, dt);
        o.substep = substep;
        let mut sim = Simulator::new(sys.clone(), Loads::default(), o).unwrap();
        sim.set_state(
            vec![V3::zeros(), V3::new(0.0, 0.0, 1.01)],
            vec![V3::zeros(); 2],
        )
        .unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..400 {
            sim.step().unwrap();
            worst = worst.max((sim.positions()[1].z - sim.positions()[0].z - 1.0).abs());
        }
        (worst, sim.substeps())
    };
    // At the estimate the oscillation keeps its amplitude (0.01 mm, Verlet's error bounded).
    let (a, n) = amplitude(est, false);
    assert_eq!(n, 1);
    assert!(a < 0.02, "{a}");
    // Beyond it: refused, or sub-stepped into ⌈dt / est⌉ stable sub-steps.
    let e = Simulator::new(
        sys.clone(),
        Loads::default(),
        opts(IntegratorKind::Verlet, 1.01 * est),
    )
    .unwrap_err();
    assert!(e.to_string().contains("exceeds the stable step"), "{e}");
    let (a, n) = amplitude(10.0 * limit, true);
    assert_eq!(n, (10.0 / 0.9_f64).ceil() as usize);
    assert!(a < 0.02, "{a}");
}

#[test]
fn multigrid_and_block_jacobi_give_the_same_implicit_steps() {
    use eyeforge_sim::Preconditioner;
    let (mesh, _) = simplify(&navarro_lens(0.1), 6000).unwrap();
    let sys = SpringSystem::from_surface(&mesh, &Material::default()).unwrap();
    let loads = Loads::resolve(&default_lens_loads(), &sys).unwrap();
    let run = |pc: Preconditioner| {
        let o = SimOptions {
            cg_tolerance: 1e-10,
            cg_max_iterations: 100_000,
            preconditioner: pc,
            ..opts(IntegratorKind::Implicit, 1.0)
        };
        let mut sim = Simulator::new(sys.clone(), loads.clone(), o).unwrap();
        let mut its = 0;
        for _ in 0..8 {
            sim.step().unwrap();
            its += sim.last_stats().cg_iterations;
        }
        (sim.positions().to_vec(), sim.max_displacement(), its)
    };
    let (xj, dmax, itj) = run(Preconditioner::BlockJacobi);
    let (xm, _, itm) = run(Preconditioner::Multigrid);
    let diff = xj
        .iter()
        .zip(&xm)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "6000-vertex lens, 8 implicit steps at CG tolerance 1e-10: block Jacobi {itj} CG iterations, multigrid {itm}; max position difference {diff:.2e} mm of {dmax:.4} mm"
    );
    assert!(dmax > 1e-3, "the load deforms the lens: {dmax} mm");
    assert!(diff < 1e-6 * dmax, "{diff} mm of {dmax} mm");
    assert!(
        itm < itj,
        "multigrid {itm} vs block Jacobi {itj} iterations"
    );
}

#[test]
fn mass_scaling_reaches_its_step_and_reports_the_added_mass() {
    let sys = SpringSystem::from_surface(&lens420(), &Material::default()).unwrap();
    let base = SimOptions {
        damping_ratio: Material::default().spring_damping_ratio,
        ..SimOptions::default()
    };
    let (scaled, rep, stable) = eyeforge_sim::scale_masses_to_step(&sys, &base, 0.5).unwrap();
    assert!(stable >= 0.5, "stable {stable}");
    let frac = scaled.total_mass() / sys.total_mass() - 1.0;
    assert!((rep.added_mass_fraction - frac).abs() < 1e-12);
    assert!(frac > 0.0 && rep.scaled_particles > 0);
    // No mass is removed, springs and rest state are untouched.
    assert!(scaled.mass.iter().zip(&sys.mass).all(|(a, b)| a >= b));
    assert_eq!(scaled.springs, sys.springs);
    // The scaled system runs unsub-stepped at 0.5 ms and stays bounded under the loads.
    let loads = Loads::resolve(&default_lens_loads(), &scaled).unwrap();
    let mut sim = Simulator::new(
        scaled,
        loads,
        SimOptions {
            integrator: IntegratorKind::Verlet,
            dt_ms: 0.5,
            ..base
        },
    )
    .unwrap();
    assert_eq!(sim.substeps(), 1);
    for _ in 0..400 {
        sim.step().unwrap();
    }
    assert!(sim.max_displacement() < 5.0, "{}", sim.max_displacement());
    assert!(matches!(
        SpringSystem::from_surface(&lens420(), &Material::default())
            .unwrap()
            .scale_masses(-1.0),
        Err(eyeforge_sim::SimError::Invalid { .. })
    ));
}

/// The static solve from rest of a finer lens (2000 vertices) under the default loads of
/// `eyeforge simulate` at full load. A membrane at rest has almost no stiffness across its
/// surface, so plain Newton steps from rest are orders of magnitude too long and a line search
/// on them stalls (the 20 000- and 100 000-vertex lenses did); the Levenberg–Marquardt shift
/// makes it converge. The result is an equilibrium: implicit Euler started there at rest stays
/// there. (It need not be the shape that implicit Euler reaches from rest: this load has
/// several equilibria, bulging the posterior surface on different sides.)
#[test]
fn static_solve_from_rest_converges_on_a_finer_lens() {
    let mesh = simplify(&navarro_lens(0.1), 2000).unwrap().0;
    let mat = Material {
        particle_damping_per_ms: 0.05,
        ..Material::default()
    };
    let sys = SpringSystem::from_surface(&mesh, &mat).unwrap();
    let loads = Loads::resolve(&eyeforge_sim::loads::default_loads(), &sys).unwrap();
    let (st, dmax) = static_solve(&sys, &loads, 30.0);
    let mut im = Simulator::new(sys, loads, opts(IntegratorKind::Implicit, 2.0)).unwrap();
    for _ in 0..15 {
        im.step().unwrap(); // past the ramp, so the loads are the static solve's
    }
    let x = st.positions().to_vec();
    let n = x.len();
    im.set_state(x.clone(), vec![V3::zeros(); n]).unwrap();
    for _ in 0..100 {
        im.step().unwrap();
    }
    let drift = im
        .positions()
        .iter()
        .zip(&x)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "static from rest, 2000 vertices: {:?}, max displacement {dmax:.4} mm; implicit Euler from there drifts {drift:.3e} mm in 200 ms",
        st.last_stats()
    );
    assert!(drift < 1e-3 * dmax, "drift {drift} mm of {dmax} mm");
}
