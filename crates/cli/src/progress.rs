//! Progress bars for long runs, quiet when asked or when stderr is not a terminal.

use std::io::IsTerminal;

use eyeforge_pipeline::levelset::Control;
use eyeforge_pipeline::segment::Event;
use indicatif::{ProgressBar, ProgressStyle};

/// Turns pipeline events into one progress bar per structure.
pub struct SegmentProgress {
    bar: Option<ProgressBar>,
    enabled: bool,
}

impl SegmentProgress {
    /// Bars are drawn only when `!quiet` and stderr is a terminal.
    pub fn new(quiet: bool) -> Self {
        Self {
            bar: None,
            enabled: !quiet && std::io::stderr().is_terminal(),
        }
    }

    /// Handles one event; never cancels.
    pub fn on_event(&mut self, ev: Event<'_>) -> Control {
        if !self.enabled {
            return Control::Continue;
        }
        match ev {
            Event::Started {
                index,
                total,
                name,
                max_iterations,
            } => {
                let bar = ProgressBar::new(max_iterations as u64);
                bar.set_style(
                    ProgressStyle::with_template("{prefix:>18} [{bar:30}] {pos}/{len} it  {msg}")
                        .unwrap_or_else(|_| ProgressStyle::default_bar())
                        .progress_chars("=> "),
                );
                bar.set_prefix(format!("{}/{} {name}", index + 1, total));
                self.bar = Some(bar);
            }
            Event::Progress { progress, .. } => {
                if let Some(b) = &self.bar {
                    b.set_length(progress.max_iterations as u64);
                    b.set_position(progress.iteration as u64);
                    b.set_message(format!("area {:.0} px", progress.area_px));
                }
            }
            Event::Finished { result, .. } => {
                if let Some(b) = self.bar.take() {
                    b.finish_with_message(format!(
                        "{:?} after {} it",
                        result.stopped_by, result.iterations
                    ));
                }
            }
            Event::Refined { .. } => {}
        }
        Control::Continue
    }
}
