//! Step 4 of the [module doc](super): **chains**. The boundary between two labels (the axis
//! counting as a label) is traced on the cell edges as chains between junctions (grid vertices
//! where three or more labels meet, which includes every point where a boundary reaches the
//! axis). Diagonal (checkerboard) contacts are removed first, in favour of the higher-priority
//! label, so every region is a simple polygon.

use eyeforge_core::Vector2;

use super::raster::{is_void, label_name, rank, Label, Raster};
use crate::ModelError;

/// Passes of [`Raster::fix_diagonals`]: a relabelled cell can make a diagonal contact next to
/// it, which the next pass removes; a few dozen settle any raster.
const DIAGONAL_PASSES: usize = 50;

/// Rounds of diagonal removal and cleaning in [`settle`]: each can undo a little of the other.
const SETTLE_ROUNDS: usize = 8;

/// Cleans the split raster again and removes its diagonal-only contacts (see the module doc).
pub(super) fn settle(r: &mut Raster) {
    // Removing a diagonal-only contact relabels a cell, which can cut a cell of another label
    // off as an island (a closed boundary the tracer rejects): clean again until no fragment
    // is left, and end on cells without diagonal-only contacts.
    r.clean();
    for _ in 0..SETTLE_ROUNDS {
        r.fix_diagonals();
        if r.clean() == 0 {
            break;
        }
    }
}

/// A boundary chain on the raster's grid vertices.
#[derive(Clone, Debug)]
pub(super) struct RawChain {
    /// Grid vertices `(i, j)` from one junction to the other (or round a loop).
    pub verts: Vec<(usize, usize)>,
    /// The label on the left, walking from the first vertex to the last.
    pub left: Label,
    /// The label on the right.
    pub right: Label,
}

/// Steps in `i` and `j` of the four directions (0 up, 1 right, 2 down, 3 left).
const DI: [isize; 4] = [0, 1, 0, -1];
const DJ: [isize; 4] = [1, 0, -1, 0];

/// The labels `(left, right)` of the edge from vertex `(i, j)` in direction `dir`.
fn edge_labels(r: &Raster, i: usize, j: usize, dir: usize) -> (Label, Label) {
    let (i, j) = (i as isize, j as isize);
    match dir {
        0 => (r.get(i - 1, j), r.get(i, j)),
        1 => (r.get(i, j), r.get(i, j - 1)),
        2 => (r.get(i, j - 1), r.get(i - 1, j - 1)),
        _ => (r.get(i - 1, j - 1), r.get(i - 1, j)),
    }
}

/// Whether two labels make a boundary (two voids do not).
fn is_edge(l: (Label, Label)) -> bool {
    l.0 != l.1 && !(is_void(l.0) && is_void(l.1))
}

/// The index of an edge in the `visited` flags.
fn edge_id(nr: usize, i: usize, j: usize, dir: usize) -> usize {
    let v = |i: usize, j: usize| j * (nr + 1) + i;
    match dir {
        0 => 2 * v(i, j),
        1 => 2 * v(i, j) + 1,
        2 => 2 * v(i, j - 1),
        _ => 2 * v(i - 1, j) + 1,
    }
}

/// Whether three or more labels meet at vertex `(i, j)`.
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

/// Traces one chain from `start` in direction `dir` to the next junction (or, with
/// `loop_ok`, back round to `start`), marking its edges `visited`.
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

/// The boundary chains of the settled raster (see the module doc); a tissue that lies
/// entirely inside another (a hole) is an [`ModelError::Assembly`] error.
pub(super) fn trace_chains(r: &Raster) -> Result<Vec<RawChain>, ModelError> {
    let (nr, nz) = (r.nr, r.nz);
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
    Ok(raw)
}

impl Raster {
    /// Removes diagonal-only contacts of a label at a grid vertex (see the module doc).
    fn fix_diagonals(&mut self) {
        let nr = self.nr;
        for _ in 0..DIAGONAL_PASSES {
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
}
