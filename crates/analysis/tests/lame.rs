//! The inflation solver against the Lamé thick-walled sphere (Timoshenko & Goodier, "Theory
//! of Elasticity", 3rd ed., §137): inner radius a, outer b, internal pressure p,
//! `u(ρ) = p a³ / (E (b³ − a³)) · ((1 − 2ν) ρ + (1 + ν) b³ / (2 ρ²))`.

use eyeforge_analysis::iop::{Elastic, Inflation};
mod common;

use common::{shell, shell2};

/// `ccx` when it runs; `None` (the test skips) unless `EYEFORGE_REQUIRE_CCX` is set.
fn ccx() -> Option<String> {
    let ccx = std::env::var("EYEFORGE_CCX").unwrap_or_else(|_| "ccx".into());
    let have = std::process::Command::new(&ccx).arg("-v").output().is_ok();
    if !have {
        assert!(
            std::env::var("EYEFORGE_REQUIRE_CCX").is_err(),
            "EYEFORGE_REQUIRE_CCX is set but `{ccx}` does not run"
        );
        eprintln!("skipped: no ccx");
        return None;
    }
    Some(ccx)
}

/// Runs `deck` through CalculiX in a temporary directory; the `.dat` file's text.
fn run_ccx(ccx: &str, deck: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("sphere.inp"), deck).unwrap();
    let out = std::process::Command::new(ccx)
        .args(["-i", "sphere"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ccx failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    std::fs::read_to_string(dir.path().join("sphere.dat")).unwrap()
}

fn lame(p: f64, a: f64, b: f64, m: Elastic, rho: f64) -> f64 {
    p * a.powi(3) / (m.e_mpa * (b.powi(3) - a.powi(3)))
        * ((1.0 - 2.0 * m.nu) * rho + (1.0 + m.nu) * b.powi(3) / (2.0 * rho * rho))
}

#[test]
fn inflation_matches_the_lame_sphere() {
    let (a, b) = (11.0, 12.0);
    let mat = Elastic {
        e_mpa: 3.0,
        nu: 0.47,
    };
    let mesh = shell(a, b, 0.4);
    let problem = Inflation::new(&mesh, |t| (t == "sclera").then_some(mat)).unwrap();
    assert!(problem.warnings.is_empty(), "{:?}", problem.warnings);
    let p = 0.002;
    // A closed cavity's pressure has no resultant.
    let fz = problem.resultant_z(p);
    assert!(
        fz.abs() < 1e-9 * p * std::f64::consts::PI * a * a,
        "Fz = {fz}"
    );
    let field = &problem.solve(&[p]).unwrap()[0];
    // The pole support adds a rigid shift along the axis: the Lamé field plus (0, c).
    let pz = mesh.nodes[problem.pole as usize][1];
    let c = -pz.signum() * lame(p, a, b, mat, b);
    let u_max = lame(p, a, b, mat, a);
    let mut worst: f64 = 0.0;
    let mut used = vec![false; mesh.nodes.len()];
    for e in problem.elements() {
        for &n in &e.nodes {
            used[n as usize] = true;
        }
    }
    for (n, x) in mesh.nodes.iter().enumerate().filter(|(n, _)| used[*n]) {
        let rho = x[0].hypot(x[1]);
        let ur = lame(p, a, b, mat, rho);
        let exact = [ur * x[0] / rho, ur * x[1] / rho + c];
        let u = field.u[n];
        worst = worst.max((u[0] - exact[0]).hypot(u[1] - exact[1]) / u_max);
    }
    eprintln!(
        "Lamé sphere: {} unknowns, largest displacement error {:.4} % of u(a)",
        field.unknowns,
        100.0 * worst
    );
    assert!(
        worst < 0.005,
        "largest error {:.4} % of u(a)",
        100.0 * worst
    );
    // The cavity grows by the inner wall's displacement over its area.
    let dv = problem.cavity_volume_change(&field.u);
    let exact_dv = 4.0 * std::f64::consts::PI * a * a * u_max;
    assert!(
        (dv - exact_dv).abs() < 0.005 * exact_dv,
        "ΔV {dv} against {exact_dv}"
    );
}

/// CalculiX solves the deck eyeforge writes for the same sphere, and agrees with the
/// built-in solver (run when `ccx` is installed; required with `EYEFORGE_REQUIRE_CCX=1`).
#[test]
fn calculix_agrees_on_the_lame_sphere() {
    let Some(ccx) = ccx() else { return };
    let (a, b) = (11.0, 12.0);
    let mat = Elastic {
        e_mpa: 3.0,
        nu: 0.47,
    };
    let mesh = shell(a, b, 0.8);
    let problem = Inflation::new(&mesh, |t| (t == "sclera").then_some(mat)).unwrap();
    let pressures = [15.0, 30.0];
    let own = problem
        .solve(&pressures.map(|p| p * eyeforge_analysis::iop::MMHG_MPA))
        .unwrap();
    let mut deck = Vec::new();
    eyeforge_analysis::calculix::write_inflation_deck(&problem.wall, &pressures, &mut deck)
        .unwrap();
    let dat = run_ccx(&ccx, &deck);
    let blocks = eyeforge_analysis::calculix::read_dat_displacements(&dat).unwrap();
    assert_eq!(blocks.len(), 2);
    for (field, block) in own.iter().zip(&blocks) {
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for &(id, u) in block {
            let o = field.u[id as usize - 1];
            scale = scale.max(o[0].hypot(o[1]));
            worst = worst.max((o[0] - u[0]).hypot(o[1] - u[1]));
        }
        eprintln!(
            "CalculiX against eyeforge at {} MPa: largest difference {:.4} % of the largest displacement",
            field.pressure_mpa,
            100.0 * worst / scale
        );
        assert!(worst < 0.01 * scale);
    }
}

/// The revolved sphere in quadratic wedges (C3D15 through the wall, collapsed-C3D20 pyramids
/// and C3D10 at the axis), solved by CalculiX: the equator's radial displacement is Lamé's.
#[test]
fn calculix_wedges_match_the_lame_sphere() {
    use eyeforge_analysis::iop::Wall;
    use eyeforge_mesh::mesh3::{revolve, Elements, Mesh3Options};
    use eyeforge_mesh::CellKind;
    let Some(ccx) = ccx() else { return };
    let (a, b) = (11.0, 12.0);
    let mat = Elastic {
        e_mpa: 3.0,
        nu: 0.47,
    };
    let m2 = shell2(a, b, 0.8);
    let opt = Mesh3Options {
        size: 1.5,
        order: 2,
        elements: Elements::Wedge,
        ..Default::default()
    };
    let mut mesh = revolve(&m2, &opt).unwrap();
    let sets = eyeforge_mesh::sets::analysis_sets(&mesh);
    mesh.boundaries.extend(sets);
    // The top of the sphere as the "apex", held on the axis: with the pole fixed and one
    // equator node held against turning, no rigid motion is left.
    let top = (0..mesh.nodes.len())
        .max_by(|&i, &j| mesh.nodes[i][2].total_cmp(&mesh.nodes[j][2]))
        .unwrap();
    mesh.boundaries.push(eyeforge_mesh::Boundary {
        name: "corneal_apex".into(),
        owner: "sclera".into(),
        other: eyeforge_mesh::sets::SET.into(),
        faces: Vec::new(),
        nodes: vec![top as u32],
    });
    let kinds: Vec<CellKind> = mesh.blocks.iter().map(|b| b.kind()).collect();
    assert!(kinds.contains(&CellKind::Wedge15) && kinds.contains(&CellKind::Pyr13));
    let wall = Wall::select(
        &mesh,
        &[CellKind::Wedge15, CellKind::Pyr13, CellKind::Tet10],
        |t| (t == "sclera").then_some(mat),
    )
    .unwrap();
    // Pressure on the whole inner sphere: quadrilaterals of the wedges and triangles of the
    // pyramids and tetrahedra at the poles.
    let quads = wall.loaded.iter().filter(|f| f.nodes.len() == 8).count();
    assert!(
        quads > 0 && quads < wall.loaded.len(),
        "{quads} of {}",
        wall.loaded.len()
    );
    let pressure = 15.0;
    let mut deck = Vec::new();
    eyeforge_analysis::calculix::write_inflation_deck(&wall, &[pressure], &mut deck).unwrap();
    let text = String::from_utf8(deck.clone()).unwrap();
    assert!(text.contains("TYPE=C3D15") && text.contains("TYPE=C3D20"));
    let dat = run_ccx(&ccx, &deck);
    let blocks = eyeforge_analysis::calculix::read_dat_displacements(&dat).unwrap();
    let p = pressure * eyeforge_analysis::iop::MMHG_MPA;
    let exact = lame(p, a, b, mat, b);
    let mut worst: f64 = 0.0;
    for &n in &wall.equator {
        let x = wall.x[n as usize];
        let r = x[0].hypot(x[1]);
        let u = blocks[0]
            .iter()
            .find(|(id, _)| *id == n + 1)
            .map(|(_, u)| u)
            .unwrap();
        let ur = (u[0] * x[0] + u[1] * x[1]) / r;
        worst = worst.max((ur - exact).abs() / exact);
    }
    eprintln!(
        "Lamé sphere in C3D15/C3D20/C3D10 ({} elements): equator u_r within {:.3} % of Lamé",
        wall.elements.len(),
        100.0 * worst
    );
    assert!(
        worst < 0.005,
        "equator u_r off Lamé by {:.3} %",
        100.0 * worst
    );
}

/// The neo-Hookean wall at finite strain: at a small pressure it is the linear solution; on a
/// soft sphere at 30 mmHg (strains near 7 %) it departs from it, and CalculiX's
/// `*HYPERELASTIC, NEO HOOKE` under `NLGEOM` on the same deck agrees with it.
#[test]
fn neo_hookean_inflation_is_linear_when_small_and_agrees_with_calculix() {
    use eyeforge_analysis::iop::Law;
    let (a, b) = (11.0, 12.0);
    let mat = Elastic {
        e_mpa: 0.3,
        nu: 0.45,
    };
    let mesh = shell(a, b, 0.8);
    let problem = Inflation::new(&mesh, |t| (t == "sclera").then_some(mat)).unwrap();
    let largest = |u: &[[f64; 2]]| u.iter().map(|v| v[0].hypot(v[1])).fold(0.0, f64::max);
    let diff = |x: &[[f64; 2]], y: &[[f64; 2]]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .fold(0.0, f64::max)
    };
    let small = 1e-6;
    let lin = &problem.solve(&[small]).unwrap()[0];
    let nh = &problem.solve_neo_hookean(&[small]).unwrap()[0];
    let d = diff(&lin.u, &nh.u) / largest(&lin.u);
    assert!(d < 1e-3, "small pressure: neo-Hookean off linear by {d}");
    let mmhg = [15.0, 30.0];
    let p = mmhg.map(|v| v * eyeforge_analysis::iop::MMHG_MPA);
    let lin = problem.solve(&p).unwrap();
    let nh = problem.solve_neo_hookean(&p).unwrap();
    let d = diff(&lin[1].u, &nh[1].u) / largest(&lin[1].u);
    eprintln!(
        "30 mmHg on E = 0.3 MPa: neo-Hookean differs from linear by {:.2} %",
        100.0 * d
    );
    assert!(d > 0.02, "no finite-strain effect: {d}");
    let Some(ccx) = ccx() else { return };
    let mut deck = Vec::new();
    eyeforge_analysis::calculix::write_inflation_deck_with(
        &problem.wall,
        &mmhg,
        Law::NeoHookean,
        &mut deck,
    )
    .unwrap();
    let text = String::from_utf8(deck.clone()).unwrap();
    assert!(text.contains("*HYPERELASTIC, NEO HOOKE") && text.contains("*STEP, NLGEOM"));
    let dat = run_ccx(&ccx, &deck);
    let blocks = eyeforge_analysis::calculix::read_dat_displacements(&dat).unwrap();
    assert_eq!(blocks.len(), 2);
    for (field, block) in nh.iter().zip(&blocks) {
        let mut worst: f64 = 0.0;
        for &(id, u) in block {
            let o = field.u[id as usize - 1];
            worst = worst.max((o[0] - u[0]).hypot(o[1] - u[1]));
        }
        let rel = worst / largest(&field.u);
        eprintln!(
            "CalculiX neo-Hookean against eyeforge at {:.5} MPa: {:.4} % of the largest displacement",
            field.pressure_mpa,
            100.0 * rel
        );
        assert!(rel < 0.01, "CalculiX differs by {:.3} %", 100.0 * rel);
    }
}
