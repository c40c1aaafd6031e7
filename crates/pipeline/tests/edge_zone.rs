//! `edge_refine_zone = "sclera"`: the outer wall's sub-pixel edge refinement moves only the
//! stretch behind the limbus, after every structure has run, and says so with a `Refined`
//! event; the cornea's outline is the level set's, bit for bit.

use std::collections::BTreeMap;
use std::path::Path;

use eyeforge_core::Point2;
use eyeforge_pipeline::phantom::{generate, slice_file_name, spec_for};
use eyeforge_pipeline::phantom_gen::PhantomParams;
use eyeforge_pipeline::segment::{self, Event, RunOptions, Segmentation};
use eyeforge_pipeline::spec::{EdgeRefineZone, SegmentSpec, SCLERA_ZONE_MARGIN_MM};

fn run(
    spec: &SegmentSpec,
    ph: &eyeforge_pipeline::phantom_gen::Phantom,
) -> (Segmentation, Vec<String>) {
    let image = eyeforge_imageio::Image {
        width: ph.width,
        height: ph.height,
        pixels: eyeforge_imageio::Pixels::Rgb8(ph.rgb.clone()),
    };
    let here = Path::new(".");
    let name = slice_file_name(&ph.truth.params);
    let plan = segment::plan(spec, &here.join("spec.toml"), here, here.join(name), image).unwrap();
    let mut refined = Vec::new();
    let seg = segment::run(&plan, &RunOptions::default(), &mut |ev| {
        if let Event::Refined { result, .. } = ev {
            refined.push(result.name.clone());
        }
        eyeforge_levelset::Control::Continue
    })
    .unwrap();
    (seg, refined)
}

fn outer(seg: &Segmentation) -> Vec<Point2> {
    let s = seg.structure("globe_outer").unwrap();
    let c = s.contours.iter().filter(|c| !c.hole);
    c.max_by_key(|c| c.points.len()).unwrap().points.clone()
}

#[test]
fn the_sclera_zone_refines_behind_the_limbus_only() {
    let ph = generate(&PhantomParams {
        seed: 3,
        ..PhantomParams::default()
    })
    .unwrap();
    let spec = spec_for(&ph, slice_file_name(&ph.truth.params));
    let g = spec
        .structures
        .iter()
        .position(|s| s.name == "globe_outer")
        .unwrap();
    assert_eq!(
        spec.structures[g].params.edge_refine_zone,
        Some(EdgeRefineZone::Sclera)
    );
    let mut plain = spec.clone();
    plain.structures[g].params.edge_refine_px = Some(0.0);
    plain.structures[g].params.edge_refine_zone = None;
    let (a, ev_a) = run(&plain, &ph);
    let (b, ev_b) = run(&spec, &ph);
    assert!(ev_a.is_empty());
    assert_eq!(ev_b, vec!["globe_outer".to_string()]);
    // The other structures are untouched.
    for s in &a.structures {
        if s.name != "globe_outer" {
            assert_eq!(
                s.contours,
                b.structure(&s.name).unwrap().contours,
                "{}",
                s.name
            );
        }
    }
    // Where the zone lies: the model's frame and limbus of the unrefined segmentation, with
    // the default model spec at the spec's px_per_mm (RunOptions::model is None).
    let mut model_spec = eyeforge_model::ModelSpec::default();
    model_spec.scale.method = eyeforge_model::ScaleMethod::PxPerMm;
    model_spec.scale.px_per_mm = Some(a.px_per_mm.expect("the phantom spec gives px_per_mm"));
    let input: BTreeMap<String, Vec<Vec<Point2>>> = a
        .structures
        .iter()
        .map(|s| {
            let outer = s.contours.iter().filter(|c| !c.hole);
            (s.name.clone(), outer.map(|c| c.points.clone()).collect())
        })
        .collect();
    let (frame, limbus) = eyeforge_model::frame_and_limbus(&input, &model_spec).unwrap();
    let (pa, pb) = (outer(&a), outer(&b));
    assert_eq!(pa.len(), pb.len());
    let (mut front, mut back, mut moved) = (0, 0, 0);
    for (p, q) in pa.iter().zip(&pb) {
        let z = frame.to_model(*p).y;
        let d = (q - p).norm();
        assert!(d <= 1.0 + 1e-9, "moved {d} px, more than edge_refine_px");
        if z < limbus[0].y + SCLERA_ZONE_MARGIN_MM {
            assert_eq!(p, q, "at z = {z:.3} mm, in front of the zone");
            front += 1;
        } else if z > limbus[0].y + 2.0 {
            back += 1;
            moved += usize::from(d > 0.0);
        }
    }
    assert!(
        front > 100 && back > 1000,
        "{front} in front, {back} behind"
    );
    assert!(
        moved * 2 > back,
        "only {moved} of {back} vertices well behind the limbus moved"
    );
}

#[test]
fn a_zone_without_a_shift_is_an_error_naming_both() {
    let ph = generate(&PhantomParams {
        seed: 3,
        px_per_mm: 8.0,
        ..PhantomParams::default()
    })
    .unwrap();
    let mut spec = spec_for(&ph, slice_file_name(&ph.truth.params));
    let g = spec
        .structures
        .iter()
        .position(|s| s.name == "globe_outer")
        .unwrap();
    spec.structures[g].params.edge_refine_px = None;
    let image = eyeforge_imageio::Image {
        width: ph.width,
        height: ph.height,
        pixels: eyeforge_imageio::Pixels::Rgb8(ph.rgb.clone()),
    };
    let here = Path::new(".");
    let e = segment::plan(
        &spec,
        &here.join("spec.toml"),
        here,
        here.join("s.png"),
        image,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("spec.toml") && e.contains("globe_outer") && e.contains("edge_refine_zone"),
        "{e}"
    );
    assert!(!e.contains('\n'), "{e}");
}
