//! Sessions as a resource: creating (from a file, an upload, a phantom, a schematic eye, a
//! saved spec or an autosave), listing, reading and deleting them, their image, their spec
//! (read, as files, and replaced whole) and saving them into the working directory.

use super::*;

pub(super) async fn files(State(st): St) -> ApiResult<Json<FileList>> {
    let st2 = st.clone();
    let list = blocking(move || Ok(st2.root.list(4, 500))).await?;
    let files = list
        .into_iter()
        .map(|(path, kind)| FileEntry { path, kind })
        .collect();
    Ok(Json(FileList { files }))
}

/// Body of `POST /api/sessions`.
#[derive(Debug, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
pub(super) enum NewSession {
    File {
        path: String,
    },
    Spec {
        path: String,
    },
    Phantom {
        #[serde(default = "one")]
        seed: u64,
        #[serde(default)]
        style: Style,
        #[serde(default = "twenty")]
        px_per_mm: f64,
        /// `rough` (the default) or, asked for by name, `oracle`.
        #[serde(default)]
        init: session::PhantomInit,
    },
    Schematic {
        eye: String,
        #[serde(default)]
        axial_length: Option<f64>,
    },
    /// An autosaved session, reopened under its own id (its address stays valid).
    Autosave {
        id: String,
    },
}

pub(super) fn one() -> u64 {
    1
}
pub(super) fn twenty() -> f64 {
    20.0
}

pub(super) async fn create_session(
    State(st): St,
    ApiJson(req): ApiJson<NewSession>,
) -> ApiResult<Response> {
    if let NewSession::Autosave { id } = req {
        return reopen_autosave(st, id).await;
    }
    let st2 = st.clone();
    let s = blocking(move || {
        let maxp = st2.opts.max_pixels;
        match req {
            NewSession::File { path } => {
                session::image_session(&st2.root, &path, st2.opts.max_upload_bytes as u64, maxp)
            }
            NewSession::Spec { path } => session::spec_session(&st2.root, &path, maxp),
            NewSession::Phantom {
                seed,
                style,
                px_per_mm,
                init,
            } => {
                let params = PhantomParams {
                    seed,
                    style,
                    px_per_mm,
                    ..PhantomParams::default()
                };
                session::phantom_session_with(&params, init, maxp)
            }
            NewSession::Schematic { eye, axial_length } => {
                let e: SchematicEye =
                    eye.parse()
                        .map_err(|e: eyeforge_pipeline::model::ModelError| {
                            ApiError::bad(e.to_string())
                        })?;
                session::schematic_session(e, axial_length)
            }
            NewSession::Autosave { .. } => unreachable!("handled above"),
        }
    })
    .await?;
    created(&st, s)
}

/// Reopens the autosave `id` under its own id; a session still in memory is answered as it is.
pub(super) async fn reopen_autosave(st: Arc<AppState>, id: String) -> ApiResult<Response> {
    if st.live(&id) {
        let summary = with(&st, &id, |s, _| Ok(SessionSummary::of(s))).await?;
        return Ok((StatusCode::OK, Json(Created { id, summary })).into_response());
    }
    let store = st.autosaves.clone().ok_or_else(|| {
        ApiError::not_found("this server does not autosave sessions (started with --no-autosave)")
    })?;
    let maxp = st.opts.max_pixels;
    let id2 = id.clone();
    let s = blocking(move || store.reopen(&id2, maxp)).await?;
    let summary = SessionSummary::of(&s);
    let id = st.insert_as(id, s)?;
    Ok((StatusCode::CREATED, Json(Created { id, summary })).into_response())
}

/// `GET /api/sessions`: the autosaved sessions, newest first, and whether each is in memory.
pub(super) async fn list_sessions(State(st): St) -> ApiResult<Json<SessionList>> {
    let st2 = st.clone();
    let list =
        blocking(move || Ok(st2.autosaves.as_ref().map(|a| a.list()).unwrap_or_default())).await?;
    let sessions = list
        .into_iter()
        .map(|meta| SessionRow {
            live: st.live(&meta.id),
            meta,
        })
        .collect();
    Ok(Json(SessionList {
        autosave: crate::autosave::DIR,
        sessions,
    }))
}

pub(super) fn created(st: &AppState, s: Session) -> ApiResult<Response> {
    let summary = SessionSummary::of(&s);
    let id = st.insert(s)?;
    Ok((StatusCode::CREATED, Json(Created { id, summary })).into_response())
}

#[derive(Deserialize)]
pub(super) struct UploadQuery {
    name: Option<String>,
}

pub(super) async fn upload(
    State(st): St,
    q: Result<Query<UploadQuery>, QueryRejection>,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let q = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let body = body.map_err(|e| {
        let status = e.status();
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                status,
                format!(
                    "upload is larger than the limit of {} bytes",
                    st.opts.max_upload_bytes
                ),
            )
        } else {
            ApiError::new(status, e.body_text())
        }
    })?;
    let name = q.0.name.unwrap_or_else(|| "upload.png".into());
    let name = sanitize_name(&name)?;
    let st2 = st.clone();
    let s = blocking(move || {
        if body.is_empty() {
            return Err(ApiError::bad(
                "the upload is empty; send the image file as the request body",
            ));
        }
        let img = ImageData::decode(&name, body.to_vec(), st2.opts.max_pixels)?;
        Ok(Session::new(Origin::Upload { name }, Some(img)))
    })
    .await?;
    created(&st, s)
}

/// A plain file name for an upload (no directories), with a known image extension.
pub(super) fn sanitize_name(name: &str) -> ApiResult<String> {
    let ok = !name.is_empty()
        && name.len() <= 128
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-".contains(c))
        && !name.starts_with('.');
    let ext = name.rsplit('.').next().unwrap_or("").to_ascii_lowercase();
    if !ok || !["png", "jpg", "jpeg", "tif", "tiff", "bmp", "webp"].contains(&ext.as_str()) {
        return Err(ApiError::bad(format!(
            "upload name {name:?}: use a plain file name (letters, digits, '.', '_', '-') ending in .png, .jpg, .tif, .bmp or .webp"
        )));
    }
    Ok(name.to_string())
}

pub(super) async fn session_state(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<SessionSummary>> {
    with(&st, &id, |s, _| Ok(Json(SessionSummary::of(s)))).await
}

pub(super) async fn delete_session(State(st): St, Path(id): Path<String>) -> ApiResult<StatusCode> {
    st.remove(&id)?;
    Ok(StatusCode::NO_CONTENT)
}

pub(super) async fn image(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let png = with(&st, &id, |s, _| {
        s.inputs()
            .image
            .as_ref()
            .map(|i| i.png.clone())
            .ok_or_else(|| ApiError::conflict("this session has no image"))
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "image/png")], png.to_vec()).into_response())
}

/// `GET …/channel/NAME`: the image as the segmentation sees it in one channel (`gray`, `r`,
/// `lab_b` …), a grey PNG of the same size, for the page's channel preview.
pub(super) async fn channel_image(
    State(st): St,
    Path((id, name)): Path<(String, String)>,
) -> ApiResult<Response> {
    let ch: Channel = name
        .parse()
        .map_err(|e: ParseChannelError| ApiError::not_found(e.to_string()))?;
    let image = with(&st, &id, |s, _| {
        s.inputs()
            .image
            .as_ref()
            .map(|i| i.image.clone())
            .ok_or_else(|| ApiError::conflict("this session has no image"))
    })
    .await?;
    let png = tokio::task::spawn_blocking(move || {
        let g = image.channel(ch);
        let v: Vec<u8> = g
            .as_slice()
            .iter()
            .map(|&x| x.clamp(0.0, 255.0).round() as u8)
            .collect();
        let mut out = Vec::new();
        eyeforge_pipeline::imageio::write_png_gray8(&mut out, image.width, image.height, &v)
            .map(|()| out)
            .map_err(|e| ApiError::internal(e.to_string()))
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))??;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}

pub(super) async fn spec(State(st): St, Path(id): Path<String>) -> ApiResult<Json<SpecReply>> {
    with(&st, &id, |s, _| {
        let inputs = s.inputs();
        let (segment, model_spec) = (inputs.segment.clone(), inputs.model_spec.clone());
        let (surfaces, features) = (inputs.surfaces.clone(), inputs.features.clone());
        Ok(Json(SpecReply {
            toml: s.spec_toml().ok(),
            segment,
            model_spec,
            surfaces,
            features,
            segmentation_revision: s.revision(),
        }))
    })
    .await
}

/// The body of `PUT …/spec`: the editable parts of what `GET …/spec` answers.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SpecInput {
    segment: Option<SegmentSpec>,
    model_spec: ModelSpec,
    #[serde(default)]
    features: Features,
    /// The segmentation to make current again (a revision `GET …/spec` named); absent or
    /// null: the current one stays.
    #[serde(default)]
    segmentation_revision: Option<u64>,
}

/// `PUT …/spec`: replaces structures, defaults, model spec and feature points at once (the
/// workbench's undo and redo) and answers as an edit does, with the session's summary.
pub(super) async fn put_spec(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(i): ApiJson<SpecInput>,
) -> ApiResult<Json<SpecEdit>> {
    for name in i
        .segment
        .iter()
        .flat_map(|s| s.structures.iter().map(|x| &x.name))
    {
        check_structure_name(name)?;
    }
    with(&st, &id, move |s, _| {
        let t0 = Instant::now();
        let before = s.revision();
        s.set_spec(i.segment, i.model_spec, i.features, i.segmentation_revision)?;
        let edit = EditReply::of(s, None, t0);
        let segmentation = if s.revision() != before {
            s.segmentation().map(|seg| SegmentationReply::of(seg))
        } else {
            None
        };
        Ok(Json(SpecEdit {
            edit,
            summary: SessionSummary::of(s),
            segmentation,
        }))
    })
    .await
}

pub(super) async fn spec_toml(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let t = with(&st, &id, |s, _| s.spec_toml()).await?;
    Ok(attachment(
        t.into_bytes(),
        "application/toml",
        session::SPEC_NAME,
    ))
}

pub(super) async fn features_json(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let t = with(&st, &id, |s, _| Ok(s.features_json())).await?;
    Ok(attachment(
        t.into_bytes(),
        "application/json",
        session::FEATURES_NAME,
    ))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SaveInput {
    dir: String,
    /// Replace an existing directory (the UI asks first); never one holding the session's
    /// own image or spec.
    #[serde(default)]
    overwrite: bool,
}

/// Saves the session's spec, features and image into a directory of the working directory:
/// a new one, or, with `overwrite`, an existing one (409 naming what it holds otherwise).
/// The files are written into a staging directory and renamed into place.
pub(super) async fn save(
    State(st): St,
    Path(id): Path<String>,
    ApiJson(inp): ApiJson<SaveInput>,
) -> ApiResult<Json<Saved>> {
    let st2 = st.clone();
    with(&st, &id, move |s, _| {
        let files = session::saved_files(s)?;
        let target = st2.root.dir_for_write(&inp.dir)?;
        if target.exists() && !target.is_dir() {
            return Err(ApiError::conflict(format!(
                "{}: exists and is not a directory; choose another name",
                inp.dir
            )));
        }
        let existing = existing_entries(&target);
        if !existing.is_empty() && !inp.overwrite {
            let shown: Vec<&str> = existing.iter().take(5).map(String::as_str).collect();
            let more = existing.len().saturating_sub(shown.len());
            return Err(ApiError::conflict(format!(
                "{}: exists and holds {}{}; save again with overwrite to replace it, or choose another name",
                inp.dir,
                shown.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() }
            )));
        }
        let mut rules = eyeforge_pipeline::output::OutputRules::new("serve save")
            .never_replace()
            .force(inp.overwrite)
            .confine_to(st2.root.dir());
        if let session::Origin::File { path } | session::Origin::Spec { path } = &s.origin() {
            rules.add_input(st2.root.dir().join(path));
        }
        // The working directory's own path stays out of replies (it says nothing to the page).
        let rel = |e: eyeforge_pipeline::Error| {
            let mut a = ApiError::from(e);
            a.message = session::root_relative(&st2.root, &a.message);
            a
        };
        let out = eyeforge_pipeline::output::OutputDir::create(&target, &rules).map_err(rel)?;
        for (name, bytes) in &files {
            out.write(name, bytes).map_err(rel)?;
        }
        out.commit().map_err(rel)?;
        let base = inp.dir.trim_end_matches('/');
        let spec = format!("{base}/{}", session::SPEC_NAME);
        // With the saved contours, `eyeforge build` gives this session's model, hand
        // corrections and structures segmented again alone included; without, it segments anew.
        let reproduce = if files.iter().any(|f| f.0 == session::CONTOURS_NAME) {
            format!(
                "eyeforge build {spec} --contours {base}/{} --out build",
                session::CONTOURS_NAME
            )
        } else {
            format!("eyeforge build {spec} --out build")
        };
        Ok(Json(Saved {
            dir: inp.dir,
            spec,
            files: files.into_iter().map(|f| f.0).collect(),
            replaced: existing,
            reproduce,
        }))
    })
    .await
}

/// The names in `dir` (none when it does not exist), sorted, eyeforge's manifest left out.
pub(super) fn existing_entries(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n != eyeforge_pipeline::output::MANIFEST)
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

#[cfg(test)]
mod tests {
    use super::sanitize_name;
    use proptest::prelude::*;

    #[test]
    fn upload_names() {
        assert_eq!(sanitize_name("slice_1.PNG").unwrap(), "slice_1.PNG");
        for bad in [
            "", "../a.png", "a/b.png", ".a.png", "a.gif", "a b.png", "a%2f.png",
        ] {
            assert!(sanitize_name(bad).is_err(), "{bad}");
        }
    }

    proptest! {
        /// An accepted upload name is a plain file name: it can never name a directory.
        #[test]
        fn accepted_names_are_plain(s in "[a-zA-Z0-9./%_ -]{0,20}") {
            if let Ok(n) = sanitize_name(&s) {
                prop_assert!(!n.contains('/') && !n.starts_with('.') && !n.contains('%'));
                prop_assert_eq!(std::path::Path::new(&n).components().count(), 1);
            }
        }
    }
}
