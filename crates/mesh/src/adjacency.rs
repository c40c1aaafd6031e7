//! Named boundaries of any conforming multi-material mesh, found from element adjacency.
//!
//! The meshers of this crate build their boundary sets from the model's chains as they go;
//! a mesh made elsewhere (Gmsh's unstructured tetrahedra, read back by the pipeline) only has
//! elements and a tissue per element. [`boundaries_from_adjacency`] gives it the same sets:
//! every face (3D) or edge (2D) is keyed by its sorted corner nodes; a key seen once lies on
//! the outside of the mesh, a key seen twice with two different tissues on an interface, and
//! each is named by [`boundary_name`] (`anterior_cornea`, `outer_sclera`, `cornea_aqueous`…)
//! with its faces taken from the side of the owning tissue, as in the revolved meshes.

use std::collections::{BTreeMap, HashMap};

use eyeforge_core::Side;

use crate::types::{boundary_name, Boundary, Face, Mesh};
use crate::MeshError;

/// The named boundaries of `mesh` from its element adjacency (see the module doc).
///
/// # Errors
/// [`MeshError::BadDomain`] when a face is shared by more than two elements (the mesh is not
/// a manifold partition of its domain).
pub fn boundaries_from_adjacency(mesh: &Mesh) -> Result<Vec<Boundary>, MeshError> {
    // Sorted corner nodes of a face -> the (element, side, tissue) that have it.
    let mut seen: HashMap<Vec<u32>, Vec<(u32, u8, u16)>> = HashMap::new();
    let mut element = 0u32;
    for blk in &mesh.blocks {
        let kind = blk.kind();
        let corners_of_side: Vec<Vec<usize>> = (0..kind.sides())
            .map(|s| {
                let f = kind.face(s);
                // Corner nodes of the face: 2 for an edge, 3 or 4 for a face.
                let n = match (kind.dim(), f.len()) {
                    (2, _) => 2,
                    (_, 6) => 3,
                    (_, 8) => 4,
                    (_, n) => n,
                };
                f[..n].to_vec()
            })
            .collect();
        for e in 0..blk.len() {
            let nodes = blk.element(e);
            for (s, c) in corners_of_side.iter().enumerate() {
                let mut key: Vec<u32> = c.iter().map(|&i| nodes[i]).collect();
                key.sort_unstable();
                seen.entry(key)
                    .or_default()
                    .push((element, s as u8, blk.tissue[e]));
            }
            element += 1;
        }
    }
    let tissue = |t: u16| Side::from(mesh.tissues[t as usize].as_str());
    let mut sets: BTreeMap<String, Boundary> = BTreeMap::new();
    let mut add = |a: Side, b: Side, face: Face| {
        let (name, owner, other) = boundary_name(&a, &b);
        sets.entry(name.clone())
            .or_insert_with(|| Boundary {
                name,
                owner: owner.to_string(),
                other,
                faces: Vec::new(),
                nodes: Vec::new(),
            })
            .faces
            .push(face);
    };
    for (key, users) in &seen {
        match users.as_slice() {
            [(e, s, t)] => add(
                tissue(*t),
                Side::Outside,
                Face {
                    element: *e,
                    side: *s,
                },
            ),
            [(e0, s0, t0), (e1, s1, t1)] if t0 != t1 => {
                // Faces from the side of the tissue that owns the boundary.
                let (_, owner, _) = boundary_name(&tissue(*t0), &tissue(*t1));
                let (e, s) = if tissue(*t0) == owner {
                    (*e0, *s0)
                } else {
                    (*e1, *s1)
                };
                add(
                    tissue(*t0),
                    tissue(*t1),
                    Face {
                        element: e,
                        side: s,
                    },
                );
            }
            [_, _] => {}
            more => {
                return Err(MeshError::BadDomain(format!(
                    "a face with nodes {key:?} is shared by {} elements",
                    more.len()
                )))
            }
        }
    }
    let mut out: Vec<Boundary> = sets.into_values().collect();
    for b in &mut out {
        b.faces.sort_unstable();
        b.nodes = mesh.nodes_of_faces(&b.faces);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::mesh2::{mesh2, Mesh2Options};
    use crate::mesh3::{revolve, Mesh3Options};

    /// On a revolved mesh of a schematic eye, the adjacency sets equal the mesher's own sets
    /// for every boundary that is not the axis or a sector cut.
    #[test]
    fn adjacency_sets_match_the_revolved_mesh() {
        let model = eyeforge_model::schematic(eyeforge_model::SchematicEye::Navarro, None).unwrap();
        let d = Domain::from_model(&model).unwrap();
        let m2 = mesh2(
            &d,
            &Mesh2Options {
                size: 1.0,
                ..Default::default()
            },
        )
        .unwrap();
        let m3 = revolve(
            &m2,
            &Mesh3Options {
                size: 1.0,
                ..Default::default()
            },
        )
        .unwrap();
        let found = boundaries_from_adjacency(&m3).unwrap();
        let own: Vec<&Boundary> = m3
            .boundaries
            .iter()
            .filter(|b| !matches!(b.other, Side::Axis | Side::Cut))
            .collect();
        assert!(own.len() >= 5, "{}", own.len());
        assert_eq!(found.len(), own.len());
        for b in own {
            let f = found
                .iter()
                .find(|x| x.name == b.name)
                .unwrap_or_else(|| panic!("no {}", b.name));
            assert_eq!(f.owner, b.owner, "{}", b.name);
            assert_eq!(f.faces, b.faces, "{}", b.name);
            assert_eq!(f.nodes, b.nodes, "{}", b.name);
        }
        let names: Vec<&str> = found.iter().map(|b| b.name.as_str()).collect();
        assert!(names.contains(&"anterior_cornea") && names.contains(&"outer_sclera"));
    }

    #[test]
    fn a_face_in_three_elements_is_refused() {
        let mut mesh = Mesh {
            dim: 2,
            nodes: vec![[0.0; 3]; 5],
            tissues: vec!["lens".into()],
            ..Default::default()
        };
        let mut b = crate::CellBlock::new(crate::CellKind::Tri3);
        for c in [[0, 1, 2], [1, 0, 3], [0, 1, 4]] {
            b.conn.extend_from_slice(&c);
            b.tissue.push(0);
        }
        mesh.blocks.push(b);
        assert!(matches!(
            boundaries_from_adjacency(&mesh),
            Err(MeshError::BadDomain(_))
        ));
    }
}
