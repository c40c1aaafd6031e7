//! End-to-end tests of `eyeforge simulate`: outputs, surface inputs, bad input, divergence.

use std::path::Path;

mod common;
use common::{assert_bad_input, eyeforge, stderr};

fn pvd_frames(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("simulation.pvd"))
        .unwrap()
        .matches("<DataSet ")
        .count()
}

fn schematic(dir: &Path) {
    let o = eyeforge(&["schematic", "--model", "navarro", "--out", "nav"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulate_a_model_lens_and_a_surface_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    schematic(d);
    let o = eyeforge(
        &[
            "simulate",
            "nav/model.json",
            "--duration",
            "4",
            "--dt",
            "0.1",
            "--frames",
            "4",
            "--out",
            "run",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("run");
    for f in [
        "simulation.pvd",
        "energy.csv",
        "energy.png",
        "section.png",
        "surface.ply",
        "summary.json",
        "frames/frame_0000.vtu",
        "frames/frame_0004.vtu",
        "frames/frame_0004.ply",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert_eq!(pvd_frames(&out), 5);
    let csv = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    assert_eq!(csv.lines().count(), 6);
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(last[1], 4.0);
    assert!(last[6] > 0.0, "the default loads move the lens");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["vertices"], 420);
    assert_eq!(s["triangles"], 836);
    assert_eq!(s["simplification"]["vertices"], 420);
    // Verlet reports its stable step estimate; 0.1 ms is within it (one sub-step).
    let stable = s["stable_dt_ms"].as_f64().unwrap();
    assert!(stable > 0.1, "{stable}");
    assert_eq!(s["substeps"], 1);
    assert!(s["simplification"]["hausdorff_mm"].as_f64().unwrap() < 0.1);

    // The simplified surface back in as a PLY, implicit integrator, a drag and gravity.
    let o = eyeforge(
        &[
            "simulate",
            "run/surface.ply",
            "--integrator",
            "implicit",
            "--dt",
            "1",
            "--duration",
            "10",
            "--frames",
            "2",
            "--load",
            "{kind = \"fix\", region = {equator_band_mm = 0.2}}",
            "--load",
            "{kind = \"drag\", region = {anterior_pole = true}, displacement_mm = [0, 0, 0.2], ramp_ms = 5}",
            "--load",
            "{kind = \"gravity\"}",
            "--out",
            "run2",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(pvd_frames(&d.join("run2")), 3);
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("run2/summary.json")).unwrap()).unwrap();
    assert!(s["simplification"].is_null());
    // The dragged pole moved by its 0.2 mm (gravity adds its sag elsewhere).
    assert!(s["final_max_displacement_mm"].as_f64().unwrap() >= 0.2 - 1e-9);

    // A scenario file, static solve.
    std::fs::write(
        d.join("s.toml"),
        "[run]\nintegrator = \"static\"\nduration_ms = 10\nframes = 2\n[[load]]\nkind = \"fix\"\nregion = { equator_band_mm = 0.2 }\n[[load]]\nkind = \"pull\"\nregion = { posterior_pole = true }\nforce_n = [0, 0, 1e-5]\n",
    )
    .unwrap();
    let o = eyeforge(
        &[
            "simulate",
            "run/surface.ply",
            "--scenario",
            "s.toml",
            "--out",
            "run3",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(pvd_frames(&d.join("run3")), 3);
}

#[test]
fn a_large_target_revolves_the_model_finer() {
    // 20 000 vertices from a model.json without --max-edge-mm: the lens is revolved finer than
    // the default 0.15 mm (50 702 vertices) until it has more than 4 × 20 000, then simplified
    // to exactly the target; with --max-edge-mm the revolution is the one asked for.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    schematic(d);
    let run = |extra: &[&str], out: &str| -> serde_json::Value {
        let mut args = vec![
            "simulate",
            "nav/model.json",
            "--target-vertices",
            "20000",
            "--integrator",
            "implicit",
            "--dt",
            "1",
            "--duration",
            "1",
            "--frames",
            "1",
            "--out",
            out,
        ];
        args.extend_from_slice(extra);
        let o = eyeforge(&args, d);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&std::fs::read(d.join(out).join("summary.json")).unwrap()).unwrap()
    };
    let s = run(&[], "auto");
    assert_eq!(s["vertices"], 20000);
    let edge = s["revolved_max_edge_mm"].as_f64().unwrap();
    assert!(edge < 0.15 * 0.8 + 1e-12, "{edge}");
    let before = s["input_vertices"].as_u64().unwrap();
    assert!(before > 80_000, "{before}");
    assert_eq!(s["simplification"]["vertices_before"], before);
    assert!(s["simplification"]["hausdorff_mm"].as_f64().unwrap() < 0.05);
    let s = run(&["--max-edge-mm", "0.15"], "fixed");
    assert_eq!(s["revolved_max_edge_mm"].as_f64(), Some(0.15));
    let before = s["input_vertices"].as_u64().unwrap();
    assert!((20_001..80_000).contains(&before), "{before}");
    assert_eq!(s["simplification"]["vertices_before"], before);
    assert_eq!(s["vertices"], 20000);
}

#[test]
fn bad_input_exits_2_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // An open surface: a tetrahedron with one face missing.
    std::fs::write(
        d.join("open.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n",
    )
    .unwrap();
    let out = d.join("o");
    let o = eyeforge(&["simulate", "open.obj", "--out", "o"], d);
    assert_bad_input(&o, &out, &["open.obj", "closed manifold"]);
    std::fs::write(
        d.join("tet.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n",
    )
    .unwrap();
    std::fs::write(d.join("bad.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n").unwrap();
    let o = eyeforge(&["simulate", "bad.obj", "--out", "o"], d);
    assert_bad_input(&o, &out, &["bad.obj: line 4"]);
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["--load", "{kind = \"fix\", region = {vertices = [7]}}"],
            vec!["vertex id 7 out of range"],
        ),
        (vec!["--dt", "nan"], vec!["dt NaN ms"]),
        (vec!["--dt", "-1"], vec!["dt -1 ms"]),
        (
            vec!["--dt", "1000", "--duration", "1000"],
            vec!["exceeds the stable step"],
        ),
        (
            vec!["--load", "{kind = \"twist\"}"],
            vec!["--load", "twist"],
        ),
        (
            vec![
                "--load",
                "{kind = \"pull\", region = {anterior_pole = true}, force_n = [0, 0]}",
            ],
            vec!["--load"],
        ),
        (vec!["--frames", "0"], vec!["frames 0"]),
        (vec!["--dt", "inf"], vec!["dt inf ms"]),
        (vec!["--duration", "nan"], vec!["duration NaN ms"]),
        (
            vec![
                "--load",
                "{kind = \"drag\", region = {vertices = [-1]}, displacement_mm = [0, 0, 1]}",
            ],
            vec!["vertex id -1 out of range"],
        ),
        (
            vec![
                "--load",
                "{kind = \"pressure\", region = {vertices = [0]}, pressure_kpa = 1}",
            ],
            vec!["no whole triangle"],
        ),
        (
            vec![
                "--load",
                "{kind = \"gravity\", acceleration_m_s2 = [0, 0, nan]}",
            ],
            vec!["acceleration_m_s2", "finite"],
        ),
        (vec!["--scenario", "missing.toml"], vec!["missing.toml"]),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["simulate", "tet.obj", "--target-vertices", "0"];
        args.extend(extra.iter());
        args.extend(["--out", "o"]);
        let o = eyeforge(&args, d);
        assert_bad_input(&o, &out, &needles);
    }
    std::fs::write(d.join("neg.toml"), "[material]\ndensity_g_cm3 = -1.1\n").unwrap();
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--scenario",
            "neg.toml",
            "--out",
            "o",
        ],
        d,
    );
    assert_bad_input(&o, &out, &["density_g_cm3", "-1.1"]);
    std::fs::write(d.join("typo.toml"), "[run]\ndt_ms = 0.1\n\n[materiel]\n").unwrap();
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--scenario",
            "typo.toml",
            "--out",
            "o",
        ],
        d,
    );
    assert_bad_input(&o, &out, &["typo.toml: line 4", "materiel"]);
    std::fs::write(
        d.join("spring.toml"),
        "[material]\nstiffness = { spring_n_per_mm = -2.0 }\n",
    )
    .unwrap();
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--scenario",
            "spring.toml",
            "--out",
            "o",
        ],
        d,
    );
    assert_bad_input(&o, &out, &["spring_n_per_mm", "-2"]);
    let o = eyeforge(&["simulate", "nothing.stl", "--out", "o"], d);
    assert_bad_input(&o, &out, &["nothing.stl"]);
    // Non-manifold: two closed tetrahedra sharing the edge 1-2 (four triangles on it).
    std::fs::write(
        d.join("twin.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 0\nv 1 1 1\n\
         f 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n\
         f 1 2 5\nf 1 6 2\nf 2 6 5\nf 1 5 6\n",
    )
    .unwrap();
    let o = eyeforge(&["simulate", "twin.obj", "--out", "o"], d);
    assert_bad_input(&o, &out, &["twin.obj", "closed manifold"]);
    // A face naming a vertex the file does not have.
    std::fs::write(d.join("range.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let o = eyeforge(&["simulate", "range.obj", "--out", "o"], d);
    assert_bad_input(&o, &out, &["range.obj: line 4"]);
    // A model.json that is not one, and a tissue it does not have.
    std::fs::write(d.join("model.json"), "{\"tissues\": 3}").unwrap();
    let o = eyeforge(&["simulate", "model.json", "--out", "o"], d);
    assert_bad_input(&o, &out, &["model.json"]);
    // Simplification below a tetrahedron.
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--target-vertices",
            "3",
            "--out",
            "o",
        ],
        d,
    );
    assert_bad_input(&o, &out, &["tet.obj", "at least 4"]);
}

#[test]
fn simulate_and_mesh_refuse_the_same_broken_models() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    schematic(d);
    let text = std::fs::read_to_string(d.join("nav/model.json")).unwrap();
    let model: serde_json::Value = serde_json::from_str(&text).unwrap();
    // A tissue repeated, and a region inflated away from the chains that bound it.
    let mut twice = model.clone();
    let first = twice["tissues"][0].clone();
    twice["tissues"].as_array_mut().unwrap().push(first);
    let mut inflated = model.clone();
    for p in inflated["tissues"][0]["region"].as_array_mut().unwrap() {
        p[0] = serde_json::json!(p[0].as_f64().unwrap() * 1.5);
        p[1] = serde_json::json!(p[1].as_f64().unwrap() * 1.5);
    }
    let name = model["tissues"][0]["name"].as_str().unwrap().to_string();
    for (file, m, needle) in [
        (
            "twice.json",
            &twice,
            format!("tissue `{name}` appears twice"),
        ),
        (
            "inflated.json",
            &inflated,
            format!("tissue `{name}`: its region"),
        ),
    ] {
        std::fs::write(d.join(file), serde_json::to_string(m).unwrap()).unwrap();
        let o = eyeforge(&["mesh", file, "--out", "o"], d);
        assert_bad_input(&o, &d.join("o"), &[file, needle.as_str()]);
        let o = eyeforge(&["simulate", file, "--out", "o"], d);
        assert_bad_input(&o, &d.join("o"), &[file, needle.as_str()]);
    }
}

#[test]
fn divergence_names_the_step_and_keeps_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("tet.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n",
    )
    .unwrap();
    // A force of 1e300 N from t = 0.5 ms overflows the positions within a few steps.
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--dt",
            "0.1",
            "--duration",
            "3",
            "--frames",
            "30",
            "--load",
            "{kind = \"pull\", region = {vertices = [3]}, force_n = [0, 0, 1e300], start_ms = 0.5}",
            "--out",
            "o",
        ],
        d,
    );
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("simulation diverged at step "), "{e}");
    let out = d.join("o");
    let frames = pvd_frames(&out);
    assert!((5..30).contains(&frames), "{frames} frames kept");
    let csv = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    assert_eq!(csv.lines().count(), frames + 1);
    for k in 0..frames {
        let f = out.join(format!("frames/frame_{k:04}.vtu"));
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.trim_end().ends_with("</VTKFile>"));
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "{}",
            f.display()
        );
    }
    assert!(!out.join(format!("frames/frame_{frames:04}.vtu")).exists());
    assert!(out.join("section.png").is_file() && out.join("summary.json").is_file());
}

/// meshio (an FE client) reads the frames back with the same points, when available.
#[test]
fn meshio_reads_the_frames() {
    let python = std::env::var("EYEFORGE_INTEROP_PYTHON").unwrap_or_else(|_| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../interop/.venv/bin/python")
            .display()
            .to_string()
    });
    if !Path::new(&python).exists() {
        if std::env::var("EYEFORGE_REQUIRE_INTEROP").as_deref() == Ok("1") {
            panic!("interop python {python} missing");
        }
        eprintln!("skipped: no interop python at {python}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("tet.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n",
    )
    .unwrap();
    let o = eyeforge(
        &[
            "simulate",
            "tet.obj",
            "--integrator",
            "implicit",
            "--dt",
            "1",
            "--duration",
            "3",
            "--frames",
            "3",
            "--load",
            "{kind = \"gravity\"}",
            "--out",
            "o",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let script = r#"
import sys, meshio, numpy as np
m = meshio.read(sys.argv[1])
p = meshio.read(sys.argv[2])
assert m.points.shape == (4, 3), m.points.shape
assert m.cells_dict["triangle"].shape == (4, 3)
d = m.point_data["displacement"]
assert np.allclose(m.points[:, :2], p.points[:, :2])
assert np.allclose(m.points, p.points)
print(float(np.abs(d[:, 2]).max()))
"#;
    let r = std::process::Command::new(&python)
        .args([
            "-c",
            script,
            d.join("o/frames/frame_0003.vtu").to_str().unwrap(),
            d.join("o/frames/frame_0003.ply").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let dz: f64 = String::from_utf8_lossy(&r.stdout).trim().parse().unwrap();
    assert!(dz > 0.0, "gravity moved the surface along z");
}

#[test]
fn substep_runs_what_is_otherwise_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("tet.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n",
    )
    .unwrap();
    let args = [
        "simulate",
        "tet.obj",
        "--integrator",
        "symplectic",
        "--dt",
        "50",
        "--duration",
        "500",
        "--frames",
        "2",
        "--load",
        "{kind = \"fix\", region = {vertices = [0, 1, 2]}}",
        "--load",
        "{kind = \"pull\", region = {vertices = [3]}, force_n = [0, 0, 1e-5], ramp_ms = 100}",
    ];
    let mut refused = args.to_vec();
    refused.extend(["--out", "o1"]);
    let o = eyeforge(&refused, d);
    assert_bad_input(&o, &d.join("o1"), &["exceeds the stable step", "--substep"]);
    let mut ok = args.to_vec();
    ok.extend(["--substep", "--out", "o2"]);
    let o = eyeforge(&ok, d);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("o2/summary.json")).unwrap()).unwrap();
    let (stable, n) = (
        s["stable_dt_ms"].as_f64().unwrap(),
        s["substeps"].as_u64().unwrap(),
    );
    assert!(
        n > 1 && 50.0 / n as f64 <= stable,
        "{n} sub-steps, stable {stable}"
    );
    let disp = s["final_max_displacement_mm"].as_f64().unwrap();
    assert!(disp.is_finite() && disp > 0.0 && disp < 1.0, "{disp}");
}
