//! Small least-squares fits used by the axis orientation, the limbus and the measurements.

use eyeforge_core::Point2;

/// Solves the 3 × 3 system `a x = b` by Gaussian elimination with partial pivoting; `None`
/// when it is singular.
pub(crate) fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for c in 0..3 {
        let p = (c..3).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if !(a[p][c].abs() > 1e-300) {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..3 {
            let f = a[r][c] / a[c][c];
            let pivot_row = a[c];
            for (x, y) in a[r].iter_mut().zip(pivot_row).skip(c) {
                *x -= f * y;
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let mut s = b[r];
        for k in r + 1..3 {
            s -= a[r][k] * x[k];
        }
        x[r] = s / a[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Algebraic (Kåsa) circle fit: least squares of `x² + y² + D x + E y + F = 0` over `points`
/// (centred first for conditioning). Returns the centre and radius, `None` for fewer than 3
/// points or collinear points.
pub(crate) fn fit_circle(points: &[Point2]) -> Option<(Point2, f64)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let c = points
        .iter()
        .fold(Point2::origin(), |acc, p| acc + p.coords / n);
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for p in points {
        let (x, y) = (p.x - c.x, p.y - c.y);
        let w = x * x + y * y;
        let row = [x, y, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] += row[i] * row[j];
            }
            b[i] -= row[i] * w;
        }
    }
    let [d, e, f] = solve3(a, b)?;
    let r2 = 0.25 * (d * d + e * e) - f;
    (r2 > 0.0).then(|| (Point2::new(c.x - 0.5 * d, c.y - 0.5 * e), r2.sqrt()))
}

/// Sum of squared geometric residuals `(|p − c| − R)²` of `points` about a circle.
pub(crate) fn circle_sse(points: &[Point2], c: Point2, r: f64) -> f64 {
    points.iter().map(|p| ((p - c).norm() - r).powi(2)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_fit_is_exact_on_exact_data() {
        let pts: Vec<Point2> = (0..50)
            .map(|k| {
                let t = 0.1 + 0.05 * k as f64;
                Point2::new(3.0 + 7.0 * t.cos(), -2.0 + 7.0 * t.sin())
            })
            .collect();
        let (c, r) = fit_circle(&pts).unwrap();
        assert!((c - Point2::new(3.0, -2.0)).norm() < 1e-9 && (r - 7.0).abs() < 1e-9);
        assert!(solve3(
            [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]],
            [1.0; 3]
        )
        .is_none());
    }
}
