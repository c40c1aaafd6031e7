//! What a segmentation produced: per structure its contours, area, iterations and warnings
//! ([`StructureResult`]), and the whole run as `contours.json` holds it ([`Segmentation`]).

use super::*;

/// What the segmentation of one structure produced.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StructureResult {
    /// The structure's name.
    pub name: eyeforge_core::StructureName,
    /// Shrink or grow.
    pub evolve: Evolve,
    /// `production` or `reference`.
    pub mode: Mode,
    /// The image channel used.
    pub channel: Channel,
    /// Zero-level contours in pixels: closed, outer boundaries counter-clockwise in (x, y), holes clockwise.
    pub contours: Vec<Contour>,
    /// Number of pixels with φ < 0.
    pub area_px: f64,
    /// Area enclosed by the contours (outer minus holes), pixels².
    pub enclosed_area_px: f64,
    /// Iterations run (at full resolution; coarse levels included in the count).
    pub iterations: usize,
    /// Why the evolution stopped.
    pub stopped_by: ls::StopReason,
    /// Leak and other warnings, as sentences naming the structure.
    pub warnings: Vec<String>,
    /// Tissue cut off the outer wall (`globe_outer` only, [`crate::wall`]), each also one of
    /// the warnings: the figures and the workbench draw where the outline leaves the wall.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wall_cuts: Vec<crate::wall::WallCut>,
    /// Wall time of this structure, seconds.
    pub seconds: f64,
    /// The final level-set function (kept only when asked).
    #[serde(skip)]
    pub phi: Option<Grid2<f32>>,
    /// Hand corrections made to the contours since the level set ran ([`StructureResult::edited`]).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub hand_edits: u32,
}

pub(super) fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A hand correction of one structure's contours ([`eyeforge_contour::edit`]).
#[derive(Clone, Debug, PartialEq)]
pub enum ContourEdit {
    /// A brush (or eraser) stroke: a disc swept along the stroke added to (cut from) the region.
    Brush {
        /// Paint or erase.
        mode: eyeforge_contour::edit::BrushMode,
        /// The stroke, image pixels.
        stroke: eyeforge_contour::edit::Stroke,
    },
    /// The stretch of boundary within `radius_px` of `from` dragged to `to`.
    Drag {
        /// The pressed point, image pixels.
        from: Point2,
        /// Where it was released.
        to: Point2,
        /// The fall-off radius, pixels.
        radius_px: f64,
    },
}

impl StructureResult {
    /// This structure with `edit` applied to its contours on a `width × height` image: the
    /// contours, areas and the count of hand edits change, the rest is kept.
    ///
    /// # Errors
    /// What [`eyeforge_contour::edit::brush`] or [`eyeforge_contour::edit::drag`] refuse.
    pub fn edited(
        &self,
        width: u32,
        height: u32,
        edit: &ContourEdit,
    ) -> std::result::Result<StructureResult, eyeforge_contour::edit::EditError> {
        let (rows, cols) = (height as usize, width as usize);
        let contours = match edit {
            ContourEdit::Brush { mode, stroke } => {
                eyeforge_contour::edit::brush(&self.contours, rows, cols, stroke, *mode)?
            }
            ContourEdit::Drag {
                from,
                to,
                radius_px,
            } => eyeforge_contour::edit::drag(&self.contours, rows, cols, *from, *to, *radius_px)?,
        };
        let inside = eyeforge_contour::inside_mask(rows, cols, &contours);
        Ok(StructureResult {
            enclosed_area_px: eyeforge_contour::enclosed_area(&contours),
            area_px: inside.as_slice().iter().filter(|&&v| v).count() as f64,
            contours,
            phi: None,
            hand_edits: self.hand_edits + 1,
            ..self.clone()
        })
    }
}

/// The result of a whole segmentation run (`contours.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Segmentation {
    /// The image file, as the spec names it.
    pub image: PathBuf,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Pixels per millimetre when known.
    pub px_per_mm: Option<f64>,
    /// Coordinate convention of every point in this file.
    pub coordinates: String,
    /// One entry per structure, in spec order.
    pub structures: Vec<StructureResult>,
}

impl Segmentation {
    /// The structure named `name`.
    pub fn structure(&self, name: &str) -> Option<&StructureResult> {
        self.structures.iter().find(|s| s.name == name)
    }

    /// This segmentation with the structure named `name` corrected by hand
    /// ([`StructureResult::edited`]); `None` when it has no such structure.
    ///
    /// # Errors
    /// What the edit refuses.
    pub fn edited(
        &self,
        name: &str,
        edit: &ContourEdit,
    ) -> Option<std::result::Result<Segmentation, eyeforge_contour::edit::EditError>> {
        let i = self.structures.iter().position(|s| s.name == name)?;
        Some(
            self.structures[i]
                .edited(self.width, self.height, edit)
                .map(|r| {
                    let mut out = self.clone();
                    out.structures[i] = r;
                    out
                }),
        )
    }
}
