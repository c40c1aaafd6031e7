//! The force terms: every load ramps in time, pressure and the volume term, and the
//! material's springs (Young's modulus rule, bending).

use eyeforge_core::Vector3 as V3;
use eyeforge_sim::{IntegratorKind, LoadSpec, Loads, Material, Region, Simulator, SpringSystem};

use crate::support::{lens420, opts};

fn volume(x: &[V3], tris: &[[u32; 3]]) -> f64 {
    tris.iter()
        .map(|t| x[t[0] as usize].dot(&x[t[1] as usize].cross(&x[t[2] as usize])))
        .sum::<f64>()
        / 6.0
}

fn all_vertices() -> Region {
    Region {
        sphere: Some(eyeforge_sim::loads::Ball {
            center: [0.0, 0.0, 0.0],
            radius_mm: 1e3,
        }),
        ..Region::default()
    }
}

#[test]
fn every_load_ramps_in_time() {
    // Pull, pressure and gravity: the external force scales with s(t) = clamp((t − start) /
    // ramp, 0, 1); a drag's vertices follow s(t) × displacement.
    let sys = SpringSystem::from_surface(&lens420(), &Material::default()).unwrap();
    let (start, ramp) = (2.0, 4.0);
    let kinds = [
        LoadSpec::Pull {
            region: Region {
                anterior_pole: Some(true),
                ..Region::default()
            },
            force_n: [0.0, 0.0, -1e-4],
            start_ms: start,
            ramp_ms: ramp,
        },
        LoadSpec::Pressure {
            region: Region {
                anterior_cap_mm: Some(1.0),
                ..Region::default()
            },
            pressure_kpa: 0.1,
            start_ms: start,
            ramp_ms: ramp,
        },
        LoadSpec::Gravity {
            acceleration_m_s2: [0.0, 0.0, 9.81],
            start_ms: start,
            ramp_ms: ramp,
        },
    ];
    for spec in kinds {
        let loads = Loads::resolve(std::slice::from_ref(&spec), &sys).unwrap();
        let force = |t: f64| {
            let mut f = vec![V3::zeros(); sys.len()];
            loads.add_forces(&sys, &sys.rest, t, &mut f);
            f
        };
        let full = force(start + ramp);
        let norm = full.iter().map(|v| v.norm()).sum::<f64>();
        assert!(norm > 0.0, "{spec:?}");
        for (t, s) in [
            (0.0, 0.0),
            (start, 0.0),
            (start + 1.0, 0.25),
            (start + 3.0, 0.75),
            (50.0, 1.0),
        ] {
            let f = force(t);
            let err: f64 = f.iter().zip(&full).map(|(a, b)| (a - b * s).norm()).sum();
            assert!(err <= 1e-12 * norm, "{spec:?} at t = {t}: {err}");
        }
    }
    // Drag: the dragged vertex is at rest + s(t) d at the end of every step.
    let d = [0.0, 0.0, -0.2];
    let specs = [
        LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(0.2),
                ..Region::default()
            },
        },
        LoadSpec::Drag {
            region: Region {
                anterior_pole: Some(true),
                ..Region::default()
            },
            displacement_mm: d,
            start_ms: start,
            ramp_ms: ramp,
        },
    ];
    let loads = Loads::resolve(&specs, &sys).unwrap();
    let pole = loads.drags[0].vertices[0] as usize;
    let rest = sys.rest[pole];
    for integ in [IntegratorKind::Implicit, IntegratorKind::Verlet] {
        let mut o = opts(integ, 0.5);
        o.substep = true;
        let mut sim = Simulator::new(sys.clone(), loads.clone(), o).unwrap();
        for _ in 0..16 {
            sim.step().unwrap();
            let s = ((sim.time() - start) / ramp).clamp(0.0, 1.0);
            let want = rest + V3::from(d) * s;
            assert!(
                (sim.positions()[pole] - want).norm() < 1e-12,
                "{integ:?} t = {}",
                sim.time()
            );
        }
    }
}

#[test]
fn pressure_on_a_closed_surface_presses_in_with_no_net_force() {
    let sys = SpringSystem::from_surface(&lens420(), &Material::default()).unwrap();
    let spec = LoadSpec::Pressure {
        region: all_vertices(),
        pressure_kpa: 0.5,
        start_ms: 0.0,
        ramp_ms: 0.0,
    };
    let loads = Loads::resolve(&[spec], &sys).unwrap();
    assert_eq!(loads.pressures[0].triangles.len(), sys.triangles.len());
    let mut f = vec![V3::zeros(); sys.len()];
    loads.add_forces(&sys, &sys.rest, 0.0, &mut f);
    let net: V3 = f.iter().sum();
    let total: f64 = f.iter().map(|v| v.norm()).sum();
    assert!(net.norm() < 1e-12 * total, "net force {net:?}");
    // The virtual work of a uniform inflation δx = ε x is −p ε 3V (pressure pushes inward).
    let c = sys.rest.iter().sum::<V3>() / sys.len() as f64;
    let work: f64 = f.iter().zip(&sys.rest).map(|(f, x)| f.dot(&(x - c))).sum();
    let v = volume(&sys.rest, &sys.triangles);
    let expect = -0.5e-3 * 3.0 * v;
    assert!(
        (work - expect).abs() < 1e-9 * expect.abs(),
        "{work} vs {expect}"
    );
}

#[test]
fn volume_term_resists_uniform_pressure() {
    // A closed spring network held at its equator under a uniform 0.1 kPa squeeze, run to rest:
    // with the volume term (K = E / (3 (1 − 2ν)) = 3.33 kPa) the volume strain is p / K;
    // without it, the surface caves in (a closed spring network alone does not keep volume).
    let p_kpa = 0.1;
    let fine = lens420();
    let mut strain = Vec::new();
    for bulk in [None, Some(0.0)] {
        let mat = Material {
            bulk_modulus_kpa: bulk,
            particle_damping_per_ms: 0.05,
            ..Material::default()
        };
        let sys = SpringSystem::from_surface(&fine, &mat).unwrap();
        assert_eq!(sys.volume.is_some(), bulk.is_none());
        let specs = [
            LoadSpec::Fix {
                region: Region {
                    equator_band_mm: Some(0.2),
                    ..Region::default()
                },
            },
            LoadSpec::Pressure {
                region: all_vertices(),
                pressure_kpa: p_kpa,
                start_ms: 0.0,
                ramp_ms: 0.0,
            },
        ];
        let loads = Loads::resolve(&specs, &sys).unwrap();
        let v0 = volume(&sys.rest, &sys.triangles);
        // Implicit Euler with particle damping, run to rest.
        let mut im =
            Simulator::new(sys.clone(), loads, opts(IntegratorKind::Implicit, 2.0)).unwrap();
        for _ in 0..1000 {
            im.step().unwrap();
        }
        assert!(im.energies().kinetic < 1e-6 * im.energies().elastic.max(1e-30));
        let v1 = volume(im.positions(), &sys.triangles);
        strain.push((v0 - v1) / v0);
    }
    let k_kpa = Material::default().bulk_modulus_mpa() * 1e3;
    let (with, without) = (strain[0], strain[1]);
    eprintln!(
        "volume strain under {p_kpa} kPa: {with:.4e} with the volume term (p/K = {:.4e}), {without:.3e} without",
        p_kpa / k_kpa
    );
    // With the term: ΔV/V₀ = p/K of E_V = ½ K (V − V₀)²/V₀ (the held lens loses volume by
    // flattening, which the edge springs hardly resist), to within 5%.
    assert!(
        (with - p_kpa / k_kpa).abs() < 0.05 * p_kpa / k_kpa,
        "with the volume term: {with}"
    );
    // Without it the spring network caves in.
    assert!(without > 10.0 * with, "without {without} vs with {with}");
}

#[test]
fn youngs_modulus_rule_and_bending_springs() {
    // k_e = E Σ V_t / L_e² over the two coned tetrahedra of the edge: Σ k_e L_e² = E Σ_e Σ V_t
    // = 3 E V (each tetrahedron is counted by its three surface edges) for a star-shaped
    // closed surface; for an open shell of thickness t the prisms give 3 E A t.
    let lens = lens420();
    let e_kpa = 2.0;
    let mat = Material {
        stiffness: eyeforge_sim::Stiffness::YoungsModulusKpa(e_kpa),
        bending_ratio: 0.25,
        ..Material::default()
    };
    let sys = SpringSystem::from_surface(&lens, &mat).unwrap();
    let sum: f64 = sys.springs[..sys.structural]
        .iter()
        .map(|s| s.k * s.rest * s.rest)
        .sum();
    let expect = 3.0 * e_kpa * 1e-3 * lens.volume();
    assert!((sum - expect).abs() < 1e-9 * expect, "{sum} vs {expect}");
    // One bending spring per edge (each edge of a closed surface has two triangles), k = ratio ×
    // that edge's k; none without the ratio.
    assert_eq!(sys.springs.len(), 2 * sys.structural);
    let kmax = |r: std::ops::Range<usize>| sys.springs[r].iter().map(|s| s.k).fold(0.0, f64::max);
    let n = sys.structural;
    assert!((kmax(n..2 * n) - 0.25 * kmax(0..n)).abs() < 1e-12 * kmax(0..n));
    let plain = SpringSystem::from_surface(&lens, &Material::default()).unwrap();
    assert_eq!(plain.springs.len(), plain.structural);
    // Bending springs stiffen the lens against the pull: a smaller static deflection.
    let specs = vec![
        LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(0.2),
                ..Region::default()
            },
        },
        LoadSpec::Pull {
            region: Region {
                anterior_pole: Some(true),
                ..Region::default()
            },
            force_n: [0.0, 0.0, -5e-5],
            start_ms: 0.0,
            ramp_ms: 0.0,
        },
    ];
    let deflection = |ratio: f64| {
        let m = Material {
            bending_ratio: ratio,
            ..Material::default()
        };
        let s = SpringSystem::from_surface(&lens, &m).unwrap();
        let l = Loads::resolve(&specs, &s).unwrap();
        let mut st = Simulator::new(s, l, opts(IntegratorKind::Static, 1.0)).unwrap();
        st.step().unwrap();
        st.max_displacement()
    };
    let (d0, d1) = (deflection(0.0), deflection(1.0));
    eprintln!("pull deflection: {d0:.4} mm without bending springs, {d1:.4} mm with ratio 1");
    assert!(d1 < 0.9 * d0, "bending {d1} vs none {d0}");
    // Open shell: one triangle removed (a hole; every vertex keeps other triangles); masses
    // ρ A t, Σ k L² = 3 E A t.
    let mut open = lens.clone();
    open.triangles.pop();
    assert!(open.check_closed_manifold().is_err());
    let t_mm = 0.1;
    let shell = Material {
        thickness_mm: Some(t_mm),
        stiffness: eyeforge_sim::Stiffness::YoungsModulusKpa(e_kpa),
        ..Material::default()
    };
    let used: std::collections::BTreeSet<u32> = open.triangles.iter().flatten().copied().collect();
    assert_eq!(used.len(), open.vertices.len());
    let s = SpringSystem::from_surface(&open, &shell).unwrap();
    let area = open.area();
    let sum: f64 = s.springs.iter().map(|s| s.k * s.rest * s.rest).sum();
    let expect = 3.0 * e_kpa * 1e-3 * area * t_mm;
    assert!((sum - expect).abs() < 1e-9 * expect, "{sum} vs {expect}");
    let m = 1.1e-3 * area * t_mm;
    assert!((s.total_mass() - m).abs() < 1e-12 * m);
    assert!(s.volume.is_none());
}
