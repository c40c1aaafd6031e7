//! The session's build spec: kept in the form `eyeforge build` reads back, edited a part at
//! a time or whole.

use super::*;

impl Session {
    /// The build spec as `eyeforge build` reads it (`spec.toml`).
    ///
    /// # Errors
    /// 409 for sessions without an image or structures.
    pub fn spec_toml(&self) -> ApiResult<String> {
        let seg = self.inputs.segment.as_ref().ok_or_else(|| {
            ApiError::conflict(
                "the session has no structures yet; add one with PUT …/structures/NAME",
            )
        })?;
        let mut text = String::from(
            "# eyeforge workbench session. Reproduce: eyeforge build spec.toml --out build\n",
        );
        text += &format!("features = \"{FEATURES_NAME}\"\n");
        text += &seg.to_toml_string();
        let model = toml::to_string(&self.inputs.model_spec)
            .map_err(|e| ApiError::internal(format!("model spec: {e}")))?;
        text += "\n";
        text += &model;
        #[derive(Serialize)]
        struct S<'a> {
            surfaces: &'a SurfaceSpec,
        }
        let surf = toml::to_string(&S {
            surfaces: &self.inputs.surfaces,
        })
        .map_err(|e| ApiError::internal(format!("surfaces: {e}")))?;
        text += "\n";
        text += &surf;
        Ok(text)
    }

    /// Replaces the structures by the automatic initialisation's proposals from the image
    /// alone ([`eyeforge_pipeline::init::auto_init`], what `eyeforge init` writes): the
    /// globe's two walls, the lens, the iris and the ciliary body, with their channels and
    /// parameters. A scale already set is kept; otherwise the one estimated from the globe's
    /// size is taken. Returns what the initialisation found, a line each.
    ///
    /// # Errors
    /// 409 while segmenting or without an image; 422 when the image is not a section it can
    /// read (no tissue, no closed globe, no lens), the session unchanged.
    pub fn auto_structures(&mut self) -> ApiResult<Vec<String>> {
        self.not_running()?;
        let img = self.need_image()?.clone();
        let given = self.inputs.segment.as_ref().and_then(|s| s.px_per_mm);
        let auto = eyeforge_pipeline::init::auto_init(&img.image, given)
            .map_err(|e| ApiError::unprocessable(format!("{}: {e}", img.name)))?;
        let before = self.inputs.segment.clone();
        let mut spec = auto.spec(&img.name);
        if let Some(old) = &before {
            spec.defaults = old.defaults.clone();
            spec.max_pixels = old.max_pixels;
            spec.ignore_orientation = old.ignore_orientation;
        }
        self.inputs.segment = Some(spec);
        if let Err(e) = self
            .validate_against_image()
            .and_then(|()| self.canonicalize())
        {
            self.inputs.segment = before;
            return Err(e);
        }
        Ok(auto.notes)
    }

    /// The features.json text.
    pub fn features_json(&self) -> String {
        serde_json::to_string_pretty(&self.inputs.features).unwrap_or_else(|_| "{}".into())
    }

    /// Re-reads the spec from its own TOML text (as `eyeforge build` will), keeping the
    /// parsed values. Returns whether it is a complete build spec (else only a segmentation
    /// spec: `globe_outer` or `globe_inner` is still missing).
    ///
    /// # Errors
    /// 422 with the parser's message when the spec is invalid.
    pub fn canonicalize(&mut self) -> ApiResult<bool> {
        let text = self.spec_toml()?;
        match BuildSpec::from_toml_str(&text) {
            Ok(b) => {
                self.inputs.segment = Some(b.segment);
                self.inputs.model_spec = b.model;
                self.inputs.surfaces = b.surfaces;
                Ok(true)
            }
            Err(e) => {
                let seg = self
                    .inputs
                    .segment
                    .as_ref()
                    .map(|s| s.to_toml_string())
                    .unwrap_or_default();
                let s = SegmentSpec::from_toml_str(&seg)
                    .map_err(|e2| ApiError::unprocessable(format!("{SPEC_NAME}: {e2}")))?;
                let missing = eyeforge_pipeline::build::REQUIRED_STRUCTURES
                    .iter()
                    .any(|n| !s.structures.iter().any(|x| &x.name == n));
                if !missing {
                    return Err(ApiError::unprocessable(format!("{SPEC_NAME}: {e}")));
                }
                self.inputs.segment = Some(s);
                Ok(false)
            }
        }
    }

    /// Sets (creates or replaces) a structure; the spec is validated by the library.
    ///
    /// # Errors
    /// 409 while running or without an image; 422 for invalid shapes or parameters.
    pub fn set_structure(&mut self, name: &str, input: StructureInput) -> ApiResult<()> {
        self.not_running()?;
        let img = self.need_image()?.clone();
        refuse_masks(&input.init)?;
        let before = self.inputs.segment.clone();
        let spec = self.inputs.segment.get_or_insert_with(|| SegmentSpec {
            image: img.name.clone().into(),
            px_per_mm: None,
            max_pixels: None,
            ignore_orientation: false,
            defaults: Params::default(),
            structures: Vec::new(),
        });
        // An edit keeps what the structure contains (set by a loaded spec.toml).
        let contains = spec
            .structures
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.contains.clone())
            .unwrap_or_default();
        let st = StructureSpec {
            name: name.into(),
            init: OneOrMany::Many(input.init),
            evolve: Some(input.evolve),
            contains,
            params: input.params,
            snap: input.snap,
        };
        match spec.structures.iter_mut().find(|s| s.name == name) {
            Some(s) => *s = st,
            None => spec.structures.push(st),
        }
        if let Err(e) = self.validate_against_image() {
            self.inputs.segment = before;
            return Err(e);
        }
        if let Err(e) = self.canonicalize() {
            self.inputs.segment = before;
            return Err(e);
        }
        Ok(())
    }

    /// Resolves the spec against the image (shapes inside the image, parameters in pixels).
    fn validate_against_image(&self) -> ApiResult<()> {
        let img = self.need_image()?;
        let spec = self
            .inputs
            .segment
            .as_ref()
            .ok_or_else(|| ApiError::conflict("no structures"))?;
        spec.validate()
            .map_err(|e| ApiError::unprocessable(format!("{SPEC_NAME}: {e}")))?;
        segment::plan(
            spec,
            Path::new(SPEC_NAME),
            Path::new("."),
            img.name.clone().into(),
            (*img.image).clone(),
        )?;
        Ok(())
    }

    /// Removes a structure.
    ///
    /// # Errors
    /// 404 unknown structure, 409 while running.
    pub fn remove_structure(&mut self, name: &str) -> ApiResult<()> {
        self.not_running()?;
        let spec = self
            .inputs
            .segment
            .as_mut()
            .ok_or_else(|| ApiError::not_found(format!("no structure {name:?}")))?;
        let n = spec.structures.len();
        spec.structures.retain(|s| s.name != name);
        for s in &mut spec.structures {
            s.contains.retain(|c| c != name);
        }
        if spec.structures.len() == n {
            return Err(ApiError::not_found(format!(
                "no structure {name:?} in the spec"
            )));
        }
        if spec.structures.is_empty() {
            self.inputs.segment = None;
            return Ok(());
        }
        self.canonicalize().map(|_| ())
    }

    /// Replaces the whole editable spec at once: the structures with `[defaults]` and
    /// `px_per_mm`, the model part (`[model]`, `[axis]`, `[scale]`, `[tissue.X]`) and the
    /// feature points, then rebuilds the model. The workbench's undo and redo restore a
    /// state with it. The image stays the session's own, whatever `segment.image` says.
    ///
    /// # Errors
    /// 409 while running, or structures for a session without an image; 422 for invalid
    /// shapes, parameters, model spec or points (and nothing changes).
    pub fn set_spec(
        &mut self,
        segment: Option<SegmentSpec>,
        model: ModelSpec,
        features: Features,
        revision: Option<u64>,
    ) -> ApiResult<()> {
        self.not_running()?;
        if let Some(r) = revision {
            if !self.has_revision(r) {
                return Err(no_revision(r));
            }
        }
        let segment = match segment.filter(|s| !s.structures.is_empty()) {
            Some(mut seg) => {
                let img = self.need_image()?;
                for st in &seg.structures {
                    refuse_masks(st.init.as_slice())?;
                }
                seg.image = img.name.clone().into();
                let cur = self.inputs.segment.as_ref();
                seg.max_pixels = cur.and_then(|c| c.max_pixels);
                seg.ignore_orientation = cur.is_some_and(|c| c.ignore_orientation);
                Some(seg)
            }
            None => None,
        };
        model
            .validate()
            .map_err(|e| ApiError::unprocessable(e.to_string()))?;
        let features = canonical_features(&features)?;
        let before = (
            self.inputs.segment.clone(),
            self.inputs.model_spec.clone(),
            self.inputs.features.clone(),
        );
        self.inputs.segment = segment;
        self.inputs.model_spec = model;
        self.inputs.features = features;
        if self.inputs.segment.is_some() {
            let r = self
                .validate_against_image()
                .and_then(|_| self.canonicalize());
            if let Err(e) = r {
                (
                    self.inputs.segment,
                    self.inputs.model_spec,
                    self.inputs.features,
                ) = before;
                return Err(e);
            }
        }
        if let Some(r) = revision {
            self.restore_revision(r)?;
        }
        self.rebuild();
        Ok(())
    }

    /// Sets `[defaults]` and `px_per_mm`.
    ///
    /// # Errors
    /// 422 invalid values.
    pub fn set_defaults(&mut self, defaults: Params, px_per_mm: Option<f64>) -> ApiResult<()> {
        self.not_running()?;
        let before = self.inputs.segment.clone();
        let spec = self
            .inputs
            .segment
            .as_mut()
            .ok_or_else(|| ApiError::conflict("add a structure first"))?;
        spec.defaults = defaults;
        spec.px_per_mm = px_per_mm;
        let r = self
            .validate_against_image()
            .and_then(|_| self.canonicalize());
        if let Err(e) = r {
            self.inputs.segment = before;
            return Err(e);
        }
        Ok(())
    }

    /// Replaces the model part of the spec and rebuilds the model.
    ///
    /// # Errors
    /// 422 invalid spec.
    pub fn set_model_spec(&mut self, spec: ModelSpec) -> ApiResult<()> {
        self.not_running()?;
        spec.validate()
            .map_err(|e| ApiError::unprocessable(e.to_string()))?;
        let before = self.inputs.model_spec.clone();
        self.inputs.model_spec = spec;
        if self.inputs.segment.is_some() {
            if let Err(e) = self.canonicalize() {
                self.inputs.model_spec = before;
                return Err(e);
            }
        }
        self.rebuild();
        Ok(())
    }

    /// The model spec with the session's feature points, as `eyeforge build` resolves it.
    pub fn model_spec_with_features(&self) -> ModelSpec {
        let mut m = self.inputs.model_spec.clone();
        m.features = self.inputs.features.clone();
        m
    }
}
