//! Mutation fuzzing of every parser eyeforge reads a user's file with, and of the image loader.
//!
//! Each [`Target`] starts from valid inputs that eyeforge itself writes (a phantom's spec, a
//! schematic eye's model.json, its surfaces and mesh, small images of every format) and feeds
//! mutations of them to the parser the CLI uses, then, for an input that parses, to the stage
//! after it (a model is validated and meshed; a surface is checked). A run passes when nothing
//! panics and every refusal is a single line, the CLI's promise to a user. The mutations are
//! byte-level (bit flips, cuts, splices, duplicated ranges) and token-level (a number replaced
//! by NaN, infinity, zero or a huge value; a key swapped for another; a line repeated or
//! dropped), from a seeded generator, so that every run can be repeated.
//!
//! `cargo test -p eyeforge-fuzz` runs a bounded number of cases per target (CI);
//! `cargo run --release -p eyeforge-fuzz -- --seconds 30` fuzzes each target for that long and
//! prints the table of the reliability issue: probe, runs, outcome.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use eyeforge_model::{schematic, Features, SchematicEye};
use eyeforge_pipeline::mesh::{mesh_model, parse_model, MeshSpec};
use eyeforge_sim::io::{read_surface, SurfaceFormat};

/// One parser under test: its valid seeds and what a user's bytes go through.
pub struct Target {
    /// What the probe covers, as the table names it.
    pub name: &'static str,
    /// Valid inputs (each must be accepted).
    pub seeds: Vec<Vec<u8>>,
    run: fn(&[u8]) -> Result<(), String>,
}

impl Target {
    /// Runs the target on `input`: `Ok` when accepted, `Err` with the message a user sees.
    ///
    /// # Errors
    /// The parser's (or the next stage's) refusal.
    pub fn run(&self, input: &[u8]) -> Result<(), String> {
        (self.run)(input)
    }
}

/// What a user sees of a parse: nothing when accepted, the message when refused.
fn outcome<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), String> {
    r.map(drop).map_err(|e| e.to_string())
}

fn text(b: &[u8]) -> String {
    // The CLI refuses non-UTF-8 text before parsing; lossy keeps the mutations useful here.
    String::from_utf8_lossy(b).into_owned()
}

fn small_phantom_spec() -> String {
    let ph = eyeforge_phantom::generate(&eyeforge_phantom::PhantomParams {
        seed: 3,
        px_per_mm: 10.0,
        ..eyeforge_phantom::PhantomParams::default()
    })
    .expect("the default phantom generates");
    eyeforge_pipeline::phantom::spec_with(&ph, eyeforge_pipeline::phantom::InitMode::Oracle)
        .expect("a phantom has a spec")
        .to_toml_string()
}

const AUTO_SPEC: &str = "image = \"slice.png\"\n\n[[structure]]\nname = \"globe_outer\"\ninit = \"auto\"\n\n[[structure]]\nname = \"lens\"\ninit = \"auto\"\n";

const BUILD_TABLES: &str = "\n[scale]\nmethod = \"px_per_mm\"\npx_per_mm = 12.0\n\n[surfaces]\nmax_edge_mm = 0.5\nformats = [\"stl\", \"obj\"]\n\n[model]\nfeature_tolerance_mm = 0.002\n";

const FEATURES: &str = "{\"lens\": [[410.5, 300.0], [420.0, 310.25]], \"globe_outer\": [[100, 100], [700, 120], [400, 690]], \"iris\": []}";

const LOADS: [&str; 4] = [
    "{kind = \"pull\", region = {anterior_pole = true}, force_n = [0, 0, -1e-4]}",
    "{kind = \"fix\", region = {equator_band_mm = 0.15}}",
    "{kind = \"pressure\", region = {anterior_cap_mm = 1.0}, pressure_kpa = 2.0}",
    "{kind = \"gravity\", acceleration_m_s2 = [0, 0, -9.81]}",
];

/// The five structures of a small image's spec, for the segmentation target.
const STRUCTURES: [&str; 5] = ["globe_outer", "globe_inner", "lens", "iris", "ciliary_body"];

/// A segmentation plan of a 120 × 100 image with the five structures (only their names and
/// the image's size matter to `parse_segmentation`).
fn small_plan() -> &'static eyeforge_pipeline::segment::SegmentPlan {
    static PLAN: std::sync::OnceLock<eyeforge_pipeline::segment::SegmentPlan> =
        std::sync::OnceLock::new();
    PLAN.get_or_init(|| {
        let image = eyeforge_imageio::Image {
            width: 120,
            height: 100,
            // A dark disc on a light ground: an image with something in it.
            pixels: eyeforge_imageio::Pixels::Gray8(
                (0..120 * 100)
                    .map(|i| {
                        let (x, y) = ((i % 120) as f64 - 60.0, (i / 120) as f64 - 50.0);
                        if x.hypot(y) < 42.0 { 60 } else { 220 }
                    })
                    .collect(),
            ),
        };
        let mut spec = String::from("image = \"s.png\"\n");
        for n in STRUCTURES {
            spec.push_str(&format!(
                "\n[[structure]]\nname = \"{n}\"\nevolve = \"grow\"\ninit = {{ rect = [10, 10, 100, 80] }}\n"
            ));
        }
        let spec =
            eyeforge_pipeline::spec::SegmentSpec::from_toml_str(&spec).expect("a valid spec");
        eyeforge_pipeline::segment::plan(
            &spec,
            std::path::Path::new("spec.toml"),
            std::path::Path::new("."),
            "s.png".into(),
            image,
        )
        .expect("a valid plan")
    })
}

/// A segmentation of [`small_plan`]'s image: nested rings, a lens and two blobs per side.
fn segmentation_seed() -> Vec<u8> {
    let ring = |cx: f64, cy: f64, rx: f64, ry: f64| -> Vec<[f64; 2]> {
        (0..48)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 48.0;
                [cx + rx * t.cos(), cy + ry * t.sin()]
            })
            .collect()
    };
    let shapes = [
        vec![ring(60.0, 50.0, 45.0, 40.0)],
        vec![ring(60.0, 50.0, 41.0, 36.0)],
        vec![ring(30.0, 50.0, 5.0, 10.0)],
        vec![ring(27.0, 35.0, 2.0, 6.0), ring(27.0, 65.0, 2.0, 6.0)],
        vec![ring(32.0, 22.0, 3.0, 3.0), ring(32.0, 78.0, 3.0, 3.0)],
    ];
    let structures: Vec<serde_json::Value> = STRUCTURES
        .iter()
        .zip(shapes)
        .map(|(n, cs)| {
            serde_json::json!({
                "name": n, "evolve": "grow", "mode": "production", "channel": "gray",
                "contours": cs.into_iter().map(|p| serde_json::json!({"points": p, "hole": false})).collect::<Vec<_>>(),
                "area_px": 100.0, "enclosed_area_px": 100.0, "iterations": 10,
                "stopped_by": "converged", "warnings": [], "seconds": 0.1,
            })
        })
        .collect();
    serde_json::to_vec_pretty(&serde_json::json!({
        "image": "s.png", "width": 120, "height": 100, "px_per_mm": null,
        "coordinates": "pixels", "structures": structures,
    }))
    .expect("json")
}

fn navarro() -> eyeforge_model::Model {
    schematic(SchematicEye::Navarro, None).expect("the Navarro eye builds")
}

fn image_seeds() -> Vec<Vec<u8>> {
    let (w, h) = (12u32, 9u32);
    let rgb: Vec<u8> = (0..w * h * 3).map(|k| (k * 37 % 251) as u8).collect();
    let mut png = Vec::new();
    eyeforge_imageio::write_png_rgb8(&mut png, w, h, &rgb).expect("png");
    let mut jpeg = Vec::new();
    eyeforge_imageio::write_jpeg_rgb8(&mut jpeg, w, h, &rgb, 80).expect("jpeg");
    let encode = |img: image::DynamicImage, f: image::ImageFormat| {
        let mut c = std::io::Cursor::new(Vec::new());
        img.write_to(&mut c, f).expect("encode");
        c.into_inner()
    };
    let grey16 = image::DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(7, 5, |x, y| {
        image::Luma([(x * 9000 + y * 77) as u16])
    }));
    let rgba = image::DynamicImage::ImageRgba8(image::ImageBuffer::from_fn(6, 6, |x, y| {
        image::Rgba([(x * 40) as u8, (y * 40) as u8, 90, (x * y * 7) as u8])
    }));
    let rgbf = image::DynamicImage::ImageRgb32F(image::ImageBuffer::from_fn(5, 4, |x, y| {
        image::Rgb([x as f32 / 5.0, y as f32 / 4.0, 0.5])
    }));
    vec![
        png,
        jpeg,
        encode(grey16.clone(), image::ImageFormat::Png),
        encode(grey16, image::ImageFormat::Tiff),
        encode(rgba.clone(), image::ImageFormat::Png),
        encode(rgba.to_rgb8().into(), image::ImageFormat::Bmp),
        encode(rgbf, image::ImageFormat::Tiff),
    ]
}

/// Every target: the spec and build spec (TOML), model.json, features.json, the simulation
/// scenario and `--load`, surface files (OBJ, STL, PLY), Gmsh's .msh 4.1, and images.
pub fn targets() -> Vec<Target> {
    let spec = small_phantom_spec();
    let model = navarro();
    let lens = model
        .surface("lens", 1.0)
        .expect("the lens revolves")
        .expect("a lens");
    let mut obj = Vec::new();
    lens.write_obj(&mut obj).expect("obj");
    let mut stl = Vec::new();
    lens.write_stl_binary(&mut stl).expect("stl");
    let mut ply = Vec::new();
    lens.write_ply_binary(&mut ply).expect("ply");
    let ascii_stl = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0 0 1\nvertex 1 0 0\nendloop\nendfacet\nfacet normal 1 1 1\nouter loop\nvertex 1 0 0\nvertex 0 0 1\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n".to_vec();
    let mesh2 = mesh_model(
        &model,
        &MeshSpec {
            size: 2.0,
            dim: 2,
            ..MeshSpec::default()
        },
    )
    .expect("the Navarro eye meshes");
    let mut msh = Vec::new();
    eyeforge_mesh::write::write_msh41(&mesh2.mesh, &mut msh).expect("msh");
    let model_json = serde_json::to_vec(&model).expect("model json");
    vec![
        Target {
            name: "segment spec (spec.toml)",
            seeds: vec![spec.clone().into_bytes(), AUTO_SPEC.as_bytes().to_vec()],
            run: |b| {
                outcome(eyeforge_pipeline::spec::SegmentSpec::from_toml_str(&text(
                    b,
                )))
            },
        },
        Target {
            name: "build spec (spec.toml with the model's tables)",
            seeds: vec![format!("{spec}{BUILD_TABLES}").into_bytes()],
            run: |b| outcome(eyeforge_pipeline::build::BuildSpec::from_toml_str(&text(b))),
        },
        Target {
            name: "model.json (parse, validate, mesh 2D)",
            seeds: vec![model_json],
            run: |b| {
                let model = parse_model(&text(b))?;
                let spec = MeshSpec {
                    size: 2.0,
                    dim: 2,
                    max_elements: 200_000,
                    ..MeshSpec::default()
                };
                outcome(mesh_model(&model, &spec))
            },
        },
        Target {
            name: "segmentation (contours.json of build --contours; then the model)",
            seeds: vec![segmentation_seed()],
            run: |b| {
                let plan = small_plan();
                let path = std::path::Path::new("contours.json");
                let seg = eyeforge_pipeline::build::parse_segmentation(path, &text(b), plan)
                    .map_err(|e| e.to_string())?;
                // The model of hand-made rings may well fail; it must fail on one line, not panic.
                let spec = eyeforge_model::ModelSpec::default();
                match eyeforge_pipeline::build::build_model(&seg, &spec, path) {
                    Err(e) if e.to_string().contains('\n') => Err(e.to_string()),
                    _ => Ok(()),
                }
            },
        },
        Target {
            name: "features.json",
            seeds: vec![FEATURES.as_bytes().to_vec()],
            run: |b| outcome(Features::from_json(&text(b))),
        },
        Target {
            name: "simulation scenario (TOML)",
            seeds: vec![include_bytes!("../../docs/examples/lens-press-pull.toml").to_vec()],
            run: |b| outcome(eyeforge_sim::Scenario::from_toml("scenario.toml", &text(b))),
        },
        Target {
            name: "simulate --load (inline TOML)",
            seeds: LOADS.iter().map(|s| s.as_bytes().to_vec()).collect(),
            run: |b| outcome(eyeforge_sim::parse_inline_load(&text(b))),
        },
        Target {
            name: "surface .obj",
            seeds: vec![obj],
            run: |b| surface(b, SurfaceFormat::Obj),
        },
        Target {
            name: "surface .stl (binary and ASCII)",
            seeds: vec![stl, ascii_stl],
            run: |b| surface(b, SurfaceFormat::Stl),
        },
        Target {
            name: "surface .ply",
            seeds: vec![ply],
            run: |b| surface(b, SurfaceFormat::Ply),
        },
        Target {
            name: "Gmsh .msh 4.1",
            seeds: vec![msh],
            run: |b| outcome(eyeforge_cad::read_msh41(&text(b))),
        },
        Target {
            name: "CalculiX .dat (displacements, temperatures)",
            seeds: vec![DAT.as_bytes().to_vec()],
            run: |b| {
                let t = text(b);
                let u = eyeforge_analysis::calculix::read_dat_displacements(&t)?;
                let temp = eyeforge_analysis::calculix::read_dat_temperatures(&t)?;
                if u.iter()
                    .flatten()
                    .any(|(_, v)| !v.iter().all(|x| x.is_finite()))
                    || temp.iter().flatten().any(|(_, v)| !v.is_finite())
                {
                    panic!("a non-finite value was accepted");
                }
                Ok(())
            },
        },
        Target {
            name: "image (PNG, JPEG, TIFF, BMP; 8/16-bit, float, alpha)",
            seeds: image_seeds(),
            run: |b| {
                let opts = eyeforge_imageio::LoadOptions {
                    max_pixels: 1 << 16,
                    ..eyeforge_imageio::LoadOptions::default()
                };
                let img = eyeforge_imageio::decode(b, &opts).map_err(|e| e.to_string())?;
                if img.to_rgb8().len() as u64 != 3 * img.pixel_count() {
                    panic!(
                        "decoded {}×{} but the pixels disagree",
                        img.width, img.height
                    );
                }
                Ok(())
            },
        },
    ]
}

/// A CalculiX .dat of the kind `eyeforge analyze --solver calculix` reads (ccx 2.20's layout).
const DAT: &str = "\n                        S T E P       1\n\n\n                                INCREMENT     1\n\n\n displacements (vx,vy,vz) for set NWALL and time  0.1000000E+01\n\n         1  1.234567E-03 -2.345678E-03  0.000000E+00\n         2  3.456789E-04  4.567890E-02  0.000000E+00\n\n\n temperatures for set NALL and time  0.1000000E+01\n\n         1  3.448000E+01\n         2  3.691700E+01\n";

fn surface(b: &[u8], f: SurfaceFormat) -> Result<(), String> {
    outcome(read_surface("surface", b, f))
}

/// A small seeded generator (xorshift64*): the same seed gives the same cases.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed` (any value).
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const NUMBERS: [&str; 14] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-320",
    "99999999999999999999",
    "4294967296",
    "0.0000001",
    "1e6",
];
const BYTES: [u8; 12] = [
    0, 0xff, b'\n', b'"', b'[', b']', b'{', b'}', b'-', b'9', 0x80, b'=',
];

fn is_num(c: u8) -> bool {
    c.is_ascii_digit() || matches!(c, b'.' | b'-' | b'+' | b'e' | b'E')
}

fn is_word(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// A span of bytes around `at` that satisfy `f`, or `None` when `at` is not in one.
fn span(v: &[u8], at: usize, f: fn(u8) -> bool) -> Option<(usize, usize)> {
    if at >= v.len() || !f(v[at]) {
        return None;
    }
    let mut a = at;
    while a > 0 && f(v[a - 1]) {
        a -= 1;
    }
    let mut b = at;
    while b < v.len() && f(v[b]) {
        b += 1;
    }
    Some((a, b))
}

/// Finds a position from `start` onwards (wrapping) where `f` holds.
fn find(v: &[u8], start: usize, f: fn(u8) -> bool) -> Option<usize> {
    (0..v.len())
        .map(|k| (start + k) % v.len())
        .find(|&i| f(v[i]))
}

/// One to four mutations of `input`; `seeds` are spliced from, `words` swapped in.
pub fn mutate(rng: &mut Rng, input: &[u8], seeds: &[Vec<u8>], words: &[Vec<u8>]) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = v.len();
        let at = rng.below(n.max(1));
        let long = rng.below(4) == 0;
        let len = 1 + rng.below(if long { n / 4 + 1 } else { 16 });
        match rng.below(11) {
            0 if n > 0 => v[at] ^= 1 << rng.below(8),
            1 if n > 0 => v[at] = BYTES[rng.below(BYTES.len())],
            2 => {
                let end = (at + len).min(n);
                v.drain(at.min(n)..end);
            }
            3 if n > 0 => {
                let end = (at + len).min(n);
                let chunk = v[at..end].to_vec();
                let to = rng.below(n + 1);
                v.splice(to..to, chunk);
            }
            4 => {
                let junk: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
                let to = rng.below(n + 1);
                v.splice(to..to, junk);
            }
            5 => v.truncate(rng.below(n + 1)),
            6 => {
                let other = &seeds[rng.below(seeds.len())];
                if !other.is_empty() {
                    let a = rng.below(other.len());
                    let b = (a + len).min(other.len());
                    let to = rng.below(n + 1);
                    v.splice(to..to, other[a..b].iter().copied());
                }
            }
            7 => {
                if let Some((a, b)) =
                    find(&v, at, |c| c.is_ascii_digit()).and_then(|i| span(&v, i, is_num))
                {
                    let num = NUMBERS[rng.below(NUMBERS.len())].as_bytes().to_vec();
                    v.splice(a..b, num);
                }
            }
            8 => {
                if let (Some((a, b)), false) = (
                    find(&v, at, |c| c.is_ascii_alphabetic()).and_then(|i| span(&v, i, is_word)),
                    words.is_empty(),
                ) {
                    let w = words[rng.below(words.len())].clone();
                    v.splice(a..b, w);
                }
            }
            9 | 10 if n > 0 => {
                // A whole line repeated (a duplicated key) or dropped.
                let a = v[..at]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |i| i + 1);
                let b = v[at..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(n, |i| at + i + 1);
                if rng.below(2) == 0 {
                    let line = v[a..b].to_vec();
                    v.splice(b..b, line);
                } else {
                    v.drain(a..b);
                }
            }
            _ => {}
        }
    }
    v
}

/// The words of the seeds (keys, names, values), swapped in by [`mutate`].
pub fn words_of(seeds: &[Vec<u8>]) -> Vec<Vec<u8>> {
    let mut w: Vec<Vec<u8>> = Vec::new();
    for s in seeds {
        for tok in s.split(|&c| !is_word(c)) {
            if tok.len() >= 2
                && tok.len() <= 32
                && tok[0].is_ascii_alphabetic()
                && !w.iter().any(|x| x == tok)
            {
                w.push(tok.to_vec());
            }
            if w.len() >= 400 {
                return w;
            }
        }
    }
    w
}

/// What a target did over a run.
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Cases run (seeds included).
    pub runs: u64,
    /// Inputs accepted.
    pub accepted: u64,
    /// Inputs refused with a one-line message.
    pub refused: u64,
    /// Panics: the first few, with the message and the input's length.
    pub panics: Vec<String>,
    /// Refusals whose message spans more than one line (the first few).
    pub multiline: Vec<String>,
    /// Total panics and multi-line messages (the vectors keep a few).
    pub failures: u64,
    /// Longest single case.
    pub slowest: Duration,
    /// Seeds that were refused (each must be accepted).
    pub bad_seeds: Vec<String>,
}

/// How long to fuzz a target.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    /// This many mutated cases.
    Runs(u64),
    /// For this long.
    Time(Duration),
}

/// Fuzzes `t` from `seed` within `budget`. Panics are caught (with the default hook silenced
/// by the caller, see [`quiet_panics`]) and counted, never propagated.
pub fn fuzz(t: &Target, budget: Budget, seed: u64) -> Stats {
    let words = words_of(&t.seeds);
    let mut rng = Rng::new(seed);
    let mut st = Stats::default();
    let t0 = Instant::now();
    let one = |input: &[u8], st: &mut Stats, is_seed: bool| {
        let s0 = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| t.run(input)));
        st.slowest = st.slowest.max(s0.elapsed());
        st.runs += 1;
        match r {
            Ok(Ok(())) => st.accepted += 1,
            Ok(Err(m)) => {
                if is_seed {
                    st.bad_seeds.push(m.clone());
                }
                if m.trim().is_empty() || m.contains('\n') || m.contains('\r') {
                    st.failures += 1;
                    if st.multiline.len() < 5 {
                        st.multiline.push(m);
                    }
                } else {
                    st.refused += 1;
                }
            }
            Err(p) => {
                st.failures += 1;
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| (*s).to_string()))
                    .unwrap_or_default();
                if st.panics.len() < 5 {
                    st.panics
                        .push(format!("{msg} (input of {} bytes)", input.len()));
                }
            }
        }
    };
    for s in &t.seeds {
        one(s, &mut st, true);
    }
    let mut k = 0u64;
    loop {
        match budget {
            Budget::Runs(n) if k >= n => break,
            Budget::Time(d) if t0.elapsed() >= d => break,
            _ => {}
        }
        // Mostly from a seed, sometimes a mutation of a mutation.
        let base = &t.seeds[rng.below(t.seeds.len())];
        let mut input = mutate(&mut rng, base, &t.seeds, &words);
        if rng.below(4) == 0 {
            input = mutate(&mut rng, &input, &t.seeds, &words);
        }
        one(&input, &mut st, false);
        k += 1;
    }
    st
}

/// Silences the default panic message while fuzzing (panics are counted by [`fuzz`]).
pub fn quiet_panics() {
    std::panic::set_hook(Box::new(|_| {}));
}

/// The probe table (Markdown): probe, runs, accepted, refused in one line, panics and
/// multi-line messages, the slowest case.
pub fn table(rows: &[(&str, Stats)]) -> String {
    let mut s = String::from(
        "| probe | runs | accepted | refused (one line) | panics or multi-line messages | slowest case (ms) |\n|---|---|---|---|---|---|\n",
    );
    for (name, st) in rows {
        s.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {:.1} |\n",
            st.runs,
            st.accepted,
            st.refused,
            st.failures,
            st.slowest.as_secs_f64() * 1e3
        ));
    }
    s
}
