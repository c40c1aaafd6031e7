//! The model part of a build spec: `[model]`, `[axis]`, `[scale]` and `[tissue.X]`.
//!
//! Every section and field has a default, so an empty spec builds a model with the paper's
//! method (PCA axis, circumference scale with 74.5 mm) plus this crate's refinements (equal
//! structure weights, symmetry refinement, the `mean` half). Unknown fields are rejected.
//! [`ModelSpec::validate`] checks values without looking at any contour; [`crate::build`] calls
//! it first.
//!
//! ```
//! let spec: eyeforge_model::ModelSpec = serde_json::from_str(
//!     r#"{"scale": {"method": "px_per_mm", "px_per_mm": 20.0}, "model": {"half": "upper"}}"#,
//! ).unwrap();
//! spec.validate().unwrap();
//! assert_eq!(spec.axis.structures.len(), 5);
//! ```

use std::collections::BTreeMap;

use eyeforge_core::{Structure, StructureName, Tissue, TissueName};
use serde::{Deserialize, Serialize};

use crate::eyes::SchematicEye;
use crate::ModelError;

/// Tissue names, in the order of the [`crate::region`] labels (label = index + 1).
pub const TISSUES: [&str; 7] = eyeforge_core::Tissue::NAMES;

/// Structures the model stage understands (segmentation targets).
pub const STRUCTURES: [&str; 5] = eyeforge_core::Structure::NAMES;

/// Which half of the section the profiles come from. The half with `s > 0` is the side of the
/// axis normal `n = (−d_y, d_x)` (`d` the posterior axis direction in image pixels,
/// [`eyeforge_geometry::Axis::normal`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HalfChoice {
    /// The `s > 0` half only (Dai et al. use one half).
    Upper,
    /// The `s < 0` half only, mirrored onto `r ≥ 0`.
    Lower,
    /// Both halves mirrored onto `r ≥ 0` and averaged (see [`crate::profile`]).
    #[default]
    Mean,
}

/// Which eyes the model's measurements are compared with (`[model] anatomy`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Anatomy {
    /// An adult human eye: a measurement far outside its range (shared/reference's norms,
    /// with a margin of half the range's centre) is a warning.
    #[default]
    Human,
    /// Any eye (another species, an infant's, a pathological specimen): no range warnings;
    /// the checks of impossible anatomy stay.
    Any,
}

/// How contour points are weighted in the PCA of the axis (Dai et al. 2010, Eq. 10).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// Arc-length weights per point, then every structure scaled to the same total weight, so
    /// that neither sampling density nor contour length decides the axis (default).
    #[default]
    EqualStructures,
    /// Arc-length weights only: each structure counts by its length.
    ArcLength,
    /// One per point, as in the paper.
    Points,
}

/// Which image direction the anterior (corneal) end of the axis points to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum AnteriorHint {
    /// The cornea is toward `+x` (right).
    #[serde(rename = "+x")]
    PlusX,
    /// The cornea is toward `−x` (left).
    #[serde(rename = "-x")]
    MinusX,
    /// The cornea is toward `+y` (down in the image).
    #[serde(rename = "+y")]
    PlusY,
    /// The cornea is toward `−y` (up in the image).
    #[serde(rename = "-y")]
    MinusY,
}

/// How pixels are converted to millimetres (Dai et al. 2010, Eq. 15–16 for `circumference`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleMethod {
    /// `px_per_mm = π · D_px / circumference_mm`, `D_px` the equatorial diameter of
    /// `globe_outer` perpendicular to the axis (the paper's 881.4 px / 74.5 mm = 11.8 px/mm).
    #[default]
    Circumference,
    /// `px_per_mm = L_px / axial_length_mm`, `L_px` the apex-to-posterior-pole length on the axis.
    AxialLength,
    /// `px_per_mm = D_px / diameter_mm`.
    VerticalDiameter,
    /// A given `px_per_mm`.
    PxPerMm,
}

/// Where a schematic tissue is placed in the specimen's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// The schematic eye's corneal apex on the specimen's apex, unscaled.
    #[default]
    Apex,
    /// As `apex`, scaled by `axial_length(specimen) / axial_length(schematic)`.
    AxialLength,
}

/// A manual limbus (corneoscleral junction on the outer surface).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimbusSpec {
    /// Distance of the outer limbus from the axis, mm.
    pub r_mm: Option<f64>,
    /// A point near the outer limbus in image pixels (the nearest outer-profile point is used).
    pub point_px: Option<[f64; 2]>,
}

/// `[model]`: profiles, feature points and rasterization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelOptions {
    /// Which half of the section the profiles come from (default `mean`).
    pub half: HalfChoice,
    /// Tolerance of the automatic feature points: the spline through them stays within this
    /// distance of every point of the boundary (mm, default 0.002).
    pub feature_tolerance_mm: f64,
    /// A manual feature within this distance of its contour snaps onto it (px, default 5).
    pub snap_radius_px: f64,
    /// A manual feature farther than this from every contour of its structure is refused
    /// (mm, default 2): beyond the snap radius a point corrects a locally deformed stretch of
    /// the contour (Dai et al.'s rule), and one far off it is a misplaced pick, whose spline
    /// would cut across the other tissues.
    pub max_correction_mm: f64,
    /// A feature point within this distance of the axis is replaced by its perpendicular foot
    /// (Dai et al. 2010, Eq. 11–13) (px, default 1).
    pub axis_snap_px: f64,
    /// Cell size of the label raster that decides which tissues touch (mm, default 0.01).
    pub raster_mm: f64,
    /// Maximum chord of the region polygons sampled from the splines (mm, default 0.05).
    pub sample_mm: f64,
    /// Manual limbus instead of the automatic one.
    pub limbus: Option<LimbusSpec>,
    /// The eyes the measurements are checked against (default `human`).
    pub anatomy: Anatomy,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            half: HalfChoice::Mean,
            feature_tolerance_mm: 0.002,
            snap_radius_px: 5.0,
            max_correction_mm: 2.0,
            axis_snap_px: 1.0,
            raster_mm: 0.01,
            sample_mm: 0.05,
            limbus: None,
            anatomy: Anatomy::Human,
        }
    }
}

/// `[axis]`: which structures define the PCA axis, overrides and refinement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisSpec {
    /// Structures whose contour points enter the PCA and the mirror residual (default all
    /// five).
    pub structures: Vec<StructureName>,
    /// Point weighting of the PCA (default `equal_structures`). The mirror residual of the
    /// symmetry search always weights by arc length.
    pub weighting: Weighting,
    /// Fixed angle of the posterior-pointing axis direction in image degrees (from `+x` toward
    /// `+y`); the line passes through the weighted centroid.
    pub angle_deg: Option<f64>,
    /// Which image direction the cornea points to (instead of the automatic rule).
    pub anterior: Option<AnteriorHint>,
    /// Two image points on the axis, `[anterior, posterior]` (px): fixes the axis completely.
    pub points: Option<[[f64; 2]; 2]>,
    /// Find the axis by its mirror symmetry: a global scan of directions and shifts, then a
    /// bounded local refinement that is accepted only when it lowers the mirror residual
    /// ([`crate::frame`], step 4); default true; not with `points`. With `false`, the axis
    /// is the paper's PCA alone, which is ill-conditioned for a nearly round globe (use
    /// `structures = ["lens", "iris"]` then).
    pub refine_symmetry: bool,
    /// Largest rotation of the refinement, degrees (default 3).
    pub refine_max_angle_deg: f64,
    /// Largest lateral shift of the refinement, px (default: 2 % of the globe's diameter).
    pub refine_max_shift_px: Option<f64>,
}

impl Default for AxisSpec {
    fn default() -> Self {
        Self {
            structures: Structure::ALL.map(StructureName::from).to_vec(),
            weighting: Weighting::EqualStructures,
            angle_deg: None,
            anterior: None,
            points: None,
            refine_symmetry: true,
            refine_max_angle_deg: 3.0,
            refine_max_shift_px: None,
        }
    }
}

/// `[scale]`: pixels to millimetres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleSpec {
    /// The method (default `circumference`).
    pub method: ScaleMethod,
    /// Equatorial circumference of the eye, mm (default 74.5, the normal Chinese eye of
    /// Dai et al. 2010).
    pub circumference_mm: f64,
    /// Axial length, mm (method `axial_length`).
    pub axial_length_mm: Option<f64>,
    /// Equatorial (vertical) diameter, mm (method `vertical_diameter`).
    pub diameter_mm: Option<f64>,
    /// Scale, px/mm (method `px_per_mm`).
    pub px_per_mm: Option<f64>,
}

impl Default for ScaleSpec {
    fn default() -> Self {
        Self {
            method: ScaleMethod::Circumference,
            circumference_mm: 74.5,
            axial_length_mm: None,
            diameter_mm: None,
            px_per_mm: None,
        }
    }
}

/// `[tissue.X]`: where a tissue comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TissueSpec {
    /// `image` (default) or a schematic eye name (`navarro`, …) for `lens`, `iris`,
    /// `ciliary_body`.
    pub source: String,
    /// How a schematic tissue is placed (default `apex`).
    pub placement: Placement,
}

impl Default for TissueSpec {
    fn default() -> Self {
        Self {
            source: "image".into(),
            placement: Placement::Apex,
        }
    }
}

/// Manual feature points, per structure, in image pixels (`features.json`:
/// `{"lens": [[x, y], …], …}`), as picked in the paper's interactive tool.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Features(pub BTreeMap<StructureName, Vec<[f64; 2]>>);

/// The entries of a features.json object in file order, repeats kept (a map would keep the
/// last of them silently).
struct Entries(Vec<(String, Vec<[f64; 2]>)>);

impl<'de> Deserialize<'de> for Entries {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Entries;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object of structure names to lists of [x, y] points")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut m: A,
            ) -> Result<Entries, A::Error> {
                let mut v = Vec::new();
                while let Some(e) = m.next_entry()? {
                    v.push(e);
                }
                Ok(Entries(v))
            }
        }
        d.deserialize_map(V)
    }
}

impl Features {
    /// Parses features.json.
    ///
    /// # Errors
    /// [`ModelError::FeaturesParse`] when the text is not such an object.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let entries: Entries =
            serde_json::from_str(text).map_err(|e| ModelError::FeaturesParse(e.to_string()))?;
        let mut map = BTreeMap::new();
        for (name, pts) in entries.0 {
            // A repeated key silently replaced the first list ("iris": [] dropped the points).
            if map
                .insert(StructureName::from(name.as_str()), pts)
                .is_some()
            {
                return Err(ModelError::FeaturesParse(format!(
                    "structure {name:?} appears twice; give each structure's points once"
                )));
            }
        }
        Ok(Self(map))
    }

    /// Checks that every name is a known structure and every point finite.
    ///
    /// # Errors
    /// [`ModelError::UnknownName`] or [`ModelError::BadSpec`].
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, pts) in &self.0 {
            if name.known().is_none() {
                return Err(unknown("features.json", "structure", name, &STRUCTURES));
            }
            if let Some(i) = pts
                .iter()
                .position(|p| !(p[0].is_finite() && p[1].is_finite()))
            {
                return Err(ModelError::BadSpec {
                    field: format!("features.json {name}[{i}]"),
                    message: "point is not finite; give [x, y] in pixels".into(),
                });
            }
        }
        Ok(())
    }
}

/// The model part of a build spec.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSpec {
    /// `[model]`.
    pub model: ModelOptions,
    /// `[axis]`.
    pub axis: AxisSpec,
    /// `[scale]`.
    pub scale: ScaleSpec,
    /// `[tissue.X]`, by tissue name.
    pub tissue: BTreeMap<TissueName, TissueSpec>,
    /// Manual feature points (loaded by the pipeline from the file the spec names).
    #[serde(skip)]
    pub features: Features,
}

pub(crate) fn unknown(context: &str, what: &str, name: &str, known: &[&str]) -> ModelError {
    ModelError::UnknownName {
        context: context.into(),
        what: what.into(),
        name: name.into(),
        known: known.join(", "),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ModelError::BadSpec {
            field: field.into(),
            message: format!("{v} must be finite and > 0"),
        })
    }
}

/// Tissues that can be replaced by a schematic one.
pub const REPLACEABLE: [Tissue; 3] = [Tissue::Lens, Tissue::Iris, Tissue::CiliaryBody];

impl ModelSpec {
    /// Checks every value and cross-field rule (no contours needed).
    ///
    /// # Errors
    /// [`ModelError::BadSpec`] or [`ModelError::UnknownName`] naming the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let m = &self.model;
        positive("[model] feature_tolerance_mm", m.feature_tolerance_mm)?;
        positive("[model] snap_radius_px", m.snap_radius_px)?;
        positive("[model] max_correction_mm", m.max_correction_mm)?;
        positive("[model] axis_snap_px", m.axis_snap_px)?;
        positive("[model] raster_mm", m.raster_mm)?;
        positive("[model] sample_mm", m.sample_mm)?;
        if !(0.001..=1.0).contains(&m.sample_mm) {
            return Err(ModelError::BadSpec {
                field: "[model] sample_mm".into(),
                message: format!("{} is outside [0.001, 1] mm", m.sample_mm),
            });
        }
        if m.raster_mm > 0.1 || m.raster_mm < 0.001 {
            return Err(ModelError::BadSpec {
                field: "[model] raster_mm".into(),
                message: format!("{} is outside [0.001, 0.1] mm", m.raster_mm),
            });
        }
        if let Some(l) = &m.limbus {
            match (l.r_mm, l.point_px) {
                (Some(r), None) if r <= 100.0 => positive("[model] limbus.r_mm", r)?,
                (None, Some(p)) if p.iter().all(|v| v.is_finite() && v.abs() <= 1e6) => {}
                _ => {
                    return Err(ModelError::BadSpec {
                        field: "[model] limbus".into(),
                        message: "give exactly one of r_mm (at most 100 mm) or point_px (finite pixels, at most 1e6 in size)".into(),
                    })
                }
            }
        }
        let a = &self.axis;
        if a.structures.is_empty() {
            return Err(ModelError::BadSpec {
                field: "[axis] structures".into(),
                message: "is empty; name at least globe_outer".into(),
            });
        }
        for s in &a.structures {
            if s.known().is_none() {
                return Err(unknown("[axis] structures", "structure", s, &STRUCTURES));
            }
        }
        if let Some(p) = a.points {
            if a.angle_deg.is_some() || a.anterior.is_some() {
                return Err(ModelError::BadSpec {
                    field: "[axis] points".into(),
                    message: "fixes the axis completely; remove angle_deg and anterior".into(),
                });
            }
            let ok = p.iter().flatten().all(|v| v.is_finite());
            if !ok || p[0] == p[1] {
                return Err(ModelError::BadSpec {
                    field: "[axis] points".into(),
                    message: "need two distinct finite points [[x, y], [x, y]] (anterior first)"
                        .into(),
                });
            }
        }
        if let Some(v) = a.angle_deg {
            if !v.is_finite() {
                return Err(ModelError::BadSpec {
                    field: "[axis] angle_deg".into(),
                    message: "must be finite".into(),
                });
            }
        }
        if !(a.refine_max_angle_deg.is_finite() && a.refine_max_angle_deg >= 0.0) {
            return Err(ModelError::BadSpec {
                field: "[axis] refine_max_angle_deg".into(),
                message: "must be finite and >= 0".into(),
            });
        }
        if let Some(v) = a.refine_max_shift_px {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ModelError::BadSpec {
                    field: "[axis] refine_max_shift_px".into(),
                    message: "must be finite and >= 0".into(),
                });
            }
        }
        let s = &self.scale;
        let need = |field: &str, v: Option<f64>| -> Result<(), ModelError> {
            match v {
                Some(x) => positive(&format!("[scale] {field}"), x),
                None => Err(ModelError::BadSpec {
                    field: format!("[scale] {field}"),
                    message: format!("is required by method = \"{}\"", method_name(s.method)),
                }),
            }
        };
        match s.method {
            ScaleMethod::Circumference => positive("[scale] circumference_mm", s.circumference_mm)?,
            ScaleMethod::AxialLength => need("axial_length_mm", s.axial_length_mm)?,
            ScaleMethod::VerticalDiameter => need("diameter_mm", s.diameter_mm)?,
            ScaleMethod::PxPerMm => need("px_per_mm", s.px_per_mm)?,
        }
        // Every length of a real eye (a mouse's to a whale's) and every slide's scale.
        let (lo, hi) = eyeforge_core::PX_PER_MM_RANGE;
        for (field, v, lo, hi) in [
            ("circumference_mm", Some(s.circumference_mm), 1.0, 1000.0),
            ("axial_length_mm", s.axial_length_mm, 0.5, 300.0),
            ("diameter_mm", s.diameter_mm, 0.5, 300.0),
            ("px_per_mm", s.px_per_mm, lo, hi),
        ] {
            if let Some(v) = v {
                if !(lo..=hi).contains(&v) {
                    return Err(ModelError::BadSpec {
                        field: format!("[scale] {field}"),
                        message: format!("{v} is outside {lo}-{hi}"),
                    });
                }
            }
        }
        for (name, t) in &self.tissue {
            if name.known().is_none() {
                return Err(unknown("[tissue]", "tissue", name, &TISSUES));
            }
            if t.source != "image" {
                if !name.known().is_some_and(|t| REPLACEABLE.contains(&t)) {
                    return Err(ModelError::BadSpec {
                        field: format!("[tissue.{name}] source"),
                        message: format!(
                            "only {} can come from a schematic eye; use source = \"image\"",
                            REPLACEABLE.map(Tissue::name).join(", ")
                        ),
                    });
                }
                t.source.parse::<SchematicEye>()?;
            }
        }
        self.features.validate()
    }
}

pub(crate) fn method_name(m: ScaleMethod) -> &'static str {
    match m {
        ScaleMethod::Circumference => "circumference",
        ScaleMethod::AxialLength => "axial_length",
        ScaleMethod::VerticalDiameter => "vertical_diameter",
        ScaleMethod::PxPerMm => "px_per_mm",
    }
}
