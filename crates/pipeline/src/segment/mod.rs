//! Segmentation: a [`SegmentSpec`] resolved into a [`SegmentPlan`] (image loaded, initial
//! regions rasterized, parameters in pixels), then run structure by structure.
//!
//! The spec is "as typed"; the plan is "resolved" — once a plan exists, nothing in the run
//! depends on the file system, so the CLI, the workbench and the tests run the same thing.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eyeforge_contour::Contour;
use eyeforge_core::{Grid2, Point2};
use eyeforge_imageio::{Channel, Image, LoadOptions};
use eyeforge_levelset as ls;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::spec::{EdgeRefineMethod, EdgeRefineZone, Evolve, InitShape, Mode, Params, SegmentSpec};

mod evolve;
mod resolve;
mod result;
#[cfg(test)]
mod tests;

pub use evolve::*;
pub use resolve::*;
pub use result::*;
