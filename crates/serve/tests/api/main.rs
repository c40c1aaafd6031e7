//! API tests: every endpoint, the bad inputs, the WebSocket stream, and the round trip
//! session → save → `eyeforge build` (the library's build) → the same model.json.
//!
//! One test binary (`cargo test -p eyeforge-serve --test api`), one module per area; the
//! helpers they share are in `support`.

mod e2e;
mod edits;
mod http;
mod mesh;
mod round_trip;
mod sessions;
mod simulation;
mod support;
mod websocket;
