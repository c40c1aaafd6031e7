//! What a session derives from its inputs and its segmentation: the model, and what is made
//! from the model (the 3D view's surfaces, a mesh). The model changes in one place,
//! [`Derived::replace`], which drops what was made from the previous one; the caches below it
//! (the prepared section, the view's surfaces) are keyed by what they were made from.

use super::*;

/// The model of a session and what is made from it.
#[derive(Debug, Default)]
pub(super) struct Derived {
    /// The model of the current segmentation with the current spec and features.
    model: Option<Arc<Model>>,
    /// Why the model could not be built, when it could not.
    error: Option<String>,
    /// Where, image pixels, when one place is to blame (both sides of the axis).
    error_at: Vec<[f64; 2]>,
    /// Time of the last model build, ms.
    build_ms: Option<f64>,
    /// The segmentation prepared for the model (frame and traced section), kept so that a
    /// feature-point edit does not repeat it: valid while the segmentation (the same `Arc`)
    /// and the model spec but for its feature points are unchanged.
    prepared: Option<(Arc<Segmentation>, PreparedModel)>,
    /// The 3D view's surfaces, computed on the first request for its model.
    view: Option<crate::view::ViewSurfaces>,
    /// The last mesh of the current model.
    mesh: Option<Arc<crate::mesh::MeshArtifacts>>,
}

impl Derived {
    /// The one invalidation: a new model (or none, with why), and the mesh of the old one
    /// dropped. The view's surfaces stay until asked for again: they are rebuilt for the new
    /// model then, reusing those that did not change.
    pub(super) fn replace(
        &mut self,
        model: Option<Model>,
        error: Option<String>,
        error_at: Vec<[f64; 2]>,
    ) {
        self.model = model.map(Arc::new);
        self.error = error;
        self.error_at = error_at;
        self.mesh = None;
    }

    /// Keeps a build's model, or its error and the place it names.
    fn take(&mut self, built: eyeforge_pipeline::Result<Model>) {
        match built {
            Ok(m) => self.replace(Some(m), None, Vec::new()),
            Err(e) => {
                let at = match &e {
                    eyeforge_pipeline::Error::ModelAt { at_px, .. } => {
                        at_px.iter().map(|p| [p.x, p.y]).collect()
                    }
                    _ => Vec::new(),
                };
                self.replace(None, Some(e.to_string()), at);
            }
        }
    }
}

impl Session {
    /// The model of the current segmentation and inputs.
    pub fn model(&self) -> Option<&Arc<Model>> {
        self.derived.model.as_ref()
    }

    /// Why there is no model, when a build failed or could not be made.
    pub fn model_error(&self) -> Option<&str> {
        self.derived.error.as_deref()
    }

    /// Where the model error is, image pixels (empty when it names no place).
    pub fn model_error_at(&self) -> &[[f64; 2]] {
        &self.derived.error_at
    }

    /// Time of the last model build, ms.
    pub fn build_ms(&self) -> Option<f64> {
        self.derived.build_ms
    }

    /// The last mesh of the current model.
    pub fn mesh(&self) -> Option<&Arc<crate::mesh::MeshArtifacts>> {
        self.derived.mesh.as_ref()
    }

    /// Keeps `mesh`, made of `model`.
    ///
    /// # Errors
    /// 409 when the model is no longer `model` (it changed while it was being meshed).
    pub fn set_mesh(
        &mut self,
        model: &Arc<Model>,
        mesh: Arc<crate::mesh::MeshArtifacts>,
    ) -> ApiResult<()> {
        if !self.model().is_some_and(|cur| Arc::ptr_eq(cur, model)) {
            return Err(ApiError::conflict(
                "the model changed while it was being meshed; mesh it again",
            ));
        }
        self.derived.mesh = Some(mesh);
        Ok(())
    }

    /// Rebuilds the model of the current segmentation
    /// ([`eyeforge_pipeline::build::build_model`], the frame reused), timing it.
    pub fn rebuild(&mut self) {
        let Some(seg) = self.history.current.clone() else {
            self.derived.replace(None, None, Vec::new());
            return;
        };
        let t0 = Instant::now();
        let built = self.build_cached(&seg, &self.model_spec_with_features());
        self.derived.take(built);
        self.derived.build_ms = Some(t0.elapsed().as_secs_f64() * 1e3);
        // The 3D view asks for them as soon as the edit's reply is in: start them now.
        let _ = self.view_surfaces();
    }

    /// A session of a ready-made model (a schematic eye), which no segmentation rebuilds.
    pub(super) fn set_model(&mut self, model: Model) {
        self.derived.replace(Some(model), None, Vec::new());
    }

    /// No model, and why.
    pub(super) fn refuse_model(&mut self, why: &str) {
        self.derived
            .replace(None, Some(why.to_string()), Vec::new());
    }

    /// The 3D view's surfaces of the current model ([`crate::view`]): those computed for it
    /// already, or started now.
    pub fn view_surfaces(
        &mut self,
    ) -> Option<Arc<std::sync::OnceLock<ApiResult<crate::view::EncodedSurfaces>>>> {
        let d = &mut self.derived;
        let m = d.model.as_ref()?;
        if !d.view.as_ref().is_some_and(|v| v.is_of(m)) {
            d.view = Some(crate::view::ViewSurfaces::spawn(m.clone(), d.view.as_ref()));
        }
        d.view.as_ref().map(|v| v.handle())
    }

    /// [`eyeforge_pipeline::build::build_model`] of `seg` with `spec`, reusing the prepared
    /// section when `seg` and the spec but for its feature points are those it was prepared for
    /// ([`build_prepared_model`] gives the same model, bit for bit).
    fn build_cached(
        &mut self,
        seg: &Arc<Segmentation>,
        spec: &ModelSpec,
    ) -> eyeforge_pipeline::Result<Model> {
        let path = Path::new(SPEC_NAME);
        let d = &mut self.derived;
        let fresh = match &d.prepared {
            Some((s, p)) => !(Arc::ptr_eq(s, seg) && p.matches(spec)),
            None => true,
        };
        if fresh {
            d.prepared = None;
            d.prepared = Some((seg.clone(), prepare_model(seg, spec, path)?));
        }
        let (_, prep) = d.prepared.as_ref().expect("prepared above");
        build_prepared_model(prep, spec, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mesh belongs to the model it was made of: any new model (or none) drops it, and a
    /// mesh of a model that is no longer current is refused.
    #[test]
    fn a_mesh_lives_as_long_as_its_model() {
        let mut s = schematic_session(SchematicEye::ALL[0], None).unwrap();
        let model = s.model().cloned().expect("a schematic eye has a model");
        let input = crate::mesh::MeshInput {
            size: Some(1.0),
            dim: Some(2),
            ..Default::default()
        };
        let mesh = Arc::new(crate::mesh::run(model.clone(), input.spec().unwrap()).unwrap());
        s.set_mesh(&model, mesh.clone()).unwrap();
        assert!(s.mesh().is_some_and(|m| Arc::ptr_eq(m, &mesh)));
        s.set_model((*model).clone());
        assert!(s.mesh().is_none(), "a new model drops the old one's mesh");
        assert!(s.set_mesh(&model, mesh.clone()).is_err());
        let current = s.model().cloned().unwrap();
        s.set_mesh(&current, mesh).unwrap();
        // No segmentation to rebuild from: no model, and no mesh.
        s.rebuild();
        assert!(s.model().is_none() && s.mesh().is_none());
        assert_eq!(s.model_error(), None);
    }
}
