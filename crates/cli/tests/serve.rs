//! `eyeforge serve`: bind rules, bad arguments, and a live server answering.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::process::{Command, Stdio};

use common::{eyeforge, stderr};

#[test]
fn serve_refuses_remote_binds_and_bad_dirs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let o = eyeforge(
        &["serve", "--bind", "0.0.0.0", "--port", "0", d],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--allow-remote") && e.lines().count() == 1,
        "{e}"
    );
    let o = eyeforge(&["serve", "--port", "0", "no-such-dir"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no-such-dir"), "{}", stderr(&o));
    let o = eyeforge(&["serve", "--help"], dir.path());
    assert!(o.status.success());
}

// The caller kills and waits for the returned child.
#[allow(clippy::zombie_processes)]
fn start(args: &[&str]) -> (std::process::Child, String, Vec<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_eyeforge"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = Vec::new();
    let mut r = BufReader::new(child.stderr.take().unwrap());
    loop {
        let mut l = String::new();
        if r.read_line(&mut l).unwrap_or(0) == 0 {
            let _ = child.kill();
            let _ = child.wait();
            panic!("server ended: {lines:?}");
        }
        if let Some(rest) = l.trim().strip_prefix("listening on http://") {
            let addr = rest.split('/').next().unwrap().to_string();
            lines.push(l);
            return (child, addr, lines);
        }
        lines.push(l);
    }
}

fn get(addr: &str, path: &str) -> String {
    request(
        addr,
        &format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n"),
        "",
    )
}

/// Sends `head` (request line and headers, each ending in CRLF) and `body`; the reply.
fn request(addr: &str, head: &str, body: &str) -> String {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(std::time::Duration::from_secs(20)))
        .unwrap();
    write!(
        s,
        "{head}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out
}

/// The token of the URL the server printed.
fn token(lines: &[String]) -> String {
    let l = lines.iter().find(|l| l.contains("?token=")).unwrap();
    l.trim().rsplit("?token=").next().unwrap().to_string()
}

#[test]
fn serve_answers_on_loopback_and_warns_for_remote() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let (mut child, addr, lines) = start(&["serve", "--port", "0", d]);
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
    let t = token(&lines);
    assert_eq!(t.len(), 32, "{lines:?}");
    let r = get(&addr, "/api/health");
    assert!(
        r.starts_with("HTTP/1.1 200") && r.contains("\"ok\":true"),
        "{r}"
    );
    let r = get(&addr, &format!("/api/files?token={t}"));
    assert!(r.contains("\"files\""), "{r}");
    child.kill().unwrap();
    let _ = child.wait();
    let (mut child, addr, lines) = start(&[
        "serve",
        "--bind",
        "0.0.0.0",
        "--allow-remote",
        "--port",
        "0",
        d,
    ]);
    assert!(lines.iter().any(|l| l.starts_with("warning:")), "{lines:?}");
    let port = addr.rsplit(':').next().unwrap();
    let r = get(&format!("127.0.0.1:{port}"), "/api/health");
    assert!(r.starts_with("HTTP/1.1 200"), "{r}");
    child.kill().unwrap();
    let _ = child.wait();
}

/// The probes of the workbench's threat model (docs/workbench.md), against a real server on
/// loopback: framing forbidden, the API refused without the per-run token, a page of another
/// localhost port refused, a no-cors text/plain POST refused, the token's URL sets the cookie.
#[test]
fn the_workbench_trusts_only_its_own_origin_and_token() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let (mut child, addr, lines) = start(&["serve", "--port", "0", d]);
    let t = token(&lines);
    let index = get(&addr, "/");
    assert!(index.starts_with("HTTP/1.1 200"), "{index}");
    let lower = index.to_ascii_lowercase();
    assert!(lower.contains("x-frame-options: deny"), "{index}");
    assert!(lower.contains("frame-ancestors 'none'"), "{index}");
    assert!(lower.contains("x-content-type-options: nosniff"), "{index}");
    // No token: 401 on the API, a JSON error.
    let r = get(&addr, "/api/files");
    assert!(
        r.starts_with("HTTP/1.1 401") && r.contains("\"error\""),
        "{r}"
    );
    let r = get(&addr, "/api/files?token=00000000000000000000000000000000");
    assert!(r.starts_with("HTTP/1.1 401"), "{r}");
    // The token's URL: a redirect to / that sets the cookie, which then opens the API.
    let r = get(&addr, &format!("/?token={t}"));
    assert!(r.starts_with("HTTP/1.1 303"), "{r}");
    let cookie = r
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: "))
        .unwrap()
        .split(';')
        .next()
        .unwrap()
        .to_string();
    assert!(
        r.contains("HttpOnly") && r.contains("SameSite=Strict"),
        "{r}"
    );
    let with_cookie = |extra: &str| format!("Host: {addr}\r\nCookie: {cookie}\r\n{extra}");
    let r = request(
        &addr,
        &format!("GET /api/files HTTP/1.1\r\n{}", with_cookie("")),
        "",
    );
    assert!(r.starts_with("HTTP/1.1 200"), "{r}");
    // A page served from another localhost port, even with the cookie the browser would
    // attach (same site): refused by its Origin.
    let port: u16 = addr.rsplit(':').next().unwrap().parse().unwrap();
    let other = format!("http://127.0.0.1:{}", port.wrapping_add(1));
    let body = r#"{"source": "schematic", "eye": "navarro"}"#;
    let r = request(
        &addr,
        &format!(
            "POST /api/sessions HTTP/1.1\r\n{}",
            with_cookie(&format!(
                "Origin: {other}\r\nContent-Type: application/json\r\n"
            ))
        ),
        body,
    );
    assert!(r.starts_with("HTTP/1.1 403"), "{r}");
    // A no-cors POST can only be text/plain (or a form): refused.
    let r = request(
        &addr,
        &format!(
            "POST /api/sessions HTTP/1.1\r\n{}",
            with_cookie("Content-Type: text/plain\r\n")
        ),
        body,
    );
    assert!(r.starts_with("HTTP/1.1 415"), "{r}");
    // The page's own origin, JSON and the cookie: accepted.
    let r = request(
        &addr,
        &format!(
            "POST /api/sessions HTTP/1.1\r\n{}",
            with_cookie(&format!(
                "Origin: http://{addr}\r\nContent-Type: application/json\r\n"
            ))
        ),
        body,
    );
    assert!(r.starts_with("HTTP/1.1 201"), "{r}");
    child.kill().unwrap();
    let _ = child.wait();
}
