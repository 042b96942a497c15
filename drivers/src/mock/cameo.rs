//! A strict mock Silhouette, behind [`crate::usb::BulkDevice`] (and so, through [`crate::usb::UsbLink`], behind
//! [`crate::Link`]).
//!
//! It follows gpgl.md §11: it presents a Silhouette's descriptors, refuses I/O before interface 0 is claimed
//! and on any endpoint but 0x01 OUT and 0x82 IN, parses the OUT bytes as a stream (`ESC x` is two bytes,
//! everything else ends on ETX, several commands per transfer), answers queries and status FIFO, reports
//! status `1` while it has work (simulated time: moves at the set speed, tool changes, AutoBlade clicks), `2`
//! without media, `3` when paused on its "panel", holds back the last command until another arrives
//! (look-ahead), and stalls OUT transfers while its input buffer is full. It can be unplugged at a chosen byte,
//! stop answering ([`MockCameo::stall_replies`]) or garble its answers into line noise
//! ([`MockCameo::garble_replies`]).
//!
//! Where the real machine fails silently it is stricter: it rejects non-ASCII bytes, unknown commands and
//! escapes, malformed numbers, values outside its model's ranges, holder 2 on a one-holder model, `TF` on holder
//! 2, the permanent calibration commands `FB` and `TB72`, moves outside the clip window, data before the setup
//! (orientation, clip window, tool, speed and force), a later tool block that does not start with `L0`, and a job
//! without its end sequence. A rejected command is recorded as a [`Violation`] and fails the transfer that
//! carried it.
//!
//! What it cuts is recorded as pen-down polylines in mm ([`MockCut`]) with the tool settings in effect, so
//! tests compare them with the plan.

use crate::gpgl::encode::{end_sequence, ESC, ETX};
use crate::gpgl::model::{fg_name, Family, Model, SU_PER_MM};
use crate::usb::{BulkDevice, BulkError, UsbDescriptor, UsbLink, EP_IN, EP_OUT};
use foldmold_core::pattern::Point2;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// How the mock behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct MockConfig {
    /// The serial number string.
    pub serial: String,
    /// Simulated seconds per wall-clock second (1 = real time; tests use 1000 or more).
    pub time_scale: f64,
    /// Size of the input buffer in bytes (unexecuted commands, the held one included). At least 64.
    pub buffer_bytes: usize,
    /// Tool codes answered to `ESC NAK`, one per holder (2 = AutoBlade, 0 = empty).
    pub tools: Vec<u32>,
    /// Firmware version in the `FG` reply.
    pub firmware: String,
}

impl Default for MockConfig {
    fn default() -> Self {
        MockConfig {
            serial: "MOCK0001".into(),
            time_scale: 1000.0,
            buffer_bytes: 16 * 1024,
            tools: vec![2, 0],
            firmware: "V1.60".into(),
        }
    }
}

/// One pen-down polyline the mock cut, with the tool settings in effect.
#[derive(Debug, Clone, PartialEq)]
pub struct MockCut {
    /// Tool holder (1 on models without holder numbers).
    pub holder: u32,
    /// Speed (`!`).
    pub speed: u32,
    /// Force (`FX`).
    pub force: u32,
    /// Blade offset (`FC`) in SU.
    pub offset_su: u32,
    /// AutoBlade depth (`TF`) last set, if any.
    pub depth: Option<u32>,
    /// Points in mm, `[x, y]` on the sheet.
    pub points: Vec<Point2>,
}

/// Something the mock refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Violation {
    /// I/O before interface 0 was claimed.
    #[error("I/O before interface 0 was claimed")]
    NotClaimed,
    /// A transfer to an endpoint a Silhouette does not have.
    #[error("transfer to endpoint {0:#04x}: a Silhouette has only 0x01 OUT and 0x82 IN")]
    WrongEndpoint(u8),
    /// A byte that is not printable ASCII inside a command.
    #[error("byte {byte:#04x} is not printable ASCII (in {command:?})")]
    NonAscii {
        /// The byte.
        byte: u8,
        /// The command so far.
        command: String,
    },
    /// A command the mock does not know.
    #[error("unknown command {0:?}")]
    UnknownCommand(String),
    /// An escape the mock does not know.
    #[error("unknown escape ESC {0:#04x}")]
    UnknownEscape(u8),
    /// An escape that arrived in the middle of a command.
    #[error("escape in the middle of command {0:?}")]
    EscapeInCommand(String),
    /// Wrong number or shape of parameters.
    #[error("malformed command {command:?}: {reason}")]
    Malformed {
        /// The command.
        command: String,
        /// What is wrong.
        reason: String,
    },
    /// A value outside the model's range.
    #[error("{command:?}: {what} = {value} is outside {range} on this model")]
    OutOfRange {
        /// The command.
        command: String,
        /// Which parameter.
        what: String,
        /// The value sent.
        value: String,
        /// The allowed range.
        range: String,
    },
    /// A command this model does not take (e.g. `J` on a legacy model, `TJ` before the Cameo 4).
    #[error("{0:?} is not for this model")]
    NotForModel(String),
    /// Holder 2 on a one-holder model.
    #[error("{0:?} selects holder 2 but this model has one tool holder")]
    SecondHolder(String),
    /// `TF` (AutoBlade depth) for holder 2.
    #[error("{0:?}: the AutoBlade depth is for holder 1 only")]
    DepthOnHolder2(String),
    /// A permanent calibration write (`FB`, `TB72`).
    #[error("{0:?} writes permanent calibration; the mock refuses it")]
    Calibration(String),
    /// A known command the mock does not simulate (`BE`, `BZ`, relative moves).
    #[error("{0:?} is not simulated by the mock")]
    Unsupported(String),
    /// A move outside the clip window.
    #[error("{command:?} is outside the clip window 0,0–{window_y},{window_x}")]
    OutsideWindow {
        /// The command.
        command: String,
        /// Window lower-right y.
        window_y: i64,
        /// Window lower-right x.
        window_x: i64,
    },
    /// Data before the setup and tool block.
    #[error("{command:?} before the setup: missing {missing}")]
    DataBeforeSetup {
        /// The command.
        command: String,
        /// What setup was missing.
        missing: String,
    },
    /// A tool block after data that does not start with `L0`.
    #[error("{0:?} starts a tool block after data without L0 first")]
    ToolBlockWithoutL0(String),
    /// A job whose data was not followed by the end sequence.
    #[error("the job ended without the end sequence (L0 \\0,0 M0,0 J0 FN0 TB50,0, or M… SO0)")]
    MissingEnd,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct ToolState {
    speed: Option<u32>,
    force: Option<u32>,
    offset: u32,
    depth: Option<u32>,
}

#[derive(Debug, Clone, PartialEq)]
enum Op {
    Move(i64, i64),
    Draw(Vec<(i64, i64)>),
    Select(u32),
    Speed(u32, u32),
    Force(u32, u32),
    Offset(u32, u32),
    Depth(u32),
    Other,
}

#[derive(Debug, Clone)]
struct Queued {
    op: Op,
    bytes: usize,
}

/// Parse-side protocol state (what has been sent), separate from the machine that executes later.
#[derive(Debug, Default)]
struct Proto {
    pending: Vec<u8>,
    esc: bool,
    orientation: bool,
    tb50: bool,
    upper_left: bool,
    window: Option<(i64, i64)>,
    holder: Option<u32>,
    speed: [bool; 3],
    force: [bool; 3],
    data_since_end: bool,
    /// Data since the last `L0`: a new tool block must start with `L0`.
    data_since_l0: bool,
    end_idx: usize,
    last_was_move: bool,
}

impl Proto {
    fn reset_job(&mut self) {
        let pending = std::mem::take(&mut self.pending);
        *self = Proto {
            pending,
            ..Proto::default()
        };
    }
}

#[derive(Debug)]
struct Machine {
    pos: (i64, i64),
    holder: u32,
    tools: [ToolState; 3],
    current: Option<MockCut>,
    /// Simulated seconds left of the op at the queue's front.
    front_left: Option<f64>,
    last_advance: Instant,
}

#[derive(Debug)]
struct Inner {
    model: &'static Model,
    config: MockConfig,
    plugged: bool,
    session: u64,
    claimed: bool,
    media: bool,
    panel_paused: bool,
    unplug_at: Option<u64>,
    bytes_in: u64,
    proto: Proto,
    held: Option<Queued>,
    queue: VecDeque<Queued>,
    queued_bytes: usize,
    replies: VecDeque<Vec<u8>>,
    machine: Machine,
    cuts: Vec<MockCut>,
    violations: Vec<Violation>,
    received: Vec<String>,
    stalls: u64,
    underruns: u64,
    max_queued: usize,
    statuses: Vec<u8>,
    /// Replies are thrown away (a stall).
    mute: bool,
    /// This many next replies are garbled.
    garble: usize,
}

/// What a garbled reply turns into: bytes that are no GPGL answer, ending on ETX.
const NOISE: &[u8] = &[0xfe, b'#', 0x00, b'9', ETX];

/// The mock cutter. Clone it freely: every clone is a handle to the same machine.
#[derive(Debug, Clone)]
pub struct MockCameo(Arc<Mutex<Inner>>);

/// One USB session with the mock (what `open` on the bus gives): a [`BulkDevice`].
#[derive(Debug)]
pub struct MockUsbDevice {
    mock: MockCameo,
    session: u64,
}

fn lock(m: &Mutex<Inner>) -> MutexGuard<'_, Inner> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl MockCameo {
    /// A mock of `model` with media loaded, not paused, plugged in.
    pub fn new(model: &'static Model, config: MockConfig) -> Self {
        let config = MockConfig {
            buffer_bytes: config.buffer_bytes.max(64),
            ..config
        };
        MockCameo(Arc::new(Mutex::new(Inner {
            model,
            config,
            plugged: true,
            session: 0,
            claimed: false,
            media: true,
            panel_paused: false,
            unplug_at: None,
            bytes_in: 0,
            proto: Proto::default(),
            held: None,
            queue: VecDeque::new(),
            queued_bytes: 0,
            replies: VecDeque::new(),
            machine: Machine::new(),
            cuts: Vec::new(),
            violations: Vec::new(),
            received: Vec::new(),
            stalls: 0,
            underruns: 0,
            max_queued: 0,
            statuses: Vec::new(),
            mute: false,
            garble: 0,
        })))
    }

    fn inner(&self) -> MutexGuard<'_, Inner> {
        lock(&self.0)
    }

    /// The model it plays.
    pub fn model(&self) -> &'static Model {
        self.inner().model
    }

    /// A new USB session (the device as found on the bus, interface not yet claimed).
    pub fn device(&self) -> MockUsbDevice {
        let mut g = self.inner();
        g.session += 1;
        g.claimed = false;
        g.proto.pending.clear();
        g.proto.esc = false;
        MockUsbDevice {
            mock: self.clone(),
            session: g.session,
        }
    }

    /// A new session opened as the driver opens a real cutter: a [`UsbLink`] with interface 0 claimed.
    pub fn connect(&self) -> Result<UsbLink<MockUsbDevice>, crate::LinkError> {
        UsbLink::open(self.device())
    }

    /// A [`crate::gpgl::GpglCutter`] driving this mock (id `cameo:SERIAL`), opening a new session per job as
    /// the USB cutter does: what the daemon's tests attach.
    pub fn cutter(
        &self,
        options: crate::gpgl::GpglOptions,
    ) -> crate::gpgl::GpglCutter<UsbLink<MockUsbDevice>> {
        let (model, serial) = {
            let g = self.inner();
            (g.model, g.config.serial.clone())
        };
        let mock = self.clone();
        let open: crate::gpgl::Opener<UsbLink<MockUsbDevice>> =
            Box::new(move || Ok((mock.connect()?, Some(model))));
        crate::gpgl::GpglCutter::new(format!("cameo:{serial}"), model, open, options)
    }

    /// Loads or removes the media.
    pub fn set_media(&self, loaded: bool) {
        self.inner().media = loaded;
    }

    /// Pauses or resumes as the front panel's pause key would.
    pub fn set_panel_paused(&self, paused: bool) {
        let mut g = self.inner();
        g.advance();
        g.panel_paused = paused;
    }

    /// Changes the simulated speed (0 = the machine stops working off its buffer: a jam that still says busy).
    pub fn set_time_scale(&self, scale: f64) {
        let mut g = self.inner();
        g.advance();
        g.config.time_scale = scale.max(0.0);
    }

    /// Unplugs the cutter once it has taken `n` more bytes (0 = at the next write).
    pub fn unplug_after(&self, n: u64) {
        let mut g = self.inner();
        g.unplug_at = Some(g.bytes_in + n);
    }

    /// Stops (`true`) or restores (`false`) every answer: the cutter still takes and runs commands but its
    /// replies are lost, as with a firmware that hangs its USB IN side.
    pub fn stall_replies(&self, stalled: bool) {
        let mut g = self.inner();
        g.mute = stalled;
        g.replies.clear();
    }

    /// Garbles the next `n` replies into bytes that are no GPGL answer (line noise), each still ending on ETX.
    pub fn garble_replies(&self, n: usize) {
        self.inner().garble = n;
    }

    /// Unplugs the cutter now.
    pub fn unplug(&self) {
        self.inner().unplug();
    }

    /// Plugs the cutter back in: it starts like after power-up (empty buffers, at the origin).
    pub fn replug(&self) {
        let mut g = self.inner();
        g.plugged = true;
        g.unplug_at = None;
        g.proto = Proto::default();
        g.held = None;
        g.queue.clear();
        g.queued_bytes = 0;
        g.replies.clear();
        g.machine = Machine::new();
        g.mute = false;
        g.garble = 0;
    }

    /// Whether it is plugged in.
    pub fn is_plugged(&self) -> bool {
        self.inner().plugged
    }

    /// Every pen-down polyline cut so far (a stroke still being cut included).
    pub fn cuts(&self) -> Vec<MockCut> {
        let mut g = self.inner();
        g.advance();
        let mut out = g.cuts.clone();
        out.extend(g.machine.current.clone().filter(|c| c.points.len() >= 2));
        out
    }

    /// Forgets what was cut, the violations and the log.
    pub fn clear_records(&self) {
        let mut g = self.inner();
        g.cuts.clear();
        g.violations.clear();
        g.received.clear();
        g.statuses.clear();
        g.stalls = 0;
        g.underruns = 0;
    }

    /// Everything the mock refused.
    pub fn violations(&self) -> Vec<Violation> {
        self.inner().violations.clone()
    }

    /// Every command received, as text (escapes as `ESC 0x05` etc.), in order.
    pub fn received(&self) -> Vec<String> {
        self.inner().received.clone()
    }

    /// How many OUT transfers had to wait for room in the buffer.
    pub fn stalls(&self) -> u64 {
        self.inner().stalls
    }

    /// How often the machine ran out of work in the middle of a job's data (the head stopped mid-path).
    pub fn underruns(&self) -> u64 {
        self.inner().underruns
    }

    /// The most bytes the buffer held at once.
    pub fn max_buffered(&self) -> usize {
        self.inner().max_queued
    }

    /// The status digits it answered, in order.
    pub fn statuses(&self) -> Vec<u8> {
        self.inner().statuses.clone()
    }

    /// Whether the machine is idle: nothing queued (a held-back last command does not count).
    pub fn is_idle(&self) -> bool {
        let mut g = self.inner();
        g.advance();
        g.queue.is_empty()
    }

    /// The carriage position in mm, `[x, y]`.
    pub fn position_mm(&self) -> Point2 {
        let mut g = self.inner();
        g.advance();
        let (y, x) = g.machine.pos;
        [x as f64 / SU_PER_MM, y as f64 / SU_PER_MM]
    }

    /// The bytes of the command held back by the look-ahead, as text.
    pub fn held(&self) -> Option<String> {
        let g = self.inner();
        g.held.as_ref().map(|q| format!("{:?}", q.op))
    }
}

impl Machine {
    fn new() -> Machine {
        Machine {
            pos: (0, 0),
            holder: 1,
            tools: [ToolState::default(); 3],
            current: None,
            front_left: None,
            last_advance: Instant::now(),
        }
    }
}

fn su_dist(a: (i64, i64), b: (i64, i64)) -> f64 {
    (((a.0 - b.0) as f64).powi(2) + ((a.1 - b.1) as f64).powi(2)).sqrt() / SU_PER_MM
}

fn mm(p: (i64, i64)) -> Point2 {
    [p.1 as f64 / SU_PER_MM, p.0 as f64 / SU_PER_MM]
}

impl Inner {
    fn unplug(&mut self) {
        self.plugged = false;
        self.claimed = false;
        self.finish_current();
    }

    fn finish_current(&mut self) {
        if let Some(c) = self.machine.current.take() {
            if c.points.len() >= 2 {
                self.cuts.push(c);
            }
        }
    }

    /// Simulated seconds an op takes.
    fn duration(&self, op: &Op) -> f64 {
        let tool = self.machine.tools[self.machine.holder.min(2) as usize];
        // About 20 mm/s per speed unit on the mock (a Cameo 4 at 30 ≈ 600 mm/s).
        let mm_s = tool.speed.unwrap_or(5).max(1) as f64 * 20.0;
        match op {
            Op::Move(y, x) => su_dist(self.machine.pos, (*y, *x)) / (mm_s * 2.0) + 0.02,
            Op::Draw(pts) => {
                let mut at = self.machine.pos;
                let mut len = 0.0;
                for p in pts {
                    len += su_dist(at, *p);
                    at = *p;
                }
                len / mm_s
            }
            Op::Select(_) => 0.5,
            Op::Depth(d) => 1.0 + 0.2 * (10u32.saturating_sub(*d)) as f64,
            _ => 0.0,
        }
    }

    fn execute(&mut self, op: Op) {
        let m = &mut self.machine;
        match op {
            Op::Move(y, x) => {
                if let Some(c) = m.current.take() {
                    if c.points.len() >= 2 {
                        self.cuts.push(c);
                    }
                }
                self.machine.pos = (y, x);
            }
            Op::Draw(pts) => {
                let t = m.tools[m.holder.min(2) as usize];
                let start = mm(m.pos);
                let holder = m.holder;
                let cur = m.current.get_or_insert_with(|| MockCut {
                    holder,
                    speed: t.speed.unwrap_or(0),
                    force: t.force.unwrap_or(0),
                    offset_su: t.offset,
                    depth: t.depth,
                    points: vec![start],
                });
                for p in pts {
                    cur.points.push(mm(p));
                    m.pos = p;
                }
            }
            Op::Select(n) => {
                self.finish_current();
                self.machine.holder = n;
            }
            Op::Speed(s, n) => m.tools[n as usize].speed = Some(s),
            Op::Force(f, n) => m.tools[n as usize].force = Some(f),
            Op::Offset(p, n) => m.tools[n as usize].offset = p,
            Op::Depth(d) => m.tools[1].depth = Some(d),
            Op::Other => {}
        }
    }

    /// Runs queued ops for the simulated time since the last call.
    fn advance(&mut self) {
        let now = Instant::now();
        let mut dt =
            now.duration_since(self.machine.last_advance).as_secs_f64() * self.config.time_scale;
        self.machine.last_advance = now;
        if self.panel_paused || !self.plugged {
            return;
        }
        while let Some(front) = self.queue.front() {
            let left = match self.machine.front_left {
                Some(l) => l,
                None => self.duration(&front.op),
            };
            if left > dt {
                self.machine.front_left = Some(left - dt);
                return;
            }
            dt -= left;
            self.machine.front_left = None;
            if let Some(q) = self.queue.pop_front() {
                self.queued_bytes -= q.bytes;
                self.execute(q.op);
                if self.queue.is_empty() && self.proto.data_since_end {
                    self.underruns += 1;
                }
            }
        }
    }

    fn status(&mut self) -> u8 {
        self.advance();
        let s = if !self.media {
            b'2'
        } else if self.panel_paused {
            b'3'
        } else if !self.queue.is_empty() {
            b'1'
        } else {
            b'0'
        };
        self.statuses.push(s);
        s
    }

    fn reject(&mut self, v: Violation) -> Result<(), BulkError> {
        let msg = format!("mock {} rejected the traffic: {v}", self.model.name);
        self.violations.push(v);
        Err(BulkError::Other(msg))
    }

    /// Takes in one OUT transfer's bytes.
    fn feed(&mut self, data: &[u8]) -> Result<(), BulkError> {
        for &b in data {
            if self.proto.esc {
                self.proto.esc = false;
                self.escape(b)?;
                continue;
            }
            match b {
                ESC => {
                    if !self.proto.pending.is_empty() {
                        let c = String::from_utf8_lossy(&self.proto.pending).into_owned();
                        self.proto.pending.clear();
                        return self.reject(Violation::EscapeInCommand(c));
                    }
                    self.proto.esc = true;
                }
                ETX => {
                    let bytes = std::mem::take(&mut self.proto.pending);
                    // Only printable ASCII reaches here.
                    let text = String::from_utf8_lossy(&bytes).into_owned();
                    self.command(&text, bytes.len() + 1)?;
                }
                0x20..=0x7E => self.proto.pending.push(b),
                _ => {
                    let command = String::from_utf8_lossy(&self.proto.pending).into_owned();
                    self.proto.pending.clear();
                    return self.reject(Violation::NonAscii { byte: b, command });
                }
            }
        }
        Ok(())
    }

    fn escape(&mut self, b: u8) -> Result<(), BulkError> {
        self.received.push(format!("ESC {b:#04x}"));
        match b {
            0x05 => {
                let s = self.status();
                self.replies.push_back(vec![s, ETX]);
            }
            0x04 => {
                if self.proto.data_since_end {
                    self.proto.reset_job();
                    return self.reject(Violation::MissingEnd);
                }
                self.proto.reset_job();
            }
            0x15 if self.model.family == Family::Cameo4 => {
                let tools: Vec<String> = self
                    .config
                    .tools
                    .iter()
                    .take(self.model.holders as usize)
                    .map(|t| t.to_string())
                    .collect();
                let mut r = tools.join(",").into_bytes();
                r.push(ETX);
                self.replies.push_back(r);
            }
            0x0B if self.model.family == Family::Cameo4 => {}
            0x15 | 0x0B => return self.reject(Violation::NotForModel(format!("ESC {b:#04x}"))),
            _ => return self.reject(Violation::UnknownEscape(b)),
        }
        Ok(())
    }

    fn reply(&mut self, text: &str) {
        let mut r = text.as_bytes().to_vec();
        r.push(ETX);
        self.replies.push_back(r);
    }

    /// Puts an executable op behind the held one (look-ahead) and holds this one.
    fn enqueue(&mut self, op: Op, bytes: usize) {
        if let Some(h) = self.held.take() {
            self.queue.push_back(h);
        }
        self.held = Some(Queued { op, bytes });
        self.queued_bytes += bytes;
        self.max_queued = self.max_queued.max(self.queued_bytes);
    }

    fn release_held(&mut self) {
        if let Some(h) = self.held.take() {
            self.queue.push_back(h);
        }
    }

    fn command(&mut self, text: &str, bytes: usize) -> Result<(), BulkError> {
        self.received.push(text.to_string());
        self.advance();
        let (mn, args) = split_mnemonic(text);
        let Some(mn) = mn else {
            return self.reject(Violation::UnknownCommand(text.into()));
        };
        let nums = match parse_numbers(args, matches!(mn, "M" | "D")) {
            Ok(n) => n,
            Err(reason) => {
                return self.reject(Violation::Malformed {
                    command: text.into(),
                    reason,
                })
            }
        };
        let model = self.model;
        let legacy = model.family == Family::Legacy;
        let c4 = model.family == Family::Cameo4;
        let mut op = Op::Other;
        let count = |want: &[usize]| -> Result<(), Violation> {
            if want.contains(&nums.len()) {
                Ok(())
            } else {
                Err(Violation::Malformed {
                    command: text.into(),
                    reason: format!("takes {} parameter(s), got {}", join(want), nums.len()),
                })
            }
        };
        let int = |i: usize| nums[i].round() as i64;
        let range = |what: &str, v: i64, lo: i64, hi: i64| -> Result<(), Violation> {
            if v < lo || v > hi {
                Err(Violation::OutOfRange {
                    command: text.into(),
                    what: what.into(),
                    value: v.to_string(),
                    range: format!("{lo}–{hi}"),
                })
            } else {
                Ok(())
            }
        };
        // The holder parameter: 0, 1 or 2 on two-holder models, 0 or 1 on one-holder models; absent on legacy.
        let holder = |i: usize| -> Result<u32, Violation> {
            let n = int(i);
            if n == 2 && model.holders == 1 {
                return Err(Violation::SecondHolder(text.into()));
            }
            range("holder", n, 0, model.holders as i64)?;
            Ok(if n == 0 { 1 } else { n as u32 })
        };
        let checked: Result<(), Violation> = (|| {
            match mn {
                "FG" => {
                    count(&[0])?;
                    let r = format!("{} {}", fg_name(model), self.config.firmware);
                    self.reply(&format!("{r:<17}"));
                    return Ok(());
                }
                "TB" => {
                    if nums.is_empty() {
                        count(&[1, 2])?;
                    }
                    match int(0) {
                        71 => {
                            count(&[1])?;
                            if legacy {
                                return Err(Violation::NotForModel(text.into()));
                            }
                            self.reply("    0,    0");
                            return Ok(());
                        }
                        50 => {
                            count(&[2])?;
                            range("orientation", int(1), 0, 1)?;
                            self.proto.tb50 = true;
                        }
                        72 => return Err(Violation::Calibration(text.into())),
                        99 | 51 | 52 | 53 | 54 | 55 => {}
                        23 | 123 | 124 => {
                            // No registration marks on the mock's sheet: "not found".
                            self.reply("    1");
                            return Ok(());
                        }
                        _ => return Err(Violation::UnknownCommand(text.into())),
                    }
                }
                "FA" | "[" => {
                    count(&[0])?;
                    self.reply("    0,    0");
                    return Ok(());
                }
                "U" => {
                    count(&[0])?;
                    let [y, x] = model.limits_su();
                    self.reply(&format!("{y:>6},{x:>6}"));
                    return Ok(());
                }
                "TC" => {
                    count(&[0])?;
                    if model.family != Family::Cameo3 {
                        return Err(Violation::NotForModel(text.into()));
                    }
                    self.reply("    0,    0");
                    return Ok(());
                }
                "FQ" => {
                    count(&[1])?;
                    self.reply("    5");
                    return Ok(());
                }
                "TI" | "TO" | "FM" if !c4 => return Err(Violation::NotForModel(text.into())),
                "TI" | "TO" => {
                    count(&[0])?;
                }
                "FM" => {
                    count(&[1])?;
                    range("FM", int(0), 0, 1)?;
                }
                "FB" => return Err(Violation::Calibration(text.into())),
                "BE" | "BZ" | "O" | "E" => return Err(Violation::Unsupported(text.into())),
                "!" => {
                    count(if legacy { &[1] } else { &[1, 2] })?;
                    range("speed", int(0), 1, model.max_speed as i64)?;
                    let n = if nums.len() == 2 {
                        holder(1)?
                    } else {
                        self.proto.holder.unwrap_or(1)
                    };
                    self.proto.speed[n as usize] = true;
                    op = Op::Speed(int(0) as u32, n);
                }
                "FX" => {
                    count(if legacy { &[1] } else { &[1, 2] })?;
                    range("force", int(0), 1, model.max_force as i64)?;
                    let n = if nums.len() == 2 {
                        holder(1)?
                    } else {
                        self.proto.holder.unwrap_or(1)
                    };
                    self.proto.force[n as usize] = true;
                    op = Op::Force(int(0) as u32, n);
                }
                "FC" => {
                    count(if legacy { &[1] } else { &[3] })?;
                    range("blade offset", int(0), 0, 46)?;
                    let n = if legacy {
                        1
                    } else {
                        range("FC's second parameter", int(1), 1, 1)?;
                        holder(2)?
                    };
                    op = Op::Offset(int(0) as u32, n);
                }
                "FE" => {
                    count(&[2])?;
                    range("lift", int(0), 0, 1)?;
                    if legacy {
                        range("FE's second parameter", int(1), 0, 0)?;
                    } else {
                        holder(1)?;
                    }
                }
                "FF" => {
                    count(&[3])?;
                    range("overcut start", int(0), 0, 50)?;
                    range("overcut end", int(1), 0, 50)?;
                    if legacy {
                        range("FF's third parameter", int(2), 0, 0)?;
                    } else {
                        holder(2)?;
                    }
                }
                "TF" => {
                    if legacy {
                        return Err(Violation::NotForModel(text.into()));
                    }
                    count(&[2])?;
                    range("AutoBlade depth", int(0), 0, 10)?;
                    if int(1) == 2 {
                        return Err(Violation::DepthOnHolder2(text.into()));
                    }
                    range("TF's holder", int(1), 1, 1)?;
                    op = Op::Depth(int(0) as u32);
                }
                "J" => {
                    if legacy {
                        return Err(Violation::NotForModel(text.into()));
                    }
                    count(&[1])?;
                    let n = int(0);
                    if n == 2 && model.holders == 1 {
                        return Err(Violation::SecondHolder(text.into()));
                    }
                    range("holder", n, 0, model.holders as i64)?;
                    if n > 0 && self.proto.data_since_l0 {
                        return Err(Violation::ToolBlockWithoutL0(text.into()));
                    }
                    self.proto.holder = (n > 0).then_some(n as u32);
                    op = Op::Select(n.max(1) as u32);
                }
                "TJ" => {
                    if !c4 {
                        return Err(Violation::NotForModel(text.into()));
                    }
                    count(&[1])?;
                    range("acceleration", int(0), 0, 10)?;
                }
                "TG" => {
                    if legacy {
                        return Err(Violation::NotForModel(text.into()));
                    }
                    count(&[1])?;
                    if ![0, 1, 2, 3, 8, 9, 11].contains(&int(0)) {
                        return Err(Violation::OutOfRange {
                            command: text.into(),
                            what: "mat".into(),
                            value: int(0).to_string(),
                            range: "0, 1, 2, 3, 8, 9 or 11".into(),
                        });
                    }
                    self.new_job_starts()?;
                }
                "FW" => {
                    count(&[1])?;
                    let m = int(0);
                    if !((100..=138).contains(&m) || m == 300) {
                        return Err(Violation::OutOfRange {
                            command: text.into(),
                            what: "media".into(),
                            value: m.to_string(),
                            range: "100–138 or 300".into(),
                        });
                    }
                    self.new_job_starts()?;
                }
                "FN" => {
                    count(&[1])?;
                    range("orientation", int(0), 0, 1)?;
                    self.proto.orientation = true;
                }
                "FY" => {
                    count(&[1])?;
                    range("trackenhancing", int(0), 0, 1)?;
                }
                "FU" => {
                    count(&[1, 2])?;
                }
                "FO" => {
                    count(&[1])?;
                }
                "\\" | "Z" => {
                    count(&[2])?;
                    let [ly, lx] = model.limits_su();
                    range("y", int(0), 0, ly)?;
                    range("x", int(1), 0, lx)?;
                    if mn == "\\" {
                        self.proto.upper_left = true;
                    } else {
                        if int(0) == 0 || int(1) == 0 {
                            return Err(Violation::Malformed {
                                command: text.into(),
                                reason: "the clip window is empty".into(),
                            });
                        }
                        self.proto.window = Some((int(0), int(1)));
                    }
                }
                "M" | "D" => {
                    if mn == "M" {
                        count(&[2])?;
                    } else if nums.len() < 2 || nums.len() % 2 != 0 {
                        return Err(Violation::Malformed {
                            command: text.into(),
                            reason: "takes pairs of y,x".into(),
                        });
                    }
                    self.check_setup(text)?;
                    let (wy, wx) = self.proto.window.unwrap_or((0, 0));
                    let pts: Vec<(i64, i64)> = nums
                        .chunks(2)
                        .map(|c| (c[0].round() as i64, c[1].round() as i64))
                        .collect();
                    if pts.iter().any(|&(y, x)| y < 0 || x < 0 || y > wy || x > wx) {
                        return Err(Violation::OutsideWindow {
                            command: text.into(),
                            window_y: wy,
                            window_x: wx,
                        });
                    }
                    if mn == "D" {
                        self.proto.data_since_end = true;
                        self.proto.data_since_l0 = true;
                        op = Op::Draw(pts);
                    } else {
                        op = Op::Move(pts[0].0, pts[0].1);
                    }
                }
                "L" => {
                    count(&[1])?;
                    range("line type", int(0), 0, 0)?;
                    self.proto.data_since_l0 = false;
                }
                "SO" => {
                    count(&[1])?;
                    range("SO", int(0), 0, 0)?;
                }
                "H" | "TT" => {
                    count(&[0])?;
                }
                _ => return Err(Violation::UnknownCommand(text.into())),
            }
            // An executable command: queue it behind the held one.
            self.enqueue(std::mem::replace(&mut op, Op::Other), bytes);
            self.track_end(text, mn);
            Ok(())
        })();
        match checked {
            Ok(()) => {
                if matches!(mn, "FG" | "FA" | "[" | "U" | "TC" | "FQ")
                    || (mn == "TB"
                        && matches!(
                            nums.first().map(|n| n.round() as i64),
                            Some(71 | 23 | 123 | 124)
                        ))
                {
                    // A query releases the held command but is answered at once and holds nothing.
                    self.release_held();
                }
                Ok(())
            }
            Err(v) => self.reject(v),
        }
    }

    /// A job's setup (TG, FW) begins: the previous job must have ended properly.
    fn new_job_starts(&mut self) -> Result<(), Violation> {
        if self.proto.data_since_end {
            self.proto.reset_job();
            return Err(Violation::MissingEnd);
        }
        Ok(())
    }

    fn check_setup(&self, text: &str) -> Result<(), Violation> {
        let p = &self.proto;
        let mut missing = Vec::new();
        if !p.orientation || !p.tb50 {
            missing.push("FN0 TB50,0");
        }
        if !p.upper_left || p.window.is_none() {
            missing.push("the clip window (\\ and Z)");
        }
        if self.model.sends_j() && p.holder.is_none() && !(text == "M0,0" && p.end_idx >= 2) {
            missing.push("a tool holder (J1 or J2)");
        }
        let h = p.holder.unwrap_or(1) as usize;
        if !p.speed[h] && p.end_idx < 2 {
            missing.push("the speed (!)");
        }
        if !p.force[h] && p.end_idx < 2 {
            missing.push("the force (FX)");
        }
        if missing.is_empty() {
            Ok(())
        } else {
            Err(Violation::DataBeforeSetup {
                command: text.into(),
                missing: missing.join(", "),
            })
        }
    }

    /// Follows the end sequence; when complete, the job is over and a new one needs its setup again.
    fn track_end(&mut self, text: &str, mn: &str) {
        let expected: Vec<Vec<u8>> = end_sequence(self.model);
        let matches = |i: usize| {
            expected
                .get(i)
                .is_some_and(|e| &e[..e.len() - 1] == text.as_bytes())
        };
        if matches(self.proto.end_idx) {
            self.proto.end_idx += 1;
        } else if matches(0) {
            self.proto.end_idx = 1;
        } else {
            self.proto.end_idx = 0;
        }
        let so_end = mn == "SO" && self.proto.last_was_move;
        self.proto.last_was_move = mn == "M";
        if self.proto.end_idx == expected.len() || so_end {
            self.proto.reset_job();
        }
    }
}

fn join(v: &[usize]) -> String {
    v.iter()
        .map(|n| n.to_string())
        .collect::<Vec<_>>()
        .join(" or ")
}

const TWO_LETTER: &[&str] = &[
    "FG", "FA", "FQ", "FX", "FC", "FE", "FF", "FY", "FU", "FW", "FN", "FM", "FO", "FB", "TB", "TC",
    "TF", "TG", "TJ", "TI", "TO", "TT", "SO", "BE", "BZ",
];
const ONE_LETTER: &[&str] = &["!", "\\", "[", "Z", "M", "D", "J", "L", "H", "U", "O", "E"];

/// Splits a command into its mnemonic (if known) and the parameter text.
fn split_mnemonic(text: &str) -> (Option<&'static str>, &str) {
    if let Some(m) = TWO_LETTER.iter().find(|m| text.starts_with(**m)) {
        return (Some(m), &text[2..]);
    }
    if let Some(m) = ONE_LETTER.iter().find(|m| text.starts_with(**m)) {
        return (Some(m), &text[1..]);
    }
    (None, text)
}

/// Parses comma-separated decimal numbers; `decimals` allows up to two decimal places (coordinates).
fn parse_numbers(args: &str, decimals: bool) -> Result<Vec<f64>, String> {
    if args.is_empty() {
        return Ok(Vec::new());
    }
    args.split(',')
        .map(|a| {
            let digits = a.strip_prefix('-').unwrap_or(a);
            let (int, frac) = match digits.split_once('.') {
                Some((i, f)) if decimals => (i, Some(f)),
                Some(_) => return Err(format!("{a:?} is not a whole number")),
                None => (digits, None),
            };
            let ok = !int.is_empty()
                && int.len() <= 6
                && int.bytes().all(|b| b.is_ascii_digit())
                && frac.is_none_or(|f| {
                    !f.is_empty() && f.len() <= 2 && f.bytes().all(|b| b.is_ascii_digit())
                });
            if !ok {
                return Err(format!("{a:?} is not a number"));
            }
            a.parse::<f64>()
                .map_err(|_| format!("{a:?} is not a number"))
        })
        .collect()
}

impl MockUsbDevice {
    fn check(&self, g: &mut Inner, endpoint: u8, want: u8) -> Result<(), BulkError> {
        if !g.plugged || g.session != self.session {
            return Err(BulkError::NoDevice);
        }
        if !g.claimed {
            g.violations.push(Violation::NotClaimed);
            return Err(BulkError::Other(
                "mock: I/O before interface 0 was claimed".into(),
            ));
        }
        if endpoint != want {
            g.violations.push(Violation::WrongEndpoint(endpoint));
            return Err(BulkError::Other(format!(
                "mock: no endpoint {endpoint:#04x} for this transfer"
            )));
        }
        Ok(())
    }
}

impl BulkDevice for MockUsbDevice {
    fn descriptor(&self) -> UsbDescriptor {
        let g = lock(&self.mock.0);
        UsbDescriptor {
            vendor: g.model.vendor,
            product: g.model.product,
            serial: Some(g.config.serial.clone()),
            interface0: (7, 1, 2),
            bulk_endpoints: vec![EP_OUT, EP_IN],
        }
    }

    fn claim(&mut self, interface: u8) -> Result<(), BulkError> {
        let mut g = lock(&self.mock.0);
        if !g.plugged || g.session != self.session {
            return Err(BulkError::NoDevice);
        }
        if interface != 0 {
            return Err(BulkError::Other(format!(
                "mock: there is no interface {interface}"
            )));
        }
        g.claimed = true;
        Ok(())
    }

    fn write_bulk(
        &mut self,
        endpoint: u8,
        data: &[u8],
        timeout: Duration,
    ) -> Result<usize, BulkError> {
        let deadline = Instant::now() + timeout;
        let mut stalled = false;
        loop {
            let mut g = lock(&self.mock.0);
            self.check(&mut g, endpoint, EP_OUT)?;
            if let Some(at) = g.unplug_at {
                if g.bytes_in + data.len() as u64 >= at {
                    let take = (at - g.bytes_in.min(at)) as usize;
                    g.bytes_in += take as u64;
                    let _ = g.feed(&data[..take]);
                    g.unplug();
                    return Err(BulkError::NoDevice);
                }
            }
            g.advance();
            let cap = g.config.buffer_bytes;
            if g.queued_bytes + g.proto.pending.len() + data.len() <= cap {
                g.bytes_in += data.len() as u64;
                g.feed(data)?;
                return Ok(data.len());
            }
            if !stalled {
                stalled = true;
                g.stalls += 1;
            }
            drop(g);
            if Instant::now() >= deadline {
                return Err(BulkError::Timeout);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn read_bulk(
        &mut self,
        endpoint: u8,
        buf: &mut [u8],
        timeout: Duration,
    ) -> Result<usize, BulkError> {
        let mut g = lock(&self.mock.0);
        self.check(&mut g, endpoint, EP_IN)?;
        g.advance();
        if g.mute {
            g.replies.clear();
        }
        let reply = g.replies.pop_front().map(|r| {
            if g.garble > 0 {
                g.garble -= 1;
                NOISE.to_vec()
            } else {
                r
            }
        });
        match reply {
            Some(mut r) => {
                let n = r.len().min(buf.len());
                buf[..n].copy_from_slice(&r[..n]);
                if n < r.len() {
                    r.drain(..n);
                    g.replies.push_front(r);
                }
                Ok(n)
            }
            None => {
                drop(g);
                // Replies only follow commands, so none can arrive while the host waits: time out at once
                // (after a token wait, so pollers do not spin).
                std::thread::sleep(timeout.min(Duration::from_millis(1)));
                Err(BulkError::Timeout)
            }
        }
    }
}

impl Drop for MockUsbDevice {
    fn drop(&mut self) {
        let mut g = lock(&self.mock.0);
        if g.plugged && g.session == self.session {
            g.claimed = false;
            g.proto.pending.clear();
            g.proto.esc = false;
            if g.proto.data_since_end {
                g.violations.push(Violation::MissingEnd);
                g.proto.reset_job();
            }
        }
    }
}
