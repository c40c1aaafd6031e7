//! Sessions made from a phantom, an image file, a schematic eye or a saved spec, and the
//! files a session is saved as.

use super::*;

/// A phantom's session from the rough spec `eyeforge phantom` writes ([`phantom_session_with`]).
pub fn phantom_session(params: &PhantomParams, max_pixels: u64) -> ApiResult<Session> {
    phantom_session_with(params, PhantomInit::Rough, max_pixels)
}

/// The phantom's build spec parts: its segmentation spec as `init` says (the rough shapes, or
/// the oracle only when asked) and the demo's model spec.
pub fn phantom_session_with(
    params: &PhantomParams,
    init: PhantomInit,
    max_pixels: u64,
) -> ApiResult<Session> {
    let ph = eyeforge_pipeline::phantom::generate(params)?;
    let name = eyeforge_pipeline::phantom::slice_file_name(params);
    let mut png = Vec::new();
    eyeforge_pipeline::imageio::write_png_rgb8(&mut png, ph.width, ph.height, &ph.rgb)
        .map_err(|e| ApiError::internal(e.to_string()))?;
    let img = ImageData::decode(name, png, max_pixels)?;
    let mut s = Session::new(
        Origin::Phantom {
            seed: params.seed,
            style: params.style,
            px_per_mm: params.px_per_mm,
            init,
        },
        Some(img),
    );
    s.inputs.segment = Some(eyeforge_pipeline::phantom::spec_with(&ph, init.mode())?);
    s.inputs.model_spec = eyeforge_pipeline::demo::phantom_model_spec(&ph.truth);
    s.canonicalize()?;
    Ok(s)
}

/// A session of an image file of the working directory (`rel`), of at most `max_bytes`.
pub fn image_session(
    root: &crate::paths::Root,
    rel: &str,
    max_bytes: u64,
    max_pixels: u64,
) -> ApiResult<Session> {
    let (p, bytes) = root.read(rel, max_bytes)?;
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "slice.png".into());
    let img = ImageData::decode(&name, bytes, max_pixels).map_err(|e| e.prefixed(rel))?;
    Ok(Session::new(
        Origin::File {
            path: rel.to_string(),
        },
        Some(img),
    ))
}

/// A session of a schematic eye: a model and no image.
pub fn schematic_session(eye: SchematicEye, axial_length: Option<f64>) -> ApiResult<Session> {
    let m = eyeforge_pipeline::build::schematic_model(eye, axial_length)?;
    let mut s = Session::new(Origin::Schematic { eye, axial_length }, None);
    s.set_model(m);
    Ok(s)
}

/// Which `contours.json` beside a spec a reopened session takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contours {
    /// Only one at least as new as the spec (a spec edited since was not segmented): a
    /// session saved by the user, whose spec may have been edited by hand.
    IfNewer,
    /// The one there (matching the image and the structures): an autosave, which the server
    /// alone writes, the segmentation as the session had it.
    Always,
}

/// A session reopened from a saved build spec (`spec.toml` + `features.json` + image).
pub fn spec_session(root: &crate::paths::Root, rel: &str, max_pixels: u64) -> ApiResult<Session> {
    spec_session_with(root, rel, max_pixels, Contours::IfNewer)
}

/// [`spec_session`], taking the saved segmentation as `contours` says.
pub fn spec_session_with(
    root: &crate::paths::Root,
    rel: &str,
    max_pixels: u64,
    contours: Contours,
) -> ApiResult<Session> {
    // Text inputs are small; an image may be as large as an upload.
    const MAX_TEXT: u64 = 16 << 20;
    const MAX_IMAGE: u64 = 1 << 30;
    let (path, bytes) = root.read(rel, MAX_TEXT)?;
    let text =
        String::from_utf8(bytes).map_err(|_| ApiError::bad(format!("{rel}: is not UTF-8 text")))?;
    let spec = BuildSpec::from_toml_str(&text)
        .map_err(|e| ApiError::unprocessable(format!("{rel}: {e}")))?;
    let base = path.parent().unwrap_or(root.dir()).to_path_buf();
    let features = match &spec.features {
        Some(f) => {
            let name = f.to_string_lossy();
            let (fp, bytes) = root.read_from(&base, &name, MAX_TEXT)?;
            let text = String::from_utf8_lossy(&bytes);
            let feats = eyeforge_pipeline::build::parse_features(&fp, &text)
                .map_err(|e| ApiError::unprocessable(root_relative(root, &e.to_string())))?;
            canonical_features(&feats)?
        }
        None => Features::default(),
    };
    let image_name = spec.segment.image.to_string_lossy().into_owned();
    let (ip, bytes) = root.read_from(&base, &image_name, MAX_IMAGE)?;
    let file_name = ip
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or(image_name);
    let img = ImageData::decode(
        &file_name,
        bytes,
        spec.segment
            .max_pixels
            .unwrap_or(max_pixels)
            .min(max_pixels),
    )?;
    let mut s = Session::new(
        Origin::Spec {
            path: rel.to_string(),
        },
        Some(img),
    );
    let mut seg = spec.segment;
    seg.image = file_name.into();
    if seg.structures.iter().any(|st| {
        st.init
            .as_slice()
            .iter()
            .any(|i| matches!(i, InitShape::Mask(_)))
    }) {
        return Err(ApiError::unprocessable(format!(
            "{rel}: mask init shapes are not supported by the workbench"
        )));
    }
    s.inputs.segment = Some(seg);
    s.inputs.model_spec = spec.model;
    s.inputs.surfaces = spec.surfaces;
    s.inputs.features = features;
    s.canonicalize()?;
    if let Some(seg) = saved_segmentation(root, &base, &path, &s, contours) {
        s.set_segmentation(seg);
    }
    Ok(s)
}

/// The segmentation saved beside a session's spec, when it is that spec's: written with it or
/// after it (a spec edited since was not segmented), of the same image size and structures.
fn saved_segmentation(
    root: &crate::paths::Root,
    base: &std::path::Path,
    spec_path: &std::path::Path,
    s: &Session,
    contours: Contours,
) -> Option<Segmentation> {
    let (path, bytes) = root.read_from(base, CONTOURS_NAME, 256 << 20).ok()?;
    let modified = |p: &std::path::Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if contours == Contours::IfNewer && modified(&path)? < modified(spec_path)? {
        return None;
    }
    let seg: Segmentation = serde_json::from_slice(&bytes).ok()?;
    let img = s.need_image().ok()?;
    let spec_names: std::collections::BTreeSet<&str> = s
        .inputs
        .segment
        .as_ref()?
        .structures
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    let seg_names: std::collections::BTreeSet<&str> =
        seg.structures.iter().map(|t| t.name.as_str()).collect();
    ((seg.width, seg.height) == (img.image.width, img.image.height) && spec_names == seg_names)
        .then_some(seg)
}

pub(crate) fn root_relative(root: &crate::paths::Root, msg: &str) -> String {
    let d = format!("{}/", root.dir().display());
    msg.replace(&d, "")
}

/// The session's files as `save` writes them: `(name, bytes)`.
pub fn saved_files(s: &Session) -> ApiResult<Vec<(String, Arc<Vec<u8>>)>> {
    let img = s.need_image()?;
    let spec = s.spec_toml()?;
    BuildSpec::from_toml_str(&spec).map_err(|e| {
        ApiError::conflict(format!("the session is not a complete build spec yet: {e}"))
    })?;
    Ok(vec![
        (SPEC_NAME.to_string(), Arc::new(spec.into_bytes())),
        (
            FEATURES_NAME.to_string(),
            Arc::new(s.features_json().into_bytes()),
        ),
        (img.name.clone(), img.bytes.clone()),
    ]
    .into_iter()
    .chain(s.history.current.as_ref().map(|seg| {
        let json = serde_json::to_vec_pretty(seg.as_ref()).unwrap_or_default();
        (CONTOURS_NAME.to_string(), Arc::new(json))
    }))
    .collect())
}
