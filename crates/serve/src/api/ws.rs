//! A session's WebSocket: forwards its [`crate::events::Event`]s and takes the client's
//! messages (stop, live-simulation commands).

use super::*;

pub(super) async fn ws(
    State(st): St,
    Path(id): Path<String>,
    up: WebSocketUpgrade,
) -> ApiResult<Response> {
    let sref = st.get(&id)?;
    let (rx, running, live) = {
        let s = sref.lock().unwrap_or_else(|e| e.into_inner());
        (s.events.subscribe(), s.running(), s.live.clone())
    };
    Ok(up.on_upgrade(move |socket| ws_loop(socket, rx, sref, live, running)))
}

pub(super) async fn ws_loop(
    mut socket: WebSocket,
    mut rx: tokio::sync::broadcast::Receiver<Arc<str>>,
    sref: SessionRef,
    live: LiveSlot,
    running: bool,
) {
    let hello = json!({"type": "hello", "running": running}).to_string();
    if socket.send(Message::Text(hello.into())).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            ev = rx.recv() => match ev {
                Ok(text) => {
                    if socket.send(Message::Text(text.to_string().into())).await.is_err() {
                        return;
                    }
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(n)) => {
                    let t = json!({"type": "lagged", "skipped": n}).to_string();
                    if socket.send(Message::Text(t.into())).await.is_err() { return; }
                }
                Err(_) => return,
            },
            msg = socket.recv() => match msg {
                Some(Ok(Message::Text(t))) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap_or(Value::Null);
                    let reply = match v["type"].as_str() {
                        Some("stop") => {
                            let was = sref.lock().unwrap_or_else(|e| e.into_inner()).stop();
                            Some(json!({"type": "stopping", "stopping": was}))
                        }
                        // Simulation commands are answered by the frames; only errors reply.
                        Some("drag" | "release" | "reset") => sim_message(&live, &v)
                            .err()
                            .map(|e| json!({"type": "sim_error", "error": e.message, "status": e.status.as_u16()})),
                        _ => Some(json!({"type": "error", "error": "unknown message; send {\"type\": \"stop\"} or a simulation message (drag, release, reset)"})),
                    };
                    if let Some(reply) = reply {
                        if socket.send(Message::Text(reply.to_string().into())).await.is_err() { return; }
                    }
                }
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            }
        }
    }
}
