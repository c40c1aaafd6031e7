//! The graded rings of the revolution: how many segments each 2D corner node's ring takes (the
//! levels `…, N/4, N/2, N, 2N, …` of the parent module's docs).

use super::Mesh3Options;
use crate::mesh2::Mesh2;

/// Levels above `N` a ring may take (×2 each).
pub const FINER_LEVELS: usize = 6;
/// Longest arc of a ring segment over the node's 2D edge length: the prisms of equilateral
/// triangles split into tetrahedra keep dihedral angles above 16° up to this height.
pub const MAX_ARC_OVER_EDGE: f64 = 3.0;

/// `n` rounded up to the nearest `m · 2^k` with `coarsest ≤ m < 2 coarsest`, so that the
/// rings can halve toward the axis down to `m` segments (full revolution, coarsest 4:
/// 76 → 80 → 40 → 20 → 10 → 5).
fn halvable(n: usize, coarsest: usize) -> usize {
    let coarsest = coarsest.max(1);
    (0..21)
        .filter_map(|k| {
            let m = n.div_ceil(1 << k).max(coarsest);
            (m < 2 * coarsest).then_some(m << k)
        })
        .min()
        .unwrap_or(n)
}

/// Segments of every 2D corner node's ring (0 for a node on the axis): the graded levels of
/// the module documentation.
pub fn ring_counts(m2: &Mesh2, opt: &Mesh3Options) -> Vec<u32> {
    let nc = m2.corner_nodes;
    let rz = &m2.mesh.nodes[..nc];
    let r_max = rz.iter().map(|p| p[0]).fold(0.0, f64::max);
    let mut nmax = opt.segments_for(r_max);
    if opt.graded && opt.segments.is_none() {
        nmax = halvable(nmax, opt.coarsest()).min(1 << 20);
    }
    let (levels, at_n) = opt.levels(nmax);
    let on_axis = |v: usize| rz[v][0] == 0.0;
    // Mean and shortest length of the 2D edges at each node.
    let mut len = vec![(0.0f64, 0u32); nc];
    let mut shortest = vec![f64::INFINITY; nc];
    for &[p, q] in &m2.edge_nodes {
        let (p, q) = (p as usize, q as usize);
        if p >= nc || q >= nc {
            continue;
        }
        let l = (rz[p][0] - rz[q][0]).hypot(rz[p][1] - rz[q][1]);
        for v in [p, q] {
            len[v].0 += l;
            len[v].1 += 1;
            shortest[v] = shortest[v].min(l);
        }
    }
    let sector = opt.sector_deg.to_radians();
    let mut level: Vec<usize> = (0..nc)
        .map(|v| {
            if on_axis(v) || len[v].1 == 0 || !opt.graded {
                return at_n;
            }
            let h = len[v].0 / f64::from(len[v].1);
            let target = sector * rz[v][0] / h;
            // Up to N: the level nearest in ratio (the finer on a tie).
            let near = (0..=at_n)
                .min_by(|&a, &b| {
                    let da = (levels[a] as f64 / target).ln().abs();
                    let db = (levels[b] as f64 / target).ln().abs();
                    da.total_cmp(&db).then(b.cmp(&a))
                })
                .unwrap_or(at_n);
            // Beyond: as fine as an arc of MAX_ARC_OVER_EDGE shortest edges needs.
            let needle = sector * rz[v][0] / (MAX_ARC_OVER_EDGE * shortest[v]);
            let enough = (0..levels.len())
                .find(|&i| levels[i] as f64 >= needle)
                .unwrap_or(levels.len() - 1);
            near.max(enough)
        })
        .collect();
    // Neighbours differ by one level at most: raise (refine) the coarser end until stable.
    loop {
        let mut changed = false;
        for &[p, q] in &m2.edge_nodes {
            let (p, q) = (p as usize, q as usize);
            if p >= nc || q >= nc || on_axis(p) || on_axis(q) {
                continue;
            }
            if level[p] + 1 < level[q] {
                level[p] = level[q] - 1;
                changed = true;
            } else if level[q] + 1 < level[p] {
                level[q] = level[p] - 1;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    (0..nc)
        .map(|v| {
            if on_axis(v) {
                0
            } else {
                levels[level[v]] as u32
            }
        })
        .collect()
}
