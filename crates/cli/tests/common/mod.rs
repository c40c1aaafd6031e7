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
