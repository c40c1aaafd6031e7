//! Deterministic procedural noise from integer hashing: every value depends only on its
//! coordinates and a seed, so rendering is identical on any number of threads.

/// 32-bit integer hash of a lattice point and a seed (lowbias32-style mixing).
#[inline]
pub(crate) fn hash(x: i32, y: i32, seed: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    h
}

/// Uniform in `[0, 1)` from a hash.
#[inline]
pub(crate) fn u01(h: u32) -> f32 {
    (h >> 8) as f32 * (1.0 / 16_777_216.0)
}

#[inline]
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Value noise in `[−1, 1]` with unit lattice spacing.
#[inline]
pub(crate) fn value(x: f64, y: f64, seed: u32) -> f32 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64 as i32, fy as i64 as i32);
    let (tx, ty) = (fade((x - fx) as f32), fade((y - fy) as f32));
    let v00 = u01(hash(ix, iy, seed));
    let v10 = u01(hash(ix.wrapping_add(1), iy, seed));
    let v01 = u01(hash(ix, iy.wrapping_add(1), seed));
    let v11 = u01(hash(ix.wrapping_add(1), iy.wrapping_add(1), seed));
    let a = v00 + (v10 - v00) * tx;
    let b = v01 + (v11 - v01) * tx;
    2.0 * (a + (b - a) * ty) - 1.0
}

/// Fractal sum of `octaves` value-noise octaves (frequency ×2, amplitude ×0.5), roughly in
/// `[−1, 1]`. `max_freq` (cycles per unit of `x`) drops octaves finer than the pixel grid.
#[inline]
pub(crate) fn fbm(x: f64, y: f64, seed: u32, octaves: u32, max_freq: f64) -> f32 {
    let mut sum = 0.0;
    let mut amp = 1.0;
    let mut norm = 0.0;
    let mut f = 1.0;
    for o in 0..octaves {
        if o > 0 && f > max_freq {
            break;
        }
        sum += amp * value(x * f, y * f, seed.wrapping_add(o.wrapping_mul(0x9e37_79b9)));
        norm += amp;
        amp *= 0.5;
        f *= 2.0;
    }
    sum / norm
}

/// Cellular (Worley) noise: distances to the nearest and second-nearest jittered feature
/// point of a unit grid.
#[inline]
pub(crate) fn cells(x: f64, y: f64, seed: u32) -> (f32, f32) {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64 as i32, fy as i64 as i32);
    let (px, py) = ((x - fx) as f32, (y - fy) as f32);
    let mut d1 = f32::INFINITY;
    let mut d2 = f32::INFINITY;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let h = hash(ix.wrapping_add(dx), iy.wrapping_add(dy), seed);
            let jx = dx as f32 + 0.1 + 0.8 * u01(h);
            let jy = dy as f32 + 0.1 + 0.8 * u01(h.wrapping_mul(0x2c1b_3c6d) ^ 0x297a_2d39);
            let d = ((jx - px) * (jx - px) + (jy - py) * (jy - py)).sqrt();
            if d < d1 {
                d2 = d1;
                d1 = d;
            } else if d < d2 {
                d2 = d;
            }
        }
    }
    (d1, d2)
}

/// Standard normal deviate for pixel `(i, j)`, stream `c` (Box–Muller on two hashes).
#[inline]
pub(crate) fn gauss(i: u32, j: u32, c: u32, seed: u32) -> f32 {
    let h1 = hash(i as i32, j as i32, seed ^ c.wrapping_mul(0x68e3_1da4));
    let h2 = hash(
        j as i32,
        i as i32,
        seed.wrapping_add(0x1b56_c4e9) ^ c.wrapping_mul(0x0b4b_6c2d),
    );
    let u1 = (u01(h1) + 1.0 / 33_554_432.0).min(1.0);
    let u2 = u01(h2);
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_determinism() {
        let mut s = 0.0f64;
        let mut s2 = 0.0f64;
        let n = 20000;
        for k in 0..n {
            let v = value(k as f64 * 0.37, k as f64 * 0.11, 7);
            assert!((-1.0..=1.0).contains(&v));
            let g = gauss(k, k / 3, 0, 9) as f64;
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(
            mean.abs() < 0.05 && (var - 1.0).abs() < 0.08,
            "{mean} {var}"
        );
        assert_eq!(fbm(1.3, 2.7, 5, 4, 100.0), fbm(1.3, 2.7, 5, 4, 100.0));
        let (a, b) = cells(3.3, 4.4, 1);
        assert!(a <= b);
    }
}
