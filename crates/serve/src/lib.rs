//! `eyeforge serve`: the workbench, a local web application over [`eyeforge_pipeline`].
//!
//! One binary serves everything: a JSON HTTP API (documented in OpenAPI 3 at
//! `/api/openapi.json`), a WebSocket per session that streams a running segmentation
//! (contours and progress) and takes a stop, and the browser front end (plain HTML, JS and
//! CSS embedded at compile time with rust-embed, a small WebGL renderer of its own).
//!
//! The browser holds no model logic: snapping ([`eyeforge_pipeline::geometry::snap_to_polyline`], as
//! [`eyeforge_pipeline::model::build`] applies it), splines, measurements, surfaces and the report come
//! from the library through the API, so the CLI and the workbench cannot disagree; a session
//! saved as `spec.toml` + `features.json` is rebuilt by `eyeforge build` into the same
//! `model.json` ([`session`] explains how).
//!
//! Safety rails: binds to 127.0.0.1 unless told otherwise ([`check_bind`]); reads and writes
//! only inside the working directory ([`paths`]); limits upload size and image pixels
//! ([`ServeOptions`]); every error is a JSON `{"error": …}` with a status code, and a panic in
//! a handler becomes a 500 without stopping the server.

#![deny(missing_docs)]

pub mod api;
pub mod assets;
pub mod autosave;
pub mod error;
pub mod events;
pub mod live;
pub mod mesh;
pub mod params;
pub mod paths;
pub mod replies;
pub mod report;
pub mod session;
pub mod view;

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::sync::Arc;

pub use api::{router, AppState};
pub use error::{ApiError, ApiResult};

/// Limits of a server.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Largest upload (and largest image file opened from the directory), bytes.
    pub max_upload_bytes: usize,
    /// Largest image, pixels (width × height).
    pub max_pixels: u64,
    /// Sessions kept at once: beyond this the least recently used one that no page holds open
    /// (no WebSocket connected) and that is not segmenting is dropped.
    pub max_sessions: usize,
    /// Accept requests whose `Host` or `Origin` is not a loopback name (`--allow-remote`).
    /// Off by default, which stops DNS-rebinding and cross-site pages (including WebSocket
    /// connections, which browsers do not guard with CORS) from reaching the API.
    pub allow_any_host: bool,
    /// The per-run token every API call and WebSocket must carry (`None`: none needed, for
    /// embedding the router in tests). `eyeforge serve` makes one ([`new_token`]) and prints
    /// it in its URL.
    pub token: Option<String>,
    /// Autosave every session under `.eyeforge/sessions/` of the working directory
    /// ([`autosave`]), so that it can be reopened after a reload, an eviction or a restart.
    pub autosave: bool,
}

/// A fresh random per-run token (128 bits, hex).
///
/// # Errors
/// The system has no randomness to give.
pub fn new_token() -> Result<String, String> {
    use rand::TryRngCore;
    let mut bytes = [0u8; 16];
    rand::rngs::OsRng
        .try_fill_bytes(&mut bytes)
        .map_err(|e| format!("no randomness for the token: {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            max_upload_bytes: 256 * 1024 * 1024,
            max_pixels: 100_000_000,
            max_sessions: 32,
            allow_any_host: false,
            token: None,
            autosave: true,
        }
    }
}

/// The application over the working directory `dir`.
///
/// # Errors
/// `dir` does not exist or is not a directory.
pub fn app(dir: &Path, opts: ServeOptions) -> std::io::Result<axum::Router> {
    let root = paths::Root::new(dir)?;
    Ok(router(Arc::new(AppState::new(root, opts))))
}

/// Checks a bind address: loopback always; anything else only with `allow_remote`, and then
/// the warning to print is returned.
///
/// # Errors
/// A non-loopback address without `allow_remote`.
pub fn check_bind(addr: IpAddr, allow_remote: bool) -> Result<Option<String>, String> {
    if addr.is_loopback() {
        return Ok(None);
    }
    if !allow_remote {
        return Err(format!(
            "--bind {addr}: not a loopback address; the workbench has no authentication, so binding to {addr} exposes the working directory to the network. Add --allow-remote to do it anyway"
        ));
    }
    Ok(Some(format!(
        "warning: serving on {addr}, reachable from other machines; anyone who can connect can read images and write sessions in the working directory"
    )))
}

/// What one client may hold of the server: a connection that sends nothing useful is closed,
/// so that a page (or any local process) cannot exhaust it with idle or trickling sockets.
#[derive(Clone, Copy, Debug)]
pub struct ConnectionLimits {
    /// A request's headers must arrive within this; it is also the idle timeout of a kept-alive
    /// connection (hyper starts it whenever it waits for the next request's head).
    pub header_timeout: std::time::Duration,
    /// Longest wait for the next piece of a request body.
    pub body_timeout: std::time::Duration,
    /// Connections open at once; beyond it new ones are closed at once (a WebSocket counts
    /// while it is open).
    pub max_connections: usize,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            header_timeout: std::time::Duration::from_secs(10),
            body_timeout: std::time::Duration::from_secs(30),
            max_connections: 128,
        }
    }
}

/// Serves `app` on `listener` until Ctrl-C, with the default [`ConnectionLimits`].
///
/// # Errors
/// The server fails.
pub async fn serve(listener: tokio::net::TcpListener, app: axum::Router) -> std::io::Result<()> {
    serve_with(listener, app, ConnectionLimits::default()).await
}

/// Serves `app` on `listener` until Ctrl-C: HTTP/1.1 with upgrades (the session WebSockets),
/// within `limits`.
///
/// # Errors
/// Accepting a connection fails for a reason other than running out of file descriptors.
pub async fn serve_with(
    listener: tokio::net::TcpListener,
    app: axum::Router,
    limits: ConnectionLimits,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioIo, TokioTimer};
    let slots = std::sync::Arc::new(tokio::sync::Semaphore::new(limits.max_connections.max(1)));
    let service = tower::ServiceBuilder::new()
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            limits.body_timeout,
        ))
        .service(app);
    let shutdown = tokio::signal::ctrl_c();
    tokio::pin!(shutdown);
    loop {
        let (stream, _) = tokio::select! {
            _ = &mut shutdown => return Ok(()),
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                // Out of descriptors or a connection reset before it was accepted: go on.
                Err(e) if matches!(e.raw_os_error(), Some(23 | 24)) || e.kind() == std::io::ErrorKind::ConnectionAborted => {
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                    continue;
                }
                Err(e) => return Err(e),
            },
        };
        let Ok(slot) = slots.clone().try_acquire_owned() else {
            drop(stream); // over the cap: closed before anything is read
            continue;
        };
        let svc = hyper_util::service::TowerToHyperService::new(service.clone());
        let header_timeout = limits.header_timeout;
        tokio::spawn(async move {
            let conn = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout)
                .serve_connection(TokioIo::new(stream), svc)
                .with_upgrades();
            let _ = conn.await;
            drop(slot);
        });
    }
}

/// Binds `addr` and serves the working directory `dir` until Ctrl-C (what `eyeforge serve`
/// runs). `on_ready` gets the bound address (e.g. to print the URL).
///
/// # Errors
/// The directory is missing, the address cannot be bound, or the server fails; one line.
pub fn run(
    dir: &Path,
    addr: SocketAddr,
    opts: ServeOptions,
    on_ready: impl FnOnce(SocketAddr),
) -> Result<(), String> {
    let app = app(dir, opts).map_err(|e| format!("{}: {e}", dir.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start the runtime: {e}"))?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let local = listener.local_addr().map_err(|e| e.to_string())?;
        on_ready(local);
        serve(listener, app)
            .await
            .map_err(|e| format!("server: {e}"))
    })
}
