//! The live simulation of a session's model (started, read, stopped and steered over HTTP;
//! its frames go out on the WebSocket).

use super::*;

pub(super) async fn post_sim(
    State(st): St,
    Path(id): Path<String>,
    req: Request,
) -> ApiResult<Json<SimReply>> {
    let input: crate::live::LiveInput = optional_json(req).await?;
    let (model, events, slot) = with(&st, &id, |s, _| {
        Ok((need_model(s)?, s.events().clone(), s.live().clone()))
    })
    .await?;
    let sim = blocking(move || crate::live::LiveSim::start(&model, &input, events)).await?;
    let sim = Arc::new(sim);
    let body = sim.reply();
    // Replacing the old simulation drops it, which ends its thread.
    *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(sim);
    Ok(Json(body))
}

pub(super) fn live_sim(s: &Session) -> ApiResult<Arc<crate::live::LiveSim>> {
    s.live()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
        .ok_or_else(|| ApiError::conflict("no live simulation; start one with POST …/sim"))
}

pub(super) async fn get_sim(State(st): St, Path(id): Path<String>) -> ApiResult<Json<SimReply>> {
    let sim = with(&st, &id, |s, _| live_sim(s)).await?;
    Ok(Json(sim.reply()))
}

pub(super) async fn delete_sim(State(st): St, Path(id): Path<String>) -> ApiResult<StatusCode> {
    with(&st, &id, |s, _| {
        live_sim(s)?;
        *s.live().lock().unwrap_or_else(|e| e.into_inner()) = None;
        Ok(StatusCode::NO_CONTENT)
    })
    .await
}

pub(super) async fn sim_command(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(v): ApiJson<Value>,
) -> ApiResult<Json<Accepted>> {
    let slot = with(&st, &id, |s, _| Ok(s.live().clone())).await?;
    sim_message(&slot, &v)?;
    Ok(Json(Accepted { accepted: true }))
}

/// Applies a live-simulation message (`drag`, `release`, `reset`) to the session's simulation.
pub(super) fn sim_message(live: &LiveSlot, v: &Value) -> ApiResult<()> {
    let sim = live
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
        .ok_or_else(|| {
            ApiError::conflict("no live simulation; start one with POST /api/sessions/{id}/sim")
        })?;
    let c = sim.parse(v)?;
    sim.send(c)
}
