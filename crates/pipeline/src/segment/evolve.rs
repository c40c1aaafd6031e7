//! The run: every structure of a plan evolved in order (DRLSE, Li et al. 2010), the edge maps
//! shared between structures, the rules between them (containment, what a structure gives up,
//! the outer wall cut to the wall), the edge refinement along the whole contour, and the
//! re-run of some structures with the others kept.

use eyeforge_core::Structure;

use super::*;

/// What a run reports while it works.
pub enum Event<'a> {
    /// A structure starts.
    Started {
        /// Its index in the plan.
        index: usize,
        /// Number of structures.
        total: usize,
        /// Its name.
        name: &'a str,
        /// Iteration budget.
        max_iterations: usize,
    },
    /// Periodic progress of the current structure (the level set's convergence checks).
    Progress {
        /// Index of the structure.
        index: usize,
        /// The level set's progress record (iteration, area, φ).
        progress: &'a ls::Progress<'a>,
    },
    /// A structure is done.
    Finished {
        /// Index of the structure.
        index: usize,
        /// Its result.
        result: &'a StructureResult,
    },
    /// A structure's contours were refined after every structure had run, in the model's frame
    /// ([`crate::refine::run`]: [`EdgeRefineZone::Sclera`], `pupil_margin_channel`); this
    /// result replaces the one of its `Finished`.
    Refined {
        /// Index of the structure.
        index: usize,
        /// Its result.
        result: &'a StructureResult,
    },
}

/// Plan indices in the order the structures run: first the structures that another one
/// contains (their level sets are needed for its union), then the others, each group in spec
/// order. Moving the contained ones to the front (rather than deferring their container) keeps
/// the structures that share a channel or an edge map next to each other, so each is freed as
/// early as in spec order (`bench segment`: 37.8 bytes/pixel at peak, against 41.5 when the
/// `background_distance` channel of the globe and lens had to outlive the iris and ciliary
/// body).
pub(crate) fn run_order(structures: &[StructurePlan]) -> Vec<usize> {
    let n = structures.len();
    let contained = contained_flags(structures);
    let mut order: Vec<usize> = (0..n)
        .filter(|&i| contained[i])
        .chain((0..n).filter(|&i| !contained[i]))
        .collect();
    // The outer wall is cut to a band around the cavity (`wall::cut_to_wall`): the cavity first.
    let at =
        |name: Structure, order: &[usize]| order.iter().position(|&i| structures[i].name == name);
    // A structure runs after those it gives up (`GIVES_UP`), unless a structure one of them
    // lies in has to come first.
    let pairs = GIVES_UP
        .iter()
        .flat_map(|(later, firsts)| firsts.iter().map(move |first| (*later, *first)));
    for (later, first) in pairs {
        if let (Some(l), Some(f)) = (at(later, &order), at(first, &order)) {
            if l < f && contained[order[l]] == contained[order[f]] {
                let x = order.remove(f);
                order.insert(l, x);
            }
        }
    }
    if let (Some(o), Some(i)) = (
        at(Structure::GlobeOuter, &order),
        at(Structure::GlobeInner, &order),
    ) {
        if o < i {
            let inner = order.remove(i);
            order.insert(o, inner);
        }
    }
    order
}

/// Fronts do not overlap: each structure here gives up the regions of those it names
/// (φ ← max(φ, −φ_other)). The iris and the ciliary body give up the lens (a crack can leave a
/// piece of it beside them), and the ciliary body, grown along the iris it joins, the iris.
pub(super) const GIVES_UP: [(Structure, &[Structure]); 2] = [
    (Structure::Iris, &[Structure::Lens]),
    (Structure::CiliaryBody, &[Structure::Lens, Structure::Iris]),
];

/// The edge maps of `chan` for `p` (σ, padding, levels), the channel divided by the contrast
/// scale `k` first (Li et al. 2010's g = 1/(1 + |∇G_σ ∗ I/k|²)).
fn edge_pyramid(chan: &Grid2<f32>, k: f64, p: &ls::ProductionParams) -> ls::EdgePyramid {
    let sigma = p.drlse.sigma as f32;
    if k == 1.0 {
        ls::EdgePyramid::new(chan, sigma, p.coarse_to_fine, p.padding)
    } else {
        let (rows, cols) = chan.shape();
        let kf = k as f32;
        let v = chan.as_slice().par_iter().map(|&v| v / kf).collect();
        let scaled = Grid2::from_vec(rows, cols, v).expect("one value per pixel");
        ls::EdgePyramid::new(&scaled, sigma, p.coarse_to_fine, p.padding)
    }
}

/// One evolution from `init` (Li et al. 2010, Eq. 30), then, when it settled and `refine` > 0,
/// `refine` iterations with α = 0, as the reference demos end: the edge term alone moves the
/// front onto the minimum of g, the middle of the blurred edge.
fn evolve_on(
    pyr: &ls::EdgePyramid,
    init: &Grid2<bool>,
    p: &ls::ProductionParams,
    refine: usize,
    cb: &mut dyn FnMut(&ls::Progress<'_>) -> ls::Control,
) -> std::result::Result<ls::Evolution, ls::LevelSetError> {
    let mut ev = ls::evolve(pyr, init, p, cb)?;
    let settled = matches!(
        ev.stop,
        ls::StopReason::Converged | ls::StopReason::MaxIterations
    );
    if refine > 0 && settled {
        let inside = ev.phi.map(|&v| v < 0.0);
        let mut q = p.clone();
        q.drlse.alpha = 0.0;
        q.max_iterations = refine;
        q.check_every = refine;
        q.coarse_to_fine = 0;
        q.max_area_px = None;
        if inside.as_slice().iter().any(|&v| v) {
            ev.phi = Grid2::new(0, 0, 0.0); // free it before the new buffers exist
            let r = ls::evolve(pyr, &inside, &q, &mut |_| ls::Control::Continue)?;
            ev.phi = r.phi;
            ev.iterations += r.iterations;
        }
    }
    Ok(ev)
}

/// The channels a content that ran out is segmented on again, in the order of how generally
/// they tell tissue from the fluids and the slide: the distance from the slide's colour first.
const LEAK_RETRY_CHANNELS: [Channel; 7] = [
    Channel::BackgroundDistance,
    Channel::Saturation,
    Channel::R,
    Channel::Gray,
    Channel::G,
    Channel::LabB,
    Channel::LabA,
];

/// The largest plausible region of a structure inside the globe, pixels: 150 mm² for the lens
/// (a 10 × 5 mm lens is 39 mm²) and 60 mm² for the iris or the ciliary body (both sides of a
/// meridional section together about 4–7 mm²: an iris 0.5 mm thick and 3.5–3.8 mm long, a
/// triangular ciliary body 4.6–6.3 mm long and up to 1 mm thick;
/// shared/reference/eye-anatomy.md). Without a scale only the image frame bounds them
/// (`f64::INFINITY`); `None` for the walls, which are not checked.
fn content_area_bound(s: &StructurePlan, px_per_mm: Option<f64>) -> Option<f64> {
    let mm2 = match s.name.known()? {
        Structure::Lens => 150.0,
        Structure::Iris | Structure::CiliaryBody => 60.0,
        Structure::GlobeOuter | Structure::GlobeInner => return None,
    };
    Some(px_per_mm.map_or(f64::INFINITY, |k| mm2 * k * k))
}

/// Whether an evolution of a content ran out of it: to the image frame, or past its bound.
fn leaked(ev: &ls::Evolution) -> bool {
    ev.warnings.iter().any(|w| {
        matches!(
            w,
            ls::Warning::ReachedBorder | ls::Warning::AreaLimit { .. }
        )
    })
}

/// Per plan index: whether another structure contains it.
pub(super) fn contained_flags(structures: &[StructurePlan]) -> Vec<bool> {
    (0..structures.len())
        .map(|i| structures.iter().any(|s| s.contains.contains(&i)))
        .collect()
}

/// A level-set function cut to the bounding box of one outer contour, plus a margin: all a
/// union needs of a contained structure (its blobs are small, but can lie on both sides of the
/// globe, so one box around all of them could hold most of the image).
pub(super) struct PhiCrop {
    pub(super) r0: usize,
    pub(super) c0: usize,
    pub(super) phi: Grid2<f32>,
}

impl PhiCrop {
    /// Margin around a contour's bounding box, pixels: more than the φ < 1 band around the zero
    /// level set, so the union's zero crossings near the contour are those of the full φ.
    const MARGIN: usize = 3;

    /// One crop per outer (non-hole) contour of `phi` (its [`eyeforge_contour::zero_contours`]).
    pub(super) fn around(phi: &Grid2<f32>, contours: &[Contour]) -> Vec<PhiCrop> {
        let (rows, cols) = phi.shape();
        if rows == 0 || cols == 0 {
            return Vec::new();
        }
        contours
            .iter()
            .filter(|c| !c.hole && !c.points.is_empty())
            .map(|c| {
                let (mut x0, mut y0, mut x1, mut y1) = (
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                );
                for p in &c.points {
                    x0 = x0.min(p.x);
                    y0 = y0.min(p.y);
                    x1 = x1.max(p.x);
                    y1 = y1.max(p.y);
                }
                let lo = |v: f64| (v.floor().max(0.0) as usize).saturating_sub(Self::MARGIN);
                let hi =
                    |v: f64, n: usize| ((v.ceil().max(0.0) as usize) + Self::MARGIN).min(n - 1);
                let (r0, c0) = (lo(y0).min(rows - 1), lo(x0).min(cols - 1));
                let (r1, c1) = (hi(y1, rows).max(r0), hi(x1, cols).max(c0));
                PhiCrop {
                    r0,
                    c0,
                    phi: Grid2::from_fn(r1 - r0 + 1, c1 - c0 + 1, |r, c| phi[(r0 + r, c0 + c)]),
                }
            })
            .collect()
    }

    /// φ ← max(φ, −φ_crop) over the crop: the region less the crop's (φ < 0 inside), the
    /// zero level set still sub-pixel.
    pub(super) fn subtract_from(&self, phi: &mut Grid2<f32>) {
        let (rows, cols) = self.phi.shape();
        for r in 0..rows {
            for c in 0..cols {
                let v = &mut phi[(self.r0 + r, self.c0 + c)];
                *v = v.max(-self.phi[(r, c)]);
            }
        }
    }

    /// φ ← min(φ, φ_crop) over the crop: the union of the two regions (φ < 0 inside), with
    /// its zero level set still sub-pixel where either function crosses zero.
    pub(super) fn union_into(&self, phi: &mut Grid2<f32>) {
        let (rows, cols) = self.phi.shape();
        for r in 0..rows {
            for c in 0..cols {
                let v = &mut phi[(self.r0 + r, self.c0 + c)];
                *v = v.min(self.phi[(r, c)]);
            }
        }
    }
}

/// What makes two structures' edge maps identical: channel, contrast, σ, padding, levels.
pub(super) type PyramidKey = (Channel, u64, u32, u8, usize);

pub(super) fn pyramid_key(s: &StructurePlan) -> Option<PyramidKey> {
    match &s.method {
        Method::Production { params: p, .. } => Some((
            s.channel,
            s.edge_contrast.to_bits(),
            (p.drlse.sigma as f32).to_bits(),
            p.padding as u8,
            p.coarse_to_fine,
        )),
        Method::Reference { .. } => None,
    }
}

/// Options of a run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Keep the final φ of every structure in the result.
    pub keep_phi: bool,
    /// Re-run only some structures and keep the others' results from an earlier run.
    pub rerun: Option<Rerun>,
}

/// Which structures a run segments again, and the earlier segmentation it keeps the others
/// from. The rules between structures use the kept contours where the re-run structure needs
/// them: what it `contains` is joined to it, what it gives up is cut from it, and the outer
/// wall is cut to the band around the kept cavity. A kept structure is not changed, even
/// one that contains the re-run structure.
#[derive(Clone, Debug)]
pub struct Rerun {
    /// The structures to segment again.
    pub structures: Vec<String>,
    /// The earlier segmentation of the same image.
    pub previous: std::sync::Arc<Segmentation>,
}

/// Runs every structure of `plan` in order; channels and edge maps are computed once per
/// (channel, σ, padding, levels) and shared between structures.
pub fn run(
    plan: &SegmentPlan,
    opts: &RunOptions,
    observer: &mut dyn FnMut(Event<'_>) -> ls::Control,
) -> Result<Segmentation> {
    let mut channels: HashMap<Channel, Grid2<f32>> = HashMap::new();
    let mut pyramids: HashMap<PyramidKey, ls::EdgePyramid> = HashMap::new();
    // Channels and edge maps are dropped after their last use to bound peak memory.
    let mut last_channel: HashMap<Channel, usize> = HashMap::new();
    let mut last_pyramid: HashMap<PyramidKey, usize> = HashMap::new();
    let order = run_order(&plan.structures);
    let mut reuse = kept_results(plan, opts.rerun.as_ref())?;
    for &i in &order {
        let s = &plan.structures[i];
        if reuse[i].is_some() {
            continue;
        }
        last_channel.insert(s.channel, i);
        if let Some(k) = pyramid_key(s) {
            last_pyramid.insert(k, i);
        }
    }
    let contained = contained_flags(&plan.structures);
    // The level sets of contained structures, cropped to where they are near or inside.
    let mut kept: HashMap<usize, Vec<PhiCrop>> = HashMap::new();
    let total = plan.structures.len();
    let mut results: Vec<Option<StructureResult>> = (0..total).map(|_| None).collect();
    // Contents whose region ran out of the globe on every channel tried.
    let mut ran_out: std::collections::HashSet<usize> = std::collections::HashSet::new();
    for &index in &order {
        let s = &plan.structures[index];
        let given_up = GIVES_UP
            .iter()
            .any(|(_, others)| s.name.known().is_some_and(|n| others.contains(&n)));
        if let Some(r) = reuse[index].take() {
            if contained[index] || given_up {
                let (rows, cols) = (plan.image.height as usize, plan.image.width as usize);
                let phi = eyeforge_contour::edit::signed_distance(rows, cols, &r.contours);
                kept.insert(index, PhiCrop::around(&phi, &r.contours));
            }
            results[index] = Some(r);
            continue;
        }
        let t0 = Instant::now();
        if observer(Event::Started {
            index,
            total,
            name: &s.name,
            max_iterations: s.method.max_iterations(),
        }) == ls::Control::Stop
        {
            return Err(Error::Cancelled);
        }
        let chan = channels
            .entry(s.channel)
            .or_insert_with(|| plan.image.channel(s.channel));
        // The channel a content was segmented on again, and its grid, kept for the edge refinement.
        let mut retried: Option<(Channel, Grid2<f32>)> = None;
        let (phi, iterations, stop, warnings) = match &s.method {
            Method::Reference {
                params,
                inner,
                outer,
            } => {
                let k = s.edge_contrast;
                let img = chan.map(|&v| v as f64 / k);
                let phi = ls::reference::run_demo(&img, &s.init.mask(), params, *inner, *outer);
                let phi = phi.map(|&v| v as f32);
                (
                    phi,
                    inner * (outer + 1),
                    ls::StopReason::MaxIterations,
                    Vec::new(),
                )
            }
            Method::Production {
                params: p, refine, ..
            } => {
                let key = pyramid_key(s).expect("production structures have a pyramid");
                let pyr = pyramids
                    .entry(key)
                    .or_insert_with(|| edge_pyramid(chan, s.edge_contrast, p));
                let mut cb = |pr: &ls::Progress<'_>| {
                    observer(Event::Progress {
                        index,
                        progress: pr,
                    })
                };
                let fail = |e: ls::LevelSetError| Error::Structure {
                    path: plan.spec_path.clone(),
                    structure: s.name.to_string(),
                    why: e.to_string(),
                };
                let init = s.init.mask();
                let bound = content_area_bound(s, plan.px_per_mm);
                let mut q = p.clone();
                if let Some(b) = bound.filter(|b| b.is_finite()) {
                    // A leak need not run on to the frame before it is retried.
                    q.max_area_px = Some(q.max_area_px.map_or(b, |m| m.min(b)));
                }
                let mut ev = evolve_on(pyr, &init, &q, *refine, &mut cb).map_err(fail)?;
                let mut notes = Vec::new();
                if bound.is_some() && (leaked(&ev) || ev.stop == ls::StopReason::Vanished) {
                    // A structure inside the globe that reaches the frame, or outgrows any eye's,
                    // ran out through an edge this channel does not show; one that vanished had
                    // no edge to hold it. The other channels are tried at the same balloon
                    // weight, then all of them at half of it.
                    let mut found = None;
                    'retry: for scale in [1.0, 0.5] {
                        for ch in LEAK_RETRY_CHANNELS {
                            if scale == 1.0 && ch == s.channel {
                                continue;
                            }
                            let alt = plan.image.channel(ch);
                            let pyr = edge_pyramid(&alt, s.edge_contrast, &q);
                            let mut r = q.clone();
                            r.drlse.alpha *= scale;
                            let e = evolve_on(&pyr, &init, &r, *refine, &mut cb).map_err(fail)?;
                            if e.stop == ls::StopReason::Cancelled {
                                return Err(Error::Cancelled);
                            }
                            if !leaked(&e) && e.stop != ls::StopReason::Vanished {
                                found = Some((ch, scale, e, alt));
                                break 'retry;
                            }
                        }
                    }
                    let limit = match bound {
                        Some(b) if b.is_finite() => format!(" or past {b:.0} px"),
                        _ => String::new(),
                    };
                    let what = if ev.stop == ls::StopReason::Vanished {
                        "the region vanished".to_string()
                    } else {
                        format!("the region ran out of the structure (to the image border{limit})")
                    };
                    let first = s.channel.name();
                    match found {
                        Some((ch, scale, e, alt)) => {
                            notes.push(format!(
                                "{}: on {first} {what}; segmented on {}{} instead",
                                s.name,
                                ch.name(),
                                if scale < 1.0 {
                                    " with half the balloon weight"
                                } else {
                                    ""
                                }
                            ));
                            retried = Some((ch, alt));
                            ev = e;
                        }
                        None => {
                            notes.push(format!(
                                "{}: on {first} {what}, and on every other channel it vanished or ran out of the structure (to the image border{limit}); give it a start inside it, or its channel",
                                s.name
                            ));
                            if leaked(&ev) {
                                ran_out.insert(index);
                            }
                        }
                    }
                }
                if ev.stop == ls::StopReason::Cancelled {
                    return Err(Error::Cancelled);
                }
                let warnings = ev
                    .warnings
                    .iter()
                    .map(|w| format!("{}: {w}", s.name))
                    .chain(notes)
                    .collect();
                (ev.phi, ev.iterations, ev.stop, warnings)
            }
        };
        let mut phi = phi;
        let mut warnings = warnings;
        for k in &s.contains {
            if ran_out.contains(k) {
                // Joined, a region that ran out of the globe would make the cavity the frame.
                warnings.push(format!(
                    "{}: {} ran out of the globe, so it is not part of this region",
                    s.name, plan.structures[*k].name
                ));
                continue;
            }
            for c in kept.get(k).into_iter().flatten() {
                c.union_into(&mut phi);
            }
        }
        let gives_up = GIVES_UP.iter().filter(|(n, _)| s.name == *n);
        for other in gives_up.flat_map(|(_, others)| others.iter()) {
            if let Some(i) = plan.structures.iter().position(|t| t.name == *other) {
                for c in kept.get(&i).into_iter().flatten() {
                    c.subtract_from(&mut phi);
                }
            }
        }
        let mut contours = eyeforge_contour::zero_contours(&phi);
        let mut wall_cuts = Vec::new();
        if s.name == Structure::GlobeOuter {
            let inner = plan
                .structures
                .iter()
                .position(|t| t.name == Structure::GlobeInner)
                .and_then(|i| results[i].as_ref());
            if let Some(inner) = inner {
                let cuts =
                    crate::wall::cut_to_wall(&mut phi, &contours, &inner.contours, plan.px_per_mm);
                if !cuts.is_empty() {
                    for (cut, note) in cuts {
                        wall_cuts.push(cut);
                        warnings.push(note);
                    }
                    contours = eyeforge_contour::zero_contours(&phi);
                }
            }
        }
        if contained[index] || given_up {
            kept.insert(index, PhiCrop::around(&phi, &contours));
        }
        if let Method::Production {
            edge_refine_px,
            edge_refine_zone,
            edge_refine_median,
            edge_refine_method,
            ..
        } = s.method
        {
            if edge_refine_px > 0.0 && edge_refine_zone == EdgeRefineZone::All {
                let chan = match &retried {
                    Some((_, grid)) => Some(grid),
                    None => channels.get(&s.channel),
                };
                if let Some(chan) = chan {
                    let er = eyeforge_contour::EdgeRefine {
                        max_shift_px: edge_refine_px,
                        median_half_window: edge_refine_median,
                        locator: edge_refine_method.locator(),
                        ..eyeforge_contour::EdgeRefine::default()
                    };
                    eyeforge_contour::refine_to_edges(&mut contours, chan, &er);
                }
            }
        }
        if last_channel.get(&s.channel) == Some(&index) {
            channels.remove(&s.channel);
        }
        if let Some(k) = pyramid_key(s) {
            if last_pyramid.get(&k) == Some(&index) {
                pyramids.remove(&k);
            }
        }
        let area_px = phi.as_slice().iter().filter(|&&v| v < 0.0).count() as f64;
        let result = StructureResult {
            name: s.name.clone(),
            evolve: s.evolve,
            mode: match s.method {
                Method::Production { .. } => Mode::Production,
                Method::Reference { .. } => Mode::Reference,
            },
            channel: retried.as_ref().map_or(s.channel, |r| r.0),
            enclosed_area_px: eyeforge_contour::enclosed_area(&contours),
            contours,
            area_px,
            iterations,
            stopped_by: stop,
            warnings,
            wall_cuts,
            seconds: t0.elapsed().as_secs_f64(),
            phi: opts.keep_phi.then_some(phi),
            hand_edits: 0,
        };
        observer(Event::Finished {
            index,
            result: &result,
        });
        results[index] = Some(result);
    }
    let results: Vec<StructureResult> = results.into_iter().flatten().collect();
    Ok(Segmentation {
        image: plan.image_path.clone(),
        width: plan.image.width,
        height: plan.image.height,
        px_per_mm: plan.px_per_mm,
        coordinates:
            "pixels; x right, y down; the centre of the pixel in column i, row j is (i, j)".into(),
        structures: results,
    })
}

/// Per structure of `plan`, its result kept from `rerun`'s earlier segmentation (`None`: it
/// is segmented); all `None` without a re-run.
pub(super) fn kept_results(
    plan: &SegmentPlan,
    rerun: Option<&Rerun>,
) -> Result<Vec<Option<StructureResult>>> {
    let n = plan.structures.len();
    let Some(r) = rerun else {
        return Ok(vec![None; n]);
    };
    let fail = |structure: &str, why: String| Error::Structure {
        path: plan.spec_path.clone(),
        structure: structure.to_string(),
        why,
    };
    for name in &r.structures {
        if !plan.structures.iter().any(|s| &s.name == name) {
            return Err(fail(
                name,
                "is not in the spec, so it cannot be segmented again".into(),
            ));
        }
    }
    let (w, h) = (plan.image.width, plan.image.height);
    if (r.previous.width, r.previous.height) != (w, h) {
        return Err(Error::Usage(format!(
            "the earlier segmentation is of a {}×{} image, this one is {w}×{h}: segment all structures",
            r.previous.width, r.previous.height
        )));
    }
    plan.structures
        .iter()
        .map(|s| {
            if r.structures.iter().any(|n| *n == s.name) {
                return Ok(None);
            }
            match r.previous.structure(&s.name) {
                Some(k) => Ok(Some(k.clone())),
                None => Err(fail(
                    &s.name,
                    "was not segmented before, so it cannot be kept: segment it too".into(),
                )),
            }
        })
        .collect()
}
