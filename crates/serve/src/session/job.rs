//! A segmentation run in its own thread, its progress streamed to the session's WebSockets.

use super::*;
use crate::events::{ContourView, Event};

impl Session {
    /// Starts a segmentation of the current spec in a new thread; events go to the session's
    /// WebSockets; the results are stored in the session when it ends.
    ///
    /// # Errors
    /// 409 already running / no structures; 422 invalid spec.
    pub fn start_segmentation(
        &mut self,
        me: Arc<std::sync::Mutex<Session>>,
        only: Option<Vec<String>>,
    ) -> ApiResult<()> {
        self.not_running()?;
        let img = self.need_image()?.clone();
        let is_build = self.canonicalize()?;
        let spec = self
            .inputs
            .segment
            .clone()
            .ok_or_else(|| ApiError::conflict("no structures"))?;
        let rerun = match only {
            None => None,
            Some(names) => {
                let previous = self.history.current.clone().ok_or_else(|| {
                    ApiError::conflict("nothing to keep: segment all structures first")
                })?;
                for n in &names {
                    if !spec.structures.iter().any(|s| &s.name == n) {
                        return Err(ApiError::not_found(format!(
                            "no structure {n:?} in the spec"
                        )));
                    }
                }
                for st in &spec.structures {
                    if !names.iter().any(|n| *n == st.name)
                        && previous.structure(&st.name).is_none()
                    {
                        return Err(ApiError::conflict(format!(
                            "{} was not segmented before, so it cannot be kept: segment it too, \
                             or segment all structures",
                            st.name
                        )));
                    }
                }
                Some(segment::Rerun {
                    structures: names,
                    previous,
                })
            }
        };
        let plan = segment::plan(
            &spec,
            Path::new(SPEC_NAME),
            Path::new("."),
            img.name.clone().into(),
            (*img.image).clone(),
        )?;
        let cancel = Arc::new(AtomicBool::new(false));
        self.cancel = Some(cancel.clone());
        let tx = self.events.clone();
        let model_spec = self.model_spec_with_features();
        std::thread::Builder::new()
            .name("eyeforge-segment".into())
            .spawn(move || run_job(plan, model_spec, rerun, is_build, cancel, tx, me))
            .map_err(|e| {
                ApiError::internal(format!("cannot start the segmentation thread: {e}"))
            })?;
        Ok(())
    }
}

fn send(tx: &broadcast::Sender<Arc<str>>, ev: Event) {
    // No receiver (no page open) is not an error: the results are kept in the session.
    let _ = tx.send(ev.text());
}

/// Contours as arrays of `[x, y]`, thinned to at most [`MAX_FRAME_POINTS`] points each and
/// scaled by `scale` (pyramid levels).
pub fn contour_arrays(
    contours: &[eyeforge_pipeline::contour::Contour],
    scale: f64,
) -> Vec<ContourView> {
    contours
        .iter()
        .map(|c| {
            let step = c.points.len().div_ceil(MAX_FRAME_POINTS).max(1);
            let pts: Vec<[f64; 2]> = c
                .points
                .iter()
                .step_by(step)
                .map(|p| [round3(p.x * scale), round3(p.y * scale)])
                .collect();
            ContourView {
                hole: c.hole,
                points: pts,
            }
        })
        .collect()
}

fn run_job(
    plan: segment::SegmentPlan,
    model_spec: ModelSpec,
    rerun: Option<segment::Rerun>,
    is_build: bool,
    cancel: Arc<AtomicBool>,
    tx: broadcast::Sender<Arc<str>>,
    me: Arc<std::sync::Mutex<Session>>,
) {
    let t0 = Instant::now();
    let mut last = t0 - 2 * FRAME_INTERVAL;
    let mut frames = 0usize;
    let mut current = String::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let opts = RunOptions {
            rerun,
            ..RunOptions::default()
        };
        let mut observer = |ev: segment::Event<'_>| {
            if cancel.load(Ordering::Relaxed) {
                return Control::Stop;
            }
            match ev {
                segment::Event::Started {
                    index,
                    total,
                    name,
                    max_iterations,
                } => {
                    current = name.to_string();
                    send(
                        &tx,
                        Event::Started {
                            index,
                            total,
                            structure: name.to_string(),
                            max_iterations,
                        },
                    );
                }
                segment::Event::Progress { index, progress } => {
                    if last.elapsed() >= FRAME_INTERVAL {
                        last = Instant::now();
                        frames += 1;
                        let scale = (1u64 << progress.level.min(16)) as f64;
                        let contours = eyeforge_pipeline::contour::zero_contours(progress.phi);
                        send(
                            &tx,
                            Event::Frame {
                                index,
                                structure: current.clone(),
                                level: progress.level,
                                iteration: progress.iteration,
                                max_iterations: progress.max_iterations,
                                area_px: progress.area_px,
                                elapsed_s: t0.elapsed().as_secs_f64(),
                                frames,
                                contours: contour_arrays(&contours, scale),
                            },
                        );
                    }
                }
                segment::Event::Finished { index, result } => {
                    send(
                        &tx,
                        Event::Finished {
                            index,
                            structure: result.name.to_string(),
                            iterations: result.iterations,
                            stopped_by: result.stopped_by,
                            seconds: result.seconds,
                            warnings: result.warnings.clone(),
                            contours: contour_arrays(&result.contours, 1.0),
                            wall_cuts: result.wall_cuts.clone(),
                        },
                    );
                }
                segment::Event::Refined { index, result } => {
                    send(
                        &tx,
                        Event::Refined {
                            index,
                            structure: result.name.to_string(),
                            warnings: result.warnings.clone(),
                            contours: contour_arrays(&result.contours, 1.0),
                        },
                    );
                }
            }
            Control::Continue
        };
        let mut seg = segment::run(&plan, &opts, &mut observer)?;
        // The refinements placed in the model's frame, by this session's model spec.
        eyeforge_pipeline::refine::run(
            &mut seg,
            &plan,
            opts.rerun.as_ref(),
            Some(&model_spec),
            &mut observer,
        );
        Ok::<_, eyeforge_pipeline::Error>(seg)
    }));
    let seconds = t0.elapsed().as_secs_f64();
    let fps = if seconds > 0.0 {
        frames as f64 / seconds
    } else {
        0.0
    };
    let mut s = me.lock().unwrap_or_else(|e| e.into_inner());
    s.cancel = None;
    match result {
        Ok(Ok(seg)) => {
            s.push_segmentation(seg);
            if is_build {
                // The model `eyeforge build` makes (build_model), its frame kept for edits.
                s.rebuild();
            } else {
                s.refuse_model("the model needs structures named globe_outer and globe_inner");
            }
            // Saved before "done" goes out, so that a reload right after finds it.
            crate::autosave::autosave(&mut s);
            send(
                &tx,
                Event::Done {
                    seconds,
                    frames,
                    frames_per_second: fps,
                    model: s.model().is_some(),
                    model_error: s.model_error().map(str::to_string),
                    model_error_at: s.model_error_at().to_vec(),
                },
            );
        }
        Ok(Err(eyeforge_pipeline::Error::Cancelled)) => {
            send(&tx, Event::Stopped { seconds, frames });
        }
        Ok(Err(e)) => {
            send(
                &tx,
                Event::Error {
                    error: e.to_string(),
                },
            );
        }
        Err(_) => {
            send(
                &tx,
                Event::Error {
                    error: "internal error: the segmentation panicked".into(),
                },
            );
        }
    }
}
