//! Solids and surfaces of revolution of profiles in the meridional half-plane.
//!
//! # Conventions
//!
//! Profiles are [`Point2`] values holding `(r, z)` (model frame, mm; `r ≥ 0`). Revolving maps the
//! profile point `(r, z)` at angle `θ` to `(r cos θ, r sin θ, z)`; the model's `z` axis is the
//! symmetry axis. A *region* is a closed polygon (the closing edge from the last vertex to the
//! first is implied), any orientation; it may touch the axis along edges (consecutive vertices
//! with `r == 0`) or not at all (a ring-shaped tissue such as the iris or the ciliary body).
//!
//! # Measures (Pappus's centroid theorems)
//!
//! [`pappus_volume`] is `V = 2π A r̄ = 2π ∬ r dA`, evaluated exactly for a polygon by the
//! first-moment shoelace sum `∬ r dA = ⅙ Σ (rᵢ zᵢ₊₁ − rᵢ₊₁ zᵢ)(rᵢ + rᵢ₊₁)`. [`pappus_area`] is
//! `S = 2π ∫ r ds`, exact for a polyline (a sum of frusta, `π (rᵢ + rᵢ₊₁) ℓᵢ`).
//!
//! # Meshes
//!
//! [`revolve_region`] builds a closed, outward-oriented triangle surface. With `N` angular steps,
//! the ring vertex `k` of profile point `(r, z)` is [`ring_vertex`]`(r, z, k, N)`
//! `= (r cos θₖ, r sin θₖ, z)`, `θₖ = 2πk/N`, computed from `(r, z, k, N)` alone, so two tissues
//! revolved with the same `N` produce bit-identical vertices on their shared profile points (merge
//! by profile-vertex identity). A profile point on the axis (`r == 0` exactly) is one pole
//! vertex. Each profile edge off the axis becomes a band of `N` planar trapezoids split into two
//! triangles, or a fan of `N` triangles when one end is a pole; edges along the axis produce
//! nothing. The mesh's enclosed volume is exactly `N sin(2π/N) / (2π)` times the Pappus volume
//! (the polygonal cross-section's area factor).

use eyeforge_core::{signed_area, Point2, Point3};

use crate::mesh::TriMesh;
use crate::GeometryError;

/// Volume of the solid obtained by revolving the closed `(r, z)` polygon `region` (any
/// orientation, `r ≥ 0`) about the `z` axis: Pappus's first centroid theorem `V = 2π A r̄`, exact
/// for the polygon (see the [module documentation](self)).
///
/// Fewer than 3 vertices give 0. The region is not validated: vertices with `r < 0` give a
/// meaningless value (use [`revolve_region`] to validate).
pub fn pappus_volume(region: &[Point2]) -> f64 {
    2.0 * std::f64::consts::PI * first_moment(region).abs()
}

/// `∬ r dA` of a polygon (signed by its orientation in `(r, z)`).
fn first_moment(region: &[Point2]) -> f64 {
    let n = region.len();
    if n < 3 {
        return 0.0;
    }
    let mut acc = 0.0;
    for i in 0..n {
        let (p, q) = (region[i], region[(i + 1) % n]);
        acc += (p.x * q.y - q.x * p.y) * (p.x + q.x);
    }
    acc / 6.0
}

/// Area and centroid `(r̄, z̄)` of a closed `(r, z)` polygon (shoelace formulas), or `None` for a
/// polygon of zero or non-finite area. With [`pappus_volume`], `V = 2π · area · r̄`.
pub fn polygon_area_centroid(region: &[Point2]) -> Option<(f64, Point2)> {
    let n = region.len();
    let a = signed_area(region);
    if !(a != 0.0 && a.is_finite()) {
        return None;
    }
    let (mut cx, mut cy) = (0.0, 0.0);
    for i in 0..n {
        let (p, q) = (region[i], region[(i + 1) % n]);
        let w = p.x * q.y - q.x * p.y;
        cx += (p.x + q.x) * w;
        cy += (p.y + q.y) * w;
    }
    Some((a.abs(), Point2::new(cx / (6.0 * a), cy / (6.0 * a))))
}

/// Area of the surface swept by revolving the open `(r, z)` polyline `curve` about the `z` axis:
/// Pappus's second centroid theorem `S = 2π ∫ r ds`, exact for a polyline (a sum of frusta
/// `π (rᵢ + rᵢ₊₁) ℓᵢ`). For the boundary of a closed region, repeat the first point at the end.
/// Fewer than 2 points give 0.
pub fn pappus_area(curve: &[Point2]) -> f64 {
    curve
        .windows(2)
        .map(|w| std::f64::consts::PI * (w[0].x + w[1].x) * (w[1] - w[0]).norm())
        .sum()
}

/// Angular steps for a surface of revolution so that the arc edge (chord `2 r sin(π/N)`) at
/// `max_radius` is at most `max_edge`: `N = ⌈π / asin(max_edge / (2 max_radius))⌉`, at least 8,
/// at most 65 536. Non-finite or non-positive arguments give 8.
pub fn segments_for(max_edge: f64, max_radius: f64) -> usize {
    const MIN: usize = 8;
    const MAX: usize = 1 << 16;
    if !(max_edge.is_finite() && max_radius.is_finite() && max_edge > 0.0 && max_radius > 0.0) {
        return MIN;
    }
    let ratio = max_edge / (2.0 * max_radius);
    if ratio >= 1.0 {
        return MIN;
    }
    let n = (std::f64::consts::PI / ratio.asin() * (1.0 - 1e-12)).ceil();
    if n.is_finite() {
        (n as usize).clamp(MIN, MAX)
    } else {
        MAX
    }
}

/// `(cos θₖ, sin θₖ)` for `θₖ = 2πk / segments`, exact at multiples of a quarter turn.
fn angle(k: usize, segments: usize) -> (f64, f64) {
    let k = k % segments.max(1);
    if (4 * k).checked_rem(segments) == Some(0) {
        return [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)][4 * k / segments];
    }
    let (s, c) = (std::f64::consts::TAU * k as f64 / segments as f64).sin_cos();
    (c, s)
}

/// The mesh vertex of profile point `(r, z)` at angular step `k` of `segments`:
/// `(r cos θₖ, r sin θₖ, z)`, `θₖ = 2πk / segments` (exact at quarter turns). Deterministic, so
/// every mesh built with the same `segments` agrees bit for bit.
pub fn ring_vertex(r: f64, z: f64, k: usize, segments: usize) -> Point3 {
    let (c, s) = angle(k, segments);
    Point3::new(r * c, r * s, z)
}

/// Which mesh vertices a profile vertex became, from [`revolve_region_with_rings`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProfileRing {
    /// A vertex on the axis: the single pole vertex with this index.
    Pole(u32),
    /// A vertex off the axis: ring vertex `k` is `first + k`, `k < segments`.
    Ring {
        /// Index of ring vertex 0 (at `θ = 0`).
        first: u32,
    },
    /// An axis vertex between two axis neighbours: no surface passes through it.
    Unused,
}

/// Largest coordinate magnitude [`revolve_region`] accepts (1e100), so that volumes (cubes of
/// lengths) stay finite.
pub const MAX_COORDINATE: f64 = 1e100;

/// Largest number of mesh vertices [`revolve_region`] builds (2²⁸).
pub const MAX_REVOLVE_VERTICES: usize = 1 << 28;

/// Revolves the closed `(r, z)` region boundary `region` about the `z` axis into a closed,
/// outward-oriented triangle surface with `segments` angular steps over 360° (see the
/// [module documentation](self) for the vertex rule that makes neighbouring tissues conform).
///
/// Profile vertices with `r == 0` are single pole vertices; edges along the axis generate no
/// triangles; there are no degenerate triangles and no duplicated vertices. Vertices are emitted
/// in profile order (ring vertex `k` of profile vertex `i` follows ring `i`'s vertex 0 by `k`).
///
/// # Errors
/// Fewer than 3 vertices, fewer than 3 segments, a non-finite coordinate, `r < 0`, consecutive
/// duplicate vertices, a self-intersecting boundary, zero area, an axis vertex between two off-axis
/// neighbours ([`GeometryError::PinchedPole`]), a coordinate beyond [`MAX_COORDINATE`]
/// ([`GeometryError::Overflow`]), or more than [`MAX_REVOLVE_VERTICES`] vertices.
pub fn revolve_region(region: &[Point2], segments: usize) -> Result<TriMesh, GeometryError> {
    revolve_region_with_rings(region, segments).map(|(m, _)| m)
}

/// [`revolve_region`], also returning for each profile vertex the mesh vertices it became.
pub fn revolve_region_with_rings(
    region: &[Point2],
    segments: usize,
) -> Result<(TriMesh, Vec<ProfileRing>), GeometryError> {
    let n = region.len();
    validate_region(region)?;
    if segments < 3 {
        return Err(GeometryError::TooFewSegments(segments));
    }
    let on_axis = |i: usize| region[i % n].x == 0.0;
    for i in 0..n {
        if on_axis(i) && !on_axis(i + n - 1) && !on_axis(i + 1) {
            return Err(GeometryError::PinchedPole { index: i });
        }
    }
    // Vertices, in profile order.
    let mut rings = Vec::with_capacity(n);
    let mut count = 0usize;
    for i in 0..n {
        if on_axis(i) {
            if on_axis(i + n - 1) && on_axis(i + 1) {
                rings.push(ProfileRing::Unused);
            } else {
                rings.push(ProfileRing::Pole(count as u32));
                count += 1;
            }
        } else {
            rings.push(ProfileRing::Ring {
                first: count as u32,
            });
            count += segments;
        }
        if count > MAX_REVOLVE_VERTICES {
            return Err(GeometryError::TooManyVertices(count));
        }
    }
    let mut vertices = Vec::with_capacity(count);
    for (i, p) in region.iter().enumerate() {
        match rings[i] {
            ProfileRing::Pole(_) => vertices.push(Point3::new(0.0, 0.0, p.y)),
            ProfileRing::Ring { .. } => {
                vertices.extend((0..segments).map(|k| ring_vertex(p.x, p.y, k, segments)))
            }
            ProfileRing::Unused => {}
        }
    }
    // Triangles: derived for a counter-clockwise (r, z) polygon, flipped otherwise.
    let flip = signed_area(region) < 0.0;
    let mut triangles = Vec::new();
    let mut push = |t: [u32; 3]| triangles.push(if flip { [t[0], t[2], t[1]] } else { t });
    let idx = |ring: ProfileRing, k: usize| match ring {
        ProfileRing::Pole(v) => v,
        ProfileRing::Ring { first } => first + (k % segments) as u32,
        ProfileRing::Unused => unreachable!("unused vertices have no incident surface edges"),
    };
    for i in 0..n {
        let j = (i + 1) % n;
        let (ra, rb) = (rings[i], rings[j]);
        if on_axis(i) && on_axis(j) {
            continue;
        }
        for k in 0..segments {
            let (a0, a1, b0, b1) = (idx(ra, k), idx(ra, k + 1), idx(rb, k), idx(rb, k + 1));
            if !on_axis(j) {
                push([a0, b1, b0]);
            }
            if !on_axis(i) {
                push([a0, a1, b1]);
            }
        }
    }
    Ok((
        TriMesh {
            vertices,
            triangles,
        },
        rings,
    ))
}

/// Validation shared by the revolve functions (see [`revolve_region`]'s errors).
fn validate_region(region: &[Point2]) -> Result<(), GeometryError> {
    let n = region.len();
    if n < 3 {
        return Err(GeometryError::TooFewPoints { needed: 3, got: n });
    }
    for (index, p) in region.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(GeometryError::NonFinitePoint { index });
        }
        if p.x < 0.0 {
            return Err(GeometryError::NegativeRadius { index, r: p.x });
        }
        if p.x.abs().max(p.y.abs()) > MAX_COORDINATE {
            return Err(GeometryError::Overflow);
        }
    }
    for i in 0..n {
        if region[i] == region[(i + 1) % n] {
            return Err(GeometryError::DuplicatePoint {
                index: i,
                next: (i + 1) % n,
            });
        }
    }
    check_simple(region)?;
    let a = signed_area(region);
    if !(a != 0.0 && a.is_finite()) {
        return Err(GeometryError::ZeroArea);
    }
    Ok(())
}

fn orient(a: Point2, b: Point2, c: Point2) -> f64 {
    (b - a).perp(&(c - a))
}

/// Whether `c`, collinear with `a`–`b`, lies within the segment's bounding box.
fn on_segment(a: Point2, b: Point2, c: Point2) -> bool {
    c.x >= a.x.min(b.x) && c.x <= a.x.max(b.x) && c.y >= a.y.min(b.y) && c.y <= a.y.max(b.y)
}

/// Whether closed segments `p1p2` and `p3p4` share a point (orientation tests).
fn segments_intersect(p1: Point2, p2: Point2, p3: Point2, p4: Point2) -> bool {
    let (d1, d2) = (orient(p3, p4, p1), orient(p3, p4, p2));
    let (d3, d4) = (orient(p1, p2, p3), orient(p1, p2, p4));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(p3, p4, p1))
        || (d2 == 0.0 && on_segment(p3, p4, p2))
        || (d3 == 0.0 && on_segment(p1, p2, p3))
        || (d4 == 0.0 && on_segment(p1, p2, p4))
}

/// Rejects boundaries whose edges intersect (other than adjacent edges at their shared vertex).
/// Sweep over edges sorted by their lowest `z`: O(n log n + k) for k overlapping pairs in `z`.
fn check_simple(region: &[Point2]) -> Result<(), GeometryError> {
    let n = region.len();
    let edge = |i: usize| (region[i], region[(i + 1) % n]);
    let mut order: Vec<usize> = (0..n).collect();
    let zmin = |i: usize| edge(i).0.y.min(edge(i).1.y);
    order.sort_by(|&a, &b| zmin(a).total_cmp(&zmin(b)));
    for (pos, &i) in order.iter().enumerate() {
        let (a, b) = edge(i);
        let zmax = a.y.max(b.y);
        let (xlo, xhi) = (a.x.min(b.x), a.x.max(b.x));
        for &j in &order[pos + 1..] {
            if zmin(j) > zmax {
                break;
            }
            let (c, d) = edge(j);
            if c.x.max(d.x) < xlo || c.x.min(d.x) > xhi {
                continue;
            }
            let (first, second) = (i.min(j), i.max(j));
            let adjacent = second == first + 1 || (first == 0 && second == n - 1);
            let hit = if adjacent {
                // Shared vertex is fine; a collinear fold-back is not.
                let (s, t) = if second == first + 1 {
                    (first, second)
                } else {
                    (second, first)
                };
                let (p, q) = edge(s);
                let (_, r) = edge(t);
                (orient(p, q, r) == 0.0 && (r - q).dot(&(p - q)) > 0.0)
                    || n == 3 && orient(p, q, r) == 0.0
            } else {
                segments_intersect(a, b, c, d)
            };
            if hit {
                return Err(GeometryError::SelfIntersection { first, second });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::collections::HashSet;
    use std::f64::consts::PI;

    /// Half-disk of radius `r` centred at `(0, zc)`: `m` segments along the semicircle from
    /// `(0, zc − r)` to `(0, zc + r)`, closed along the axis.
    fn half_disk(r: f64, zc: f64, m: usize) -> Vec<Point2> {
        (0..=m)
            .map(|k| {
                let phi = PI * k as f64 / m as f64;
                let x = if k == 0 || k == m { 0.0 } else { r * phi.sin() };
                Point2::new(x, zc - r * phi.cos())
            })
            .collect()
    }

    fn rect(r0: f64, r1: f64, z0: f64, z1: f64) -> Vec<Point2> {
        vec![
            Point2::new(r0, z0),
            Point2::new(r1, z0),
            Point2::new(r1, z1),
            Point2::new(r0, z1),
        ]
    }

    /// Exact revolved volume of a polygon by signed frusta, an independent formula.
    fn frusta_volume(region: &[Point2]) -> f64 {
        let n = region.len();
        (0..n)
            .map(|i| {
                let (p, q) = (region[i], region[(i + 1) % n]);
                PI / 3.0 * (q.y - p.y) * (p.x * p.x + p.x * q.x + q.x * q.x)
            })
            .sum::<f64>()
            .abs()
    }

    #[test]
    fn pappus_half_disk_and_annulus() {
        let r = 12.0;
        let hd = half_disk(r, 3.0, 1999);
        assert_eq!(hd.len(), 2000);
        let v = pappus_volume(&hd);
        assert_relative_eq!(v, frusta_volume(&hd), max_relative = 1e-12);
        assert_relative_eq!(v, 4.0 / 3.0 * PI * r * r * r, max_relative = 1e-5);
        let rev: Vec<Point2> = hd.iter().rev().copied().collect();
        assert_relative_eq!(pappus_volume(&rev), v, max_relative = 1e-14);
        let ring = rect(2.0, 5.0, -1.0, 2.0);
        assert_relative_eq!(
            pappus_volume(&ring),
            PI * (25.0 - 4.0) * 3.0,
            max_relative = 1e-14
        );
        let (a, c) = polygon_area_centroid(&ring).unwrap();
        assert_relative_eq!(
            2.0 * PI * a * c.x,
            pappus_volume(&ring),
            max_relative = 1e-14
        );
        let arc: Vec<Point2> = half_disk(r, 0.0, 4000)[..=4000].to_vec();
        assert_relative_eq!(pappus_area(&arc), 4.0 * PI * r * r, max_relative = 1e-6);
        assert_eq!(pappus_volume(&arc[..2]), 0.0);
    }

    #[test]
    fn segments_for_bounds_the_arc_edge() {
        for (e, r) in [(0.1, 12.0), (0.5, 1.0), (1.0, 100.0)] {
            let n = segments_for(e, r);
            assert!(2.0 * r * (PI / n as f64).sin() <= e * (1.0 + 1e-9));
            assert!(n == 8 || 2.0 * r * (PI / (n - 1) as f64).sin() > e);
        }
        assert_eq!(segments_for(10.0, 1.0), 8);
        assert_eq!(segments_for(f64::NAN, 1.0), 8);
        assert_eq!(segments_for(0.0, 1.0), 8);
    }

    #[test]
    fn revolved_half_disk_is_a_closed_outward_sphere() {
        let r: f64 = 11.85;
        let sphere = 4.0 / 3.0 * PI * r.powi(3);
        let mut last_err = f64::INFINITY;
        for segments in [16, 32, 64, 128] {
            let region = half_disk(r, 0.0, 127);
            let mesh = revolve_region(&region, segments).unwrap();
            let t = mesh.check_closed_manifold().unwrap();
            assert_eq!((t.euler_characteristic, t.components), (2, 1));
            assert_eq!(t.vertices, 126 * segments + 2);
            let v = mesh.volume();
            assert!(v > 0.0);
            let factor = segments as f64 * (2.0 * PI / segments as f64).sin() / (2.0 * PI);
            assert_relative_eq!(v, factor * pappus_volume(&region), max_relative = 1e-10);
            let err = (v - sphere).abs() / sphere;
            assert!(err < last_err);
            last_err = err;
            if segments == 64 {
                assert!(err < 0.005, "{err}");
            }
            let distinct: HashSet<[u64; 3]> = mesh
                .vertices
                .iter()
                .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .collect();
            assert_eq!(distinct.len(), mesh.vertices.len());
            // The poles are exactly on the axis.
            assert!(mesh.vertices.contains(&Point3::new(0.0, 0.0, -r)));
            assert!(mesh.vertices.contains(&Point3::new(0.0, 0.0, r)));
        }
        // Clockwise input gives the same outward volume.
        let cw: Vec<Point2> = half_disk(r, 0.0, 127).into_iter().rev().collect();
        assert!(revolve_region(&cw, 32).unwrap().volume() > 0.0);
    }

    #[test]
    fn rings_cylinders_and_axis_runs() {
        let ring = revolve_region(&rect(2.0, 5.0, 0.0, 3.0), 24).unwrap();
        let t = ring.check_closed_manifold().unwrap();
        assert_eq!((t.euler_characteristic, t.components), (0, 1));
        let factor = 24.0 * (2.0 * PI / 24.0).sin() / (2.0 * PI);
        assert_relative_eq!(
            ring.volume(),
            factor * PI * 21.0 * 3.0,
            max_relative = 1e-12
        );

        let cyl = revolve_region(&rect(0.0, 4.0, 1.0, 3.0), 32).unwrap();
        let t = cyl.check_closed_manifold().unwrap();
        assert_eq!(
            (t.euler_characteristic, t.components, t.vertices),
            (2, 1, 2 + 2 * 32)
        );
        assert_relative_eq!(
            cyl.volume(),
            16.0 * (2.0 * PI / 32.0).sin() * 2.0 * 32.0 / 2.0,
            max_relative = 1e-12
        );

        // An axis vertex between two axis neighbours produces no vertex.
        let run = vec![
            Point2::new(0.0, 0.0),
            Point2::new(2.0, 0.0),
            Point2::new(2.0, 2.0),
            Point2::new(0.0, 2.0),
            Point2::new(0.0, 1.0),
        ];
        let (mesh, rings) = revolve_region_with_rings(&run, 16).unwrap();
        assert_eq!(rings[4], ProfileRing::Unused);
        assert_eq!(
            mesh.check_closed_manifold().unwrap().euler_characteristic,
            2
        );
    }

    #[test]
    fn neighbouring_tissues_share_interface_vertices() {
        let lower = vec![
            Point2::new(0.0, 0.0),
            Point2::new(3.0, 0.0),
            Point2::new(3.0, 1.0),
            Point2::new(1.3, 1.0),
            Point2::new(0.0, 1.0),
        ];
        let upper = vec![
            Point2::new(0.0, 1.0),
            Point2::new(1.3, 1.0),
            Point2::new(3.0, 1.0),
            Point2::new(2.0, 2.5),
            Point2::new(0.0, 2.5),
        ];
        let (ml, rl) = revolve_region_with_rings(&lower, 37).unwrap();
        let (mu, ru) = revolve_region_with_rings(&upper, 37).unwrap();
        for (il, iu) in [(3, 1), (2, 2)] {
            let (ProfileRing::Ring { first: a }, ProfileRing::Ring { first: b }) = (rl[il], ru[iu])
            else {
                panic!()
            };
            for k in 0..37 {
                assert_eq!(ml.vertices[(a + k) as usize], mu.vertices[(b + k) as usize]);
            }
        }
        let (ProfileRing::Pole(a), ProfileRing::Pole(b)) = (rl[4], ru[0]) else {
            panic!()
        };
        assert_eq!(ml.vertices[a as usize], mu.vertices[b as usize]);
    }

    #[test]
    fn invalid_regions_are_errors() {
        let p = Point2::new;
        assert!(matches!(
            revolve_region(&[p(1.0, 0.0), p(2.0, 0.0)], 8),
            Err(GeometryError::TooFewPoints { .. })
        ));
        assert!(matches!(
            revolve_region(&[p(1.0, 0.0), p(-2.0, 0.0), p(1.0, 1.0)], 8),
            Err(GeometryError::NegativeRadius { index: 1, .. })
        ));
        let bowtie = [p(1.0, 0.0), p(2.0, 1.0), p(2.0, 0.0), p(1.0, 1.0)];
        assert!(matches!(
            revolve_region(&bowtie, 8),
            Err(GeometryError::SelfIntersection { .. })
        ));
        let touching = [
            p(1.0, 0.0),
            p(3.0, 0.0),
            p(3.0, 2.0),
            p(2.0, 0.0),
            p(1.0, 2.0),
        ];
        assert!(matches!(
            revolve_region(&touching, 8),
            Err(GeometryError::SelfIntersection { .. })
        ));
        let pinched = [p(0.0, 0.0), p(1.0, 1.0), p(1.0, -1.0)];
        assert_eq!(
            revolve_region(&pinched, 8),
            Err(GeometryError::PinchedPole { index: 0 })
        );
        let dup = [p(1.0, 0.0), p(2.0, 0.0), p(2.0, 0.0), p(1.0, 1.0)];
        assert!(matches!(
            revolve_region(&dup, 8),
            Err(GeometryError::DuplicatePoint { index: 1, .. })
        ));
        let flat = [p(1.0, 0.0), p(2.0, 0.0), p(3.0, 0.0)];
        assert!(revolve_region(&flat, 8).is_err());
        assert_eq!(
            revolve_region(&rect(1.0, 2.0, 0.0, 1.0), 2),
            Err(GeometryError::TooFewSegments(2))
        );
        assert!(revolve_region(&[p(1.0, 0.0), p(f64::NAN, 0.0), p(1.0, 1.0)], 8).is_err());
    }
}
