//! The `Cutter` trait: one device that runs whole jobs, reports progress, pauses and cancels.

use foldmold_core::pattern::PathKind;
use foldmold_core::plan::Plan;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::Arc;

/// Tool settings of one line kind. Which fields a device uses depends on the device: a Cameo uses the holder,
/// speed, force and depth; a laser uses power and speed. Each driver checks the ranges of its model before it
/// sends anything.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSettings {
    /// Cameo: tool holder (1 or 2).
    #[serde(default = "one")]
    pub holder: u32,
    /// Cameo: speed in the machine's units (1–10 or 1–30 by model). Laser: mm/min.
    pub speed: f64,
    /// Cameo: force (1–33).
    #[serde(default)]
    pub force: Option<u32>,
    /// Cameo AutoBlade depth (0–10), when the model has one.
    #[serde(default)]
    pub depth: Option<u32>,
    /// Laser: power in % of the machine's maximum (`$30`).
    #[serde(default)]
    pub power_pct: Option<f64>,
    /// How many times each path is followed.
    #[serde(default = "one")]
    pub passes: u32,
    /// Laser: air assist on (`M8`).
    #[serde(default)]
    pub air_assist: bool,
}

fn one() -> u32 {
    1
}

/// A job for a cutter: the plan of one sheet and the tool settings per line kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutJob {
    /// What to cut, in order.
    pub plan: Plan,
    /// Settings for draw paths.
    pub draw: ToolSettings,
    /// Settings for score paths.
    pub score: ToolSettings,
    /// Settings for cut paths.
    pub cut: ToolSettings,
}

impl CutJob {
    /// The settings of one kind.
    pub fn settings(&self, kind: PathKind) -> &ToolSettings {
        match kind {
            PathKind::Draw => &self.draw,
            PathKind::Score => &self.score,
            PathKind::Cut => &self.cut,
        }
    }
}

/// What a device is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeviceInfo {
    /// Stable id (`cameo:SERIAL`, `grbl:/dev/ttyUSB0`, `sim`).
    pub id: String,
    /// Model name (`cameo4`, `grbl-1.1h`, `simulated`).
    pub model: String,
    /// The longest piece of material it takes, width × height in mm.
    pub max_mm: [f64; 2],
}

/// The state of a device as shown to people.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceState {
    /// Ready for a job.
    Idle,
    /// Running a job.
    Cutting,
    /// Paused in a job.
    Paused,
    /// Not reachable.
    Offline,
    /// In an error state; see the last error.
    Error,
}

/// Progress of a running job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Fraction done, 0–1.
    pub fraction: f64,
    /// Strokes fully sent (or acknowledged).
    pub strokes_done: usize,
    /// Strokes in the job.
    pub strokes_total: usize,
    /// Bytes sent so far.
    pub bytes_sent: u64,
    /// Estimated seconds left.
    pub seconds_left: f64,
    /// Whether the device is paused.
    pub paused: bool,
}

/// The outcome of a finished job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutReport {
    /// Bytes sent to the device.
    pub bytes_sent: u64,
    /// Strokes cut.
    pub strokes: usize,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// Why a job did not finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CutError {
    /// A setting is outside what the model accepts; nothing was sent.
    #[error("invalid setting: {0}")]
    Setting(String),
    /// The device is not ready (no media, alarm, laser mode off, ...); nothing was sent.
    #[error("device not ready: {0}")]
    NotReady(String),
    /// The job does not fit the machine's bed or mat; nothing was sent.
    #[error("the job does not fit the device: {0}")]
    TooLarge(String),
    /// The device reported an error during the job.
    #[error("the device reported an error: {0}")]
    Device(String),
    /// The device answered something the protocol does not allow.
    #[error("the device answered nonsense: {0}")]
    Protocol(String),
    /// The device stopped answering (or never did) while the link stayed open.
    #[error("the device stopped answering: {0}")]
    Silent(String),
    /// The link failed (unplugged, closed).
    #[error(transparent)]
    Link(#[from] crate::link::LinkError),
    /// The job was cancelled; the machine was left idle and parked.
    #[error("the job was cancelled")]
    Cancelled,
}

/// Pause and cancel requests for a running job, shared between the job's thread and whoever controls it.
#[derive(Debug, Clone, Default)]
pub struct CutControl(Arc<AtomicU8>);

const RUN: u8 = 0;
const PAUSE: u8 = 1;
const CANCEL: u8 = 2;

impl CutControl {
    /// A control in the running state.
    pub fn new() -> Self {
        Self::default()
    }
    /// Ask the job to pause (stop sending and hold).
    pub fn pause(&self) {
        let _ = self
            .0
            .compare_exchange(RUN, PAUSE, Ordering::SeqCst, Ordering::SeqCst);
    }
    /// Ask a paused job to go on.
    pub fn resume(&self) {
        let _ = self
            .0
            .compare_exchange(PAUSE, RUN, Ordering::SeqCst, Ordering::SeqCst);
    }
    /// Ask the job to stop, leave the machine safe and return [`CutError::Cancelled`].
    pub fn cancel(&self) {
        self.0.store(CANCEL, Ordering::SeqCst);
    }
    /// Whether a pause is requested.
    pub fn is_paused(&self) -> bool {
        self.0.load(Ordering::SeqCst) == PAUSE
    }
    /// Whether a cancel is requested.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst) == CANCEL
    }
}

/// A device that runs jobs. `run` blocks until the job ends; call it from a thread of its own.
pub trait Cutter: Send {
    /// What the device is.
    fn info(&self) -> DeviceInfo;
    /// Runs one job, calling `progress` as it goes and obeying `control`.
    fn run(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<CutReport, CutError>;
}
