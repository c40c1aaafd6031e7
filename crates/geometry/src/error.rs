//! The error type of every fallible function of this crate.

/// Why a geometric fit or construction was refused.
///
/// Every fallible function of this crate validates its whole input before building anything,
/// so an `Err` never comes with a half-built value. Messages are one lower-case line that says
/// what to fix; indices refer to the caller's input slice.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// The input has fewer points than the operation needs.
    #[error("need at least {needed} points, got {got}; pass more points")]
    TooFewPoints {
        /// Minimum number of points.
        needed: usize,
        /// Number of points given.
        got: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a NaN or infinite coordinate; remove or repair it")]
    NonFinitePoint {
        /// Index of the offending point.
        index: usize,
    },
    /// The weight slice does not have one weight per point.
    #[error("got {got} weights for {expected} points; pass one weight per point")]
    WeightCount {
        /// Number of points.
        expected: usize,
        /// Number of weights.
        got: usize,
    },
    /// A weight is negative, NaN or infinite.
    #[error("weight {index} is negative or not finite; weights must be finite and >= 0")]
    BadWeight {
        /// Index of the offending weight.
        index: usize,
    },
    /// All weights are zero.
    #[error("total weight is zero; give at least one point a positive weight")]
    ZeroWeight,
    /// All (positively weighted) points coincide, so no direction can be estimated.
    #[error("all weighted points coincide; pass points that spread out in the plane")]
    CoincidentPoints,
    /// The point spread is isotropic (a circle-like set), so the major direction is undefined.
    #[error("point spread is isotropic (eigenvalues {0:.6e} and {1:.6e} are equal); the major axis is undefined")]
    IsotropicSpread(f64, f64),
    /// A direction vector is zero or not finite.
    #[error("direction is zero or not finite; pass a finite non-zero vector")]
    BadDirection,
    /// Two consecutive points are equal (a zero-length segment).
    #[error("points {index} and {next} coincide; remove the duplicate point")]
    DuplicatePoint {
        /// Index of the first of the two equal points.
        index: usize,
        /// Index of the second (the following point, cyclically for closed polygons).
        next: usize,
    },
    /// Spline parameters are not finite and strictly increasing.
    #[error("parameter {index} is not finite or not greater than the previous one; parameters must increase strictly")]
    BadParameter {
        /// Index of the offending parameter.
        index: usize,
    },
    /// A parameter slice has a different length than the point slice.
    #[error("got {got} parameters for {expected} points; pass one parameter per point")]
    ParameterCount {
        /// Number of points.
        expected: usize,
        /// Number of parameters.
        got: usize,
    },
    /// A clamped end tangent is not finite.
    #[error("clamped tangent at the {which} end is not finite; pass a finite vector or use EndCondition::Natural")]
    BadTangent {
        /// `"start"` or `"end"`.
        which: &'static str,
    },
    /// A region vertex lies at r < 0, outside the meridional half-plane.
    #[error("vertex {index} has r = {r} < 0; profile regions must lie in the half-plane r >= 0")]
    NegativeRadius {
        /// Index of the offending vertex.
        index: usize,
        /// Its radius.
        r: f64,
    },
    /// Two edges of a region boundary intersect or overlap.
    #[error("edges {first} and {second} of the region boundary intersect; the boundary must be a simple polygon")]
    SelfIntersection {
        /// Index of the first edge (edge i runs from vertex i to vertex i + 1).
        first: usize,
        /// Index of the second edge.
        second: usize,
    },
    /// The region has zero area.
    #[error("the region has zero area; pass a polygon that encloses some area")]
    ZeroArea,
    /// A vertex touches the axis at a single point, which pinches the revolved surface.
    #[error("vertex {index} touches the axis (r = 0) between two off-axis neighbours, which pinches the surface; move it off the axis or give it an on-axis neighbour")]
    PinchedPole {
        /// Index of the offending vertex.
        index: usize,
    },
    /// Too few angular steps for a surface of revolution.
    #[error("need at least 3 angular segments, got {0}")]
    TooFewSegments(usize),
    /// The mesh is too large for 32-bit vertex indices.
    #[error("the mesh would need {0} vertices, more than 32-bit indices allow; use fewer segments or profile points")]
    TooManyVertices(usize),
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {vertex}, but the mesh has {count} vertices")]
    BadVertexIndex {
        /// Index of the triangle.
        triangle: usize,
        /// The out-of-range vertex index.
        vertex: u32,
        /// Number of vertices.
        count: usize,
    },
    /// A triangle uses the same vertex twice.
    #[error("triangle {0} uses the same vertex twice; remove degenerate triangles")]
    DegenerateTriangle(usize),
    /// An edge is not shared by exactly two triangles with opposite orientations.
    #[error("edge ({a}, {b}) is used {count} time(s) in direction a->b and {reverse} time(s) in direction b->a; each edge needs exactly one of each")]
    NonManifoldEdge {
        /// First vertex of the edge.
        a: u32,
        /// Second vertex of the edge.
        b: u32,
        /// Number of triangles using the directed edge a->b.
        count: usize,
        /// Number of triangles using the directed edge b->a.
        reverse: usize,
    },
    /// The triangles around a vertex do not form a single fan (a pinch point).
    #[error("the triangles around vertex {0} do not form a single closed fan (pinch point)")]
    NonManifoldVertex(u32),
    /// An intermediate value overflowed (coordinates of enormous magnitude).
    #[error("the computation overflowed; rescale the input coordinates")]
    Overflow,
    /// A scale (pixels per millimetre) is not finite and positive.
    #[error("scale {0} px/mm is not finite and positive; measure a reference length first")]
    BadScale(f64),
    /// A vertex is not used by any triangle.
    #[error("vertex {0} is not used by any triangle; remove unused vertices")]
    UnusedVertex(u32),
}
