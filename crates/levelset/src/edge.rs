//! Production edge indicator g (Li et al. 2010, Eq. (23)) in `f32` and its coarse-to-fine pyramid.

use eyeforge_core::Grid2;
use rayon::prelude::*;

use crate::params::Padding;

/// The edge indicator g of Li et al. 2010, Eq. (23), and its gradient (v_x, v_y) = ∇g, in `f32`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeMap {
    /// g = 1 / (1 + |∇(G_σ * I)|²), in (0, 1].
    pub g: Grid2<f32>,
    /// An explicit `(∂g/∂x, ∂g/∂y)` (along columns, along rows), or `None` (what
    /// [`edge_indicator`] makes): ∇g is then [`gradient`] of g, which the level-set kernel
    /// recomputes on the fly, so only g is stored and streamed from memory.
    pub grad: Option<(Grid2<f32>, Grid2<f32>)>,
}

impl EdgeMap {
    /// `(rows, cols)` of the maps.
    pub fn shape(&self) -> (usize, usize) {
        self.g.shape()
    }

    /// `(v_x, v_y)` = ∇g: the explicit one, or [`gradient`] of g computed now.
    pub fn gradient(&self) -> (Grid2<f32>, Grid2<f32>) {
        match &self.grad {
            Some((vx, vy)) => (vx.clone(), vy.clone()),
            None => gradient(&self.g),
        }
    }
}

/// Maps the index `i` (possibly outside `0..n`) into `0..n` according to `padding`;
/// `None` for [`Padding::Zero`] outside the grid. `n` must be positive.
pub(crate) fn pad_index(i: isize, n: usize, padding: Padding) -> Option<usize> {
    let n_i = n as isize;
    if (0..n_i).contains(&i) {
        return Some(i as usize);
    }
    match padding {
        Padding::Zero => None,
        Padding::Replicate => Some(i.clamp(0, n_i - 1) as usize),
        Padding::Reflect => Some(reflect101(i, n)),
    }
}

/// Mirror about the end samples without repeating them (`cb|abc|ba`), for any `i`.
pub(crate) fn reflect101(i: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let m = i.rem_euclid(period);
    (if m < n as isize { m } else { period - m }) as usize
}

/// Normalised 1D Gaussian taps exp(−x²/(2σ²)), x = −R..R with R = ⌈3σ⌉ (capped at `max_radius`).
/// σ ≤ 0 or non-finite gives the identity kernel `[1]`.
pub fn gaussian_taps(sigma: f32, max_radius: usize) -> Vec<f32> {
    if !(sigma.is_finite() && sigma > 0.0) {
        return vec![1.0];
    }
    let r = ((3.0 * sigma as f64).ceil() as usize).min(max_radius);
    let s2 = 2.0 * (sigma as f64) * (sigma as f64);
    let w: Vec<f64> = (-(r as isize)..=r as isize)
        .map(|x| (-((x * x) as f64) / s2).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|v| (v / sum) as f32).collect()
}

/// Separable Gaussian smoothing G_σ * I with the given border `padding` (rows in parallel).
pub fn gaussian_smooth(image: &Grid2<f32>, sigma: f32, padding: Padding) -> Grid2<f32> {
    let (rows, cols) = image.shape();
    if rows == 0 || cols == 0 {
        return image.clone();
    }
    // A radius beyond the image size adds nothing but cost (all taps hit padding).
    let taps = gaussian_taps(sigma, rows.max(cols) + 1);
    if taps.len() == 1 {
        return image.clone();
    }
    let r = taps.len() / 2;
    // Horizontal pass.
    let mut tmp = Grid2::new(rows, cols, 0.0f32);
    tmp.as_mut_slice()
        .par_chunks_mut(cols)
        .enumerate()
        .for_each_init(
            || vec![0.0f32; cols + 2 * r],
            |buf, (row, out)| {
                let src = image.row(row);
                for (k, b) in buf.iter_mut().enumerate() {
                    let i = k as isize - r as isize;
                    *b = pad_index(i, cols, padding).map_or(0.0, |i| src[i]);
                }
                // Tap by tap across the row (vectorizes along the columns); each output still
                // sums its products in tap order.
                out.fill(0.0);
                for (k, &w) in taps.iter().enumerate() {
                    for (o, &b) in out.iter_mut().zip(&buf[k..k + cols]) {
                        *o += w * b;
                    }
                }
            },
        );
    // Vertical pass, VROWS output rows at a time: each row of `tmp` is loaded once per block
    // (column chunk by column chunk, from L1) for all the outputs it reaches. Every output still
    // adds its taps in order (rows of `tmp` are visited in increasing order).
    const VROWS: usize = 4;
    const VCOLS: usize = 512;
    let mut out = Grid2::new(rows, cols, 0.0f32);
    out.as_mut_slice()
        .par_chunks_mut(VROWS * cols)
        .enumerate()
        .for_each_init(
            || vec![0.0f32; VROWS * VCOLS],
            |acc, (blk, o)| {
                let o0 = blk * VROWS;
                let n = o.len() / cols;
                if o0 < r || o0 + n + r > rows {
                    // Near the top or bottom: taps go through the padding, row by row.
                    for (b, o) in o.chunks_mut(cols).enumerate() {
                        for (k, &w) in taps.iter().enumerate() {
                            let i = (o0 + b) as isize + k as isize - r as isize;
                            if let Some(i) = pad_index(i, rows, padding) {
                                for (a, s) in o.iter_mut().zip(tmp.row(i)) {
                                    *a += w * s;
                                }
                            }
                        }
                    }
                    return;
                }
                let mut c0 = 0;
                while c0 < cols {
                    let cw = VCOLS.min(cols - c0);
                    acc.fill(0.0);
                    for i in o0 - r..o0 + n + r {
                        let src = &tmp.row(i)[c0..c0 + cw];
                        for (b, a) in acc.chunks_mut(VCOLS).take(n).enumerate() {
                            // Tap k of output row o0 + b reads row o0 + b + k − r.
                            let Some(k) = (i + r).checked_sub(o0 + b) else {
                                continue;
                            };
                            if let Some(&w) = taps.get(k) {
                                for (a, s) in a[..cw].iter_mut().zip(src) {
                                    *a += w * s;
                                }
                            }
                        }
                    }
                    for (b, row) in o.chunks_mut(cols).enumerate() {
                        row[c0..c0 + cw].copy_from_slice(&acc[b * VCOLS..b * VCOLS + cw]);
                    }
                    c0 += cw;
                }
            },
        );
    out
}

/// Image gradient, MATLAB `gradient` style: central differences inside, one-sided at the
/// border, zero along a dimension of length 1. Returns (∂/∂x, ∂/∂y).
pub fn gradient(f: &Grid2<f32>) -> (Grid2<f32>, Grid2<f32>) {
    let (rows, cols) = f.shape();
    let mut gx = Grid2::new(rows, cols, 0.0f32);
    let mut gy = Grid2::new(rows, cols, 0.0f32);
    if rows == 0 || cols == 0 {
        return (gx, gy);
    }
    gx.as_mut_slice()
        .par_chunks_mut(cols)
        .zip(gy.as_mut_slice().par_chunks_mut(cols))
        .enumerate()
        .for_each(|(r, (ox, oy))| {
            let s = f.row(r);
            if cols > 1 {
                ox[0] = s[1] - s[0];
                ox[cols - 1] = s[cols - 1] - s[cols - 2];
                for c in 1..cols - 1 {
                    ox[c] = 0.5 * (s[c + 1] - s[c - 1]);
                }
            }
            if rows > 1 {
                let (a, b, h) = if r == 0 {
                    (f.row(0), f.row(1), 1.0)
                } else if r == rows - 1 {
                    (f.row(rows - 2), f.row(rows - 1), 1.0)
                } else {
                    (f.row(r - 1), f.row(r + 1), 0.5)
                };
                for ((o, &p), &q) in oy.iter_mut().zip(a).zip(b) {
                    *o = h * (q - p);
                }
            }
        });
    (gx, gy)
}

/// g = 1/(1 + |∇f|²) with ∇ as in [`gradient`], row by row without materialising ∇f
/// (bit for bit the same values as computing [`gradient`] first).
fn indicator_of(f: &Grid2<f32>) -> Grid2<f32> {
    let (rows, cols) = f.shape();
    let mut g = Grid2::new(rows, cols, 0.0f32);
    if rows == 0 || cols == 0 {
        return g;
    }
    g.as_mut_slice()
        .par_chunks_mut(cols)
        .enumerate()
        .for_each_init(Vec::new, |gx: &mut Vec<f32>, (r, out)| {
            let s = f.row(r);
            gx.clear();
            gx.resize(cols, 0.0);
            if cols > 1 {
                gx[0] = s[1] - s[0];
                gx[cols - 1] = s[cols - 1] - s[cols - 2];
                for c in 1..cols - 1 {
                    gx[c] = 0.5 * (s[c + 1] - s[c - 1]);
                }
            }
            let (a, b, h) = if rows == 1 {
                (s, s, 0.0)
            } else if r == 0 {
                (f.row(0), f.row(1), 1.0)
            } else if r == rows - 1 {
                (f.row(rows - 2), f.row(rows - 1), 1.0)
            } else {
                (f.row(r - 1), f.row(r + 1), 0.5)
            };
            for (((o, &x), &p), &q) in out.iter_mut().zip(gx.iter()).zip(a).zip(b) {
                let y = h * (q - p);
                *o = 1.0 / (1.0 + (x * x + y * y));
            }
        });
    g
}

/// Production edge indicator g = 1/(1 + |∇(G_σ * I)|²), Li et al. 2010, Eq. (23); its
/// gradient (v_x, v_y) = ∇g is [`gradient`] of g (`grad: None`, recomputed where needed).
///
/// G_σ is a separable Gaussian of radius ⌈3σ⌉ applied with `padding` at the border; ∇ is
/// [`gradient`] (central differences, one-sided at the border). σ ≤ 0 or non-finite means no
/// smoothing. `image` is in its raw units: g depends on the absolute intensity scale (the demos
/// use 0..255). Rows are processed in parallel with rayon; the result does not depend on the
/// number of threads.
pub fn edge_indicator(image: &Grid2<f32>, sigma: f32, padding: Padding) -> EdgeMap {
    let smooth = gaussian_smooth(image, sigma, padding);
    EdgeMap {
        g: indicator_of(&smooth),
        grad: None,
    }
}

/// Halves each dimension (rounding up) by averaging 2×2 blocks; blocks cut by the border
/// average the pixels they hold.
pub(crate) fn box_half(image: &Grid2<f32>) -> Grid2<f32> {
    let (rows, cols) = image.shape();
    let (hr, hc) = (rows.div_ceil(2), cols.div_ceil(2));
    let mut out = Grid2::new(hr, hc, 0.0f32);
    if hr == 0 || hc == 0 {
        return out;
    }
    // Output rows in parallel; each sum adds its pixels row by row, left to right.
    out.as_mut_slice()
        .par_chunks_mut(hc)
        .enumerate()
        .for_each(|(r, o)| {
            let a = image.row(2 * r);
            let b = (2 * r + 1 < rows).then(|| image.row(2 * r + 1));
            for (c, o) in o.iter_mut().enumerate() {
                let c1 = (2 * c + 1 < cols).then_some(2 * c + 1);
                let mut sum = a[2 * c];
                let mut n = 1.0f32;
                if let Some(c1) = c1 {
                    sum += a[c1];
                    n += 1.0;
                }
                if let Some(b) = b {
                    sum += b[2 * c];
                    n += 1.0;
                    if let Some(c1) = c1 {
                        sum += b[c1];
                        n += 1.0;
                    }
                }
                *o = sum / n;
            }
        });
    out
}

/// Smallest side a coarse pyramid level may have; coarser levels are not built.
pub const MIN_LEVEL_SIDE: usize = 8;

/// Edge maps for a coarse-to-fine pyramid: level 0 is the full resolution; level k is the image
/// box-averaged by 2^k (2×2 averaging repeated k times, sizes rounded up) with σ scaled by 2^−k,
/// so that the smoothing is the same in full-resolution pixels.
#[derive(Clone, Debug)]
pub struct EdgePyramid {
    levels: Vec<EdgeMap>,
}

impl EdgePyramid {
    /// Builds level 0 and up to `coarse_levels` coarser levels (so `coarse_levels = 0` is just the
    /// full-resolution map, and [`ProductionParams::coarse_to_fine`](crate::ProductionParams)
    /// can be passed directly). A coarse level is only built while both of its sides stay at
    /// least [`MIN_LEVEL_SIDE`] pixels, so [`levels`](Self::levels) may be smaller than
    /// `coarse_levels + 1`.
    pub fn new(image: &Grid2<f32>, sigma: f32, coarse_levels: usize, padding: Padding) -> Self {
        let mut levels = vec![edge_indicator(image, sigma, padding)];
        let mut img: Option<Grid2<f32>> = None;
        let mut s = sigma;
        for _ in 0..coarse_levels {
            let src = img.as_ref().unwrap_or(image);
            let (r, c) = src.shape();
            if r.div_ceil(2) < MIN_LEVEL_SIDE || c.div_ceil(2) < MIN_LEVEL_SIDE {
                break;
            }
            let img = img.insert(box_half(src));
            s *= 0.5;
            levels.push(edge_indicator(img, s, padding));
        }
        Self { levels }
    }

    /// A pyramid of one level made from an existing edge map.
    pub fn from_edge_map(map: EdgeMap) -> Self {
        Self { levels: vec![map] }
    }

    /// Level `k` (0 = full resolution); `k` beyond the coarsest level gives the coarsest level
    /// (see [`get`](Self::get) for a checked access).
    pub fn level(&self, k: usize) -> &EdgeMap {
        &self.levels[k.min(self.levels.len() - 1)]
    }

    /// Level `k`, or `None` when the pyramid has no such level.
    pub fn get(&self, k: usize) -> Option<&EdgeMap> {
        self.levels.get(k)
    }

    /// Number of levels, at least 1 (level 0).
    pub fn levels(&self) -> usize {
        self.levels.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fused_indicator_equals_gradient_then_g() {
        for (rows, cols) in [(1, 1), (1, 7), (6, 1), (2, 2), (23, 31)] {
            let f = Grid2::from_fn(rows, cols, |r, c| {
                ((r * 37 + c * 11) % 17) as f32 * 7.3 - 20.0
            });
            let (ix, iy) = gradient(&f);
            let g = indicator_of(&f);
            for ((g, x), y) in g.as_slice().iter().zip(ix.as_slice()).zip(iy.as_slice()) {
                assert_eq!(g.to_bits(), (1.0 / (1.0 + (x * x + y * y))).to_bits());
            }
        }
    }

    #[test]
    fn reflect_and_replicate() {
        assert_eq!(reflect101(-1, 4), 1);
        assert_eq!(reflect101(-2, 4), 2);
        assert_eq!(reflect101(4, 4), 2);
        assert_eq!(reflect101(5, 4), 1);
        assert_eq!(reflect101(-100, 4), reflect101(-100 + 6, 4));
        assert_eq!(pad_index(-3, 4, Padding::Replicate), Some(0));
        assert_eq!(pad_index(7, 4, Padding::Zero), None);
    }

    #[test]
    fn smoothing_preserves_constants_with_replicate() {
        let img = Grid2::new(20, 13, 7.0f32);
        for pad in [Padding::Replicate, Padding::Reflect] {
            let s = gaussian_smooth(&img, 2.0, pad);
            assert!(s.as_slice().iter().all(|v| (v - 7.0).abs() < 1e-4));
            let e = edge_indicator(&img, 2.0, pad);
            assert!(e.g.as_slice().iter().all(|&v| (v - 1.0).abs() < 1e-6));
        }
        let z = gaussian_smooth(&img, 2.0, Padding::Zero);
        assert!(z[(0, 0)] < 4.0);
    }

    /// The definitions the fast code must match bit for bit: each 2×2 block averaged in row
    /// order; each smoothed sample summed tap by tap, horizontal pass first.
    #[test]
    fn box_half_and_smoothing_equal_their_definitions() {
        for (rows, cols) in [(1, 1), (1, 6), (5, 1), (7, 9), (16, 33), (21, 1030)] {
            let img = Grid2::from_fn(rows, cols, |r, c| {
                ((r * 53 + c * 29) % 23) as f32 * 3.1 - 9.0
            });
            let half = box_half(&img);
            assert_eq!(half.shape(), (rows.div_ceil(2), cols.div_ceil(2)));
            for r in 0..half.shape().0 {
                for c in 0..half.shape().1 {
                    let (mut sum, mut n) = (0.0f32, 0.0f32);
                    for rr in 2 * r..(2 * r + 2).min(rows) {
                        for cc in 2 * c..(2 * c + 2).min(cols) {
                            sum += img[(rr, cc)];
                            n += 1.0;
                        }
                    }
                    assert_eq!(half[(r, c)].to_bits(), (sum / n).to_bits(), "{rows}×{cols}");
                }
            }
            for pad in [Padding::Zero, Padding::Replicate, Padding::Reflect] {
                let taps = gaussian_taps(1.3, rows.max(cols) + 1);
                let rad = (taps.len() / 2) as isize;
                let at = |r: usize, c: isize| pad_index(c, cols, pad).map_or(0.0, |c| img[(r, c)]);
                let h = Grid2::from_fn(rows, cols, |r, c| {
                    let mut s = 0.0f32;
                    for (k, w) in taps.iter().enumerate() {
                        s += w * at(r, c as isize + k as isize - rad);
                    }
                    s
                });
                let want = Grid2::from_fn(rows, cols, |r, c| {
                    let mut s = 0.0f32;
                    for (k, w) in taps.iter().enumerate() {
                        if let Some(i) = pad_index(r as isize + k as isize - rad, rows, pad) {
                            s += w * h[(i, c)];
                        }
                    }
                    s
                });
                let got = gaussian_smooth(&img, 1.3, pad);
                for (a, b) in got.as_slice().iter().zip(want.as_slice()) {
                    assert_eq!(a.to_bits(), b.to_bits(), "{rows}×{cols} {pad:?}");
                }
            }
        }
    }

    #[test]
    fn pyramid_sizes() {
        let img = Grid2::new(100, 37, 1.0f32);
        let p = EdgePyramid::new(&img, 1.0, 5, Padding::Replicate);
        assert_eq!(p.levels(), 3);
        assert_eq!(p.level(1).shape(), (50, 19));
        assert_eq!(p.level(2).shape(), (25, 10));
    }
}
