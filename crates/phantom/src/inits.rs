//! Suggested initial regions for segmenting each structure with DRLSE.
//!
//! Each init is what a user would draw: a coarse polygon (≤ 100 vertices), not the truth.
//!
//! * `globe_outer` — **grow** from the outer outline moved inward by
//!   [`OUTER_INSET_MM`] (inside the corneoscleral wall, 0.3–0.6 mm thick at the equator) and
//!   simplified: the front only has to cross the outer half of the wall, and the
//!   extraocular tissue, which a shrinking front would wrap, stays outside. (A shrink init
//!   1.25 mm outside the globe was tried first: the fronts stopped on the fat lobules and the
//!   nerve, Hausdorff 20–30 px.)
//! * `globe_inner` — **grow** from the cavity outline moved inward by [`INNER_INSET_MM`]: it
//!   covers lens, iris and the ciliary body (which would otherwise block the front).
//! * `lens` — **grow** from the lens outline eroded radially (from the lens centre) by 15 %
//!   of the lens thickness; cracks stay ≥ 30 % of the thickness inside, i.e. inside the init.
//! * `iris`, `ciliary_body` — **grow** from one band per side: the middle 40 % of the local
//!   thickness (eroded 30 % on each face), shortened at the ends.
//!
//! Chords of a star polygon stay within its vertices' radii (distance is convex along a
//! segment), so using the extreme radius over each vertex's neighbourhood keeps the coarse
//! polygon inside (grow) or outside (shrink) its structure.
//!
//! Channels: `background_distance` (colour distance from the local background) separates
//! every tissue from the light background and the empty cavity, so it is used for the globe
//! surfaces and the lens in both styles. For the iris and ciliary body the neighbour that
//! matters is other tissue: in histology the ciliary body is a darker purple than both the
//! pink iris and the pink sclera, which the red channel `r` shows best (iris ≈ 216, sclera ≈
//! 206, ciliary ≈ 150, pigment ≈ 44); in cryosections both are brown on ivory sclera and
//! `gray` separates the light-brown iris from the dark ciliary body and the white sclera.

use eyeforge_core::Structure;
use serde::{Deserialize, Serialize};

use crate::geom::*;
use crate::params::Style;
use crate::render::Polar;

/// A suggested initial region for segmenting one structure, as a user would draw it: coarse
/// (≤ 40 vertices), not the truth itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StructureInit {
    /// Structure name (as in `Truth::structures`).
    pub name: Structure,
    /// Initial shapes, px (their union is the initial region).
    pub shapes: Vec<InitShape>,
    /// Whether the front starts outside (shrink) or inside (grow) the object.
    pub evolve: Evolve,
    /// Image channel to segment on: `background_distance`, `saturation`, `gray`, `r`, `g`, `b`.
    pub channel: String,
}

/// One initial shape, pixels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitShape {
    /// `[x0, y0, x1, y1]`.
    Rect([f64; 4]),
    /// `[cx, cy, r]`.
    Circle([f64; 3]),
    /// Closed polygon `[[x, y], …]`.
    Polygon(Vec<[f64; 2]>),
}

/// Direction of the balloon force.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Evolve {
    /// Start outside the object and contract onto its edges.
    Shrink,
    /// Start inside the object and expand to its edges.
    Grow,
}

/// Inset of the globe_outer init, mm.
pub const OUTER_INSET_MM: f64 = 0.12;
/// Inset of the globe_inner init, mm.
pub const INNER_INSET_MM: f64 = 0.25;

/// The truth polygons of structure `name` moved inward by `d` px along their vertex normals
/// and simplified (Douglas–Peucker, tolerance 0.3 `d`), as a user would click a polygon just
/// inside an outline (typically 40–70 vertices).
pub(crate) fn inset_px(truth: &crate::Truth, s: Structure, d: f64) -> Vec<Vec<[f64; 2]>> {
    use eyeforge_core::{Point2, Vector2};
    let Some(r) = truth.structures.iter().find(|r| r.name == s.name()) else {
        return Vec::new();
    };
    r.polygons
        .iter()
        .map(|poly| {
            let pts: Vec<Point2> = poly.iter().map(|p| Point2::new(p[0], p[1])).collect();
            let n = pts.len();
            let sign = if eyeforge_core::signed_area(&pts) > 0.0 {
                1.0
            } else {
                -1.0
            };
            let moved: Vec<Point2> = (0..n)
                .map(|i| {
                    let t = pts[(i + 1) % n] - pts[(i + n - 1) % n];
                    let len = t.norm().max(1e-12);
                    // For positive signed area the interior lies left of the travel direction.
                    pts[i] + Vector2::new(-t.y, t.x) * (sign * d / len)
                })
                .collect();
            // Deviation ≤ 0.3 d keeps the polygon at least 0.7 d inside the outline.
            eyeforge_contour::simplify(&moved, (0.3 * d).max(0.5))
                .iter()
                .map(|p| [p.x, p.y])
                .collect()
        })
        .collect()
}

/// Star polygon with `n` vertices around `c`: radius = extreme of `table` within one step,
/// plus `d` (negative erodes).
pub(crate) fn star(c: V2, table: &Polar, n: usize, d: f64, outward: bool) -> Vec<V2> {
    let step = std::f64::consts::TAU / n as f64;
    (0..n)
        .map(|k| {
            let phi = -std::f64::consts::PI + step * k as f64;
            let r = if outward {
                table.max_near(phi, step) + d + 0.02
            } else {
                let m = table.min_near(phi, step);
                (m + d - 0.02).max(0.15 * m)
            };
            c + v2(phi.sin(), phi.cos()) * r
        })
        .collect()
}

/// Channel used for each structure and style (see the module docs).
pub(crate) fn channel(s: Structure, style: Style) -> &'static str {
    match (s, style) {
        (Structure::Iris | Structure::CiliaryBody, Style::Histology) => "r",
        (Structure::Iris | Structure::CiliaryBody, Style::Cryosection) => "gray",
        _ => "background_distance",
    }
}
