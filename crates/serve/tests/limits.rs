//! Connections that hold the server without using it are closed: partial headers, a body that
//! never arrives, an idle kept-alive socket, and more connections than the cap (issue 21 §2's
//! probes, with short limits so that they run in a second or two).

use std::time::{Duration, Instant};

use eyeforge_serve::{app, serve_with, ConnectionLimits, ServeOptions};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const LIMITS: ConnectionLimits = ConnectionLimits {
    header_timeout: Duration::from_millis(700),
    body_timeout: Duration::from_millis(700),
    max_connections: 3,
};

async fn start() -> (std::net::SocketAddr, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let app = app(dir.path(), ServeOptions::default()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(serve_with(listener, app, LIMITS));
    (addr, dir)
}

/// Reads until the server closes the connection (or 5 s pass); what it sent and how long.
async fn until_closed(s: &mut TcpStream) -> (String, Duration) {
    let t0 = Instant::now();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    while t0.elapsed() < Duration::from_secs(5) {
        match tokio::time::timeout(Duration::from_secs(5), s.read(&mut buf)).await {
            Ok(Ok(0)) | Ok(Err(_)) | Err(_) => break,
            Ok(Ok(n)) => got.extend_from_slice(&buf[..n]),
        }
    }
    (String::from_utf8_lossy(&got).into_owned(), t0.elapsed())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn partial_headers_are_cut_off() {
    let (addr, _dir) = start().await;
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(b"GET /api/files HTTP/1.1\r\nHost: 127.0.0.1\r\n")
        .await
        .unwrap();
    let (_, took) = until_closed(&mut s).await;
    assert!(took < Duration::from_secs(3), "open for {took:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_kept_alive_connection_is_closed() {
    let (addr, _dir) = start().await;
    let mut s = TcpStream::connect(addr).await.unwrap();
    let req = format!("GET /api/files HTTP/1.1\r\nHost: {addr}\r\n\r\n");
    s.write_all(req.as_bytes()).await.unwrap();
    let (reply, took) = until_closed(&mut s).await;
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
    assert!(took < Duration::from_secs(3), "idle for {took:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_that_never_arrives_is_cut_off() {
    let (addr, _dir) = start().await;
    let mut s = TcpStream::connect(addr).await.unwrap();
    let head = format!(
        "POST /api/sessions HTTP/1.1\r\nHost: {addr}\r\nOrigin: http://{addr}\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n{{\"source\""
    );
    s.write_all(head.as_bytes()).await.unwrap();
    let (reply, took) = until_closed(&mut s).await;
    assert!(took < Duration::from_secs(3), "open for {took:?}: {reply}");
    assert!(
        !reply.contains(" 200 ") && !reply.contains(" 201 "),
        "{reply}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_beyond_the_cap_are_closed_and_the_server_recovers() {
    let (addr, _dir) = start().await;
    let mut held = Vec::new();
    for _ in 0..LIMITS.max_connections {
        let mut s = TcpStream::connect(addr).await.unwrap();
        // A started request keeps the connection busy until its header timeout.
        s.write_all(b"GET / HTTP/1.1\r\n").await.unwrap();
        held.push(s);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut extra = TcpStream::connect(addr).await.unwrap();
    let _ = extra
        .write_all(format!("GET /api/files HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .await;
    let (reply, took) = until_closed(&mut extra).await;
    assert!(
        reply.is_empty() && took < Duration::from_millis(500),
        "{took:?}: {reply}"
    );
    // Once the held ones time out, the server answers again.
    drop(held);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(
        format!("GET /api/files HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").as_bytes(),
    )
    .await
    .unwrap();
    let (reply, _) = until_closed(&mut s).await;
    assert!(reply.starts_with("HTTP/1.1 200"), "{reply}");
}
