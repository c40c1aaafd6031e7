//! `eyeforge demo`: the whole pipeline on an embedded default — a generated phantom slice,
//! segmented with its own spec, scored against its truth.

use std::path::Path;

use eyeforge_imageio::{Image, Pixels};
use eyeforge_levelset::Control;
use eyeforge_phantom::PhantomParams;

use crate::error::Result;
use crate::output::{write_segmentation, OutputDir};
use crate::phantom::{accuracy, slice_file_name, write_phantom, StructureAccuracy};
use crate::segment::{plan, run, Event, RunOptions, Segmentation};

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    /// The segmentation.
    pub segmentation: Segmentation,
    /// Its accuracy against the phantom's truth.
    pub accuracy: Vec<StructureAccuracy>,
}

/// Runs the demo into `out`: `phantom/` (slice, labels, truth, spec), `segmentation/`
/// (contours.json, overlay.png) and `accuracy.json`.
pub fn run_demo(
    params: &PhantomParams,
    out: &Path,
    observer: &mut dyn FnMut(Event<'_>) -> Control,
) -> Result<DemoReport> {
    let dir = OutputDir::create(out)?;
    let ph = crate::phantom::generate(params)?;
    let spec = write_phantom(&dir, "phantom/", &ph)?;
    let image = Image {
        width: ph.width,
        height: ph.height,
        pixels: Pixels::Rgb8(ph.rgb.clone()),
    };
    let spec_path = out.join("phantom/spec.toml");
    let image_path = out.join("phantom").join(slice_file_name(params));
    let plan = plan(
        &spec,
        &spec_path,
        &dir.path().join("phantom"),
        image_path,
        image,
    )?;
    let mut seg = run(&plan, &RunOptions::default(), observer)?;
    seg.image = Path::new("../phantom").join(slice_file_name(params));
    write_segmentation(&dir, "segmentation/", &ph.rgb, &seg)?;
    let acc = accuracy(&ph, &seg);
    dir.write_json("accuracy.json", &acc)?;
    dir.commit()?;
    Ok(DemoReport {
        segmentation: seg,
        accuracy: acc,
    })
}
