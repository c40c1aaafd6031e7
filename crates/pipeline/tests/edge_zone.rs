//! The edge refinements placed by the model's frame, after every structure has run, each
//! announced by a `Refined` event: `edge_refine_zone = "sclera"` moves only the outer wall's
//! stretch behind the limbus (the cornea's outline is the level set's, bit for bit),
//! `edge_refine_zone = "cornea"` only the inner wall's stretch in front of it, and
//! `pupil_margin_channel` only the iris's tip.

use std::path::Path;

use eyeforge_core::Point2;
use eyeforge_pipeline::imageio::Channel;
use eyeforge_pipeline::phantom::{generate, image_of, slice_file_name, spec_for};
use eyeforge_pipeline::phantom_gen::{Phantom, PhantomParams};
use eyeforge_pipeline::segment::{self, Event, RunOptions, Segmentation};
use eyeforge_pipeline::spec::{
    EdgeRefineZone, SegmentSpec, PUPIL_MARGIN_MM, PUPIL_MARGIN_RAMP_MM, SCLERA_ZONE_MARGIN_MM,
    SCLERA_ZONE_RAMP_MM,
};

fn plan(spec: &SegmentSpec, ph: &Phantom) -> eyeforge_pipeline::Result<segment::SegmentPlan> {
    let here = Path::new(".");
    let name = slice_file_name(&ph.truth.params);
    segment::plan(
        spec,
        &here.join("spec.toml"),
        here,
        here.join(name),
        image_of(ph),
    )
}

/// An observer that keeps the names of the structures refined in the model's frame.
fn refined_into(
    names: &mut Vec<String>,
) -> impl FnMut(Event<'_>) -> eyeforge_levelset::Control + '_ {
    move |ev| {
        if let Event::Refined { result, .. } = ev {
            names.push(result.name.to_string());
        }
        eyeforge_levelset::Control::Continue
    }
}

fn run(spec: &SegmentSpec, ph: &Phantom) -> (Segmentation, Vec<String>) {
    let mut refined = Vec::new();
    let plan = plan(spec, ph).unwrap();
    let opts = RunOptions::default();
    let mut seg = segment::run(&plan, &opts, &mut refined_into(&mut refined)).unwrap();
    // Segmentation goes from the image to contours; the refinement in the model's frame is
    // the next step's.
    assert!(refined.is_empty(), "segment::run refined {refined:?}");
    eyeforge_pipeline::refine::run(&mut seg, &plan, None, None, &mut refined_into(&mut refined));
    (seg, refined)
}

fn outer(seg: &Segmentation) -> Vec<Point2> {
    largest(seg, "globe_outer")
}

fn largest(seg: &Segmentation, name: &str) -> Vec<Point2> {
    let s = seg.structure(name).unwrap();
    let c = s.contours.iter().filter(|c| !c.hole);
    c.max_by_key(|c| c.points.len()).unwrap().points.clone()
}

/// One contour before and after a zone's refinement (same vertices): every vertex moved at
/// most `edge_refine_px` = 1 px, those whose model `z` is `fixed` not at all. Returns how many
/// are fixed, how many are `moving` and how many of those moved.
fn zone_counts(
    before: &[Point2],
    after: &[Point2],
    z_of: &dyn Fn(Point2) -> f64,
    fixed: impl Fn(f64) -> bool,
    moving: impl Fn(f64) -> bool,
    what: &str,
) -> (usize, usize, usize) {
    assert_eq!(before.len(), after.len(), "{what}");
    let (mut still, mut zone, mut moved) = (0, 0, 0);
    for (p, q) in before.iter().zip(after) {
        let z = z_of(*p);
        let d = (q - p).norm();
        assert!(
            d <= 1.0 + 1e-9,
            "{what} moved {d} px, more than edge_refine_px"
        );
        if fixed(z) {
            assert_eq!(p, q, "{what} at z = {z:.3} mm, outside the zone");
            still += 1;
        } else if moving(z) {
            zone += 1;
            moved += usize::from(d > 0.0);
        }
    }
    (still, zone, moved)
}

fn index(spec: &SegmentSpec, name: &str) -> usize {
    spec.structures.iter().position(|s| s.name == name).unwrap()
}

#[test]
fn the_sclera_and_cornea_zones_and_the_pupil_margin_move_only_their_stretch() {
    let ph = generate(&PhantomParams {
        seed: 3,
        ..PhantomParams::default()
    })
    .unwrap();
    let mut spec = spec_for(&ph, slice_file_name(&ph.truth.params));
    let (g, iris) = (index(&spec, "globe_outer"), index(&spec, "iris"));
    // Phantom specs refine the whole outer wall of a histology slice (this one) and only its
    // sclera on a cryosection; the sclera zone is what is tested here.
    assert_eq!(
        spec.structures[g].params.edge.edge_refine_zone,
        Some(EdgeRefineZone::All)
    );
    spec.structures[g].params.edge.edge_refine_zone = Some(EdgeRefineZone::Sclera);
    spec.structures[g].params.edge.edge_refine_median = None;
    assert_eq!(
        spec.structures[iris].params.edge.pupil_margin_channel,
        Some(Channel::Gray)
    );
    // The inner wall of a histology slice: its corneal stretch only.
    let gi = index(&spec, "globe_inner");
    assert_eq!(
        spec.structures[gi].params.edge.edge_refine_zone,
        Some(EdgeRefineZone::Cornea)
    );
    // a: no wall refinement; b: the phantom spec; c: neither the walls' nor the pupil's.
    let mut plain = spec.clone();
    for k in [g, gi] {
        plain.structures[k].params.edge.edge_refine_px = Some(0.0);
        plain.structures[k].params.edge.edge_refine_zone = None;
        plain.structures[k].params.edge.edge_refine_median = None;
    }
    let mut none = plain.clone();
    none.structures[iris].params.edge.pupil_margin_channel = None;
    let (a, ev_a) = run(&plain, &ph);
    let (b, mut ev_b) = run(&spec, &ph);
    let (c, ev_c) = run(&none, &ph);
    assert_eq!(ev_a, ["iris"]);
    ev_b.sort(); // in the order the structures ran
    assert_eq!(ev_b, ["globe_inner", "globe_outer", "iris"]);
    assert!(ev_c.is_empty(), "{ev_c:?}");
    // Everything else is untouched; the frame is that of the outlines before these
    // refinements, so the iris's is the same with and without the wall's.
    for s in &a.structures {
        let same = |o: &Segmentation| o.structure(&s.name).unwrap().contours == s.contours;
        let walls = s.name == "globe_outer" || s.name == "globe_inner";
        assert_eq!(same(&b), !walls, "{} in b", s.name);
        assert_eq!(same(&c), s.name != "iris", "{} in c", s.name);
    }
    // Where the zones lie: the model's frame and limbus of the unrefined segmentation, with
    // the default model spec at the spec's px_per_mm (refine::run's model is None).
    let mut model_spec = eyeforge_model::ModelSpec::default();
    model_spec.scale.method = eyeforge_model::ScaleMethod::PxPerMm;
    model_spec.scale.px_per_mm = Some(a.px_per_mm.expect("the phantom spec gives px_per_mm"));
    let input = eyeforge_pipeline::refine::guide_input(&c.structures);
    assert!(input
        .values()
        .flatten()
        .all(|p| p.len() <= eyeforge_pipeline::refine::GUIDE_MAX_VERTICES));
    let (frame, limbus) = eyeforge_model::frame_and_limbus(&input, &model_spec).unwrap();
    // The thinned guide input places the frame as the full contours do.
    let (full, _) = eyeforge_pipeline::build::model_input(&c);
    let (ff, fl) = eyeforge_model::frame_and_limbus(&full, &model_spec).unwrap();
    let (d0, d1) = (frame.axis.direction, ff.axis.direction);
    let deg = d0.perp(&d1).atan2(d0.dot(&d1)).abs().to_degrees();
    let dz = (limbus[0].y - fl[0].y).abs();
    let apex = ff.to_model(frame.axis.point);
    eprintln!("guide against full contours: axis {deg:.5}°, apex {apex}, limbus z {dz:.5} mm");
    assert!(
        deg < 0.02 && apex.coords.norm() < 0.01 && dz < 0.02,
        "{deg}° {apex} {dz} mm"
    );
    let z_of = |p: Point2| frame.to_model(p).y;
    let (pa, pb) = (outer(&a), outer(&b));
    let (front, back, moved) = zone_counts(
        &pa,
        &pb,
        &z_of,
        |z| z < limbus[0].y + SCLERA_ZONE_MARGIN_MM,
        |z| z > limbus[0].y + 2.0,
        "outer wall",
    );
    assert!(
        front > 100 && back > 1000,
        "{front} in front, {back} behind"
    );
    assert!(
        moved * 2 > back,
        "only {moved} of {back} vertices well behind the limbus moved"
    );
    // The inner wall: moved in front of the limbus (the posterior corneal surface), not
    // behind the sclera zone's ramp.
    let (ia, ib) = (largest(&a, "globe_inner"), largest(&b, "globe_inner"));
    let (back, front, moved) = zone_counts(
        &ia,
        &ib,
        &z_of,
        |z| z > limbus[0].y + SCLERA_ZONE_MARGIN_MM + SCLERA_ZONE_RAMP_MM,
        |z| z < limbus[0].y,
        "inner wall",
    );
    assert!(
        front > 100 && back > 1000,
        "inner wall: {front} in front, {back} behind"
    );
    assert!(
        moved * 2 > front,
        "only {moved} of the inner wall's {front} vertices in front of the limbus moved"
    );
    // The iris: each contour moves only within PUPIL_MARGIN_MM + PUPIL_MARGIN_RAMP_MM of its
    // point nearest the axis, and the tips do move.
    let (ia, ic) = (
        &a.structure("iris").unwrap().contours,
        &c.structure("iris").unwrap().contours,
    );
    assert_eq!(ia.len(), ic.len());
    let reach = PUPIL_MARGIN_MM + PUPIL_MARGIN_RAMP_MM;
    let mut tips_moved = 0;
    for (ca, cc) in ia.iter().zip(ic) {
        let r_min = cc
            .points
            .iter()
            .map(|p| frame.to_model(*p).x)
            .fold(f64::INFINITY, f64::min);
        let mut tip = 0.0f64;
        for (p, q) in cc.points.iter().zip(&ca.points) {
            let r = frame.to_model(*p).x;
            let d = (q - p).norm();
            assert!(d <= 1.0 + 1e-9, "iris vertex moved {d} px");
            if r >= r_min + reach {
                assert_eq!(p, q, "iris vertex at r = {r:.3} mm, r_min {r_min:.3}");
            } else if r < r_min + PUPIL_MARGIN_MM {
                tip = tip.max(d);
            }
        }
        tips_moved += usize::from(tip > 0.1);
    }
    assert!(
        tips_moved >= 2,
        "{tips_moved} iris tips moved by more than 0.1 px"
    );
}

#[test]
fn a_zone_or_margin_channel_without_a_shift_is_an_error_naming_both() {
    let ph = generate(&PhantomParams {
        seed: 3,
        px_per_mm: 8.0,
        ..PhantomParams::default()
    })
    .unwrap();
    let mut spec = spec_for(&ph, slice_file_name(&ph.truth.params));
    let (g, iris) = (index(&spec, "globe_outer"), index(&spec, "iris"));
    spec.structures[g].params.edge.edge_refine_zone = Some(EdgeRefineZone::Sclera);
    spec.structures[g].params.edge.edge_refine_median = None;
    for (k, key) in [(g, "edge_refine_zone"), (iris, "pupil_margin_channel")] {
        let mut bad = spec.clone();
        bad.structures[k].params.edge.edge_refine_px = None;
        let e = plan(&bad, &ph).expect_err("an error").to_string();
        let name = &spec.structures[k].name;
        assert!(
            e.contains("spec.toml") && e.contains(name.as_str()) && e.contains(key),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
}

#[test]
fn a_median_out_of_range_or_without_a_shift_is_an_error_naming_it() {
    let ph = generate(&PhantomParams {
        seed: 3,
        px_per_mm: 8.0,
        ..PhantomParams::default()
    })
    .unwrap();
    let spec = spec_for(&ph, slice_file_name(&ph.truth.params));
    let g = index(&spec, "globe_outer");
    assert_eq!(spec.structures[g].params.edge.edge_refine_median, Some(30));
    for (median, shift, want) in [
        (0, Some(1.0), "between 1 and"),
        (1000, Some(1.0), "between 1 and"),
        (30, None, "edge_refine_px"),
    ] {
        let mut bad = spec.clone();
        bad.structures[g].params.edge.edge_refine_median = Some(median);
        bad.structures[g].params.edge.edge_refine_px = shift;
        bad.structures[g].params.edge.edge_refine_zone = None;
        let e = plan(&bad, &ph).expect_err("an error").to_string();
        assert!(
            e.contains("spec.toml")
                && e.contains("globe_outer")
                && e.contains("edge_refine_median")
                && e.contains(want),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
    assert!(plan(&spec, &ph).is_ok());
}
