//! The segmentation parameters the workbench's form offers (`GET /api/parameters`): one table,
//! whose defaults are read from the library rather than written here, and which the tests tie
//! to [`Params`] and to the parameter table of `docs/spec.md`.

use eyeforge_pipeline::segment;
use eyeforge_pipeline::spec::Params;
use serde_json::{json, Value};

use crate::replies::ParameterRow;

/// Where a parameter's default comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefaultFrom {
    /// The key's value in [`segment::default_params`].
    Library,
    /// A value the segmentation takes when the key is absent though `default_params` leaves it
    /// unset ([`segment::plan`] resolves it; a test checks that it still does).
    Resolved(f64),
    /// None of its own: it follows from other parameters, or the feature is off without it.
    Derived,
}

/// One parameter of the form.
#[derive(Clone, Copy, Debug)]
pub struct ParamDoc {
    /// Its key in `[defaults]` and `[[structure]]` (a field of [`Params`]).
    pub key: &'static str,
    /// Its unit (`1` for none, empty for a name).
    pub unit: &'static str,
    /// Its default.
    pub default: DefaultFrom,
    /// One line for the form.
    pub doc: &'static str,
}

/// The parameters of the form, in its order.
pub const PARAMETERS: &[ParamDoc] = &[
    p(
        "sigma",
        "px",
        DefaultFrom::Library,
        "Gaussian pre-smoothing σ of the edge map",
    ),
    p(
        "sigma_mm",
        "mm",
        DefaultFrom::Derived,
        "σ in millimetres (needs px_per_mm); overrides sigma",
    ),
    p(
        "alpha",
        "1",
        DefaultFrom::Library,
        "balloon weight |α|; its sign comes from grow/shrink",
    ),
    p(
        "lambda",
        "1",
        DefaultFrom::Library,
        "weighted-length weight λ",
    ),
    p("timestep", "1", DefaultFrom::Library, "time step τ"),
    p(
        "mu",
        "1",
        DefaultFrom::Derived,
        "distance-regularization weight μ (default 0.2/τ)",
    ),
    p(
        "epsilon",
        "px",
        DefaultFrom::Library,
        "width ε of the smoothed Dirac function",
    ),
    p(
        "c0",
        "1",
        DefaultFrom::Library,
        "height of the initial binary step",
    ),
    p(
        "edge_contrast",
        "intensity",
        DefaultFrom::Resolved(1.0),
        "edge contrast k (the channel is divided by k)",
    ),
    p(
        "max_iterations",
        "iterations",
        DefaultFrom::Library,
        "iteration cap",
    ),
    p(
        "check_every",
        "iterations",
        DefaultFrom::Library,
        "convergence check period",
    ),
    p(
        "coarse_to_fine",
        "levels",
        DefaultFrom::Library,
        "coarse pyramid levels evolved first",
    ),
    p(
        "max_area_mm2",
        "mm²",
        DefaultFrom::Derived,
        "leak limit (needs px_per_mm)",
    ),
    p(
        "channel",
        "",
        DefaultFrom::Library,
        "image channel: gray, r, g, b, saturation, background_distance …",
    ),
];

const fn p(
    key: &'static str,
    unit: &'static str,
    default: DefaultFrom,
    doc: &'static str,
) -> ParamDoc {
    ParamDoc {
        key,
        unit,
        default,
        doc,
    }
}

impl ParamDoc {
    /// The default as the API shows it (`null` for [`DefaultFrom::Derived`]).
    pub fn default_value(&self) -> Value {
        match self.default {
            DefaultFrom::Library => library_defaults()
                .get(self.key)
                .cloned()
                .unwrap_or(Value::Null),
            DefaultFrom::Resolved(v) => Value::from(v),
            DefaultFrom::Derived => Value::Null,
        }
    }
}

/// [`segment::default_params`] as JSON, by key (unset keys absent).
fn library_defaults() -> serde_json::Map<String, Value> {
    match serde_json::to_value(segment::default_params()) {
        Ok(Value::Object(m)) => m,
        _ => serde_json::Map::new(),
    }
}

/// The form's parameters with their defaults and units: `[{key, unit, default, doc}, …]`.
pub fn parameter_docs() -> Vec<ParameterRow> {
    PARAMETERS
        .iter()
        .map(|p| ParameterRow {
            key: p.key,
            unit: p.unit,
            default: p.default_value(),
            doc: p.doc,
        })
        .collect()
}

/// Whether `key` names a field of [`Params`] (which refuses unknown keys), given a value of
/// its type.
pub fn is_params_key(key: &str, sample: &Value) -> bool {
    // A one-key object whose key is only known at run time: json! builds it directly.
    serde_json::from_value::<Params>(json!({ key: sample })).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parameter table of docs/spec.md: key cell → default cell.
    fn spec_md_rows() -> Vec<(Vec<String>, String)> {
        let text = include_str!("../../../docs/spec.md");
        let start = text
            .find("## Parameters")
            .expect("docs/spec.md has a Parameters section");
        text[start..]
            .lines()
            .skip_while(|l| !l.starts_with("| key"))
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                let keys = cells[1]
                    .split('/')
                    .map(|k| k.trim().trim_matches('`').to_string())
                    .collect();
                (keys, cells[2].to_string())
            })
            .collect()
    }

    #[test]
    fn every_key_is_a_params_field() {
        for p in PARAMETERS {
            // json! here and below: literal JSON values to probe and compare with.
            let sample = match p.default_value() {
                Value::Null => json!(1.0),
                v => v,
            };
            assert!(
                is_params_key(p.key, &sample),
                "{} is not a Params key",
                p.key
            );
        }
        assert!(!is_params_key("no_such_parameter", &json!(1.0)));
    }

    #[test]
    fn library_defaults_are_set() {
        for p in PARAMETERS
            .iter()
            .filter(|p| p.default == DefaultFrom::Library)
        {
            assert!(
                !p.default_value().is_null(),
                "{}: default_params leaves it unset; say where its default comes from",
                p.key
            );
        }
    }

    /// The defaults the library does not list are those the segmentation resolves.
    #[test]
    fn resolved_defaults_are_the_segmentations() {
        // A dark square on a light ground: an image with something to segment.
        let rgb: Vec<u8> = (0..32 * 32)
            .flat_map(|i| {
                let (x, y) = (i % 32, i / 32);
                let v = if (8..24).contains(&x) && (8..24).contains(&y) {
                    40
                } else {
                    220
                };
                [v, v, v]
            })
            .collect();
        let mut png = Vec::new();
        eyeforge_pipeline::imageio::write_png_rgb8(&mut png, 32, 32, &rgb).unwrap();
        let image = eyeforge_pipeline::imageio::decode(&png, &Default::default()).unwrap();
        let spec = eyeforge_pipeline::spec::SegmentSpec::from_toml_str(
            "image = \"x.png\"\n[[structure]]\nname = \"a\"\ninit = { rect = [12, 12, 20, 20] }\nevolve = \"grow\"\n",
        )
        .unwrap();
        let plan = segment::plan(
            &spec,
            std::path::Path::new("spec.toml"),
            std::path::Path::new("."),
            "x.png".into(),
            image,
        )
        .unwrap();
        let s = &plan.structures[0];
        let edge = PARAMETERS
            .iter()
            .find(|p| p.key == "edge_contrast")
            .unwrap();
        assert_eq!(edge.default, DefaultFrom::Resolved(s.edge_contrast));
        let channel = PARAMETERS.iter().find(|p| p.key == "channel").unwrap();
        assert_eq!(
            channel.default_value(),
            serde_json::to_value(s.channel).unwrap()
        );
    }

    /// docs/spec.md documents every key with the same default.
    #[test]
    fn spec_md_agrees() {
        let rows = spec_md_rows();
        assert!(rows.len() > 10, "docs/spec.md's parameter table not found");
        let mut undocumented = Vec::new();
        for p in PARAMETERS {
            let Some((keys, cell)) = rows.iter().find(|(k, _)| k.iter().any(|k| k == p.key)) else {
                undocumented.push(p.key);
                continue;
            };
            let first = keys[0] == p.key;
            match p.default_value() {
                Value::Number(n) if first => {
                    let given: f64 = cell
                        .split_whitespace()
                        .next()
                        .and_then(|t| t.parse().ok())
                        .unwrap_or_else(|| panic!("{}: docs/spec.md gives {cell:?}", p.key));
                    assert_eq!(
                        Some(given),
                        n.as_f64(),
                        "{}: docs/spec.md gives {cell:?}",
                        p.key
                    );
                }
                Value::String(s) if first => {
                    assert_eq!(cell, &format!("`\"{s}\"`"), "{}", p.key);
                }
                Value::Null => {
                    let numeric = cell
                        .split_whitespace()
                        .next()
                        .is_some_and(|t| t.parse::<f64>().is_ok());
                    assert!(
                        !first || !numeric,
                        "{}: docs/spec.md gives the default {cell:?}, the table none",
                        p.key
                    );
                }
                _ => {}
            }
        }
        assert!(
            undocumented.is_empty(),
            "not in docs/spec.md: {undocumented:?}"
        );
    }

    /// The reply is what the form reads: a row per parameter with its four fields.
    #[test]
    fn reply_rows() {
        let v = serde_json::to_value(parameter_docs()).unwrap();
        let rows = v.as_array().unwrap();
        assert_eq!(rows.len(), PARAMETERS.len());
        let sigma = rows.iter().find(|r| r["key"] == "sigma").unwrap();
        assert_eq!(sigma["default"], json!(1.5));
        assert_eq!(sigma["unit"], "px");
        let channel = rows.iter().find(|r| r["key"] == "channel").unwrap();
        assert_eq!(channel["default"], "gray");
        let edge = rows.iter().find(|r| r["key"] == "edge_contrast").unwrap();
        assert_eq!(edge["default"], json!(1.0));
        for r in rows {
            let mut keys: Vec<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
            keys.sort();
            assert_eq!(keys, ["default", "doc", "key", "unit"]);
        }
    }
}
