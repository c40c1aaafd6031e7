//! End-to-end checks of the phantom generator: exact truth, partition, measurements, pose,
//! determinism, damage, errors and suggested inits.

use eyeforge_core::{raster::fill_polygons, Grid2, Point2};
use eyeforge_phantom::*;

fn polys(r: &Region) -> Vec<Vec<Point2>> {
    r.polygons
        .iter()
        .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
        .collect()
}

fn fill(ph: &Phantom, pl: &[Vec<[f64; 2]>]) -> Grid2<bool> {
    let pp: Vec<Vec<Point2>> = pl
        .iter()
        .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
        .collect();
    fill_polygons(ph.height as usize, ph.width as usize, &pp)
}

fn check_truth_exact(ph: &Phantom) {
    let (rows, cols) = ph.labels.shape();
    assert_eq!((rows, cols), (ph.height as usize, ph.width as usize));
    for t in &ph.truth.tissues {
        let m = fill_polygons(rows, cols, &polys(t));
        let bad = m
            .as_slice()
            .iter()
            .zip(ph.labels.as_slice())
            .filter(|(m, l)| **m != (**l == t.label))
            .count();
        assert_eq!(bad, 0, "tissue {} differs from labels in {bad} px", t.name);
    }
    let outer = ph.structure_mask("globe_outer").unwrap();
    let inner = ph.structure_mask("globe_inner").unwrap();
    let core_outer = fill_polygons(
        rows,
        cols,
        &polys(
            ph.truth
                .structures
                .iter()
                .find(|r| r.name == "globe_outer")
                .unwrap(),
        ),
    );
    assert_eq!(outer, core_outer);
    for (i, l) in ph.labels.as_slice().iter().enumerate() {
        assert_eq!(
            outer.as_slice()[i],
            (1..=8).contains(l),
            "globe_outer at {i}"
        );
        assert_eq!(
            inner.as_slice()[i],
            (4..=8).contains(l),
            "globe_inner at {i}"
        );
    }
    for (name, label) in [("lens", 6u8), ("iris", 4), ("ciliary_body", 5)] {
        let m = ph.structure_mask(name).unwrap();
        assert!(
            m.as_slice()
                .iter()
                .zip(ph.labels.as_slice())
                .all(|(m, l)| *m == (*l == label)),
            "{name}"
        );
    }
    // every label present
    for l in 1..=9u8 {
        if l == 9 && !ph.truth.params.extraocular {
            continue;
        }
        assert!(ph.labels.as_slice().contains(&l), "label {l} missing");
    }
}

#[test]
fn truth_polygons_rasterize_to_labels() {
    let ph = generate(&PhantomParams::default()).unwrap();
    check_truth_exact(&ph);
    // axis-aligned pose with an integer apex: the worst case for shared edges on pixel centres
    let p = PhantomParams {
        seed: 5,
        axis_angle_deg: Some(0.0),
        apex_px: Some([60.0, 300.0]),
        size: Some((600, 600)),
        vary_anatomy: false,
        damage: Damage {
            wall_deformation: true,
            lens_tilt: true,
            lens_cracks: true,
            retina_fold: true,
            wall_tear: true,
        },
        ..Default::default()
    };
    check_truth_exact(&generate(&p).unwrap());
}

#[test]
fn default_anatomy_measurements_match() {
    let p = PhantomParams {
        vary_anatomy: false,
        ..Default::default()
    };
    let ph = generate(&p).unwrap();
    let m = &ph.truth.measurements;
    let a = Anatomy::default();
    let near = |v: f64, want: f64, tol: f64, what: &str| {
        assert!((v - want).abs() <= tol, "{what}: {v} vs {want}")
    };
    near(m.axial_length, a.axial_length, 0.01, "axial_length");
    near(
        m.equatorial_diameter,
        a.equatorial_diameter,
        0.01,
        "equatorial_diameter",
    );
    near(
        m.central_corneal_thickness,
        a.central_corneal_thickness,
        0.005,
        "cct",
    );
    near(
        m.anterior_chamber_depth,
        a.anterior_chamber_depth,
        0.01,
        "acd",
    );
    near(m.lens_thickness, a.lens_thickness, 0.01, "lens_thickness");
    near(m.lens_diameter, a.lens_diameter, 0.01, "lens_diameter");
    near(m.pupil_diameter, a.pupil_diameter, 0.01, "pupil");
    near(
        m.sclera_thickness_equator,
        a.sclera_thickness_equator,
        0.01,
        "sclera eq",
    );
    near(
        m.sclera_thickness_posterior,
        a.sclera_thickness_posterior,
        0.01,
        "sclera post",
    );
    let vd = a.axial_length - a.sclera_thickness_posterior - a.lining_thickness - 0.55 - 3.05 - 4.0;
    near(m.vitreous_depth, vd, 0.01, "vitreous depth");
    // The radii are the best-fit sphere over the central 3 mm (the keratometric definition,
    // eyeforge_core::fit): for the aspheric surfaces that is the same fit on the exact conic
    // `z = r² / (R (1 + √(1 − (1 + Q) r²/R²)))`, not the apex radius.
    let conic_fit = |radius: f64, q: f64| {
        let pts: Vec<eyeforge_core::Point2> = (0..=60)
            .map(|i| {
                let r = -1.5 + 3.0 * i as f64 / 60.0;
                let sag = r * r
                    / (radius.abs() * (1.0 + (1.0 - (1.0 + q) * r * r / (radius * radius)).sqrt()));
                eyeforge_core::Point2::new(r, sag * radius.signum())
            })
            .collect();
        eyeforge_core::fit::axial_sphere_radius(&pts).unwrap()
    };
    let ca = conic_fit(a.cornea_anterior_radius, a.cornea_anterior_asphericity);
    let cp = conic_fit(a.cornea_posterior_radius, a.cornea_posterior_asphericity);
    let la = conic_fit(a.lens_anterior_radius, a.lens_anterior_asphericity);
    let lp = conic_fit(a.lens_posterior_radius, a.lens_posterior_asphericity);
    // The fit of the sampled surfaces stays near the apex radius...
    assert!(
        (la - 10.2).abs() < 0.3 && (lp + 6.0).abs() < 0.2,
        "{la} {lp}"
    );
    // ...and the truth equals the fit of the exact conic.
    near(m.cornea_anterior_radius, ca, 0.04, "cornea R ant");
    near(m.cornea_posterior_radius, cp, 0.04, "cornea R post");
    near(m.lens_anterior_radius, la, 0.06, "lens R ant");
    near(m.lens_posterior_radius, lp, 0.04, "lens R post");
    assert_eq!(ph.truth.anatomy, a);
}

#[test]
fn pose_is_honoured() {
    let base = PhantomParams {
        seed: 9,
        size: Some((800, 800)),
        apex_px: Some([400.25, 130.5]),
        ..Default::default()
    };
    let a = generate(&PhantomParams {
        axis_angle_deg: Some(90.0),
        ..base.clone()
    })
    .unwrap();
    let b = generate(&PhantomParams {
        axis_angle_deg: Some(180.0),
        ..base.clone()
    })
    .unwrap();
    let da = a.truth.axis.direction;
    let db = b.truth.axis.direction;
    assert!(da[0].abs() < 1e-12 && (da[1] - 1.0).abs() < 1e-12, "{da:?}");
    assert!((db[0] + 1.0).abs() < 1e-12 && db[1].abs() < 1e-12, "{db:?}");
    assert!((a.truth.axis.angle_deg - 90.0).abs() < 1e-9);
    assert_eq!(a.truth.axis.point, [400.25, 130.5]);
    assert_eq!(a.truth.anterior_apex_px, [400.25, 130.5]);
    // the apex lies on the outer polygon, the posterior pole too
    let outer = &a.truth.structures[0].polygons[0];
    let dmin = |p: [f64; 2]| {
        outer
            .iter()
            .map(|q| (q[0] - p[0]).hypot(q[1] - p[1]))
            .fold(f64::INFINITY, f64::min)
    };
    assert!(dmin(a.truth.anterior_apex_px) < 1.0);
    assert!(dmin(a.truth.posterior_pole_px) < 1.0);
    let pp = a.truth.posterior_pole_px;
    assert!(
        (pp[1] - 130.5 - a.truth.measurements.axial_length * 20.0).abs() < 1e-6
            && (pp[0] - 400.25).abs() < 1e-9
    );
    // auto pose keeps everything inside with a margin
    let c = generate(&PhantomParams {
        seed: 11,
        ..Default::default()
    })
    .unwrap();
    let m = 1.5 * c.truth.px_per_mm;
    for r in c.truth.tissues.iter().filter(|r| r.label >= 1) {
        for q in r.polygons.iter().flatten() {
            assert!(
                q[0] >= m - 1e-6
                    && q[1] >= m - 1e-6
                    && q[0] <= c.width as f64 - 1.0 - m
                    && q[1] <= c.height as f64 - 1.0 - m
            );
        }
    }
}

#[test]
fn deterministic_across_threads_and_seeds() {
    let p = PhantomParams {
        seed: 42,
        damage: Damage {
            lens_cracks: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let a = generate(&p).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| generate(&p).unwrap());
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.truth, b.truth);
    let c = generate(&PhantomParams {
        seed: 43,
        ..p.clone()
    })
    .unwrap();
    assert_ne!(a.rgb, c.rgb);
    // the effective parameters reproduce the phantom
    let d = generate(&a.truth.params).unwrap();
    assert_eq!(a.rgb, d.rgb);
}

#[test]
fn damage_and_styles_at_all_scales() {
    let all = Damage {
        wall_deformation: true,
        lens_tilt: true,
        lens_cracks: true,
        retina_fold: true,
        wall_tear: true,
    };
    for ppm in [8.0, 20.0, 60.0] {
        for style in Style::ALL {
            let p = PhantomParams {
                seed: ppm as u64,
                style,
                px_per_mm: ppm,
                damage: all,
                ..Default::default()
            };
            let ph = generate(&p).unwrap_or_else(|e| panic!("{ppm} {style}: {e}"));
            assert_eq!(ph.rgb.len(), (ph.width * ph.height * 3) as usize);
            if ppm == 8.0 {
                check_truth_exact(&ph);
            }
        }
    }
    let singles = [
        Damage {
            wall_deformation: true,
            ..Default::default()
        },
        Damage {
            lens_tilt: true,
            ..Default::default()
        },
        Damage {
            lens_cracks: true,
            ..Default::default()
        },
        Damage {
            retina_fold: true,
            ..Default::default()
        },
    ];
    for (i, d) in singles.into_iter().enumerate() {
        let ph = generate(&PhantomParams {
            seed: 100 + i as u64,
            damage: d,
            ..Default::default()
        })
        .unwrap();
        check_truth_exact(&ph);
    }
    let j = generate(&PhantomParams {
        jpeg_quality: Some(85),
        px_per_mm: 8.0,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(j.rgb.len(), (j.width * j.height * 3) as usize);
}

#[test]
fn out_of_range_parameters_are_errors() {
    let bad = [
        (
            PhantomParams {
                px_per_mm: 5.0,
                ..Default::default()
            },
            "px_per_mm",
        ),
        (
            PhantomParams {
                px_per_mm: f64::NAN,
                ..Default::default()
            },
            "px_per_mm",
        ),
        (
            PhantomParams {
                size: Some((10, 500)),
                ..Default::default()
            },
            "size",
        ),
        (
            PhantomParams {
                size: Some((9000, 500)),
                ..Default::default()
            },
            "size",
        ),
        (
            PhantomParams {
                size: Some((200, 200)),
                ..Default::default()
            },
            "size",
        ),
        (
            PhantomParams {
                blur_px: Some(-1.0),
                ..Default::default()
            },
            "blur_px",
        ),
        (
            PhantomParams {
                noise: Some(99.0),
                ..Default::default()
            },
            "noise",
        ),
        (
            PhantomParams {
                jpeg_quality: Some(0),
                ..Default::default()
            },
            "jpeg_quality",
        ),
        (
            PhantomParams {
                axis_angle_deg: Some(f64::INFINITY),
                ..Default::default()
            },
            "axis_angle_deg",
        ),
        (
            PhantomParams {
                apex_px: Some([f64::NAN, 0.0]),
                ..Default::default()
            },
            "apex_px",
        ),
        (
            PhantomParams {
                anatomy: Some(Anatomy {
                    lens_thickness: 9.0,
                    ..Anatomy::default()
                }),
                ..Default::default()
            },
            "lens_thickness",
        ),
        (
            PhantomParams {
                anatomy: Some(Anatomy {
                    pupil_diameter: 8.5,
                    ..Anatomy::default()
                }),
                ..Default::default()
            },
            "pupil_diameter",
        ),
    ];
    for (p, what) in bad {
        let e = generate(&p)
            .err()
            .unwrap_or_else(|| panic!("{what} accepted"))
            .to_string();
        assert!(e.contains(what), "{what}: {e}");
        assert!(!e.contains('\n'));
    }
    assert!("histology".parse::<Style>().is_ok() && "nope".parse::<Style>().is_err());
    assert_eq!(Style::Cryosection.to_string(), "cryosection");
    assert_eq!("gross".parse::<Style>().unwrap(), Style::Gross);
    assert_eq!("phone".parse::<Camera>().unwrap(), Camera::Phone);
    assert!("polaroid".parse::<Camera>().is_err());
}

/// Mean 8-bit luma of the pixels labelled `label` (0 is the background).
fn mean_luma(ph: &Phantom, keep: impl Fn(usize, usize) -> bool, label: u8) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for j in 0..ph.height as usize {
        for i in 0..ph.width as usize {
            if ph.labels[(j, i)] == label && keep(i, j) {
                let k = 3 * (j * ph.width as usize + i);
                let c = &ph.rgb[k..k + 3];
                sum += 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64;
                n += 1;
            }
        }
    }
    assert!(n > 0, "no pixel of label {label}");
    sum / n as f64
}

/// The looks the segmentation was not tuned on: the gross photograph has the sclera brighter
/// than its background (the stained and frozen sections darker), and the phone changes the
/// pixels, darkening the corners, but not the truth.
#[test]
fn gross_look_and_phone_camera() {
    let any = |_: usize, _: usize| true;
    for (style, brighter) in [
        (Style::Histology, false),
        (Style::Cryosection, false),
        (Style::Gross, true),
    ] {
        let ph = generate(&PhantomParams {
            seed: 4,
            style,
            px_per_mm: 10.0,
            ..Default::default()
        })
        .unwrap();
        let (sclera, bg) = (mean_luma(&ph, any, 2), mean_luma(&ph, any, 0));
        assert_eq!(
            sclera > bg + 40.0,
            brighter,
            "{style}: sclera {sclera:.0}, background {bg:.0}"
        );
    }
    let params = PhantomParams {
        seed: 6,
        px_per_mm: 10.0,
        ..Default::default()
    };
    let scanner = generate(&params).unwrap();
    let phone = generate(&PhantomParams {
        camera: Camera::Phone,
        ..params.clone()
    })
    .unwrap();
    assert_eq!(scanner.labels, phone.labels);
    assert_eq!(scanner.truth.structures, phone.truth.structures);
    assert_ne!(scanner.rgb, phone.rgb);
    assert!(phone.truth.params.jpeg_quality.is_some());
    // Background luma in the corners over that at the middle of the edges: the phone's
    // vignette is deeper.
    let (w, h) = (scanner.width as usize, scanner.height as usize);
    let rim = |i: usize, n: usize| i < n / 8 || i > 7 * n / 8;
    let mid = |i: usize, n: usize| i > 3 * n / 8 && i < 5 * n / 8;
    let falloff = |ph: &Phantom| {
        let corner = mean_luma(ph, |i, j| rim(i, w) && rim(j, h), 0);
        let edge = mean_luma(
            ph,
            |i, j| (rim(i, w) && mid(j, h)) || (mid(i, w) && rim(j, h)),
            0,
        );
        corner / edge
    };
    let (fs, fp) = (falloff(&scanner), falloff(&phone));
    assert!(
        fp < fs - 0.05,
        "corner/centre background: scanner {fs:.3}, phone {fp:.3}"
    );
}

#[test]
fn suggested_inits_lie_where_they_should() {
    for (seed, style, damage) in [
        (1, Style::Histology, Damage::default()),
        (
            2,
            Style::Cryosection,
            Damage {
                lens_tilt: true,
                lens_cracks: true,
                retina_fold: true,
                wall_deformation: true,
                wall_tear: false,
            },
        ),
        (
            3,
            Style::Histology,
            Damage {
                lens_cracks: true,
                ..Default::default()
            },
        ),
    ] {
        let ph = generate(&PhantomParams {
            seed,
            style,
            damage,
            ..Default::default()
        })
        .unwrap();
        let inits = ph.suggested_inits();
        let names: Vec<&str> = inits.iter().map(|s| s.name.name()).collect();
        assert_eq!(
            names,
            ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"]
        );
        for s in &inits {
            let mut shapes = Vec::new();
            for sh in &s.shapes {
                let InitShape::Polygon(p) = sh else {
                    panic!("polygon expected")
                };
                assert!(
                    p.len() >= 3 && p.len() <= 100,
                    "{} has {} vertices",
                    s.name,
                    p.len()
                );
                for q in p {
                    assert!(
                        q[0] >= 0.0
                            && q[1] >= 0.0
                            && q[0] <= ph.width as f64 - 1.0
                            && q[1] <= ph.height as f64 - 1.0
                    );
                }
                shapes.push(p.clone());
            }
            let init = fill(&ph, &shapes);
            let truth = ph.structure_mask(s.name.name()).unwrap();
            let n_init = init.as_slice().iter().filter(|v| **v).count();
            assert!(n_init > 0, "{} init empty", s.name);
            match s.evolve {
                Evolve::Grow => {
                    let out = init
                        .as_slice()
                        .iter()
                        .zip(truth.as_slice())
                        .filter(|(i, t)| **i && !**t)
                        .count();
                    assert_eq!(
                        out, 0,
                        "{} grow init leaves its structure ({out} px)",
                        s.name
                    );
                }
                Evolve::Shrink => {
                    let miss = init
                        .as_slice()
                        .iter()
                        .zip(truth.as_slice())
                        .filter(|(i, t)| !**i && **t)
                        .count();
                    assert_eq!(miss, 0, "{} shrink init misses {miss} px", s.name);
                }
            }
        }
        // lens init covers the cracks region: it must cover most of the lens
        let lens_init = fill(
            &ph,
            &[match &inits[2].shapes[0] {
                InitShape::Polygon(p) => p.clone(),
                _ => unreachable!(),
            }],
        );
        let lens = ph.structure_mask("lens").unwrap();
        let a = lens_init.as_slice().iter().filter(|v| **v).count() as f64;
        let b = lens.as_slice().iter().filter(|v| **v).count() as f64;
        assert!(a > 0.4 * b && a < 0.9 * b, "lens init covers {}", a / b);
    }
}

#[test]
fn truth_round_trips_through_json() {
    let ph = generate(&PhantomParams {
        px_per_mm: 8.0,
        ..Default::default()
    })
    .unwrap();
    let s = serde_json::to_string(&ph.truth).unwrap();
    let t: Truth = serde_json::from_str(&s).unwrap();
    assert_eq!(t, ph.truth);
    assert_eq!(t.legend.len(), 10);
    assert!(s.contains("\"style\":\"histology\""));
}

/// Mean colour distance from the background colour over the pixels labelled `label`.
fn mean_contrast(ph: &eyeforge_phantom::Phantom, label: u8, bg: [f64; 3]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for (i, &l) in ph.labels.as_slice().iter().enumerate() {
        if l == label {
            let px = &ph.rgb[3 * i..3 * i + 3];
            sum += (0..3)
                .map(|k| (f64::from(px[k]) - bg[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn tears_open_the_wall_in_the_image_but_not_in_the_truth() {
    let base = PhantomParams {
        seed: 7,
        extraocular: false,
        dust: false,
        ..Default::default()
    };
    let torn = PhantomParams {
        damage: Damage {
            wall_tear: true,
            ..Default::default()
        },
        ..base.clone()
    };
    let (a, b) = (generate(&base).unwrap(), generate(&torn).unwrap());
    // The truth keeps the intact wall: the model should bridge a tear.
    assert_eq!(a.labels.as_slice(), b.labels.as_slice());
    assert_eq!(a.truth.structures, b.truth.structures);
    // Sclera pixels (label 2) nearer the background's green (240) than the sclera's (96):
    // many more with the tears.
    let pale = |ph: &eyeforge_phantom::Phantom| {
        ph.labels
            .as_slice()
            .iter()
            .enumerate()
            .filter(|&(i, &l)| l == 2 && ph.rgb[3 * i + 1] > 168)
            .count()
    };
    assert!(pale(&b) > pale(&a) + 20, "{} vs {}", pale(&b), pale(&a));
    // A tear's draws have their own stream: without tears the image is what it was.
    let again = generate(&base).unwrap();
    assert_eq!(a.rgb, again.rgb);
}

#[test]
fn thicker_sections_stain_darker_and_gross_photos_do_not_change() {
    let at = |style, t: Option<f64>| {
        generate(&PhantomParams {
            seed: 3,
            style,
            section_thickness: t,
            ..Default::default()
        })
        .unwrap()
    };
    for (style, bg) in [
        (Style::Histology, [243.0, 240.0, 244.0]),
        (Style::Cryosection, [200.0, 211.0, 223.0]),
    ] {
        let c: Vec<f64> = [Some(0.5), None, Some(2.0)]
            .map(|t| mean_contrast(&at(style, t), 2, bg))
            .to_vec();
        assert!(c[0] < c[1] && c[1] < c[2], "{style}: sclera contrast {c:?}");
    }
    assert_eq!(at(Style::Gross, Some(2.0)).rgb, at(Style::Gross, None).rgb);
    let bad = PhantomParams {
        section_thickness: Some(5.0),
        ..Default::default()
    };
    let e = generate(&bad).unwrap_err().to_string();
    assert!(
        e.contains("section_thickness") && e.contains("[0.3, 3]"),
        "{e}"
    );
}
