//! Small plane-geometry toolkit: a `Copy` 2-vector, curve sampling by arc length,
//! polyline normals/offsets, point-in-polygon, ray casting and segment intersection.
//!
//! In the model section `x` is `s` (signed distance from the axis, mm) and `y` is `z`
//! (along the axis from the anterior corneal apex, mm).

use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector of the plane.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(crate) struct V2 {
    pub x: f64,
    pub y: f64,
}

pub(crate) const fn v2(x: f64, y: f64) -> V2 {
    V2 { x, y }
}

impl Add for V2 {
    type Output = V2;
    fn add(self, o: V2) -> V2 {
        v2(self.x + o.x, self.y + o.y)
    }
}
impl Sub for V2 {
    type Output = V2;
    fn sub(self, o: V2) -> V2 {
        v2(self.x - o.x, self.y - o.y)
    }
}
impl Mul<f64> for V2 {
    type Output = V2;
    fn mul(self, k: f64) -> V2 {
        v2(self.x * k, self.y * k)
    }
}
impl Neg for V2 {
    type Output = V2;
    fn neg(self) -> V2 {
        v2(-self.x, -self.y)
    }
}

impl V2 {
    pub fn dot(self, o: V2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    pub fn cross(self, o: V2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    pub fn unit(self) -> V2 {
        let n = self.norm();
        if n > 0.0 {
            self * (1.0 / n)
        } else {
            v2(0.0, 0.0)
        }
    }
    /// Rotated by +90° (`(x, y) → (−y, x)`).
    pub fn perp(self) -> V2 {
        v2(-self.y, self.x)
    }
    pub fn dist(self, o: V2) -> f64 {
        (self - o).norm()
    }
    pub fn lerp(self, o: V2, t: f64) -> V2 {
        self + (o - self) * t
    }
    /// Mirror across the axis (`s → −s`).
    pub fn mirror(self) -> V2 {
        v2(-self.x, self.y)
    }
    pub fn rotate(self, a: f64) -> V2 {
        let (s, c) = a.sin_cos();
        v2(c * self.x - s * self.y, s * self.x + c * self.y)
    }
}

pub(crate) use eyeforge_core::optics::{conic_sag, smoother};

/// Largest `r` at which the conic is defined with a margin (infinite for `Q ≤ −1`).
pub(crate) fn conic_rmax(radius: f64, q: f64) -> f64 {
    if q <= -1.0 {
        f64::INFINITY
    } else {
        0.995 * radius.abs() / (1.0 + q).sqrt()
    }
}

/// Samples the curve `f` on `[t0, t1]` with vertices evenly spaced in arc length, at most `h`
/// apart. Vertices lie exactly on the curve; the first is `f(t0)` and the last `f(t1)`.
pub(crate) fn sample_curve(f: &dyn Fn(f64) -> V2, t0: f64, t1: f64, h: f64) -> Vec<V2> {
    let coarse = 256usize;
    let mut len = 0.0;
    let mut prev = f(t0);
    for k in 1..=coarse {
        let p = f(t0 + (t1 - t0) * k as f64 / coarse as f64);
        len += p.dist(prev);
        prev = p;
    }
    let n = ((len / h).ceil() as usize).max(1);
    let fine = (8 * n).max(512);
    let mut cum = Vec::with_capacity(fine + 1);
    cum.push(0.0);
    let mut prev = f(t0);
    for k in 1..=fine {
        let p = f(t0 + (t1 - t0) * k as f64 / fine as f64);
        let last = *cum.last().unwrap();
        cum.push(last + p.dist(prev));
        prev = p;
    }
    let total = *cum.last().unwrap();
    let mut out = Vec::with_capacity(n + 1);
    out.push(f(t0));
    let mut j = 0usize;
    for k in 1..n {
        let target = total * k as f64 / n as f64;
        while j + 1 < fine && cum[j + 1] < target {
            j += 1;
        }
        let seg = (cum[j + 1] - cum[j]).max(1e-300);
        let frac = ((target - cum[j]) / seg).clamp(0.0, 1.0);
        let t = t0 + (t1 - t0) * (j as f64 + frac) / fine as f64;
        out.push(f(t));
    }
    out.push(f(t1));
    out
}

/// Open polyline through `a` and `b` (inclusive) with spacing at most `h`.
pub(crate) fn segment(a: V2, b: V2, h: f64) -> Vec<V2> {
    let n = ((a.dist(b) / h).ceil() as usize).max(1);
    let mut v: Vec<V2> = (0..=n).map(|k| a.lerp(b, k as f64 / n as f64)).collect();
    v[0] = a;
    v[n] = b;
    v
}

/// Unit normals (`perp` of the local tangent) at the vertices of a polyline.
pub(crate) fn normals(poly: &[V2], closed: bool) -> Vec<V2> {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = if closed {
                (poly[(i + n - 1) % n], poly[(i + 1) % n])
            } else {
                (poly[i.saturating_sub(1)], poly[(i + 1).min(n - 1)])
            };
            (b - a).unit().perp()
        })
        .collect()
}

/// Offsets every vertex along its normal by `d` (positive = along `perp` of the tangent).
pub(crate) fn offset(poly: &[V2], d: f64, closed: bool) -> Vec<V2> {
    normals(poly, closed)
        .iter()
        .zip(poly)
        .map(|(n, p)| *p + *n * d)
        .collect()
}

#[allow(dead_code)]
/// Shoelace area (positive counter-clockwise in `(x, y)`).
pub(crate) fn area(poly: &[V2]) -> f64 {
    let n = poly.len();
    let mut a = 0.0;
    for i in 0..n {
        a += poly[i].cross(poly[(i + 1) % n]);
    }
    0.5 * a
}

/// Even-odd point-in-polygon ([`eyeforge_core::point_in_polygon_by`]).
pub(crate) fn inside(p: V2, poly: &[V2]) -> bool {
    eyeforge_core::point_in_polygon_by((p.x, p.y), poly, |q| (q.x, q.y))
}

/// Distance from `p` to segment `ab`.
pub(crate) fn seg_dist(p: V2, a: V2, b: V2) -> f64 {
    let ab = b - a;
    let l2 = ab.dot(ab);
    let t = if l2 > 0.0 {
        ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.dist(a + ab * t)
}

/// Distance from `p` to a polyline (closed adds the closing edge).
pub(crate) fn poly_dist(p: V2, poly: &[V2], closed: bool) -> f64 {
    let n = poly.len();
    if n == 1 {
        return p.dist(poly[0]);
    }
    let m = if closed { n } else { n - 1 };
    (0..m)
        .map(|i| seg_dist(p, poly[i], poly[(i + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

/// Parameters `t ≥ 0` at which the ray `c + t·dir` (`dir` unit) crosses the closed polygon.
pub(crate) fn ray_hits(c: V2, dir: V2, poly: &[V2], out: &mut Vec<f64>) {
    out.clear();
    let n = poly.len();
    for i in 0..n {
        let a = poly[i] - c;
        let b = poly[(i + 1) % n] - c;
        let ca = dir.cross(a);
        let cb = dir.cross(b);
        if (ca > 0.0) != (cb > 0.0) {
            let t = ca / (ca - cb);
            let p = a.lerp(b, t);
            let along = p.dot(dir);
            if along >= 0.0 {
                out.push(along);
            }
        }
    }
}

/// `z` values at which the closed polygon crosses the axis `s = 0`, sorted.
pub(crate) fn axis_crossings(poly: &[V2]) -> Vec<f64> {
    let n = poly.len();
    let mut zs = Vec::new();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        if (a.x > 0.0) != (b.x > 0.0) {
            zs.push(a.y + (0.0 - a.x) * (b.y - a.y) / (b.x - a.x));
        }
    }
    zs.sort_by(f64::total_cmp);
    zs
}

/// Whether segments `ab` and `cd` intersect (touching counts), ignoring the case where they
/// share an endpoint exactly.
pub(crate) fn segs_cross(a: V2, b: V2, c: V2, d: V2) -> bool {
    if a == c || a == d || b == c || b == d {
        return false;
    }
    let o1 = (b - a).cross(c - a);
    let o2 = (b - a).cross(d - a);
    let o3 = (d - c).cross(a - c);
    let o4 = (d - c).cross(b - c);
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    let on = |p: V2, q: V2, r: V2| {
        (q - p).cross(r - p).abs() <= 1e-12 * (1.0 + (q - p).norm() * (r - p).norm())
            && r.x >= p.x.min(q.x) - 1e-12
            && r.x <= p.x.max(q.x) + 1e-12
            && r.y >= p.y.min(q.y) - 1e-12
            && r.y <= p.y.max(q.y) + 1e-12
    };
    on(a, b, c) || on(a, b, d) || on(c, d, a) || on(c, d, b)
}

/// Finds a crossing between any two of the given open polylines (or a polyline with itself,
/// non-adjacent segments). Segments sharing an endpoint value are ignored, so chains that meet
/// at junctions pass. Returns the indices of the offending chains.
pub(crate) fn find_crossing(chains: &[&[V2]], cell: f64) -> Option<(usize, usize)> {
    use std::collections::HashMap;
    let mut grid: HashMap<(i64, i64), Vec<(u32, u32)>> = HashMap::new();
    for (ci, ch) in chains.iter().enumerate() {
        for si in 0..ch.len().saturating_sub(1) {
            let (a, b) = (ch[si], ch[si + 1]);
            let x0 = (a.x.min(b.x) / cell).floor() as i64;
            let x1 = (a.x.max(b.x) / cell).floor() as i64;
            let y0 = (a.y.min(b.y) / cell).floor() as i64;
            let y1 = (a.y.max(b.y) / cell).floor() as i64;
            for gx in x0..=x1 {
                for gy in y0..=y1 {
                    grid.entry((gx, gy))
                        .or_default()
                        .push((ci as u32, si as u32));
                }
            }
        }
    }
    let mut keys: Vec<_> = grid.keys().copied().collect();
    keys.sort_unstable();
    for k in keys {
        let segs = &grid[&k];
        for i in 0..segs.len() {
            for j in i + 1..segs.len() {
                let (ca, sa) = segs[i];
                let (cb, sb) = segs[j];
                if ca == cb && sa.abs_diff(sb) <= 1 {
                    continue;
                }
                let ch_a = chains[ca as usize];
                let ch_b = chains[cb as usize];
                let (a, b) = (ch_a[sa as usize], ch_a[sa as usize + 1]);
                let (c, d) = (ch_b[sb as usize], ch_b[sb as usize + 1]);
                if segs_cross(a, b, c, d) {
                    return Some((ca as usize, cb as usize));
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_curve_spacing_and_ends() {
        let f = |t: f64| v2(t.cos() * 10.0, t.sin() * 10.0);
        let v = sample_curve(&f, 0.0, 1.0, 0.05);
        assert_eq!(v[0], f(0.0));
        assert_eq!(*v.last().unwrap(), f(1.0));
        for w in v.windows(2) {
            assert!(w[0].dist(w[1]) <= 0.0501);
        }
    }

    #[test]
    fn crossing_found() {
        let a = [v2(0.0, 0.0), v2(1.0, 1.0)];
        let b = [v2(0.0, 1.0), v2(1.0, 0.0)];
        assert!(find_crossing(&[&a, &b], 0.3).is_some());
        let c = [v2(1.0, 1.0), v2(2.0, 0.0)];
        assert!(find_crossing(&[&a, &c], 0.3).is_none());
    }
}
