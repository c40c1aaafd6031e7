//! Helpers shared by the interop tests: the Python interpreter of interop/.venv.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The workspace root.
pub fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The interop Python (env EYEFORGE_INTEROP_PYTHON, else <workspace>/interop/.venv/bin/python).
/// `None` (after printing `skipped: ...`) when there is none, unless EYEFORGE_REQUIRE_INTEROP=1,
/// in which case it panics.
pub fn interop_python(test: &str) -> Option<PathBuf> {
    let p = std::env::var_os("EYEFORGE_INTEROP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("interop/.venv/bin/python"));
    if p.exists() {
        return Some(p);
    }
    let msg = format!(
        "skipped: {test}: no interop python at {} (run interop/setup.sh)",
        p.display()
    );
    if std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() == Ok("1") {
        panic!("{msg} but EYEFORGE_REQUIRE_INTEROP=1");
    }
    println!("{msg}");
    None
}

/// Runs `python interop/<script> args...` and parses its stdout as JSON.
pub fn run_script(python: &PathBuf, script: &str, args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let out = Command::new(python)
        .arg(workspace().join("interop").join(script))
        .args(args)
        .output()
        .expect("run interop python");
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{script} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}
