//! Polylines resampled at equal arc length, by point count.
//!
//! The contour stage's `resample_closed` takes a spacing instead and steps `k · (L / m)`
//! along the perimeter rather than `L k / m`, which rounds differently; the two are kept apart
//! so that neither stage's output changes.

use crate::Point2;

/// `n` points (at least 2) at equal arc length along the open polyline `p` (at least two
/// points), both ends exact: point `k` lies at arc `L k / (n − 1)` of the length `L`.
pub fn resample_open(p: &[Point2], n: usize) -> Vec<Point2> {
    let n = n.max(2);
    let mut cum = vec![0.0];
    for w in p.windows(2) {
        cum.push(cum.last().unwrap() + (w[1] - w[0]).norm());
    }
    let total = *cum.last().unwrap();
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let s = total * k as f64 / (n - 1) as f64;
        while j + 2 < cum.len() && cum[j + 1] < s {
            j += 1;
        }
        // A zero-length segment is interpolated at its start, not divided by zero.
        let seg = (cum[j + 1] - cum[j]).max(1e-300);
        let f = ((s - cum[j]) / seg).clamp(0.0, 1.0);
        out.push(p[j] + (p[j + 1] - p[j]) * f);
    }
    out[0] = p[0];
    out[n - 1] = p[p.len() - 1];
    out
}

/// `n` points at equal arc length around the closed polygon `p` (closing edge implied),
/// starting at vertex 0: [`resample_open`] of `p` closed, its repeated end dropped.
pub fn resample_closed(p: &[Point2], n: usize) -> Vec<Point2> {
    let mut q = p.to_vec();
    q.push(p[0]);
    let mut r = resample_open(&q, n + 1);
    r.pop();
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_arcs_with_exact_ends() {
        let p = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 3.0),
        ];
        let q = resample_open(&p, 5);
        assert_eq!(q.len(), 5);
        assert_eq!((q[0], q[4]), (p[0], p[2]));
        assert_eq!(q[1], Point2::new(1.0, 0.0));
        assert_eq!(q[2], Point2::new(1.0, 1.0));
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
            Point2::new(0.0, 2.0),
        ];
        let r = resample_closed(&sq, 8);
        assert_eq!(r.len(), 8);
        assert_eq!(r[0], sq[0]);
        assert_eq!(r[1], Point2::new(1.0, 0.0));
        assert_eq!(r[7], Point2::new(0.0, 1.0));
    }
}
