//! Reference mode: Chunming Li's MATLAB `DRLSE_v0` (`drlse_edge.m`, `demo_1.m`, `demo_2.m`)
//! transcribed operation by operation in `f64` on dense grids.
//!
//! Everything here mimics MATLAB's semantics, including its quirks: the zero-padded
//! `conv2(..., 'same')` pre-smoothing, `gradient` (central differences inside, one-sided at the
//! border), `del2` (second differences extrapolated linearly at the border), and
//! `NeumannBoundCond` (frame rows/columns copied from two pixels in) applied before every
//! iteration. The order of floating-point operations follows the MATLAB expressions so that
//! the published demo results (1153 and 1067 pixels with φ < 0) are reproduced exactly.
//!
//! This mode is slow (one dense pass per sub-expression) and is meant for validation; use
//! [`crate::evolve`] for real images.

use eyeforge_core::Grid2;

use crate::params::{DrlseParams, Potential};
use crate::LevelSetError;

/// The edge indicator g of Li et al. 2010, Eq. (23), and its gradient (v_x, v_y) = ∇g, in `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeMap64 {
    /// g = 1 / (1 + |∇(G_σ * I)|²).
    pub g: Grid2<f64>,
    /// ∂g/∂x (along columns), MATLAB `gradient`.
    pub vx: Grid2<f64>,
    /// ∂g/∂y (along rows), MATLAB `gradient`.
    pub vy: Grid2<f64>,
}

/// MATLAB `fspecial('gaussian', n, σ)`: exp(−(x² + y²)/(2σ²)) on an n×n grid centred at 0,
/// taps below eps·max set to zero, then normalised to sum 1 (summed in column-major order).
pub fn fspecial_gaussian(n: usize, sigma: f64) -> Grid2<f64> {
    let half = (n as f64 - 1.0) / 2.0;
    let mut h = Grid2::from_fn(n, n, |r, c| {
        let y = r as f64 - half;
        let x = c as f64 - half;
        let arg = -(x * x + y * y) / (2.0 * sigma * sigma);
        arg.exp()
    });
    let max = h
        .as_slice()
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let cut = f64::EPSILON * max;
    for v in h.as_mut_slice() {
        if *v < cut {
            *v = 0.0;
        }
    }
    // sum(h(:)) runs down the columns.
    let mut sum = 0.0;
    for c in 0..n {
        for r in 0..n {
            sum += h[(r, c)];
        }
    }
    if sum != 0.0 {
        for v in h.as_mut_slice() {
            *v /= sum;
        }
    }
    h
}

/// MATLAB `conv2(a, k, 'same')`: full 2D convolution with zero padding, central part kept.
///
/// Each output sums the kernel taps column by column of the kernel, rows inner, starting from
/// the last tap (the order of MATLAB's accumulation); zero taps are skipped since adding
/// +0 is exact.
pub fn conv2_same(a: &Grid2<f64>, k: &Grid2<f64>) -> Grid2<f64> {
    let (m, n) = a.shape();
    let (p, q) = k.shape();
    let (or, oc) = (p / 2, q / 2);
    let mut out = Grid2::new(m, n, 0.0);
    for i in 0..m {
        for j in 0..n {
            // C(i, j) = Σ_{u,v} a(i + or − u, j + oc − v) k(u, v)
            let mut acc = 0.0;
            for v in 0..q {
                let jj = j as isize + oc as isize - v as isize;
                if jj < 0 || jj >= n as isize {
                    continue;
                }
                for u in 0..p {
                    let ii = i as isize + or as isize - u as isize;
                    if ii < 0 || ii >= m as isize {
                        continue;
                    }
                    let kv = k[(u, v)];
                    if kv != 0.0 {
                        acc += a[(ii as usize, jj as usize)] * kv;
                    }
                }
            }
            out[(i, j)] = acc;
        }
    }
    out
}

/// MATLAB `[fx, fy] = gradient(f)` with unit spacing: central differences (f(i+1) − f(i−1))/2
/// inside, one-sided differences at the border, zero along a dimension of length 1.
/// `fx` is along columns (x), `fy` along rows (y).
pub fn gradient(f: &Grid2<f64>) -> (Grid2<f64>, Grid2<f64>) {
    let (m, n) = f.shape();
    let mut fx = Grid2::new(m, n, 0.0);
    let mut fy = Grid2::new(m, n, 0.0);
    for r in 0..m {
        for c in 0..n {
            if n > 1 {
                fx[(r, c)] = if c == 0 {
                    f[(r, 1)] - f[(r, 0)]
                } else if c == n - 1 {
                    f[(r, n - 1)] - f[(r, n - 2)]
                } else {
                    (f[(r, c + 1)] - f[(r, c - 1)]) / 2.0
                };
            }
            if m > 1 {
                fy[(r, c)] = if r == 0 {
                    f[(1, c)] - f[(0, c)]
                } else if r == m - 1 {
                    f[(m - 1, c)] - f[(m - 2, c)]
                } else {
                    (f[(r + 1, c)] - f[(r - 1, c)]) / 2.0
                };
            }
        }
    }
    (fx, fy)
}

/// MATLAB `div(nx, ny)` of `DRLSE_v0`: ∂nx/∂x + ∂ny/∂y by [`gradient`].
pub fn div(nx: &Grid2<f64>, ny: &Grid2<f64>) -> Grid2<f64> {
    let (nxx, _) = gradient(nx);
    let (_, nyy) = gradient(ny);
    Grid2::from_fn(nx.rows(), nx.cols(), |r, c| nxx[(r, c)] + nyy[(r, c)])
}

/// Second differences along one line, MATLAB `del2` style: ((f(i+1) − f(i)) − (f(i) − f(i−1)))/2
/// inside, extrapolated linearly at the ends (g(1) = 2g(2) − g(3)); for 3 samples the ends copy
/// the middle, for fewer the line is zero.
fn del2_line(f: &[f64], out: &mut [f64]) {
    let n = f.len();
    if n < 3 {
        out.iter_mut().for_each(|v| *v = 0.0);
        return;
    }
    for i in 1..n - 1 {
        out[i] = ((f[i + 1] - f[i]) - (f[i] - f[i - 1])) / 2.0;
    }
    if n > 3 {
        out[0] = out[1] * 2.0 - out[2];
        out[n - 1] = -out[n - 3] + out[n - 2] * 2.0;
    } else {
        out[0] = out[1];
        out[n - 1] = out[1];
    }
}

/// `4*del2(f)`: the 5-point Laplacian inside, MATLAB's linear extrapolation at the border.
/// MATLAB sums the row-direction term first, then the column term, then divides by 2 (ndims).
pub fn four_del2(f: &Grid2<f64>) -> Grid2<f64> {
    let (m, n) = f.shape();
    let mut gy = Grid2::new(m, n, 0.0);
    let mut col = vec![0.0; m];
    let mut colout = vec![0.0; m];
    for c in 0..n {
        for r in 0..m {
            col[r] = f[(r, c)];
        }
        del2_line(&col, &mut colout);
        for r in 0..m {
            gy[(r, c)] = colout[r];
        }
    }
    let mut out = Grid2::new(m, n, 0.0);
    let mut rowout = vec![0.0; n];
    for r in 0..m {
        del2_line(f.row(r), &mut rowout);
        for c in 0..n {
            let v = (gy[(r, c)] + rowout[c]) / 2.0;
            out[(r, c)] = 4.0 * v;
        }
    }
    out
}

/// MATLAB `NeumannBoundCond` of `DRLSE_v0`: the frame rows/columns take the values two pixels
/// in (1-based: row 1 ← row 3, row n ← row n−2, same for columns, corners from the corners of
/// that inner frame). Requires at least 3 rows and 3 columns.
pub fn neumann_bound_cond(f: &mut Grid2<f64>) {
    let (m, n) = f.shape();
    if m < 3 || n < 3 {
        return;
    }
    let rs = [(0, 2), (m - 1, m - 3)];
    let cs = [(0, 2), (n - 1, n - 3)];
    for &(rd, rsrc) in &rs {
        for &(cd, csrc) in &cs {
            f[(rd, cd)] = f[(rsrc, csrc)];
        }
    }
    for &(rd, rsrc) in &rs {
        for c in 1..n - 1 {
            f[(rd, c)] = f[(rsrc, c)];
        }
    }
    for r in 1..m - 1 {
        for &(cd, csrc) in &cs {
            f[(r, cd)] = f[(r, csrc)];
        }
    }
}

/// The smoothed Dirac δ_ε(x) = (1/(2ε))(1 + cos(πx/ε)) for |x| ≤ ε, else 0
/// (Li et al. 2010, Eq. (31)), written as MATLAB's `Dirac`.
pub fn dirac(x: f64, epsilon: f64) -> f64 {
    let f = (1.0 / 2.0 / epsilon) * (1.0 + (std::f64::consts::PI * x / epsilon).cos());
    let b = if x <= epsilon && x >= -epsilon {
        1.0
    } else {
        0.0
    };
    f * b
}

/// `distReg_p2`: the double-well distance regularization R_p(φ) = div(d_p(|∇φ|)∇φ)
/// (Li et al. 2010, Eqs. (16), (18)), computed as div((d_p − 1)∇φ) + 4·del2(φ) with
/// p₂'(s) = sin(2πs)/(2π) for s ≤ 1, s − 1 for s > 1, and d_p(s) = p₂'(s)/s (1 where s = 0).
pub fn dist_reg_p2(phi: &Grid2<f64>) -> Grid2<f64> {
    let (phi_x, phi_y) = gradient(phi);
    let (m, n) = phi.shape();
    let tau = 2.0 * std::f64::consts::PI;
    let mut ax = Grid2::new(m, n, 0.0);
    let mut ay = Grid2::new(m, n, 0.0);
    for i in 0..m * n {
        let px = phi_x.as_slice()[i];
        let py = phi_y.as_slice()[i];
        let s = (px * px + py * py).sqrt();
        let a = if (0.0..=1.0).contains(&s) { 1.0 } else { 0.0 };
        let b = if s > 1.0 { 1.0 } else { 0.0 };
        let ps = a * (tau * s).sin() / tau + b * (s - 1.0);
        let num = if ps != 0.0 { ps } else { 1.0 };
        let den = if s != 0.0 { s } else { 1.0 };
        let dps = num / den;
        ax.as_mut_slice()[i] = dps * px - px;
        ay.as_mut_slice()[i] = dps * py - py;
    }
    let d = div(&ax, &ay);
    let l = four_del2(phi);
    Grid2::from_fn(m, n, |r, c| d[(r, c)] + l[(r, c)])
}

/// The edge indicator g = 1/(1 + |∇(G_σ * I)|²) of Li et al. 2010, Eq. (23), as the MATLAB
/// demos compute it: `G = fspecial('gaussian', 15, σ)`, `conv2(I, G, 'same')` (zero padded),
/// `gradient`, then (v_x, v_y) = `gradient(g)`. `image` is in raw units (0..255).
pub fn edge_indicator(image: &Grid2<f64>, sigma: f64) -> EdgeMap64 {
    let k = fspecial_gaussian(15, sigma);
    let smooth = conv2_same(image, &k);
    let (ix, iy) = gradient(&smooth);
    let g = Grid2::from_fn(image.rows(), image.cols(), |r, c| {
        let f = ix[(r, c)] * ix[(r, c)] + iy[(r, c)] * iy[(r, c)];
        1.0 / (1.0 + f)
    });
    let (vx, vy) = gradient(&g);
    EdgeMap64 { g, vx, vy }
}

/// The initial level-set function of Li et al. 2010, Eq. (32): −c0 where `inside`, +c0 elsewhere.
pub fn initial_phi(inside: &Grid2<bool>, c0: f64) -> Grid2<f64> {
    inside.map(|&v| if v { -c0 } else { c0 })
}

fn check_shapes(phi: &Grid2<f64>, edge: &EdgeMap64) -> Result<(), LevelSetError> {
    let want = phi.shape();
    for got in [edge.g.shape(), edge.vx.shape(), edge.vy.shape()] {
        if got != want {
            return Err(LevelSetError::ShapeMismatch {
                expected: want,
                found: got,
            });
        }
    }
    if want.0 < 3 || want.1 < 3 {
        return Err(LevelSetError::TooSmall {
            rows: want.0,
            cols: want.1,
        });
    }
    Ok(())
}

/// `iterations` steps of the edge-based DRLSE, Li et al. 2010, Eq. (30), exactly as MATLAB
/// `drlse_edge.m`:
///
/// ```text
/// φ ← Neumann(φ);  N = ∇φ/(|∇φ| + 1e-10);  κ = div(N)
/// R = 4·del2(φ) − κ (single-well)  or  distReg_p2(φ) (double-well)
/// φ ← φ + τ(μ R + λ (δ_ε(φ)(v·N) + δ_ε(φ) g κ) + α δ_ε(φ) g)
/// ```
///
/// # Panics
/// When the grids' shapes differ or φ has fewer than 3 rows or columns; use
/// [`try_drlse_edge`] to get an error instead. Parameters are not validated (as in MATLAB).
pub fn drlse_edge(phi: &mut Grid2<f64>, edge: &EdgeMap64, p: &DrlseParams, iterations: usize) {
    if let Err(e) = check_shapes(phi, edge) {
        panic!("drlse_edge: {e}");
    }
    step_n(phi, edge, p, iterations);
}

/// [`drlse_edge`] with validation: parameters ([`DrlseParams::validate`]) and shapes are checked
/// first and φ is left untouched on error.
pub fn try_drlse_edge(
    phi: &mut Grid2<f64>,
    edge: &EdgeMap64,
    p: &DrlseParams,
    iterations: usize,
) -> Result<(), LevelSetError> {
    p.validate().map_err(LevelSetError::Params)?;
    check_shapes(phi, edge)?;
    step_n(phi, edge, p, iterations);
    Ok(())
}

fn step_n(phi: &mut Grid2<f64>, edge: &EdgeMap64, p: &DrlseParams, iterations: usize) {
    let (m, n) = phi.shape();
    let (g, vx, vy) = (edge.g.as_slice(), edge.vx.as_slice(), edge.vy.as_slice());
    for _ in 0..iterations {
        neumann_bound_cond(phi);
        let (phi_x, phi_y) = gradient(phi);
        let mut nx = Grid2::new(m, n, 0.0);
        let mut ny = Grid2::new(m, n, 0.0);
        for i in 0..m * n {
            let px = phi_x.as_slice()[i];
            let py = phi_y.as_slice()[i];
            let s = (px * px + py * py).sqrt();
            nx.as_mut_slice()[i] = px / (s + 1e-10);
            ny.as_mut_slice()[i] = py / (s + 1e-10);
        }
        let curvature = div(&nx, &ny);
        let dist_reg = match p.potential {
            Potential::SingleWell => {
                let l = four_del2(phi);
                Grid2::from_fn(m, n, |r, c| l[(r, c)] - curvature[(r, c)])
            }
            Potential::DoubleWell => dist_reg_p2(phi),
        };
        let ph = phi.as_mut_slice();
        for i in 0..m * n {
            let d = dirac(ph[i], p.epsilon);
            let area = d * g[i];
            let k = curvature.as_slice()[i];
            let edge_term =
                d * (vx[i] * nx.as_slice()[i] + vy[i] * ny.as_slice()[i]) + d * g[i] * k;
            ph[i] += p.timestep
                * (p.mu * dist_reg.as_slice()[i] + p.lambda * edge_term + p.alpha * area);
        }
    }
}

/// The demos' protocol (`demo_1.m`, `demo_2.m`): g from `image` with σ = `p.sigma`, φ₀ the
/// c0-step of `inside`, `outer` calls of [`drlse_edge`] with `inner` iterations each, then one
/// more call of `inner` iterations with α = 0 (the demos declare `iter_refine = 10` but pass
/// `iter_inner`). Returns the final φ.
///
/// # Panics
/// When `image` and `inside` differ in shape or have fewer than 3 rows or columns; use
/// [`try_run_demo`] to get an error instead.
pub fn run_demo(
    image: &Grid2<f64>,
    inside: &Grid2<bool>,
    p: &DrlseParams,
    inner: usize,
    outer: usize,
) -> Grid2<f64> {
    match demo(image, inside, p, inner, outer, false) {
        Ok(phi) => phi,
        Err(e) => panic!("run_demo: {e}"),
    }
}

/// [`run_demo`] with validation of the parameters and shapes.
pub fn try_run_demo(
    image: &Grid2<f64>,
    inside: &Grid2<bool>,
    p: &DrlseParams,
    inner: usize,
    outer: usize,
) -> Result<Grid2<f64>, LevelSetError> {
    demo(image, inside, p, inner, outer, true)
}

fn demo(
    image: &Grid2<f64>,
    inside: &Grid2<bool>,
    p: &DrlseParams,
    inner: usize,
    outer: usize,
    validate: bool,
) -> Result<Grid2<f64>, LevelSetError> {
    if validate {
        p.validate().map_err(LevelSetError::Params)?;
    }
    if inside.shape() != image.shape() {
        return Err(LevelSetError::ShapeMismatch {
            expected: image.shape(),
            found: inside.shape(),
        });
    }
    if image.rows() < 3 || image.cols() < 3 {
        return Err(LevelSetError::TooSmall {
            rows: image.rows(),
            cols: image.cols(),
        });
    }
    let edge = edge_indicator(image, p.sigma);
    let mut phi = initial_phi(inside, p.c0);
    for _ in 0..outer {
        step_n(&mut phi, &edge, p, inner);
    }
    let refine = DrlseParams {
        alpha: 0.0,
        ..p.clone()
    };
    step_n(&mut phi, &edge, &refine, inner);
    Ok(phi)
}
