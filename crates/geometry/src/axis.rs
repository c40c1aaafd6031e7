//! The symmetry axis of a meridional slice: PCA estimate, perpendicular foot, axial
//! coordinates and a mirror-symmetry refinement.
//!
//! # Algorithm
//!
//! Dai et al. (2010) find the eye's axis by principal component analysis of the contour points:
//! the axis passes through the centroid (their Eq. 10) along an eigenvector of the 2 × 2
//! covariance matrix. [`pca_axis`] does this with optional per-point weights; passing
//! [`arc_length_weights`] makes each contour count by its length rather than by its number of
//! points, so uneven sampling (dense marching-squares steps on one side, sparse on the other) does
//! not drag the centroid. Which eigenvector is the anteroposterior axis depends on the slice (a
//! human globe is nearly round: 24.2 mm transverse vs 22–24.8 mm axial), so the caller chooses
//! [`PcaAxis::major_axis`] or [`PcaAxis::minor_axis`] and orients it with
//! [`Axis::oriented_toward`].
//!
//! The PCA axis is only as good as the contours' balance; [`refine_axis_by_symmetry`] then
//! minimises the [`mirror_residual`] (mean distance from the reflected contours to the
//! contours) over a small rotation and a lateral shift.
//!
//! # Conventions
//!
//! Image space: pixels, `x` right, `y` down, pixel `(col i, row j)` centred at `(i, j)`.
//! An [`Axis`] is an oriented line: `direction` is a unit vector pointing posterior. Axial
//! coordinates of a point are `(t, s)`: `t` along `direction` from `point`, `s` along the normal
//! `n = (−d_y, d_x)` (`d` rotated by +90° in the `(x, y)` frame; with `y` down this appears
//! clockwise on screen). The meridional radius is `r = |s|`.
//!
//! # References
//!
//! Dai, Wang, Bao, Ju, "Constructing a Computer Model of the Human Eye Based on Tissue Slice
//! Images", Int. J. Biomed. Imaging 2010, 921469, [doi:10.1155/2010/921469].
//!
//! [doi:10.1155/2010/921469]: https://doi.org/10.1155/2010/921469

use eyeforge_core::{Point2, Vector2};
use nalgebra::{Matrix2, SymmetricEigen};
use serde::{Deserialize, Serialize};

use crate::nearest::SegmentGrid;
use crate::GeometryError;

/// An oriented line in image space: the symmetry axis of the slice.
///
/// `direction` is a unit vector; by convention it points toward the posterior pole. Build one
/// with [`Axis::new`] (which normalises and validates) or from a [`PcaAxis`]. The fields are
/// public and serde does not re-validate: every method assumes a unit `direction`, so pass a
/// hand-built or deserialized axis through [`Axis::new`] if its origin is untrusted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// A point on the line (the origin of the axial coordinate `t`).
    pub point: Point2,
    /// Unit direction of the line (posterior-pointing by convention).
    pub direction: Vector2,
}

impl Axis {
    /// The line through `point` along `direction` (normalised to unit length).
    ///
    /// # Errors
    /// [`GeometryError::NonFinitePoint`] for a non-finite `point`, [`GeometryError::BadDirection`]
    /// for a zero or non-finite `direction`.
    pub fn new(point: Point2, direction: Vector2) -> Result<Self, GeometryError> {
        if !(point.x.is_finite() && point.y.is_finite()) {
            return Err(GeometryError::NonFinitePoint { index: 0 });
        }
        let len = direction.norm();
        if !(len.is_finite() && len > 0.0) {
            return Err(GeometryError::BadDirection);
        }
        Ok(Self {
            point,
            direction: direction / len,
        })
    }

    /// The unit normal `n = (−d_y, d_x)`: `direction` rotated by +90° in the `(x, y)` frame.
    /// Points with `s > 0` lie on this side.
    pub fn normal(&self) -> Vector2 {
        Vector2::new(-self.direction.y, self.direction.x)
    }

    /// Perpendicular foot of `p` on the axis line (Dai et al. 2010, Eq. 11–13).
    ///
    /// The paper intersects the axis `y = kx + b` with its perpendicular through `p`; in vector
    /// form (valid for vertical axes too) the foot is `F = P₀ + ((p − P₀)·d) d`, so `F` lies on
    /// the line and `p − F` is orthogonal to `d`.
    pub fn foot(&self, p: Point2) -> Point2 {
        self.point + self.direction * (p - self.point).dot(&self.direction)
    }

    /// Axial coordinates `(t, s)` of `p`: `t = (p − P₀)·d` along the axis, `s = (p − P₀)·n`
    /// signed lateral distance (see [`Axis::normal`]). Same units as the input (pixels).
    pub fn to_axial(&self, p: Point2) -> (f64, f64) {
        let v = p - self.point;
        (v.dot(&self.direction), v.dot(&self.normal()))
    }

    /// Inverse of [`Axis::to_axial`]: `P₀ + t d + s n`.
    pub fn from_axial(&self, t: f64, s: f64) -> Point2 {
        self.point + self.direction * t + self.normal() * s
    }

    /// Angle of `direction` in degrees, `atan2(d_y, d_x)`, in `(−180, 180]`.
    ///
    /// With `y` down, positive angles turn clockwise on screen.
    pub fn angle_deg(&self) -> f64 {
        let a = self.direction.y.atan2(self.direction.x).to_degrees();
        if a <= -180.0 {
            a + 360.0
        } else {
            a
        }
    }

    /// Reflection of `p` across the axis line: `p − 2 s n`. An involution.
    pub fn mirror(&self, p: Point2) -> Point2 {
        let (_, s) = self.to_axial(p);
        p - self.normal() * (2.0 * s)
    }

    /// The same line with the opposite orientation.
    pub fn flipped(&self) -> Self {
        Self {
            point: self.point,
            direction: -self.direction,
        }
    }

    /// The same line, oriented so that `toward` has `t ≥ 0` (e.g. pass a point near the
    /// posterior pole to make `direction` posterior-pointing).
    pub fn oriented_toward(&self, toward: Point2) -> Self {
        if self.to_axial(toward).0 < 0.0 {
            self.flipped()
        } else {
            *self
        }
    }

    /// The same oriented line with its origin moved to the foot of `p` (e.g. the anterior
    /// corneal apex, so that `t` becomes the model's `z` in pixels).
    pub fn reanchored(&self, p: Point2) -> Self {
        Self {
            point: self.foot(p),
            direction: self.direction,
        }
    }

    /// The axis rotated by `angle` radians about `pivot` (counter-clockwise in the `(x, y)`
    /// frame, i.e. clockwise on screen).
    pub fn rotated_about(&self, pivot: Point2, angle: f64) -> Self {
        let (s, c) = angle.sin_cos();
        let rot = |v: Vector2| Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y);
        let d = rot(self.direction);
        Self {
            point: pivot + rot(self.point - pivot),
            direction: d / d.norm(),
        }
    }
}

/// The one conversion between image space (pixels) and the model frame (millimetres).
///
/// The model frame has its origin at the anterior corneal apex, `+z` along the axis toward the
/// posterior pole, and the meridional radius `r ≥ 0`. A point `p` of the section plane has axial
/// coordinates `(t, s)` about `axis` ([`Axis::to_axial`]); then `z = (t − t_apex) / px_per_mm`
/// and the signed lateral coordinate is `s / px_per_mm` (`r = |s| / px_per_mm`). `axis.direction`
/// must point posterior (see [`Axis::oriented_toward`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFrame {
    /// The symmetry axis, re-anchored at the foot of the apex (so `t_apex = 0`).
    pub axis: Axis,
    /// Scale in pixels per millimetre.
    pub px_per_mm: f64,
}

impl ModelFrame {
    /// The frame with origin at the foot of `apex` on `axis` and scale `px_per_mm`.
    ///
    /// # Errors
    /// [`GeometryError::NonFinitePoint`] for a non-finite apex, [`GeometryError::BadDirection`]
    /// for a zero or non-finite axis direction, [`GeometryError::BadScale`] for a scale
    /// that is not finite and positive.
    pub fn new(axis: &Axis, apex: Point2, px_per_mm: f64) -> Result<Self, GeometryError> {
        if !(apex.x.is_finite() && apex.y.is_finite()) {
            return Err(GeometryError::NonFinitePoint { index: 0 });
        }
        let axis = Axis::new(axis.point, axis.direction)?;
        if !(px_per_mm.is_finite() && px_per_mm > 0.0) {
            return Err(GeometryError::BadParameter { index: 0 });
        }
        Ok(Self {
            axis: axis.reanchored(apex),
            px_per_mm,
        })
    }

    /// Scale from a measured length, as Dai et al. (2010) scale by the equatorial circumference:
    /// `px_per_mm = length_px / length_mm` (their example: 881.4 px / 74.5 mm = 11.8 px/mm).
    /// NaN unless both are finite and positive.
    pub fn scale_from_length(length_px: f64, length_mm: f64) -> f64 {
        if length_px.is_finite() && length_mm.is_finite() && length_px > 0.0 && length_mm > 0.0 {
            length_px / length_mm
        } else {
            f64::NAN
        }
    }

    /// `(s, z)` in millimetres: signed lateral coordinate and axial depth from the apex.
    pub fn to_model_signed(&self, p: Point2) -> (f64, f64) {
        let (t, s) = self.axis.to_axial(p);
        (s / self.px_per_mm, t / self.px_per_mm)
    }

    /// `(r, z)` in millimetres as a [`Point2`], `r = |s| ≥ 0` (the meridional half-plane; both
    /// halves of the section fold onto it).
    pub fn to_model(&self, p: Point2) -> Point2 {
        let (s, z) = self.to_model_signed(p);
        Point2::new(s.abs(), z)
    }

    /// The image point of the model-frame point with signed lateral coordinate `s` and depth `z`
    /// (millimetres): the inverse of [`ModelFrame::to_model_signed`].
    pub fn to_image(&self, s: f64, z: f64) -> Point2 {
        self.axis.from_axial(z * self.px_per_mm, s * self.px_per_mm)
    }
}

/// Result of [`pca_axis`]: weighted centroid and principal directions of a point set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PcaAxis {
    /// Weighted centroid `Σ wᵢ pᵢ / Σ wᵢ` (Dai et al. 2010, Eq. 10).
    pub centroid: Point2,
    /// Unit eigenvector of the largest eigenvalue. Sign convention: `x > 0`, or `y > 0` when
    /// `x == 0`.
    pub major: Vector2,
    /// Unit eigenvector of the smaller eigenvalue: `major` rotated by +90° in `(x, y)`.
    pub minor: Vector2,
    /// Eigenvalues of the weighted covariance `Σ wᵢ (pᵢ − c)(pᵢ − c)ᵀ / Σ wᵢ`, descending
    /// (units²: the variances along `major` and `minor`).
    pub eigenvalues: [f64; 2],
}

impl PcaAxis {
    /// The line through the centroid along `major` (orient it with [`Axis::oriented_toward`]).
    pub fn major_axis(&self) -> Axis {
        Axis {
            point: self.centroid,
            direction: self.major,
        }
    }

    /// The line through the centroid along `minor`.
    pub fn minor_axis(&self) -> Axis {
        Axis {
            point: self.centroid,
            direction: self.minor,
        }
    }

    /// Anisotropy `1 − λ₂/λ₁` in `[0, 1]`: 0 for a circle-like spread (directions unreliable),
    /// 1 for collinear points.
    pub fn anisotropy(&self) -> f64 {
        1.0 - self.eigenvalues[1] / self.eigenvalues[0]
    }
}

/// PCA of weighted points through their weighted centroid (Dai et al. 2010, Eq. 10).
///
/// Centroid `c = Σ wᵢ pᵢ / Σ wᵢ`; covariance `C = Σ wᵢ (pᵢ − c)(pᵢ − c)ᵀ / Σ wᵢ` (two passes, so
/// the result does not lose precision far from the origin); eigen-decomposition by
/// [`nalgebra::SymmetricEigen`]. `weights` default to 1 per point; they must be finite and
/// `≥ 0` (e.g. [`arc_length_weights`], so that a contour's weight is its length, not its point
/// count). To analyse several contours together, concatenate their points and weights.
///
/// # Errors
/// Fewer than 3 points, a weight count different from the point count, a negative or non-finite
/// weight, zero total weight, a non-finite coordinate, all positively weighted points coincident
/// ([`GeometryError::CoincidentPoints`]), or an isotropic spread whose eigenvalues agree to 1e−9
/// relative ([`GeometryError::IsotropicSpread`]: a sampled circle has no major direction).
pub fn pca_axis(points: &[Point2], weights: Option<&[f64]>) -> Result<PcaAxis, GeometryError> {
    let n = points.len();
    if n < 3 {
        return Err(GeometryError::TooFewPoints { needed: 3, got: n });
    }
    if let Some(index) = points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GeometryError::NonFinitePoint { index });
    }
    if let Some(w) = weights {
        if w.len() != n {
            return Err(GeometryError::WeightCount {
                expected: n,
                got: w.len(),
            });
        }
        if let Some(index) = w.iter().position(|&x| !(x.is_finite() && x >= 0.0)) {
            return Err(GeometryError::BadWeight { index });
        }
    }
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);
    let total: f64 = (0..n).map(weight).sum();
    if !(total > 0.0 && total.is_finite()) {
        return Err(GeometryError::ZeroWeight);
    }
    let mut c = Vector2::zeros();
    for (i, p) in points.iter().enumerate() {
        c += p.coords * (weight(i) / total);
    }
    let centroid = Point2::from(c);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    let mut spread: f64 = 0.0;
    for (i, p) in points.iter().enumerate() {
        let w = weight(i) / total;
        let d = p - centroid;
        sxx += w * d.x * d.x;
        sxy += w * d.x * d.y;
        syy += w * d.y * d.y;
        if w > 0.0 {
            spread = spread.max(d.abs().max());
        }
    }
    let scale = centroid.coords.abs().max().max(spread);
    // Coincident points leave only rounding noise, ~ (1e-16 · scale)² in the covariance.
    if !(spread > 1e-12 * scale) || !(sxx + syy).is_finite() {
        return Err(GeometryError::CoincidentPoints);
    }
    let eig = SymmetricEigen::new(Matrix2::new(sxx, sxy, sxy, syy));
    let (i0, i1) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let l0 = eig.eigenvalues[i0];
    let l1 = eig.eigenvalues[i1].max(0.0);
    if !(l0 > 0.0) {
        return Err(GeometryError::CoincidentPoints);
    }
    if l0 - l1 <= 1e-9 * l0 {
        return Err(GeometryError::IsotropicSpread(l0, l1));
    }
    let v = eig.eigenvectors.column(i0);
    let mut major = Vector2::new(v[0], v[1]).normalize();
    if major.x < 0.0 || (major.x == 0.0 && major.y < 0.0) {
        major = -major;
    }
    let minor = Vector2::new(-major.y, major.x);
    Ok(PcaAxis {
        centroid,
        major,
        minor,
        eigenvalues: [l0, l1],
    })
}

/// Arc-length weights for the vertices of a closed polyline: each vertex gets half the
/// length of each of its two adjacent segments (the closing segment included), so the weights
/// sum to the perimeter. Trapezoidal-rule weights for `∮ f ds`; used with [`pca_axis`] they make
/// the centroid that of the curve (Dai et al. 2010, Eq. 10, as a line integral) rather than
/// of its sample points. Fewer than 2 points give zero weights.
pub fn arc_length_weights(poly: &[Point2]) -> Vec<f64> {
    let n = poly.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let seg: Vec<f64> = (0..n)
        .map(|i| (poly[(i + 1) % n] - poly[i]).norm())
        .collect();
    (0..n)
        .map(|i| 0.5 * (seg[(i + n - 1) % n] + seg[i]))
        .collect()
}

/// Arc-length weights for the vertices of an open polyline: like [`arc_length_weights`] without
/// the closing segment (the endpoints get half of their one segment).
pub fn arc_length_weights_open(poly: &[Point2]) -> Vec<f64> {
    let n = poly.len();
    let mut w = vec![0.0; n];
    for i in 1..n {
        let l = (poly[i] - poly[i - 1]).norm();
        w[i - 1] += 0.5 * l;
        w[i] += 0.5 * l;
    }
    w
}

/// Vertices per chunk of the parallel mirror residual ([`MirrorProblem::residual`]).
pub const MIRROR_CHUNK: usize = 1024;

/// Precomputed data for repeated symmetry residuals of the same curves ([`mirror_residual`]
/// for many axes: the segment grid is built once).
pub struct MirrorProblem {
    grid: SegmentGrid,
    samples: Vec<Point2>,
    weights: Vec<f64>,
    total: f64,
}

impl MirrorProblem {
    /// The problem of `curves` (closed polylines); `None` when they contain no finite segment.
    pub fn new(curves: &[Vec<Point2>]) -> Option<Self> {
        let grid = SegmentGrid::new(curves, true)?;
        let mut samples = Vec::new();
        let mut weights = Vec::new();
        for c in curves {
            let w = arc_length_weights(c);
            for (p, w) in c.iter().zip(w) {
                if p.x.is_finite() && p.y.is_finite() && w.is_finite() {
                    samples.push(*p);
                    weights.push(w);
                }
            }
        }
        let total: f64 = weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            // Single points only: fall back to an unweighted mean.
            weights.iter_mut().for_each(|w| *w = 1.0);
        }
        let total: f64 = weights.iter().sum();
        (total > 0.0).then_some(Self {
            grid,
            samples,
            weights,
            total,
        })
    }

    /// [`mirror_residual`] of the curves about `axis`. The sum runs over fixed chunks of
    /// [`MIRROR_CHUNK`] vertices in parallel, the chunk sums added in order, so the value is the
    /// same on any number of threads.
    pub fn residual(&self, axis: &Axis) -> f64 {
        use rayon::prelude::*;
        let chunks: Vec<f64> = self
            .samples
            .par_chunks(MIRROR_CHUNK)
            .zip(self.weights.par_chunks(MIRROR_CHUNK))
            .map(|(s, w)| self.chunk_sum(axis, s, w))
            .collect();
        let mut acc = 0.0;
        for c in chunks {
            acc += c;
        }
        acc / self.total
    }

    fn chunk_sum(&self, axis: &Axis, samples: &[Point2], weights: &[f64]) -> f64 {
        let mut acc = 0.0;
        for (p, w) in samples.iter().zip(weights) {
            acc += w * self.grid.distance(axis.mirror(*p));
        }
        acc
    }

    /// The residual about `axis` when it is at most `bound`, else `None`: the weighted sum of
    /// distances only grows, so the sum stops as soon as it passes `bound` (a search for the
    /// smallest residual skips most of the work on lines far from the best). The value, when
    /// returned, is the same bit for bit as [`MirrorProblem::residual`]'s.
    pub fn residual_below(&self, axis: &Axis, bound: f64) -> Option<f64> {
        let limit = bound * self.total;
        let mut acc = 0.0;
        for (s, w) in self
            .samples
            .chunks(MIRROR_CHUNK)
            .zip(self.weights.chunks(MIRROR_CHUNK))
        {
            // The chunk's sum as `residual` forms it, checked as it grows.
            let mut c = 0.0;
            for (p, w) in s.iter().zip(w) {
                c += w * self.grid.distance(axis.mirror(*p));
                if acc + c > limit {
                    return None;
                }
            }
            acc += c;
        }
        let r = acc / self.total;
        (r <= bound || r.is_nan()).then_some(r)
    }
}

/// Residual asymmetry of `curves` about `axis`: the arc-length-weighted mean, over the vertices
/// of all curves, of the distance from each vertex's mirror image ([`Axis::mirror`]) to the
/// nearest point of any curve (on a segment, not only vertices). Same units as the input.
///
/// Each curve is a closed polyline (the closing segment is implied), as segmentation contours
/// are. The residual is 0 for curves that are exactly symmetric about the axis and grows about
/// linearly with a small tilt or offset. Returns NaN when the curves contain no finite segment.
/// Nearest distances use a uniform grid of segments, so the cost is about linear in the number
/// of vertices.
pub fn mirror_residual(axis: &Axis, curves: &[Vec<Point2>]) -> f64 {
    MirrorProblem::new(curves).map_or(f64::NAN, |m| m.residual(axis))
}

/// Refines `axis` by minimising [`mirror_residual`] over a rotation `φ` about `axis.point` and a
/// lateral shift `δ` along the normal: `φ ∈ [−max_angle_deg, max_angle_deg]` (degrees),
/// `δ ∈ [−max_shift, max_shift]` (input units). Returns the refined axis (same orientation, its
/// point the shifted pivot) and its residual.
///
/// Nelder–Mead in the box (points are clamped into the bounds), started from `(0, 0)` with steps
/// of half the bounds, at most 200 iterations, stopping when the simplex is smaller than 1e−6 of
/// the bounds in both parameters or the residuals of its vertices agree to 1e−12 (absolute
/// plus relative). The starting axis is a vertex of the simplex, so the returned residual is never
/// larger than the input's. The residual is a mean of distances: it is continuous but
/// only piecewise smooth, so the result is a local minimum; keep the bounds small (a few degrees,
/// a few pixels) around a PCA estimate. Non-finite or negative bounds count as 0; when both
/// are 0 or the residual is undefined (no finite segment) the input axis is returned unchanged.
pub fn refine_axis_by_symmetry(
    axis: &Axis,
    curves: &[Vec<Point2>],
    max_angle_deg: f64,
    max_shift: f64,
) -> (Axis, f64) {
    let Some(problem) = MirrorProblem::new(curves) else {
        return (*axis, f64::NAN);
    };
    let clean = |v: f64| if v.is_finite() { v.abs() } else { 0.0 };
    let (amax, smax) = (clean(max_angle_deg).to_radians(), clean(max_shift));
    let make = |x: [f64; 2]| {
        let a = axis.rotated_about(axis.point, x[0]);
        Axis {
            point: a.point + a.normal() * x[1],
            direction: a.direction,
        }
    };
    let f0 = problem.residual(axis);
    if !f0.is_finite() || (amax == 0.0 && smax == 0.0) {
        return (*axis, f0);
    }
    let bounds = [amax, smax];
    let clamp = |x: [f64; 2]| [x[0].clamp(-amax, amax), x[1].clamp(-smax, smax)];
    let f = |x: [f64; 2]| {
        let v = problem.residual(&make(x));
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut simplex = [([0.0, 0.0], f0), ([0.0; 2], 0.0), ([0.0; 2], 0.0)];
    simplex[1].0 = [0.5 * amax, 0.0];
    simplex[2].0 = [0.0, 0.5 * smax];
    if amax == 0.0 {
        simplex[1].0 = [0.0, -0.5 * smax];
    }
    if smax == 0.0 {
        simplex[2].0 = [-0.5 * amax, 0.0];
    }
    simplex[1].1 = f(simplex[1].0);
    simplex[2].1 = f(simplex[2].0);
    let lerp =
        |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    for _ in 0..200 {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let small = (0..2).all(|k| {
            let lo = simplex.iter().map(|s| s.0[k]).fold(f64::INFINITY, f64::min);
            let hi = simplex
                .iter()
                .map(|s| s.0[k])
                .fold(f64::NEG_INFINITY, f64::max);
            hi - lo <= 1e-6 * bounds[k]
        });
        let (fb, fw) = (simplex[0].1, simplex[2].1);
        if small || (fw - fb).abs() <= 1e-12 * (1.0 + fb.abs()) {
            break;
        }
        let centre = lerp(simplex[0].0, simplex[1].0, 0.5);
        let worst = simplex[2];
        let xr = clamp(lerp(centre, worst.0, -1.0));
        let fr = f(xr);
        if fr < simplex[0].1 {
            let xe = clamp(lerp(centre, worst.0, -2.0));
            let fe = f(xe);
            simplex[2] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[1].1 {
            simplex[2] = (xr, fr);
        } else {
            let xc = if fr < worst.1 {
                lerp(centre, xr, 0.5)
            } else {
                lerp(centre, worst.0, 0.5)
            };
            let fc = f(xc);
            if fc < worst.1.min(fr) {
                simplex[2] = (xc, fc);
            } else {
                let best = simplex[0].0;
                for s in simplex.iter_mut().skip(1) {
                    s.0 = lerp(best, s.0, 0.5);
                    s.1 = f(s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, fx) = simplex[0];
    if fx < f0 {
        (make(x), fx)
    } else {
        (*axis, f0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::TAU;

    fn ellipse(
        c: Point2,
        a: f64,
        b: f64,
        rot_deg: f64,
        params: impl Iterator<Item = f64>,
    ) -> Vec<Point2> {
        let (s, co) = rot_deg.to_radians().sin_cos();
        params
            .map(|t| {
                let (x, y) = (a * t.cos(), b * t.sin());
                Point2::new(c.x + co * x - s * y, c.y + s * x + co * y)
            })
            .collect()
    }

    fn angle_between_lines(u: Vector2, v: Vector2) -> f64 {
        let a = u.perp(&v).atan2(u.dot(&v)).abs();
        a.min(std::f64::consts::PI - a)
    }

    #[test]
    fn pca_of_rotated_ellipse() {
        let c = Point2::new(200.0, 150.0);
        let pts = ellipse(
            c,
            50.0,
            30.0,
            37.0,
            (0..400).map(|k| TAU * k as f64 / 400.0),
        );
        let pca = pca_axis(&pts, None).unwrap();
        let want = Vector2::new(37f64.to_radians().cos(), 37f64.to_radians().sin());
        assert!(angle_between_lines(pca.major, want) < 1e-6);
        assert_relative_eq!(pca.centroid, c, epsilon = 1e-9);
        assert!(pca.eigenvalues[0] > pca.eigenvalues[1]);
        assert_relative_eq!(pca.eigenvalues[0], 50.0 * 50.0 / 2.0, max_relative = 1e-9);
        assert_relative_eq!(pca.eigenvalues[1], 30.0 * 30.0 / 2.0, max_relative = 1e-9);
        assert_relative_eq!(pca.major.dot(&pca.minor), 0.0, epsilon = 1e-15);
        assert!(pca.major.x > 0.0);
    }

    #[test]
    fn arc_length_weights_undo_uneven_sampling() {
        let c = Point2::new(200.0, 150.0);
        // Dense near t = 0, sparse near t = π.
        let params = (0..600).map(|k| {
            let u = TAU * k as f64 / 600.0;
            u - 0.8 * u.sin()
        });
        let pts = ellipse(c, 50.0, 30.0, 37.0, params);
        let plain = pca_axis(&pts, None).unwrap();
        assert!(
            (plain.centroid - c).norm() > 5.0,
            "the test needs a biased sampling"
        );
        let w = arc_length_weights(&pts);
        let pca = pca_axis(&pts, Some(&w)).unwrap();
        assert!((pca.centroid - c).norm() < 0.01, "{}", pca.centroid);
        let want = Vector2::new(37f64.to_radians().cos(), 37f64.to_radians().sin());
        assert!(angle_between_lines(pca.major, want) < 1e-3);
    }

    #[test]
    fn near_circle_still_has_a_major_direction() {
        let pts = ellipse(
            Point2::new(10.0, -4.0),
            50.0,
            49.5,
            37.0,
            (0..360).map(|k| TAU * k as f64 / 360.0),
        );
        let pca = pca_axis(&pts, None).unwrap();
        let want = Vector2::new(37f64.to_radians().cos(), 37f64.to_radians().sin());
        assert!(angle_between_lines(pca.major, want) < 1e-6);
        assert!(pca.anisotropy() > 0.01);
    }

    #[test]
    fn pca_degenerate_inputs_are_errors() {
        let p = Point2::new(1.0, 2.0);
        assert!(matches!(
            pca_axis(&[p, p], None),
            Err(GeometryError::TooFewPoints { .. })
        ));
        assert_eq!(
            pca_axis(&[p, p, p], None),
            Err(GeometryError::CoincidentPoints)
        );
        let q = Point2::new(3.0, 5.0);
        assert_eq!(
            pca_axis(&[p, q, p], Some(&[0.0, 0.0, 0.0])),
            Err(GeometryError::ZeroWeight)
        );
        assert_eq!(
            pca_axis(&[p, q, p], Some(&[1.0, 0.0, 1.0])),
            Err(GeometryError::CoincidentPoints)
        );
        assert_eq!(
            pca_axis(&[p, q, p], Some(&[1.0, -1.0, 1.0])),
            Err(GeometryError::BadWeight { index: 1 })
        );
        assert_eq!(
            pca_axis(&[p, q, p], Some(&[1.0, f64::NAN, 1.0])),
            Err(GeometryError::BadWeight { index: 1 })
        );
        assert!(matches!(
            pca_axis(&[p, q, p], Some(&[1.0])),
            Err(GeometryError::WeightCount { .. })
        ));
        let nan = Point2::new(f64::NAN, 0.0);
        assert_eq!(
            pca_axis(&[p, q, nan], None),
            Err(GeometryError::NonFinitePoint { index: 2 })
        );
        let circle: Vec<_> = (0..64)
            .map(|k| Point2::new((TAU * k as f64 / 64.0).cos(), (TAU * k as f64 / 64.0).sin()))
            .collect();
        assert!(matches!(
            pca_axis(&circle, None),
            Err(GeometryError::IsotropicSpread(..))
        ));
        // Collinear points are fine: the line is the major axis.
        let line = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(2.0, 2.0),
        ];
        let pca = pca_axis(&line, None).unwrap();
        assert_relative_eq!(
            pca.major,
            Vector2::new(1.0, 1.0).normalize(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn model_frame_round_trip_and_paper_scale() {
        let k = ModelFrame::scale_from_length(881.4, 74.5);
        assert!((k - 11.83).abs() < 0.01);
        assert!(ModelFrame::scale_from_length(0.0, 74.5).is_nan());
        let axis = Axis::new(Point2::new(100.0, 80.0), Vector2::new(0.0, 1.0)).unwrap();
        let frame = ModelFrame::new(&axis, Point2::new(103.0, 20.0), k).unwrap();
        // Apex foot (100, 20) is the origin; straight down the image is +z.
        assert_relative_eq!(
            frame.to_model(Point2::new(100.0, 20.0)),
            Point2::new(0.0, 0.0),
            epsilon = 1e-12
        );
        let p = Point2::new(100.0 - 2.0 * k, 20.0 + 5.0 * k);
        let (s, z) = frame.to_model_signed(p);
        assert_relative_eq!(z, 5.0, epsilon = 1e-12);
        // n = (−1, 0) for d = (0, 1): the point left of the axis has s > 0.
        assert_relative_eq!(s, 2.0, epsilon = 1e-12);
        assert_relative_eq!(frame.to_image(s, z), p, epsilon = 1e-9);
        assert!(ModelFrame::new(&axis, Point2::origin(), -1.0).is_err());
    }

    #[test]
    fn foot_hand_computed() {
        // Axis through (1, 1) along (3, 4)/5; p = (4, 1): t = (3, 0)·(0.6, 0.8) = 1.8.
        let axis = Axis::new(Point2::new(1.0, 1.0), Vector2::new(3.0, 4.0)).unwrap();
        let p = Point2::new(4.0, 1.0);
        let f = axis.foot(p);
        assert_relative_eq!(
            f,
            Point2::new(1.0 + 1.8 * 0.6, 1.0 + 1.8 * 0.8),
            epsilon = 1e-12
        );
        assert_relative_eq!((p - f).dot(&axis.direction), 0.0, epsilon = 1e-12);
        assert_relative_eq!(axis.to_axial(f).1, 0.0, epsilon = 1e-12);
        // n = (−0.8, 0.6); s = (3, 0)·n = −2.4
        let (t, s) = axis.to_axial(p);
        assert_relative_eq!(t, 1.8, epsilon = 1e-12);
        assert_relative_eq!(s, -2.4, epsilon = 1e-12);
        assert_relative_eq!(axis.from_axial(t, s), p, epsilon = 1e-12);
        assert_relative_eq!(axis.mirror(axis.mirror(p)), p, epsilon = 1e-12);
        assert_relative_eq!(axis.foot(axis.mirror(p)), f, epsilon = 1e-12);
        assert_relative_eq!(
            axis.angle_deg(),
            4f64.atan2(3.0).to_degrees(),
            epsilon = 1e-12
        );
        let left = Axis::new(Point2::origin(), Vector2::new(-1.0, -0.0)).unwrap();
        assert_eq!(left.angle_deg(), 180.0);
        assert!(Axis::new(Point2::origin(), Vector2::zeros()).is_err());
        assert_eq!(
            axis.oriented_toward(Point2::new(1.0, -10.0)).direction,
            -axis.direction
        );
    }

    fn symmetric_scene(axis: &Axis) -> Vec<Vec<Point2>> {
        // Curves given in axial coordinates (t, s), symmetric in s, then mapped to the image.
        let outer: Vec<_> = (0..720)
            .map(|k| {
                let u = TAU * k as f64 / 720.0;
                let t = 120.0 * u.cos() + 10.0 * (2.0 * u).cos();
                axis.from_axial(t, 100.0 * u.sin())
            })
            .collect();
        let lens: Vec<_> = (0..200)
            .map(|k| {
                let u = TAU * k as f64 / 200.0;
                axis.from_axial(-60.0 + 20.0 * u.cos(), 45.0 * u.sin())
            })
            .collect();
        vec![outer, lens]
    }

    #[test]
    fn a_bounded_residual_is_the_residual_or_none() {
        let truth = Axis::new(Point2::new(300.0, 250.0), Vector2::new(0.9, 0.3)).unwrap();
        let mut curves = symmetric_scene(&truth);
        // More vertices than one chunk, so that the parallel sum has several.
        curves.push(
            (0..3 * MIRROR_CHUNK)
                .map(|k| {
                    let u = TAU * k as f64 / (3 * MIRROR_CHUNK) as f64;
                    truth.from_axial(10.0 + 30.0 * u.cos(), 70.0 * u.sin())
                })
                .collect(),
        );
        let problem = MirrorProblem::new(&curves).unwrap();
        for deg in [0.0, 0.5, 2.0, 10.0, 45.0] {
            let a = truth.rotated_about(truth.point, f64::to_radians(deg));
            let r = mirror_residual(&a, &curves);
            assert_eq!(problem.residual(&a).to_bits(), r.to_bits(), "{deg}°");
            assert_eq!(problem.residual_below(&a, f64::INFINITY), Some(r));
            assert_eq!(
                problem.residual_below(&a, r),
                Some(r),
                "{deg}°: at the bound"
            );
            assert_eq!(problem.residual_below(&a, 2.0 * r + 1e-9), Some(r));
            if r > 0.0 {
                assert_eq!(problem.residual_below(&a, 0.5 * r), None, "{deg}°");
            }
        }
        assert!(MirrorProblem::new(&[vec![]]).is_none());
    }

    #[test]
    fn symmetry_refinement_recovers_a_perturbed_axis() {
        let truth = Axis::new(Point2::new(300.0, 250.0), Vector2::new(0.9, 0.3)).unwrap();
        let curves = symmetric_scene(&truth);
        assert!(mirror_residual(&truth, &curves) < 1e-3);
        let bad = truth.rotated_about(truth.point, 2f64.to_radians());
        let bad = Axis {
            point: bad.point + bad.normal() * 1.5,
            direction: bad.direction,
        };
        let r0 = mirror_residual(&bad, &curves);
        assert!(r0 > 1.0, "{r0}");
        let (fixed, r) = refine_axis_by_symmetry(&bad, &curves, 5.0, 5.0);
        assert!(r < 0.02, "{r}");
        assert!(angle_between_lines(fixed.direction, truth.direction).to_degrees() < 0.01);
        assert!(truth.to_axial(fixed.point).1.abs() < 0.02);
        assert!(fixed.direction.dot(&truth.direction) > 0.0);
        // Degenerate inputs never panic.
        assert!(mirror_residual(&truth, &[]).is_nan());
        let (same, nan) = refine_axis_by_symmetry(&truth, &[vec![]], 1.0, 1.0);
        assert!(nan.is_nan() && same == truth);
        let (same, _) = refine_axis_by_symmetry(&bad, &curves, f64::NAN, 0.0);
        assert_eq!(same, bad);
    }
}
