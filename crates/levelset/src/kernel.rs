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
//! iteration. The inner loops are branch-free (selects, `abs`, `copysign`) so that LLVM
//! vectorizes them; p₂'(s) = sin(2πs)/(2π) uses a degree-11 odd polynomial after a branch-free
//! reduction to a quarter period and δ_ε a degree-12 even polynomial of cos(πx/(2ε)), both
//! accurate to 1e-7 in f32, so no libm call is made. The result of a pixel depends
//! only on the input φ, never on how the image is cut into rectangles or threads.

use eyeforge_core::Grid2;

use crate::edge::{reflect101, EdgeMap};
use crate::params::{DrlseParams, Potential};

/// The scalar coefficients of one update, in `f32`, with τ folded in.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Coeffs {
    /// τμ.
    pub tau_mu: f32,
    /// τλ.
    pub tau_lambda: f32,
    /// τα.
    pub tau_alpha: f32,
    /// ε.
    pub eps: f32,
    /// 1/ε.
    pub inv_eps: f32,
    /// Double-well (true) or single-well potential.
    pub double_well: bool,
}

impl Coeffs {
    pub(crate) fn new(p: &DrlseParams) -> Self {
        Self {
            tau_mu: (p.timestep * p.mu) as f32,
            tau_lambda: (p.timestep * p.lambda) as f32,
            tau_alpha: (p.timestep * p.alpha) as f32,
            eps: p.epsilon as f32,
            inv_eps: (1.0 / p.epsilon) as f32,
            double_well: p.potential == Potential::DoubleWell,
        }
    }
}

/// sin(πy)/(2π) for y ∈ [−½, ½]: y · P(y²) with P the Taylor polynomial of sin(x)/(2x),
/// x = πy ∈ [−π/2, π/2], to degree 9 in x; truncation error ≤ (π/2)¹¹/11!/(2π) ≈ 6e-7.
#[inline(always)]
fn sin_pi_half_over_2pi(y: f32) -> f32 {
    use std::f64::consts::PI;
    const C: [f32; 5] = [
        0.5_f32,
        (-PI * PI / 6.0 / 2.0) as f32,
        (PI * PI * PI * PI / 120.0 / 2.0) as f32,
        (-PI * PI * PI * PI * PI * PI / 5040.0 / 2.0) as f32,
        (PI * PI * PI * PI * PI * PI * PI * PI / 362_880.0 / 2.0) as f32,
    ];
    let v = y * y;
    let p = C[4];
    let p = p * v + C[3];
    let p = p * v + C[2];
    let p = p * v + C[1];
    let p = p * v + C[0];
    y * p
}

/// p₂'(s) = sin(2πs)/(2π) for s ∈ [0, 1] (Li et al. 2010, Eq. (16)), branch-free:
/// with v = 1 − 2s ∈ [−1, 1], sin(2πs) = sin(πv), and y = 2·clamp(v, −½, ½) − v ∈ [−½, ½] has
/// sin(πy) = sin(πv). Absolute error below 1e-6 on [0, 1] (the reduction loses ~6e-8 absolute
/// for tiny s, which multiplies |∇φ| = s in the flux). Inputs outside [0, 1] give finite
/// values that the caller discards.
#[inline(always)]
pub(crate) fn p2_prime_well(s: f32) -> f32 {
    let v = 1.0 - (s + s);
    let lo = if v < 0.5 { v } else { 0.5 };
    let c = if lo > -0.5 { lo } else { -0.5 };
    sin_pi_half_over_2pi((c + c) - v)
}

/// The smoothed Dirac δ_ε(x) = (1/(2ε))(1 + cos(πx/ε)) = (1/ε)cos²(πx/(2ε)) for |x| ≤ ε,
/// else 0 (Li et al. 2010, Eq. (31)). cos(πz/2), z = x/ε ∈ [−1, 1], is its Taylor polynomial in
/// z² to degree 10 (error ≤ (π/2)¹²/12! ≈ 5e-7, so |Δδ_ε| ≤ 1e-6/ε).
#[inline(always)]
pub(crate) fn dirac(x: f32, c: &Coeffs) -> f32 {
    use std::f64::consts::FRAC_PI_2 as H;
    const K: [f32; 6] = [
        1.0,
        (-H * H / 2.0) as f32,
        (H * H * H * H / 24.0) as f32,
        (-H * H * H * H * H * H / 720.0) as f32,
        (H * H * H * H * H * H * H * H / 40_320.0) as f32,
        (-H * H * H * H * H * H * H * H * H * H / 3_628_800.0) as f32,
    ];
    let z = x * c.inv_eps;
    let u = z * z;
    let p = K[5];
    let p = p * u + K[4];
    let p = p * u + K[3];
    let p = p * u + K[2];
    let p = p * u + K[1];
    let p = p * u + K[0];
    let d = c.inv_eps * (p * p);
    if u <= 1.0 {
        d
    } else {
        0.0
    }
}

/// d_p(s) − 1 for the double-well potential p₂ (Li et al. 2010, Eqs. (16), (18)):
/// d_p(s) = p₂'(s)/s with p₂'(s) = sin(2πs)/(2π) for s ≤ 1 and s − 1 for s > 1. `inv` is
/// 1/(s + 1e-10).
#[inline(always)]
fn dp_minus_one(s: f32, inv: f32) -> f32 {
    let ps_well = p2_prime_well(s);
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
    vx: Vec<f32>,
    vy: Vec<f32>,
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
        self.vx.resize(w, 0.0);
        self.vy.resize(w, 0.0);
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
    let Scratch { p, q: qs, .. } = sc;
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
        // G = 2∇φ (central differences without the ½): N = G/(|G| + 2e-10) = ∇φ/(|∇φ| + 1e-10).
        let gx2 = right[k] - left[k];
        let gy2 = down[k] - up[k];
        let s2 = (gx2 * gx2 + gy2 * gy2).sqrt();
        let inv2 = 1.0 / (s2 + 2e-10);
        nx[k] = gx2 * inv2;
        ny[k] = gy2 * inv2;
        if DW {
            // (d_p(s) − 1)·G with s = |∇φ| = |G|/2 and 1/(s + 1e-10) = 2/(|G| + 2e-10).
            let d = dp_minus_one(0.5 * s2, inv2 + inv2);
            fx[k] = d * gx2;
            fy[k] = d * gy2;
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
    let (tau_mu, tau_lambda, tau_alpha) = (c.tau_mu, c.tau_lambda, c.tau_alpha);
    for j in 0..w {
        let f = f_c[j];
        let lap = (f_l[j] + f_r[j]) + (f_u[j] + f_d[j]) - 4.0 * f;
        // κ = div N by central differences.
        let curv = 0.5 * ((nx_r[j] - nx_l[j]) + (ny_d[j] - ny_u[j]));
        // R_p: div((d_p − 1)∇φ) + Δφ (double well; the stored flux is 2(d_p − 1)∇φ), or Δφ − κ.
        let reg = if DW {
            0.25 * ((fx_r[j] - fx_l[j]) + (fy_d[j] - fy_u[j])) + lap
        } else {
            lap - curv
        };
        let d = dirac(f, c);
        let gg = g[j];
        // λ δ div(g N) = λ δ (∇g·N + g κ); α g δ.
        let edge = vx[j] * nx_c[j] + vy[j] * ny_c[j] + gg * curv;
        out[j] = f + tau_mu * reg + d * (tau_lambda * edge + tau_alpha * gg);
    }
}

/// Updates rows `r0..r1`, columns `c0..c1` of φ: reads `src` (the whole grid, mirrored ghost
/// cells outside), writes `dst`, which holds rows `r0..r1` of the output grid (full width).
/// With `grad_from_g`, ∇g is recomputed from g (see [`grad_matches`]) instead of read.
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
    grad_from_g: bool,
) {
    if c.double_well {
        update_rect_impl::<true>(src, edge, c, r0, r1, c0, c1, dst, sc, grad_from_g)
    } else {
        update_rect_impl::<false>(src, edge, c, r0, r1, c0, c1, dst, sc, grad_from_g)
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
    grad_from_g: bool,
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
        let g = &edge.g.as_slice()[at..at + w];
        if grad_from_g {
            let (mut vx, mut vy) = (std::mem::take(&mut sc.vx), std::mem::take(&mut sc.vy));
            grad_g_row(&edge.g, ru, c0, c1, &mut vx, &mut vy);
            output_row::<DW>(sc, r, w, g, &vx, &vy, c, &mut dst[o..o + w]);
            (sc.vx, sc.vy) = (vx, vy);
        } else {
            let (gx, gy) = edge
                .grad
                .as_ref()
                .expect("an explicit gradient when it is not recomputed from g");
            let (vx, vy) = (&gx.as_slice()[at..at + w], &gy.as_slice()[at..at + w]);
            output_row::<DW>(sc, r, w, g, vx, vy, c, &mut dst[o..o + w]);
        }
    }
}

/// ∇g on row `r`, columns `c0..c1`, exactly as [`crate::edge::gradient`] computes it (central
/// differences inside, one-sided at the border), so that g alone has to be streamed from memory.
fn grad_g_row(g: &Grid2<f32>, r: usize, c0: usize, c1: usize, vx: &mut [f32], vy: &mut [f32]) {
    let (rows, cols) = g.shape();
    let w = c1 - c0;
    let (vx, vy) = (&mut vx[..w], &mut vy[..w]);
    let row = g.row(r);
    if rows > 1 {
        let (a, b, h) = if r == 0 {
            (g.row(0), g.row(1), 1.0)
        } else if r == rows - 1 {
            (g.row(rows - 2), g.row(rows - 1), 1.0)
        } else {
            (g.row(r - 1), g.row(r + 1), 0.5)
        };
        for ((o, &p), &q) in vy.iter_mut().zip(&a[c0..c1]).zip(&b[c0..c1]) {
            *o = h * (q - p);
        }
    } else {
        vy.fill(0.0);
    }
    if cols > 1 {
        let lo = c0.max(1);
        let hi = c1.min(cols - 1);
        if hi > lo {
            let (l, rr) = (&row[lo - 1..hi - 1], &row[lo + 1..hi + 1]);
            for ((o, &p), &q) in vx[lo - c0..hi - c0].iter_mut().zip(l).zip(rr) {
                *o = 0.5 * (q - p);
            }
        }
        if c0 == 0 {
            vx[0] = row[1] - row[0];
        }
        if c1 == cols {
            vx[w - 1] = row[cols - 1] - row[cols - 2];
        }
    } else {
        vx.fill(0.0);
    }
}

/// Whether ∇g is [`crate::edge::gradient`] of `edge.g`: no explicit gradient (maps from
/// [`crate::edge_indicator`]), or an explicit one equal to it bit for bit. The kernel then
/// recomputes it on the fly.
pub(crate) fn grad_matches(edge: &EdgeMap) -> bool {
    use rayon::prelude::*;
    let Some((gx, gy)) = &edge.grad else {
        return true;
    };
    let (rows, cols) = edge.g.shape();
    if rows == 0 || cols == 0 {
        return true;
    }
    (0..rows).into_par_iter().all(|r| {
        let mut vx = vec![0.0f32; cols];
        let mut vy = vec![0.0f32; cols];
        grad_g_row(&edge.g, r, 0, cols, &mut vx, &mut vy);
        let same = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        same(&vx, gx.row(r)) && same(&vy, gy.row(r))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p2_prime_polynomial_accuracy() {
        let mut worst = 0.0f64;
        for k in 0..=100_000 {
            let s = k as f64 / 100_000.0;
            let want = (std::f64::consts::TAU * s).sin() / std::f64::consts::TAU;
            worst = worst.max((p2_prime_well(s as f32) as f64 - want).abs());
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
