//! `eyeforge bench simulate`: steps per second and real-time factor of every integrator on the
//! 420-vertex Navarro lens and on a 100 000-vertex lens surface, at a 1 ms step.
//!
//! Each surface carries the default loads of `eyeforge simulate` (equator fixed, anterior press,
//! posterior pull, ramped over 20 ms) and the default lens material. Each row is timed over
//! `runs` repetitions (median reported) of a batch of steps started after a warm-up. Explicit
//! integrators beyond their stable step are sub-stepped, and their 1 ms step costs all its
//! sub-steps. The static row times one equilibrium solve (Newton + CG) from rest.

use std::time::Instant;

use anyhow::Result;
use eyeforge_pipeline::model::{schematic, SchematicEye};
use eyeforge_pipeline::sim::{
    scale_masses_to_step, simplify, IntegratorKind, Loads, Material, Preconditioner, SimOptions,
    Simulator, SpringSystem,
};
use eyeforge_pipeline::simulate::default_loads;

/// CPU time of this thread, s (`/proc/thread-self/schedstat`, ns on the CPU), so that the
/// numbers mean the cost of the work on a machine shared with other jobs.
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|t| t.parse::<u64>().ok())
        })
        .map_or(f64::NAN, |ns| ns as f64 * 1e-9)
}

/// Wall and CPU seconds since creation.
struct Clock(Instant, f64);

impl Clock {
    fn start() -> Self {
        Clock(Instant::now(), cpu_s())
    }
    fn stop(&self) -> (f64, f64) {
        (self.0.elapsed().as_secs_f64(), cpu_s() - self.1)
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

struct Timing {
    /// Wall and CPU time of the first step from rest of a fresh simulator (implicit: no warm
    /// start).
    cold_wall_s: f64,
    cold_cpu_s: f64,
    cold_cg: usize,
    substeps: usize,
    sub_wall_s: f64,
    step_wall_s: f64,
    step_cpu_s: f64,
    cg: f64,
}

struct Row {
    surface: String,
    vertices: usize,
    integrator: String,
    t: Timing,
}

fn time_integrator(
    sys: &SpringSystem,
    loads: &Loads,
    integ: IntegratorKind,
    runs: usize,
    budget_s: f64,
    cg_tolerance: f64,
    preconditioner: Preconditioner,
) -> Result<Timing> {
    // The stability estimate with the material's damping, as `eyeforge simulate` makes it.
    let mat = Material::default();
    let opts = SimOptions {
        integrator: integ,
        dt_ms: 1.0,
        substep: true,
        cg_tolerance,
        preconditioner,
        damping_ratio: mat.spring_damping_ratio,
        particle_damping_per_ms: mat.particle_damping_per_ms,
        ..SimOptions::default()
    };
    let proto = Simulator::new(sys.clone(), loads.clone(), opts.clone())?;
    let substeps = proto.substeps();
    if integ == IntegratorKind::Static {
        let mut times = Vec::new();
        let mut cpus = Vec::new();
        let mut cg = Vec::new();
        for _ in 0..runs {
            let mut s = Simulator::new(
                sys.clone(),
                loads.clone(),
                SimOptions {
                    dt_ms: 30.0,
                    ..opts.clone()
                },
            )?;
            let c = Clock::start();
            s.step()?;
            let (w, u) = c.stop();
            times.push(w);
            cpus.push(u);
            cg.push(s.last_stats().cg_iterations as f64);
        }
        let t = median(times);
        return Ok(Timing {
            cold_wall_s: f64::NAN,
            cold_cpu_s: f64::NAN,
            cold_cg: 0,
            substeps: 1,
            sub_wall_s: t,
            step_wall_s: t,
            step_cpu_s: median(cpus),
            cg: median(cg),
        });
    }
    // The first step from rest (cold: nothing to warm-start from), then warm up into the
    // loaded regime (5 steps in all), estimate the cost of one sub-step.
    let mut sim = proto;
    let c = Clock::start();
    sim.step()?;
    let (cold_wall_s, cold_cpu_s) = c.stop();
    let cold_cg = sim.last_stats().cg_iterations;
    for _ in 1..5 {
        sim.step()?;
    }
    let t0 = Instant::now();
    sim.step()?;
    let one = t0.elapsed().as_secs_f64();
    // Batch: as many whole steps as fit the budget (at least 1); for very long sub-stepped
    // steps, time a batch of sub-steps through a 1-sub-step simulator at the same h.
    let mut times = Vec::new();
    let mut cg = Vec::new();
    if one * runs as f64 <= 4.0 * budget_s || substeps == 1 {
        let batch = ((budget_s / runs as f64 / one.max(1e-9)) as usize).clamp(1, 200_000);
        let mut cpus = Vec::new();
        for _ in 0..runs {
            let c = Clock::start();
            let mut it = 0;
            for _ in 0..batch {
                sim.step()?;
                it += sim.last_stats().cg_iterations;
            }
            let (w, u) = c.stop();
            times.push(w / batch as f64);
            cpus.push(u / batch as f64);
            cg.push(it as f64 / batch as f64);
        }
        let step = median(times);
        Ok(Timing {
            cold_wall_s,
            cold_cpu_s,
            cold_cg,
            substeps,
            sub_wall_s: step / substeps as f64,
            step_wall_s: step,
            step_cpu_s: median(cpus),
            cg: median(cg),
        })
    } else {
        let h = 1.0 / substeps as f64;
        let mut sub = Simulator::new(
            sys.clone(),
            loads.clone(),
            SimOptions {
                dt_ms: h,
                substep: false,
                ..opts
            },
        )?;
        for _ in 0..5 {
            sub.step()?;
        }
        let t0 = Instant::now();
        sub.step()?;
        let one = t0.elapsed().as_secs_f64();
        let batch = ((budget_s / runs as f64 / one.max(1e-9)) as usize).clamp(1, 200_000);
        let mut cpus = Vec::new();
        for _ in 0..runs {
            let c = Clock::start();
            for _ in 0..batch {
                sub.step()?;
            }
            let (w, u) = c.stop();
            times.push(w / batch as f64);
            cpus.push(u / batch as f64);
        }
        let t = median(times);
        let k = substeps as f64;
        Ok(Timing {
            cold_wall_s,
            cold_cpu_s,
            cold_cg,
            substeps,
            sub_wall_s: t,
            step_wall_s: t * k,
            step_cpu_s: median(cpus) * k,
            cg: 0.0,
        })
    }
}

/// Runs the benchmark and prints the table.
#[allow(clippy::too_many_arguments)]
pub fn bench_simulate(
    runs: usize,
    big: usize,
    only: &[String],
    big_only: bool,
    big_oversample: f64,
    cg_tolerance: f64,
    preconditioner: Preconditioner,
    mass_scale_dt: f64,
    quiet: bool,
) -> Result<()> {
    let model = schematic(SchematicEye::Navarro, None)?;
    let fine = model
        .surface("lens", eyeforge_pipeline::simulate::DEFAULT_MAX_EDGE_MM)?
        .expect("the Navarro eye has a lens");
    let (l420, _) = simplify(&fine, 420)?;
    let mut surfaces = Vec::new();
    if !big_only {
        surfaces.push(("Navarro lens".to_string(), l420));
    }
    if big > 0 {
        // The surface `eyeforge simulate --target-vertices big` makes, with the oversampling
        // asked for: finer revolutions until one has more than `big_oversample × big` vertices,
        // then simplified to exactly `big`.
        let (m, edge) = eyeforge_pipeline::simulate::surface_for_target(
            &model,
            "Navarro",
            "lens",
            None,
            big,
            big_oversample.max(1.0),
        )?;
        let (mb, _) = simplify(&m, big)?;
        let (worst, median) = smallest_angles(&mb);
        surfaces.push((
            format!(
                "Navarro lens (revolved at {edge:.4} mm: {} vertices, simplified; smallest angle {worst:.1}°, median smallest angle {median:.1}°)",
                m.vertices.len()
            ),
            mb,
        ));
    }
    println!("median of {runs} runs (1 run for the static solve of surfaces over 10 000 vertices); dt = 1 ms; default loads and lens material of `eyeforge simulate`; CG tolerance {cg_tolerance:e}, preconditioner {preconditioner:?} (auto: multigrid from {} free particles); wall = elapsed time, cpu = this thread's CPU time (the machine is shared)", eyeforge_pipeline::sim::simulator::AUTO_MULTIGRID_PARTICLES);
    println!("implicit rows: the median over the timed batches of consecutive steps after the first 5 of one run (each CG warm-started from the previous step's velocity change); 'implicit, cold first step': the first step from rest of a fresh simulator (nothing to warm-start from; one run; cpu shown from 10 ms up, the CPU clock being too coarse below)");
    println!();
    println!("| surface | vertices | integrator | sub-steps per 1 ms | wall per sub-step (us) | wall per 1 ms step (ms) | cpu per 1 ms step (ms) | steps/s (wall) | real-time factor (wall) | real-time factor (cpu) | CG iterations per step |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mat = Material::default();
    for (name, mesh) in &surfaces {
        let sys = SpringSystem::from_surface(mesh, &mat)?;
        let loads = Loads::resolve(&default_loads(), &sys)?;
        // Explicit integrators on the mass-scaled system too (small surfaces, when asked).
        let mut variants: Vec<(String, SpringSystem, IntegratorKind)> = Vec::new();
        for integ in [
            IntegratorKind::Symplectic,
            IntegratorKind::Verlet,
            IntegratorKind::Implicit,
            IntegratorKind::Static,
        ] {
            variants.push((integ.name().to_string(), sys.clone(), integ));
        }
        if mass_scale_dt > 0.0 && sys.len() <= 10_000 {
            let opts = SimOptions {
                damping_ratio: mat.spring_damping_ratio,
                particle_damping_per_ms: mat.particle_damping_per_ms,
                ..SimOptions::default()
            };
            let (scaled, rep, stable) = scale_masses_to_step(&sys, &opts, mass_scale_dt)?;
            for integ in [IntegratorKind::Symplectic, IntegratorKind::Verlet] {
                variants.push((
                    format!(
                        "{}, mass-scaled to a {mass_scale_dt} ms stable step (+{:.1}% mass on {} of {} particles; estimate {stable:.3} ms)",
                        integ.name(),
                        100.0 * rep.added_mass_fraction,
                        rep.scaled_particles,
                        sys.len()
                    ),
                    scaled.clone(),
                    integ,
                ));
            }
        }
        for (label, sys, integ) in &variants {
            let integ = *integ;
            if !only.is_empty() && !only.iter().any(|o| o == integ.name()) {
                continue;
            }
            if !quiet {
                eprintln!("timing {label} on {name} ({} vertices)...", sys.len());
            }
            let budget = if sys.len() > 10_000 { 3.0 } else { 1.0 };
            let r = if integ == IntegratorKind::Static && sys.len() > 10_000 {
                1
            } else {
                runs
            };
            let c = Clock::start();
            let t = match time_integrator(
                sys,
                &loads,
                integ,
                r,
                budget,
                cg_tolerance,
                preconditioner,
            ) {
                Ok(t) => t,
                Err(e) => {
                    let (w, u) = c.stop();
                    println!(
                        "| {name} | {} | {label} | failed after {w:.1} s wall, {u:.1} s cpu: {e} |",
                        sys.len(),
                    );
                    continue;
                }
            };
            let cold = (t.cold_wall_s, t.cold_cpu_s, t.cold_cg);
            print_row(&Row {
                surface: name.clone(),
                vertices: sys.len(),
                integrator: label.clone(),
                t,
            });
            if integ == IntegratorKind::Implicit {
                // One step: the CPU clock ticks too coarsely for a sub-millisecond one, so
                // the cpu column is left empty below 10 ms.
                let cpu = if cold.1 >= 0.01 {
                    format!("{:.4}", cold.1 * 1e3)
                } else {
                    String::new()
                };
                let rtf = if cold.1 >= 0.01 {
                    format!("{:.1}x", 1e-3 / cold.1)
                } else {
                    String::new()
                };
                println!(
                    "| {name} | {} | implicit, cold first step | 1 | {:.2} | {:.4} | {cpu} | | {:.1}x | {rtf} | {} |",
                    sys.len(),
                    cold.0 * 1e6,
                    cold.0 * 1e3,
                    1e-3 / cold.0,
                    cold.2
                );
            }
        }
    }
    Ok(())
}

/// The smallest interior angle of the worst triangle and the median over the triangles of each
/// triangle's smallest angle, degrees (60° for equilateral triangles).
fn smallest_angles(m: &eyeforge_pipeline::geometry::TriMesh) -> (f64, f64) {
    let mut a: Vec<f64> = m
        .triangles
        .iter()
        .map(|t| {
            let p = t.map(|i| m.vertices[i as usize]);
            (0..3)
                .map(|k| {
                    let (u, v) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                    u.angle(&v).to_degrees()
                })
                .fold(f64::MAX, f64::min)
        })
        .collect();
    a.sort_by(f64::total_cmp);
    (
        a.first().copied().unwrap_or(f64::NAN),
        a.get(a.len() / 2).copied().unwrap_or(f64::NAN),
    )
}

fn print_row(r: &Row) {
    use std::io::Write;
    let t = &r.t;
    let (rate, rtf, rtf_cpu) = if r.integrator == "static" {
        (
            "n/a (one equilibrium solve)".to_string(),
            "n/a".to_string(),
            "n/a".to_string(),
        )
    } else {
        (
            format!("{:.0}", 1.0 / t.step_wall_s),
            format!("{:.1}x", 1e-3 / t.step_wall_s),
            format!("{:.1}x", 1e-3 / t.step_cpu_s),
        )
    };
    println!(
        "| {} | {} | {} | {} | {:.2} | {:.4} | {:.4} | {} | {} | {} | {} |",
        r.surface,
        r.vertices,
        r.integrator,
        t.substeps,
        t.sub_wall_s * 1e6,
        t.step_wall_s * 1e3,
        t.step_cpu_s * 1e3,
        rate,
        rtf,
        rtf_cpu,
        if t.cg > 0.0 {
            format!("{:.0}", t.cg)
        } else {
            "-".into()
        }
    );
    let _ = std::io::stdout().flush();
}
