//! `eyeforge mesh` end to end: a good run, and bad input (exit 2, one line naming the file
//! or option, nothing written).

mod common;

use std::path::Path;

use common::{assert_bad_input, eyeforge, stderr};

fn model(dir: &Path) -> serde_json::Value {
    let o = eyeforge(
        &["schematic", "--model", "navarro", "--out", "nav", "-q"],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&std::fs::read(dir.join("nav/model.json")).unwrap()).unwrap()
}

#[test]
fn mesh_writes_every_format_and_the_report() {
    let dir = tempfile::tempdir().unwrap();
    model(dir.path());
    let o = eyeforge(
        &[
            "mesh",
            "nav/model.json",
            "--out",
            "m",
            "--size",
            "1.5",
            "--tissue-size",
            "lens=0.5",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for t in [
        "cornea",
        "sclera",
        "iris",
        "ciliary_body",
        "lens",
        "aqueous",
        "vitreous",
        "all",
    ] {
        assert!(text.contains(t), "{t} missing from the table:\n{text}");
    }
    for f in [
        "mesh.msh",
        "mesh.vtu",
        "mesh.inp",
        "mesh.feb",
        "quality.json",
    ] {
        assert!(dir.path().join("m").join(f).is_file(), "{f}");
    }
    let q: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m/quality.json")).unwrap()).unwrap();
    let tissues = q["report"]["tissues"].as_array().unwrap();
    assert_eq!(tissues.len(), 7);
    for t in tissues {
        assert_eq!(t["inverted"], 0);
        assert!(t["volume_error"].as_f64().unwrap().abs() < 0.01, "{t}");
    }
    // 2D axisymmetric: no feb by default.
    let o = eyeforge(
        &[
            "mesh",
            "nav/model.json",
            "--out",
            "a",
            "--dim",
            "2",
            "--order",
            "2",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("a/mesh.inp").is_file() && !dir.path().join("a/mesh.feb").exists());
    let inp = std::fs::read_to_string(dir.path().join("a/mesh.inp")).unwrap();
    assert!(
        inp.contains("TYPE=CAX6") && inp.contains("*SURFACE, TYPE=ELEMENT, NAME=anterior_cornea")
    );
}

#[test]
fn bad_mesh_inputs_exit_2_with_one_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = model(d);
    let out = d.join("out");
    let run = |args: &[&str]| {
        let mut a = vec!["mesh"];
        a.extend_from_slice(args);
        eyeforge(&a, d)
    };
    // Not JSON / not a model.
    std::fs::write(d.join("bad.json"), "{ not json").unwrap();
    assert_bad_input(
        &run(&["bad.json", "--out", "out"]),
        &out,
        &["bad.json", "model.json"],
    );
    std::fs::write(d.join("other.json"), "{\"a\": 1}").unwrap();
    assert_bad_input(&run(&["other.json", "--out", "out"]), &out, &["other.json"]);
    // A region that is not the one its chains bound (edited by hand): the mesh would ignore it.
    let mut x = m.clone();
    for t in x["tissues"].as_array_mut().unwrap() {
        if t["name"] == "lens" {
            for p in t["region"].as_array_mut().unwrap() {
                let r = p[0].as_f64().unwrap();
                p[0] = serde_json::json!(r * 1.1);
            }
        }
    }
    std::fs::write(d.join("region.json"), serde_json::to_vec(&x).unwrap()).unwrap();
    assert_bad_input(
        &run(&["region.json", "--out", "out"]),
        &out,
        &[
            "region.json",
            "tissue `lens`",
            "not the region its chains bound",
        ],
    );
    // A model in other units.
    let mut x = m.clone();
    x["units"] = serde_json::json!("inch");
    std::fs::write(d.join("inch.json"), serde_json::to_vec(&x).unwrap()).unwrap();
    assert_bad_input(
        &run(&["inch.json", "--out", "out"]),
        &out,
        &["inch.json", "units = \"inch\"", "millimetres"],
    );
    let o = eyeforge(&["simulate", "inch.json", "--out", "out"], d);
    assert_bad_input(&o, &out, &["inch.json", "units = \"inch\""]);
    // Missing file.
    assert_bad_input(
        &run(&["missing.json", "--out", "out"]),
        &out,
        &["missing.json"],
    );
    // A tissue missing.
    let mut x = m.clone();
    x["tissues"]
        .as_array_mut()
        .unwrap()
        .retain(|t| t["name"] != "lens");
    std::fs::write(d.join("nolens.json"), serde_json::to_vec(&x).unwrap()).unwrap();
    assert_bad_input(
        &run(&["nolens.json", "--out", "out"]),
        &out,
        &["nolens.json", "lens"],
    );
    // An open region: the last sample of a lens chain moved.
    let mut x = m.clone();
    let chains = x["chains"].as_array_mut().unwrap();
    let c = chains
        .iter_mut()
        .find(|c| c["left"] == "lens" || c["right"] == "lens")
        .unwrap();
    let s = c["samples"].as_array_mut().unwrap();
    let last = s.len() - 1;
    let z = s[last][1].as_f64().unwrap();
    s[last][1] = serde_json::json!(z + 0.3);
    std::fs::write(d.join("open.json"), serde_json::to_vec(&x).unwrap()).unwrap();
    assert_bad_input(&run(&["open.json", "--out", "out"]), &out, &["open.json"]);
    // Overlapping regions: a lens/aqueous sample pulled into the cornea.
    let mut x = m.clone();
    let chains = x["chains"].as_array_mut().unwrap();
    let c = chains
        .iter_mut()
        .find(|c| {
            (c["left"] == "lens" && c["right"] == "aqueous")
                || (c["left"] == "aqueous" && c["right"] == "lens")
        })
        .unwrap();
    let s = c["samples"].as_array_mut().unwrap();
    let k = s.len() / 2;
    let z = s[k][1].as_f64().unwrap();
    s[k][1] = serde_json::json!(z - 3.5);
    std::fs::write(d.join("overlap.json"), serde_json::to_vec(&x).unwrap()).unwrap();
    assert_bad_input(
        &run(&["overlap.json", "--out", "out"]),
        &out,
        &["overlap.json", "overlap"],
    );
    // Options.
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--size", "0"]),
        &out,
        &["--size"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--size=-1"]),
        &out,
        &["--size"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--size", "0.01"]),
        &out,
        &["nav/model.json", "--max-elements"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--max-elements", "1000"]),
        &out,
        &["limit 1000"],
    );
    // Far below the model's scale: refused before the boundary is sampled (it ran out of
    // memory), in 2D and 3D.
    for dim in ["2", "3"] {
        assert_bad_input(
            &run(&[
                "nav/model.json",
                "--out",
                "out",
                "--dim",
                dim,
                "--formats",
                "msh",
                "--size",
                "1e-7",
            ]),
            &out,
            &["nav/model.json", "at least", "--size"],
        );
    }
    assert_bad_input(
        &run(&[
            "nav/model.json",
            "--out",
            "out",
            "--tissue-size",
            "retina=0.2",
        ]),
        &out,
        &["retina"],
    );
    assert_bad_input(
        &run(&[
            "nav/model.json",
            "--out",
            "out",
            "--dim",
            "2",
            "--formats",
            "feb",
        ]),
        &out,
        &["feb"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--formats", "stl"]),
        &out,
        &["stl"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--sector", "400"]),
        &out,
        &["--sector"],
    );
    assert_bad_input(
        &run(&[
            "nav/model.json",
            "--out",
            "out",
            "--order",
            "3",
            "--elements",
            "wedge",
        ]),
        &out,
        &["--order", "1 or 2"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--min-angle", "40"]),
        &out,
        &["--min-angle"],
    );
    // Gmsh: not installed (a clear message saying how to install it), and options it
    // cannot honour.
    assert_bad_input(
        &run(&[
            "nav/model.json",
            "--out",
            "out",
            "--mesher",
            "gmsh",
            "--gmsh",
            "/nonexistent/gmsh",
        ]),
        &out,
        &["gmsh", "pip install gmsh", "apt install gmsh"],
    );
    assert_bad_input(
        &run(&[
            "nav/model.json",
            "--out",
            "out",
            "--mesher",
            "gmsh",
            "--dim",
            "2",
        ]),
        &out,
        &["--mesher gmsh"],
    );
    assert_bad_input(
        &run(&["nav/model.json", "--out", "out", "--gmsh-timeout", "0"]),
        &out,
        &["--gmsh-timeout"],
    );
    // A gmsh that runs but fails: exit 2, naming the model and the program (not the staging
    // directory, which is gone).
    #[cfg(unix)]
    {
        let o = run(&[
            "nav/model.json",
            "--out",
            "out",
            "--size",
            "1",
            "--mesher",
            "gmsh",
            "--gmsh",
            "/bin/false",
        ]);
        assert_bad_input(
            &o,
            &out,
            &["nav/model.json", "gmsh /bin/false failed", "exit status: 1"],
        );
        assert!(!stderr(&o).contains(".tmp-"), "{}", stderr(&o));
    }
    // An output directory under a regular file.
    std::fs::write(d.join("afile"), "x").unwrap();
    let o = run(&["nav/model.json", "--out", "afile/sub", "--size", "1"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(
        e.contains("afile/sub: afile is a file, not a directory"),
        "{e}"
    );
    assert_eq!(std::fs::read(d.join("afile")).unwrap(), b"x");
}

/// The STEP export of the mesh command: one solid per tissue, named, exact B-spline
/// surfaces of revolution (the volumes are checked in OpenCASCADE by the interop tests).
#[test]
fn mesh_writes_the_step_model_and_the_geo_script() {
    let dir = tempfile::tempdir().unwrap();
    model(dir.path());
    let o = eyeforge(
        &[
            "mesh",
            "nav/model.json",
            "--out",
            "s",
            "--size",
            "2",
            "--formats",
            "step,geo",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let step = std::fs::read_to_string(dir.path().join("s/model.step")).unwrap();
    assert!(step.starts_with("ISO-10303-21;"));
    assert!(
        step.contains("AUTOMOTIVE_DESIGN") || step.contains("AP214"),
        "schema"
    );
    assert_eq!(step.matches("MANIFOLD_SOLID_BREP").count(), 7);
    assert!(step.contains("B_SPLINE_CURVE_WITH_KNOTS"));
    for t in [
        "cornea",
        "sclera",
        "iris",
        "ciliary_body",
        "lens",
        "aqueous",
        "vitreous",
    ] {
        assert!(
            step.contains(&format!("'{t}'")),
            "{t} not named in the STEP file"
        );
    }
    let geo = std::fs::read_to_string(dir.path().join("s/mesh.geo")).unwrap();
    assert!(geo.contains("SetFactory(\"OpenCASCADE\")") && geo.contains("BooleanFragments"));
    assert!(
        geo.contains("Physical Volume(\"lens\""),
        "{}",
        &geo[..geo.len().min(400)]
    );
    assert!(!dir.path().join("s/mesh.msh").exists());
}
