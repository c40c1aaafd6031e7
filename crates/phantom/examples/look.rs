//! Writes a few phantoms to /tmp/phantom-look/ (development aid).
use eyeforge_phantom::{generate, Damage, PhantomParams, Style};

fn main() {
    let out = std::path::Path::new("/tmp/phantom-look");
    std::fs::create_dir_all(out).unwrap();
    let args: Vec<String> = std::env::args().collect();
    let ppm: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let all = Damage { wall_deformation: true, lens_tilt: true, lens_cracks: true, retina_fold: true };
    let cases = [
        ("histo", Style::Histology, Damage::default(), 1u64),
        ("cryo", Style::Cryosection, Damage::default(), 2),
        ("histo_damage", Style::Histology, all, 3),
        ("cryo_damage", Style::Cryosection, all, 4),
    ];
    for (name, style, damage, seed) in cases {
        let p = PhantomParams { seed, style, damage, px_per_mm: ppm, ..Default::default() };
        let t = std::time::Instant::now();
        let ph = generate(&p).unwrap();
        println!("{name}: {}x{} in {:?}", ph.width, ph.height, t.elapsed());
        let img = image::RgbImage::from_raw(ph.width, ph.height, ph.rgb.clone()).unwrap();
        img.save(out.join(format!("{name}_{ppm}.png"))).unwrap();
        let lab = image::GrayImage::from_raw(ph.width, ph.height, ph.labels.as_slice().iter().map(|l| l * 25).collect()).unwrap();
        lab.save(out.join(format!("{name}_{ppm}_labels.png"))).unwrap();
    }
}
