//! Rendering the section as a photograph.
//!
//! 1. Every render class (tissue, or a layer inside one: epithelium, choroid, pigment, …) is
//!    a polygon set in pixels. Its coverage of each pixel is computed on four sub-scanlines with
//!    exact horizontal coverage (anti-aliasing).
//! 2. A pixel's colour is the coverage-weighted mix of the classes present, each shaded at the
//!    pixel centre by a procedural texture in millimetres (hash-based value/cellular noise,
//!    anisotropic along the wall for fibres), times a smooth illumination field and vignette.
//! 3. Gaussian blur, per-channel sensor noise (hash Gaussian per pixel) and 8-bit quantization.
//!
//! Each pixel depends only on its coordinates and the seed, so rows render in parallel and the
//! result is identical on any thread count.

use rayon::prelude::*;

use crate::geom::*;
use crate::noise::{cells, fbm, gauss, value};
use crate::params::Style;
use crate::scan::EdgeTable;

/// Render classes. The first 11 are base tissues (disjoint); the rest are layers inside a base
/// tissue (or, for dust, on the background).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Cls {
    Cornea,
    Sclera,
    Lining,
    Iris,
    Ciliary,
    Lens,
    Aqueous,
    Vitreous,
    Nerve,
    Fat,
    Muscle,
    Epi,
    Choroid,
    Gap,
    IrisPig,
    CbPig,
    CrackDark,
    CrackBg,
    Tear,
    NerveCore,
    Dust,
}

impl Cls {
    /// The base tissue an overlay lies in (`None` for base classes and for dust).
    fn base(self) -> Option<Cls> {
        use Cls::*;
        match self {
            Epi => Some(Cornea),
            Choroid | Gap => Some(Lining),
            IrisPig => Some(Iris),
            CbPig => Some(Ciliary),
            CrackDark | CrackBg => Some(Lens),
            Tear => Some(Sclera),
            NerveCore => Some(Nerve),
            _ => None,
        }
    }
    fn is_base(self) -> bool {
        (self as u8) <= Cls::Muscle as u8
    }
}

type Rgb = [f32; 3];

/// A camera's colour rendering: white balance, saturation about the luma, then a tone curve.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tone {
    /// Per-channel gains (white balance).
    pub gains: [f32; 3],
    /// `v ↦ 255 (v / 255)^γ`.
    pub gamma: f32,
    /// Chroma scale about the Rec. 601 luma.
    pub saturation: f32,
}

impl Tone {
    fn apply(&self, px: &mut [f32]) {
        let c = [0, 1, 2].map(|k| (px[k] * self.gains[k]).clamp(0.0, 255.0));
        let luma = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
        for k in 0..3 {
            let v = (luma + self.saturation * (c[k] - luma)).clamp(0.0, 255.0) / 255.0;
            px[k] = 255.0 * v.powf(self.gamma);
        }
    }
}

pub(crate) struct Palette {
    bg: Rgb,
    cornea: Rgb,
    epi: Rgb,
    sclera: Rgb,
    choroid: Rgb,
    retina: Rgb,
    retina_nuc: Rgb,
    iris: Rgb,
    iris_dark: Rgb,
    pig: Rgb,
    cb: Rgb,
    lens: Rgb,
    lens_nuc: Rgb,
    aqueous: Rgb,
    haze: Rgb,
    fat: Rgb,
    septa: Rgb,
    muscle: Rgb,
    nerve: Rgb,
    sheath: Rgb,
    dust: Rgb,
}

pub(crate) fn palette(style: Style) -> Palette {
    match style {
        Style::Histology => Palette {
            bg: [243.0, 240.0, 244.0],
            cornea: [226.0, 138.0, 176.0],
            epi: [146.0, 84.0, 162.0],
            sclera: [206.0, 96.0, 146.0],
            choroid: [72.0, 40.0, 48.0],
            retina: [178.0, 126.0, 192.0],
            retina_nuc: [112.0, 66.0, 158.0],
            iris: [216.0, 136.0, 182.0],
            iris_dark: [150.0, 80.0, 140.0],
            pig: [44.0, 30.0, 36.0],
            cb: [150.0, 78.0, 148.0],
            lens: [238.0, 164.0, 196.0],
            lens_nuc: [232.0, 152.0, 190.0],
            aqueous: [242.0, 232.0, 240.0],
            haze: [222.0, 196.0, 224.0],
            fat: [248.0, 242.0, 216.0],
            septa: [214.0, 146.0, 176.0],
            muscle: [194.0, 70.0, 98.0],
            nerve: [204.0, 182.0, 222.0],
            sheath: [214.0, 118.0, 162.0],
            dust: [74.0, 64.0, 66.0],
        },
        Style::Cryosection => Palette {
            bg: [200.0, 211.0, 223.0],
            cornea: [242.0, 238.0, 222.0],
            epi: [214.0, 216.0, 214.0],
            sclera: [243.0, 235.0, 208.0],
            choroid: [50.0, 33.0, 27.0],
            retina: [228.0, 176.0, 172.0],
            retina_nuc: [212.0, 156.0, 156.0],
            iris: [146.0, 96.0, 62.0],
            iris_dark: [104.0, 64.0, 40.0],
            pig: [28.0, 20.0, 16.0],
            cb: [80.0, 50.0, 36.0],
            lens: [232.0, 180.0, 90.0],
            lens_nuc: [204.0, 136.0, 50.0],
            aqueous: [203.0, 212.0, 222.0],
            haze: [216.0, 224.0, 232.0],
            fat: [242.0, 212.0, 116.0],
            septa: [226.0, 190.0, 108.0],
            muscle: [128.0, 36.0, 42.0],
            nerve: [222.0, 204.0, 158.0],
            sheath: [236.0, 226.0, 200.0],
            dust: [58.0, 56.0, 60.0],
        },
        Style::Gross => Palette {
            bg: [28.0, 32.0, 40.0],
            cornea: [168.0, 172.0, 176.0],
            epi: [190.0, 190.0, 192.0],
            sclera: [236.0, 232.0, 222.0],
            choroid: [40.0, 26.0, 22.0],
            retina: [196.0, 168.0, 150.0],
            retina_nuc: [186.0, 156.0, 140.0],
            iris: [84.0, 54.0, 36.0],
            iris_dark: [60.0, 38.0, 26.0],
            pig: [22.0, 16.0, 14.0],
            cb: [52.0, 34.0, 26.0],
            lens: [176.0, 160.0, 104.0],
            lens_nuc: [196.0, 170.0, 90.0],
            aqueous: [40.0, 44.0, 52.0],
            haze: [70.0, 74.0, 82.0],
            fat: [236.0, 206.0, 120.0],
            septa: [220.0, 186.0, 110.0],
            muscle: [120.0, 34.0, 38.0],
            nerve: [226.0, 214.0, 180.0],
            sheath: [238.0, 232.0, 214.0],
            dust: [150.0, 150.0, 152.0],
        },
    }
}

#[inline]
fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

#[inline]
fn scale(a: Rgb, k: f32) -> Rgb {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[inline]
fn sstep(a: f32, b: f32, x: f32) -> f32 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A polar table: distance from the globe centre to a surface as a function of the polar
/// angle (from the posterior pole).
pub(crate) struct Polar {
    rho: Vec<f32>,
}

const NPOLAR: usize = 4096;

impl Polar {
    /// Ray-casts the closed polygon from `c` (largest hit per ray).
    pub fn new(c: V2, poly: &[V2]) -> Polar {
        let rho = (0..NPOLAR)
            .into_par_iter()
            .map_init(Vec::new, |hits, k| {
                let phi = -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / NPOLAR as f64;
                let dir = v2(phi.sin(), phi.cos());
                ray_hits(c, dir, poly, hits);
                hits.iter().copied().fold(0.0, f64::max) as f32
            })
            .collect();
        Polar { rho }
    }
    #[inline]
    pub fn at(&self, phi: f64) -> f32 {
        let t = (phi + std::f64::consts::PI) / std::f64::consts::TAU * NPOLAR as f64;
        let i = t.floor();
        let f = (t - i) as f32;
        let i0 = (i as i64).rem_euclid(NPOLAR as i64) as usize;
        let i1 = (i0 + 1) % NPOLAR;
        self.rho[i0] + (self.rho[i1] - self.rho[i0]) * f
    }
    /// Smallest radius within `±half` radians of `phi` (sampled).
    pub fn min_near(&self, phi: f64, half: f64) -> f64 {
        self.window(phi, half).fold(f64::INFINITY, f64::min)
    }
    /// Largest radius within `±half` radians of `phi`.
    pub fn max_near(&self, phi: f64, half: f64) -> f64 {
        self.window(phi, half).fold(0.0, f64::max)
    }
    fn window(&self, phi: f64, half: f64) -> impl Iterator<Item = f64> + '_ {
        let k0 = ((phi - half + std::f64::consts::PI) / std::f64::consts::TAU * NPOLAR as f64)
            .floor() as i64
            - 1;
        let k1 = ((phi + half + std::f64::consts::PI) / std::f64::consts::TAU * NPOLAR as f64)
            .ceil() as i64
            + 1;
        (k0..=k1).map(move |k| self.rho[k.rem_euclid(NPOLAR as i64) as usize] as f64)
    }
}

/// Everything the shader needs (model frame in mm).
pub(crate) struct Scene {
    pub width: usize,
    pub height: usize,
    pub style: Style,
    pub seed: u32,
    pub ppm: f64,
    pub apex: V2,
    pub d: V2,
    pub layers: Vec<(Cls, EdgeTable)>,
    pub centre: V2,
    pub outer: Polar,
    pub scl_inner: Polar,
    pub cavity: Polar,
    pub lens_c: V2,
    pub lens_rot: f64,
    pub lens_half: [f64; 3],
    pub nerve: Option<(V2, V2)>,
    pub retina_t: f64,
    pub illum: [f64; 4],
    /// The camera's colour rendering, applied after the blur (`None`: neutral).
    pub tone: Option<Tone>,
    pub blur: f64,
    pub noise: f64,
    pub pal: Palette,
    /// The Beer–Lambert exponent of the section's thickness (1: the look's usual section).
    pub thickness: f32,
}

struct Px {
    s: f64,
    z: f64,
    polar: Option<(f64, f64)>,
}

impl Px {
    #[inline]
    fn polar(&mut self, c: V2) -> (f64, f64) {
        *self.polar.get_or_insert_with(|| {
            let (ds, dz) = (self.s, self.z - c.y);
            (ds.atan2(dz), ds.hypot(dz))
        })
    }
}

impl Scene {
    #[inline]
    fn aa(&self, freq_per_mm: f64) -> f32 {
        // Attenuate texture above ~0.45 cycles per pixel.
        (0.45 * self.ppm / freq_per_mm).min(1.0) as f32
    }

    /// Fibrous streaks along the wall: `u` along, `dep` across, mm.
    #[inline]
    fn fibres(&self, u: f64, dep: f64, across: f64, seed: u32) -> f32 {
        let warp = 0.06 * value(u * 1.3, dep * 3.0, seed ^ 0x55) as f64;
        let k = self.aa(across);
        let maxf = 0.45 * self.ppm / across;
        k * fbm(u * 1.1, (dep + warp) * across, seed, 3, maxf.max(1.0))
    }

    fn shade(&self, cls: Cls, px: &mut Px) -> Rgb {
        let p = &self.pal;
        let hist = self.style == Style::Histology;
        let seed = self.seed;
        let (s, z) = (px.s, px.z);
        let aa = |f: f64| self.aa(f);
        match cls {
            Cls::Cornea | Cls::Sclera | Cls::Muscle | Cls::Ciliary => {
                let (phi, rho) = px.polar(self.centre);
                let ro = self.outer.at(phi) as f64;
                let u = phi * 12.0;
                let dep = ro - rho;
                match cls {
                    Cls::Cornea => {
                        let f = self.fibres(u * 0.7, dep, 38.0, seed ^ 0x101);
                        let cleft =
                            aa(30.0) * sstep(0.55, 0.8, value(u * 0.9, dep * 30.0, seed ^ 0x102));
                        let base = scale(p.cornea, 1.0 + 0.05 * f);
                        let k = if hist { 0.55 } else { 0.1 };
                        mix(base, p.bg, k * cleft)
                    }
                    Cls::Sclera => {
                        let f = self.fibres(u, dep, 20.0, seed ^ 0x201);
                        let blot = fbm(s * 1.5, z * 1.5, seed ^ 0x203, 2, 4.0);
                        let cleft =
                            aa(26.0) * sstep(0.6, 0.85, value(u * 0.6, dep * 26.0, seed ^ 0x202));
                        let ri = self.scl_inner.at(phi) as f64;
                        let frac = (dep / (ro - ri).max(0.05)).clamp(0.0, 1.0) as f32;
                        let mut c = scale(p.sclera, 1.0 + 0.10 * f + 0.04 * blot);
                        if hist {
                            c = mix(
                                c,
                                p.bg,
                                0.25 * cleft + 0.12 * (1.0 - sstep(0.0, 0.12, frac)),
                            );
                        } else {
                            c = mix(c, [222.0, 214.0, 190.0], 0.35 * cleft);
                            // faint brown lamina fusca on the inner face
                            c = mix(c, [170.0, 140.0, 110.0], 0.25 * sstep(0.85, 1.0, frac));
                        }
                        c
                    }
                    Cls::Muscle => {
                        let f = self.fibres(u * 0.8, dep, 30.0, seed ^ 0x301);
                        let gaps =
                            aa(14.0) * sstep(0.6, 0.8, value(u * 0.5, dep * 14.0, seed ^ 0x302));
                        let cross =
                            aa(60.0) * 0.04 * (u * 60.0 * std::f64::consts::TAU).sin() as f32;
                        mix(scale(p.muscle, 1.0 + 0.12 * f + cross), p.bg, 0.35 * gaps)
                    }
                    _ => {
                        // ciliary body: smooth muscle bundles along the wall, vessels
                        let f = self.fibres(u, dep, 16.0, seed ^ 0x401);
                        let (d1, d2) = cells(s * 6.0, z * 6.0, seed ^ 0x402);
                        let vessel = aa(12.0)
                            * (1.0 - sstep(0.0, 0.12, d1))
                            * 0.5
                            * sstep(0.2, 0.5, d2 - d1);
                        let c = scale(p.cb, 1.0 + 0.10 * f);
                        if hist {
                            mix(c, [226.0, 150.0, 190.0], vessel)
                        } else {
                            mix(c, [120.0, 40.0, 36.0], vessel)
                        }
                    }
                }
            }
            Cls::Epi => {
                let n = aa(90.0) * value(s * 90.0, z * 90.0, seed ^ 0x501);
                scale(p.epi, 1.0 + 0.12 * n)
            }
            Cls::Lining => {
                // retina: layered band; depth measured from the cavity surface
                let (phi, rho) = px.polar(self.centre);
                let rc = self.cavity.at(phi) as f64;
                let f = ((rho - rc) / self.retina_t.max(0.02)).clamp(0.0, 1.2) as f32;
                let nuc = sstep(0.28, 0.36, f) * (1.0 - sstep(0.46, 0.52, f))
                    + sstep(0.56, 0.62, f) * (1.0 - sstep(0.78, 0.86, f));
                let grain = aa(120.0) * value(s * 120.0, z * 120.0, seed ^ 0x601);
                let c = mix(p.retina, p.retina_nuc, 0.85 * nuc);
                scale(c, 1.0 + 0.08 * grain)
            }
            Cls::Choroid => {
                let (d1, d2) = cells(s * 14.0, z * 14.0, seed ^ 0x701);
                let lumen = aa(28.0) * (1.0 - sstep(0.05, 0.25, d1)) * sstep(0.1, 0.3, d2 - d1);
                let n = fbm(s * 20.0, z * 20.0, seed ^ 0x702, 2, 0.45 * self.ppm / 20.0);
                let c = scale(p.choroid, 1.0 + 0.15 * n);
                if hist {
                    mix(c, [200.0, 90.0, 110.0], 0.5 * lumen)
                } else {
                    mix(c, [110.0, 40.0, 30.0], 0.5 * lumen)
                }
            }
            Cls::Gap | Cls::CrackBg | Cls::Tear => p.bg,
            Cls::Iris => {
                let fib = aa(22.0)
                    * fbm(
                        s.abs() * 2.5,
                        z * 22.0,
                        seed ^ 0x801,
                        3,
                        0.45 * self.ppm / 22.0,
                    );
                let spots = aa(12.0) * sstep(0.5, 0.85, value(s * 12.0, z * 12.0, seed ^ 0x802));
                let crypt = aa(6.0) * sstep(0.6, 0.85, value(s * 6.0, z * 6.0, seed ^ 0x803));
                let c = mix(scale(p.iris, 1.0 + 0.08 * fib), p.iris_dark, 0.3 * spots);
                mix(c, p.bg, 0.2 * crypt)
            }
            Cls::IrisPig | Cls::CbPig => {
                let n = aa(60.0) * value(s * 60.0, z * 60.0, seed ^ 0x901);
                scale(p.pig, 1.0 + 0.2 * n)
            }
            Cls::Lens => {
                let q = v2(s, z) - self.lens_c;
                let q = q.rotate(-self.lens_rot);
                let [req, ha, hp] = self.lens_half;
                let hv = if q.y < 0.0 { ha } else { hp };
                let e = ((q.x / req).powi(2) + (q.y / hv).powi(2)).sqrt();
                let grain =
                    aa(70.0) * fbm(s * 70.0, z * 70.0, seed ^ 0xa01, 2, 0.45 * self.ppm / 70.0);
                let rings = aa(40.0)
                    * (e * 40.0 + 0.8 * value(s * 2.0, z * 2.0, seed ^ 0xa02) as f64).sin() as f32;
                let nuc = 1.0 - sstep(0.45, 0.8, e as f32);
                let c = mix(p.lens, p.lens_nuc, if hist { 0.6 * nuc } else { nuc });
                scale(c, 1.0 + 0.03 * grain + 0.012 * rings)
            }
            Cls::CrackDark => scale(p.lens, 0.62),
            Cls::Aqueous => {
                let n = fbm(s * 1.5, z * 1.5, seed ^ 0xb01, 2, 4.0);
                mix(p.bg, p.aqueous, 0.5 + 0.3 * n)
            }
            Cls::Vitreous => {
                let (phi, rho) = px.polar(self.centre);
                let dd = (self.cavity.at(phi) as f64 - rho).max(0.0);
                let wisp = fbm(s * 2.2, z * 2.2, seed ^ 0xc01, 3, 0.45 * self.ppm / 2.2);
                let strand = aa(6.0)
                    * (1.0 - sstep(0.0, 0.12, (value(s * 6.0, z * 1.5, seed ^ 0xc02)).abs()));
                let edge = (-(dd / 0.55)).exp() as f32;
                let a = (if hist { 0.45 } else { 0.3 }) * edge * (0.55 + 0.45 * wisp)
                    + 0.05 * strand * edge.sqrt();
                mix(p.bg, p.haze, a.clamp(0.0, 1.0))
            }
            Cls::Fat => {
                let cs = (0.08f64).max(3.0 / self.ppm);
                let (d1, d2) = cells(s / cs, z / cs, seed ^ 0xd01);
                let wall = 1.0 - sstep(0.04, 0.12, d2 - d1);
                let (l1, l2) = cells(s / 0.9, z / 0.9, seed ^ 0xd02);
                let _ = l1;
                let septum = 1.0 - sstep(0.02, 0.06, l2 - l1);
                let c = mix(p.fat, p.septa, 0.55 * wall);
                mix(c, p.septa, 0.8 * septum)
            }
            Cls::Nerve | Cls::NerveCore => {
                let (o, u) = self.nerve.unwrap_or((v2(0.0, 0.0), v2(0.0, 1.0)));
                let q = v2(s, z) - o;
                let (a, b) = (q.dot(u), q.dot(u.perp()));
                if cls == Cls::Nerve {
                    let f = self.fibres(a, b, 20.0, seed ^ 0xe01);
                    scale(p.sheath, 1.0 + 0.10 * f)
                } else {
                    let (d1, d2) = cells(a * 1.3, b * 1.8, seed ^ 0xe02);
                    let sept = 1.0 - sstep(0.03, 0.09, d2 - d1);
                    let f = self.fibres(a, b, 40.0, seed ^ 0xe03);
                    let c = scale(p.nerve, 1.0 + 0.06 * f);
                    mix(c, p.sheath, 0.7 * sept * aa(8.0))
                }
            }
            Cls::Dust => p.dust,
        }
    }

    fn background(&self, px: &Px) -> Rgb {
        let p = &self.pal;
        let n = fbm(px.s * 0.3, px.z * 0.3, self.seed ^ 0xf01, 2, 1.0);
        scale(p.bg, 1.0 + 0.012 * n)
    }

    #[inline]
    fn illumination(&self, x: f64, y: f64) -> f32 {
        let (w, h) = (self.width as f64, self.height as f64);
        let xn = 2.0 * x / w - 1.0;
        let yn = 2.0 * y / h - 1.0;
        let [gx, gy, vig, wob] = self.illum;
        let g = 1.0 + gx * xn + gy * yn + wob * value(xn * 1.2, yn * 1.2, self.seed ^ 0xf02) as f64;
        let r2 = 0.5 * (xn * xn + yn * yn);
        (g * (1.0 - vig * r2)) as f32
    }

    /// Renders the linear RGB image (before blur/noise), row-major `[r, g, b]` per pixel.
    pub fn render(&self) -> Vec<f32> {
        let (w, h) = (self.width, self.height);
        let nl = self.layers.len();
        let base_idx: Vec<Option<usize>> = self
            .layers
            .iter()
            .map(|(c, _)| {
                c.base()
                    .and_then(|b| self.layers.iter().position(|(k, _)| *k == b))
            })
            .collect();
        let mut out = vec![0.0f32; w * h * 3];
        let inv = 1.0 / self.ppm;
        let n = self.d.perp();
        out.par_chunks_mut(w * 3).enumerate().for_each_init(
            || {
                (
                    vec![0.0f32; nl * w],
                    vec![None::<(usize, usize)>; nl],
                    Vec::new(),
                )
            },
            |(cov, ranges, xs), (j, row)| {
                for (k, (_, t)) in self.layers.iter().enumerate() {
                    let c = &mut cov[k * w..(k + 1) * w];
                    let mut r: Option<(usize, usize)> = None;
                    for sub in 0..4 {
                        let y = j as f64 - 0.375 + 0.25 * sub as f64;
                        if let Some((a, b)) = t.add_coverage(j, y, 0.25, c, xs) {
                            r = Some(r.map_or((a, b), |(x0, x1)| (x0.min(a), x1.max(b))));
                        }
                    }
                    ranges[k] = r;
                }
                for i in 0..w {
                    let q = v2(i as f64, j as f64) - self.apex;
                    let mut px = Px {
                        s: q.dot(n) * inv,
                        z: q.dot(self.d) * inv,
                        polar: None,
                    };
                    let mut col = [0.0f32; 3];
                    let mut base_sum = 0.0f32;
                    let mut bg_over = 0.0f32;
                    let mut over_sum = vec_small();
                    for k in 0..nl {
                        let Some((a, b)) = ranges[k] else { continue };
                        if i < a || i > b {
                            continue;
                        }
                        let cv = cov[k * w + i].min(1.0);
                        if cv <= 0.0 {
                            continue;
                        }
                        let cls = self.layers[k].0;
                        if cls.is_base() {
                            base_sum += cv;
                            continue;
                        }
                        let c = self.shade(cls, &mut px);
                        for ch in 0..3 {
                            col[ch] += cv * c[ch];
                        }
                        match base_idx[k] {
                            Some(bi) => over_sum[bi] += cv,
                            None => bg_over += cv,
                        }
                    }
                    for k in 0..nl {
                        let Some((a, b)) = ranges[k] else { continue };
                        if i < a || i > b || !self.layers[k].0.is_base() {
                            continue;
                        }
                        let cv = cov[k * w + i].min(1.0);
                        let rem = (cv - over_sum[k]).max(0.0);
                        if rem <= 0.0 {
                            continue;
                        }
                        let c = self.shade(self.layers[k].0, &mut px);
                        for ch in 0..3 {
                            col[ch] += rem * c[ch];
                        }
                    }
                    let bg = (1.0 - base_sum.min(1.0) - bg_over).max(0.0);
                    if bg > 0.0 {
                        let c = self.background(&px);
                        for ch in 0..3 {
                            col[ch] += bg * c[ch];
                        }
                    }
                    if self.thickness != 1.0 {
                        let bg = self.pal.bg;
                        for ch in 0..3 {
                            col[ch] = bg[ch] * (col[ch].max(0.0) / bg[ch]).powf(self.thickness);
                        }
                    }
                    let il = self.illumination(i as f64, j as f64);
                    for ch in 0..3 {
                        row[3 * i + ch] = col[ch] * il;
                    }
                }
                for k in 0..nl {
                    if let Some((a, b)) = ranges[k] {
                        cov[k * w + a..=k * w + b].fill(0.0);
                    }
                }
            },
        );
        out
    }

    /// Blur, noise and quantization to 8-bit RGB.
    pub fn finish(&self, mut img: Vec<f32>) -> Vec<u8> {
        let (w, h) = (self.width, self.height);
        if self.blur > 0.05 {
            img = blur(&img, w, h, self.blur);
        }
        if let Some(t) = &self.tone {
            img.par_chunks_mut(3).for_each(|px| t.apply(px));
        }
        let sigma = self.noise as f32;
        let seed = self.seed ^ 0x00be_ef11;
        let mut out = vec![0u8; w * h * 3];
        out.par_chunks_mut(w * 3)
            .zip(img.par_chunks(w * 3))
            .enumerate()
            .for_each(|(j, (o, src))| {
                for i in 0..w {
                    let gl = gauss(i as u32, j as u32, 0, seed);
                    for ch in 0..3 {
                        let g = gauss(i as u32, j as u32, 1 + ch as u32, seed);
                        let v = src[3 * i + ch] + sigma * (0.8 * g + 0.6 * gl);
                        o[3 * i + ch] = v.round().clamp(0.0, 255.0) as u8;
                    }
                }
            });
        out
    }
}

fn vec_small() -> [f32; 32] {
    [0.0; 32]
}

/// Separable Gaussian blur of an interleaved RGB float image (clamped edges).
fn blur(img: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = k.iter().sum();
    for v in &mut k {
        *v /= sum;
    }
    let mut tmp = vec![0.0f32; img.len()];
    tmp.par_chunks_mut(w * 3)
        .zip(img.par_chunks(w * 3))
        .for_each(|(o, src)| {
            for i in 0..w as isize {
                let mut acc = [0.0f32; 3];
                for (t, kv) in k.iter().enumerate() {
                    let x = (i + t as isize - r).clamp(0, w as isize - 1) as usize;
                    for ch in 0..3 {
                        acc[ch] += kv * src[3 * x + ch];
                    }
                }
                o[3 * i as usize..3 * i as usize + 3].copy_from_slice(&acc);
            }
        });
    let mut out = vec![0.0f32; img.len()];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(j, o)| {
        for (t, kv) in k.iter().enumerate() {
            let y = (j as isize + t as isize - r).clamp(0, h as isize - 1) as usize;
            let src = &tmp[y * w * 3..(y + 1) * w * 3];
            for (a, b) in o.iter_mut().zip(src) {
                *a += kv * b;
            }
        }
    });
    out
}
