//! Times gmsh meshing the .geo of a schematic eye at several global sizes and prints a table:
//! `cargo run --release -p eyeforge-bench --example gmsh -- [--eye navarro] [--order 1]
//! [--repeats 3] [--sizes 1.0,0.5,0.25]`. gmsh from EYEFORGE_GMSH or PATH.
use std::str::FromStr;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |k: &str| {
        args.iter()
            .position(|a| a == k)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let eye = eyeforge_model::SchematicEye::from_str(&get("--eye").unwrap_or("navarro".into()))
        .expect("schematic eye name");
    let order: u8 = get("--order").map_or(1, |s| s.parse().expect("order"));
    let repeats: usize = get("--repeats").map_or(3, |s| s.parse().expect("repeats"));
    let sizes: Vec<f64> = get("--sizes")
        .unwrap_or("1.0,0.5,0.25".into())
        .split(',')
        .map(|s| s.parse().expect("size"))
        .collect();
    let model = eyeforge_model::schematic(eye, None).expect("schematic model");
    let cmd = match eyeforge_cad::GmshCommand::find() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let dir = std::env::temp_dir().join(format!("eyeforge-gmsh-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    println!(
        "gmsh {} ({}), model {}, order {order}, {repeats} runs per size",
        cmd.version().unwrap_or_default(),
        cmd.gmsh.display(),
        eye.name()
    );
    let rows = eyeforge_bench::gmsh::bench_gmsh(
        &model,
        &sizes,
        order,
        repeats,
        &cmd,
        &eyeforge_cad::RunOptions::default(),
        &dir,
    );
    let _ = std::fs::remove_dir_all(&dir);
    match rows {
        Ok(rows) => {
            print!("{}", eyeforge_bench::gmsh::bench_table(&rows));
            println!();
            print!("{}", eyeforge_bench::gmsh::bench_tissue_table(&rows));
            for r in &rows {
                println!("size {}: wall times {:?} s", r.size_mm, r.wall_all_s);
            }
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
