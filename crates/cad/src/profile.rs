//! Tissue profiles as exact B-spline curves of the `(r, z)` half-plane.
//!
//! Every boundary chain of a [`Model`] becomes one or more clamped, non-rational B-spline
//! curves ([`BSpline2`]):
//!
//! * a `spline` chain (a parametric cubic spline, [`CubicSpline2`]) becomes **one** cubic
//!   B-spline with the spline's own knots `t₀..tₙ`, converted exactly by blossoming: on the
//!   knot vector `τ = (t₀⁴, t₁^m₁, …, tₙ₋₁^mₙ₋₁, tₙ⁴)` the control point `dⱼ` is the polar form
//!   (blossom) of any polynomial piece on a non-empty span `[τₗ, τₗ₊₁]`, `j ≤ l ≤ j+3`,
//!   evaluated at `(τⱼ₊₁, τⱼ₊₂, τⱼ₊₃)` (Ramshaw 1989; de Boor, *A Practical Guide to Splines*,
//!   ch. IX; Piegl & Tiller, *The NURBS Book*, §2.2, §5.4). For a cubic piece
//!   `a + b u + c u² + d u³` the blossom is
//!   `a + b (u₁+u₂+u₃)/3 + c (u₁u₂+u₁u₃+u₂u₃)/3 + d u₁u₂u₃`. The interpolating splines of the model
//!   are C², so every interior knot has multiplicity `mᵢ = 1`; a knot where the stored pieces
//!   are only C¹ (C⁰) gets multiplicity 2 (3), so any piecewise cubic is represented exactly.
//! * a `polyline` chain becomes one degree-1 B-spline (a straight segment) per edge;
//! * an `axis` chain is one straight segment on `r = 0` (it bounds the profile but revolves
//!   into nothing).
//!
//! [`TissueProfile`] lists a tissue's curves in the direction that leaves the tissue on the
//! left (counter-clockwise), as the model's [`eyeforge_model::ChainRef`]s say, with the
//! junctions shared bit for bit between consecutive curves.

use eyeforge_core::{Point2, Side, TissueName};
use eyeforge_geometry::CubicSpline2;
use eyeforge_model::{Chain, ChainKind, Model, Tissue};

use crate::CadError;

/// Points closer than this (mm) are the same junction; farther apart, a region is open.
pub const JUNCTION_TOL_MM: f64 = 1e-6;
/// `r` at most this (mm) counts as on the axis (and is snapped to `r = 0`).
pub const AXIS_TOL_MM: f64 = 1e-9;

/// A clamped, non-rational B-spline curve in the `(r, z)` half-plane.
///
/// `knots` are the distinct knot values with their `mults` (the first and last have
/// multiplicity `degree + 1`), as in STEP's `B_SPLINE_CURVE_WITH_KNOTS` (ISO 10303-42).
#[derive(Clone, Debug, PartialEq)]
pub struct BSpline2 {
    /// Polynomial degree (1 or 3 here).
    pub degree: usize,
    /// Distinct knots, strictly increasing.
    pub knots: Vec<f64>,
    /// Multiplicity of each knot.
    pub mults: Vec<usize>,
    /// Control points `(r, z)`, mm: `Σ mults − degree − 1` of them.
    pub poles: Vec<Point2>,
}

/// Gauss–Legendre nodes and weights on `[−1, 1]`, 5 points (exact for degree 9).
const GL5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

impl BSpline2 {
    /// The straight segment from `a` to `b` (degree 1, parameter = arc length).
    pub fn line(a: Point2, b: Point2) -> Self {
        let len = (b - a).norm();
        Self {
            degree: 1,
            knots: vec![0.0, if len > 0.0 { len } else { 1.0 }],
            mults: vec![2, 2],
            poles: vec![a, b],
        }
    }

    /// The exact cubic B-spline of a parametric cubic spline (module documentation), with the
    /// spline's knots. The first and last control points are the spline's end points, bit for
    /// bit.
    ///
    /// # Errors
    /// A message when the pieces do not join (a jump of more than [`JUNCTION_TOL_MM`]).
    pub fn from_cubic_spline(s: &CubicSpline2) -> Result<Self, String> {
        let (t, cx, cy) = spline_coefficients(s)?;
        let n = t.len() - 1;
        let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        // Continuity at interior knots decides the multiplicities.
        let mut mults = vec![4];
        for i in 1..n {
            let mut m = 1;
            for c in [&cx, &cy] {
                let (l, r) = (&c[i - 1], &c[i]);
                let u = h[i - 1];
                let v0 = l[0] + u * (l[1] + u * (l[2] + u * l[3]));
                let v1 = l[1] + u * (2.0 * l[2] + 3.0 * u * l[3]);
                let v2 = 2.0 * l[2] + 6.0 * u * l[3];
                let scale1 = v1.abs().max(r[1].abs()).max(1.0);
                let scale2 = v2.abs().max((2.0 * r[2]).abs()).max(1.0);
                if (v0 - r[0]).abs() > JUNCTION_TOL_MM {
                    return Err(format!(
                        "spline pieces {} and {i} do not join ({:.3e} mm apart)",
                        i - 1,
                        (v0 - r[0]).abs()
                    ));
                }
                if (v1 - r[1]).abs() > 1e-9 * scale1 {
                    m = m.max(3);
                } else if (v2 - 2.0 * r[2]).abs() > 1e-7 * scale2 {
                    m = m.max(2);
                }
            }
            mults.push(m);
        }
        mults.push(4);
        // Full knot vector τ and, per entry, the spline segment whose span starts there.
        let mut tau = Vec::new();
        for (i, &m) in mults.iter().enumerate() {
            tau.extend(std::iter::repeat_n(t[i], m));
        }
        let npoles = tau.len() - 4;
        let seg_at = |l: usize| -> Option<usize> {
            if l + 1 < tau.len() && tau[l] < tau[l + 1] {
                t.partition_point(|&x| x < tau[l]).min(n - 1).into()
            } else {
                None
            }
        };
        let blossom = |c: &[f64; 4], u: [f64; 3]| {
            c[0] + c[1] * (u[0] + u[1] + u[2]) / 3.0
                + c[2] * (u[0] * u[1] + u[0] * u[2] + u[1] * u[2]) / 3.0
                + c[3] * u[0] * u[1] * u[2]
        };
        let mut poles = Vec::with_capacity(npoles);
        for j in 0..npoles {
            let k = (j..=j + 3)
                .find_map(seg_at)
                .ok_or_else(|| format!("no knot span for control point {j}"))?;
            let u = [tau[j + 1] - t[k], tau[j + 2] - t[k], tau[j + 3] - t[k]];
            poles.push(Point2::new(blossom(&cx[k], u), blossom(&cy[k], u)));
        }
        let pts = s.points();
        poles[0] = pts[0];
        poles[npoles - 1] = pts[pts.len() - 1];
        let mut knots = t;
        knots.dedup();
        Ok(Self {
            degree: 3,
            knots,
            mults,
            poles,
        })
    }

    /// The full (expanded) knot vector.
    pub fn knot_vector(&self) -> Vec<f64> {
        self.knots
            .iter()
            .zip(&self.mults)
            .flat_map(|(&k, &m)| std::iter::repeat_n(k, m))
            .collect()
    }

    /// First control point (the start).
    pub fn start(&self) -> Point2 {
        self.poles[0]
    }

    /// Last control point (the end).
    pub fn end(&self) -> Point2 {
        self.poles[self.poles.len() - 1]
    }

    /// The same curve walked backwards (parameter `t ↦ t₀ + tₙ − t`).
    pub fn reversed(&self) -> Self {
        let (a, b) = (self.knots[0], self.knots[self.knots.len() - 1]);
        Self {
            degree: self.degree,
            knots: self.knots.iter().rev().map(|&k| a + b - k).collect(),
            mults: self.mults.iter().rev().copied().collect(),
            poles: self.poles.iter().rev().copied().collect(),
        }
    }

    /// Point at `t` (clamped to the knot range), de Boor's algorithm (Piegl & Tiller A3.1).
    pub fn eval(&self, t: f64) -> Point2 {
        let p = self.degree;
        let u = self.knot_vector();
        let t = t.clamp(u[0], u[u.len() - 1]);
        // Span index k with u[k] <= t < u[k+1] (the last non-empty span at the end).
        let mut k = u.partition_point(|&x| x <= t).saturating_sub(1);
        k = k.clamp(p, self.poles.len() - 1);
        let mut d: Vec<Point2> = (0..=p).map(|j| self.poles[j + k - p]).collect();
        for r in 1..=p {
            for j in (r..=p).rev() {
                let i = j + k - p;
                let den = u[i + p + 1 - r] - u[i];
                let a = if den > 0.0 { (t - u[i]) / den } else { 0.0 };
                d[j] = Point2::from(d[j - 1].coords * (1.0 - a) + d[j].coords * a);
            }
        }
        d[p]
    }

    /// The derivative curve (degree − 1; Piegl & Tiller Eq. 3.4).
    fn derivative(&self) -> BSpline2 {
        let p = self.degree;
        let u = self.knot_vector();
        let poles = (0..self.poles.len() - 1)
            .map(|i| {
                let den = u[i + p + 1] - u[i + 1];
                Point2::from((self.poles[i + 1] - self.poles[i]) * (p as f64 / den))
            })
            .collect();
        let mut mults = self.mults.clone();
        let last = mults.len() - 1;
        mults[0] -= 1;
        mults[last] -= 1;
        BSpline2 {
            degree: p - 1,
            knots: self.knots.clone(),
            mults,
            poles,
        }
    }

    /// `∫ r² dz` along the curve, exact (5-point Gauss–Legendre per knot span; the integrand
    /// has degree `3p − 1 ≤ 9`).
    pub fn r2_dz(&self) -> f64 {
        if self.degree == 0 {
            return 0.0;
        }
        let d = self.derivative();
        self.knots
            .windows(2)
            .map(|w| {
                let (c, h) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
                GL5.iter()
                    .map(|&(x, wt)| {
                        let t = c + h * x;
                        let p = self.eval(t);
                        let dz = d.eval(t).y;
                        wt * p.x * p.x * dz
                    })
                    .sum::<f64>()
                    * h
            })
            .sum()
    }

    /// Points at `per_span + 1` parameters per knot span (both ends included once).
    pub fn sample(&self, per_span: usize) -> Vec<Point2> {
        let m = per_span.max(1);
        let mut out = vec![self.start()];
        for w in self.knots.windows(2) {
            for k in 1..=m {
                out.push(self.eval(w[0] + (w[1] - w[0]) * k as f64 / m as f64));
            }
        }
        let n = out.len();
        out[n - 1] = self.end();
        out
    }
}

type Coefs = Vec<[f64; 4]>;

/// Knots and per-segment coefficients of a spline, read from its documented serialized form
/// (`{"knots", "coef_x", "coef_y", "end"}`, see [`CubicSpline2`]): the type has no public
/// accessor for its coefficients.
fn spline_coefficients(s: &CubicSpline2) -> Result<(Vec<f64>, Coefs, Coefs), String> {
    let v = serde_json::to_value(s).map_err(|e| e.to_string())?;
    let get = |k: &str| v.get(k).cloned().ok_or(format!("spline has no {k}"));
    let knots: Vec<f64> = serde_json::from_value(get("knots")?).map_err(|e| e.to_string())?;
    let cx: Coefs = serde_json::from_value(get("coef_x")?).map_err(|e| e.to_string())?;
    let cy: Coefs = serde_json::from_value(get("coef_y")?).map_err(|e| e.to_string())?;
    if knots.len() < 2 || cx.len() != knots.len() - 1 || cy.len() != cx.len() {
        return Err("spline knots and coefficients disagree".into());
    }
    Ok((knots, cx, cy))
}

/// One curve of a tissue's profile.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileEdge {
    /// The curve, oriented so that the tissue is on its left.
    pub curve: BSpline2,
    /// Index of the model chain it comes from.
    pub chain: usize,
    /// Piece index within the chain (polyline chains have one piece per segment).
    pub piece: usize,
    /// Whether it lies on the axis (`r = 0`): it bounds the profile but revolves to nothing.
    pub on_axis: bool,
    /// What is on the other side; [`Side::Axis`] for axis edges.
    pub other: Side,
}

/// A tissue's closed profile: its curves counter-clockwise in `(r, z)`.
#[derive(Clone, Debug, PartialEq)]
pub struct TissueProfile {
    /// Tissue name.
    pub name: TissueName,
    /// The curves, in order; each ends where the next starts (bit for bit).
    pub edges: Vec<ProfileEdge>,
}

impl TissueProfile {
    /// Volume of the solid of revolution, mm³, exact for the curves: `π ∮ r² dz` (Green's
    /// theorem on Pappus' `2π ∬ r dA`).
    pub fn volume_mm3(&self) -> f64 {
        std::f64::consts::PI * self.edges.iter().map(|e| e.curve.r2_dz()).sum::<f64>()
    }
}

/// The curves of one chain, in the chain's own direction.
///
/// # Errors
/// A `spline` chain without its spline, a polyline with fewer than 2 feature points, or
/// spline pieces that do not join.
pub fn chain_curves(chain: &Chain) -> Result<Vec<BSpline2>, CadError> {
    let what = || format!("chain {} ({}/{})", chain.id, chain.left, chain.right);
    let mut curves = match chain.kind {
        ChainKind::Spline => {
            let s = chain
                .spline
                .as_ref()
                .ok_or_else(|| CadError::model(what(), "kind spline but no spline"))?;
            vec![BSpline2::from_cubic_spline(s).map_err(|m| CadError::model(what(), m))?]
        }
        ChainKind::Axis | ChainKind::Polyline => {
            let pts = if chain.features.len() >= 2 {
                &chain.features
            } else {
                &chain.samples
            };
            if pts.len() < 2 {
                return Err(CadError::model(what(), "fewer than 2 points"));
            }
            let mut v = Vec::new();
            for w in pts.windows(2) {
                if (w[1] - w[0]).norm() > 0.0 {
                    v.push(BSpline2::line(w[0], w[1]));
                }
            }
            if v.is_empty() {
                return Err(CadError::model(what(), "all points coincide"));
            }
            v
        }
    };
    for c in &mut curves {
        if !c.poles.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
            return Err(CadError::model(what(), "non-finite control point"));
        }
        for p in &mut c.poles {
            if p.x.abs() <= AXIS_TOL_MM {
                p.x = 0.0;
            }
        }
    }
    Ok(curves)
}

fn other_side(chain: &Chain, tissue: &str) -> Side {
    if chain.kind == ChainKind::Axis {
        Side::Axis
    } else if chain.left == tissue {
        chain.right.clone()
    } else {
        chain.left.clone()
    }
}

/// The profile of one tissue.
///
/// # Errors
/// A chain index out of range, a chain that cannot be converted ([`chain_curves`]), curves
/// that do not join within [`JUNCTION_TOL_MM`], a profile that is not closed, or a curve that
/// leaves the half-plane `r ≥ 0`.
pub fn tissue_profile(model: &Model, tissue: &Tissue) -> Result<TissueProfile, CadError> {
    let name = &tissue.name;
    if tissue.chains.is_empty() {
        return Err(CadError::model(format!("tissue {name}"), "no chains"));
    }
    let mut edges: Vec<ProfileEdge> = Vec::new();
    for cr in &tissue.chains {
        let chain = model.chains.get(cr.chain).ok_or_else(|| {
            CadError::model(
                format!("tissue {name}"),
                format!(
                    "chain {} does not exist ({} chains)",
                    cr.chain,
                    model.chains.len()
                ),
            )
        })?;
        let mut curves = chain_curves(chain)?;
        if cr.reversed {
            curves.reverse();
            for c in &mut curves {
                *c = c.reversed();
            }
        }
        let on_axis = chain.kind == ChainKind::Axis
            || curves.iter().all(|c| c.poles.iter().all(|p| p.x == 0.0));
        let n = curves.len();
        for (k, curve) in curves.into_iter().enumerate() {
            let piece = if cr.reversed { n - 1 - k } else { k };
            edges.push(ProfileEdge {
                curve,
                chain: cr.chain,
                piece,
                on_axis,
                other: other_side(chain, name),
            });
        }
    }
    // Junctions: each curve must start where the previous one ends; snap to the previous end.
    let m = edges.len();
    for i in 0..m {
        let prev_end = edges[(i + m - 1) % m].curve.end();
        let start = edges[i].curve.start();
        let gap = (start - prev_end).norm();
        if !(gap <= JUNCTION_TOL_MM) {
            return Err(CadError::model(
                format!("tissue {name}"),
                format!(
                    "region is open: chain {} starts {gap:.3e} mm from where chain {} ends (at r = {:.4}, z = {:.4})",
                    edges[i].chain,
                    edges[(i + m - 1) % m].chain,
                    prev_end.x,
                    prev_end.y
                ),
            ));
        }
        edges[i].curve.poles[0] = prev_end;
    }
    for e in &edges {
        if e.on_axis {
            continue;
        }
        if let Some(p) = e.curve.sample(8).iter().find(|p| !(p.x >= -AXIS_TOL_MM)) {
            return Err(CadError::model(
                format!("tissue {name}"),
                format!(
                    "chain {} leaves the half-plane r >= 0 (r = {:.3e} at z = {:.4})",
                    e.chain, p.x, p.y
                ),
            ));
        }
    }
    let prof = TissueProfile {
        name: name.clone(),
        edges,
    };
    if !(prof.volume_mm3() > 0.0) {
        return Err(CadError::model(
            format!("tissue {name}"),
            "profile is not counter-clockwise (non-positive volume)",
        ));
    }
    Ok(prof)
}

/// The profiles of every tissue of the model, in the model's order.
///
/// # Errors
/// No tissues, or as [`tissue_profile`].
pub fn tissue_profiles(model: &Model) -> Result<Vec<TissueProfile>, CadError> {
    if model.tissues.is_empty() {
        return Err(CadError::model("model", "no tissues"));
    }
    model
        .tissues
        .iter()
        .map(|t| tissue_profile(model, t))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use eyeforge_core::Vector2;
    use eyeforge_geometry::EndCondition;
    use eyeforge_model::{schematic, SchematicEye};

    #[test]
    fn bspline_reproduces_the_cubic_spline() {
        let pts: Vec<Point2> = (0..12)
            .map(|k| {
                let a = std::f64::consts::PI * k as f64 / 11.0;
                Point2::new(
                    if k == 0 || k == 11 {
                        0.0
                    } else {
                        5.0 * a.sin() + 0.3 * (3.0 * a).sin()
                    },
                    -5.0 * a.cos() + 0.1 * k as f64,
                )
            })
            .collect();
        let s = CubicSpline2::interpolate(
            &pts,
            EndCondition::unit_tangent(Vector2::new(1.0, 0.0)),
            EndCondition::unit_tangent(Vector2::new(-1.0, 0.0)),
        )
        .unwrap();
        let b = BSpline2::from_cubic_spline(&s).unwrap();
        assert_eq!(b.degree, 3);
        assert_eq!(b.knots, s.knots());
        assert!(b.mults[1..b.mults.len() - 1].iter().all(|&m| m == 1));
        assert_eq!(b.poles.len(), pts.len() + 2);
        assert_eq!(b.start(), pts[0]);
        assert_eq!(b.end(), pts[11]);
        let (t0, t1) = s.t_range();
        for k in 0..=1000 {
            let t = t0 + (t1 - t0) * k as f64 / 1000.0;
            assert!((b.eval(t) - s.eval(t)).norm() < 1e-12, "t = {t}");
        }
        let r = b.reversed();
        for k in 0..=100 {
            let t = t0 + (t1 - t0) * k as f64 / 100.0;
            assert!((r.eval(t0 + t1 - t) - b.eval(t)).norm() < 1e-12);
        }
    }

    #[test]
    fn exact_volume_of_a_cylinder_and_a_sphere() {
        // Cylinder r = 2, z in [0, 3] as lines: π r² h.
        let (a, b, c, d) = (
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 3.0),
            Point2::new(0.0, 3.0),
        );
        let edge = |curve| ProfileEdge {
            curve,
            chain: 0,
            piece: 0,
            on_axis: false,
            other: Side::Outside,
        };
        let cyl = TissueProfile {
            name: "c".into(),
            edges: vec![
                edge(BSpline2::line(a, b)),
                edge(BSpline2::line(b, c)),
                edge(BSpline2::line(c, d)),
                edge(BSpline2::line(d, a)),
            ],
        };
        assert_relative_eq!(
            cyl.volume_mm3(),
            std::f64::consts::PI * 12.0,
            max_relative = 1e-14
        );
        // Sphere of radius 3 from a clamped spline half circle: 4/3 π r³ within 1e-5.
        let pts: Vec<Point2> = (0..=24)
            .map(|k| {
                let phi = std::f64::consts::PI * k as f64 / 24.0;
                let r = if k == 0 || k == 24 {
                    0.0
                } else {
                    3.0 * phi.sin()
                };
                Point2::new(r, -3.0 * phi.cos())
            })
            .collect();
        let s = CubicSpline2::interpolate(
            &pts,
            EndCondition::unit_tangent(Vector2::new(1.0, 0.0)),
            EndCondition::unit_tangent(Vector2::new(-1.0, 0.0)),
        )
        .unwrap();
        let sph = TissueProfile {
            name: "s".into(),
            edges: vec![
                edge(BSpline2::from_cubic_spline(&s).unwrap()),
                edge(BSpline2::line(pts[24], pts[0])),
            ],
        };
        assert_relative_eq!(
            sph.volume_mm3(),
            4.0 / 3.0 * std::f64::consts::PI * 27.0,
            max_relative = 1e-5
        );
    }

    #[test]
    fn navarro_profiles_close_and_match_pappus() {
        let m = schematic(SchematicEye::Navarro, None).unwrap();
        let profs = tissue_profiles(&m).unwrap();
        assert_eq!(profs.len(), m.tissues.len());
        for (p, t) in profs.iter().zip(&m.tissues) {
            let v = p.volume_mm3();
            let rel = (v - t.volume_mm3).abs() / t.volume_mm3;
            assert!(
                rel < 1e-3,
                "{}: {v} vs {} ({rel:.2e})",
                t.name,
                t.volume_mm3
            );
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
        /// Any interpolating spline (random points, natural or clamped ends) is reproduced by
        /// its B-spline to 1e-9 of its size, forwards and reversed.
        #[test]
        fn bspline_equals_spline_for_random_points(
            raw in proptest::collection::vec((-10.0f64..10.0, -10.0f64..10.0), 2..30),
            clamped in proptest::bool::ANY,
        ) {
            let pts: Vec<Point2> = raw.iter().map(|&(x, y)| Point2::new(x, y)).collect();
            let end = if clamped {
                EndCondition::unit_tangent(Vector2::new(1.0, 0.5))
            } else {
                EndCondition::Natural
            };
            let Ok(s) = CubicSpline2::interpolate(&pts, end, end) else { return Ok(()) };
            let b = BSpline2::from_cubic_spline(&s).unwrap();
            let (t0, t1) = s.t_range();
            let scale = pts.iter().map(|p| p.coords.norm()).fold(1.0, f64::max);
            let rev = b.reversed();
            for k in 0..=200 {
                let t = t0 + (t1 - t0) * k as f64 / 200.0;
                let want = s.eval(t);
                proptest::prop_assert!((b.eval(t) - want).norm() <= 1e-9 * scale * (1.0 + (t1 - t0)));
                proptest::prop_assert!((rev.eval(t0 + t1 - t) - want).norm() <= 1e-9 * scale * (1.0 + (t1 - t0)));
            }
        }
    }

    #[test]
    fn broken_models_are_refused() {
        let mut m = schematic(SchematicEye::Navarro, None).unwrap();
        m.tissues[0].chains[1].chain = 999;
        let e = tissue_profiles(&m).unwrap_err().to_string();
        assert!(e.contains("chain 999 does not exist"), "{e}");
        let mut m = schematic(SchematicEye::Navarro, None).unwrap();
        m.tissues[0].chains.remove(2);
        let e = tissue_profiles(&m).unwrap_err().to_string();
        assert!(e.contains("region is open"), "{e}");
        let mut m = schematic(SchematicEye::Navarro, None).unwrap();
        m.tissues[0].chains.reverse();
        for c in &mut m.tissues[0].chains {
            c.reversed = !c.reversed;
        }
        let e = tissue_profiles(&m).unwrap_err().to_string();
        assert!(e.contains("not counter-clockwise"), "{e}");
    }
}
