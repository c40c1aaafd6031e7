//! End-to-end tests of the `eyeforge` binary: the reference demos, phantoms, bad input.

use std::path::{Path, PathBuf};

mod common;
use common::{assert_bad_input, eyeforge, stderr};

fn demo_image(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../levelset/tests/data/drlse-demo")
        .join(name)
}

fn contours(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("contours.json")).unwrap()).unwrap()
}

#[test]
fn every_subcommand_has_help() {
    let dir = tempfile::tempdir().unwrap();
    for sub in [
        &["--help"][..],
        &["phantom", "--help"],
        &["init", "--help"],
        &["segment", "--help"],
        &["demo", "--help"],
        &["bench", "--help"],
        &["serve", "--help"],
    ] {
        let o = eyeforge(sub, dir.path());
        assert!(o.status.success(), "{sub:?}");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
    // A command line clap cannot parse: exit 2 and one line, like every other bad input.
    for (args, needle) in [
        (&["frobnicate"][..], "unrecognized subcommand 'frobnicate'"),
        (
            &["phantom"],
            "required arguments were not provided: --out <OUT>",
        ),
        (
            &["phantom", "--bogus", "--out", "x"],
            "unexpected argument '--bogus'",
        ),
        (
            &["phantom", "--style", "foo", "--out", "x"],
            "invalid value 'foo' for '--style",
        ),
    ] {
        let o = eyeforge(args, dir.path());
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.starts_with("eyeforge: ") && e.contains(needle),
            "{args:?}: {e}"
        );
    }
    // A negative number is a value, so its own check speaks.
    let o = eyeforge(&["phantom", "--noise", "-1", "--out", "x"], dir.path());
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("noise = -1 is outside"), "{e}");
    assert!(!dir.path().join("x").exists());
}

/// The reference demos of Li's DRLSE code (shared/reference/drlse.md) reproduce the published
/// pixel counts through the whole command: spec → segment → contours.json.
#[test]
fn reference_demos_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let gourd = format!(
        r#"image = "{}"
[defaults]
mode = "reference"
channel = "r"
timestep = 1.0
mu = 0.2
lambda = 5.0
epsilon = 1.5
sigma = 0.8
c0 = 2.0
potential = "double-well"
inner_iterations = 5
[[structure]]
name = "gourd"
# MATLAB rows 25:35, cols 20:25 and rows 25:35, cols 40:50 (1-based)
init = [{{ rect = [19.0, 24.0, 24.0, 34.0] }}, {{ rect = [39.0, 24.0, 49.0, 34.0] }}]
evolve = "grow"
alpha = 3.0
outer_iterations = 20
"#,
        demo_image("gourd.bmp").display()
    );
    std::fs::write(dir.path().join("gourd.toml"), gourd).unwrap();
    let o = eyeforge(
        &["segment", "gourd.toml", "--out", "g", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        contours(&dir.path().join("g"))["structures"][0]["area_px"],
        1153.0
    );

    let twocells = format!(
        r#"image = "{}"
[[structure]]
name = "cells"
mode = "reference"
channel = "gray"
init = {{ rect = [9.0, 9.0, 74.0, 54.0] }}
evolve = "shrink"
timestep = 5.0
mu = 0.04
lambda = 5.0
alpha = 1.5
epsilon = 1.5
sigma = 1.5
inner_iterations = 5
outer_iterations = 40
"#,
        demo_image("twocells.bmp").display()
    );
    std::fs::write(dir.path().join("cells.toml"), twocells).unwrap();
    let o = eyeforge(
        &["segment", "cells.toml", "--out", "c", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let c = contours(&dir.path().join("c"));
    assert_eq!(c["structures"][0]["area_px"], 1067.0);
    assert!(dir.path().join("c/overlay.png").is_file());
}

#[test]
fn phantom_then_segment_its_spec() {
    let dir = tempfile::tempdir().unwrap();
    let o = eyeforge(
        &[
            "phantom",
            "--seed",
            "3",
            "--px-per-mm",
            "10",
            "--out",
            "p",
            "--quiet",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["slice.png", "labels.png", "truth.json", "spec.toml"] {
        assert!(dir.path().join("p").join(f).is_file(), "{f}");
    }
    let o = eyeforge(
        &[
            "segment",
            "p/spec.toml",
            "--out",
            "s",
            "--save-phi",
            "--quiet",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let c = contours(&dir.path().join("s"));
    let names: Vec<_> = c["structures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    for n in ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"] {
        assert!(names.contains(&n), "{n} missing in {names:?}");
        assert!(dir.path().join(format!("s/phi/{n}.npy")).is_file());
    }
}

#[test]
fn sixteen_bit_and_paletted_images_segment() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (96u32, 80u32);
    let disk =
        |x: u32, y: u32| ((x as f64 - 48.0).powi(2) + (y as f64 - 40.0).powi(2)).sqrt() < 20.0;
    let img16 = image::ImageBuffer::from_fn(w, h, |x, y| {
        image::Luma([if disk(x, y) { 60000u16 } else { 3000 }])
    });
    img16.save(dir.path().join("disk16.png")).unwrap();
    let spec = r#"image = "disk16.png"
[[structure]]
name = "disk"
init = { rect = [10.0, 5.0, 85.0, 75.0] }
evolve = "shrink"
"#;
    std::fs::write(dir.path().join("s16.toml"), spec).unwrap();
    let o = eyeforge(
        &["segment", "s16.toml", "--out", "o16", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let area = contours(&dir.path().join("o16"))["structures"][0]["area_px"]
        .as_f64()
        .unwrap();
    let exact = std::f64::consts::PI * 400.0;
    assert!(
        (area - exact).abs() / exact < 0.05,
        "area {area} vs {exact}"
    );

    let o = eyeforge(
        &["segment", "gourd.toml", "--out", "og", "--quiet"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2)); // missing spec file
    let spec = format!(
        "image = \"{}\"\n[[structure]]\nname = \"g\"\ninit = {{ rect = [19.0, 24.0, 49.0, 34.0] }}\nevolve = \"grow\"\n",
        demo_image("gourd.bmp").display()
    );
    std::fs::write(dir.path().join("pal.toml"), spec).unwrap();
    let o = eyeforge(
        &["segment", "pal.toml", "--out", "op", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn bad_inputs_exit_2_with_one_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out");
    let png = d.join("ok.png");
    image::ImageBuffer::from_fn(40, 30, |x, _| image::Luma([(x * 6) as u8]))
        .save(&png)
        .unwrap();
    let good = "image = \"ok.png\"\n[[structure]]\nname = \"a\"\ninit = { rect = [2.0, 2.0, 30.0, 20.0] }\nevolve = \"shrink\"\n";
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "unknown key",
            good.replace("evolve", "colour = 1\nevolve"),
            vec!["spec.toml", "colour"],
        ),
        (
            "missing field",
            good.replace("evolve = \"shrink\"\n", ""),
            vec!["spec.toml", "evolve"],
        ),
        (
            "bad enum",
            good.replace("shrink", "inflate"),
            vec!["spec.toml", "inflate"],
        ),
        (
            "missing image",
            good.replace("ok.png", "nope.png"),
            vec!["nope.png"],
        ),
        (
            "init outside",
            good.replace("[2.0, 2.0, 30.0, 20.0]", "[200.0, 200.0, 300.0, 300.0]"),
            vec!["spec.toml", "\"a\"", "outside"],
        ),
        (
            "unstable",
            good.replace("evolve", "timestep = 10.0\nmu = 0.1\nevolve"),
            vec!["spec.toml", "timestep*mu"],
        ),
        (
            "not toml",
            "image = [".to_string(),
            vec!["spec.toml", "line 1"],
        ),
        (
            // Without structures the automatic initialisation runs, and says why it cannot.
            "no structures, no eye in the image",
            "image = \"ok.png\"\n".to_string(),
            vec![
                "spec.toml",
                "automatic initialisation",
                "too small to hold a slice",
            ],
        ),
    ];
    for (what, text, needles) in cases {
        std::fs::write(d.join("spec.toml"), text).unwrap();
        let o = eyeforge(&["segment", "spec.toml", "--out", "out"], d);
        eprintln!("case {what}: {}", stderr(&o).trim());
        assert_bad_input(&o, &out, &needles);
    }
    // Images that do not decode or are too large.
    std::fs::write(d.join("spec.toml"), good.replace("ok.png", "bad.png")).unwrap();
    std::fs::write(d.join("bad.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
    assert_bad_input(
        &eyeforge(&["segment", "spec.toml", "--out", "out"], d),
        &out,
        &["bad.png"],
    );
    let bytes = std::fs::read(&png).unwrap();
    std::fs::write(d.join("bad.png"), &bytes[..bytes.len() / 2]).unwrap();
    assert_bad_input(
        &eyeforge(&["segment", "spec.toml", "--out", "out"], d),
        &out,
        &["bad.png"],
    );
    std::fs::write(d.join("spec.toml"), good).unwrap();
    let o = eyeforge(
        &[
            "segment",
            "spec.toml",
            "--out",
            "out",
            "--max-pixels",
            "100",
        ],
        d,
    );
    assert_bad_input(&o, &out, &["ok.png", "limit"]);
    std::fs::write(d.join("one.png"), []).unwrap();
    image::ImageBuffer::from_pixel(1, 1, image::Luma([9u8]))
        .save(d.join("one.png"))
        .unwrap();
    std::fs::write(d.join("spec.toml"), good.replace("ok.png", "one.png")).unwrap();
    assert_bad_input(
        &eyeforge(&["segment", "spec.toml", "--out", "out"], d),
        &out,
        &["one.png"],
    );
    // Phantom parameters out of range.
    let o = eyeforge(&["phantom", "--px-per-mm", "500", "--out", "out"], d);
    assert_bad_input(&o, &out, &["px_per_mm"]);
    // More worker threads than the OS will start (this panicked inside rayon).
    let o = eyeforge(&["--threads", "100000", "phantom", "--out", "out"], d);
    assert_bad_input(&o, &out, &["--threads"]);
}

/// The README's main command works with no input and writes the segmentation results.
#[test]
fn demo_runs_on_the_embedded_default() {
    let dir = tempfile::tempdir().unwrap();
    let o = eyeforge(
        &["demo", "--out", "d", "--px-per-mm", "12", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let d = dir.path().join("d");
    for f in [
        "phantom/slice.png",
        "phantom/truth.json",
        "segmentation/contours.json",
        "segmentation/overlay.png",
        "accuracy.json",
    ] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    // Either the model was built or the demo says why not.
    assert!(d.join("model.json").is_file() || d.join("model_error.txt").is_file());
    // A mesh size far too fine for the element limit is a bad option, not a demo without a
    // mesh: exit 2, one line naming the option, nothing written.
    let o = eyeforge(
        &[
            "demo",
            "--out",
            "e",
            "--px-per-mm",
            "12",
            "--no-surfaces",
            "--mesh-size",
            "1e-7",
            "--quiet",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("--mesh-size") && e.contains("at least") && e.trim().lines().count() == 1,
        "{e}"
    );
    assert!(!dir.path().join("e").exists());
    let acc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("accuracy.json")).unwrap()).unwrap();
    assert_eq!(acc.as_array().unwrap().len(), 5);
    for s in acc.as_array().unwrap() {
        assert!(s["dice"].as_f64().unwrap() > 0.8, "{s}");
    }
}

/// `bench model` runs the whole model pipeline on phantoms and prints the issue's tables: one
/// seed here from the oracle starts, whose axis and scale meet the targets (`bench model
/// --seeds 40 --init auto|rough|oracle` for the tables).
#[test]
fn bench_model_prints_the_accuracy_tables() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("rows.json");
    // One seed of `bench model` with `extra` arguments: its stdout and its JSON rows.
    let run = |extra: &[&str]| {
        let mut args = vec![
            "bench",
            "model",
            "--init",
            "oracle",
            "--seeds",
            "1",
            "--json",
            json.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = eyeforge(&args, dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        let rows: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        (String::from_utf8_lossy(&o.stdout).into_owned(), rows)
    };
    let (out, rows) = run(&[]);
    for row in [
        "| axis angle error |",
        "| axial_length | 1/1 |",
        "| vitreous |",
    ] {
        assert!(out.contains(row), "no {row:?} in\n{out}");
    }
    let m = &rows[0]["model_accuracy"];
    assert!(m["axis_angle_error_deg"].as_f64().unwrap() <= 0.5);
    // Seed 1 has a tilted lens: its truth halves disagree, the cornea's do not.
    let halves = |t: &str| {
        m["region_dice"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["tissue"] == t)
            .unwrap()["truth_halves_dice"]
            .as_f64()
            .unwrap()
    };
    assert!(halves("lens") < 0.99, "{}", halves("lens"));
    assert!(halves("cornea") > 0.999, "{}", halves("cornea"));
    assert!(
        out.contains("passing where the truth halves agree"),
        "{out}"
    );
    assert!(m["px_per_mm_relative_error"].as_f64().unwrap().abs() <= 0.01);
    // With the true scale given, the scale error is zero and the table says so.
    let (out, rows) = run(&["--scale", "px-per-mm"]);
    assert!(
        out.contains("| px_per_mm error (given px_per_mm) | 0.00 % |"),
        "{out}"
    );
    let e = rows[0]["model_accuracy"]["px_per_mm_relative_error"]
        .as_f64()
        .unwrap();
    assert!(e.abs() < 1e-12, "{e}");
}

/// `bench accuracy` scores the seeds the parameters were tuned on apart from the held-out
/// ones, and each look apart (the any-slice issue §6).
#[test]
fn bench_accuracy_scores_tuning_and_held_out_seeds_apart() {
    let dir = tempfile::tempdir().unwrap();
    let o = eyeforge(
        &["bench", "accuracy", "--init", "oracle", "--seeds", "2"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for row in [
        "| seeds 1–20 (tuned on) | 2 |",
        "| histology look, scanner | 1 |",
        "| cryosection look, scanner | 1 |",
    ] {
        assert!(out.contains(row), "no {row:?} in\n{out}");
    }
    assert!(
        !out.contains("held out") && !out.contains("never tuned on") && !out.contains("gross"),
        "no held-out seed or unseen look among two:\n{out}"
    );
}

/// `bench init` times the automatic initialisation, `eyeforge init` and `eyeforge build` from
/// `init = "auto"` on a phantom, and prints each median beside its target (here a small one:
/// `bench init` alone is the 4096² slice of the issue's targets).
#[test]
fn bench_init_prints_the_speed_table() {
    let dir = tempfile::tempdir().unwrap();
    let keep = dir.path().join("ph");
    let o = eyeforge(
        &[
            "bench",
            "init",
            "--size",
            "1024",
            "--px-per-mm",
            "30",
            "--runs",
            "1",
            "--keep",
            keep.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    for row in [
        "| automatic initialisation (`auto_init`, the image decoded) |",
        "| `eyeforge init` (decode, initialisation, spec and init.png written) |",
        "| `eyeforge build` from `init = \"auto\"` (decode to the model and its outputs) |",
    ] {
        let line = out
            .lines()
            .find(|l| l.starts_with(row))
            .unwrap_or_else(|| panic!("{row} in {out}"));
        let secs: f64 = line[row.len()..]
            .trim()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(secs > 0.0 && secs.is_finite(), "{line}");
    }
    // The build it timed is the model of the phantom, from the image alone.
    assert!(keep.join("build/model.json").is_file());
    assert!(keep.join("init.png").is_file());
}
