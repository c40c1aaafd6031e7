//! The 3D view's surfaces: the model's surfaces of revolution ([`Model::surfaces`]) encoded
//! for the browser, per tissue with a hash, so that a reply can leave out the tissues the
//! browser already holds.
//!
//! The session starts them on their own thread as soon as a model is built
//! ([`ViewSurfaces::spawn`]; the browser asks for them when the edit's reply arrives) and keeps
//! them: every request for that model (a reload, a second tab) is answered from the encoded
//! tissues. A new model's view takes from the view before it the tissues whose profiles did
//! not change ([`SurfaceInput`]), so a feature-point edit revolves and compresses only the
//! tissues it moved.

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

/// Surfaces encoded per tissue: name, hash of the data, and the data: `u32 V`, `u32 T`,
/// `u32 W` (2 or 4), the positions' box (`f32` minimum x, y, z and step x, y, z), `3V` u16
/// positions on it (`min + q · step`, about 0.4 µm on an eye), each coordinate as its
/// difference from the previous vertex's (mod 2¹⁶; the first from 0), zeros to 4 bytes, then
/// `3T` differences of the triangle indices (each index minus the one before; the first from
/// 0) as `W`-byte signed integers (`i16` when all fit, else `i32`), zeros to 4 bytes, little
/// endian. Neighbouring vertices of a surface of revolution are close, so the differences are
/// small and compress well.
#[derive(Clone, Debug)]
pub struct EncodedSurfaces {
    tissues: Vec<Encoded>,
    /// What each tissue was revolved from, when known ([`compute`]).
    inputs: Vec<Option<SurfaceInput>>,
}

/// One tissue of [`EncodedSurfaces`]: name, hash of the data, the data, and the data
/// compressed once as a [`deflate_piece`] with its CRC-32, for gzip replies.
#[derive(Clone, Debug)]
struct Encoded {
    name: String,
    hash: u64,
    data: Vec<u8>,
    deflated: Vec<u8>,
    crc: crc32fast::Hasher,
}

/// The steps of a u16 position grid.
const GRID: f64 = 65535.0;

/// One tissue's encoded surface ([`EncodedSurfaces`]).
fn encode(name: &str, m: &TriMesh) -> Encoded {
    let (v, t) = (m.vertices.len(), m.triangles.len());
    // The triangle indices as differences from the one before; two bytes each when they fit
    // (on a surface of revolution they are about a ring of vertices apart).
    let mut deltas = Vec::with_capacity(3 * t);
    let mut prev = 0i64;
    for tri in &m.triangles {
        for &i in tri {
            deltas.push(i64::from(i) - prev);
            prev = i64::from(i);
        }
    }
    let narrow = deltas.iter().all(|d| i16::try_from(*d).is_ok());
    let width: u32 = if narrow { 2 } else { 4 };
    let mut data = Vec::with_capacity(40 + 6 * v + 4 + width as usize * 3 * t + 4);
    data.extend_from_slice(&(v as u32).to_le_bytes());
    data.extend_from_slice(&(t as u32).to_le_bytes());
    data.extend_from_slice(&width.to_le_bytes());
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
    for d in deltas {
        if narrow {
            data.extend_from_slice(&(d as i16).to_le_bytes());
        } else {
            data.extend_from_slice(&(d as i32).to_le_bytes());
        }
    }
    while data.len() % 4 != 0 {
        data.push(0);
    }
    let mut crc = crc32fast::Hasher::new();
    crc.update(&data);
    Encoded {
        name: name.to_string(),
        hash: hash_words(&data),
        deflated: deflate_piece(&data),
        data,
        crc,
    }
}

/// `data` as raw deflate blocks that end in a full flush: byte-aligned, not final, and
/// referring to nothing before them, so that such pieces, one after another and closed by a
/// final empty block, are one deflate stream (RFC 1951; the way pigz compresses in
/// parallel). Fastest level: the reply is on loopback.
fn deflate_piece(data: &[u8]) -> Vec<u8> {
    use flate2::{Compress, Compression, FlushCompress};
    let mut c = Compress::new(Compression::fast(), false);
    let mut out = Vec::with_capacity(data.len() / 4 + 64);
    loop {
        let done = c.total_in() as usize;
        // Errors only on a misused stream; should one ever come, the bytes go uncompressed.
        if c.compress_vec(&data[done..], &mut out, FlushCompress::Full)
            .is_err()
        {
            return stored_piece(data);
        }
        // The flush is complete when all input is in and the output did not fill up.
        if c.total_in() as usize == data.len() && out.len() < out.capacity() {
            return out;
        }
        out.reserve(out.capacity().max(64));
    }
}

/// `data` as stored (uncompressed) deflate blocks, not final: a [`deflate_piece`] that any
/// compressor state can follow (RFC 1951 §3.2.4).
fn stored_piece(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + 5 * (data.len() / 65535 + 1));
    for chunk in data.chunks(65535) {
        // BFINAL 0, BTYPE 00, then LEN and its one's complement.
        out.push(0);
        let n = chunk.len() as u16;
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&(!n).to_le_bytes());
        out.extend_from_slice(chunk);
    }
    out
}

/// A gzip member (RFC 1952) of the deflate `pieces` ([`deflate_piece`]) whose uncompressed
/// bytes have the CRC-32 `crc` and are `len` long.
fn gzip_of_pieces<'a>(pieces: impl Iterator<Item = &'a [u8]>, crc: u32, len: usize) -> Vec<u8> {
    // ID1 ID2, deflate, no flags, no time, no extra flags, OS unknown.
    let mut out = vec![0x1f, 0x8b, 8, 0, 0, 0, 0, 0, 0, 255];
    for p in pieces {
        out.extend_from_slice(p);
    }
    // The final block: fixed Huffman codes, only the end-of-block code.
    out.extend_from_slice(&[0x03, 0x00]);
    out.extend_from_slice(&crc.to_le_bytes());
    // ISIZE: the length modulo 2³².
    out.extend_from_slice(&((len as u64 & 0xffff_ffff) as u32).to_le_bytes());
    out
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
    fn of_input(&self, input: &SurfaceInput) -> Option<&Encoded> {
        self.inputs
            .iter()
            .position(|i| i.as_ref() == Some(input))
            .map(|k| &self.tissues[k])
    }

    /// The binary reply (little endian): `"EFS4"`, u32 tissue count; per tissue: u32 name
    /// length, the name (UTF-8) padded with zeros to 4 bytes, u64 hash of its data, then the
    /// data ([`EncodedSurfaces`]); or, when the hash is one of `have` (the client holds that
    /// surface already), `V = T =` [`SAME_SURFACE`] and nothing more. After a feature-point
    /// edit only the tissues it changed are sent.
    pub fn reply(&self, have: &[u64]) -> Vec<u8> {
        let mut out = Vec::new();
        for part in self.reply_parts(have) {
            out.extend_from_slice(match &part {
                Part::Plain(b) => b,
                Part::Data(t) => &t.data,
            });
        }
        out
    }

    /// [`EncodedSurfaces::reply`] gzip-compressed: the tissues' data were compressed when they
    /// were encoded, so only the few bytes around them are compressed here.
    pub fn reply_gzip(&self, have: &[u64]) -> Vec<u8> {
        let parts = self.reply_parts(have);
        let mut crc = crc32fast::Hasher::new();
        let mut len = 0;
        let plain: Vec<Option<Vec<u8>>> = parts
            .iter()
            .map(|p| match p {
                Part::Plain(b) => {
                    let mut c = crc32fast::Hasher::new();
                    c.update(b);
                    crc.combine(&c);
                    len += b.len();
                    Some(deflate_piece(b))
                }
                Part::Data(t) => {
                    crc.combine(&t.crc);
                    len += t.data.len();
                    None
                }
            })
            .collect();
        let pieces = parts.iter().zip(&plain).map(|(p, z)| match (p, z) {
            (_, Some(z)) => z.as_slice(),
            (Part::Data(t), None) => t.deflated.as_slice(),
            (Part::Plain(_), None) => &[][..],
        });
        gzip_of_pieces(pieces, crc.finalize(), len)
    }

    /// The reply as its bytes around the tissues' data and the data themselves.
    fn reply_parts(&self, have: &[u64]) -> Vec<Part<'_>> {
        let mut parts = Vec::new();
        let mut head = Vec::new();
        head.extend_from_slice(b"EFS4");
        head.extend_from_slice(&(self.tissues.len() as u32).to_le_bytes());
        for t in &self.tissues {
            let nb = t.name.as_bytes();
            head.extend_from_slice(&(nb.len() as u32).to_le_bytes());
            head.extend_from_slice(nb);
            while head.len() % 4 != 0 {
                head.push(0);
            }
            head.extend_from_slice(&t.hash.to_le_bytes());
            if have.contains(&t.hash) {
                head.extend_from_slice(&SAME_SURFACE.to_le_bytes());
                head.extend_from_slice(&SAME_SURFACE.to_le_bytes());
            } else {
                parts.push(Part::Plain(std::mem::take(&mut head)));
                parts.push(Part::Data(t));
            }
        }
        if !head.is_empty() {
            parts.push(Part::Plain(head));
        }
        parts
    }
}

/// A piece of a surfaces reply ([`EncodedSurfaces::reply_parts`]).
enum Part<'a> {
    Plain(Vec<u8>),
    Data(&'a Encoded),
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

    /// The Navarro schematic eye's model.
    fn navarro() -> Model {
        eyeforge_pipeline::model::schematic(eyeforge_pipeline::model::SchematicEye::Navarro, None)
            .unwrap()
    }

    #[test]
    fn hash_tells_apart_one_changed_word_and_replies_skip_held_surfaces() {
        let a: Vec<u8> = (0..4096u32).flat_map(|v| v.to_le_bytes()).collect();
        let mut b = a.clone();
        b[1000] ^= 1;
        assert_ne!(hash_words(&a), hash_words(&b));
        assert_ne!(hash_words(&a), hash_words(&a[..4095]));
        assert_eq!(hash_words(&a), hash_words(&a.clone()));
        let m = navarro();
        let e = compute(&m, 1.0, None).unwrap();
        let full = e.reply(&[]);
        let hashes: Vec<u64> = e.tissues.iter().map(|t| t.hash).collect();
        let none = e.reply(&hashes);
        let names: usize = e
            .tissues
            .iter()
            .map(|t| 4 + t.name.len().div_ceil(4) * 4)
            .sum();
        assert_eq!(none.len(), 8 + names + 16 * e.tissues.len());
        // Indices of a surface of revolution are close: every tissue's fit in two bytes.
        assert!(e
            .tissues
            .iter()
            .all(|t| t.data[8..12] == 2u32.to_le_bytes()));
        let data: usize = e.tissues.iter().map(|t| t.data.len()).sum();
        assert_eq!(full.len(), 8 + names + 8 * e.tissues.len() + data);
        let v = ViewSurfaces::spawn(Arc::new(m), None);
        let got = v.handle();
        assert_eq!(got.wait().as_ref().unwrap().reply(&[]).len(), {
            let m = navarro();
            compute(&m, VIEW_EDGE_MM, None).unwrap().reply(&[]).len()
        });
    }

    #[test]
    fn surfaces_taken_from_an_earlier_model_are_those_revolved_again() {
        let m = navarro();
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
            .filter(|(a, b)| a.hash != b.hash)
            .map(|(a, _)| a.name.as_str())
            .collect();
        assert!(
            changed.contains(&"lens") && changed.contains(&"aqueous"),
            "{changed:?}"
        );
        assert!(changed.len() < fresh.tissues.len(), "{changed:?}");
    }

    #[test]
    fn gzip_replies_from_pieces_inflate_to_the_plain_replies() {
        use std::io::Read;
        let m = navarro();
        let e = compute(&m, 1.0, None).unwrap();
        let hashes: Vec<u64> = e.tissues.iter().map(|t| t.hash).collect();
        // None held, some held (one at the start, one at the end), all held.
        for have in [
            vec![],
            vec![hashes[0], hashes[hashes.len() - 1]],
            hashes.clone(),
        ] {
            let z = e.reply_gzip(&have);
            let mut out = Vec::new();
            flate2::read::GzDecoder::new(&z[..])
                .read_to_end(&mut out)
                .expect("a valid gzip member");
            assert_eq!(out, e.reply(&have), "have {have:?}");
            // One member, nothing after it.
            let mut d = flate2::bufread::GzDecoder::new(&z[..]);
            std::io::copy(&mut d, &mut std::io::sink()).unwrap();
            assert!(d.into_inner().is_empty());
        }
        // Empty and incompressible pieces close properly too.
        for data in [
            vec![],
            (0..100_000u32)
                .map(|k| (k.wrapping_mul(2_654_435_761) >> 13) as u8)
                .collect::<Vec<u8>>(),
        ] {
            let twice = [data.clone(), data.clone()].concat();
            // A stored piece (the fallback; 100 000 bytes make two blocks), then a compressed one.
            let z = gzip_of_pieces(
                [stored_piece(&data), deflate_piece(&data)]
                    .iter()
                    .map(|p| p.as_slice()),
                crc32fast::hash(&twice),
                twice.len(),
            );
            let mut out = Vec::new();
            flate2::read::GzDecoder::new(&z[..])
                .read_to_end(&mut out)
                .unwrap();
            assert_eq!(out, [data.clone(), data].concat());
        }
    }
}
