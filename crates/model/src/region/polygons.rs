//! Step 7 of the [module doc](super): **regions**. Each tissue's polygon is the cycle of its
//! chains' samples, oriented counter-clockwise in `(r, z)`, so two tissues sharing a chain share
//! its vertices exactly. A tissue whose polygon is not simple falls back to the straight
//! feature polylines of its chains (warned), then to the raster boundary of its chains (cell
//! edges, its junctions back on their grid vertices in every chain that ends there, warned); if
//! still not simple, or split, or with a hole, it is an [`ModelError::Assembly`] error.

use std::collections::HashMap;

use eyeforge_core::Point2;
use eyeforge_geometry::revolve_region;

use super::raster::{label_name, Label, Raster};
use super::trace::RawChain;
use super::{Chain, ChainKind, ChainRef, TissueRegion};
use crate::spec::TISSUES;
use crate::ModelError;

/// Segments of the trial revolution that checks a polygon: the fewest that
/// [`revolve_region`] takes, as only its validation of the polygon is wanted.
const CHECK_SEGMENTS: usize = 3;

/// The tissue polygons from the `chains` of the raster chains `raw` (see the module doc),
/// in [`TISSUES`] order; a fallback changes the chains of the tissue, and of its neighbours
/// at its junctions.
pub(super) fn polygons(
    r: &Raster,
    raw: &[RawChain],
    chains: &mut [Chain],
    warnings: &mut Vec<String>,
) -> Result<Vec<TissueRegion>, ModelError> {
    let mut tissues = Vec::new();
    let mut linear_tried = [false; TISSUES.len()];
    // 0: not tried; 1: the simplified raster boundary tried; 2: the exact one too.
    let mut raster_tried = [0u8; TISSUES.len()];
    // The tissue tried next, as an index of Label::TISSUES: a fallback restarts from the first.
    let mut k = 0;
    while k < TISSUES.len() {
        let l = Label::TISSUES[k];
        let refs = cycle_of(raw, l)?;
        if refs.is_empty() {
            k += 1;
            continue;
        }
        let poly = polygon_of(chains, &refs);
        match revolve_region(&poly, CHECK_SEGMENTS) {
            Ok(_) => {
                tissues.push(TissueRegion {
                    name: label_name(l).to_string(),
                    polygon: poly,
                    chains: refs,
                });
                k += 1;
            }
            Err(e) if !linear_tried[k] => {
                linear_tried[k] = true;
                warnings.push(format!(
                    "{}: spline boundary not simple ({e}); straight feature polylines used for its chains",
                    label_name(l)
                ));
                to_feature_polylines(chains, &refs);
                // Restart: earlier tissues may share the changed chains.
                tissues.clear();
                k = 0;
            }
            Err(e) if raster_tried[k] == 0 => {
                raster_tried[k] = 1;
                warnings.push(format!(
                    "{}: feature polyline boundary not simple ({e}); the raster boundary, simplified within {RASTER_SIMPLIFY_CELLS} cells, is used for its chains",
                    label_name(l)
                ));
                to_raster_boundary(r, raw, chains, &refs, Some(RASTER_SIMPLIFY_CELLS * r.h));
                tissues.clear();
                k = 0;
            }
            Err(e) if raster_tried[k] == 1 => {
                raster_tried[k] = 2;
                warnings.push(format!(
                    "{}: simplified raster boundary not simple ({e}); the exact raster boundary is used for its chains",
                    label_name(l)
                ));
                to_raster_boundary(r, raw, chains, &refs, None);
                tissues.clear();
                k = 0;
            }
            Err(e) => {
                return Err(ModelError::Assembly {
                    tissue: label_name(l).into(),
                    message: format!(
                        "its boundary is not a simple polygon ({e}); check the contours near it"
                    ),
                    at: None,
                    at_px: Vec::new(),
                })
            }
        }
    }
    Ok(tissues)
}

/// The first fallback: the spline chains of a tissue (`refs`) become the straight polylines
/// through their feature points.
fn to_feature_polylines(chains: &mut [Chain], refs: &[ChainRef]) {
    for cr in refs {
        let c = &mut chains[cr.chain];
        if c.kind == ChainKind::Spline {
            c.kind = ChainKind::Polyline;
            c.samples = c.features.clone();
        }
    }
}

/// The raster fallback's simplification tolerance, in raster cells: the staircase of cell edges
/// becomes straight runs within the raster's own error, so that the surfaces and meshes of the
/// tissue are not made of cell-sized edges (its exact staircase is the last resort).
const RASTER_SIMPLIFY_CELLS: f64 = 0.75;

/// The last fallbacks: the chains of a tissue (`refs`) become its raster boundary, simplified
/// (Douglas–Peucker) within `tolerance` mm when given, else exact (simple by construction).
fn to_raster_boundary(
    r: &Raster,
    raw: &[RawChain],
    chains: &mut [Chain],
    refs: &[ChainRef],
    tolerance: Option<f64>,
) {
    // Its junctions go back to their raster vertices, in every chain that ends there (a chain
    // of another tissue keeps its sampled shape as a polyline).
    let mut ends: HashMap<(usize, usize), Point2> = HashMap::new();
    for cr in refs {
        let v = &raw[cr.chain].verts;
        for e in [v[0], *v.last().unwrap()] {
            ends.insert(e, r.vertex(e.0, e.1));
        }
    }
    for (k, c) in chains.iter_mut().enumerate() {
        if refs.iter().any(|cr| cr.chain == k) {
            if c.kind != ChainKind::Axis {
                c.kind = ChainKind::Polyline;
                c.spline = None;
                let exact: Vec<Point2> =
                    raw[k].verts.iter().map(|&(i, j)| r.vertex(i, j)).collect();
                c.samples = match tolerance {
                    Some(tol) => crate::model::rdp(&exact, tol)
                        .into_iter()
                        .map(|i| exact[i])
                        .collect(),
                    None => exact,
                };
            }
        } else if c.kind == ChainKind::Spline {
            let v = &raw[k].verts;
            if !(ends.contains_key(&v[0]) || ends.contains_key(v.last().unwrap())) {
                continue;
            }
            c.kind = ChainKind::Polyline;
            c.spline = None;
        }
        let v = &raw[k].verts;
        let n = c.samples.len();
        if let Some(p) = ends.get(&v[0]) {
            c.samples[0] = *p;
        }
        if let Some(p) = ends.get(v.last().unwrap()) {
            c.samples[n - 1] = *p;
        }
        if c.kind == ChainKind::Polyline {
            c.features = c.samples.clone();
        }
    }
}

/// The chains around label `l`, in order, each in the direction that leaves `l` on its left.
fn cycle_of(raw: &[RawChain], l: Label) -> Result<Vec<ChainRef>, ModelError> {
    let mut cand: Vec<(usize, bool)> = Vec::new();
    for (k, c) in raw.iter().enumerate() {
        if c.left == l {
            cand.push((k, false));
        } else if c.right == l {
            cand.push((k, true));
        }
    }
    if cand.is_empty() {
        return Ok(Vec::new());
    }
    let ends = |(k, rev): (usize, bool)| {
        let v = &raw[k].verts;
        if rev {
            (*v.last().unwrap(), v[0])
        } else {
            (v[0], *v.last().unwrap())
        }
    };
    let mut by_start: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (idx, c) in cand.iter().enumerate() {
        by_start.entry(ends(*c).0).or_default().push(idx);
    }
    let mut used = vec![false; cand.len()];
    let mut cycles: Vec<Vec<ChainRef>> = Vec::new();
    for s in 0..cand.len() {
        if used[s] {
            continue;
        }
        let mut cyc = Vec::new();
        let start = ends(cand[s]).0;
        let mut cur = s;
        loop {
            used[cur] = true;
            cyc.push(ChainRef {
                chain: cand[cur].0,
                reversed: cand[cur].1,
            });
            let e = ends(cand[cur]).1;
            if e == start {
                break;
            }
            let next = by_start
                .get(&e)
                .and_then(|v| v.iter().copied().find(|&i| !used[i]));
            match next {
                Some(n) => cur = n,
                None => {
                    return Err(ModelError::Assembly {
                        tissue: label_name(l).into(),
                        message: "its boundary does not close".into(),
                        at: None,
                        at_px: Vec::new(),
                    })
                }
            }
        }
        cycles.push(cyc);
    }
    if cycles.len() > 1 {
        return Err(ModelError::Assembly {
            tissue: label_name(l).into(),
            message: format!(
                "it has {} separate boundaries (split into pieces or with a hole); check the contours around it",
                cycles.len()
            ),
                    at: None,
            at_px: Vec::new(),
});
    }
    Ok(cycles.pop().unwrap_or_default())
}

/// The polygon of a cycle of chains: their samples, each chain's last dropped.
fn polygon_of(chains: &[Chain], refs: &[ChainRef]) -> Vec<Point2> {
    let mut out = Vec::new();
    for cr in refs {
        let s = &chains[cr.chain].samples;
        if cr.reversed {
            out.extend(s.iter().rev().take(s.len() - 1).copied());
        } else {
            out.extend(s.iter().take(s.len() - 1).copied());
        }
    }
    out
}
