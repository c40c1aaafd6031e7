//! `eyeforge serve [--port P] [--bind ADDR [--allow-remote]] [--no-autosave] [DIR]`: the
//! workbench.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::Error;
use eyeforge_serve::ServeOptions;

/// `eyeforge serve` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Working directory: images are opened from it and sessions saved into it (nothing
    /// outside it is read or written).
    #[arg(default_value = ".")]
    dir: PathBuf,
    /// TCP port (0 picks a free one).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Address to listen on (default 127.0.0.1; another address needs --allow-remote).
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    bind: IpAddr,
    /// Allow a non-loopback --bind address (the workbench has no authentication).
    #[arg(long)]
    allow_remote: bool,
    /// Largest upload or opened image file, MiB.
    #[arg(long, default_value_t = 256, value_name = "MIB")]
    max_upload_mib: usize,
    /// Largest image, pixels.
    #[arg(long, default_value_t = 100_000_000)]
    max_pixels: u64,
    /// Do not autosave sessions in DIR/.eyeforge/sessions/ (a reload or a restart then loses
    /// a session that was not saved).
    #[arg(long)]
    no_autosave: bool,
}

/// Runs `eyeforge serve`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let warning = eyeforge_serve::check_bind(a.bind, a.allow_remote).map_err(Error::Usage)?;
    if let Some(w) = warning {
        eprintln!("{w}");
    }
    if !a.dir.is_dir() {
        return Err(Error::Usage(format!("{}: not a directory", a.dir.display())).into());
    }
    if a.max_upload_mib == 0 || a.max_pixels == 0 {
        return Err(
            Error::Usage("--max-upload-mib and --max-pixels must be at least 1".into()).into(),
        );
    }
    let token = eyeforge_serve::new_token().map_err(|e| anyhow::anyhow!(e))?;
    let opts = ServeOptions {
        max_upload_bytes: a.max_upload_mib.saturating_mul(1024 * 1024),
        max_pixels: a.max_pixels,
        allow_any_host: a.allow_remote,
        token: Some(token.clone()),
        autosave: !a.no_autosave,
        ..ServeOptions::default()
    };
    let dir = a.dir.clone();
    eyeforge_serve::run(&a.dir, SocketAddr::new(a.bind, a.port), opts, |addr| {
        if !quiet {
            println!(
                "eyeforge workbench on http://{addr}/?token={token} (working directory {}); Ctrl-C stops",
                dir.display()
            );
        }
        // The e2e runner waits for this line (also printed with --quiet).
        eprintln!("listening on http://{addr}/?token={token}");
    })
    .map_err(|e| anyhow::anyhow!(e))
}
