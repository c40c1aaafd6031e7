//! The raster steps of the automatic initialisation on its reduced working copy of the image:
//! the reduction itself ([`Frame`]), connected components, the exact distance transform,
//! thresholds (Otsu, hysteresis, robust statistics), the background's fitted level, hole
//! filling, closing, and the shape statistics of a mask (centroid, principal axes).

use super::*;

/// A reduced, cropped copy of a full-resolution grid: work pixel `(r, c)` averages the
/// `f × f` block whose corner is `(r0 + r f, c0 + c f)`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Frame {
    pub(super) r0: usize,
    pub(super) c0: usize,
    pub(super) f: usize,
    pub(super) rows: usize,
    pub(super) cols: usize,
}

impl Frame {
    /// The whole `w × h` grid reduced by `f`.
    pub(super) fn whole(w: usize, h: usize, f: usize) -> Self {
        Self {
            r0: 0,
            c0: 0,
            f,
            rows: (h / f).max(1),
            cols: (w / f).max(1),
        }
    }

    pub(super) fn reduce(&self, g: &Grid2<f32>) -> Grid2<f32> {
        let (f, gr, gc) = (self.f, g.rows(), g.cols());
        Grid2::from_fn(self.rows, self.cols, |r, c| {
            let (mut s, mut n) = (0.0f32, 0u32);
            for rr in (self.r0 + r * f)..(self.r0 + (r + 1) * f).min(gr) {
                let row = g.row(rr);
                for v in &row[(self.c0 + c * f).min(gc)..(self.c0 + (c + 1) * f).min(gc)] {
                    s += *v;
                    n += 1;
                }
            }
            if n == 0 {
                0.0
            } else {
                s / n as f32
            }
        })
    }

    /// Full-resolution `(x, y)` of the work point `(x, y)` (pixel centres at integers).
    pub(super) fn to_full(self, x: f64, y: f64) -> [f64; 2] {
        let h = (self.f as f64 - 1.0) / 2.0;
        [
            self.c0 as f64 + x * self.f as f64 + h,
            self.r0 as f64 + y * self.f as f64 + h,
        ]
    }
}

/// Connected components of `mask` (8-connected when `eight`), as labels `1..=n` (0 outside)
/// and their sizes (index 0 unused).
pub(super) fn label(mask: &Grid2<bool>, eight: bool) -> (Grid2<u32>, Vec<usize>) {
    let (rows, cols) = mask.shape();
    let mut lab = Grid2::new(rows, cols, 0u32);
    let mut sizes = vec![0usize];
    let mut stack = Vec::new();
    for r0 in 0..rows {
        for c0 in 0..cols {
            if !mask[(r0, c0)] || lab[(r0, c0)] != 0 {
                continue;
            }
            let id = sizes.len() as u32;
            let mut n = 0usize;
            lab[(r0, c0)] = id;
            stack.push((r0, c0));
            while let Some((r, c)) = stack.pop() {
                n += 1;
                for dr in -1i64..=1 {
                    for dc in -1i64..=1 {
                        if (dr == 0 && dc == 0) || (!eight && dr != 0 && dc != 0) {
                            continue;
                        }
                        let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                        if rr < 0 || cc < 0 || rr >= rows as i64 || cc >= cols as i64 {
                            continue;
                        }
                        let (rr, cc) = (rr as usize, cc as usize);
                        if mask[(rr, cc)] && lab[(rr, cc)] == 0 {
                            lab[(rr, cc)] = id;
                            stack.push((rr, cc));
                        }
                    }
                }
            }
            sizes.push(n);
        }
    }
    (lab, sizes)
}

/// Exact Euclidean distance from every pixel to the nearest `true` pixel of `src` (Felzenszwalb
/// and Huttenlocher, "Distance transforms of sampled functions", Theory of Computing 2012,
/// the 1D lower-envelope pass along rows, then columns). No `true` pixel: all infinite.
pub(crate) fn distance_to(src: &Grid2<bool>) -> Grid2<f32> {
    use rayon::prelude::*;
    let (rows, cols) = src.shape();
    let big = 1e20f64;
    // The 1D pass over `f` into `out`, with its scratch (v: parabola sites, z: boundaries).
    fn pass(f: &[f64], out: &mut [f64], v: &mut Vec<usize>, z: &mut Vec<f64>) {
        let n = f.len();
        v.clear();
        v.resize(n, 0);
        z.clear();
        z.resize(n + 1, 0.0);
        let mut k = 0usize;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            loop {
                let p = v[k];
                let s =
                    ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0: q replaces the first parabola.
                    v[0] = q;
                    z[1] = f64::INFINITY;
                    break;
                }
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
                break;
            }
        }
        let mut k = 0usize;
        for (q, o) in out.iter_mut().enumerate() {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            *o = (q as f64 - p as f64).powi(2) + f[p];
        }
    }
    // Rows of `src`, then the columns as rows of the transpose: each pass reads and writes
    // contiguous memory, a row per task.
    let mut d = vec![0f64; rows * cols];
    d.par_chunks_mut(cols.max(1)).enumerate().for_each_init(
        || (Vec::new(), Vec::new(), Vec::new()),
        |(f, v, z), (r, out)| {
            f.clear();
            f.extend(src.row(r).iter().map(|&b| if b { 0.0 } else { big }));
            pass(f, out, v, z);
        },
    );
    // Columns eight at a time (a cache line of the row pass's output per row read).
    const BLOCK: usize = 8;
    let mut t = vec![0f64; rows * cols];
    t.par_chunks_mut((rows * BLOCK).max(1))
        .enumerate()
        .for_each_init(
            || (vec![Vec::new(); BLOCK], Vec::new(), Vec::new()),
            |(fs, v, z), (b, out)| {
                let c0 = b * BLOCK;
                let n = out.len() / rows.max(1);
                for f in fs.iter_mut().take(n) {
                    f.clear();
                }
                for r in 0..rows {
                    for (k, f) in fs.iter_mut().take(n).enumerate() {
                        f.push(d[r * cols + c0 + k]);
                    }
                }
                for (k, col) in out.chunks_mut(rows.max(1)).enumerate() {
                    pass(&fs[k], col, v, z);
                }
            },
        );
    let root = |v: f64| {
        if v >= big * 0.5 {
            f32::INFINITY
        } else {
            v.sqrt() as f32
        }
    };
    let mut out = Grid2::new(rows, cols, 0f32);
    out.as_mut_slice()
        .par_chunks_mut(cols.max(1))
        .enumerate()
        .for_each(|(r, row)| {
            for (c, o) in row.iter_mut().enumerate() {
                *o = root(t[c * rows + r]);
            }
        });
    out
}

/// Otsu's threshold of `values` over 256 bins of `[lo, hi]`.
pub(super) fn otsu(values: &[f32], lo: f32, hi: f32) -> f32 {
    let bins = 256usize;
    let w = ((hi - lo) / bins as f32).max(1e-6);
    let mut h = vec![0f64; bins];
    for &v in values {
        let b = (((v - lo) / w) as isize).clamp(0, bins as isize - 1) as usize;
        h[b] += 1.0;
    }
    let total: f64 = h.iter().sum();
    let sum: f64 = h.iter().enumerate().map(|(i, n)| i as f64 * n).sum();
    let (mut wb, mut sb, mut best, mut at) = (0.0, 0.0, -1.0, 0usize);
    for (i, n) in h.iter().enumerate() {
        wb += n;
        sb += i as f64 * n;
        let wf = total - wb;
        if wb == 0.0 || wf == 0.0 {
            continue;
        }
        let (mb, mf) = (sb / wb, (sum - sb) / wf);
        let between = wb * wf * (mb - mf).powi(2);
        if between > best {
            best = between;
            at = i;
        }
    }
    lo + (at as f32 + 1.0) * w
}

pub(super) fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let m = v.len() / 2;
    v.select_nth_unstable_by(m, f32::total_cmp);
    v[m]
}

/// The values of a border band of `g` (`t` pixels wide).
pub(super) fn border_values(g: &Grid2<f32>, t: usize) -> Vec<f32> {
    let (rows, cols) = g.shape();
    let mut out = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if r < t || c < t || r + t >= rows || c + t >= cols {
                out.push(g[(r, c)]);
            }
        }
    }
    out
}

/// A smooth level over a grid: `a + b x + c y + d (x² + y²)`, with `x`, `y` running over
/// `[-1, 1]` across it, so that a fit on a reduced copy holds for the full image.
#[derive(Clone, Copy, Debug)]
pub(super) struct Level(pub(super) [f64; 4]);

impl Level {
    pub(super) fn at(&self, x: f64, y: f64) -> f64 {
        let k = &self.0;
        k[0] + k[1] * x + k[2] * y + k[3] * (x * x + y * y)
    }
}

/// `(x, y)` of pixel `(r, c)` of a `rows × cols` grid, each over `[-1, 1]`.
pub(super) fn unit_xy(r: usize, c: usize, rows: usize, cols: usize) -> (f64, f64) {
    let (sx, sy) = (cols.max(2) as f64 - 1.0, rows.max(2) as f64 - 1.0);
    (2.0 * c as f64 / sx - 1.0, 2.0 * r as f64 / sy - 1.0)
}

/// The least-squares [`Level`] through the border band of `g` (`t` pixels wide): a plane, or
/// with `radial` a plane and a radial term, refitted once without the values more than three
/// robust deviations from the first fit (dust, attached tissue at the edge, darker or lighter
/// than the slide).
///
/// The radial term is a lens's vignette (light falling off as the squared distance from the
/// centre, the leading term of the cos⁴ law); it is fitted over the whole photograph, where
/// the border band surrounds the slide. Over a crop of it the level is a plane: a plane, not a
/// general quadratic, which extrapolated from the border to the slide runs away.
pub(super) fn fit_level(g: &Grid2<f32>, t: usize, radial: bool) -> Level {
    let (rows, cols) = g.shape();
    let n = if radial { 4 } else { 3 };
    let mut pts = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if r < t || c < t || r + t >= rows || c + t >= cols {
                let (x, y) = unit_xy(r, c, rows, cols);
                pts.push(([1.0, x, y, x * x + y * y], f64::from(g[(r, c)])));
            }
        }
    }
    let fit = |pts: &[([f64; 4], f64)]| -> Option<Level> {
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut b = nalgebra::DVector::<f64>::zeros(n);
        for (p, v) in pts {
            for i in 0..n {
                b[i] += p[i] * v;
                for j in 0..n {
                    a[(i, j)] += p[i] * p[j];
                }
            }
        }
        a.cholesky().map(|ch| {
            let x = ch.solve(&b);
            let mut k = [0.0; 4];
            k[..n].copy_from_slice(x.as_slice());
            Level(k)
        })
    };
    let eval = |k: &Level, p: &[f64; 4]| k.at(p[1], p[2]);
    let Some(k1) = fit(&pts) else {
        return Level([0.0; 4]);
    };
    let mut res: Vec<f32> = pts
        .iter()
        .map(|(p, v)| (v - eval(&k1, p)).abs() as f32)
        .collect();
    let cut = 3.0 * 1.4826 * f64::from(median(&mut res)) + 1e-6;
    let kept: Vec<_> = pts
        .iter()
        .copied()
        .filter(|(p, v)| (v - eval(&k1, p)).abs() <= cut)
        .collect();
    fit(&kept).unwrap_or(k1)
}

/// The background level of `g` over it, a plane fitted to its border band ([`fit_level`]).
pub(super) fn background_surface(g: &Grid2<f32>, t: usize) -> Grid2<f32> {
    let (rows, cols) = g.shape();
    let k = fit_level(g, t, false);
    Grid2::from_fn(rows, cols, |r, c| {
        let (x, y) = unit_xy(r, c, rows, cols);
        k.at(x, y) as f32
    })
}

/// The pixels of `g` above `low` that are connected (8-neighbours) to a pixel above `high`.
pub(super) fn hysteresis(g: &Grid2<f32>, low: f32, high: f32) -> Grid2<bool> {
    let (lab, sizes) = label(&g.map(|&v| v > low), true);
    let mut strong = vec![false; sizes.len()];
    for (l, v) in lab.as_slice().iter().zip(g.as_slice()) {
        if *v > high {
            strong[*l as usize] = true;
        }
    }
    strong[0] = false;
    lab.map(|&l| strong[l as usize])
}

/// Median and robust standard deviation (1.4826 × MAD) of `v`.
pub(super) fn robust_stats(mut v: Vec<f32>) -> (f32, f32) {
    let m = median(&mut v);
    let mut dev: Vec<f32> = v.iter().map(|x| (x - m).abs()).collect();
    (m, 1.4826 * median(&mut dev))
}

/// `mask` with every `false` region that does not touch the grid's border set `true`.
pub(super) fn fill_holes(mask: &Grid2<bool>) -> Grid2<bool> {
    let (lab, _) = label(&mask.map(|m| !m), false);
    let (rows, cols) = mask.shape();
    let mut outside = std::collections::HashSet::new();
    for r in 0..rows {
        for c in [0, cols - 1] {
            outside.insert(lab[(r, c)]);
        }
    }
    for c in 0..cols {
        for r in [0, rows - 1] {
            outside.insert(lab[(r, c)]);
        }
    }
    Grid2::from_fn(rows, cols, |r, c| {
        mask[(r, c)] || !outside.contains(&lab[(r, c)])
    })
}

/// Morphological closing of `mask` by a disc of `radius` pixels (exact, by distances).
pub(super) fn close(mask: &Grid2<bool>, radius: f32) -> Grid2<bool> {
    if radius <= 0.0 {
        return mask.clone();
    }
    let dil = distance_to(mask).map(|&d| d <= radius);
    distance_to(&dil.map(|m| !m)).map(|&d| d > radius)
}

/// Polygons (full-resolution pixels) of the `true` region of `mask`, holes left out,
/// simplified to `tolerance` work pixels, components below `min_area` work pixels dropped.
pub(super) fn polygons(mask: &Grid2<bool>, frame: &Frame, min_area: f64) -> Vec<Vec<[f64; 2]>> {
    let phi = mask.map(|&m| if m { -1.0f32 } else { 1.0 });
    zero_contours(&phi)
        .into_iter()
        .filter(|c| !c.hole && c.signed_area().abs() >= min_area)
        .map(|c| {
            simplify(&c.points, 0.4)
                .iter()
                .map(|p| frame.to_full(p.x, p.y))
                .collect()
        })
        .collect()
}

/// The largest component of `mask` (8-connected), as a mask, with its size.
pub(super) fn largest(mask: &Grid2<bool>) -> (Grid2<bool>, usize) {
    let (lab, sizes) = label(mask, true);
    let best = (1..sizes.len()).max_by_key(|&i| sizes[i]).unwrap_or(0);
    let n = sizes.get(best).copied().unwrap_or(0);
    (lab.map(|&l| best != 0 && l as usize == best), n)
}

pub(super) fn centroid(mask: &Grid2<bool>) -> Option<(f64, f64)> {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for r in 0..mask.rows() {
        for c in 0..mask.cols() {
            if mask[(r, c)] {
                sx += c as f64;
                sy += r as f64;
                n += 1.0;
            }
        }
    }
    (n > 0.0).then(|| (sx / n, sy / n))
}

/// Principal axes of `mask`'s pixels: (major, minor) unit vectors `(x, y)`.
pub(super) fn principal_axes(mask: &Grid2<bool>, (cx, cy): (f64, f64)) -> ([f64; 2], [f64; 2]) {
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for r in 0..mask.rows() {
        for c in 0..mask.cols() {
            if mask[(r, c)] {
                let (dx, dy) = (c as f64 - cx, r as f64 - cy);
                sxx += dx * dx;
                sxy += dx * dy;
                syy += dy * dy;
            }
        }
    }
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    ([th.cos(), th.sin()], [-th.sin(), th.cos()])
}

/// Mean and standard deviation of `g` over `mask`.
pub(super) fn mean_sd(g: &Grid2<f32>, mask: &Grid2<bool>) -> (f64, f64, usize) {
    let (mut s, mut s2, mut n) = (0.0f64, 0.0f64, 0usize);
    for (v, m) in g.as_slice().iter().zip(mask.as_slice()) {
        if *m {
            s += *v as f64;
            s2 += (*v as f64).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        return (0.0, 0.0, 0);
    }
    let m = s / n as f64;
    (m, (s2 / n as f64 - m * m).max(0.0).sqrt(), n)
}
