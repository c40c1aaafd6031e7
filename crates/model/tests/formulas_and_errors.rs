//! The paper's formulas through the public API, synthetic round trips, and bad inputs.

use std::collections::BTreeMap;

use eyeforge_core::{Point2, StructureName, Vector2};
use eyeforge_model::{
    build, build_prepared, prepare, schematic, schematic_profiles, Features, HalfProfiles,
    ModelError, ModelSpec, ScaleMethod, SchematicEye,
};

type Contours = BTreeMap<StructureName, Vec<Vec<Point2>>>;

/// Image contours of half profiles (mm), with the posterior axis at `angle_deg`, `ppm` px/mm,
/// apex at `apex`; `scale` multiplies the mm geometry first.
fn synth(hp: &HalfProfiles, angle_deg: f64, ppm: f64, apex: Point2, scale: f64) -> Contours {
    let a = angle_deg.to_radians();
    let d = Vector2::new(a.cos(), a.sin());
    let n = Vector2::new(-d.y, d.x);
    let px = |s: f64, z: f64| apex + d * (z * scale * ppm) + n * (s * scale * ppm);
    let axial = |p: &[Point2]| -> Vec<Point2> {
        let mut v: Vec<Point2> = p.iter().map(|q| px(q.x, q.y)).collect();
        v.extend(p[1..p.len() - 1].iter().rev().map(|q| px(-q.x, q.y)));
        v
    };
    let blob = |p: &[Point2]| -> Vec<Vec<Point2>> {
        vec![
            p.iter().map(|q| px(q.x, q.y)).collect(),
            p.iter().map(|q| px(-q.x, q.y)).collect(),
        ]
    };
    let mut c = Contours::new();
    c.insert("globe_outer".into(), vec![axial(&hp.outer)]);
    c.insert("globe_inner".into(), vec![axial(&hp.inner)]);
    if let Some(l) = &hp.lens {
        c.insert("lens".into(), vec![axial(l)]);
    }
    if let Some(i) = &hp.iris {
        c.insert("iris".into(), blob(i));
    }
    if let Some(ci) = &hp.ciliary {
        c.insert("ciliary_body".into(), blob(ci));
    }
    c
}

fn navarro() -> HalfProfiles {
    schematic_profiles(SchematicEye::Navarro, None).unwrap()
}

#[test]
fn paper_scale_example_881_px_is_11_8_px_per_mm() {
    // Dai et al. Eq. 15–16: 881.4 px / 74.5 mm = 11.83 px/mm. A globe whose equatorial
    // circumference (π × diameter) is 881.4 px at that scale.
    let hp = navarro();
    let d_mm = 2.0 * hp.outer.iter().map(|p| p.x).fold(0.0, f64::max);
    let ppm = 881.4 / 74.5;
    let scale = 74.5 / std::f64::consts::PI / d_mm;
    let c = synth(&hp, 37.0, ppm, Point2::new(400.0, 300.0), scale);
    let m = build(&c, &ModelSpec::default()).unwrap();
    let s = m.frame.scale.as_ref().unwrap();
    assert!(
        (s.measured_px.unwrap() - 881.4).abs() < 0.05,
        "{:?}",
        s.measured_px
    );
    assert!((s.px_per_mm - 11.83).abs() < 0.005, "{}", s.px_per_mm);
    assert!((m.measurements.equatorial_circumference.unwrap() - 74.5).abs() < 0.01);
}

#[test]
fn round_trip_of_a_schematic_eye_through_pixels() {
    let hp = navarro();
    let reference = schematic(SchematicEye::Navarro, None).unwrap();
    for (angle, ppm) in [(37.0, 11.8), (-100.0, 20.0), (181.0, 30.0)] {
        let c = synth(&hp, angle, ppm, Point2::new(500.0, 450.0), 1.0);
        let mut spec = ModelSpec::default();
        spec.scale.method = ScaleMethod::PxPerMm;
        spec.scale.px_per_mm = Some(ppm);
        let t0 = std::time::Instant::now();
        let m = build(&c, &spec).unwrap();
        eprintln!(
            "round trip {angle}° {ppm} px/mm: {:.2} s, {} outer points",
            t0.elapsed().as_secs_f64(),
            c["globe_outer"][0].len()
        );
        let ax = m.frame.axis.as_ref().unwrap();
        let want = angle.to_radians();
        let got = ax.direction[1].atan2(ax.direction[0]);
        let err = (got - want).sin().abs().to_degrees();
        assert!(
            err < 1e-6 && (got - want).cos() > 0.0,
            "angle {angle}: {}",
            ax.angle_deg
        );
        for ((name, a), (_, b)) in m
            .measurements
            .entries()
            .into_iter()
            .zip(reference.measurements.entries())
        {
            let (a, b) = (a.unwrap(), b.unwrap());
            let tol = if name.contains("radius") {
                0.01 * b.abs()
            } else {
                0.5 / ppm
            };
            assert!((a - b).abs() <= tol, "{angle}: {name} {a} vs {b}");
        }
        assert!(m.asymmetry_mm.unwrap() < 1e-3, "{:?}", m.asymmetry_mm);
    }
}

#[test]
fn splines_interpolate_features_and_meet_the_axis_perpendicularly() {
    let m = schematic(SchematicEye::Gullstrand, None).unwrap();
    for c in &m.chains {
        if let Some(s) = &c.spline {
            // Eq. 14: the spline passes through every feature point, exactly.
            for (k, p) in s.knots().iter().zip(&c.features) {
                assert_eq!(s.eval(*k), *p);
            }
            let (t0, t1) = s.t_range();
            if c.features[0].x == 0.0 {
                let d = s.derivative(t0);
                assert!(
                    d.y.abs() < 1e-9 && d.x > 0.0,
                    "chain {} start tangent {d}",
                    c.id
                );
            }
            if c.features.last().unwrap().x == 0.0 {
                let d = s.derivative(t1);
                assert!(
                    d.y.abs() < 1e-9 && d.x < 0.0,
                    "chain {} end tangent {d}",
                    c.id
                );
            }
        }
    }
    // Every tissue that touches the axis does so with exact r = 0 vertices.
    for name in ["cornea", "sclera", "lens", "aqueous", "vitreous"] {
        let t = m.tissue(name).unwrap();
        assert!(
            t.region.iter().filter(|p| p.x == 0.0).count() >= 2,
            "{name}"
        );
        assert!(t.region.iter().all(|p| p.x >= 0.0));
    }
}

#[test]
fn manual_features_near_the_axis_become_its_foot() {
    // Dai Eq. 11–13: a picked point within axis_snap_px of the axis is replaced by its foot,
    // which is the chain's end on the axis; picks snap onto the contour within snap_radius_px.
    let hp = navarro();
    let ppm = 20.0;
    let apex = Point2::new(300.0, 300.0);
    let c = synth(&hp, 0.0, ppm, apex, 1.0);
    let mut spec = ModelSpec::default();
    spec.scale.method = ScaleMethod::PxPerMm;
    spec.scale.px_per_mm = Some(ppm);
    spec.model.half = eyeforge_model::HalfChoice::Upper;
    // Axis along +x: the lens anterior pole is at x = apex.x + 3.6 ppm; s = y - apex.y.
    let za = 0.55 + 3.05;
    let lens = hp.lens.as_ref().unwrap();
    let on = |r: f64| {
        let z = lens
            .iter()
            .min_by(|a, b| (a.x - r).abs().total_cmp(&(b.x - r).abs()))
            .unwrap()
            .y;
        [apex.x + z * ppm, apex.y + r * ppm + 1.5] // 1.5 px off the contour: snaps back
    };
    let mut f = BTreeMap::new();
    f.insert(
        "lens".into(),
        vec![
            [apex.x + za * ppm, apex.y + 0.4],
            on(1.0),
            on(2.0),
            on(3.0),
            on(4.0),
            on(4.6),
        ],
    );
    spec.features = Features(f);
    let m = build(&c, &spec).unwrap();
    let ch = m
        .chains
        .iter()
        .find(|c| {
            (c.left == "lens" && c.right == "aqueous") || (c.left == "aqueous" && c.right == "lens")
        })
        .unwrap();
    let n_axis = ch.features.iter().filter(|p| p.x == 0.0).count();
    assert_eq!(n_axis, 1, "{:?}", ch.features);
    assert!(ch.features.iter().all(|p| p.x == 0.0 || p.x > 0.05));
    assert!(
        ch.features.len() >= 5 && ch.features.len() <= 8,
        "{:?}",
        ch.features
    );
    let lt = m.measurements.lens_thickness.unwrap();
    assert!((lt - 4.0).abs() < 1e-6, "{lt}");
}

#[test]
fn a_prepared_section_rebuilds_exactly_what_build_gives() {
    // The workbench prepares once (frame, profiles, traced raster) and rebuilds after each
    // feature-point edit; every rebuild must equal a fresh `build`, and a spec that differs
    // in more than its features must not reuse the preparation.
    let hp = navarro();
    let ppm = 20.0;
    let apex = Point2::new(310.0, 290.0);
    let c = synth(&hp, 17.0, ppm, apex, 1.0);
    let mut spec = ModelSpec::default();
    spec.model.raster_mm = 0.02;
    let json = |m: &eyeforge_model::Model| serde_json::to_string(m).unwrap();
    let prep = prepare(&c, &spec).unwrap();
    assert_eq!(
        json(&build_prepared(&prep, &spec).unwrap()),
        json(&build(&c, &spec).unwrap())
    );
    let a = 17f64.to_radians();
    let (d, n) = (
        Vector2::new(a.cos(), a.sin()),
        Vector2::new(-a.sin(), a.cos()),
    );
    let lens = hp.lens.as_ref().unwrap();
    for (k, r) in [1.0, 2.5, 3.5].into_iter().enumerate() {
        let q = lens
            .iter()
            .min_by(|a, b| (a.x - r).abs().total_cmp(&(b.x - r).abs()))
            .unwrap();
        let p = apex + d * (q.y * ppm) + n * (q.x * ppm + 1.0 + k as f64);
        let mut with = spec.clone();
        with.features = Features(BTreeMap::from([("lens".into(), vec![[p.x, p.y]])]));
        assert!(prep.matches(&with));
        let fresh = build(&c, &with).unwrap();
        assert_eq!(json(&build_prepared(&prep, &with).unwrap()), json(&fresh));
        assert_ne!(
            json(&fresh),
            json(&build(&c, &spec).unwrap()),
            "the point changed nothing"
        );
    }
    let mut other = spec.clone();
    other.model.raster_mm = 0.03;
    assert!(!prep.matches(&other));
    assert_eq!(
        json(&build_prepared(&prep, &other).unwrap()),
        json(&build(&c, &other).unwrap())
    );
    other = spec.clone();
    other.axis.angle_deg = Some(20.0);
    assert!(!prep.matches(&other));
    assert_eq!(
        json(&build_prepared(&prep, &other).unwrap()),
        json(&build(&c, &other).unwrap())
    );
}

#[test]
fn lens_from_a_schematic_eye_replaces_the_image_lens() {
    let hp = navarro();
    let mut c = synth(&hp, 10.0, 15.0, Point2::new(300.0, 300.0), 1.0);
    c.remove("lens");
    let mut spec = ModelSpec::default();
    spec.scale.method = ScaleMethod::PxPerMm;
    spec.scale.px_per_mm = Some(15.0);
    spec.tissue.insert(
        "lens".into(),
        eyeforge_model::TissueSpec {
            source: "gullstrand".into(),
            ..Default::default()
        },
    );
    let m = build(&c, &spec).unwrap();
    assert_eq!(m.tissue("lens").unwrap().source, "gullstrand");
    assert!((m.measurements.lens_thickness.unwrap() - 4.0).abs() < 1e-6);
    assert!(m.tissue("aqueous").is_some() && m.tissue("vitreous").is_some());
}

#[test]
fn surfaces_share_interface_vertices() {
    let m = schematic(SchematicEye::Arizona, None).unwrap();
    let s = m.surfaces(0.3).unwrap();
    let key = |p: &eyeforge_core::Point3| (p.x.to_bits(), p.y.to_bits(), p.z.to_bits());
    let lens = &s.iter().find(|x| x.0 == "lens").unwrap().1;
    let aq = &s.iter().find(|x| x.0 == "aqueous").unwrap().1;
    let set: std::collections::HashSet<_> = aq.vertices.iter().map(key).collect();
    let shared = lens
        .vertices
        .iter()
        .filter(|v| set.contains(&key(v)))
        .count();
    assert!(shared > 100, "{shared}");
    for (name, mesh) in &s {
        let t = m.tissue(name).unwrap();
        let topo = mesh.check_closed_manifold().unwrap();
        assert_eq!(topo.components, 1, "{name}");
        assert!(
            (mesh.volume() - t.volume_mm3).abs() < 0.005 * t.volume_mm3,
            "{name}"
        );
    }
    let json = serde_json::to_string(&m).unwrap();
    let back: eyeforge_model::Model = serde_json::from_str(&json).unwrap();
    assert_eq!(back.tissues.len(), m.tissues.len());
}

#[test]
fn one_tissue_surface_is_the_one_of_all_surfaces() {
    // `Model::surface` revolves one tissue only, with the segments and chain samples of
    // `Model::surfaces`: the same mesh, vertex for vertex.
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let all = m.surfaces(0.4).unwrap();
    for (name, mesh) in &all {
        assert_eq!(m.surface(name, 0.4).unwrap().as_ref(), Some(mesh), "{name}");
    }
    assert_eq!(m.surface("no_such_tissue", 0.4).unwrap(), None);
    assert!(m.surface("lens", 0.0).is_err());
}

#[test]
fn surface_resolution_is_set_in_millimetres() {
    // Halving the edge length at least doubles the triangles (the angular step follows
    // max_edge_mm; the profile step too, except where the 0.002 mm chord tolerance already
    // asks for more), no edge is much longer than asked, and every resolution keeps the
    // Pappus volume to 0.5 %.
    let m = schematic(SchematicEye::Navarro, None).unwrap();
    let count = |e: f64| -> usize {
        let s = m.surfaces(e).unwrap();
        for (name, mesh) in &s {
            let t = m.tissue(name).unwrap();
            let err = (mesh.volume() - t.volume_mm3).abs() / t.volume_mm3;
            assert!(err < 0.005, "{name} at {e} mm: {err}");
            let longest = mesh
                .triangles
                .iter()
                .flat_map(|t| (0..3).map(move |k| (t[k] as usize, t[(k + 1) % 3] as usize)))
                .map(|(a, b)| (mesh.vertices[a] - mesh.vertices[b]).norm())
                .fold(0.0, f64::max);
            assert!(longest <= 1.5 * e, "{name} at {e} mm: edge {longest}");
        }
        s.iter().map(|x| x.1.triangles.len()).sum()
    };
    let (a, b) = (count(1.0), count(0.5));
    let ratio = b as f64 / a as f64;
    assert!((1.8..5.0).contains(&ratio), "{a} -> {b}: {ratio}");
    assert!(b < 300_000, "{b} triangles at 0.5 mm");
}

#[test]
fn bad_inputs_give_named_errors() {
    let hp = navarro();
    let good = synth(&hp, 0.0, 20.0, Point2::new(300.0, 300.0), 1.0);
    let spec = ModelSpec::default();

    let mut c = good.clone();
    c.remove("globe_inner");
    assert!(
        matches!(build(&c, &spec), Err(ModelError::MissingStructure { name, .. }) if name == "globe_inner")
    );

    let mut c = good.clone();
    c.insert(
        "lens".into(),
        vec![vec![Point2::new(1.0, 1.0), Point2::new(2.0, 2.0)]],
    );
    assert!(matches!(build(&c, &spec), Err(ModelError::EmptyStructure { name }) if name == "lens"));

    let mut c = good.clone();
    c.remove("lens");
    let mut s = spec.clone();
    s.axis.structures = vec!["lens".into()];
    assert!(matches!(
        build(&c, &s),
        Err(ModelError::TooFewPoints { .. })
    ));

    let mut s = spec.clone();
    s.features = Features(BTreeMap::from([("retina".into(), vec![[1.0, 2.0]])]));
    let e = build(&good, &s).unwrap_err();
    assert!(
        matches!(&e, ModelError::UnknownName { name, .. } if name == "retina"),
        "{e}"
    );
    assert!(matches!(
        Features::from_json("{\"lens\": [1, 2]}"),
        Err(ModelError::FeaturesParse(_))
    ));
    // A repeated structure is refused (the last list silently replaced the first).
    let e = Features::from_json("{\"iris\": [[1, 2]], \"lens\": [], \"iris\": []}")
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"iris\" appears twice"), "{e}");
    let f = Features::from_json("{\"iris\": [[1, 2]], \"lens\": []}").unwrap();
    assert_eq!(f.0["iris"], vec![[1.0, 2.0]]);
    // Values that would make the model far too large to sample: refused by name.
    let mut s = spec.clone();
    s.model.sample_mm = 1e-6;
    assert!(build(&good, &s)
        .unwrap_err()
        .to_string()
        .contains("sample_mm"));
    let mut s = spec.clone();
    s.model.limbus = Some(eyeforge_model::LimbusSpec {
        r_mm: None,
        point_px: Some([1e300, 1e300]),
    });
    assert!(build(&good, &s).unwrap_err().to_string().contains("limbus"));
    let mut s = spec.clone();
    s.scale.circumference_mm = 1e9;
    let e = build(&good, &s).unwrap_err().to_string();
    // Beyond any eye's size, the spec itself is refused, naming the key and the range.
    assert!(
        e.contains("[scale] circumference_mm") && e.contains("outside 1-1000"),
        "{e}"
    );
    // A pick far off its structure's contour (here 5 mm behind the globe) is refused, not
    // splined across the section; within max_correction_mm it is a correction point.
    let pole = good["globe_outer"][0]
        .iter()
        .copied()
        .max_by(|a, b| a.x.total_cmp(&b.x))
        .unwrap();
    for (offset_mm, refused) in [(5.0, true), (1.0, false)] {
        let mut s = spec.clone();
        s.features = Features(BTreeMap::from([(
            "globe_outer".into(),
            vec![[pole.x + offset_mm * 20.0, pole.y]],
        )]));
        let r = build(&good, &s);
        if refused {
            let e = r.unwrap_err().to_string();
            assert!(
                e.contains("features.json globe_outer[0]")
                    && e.contains("max_correction_mm")
                    && e.contains("100.0 px")
                    && !e.contains('\n'),
                "{e}"
            );
        } else {
            let m = r.unwrap();
            assert!(
                m.measurements.axial_length.unwrap() > 24.0,
                "the correction is used"
            );
        }
    }

    let mut c = good.clone();
    let bow = vec![
        Point2::new(0.0, 0.0),
        Point2::new(10.0, 10.0),
        Point2::new(10.0, 0.0),
        Point2::new(0.0, 10.0),
    ];
    c.insert("iris".into(), vec![bow]);
    let e = build(&c, &spec).unwrap_err();
    assert!(
        matches!(&e, ModelError::BadProfile { name, .. } if name == "iris"),
        "{e}"
    );

    // Lens moved 30 mm behind the globe along the axis.
    let mut c = good.clone();
    let moved: Vec<Vec<Point2>> = c["lens"]
        .iter()
        .map(|p| p.iter().map(|q| Point2::new(q.x + 600.0, q.y)).collect())
        .collect();
    c.insert("lens".into(), moved);
    let mut s = spec.clone();
    s.axis.structures = vec!["globe_outer".into(), "globe_inner".into()];
    s.axis.anterior = Some(eyeforge_model::AnteriorHint::MinusX);
    let e = build(&c, &s).unwrap_err();
    assert!(
        matches!(&e, ModelError::Impossible(m) if m.contains("lens")),
        "{e}"
    );

    // globe_inner larger than globe_outer.
    let mut c = good.clone();
    let big: Vec<Vec<Point2>> = c["globe_outer"]
        .iter()
        .map(|p| {
            p.iter()
                .map(|q| Point2::new(300.0 + 1.2 * (q.x - 300.0), 300.0 + 1.2 * (q.y - 300.0)))
                .collect()
        })
        .collect();
    c.insert("globe_inner".into(), big);
    let e = build(&c, &s).unwrap_err();
    assert!(matches!(&e, ModelError::Impossible(_)), "{e}");

    let mut s = spec.clone();
    s.scale.method = ScaleMethod::PxPerMm;
    assert!(
        matches!(build(&good, &s), Err(ModelError::BadSpec { field, .. }) if field.contains("px_per_mm"))
    );
    assert!(serde_json::from_str::<ModelSpec>(r#"{"model": {"halves": "upper"}}"#).is_err());
    assert!(matches!(
        "helmholtz".parse::<SchematicEye>(),
        Err(ModelError::UnknownSchematic(_))
    ));
    let mut s = spec.clone();
    s.tissue.insert(
        "sclera".into(),
        eyeforge_model::TissueSpec {
            source: "navarro".into(),
            ..Default::default()
        },
    );
    assert!(matches!(s.validate(), Err(ModelError::BadSpec { .. })));
}

// The features.json parser and the model build from arbitrary picks (the workbench sends every
// dragged point to `build_prepared`): never a panic, only a one-line error or a valid model.
proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

    #[test]
    fn features_json_never_panics_on_mutated_text(
        pos in 0usize..60,
        byte in proptest::prelude::any::<u8>(),
        cut in 0usize..61,
    ) {
        const OK: &str = r#"{"lens": [[360.5, 310.0], [372, 330]], "iris": [[1e3, -2]]}"#;
        let mut bytes = OK.as_bytes().to_vec();
        bytes[pos.min(OK.len() - 1)] = byte;
        bytes.truncate(cut.max(1).min(bytes.len()));
        let text = String::from_utf8_lossy(&bytes);
        match Features::from_json(&text) {
            Ok(f) => {
                if let Err(e) = f.validate() {
                    proptest::prop_assert!(!e.to_string().contains('\n'), "{e}");
                }
            }
            Err(e) => {
                proptest::prop_assert!(matches!(e, ModelError::FeaturesParse(_)));
                proptest::prop_assert!(!e.to_string().contains('\n'), "{e}");
            }
        }
    }

    #[test]
    fn arbitrary_picks_build_a_valid_model_or_a_one_line_error(
        picks in proptest::collection::vec(
            (0usize..5, -60.0f64..60.0, -60.0f64..60.0, 0u8..4),
            1..12,
        ),
    ) {
        let prep = prepared();
        // Each pick: a structure, and a point near its contour (a random vertex moved by up to
        // 60 px), on the axis, or far off the image.
        let names = eyeforge_model::STRUCTURES;
        let contours = &prep.1;
        let mut f: BTreeMap<StructureName, Vec<[f64; 2]>> = BTreeMap::new();
        for (k, (s, dx, dy, how)) in picks.into_iter().enumerate() {
            let name = names[s];
            let c = &contours[name][0];
            let v = c[(k * 37 + s * 11) % c.len()];
            let p = match how {
                0 | 1 => [v.x + dx, v.y + dy],
                2 => [300.0 + dx * 10.0, 300.0 + dy * 0.01],
                _ => [dx * 1e6, dy * 1e6],
            };
            f.entry(StructureName::from(name)).or_default().push(p);
        }
        let mut spec = prep.2.clone();
        spec.features = Features(f);
        let far = spec.features.0.iter().any(|(name, pts)| {
            pts.iter().any(|p| {
                let p = Point2::new(p[0], p[1]);
                let d = contours[name.as_str()]
                    .iter()
                    .filter_map(|c| eyeforge_geometry::nearest_on_polyline(p, c, true))
                    .map(|n| n.distance)
                    .fold(f64::INFINITY, f64::min);
                d > spec.model.max_correction_mm * 20.0
            })
        });
        match build_prepared(&prep.0, &spec) {
            Ok(m) => {
                proptest::prop_assert!(!far, "a pick beyond max_correction_mm was accepted");
                for t in &m.tissues {
                    proptest::prop_assert!(t.region.len() >= 3, "{}: {} points", t.name, t.region.len());
                    proptest::prop_assert!(
                        t.volume_mm3.is_finite() && t.volume_mm3 > 0.0 && t.area_mm2 > 0.0,
                        "{}: volume {} area {}", t.name, t.volume_mm3, t.area_mm2
                    );
                    proptest::prop_assert!(t.region.iter().all(|p| p.x >= -1e-9 && p.y.is_finite()));
                }
            }
            Err(e) => {
                let e = e.to_string();
                proptest::prop_assert!(!e.contains('\n'), "{e}");
                proptest::prop_assert_eq!(far, e.contains("max_correction_mm"), "{}", e);
            }
        }
    }
}

/// The Navarro eye's synthetic section (axis along +x, apex at (300, 300), 20 px/mm),
/// prepared once for the property test.
fn prepared() -> &'static (eyeforge_model::Prepared, Contours, ModelSpec) {
    static P: std::sync::OnceLock<(eyeforge_model::Prepared, Contours, ModelSpec)> =
        std::sync::OnceLock::new();
    P.get_or_init(|| {
        let c = synth(&navarro(), 0.0, 20.0, Point2::new(300.0, 300.0), 1.0);
        let mut spec = ModelSpec::default();
        spec.scale.method = ScaleMethod::PxPerMm;
        spec.scale.px_per_mm = Some(20.0);
        (prepare(&c, &spec).unwrap(), c, spec)
    })
}

/// An iris that touches nothing (here a small blob in the middle of the vitreous, farther from
/// the ciliary body and the wall than the repairs reach) is an assembly error that names its
/// place in millimetres and in the image's pixels, on both sides of the axis.
#[test]
fn an_assembly_error_names_its_place() {
    let hp = navarro();
    let mut c = synth(&hp, 0.0, 20.0, Point2::new(300.0, 300.0), 1.0);
    let square = |s: f64| -> Vec<Point2> {
        [(3.0, 15.0), (3.3, 15.0), (3.3, 15.3), (3.0, 15.3)]
            .iter()
            .map(|&(r, z)| Point2::new(300.0 + 20.0 * z, 300.0 + 20.0 * s * r))
            .collect()
    };
    c.insert("iris".into(), vec![square(1.0), square(-1.0)]);
    let e = build(&c, &ModelSpec::default()).unwrap_err();
    let ModelError::Assembly { at, at_px, .. } = &e else {
        panic!("{e}");
    };
    let at = at.expect("a place");
    // Millimetres at the model's scale (the default circumference, not the 20 px/mm drawn).
    assert!(
        (at.x - 3.15).abs() < 0.5 && (at.y - 15.15).abs() < 0.5,
        "{at:?}"
    );
    assert_eq!(at_px.len(), 2);
    let want = [Point2::new(603.0, 363.0), Point2::new(603.0, 237.0)];
    for w in want {
        assert!(
            at_px.iter().any(|p| (p - w).norm() < 5.0),
            "{w:?} not in {at_px:?}"
        );
    }
    let text = e.to_string();
    assert!(text.contains("iris lies entirely inside it"), "{text}");
    assert!(text.contains("image pixels ("), "{text}");
}
