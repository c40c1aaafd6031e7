//! The messages of a session's WebSocket (`GET /api/sessions/{id}/ws`): every server → client
//! message is an [`Event`], a JSON object whose `type` names it; the client sends the
//! [`CLIENT_MESSAGES`]. `assets/openapi.json` lists both under the WebSocket's
//! `x-messages`, which a test compares with these types.

use std::sync::Arc;

use eyeforge_pipeline::levelset::StopReason;
use eyeforge_pipeline::wall::WallCut;
use serde::{Deserialize, Serialize};

/// A contour as streamed: its points, px, thinned for display ([`crate::session::contour_arrays`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContourView {
    /// Whether it bounds a hole.
    pub hole: bool,
    /// `[x, y]` points.
    pub points: Vec<[f64; 2]>,
}

/// A message from the server on a session's WebSocket.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    /// The first message of every connection.
    Hello {
        /// Whether a segmentation is running.
        running: bool,
    },
    /// The connection fell behind and this many messages were dropped for it.
    Lagged {
        /// Messages skipped.
        skipped: u64,
    },
    /// The answer to a `stop` message.
    Stopping {
        /// Whether a segmentation was running.
        stopping: bool,
    },
    /// A message the server does not take, or a segmentation that failed.
    Error {
        /// What went wrong.
        error: String,
    },
    /// A refused live-simulation message.
    SimError {
        /// What is wrong.
        error: String,
        /// The HTTP status the same command would get from `POST …/sim/command`.
        status: u16,
    },
    /// A structure starts.
    Started {
        /// Its index in the run.
        index: usize,
        /// Number of structures.
        total: usize,
        /// Its name.
        structure: String,
        /// Iteration budget.
        max_iterations: usize,
    },
    /// Progress of the current structure, at most every
    /// [`crate::session::FRAME_INTERVAL`].
    Frame {
        /// Index of the structure.
        index: usize,
        /// Its name.
        structure: String,
        /// Pyramid level (0: full resolution).
        level: usize,
        /// Iteration.
        iteration: usize,
        /// Iteration cap of this level.
        max_iterations: usize,
        /// Area inside the front, px of this level.
        area_px: f64,
        /// Seconds since the run started.
        elapsed_s: f64,
        /// Frames sent so far, this one included.
        frames: usize,
        /// The zero level set, full-resolution px.
        contours: Vec<ContourView>,
    },
    /// A structure is done.
    Finished {
        /// Index of the structure.
        index: usize,
        /// Its name.
        structure: String,
        /// Iterations run.
        iterations: usize,
        /// Why it stopped.
        stopped_by: StopReason,
        /// Time taken, s.
        seconds: f64,
        /// Its warnings.
        warnings: Vec<String>,
        /// Its contours.
        contours: Vec<ContourView>,
        /// Where tissue was cut off the outer wall (`globe_outer` only), for the page to draw
        /// the two ends and the centre of each cut.
        wall_cuts: Vec<WallCut>,
    },
    /// A structure's contours were refined after every structure had run; they replace those
    /// of its `finished`.
    Refined {
        /// Index of the structure.
        index: usize,
        /// Its name.
        structure: String,
        /// Its warnings.
        warnings: Vec<String>,
        /// Its contours.
        contours: Vec<ContourView>,
    },
    /// The run is over and its segmentation (and model) kept.
    Done {
        /// Time taken, s.
        seconds: f64,
        /// Frames sent.
        frames: usize,
        /// Frames per second.
        frames_per_second: f64,
        /// Whether there is a model.
        model: bool,
        /// Why there is none.
        model_error: Option<String>,
        /// Where the model error is, image px (empty when it names no place).
        model_error_at: Vec<[f64; 2]>,
    },
    /// The run was stopped; the previous segmentation stays.
    Stopped {
        /// Time taken, s.
        seconds: f64,
        /// Frames sent.
        frames: usize,
    },
    /// A frame of the live simulation.
    SimFrame(SimFrame),
}

/// The state of a live simulation ([`crate::live`]), streamed about every
/// [`crate::live::FRAME_INTERVAL`] while it moves and answered by `GET …/sim` as its `state`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimFrame {
    /// Simulated time, ms.
    pub t_ms: f64,
    /// Steps taken.
    pub steps: u64,
    /// Frames published.
    pub frame: u64,
    /// The vertex held, if one is.
    pub held: Option<usize>,
    /// Whether it came to rest (no frames until the next command).
    pub resting: bool,
    /// Largest displacement from the rest shape, mm.
    pub max_displacement_mm: f64,
    /// Simulated time over wall time in the last second.
    pub real_time_factor: f64,
    /// Frames per second in the last second.
    pub frames_per_second: f64,
    /// Why the simulation was reset, when it was.
    pub error: Option<String>,
    /// Vertex positions, mm, flat (`x0, y0, z0, x1, …`).
    pub positions: Vec<f32>,
}

/// The `type`s of the messages a client sends: `stop` (the segmentation); `drag`
/// (`{"vertex": i, "target": [x, y, z]}`), `release` and `reset` (the live simulation).
pub const CLIENT_MESSAGES: [&str; 4] = ["stop", "drag", "release", "reset"];

impl Event {
    /// The message's JSON text.
    pub fn to_json(&self) -> String {
        // Plain data: serialising it cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// The text to broadcast to a session's WebSockets.
    pub fn text(&self) -> Arc<str> {
        Arc::from(self.to_json())
    }
}
