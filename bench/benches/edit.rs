//! The workbench's interactive cost: one feature-point edit = snapping + the model rebuild
//! ([`eyeforge_pipeline::build::build_model`], the same call `eyeforge build` makes) + the
//! overlay and measurements of the reply + the surfaces for the 3D view, on the demo
//! phantom (seed 1, 20 px/mm). Also the two halves of the rebuild (the preparation the
//! session keeps, and what an edit runs) and the rebuild with coarser model options, to show
//! where the time goes. Prints a table of medians over several runs.
//!
//! `cargo bench -p eyeforge-serve --bench edit`

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use eyeforge_pipeline::build::{build_model, build_prepared_model, prepare_model};
use eyeforge_serve::session::{phantom_session, Session};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, f64, f64) {
    let ms: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let lo = ms.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ms.iter().copied().fold(0.0, f64::max);
    (median(ms), lo, hi)
}

/// Runs a session's segmentation as the server does and reads its event stream: frames
/// received, seconds, frames per second.
fn stream_rate(px_per_mm: f64) -> (usize, f64, f64) {
    let params = eyeforge_pipeline::phantom_gen::PhantomParams {
        px_per_mm,
        ..Default::default()
    };
    let s = phantom_session(&params, 100_000_000).expect("phantom");
    let me = Arc::new(std::sync::Mutex::new(s));
    let mut rx = me.lock().unwrap().events().subscribe();
    me.lock()
        .unwrap()
        .start_segmentation(me.clone(), None)
        .unwrap();
    let mut frames = 0;
    loop {
        let t = rx.blocking_recv().expect("event stream");
        let v: serde_json::Value = serde_json::from_str(&t).unwrap();
        match v["type"].as_str().unwrap() {
            "frame" => frames += 1,
            "done" => {
                return (
                    frames,
                    v["seconds"].as_f64().unwrap(),
                    v["frames_per_second"].as_f64().unwrap(),
                )
            }
            "error" => panic!("{v}"),
            _ => {}
        }
    }
}

fn main() {
    println!(
        "| segmentation stream (phantom seed 1) | frames | seconds | frames/s |\n|---|---|---|---|"
    );
    for ppm in [20.0, 40.0] {
        let (f, sec, fps) = stream_rate(ppm);
        println!("| {ppm} px/mm | {f} | {sec:.2} | {fps:.1} |");
    }
    println!();
    let runs = 7;
    let params = eyeforge_pipeline::phantom_gen::PhantomParams::default();
    let mut s: Session = phantom_session(&params, 100_000_000).expect("phantom");
    let spec = s.inputs().segment.clone().unwrap();
    let img = s.inputs().image.clone().unwrap();
    let plan = eyeforge_pipeline::segment::plan(
        &spec,
        Path::new("spec.toml"),
        Path::new("."),
        img.name.clone().into(),
        (*img.image).clone(),
    )
    .unwrap();
    let t0 = Instant::now();
    let go = &mut |_: eyeforge_pipeline::segment::Event<'_>| {
        eyeforge_pipeline::levelset::Control::Continue
    };
    let mut seg = eyeforge_pipeline::segment::run(&plan, &Default::default(), go).unwrap();
    eyeforge_pipeline::refine::run(&mut seg, &plan, None, None, go);
    println!(
        "segmentation of the demo phantom: {:.0} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    s.set_segmentation(seg);
    let lens = s
        .segmentation()
        .unwrap()
        .structure("lens")
        .unwrap()
        .contours[0]
        .points[40];
    println!(
        "\n| step (demo phantom, median of {runs}) | median ms | min | max |\n|---|---|---|---|"
    );
    let row = |name: &str, t: (f64, f64, f64)| {
        println!("| {name} | {:.1} | {:.1} | {:.1} |", t.0, t.1, t.2)
    };
    row(
        "snap one point (Session::snap)",
        time(runs, || s.snap("lens", [lens.x + 2.0, lens.y])),
    );
    let seg = s.segmentation().cloned().unwrap();
    let spec = s.model_spec_with_features();
    row(
        "model rebuild (build_model, as eyeforge build)",
        time(runs, || {
            build_model(&seg, &spec, Path::new("spec.toml")).unwrap()
        }),
    );
    let prep = prepare_model(&seg, &spec, Path::new("spec.toml")).unwrap();
    row(
        "  prepare (frame, profiles, traced raster: once per segmentation and spec)",
        time(runs, || {
            prepare_model(&seg, &spec, Path::new("spec.toml")).unwrap()
        }),
    );
    row(
        "  rebuild from the prepared section (what an edit runs)",
        time(runs, || {
            build_prepared_model(&prep, &spec, Path::new("spec.toml")).unwrap()
        }),
    );
    let mut fixed = spec.clone();
    let m = s.model().cloned().unwrap();
    fixed.axis.points = Some([m.frame.apex_px.unwrap(), m.frame.posterior_pole_px.unwrap()]);
    row(
        "  same with the axis fixed ([axis] points)",
        time(runs, || {
            build_model(&seg, &fixed, Path::new("spec.toml")).unwrap()
        }),
    );
    for r in [0.02, 0.05] {
        let mut c = spec.clone();
        c.model.raster_mm = r;
        row(
            &format!("  same with [model] raster_mm = {r}"),
            time(runs, || {
                build_model(&seg, &c, Path::new("spec.toml")).unwrap()
            }),
        );
    }
    row(
        "overlay of the reply (Session::overlay)",
        time(runs, || s.overlay()),
    );
    row(
        "measurements of the reply",
        time(runs, || eyeforge_serve::replies::MeasurementTable::of(&m)),
    );
    row(
        "surfaces for the 3D view (Model::surfaces, max_edge 0.5 mm)",
        time(runs, || m.surfaces(0.5).unwrap()),
    );
    let meshes = m.surfaces(0.5).unwrap();
    row(
        "  their binary reply (EFS4, hashed)",
        time(runs, || eyeforge_serve::view::surfaces_binary(&meshes, &[])),
    );
    let p = [lens.x + 2.0, lens.y];
    row(
        "whole edit (Session::move_feature: rebuild included)",
        time(runs, || {
            if s.inputs().features.0.is_empty() {
                s.add_feature("lens", p).unwrap();
            }
            s.move_feature("lens", 0, p).unwrap();
        }),
    );
}
