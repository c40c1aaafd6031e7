//! Realistic synthetic meridional eye-slice photographs with exact ground truth.
//!
//! [`generate`] builds the central (meridional) section of a human eyeball from [`Anatomy`]
//! (a schematic adult eye by default, or an individual drawn from the seed), optionally
//! damages it as sectioning does ([`Damage`]), adds extraocular tissue, places it at any
//! scale, angle and position in the image, and renders it as a photograph in one of three
//! [`Style`]s (a stained section, a fresh frozen one, a gross photograph of a bisected eye) as
//! taken by one of two [`Camera`]s (a scanner, a phone), with anti-aliased edges, blur, sensor
//! noise, optional JPEG artefacts, uneven lighting and dust. It returns the RGB image, a label image and the [`Truth`]: every
//! tissue's boundary polygons in pixels (filling them at pixel centres gives exactly the label
//! image), the segmentation target structures, the axis, and measurements of the generated
//! geometry.
//!
//! # Model frame and pose
//! The section lives in `(s, z)` mm: `z` along the symmetry axis from the anterior corneal
//! apex (`z = 0`) toward the posterior pole, `s` the signed distance from the axis. An image
//! point is `apex_px + z·ppm·d + s·ppm·n`, `d = (cos θ, sin θ)` the posterior axis direction
//! at angle `θ` (from `+x` toward `+y`, image `y` down) and `n = d` rotated by +90°.
//!
//! # Labels
//! | label | tissue |
//! |---|---|
//! | 0 | background (also the fascia gap and dust) |
//! | 1 | cornea |
//! | 2 | sclera |
//! | 3 | choroid_retina (the lining; includes a subretinal gap when the retina is detached) |
//! | 4 | iris |
//! | 5 | ciliary_body |
//! | 6 | lens (cracks included) |
//! | 7 | aqueous |
//! | 8 | vitreous |
//! | 9 | extraocular (optic nerve with sheath, fat, muscle) |
//!
//! Structures: `globe_outer` = labels 1–8, `globe_inner` = labels 4–8 (the wall is cornea +
//! sclera + lining), `lens`, `iris` and `ciliary_body` (one polygon per side). The aqueous is
//! the cavity anterior of the iris, the lens and the line from each ciliary process tip to
//! the lens equator; the vitreous is the rest of the cavity.
//!
//! ```
//! let p = eyeforge_phantom::PhantomParams { px_per_mm: 8.0, ..Default::default() };
//! let ph = eyeforge_phantom::generate(&p).unwrap();
//! assert_eq!(ph.rgb.len(), (ph.width * ph.height * 3) as usize);
//! assert!((ph.truth.measurements.axial_length - ph.truth.anatomy.axial_length).abs() < 0.01);
//! ```
#![deny(missing_docs)]

mod anatomy;
mod damage;
mod extra;
mod eye;
mod geom;
mod inits;
mod noise;
mod params;
mod render;
mod scan;
mod truth;

use eyeforge_core::{Grid2, Structure};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use anatomy::Anatomy;
pub use inits::{Evolve, InitShape, StructureInit};
pub use params::{Camera, Damage, PhantomParams, Style};
pub use truth::{AxisTruth, LegendEntry, Measurements, Region, Truth, LEGEND};

use eye::join;
use geom::*;
use render::{Cls, Polar, Scene};
use scan::EdgeTable;

/// Why a phantom could not be generated. Messages are one line and name the parameter.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PhantomError {
    /// A parameter is out of range.
    #[error("{0}")]
    Param(String),
    /// The anatomy is out of range or geometrically inconsistent.
    #[error("{0}")]
    Anatomy(String),
    /// The JPEG round trip failed.
    #[error("jpeg_quality: JPEG round trip failed: {0}")]
    Jpeg(String),
}

/// A generated phantom.
#[derive(Clone, Debug)]
pub struct Phantom {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Interleaved 8-bit RGB, row-major, `width × height × 3` bytes.
    pub rgb: Vec<u8>,
    /// Label of every pixel (legend in [`LEGEND`] and `truth.legend`).
    pub labels: Grid2<u8>,
    /// Ground truth.
    pub truth: Truth,
    inits: Vec<StructureInit>,
}

impl Phantom {
    /// Suggested initial regions for segmenting `globe_outer`, `globe_inner`, `lens`, `iris`
    /// and `ciliary_body` (see the `inits` module docs for how they are made and why each
    /// channel).
    pub fn suggested_inits(&self) -> Vec<StructureInit> {
        self.inits.clone()
    }

    /// The pixel mask of a structure (`globe_outer`, `globe_inner`, `lens`, `iris`,
    /// `ciliary_body`) or tissue (`cornea`, …, `extraocular`): its truth polygons filled at
    /// pixel centres. `None` for an unknown name.
    pub fn structure_mask(&self, name: &str) -> Option<Grid2<bool>> {
        let r = self
            .truth
            .structures
            .iter()
            .chain(&self.truth.tissues)
            .find(|r| r.name == name)?;
        let (rows, cols) = self.labels.shape();
        let t = EdgeTable::new(&r.polygons, rows);
        Some(scan::fill_mask(&t, rows, cols))
    }
}

fn sub_rng(seed: u64, tag: u64) -> ChaCha8Rng {
    let mut z = seed ^ tag.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

/// Generates a phantom. Deterministic: the same parameters give the same bytes on any
/// number of threads.
pub fn generate(p: &PhantomParams) -> Result<Phantom, PhantomError> {
    p.validate()?;
    let ppm = p.px_per_mm;
    let h = 0.05f64.min(0.9 / ppm);

    // --- anatomy and section ------------------------------------------------------------
    let (anat, mut sec) = match (&p.anatomy, p.vary_anatomy) {
        (Some(a), _) => (a.clone(), eye::build(a, h)?),
        (None, false) => {
            let a = Anatomy::default();
            let s = eye::build(&a, h)?;
            (a, s)
        }
        (None, true) => {
            let mut rng = sub_rng(p.seed, 1);
            let mut found = None;
            for _ in 0..60 {
                let a = Anatomy::sample(&mut rng);
                if let Ok(s) = eye::build(&a, h) {
                    found = Some((a, s));
                    break;
                }
            }
            match found {
                Some(f) => f,
                None => {
                    let a = Anatomy::default();
                    let s = eye::build(&a, h)?;
                    (a, s)
                }
            }
        }
    };

    // --- damage ------------------------------------------------------------------------------
    let mut rng = sub_rng(p.seed, 2);
    if p.damage.wall_deformation {
        let base = sec.clone();
        let mut ok = false;
        for _ in 0..10 {
            let mut s = base.clone();
            damage::wall_deformation(&mut s, &mut rng);
            if s.check("damage.wall_deformation").is_ok() {
                sec = s;
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(PhantomError::Anatomy(
                "damage.wall_deformation: no valid deformation found".into(),
            ));
        }
    }
    if p.damage.lens_tilt {
        damage::lens_tilt(&mut sec, &mut rng)?;
    }
    let mut gap_poly = None;
    if p.damage.retina_fold {
        let base = sec.clone();
        for _ in 0..10 {
            let mut s = base.clone();
            let g = damage::retina_fold(&mut s, &mut rng);
            if g.len() >= 6 && s.check("damage.retina_fold").is_ok() {
                sec = s;
                gap_poly = Some(g);
                break;
            }
        }
    }
    let cracks = if p.damage.lens_cracks {
        damage::lens_cracks(&sec, &mut rng, (0.03f64).max(1.3 / ppm))
    } else {
        Vec::new()
    };
    // Tears draw from their own stream, so the other damage of a seed stays as it was.
    let tears = if p.damage.wall_tear {
        damage::wall_tears(&sec, &mut sub_rng(p.seed, 10), 4.0 / ppm)
    } else {
        Vec::new()
    };

    // --- extraocular ------------------------------------------------------------------------
    let extra = if p.extraocular {
        let mut rng = sub_rng(p.seed, 3);
        extra::build(&sec, &mut rng, 0.12f64.max(2.5 / ppm))
    } else {
        Vec::new()
    };

    // --- pose --------------------------------------------------------------------------------
    let mut rng = sub_rng(p.seed, 4);
    let drawn_angle = rng.random::<f64>() * 360.0;
    let angle = p.axis_angle_deg.unwrap_or(drawn_angle);
    let th = angle.to_radians();
    let d = v2(th.cos(), th.sin());
    let n = d.perp();
    let to_px0 = |q: V2| d * (q.y * ppm) + n * (q.x * ppm);
    let outer_mm = sec.globe_outer();
    let (mut bx0, mut by0, mut bx1, mut by1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for q in outer_mm
        .iter()
        .chain(extra.iter().flat_map(|e| e.poly.iter()))
    {
        let v = to_px0(*q);
        bx0 = bx0.min(v.x);
        by0 = by0.min(v.y);
        bx1 = bx1.max(v.x);
        by1 = by1.max(v.y);
    }
    let margin = 1.5 * ppm + 2.0;
    let extra_w = rng.random_range(1.0..5.0) * ppm;
    let extra_h = rng.random_range(1.0..5.0) * ppm;
    let (width, height) = match p.size {
        Some(s) => s,
        None => (
            ((bx1 - bx0 + 2.0 * margin + extra_w).ceil() as u32).clamp(32, 4096),
            ((by1 - by0 + 2.0 * margin + extra_h).ceil() as u32).clamp(32, 4096),
        ),
    };
    let (ux, uy) = (rng.random::<f64>(), rng.random::<f64>());
    let apex = match p.apex_px {
        Some([x, y]) => v2(x, y),
        None => {
            let (lx, hx) = (margin - bx0, width as f64 - 1.0 - margin - bx1);
            let (ly, hy) = (margin - by0, height as f64 - 1.0 - margin - by1);
            if lx > hx || ly > hy {
                if p.size.is_some() {
                    return Err(PhantomError::Param(format!(
                        "size = {width}×{height} is too small for this globe at px_per_mm = {ppm}: need at least {}×{} (or give apex_px)",
                        (bx1 - bx0 + 2.0 * margin).ceil(),
                        (by1 - by0 + 2.0 * margin).ceil()
                    )));
                }
                v2(0.5 * (lx + hx), 0.5 * (ly + hy))
            } else {
                v2(lx + (hx - lx) * ux, ly + (hy - ly) * uy)
            }
        }
    };
    let (w, hgt) = (width as usize, height as usize);

    // --- truth polygons and labels (with a sub-micro-pixel nudge if a shared edge passes exactly
    // through a pixel centre) --------------------------------------------------------------
    let tissues_mm = sec.tissues();
    let inner_mm = sec.globe_inner();
    let extra_polys: Vec<Vec<V2>> = extra.iter().map(|e| e.poly.clone()).collect();
    let mut nudge = v2(0.0, 0.0);
    let mut attempt = 0;
    let (labels, tissues_px, outer_px, inner_px) = loop {
        let to_px = |q: &V2| {
            let v = apex + to_px0(*q) + nudge;
            [v.x, v.y]
        };
        let mp = |polys: &[Vec<V2>]| -> Vec<Vec<[f64; 2]>> {
            polys
                .iter()
                .map(|pl| pl.iter().map(to_px).collect())
                .collect()
        };
        let mut tpx: Vec<Vec<Vec<[f64; 2]>>> = tissues_mm.iter().map(|t| mp(t)).collect();
        tpx.push(mp(&extra_polys));
        let opx = mp(std::slice::from_ref(&outer_mm));
        let ipx = mp(std::slice::from_ref(&inner_mm));
        let tables: Vec<(u8, EdgeTable)> = tpx
            .iter()
            .enumerate()
            .map(|(i, t)| (i as u8 + 1, EdgeTable::new(t, hgt)))
            .collect();
        let (labels, conflicts) = scan::paint_labels(&tables, hgt, w);
        let bad_o = scan::mismatch(
            &EdgeTable::new(&opx, hgt),
            &labels,
            &[1, 2, 3, 4, 5, 6, 7, 8],
        );
        let bad_i = scan::mismatch(&EdgeTable::new(&ipx, hgt), &labels, &[4, 5, 6, 7, 8]);
        attempt += 1;
        if (conflicts == 0 && bad_o == 0 && bad_i == 0) || attempt >= 8 {
            break (labels, tpx, opx, ipx);
        }
        let delta = 1e-7 * (1u64 << (2 * attempt)) as f64;
        nudge = v2(delta, 0.618_034 * delta);
    };
    let to_px = |q: &V2| {
        let v = apex + to_px0(*q) + nudge;
        [v.x, v.y]
    };
    let mp = |polys: &[Vec<V2>]| -> Vec<Vec<[f64; 2]>> {
        polys
            .iter()
            .map(|pl| pl.iter().map(to_px).collect())
            .collect()
    };

    // --- dust -----------------------------------------------------------------------------------
    let centre = sec.centre;
    let outer_tab = Polar::new(centre, &outer_mm);
    let mut dust_px: Vec<Vec<[f64; 2]>> = Vec::new();
    if p.dust {
        let mut rng = sub_rng(p.seed, 5);
        let from_px = |x: f64, y: f64| {
            let q = v2(x, y) - apex;
            v2(q.dot(n) / ppm, q.dot(d) / ppm)
        };
        let clear = |q: V2| {
            let dq = q - centre;
            let phi = dq.x.atan2(dq.y);
            if dq.norm() < outer_tab.max_near(phi, 0.05) + 0.8 {
                return false;
            }
            extra_polys
                .iter()
                .all(|e| !inside(q, e) && e.iter().step_by(3).all(|v| v.dist(q) > 0.6))
        };
        let area_mm2 = (w * hgt) as f64 / (ppm * ppm);
        let n_specks =
            ((rng.random_range(10.0..30.0) * (area_mm2 / 1500.0).clamp(0.5, 2.0)) as usize).max(3);
        let n_fibres = rng.random_range(1..=4);
        let mut tries = 0;
        while dust_px.len() < n_specks + n_fibres && tries < 2000 {
            tries += 1;
            let fibre = dust_px.len() >= n_specks;
            let (x, y) = (
                rng.random::<f64>() * w as f64,
                rng.random::<f64>() * hgt as f64,
            );
            let shape: Vec<[f64; 2]> = if !fibre {
                let r = (rng.random_range(0.015..0.09) * ppm).max(0.7);
                let m = 9;
                let jit: Vec<f64> = (0..m).map(|_| rng.random_range(0.6..1.3)).collect();
                (0..m)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / m as f64;
                        [x + r * jit[k] * a.cos(), y + r * jit[k] * a.sin()]
                    })
                    .collect()
            } else {
                let len = rng.random_range(0.5..3.0) * ppm;
                let wid = (0.012 * ppm).max(0.8);
                let mut dir = rng.random::<f64>() * std::f64::consts::TAU;
                let curv = rng.random_range(-2.0..2.0) / len;
                let m = 24;
                let mut pts = vec![v2(x, y)];
                for _ in 1..m {
                    dir += curv * len / m as f64 + rng.random_range(-0.15..0.15);
                    let l = *pts.last().unwrap();
                    pts.push(l + v2(dir.cos(), dir.sin()) * (len / m as f64));
                }
                let nr = normals(&pts, false);
                let mut rib: Vec<V2> = (0..m).map(|k| pts[k] + nr[k] * (0.5 * wid)).collect();
                rib.extend((0..m).rev().map(|k| pts[k] - nr[k] * (0.5 * wid)));
                rib.iter().map(|v| [v.x, v.y]).collect()
            };
            if shape.iter().all(|v| clear(from_px(v[0], v[1]))) {
                dust_px.push(shape);
            }
        }
    }

    // --- render ---------------------------------------------------------------------------------
    let (r, l) = (&sec.right, &sec.left);
    let mut layers: Vec<(Cls, Vec<Vec<[f64; 2]>>)> = vec![
        (Cls::Cornea, tissues_px[0].clone()),
        (Cls::Sclera, tissues_px[1].clone()),
        (Cls::Lining, tissues_px[2].clone()),
        (Cls::Iris, tissues_px[3].clone()),
        (Cls::Ciliary, tissues_px[4].clone()),
        (Cls::Lens, tissues_px[5].clone()),
        (Cls::Aqueous, tissues_px[6].clone()),
        (Cls::Vitreous, tissues_px[7].clone()),
    ];
    for kind in [
        extra::ExtraKind::Nerve,
        extra::ExtraKind::Fat,
        extra::ExtraKind::Muscle,
    ] {
        let polys: Vec<Vec<V2>> = extra
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| e.poly.clone())
            .collect();
        let cls = match kind {
            extra::ExtraKind::Nerve => Cls::Nerve,
            extra::ExtraKind::Fat => Cls::Fat,
            extra::ExtraKind::Muscle => Cls::Muscle,
        };
        layers.push((cls, mp(&polys)));
    }
    let epi = join(&[
        (&l.cor_ant, true),
        (&r.cor_ant, false),
        (&r.cor_epi, true),
        (&l.cor_epi, false),
    ]);
    let choroid = join(&[
        (&r.scl_in_back, false),
        (&l.scl_in_back, true),
        (&l.lin_mid, false),
        (&r.lin_mid, true),
    ]);
    layers.push((Cls::Epi, mp(&[epi])));
    layers.push((Cls::Choroid, mp(&[choroid])));
    if let Some(g) = &gap_poly {
        layers.push((Cls::Gap, mp(std::slice::from_ref(g))));
    }
    layers.push((Cls::IrisPig, mp(&[r.iris_pig.clone(), l.iris_pig.clone()])));
    layers.push((Cls::CbPig, mp(&[r.cb_pig.clone(), l.cb_pig.clone()])));
    let dark: Vec<Vec<V2>> = cracks
        .iter()
        .filter(|c| !c.1)
        .map(|c| c.0.clone())
        .collect();
    let bgc: Vec<Vec<V2>> = cracks.iter().filter(|c| c.1).map(|c| c.0.clone()).collect();
    if !dark.is_empty() {
        layers.push((Cls::CrackDark, mp(&dark)));
    }
    if !bgc.is_empty() {
        layers.push((Cls::CrackBg, mp(&bgc)));
    }
    if !tears.is_empty() {
        layers.push((Cls::Tear, mp(&tears)));
    }
    let cores: Vec<Vec<V2>> = extra.iter().filter_map(|e| e.core.clone()).collect();
    if !cores.is_empty() {
        layers.push((Cls::NerveCore, mp(&cores)));
    }
    if !dust_px.is_empty() {
        layers.push((Cls::Dust, dust_px));
    }
    let layers: Vec<(Cls, EdgeTable)> = layers
        .into_iter()
        .filter(|(_, pl)| !pl.is_empty())
        .map(|(c, pl)| (c, EdgeTable::new(&pl, hgt)))
        .collect();

    let mut rng = sub_rng(p.seed, 6);
    // Always draw, so that giving a value does not shift the later draws.
    let (drawn_blur, drawn_noise) = (rng.random_range(0.6..1.0), rng.random_range(2.5..3.5));
    let thickness = p.section_thickness.unwrap_or(1.0);
    let transmitted = p.style != Style::Gross;
    let blur = p.blur_px.unwrap_or(drawn_blur);
    // A thick section's depth shows each edge over a band (given blur_px is taken as is).
    let blur = if transmitted && thickness > 1.0 && p.blur_px.is_none() {
        blur.hypot(0.5 * (thickness - 1.0))
    } else {
        blur
    };
    let noise_sigma = p.noise.unwrap_or(drawn_noise);
    let mut illum = [
        rng.random_range(-0.05..0.05),
        rng.random_range(-0.05..0.05),
        rng.random_range(0.06..0.14),
        rng.random_range(0.01..0.03),
    ];
    let tex_seed = rng.random::<u32>();
    // The phone's draws come from their own stream, so a scanner phantom of a seed is the
    // same image it always was.
    let mut tone = None;
    let mut jpeg_quality = p.jpeg_quality;
    let mut noise_sigma = noise_sigma;
    if p.camera == Camera::Phone {
        let mut rng = sub_rng(p.seed, 9);
        let fall = rng.random_range(0.0..std::f64::consts::TAU);
        illum = [
            0.15 * fall.cos(),
            0.15 * fall.sin(),
            rng.random_range(0.25..0.45),
            rng.random_range(0.02..0.05),
        ];
        let gains = [(); 3].map(|_| rng.random_range(0.85f32..1.15));
        tone = Some(render::Tone {
            gains,
            gamma: rng.random_range(0.8..1.25),
            saturation: rng.random_range(0.8..1.3),
        });
        let (q, n) = (rng.random_range(60u8..=85), rng.random_range(4.0..7.0));
        jpeg_quality = jpeg_quality.or(Some(q));
        noise_sigma = p.noise.unwrap_or(n);
    }
    let nerve = extra
        .iter()
        .find(|e| e.kind == extra::ExtraKind::Nerve)
        .map(|e| (e.origin, e.dir));
    let scene = Scene {
        width: w,
        height: hgt,
        style: p.style,
        seed: tex_seed,
        ppm,
        apex: apex + nudge,
        d,
        layers,
        centre,
        outer: outer_tab,
        scl_inner: Polar::new(centre, &sec.sclera_inner()),
        cavity: Polar::new(centre, &inner_mm),
        lens_c: sec.lens_centre,
        lens_rot: sec.lens_rot,
        lens_half: sec.lens_half,
        nerve,
        retina_t: anat.lining_thickness * (1.0 - anat.choroid_fraction),
        illum,
        blur,
        noise: noise_sigma,
        tone,
        pal: render::palette(p.style),
        thickness: if transmitted { thickness as f32 } else { 1.0 },
    };
    let img = scene.render();
    let mut rgb = scene.finish(img);
    if let Some(q) = jpeg_quality {
        rgb = jpeg_round_trip(&rgb, width, height, q)?;
    }

    // --- truth ----------------------------------------------------------------------------------
    let measurements = truth::measure(&sec);
    let lt = measurements.lens_thickness.max(1.0);
    let name = |i: usize| LEGEND[i].1.to_string();
    let tissues: Vec<Region> = tissues_px
        .iter()
        .enumerate()
        .map(|(i, pl)| Region {
            name: name(i + 1),
            label: i as u8 + 1,
            polygons: pl.clone(),
        })
        .collect();
    let structures = vec![
        Region {
            name: Structure::GlobeOuter.name().into(),
            label: 0,
            polygons: outer_px,
        },
        Region {
            name: Structure::GlobeInner.name().into(),
            label: 0,
            polygons: inner_px,
        },
        Region {
            name: Structure::Lens.name().into(),
            label: 6,
            polygons: tissues_px[5].clone(),
        },
        Region {
            name: Structure::Iris.name().into(),
            label: 4,
            polygons: tissues_px[3].clone(),
        },
        Region {
            name: Structure::CiliaryBody.name().into(),
            label: 5,
            polygons: tissues_px[4].clone(),
        },
    ];
    let angle_deg = angle.rem_euclid(360.0);
    let pole = apex + d * (measurements.axial_length * ppm);
    let mut params = p.clone();
    params.size = Some((width, height));
    params.axis_angle_deg = Some(angle);
    params.apex_px = Some([apex.x, apex.y]);
    params.anatomy = Some(anat.clone());
    params.blur_px = Some(blur);
    params.noise = Some(noise_sigma);
    params.jpeg_quality = jpeg_quality;
    let truth = Truth {
        px_per_mm: ppm,
        axis: AxisTruth {
            point: [apex.x, apex.y],
            direction: [d.x, d.y],
            angle_deg,
        },
        anterior_apex_px: [apex.x, apex.y],
        posterior_pole_px: [pole.x, pole.y],
        legend: LEGEND
            .iter()
            .map(|(l, n)| LegendEntry {
                label: *l,
                name: n.to_string(),
            })
            .collect(),
        tissues: {
            let mut t = tissues;
            t.push(Region {
                name: name(9),
                label: 9,
                polygons: tissues_px[8].clone(),
            });
            t
        },
        structures,
        anatomy: anat.clone(),
        measurements,
        params,
    };

    // --- suggested inits ------------------------------------------------------------------------
    let clamp = |v: V2| {
        [
            v.x.clamp(0.0, width as f64 - 1.0),
            v.y.clamp(0.0, height as f64 - 1.0),
        ]
    };
    let poly_px =
        |v: &[V2]| -> Vec<[f64; 2]> { v.iter().map(|q| clamp(apex + to_px0(*q))).collect() };
    let lens_mm = sec.lens();
    let lens_tab = Polar::new(sec.lens_centre, &lens_mm);
    let mk = |s: Structure, shapes: Vec<Vec<V2>>, evolve: Evolve| StructureInit {
        name: s,
        shapes: shapes
            .iter()
            .map(|s| InitShape::Polygon(poly_px(s)))
            .collect(),
        evolve,
        channel: inits::channel(s, p.style).into(),
    };
    let mk_px = |s: Structure, shapes: Vec<Vec<[f64; 2]>>, evolve: Evolve| StructureInit {
        name: s,
        shapes: shapes
            .into_iter()
            .map(|s| InitShape::Polygon(s.into_iter().map(|q| clamp(v2(q[0], q[1]))).collect()))
            .collect(),
        evolve,
        channel: inits::channel(s, p.style).into(),
    };
    let inits = vec![
        mk_px(
            Structure::GlobeOuter,
            inits::inset_px(&truth, Structure::GlobeOuter, inits::OUTER_INSET_MM * ppm),
            Evolve::Grow,
        ),
        mk_px(
            Structure::GlobeInner,
            inits::inset_px(&truth, Structure::GlobeInner, inits::INNER_INSET_MM * ppm),
            Evolve::Grow,
        ),
        mk(
            Structure::Lens,
            vec![inits::star(
                sec.lens_centre,
                &lens_tab,
                36,
                -0.15 * lt,
                false,
            )],
            Evolve::Grow,
        ),
        mk(
            Structure::Iris,
            vec![r.iris_init.clone(), l.iris_init.clone()],
            Evolve::Grow,
        ),
        mk(
            Structure::CiliaryBody,
            vec![r.cb_init.clone(), l.cb_init.clone()],
            Evolve::Grow,
        ),
    ];

    Ok(Phantom {
        width,
        height,
        rgb,
        labels,
        truth,
        inits,
    })
}

fn jpeg_round_trip(rgb: &[u8], w: u32, h: u32, q: u8) -> Result<Vec<u8>, PhantomError> {
    use image::codecs::jpeg::JpegEncoder;
    use image::ImageEncoder;
    let mut buf = Vec::new();
    JpegEncoder::new_with_quality(&mut buf, q)
        .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| PhantomError::Jpeg(e.to_string()))?;
    let img = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)
        .map_err(|e| PhantomError::Jpeg(e.to_string()))?;
    Ok(img.to_rgb8().into_raw())
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
