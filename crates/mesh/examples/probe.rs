use eyeforge_mesh::{
    domain::Domain,
    mesh2::{mesh2, Mesh2Options},
    quality::quality,
};
use std::collections::BTreeMap;
fn main() {
    let model = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
    for c in &model.chains {
        println!(
            "chain {} {}|{} n={} kind={:?}",
            c.id,
            c.left,
            c.right,
            c.samples.len(),
            c.kind
        );
    }
    let d = Domain::from_model(&model).unwrap();
    let refv: BTreeMap<String, f64> = model
        .tissues
        .iter()
        .map(|t| (t.name.clone(), t.volume_mm3))
        .collect();
    for size in [1.0, 0.5, 0.25] {
        let t = std::time::Instant::now();
        let m = mesh2(
            &d,
            &Mesh2Options {
                size,
                ..Default::default()
            },
        )
        .unwrap();
        let el = t.elapsed();
        let q = quality(&m.mesh, Some(&refv));
        println!("size {size}: {:?}\n{}", el, q.table());
        for b in &m.mesh.boundaries {
            println!(
                "  {} ({}|{}) faces {}",
                b.name,
                b.owner,
                b.other,
                b.faces.len()
            );
        }
        println!("{:?}", m.mesh.warnings);
    }
}
