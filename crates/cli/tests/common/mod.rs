//! Helpers shared by the end-to-end tests of the `eyeforge` binary.

#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// Runs the binary under test with `args` in `cwd`.
pub fn eyeforge(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eyeforge"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run eyeforge")
}

/// The command's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts exit code 2, a one-line message containing every `needle`, and no output
/// directory (nor a temporary one) left at `out`.
pub fn assert_bad_input(o: &Output, out: &Path, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line expected: {e}");
    for n in needles {
        assert!(e.contains(n), "{n:?} missing from: {e}");
    }
    assert!(!out.exists(), "partial output left at {}", out.display());
    for entry in std::fs::read_dir(out.parent().unwrap()).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "temporary directory left: {name}");
    }
}

/// Writes the Navarro schematic eye (1 mm surface edges) into `cwd/out`; panics on failure.
pub fn navarro(cwd: &Path, out: &str) {
    let o = eyeforge(
        &[
            "schematic",
            "--model",
            "navarro",
            "--max-edge-mm",
            "1",
            "--out",
            out,
            "-q",
        ],
        cwd,
    );
    assert!(o.status.success(), "{}", stderr(&o));
}
