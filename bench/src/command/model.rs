//! `bench model`: the demo's model of each accuracy phantom against the truth: the axis, the
//! scale, every measurement (within tolerance, also where the truth is a solid of revolution)
//! and every tissue's region Dice; beside the measurements, a step-edge fit started at the true
//! boundary on the same images, what the image allows.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use eyeforge_pipeline::core::Tissue;
use eyeforge_pipeline::phantom_gen::Style;

use super::{accuracy_params, median, phantom_rows_end, InitArg};

/// Truth halves whose Dice against each other reaches this are counted as a solid of
/// revolution in `bench model`'s region table.
const SYMMETRIC: f64 = 0.99;

/// The tissues whose shape a model measurement reads (its definitions: docs/spec.md).
fn measurement_tissues(name: &str) -> &'static [Tissue] {
    use Tissue::*;
    match name {
        "axial_length" | "equatorial_diameter" | "equatorial_circumference" => &[Cornea, Sclera],
        "central_corneal_thickness" | "cornea_anterior_radius" | "cornea_posterior_radius" => {
            &[Cornea]
        }
        "anterior_chamber_depth" => &[Cornea, Lens],
        "lens_thickness" | "lens_diameter" | "lens_anterior_radius" | "lens_posterior_radius" => {
            &[Lens]
        }
        "vitreous_depth" => &[Lens, Sclera],
        "pupil_diameter" => &[Iris],
        "sclera_thickness_equator" | "sclera_thickness_posterior" => &[Sclera],
        _ => &Tissue::ALL,
    }
}

/// Whether the phantom scored in `m` is a solid of revolution for the tissues that measurement
/// `name` reads: the two truth halves of each agree (Dice ≥ [`SYMMETRIC`]; no tilted lens, no
/// dented wall there).
fn truth_symmetric_for(m: &eyeforge_pipeline::model_accuracy::ModelAccuracy, name: &str) -> bool {
    let tissues = measurement_tissues(name);
    m.region_dice
        .iter()
        .filter(|d| tissues.contains(&d.tissue))
        .all(|d| d.truth_halves_dice >= SYMMETRIC)
}

/// The scale method of `bench model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScaleArg {
    /// The equatorial circumference (Dai et al. Eq. 15–16), the demo's method.
    Circumference,
    /// The phantom's true px/mm, given.
    PxPerMm,
    /// The truth's axial length as the known length.
    AxialLength,
    /// The truth's equatorial diameter as the known length.
    VerticalDiameter,
}

impl ScaleArg {
    fn method(self) -> eyeforge_pipeline::model::ScaleMethod {
        use eyeforge_pipeline::model::ScaleMethod as M;
        match self {
            ScaleArg::Circumference => M::Circumference,
            ScaleArg::PxPerMm => M::PxPerMm,
            ScaleArg::AxialLength => M::AxialLength,
            ScaleArg::VerticalDiameter => M::VerticalDiameter,
        }
    }

    fn label(self) -> &'static str {
        match self {
            ScaleArg::Circumference => "circumference method",
            ScaleArg::PxPerMm => "given px_per_mm",
            ScaleArg::AxialLength => "axial-length method",
            ScaleArg::VerticalDiameter => "vertical-diameter method",
        }
    }
}

pub(super) fn bench_model_accuracy(
    seeds: u64,
    px_per_mm: f64,
    json: Option<PathBuf>,
    scale: ScaleArg,
    init: InitArg,
) -> Result<()> {
    use eyeforge_pipeline::edge_fit::{edge_fit_measurements, EdgeFitMeasurement};
    use eyeforge_pipeline::model_accuracy::ModelAccuracy;
    let mut rows: Vec<(u64, Style, f64, ModelAccuracy)> = Vec::new();
    // The step fit at the true boundary of each phantom in `rows` (eyeforge_pipeline::edge_fit).
    let mut edges: Vec<Vec<EdgeFitMeasurement>> = Vec::new();
    let mut failed = Vec::new();
    for seed in 1..=seeds {
        let params = accuracy_params(seed, px_per_mm);
        let t0 = Instant::now();
        let scored = eyeforge_pipeline::phantom::generate(&params).and_then(|ph| {
            let (_, _, m) = eyeforge_pipeline::demo::score_generated_model_with(
                &ph,
                scale.method(),
                init.mode(),
            )?;
            Ok((ph, m))
        });
        match scored {
            Ok((ph, m)) => {
                rows.push((seed, params.style, t0.elapsed().as_secs_f64(), m));
                edges.push(edge_fit_measurements(&ph));
            }
            Err(e) => failed.push(format!("seed {seed}: {e}")),
        }
    }
    if rows.is_empty() {
        anyhow::bail!("no phantom gave a model: {}", failed.join("; "));
    }
    let maxabs = |f: &dyn Fn(&ModelAccuracy) -> Option<f64>| {
        rows.iter()
            .filter_map(|r| f(&r.3))
            .map(f64::abs)
            .fold(0.0, f64::max)
    };
    println!(
        "{} phantoms at {px_per_mm} px/mm (seeds 1–{seeds}, styles alternating, damage and JPEG as in `bench accuracy`; init {}){}",
        rows.len(),
        init.mode().name(),
        if failed.is_empty() {
            String::new()
        } else {
            format!("; no model for {}", failed.join("; "))
        }
    );
    println!("\n| frame | max over phantoms | target |\n|---|---|---|");
    println!(
        "| axis angle error | {:.3}° | ≤ 0.5° |",
        maxabs(&|m| m.axis_angle_error_deg)
    );
    println!(
        "| axis offset (apex and pole from the model's axis) | {:.2} px | ≤ 1 px |",
        maxabs(&|m| m.axis_offset_px)
    );
    println!(
        "| px_per_mm error ({}) | {:.2} % | ≤ 1 % |",
        scale.label(),
        100.0 * maxabs(&|m| m.px_per_mm_relative_error)
    );
    println!("\n| measurement | within tolerance | within tolerance where the truth halves of its tissues agree (Dice ≥ {SYMMETRIC}) | median \\|error\\| | max \\|error\\| | median \\|error\\| mm | tolerance (median) mm |\n|---|---|---|---|---|---|---|");
    let names: Vec<String> = rows[0]
        .3
        .measurements
        .iter()
        .map(|m| m.name.clone())
        .collect();
    let (mut ok_all, mut n_all) = (0, 0);
    for name in &names {
        let ms: Vec<_> = rows
            .iter()
            .filter_map(|r| r.3.measurements.iter().find(|m| &m.name == name))
            .collect();
        let ok = ms.iter().filter(|m| m.within_tolerance).count();
        // The phantoms whose truth is a solid of revolution for the tissues this measurement
        // reads (no tilted lens, no dented wall there).
        let sym: Vec<bool> = rows
            .iter()
            .filter_map(|r| {
                let m = r.3.measurements.iter().find(|m| &m.name == name)?;
                truth_symmetric_for(&r.3, name).then_some(m.within_tolerance)
            })
            .collect();
        let sym_cell = format!("{}/{}", sym.iter().filter(|&&b| b).count(), sym.len());
        let mut rel: Vec<f64> = ms
            .iter()
            .filter_map(|m| m.relative_error.map(|e| 100.0 * e.abs()))
            .collect();
        let mut mm: Vec<f64> = ms.iter().filter_map(|m| m.error_mm.map(f64::abs)).collect();
        let mut tol: Vec<f64> = ms.iter().map(|m| m.tolerance_mm).collect();
        ok_all += ok;
        n_all += ms.len();
        if rel.is_empty() {
            println!("| {name} | 0/{} | {sym_cell} | – | – | – | – |", ms.len());
            continue;
        }
        let max = rel.iter().copied().fold(0.0, f64::max);
        println!(
            "| {name} | {ok}/{} | {sym_cell} | {:.2} % | {max:.2} % | {:.4} | {:.4} |",
            ms.len(),
            median(&mut rel),
            median(&mut mm),
            median(&mut tol)
        );
    }
    println!(
        "\nwithin tolerance: {ok_all} of {n_all} ({:.0} %)",
        100.0 * ok_all as f64 / n_all.max(1) as f64
    );
    print_edge_fit_table(&rows, &edges);
    println!("\n| tissue | region Dice min | median | required | passing | passing where the truth halves agree (their Dice ≥ {SYMMETRIC}) | truth halves Dice min |\n|---|---|---|---|---|---|---|");
    let tissues: Vec<Tissue> = rows[0].3.region_dice.iter().map(|d| d.tissue).collect();
    for t in &tissues {
        let ds: Vec<_> = rows
            .iter()
            .filter_map(|r| r.3.region_dice.iter().find(|d| &d.tissue == t))
            .collect();
        let mut v: Vec<f64> = ds.iter().map(|d| d.dice).collect();
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let sym: Vec<_> = ds
            .iter()
            .filter(|d| d.truth_halves_dice >= SYMMETRIC)
            .collect();
        let halves = ds
            .iter()
            .map(|d| d.truth_halves_dice)
            .fold(f64::INFINITY, f64::min);
        println!(
            "| {t} | {min:.3} | {:.3} | {} | {}/{} | {}/{} | {halves:.3} |",
            median(&mut v),
            ds[0].required,
            ds.iter().filter(|d| d.passed).count(),
            ds.len(),
            sym.iter().filter(|d| d.passed).count(),
            sym.len()
        );
    }
    phantom_rows_end(
        &rows,
        "generate + segment + build",
        "model_accuracy",
        |i, m| {
            let mut v = serde_json::json!(m);
            v["edge_fit"] = serde_json::json!(edges[i]);
            v
        },
        json,
    )
}

/// The second table of `bench model`: the model's within-tolerance counts beside those of a
/// step-edge fit started at the true boundary on the same images
/// ([`eyeforge_pipeline::edge_fit`]), for the measurements that read curvature or a thin wall.
fn print_edge_fit_table(
    rows: &[(
        u64,
        Style,
        f64,
        eyeforge_pipeline::model_accuracy::ModelAccuracy,
    )],
    edges: &[Vec<eyeforge_pipeline::edge_fit::EdgeFitMeasurement>],
) {
    println!("\nWhat the image allows: a step-edge fit started at the true boundary on the same images (the truth polygon's normals, ±3 px; docs/spec.md, \"Measurements\").\n");
    println!("| measurement | model within tolerance | step fit within tolerance | both, where the truth halves agree | step fit median \\|error\\| | step fit max \\|error\\| | edge scatter sd (median) px |\n|---|---|---|---|---|---|---|");
    let Some(first) = edges.first() else {
        return;
    };
    for name in first.iter().map(|e| e.name) {
        let (mut model_ok, mut fit_ok, mut n) = (0, 0, 0);
        let (mut sym_model, mut sym_fit, mut n_sym) = (0, 0, 0);
        let (mut err, mut scatter) = (Vec::new(), Vec::new());
        for (r, e) in rows.iter().zip(edges) {
            let (Some(m), Some(f)) = (
                r.3.measurements.iter().find(|m| m.name == name),
                e.iter().find(|f| f.name == name),
            ) else {
                continue;
            };
            n += 1;
            model_ok += usize::from(m.within_tolerance);
            fit_ok += usize::from(f.within_tolerance());
            if truth_symmetric_for(&r.3, name) {
                n_sym += 1;
                sym_model += usize::from(m.within_tolerance);
                sym_fit += usize::from(f.within_tolerance());
            }
            if let Some(v) = f.value {
                err.push(100.0 * (v - f.truth).abs() / f.truth.abs());
            }
            scatter.push(f.scatter_px);
        }
        let max = err.iter().copied().fold(0.0, f64::max);
        println!(
            "| {name} | {model_ok}/{n} | {fit_ok}/{n} | model {sym_model}/{n_sym}, step fit {sym_fit}/{n_sym} | {:.2} % | {max:.2} % | {:.2} |",
            if err.is_empty() { f64::NAN } else { median(&mut err) },
            median(&mut scatter)
        );
    }
}
