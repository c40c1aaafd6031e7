//! Moving a region between the levels of the edge pyramid for coarse-to-fine evolution: the
//! box-downsampled initial mask (and its frame alone, for the border-leak test) and the
//! bilinearly upsampled sign of φ.

use eyeforge_core::Grid2;
use rayon::prelude::*;

use crate::edge::EdgePyramid;

/// The fine rows (or columns) `[i f, (i + 1) f)` that coarse cell `i` of `cn` covers, the last
/// one also the remainder up to `n`.
fn cell_span(i: usize, f: usize, n: usize, cn: usize) -> (usize, usize) {
    (i * f, if i + 1 == cn { n } else { ((i + 1) * f).min(n) })
}

/// `init` at pyramid level `k`: a coarse pixel is inside when at least half of the
/// full-resolution pixels it covers are; when that leaves nothing inside, when any is. Also
/// returns whether the majority rule was used.
pub(super) fn downsample_mask(
    init: &Grid2<bool>,
    edges: &EdgePyramid,
    k: usize,
) -> (Grid2<bool>, bool) {
    if k == 0 {
        return (init.clone(), true);
    }
    let (rows, cols) = init.shape();
    let (cr, cc) = edges.level(k).shape();
    let f = 1usize << k;
    // Coarse cell (i, j) covers fine rows and columns [i f, (i + 1) f), the last ones also
    // the remainder; counted row by row in parallel.
    let span = |i: usize, n: usize, cn: usize| cell_span(i, f, n, cn);
    // Per coarse row: the inside pixels of each fine column over the rows it covers, summed
    // over each coarse cell's columns; a cell is inside when the rule `inside(count, area)` says.
    let classify = |inside: &(dyn Fn(u32, u32) -> bool + Sync)| {
        let mut out = Grid2::new(cr, cc, false);
        let any = out
            .as_mut_slice()
            .par_chunks_mut(cc)
            .enumerate()
            .map_init(Vec::new, |col: &mut Vec<u32>, (i, o)| {
                let (r0, r1) = span(i, rows, cr);
                col.clear();
                col.resize(cols, 0);
                for r in r0..r1 {
                    for (s, &v) in col.iter_mut().zip(init.row(r)) {
                        *s += u32::from(v);
                    }
                }
                let mut any = false;
                for (j, o) in o.iter_mut().enumerate() {
                    let (c0, c1) = span(j, cols, cc);
                    let count: u32 = col[c0..c1].iter().sum();
                    *o = inside(count, ((r1 - r0) * (c1 - c0)) as u32);
                    any |= *o;
                }
                any
            })
            .reduce(|| false, |a, b| a | b);
        (out, any)
    };
    let (major, any) = classify(&|count, area| 2 * count >= area && count > 0);
    if any {
        (major, true)
    } else {
        (classify(&|count, _| count > 0).0, false)
    }
}

/// The initial region on the frame of a level: the only pixels the border-leak test reads.
pub(super) struct Frame {
    pub(super) top: Vec<bool>,
    pub(super) bottom: Vec<bool>,
    pub(super) left: Vec<bool>,
    pub(super) right: Vec<bool>,
}

impl Frame {
    pub(super) fn of(mask: &Grid2<bool>) -> Self {
        let (rows, cols) = mask.shape();
        Self {
            top: mask.row(0).to_vec(),
            bottom: mask.row(rows - 1).to_vec(),
            left: (0..rows).map(|r| mask[(r, 0)]).collect(),
            right: (0..rows).map(|r| mask[(r, cols - 1)]).collect(),
        }
    }
}

/// The frame of [`downsample_mask`]`(init, edges, k)` when it uses the majority rule, from the
/// full-resolution pixels under the frame cells only.
pub(super) fn downsample_frame(init: &Grid2<bool>, edges: &EdgePyramid, k: usize) -> Frame {
    let (rows, cols) = init.shape();
    let (cr, cc) = edges.level(k).shape();
    let f = 1usize << k;
    let cell = |i: usize, j: usize| {
        let (r0, r1) = cell_span(i, f, rows, cr);
        let (c0, c1) = cell_span(j, f, cols, cc);
        let count: usize = (r0..r1)
            .map(|r| init.row(r)[c0..c1].iter().filter(|&&v| v).count())
            .sum();
        2 * count >= (r1 - r0) * (c1 - c0) && count > 0
    };
    Frame {
        top: (0..cc).map(|j| cell(0, j)).collect(),
        bottom: (0..cc).map(|j| cell(cr - 1, j)).collect(),
        left: (0..cr).map(|i| cell(i, 0)).collect(),
        right: (0..cr).map(|i| cell(i, cc - 1)).collect(),
    }
}

/// The region φ < 0 of a level, bilinearly upsampled by 2^`factor_log2` to `shape`.
pub(super) fn upsample_sign(
    phi: &Grid2<f32>,
    shape: (usize, usize),
    factor_log2: usize,
) -> Grid2<bool> {
    let (cr, cc) = phi.shape();
    let f = (1usize << factor_log2) as f32;
    // Column weights are the same on every row: tabulate them once.
    let xs: Vec<(usize, usize, f32)> = (0..shape.1)
        .map(|c| {
            let x = ((c as f32 + 0.5) / f - 0.5).clamp(0.0, (cc - 1) as f32);
            let x0 = (x.floor() as usize).min(cc - 1);
            (x0, (x0 + 1).min(cc - 1), x - x0 as f32)
        })
        .collect();
    let mut out = Grid2::new(shape.0, shape.1, false);
    out.as_mut_slice()
        .par_chunks_mut(shape.1.max(1))
        .enumerate()
        .for_each_init(Vec::new, |v: &mut Vec<f32>, (r, row)| {
            let y = ((r as f32 + 0.5) / f - 0.5).clamp(0.0, (cr - 1) as f32);
            let y0 = (y.floor() as usize).min(cr - 1);
            let y1 = (y0 + 1).min(cr - 1);
            let wy = y - y0 as f32;
            // Interpolate between the two coarse rows first, then along the row.
            v.clear();
            v.extend(
                phi.row(y0)
                    .iter()
                    .zip(phi.row(y1))
                    .map(|(a, b)| a * (1.0 - wy) + b * wy),
            );
            for (o, &(x0, x1, wx)) in row.iter_mut().zip(&xs) {
                *o = v[x0] * (1.0 - wx) + v[x1] * wx < 0.0;
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Padding;

    /// The frame computed alone equals the frame of the whole downsampled mask, at every level
    /// below one that used the majority rule.
    #[test]
    fn downsampled_frame_equals_the_frame_of_the_downsampled_mask() {
        for (rows, cols) in [(37, 45), (64, 64), (50, 29)] {
            let init = Grid2::from_fn(rows, cols, |r, c| {
                (r as f64 - 0.3 * rows as f64).abs() + (c as f64 - 0.2 * cols as f64).abs()
                    < 0.6 * rows as f64
            });
            let img = Grid2::new(rows, cols, 1.0f32);
            let pyr = EdgePyramid::new(&img, 1.0, 3, Padding::Replicate);
            let (_, top_major) = downsample_mask(&init, &pyr, pyr.levels() - 1);
            assert!(top_major);
            for k in 1..pyr.levels() {
                let (m, major) = downsample_mask(&init, &pyr, k);
                assert!(major, "level {k}");
                let (a, b) = (Frame::of(&m), downsample_frame(&init, &pyr, k));
                assert_eq!(a.top, b.top, "{rows}×{cols} level {k}");
                assert_eq!(a.bottom, b.bottom);
                assert_eq!(a.left, b.left);
                assert_eq!(a.right, b.right);
                assert!(
                    a.top.iter().chain(&a.left).any(|&v| v),
                    "the region reaches the frame"
                );
            }
        }
    }
}
