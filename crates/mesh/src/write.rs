//! Mesh writers: Gmsh MSH 4.1 and 2.2, VTK XML unstructured grid (`.vtu`), Abaqus `.inp`,
//! FEBio `.feb` (format 4.0). Node ordering per format:
//!
//! | element | eyeforge ([`CellKind`]) | Gmsh | VTK | Abaqus | FEBio |
//! | --- | --- | --- | --- | --- | --- |
//! | 3-node triangle | ccw | same (type 2) | same (5) | CAX3 same | — |
//! | 6-node triangle | corners, (01)(12)(20) | same (9) | same (22) | CAX6 same | — |
//! | 4-node tet | `det(p1−p0,p2−p0,p3−p0) > 0` | same (4) | same (10) | C3D4 same | tet4 same |
//! | 10-node tet | mids (01)(12)(02)(03)(13)(23) | mids 8, 9 swapped (11) | same (24) | C3D10 same | tet10 same |
//! | wedge | (012) normal toward (345) | same (6) | (0,2,1,3,5,4) (13) | C3D6 same | penta6 same |
//! | pyramid | base (0123) normal toward apex 4 | same (7) | same (14) | C3D8 (0,1,2,3,4,4,4,4) | pyra5 same |
//! | 15-node wedge | mids (01)(12)(20)(34)(45)(53)(03)(14)(25) | [`GMSH_WEDGE15`] (18) | [`VTK_WEDGE15`] (26) | C3D15 same | penta15 same |
//! | 13-node pyramid | mids (01)(12)(23)(30)(04)(14)(24)(34) | [`GMSH_PYR13`] (19) | same (27) | C3D20 [`ABAQUS_PYR13`] | pyra13 same |
//!
//! Boundary faces are written with outward normals from the owning tissue
//! ([`CellKind::face_outward`]); Abaqus surfaces by element side (`S1`…).

use std::io::{self, Write};

use crate::types::{CellKind, Mesh};
use eyeforge_model::materials::{material, ogden_shear_modulus};

fn gmsh_type(kind: CellKind) -> u32 {
    match kind {
        CellKind::Tri3 => 2,
        CellKind::Tri6 => 9,
        CellKind::Tet4 => 4,
        CellKind::Tet10 => 11,
        CellKind::Wedge6 => 6,
        CellKind::Pyr5 => 7,
        CellKind::Wedge15 => 18,
        CellKind::Pyr13 => 19,
    }
}

/// Gmsh's 15-node prism (type 18) in eyeforge's local numbering: corners, then the mid nodes
/// of (0,1), (0,2), (0,3), (1,2), (1,4), (2,5), (3,4), (3,5), (4,5).
pub const GMSH_WEDGE15: [usize; 15] = [0, 1, 2, 3, 4, 5, 6, 8, 12, 7, 13, 14, 9, 11, 10];
/// Gmsh's 13-node pyramid (type 19): corners, then the mid nodes of (0,1), (0,3), (0,4),
/// (1,2), (1,4), (2,3), (2,4), (3,4).
pub const GMSH_PYR13: [usize; 13] = [0, 1, 2, 3, 4, 5, 8, 9, 6, 10, 7, 11, 12];
/// VTK's quadratic wedge (26): the linear wedge's corners reversed (0,2,1,3,5,4), their mid
/// nodes following.
pub const VTK_WEDGE15: [usize; 15] = [0, 2, 1, 3, 5, 4, 8, 7, 6, 11, 10, 9, 12, 14, 13];
/// The 13-node pyramid as Abaqus's C3D20 with its top face collapsed onto the apex (Abaqus
/// has no pyramid): bottom corners, four times the apex, the base's mid nodes, four times the
/// apex (the top face's mid nodes), the mid nodes of the edges to the apex.
pub const ABAQUS_PYR13: [usize; 20] = [
    0, 1, 2, 3, 4, 4, 4, 4, 5, 6, 7, 8, 4, 4, 4, 4, 9, 10, 11, 12,
];

fn reorder(el: &[u32], order: &[usize]) -> Vec<u32> {
    order.iter().map(|&i| el[i]).collect()
}

/// The unit system of every file written: lengths mm, forces N, stresses MPa, densities
/// tonne/mm³, times s (consistent: N = tonne·mm/s²).
pub const UNITS: &str = "mm, N, MPa, tonne/mm3, s";

/// Gmsh type of a face with `n` nodes in a mesh of dimension `dim`.
fn gmsh_face_type(dim: usize, n: usize) -> u32 {
    match (dim, n) {
        (2, 2) => 1,
        (2, 3) => 8,
        (3, 3) => 2,
        (3, 4) => 3,
        (3, 6) => 9,
        (3, 8) => 16,
        _ => 0,
    }
}

/// Element nodes in Gmsh order.
fn gmsh_nodes(kind: CellKind, el: &[u32]) -> Vec<u32> {
    match kind {
        CellKind::Tet10 => {
            let mut v = el.to_vec();
            v.swap(8, 9);
            v
        }
        CellKind::Wedge15 => reorder(el, &GMSH_WEDGE15),
        CellKind::Pyr13 => reorder(el, &GMSH_PYR13),
        _ => el.to_vec(),
    }
}

fn bbox(mesh: &Mesh) -> [f64; 6] {
    let mut b = [f64::MAX, f64::MAX, f64::MAX, f64::MIN, f64::MIN, f64::MIN];
    for p in &mesh.nodes {
        for k in 0..3 {
            b[k] = b[k].min(p[k]);
            b[k + 3] = b[k + 3].max(p[k]);
        }
    }
    b
}

/// Faces of boundary `b` grouped by their node count: `(node count, faces' node lists)`.
fn boundary_face_groups(mesh: &Mesh, b: usize) -> Vec<(usize, Vec<Vec<u32>>)> {
    let mut groups: Vec<(usize, Vec<Vec<u32>>)> = Vec::new();
    for f in &mesh.boundaries[b].faces {
        let n = mesh.face_nodes(*f);
        match groups.iter_mut().find(|g| g.0 == n.len()) {
            Some(g) => g.1.push(n),
            None => groups.push((n.len(), vec![n])),
        }
    }
    groups
}

/// Writes Gmsh MSH 4.1 (ASCII): one entity and physical group per tissue (dimension of the
/// mesh, tags 1…) and per boundary with faces (one dimension lower, tags after the tissues),
/// boundary faces as lower-dimensional elements.
pub fn write_msh41(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let d = mesh.dim;
    let nt = mesh.tissues.len();
    let bnd: Vec<usize> = (0..mesh.boundaries.len())
        .filter(|&b| !mesh.boundaries[b].faces.is_empty())
        .collect();
    writeln!(w, "$MeshFormat\n4.1 0 8\n$EndMeshFormat")?;
    writeln!(w, "$PhysicalNames\n{}", nt + bnd.len())?;
    for (t, name) in mesh.tissues.iter().enumerate() {
        writeln!(w, "{d} {} \"{name}\"", t + 1)?;
    }
    for (i, &b) in bnd.iter().enumerate() {
        writeln!(
            w,
            "{} {} \"{}\"",
            d - 1,
            nt + 1 + i,
            mesh.boundaries[b].name
        )?;
    }
    writeln!(w, "$EndPhysicalNames")?;
    let bb = bbox(mesh);
    let bbs = format!(
        "{} {} {} {} {} {}",
        bb[0], bb[1], bb[2], bb[3], bb[4], bb[5]
    );
    writeln!(w, "$Entities")?;
    if d == 3 {
        writeln!(w, "0 0 {} {}", bnd.len(), nt)?;
    } else {
        writeln!(w, "0 {} {} 0", bnd.len(), nt)?;
    }
    for (i, _) in bnd.iter().enumerate() {
        writeln!(w, "{} {bbs} 1 {} 0", nt + 1 + i, nt + 1 + i)?;
    }
    for t in 0..nt {
        writeln!(w, "{} {bbs} 1 {} 0", t + 1, t + 1)?;
    }
    writeln!(w, "$EndEntities")?;
    let nn = mesh.nodes.len();
    writeln!(w, "$Nodes\n1 {nn} 1 {nn}\n{d} 1 0 {nn}")?;
    for i in 1..=nn {
        writeln!(w, "{i}")?;
    }
    for p in &mesh.nodes {
        writeln!(w, "{} {} {}", p[0], p[1], p[2])?;
    }
    writeln!(w, "$EndNodes")?;
    // Element blocks: per (tissue, kind), then per (boundary, face type).
    let mut blocks: Vec<(usize, usize, u32, Vec<Vec<u32>>)> = Vec::new();
    for t in 0..nt {
        for blk in &mesh.blocks {
            let kind = blk.kind();
            let els: Vec<Vec<u32>> = (0..blk.len())
                .filter(|&e| blk.tissue[e] as usize == t)
                .map(|e| gmsh_nodes(kind, blk.element(e)))
                .collect();
            if !els.is_empty() {
                blocks.push((d, t + 1, gmsh_type(kind), els));
            }
        }
    }
    for (i, &b) in bnd.iter().enumerate() {
        for (n, faces) in boundary_face_groups(mesh, b) {
            blocks.push((d - 1, nt + 1 + i, gmsh_face_type(d, n), faces));
        }
    }
    let total: usize = blocks.iter().map(|b| b.3.len()).sum();
    writeln!(w, "$Elements\n{} {total} 1 {total}", blocks.len())?;
    let mut id = 1usize;
    for (dim, tag, ty, els) in &blocks {
        writeln!(w, "{dim} {tag} {ty} {}", els.len())?;
        for el in els {
            write!(w, "{id}")?;
            for n in el {
                write!(w, " {}", n + 1)?;
            }
            writeln!(w)?;
            id += 1;
        }
    }
    writeln!(w, "$EndElements")
}

/// Writes Gmsh MSH 2.2 (ASCII) with the same physical groups as [`write_msh41`].
pub fn write_msh22(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    let d = mesh.dim;
    let nt = mesh.tissues.len();
    let bnd: Vec<usize> = (0..mesh.boundaries.len())
        .filter(|&b| !mesh.boundaries[b].faces.is_empty())
        .collect();
    writeln!(w, "$MeshFormat\n2.2 0 8\n$EndMeshFormat")?;
    writeln!(w, "$PhysicalNames\n{}", nt + bnd.len())?;
    for (t, name) in mesh.tissues.iter().enumerate() {
        writeln!(w, "{d} {} \"{name}\"", t + 1)?;
    }
    for (i, &b) in bnd.iter().enumerate() {
        writeln!(
            w,
            "{} {} \"{}\"",
            d - 1,
            nt + 1 + i,
            mesh.boundaries[b].name
        )?;
    }
    writeln!(w, "$EndPhysicalNames")?;
    writeln!(w, "$Nodes\n{}", mesh.nodes.len())?;
    for (i, p) in mesh.nodes.iter().enumerate() {
        writeln!(w, "{} {} {} {}", i + 1, p[0], p[1], p[2])?;
    }
    writeln!(w, "$EndNodes")?;
    let nbf: usize = bnd.iter().map(|&b| mesh.boundaries[b].faces.len()).sum();
    writeln!(w, "$Elements\n{}", mesh.num_elements() + nbf)?;
    let mut id = 1usize;
    for blk in &mesh.blocks {
        let kind = blk.kind();
        let ty = gmsh_type(kind);
        for e in 0..blk.len() {
            let tag = blk.tissue[e] as usize + 1;
            write!(w, "{id} {ty} 2 {tag} {tag}")?;
            for n in gmsh_nodes(kind, blk.element(e)) {
                write!(w, " {}", n + 1)?;
            }
            writeln!(w)?;
            id += 1;
        }
    }
    for (i, &b) in bnd.iter().enumerate() {
        let tag = nt + 1 + i;
        for f in &mesh.boundaries[b].faces {
            let n = mesh.face_nodes(*f);
            write!(w, "{id} {} 2 {tag} {tag}", gmsh_face_type(d, n.len()))?;
            for x in n {
                write!(w, " {}", x + 1)?;
            }
            writeln!(w)?;
            id += 1;
        }
    }
    writeln!(w, "$EndElements")
}

fn vtk_type(kind: CellKind) -> u8 {
    match kind {
        CellKind::Tri3 => 5,
        CellKind::Tri6 => 22,
        CellKind::Tet4 => 10,
        CellKind::Tet10 => 24,
        CellKind::Wedge6 => 13,
        CellKind::Pyr5 => 14,
        CellKind::Wedge15 => 26,
        CellKind::Pyr13 => 27,
    }
}

/// Writes a VTK XML unstructured grid (ASCII): the elements (no boundary faces) with the cell
/// arrays `tissue` (index into the tissue names, listed in a comment and in the field data
/// array `tissue_names`) and `element_id`.
pub fn write_vtu(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    write_vtu_with(mesh, &[], &[], w)
}

/// A named field of a VTU file: `components` values per point or cell, flat.
#[derive(Clone, Copy, Debug)]
pub struct VtuField<'a> {
    /// Name shown in ParaView.
    pub name: &'a str,
    /// Values per point or cell (1 scalar, 3 vector).
    pub components: usize,
    /// The values, `components` per point or cell.
    pub values: &'a [f64],
}

/// [`write_vtu`] with point and cell fields (an analysis's displacements and stresses) after
/// the tissue and element ids.
///
/// # Errors
/// I/O errors; a field whose length does not match the mesh is an `InvalidInput` error.
pub fn write_vtu_with(
    mesh: &Mesh,
    point_data: &[VtuField<'_>],
    cell_data: &[VtuField<'_>],
    w: &mut impl Write,
) -> io::Result<()> {
    let ne = mesh.num_elements();
    for (f, n) in point_data
        .iter()
        .map(|f| (f, mesh.nodes.len()))
        .chain(cell_data.iter().map(|f| (f, ne)))
    {
        if f.components == 0 || f.values.len() != f.components * n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "VTU field `{}` has {} values for {n} entries of {}",
                    f.name,
                    f.values.len(),
                    f.components
                ),
            ));
        }
    }
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(w, "<!-- eyeforge mesh: units {UNITS} -->")?;
    writeln!(
        w,
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    )?;
    let names: Vec<String> = mesh
        .tissues
        .iter()
        .enumerate()
        .map(|(i, n)| format!("{i}={n}"))
        .collect();
    writeln!(w, "<!-- tissue: {} -->", names.join(" "))?;
    writeln!(w, "<UnstructuredGrid>")?;
    writeln!(
        w,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{ne}\">",
        mesh.nodes.len()
    )?;
    writeln!(
        w,
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for p in &mesh.nodes {
        writeln!(w, "{} {} {}", p[0], p[1], p[2])?;
    }
    writeln!(w, "</DataArray>\n</Points>\n<Cells>")?;
    writeln!(
        w,
        "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for blk in &mesh.blocks {
        let kind = blk.kind();
        for e in 0..blk.len() {
            let el = blk.element(e);
            let el: Vec<u32> = match kind {
                CellKind::Wedge6 => reorder(el, &VTK_WEDGE15[..6]),
                CellKind::Wedge15 => reorder(el, &VTK_WEDGE15),
                _ => el.to_vec(),
            };
            let s: Vec<String> = el.iter().map(|n| n.to_string()).collect();
            writeln!(w, "{}", s.join(" "))?;
        }
    }
    writeln!(w, "</DataArray>")?;
    writeln!(
        w,
        "<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    let mut off = 0usize;
    for blk in &mesh.blocks {
        let n = blk.kind().nodes();
        for _ in 0..blk.len() {
            off += n;
            writeln!(w, "{off}")?;
        }
    }
    writeln!(w, "</DataArray>")?;
    writeln!(
        w,
        "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">"
    )?;
    for blk in &mesh.blocks {
        let t = vtk_type(blk.kind());
        for _ in 0..blk.len() {
            writeln!(w, "{t}")?;
        }
    }
    writeln!(w, "</DataArray>\n</Cells>\n<CellData Scalars=\"tissue\">")?;
    writeln!(
        w,
        "<DataArray type=\"Int32\" Name=\"tissue\" format=\"ascii\">"
    )?;
    for blk in &mesh.blocks {
        for t in &blk.tissue {
            writeln!(w, "{t}")?;
        }
    }
    writeln!(w, "</DataArray>")?;
    writeln!(
        w,
        "<DataArray type=\"Int64\" Name=\"element_id\" format=\"ascii\">"
    )?;
    for e in 1..=ne {
        writeln!(w, "{e}")?;
    }
    writeln!(w, "</DataArray>")?;
    let field = |w: &mut dyn Write, f: &VtuField<'_>| -> io::Result<()> {
        writeln!(
            w,
            "<DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"ascii\">",
            f.name, f.components
        )?;
        for v in f.values.chunks(f.components) {
            let s: Vec<String> = v.iter().map(|x| x.to_string()).collect();
            writeln!(w, "{}", s.join(" "))?;
        }
        writeln!(w, "</DataArray>")
    };
    for f in cell_data {
        field(w, f)?;
    }
    writeln!(w, "</CellData>")?;
    if !point_data.is_empty() {
        writeln!(w, "<PointData>")?;
        for f in point_data {
            field(w, f)?;
        }
        writeln!(w, "</PointData>")?;
    }
    writeln!(w, "</Piece>\n</UnstructuredGrid>\n</VTKFile>")
}

/// The Abaqus element name of `kind` (pyramids: the collapsed brick).
pub fn abaqus_type(kind: CellKind) -> &'static str {
    match kind {
        CellKind::Tri3 => "CAX3",
        CellKind::Tri6 => "CAX6",
        CellKind::Tet4 => "C3D4",
        CellKind::Tet10 => "C3D10",
        CellKind::Wedge6 => "C3D6",
        // Abaqus/Standard has no pyramid: a C3D8 with the top face collapsed onto the apex.
        CellKind::Pyr5 => "C3D8",
        CellKind::Wedge15 => "C3D15",
        CellKind::Pyr13 => "C3D20",
    }
}

/// Writes one `*ELEMENT` data line of element `id` (1-based): its nodes in Abaqus order
/// (pyramids as collapsed bricks), after 15 nodes continued on a second line as Abaqus and
/// CalculiX read elements of more than 15 nodes.
///
/// # Errors
/// I/O errors of `w`.
pub fn write_inp_element(
    w: &mut (impl Write + ?Sized),
    id: usize,
    kind: CellKind,
    el: &[u32],
) -> io::Result<()> {
    let nodes: Vec<u32> = match kind {
        CellKind::Pyr5 => reorder(el, &ABAQUS_PYR13[..8]),
        CellKind::Pyr13 => reorder(el, &ABAQUS_PYR13),
        _ => el.to_vec(),
    };
    write!(w, "{id}")?;
    for (k, n) in nodes.iter().enumerate() {
        if k == 15 {
            write!(w, ",\n{}", n + 1)?;
        } else {
            write!(w, ", {}", n + 1)?;
        }
    }
    writeln!(w)
}

/// The Abaqus side (1-based `S` number) of side `side` (0-based, [`CellKind::face`]) of a
/// `kind` element as [`write_inp_element`] writes it: the collapsed pyramids' triangles are
/// S3–S6 (S2 is the apex).
pub fn abaqus_side(kind: CellKind, side: usize) -> usize {
    match (kind, side) {
        (CellKind::Pyr5 | CellKind::Pyr13, s) if s > 0 => s + 2,
        (_, s) => s + 1,
    }
}

fn feb_type(kind: CellKind) -> &'static str {
    match kind {
        CellKind::Tri3 => "tri3",
        CellKind::Tri6 => "tri6",
        CellKind::Tet4 => "tet4",
        CellKind::Tet10 => "tet10",
        CellKind::Wedge6 => "penta6",
        CellKind::Pyr5 => "pyra5",
        CellKind::Wedge15 => "penta15",
        CellKind::Pyr13 => "pyra13",
    }
}

/// Element sets: `(set name, tissue, block)`; a tissue with elements of several kinds gets one
/// set per kind (`<tissue>_<type>`), otherwise the tissue's name.
fn element_sets(
    mesh: &Mesh,
    type_name: fn(CellKind) -> &'static str,
) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    for t in 0..mesh.tissues.len() {
        let present: Vec<usize> = (0..mesh.blocks.len())
            .filter(|&b| mesh.blocks[b].tissue.iter().any(|&x| x as usize == t))
            .collect();
        for &b in &present {
            let name = if present.len() == 1 {
                mesh.tissues[t].to_string()
            } else {
                format!(
                    "{}_{}",
                    mesh.tissues[t],
                    type_name(mesh.blocks[b].kind()).to_lowercase()
                )
            };
            out.push((name, t, b));
        }
    }
    out
}

fn write_id_lines(w: &mut impl Write, ids: impl Iterator<Item = usize>) -> io::Result<()> {
    let mut k = 0;
    for id in ids {
        if k > 0 {
            write!(w, ", ")?;
        }
        write!(w, "{id}")?;
        k += 1;
        if k == 16 {
            writeln!(w)?;
            k = 0;
        }
    }
    if k > 0 {
        writeln!(w)?;
    }
    Ok(())
}

/// `x` in at most 20 characters, the field width CalculiX reads (a 21-character
/// `1.2383900928792572e-2` made it refuse the iris's `*HYPERELASTIC` card): the shortest
/// round-trip form when it fits, else 12 significant digits in exponent form.
pub fn inp_num(x: f64) -> String {
    let s = format!("{x}");
    if s.len() <= 20 {
        return s;
    }
    let e = format!("{x:.12e}");
    if e.len() <= 20 {
        e
    } else {
        format!("{x:.8e}")
    }
}

/// Writes an Abaqus input file (also read by CalculiX and ANSYS): nodes, elements per tissue
/// (C3D4/C3D10/C3D6, or CAX3/CAX6 for the axisymmetric mesh with `(r, z)` coordinates), an
/// ELSET per tissue, an NSET and an element-based SURFACE per boundary, and a *MATERIAL with
/// a *SOLID SECTION per tissue ([`eyeforge_model::materials`]). Units mm, MPa, tonne/mm³.
pub fn write_inp(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "*HEADING")?;
    writeln!(
        w,
        "eyeforge mesh: {} nodes, {} elements; units {UNITS}",
        mesh.nodes.len(),
        mesh.num_elements()
    )?;
    writeln!(w, "*NODE")?;
    for (i, p) in mesh.nodes.iter().enumerate() {
        if mesh.dim == 2 {
            writeln!(w, "{}, {}, {}", i + 1, inp_num(p[0]), inp_num(p[1]))?;
        } else {
            writeln!(
                w,
                "{}, {}, {}, {}",
                i + 1,
                inp_num(p[0]),
                inp_num(p[1]),
                inp_num(p[2])
            )?;
        }
    }
    let offsets = mesh.block_offsets();
    let sets = element_sets(mesh, abaqus_type);
    for (name, t, b) in &sets {
        let blk = &mesh.blocks[*b];
        writeln!(
            w,
            "*ELEMENT, TYPE={}, ELSET={name}",
            abaqus_type(blk.kind())
        )?;
        for e in 0..blk.len() {
            if blk.tissue[e] as usize != *t {
                continue;
            }
            write_inp_element(w, offsets[*b] + e + 1, blk.kind(), blk.element(e))?;
        }
    }
    for t in 0..mesh.tissues.len() {
        let parts: Vec<&str> = sets
            .iter()
            .filter(|s| s.1 == t)
            .map(|s| s.0.as_str())
            .collect();
        if parts.len() > 1 {
            // Element ids (not the sub-set names), which every reader expands.
            writeln!(w, "*ELSET, ELSET={}", mesh.tissues[t])?;
            let ids = mesh.blocks.iter().enumerate().flat_map(|(b, blk)| {
                let off = offsets[b];
                blk.tissue
                    .iter()
                    .enumerate()
                    .filter(move |(_, &x)| x as usize == t)
                    .map(move |(e, _)| off + e + 1)
            });
            write_id_lines(w, ids)?;
        }
    }
    for b in &mesh.boundaries {
        writeln!(w, "*NSET, NSET={}", b.name)?;
        write_id_lines(w, b.nodes.iter().map(|&n| n as usize + 1))?;
        if !b.faces.is_empty() {
            writeln!(w, "*SURFACE, TYPE=ELEMENT, NAME={}", b.name)?;
            for f in &b.faces {
                // Collapsed C3D8 pyramids: base S1, triangles S3..S6 (S2 is the apex).
                let (blk, _) = mesh.locate(f.element as usize);
                let side = abaqus_side(mesh.blocks[blk].kind(), f.side as usize);
                writeln!(w, "{}, S{side}", f.element + 1)?;
            }
        }
    }
    for t in &mesh.tissues {
        let m = material(t);
        writeln!(w, "** {t}: {}", m.source)?;
        writeln!(w, "*MATERIAL, NAME={t}")?;
        match m.ogden {
            Some([m1, a1, m2, a2]) => {
                // Nearly incompressible: D = 2 / K with K = 1000 μ₀.
                let mu0 = ogden_shear_modulus([m1, a1, m2, a2]);
                let d = 2.0 / (1000.0 * mu0);
                writeln!(w, "*HYPERELASTIC, OGDEN, N=2")?;
                let v = [m1, a1, m2, a2, d].map(inp_num);
                writeln!(w, "{}, 0.", v.join(", "))?;
            }
            None => {
                writeln!(w, "*ELASTIC")?;
                writeln!(w, "{}, {}", inp_num(m.e_mpa), inp_num(m.nu))?;
            }
        }
        writeln!(w, "*DENSITY\n{}", inp_num(m.density_tonne_mm3()))?;
        writeln!(w, "*CONDUCTIVITY\n{}", inp_num(m.conductivity))?;
        writeln!(w, "*SOLID SECTION, ELSET={t}, MATERIAL={t}")?;
    }
    Ok(())
}

/// Writes an FEBio input file, format 4.0 (3D meshes): materials per tissue (neo-Hookean
/// from E and ν, Ogden for the iris and ciliary body), Nodes, Elements per tissue (and kind),
/// a Surface (outward facets) and a NodeSet per boundary, and a SolidDomain per element set.
///
/// # Errors
/// An [`io::ErrorKind::InvalidInput`] error for a 2D mesh (FEBio meshes are 3D).
pub fn write_feb(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    if mesh.dim != 3 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "FEBio meshes are 3D; write the 3D mesh (--dim 3)",
        ));
    }
    writeln!(w, "<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>")?;
    writeln!(w, "<!-- eyeforge mesh: units {UNITS} -->")?;
    writeln!(w, "<febio_spec version=\"4.0\">")?;
    writeln!(w, "\t<Module type=\"solid\"/>")?;
    writeln!(w, "\t<Material>")?;
    for (i, t) in mesh.tissues.iter().enumerate() {
        let m = material(t);
        writeln!(w, "\t\t<!-- {} -->", m.source)?;
        match m.ogden {
            Some([m1, a1, m2, a2]) => {
                // FEBio's uncoupled Ogden W = Σ cᵢ/mᵢ² (λ̃^mᵢ … − 3): cᵢ = 2 μᵢ.
                let mu0 = ogden_shear_modulus([m1, a1, m2, a2]);
                writeln!(
                    w,
                    "\t\t<material id=\"{}\" name=\"{t}\" type=\"Ogden\">",
                    i + 1
                )?;
                writeln!(w, "\t\t\t<density>{:e}</density>", m.density_tonne_mm3())?;
                writeln!(w, "\t\t\t<k>{}</k>", 1000.0 * mu0)?;
                writeln!(w, "\t\t\t<c1>{}</c1>\n\t\t\t<m1>{a1}</m1>", 2.0 * m1)?;
                writeln!(w, "\t\t\t<c2>{}</c2>\n\t\t\t<m2>{a2}</m2>", 2.0 * m2)?;
            }
            None => {
                writeln!(
                    w,
                    "\t\t<material id=\"{}\" name=\"{t}\" type=\"neo-Hookean\">",
                    i + 1
                )?;
                writeln!(w, "\t\t\t<density>{:e}</density>", m.density_tonne_mm3())?;
                writeln!(w, "\t\t\t<E>{}</E>\n\t\t\t<v>{}</v>", m.e_mpa, m.nu)?;
            }
        }
        writeln!(w, "\t\t</material>")?;
    }
    writeln!(w, "\t</Material>")?;
    feb_mesh_sections(mesh, w)?;
    writeln!(w, "</febio_spec>")
}

/// The Mesh and MeshDomains sections of a .feb: nodes, elements per tissue and kind, a node
/// set per boundary and a surface per boundary with faces, one solid domain per element set
/// with its tissue's material.
fn feb_mesh_sections(mesh: &Mesh, w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "\t<Mesh>")?;
    writeln!(w, "\t\t<Nodes name=\"eye\">")?;
    for (i, p) in mesh.nodes.iter().enumerate() {
        writeln!(
            w,
            "\t\t\t<node id=\"{}\">{},{},{}</node>",
            i + 1,
            p[0],
            p[1],
            p[2]
        )?;
    }
    writeln!(w, "\t\t</Nodes>")?;
    let offsets = mesh.block_offsets();
    let sets = element_sets(mesh, feb_type);
    for (name, t, b) in &sets {
        let blk = &mesh.blocks[*b];
        writeln!(
            w,
            "\t\t<Elements type=\"{}\" name=\"{name}\">",
            feb_type(blk.kind())
        )?;
        for e in 0..blk.len() {
            if blk.tissue[e] as usize != *t {
                continue;
            }
            let s: Vec<String> = blk.element(e).iter().map(|n| (n + 1).to_string()).collect();
            writeln!(
                w,
                "\t\t\t<elem id=\"{}\">{}</elem>",
                offsets[*b] + e + 1,
                s.join(",")
            )?;
        }
        writeln!(w, "\t\t</Elements>")?;
    }
    for (bi, b) in mesh.boundaries.iter().enumerate() {
        let mut ns: Vec<String> = b.nodes.iter().map(|n| (n + 1).to_string()).collect();
        if !ns.is_empty() {
            writeln!(w, "\t\t<NodeSet name=\"{}\">", b.name)?;
            // One comma-separated list (FEBio 4.0), wrapped after a comma every 16 ids.
            let lines: Vec<String> = ns.chunks_mut(16).map(|c| c.join(",")).collect();
            writeln!(w, "\t\t\t{}", lines.join(",\n\t\t\t"))?;
            writeln!(w, "\t\t</NodeSet>")?;
        }
        if b.faces.is_empty() {
            continue;
        }
        writeln!(w, "\t\t<Surface name=\"{}\">", b.name)?;
        let mut id = 1;
        for (_, faces) in boundary_face_groups(mesh, bi) {
            for f in faces {
                let tag = match f.len() {
                    3 => "tri3",
                    4 => "quad4",
                    6 => "tri6",
                    _ => "quad8",
                };
                let s: Vec<String> = f.iter().map(|n| (n + 1).to_string()).collect();
                writeln!(w, "\t\t\t<{tag} id=\"{id}\">{}</{tag}>", s.join(","))?;
                id += 1;
            }
        }
        writeln!(w, "\t\t</Surface>")?;
    }
    writeln!(w, "\t</Mesh>")?;
    writeln!(w, "\t<MeshDomains>")?;
    for (name, t, _) in &sets {
        writeln!(
            w,
            "\t\t<SolidDomain name=\"{name}\" mat=\"{}\"/>",
            mesh.tissues[*t]
        )?;
    }
    writeln!(w, "\t</MeshDomains>")
}

/// A runnable FEBio analysis of a 3D mesh: "isotropic elastic" (or "neo-Hookean") materials
/// per tissue, zero displacements on node sets, a pressure on one surface ramped over one step,
/// and a plot file with displacement and stress.
#[derive(Clone, Debug, PartialEq)]
pub struct FebAnalysis {
    /// What the file is (a comment).
    pub title: String,
    /// `(E MPa, ν)` per tissue of the mesh.
    pub materials: Vec<(f64, f64)>,
    /// FEBio's compressible "neo-Hookean" with these `E`, `ν` instead of "isotropic elastic".
    pub neo_hookean: bool,
    /// Node sets held at zero and which of x, y, z.
    pub fixed: Vec<(String, [bool; 3])>,
    /// The surface the pressure acts on.
    pub pressure_surface: String,
    /// The pressure at the end of the step, MPa (positive pushes into the surface).
    pub pressure_mpa: f64,
    /// Node sets whose displacements go to the log file.
    pub log_node_sets: Vec<String>,
}

/// Writes `mesh` (3D) with `a` as a complete FEBio 4.0 input that FEBio runs as written:
/// Control (static, one step in `time_steps` increments), Material, Mesh, MeshDomains,
/// Boundary, Loads, LoadData and Output. FEBio solves it with large deformations (its
/// "isotropic elastic" is St Venant–Kirchhoff), which at an eye's strains under pressure
/// differs from the linear solution by about the strain.
///
/// # Errors
/// I/O errors; `InvalidInput` for a 2D mesh or a materials list that does not match.
pub fn write_feb_analysis(mesh: &Mesh, a: &FebAnalysis, w: &mut impl Write) -> io::Result<()> {
    if mesh.dim != 3 || a.materials.len() != mesh.tissues.len() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "an FEBio analysis needs a 3D mesh and one material per tissue",
        ));
    }
    writeln!(w, "<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>")?;
    writeln!(w, "<!-- {}; units {UNITS} -->", a.title)?;
    writeln!(w, "<febio_spec version=\"4.0\">")?;
    writeln!(w, "\t<Module type=\"solid\"/>")?;
    writeln!(w, "\t<Control>")?;
    writeln!(w, "\t\t<analysis>STATIC</analysis>")?;
    writeln!(w, "\t\t<time_steps>4</time_steps>")?;
    writeln!(w, "\t\t<step_size>0.25</step_size>")?;
    writeln!(w, "\t\t<plot_level>PLOT_MAJOR_ITRS</plot_level>")?;
    writeln!(w, "\t\t<output_level>OUTPUT_MAJOR_ITRS</output_level>")?;
    writeln!(w, "\t\t<time_stepper type=\"default\">")?;
    writeln!(w, "\t\t\t<max_retries>5</max_retries>")?;
    writeln!(w, "\t\t\t<opt_iter>10</opt_iter>")?;
    writeln!(w, "\t\t\t<dtmin>0.01</dtmin>")?;
    writeln!(w, "\t\t\t<dtmax>0.25</dtmax>")?;
    writeln!(w, "\t\t</time_stepper>")?;
    writeln!(w, "\t\t<solver type=\"solid\">")?;
    writeln!(
        w,
        "\t\t\t<symmetric_stiffness>symmetric</symmetric_stiffness>"
    )?;
    writeln!(w, "\t\t\t<max_refs>15</max_refs>")?;
    writeln!(w, "\t\t\t<dtol>0.001</dtol>")?;
    writeln!(w, "\t\t\t<etol>0.01</etol>")?;
    writeln!(w, "\t\t\t<rtol>0</rtol>")?;
    writeln!(w, "\t\t</solver>")?;
    writeln!(w, "\t</Control>")?;
    writeln!(w, "\t<Material>")?;
    let present: Vec<bool> = (0..mesh.tissues.len())
        .map(|t| {
            mesh.blocks
                .iter()
                .any(|b| b.tissue.iter().any(|&x| x as usize == t))
        })
        .collect();
    for (i, t) in mesh.tissues.iter().enumerate() {
        if !present[i] {
            continue;
        }
        let (e, nu) = a.materials[i];
        writeln!(
            w,
            "\t\t<material id=\"{}\" name=\"{t}\" type=\"{}\">",
            i + 1,
            if a.neo_hookean {
                "neo-Hookean"
            } else {
                "isotropic elastic"
            }
        )?;
        writeln!(
            w,
            "\t\t\t<density>{:e}</density>",
            material(t).density_tonne_mm3()
        )?;
        writeln!(w, "\t\t\t<E>{e}</E>\n\t\t\t<v>{nu}</v>")?;
        writeln!(w, "\t\t</material>")?;
    }
    writeln!(w, "\t</Material>")?;
    feb_mesh_sections(mesh, w)?;
    writeln!(w, "\t<Boundary>")?;
    for (set, dofs) in &a.fixed {
        writeln!(
            w,
            "\t\t<bc name=\"{set}\" type=\"zero displacement\" node_set=\"{set}\">"
        )?;
        for (k, d) in ["x", "y", "z"].iter().enumerate() {
            writeln!(w, "\t\t\t<{d}_dof>{}</{d}_dof>", u8::from(dofs[k]))?;
        }
        writeln!(w, "\t\t</bc>")?;
    }
    writeln!(w, "\t</Boundary>")?;
    writeln!(w, "\t<Loads>")?;
    writeln!(
        w,
        "\t\t<surface_load name=\"pressure\" type=\"pressure\" surface=\"{}\">",
        a.pressure_surface
    )?;
    writeln!(w, "\t\t\t<pressure lc=\"1\">{}</pressure>", a.pressure_mpa)?;
    writeln!(w, "\t\t\t<symmetric_stiffness>1</symmetric_stiffness>")?;
    writeln!(w, "\t\t\t<linear>0</linear>")?;
    writeln!(w, "\t\t</surface_load>")?;
    writeln!(w, "\t</Loads>")?;
    writeln!(w, "\t<LoadData>")?;
    writeln!(w, "\t\t<load_controller id=\"1\" type=\"loadcurve\">")?;
    writeln!(w, "\t\t\t<interpolate>LINEAR</interpolate>")?;
    writeln!(
        w,
        "\t\t\t<points>\n\t\t\t\t<pt>0,0</pt>\n\t\t\t\t<pt>1,1</pt>\n\t\t\t</points>"
    )?;
    writeln!(w, "\t\t</load_controller>")?;
    writeln!(w, "\t</LoadData>")?;
    writeln!(w, "\t<Output>")?;
    writeln!(w, "\t\t<plotfile type=\"febio\">")?;
    for v in ["displacement", "stress", "reaction forces"] {
        writeln!(w, "\t\t\t<var type=\"{v}\"/>")?;
    }
    writeln!(w, "\t\t</plotfile>")?;
    if !a.log_node_sets.is_empty() {
        writeln!(w, "\t\t<logfile>")?;
        for s in &a.log_node_sets {
            writeln!(
                w,
                "\t\t\t<node_data data=\"ux;uy;uz\" node_set=\"{s}\" file=\"{s}.txt\"/>"
            )?;
        }
        writeln!(w, "\t\t</logfile>")?;
    }
    writeln!(w, "\t</Output>")?;
    writeln!(w, "</febio_spec>")
}

#[cfg(test)]
mod inp_tests {
    use super::*;

    /// Every number of the .inp fits CalculiX's 20-character fields, and reads back to within
    /// 12 significant digits.
    #[test]
    fn inp_numbers_fit_twenty_characters() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -12.345678901234567,
            1.2383900928792572e-2,
            1.2345678901234567e-5,
            -9.876543210987654e-300,
            1.1e-9,
            f64::MAX,
            f64::MIN_POSITIVE,
        ] {
            let s = inp_num(x);
            assert!(s.len() <= 20, "{x}: {s}");
            let back: f64 = s.parse().unwrap();
            assert!((back - x).abs() <= 1e-11 * x.abs(), "{x}: {s}");
        }
        let model = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
        let d = crate::domain::Domain::from_model(&model).unwrap();
        let m = crate::mesh2::mesh2(
            &d,
            &crate::mesh2::Mesh2Options {
                size: 2.0,
                ..Default::default()
            },
        )
        .unwrap();
        let mut out = Vec::new();
        write_inp(&m.mesh, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        for line in text.lines().filter(|l| !l.starts_with('*')) {
            for field in line.split(',') {
                let f = field.trim();
                if f.parse::<f64>().is_ok() {
                    assert!(f.len() <= 20, "{line}");
                }
            }
        }
        assert!(text.contains("*HYPERELASTIC, OGDEN, N=2"));
    }
}
