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
            let addr = rest.trim_end_matches('/').to_string();
            lines.push(l);
            return (child, addr, lines);
        }
        lines.push(l);
    }
}

fn get(addr: &str, path: &str) -> String {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

#[test]
fn serve_answers_on_loopback_and_warns_for_remote() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let (mut child, addr, _) = start(&["serve", "--port", "0", d]);
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
    let r = get(&addr, "/api/health");
    assert!(
        r.starts_with("HTTP/1.1 200") && r.contains("\"ok\":true"),
        "{r}"
    );
    let r = get(&addr, "/api/files");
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
