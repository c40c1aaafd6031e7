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

/// All-white, all-black and flat grey images segmented with exit 0 (every structure "reached
/// the image border") and failed later in build with an unrelated message: now one line saying
/// the image is blank. A grey image asked to segment on saturation says that channel is empty.
#[test]
fn blank_images_and_empty_channels_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    let spec = |img: &str, channel: &str| {
        format!(
            "image = \"{img}\"\n[[structure]]\nname = \"globe_outer\"\nevolve = \"shrink\"\nchannel = \"{channel}\"\ninit = {{ rect = [5.0, 5.0, 190.0, 190.0] }}\n"
        )
    };
    for (name, v) in [("white", 255u8), ("black", 0), ("grey", 128)] {
        image::RgbImage::from_pixel(200, 200, image::Rgb([v, v, v]))
            .save(p.join(format!("{name}.png")))
            .unwrap();
        std::fs::write(p.join("spec.toml"), spec(&format!("{name}.png"), "gray")).unwrap();
        let o = eyeforge(&["segment", "spec.toml", "--out", "o"], p);
        assert_bad_input(&o, &p.join("o"), &[&format!("{name}.png: no tissue found")]);
        // An image-only build spec: the automatic initialisation says the same.
        std::fs::write(p.join("b.toml"), format!("image = \"{name}.png\"\n")).unwrap();
        let o = eyeforge(&["build", "b.toml", "--out", "o"], p);
        assert_bad_input(&o, &p.join("o"), &["no tissue found"]);
    }
    let disc = image::GrayImage::from_fn(200, 200, |x, y| {
        let d = ((x as f32 - 100.0).powi(2) + (y as f32 - 100.0).powi(2)).sqrt();
        image::Luma([if d < 60.0 { 40 } else { 220 }])
    });
    disc.save(p.join("disc.png")).unwrap();
    std::fs::write(p.join("spec.toml"), spec("disc.png", "saturation")).unwrap();
    let o = eyeforge(&["segment", "spec.toml", "--out", "o"], p);
    assert_bad_input(&o, &p.join("o"), &["channel saturation is empty on a grey"]);
    std::fs::write(p.join("spec.toml"), spec("disc.png", "gray")).unwrap();
    let o = eyeforge(&["segment", "spec.toml", "--out", "o", "-q"], p);
    assert!(o.status.success(), "{}", stderr(&o));
}
