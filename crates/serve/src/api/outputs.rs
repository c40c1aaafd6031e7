//! What a session's model gives: measurements, surfaces (for the view and as files),
//! `model.json`, the report and meshes.

use super::*;

pub(super) async fn measurements(
    State(st): St,
    Path(id): Path<String>,
) -> ApiResult<Json<MeasurementTable>> {
    with(&st, &id, |s, _| {
        Ok(Json(MeasurementTable::of(&*need_model(s)?)))
    })
    .await
}

#[derive(Deserialize)]
pub(super) struct SurfaceQuery {
    format: Option<String>,
    max_edge_mm: Option<f64>,
    /// Comma-separated hashes (16 hex digits) of surfaces the client holds (format=bin).
    have: Option<String>,
}

/// Whether the request's `Accept-Encoding` takes gzip.
pub(super) fn takes_gzip(headers: &axum::http::HeaderMap) -> bool {
    headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|e| e.split(';').next().is_some_and(|n| n.trim() == "gzip"))
}

/// A binary surfaces reply of `body`, which is gzip-compressed when `gzip`.
pub(super) fn surfaces_response(body: Vec<u8>, gzip: bool) -> Response {
    let mut r = if gzip {
        (
            [
                (header::CONTENT_TYPE, "application/octet-stream"),
                (header::CONTENT_ENCODING, "gzip"),
            ],
            body,
        )
            .into_response()
    } else {
        ([(header::CONTENT_TYPE, "application/octet-stream")], body).into_response()
    };
    r.headers_mut()
        .insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    r
}

pub(super) async fn surfaces(
    State(st): St,
    Path(id): Path<String>,
    headers: axum::http::HeaderMap,
    q: Result<Query<SurfaceQuery>, QueryRejection>,
) -> ApiResult<Response> {
    let gzip = takes_gzip(&headers);
    let Query(q) = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let edge = q.max_edge_mm.unwrap_or(0.5);
    let format = q.format.unwrap_or_else(|| "bin".into());
    if format != "bin" && format != "json" {
        return Err(ApiError::bad(format!("format {format:?}: use bin or json")));
    }
    if !(edge.is_finite() && (0.05..=10.0).contains(&edge)) {
        return Err(ApiError::bad(format!(
            "max_edge_mm {edge}: use a value in [0.05, 10] mm"
        )));
    }
    let mut have = Vec::new();
    for h in q
        .have
        .iter()
        .flat_map(|h| h.split(','))
        .filter(|h| !h.is_empty())
    {
        match u64::from_str_radix(h, 16) {
            Ok(v) if h.len() == 16 && have.len() < 64 => have.push(v),
            _ => {
                return Err(ApiError::bad(format!(
                    "have {h:?}: give at most 64 comma-separated 16-digit hex hashes"
                )))
            }
        }
    }
    // At the view's resolution: the surfaces computed since the model was built.
    let use_view = format == "bin" && edge == crate::view::VIEW_EDGE_MM;
    let (model, view) = with(&st, &id, move |s, _| {
        let m = need_model(s)?;
        Ok((m, use_view.then(|| s.view_surfaces()).flatten()))
    })
    .await?;
    if let Some(cell) = view {
        return blocking(move || {
            let e = cell.wait().as_ref().map_err(Clone::clone)?;
            Ok(if gzip {
                surfaces_response(e.reply_gzip(&have), true)
            } else {
                surfaces_response(e.reply(&have), false)
            })
        })
        .await;
    }
    blocking(move || {
        let meshes = crate::view::checked_surfaces(&model, edge)?;
        if format == "json" {
            let surfaces = meshes
                .into_iter()
                .map(|(n, m)| SurfaceJson {
                    tissue: TissueName::from(n),
                    vertices: m
                        .vertices
                        .iter()
                        .map(|p| [p.x, p.y, p.z].map(|c| f64::from(c as f32)))
                        .collect(),
                    triangles: m.triangles,
                })
                .collect();
            return Ok(Json(SurfacesJson {
                units: "mm",
                surfaces,
            })
            .into_response());
        }
        let e = crate::view::EncodedSurfaces::new(&meshes);
        Ok(if gzip {
            surfaces_response(e.reply_gzip(&have), true)
        } else {
            surfaces_response(e.reply(&have), false)
        })
    })
    .await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EdgeQuery {
    max_edge_mm: Option<f64>,
}

/// `GET …/surfaces/{tissue}.{stl|obj|ply}`: one tissue's surface of revolution, the file
/// `eyeforge build` writes into `surfaces/` for the saved spec (same resolution, the session's
/// `[surfaces] max_edge_mm`, unless `?max_edge_mm=` is given; same writer).
pub(super) async fn surface_file(
    State(st): St,
    Path((id, file)): Path<(String, String)>,
    q: Result<Query<EdgeQuery>, QueryRejection>,
) -> ApiResult<Response> {
    let Query(q) = q.map_err(|e| ApiError::bad(e.body_text()))?;
    let (tissue, format) = match file.rsplit_once('.') {
        Some((t, "stl")) => (t.to_string(), SurfaceFormat::Stl),
        Some((t, "obj")) => (t.to_string(), SurfaceFormat::Obj),
        Some((t, "ply")) => (t.to_string(), SurfaceFormat::Ply),
        _ => {
            return Err(ApiError::bad(format!(
                "{file:?}: ask for TISSUE.stl, TISSUE.obj or TISSUE.ply"
            )))
        }
    };
    let (model, default_edge) = with(&st, &id, |s, _| {
        Ok((need_model(s)?, s.inputs().surfaces.max_edge_mm))
    })
    .await?;
    let edge = q.max_edge_mm.unwrap_or(default_edge);
    if !(edge.is_finite() && (0.05..=10.0).contains(&edge)) {
        return Err(ApiError::bad(format!(
            "max_edge_mm {edge}: use a value in [0.05, 10] mm"
        )));
    }
    if model.tissue(&tissue).is_none() {
        let names: Vec<&str> = model.tissues.iter().map(|t| t.name.as_str()).collect();
        return Err(ApiError::not_found(format!(
            "no tissue {tissue:?} in the model (it has {})",
            names.join(", ")
        )));
    }
    blocking(move || {
        let meshes = crate::view::checked_surfaces(&model, edge)?;
        let (_, mesh) = meshes
            .iter()
            .find(|(n, _)| *n == tissue)
            .ok_or_else(|| ApiError::internal(format!("no surface for {tissue}")))?;
        let mut buf = Vec::new();
        let written = match format {
            SurfaceFormat::Stl => mesh.write_stl_binary(&mut buf),
            SurfaceFormat::Obj => mesh.write_obj(&mut buf),
            SurfaceFormat::Ply => mesh.write_ply_binary(&mut buf),
        };
        written.map_err(|e| ApiError::internal(e.to_string()))?;
        let mime = match format {
            SurfaceFormat::Obj => "text/plain; charset=utf-8",
            _ => "application/octet-stream",
        };
        Ok(attachment(buf, mime, &file))
    })
    .await
}

pub(super) async fn model_json(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let m = with(&st, &id, |s, _| need_model(s)).await?;
    // As OutputDir::write_json writes model.json.
    let text = serde_json::to_string_pretty(&*m).map_err(|e| ApiError::internal(e.to_string()))?;
    Ok(attachment(
        text.into_bytes(),
        "application/json",
        "model.json",
    ))
}

pub(super) async fn report(State(st): St, Path(id): Path<String>) -> ApiResult<Response> {
    let html = with(&st, &id, |s, _| crate::report::report_html(s)).await?;
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response())
}

pub(super) async fn post_mesh(
    State(st): St,
    Path(id): Path<String>,
    req: Request,
) -> ApiResult<Json<MeshReply>> {
    let input: crate::mesh::MeshInput = optional_json(req).await?;
    let spec = input.spec()?;
    let model = with(&st, &id, |s, _| need_model(s)).await?;
    let _permit = st
        .mesh_permit
        .acquire()
        .await
        .map_err(|_| ApiError::internal("the mesher is shut down"))?;
    let m = model.clone();
    let art = Arc::new(blocking(move || crate::mesh::run(m, spec)).await?);
    let id2 = id.clone();
    with(&st, &id, move |s, _| {
        s.set_mesh(&model, art.clone())?;
        Ok(Json(art.reply(&id2)))
    })
    .await
}

pub(super) async fn get_mesh(State(st): St, Path(id): Path<String>) -> ApiResult<Json<MeshReply>> {
    let id2 = id.clone();
    with(&st, &id, move |s, _| {
        let m = s.mesh().ok_or_else(|| {
            ApiError::conflict("no mesh of the current model yet; POST …/mesh first")
        })?;
        Ok(Json(m.reply(&id2)))
    })
    .await
}

pub(super) async fn mesh_file(
    State(st): St,
    Path((id, file)): Path<(String, String)>,
) -> ApiResult<Response> {
    let (name, bytes) = with(&st, &id, move |s, _| {
        s.mesh()
            .ok_or_else(|| {
                ApiError::conflict("no mesh of the current model yet; POST …/mesh first")
            })?
            .file(&file)
    })
    .await?;
    Ok(attachment(bytes.to_vec(), crate::mesh::mime(&name), &name))
}
