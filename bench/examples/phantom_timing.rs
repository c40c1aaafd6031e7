//! Times phantom generation at 1024² and 4096² (development aid):
//! `cargo run --release -p eyeforge-bench --example phantom_timing`.
use eyeforge_phantom::{generate, Damage, PhantomParams};

fn main() {
    let all = Damage {
        wall_deformation: true,
        lens_tilt: true,
        lens_cracks: true,
        retina_fold: true,
        wall_tear: true,
    };
    for (size, ppm) in [(1024u32, 30.0), (4096, 60.0)] {
        for jpeg in [None, Some(90)] {
            let p = PhantomParams {
                size: Some((size, size)),
                px_per_mm: ppm,
                damage: all,
                jpeg_quality: jpeg,
                ..Default::default()
            };
            let _ = generate(&p).unwrap();
            let t = std::time::Instant::now();
            let ph = generate(&p).unwrap();
            println!(
                "{}x{} @ {ppm} px/mm, jpeg {:?}: {:?}",
                ph.width,
                ph.height,
                jpeg,
                t.elapsed()
            );
        }
    }
}
