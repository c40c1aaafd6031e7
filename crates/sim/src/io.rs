//! Surface readers: STL (binary and ASCII), Wavefront OBJ and PLY (ASCII, binary little- and
//! big-endian), into an indexed [`TriMesh`].
//!
//! Every reader validates its whole input and returns a [`SimError::Parse`] naming the file and,
//! for text formats, the 1-based line (binary formats name the record instead). They never
//! panic and never allocate more than the input can describe (element counts are checked
//! against the bytes that remain before anything is reserved).
//!
//! * **STL** stores each triangle with its own three corners; corners with bit-identical `f32`
//!   coordinates are welded into one vertex (`-0.0` and `0.0` are the same), which restores the
//!   connectivity of a closed surface written by any STL writer. Binary if the size is exactly
//!   `84 + 50 n` for the count `n` in the header, ASCII (`solid … endsolid`) otherwise.
//! * **OBJ**: `v x y z [w]` and `f` lines (`i`, `i/t`, `i//n`, `i/t/n`, negative indices relative
//!   to the end); polygons are split into fans; other statements (`vn`, `vt`, `g`, `o`, `s`,
//!   `usemtl`, `mtllib`, `l`, …) are ignored.
//! * **PLY**: any element and property layout; the `vertex` element's `x`, `y`, `z` and the
//!   `face` element's `vertex_indices` (or `vertex_index`) list; polygons are split into fans.

use std::collections::HashMap;

use eyeforge_core::Point3;
use eyeforge_geometry::TriMesh;

use crate::SimError;

/// A surface file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SurfaceFormat {
    /// STL, binary or ASCII (detected).
    Stl,
    /// Wavefront OBJ.
    Obj,
    /// PLY, ASCII or binary (from its header).
    Ply,
}

impl SurfaceFormat {
    /// The format of a file name by its extension (case-insensitive), if it is a surface.
    pub fn from_path(path: &std::path::Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "stl" => Some(Self::Stl),
            "obj" => Some(Self::Obj),
            "ply" => Some(Self::Ply),
            _ => None,
        }
    }
}

/// Largest number of vertices or triangles a reader accepts (a guard against absurd headers).
pub const MAX_ELEMENTS: usize = 50_000_000;

fn perr(file: &str, line: Option<usize>, message: impl Into<String>) -> SimError {
    SimError::Parse {
        file: file.to_string(),
        line,
        message: message.into(),
    }
}

/// Reads a surface in `format` from `bytes`; `file` names it in errors.
///
/// # Errors
/// [`SimError::Parse`] for anything malformed: truncated data, bad numbers, non-finite
/// coordinates, indices out of range, faces with fewer than three vertices, no triangles.
pub fn read_surface(file: &str, bytes: &[u8], format: SurfaceFormat) -> Result<TriMesh, SimError> {
    let mesh = match format {
        SurfaceFormat::Stl => read_stl(file, bytes)?,
        SurfaceFormat::Obj => read_obj(file, bytes)?,
        SurfaceFormat::Ply => read_ply(file, bytes)?,
    };
    if mesh.triangles.is_empty() {
        return Err(perr(file, None, "no triangles"));
    }
    Ok(mesh)
}

/// Welds STL corners by their exact `f32` bit patterns.
struct Welder {
    map: HashMap<[u32; 3], u32>,
    mesh: TriMesh,
}

impl Welder {
    fn new() -> Self {
        Self {
            map: HashMap::new(),
            mesh: TriMesh::default(),
        }
    }
    fn vertex(&mut self, p: [f32; 3]) -> u32 {
        // `+ 0.0` maps -0.0 to 0.0 so that both weld.
        let key = [
            (p[0] + 0.0).to_bits(),
            (p[1] + 0.0).to_bits(),
            (p[2] + 0.0).to_bits(),
        ];
        let n = self.mesh.vertices.len() as u32;
        *self.map.entry(key).or_insert_with(|| {
            self.mesh
                .vertices
                .push(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            n
        })
    }
    fn triangle(&mut self, c: [[f32; 3]; 3]) {
        let t = [self.vertex(c[0]), self.vertex(c[1]), self.vertex(c[2])];
        self.mesh.triangles.push(t);
    }
}

fn read_stl(file: &str, bytes: &[u8]) -> Result<TriMesh, SimError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        if bytes.len() as u64 == 84 + 50 * n {
            return read_stl_binary(file, bytes, n as usize);
        }
    }
    let text_start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    if bytes[text_start..].starts_with(b"solid") {
        return read_stl_ascii(file, bytes);
    }
    if bytes.len() < 84 {
        return Err(perr(
            file,
            None,
            format!(
                "binary STL needs at least 84 bytes, got {} (and it is not ASCII STL: no 'solid')",
                bytes.len()
            ),
        ));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    Err(perr(
        file,
        None,
        format!(
            "binary STL header counts {n} triangles ({} bytes expected) but the file has {} bytes",
            84 + 50 * n,
            bytes.len()
        ),
    ))
}

fn read_stl_binary(file: &str, bytes: &[u8], n: usize) -> Result<TriMesh, SimError> {
    if n > MAX_ELEMENTS {
        return Err(perr(file, None, format!("{n} triangles: too many")));
    }
    let mut w = Welder::new();
    for k in 0..n {
        let rec = &bytes[84 + 50 * k..84 + 50 * (k + 1)];
        let f = |i: usize| f32::from_le_bytes([rec[i], rec[i + 1], rec[i + 2], rec[i + 3]]);
        let mut c = [[0f32; 3]; 3];
        for (v, corner) in c.iter_mut().enumerate() {
            for (a, x) in corner.iter_mut().enumerate() {
                *x = f(12 + 12 * v + 4 * a);
                if !x.is_finite() {
                    return Err(perr(
                        file,
                        None,
                        format!("triangle {k}: non-finite coordinate"),
                    ));
                }
            }
        }
        w.triangle(c);
    }
    Ok(w.mesh)
}

/// Text lines with their 1-based numbers; invalid UTF-8 is reported with its line.
fn text_lines<'a>(
    file: &'a str,
    bytes: &'a [u8],
) -> impl Iterator<Item = Result<(usize, &'a str), SimError>> + 'a {
    bytes.split(|&b| b == b'\n').enumerate().map(move |(i, l)| {
        let l = l.strip_suffix(b"\r").unwrap_or(l);
        std::str::from_utf8(l)
            .map(|s| (i + 1, s))
            .map_err(|_| perr(file, Some(i + 1), "not valid UTF-8 text"))
    })
}

fn parse_f64(file: &str, line: usize, tok: Option<&str>, what: &str) -> Result<f64, SimError> {
    let tok = tok.ok_or_else(|| perr(file, Some(line), format!("missing {what}")))?;
    let v: f64 = tok
        .parse()
        .map_err(|_| perr(file, Some(line), format!("{what} {tok:?} is not a number")))?;
    if !v.is_finite() {
        return Err(perr(
            file,
            Some(line),
            format!("{what} {tok:?} is not finite"),
        ));
    }
    Ok(v)
}

fn read_stl_ascii(file: &str, bytes: &[u8]) -> Result<TriMesh, SimError> {
    #[derive(PartialEq)]
    enum St {
        Start,
        Solid,
        Facet,
        Loop(usize),
        EndLoop,
        End,
    }
    let mut st = St::Start;
    let mut w = Welder::new();
    let mut corners = [[0f32; 3]; 3];
    let mut last = 0;
    for item in text_lines(file, bytes) {
        let (ln, line) = item?;
        last = ln;
        let mut tok = line.split_whitespace();
        let Some(kw) = tok.next() else { continue };
        let bad = |m: &str| Err(perr(file, Some(ln), m.to_string()));
        match (&st, kw) {
            (St::Start, "solid") => st = St::Solid,
            (St::Start, _) => return bad("expected 'solid'"),
            (St::Solid, "facet") => st = St::Facet,
            (St::Solid, "endsolid") => st = St::End,
            (St::Facet, "outer") => st = St::Loop(0),
            (St::Loop(k), "vertex") => {
                let k = *k;
                if k >= 3 {
                    return bad("more than 3 vertices in a facet (only triangles are STL)");
                }
                for c in corners[k].iter_mut() {
                    let v = parse_f64(file, ln, tok.next(), "coordinate")? as f32;
                    if !v.is_finite() {
                        return bad("coordinate overflows f32");
                    }
                    *c = v;
                }
                st = St::Loop(k + 1);
            }
            (St::Loop(3), "endloop") => st = St::EndLoop,
            (St::Loop(_), "endloop") => return bad("facet with fewer than 3 vertices"),
            (St::EndLoop, "endfacet") => {
                w.triangle(corners);
                if w.mesh.triangles.len() > MAX_ELEMENTS {
                    return bad("too many triangles");
                }
                st = St::Solid;
            }
            (St::End, "solid") => st = St::Solid, // several solids in one file
            (St::End, _) => return bad("text after 'endsolid'"),
            (_, kw) => return bad(&format!("unexpected {kw:?}")),
        }
    }
    match st {
        St::End => Ok(w.mesh),
        _ => Err(perr(
            file,
            Some(last.max(1)),
            "unexpected end of file (missing 'endsolid'?)",
        )),
    }
}

fn read_obj(file: &str, bytes: &[u8]) -> Result<TriMesh, SimError> {
    let mut mesh = TriMesh::default();
    let mut poly: Vec<u32> = Vec::new();
    let mut faces: Vec<(usize, Vec<i64>)> = Vec::new();
    for item in text_lines(file, bytes) {
        let (ln, line) = item?;
        let line = line.split('#').next().unwrap_or("");
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let x = parse_f64(file, ln, tok.next(), "x")?;
                let y = parse_f64(file, ln, tok.next(), "y")?;
                let z = parse_f64(file, ln, tok.next(), "z")?;
                mesh.vertices.push(Point3::new(x, y, z));
                if mesh.vertices.len() > MAX_ELEMENTS {
                    return Err(perr(file, Some(ln), "too many vertices"));
                }
            }
            Some("f") => {
                let mut idx = Vec::new();
                for t in tok {
                    let first = t.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| {
                        perr(
                            file,
                            Some(ln),
                            format!("face index {t:?} is not an integer"),
                        )
                    })?;
                    idx.push(i);
                }
                if idx.len() < 3 {
                    return Err(perr(
                        file,
                        Some(ln),
                        format!("face with {} vertices (at least 3 needed)", idx.len()),
                    ));
                }
                // Negative indices are relative to the vertices defined so far.
                let n = mesh.vertices.len() as i64;
                for i in idx.iter_mut() {
                    if *i < 0 {
                        *i += n + 1;
                    }
                }
                faces.push((ln, idx));
                if faces.len() > MAX_ELEMENTS {
                    return Err(perr(file, Some(ln), "too many faces"));
                }
            }
            _ => {}
        }
    }
    let n = mesh.vertices.len() as i64;
    for (ln, idx) in faces {
        poly.clear();
        for i in idx {
            if i < 1 || i > n {
                return Err(perr(
                    file,
                    Some(ln),
                    format!("vertex index {i} out of range (1..={n})"),
                ));
            }
            poly.push((i - 1) as u32);
        }
        for k in 1..poly.len() - 1 {
            mesh.triangles.push([poly[0], poly[k], poly[k + 1]]);
        }
    }
    Ok(mesh)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn is_int(self) -> bool {
        !matches!(self, Self::F32 | Self::F64)
    }
}

#[derive(Clone, Debug)]
enum Prop {
    One(Scalar, String),
    List(Scalar, Scalar, String),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Prop>,
}

#[derive(Clone, Copy, PartialEq)]
enum PlyFormat {
    Ascii,
    Le,
    Be,
}

/// A cursor over PLY element data: ASCII tokens (with lines) or binary bytes.
enum Body<'a> {
    Ascii {
        tokens: Vec<(usize, &'a str)>,
        pos: usize,
    },
    Bin {
        bytes: &'a [u8],
        pos: usize,
        le: bool,
    },
}

impl Body<'_> {
    fn read(&mut self, file: &str, t: Scalar, what: &str) -> Result<f64, SimError> {
        match self {
            Body::Ascii { tokens, pos } => {
                let Some(&(ln, tok)) = tokens.get(*pos) else {
                    let ln = tokens.last().map(|t| t.0);
                    return Err(perr(
                        file,
                        ln,
                        format!("unexpected end of data reading {what}"),
                    ));
                };
                *pos += 1;
                let v: f64 = tok
                    .parse()
                    .map_err(|_| perr(file, Some(ln), format!("{what} {tok:?} is not a number")))?;
                if !v.is_finite() || (t.is_int() && v.fract() != 0.0) {
                    return Err(perr(
                        file,
                        Some(ln),
                        format!("{what} {tok:?} is not a valid {t:?}"),
                    ));
                }
                Ok(v)
            }
            Body::Bin { bytes, pos, le } => {
                let n = t.size();
                let Some(b) = bytes.get(*pos..*pos + n) else {
                    return Err(perr(
                        file,
                        None,
                        format!("unexpected end of data reading {what} at byte {}", *pos),
                    ));
                };
                *pos += n;
                let mut a = [0u8; 8];
                a[..n].copy_from_slice(b);
                if !*le {
                    a[..n].reverse();
                }
                Ok(match t {
                    Scalar::I8 => a[0] as i8 as f64,
                    Scalar::U8 => a[0] as f64,
                    Scalar::I16 => i16::from_le_bytes([a[0], a[1]]) as f64,
                    Scalar::U16 => u16::from_le_bytes([a[0], a[1]]) as f64,
                    Scalar::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    Scalar::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    Scalar::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
                    Scalar::F64 => f64::from_le_bytes(a),
                })
            }
        }
    }
    /// Smallest possible size of one element (bytes or tokens), for count checks.
    fn remaining(&self) -> usize {
        match self {
            Body::Ascii { tokens, pos } => tokens.len().saturating_sub(*pos),
            Body::Bin { bytes, pos, .. } => bytes.len().saturating_sub(*pos),
        }
    }
    fn line(&self) -> Option<usize> {
        match self {
            Body::Ascii { tokens, pos } => tokens.get(*pos).or(tokens.last()).map(|t| t.0),
            Body::Bin { .. } => None,
        }
    }
}

fn read_ply(file: &str, bytes: &[u8]) -> Result<TriMesh, SimError> {
    // Header: text lines up to `end_header`.
    let mut pos = 0usize;
    let mut ln = 0usize;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(rel) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(perr(file, Some(ln + 1), "header without 'end_header'"));
        };
        ln += 1;
        let raw = &bytes[pos..pos + rel];
        pos += rel + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line = std::str::from_utf8(raw)
            .map_err(|_| perr(file, Some(ln), "header line is not valid text"))?;
        let mut tok = line.split_whitespace();
        let kw = tok.next();
        let bad = |m: String| Err(perr(file, Some(ln), m));
        if ln == 1 {
            if kw != Some("ply") {
                return bad("not a PLY file (first line must be 'ply')".into());
            }
            continue;
        }
        match kw {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                format = Some(match (tok.next(), tok.next()) {
                    (Some("ascii"), Some("1.0")) => PlyFormat::Ascii,
                    (Some("binary_little_endian"), Some("1.0")) => PlyFormat::Le,
                    (Some("binary_big_endian"), Some("1.0")) => PlyFormat::Be,
                    _ => return bad(format!("unsupported format line {line:?}")),
                })
            }
            Some("element") => {
                let (Some(name), Some(count)) = (tok.next(), tok.next()) else {
                    return bad("element needs a name and a count".into());
                };
                let count: usize = count
                    .parse()
                    .map_err(|_| perr(file, Some(ln), format!("element count {count:?}")))?;
                if count > MAX_ELEMENTS {
                    return bad(format!("element {name} count {count}: too many"));
                }
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return bad("property before any element".into());
                };
                let t = tok.next().unwrap_or("");
                let prop = if t == "list" {
                    let (Some(c), Some(i), Some(name)) = (tok.next(), tok.next(), tok.next())
                    else {
                        return bad("list property needs count type, item type and name".into());
                    };
                    let (Some(c), Some(i)) = (Scalar::parse(c), Scalar::parse(i)) else {
                        return bad(format!("unknown list types in {line:?}"));
                    };
                    if !c.is_int() {
                        return bad("list count type must be an integer type".into());
                    }
                    Prop::List(c, i, name.to_string())
                } else {
                    let (Some(s), Some(name)) = (Scalar::parse(t), tok.next()) else {
                        return bad(format!("bad property line {line:?}"));
                    };
                    Prop::One(s, name.to_string())
                };
                el.props.push(prop);
            }
            Some("end_header") => break,
            Some(k) => return bad(format!("unknown header keyword {k:?}")),
        }
    }
    let Some(format) = format else {
        return Err(perr(file, Some(ln), "header has no 'format' line"));
    };
    let data = &bytes[pos..];
    let mut body = match format {
        PlyFormat::Ascii => {
            let mut tokens = Vec::new();
            for item in text_lines(file, data) {
                let (i, l) = item?;
                tokens.extend(l.split_whitespace().map(|t| (i + ln, t)));
            }
            Body::Ascii { tokens, pos: 0 }
        }
        _ => Body::Bin {
            bytes: data,
            pos: 0,
            le: format == PlyFormat::Le,
        },
    };
    let mut mesh = TriMesh::default();
    let mut faces: Vec<u32> = Vec::new();
    let mut saw_vertex = false;
    let mut nverts = 0usize;
    for el in &elements {
        let min_size: usize = el
            .props
            .iter()
            .map(|p| match (p, format) {
                (_, PlyFormat::Ascii) => 1,
                (Prop::One(s, _), _) => s.size(),
                (Prop::List(c, _, _), _) => c.size(),
            })
            .sum();
        if el.count.saturating_mul(min_size) > body.remaining() {
            return Err(perr(
                file,
                body.line(),
                format!(
                    "element {} declares {} entries but the data is too short",
                    el.name, el.count
                ),
            ));
        }
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let xyz: [Option<usize>; 3] = ["x", "y", "z"].map(|n| {
            el.props
                .iter()
                .position(|p| matches!(p, Prop::One(_, m) if m == n))
        });
        if is_vertex {
            if xyz.iter().any(Option::is_none) {
                return Err(perr(file, None, "vertex element lacks x, y or z"));
            }
            saw_vertex = true;
            nverts = el.count;
            mesh.vertices.reserve(el.count);
        }
        let list_idx = el.props.iter().position(
            |p| matches!(p, Prop::List(_, _, m) if m == "vertex_indices" || m == "vertex_index"),
        );
        if is_face && list_idx.is_none() {
            return Err(perr(file, None, "face element lacks a vertex_indices list"));
        }
        let mut vals = [0f64; 3];
        let mut poly: Vec<u32> = Vec::new();
        for k in 0..el.count {
            for (pi, p) in el.props.iter().enumerate() {
                match p {
                    Prop::One(s, name) => {
                        let v = body.read(file, *s, name)?;
                        if is_vertex {
                            for a in 0..3 {
                                if xyz[a] == Some(pi) {
                                    vals[a] = v;
                                }
                            }
                        }
                    }
                    Prop::List(c, it, name) => {
                        let line = body.line();
                        let n = body.read(file, *c, "list count")?;
                        if n < 0.0 {
                            return Err(perr(file, line, "negative list count"));
                        }
                        let n = n as usize;
                        let take = is_face && list_idx == Some(pi);
                        if take && n < 3 {
                            return Err(perr(
                                file,
                                line,
                                format!("face {k} has {n} vertices (at least 3 needed)"),
                            ));
                        }
                        poly.clear();
                        for _ in 0..n {
                            let v = body.read(file, *it, name)?;
                            if take {
                                if !(v >= 0.0 && v < nverts as f64 && saw_vertex) {
                                    return Err(perr(
                                        file,
                                        line,
                                        format!(
                                            "face {k}: vertex index {v} out of range (0..{nverts})"
                                        ),
                                    ));
                                }
                                poly.push(v as u32);
                            }
                        }
                        if take {
                            for j in 1..poly.len() - 1 {
                                faces.extend_from_slice(&[poly[0], poly[j], poly[j + 1]]);
                            }
                            if faces.len() / 3 > MAX_ELEMENTS {
                                return Err(perr(file, line, "too many triangles"));
                            }
                        }
                    }
                }
            }
            if is_vertex {
                if vals.iter().any(|v| !v.is_finite()) {
                    return Err(perr(
                        file,
                        body.line(),
                        format!("vertex {k} has a non-finite coordinate"),
                    ));
                }
                mesh.vertices.push(Point3::new(vals[0], vals[1], vals[2]));
            }
        }
    }
    if !saw_vertex {
        return Err(perr(file, None, "no vertex element"));
    }
    mesh.triangles = faces.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tetra() -> TriMesh {
        TriMesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(0.0, 0.0, 1.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
        }
    }

    #[test]
    fn round_trips_through_the_geometry_writers() {
        let m = tetra();
        let mut stl = Vec::new();
        m.write_stl_binary(&mut stl).unwrap();
        let mut obj = Vec::new();
        m.write_obj(&mut obj).unwrap();
        let mut ply = Vec::new();
        m.write_ply_binary(&mut ply).unwrap();
        for (bytes, f) in [
            (stl, SurfaceFormat::Stl),
            (obj, SurfaceFormat::Obj),
            (ply, SurfaceFormat::Ply),
        ] {
            let r = read_surface("t", &bytes, f).unwrap();
            assert_eq!(r.vertices.len(), 4, "{f:?}");
            assert_eq!(r.triangles.len(), 4);
            r.check_closed_manifold().unwrap();
            assert!((r.volume() - 1.0 / 6.0).abs() < 1e-7);
        }
    }

    #[test]
    fn ascii_formats_parse() {
        let stl = "solid t\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = read_surface("a.stl", stl.as_bytes(), SurfaceFormat::Stl).unwrap();
        assert_eq!((m.vertices.len(), m.triangles.len()), (3, 1));
        let ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 1\n1 0 0 1\n1 1 0 1\n0 1 0 1\n4 0 1 2 3\n";
        let m = read_surface("a.ply", ply.as_bytes(), SurfaceFormat::Ply).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let obj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 -1//1\n";
        let m = read_surface("a.obj", obj.as_bytes(), SurfaceFormat::Obj).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn errors_name_file_and_line() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
        let e = read_surface("x.obj", obj.as_bytes(), SurfaceFormat::Obj).unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.obj: line 4: vertex index 9 out of range (1..=3)"
        );
        let stl = "solid t\nfacet normal 0 0 0\nouter loop\nvertex 0 0 nope\n";
        let e = read_surface("y.stl", stl.as_bytes(), SurfaceFormat::Stl).unwrap_err();
        assert!(e.to_string().starts_with("y.stl: line 4: "), "{e}");
        let ply = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n3 0 0 5\n";
        let e = read_surface("z.ply", ply.as_bytes(), SurfaceFormat::Ply).unwrap_err();
        assert!(e.to_string().starts_with("z.ply: line 11: "), "{e}");
        let e = read_surface("w.stl", &[0u8; 90], SurfaceFormat::Stl).unwrap_err();
        assert!(e.to_string().contains("binary STL header"), "{e}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            for f in [SurfaceFormat::Stl, SurfaceFormat::Obj, SurfaceFormat::Ply] {
                if let Err(e) = read_surface("f", &bytes, f) {
                    prop_assert!(e.to_string().starts_with("f: "));
                }
            }
        }

        #[test]
        fn mutated_valid_files_never_panic(pos in 0usize..2000, byte in any::<u8>(), cut in 0usize..2000) {
            let m = tetra();
            let mut files = Vec::new();
            let mut b = Vec::new(); m.write_stl_binary(&mut b).unwrap(); files.push((b, SurfaceFormat::Stl));
            let mut b = Vec::new(); m.write_obj(&mut b).unwrap(); files.push((b, SurfaceFormat::Obj));
            let mut b = Vec::new(); m.write_ply_binary(&mut b).unwrap(); files.push((b, SurfaceFormat::Ply));
            let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec();
            files.push((ascii, SurfaceFormat::Ply));
            for (mut b, f) in files {
                let n = b.len();
                b[pos % n] = byte;
                b.truncate(cut.max(1).min(n));
                let _ = read_surface("f", &b, f);
            }
        }
    }
}
