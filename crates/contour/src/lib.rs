//! Sub-pixel zero contours of level-set functions by marching squares.
//!
//! # Conventions
//!
//! * Image space is pixels, `x` to the right and `y` down. The sample `φ[(row j, col i)]`
//!   sits at the pixel centre `(x, y) = (i, j)`.
//! * **Inside is `φ < 0`.** Zero and NaN count as outside; infinities are treated as
//!   `±f32::MAX`.
//! * Everything beyond the grid counts as outside, so every contour is closed. A region
//!   touching the border closes **along the pixel edge of the image**, half a pixel beyond the
//!   border samples: on the lines `x = −0.5`, `x = cols − 0.5`, `y = −0.5`, `y = rows − 0.5`.
//!   (Crossings between a border sample and the virtual outside ring are placed at the
//!   midpoint, whatever the value of the border sample; where the boundary meets the image
//!   edge between two border samples it runs from their interpolated crossing straight
//!   (perpendicularly) to the edge line; and it turns around image corners through the corner
//!   point. So an all-inside grid gives the `cols × rows` rectangle, and a half plane
//!   `x < a` gives exactly the rectangle `[−0.5, a] × [−0.5, rows − 0.5]`.)
//! * Crossings between two samples are placed by linear interpolation of `φ` along the
//!   grid edge.
//! * **Saddles** (a cell whose diagonal corners share a class, `+ − / − +`) are resolved by
//!   the cell-centre average of its four samples: if the mean is `< 0` the two inside corners
//!   are joined through the centre, otherwise (mean `≥ 0`) they are separated. A pure
//!   `±1` checkerboard therefore gives one small diamond per inside pixel.
//! * **Winding:** contours are closed polylines (the edge from the last point back to the
//!   first is implied, the first point is not repeated). Outer boundaries have positive
//!   [`signed_area`] — counter-clockwise in the `(x, y)` frame, which because `y` points down
//!   looks *clockwise on screen* — and holes negative area. Walking along any contour, the
//!   inside (`φ < 0`) is on the left in the `(x, y)` frame.
//! * Output order is deterministic: by decreasing `|area|`, ties in scan order of the
//!   contour's first crossing (row-major).

#![deny(missing_docs)]

pub mod edges;
pub mod edit;
pub mod metrics;
mod polyline;

use std::collections::HashMap;

pub use edges::{
    fit_step, refine_to_edges, refine_to_edges_weighted, EdgeLocator, EdgeRefine, EdgeRefineStats,
};
pub use eyeforge_core::{signed_area, Grid2, Point2};
pub use polyline::{resample_closed, simplify, MAX_RESAMPLE_POINTS};

/// A closed polyline of the zero level set.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Contour {
    /// Vertices in image space `(x, y)`; closed, the last point is not a copy of the first.
    pub points: Vec<Point2>,
    /// Whether this is a hole (negative signed area: it bounds an outside region).
    pub hole: bool,
}

impl Contour {
    /// The shoelace signed area: positive for outer boundaries, negative for holes.
    pub fn signed_area(&self) -> f64 {
        signed_area(&self.points)
    }
}

/// A sample value as f64, with ±∞ brought into the finite range; NaN stays NaN.
fn finite(v: f32) -> f64 {
    f64::from(v).clamp(-f64::from(f32::MAX), f64::from(f32::MAX))
}

/// The padded sample grid: the real samples surrounded by one ring of virtual outside samples.
struct Padded<'a> {
    phi: &'a Grid2<f32>,
    /// Padded width, `cols + 2`.
    pw: usize,
    ph: usize,
}

impl Padded<'_> {
    /// The value at padded `(X, Y)`, `None` on the virtual ring.
    fn value(&self, x: usize, y: usize) -> Option<f64> {
        if x == 0 || y == 0 || x + 1 == self.pw || y + 1 == self.ph {
            None
        } else {
            Some(finite(self.phi[(y - 1, x - 1)]))
        }
    }

    fn inside(&self, x: usize, y: usize) -> bool {
        self.value(x, y).is_some_and(|v| v < 0.0)
    }

    /// The crossing point on edge `id` (see [`edge_id`]).
    fn crossing(&self, id: usize) -> Point2 {
        let k = id / 2;
        let (x0, y0) = (k % self.pw, k / self.pw);
        let (x1, y1) = if id & 1 == 0 {
            (x0 + 1, y0)
        } else {
            (x0, y0 + 1)
        };
        let t = match (self.value(x0, y0), self.value(x1, y1)) {
            (Some(a), Some(b)) if !a.is_nan() && !b.is_nan() => (a / (a - b)).clamp(0.0, 1.0),
            _ => 0.5,
        };
        let (px, py) = (x0 as f64 - 1.0, y0 as f64 - 1.0);
        let (qx, qy) = (x1 as f64 - 1.0, y1 as f64 - 1.0);
        Point2::new(px + t * (qx - px), py + t * (qy - py))
    }
}

/// Edge identifiers on the padded grid: the horizontal edge from `(X, Y)` to `(X + 1, Y)` is
/// `2 (Y·pw + X)`, the vertical edge from `(X, Y)` to `(X, Y + 1)` is `2 (Y·pw + X) + 1`.
fn edge_id(pw: usize, x: usize, y: usize, vertical: bool) -> usize {
    2 * (y * pw + x) + usize::from(vertical)
}

/// The extra vertex of a segment in a cell of the virtual ring, if any.
///
/// A corner cell has one real sample; when it is inside, the boundary turns around the
/// image corner. A side cell has two real samples; when exactly one is inside, the boundary
/// leaves the crossing between them perpendicularly to the image edge (the crossing
/// projected onto the edge line) and then runs along the edge.
fn border_via(g: &Padded<'_>, x: usize, y: usize, s: &[bool; 4], e: &[usize; 4]) -> Option<Point2> {
    let (cols, rows) = (g.pw - 2, g.ph - 2);
    let line_x = if x == 0 {
        Some(-0.5)
    } else if x == cols {
        Some(cols as f64 - 0.5)
    } else {
        None
    };
    let line_y = if y == 0 {
        Some(-0.5)
    } else if y == rows {
        Some(rows as f64 - 0.5)
    } else {
        None
    };
    // Corners a b c d = 0 1 2 3; edge k joins corner k to k + 1. The real-real edge of a side
    // cell: left side b–c (edge 1), right side d–a (edge 3), top side c–d (2), bottom a–b (0).
    let side = |k: usize| (s[k] != s[(k + 1) % 4]).then(|| g.crossing(e[k]));
    match (line_x, line_y) {
        (Some(lx), Some(ly)) => Some(Point2::new(lx, ly)),
        (Some(lx), None) => side(if x == 0 { 1 } else { 3 }).map(|p| Point2::new(lx, p.y)),
        (None, Some(ly)) => side(if y == 0 { 2 } else { 0 }).map(|p| Point2::new(p.x, ly)),
        (None, None) => None,
    }
}

/// Marching squares at level 0 of `phi`; see the [crate docs](crate) for every convention.
///
/// Linear interpolation along grid edges, saddles by the cell-centre average, the outside of
/// the grid counts as outside, consecutive duplicate points removed, contours with fewer
/// than 3 distinct points (degenerate, zero area) dropped. Outer boundaries have positive
/// signed area, holes negative (`hole == true`); sorted by decreasing `|area|`.
pub fn zero_contours(phi: &Grid2<f32>) -> Vec<Contour> {
    let (rows, cols) = phi.shape();
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    let g = Padded {
        phi,
        pw: cols + 2,
        ph: rows + 2,
    };
    let pw = g.pw;

    // Oriented segments, from the crossing on a cell's exit edge to the crossing on its entry
    // edge, optionally through the image corner; keyed by the exit edge (every crossing edge is
    // the exit of exactly one of its two cells and the entry of the other).
    let mut next: HashMap<usize, (usize, Option<Point2>)> = HashMap::new();
    let mut starts: Vec<usize> = Vec::new();
    // Signs of the real rows above and below the current cell row, for a quick skip of the
    // cells (nearly all of them) whose four corners agree.
    let signs = |r: usize| -> Vec<bool> { phi.row(r).iter().map(|&v| v < 0.0).collect() };
    let mut below = signs(0);
    let mut above: Vec<bool> = Vec::new();
    for y in 0..rows + 1 {
        if y > 0 {
            above = std::mem::take(&mut below);
            if y < rows {
                below = signs(y);
            }
        }
        let (top, bot) = (
            (y > 0).then_some(above.as_slice()),
            (y < rows).then_some(below.as_slice()),
        );
        // A run of SKIP interior cells whose corners all agree is skipped at once.
        const SKIP: usize = 32;
        let uniform = |a: usize, b: usize| -> bool {
            // Real columns a..b of the two rows all have one sign (a missing row is outside).
            let v = top.is_some_and(|r| r[a]);
            let one = |row: Option<&[bool]>| match row {
                Some(r) => r[a..b].iter().all(|&u| u == v),
                None => !v,
            };
            one(top) && one(bot)
        };
        let mut x = 0;
        while x < cols + 1 {
            if x >= 1 && x + SKIP <= cols && uniform(x - 1, x + SKIP) {
                x += SKIP;
                continue;
            }
            let cell = x;
            x += 1;
            let x = cell;
            // Padded corner (X, Y) is real sample (Y − 1, X − 1); the ring is outside.
            let at = |row: Option<&[bool]>, px: usize| {
                px >= 1 && px <= cols && row.is_some_and(|r| r[px - 1])
            };
            let quick = [at(top, x), at(top, x + 1), at(bot, x + 1), at(bot, x)];
            if quick.iter().all(|&v| v == quick[0]) {
                continue;
            }
            // Corners counter-clockwise in (x, y): a (x, y), b (x+1, y), c (x+1, y+1), d (x, y+1).
            let s = [
                g.inside(x, y),
                g.inside(x + 1, y),
                g.inside(x + 1, y + 1),
                g.inside(x, y + 1),
            ];
            if s.iter().all(|&v| v == s[0]) {
                continue;
            }
            // Edge k joins corner k to corner k+1.
            let e = [
                edge_id(pw, x, y, false),
                edge_id(pw, x + 1, y, true),
                edge_id(pw, x, y + 1, false),
                edge_id(pw, x, y, true),
            ];
            let saddle = s[0] == s[2] && s[1] == s[3];
            // Saddles occur only in interior cells, where all four values exist.
            let joined = saddle && {
                let sum: f64 = [(x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1)]
                    .iter()
                    .map(|&(i, j)| g.value(i, j).unwrap_or(f64::NAN))
                    .sum();
                sum / 4.0 < 0.0
            };
            let via = border_via(&g, x, y, &s, &e);
            for k in 0..4 {
                let exit = s[k] && !s[(k + 1) % 4];
                if !exit {
                    continue;
                }
                let partner = if !saddle {
                    // The only entry edge.
                    (0..4).find(|&j| !s[j] && s[(j + 1) % 4]).unwrap_or(k)
                } else if joined {
                    // The entry of the next inside run, across the centre.
                    (k + 1) % 4
                } else {
                    // The entry of this inside run.
                    (k + 3) % 4
                };
                next.insert(e[k], (e[partner], via));
                starts.push(e[k]);
            }
        }
    }

    let mut out = Vec::new();
    for start in starts {
        let mut points: Vec<Point2> = Vec::new();
        let mut push = |p: Point2| {
            if points.last() != Some(&p) {
                points.push(p);
            }
        };
        let mut cur = start;
        // Ends back at `start`; a missing link cannot happen for a consistent case table,
        // and would only end the polyline early.
        while let Some((to, via)) = next.remove(&cur) {
            push(g.crossing(cur));
            if let Some(v) = via {
                push(v);
            }
            cur = to;
        }
        while points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
        if points.len() >= 3 {
            let hole = signed_area(&points) < 0.0;
            out.push(Contour { points, hole });
        }
    }
    let mut keyed: Vec<(f64, Contour)> = out
        .into_iter()
        .map(|c| (c.signed_area().abs(), c))
        .collect();
    keyed.sort_by(|a, b| b.0.total_cmp(&a.0));
    keyed.into_iter().map(|(_, c)| c).collect()
}

/// Sum of the contours' signed areas: the area of the inside region (outer boundaries add,
/// holes subtract), in square pixels.
pub fn enclosed_area(contours: &[Contour]) -> f64 {
    contours.iter().map(Contour::signed_area).sum()
}

/// Pixels whose centres are inside the contours (even-odd rule, so holes are outside), on a
/// `rows × cols` grid; by [`eyeforge_core::raster::fill_polygons`].
pub fn inside_mask(rows: usize, cols: usize, contours: &[Contour]) -> Grid2<bool> {
    let polys: Vec<Vec<Point2>> = contours.iter().map(|c| c.points.clone()).collect();
    eyeforge_core::raster::fill_polygons(rows, cols, &polys)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: usize, cols: usize, v: &[f32]) -> Grid2<f32> {
        Grid2::from_vec(rows, cols, v.to_vec()).unwrap()
    }

    #[test]
    fn single_inside_pixel_is_a_diamond() {
        let phi = grid(3, 3, &[1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0]);
        let cs = zero_contours(&phi);
        assert_eq!(cs.len(), 1);
        let c = &cs[0];
        assert!(!c.hole);
        assert_eq!(c.points.len(), 4);
        assert!((c.signed_area() - 0.5).abs() < 1e-12, "{}", c.signed_area());
        for p in &c.points {
            assert!(
                ((p.x - 1.0).abs() + (p.y - 1.0).abs() - 0.5).abs() < 1e-12,
                "{p:?}"
            );
        }
    }

    #[test]
    fn empty_and_all_outside() {
        assert!(zero_contours(&Grid2::new(0, 5, -1.0)).is_empty());
        assert!(zero_contours(&Grid2::new(4, 5, 1.0)).is_empty());
        assert!(
            zero_contours(&Grid2::new(4, 5, 0.0)).is_empty(),
            "zero is outside"
        );
        assert!(
            zero_contours(&Grid2::new(4, 5, f32::NAN)).is_empty(),
            "nan is outside"
        );
    }

    #[test]
    fn all_inside_closes_on_the_image_edge() {
        let cs = zero_contours(&Grid2::new(4, 5, -1.0));
        assert_eq!(cs.len(), 1);
        assert!((enclosed_area(&cs) - 20.0).abs() < 1e-12);
        for p in &cs[0].points {
            let on_edge = p.x == -0.5 || p.x == 4.5 || p.y == -0.5 || p.y == 3.5;
            assert!(on_edge, "{p:?}");
        }
    }

    #[test]
    fn one_by_one_grid() {
        let cs = zero_contours(&Grid2::new(1, 1, -3.0));
        assert_eq!(cs.len(), 1);
        assert!(
            (enclosed_area(&cs) - 1.0).abs() < 1e-12,
            "{}",
            enclosed_area(&cs)
        );
    }
}

/// The examples of the crate's README.md, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
