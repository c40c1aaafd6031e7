//! The edge refinements that need the model's frame: a step of its own between segmentation
//! ([`crate::segment::run`], image → contours) and the model.
//!
//! A structure with `edge_refine_zone = "sclera"` or `"cornea"`, or with a
//! `pupil_margin_channel`, is refined by stretches that are placed in the model's frame (the
//! axis and the limbus of [`eyeforge_model::frame_and_limbus`]), so it can only be refined once
//! every structure has a contour. [`run`] does it for a finished segmentation; build, the
//! workbench and `eyeforge segment` call it right after [`crate::segment::run`].

use std::collections::HashMap;

use eyeforge_core::{Grid2, Point2, StructureName};
use eyeforge_imageio::Channel;
use eyeforge_levelset as ls;
use eyeforge_model::ModelSpec;

use crate::segment::{Event, Method, Rerun, SegmentPlan, Segmentation, StructureResult};
use crate::spec::{
    EdgeRefineZone, PUPIL_MARGIN_MM, PUPIL_MARGIN_RAMP_MM, SCLERA_ZONE_MARGIN_MM,
    SCLERA_ZONE_RAMP_MM,
};

/// The structures of `plan` whose refinement waits for the model's frame, in the order they
/// were segmented; with `rerun`, only those it segments again.
pub fn pending(plan: &SegmentPlan, rerun: Option<&Rerun>) -> Vec<usize> {
    crate::segment::run_order(&plan.structures)
        .into_iter()
        .filter(|&i| {
            let s = &plan.structures[i];
            let segmented = rerun.is_none_or(|r| r.structures.iter().any(|n| *n == s.name));
            let waits = match s.method {
                Method::Production {
                    edge_refine_px,
                    edge_refine_zone,
                    pupil_margin_channel,
                    ..
                } => {
                    edge_refine_px > 0.0
                        && (edge_refine_zone != EdgeRefineZone::All
                            || pupil_margin_channel.is_some())
                }
                Method::Reference { .. } => false,
            };
            segmented && waits
        })
        .collect()
}

/// Refines, in the model's frame, the structures of `seg` that ask for it ([`pending`]), and
/// reports each as [`Event::Refined`]. `model` is the spec whose frame and limbus place the
/// zones; `None`: [`ModelSpec::default`], scaled by the segmentation's `px_per_mm` when it
/// gives one. `seg` must be `plan`'s (its structures in the plan's order).
pub fn run(
    seg: &mut Segmentation,
    plan: &SegmentPlan,
    rerun: Option<&Rerun>,
    model: Option<&ModelSpec>,
    observer: &mut dyn FnMut(Event<'_>) -> ls::Control,
) {
    let deferred = pending(plan, rerun);
    if deferred.is_empty() {
        return;
    }
    refine_in_frame(&mut seg.structures, plan, &deferred, model);
    for &index in &deferred {
        observer(Event::Refined {
            index,
            result: &seg.structures[index],
        });
    }
}

/// Largest vertex count of a contour in [`guide_input`].
pub const GUIDE_MAX_VERTICES: usize = 600;

/// The model input from which the refinements in the model's frame place their zones: each
/// structure's outer contours, every `⌈n / GUIDE_MAX_VERTICES⌉`-th vertex kept, so that the
/// frame's symmetry search costs a fraction of the model's own (about 2.5 px between kept
/// vertices of a 20 px/mm globe; the axis it gives agrees with the model's to a few
/// thousandths of a degree, far inside the zones' 0.5 mm ramps).
pub fn guide_input(
    results: &[StructureResult],
) -> std::collections::BTreeMap<StructureName, Vec<Vec<Point2>>> {
    results
        .iter()
        .map(|r| {
            let outer = r.contours.iter().filter(|c| !c.hole);
            let thin = |p: &Vec<Point2>| {
                let k = p.len().div_ceil(GUIDE_MAX_VERTICES).max(1);
                p.iter().step_by(k).copied().collect::<Vec<_>>()
            };
            (r.name.clone(), outer.map(|c| thin(&c.points)).collect())
        })
        .collect()
}

/// The edge refinements that need the model's frame and limbus for this segmentation
/// ([`eyeforge_model::frame_and_limbus`] of [`guide_input`] with `spec`, see [`run`]), of the
/// structures `deferred` (plan indices, which are also indices of `results`); each is
/// [`eyeforge_contour::refine_to_edges_weighted`] with a weight of the vertex's `r` (distance
/// from the axis) or `z` (distance behind the apex along it), mm:
/// - [`EdgeRefineZone::Sclera`]: on the structure's channel, each shift scaled by
///   `clamp((z − z_limbus − SCLERA_ZONE_MARGIN_MM) / SCLERA_ZONE_RAMP_MM, 0, 1)`. So the
///   sclera's outline is moved onto the image edge while the cornea's, where the level set
///   front lies closer to the truth than the texture-skewed edge profile, stays as it is.
/// - [`EdgeRefineZone::Cornea`]: the same, each shift scaled by 1 minus that weight: the
///   inner wall's corneal stretch without the lining behind the limbus.
/// - [`EdgeRefineKeys::pupil_margin_channel`](crate::spec::EdgeRefineKeys::pupil_margin_channel): then on that
///   channel, each contour's shifts scaled by
///   `clamp((r_min + PUPIL_MARGIN_MM − r) / PUPIL_MARGIN_RAMP_MM, 0, 1)`, `r_min` the
///   contour's smallest `r`.
///
/// When the frame cannot be found, the contours stay as they are and each structure gets a
/// warning saying why (the model stage will report the same error).
fn refine_in_frame(
    results: &mut [StructureResult],
    plan: &SegmentPlan,
    deferred: &[usize],
    spec: Option<&ModelSpec>,
) {
    let spec = spec.cloned().unwrap_or_else(|| {
        let mut spec = ModelSpec::default();
        if let Some(ppm) = plan.px_per_mm {
            spec.scale.method = eyeforge_model::ScaleMethod::PxPerMm;
            spec.scale.px_per_mm = Some(ppm);
        }
        spec
    });
    let input = guide_input(results);
    let (frame, z_limbus) = match eyeforge_model::frame_and_limbus(&input, &spec) {
        Ok((frame, limbus)) => (frame, limbus[0].y),
        Err(e) => {
            for &i in deferred {
                let r = &mut results[i];
                r.warnings.push(format!(
                    "{}: edge refinement in the model's frame (edge_refine_zone, pupil_margin_channel) skipped: the frame cannot be found: {e}",
                    r.name
                ));
            }
            return;
        }
    };
    let weight =
        |p: Point2| (frame.to_model(p).y - z_limbus - SCLERA_ZONE_MARGIN_MM) / SCLERA_ZONE_RAMP_MM;
    let mut channels: HashMap<Channel, Grid2<f32>> = HashMap::new();
    for &i in deferred {
        let s = &plan.structures[i];
        let Method::Production {
            edge_refine_px,
            edge_refine_zone,
            edge_refine_median,
            edge_refine_method,
            pupil_margin_channel,
            ..
        } = s.method
        else {
            continue;
        };
        // The pupil margin's own refinement keeps the default median (its stretch is short).
        let er = eyeforge_contour::EdgeRefine {
            max_shift_px: edge_refine_px,
            ..eyeforge_contour::EdgeRefine::default()
        };
        let r = &mut results[i];
        if edge_refine_zone != EdgeRefineZone::All {
            let chan = channels
                .entry(s.channel)
                .or_insert_with(|| plan.image.channel(s.channel));
            let zone = eyeforge_contour::EdgeRefine {
                median_half_window: edge_refine_median,
                locator: edge_refine_method.locator(),
                ..er
            };
            let cornea = edge_refine_zone == EdgeRefineZone::Cornea;
            let w = |p: Point2| {
                let sclera = weight(p).clamp(0.0, 1.0);
                if cornea {
                    1.0 - sclera
                } else {
                    sclera
                }
            };
            eyeforge_contour::refine_to_edges_weighted(&mut r.contours, chan, &zone, &w);
        }
        if let Some(ch) = pupil_margin_channel {
            let chan = channels.entry(ch).or_insert_with(|| plan.image.channel(ch));
            for c in r.contours.iter_mut() {
                let r_min = c
                    .points
                    .iter()
                    .map(|p| frame.to_model(*p).x)
                    .fold(f64::INFINITY, f64::min);
                let near = |p: Point2| {
                    (r_min + PUPIL_MARGIN_MM - frame.to_model(p).x) / PUPIL_MARGIN_RAMP_MM
                };
                eyeforge_contour::refine_to_edges_weighted(
                    std::slice::from_mut(c),
                    chan,
                    &er,
                    &near,
                );
            }
        }
        r.enclosed_area_px = eyeforge_contour::enclosed_area(&r.contours);
    }
}
