//! The best-fit sphere of a surface of revolution near its apex, the one definition of the
//! corneal and lens radii used by the model's measurements and by the phantom's truth; the
//! equator of a profile, the one definition of the equatorial radius used by the model's scale,
//! its measurements and the phantom's truth; and the wall thicknesses at the equator and at the
//! posterior pole, also shared by the model and the truth.

use crate::Point2;

/// Radius of the best-fit sphere, centred on the axis, to meridional points `(r, z)` of a
/// surface of revolution (`r` may be signed: only `r²` enters), in the units of the points.
///
/// This is the keratometric "best-fit sphere over the central zone" (the caller selects the
/// zone, e.g. `|r| ≤ 1.5 mm` for the central 3 mm): the circle `r² + (z − z_c)² = R²` with its
/// centre `(0, z_c)` on the axis that minimises the geometric residuals `√(r² + (z − z_c)²) − R`.
/// It starts from the algebraic (Kåsa 1976) solution of `r² + z² = 2 z_c z + (R² − z_c²)`,
/// refines it by Gauss–Newton on the geometric residuals (the algebraic fit is biased on short,
/// noisy arcs), and then trims outliers: points whose residual exceeds
/// `max(3 × 1.4826 × MAD, 1e-9 × R)` are dropped and the fit repeated (up to 3 rounds), so a
/// local bump of a segmented contour does not bend the radius.
///
/// The result is signed like the schematic-eye radii: positive when the centre of curvature
/// lies at larger `z` than the surface (posterior, for `z` toward the posterior pole), negative
/// otherwise. `None` for fewer than 4 points, a degenerate fit or a non-finite result.
pub fn axial_sphere_radius(points: &[Point2]) -> Option<f64> {
    let pts: Vec<Point2> = points
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    let ((zc, r), used) = trimmed(
        pts,
        4,
        sphere_fit,
        |&(zc, r), p| (p.x * p.x + (p.y - zc).powi(2)).sqrt() - r,
        |&(_, r)| 1e-9 * r,
    )?;
    let zm = mean_z(&used);
    let signed = if zc > zm { r } else { -r };
    signed.is_finite().then_some(signed)
}

/// Half-width of the central zone (`|r| ≤` this, mm) over which [`axial_sphere_radius`] fits
/// the corneal and lens radii: the central 3 mm (`1.5`), except that the anterior lens surface
/// is fitted only where it is clear of the iris, `min(1.5, pupil_radius − 0.25)` and at least
/// `0.5`. Where the pupil margin rests on the lens, a segmented lens outline is pulled toward
/// the iris over a few tenths of a millimetre around the contact; inside a 3 mm zone that
/// bends the fitted radius by tens of percent. `pupil_radius` is `None` when there is no iris.
/// The model's measurements and the phantom's truth both take their zone from here.
pub fn radius_zone(lens_anterior: bool, pupil_radius: Option<f64>) -> f64 {
    match (lens_anterior, pupil_radius) {
        (true, Some(rp)) if rp.is_finite() => (rp - 0.25).clamp(0.5, 1.5),
        _ => 1.5,
    }
}

/// The outlier trimming shared by the fits here: fit `pts`, drop the points whose residual
/// exceeds `max(3 × 1.4826 × MAD, floor(fit))`, fit again, up to 3 rounds. Returns the last fit
/// with the points it was made from; `None` when fewer than `min_points` remain or a fit fails.
fn trimmed<F>(
    mut pts: Vec<Point2>,
    min_points: usize,
    fit: impl Fn(&[Point2]) -> Option<F>,
    residual: impl Fn(&F, &Point2) -> f64,
    floor: impl Fn(&F) -> f64,
) -> Option<(F, Vec<Point2>)> {
    let mut last = None;
    for _ in 0..4 {
        if pts.len() < min_points {
            return None;
        }
        let f = fit(&pts)?;
        let res: Vec<f64> = pts.iter().map(|p| residual(&f, p)).collect();
        let mut abs: Vec<f64> = res.iter().map(|x| x.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let cut = (3.0 * 1.4826 * abs[abs.len() / 2]).max(floor(&f));
        let kept: Vec<Point2> = pts
            .iter()
            .zip(&res)
            .filter(|(_, e)| e.abs() <= cut)
            .map(|(p, _)| *p)
            .collect();
        if kept.len() == pts.len() {
            return Some((f, pts));
        }
        last = Some((f, std::mem::replace(&mut pts, kept)));
    }
    last
}

fn mean_z(pts: &[Point2]) -> f64 {
    pts.iter().map(|p| p.y).sum::<f64>() / pts.len() as f64
}

/// Geometric circle fit with the centre on the axis: `(z_c, R)`.
fn sphere_fit(pts: &[Point2]) -> Option<(f64, f64)> {
    let zm = mean_z(pts);
    // Algebraic start, in z relative to its mean: r² + w² = 2 a w + K, w = z − zm.
    let (mut sww, mut sw, mut n, mut sq, mut sqw) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let w = p.y - zm;
        let q = p.x * p.x + w * w;
        sww += w * w;
        sw += w;
        n += 1.0;
        sq += q;
        sqw += q * w;
    }
    // [2 sww, sw; 2 sw, n] [a; K] = [sqw; sq]
    let det = 2.0 * sww * n - 2.0 * sw * sw;
    // A NaN determinant is as degenerate as a zero one.
    if det.is_nan() || det.abs() <= 1e-300 {
        return None;
    }
    let a = (sqw * n - sw * sq) / det;
    let k = (2.0 * sww * sq - 2.0 * sw * sqw) / det;
    let r2 = k + a * a;
    if r2.is_nan() || r2 <= 0.0 {
        return None;
    }
    let (mut c, mut r) = (a, r2.sqrt());
    // Gauss–Newton on e_i = d_i − R, d_i = √(r_i² + (w_i − c)²).
    for _ in 0..20 {
        let (mut jtj, mut jte) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
        for p in pts {
            let w = p.y - zm;
            let d = (p.x * p.x + (w - c).powi(2)).sqrt();
            if d < 1e-300 {
                continue;
            }
            let e = d - r;
            let j = [-(w - c) / d, -1.0];
            for u in 0..2 {
                for v in 0..2 {
                    jtj[u][v] += j[u] * j[v];
                }
                jte[u] += j[u] * e;
            }
        }
        let det = jtj[0][0] * jtj[1][1] - jtj[0][1] * jtj[1][0];
        if det.is_nan() || det.abs() <= 1e-300 {
            break;
        }
        let dc = -(jtj[1][1] * jte[0] - jtj[0][1] * jte[1]) / det;
        let dr = -(jtj[0][0] * jte[1] - jtj[1][0] * jte[0]) / det;
        c += dc;
        r += dr;
        if dc.abs() + dr.abs() < 1e-13 * r.abs().max(1.0) {
            break;
        }
    }
    (r.is_finite() && r > 0.0 && c.is_finite()).then_some((c + zm, r))
}

/// Fraction of the largest radius that the equator fit uses on each side of it (in `z`).
pub const EQUATOR_WINDOW: f64 = 0.5;

/// The equator of a meridional profile: `(r_e, z_e)`, the largest distance from the axis of
/// the smooth curve through the points `(r, z)` (`r ≥ 0`) near their largest `r`, robust to
/// tissue stuck to the globe.
///
/// Beyond Dai et al. 2010, whose Eq. 15–16 take the equatorial circumference of the slice as
/// given: a single contour point, the plain maximum of `r`, moves with every bulge of a segmented
/// outline. Here the points with `|z − z_max| ≤` [`EQUATOR_WINDOW`] `× r_max` around the point of
/// largest `r` (half the globe's length for a round globe) are fitted by least squares with the
/// conic of revolution `r² = a + b w + c w²` (`w = z − z_max`: an ellipse with its axes along
/// and across the axis, exact for an ellipsoidal globe) by least trimmed squares
/// (`lts_conic`). The window is wide and the fit trims 40 % of the points so that a fragment
/// of muscle or fat held against the wall over a few millimetres, along which the segmented
/// outline runs a pixel or two outside the sclera, is a minority the fit ignores.
/// The result is the conic's vertex `(√(a − b²/4c), −b/2c)` when it is an ellipse (`c < 0`)
/// whose vertex lies inside the window, else the fitted value at the window end of largest
/// fitted `r`; or the largest sample itself when that is not above the fitted value (on a
/// smooth profile the widest sample is exact).
/// `None` for fewer than 5 usable points or a degenerate fit.
pub fn equator(points: &[Point2]) -> Option<(f64, f64)> {
    let pts: Vec<Point2> = points
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    let top = pts.iter().copied().max_by(|a, b| a.x.total_cmp(&b.x))?;
    if top.x <= 0.0 {
        return None;
    }
    let half = EQUATOR_WINDOW * top.x;
    let win: Vec<Point2> = pts
        .into_iter()
        .filter(|p| (p.y - top.y).abs() <= half)
        .collect();
    let sq = conic_r;
    let coef = lts_conic(&win, top.y, 1e-9 * top.x)?;
    let [_, b, c] = coef;
    let w = if c < 0.0 && (-b / (2.0 * c)).abs() <= half {
        -b / (2.0 * c)
    } else if sq(&coef, half) >= sq(&coef, -half) {
        half
    } else {
        -half
    };
    let r = sq(&coef, w);
    if !(r.is_finite() && r > 0.0) {
        return None;
    }
    // On a smooth profile the largest sample is exact: keep it unless the fit finds it raised
    // by a bulge or noise.
    Some(if top.x <= r {
        (top.x, top.y)
    } else {
        (r, top.y + w)
    })
}

/// `r = √(a + b w + c w²)` of the conic `[a, b, c]` (0 where the square is negative).
fn conic_r(c: &[f64; 3], w: f64) -> f64 {
    (c[0] + c[1] * w + c[2] * w * w).max(0.0).sqrt()
}

/// Fraction of the points the equator's least-trimmed-squares fit keeps ([`lts_conic`]).
const LTS_KEEP: f64 = 0.6;

/// `[a, b, c]` of the conic `r² = a + b w + c w²` (`w = z − z0`) fitted to `pts` by least
/// trimmed squares ([`lts`]) with the residuals `|r − √(a + b w + c w²)|`.
/// `None` for fewer than 5 points or a singular fit.
fn lts_conic(pts: &[Point2], z0: f64, floor: f64) -> Option<[f64; 3]> {
    lts(
        pts,
        |sub| quadratic_fit(sub, z0, |q| q.x * q.x),
        |c, p| p.x - conic_r(c, p.y - z0),
        floor,
    )
}

/// Least trimmed squares (Rousseeuw 1984) of a three-parameter model, with the concentration
/// steps of FAST-LTS (Rousseeuw & Van Driessen 2006): starting from the least-squares `fit` of
/// all points, refit to the [`LTS_KEEP`] fraction of the points with the smallest `|residual|`
/// until that set no longer changes (at most 50 steps); then one reweighting step keeps every
/// point within 3 σ̂ (σ̂ from the kept residuals, with the normal consistency factor 2.16 of a
/// 60 % trim, and at least `floor`) and refits. A contiguous run of outliers on one side, up to
/// about a quarter of the points, no longer bends the fit, which a trim by the MAD of the
/// least-squares residuals cannot promise: those residuals are offset by the very bias the
/// outliers cause. `None` for fewer than 5 points or a failed fit.
fn lts(
    pts: &[Point2],
    fit: impl Fn(&[Point2]) -> Option<[f64; 3]>,
    res: impl Fn(&[f64; 3], &Point2) -> f64,
    floor: f64,
) -> Option<[f64; 3]> {
    let n = pts.len();
    if n < 5 {
        return None;
    }
    let fit_sel = |sel: &[usize]| {
        let sub: Vec<Point2> = sel.iter().map(|&i| pts[i]).collect();
        fit(&sub)
    };
    let h = ((LTS_KEEP * n as f64).ceil() as usize).clamp(5, n);
    let mut c = fit(pts)?;
    let mut sel: Vec<usize> = Vec::new();
    for _ in 0..50 {
        let mut order: Vec<(f64, usize)> = pts
            .iter()
            .enumerate()
            .map(|(i, p)| (res(&c, p).abs(), i))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut next: Vec<usize> = order[..h].iter().map(|x| x.1).collect();
        next.sort_unstable();
        if next == sel {
            break;
        }
        c = fit_sel(&next)?;
        sel = next;
    }
    let ss: f64 = sel.iter().map(|&i| res(&c, &pts[i]).powi(2)).sum::<f64>() / h as f64;
    let cut = (3.0 * 2.16 * ss.sqrt()).max(floor);
    let kept: Vec<usize> = (0..n).filter(|&i| res(&c, &pts[i]).abs() <= cut).collect();
    if kept.len() >= 5 {
        c = fit_sel(&kept)?;
    }
    c.iter().all(|v| v.is_finite()).then_some(c)
}

/// Wall thickness at the equator of a globe profile: `r_e − r_i(z_e)`, where `(r_e, z_e)` is
/// the [`equator`] of the outer profile and `r_i(z_e)` the inner profile's radius at the same
/// `z`, from the axis-aligned ellipse `r² = a + b w + c w²` fitted to the inner points within
/// the same window (`|z − z_e| ≤` [`EQUATOR_WINDOW`] `× r_e`) by least trimmed squares.
///
/// Beyond Dai et al. 2010, who do not measure the wall. At the equator both surfaces run
/// parallel to the axis, so the radial gap is the wall's normal thickness there. Both surfaces
/// come from robust fits, so the thickness follows the wall, not a local dent or bulge of it, a
/// fragment of muscle held against it, or a pocket of a segmented inner outline; the outer
/// point alone, taken against the nearest point of the raw inner outline, is not on the
/// surface where the wall bulges. `None` when either fit fails or the inner radius is not
/// inside the outer one.
pub fn equator_thickness(outer: &[Point2], inner: &[Point2]) -> Option<f64> {
    let (re, ze) = equator(outer)?;
    let half = EQUATOR_WINDOW * re;
    let win: Vec<Point2> = inner
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.x > 0.0 && (p.y - ze).abs() <= half)
        .collect();
    let ri = conic_r(&lts_conic(&win, ze, 1e-9 * re)?, 0.0);
    (ri > 0.0 && ri < re).then_some(re - ri)
}

/// Half-width of the zone about the axis (`|r| ≤` this, mm) over which [`pole`] fits a
/// profile where it crosses the axis.
pub const POLE_ZONE_MM: f64 = 3.0;

/// Where a meridional profile crosses the axis (the corneal apex, the posterior pole): `a` of
/// the even polynomial `z = a + b r² + c r⁴` fitted by least squares to the points with
/// `|r| ≤ zone`, with outliers trimmed as in [`axial_sphere_radius`] (residuals in `z` beyond
/// `3 × 1.4826 × MAD`, up to 3 rounds). A sphere of radius `R` has
/// `z = z_p ∓ r²/2R ∓ r⁴/8R³ ∓ r⁶/16R⁵ …`: the fitted crossing is within 2·10⁻⁵ mm of the
/// sphere's for `zone = 3 mm` and `R ≥ 10 mm` (the globe), and within 5·10⁻⁶ mm for
/// `zone = 1.5 mm` and `R ≥ 6 mm` (the cornea). The caller passes the part of a profile near one
/// crossing.
///
/// Beyond Dai et al. 2010. The corneal and posterior wall thicknesses are differences of two
/// surfaces' crossings: a single point on the axis would take any pocket or bump of a
/// segmented outline that happens to sit there, while the fit sets it aside and averages a slow
/// wave of the outline over the zone. (The residuals are in `z` because the profile crosses the
/// axis at right angles; in the equator's conic `r² = f(z)` a pocket on the axis has a leverage
/// that no trimming of its least-squares residuals undoes.) `r` may be signed (only `r²`
/// enters), so both halves of a section can be fitted together. `None` for fewer than 5 points
/// in the zone or a singular fit.
pub fn pole(points: &[Point2], zone: f64) -> Option<f64> {
    // (r, z) -> (z, r²): the quadratic fit's abscissa is the point's y.
    let q: Vec<Point2> = points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.x.abs() <= zone)
        .map(|p| Point2::new(p.y, p.x * p.x))
        .collect();
    let scale = q.iter().map(|p| p.x.abs()).fold(0.0, f64::max).max(1.0);
    let (c, _) = trimmed(
        q,
        5,
        |sub| quadratic_fit(sub, 0.0, |p| p.x),
        |c: &[f64; 3], p| p.x - (c[0] + c[1] * p.y + c[2] * p.y * p.y),
        |_| 1e-12 * scale,
    )?;
    c[0].is_finite().then_some(c[0])
}

/// Least-squares `[a, b, c]` of `value(p) = a + b w + c w²`, `w = z − z0`, by the normal
/// equations (w scaled to its range for conditioning).
fn quadratic_fit(pts: &[Point2], z0: f64, value: impl Fn(&Point2) -> f64) -> Option<[f64; 3]> {
    let scale = pts
        .iter()
        .map(|p| (p.y - z0).abs())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let mut m = [[0.0f64; 3]; 3];
    let mut v = [0.0f64; 3];
    for p in pts {
        let u = (p.y - z0) / scale;
        let basis = [1.0, u, u * u];
        let f = value(p);
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += basis[i] * basis[j];
            }
            v[i] += basis[i] * f;
        }
    }
    let x = solve3(m, v)?;
    Some([x[0], x[1] / scale, x[2] / (scale * scale)])
}

/// Solves a 3×3 system by Cramer's rule; `None` when it is singular.
fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    // The bound is never NaN (`max` drops a NaN operand); a NaN determinant is singular.
    if d.is_nan() || d.abs() <= 1e-12 * m[0][0].abs().max(1.0).powi(3) {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut a = m;
        for i in 0..3 {
            a[i][k] = v[i];
        }
        *o = det(a) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_zone_is_the_central_3mm_clear_of_the_iris() {
        assert_eq!(radius_zone(false, Some(1.0)), 1.5);
        assert_eq!(radius_zone(true, None), 1.5);
        assert_eq!(radius_zone(true, Some(2.5)), 1.5);
        assert!((radius_zone(true, Some(1.5)) - 1.25).abs() < 1e-12);
        assert_eq!(radius_zone(true, Some(0.6)), 0.5);
    }

    fn circle(radius: f64, zc: f64, n: usize) -> Vec<Point2> {
        half_ellipse(radius, radius, zc, n)
    }

    #[test]
    fn equator_of_a_circle_and_an_ellipse() {
        for (radius, zc) in [(12.0, 12.3), (240.0, 250.0), (1.0, -3.0)] {
            // 720 steps of a half circle: a sample lies on the equator, which is then exact.
            let (r, z) = equator(&circle(radius, zc, 720)).unwrap();
            assert!((r - radius).abs() < 1e-12 * radius, "{radius}: {r}");
            assert!((z - zc).abs() < 1e-9 * radius, "{zc}: {z}");
            // 721: none does; the largest sample is 2e-6 R short, and is kept.
            let (r, _) = equator(&circle(radius, zc, 721)).unwrap();
            assert!((r - radius).abs() < 5e-6 * radius, "{radius}: {r}");
        }
        // An ellipse with semi-axes 11 (r) and 12.5 (z).
        let e: Vec<Point2> = (0..=720)
            .map(|k| {
                let t = std::f64::consts::PI * k as f64 / 720.0;
                Point2::new(11.0 * t.sin(), 5.0 - 12.5 * t.cos())
            })
            .collect();
        let (r, z) = equator(&e).unwrap();
        assert!((r - 11.0).abs() < 1e-3, "{r}");
        assert!((z - 5.0).abs() < 1e-6, "{z}");
    }

    #[test]
    fn a_bulge_on_the_equator_does_not_move_it() {
        let radius = 240.0;
        let mut pts = circle(radius, 250.0, 1440);
        // Tissue stuck to the wall just beside the equator: 3 px outward over 12 px.
        for p in &mut pts {
            if (p.y - 256.0).abs() < 6.0 {
                p.x += 3.0;
            }
        }
        let plain = pts.iter().map(|p| p.x).fold(0.0, f64::max);
        assert!(plain > radius + 2.9);
        let (r, _) = equator(&pts).unwrap();
        assert!((r - radius).abs() < 0.05, "{r}");
        assert!(equator(&pts[..3]).is_none());
        assert!(equator(&[]).is_none());
    }

    #[test]
    fn a_long_stretch_of_muscle_beside_the_equator_does_not_move_it() {
        // A globe of 12 mm at 20 px/mm with a muscle held against it: the outline runs 1.5 px
        // outside the wall over 55 px (2.75 mm) from just anterior of the equator backwards.
        // That is more than half of a ±0.2 R window (the parabola fit used before), and a
        // minority of the ±0.5 R window of the ellipse fit.
        let radius = 240.0;
        let mut pts = circle(radius, 250.0, 2880);
        for p in &mut pts {
            if (240.0..295.0).contains(&p.y) {
                p.x += 1.5;
            }
        }
        let (r, z) = equator(&pts).unwrap();
        assert!((r - radius).abs() < 0.1, "{r}");
        assert!((z - 250.0).abs() < 5.0, "{z}");
    }

    /// The `r ≥ 0` half of an axis-aligned ellipse with semi-axes `a` (across) and `b` (along
    /// the axis) centred at `(0, zc)`, in `n` steps.
    fn half_ellipse(a: f64, b: f64, zc: f64, n: usize) -> Vec<Point2> {
        (0..=n)
            .map(|k| {
                let t = std::f64::consts::PI * k as f64 / n as f64;
                Point2::new(a * t.sin(), zc - b * t.cos())
            })
            .collect()
    }

    #[test]
    fn equator_thickness_of_two_concentric_ellipses() {
        for (a, b, t) in [(12.0, 12.5, 0.7), (11.5, 11.5, 0.55), (240.0, 250.0, 14.0)] {
            let outer = half_ellipse(a, b, 12.0, 1440);
            let inner = half_ellipse(a - t, b - t, 12.0, 1441);
            let got = equator_thickness(&outer, &inner).unwrap();
            assert!((got - t).abs() < 1e-6 * a, "{a} {b} {t}: {got}");
        }
        // No inner points in the window, or an inner wall outside the outer: None.
        let outer = half_ellipse(12.0, 12.5, 12.0, 720);
        assert!(equator_thickness(&outer, &[]).is_none());
        assert!(equator_thickness(&outer, &half_ellipse(12.5, 13.0, 12.0, 720)).is_none());
    }

    #[test]
    fn equator_thickness_ignores_a_bulge_of_the_wall_and_a_pocket_of_its_inner_outline() {
        // The phantom's wall deformation moves both surfaces together: 0.4 mm outward over
        // 2 mm of the equator. The outer fit trims the bulge, so its point is 0.4 mm inside the
        // bulged surface; the nearest point of the bulged inner outline is then 0.3 mm away,
        // not 0.7. The inner fit trims the bulge too, and the thickness is the wall's.
        let (a, b, t) = (12.0, 12.5, 0.7);
        let bulge = |mut pts: Vec<Point2>| {
            for p in &mut pts {
                if (p.y - 12.0).abs() < 1.0 {
                    p.x += 0.4;
                }
            }
            pts
        };
        let outer = bulge(half_ellipse(a, b, 12.0, 2880));
        let inner = bulge(half_ellipse(a - t, b - t, 12.0, 2880));
        let (re, _) = equator(&outer).unwrap();
        assert!((re - a).abs() < 0.01, "{re}");
        let got = equator_thickness(&outer, &inner).unwrap();
        assert!((got - t).abs() < 0.01, "{got}");
        // A pocket: the inner outline 0.25 mm short of the wall over 1 mm at the equator.
        let mut inner = half_ellipse(a - t, b - t, 12.0, 2880);
        for p in &mut inner {
            if (p.y - 12.3).abs() < 0.5 {
                p.x -= 0.25;
            }
        }
        let got = equator_thickness(&half_ellipse(a, b, 12.0, 2880), &inner).unwrap();
        assert!((got - t).abs() < 0.01, "{got}");
    }

    #[test]
    fn pole_of_a_sphere_and_of_an_outline_with_a_pocket_on_the_axis() {
        // The posterior half of spheres centred at z = 12, both halves of the section (signed r).
        let back = |radius: f64, n: usize| -> Vec<Point2> {
            (0..=n)
                .map(|k| {
                    let t =
                        -0.5 * std::f64::consts::PI + std::f64::consts::PI * k as f64 / n as f64;
                    Point2::new(radius * t.sin(), 12.0 + radius * t.cos())
                })
                .collect()
        };
        for radius in [12.0, 11.3, 10.0] {
            let got = pole(&back(radius, 2000), POLE_ZONE_MM).unwrap();
            assert!((got - (12.0 + radius)).abs() < 2e-5, "{radius}: {got}");
        }
        // An ellipsoid (11 across, 12.5 along the axis).
        let e: Vec<Point2> = half_ellipse(11.0, 12.5, 12.0, 2000)
            .into_iter()
            .filter(|p| p.y > 12.0)
            .collect();
        let got = pole(&e, POLE_ZONE_MM).unwrap();
        assert!((got - 24.5).abs() < 1e-5, "{got}");
        // Wall thickness 1.2 mm at the pole; a 0.25 mm pocket of the inner outline, 0.6 mm
        // wide, right on the axis, which a reading on the axis would take whole.
        let outer = back(12.0, 2000);
        let mut inner = back(10.8, 2000);
        for p in &mut inner {
            if p.x.abs() < 0.3 {
                p.y -= 0.25;
            }
        }
        // Corneal surfaces over the central 3 mm.
        for radius in [7.8, 6.5, 6.0] {
            let got = pole(&cap(radius, 0.3, 1.5, 300), 1.5).unwrap();
            assert!((got - 0.3).abs() < 5e-6, "{radius}: {got}");
        }
        let t = pole(&outer, POLE_ZONE_MM).unwrap() - pole(&inner, POLE_ZONE_MM).unwrap();
        assert!((t - 1.2).abs() < 0.005, "{t}");
        assert!(pole(&outer[..3], POLE_ZONE_MM).is_none());
    }

    fn cap(radius: f64, z0: f64, zone: f64, n: usize) -> Vec<Point2> {
        (0..=n)
            .map(|k| {
                let r = -zone + 2.0 * zone * k as f64 / n as f64;
                let sag = radius.signum() * (radius.abs() - (radius * radius - r * r).sqrt());
                Point2::new(r, z0 + sag)
            })
            .collect()
    }

    #[test]
    fn exact_on_spherical_caps_of_either_sign() {
        for (radius, z0) in [(7.8, 0.0), (10.2, 3.6), (-6.0, 7.4), (-6.5, 0.5)] {
            let got = axial_sphere_radius(&cap(radius, z0, 1.5, 60)).unwrap();
            assert!((got - radius).abs() < 1e-9, "{radius}: {got}");
        }
    }

    #[test]
    fn a_local_bump_is_trimmed() {
        let mut pts = cap(7.8, 0.0, 1.5, 120);
        for p in pts.iter_mut().skip(20).take(8) {
            p.y -= 0.03; // a 0.6 px dent at 20 px/mm
        }
        let got = axial_sphere_radius(&pts).unwrap();
        assert!((got - 7.8).abs() < 1e-6, "{got}");
    }

    #[test]
    fn conic_gives_a_radius_between_apex_and_zone_edge() {
        // A prolate conic (Q = −0.26) flattens away from the apex, so the best-fit sphere over
        // the zone is slightly larger than the apex radius, by well under 1 %.
        let (rad, q) = (7.8f64, -0.26f64);
        let pts: Vec<Point2> = (0..=60)
            .map(|k| {
                let r = -1.5 + 0.05 * k as f64;
                let c = 1.0 / rad;
                Point2::new(
                    r,
                    c * r * r / (1.0 + (1.0 - (1.0 + q) * c * c * r * r).sqrt()),
                )
            })
            .collect();
        let got = axial_sphere_radius(&pts).unwrap();
        assert!(got > rad && got < rad * 1.01, "{got}");
    }

    #[test]
    fn degenerate_inputs_give_none() {
        assert!(axial_sphere_radius(&[]).is_none());
        assert!(axial_sphere_radius(&cap(7.8, 0.0, 1.5, 2)).is_none());
        let flat: Vec<Point2> = (0..10).map(|k| Point2::new(k as f64, 1.0)).collect();
        assert!(axial_sphere_radius(&flat).is_none_or(|r| r.abs() > 1e6));
    }
}
