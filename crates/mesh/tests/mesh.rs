//! Analytic, conformity, orientation and bad-input tests of the mesher.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::f64::consts::PI;

use eyeforge_core::Point2;
use eyeforge_mesh::domain::Domain;
use eyeforge_mesh::mesh2::{mesh2, Mesh2, Mesh2Options};
use eyeforge_mesh::mesh3::{revolve, Elements, Mesh3Options};
use eyeforge_mesh::quality::quality;
use eyeforge_mesh::{CellKind, Mesh, MeshError};
use eyeforge_model::{schematic, Model, SchematicEye};

fn rectangle(r: f64, h: f64) -> Domain {
    let p = [
        Point2::new(0.0, 0.0),
        Point2::new(r, 0.0),
        Point2::new(r, h),
        Point2::new(0.0, h),
    ];
    Domain::from_polygon("t", &p).unwrap()
}

/// Half disk of radius `r` centred at the origin, `k` arc samples.
fn half_disk(r: f64, k: usize) -> Domain {
    let mut p: Vec<Point2> = (0..=k)
        .map(|i| {
            let a = PI * i as f64 / k as f64;
            Point2::new(r * a.sin(), -r * a.cos())
        })
        .collect();
    p[0] = Point2::new(0.0, -r);
    p[k] = Point2::new(0.0, r);
    Domain::from_polygon("t", &p).unwrap()
}

fn navarro() -> Model {
    schematic(SchematicEye::Navarro, None).unwrap()
}

fn m2(d: &Domain, size: f64, order: usize) -> Mesh2 {
    mesh2(
        d,
        &Mesh2Options {
            size,
            order,
            ..Default::default()
        },
    )
    .unwrap()
}

fn m3(m: &Mesh2, size: f64, order: usize, elements: Elements, sector: f64) -> Mesh {
    revolve(
        m,
        &Mesh3Options {
            size,
            order,
            elements,
            sector_deg: sector,
            ..Default::default()
        },
    )
    .unwrap()
}

fn total_volume(m: &Mesh) -> f64 {
    quality(m, None).total.volume_mm3
}

/// With the same segments everywhere (`graded: false`), the revolution of a rectangle is
/// the inscribed prism of the cylinder, exactly.
#[test]
fn rectangle_revolves_to_the_inscribed_prism_of_a_cylinder() {
    let (r, h) = (2.0, 3.0);
    let d = rectangle(r, h);
    let mesh = m2(&d, 0.4, 1);
    // 2D Pappus volume of the triangles is exact for straight boundaries.
    let q2 = quality(&mesh.mesh, None);
    assert!(
        (q2.total.volume_mm3 - PI * r * r * h).abs() < 1e-9 * PI * r * r * h,
        "{} {:?}",
        q2.total.volume_mm3,
        q2.total.area_mm2
    );
    assert!((q2.total.area_mm2.unwrap() - r * h).abs() < 1e-12);
    assert!(
        q2.total.min_angle_deg >= 25.0 - 1e-9,
        "{}",
        q2.total.min_angle_deg
    );
    for elements in [Elements::Tet, Elements::Wedge] {
        for n in [8usize, 32, 128] {
            let m = revolve(
                &mesh,
                &Mesh3Options {
                    segments: Some(n),
                    elements,
                    graded: false,
                    ..Default::default()
                },
            )
            .unwrap();
            let exact = 0.5 * n as f64 * r * r * (2.0 * PI / n as f64).sin() * h;
            let v = total_volume(&m);
            assert!(
                (v - exact).abs() < 1e-9 * exact,
                "{elements:?} n={n}: {v} vs {exact}"
            );
        }
    }
    // The cylinder itself is approached as the segments grow.
    let errs: Vec<f64> = [8usize, 32, 128]
        .iter()
        .map(|&n| {
            let m = revolve(
                &mesh,
                &Mesh3Options {
                    segments: Some(n),
                    graded: false,
                    ..Default::default()
                },
            )
            .unwrap();
            (total_volume(&m) - PI * r * r * h).abs()
        })
        .collect();
    assert!(
        errs[1] < errs[0] / 10.0 && errs[2] < errs[1] / 10.0,
        "{errs:?}"
    );
}

#[test]
fn half_disk_converges_to_the_sphere() {
    let r = 5.0;
    let d = half_disk(r, 4000);
    let exact = 4.0 / 3.0 * PI * r.powi(3);
    let mut errs2 = Vec::new();
    let mut errs3 = Vec::new();
    for size in [1.0, 0.5, 0.25] {
        let m = m2(&d, size, 1);
        let q = quality(&m.mesh, None);
        assert!(
            q.total.min_angle_deg >= 25.0 - 1e-9,
            "{}",
            q.total.min_angle_deg
        );
        errs2.push((q.total.volume_mm3 - exact).abs() / exact);
        let v = total_volume(&m3(&m, size, 1, Elements::Tet, 360.0));
        errs3.push((v - exact).abs() / exact);
    }
    assert!(errs2[2] < errs2[0] && errs2[2] < 1e-3, "{errs2:?}");
    assert!(
        errs3[1] < errs3[0] && errs3[2] < errs3[1] && errs3[2] < 2e-3,
        "{errs3:?}"
    );
}

#[test]
fn quadratic_mid_nodes_lie_on_the_sphere_and_on_the_circles() {
    let r = 5.0;
    let d = half_disk(r, 2000);
    let m = m2(&d, 1.0, 2);
    // 2D: every node of the curved boundary edges (corners and mid-sides) on the circle.
    let b = m.mesh.boundary("t_outside").unwrap();
    for &n in &b.nodes {
        let p = m.mesh.nodes[n as usize];
        let e = ((p[0] * p[0] + p[1] * p[1]).sqrt() - r).abs();
        assert!(e < 1e-6, "node {n} off the circle by {e}");
    }
    // Straight midpoints would be off by about r (1 - cos(h / 2r)) ~ 0.025 mm: the mid-nodes
    // are really curved. Tetrahedra, and wedges with pyramids at the axis.
    for elements in [Elements::Tet, Elements::Wedge] {
        let m3d = m3(&m, 1.0, 2, elements, 360.0);
        let b3 = m3d.boundary("t_outside").unwrap();
        let mut worst: f64 = 0.0;
        for &n in &b3.nodes {
            let p = m3d.nodes[n as usize];
            worst = worst.max(((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r).abs());
        }
        assert!(worst < 1e-6, "3D boundary node off the sphere by {worst}");
        // Ring edges: the mid-node of an edge between two nodes of equal (r, z) lies on their
        // circle.
        let kinds: Vec<CellKind> = m3d.blocks.iter().map(|b| b.kind()).collect();
        let want: &[CellKind] = if elements == Elements::Tet {
            &[CellKind::Tet10]
        } else {
            &[CellKind::Wedge15, CellKind::Pyr13, CellKind::Tet10]
        };
        assert_eq!(kinds, want);
        let rad = |p: [f64; 3]| (p[0] * p[0] + p[1] * p[1]).sqrt();
        let mut ring_edges = 0;
        for blk in &m3d.blocks {
            let kind = blk.kind();
            for e in 0..blk.len() {
                let el = blk.element(e);
                for (j, &(a, b)) in kind.edges().iter().enumerate() {
                    let (pa, pb) = (m3d.nodes[el[a] as usize], m3d.nodes[el[b] as usize]);
                    let pm = m3d.nodes[el[kind.corners() + j] as usize];
                    if pa[2] == pb[2] && (rad(pa) - rad(pb)).abs() < 1e-12 && rad(pa) > 0.0 {
                        assert!((rad(pm) - rad(pa)).abs() < 1e-9 && pm[2] == pa[2]);
                        ring_edges += 1;
                    }
                    // Every mid node lies between its edge's ends.
                    let d = |p: [f64; 3], q: [f64; 3]| {
                        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2))
                            .sqrt()
                    };
                    let l = d(pa, pb);
                    assert!(d(pm, pa) < l && d(pm, pb) < l, "{kind:?} edge {j}");
                }
            }
        }
        assert!(ring_edges > 1000);
        let q = quality(&m3d, None);
        assert_eq!(q.total.inverted, 0, "{elements:?}");
    }
}

/// Faces of 3D elements keyed by sorted corner nodes: (count, tissues).
fn face_map(m: &Mesh) -> HashMap<Vec<u32>, Vec<(u16, u32, u8)>> {
    let mut faces: HashMap<Vec<u32>, Vec<(u16, u32, u8)>> = HashMap::new();
    let mut g = 0u32;
    for blk in &m.blocks {
        let kind = blk.kind();
        for e in 0..blk.len() {
            let el = blk.element(e);
            for s in 0..kind.sides() {
                let f = kind.face(s);
                let nc = match f.len() {
                    4 | 8 => 4,
                    n => n.min(3),
                };
                let nc = if m.dim == 2 { 2 } else { nc };
                let mut k: Vec<u32> = f[..nc].iter().map(|&i| el[i]).collect();
                k.sort_unstable();
                faces
                    .entry(k)
                    .or_default()
                    .push((blk.tissue[e], g, s as u8));
            }
            g += 1;
        }
    }
    faces
}

/// Elements sharing a face (by its corners) share all of its nodes, mid nodes included.
fn check_shared_face_nodes(m: &Mesh) {
    let mut all: HashMap<Vec<u32>, Vec<u32>> = HashMap::new();
    for blk in &m.blocks {
        let kind = blk.kind();
        for e in 0..blk.len() {
            let el = blk.element(e);
            for s in 0..kind.sides() {
                let f = kind.face(s);
                let nc = match (m.dim, f.len()) {
                    (2, _) => 2,
                    (_, 4 | 8) => 4,
                    (_, n) => n.min(3),
                };
                let mut k: Vec<u32> = f[..nc].iter().map(|&i| el[i]).collect();
                k.sort_unstable();
                let mut full: Vec<u32> = f.iter().map(|&i| el[i]).collect();
                full.sort_unstable();
                if let Some(prev) = all.insert(k.clone(), full.clone()) {
                    assert_eq!(prev, full, "face {k:?}: its elements disagree on its nodes");
                }
            }
        }
    }
}

fn check_conformity(m: &Mesh, outer: &[&str]) {
    check_shared_face_nodes(m);
    let faces = face_map(m);
    let named: HashMap<(u32, u8), &str> = m
        .boundaries
        .iter()
        .flat_map(|b| {
            b.faces
                .iter()
                .map(move |f| ((f.element, f.side), b.name.as_str()))
        })
        .collect();
    let mut boundary_faces = 0;
    for (k, owners) in &faces {
        assert!(owners.len() <= 2, "face {k:?} in {} elements", owners.len());
        if owners.len() == 1 {
            // On the outer boundary (or the axis in 2D): in one of the outer sets.
            let (_, e, s) = owners[0];
            let name = named
                .get(&(e, s))
                .unwrap_or_else(|| panic!("boundary face {k:?} of element {e} is in no named set"));
            assert!(outer.contains(name), "boundary face in `{name}`");
            boundary_faces += 1;
        } else if owners[0].0 != owners[1].0 {
            // An interface: exactly one of the two sides is in a named set.
            let a = named.get(&(owners[0].1, owners[0].2));
            let b = named.get(&(owners[1].1, owners[1].2));
            assert!(
                a.is_some() != b.is_some(),
                "interface face {k:?}: {a:?} {b:?}"
            );
        }
    }
    // Every named face is a real face of its element and used once.
    let total_named: usize = m.boundaries.iter().map(|b| b.faces.len()).sum();
    assert_eq!(total_named, named.len());
    let outer_named: usize = m
        .boundaries
        .iter()
        .filter(|b| outer.contains(&b.name.as_str()))
        .map(|b| b.faces.len())
        .sum();
    assert_eq!(outer_named, boundary_faces);
    // No duplicated node.
    let set: HashSet<[u64; 3]> = m
        .nodes
        .iter()
        .map(|p| p.map(|x| (x + 0.0).to_bits()))
        .collect();
    assert_eq!(set.len(), m.nodes.len(), "duplicated node coordinates");
    // Tissue sets cover every element once (tissue ids are valid).
    for blk in &m.blocks {
        assert!(blk.tissue.iter().all(|&t| (t as usize) < m.tissues.len()));
        assert_eq!(blk.conn.len(), blk.len() * blk.kind().nodes());
    }
}

#[test]
fn navarro_2d_conforms_and_keeps_thin_layers() {
    let model = navarro();
    let d = Domain::from_model(&model).unwrap();
    for order in [1, 2] {
        let m = m2(&d, 1.0, order);
        check_conformity(&m.mesh, &["anterior_cornea", "outer_sclera", "axis"]);
        assert_eq!(quality(&m.mesh, None).total.inverted, 0);
    }
    // At least 3 elements through the cornea and the sclera on the axis, even at 2 mm.
    let m = m2(&d, 2.0, 1);
    let on_axis = |lo: f64, hi: f64| {
        m.mesh.nodes[..m.corner_nodes]
            .iter()
            .filter(|p| p[0] == 0.0 && p[1] > lo + 1e-9 && p[1] < hi - 1e-9)
            .count()
    };
    let cct = model.measurements.central_corneal_thickness.unwrap();
    assert!(
        on_axis(0.0, cct) >= 2,
        "cornea: {} inner axis nodes",
        on_axis(0.0, cct)
    );
    let al = model.measurements.axial_length.unwrap();
    let pst = model.measurements.sclera_thickness_posterior.unwrap();
    assert!(on_axis(al - pst, al) >= 2);
    // Interfaces shared node for node: each chain's nodes belong to both tissues' triangles.
    let blk = &m.mesh.blocks[0];
    let mut used: Vec<HashSet<u16>> = vec![HashSet::new(); m.mesh.nodes.len()];
    for e in 0..blk.len() {
        for &n in blk.element(e) {
            used[n as usize].insert(blk.tissue[e]);
        }
    }
    let lens = m.mesh.tissues.iter().position(|t| t == "lens").unwrap() as u16;
    let aq = m.mesh.tissues.iter().position(|t| t == "aqueous").unwrap() as u16;
    let b = m.mesh.boundary("lens_aqueous").unwrap();
    for &n in &b.nodes {
        assert!(used[n as usize].contains(&lens) && used[n as usize].contains(&aq));
    }
    // Angle: nearly every triangle meets the minimum angle (input corners cannot).
    let mut bad = 0;
    for e in 0..blk.len() {
        let el = blk.element(e);
        let p: Vec<[f64; 3]> = el.iter().map(|&i| m.mesh.nodes[i as usize]).collect();
        for k in 0..3 {
            let (o, u, v) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
            let (a, b) = ([u[0] - o[0], u[1] - o[1]], [v[0] - o[0], v[1] - o[1]]);
            let c = (a[0] * b[0] + a[1] * b[1])
                / ((a[0] * a[0] + a[1] * a[1]).sqrt() * (b[0] * b[0] + b[1] * b[1]).sqrt());
            if c.acos().to_degrees() < 25.0 - 1e-9 {
                bad += 1;
                break;
            }
        }
    }
    assert!(
        (bad as f64) < 0.01 * blk.len() as f64,
        "{bad} of {} triangles below 25 deg",
        blk.len()
    );
}

#[test]
fn navarro_3d_conforms_with_positive_elements_in_every_variant() {
    let model = navarro();
    let d = Domain::from_model(&model).unwrap();
    let refs: BTreeMap<String, f64> = model
        .tissues
        .iter()
        .map(|t| (t.name.to_string(), t.volume_mm3))
        .collect();
    for (order, elements, sector) in [
        (1, Elements::Tet, 360.0),
        (2, Elements::Tet, 360.0),
        (1, Elements::Wedge, 360.0),
        (1, Elements::Tet, 60.0),
        (1, Elements::Wedge, 45.0),
        (2, Elements::Wedge, 360.0),
        (2, Elements::Wedge, 45.0),
    ] {
        let m = m2(&d, 1.5, order);
        let m = m3(&m, 1.5, order, elements, sector);
        let outer: &[&str] = if sector < 360.0 {
            &[
                "anterior_cornea",
                "outer_sclera",
                "sector_start",
                "sector_end",
            ]
        } else {
            &["anterior_cornea", "outer_sclera"]
        };
        check_conformity(&m, outer);
        let r: BTreeMap<String, f64> = refs
            .iter()
            .map(|(k, v)| (k.clone(), v * sector / 360.0))
            .collect();
        let q = quality(&m, Some(&r));
        assert_eq!(q.total.inverted, 0, "{order} {elements:?} {sector}");
        assert!(q.total.worst_scaled_jacobian > 0.0);
        for t in &q.tissues {
            assert!(
                t.volume_error.unwrap().abs() < 0.01,
                "{}: {:?} ({order} {elements:?} {sector})",
                t.name,
                t.volume_error
            );
        }
        // Axis nodes are not duplicated: one node per axis point.
        let axis: Vec<&[f64; 3]> = m
            .nodes
            .iter()
            .filter(|p| p[0] == 0.0 && p[1] == 0.0)
            .collect();
        let zs: HashSet<u64> = axis.iter().map(|p| p[2].to_bits()).collect();
        assert_eq!(zs.len(), axis.len());
    }
}

#[test]
fn bad_domains_are_rejected_with_the_reason() {
    let model = navarro();
    // Missing tissue referenced by chains.
    let mut m = model.clone();
    m.tissues.retain(|t| t.name != "lens");
    let e = Domain::from_model(&m).unwrap_err().to_string();
    assert!(e.contains("lens"), "{e}");
    // A required tissue absent altogether.
    let mut m = model.clone();
    m.tissues.retain(|t| t.name != "cornea");
    assert!(Domain::from_model(&m)
        .unwrap_err()
        .to_string()
        .contains("cornea"));
    // Open region: a chain end moved.
    let mut m = model.clone();
    let c = m
        .chains
        .iter()
        .position(|c| c.left == "lens" || c.right == "lens")
        .unwrap();
    let last = m.chains[c].samples.len() - 1;
    m.chains[c].samples[last].y += 0.3;
    let e = Domain::from_model(&m).unwrap_err().to_string();
    assert!(e.contains("open") || e.contains("cross"), "{e}");
    // Overlap: pull an interior sample of the lens/aqueous chain deep into the cornea.
    let mut m = model.clone();
    let c = m
        .chains
        .iter()
        .position(|c| {
            (c.left == "lens" && c.right == "aqueous") || (c.left == "aqueous" && c.right == "lens")
        })
        .unwrap();
    let k = m.chains[c].samples.len() / 2;
    m.chains[c].samples[k].y -= 3.5;
    let e = Domain::from_model(&m).unwrap_err().to_string();
    assert!(e.contains("cross") || e.contains("overlap"), "{e}");
    // Element limit: estimated before meshing.
    let d = Domain::from_model(&model).unwrap();
    let t = std::time::Instant::now();
    let e = mesh2(
        &d,
        &Mesh2Options {
            size: 0.001,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, MeshError::TooLarge { .. }), "{e}");
    assert!(t.elapsed().as_secs_f64() < 5.0);
    // Far below the model's scale the boundary samples alone would not fit in memory: refused
    // from the tissue areas before any discretisation, with a lower bound in the message.
    let e = mesh2(
        &d,
        &Mesh2Options {
            size: 1e-7,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(e, MeshError::TooFine { at_least, .. } if at_least > 1e16),
        "{e}"
    );
    assert!(
        e.to_string().contains("at least") && e.is_bad_input(),
        "{e}"
    );
    let e = mesh2(
        &d,
        &Mesh2Options {
            size: 0.0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("--size"), "{e}");
}

/// The graded revolution (the default) of the five schematic eyes: no element below 5°
/// dihedral, none inverted, no clustering of poor elements at the axis, and outside the thin
/// walls at most 1 % below 10°, at 1 mm with the automatic segments and the workbench's 16
/// and 24, and at 0.5 mm. Scaled Jacobians below 0.1 are allowed only in 0.1 % of the
/// elements: where two boundaries of the model meet at about 11° (Gullstrand's lens and
/// iris), the 2D triangle itself is that thin.
#[test]
fn graded_revolution_is_good_everywhere_and_at_the_axis() {
    use eyeforge_mesh::quality::TissueQuality;
    let eyes = [
        SchematicEye::Gullstrand,
        SchematicEye::Navarro,
        SchematicEye::LiouBrennan,
        SchematicEye::Atchison,
        SchematicEye::Arizona,
    ];
    let mut cases: Vec<(SchematicEye, f64, Option<usize>)> = Vec::new();
    for eye in eyes {
        for seg in [None, Some(16), Some(24)] {
            cases.push((eye, 1.0, seg));
        }
    }
    cases.push((SchematicEye::Navarro, 0.5, None));
    cases.push((SchematicEye::Gullstrand, 0.5, Some(16)));
    for (eye, size, segments) in cases {
        let model = schematic(eye, None).unwrap();
        let d = Domain::from_model(&model).unwrap();
        let m = revolve(
            &m2(&d, size, 1),
            &Mesh3Options {
                size,
                segments,
                ..Default::default()
            },
        )
        .unwrap();
        let q = quality(&m, None);
        let case = format!("{eye:?} at {size} mm, segments {segments:?}");
        let t = &q.total;
        assert_eq!(t.below_deg[0], 0, "{case}: {} below 5 deg", t.below_deg[0]);
        assert!(t.min_angle_deg >= 5.0, "{case}: {}", t.min_angle_deg);
        assert_eq!(t.inverted, 0, "{case}");
        assert!(
            t.scaled_jacobian_below[0] as f64 <= 1e-3 * t.elements as f64,
            "{case}: {} of {} below a scaled Jacobian of 0.1",
            t.scaled_jacobian_below[0],
            t.elements
        );
        // No clustering at the axis: its share below 10 deg is no worse than the mesh's.
        assert!(t.near_axis > 0, "{case}");
        let (axis, all) = (t.near_axis_share_below_deg()[1], t.share_below_deg()[1]);
        assert!(axis <= all + 1e-4, "{case}: {axis} near the axis vs {all}");
        let bulk: Vec<&TissueQuality> = q
            .tissues
            .iter()
            .filter(|t| ["lens", "aqueous", "vitreous", "ciliary_body"].contains(&t.name.as_str()))
            .collect();
        assert_eq!(bulk.len(), 4, "{case}");
        for b in bulk {
            assert!(
                b.share_below_deg()[1] <= 0.01,
                "{case}: {} has {:.3} % below 10 deg",
                b.name,
                100.0 * b.share_below_deg()[1]
            );
        }
    }
}
