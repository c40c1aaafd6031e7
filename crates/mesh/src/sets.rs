//! The named sets an analysis needs besides the tissue interfaces, derived from a mesh's
//! boundaries (so a mesh read back from Gmsh gets them too):
//!
//! * `corneal_apex`, `posterior_pole` — the node of `anterior_cornea` and of `outer_sclera`
//!   nearest the axis (on it in a revolved mesh): where displacements are read and the
//!   support of an inflation test goes;
//! * `equator` — the nodes of `outer_sclera` farthest from the axis (in a revolved mesh the
//!   ring of one 2D node);
//! * `optic_nerve_head` — the faces of `outer_sclera` within [`ONH_RADIUS_MM`] of the axis
//!   (in an axisymmetric model the disc sits at the posterior pole, not 15° nasal of it);
//! * `inner_shell` — every face between the corneo-scleral shell (cornea, sclera) and the
//!   tissues inside it: the wall the intraocular pressure acts on.
//!
//! Node-only sets have no faces; the writers give them an NSET / NodeSet only.

use eyeforge_core::Tissue;

use crate::types::{Boundary, Face, Mesh};

/// Radius of the optic nerve head, mm: a disc area of 2.7 mm² (Jonas et al., "Morphometry of
/// the human optic nerve head", Invest Ophthalmol Vis Sci 29:1151, 1988), diameter 1.85 mm.
pub const ONH_RADIUS_MM: f64 = 0.93;

/// The marker of a derived set in [`Boundary::other`].
pub const SET: &str = "set";

fn radius(mesh: &Mesh, n: u32) -> f64 {
    let p = mesh.nodes[n as usize];
    if mesh.dim == 2 {
        p[0].abs()
    } else {
        p[0].hypot(p[1])
    }
}

/// The sets of the module documentation that `mesh`'s boundaries allow (none without an
/// `anterior_cornea` or `outer_sclera`).
pub fn analysis_sets(mesh: &Mesh) -> Vec<Boundary> {
    let mut out = Vec::new();
    let node_set = |name: &str, owner: &str, nodes: Vec<u32>| Boundary {
        name: name.into(),
        owner: owner.into(),
        other: SET.into(),
        faces: Vec::new(),
        nodes,
    };
    let nearest_axis = |b: &Boundary| -> Option<u32> {
        b.nodes
            .iter()
            .copied()
            .min_by(|&x, &y| radius(mesh, x).total_cmp(&radius(mesh, y)))
    };
    if let Some(n) = mesh.boundary("anterior_cornea").and_then(nearest_axis) {
        out.push(node_set("corneal_apex", Tissue::Cornea.name(), vec![n]));
    }
    if let Some(outer) = mesh.boundary("outer_sclera") {
        if let Some(n) = nearest_axis(outer) {
            out.push(node_set("posterior_pole", Tissue::Sclera.name(), vec![n]));
        }
        let r_max = outer
            .nodes
            .iter()
            .map(|&n| radius(mesh, n))
            .fold(0.0, f64::max);
        let ring: Vec<u32> = outer
            .nodes
            .iter()
            .copied()
            .filter(|&n| radius(mesh, n) >= r_max * (1.0 - 1e-9))
            .collect();
        if !ring.is_empty() {
            out.push(node_set("equator", Tissue::Sclera.name(), ring));
        }
        let disc: Vec<Face> = outer
            .faces
            .iter()
            .copied()
            .filter(|&f| {
                mesh.face_nodes(f)
                    .iter()
                    .all(|&n| radius(mesh, n) <= ONH_RADIUS_MM)
            })
            .collect();
        if !disc.is_empty() {
            out.push(with_nodes(
                mesh,
                "optic_nerve_head",
                Tissue::Sclera.name(),
                disc,
            ));
        }
    }
    let shell = [Tissue::Cornea, Tissue::Sclera].map(Tissue::name);
    let mut inner: Vec<Face> = mesh
        .boundaries
        .iter()
        .filter(|b| {
            shell.contains(&b.owner.as_str())
                && b.other
                    .tissue()
                    .is_some_and(|t| !shell.contains(&t.as_str()) && t != SET)
        })
        .flat_map(|b| b.faces.iter().copied())
        .collect();
    inner.sort_unstable();
    inner.dedup();
    if !inner.is_empty() {
        out.push(with_nodes(mesh, "inner_shell", "*", inner));
    }
    out
}

fn with_nodes(mesh: &Mesh, name: &str, owner: &str, faces: Vec<Face>) -> Boundary {
    let nodes = mesh.nodes_of_faces(&faces);
    Boundary {
        name: name.into(),
        owner: owner.into(),
        other: SET.into(),
        faces,
        nodes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::mesh2::{mesh2, Mesh2Options};
    use crate::mesh3::{revolve, Mesh3Options};

    /// On the revolved Navarro eye: the apex and pole on the axis at the ends of the globe,
    /// the equator a ring at the largest radius, the disc within its radius, and the inner
    /// shell the union of the shell's inner interfaces.
    #[test]
    fn the_sets_are_where_the_anatomy_says() {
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
        let m = revolve(
            &m2,
            &Mesh3Options {
                size: 1.0,
                ..Default::default()
            },
        )
        .unwrap();
        let sets = analysis_sets(&m);
        let get = |n: &str| sets.iter().find(|b| b.name == n).unwrap();
        let apex = m.nodes[get("corneal_apex").nodes[0] as usize];
        let pole = m.nodes[get("posterior_pole").nodes[0] as usize];
        assert_eq!((apex[0], apex[1]), (0.0, 0.0));
        assert_eq!((pole[0], pole[1]), (0.0, 0.0));
        // The globe's two ends: every node lies between them along the axis.
        let (lo, hi) = (apex[2].min(pole[2]), apex[2].max(pole[2]));
        assert!(m
            .nodes
            .iter()
            .all(|p| p[2] >= lo - 1e-9 && p[2] <= hi + 1e-9));
        let eq = get("equator");
        assert!(eq.nodes.len() >= 16, "{}", eq.nodes.len());
        let z0 = m.nodes[eq.nodes[0] as usize][2];
        assert!(eq.nodes.iter().all(|&n| m.nodes[n as usize][2] == z0));
        let onh = get("optic_nerve_head");
        assert!(!onh.faces.is_empty());
        assert!(onh.nodes.iter().all(|&n| radius(&m, n) <= ONH_RADIUS_MM));
        let inner = get("inner_shell");
        let want: usize = [
            "cornea_aqueous",
            "sclera_aqueous",
            "sclera_vitreous",
            "sclera_ciliary_body",
        ]
        .iter()
        .filter_map(|n| m.boundary(n))
        .map(|b| b.faces.len())
        .sum();
        assert!(m.boundary("cornea_aqueous").is_some() && m.boundary("sclera_vitreous").is_some());
        let shell_faces: usize = m
            .boundaries
            .iter()
            .filter(|b| ["cornea", "sclera"].contains(&b.owner.as_str()))
            .filter(|b| {
                b.other
                    .tissue()
                    .is_some_and(|t| !["cornea", "sclera"].contains(&t.as_str()))
            })
            .map(|b| b.faces.len())
            .sum();
        assert!(inner.faces.len() >= want && inner.faces.len() == shell_faces);
    }
}
