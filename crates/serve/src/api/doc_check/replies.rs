//! The HTTP replies against `assets/openapi.json`: a sample of every reply type, checked
//! against the documented schema of each route that answers it.

use super::*;

/// Follows `$ref`s to the schema they name.
fn resolve<'a>(doc: &'a Value, mut schema: &'a Value) -> &'a Value {
    while let Some(r) = schema.get("$ref").and_then(Value::as_str) {
        let name = r
            .strip_prefix("#/components/schemas/")
            .unwrap_or_else(|| panic!("a local schema reference: {r}"));
        schema = &doc["components"]["schemas"][name];
        assert!(!schema.is_null(), "{r} names no schema");
    }
    schema
}

/// `schema` with its `allOf` parts merged into one object schema (properties, required and
/// `additionalProperties` together, `nullable` its own), as the replies
/// built with `#[serde(flatten)]` are documented.
fn merged(doc: &Value, schema: &Value) -> Value {
    let schema = resolve(doc, schema);
    let Some(parts) = schema.get("allOf").and_then(Value::as_array) else {
        return schema.clone();
    };
    let mut out = serde_json::Map::new();
    let (mut props, mut required) = (serde_json::Map::new(), Vec::new());
    for p in parts {
        let p = merged(doc, p);
        for key in ["type", "additionalProperties"] {
            if let Some(v) = p.get(key) {
                out.insert(key.into(), v.clone());
            }
        }
        if let Some(ps) = p.get("properties").and_then(Value::as_object) {
            props.extend(ps.clone());
        }
        required.extend(
            p.get("required")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default(),
        );
    }
    if !props.is_empty() {
        out.insert("properties".into(), Value::Object(props));
    }
    out.insert("required".into(), Value::Array(required));
    if let Some(n) = schema.get("nullable") {
        out.insert("nullable".into(), n.clone());
    }
    Value::Object(out)
}

/// Where `value` (at `at`) departs from `schema`: an undocumented key, a required key
/// missing, a null where the schema is not nullable, another type or enum value, or an
/// object whose schema names neither its properties nor `additionalProperties`.
fn departures(doc: &Value, at: &str, value: &Value, schema: &Value, out: &mut Vec<String>) {
    let schema = merged(doc, schema);
    if value.is_null() {
        if schema.get("nullable") != Some(&Value::Bool(true)) {
            out.push(format!("{at}: null, but the schema is not nullable"));
        }
        return;
    }
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            "integer" => value.is_i64() || value.is_u64(),
            "number" => value.is_number(),
            other => panic!("{at}: schema type {other:?}"),
        };
        if !ok {
            out.push(format!("{at}: {value} is not of type {t}"));
            return;
        }
    }
    if let Some(allowed) = schema.get("enum").and_then(Value::as_array) {
        if !allowed.contains(value) {
            out.push(format!(
                "{at}: {value} is none of the documented {allowed:?}"
            ));
        }
    }
    match value {
        Value::Object(obj) => {
            let props = schema.get("properties").and_then(Value::as_object);
            let extra = schema.get("additionalProperties");
            if props.is_none() && extra.is_none() {
                out.push(format!(
                    "{at}: an object whose properties are not documented"
                ));
                return;
            }
            for (k, v) in obj {
                match (props.and_then(|p| p.get(k)), extra) {
                    (Some(s), _) => departures(doc, &format!("{at}.{k}"), v, s, out),
                    (None, Some(s)) if s.is_object() => {
                        departures(doc, &format!("{at}.{k}"), v, s, out)
                    }
                    (None, Some(Value::Bool(true))) => {}
                    (None, _) => out.push(format!("{at}: key {k:?} is not documented")),
                }
            }
            for r in schema["required"].as_array().into_iter().flatten() {
                let r = r.as_str().expect("a required key");
                if !obj.contains_key(r) {
                    out.push(format!("{at}: required key {r:?} is missing"));
                }
            }
        }
        Value::Array(items) => {
            if let Some(s) = schema.get("items") {
                for (i, v) in items.iter().enumerate() {
                    departures(doc, &format!("{at}[{i}]"), v, s, out);
                }
            }
        }
        _ => {}
    }
}

/// The documented JSON schema of `method path`'s `status` reply.
fn reply_schema<'a>(doc: &'a Value, method: &str, path: &str, status: &str) -> &'a Value {
    let s =
        &doc["paths"][path][method]["responses"][status]["content"]["application/json"]["schema"];
    assert!(
        !s.is_null(),
        "{method} {path} {status}: no JSON schema documented"
    );
    s
}

/// A session's summary with every optional part present.
fn sample_summary() -> SessionSummary {
    SessionSummary {
        origin: Origin::Phantom {
            seed: 1,
            style: Style::default(),
            px_per_mm: 20.0,
            init: crate::session::PhantomInit::Rough,
        },
        image: Some(ImageSummary {
            name: "slice.png".into(),
            width: 600,
            height: 500,
        }),
        px_per_mm: Some(20.0),
        structures: vec![StructureSummary {
            name: StructureName::from("lens"),
            evolve: Some(Evolve::Grow),
            init: vec![InitShape::Circle([300.0, 250.0, 40.0])],
            params: Params::default(),
            snap: false,
        }],
        running: false,
        segmented: true,
        model: false,
        model_error: Some("no axis".into()),
        features: 1,
    }
}

fn sample_point() -> ManualPoint {
    ManualPoint {
        structure: StructureName::from("lens"),
        index: 0,
        picked: [1.0, 2.0],
        position: [1.5, 2.0],
        snapped: true,
        distance_px: Some(0.5),
    }
}

fn sample_overlay() -> Overlay {
    Overlay {
        axis: Some(AxisView {
            apex: [1.0, 2.0],
            pole: [3.0, 4.0],
            direction: [1.0, 0.0],
            angle_deg: 0.0,
            method: "points".into(),
            manual: true,
        }),
        px_per_mm: Some(20.0),
        half: Some(HalfChoice::Mean),
        chains: vec![ChainView {
            id: 0,
            left: Side::Tissue(TissueName::from("lens")),
            right: Side::Outside,
            kind: ChainKind::Spline,
            sides: vec![vec![[1.0, 2.0]]],
            knots: vec![vec![[1.0, 2.0]]],
        }],
        manual: vec![sample_point()],
        snap_radius_px: 8.0,
        model_error: Some("no axis".into()),
        model_error_at: vec![[1.0, 2.0]],
        warnings: vec!["w".into()],
        build_ms: Some(12.0),
    }
}

fn sample_table() -> MeasurementTable {
    MeasurementTable {
        measurements: vec![MeasurementRow {
            quantity: "axial_length".into(),
            value_mm: Some(24.0),
            norms: vec![("Gullstrand".into(), 24.4)],
            range_mm: Some([22.0, 26.0]),
            within_range: Some(true),
            definition: "corneal apex to posterior pole",
        }],
        tissues: [(
            TissueName::from("lens"),
            TissueRow {
                source: "image".into(),
                colour: [1, 2, 3],
                area_mm2: 1.0,
                volume_mm3: 2.0,
                surface_area_mm2: 3.0,
            },
        )]
        .into(),
        scale: Some(ScaleInfo {
            method: ScaleMethod::Circumference,
            px_per_mm: 20.0,
            measured_px: Some(1500.0),
            reference_mm: Some(75.0),
        }),
        asymmetry_mm: Some(0.1),
    }
}

fn sample_edit() -> EditReply {
    EditReply {
        point: Some(sample_point()),
        overlay: sample_overlay(),
        measurements: Some(sample_table()),
        server_ms: 3.0,
    }
}

fn sample_contours() -> Vec<ContourView> {
    vec![ContourView {
        hole: false,
        points: vec![[1.0, 2.0]],
    }]
}

fn sample_segmentation() -> SegmentationReply {
    SegmentationReply {
        width: 600,
        height: 500,
        px_per_mm: Some(20.0),
        structures: vec![StructureRun {
            name: StructureName::from("lens"),
            iterations: 10,
            stopped_by: eyeforge_pipeline::levelset::StopReason::Converged,
            area_px: 1.0,
            enclosed_area_px: 1.0,
            seconds: 0.5,
            warnings: vec!["w".into()],
            contours: sample_contours(),
            wall_cuts: vec![sample_cut()],
        }],
    }
}

/// `x` as the client receives it.
fn v<T: serde::Serialize>(x: &T) -> Value {
    serde_json::to_value(x).expect("a reply serialises")
}

/// The operations that answer a reply: method, path, status.
type Ops = &'static [(&'static str, &'static str, &'static str)];

/// A sample of every JSON reply with the operations that answer it: hand-made ones with
/// every optional field set (so that what they hold is checked too), and a schematic
/// session's own, whose absent parts are null.
fn every_reply() -> Vec<(Ops, Value)> {
    const S: &str = "/api/sessions/{id}";
    let schematic = crate::session::schematic_session(SchematicEye::ALL[0], None).unwrap();
    let t0 = std::time::Instant::now();
    let summaries: Ops = &[
        ("get", S, "200"),
        ("put", "/api/sessions/{id}/structures/{name}", "200"),
        ("delete", "/api/sessions/{id}/structures/{name}", "200"),
        ("put", "/api/sessions/{id}/defaults", "200"),
    ];
    let created: Ops = &[
        ("post", "/api/sessions", "201"),
        ("post", "/api/sessions", "200"),
        ("post", "/api/sessions/upload", "201"),
    ];
    let overlays: Ops = &[
        ("get", "/api/sessions/{id}/overlay", "200"),
        ("get", "/api/sessions/{id}/features", "200"),
        ("put", "/api/sessions/{id}/model-spec", "200"),
    ];
    let edits: Ops = &[
        ("put", "/api/sessions/{id}/axis", "200"),
        ("delete", "/api/sessions/{id}/axis", "200"),
        ("post", "/api/sessions/{id}/features", "200"),
        (
            "put",
            "/api/sessions/{id}/features/{structure}/{index}",
            "200",
        ),
        (
            "delete",
            "/api/sessions/{id}/features/{structure}/{index}",
            "200",
        ),
    ];
    let measurements: Ops = &[("get", "/api/sessions/{id}/measurements", "200")];
    let meshes: Ops = &[
        ("post", "/api/sessions/{id}/mesh", "200"),
        ("get", "/api/sessions/{id}/mesh", "200"),
    ];
    let sims: Ops = &[
        ("post", "/api/sessions/{id}/sim", "200"),
        ("get", "/api/sessions/{id}/sim", "200"),
    ];
    let sim = SimReply {
        info: SimInfo {
            tissue: TissueName::from("lens"),
            vertices: 3,
            triangles: 1,
            simplified_from: Some(1200),
            fixed: 1,
            integrator: "implicit",
            dt_ms: 1.0,
            frame_interval_ms: 30.0,
            max_drag_mm: 3.0,
            mass_g: 0.2,
            material: eyeforge_pipeline::sim::Material::default(),
            setup_seconds: 0.1,
        },
        rest: vec![0.0; 9],
        triangles: vec![[0, 1, 2]],
        fixed: vec![0],
        state: Event::SimFrame(SimFrame {
            held: Some(1),
            error: Some("reset".into()),
            positions: vec![0.0; 9],
            ..SimFrame::default()
        }),
    };
    let mut sim_resting = sim.clone();
    sim_resting.info.simplified_from = None;
    sim_resting.state = Event::SimFrame(SimFrame::default());
    vec![
        (
            &[("get", "/api/health", "200")],
            v(&Health {
                ok: true,
                version: "0.1.0",
            }),
        ),
        (
            &[("get", "/api/files", "200")],
            v(&FileList {
                files: vec![FileEntry {
                    path: "a/slice.png".into(),
                    kind: "image",
                }],
            }),
        ),
        (
            &[("get", "/api/parameters", "200")],
            v(&crate::params::parameter_docs()),
        ),
        (
            &[("get", "/api/schematic-eyes", "200")],
            v(&SchematicEye::ALL
                .iter()
                .map(|e| e.name())
                .collect::<Vec<_>>()),
        ),
        (
            created,
            v(&Created {
                id: "0".repeat(32),
                summary: sample_summary(),
            }),
        ),
        (
            &[("get", "/api/sessions", "200")],
            v(&SessionList {
                autosave: crate::autosave::DIR,
                sessions: vec![SessionRow {
                    meta: crate::autosave::Meta {
                        id: "0".repeat(32),
                        origin: Origin::Upload {
                            name: "a.png".into(),
                        },
                        image: Some("a.png".into()),
                        updated: 1,
                        segmented: true,
                        model: true,
                    },
                    live: false,
                }],
            }),
        ),
        (summaries, v(&sample_summary())),
        (summaries, v(&SessionSummary::of(&schematic))),
        (
            &[("get", "/api/sessions/{id}/spec", "200")],
            v(&SpecReply {
                toml: Some("image = \"slice.png\"".into()),
                segment: Some(SegmentSpec {
                    image: "slice.png".into(),
                    px_per_mm: Some(20.0),
                    max_pixels: None,
                    ignore_orientation: false,
                    defaults: Params::default(),
                    structures: Vec::new(),
                }),
                model_spec: ModelSpec::default(),
                surfaces: SurfaceSpec::default(),
                features: Features::default(),
                segmentation_revision: Some(2),
            }),
        ),
        (
            &[("put", "/api/sessions/{id}/spec", "200")],
            v(&SpecEdit {
                edit: sample_edit(),
                summary: sample_summary(),
                segmentation: Some(sample_segmentation()),
            }),
        ),
        (
            &[("put", "/api/sessions/{id}/spec", "200")],
            v(&SpecEdit {
                edit: EditReply::of(&schematic, None, t0),
                summary: SessionSummary::of(&schematic),
                segmentation: None,
            }),
        ),
        (
            &[(
                "post",
                "/api/sessions/{id}/structures/{name}/contour",
                "200",
            )],
            v(&ContourEditReply {
                edit: sample_edit(),
                structure: EditedStructure {
                    name: StructureName::from("lens"),
                    contours: sample_contours(),
                    enclosed_area_px: 1.0,
                    hand_edits: 1,
                },
                segmentation_revision: Some(3),
            }),
        ),
        (
            overlays,
            v(&OverlayReply {
                overlay: sample_overlay(),
            }),
        ),
        (
            overlays,
            v(&OverlayReply {
                overlay: schematic.overlay(),
            }),
        ),
        (
            &[("post", "/api/sessions/{id}/auto-init", "200")],
            v(&AutoInit {
                summary: sample_summary(),
                notes: vec!["found the globe".into()],
            }),
        ),
        (
            &[("post", "/api/sessions/{id}/segment", "202")],
            v(&Started { started: true }),
        ),
        (
            &[("post", "/api/sessions/{id}/segment/stop", "200")],
            v(&Stopping { stopping: false }),
        ),
        (
            &[("get", "/api/sessions/{id}/segmentation", "200")],
            v(&sample_segmentation()),
        ),
        (edits, v(&sample_edit())),
        (edits, v(&EditReply::of(&schematic, None, t0))),
        (measurements, v(&sample_table())),
        (
            measurements,
            v(&MeasurementTable::of(schematic.model().unwrap())),
        ),
        (
            &[("get", "/api/sessions/{id}/surfaces", "200")],
            v(&SurfacesJson {
                units: "mm",
                surfaces: vec![SurfaceJson {
                    tissue: TissueName::from("lens"),
                    vertices: vec![[0.0, 1.0, 2.0]],
                    triangles: vec![[0, 0, 0]],
                }],
            }),
        ),
        (
            &[("post", "/api/sessions/{id}/save", "200")],
            v(&Saved {
                dir: "saved".into(),
                spec: "saved/spec.toml".into(),
                files: vec!["spec.toml".into()],
                replaced: vec!["old.txt".into()],
                reproduce: "eyeforge build saved/spec.toml --out build".into(),
            }),
        ),
        (
            meshes,
            v(&MeshReply {
                spec: eyeforge_pipeline::mesh::MeshSpec::default(),
                report: eyeforge_pipeline::mesh::QualityReport::default(),
                table: "t".into(),
                seconds_2d: 0.1,
                seconds_3d: 0.2,
                warnings: vec!["w".into()],
                files: vec![MeshFile {
                    name: "mesh.msh".into(),
                    bytes: 10,
                    url: format!("{S}/mesh/mesh.msh"),
                }],
            }),
        ),
        (sims, v(&sim)),
        (sims, v(&sim_resting)),
        (
            &[("post", "/api/sessions/{id}/sim/command", "200")],
            v(&Accepted { accepted: true }),
        ),
    ]
}

/// Every reply type serialises to what its operations' schemas document: no key left
/// undocumented, every required key present, nulls only where documented nullable.
#[test]
fn replies_are_the_documented_ones() {
    let doc = doc();
    let mut out = Vec::new();
    for (ops, value) in every_reply() {
        for (method, path, status) in ops {
            let schema = reply_schema(&doc, method, path, status);
            departures(
                &doc,
                &format!("{method} {path} {status}"),
                &value,
                schema,
                &mut out,
            );
        }
    }
    let error = serde_json::to_value(crate::error::ErrorBody {
        error: "e".into(),
        status: 404,
    })
    .unwrap();
    // json! here: a pointer to the documented schema, not a reply.
    let schema = serde_json::json!({"$ref": "#/components/schemas/Error"});
    departures(&doc, "Error", &error, &schema, &mut out);
    assert!(
        out.is_empty(),
        "openapi.json against the replies:\n{}",
        out.join("\n")
    );
}

/// Every documented JSON reply has a sample above, but for the files handed over as they are.
#[test]
fn every_json_reply_has_a_sample() {
    let files = [
        "/api/openapi.json",
        "/api/sessions/{id}/features.json",
        "/api/sessions/{id}/model.json",
        "/api/sessions/{id}/mesh/{file}",
    ];
    let sampled: BTreeSet<(String, String, String)> = every_reply()
        .into_iter()
        .flat_map(|(ops, _)| ops.iter())
        .map(|(m, p, s)| (m.to_string(), p.to_string(), s.to_string()))
        .collect();
    let doc = doc();
    let mut missing = Vec::new();
    for (path, ops) in doc["paths"].as_object().unwrap() {
        if files.contains(&path.as_str()) {
            continue;
        }
        for (method, op) in ops.as_object().unwrap() {
            for (status, r) in op["responses"].as_object().into_iter().flatten() {
                let key = (method.clone(), path.clone(), status.clone());
                if r["content"].get("application/json").is_some() && !sampled.contains(&key) {
                    missing.push(format!("{method} {path} {status}"));
                }
            }
        }
    }
    assert!(
        missing.is_empty(),
        "JSON replies without a sample: {missing:?}"
    );
}

/// The checker itself finds each kind of departure.
#[test]
fn departures_are_found() {
    let doc = doc();
    let schema = serde_json::json!({"$ref": "#/components/schemas/Error"});
    let find = |v: Value| {
        let mut out = Vec::new();
        departures(&doc, "e", &v, &schema, &mut out);
        out
    };
    assert!(find(serde_json::json!({"error": "x", "status": 400})).is_empty());
    // json! here: replies that no type would serialise, to see them refused.
    for bad in [
        serde_json::json!({"error": "x", "status": 400, "more": 1}),
        serde_json::json!({"error": "x"}),
        serde_json::json!({"error": null, "status": 400}),
        serde_json::json!({"error": "x", "status": 1.5}),
    ] {
        assert_eq!(find(bad.clone()).len(), 1, "{bad}");
    }
    let mut out = Vec::new();
    let bare = serde_json::json!({"type": "object"});
    departures(&doc, "bare", &serde_json::json!({"a": 1}), &bare, &mut out);
    assert_eq!(
        out.len(),
        1,
        "an object of undocumented properties: {out:?}"
    );
}
