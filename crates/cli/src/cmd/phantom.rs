//! `eyeforge phantom`: a synthetic slice photograph with exact truth and a ready spec.

use std::path::PathBuf;

use anyhow::Result;
use eyeforge_pipeline::output::{OutputDir, OutputRules};
use eyeforge_pipeline::phantom_gen::{Camera, Damage, PhantomParams, Style};

/// Slicing damage to simulate.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DamageKind {
    /// A local dent or bulge of the globe wall.
    Wall,
    /// The lens tilted a few degrees.
    Tilt,
    /// Cracks inside the lens.
    Cracks,
    /// A detached retina fold.
    Fold,
    /// Tears into the sclera from its outer surface.
    Tear,
    /// All of the above.
    All,
}

/// Options shared by `phantom`, `demo` and `bench` to describe a phantom.
#[derive(clap::Args, Debug, Clone)]
pub struct PhantomOpts {
    /// Seed of the individual anatomy, pose, texture and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rendering style: histology, cryosection or gross (a photograph of a bisected fresh eye).
    #[arg(long, default_value = "histology", value_parser = parse_style)]
    pub style: Style,
    /// The camera: scanner (even light, neutral colour) or phone (vignette, colour cast, tone
    /// curve, stronger noise, JPEG).
    #[arg(long, default_value = "scanner", value_parser = parse_camera)]
    pub camera: Camera,
    /// Scale, pixels per millimetre (8 to 60).
    #[arg(allow_negative_numbers = true, long, default_value_t = 20.0)]
    pub px_per_mm: f64,
    /// Image size WIDTHxHEIGHT (default: fits the globe).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Angle of the posterior-pointing axis, degrees from +x toward +y (default: from the seed).
    #[arg(long, allow_negative_numbers = true)]
    pub angle: Option<f64>,
    /// Slicing damage (repeat or comma-separate).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub damage: Vec<DamageKind>,
    /// Use the schematic anatomy without individual variation.
    #[arg(long)]
    pub schematic: bool,
    /// Leave out the extraocular tissue (optic nerve, fat, muscle).
    #[arg(long)]
    pub no_extraocular: bool,
    /// Leave out dust specks.
    #[arg(long)]
    pub no_dust: bool,
    /// Save as JPEG with this quality (adds JPEG artefacts).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg: Option<u8>,
    /// Gaussian blur σ in pixels (default from the seed).
    #[arg(allow_negative_numbers = true, long)]
    pub blur: Option<f64>,
    /// Sensor noise σ in 8-bit units (default from the seed).
    #[arg(allow_negative_numbers = true, long)]
    pub noise: Option<f64>,
    /// Section thickness relative to the style's usual one (0.3 to 3): thicker sections are
    /// darker, more saturated and softer-edged, thinner ones paler (histology, cryosection).
    #[arg(allow_negative_numbers = true, long)]
    pub thickness: Option<f64>,
}

fn parse_style(s: &str) -> std::result::Result<Style, String> {
    s.parse::<Style>()
        .map_err(|_| format!("unknown style {s:?}; use histology, cryosection or gross"))
}

fn parse_camera(s: &str) -> std::result::Result<Camera, String> {
    s.parse::<Camera>()
        .map_err(|_| format!("unknown camera {s:?}; use scanner or phone"))
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size {s:?} must look like 1024x768"))?;
    let w = w
        .trim()
        .parse::<u32>()
        .map_err(|_| format!("size {s:?}: bad width"))?;
    let h = h
        .trim()
        .parse::<u32>()
        .map_err(|_| format!("size {s:?}: bad height"))?;
    Ok((w, h))
}

impl PhantomOpts {
    /// The phantom parameters these options describe.
    pub fn params(&self) -> PhantomParams {
        let has =
            |k: DamageKind| self.damage.contains(&k) || self.damage.contains(&DamageKind::All);
        PhantomParams {
            seed: self.seed,
            style: self.style,
            camera: self.camera,
            px_per_mm: self.px_per_mm,
            size: self.size,
            axis_angle_deg: self.angle,
            vary_anatomy: !self.schematic,
            extraocular: !self.no_extraocular,
            dust: !self.no_dust,
            jpeg_quality: self.jpeg,
            blur_px: self.blur,
            noise: self.noise,
            damage: Damage {
                wall_deformation: has(DamageKind::Wall),
                lens_tilt: has(DamageKind::Tilt),
                lens_cracks: has(DamageKind::Cracks),
                retina_fold: has(DamageKind::Fold),
                wall_tear: has(DamageKind::Tear),
            },
            section_thickness: self.thickness,
            ..PhantomParams::default()
        }
    }
}

/// `eyeforge phantom` arguments.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    phantom: PhantomOpts,
    /// Output directory (slice image, labels.png, truth.json, spec.toml).
    #[arg(long)]
    out: PathBuf,
    /// Replace the output directory even when eyeforge did not write it (never one that holds
    /// an input of the run, nor the current directory).
    #[arg(long)]
    force: bool,
    /// What spec.toml starts from: `rough` (what a person draws in a minute, with the
    /// parameters chosen from the image), `auto` (the automatic initialisation) or `oracle`
    /// (the true outlines inset by a fraction of a millimetre, with parameters tuned per style:
    /// an upper reference no user has).
    #[arg(long, value_enum, default_value_t = eyeforge_bench::command::InitArg::Rough)]
    init: eyeforge_bench::command::InitArg,
}

/// Runs `eyeforge phantom`.
pub fn execute(a: Args, quiet: bool) -> Result<()> {
    let params = a.phantom.params();
    let ph = eyeforge_pipeline::phantom::generate(&params)?;
    let dir = OutputDir::create(&a.out, &OutputRules::new("phantom").force(a.force))?;
    eyeforge_pipeline::phantom::write_phantom_with(&dir, "", &ph, a.init.mode())?;
    let out = dir.commit()?;
    if !quiet {
        println!(
            "phantom {}×{} px at {} px/mm ({:?}, seed {}) written to {}",
            ph.width,
            ph.height,
            ph.truth.px_per_mm,
            params.style,
            params.seed,
            out.display()
        );
    }
    Ok(())
}
