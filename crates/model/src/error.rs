//! The error type of [`build`](crate::build), [`schematic`](crate::schematic) and the spec checks.

use eyeforge_core::Point2;
use eyeforge_geometry::GeometryError;

/// Why a model could not be built. Every variant names the structure, tissue or spec field
/// at fault and says what to fix; no partial model is ever returned with an error.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A structure the model needs is not in the contours.
    #[error("structure `{name}` is missing from the contours; {hint}")]
    MissingStructure {
        /// Structure name (`globe_outer`, …).
        name: String,
        /// What to do about it.
        hint: String,
    },
    /// A structure is present but has no usable contour (fewer than 3 points).
    #[error("structure `{name}` has no contour with at least 3 points (it failed to segment); segment it again, or remove it from the spec")]
    EmptyStructure {
        /// Structure name.
        name: String,
    },
    /// Too few points for the PCA axis (Dai et al. 2010, Eq. 10).
    #[error("the symmetry axis needs at least {needed} contour points over the structures [{structures}], got {got}; segment more of the slice or give [axis] points")]
    TooFewPoints {
        /// The structures used for the axis.
        structures: String,
        /// Minimum number of points.
        needed: usize,
        /// Number of points found.
        got: usize,
    },
    /// A contour point is NaN or infinite.
    #[error("structure `{name}`, contour {contour}, point {index} is NaN or infinite; repair the contour")]
    NonFinite {
        /// Structure name.
        name: String,
        /// Index of the contour (polygon) within the structure.
        contour: usize,
        /// Index of the point.
        index: usize,
    },
    /// A name in the spec or in features.json is not a known structure or tissue.
    #[error("{context} names unknown {what} `{name}`; known: {known}")]
    UnknownName {
        /// Where the name was found (`features.json`, `[axis] structures`, `[tissue]`).
        context: String,
        /// `structure` or `tissue`.
        what: String,
        /// The unknown name.
        name: String,
        /// The names that are accepted.
        known: String,
    },
    /// A spec value is out of range or inconsistent with another.
    #[error("spec `{field}`: {message}")]
    BadSpec {
        /// The field (`[scale] circumference_mm`, …).
        field: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A contour or half profile of a structure is unusable (self-intersecting, does not reach
    /// the axis, …).
    #[error("structure `{name}`: {message}")]
    BadProfile {
        /// Structure name.
        name: String,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// The structures cannot form an eye (lens outside the globe, no cavity, …).
    #[error("impossible configuration: {0}")]
    Impossible(String),
    /// The tissue regions could not be assembled into simple polygons.
    #[error("tissue `{tissue}` could not be assembled: {message}{}", place(.at, .at_px))]
    Assembly {
        /// Tissue name.
        tissue: String,
        /// What went wrong and what to fix.
        message: String,
        /// Where, `(r, z)` mm in the model's half-plane, when one place is to blame.
        at: Option<Point2>,
        /// The same place in the image, pixels: on each side of the axis.
        at_px: Vec<Point2>,
    },
    /// A geometric primitive refused its input.
    #[error("{context}: {source}")]
    Geometry {
        /// What was being computed.
        context: String,
        /// The primitive's error.
        #[source]
        source: GeometryError,
    },
    /// An unknown schematic-eye name.
    #[error("unknown schematic eye `{0}`; use one of gullstrand, navarro, liou-brennan, atchison, arizona")]
    UnknownSchematic(String),
    /// The model's anatomy is impossible for any eye (a lens filling the globe, no anterior
    /// chamber in front of an iris): the segmentation behind it went wrong.
    #[error("the model is impossible: {measurement} {why}; {cause}")]
    Implausible {
        /// The measurement.
        measurement: String,
        /// Its value and what it contradicts.
        why: String,
        /// The likely cause and what to do.
        cause: String,
    },
    /// features.json does not parse.
    #[error(
        "features.json does not parse: {0}; expected {{\"structure\": [[x, y], …], …}} in pixels"
    )]
    FeaturesParse(String),
}

impl ModelError {
    pub(crate) fn geometry(context: impl Into<String>, source: GeometryError) -> Self {
        ModelError::Geometry {
            context: context.into(),
            source,
        }
    }
}

/// The place of an [`ModelError::Assembly`] error, as the end of its message.
fn place(at: &Option<Point2>, at_px: &[Point2]) -> String {
    let Some(p) = at else {
        return String::new();
    };
    let mut s = format!(" (at r = {:.2} mm, z = {:.2} mm", p.x, p.y);
    if !at_px.is_empty() {
        let px: Vec<String> = at_px
            .iter()
            .map(|q| format!("({:.0}, {:.0})", q.x, q.y))
            .collect();
        s += &format!("; image pixels {}", px.join(" and "));
    }
    s + ")"
}

impl ModelError {
    /// This error with the image pixels of its place filled in from `frame` (both sides of
    /// the axis), when it has a place.
    pub(crate) fn placed(self, frame: &eyeforge_geometry::ModelFrame) -> Self {
        match self {
            ModelError::Assembly {
                tissue,
                message,
                at: Some(p),
                ..
            } => ModelError::Assembly {
                tissue,
                message,
                at: Some(p),
                at_px: vec![frame.to_image(p.x, p.y), frame.to_image(-p.x, p.y)],
            },
            e => e,
        }
    }
}
