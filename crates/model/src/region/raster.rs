//! The label raster of the `(r, z)` half-plane on which steps 1–4 of the [module
//! doc](super) work: its labels and their priority, cell geometry, 4-connected components and
//! chamfer distances.

use eyeforge_core::{Point2, Side, Tissue};

use crate::spec::TISSUES;

/// A cell's label: a tissue, or a stage before the splits, or no tissue. The discriminants
/// order the labels as the priority rules and the chain sides compare them (a tissue is its
/// index in [`TISSUES`] + 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub(super) enum Label {
    /// Outside the outer profile (and beyond the raster).
    Out = 0,
    /// Cornea.
    Cornea = 1,
    /// Sclera.
    Sclera = 2,
    /// Iris.
    Iris = 3,
    /// Ciliary body.
    Ciliary = 4,
    /// Lens.
    Lens = 5,
    /// Aqueous.
    Aqueous = 6,
    /// Vitreous.
    Vitreous = 7,
    /// Cornea or sclera before the limbus splits them (step 3).
    Wall = 8,
    /// Aqueous or vitreous before the divider splits them (step 3).
    Cavity = 9,
    /// Left of the axis (`r < 0`), never stored in a cell.
    Axis = 255,
}

impl Label {
    /// The tissues' labels, in the order of [`TISSUES`].
    pub(super) const TISSUES: [Label; 7] = [
        Label::Cornea,
        Label::Sclera,
        Label::Iris,
        Label::Ciliary,
        Label::Lens,
        Label::Aqueous,
        Label::Vitreous,
    ];
}

impl Label {
    /// The tissue a label is, if it is one.
    pub(super) fn tissue(self) -> Option<Tissue> {
        match self as usize {
            i @ 1..=7 => Some(Tissue::ALL[i - 1]),
            _ => None,
        }
    }

    /// The label as a chain's side. Only tissues, the outside and the axis bound the final
    /// regions; the stages before the splits keep their names as text.
    pub(super) fn side(self) -> Side {
        match (self, self.tissue()) {
            (_, Some(t)) => Side::from(t),
            (Label::Out, _) => Side::Outside,
            (Label::Axis, _) => Side::Axis,
            (l, None) => Side::from(label_name(l)),
        }
    }
}

/// The name of a label in warnings, errors and chains.
pub(super) fn label_name(l: Label) -> &'static str {
    match l {
        Label::Out => "outside",
        Label::Axis => "axis",
        Label::Wall => "wall",
        Label::Cavity => "cavity",
        l => TISSUES[(l as usize) - 1],
    }
}

/// Priority rank (smaller wins).
pub(super) fn rank(l: Label) -> u8 {
    match l {
        Label::Cornea | Label::Sclera | Label::Wall => 0,
        Label::Lens => 1,
        Label::Iris => 2,
        Label::Ciliary => 3,
        Label::Aqueous | Label::Vitreous | Label::Cavity => 4,
        Label::Out => 5,
        _ => 6,
    }
}

/// Whether a label is no tissue (outside or the axis).
pub(super) fn is_void(l: Label) -> bool {
    l == Label::Out || l == Label::Axis
}

/// A label raster of the `(r, z)` half-plane: cell `(i, j)` spans `[i h, (i + 1) h] × [z0 + j h,
/// z0 + (j + 1) h]`.
#[derive(Clone, Debug)]
pub(super) struct Raster {
    /// Columns (`r`).
    pub nr: usize,
    /// Rows (`z`).
    pub nz: usize,
    /// Cell size, mm.
    pub h: f64,
    /// `z` of the raster's lower edge, mm (its left edge is the axis).
    pub z0: f64,
    /// Label per cell, row-major.
    pub lab: Vec<Label>,
}

/// The 4-connected components of (some) labels of a [`Raster`].
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Components {
    /// Component id per cell, `u32::MAX` for the cells left out.
    pub id: Vec<u32>,
    /// Cells per component.
    pub sizes: Vec<usize>,
    /// Label per component.
    pub labels: Vec<Label>,
}

impl Raster {
    pub(super) fn get(&self, i: isize, j: isize) -> Label {
        if i < 0 {
            Label::Axis
        } else if i as usize >= self.nr || j < 0 || j as usize >= self.nz {
            Label::Out
        } else {
            self.lab[j as usize * self.nr + i as usize]
        }
    }
    pub(super) fn cell(&self, p: Point2) -> Option<usize> {
        let i = (p.x / self.h).floor();
        let j = ((p.y - self.z0) / self.h).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < self.nr && (j as usize) < self.nz)
            .then(|| j as usize * self.nr + i as usize)
    }
    /// Whether the cell containing `p` has label `ls.0` or `ls.1` (outside the raster counts
    /// as `Label::Out`, left of the axis as `Label::Axis`).
    pub(super) fn label_at(&self, p: Point2, ls: (Label, Label)) -> bool {
        let i = (p.x / self.h).floor();
        let j = ((p.y - self.z0) / self.h).floor();
        let l = if i < 0.0 {
            Label::Axis
        } else {
            self.get(i as isize, j as isize)
        };
        l == ls.0 || l == ls.1
    }
    pub(super) fn centre(&self, k: usize) -> Point2 {
        let (i, j) = (k % self.nr, k / self.nr);
        Point2::new(
            (i as f64 + 0.5) * self.h,
            self.z0 + (j as f64 + 0.5) * self.h,
        )
    }
    pub(super) fn vertex(&self, i: usize, j: usize) -> Point2 {
        Point2::new(i as f64 * self.h, self.z0 + j as f64 * self.h)
    }
    pub(super) fn neighbours(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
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

    /// 4-connected components of equal labels over the whole raster, the ids in the order of
    /// each component's first cell (row-major), as a flood fill from every unlabelled cell in
    /// turn numbers them.
    pub(super) fn all_components(&self) -> Components {
        self.components_where(|_| true)
    }

    /// 4-connected components of the cells labelled `l` (the others have id `u32::MAX`),
    /// numbered as [`Raster::all_components`] numbers them.
    pub(super) fn components(&self, l: Label) -> Components {
        self.components_where(|x| x == l)
    }

    /// 4-connected components of equal labels among the cells whose label `keep` accepts
    /// (the others get `u32::MAX`), numbered as [`Raster::all_components`] numbers them.
    /// Runs of equal labels along each row are joined to the overlapping runs of the row
    /// before by union-find, so the cost is that of the runs, not of a flood through every
    /// cell.
    pub(super) fn components_where(&self, keep: impl Fn(Label) -> bool) -> Components {
        let (nr, nz) = (self.nr, self.nz);
        // (first index, one past the last, label) of each kept run, row by row.
        let mut runs: Vec<(usize, usize, Label)> = Vec::new();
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
        Components {
            id: comp,
            sizes,
            labels: comp_label,
        }
    }

    /// Chamfer (3-4) distance, in cells, of every cell from the nearest cell whose label
    /// `src` accepts (Borgefors 1986; within 8 % of the Euclidean distance).
    pub(super) fn chamfer(&self, src: impl Fn(Label) -> bool) -> Vec<f32> {
        self.chamfer_where(|k| src(self.lab[k]))
    }

    /// [`Raster::chamfer`] from the cells `src` accepts, by index. Each pass takes a row's
    /// steps from the row before first (independent per cell, so they vectorise), then its
    /// steps along the row; the minimum over the same candidates is the two-pass chamfer's.
    pub(super) fn chamfer_where(&self, src: impl Fn(usize) -> bool) -> Vec<f32> {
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
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use super::*;

    /// The labels of the random rasters (up to four of them); the first three are checked.
    const FEW: [Label; 4] = [Label::Out, Label::Cornea, Label::Sclera, Label::Iris];

    /// The flood fill that `Raster::all_components` replaces: components numbered by their
    /// first cell.
    fn flooded(r: &Raster) -> Components {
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
        Components {
            id: comp,
            sizes,
            labels,
        }
    }

    /// The two-pass 3-4 chamfer as Borgefors writes it, cell by cell.
    fn chamfer_cell_by_cell(r: &Raster, src: impl Fn(Label) -> bool) -> Vec<f32> {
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
            let lab: Vec<Label> = (0..nr * nz)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    FEW[(x % (2 + case as u64 % 3)) as usize]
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
                bits(r.chamfer(|l| l == Label::Cornea)),
                bits(chamfer_cell_by_cell(&r, |l| l == Label::Cornea)),
                "chamfer, case {case}"
            );
            // Contacts: a cell's window equals marking every cell's window around it.
            let u = Raster {
                lab: r
                    .lab
                    .iter()
                    .map(|&v| [Label::Wall, Label::Iris, Label::Lens, Label::Ciliary][v as usize])
                    .collect(),
                ..r
            };
            for d in 0..4usize {
                let mut want = vec![(false, false); u.lab.len()];
                for k in 0..u.lab.len() {
                    let (i, j) = ((k % nr) as isize, (k / nr) as isize);
                    let (lens, uvea) = (
                        u.lab[k] == Label::Lens,
                        matches!(u.lab[k], Label::Iris | Label::Ciliary),
                    );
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
            for &l in &FEW[..3] {
                let mut renum = HashMap::new();
                let mut sizes = Vec::new();
                let comp: Vec<u32> = (0..r.lab.len())
                    .map(|k| {
                        if r.lab[k] != l {
                            return u32::MAX;
                        }
                        let c = all.id[k];
                        *renum.entry(c).or_insert_with(|| {
                            sizes.push(all.sizes[c as usize]);
                            sizes.len() as u32 - 1
                        })
                    })
                    .collect();
                let got = r.components(l);
                assert_eq!(
                    (got.id, got.sizes),
                    (comp, sizes),
                    "case {case}, label {l:?}"
                );
            }
        }
    }
}
