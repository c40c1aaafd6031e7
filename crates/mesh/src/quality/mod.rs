//! Mesh quality per tissue, computed from a [`Mesh`] alone (so a mesh read back from another
//! mesher is reported the same way).
//!
//! Measures (on the corner nodes; quadratic elements also get the sign of their Jacobian at
//! the corners, the centroid and the integration points):
//!
//! * **angles** — triangles: interior angles; tetrahedra and wedges: dihedral angles between
//!   faces (planar face normals; a wedge's quadrilateral face uses the normal of its
//!   diagonals' cross product);
//! * **aspect ratio** — triangles `R / (2 r)`, tetrahedra `R / (3 r)` (circumradius over
//!   inradius, normalised so the equilateral element is 1); wedges and pyramids longest over
//!   shortest edge;
//! * **scaled Jacobian** — the smallest corner value `det(e₁, e₂, e₃) / (|e₁||e₂||e₃|)` (2D:
//!   `sin` of the corner angle), divided by its value for the regular element (tetrahedron
//!   `1/√2`, triangle and right equilateral wedge `sin 60°`) and capped at 1; negative means
//!   inverted (Knupp, "Achieving finite element mesh quality via optimization of the Jacobian
//!   matrix norm and associated quantities", IJNME 48, 2000);
//! * **distribution** — the elements below 5°, 10° and 15° and below a scaled Jacobian of 0.1
//!   and 0.2, for all of them and for those within 1 mm of the axis (where a revolved mesh's
//!   worst elements gather), since the single worst element says little about a mesh;
//! * **volume** — 3D: the sum of element volumes; 2D: area and the Pappus volume
//!   `2π Σ A r̄` of the triangles, each compared with the reference when given.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

mod elements;
mod quadratic;
#[cfg(test)]
mod tests;

use crate::types::{CellKind, Mesh};
use elements::{element_quality, ElemQ};
pub(crate) use quadratic::quadratic_positive;

/// Quality of one tissue (or of the whole mesh).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TissueQuality {
    /// Tissue name (`all` for the total).
    pub name: String,
    /// Elements.
    pub elements: usize,
    /// Nodes used by those elements (corner and mid-side).
    pub nodes: usize,
    /// Smallest angle, degrees (triangle angle in 2D, dihedral angle in 3D).
    pub min_angle_deg: f64,
    /// Largest angle, degrees.
    pub max_angle_deg: f64,
    /// Worst (largest) aspect ratio.
    pub worst_aspect_ratio: f64,
    /// Worst (smallest) scaled Jacobian.
    pub worst_scaled_jacobian: f64,
    /// Elements whose Jacobian is not positive somewhere it was checked.
    pub inverted: usize,
    /// Elements whose smallest angle is below 5°, 10° and 15°.
    #[serde(default)]
    pub below_deg: [usize; 3],
    /// Elements whose scaled Jacobian is below 0.1 and 0.2.
    #[serde(default)]
    pub scaled_jacobian_below: [usize; 2],
    /// Elements whose centroid lies within 1 mm of the axis ([`NEAR_AXIS_MM`]).
    #[serde(default)]
    pub near_axis: usize,
    /// Of those, below 5°, 10° and 15°.
    #[serde(default)]
    pub near_axis_below_deg: [usize; 3],
    /// 2D: area, mm².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub area_mm2: Option<f64>,
    /// Volume, mm³ (3D: of the elements; 2D: Pappus volume of the triangles).
    pub volume_mm3: f64,
    /// Reference volume, mm³ (the model's Pappus volume for the meshed angle), when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_volume_mm3: Option<f64>,
    /// `(volume − reference) / reference`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_error: Option<f64>,
}

/// The angle thresholds of [`TissueQuality::below_deg`], degrees.
pub const ANGLE_THRESHOLDS_DEG: [f64; 3] = [5.0, 10.0, 15.0];
/// The scaled-Jacobian thresholds of [`TissueQuality::scaled_jacobian_below`].
pub const JACOBIAN_THRESHOLDS: [f64; 2] = [0.1, 0.2];
/// Elements this close to the axis (centroid radius, mm) are counted apart, since a
/// revolved mesh's worst elements gather there.
pub const NEAR_AXIS_MM: f64 = 1.0;

impl TissueQuality {
    /// Share of the elements below each of [`ANGLE_THRESHOLDS_DEG`].
    pub fn share_below_deg(&self) -> [f64; 3] {
        self.below_deg
            .map(|n| n as f64 / self.elements.max(1) as f64)
    }
    /// Share of the elements below each of [`JACOBIAN_THRESHOLDS`].
    pub fn share_scaled_jacobian_below(&self) -> [f64; 2] {
        self.scaled_jacobian_below
            .map(|n| n as f64 / self.elements.max(1) as f64)
    }
    /// Share of the elements near the axis below each of [`ANGLE_THRESHOLDS_DEG`].
    pub fn near_axis_share_below_deg(&self) -> [f64; 3] {
        self.near_axis_below_deg
            .map(|n| n as f64 / self.near_axis.max(1) as f64)
    }
}

/// The report: one row per tissue and a total.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct QualityReport {
    /// 2 or 3.
    pub dim: usize,
    /// Element kinds present.
    pub kinds: Vec<CellKind>,
    /// Total nodes of the mesh.
    pub nodes: usize,
    /// Total elements.
    pub elements: usize,
    /// Per tissue, in mesh order.
    pub tissues: Vec<TissueQuality>,
    /// All tissues together.
    pub total: TissueQuality,
}

#[derive(Clone, Copy)]
struct Acc {
    n: usize,
    below: [usize; 3],
    sj_below: [usize; 2],
    near: usize,
    near_below: [usize; 3],
    min_a: f64,
    max_a: f64,
    aspect: f64,
    sj: f64,
    inverted: usize,
    area: f64,
    volume: f64,
}

impl Default for Acc {
    fn default() -> Self {
        Self {
            n: 0,
            below: [0; 3],
            sj_below: [0; 2],
            near: 0,
            near_below: [0; 3],
            min_a: f64::INFINITY,
            max_a: 0.0,
            aspect: 0.0,
            sj: f64::INFINITY,
            inverted: 0,
            area: 0.0,
            volume: 0.0,
        }
    }
}

impl Acc {
    fn add(&mut self, q: ElemQ) {
        self.n += 1;
        let near = q.axis_r < NEAR_AXIS_MM;
        self.near += usize::from(near);
        for (k, &t) in ANGLE_THRESHOLDS_DEG.iter().enumerate() {
            let b = usize::from(q.min_angle < t);
            self.below[k] += b;
            if near {
                self.near_below[k] += b;
            }
        }
        for (k, &t) in JACOBIAN_THRESHOLDS.iter().enumerate() {
            self.sj_below[k] += usize::from(q.sj < t);
        }
        self.min_a = self.min_a.min(q.min_angle);
        self.max_a = self.max_a.max(q.max_angle);
        self.aspect = self.aspect.max(q.aspect);
        self.sj = self.sj.min(q.sj);
        self.inverted += usize::from(q.inverted);
        self.area += q.area;
        self.volume += q.volume;
    }
    fn merge(mut self, o: Acc) -> Acc {
        self.n += o.n;
        self.near += o.near;
        for k in 0..3 {
            self.below[k] += o.below[k];
            self.near_below[k] += o.near_below[k];
        }
        for k in 0..2 {
            self.sj_below[k] += o.sj_below[k];
        }
        self.min_a = self.min_a.min(o.min_a);
        self.max_a = self.max_a.max(o.max_a);
        self.aspect = self.aspect.max(o.aspect);
        self.sj = self.sj.min(o.sj);
        self.inverted += o.inverted;
        self.area += o.area;
        self.volume += o.volume;
        self
    }
}

/// The quality report of `mesh`; `reference` gives the expected volume (mm³) per tissue name
/// (for a 2D mesh the volume of the full revolution; for a 3D sector the sector's share).
pub fn quality(mesh: &Mesh, reference: Option<&BTreeMap<String, f64>>) -> QualityReport {
    use rayon::prelude::*;
    let nt = mesh.tissues.len();
    let mut accs = vec![Acc::default(); nt];
    let mut used: Vec<Vec<bool>> = vec![vec![false; mesh.nodes.len()]; nt];
    let mut kinds = Vec::new();
    for blk in &mesh.blocks {
        let kind = blk.kind();
        if !kinds.contains(&kind) {
            kinds.push(kind);
        }
        let nn = kind.nodes();
        let part: Vec<Acc> = blk
            .conn
            .par_chunks(nn * 4096)
            .zip(blk.tissue.par_chunks(4096))
            .map(|(conn, tis)| {
                let mut a = vec![Acc::default(); nt];
                let mut p = [[0.0; 3]; 15];
                for (e, &t) in tis.iter().enumerate() {
                    let el = &conn[e * nn..(e + 1) * nn];
                    for (k, &i) in el.iter().enumerate() {
                        p[k] = mesh.nodes[i as usize];
                    }
                    a[t as usize].add(element_quality(kind, &p[..nn]));
                }
                a
            })
            .reduce(
                || vec![Acc::default(); nt],
                |x, y| x.into_iter().zip(y).map(|(a, b)| a.merge(b)).collect(),
            );
        for (a, b) in accs.iter_mut().zip(part) {
            *a = a.merge(b);
        }
        for (e, &t) in blk.tissue.iter().enumerate() {
            for &i in blk.element(e) {
                used[t as usize][i as usize] = true;
            }
        }
    }
    let row = |name: &str, a: &Acc, nodes: usize, refv: Option<f64>| TissueQuality {
        name: name.to_string(),
        elements: a.n,
        nodes,
        min_angle_deg: if a.n > 0 { a.min_a } else { 0.0 },
        max_angle_deg: a.max_a,
        worst_aspect_ratio: a.aspect,
        worst_scaled_jacobian: if a.n > 0 { a.sj } else { 0.0 },
        inverted: a.inverted,
        below_deg: a.below,
        scaled_jacobian_below: a.sj_below,
        near_axis: a.near,
        near_axis_below_deg: a.near_below,
        area_mm2: (mesh.dim == 2).then_some(a.area),
        volume_mm3: a.volume,
        reference_volume_mm3: refv,
        volume_error: refv.map(|r| (a.volume - r) / r),
    };
    let mut tissues = Vec::with_capacity(nt);
    let mut total = Acc::default();
    let mut ref_total = Some(0.0);
    for (t, a) in accs.iter().enumerate() {
        let name = &mesh.tissues[t];
        let refv = reference.and_then(|r| r.get(name.as_str()).copied());
        ref_total = match (ref_total, refv) {
            (Some(s), Some(v)) => Some(s + v),
            _ => None,
        };
        tissues.push(row(name, a, used[t].iter().filter(|u| **u).count(), refv));
        total = total.merge(*a);
    }
    let all_used = (0..mesh.nodes.len())
        .filter(|&i| used.iter().any(|u| u[i]))
        .count();
    QualityReport {
        dim: mesh.dim,
        kinds,
        nodes: mesh.nodes.len(),
        elements: mesh.num_elements(),
        total: row(
            "all",
            &total,
            all_used,
            ref_total.filter(|_| reference.is_some()),
        ),
        tissues,
    }
}

impl QualityReport {
    /// The report as a text table (one row per tissue and the total).
    pub fn table(&self) -> String {
        let angle = if self.dim == 2 { "angle" } else { "dihedral" };
        let mut s = format!(
            "{:<13} {:>10} {:>10} {:>8} {:>8} {:>8} {:>8} {:>12} {:>12} {:>9}\n",
            "tissue",
            "elements",
            "nodes",
            format!("min {angle}").chars().take(8).collect::<String>(),
            format!("max {angle}").chars().take(8).collect::<String>(),
            "aspect",
            "s.jac",
            "volume mm3",
            "Pappus mm3",
            "error %"
        );
        for t in self.tissues.iter().chain(std::iter::once(&self.total)) {
            s.push_str(&format!(
                "{:<13} {:>10} {:>10} {:>8.2} {:>8.2} {:>8.3} {:>8.3} {:>12.4} {:>12} {:>9}\n",
                t.name,
                t.elements,
                t.nodes,
                t.min_angle_deg,
                t.max_angle_deg,
                t.worst_aspect_ratio,
                t.worst_scaled_jacobian,
                t.volume_mm3,
                t.reference_volume_mm3
                    .map_or("-".into(), |v| format!("{v:.4}")),
                t.volume_error
                    .map_or("-".into(), |v| format!("{:.4}", 100.0 * v)),
            ));
        }
        s
    }
}
