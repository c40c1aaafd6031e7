//! Analytic spring systems: the period and static elongation of one spring and of a chain.

use std::f64::consts::PI;

use eyeforge_core::Vector3 as V3;
use eyeforge_sim::{IntegratorKind, LoadSpec, Region, Simulator};

use crate::support::{chain, fixed_top, opts};

/// Period from the upward zero crossings of `s(t)`, linear interpolation, averaged.
fn period(sim: &mut Simulator, s: impl Fn(&Simulator) -> f64, steps: usize) -> f64 {
    let mut crossings = Vec::new();
    let mut prev = (sim.time(), s(sim));
    for _ in 0..steps {
        sim.step().unwrap();
        let cur = (sim.time(), s(sim));
        if prev.1 < 0.0 && cur.1 >= 0.0 {
            crossings.push(prev.0 + (cur.0 - prev.0) * (-prev.1) / (cur.1 - prev.1));
        }
        prev = cur;
    }
    assert!(crossings.len() >= 3, "{crossings:?}");
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

#[test]
fn single_spring_period_and_static_elongation() {
    let (m, k, l0): (f64, f64, f64) = (2e-3, 0.05, 1.0);
    let t_exact = 2.0 * PI * (m / k).sqrt();
    for integ in [IntegratorKind::Verlet, IntegratorKind::Symplectic] {
        let sys = chain(1, m, k, l0);
        let loads = fixed_top(&sys, vec![]);
        let mut sim = Simulator::new(sys, loads, opts(integ, t_exact / 2000.0)).unwrap();
        let x = vec![V3::zeros(), V3::new(0.0, 0.0, l0 + 0.1)];
        sim.set_state(x, vec![V3::zeros(); 2]).unwrap();
        let t = period(&mut sim, |s| s.positions()[1].z - l0, 12_000);
        eprintln!(
            "{integ:?} single spring period error {:.3e}",
            (t - t_exact).abs() / t_exact
        );
        assert!(
            (t - t_exact).abs() / t_exact < 1e-3,
            "{integ:?}: {t} vs {t_exact}"
        );
    }
    // Static elongation under an end force F: F / k.
    let f = 2e-3;
    let pull = LoadSpec::Pull {
        region: Region {
            vertices: Some(vec![1]),
            ..Region::default()
        },
        force_n: [0.0, 0.0, f],
        start_ms: 0.0,
        ramp_ms: 0.0,
    };
    let sys = chain(1, m, k, l0);
    let loads = fixed_top(&sys, vec![pull]);
    let mut sim = Simulator::new(sys, loads, opts(IntegratorKind::Static, 1.0)).unwrap();
    sim.step().unwrap();
    let e = sim.positions()[1].z - l0;
    eprintln!(
        "single spring static elongation error {:.3e}",
        (e - f / k).abs() / (f / k)
    );
    assert!((e - f / k).abs() / (f / k) < 1e-3, "{e}");
}

#[test]
fn chain_period_and_static_elongation_under_gravity() {
    let (n, m, k, l0): (usize, f64, f64, f64) = (6, 1e-3, 0.02, 0.5);
    // Fixed–free chain: ω_r = 2 √(k/m) sin((2r − 1) π / (2 (2n + 1))).
    let w1 = 2.0 * (k / m).sqrt() * (PI / (2.0 * (2 * n + 1) as f64)).sin();
    let t_exact = 2.0 * PI / w1;
    let sys = chain(n, m, k, l0);
    let loads = fixed_top(&sys, vec![]);
    let mut sim = Simulator::new(
        sys.clone(),
        loads,
        opts(IntegratorKind::Verlet, t_exact / 4000.0),
    )
    .unwrap();
    // Excite the first mode: u_j = a sin((2r − 1) π j / (2n + 1)), r = 1.
    let x: Vec<V3> = (0..=n)
        .map(|j| {
            let u = 0.02 * (PI * j as f64 / (2 * n + 1) as f64).sin();
            V3::new(0.0, 0.0, j as f64 * l0 + u)
        })
        .collect();
    sim.set_state(x, vec![V3::zeros(); n + 1]).unwrap();
    let t = period(&mut sim, |s| s.positions()[n].z - n as f64 * l0, 20_000);
    eprintln!(
        "chain first-mode period error {:.3e}",
        (t - t_exact).abs() / t_exact
    );
    assert!((t - t_exact).abs() / t_exact < 1e-3, "{t} vs {t_exact}");

    // Hanging under gravity along +z: spring s (1-based from the top) carries (n − s + 1) m g,
    // the total elongation is m g n (n + 1) / (2 k).
    let g = 9.81e-3;
    let grav = LoadSpec::Gravity {
        acceleration_m_s2: [0.0, 0.0, 9.81],
        start_ms: 0.0,
        ramp_ms: 0.0,
    };
    let exact = m * g * (n * (n + 1)) as f64 / (2.0 * k);
    let loads = fixed_top(&sys, vec![grav.clone()]);
    let mut st = Simulator::new(sys.clone(), loads, opts(IntegratorKind::Static, 1.0)).unwrap();
    st.step().unwrap();
    let e = st.positions()[n].z - n as f64 * l0;
    eprintln!(
        "chain static elongation error {:.3e}",
        (e - exact).abs() / exact
    );
    assert!((e - exact).abs() / exact < 1e-3, "static {e} vs {exact}");
    for s in 1..=n {
        let dl = st.positions()[s].z - st.positions()[s - 1].z - l0;
        let ex = (n - s + 1) as f64 * m * g / k;
        assert!((dl - ex).abs() / ex < 1e-3);
    }
    // Implicit Euler, run to rest, agrees.
    let loads = fixed_top(&sys, vec![grav]);
    let mut im = Simulator::new(sys, loads, opts(IntegratorKind::Implicit, 2.0)).unwrap();
    for _ in 0..3000 {
        im.step().unwrap();
    }
    let e = im.positions()[n].z - n as f64 * l0;
    eprintln!(
        "chain implicit-to-rest elongation error {:.3e}",
        (e - exact).abs() / exact
    );
    assert!((e - exact).abs() / exact < 1e-3, "implicit {e} vs {exact}");
}
