//! `bench accuracy` and `bench score`: the segmentation against the phantom's truth. Dice,
//! boundary distances and signed offsets per structure over many phantoms (each `--init`
//! mode, the tuning seeds apart from the held-out seeds and looks), or of one segmentation.
//! The phantoms of each seed ([`accuracy_params`]) are those of `bench model` too.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use eyeforge_pipeline::phantom_gen::{Camera, Damage, PhantomParams, Style};

use super::median;

pub(super) fn score(phantom: &std::path::Path, seg: &std::path::Path) -> Result<()> {
    // A missing or malformed input is bad input (exit 2), named with what it should be.
    let read = |p: &PathBuf| std::fs::read(p).map_err(|e| eyeforge_pipeline::Error::read(p, e));
    let bad = |p: &PathBuf, what: &str, e: serde_json::Error| {
        eyeforge_pipeline::Error::Usage(format!("{}: not {what}: {e}", p.display()))
    };
    let tp = phantom.join("truth.json");
    let truth: eyeforge_pipeline::phantom_gen::Truth =
        serde_json::from_slice(&read(&tp)?).map_err(|e| bad(&tp, "a phantom's truth.json", e))?;
    let sp = seg.join("contours.json");
    let seg: eyeforge_pipeline::segment::Segmentation = serde_json::from_slice(&read(&sp)?)
        .map_err(|e| bad(&sp, "a segmentation's contours.json", e))?;
    let ph = eyeforge_pipeline::phantom::generate(&truth.params)?;
    println!("| structure | Dice | mean boundary (px) | Hausdorff (px) | iterations |");
    println!("|---|---|---|---|---|");
    for a in eyeforge_pipeline::phantom::accuracy(&ph, &seg) {
        println!(
            "| {} | {:.4} | {:.3} | {:.2} | {} |",
            a.name, a.dice, a.mean_boundary_px, a.hausdorff_px, a.iterations
        );
    }
    Ok(())
}

/// The phantom of accuracy-benchmark row `seed`. Up to [`TUNED_LOOK_SEEDS`] the two looks the
/// parameters were chosen on alternate (histology on even seeds, cryosection on odd, both from
/// a scanner); later seeds cycle through six looks never tuned on: a gross photograph;
/// histology, cryosection and gross from a phone; a thick histology section (2×) and a thin
/// cryosection (0.5×), both torn. Damage follows the seed in every look.
pub fn accuracy_params(seed: u64, px_per_mm: f64) -> PhantomParams {
    let mut thickness = None;
    let mut torn = false;
    let (style, camera) = if seed <= TUNED_LOOK_SEEDS {
        let style = if seed.is_multiple_of(2) {
            Style::Histology
        } else {
            Style::Cryosection
        };
        (style, Camera::Scanner)
    } else {
        match (seed - TUNED_LOOK_SEEDS - 1) % 6 {
            0 => (Style::Gross, Camera::Scanner),
            1 => (Style::Histology, Camera::Phone),
            2 => (Style::Cryosection, Camera::Phone),
            3 => (Style::Gross, Camera::Phone),
            4 => {
                (thickness, torn) = (Some(2.0), true);
                (Style::Histology, Camera::Scanner)
            }
            _ => {
                (thickness, torn) = (Some(0.5), true);
                (Style::Cryosection, Camera::Scanner)
            }
        }
    };
    PhantomParams {
        seed,
        px_per_mm,
        style,
        camera,
        damage: Damage {
            wall_deformation: seed.is_multiple_of(3),
            lens_tilt: seed % 3 == 1,
            lens_cracks: seed % 5 == 2,
            retina_fold: seed % 4 == 3,
            wall_tear: torn,
        },
        jpeg_quality: (seed % 4 == 1).then_some(85),
        section_thickness: thickness,
        ..PhantomParams::default()
    }
}

/// `--init` of `bench accuracy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InitArg {
    /// From the image alone.
    Auto,
    /// The automatic regions with the tuned parameters.
    AutoTuned,
    /// What a person draws in a minute (a box, two small circles, strokes), with the
    /// parameters chosen from the image.
    Rough,
    /// The phantom's inset true outlines (an oracle).
    Oracle,
}

impl InitArg {
    /// The pipeline's mode.
    pub fn mode(self) -> eyeforge_pipeline::phantom::InitMode {
        use eyeforge_pipeline::phantom::InitMode as M;
        match self {
            InitArg::Auto => M::Auto,
            InitArg::AutoTuned => M::AutoTuned,
            InitArg::Rough => M::Rough,
            InitArg::Oracle => M::Oracle,
        }
    }
}

pub(super) fn bench_accuracy(
    seeds: u64,
    px_per_mm: f64,
    json: Option<PathBuf>,
    init: &[InitArg],
) -> Result<()> {
    let mut all = Vec::new();
    for (k, mode) in init.iter().map(|m| m.mode()).enumerate() {
        let mut rows = Vec::new();
        let mut failed = Vec::new();
        for seed in 1..=seeds {
            let params = accuracy_params(seed, px_per_mm);
            let t0 = Instant::now();
            match eyeforge_pipeline::phantom::segment_phantom_with(&params, mode) {
                Ok((_, acc)) => rows.push((seed, params.style, t0.elapsed().as_secs_f64(), acc)),
                Err(e) => failed.push(format!("seed {seed}: {e}")),
            }
        }
        if k > 0 {
            println!();
        }
        println!(
            "--init {}: {} of {seeds} phantoms segmented{}",
            mode.name(),
            rows.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(" (failed: {})", failed.join("; "))
            }
        );
        println!();
        accuracy_table(&rows);
        println!();
        subset_table(&rows);
        let mut secs: Vec<f64> = rows.iter().map(|r| r.2).collect();
        println!(
            "\nmedian time per phantom (generate + initialise + segment all structures): {:.2} s",
            median(&mut secs)
        );
        for (seed, style, s, acc) in rows {
            all.push(serde_json::json!({
                "init": mode.name(), "seed": seed, "style": format!("{style:?}"),
                "seconds": s, "structures": acc,
            }));
        }
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&all)?)
            .with_context(|| path.display().to_string())?;
    }
    Ok(())
}

/// One phantom of `bench accuracy`: seed, style, seconds, and each structure's accuracy.
type AccuracyRow = (
    u64,
    Style,
    f64,
    Vec<eyeforge_pipeline::phantom::StructureAccuracy>,
);

/// The structures `bench accuracy` scores, in its tables' order.
const SCORED: [&str; 5] = eyeforge_pipeline::core::Structure::NAMES;

/// Seeds up to this one are those the segmentation's parameters were chosen on; later seeds
/// are held out, and `bench accuracy` scores them apart (the any-slice issue §6).
pub const TUNING_SEEDS: u64 = 20;

/// Seeds up to this one have the looks the parameters were chosen on; later ones have looks
/// never tuned on ([`accuracy_params`]).
pub const TUNED_LOOK_SEEDS: u64 = 40;

/// Whether row `r`'s phantom is from `camera` with the usual section thickness.
fn usual(r: &AccuracyRow, camera: Camera) -> bool {
    let p = accuracy_params(r.0, 20.0);
    p.camera == camera && p.section_thickness.is_none()
}

/// The medians of `bench accuracy` per subset of `rows`: the tuning seeds, the held-out
/// seeds, and each look. Cells: Dice median / mean boundary distance median (px).
fn subset_table(rows: &[AccuracyRow]) {
    let names = SCORED;
    println!(
        "| subset | phantoms | {} |",
        names
            .map(|n| format!("{n} Dice / mean boundary px"))
            .join(" | ")
    );
    println!("|---|---|{}", "---|".repeat(names.len()));
    type Keep = fn(&AccuracyRow) -> bool;
    let subsets: [(String, Keep); 8] = [
        (format!("seeds 1–{TUNING_SEEDS} (tuned on)"), |r| {
            r.0 <= TUNING_SEEDS
        }),
        (
            format!(
                "seeds {}–{TUNED_LOOK_SEEDS} (held out, looks tuned on)",
                TUNING_SEEDS + 1
            ),
            |r| r.0 > TUNING_SEEDS && r.0 <= TUNED_LOOK_SEEDS,
        ),
        (
            format!("seeds {}+ (looks never tuned on)", TUNED_LOOK_SEEDS + 1),
            |r| r.0 > TUNED_LOOK_SEEDS,
        ),
        ("histology look, scanner".into(), |r| {
            r.1 == Style::Histology && usual(r, Camera::Scanner)
        }),
        ("cryosection look, scanner".into(), |r| {
            r.1 == Style::Cryosection && usual(r, Camera::Scanner)
        }),
        ("gross look (any camera)".into(), |r| r.1 == Style::Gross),
        ("phone camera (any look)".into(), |r| {
            accuracy_params(r.0, 20.0).camera == Camera::Phone
        }),
        ("thick or thin section, torn wall".into(), |r| {
            accuracy_params(r.0, 20.0).section_thickness.is_some()
        }),
    ];
    for (label, keep) in subsets {
        let sub: Vec<_> = rows.iter().filter(|r| keep(r)).collect();
        if sub.is_empty() {
            continue;
        }
        let cells: Vec<String> = names
            .iter()
            .map(|name| {
                let (mut dice, mut mbd) = (Vec::new(), Vec::new());
                for a in sub
                    .iter()
                    .flat_map(|r| r.3.iter())
                    .filter(|a| a.name == *name)
                {
                    dice.push(a.dice);
                    mbd.push(a.mean_boundary_px);
                }
                if dice.is_empty() {
                    "–".into()
                } else {
                    format!("{:.3} / {:.2}", median(&mut dice), median(&mut mbd))
                }
            })
            .collect();
        println!("| {label} | {} | {} |", sub.len(), cells.join(" | "));
    }
}

/// The per-structure table of `bench accuracy` over `rows`.
fn accuracy_table(rows: &[AccuracyRow]) {
    let names = SCORED;
    println!("| structure | phantoms | Dice min | Dice median | mean boundary max (px) | mean boundary median (px) | Hausdorff max (px) | Hausdorff median (px) | signed offset min / median / max (px) |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for name in names {
        let mut dice = Vec::new();
        let mut mbd = Vec::new();
        let mut hd = Vec::new();
        let mut off = Vec::new();
        for (_, _, _, acc) in rows {
            if let Some(a) = acc.iter().find(|a| a.name == name) {
                dice.push(a.dice);
                mbd.push(a.mean_boundary_px);
                hd.push(a.hausdorff_px);
                off.push(a.mean_offset_px);
            }
        }
        if dice.is_empty() {
            continue;
        }
        let min = dice.iter().copied().fold(f64::INFINITY, f64::min);
        let mmax = mbd.iter().copied().fold(0.0, f64::max);
        let hmax = hd.iter().copied().fold(0.0, f64::max);
        let omin = off.iter().copied().fold(f64::INFINITY, f64::min);
        let omax = off.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "| {name} | {} | {min:.4} | {:.4} | {mmax:.3} | {:.3} | {hmax:.2} | {:.2} | {omin:+.2} / {:+.2} / {omax:+.2} |",
            dice.len(),
            median(&mut dice),
            median(&mut mbd),
            median(&mut hd),
            median(&mut off)
        );
    }
}
