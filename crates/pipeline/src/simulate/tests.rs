//! Tests of `eyeforge simulate`: inputs refused before any output, the frames, plots and
//! summary of a run.

use super::*;
use eyeforge_core::Point2;

fn sphere(r: f64) -> TriMesh {
    let n = 24;
    let region: Vec<Point2> = (0..=n)
        .map(|k| {
            let phi = std::f64::consts::PI * k as f64 / n as f64;
            Point2::new(
                if k == 0 || k == n { 0.0 } else { r * phi.sin() },
                -r * phi.cos(),
            )
        })
        .collect();
    eyeforge_geometry::revolve_region(&region, 32).unwrap()
}

fn pts(m: &TriMesh) -> Vec<V3> {
    m.vertices.iter().map(|p| p.coords).collect()
}

#[test]
fn section_of_a_sphere_is_a_closed_ring_on_it() {
    let m = sphere(2.0);
    let segs = section_segments(&pts(&m), &m.triangles);
    assert!(segs.len() >= 40, "{}", segs.len());
    for s in &segs {
        for &(x, z) in s {
            let r = x.hypot(z);
            assert!((r - 2.0).abs() < 0.05, "{r}");
        }
    }
    // Closed: every end point is shared by exactly two segments.
    let key = |p: (f64, f64)| ((p.0 * 1e9).round() as i64, (p.1 * 1e9).round() as i64);
    let mut ends: Vec<_> = segs.iter().flat_map(|s| [key(s[0]), key(s[1])]).collect();
    ends.sort_unstable();
    for w in ends.chunks(2) {
        assert_eq!(w[0], w[1]);
    }
}

#[test]
fn view_keeps_the_front_half_of_a_sphere() {
    let m = sphere(2.0);
    let x = pts(&m);
    let all: std::collections::BTreeSet<(u32, u32)> = m
        .triangles
        .iter()
        .flat_map(|t| (0..3).map(move |e| (t[e].min(t[(e + 1) % 3]), t[e].max(t[(e + 1) % 3]))))
        .collect();
    for (alpha, beta) in [(0.0, 0.0), (70.0, 20.0), (90.0, 45.0)] {
        let v = view_segments(&x, &m.triangles, alpha, beta);
        let frac = v.len() as f64 / all.len() as f64;
        assert!((0.45..0.6).contains(&frac), "{alpha} {beta}: {frac}");
        // Projection is orthographic and a rotation: every point stays within r = 2.
        for s in &v {
            for &(u, w) in s {
                assert!(u.hypot(w) <= 2.0 + 1e-9);
            }
        }
    }
    // α = β = 0 looks down the z axis from +z: the visible edges are those of the
    // triangles whose outward normal has a positive z.
    let v = view_segments(&x, &m.triangles, 0.0, 0.0);
    let front: std::collections::BTreeSet<(u32, u32)> = m
        .triangles
        .iter()
        .filter(|t| {
            let [a, b, c] = t.map(|i| x[i as usize]);
            (b - a).cross(&(c - a)).z > 0.0
        })
        .flat_map(|t| (0..3).map(move |e| (t[e].min(t[(e + 1) % 3]), t[e].max(t[(e + 1) % 3]))))
        .collect();
    assert_eq!(v.len(), front.len());
    for (s, &(a, b)) in v.iter().zip(&front) {
        assert_eq!(s[0], (x[a as usize].x, x[a as usize].y));
        assert_eq!(s[1], (x[b as usize].x, x[b as usize].y));
    }
}

#[test]
fn section_plot_draws_both_surfaces() {
    let m = sphere(2.0);
    let rest = pts(&m);
    let moved: Vec<V3> = rest
        .iter()
        .map(|p| p * 0.7 + V3::new(0.0, 0.0, 0.3))
        .collect();
    let (w, h) = (600, 400);
    let img = section_plot(&rest, &moved, &m.triangles, "t", w, h).unwrap();
    assert_eq!(img.len(), (w * h * 3) as usize);
    // Both panels (section on the left 2/5, wireframe on the right) show both surfaces.
    let count = |c: [u8; 3], right: bool| {
        img.chunks(3)
            .enumerate()
            .filter(|(k, p)| *p == c && ((*k as u32 % w) >= w * 2 / 5) == right)
            .count()
    };
    for right in [false, true] {
        let (red, grey) = (count([220, 30, 30], right), count([150, 150, 150], right));
        assert!(
            red > 300 && grey > 300,
            "right {right}: red {red}, grey {grey}"
        );
    }
    // The section's rings: the undeformed one reaches r = 2 mm, the deformed 1.4 mm.
    let segs = section_segments(&moved, &m.triangles);
    let rmax = segs
        .iter()
        .flatten()
        .map(|&(x, z)| x.hypot(z - 0.3))
        .fold(0.0, f64::max);
    assert!((rmax - 1.4).abs() < 1e-9, "{rmax}");
}

#[test]
fn energy_plot_and_pvd() {
    let rows: Vec<FrameRow> = (0..50)
        .map(|k| {
            let t = k as f64;
            let ke = (t * 0.3).sin().powi(2);
            FrameRow {
                frame: k,
                time_ms: t,
                kinetic_mj: ke,
                elastic_mj: 1.0 - ke,
                external_mj: 0.0,
                total_mj: 1.0,
                max_displacement_mm: 0.1 * t,
            }
        })
        .collect();
    let img = energy_plot(&rows, 500, 400).unwrap();
    assert_eq!(img.len(), 500 * 400 * 3);
    let kinetic = img.chunks(3).filter(|p| *p == [220, 50, 50]).count();
    assert!(kinetic > 100, "{kinetic}");
    let p = pvd(&[(0.0, "frames/a.vtu".into()), (1.5, "frames/b.vtu".into())]);
    assert_eq!(p.matches("<DataSet ").count(), 2);
    assert!(p.contains("timestep=\"1.5\"") && p.contains("file=\"frames/b.vtu\""));
}
