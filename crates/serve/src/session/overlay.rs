//! The manual feature points (picked, snapped, edited) and what is drawn over the image.

use super::*;
use eyeforge_pipeline::core::{Side, StructureName};

/// A feature point as the API shows it.
#[derive(Clone, Debug, Serialize)]
pub struct ManualPoint {
    /// Structure whose contour it belongs to.
    pub structure: StructureName,
    /// Index among that structure's manual points.
    pub index: usize,
    /// The point as picked, px.
    pub picked: [f64; 2],
    /// Where the model uses it: on the contour when snapped, else as picked, px.
    pub position: [f64; 2],
    /// Whether it snapped (within the snap radius of the contour).
    pub snapped: bool,
    /// Distance from the picked point to the nearest contour of the structure, px (absent
    /// before segmentation).
    pub distance_px: Option<f64>,
}

/// The symmetry axis on the image.
#[derive(Clone, Debug, Serialize)]
pub struct AxisView {
    /// Anterior corneal apex, px.
    pub apex: [f64; 2],
    /// Posterior pole, px.
    pub pole: [f64; 2],
    /// Unit direction toward the posterior pole.
    pub direction: [f64; 2],
    /// Angle of `direction`, degrees.
    pub angle_deg: f64,
    /// How it was found.
    pub method: String,
    /// Whether it was set by the user (`[axis] points`).
    pub manual: bool,
}

/// One boundary chain of the model drawn on the image.
#[derive(Clone, Debug, Serialize)]
pub struct ChainView {
    /// Index in the model's chains.
    pub id: usize,
    /// What is on one side (a tissue, `outside` or `axis`).
    pub left: Side,
    /// Tissue on the other side.
    pub right: Side,
    /// `spline`, `axis` or `polyline`.
    pub kind: eyeforge_pipeline::model::ChainKind,
    /// Sampled spline, px, on each drawn side of the axis.
    pub sides: Vec<Vec<[f64; 2]>>,
    /// The spline's knots (feature points), px, on each drawn side.
    pub knots: Vec<Vec<[f64; 2]>>,
}

/// What is drawn over the image after a model build: axis, splines, feature points.
#[derive(Clone, Debug, Serialize)]
pub struct Overlay {
    /// The axis (absent without a model).
    pub axis: Option<AxisView>,
    /// Scale, px/mm.
    pub px_per_mm: Option<f64>,
    /// Which half the profiles come from.
    pub half: Option<HalfChoice>,
    /// The boundary chains mapped into the image.
    pub chains: Vec<ChainView>,
    /// The manual feature points with their snapping.
    pub manual: Vec<ManualPoint>,
    /// Snap radius, px.
    pub snap_radius_px: f64,
    /// Why there is no model, when there is none.
    pub model_error: Option<String>,
    /// Where, image pixels, when one place is to blame (the page rings it).
    pub model_error_at: Vec<[f64; 2]>,
    /// The model's warnings.
    pub warnings: Vec<String>,
    /// Time of the last model build, ms.
    pub build_ms: Option<f64>,
}

impl Session {
    fn structure_polys(&self, structure: &str) -> Vec<Vec<Point2>> {
        self.history
            .current
            .as_ref()
            .and_then(|s| s.structure(structure))
            .map(|s| {
                s.contours
                    .iter()
                    .filter(|c| !c.hole && c.points.len() >= 3)
                    .map(|c| c.points.clone())
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Dai et al.'s snapping rule for a picked point, as [`eyeforge_pipeline::model::build`] applies it:
    /// [`snap_to_polyline`] against each contour of the structure within the snap radius;
    /// the nearest snapped position wins, else the point stays where it was picked.
    pub fn snap(&self, structure: &str, p: [f64; 2]) -> ([f64; 2], bool, Option<f64>) {
        let p = Point2::new(p[0], p[1]);
        let radius = self.inputs.model_spec.model.snap_radius_px;
        let mut best: Option<(Point2, f64)> = None;
        let mut nearest: Option<f64> = None;
        for poly in self.structure_polys(structure) {
            if let Some(n) = eyeforge_pipeline::geometry::nearest_on_polyline(p, &poly, true) {
                nearest = Some(nearest.map_or(n.distance, |d: f64| d.min(n.distance)));
            }
            let (q, snapped) = snap_to_polyline(p, &poly, true, radius);
            let d = (q - p).norm();
            if snapped && best.is_none_or(|b| d < b.1) {
                best = Some((q, d));
            }
        }
        match best {
            Some((q, _)) => ([q.x, q.y], true, nearest),
            None => ([p.x, p.y], false, nearest),
        }
    }

    /// The manual points with their snapping.
    pub fn manual_points(&self) -> Vec<ManualPoint> {
        let mut out = Vec::new();
        for (name, pts) in &self.inputs.features.0 {
            for (i, p) in pts.iter().enumerate() {
                let (position, snapped, distance_px) = self.snap(name, *p);
                out.push(ManualPoint {
                    structure: name.clone(),
                    index: i,
                    picked: *p,
                    position,
                    snapped,
                    distance_px,
                });
            }
        }
        out
    }

    fn check_point(&self, structure: &str, p: [f64; 2]) -> ApiResult<()> {
        if !STRUCTURES.contains(&structure) {
            return Err(ApiError::bad(format!(
                "unknown structure {structure:?}; known: {}",
                STRUCTURES.join(", ")
            )));
        }
        let img = self.need_image()?;
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(ApiError::bad(
                "the point is not finite; give x and y in pixels",
            ));
        }
        let (w, h) = (img.image.width as f64, img.image.height as f64);
        if p[0] < -0.5 || p[1] < -0.5 || p[0] > w - 0.5 || p[1] > h - 0.5 {
            return Err(ApiError::bad(format!(
                "point ({}, {}) lies outside the {w}×{h} image",
                p[0], p[1]
            )));
        }
        Ok(())
    }

    /// Adds a manual feature point and rebuilds the model; returns the point's index.
    ///
    /// # Errors
    /// 400 unknown structure or point outside the image; 409 while running.
    pub fn add_feature(&mut self, structure: &str, p: [f64; 2]) -> ApiResult<usize> {
        self.not_running()?;
        self.check_point(structure, p)?;
        let mut f = self.inputs.features.clone();
        let list = f.0.entry(StructureName::from(structure)).or_default();
        list.push(p);
        let index = list.len() - 1;
        self.apply_features(canonical_features(&f)?, "added")?;
        Ok(index)
    }

    /// Takes `features` and rebuilds; when that breaks a model that was being built (a point
    /// far off its contour), the edit is undone and refused at once, instead of every later
    /// model request answering 409 until the point is deleted.
    fn apply_features(&mut self, features: Features, what: &str) -> ApiResult<()> {
        let had_model = self.model().is_some();
        let before = std::mem::replace(&mut self.inputs.features, features);
        self.rebuild();
        if let (true, Some(e)) = (had_model, self.model_error().map(str::to_string)) {
            self.inputs.features = before;
            self.rebuild();
            return Err(ApiError::unprocessable(format!(
                "the point was not {what}: {e}"
            )));
        }
        Ok(())
    }

    /// Moves a manual feature point and rebuilds the model.
    ///
    /// # Errors
    /// 404 unknown point; as [`Session::add_feature`].
    pub fn move_feature(&mut self, structure: &str, index: usize, p: [f64; 2]) -> ApiResult<()> {
        self.not_running()?;
        self.check_point(structure, p)?;
        let mut f = self.inputs.features.clone();
        let slot = f
            .0
            .get_mut(structure)
            .and_then(|v| v.get_mut(index))
            .ok_or_else(|| ApiError::not_found(format!("no feature point {structure}/{index}")))?;
        *slot = p;
        self.apply_features(canonical_features(&f)?, "moved")
    }

    /// Deletes a manual feature point and rebuilds the model.
    ///
    /// # Errors
    /// 404 unknown point; 409 while running.
    pub fn delete_feature(&mut self, structure: &str, index: usize) -> ApiResult<()> {
        self.not_running()?;
        let mut f = self.inputs.features.clone();
        let list = f
            .0
            .get_mut(structure)
            .filter(|v| index < v.len())
            .ok_or_else(|| ApiError::not_found(format!("no feature point {structure}/{index}")))?;
        list.remove(index);
        self.inputs.features = canonical_features(&f)?;
        self.rebuild();
        Ok(())
    }

    /// Fixes the axis through two image points (`[axis] points`, anterior first), or back to
    /// the automatic axis with `None`; rebuilds the model.
    ///
    /// # Errors
    /// 422 invalid points; 409 while running.
    pub fn set_axis(&mut self, points: Option<[[f64; 2]; 2]>) -> ApiResult<()> {
        let mut m = self.inputs.model_spec.clone();
        m.axis.points = points.map(|p| p.map(|q| [round3(q[0]), round3(q[1])]));
        if points.is_some() {
            m.axis.angle_deg = None;
            m.axis.anterior = None;
        }
        self.set_model_spec(m)
    }

    /// The overlay of the current model.
    pub fn overlay(&self) -> Overlay {
        let mut ov = Overlay {
            axis: None,
            px_per_mm: None,
            half: None,
            chains: Vec::new(),
            manual: self.manual_points(),
            snap_radius_px: self.inputs.model_spec.model.snap_radius_px,
            model_error: self.model_error().map(str::to_string),
            model_error_at: self.model_error_at().to_vec(),
            warnings: Vec::new(),
            build_ms: self.build_ms(),
        };
        let Some(model) = self.model() else { return ov };
        ov.warnings = model.warnings.clone();
        let f = &model.frame;
        ov.half = Some(f.half);
        ov.px_per_mm = f.px_per_mm;
        let (Some(ax), Some(ppm)) = (&f.axis, f.px_per_mm) else {
            return ov;
        };
        let apex = Point2::new(ax.point[0], ax.point[1]);
        let Ok(axis) = Axis::new(
            apex,
            eyeforge_pipeline::core::Vector2::new(ax.direction[0], ax.direction[1]),
        ) else {
            return ov;
        };
        let Ok(frame) = ModelFrame::new(&axis, apex, ppm) else {
            return ov;
        };
        ov.axis = Some(AxisView {
            apex: ax.point,
            pole: f.posterior_pole_px.unwrap_or(ax.point),
            direction: ax.direction,
            angle_deg: ax.angle_deg,
            method: ax.method.clone(),
            manual: self.inputs.model_spec.axis.points.is_some(),
        });
        let signs: &[f64] = match f.half {
            HalfChoice::Upper => &[1.0],
            HalfChoice::Lower => &[-1.0],
            HalfChoice::Mean => &[1.0, -1.0],
        };
        let map = |pts: &[Point2], s: f64| -> Vec<[f64; 2]> {
            pts.iter()
                .map(|q| {
                    let p = frame.to_image(s * q.x, q.y);
                    [p.x, p.y]
                })
                .collect()
        };
        for c in &model.chains {
            ov.chains.push(ChainView {
                id: c.id,
                left: c.left.clone(),
                right: c.right.clone(),
                kind: c.kind,
                sides: signs.iter().map(|&s| map(&c.samples, s)).collect(),
                knots: signs.iter().map(|&s| map(&c.features, s)).collect(),
            });
        }
        ov
    }
}
