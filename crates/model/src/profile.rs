//! Half profiles: each structure's contour mapped to the model frame and folded onto the
//! meridional half-plane `r ≥ 0`.
//!
//! A contour in pixels is mapped to signed model coordinates `(s, z)` mm through the
//! [`ModelFrame`]. Two kinds of structures:
//!
//! * **Axial** (`globe_outer`, `globe_inner`, `lens`): the closed contour crosses the axis. It is
//!   cut at its most anterior and most posterior axis crossings (computed on the edges, so they
//!   lie exactly on `r = 0`) into two arcs from the anterior to the posterior crossing; the arc
//!   with the larger mean `s` is the upper half. A half profile is an open curve from `(0, z_a)`
//!   to `(0, z_p)` with `r = max(±s, 0)`; closing it along the axis gives its region.
//! * **Blobs** (`iris`, `ciliary_body`): one closed polygon per side of the axis (the side of its
//!   mean `s`; the largest polygon per side), mirrored onto `r = |s|` and oriented
//!   counter-clockwise in `(r, z)`.
//!
//! With `half = "mean"` both halves are averaged: axial halves are resampled at the same
//! arc-length fractions (they share their end points, so the mean does too); blobs are resampled
//! at equal arc length and paired with the cyclic shift that minimises the summed squared
//! distance, then averaged point by point; when that mean intersects itself (the halves too
//! different to average), the larger simple half is used, warned. When one side is missing the
//! other is used and a warning is recorded.
//!
//! An axial half profile that folds into small loops (noisy contours, or the mean of two
//! slightly different halves near a thin feature) has each loop shorter than 1 mm cut off at
//! its crossing (warned); a mean that still intersects itself is replaced by the larger simple
//! half (warned); a larger self-intersection is an error.

use eyeforge_core::polyline::{resample_closed, resample_open};
use eyeforge_core::{signed_area, Point2, Structure};
use eyeforge_geometry::{revolve_region, GeometryError, ModelFrame};

use crate::spec::HalfChoice;
use crate::ModelError;

/// Spacing of the resampled mean profiles, mm.
const MEAN_STEP_MM: f64 = 0.005;

fn dedupe(mut v: Vec<Point2>, closed: bool) -> Vec<Point2> {
    v.dedup();
    if closed {
        while v.len() > 1 && v.first() == v.last() {
            v.pop();
        }
    }
    v
}

/// The first pair of intersecting edges of the closed polygon, if any (any coordinates).
pub(crate) fn self_intersection(poly: &[Point2]) -> Option<(usize, usize)> {
    let p = dedupe(poly.to_vec(), true);
    if p.len() < 4 {
        return None;
    }
    let minx = p.iter().map(|q| q.x).fold(f64::INFINITY, f64::min);
    let shifted: Vec<Point2> = p
        .iter()
        .map(|q| Point2::new(q.x - minx + 1.0, q.y))
        .collect();
    match revolve_region(&shifted, 3) {
        Err(GeometryError::SelfIntersection { first, second }) => Some((first, second)),
        _ => None,
    }
}

fn polyline_length(p: &[Point2], closed: bool) -> f64 {
    let mut l: f64 = p.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    if closed && p.len() > 1 {
        l += (p[0] - p[p.len() - 1]).norm();
    }
    l
}

/// Folds the axial structure `poly` (pixels) onto the half-plane; see the module doc.
pub(crate) fn axial_profile(
    name: Structure,
    poly: &[Point2],
    frame: &ModelFrame,
    half: HalfChoice,
    warnings: &mut Vec<String>,
) -> Result<Vec<Point2>, ModelError> {
    let sz: Vec<(f64, f64)> = poly.iter().map(|p| frame.to_model_signed(*p)).collect();
    axial_profile_sz(name, &sz, half, warnings)
}

/// [`axial_profile`] on signed model coordinates `(s, z)`.
pub(crate) fn axial_profile_sz(
    name: Structure,
    sz: &[(f64, f64)],
    half: HalfChoice,
    warnings: &mut Vec<String>,
) -> Result<Vec<Point2>, ModelError> {
    let n = sz.len();
    let mut cross: Vec<(usize, f64)> = Vec::new(); // (edge, z)
    for i in 0..n {
        let (s0, z0) = sz[i];
        let (s1, z1) = sz[(i + 1) % n];
        if (s0 <= 0.0 && s1 > 0.0) || (s0 > 0.0 && s1 <= 0.0) {
            let f = s0 / (s0 - s1);
            cross.push((i, z0 + f * (z1 - z0)));
        }
    }
    if cross.len() < 2 {
        return Err(ModelError::BadProfile {
            name: name.to_string(),
            message: "does not cross the symmetry axis; check the contour and the axis".into(),
        });
    }
    let a = *cross.iter().min_by(|x, y| x.1.total_cmp(&y.1)).unwrap();
    let b = *cross.iter().max_by(|x, y| x.1.total_cmp(&y.1)).unwrap();
    if cross.len() > 2 {
        warnings.push(format!(
            "{name}: crosses the axis {} times; the most anterior and posterior crossings are used",
            cross.len()
        ));
    }
    // Arc 1: a → b going forward; arc 2: b → a going forward (reversed afterwards).
    let walk = |from: (usize, f64), to: (usize, f64)| -> Vec<(f64, f64)> {
        let mut v = vec![(0.0, from.1)];
        let mut k = (from.0 + 1) % n;
        loop {
            v.push(sz[k]);
            if k == to.0 {
                break;
            }
            k = (k + 1) % n;
        }
        v.push((0.0, to.1));
        v
    };
    let arc1 = walk(a, b);
    let mut arc2 = walk(b, a);
    arc2.reverse();
    let mean_s = |v: &[(f64, f64)]| v.iter().map(|p| p.0).sum::<f64>() / v.len().max(1) as f64;
    let (up, lo) = if mean_s(&arc1) >= mean_s(&arc2) {
        (arc1, arc2)
    } else {
        (arc2, arc1)
    };
    let fold = |v: &[(f64, f64)], sign: f64| -> Vec<Point2> {
        let last = v.len() - 1;
        let mut out: Vec<Point2> = Vec::with_capacity(v.len());
        for (k, &(s, z)) in v.iter().enumerate() {
            let r = (sign * s).max(0.0);
            if k == 0 || k == last {
                out.push(Point2::new(0.0, z));
            } else if r > 0.0 {
                out.push(Point2::new(r, z));
            }
        }
        dedupe(out, false)
    };
    let (u, l) = (fold(&up, 1.0), fold(&lo, -1.0));
    // The mean keeps its two halves, to fall back on when it folds.
    let (prof, halves) = match half {
        HalfChoice::Upper => (u, None),
        HalfChoice::Lower => (l, None),
        HalfChoice::Mean => {
            let len = polyline_length(&u, false).max(polyline_length(&l, false));
            let m = ((len / MEAN_STEP_MM).ceil() as usize + 1).clamp(64, 40000);
            let (ru, rl) = (resample_open(&u, m), resample_open(&l, m));
            let mut v: Vec<Point2> = ru
                .iter()
                .zip(&rl)
                .map(|(p, q)| Point2::from((p.coords + q.coords) * 0.5))
                .collect();
            v[0] = Point2::new(0.0, a.1);
            v[m - 1] = Point2::new(0.0, b.1);
            let last = v.len() - 1;
            let v: Vec<Point2> = v
                .into_iter()
                .enumerate()
                .filter(|(k, p)| *k == 0 || *k == last || p.x > 0.0)
                .map(|(_, p)| p)
                .collect();
            (dedupe(v, false), Some([u, l]))
        }
    };
    if prof.len() < 3 {
        return Err(ModelError::BadProfile {
            name: name.to_string(),
            message: "its half profile has fewer than 3 points off the axis; segment it again"
                .into(),
        });
    }
    let (mut prof, removed) = remove_small_loops(prof, LOOP_MAX_MM);
    if removed > 0 {
        warnings.push(format!(
            "{name}: {removed} small self-intersection loop(s) of its half profile cut off (each shorter than {LOOP_MAX_MM} mm)"
        ));
    }
    if let Some(halves) = halves.filter(|_| self_intersection(&prof).is_some()) {
        // Halves too different to pair by arc length (one went round a strip the other
        // crossed): the larger simple half, which covers what the other missed.
        if let Some(h) = larger_simple_half(halves.map(|h| remove_small_loops(h, LOOP_MAX_MM).0)) {
            warnings.push(format!(
                "{name}: the two halves differ too much to average (their mean intersects itself); the larger half is used"
            ));
            prof = h;
        }
    }
    if let Some((i, j)) = self_intersection(&prof) {
        return Err(ModelError::BadProfile {
            name: name.to_string(),
            message: format!(
                "its half profile intersects itself (edges {i} and {j}); clean the contour"
            ),
        });
    }
    Ok(prof)
}

/// Of two half profiles (closed along the axis), the one of larger area among those that do
/// not intersect themselves; `None` when neither is simple.
fn larger_simple_half(halves: [Vec<Point2>; 2]) -> Option<Vec<Point2>> {
    halves
        .into_iter()
        .filter(|h| h.len() >= 3 && self_intersection(h).is_none())
        .max_by(|x, y| signed_area(x).abs().total_cmp(&signed_area(y).abs()))
}

/// Longest loop of a half profile that [`remove_small_loops`] cuts off, mm.
const LOOP_MAX_MM: f64 = 1.0;

/// Cuts the small loops off an open half profile (implicitly closed along the axis): while
/// two of its edges `i < j` intersect and the path between them (vertices `i + 1 ..= j`) is
/// shorter than `max_len`, those vertices are replaced by the intersection point. Noisy
/// contours and the `mean` of two slightly different halves fold like this near thin
/// features. Returns the profile and the number of loops removed; a larger crossing is left
/// for the caller to report.
pub(crate) fn remove_small_loops(mut p: Vec<Point2>, max_len: f64) -> (Vec<Point2>, usize) {
    let mut removed = 0;
    for _ in 0..200 {
        p = dedupe(p, false);
        let n = p.len();
        let Some((i, j)) = self_intersection(&p) else {
            break;
        };
        let (i, j) = (i.min(j), i.max(j));
        if j + 1 >= n || i + 1 > j {
            break; // the closing edge along the axis: not a small loop
        }
        let len: f64 = p[i + 1..=j + 1]
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum::<f64>()
            + (p[i + 1] - p[i]).norm();
        if len > max_len {
            break;
        }
        let (a, b, c, d) = (p[i], p[i + 1], p[j], p[j + 1]);
        let (e, f) = (b - a, d - c);
        let den = e.perp(&f);
        let x = if den.abs() > 1e-300 {
            a + e * ((c - a).perp(&f) / den).clamp(0.0, 1.0)
        } else {
            Point2::from((b.coords + c.coords) * 0.5)
        };
        p.splice(i + 1..=j, [x]);
        removed += 1;
    }
    (p, removed)
}

/// Folds a two-sided structure (one polygon per side, pixels) onto the half-plane; `None`
/// when it has no polygon.
pub(crate) fn blob_profile(
    name: Structure,
    polys: &[&Vec<Point2>],
    frame: &ModelFrame,
    half: HalfChoice,
    warnings: &mut Vec<String>,
) -> Result<Option<Vec<Point2>>, ModelError> {
    let sz: Vec<Vec<(f64, f64)>> = polys
        .iter()
        .map(|p| p.iter().map(|q| frame.to_model_signed(*q)).collect())
        .collect();
    blob_profile_sz(name, &sz, half, warnings)
}

/// [`blob_profile`] on signed model coordinates.
pub(crate) fn blob_profile_sz(
    name: Structure,
    polys: &[Vec<(f64, f64)>],
    half: HalfChoice,
    warnings: &mut Vec<String>,
) -> Result<Option<Vec<Point2>>, ModelError> {
    let mut best: [Option<(f64, Vec<Point2>)>; 2] = [None, None];
    let mut extra = 0;
    for p in polys {
        let ms = p.iter().map(|q| q.0).sum::<f64>() / p.len().max(1) as f64;
        let side = usize::from(ms < 0.0);
        let crosses = p.iter().any(|q| (q.0 < 0.0) != (ms < 0.0) && q.0 != 0.0);
        let mut v: Vec<Point2> = p.iter().map(|q| Point2::new(q.0.abs(), q.1)).collect();
        v = dedupe(v, true);
        if v.len() < 3 {
            continue;
        }
        if crosses {
            // Folding a contour that crosses the axis overlaps it with its own mirror image:
            // the union of the two sides, traced on a fine raster, is the region.
            match fold_by_raster(p, FOLD_RASTER_MM) {
                Some(clean) => {
                    warnings.push(format!(
                        "{name}: a contour crosses the axis; the union of its two sides, folded onto r = |s|, was traced on a {FOLD_RASTER_MM} mm raster"
                    ));
                    v = clean;
                }
                None => warnings.push(format!(
                    "{name}: a contour crosses the axis; its points are folded onto r = |s|"
                )),
            }
        }
        if signed_area(&v) < 0.0 {
            v.reverse();
        }
        let a = signed_area(&v);
        if best[side].as_ref().is_none_or(|b| a > b.0) {
            if best[side].is_some() {
                extra += 1;
            }
            best[side] = Some((a, v));
        } else {
            extra += 1;
        }
    }
    if extra > 0 {
        warnings.push(format!(
            "{name}: {extra} smaller contour(s) ignored (one per side of the axis is used)"
        ));
    }
    let [u, l] = best;
    let (u, l) = (u.map(|x| x.1), l.map(|x| x.1));
    let pick = |x: Option<Vec<Point2>>,
                y: Option<Vec<Point2>>,
                which: &str,
                warnings: &mut Vec<String>| {
        match (x, y) {
            (Some(a), _) => Some(a),
            (None, Some(b)) => {
                warnings.push(format!(
                    "{name}: no contour on the {which} half; the other half is used"
                ));
                Some(b)
            }
            (None, None) => None,
        }
    };
    let prof = match half {
        HalfChoice::Upper => pick(u, l, "upper", warnings),
        HalfChoice::Lower => pick(l, u, "lower", warnings),
        HalfChoice::Mean => match (u, l) {
            (Some(a), Some(b)) => {
                let m = mean_blob(&a, &b);
                if self_intersection(&m).is_none() {
                    Some(m)
                } else {
                    // Halves too different to average (one side segmented only in part):
                    // the larger simple half carries more of the structure.
                    match larger_simple_half([a, b]) {
                        Some(x) => {
                            warnings.push(format!(
                                "{name}: the two halves differ too much to average (their mean intersects itself); the larger half is used"
                            ));
                            Some(x)
                        }
                        None => Some(m),
                    }
                }
            }
            (a, b) => pick(a, b, "other", warnings),
        },
    };
    if let Some(p) = &prof {
        if let Some((i, j)) = self_intersection(p) {
            return Err(ModelError::BadProfile {
                name: name.to_string(),
                message: format!(
                    "its half profile intersects itself (edges {i} and {j}); clean the contour"
                ),
            });
        }
    }
    Ok(prof)
}

/// Cell size of [`fold_by_raster`], mm: a tenth of the thinnest iris.
const FOLD_RASTER_MM: f64 = 0.01;

/// The closed polygon `p` in signed `(s, z)` folded onto `r = |s|` as a region: the cells of a
/// raster of `h` mm inside `p` at `s = r` or at `s = −r`, traced back into a simple
/// counter-clockwise polygon (the largest one when the union has several parts); `None` when
/// nothing is inside.
fn fold_by_raster(p: &[(f64, f64)], h: f64) -> Option<Vec<Point2>> {
    let rmax = p.iter().map(|q| q.0.abs()).fold(0.0, f64::max);
    let zmin = p.iter().map(|q| q.1).fold(f64::INFINITY, f64::min);
    let zmax = p.iter().map(|q| q.1).fold(f64::NEG_INFINITY, f64::max);
    let nr = (rmax / h).ceil() as usize + 2;
    let nz = ((zmax - zmin) / h).ceil() as usize + 4;
    let z0 = zmin - 2.0 * h;
    if nr * nz > 50_000_000 {
        return None; // a blob of this size is not a blob; the caller reports the crossing
    }
    // Signed columns: column c holds s = (c − nr + 0.5) h, so c < nr is s < 0.
    let cells: Vec<Point2> = p
        .iter()
        .map(|q| Point2::new(q.0 / h + nr as f64 - 0.5, (q.1 - z0) / h - 0.5))
        .collect();
    let full = eyeforge_core::raster::fill_polygons(nz, 2 * nr, &[cells]);
    let phi = eyeforge_core::Grid2::from_fn(nz, nr, |j, i| {
        if full[(j, nr + i)] || full[(j, nr - 1 - i)] {
            -1.0f32
        } else {
            1.0
        }
    });
    let best = eyeforge_contour::zero_contours(&phi)
        .into_iter()
        .filter(|c| !c.hole)
        .max_by(|a, b| a.signed_area().total_cmp(&b.signed_area()))?;
    let mut v: Vec<Point2> = best
        .points
        .iter()
        .map(|q| Point2::new(((q.x + 0.5) * h).max(0.0), z0 + (q.y + 0.5) * h))
        .collect();
    v = eyeforge_contour::simplify(&v, 0.1 * h);
    v = dedupe(v, true);
    if signed_area(&v) < 0.0 {
        v.reverse();
    }
    (v.len() >= 3 && self_intersection(&v).is_none()).then_some(v)
}

/// Average of two closed counter-clockwise polygons (module doc).
fn mean_blob(a: &[Point2], b: &[Point2]) -> Vec<Point2> {
    let len = polyline_length(a, true).max(polyline_length(b, true));
    let n = ((len / MEAN_STEP_MM).ceil() as usize).clamp(64, 2000);
    let (ra, rb) = (resample_closed(a, n), resample_closed(b, n));
    let mut best = (f64::INFINITY, 0);
    for k in 0..n {
        let mut s = 0.0;
        for i in 0..n {
            s += (ra[i] - rb[(i + k) % n]).norm_squared();
            if s >= best.0 {
                break;
            }
        }
        if s < best.0 {
            best = (s, k);
        }
    }
    let k = best.1;
    let v: Vec<Point2> = (0..n)
        .map(|i| Point2::from((ra[i].coords + rb[(i + k) % n].coords) * 0.5))
        .collect();
    dedupe(v, true)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(s0: f64, s1: f64, z0: f64, z1: f64) -> Vec<(f64, f64)> {
        vec![(s0, z0), (s1, z0), (s1, z1), (s0, z1)]
    }

    #[test]
    fn a_blob_across_the_axis_folds_into_the_union_of_its_sides() {
        // s from −1 to 3 mm, z from 0 to 1 mm, 0.05 mm apart: folded, the region r ∈ [0, 3].
        let mut p = Vec::new();
        let n = 80;
        for k in 0..n {
            p.push((-1.0 + 4.0 * k as f64 / n as f64, 0.0));
        }
        for k in 0..20 {
            p.push((3.0, k as f64 / 20.0));
        }
        for k in 0..n {
            p.push((3.0 - 4.0 * k as f64 / n as f64, 1.0));
        }
        for k in 0..20 {
            p.push((-1.0, 1.0 - k as f64 / 20.0));
        }
        let mut warnings = Vec::new();
        let v = blob_profile_sz(Structure::Iris, &[p], HalfChoice::Upper, &mut warnings)
            .unwrap()
            .unwrap();
        assert!(self_intersection(&v).is_none());
        assert!((signed_area(&v) - 3.0).abs() < 0.03, "{}", signed_area(&v));
        assert!(v.iter().all(|q| q.x >= 0.0 && q.x <= 3.0 + 0.011));
        assert!(
            warnings.iter().any(|w| w.contains("crosses the axis")),
            "{warnings:?}"
        );
    }

    #[test]
    fn the_larger_simple_half_is_chosen() {
        // Closed along the axis: a half disc of radius 2 and one of radius 3, and a bow tie.
        let disc = |r: f64| -> Vec<Point2> {
            (0..=90)
                .map(|k| {
                    let t = (2.0 * k as f64).to_radians();
                    Point2::new(r * t.sin(), r - r * t.cos())
                })
                .collect()
        };
        let bow = vec![
            Point2::new(0.0, 0.0),
            Point2::new(4.0, 4.0),
            Point2::new(4.0, 0.0),
            Point2::new(0.0, 4.0),
        ];
        let pick = larger_simple_half([disc(2.0), disc(3.0)]).unwrap();
        assert!((signed_area(&pick).abs() - 4.5 * std::f64::consts::PI).abs() < 0.01);
        let pick = larger_simple_half([bow.clone(), disc(2.0)]).unwrap();
        assert!((signed_area(&pick).abs() - 2.0 * std::f64::consts::PI).abs() < 0.01);
        assert!(larger_simple_half([bow.clone(), bow]).is_none());
    }

    #[test]
    fn halves_too_different_to_average_give_the_larger_half() {
        // Upper half: a U opening away from the front (area 8 mm²); lower half: a U opening
        // toward it (area 6 mm²). Their point-by-point mean folds over itself.
        let upper = vec![
            (1.0, 0.0),
            (5.0, 0.0),
            (5.0, 3.0),
            (4.0, 3.0),
            (4.0, 1.0),
            (2.0, 1.0),
            (2.0, 3.0),
            (1.0, 3.0),
        ];
        let lower = vec![
            (-1.0, 3.0),
            (-5.0, 3.0),
            (-5.0, 0.0),
            (-4.5, 0.0),
            (-4.5, 2.0),
            (-1.5, 2.0),
            (-1.5, 0.0),
            (-1.0, 0.0),
        ];
        let ccw = |p: &[(f64, f64)]| {
            let mut v: Vec<Point2> = p.iter().map(|q| Point2::new(q.0.abs(), q.1)).collect();
            if signed_area(&v) < 0.0 {
                v.reverse();
            }
            v
        };
        let mean = mean_blob(&ccw(&upper), &ccw(&lower));
        assert!(
            self_intersection(&mean).is_some(),
            "the test needs a folded mean"
        );
        let mut warnings = Vec::new();
        let p = blob_profile_sz(
            Structure::Iris,
            &[upper, lower],
            HalfChoice::Mean,
            &mut warnings,
        )
        .unwrap()
        .unwrap();
        assert!(self_intersection(&p).is_none());
        assert!((signed_area(&p) - 8.0).abs() < 1e-9, "{}", signed_area(&p));
        assert!(
            warnings.iter().any(|w| w.contains("larger half")),
            "{warnings:?}"
        );
        // Halves that agree are averaged, without the warning.
        let mut warnings = Vec::new();
        let p = blob_profile_sz(
            Structure::Iris,
            &[rect(1.0, 5.0, 3.0, 3.3), rect(-5.0, -1.0, 3.1, 3.4)],
            HalfChoice::Mean,
            &mut warnings,
        )
        .unwrap()
        .unwrap();
        assert!((signed_area(&p) - 1.2).abs() < 1e-4, "{}", signed_area(&p));
        assert!(warnings.is_empty(), "{warnings:?}");
    }
}
