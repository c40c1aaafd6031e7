//! Suggested initial regions for segmenting each structure with DRLSE.
//!
//! Each init is what a user would draw: a coarse polygon (≤ 40 vertices), not the truth.
//!
//! * `globe_outer` — **shrink** from a star polygon around the globe centre whose radius on
//!   every ray is the largest outer radius within ±1 step plus 1.25 mm: it contains the globe
//!   and cuts through the extraocular tissue, which the front crosses before stopping at the
//!   sclera (behind the pale fascia gap).
//! * `globe_inner` — **grow** from the cavity outline eroded radially by 0.5 mm (smallest
//!   inner radius within ±1 step): it covers lens, iris and most of the ciliary body.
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

use serde::{Deserialize, Serialize};

use crate::geom::*;
use crate::params::Style;
use crate::render::Polar;

/// A suggested initial region for segmenting one structure, as a user would draw it: coarse
/// (≤ 40 vertices), not the truth itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StructureInit {
    /// Structure name (as in `Truth::structures`).
    pub name: String,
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
pub(crate) fn channel(name: &str, style: Style) -> &'static str {
    match (name, style) {
        ("iris" | "ciliary_body", Style::Histology) => "r",
        ("iris" | "ciliary_body", Style::Cryosection) => "gray",
        _ => "background_distance",
    }
}
