//! `eyeforge analyze iop` end to end: the files, the physics a reader can check at a glance
//! (the apex moves forward, the globe grows, linear in the pressure, no load at the pole),
//! CalculiX on the same deck (when installed; required with `EYEFORGE_REQUIRE_CCX=1`), and
//! bad input (exit 2, one line, nothing written).

mod common;

use common::{assert_bad_input, eyeforge, navarro, stderr};

/// CalculiX's `ccx` (`EYEFORGE_CCX`, else on the path) when it runs; `None` otherwise, which
/// fails the test when `EYEFORGE_REQUIRE_CCX` is set.
fn ccx() -> Option<String> {
    let ccx = std::env::var("EYEFORGE_CCX").unwrap_or_else(|_| "ccx".into());
    let have = std::process::Command::new(&ccx).arg("-v").output().is_ok();
    assert!(
        have || std::env::var("EYEFORGE_REQUIRE_CCX").is_err(),
        "EYEFORGE_REQUIRE_CCX is set but `{ccx}` does not run"
    );
    have.then_some(ccx)
}

fn results(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("results.json")).unwrap()).unwrap()
}

#[test]
fn iop_inflation_of_a_schematic_eye() {
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "a",
            "--size",
            "0.5",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("a");
    for f in [
        "results.json",
        "displacement.vtu",
        "analysis.inp",
        "displacement.png",
        "cornea_profile.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let r = results(&out);
    let p = r["pressures"].as_array().unwrap();
    assert_eq!(p.len(), 2);
    let apex = |i: usize| p[i]["apex_uz_mm"].as_f64().unwrap();
    let equator = |i: usize| p[i]["equator_ur_mm"].as_f64().unwrap();
    // +z is posterior: the apex moves forward, the equator out, the cavity grows.
    assert!(apex(0) < 0.0 && equator(0) > 0.0);
    assert!(p[0]["cavity_volume_change_ul"].as_f64().unwrap() > 0.0);
    // Linear: 30 mmHg gives twice 15 mmHg.
    assert!((apex(1) / apex(0) - 2.0).abs() < 1e-9);
    // The loaded faces close the cavity: no axial resultant.
    assert!(r["relative_pressure_resultant"].as_f64().unwrap().abs() < 1e-9);
    let k = r["friedenwald_k_per_ul"].as_f64().unwrap();
    assert!(k > 0.0 && k.is_finite());
    for t in ["cornea", "sclera", "iris", "ciliary_body"] {
        assert!(
            r["materials"]
                .as_array()
                .unwrap()
                .iter()
                .any(|m| m["tissue"] == t),
            "{t} is not in the wall"
        );
    }
    let deck = std::fs::read_to_string(out.join("analysis.inp")).unwrap();
    for card in [
        "*ELEMENT, TYPE=CAX6",
        "*ELASTIC",
        "*STEP, NLGEOM=NO",
        "*DSLOAD",
    ] {
        assert!(deck.contains(card), "{card} missing from analysis.inp");
    }
    assert!(!deck.contains("*HYPERELASTIC"));

    // The 3D decks: a C3D10 deck and a complete FEBio 4.0 analysis.
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "d3",
            "--pressure",
            "15",
            "--deck-3d",
            "--size-3d",
            "3",
            "--layers-3d",
            "1",
            "--segments-3d",
            "12",
            "-q",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let inp = std::fs::read_to_string(dir.path().join("d3/analysis3d.inp")).unwrap();
    assert!(inp.contains("*ELEMENT, TYPE=C3D10") && inp.contains("POSTERIOR_POLE, 1, 3"));
    let feb = std::fs::read_to_string(dir.path().join("d3/analysis.feb")).unwrap();
    let mut at = 0;
    for section in [
        "<Control>",
        "<Material>",
        "<Mesh>",
        "<MeshDomains>",
        "<Boundary>",
        "<Loads>",
        "<LoadData>",
        "<Output>",
        "</febio_spec>",
    ] {
        let i = feb[at..]
            .find(section)
            .unwrap_or_else(|| panic!("{section} missing or out of order"));
        at += i;
    }
    assert!(
        feb.contains("type=\"isotropic elastic\"") && feb.contains("<Surface name=\"wetted\">")
    );
    assert!(feb.contains("<surface_load name=\"pressure\" type=\"pressure\" surface=\"wetted\">"));
    let vtu = std::fs::read_to_string(out.join("displacement.vtu")).unwrap();
    assert!(vtu.contains("Name=\"displacement_mm\"") && vtu.contains("Name=\"von_mises_kPa\""));

    // Halving the element size moves the apex by less than 1 %: the default mesh is
    // converged for the read-outs.
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "fine",
            "--size",
            "0.25",
            "-q",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let fine = results(&dir.path().join("fine"));
    let fa = fine["pressures"][0]["apex_uz_mm"].as_f64().unwrap();
    let fe = fine["pressures"][0]["equator_ur_mm"].as_f64().unwrap();
    assert!(
        (apex(0) - fa).abs() < 0.01 * fa.abs(),
        "{} against {fa}",
        apex(0)
    );
    assert!(
        (equator(0) - fe).abs() < 0.01 * fe.abs(),
        "{} against {fe}",
        equator(0)
    );
}

#[test]
fn calculix_solves_the_same_deck() {
    let Some(ccx) = ccx() else {
        eprintln!("skipped: no ccx");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    // A coarse 2D case (1 mm quadratic triangles), and the 3D deck on a coarse uniform
    // revolution (3 mm, 12 segments, one layer: about 16 000 C3D10).
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "c",
            "--size",
            "1",
            "--solver",
            "calculix",
            "--ccx",
            &ccx,
            "--pressure",
            "15",
            "--deck-3d",
            "--size-3d",
            "3",
            "--layers-3d",
            "1",
            "--segments-3d",
            "12",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r = results(&dir.path().join("c"));
    let c = &r["calculix"];
    let apex = c["apex_relative_difference"].as_f64().unwrap();
    let equator = c["equator_relative_difference"].as_f64().unwrap();
    assert!(apex < 0.01, "apex differs by {:.3} %", 100.0 * apex);
    assert!(
        equator < 0.01,
        "equator differs by {:.3} %",
        100.0 * equator
    );
    assert!(c["field_relative_difference"].as_f64().unwrap() < 0.01);
    assert!(dir.path().join("c/calculix/analysis.dat").is_file());
    // The 3D deck runs as written and gives the axisymmetric answer.
    let c3 = &r["calculix_3d"];
    let apex = c3["apex_relative_difference"].as_f64().unwrap();
    let equator = c3["equator_relative_difference"].as_f64().unwrap();
    assert!(apex < 0.03, "3D apex differs by {:.2} %", 100.0 * apex);
    assert!(
        equator < 0.03,
        "3D equator differs by {:.2} %",
        100.0 * equator
    );
    // The same in quadratic wedges (C3D15, collapsed-C3D20 pyramids and C3D10 at the axis).
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "w",
            "--solver",
            "calculix",
            "--ccx",
            &ccx,
            "--pressure",
            "15",
            "--deck-3d",
            "--elements-3d",
            "wedge",
            "--size-3d",
            "3",
            "--layers-3d",
            "1",
            "--segments-3d",
            "12",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let deck = std::fs::read_to_string(dir.path().join("w/analysis3d.inp")).unwrap();
    assert!(deck.contains("TYPE=C3D15") && deck.contains("TYPE=C3D20"));
    let feb = std::fs::read_to_string(dir.path().join("w/analysis.feb")).unwrap();
    assert!(feb.contains("type=\"penta15\"") && feb.contains("<quad8"));
    let c3 = &results(&dir.path().join("w"))["calculix_3d"];
    let apex = c3["apex_relative_difference"].as_f64().unwrap();
    let equator = c3["equator_relative_difference"].as_f64().unwrap();
    eprintln!(
        "C3D15 deck against the axisymmetric solution: apex {:.3} %, equator {:.3} %",
        100.0 * apex,
        100.0 * equator
    );
    assert!(apex < 0.03, "wedge apex differs by {:.2} %", 100.0 * apex);
    assert!(
        equator < 0.03,
        "wedge equator differs by {:.2} %",
        100.0 * equator
    );
}

/// `--material neo-hookean`: the eye's wall at finite strain. Navarro's soft, thin cornea
/// stretches by several percent at 15–30 mmHg, so the neo-Hookean wall gives way more than the
/// linear one and more than in proportion to the pressure (a neo-Hookean membrane softens
/// before its limit point). Its decks are hyperelastic with NLGEOM, and CalculiX solves the
/// same 2D deck to within 0.1 % at 1.5 and 3 mmHg (when installed). Above about 4 mmHg on this
/// eye CalculiX's increments stop converging ("too many cutbacks"), while eyeforge's Newton
/// iteration with the follower pressure's load stiffness converges at 15 and 30 mmHg.
#[test]
fn neo_hookean_inflation_of_a_schematic_eye() {
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    let ccx = ccx();
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            out,
            "--size",
            "1",
            "-q",
        ];
        args.extend_from_slice(extra);
        let o = eyeforge(&args, dir.path());
        assert!(o.status.success(), "{}", stderr(&o));
        results(&dir.path().join(out))
    };
    let lin = run("lin", &[]);
    let mut extra = vec!["--material", "neo-hookean", "--deck-3d", "--size-3d", "3"];
    extra.extend(["--layers-3d", "1", "--segments-3d", "12"]);
    let nh = run("nh", &extra);
    assert!(nh["problem"].as_str().unwrap().contains("neo-Hookean"));
    let apex = |r: &serde_json::Value, i: usize| r["pressures"][i]["apex_uz_mm"].as_f64().unwrap();
    let softer = apex(&nh, 0) / apex(&lin, 0);
    eprintln!(
        "Navarro at 15 mmHg: neo-Hookean apex {:.4} mm, linear {:.4} mm ({:+.1} %); 30/15 mmHg ratio {:.3}",
        apex(&nh, 0),
        apex(&lin, 0),
        100.0 * (softer - 1.0),
        apex(&nh, 1) / apex(&nh, 0)
    );
    assert!(
        softer > 1.01 && softer < 1.5,
        "neo-Hookean/linear apex {softer}"
    );
    assert!(apex(&nh, 1) / apex(&nh, 0) > 2.01);
    let deck = std::fs::read_to_string(dir.path().join("nh/analysis.inp")).unwrap();
    assert!(deck.contains("*HYPERELASTIC, NEO HOOKE") && deck.contains("*STEP, NLGEOM,"));
    assert!(!deck.contains("*ELASTIC\n"));
    let feb = std::fs::read_to_string(dir.path().join("nh/analysis.feb")).unwrap();
    assert!(feb.contains("type=\"neo-Hookean\""));
    if let Some(ccx) = &ccx {
        let low = run(
            "low",
            &[
                "--material",
                "neo-hookean",
                "--pressure",
                "1.5,3",
                "--solver",
                "calculix",
                "--ccx",
                ccx,
            ],
        );
        let c = &low["calculix"];
        for k in ["apex_relative_difference", "equator_relative_difference"] {
            let v = c[k].as_f64().unwrap();
            eprintln!(
                "neo-Hookean at 1.5 and 3 mmHg, CalculiX against eyeforge: {k} {:.4} %",
                100.0 * v
            );
            assert!(v < 0.001, "{k} {:.3} %", 100.0 * v);
        }
    }
}

/// The last step of an FEBio log file's node data (`id ux uy uz` per line).
fn febio_last_step(text: &str) -> Vec<[f64; 3]> {
    let block = text.rsplit("*Data").next().unwrap_or("");
    block
        .lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .filter_map(|x| x.parse().ok())
                .collect();
            (v.len() == 4).then(|| [v[1], v[2], v[3]])
        })
        .collect()
}

/// FEBio solves the `.feb` as written, and its corneal apex and equator agree with
/// eyeforge's axisymmetric neo-Hookean solution at 15 mmHg. FEBio is not a Debian package,
/// so this runs only where `EYEFORGE_FEBIO` names its `febio4` (CI does not build it).
#[test]
fn febio_solves_the_written_analysis() {
    let Ok(febio) = std::env::var("EYEFORGE_FEBIO") else {
        eprintln!("skipped: set EYEFORGE_FEBIO to FEBio's febio4 to run the .feb");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "nh",
            "--size",
            "1",
            "--material",
            "neo-hookean",
            "--deck-3d",
            "--size-3d",
            "3",
            "--layers-3d",
            "1",
            "--segments-3d",
            "12",
            "-q",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("nh");
    let run = std::process::Command::new(&febio)
        .args(["-i", "analysis.feb", "-silent"])
        .current_dir(&out)
        .output()
        .unwrap_or_else(|e| panic!("{febio}: {e}"));
    let log = std::fs::read_to_string(out.join("analysis.log")).unwrap_or_default();
    assert!(
        log.contains("N O R M A L   T E R M I N A T I O N"),
        "FEBio did not finish ({}): {}",
        run.status,
        &log[log.len().saturating_sub(2000)..]
    );
    let r = results(&out);
    let apex_ax = r["pressures"][0]["apex_uz_mm"].as_f64().unwrap();
    let eq_ax = r["pressures"][0]["equator_ur_mm"].as_f64().unwrap();
    let apex = febio_last_step(&std::fs::read_to_string(out.join("corneal_apex.txt")).unwrap());
    let eq = febio_last_step(&std::fs::read_to_string(out.join("equator.txt")).unwrap());
    assert!(!apex.is_empty() && !eq.is_empty());
    let mut radial: Vec<f64> = eq.iter().map(|u| u[0].hypot(u[1])).collect();
    radial.sort_by(f64::total_cmp);
    let (a, e) = (apex[0][2], radial[radial.len() / 2]);
    let (da, de) = ((a / apex_ax - 1.0).abs(), (e / eq_ax - 1.0).abs());
    eprintln!(
        "FEBio neo-Hookean at 15 mmHg: apex u_z {a:.5} mm (eyeforge axisymmetric {apex_ax:.5}, {:.2} %), equator u_r {e:.5} mm ({eq_ax:.5}, {:.2} %)",
        100.0 * da,
        100.0 * de
    );
    assert!(da < 0.03 && de < 0.03, "apex {da}, equator {de}");
}

#[test]
fn bad_analysis_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    let out = dir.path().join("x");
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "x",
            "--pressure",
            "15,-3",
        ],
        dir.path(),
    );
    assert_bad_input(&o, &out, &["--pressure", "-3"]);
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "x",
            "--pressure",
            "900",
        ],
        dir.path(),
    );
    assert_bad_input(&o, &out, &["--pressure", "900"]);
    let o = eyeforge(
        &["analyze", "iop", "missing.json", "--out", "x"],
        dir.path(),
    );
    assert_bad_input(&o, &out, &["missing.json"]);
    std::fs::write(dir.path().join("junk.json"), "{\"tissues\": 3}").unwrap();
    let o = eyeforge(&["analyze", "iop", "junk.json", "--out", "x"], dir.path());
    assert_bad_input(&o, &out, &["junk.json"]);
    let o = eyeforge(
        &[
            "analyze",
            "iop",
            "nav/model.json",
            "--out",
            "x",
            "--solver",
            "calculix",
            "--ccx",
            "/no/such/ccx",
        ],
        dir.path(),
    );
    assert_bad_input(&o, &out, &["/no/such/ccx", "calculix-ccx"]);
    // An output directory the user made is not replaced.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("NOTES.txt"), "mine").unwrap();
    let o = eyeforge(
        &["analyze", "iop", "nav/model.json", "--out", "x"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("NOTES.txt")).unwrap(),
        "mine"
    );
}

/// Ng & Ooi's bioheat benchmark on a schematic eye: the corneal centre within 0.5 K of
/// their 34.48 °C (3D), the trends with the published signs, the planar section against
/// their planar model, CalculiX on the same deck.
#[test]
fn bioheat_of_a_schematic_eye() {
    let dir = tempfile::tempdir().unwrap();
    navarro(dir.path(), "nav");
    let ccx = ccx();
    let have_ccx = ccx.is_some();
    let ccx = ccx.unwrap_or_else(|| "ccx".into());
    let solver = if have_ccx { "calculix" } else { "eyeforge" };
    let o = eyeforge(
        &[
            "analyze",
            "heat",
            "nav/model.json",
            "--out",
            "h",
            "--size",
            "1",
            "--solver",
            solver,
            "--ccx",
            &ccx,
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("h");
    for f in [
        "results.json",
        "temperature.vtu",
        "analysis.inp",
        "temperature.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let r = results(&out);
    let t = r["corneal_centre_c"].as_f64().unwrap();
    assert!((t - 34.48).abs() < 0.5, "corneal centre {t} °C");
    // The cornea is the coldest point, the posterior pole near the blood.
    let pole = r["posterior_pole_c"].as_f64().unwrap();
    assert!(t < r["anterior_cornea_mean_c"].as_f64().unwrap() && pole > 36.0 && pole < 37.0);
    // What the eye gains from the blood it loses at the cornea.
    let gain = -r["heat_out_w"]["outer_sclera"].as_f64().unwrap();
    let loss = r["heat_out_w"]["anterior_cornea"].as_f64().unwrap();
    assert!(
        (gain - loss).abs() < 1e-6 * loss,
        "{gain} W in, {loss} W out"
    );
    for tr in r["trends"].as_array().unwrap() {
        let (c, p) = (
            tr["computed"].as_f64().unwrap(),
            tr["published"].as_f64().unwrap(),
        );
        assert!(c * p > 0.0, "{}: {c} against {p}", tr["change"]);
        assert!(
            tr["relative_difference"].as_f64().unwrap().abs() < 0.3,
            "{}: {c} against {p}",
            tr["change"]
        );
    }
    // Solved as a planar section, Ng & Ooi 2006's own setting, the published trends hold
    // within 20 % and the corneal centre is within 0.5 K of their 33.64 °C.
    let pl = &r["planar_section"];
    let tp = pl["corneal_centre_c"].as_f64().unwrap();
    assert!((tp - 33.64).abs() < 0.5, "planar corneal centre {tp} °C");
    for tr in pl["trends"].as_array().unwrap() {
        assert!(
            tr["relative_difference"].as_f64().unwrap().abs() < 0.2,
            "planar {}: {} against {}",
            tr["change"],
            tr["computed"],
            tr["published"]
        );
    }
    let deck = std::fs::read_to_string(out.join("analysis.inp")).unwrap();
    for card in [
        "*HEAT TRANSFER, STEADY STATE",
        "*FILM",
        "*RADIATE",
        "*DFLUX",
        "*CONDUCTIVITY",
    ] {
        assert!(deck.contains(card), "{card} missing from analysis.inp");
    }
    if have_ccx {
        let c = &r["calculix"];
        assert!(c["max_difference_k"].as_f64().unwrap() < 0.01, "{c}");
    }
    let o = eyeforge(
        &[
            "analyze",
            "heat",
            "nav/model.json",
            "--out",
            "x",
            "--emissivity",
            "2",
        ],
        dir.path(),
    );
    assert_bad_input(&o, &dir.path().join("x"), &["--emissivity", "2"]);
    let o = eyeforge(
        &[
            "analyze",
            "heat",
            "nav/model.json",
            "--out",
            "x",
            "--h-ambient",
            "0",
            "--h-blood",
            "0",
            "--emissivity",
            "0",
        ],
        dir.path(),
    );
    assert_bad_input(&o, &dir.path().join("x"), &["no steady temperature"]);
}
