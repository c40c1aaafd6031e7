//! Nearest points on polylines: a brute-force query for single look-ups and a uniform-grid
//! index of segments for the many queries of the symmetry residual.

pub(crate) use eyeforge_core::nearest::{closest_on_segment, segment_distance, SegmentGrid};
use eyeforge_core::Point2;

/// The point of polyline `poly` nearest to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearestPoint {
    /// The nearest point (on a segment, not only at vertices).
    pub point: Point2,
    /// Segment index `i`: the segment from vertex `i` to vertex `i + 1` (to vertex 0 for the
    /// closing segment of a closed polyline). For a one-vertex polyline, 0.
    pub segment: usize,
    /// Position on the segment in `[0, 1]` (0 at vertex `i`).
    pub fraction: f64,
    /// Euclidean distance from the query point.
    pub distance: f64,
}

/// Nearest point of the polyline `poly` to `p` (brute force, O(segments)).
///
/// `closed` adds the segment from the last vertex back to the first. Returns `None` for an empty
/// polyline or when no distance is finite (NaN coordinates).
pub fn nearest_on_polyline(p: Point2, poly: &[Point2], closed: bool) -> Option<NearestPoint> {
    let n = poly.len();
    if n == 0 {
        return None;
    }
    if n == 1 {
        let d = (p - poly[0]).norm();
        return d.is_finite().then_some(NearestPoint {
            point: poly[0],
            segment: 0,
            fraction: 0.0,
            distance: d,
        });
    }
    let nseg = if closed { n } else { n - 1 };
    let mut best: Option<NearestPoint> = None;
    for i in 0..nseg {
        let (q, f) = closest_on_segment(p, poly[i], poly[(i + 1) % n]);
        let d = (p - q).norm();
        if d.is_finite() && best.is_none_or(|b| d < b.distance) {
            best = Some(NearestPoint {
                point: q,
                segment: i,
                fraction: f,
                distance: d,
            });
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_lies_on_segment_interior() {
        let poly = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
        ];
        let n = nearest_on_polyline(Point2::new(4.0, 3.0), &poly, false).unwrap();
        assert_eq!(n.point, Point2::new(4.0, 0.0));
        assert_eq!(n.segment, 0);
        assert!((n.fraction - 0.4).abs() < 1e-15);
        assert_eq!(n.distance, 3.0);
        assert!(nearest_on_polyline(Point2::new(0.0, 0.0), &[], false).is_none());
    }
}
