//! Schematic eyes reproduce their published dimensions; surfaces are conforming.

use eyeforge_model::{conic_sag, schematic, SchematicEye};

#[test]
fn schematic_eyes_reproduce_published_dimensions() {
    eprintln!(
        "{:<13} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8}",
        "eye", "CCT", "ACD", "LT", "VD", "AL-wall", "Rca", "Rcp", "Rla", "Rlp"
    );
    for eye in SchematicEye::ALL {
        let m = schematic(eye, None).unwrap_or_else(|e| panic!("{}: {e}", eye.name()));
        let p = eye.params();
        let ms = &m.measurements;
        let g = |v: Option<f64>| v.unwrap_or(f64::NAN);
        let al_retina = g(ms.axial_length) - g(ms.sclera_thickness_posterior);
        eprintln!(
            "{:<13} {:>9.6} {:>9.6} {:>9.6} {:>9.5} {:>9.5} {:>8.4} {:>8.4} {:>8.4} {:>8.4}",
            eye.name(),
            g(ms.central_corneal_thickness),
            g(ms.anterior_chamber_depth),
            g(ms.lens_thickness),
            g(ms.vitreous_depth),
            al_retina,
            g(ms.cornea_anterior_radius),
            g(ms.cornea_posterior_radius),
            g(ms.lens_anterior_radius),
            g(ms.lens_posterior_radius),
        );
        for w in &m.warnings {
            eprintln!("   warning: {w}");
        }
        let exact = [
            (ms.central_corneal_thickness, p.cct, "cct"),
            (ms.anterior_chamber_depth, p.acd, "acd"),
            (ms.lens_thickness, p.lt, "lt"),
            (ms.vitreous_depth, p.vd, "vd"),
            (
                Some(al_retina),
                p.axial_length_to_retina(),
                "axial length to retina",
            ),
        ];
        for (v, want, what) in exact {
            let v = v.unwrap_or_else(|| panic!("{}: {what} missing", eye.name()));
            // The corneal and posterior wall thicknesses come from fits about the axis
            // (`fit::pole`), within 2·10⁻⁵ mm of the crossing on a smooth profile.
            let tol = if matches!(what, "axial length to retina" | "cct") {
                1e-5
            } else {
                1e-9
            };
            assert!(
                (v - want).abs() < tol,
                "{}: {what} {v} vs {want}",
                eye.name()
            );
        }
        let radii = [
            (
                ms.cornea_anterior_radius,
                p.cornea_ant.0,
                "cornea anterior R",
            ),
            (
                ms.cornea_posterior_radius,
                p.cornea_post.0,
                "cornea posterior R",
            ),
            (ms.lens_anterior_radius, p.lens_ant.0, "lens anterior R"),
            (ms.lens_posterior_radius, p.lens_post.0, "lens posterior R"),
        ];
        // The measurement is the best-fit sphere over the central 3 mm; for an aspheric
        // surface it differs from the apex radius (by 1.4 % for Navarro's lens, Q = −3.13), so
        // the expected value is that same fit on the exact conic.
        let best_fit = |(r, q): (f64, f64)| {
            let pts: Vec<eyeforge_core::Point2> = (0..=300)
                .map(|k| {
                    let x = 1.5 * k as f64 / 300.0;
                    eyeforge_core::Point2::new(x, conic_sag(x, r, q))
                })
                .collect();
            eyeforge_core::fit::axial_sphere_radius(&pts).unwrap()
        };
        let radii = radii.map(|(v, _, what)| {
            let rq = match what {
                "cornea anterior R" => p.cornea_ant,
                "cornea posterior R" => p.cornea_post,
                "lens anterior R" => p.lens_ant,
                _ => p.lens_post,
            };
            (v, best_fit(rq), what)
        });
        for (v, want, what) in radii {
            let v = v.unwrap_or_else(|| panic!("{}: {what} missing", eye.name()));
            assert!(
                (v - want).abs() < 0.002 * want.abs(),
                "{}: {what} {v} vs {want}",
                eye.name()
            );
        }
        assert_eq!(m.tissues.len(), 7, "{}", eye.name());
    }
}

#[test]
fn axial_lengths_outside_the_model_range_say_which_end() {
    // Too short: no room for the vitreous; too long: beyond the range the message gives;
    // its upper end itself is accepted.
    let short = schematic(SchematicEye::Navarro, Some(10.0))
        .unwrap_err()
        .to_string();
    assert!(
        short.contains("vitreous depth") && short.contains("16.84–41.24"),
        "{short}"
    );
    let long = schematic(SchematicEye::Navarro, Some(41.3))
        .unwrap_err()
        .to_string();
    assert!(
        long.contains("longer") && !long.contains("vitreous depth"),
        "{long}"
    );
    assert!(schematic(SchematicEye::Navarro, Some(41.24)).is_ok());
}
