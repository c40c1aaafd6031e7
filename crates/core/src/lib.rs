//! Shared vocabulary of the eyeforge pipeline.
//!
//! Every stage (image I/O, level set, contours, geometry, model, meshes) imports its
//! scalar aliases and its pixel grid from here, so that the crates agree on one
//! convention:
//!
//! * **Image space** is pixels, `x` to the right, `y` down; the centre of the pixel in
//!   column `i` and row `j` is the point `(i, j)`.
//! * [`Grid2`] stores pixels row-major and is indexed `(row, col)` = `(y, x)`.
//! * Geometry uses `f64` ([`Point2`], [`Vector2`]); pixel numerics use `f32` grids.

#![deny(missing_docs)]

pub mod anatomy;
pub mod fit;
mod grid;
pub mod nearest;
pub mod optics;
pub mod polyline;
pub mod raster;
pub mod text;

pub use anatomy::{Side, Structure, StructureName, Tissue, TissueName};
pub use grid::Grid2;

/// Image scales a slice photograph can have, px/mm: from a whole eye a dozen pixels wide to a
/// slide scanned at 0.2 µm per pixel. Outside it a scale is a typo or a unit mistake.
pub const PX_PER_MM_RANGE: (f64, f64) = (0.5, 5000.0);

/// Scalar used for geometry (points, polylines, measurements).
pub type Real = f64;
/// A point in the plane: in image space `(x, y)` pixels, in the model frame `(r, z)` mm.
pub type Point2 = nalgebra::Point2<Real>;
/// A vector in the plane.
pub type Vector2 = nalgebra::Vector2<Real>;
/// A point in space.
pub type Point3 = nalgebra::Point3<Real>;
/// A vector in space.
pub type Vector3 = nalgebra::Vector3<Real>;

/// Signed area of a closed polygon by the shoelace formula.
///
/// Positive when the vertices run counter-clockwise in the `(x, y)` frame of the points.
/// In image space (`y` down) a positive polygon therefore appears clockwise on screen.
/// The closing edge from the last vertex back to the first is implied.
pub fn signed_area(points: &[Point2]) -> Real {
    let n = points.len();
    if n < 3 {
        return 0.0;
    }
    let mut acc = 0.0;
    for i in 0..n {
        let p = points[i];
        let q = points[(i + 1) % n];
        acc += p.x * q.y - q.x * p.y;
    }
    0.5 * acc
}

/// Whether `p` lies inside the closed polygon `poly` (even-odd rule).
pub fn point_in_polygon(p: Point2, poly: &[Point2]) -> bool {
    point_in_polygon_by((p.x, p.y), poly, |q| (q.x, q.y))
}

/// [`point_in_polygon`] for vertices of any type, read through `xy` (the phantom's own
/// plane vectors use it without converting their polygons).
pub fn point_in_polygon_by<T>(
    p: (Real, Real),
    poly: &[T],
    xy: impl Fn(&T) -> (Real, Real),
) -> bool {
    let n = poly.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (xy(&poly[i]), xy(&poly[j]));
        if (a.1 > p.1) != (b.1 > p.1) {
            let x = a.0 + (p.1 - a.1) * (b.0 - a.0) / (b.1 - a.1);
            if p.0 < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_area_and_orientation() {
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        assert_eq!(signed_area(&sq), 1.0);
        let rev: Vec<_> = sq.iter().rev().copied().collect();
        assert_eq!(signed_area(&rev), -1.0);
        assert!(point_in_polygon(Point2::new(0.5, 0.5), &sq));
        assert!(!point_in_polygon(Point2::new(1.5, 0.5), &sq));
    }
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
