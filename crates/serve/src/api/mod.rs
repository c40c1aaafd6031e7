//! The HTTP and WebSocket API (documented in `assets/openapi.json`, served at
//! `/api/openapi.json`): the shared state and the router here, the handlers by resource in
//! the submodules, the WebSocket's messages in [`crate::events`].

#[cfg(test)]
mod doc_check;
mod edits;
mod guard;
mod outputs;
mod sessions;
mod sim;
mod ws;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, JsonRejection, QueryRejection};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, FromRequest, Path, Query, Request, State};
use axum::http::{header, HeaderValue, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put, MethodRouter};
use axum::{Json, Router};
use eyeforge_pipeline::build::SurfaceFormat;
use eyeforge_pipeline::core::TissueName;
use eyeforge_pipeline::imageio::{Channel, ParseChannelError};
use eyeforge_pipeline::model::{Features, ModelSpec, SchematicEye};
use eyeforge_pipeline::phantom_gen::{PhantomParams, Style};
use eyeforge_pipeline::spec::{Params, SegmentSpec};
use rand::TryRngCore;
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::Value;

use crate::assets::Assets;
use crate::autosave::Autosaves;
use crate::error::{ApiError, ApiResult};
use crate::paths::Root;
use crate::replies::*;
use crate::session::{self, ImageData, LiveSlot, Origin, Session, StructureInput};
use crate::ServeOptions;

use edits::*;
use guard::{guard, json_errors, openapi, security_headers, static_asset};
use outputs::*;
use sessions::*;
use sim::*;
use ws::ws;

pub use crate::view::{surfaces_binary, SAME_SURFACE};
pub use guard::{is_loopback_host, TOKEN_COOKIE, TOKEN_HEADER};

/// A shared session.
pub type SessionRef = Arc<Mutex<Session>>;

/// State shared by every request.
pub struct AppState {
    /// The working directory.
    pub root: Root,
    /// Limits.
    pub opts: ServeOptions,
    sessions: Mutex<HashMap<String, SessionRef>>,
    /// Where sessions are autosaved (`None` when they are not).
    autosaves: Option<Arc<Autosaves>>,
    /// One mesh at a time (meshing is the heaviest request; others wait their turn).
    mesh_permit: tokio::sync::Semaphore,
}

impl AppState {
    /// State over `root` with `opts`.
    pub fn new(root: Root, opts: ServeOptions) -> Self {
        let autosaves = opts
            .autosave
            .then(|| Arc::new(Autosaves::new(root.clone())));
        Self {
            root,
            opts,
            autosaves,
            sessions: Mutex::new(HashMap::new()),
            mesh_permit: tokio::sync::Semaphore::new(1),
        }
    }

    fn get(&self, id: &str) -> ApiResult<SessionRef> {
        let map = self.sessions.lock().unwrap_or_else(|e| e.into_inner());
        map.get(id).cloned().ok_or_else(|| {
            ApiError::not_found(format!(
                "unknown session {:?}; create one with POST /api/sessions",
                id.chars().take(64).collect::<String>()
            ))
        })
    }

    fn insert(&self, s: Session) -> ApiResult<String> {
        let mut bytes = [0u8; 16];
        rand::rngs::OsRng
            .try_fill_bytes(&mut bytes)
            .map_err(|e| ApiError::internal(format!("no randomness for a session id: {e}")))?;
        let id: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        self.insert_as(id, s)
    }

    /// Whether session `id` is in memory.
    fn live(&self, id: &str) -> bool {
        let map = self.sessions.lock().unwrap_or_else(|e| e.into_inner());
        map.contains_key(id)
    }

    /// Keeps `s` as session `id`, autosaved from now on.
    fn insert_as(&self, id: String, mut s: Session) -> ApiResult<String> {
        if let Some(store) = &self.autosaves {
            s.autosave = Some(store.mark(&id));
            crate::autosave::autosave(&mut s);
        }
        let mut map = self.sessions.lock().unwrap_or_else(|e| e.into_inner());
        while map.len() >= self.opts.max_sessions.max(1) {
            // Evict the least recently used idle session; never one that a page holds open
            // (its WebSocket is connected) or that is segmenting.
            let victim = map
                .iter()
                .filter_map(|(k, v)| {
                    v.try_lock()
                        .ok()
                        .map(|s| (k.clone(), s.last_used, s.running() || s.attached()))
                })
                .filter(|x| !x.2)
                .min_by_key(|x| x.1)
                .map(|x| x.0);
            match victim {
                Some(k) => {
                    if let Some(old) = map.remove(&k) {
                        end_session(&old);
                    }
                }
                None => {
                    return Err(ApiError::new(
                        StatusCode::SERVICE_UNAVAILABLE,
                        format!(
                            "all {} sessions are open in a page or busy; close a workbench tab \
                             and try again",
                            self.opts.max_sessions.max(1)
                        ),
                    ))
                }
            }
        }
        map.insert(id.clone(), Arc::new(Mutex::new(s)));
        if let Some(store) = &self.autosaves {
            store.prune(&|k| map.contains_key(k));
        }
        Ok(id)
    }

    fn remove(&self, id: &str) -> ApiResult<()> {
        let mut map = self.sessions.lock().unwrap_or_else(|e| e.into_inner());
        match map.remove(id) {
            Some(s) => {
                end_session(&s);
                Ok(())
            }
            None => Err(ApiError::not_found(format!("unknown session {id:?}"))),
        }
    }
}

/// Stops what a dropped session runs.
fn end_session(s: &SessionRef) {
    s.lock().unwrap_or_else(|e| e.into_inner()).end();
}

pub(super) type St = State<Arc<AppState>>;

/// JSON body extractor whose rejections are JSON errors.
pub struct ApiJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;
    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match Json::<T>::from_request(req, state).await {
            Ok(Json(v)) => Ok(ApiJson(v)),
            Err(e) => Err(json_rejection(e)),
        }
    }
}

fn json_rejection(e: JsonRejection) -> ApiError {
    let status = match &e {
        JsonRejection::MissingJsonContentType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
        JsonRejection::JsonSyntaxError(_) => StatusCode::BAD_REQUEST,
        JsonRejection::JsonDataError(_) => StatusCode::UNPROCESSABLE_ENTITY,
        other => other.status(),
    };
    ApiError::new(status, format!("request body: {}", e.body_text()))
}

/// Runs `f` on the session in a blocking thread (the library calls are CPU work).
pub(super) async fn with<T: Send + 'static>(
    st: &AppState,
    id: &str,
    f: impl FnOnce(&mut Session, &SessionRef) -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    let sref = st.get(id)?;
    tokio::task::spawn_blocking(move || {
        let mut g = sref.lock().unwrap_or_else(|e| e.into_inner());
        g.last_used = Instant::now();
        let out = f(&mut g, &sref);
        crate::autosave::autosave(&mut g);
        out
    })
    .await
    .map_err(|_| {
        ApiError::internal("internal error while handling the request (the server keeps running)")
    })?
}

pub(super) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f).await.map_err(|_| {
        ApiError::internal("internal error while handling the request (the server keeps running)")
    })?
}

/// The API's routes under `/api`, each path with its methods (also what the test of
/// `openapi.json` compares the document with).
pub(crate) fn api_routes(upload_limit: usize) -> Vec<(&'static str, MethodRouter<Arc<AppState>>)> {
    vec![
        (
            "/health",
            get(|| async {
                Json(Health {
                    ok: true,
                    version: env!("CARGO_PKG_VERSION"),
                })
            }),
        ),
        ("/openapi.json", get(openapi)),
        ("/files", get(files)),
        (
            "/parameters",
            get(|| async { Json(crate::params::parameter_docs()) }),
        ),
        (
            "/schematic-eyes",
            get(|| async {
                Json(
                    SchematicEye::ALL
                        .iter()
                        .map(|e| e.name())
                        .collect::<Vec<_>>(),
                )
            }),
        ),
        ("/sessions", post(create_session).get(list_sessions)),
        (
            "/sessions/upload",
            post(upload).layer(DefaultBodyLimit::max(upload_limit)),
        ),
        ("/sessions/{id}", get(session_state).delete(delete_session)),
        ("/sessions/{id}/image", get(image)),
        ("/sessions/{id}/channel/{name}", get(channel_image)),
        ("/sessions/{id}/spec", get(spec).put(put_spec)),
        ("/sessions/{id}/spec.toml", get(spec_toml)),
        ("/sessions/{id}/features.json", get(features_json)),
        (
            "/sessions/{id}/structures/{name}",
            put(put_structure).delete(delete_structure),
        ),
        (
            "/sessions/{id}/structures/{name}/contour",
            post(edit_contour),
        ),
        ("/sessions/{id}/defaults", put(put_defaults)),
        ("/sessions/{id}/model-spec", put(put_model_spec)),
        ("/sessions/{id}/auto-init", post(auto_init)),
        ("/sessions/{id}/segment", post(start_segment)),
        ("/sessions/{id}/segment/stop", post(stop_segment)),
        ("/sessions/{id}/segmentation", get(segmentation)),
        ("/sessions/{id}/ws", get(ws)),
        ("/sessions/{id}/overlay", get(overlay)),
        ("/sessions/{id}/axis", put(put_axis).delete(delete_axis)),
        ("/sessions/{id}/features", post(add_feature).get(overlay)),
        (
            "/sessions/{id}/features/{structure}/{index}",
            put(move_feature).delete(delete_feature),
        ),
        ("/sessions/{id}/measurements", get(measurements)),
        ("/sessions/{id}/surfaces", get(surfaces)),
        ("/sessions/{id}/surfaces/{file}", get(surface_file)),
        ("/sessions/{id}/model.json", get(model_json)),
        ("/sessions/{id}/report.html", get(report)),
        ("/sessions/{id}/save", post(save)),
        ("/sessions/{id}/mesh", post(post_mesh).get(get_mesh)),
        ("/sessions/{id}/mesh/{file}", get(mesh_file)),
        (
            "/sessions/{id}/sim",
            post(post_sim).get(get_sim).delete(delete_sim),
        ),
        ("/sessions/{id}/sim/command", post(sim_command)),
    ]
}

/// The router of the whole application (API, WebSocket, embedded front end).
pub fn router(state: Arc<AppState>) -> Router {
    let api = api_routes(state.opts.max_upload_bytes)
        .into_iter()
        .fold(Router::new(), |r, (path, methods)| r.route(path, methods))
        .fallback(|| async { ApiError::not_found("no such API endpoint; see /api/openapi.json") })
        .layer(DefaultBodyLimit::max(2 * 1024 * 1024))
        .layer(axum::middleware::from_fn(json_errors));
    let guard_state = state.clone();
    Router::new()
        .nest("/api", api)
        .fallback(get(static_asset))
        .layer(axum::middleware::from_fn(
            move |req: Request, next: axum::middleware::Next| {
                let opts = guard_state.opts.clone();
                async move {
                    let mut resp = match guard(&req, &opts) {
                        Err(e) => e.into_response(),
                        Ok(Some(redirect)) => redirect,
                        Ok(None) => next.run(req).await,
                    };
                    security_headers(resp.headers_mut());
                    resp
                }
            },
        ))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(
            |_e: Box<dyn std::any::Any + Send>| {
                ApiError::internal(
                    "internal error while handling the request (the server keeps running)",
                )
                .into_response()
            },
        ))
        .with_state(state)
}

pub(super) async fn optional_json<T: DeserializeOwned + Default>(req: Request) -> ApiResult<T> {
    let bytes = axum::body::to_bytes(req.into_body(), 64 * 1024)
        .await
        .map_err(|e| ApiError::bad(format!("request body: {e}")))?;
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Ok(T::default());
    }
    serde_json::from_slice(&bytes).map_err(|e| {
        let status = if e.is_data() {
            StatusCode::UNPROCESSABLE_ENTITY
        } else {
            StatusCode::BAD_REQUEST
        };
        ApiError::new(status, format!("request body: {e}"))
    })
}

pub(super) fn attachment(bytes: Vec<u8>, mime: &'static str, name: &str) -> Response {
    let disp = format!("attachment; filename=\"{name}\"");
    let mut r = ([(header::CONTENT_TYPE, mime)], bytes).into_response();
    if let Ok(v) = HeaderValue::from_str(&disp) {
        r.headers_mut().insert(header::CONTENT_DISPOSITION, v);
    }
    r
}

pub(super) fn need_model(s: &Session) -> ApiResult<Arc<eyeforge_pipeline::model::Model>> {
    s.model().cloned().ok_or_else(|| match s.model_error() {
        Some(e) => ApiError::conflict(format!("no model: {e}")),
        None => ApiError::conflict("no model yet: segment the image first"),
    })
}
