//! Hand corrections of a segmented region, as a segmentation editor offers them (ITK-SNAP's
//! paintbrush, 3D Slicer's Paint, Erase and the drag of a stretch of boundary).
//!
//! The region's contours become a signed distance φ, exact within a band of
//! [`BAND_PX`] pixels of the boundary and `±BAND_PX` beyond it (inside negative, the crate's
//! convention). An edit is a set operation on implicit regions: the brush's region (a disc
//! swept along the stroke, φ_s = distance to the stroke − radius) is added by `min(φ, φ_s)`
//! and erased by `max(φ, −φ_s)` (Ricci 1973, constructive solid geometry on distance
//! functions). The result is traced again by [`crate::zero_contours`]: away from the edit
//! the boundary comes back where it was (the crossings of an exact distance on the grid's
//! edges are the boundary's own, to within the curvature of a pixel), near it the stroke's
//! outline joins it.
//!
//! A drag moves the vertices of the boundary within `radius` of the pressed point by
//! `w (to − from)`, `w = (1 − (d/radius)²)²` (a smooth fall-off to zero at the radius, as a
//! proportional edit), refuses a stretch that would cross a boundary, and traces the result
//! the same way so that the vertices keep the grid's spacing.

use crate::edges::segments_cross;
use crate::{inside_mask, zero_contours, Contour, Grid2, Point2};
use eyeforge_core::nearest::segment_distance;

/// Half width of the band in which the signed distance is exact, pixels: more than the one
/// pixel that marching squares interpolates across, and the union's and difference's zero
/// crossings within a pixel of either boundary stay those of the exact distances.
pub const BAND_PX: f32 = 3.0;

/// Whether a brush stroke adds to the region or removes from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BrushMode {
    /// Paint: the swept disc joins the region.
    Add,
    /// Erase: the swept disc is cut out of the region.
    Erase,
}

/// A brush stroke: a disc of `radius` pixels swept along `points` (one point: a disc).
#[derive(Clone, Debug, PartialEq)]
pub struct Stroke {
    /// The stroke's path in image pixels.
    pub points: Vec<Point2>,
    /// The disc's radius, pixels.
    pub radius: f64,
}

/// Why an edit cannot be made.
#[derive(Clone, Debug, PartialEq)]
pub enum EditError {
    /// A stroke with no point, or a radius that is not a positive finite number.
    BadStroke(String),
    /// The pressed point is farther than the radius from every boundary.
    NotOnBoundary {
        /// Distance to the nearest boundary, pixels.
        distance_px: f64,
        /// The drag's radius, pixels.
        radius_px: f64,
    },
    /// The moved stretch would cross a boundary.
    Crossing,
    /// The edit leaves nothing of the region.
    Empty,
}

impl std::fmt::Display for EditError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EditError::BadStroke(why) => write!(f, "{why}"),
            EditError::NotOnBoundary {
                distance_px,
                radius_px,
            } => write!(
                f,
                "the pressed point is {distance_px:.1} px from the nearest contour; press within \
                 {radius_px:.1} px of it (or enlarge the radius)"
            ),
            EditError::Crossing => write!(
                f,
                "the dragged stretch would cross a contour; drag less far, or with a larger radius"
            ),
            EditError::Empty => write!(
                f,
                "the edit leaves nothing of the structure; undo it, or segment the structure again"
            ),
        }
    }
}

impl std::error::Error for EditError {}

/// The signed distance to `contours` on a `rows × cols` grid of pixel centres: exact within
/// [`BAND_PX`] of a boundary, `±BAND_PX` beyond; negative inside (even-odd rule, so holes are
/// outside).
pub fn signed_distance(rows: usize, cols: usize, contours: &[Contour]) -> Grid2<f32> {
    let inside = inside_mask(rows, cols, contours);
    let mut phi = inside.map(|&v| if v { -BAND_PX } else { BAND_PX });
    if rows == 0 || cols == 0 {
        return phi;
    }
    let band = BAND_PX as f64;
    for c in contours {
        let n = c.points.len();
        for k in 0..n {
            let (a, b) = (c.points[k], c.points[(k + 1) % n]);
            let Some((r0, r1, c0, c1)) = window(
                rows,
                cols,
                a.x.min(b.x) - band,
                a.x.max(b.x) + band,
                a.y.min(b.y) - band,
                a.y.max(b.y) + band,
            ) else {
                continue;
            };
            for r in r0..=r1 {
                for q in c0..=c1 {
                    let d = segment_distance(Point2::new(q as f64, r as f64), a, b) as f32;
                    let v = &mut phi[(r, q)];
                    if d < v.abs() {
                        *v = if inside[(r, q)] { -d } else { d };
                    }
                }
            }
        }
    }
    phi
}

/// The rows and columns of the grid within `[x0, x1] × [y0, y1]`, if any.
fn window(
    rows: usize,
    cols: usize,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
) -> Option<(usize, usize, usize, usize)> {
    if !(x0.is_finite() && x1.is_finite() && y0.is_finite() && y1.is_finite()) {
        return None;
    }
    let (c0, c1) = (x0.ceil().max(0.0), x1.floor().min(cols as f64 - 1.0));
    let (r0, r1) = (y0.ceil().max(0.0), y1.floor().min(rows as f64 - 1.0));
    (c1 >= c0 && r1 >= r0).then_some((r0 as usize, r1 as usize, c0 as usize, c1 as usize))
}

/// Paints (`Add`) or erases (`Erase`) `stroke` on the region bounded by `contours`, on a
/// `rows × cols` image; see the [module docs](self).
///
/// # Errors
/// [`EditError::BadStroke`] for an empty stroke or a bad radius, [`EditError::Empty`] when
/// nothing of the region is left.
pub fn brush(
    contours: &[Contour],
    rows: usize,
    cols: usize,
    stroke: &Stroke,
    mode: BrushMode,
) -> Result<Vec<Contour>, EditError> {
    if stroke.points.is_empty() {
        return Err(EditError::BadStroke("the stroke has no point".into()));
    }
    if !(stroke.radius.is_finite() && stroke.radius > 0.0) {
        return Err(EditError::BadStroke(format!(
            "the brush radius must be a positive number of pixels, not {}",
            stroke.radius
        )));
    }
    if stroke
        .points
        .iter()
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(EditError::BadStroke(
            "a stroke point is not a pair of finite numbers".into(),
        ));
    }
    let mut phi = signed_distance(rows, cols, contours);
    let reach = stroke.radius + BAND_PX as f64;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &stroke.points {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    if let Some((r0, r1, c0, c1)) =
        window(rows, cols, x0 - reach, x1 + reach, y0 - reach, y1 + reach)
    {
        let segs: Vec<(Point2, Point2)> = if stroke.points.len() == 1 {
            vec![(stroke.points[0], stroke.points[0])]
        } else {
            stroke.points.windows(2).map(|w| (w[0], w[1])).collect()
        };
        for r in r0..=r1 {
            for q in c0..=c1 {
                let p = Point2::new(q as f64, r as f64);
                let d = segs
                    .iter()
                    .map(|&(a, b)| segment_distance(p, a, b))
                    .fold(f64::INFINITY, f64::min);
                let s = ((d - stroke.radius) as f32).clamp(-BAND_PX, BAND_PX);
                let v = &mut phi[(r, q)];
                *v = match mode {
                    BrushMode::Add => v.min(s),
                    BrushMode::Erase => v.max(-s),
                };
            }
        }
    }
    let out = zero_contours(&phi);
    if out.iter().all(|c| c.hole) {
        return Err(EditError::Empty);
    }
    Ok(out)
}

/// Drags the stretch of boundary around `from` to `to`: the vertices within `radius` pixels
/// of `from`, on the boundary nearest to it, move by `w (to − from)` with
/// `w = (1 − (d / radius)²)²`; see the [module docs](self).
///
/// # Errors
/// [`EditError::BadStroke`] for a bad radius or point, [`EditError::NotOnBoundary`] when
/// `from` is farther than `radius` from every boundary, [`EditError::Crossing`] when the
/// moved stretch would cross a boundary.
pub fn drag(
    contours: &[Contour],
    rows: usize,
    cols: usize,
    from: Point2,
    to: Point2,
    radius: f64,
) -> Result<Vec<Contour>, EditError> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(EditError::BadStroke(format!(
            "the drag radius must be a positive number of pixels, not {radius}"
        )));
    }
    if ![from.x, from.y, to.x, to.y].iter().all(|v| v.is_finite()) {
        return Err(EditError::BadStroke(
            "the drag's points are not pairs of finite numbers".into(),
        ));
    }
    let nearest = contours
        .iter()
        .enumerate()
        .filter(|(_, c)| c.points.len() >= 3)
        .map(|(i, c)| {
            let n = c.points.len();
            let d = (0..n)
                .map(|k| segment_distance(from, c.points[k], c.points[(k + 1) % n]))
                .fold(f64::INFINITY, f64::min);
            (i, d)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some((which, d)) = nearest else {
        return Err(EditError::Empty);
    };
    if d > radius {
        return Err(EditError::NotOnBoundary {
            distance_px: d,
            radius_px: radius,
        });
    }
    let shift = to - from;
    let mut moved_contour = contours[which].clone();
    let mut moved = Vec::new();
    for (k, p) in moved_contour.points.iter_mut().enumerate() {
        let d = (*p - from).norm();
        if d < radius {
            let w = (1.0 - (d / radius).powi(2)).powi(2);
            *p += shift * w;
            moved.push(k);
        }
    }
    let n = moved_contour.points.len();
    // The segments that touch a moved vertex, each once.
    let mut touched: Vec<usize> = moved.iter().flat_map(|&k| [(k + n - 1) % n, k]).collect();
    touched.sort_unstable();
    touched.dedup();
    let mut out: Vec<Contour> = contours.to_vec();
    out[which] = moved_contour;
    for &s in &touched {
        let (a, b) = (out[which].points[s], out[which].points[(s + 1) % n]);
        for (ci, c) in out.iter().enumerate() {
            let m = c.points.len();
            for t in 0..m {
                if ci == which && (t == s || (t + 1) % m == s || (s + 1) % n == t) {
                    continue; // the segment itself and its neighbours share a vertex
                }
                if segments_cross(a, b, c.points[t], c.points[(t + 1) % m]) {
                    return Err(EditError::Crossing);
                }
            }
        }
    }
    let traced = zero_contours(&signed_distance(rows, cols, &out));
    if traced.iter().all(|c| c.hole) {
        return Err(EditError::Empty);
    }
    Ok(traced)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enclosed_area;
    use std::f64::consts::PI;

    fn disk(cx: f64, cy: f64, r: f64) -> Vec<Contour> {
        let phi = Grid2::from_fn(200, 240, |row, col| {
            ((((col as f64 - cx).powi(2) + (row as f64 - cy).powi(2)).sqrt()) - r) as f32
        });
        zero_contours(&phi)
    }

    /// Largest distance from a point of `a` to the polyline `b`.
    fn farthest(a: &[Point2], b: &[Point2]) -> f64 {
        let n = b.len();
        a.iter()
            .map(|&p| {
                (0..n)
                    .map(|k| segment_distance(p, b[k], b[(k + 1) % n]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn the_distance_of_a_disk_is_exact_in_its_band() {
        let c = disk(100.3, 90.6, 40.0);
        let phi = signed_distance(200, 240, &c);
        for (r, q) in [
            (90, 60),
            (90, 61),
            (91, 141),
            (50, 100),
            (130, 101),
            (90, 100),
        ] {
            let exact = ((q as f64 - 100.3).powi(2) + (r as f64 - 90.6).powi(2)).sqrt() - 40.0;
            let want = exact.clamp(-3.0, 3.0);
            assert!(
                (phi[(r, q)] as f64 - want).abs() < 0.02,
                "({r}, {q}): {} vs {want}",
                phi[(r, q)]
            );
        }
        // Traced again, the contour is where it was.
        let back = zero_contours(&phi);
        assert_eq!(back.len(), 1);
        assert!(farthest(&back[0].points, &c[0].points) < 0.01);
        assert!(farthest(&c[0].points, &back[0].points) < 0.01);
    }

    #[test]
    fn a_disk_painted_on_a_disk_adds_the_lens_shaped_union() {
        // Two disks of radius R and r at distance d: the union's area is πR² + πr² − the lens.
        let (big, small, d) = (40.0, 12.0, 45.0);
        let c = disk(100.0, 100.0, big);
        let stroke = Stroke {
            points: vec![Point2::new(100.0 + d, 100.0)],
            radius: small,
        };
        let out = brush(&c, 200, 240, &stroke, BrushMode::Add).unwrap();
        let lens = |r1: f64, r2: f64, d: f64| {
            let a1 = ((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1)).acos();
            let a2 = ((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2)).acos();
            r1 * r1 * (a1 - a1.sin() * a1.cos()) + r2 * r2 * (a2 - a2.sin() * a2.cos())
        };
        let want = PI * big * big + PI * small * small - lens(big, small, d);
        let got = enclosed_area(&out);
        assert!((got - want).abs() / want < 0.002, "{got} vs {want}");
        // Erasing the same disk leaves the big one less the lens.
        let erased = brush(&c, 200, 240, &stroke, BrushMode::Erase).unwrap();
        let want = PI * big * big - lens(big, small, d);
        let got = enclosed_area(&erased);
        assert!((got - want).abs() / want < 0.002, "{got} vs {want}");
    }

    #[test]
    fn a_stroke_changes_the_boundary_only_where_it_passes() {
        let c = disk(100.0, 100.0, 50.0);
        let stroke = Stroke {
            points: vec![
                Point2::new(150.0, 80.0),
                Point2::new(152.0, 100.0),
                Point2::new(150.0, 120.0),
            ],
            radius: 5.0,
        };
        let out = brush(&c, 200, 240, &stroke, BrushMode::Add).unwrap();
        assert_eq!(out.len(), 1);
        let far: Vec<Point2> = out[0]
            .points
            .iter()
            .copied()
            .filter(|p| p.x < 135.0)
            .collect();
        assert!(far.len() > 100);
        assert!(
            farthest(&far, &c[0].points) < 0.01,
            "{}",
            farthest(&far, &c[0].points)
        );
        // The painted bulge reaches the stroke's radius beyond its farthest point.
        let reach = out[0].points.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        assert!((reach - 157.0).abs() < 0.1, "{reach}");
    }

    #[test]
    fn erasing_through_a_region_splits_it_and_erasing_all_is_refused() {
        let c = disk(100.0, 100.0, 30.0);
        let cut = Stroke {
            points: vec![Point2::new(100.0, 50.0), Point2::new(100.0, 150.0)],
            radius: 3.0,
        };
        let out = brush(&c, 200, 240, &cut, BrushMode::Erase).unwrap();
        assert_eq!(out.iter().filter(|c| !c.hole).count(), 2);
        let all = Stroke {
            points: vec![Point2::new(100.0, 100.0)],
            radius: 60.0,
        };
        assert_eq!(
            brush(&c, 200, 240, &all, BrushMode::Erase),
            Err(EditError::Empty)
        );
        let bad = Stroke {
            points: vec![Point2::new(100.0, 100.0)],
            radius: f64::NAN,
        };
        assert!(matches!(
            brush(&c, 200, 240, &bad, BrushMode::Add),
            Err(EditError::BadStroke(_))
        ));
    }

    #[test]
    fn painting_inside_a_hole_fills_it() {
        let mut ring = disk(100.0, 100.0, 40.0);
        let mut inner = disk(100.0, 100.0, 10.0);
        inner[0].points.reverse();
        inner[0].hole = true;
        ring.extend(inner);
        let fill = Stroke {
            points: vec![Point2::new(100.0, 100.0)],
            radius: 14.0,
        };
        let out = brush(&ring, 200, 240, &fill, BrushMode::Add).unwrap();
        assert_eq!(out.len(), 1);
        assert!((enclosed_area(&out) - PI * 1600.0).abs() / (PI * 1600.0) < 0.002);
    }

    #[test]
    fn a_drag_moves_the_pressed_point_by_the_drag_and_nothing_beyond_the_radius() {
        let c = disk(100.0, 100.0, 40.0);
        let out = drag(
            &c,
            200,
            240,
            Point2::new(140.0, 100.0),
            Point2::new(146.0, 100.0),
            15.0,
        )
        .unwrap();
        assert_eq!(out.len(), 1);
        let reach = out[0].points.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        assert!((reach - 146.0).abs() < 0.1, "{reach}");
        let far: Vec<Point2> = out[0]
            .points
            .iter()
            .copied()
            .filter(|p| (p - Point2::new(140.0, 100.0)).norm() > 17.0)
            .collect();
        assert!(farthest(&far, &c[0].points) < 0.01);
        // Pressed away from the boundary, or dragged across the other side: refused.
        assert!(matches!(
            drag(
                &c,
                200,
                240,
                Point2::new(100.0, 100.0),
                Point2::new(110.0, 100.0),
                15.0
            ),
            Err(EditError::NotOnBoundary { .. })
        ));
        assert_eq!(
            drag(
                &c,
                200,
                240,
                Point2::new(140.0, 100.0),
                Point2::new(50.0, 100.0),
                15.0
            ),
            Err(EditError::Crossing)
        );
    }
}
