//! Throughput of one DRLSE iteration: reference (f64, dense), production dense and production
//! narrow band, at 1 and 4 Mpx. Prints a markdown table.
//!
//! `cargo bench -p eyeforge-bench --bench throughput`

use std::time::Instant;

use eyeforge_core::Grid2;
use eyeforge_levelset::{edge_indicator, reference, DrlseParams, Evolver, Padding};

/// A bright disk of radius 0.3·n on a dark background, and an initial circle of radius 0.4·n.
fn scene(n: usize) -> (Grid2<f32>, Grid2<bool>) {
    let c = n as f64 / 2.0;
    let img = Grid2::from_fn(n, n, |r, col| {
        let d = ((r as f64 - c).powi(2) + (col as f64 - c).powi(2)).sqrt() - 0.3 * n as f64;
        (20.0 + 90.0 * (1.0 - d.tanh())) as f32
    });
    let init = Grid2::from_fn(n, n, |r, col| {
        ((r as f64 - c).powi(2) + (col as f64 - c).powi(2)).sqrt() <= 0.4 * n as f64
    });
    (img, init)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs = 7;
    // LEVELSET_BENCH_QUICK=1: production modes only, 4 Mpx, both potentials.
    let quick = std::env::var_os("LEVELSET_BENCH_QUICK").is_some();
    let p = DrlseParams::default();
    println!("threads: {}", rayon::current_num_threads());
    println!();
    println!(
        "| mode | image | median ms / iteration | Mpx-updates/s | pixels updated / iteration |"
    );
    println!("|---|---|---:|---:|---:|");
    let sizes: &[usize] = if quick { &[2048] } else { &[1024, 2048] };
    for &n in sizes {
        let (img, init) = scene(n);
        let px = (n * n) as f64;
        let label = format!("{n}×{n} ({:.0} Mpx)", px / 1e6);
        if quick {
            let edge = edge_indicator(&img, p.sigma as f32, Padding::Replicate);
            for pot in [
                eyeforge_levelset::Potential::DoubleWell,
                eyeforge_levelset::Potential::SingleWell,
            ] {
                let q = DrlseParams {
                    potential: pot,
                    ..p.clone()
                };
                let mut ev = Evolver::new(&edge, &init, &q, false).unwrap();
                ev.step(5);
                let t: Vec<f64> = (0..runs)
                    .map(|_| {
                        let t0 = Instant::now();
                        ev.step(10);
                        t0.elapsed().as_secs_f64() / 10.0
                    })
                    .collect();
                let m = median(t);
                println!(
                    "| production dense {pot:?} | {label} | {:.2} | {:.0} | {} |",
                    m * 1e3,
                    px / m / 1e6,
                    n * n
                );
            }
            continue;
        }

        // Reference f64, dense: one iteration per run (it is slow).
        let img64 = img.map(|&v| v as f64);
        let e64 = reference::edge_indicator(&img64, p.sigma);
        let mut phi = reference::initial_phi(&init, p.c0);
        reference::drlse_edge(&mut phi, &e64, &p, 1);
        let t: Vec<f64> = (0..runs.min(5))
            .map(|_| {
                let t0 = Instant::now();
                reference::drlse_edge(&mut phi, &e64, &p, 1);
                t0.elapsed().as_secs_f64()
            })
            .collect();
        let m = median(t);
        println!(
            "| reference f64 dense | {label} | {:.1} | {:.1} | {} |",
            m * 1e3,
            px / m / 1e6,
            n * n
        );

        let edge = edge_indicator(&img, p.sigma as f32, Padding::Replicate);
        for (name, nb) in [
            ("production dense", false),
            ("production narrow band", true),
        ] {
            let mut ev = Evolver::new(&edge, &init, &p, nb).unwrap();
            ev.step(20); // warm-up, and a front that is no longer a binary step
            let iters = if nb { 50 } else { 10 };
            let mut band = 0;
            let t: Vec<f64> = (0..runs)
                .map(|_| {
                    let t0 = Instant::now();
                    ev.step(iters);
                    band = ev.band_px();
                    t0.elapsed().as_secs_f64() / iters as f64
                })
                .collect();
            let m = median(t);
            println!(
                "| {name} | {label} | {:.2} | {:.0} | {} |",
                m * 1e3,
                px / m / 1e6,
                band
            );
        }
    }
    println!();
    println!("Mpx-updates/s = image pixels / time per iteration (for the narrow band: the dense-equivalent rate).");
}
