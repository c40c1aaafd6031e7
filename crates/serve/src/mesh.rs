//! Meshing the session's model in the workbench: the same library calls as `eyeforge mesh`
//! ([`eyeforge_pipeline::mesh::mesh_model`] and
//! [`eyeforge_pipeline::mesh::write_mesh_files`]), the files kept in memory for download.
//!
//! The workbench caps the element count ([`MAX_ELEMENTS`]) so that one request cannot hold
//! gigabytes of mesh files in the server; `eyeforge mesh` on the command line has no such cap.

use std::path::Path;
use std::sync::Arc;

use eyeforge_pipeline::mesh::MeshError;
use eyeforge_pipeline::mesh::QualityReport;
use eyeforge_pipeline::mesh::{mesh_model, write_mesh_files, MeshFormat, MeshSpec};
use eyeforge_pipeline::model::Model;
use eyeforge_pipeline::output::{OutputDir, OutputRules};
use serde::Deserialize;

use crate::error::{ApiError, ApiResult};
use crate::replies::{MeshFile, MeshReply};

/// Most elements of a workbench mesh (the default limit and the largest one a request may ask).
pub const MAX_ELEMENTS: usize = 1_000_000;

/// Name of the model the report refers to.
const MODEL_NAME: &str = "model.json";

/// Body of `POST /api/sessions/{id}/mesh`; absent fields take `eyeforge mesh`'s defaults.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshInput {
    /// Global element size, mm (default 0.5).
    pub size: Option<f64>,
    /// Element order, 1 or 2 (default 1).
    pub order: Option<usize>,
    /// 2 (axisymmetric section) or 3 (revolved; default).
    pub dim: Option<usize>,
    /// 3D element kind: `tet` (default) or `wedge`.
    pub elements: Option<String>,
    /// Element limit (default and at most [`MAX_ELEMENTS`]).
    pub max_elements: Option<usize>,
    /// Revolved angle, degrees (3D; default 360).
    pub sector_deg: Option<f64>,
    /// Angular segments of the revolution (3D; default from the size at the largest radius).
    pub segments: Option<usize>,
    /// Formats to write (default: all that apply to `dim`).
    pub formats: Option<Vec<MeshFormat>>,
}

/// The library's option messages name command-line flags (`--size: …`); the workbench's
/// fields have the same names without the dashes.
fn field_message(m: &str) -> String {
    m.replace("--", "")
}

impl MeshInput {
    /// The mesh options, validated by the library.
    ///
    /// # Errors
    /// 400 naming the field.
    pub fn spec(&self) -> ApiResult<MeshSpec> {
        let d = MeshSpec::default();
        let size = self.size.unwrap_or(d.size);
        if !(size.is_finite() && size > 0.0) {
            return Err(ApiError::bad(format!(
                "size {size}: must be a finite element size > 0 mm"
            )));
        }
        let dim = self.dim.unwrap_or(d.dim);
        if dim != 2 && dim != 3 {
            return Err(ApiError::bad(format!(
                "dim {dim}: use 2 (axisymmetric section) or 3 (revolved solid)"
            )));
        }
        let order = self.order.unwrap_or(d.order);
        if order != 1 && order != 2 {
            return Err(ApiError::bad(format!(
                "order {order}: use 1 (linear) or 2 (quadratic elements)"
            )));
        }
        let wedges = match self.elements.as_deref() {
            None | Some("tet") => false,
            Some("wedge") => true,
            Some(o) => {
                return Err(ApiError::bad(format!(
                    "elements {o:?}: use \"tet\" or \"wedge\""
                )))
            }
        };
        let max_elements = self.max_elements.unwrap_or(MAX_ELEMENTS);
        if max_elements == 0 || max_elements > MAX_ELEMENTS {
            return Err(ApiError::bad(format!(
                "max_elements {max_elements}: the workbench meshes at most {MAX_ELEMENTS} elements; use eyeforge mesh on the command line for larger meshes"
            )));
        }
        let spec = MeshSpec {
            size,
            order,
            dim,
            wedges,
            sector_deg: self.sector_deg.unwrap_or(d.sector_deg),
            segments: self.segments,
            formats: self.formats.clone(),
            max_elements,
            ..MeshSpec::default()
        };
        spec.validate()
            .map_err(|e| ApiError::bad(field_message(&e.to_string())))?;
        Ok(spec)
    }
}

/// A mesh of the session's model: its options, quality report and files.
#[derive(Debug)]
pub struct MeshArtifacts {
    /// The model that was meshed (the session drops the mesh when its model changes).
    pub model: Arc<Model>,
    /// The options.
    pub spec: MeshSpec,
    /// Per-tissue quality, against the model's volumes.
    pub report: QualityReport,
    /// Seconds of the 2D mesh.
    pub seconds_2d: f64,
    /// Seconds of the revolution (0 in 2D).
    pub seconds_3d: f64,
    /// The mesher's warnings.
    pub warnings: Vec<String>,
    /// The files as `eyeforge mesh` writes them: `mesh.msh`, `mesh.vtu`, … and `quality.json`.
    pub files: Vec<(String, Arc<Vec<u8>>)>,
}

fn mesh_error(e: MeshError) -> ApiError {
    match e {
        MeshError::TooLarge { estimate, limit } => ApiError::bad(format!(
            "the mesh would have about {estimate} elements, more than the limit of {limit}; use a larger size (the workbench meshes at most {MAX_ELEMENTS} elements)"
        )),
        MeshError::TooFine { at_least, limit } => ApiError::bad(format!(
            "the mesh would have at least {at_least:.3e} elements, more than the limit of {limit}; use a larger size (the workbench meshes at most {MAX_ELEMENTS} elements)"
        )),
        MeshError::Internal(m) => ApiError::internal(format!("internal meshing error: {m}")),
        other => ApiError::unprocessable(format!("mesh: {}", field_message(&other.to_string()))),
    }
}

/// Meshes `model` with `spec` and writes its files (in a temporary directory, read back into
/// memory).
///
/// # Errors
/// 400 too many elements; 422 a model the mesher rejects; 500 I/O.
pub fn run(model: Arc<Model>, spec: MeshSpec) -> ApiResult<MeshArtifacts> {
    let result = mesh_model(&model, &spec).map_err(mesh_error)?;
    let tmp = tempfile::tempdir()
        .map_err(|e| ApiError::internal(format!("cannot create a temporary directory: {e}")))?;
    let out = OutputDir::create(&tmp.path().join("mesh"), &OutputRules::new("mesh"))?;
    let names = write_mesh_files(&out, "", &model, Path::new(MODEL_NAME), &spec, &result)?;
    let dir = out.commit()?;
    let mut files = Vec::with_capacity(names.len());
    for n in names {
        let bytes = std::fs::read(dir.join(&n))
            .map_err(|e| ApiError::internal(format!("{n}: cannot read it back: {e}")))?;
        files.push((n, Arc::new(bytes)));
    }
    Ok(MeshArtifacts {
        model,
        spec,
        warnings: result.mesh.warnings.clone(),
        report: result.report,
        seconds_2d: result.seconds_2d,
        seconds_3d: result.seconds_3d,
        files,
    })
}

impl MeshArtifacts {
    /// The API's view: options, report (and its text table), files with their download URLs.
    pub fn reply(&self, session_id: &str) -> MeshReply {
        let files = self
            .files
            .iter()
            .map(|(n, b)| MeshFile {
                name: n.clone(),
                bytes: b.len(),
                url: format!("/api/sessions/{session_id}/mesh/{n}"),
            })
            .collect();
        MeshReply {
            spec: self.spec.clone(),
            report: self.report.clone(),
            table: self.report.table(),
            seconds_2d: self.seconds_2d,
            seconds_3d: self.seconds_3d,
            warnings: self.warnings.clone(),
            files,
        }
    }

    /// One file by name.
    ///
    /// # Errors
    /// 404 naming the files there are.
    pub fn file(&self, name: &str) -> ApiResult<(String, Arc<Vec<u8>>)> {
        self.files
            .iter()
            .find(|(n, _)| n == name)
            .cloned()
            .ok_or_else(|| {
                let names: Vec<&str> = self.files.iter().map(|f| f.0.as_str()).collect();
                ApiError::not_found(format!(
                    "no mesh file {:?}; this mesh has {}",
                    name.chars().take(64).collect::<String>(),
                    names.join(", ")
                ))
            })
    }
}

/// MIME type of a mesh file.
pub fn mime(name: &str) -> &'static str {
    match name.rsplit('.').next() {
        Some("json") => "application/json",
        Some("vtu") | Some("feb") => "application/xml",
        _ => "text/plain; charset=utf-8",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_options_are_one_line_errors_naming_the_field() {
        let bad = |i: MeshInput, want: &str| {
            let e = i.spec().unwrap_err();
            assert_eq!(e.status, axum::http::StatusCode::BAD_REQUEST);
            assert!(e.message.contains(want), "{}", e.message);
            assert!(!e.message.contains("--"), "{}", e.message);
        };
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            bad(
                MeshInput {
                    size: Some(s),
                    ..Default::default()
                },
                "size",
            );
        }
        bad(
            MeshInput {
                dim: Some(4),
                ..Default::default()
            },
            "dim 4",
        );
        bad(
            MeshInput {
                order: Some(3),
                ..Default::default()
            },
            "order 3",
        );
        bad(
            MeshInput {
                elements: Some("hex".into()),
                ..Default::default()
            },
            "elements",
        );
        bad(
            MeshInput {
                max_elements: Some(MAX_ELEMENTS + 1),
                ..Default::default()
            },
            "max_elements",
        );
        bad(
            MeshInput {
                segments: Some(2),
                ..Default::default()
            },
            "segments",
        );
        bad(
            MeshInput {
                dim: Some(2),
                formats: Some(vec![MeshFormat::Feb]),
                ..Default::default()
            },
            "feb",
        );
        let s = MeshInput {
            size: Some(1.0),
            dim: Some(2),
            ..Default::default()
        }
        .spec()
        .unwrap();
        assert_eq!((s.size, s.dim, s.max_elements), (1.0, 2, MAX_ELEMENTS));
    }
}
