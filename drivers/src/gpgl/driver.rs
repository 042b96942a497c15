//! The GPGL driver: one job = one session (open, check, set up, stream with flow control, end, close).

use super::encode::{self, cmd, Encoded, INIT, STATUS, TOOL_QUERY};
use super::model::{self, Family, Firmware, Model};
use super::reply::{self, Status};
use crate::cutter::{CutControl, CutError, CutJob, CutReport, Cutter, DeviceInfo, Progress};
use crate::link::{Link, LinkError};
use foldmold_core::plan::Speeds;
use std::time::{Duration, Instant};

/// Opens a new session with the cutter: the link, and the model its USB product id names (if known).
pub type Opener<L> = Box<dyn FnMut() -> Result<(L, Option<&'static Model>), LinkError> + Send>;

/// Timing of the driver.
#[derive(Debug, Clone, PartialEq)]
pub struct GpglOptions {
    /// How often the status is polled while data flows and while waiting (about twice a second).
    pub poll_interval: Duration,
    /// How long one chunk may take to be accepted (the device stalls writes while its buffer is full).
    pub write_timeout: Duration,
    /// How long to wait for a status reply.
    pub status_timeout: Duration,
    /// How long to wait for a query's reply (`FG` gets ten times this, as IS does).
    pub query_timeout: Duration,
    /// How long to wait for the machine to become idle (before the data, before and after the end).
    pub idle_timeout: Duration,
    /// The largest chunk sent at once; chunks end on ETX.
    pub chunk_bytes: usize,
}

impl Default for GpglOptions {
    fn default() -> Self {
        GpglOptions {
            poll_interval: Duration::from_millis(500),
            write_timeout: Duration::from_secs(60),
            status_timeout: Duration::from_secs(5),
            query_timeout: Duration::from_secs(1),
            idle_timeout: Duration::from_secs(30 * 60),
            chunk_bytes: 1024,
        }
    }
}

/// An open session: the link, the model in use and what the device said about itself.
pub struct Session<L: Link> {
    link: L,
    /// The model in use.
    pub model: &'static Model,
    /// The `FG` reply, when it parsed.
    pub firmware: Option<Firmware>,
    /// The status at the start of the session.
    pub status: Status,
    options: GpglOptions,
    bytes_sent: u64,
}

impl<L: Link> Session<L> {
    /// Starts a session: throws away stale replies, asks the status and `FG`, and settles the model (the
    /// product id's model if known, else the family `FG` names). Sends nothing else.
    pub fn start(
        mut link: L,
        by_product: Option<&'static Model>,
        options: GpglOptions,
    ) -> Result<Self, CutError> {
        reply::drain(&mut link)?;
        let mut s = Session {
            link,
            model: by_product.unwrap_or(&model::MODELS[0]),
            firmware: None,
            status: Status::Ready,
            options,
            bytes_sent: 0,
        };
        s.status = s.status()?;
        s.send(&cmd("FG"))?;
        let fg_timeout = s.options.query_timeout * 10;
        let fg = reply::read_reply(&mut s.link, fg_timeout, "FG (model and firmware)")?;
        s.firmware = Firmware::parse(&fg);
        s.model = resolve_model(by_product, s.firmware.as_ref())?;
        Ok(s)
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), CutError> {
        self.link.write_all(bytes, self.options.write_timeout).map_err(|e| match e {
            LinkError::WriteTimeout(t) => CutError::Device(format!(
                "the cutter took no data for {t:?}: it may be paused on its panel or jammed; check it and start again"
            )),
            other => CutError::Link(other),
        })?;
        self.bytes_sent += bytes.len() as u64;
        Ok(())
    }

    /// Asks the status (`ESC ENQ`).
    pub fn status(&mut self) -> Result<Status, CutError> {
        self.send(&STATUS)?;
        let r = reply::read_reply(
            &mut self.link,
            self.options.status_timeout,
            "the status query (ESC ENQ)",
        )?;
        reply::parse_status(&r)
    }

    fn query(&mut self, text: &str) -> Result<Vec<u8>, CutError> {
        self.send(&cmd(text))?;
        reply::read_reply(&mut self.link, self.options.query_timeout, text)
    }

    /// Bytes written in this session.
    pub fn bytes_sent(&self) -> u64 {
        self.bytes_sent
    }
}

/// The product id's model wins; `FG` decides when the product id is unknown.
fn resolve_model(
    by_product: Option<&'static Model>,
    fw: Option<&Firmware>,
) -> Result<&'static Model, CutError> {
    let family = fw.and_then(Firmware::family);
    if let Some(m) = by_product {
        if let Some(f) = family {
            if f != m.family {
                tracing::warn!(model = m.name, fg = ?fw, "the cutter's FG names another family than its product id; using the product id's");
            }
        }
        return Ok(m);
    }
    let fw_text = fw.map(|f| f.model.clone()).unwrap_or_default();
    if let Some(m) = model::MODELS.iter().find(|m| model::fg_name(m) == fw_text) {
        return Ok(m);
    }
    let name = match family {
        Some(Family::Cameo3) => "cameo3",
        Some(Family::Cameo4) => "cameo4",
        Some(Family::Legacy) => "cameo2",
        None => {
            return Err(CutError::Protocol(format!(
                "cannot tell the model: unknown product id and FG answered {fw_text:?}; name the model (e.g. --model cameo4)"
            )))
        }
    };
    model::by_name(name).ok_or_else(|| CutError::Protocol(format!("model table has no {name}")))
}

/// Machine speeds for time estimates: about 10 mm/s per speed unit, travel 300 mm/s.
pub fn estimate_speeds(job: &CutJob) -> Speeds {
    let mm_s = |s: f64| (s.max(1.0)) * 10.0;
    Speeds {
        down_mm_s: [
            mm_s(job.draw.speed),
            mm_s(job.score.speed),
            mm_s(job.cut.speed),
        ],
        travel_mm_s: 300.0,
        lift_s: 0.1,
    }
}

/// A Silhouette cutter behind any [`Link`]; each job opens a new session through its opener.
pub struct GpglCutter<L: Link> {
    open: Opener<L>,
    model: &'static Model,
    id: String,
    options: GpglOptions,
}

impl<L: Link> GpglCutter<L> {
    /// A cutter of `model` (as named by its product id or by the user) with the id `id` (`cameo:SERIAL`).
    pub fn new(
        id: impl Into<String>,
        model: &'static Model,
        open: Opener<L>,
        options: GpglOptions,
    ) -> Self {
        GpglCutter {
            open,
            model,
            id: id.into(),
            options,
        }
    }

    /// The model jobs are checked against.
    pub fn model(&self) -> &'static Model {
        self.model
    }

    /// Opens a session, reads the status and model, and closes it again: what `foldmold devices` shows.
    pub fn probe(&mut self) -> Result<(Status, &'static Model, Option<Firmware>), CutError> {
        let (link, by_product) = (self.open)()?;
        let s = Session::start(link, by_product.or(Some(self.model)), self.options.clone())?;
        self.model = s.model;
        Ok((s.status, s.model, s.firmware))
    }
}

/// One unit of sending: a command, and how many strokes are complete once it is sent.
struct Unit<'a> {
    bytes: &'a [u8],
    strokes_done: usize,
}

fn units(e: &Encoded) -> (Vec<Unit<'_>>, Vec<Unit<'_>>) {
    let mut head = Vec::new();
    for c in &e.setup {
        head.push(Unit {
            bytes: c,
            strokes_done: 0,
        });
    }
    let mut data = Vec::new();
    let mut done = 0;
    for (i, b) in e.blocks.iter().enumerate() {
        let target = if i == 0 { &mut head } else { &mut data };
        for c in &b.setup {
            target.push(Unit {
                bytes: c,
                strokes_done: done,
            });
        }
        for s in &b.strokes {
            let n = s.len();
            for (k, c) in s.iter().enumerate() {
                data.push(Unit {
                    bytes: c,
                    strokes_done: if k + 1 == n { done + 1 } else { done },
                });
            }
            if n == 0 {
                // A stroke wholly outside the window: nothing to send, but it counts as done.
                if let Some(last) = data.last_mut() {
                    last.strokes_done = done + 1;
                }
            }
            done += 1;
        }
    }
    (head, data)
}

/// Groups units into chunks of at most `max` bytes (a longer single command is a chunk of its own).
fn chunks<'a>(units: &'a [Unit<'a>], max: usize) -> Vec<(Vec<u8>, usize)> {
    let mut out: Vec<(Vec<u8>, usize)> = Vec::new();
    let mut cur: Vec<u8> = Vec::new();
    let mut done = 0;
    for u in units {
        if !cur.is_empty() && cur.len() + u.bytes.len() > max {
            out.push((std::mem::take(&mut cur), done));
        }
        cur.extend_from_slice(u.bytes);
        done = u.strokes_done;
    }
    if !cur.is_empty() {
        out.push((cur, done));
    }
    out
}

struct Run<'a, L: Link> {
    s: Session<L>,
    control: &'a CutControl,
    progress: &'a mut dyn FnMut(&Progress),
    total_bytes: u64,
    job_bytes: u64,
    strokes_done: usize,
    strokes_total: usize,
    estimate_s: f64,
    last_poll: Instant,
    end: Vec<Vec<u8>>,
}

impl<L: Link> Run<'_, L> {
    fn report(&mut self, paused: bool) {
        let fraction = if self.total_bytes == 0 {
            1.0
        } else {
            (self.job_bytes as f64 / self.total_bytes as f64).min(1.0)
        };
        (self.progress)(&Progress {
            fraction,
            strokes_done: self.strokes_done,
            strokes_total: self.strokes_total,
            bytes_sent: self.s.bytes_sent,
            seconds_left: self.estimate_s * (1.0 - fraction),
            paused,
        });
    }

    fn send_chunk(&mut self, bytes: &[u8], strokes_done: usize) -> Result<(), CutError> {
        self.s.send(bytes)?;
        self.job_bytes += bytes.len() as u64;
        self.strokes_done = strokes_done;
        Ok(())
    }

    /// Sleeps up to one poll interval, waking early for a cancel.
    fn nap(&self) {
        let until = Instant::now() + self.s.options.poll_interval;
        while Instant::now() < until && !self.control.is_cancelled() {
            std::thread::sleep((until - Instant::now()).min(Duration::from_millis(20)));
        }
    }

    /// Polls the status if a poll interval has passed. Errors on no media; returns the status.
    fn poll(&mut self, force: bool) -> Result<Option<Status>, CutError> {
        if !force && self.last_poll.elapsed() < self.s.options.poll_interval {
            return Ok(None);
        }
        self.last_poll = Instant::now();
        let st = self.s.status()?;
        if st == Status::NoMedia {
            return Err(CutError::Device(
                "the media was unloaded during the job; load it and start again".into(),
            ));
        }
        Ok(Some(st))
    }

    /// Waits until the machine reports ready (holding while it is paused on its panel).
    fn wait_idle(&mut self, what: &str, media_may_go: bool) -> Result<(), CutError> {
        let deadline = Instant::now() + self.s.options.idle_timeout;
        loop {
            self.last_poll = Instant::now();
            match self.s.status()? {
                Status::Ready | Status::PowerUp => return Ok(()),
                Status::NoMedia if media_may_go => return Ok(()),
                Status::NoMedia => {
                    return Err(CutError::Device(
                        "the media was unloaded during the job; load it and start again".into(),
                    ))
                }
                Status::Paused => self.report(true),
                Status::Busy => {}
            }
            if Instant::now() >= deadline {
                return Err(CutError::Device(format!(
                    "the cutter stayed busy for {:?} {what}",
                    self.s.options.idle_timeout
                )));
            }
            self.nap();
        }
    }

    /// Holds while the job is paused (by the host, or on the device's panel), polling the status about twice a
    /// second. Returns false when cancelled.
    fn hold_while_paused(&mut self) -> Result<bool, CutError> {
        self.report(true);
        loop {
            self.nap();
            if self.control.is_cancelled() {
                return Ok(false);
            }
            let device_paused = matches!(self.poll(true)?, Some(Status::Paused));
            if !self.control.is_paused() && !device_paused {
                self.report(false);
                return Ok(true);
            }
            self.report(true);
        }
    }

    /// Sends the end sequence and waits for the machine to park.
    fn finish(&mut self) -> Result<(), CutError> {
        let end: Vec<u8> = self.end.concat();
        self.s.send(&end)?;
        self.job_bytes += end.len() as u64;
        self.wait_idle("after the end of the job", true)
    }
}

impl<L: Link> Cutter for GpglCutter<L> {
    fn info(&self) -> DeviceInfo {
        DeviceInfo {
            id: self.id.clone(),
            model: self.model.name.into(),
            max_mm: [self.model.width_mm, self.model.max_length_mm],
        }
    }

    fn run(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<CutReport, CutError> {
        let started = Instant::now();
        // Every limit is checked before anything is sent.
        let mut encoded = encode::encode(self.model, job)?;
        let (link, by_product) = (self.open)()?;
        let s = Session::start(link, by_product.or(Some(self.model)), self.options.clone())?;
        if s.model.name != self.model.name {
            // The device is another model than expected: check the job against it (only queries went out).
            encoded = encode::encode(s.model, job)?;
            self.model = s.model;
        }
        match s.status {
            Status::NoMedia => {
                return Err(CutError::NotReady(
                    "no media is loaded: load the mat or the sheet (the Load key) and start the job again".into(),
                ))
            }
            Status::Paused => {
                return Err(CutError::NotReady(
                    "the cutter is paused on its panel: resume or cancel it there first".into(),
                ))
            }
            _ => {}
        }
        let (head, data) = units(&encoded);
        let total_bytes = encoded.len_bytes();
        let estimate_s = job.plan.estimate_s(&estimate_speeds(job));
        let mut run = Run {
            s,
            control,
            progress,
            total_bytes,
            job_bytes: 0,
            strokes_done: 0,
            strokes_total: job.plan.stroke_count(),
            estimate_s,
            last_poll: Instant::now(),
            end: encoded.end.clone(),
        };
        if run.s.status == Status::Busy {
            run.wait_idle("before the job", false)?;
        }
        // Initialise and ask what the family expects.
        run.s.send(&INIT)?;
        let model = run.s.model;
        if model.family != Family::Legacy {
            run.s.query("TB71")?;
            run.s.query("FA")?;
        }
        if model.family == Family::Cameo3 {
            run.s.query("TC")?;
        }
        if model.family == Family::Cameo4 {
            run.s.send(&TOOL_QUERY)?;
            let tools = reply::read_reply(
                &mut run.s.link,
                run.s.options.query_timeout,
                "the tool query (ESC NAK)",
            )?;
            tracing::debug!(tools = %String::from_utf8_lossy(&tools), "tools reported");
        }
        run.report(false);
        if control.is_cancelled() {
            return Err(CutError::Cancelled);
        }
        // Setup and the first tool block, then wait for the tool moves to finish before the data.
        let max = run.s.options.chunk_bytes;
        let result = (|| -> Result<bool, CutError> {
            for (bytes, done) in chunks(&head, max) {
                run.send_chunk(&bytes, done)?;
            }
            run.wait_idle("setting up the tool", false)?;
            // The data flows without waiting for idle between chunks, so the head never stops mid-path.
            for (bytes, done) in chunks(&data, max) {
                let paused =
                    control.is_paused() || matches!(run.poll(false)?, Some(Status::Paused));
                if paused && !run.hold_while_paused()? {
                    return Ok(false);
                }
                if control.is_cancelled() {
                    return Ok(false);
                }
                run.send_chunk(&bytes, done)?;
                run.report(false);
            }
            run.wait_idle("at the end of the data", false)?;
            Ok(true)
        })();
        match result {
            Ok(true) => {
                run.finish()?;
                run.report(false);
                Ok(CutReport {
                    bytes_sent: run.s.bytes_sent,
                    strokes: run.strokes_total,
                    seconds: started.elapsed().as_secs_f64(),
                })
            }
            Ok(false) => {
                // Cancelled: the machine finishes what it holds; the end sequence parks it.
                run.finish()?;
                Err(CutError::Cancelled)
            }
            Err(CutError::Link(e)) => Err(CutError::Link(e)),
            Err(e) => {
                // Leave the machine parked if it still listens; the first error is what counts.
                let _ = run.finish();
                Err(e)
            }
        }
    }
}
