//! Live deformation of a tissue surface with the mass-spring simulator ([`eyeforge_pipeline::sim`]): the
//! user holds a vertex with the mouse and drags it; the server steps the simulation in real
//! time (1 ms implicit-Euler steps) and streams the vertex positions over the session's
//! WebSocket (`sim_frame` messages, one about every [`FRAME_INTERVAL`]).
//!
//! The surface is set up as `eyeforge simulate` sets up a model.json tissue (the tissue's
//! surface of revolution at [`eyeforge_pipeline::simulate::DEFAULT_MAX_EDGE_MM`], simplified
//! to 420 vertices, [`SpringSystem::from_surface`] with the default lens material plus bending
//! springs, [`BENDING_RATIO`]), with the
//! equator held (where the zonules attach) and the dragged vertex prescribed through
//! [`Simulator::set_prescribed`] / [`Simulator::release`]: the "live drag" of the simulator's
//! correctness tests. When nothing moves any more the thread sleeps until the next command.

use std::sync::mpsc::{self, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eyeforge_pipeline::model::Model;
use eyeforge_pipeline::sim::{
    simplify, IntegratorKind, LoadSpec, Loads, Material, Region, SimOptions, Simulator,
    SpringSystem,
};
use eyeforge_pipeline::simulate::{DEFAULT_MAX_EDGE_MM, DEFAULT_TARGET_VERTICES};
use serde::Deserialize;
use serde_json::Value;
use tokio::sync::broadcast;

use crate::error::{ApiError, ApiResult};
use crate::events::{Event, SimFrame};
use crate::replies::{SimInfo, SimReply};

use eyeforge_pipeline::core::Vector3 as V3;

/// Least time between two streamed frames.
pub const FRAME_INTERVAL: Duration = Duration::from_millis(30);
/// Simulated time per step, ms (real time: one step per millisecond of wall time).
pub const DT_MS: f64 = 1.0;
/// Farthest a dragged vertex may be taken from its rest position, mm.
pub const MAX_DRAG_MM: f64 = 3.0;
/// Width of the held equator band, mm.
pub const EQUATOR_BAND_MM: f64 = 0.2;
/// Bending springs across every edge, as a fraction of the edge's stiffness.
pub const BENDING_RATIO: f64 = 0.3;
/// Vertex counts a request may ask.
pub const VERTICES: std::ops::RangeInclusive<usize> = 50..=2000;
/// Below this speed everywhere (mm/ms) for [`REST_FRAMES`] frames the simulation pauses.
pub const REST_SPEED: f64 = 2e-5;
/// Frames of rest before pausing.
pub const REST_FRAMES: usize = 5;

/// Body of `POST /api/sessions/{id}/sim`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiveInput {
    /// Tissue of the model (default `lens`).
    pub tissue: Option<String>,
    /// Vertices of the simplified surface (default 420, the paper's).
    pub vertices: Option<usize>,
}

/// A command to the simulation thread.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Hold `vertex` at `target` (mm, model coordinates) from the next step on.
    Drag {
        /// Vertex index.
        vertex: usize,
        /// Where to hold it.
        target: [f64; 3],
    },
    /// Let the held vertex go.
    Release,
    /// Back to the rest shape, nothing held.
    Reset,
}

/// A running live simulation of one session. Dropping it ends its thread.
#[derive(Debug)]
pub struct LiveSim {
    tx: Mutex<mpsc::Sender<Command>>,
    /// Tissue simulated.
    pub tissue: String,
    /// Rest positions, mm.
    pub rest: Vec<[f64; 3]>,
    /// Triangles (counter-clockwise seen from outside).
    pub triangles: Vec<[u32; 3]>,
    /// Vertices held fixed (the equator band).
    pub fixed: Vec<u32>,
    /// Static facts of the set-up, for the API.
    pub info: SimInfo,
    state: Arc<Mutex<SimFrame>>,
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

impl LiveSim {
    /// Sets up the simulation of `input.tissue` of `model` and starts its thread, which
    /// streams frames to `events`.
    ///
    /// # Errors
    /// 400 bad vertex count; 422 unknown tissue or a surface the simulator refuses.
    pub fn start(
        model: &Model,
        input: &LiveInput,
        events: broadcast::Sender<Arc<str>>,
    ) -> ApiResult<Self> {
        let tissue = input
            .tissue
            .clone()
            .unwrap_or_else(|| eyeforge_pipeline::core::Tissue::Lens.name().into());
        let target = input.vertices.unwrap_or(DEFAULT_TARGET_VERTICES);
        if !VERTICES.contains(&target) {
            return Err(ApiError::bad(format!(
                "vertices {target}: use {} to {} vertices",
                VERTICES.start(),
                VERTICES.end()
            )));
        }
        if model.tissue(&tissue).is_none() {
            let names: Vec<&str> = model.tissues.iter().map(|t| t.name.as_str()).collect();
            return Err(ApiError::unprocessable(format!(
                "tissue {:?}: the model has {}",
                tissue.chars().take(64).collect::<String>(),
                names.join(", ")
            )));
        }
        let t0 = Instant::now();
        let fine = model
            .surface(&tissue, DEFAULT_MAX_EDGE_MM)
            .map_err(|e| ApiError::unprocessable(format!("surfaces: {e}")))?
            .ok_or_else(|| ApiError::unprocessable(format!("no surface for tissue {tissue:?}")))?;
        let sim_err =
            |e: eyeforge_pipeline::sim::SimError| ApiError::unprocessable(format!("{tissue}: {e}"));
        let (mesh, report) = if fine.vertices.len() > target {
            let (m, r) = simplify(&fine, target).map_err(sim_err)?;
            (m, Some(r))
        } else {
            (fine, None)
        };
        // The lens material of `eyeforge simulate`, with bending springs: without them a
        // spring surface pushed in can stay dented (a second equilibrium with nearly the same
        // edge lengths); with them it springs back when released.
        let material = Material {
            bending_ratio: BENDING_RATIO,
            ..Material::default()
        };
        let sys = SpringSystem::from_surface(&mesh, &material).map_err(sim_err)?;
        let specs = [LoadSpec::Fix {
            region: Region {
                equator_band_mm: Some(EQUATOR_BAND_MM),
                ..Region::default()
            },
        }];
        let loads = Loads::resolve(&specs, &sys).map_err(sim_err)?;
        let opts = SimOptions {
            integrator: IntegratorKind::Implicit,
            dt_ms: DT_MS,
            damping_ratio: material.spring_damping_ratio,
            particle_damping_per_ms: material.particle_damping_per_ms,
            ..SimOptions::default()
        };
        let fixed = loads.fixed.clone();
        let sim = Simulator::new(sys, loads, opts).map_err(sim_err)?;
        let rest: Vec<[f64; 3]> = sim.system().rest.iter().map(|p| [p.x, p.y, p.z]).collect();
        let triangles = sim.system().triangles.clone();
        let info = SimInfo {
            tissue: tissue.as_str().into(),
            vertices: rest.len(),
            triangles: triangles.len(),
            simplified_from: report.as_ref().map(|r| r.vertices_before),
            fixed: fixed.len(),
            integrator: "implicit",
            dt_ms: DT_MS,
            frame_interval_ms: FRAME_INTERVAL.as_secs_f64() * 1e3,
            max_drag_mm: MAX_DRAG_MM,
            mass_g: sim.system().total_mass(),
            material,
            setup_seconds: t0.elapsed().as_secs_f64(),
        };
        let state = Arc::new(Mutex::new(SimFrame {
            positions: rest.iter().flatten().map(|&c| c as f32).collect(),
            resting: true,
            ..SimFrame::default()
        }));
        let (tx, rx) = mpsc::channel();
        let st = state.clone();
        std::thread::Builder::new()
            .name("eyeforge-live-sim".into())
            .spawn(move || run(sim, rx, events, st))
            .map_err(|e| ApiError::internal(format!("cannot start the simulation thread: {e}")))?;
        Ok(Self {
            tx: Mutex::new(tx),
            tissue,
            rest,
            triangles,
            fixed,
            info,
            state,
        })
    }

    /// Parses and checks a command (`{"type": "drag", "vertex": i, "target": [x, y, z]}`,
    /// `{"type": "release"}`, `{"type": "reset"}`).
    ///
    /// # Errors
    /// 400 naming what is wrong.
    pub fn parse(&self, v: &Value) -> ApiResult<Command> {
        match v["type"].as_str() {
            Some("drag") => {
                let n = self.rest.len();
                let vertex = v["vertex"].as_u64().ok_or_else(|| {
                    ApiError::bad("drag: give \"vertex\" as a vertex index (an integer ≥ 0)")
                })?;
                let vertex = usize::try_from(vertex).unwrap_or(usize::MAX);
                if vertex >= n {
                    return Err(ApiError::bad(format!(
                        "drag: vertex {vertex} is out of range (the surface has {n} vertices)"
                    )));
                }
                let t: Option<Vec<f64>> = v["target"]
                    .as_array()
                    .filter(|a| a.len() == 3)
                    .and_then(|a| a.iter().map(Value::as_f64).collect());
                let t = t
                    .filter(|t| t.iter().all(|c| c.is_finite()))
                    .ok_or_else(|| {
                        ApiError::bad("drag: give \"target\" as [x, y, z], finite numbers in mm")
                    })?;
                let target = [t[0], t[1], t[2]];
                if self.fixed.contains(&(vertex as u32)) {
                    return Err(ApiError::bad(format!(
                        "drag: vertex {vertex} is on the held equator band and cannot move"
                    )));
                }
                let r = self.rest[vertex];
                let d = ((target[0] - r[0]).powi(2)
                    + (target[1] - r[1]).powi(2)
                    + (target[2] - r[2]).powi(2))
                .sqrt();
                if d > MAX_DRAG_MM {
                    return Err(ApiError::bad(format!(
                        "drag: the target is {d:.2} mm from vertex {vertex}'s rest position; at most {MAX_DRAG_MM} mm"
                    )));
                }
                Ok(Command::Drag { vertex, target })
            }
            Some("release") => Ok(Command::Release),
            Some("reset") => Ok(Command::Reset),
            _ => Err(ApiError::bad(
                "unknown simulation message; send {\"type\": \"drag\", \"vertex\": i, \"target\": [x, y, z]}, {\"type\": \"release\"} or {\"type\": \"reset\"}",
            )),
        }
    }

    /// Sends a command to the thread.
    ///
    /// # Errors
    /// 409 when the thread has stopped.
    pub fn send(&self, c: Command) -> ApiResult<()> {
        self.tx
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .send(c)
            .map_err(|_| ApiError::conflict("the simulation has stopped; start it again"))
    }

    /// The set-up and current state (rest shape, triangles, positions), for the API.
    pub fn reply(&self) -> SimReply {
        let p = self.state.lock().unwrap_or_else(|e| e.into_inner()).clone();
        SimReply {
            info: self.info.clone(),
            rest: self.rest.iter().flatten().map(|&c| round4(c)).collect(),
            triangles: self.triangles.clone(),
            fixed: self.fixed.clone(),
            state: Event::SimFrame(p),
        }
    }
}

/// The positions as streamed: flat, rounded to 0.1 µm.
fn positions(sim: &Simulator) -> Vec<f32> {
    sim.positions()
        .iter()
        .flat_map(|p| [round4(p.x) as f32, round4(p.y) as f32, round4(p.z) as f32])
        .collect()
}

/// The simulation thread: applies commands, steps in real time while anything moves, and
/// publishes a frame about every [`FRAME_INTERVAL`]; exits when its [`LiveSim`] is dropped.
fn run(
    initial: Simulator,
    rx: mpsc::Receiver<Command>,
    events: broadcast::Sender<Arc<str>>,
    state: Arc<Mutex<SimFrame>>,
) {
    let mut sim = initial.clone();
    let mut held: Option<usize> = None;
    let mut active = false;
    let mut still = 0usize;
    let mut frames = 0u64;
    let mut pending: Vec<Command> = Vec::new();
    // Frame rate and real-time factor over the last second of activity.
    let mut window: std::collections::VecDeque<(Instant, f64)> = Default::default();
    let mut error: Option<String> = None;
    loop {
        // Wait for a command while idle; take every pending one while active.
        if !active && pending.is_empty() {
            match rx.recv() {
                Ok(c) => pending.push(c),
                Err(_) => return,
            }
        }
        loop {
            match rx.try_recv() {
                Ok(c) => pending.push(c),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return,
            }
        }
        let mut reset = false;
        for c in pending.drain(..) {
            match c {
                Command::Drag { vertex, target } => {
                    if let Some(h) = held.filter(|&h| h != vertex) {
                        sim.release(h);
                    }
                    let t = V3::new(target[0], target[1], target[2]);
                    if sim.set_prescribed(vertex, t).is_ok() {
                        held = Some(vertex);
                    }
                }
                Command::Release => {
                    if let Some(h) = held.take() {
                        sim.release(h);
                    }
                }
                Command::Reset => {
                    sim = initial.clone();
                    held = None;
                    reset = true;
                }
            }
            error = None;
            active = true;
            still = 0;
        }
        let frame_start = Instant::now();
        let t_before = sim.time();
        if !reset {
            let max_steps = (FRAME_INTERVAL.as_secs_f64() * 1e3 / DT_MS)
                .round()
                .max(1.0) as usize;
            for _ in 0..max_steps {
                if let Err(e) = sim.step() {
                    // Back to rest; the client is told why.
                    error = Some(format!("{e}; the surface was reset to its rest shape"));
                    sim = initial.clone();
                    held = None;
                    break;
                }
                if frame_start.elapsed() >= FRAME_INTERVAL {
                    break;
                }
            }
        }
        let vmax = sim
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        if vmax < REST_SPEED {
            still += 1;
        } else {
            still = 0;
        }
        let resting = reset || error.is_some() || still >= REST_FRAMES;
        frames += 1;
        let now = Instant::now();
        window.push_back((now, sim.time() - t_before));
        while window
            .front()
            .is_some_and(|w| now - w.0 > Duration::from_secs(1))
        {
            window.pop_front();
        }
        let span = window
            .front()
            .map_or(0.0, |w| (now - w.0).as_secs_f64())
            .max(FRAME_INTERVAL.as_secs_f64());
        let simulated: f64 = window.iter().map(|w| w.1).sum();
        let p = SimFrame {
            positions: positions(&sim),
            held,
            t_ms: sim.time(),
            steps: sim.steps(),
            frame: frames,
            max_displacement_mm: sim.max_displacement(),
            resting,
            real_time_factor: simulated * 1e-3 / span,
            frames_per_second: window.len() as f64 / span,
            error: error.clone(),
        };
        // The state first: a client that got the frame and asks GET …/sim sees it.
        let text = Event::SimFrame(p.clone()).text();
        *state.lock().unwrap_or_else(|e| e.into_inner()) = p;
        let _ = events.send(text);
        if resting {
            active = false;
            window.clear();
            continue;
        }
        // Real time: wait out the rest of the frame (commands wait at most that long).
        if let Some(left) = FRAME_INTERVAL.checked_sub(frame_start.elapsed()) {
            std::thread::sleep(left);
        }
    }
}
