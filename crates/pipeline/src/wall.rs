//! The outer wall as a band of slowly varying thickness (the any-slice issue §4): tissue
//! attached to the globe (extraocular muscle, fat, the optic nerve, debris) is cut from the
//! outer wall's level set, and what was cut is reported, never silently.
//!
//! Two steps, both on the level-set function `φ` of `globe_outer` (negative inside) and the
//! distance `d` of each pixel from the cavity (`globe_inner`):
//! 1. **local**: along the outline, the wall's thickness `t(s) = d` is compared with its running
//!    lower quartile over a quarter of the circumference. Where it stands far above it (a muscle lying
//!    on the sclera behind a thin gap, a fat lobe), the stretch is cut to the thickness read just
//!    beyond its two ends, interpolated along it: the wall goes on under the attached tissue as
//!    it was on either side;
//! 2. **global**: whatever still reaches beyond [`WALL_CUT_FACTOR`] × the median thickness is cut
//!    to that band.
//!
//! Each cut is `φ ← max(φ, d − τ)`: the zero set stays where the outline lay within the
//! thickness `τ` and becomes the iso-line `d = τ` where it reached beyond.

use eyeforge_contour::Contour;
use eyeforge_core::{Grid2, Point2};
use serde::{Deserialize, Serialize};

/// How far beyond the wall's median thickness the outer wall may reach from the cavity: the
/// sclera at the posterior pole (about 1 mm) is 1.5–1.7 × the wall's median (the cornea and
/// the equatorial sclera, 0.5–0.65 mm); muscle, fat and the optic nerve reach several times
/// it. How it was chosen: docs/spec.md ("Tissue on the wall").
pub const WALL_CUT_FACTOR: f64 = 1.7;
/// Pixels added to the cut distance (the outlines' own pixel error).
const WALL_CUT_SLACK_PX: f64 = 2.0;

/// A stretch of outline is attached tissue where its thickness exceeds this multiple of the
/// running lower quartile (plus [`ATTACHED_SLACK_PX`]): the sclera thickens from 0.5 mm at the equator
/// to 1 mm at the pole over a quarter of the globe, so within the baseline's window it varies by
/// far less; a muscle or fat lobe on the wall adds its own thickness, more than half the wall's.
const ATTACHED_FACTOR: f64 = 1.35;
/// Pixels added to the attached threshold: the outline's and the cavity's pixel error.
const ATTACHED_SLACK_PX: f64 = 1.5;
/// The running baseline's window, as a fraction of the circumference on either side. The
/// baseline is the window's lower quartile, so attached tissue may cover up to three quarters
/// of it.
const MEDIAN_HALF_WINDOW: f64 = 1.0 / 8.0;
/// The stretch beyond each end of an attached run whose median thickness anchors the cut,
/// as a fraction of the circumference (about 0.6 mm on a 24 mm globe).
const ANCHOR_FRACTION: f64 = 0.008;
/// A flank goes on while the thickness falls by more than [`FLANK_DROP_PX`] over the next
/// `FLANK_STEPS` vertices (1 px apart): a flank falls about a pixel per pixel, the wall's
/// pixel noise by a fraction of one.
const FLANK_STEPS: isize = 3;
/// See [`FLANK_STEPS`].
const FLANK_DROP_PX: f64 = 0.75;
/// At most this fraction of the outline may be cut locally: beyond it the outline is not a
/// wall with tissue on it, and only the global band applies.
const MAX_ATTACHED_FRACTION: f64 = 0.4;
/// Pixels of slack kept beyond the interpolated thickness (the outline's own pixel error).
const LOCAL_CUT_SLACK_PX: f64 = 0.5;

/// Which of the module doc's two steps made a [`WallCut`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallCutKind {
    /// Step 1: a stretch of outline cut back to the wall's thickness either side of it.
    Local,
    /// Step 2: whatever reached beyond the band around the cavity.
    Band,
}

/// What one cut removed from the outer wall (contours.json's `wall_cuts`): kept as data, not
/// only as its warning, so that the figures and the workbench can draw where it was.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WallCut {
    /// Which step cut it.
    pub kind: WallCutKind,
    /// Where the outline leaves the wall and where it returns (image pixels): the paper's
    /// correction points, placed automatically. Empty for the band, which has no two ends.
    pub ends: Vec<Point2>,
    /// The centroid `(x, y)` of the pixels that left the region, image pixels.
    pub centre: Point2,
    /// Pixels that left the region.
    pub area_px: usize,
    /// Their area in mm², when the scale is known.
    pub area_mm2: Option<f64>,
    /// The length of outline that was cut (pixels); 0 for the band.
    pub length_px: f64,
    /// The greatest thickness above the wall's found there (pixels).
    pub excess_px: f64,
}

/// Cuts the outer wall's `phi` (outline `outline`, its zero set) to the band around the cavity
/// `inner` (see the module doc). Returns each cut with its warning, which names where and how
/// much.
pub fn cut_to_wall(
    phi: &mut Grid2<f32>,
    outline: &[Contour],
    inner: &[Contour],
    px_per_mm: Option<f64>,
) -> Vec<(WallCut, String)> {
    let (rows, cols) = phi.shape();
    let cavity = eyeforge_contour::inside_mask(rows, cols, inner);
    if !cavity.as_slice().iter().any(|&v| v) {
        return Vec::new();
    }
    let d = crate::init::distance_to(&cavity);
    let mm2 = |c: WallCut| WallCut {
        area_mm2: px_per_mm.map(|s| c.area_px as f64 / (s * s)),
        ..c
    };
    let mut cuts: Vec<(WallCut, String)> = cut_attached(phi, outline, &d)
        .into_iter()
        .map(|c| {
            let note = describe_local(&c, px_per_mm);
            (mm2(c), note)
        })
        .collect();
    if let Some((cut, median, c)) = cut_band(phi, outline, &d) {
        let note = format!(
            "globe_outer: {} of tissue more than {cut:.1} px from the cavity ({WALL_CUT_FACTOR} × the wall's median thickness of {median:.1} px) was cut off, centred at ({:.0}, {:.0}): tissue attached to the globe (muscle, fat, the optic nerve) or debris",
            area(c.area_px, px_per_mm),
            c.centre.x,
            c.centre.y
        );
        cuts.push((mm2(c), note));
    }
    cuts
}

fn area(px: usize, px_per_mm: Option<f64>) -> String {
    match px_per_mm {
        Some(s) => format!("{px} px² ({:.2} mm²)", px as f64 / (s * s)),
        None => format!("{px} px²"),
    }
}

fn describe_local(c: &WallCut, px_per_mm: Option<f64>) -> String {
    let len = match px_per_mm {
        Some(s) => format!("{:.0} px ({:.1} mm)", c.length_px, c.length_px / s),
        None => format!("{:.0} px", c.length_px),
    };
    let ends: Vec<String> = c
        .ends
        .iter()
        .map(|p| format!("({:.0}, {:.0})", p.x, p.y))
        .collect();
    format!(
        "globe_outer: {} of tissue on the wall was cut off along {len} of outline, centred at ({:.0}, {:.0}), up to {:.1} px thicker than the wall either side; the outline leaves the wall at {}: tissue attached to the globe (muscle, fat, the optic nerve) or debris",
        area(c.area_px, px_per_mm),
        c.centre.x,
        c.centre.y,
        c.excess_px,
        ends.join(" and returns at ")
    )
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Step 1 of the module doc: the attached stretches of the longest outline, each cut to the
/// thickness interpolated between its ends.
fn cut_attached(phi: &mut Grid2<f32>, outline: &[Contour], d: &Grid2<f32>) -> Vec<WallCut> {
    let Some(main) = outline
        .iter()
        .filter(|c| !c.hole)
        .max_by_key(|c| c.points.len())
    else {
        return Vec::new();
    };
    let v = eyeforge_contour::resample_closed(&main.points, 1.0);
    let n = v.len();
    if n < 64 {
        return Vec::new();
    }
    let t: Vec<f64> = v
        .iter()
        .map(|p| eyeforge_contour::edges::bilinear(d, p.x, p.y))
        .collect();
    if t.iter().any(|x| !x.is_finite()) {
        return Vec::new();
    }
    // The running lower quartile, on every fourth vertex and interpolated between (a quarter
    // of a 2 000-vertex outline per window).
    let half = ((n as f64 * MEDIAN_HALF_WINDOW) as usize).max(8);
    const STRIDE: usize = 4;
    let coarse: Vec<f64> = (0..n.div_ceil(STRIDE))
        .map(|k| {
            let i = k * STRIDE;
            let mut w: Vec<f64> = (0..=2 * half).map(|j| t[(i + n + j - half) % n]).collect();
            w.sort_by(f64::total_cmp);
            w[w.len() / 4]
        })
        .collect();
    let m = coarse.len();
    let base: Vec<f64> = (0..n)
        .map(|i| {
            let (k, f) = (i / STRIDE, (i % STRIDE) as f64 / STRIDE as f64);
            (1.0 - f) * coarse[k] + f * coarse[(k + 1) % m]
        })
        .collect();
    let attached: Vec<bool> = (0..n)
        .map(|i| t[i] > ATTACHED_FACTOR * base[i] + ATTACHED_SLACK_PX)
        .collect();
    let count = attached.iter().filter(|&&a| a).count();
    if count == 0 || count as f64 > MAX_ATTACHED_FRACTION * n as f64 {
        return Vec::new();
    }
    // Each run widened down its flanks, where the outline turns from the tissue's surface
    // down to the wall's: as long as the thickness keeps falling. (Not down to the baseline:
    // the sclera by the posterior pole stands above its quarter's lower quartile.)
    let mut mark = attached.clone();
    let step =
        |j: usize, dir: isize, k: isize| (j as isize + dir * k).rem_euclid(n as isize) as usize;
    for i in (0..n).filter(|&i| attached[i]) {
        for dir in [1isize, -1] {
            let mut j = i;
            loop {
                let next = step(j, dir, 1);
                let falling = t[j] - t[step(j, dir, FLANK_STEPS)] > FLANK_DROP_PX;
                if mark[next] || !falling || t[next] <= base[next] + ATTACHED_SLACK_PX {
                    break;
                }
                mark[next] = true;
                j = next;
            }
        }
    }
    let anchor = ((n as f64 * ANCHOR_FRACTION) as usize).max(3);
    let mut cuts = Vec::new();
    for (start, len) in circular_runs(&mark) {
        let at = |k: isize| (start as isize + k).rem_euclid(n as isize) as usize;
        let mut before: Vec<f64> = (1..=anchor as isize).map(|k| t[at(-k)]).collect();
        let mut after: Vec<f64> = (0..anchor as isize)
            .map(|k| t[at(len as isize + k)])
            .collect();
        let (t0, t1) = (median(&mut before), median(&mut after));
        let run: Vec<usize> = (0..len as isize).map(at).collect();
        // Tissue on the wall is a bump above the wall on both sides. A step (the wall over
        // the ciliary body, which the cavity holds, is thinner than behind it) is not.
        let peak = run.iter().map(|&i| t[i]).fold(0.0, f64::max);
        if peak <= ATTACHED_FACTOR * t0.max(t1) + ATTACHED_SLACK_PX {
            continue;
        }
        let tau: Vec<f64> = (0..len)
            .map(|k| {
                let f = (k as f64 + 1.0) / (len as f64 + 1.0);
                (1.0 - f) * t0 + f * t1
            })
            .collect();
        let excess = run
            .iter()
            .zip(&tau)
            .map(|(&i, &tt)| t[i] - tt)
            .fold(0.0, f64::max);
        let pts: Vec<Point2> = run.iter().map(|&i| v[i]).collect();
        let reach = peak + 2.0;
        let (area_px, centre) = cut_near(phi, d, &pts, &tau, reach);
        if area_px > 0 {
            cuts.push(WallCut {
                kind: WallCutKind::Local,
                area_px,
                area_mm2: None,
                centre,
                length_px: len as f64,
                excess_px: excess,
                ends: vec![v[at(-1)], v[at(len as isize)]],
            });
        }
    }
    cuts
}

/// The maximal runs of `true` in the circular sequence `mark`, as (start, length); none when
/// all or nothing is marked.
fn circular_runs(mark: &[bool]) -> Vec<(usize, usize)> {
    let n = mark.len();
    let Some(first_free) = mark.iter().position(|&m| !m) else {
        return Vec::new();
    };
    let mut runs = Vec::new();
    let mut k = 0;
    while k < n {
        let i = (first_free + k) % n;
        if mark[i] {
            let mut len = 0;
            while len < n && mark[(i + len) % n] {
                len += 1;
            }
            runs.push((i, len));
            k += len;
        } else {
            k += 1;
        }
    }
    runs
}

/// Cuts `phi` within `reach` of the run's vertices `pts`: a pixel farther from the cavity than
/// the thickness `tau` of its nearest run vertex (plus slack) leaves the region. Returns the
/// pixels that left and their centroid.
fn cut_near(
    phi: &mut Grid2<f32>,
    d: &Grid2<f32>,
    pts: &[Point2],
    tau: &[f64],
    reach: f64,
) -> (usize, Point2) {
    let (rows, cols) = phi.shape();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in pts {
        (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
    }
    let clampc = |x: f64| (x.max(0.0) as usize).min(cols - 1);
    let clampr = |y: f64| (y.max(0.0) as usize).min(rows - 1);
    let (c0, c1) = (clampc(x0 - reach), clampc(x1 + reach));
    let (r0, r1) = (clampr(y0 - reach), clampr(y1 + reach));
    // Pixels within the thinnest thickness of the run stay, whichever vertex is nearest.
    let keep = tau.iter().copied().fold(f64::INFINITY, f64::min) + LOCAL_CUT_SLACK_PX;
    let (mut area, mut sx, mut sy) = (0usize, 0.0, 0.0);
    for r in r0..=r1 {
        for c in c0..=c1 {
            let dist = f64::from(d[(r, c)]);
            if dist <= keep.max(0.0) {
                continue;
            }
            let q = Point2::new(c as f64, r as f64);
            let (mut best, mut bi) = (f64::MAX, 0);
            for (k, p) in pts.iter().enumerate() {
                let e = (p.x - q.x).powi(2) + (p.y - q.y).powi(2);
                if e < best {
                    (best, bi) = (e, k);
                }
            }
            if best.sqrt() > reach {
                continue;
            }
            let beyond = dist - tau[bi] - LOCAL_CUT_SLACK_PX;
            if beyond <= 0.0 {
                continue;
            }
            if phi[(r, c)] < 0.0 {
                area += 1;
                (sx, sy) = (sx + c as f64, sy + r as f64);
            }
            phi[(r, c)] = phi[(r, c)].max(beyond as f32);
        }
    }
    let centre = if area > 0 {
        Point2::new(sx / area as f64, sy / area as f64)
    } else {
        Point2::new(0.0, 0.0)
    };
    (area, centre)
}

/// Step 2 of the module doc: `φ ← max(φ, d − cut)` with `cut` = [`WALL_CUT_FACTOR`] × the
/// outline's median distance from the cavity, plus slack. Returns the cut distance, the median
/// and what was cut, or `None` when nothing reached beyond.
fn cut_band(
    phi: &mut Grid2<f32>,
    outline: &[Contour],
    d: &Grid2<f32>,
) -> Option<(f64, f64, WallCut)> {
    let (rows, cols) = phi.shape();
    let mut t: Vec<f64> = outline
        .iter()
        .flat_map(|c| c.points.iter())
        .filter_map(|p| {
            let (r, c) = (p.y.round(), p.x.round());
            (r >= 0.0 && c >= 0.0 && (r as usize) < rows && (c as usize) < cols)
                .then(|| f64::from(d[(r as usize, c as usize)]))
        })
        .collect();
    if t.len() < 16 {
        return None;
    }
    t.sort_by(f64::total_cmp);
    let median = t[t.len() / 2];
    let cut = WALL_CUT_FACTOR * median + WALL_CUT_SLACK_PX;
    if t[t.len() - 1] <= cut {
        return None;
    }
    let (mut area, mut sx, mut sy) = (0usize, 0.0, 0.0);
    for r in 0..rows {
        for c in 0..cols {
            let beyond = f64::from(d[(r, c)]) - cut;
            if beyond > 0.0 && phi[(r, c)] < 0.0 {
                area += 1;
                (sx, sy) = (sx + c as f64, sy + r as f64);
            }
            let v = phi[(r, c)].max(beyond as f32);
            phi[(r, c)] = v;
        }
    }
    (area > 0).then(|| {
        let centre = Point2::new(sx / area as f64, sy / area as f64);
        let c = WallCut {
            kind: WallCutKind::Band,
            area_px: area,
            area_mm2: None,
            centre,
            length_px: 0.0,
            excess_px: t[t.len() - 1] - cut,
            ends: Vec::new(),
        };
        (cut, median, c)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 260;
    const C: f32 = 130.0;

    fn circle(r0: f32) -> impl Fn(f32, f32) -> f32 {
        move |x: f32, y: f32| (x - C).hypot(y - C) - r0
    }

    fn contours(f: impl Fn(f32, f32) -> f32) -> (Grid2<f32>, Vec<Contour>) {
        let g = Grid2::from_fn(N, N, |r, k| f(k as f32, r as f32));
        let c = eyeforge_contour::zero_contours(&g);
        (g, c)
    }

    fn radii(phi: &Grid2<f32>) -> Vec<(f64, f64)> {
        eyeforge_contour::zero_contours(phi)
            .iter()
            .filter(|k| !k.hole)
            .flat_map(|k| k.points.iter())
            .map(|p| {
                let (x, y) = (p.x - f64::from(C), p.y - f64::from(C));
                (y.atan2(x), x.hypot(y))
            })
            .collect()
    }

    /// A ring wall (cavity radius 80 px, wall 12 px) with a muscle band lying on it behind a
    /// 2 px gap over 50°: neither far enough out for the global band nor a blob. The local cut
    /// brings the outline back onto the ring there and reports the two points where it left
    /// the wall; the ring alone is left exactly as it was.
    #[test]
    fn a_muscle_on_the_wall_is_cut_back_to_the_wall() {
        let (_, inner) = contours(circle(80.0));
        let ring = circle(92.0);
        let (mut plain, outline) = contours(&ring);
        let before = plain.clone();
        assert!(cut_to_wall(&mut plain, &outline, &inner, Some(20.0)).is_empty());
        assert_eq!(plain, before, "nothing attached, nothing changed");

        // The muscle, from 94 to 104 px, between 0 and 50 degrees, joined to the wall at its
        // two ends only (as the level set merges it across the thin gap).
        let muscle = |x: f32, y: f32| {
            let a = (y - C).atan2(x - C).to_degrees();
            let r = (x - C).hypot(y - C);
            let radial = (r - 99.0).abs() - 5.0 + if (0.0..50.0).contains(&a) { 0.0 } else { 1e3 };
            let bridge = (r - 93.0).abs() - 1.5
                + if (0.0..3.0).contains(&a) || (47.0..50.0).contains(&a) {
                    0.0
                } else {
                    1e3
                };
            radial.min(bridge)
        };
        let (mut phi, outline) = contours(|x, y| ring(x, y).min(muscle(x, y)));
        let notes = cut_to_wall(&mut phi, &outline, &inner, Some(20.0));
        assert_eq!(notes.len(), 1, "{notes:?}");
        let (cut, note) = &notes[0];
        assert!(note.contains("leaves the wall at"), "{note}");
        // The cut as data: its two ends on the wall where the muscle joins it (0° and 50°),
        // its centre out on the muscle half-way, its area in mm² at 20 px/mm.
        assert_eq!(cut.kind, WallCutKind::Local);
        assert_eq!(cut.ends.len(), 2, "{cut:?}");
        let polar = |p: Point2| {
            let (x, y) = (p.x - f64::from(C), p.y - f64::from(C));
            (y.atan2(x).to_degrees(), x.hypot(y))
        };
        let mut angles = Vec::new();
        for &e in &cut.ends {
            let (a, r) = polar(e);
            assert!(
                (91.0..=96.0).contains(&r),
                "end {e:?} at {r:.1} px, not on the wall"
            );
            angles.push(a);
        }
        angles.sort_by(f64::total_cmp);
        assert!((-6.0..=4.0).contains(&angles[0]), "ends at {angles:?}°");
        assert!((46.0..=56.0).contains(&angles[1]), "ends at {angles:?}°");
        let (a, r) = polar(cut.centre);
        assert!(
            (15.0..=35.0).contains(&a) && r > 93.0,
            "centre {a:.0}°, {r:.1} px"
        );
        assert_eq!(cut.area_mm2, Some(cut.area_px as f64 / 400.0));
        assert!(cut.area_px > 300 && cut.length_px > 60.0, "{cut:?}");
        // The same cut without a scale has no area in mm².
        let (mut phi2, outline2) = contours(|x, y| ring(x, y).min(muscle(x, y)));
        let plain = cut_to_wall(&mut phi2, &outline2, &inner, None);
        assert_eq!(plain[0].0.area_mm2, None);
        assert_eq!(plain[0].0.ends, cut.ends);
        // Within 2 px everywhere (the 2.5 px bridges at the ends are tissue too), and within
        // half a pixel on average where the muscle lay.
        let r = radii(&phi);
        for &(a, r) in &r {
            assert!(
                (r - 92.0).abs() < 2.0,
                "outline at {:.0}° is {r:.2} px from the centre, not on the 92 px ring",
                a.to_degrees()
            );
        }
        let under: Vec<f64> = r
            .iter()
            .filter(|(a, _)| (0.0..50.0).contains(&a.to_degrees()))
            .map(|(_, r)| (r - 92.0).abs())
            .collect();
        let mean = under.iter().sum::<f64>() / under.len() as f64;
        assert!(
            mean < 0.5,
            "under the muscle the outline is {mean:.2} px off the ring"
        );
    }

    /// A wall that thickens smoothly from 10 px to 20 px around the globe (the sclera from the
    /// equator to the pole) is not attached tissue: nothing is cut.
    #[test]
    fn a_smoothly_thickening_wall_is_not_cut() {
        let (_, inner) = contours(circle(80.0));
        let wall = |x: f32, y: f32| {
            let a = (y - C).atan2(x - C);
            (x - C).hypot(y - C) - (95.0 + 5.0 * a.cos())
        };
        let (mut phi, outline) = contours(wall);
        let before = phi.clone();
        assert!(cut_to_wall(&mut phi, &outline, &inner, Some(20.0)).is_empty());
        assert_eq!(phi, before);
    }

    /// A round blob of tissue attached outside a ring wall: the cut removes the blob down to
    /// the wall and says so.
    #[test]
    fn attached_tissue_is_cut_to_the_wall_band() {
        let (_, inner) = contours(circle(50.0));
        let ring = circle(60.0);
        let blob = |x: f32, y: f32| (x - 205.0).hypot(y - C) - 22.0;
        let (mut phi, outline) = contours(|x, y| ring(x, y).min(blob(x, y)));
        let notes = cut_to_wall(&mut phi, &outline, &inner, Some(20.0));
        assert!(!notes.is_empty(), "the blob is cut");
        assert!(notes
            .iter()
            .all(|(_, n)| n.contains("cut off") && n.contains("mm²")));
        // Whatever cut it, what was cut lies out on the blob (centred at x = 205), beyond
        // the ring.
        for (c, _) in &notes {
            assert!(c.centre.x > 190.0, "{c:?}");
            assert!(c.area_mm2.is_some_and(|a| a > 0.0), "{c:?}");
        }
        let far = radii(&phi).iter().map(|x| x.1).fold(0.0, f64::max);
        // At most the band: 1.7 × the 10 px wall + 2 px from the cavity; the blob reached 97.
        assert!(far <= 50.0 + 1.7 * 10.5 + 2.5, "outline reaches {far} px");
        assert!(far >= 59.0, "the ring itself stays: {far}");
    }
}
