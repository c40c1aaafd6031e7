//! The fused production update of Li et al. 2010, Eq. (30), in `f32`.
//!
//! One call updates a rectangle of output pixels. Everything a pixel needs comes from the
//! diamond |Δr| + |Δc| ≤ 2 of φ around it; the kernel streams the rectangle row by row with
//! two small rings of per-row buffers:
//!
//! * 4 rows of φ padded by 2 ghost columns on each side (mirror ghost cells, the discrete
//!   Neumann condition ∂φ/∂n = 0),
//! * 3 rows of the per-pixel quantities N = ∇φ/(|∇φ| + 1e-10) and (d_p(|∇φ|) − 1)∇φ, each
//!   computed once per pixel.
//!
//! so that memory traffic is one read of φ, g, v_x, v_y and one write of φ per pixel and
//! iteration. The inner loops are branch-free (selects, `min`, `copysign`) so that LLVM
//! vectorizes them; sin(2πs) and cos(πx/ε) use a degree-11 odd polynomial after range
//! reduction to a quarter period, so no libm call is made. The result of a pixel depends
//! only on the input φ, never on how the image is cut into rectangles or threads.

use eyeforge_core::Grid2;

use crate::edge::{reflect101, EdgeMap};
use crate::params::{DrlseParams, Potential};

/// The scalar coefficients of one update, in `f32`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Coeffs {
    pub tau: f32,
    pub mu: f32,
    pub lambda: f32,
    pub alpha: f32,
    pub eps: f32,
    pub inv_eps: f32,
    pub inv_2eps: f32,
    pub double_well: bool,
}

impl Coeffs {
    pub(crate) fn new(p: &DrlseParams) -> Self {
        Self {
            tau: p.timestep as f32,
            mu: p.mu as f32,
            lambda: p.lambda as f32,
            alpha: p.alpha as f32,
            eps: p.epsilon as f32,
            inv_eps: (1.0 / p.epsilon) as f32,
            inv_2eps: (0.5 / p.epsilon) as f32,
            double_well: p.potential == Potential::DoubleWell,
        }
    }
}

const TWO_PI: f32 = std::f32::consts::TAU;
const INV_TWO_PI: f32 = 1.0 / std::f32::consts::TAU;

/// sin(2πy) for y ∈ [−1/4, 1/4]: the Taylor polynomial of sin x, x = 2πy ∈ [−π/2, π/2], to
/// degree 11; truncation error ≤ (π/2)¹³/13! ≈ 6e-8, below the f32 rounding of the result.
#[inline(always)]
fn sin_2pi_quarter(y: f32) -> f32 {
    let x = TWO_PI * y;
    let u = x * x;
    let p = -1.0 / 39_916_800.0f32;
    let p = p * u + 1.0 / 362_880.0;
    let p = p * u - 1.0 / 5040.0;
    let p = p * u + 1.0 / 120.0;
    let p = p * u - 1.0 / 6.0;
    let p = p * u + 1.0;
    x * p
}

/// sin(2πs) for s ∈ [0, 1], by reduction to a quarter period: t = s − 1 if s > ½ (exact), then
/// |t| folded about ¼. Absolute error below 2e-7 on [0, 1]; exact reduction for small s.
#[inline(always)]
pub(crate) fn sin_2pi_unit(s: f32) -> f32 {
    let t = if s > 0.5 { s - 1.0 } else { s };
    let a = t.abs();
    let y = if a > 0.25 { 0.5 - a } else { a };
    sin_2pi_quarter(y).copysign(t)
}

/// The smoothed Dirac δ_ε(x) = (1/(2ε))(1 + cos(πx/ε)) for |x| ≤ ε, else 0 (Li et al. 2010,
/// Eq. (31)), with cos(πz) = sin(2π(¼ − z/2)) for z = |x|/ε ∈ [0, 1].
#[inline(always)]
pub(crate) fn dirac(x: f32, c: &Coeffs) -> f32 {
    let a = x.abs();
    let z = (a * c.inv_eps).min(1.0);
    let cos = sin_2pi_quarter(0.25 - 0.5 * z);
    let d = (1.0 + cos) * c.inv_2eps;
    if a <= c.eps {
        d
    } else {
        0.0
    }
}

/// d_p(s) − 1 for the double-well potential p₂ (Li et al. 2010, Eqs. (16), (18)):
/// d_p(s) = p₂'(s)/s with p₂'(s) = sin(2πs)/(2π) for s ≤ 1 and s − 1 for s > 1. `inv` is
/// 1/(s + 1e-10); the product (d_p − 1)∇φ it multiplies has error ≤ 2e-7/(2π) absolute.
#[inline(always)]
fn dp_minus_one(s: f32, inv: f32) -> f32 {
    let sc = s.min(1.0);
    let ps_well = sin_2pi_unit(sc) * INV_TWO_PI;
    let ps = if s > 1.0 { s - 1.0 } else { ps_well };
    ps * inv - 1.0
}

#[derive(Default)]
struct QRow {
    nx: Vec<f32>,
    ny: Vec<f32>,
    fx: Vec<f32>,
    fy: Vec<f32>,
}

/// Per-thread ring buffers of [`update_rect`].
#[derive(Default)]
pub(crate) struct Scratch {
    p: [Vec<f32>; 4],
    q: [QRow; 3],
}

impl Scratch {
    fn reserve(&mut self, w: usize) {
        for p in &mut self.p {
            p.resize(w + 4, 0.0);
        }
        for q in &mut self.q {
            for v in [&mut q.nx, &mut q.ny, &mut q.fx, &mut q.fy] {
                v.resize(w + 2, 0.0);
            }
        }
    }
}

/// Copies row `r` (mirrored into range) of `src`, columns `c0 − 2 .. c1 + 2` (mirrored), into `buf`.
fn load_row(src: &Grid2<f32>, r: isize, c0: usize, c1: usize, buf: &mut [f32]) {
    let (rows, cols) = src.shape();
    let row = src.row(reflect101(r, rows));
    let lo = c0.saturating_sub(2);
    let hi = (c1 + 2).min(cols);
    let off = lo + 2 - c0; // position of column `lo` in buf
    buf[off..off + (hi - lo)].copy_from_slice(&row[lo..hi]);
    for k in 0..off {
        buf[k] = row[reflect101(c0 as isize - 2 + k as isize, cols)];
    }
    for k in off + (hi - lo)..c1 - c0 + 4 {
        buf[k] = row[reflect101(c0 as isize - 2 + k as isize, cols)];
    }
}

#[inline(always)]
fn slot4(r: isize) -> usize {
    r.rem_euclid(4) as usize
}

#[inline(always)]
fn slot3(r: isize) -> usize {
    r.rem_euclid(3) as usize
}

/// Per-pixel quantities of Q-row `q` (columns c0 − 1 .. c1 + 1) from the padded φ rows.
#[inline(always)]
fn compute_q<const DW: bool>(sc: &mut Scratch, q: isize, qw: usize) {
    let Scratch { p, q: qs } = sc;
    let pm = &p[slot4(q - 1)];
    let p0 = &p[slot4(q)];
    let pp = &p[slot4(q + 1)];
    let out = &mut qs[slot3(q)];
    let left = &p0[0..qw];
    let right = &p0[2..qw + 2];
    let up = &pm[1..qw + 1];
    let down = &pp[1..qw + 1];
    let nx = &mut out.nx[..qw];
    let ny = &mut out.ny[..qw];
    let fx = &mut out.fx[..qw];
    let fy = &mut out.fy[..qw];
    for k in 0..qw {
        let gx = 0.5 * (right[k] - left[k]);
        let gy = 0.5 * (down[k] - up[k]);
        let s = (gx * gx + gy * gy).sqrt();
        let inv = 1.0 / (s + 1e-10);
        nx[k] = gx * inv;
        ny[k] = gy * inv;
        if DW {
            let d = dp_minus_one(s, inv);
            fx[k] = d * gx;
            fy[k] = d * gy;
        }
    }
}

/// One output row `r` (columns c0..c1) from the rings.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn output_row<const DW: bool>(
    sc: &Scratch,
    r: isize,
    w: usize,
    g: &[f32],
    vx: &[f32],
    vy: &[f32],
    c: &Coeffs,
    out: &mut [f32],
) {
    let pm = &sc.p[slot4(r - 1)];
    let p0 = &sc.p[slot4(r)];
    let pp = &sc.p[slot4(r + 1)];
    let qm = &sc.q[slot3(r - 1)];
    let q0 = &sc.q[slot3(r)];
    let qp = &sc.q[slot3(r + 1)];
    let (f_c, f_l, f_r) = (&p0[2..w + 2], &p0[1..w + 1], &p0[3..w + 3]);
    let (f_u, f_d) = (&pm[2..w + 2], &pp[2..w + 2]);
    let (nx_l, nx_c, nx_r) = (&q0.nx[0..w], &q0.nx[1..w + 1], &q0.nx[2..w + 2]);
    let (ny_u, ny_c, ny_d) = (&qm.ny[1..w + 1], &q0.ny[1..w + 1], &qp.ny[1..w + 1]);
    let (fx_l, fx_r) = (&q0.fx[0..w], &q0.fx[2..w + 2]);
    let (fy_u, fy_d) = (&qm.fy[1..w + 1], &qp.fy[1..w + 1]);
    let (g, vx, vy, out) = (&g[..w], &vx[..w], &vy[..w], &mut out[..w]);
    let (tau, mu, lambda, alpha) = (c.tau, c.mu, c.lambda, c.alpha);
    for j in 0..w {
        let f = f_c[j];
        let lap = (f_l[j] + f_r[j]) + (f_u[j] + f_d[j]) - 4.0 * f;
        let curv = 0.5 * (nx_r[j] - nx_l[j]) + 0.5 * (ny_d[j] - ny_u[j]);
        let reg = if DW { 0.5 * (fx_r[j] - fx_l[j]) + 0.5 * (fy_d[j] - fy_u[j]) + lap } else { lap - curv };
        let d = dirac(f, c);
        let gg = g[j];
        let edge = d * (vx[j] * nx_c[j] + vy[j] * ny_c[j] + gg * curv);
        out[j] = f + tau * (mu * reg + lambda * edge + alpha * d * gg);
    }
}

/// Updates rows `r0..r1`, columns `c0..c1` of φ: reads `src` (the whole grid, mirrored ghost
/// cells outside), writes `dst`, which holds rows `r0..r1` of the output grid (full width).
#[allow(clippy::too_many_arguments)]
pub(crate) fn update_rect(
    src: &Grid2<f32>,
    edge: &EdgeMap,
    c: &Coeffs,
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
    dst: &mut [f32],
    sc: &mut Scratch,
) {
    if c.double_well {
        update_rect_impl::<true>(src, edge, c, r0, r1, c0, c1, dst, sc)
    } else {
        update_rect_impl::<false>(src, edge, c, r0, r1, c0, c1, dst, sc)
    }
}

#[allow(clippy::too_many_arguments)]
fn update_rect_impl<const DW: bool>(
    src: &Grid2<f32>,
    edge: &EdgeMap,
    c: &Coeffs,
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
    dst: &mut [f32],
    sc: &mut Scratch,
) {
    if r1 <= r0 || c1 <= c0 {
        return;
    }
    let cols = src.cols();
    let w = c1 - c0;
    sc.reserve(w);
    let (r0, r1) = (r0 as isize, r1 as isize);
    for r in r0 - 2..r0 + 2 {
        load_row(src, r, c0, c1, &mut sc.p[slot4(r)]);
    }
    for q in r0 - 1..r0 + 1 {
        compute_q::<DW>(sc, q, w + 2);
    }
    for r in r0..r1 {
        load_row(src, r + 2, c0, c1, &mut sc.p[slot4(r + 2)]);
        compute_q::<DW>(sc, r + 1, w + 2);
        let ru = r as usize;
        let at = ru * cols + c0;
        let o = (ru - r0 as usize) * cols + c0;
        output_row::<DW>(
            sc,
            r,
            w,
            &edge.g.as_slice()[at..at + w],
            &edge.vx.as_slice()[at..at + w],
            &edge.vy.as_slice()[at..at + w],
            c,
            &mut dst[o..o + w],
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_polynomial_accuracy() {
        let mut worst = 0.0f64;
        for k in 0..=100_000 {
            let s = k as f64 / 100_000.0;
            let e = (sin_2pi_unit(s as f32) as f64 - (std::f64::consts::TAU * s).sin()).abs();
            worst = worst.max(e);
        }
        assert!(worst < 1e-6, "{worst}");
    }

    #[test]
    fn dirac_matches_definition() {
        let p = DrlseParams::default();
        let c = Coeffs::new(&p);
        for k in -300..=300 {
            let x = k as f64 / 100.0;
            let want = crate::reference::dirac(x, p.epsilon);
            let got = dirac(x as f32, &c) as f64;
            assert!((want - got).abs() < 1e-6, "{x}: {want} vs {got}");
        }
    }
}
