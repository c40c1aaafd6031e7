//! Tissue regions of the half-plane that share their boundaries exactly.
//!
//! # Algorithm
//!
//! 1. **Paint** the half profiles (mm) by priority on a raster of the `(r, z)` half-plane with
//!    square cells of `raster_mm` (pixel-centre rule of [`eyeforge_core::raster`]): cavity
//!    (inside `globe_inner`) < ciliary body < iris < lens < wall (inside `globe_outer`, outside
//!    `globe_inner`) < outside (outside `globe_outer`). A later layer wins, so segmentation
//!    overlaps resolve as: wall over the lens and iris, lens over iris and ciliary body, iris
//!    over ciliary body; but the ciliary body over the wall, because it lies on the sclera's
//!    inner face (a cavity contour stops at its surface, which leaves it inside the wall), and
//!    the boundary they share is then the ciliary body's profile. Overlap areas are reported as warnings; a lens that lies more than 5 %
//!    outside `globe_inner`, a `globe_inner` more than 1 % outside `globe_outer`, or no cavity
//!    at all is an [`ModelError::Impossible`] error.
//!    **Reconnect** the cavity: on segmented contours the iris often touches the lens (or the
//!    ciliary body the iris), which cuts the anterior chamber off from the rest of the cavity;
//!    the clean step would then merge the whole chamber into the wall. While a cavity
//!    component other than the largest has at least 0.01 mm², the cheapest path from it to
//!    the largest one is opened into the cavity, 7 cells wide (warned). The path runs through
//!    iris, ciliary-body and lens cells, never through the wall, and is cheapest along a
//!    contact (iris or ciliary cells within 2 cells of the lens cost 1, lens cells within 2
//!    cells of either 2, cells deeper inside the iris or ciliary body 4 and the lens 8), so
//!    that it separates the iris from the lens where they touch instead of cutting the iris in
//!    two. Only chamber pieces (components bordering the iris or the lens) are reconnected; a
//!    sliver between the ciliary body and the wall is merged by the clean step instead.
//!    **Reclaim** what the inner contour went round: the wall is a band of slowly varying
//!    thickness, so wall cells deeper (from the outside) than 1.6 times its median thickness
//!    plus 2 cells are a strip that `globe_inner` excluded instead of covering (an iris strip
//!    the iris contour missed, a retina fold). Each such protrusion becomes iris if it
//!    touches the iris or lies in front of the lens's equator, ciliary body if it touches
//!    only that, and cavity otherwise (warned, with its area).
//!    **Close** the ciliary body's gaps: it lies on the sclera and faces the cavity, so wall
//!    cells within 0.4 mm (summed distances) of both the cavity and a ciliary component that
//!    touches no cavity become ciliary body, and so do cavity cells within 0.4 mm of both the
//!    wall and a ciliary component that touches no wall (warned).
//!    **Attach** the iris: an iris blob that touches neither the ciliary body nor the wall (its
//!    segmented root stops short of them) would be a hole in the aqueous; the shortest path
//!    through the cavity from it to the ciliary body, at most 2.5 mm (the root's place), else
//!    to the ciliary body or the wall, at most 0.5 mm, is painted as iris, as thick as the
//!    blob and at least 7 cells (warned). A wider gap is left, and assembly fails with a
//!    message naming the iris.
//! 2. **Clean**: every label keeps its largest 4-connected component; smaller ones join the
//!    label they border most.
//! 3. **Split** the wall into cornea and sclera at the limbus, and the cavity into aqueous and
//!    vitreous, each by a barrier and a flood fill. The corneoscleral boundary is the segment
//!    from the outer limbus along the inward normal of the outer surface to `globe_inner`; the
//!    outer limbus is where `globe_outer` changes from the corneal to the scleral curvature
//!    (the split of its first 15 mm of arc into two arcs that minimises the summed squared
//!    residuals of a circle fitted to each, the corneal one centred on the axis; fallback and
//!    override: the spec's `limbus`). The aqueous/vitreous boundary is the segment from the
//!    lens equator (the lens point farthest from the axis) to the ciliary body's point nearest
//!    to it (the inner tip of the ciliary processes, bridged by the zonule), the barrier
//!    continuing through the ciliary body to the wall. The aqueous is what the flood fill
//!    reaches from just behind the cornea on the axis (anterior and posterior chamber, through
//!    the pupil); the rest of the cavity is vitreous. Without a lens the whole cavity is
//!    vitreous (warned).
//! 4. **Chains**: the boundary between two labels (the axis counting as a label) is traced on
//!    the cell edges as chains between junctions (grid vertices where three or more labels
//!    meet, which includes every point where a boundary reaches the axis). Diagonal
//!    (checkerboard) contacts are removed first, in favour of the higher-priority label, so
//!    every region is a simple polygon.
//! 5. **Geometry**: each chain vertex is moved to the nearest point of the curve that defines
//!    that boundary (the higher-priority tissue's half profile, the limbus or the
//!    aqueous/vitreous segment) when within 3 cells and still in a cell of one of the chain's
//!    two labels (where source curves overlap, the nearest curve point can lie in a third
//!    tissue; the raster vertex is kept then), decided by the majority of the vertex and its
//!    two neighbours on either side, so that a raster edge about 3 cells from its curve does
//!    not zigzag between the two (a vertex that cannot snap inside a snapped run is left out);
//!    runs that stay on the raster (no curve defines them: repaired cells) are smoothed, so
//!    that their staircase does not become spline knots; junctions go to the intersection of their
//!    curves (alternating projections), and points on the axis to the profile's exact axis
//!    crossing, with `r = 0` exactly. Vertices within `axis_snap` of the axis are replaced by
//!    the chain's end on the axis (their perpendicular foot, Dai et al. 2010, Eq. 11–13).
//! 6. **Splines**: one parametric cubic spline per chain (Dai et al. 2010, Eq. 14, chord-length
//!    parameter) through its feature points ([`eyeforge_geometry::feature_points`], or the
//!    manual ones), clamped with a tangent perpendicular to the axis where it meets the axis
//!    (smooth revolved poles); chains on the axis are straight. The spline is sampled at
//!    `sample_mm`, knots included bit for bit.
//! 7. **Regions**: each tissue's polygon is the cycle of its chains' samples, oriented
//!    counter-clockwise in `(r, z)`, so two tissues sharing a chain share its vertices exactly.
//!    A tissue whose polygon is not simple falls back to the straight feature polylines of its
//!    chains (warned), then to the raster boundary of its chains (cell edges, its junctions
//!    back on their grid vertices in every chain that ends there, warned); if still not simple, or split, or with a hole, it is an
//!    [`ModelError::Assembly`] error.

use std::collections::HashMap;

use eyeforge_core::raster::fill_spans;
use eyeforge_core::{Point2, Vector2};
use eyeforge_geometry::{
    feature_points, nearest_on_polyline, revolve_region, CubicSpline2, EndCondition,
};

use crate::fit::{circle_sse, fit_circle};
use crate::model::{Chain, ChainKind, ChainRef};
use crate::profile::resample_open;
use crate::ModelError;

/// Tissue names, in label order (label = index + 1).
pub const TISSUES: [&str; 7] = [
    "cornea",
    "sclera",
    "iris",
    "ciliary_body",
    "lens",
    "aqueous",
    "vitreous",
];

/// The name of a tissue's surface on no other tissue, the same in every export: the
/// anterior corneal surface and the outer scleral surface (`<tissue>_outside` otherwise).
pub fn outer_surface_name(tissue: &str) -> String {
    match tissue {
        "cornea" => "anterior_cornea".into(),
        "sclera" => "outer_sclera".into(),
        t => format!("{t}_outside"),
    }
}

const OUT: u8 = 0;
const CORNEA: u8 = 1;
const SCLERA: u8 = 2;
const IRIS: u8 = 3;
const CIL: u8 = 4;
const LENS: u8 = 5;
const AQ: u8 = 6;
const VIT: u8 = 7;
const WALL: u8 = 8;
const CAV: u8 = 9;
const AXIS: u8 = 255;

/// Vertices on either side whose snapping decides a chain vertex's (step 5).
const SNAP_RUN: usize = 2;
/// Passes of the `[1/4, 1/2, 1/4]` filter over a chain's raster runs (σ = 2 vertices): a
/// staircase of cell corners would otherwise be kept corner by corner as spline knots.
const RASTER_SMOOTHING_PASSES: usize = 8;

/// Smooths every run of raster vertices (`raster[i]`) of a chain, its neighbours held (step 5).
fn smooth_raster_runs(pts: &mut [Point2], raster: &[bool]) {
    let n = pts.len();
    let mut i = 0;
    while i < n {
        if !raster[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && raster[i] {
            i += 1;
        }
        // Run start..i, held by start − 1 and i (never raster: the chain's ends are not).
        if start == 0 || i >= n {
            continue;
        }
        for _ in 0..RASTER_SMOOTHING_PASSES {
            let prev: Vec<Point2> = pts[start - 1..=i].to_vec();
            for (q, w) in pts[start..i].iter_mut().zip(prev.windows(3)) {
                *q = Point2::from(0.25 * w[0].coords + 0.5 * w[1].coords + 0.25 * w[2].coords);
            }
        }
    }
}

fn label_name(l: u8) -> &'static str {
    match l {
        OUT => "outside",
        AXIS => "axis",
        WALL => "wall",
        CAV => "cavity",
        l => TISSUES[(l - 1) as usize],
    }
}

/// Priority rank (smaller wins).
fn rank(l: u8) -> u8 {
    match l {
        CORNEA | SCLERA | WALL => 0,
        LENS => 1,
        IRIS => 2,
        CIL => 3,
        AQ | VIT | CAV => 4,
        OUT => 5,
        _ => 6,
    }
}

fn is_void(l: u8) -> bool {
    l == OUT || l == AXIS
}

/// Where the limbus comes from.
#[derive(Clone, Debug)]
pub(crate) enum LimbusChoice {
    /// Curvature change of the outer profile.
    Auto,
    /// The outer limbus at this distance from the axis, mm.
    Radius(f64),
    /// The outer limbus nearest to this `(r, z)` point.
    Near(Point2),
    /// A given corneoscleral segment (outer point, inner point).
    Segment([Point2; 2]),
}

/// Which curve a manual feature point belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Target {
    Outer,
    Inner,
    Lens,
    Iris,
    Ciliary,
}

/// The half profiles of one section (mm), the input of [`assemble`].
#[derive(Clone, Debug)]
pub(crate) struct Section {
    pub outer: Vec<Point2>,
    pub inner: Vec<Point2>,
    pub lens: Option<Vec<Point2>>,
    pub iris: Option<Vec<Point2>>,
    pub ciliary: Option<Vec<Point2>>,
    pub limbus: LimbusChoice,
    /// Manual feature points, `(r, z)` mm.
    pub manual: Vec<(Target, Point2)>,
}

/// Resolution parameters of [`assemble`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct RegionOptions {
    pub raster_mm: f64,
    pub sample_mm: f64,
    pub tol_mm: f64,
    /// Whether the automatic features are refined until the spline itself is within `tol_mm`
    /// ([`spline_features`]); else the polyline through them is.
    pub refine_splines: bool,
    pub axis_snap_mm: f64,
}

/// The assembled tissues.
#[derive(Clone, Debug)]
pub(crate) struct Assembled {
    /// `(name, polygon, chains)` per tissue, in [`TISSUES`] order.
    pub tissues: Vec<(String, Vec<Point2>, Vec<ChainRef>)>,
    pub chains: Vec<Chain>,
}

/// Half the width of a channel opened by [`Raster::reconnect_cavity`], cells: wider than the
/// two 3-cell projections of its boundary chains together, so they cannot cross.
const CHANNEL_HALF_WIDTH: isize = 3;

/// How far a detached iris is bridged to the ciliary body, mm: the iris is 3.5–4 mm from
/// pupil to root, and a segmentation that finds only its pupillary part leaves up to half.
const IRIS_ROOT_REACH_MM: f64 = 2.5;

/// The widest gap on either face of the ciliary body that is closed, mm: it lies on the
/// sclera and faces the cavity, and a gap this thin is a contour stopping short of it.
const CILIARY_GAP_MM: f64 = 0.4;

/// Wall deeper than this many times its median thickness is not wall but a strip that the
/// inner contour went round ([`Raster::reclaim_protrusions`]): the band's thickness varies
/// by less than a half around the globe (sclera 0.4–1.0 mm, with the choroid and retina).
const PROTRUSION_DEPTH: f32 = 1.6;

/// Cells added to that depth, so that a raster's staircase never counts as a protrusion.
const PROTRUSION_MARGIN_CELLS: f32 = 2.0;

/// Cells within this Chebyshev distance of the lens (or of the iris and ciliary body) count as
/// their contact for the channel's path.
const CONTACT_CELLS: usize = 2;

#[derive(Clone, Debug)]
struct Raster {
    nr: usize,
    nz: usize,
    h: f64,
    z0: f64,
    lab: Vec<u8>,
}

impl Raster {
    fn get(&self, i: isize, j: isize) -> u8 {
        if i < 0 {
            AXIS
        } else if i as usize >= self.nr || j < 0 || j as usize >= self.nz {
            OUT
        } else {
            self.lab[j as usize * self.nr + i as usize]
        }
    }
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
    fn cell(&self, p: Point2) -> Option<usize> {
        let i = (p.x / self.h).floor();
        let j = ((p.y - self.z0) / self.h).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nr && (j as usize) < self.nz)
            .then(|| j as usize * self.nr + i as usize)
    }
    /// Whether the cell containing `p` has label `ls.0` or `ls.1` (outside the raster counts
    /// as `OUT`, left of the axis as `AXIS`).
    fn label_at(&self, p: Point2, ls: (u8, u8)) -> bool {
        let i = (p.x / self.h).floor();
        let j = ((p.y - self.z0) / self.h).floor();
        let l = if i < 0.0 {
            AXIS
        } else {
            self.get(i as isize, j as isize)
        };
        l == ls.0 || l == ls.1
    }
    fn centre(&self, k: usize) -> Point2 {
        let (i, j) = (k % self.nr, k / self.nr);
        Point2::new(
            (i as f64 + 0.5) * self.h,
            self.z0 + (j as f64 + 0.5) * self.h,
        )
    }
    fn vertex(&self, i: usize, j: usize) -> Point2 {
        Point2::new(i as f64 * self.h, self.z0 + j as f64 * self.h)
    }
    fn neighbours(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let (i, j) = (k % self.nr, k / self.nr);
        let nr = self.nr;
        [
            (i > 0).then(|| k - 1),
            (i + 1 < nr).then(|| k + 1),
            (j > 0).then(|| k - nr),
            (j + 1 < self.nz).then(|| k + nr),
        ]
        .into_iter()
        .flatten()
    }

    /// Keeps the largest 4-connected component of every label; returns the cells changed.
    fn clean(&mut self) -> usize {
        let mut total = 0;
        for _ in 0..6 {
            let n = self.lab.len();
            let (comp, sizes, comp_label) = self.all_components();
            // The largest component of each label (the first of equal size).
            let mut largest = [u32::MAX; 256];
            for (c, (&s, &l)) in sizes.iter().zip(&comp_label).enumerate() {
                let e = &mut largest[l as usize];
                if *e == u32::MAX || sizes[*e as usize] < s {
                    *e = c as u32;
                }
            }
            // Neighbour-label votes of the small components.
            let mut votes: HashMap<u32, HashMap<u8, usize>> = HashMap::new();
            for k in 0..n {
                let c = comp[k];
                if largest[self.lab[k] as usize] == c {
                    continue;
                }
                for q in self.neighbours(k) {
                    if comp[q] != c {
                        *votes.entry(c).or_default().entry(self.lab[q]).or_default() += 1;
                    }
                }
            }
            // The winning label of each outvoted component, looked up per cell by index.
            let mut winner: Vec<Option<u8>> = vec![None; sizes.len()];
            for (&c, v) in &votes {
                winner[c as usize] = v
                    .iter()
                    .max_by_key(|(l, n)| (**n, 255 - rank(**l)))
                    .map(|(&l, _)| l);
            }
            let mut changed = 0;
            for (k, &c) in comp.iter().enumerate() {
                if let Some(l) = winner[c as usize] {
                    self.lab[k] = l;
                    changed += 1;
                }
            }
            total += changed;
            if changed == 0 {
                break;
            }
        }
        total
    }

    /// 4-connected components of equal labels over the whole raster: `(component id per cell,
    /// sizes, label per component)`, the ids in the order of each component's first cell
    /// (row-major), as a flood fill from every unlabelled cell in turn numbers them.
    fn all_components(&self) -> (Vec<u32>, Vec<usize>, Vec<u8>) {
        self.components_where(|_| true)
    }

    /// 4-connected components of the cells labelled `l`: `(component id per cell or
    /// u32::MAX, sizes)`, numbered as [`Raster::all_components`] numbers them.
    fn components(&self, l: u8) -> (Vec<u32>, Vec<usize>) {
        let (comp, sizes, _) = self.components_where(|x| x == l);
        (comp, sizes)
    }

    /// 4-connected components of equal labels among the cells whose label `keep` accepts
    /// (the others get `u32::MAX`), numbered as [`Raster::all_components`] numbers them.
    /// Runs of equal labels along each row are joined to the overlapping runs of the row
    /// before by union-find, so the cost is that of the runs, not of a flood through every
    /// cell.
    fn components_where(&self, keep: impl Fn(u8) -> bool) -> (Vec<u32>, Vec<usize>, Vec<u8>) {
        let (nr, nz) = (self.nr, self.nz);
        // (first index, one past the last, label) of each kept run, row by row.
        let mut runs: Vec<(usize, usize, u8)> = Vec::new();
        let mut row_start = Vec::with_capacity(nz + 1);
        for j in 0..nz {
            row_start.push(runs.len());
            let row = &self.lab[j * nr..(j + 1) * nr];
            let mut i = 0;
            while i < nr {
                let (l, s) = (row[i], i);
                while i < nr && row[i] == l {
                    i += 1;
                }
                if keep(l) {
                    runs.push((j * nr + s, j * nr + i, l));
                }
            }
        }
        row_start.push(runs.len());
        let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
        fn find(parent: &mut [u32], mut x: u32) -> u32 {
            while parent[x as usize] != x {
                let p = parent[x as usize];
                parent[x as usize] = parent[p as usize];
                x = p;
            }
            x
        }
        for j in 1..nz {
            let (a0, a1, b1) = (row_start[j - 1], row_start[j], row_start[j + 1]);
            let col = |k: usize, row: usize| k - row * nr;
            let mut p = a0;
            for q in a1..b1 {
                let (q0, q1) = (col(runs[q].0, j), col(runs[q].1, j));
                while p < a1 && col(runs[p].1, j - 1) <= q0 {
                    p += 1;
                }
                let mut t = p;
                while t < a1 && col(runs[t].0, j - 1) < q1 {
                    if runs[t].2 == runs[q].2 {
                        let (x, y) = (find(&mut parent, t as u32), find(&mut parent, q as u32));
                        if x != y {
                            parent[x.max(y) as usize] = x.min(y);
                        }
                    }
                    t += 1;
                }
            }
        }
        let mut id_of_root = vec![u32::MAX; runs.len()];
        let mut comp = vec![u32::MAX; self.lab.len()];
        let mut sizes = Vec::new();
        let mut comp_label = Vec::new();
        for (r, &(k0, k1, l)) in runs.iter().enumerate() {
            let root = find(&mut parent, r as u32) as usize;
            if id_of_root[root] == u32::MAX {
                id_of_root[root] = sizes.len() as u32;
                sizes.push(0);
                comp_label.push(l);
            }
            let c = id_of_root[root];
            sizes[c as usize] += k1 - k0;
            comp[k0..k1].fill(c);
        }
        (comp, sizes, comp_label)
    }

    /// Chamfer (3-4) distance, in cells, of every cell from the nearest cell whose label
    /// `src` accepts (Borgefors 1986; within 8 % of the Euclidean distance).
    fn chamfer(&self, src: impl Fn(u8) -> bool) -> Vec<f32> {
        self.chamfer_where(|k| src(self.lab[k]))
    }

    /// [`Raster::chamfer`] from the cells `src` accepts, by index. Each pass takes a row's
    /// steps from the row before first (independent per cell, so they vectorise), then its
    /// steps along the row; the minimum over the same candidates is the two-pass chamfer's.
    fn chamfer_where(&self, src: impl Fn(usize) -> bool) -> Vec<f32> {
        let (nr, nz) = (self.nr, self.nz);
        let mut d: Vec<f32> = (0..self.lab.len())
            .map(|k| if src(k) { 0.0 } else { f32::INFINITY })
            .collect();
        if nr == 0 {
            return d;
        }
        let (a, b) = (1.0f32, 4.0f32 / 3.0);
        // One row's steps from the neighbouring row `near` (straight `a`, diagonal `b`).
        let from_row = |row: &mut [f32], near: &[f32]| {
            row[0] = row[0].min(near[0] + a);
            if nr > 1 {
                row[0] = row[0].min(near[1] + b);
                row[nr - 1] = row[nr - 1].min(near[nr - 1] + a).min(near[nr - 2] + b);
            }
            for i in 1..nr.saturating_sub(1) {
                row[i] = row[i]
                    .min(near[i] + a)
                    .min(near[i - 1] + b)
                    .min(near[i + 1] + b);
            }
        };
        for j in 0..nz {
            let (done, rest) = d.split_at_mut(j * nr);
            let row = &mut rest[..nr];
            if j > 0 {
                from_row(row, &done[(j - 1) * nr..]);
            }
            for i in 1..nr {
                row[i] = row[i].min(row[i - 1] + a);
            }
        }
        for j in (0..nz).rev() {
            let (row, done) = d[j * nr..].split_at_mut(nr);
            if j + 1 < nz {
                from_row(row, &done[..nr]);
            }
            for i in (0..nr - 1).rev() {
                row[i] = row[i].min(row[i + 1] + a);
            }
        }
        d
    }

    /// Closes the gaps on either face of the ciliary body (step 1 of the module doc): it
    /// lies on the sclera and faces the cavity. Wall cells whose distances to the cavity and
    /// to a ciliary component that touches no cavity add up to at most `max_cells` become
    /// ciliary body (the inner contour went round it, not along it); so do cavity cells
    /// between the wall and a ciliary component that touches no wall (its contour stopped
    /// short of the sclera).
    /// Returns the cells changed.
    fn close_ciliary_gaps(&mut self, max_cells: f32) -> usize {
        if !self.lab.contains(&CIL) {
            return 0;
        }
        // Buried first: once it faces the cavity, the gap on its wall side is measured right.
        let buried = self.close_ciliary_gap(CAV, WALL, max_cells);
        // Only a ciliary body that stands off the wall everywhere: the corner where an attached
        // one meets the wall is its shape, not a gap.
        buried + self.close_ciliary_gap(WALL, CAV, max_cells)
    }

    /// One face of [`Raster::close_ciliary_gaps`]: for the ciliary components that touch no
    /// `toward` cell, the `across` cells whose distances to them and to `toward` add up to at
    /// most `max_cells` become ciliary body. Returns the cells changed.
    fn close_ciliary_gap(&mut self, toward: u8, across: u8, max_cells: f32) -> usize {
        let (comp, sizes) = self.components(CIL);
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
                *l = CIL;
                changed += 1;
            }
        }
        changed
    }

    /// Gives back to the uvea or the cavity the wall that lies deeper than the wall band
    /// (step 1 of the module doc): where `globe_inner` went round a strip of iris or a fold
    /// instead of over it, that strip is wall in the paint, as far from the outside as no wall
    /// is. Wall cells deeper than `PROTRUSION_DEPTH` × the wall's median thickness (the depth
    /// of its cells on the cavity) plus `PROTRUSION_MARGIN_CELLS` form protrusions; each
    /// becomes iris if it touches the iris, or lies in front of `lens_equator_z` (anterior),
    /// ciliary body if it touches only that, else cavity (a retina fold or debris in the
    /// vitreous). Returns the cells given to `(IRIS, CIL, CAV)`.
    fn reclaim_protrusions(&mut self, lens_equator_z: Option<f64>) -> [usize; 3] {
        let d_out = self.chamfer(|l| l == OUT);
        let mut depth: Vec<f32> = (0..self.lab.len())
            .filter(|&k| self.lab[k] == WALL && self.neighbours(k).any(|q| self.lab[q] == CAV))
            .map(|k| d_out[k])
            .collect();
        if depth.is_empty() {
            return [0; 3];
        }
        let mid = depth.len() / 2;
        let t = *depth.select_nth_unstable_by(mid, f32::total_cmp).1;
        let limit = PROTRUSION_DEPTH * t + PROTRUSION_MARGIN_CELLS;
        let deep: Vec<bool> = (0..self.lab.len())
            .map(|k| self.lab[k] == WALL && d_out[k] > limit)
            .collect();
        let mut seen = vec![false; deep.len()];
        let mut given = [0usize; 3];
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
                    iris |= self.lab[q] == IRIS;
                    cil |= self.lab[q] == CIL;
                    if deep[q] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
            let z = cells.iter().map(|&k| self.centre(k).y).sum::<f64>() / cells.len() as f64;
            let anterior = lens_equator_z.is_some_and(|e| z < e);
            let (to, slot) = if iris || anterior {
                (IRIS, 0)
            } else if cil {
                (CIL, 1)
            } else {
                (CAV, 2)
            };
            for &k in &cells {
                self.lab[k] = to;
            }
            given[slot] += cells.len();
        }
        given
    }

    /// Reconnects the cavity (step 1 of the module doc): while a component of `CAV` other
    /// than the largest has at least `min_cells` cells, the cheapest 4-connected path from it
    /// to the largest component through iris, ciliary-body and lens cells (costs in the module
    /// doc: cheapest along their contacts), never through the wall, is carved into the cavity,
    /// `2 CHANNEL_HALF_WIDTH + 1` cells wide.
    /// Returns the number of cells carved.
    fn reconnect_cavity(&mut self, min_cells: usize) -> usize {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let mut carved = 0;
        for _ in 0..8 {
            let (comp, sizes) = self.components(CAV);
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
                        .any(|q| matches!(self.lab[q], IRIS | LENS))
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
            // A channel through the middle of the iris would cut off its pupillary end (then
            // merged into the aqueous as a fragment, shortening the iris and widening the
            // pupil), so the path is cheapest along a contact: iris or ciliary cells next to
            // the lens and lens cells next to either cost less than cells deep inside.
            let cost = |k: usize| -> Option<u32> {
                let near = || self.near_labels_at(k, CONTACT_CELLS);
                match self.lab[k] {
                    CAV => Some(0u32),
                    IRIS | CIL if near().0 => Some(1),
                    IRIS | CIL => Some(4),
                    LENS if near().1 => Some(2),
                    LENS => Some(8),
                    _ => None,
                }
            };
            // The search reaches few cells: their distances and parents in maps; the cells of
            // `other` are at 0. Cells inside `other` relax nothing (their neighbours are all at
            // 0): only its border is seeded, which leaves the search as it was.
            let oth = other as u32;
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
                if comp[k] == main as u32 {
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
            let Some(k) = hit else {
                return carved;
            };
            carved += self.paint_path(
                |k| parent.get(&k).copied().unwrap_or(usize::MAX),
                k,
                CHANNEL_HALF_WIDTH,
                |l| matches!(l, IRIS | CIL | LENS),
                CAV,
            );
        }
        carved
    }

    /// Attaches every iris component that touches neither `CIL` nor `WALL` (step 1 of the
    /// module doc): the shortest 4-connected path through `CAV` cells from it to a ciliary
    /// cell, at most `to_ciliary` long (the iris's root is on the ciliary body), else to a
    /// ciliary or wall cell, at most `to_wall` long, is painted `IRIS` (cavity cells only),
    /// as thick as the blob itself and at least `2 CHANNEL_HALF_WIDTH + 1` cells. Returns the
    /// number of cells painted.
    fn attach_iris(&mut self, to_ciliary: usize, to_wall: usize) -> usize {
        use std::collections::VecDeque;
        let (comp, sizes) = self.components(IRIS);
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
                    .any(|q| matches!(self.lab[q], CIL | WALL))
            });
            if anchored {
                continue;
            }
            let inscribed = inscribed.get_or_insert_with(|| self.chamfer(|l| l != IRIS));
            let half = cells
                .iter()
                .map(|&k| inscribed[k])
                .fold(0.0f32, f32::max)
                .round() as isize;
            let half = half.max(CHANNEL_HALF_WIDTH);
            let search = |target: &dyn Fn(u8) -> bool, max_cells: usize| {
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
                        if dist[q] == u32::MAX && self.lab[q] == CAV {
                            dist[q] = dist[k] + 1;
                            parent[q] = k;
                            queue.push_back(q);
                        }
                    }
                }
                None
            };
            let hit = search(&|l| l == CIL, to_ciliary)
                .or_else(|| search(&|l| matches!(l, CIL | WALL), to_wall));
            let Some((k, parent)) = hit else { continue };
            painted += self.paint_path(|k| parent[k], k, half, |l| l == CAV, IRIS);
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
        from: impl Fn(u8) -> bool,
        to: u8,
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
    fn near_labels_at(&self, k: usize, d: usize) -> (bool, bool) {
        let (i, j) = (k % self.nr, k / self.nr);
        let (mut lens, mut uvea) = (false, false);
        for b in j.saturating_sub(d)..(j + d + 1).min(self.nz) {
            for &l in
                &self.lab[b * self.nr + i.saturating_sub(d)..b * self.nr + (i + d + 1).min(self.nr)]
            {
                lens |= l == LENS;
                uvea |= matches!(l, IRIS | CIL);
            }
        }
        (lens, uvea)
    }

    /// Removes diagonal-only contacts of a label at a grid vertex (step 4 of the module doc).
    fn fix_diagonals(&mut self) {
        let nr = self.nr;
        for _ in 0..50 {
            let mut changed = false;
            for j in 1..self.nz {
                for i in 1..nr {
                    let (sw, se, nw, ne) = (
                        (j - 1) * nr + i - 1,
                        (j - 1) * nr + i,
                        j * nr + i - 1,
                        j * nr + i,
                    );
                    let l = &self.lab;
                    let d1 = l[sw] == l[ne] && l[se] != l[sw] && l[nw] != l[sw];
                    let d2 = l[se] == l[nw] && l[sw] != l[se] && l[ne] != l[se];
                    if !(d1 || d2) {
                        continue;
                    }
                    let take1 = if d1 && d2 {
                        rank(l[sw]) <= rank(l[se])
                    } else {
                        d1
                    };
                    let (winner, a, b) = if take1 {
                        (l[sw], se, nw)
                    } else {
                        (l[se], sw, ne)
                    };
                    let k = if rank(l[a]) >= rank(l[b]) { a } else { b };
                    self.lab[k] = winner;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }

    /// Splits the cells labelled `from` into `first` (reachable from `seed` without crossing the
    /// barrier) and `second`; barrier cells go to the side of `a → b` that `side_ref` is on.
    #[allow(clippy::too_many_arguments)]
    fn split(
        &mut self,
        from: u8,
        barrier: &[usize],
        seed: Option<usize>,
        a: Point2,
        b: Point2,
        side_ref: Point2,
        first: u8,
        second: u8,
    ) -> (usize, usize) {
        let n = self.lab.len();
        let mut block = vec![false; n];
        for &k in barrier {
            if self.lab[k] == from {
                block[k] = true;
            }
        }
        let mut reached = vec![false; n];
        if let Some(s) = seed {
            let mut stack = vec![s];
            reached[s] = true;
            while let Some(k) = stack.pop() {
                for q in self.neighbours(k) {
                    if !reached[q] && !block[q] && self.lab[q] == from {
                        reached[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        let side = |p: Point2| (b - a).perp(&(p - a)) >= 0.0;
        let ref_side = side(side_ref);
        let (mut c1, mut c2) = (0, 0);
        for k in 0..n {
            if self.lab[k] != from {
                continue;
            }
            let to_first = if block[k] {
                side(self.centre(k)) == ref_side
            } else {
                reached[k]
            };
            self.lab[k] = if to_first { first } else { second };
            if to_first {
                c1 += 1;
            } else {
                c2 += 1;
            }
        }
        (c1, c2)
    }

    /// The cell of label `l` in column 0 with the smallest `z` that is not blocked.
    fn axis_seed(&self, l: u8, barrier: &[usize]) -> Option<usize> {
        (0..self.nz)
            .map(|j| j * self.nr)
            .find(|k| self.lab[*k] == l && !barrier.contains(k))
    }

    /// Cells along `a → b` (sampled every h/4), 4-connected.
    fn segment_cells(&self, a: Point2, b: Point2) -> Vec<usize> {
        let len = (b - a).norm();
        let m = ((len / (0.25 * self.h)).ceil() as usize).max(1);
        let mut v: Vec<usize> = (0..=m)
            .filter_map(|k| self.cell(a + (b - a) * (k as f64 / m as f64)))
            .collect();
        v.dedup();
        // A diagonal step would let a 4-connected flood fill through: close it.
        let mut out = Vec::with_capacity(v.len() * 2);
        for w in v.windows(2) {
            out.push(w[0]);
            let (i0, j0) = (w[0] % self.nr, w[0] / self.nr);
            let (i1, j1) = (w[1] % self.nr, w[1] / self.nr);
            if i0 != i1 && j0 != j1 {
                out.push(j0 * self.nr + i1);
            }
        }
        out.extend(v.last());
        out
    }
}

/// Uniform-bucket index of the segments of a few polylines, for nearest-point queries within
/// a fixed radius.
struct Projector {
    segs: Vec<(Point2, Point2)>,
    buckets: HashMap<(i64, i64), Vec<u32>>,
    cs: f64,
    radius: f64,
    /// Vertices on the axis (`r == 0`), the exact axis crossings of the profiles.
    axis_points: Vec<Point2>,
}

impl Projector {
    fn new(curves: &[(&[Point2], bool)], radius: f64) -> Self {
        let cs = (4.0 * radius).max(1e-6);
        let mut segs = Vec::new();
        let mut axis_points = Vec::new();
        for (c, closed) in curves {
            let n = c.len();
            for (k, p) in c.iter().enumerate() {
                if p.x == 0.0 {
                    axis_points.push(*p);
                }
                if k + 1 < n {
                    segs.push((*p, c[k + 1]));
                } else if *closed && n > 2 {
                    segs.push((*p, c[0]));
                }
            }
            if n == 1 {
                segs.push((c[0], c[0]));
            }
        }
        let mut buckets: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (id, (a, b)) in segs.iter().enumerate() {
            let (x0, x1) = (a.x.min(b.x) - radius, a.x.max(b.x) + radius);
            let (y0, y1) = (a.y.min(b.y) - radius, a.y.max(b.y) + radius);
            for bx in (x0 / cs).floor() as i64..=(x1 / cs).floor() as i64 {
                for by in (y0 / cs).floor() as i64..=(y1 / cs).floor() as i64 {
                    buckets.entry((bx, by)).or_default().push(id as u32);
                }
            }
        }
        Self {
            segs,
            buckets,
            cs,
            radius,
            axis_points,
        }
    }

    /// Nearest point within the radius.
    fn nearest(&self, p: Point2) -> Option<(Point2, f64)> {
        let key = (
            (p.x / self.cs).floor() as i64,
            (p.y / self.cs).floor() as i64,
        );
        let mut best: Option<(Point2, f64)> = None;
        for &id in self.buckets.get(&key)? {
            let (a, b) = self.segs[id as usize];
            let ab = b - a;
            let l2 = ab.norm_squared();
            let t = if l2 > 0.0 {
                ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = a + ab * t;
            let d = (p - q).norm();
            if d <= self.radius && best.is_none_or(|x| d < x.1) {
                best = Some((q, d));
            }
        }
        best
    }
}

/// Outer limbus point and the inward normal there; see the module doc.
fn auto_limbus(outer: &[Point2], warnings: &mut Vec<String>) -> (Point2, Vector2) {
    let step = 0.05;
    let len: f64 = outer.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let m = ((len / step).ceil() as usize).max(3);
    let q = resample_open(outer, m + 1);
    let step = len / m as f64;
    let kmax_arc = 15.0f64.min(0.6 * len);
    let kend = ((kmax_arc / step) as usize).min(q.len() - 1);
    let (k0, k1) = ((2.5 / step) as usize, ((kmax_arc - 4.0) / step) as usize);
    let mut best: Option<(f64, usize)> = None;
    for k in k0..k1.min(kend) {
        let mut left: Vec<Point2> = q[..=k].to_vec();
        left.extend(q[1..=k].iter().map(|p| Point2::new(-p.x, p.y)));
        let right = &q[k..=kend];
        let (Some((cl, rl)), Some((cr, rr))) = (fit_circle(&left), fit_circle(right)) else {
            continue;
        };
        if rl >= rr {
            continue;
        }
        let cost = circle_sse(&left, cl, rl) * 0.5 + circle_sse(right, cr, rr);
        if best.is_none_or(|b| cost < b.0) {
            best = Some((cost, k));
        }
    }
    let k = match best {
        Some((_, k)) => k,
        None => {
            warnings.push(
                "limbus: no change from corneal to scleral curvature found; placed at r = 5.85 mm (corneal diameter 11.7 mm, Rüfer et al. 2005)"
                    .into(),
            );
            return limbus_at_radius(outer, 5.85);
        }
    };
    (q[k], inward_normal(&q, k, step))
}

fn inward_normal(q: &[Point2], k: usize, step: f64) -> Vector2 {
    let back = ((0.3 / step).ceil() as usize).max(1);
    let a = q[k.saturating_sub(back)];
    let b = q[k];
    let t = if (b - a).norm() > 0.0 {
        (b - a).normalize()
    } else {
        Vector2::new(1.0, 0.0)
    };
    // The outer profile runs counter-clockwise around the globe region: the interior is left.
    Vector2::new(-t.y, t.x)
}

fn limbus_at_radius(outer: &[Point2], r: f64) -> (Point2, Vector2) {
    for k in 0..outer.len() - 1 {
        let (a, b) = (outer[k], outer[k + 1]);
        if a.x <= r && b.x > r {
            let f = (r - a.x) / (b.x - a.x);
            let p = a + (b - a) * f;
            let t = (b - a).normalize();
            return (p, Vector2::new(-t.y, t.x));
        }
    }
    let k = outer.len() / 4;
    (outer[k], inward_normal(outer, k, 0.05))
}

/// The first intersection of the ray `p + u d`, `0 < u ≤ umax`, with the polyline.
fn ray_hit(p: Point2, d: Vector2, poly: &[Point2], umax: f64) -> Option<Point2> {
    let mut best: Option<f64> = None;
    for w in poly.windows(2) {
        let (a, b) = (w[0], w[1]);
        let e = b - a;
        let den = d.perp(&e);
        if den.abs() < 1e-300 {
            continue;
        }
        let u = (a - p).perp(&e) / den;
        let v = (a - p).perp(&d) / den;
        if u > 0.0 && u <= umax && (0.0..=1.0).contains(&v) && best.is_none_or(|x| u < x) {
            best = Some(u);
        }
    }
    best.map(|u| p + d * u)
}

/// The corneoscleral segment `[outer limbus, inner limbus]`.
pub(crate) fn limbus_segment(
    outer: &[Point2],
    inner: &[Point2],
    choice: &LimbusChoice,
    warnings: &mut Vec<String>,
) -> [Point2; 2] {
    let (lo, n) = match choice {
        LimbusChoice::Segment(s) => return *s,
        LimbusChoice::Auto => auto_limbus(outer, warnings),
        LimbusChoice::Radius(r) => limbus_at_radius(outer, *r),
        LimbusChoice::Near(p) => match nearest_on_polyline(*p, outer, false) {
            Some(np) if np.segment + 1 < outer.len() => {
                let k = np.segment;
                let t = (outer[k + 1] - outer[k]).normalize();
                (np.point, Vector2::new(-t.y, t.x))
            }
            _ => {
                warnings.push(
                    "limbus: no point of globe_outer is nearest to the given limbus point; the automatic limbus is used".into(),
                );
                auto_limbus(outer, warnings)
            }
        },
    };
    let pci = ray_hit(lo, n, inner, 3.0).unwrap_or_else(|| {
        warnings.push(
            "limbus: the inward normal misses globe_inner; the nearest inner point is used".into(),
        );
        nearest_on_polyline(lo, inner, false).map_or(lo, |q| q.point)
    });
    [lo, pci]
}

/// The assembled regions, the corneoscleral segment and the aqueous/vitreous segment.
pub(crate) type AssembledSection = (Assembled, [Point2; 2], Option<[Point2; 2]>);

/// Builds the tissue regions of a section (module documentation): [`trace_section`], then
/// [`finish`] with the section's manual feature points.
pub(crate) fn assemble(
    sec: &Section,
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<AssembledSection, ModelError> {
    let traced = trace_section(sec, opt, warnings)?;
    finish(&traced, &sec.manual, opt, warnings)
}

/// A section painted, split and traced into boundary chains with their geometry (steps 1–5
/// of the module documentation): all that does not depend on the manual feature points, so
/// that [`finish`] can be run again after each feature-point edit.
#[derive(Clone, Debug)]
pub(crate) struct Traced {
    r: Raster,
    raw: Vec<RawChain>,
    /// Each chain's vertices on its source curve (step 5).
    pts_of: Vec<Vec<Point2>>,
    limbus: [Point2; 2],
    divider: Option<[Point2; 2]>,
}

/// Steps 6–7 of the module documentation on a [`Traced`] section: the splines through the
/// automatic or `manual` feature points, and the tissue polygons.
pub(crate) fn finish(
    t: &Traced,
    manual: &[(Target, Point2)],
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<AssembledSection, ModelError> {
    let asm = splines_and_regions(&t.r, &t.raw, &t.pts_of, manual, opt, warnings)?;
    Ok((asm, t.limbus, t.divider))
}

/// Steps 1–5 of the module documentation ([`Traced`]); `sec.manual` is not used.
pub(crate) fn trace_section(
    sec: &Section,
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<Traced, ModelError> {
    let h = opt.raster_mm;
    let rmax = sec.outer.iter().map(|p| p.x).fold(0.0, f64::max) + 4.0 * h;
    let zmin = sec.outer.iter().map(|p| p.y).fold(f64::INFINITY, f64::min) - 4.0 * h;
    let zmax = sec
        .outer
        .iter()
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max)
        + 4.0 * h;
    let nr = (rmax / h).ceil() as usize;
    let nz = ((zmax - zmin) / h).ceil() as usize;
    if nr * nz > 200_000_000 {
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
        lab: vec![OUT; nr * nz],
    };
    let area = |c: usize| c as f64 * h * h;
    // Which contours cover each cell, one bit each.
    const MO: u8 = 1;
    const MI: u8 = 2;
    const ML: u8 = 4;
    const MIR: u8 = 8;
    const MC: u8 = 16;
    let mut mask = vec![0u8; nr * nz];
    r.fill(&sec.outer, MO, &mut mask);
    r.fill(&sec.inner, MI, &mut mask);
    for (poly, bit) in [(&sec.lens, ML), (&sec.iris, MIR), (&sec.ciliary, MC)] {
        if let Some(p) = poly {
            r.fill(p, bit, &mut mask);
        }
    }
    let (mut lens_out, mut lens_n, mut over_li, mut over_lc, mut over_ic, mut inner_out) =
        (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    let mut inner_n = 0usize;
    let mut uvea_out = 0usize;
    let mut cil_in_wall = 0usize;
    for (k, &m) in mask.iter().enumerate() {
        let (mo, mi) = (m & MO != 0, m & MI != 0);
        let (ml, mir, mc) = (m & ML != 0, m & MIR != 0, m & MC != 0);
        let mut l = OUT;
        if mi {
            l = CAV;
            inner_n += 1;
        }
        if mc {
            l = CIL;
        }
        if mir {
            over_ic += usize::from(l == CIL);
            uvea_out += usize::from(!mi);
            l = IRIS;
        }
        if ml {
            lens_n += 1;
            over_li += usize::from(l == IRIS);
            over_lc += usize::from(l == CIL);
            lens_out += usize::from(!mi);
            l = LENS;
        }
        if mo && !mi {
            // The ciliary body lies on the inner face of the sclera (it continues the choroid
            // forward of the ora serrata), so a cavity contour that stops at its surface puts
            // it inside the wall: there the ciliary body wins over the wall.
            if mc {
                cil_in_wall += 1;
                l = CIL;
            } else {
                l = WALL;
            }
        }
        if !mo {
            inner_out += usize::from(mi);
            l = OUT;
        }
        r.lab[k] = l;
    }
    if let Some(lp) = &sec.lens {
        let lens_area = eyeforge_core::signed_area(lp).abs();
        let inside = area(lens_n - lens_out);
        if inside < 0.95 * lens_area {
            return Err(ModelError::Impossible(format!(
                "{:.2} mm² of the lens ({:.0} %) lies outside globe_inner; check the lens contour and the axis",
                lens_area - inside,
                100.0 * (1.0 - inside / lens_area.max(1e-300))
            )));
        }
    }
    if inner_n > 0 && inner_out as f64 > 0.01 * inner_n as f64 {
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
    let lens_equator_z = sec
        .lens
        .as_ref()
        .and_then(|l| l.iter().max_by(|a, b| a.x.total_cmp(&b.x)))
        .map(|e| e.y);
    let [to_iris, to_cil, to_cav] = r.reclaim_protrusions(lens_equator_z);
    for (n, what) in [
        (to_iris, "iris"),
        (to_cil, "ciliary_body"),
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
    let min_fragment = ((0.01 / (h * h)).ceil() as usize).max(20);
    let mut carved = r.reconnect_cavity(min_fragment);
    let attached = r.attach_iris(
        (IRIS_ROOT_REACH_MM / h).ceil() as usize,
        (0.5 / h).ceil() as usize,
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
    let cleaned = r.clean();
    if cleaned > 0 {
        warnings.push(format!(
            "{:.4} mm² of detached fragments merged into their neighbours",
            area(cleaned)
        ));
    }
    if !r.lab.contains(&CAV) {
        return Err(ModelError::Impossible(
            "no cavity: nothing of globe_inner is left inside the wall; check globe_inner".into(),
        ));
    }
    // --- cornea / sclera ------------------------------------------------------------------
    let limbus = limbus_segment(&sec.outer, &sec.inner, &sec.limbus, warnings);
    let d = (limbus[1] - limbus[0]).normalize();
    let cells = r.segment_cells(limbus[0] - d * (3.0 * h), limbus[1] + d * (3.0 * h));
    let seed = r.axis_seed(WALL, &cells);
    let apex = sec.outer[0];
    let (nc, ns) = r.split(
        WALL, &cells, seed, limbus[0], limbus[1], apex, CORNEA, SCLERA,
    );
    if nc == 0 || ns == 0 {
        return Err(ModelError::Assembly {
            tissue: if nc == 0 { "cornea" } else { "sclera" }.into(),
            message:
                "the limbus does not divide the wall into cornea and sclera; give [model] limbus"
                    .into(),
            at: Some(Point2::from((limbus[0].coords + limbus[1].coords) * 0.5)),
            at_px: Vec::new(),
        });
    }
    // --- aqueous / vitreous -----------------------------------------------------------------
    let mut divider = None;
    match &sec.lens {
        None => {
            warnings.push("no lens: the whole cavity is vitreous".into());
            for l in r.lab.iter_mut() {
                if *l == CAV {
                    *l = VIT;
                }
            }
        }
        Some(lens) => {
            let e = *lens.iter().max_by(|a, b| a.x.total_cmp(&b.x)).unwrap();
            let t = match &sec.ciliary {
                Some(c) => *c
                    .iter()
                    .min_by(|a, b| (*a - e).norm().total_cmp(&(*b - e).norm()))
                    .unwrap(),
                None => {
                    warnings.push("no ciliary body: aqueous and vitreous are divided by the lens equatorial plane".into());
                    let hit = ray_hit(e, Vector2::new(1.0, 0.0), &sec.inner, 30.0);
                    hit.unwrap_or(Point2::new(rmax, e.y))
                }
            };
            let dir = if (t - e).norm() > 0.0 {
                (t - e).normalize()
            } else {
                Vector2::new(1.0, 0.0)
            };
            let mut cells = Vec::new();
            let tlen = (t - e).norm();
            let mut u = -3.0 * h;
            while u < tlen + 30.0 {
                let p = e + dir * u;
                match r.cell(p) {
                    Some(k) => {
                        let l = r.lab[k];
                        if u > tlen && matches!(l, CORNEA | SCLERA | OUT) {
                            break;
                        }
                        if cells.last() != Some(&k) {
                            cells.push(k);
                        }
                    }
                    None => break,
                }
                u += 0.25 * h;
            }
            let seed = r.axis_seed(CAV, &cells);
            let aq_ref = sec.inner[0];
            let (na, nv) = r.split(CAV, &cells, seed, e, t, aq_ref, AQ, VIT);
            if na == 0 || nv == 0 {
                return Err(ModelError::Assembly {
                    tissue: if na == 0 { "aqueous" } else { "vitreous" }.into(),
                    message: "the line from the lens equator to the ciliary body does not divide the cavity; check that the ciliary body touches globe_inner and the lens lies behind the iris".into(),
                    at: Some(Point2::from((t.coords + e.coords) * 0.5)),
                    at_px: Vec::new(),
                });
            }
            divider = Some([t, e]);
        }
    }
    // Removing a diagonal-only contact relabels a cell, which can cut a cell of another label
    // off as an island (a closed boundary the tracer rejects): clean again until no fragment
    // is left, and end on cells without diagonal-only contacts.
    r.clean();
    for _ in 0..8 {
        r.fix_diagonals();
        if r.clean() == 0 {
            break;
        }
    }
    let (raw, pts_of) = trace_chains(&r, sec, &limbus, divider.as_ref(), opt)?;
    Ok(Traced {
        r,
        raw,
        pts_of,
        limbus,
        divider,
    })
}

#[derive(Clone, Debug)]
struct RawChain {
    verts: Vec<(usize, usize)>,
    left: u8,
    right: u8,
}

const DI: [isize; 4] = [0, 1, 0, -1];
const DJ: [isize; 4] = [1, 0, -1, 0];

fn edge_labels(r: &Raster, i: usize, j: usize, dir: usize) -> (u8, u8) {
    let (i, j) = (i as isize, j as isize);
    match dir {
        0 => (r.get(i - 1, j), r.get(i, j)),
        1 => (r.get(i, j), r.get(i, j - 1)),
        2 => (r.get(i, j - 1), r.get(i - 1, j - 1)),
        _ => (r.get(i - 1, j - 1), r.get(i - 1, j)),
    }
}

fn is_edge(l: (u8, u8)) -> bool {
    l.0 != l.1 && !(is_void(l.0) && is_void(l.1))
}

fn edge_id(nr: usize, i: usize, j: usize, dir: usize) -> usize {
    let v = |i: usize, j: usize| j * (nr + 1) + i;
    match dir {
        0 => 2 * v(i, j),
        1 => 2 * v(i, j) + 1,
        2 => 2 * v(i, j - 1),
        _ => 2 * v(i - 1, j) + 1,
    }
}

fn is_junction(r: &Raster, i: usize, j: usize) -> bool {
    let (i, j) = (i as isize, j as isize);
    let c = [
        r.get(i - 1, j - 1),
        r.get(i, j - 1),
        r.get(i - 1, j),
        r.get(i, j),
    ];
    // Three or more distinct labels among the four: at most one pair of them is equal.
    let equal_pairs = usize::from(c[0] == c[1])
        + usize::from(c[0] == c[2])
        + usize::from(c[0] == c[3])
        + usize::from(c[1] == c[2])
        + usize::from(c[1] == c[3])
        + usize::from(c[2] == c[3]);
    equal_pairs <= 1
}

fn trace(
    r: &Raster,
    visited: &mut [bool],
    start: (usize, usize),
    dir: usize,
    loop_ok: bool,
) -> RawChain {
    let (left, right) = edge_labels(r, start.0, start.1, dir);
    let mut verts = vec![start];
    let (mut cur, mut d) = (start, dir);
    loop {
        visited[edge_id(r.nr, cur.0, cur.1, d)] = true;
        let nxt = (
            (cur.0 as isize + DI[d]) as usize,
            (cur.1 as isize + DJ[d]) as usize,
        );
        verts.push(nxt);
        if nxt == start || (!loop_ok && is_junction(r, nxt.0, nxt.1)) {
            break;
        }
        let back = (d + 2) % 4;
        let next = (0..4).find(|&d2| {
            d2 != back
                && !(nxt.0 == 0 && d2 == 3)
                && !(nxt.1 == 0 && d2 == 2)
                && edge_labels(r, nxt.0, nxt.1, d2) == (left, right)
                && !visited[edge_id(r.nr, nxt.0, nxt.1, d2)]
        });
        match next {
            Some(d2) => {
                cur = nxt;
                d = d2;
            }
            None => break,
        }
    }
    RawChain { verts, left, right }
}

fn pair_source(l: u8, r: u8) -> Option<usize> {
    if l == AXIS || r == AXIS {
        return None;
    }
    let (a, b) = (l.min(r), l.max(r));
    if (a, b) == (CORNEA, SCLERA) {
        return Some(4);
    }
    if (a, b) == (AQ, VIT) {
        return Some(5);
    }
    // The ciliary body wins over the wall where they overlap, so their common boundary is the
    // ciliary body's profile.
    if (l == CIL && rank(r) == 0) || (r == CIL && rank(l) == 0) {
        return Some(3);
    }
    let hi = if rank(l) <= rank(r) { l } else { r };
    Some(match hi {
        LENS => 1,
        IRIS => 2,
        CIL => 3,
        _ => 0,
    })
}

/// Steps 4–5: the boundary chains of the cleaned raster and their vertices moved onto their
/// source curves.
fn trace_chains(
    r: &Raster,
    sec: &Section,
    limbus: &[Point2; 2],
    divider: Option<&[Point2; 2]>,
    opt: &RegionOptions,
) -> Result<(Vec<RawChain>, Vec<Vec<Point2>>), ModelError> {
    let (nr, nz, h) = (r.nr, r.nz, r.h);
    let mut visited = vec![false; 2 * (nr + 1) * (nz + 1)];
    let mut raw: Vec<RawChain> = Vec::new();
    // A vertex inside the raster whose four cells agree is no junction and starts no edge
    // (its edges in directions 0 and 1 lie between those cells): most vertices.
    let uniform = |i: usize, j: usize| {
        i > 0 && j > 0 && i < nr && j < nz && {
            let (up, dn) = ((j - 1) * nr + i, j * nr + i);
            let l = r.lab[dn];
            r.lab[dn - 1] == l && r.lab[up] == l && r.lab[up - 1] == l
        }
    };
    for j in 0..=nz {
        for i in 0..=nr {
            if uniform(i, j) || !is_junction(r, i, j) {
                continue;
            }
            for dir in 0..4 {
                if (i == 0 && dir == 3) || (j == 0 && dir == 2) {
                    continue;
                }
                if is_edge(edge_labels(r, i, j, dir)) && !visited[edge_id(nr, i, j, dir)] {
                    raw.push(trace(r, &mut visited, (i, j), dir, false));
                }
            }
        }
    }
    let mut loops = Vec::new();
    for j in 0..=nz {
        for i in 0..=nr {
            if uniform(i, j) {
                continue;
            }
            for dir in 0..2 {
                if is_edge(edge_labels(r, i, j, dir)) && !visited[edge_id(nr, i, j, dir)] {
                    let c = trace(r, &mut visited, (i, j), dir, true);
                    let n = c.verts.len().max(1) as f64;
                    let (si, sj) = c.verts.iter().fold((0.0, 0.0), |acc, v| {
                        (acc.0 + v.0 as f64, acc.1 + v.1 as f64)
                    });
                    loops.push((
                        c.left,
                        c.right,
                        r.vertex(0, 0) + Vector2::new(si / n * r.h, sj / n * r.h),
                    ));
                    raw.push(c);
                }
            }
        }
    }
    if let Some(&(a, b, at)) = loops.first() {
        let (inside, around) = if rank(a) < rank(b) { (a, b) } else { (b, a) };
        return Err(ModelError::Assembly {
            at: Some(at),
            at_px: Vec::new(),
            tissue: label_name(around).into(),
            message: format!(
                "{} lies entirely inside it (a hole); the {} contour must touch its neighbours (wall, ciliary body or axis)",
                label_name(inside),
                label_name(inside)
            ),
        });
    }
    // Projectors: 0 wall, 1 lens, 2 iris, 3 ciliary, 4 limbus, 5 divider.
    let rad = 5.0 * h;
    let empty: Vec<Point2> = Vec::new();
    let lens = sec.lens.as_ref().unwrap_or(&empty);
    let iris = sec.iris.as_ref().unwrap_or(&empty);
    let cil = sec.ciliary.as_ref().unwrap_or(&empty);
    let div: Vec<Point2> = divider.map(|d| d.to_vec()).unwrap_or_default();
    let proj = [
        Projector::new(&[(&sec.outer, false), (&sec.inner, false)], rad),
        Projector::new(&[(lens, false)], rad),
        Projector::new(&[(iris, true)], rad),
        Projector::new(&[(cil, true)], rad),
        Projector::new(&[(&limbus[..], false)], rad),
        Projector::new(&[(&div, false)], rad),
    ];
    // Junction positions.
    let mut jpos: HashMap<(usize, usize), Point2> = HashMap::new();
    let mut incident: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for c in &raw {
        if let Some(s) = pair_source(c.left, c.right) {
            for v in [c.verts[0], *c.verts.last().unwrap()] {
                let e = incident.entry(v).or_default();
                if !e.contains(&s) {
                    e.push(s);
                }
            }
        } else {
            for v in [c.verts[0], *c.verts.last().unwrap()] {
                incident.entry(v).or_default();
            }
        }
    }
    for (v, srcs) in &incident {
        let raster = r.vertex(v.0, v.1);
        let p = if v.0 == 0 {
            let cand = srcs
                .iter()
                .flat_map(|&s| proj[s].axis_points.iter().copied())
                .filter(|q| (q - raster).norm() <= 3.0 * h)
                .min_by(|a, b| (a - raster).norm().total_cmp(&(b - raster).norm()));
            match cand {
                Some(q) => q,
                None => srcs
                    .iter()
                    .find_map(|&s| proj[s].nearest(raster))
                    .map_or(raster, |(q, _)| Point2::new(0.0, q.y)),
            }
        } else if srcs.is_empty() {
            raster
        } else {
            let mut p = raster;
            let mut ok = true;
            for _ in 0..60 {
                let before = p;
                for &s in srcs {
                    match proj[s].nearest(p) {
                        Some((q, _)) => p = q,
                        None => ok = false,
                    }
                }
                if !ok || (p - before).norm() < 1e-13 {
                    break;
                }
            }
            if ok && (p - raster).norm() <= 4.0 * h {
                p
            } else {
                raster
            }
        };
        jpos.insert(*v, p);
    }
    // Chain geometry.
    let mut pts_of: Vec<Vec<Point2>> = Vec::with_capacity(raw.len());
    for c in &raw {
        let a = jpos[&c.verts[0]];
        let b = jpos[c.verts.last().unwrap()];
        let mut pts = vec![a];
        let mut raster = vec![false];
        if let Some(s) = pair_source(c.left, c.right) {
            let axis_end = a.x == 0.0 || b.x == 0.0;
            let nv = c.verts.len();
            // The projection must stay in a cell of one of the chain's two labels: where
            // two source curves overlap (segmentation overlaps, carved channels), the
            // nearest curve point can lie inside a third tissue.
            let snapped: Vec<Option<Point2>> = c
                .verts
                .iter()
                .map(|v| {
                    let p0 = r.vertex(v.0, v.1);
                    match proj[s].nearest(p0) {
                        Some((q, d)) if d <= 3.0 * h && r.label_at(q, (c.left, c.right)) => Some(q),
                        _ => None,
                    }
                })
                .collect();
            for k in 1..nv - 1 {
                let v = c.verts[k];
                let p0 = r.vertex(v.0, v.1);
                // Snap or keep by the majority of the vertex and its neighbours: a raster
                // edge that runs about 3 cells from its curve would otherwise alternate
                // between the two and zigzag (a sliver of cells per step in the mesh).
                let (lo, hi) = (k.saturating_sub(SNAP_RUN), (k + SNAP_RUN).min(nv - 1));
                let votes = (lo..=hi).filter(|&i| snapped[i].is_some()).count();
                let (q, kept) = match (2 * votes > hi - lo + 1, snapped[k]) {
                    (true, Some(q)) => (q, false),
                    // Within a snapped run, a vertex that cannot snap is left out.
                    (true, None) => continue,
                    (false, _) => (p0, true),
                };
                let last = *pts.last().unwrap();
                let keep_r = if axis_end {
                    q.x >= opt.axis_snap_mm.max(1e-9)
                } else {
                    q.x > 0.0
                };
                // Progress along the chain: the projection onto a noisy source must not step
                // backwards relative to the local direction of the raster boundary (which is
                // simple), or the chain could fold onto itself.
                let (u0, u1) = (c.verts[k.saturating_sub(4)], c.verts[(k + 4).min(nv - 1)]);
                let dir = r.vertex(u1.0, u1.1) - r.vertex(u0.0, u0.1);
                let ahead = (q - last).dot(&dir) > 0.0
                    && ((q - b).norm() > 3.0 * h || (b - q).dot(&dir) > 0.0);
                if keep_r && ahead && (q - last).norm() > 0.25 * h && (q - b).norm() > 0.25 * h {
                    pts.push(q);
                    raster.push(kept);
                }
            }
        }
        pts.push(b);
        raster.push(false);
        smooth_raster_runs(&mut pts, &raster);
        pts_of.push(pts);
    }
    Ok((raw, pts_of))
}

/// Smallest arc between a feature that [`spline_features`] adds and its neighbours, mm.
const MIN_KNOT_GAP_MM: f64 = 0.1;

/// Feature points of a chain (indices into its points `pts`, mm) whose interpolating spline
/// (Dai et al. 2010, Eq. 14, with the chain's end conditions) stays within `tol` of every point
/// of `pts`. [`feature_points`] only bounds the *polyline* through the features; a cubic
/// spline through sparse features on a noisy profile bows between them, by several times
/// `tol` where short and long knot intervals alternate. So the spline is checked: in every knot
/// interval whose points are farther than `tol` from it, the farthest point at least
/// [`MIN_KNOT_GAP_MM`] of arc from both knots becomes a feature, and the spline is made again,
/// until none is (at most 12 rounds). Near a sharp turn the tolerance may then stay exceeded
/// within that gap.
fn spline_features(pts: &[Point2], tol: f64, start: EndCondition, end: EndCondition) -> Vec<usize> {
    let mut idx = feature_points(pts, false, tol);
    if !(tol > 0.0) {
        return idx;
    }
    let mut arc = Vec::with_capacity(pts.len());
    let mut acc = 0.0;
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            acc += (p - pts[i - 1]).norm();
        }
        arc.push(acc);
    }
    for _ in 0..12 {
        let knots: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
        let Ok(s) = CubicSpline2::interpolate(&knots, start, end) else {
            break;
        };
        let t = s.knots();
        let mut add = Vec::new();
        for (m, w) in idx.windows(2).enumerate() {
            let (i0, i1) = (w[0], w[1]);
            if i1 <= i0 + 1 {
                continue;
            }
            // Pieces of at most 5 tol: their chords are within tol/100 of the spline wherever
            // its radius of curvature exceeds 0.3 mm.
            let n = ((t[m + 1] - t[m]) / (5.0 * tol)).ceil().clamp(8.0, 4096.0) as usize;
            let dense: Vec<Point2> = (0..=n)
                .map(|q| s.eval(t[m] + (t[m + 1] - t[m]) * q as f64 / n as f64))
                .collect();
            // A new feature leaves at least MIN_KNOT_GAP_MM of arc to either knot: knots
            // crowding where a profile turns sharply make surfaces of revolution that Gmsh's
            // surface meshers do not finish.
            let (a0, a1) = (arc[i0], arc[i1]);
            let far = (i0 + 1..i1)
                .filter(|&i| arc[i] - a0 >= MIN_KNOT_GAP_MM && a1 - arc[i] >= MIN_KNOT_GAP_MM)
                .filter_map(|i| nearest_on_polyline(pts[i], &dense, false).map(|d| (d.distance, i)))
                .max_by(|x, y| x.0.total_cmp(&y.0));
            if let Some((d, i)) = far {
                if d > tol {
                    add.push(i);
                }
            }
        }
        if add.is_empty() {
            break;
        }
        idx.extend(add);
        idx.sort_unstable();
        idx.dedup();
    }
    idx
}

/// Steps 6–7: splines through the feature points of each chain (automatic, or the `manual`
/// ones that fall on it) and the tissue polygons.
fn splines_and_regions(
    r: &Raster,
    raw: &[RawChain],
    pts_of: &[Vec<Point2>],
    manual_points: &[(Target, Point2)],
    opt: &RegionOptions,
    warnings: &mut Vec<String>,
) -> Result<Assembled, ModelError> {
    let h = r.h;
    let tol = opt.tol_mm;
    let mut chains: Vec<Chain> = Vec::with_capacity(raw.len());
    let target_of = |c: &RawChain| -> Option<Target> {
        match pair_source(c.left, c.right)? {
            0 => Some(if c.left == OUT || c.right == OUT {
                Target::Outer
            } else {
                Target::Inner
            }),
            1 => Some(Target::Lens),
            2 => Some(Target::Iris),
            3 => Some(Target::Ciliary),
            _ => None,
        }
    };
    // Manual features per chain.
    let mut manual: Vec<Vec<(f64, Point2)>> = vec![Vec::new(); raw.len()];
    for &(t, p) in manual_points {
        if p.x < opt.axis_snap_mm {
            continue; // its foot on the axis is the chain's end (Dai Eq. 11–13)
        }
        let best = raw
            .iter()
            .enumerate()
            .filter(|(_, c)| target_of(c) == Some(t))
            .filter_map(|(k, _)| nearest_on_polyline(p, &pts_of[k], false).map(|n| (k, n)))
            .min_by(|a, b| a.1.distance.total_cmp(&b.1.distance));
        if let Some((k, n)) = best {
            let pts = &pts_of[k];
            let mut arc: f64 = pts[..=n.segment]
                .windows(2)
                .map(|w| (w[1] - w[0]).norm())
                .sum();
            arc += n.fraction * (pts[n.segment + 1] - pts[n.segment]).norm();
            manual[k].push((arc, p));
        }
    }
    for (k, c) in raw.iter().enumerate() {
        let pts = &pts_of[k];
        let (a, b) = (pts[0], *pts.last().unwrap());
        let on_axis = c.left == AXIS || c.right == AXIS;
        let (kind, features, spline, samples) = if on_axis || pts.len() < 2 {
            (ChainKind::Axis, vec![a, b], None, vec![a, b])
        } else {
            let start = if a.x == 0.0 {
                EndCondition::unit_tangent(Vector2::new(1.0, 0.0))
            } else {
                EndCondition::Natural
            };
            let end = if b.x == 0.0 {
                EndCondition::unit_tangent(Vector2::new(-1.0, 0.0))
            } else {
                EndCondition::Natural
            };
            let mut knots: Vec<Point2> = if manual[k].is_empty() {
                if opt.refine_splines {
                    spline_features(pts, tol, start, end)
                } else {
                    feature_points(pts, false, tol)
                }
                .into_iter()
                .map(|i| pts[i])
                .collect()
            } else {
                let mut m = manual[k].clone();
                m.sort_by(|x, y| x.0.total_cmp(&y.0));
                let mut v = vec![a];
                v.extend(
                    m.into_iter()
                        .map(|x| x.1)
                        .filter(|q| (q - a).norm() > h && (q - b).norm() > h),
                );
                v.push(b);
                v
            };
            knots.dedup();
            match CubicSpline2::interpolate(&knots, start, end) {
                Ok(s) => {
                    let mut smp = s.sample(opt.sample_mm);
                    let last = smp.len() - 1;
                    let sm: Vec<Point2> = smp
                        .drain(..)
                        .enumerate()
                        .filter(|(i, p)| *i == 0 || *i == last || p.x > 0.0)
                        .map(|(_, p)| p)
                        .collect();
                    (ChainKind::Spline, knots, Some(s), sm)
                }
                Err(_) => (ChainKind::Polyline, knots.clone(), None, knots),
            }
        };
        chains.push(Chain {
            id: k,
            left: label_name(c.left).into(),
            right: label_name(c.right).into(),
            kind,
            features,
            spline,
            samples,
        });
    }
    // Regions.
    let mut tissues = Vec::new();
    let mut linear_tried = [false; 8];
    let mut raster_tried = [false; 8];
    // Last resort per tissue: the raster boundary itself (simple by construction).
    let raster_pts: Vec<Vec<Point2>> = raw
        .iter()
        .map(|c| c.verts.iter().map(|&(i, j)| r.vertex(i, j)).collect())
        .collect();
    let mut l = 1u8;
    while l <= 7 {
        let refs = cycle_of(raw, l)?;
        if refs.is_empty() {
            l += 1;
            continue;
        }
        let poly = polygon_of(&chains, &refs);
        match revolve_region(&poly, 3) {
            Ok(_) => {
                tissues.push((label_name(l).to_string(), poly, refs));
                l += 1;
            }
            Err(e) if !linear_tried[l as usize] => {
                linear_tried[l as usize] = true;
                warnings.push(format!(
                    "{}: spline boundary not simple ({e}); straight feature polylines used for its chains",
                    label_name(l)
                ));
                for cr in &refs {
                    let c = &mut chains[cr.chain];
                    if c.kind == ChainKind::Spline {
                        c.kind = ChainKind::Polyline;
                        c.samples = c.features.clone();
                    }
                }
                // Restart: earlier tissues may share the changed chains.
                tissues.clear();
                l = 1;
            }
            Err(e) if !raster_tried[l as usize] => {
                raster_tried[l as usize] = true;
                warnings.push(format!(
                    "{}: feature polyline boundary not simple ({e}); the raster boundary is used for its chains",
                    label_name(l)
                ));
                // Its junctions go back to their raster vertices, in every chain that ends
                // there (a chain of another tissue keeps its sampled shape as a polyline).
                let mut ends: HashMap<(usize, usize), Point2> = HashMap::new();
                for cr in &refs {
                    let v = &raw[cr.chain].verts;
                    for e in [v[0], *v.last().unwrap()] {
                        ends.insert(e, r.vertex(e.0, e.1));
                    }
                }
                for (k, c) in chains.iter_mut().enumerate() {
                    if refs.iter().any(|cr| cr.chain == k) {
                        if c.kind != ChainKind::Axis {
                            c.kind = ChainKind::Polyline;
                            c.spline = None;
                            c.samples = raster_pts[k].clone();
                        }
                    } else if c.kind == ChainKind::Spline {
                        let v = &raw[k].verts;
                        if !(ends.contains_key(&v[0]) || ends.contains_key(v.last().unwrap())) {
                            continue;
                        }
                        c.kind = ChainKind::Polyline;
                        c.spline = None;
                    }
                    let v = &raw[k].verts;
                    let n = c.samples.len();
                    if let Some(p) = ends.get(&v[0]) {
                        c.samples[0] = *p;
                    }
                    if let Some(p) = ends.get(v.last().unwrap()) {
                        c.samples[n - 1] = *p;
                    }
                    if c.kind == ChainKind::Polyline {
                        c.features = c.samples.clone();
                    }
                }
                tissues.clear();
                l = 1;
            }
            Err(e) => {
                return Err(ModelError::Assembly {
                    tissue: label_name(l).into(),
                    message: format!(
                        "its boundary is not a simple polygon ({e}); check the contours near it"
                    ),
                    at: None,
                    at_px: Vec::new(),
                })
            }
        }
    }
    Ok(Assembled { tissues, chains })
}

fn cycle_of(raw: &[RawChain], l: u8) -> Result<Vec<ChainRef>, ModelError> {
    let mut cand: Vec<(usize, bool)> = Vec::new();
    for (k, c) in raw.iter().enumerate() {
        if c.left == l {
            cand.push((k, false));
        } else if c.right == l {
            cand.push((k, true));
        }
    }
    if cand.is_empty() {
        return Ok(Vec::new());
    }
    let ends = |(k, rev): (usize, bool)| {
        let v = &raw[k].verts;
        if rev {
            (*v.last().unwrap(), v[0])
        } else {
            (v[0], *v.last().unwrap())
        }
    };
    let mut by_start: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (idx, c) in cand.iter().enumerate() {
        by_start.entry(ends(*c).0).or_default().push(idx);
    }
    let mut used = vec![false; cand.len()];
    let mut cycles: Vec<Vec<ChainRef>> = Vec::new();
    for s in 0..cand.len() {
        if used[s] {
            continue;
        }
        let mut cyc = Vec::new();
        let start = ends(cand[s]).0;
        let mut cur = s;
        loop {
            used[cur] = true;
            cyc.push(ChainRef {
                chain: cand[cur].0,
                reversed: cand[cur].1,
            });
            let e = ends(cand[cur]).1;
            if e == start {
                break;
            }
            let next = by_start
                .get(&e)
                .and_then(|v| v.iter().copied().find(|&i| !used[i]));
            match next {
                Some(n) => cur = n,
                None => {
                    return Err(ModelError::Assembly {
                        tissue: label_name(l).into(),
                        message: "its boundary does not close".into(),
                        at: None,
                        at_px: Vec::new(),
                    })
                }
            }
        }
        cycles.push(cyc);
    }
    if cycles.len() > 1 {
        return Err(ModelError::Assembly {
            tissue: label_name(l).into(),
            message: format!(
                "it has {} separate boundaries (split into pieces or with a hole); check the contours around it",
                cycles.len()
            ),
                    at: None,
            at_px: Vec::new(),
});
    }
    Ok(cycles.pop().unwrap_or_default())
}

fn polygon_of(chains: &[Chain], refs: &[ChainRef]) -> Vec<Point2> {
    let mut out = Vec::new();
    for cr in refs {
        let s = &chains[cr.chain].samples;
        if cr.reversed {
            out.extend(s.iter().rev().take(s.len() - 1).copied());
        } else {
            out.extend(s.iter().take(s.len() - 1).copied());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flood fill that `Raster::all_components` replaces: components numbered by their
    /// first cell.
    fn flooded(r: &Raster) -> (Vec<u32>, Vec<usize>, Vec<u8>) {
        let n = r.lab.len();
        let mut comp = vec![u32::MAX; n];
        let (mut sizes, mut labels, mut stack) = (Vec::new(), Vec::new(), Vec::new());
        for s in 0..n {
            if comp[s] != u32::MAX {
                continue;
            }
            let c = sizes.len() as u32;
            let l = r.lab[s];
            comp[s] = c;
            stack.push(s);
            let mut size = 0;
            while let Some(k) = stack.pop() {
                size += 1;
                for q in r.neighbours(k) {
                    if comp[q] == u32::MAX && r.lab[q] == l {
                        comp[q] = c;
                        stack.push(q);
                    }
                }
            }
            sizes.push(size);
            labels.push(l);
        }
        (comp, sizes, labels)
    }

    /// The two-pass 3-4 chamfer as Borgefors writes it, cell by cell.
    fn chamfer_cell_by_cell(r: &Raster, src: impl Fn(u8) -> bool) -> Vec<f32> {
        let (nr, nz) = (r.nr, r.nz);
        let mut d: Vec<f32> = r
            .lab
            .iter()
            .map(|&l| if src(l) { 0.0 } else { f32::INFINITY })
            .collect();
        let (a, b) = (1.0f32, 4.0f32 / 3.0);
        for j in 0..nz {
            for i in 0..nr {
                let k = j * nr + i;
                let mut v = d[k];
                if i > 0 {
                    v = v.min(d[k - 1] + a);
                }
                if j > 0 {
                    v = v.min(d[k - nr] + a);
                    if i > 0 {
                        v = v.min(d[k - nr - 1] + b);
                    }
                    if i + 1 < nr {
                        v = v.min(d[k - nr + 1] + b);
                    }
                }
                d[k] = v;
            }
        }
        for j in (0..nz).rev() {
            for i in (0..nr).rev() {
                let k = j * nr + i;
                let mut v = d[k];
                if i + 1 < nr {
                    v = v.min(d[k + 1] + a);
                }
                if j + 1 < nz {
                    v = v.min(d[k + nr] + a);
                    if i + 1 < nr {
                        v = v.min(d[k + nr + 1] + b);
                    }
                    if i > 0 {
                        v = v.min(d[k + nr - 1] + b);
                    }
                }
                d[k] = v;
            }
        }
        d
    }

    #[test]
    fn run_components_and_row_chamfer_equal_the_cell_by_cell_forms() {
        // Random rasters of few labels (many small components, U shapes that join late).
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for case in 0..40 {
            let (nr, nz) = (3 + case % 17, 2 + (case * 7) % 23);
            let lab: Vec<u8> = (0..nr * nz)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x % (2 + case as u64 % 3)) as u8
                })
                .collect();
            let r = Raster {
                nr,
                nz,
                h: 1.0,
                z0: 0.0,
                lab,
            };
            let bits = |d: Vec<f32>| d.into_iter().map(f32::to_bits).collect::<Vec<_>>();
            assert_eq!(
                bits(r.chamfer(|l| l == 1)),
                bits(chamfer_cell_by_cell(&r, |l| l == 1)),
                "chamfer, case {case}"
            );
            // Contacts: a cell's window equals marking every cell's window around it.
            let u = Raster {
                lab: r
                    .lab
                    .iter()
                    .map(|&v| [WALL, IRIS, LENS, CIL][v as usize])
                    .collect(),
                ..r
            };
            for d in 0..4usize {
                let mut want = vec![(false, false); u.lab.len()];
                for k in 0..u.lab.len() {
                    let (i, j) = ((k % nr) as isize, (k / nr) as isize);
                    let (lens, uvea) = (u.lab[k] == LENS, matches!(u.lab[k], IRIS | CIL));
                    for b in (j - d as isize).max(0)..=(j + d as isize).min(nz as isize - 1) {
                        for a in (i - d as isize).max(0)..=(i + d as isize).min(nr as isize - 1) {
                            let w = &mut want[b as usize * nr + a as usize];
                            w.0 |= lens;
                            w.1 |= uvea;
                        }
                    }
                }
                let got: Vec<(bool, bool)> =
                    (0..u.lab.len()).map(|k| u.near_labels_at(k, d)).collect();
                assert_eq!(got, want, "contacts, case {case}, d = {d}");
            }
            let all = flooded(&r);
            assert_eq!(r.all_components(), all, "case {case}: {nr} × {nz}");
            // One label's components: the flood's of that label, renumbered in order.
            for l in 0..3u8 {
                let mut renum = HashMap::new();
                let mut sizes = Vec::new();
                let comp: Vec<u32> = (0..r.lab.len())
                    .map(|k| {
                        if r.lab[k] != l {
                            return u32::MAX;
                        }
                        let c = all.0[k];
                        *renum.entry(c).or_insert_with(|| {
                            sizes.push(all.1[c as usize]);
                            sizes.len() as u32 - 1
                        })
                    })
                    .collect();
                assert_eq!(r.components(l), (comp, sizes), "case {case}, label {l}");
            }
        }
    }

    /// A corneal profile from the axis (7.8 mm radius, 0.01 mm steps) with a segmentation's
    /// ripple of ±0.006 mm: the spline through the plain feature points bows away from the
    /// points; through [`spline_features`] it stays within the tolerance of every one.
    #[test]
    fn the_spline_through_the_features_stays_within_the_tolerance() {
        let tol = 0.004;
        let pts: Vec<Point2> = (0..=300)
            .map(|k| {
                let r = 0.01 * k as f64;
                let ripple = 0.006 * (r * 9.0).sin() * (r * 2.3).cos();
                Point2::new(r, 7.8 - (7.8f64 * 7.8 - r * r).sqrt() + ripple)
            })
            .collect();
        let start = EndCondition::unit_tangent(Vector2::new(1.0, 0.0));
        let worst = |idx: &[usize]| -> f64 {
            let knots: Vec<Point2> = idx.iter().map(|&i| pts[i]).collect();
            let s = CubicSpline2::interpolate(&knots, start, EndCondition::Natural).unwrap();
            let dense = s.sample(0.001);
            pts.iter()
                .map(|p| nearest_on_polyline(*p, &dense, false).unwrap().distance)
                .fold(0.0, f64::max)
        };
        let plain = feature_points(&pts, false, tol);
        let refined = spline_features(&pts, tol, start, EndCondition::Natural);
        assert!(worst(&plain) > 1.5 * tol, "{}", worst(&plain));
        assert!(worst(&refined) <= 1.01 * tol, "{}", worst(&refined));
        assert!(refined.len() < pts.len() / 4, "{} features", refined.len());
        // Every plain feature is kept, in order, and an added one keeps its distance.
        assert!(plain.iter().all(|i| refined.contains(i)));
        assert!(refined.windows(2).all(|w| w[0] < w[1]));
        for w in refined.windows(2) {
            if !(plain.contains(&w[0]) && plain.contains(&w[1])) {
                assert!(
                    (pts[w[1]].x - pts[w[0]].x) >= MIN_KNOT_GAP_MM - 1e-9,
                    "{w:?}"
                );
            }
        }
    }

    /// A 40 × 20 raster of cavity with the given cells relabelled.
    fn raster(cells: &[(usize, usize, u8)]) -> Raster {
        let (nr, nz) = (40, 20);
        let mut r = Raster {
            nr,
            nz,
            h: 0.01,
            z0: 0.0,
            lab: vec![CAV; nr * nz],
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
        l: u8,
    ) -> Vec<(usize, usize, u8)> {
        js.flat_map(|j| is.clone().map(move |i| (i, j, l)))
            .collect()
    }

    fn touches(r: &Raster, a: u8, b: u8) -> bool {
        (0..r.lab.len()).any(|k| r.lab[k] == a && r.neighbours(k).any(|q| r.lab[q] == b))
    }

    #[test]
    fn a_detached_iris_is_bridged_to_the_ciliary_body_across_a_short_gap_only() {
        // Ciliary body in columns 30..40; iris blob in columns 5..20, rows 8..12: 10 cells apart.
        let cells = [block(30..40, 0..20, CIL), block(5..20, 8..12, IRIS)].concat();
        let mut near = raster(&cells);
        assert!(!touches(&near, IRIS, CIL));
        let painted = near.attach_iris(12, 0);
        assert!(painted > 0);
        assert!(touches(&near, IRIS, CIL));
        // Only cavity cells were painted, and the iris stays one component.
        assert!(near.lab.iter().filter(|&&l| l == CIL).count() == 200);
        assert_eq!(near.components(IRIS).1.len(), 1);
        // A gap longer than the limit is left alone.
        let mut far = raster(&cells);
        assert_eq!(far.attach_iris(5, 5), 0);
        assert!(!touches(&far, IRIS, CIL));
        // An iris that already touches the wall is not changed.
        let mut anchored = raster(&cells);
        anchored.lab[10 * 40 + 4] = WALL;
        assert_eq!(anchored.attach_iris(12, 12), 0);
    }

    #[test]
    fn a_detached_iris_reaches_for_the_ciliary_body_before_the_wall() {
        // Wall along rows 0..2; ciliary body in columns 34..40, rows 10..20; the iris blob in
        // columns 5..15, rows 5..8: 3 cells from the wall, 19 from the ciliary body.
        let cells = [
            block(0..40, 0..2, WALL),
            block(34..40, 10..20, CIL),
            block(5..15, 5..8, IRIS),
        ]
        .concat();
        let mut r = raster(&cells);
        assert!(r.attach_iris(30, 5) > 0);
        assert!(touches(&r, IRIS, CIL));
        assert_eq!(r.components(IRIS).1.len(), 1);
        // Without the reach to the ciliary body, the short bridge to the wall.
        let mut r = raster(&cells);
        assert!(r.attach_iris(0, 5) > 0);
        assert!(touches(&r, IRIS, WALL) && !touches(&r, IRIS, CIL));
    }

    #[test]
    fn thin_gaps_on_either_face_of_the_ciliary_body_are_closed() {
        // Wall in rows 0..3, the ciliary body in rows 5..9: two cavity rows between them.
        let cells = [block(0..40, 0..3, WALL), block(10..30, 5..9, CIL)].concat();
        let mut r = raster(&cells);
        assert!(!touches(&r, CIL, WALL));
        assert_eq!(
            r.close_ciliary_gaps(1.5),
            0,
            "a gap wider than the limit stays"
        );
        assert!(r.close_ciliary_gaps(4.0) > 0);
        assert!(touches(&r, CIL, WALL) && touches(&r, CIL, CAV));
        // Buried in the wall (rows 0..12), four wall rows from the cavity.
        // Later cells win in `raster`: the ciliary block over the wall's.
        let cells = [block(0..40, 0..12, WALL), block(10..30, 3..8, CIL)].concat();
        let mut r = raster(&cells);
        assert!(!touches(&r, CIL, CAV));
        assert_eq!(r.close_ciliary_gaps(3.0), 0);
        assert!(r.close_ciliary_gaps(6.0) > 0);
        assert!(touches(&r, CIL, CAV));
        assert!((0..40).all(|i| r.lab[i] == WALL), "the outer wall is kept");
    }

    #[test]
    fn wall_deeper_than_the_band_goes_back_to_the_iris_or_the_cavity() {
        // Outside above row 3, a wall 5 cells thick (rows 3..8), cavity below; a strip of wall
        // 5 cells wide hangs 30 cells into the cavity from it (columns 100..105).
        let (nr, nz) = (200, 60);
        let mut lab = vec![CAV; nr * nz];
        for j in 0..nz {
            for i in 0..nr {
                let k = j * nr + i;
                if j < 3 {
                    lab[k] = OUT;
                } else if j < 8 || ((100..105).contains(&i) && j < 38) {
                    lab[k] = WALL;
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
        let [to_iris, to_cil, to_cav] = r.reclaim_protrusions(Some(10.0));
        assert!(
            to_iris > 80 && to_cil == 0 && to_cav == 0,
            "{to_iris} {to_cil} {to_cav}"
        );
        assert!(touches(&r, IRIS, WALL));
        assert!(
            (0..nr).all(|i| r.lab[5 * nr + i] == WALL),
            "the band is kept"
        );
        // Behind it, touching nothing: a fold, given to the cavity.
        let mut r = fresh();
        let [to_iris, _, to_cav] = r.reclaim_protrusions(Some(-1.0));
        assert!(to_iris == 0 && to_cav > 80);
        // A wall without protrusions is left alone.
        let mut flat = fresh();
        for j in 8..38 {
            for i in 100..105 {
                flat.lab[j * nr + i] = CAV;
            }
        }
        assert_eq!(flat.reclaim_protrusions(Some(10.0)), [0, 0, 0]);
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
                cells.push((i, j, LENS));
            }
        }
        for j in 8..14 {
            for i in 10..40 {
                cells.push((i, j, IRIS));
            }
        }
        let mut r = raster(&cells);
        assert_eq!(r.components(CAV).1.len(), 2);
        let carved = r.reconnect_cavity(10);
        assert!(carved > 0);
        assert_eq!(r.components(CAV).1.len(), 1);
        assert_eq!(r.components(IRIS).1.len(), 1, "the channel split the iris");
    }
}
