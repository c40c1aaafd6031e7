//! The front end (HTML, JavaScript, CSS) and the OpenAPI document, embedded at compile time.

/// Files of `crates/serve/assets/`, compiled into the binary.
#[derive(rust_embed::RustEmbed)]
#[folder = "assets/"]
pub struct Assets;
