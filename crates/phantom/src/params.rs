//! Parameters of a phantom.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::anatomy::Anatomy;
use crate::PhantomError;

/// Photographic style of the slice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Style {
    /// H&E-stained section on a near-white, unevenly lit background: deep-pink fibrous
    /// sclera and lighter cornea (lamellae and clefts along the wall) with a thin purple
    /// epithelium, a black-brown choroid line and a layered purple retina, pink-purple iris
    /// stroma with a black posterior pigment layer, a darker purple ciliary body with dark
    /// inner pigment, a uniformly pink finely grained lens, empty (background) chambers with a
    /// faint gel haze at the vitreous edge; pale yellow lobular fat, red-pink striated muscle,
    /// a pale lavender nerve in a pink dural sheath.
    #[default]
    Histology,
    /// Fresh/frozen section in natural colours on pale grey-blue: ivory fibrous sclera,
    /// translucent grey-white cornea, brown-black choroid and ciliary body, brown iris with a
    /// black pigment layer, amber lens with a darker nucleus, pale pink-grey retina, clear
    /// vitreous; yellow fat, dark red muscle, cream nerve.
    Cryosection,
    /// A gross photograph of a bisected fresh eye on a dark drape, no stain: white sclera
    /// bright against the dark background (the other looks have the wall darker than theirs),
    /// a translucent grey cornea, black-brown choroid, ciliary body and iris, a translucent pale
    /// yellow lens, the clear vitreous and aqueous showing the drape with a faint gel sheen;
    /// yellow fat, dark red muscle, ivory nerve, pale lint.
    Gross,
}

impl Style {
    /// Every style, in the order the benchmarks cycle through them.
    pub const ALL: [Style; 3] = [Style::Histology, Style::Cryosection, Style::Gross];
}

impl fmt::Display for Style {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Style::Histology => "histology",
            Style::Cryosection => "cryosection",
            Style::Gross => "gross",
        })
    }
}

/// The camera that took the photograph.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Camera {
    /// A slide scanner or a microscope camera: even light (a gradient of at most ±5 % and a
    /// vignette of 6–14 %), neutral colour, no compression unless `jpeg_quality` is given.
    #[default]
    Scanner,
    /// A phone held over the slide: light falling off by 15 % across the image and a vignette
    /// of 25–45 %, a white balance off by up to ±15 % per channel, a tone curve (γ 0.8–1.25)
    /// and saturation 0.8–1.3, stronger noise, and JPEG at quality 60–85 (unless
    /// `noise` / `jpeg_quality` are given).
    Phone,
}

impl fmt::Display for Camera {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Camera::Scanner => "scanner",
            Camera::Phone => "phone",
        })
    }
}

impl FromStr for Camera {
    type Err = PhantomError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "scanner" => Ok(Camera::Scanner),
            "phone" => Ok(Camera::Phone),
            other => Err(PhantomError::Param(format!(
                "camera \"{other}\" is not one of scanner, phone"
            ))),
        }
    }
}

impl FromStr for Style {
    type Err = PhantomError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "histology" => Ok(Style::Histology),
            "cryosection" => Ok(Style::Cryosection),
            "gross" => Ok(Style::Gross),
            other => Err(PhantomError::Param(format!(
                "style \"{other}\" is not one of histology, cryosection, gross"
            ))),
        }
    }
}

/// Sectioning damage to simulate; each flag is off by default and the seed drives the details.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Damage {
    /// A smooth dent or bulge of the wall (both wall surfaces move together), 3–6 mm of arc,
    /// 0.2–0.6 mm deep, somewhere on the posterior/equatorial wall of one side.
    pub wall_deformation: bool,
    /// The lens rotated 2–6° about its centre (moved back if needed to clear the iris).
    pub lens_tilt: bool,
    /// 1–3 thin cracks inside the lens that do not reach its surface (label stays lens).
    pub lens_cracks: bool,
    /// The retina lifted off the choroid over 2–4 mm of arc by up to 0.4 mm. The subretinal gap
    /// is background-coloured but counts as wall (label choroid_retina); `globe_inner`
    /// follows the retina's inner surface.
    pub retina_fold: bool,
    /// 1–2 narrow tears into the sclera from its outer surface between the equator and the
    /// pole, through 40–85 % of the wall, background-coloured. The labels keep the intact
    /// wall (label sclera): the model should bridge a tear.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub wall_tear: bool,
}

/// Everything that defines a phantom. `None` fields are drawn from the seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PhantomParams {
    /// Seed of every random choice.
    pub seed: u64,
    /// Photographic style.
    pub style: Style,
    /// The camera.
    pub camera: Camera,
    /// Scale, pixels per millimetre, in `[8, 60]`.
    pub px_per_mm: f64,
    /// Image size `(width, height)` in `[32, 8192]`; `None`: fits the globe, the extraocular
    /// tissue and a margin (at most 4096 × 4096).
    pub size: Option<(u32, u32)>,
    /// Angle of the posterior-pointing axis in the image, degrees from `+x` toward `+y`
    /// (any finite value); `None`: drawn from the seed.
    pub axis_angle_deg: Option<f64>,
    /// Position of the anterior corneal apex, px; `None`: drawn so that the globe and the
    /// extraocular tissue stay ≥ 1.5 mm inside the image.
    pub apex_px: Option<[f64; 2]>,
    /// Draw individual anatomy from the seed (ignored when `anatomy` is given).
    pub vary_anatomy: bool,
    /// Use these dimensions exactly (default: the schematic eye, or a sample of it).
    pub anatomy: Option<Anatomy>,
    /// Add an optic nerve stub, fat lobules and a muscle fragment.
    pub extraocular: bool,
    /// Sectioning damage.
    pub damage: Damage,
    /// Gaussian blur σ in pixels, `[0, 10]`; `None`: 0.6–1.0 from the seed.
    pub blur_px: Option<f64>,
    /// Sensor noise σ in 8-bit units, `[0, 50]`; `None`: 2.5–3.5 from the seed.
    pub noise: Option<f64>,
    /// JPEG round trip at this quality, `[10, 100]`; `None`: no JPEG artefacts.
    pub jpeg_quality: Option<u8>,
    /// Dust specks and fibres on the background (never touching the tissue).
    pub dust: bool,
    /// Section thickness relative to the look's usual one, `[0.3, 3]`; `None`: 1. In the
    /// transmitted-light looks (histology, cryosection) each channel's transmittance relative
    /// to the background is raised to this power (Beer–Lambert: a thicker section is darker
    /// and more saturated, a thinner one paler, its faint tissue fainter), and the tissue
    /// seen through a thicker section's depth blurs its edges (σ² grows by ((t − 1)/2)² px²
    /// for t > 1). The gross photograph (a reflected view) is unchanged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub section_thickness: Option<f64>,
}

impl Default for PhantomParams {
    fn default() -> Self {
        Self {
            seed: 1,
            style: Style::Histology,
            camera: Camera::Scanner,
            px_per_mm: 20.0,
            size: None,
            axis_angle_deg: None,
            apex_px: None,
            vary_anatomy: true,
            anatomy: None,
            extraocular: true,
            damage: Damage::default(),
            blur_px: None,
            noise: None,
            jpeg_quality: None,
            dust: true,
            section_thickness: None,
        }
    }
}

impl PhantomParams {
    /// Checks every parameter; the error names the parameter and its allowed range.
    pub fn validate(&self) -> Result<(), PhantomError> {
        let err = |m: String| Err(PhantomError::Param(m));
        if !(self.px_per_mm.is_finite() && (8.0..=60.0).contains(&self.px_per_mm)) {
            return err(format!("px_per_mm = {} is outside [8, 60]", self.px_per_mm));
        }
        if let Some((w, h)) = self.size {
            if !(32..=8192).contains(&w) || !(32..=8192).contains(&h) {
                return err(format!("size = {w}×{h} is outside [32, 8192] per side"));
            }
        }
        if let Some(a) = self.axis_angle_deg {
            if !a.is_finite() || a.abs() > 1e6 {
                return err(format!(
                    "axis_angle_deg = {a} must be a finite angle within ±1e6 degrees"
                ));
            }
        }
        if let Some([x, y]) = self.apex_px {
            if !(x.is_finite() && y.is_finite() && x.abs() <= 1e5 && y.abs() <= 1e5) {
                return err(format!(
                    "apex_px = [{x}, {y}] must be finite, within ±100000 px"
                ));
            }
        }
        if let Some(b) = self.blur_px {
            if !(b.is_finite() && (0.0..=10.0).contains(&b)) {
                return err(format!("blur_px = {b} is outside [0, 10]"));
            }
        }
        if let Some(n) = self.noise {
            if !(n.is_finite() && (0.0..=50.0).contains(&n)) {
                return err(format!("noise = {n} is outside [0, 50]"));
            }
        }
        if let Some(q) = self.jpeg_quality {
            if !(10..=100).contains(&q) {
                return err(format!("jpeg_quality = {q} is outside [10, 100]"));
            }
        }
        if let Some(t) = self.section_thickness {
            if !(t.is_finite() && (0.3..=3.0).contains(&t)) {
                return err(format!("section_thickness = {t} is outside [0.3, 3]"));
            }
        }
        if let Some(a) = &self.anatomy {
            a.validate()?;
        }
        Ok(())
    }
}
