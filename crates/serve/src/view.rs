//! The 3D view's surfaces: the model's surfaces of revolution ([`Model::surfaces`]) encoded
//! for the browser, per tissue with a hash, so that a reply can leave out the tissues the
//! browser already holds.
//!
//! The session computes them once per model, on the first request ([`ViewSurfaces::spawn`]),
//! and keeps them: every later request for that model (a reload, a second tab) is answered
//! from the encoded tissues. A new model's view takes from the view before it the tissues whose
//! profiles did not change ([`SurfaceInput`]), so a feature-point edit revolves only the
//! tissues it moved. (Starting them eagerly after each rebuild was measured too: in
//! the browser test it made no difference beyond the noise, because the browser asks for the
//! surfaces as soon as the edit's reply arrives.)

use std::sync::{Arc, OnceLock};

use eyeforge_pipeline::geometry::TriMesh;
use eyeforge_pipeline::model::{Model, SurfaceInput};
use rayon::prelude::*;

use crate::error::ApiError;

/// Longest surface edge of the 3D view, mm (what the workbench asks for).
pub const VIEW_EDGE_MM: f64 = 0.5;

/// Most triangles a surfaces request may make.
pub const MAX_VIEW_TRIANGLES: f64 = 4.0e6;

/// Marks a surface of the reply that the client already holds.
pub const SAME_SURFACE: u32 = u32::MAX;

/// Surfaces encoded per tissue: name, hash of the data, and the data: `u32 V`, `u32 T`, the
/// positions' box (`f32` minimum x, y, z and step x, y, z), `3V` u16 positions on it
/// (`min + q · step`, about 0.4 µm on an eye), each coordinate as its difference from the
/// previous vertex's (mod 2¹⁶; the first from 0), zeros to 4 bytes, then `3T` i32
/// differences of the triangle indices (each index minus the one before; the first from 0),
/// little endian. Neighbouring vertices of a surface of revolution are close, so the
/// differences are small and compress well.
#[derive(Clone, Debug)]
pub struct EncodedSurfaces {
    tissues: Vec<(String, u64, Vec<u8>)>,
    /// What each tissue was revolved from, when known ([`compute`]).
    inputs: Vec<Option<SurfaceInput>>,
}

/// The steps of a u16 position grid.
const GRID: f64 = 65535.0;

/// One tissue's encoded surface ([`EncodedSurfaces`]): its data and their hash.
fn encode(name: &str, m: &TriMesh) -> (String, u64, Vec<u8>) {
    let (v, t) = (m.vertices.len(), m.triangles.len());
    let mut data = Vec::with_capacity(32 + 6 * v + 4 + 12 * t);
    data.extend_from_slice(&(v as u32).to_le_bytes());
    data.extend_from_slice(&(t as u32).to_le_bytes());
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &m.vertices {
        for (k, x) in [p.x, p.y, p.z].into_iter().enumerate() {
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    let lo = lo.map(|x| if x.is_finite() { x as f32 } else { 0.0 });
    let step: [f32; 3] = std::array::from_fn(|k| {
        let d = (hi[k] - f64::from(lo[k])) / GRID;
        if d.is_finite() && d > 0.0 {
            d as f32
        } else {
            1.0
        }
    });
    for x in lo.iter().chain(&step) {
        data.extend_from_slice(&x.to_le_bytes());
    }
    let mut last = [0u16; 3];
    for p in &m.vertices {
        for (k, x) in [p.x, p.y, p.z].into_iter().enumerate() {
            let q = ((x - f64::from(lo[k])) / f64::from(step[k])).round();
            let q = q.clamp(0.0, GRID) as u16;
            data.extend_from_slice(&q.wrapping_sub(last[k]).to_le_bytes());
            last[k] = q;
        }
    }
    while data.len() % 4 != 0 {
        data.push(0);
    }
    let mut prev = 0i64;
    for tri in &m.triangles {
        for &i in tri {
            let d = i64::from(i) - prev;
            data.extend_from_slice(&(d as i32).to_le_bytes());
            prev = i64::from(i);
        }
    }
    (name.to_string(), hash_words(&data), data)
}

impl EncodedSurfaces {
    /// Encodes `meshes`.
    pub fn new(meshes: &[(String, TriMesh)]) -> Self {
        Self {
            tissues: meshes.iter().map(|(name, m)| encode(name, m)).collect(),
            inputs: vec![None; meshes.len()],
        }
    }

    /// The encoded surface of the tissue revolved from `input`, when it is one of these.
    fn of_input(&self, input: &SurfaceInput) -> Option<&(String, u64, Vec<u8>)> {
        self.inputs
            .iter()
            .position(|i| i.as_ref() == Some(input))
            .map(|k| &self.tissues[k])
    }

    /// The binary reply (little endian): `"EFS3"`, u32 tissue count; per tissue: u32 name
    /// length, the name (UTF-8) padded with zeros to 4 bytes, u64 hash of its data, then the
    /// data ([`EncodedSurfaces`]); or, when the hash is one of `have` (the client holds that
    /// surface already), `V = T =` [`SAME_SURFACE`] and nothing more. After a feature-point
    /// edit only the tissues it changed are sent.
    pub fn reply(&self, have: &[u64]) -> Vec<u8> {
        let size: usize = self
            .tissues
            .iter()
            .map(|(n, _, d)| 16 + n.len() + d.len())
            .sum();
        let mut out = Vec::with_capacity(8 + size);
        out.extend_from_slice(b"EFS3");
        out.extend_from_slice(&(self.tissues.len() as u32).to_le_bytes());
        for (name, hash, data) in &self.tissues {
            let nb = name.as_bytes();
            out.extend_from_slice(&(nb.len() as u32).to_le_bytes());
            out.extend_from_slice(nb);
            while out.len() % 4 != 0 {
                out.push(0);
            }
            out.extend_from_slice(&hash.to_le_bytes());
            if have.contains(hash) {
                out.extend_from_slice(&SAME_SURFACE.to_le_bytes());
                out.extend_from_slice(&SAME_SURFACE.to_le_bytes());
            } else {
                out.extend_from_slice(data);
            }
        }
        out
    }
}

/// `body` gzip-compressed (fastest level: the reply is on loopback, and its time is what the
/// edit waits for).
pub fn gzip(body: &[u8]) -> std::io::Result<Vec<u8>> {
    use std::io::Write;
    let mut z = flate2::write::GzEncoder::new(
        Vec::with_capacity(body.len() / 4),
        flate2::Compression::fast(),
    );
    z.write_all(body)?;
    z.finish()
}

/// The reply of [`EncodedSurfaces::reply`] for `meshes`.
pub fn surfaces_binary(meshes: &[(String, TriMesh)], have: &[u64]) -> Vec<u8> {
    EncodedSurfaces::new(meshes).reply(have)
}

/// A 64-bit hash of `b` (FNV-1a on 8-byte words, then a final avalanche): each step is a
/// bijection of the state, so two inputs of the same length that differ in one word never
/// collide; it tells a client whether the surface it holds is still current, nothing more.
fn hash_words(b: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ b.len() as u64;
    let mut words = b.chunks_exact(8);
    for w in &mut words {
        let w: [u8; 8] = w.try_into().expect("chunks of 8");
        h = (h ^ u64::from_le_bytes(w)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    for &x in words.remainder() {
        h = (h ^ u64::from(x)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^ (h >> 33)
}

/// The view surfaces of one model ([`VIEW_EDGE_MM`]), computed on their own thread.
#[derive(Debug)]
pub struct ViewSurfaces {
    model: Arc<Model>,
    cell: Arc<OnceLock<Result<EncodedSurfaces, ApiError>>>,
}

impl ViewSurfaces {
    /// Starts computing the view surfaces of `model`, taking from `previous` (the view of an
    /// earlier model, when it is done) the tissues whose profiles did not change.
    pub fn spawn(model: Arc<Model>, previous: Option<&ViewSurfaces>) -> Self {
        let cell = Arc::new(OnceLock::new());
        let earlier = previous.map(|p| p.cell.clone());
        let (m, c) = (model.clone(), cell.clone());
        let run = move || {
            let done = earlier
                .as_ref()
                .and_then(|e| e.get())
                .and_then(|r| r.as_ref().ok());
            let r =
                std::panic::catch_unwind(|| compute(&m, VIEW_EDGE_MM, done)).unwrap_or_else(|_| {
                    Err(ApiError::internal(
                        "internal error while revolving the surfaces",
                    ))
                });
            let _ = c.set(r);
        };
        if let Err(e) = std::thread::Builder::new()
            .name("view-surfaces".into())
            .spawn(run)
        {
            let _ = cell.set(Err(ApiError::internal(format!(
                "could not start revolving the surfaces: {e}"
            ))));
        }
        Self { model, cell }
    }

    /// Whether these are the surfaces of `model` (the same `Arc`).
    pub fn is_of(&self, model: &Arc<Model>) -> bool {
        Arc::ptr_eq(&self.model, model)
    }

    /// A handle to wait on from another thread.
    pub fn handle(&self) -> Arc<OnceLock<Result<EncodedSurfaces, ApiError>>> {
        self.cell.clone()
    }
}

/// The surfaces of revolution of `model` at `edge` mm ([`Model::surfaces`]), refused beyond
/// [`MAX_VIEW_TRIANGLES`].
///
/// # Errors
/// 400 too many triangles, 422 a surface the model cannot revolve.
pub fn checked_surfaces(model: &Model, edge: f64) -> Result<Vec<(String, TriMesh)>, ApiError> {
    check_triangles(model, edge)?;
    model
        .surfaces(edge)
        .map_err(|e| ApiError::unprocessable(e.to_string()))
}

/// 400 when the surfaces of `model` at `edge` mm would have more than [`MAX_VIEW_TRIANGLES`].
fn check_triangles(model: &Model, edge: f64) -> Result<(), ApiError> {
    let est = eyeforge_pipeline::build::estimate_triangles(model, edge);
    if est > MAX_VIEW_TRIANGLES {
        return Err(ApiError::bad(format!(
            "max_edge_mm {edge} would make about {:.1} million triangles; use a larger value",
            est / 1e6
        )));
    }
    Ok(())
}

/// The encoded surfaces of `model` at `edge` mm ([`checked_surfaces`]); a tissue revolved
/// from the same input as one of `previous` is taken from there, bit for bit what revolving
/// it again gives ([`SurfaceInput`]).
///
/// # Errors
/// As [`checked_surfaces`].
pub fn compute(
    model: &Model,
    edge: f64,
    previous: Option<&EncodedSurfaces>,
) -> Result<EncodedSurfaces, ApiError> {
    check_triangles(model, edge)?;
    let inputs = model
        .surface_inputs(edge)
        .map_err(|e| ApiError::unprocessable(e.to_string()))?;
    let tissues = inputs
        .par_iter()
        .map(|input| match previous.and_then(|p| p.of_input(input)) {
            Some(t) => Ok(t.clone()),
            None => input
                .revolve()
                .map(|m| encode(&input.name, &m))
                .map_err(|e| ApiError::unprocessable(e.to_string())),
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(EncodedSurfaces {
        tissues,
        inputs: inputs.into_iter().map(Some).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_tells_apart_one_changed_word_and_replies_skip_held_surfaces() {
        let a: Vec<u8> = (0..4096u32).flat_map(|v| v.to_le_bytes()).collect();
        let mut b = a.clone();
        b[1000] ^= 1;
        assert_ne!(hash_words(&a), hash_words(&b));
        assert_ne!(hash_words(&a), hash_words(&a[..4095]));
        assert_eq!(hash_words(&a), hash_words(&a.clone()));
        let m = eyeforge_pipeline::model::schematic(
            eyeforge_pipeline::model::SchematicEye::Navarro,
            None,
        )
        .unwrap();
        let e = compute(&m, 1.0, None).unwrap();
        let full = e.reply(&[]);
        let hashes: Vec<u64> = e.tissues.iter().map(|t| t.1).collect();
        let none = e.reply(&hashes);
        let names: usize = e
            .tissues
            .iter()
            .map(|t| 4 + t.0.len().div_ceil(4) * 4)
            .sum();
        assert_eq!(none.len(), 8 + names + 16 * e.tissues.len());
        let data: usize = e.tissues.iter().map(|t| t.2.len()).sum();
        assert_eq!(full.len(), 8 + names + 8 * e.tissues.len() + data);
        let v = ViewSurfaces::spawn(Arc::new(m), None);
        let got = v.handle();
        assert_eq!(got.wait().as_ref().unwrap().reply(&[]).len(), {
            let m = eyeforge_pipeline::model::schematic(
                eyeforge_pipeline::model::SchematicEye::Navarro,
                None,
            )
            .unwrap();
            compute(&m, VIEW_EDGE_MM, None).unwrap().reply(&[]).len()
        });
    }

    #[test]
    fn surfaces_taken_from_an_earlier_model_are_those_revolved_again() {
        let m = eyeforge_pipeline::model::schematic(
            eyeforge_pipeline::model::SchematicEye::Navarro,
            None,
        )
        .unwrap();
        let first = compute(&m, 0.5, None).unwrap();
        assert_eq!(
            compute(&m, 0.5, Some(&first)).unwrap().reply(&[]),
            first.reply(&[])
        );
        // Move the chain between lens and aqueous: those two change, the rest are kept.
        let mut moved = m.clone();
        let k = moved
            .chains
            .iter()
            .position(|c| {
                (c.left == "lens" && c.right == "aqueous")
                    || (c.left == "aqueous" && c.right == "lens")
            })
            .expect("a lens-aqueous chain");
        for p in moved.chains[k].samples.iter_mut().skip(1) {
            p.y -= 0.05;
        }
        let reused = compute(&moved, 0.5, Some(&first)).unwrap();
        let fresh = compute(&moved, 0.5, None).unwrap();
        assert_eq!(reused.reply(&[]), fresh.reply(&[]));
        let changed: Vec<&str> = fresh
            .tissues
            .iter()
            .zip(&first.tissues)
            .filter(|(a, b)| a.1 != b.1)
            .map(|(a, _)| a.0.as_str())
            .collect();
        assert!(
            changed.contains(&"lens") && changed.contains(&"aqueous"),
            "{changed:?}"
        );
        assert!(changed.len() < fresh.tissues.len(), "{changed:?}");
    }
}
