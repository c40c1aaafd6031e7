//! Sub-pixel edge localisation of a converged contour.
//!
//! A DRLSE front settles where its forces balance, not exactly on the image edge: the balloon
//! term α g pushes it past the edge by a fraction of a pixel, and the weighted-length term
//! λ δ(φ) div(g ∇φ/|∇φ|) pulls it toward the centre of curvature (Li et al., IEEE TIP 2010,
//! Eq. 30). For measurements at the 0.5 px level (corneal thickness, scleral thickness, radii
//! over a 3 mm zone) that bias matters, so the contour is moved, vertex by vertex, onto the
//! nearest edge along its normal, located as the maximum of the directional derivative of the
//! Gaussian-smoothed image (Canny 1986's edge criterion: the zero crossing of the second
//! derivative along the gradient), with a parabolic fit through the three samples around the
//! maximum for sub-sample precision. The shifts are then median-filtered along the contour so
//! one noisy profile cannot make a spike, and bounded by `max_shift_px`: the level set decides
//! *which* edge, this step only *where exactly*.
//!
//! [`EdgeLocator::Step`] locates each edge instead by a least-squares fit of a blurred step to
//! the whole profile ([`fit_step`]). The derivative peak reads three samples around one
//! maximum of a profile smoothed over half a pixel, so texture and noise next to the edge move
//! it; the step fit weighs all the samples of the ±3 px profile (and a layer's skewed edge
//! moves it less), at about ten times the cost.

use eyeforge_core::{Grid2, Point2, Vector2};

use crate::Contour;

/// Parameters of [`refine_to_edges`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeRefine {
    /// Largest displacement of a vertex along its normal, pixels (> 0).
    pub max_shift_px: f64,
    /// Gaussian σ of the profile smoothing across the edge, pixels.
    pub sigma_px: f64,
    /// Half-width, in vertices, of the median filter of the shifts along the contour.
    pub median_half_window: usize,
    /// How each vertex's edge is located along its normal.
    pub locator: EdgeLocator,
}

/// How [`refine_to_edges`] locates the edge across a vertex.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum EdgeLocator {
    /// The maximum of the profile's smoothed derivative, with a parabolic sub-sample fit
    /// (Canny 1986).
    #[default]
    Peak,
    /// The centre of a blurred step fitted to the whole profile ([`fit_step`]).
    Step,
}

impl Default for EdgeRefine {
    fn default() -> Self {
        Self {
            max_shift_px: 1.0,
            sigma_px: 0.5,
            median_half_window: 4,
            locator: EdgeLocator::Peak,
        }
    }
}

/// What [`refine_to_edges`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EdgeRefineStats {
    /// Vertices considered.
    pub vertices: usize,
    /// Vertices whose profile had an edge of the contour's polarity within the shift bound.
    pub located: usize,
    /// Median of the applied shifts, pixels (positive = along the outward normal).
    pub median_shift_px: f64,
}

/// Bilinear sample of `img` at `(x, y)` (pixel centres at integers), clamped to the border.
pub fn bilinear(img: &Grid2<f32>, x: f64, y: f64) -> f64 {
    let (rows, cols) = (img.rows(), img.cols());
    if rows == 0 || cols == 0 {
        return 0.0;
    }
    let x = x.clamp(0.0, (cols - 1) as f64);
    let y = y.clamp(0.0, (rows - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(cols - 1), (y0 + 1).min(rows - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let g = |r: usize, c: usize| f64::from(img[(r, c)]);
    let top = g(y0, x0) * (1.0 - fx) + g(y0, x1) * fx;
    let bot = g(y1, x0) * (1.0 - fx) + g(y1, x1) * fx;
    top * (1.0 - fy) + bot * fy
}

/// Outward unit normal at vertex `i` of a closed polyline whose interior lies to the left of
/// its direction of travel in `(x, y)` (positive signed area; holes are traversed the other
/// way, so "outward" is away from the region either way).
fn normal(pts: &[Point2], i: usize) -> Option<Vector2> {
    let n = pts.len();
    let t = pts[(i + 1) % n] - pts[(i + n - 1) % n];
    let len = t.norm();
    (len > 1e-12).then(|| Vector2::new(t.y, -t.x) / len)
}

/// Moves every vertex of `contours` onto the nearest image edge along its normal (see the
/// module documentation), in place. `image` is the channel the level set ran on. The edge
/// polarity (whether the image gets brighter or darker going outward) is taken from the
/// majority of the vertices of each contour, and only edges of that polarity are accepted.
pub fn refine_to_edges(
    contours: &mut [Contour],
    image: &Grid2<f32>,
    p: &EdgeRefine,
) -> EdgeRefineStats {
    refine_to_edges_weighted(contours, image, p, &|_| 1.0)
}

/// [`refine_to_edges`] with each vertex's shift scaled by `weight(vertex)`, clamped to
/// `[0, 1]`: a weight that ramps from 0 to 1 refines one stretch of a contour and leaves the
/// rest where it is, with no step between them. The polarity is still taken from the whole
/// contour, and the median filter runs before the weighting, so a vertex's shift does not
/// depend on where the ramp lies.
pub fn refine_to_edges_weighted(
    contours: &mut [Contour],
    image: &Grid2<f32>,
    p: &EdgeRefine,
    weight: &dyn Fn(Point2) -> f64,
) -> EdgeRefineStats {
    let mut stats = EdgeRefineStats::default();
    if !(p.max_shift_px > 0.0 && p.sigma_px > 0.0) || image.rows() < 2 || image.cols() < 2 {
        return stats;
    }
    let h = 0.25; // sample step along the normal, px
    let reach = p.max_shift_px + 3.0 * p.sigma_px + 2.0 * h;
    let m = (reach / h).ceil() as isize;
    let len = (2 * m + 1) as usize;
    let sig = p.sigma_px / h;
    let kr = (3.0 * sig).ceil() as isize;
    let kernel: Vec<f64> = (-kr..=kr)
        .map(|k| (-0.5 * (k as f64 / sig).powi(2)).exp())
        .collect();
    let ksum: f64 = kernel.iter().sum();
    let lim = (p.max_shift_px / h).floor() as isize;
    // The sample positions along the normal, px.
    let offsets: Vec<f64> = (0..len).map(|k| (k as isize - m) as f64 * h).collect();
    let mut all_shifts = Vec::new();
    for c in contours.iter_mut() {
        let n = c.points.len();
        if n < 3 {
            continue;
        }
        stats.vertices += n;
        // (position of the derivative peak in px, signed peak derivative) per vertex.
        let mut found: Vec<Option<(f64, f64)>> = vec![None; n];
        let mut prof = vec![0.0; len];
        let mut smooth = vec![0.0; len];
        for (i, slot) in found.iter_mut().enumerate() {
            let Some(nv) = normal(&c.points, i) else {
                continue;
            };
            let tv = Vector2::new(-nv.y, nv.x);
            let p0 = c.points[i];
            // The image at offset `t` along the normal, averaged over three parallel profiles.
            let across = |t: f64| {
                let q = p0 + nv * t;
                (bilinear(image, q.x - tv.x, q.y - tv.y)
                    + bilinear(image, q.x, q.y)
                    + bilinear(image, q.x + tv.x, q.y + tv.y))
                    / 3.0
            };
            for (v, &t) in prof.iter_mut().zip(&offsets) {
                *v = across(t);
            }
            if p.locator == EdgeLocator::Step {
                // Fit, then fit again on the profile sampled about the first estimate, so that
                // the window is centred on the edge (see `fit_step`).
                let Some((t1, _)) = fit_step(&offsets, &prof) else {
                    continue;
                };
                if t1.abs() > p.max_shift_px + 0.5 {
                    continue;
                }
                let again: Vec<f64> = offsets.iter().map(|&t| across(t1 + t)).collect();
                if let Some((t2, contrast)) = fit_step(&offsets, &again) {
                    let t = t1 + t2;
                    if t.abs() <= p.max_shift_px {
                        *slot = Some((t, contrast));
                    }
                }
                continue;
            }
            for (k, s) in smooth.iter_mut().enumerate() {
                let mut acc = 0.0;
                for (j, w) in kernel.iter().enumerate() {
                    let idx = (k as isize + j as isize - kr).clamp(0, len as isize - 1);
                    acc += w * prof[idx as usize];
                }
                *s = acc / ksum;
            }
            let d = |k: isize| -> f64 {
                let (a, b) = ((m + k - 1) as usize, (m + k + 1) as usize);
                (smooth[b] - smooth[a]) / (2.0 * h)
            };
            // Strongest derivative peak within the shift bound.
            let mut best: Option<(isize, f64)> = None;
            for k in -lim..=lim {
                let v = d(k).abs();
                if v >= d(k - 1).abs() && v > d(k + 1).abs() && best.is_none_or(|b| v > b.1) {
                    best = Some((k, v));
                }
            }
            if let Some((k, _)) = best {
                let (a, b, cc) = (d(k - 1).abs(), d(k).abs(), d(k + 1).abs());
                let den = a - 2.0 * b + cc;
                let off = if den < 0.0 { 0.5 * (a - cc) / den } else { 0.0 };
                *slot = Some(((k as f64 + off.clamp(-0.5, 0.5)) * h, d(k)));
            }
        }
        let pos = found.iter().flatten().filter(|f| f.1 > 0.0).count();
        let neg = found.iter().flatten().filter(|f| f.1 < 0.0).count();
        let polarity = if pos >= neg { 1.0 } else { -1.0 };
        let raw: Vec<Option<f64>> = found
            .iter()
            .map(|f| f.and_then(|(t, dv)| (dv * polarity > 0.0).then_some(t)))
            .collect();
        stats.located += raw.iter().flatten().count();
        let w = p.median_half_window.min((n - 1) / 2);
        let mut shifted = c.points.clone();
        for i in 0..n {
            let mut win: Vec<f64> = (0..=2 * w)
                .filter_map(|j| raw[(i + n + j - w) % n])
                .collect();
            if win.len() <= w {
                continue; // most of the neighbourhood has no edge: leave the vertex
            }
            win.sort_by(f64::total_cmp);
            let wt = weight(c.points[i]);
            let wt = if wt.is_nan() { 0.0 } else { wt.clamp(0.0, 1.0) };
            let s = wt * win[win.len() / 2].clamp(-p.max_shift_px, p.max_shift_px);
            if wt == 0.0 {
                continue;
            }
            if let Some(nv) = normal(&c.points, i) {
                shifted[i] = c.points[i] + nv * s;
                all_shifts.push(s);
            }
        }
        // Shifts along crossing normals (a sharp tip, a layer thinner than two shifts) can fold
        // the polygon: undo the shifts around every crossing until it is simple again.
        for _ in 0..6 {
            let bad = crossing_edges(&shifted);
            if bad.is_empty() {
                break;
            }
            for e in bad {
                for j in 0..6 {
                    let v = (e + n + j - 2) % n;
                    shifted[v] = c.points[v];
                }
            }
        }
        if crossing_edges(&shifted).is_empty() {
            c.points = shifted;
        }
    }
    if !all_shifts.is_empty() {
        all_shifts.sort_by(f64::total_cmp);
        stats.median_shift_px = all_shifts[all_shifts.len() / 2];
    }
    stats
}

/// Levenberg–Marquardt fit of the Gaussian-blurred step `a + b Φ((s − s₀)/w)` (Φ the standard
/// normal distribution function) to the profile `(s, x)`, starting from `s₀ = 0`, `w = 0.7` px
/// and the mean levels of the profile's outer quarters. Locating an edge by fitting an edge
/// model goes back to Hueckel (1971). For a straight edge under a Gaussian blur the model is
/// exact, so the fitted centre is unbiased wherever the window lies; under another symmetric
/// blur it is unbiased when the window is centred on the edge, which is why
/// [`refine_to_edges`] fits twice, the second time on the profile sampled about the first
/// estimate. Returns `(s₀, b)`, the edge position and its signed contrast, when the fit
/// converged with a blur width `w` in (0.05, 3) px.
pub fn fit_step(s: &[f64], x: &[f64]) -> Option<(f64, f64)> {
    use nalgebra::{Matrix4, Vector4};
    let n = s.len().min(x.len());
    if n < 5 {
        return None;
    }
    let (s, x) = (&s[..n], &x[..n]);
    let k = (n / 4).max(1);
    let lo = x[..k].iter().sum::<f64>() / k as f64;
    let hi = x[n - k..].iter().sum::<f64>() / k as f64;
    if hi == lo {
        return None;
    }
    let model = |p: &Vector4<f64>, si: f64| {
        let u = (si - p[2]) / p[3];
        let cdf = 0.5 * (1.0 + erf(u / std::f64::consts::SQRT_2));
        let pdf = (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
        (
            p[0] + p[1] * cdf,
            Vector4::new(1.0, cdf, -p[1] * pdf / p[3], -p[1] * pdf * u / p[3]),
        )
    };
    let cost = |p: &Vector4<f64>| -> f64 {
        s.iter()
            .zip(x)
            .map(|(&si, &xi)| (model(p, si).0 - xi).powi(2))
            .sum()
    };
    let mut p = Vector4::new(lo, hi - lo, 0.0, 0.7);
    let mut c = cost(&p);
    let mut lambda = 1e-3;
    for _ in 0..100 {
        let (mut jtj, mut jtr) = (Matrix4::<f64>::zeros(), Vector4::<f64>::zeros());
        for (&si, &xi) in s.iter().zip(x) {
            let (f, g) = model(&p, si);
            jtj += g * g.transpose();
            jtr += g * (f - xi);
        }
        let mut a = jtj;
        for d in 0..4 {
            a[(d, d)] += lambda * jtj[(d, d)].max(1e-12);
        }
        let Some(step) = a.lu().solve(&(-jtr)) else {
            break;
        };
        let q = p + step;
        let cq = if q[3] > 0.0 { cost(&q) } else { f64::INFINITY };
        if cq < c {
            let done = step.norm() < 1e-7 * (1.0 + p.norm());
            p = q;
            c = cq;
            lambda = (lambda * 0.3).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                break;
            }
        }
    }
    (p.iter().all(|v| v.is_finite()) && p[3] > 0.05 && p[3] < 3.0).then_some((p[2], p[1]))
}

/// The error function, by Abramowitz & Stegun 7.1.26 (absolute error below 1.5 · 10⁻⁷).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let y = 1.0 - poly * (-x * x).exp();
    if x < 0.0 {
        -y
    } else {
        y
    }
}

/// Whether segments `ab` and `cd` intersect (touching counts).
pub(crate) fn segments_cross(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let orient = |p: Point2, q: Point2, r: Point2| (q - p).perp(&(r - p));
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: Point2, q: Point2, r: Point2, o: f64| {
        o == 0.0
            && r.x >= p.x.min(q.x)
            && r.x <= p.x.max(q.x)
            && r.y >= p.y.min(q.y)
            && r.y <= p.y.max(q.y)
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// First edges (index of their first vertex) of every pair of non-adjacent edges of the closed
/// polygon that intersect, found with a uniform bucket grid (linear time for a contour whose
/// edges are about a pixel long).
pub(crate) fn crossing_edges(p: &[Point2]) -> Vec<usize> {
    let n = p.len();
    if n < 4 {
        return Vec::new();
    }
    let (mut lo, mut hi) = (p[0], p[0]);
    let mut total = 0.0;
    for i in 0..n {
        let q = p[i];
        lo = Point2::new(lo.x.min(q.x), lo.y.min(q.y));
        hi = Point2::new(hi.x.max(q.x), hi.y.max(q.y));
        total += (p[(i + 1) % n] - q).norm();
    }
    let cell = (2.0 * total / n as f64).max(1e-9);
    let nx = (((hi.x - lo.x) / cell) as usize + 1).min(4096);
    let ny = (((hi.y - lo.y) / cell) as usize + 1).min(4096);
    let cx = |x: f64| (((x - lo.x) / cell) as usize).min(nx - 1);
    let cy = |y: f64| (((y - lo.y) / cell) as usize).min(ny - 1);
    let mut buckets: std::collections::HashMap<(usize, usize), Vec<usize>> =
        std::collections::HashMap::new();
    for i in 0..n {
        let (a, b) = (p[i], p[(i + 1) % n]);
        for gx in cx(a.x.min(b.x))..=cx(a.x.max(b.x)) {
            for gy in cy(a.y.min(b.y))..=cy(a.y.max(b.y)) {
                buckets.entry((gx, gy)).or_default().push(i);
            }
        }
    }
    let mut bad = std::collections::BTreeSet::new();
    for edges in buckets.values() {
        for (k, &i) in edges.iter().enumerate() {
            for &j in &edges[k + 1..] {
                let adjacent = (i + 1) % n == j || (j + 1) % n == i || i == j;
                if !adjacent && segments_cross(p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]) {
                    bad.insert(i);
                    bad.insert(j);
                }
            }
        }
    }
    bad.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disk of radius `r` centred at `c`, rendered with exact area coverage (16× supersampled)
    /// and blurred by nothing: its edge is the circle itself.
    fn disk(size: usize, c: Point2, r: f64, inside: f32, outside: f32) -> Grid2<f32> {
        let mut g = Grid2::new(size, size, outside);
        for row in 0..size {
            for col in 0..size {
                let mut cov = 0.0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let x = col as f64 - 0.375 + 0.25 * sx as f64;
                        let y = row as f64 - 0.375 + 0.25 * sy as f64;
                        if (Point2::new(x, y) - c).norm() <= r {
                            cov += 1.0 / 16.0;
                        }
                    }
                }
                g[(row, col)] = outside + (inside - outside) * cov as f32;
            }
        }
        g
    }

    fn circle(c: Point2, r: f64, n: usize) -> Contour {
        Contour {
            points: (0..n)
                .map(|k| {
                    let t = std::f64::consts::TAU * k as f64 / n as f64;
                    c + Vector2::new(r * t.cos(), r * t.sin())
                })
                .collect(),
            hole: false,
        }
    }

    fn mean_radius(c: &Contour, centre: Point2) -> f64 {
        c.points.iter().map(|p| (p - centre).norm()).sum::<f64>() / c.points.len() as f64
    }

    #[test]
    fn an_offset_circle_moves_onto_the_disk_edge() {
        let centre = Point2::new(40.3, 39.6);
        let img = disk(80, centre, 25.0, 200.0, 20.0);
        for start in [24.4, 25.6] {
            let mut cs = vec![circle(centre, start, 200)];
            let st = refine_to_edges(&mut cs, &img, &EdgeRefine::default());
            let r = mean_radius(&cs[0], centre);
            assert!((r - 25.0).abs() < 0.05, "start {start}: radius {r}");
            assert_eq!(st.located, 200);
            // and the reverse polarity (dark disk on a light ground) works the same
            let inv = img.map(|&v| 220.0 - v);
            let mut cs = vec![circle(centre, start, 200)];
            refine_to_edges(&mut cs, &inv, &EdgeRefine::default());
            let r = mean_radius(&cs[0], centre);
            assert!(
                (r - 25.0).abs() < 0.05,
                "inverse, start {start}: radius {r}"
            );
        }
    }

    #[test]
    fn crossings_are_found_and_simple_polygons_pass() {
        let square = [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)];
        let sq: Vec<Point2> = square.iter().map(|&(x, y)| Point2::new(x, y)).collect();
        assert!(crossing_edges(&sq).is_empty());
        let bow: Vec<Point2> = [(0.0, 0.0), (4.0, 4.0), (4.0, 0.0), (0.0, 4.0)]
            .iter()
            .map(|&(x, y)| Point2::new(x, y))
            .collect();
        assert_eq!(crossing_edges(&bow), vec![0, 2]);
        let c = circle(Point2::new(10.0, 10.0), 5.0, 300);
        assert!(crossing_edges(&c.points).is_empty());
    }

    #[test]
    fn a_thin_sliver_is_not_folded() {
        // A 1.2 px wide bar: the edges of its two long sides pull the vertices toward each
        // other's side; whatever moves, the result stays a simple polygon.
        let mut img = Grid2::new(40, 60, 0.0f32);
        for r in 19..=20 {
            for c in 10..50 {
                img[(r, c)] = 255.0;
            }
        }
        let mut pts = Vec::new();
        for k in 0..=40 {
            pts.push(Point2::new(10.0 + k as f64, 18.4));
        }
        for k in (0..=40).rev() {
            pts.push(Point2::new(10.0 + k as f64, 21.6));
        }
        pts.reverse();
        let mut cs = vec![Contour {
            points: pts,
            hole: false,
        }];
        refine_to_edges(
            &mut cs,
            &img,
            &EdgeRefine {
                max_shift_px: 2.0,
                ..EdgeRefine::default()
            },
        );
        assert!(crossing_edges(&cs[0].points).is_empty());
    }

    #[test]
    fn shifts_are_bounded_and_a_flat_image_changes_nothing() {
        let centre = Point2::new(40.0, 40.0);
        let img = disk(80, centre, 25.0, 200.0, 20.0);
        let mut cs = vec![circle(centre, 22.0, 100)];
        refine_to_edges(&mut cs, &img, &EdgeRefine::default());
        let r = mean_radius(&cs[0], centre);
        assert!((22.0..=23.0 + 1e-9).contains(&r), "{r}");
        let flat = Grid2::new(80, 80, 7.0f32);
        let mut cs = vec![circle(centre, 22.0, 100)];
        let before = cs[0].clone();
        let st = refine_to_edges(&mut cs, &flat, &EdgeRefine::default());
        assert_eq!(cs[0], before);
        assert_eq!(st.located, 0);
    }
    #[test]
    fn a_weight_refines_one_half_and_ramps_between() {
        // A circle 0.6 px inside the disk's edge; weight 1 right of x = 45, 0 left of x = 35,
        // linear between: each vertex moves by its weight times its full shift, so the right
        // half lands on the edge, the left half stays and the ramp moves part way.
        let centre = Point2::new(40.0, 40.0);
        let img = disk(80, centre, 25.0, 200.0, 20.0);
        let before = vec![circle(centre, 24.4, 400)];
        let mut full = before.clone();
        refine_to_edges(&mut full, &img, &EdgeRefine::default());
        let mut cs = before.clone();
        let wt = |p: Point2| (p.x - 35.0) / 10.0;
        refine_to_edges_weighted(&mut cs, &img, &EdgeRefine::default(), &wt);
        let (mut right, mut n) = (0.0, 0);
        for ((p, q), f) in cs[0]
            .points
            .iter()
            .zip(&before[0].points)
            .zip(&full[0].points)
        {
            let w = wt(*q).clamp(0.0, 1.0);
            let expect = q + (f - q) * w;
            assert!(
                (p - expect).norm() < 1e-12,
                "at x = {:.1}: {p} against {expect}",
                q.x
            );
            if w == 1.0 {
                right += (p - centre).norm();
                n += 1;
            }
        }
        let right = right / n as f64;
        assert!((right - 25.0).abs() < 0.05, "right half radius {right}");
        // A weight of 1 everywhere is refine_to_edges itself.
        let mut b = before.clone();
        refine_to_edges_weighted(&mut b, &img, &EdgeRefine::default(), &|_| 1.0);
        assert_eq!(full, b);
    }

    /// The step fit finds a known sub-pixel edge of an ideal blurred step exactly, and one
    /// under a ripple to within it.
    #[test]
    fn the_step_fit_finds_a_blurred_edge() {
        let s: Vec<f64> = (0..=24).map(|k| -3.0 + 0.25 * k as f64).collect();
        for &e in &[-0.8, -0.3, 0.0, 0.37, 1.1] {
            for &(lo, hi) in &[(0.1, 0.9), (200.0, 20.0)] {
                let x: Vec<f64> = s
                    .iter()
                    .map(|&si| {
                        lo + (hi - lo)
                            * 0.5
                            * (1.0 + erf((si - e) / (0.6 * std::f64::consts::SQRT_2)))
                    })
                    .collect();
                let (s0, b) = fit_step(&s, &x).unwrap();
                assert!((s0 - e).abs() < 1e-5, "edge {e}: fitted {s0}");
                assert!(
                    (b - (hi - lo)).abs() < 1e-4 * (hi - lo).abs(),
                    "contrast {b}"
                );
            }
        }
        let x: Vec<f64> = s
            .iter()
            .enumerate()
            .map(|(k, &si)| {
                let ripple = if k % 2 == 0 { 0.02 } else { -0.02 };
                0.5 * (1.0 + erf((si - 0.4) / (0.8 * std::f64::consts::SQRT_2))) + ripple
            })
            .collect();
        let (s0, _) = fit_step(&s, &x).unwrap();
        assert!((s0 - 0.4).abs() < 0.1, "{s0}");
        assert!(
            fit_step(&s, &vec![5.0; s.len()]).is_none(),
            "a flat profile has no edge"
        );
    }

    /// The step locator puts an offset circle on a blurred disk's edge, in both polarities.
    #[test]
    fn the_step_locator_moves_an_offset_circle_onto_the_disk_edge() {
        let centre = Point2::new(40.3, 39.6);
        let sharp = disk(80, centre, 25.0, 200.0, 20.0);
        // A 3-tap binomial blur, rows then columns: a symmetric blur of about 0.7 px.
        let mut img = sharp.clone();
        for _ in 0..2 {
            let prev = img.clone();
            for r in 1..79 {
                for c in 1..79 {
                    img[(r, c)] =
                        0.25 * prev[(r - 1, c)] + 0.5 * prev[(r, c)] + 0.25 * prev[(r + 1, c)];
                }
            }
            let prev = img.clone();
            for r in 1..79 {
                for c in 1..79 {
                    img[(r, c)] =
                        0.25 * prev[(r, c - 1)] + 0.5 * prev[(r, c)] + 0.25 * prev[(r, c + 1)];
                }
            }
        }
        let p = EdgeRefine {
            locator: EdgeLocator::Step,
            ..EdgeRefine::default()
        };
        for start in [24.3, 25.7] {
            for image in [img.clone(), img.map(|&v| 220.0 - v)] {
                let mut cs = vec![circle(centre, start, 200)];
                let st = refine_to_edges(&mut cs, &image, &p);
                let r = mean_radius(&cs[0], centre);
                assert!((r - 25.0).abs() < 0.05, "start {start}: radius {r}");
                assert_eq!(st.located, 200);
            }
        }
    }
}
