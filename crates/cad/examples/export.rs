//! Writes the STEP file and the .geo script of a schematic eye or of a model.json:
//! `cargo run -p eyeforge-cad --example export -- navarro|MODEL.json out.step out.geo [size_mm] [order]`.
use std::str::FromStr;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let src = args.get(1).map_or("navarro", |s| s);
    let m: eyeforge_model::Model = if src.ends_with(".json") {
        serde_json::from_str(&std::fs::read_to_string(src).expect("read model.json"))
            .expect("parse model.json")
    } else {
        let eye = eyeforge_model::SchematicEye::from_str(src).expect("schematic eye name");
        eyeforge_model::schematic(eye, None).expect("schematic model")
    };
    let step = args.get(2).map_or("eye.step", |s| s);
    let mut f = std::fs::File::create(step).expect("create STEP output");
    eyeforge_cad::write_step(&m, &mut f).expect("write STEP");
    if let Some(geo) = args.get(3) {
        let opt = eyeforge_cad::GeoOptions {
            size_mm: args.get(4).map_or(1.0, |s| s.parse().expect("size")),
            order: args.get(5).map_or(1, |s| s.parse().expect("order")),
            ..Default::default()
        };
        let mut f = std::fs::File::create(geo).expect("create .geo output");
        eyeforge_cad::write_geo(&m, &opt, &mut f).expect("write .geo");
    }
    let exact = eyeforge_cad::profile::tissue_profiles(&m).expect("profiles");
    for (t, p) in m.tissues.iter().zip(&exact) {
        println!(
            "{} pappus {} exact {}",
            t.name,
            t.volume_mm3,
            p.volume_mm3()
        );
    }
}
