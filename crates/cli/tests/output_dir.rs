//! The output directory never replaces what eyeforge did not write, nor an input of the run
//! (issue 20 §1): each case the CLI probe found, through the binary.

mod common;

use std::path::Path;
use std::process::Command;

use common::{eyeforge, stderr};

fn phantom(out: &str, cwd: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "phantom",
        "--size",
        "320x320",
        "--px-per-mm",
        "10",
        "--out",
        out,
        "-q",
    ];
    args.extend_from_slice(extra);
    eyeforge(&args, cwd)
}

fn no_staging_left(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "staging directory left: {name}");
    }
}

fn refused(o: &std::process::Output, needle: &str) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line expected: {e}");
    assert!(e.contains(needle), "{needle:?} missing from: {e}");
}

/// `segment t2/spec.toml --out t2` deleted the spec, the image and the truth: now refused,
/// with or without --force, and everything stays.
#[test]
fn an_output_never_replaces_the_runs_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    assert!(phantom("t2", p, &[]).status.success());
    std::fs::write(p.join("t2/notes.txt"), "mine").unwrap();
    let before: Vec<_> = std::fs::read_dir(p.join("t2")).unwrap().collect();
    for force in [false, true] {
        let mut args = vec!["segment", "t2/spec.toml", "--out", "t2"];
        if force {
            args.push("--force");
        }
        let o = eyeforge(&args, p);
        refused(&o, "an input of this run");
        assert!(stderr(&o).contains("t2/spec.toml"), "{}", stderr(&o));
        assert_eq!(
            std::fs::read_dir(p.join("t2")).unwrap().count(),
            before.len()
        );
        assert_eq!(std::fs::read(p.join("t2/notes.txt")).unwrap(), b"mine");
    }
    no_staging_left(p);
}

/// A directory of the user's is refused without --force; another command's output is
/// refused; the same command's output is replaced; --force replaces the user's directory.
#[test]
fn only_the_same_commands_output_is_replaced_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::create_dir(p.join("mine")).unwrap();
    std::fs::write(p.join("mine/notes.txt"), "mine").unwrap();
    refused(
        &phantom("mine", p, &[]),
        "mine: exists and was not written by eyeforge; use --force to replace it",
    );
    assert!(p.join("mine/notes.txt").is_file());

    assert!(phantom("ph", p, &[]).status.success());
    assert!(phantom("ph", p, &["--seed", "3"]).status.success());
    let spec = std::fs::read_to_string(p.join("ph/spec.toml")).unwrap();
    assert!(!spec.is_empty());

    std::fs::copy(p.join("ph/spec.toml"), p.join("spec.toml")).unwrap();
    let img = std::fs::read_dir(p.join("ph"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .find(|n| n.starts_with("slice."))
        .unwrap();
    std::fs::copy(p.join("ph").join(&img), p.join(&img)).unwrap();
    refused(
        &eyeforge(&["segment", "spec.toml", "--out", "ph", "-q"], p),
        "written by `eyeforge phantom`, not `eyeforge segment`",
    );
    assert!(p.join("ph/truth.json").is_file());

    let o = phantom("mine", p, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!p.join("mine/notes.txt").exists());
    assert!(p.join("mine/truth.json").is_file());
    no_staging_left(p);
}

/// `mesh nav/model.json --out nav` deleted the model and its surfaces: now refused.
#[test]
fn mesh_into_its_models_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    common::navarro(p, "nav");
    let o = eyeforge(
        &["mesh", "nav/model.json", "--out", "nav", "--force", "-q"],
        p,
    );
    refused(&o, "an input of this run");
    assert!(p.join("nav/model.json").is_file());
    assert!(p.join("nav/surfaces").is_dir());
}

#[test]
fn the_current_directory_is_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::create_dir(p.join("sub")).unwrap();
    for (out, cwd) in [(".", p.to_path_buf()), ("..", p.join("sub"))] {
        let o = phantom(out, &cwd, &["--force"]);
        refused(&o, "is the current directory or holds it");
    }
    assert_eq!(std::fs::read_dir(p).unwrap().count(), 1);
}

/// A symbolic link given as --out stays a link; the output is written where it points.
#[cfg(unix)]
#[test]
fn a_symbolic_link_output_stays_a_link() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    std::fs::create_dir(p.join("real")).unwrap();
    std::os::unix::fs::symlink("real", p.join("link")).unwrap();
    let o = phantom("link", p, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(p.join("link"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(p.join("real/truth.json").is_file());
}

/// SIGINT and SIGTERM remove the run's staging directory; a staging directory that a killed
/// run left under another name is removed by the next run beside it.
#[cfg(target_os = "linux")]
#[test]
fn interrupted_and_killed_runs_leave_no_staging() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let mut interrupted = 0;
    for (sig, code) in [("TERM", 143), ("INT", 130)] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_eyeforge"))
            .args(["demo", "--out", "d", "-q"])
            .current_dir(p)
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        let staging = loop {
            let found = std::fs::read_dir(p)
                .unwrap()
                .map(|e| e.unwrap().path())
                .find(|e| e.to_string_lossy().contains(".d.tmp-"));
            if let Some(f) = found {
                if f.join("phantom").exists() {
                    break f;
                }
            }
            assert!(t0.elapsed().as_secs() < 60, "no staging directory appeared");
            std::thread::sleep(std::time::Duration::from_millis(5));
        };
        let k = Command::new("kill")
            .args([format!("-{sig}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(k.success());
        let status = child.wait().unwrap();
        if status.success() {
            // The demo finished before the signal arrived: nothing to check this time.
            continue;
        }
        assert_eq!(status.code(), Some(code), "SIG{sig}");
        assert!(!staging.exists(), "SIG{sig} left {}", staging.display());
        assert!(!p.join("d").exists());
        interrupted += 1;
    }
    assert!(interrupted > 0, "every demo finished before its signal");
    // What SIGKILL leaves (a staging directory of a dead process), under another name.
    let left = p.join(".other.tmp-4999999-0");
    std::fs::create_dir_all(left.join("phantom")).unwrap();
    std::fs::write(left.join(".eyeforge-staging"), "").unwrap();
    assert!(phantom("ph", p, &["--force"]).status.success());
    assert!(!left.exists());
    no_staging_left(p);
}
