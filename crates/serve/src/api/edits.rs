//! Editing a session: its structures, defaults and model spec, segmenting it,
//! correcting contours by hand, the axis and the manual feature points.

use super::*;

pub(super) fn check_structure_name(name: &str) -> ApiResult<()> {
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(ApiError::bad(format!(
            "structure name {name:?}: use letters, digits, '_' and '-'"
        )));
    }
    Ok(())
}

pub(super) async fn put_structure(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
    ApiJson(input): ApiJson<StructureInput>,
) -> ApiResult<Json<SessionSummary>> {
    check_structure_name(&name)?;
    with(&st, &id, move |s, _| {
        s.set_structure(&name, input)?;
        Ok(Json(SessionSummary::of(s)))
    })
    .await
}

pub(super) async fn delete_structure(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
) -> ApiResult<Json<SessionSummary>> {
    with(&st, &id, move |s, _| {
        s.remove_structure(&name)?;
        Ok(Json(SessionSummary::of(s)))
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct DefaultsInput {
    #[serde(default)]
    px_per_mm: Option<f64>,
    #[serde(default)]
    params: Params,
}

pub(super) async fn put_defaults(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(d): ApiJson<DefaultsInput>,
) -> ApiResult<Json<SessionSummary>> {
    with(&st, &id, move |s, _| {
        s.set_defaults(d.params, d.px_per_mm)?;
        Ok(Json(SessionSummary::of(s)))
    })
    .await
}

pub(super) async fn put_model_spec(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(m): ApiJson<ModelSpec>,
) -> ApiResult<Json<OverlayReply>> {
    with(&st, &id, move |s, _| {
        s.set_model_spec(m)?;
        Ok(Json(OverlayReply {
            overlay: s.overlay(),
        }))
    })
    .await
}

/// `POST …/auto-init`: the structures proposed from the image alone (the session's summary and
/// what was found).
pub(super) async fn auto_init(State(st): St, Path(id): Path<String>) -> ApiResult<Json<AutoInit>> {
    with(&st, &id, |s, _| {
        let notes = s.auto_structures()?;
        Ok(Json(AutoInit {
            summary: SessionSummary::of(s),
            notes,
        }))
    })
    .await
}

/// The optional body of `POST …/segment`.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct SegmentInput {
    /// Segment only these structures again, keeping the others' contours.
    #[serde(default)]
    structures: Option<Vec<String>>,
}

pub(super) async fn start_segment(
    State(st): St,
    Path(id): Path<String>,
    body: axum::body::Bytes,
) -> ApiResult<Response> {
    // No body (or an empty one) segments every structure.
    let input: SegmentInput = if body.iter().all(u8::is_ascii_whitespace) {
        SegmentInput::default()
    } else {
        serde_json::from_slice(&body)
            .map_err(|e| ApiError::unprocessable(format!("request body: {e}")))?
    };
    if let Some(names) = &input.structures {
        if names.is_empty() {
            return Err(ApiError::unprocessable(
                "request body: \"structures\" names none; leave it out to segment all",
            ));
        }
        for n in names {
            check_structure_name(n)?;
        }
    }
    with(&st, &id, move |s, me| {
        s.start_segmentation(me.clone(), input.structures)?;
        Ok((StatusCode::ACCEPTED, Json(Started { started: true })).into_response())
    })
    .await
}

/// The body of `POST …/structures/NAME/contour`: one hand correction.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub(super) enum ContourEditInput {
    /// A brush or eraser stroke.
    Brush {
        mode: eyeforge_pipeline::contour::edit::BrushMode,
        radius_px: f64,
        stroke: Vec<[f64; 2]>,
    },
    /// A dragged stretch.
    Drag {
        from: [f64; 2],
        to: [f64; 2],
        radius_px: f64,
    },
}

/// Longest stroke taken, points (a minute of dragging at 60 events per second).
const MAX_STROKE_POINTS: usize = 4000;

pub(super) async fn edit_contour(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
    ApiJson(input): ApiJson<ContourEditInput>,
) -> ApiResult<Json<ContourEditReply>> {
    use eyeforge_pipeline::segment::ContourEdit;
    check_structure_name(&name)?;
    let p = |v: [f64; 2]| eyeforge_pipeline::core::Point2::new(v[0], v[1]);
    let edit = match input {
        ContourEditInput::Brush {
            mode,
            radius_px,
            stroke,
        } => {
            if stroke.len() > MAX_STROKE_POINTS {
                return Err(ApiError::unprocessable(format!(
                    "stroke: {} points, at most {MAX_STROKE_POINTS}; paint it in shorter strokes",
                    stroke.len()
                )));
            }
            ContourEdit::Brush {
                mode,
                stroke: eyeforge_pipeline::contour::edit::Stroke {
                    points: stroke.into_iter().map(p).collect(),
                    radius: radius_px,
                },
            }
        }
        ContourEditInput::Drag {
            from,
            to,
            radius_px,
        } => ContourEdit::Drag {
            from: p(from),
            to: p(to),
            radius_px,
        },
    };
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.edit_contour(&name, &edit)?;
        let edit = EditReply::of(s, None, t0);
        let seg = s.segmentation().cloned().expect("edited above");
        let st = seg.structure(&name).expect("edited above");
        let structure = EditedStructure {
            name: st.name.clone(),
            contours: session::contour_arrays(&st.contours, 1.0),
            enclosed_area_px: st.enclosed_area_px,
            hand_edits: st.hand_edits,
        };
        Ok(Json(ContourEditReply {
            edit,
            structure,
            segmentation_revision: s.revision(),
        }))
    })
    .await
}

pub(super) async fn stop_segment(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<Stopping>> {
    // Not through `with`: the lock is held only briefly by the running job.
    let sref = st.get(&id)?;
    let was = sref.lock().unwrap_or_else(|e| e.into_inner()).stop();
    Ok(Json(Stopping { stopping: was }))
}

pub(super) async fn segmentation(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<SegmentationReply>> {
    with(&st, &id, |s, _| {
        let seg = s
            .segmentation()
            .ok_or_else(|| ApiError::conflict("not segmented yet; POST …/segment"))?;
        Ok(Json(SegmentationReply::of(seg)))
    })
    .await
}

pub(super) async fn overlay(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<OverlayReply>> {
    with(&st, &id, |s, _| {
        Ok(Json(OverlayReply {
            overlay: s.overlay(),
        }))
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AxisInput {
    apex: [f64; 2],
    pole: [f64; 2],
}

pub(super) async fn put_axis(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(a): ApiJson<AxisInput>,
) -> ApiResult<Json<EditReply>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.set_axis(Some([a.apex, a.pole]))?;
        Ok(Json(EditReply::of(s, None, t0)))
    })
    .await
}

pub(super) async fn delete_axis(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<EditReply>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.set_axis(None)?;
        Ok(Json(EditReply::of(s, None, t0)))
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PointInput {
    structure: String,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MoveInput {
    x: f64,
    y: f64,
}

pub(super) async fn add_feature(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(p): ApiJson<PointInput>,
) -> ApiResult<Json<EditReply>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        need_segmentation(s)?;
        let i = s.add_feature(&p.structure, [p.x, p.y])?;
        Ok(Json(EditReply::of(s, Some((p.structure, i)), t0)))
    })
    .await
}

pub(super) fn need_segmentation(s: &Session) -> ApiResult<()> {
    if s.segmentation().is_none() {
        return Err(ApiError::conflict(
            "segment first: feature points snap to the contours",
        ));
    }
    Ok(())
}

pub(super) async fn move_feature(
    State(st): St,
    Path((id, structure, index)): Path<(String, String, usize)>,
    ApiJson(p): ApiJson<MoveInput>,
) -> ApiResult<Json<EditReply>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.move_feature(&structure, index, [p.x, p.y])?;
        Ok(Json(EditReply::of(s, Some((structure, index)), t0)))
    })
    .await
}

pub(super) async fn delete_feature(
    State(st): St,
    Path((id, structure, index)): Path<(String, String, usize)>,
) -> ApiResult<Json<EditReply>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.delete_feature(&structure, index)?;
        Ok(Json(EditReply::of(s, None, t0)))
    })
    .await
}
