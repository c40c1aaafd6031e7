//! Speed diagnostics of the simulator (not a test; numbers vary with the machine's load).
//!
//! * `cargo run --release -p eyeforge-bench --example sim_diag`: the 420-vertex lens: which springs
//!   set `ω_max`, the volume term's share, the CPU time of one force evaluation and of a 1 ms
//!   explicit step (`micro`: the force evaluation alone, for callgrind).
//! * `… --example sim_diag big [TOL]`: 12 implicit steps of the 100 000-vertex lens (time, CG
//!   iterations).
//! * `… --example sim_diag big acc`: accuracy of the CG tolerance: 20 implicit steps at several
//!   tolerances and both preconditioners against a 1e-7 multigrid reference (max position
//!   difference), with the CPU time of the cold first step and the median step.
//! * `… --example sim_diag big static`: one static solve of the 100 000-vertex lens (multigrid).
//!
//! `DIAG_VERTICES=N` sets the size of the large surface (default 100 000), `DIAG_OVERSAMPLE=F`
//! how many times more vertices the revolution it is simplified from has (default 4, as
//! `eyeforge bench simulate --big-oversample`; 1 gives the sliver-laden surface of earlier
//! sessions).

use std::time::Instant;

use eyeforge_model::{schematic, SchematicEye};
use eyeforge_sim::{
    simplify, IntegratorKind, Loads, Material, SimOptions, Simulator, SpringSystem,
};

fn main() {
    if std::env::args().nth(1).as_deref() == Some("big") {
        return big();
    }
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let fine = m
        .surfaces(0.15)
        .unwrap()
        .into_iter()
        .find(|(n, _)| n == "lens")
        .unwrap()
        .1;
    let (l420, rep) = simplify(&fine, 420).unwrap();
    println!("simplified: {rep:?}");
    let mat = Material::default();
    let sys = SpringSystem::from_surface(&l420, &mat).unwrap();
    println!(
        "{} particles, {} springs ({} structural), {} triangles",
        sys.len(),
        sys.springs.len(),
        sys.structural,
        sys.triangles.len()
    );
    // Per-spring two-particle bound k (1/m_i + 1/m_j).
    let mut w: Vec<(f64, usize)> = sys
        .springs
        .iter()
        .enumerate()
        .map(|(k, s)| {
            (
                s.k * (1.0 / sys.mass[s.i as usize] + 1.0 / sys.mass[s.j as usize]),
                k,
            )
        })
        .collect();
    w.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(l, k) in w.iter().take(5) {
        let s = sys.springs[k];
        let (pi, pj) = (sys.rest[s.i as usize], sys.rest[s.j as usize]);
        println!(
            "spring {k} at (r, z) = ({:.2}, {:.2}) mm: lambda2 {l:.3} (omega {:.3}) k {:.3e} rest {:.4} m_i {:.3e} m_j {:.3e}",
            (0.5 * (pi + pj)).xy().norm(),
            0.5 * (pi.z + pj.z),
            l.sqrt(),
            s.k,
            s.rest,
            sys.mass[s.i as usize],
            sys.mass[s.j as usize]
        );
    }
    let rests: Vec<f64> = sys.springs.iter().map(|s| s.rest).collect();
    let (mn, mx) = rests
        .iter()
        .fold((f64::MAX, 0.0f64), |a, &r| (a.0.min(r), a.1.max(r)));
    println!(
        "edge lengths {mn:.4}..{mx:.4}; masses {:.3e}..{:.3e}",
        sys.mass.iter().cloned().fold(f64::MAX, f64::min),
        sys.mass.iter().cloned().fold(0.0, f64::max)
    );
    // Volume term alone: lambda ~ K/V0 sum |g|^2/m.
    if let Some(vt) = sys.volume {
        let mut g = vec![nalgebra::Vector3::zeros(); sys.len()];
        for t in &sys.triangles {
            let [a, b, c] = t.map(|i| sys.rest[i as usize]);
            g[t[0] as usize] += b.cross(&c) / 6.0;
            g[t[1] as usize] += c.cross(&a) / 6.0;
            g[t[2] as usize] += a.cross(&b) / 6.0;
        }
        let l: f64 = g
            .iter()
            .zip(&sys.mass)
            .map(|(g, m)| g.norm_squared() / m)
            .sum::<f64>()
            * vt.bulk_modulus
            / vt.rest_volume;
        println!("volume term alone: lambda {l:.3} omega {:.3}", l.sqrt());
    }
    for (name, vol) in [("with volume", true), ("without volume", false)] {
        let mut s2 = sys.clone();
        if !vol {
            s2.volume = None;
        }
        let sim = Simulator::new(
            s2,
            Loads::default(),
            SimOptions {
                integrator: IntegratorKind::Verlet,
                dt_ms: 1.0,
                substep: true,
                damping_ratio: mat.spring_damping_ratio,
                ..SimOptions::default()
            },
        )
        .unwrap();
        println!(
            "{name}: omega_max {:.3} rad/ms, stable {:.4} ms, substeps {}",
            sim.omega_max(),
            sim.stable_dt().unwrap(),
            sim.substeps()
        );
    }
    {
        let x: Vec<nalgebra::Vector3<f64>> = sys
            .rest
            .iter()
            .enumerate()
            .map(|(i, p)| p * 0.99 + nalgebra::Vector3::new((i as f64).sin(), 0.0, 0.0) * 0.01)
            .collect();
        let v = vec![nalgebra::Vector3::new(0.01, 0.0, 0.0); sys.len()];
        let mut f = v.clone();
        let mut g = Vec::new();
        let micro = std::env::args().nth(1).as_deref() == Some("micro");
        for round in 0..3 {
            let n = if micro { 2000 } else { 50000 };
            let t = cpu_s();
            for _ in 0..n {
                sys.internal_forces(&x, &v, &mut f, &mut g);
            }
            let a = (cpu_s() - t) / n as f64;
            let t = cpu_s();
            for _ in 0..n {
                sys.internal_forces(&x, &v, &mut f, &mut g);
            }
            let b = (cpu_s() - t) / n as f64;
            println!(
                "round {round}: reference {:.2} us, kernel {:.2} us",
                a * 1e6,
                b * 1e6
            );
        }
        if micro {
            return;
        }
    }
    let loads = Loads::resolve(&eyeforge_sim::loads::default_loads(), &sys).unwrap();
    for integ in [IntegratorKind::Symplectic, IntegratorKind::Verlet] {
        let mut sim = Simulator::new(
            sys.clone(),
            loads.clone(),
            SimOptions {
                integrator: integ,
                dt_ms: 1.0,
                substep: true,
                damping_ratio: mat.spring_damping_ratio,
                ..SimOptions::default()
            },
        )
        .unwrap();
        for _ in 0..100 {
            sim.step().unwrap();
        }
        let n = 20000;
        let t = cpu_s();
        for _ in 0..n {
            sim.step().unwrap();
        }
        let dt = (cpu_s() - t) / n as f64;
        println!(
            "{} (default loads, stable step {:.4} ms, omega_max {:.3} rad/ms): {:.2} us per 1 ms step ({} substeps, {:.2} us each), max disp {:.4}",
            integ.name(),
            sim.stable_dt().unwrap(),
            sim.omega_max(),
            dt * 1e6,
            sim.substeps(),
            dt * 1e6 / sim.substeps() as f64,
            sim.max_displacement()
        );
    }
}

fn big() {
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let lens = |edge: f64| {
        m.surfaces(edge)
            .unwrap()
            .into_iter()
            .find(|(n, _)| n == "lens")
            .unwrap()
            .1
    };
    let nbig: usize = std::env::var("DIAG_VERTICES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let mut edge = 0.15;
    let mut mesh = lens(edge);
    let over: f64 = std::env::var("DIAG_OVERSAMPLE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(4.0);
    while (mesh.vertices.len() as f64) <= nbig as f64 * over {
        edge *= 0.8;
        mesh = lens(edge);
    }
    let t = Instant::now();
    let (mb, _) = simplify(&mesh, nbig).unwrap();
    eprintln!("simplify {:.1} s", t.elapsed().as_secs_f64());
    let sys = SpringSystem::from_surface(&mb, &Material::default()).unwrap();
    let mut gaps: Vec<u32> = sys.springs.iter().map(|s| s.j - s.i).collect();
    gaps.sort_unstable();
    println!(
        "{} springs; |i - j| median {} p90 {} p99 {}",
        gaps.len(),
        gaps[gaps.len() / 2],
        gaps[gaps.len() * 9 / 10],
        gaps[gaps.len() * 99 / 100]
    );
    let loads = Loads::resolve(&eyeforge_sim::loads::default_loads(), &sys).unwrap();
    if std::env::args().nth(2).as_deref() == Some("static") {
        let pc = eyeforge_sim::Preconditioner::Multigrid;
        let mut sim = Simulator::new(
            sys.clone(),
            loads.clone(),
            SimOptions {
                integrator: IntegratorKind::Static,
                dt_ms: 30.0,
                preconditioner: pc,
                ..SimOptions::default()
            },
        )
        .unwrap();
        let t = cpu_s();
        let w = Instant::now();
        let r = sim.step();
        println!(
            "static {pc:?}: {:?} in {:.1} s cpu, {:.1} s wall, {:?}, max disp {:.4}",
            r.err(),
            cpu_s() - t,
            w.elapsed().as_secs_f64(),
            sim.last_stats(),
            sim.max_displacement()
        );
        return;
    }
    if std::env::args().nth(2).as_deref() == Some("acc") {
        use eyeforge_sim::Preconditioner::{BlockJacobi, Multigrid};
        let steps = 20;
        let run = |tol: f64, pc: eyeforge_sim::Preconditioner| {
            let mut sim = Simulator::new(
                sys.clone(),
                loads.clone(),
                SimOptions {
                    integrator: IntegratorKind::Implicit,
                    dt_ms: 1.0,
                    cg_tolerance: tol,
                    preconditioner: pc,
                    cg_max_iterations: 20000,
                    ..SimOptions::default()
                },
            )
            .unwrap();
            let mut cpu = Vec::new();
            let mut its = Vec::new();
            let mut traj = Vec::new();
            for _ in 0..steps {
                let t = cpu_s();
                sim.step().unwrap();
                cpu.push(cpu_s() - t);
                its.push(sim.last_stats().cg_iterations);
                traj.push(sim.positions().to_vec());
            }
            (traj, cpu, its, sim.max_displacement())
        };
        let (xr, cr, ir, dref) = run(1e-7, Multigrid);
        println!(
            "reference 1e-7 multigrid: max disp {dref:.5} mm, mean its {:.0}, mean cpu {:.0} ms",
            ir.iter().sum::<usize>() as f64 / steps as f64,
            cr.iter().sum::<f64>() / steps as f64 * 1e3
        );
        let cases: Vec<(f64, eyeforge_sim::Preconditioner)> =
            match std::env::args().nth(3).as_deref() {
                Some("quick") => vec![(1e-7, BlockJacobi), (1e-4, BlockJacobi), (1e-4, Multigrid)],
                _ => vec![
                    (1e-7, BlockJacobi),
                    (1e-4, BlockJacobi),
                    (1e-4, Multigrid),
                    (1e-3, Multigrid),
                    (1e-2, Multigrid),
                    (1e-2, BlockJacobi),
                ],
            };
        for (tol, pc) in cases {
            let (x, mut c, i, _) = run(tol, pc);
            let err: Vec<f64> = x
                .iter()
                .zip(&xr)
                .map(|(xs, rs)| {
                    xs.iter()
                        .zip(rs)
                        .map(|(a, b)| (a - b).norm())
                        .fold(0.0, f64::max)
                })
                .collect();
            let first = c[0];
            c.sort_by(f64::total_cmp);
            println!("tol {tol:e} {pc:?}: max |x - x_ref| after steps 1, 5, 10, 20: {:.2e} {:.2e} {:.2e} {:.2e} mm (final {:.2e} of max disp); cold first step {:.0} ms cpu ({} its), median step {:.0} ms cpu, its {:?}", err[0], err[4], err[9], err[19], err[19] / dref, first * 1e3, i[0], c[c.len() / 2] * 1e3, i);
        }
        return;
    }
    let tol: f64 = std::env::args().nth(2).map_or(1e-4, |s| s.parse().unwrap());
    let mut sim = Simulator::new(
        sys,
        loads,
        SimOptions {
            integrator: IntegratorKind::Implicit,
            dt_ms: 1.0,
            cg_tolerance: tol,
            ..SimOptions::default()
        },
    )
    .unwrap();
    for k in 0..12 {
        let t = Instant::now();
        sim.step().unwrap();
        println!(
            "step {k}: {:.1} ms, {} CG iterations, max disp {:.5}",
            t.elapsed().as_secs_f64() * 1e3,
            sim.last_stats().cg_iterations,
            sim.max_displacement()
        );
    }
}

/// This thread's CPU time, s.
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").unwrap();
    s.split_whitespace().next().unwrap().parse::<u64>().unwrap() as f64 * 1e-9
}
