//! Step 1 of the [module doc](super): **paint** the half profiles on the raster, then repair
//! what segmented contours leave.
//!
//! **Paint** the half profiles (mm) by priority on a raster of the `(r, z)` half-plane with
//! square cells of `raster_mm` (pixel-centre rule of [`eyeforge_core::raster`]): cavity (inside
//! `globe_inner`) < ciliary body < iris < lens < wall (inside `globe_outer`, outside
//! `globe_inner`) < outside (outside `globe_outer`). A later layer wins, so segmentation
//! overlaps resolve as: wall over the lens and iris, lens over iris and ciliary body, iris over
//! ciliary body; but the ciliary body over the wall, because it lies on the sclera's inner face
//! (a cavity contour stops at its surface, which leaves it inside the wall), and the boundary
//! they share is then the ciliary body's profile. Overlap areas are reported as warnings; a
//! lens that lies more than 5 % outside `globe_inner`, a `globe_inner` more than 1 % outside
//! `globe_outer`, or no cavity at all is an [`ModelError::Impossible`] error.
//!
//! **Reconnect** the cavity: on segmented contours the iris often touches the lens (or the
//! ciliary body the iris), which cuts the anterior chamber off from the rest of the cavity; the
//! clean step would then merge the whole chamber into the wall. While a cavity component other
//! than the largest has at least 0.01 mm², the cheapest path from it to the largest one is
//! opened into the cavity, 7 cells wide (warned). The path runs through iris, ciliary-body and
//! lens cells, never through the wall, and is cheapest along a contact (iris or ciliary cells
//! within 2 cells of the lens cost 1, lens cells within 2 cells of either 2, cells deeper
//! inside the iris or ciliary body 4 and the lens 8), so that it separates the iris from the
//! lens where they touch instead of cutting the iris in two. Only chamber pieces (components
//! bordering the iris or the lens) are reconnected; a sliver between the ciliary body and the
//! wall is merged by the clean step instead.
//!
//! **Keep the shell**: the uvea lies under the sclera, so iris or ciliary-body cells within
//! 0.3 mm of the outside (the sclera is 0.4–1.0 mm thick) are a contour that grew into the
//! wall; they become wall again (warned), or the wall would be cut in two and the limbus
//! divide nothing.
//!
//! **Reclaim** what the inner contour went round: the wall is a band of slowly varying
//! thickness, so wall cells deeper (from the outside) than 1.6 times its median thickness plus
//! 2 cells are a strip that `globe_inner` excluded instead of covering (an iris strip the iris
//! contour missed, a retina fold). Each such protrusion becomes iris if it touches the iris or
//! lies in front of the lens's equator, ciliary body if it touches only that, and cavity
//! otherwise (warned, with its area).
//!
//! **Close** the ciliary body's gaps: it lies on the sclera and faces the cavity, so wall cells
//! within 0.4 mm (summed distances) of both the cavity and a ciliary component that touches no
//! cavity become ciliary body, and so do cavity cells within 0.4 mm of both the wall and a
//! ciliary component that touches no wall (warned).
//!
//! **Attach** the iris: an iris blob that touches neither the ciliary body nor the wall (its
//! segmented root stops short of them) would be a hole in the aqueous; the shortest path through
//! the cavity from it to the ciliary body, at most 2.5 mm (the root's place), else to the
//! ciliary body or the wall, at most 0.5 mm, is painted as iris, as thick as the blob and at
//! least 7 cells (warned). A wider gap is left, and assembly fails with a message naming the
//! iris.

use std::collections::HashMap;

use eyeforge_core::raster::fill_spans;
use eyeforge_core::{Point2, Tissue};

use super::raster::{Components, Label, Raster};
use super::Section;
use crate::ModelError;

/// The raster's reach beyond the outer profile on every side but the axis, cells: the
/// outside then surrounds the globe, so every boundary of `globe_outer` is traced.
const MARGIN_CELLS: f64 = 4.0;

/// More cells than this is a `raster_mm` too fine for memory: every pass holds a byte or a
/// distance per cell.
const MAX_CELLS: usize = 200_000_000;

/// The least share of the lens's area inside `globe_inner`: a segmentation overlap leaves a
/// sliver outside, a lens further out is a wrong contour or axis.
const LENS_INSIDE: f64 = 0.95;

/// The largest share of `globe_inner`'s cells outside `globe_outer`: more is no overlap but
/// an inner contour that is not inside the outer one.
const INNER_OUTSIDE: f64 = 0.01;

/// The smallest cavity piece that is reconnected, mm²: smaller ones are specks that the clean
/// step merges into their neighbours.
const MIN_FRAGMENT_MM2: f64 = 0.01;

/// The same floor in cells, so that a fine raster does not carve channels to a few cells.
const MIN_FRAGMENT_CELLS: usize = 20;

/// How far a detached iris is bridged to the wall (or the ciliary body, beyond its root's
/// reach), mm: only a contour that stops just short of it.
const IRIS_WALL_REACH_MM: f64 = 0.5;

/// Channels opened per [`Raster::reconnect_cavity`]: a chamber is cut off in a few places
/// at most (pupil, angle, ciliary processes).
const MAX_CHANNELS: usize = 8;

/// Half the width of a channel opened by [`Raster::reconnect_cavity`], cells: wider than the
/// two 3-cell projections of its boundary chains together, so they cannot cross.
const CHANNEL_HALF_WIDTH: isize = 3;

/// How far a detached iris is bridged to the ciliary body, mm: the iris is 3.5–4 mm from
/// pupil to root, and a segmentation that finds only its pupillary part leaves up to half.
const IRIS_ROOT_REACH_MM: f64 = 2.5;

/// The widest gap on either face of the ciliary body that is closed, mm: it lies on the
/// sclera and faces the cavity, and a gap this thin is a contour stopping short of it.
const CILIARY_GAP_MM: f64 = 0.4;

/// The thinnest wall kept over the uvea, mm ([`Raster::keep_the_shell`]): the sclera is
/// 0.4–1.0 mm thick (shared/reference/eye-anatomy.md), the ciliary body and the iris root lie
/// under it.
const SHELL_MM: f64 = 0.3;

/// Wall deeper than this many times its median thickness is not wall but a strip that the
/// inner contour went round ([`Raster::reclaim_protrusions`]): the band's thickness varies
/// by less than a half around the globe (sclera 0.4–1.0 mm, with the choroid and retina).
const PROTRUSION_DEPTH: f32 = 1.6;

/// Cells added to that depth, so that a raster's staircase never counts as a protrusion.
const PROTRUSION_MARGIN_CELLS: f32 = 2.0;

/// Cells within this Chebyshev distance of the lens (or of the iris and ciliary body) count as
/// their contact for the channel's path.
const CONTACT_CELLS: usize = 2;

/// The mask bit of a cell inside `globe_outer`.
const MO: u8 = 1;
/// The mask bit of a cell inside `globe_inner`.
const MI: u8 = 2;
/// The mask bit of a cell inside the lens.
const ML: u8 = 4;
/// The mask bit of a cell inside the iris.
const MIR: u8 = 8;
/// The mask bit of a cell inside the ciliary body.
const MC: u8 = 16;

/// The cells of wall that [`Raster::reclaim_protrusions`] gave to each label.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Reclaimed {
    /// Given to the iris.
    pub iris: usize,
    /// Given to the ciliary body.
    pub ciliary: usize,
    /// Given to the cavity.
    pub cavity: usize,
}

/// The largest `r` that the raster covers, mm: the outer profile's, plus the margin.
pub(super) fn r_max(outer: &[Point2], h: f64) -> f64 {
    outer.iter().map(|p| p.x).fold(0.0, f64::max) + MARGIN_CELLS * h
}

/// Paints the section on a raster of cell `h` mm (see the module doc): checks that the lens
/// lies inside `globe_inner` and `globe_inner` inside `globe_outer`, and warns of the
/// overlaps resolved.
pub(super) fn paint(
    sec: &Section,
    h: f64,
    warnings: &mut Vec<String>,
) -> Result<Raster, ModelError> {
    let rmax = r_max(&sec.outer, h);
    let zmin = sec.outer.iter().map(|p| p.y).fold(f64::INFINITY, f64::min) - MARGIN_CELLS * h;
    let zmax = sec
        .outer
        .iter()
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max)
        + MARGIN_CELLS * h;
    let nr = (rmax / h).ceil() as usize;
    let nz = ((zmax - zmin) / h).ceil() as usize;
    if nr * nz > MAX_CELLS {
        return Err(ModelError::BadSpec {
            field: "[model] raster_mm".into(),
            message: format!("{h} mm gives {nr} × {nz} cells; use a coarser raster"),
        });
    }
    let mut r = Raster {
        nr,
        nz,
        h,
        z0: zmin,
        lab: vec![Label::Out; nr * nz],
    };
    let area = |c: usize| c as f64 * h * h;
    let mut mask = vec![0u8; nr * nz];
    r.fill(&sec.outer, MO, &mut mask);
    r.fill(&sec.inner, MI, &mut mask);
    for (poly, bit) in [(&sec.lens, ML), (&sec.iris, MIR), (&sec.ciliary, MC)] {
        if let Some(p) = poly {
            r.fill(p, bit, &mut mask);
        }
    }
    let Counts {
        lens_n,
        lens_out,
        over_li,
        over_lc,
        over_ic,
        inner_n,
        inner_out,
        uvea_out,
        cil_in_wall,
    } = label_cells(&mut r, &mask);
    if let Some(lp) = &sec.lens {
        let lens_area = eyeforge_core::signed_area(lp).abs();
        let inside = area(lens_n - lens_out);
        if inside < LENS_INSIDE * lens_area {
            return Err(ModelError::Impossible(format!(
                "{:.2} mm² of the lens ({:.0} %) lies outside globe_inner; check the lens contour and the axis",
                lens_area - inside,
                100.0 * (1.0 - inside / lens_area.max(1e-300))
            )));
        }
    }
    if inner_n > 0 && inner_out as f64 > INNER_OUTSIDE * inner_n as f64 {
        return Err(ModelError::Impossible(format!(
            "{:.2} mm² of globe_inner lies outside globe_outer; the inner contour must lie inside the outer one",
            area(inner_out)
        )));
    }
    for (n, what) in [
        (over_li, "lens over iris"),
        (over_lc, "lens over ciliary_body"),
        (over_ic, "iris over ciliary_body"),
        (
            lens_out + uvea_out,
            "wall over lens/iris outside globe_inner",
        ),
        (cil_in_wall, "ciliary_body over the wall"),
    ] {
        if n > 0 {
            warnings.push(format!("overlap resolved ({what}): {:.4} mm²", area(n)));
        }
    }
    Ok(r)
}

/// Cell counts of the paint, for its checks and warnings.
#[derive(Default)]
struct Counts {
    /// Cells inside the lens.
    lens_n: usize,
    /// Of those, outside `globe_inner`.
    lens_out: usize,
    /// Lens cells over iris.
    over_li: usize,
    /// Lens cells over ciliary body.
    over_lc: usize,
    /// Iris cells over ciliary body.
    over_ic: usize,
    /// Cells inside `globe_inner`.
    inner_n: usize,
    /// Of those, outside `globe_outer`.
    inner_out: usize,
    /// Iris cells outside `globe_inner`.
    uvea_out: usize,
    /// Ciliary cells in the wall.
    cil_in_wall: usize,
}

/// Labels every cell of `r` from its contour bits in `mask`, by priority (see the module doc).
fn label_cells(r: &mut Raster, mask: &[u8]) -> Counts {
    let mut n = Counts::default();
    for (k, &m) in mask.iter().enumerate() {
        let (mo, mi) = (m & MO != 0, m & MI != 0);
        let (ml, mir, mc) = (m & ML != 0, m & MIR != 0, m & MC != 0);
        let mut l = Label::Out;
        if mi {
            l = Label::Cavity;
            n.inner_n += 1;
        }
        if mc {
            l = Label::Ciliary;
        }
        if mir {
            n.over_ic += usize::from(l == Label::Ciliary);
            n.uvea_out += usize::from(!mi);
            l = Label::Iris;
        }
        if ml {
            n.lens_n += 1;
            n.over_li += usize::from(l == Label::Iris);
            n.over_lc += usize::from(l == Label::Ciliary);
            n.lens_out += usize::from(!mi);
            l = Label::Lens;
        }
        if mo && !mi {
            // The ciliary body lies on the inner face of the sclera (it continues the choroid
            // forward of the ora serrata), so a cavity contour that stops at its surface puts
            // it inside the wall: there the ciliary body wins over the wall.
            if mc {
                n.cil_in_wall += 1;
                l = Label::Ciliary;
            } else {
                l = Label::Wall;
            }
        }
        if !mo {
            n.inner_out += usize::from(mi);
            l = Label::Out;
        }
        r.lab[k] = l;
    }
    n
}

/// Repairs the painted raster (see the module doc): reclaims the wall's protrusions, closes
/// the ciliary body's gaps, reconnects the cavity and attaches the iris, each warned.
pub(super) fn repair(r: &mut Raster, sec: &Section, warnings: &mut Vec<String>) {
    let h = r.h;
    let area = |c: usize| c as f64 * h * h;
    let lens_equator_z = sec
        .lens
        .as_ref()
        .and_then(|l| l.iter().max_by(|a, b| a.x.total_cmp(&b.x)))
        .map(|e| e.y);
    let shell = r.keep_the_shell((SHELL_MM / h) as f32);
    if shell > 0 {
        warnings.push(format!(
            "{:.4} mm² of iris or ciliary body lay within {SHELL_MM} mm of the outer surface (its contour grew into the sclera) and was given back to the wall",
            area(shell)
        ));
    }
    let Reclaimed {
        iris: to_iris,
        ciliary: to_cil,
        cavity: to_cav,
    } = r.reclaim_protrusions(lens_equator_z);
    for (n, what) in [
        (to_iris, Tissue::Iris.name()),
        (to_cil, Tissue::CiliaryBody.name()),
        (to_cav, "the cavity (a fold or debris)"),
    ] {
        if n > 0 {
            warnings.push(format!(
                "{:.4} mm² of wall deeper than the wall band (globe_inner went round a strip instead of over it) given to {what}",
                area(n)
            ));
        }
    }
    let closed = r.close_ciliary_gaps((CILIARY_GAP_MM / h) as f32);
    if closed > 0 {
        warnings.push(format!(
            "the ciliary body stood off the wall or the cavity; {:.4} mm² of the gap was given to it",
            area(closed)
        ));
    }
    let min_fragment = ((MIN_FRAGMENT_MM2 / (h * h)).ceil() as usize).max(MIN_FRAGMENT_CELLS);
    let mut carved = r.reconnect_cavity(min_fragment);
    let attached = r.attach_iris(
        (IRIS_ROOT_REACH_MM / h).ceil() as usize,
        (IRIS_WALL_REACH_MM / h).ceil() as usize,
    );
    if attached > 0 {
        warnings.push(format!(
            "the iris touched neither the ciliary body nor the wall; a bridge of {:.4} mm² of iris joins it to the nearest of them",
            area(attached)
        ));
        // A bridge across the chamber angle cuts the anterior chamber off when the pupil
        // margin rests on the lens: reconnect again, or the chamber would be merged into the
        // wall as a detached fragment.
        carved += r.reconnect_cavity(min_fragment);
    }
    if carved > 0 {
        warnings.push(format!(
            "the cavity was cut in two (iris or ciliary body touching the lens or the wall); a channel of {:.4} mm² was opened through them",
            area(carved)
        ));
    }
}

impl Raster {
    /// Sets `bit` in `mask` on the cells whose centres `poly` covers ([`fill_spans`]).
    fn fill(&self, poly: &[Point2], bit: u8, mask: &mut [u8]) {
        let p: Vec<Point2> = poly
            .iter()
            .map(|q| Point2::new(q.x / self.h - 0.5, (q.y - self.z0) / self.h - 0.5))
            .collect();
        fill_spans(self.nz, self.nr, &[p], |j, i0, i1| {
            for m in &mut mask[j * self.nr + i0..=j * self.nr + i1] {
                *m |= bit;
            }
        });
    }

    /// Gives the wall back what an iris or ciliary contour took of it (see the module doc):
    /// their cells closer than `min_cells` to the outside become wall. Returns the cells
    /// changed.
    pub(super) fn keep_the_shell(&mut self, min_cells: f32) -> usize {
        if !self
            .lab
            .iter()
            .any(|&l| matches!(l, Label::Ciliary | Label::Iris))
        {
            return 0;
        }
        let d_out = self.chamfer(|l| l == Label::Out);
        let mut changed = 0;
        for (l, &d) in self.lab.iter_mut().zip(&d_out) {
            // From the outer surface, half a cell before the outside cell's centre.
            if matches!(*l, Label::Ciliary | Label::Iris) && d - 0.5 < min_cells {
                *l = Label::Wall;
                changed += 1;
            }
        }
        changed
    }

    /// Closes the gaps on either face of the ciliary body (see the module doc): it
    /// lies on the sclera and faces the cavity. Wall cells whose distances to the cavity and
    /// to a ciliary component that touches no cavity add up to at most `max_cells` become
    /// ciliary body (the inner contour went round it, not along it); so do cavity cells
    /// between the wall and a ciliary component that touches no wall (its contour stopped
    /// short of the sclera).
    /// Returns the cells changed.
    pub(super) fn close_ciliary_gaps(&mut self, max_cells: f32) -> usize {
        if !self.lab.contains(&Label::Ciliary) {
            return 0;
        }
        // Buried first: once it faces the cavity, the gap on its wall side is measured right.
        let buried = self.close_ciliary_gap(Label::Cavity, Label::Wall, max_cells);
        // Only a ciliary body that stands off the wall everywhere: the corner where an attached
        // one meets the wall is its shape, not a gap.
        buried + self.close_ciliary_gap(Label::Wall, Label::Cavity, max_cells)
    }

    /// One face of [`Raster::close_ciliary_gaps`]: for the ciliary components that touch no
    /// `toward` cell, the `across` cells whose distances to them and to `toward` add up to at
    /// most `max_cells` become ciliary body. Returns the cells changed.
    fn close_ciliary_gap(&mut self, toward: Label, across: Label, max_cells: f32) -> usize {
        let Components {
            id: comp, sizes, ..
        } = self.components(Label::Ciliary);
        let mut touching = vec![false; sizes.len()];
        for (k, &c) in comp.iter().enumerate() {
            if c != u32::MAX && self.neighbours(k).any(|q| self.lab[q] == toward) {
                touching[c as usize] = true;
            }
        }
        if touching.iter().all(|&t| t) {
            return 0;
        }
        let d_apart = self.chamfer_where(|k| comp[k] != u32::MAX && !touching[comp[k] as usize]);
        let d_toward = self.chamfer(|l| l == toward);
        let mut changed = 0;
        for (k, l) in self.lab.iter_mut().enumerate() {
            if *l == across && d_apart[k] + d_toward[k] <= max_cells {
                *l = Label::Ciliary;
                changed += 1;
            }
        }
        changed
    }

    /// Gives back to the uvea or the cavity the wall that lies deeper than the wall band
    /// (see the module doc): where `globe_inner` went round a strip of iris or a fold
    /// instead of over it, that strip is wall in the paint, as far from the outside as no wall
    /// is. Wall cells deeper than `PROTRUSION_DEPTH` × the wall's median thickness (the depth
    /// of its cells on the cavity) plus `PROTRUSION_MARGIN_CELLS` form protrusions; each
    /// becomes iris if it touches the iris, or lies in front of `lens_equator_z` (anterior),
    /// ciliary body if it touches only that, else cavity (a retina fold or debris in the
    /// vitreous). Returns the cells given to each.
    pub(super) fn reclaim_protrusions(&mut self, lens_equator_z: Option<f64>) -> Reclaimed {
        let d_out = self.chamfer(|l| l == Label::Out);
        let mut depth: Vec<f32> = (0..self.lab.len())
            .filter(|&k| {
                self.lab[k] == Label::Wall
                    && self.neighbours(k).any(|q| self.lab[q] == Label::Cavity)
            })
            .map(|k| d_out[k])
            .collect();
        if depth.is_empty() {
            return Reclaimed::default();
        }
        let mid = depth.len() / 2;
        let t = *depth.select_nth_unstable_by(mid, f32::total_cmp).1;
        let limit = PROTRUSION_DEPTH * t + PROTRUSION_MARGIN_CELLS;
        let deep: Vec<bool> = (0..self.lab.len())
            .map(|k| self.lab[k] == Label::Wall && d_out[k] > limit)
            .collect();
        let mut seen = vec![false; deep.len()];
        let mut given = Reclaimed::default();
        for s in 0..deep.len() {
            if !deep[s] || seen[s] {
                continue;
            }
            seen[s] = true;
            let mut stack = vec![s];
            let mut cells = Vec::new();
            let (mut iris, mut cil) = (false, false);
            while let Some(k) = stack.pop() {
                cells.push(k);
                for q in self.neighbours(k) {
                    iris |= self.lab[q] == Label::Iris;
                    cil |= self.lab[q] == Label::Ciliary;
                    if deep[q] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
            let z = cells.iter().map(|&k| self.centre(k).y).sum::<f64>() / cells.len() as f64;
            let anterior = lens_equator_z.is_some_and(|e| z < e);
            let (to, count) = if iris || anterior {
                (Label::Iris, &mut given.iris)
            } else if cil {
                (Label::Ciliary, &mut given.ciliary)
            } else {
                (Label::Cavity, &mut given.cavity)
            };
            for &k in &cells {
                self.lab[k] = to;
            }
            *count += cells.len();
        }
        given
    }

    /// Reconnects the cavity (see the module doc): while a component of `Label::Cavity` other
    /// than the largest has at least `min_cells` cells, the cheapest 4-connected path from it
    /// to the largest component through iris, ciliary-body and lens cells (costs in the module
    /// doc: cheapest along their contacts), never through the wall, is carved into the cavity,
    /// `2 CHANNEL_HALF_WIDTH + 1` cells wide.
    /// Returns the number of cells carved.
    pub(super) fn reconnect_cavity(&mut self, min_cells: usize) -> usize {
        let mut carved = 0;
        for _ in 0..MAX_CHANNELS {
            let Components {
                id: comp, sizes, ..
            } = self.components(Label::Cavity);
            let Some(main) = (0..sizes.len()).max_by_key(|&c| sizes[c]) else {
                return carved;
            };
            // Only pieces of the chambers (bordered by the iris or the lens) are reconnected; a
            // sliver between the ciliary body and the wall is left to the clean step, which
            // merges it into its neighbours instead of carving through the ciliary body.
            let mut chamber = vec![false; sizes.len()];
            for (k, &c) in comp.iter().enumerate() {
                if c != u32::MAX
                    && !chamber[c as usize]
                    && self
                        .neighbours(k)
                        .any(|q| matches!(self.lab[q], Label::Iris | Label::Lens))
                {
                    chamber[c as usize] = true;
                }
            }
            let Some(other) = (0..sizes.len())
                .filter(|&c| c != main && sizes[c] >= min_cells && chamber[c])
                .max_by_key(|&c| sizes[c])
            else {
                return carved;
            };
            let Some((k, parent)) = self.channel_path(&comp, other as u32, main as u32) else {
                return carved;
            };
            carved += self.paint_path(
                |k| parent.get(&k).copied().unwrap_or(usize::MAX),
                k,
                CHANNEL_HALF_WIDTH,
                |l| matches!(l, Label::Iris | Label::Ciliary | Label::Lens),
                Label::Cavity,
            );
        }
        carved
    }

    /// The cheapest 4-connected path of [`Raster::reconnect_cavity`] from the cavity component
    /// `oth` to `main` (ids in `comp`): the cell of `main` it reaches and the parent of each
    /// cell on the way.
    fn channel_path(
        &self,
        comp: &[u32],
        oth: u32,
        main: u32,
    ) -> Option<(usize, HashMap<usize, usize>)> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        // A channel through the middle of the iris would cut off its pupillary end (then
        // merged into the aqueous as a fragment, shortening the iris and widening the
        // pupil), so the path is cheapest along a contact: iris or ciliary cells next to
        // the lens and lens cells next to either cost less than cells deep inside.
        let cost = |k: usize| -> Option<u32> {
            let near = || self.near_labels_at(k, CONTACT_CELLS);
            match self.lab[k] {
                Label::Cavity => Some(0u32),
                Label::Iris | Label::Ciliary if near().0 => Some(1),
                Label::Iris | Label::Ciliary => Some(4),
                Label::Lens if near().1 => Some(2),
                Label::Lens => Some(8),
                _ => None,
            }
        };
        // The search reaches few cells: their distances and parents in maps; the cells of
        // `other` are at 0. Cells inside `other` relax nothing (their neighbours are all at
        // 0): only its border is seeded, which leaves the search as it was.
        let mut dist: HashMap<usize, u32> = HashMap::new();
        let mut parent: HashMap<usize, usize> = HashMap::new();
        let dist_of = |dist: &HashMap<usize, u32>, k: usize| {
            if comp[k] == oth {
                0
            } else {
                dist.get(&k).copied().unwrap_or(u32::MAX)
            }
        };
        let mut heap = BinaryHeap::new();
        for k in 0..self.lab.len() {
            if comp[k] == oth && self.neighbours(k).any(|q| comp[q] != oth) {
                heap.push(Reverse((0u32, k)));
            }
        }
        let mut hit = None;
        while let Some(Reverse((d, k))) = heap.pop() {
            if d > dist_of(&dist, k) {
                continue;
            }
            if comp[k] == main {
                hit = Some(k);
                break;
            }
            for q in self.neighbours(k) {
                if let Some(c) = cost(q) {
                    let nd = d + c;
                    if nd < dist_of(&dist, q) {
                        dist.insert(q, nd);
                        parent.insert(q, k);
                        heap.push(Reverse((nd, q)));
                    }
                }
            }
        }
        hit.map(|k| (k, parent))
    }

    /// Attaches every iris component that touches neither `Label::Ciliary` nor `Label::Wall` (step 1 of the
    /// module doc): the shortest 4-connected path through `Label::Cavity` cells from it to a ciliary
    /// cell, at most `to_ciliary` long (the iris's root is on the ciliary body), else to a
    /// ciliary or wall cell, at most `to_wall` long, is painted `Label::Iris` (cavity cells only),
    /// as thick as the blob itself and at least `2 CHANNEL_HALF_WIDTH + 1` cells. Returns the
    /// number of cells painted.
    pub(super) fn attach_iris(&mut self, to_ciliary: usize, to_wall: usize) -> usize {
        use std::collections::VecDeque;
        let Components {
            id: comp, sizes, ..
        } = self.components(Label::Iris);
        let n = self.lab.len();
        let mut painted = 0;
        let mut by_comp: Vec<Vec<usize>> = vec![Vec::new(); sizes.len()];
        for (k, &c) in comp.iter().enumerate() {
            if c != u32::MAX {
                by_comp[c as usize].push(k);
            }
        }
        let mut inscribed: Option<Vec<f32>> = None;
        for cells in by_comp {
            let anchored = cells.iter().any(|&k| {
                self.neighbours(k)
                    .any(|q| matches!(self.lab[q], Label::Ciliary | Label::Wall))
            });
            if anchored {
                continue;
            }
            let inscribed = inscribed.get_or_insert_with(|| self.chamfer(|l| l != Label::Iris));
            let half = cells
                .iter()
                .map(|&k| inscribed[k])
                .fold(0.0f32, f32::max)
                .round() as isize;
            let half = half.max(CHANNEL_HALF_WIDTH);
            let search = |target: &dyn Fn(Label) -> bool, max_cells: usize| {
                // Breadth-first search through the cavity from the blob's border.
                let mut dist = vec![u32::MAX; n];
                let mut parent = vec![usize::MAX; n];
                let mut queue = VecDeque::new();
                for &k in &cells {
                    dist[k] = 0;
                    queue.push_back(k);
                }
                while let Some(k) = queue.pop_front() {
                    if dist[k] as usize > max_cells {
                        break;
                    }
                    if self.neighbours(k).any(|q| target(self.lab[q])) {
                        return Some((k, parent));
                    }
                    for q in self.neighbours(k) {
                        if dist[q] == u32::MAX && self.lab[q] == Label::Cavity {
                            dist[q] = dist[k] + 1;
                            parent[q] = k;
                            queue.push_back(q);
                        }
                    }
                }
                None
            };
            let hit = search(&|l| l == Label::Ciliary, to_ciliary)
                .or_else(|| search(&|l| matches!(l, Label::Ciliary | Label::Wall), to_wall));
            let Some((k, parent)) = hit else { continue };
            painted += self.paint_path(|k| parent[k], k, half, |l| l == Label::Cavity, Label::Iris);
        }
        painted
    }

    /// Relabels `to` the cells with a label `from` accepts within `CHANNEL_HALF_WIDTH` (a square
    /// `2 CHANNEL_HALF_WIDTH + 1` cells wide) of the path that `parent` links back from `end`
    /// to a cell without a parent (which is not itself on the path). Returns the cells changed.
    fn paint_path(
        &mut self,
        parent: impl Fn(usize) -> usize,
        end: usize,
        half: isize,
        from: impl Fn(Label) -> bool,
        to: Label,
    ) -> usize {
        let (nr, nz) = (self.nr as isize, self.nz as isize);
        let mut changed = 0;
        let mut k = end;
        while parent(k) != usize::MAX {
            let (i, j) = ((k % self.nr) as isize, (k / self.nr) as isize);
            for b in (j - half).max(0)..=(j + half).min(nz - 1) {
                for a in (i - half).max(0)..=(i + half).min(nr - 1) {
                    let q = (b * nr + a) as usize;
                    if from(self.lab[q]) {
                        self.lab[q] = to;
                        changed += 1;
                    }
                }
            }
            k = parent(k);
        }
        changed
    }

    /// `(a lens cell within d cells of cell k, an iris or ciliary cell within d cells)`
    /// (Chebyshev distance).
    pub(super) fn near_labels_at(&self, k: usize, d: usize) -> (bool, bool) {
        let (i, j) = (k % self.nr, k / self.nr);
        let (mut lens, mut uvea) = (false, false);
        for b in j.saturating_sub(d)..(j + d + 1).min(self.nz) {
            for &l in
                &self.lab[b * self.nr + i.saturating_sub(d)..b * self.nr + (i + d + 1).min(self.nr)]
            {
                lens |= l == Label::Lens;
                uvea |= matches!(l, Label::Iris | Label::Ciliary);
            }
        }
        (lens, uvea)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 × 20 raster of cavity with the given cells relabelled.
    fn raster(cells: &[(usize, usize, Label)]) -> Raster {
        let (nr, nz) = (40, 20);
        let mut r = Raster {
            nr,
            nz,
            h: 0.01,
            z0: 0.0,
            lab: vec![Label::Cavity; nr * nz],
        };
        for &(i, j, l) in cells {
            r.lab[j * nr + i] = l;
        }
        r
    }

    /// The cells of columns `is` × rows `js`, labelled `l`.
    fn block(
        is: std::ops::Range<usize>,
        js: std::ops::Range<usize>,
        l: Label,
    ) -> Vec<(usize, usize, Label)> {
        js.flat_map(|j| is.clone().map(move |i| (i, j, l)))
            .collect()
    }

    fn touches(r: &Raster, a: Label, b: Label) -> bool {
        (0..r.lab.len()).any(|k| r.lab[k] == a && r.neighbours(k).any(|q| r.lab[q] == b))
    }

    #[test]
    fn a_detached_iris_is_bridged_to_the_ciliary_body_across_a_short_gap_only() {
        // Ciliary body in columns 30..40; iris blob in columns 5..20, rows 8..12: 10 cells apart.
        let cells = [
            block(30..40, 0..20, Label::Ciliary),
            block(5..20, 8..12, Label::Iris),
        ]
        .concat();
        let mut near = raster(&cells);
        assert!(!touches(&near, Label::Iris, Label::Ciliary));
        let painted = near.attach_iris(12, 0);
        assert!(painted > 0);
        assert!(touches(&near, Label::Iris, Label::Ciliary));
        // Only cavity cells were painted, and the iris stays one component.
        assert!(near.lab.iter().filter(|&&l| l == Label::Ciliary).count() == 200);
        assert_eq!(near.components(Label::Iris).sizes.len(), 1);
        // A gap longer than the limit is left alone.
        let mut far = raster(&cells);
        assert_eq!(far.attach_iris(5, 5), 0);
        assert!(!touches(&far, Label::Iris, Label::Ciliary));
        // An iris that already touches the wall is not changed.
        let mut anchored = raster(&cells);
        anchored.lab[10 * 40 + 4] = Label::Wall;
        assert_eq!(anchored.attach_iris(12, 12), 0);
    }

    #[test]
    fn a_detached_iris_reaches_for_the_ciliary_body_before_the_wall() {
        // Wall along rows 0..2; ciliary body in columns 34..40, rows 10..20; the iris blob in
        // columns 5..15, rows 5..8: 3 cells from the wall, 19 from the ciliary body.
        let cells = [
            block(0..40, 0..2, Label::Wall),
            block(34..40, 10..20, Label::Ciliary),
            block(5..15, 5..8, Label::Iris),
        ]
        .concat();
        let mut r = raster(&cells);
        assert!(r.attach_iris(30, 5) > 0);
        assert!(touches(&r, Label::Iris, Label::Ciliary));
        assert_eq!(r.components(Label::Iris).sizes.len(), 1);
        // Without the reach to the ciliary body, the short bridge to the wall.
        let mut r = raster(&cells);
        assert!(r.attach_iris(0, 5) > 0);
        assert!(touches(&r, Label::Iris, Label::Wall) && !touches(&r, Label::Iris, Label::Ciliary));
    }

    #[test]
    fn uvea_that_reaches_the_outside_gives_the_wall_its_shell_back() {
        // Outside in rows 0..2, wall rows 2..8, cavity below; a ciliary body in columns 10..20
        // that its contour carried through the wall to the outside (rows 2..12).
        let cells = [
            block(0..40, 0..2, Label::Out),
            block(0..40, 2..8, Label::Wall),
            block(10..20, 2..12, Label::Ciliary),
        ]
        .concat();
        let mut r = raster(&cells);
        assert!(touches(&r, Label::Ciliary, Label::Out));
        // 3 cells: rows 2..5 under the ciliary body become wall again.
        assert_eq!(r.keep_the_shell(3.0), 30);
        assert!(!touches(&r, Label::Ciliary, Label::Out));
        assert!((10..20)
            .all(|i| r.lab[4 * 40 + i] == Label::Wall && r.lab[5 * 40 + i] == Label::Ciliary));
        // The wall is one band again, and a ciliary body under it is left alone.
        assert_eq!(r.components(Label::Wall).sizes.len(), 1);
        assert_eq!(r.keep_the_shell(3.0), 0);
    }

    #[test]
    fn thin_gaps_on_either_face_of_the_ciliary_body_are_closed() {
        // Wall in rows 0..3, the ciliary body in rows 5..9: two cavity rows between them.
        let cells = [
            block(0..40, 0..3, Label::Wall),
            block(10..30, 5..9, Label::Ciliary),
        ]
        .concat();
        let mut r = raster(&cells);
        assert!(!touches(&r, Label::Ciliary, Label::Wall));
        assert_eq!(
            r.close_ciliary_gaps(1.5),
            0,
            "a gap wider than the limit stays"
        );
        assert!(r.close_ciliary_gaps(4.0) > 0);
        assert!(
            touches(&r, Label::Ciliary, Label::Wall) && touches(&r, Label::Ciliary, Label::Cavity)
        );
        // Buried in the wall (rows 0..12), four wall rows from the cavity.
        // Later cells win in `raster`: the ciliary block over the wall's.
        let cells = [
            block(0..40, 0..12, Label::Wall),
            block(10..30, 3..8, Label::Ciliary),
        ]
        .concat();
        let mut r = raster(&cells);
        assert!(!touches(&r, Label::Ciliary, Label::Cavity));
        assert_eq!(r.close_ciliary_gaps(3.0), 0);
        assert!(r.close_ciliary_gaps(6.0) > 0);
        assert!(touches(&r, Label::Ciliary, Label::Cavity));
        assert!(
            (0..40).all(|i| r.lab[i] == Label::Wall),
            "the outer wall is kept"
        );
    }

    #[test]
    fn wall_deeper_than_the_band_goes_back_to_the_iris_or_the_cavity() {
        // Outside above row 3, a wall 5 cells thick (rows 3..8), cavity below; a strip of wall
        // 5 cells wide hangs 30 cells into the cavity from it (columns 100..105).
        let (nr, nz) = (200, 60);
        let mut lab = vec![Label::Cavity; nr * nz];
        for j in 0..nz {
            for i in 0..nr {
                let k = j * nr + i;
                if j < 3 {
                    lab[k] = Label::Out;
                } else if j < 8 || ((100..105).contains(&i) && j < 38) {
                    lab[k] = Label::Wall;
                }
            }
        }
        let fresh = || Raster {
            nr,
            nz,
            h: 0.01,
            z0: 0.0,
            lab: lab.clone(),
        };
        // In front of the lens's equator: iris; the stub within the band stays wall.
        let mut r = fresh();
        let Reclaimed {
            iris: to_iris,
            ciliary: to_cil,
            cavity: to_cav,
        } = r.reclaim_protrusions(Some(10.0));
        assert!(
            to_iris > 80 && to_cil == 0 && to_cav == 0,
            "{to_iris} {to_cil} {to_cav}"
        );
        assert!(touches(&r, Label::Iris, Label::Wall));
        assert!(
            (0..nr).all(|i| r.lab[5 * nr + i] == Label::Wall),
            "the band is kept"
        );
        // Behind it, touching nothing: a fold, given to the cavity.
        let mut r = fresh();
        let Reclaimed {
            iris: to_iris,
            cavity: to_cav,
            ..
        } = r.reclaim_protrusions(Some(-1.0));
        assert!(to_iris == 0 && to_cav > 80);
        // A wall without protrusions is left alone.
        let mut flat = fresh();
        for j in 8..38 {
            for i in 100..105 {
                flat.lab[j * nr + i] = Label::Cavity;
            }
        }
        assert_eq!(flat.reclaim_protrusions(Some(10.0)), Reclaimed::default());
    }

    #[test]
    fn the_chamber_channel_follows_the_iris_lens_contact() {
        // Column 0 is the axis. Lens: rows 14..20, columns 0..20. Iris: rows 8..14, columns
        // 10..40, its pupillary end resting on the lens over columns 10..20. The anterior
        // chamber (rows 0..8) and the pupil (rows 8..14, columns 0..10) are then cut off from
        // the posterior chamber (rows 14..20, columns 20..40). A straight cut through the iris
        // (6 cells) would be shorter than the contact (10 cells) but would cut off its end.
        let mut cells = Vec::new();
        for j in 14..20 {
            for i in 0..20 {
                cells.push((i, j, Label::Lens));
            }
        }
        for j in 8..14 {
            for i in 10..40 {
                cells.push((i, j, Label::Iris));
            }
        }
        let mut r = raster(&cells);
        assert_eq!(r.components(Label::Cavity).sizes.len(), 2);
        let carved = r.reconnect_cavity(10);
        assert!(carved > 0);
        assert_eq!(r.components(Label::Cavity).sizes.len(), 1);
        assert_eq!(
            r.components(Label::Iris).sizes.len(),
            1,
            "the channel split the iris"
        );
    }
}
