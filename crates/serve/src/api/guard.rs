//! Who may talk to the workbench (own origin, per-run token, loopback names) and what every
//! response carries (no framing, own-origin scripts); the static front end and the OpenAPI
//! document.

use super::*;

/// Every `/api` error reply is the documented JSON `{"error", "status"}`, also those that
/// axum and its extractors write themselves (an empty 405, a plain-text 400, 413 or 415).
pub(super) async fn json_errors(req: Request, next: axum::middleware::Next) -> Response {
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
pub(super) fn security_headers(h: &mut axum::http::HeaderMap) {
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
pub(super) fn param<'a>(value: &'a str, name: &str, sep: char) -> Option<&'a str> {
    value
        .split(sep)
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v)
}

/// Equal strings, in time independent of where they differ.
pub(super) fn same_secret(a: &str, b: &str) -> bool {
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
pub(super) fn guard(req: &Request, opts: &crate::ServeOptions) -> ApiResult<Option<Response>> {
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

pub(super) fn loopback_only(req: &Request) -> ApiResult<()> {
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

pub(super) async fn static_asset(uri: Uri) -> Response {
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

pub(super) async fn openapi() -> Response {
    match Assets::get("openapi.json") {
        Some(f) => (
            [(header::CONTENT_TYPE, "application/json")],
            f.data.into_owned(),
        )
            .into_response(),
        None => ApiError::internal("openapi.json is missing from the build").into_response(),
    }
}

#[cfg(test)]
mod tests {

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
}
