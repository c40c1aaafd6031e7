//! Text inputs that are not regular files, and byte-order marks (issue 20 §2, §4).

mod common;

use common::{assert_bad_input, eyeforge, stderr};

/// A FIFO with no writer (it blocked forever) and /dev/zero (read for 2 GB) are refused at
/// once as a spec, a model and a scenario, with one line and nothing written.
#[cfg(target_os = "linux")]
#[test]
fn fifos_and_devices_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let fifo = p.join("spec.toml");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    for args in [
        &["segment", "spec.toml", "--out", "o"][..],
        &["build", "/dev/zero", "--out", "o"],
        &["mesh", "/dev/zero", "--out", "o"],
        &["simulate", "/dev/zero", "--out", "o"],
    ] {
        let o = eyeforge(args, p);
        assert_bad_input(&o, &p.join("o"), &["not a regular file"]);
    }
}

/// A model.json saved with a UTF-8 byte-order mark is read (it was refused with "expected
/// value at line 1 column 1").
#[test]
fn a_model_with_a_byte_order_mark_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    common::navarro(p, "nav");
    let mut bytes = b"\xEF\xBB\xBF".to_vec();
    bytes.extend(std::fs::read(p.join("nav/model.json")).unwrap());
    std::fs::write(p.join("bom.json"), bytes).unwrap();
    let o = eyeforge(
        &[
            "mesh", "bom.json", "--out", "m", "--size", "2", "--dim", "2", "-q",
        ],
        p,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(p.join("m/mesh.msh").is_file());
}
