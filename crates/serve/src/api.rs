//! The HTTP and WebSocket API (documented in `assets/openapi.json`, served at
//! `/api/openapi.json`).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, JsonRejection, QueryRejection};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, FromRequest, Path, Query, Request, State};
use axum::http::{header, HeaderValue, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use axum::{Json, Router};
use eyeforge_pipeline::build::SurfaceFormat;
use eyeforge_pipeline::imageio::{Channel, ParseChannelError};
use eyeforge_pipeline::model::{Features, ModelSpec, SchematicEye};
use eyeforge_pipeline::phantom_gen::{PhantomParams, Style};
use eyeforge_pipeline::spec::{Params, SegmentSpec};
use rand::TryRngCore;
use serde::de::DeserializeOwned;
use serde::Deserialize;
use serde_json::{json, Value};

use crate::assets::Assets;
use crate::autosave::Autosaves;
use crate::error::{ApiError, ApiResult};
use crate::paths::Root;
use crate::session::{self, ImageData, LiveSlot, Origin, Session, StructureInput};
use crate::ServeOptions;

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

/// Stops what a dropped session runs: its segmentation and its live simulation (whose slot
/// a connected WebSocket may still hold).
fn end_session(s: &SessionRef) {
    let g = s.lock().unwrap_or_else(|e| e.into_inner());
    g.stop();
    *g.live.lock().unwrap_or_else(|e| e.into_inner()) = None;
}

type St = State<Arc<AppState>>;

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
async fn with<T: Send + 'static>(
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

async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> ApiResult<T> + Send + 'static,
) -> ApiResult<T> {
    tokio::task::spawn_blocking(f).await.map_err(|_| {
        ApiError::internal("internal error while handling the request (the server keeps running)")
    })?
}

/// The router of the whole application (API, WebSocket, embedded front end).
pub fn router(state: Arc<AppState>) -> Router {
    let upload_limit = state.opts.max_upload_bytes;
    let api = Router::new()
        .route(
            "/health",
            get(|| async { Json(json!({"ok": true, "version": env!("CARGO_PKG_VERSION")})) }),
        )
        .route("/openapi.json", get(openapi))
        .route("/files", get(files))
        .route(
            "/parameters",
            get(|| async { Json(session::parameter_docs()) }),
        )
        .route(
            "/schematic-eyes",
            get(|| async {
                Json(
                    SchematicEye::ALL
                        .iter()
                        .map(|e| e.name())
                        .collect::<Vec<_>>(),
                )
            }),
        )
        .route("/sessions", post(create_session).get(list_sessions))
        .route(
            "/sessions/upload",
            post(upload).layer(DefaultBodyLimit::max(upload_limit)),
        )
        .route("/sessions/{id}", get(session_state).delete(delete_session))
        .route("/sessions/{id}/image", get(image))
        .route("/sessions/{id}/channel/{name}", get(channel_image))
        .route("/sessions/{id}/spec", get(spec).put(put_spec))
        .route("/sessions/{id}/spec.toml", get(spec_toml))
        .route("/sessions/{id}/features.json", get(features_json))
        .route(
            "/sessions/{id}/structures/{name}",
            put(put_structure).delete(delete_structure),
        )
        .route(
            "/sessions/{id}/structures/{name}/contour",
            post(edit_contour),
        )
        .route("/sessions/{id}/defaults", put(put_defaults))
        .route("/sessions/{id}/model-spec", put(put_model_spec))
        .route("/sessions/{id}/auto-init", post(auto_init))
        .route("/sessions/{id}/segment", post(start_segment))
        .route("/sessions/{id}/segment/stop", post(stop_segment))
        .route("/sessions/{id}/segmentation", get(segmentation))
        .route("/sessions/{id}/ws", get(ws))
        .route("/sessions/{id}/overlay", get(overlay))
        .route("/sessions/{id}/axis", put(put_axis).delete(delete_axis))
        .route("/sessions/{id}/features", post(add_feature).get(overlay))
        .route(
            "/sessions/{id}/features/{structure}/{index}",
            put(move_feature).delete(delete_feature),
        )
        .route("/sessions/{id}/measurements", get(measurements))
        .route("/sessions/{id}/surfaces", get(surfaces))
        .route("/sessions/{id}/surfaces/{file}", get(surface_file))
        .route("/sessions/{id}/model.json", get(model_json))
        .route("/sessions/{id}/report.html", get(report))
        .route("/sessions/{id}/save", post(save))
        .route("/sessions/{id}/mesh", post(post_mesh).get(get_mesh))
        .route("/sessions/{id}/mesh/{file}", get(mesh_file))
        .route(
            "/sessions/{id}/sim",
            post(post_sim).get(get_sim).delete(delete_sim),
        )
        .route("/sessions/{id}/sim/command", post(sim_command))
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

/// Every `/api` error reply is the documented JSON `{"error", "status"}`, also those that
/// axum and its extractors write themselves (an empty 405, a plain-text 400, 413 or 415).
async fn json_errors(req: Request, next: axum::middleware::Next) -> Response {
    let (method, path) = (req.method().clone(), req.uri().path().to_string());
    let resp = next.run(req).await;
    let status = resp.status();
    let is_json = resp
        .headers()
        .get(axum::http::header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/json"));
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return resp;
    }
    let allow = resp.headers().get(axum::http::header::ALLOW).cloned();
    let text = axum::body::to_bytes(resp.into_body(), 64 * 1024)
        .await
        .map(|b| String::from_utf8_lossy(&b).trim().to_string())
        .unwrap_or_default();
    let message = if status == StatusCode::METHOD_NOT_ALLOWED {
        format!("{method} is not a method of /api{path}; see /api/openapi.json for its methods")
    } else if !text.is_empty() {
        eyeforge_pipeline::core::text::one_line(&text)
    } else {
        status.canonical_reason().unwrap_or("error").to_lowercase()
    };
    let mut out = ApiError::new(status, message).into_response();
    if let Some(a) = allow {
        out.headers_mut().insert(axum::http::header::ALLOW, a);
    }
    out
}

/// Whether `host` (a `Host` header value or the host of an `Origin`) names this machine:
/// `localhost`, `127.x.x.x` or `[::1]`, with any port.
pub fn is_loopback_host(host: &str) -> bool {
    let h = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, p)| {
            if p.chars().all(|c| c.is_ascii_digit()) {
                h
            } else {
                host
            }
        })
    };
    h.eq_ignore_ascii_case("localhost")
        || h.parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// The name of the cookie that carries the per-run token.
pub const TOKEN_COOKIE: &str = "eyeforge_token";

/// The header an API client may send the per-run token in instead of the cookie.
pub const TOKEN_HEADER: &str = "x-eyeforge-token";

/// Headers on every response: no framing by any page (clickjacking), scripts, styles and
/// connections from the workbench's own origin only, no MIME sniffing, no referrer.
fn security_headers(h: &mut axum::http::HeaderMap) {
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; \
             img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; \
             base-uri 'none'; form-action 'self'; frame-ancestors 'none'",
        ),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
}

/// `value`'s parameter `name` in a query string or a `Cookie` header (`;`- or `&`-separated).
fn param<'a>(value: &'a str, name: &str, sep: char) -> Option<&'a str> {
    value
        .split(sep)
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v)
}

/// Equal strings, in time independent of where they differ.
fn same_secret(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// Who may talk to the workbench. Every request: a loopback `Host` (unless `--allow-remote`),
/// and an `Origin`, when the browser sends one, that is exactly this server's
/// (`http://` + its `Host`): a page of another site or of another port on localhost is refused.
/// With a per-run token, every API call and WebSocket carries it (cookie, header or `token`
/// query parameter); the front end's URL `/?token=T` sets the cookie and redirects to `/`.
/// A state-changing API request has a JSON body (`Content-Type: application/json`), or an
/// image one for the upload: the types a cross-site form or a no-cors request cannot send.
///
/// `Ok(Some(response))` answers the request at once (the redirect).
fn guard(req: &Request, opts: &crate::ServeOptions) -> ApiResult<Option<Response>> {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or("");
    if !opts.allow_any_host {
        loopback_only(req)?;
    }
    if let Some(o) = req.headers().get(header::ORIGIN) {
        let o = o.to_str().unwrap_or("");
        if !o.eq_ignore_ascii_case(&format!("http://{host}")) {
            return Err(ApiError::forbidden(format!(
                "requests from origin {o:?} are refused: only the workbench's own page (http://{host}) may call it"
            )));
        }
    }
    let path = req.uri().path();
    let query = req.uri().query().unwrap_or("");
    if let Some(token) = &opts.token {
        let cookie = req
            .headers()
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .find_map(|v| param(v, TOKEN_COOKIE, ';'));
        let given = req
            .headers()
            .get(TOKEN_HEADER)
            .and_then(|v| v.to_str().ok())
            .or_else(|| param(query, "token", '&'));
        if path == "/" || path == "/index.html" {
            if let Some(t) = given {
                if !same_secret(t, token) {
                    return Err(ApiError::forbidden(
                        "wrong token: open the URL that `eyeforge serve` printed",
                    ));
                }
                let mut r = StatusCode::SEE_OTHER.into_response();
                let h = r.headers_mut();
                h.insert(header::LOCATION, HeaderValue::from_static("/"));
                if let Ok(v) = HeaderValue::from_str(&format!(
                    "{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"
                )) {
                    h.insert(header::SET_COOKIE, v);
                }
                return Ok(Some(r));
            }
        }
        if path.starts_with("/api") && path != "/api/health" {
            let ok = given.or(cookie).is_some_and(|t| same_secret(t, token));
            if !ok {
                return Err(ApiError::new(
                    StatusCode::UNAUTHORIZED,
                    "no valid token: open the URL that `eyeforge serve` printed (it carries ?token=...)",
                ));
            }
        }
    }
    let changes = matches!(
        *req.method(),
        axum::http::Method::POST | axum::http::Method::PUT | axum::http::Method::PATCH
    );
    if changes && path.starts_with("/api") {
        let ctype = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_ascii_lowercase();
        let ok = if path == "/api/sessions/upload" {
            ctype.starts_with("image/") || ctype == "application/octet-stream"
        } else {
            ctype == "application/json"
        };
        if !ok {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                if path == "/api/sessions/upload" {
                    "an upload needs Content-Type image/* or application/octet-stream"
                } else {
                    "a request that changes state needs Content-Type: application/json (an empty body is allowed)"
                },
            ));
        }
    }
    Ok(None)
}

fn loopback_only(req: &Request) -> ApiResult<()> {
    if let Some(h) = req.headers().get(header::HOST) {
        let h = h.to_str().unwrap_or("");
        if !is_loopback_host(h) {
            return Err(ApiError::forbidden(format!(
                "Host {h:?} is not a loopback name; the workbench answers only on localhost (start it with --allow-remote otherwise)"
            )));
        }
    }
    if let Some(o) = req.headers().get(header::ORIGIN) {
        let o = o.to_str().unwrap_or("");
        let host = o
            .split_once("://")
            .map_or("", |x| x.1)
            .split('/')
            .next()
            .unwrap_or("");
        if !is_loopback_host(host) {
            return Err(ApiError::forbidden(format!(
                "requests from origin {o:?} are refused"
            )));
        }
    }
    Ok(())
}

async fn static_asset(uri: Uri) -> Response {
    let path = uri.path().trim_start_matches('/');
    let path = if path.is_empty() { "index.html" } else { path };
    match Assets::get(path) {
        Some(f) => {
            let mime = f.metadata.mimetype().to_string();
            let mut r = Response::new(axum::body::Body::from(f.data.into_owned()));
            if let Ok(v) = HeaderValue::from_str(&mime) {
                r.headers_mut().insert(header::CONTENT_TYPE, v);
            }
            r.headers_mut()
                .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
            r
        }
        None => ApiError::not_found(format!("{path}: not found")).into_response(),
    }
}

async fn openapi() -> Response {
    match Assets::get("openapi.json") {
        Some(f) => (
            [(header::CONTENT_TYPE, "application/json")],
            f.data.into_owned(),
        )
            .into_response(),
        None => ApiError::internal("openapi.json is missing from the build").into_response(),
    }
}

async fn files(State(st): St) -> ApiResult<Json<Value>> {
    let st2 = st.clone();
    let list = blocking(move || Ok(st2.root.list(4, 500))).await?;
    let items: Vec<Value> = list
        .into_iter()
        .map(|(p, k)| json!({"path": p, "kind": k}))
        .collect();
    Ok(Json(json!({ "files": items })))
}

/// Body of `POST /api/sessions`.
#[derive(Debug, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
enum NewSession {
    File {
        path: String,
    },
    Spec {
        path: String,
    },
    Phantom {
        #[serde(default = "one")]
        seed: u64,
        #[serde(default)]
        style: Style,
        #[serde(default = "twenty")]
        px_per_mm: f64,
    },
    Schematic {
        eye: String,
        #[serde(default)]
        axial_length: Option<f64>,
    },
    /// An autosaved session, reopened under its own id (its address stays valid).
    Autosave {
        id: String,
    },
}

fn one() -> u64 {
    1
}
fn twenty() -> f64 {
    20.0
}

async fn create_session(State(st): St, ApiJson(req): ApiJson<NewSession>) -> ApiResult<Response> {
    if let NewSession::Autosave { id } = req {
        return reopen_autosave(st, id).await;
    }
    let st2 = st.clone();
    let s = blocking(move || {
        let maxp = st2.opts.max_pixels;
        match req {
            NewSession::File { path } => {
                session::image_session(&st2.root, &path, st2.opts.max_upload_bytes as u64, maxp)
            }
            NewSession::Spec { path } => session::spec_session(&st2.root, &path, maxp),
            NewSession::Phantom {
                seed,
                style,
                px_per_mm,
            } => {
                let params = PhantomParams {
                    seed,
                    style,
                    px_per_mm,
                    ..PhantomParams::default()
                };
                session::phantom_session(&params, maxp)
            }
            NewSession::Schematic { eye, axial_length } => {
                let e: SchematicEye =
                    eye.parse()
                        .map_err(|e: eyeforge_pipeline::model::ModelError| {
                            ApiError::bad(e.to_string())
                        })?;
                session::schematic_session(e, axial_length)
            }
            NewSession::Autosave { .. } => unreachable!("handled above"),
        }
    })
    .await?;
    created(&st, s)
}

/// Reopens the autosave `id` under its own id; a session still in memory is answered as it is.
async fn reopen_autosave(st: Arc<AppState>, id: String) -> ApiResult<Response> {
    if st.live(&id) {
        let mut body = with(&st, &id, |s, _| Ok(summary(s))).await?;
        body["id"] = json!(id);
        return Ok((StatusCode::OK, Json(body)).into_response());
    }
    let store = st.autosaves.clone().ok_or_else(|| {
        ApiError::not_found("this server does not autosave sessions (started with --no-autosave)")
    })?;
    let maxp = st.opts.max_pixels;
    let id2 = id.clone();
    let s = blocking(move || store.reopen(&id2, maxp)).await?;
    let mut body = summary(&s);
    let id = st.insert_as(id, s)?;
    body["id"] = json!(id);
    Ok((StatusCode::CREATED, Json(body)).into_response())
}

/// `GET /api/sessions`: the autosaved sessions, newest first, and whether each is in memory.
async fn list_sessions(State(st): St) -> ApiResult<Json<Value>> {
    let st2 = st.clone();
    let list =
        blocking(move || Ok(st2.autosaves.as_ref().map(|a| a.list()).unwrap_or_default())).await?;
    let rows: Vec<Value> = list
        .into_iter()
        .map(|m| {
            json!({
                "id": m.id, "origin": m.origin, "image": m.image, "updated": m.updated,
                "segmented": m.segmented, "model": m.model, "live": st.live(&m.id),
            })
        })
        .collect();
    Ok(Json(
        json!({ "autosave": crate::autosave::DIR, "sessions": rows }),
    ))
}

fn created(st: &AppState, s: Session) -> ApiResult<Response> {
    let summary = summary(&s);
    let id = st.insert(s)?;
    let mut body = summary;
    body["id"] = json!(id);
    Ok((StatusCode::CREATED, Json(body)).into_response())
}

#[derive(Deserialize)]
struct UploadQuery {
    name: Option<String>,
}

async fn upload(
    State(st): St,
    q: Result<Query<UploadQuery>, QueryRejection>,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let q = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let body = body.map_err(|e| {
        let status = e.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                status,
                format!(
                    "upload is larger than the limit of {} bytes",
                    st.opts.max_upload_bytes
                ),
            )
        } else {
            ApiError::new(status, e.body_text())
        }
    })?;
    let name = q.0.name.unwrap_or_else(|| "upload.png".into());
    let name = sanitize_name(&name)?;
    let st2 = st.clone();
    let s = blocking(move || {
        if body.is_empty() {
            return Err(ApiError::bad(
                "the upload is empty; send the image file as the request body",
            ));
        }
        let img = ImageData::decode(&name, body.to_vec(), st2.opts.max_pixels)?;
        Ok(Session::new(Origin::Upload { name }, Some(img)))
    })
    .await?;
    created(&st, s)
}

/// A plain file name for an upload (no directories), with a known image extension.
fn sanitize_name(name: &str) -> ApiResult<String> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
        && !name.starts_with('.');
    let ext = name.rsplit('.').next().unwrap_or("").to_ascii_lowercase();
    if !ok || !["png", "jpg", "jpeg", "tif", "tiff", "bmp", "webp"].contains(&ext.as_str()) {
        return Err(ApiError::bad(format!(
            "upload name {name:?}: use a plain file name (letters, digits, '.', '_', '-') ending in .png, .jpg, .tif, .bmp or .webp"
        )));
    }
    Ok(name.to_string())
}

fn summary(s: &Session) -> Value {
    let structures: Vec<Value> = s
        .segment
        .as_ref()
        .map(|sp| sp.structures.iter().map(|st| json!({"name": st.name, "evolve": st.evolve, "init": st.init.as_slice(), "params": st.params})).collect())
        .unwrap_or_default();
    json!({
        "origin": s.origin,
        "image": s.image.as_ref().map(|i| json!({"name": i.name, "width": i.image.width, "height": i.image.height})),
        "px_per_mm": s.segment.as_ref().and_then(|x| x.px_per_mm),
        "structures": structures,
        "running": s.running(),
        "segmented": s.segmentation.is_some(),
        "model": s.model.is_some(),
        "model_error": s.model_error,
        "features": s.features.0.values().map(Vec::len).sum::<usize>(),
    })
}

async fn session_state(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| Ok(Json(summary(s)))).await
}

async fn delete_session(State(st): St, Path(id): Path<String>) -> ApiResult<StatusCode> {
    st.remove(&id)?;
    Ok(StatusCode::NO_CONTENT)
}

async fn image(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let png = with(&st, &id, |s, _| {
        s.image
            .as_ref()
            .map(|i| i.png.clone())
            .ok_or_else(|| ApiError::conflict("this session has no image"))
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "image/png")], png.to_vec()).into_response())
}

/// `GET …/channel/NAME`: the image as the segmentation sees it in one channel (`gray`, `r`,
/// `lab_b` …), a grey PNG of the same size, for the page's channel preview.
async fn channel_image(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
) -> ApiResult<Response> {
    let ch: Channel = name
        .parse()
        .map_err(|e: ParseChannelError| ApiError::not_found(e.to_string()))?;
    let image = with(&st, &id, |s, _| {
        s.image
            .as_ref()
            .map(|i| i.image.clone())
            .ok_or_else(|| ApiError::conflict("this session has no image"))
    })
    .await?;
    let png = tokio::task::spawn_blocking(move || {
        let g = image.channel(ch);
        let v: Vec<u8> = g
            .as_slice()
            .iter()
            .map(|&x| x.clamp(0.0, 255.0).round() as u8)
            .collect();
        let mut out = Vec::new();
        eyeforge_pipeline::imageio::write_png_gray8(&mut out, image.width, image.height, &v)
            .map(|()| out)
            .map_err(|e| ApiError::internal(e.to_string()))
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))??;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}

async fn spec(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| {
        Ok(Json(json!({
            "toml": s.spec_toml().ok(),
            "segment": s.segment,
            "model_spec": s.model_spec,
            "surfaces": s.surfaces,
            "features": s.features,
            "segmentation_revision": s.revision(),
        })))
    })
    .await
}

/// The body of `PUT …/spec`: the editable parts of what `GET …/spec` answers.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecInput {
    segment: Option<SegmentSpec>,
    model_spec: ModelSpec,
    #[serde(default)]
    features: Features,
    /// The segmentation to make current again (a revision `GET …/spec` named); absent or
    /// null: the current one stays.
    #[serde(default)]
    segmentation_revision: Option<u64>,
}

/// `PUT …/spec`: replaces structures, defaults, model spec and feature points at once (the
/// workbench's undo and redo) and answers as an edit does, with the session's summary.
async fn put_spec(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(i): ApiJson<SpecInput>,
) -> ApiResult<Json<Value>> {
    for name in i
        .segment
        .iter()
        .flat_map(|s| s.structures.iter().map(|x| &x.name))
    {
        check_structure_name(name)?;
    }
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        let before = s.revision();
        s.set_spec(i.segment, i.model_spec, i.features, i.segmentation_revision)?;
        let mut body = edit_reply(s, None, t0);
        body["summary"] = summary(s);
        if s.revision() != before {
            if let Some(seg) = &s.segmentation {
                body["segmentation"] = session::segmentation_json(seg);
            }
        }
        Ok(Json(body))
    })
    .await
}

fn attachment(bytes: Vec<u8>, mime: &'static str, name: &str) -> Response {
    let disp = format!("attachment; filename=\"{name}\"");
    let mut r = ([(header::CONTENT_TYPE, mime)], bytes).into_response();
    if let Ok(v) = HeaderValue::from_str(&disp) {
        r.headers_mut().insert(header::CONTENT_DISPOSITION, v);
    }
    r
}

async fn spec_toml(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let t = with(&st, &id, |s, _| s.spec_toml()).await?;
    Ok(attachment(
        t.into_bytes(),
        "application/toml",
        session::SPEC_NAME,
    ))
}

async fn features_json(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let t = with(&st, &id, |s, _| Ok(s.features_json())).await?;
    Ok(attachment(
        t.into_bytes(),
        "application/json",
        session::FEATURES_NAME,
    ))
}

fn check_structure_name(name: &str) -> ApiResult<()> {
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

async fn put_structure(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
    ApiJson(input): ApiJson<StructureInput>,
) -> ApiResult<Json<Value>> {
    check_structure_name(&name)?;
    with(&st, &id, move |s, _| {
        s.set_structure(&name, input)?;
        Ok(Json(summary(s)))
    })
    .await
}

async fn delete_structure(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        s.remove_structure(&name)?;
        Ok(Json(summary(s)))
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DefaultsInput {
    #[serde(default)]
    px_per_mm: Option<f64>,
    #[serde(default)]
    params: Params,
}

async fn put_defaults(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(d): ApiJson<DefaultsInput>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        s.set_defaults(d.params, d.px_per_mm)?;
        Ok(Json(summary(s)))
    })
    .await
}

async fn put_model_spec(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(m): ApiJson<ModelSpec>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        s.set_model_spec(m)?;
        Ok(Json(json!({"overlay": s.overlay()})))
    })
    .await
}

/// `POST …/auto-init`: the structures proposed from the image alone (the session's summary and
/// what was found).
async fn auto_init(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| {
        let notes = s.auto_structures()?;
        let mut body = summary(s);
        body["notes"] = json!(notes);
        Ok(Json(body))
    })
    .await
}

/// The optional body of `POST …/segment`.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SegmentInput {
    /// Segment only these structures again, keeping the others' contours.
    #[serde(default)]
    structures: Option<Vec<String>>,
}

async fn start_segment(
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
        Ok((StatusCode::ACCEPTED, Json(json!({"started": true}))).into_response())
    })
    .await
}

/// The body of `POST …/structures/NAME/contour`: one hand correction.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
enum ContourEditInput {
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

async fn edit_contour(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
    ApiJson(input): ApiJson<ContourEditInput>,
) -> ApiResult<Json<Value>> {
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
        let mut body = edit_reply(s, None, t0);
        let seg = s.segmentation.clone().expect("edited above");
        let st = seg.structure(&name).expect("edited above");
        body["structure"] = json!({
            "name": name, "contours": session::contour_arrays(&st.contours, 1.0),
            "enclosed_area_px": st.enclosed_area_px, "hand_edits": st.hand_edits,
        });
        body["segmentation_revision"] = json!(s.revision());
        Ok(Json(body))
    })
    .await
}

async fn stop_segment(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    // Not through `with`: the lock is held only briefly by the running job.
    let sref = st.get(&id)?;
    let was = sref.lock().unwrap_or_else(|e| e.into_inner()).stop();
    Ok(Json(json!({"stopping": was})))
}

async fn segmentation(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| {
        let seg = s
            .segmentation
            .as_ref()
            .ok_or_else(|| ApiError::conflict("not segmented yet; POST …/segment"))?;
        Ok(Json(session::segmentation_json(seg)))
    })
    .await
}

async fn ws(State(st): St, Path(id): Path<String>, up: WebSocketUpgrade) -> ApiResult<Response> {
    let sref = st.get(&id)?;
    let (rx, running, live) = {
        let s = sref.lock().unwrap_or_else(|e| e.into_inner());
        (s.events.subscribe(), s.running(), s.live.clone())
    };
    Ok(up.on_upgrade(move |socket| ws_loop(socket, rx, sref, live, running)))
}

/// Applies a live-simulation message (`drag`, `release`, `reset`) to the session's simulation.
fn sim_message(live: &LiveSlot, v: &Value) -> ApiResult<()> {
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

async fn ws_loop(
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

async fn overlay(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| Ok(Json(json!({"overlay": s.overlay()})))).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisInput {
    apex: [f64; 2],
    pole: [f64; 2],
}

async fn put_axis(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(a): ApiJson<AxisInput>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.set_axis(Some([a.apex, a.pole]))?;
        Ok(Json(edit_reply(s, None, t0)))
    })
    .await
}

async fn delete_axis(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.set_axis(None)?;
        Ok(Json(edit_reply(s, None, t0)))
    })
    .await
}

fn edit_reply(s: &Session, point: Option<(String, usize)>, t0: Instant) -> Value {
    let ov = s.overlay();
    let point = point.and_then(|(n, i)| {
        ov.manual
            .iter()
            .find(|p| p.structure == n && p.index == i)
            .cloned()
    });
    json!({
        "point": point,
        "overlay": ov,
        "measurements": s.model.as_ref().map(|m| session::measurements_json(m)),
        "server_ms": t0.elapsed().as_secs_f64() * 1e3,
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PointInput {
    structure: String,
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MoveInput {
    x: f64,
    y: f64,
}

async fn add_feature(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(p): ApiJson<PointInput>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        need_segmentation(s)?;
        let i = s.add_feature(&p.structure, [p.x, p.y])?;
        Ok(Json(edit_reply(s, Some((p.structure, i)), t0)))
    })
    .await
}

fn need_segmentation(s: &Session) -> ApiResult<()> {
    if s.segmentation.is_none() {
        return Err(ApiError::conflict(
            "segment first: feature points snap to the contours",
        ));
    }
    Ok(())
}

async fn move_feature(
    State(st): St,
    Path((id, structure, index)): Path<(String, String, usize)>,
    ApiJson(p): ApiJson<MoveInput>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.move_feature(&structure, index, [p.x, p.y])?;
        Ok(Json(edit_reply(s, Some((structure, index)), t0)))
    })
    .await
}

async fn delete_feature(
    State(st): St,
    Path((id, structure, index)): Path<(String, String, usize)>,
) -> ApiResult<Json<Value>> {
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        s.delete_feature(&structure, index)?;
        Ok(Json(edit_reply(s, None, t0)))
    })
    .await
}

fn need_model(s: &Session) -> ApiResult<Arc<eyeforge_pipeline::model::Model>> {
    s.model.clone().ok_or_else(|| match &s.model_error {
        Some(e) => ApiError::conflict(format!("no model: {e}")),
        None => ApiError::conflict("no model yet: segment the image first"),
    })
}

async fn measurements(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    with(&st, &id, |s, _| {
        Ok(Json(session::measurements_json(&*need_model(s)?)))
    })
    .await
}

#[derive(Deserialize)]
struct SurfaceQuery {
    format: Option<String>,
    max_edge_mm: Option<f64>,
    /// Comma-separated hashes (16 hex digits) of surfaces the client holds (format=bin).
    have: Option<String>,
}

/// Whether the request's `Accept-Encoding` takes gzip.
fn takes_gzip(headers: &axum::http::HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|e| e.split(';').next().is_some_and(|n| n.trim() == "gzip"))
}

/// A binary surfaces reply of `body`, which is gzip-compressed when `gzip`.
fn surfaces_response(body: Vec<u8>, gzip: bool) -> Response {
    let mut r = if gzip {
        (
            [
                (header::CONTENT_TYPE, "application/octet-stream"),
                (header::CONTENT_ENCODING, "gzip"),
            ],
            body,
        )
            .into_response()
    } else {
        ([(header::CONTENT_TYPE, "application/octet-stream")], body).into_response()
    };
    r.headers_mut()
        .insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    r
}

async fn surfaces(
    State(st): St,
    Path(id): Path<String>,
    headers: axum::http::HeaderMap,
    q: Result<Query<SurfaceQuery>, QueryRejection>,
) -> ApiResult<Response> {
    let gzip = takes_gzip(&headers);
    let Query(q) = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let edge = q.max_edge_mm.unwrap_or(0.5);
    let format = q.format.unwrap_or_else(|| "bin".into());
    if format != "bin" && format != "json" {
        return Err(ApiError::bad(format!("format {format:?}: use bin or json")));
    }
    if !(edge.is_finite() && (0.05..=10.0).contains(&edge)) {
        return Err(ApiError::bad(format!(
            "max_edge_mm {edge}: use a value in [0.05, 10] mm"
        )));
    }
    let mut have = Vec::new();
    for h in q
        .have
        .iter()
        .flat_map(|h| h.split(','))
        .filter(|h| !h.is_empty())
    {
        match u64::from_str_radix(h, 16) {
            Ok(v) if h.len() == 16 && have.len() < 64 => have.push(v),
            _ => {
                return Err(ApiError::bad(format!(
                    "have {h:?}: give at most 64 comma-separated 16-digit hex hashes"
                )))
            }
        }
    }
    // At the view's resolution: the surfaces computed since the model was built.
    let use_view = format == "bin" && edge == crate::view::VIEW_EDGE_MM;
    let (model, view) = with(&st, &id, move |s, _| {
        let m = need_model(s)?;
        Ok((m, use_view.then(|| s.view_surfaces()).flatten()))
    })
    .await?;
    if let Some(cell) = view {
        return blocking(move || {
            let e = cell.wait().as_ref().map_err(Clone::clone)?;
            Ok(if gzip {
                surfaces_response(e.reply_gzip(&have), true)
            } else {
                surfaces_response(e.reply(&have), false)
            })
        })
        .await;
    }
    blocking(move || {
        let meshes = crate::view::checked_surfaces(&model, edge)?;
        if format == "json" {
            let v: Vec<Value> = meshes
                .iter()
                .map(|(n, m)| json!({
                    "tissue": n,
                    "vertices": m.vertices.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect::<Vec<_>>(),
                    "triangles": m.triangles,
                }))
                .collect();
            return Ok(Json(json!({"units": "mm", "surfaces": v})).into_response());
        }
        let e = crate::view::EncodedSurfaces::new(&meshes);
        Ok(if gzip {
            surfaces_response(e.reply_gzip(&have), true)
        } else {
            surfaces_response(e.reply(&have), false)
        })
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EdgeQuery {
    max_edge_mm: Option<f64>,
}

/// `GET …/surfaces/{tissue}.{stl|obj|ply}`: one tissue's surface of revolution, the file
/// `eyeforge build` writes into `surfaces/` for the saved spec (same resolution, the session's
/// `[surfaces] max_edge_mm`, unless `?max_edge_mm=` is given; same writer).
async fn surface_file(
    State(st): St,
    Path((id, file)): Path<(String, String)>,
    q: Result<Query<EdgeQuery>, QueryRejection>,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let (tissue, format) = match file.rsplit_once('.') {
        Some((t, "stl")) => (t.to_string(), SurfaceFormat::Stl),
        Some((t, "obj")) => (t.to_string(), SurfaceFormat::Obj),
        Some((t, "ply")) => (t.to_string(), SurfaceFormat::Ply),
        _ => {
            return Err(ApiError::bad(format!(
                "{file:?}: ask for TISSUE.stl, TISSUE.obj or TISSUE.ply"
            )))
        }
    };
    let (model, default_edge) = with(&st, &id, |s, _| {
        Ok((need_model(s)?, s.surfaces.max_edge_mm))
    })
    .await?;
    let edge = q.max_edge_mm.unwrap_or(default_edge);
    if !(edge.is_finite() && (0.05..=10.0).contains(&edge)) {
        return Err(ApiError::bad(format!(
            "max_edge_mm {edge}: use a value in [0.05, 10] mm"
        )));
    }
    if model.tissue(&tissue).is_none() {
        let names: Vec<&str> = model.tissues.iter().map(|t| t.name.as_str()).collect();
        return Err(ApiError::not_found(format!(
            "no tissue {tissue:?} in the model (it has {})",
            names.join(", ")
        )));
    }
    blocking(move || {
        let meshes = crate::view::checked_surfaces(&model, edge)?;
        let (_, mesh) = meshes
            .iter()
            .find(|(n, _)| *n == tissue)
            .ok_or_else(|| ApiError::internal(format!("no surface for {tissue}")))?;
        let mut buf = Vec::new();
        let written = match format {
            SurfaceFormat::Stl => mesh.write_stl_binary(&mut buf),
            SurfaceFormat::Obj => mesh.write_obj(&mut buf),
            SurfaceFormat::Ply => mesh.write_ply_binary(&mut buf),
        };
        written.map_err(|e| ApiError::internal(e.to_string()))?;
        let mime = match format {
            SurfaceFormat::Obj => "text/plain; charset=utf-8",
            _ => "application/octet-stream",
        };
        Ok(attachment(buf, mime, &file))
    })
    .await
}

pub use crate::view::{surfaces_binary, SAME_SURFACE};

async fn model_json(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let m = with(&st, &id, |s, _| need_model(s)).await?;
    // As OutputDir::write_json writes model.json.
    let text = serde_json::to_string_pretty(&*m).map_err(|e| ApiError::internal(e.to_string()))?;
    Ok(attachment(
        text.into_bytes(),
        "application/json",
        "model.json",
    ))
}

async fn report(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let html = with(&st, &id, |s, _| crate::report::report_html(s)).await?;
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SaveInput {
    dir: String,
    /// Replace an existing directory (the UI asks first); never one holding the session's
    /// own image or spec.
    #[serde(default)]
    overwrite: bool,
}

/// Saves the session's spec, features and image into a directory of the working directory:
/// a new one, or, with `overwrite`, an existing one (409 naming what it holds otherwise).
/// The files are written into a staging directory and renamed into place.
async fn save(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(inp): ApiJson<SaveInput>,
) -> ApiResult<Json<Value>> {
    let st2 = st.clone();
    with(&st, &id, move |s, _| {
        let files = session::saved_files(s)?;
        let target = st2.root.dir_for_write(&inp.dir)?;
        if target.exists() && !target.is_dir() {
            return Err(ApiError::conflict(format!(
                "{}: exists and is not a directory; choose another name",
                inp.dir
            )));
        }
        let existing = existing_entries(&target);
        if !existing.is_empty() && !inp.overwrite {
            let shown: Vec<&str> = existing.iter().take(5).map(String::as_str).collect();
            let more = existing.len().saturating_sub(shown.len());
            return Err(ApiError::conflict(format!(
                "{}: exists and holds {}{}; save again with overwrite to replace it, or choose another name",
                inp.dir,
                shown.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() }
            )));
        }
        let mut rules = eyeforge_pipeline::output::OutputRules::new("serve save")
            .never_replace()
            .force(inp.overwrite)
            .confine_to(st2.root.dir());
        if let session::Origin::File { path } | session::Origin::Spec { path } = &s.origin {
            rules.add_input(st2.root.dir().join(path));
        }
        // The working directory's own path stays out of replies (it says nothing to the page).
        let rel = |e: eyeforge_pipeline::Error| {
            let mut a = ApiError::from(e);
            a.message = session::root_relative(&st2.root, &a.message);
            a
        };
        let out = eyeforge_pipeline::output::OutputDir::create(&target, &rules).map_err(rel)?;
        for (name, bytes) in &files {
            out.write(name, bytes).map_err(rel)?;
        }
        out.commit().map_err(rel)?;
        let base = inp.dir.trim_end_matches('/');
        let spec = format!("{base}/{}", session::SPEC_NAME);
        // With the saved contours, `eyeforge build` gives this session's model, hand
        // corrections and structures segmented again alone included; without, it segments anew.
        let reproduce = if files.iter().any(|f| f.0 == session::CONTOURS_NAME) {
            format!(
                "eyeforge build {spec} --contours {base}/{} --out build",
                session::CONTOURS_NAME
            )
        } else {
            format!("eyeforge build {spec} --out build")
        };
        Ok(Json(json!({
            "dir": inp.dir,
            "spec": spec,
            "files": files.iter().map(|f| f.0.clone()).collect::<Vec<_>>(),
            "replaced": existing,
            "reproduce": reproduce,
        })))
    })
    .await
}

/// The names in `dir` (none when it does not exist), sorted, eyeforge's manifest left out.
fn existing_entries(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n != eyeforge_pipeline::output::MANIFEST)
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// A JSON body that may be left empty (then `T::default()`).
async fn optional_json<T: DeserializeOwned + Default>(req: Request) -> ApiResult<T> {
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

async fn post_mesh(State(st): St, Path(id): Path<String>, req: Request) -> ApiResult<Json<Value>> {
    let input: crate::mesh::MeshInput = optional_json(req).await?;
    let spec = input.spec()?;
    let model = with(&st, &id, |s, _| need_model(s)).await?;
    let _permit = st
        .mesh_permit
        .acquire()
        .await
        .map_err(|_| ApiError::internal("the mesher is shut down"))?;
    let m = model.clone();
    let art = Arc::new(blocking(move || crate::mesh::run(m, spec)).await?);
    let id2 = id.clone();
    with(&st, &id, move |s, _| {
        if !s.model.as_ref().is_some_and(|cur| Arc::ptr_eq(cur, &model)) {
            return Err(ApiError::conflict(
                "the model changed while it was being meshed; mesh it again",
            ));
        }
        s.mesh = Some(art.clone());
        Ok(Json(art.json(&id2)))
    })
    .await
}

async fn get_mesh(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    let id2 = id.clone();
    with(&st, &id, move |s, _| {
        let m = s.mesh.as_ref().ok_or_else(|| {
            ApiError::conflict("no mesh of the current model yet; POST …/mesh first")
        })?;
        Ok(Json(m.json(&id2)))
    })
    .await
}

async fn mesh_file(State(st): St, Path((id, file)): Path<(String, String)>) -> ApiResult<Response> {
    let (name, bytes) = with(&st, &id, move |s, _| {
        s.mesh
            .as_ref()
            .ok_or_else(|| {
                ApiError::conflict("no mesh of the current model yet; POST …/mesh first")
            })?
            .file(&file)
    })
    .await?;
    Ok(attachment(bytes.to_vec(), crate::mesh::mime(&name), &name))
}

async fn post_sim(State(st): St, Path(id): Path<String>, req: Request) -> ApiResult<Json<Value>> {
    let input: crate::live::LiveInput = optional_json(req).await?;
    let (model, events, slot) = with(&st, &id, |s, _| {
        Ok((need_model(s)?, s.events.clone(), s.live.clone()))
    })
    .await?;
    let sim = blocking(move || crate::live::LiveSim::start(&model, &input, events)).await?;
    let sim = Arc::new(sim);
    let body = sim.json();
    // Replacing the old simulation drops it, which ends its thread.
    *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(sim);
    Ok(Json(body))
}

fn live_sim(s: &Session) -> ApiResult<Arc<crate::live::LiveSim>> {
    s.live
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .clone()
        .ok_or_else(|| ApiError::conflict("no live simulation; start one with POST …/sim"))
}

async fn get_sim(State(st): St, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    let sim = with(&st, &id, |s, _| live_sim(s)).await?;
    Ok(Json(sim.json()))
}

async fn delete_sim(State(st): St, Path(id): Path<String>) -> ApiResult<StatusCode> {
    with(&st, &id, |s, _| {
        live_sim(s)?;
        *s.live.lock().unwrap_or_else(|e| e.into_inner()) = None;
        Ok(StatusCode::NO_CONTENT)
    })
    .await
}

async fn sim_command(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(v): ApiJson<Value>,
) -> ApiResult<Json<Value>> {
    let slot = with(&st, &id, |s, _| Ok(s.live.clone())).await?;
    sim_message(&slot, &v)?;
    Ok(Json(json!({"accepted": true})))
}

#[cfg(test)]
mod tests {
    use super::sanitize_name;
    use proptest::prelude::*;

    #[test]
    fn loopback_hosts() {
        use super::is_loopback_host as l;
        for h in [
            "localhost",
            "localhost:8765",
            "127.0.0.1:1",
            "127.1.2.3",
            "[::1]:80",
            "[::1]",
            "LOCALHOST:9",
        ] {
            assert!(l(h), "{h}");
        }
        for h in [
            "evil.example",
            "evil.example:8765",
            "10.0.0.1:80",
            "localhost.evil.example",
            "[::2]:1",
            "",
            "127.0.0.1.nip.io",
        ] {
            assert!(!l(h), "{h}");
        }
    }

    #[test]
    fn upload_names() {
        assert_eq!(sanitize_name("slice_1.PNG").unwrap(), "slice_1.PNG");
        for bad in [
            "", "../a.png", "a/b.png", ".a.png", "a.gif", "a b.png", "a%2f.png",
        ] {
            assert!(sanitize_name(bad).is_err(), "{bad}");
        }
    }

    proptest! {
        /// An accepted upload name is a plain file name: it can never name a directory.
        #[test]
        fn accepted_names_are_plain(s in "[a-zA-Z0-9./%_ -]{0,20}") {
            if let Ok(n) = sanitize_name(&s) {
                prop_assert!(!n.contains('/') && !n.starts_with('.') && !n.contains('%'));
                prop_assert_eq!(std::path::Path::new(&n).components().count(), 1);
            }
        }
    }
}
