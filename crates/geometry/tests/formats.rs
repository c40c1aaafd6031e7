//! STL / OBJ / PLY output of a revolved mesh parses back to the same mesh.

use eyeforge_core::{Point2, Point3};
use eyeforge_geometry::{revolve_region, TriMesh};

fn lens_like() -> TriMesh {
    // A lens-like region: two arcs meeting at the equator, closed along the axis.
    let mut region = vec![Point2::new(0.0, 0.0)];
    for k in 1..20 {
        let a = std::f64::consts::FRAC_PI_2 * k as f64 / 20.0;
        region.push(Point2::new(4.5 * a.sin(), 1.6 * (1.0 - a.cos())));
    }
    region.push(Point2::new(4.5, 1.6));
    for k in (1..20).rev() {
        let a = std::f64::consts::FRAC_PI_2 * k as f64 / 20.0;
        region.push(Point2::new(4.5 * a.sin(), 1.6 + 2.4 * a.cos()));
    }
    region.push(Point2::new(0.0, 4.0));
    revolve_region(&region, 40).unwrap()
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

fn f32_at(b: &[u8], o: usize) -> f32 {
    f32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

#[test]
fn stl_binary_parses_back() {
    let mesh = lens_like();
    let mut buf = Vec::new();
    mesh.write_stl_binary(&mut buf).unwrap();
    let f = mesh.triangles.len();
    assert_eq!(buf.len(), 84 + 50 * f);
    assert!(!buf.starts_with(b"solid"));
    assert_eq!(u32_at(&buf, 80) as usize, f);
    for (k, t) in mesh.triangles.iter().enumerate() {
        let o = 84 + 50 * k;
        let n = [f32_at(&buf, o), f32_at(&buf, o + 4), f32_at(&buf, o + 8)];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((len - 1.0).abs() < 1e-5);
        for (c, &vi) in t.iter().enumerate() {
            let v = mesh.vertices[vi as usize];
            for (d, x) in [v.x, v.y, v.z].into_iter().enumerate() {
                assert_eq!(f32_at(&buf, o + 12 + 12 * c + 4 * d), x as f32);
            }
        }
        // Outward: the normal points away from the axis side of the solid's centre (0, 0, 2).
        let v = mesh.vertices[t[0] as usize];
        let out = [v.x, v.y, v.z - 2.0];
        let dot: f64 = (0..3).map(|d| n[d] as f64 * out[d]).sum();
        assert!(
            dot > 0.0,
            "triangle {k} {t:?} normal {n:?} at {v} vol {}",
            mesh.volume()
        );
    }
}

#[test]
fn obj_parses_back_exactly() {
    let mesh = lens_like();
    let mut buf = Vec::new();
    mesh.write_obj(&mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let mut back = TriMesh::default();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.map(|s| s.parse().unwrap()).collect();
                back.vertices.push(Point3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let c: Vec<u32> = it.map(|s| s.parse::<u32>().unwrap() - 1).collect();
                back.triangles.push([c[0], c[1], c[2]]);
            }
            _ => {}
        }
    }
    assert_eq!(back, mesh);
}

#[test]
fn ply_binary_parses_back_exactly() {
    let mesh = lens_like();
    let mut buf = Vec::new();
    mesh.write_ply_binary(&mut buf).unwrap();
    let end = b"end_header\n";
    let pos = buf.windows(end.len()).position(|w| w == end).unwrap() + end.len();
    let header = std::str::from_utf8(&buf[..pos]).unwrap();
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    assert!(header.contains(&format!("element vertex {}\n", mesh.vertices.len())));
    assert!(header.contains(&format!("element face {}\n", mesh.triangles.len())));
    assert!(header.contains("property list uchar int vertex_indices\n"));
    let body = &buf[pos..];
    assert_eq!(
        body.len(),
        24 * mesh.vertices.len() + 13 * mesh.triangles.len()
    );
    let f64_at = |o: usize| f64::from_le_bytes(body[o..o + 8].try_into().unwrap());
    let mut back = TriMesh::default();
    for k in 0..mesh.vertices.len() {
        back.vertices.push(Point3::new(
            f64_at(24 * k),
            f64_at(24 * k + 8),
            f64_at(24 * k + 16),
        ));
    }
    let base = 24 * mesh.vertices.len();
    for k in 0..mesh.triangles.len() {
        let o = base + 13 * k;
        assert_eq!(body[o], 3);
        let i = |j: usize| {
            i32::from_le_bytes(body[o + 1 + 4 * j..o + 5 + 4 * j].try_into().unwrap()) as u32
        };
        back.triangles.push([i(0), i(1), i(2)]);
    }
    assert_eq!(back, mesh);
    assert_eq!(
        back.check_closed_manifold().unwrap().euler_characteristic,
        2
    );
}

#[test]
fn writers_reject_broken_meshes() {
    let broken = TriMesh {
        vertices: vec![Point3::origin()],
        triangles: vec![[0, 0, 7]],
    };
    assert!(broken.write_stl_binary(&mut Vec::new()).is_err());
    assert!(broken.write_obj(&mut Vec::new()).is_err());
    assert!(broken.write_ply_binary(&mut Vec::new()).is_err());
}
