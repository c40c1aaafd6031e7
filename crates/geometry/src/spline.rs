//! Interpolating cubic splines: the scalar form `y(x)` of Dai et al. (2010), Eq. 14, and its
//! parametric generalisation used for tissue profiles.
//!
//! # Algorithm
//!
//! A cubic spline through `P₀..Pₙ` at parameters `t₀ < … < tₙ` is, on `[tᵢ, tᵢ₊₁]` with
//! `hᵢ = tᵢ₊₁ − tᵢ` and `u = t − tᵢ`,
//!
//! `S(t) = aᵢ + bᵢ u + cᵢ u² + dᵢ u³`, `aᵢ = Pᵢ`, `cᵢ = Mᵢ / 2`, `dᵢ = (Mᵢ₊₁ − Mᵢ) / (6 hᵢ)`,
//! `bᵢ = (Pᵢ₊₁ − Pᵢ)/hᵢ − hᵢ (2Mᵢ + Mᵢ₊₁) / 6`,
//!
//! where the moments `Mᵢ = S''(tᵢ)` solve the tridiagonal system of Eq. 14 (continuity of `S'`)
//!
//! `hᵢ₋₁ Mᵢ₋₁ + 2 (hᵢ₋₁ + hᵢ) Mᵢ + hᵢ Mᵢ₊₁ = 6 (Δᵢ − Δᵢ₋₁)`, `Δᵢ = (Pᵢ₊₁ − Pᵢ)/hᵢ`,
//!
//! closed by one equation per end: natural `M₀ = 0` (`Mₙ = 0`), or clamped `S'(t₀) = D₀`:
//! `2h₀ M₀ + h₀ M₁ = 6 (Δ₀ − D₀)` (`hₙ₋₁ Mₙ₋₁ + 2hₙ₋₁ Mₙ = 6 (Dₙ − Δₙ₋₁)`). The system is strictly
//! diagonally dominant and is solved by the Thomas algorithm in O(n), once per coordinate.
//!
//! [`CubicSpline1`] is the paper's scalar form (`t = x`). [`CubicSpline2`] applies it to `x(t)` and
//! `y(t)` with the chord-length parameter `tᵢ₊₁ = tᵢ + |Pᵢ₊₁ − Pᵢ|`, so profiles that are not
//! functions of one coordinate (a lens, a cornea seen in `(r, z)`) work; the curve then has speed
//! `|S'| ≈ 1`.
//!
//! # Poles of a surface of revolution
//!
//! For a half-profile in the `(r, z)` half-plane that starts or ends on the axis (`r = 0`), use
//! [`EndCondition::Clamped`] with a tangent perpendicular to the axis there (`(1, 0)` at a start
//! that leaves the axis, `(−1, 0)` at an end that returns to it); the revolved surface is then
//! smooth (no cone point) at the pole. Endpoints and knots are reproduced bit for bit, so a point
//! on the axis stays exactly on it.
//!
//! # References
//!
//! Dai et al. 2010, Eq. 14 ([doi:10.1155/2010/921469]); de Boor, *A Practical Guide to Splines*,
//! ch. IV (the moment form and end conditions).
//!
//! [doi:10.1155/2010/921469]: https://doi.org/10.1155/2010/921469

use eyeforge_core::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::GeometryError;

/// End condition of a parametric cubic spline at one end.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum EndCondition {
    /// Zero second derivative at the end.
    Natural,
    /// Prescribed first derivative `dP/dt` at the end, used as given. With the chord-length
    /// parameter of [`CubicSpline2::interpolate`] the curve has speed ≈ 1, so pass a unit vector
    /// (see [`EndCondition::unit_tangent`]); a longer vector overshoots.
    Clamped(Vector2),
}

impl EndCondition {
    /// `Clamped` with `direction` normalised to unit length (the natural speed of a chord-length
    /// spline). A zero or non-finite direction gives a non-finite tangent, which
    /// [`CubicSpline2::interpolate`] rejects.
    pub fn unit_tangent(direction: Vector2) -> Self {
        Self::Clamped(direction / direction.norm())
    }
}

#[derive(Clone, Copy)]
enum ScalarEnd {
    Natural,
    Clamped(f64),
}

/// Moments `M₀..Mₙ` (second derivatives at the knots) of the cubic spline through `y` with knot
/// spacings `h` (Dai et al. 2010, Eq. 14, with the end rows of the module doc); Thomas algorithm.
fn moments(h: &[f64], y: &[f64], start: ScalarEnd, end: ScalarEnd) -> Vec<f64> {
    let n = h.len();
    let delta: Vec<f64> = (0..n).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    let (mut a, mut b, mut c, mut d) = (
        vec![0.0; n + 1],
        vec![0.0; n + 1],
        vec![0.0; n + 1],
        vec![0.0; n + 1],
    );
    match start {
        ScalarEnd::Natural => b[0] = 1.0,
        ScalarEnd::Clamped(d0) => {
            b[0] = 2.0 * h[0];
            c[0] = h[0];
            d[0] = 6.0 * (delta[0] - d0);
        }
    }
    for i in 1..n {
        a[i] = h[i - 1];
        b[i] = 2.0 * (h[i - 1] + h[i]);
        c[i] = h[i];
        d[i] = 6.0 * (delta[i] - delta[i - 1]);
    }
    match end {
        ScalarEnd::Natural => b[n] = 1.0,
        ScalarEnd::Clamped(dn) => {
            a[n] = h[n - 1];
            b[n] = 2.0 * h[n - 1];
            d[n] = 6.0 * (dn - delta[n - 1]);
        }
    }
    // Thomas: forward elimination, back substitution.
    for i in 1..=n {
        let w = a[i] / b[i - 1];
        b[i] -= w * c[i - 1];
        d[i] -= w * d[i - 1];
    }
    let mut m = vec![0.0; n + 1];
    m[n] = d[n] / b[n];
    for i in (0..n).rev() {
        m[i] = (d[i] - c[i] * m[i + 1]) / b[i];
    }
    m
}

/// Per-segment coefficients `[a, b, c, d]` from the moments (module doc).
fn coefficients(h: &[f64], y: &[f64], m: &[f64]) -> Vec<[f64; 4]> {
    (0..h.len())
        .map(|i| {
            let b = (y[i + 1] - y[i]) / h[i] - h[i] * (2.0 * m[i] + m[i + 1]) / 6.0;
            [y[i], b, 0.5 * m[i], (m[i + 1] - m[i]) / (6.0 * h[i])]
        })
        .collect()
}

fn poly(c: &[f64; 4], u: f64) -> f64 {
    c[0] + u * (c[1] + u * (c[2] + u * c[3]))
}

fn poly_d1(c: &[f64; 4], u: f64) -> f64 {
    c[1] + u * (2.0 * c[2] + u * 3.0 * c[3])
}

fn poly_d2(c: &[f64; 4], u: f64) -> f64 {
    2.0 * c[2] + 6.0 * c[3] * u
}

/// Segment index and local parameter for `t` in knots `k` (clamped to the range).
fn locate(k: &[f64], t: f64) -> (usize, f64) {
    let n = k.len() - 1;
    if !(t > k[0]) {
        return (0, 0.0);
    }
    if t >= k[n] {
        return (n - 1, k[n] - k[n - 1]);
    }
    let i = (k.partition_point(|&x| x <= t) - 1).min(n - 1);
    (i, t - k[i])
}

fn check_params(ts: &[f64]) -> Result<(), GeometryError> {
    for (i, &t) in ts.iter().enumerate() {
        if !t.is_finite() || (i > 0 && !(t > ts[i - 1])) {
            return Err(GeometryError::BadParameter { index: i });
        }
    }
    Ok(())
}

fn all_finite(c: &[[f64; 4]]) -> bool {
    c.iter().flatten().all(|v| v.is_finite())
}

/// Scalar natural (or clamped) cubic spline `y(x)`, the form of Dai et al. (2010), Eq. 14.
///
/// Outside `[x₀, xₙ]`, [`CubicSpline1::eval`] clamps `x` to the range (no extrapolation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CubicSpline1 {
    xs: Vec<f64>,
    coef: Vec<[f64; 4]>,
    last: f64,
}

impl CubicSpline1 {
    /// Natural cubic spline through `(xs[i], ys[i])` (`y'' = 0` at both ends).
    ///
    /// # Errors
    /// Fewer than 2 points, `xs` and `ys` of different lengths, non-finite values, or `xs` not
    /// strictly increasing.
    pub fn interpolate(xs: &[f64], ys: &[f64]) -> Result<Self, GeometryError> {
        Self::build(xs, ys, ScalarEnd::Natural, ScalarEnd::Natural)
    }

    /// Clamped cubic spline: `y'(x₀) = d0`, `y'(xₙ) = dn`.
    ///
    /// # Errors
    /// As [`CubicSpline1::interpolate`], plus [`GeometryError::BadTangent`] for non-finite slopes.
    pub fn interpolate_clamped(
        xs: &[f64],
        ys: &[f64],
        d0: f64,
        dn: f64,
    ) -> Result<Self, GeometryError> {
        if !d0.is_finite() {
            return Err(GeometryError::BadTangent { which: "start" });
        }
        if !dn.is_finite() {
            return Err(GeometryError::BadTangent { which: "end" });
        }
        Self::build(xs, ys, ScalarEnd::Clamped(d0), ScalarEnd::Clamped(dn))
    }

    fn build(
        xs: &[f64],
        ys: &[f64],
        start: ScalarEnd,
        end: ScalarEnd,
    ) -> Result<Self, GeometryError> {
        if xs.len() != ys.len() {
            return Err(GeometryError::ParameterCount {
                expected: ys.len(),
                got: xs.len(),
            });
        }
        if xs.len() < 2 {
            return Err(GeometryError::TooFewPoints {
                needed: 2,
                got: xs.len(),
            });
        }
        if let Some(index) = ys.iter().position(|y| !y.is_finite()) {
            return Err(GeometryError::NonFinitePoint { index });
        }
        check_params(xs)?;
        let h: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
        if h.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
            return Err(GeometryError::Overflow);
        }
        let m = moments(&h, ys, start, end);
        let coef = coefficients(&h, ys, &m);
        if !all_finite(&coef) {
            return Err(GeometryError::Overflow);
        }
        Ok(Self {
            xs: xs.to_vec(),
            coef,
            last: ys[ys.len() - 1],
        })
    }

    /// Value at `x` (clamped to `[x₀, xₙ]`; NaN for NaN). Exact at the knots.
    pub fn eval(&self, x: f64) -> f64 {
        if x.is_nan() {
            return f64::NAN;
        }
        if x >= self.xs[self.xs.len() - 1] {
            return self.last;
        }
        let (i, u) = locate(&self.xs, x);
        poly(&self.coef[i], u)
    }

    /// First derivative at `x` (clamped to the range).
    pub fn derivative(&self, x: f64) -> f64 {
        let (i, u) = locate(&self.xs, x);
        poly_d1(&self.coef[i], u)
    }

    /// Second derivative at `x` (clamped to the range).
    pub fn second_derivative(&self, x: f64) -> f64 {
        let (i, u) = locate(&self.xs, x);
        poly_d2(&self.coef[i], u)
    }

    /// The knots `x₀..xₙ`.
    pub fn knots(&self) -> &[f64] {
        &self.xs
    }
}

/// Serialized form of [`CubicSpline2`] (validated on deserialization).
#[derive(Serialize, Deserialize)]
struct Spline2Data {
    knots: Vec<f64>,
    coef_x: Vec<[f64; 4]>,
    coef_y: Vec<[f64; 4]>,
    end: Point2,
}

/// A parametric cubic spline `P(t) = (x(t), y(t))` through points `P₀..Pₙ` (Dai et al. 2010,
/// Eq. 14, applied per coordinate; see the [module documentation](self)).
///
/// # Serialized form (model.json)
///
/// `{"knots": [t₀..tₙ], "coef_x": [[a, b, c, d]; n], "coef_y": [[a, b, c, d]; n], "end": [x, y]}`:
/// on `[tᵢ, tᵢ₊₁]`, `x(t) = a + b u + c u² + d u³` with `u = t − tᵢ` (likewise `y`), and `end = Pₙ`
/// exactly. Deserialization validates the shape (strictly increasing finite knots, one
/// coefficient row per segment, finite values) and fails otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Spline2Data", into = "Spline2Data")]
pub struct CubicSpline2 {
    knots: Vec<f64>,
    coef_x: Vec<[f64; 4]>,
    coef_y: Vec<[f64; 4]>,
    end: Point2,
}

impl TryFrom<Spline2Data> for CubicSpline2 {
    type Error = GeometryError;
    fn try_from(d: Spline2Data) -> Result<Self, GeometryError> {
        if d.knots.len() < 2 {
            return Err(GeometryError::TooFewPoints {
                needed: 2,
                got: d.knots.len(),
            });
        }
        check_params(&d.knots)?;
        let n = d.knots.len() - 1;
        if d.coef_x.len() != n || d.coef_y.len() != n {
            return Err(GeometryError::ParameterCount {
                expected: n,
                got: d.coef_x.len().min(d.coef_y.len()),
            });
        }
        if !(all_finite(&d.coef_x)
            && all_finite(&d.coef_y)
            && d.end.x.is_finite()
            && d.end.y.is_finite())
        {
            return Err(GeometryError::NonFinitePoint { index: 0 });
        }
        Ok(Self {
            knots: d.knots,
            coef_x: d.coef_x,
            coef_y: d.coef_y,
            end: d.end,
        })
    }
}

impl From<CubicSpline2> for Spline2Data {
    fn from(s: CubicSpline2) -> Self {
        Self {
            knots: s.knots,
            coef_x: s.coef_x,
            coef_y: s.coef_y,
            end: s.end,
        }
    }
}

/// Gauss–Legendre nodes and weights on `[−1, 1]`, 5 points (exact for degree 9).
const GL5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

impl CubicSpline2 {
    /// Interpolating spline through `points` with the chord-length parameter
    /// (`t₀ = 0`, `tᵢ₊₁ = tᵢ + |Pᵢ₊₁ − Pᵢ|`) and the given end conditions.
    ///
    /// # Errors
    /// Fewer than 2 points, a non-finite coordinate, consecutive points that coincide (closer
    /// than 1e−12 of the total chord length; the error names the index), a non-finite clamped
    /// tangent, or an overflow.
    pub fn interpolate(
        points: &[Point2],
        start: EndCondition,
        end: EndCondition,
    ) -> Result<Self, GeometryError> {
        Self::validate_points(points)?;
        let mut ts = Vec::with_capacity(points.len());
        let mut t = 0.0;
        ts.push(t);
        for w in points.windows(2) {
            t += (w[1] - w[0]).norm();
            ts.push(t);
        }
        if !t.is_finite() {
            return Err(GeometryError::Overflow);
        }
        for (i, w) in ts.windows(2).enumerate() {
            if !(w[1] - w[0] > 1e-12 * t) {
                return Err(GeometryError::DuplicatePoint {
                    index: i,
                    next: i + 1,
                });
            }
        }
        Self::build(points, &ts, start, end)
    }

    /// Interpolating spline with caller-given parameters `params` (finite, strictly increasing),
    /// e.g. to reproduce a known parametric cubic or to share knots between curves. Clamped
    /// tangents are derivatives with respect to these parameters.
    ///
    /// # Errors
    /// As [`CubicSpline2::interpolate`], plus a parameter count mismatch or parameters that are
    /// not strictly increasing.
    pub fn interpolate_with_params(
        points: &[Point2],
        params: &[f64],
        start: EndCondition,
        end: EndCondition,
    ) -> Result<Self, GeometryError> {
        if params.len() != points.len() {
            return Err(GeometryError::ParameterCount {
                expected: points.len(),
                got: params.len(),
            });
        }
        Self::validate_points(points)?;
        check_params(params)?;
        Self::build(points, params, start, end)
    }

    fn validate_points(points: &[Point2]) -> Result<(), GeometryError> {
        if points.len() < 2 {
            return Err(GeometryError::TooFewPoints {
                needed: 2,
                got: points.len(),
            });
        }
        if let Some(index) = points
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(GeometryError::NonFinitePoint { index });
        }
        if let Some(index) = points.windows(2).position(|w| w[0] == w[1]) {
            return Err(GeometryError::DuplicatePoint {
                index,
                next: index + 1,
            });
        }
        Ok(())
    }

    fn build(
        points: &[Point2],
        ts: &[f64],
        start: EndCondition,
        end: EndCondition,
    ) -> Result<Self, GeometryError> {
        let split = |e: EndCondition, which: &'static str| match e {
            EndCondition::Natural => Ok((ScalarEnd::Natural, ScalarEnd::Natural)),
            EndCondition::Clamped(v) if v.x.is_finite() && v.y.is_finite() => {
                Ok((ScalarEnd::Clamped(v.x), ScalarEnd::Clamped(v.y)))
            }
            EndCondition::Clamped(_) => Err(GeometryError::BadTangent { which }),
        };
        let (sx, sy) = split(start, "start")?;
        let (ex, ey) = split(end, "end")?;
        let h: Vec<f64> = ts.windows(2).map(|w| w[1] - w[0]).collect();
        if h.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
            return Err(GeometryError::Overflow);
        }
        let xs: Vec<f64> = points.iter().map(|p| p.x).collect();
        let ys: Vec<f64> = points.iter().map(|p| p.y).collect();
        let coef_x = coefficients(&h, &xs, &moments(&h, &xs, sx, ex));
        let coef_y = coefficients(&h, &ys, &moments(&h, &ys, sy, ey));
        if !all_finite(&coef_x) || !all_finite(&coef_y) {
            return Err(GeometryError::Overflow);
        }
        Ok(Self {
            knots: ts.to_vec(),
            coef_x,
            coef_y,
            end: points[points.len() - 1],
        })
    }

    /// Number of cubic segments (`n` for `n + 1` points).
    pub fn segment_count(&self) -> usize {
        self.coef_x.len()
    }

    /// Point at parameter `t`, clamped to [`CubicSpline2::t_range`] (no extrapolation; NaN for
    /// NaN). Exact (bit for bit) at the knots, including both ends.
    pub fn eval(&self, t: f64) -> Point2 {
        if t.is_nan() {
            return Point2::new(f64::NAN, f64::NAN);
        }
        if t >= self.knots[self.knots.len() - 1] {
            return self.end;
        }
        let (i, u) = locate(&self.knots, t);
        Point2::new(poly(&self.coef_x[i], u), poly(&self.coef_y[i], u))
    }

    /// First derivative `dP/dt` at `t` (clamped to the range).
    pub fn derivative(&self, t: f64) -> Vector2 {
        let (i, u) = locate(&self.knots, t);
        Vector2::new(poly_d1(&self.coef_x[i], u), poly_d1(&self.coef_y[i], u))
    }

    /// Second derivative `d²P/dt²` at `t` (clamped to the range).
    pub fn second_derivative(&self, t: f64) -> Vector2 {
        let (i, u) = locate(&self.knots, t);
        Vector2::new(poly_d2(&self.coef_x[i], u), poly_d2(&self.coef_y[i], u))
    }

    /// `(t₀, tₙ)`.
    pub fn t_range(&self) -> (f64, f64) {
        (self.knots[0], self.knots[self.knots.len() - 1])
    }

    /// The knots `t₀..tₙ`.
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The interpolated points `P₀..Pₙ` (exactly as given).
    pub fn points(&self) -> Vec<Point2> {
        let mut p: Vec<Point2> = self
            .coef_x
            .iter()
            .zip(&self.coef_y)
            .map(|(x, y)| Point2::new(x[0], y[0]))
            .collect();
        p.push(self.end);
        p
    }

    fn at(&self, i: usize, u: f64) -> Point2 {
        Point2::new(poly(&self.coef_x[i], u), poly(&self.coef_y[i], u))
    }

    fn knot_point(&self, i: usize) -> Point2 {
        if i == self.coef_x.len() {
            self.end
        } else {
            Point2::new(self.coef_x[i][0], self.coef_y[i][0])
        }
    }

    /// Arc length of segment `i`: adaptive 5-point Gauss–Legendre (an interval is halved until
    /// the halves agree with the whole to 1e−12 relative, at most 24 levels), robust where the
    /// speed nearly vanishes.
    fn segment_length(&self, i: usize) -> f64 {
        let speed =
            |u: f64| Vector2::new(poly_d1(&self.coef_x[i], u), poly_d1(&self.coef_y[i], u)).norm();
        let gl = |a: f64, b: f64| {
            let (c, r) = (0.5 * (a + b), 0.5 * (b - a));
            GL5.iter().map(|&(x, w)| w * speed(c + r * x)).sum::<f64>() * r
        };
        let h = self.knots[i + 1] - self.knots[i];
        let mut total = 0.0;
        let mut stack = vec![(0.0, h, gl(0.0, h), 0u32)];
        while let Some((a, b, whole, depth)) = stack.pop() {
            let m = 0.5 * (a + b);
            let (l, r) = (gl(a, m), gl(m, b));
            if depth >= 24 || !((l + r - whole).abs() > 1e-12 * (l + r).abs().max(1e-300)) {
                total += l + r;
            } else {
                stack.push((a, m, l, depth + 1));
                stack.push((m, b, r, depth + 1));
            }
        }
        total
    }

    /// Arc length `∫ |P'(t)| dt` (adaptive Gauss–Legendre per segment, relative error ~1e−12).
    pub fn length(&self) -> f64 {
        (0..self.segment_count())
            .map(|i| self.segment_length(i))
            .sum()
    }

    /// Polyline approximation: every segment of the output is at most `max_chord` long, the knots
    /// (hence both endpoints) are included exactly, and each spline segment is split uniformly in
    /// its parameter (doubling the split until the chord bound holds).
    ///
    /// A non-finite or non-positive `max_chord` returns just the knots ([`CubicSpline2::points`]);
    /// at most 2²⁰ pieces per segment are made (the bound may then not hold).
    pub fn sample(&self, max_chord: f64) -> Vec<Point2> {
        if !(max_chord.is_finite() && max_chord > 0.0) {
            return self.points();
        }
        const CAP: usize = 1 << 20;
        let mut out = vec![self.knot_point(0)];
        for i in 0..self.segment_count() {
            let h = self.knots[i + 1] - self.knots[i];
            let est = self.segment_length(i) / max_chord;
            let mut m = if est.is_finite() {
                (est.ceil() as usize).clamp(1, CAP)
            } else {
                CAP
            };
            loop {
                let pts: Vec<Point2> = (1..m)
                    .map(|k| self.at(i, h * k as f64 / m as f64))
                    .collect();
                let mut prev = self.knot_point(i);
                let mut ok = true;
                for &p in pts.iter().chain(std::iter::once(&self.knot_point(i + 1))) {
                    if !((p - prev).norm() <= max_chord) {
                        ok = false;
                        break;
                    }
                    prev = p;
                }
                if ok || m >= CAP {
                    out.extend(pts);
                    break;
                }
                m = (m * 2).min(CAP);
            }
            out.push(self.knot_point(i + 1));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::PI;

    #[test]
    fn scalar_spline_known_values() {
        // Burden & Faires, Numerical Analysis, §3.5 Example 1: natural spline through
        // (1, 2), (2, 3), (3, 5): S₀ = 2 + ¾(x−1) + ¼(x−1)³, S₁ = 3 + 3/2(x−2) + ¾(x−2)² − ¼(x−2)³.
        let s = CubicSpline1::interpolate(&[1.0, 2.0, 3.0], &[2.0, 3.0, 5.0]).unwrap();
        for x in [1.0, 1.3, 1.5, 2.0, 2.25, 2.8, 3.0] {
            let want = if x <= 2.0 {
                2.0 + 0.75 * (x - 1.0) + 0.25 * (x - 1.0f64).powi(3)
            } else {
                3.0 + 1.5 * (x - 2.0) + 0.75 * (x - 2.0f64).powi(2) - 0.25 * (x - 2.0f64).powi(3)
            };
            assert_relative_eq!(s.eval(x), want, epsilon = 1e-14);
        }
        // (0,0), (1,1), (2,0): M₁ = −3, S(0.5) = 0.6875.
        let s = CubicSpline1::interpolate(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0]).unwrap();
        assert_relative_eq!(s.eval(0.5), 0.6875, epsilon = 1e-15);
        assert_relative_eq!(s.second_derivative(1.0), -3.0, epsilon = 1e-14);
        assert_eq!(s.second_derivative(0.0), 0.0);
        assert_eq!(s.eval(-1.0), 0.0);
        assert!(s.eval(f64::NAN).is_nan());
        assert!(CubicSpline1::interpolate(&[0.0, 0.0], &[1.0, 2.0]).is_err());
        assert!(CubicSpline1::interpolate(&[0.0], &[1.0]).is_err());
        assert!(CubicSpline1::interpolate(&[0.0, 1.0], &[1.0]).is_err());
    }

    #[test]
    fn clamped_splines_reproduce_cubics() {
        let f = |x: f64| 0.5 * x * x * x - 2.0 * x * x + x - 3.0;
        let df = |x: f64| 1.5 * x * x - 4.0 * x + 1.0;
        let xs = [-1.0, -0.2, 0.5, 1.7, 2.0, 3.5];
        let ys: Vec<f64> = xs.iter().map(|&x| f(x)).collect();
        let s = CubicSpline1::interpolate_clamped(&xs, &ys, df(-1.0), df(3.5)).unwrap();
        for k in 0..=100 {
            let x = -1.0 + 4.5 * k as f64 / 100.0;
            assert_relative_eq!(s.eval(x), f(x), epsilon = 1e-12);
        }
        // Parametric: P(t) = (cubic, cubic) at non-uniform parameters.
        let p = |t: f64| Point2::new(t * t * t - t, 2.0 - 0.3 * t * t + 0.7 * t * t * t);
        let dp = |t: f64| Vector2::new(3.0 * t * t - 1.0, -0.6 * t + 2.1 * t * t);
        let ts = [0.0, 0.3, 0.45, 1.0, 1.6, 2.0];
        let pts: Vec<Point2> = ts.iter().map(|&t| p(t)).collect();
        let s = CubicSpline2::interpolate_with_params(
            &pts,
            &ts,
            EndCondition::Clamped(dp(0.0)),
            EndCondition::Clamped(dp(2.0)),
        )
        .unwrap();
        for k in 0..=100 {
            let t = 2.0 * k as f64 / 100.0;
            assert_relative_eq!(s.eval(t), p(t), epsilon = 1e-12);
            assert_relative_eq!(s.derivative(t), dp(t), epsilon = 1e-11);
        }
    }

    #[test]
    fn interpolates_points_exactly_and_natural_ends() {
        let pts: Vec<Point2> = (0..12)
            .map(|k| {
                Point2::new(
                    (k as f64 * 0.7).cos() * 10.0,
                    (k as f64 * 0.9).sin() * 5.0 + k as f64,
                )
            })
            .collect();
        let s =
            CubicSpline2::interpolate(&pts, EndCondition::Natural, EndCondition::Natural).unwrap();
        for (t, p) in s.knots().iter().zip(&pts) {
            assert_eq!(s.eval(*t), *p);
        }
        assert_eq!(s.points(), pts);
        let (t0, t1) = s.t_range();
        assert_eq!(s.second_derivative(t0), Vector2::zeros());
        assert!(s.second_derivative(t1).norm() < 1e-9);
        let sampled = s.sample(0.25);
        assert_eq!(sampled[0], pts[0]);
        assert_eq!(*sampled.last().unwrap(), pts[11]);
        assert!(sampled.windows(2).all(|w| (w[1] - w[0]).norm() <= 0.25));
        for p in &pts {
            assert!(sampled.contains(p));
        }
        let (t0, t1) = s.t_range();
        let fine: f64 = (0..200000)
            .map(|k| {
                (s.eval(t0 + (t1 - t0) * (k + 1) as f64 / 200000.0)
                    - s.eval(t0 + (t1 - t0) * k as f64 / 200000.0))
                .norm()
            })
            .sum();
        assert_relative_eq!(s.length(), fine, max_relative = 1e-8);
        let poly_len: f64 = s
            .sample(0.001)
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum();
        assert_relative_eq!(s.length(), poly_len, max_relative = 1e-6);
    }

    #[test]
    fn half_circle_profile_with_clamped_pole_tangents() {
        let r = 7.8;
        let pts: Vec<Point2> = (0..17)
            .map(|k| {
                let phi = PI * k as f64 / 16.0;
                Point2::new(
                    if k == 0 || k == 16 {
                        0.0
                    } else {
                        r * phi.sin()
                    },
                    -r * phi.cos(),
                )
            })
            .collect();
        let s = CubicSpline2::interpolate(
            &pts,
            EndCondition::unit_tangent(Vector2::new(1.0, 0.0)),
            EndCondition::unit_tangent(Vector2::new(-1.0, 0.0)),
        )
        .unwrap();
        let (t0, t1) = s.t_range();
        let mut worst: f64 = 0.0;
        for k in 0..=4000 {
            let p = s.eval(t0 + (t1 - t0) * k as f64 / 4000.0);
            worst = worst.max((p.coords.norm() - r).abs());
        }
        assert!(worst < 1e-4 * r, "max radial error {worst}");
        let sampled = s.sample(0.1);
        assert_eq!(sampled[0].x, 0.0);
        assert_eq!(sampled.last().unwrap().x, 0.0);
        assert_relative_eq!(s.length(), PI * r, max_relative = 1e-4);
    }

    #[test]
    fn spline_errors_and_serde() {
        let a = Point2::new(0.0, 0.0);
        let b = Point2::new(1.0, 0.0);
        let nat = EndCondition::Natural;
        assert_eq!(
            CubicSpline2::interpolate(&[a, b, b], nat, nat),
            Err(GeometryError::DuplicatePoint { index: 1, next: 2 })
        );
        assert!(matches!(
            CubicSpline2::interpolate(&[a], nat, nat),
            Err(GeometryError::TooFewPoints { .. })
        ));
        assert!(CubicSpline2::interpolate(&[a, Point2::new(f64::NAN, 1.0)], nat, nat).is_err());
        assert!(CubicSpline2::interpolate(
            &[a, b],
            EndCondition::unit_tangent(Vector2::zeros()),
            nat
        )
        .is_err());
        let line = CubicSpline2::interpolate(&[a, b], nat, nat).unwrap();
        assert_relative_eq!(line.eval(0.5), Point2::new(0.5, 0.0), epsilon = 1e-15);
        let json = serde_json::to_string(&line).unwrap();
        let back: CubicSpline2 = serde_json::from_str(&json).unwrap();
        assert_eq!(back, line);
        let broken = r#"{"knots":[0.0,0.0],"coef_x":[[0,0,0,0]],"coef_y":[[0,0,0,0]],"end":[0,0]}"#;
        assert!(serde_json::from_str::<CubicSpline2>(broken).is_err());
        let short = r#"{"knots":[0.0,1.0],"coef_x":[],"coef_y":[],"end":[0,0]}"#;
        assert!(serde_json::from_str::<CubicSpline2>(short).is_err());
    }
}
