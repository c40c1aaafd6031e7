//! A session's WebSocket: forwards its [`crate::events::Event`]s and takes the client's
//! messages (stop, live-simulation commands).

use super::*;
use crate::events::{Event, CLIENT_MESSAGES};

pub(super) async fn ws(
    State(st): St,
    Path(id): Path<String>,
    up: WebSocketUpgrade,
) -> ApiResult<Response> {
    let sref = st.get(&id)?;
    let (rx, running, live) = {
        let s = sref.lock().unwrap_or_else(|e| e.into_inner());
        (s.events().subscribe(), s.running(), s.live().clone())
    };
    Ok(up.on_upgrade(move |socket| ws_loop(socket, rx, sref, live, running)))
}

/// What the server answers a client's message (`None`: nothing; a simulation command is
/// answered by the frames it moves).
fn reply(text: &str, sref: &SessionRef, live: &LiveSlot) -> Option<Event> {
    let v: Value = serde_json::from_str(text).unwrap_or(Value::Null);
    let [stop, drag, release, reset] = CLIENT_MESSAGES;
    match v["type"].as_str() {
        Some(t) if t == stop => {
            let was = sref.lock().unwrap_or_else(|e| e.into_inner()).stop();
            Some(Event::Stopping { stopping: was })
        }
        Some(t) if t == drag || t == release || t == reset => {
            sim_message(live, &v).err().map(|e| Event::SimError {
                error: e.message,
                status: e.status.as_u16(),
            })
        }
        _ => Some(Event::Error {
            error: "unknown message; send {\"type\": \"stop\"} or a simulation message (drag, release, reset)".into(),
        }),
    }
}

async fn send(socket: &mut WebSocket, text: String) -> Result<(), axum::Error> {
    socket.send(Message::Text(text.into())).await
}

pub(super) async fn ws_loop(
    mut socket: WebSocket,
    mut rx: tokio::sync::broadcast::Receiver<Arc<str>>,
    sref: SessionRef,
    live: LiveSlot,
    running: bool,
) {
    if send(&mut socket, Event::Hello { running }.to_json())
        .await
        .is_err()
    {
        return;
    }
    loop {
        tokio::select! {
            ev = rx.recv() => match ev {
                Ok(text) => {
                    if send(&mut socket, text.to_string()).await.is_err() {
                        return;
                    }
                }
                Err(tokio::sync::broadcast::error::RecvError::Lagged(n)) => {
                    if send(&mut socket, Event::Lagged { skipped: n }.to_json()).await.is_err() {
                        return;
                    }
                }
                Err(_) => return,
            },
            msg = socket.recv() => match msg {
                Some(Ok(Message::Text(t))) => {
                    if let Some(r) = reply(t.as_str(), &sref, &live) {
                        if send(&mut socket, r.to_json()).await.is_err() {
                            return;
                        }
                    }
                }
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => {}
            }
        }
    }
}
