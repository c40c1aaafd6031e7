//! The session's report: the build's `report.html`, made by the pipeline's own writer.

use eyeforge_pipeline::build::{write_model_outputs, ReportContext, SurfaceSpec};
use eyeforge_pipeline::figures::ImageView;
use eyeforge_pipeline::output::{OutputDir, OutputRules};

use crate::error::{ApiError, ApiResult};
use crate::session::Session;

/// `report.html` of the session's model, written by
/// [`eyeforge_pipeline::build::write_model_outputs`] into a temporary directory (without
/// surface files) and read back.
///
/// # Errors
/// 409 without a model; 500 when the temporary files cannot be written.
pub fn report_html(s: &Session) -> ApiResult<String> {
    let model = s
        .model()
        .ok_or_else(|| ApiError::conflict("no model yet: segment the image first"))?;
    let tmp =
        tempfile::tempdir().map_err(|e| ApiError::internal(format!("temporary directory: {e}")))?;
    let out = OutputDir::create(&tmp.path().join("report"), &OutputRules::new("report"))?;
    let surfaces = SurfaceSpec {
        formats: Vec::new(),
        ..s.inputs().surfaces.clone()
    };
    let rgb = s.inputs().image.as_ref().map(|i| i.image.to_rgb8());
    let image = match (&s.inputs().image, &rgb, s.segmentation()) {
        (Some(i), Some(rgb), Some(seg)) => Some((
            ImageView {
                rgb,
                width: i.image.width,
                height: i.image.height,
            },
            &**seg,
        )),
        _ => None,
    };
    let title = match &s.inputs().image {
        Some(i) => format!("eyeforge workbench: {}", i.name),
        None => format!("eyeforge workbench: {}", model.source),
    };
    write_model_outputs(
        &out,
        "",
        model,
        &surfaces,
        &ReportContext {
            title,
            image,
            truth: None,
        },
    )?;
    let html = std::fs::read_to_string(out.path().join("report.html"))
        .map_err(|e| ApiError::internal(format!("report.html: {e}")))?;
    Ok(html)
}
