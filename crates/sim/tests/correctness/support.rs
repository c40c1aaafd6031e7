//! What the correctness tests share: the Navarro lens, the options, a hanging spring chain,
//! and the default loads of `eyeforge simulate`.

use eyeforge_core::Vector3 as V3;
use eyeforge_geometry::TriMesh;
use eyeforge_model::{schematic, SchematicEye};
use eyeforge_sim::{
    simplify, IntegratorKind, LoadSpec, Loads, Region, SimOptions, Spring, SpringSystem,
};

pub fn navarro_lens(max_edge: f64) -> TriMesh {
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    m.surfaces(max_edge)
        .unwrap()
        .into_iter()
        .find(|(n, _)| n == "lens")
        .unwrap()
        .1
}

pub fn lens420() -> TriMesh {
    simplify(&navarro_lens(0.15), 420).unwrap().0
}

pub fn opts(integrator: IntegratorKind, dt_ms: f64) -> SimOptions {
    SimOptions {
        integrator,
        dt_ms,
        ..SimOptions::default()
    }
}

/// A vertical chain of `n` springs hanging from vertex 0 (fixed), masses `m`, stiffness `k`.
pub fn chain(n: usize, m: f64, k: f64, l0: f64) -> SpringSystem {
    let rest: Vec<V3> = (0..=n).map(|i| V3::new(0.0, 0.0, i as f64 * l0)).collect();
    let springs = (0..n)
        .map(|i| Spring {
            i: i as u32,
            j: i as u32 + 1,
            k,
            rest: l0,
            c: 0.0,
        })
        .collect();
    SpringSystem::from_parts(rest, vec![m; n + 1], vec![0.0; n + 1], springs).unwrap()
}

pub fn fixed_top(sys: &SpringSystem, extra: Vec<LoadSpec>) -> Loads {
    let mut specs = vec![LoadSpec::Fix {
        region: Region {
            vertices: Some(vec![0]),
            ..Region::default()
        },
    }];
    specs.extend(extra);
    Loads::resolve(&specs, sys).unwrap()
}

pub fn default_lens_loads() -> Vec<LoadSpec> {
    vec![
        LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(0.15),
                ..Region::default()
            },
        },
        LoadSpec::Pull {
            region: Region {
                anterior_cap_mm: Some(0.5),
                ..Region::default()
            },
            force_n: [0.0, 0.0, -1e-4],
            start_ms: 0.0,
            ramp_ms: 5.0,
        },
        LoadSpec::Pressure {
            region: Region {
                posterior_cap_mm: Some(1.0),
                ..Region::default()
            },
            pressure_kpa: 0.05,
            start_ms: 0.0,
            ramp_ms: 5.0,
        },
    ]
}
