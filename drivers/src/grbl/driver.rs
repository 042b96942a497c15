//! The streaming GRBL driver: a [`Cutter`] over any [`Link`].
//!
//! Connect waits for the banner (or probes with `?`, then a soft reset), ignores boot noise and reads `$I`,
//! `$$`, `$G` and a status report. A job is refused before anything is sent when the machine is in alarm or
//! not idle, when laser mode is off (unless [`GrblOptions::allow_enable_laser_mode`]), or when the job does not
//! fit the travel (with soft limits and homing on, the job's box plus the work offset read from `$#` for the
//! active coordinate system, since status reports carry `WCO:` only every 10th to 30th time; `$13=1` inch
//! reports are converted to mm). Lines are streamed with character counting (never more than the RX buffer of
//! `[OPT:]`, less one byte, unacknowledged); each `ok` or `error:N` retires the oldest line. Status is polled
//! about 4 times a second, one request outstanding. `error:N` stops the job with a feed hold and a soft reset;
//! `ALARM:N` stops it at once (after a hard or soft limit the reset waits for GRBL's `[MSG:Reset to continue]`,
//! since GRBL throws away a reset that comes before it); after any reset the driver forgets what was in flight
//! and discards everything up to the banner. The time left is the machine's planned time (see
//! [`super::planner`]) of what the head has not yet run.

use super::codes::{alarm_is_critical, alarm_meaning, error_meaning};
use super::gcode::{self, GcodeOptions, Program};
use super::planner::Motion;
use super::response::{
    machine_range, parse_line, parse_xyz, BuildInfo, GrblSettings, MachineState, Response, Status,
};
use crate::cutter::{CutControl, CutError, CutJob, CutReport, Cutter, DeviceInfo, Progress};
use crate::link::{Link, LinkError};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How lines are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamMode {
    /// Keep as many lines in flight as the RX buffer holds (the fast way; the default).
    CharacterCounting,
    /// One line, then wait for its `ok` (slow; for comparison and for very noisy links).
    SendAndWait,
}

/// Driver settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GrblOptions {
    /// The device id shown to people (`grbl:/dev/ttyUSB0`).
    pub id: String,
    /// How long to wait for the banner after opening before probing (GRBL docs: boards reboot on open).
    pub banner_wait: Duration,
    /// How long to wait for the answer to a command or for the banner after a reset.
    pub reply_timeout: Duration,
    /// Status poll interval while streaming.
    pub poll_interval: Duration,
    /// Character counting or send-and-wait.
    pub stream: StreamMode,
    /// Switch laser mode on (`$32=1`, an EEPROM write) when it is off, instead of refusing the job.
    pub allow_enable_laser_mode: bool,
    /// Layout of the program; `s_max` is replaced by the machine's `$30`.
    pub gcode: GcodeOptions,
    /// How long a feed hold may take to come to rest before the reset of an abort.
    pub hold_timeout: Duration,
    /// A job fails when the controller sends nothing at all (not even status reports) for this long.
    pub silence_timeout: Duration,
    /// A job fails when the controller reports Idle while lines are unacknowledged and no `ok` came for this
    /// long: bytes were lost on the way (a full RX buffer, a noisy link).
    pub lost_ack_timeout: Duration,
}

impl Default for GrblOptions {
    fn default() -> Self {
        GrblOptions {
            id: "grbl".into(),
            banner_wait: Duration::from_millis(2500),
            reply_timeout: Duration::from_secs(3),
            poll_interval: Duration::from_millis(250),
            stream: StreamMode::CharacterCounting,
            allow_enable_laser_mode: false,
            gcode: GcodeOptions::default(),
            hold_timeout: Duration::from_secs(10),
            silence_timeout: Duration::from_secs(10),
            lost_ack_timeout: Duration::from_secs(2),
        }
    }
}

/// What the driver knows of the machine.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Machine {
    /// The version word of the banner (`1.1h`).
    pub version: String,
    /// `$I`: version, options and buffer sizes.
    pub build: BuildInfo,
    /// `$$`.
    pub settings: GrblSettings,
    /// `$G`: the parser state line.
    pub parser_state: String,
    /// The last status report.
    pub status: Option<Status>,
    /// The last work coordinate offset seen.
    pub wco: Option<[f64; 3]>,
    /// The last alarm code, until the machine leaves the alarm state.
    pub alarm: Option<u16>,
}

impl Machine {
    /// The last known state.
    pub fn state(&self) -> Option<MachineState> {
        self.status.as_ref().map(|s| s.state)
    }
    /// The work position of the last status report, mm.
    pub fn work_position(&self) -> Option<[f64; 2]> {
        let s = self.status.as_ref()?;
        if let Some(w) = s.wpos {
            return Some([w[0], w[1]]);
        }
        let (m, o) = (s.mpos?, self.wco.unwrap_or([0.0; 3]));
        Some([m[0] - o[0], m[1] - o[1]])
    }
}

/// Progress with the GRBL details.
#[derive(Debug, Clone, PartialEq)]
pub struct GrblProgress {
    /// The common progress.
    pub progress: Progress,
    /// Lines acknowledged (`ok`).
    pub lines_acked: usize,
    /// Lines in the program.
    pub lines_total: usize,
    /// The machine state of the last status report.
    pub state: Option<MachineState>,
    /// The work position of the last status report.
    pub work_position: Option<[f64; 2]>,
}

/// A GRBL laser on a link.
pub struct GrblCutter<L: Link> {
    link: L,
    options: GrblOptions,
    machine: Machine,
    pending: Vec<u8>,
    bytes_sent: u64,
    last_rx: Instant,
    /// The page of the job running (0-based), for messages.
    job_page: Option<usize>,
    /// Lines acknowledged and in the program of the job running.
    lines_done: (usize, usize),
}

/// The version word of a `[VER:…]` value: `1.1h.20190830:` → `1.1h` (the build date and the build name dropped).
fn version_word(ver: &str) -> String {
    let v = ver.split(':').next().unwrap_or("").trim();
    match v.rsplit_once('.') {
        Some((word, date)) if !date.is_empty() && date.chars().all(|c| c.is_ascii_digit()) => {
            word.into()
        }
        _ => v.into(),
    }
}

/// Where the machine is in the program, for an honest time left: `ok` only means a line was queued (GRBL holds
/// up to 15 moves and the RX buffer more lines), so the time left is counted from the move the head is on, found
/// from the position of the status reports among the lines acknowledged so far.
struct Timeline {
    /// Start and end of each motion line (work mm), `None` for other lines.
    segments: Vec<Option<([f64; 2], [f64; 2])>>,
    /// The estimate of each line.
    times: Vec<f64>,
    /// The estimate of all lines after each line.
    after: Vec<f64>,
    /// Lines acknowledged: the head is on one of them (or before the first).
    acked: usize,
    /// The line the head was last seen on.
    on: usize,
    /// The time left when the head was last seen.
    seen_left: f64,
}

impl Timeline {
    fn new(program: &Program) -> Timeline {
        let mut at: Option<[f64; 2]> = None;
        let segments = program
            .lines
            .iter()
            .map(|l| {
                let to = l.to?;
                let from = at.replace(to).unwrap_or(to);
                Some((from, to))
            })
            .collect();
        let times: Vec<f64> = program.lines.iter().map(|l| l.estimate_s).collect();
        let mut after = vec![0.0; times.len()];
        let mut sum = 0.0;
        for i in (0..times.len()).rev() {
            after[i] = sum;
            sum += times[i];
        }
        Timeline {
            segments,
            times,
            after,
            acked: 0,
            on: 0,
            seen_left: sum,
        }
    }

    /// Notes a work position: the first acknowledged motion line from the last one seen whose segment holds it.
    fn at(&mut self, p: [f64; 2]) {
        const TOLERANCE_MM: f64 = 0.02;
        for i in self.on..self.acked.min(self.segments.len()) {
            let Some((a, b)) = self.segments[i] else {
                continue;
            };
            let d = [b[0] - a[0], b[1] - a[1]];
            let len2 = d[0] * d[0] + d[1] * d[1];
            if len2 < 1e-12 {
                continue;
            }
            let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0);
            let q = [a[0] + d[0] * t, a[1] + d[1] * t];
            if (p[0] - q[0]).hypot(p[1] - q[1]) <= TOLERANCE_MM {
                self.on = i;
                // Within a move the time is about proportional to the distance left.
                self.seen_left = self.after[i] + self.times[i] * (1.0 - t);
                return;
            }
        }
    }

    /// Seconds left: from where the head was last seen, and never less than the lines not yet acknowledged.
    fn left(&self) -> f64 {
        let unacked = if self.acked == 0 {
            self.after.first().map_or(0.0, |a| a + self.times[0])
        } else {
            self.after.get(self.acked - 1).copied().unwrap_or(0.0)
        };
        self.seen_left.max(unacked)
    }
}

/// How a job's line loop ended early.
enum Stop {
    Error(usize, u16),
    Alarm(u16),
    Reset,
    Lost(usize),
}

impl<L: Link> GrblCutter<L> {
    /// Connects: waits for the banner or probes, then reads `$I`, `$$`, `$G` and the status.
    pub fn connect(link: L, options: GrblOptions) -> Result<Self, CutError> {
        let mut c = GrblCutter {
            link,
            options,
            machine: Machine::default(),
            pending: Vec::new(),
            bytes_sent: 0,
            last_rx: Instant::now(),
            job_page: None,
            lines_done: (0, 0),
        };
        c.wake()?;
        c.handshake()?;
        Ok(c)
    }

    /// What the driver knows of the machine.
    pub fn machine(&self) -> &Machine {
        &self.machine
    }

    /// The driver settings.
    pub fn options(&self) -> &GrblOptions {
        &self.options
    }

    /// Gives the link back.
    pub fn into_link(self) -> L {
        self.link
    }

    // ---- bytes and lines ----

    fn write(&mut self, bytes: &[u8]) -> Result<(), CutError> {
        self.link
            .write_all(bytes, Duration::from_secs(2))
            .map_err(|e| self.link_error(e))?;
        self.bytes_sent += bytes.len() as u64;
        Ok(())
    }

    fn link_error(&self, e: LinkError) -> CutError {
        match e {
            LinkError::Disconnected(m) => {
                let during = match self.job_page {
                    Some(page) => format!(
                        " during page {} after {} of {} lines (the laser runs on to the end of what it holds, \
                         then stops with the beam off)",
                        page + 1,
                        self.lines_done.0,
                        self.lines_done.1
                    ),
                    None => String::new(),
                };
                CutError::Link(LinkError::Disconnected(format!(
                    "{m}; the serial port of {} vanished (cable, power or another program){during}: reconnect, \
                     check the machine and cut the page again",
                    self.options.id
                )))
            }
            other => CutError::Link(other),
        }
    }

    /// The next line from the controller, waiting at most `timeout`.
    fn next_line(&mut self, timeout: Duration) -> Result<Option<Response>, CutError> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(at) = self.pending.iter().position(|&b| b == b'\n') {
                let raw: Vec<u8> = self.pending.drain(..=at).collect();
                let text = String::from_utf8_lossy(&raw);
                let text = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
                if text.is_empty() {
                    continue;
                }
                tracing::trace!(line = text, "grbl <");
                let r = parse_line(text);
                return Ok(Some(match r {
                    Response::Status(s) if self.machine.settings.report_inches() => {
                        Response::Status(s.in_mm_from_inches())
                    }
                    other => other,
                }));
            }
            if self.pending.len() > 4096 {
                // A line this long is not GRBL talking; keep the tail only.
                self.pending.drain(..self.pending.len() - 256);
            }
            let left = end.saturating_duration_since(Instant::now());
            let mut buf = [0u8; 1024];
            let n = self
                .link
                .read(&mut buf, left)
                .map_err(|e| self.link_error(e))?;
            if n > 0 {
                self.last_rx = Instant::now();
                self.pending.extend_from_slice(&buf[..n]);
            } else if Instant::now() >= end {
                return Ok(None);
            }
        }
    }

    /// Notes what pushes (status, alarm, messages) say about the machine.
    fn note(&mut self, r: &Response) {
        match r {
            Response::Status(s) => {
                if let Some(w) = s.wco {
                    self.machine.wco = Some(w);
                }
                if s.state != MachineState::Alarm {
                    self.machine.alarm = None;
                }
                self.machine.status = Some(s.clone());
            }
            Response::Alarm(n) => self.machine.alarm = Some(*n),
            Response::Message(m) => {
                tracing::info!(message = m.as_str(), "grbl");
                if m.contains("'$X' to unlock") && self.machine.alarm.is_none() {
                    // Power-up homing lock or the alarm before a reset.
                    self.machine.alarm = Some(0);
                }
            }
            Response::Banner(v) => self.machine.version = v.clone(),
            _ => {}
        }
    }

    // ---- connect ----

    fn wake(&mut self) -> Result<(), CutError> {
        let end = Instant::now() + self.options.banner_wait;
        while let Some(wait) = end.checked_duration_since(Instant::now()) {
            match self.next_line(wait)? {
                Some(r @ Response::Banner(_)) => {
                    self.note(&r);
                    self.drain_quiet(Duration::from_millis(50))?;
                    return Ok(());
                }
                Some(r @ Response::Status(_)) => {
                    self.note(&r);
                    return Ok(());
                }
                Some(other) => tracing::debug!(?other, "boot noise ignored"),
                None => break,
            }
        }
        // No banner: a board that does not reboot on open. Ask for a status.
        self.write(b"?")?;
        let end = Instant::now() + Duration::from_secs(1);
        while let Some(wait) = end.checked_duration_since(Instant::now()) {
            match self.next_line(wait)? {
                Some(r @ Response::Status(_)) => {
                    self.note(&r);
                    return Ok(());
                }
                Some(r @ Response::Banner(_)) => {
                    self.note(&r);
                    return Ok(());
                }
                Some(_) => {}
                None => break,
            }
        }
        // Still nothing: a soft reset makes any GRBL print its banner.
        self.reset_and_wait().map_err(|_| {
            CutError::NotReady(format!(
                "no GRBL controller answered on {} (no banner, no status, nothing after a reset): check the port, \
                 the baud rate (GRBL 1.1 uses 115200) and that the controller is powered",
                self.options.id
            ))
        })
    }

    /// Reads and notes whatever arrives within `quiet` of silence.
    fn drain_quiet(&mut self, quiet: Duration) -> Result<(), CutError> {
        while let Some(r) = self.next_line(quiet)? {
            self.note(&r);
        }
        Ok(())
    }

    /// Soft reset: forget everything in flight and discard all up to the banner.
    fn reset_and_wait(&mut self) -> Result<(), CutError> {
        self.write(&[0x18])?;
        self.wait_banner()
    }

    fn wait_banner(&mut self) -> Result<(), CutError> {
        let end = Instant::now() + self.options.reply_timeout;
        while let Some(wait) = end.checked_duration_since(Instant::now()) {
            match self.next_line(wait)? {
                Some(r @ Response::Banner(_)) => {
                    self.note(&r);
                    self.drain_quiet(Duration::from_millis(30))?;
                    return Ok(());
                }
                Some(Response::Alarm(n)) => self.machine.alarm = Some(n),
                Some(_) => {} // stale `ok`s and anything else before the banner belong to the old session
                None => break,
            }
        }
        Err(CutError::Silent(format!(
            "{} did not print its banner within {:?} after a soft reset",
            self.options.id, self.options.reply_timeout
        )))
    }

    /// Sends one line and waits for its `ok`, collecting what comes before it.
    fn command(&mut self, line: &str) -> Result<Vec<Response>, CutError> {
        self.write(format!("{line}\n").as_bytes())?;
        let mut got = Vec::new();
        let end = Instant::now() + self.options.reply_timeout;
        while let Some(wait) = end.checked_duration_since(Instant::now()) {
            match self.next_line(wait)? {
                Some(Response::Ok) => return Ok(got),
                Some(Response::Error(n)) => {
                    return Err(CutError::Device(format!(
                        "`{line}` was refused: error:{n} ({})",
                        error_meaning(n)
                    )))
                }
                Some(Response::Banner(_)) => {
                    return Err(CutError::Device(format!(
                        "the controller restarted while answering `{line}`"
                    )))
                }
                Some(r) => {
                    self.note(&r);
                    got.push(r);
                }
                None => break,
            }
        }
        Err(CutError::Silent(format!(
            "no answer to `{line}` within {:?}",
            self.options.reply_timeout
        )))
    }

    fn handshake(&mut self) -> Result<(), CutError> {
        self.check_version()?;
        for r in self.command("$I")? {
            if let Response::Feedback { name, value } = r {
                match name.as_str() {
                    "VER" => self.machine.build.version = value,
                    "OPT" if !self.machine.build.apply_opt(&value) => {
                        tracing::warn!(
                            value = value.as_str(),
                            "unreadable [OPT:], assuming 15 blocks, 128 bytes"
                        );
                    }
                    _ => {}
                }
            }
        }
        if self.machine.version.is_empty() {
            // No banner came (a board that does not reboot on open): `[VER:1.1h.20190830:]` names it too.
            self.machine.version = version_word(&self.machine.build.version);
            self.check_version()?;
        }
        let mut settings = GrblSettings::default();
        for r in self.command("$$")? {
            if let Response::Setting(n, v) = r {
                if !settings.apply(n, &v) {
                    tracing::warn!(setting = n, value = v.as_str(), "setting is not a number");
                }
            }
        }
        if settings.report_inches() {
            // An offset from a report before `$$` was read as mm; it is inches.
            self.machine.wco = None;
        }
        self.machine.settings = settings;
        for r in self.command("$G")? {
            if let Response::Feedback { name, value } = r {
                if name == "GC" {
                    self.machine.parser_state = value;
                }
            }
        }
        self.status_now()?;
        Ok(())
    }

    fn check_version(&self) -> Result<(), CutError> {
        let v = &self.machine.version;
        if !v.is_empty() && !v.starts_with("1.") {
            return Err(CutError::NotReady(format!(
                "{} runs GRBL {v}; FoldMold speaks the GRBL 1.1 protocol (laser mode, 1.1 status reports): \
                 update the controller's firmware",
                self.options.id
            )));
        }
        Ok(())
    }

    /// Asks for a status report and waits for it.
    fn status_now(&mut self) -> Result<Status, CutError> {
        self.write(b"?")?;
        let end = Instant::now() + self.options.reply_timeout;
        while let Some(wait) = end.checked_duration_since(Instant::now()) {
            match self.next_line(wait)? {
                Some(Response::Status(s)) => {
                    self.note(&Response::Status(s.clone()));
                    return Ok(s);
                }
                Some(r) => self.note(&r),
                None => break,
            }
        }
        if self.machine.alarm.is_some() {
            // A controller locked by a limit alarm does not answer `?` until it is reset.
            return Err(self.alarm_not_ready());
        }
        Err(CutError::Silent(format!(
            "{} sent no status report within {:?}",
            self.options.id, self.options.reply_timeout
        )))
    }

    fn alarm_not_ready(&self) -> CutError {
        let what = match self.machine.alarm {
            Some(n) if n > 0 => format!("ALARM:{n}, {}", alarm_meaning(n)),
            _ => "locked after power-up or a reset".into(),
        };
        CutError::NotReady(format!(
            "the laser is in alarm ({what}); home it with `$H` or unlock it with `$X`, check the machine, then start again"
        ))
    }

    // ---- checks ----

    /// Reads the work offset for sure: the active coordinate system (`$G`) and its offset plus G92 from `$#`; a
    /// controller that does not answer `$#` is polled until a status report carries `WCO:` (GRBL puts it in
    /// only every 10th to 30th report).
    fn read_work_offset(&mut self) -> Result<[f64; 3], CutError> {
        match self.offsets_from_parameters() {
            Ok(w) => {
                self.machine.wco = Some(w);
                return Ok(w);
            }
            Err(e) => tracing::warn!("`$#` gave no work offset ({e}); polling the status for WCO"),
        }
        for _ in 0..32 {
            let s = self.status_now()?;
            if let Some(w) = s.wco {
                return Ok(w);
            }
        }
        Err(CutError::Protocol(format!(
            "{} reported no work offset (no WCO: in 32 status reports, no answer to `$#`): the job's position on \
             the bed cannot be checked against the soft limits",
            self.options.id
        )))
    }

    fn offsets_from_parameters(&mut self) -> Result<[f64; 3], CutError> {
        let mut system = "G54".to_string();
        for r in self.command("$G")? {
            if let Response::Feedback { name, value } = r {
                if name == "GC" {
                    if let Some(g) = value
                        .split_whitespace()
                        .find(|w| matches!(*w, "G54" | "G55" | "G56" | "G57" | "G58" | "G59"))
                    {
                        system = g.to_string();
                    }
                    self.machine.parser_state = value;
                }
            }
        }
        let scale = if self.machine.settings.report_inches() {
            25.4
        } else {
            1.0
        };
        let (mut coord, mut g92) = (None, None);
        for r in self.command("$#")? {
            if let Response::Feedback { name, value } = r {
                let v = parse_xyz(&value).map(|v| v.map(|x| x * scale));
                if name == system {
                    coord = v;
                } else if name == "G92" {
                    g92 = v;
                }
            }
        }
        let (Some(c), Some(g)) = (coord, g92) else {
            return Err(CutError::Protocol(format!(
                "the answer to `$#` had no readable {system} and G92 offsets"
            )));
        };
        Ok([c[0] + g[0], c[1] + g[1], c[2] + g[2]])
    }

    /// The program a job becomes on this machine: its `$30` for the power, its `$110`/`$111`, `$120`/`$121`,
    /// `$11` and planner size for the time estimate.
    pub fn program(&self, job: &CutJob) -> Result<Program, CutError> {
        let s_max = self.machine.settings.s_max().unwrap_or_else(|| {
            tracing::warn!("the machine did not report $30; assuming S max 1000");
            1000.0
        });
        let (motion, missing) =
            Motion::from_settings(&self.machine.settings, self.machine.build.blocks);
        if !missing.is_empty() {
            tracing::warn!(
                ?missing,
                "the machine did not report these motion settings; the time estimate assumes typical values"
            );
        }
        gcode::program(
            job,
            &GcodeOptions {
                s_max,
                motion,
                ..self.options.gcode.clone()
            },
        )
    }

    fn preflight(&mut self, program: &Program, needs_laser: bool) -> Result<(), CutError> {
        let status = self.status_now()?;
        if status.state == MachineState::Alarm || self.machine.alarm.is_some() {
            return Err(self.alarm_not_ready());
        }
        if status.state != MachineState::Idle {
            return Err(CutError::NotReady(format!(
                "the laser is {} and must be Idle to start a job: let it finish, or resume or reset it",
                status.state.as_text()
            )));
        }
        if needs_laser && self.machine.settings.laser_mode() != Some(true) {
            if !self.options.allow_enable_laser_mode {
                return Err(CutError::NotReady(
                    "laser mode is off ($32=0): the beam would stay on between strokes and at every stop; set `$32=1` \
                     on the machine, or run `foldmold cut` with --enable-laser-mode once to let FoldMold write it"
                        .into(),
                ));
            }
            self.command("$32=1")?;
            self.machine.settings.0.insert(32, 1.0);
            tracing::info!("switched laser mode on ($32=1)");
        }
        let s = &self.machine.settings;
        if s.soft_limits() && s.homing() {
            self.read_work_offset()?;
        } else if let Ok(w) = self.offsets_from_parameters() {
            // Not needed for the check, but for the work position the time left is counted from.
            self.machine.wco = Some(w);
        }
        self.check_fit(program)?;
        if let Some(rate) = self.machine.settings.max_rate_xy() {
            let top = rate[0].min(rate[1]);
            for l in &program.lines {
                if let Some(f) = l.text.split_whitespace().find_map(|w| w.strip_prefix('F')) {
                    if f.parse::<f64>().is_ok_and(|f| f > top) {
                        tracing::warn!(
                            feed = f,
                            max = top,
                            "feed above the machine's max rate; GRBL will clamp it"
                        );
                    }
                }
            }
        }
        Ok(())
    }

    fn check_fit(&self, program: &Program) -> Result<(), CutError> {
        let Some(b) = program.bounds else {
            return Ok(());
        };
        let s = &self.machine.settings;
        let Some(travel) = s.travel_xy() else {
            tracing::warn!("the machine did not report $130/$131; the job's size is not checked");
            return Ok(());
        };
        let size = program.size_mm();
        if size[0] > travel[0] + 1e-6 || size[1] > travel[1] + 1e-6 {
            return Err(CutError::TooLarge(format!(
                "the job is {} × {} mm (with the travel from and back to the work origin) but the bed is {} × {} mm \
                 ($130 × $131): use a smaller sheet or split the pattern",
                gcode::num(size[0]),
                gcode::num(size[1]),
                gcode::num(travel[0]),
                gcode::num(travel[1])
            )));
        }
        let Some(wco) = self.machine.wco.filter(|_| s.soft_limits() && s.homing()) else {
            tracing::warn!(
                "soft limits or homing are off: only the job's size was checked, not its position"
            );
            return Ok(());
        };
        let force = self.machine.build.options.contains('Z');
        let mask = s.homing_dir_mask();
        for axis in 0..2 {
            let r = machine_range(travel[axis], force, mask & (1 << axis) != 0);
            let (lo, hi) = (b[axis] + wco[axis], b[axis + 2] + wco[axis]);
            if lo < r[0] - 1e-6 || hi > r[1] + 1e-6 {
                let name = ["x", "y"][axis];
                return Err(CutError::TooLarge(format!(
                    "the job reaches machine {name} {}..{} mm but the travel is {}..{} mm: move the work origin \
                     (G54 offset {name} = {}) so the sheet lies on the bed",
                    gcode::num(lo),
                    gcode::num(hi),
                    gcode::num(r[0]),
                    gcode::num(r[1]),
                    gcode::num(wco[axis])
                )));
            }
        }
        Ok(())
    }

    // ---- jobs ----

    /// Runs a job with GRBL progress details.
    pub fn run_with(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&GrblProgress),
    ) -> Result<CutReport, CutError> {
        let started = Instant::now();
        let program = self.program(job)?;
        self.preflight(&program, true)?;
        let sent_before = self.bytes_sent;
        self.job_page = Some(job.plan.page);
        self.lines_done = (0, program.lines.len());
        let streamed = self.stream(&program, control, progress);
        self.job_page = None;
        streamed?;
        Ok(CutReport {
            bytes_sent: self.bytes_sent - sent_before,
            strokes: program.strokes,
            seconds: started.elapsed().as_secs_f64(),
        })
    }

    /// Traces the box around the job's strokes at `speed` mm/min with the laser off, or at `power_pct` (at most
    /// 5 %) when given.
    pub fn frame(
        &mut self,
        job: &CutJob,
        power_pct: Option<f64>,
        speed: f64,
    ) -> Result<(), CutError> {
        let Some(b) = job.plan.bounds() else {
            return Err(CutError::Setting("the job has no strokes to frame".into()));
        };
        let h = job.plan.sheet_mm[1];
        let p0 = gcode::to_work([b[0], b[1]], h, &self.options.gcode);
        let p1 = gcode::to_work([b[2], b[3]], h, &self.options.gcode);
        let bounds = [
            p0[0].min(p1[0]),
            p0[1].min(p1[1]),
            p0[0].max(p1[0]),
            p0[1].max(p1[1]),
        ];
        let s = match power_pct {
            None => 0.0,
            Some(p) if p.is_finite() && p > 0.0 && p <= 5.0 => {
                gcode::s_value(p, self.machine.settings.s_max().unwrap_or(1000.0))
            }
            Some(p) => {
                return Err(CutError::Setting(format!(
                    "frame power {p} % must be above 0 and at most 5 %"
                )))
            }
        };
        let (motion, _) = Motion::from_settings(&self.machine.settings, self.machine.build.blocks);
        let program = gcode::frame_program_for(bounds, speed, s, &motion)?;
        self.preflight(&program, s > 0.0)?;
        self.stream(&program, &CutControl::new(), &mut |_| {})
    }

    fn stream(
        &mut self,
        program: &Program,
        control: &CutControl,
        progress: &mut dyn FnMut(&GrblProgress),
    ) -> Result<(), CutError> {
        let lines = &program.lines;
        let total = lines.len();
        let limit = (self.machine.build.rx_bytes as usize)
            .saturating_sub(1)
            .max(1);
        let estimate_total = program.estimate_s();
        let mut clock = Timeline::new(program);
        let mut in_flight: VecDeque<(usize, usize)> = VecDeque::new();
        let mut bytes_in_flight = 0usize;
        let (mut next, mut acked, mut strokes_done) = (0usize, 0usize, 0usize);
        let mut paused = false;
        let mut last_poll: Option<Instant> = None;
        let mut idle_reports = 0u32;
        let mut last_ack = Instant::now();
        // Since when the controller has said Idle with lines unacknowledged (a single Idle report proves
        // nothing: the `ok` of a command that waited for the planner can follow it).
        let mut idle_unacked_since: Option<Instant> = None;
        let sent_at_start = self.bytes_sent;
        self.last_rx = Instant::now();
        // Bytes that parse as nothing GRBL says (noise) keep `last_rx` fresh but are no sign of life.
        let mut last_understood = Instant::now();
        let mut report = |me: &Self, acked: usize, strokes_done: usize, left: f64, paused: bool| {
            let p = GrblProgress {
                progress: Progress {
                    fraction: if total == 0 {
                        1.0
                    } else {
                        acked as f64 / total as f64
                    },
                    strokes_done,
                    strokes_total: program.strokes,
                    bytes_sent: me.bytes_sent - sent_at_start,
                    seconds_left: left.max(0.0),
                    paused: paused || matches!(me.machine.state(), Some(MachineState::Hold(_))),
                },
                lines_acked: acked,
                lines_total: total,
                state: me.machine.state(),
                work_position: me.machine.work_position(),
            };
            progress(&p);
        };
        report(self, 0, 0, estimate_total, false);
        let stop = loop {
            if control.is_cancelled() {
                self.abort()?;
                return Err(CutError::Cancelled);
            }
            if control.is_paused() != paused {
                paused = !paused;
                self.write(if paused { b"!" } else { b"~" })?;
                report(self, acked, strokes_done, clock.left(), paused);
            }
            if !paused && next < total {
                let mut batch = Vec::new();
                while next < total {
                    let len = lines[next].text.len() + 1;
                    let fits = match self.options.stream {
                        StreamMode::CharacterCounting => bytes_in_flight + len <= limit,
                        StreamMode::SendAndWait => in_flight.is_empty(),
                    };
                    if !fits {
                        break;
                    }
                    batch.extend_from_slice(lines[next].text.as_bytes());
                    batch.push(b'\n');
                    in_flight.push_back((next, len));
                    bytes_in_flight += len;
                    next += 1;
                }
                if !batch.is_empty() {
                    self.write(&batch)?;
                }
            }
            let now = Instant::now();
            if last_poll.is_none_or(|t| now.duration_since(t) >= self.options.poll_interval) {
                // `?` is never buffered and duplicates are ignored, so one per interval keeps one outstanding.
                self.write(b"?")?;
                last_poll = Some(now);
            }
            if now.duration_since(self.last_rx) > self.options.silence_timeout {
                self.stop_unheard();
                return Err(CutError::Silent(format!(
                    "{} sent nothing for {:?} (no acknowledgement, no status) after {acked} of {total} lines: a feed \
                     hold and a soft reset were sent in case it still listens; check the machine and the cable",
                    self.options.id, self.options.silence_timeout
                )));
            }
            if now.duration_since(last_understood) > self.options.silence_timeout {
                self.stop_unheard();
                return Err(CutError::Protocol(format!(
                    "{} sent only noise (nothing readable as GRBL) for {:?} after {acked} of {total} lines: a feed \
                     hold and a soft reset were sent in case it still listens; check the cable and the baud rate",
                    self.options.id, self.options.silence_timeout
                )));
            }
            let wait = last_poll
                .map(|t| (t + self.options.poll_interval).saturating_duration_since(Instant::now()))
                .unwrap_or(Duration::ZERO)
                .min(Duration::from_millis(20));
            let Some(r) = self.next_line(wait)? else {
                continue;
            };
            if !matches!(r, Response::Other(_)) {
                last_understood = Instant::now();
            }
            match r {
                Response::Ok => {
                    let Some((i, len)) = in_flight.pop_front() else {
                        tracing::warn!("an `ok` with no line in flight ignored");
                        continue;
                    };
                    bytes_in_flight -= len;
                    acked += 1;
                    last_ack = Instant::now();
                    idle_unacked_since = None;
                    self.lines_done = (acked, total);
                    clock.acked = i + 1;
                    if let Some(s) = lines[i].ends_stroke {
                        strokes_done = s + 1;
                    }
                    idle_reports = 0;
                    report(self, acked, strokes_done, clock.left(), paused);
                }
                Response::Error(n) => {
                    let i = in_flight
                        .pop_front()
                        .map_or(next.saturating_sub(1), |(i, _)| i);
                    break Stop::Error(i, n);
                }
                Response::Alarm(n) => {
                    self.machine.alarm = Some(n);
                    break Stop::Alarm(n);
                }
                Response::Banner(v) => {
                    self.machine.version = v;
                    break Stop::Reset;
                }
                Response::Status(s) => {
                    let idle = s.state == MachineState::Idle;
                    self.note(&Response::Status(s));
                    if idle && !paused && !in_flight.is_empty() {
                        let since = *idle_unacked_since.get_or_insert_with(Instant::now);
                        if since.elapsed() > self.options.lost_ack_timeout
                            && last_ack.elapsed() > self.options.lost_ack_timeout
                        {
                            break Stop::Lost(in_flight.len());
                        }
                    } else {
                        idle_unacked_since = None;
                    }
                    if next == total && in_flight.is_empty() {
                        idle_reports = if idle { idle_reports + 1 } else { 0 };
                        // Two idle reports after the last `ok`: the planner has run dry (cncjs waits 500 ms).
                        if idle_reports >= 2 {
                            report(self, acked, strokes_done, 0.0, paused);
                            return Ok(());
                        }
                    }
                    if let Some(p) = self.machine.work_position() {
                        clock.at(p);
                    }
                    report(self, acked, strokes_done, clock.left(), paused);
                }
                other => self.note(&other),
            }
        };
        match stop {
            Stop::Error(i, n) => {
                let text = lines.get(i).map_or("", |l| l.text.as_str());
                let cleanup = self.hold_and_reset();
                let mut msg = format!(
                    "line {} `{text}` was refused with error:{n} ({}); the job stopped after {acked} of {total} lines",
                    i + 1,
                    error_meaning(n)
                );
                match cleanup {
                    Ok(()) => msg.push_str(", the machine was held and reset and the laser is off"),
                    Err(e) => msg.push_str(&format!(
                        "; stopping the machine failed too ({e}): switch it off by hand"
                    )),
                }
                Err(CutError::Device(msg))
            }
            Stop::Alarm(n) => {
                // GRBL has already stopped motion and switched the laser off; a reset makes it talk again.
                let reset = self.reset_after_alarm(n);
                let mut msg = format!(
                    "ALARM:{n}: {}; the job stopped after {acked} of {total} lines and the laser is off",
                    alarm_meaning(n)
                );
                match reset {
                    Ok(()) => msg.push_str(
                        "; the controller was reset and stays in alarm: check the machine, then home it ($H) or \
                         unlock it ($X) before the next job",
                    ),
                    Err(e) => msg.push_str(&format!(
                        "; the reset after the alarm failed ({e}): press the controller's reset button or power \
                         it off and on"
                    )),
                }
                Err(CutError::Device(msg))
            }
            Stop::Lost(n) => {
                let cleanup = self.hold_and_reset();
                let mut msg = format!(
                    "the controller is idle but {n} sent lines were never acknowledged after {acked} of {total}: bytes \
                     were lost on the link (noise, a wrong baud rate or an overfull buffer); the job was stopped"
                );
                if let Err(e) = cleanup {
                    msg.push_str(&format!(
                        "; stopping the machine failed too ({e}): switch it off by hand"
                    ));
                }
                Err(CutError::Protocol(msg))
            }
            Stop::Reset => {
                self.drain_quiet(Duration::from_millis(30))?;
                Err(CutError::Device(format!(
                    "the controller restarted during the job after {acked} of {total} lines (power, USB or its reset \
                     button); the lines in flight were lost and the laser is off: check the machine, home it and \
                     start the job again"
                )))
            }
        }
    }

    /// The reset after `ALARM:n`. After a hard or soft limit GRBL waits 500 ms, prints `[MSG:Reset to continue]`,
    /// throws away any reset that came before and then waits for a new one (answering nothing meanwhile): so
    /// wait for that message, then reset.
    fn reset_after_alarm(&mut self, n: u16) -> Result<(), CutError> {
        if alarm_is_critical(n) {
            let end = Instant::now() + self.options.reply_timeout;
            let mut asked = false;
            while let Some(wait) = end.checked_duration_since(Instant::now()) {
                match self.next_line(wait)? {
                    Some(Response::Message(m)) if m.contains("Reset to continue") => {
                        asked = true;
                        break;
                    }
                    Some(r) => self.note(&r),
                    None => break,
                }
            }
            if !asked {
                tracing::warn!(
                    alarm = n,
                    "no [MSG:Reset to continue] after the alarm; resetting anyway"
                );
            }
        }
        self.reset_and_wait()
    }

    /// Feed hold, wait until the machine is at rest, soft reset, laser off.
    fn hold_and_reset(&mut self) -> Result<(), CutError> {
        self.write(b"!")?;
        let end = Instant::now() + self.options.hold_timeout;
        let mut at_rest = false;
        while Instant::now() < end {
            self.write(b"?")?;
            let until = Instant::now() + Duration::from_millis(100);
            while let Some(wait) = until.checked_duration_since(Instant::now()) {
                match self.next_line(wait)? {
                    Some(Response::Status(s)) => {
                        at_rest |= matches!(
                            s.state,
                            MachineState::Hold(0) | MachineState::Idle | MachineState::Alarm
                        );
                        self.note(&Response::Status(s));
                    }
                    Some(Response::Alarm(n)) => {
                        self.machine.alarm = Some(n);
                        at_rest = true;
                    }
                    Some(_) => {}
                    None => break,
                }
                if at_rest {
                    break;
                }
            }
            if at_rest {
                break;
            }
        }
        if !at_rest {
            tracing::warn!("the feed hold did not come to rest in time; resetting anyway");
        }
        match self.machine.alarm {
            Some(n) if n > 0 => self.reset_after_alarm(n)?,
            _ => self.reset_and_wait()?,
        }
        // After a reset GRBL is in M5 with S0; say so explicitly when it takes G-code.
        if self.machine.alarm.is_none() {
            self.command("M5 S0")?;
        }
        Ok(())
    }

    /// A feed hold and a soft reset sent without waiting for any answer: for a controller that no longer answers
    /// (or only with noise) but may still listen, so that its laser goes off.
    fn stop_unheard(&mut self) {
        let _ = self.link.write_all(b"!", Duration::from_millis(200));
        let _ = self.link.write_all(&[0x18], Duration::from_millis(200));
    }

    /// Stops a running job: feed hold, rest, soft reset, laser off.
    pub fn abort(&mut self) -> Result<(), CutError> {
        self.hold_and_reset()
    }
}

impl<L: Link> Cutter for GrblCutter<L> {
    fn info(&self) -> DeviceInfo {
        DeviceInfo {
            id: self.options.id.clone(),
            model: format!(
                "grbl-{}",
                if self.machine.version.is_empty() {
                    "1.1"
                } else {
                    &self.machine.version
                }
            ),
            max_mm: self.machine.settings.travel_xy().unwrap_or([0.0, 0.0]),
        }
    }

    fn run(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<CutReport, CutError> {
        self.run_with(job, control, &mut |p| progress(&p.progress))
    }
}
