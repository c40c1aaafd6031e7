//! Writes a few phantoms to /tmp/phantom-look/ (development aid).
use eyeforge_phantom::{generate, Damage, PhantomParams, Style};

fn main() {
    let out = std::path::Path::new("/tmp/phantom-look");
    std::fs::create_dir_all(out).unwrap();
    let args: Vec<String> = std::env::args().collect();
    let ppm: f64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20.0);
    let all = Damage {
        wall_deformation: true,
        lens_tilt: true,
        lens_cracks: true,
        retina_fold: true,
        wall_tear: true,
    };
    let cases = [
        ("histo", Style::Histology, Damage::default(), 1u64, None),
        ("cryo", Style::Cryosection, Damage::default(), 2, None),
        ("histo_damage", Style::Histology, all, 3, None),
        ("cryo_damage", Style::Cryosection, all, 4, None),
        ("histo_thick", Style::Histology, all, 5, Some(2.2)),
        ("cryo_thin", Style::Cryosection, all, 6, Some(0.45)),
    ];
    for (name, style, damage, seed, thickness) in cases {
        let p = PhantomParams {
            seed,
            style,
            damage,
            section_thickness: thickness,
            px_per_mm: ppm,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let ph = generate(&p).unwrap();
        println!("{name}: {}x{} in {:?}", ph.width, ph.height, t.elapsed());
        let img = image::RgbImage::from_raw(ph.width, ph.height, ph.rgb.clone()).unwrap();
        img.save(out.join(format!("{name}_{ppm}.png"))).unwrap();
        // crops: anterior segment (around the right iris root) and posterior pole
        let iris = &ph.truth.structures[3].polygons[0];
        let c0 = iris
            .iter()
            .fold([0.0, 0.0], |a, q| [a[0] + q[0], a[1] + q[1]]);
        let c0 = [c0[0] / iris.len() as f64, c0[1] / iris.len() as f64];
        let pp = ph.truth.posterior_pole_px;
        for (tag, c) in [("ant", c0), ("post", pp)] {
            let s = 640u32.min(ph.width).min(ph.height);
            let x = (c[0] as i64 - s as i64 / 2).clamp(0, (ph.width - s) as i64) as u32;
            let y = (c[1] as i64 - s as i64 / 2).clamp(0, (ph.height - s) as i64) as u32;
            let crop = image::imageops::crop_imm(&img, x, y, s, s).to_image();
            crop.save(out.join(format!("{name}_{ppm}_{tag}.png")))
                .unwrap();
        }
        let lab = image::GrayImage::from_raw(
            ph.width,
            ph.height,
            ph.labels.as_slice().iter().map(|l| l * 25).collect(),
        )
        .unwrap();
        lab.save(out.join(format!("{name}_{ppm}_labels.png")))
            .unwrap();
    }
}
