//! Writes the STEP file and the .geo script of a schematic eye:
//! `cargo run -p eyeforge-cad --example export -- navarro out.step out.geo [size_mm] [order]`.
use std::str::FromStr;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let eye = eyeforge_model::SchematicEye::from_str(args.get(1).map_or("navarro", |s| s))
        .expect("schematic eye name");
    let m = eyeforge_model::schematic(eye, None).expect("schematic model");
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
    for t in &m.tissues {
        println!("{} {}", t.name, t.volume_mm3);
    }
}
