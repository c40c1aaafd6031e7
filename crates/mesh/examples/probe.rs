use eyeforge_mesh::{
    domain::Domain,
    mesh2::{mesh2, Mesh2Options},
    mesh3::{revolve, Elements, Mesh3Options},
    quality::quality,
};
use std::collections::BTreeMap;
fn main() {
    let model = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
    let d = Domain::from_model(&model).unwrap();
    let refv: BTreeMap<String, f64> = model
        .tissues
        .iter()
        .map(|t| (t.name.clone(), t.volume_mm3))
        .collect();
    let args: Vec<String> = std::env::args().collect();
    let size: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let order: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1);
    let el = if args.get(3).map(|s| s == "wedge").unwrap_or(false) {
        Elements::Wedge
    } else {
        Elements::Tet
    };
    let sector: f64 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(360.0);
    let m = mesh2(
        &d,
        &Mesh2Options {
            size,
            order,
            ..Default::default()
        },
    )
    .unwrap();
    let t = std::time::Instant::now();
    let m3 = revolve(
        &m,
        &Mesh3Options {
            size,
            order,
            elements: el,
            sector_deg: sector,
            ..Default::default()
        },
    )
    .unwrap();
    let dt = t.elapsed();
    let refs: BTreeMap<String, f64> = refv
        .iter()
        .map(|(k, v)| (k.clone(), v * sector / 360.0))
        .collect();
    let t2 = std::time::Instant::now();
    let q = quality(&m3, Some(&refs));
    println!(
        "revolve {:?} ({:.2} M el/s), quality {:?}\n{}",
        dt,
        m3.num_elements() as f64 / dt.as_secs_f64() / 1e6,
        t2.elapsed(),
        q.table()
    );
    for t in &q.tissues {
        if t.inverted > 0 {
            println!("INVERTED {} {}", t.name, t.inverted);
        }
    }
    for b in &m3.boundaries {
        println!(
            "  {} ({}|{}) faces {} nodes {}",
            b.name,
            b.owner,
            b.other,
            b.faces.len(),
            b.nodes.len()
        );
    }
}
