//! Quadratic elements of the revolved mesh: one mid-edge node per distinct edge, on the true
//! geometry by a rule of the edge alone (the parent module's docs), so that elements of every
//! kind sharing an edge share its mid node.

use std::collections::HashMap;

use rayon::prelude::*;

use super::sweep::Rings;
use crate::mesh2::Mesh2;
use crate::types::CellBlock;
use crate::MeshError;

/// Quadratic blocks (Wedge15, Pyr13, Tet10) from the linear ones: one mid-edge node per
/// distinct edge of any element, placed by the rule of the module documentation, so that
/// elements of every kind that share an edge share its mid node; returns the blocks and the
/// sorted edge keys (`min << 32 | max`), whose index `i` is node `corner nodes + i`.
pub(super) fn quadratic(
    linear: &[CellBlock],
    nodes: &mut Vec<[f64; 3]>,
    m2: &Mesh2,
    rings: &Rings,
    sector: f64,
    rz: &[[f64; 2]],
) -> Result<(Vec<CellBlock>, Vec<u64>), MeshError> {
    let key = |p: u32, q: u32| (u64::from(p.min(q)) << 32) | u64::from(p.max(q));
    let mut keys: Vec<u64> = linear
        .iter()
        .flat_map(|blk| {
            let (nn, pairs) = (blk.kind().nodes(), blk.kind().edges());
            blk.conn
                .par_chunks(nn)
                .flat_map_iter(move |t| pairs.iter().map(move |&(a, b)| key(t[a], t[b])))
                .collect::<Vec<u64>>()
        })
        .collect();
    keys.par_sort_unstable();
    keys.dedup();
    let corner = nodes.len();
    if (corner + keys.len()) as u64 > u64::from(u32::MAX) {
        return Err(MeshError::TooLarge {
            estimate: linear.iter().map(|b| b.len() as u64).sum(),
            limit: u32::MAX as u64,
        });
    }
    // 3D node -> 2D node and angle.
    let nc = rz.len();
    let mut owner = vec![0u32; corner];
    for v in 0..nc {
        let b = rings.base[v] as usize;
        owner[b..b + rings.len(v)].fill(v as u32);
    }
    let theta = |id: u32| -> Option<f64> {
        let v = owner[id as usize] as usize;
        let n = rings.count[v];
        (n != 0).then(|| sector * f64::from(id - rings.base[v]) / f64::from(n))
    };
    let edge2: HashMap<u64, usize> = m2
        .edge_nodes
        .iter()
        .enumerate()
        .map(|(e, &[p, q])| (key(p, q), e))
        .collect();
    let mid_angle = |a: f64, b: f64| {
        let d = (b - a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        a + 0.5 * d
    };
    let placed: Vec<Result<[f64; 3], String>> = keys
        .par_iter()
        .map(|&k| {
            let (p, q) = ((k >> 32) as u32, k as u32);
            let (vp, vq) = (owner[p as usize], owner[q as usize]);
            let (tp, tq) = (theta(p), theta(q));
            let (r, z) = if vp == vq {
                (rz[vp as usize][0], rz[vp as usize][1])
            } else {
                let e = edge2
                    .get(&key(vp, vq))
                    .ok_or_else(|| format!("nodes {vp} and {vq} share no 2D edge"))?;
                let m = m2.edge_mid[*e];
                (m[0], m[1])
            };
            let th = match (tp, tq) {
                (Some(a), Some(b)) => mid_angle(a, b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => 0.0,
            };
            Ok([r * th.cos(), r * th.sin(), z])
        })
        .collect();
    for p in placed {
        nodes.push(p.map_err(MeshError::Internal)?);
    }
    let blocks = linear
        .iter()
        .map(|blk| {
            let kind = blk.kind();
            let (nc, pairs) = (kind.nodes(), kind.edges());
            let mut out = CellBlock::new(kind.quadratic_of());
            out.conn = blk
                .conn
                .par_chunks(nc)
                .flat_map_iter(|t| {
                    t.iter().copied().chain(pairs.iter().map(|&(a, b)| {
                        let i = keys.binary_search(&key(t[a], t[b])).unwrap_or(0);
                        (corner + i) as u32
                    }))
                })
                .collect();
            out.tissue = blk.tissue.clone();
            out
        })
        .collect();
    Ok((blocks, keys))
}
