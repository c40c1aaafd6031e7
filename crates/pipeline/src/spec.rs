//! The segmentation spec, "as typed": what a `spec.toml` says, validated without I/O.
//!
//! A spec names the image and the structures to segment. Every key is documented in
//! `docs/spec.md`; unknown keys are an error. Parsing gives a [`SegmentSpec`]; resolving it
//! against the loaded image (paths, pixel units, masks) happens in [`crate::segment::SegmentPlan`].
//!
//! ```
//! let spec = eyeforge_pipeline::spec::SegmentSpec::from_toml_str(r#"
//! image = "slice.png"
//! [[structure]]
//! name = "lens"
//! init = { circle = [120.0, 80.0, 15.0] }
//! evolve = "grow"
//! "#).unwrap();
//! assert_eq!(spec.structures[0].name, "lens");
//! ```

use std::path::PathBuf;

use eyeforge_core::{Structure, StructureName};
use serde::{Deserialize, Serialize};

use crate::error::SpecError;

/// Names of the structures that the model stage understands ([`eyeforge_model::STRUCTURES`]);
/// others are carried through.
pub const KNOWN_STRUCTURES: [&str; 5] = eyeforge_model::STRUCTURES;

/// A whole segmentation spec (`spec.toml`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// The slice image, relative to the spec file.
    pub image: PathBuf,
    /// Image scale when known; enables the `*_mm` parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub px_per_mm: Option<f64>,
    /// Refuse images with more pixels than this (default 200 million).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_pixels: Option<u64>,
    /// Use the image's pixels as stored, ignoring its EXIF orientation (which is applied by
    /// default, as image viewers do).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ignore_orientation: bool,
    /// Parameters shared by every structure; each structure may override them.
    #[serde(default)]
    pub defaults: Params,
    /// The structures to segment, in order.
    #[serde(rename = "structure", default)]
    pub structures: Vec<StructureSpec>,
}

/// One structure to segment.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StructureSpec {
    /// Structure name (see [`KNOWN_STRUCTURES`]).
    pub name: eyeforge_core::StructureName,
    /// The initial region: one shape or a list of shapes (their union).
    pub init: OneOrMany<InitShape>,
    /// `shrink` (initial contour outside the object) or `grow` (inside); may be left out
    /// when `init` is `"auto"`, which chooses it (see [`StructureSpec::evolve`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evolve: Option<Evolve>,
    /// Other structures of this spec that lie inside this one (the cavity inside
    /// `globe_inner` holds the iris and the ciliary body). The structure's final region is
    /// the union of its own and theirs, so an outline that runs along a contained structure
    /// (the inner wall behind the ciliary body) is that structure's outline, however weak the
    /// edge is in this structure's channel. Contained structures are segmented first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contains: Vec<StructureName>,
    /// `snap = true`: the drawn shapes (a stroke along the iris, a click in the lens) say
    /// which tissue, and the automatic initialisation's proposal says how far it reaches: the
    /// proposed regions of this structure that the shapes touch are added to them, and the
    /// proposal's parameters fill the keys this structure leaves unset
    /// ([`crate::init::AutoInit::snap`]). When no proposal touches them the shapes alone are
    /// the start, with the parameters of a drawn start, and the log says so.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub snap: bool,
    /// Per-structure parameter overrides.
    #[serde(flatten)]
    pub params: Params,
}

impl StructureSpec {
    /// The balloon's direction. A validated spec gives it for every structure that is not
    /// initialised automatically, and the automatic initialisation sets it
    /// ([`crate::segment::plan`]), so the default `shrink` is never what runs.
    pub fn evolve(&self) -> Evolve {
        self.evolve.unwrap_or(Evolve::Shrink)
    }
}

/// The `contains` of structure `name` in a spec that segments `present`: the cavity
/// (`globe_inner`) holds those of `held` that the spec has; every other structure nothing.
pub(crate) fn cavity_contains(
    name: Structure,
    held: &[Structure],
    present: &[Structure],
) -> Vec<StructureName> {
    if name != Structure::GlobeInner {
        return Vec::new();
    }
    held.iter()
        .filter(|h| present.contains(h))
        .map(|&h| h.into())
        .collect()
}

/// One value or a list of values (equal when their lists are equal).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany<T> {
    /// A single value.
    One(T),
    /// A list.
    Many(Vec<T>),
}

impl<T: PartialEq> PartialEq for OneOrMany<T> {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<T> OneOrMany<T> {
    /// The values as a slice.
    pub fn as_slice(&self) -> &[T] {
        match self {
            OneOrMany::One(t) => std::slice::from_ref(t),
            OneOrMany::Many(v) => v,
        }
    }
}

/// An initial-region shape, in image pixels (x right, y down, pixel centres at integers).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum InitShape {
    /// Axis-aligned rectangle `[x0, y0, x1, y1]`, corners inclusive.
    Rect([f64; 4]),
    /// Circle `[cx, cy, r]`.
    Circle([f64; 3]),
    /// Closed polygon `[[x, y], ...]`, at least 3 vertices.
    Polygon(Vec<[f64; 2]>),
    /// A mask image (relative to the spec): non-zero pixels are inside.
    Mask(PathBuf),
    /// `init = "auto"`: the region that the automatic initialisation ([`crate::init`], what
    /// `eyeforge init` writes) proposes for this structure, with its direction of evolution
    /// and, unless the spec sets one, its channel.
    Auto,
}

/// Direction of the balloon force.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Evolve {
    /// The initial contour lies outside the object and contracts (α > 0).
    Shrink,
    /// The initial contour lies inside the object and expands (α < 0).
    Grow,
}

/// Which implementation of DRLSE runs.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// f32, replicate padding, narrow band, convergence test (the default).
    #[default]
    Production,
    /// The reference MATLAB implementation's semantics, f64, dense, fixed iterations.
    Reference,
}

/// Declares [`Params`], its groups and the flat shape of its keys in the spec from one list,
/// so that the keys, their order in a written spec and the grouping cannot disagree.
macro_rules! grouped_params {
    (
        top { $( $(#[$tm:meta])* $top:ident : $tty:ty, )* }
        $( $(#[$gm:meta])* $group:ident : $gty:ident { $( $(#[$fm:meta])* $field:ident : $fty:ty, )* } )*
    ) => {
        /// DRLSE and run parameters; every field optional so that structures override
        /// defaults. In the spec (TOML) and in the workbench's JSON the keys are flat
        /// (`alpha`, `max_iterations`, `edge_refine_px`…); here they are grouped by what they
        /// tune.
        #[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
        #[serde(from = "FlatParams", into = "FlatParams")]
        pub struct Params {
            $( $(#[$tm])* pub $top: Option<$tty>, )*
            $( $(#[$gm])* pub $group: $gty, )*
        }

        $(
            $(#[$gm])*
            #[derive(Clone, Debug, PartialEq, Default)]
            pub struct $gty {
                $( $(#[$fm])* pub $field: Option<$fty>, )*
            }

            impl $gty {
                /// `self` with every unset key taken from `base`.
                pub fn or(&self, base: &Self) -> Self {
                    Self { $( $field: self.$field.clone().or_else(|| base.$field.clone()), )* }
                }
            }
        )*

        /// The keys as the spec writes them: flat, in this order.
        #[derive(Clone, Debug, Default, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        struct FlatParams {
            $( #[serde(default, skip_serializing_if = "Option::is_none")] $top: Option<$tty>, )*
            $( $( #[serde(default, skip_serializing_if = "Option::is_none")] $field: Option<$fty>, )* )*
        }

        impl From<FlatParams> for Params {
            fn from(f: FlatParams) -> Self {
                Params {
                    $( $top: f.$top, )*
                    $( $group: $gty { $( $field: f.$field, )* }, )*
                }
            }
        }

        impl From<Params> for FlatParams {
            fn from(p: Params) -> Self {
                FlatParams {
                    $( $top: p.$top, )*
                    $( $( $field: p.$group.$field, )* )*
                }
            }
        }

        impl Params {
            /// `self` with every unset key taken from `base`.
            pub fn or(&self, base: &Params) -> Params {
                Params {
                    $( $top: self.$top.clone().or_else(|| base.$top.clone()), )*
                    $( $group: self.$group.or(&base.$group), )*
                }
            }
        }
    };
}

grouped_params! {
    top {
        /// `production` or `reference`.
        mode: Mode,
        /// Image channel to segment on.
        channel: eyeforge_imageio::Channel,
    }
    /// The terms of the DRLSE energy (Li et al. 2010) and of the image it is computed on:
    /// smoothing, edge indicator, weights, Dirac width, the initial step, the potential.
    drlse: DrlseKeys {
        /// Gaussian pre-smoothing σ in pixels.
        sigma: f64,
        /// Gaussian pre-smoothing σ in millimetres (needs `px_per_mm`).
        sigma_mm: f64,
        /// Edge contrast k: g = 1/(1 + |∇(G_σ ∗ I)|²/k²), i.e. the channel divided by k before the
        /// edge indicator. 1 gives the paper's g; larger values let the front pass edges weaker
        /// than about k intensity units per pixel.
        edge_contrast: f64,
        /// Time step τ.
        timestep: f64,
        /// Distance-regularization weight μ (default 0.2/τ).
        mu: f64,
        /// Weighted-length weight λ.
        lambda: f64,
        /// Magnitude of the balloon weight α; its sign comes from `evolve`.
        alpha: f64,
        /// Width ε of the smoothed Dirac function, pixels.
        epsilon: f64,
        /// Width ε of the smoothed Dirac function in millimetres (needs `px_per_mm`).
        epsilon_mm: f64,
        /// Height of the initial binary step.
        c0: f64,
        /// `single-well` or `double-well`.
        potential: eyeforge_levelset::Potential,
    }
    /// How the production engine runs the evolution: iterations, convergence, narrow band,
    /// coarse-to-fine, the leak limit, padding, the final α = 0 iterations.
    engine: EngineKeys {
        /// Iteration cap (production mode).
        max_iterations: usize,
        /// Convergence check period in iterations (production mode).
        check_every: usize,
        /// Convergence tolerance (production mode; see the level-set crate for the rule).
        area_tolerance: f64,
        /// Update only a narrow band around the front (production mode).
        narrow_band: bool,
        /// Extra coarse pyramid levels to evolve on first (production mode, 0 = off).
        coarse_to_fine: usize,
        /// Leak limit: stop and warn when the region exceeds this many pixels.
        max_area_px: f64,
        /// Leak limit in mm² (needs `px_per_mm`).
        max_area_mm2: f64,
        /// Coarse-to-fine: iteration cap of the finer levels (production).
        fine_iterations: usize,
        /// Coarse-to-fine: balloon weight at the finer levels as a fraction of α (production).
        fine_alpha: f64,
        /// Image padding for the Gaussian and gradients: `replicate`, `reflect` or `zero`
        /// (production; `zero` only to compare with the reference code).
        padding: eyeforge_levelset::Padding,
        /// Production mode: iterations with α = 0 after the balloon phase, which let the edge term
        /// settle the front on the edge (the reference demos' final refinement call).
        refine_iterations: usize,
    }
    /// The sub-pixel edge refinement after convergence (production mode).
    edge: EdgeRefineKeys {
        /// Production mode: after convergence each contour vertex moves along its normal onto the
        /// nearest image edge (maximum of the smoothed directional derivative) by at most this many
        /// pixels; 0 (the default) turns it off.
        edge_refine_px: f64,
        /// Production mode: which stretch of the contour `edge_refine_px` refines: `all` (the
        /// default), `sclera`, the part posterior to the limbus that the model finds for the
        /// segmentation (the cornea's outline is left as the level set found it), or `cornea`,
        /// the part in front of it ([`EdgeRefineZone`]).
        edge_refine_zone: EdgeRefineZone,
        /// Production mode, with `edge_refine_px`: half-width, in contour vertices (about a pixel
        /// apart), of the median filter that smooths the shifts along the contour (default 4). A
        /// wide filter corrects an outline's offset from its edge without following the noise of
        /// each vertex's own edge.
        edge_refine_median: usize,
        /// Production mode, with `edge_refine_px`: how each vertex's edge is located along its
        /// normal: `peak` (the default), the maximum of the smoothed derivative, or `step`, the
        /// centre of a blurred step fitted to the whole ±3 px profile ([`EdgeRefineMethod`]).
        edge_refine_method: EdgeRefineMethod,
        /// Production mode, with `edge_refine_px`: after every structure has run, the stretch of
        /// each contour within [`PUPIL_MARGIN_MM`] of its point nearest the axis (for the iris,
        /// the pupil margin) is refined once more on this channel, the shift ramping to 0 over
        /// the next [`PUPIL_MARGIN_RAMP_MM`]. For a tissue whose dark pigment rim makes the
        /// segmentation channel's edge lie inside the true margin.
        pupil_margin_channel: eyeforge_imageio::Channel,
    }
    /// The reference implementation's loop counts (the demos' `iter_inner`, `iter_outer`).
    reference: ReferenceKeys {
        /// Reference mode: iterations per call of the inner loop (the demos' `iter_inner`).
        inner_iterations: usize,
        /// Reference mode: number of outer calls (the demos' `iter_outer`).
        outer_iterations: usize,
    }
}

/// Which stretch of a contour the sub-pixel edge refinement moves ([`EdgeRefineKeys::edge_refine_zone`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeRefineZone {
    /// The whole contour.
    #[default]
    All,
    /// Only where the contour lies posterior to the limbus: more than
    /// [`SCLERA_ZONE_MARGIN_MM`] behind it along the axis, with the shift ramping up over
    /// the next [`SCLERA_ZONE_RAMP_MM`]. The limbus and the axis are the model's for the
    /// segmentation ([`eyeforge_model::frame_and_limbus`]), so this stretch is refined after
    /// every structure has run.
    Sclera,
    /// The complement of [`EdgeRefineZone::Sclera`]: the contour in front of the limbus at
    /// full shift, ramping down to 0 over the same stretch behind it where the sclera zone
    /// ramps up (each vertex's weight is 1 minus its sclera-zone weight). For the inner wall's
    /// corneal stretch, the posterior corneal surface, without the lining of the sclera.
    Cornea,
}

/// How the sub-pixel edge refinement locates an edge ([`EdgeRefineKeys::edge_refine_method`];
/// [`eyeforge_contour::EdgeLocator`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeRefineMethod {
    /// The maximum of the profile's derivative smoothed with σ = 0.5 px.
    #[default]
    Peak,
    /// A Gaussian-blurred step fitted to the whole profile by least squares
    /// ([`eyeforge_contour::fit_step`]).
    Step,
}

impl EdgeRefineMethod {
    /// The contour crate's locator.
    pub fn locator(self) -> eyeforge_contour::EdgeLocator {
        match self {
            EdgeRefineMethod::Peak => eyeforge_contour::EdgeLocator::Peak,
            EdgeRefineMethod::Step => eyeforge_contour::EdgeLocator::Step,
        }
    }
}

/// [`EdgeRefineZone::Sclera`]: distance behind the limbus where the refinement starts, mm.
pub const SCLERA_ZONE_MARGIN_MM: f64 = 0.5;
/// [`EdgeRefineZone::Sclera`]: length over which the shift ramps from 0 to its full value, mm.
pub const SCLERA_ZONE_RAMP_MM: f64 = 0.5;
/// [`EdgeRefineKeys::pupil_margin_channel`]: extent of the stretch refined at full shift, mm from the
/// contour's point nearest the axis.
pub const PUPIL_MARGIN_MM: f64 = 0.3;
/// [`EdgeRefineKeys::pupil_margin_channel`]: length over which the shift ramps down to 0 beyond it, mm.
pub const PUPIL_MARGIN_RAMP_MM: f64 = 0.15;

impl SegmentSpec {
    /// Parses and validates a spec from TOML text.
    ///
    /// Errors carry the line and the key at fault, on one line.
    pub fn from_toml_str(text: &str) -> Result<Self, SpecError> {
        let spec: SegmentSpec = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| 1 + text[..s.start.min(text.len())].matches('\n').count());
            SpecError::Syntax {
                line,
                message: eyeforge_core::text::one_line(e.message()),
            }
        })?;
        spec.validate()?;
        Ok(spec)
    }

    /// Serializes the spec back to TOML (1.0, readable by any TOML parser): one
    /// `[[structure]]` table per structure, initial shapes as one-line inline tables with
    /// coordinates rounded to 0.01 px.
    pub fn to_toml_string(&self) -> String {
        let mut out = String::new();
        let val = |v: toml::Value| v.to_string();
        out += &format!(
            "image = {}\n",
            val(toml::Value::String(
                self.image.to_string_lossy().into_owned()
            ))
        );
        if let Some(s) = self.px_per_mm {
            out += &format!("px_per_mm = {}\n", val(toml::Value::Float(s)));
        }
        if let Some(m) = self.max_pixels {
            out += &format!("max_pixels = {m}\n");
        }
        if self.ignore_orientation {
            out += "ignore_orientation = true\n";
        }
        let params = |p: &Params| toml::to_string(p).unwrap_or_default();
        if self.defaults != Params::default() {
            out += &format!("\n[defaults]\n{}", params(&self.defaults));
        }
        for st in &self.structures {
            out += "\n[[structure]]\n";
            out += &format!("name = {}\n", val(toml::Value::String(st.name.to_string())));
            if let Some(e) = st.evolve {
                out += &format!(
                    "evolve = \"{}\"\n",
                    match e {
                        Evolve::Shrink => "shrink",
                        Evolve::Grow => "grow",
                    }
                );
            }
            if !st.contains.is_empty() {
                let names: Vec<toml::Value> = st
                    .contains
                    .iter()
                    .map(|n| toml::Value::String(n.to_string()))
                    .collect();
                out += &format!("contains = {}\n", val(toml::Value::Array(names)));
            }
            if st.snap {
                out += "snap = true\n";
            }
            out += &params(&st.params);
            let shapes: Vec<String> = st.init.as_slice().iter().map(shape_inline).collect();
            out += &format!("init = [\n  {},\n]\n", shapes.join(",\n  "));
        }
        out
    }

    /// Checks everything that can be checked without the image.
    pub fn validate(&self) -> Result<(), SpecError> {
        let invalid = |key: String, why: String| Err(SpecError::Invalid { key, why });
        if let Some(s) = self.px_per_mm {
            let (lo, hi) = eyeforge_core::PX_PER_MM_RANGE;
            if !(s.is_finite() && (lo..=hi).contains(&s)) {
                return invalid(
                    "px_per_mm".into(),
                    format!("must be between {lo} and {hi} px/mm, got {s}"),
                );
            }
        }
        if self.max_pixels == Some(0) {
            return invalid("max_pixels".into(), "must be at least 1".into());
        }
        check_params("defaults", &self.defaults, self.px_per_mm)?;
        let mut seen = std::collections::HashSet::new();
        for (i, s) in self.structures.iter().enumerate() {
            let at = format!("structure[{i}]");
            if s.name.trim().is_empty() {
                return invalid(format!("{at}.name"), "must not be empty".into());
            }
            if !s
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return invalid(
                    format!("{at}.name"),
                    format!("{:?} may use only letters, digits, '_' and '-'", s.name),
                );
            }
            if !seen.insert(s.name.as_str()) {
                return invalid(
                    format!("{at}.name"),
                    format!("structure {:?} appears twice", s.name),
                );
            }
            let at = format!("structure {:?}", s.name);
            if s.init.as_slice().is_empty() {
                return invalid(
                    format!("{at}.init"),
                    "the list of initial shapes is empty".into(),
                );
            }
            for shape in s.init.as_slice() {
                check_shape(&at, shape)?;
            }
            if s.evolve.is_none() && !s.init.as_slice().contains(&InitShape::Auto) {
                return invalid(
                    format!("{at}.evolve"),
                    "is missing: give \"shrink\" (the initial region lies outside the structure) or \"grow\" (inside), or init = \"auto\"".into(),
                );
            }
            if s.snap && s.name.known().is_none() {
                return invalid(
                    format!("{at}.snap"),
                    format!("the automatic initialisation proposes only {}; {:?} cannot snap to a proposal", KNOWN_STRUCTURES.join(", "), s.name),
                );
            }
            if s.snap && s.evolve == Some(Evolve::Shrink) {
                return invalid(
                    format!("{at}.snap"),
                    "snaps a start drawn inside the tissue (a stroke, a click) to the proposal it touches; it needs evolve = \"grow\"".into(),
                );
            }
            if s.snap && s.init.as_slice().contains(&InitShape::Auto) {
                return invalid(
                    format!("{at}.snap"),
                    "snaps drawn shapes to the proposal; with init = \"auto\" the proposal is the start already".into(),
                );
            }
            check_params(&at, &s.params, self.px_per_mm)?;
        }
        for s in &self.structures {
            let at = format!("structure {:?}.contains", s.name);
            for (k, c) in s.contains.iter().enumerate() {
                let Some(inner) = self.structures.iter().find(|t| &t.name == c) else {
                    return invalid(
                        at,
                        format!("names {c:?}, which is not a structure of this spec"),
                    );
                };
                if c == &s.name {
                    return invalid(at, "a structure cannot contain itself".into());
                }
                if s.contains[..k].contains(c) {
                    return invalid(at, format!("names {c:?} twice"));
                }
                if !inner.contains.is_empty() {
                    return invalid(
                        at,
                        format!("{c:?} contains structures itself; only one level of containment is allowed"),
                    );
                }
            }
        }
        Ok(())
    }
}

fn shape_inline(shape: &InitShape) -> String {
    let f = |v: f64| format!("{:.2}", v);
    match shape {
        InitShape::Rect(r) => format!("{{ rect = [{}] }}", r.map(f).join(", ")),
        InitShape::Circle(c) => format!("{{ circle = [{}] }}", c.map(f).join(", ")),
        InitShape::Polygon(p) => {
            let pts: Vec<String> = p
                .iter()
                .map(|q| format!("[{}, {}]", f(q[0]), f(q[1])))
                .collect();
            format!("{{ polygon = [{}] }}", pts.join(", "))
        }
        InitShape::Mask(m) => format!(
            "{{ mask = {} }}",
            toml::Value::String(m.to_string_lossy().into_owned())
        ),
        InitShape::Auto => "\"auto\"".into(),
    }
}

fn finite_pos(at: &str, key: &str, v: Option<f64>, allow_zero: bool) -> Result<(), SpecError> {
    if let Some(v) = v {
        let ok = v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0));
        if !ok {
            let need = if allow_zero {
                "a number ≥ 0"
            } else {
                "a positive number"
            };
            return Err(SpecError::Invalid {
                key: format!("{at}.{key}"),
                why: format!("must be {need}, got {v}"),
            });
        }
    }
    Ok(())
}

fn check_params(at: &str, p: &Params, px_per_mm: Option<f64>) -> Result<(), SpecError> {
    finite_pos(at, "sigma", p.drlse.sigma, true)?;
    finite_pos(at, "sigma_mm", p.drlse.sigma_mm, true)?;
    finite_pos(at, "timestep", p.drlse.timestep, false)?;
    finite_pos(at, "edge_contrast", p.drlse.edge_contrast, false)?;
    finite_pos(at, "mu", p.drlse.mu, true)?;
    finite_pos(at, "lambda", p.drlse.lambda, true)?;
    finite_pos(at, "alpha", p.drlse.alpha, true)?;
    finite_pos(at, "epsilon", p.drlse.epsilon, false)?;
    finite_pos(at, "epsilon_mm", p.drlse.epsilon_mm, false)?;
    finite_pos(at, "c0", p.drlse.c0, false)?;
    finite_pos(at, "area_tolerance", p.engine.area_tolerance, true)?;
    finite_pos(at, "fine_alpha", p.engine.fine_alpha, true)?;
    finite_pos(at, "max_area_px", p.engine.max_area_px, false)?;
    finite_pos(at, "max_area_mm2", p.engine.max_area_mm2, false)?;
    let both = |a: &str, b: &str| {
        Err(SpecError::Invalid {
            key: format!("{at}.{a}"),
            why: format!("give either {a} or {b}, not both"),
        })
    };
    if p.drlse.sigma.is_some() && p.drlse.sigma_mm.is_some() {
        return both("sigma", "sigma_mm");
    }
    if p.drlse.epsilon.is_some() && p.drlse.epsilon_mm.is_some() {
        return both("epsilon", "epsilon_mm");
    }
    if p.engine.max_area_px.is_some() && p.engine.max_area_mm2.is_some() {
        return both("max_area_px", "max_area_mm2");
    }
    if px_per_mm.is_none() {
        for (key, set) in [
            ("sigma_mm", p.drlse.sigma_mm.is_some()),
            ("epsilon_mm", p.drlse.epsilon_mm.is_some()),
            ("max_area_mm2", p.engine.max_area_mm2.is_some()),
        ] {
            if set {
                return Err(SpecError::Invalid {
                    key: format!("{at}.{key}"),
                    why: "millimetre parameters need `px_per_mm` at the top of the spec".into(),
                });
            }
        }
    }
    for (key, v) in [
        ("max_iterations", p.engine.max_iterations),
        ("check_every", p.engine.check_every),
        ("inner_iterations", p.reference.inner_iterations),
    ] {
        if v == Some(0) {
            return Err(SpecError::Invalid {
                key: format!("{at}.{key}"),
                why: "must be at least 1".into(),
            });
        }
    }
    // An evolution of more than MAX_ITERATIONS steps (days in reference mode) is a typo.
    let total = p
        .reference
        .outer_iterations
        .map(|o| o.saturating_mul(p.reference.inner_iterations.unwrap_or(5)));
    for (key, v) in [
        ("max_iterations", p.engine.max_iterations),
        ("check_every", p.engine.check_every),
        ("inner_iterations", p.reference.inner_iterations),
        ("outer_iterations", p.reference.outer_iterations),
        ("fine_iterations", p.engine.fine_iterations),
        ("refine_iterations", p.engine.refine_iterations),
        ("outer_iterations × inner_iterations", total),
    ] {
        if let Some(n) = v.filter(|&n| n > MAX_ITERATIONS) {
            return Err(SpecError::Invalid {
                key: format!("{at}.{key}"),
                why: format!("{n} is more than {MAX_ITERATIONS} iterations"),
            });
        }
    }
    if let (Some(t), Some(m)) = (p.drlse.timestep, p.drlse.mu) {
        if t * m >= 0.25 {
            return Err(SpecError::Invalid {
                key: format!("{at}.timestep"),
                why: format!(
                    "unstable parameters: timestep*mu = {} must be below 0.25",
                    t * m
                ),
            });
        }
    }
    Ok(())
}

/// Largest iteration count of any evolution parameter (and of `outer_iterations ×
/// inner_iterations`).
pub const MAX_ITERATIONS: usize = 1_000_000;

fn check_shape(at: &str, shape: &InitShape) -> Result<(), SpecError> {
    let bad = |why: String| {
        Err(SpecError::Invalid {
            key: format!("{at}.init"),
            why,
        })
    };
    match shape {
        InitShape::Rect(r) => {
            if r.iter().any(|v| !v.is_finite()) {
                return bad(format!("rect {r:?} has a non-finite coordinate"));
            }
            if r[2] < r[0] || r[3] < r[1] {
                return bad(format!(
                    "rect {r:?} must be [x0, y0, x1, y1] with x1 ≥ x0 and y1 ≥ y0"
                ));
            }
        }
        InitShape::Circle(c) => {
            if c.iter().any(|v| !v.is_finite()) || c[2] <= 0.0 {
                return bad(format!(
                    "circle {c:?} must be [cx, cy, r] with finite values and r > 0"
                ));
            }
        }
        InitShape::Polygon(p) => {
            if p.len() < 3 {
                return bad(format!(
                    "a polygon needs at least 3 vertices, got {}",
                    p.len()
                ));
            }
            if p.iter().flatten().any(|v| !v.is_finite()) {
                return bad("polygon has a non-finite coordinate".into());
            }
        }
        InitShape::Mask(path) => {
            if path.as_os_str().is_empty() {
                return bad("mask path is empty".into());
            }
        }
        InitShape::Auto => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn evolve_may_be_left_out_only_with_auto() {
        let auto = "image = \"s.png\"\n[[structure]]\nname = \"lens\"\ninit = \"auto\"\n";
        assert_eq!(
            SegmentSpec::from_toml_str(auto).unwrap().structures[0].evolve,
            None
        );
        let drawn =
            "image = \"s.png\"\n[[structure]]\nname = \"lens\"\ninit = { circle = [10, 10, 5] }\n";
        let e = SegmentSpec::from_toml_str(drawn).unwrap_err().to_string();
        assert!(e.contains("evolve") && e.contains("is missing"), "{e}");
    }

    use super::*;

    const OK: &str = r#"
image = "slice.png"
px_per_mm = 20.0
[defaults]
mode = "production"
sigma_mm = 0.05
[[structure]]
name = "globe_outer"
init = { rect = [1.0, 2.0, 300.0, 400.0] }
evolve = "shrink"
[[structure]]
name = "iris"
init = [{ circle = [10.0, 10.0, 5.0] }, { polygon = [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]] }]
evolve = "grow"
channel = "saturation"
alpha = 2.0
"#;

    #[test]
    fn parses_a_full_spec() {
        let s = SegmentSpec::from_toml_str(OK).unwrap();
        assert_eq!(s.structures.len(), 2);
        assert_eq!(s.structures[1].init.as_slice().len(), 2);
        assert_eq!(
            s.structures[1].params.channel,
            Some(eyeforge_imageio::Channel::Saturation)
        );
        let merged = s.structures[1].params.or(&s.defaults);
        assert_eq!(merged.drlse.sigma_mm, Some(0.05));
        assert_eq!(merged.drlse.alpha, Some(2.0));
        let again = SegmentSpec::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(again, s);
        let snapping =
            SegmentSpec::from_toml_str(&OK.replace("alpha = 2.0", "snap = true")).unwrap();
        assert!(snapping.structures[1].snap && !snapping.structures[0].snap);
        assert!(snapping.to_toml_string().contains("snap = true"));
        let again = SegmentSpec::from_toml_str(&snapping.to_toml_string()).unwrap();
        assert_eq!(again, snapping);
    }

    #[test]
    fn snap_needs_a_proposed_structure_and_drawn_shapes() {
        let e = err(&OK
            .replace("name = \"iris\"", "name = \"pupil\"")
            .replace("alpha = 2.0", "snap = true"));
        assert!(
            e.contains("structure \"pupil\".snap") && e.contains("iris"),
            "{e}"
        );
        let e = err(&OK
            .replace("evolve = \"grow\"", "evolve = \"shrink\"")
            .replace("alpha = 2.0", "snap = true"));
        assert!(
            e.contains("structure \"iris\".snap") && e.contains("grow"),
            "{e}"
        );
        let e = err(&OK.replace(
            "alpha = 2.0",
            "snap = true\ninit = \"auto\"",
        ).replace("init = [{ circle = [10.0, 10.0, 5.0] }, { polygon = [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]] }]\n", ""));
        assert!(e.contains("structure \"iris\".snap"), "{e}");
    }

    fn err(text: &str) -> String {
        SegmentSpec::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_errors_naming_the_key() {
        let e = err(&OK.replace("evolve = \"shrink\"", "evolve = \"shrink\"\nbogus = 1"));
        assert!(e.contains("bogus"), "{e}");
        assert!(!e.contains('\n'));
        let e = err(&OK.replace("[defaults]", "[defaults]\nsgima = 1.0"));
        assert!(e.contains("sgima"), "{e}");
    }

    #[test]
    fn missing_fields_and_bad_values() {
        assert!(
            err("[[structure]]\nname='a'\ninit={circle=[1.0,1.0,1.0]}\nevolve='grow'")
                .contains("image")
        );
        // The structure is named as the spec spells it, quoted.
        let e = err(&OK.replace("evolve = \"grow\"", ""));
        assert!(e.contains("structure \"iris\".evolve: is missing"), "{e}");
        assert!(
            err(&OK.replace("evolve = \"grow\"", "evolve = \"sideways\"")).contains("sideways")
        );
        assert!(err(&OK.replace("alpha = 2.0", "alpha = -2.0")).contains("alpha"));
        assert!(err(&OK.replace("alpha = 2.0", "timestep = 5.0\nmu = 0.1")).contains("timestep*mu"));
        assert!(err(&OK.replace("px_per_mm = 20.0", "")).contains("px_per_mm"));
        assert!(
            err(&OK.replace("[1.0, 2.0, 300.0, 400.0]", "[10.0, 2.0, 3.0, 400.0]"))
                .contains("rect")
        );
        // A spec that names only its image is valid: its structures come from the automatic
        // initialisation (crate::init).
        assert!(SegmentSpec::from_toml_str("image = 'a.png'").is_ok());
        // Iteration counts that would run for days are typos.
        for (key, v) in [
            ("max_iterations", "4294967297"),
            ("refine_iterations", "1000001"),
            ("outer_iterations", "300000"), // × the default 5 inner iterations
        ] {
            let e = err(&OK.replace("alpha = 2.0", &format!("alpha = 2.0\n{key} = {v}")));
            assert!(e.contains(key) && e.contains("1000000"), "{e}");
        }
        SegmentSpec::from_toml_str(
            &OK.replace("alpha = 2.0", "alpha = 2.0\nmax_iterations = 1000000"),
        )
        .unwrap();
    }

    #[test]
    fn the_edge_refinement_zone_parses_and_bad_zones_are_named() {
        let text = OK.replace(
            "evolve = \"shrink\"",
            "evolve = \"shrink\"\nedge_refine_px = 1.0\nedge_refine_zone = \"sclera\"",
        );
        let s = SegmentSpec::from_toml_str(&text).unwrap();
        assert_eq!(
            s.structures[0].params.edge.edge_refine_zone,
            Some(EdgeRefineZone::Sclera)
        );
        assert_eq!(s.structures[1].params.edge.edge_refine_zone, None);
        let again = SegmentSpec::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(again, s);
        let cornea = SegmentSpec::from_toml_str(&text.replace("\"sclera\"", "\"cornea\"")).unwrap();
        assert_eq!(
            cornea.structures[0].params.edge.edge_refine_zone,
            Some(EdgeRefineZone::Cornea)
        );
        let e = err(&text.replace("\"sclera\"", "\"lens\""));
        assert!(
            e.contains("lens") && e.contains("sclera") && e.contains("cornea"),
            "{e}"
        );
        assert!(!e.contains('\n'));
    }

    #[test]
    fn the_edge_refinement_median_parses_and_bad_widths_are_named() {
        let text = OK.replace(
            "evolve = \"shrink\"",
            "evolve = \"shrink\"\nedge_refine_px = 1.0\nedge_refine_median = 30",
        );
        let s = SegmentSpec::from_toml_str(&text).unwrap();
        assert_eq!(s.structures[0].params.edge.edge_refine_median, Some(30));
        let again = SegmentSpec::from_toml_str(&s.to_toml_string()).unwrap();
        assert_eq!(again, s);
        let e = err(&text.replace("edge_refine_median = 30", "edge_refine_median = -1"));
        assert!(e.contains("line 7") && e.contains("-1"), "{e}");
        assert!(!e.contains('\n'));
    }

    #[test]
    fn contains_names_other_structures_of_one_level() {
        let with = |v: &str| {
            OK.replace(
                "evolve = \"shrink\"",
                &format!("evolve = \"shrink\"\ncontains = {v}"),
            )
        };
        let s = SegmentSpec::from_toml_str(&with("[\"iris\"]")).unwrap();
        assert_eq!(s.structures[0].contains, vec!["iris".to_string()]);
        assert_eq!(SegmentSpec::from_toml_str(&s.to_toml_string()).unwrap(), s);
        let e = err(&with("[\"lens\"]"));
        assert!(e.contains("contains") && e.contains("lens"), "{e}");
        assert!(err(&with("[\"globe_outer\"]")).contains("itself"));
        assert!(err(&with("[\"iris\", \"iris\"]")).contains("twice"));
        let nested = with("[\"iris\"]").replace(
            "channel = \"saturation\"",
            "channel = \"saturation\"\ncontains = [\"globe_outer\"]",
        );
        assert!(err(&nested).contains("one level"), "{}", err(&nested));
    }

    proptest::proptest! {
        #[test]
        fn parser_never_panics(text in "\\PC{0,300}") {
            let _ = SegmentSpec::from_toml_str(&text);
        }

        #[test]
        fn parser_never_panics_on_mutated_specs(pos in 0usize..OK.len(), byte in proptest::prelude::any::<u8>()) {
            let mut bytes = OK.as_bytes().to_vec();
            bytes[pos] = byte;
            if let Ok(text) = String::from_utf8(bytes) {
                let _ = SegmentSpec::from_toml_str(&text);
            }
        }
    }
}
