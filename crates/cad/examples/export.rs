//! Writes the STEP file of a schematic eye: `cargo run -p eyeforge-cad --example export -- navarro out.step`.
use std::str::FromStr;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let eye = eyeforge_model::SchematicEye::from_str(args.get(1).map_or("navarro", |s| s))
        .expect("schematic eye name");
    let out = args.get(2).map_or("eye.step", |s| s);
    let m = eyeforge_model::schematic(eye, None).expect("schematic model");
    let mut f = std::fs::File::create(out).expect("create output");
    eyeforge_cad::write_step(&m, &mut f).expect("write STEP");
    for t in &m.tissues {
        println!("{} {}", t.name, t.volume_mm3);
    }
}
