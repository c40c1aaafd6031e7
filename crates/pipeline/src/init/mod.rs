//! Automatic initialisation: the initial regions of the five structures and a first axis,
//! from the slice image alone (no truth, no drawing), so that a photograph nobody has
//! outlined can be segmented.
//!
//! The steps, on a working copy of the image reduced so that the globe is about
//! [`WORK_GLOBE_PX`] pixels across:
//! 1. *tissue*: the Euclidean RGB distance from the slide's background colour
//!    ([`Channel::BackgroundDistance`]) above a threshold set from the background's own noise
//!    (the median absolute deviation of a border band) and Otsu's split of the whole image;
//! 2. *globe*: the largest tissue component whose holes hold a cavity; the cavity is its
//!    largest hole (the vitreous and the chambers, which show the slide through them); the
//!    wall is sealed by closings of growing radius when it has a gap;
//! 3. *lens*: the largest tissue component lying inside the cavity;
//! 4. *axis*: through the lens's centroid along its minor principal axis (the lens is
//!    thinner along the optical axis than across it), pointing away from the lens toward the
//!    cavity's centroid (posterior);
//! 5. *wall thickness*: the median, over the outer boundary of the globe component, of the
//!    distance to the cavity (attached muscle, fat and nerve cover a minority of it);
//! 6. *iris and ciliary body*: the tissue of the globe component deeper than 1.1 wall
//!    thicknesses from the outside, in front of the lens's posterior quarter: in front of the
//!    lens and within its semi-diameter of the axis it is iris, beyond the lens's rim
//!    ciliary body. The iris must hang free in the aqueous (its way out of the globe crosses
//!    the cavity), the ciliary body must be darker than the wall over it (the uvea is
//!    pigmented): the back of a cornea thicker than the sclera lies as deep and is neither.
//!    Either test is dropped when it would leave almost nothing (a cornea too pale to be
//!    tissue, a section without pigment);
//! 7. *initial regions*: globe_outer shrinks from 2 px outside the globe (tissue farther than
//!    1.5 wall thicknesses from the cavity and the uvea in it cut off); globe_inner grows from the cavity eroded by a pixel (it contains the iris
//!    and the ciliary body); the lens grows from its component eroded by a pixel; the iris
//!    and ciliary body grow from their deep parts.
//!
//! The scale, when not given, is estimated from the globe's size: an outer diameter of
//! [`DEFAULT_GLOBE_DIAMETER_MM`], and the result says so.

use eyeforge_contour::{simplify, zero_contours};
use eyeforge_core::{Grid2, Point2, Structure};
use eyeforge_imageio::{Channel, Image};
use serde::Serialize;

use crate::spec::{Evolve, InitShape, OneOrMany, Params, SegmentSpec, StructureSpec};

/// Globe size the working copy is reduced to, pixels across: fine enough that a 0.4 mm wall
/// is 6 px there, coarse enough that a 4096² slice is initialised in well under a second.
pub const WORK_GLOBE_PX: f64 = 360.0;

/// Outer diameter of the globe assumed when the scale is not given (adult human eye).
pub const DEFAULT_GLOBE_DIAMETER_MM: f64 = 24.0;

/// Why no initialisation could be proposed.
#[derive(Debug, thiserror::Error)]
pub enum InitError {
    /// The image has too few pixels to hold an eye.
    #[error("the image is {0}×{1} px, too small to hold a slice of an eye")]
    TooSmall(u32, u32),
    /// Nothing differs from the background.
    #[error("no tissue found: the image is blank or uniform (nothing differs from its background colour)")]
    Blank,
    /// Tissue, but no closed wall around a cavity.
    #[error("no globe found: no tissue encloses a cavity (not a meridional section of a whole eye, or its wall is broken)")]
    NoGlobe,
    /// A globe, but no lens inside it.
    #[error("no lens found inside the globe's cavity (it may touch the iris or be missing)")]
    NoLens,
}

/// One structure's proposal.
#[derive(Clone, Debug, Serialize)]
pub struct ProposedStructure {
    /// The structure's name.
    pub name: eyeforge_core::StructureName,
    /// Its initial region: polygons in image pixels.
    pub polygons: Vec<Vec<[f64; 2]>>,
    /// `grow` or `shrink`.
    pub evolve: Evolve,
    /// The channel chosen for it.
    pub channel: Channel,
    /// Contrast of the structure's region against its surroundings in that channel, in units
    /// of the background's noise.
    pub contrast: f64,
}

/// What the automatic initialisation found.
#[derive(Clone, Debug, Serialize)]
pub struct AutoInit {
    /// Image size, pixels.
    pub width: u32,
    /// Image size, pixels.
    pub height: u32,
    /// A point of the first axis (the lens's centroid), pixels `(x, y)`.
    pub axis_point: [f64; 2],
    /// Unit direction of the first axis, pointing posterior.
    pub axis_direction: [f64; 2],
    /// Pixels per millimetre: given, or estimated from the globe's size.
    pub px_per_mm: f64,
    /// Whether `px_per_mm` was estimated.
    pub scale_estimated: bool,
    /// Outer diameter of the globe across the axis, pixels.
    pub globe_diameter_px: f64,
    /// Median wall thickness, pixels.
    pub wall_thickness_px: f64,
    /// The threshold on the background distance that separated tissue from slide.
    pub tissue_threshold: f64,
    /// The structures, in segmentation order.
    pub structures: Vec<ProposedStructure>,
    /// One line per finding, for the log.
    pub notes: Vec<String>,
}

#[cfg(test)]
mod tests;
mod work;
mod write;

pub(crate) use work::distance_to;
use work::*;
pub use write::{failure_figure, init_figure, write_init};

/// Whether `image` is uniform: all white, all black, one flat grey (its grey level and its
/// distance from the background colour vary by less than [`BLANK_RANGE`] over the image,
/// averaged in blocks so that single-pixel noise does not count): no tissue to segment.
pub fn is_blank(image: &Image) -> bool {
    let (w, h) = (image.width as usize, image.height as usize);
    if w < 2 || h < 2 {
        return true;
    }
    let fr = Frame::whole(w, h, (w.max(h) / 256).max(1));
    [Channel::Gray, Channel::BackgroundDistance]
        .iter()
        .all(|&ch| {
            let g = fr.reduce(&image.channel(ch));
            let (lo, hi) = g
                .as_slice()
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            hi - lo < BLANK_RANGE
        })
}

/// Grey levels (of 255) an image must vary by to hold anything: less is a blank slide.
pub const BLANK_RANGE: f32 = 4.0;

/// Proposes initial regions for the five structures of `image` and a first axis.
///
/// `px_per_mm`: the scale when known; otherwise it is estimated from the globe's size.
///
/// # Errors
/// [`InitError`] when the image is not a meridional section that can be read: blank, no
/// globe, no lens.
pub fn auto_init(image: &Image, px_per_mm: Option<f64>) -> Result<AutoInit, InitError> {
    let (w, h) = (image.width as usize, image.height as usize);
    if w < 32 || h < 32 {
        return Err(InitError::TooSmall(image.width, image.height));
    }
    // Everything after this works on reduced copies: the full-resolution image is read once,
    // as its three colour planes (the channels of a 4096² slice, six of them at full size,
    // took most of the time).
    let planes = [Channel::R, Channel::G, Channel::B].map(|ch| image.channel(ch));
    let bg = image.background_colour();
    let bgd = Grid2::from_fn(h, w, |r, c| {
        let d: f32 = (0..3).map(|k| (planes[k][(r, c)] - bg[k]).powi(2)).sum();
        d.sqrt().min(255.0)
    });

    // Pass 1, coarse: where the tissue is. First as the distance from the slide's single
    // colour; where that finds nothing (a phone's light falls off by a third toward the
    // corners, more than the tissue's contrast with one slide colour), as the distance from
    // the slide's colour at each pixel: per channel, a plane and a vignette fitted to the
    // photograph's border; pass 2 then measures from those levels too.
    let f1 = (w.max(h) / 512).max(1);
    let fr1 = Frame::whole(w, h, f1);
    // `faint`: the threshold is set by the slide's noise alone, not by Otsu's split, which lies
    // above a pale wall when the lens or the uvea is far darker than it.
    let locate_with = |g1: &Grid2<f32>, faint: bool| -> Result<Grid2<bool>, InitError> {
        let t = (g1.rows().min(g1.cols()) / 40).max(1);
        let (bg_med, bg_sd) = robust_stats(border_values(g1, t));
        let hi = g1.as_slice().iter().copied().fold(0.0f32, f32::max);
        if hi - bg_med < 8.0 * bg_sd.max(0.5) {
            return Err(InitError::Blank);
        }
        let noise = bg_med + 5.0 * bg_sd.max(0.5);
        let thr1 = if faint {
            noise.max(bg_med + 12.0)
        } else {
            otsu(g1.as_slice(), 0.0, hi).max(noise)
        };
        let (tissue1, n1) = largest(&g1.map(|&v| v > thr1));
        if n1 < 64 {
            return Err(InitError::Blank);
        }
        Ok(tissue1)
    };
    let locate = |g1: &Grid2<f32>| locate_with(g1, false);
    // The distance of each pixel of `planes` (a `rows × cols` grid) from the slide's level.
    let from_levels = |planes: &[Grid2<f32>; 3], levels: &[Level; 3]| {
        let (rows, cols) = planes[0].shape();
        Grid2::from_fn(rows, cols, |r, c| {
            let (x, y) = unit_xy(r, c, rows, cols);
            let d: f32 = (0..3)
                .map(|k| (planes[k][(r, c)] - levels[k].at(x, y) as f32).powi(2))
                .sum();
            d.sqrt().min(255.0)
        })
    };
    // The slide's level per channel, fitted to the border of pass 1's reduced planes, and
    // the distances from it at that reduction.
    let slide_levels = || {
        let small = planes.each_ref().map(|p| fr1.reduce(p));
        let t = (small[0].rows().min(small[0].cols()) / 50).max(1);
        let levels = small.each_ref().map(|g| fit_level(g, t, true));
        let reduced = from_levels(&small, &levels);
        (levels, reduced)
    };
    let (tissue1, bgd, levelled) = match locate(&fr1.reduce(&bgd)) {
        Ok(t) => (t, bgd, false),
        Err(InitError::Blank) => {
            let (levels, reduced) = slide_levels();
            let tissue1 = locate(&reduced)?;
            // The vignette spans the globe's box too: pass 2 measures from the same levels.
            (tissue1, from_levels(&planes, &levels), true)
        }
        Err(e) => return Err(e),
    };
    // Pass 2 from the tissue of pass 1 and the distances `bgd` from the slide.
    let globe = |tissue1: &Grid2<bool>, bgd: &Grid2<f32>| -> Result<AutoInit, InitError> {
        let (mut rmin, mut rmax, mut cmin, mut cmax) = (usize::MAX, 0, usize::MAX, 0);
        for r in 0..tissue1.rows() {
            for c in 0..tissue1.cols() {
                if tissue1[(r, c)] {
                    rmin = rmin.min(r);
                    rmax = rmax.max(r);
                    cmin = cmin.min(c);
                    cmax = cmax.max(c);
                }
            }
        }
        // Pass 2: the globe's box with a margin, reduced to about WORK_GLOBE_PX across.
        let side = ((rmax - rmin).max(cmax - cmin) + 1) * f1;
        let f = ((side as f64 / WORK_GLOBE_PX).round() as usize).max(1);
        let margin = side / 10 + 4 * f;
        let r0 = (rmin * f1).saturating_sub(margin);
        let c0 = (cmin * f1).saturating_sub(margin);
        let r1 = ((rmax + 1) * f1 + margin).min(h);
        let c1 = ((cmax + 1) * f1 + margin).min(w);
        let frame = Frame {
            r0,
            c0,
            f,
            rows: (r1 - r0) / f,
            cols: (c1 - c0) / f,
        };
        let g0 = frame.reduce(bgd);
        // Uneven light and vignetting: the slide's level is a plane fitted to the crop's border
        // band; tissue is what rises above it.
        let tb = (g0.rows().min(g0.cols()) / 25).max(2);
        let surface = background_surface(&g0, tb);
        let g = Grid2::from_fn(g0.rows(), g0.cols(), |r, c| {
            (g0[(r, c)] - surface[(r, c)]).max(0.0)
        });
        let (_, sd) = robust_stats(
            border_values(&g0, tb)
                .into_iter()
                .zip(border_values(&surface, tb))
                .map(|(v, b)| v - b)
                .collect(),
        );
        let sd = sd.max(0.5);
        let hi = g.as_slice().iter().copied().fold(0.0f32, f32::max);
        // Pale tissue (a lens, a cornea) lies far below Otsu's split between the slide and the
        // stained wall: the threshold is set by the background's noise, Otsu only caps it.
        let threshold = (6.0 * sd).max(12.0).min(otsu(g.as_slice(), 0.0, hi));
        let raw = g.map(|&v| v > threshold);
        // Pale tissue (a cryosection's cornea) can lie under the threshold while the stained wall
        // around it is far above: hysteresis keeps the faint pixels connected to strong ones.
        // The most inclusive mask is tried first; one whose cavity fills is given up for the next.
        let mut attempts: Vec<(Grid2<bool>, f32)> = [(3.0 * sd).max(8.0), (4.5 * sd).max(10.0)]
            .into_iter()
            .map(|low| (hysteresis(&g, low, threshold), low))
            .collect();
        // A mask more inclusive than the threshold's may take a faintly stained vitreous for
        // tissue, which a slide of less noise (a finer scan, reduced more) lets through: one
        // whose cavity lost more than CAVITY_KEPT of the threshold mask's is given up.
        let strict = cavity_area(&raw);
        attempts
            .retain(|(m, _)| strict == 0 || cavity_area(m) as f64 >= CAVITY_KEPT * strict as f64);
        attempts.push((raw, threshold));
        let mut last = InitError::NoGlobe;
        for (raw, threshold) in attempts {
            let mut notes = Vec::new();
            let attempt = (|| -> Result<AutoInit, InitError> {
                // The globe: the tissue component with the largest enclosed cavity, sealing gaps.
                let mut found = None;
                for radius in [0.0f32, 1.5, 3.0, 5.0] {
                    let sealed = close(&raw, radius);
                    let (lab, sizes) = label(&sealed, true);
                    let filled_all = fill_holes(&sealed);
                    let holes = Grid2::from_fn(sealed.rows(), sealed.cols(), |r, c| {
                        filled_all[(r, c)] && !sealed[(r, c)]
                    });
                    let (cavity, ncav) = largest(&holes);
                    if ncav < sealed.len() / 50 {
                        continue;
                    }
                    // The wall is the component that touches the cavity most.
                    let mut touch = vec![0usize; sizes.len()];
                    for r in 1..sealed.rows() - 1 {
                        for c in 1..sealed.cols() - 1 {
                            if cavity[(r, c)] {
                                for (dr, dc) in [(0i64, 1i64), (0, -1), (1, 0), (-1, 0)] {
                                    let l =
                                        lab[((r as i64 + dr) as usize, (c as i64 + dc) as usize)];
                                    touch[l as usize] += 1;
                                }
                            }
                        }
                    }
                    touch[0] = 0;
                    let wall_id = (1..touch.len()).max_by_key(|&i| touch[i]).unwrap_or(0);
                    if wall_id == 0 {
                        continue;
                    }
                    if radius > 0.0 {
                        notes.push(format!(
                            "the globe wall has gaps, sealed by a closing of {:.1} px",
                            radius * f as f32
                        ));
                    }
                    found = Some((sealed, lab, wall_id as u32, cavity));
                    break;
                }
                let Some((sealed, lab, wall_id, cavity)) = found else {
                    return Err(InitError::NoGlobe);
                };
                let wall_all = lab.map(|&l| l == wall_id);
                let wall_filled = fill_holes(&wall_all);
                let outside = wall_filled.map(|m| !m);
                let d_out = distance_to(&outside);
                // The wall's thickness: over its outer rim, the distance to the cavity.
                let d_cav0 = distance_to(&cavity);
                let rim_thickness = |wall: &Grid2<bool>, d: &Grid2<f32>| {
                    let mut rim = Vec::new();
                    for r in 1..wall.rows() - 1 {
                        for c in 1..wall.cols() - 1 {
                            if wall[(r, c)]
                                && (outside[(r - 1, c)]
                                    || outside[(r + 1, c)]
                                    || outside[(r, c - 1)]
                                    || outside[(r, c + 1)])
                            {
                                rim.push(d[(r, c)]);
                            }
                        }
                    }
                    median(&mut rim).max(1.0)
                };
                let thick0 = rim_thickness(&wall_all, &d_cav0);
                // The lens: the thickest tissue inside the wall. An opening by a disc wider than the wall
                // removes the wall, the iris and any thin bridge from the lens to them (a lens that
                // touches the iris is one component with the wall).
                let tissue_in = Grid2::from_fn(wall_all.rows(), wall_all.cols(), |r, c| {
                    sealed[(r, c)] && wall_filled[(r, c)]
                });
                let ro = (1.2 * thick0).max(2.0);
                let eroded = distance_to(&tissue_in.map(|m| !m)).map(|&d| d > ro);
                let opened = distance_to(&eroded).map(|&d| d <= ro);
                let (olab, osizes) = label(
                    &Grid2::from_fn(opened.rows(), opened.cols(), |r, c| {
                        opened[(r, c)] && tissue_in[(r, c)]
                    }),
                    true,
                );
                // The lens keeps clear of the outside: a blob with more than a tenth of its pixels
                // within a wall's thickness of it is wall, nerve or muscle.
                let mut near = vec![0usize; osizes.len()];
                for (l, d) in olab.as_slice().iter().zip(d_out.as_slice()) {
                    if *l != 0 && *d <= thick0 {
                        near[*l as usize] += 1;
                    }
                }
                let best = (1..osizes.len())
                    .filter(|&id| near[id] * 10 < osizes[id])
                    .map(|id| (id, osizes[id]))
                    .max_by_key(|x| x.1)
                    .unwrap_or((0, 0));
                let n_inside = wall_filled.as_slice().iter().filter(|&&b| b).count();
                if best.0 == 0 || best.1 < n_inside / 400 {
                    return Err(InitError::NoLens);
                }
                let lens = fill_holes(&olab.map(|&l| l as usize == best.0));
                // What the opening shaved off the lens, and the pieces a crack cut from it: tissue
                // that touches the lens but not the wall's band (as the iris and ciliary body do),
                // smaller than the lens (the cavity's faint texture can be one large component).
                let lens_area = lens.as_slice().iter().filter(|&&b| b).count();
                let join = |lens: &Grid2<bool>,
                            pieces: &Grid2<bool>,
                            reach: f32,
                            depth: Option<(&Grid2<f32>, f32)>| {
                    let (pl, psizes) = label(pieces, false);
                    let d_lens = distance_to(lens);
                    let n = psizes.len();
                    let (mut at_lens, mut at_band, mut deepest) =
                        (vec![false; n], vec![false; n], vec![0.0f32; n]);
                    for (i, &l) in pl.as_slice().iter().enumerate() {
                        let l = l as usize;
                        if l != 0 {
                            at_band[l] |= d_out.as_slice()[i] <= thick0;
                            at_lens[l] |= d_lens.as_slice()[i] <= reach;
                            if let Some((d, _)) = depth {
                                deepest[l] = deepest[l].max(d.as_slice()[i]);
                            }
                        }
                    }
                    let deep_enough = |l: usize| depth.is_none_or(|(_, least)| deepest[l] >= least);
                    Grid2::from_fn(lens.rows(), lens.cols(), |r, c| {
                        let l = pl[(r, c)] as usize;
                        lens[(r, c)]
                            || (l != 0
                                && at_lens[l]
                                && !at_band[l]
                                && deep_enough(l)
                                && 2 * psizes[l] <= lens_area)
                    })
                };
                let outside_lens = |lens: &Grid2<bool>| {
                    Grid2::from_fn(lens.rows(), lens.cols(), |r, c| {
                        tissue_in[(r, c)] && !lens[(r, c)]
                    })
                };
                let lens = join(&lens, &outside_lens(&lens), 1.0, None);
                // A piece that the iris touches is cut from it by an opening thinner than the wall
                // (the iris is thinner still, the piece as thick as the lens).
                let lens = {
                    let rp = (LENS_PIECE_OPENING * thick0).max(1.5);
                    let rest = outside_lens(&lens);
                    let depth = distance_to(&rest.map(|m| !m));
                    let opened = distance_to(&depth.map(|&d| d > rp)).map(|&d| d <= rp);
                    let pieces = Grid2::from_fn(lens.rows(), lens.cols(), |r, c| {
                        rest[(r, c)] && opened[(r, c)]
                    });
                    join(
                        &lens,
                        &pieces,
                        rp + 1.5,
                        Some((&depth, LENS_PIECE_DEPTH * rp)),
                    )
                };
                let wall = Grid2::from_fn(wall_all.rows(), wall_all.cols(), |r, c| {
                    wall_all[(r, c)] && !lens[(r, c)]
                });
                let inside = Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                    wall_filled[(r, c)] && !wall[(r, c)]
                });
                let lc = centroid(&lens).ok_or(InitError::NoLens)?;
                let gc = centroid(&inside).ok_or(InitError::NoGlobe)?;
                let (_, minor) = principal_axes(&lens, lc);
                let mut dir = minor;
                if dir[0] * (gc.0 - lc.0) + dir[1] * (gc.1 - lc.1) < 0.0 {
                    dir = [-dir[0], -dir[1]];
                }
                // Distances from the cavity with the lens in it.
                let d_cav = distance_to(&inside);
                let thick = rim_thickness(&wall, &d_cav);
                // The globe's outer diameter across the axis: the inside's extent plus the wall on
                // each side, measured along that line (the thinner of the two, since a muscle or
                // fat attached on one side would add to it).
                let (mut vmin, mut vmax) =
                    ((f64::INFINITY, (0.0, 0.0)), (f64::NEG_INFINITY, (0.0, 0.0)));
                for r in 0..inside.rows() {
                    for c in 0..inside.cols() {
                        if inside[(r, c)] {
                            let v = -(c as f64 - lc.0) * dir[1] + (r as f64 - lc.1) * dir[0];
                            if v < vmin.0 {
                                vmin = (v, (c as f64, r as f64));
                            }
                            if v > vmax.0 {
                                vmax = (v, (c as f64, r as f64));
                            }
                        }
                    }
                }
                let perp = [-dir[1], dir[0]];
                let wall_along = |(x, y): (f64, f64), sign: f64| {
                    let mut n = 0.0;
                    let mut entered = false;
                    for k in 1..(4.0 * thick) as usize + 8 {
                        let (px, py) =
                            (x + sign * perp[0] * k as f64, y + sign * perp[1] * k as f64);
                        let (r, c) = (py.round(), px.round());
                        if r < 0.0 || c < 0.0 || r >= wall.rows() as f64 || c >= wall.cols() as f64
                        {
                            break;
                        }
                        let w = wall[(r as usize, c as usize)];
                        if w {
                            entered = true;
                            n = k as f64;
                        } else if entered {
                            break;
                        }
                    }
                    n
                };
                let t_side = wall_along(vmin.1, -1.0).min(wall_along(vmax.1, 1.0));
                let t_side = if t_side > 0.0 { t_side } else { thick as f64 };
                let diameter_work = (vmax.0 - vmin.0) + 2.0 * t_side;
                let globe_diameter_px = diameter_work * f as f64;
                let (ppm, estimated) = match px_per_mm {
                    Some(s) => (s, false),
                    None => {
                        let s = globe_diameter_px / DEFAULT_GLOBE_DIAMETER_MM;
                        notes.push(format!(
                        "scale estimated from the globe's size: {:.0} px across = {DEFAULT_GLOBE_DIAMETER_MM} mm, {s:.2} px/mm (give px_per_mm for a measured scale)",
                        globe_diameter_px
                    ));
                        (s, true)
                    }
                };
                // Iris and ciliary body: wall tissue deeper than 1.1 walls from the outside, in front of
                // the lens's equator.
                let deep_limit = 1.1 * thick;
                // Tissue next to the lens is the lens's rim (the opening shaved its equator), not uvea,
                // but only where the lens is one component with the wall: a lens clear of the iris
                // keeps its rim in its own component.
                let lens_joins_wall = lens
                    .as_slice()
                    .iter()
                    .zip(lab.as_slice())
                    .any(|(&l, &id)| l && id == wall_id);
                let d_lens_out = distance_to(&lens);
                let near_lens = d_lens_out.map(|&d| lens_joins_wall && d <= ro + 1.0);
                let (mut umin, mut umax) = (f64::INFINITY, f64::NEG_INFINITY);
                for r in 0..lens.rows() {
                    for c in 0..lens.cols() {
                        if lens[(r, c)] {
                            let u = (c as f64 - lc.0) * dir[0] + (r as f64 - lc.1) * dir[1];
                            umin = umin.min(u);
                            umax = umax.max(u);
                        }
                    }
                }
                let lens_depth = umax - umin;
                let lens_equator = 0.5 * (umin + umax);
                let along =
                    |r: usize, c: usize| (c as f64 - lc.0) * dir[0] + (r as f64 - lc.1) * dir[1];
                let across = |r: usize, c: usize| {
                    (-(c as f64 - lc.0) * dir[1] + (r as f64 - lc.1) * dir[0]).abs()
                };
                // The lens's semi-diameter: the iris lies in front of the lens and inside it
                // radially (the pupil to the lens's rim), the ciliary body beyond its rim.
                let mut lens_radius = 0.0f64;
                for r in 0..lens.rows() {
                    for c in 0..lens.cols() {
                        if lens[(r, c)] {
                            lens_radius = lens_radius.max(across(r, c));
                        }
                    }
                }
                let deep = Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                    wall[(r, c)]
                        && !(near_lens[(r, c)]
                            && across(r, c) > 0.8 * lens_radius
                            && along(r, c) > umin + 0.3 * lens_depth)
                        && d_out[(r, c)] > deep_limit
                        && along(r, c) < lens_equator + 0.25 * lens_depth
                });
                // Uvea hangs from the wall: specks of the vitreous, or bits of the lens's rim, that
                // touch no pixel of the wall's band are neither iris nor ciliary body.
                let deep = {
                    let (dl, dsizes) = label(&deep, true);
                    let mut attached = vec![false; dsizes.len()];
                    for r in 1..deep.rows() - 1 {
                        for c in 1..deep.cols() - 1 {
                            let l = dl[(r, c)] as usize;
                            if l == 0 || attached[l] {
                                continue;
                            }
                            attached[l] = [(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)]
                                .iter()
                                .any(|&q| wall[q] && d_out[q] <= deep_limit);
                        }
                    }
                    dl.map(|&l| l != 0 && attached[l as usize])
                };
                // The iris is the thin part of that tissue in front of the lens, the ciliary body the
                // thick part and what lies beside the lens. The iris's half-thickness is read where
                // only iris can be (in front of the lens, well inside its rim); an opening of the
                // wall's tissue a little wider removes the iris and keeps the sclera with the ciliary
                // body on it, whose root the iris joins.
                let in_front = |r: usize, c: usize| along(r, c) < umin + 0.35 * lens_depth;
                let inscribed = distance_to(&wall.map(|m| !m));
                let mut half: Vec<f32> = (0..deep.rows())
                    .flat_map(|r| (0..deep.cols()).map(move |c| (r, c)))
                    .filter(|&(r, c)| {
                        deep[(r, c)] && in_front(r, c) && across(r, c) < 0.8 * lens_radius
                    })
                    .map(|(r, c)| inscribed[(r, c)])
                    .collect();
                let thin = if half.len() >= 8 {
                    half.sort_by(f32::total_cmp);
                    let h = half[half.len() * 9 / 10];
                    let ro_uvea = 1.4 * h + 0.5;
                    let core = inscribed.map(|&d| d > ro_uvea);
                    let thick_part = distance_to(&core).map(|&d| d <= ro_uvea + 1.0);
                    Grid2::from_fn(deep.rows(), deep.cols(), |r, c| {
                        deep[(r, c)] && !thick_part[(r, c)]
                    })
                } else {
                    Grid2::from_fn(deep.rows(), deep.cols(), |r, c| {
                        deep[(r, c)] && across(r, c) < 0.95 * lens_radius
                    })
                };
                // The iris hangs free in the aqueous: from any of its pixels the way out of the
                // globe crosses the anterior chamber. Tissue with none between it and the outside
                // is the wall, a cornea thicker than the sclera whose back lies deeper than
                // `deep_limit`.
                let d_in = distance_to(&inside.map(|m| !m));
                // The cavity without the specks of a pale wall's noise.
                let core = largest(&d_in.map(|&d| d > 1.5)).0;
                let iris = unless_empty(
                    Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                        thin[(r, c)] && in_front(r, c) && behind_a_gap(&core, &d_out, r, c)
                    }),
                    Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                        thin[(r, c)] && in_front(r, c)
                    }),
                );
                // The ciliary body is pigmented: the back of a cornea thicker than the sclera lies
                // as deep, as far from the axis, but is as pale as the cornea's front.
                let gray = {
                    let [r, g, b] = planes.each_ref().map(|p| frame.reduce(p));
                    Grid2::from_fn(r.rows(), r.cols(), |y, x| {
                        0.299 * r[(y, x)] + 0.587 * g[(y, x)] + 0.114 * b[(y, x)]
                    })
                };
                let gray_noise = {
                    let t = (gray.rows().min(gray.cols()) / 40).max(1);
                    robust_stats(border_values(&gray, t)).1.max(0.5)
                };
                let beside = Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                    deep[(r, c)]
                        && !iris[(r, c)]
                        && !near_lens[(r, c)]
                        && across(r, c) > 0.8 * lens_radius
                });
                let ciliary = unless_empty(
                    Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                        beside[(r, c)] && pigmented(&gray, &d_out, r, c, 0.5 * thick, gray_noise)
                    }),
                    beside.clone(),
                );
                // Initial regions.
                // The outer wall shrinks onto its outer surface from just outside it (growing from inside
                // the wall stops at the first layer boundary, the choroid's); tissue farther than 1.5
                // wall thicknesses from the cavity and the uvea in it (muscle, fat, the nerve) is cut
                // off. From the cavity alone, the sclera over a thick ciliary body would be too.
                let d_uvea = distance_to(&Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                    inside[(r, c)] || iris[(r, c)] || ciliary[(r, c)]
                }));
                let globe_only = Grid2::from_fn(wall.rows(), wall.cols(), |r, c| {
                    wall_filled[(r, c)] && d_uvea[(r, c)] <= 1.5 * thick
                });
                let outer = distance_to(&globe_only).map(|&d| d <= 2.0);
                // Noise specks in the cavity would be holes of its eroded region: fill them.
                let inner = fill_holes(&core);
                let d_lens = distance_to(&lens.map(|m| !m));
                let lens_init = fill_holes(&largest(&d_lens.map(|&d| d > 1.5)).0);
                let min_area = 4.0;
                let mut structures = Vec::new();
                let image_channels = ChannelStats::new(&planes, &g0, &frame);
                let mut push =
                    |name: Structure, mask: &Grid2<bool>, region: &Grid2<bool>, evolve, fixed| {
                        let polygons = polygons(mask, &frame, min_area);
                        if polygons.is_empty() {
                            return false;
                        }
                        let (channel, contrast) = match fixed {
                            Some(ch) => (ch, image_channels.contrast(ch, region)),
                            None => image_channels.best(region),
                        };
                        structures.push(ProposedStructure {
                            name: name.into(),
                            polygons,
                            evolve,
                            channel,
                            contrast,
                        });
                        true
                    };
                push(
                    Structure::GlobeOuter,
                    &outer,
                    &globe_only,
                    Evolve::Shrink,
                    Some(Channel::BackgroundDistance),
                );
                push(
                    Structure::GlobeInner,
                    &inner,
                    &inside,
                    Evolve::Grow,
                    Some(Channel::BackgroundDistance),
                );
                push(Structure::Lens, &lens_init, &lens, Evolve::Grow, None);
                if !push(Structure::Iris, &iris, &iris, Evolve::Grow, None) {
                    notes.push("no iris found in front of the lens".into());
                }
                if !push(
                    Structure::CiliaryBody,
                    &ciliary,
                    // Its channel from all the tissue beside the lens: the pigmented part alone
                    // can favour a channel on which the rest of the body has no edge.
                    &beside,
                    Evolve::Grow,
                    None,
                ) {
                    notes.push("no ciliary body found beside the lens".into());
                }
                let axis_point = frame.to_full(lc.0, lc.1);
                notes.insert(
                0,
                format!(
                    "globe {:.0} px across, wall {:.1} px thick, lens centre ({:.0}, {:.0}), axis {:.1}° (posterior)",
                    globe_diameter_px,
                    thick as f64 * f as f64,
                    axis_point[0],
                    axis_point[1],
                    dir[1].atan2(dir[0]).to_degrees()
                ),
            );
                Ok(AutoInit {
                    width: image.width,
                    height: image.height,
                    axis_point,
                    axis_direction: dir,
                    px_per_mm: ppm,
                    scale_estimated: estimated,
                    globe_diameter_px,
                    wall_thickness_px: thick as f64 * f as f64,
                    tissue_threshold: threshold as f64,
                    structures,
                    notes,
                })
            })();
            match attempt {
                Ok(a) => return Ok(a),
                Err(e) => {
                    if !matches!(last, InitError::NoLens) {
                        last = e;
                    }
                }
            }
        }
        Err(last)
    };
    match globe(&tissue1, &bgd) {
        // A pale wall (a thin section of ivory sclera on a blue-grey slide) differs from the
        // slide in hue, where uneven light hides it from the distance to one slide colour:
        // measured from the slide's own level per channel (plane and vignette), it stands out.
        Err(e @ (InitError::NoGlobe | InitError::NoLens)) => {
            let (levels, levelled_small) = slide_levels();
            // Retries, each noted when it succeeds: the globe's box from the faint tissue too
            // (the lens alone outweighed a pale wall), then the per-channel levels.
            let retries: [(bool, bool, &str); 3] = [
                (false, true, "the globe was located at the slide's noise level (its wall is pale)"),
                (true, false, "the tissue was told from the slide by its colour against the slide's level per channel"),
                (true, true, "the tissue was told from the slide by its colour against the slide's level per channel, and the globe located at the slide's noise level"),
            ];
            // The full-resolution distances from the levels, computed once if a retry needs them.
            let mut levelled_full: Option<Grid2<f32>> = None;
            for (by_levels, faint, note) in retries {
                // With `levelled`, pass 1 found nothing by the one slide colour, and the first
                // try already measured from the levels.
                if levelled && !(by_levels && faint) {
                    continue;
                }
                let again = if by_levels {
                    locate_with(&levelled_small, faint).and_then(|t1| {
                        let full =
                            levelled_full.get_or_insert_with(|| from_levels(&planes, &levels));
                        globe(&t1, full)
                    })
                } else {
                    locate_with(&fr1.reduce(&bgd), faint).and_then(|t1| globe(&t1, &bgd))
                };
                if let Ok(mut a) = again {
                    a.notes.push(note.into());
                    return Ok(a);
                }
            }
            // What the usual measure found is the better explanation of a failure.
            Err(e)
        }
        r => r,
    }
}

/// `strict`, unless it keeps almost nothing of `loose` (under a tenth, or 8 pixels): then
/// `loose`. A test that needs the wall in front (a cornea too pale to be tissue leaves the
/// iris in front of the slide) or a pigment the section lacks gives up rather than losing
/// the structure.
fn unless_empty(strict: Grid2<bool>, loose: Grid2<bool>) -> Grid2<bool> {
    let count = |m: &Grid2<bool>| m.as_slice().iter().filter(|&&v| v).count();
    let (n, all) = (count(&strict), count(&loose));
    if n >= 8 && 10 * n >= all {
        strict
    } else {
        loose
    }
}

/// The way from `(r, c)` out of the globe: down the distance `d_out` to the outside
/// (steepest descent, a pixel a step), the pixels passed until `stop` holds for one (returned)
/// or the outside is reached (`None`).
fn way_out(
    d_out: &Grid2<f32>,
    r: usize,
    c: usize,
    mut stop: impl FnMut(usize, usize) -> bool,
) -> Option<(usize, usize)> {
    let (rows, cols) = d_out.shape();
    let (mut y, mut x) = (r as f64, c as f64);
    for _ in 0..d_out[(r, c)] as usize * 2 + 4 {
        let (ry, cx) = (y.round(), x.round());
        if ry < 0.0 || cx < 0.0 || ry as usize >= rows || cx as usize >= cols {
            return None;
        }
        let (r, c) = (ry as usize, cx as usize);
        if d_out[(r, c)] <= 0.0 {
            return None;
        }
        if stop(r, c) {
            return Some((r, c));
        }
        let v = |r: usize, c: usize| f64::from(d_out[(r.min(rows - 1), c.min(cols - 1))]);
        let gx = v(r, c + 1) - v(r, c.saturating_sub(1));
        let gy = v(r + 1, c) - v(r.saturating_sub(1), c);
        let n = gx.hypot(gy);
        if n < 1e-9 {
            return None;
        }
        x -= gx / n;
        y -= gy / n;
    }
    None
}

/// Whether the way out of the globe from `(r, c)` ([`way_out`]) crosses the `cavity`: true for
/// tissue that fluid separates from the wall.
fn behind_a_gap(cavity: &Grid2<bool>, d_out: &Grid2<f32>, r: usize, c: usize) -> bool {
    way_out(d_out, r, c, |r, c| cavity[(r, c)]).is_some()
}

/// Whether `(r, c)` is clearly darker in `gray` than the wall's outer layer where its way out
/// ([`way_out`]) crosses depth `depth`: the uvea is pigmented, the wall over it (the sclera)
/// and a thick cornea's back are not. Means over 3 × 3 pixels; clearly: by 8 % and by
/// `noise` three times over.
fn pigmented(
    gray: &Grid2<f32>,
    d_out: &Grid2<f32>,
    r: usize,
    c: usize,
    depth: f32,
    noise: f32,
) -> bool {
    let mean3 = |r: usize, c: usize| {
        let (rows, cols) = gray.shape();
        let mut s = 0.0;
        let mut n = 0.0;
        for y in r.saturating_sub(1)..(r + 2).min(rows) {
            for x in c.saturating_sub(1)..(c + 2).min(cols) {
                s += gray[(y, x)];
                n += 1.0;
            }
        }
        s / n
    };
    match way_out(d_out, r, c, |y, x| d_out[(y, x)] <= depth) {
        Some((y, x)) => {
            let wall = mean3(y, x);
            mean3(r, c) < wall - (0.08 * wall).max(3.0 * noise)
        }
        None => false,
    }
}

/// Candidate channels, reduced to the working frame, with their background noise.
struct ChannelStats {
    grids: Vec<(Channel, Grid2<f32>, f64)>,
}

impl ChannelStats {
    /// The channels a structure's edge is looked for in.
    const CANDIDATES: [Channel; 6] = [
        Channel::BackgroundDistance,
        Channel::Gray,
        Channel::Saturation,
        Channel::R,
        Channel::G,
        Channel::LabB,
    ];

    /// The candidates on the working frame: the colour planes reduced, as a small image whose
    /// channels are computed there (a channel of block-averaged colour, close to the block
    /// average of the channel where the colour varies little within a block).
    fn new(planes: &[Grid2<f32>; 3], bgd: &Grid2<f32>, frame: &Frame) -> Self {
        let small = planes.each_ref().map(|p| frame.reduce(p));
        let (rows, cols) = small[0].shape();
        let rgb: Vec<u8> = (0..rows * cols)
            .flat_map(|i| {
                let (r, c) = (i / cols, i % cols);
                small
                    .each_ref()
                    .map(|g| g[(r, c)].round().clamp(0.0, 255.0) as u8)
            })
            .collect();
        let reduced = Image {
            width: cols as u32,
            height: rows as u32,
            pixels: eyeforge_imageio::Pixels::Rgb8(rgb),
        };
        let grids = Self::CANDIDATES
            .iter()
            .map(|&ch| {
                // The distance from the whole slide's background, not the crop's.
                let g = if ch == Channel::BackgroundDistance {
                    bgd.clone()
                } else {
                    reduced.channel(ch)
                };
                let t = (g.rows().min(g.cols()) / 40).max(1);
                let (_, s) = robust_stats(border_values(&g, t));
                (ch, g, f64::from(s.max(0.5)))
            })
            .collect();
        Self { grids }
    }

    /// Contrast of `region` against the ring just outside it in channel `ch`: the difference
    /// of the means over the noise of the background and the spread inside the region.
    fn contrast(&self, ch: Channel, region: &Grid2<bool>) -> f64 {
        let Some((_, g, noise)) = self.grids.iter().find(|x| x.0 == ch) else {
            return 0.0;
        };
        let d = distance_to(region);
        let ring = d.map(|&v| v > 0.0 && v <= 3.0);
        let (mi, si, ni) = mean_sd(g, region);
        let (mo, so, no) = mean_sd(g, &ring);
        if ni == 0 || no == 0 {
            return 0.0;
        }
        (mi - mo).abs() / (noise + 0.5 * (si + so))
    }

    fn best(&self, region: &Grid2<bool>) -> (Channel, f64) {
        self.grids
            .iter()
            .map(|(ch, _, _)| (*ch, self.contrast(*ch, region)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((Channel::Gray, 0.0))
    }
}

impl AutoInit {
    /// A segmentation spec of `image_name` with these initial regions and channels, and the
    /// library's parameters otherwise (scaled by the scale found).
    pub fn spec(&self, image_name: &str) -> SegmentSpec {
        let names: Vec<Structure> = self
            .structures
            .iter()
            .filter_map(|s| s.name.known())
            .collect();
        let structures = self
            .structures
            .iter()
            .map(|s| StructureSpec {
                name: s.name.clone(),
                init: OneOrMany::Many(
                    s.polygons
                        .iter()
                        .map(|p| InitShape::Polygon(p.clone()))
                        .collect(),
                ),
                evolve: Some(s.evolve),
                contains: s.name.known().map_or_else(Vec::new, |n| {
                    crate::spec::cavity_contains(
                        n,
                        &[Structure::CiliaryBody, Structure::Iris],
                        &names,
                    )
                }),
                params: {
                    let mut p = structure_params(&s.name, s.channel);
                    if s.name == Structure::GlobeOuter {
                        p.drlse.alpha = Some(PROPOSED_OUTER_WALL_ALPHA);
                    }
                    scale_levels(&mut p, Some(self.px_per_mm));
                    p
                },
                snap: false,
            })
            .collect();
        SegmentSpec {
            image: image_name.into(),
            px_per_mm: Some(self.px_per_mm),
            max_pixels: None,
            ignore_orientation: false,
            defaults: Params::default(),
            structures,
        }
    }

    /// A start a person drew for `name` (a stroke, a circle, a box, in an image of `rows` ×
    /// `cols`), snapped to the proposal: the drawn shapes and every proposed polygon of `name`
    /// that they touch. `None` when no proposal touches them (the proposal lies elsewhere: on
    /// the cornea, in the vitreous), so the drawing alone is the start. The way ITK-SNAP's
    /// bubbles pick the thresholded region they sit in: the stroke says which tissue, the
    /// proposal how far it reaches, to the iris's pigmented tip that a front started on a
    /// stroke in its stroma stops short of.
    pub fn snap(
        &self,
        name: Structure,
        drawn: &[InitShape],
        rows: usize,
        cols: usize,
    ) -> Option<Vec<InitShape>> {
        // One pixel of slack (the eight neighbours): a stroke drawn along an edge touches the
        // tissue it follows.
        let near = distance_to(&crate::segment::drawn_mask(drawn, rows, cols)).map(|&d| d <= 1.5);
        let touched: Vec<InitShape> = self
            .structures
            .iter()
            .filter(|s| s.name == name)
            .flat_map(|s| &s.polygons)
            .filter(|p| {
                let poly: Vec<Point2> = p.iter().map(|q| Point2::new(q[0], q[1])).collect();
                let fill = eyeforge_core::raster::fill_polygons(rows, cols, &[poly]);
                fill.as_slice()
                    .iter()
                    .zip(near.as_slice())
                    .any(|(a, b)| *a && *b)
            })
            .map(|p| InitShape::Polygon(p.clone()))
            .collect();
        if touched.is_empty() {
            return None;
        }
        Some(drawn.iter().cloned().chain(touched).collect())
    }

    /// The polygons of `name` as points.
    pub fn points(&self, name: &str) -> Vec<Vec<Point2>> {
        self.structures
            .iter()
            .filter(|s| s.name == name)
            .flat_map(|s| {
                s.polygons
                    .iter()
                    .map(|p| p.iter().map(|q| Point2::new(q[0], q[1])).collect())
            })
            .collect()
    }
}

/// The share of the threshold mask's cavity that a more inclusive tissue mask must keep.
const CAVITY_KEPT: f64 = 0.85;

/// The area of the cavity that the globe search finds in tissue mask `mask`: the largest hole,
/// sealed by the first closing (of the same radii) that makes one of at least a fiftieth of the
/// frame; 0 when none does.
fn cavity_area(mask: &Grid2<bool>) -> usize {
    for radius in [0.0f32, 1.5, 3.0, 5.0] {
        let sealed = close(mask, radius);
        let filled = fill_holes(&sealed);
        let holes = Grid2::from_fn(sealed.rows(), sealed.cols(), |r, c| {
            filled[(r, c)] && !sealed[(r, c)]
        });
        let (_, n) = largest(&holes);
        if n >= sealed.len() / 50 {
            return n;
        }
    }
    0
}

/// Coarse-to-fine levels for a slice at `px_per_mm`: the halvings that bring the coarsest level
/// nearest 20 px/mm (within 14–28 px/mm), the scale the parameters were chosen at. Finer, a
/// pixel is a fraction of the distance, and a front that converges at 20 px/mm in a few
/// hundred iterations creeps along the choroid's dark lining to the iteration cap (the ciliary
/// body at 60 px/mm: 3000 iterations, along the whole wall).
pub(crate) fn pyramid_levels(px_per_mm: f64) -> usize {
    (px_per_mm / 20.0).log2().round().max(0.0) as usize
}

/// Sets `p`'s coarse-to-fine levels for a slice at `px_per_mm` ([`pyramid_levels`]) when it
/// asks for any; an unknown scale leaves `p` as it is.
pub(crate) fn scale_levels(p: &mut Params, px_per_mm: Option<f64>) {
    if let Some(levels) = px_per_mm.map(pyramid_levels).filter(|&l| l > 0) {
        p.engine.coarse_to_fine = Some(levels);
    }
}

/// The parameters of one proposed structure: its channel, and for the thin iris and ciliary
/// body what their shape asks for whatever the image looks like (less smoothing, a contrast
/// scale that carries the ciliary front over the weak edges of its processes and pigment,
/// sub-pixel refinement onto the edge). How they were chosen, and on which seeds: docs/spec.md.
pub(crate) fn structure_params(name: &str, channel: Channel) -> Params {
    let mut p = Params {
        channel: Some(channel),
        ..Params::default()
    };
    match Structure::from_name(name) {
        // The balloon leaves the inner wall's front just past its edge; refinement brings it back.
        Some(Structure::GlobeInner) => p.edge.edge_refine_px = Some(1.0),
        Some(Structure::CiliaryBody) => {
            p.drlse.sigma_mm = Some(CILIARY_SIGMA_MM);
            p.drlse.alpha = Some(CILIARY_ALPHA);
            p.drlse.edge_contrast = Some(CILIARY_EDGE_CONTRAST);
            p.edge.edge_refine_px = Some(1.0);
        }
        Some(Structure::Lens) => {
            p.edge.edge_refine_px = Some(1.0);
            p.edge.edge_refine_median = Some(15);
            p.edge.edge_refine_method = Some(crate::spec::EdgeRefineMethod::Step);
        }
        Some(Structure::Iris) => {
            p.drlse.sigma_mm = Some(CILIARY_SIGMA_MM);
            p.edge.edge_refine_px = Some(1.0);
        }
        Some(Structure::GlobeOuter) | None => {}
    }
    p
}

/// The outer wall's balloon weight from its proposal, which lies on the tissue's outline: the
/// front only crosses the proposal's margin, and the library's 1.5 carries it through a faint
/// outer edge (a pale cornea on a pale slide) to the aqueous behind. A start drawn far from the
/// outline needs the library's weight ([`crate::phantom::InitMode::Rough`] keeps it).
const PROPOSED_OUTER_WALL_ALPHA: f64 = 0.75;
/// Smoothing of the iris's and ciliary body's edge maps: a 0.5 mm iris keeps its edges.
const CILIARY_SIGMA_MM: f64 = 0.025;
/// The ciliary body's balloon weight: lighter than the library's, so that its front stops at
/// the processes' weak edges instead of running into the vitreous.
const CILIARY_ALPHA: f64 = 3.5;
/// The parameters of a structure started from a shape a person drew (a box, a circle, a
/// stroke) rather than from the proposal, which already covers most of it:
/// [`structure_params`], and for the iris a balloon strong enough that a front started on a
/// short stroke runs the iris's length past the edges of its pigment layers.
pub(crate) fn drawn_start_params(name: &str, channel: Channel) -> Params {
    let mut p = structure_params(name, channel);
    if Structure::from_name(name) == Some(Structure::Iris) {
        p.drlse.alpha = Some(DRAWN_IRIS_ALPHA);
    }
    p
}

/// The iris's balloon weight from a drawn stroke ([`drawn_start_params`]), between the
/// library's 1.5, which stops a stroke's front short of the iris's ends, and the phantom
/// specs' 5, which carries it into the wall at the limbus on phone photographs (docs/spec.md).
/// From the proposal, which lies along the whole iris, the library's weight keeps the front
/// out of the chambers beside it.
const DRAWN_IRIS_ALPHA: f64 = 3.5;
/// Contrast scale k > 1 carries the ciliary front over the weak edges inside it (processes,
/// pigment).
const CILIARY_EDGE_CONTRAST: f64 = 1.4;
/// The opening that cuts a piece of a cracked lens from the iris touching it, in wall
/// thicknesses: wider than the iris's half-thickness, narrower than the piece's.
const LENS_PIECE_OPENING: f32 = 0.35;
/// The least depth of such a piece, in those openings (1.6 × 0.35 walls: about 1.2 mm thick).
const LENS_PIECE_DEPTH: f32 = 1.6;
