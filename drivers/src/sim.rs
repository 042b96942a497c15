//! A simulated cutter: accepts any job, runs it at a chosen speed-up, and records what it cut.
//!
//! The simulator is the daemon's default device when no real cutter is configured, and a quick way to see a
//! job without hardware. It takes the time of the job from [`Plan::estimate_s`] with its [`Speeds`], divided by
//! the speed-up (a speed-up of `f64::INFINITY`, or any very large value, finishes at once). While it runs it
//! reports progress after every stroke (and at least every 50 ms of wall time), holds while paused and stops when
//! cancelled. What it cut (the pen-down polylines in mm, per kind, cut short where a cancel stopped a stroke) is
//! kept as a [`SimCut`], which renders to a PNG.
//!
//! With [`SimCutter::with_cut_log`] it also appends one line to a file, written and flushed to disk
//! (`fsync`), when a cut starts and when it ends: `start <fingerprint> page=<n> strokes=<n>` and
//! `end <fingerprint> complete|cancelled`, where the fingerprint is [`plan_fingerprint`] of the job's plan. Such
//! a log survives a `kill -9` of the process driving the simulator, so a test can tell which cuts really ran.

use crate::cutter::{CutControl, CutError, CutJob, CutReport, Cutter, DeviceInfo, Progress};
use foldmold_core::pattern::{PathKind, Point2};
use foldmold_core::plan::{kind_index, Plan, Speeds};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The longest wall-clock sleep between two checks of pause and cancel.
const TICK: Duration = Duration::from_millis(20);
/// The longest wall-clock gap between two progress reports while a stroke runs.
const REPORT_EVERY: Duration = Duration::from_millis(50);
/// The largest side of a rendered image, in pixels.
pub const MAX_RENDER_PX: u32 = 8192;

/// Speeds of the simulated machine, like a Cameo's at its middle settings.
pub const SIM_SPEEDS: Speeds = Speeds {
    down_mm_s: [100.0, 60.0, 50.0],
    travel_mm_s: 200.0,
    lift_s: 0.05,
};

/// One pen-down polyline the simulator cut.
#[derive(Debug, Clone, PartialEq)]
pub struct SimStroke {
    /// The line kind.
    pub kind: PathKind,
    /// The points in mm on the page, in the order cut.
    pub points: Vec<Point2>,
}

/// What the simulator cut in one job.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimCut {
    /// The page of the pattern the job was made from.
    pub page: usize,
    /// Sheet width and height in mm.
    pub sheet_mm: [f64; 2],
    /// Every pen-down polyline, in the order cut.
    pub strokes: Vec<SimStroke>,
    /// Whether the whole job ran (false after a cancel).
    pub complete: bool,
}

impl SimCut {
    /// The polylines of one kind, in the order cut.
    pub fn of_kind(&self, kind: PathKind) -> impl Iterator<Item = &[Point2]> {
        self.strokes
            .iter()
            .filter(move |s| s.kind == kind)
            .map(|s| s.points.as_slice())
    }

    /// Pen-down length per kind (draw, score, cut), in mm.
    pub fn down_length_mm(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for s in &self.strokes {
            out[kind_index(s.kind)] += polyline_length(&s.points);
        }
        out
    }

    /// Renders the sheet with what was cut: white paper, each kind in its colour (cut red, score green, draw
    /// blue), at `px_per_mm` pixels per millimetre. Returns PNG bytes.
    pub fn render_png(&self, px_per_mm: f64) -> Result<Vec<u8>, SimError> {
        let w = (self.sheet_mm[0] * px_per_mm).ceil();
        let h = (self.sheet_mm[1] * px_per_mm).ceil();
        if !(px_per_mm.is_finite() && px_per_mm > 0.0 && w >= 1.0 && h >= 1.0) {
            return Err(SimError::Render(format!(
                "cannot render a {:.1} × {:.1} mm sheet at {px_per_mm} px/mm: scale and sheet must be positive",
                self.sheet_mm[0], self.sheet_mm[1]
            )));
        }
        if w > MAX_RENDER_PX as f64 || h > MAX_RENDER_PX as f64 {
            return Err(SimError::Render(format!(
                "{w} × {h} px is larger than {MAX_RENDER_PX} px a side; use fewer pixels per mm"
            )));
        }
        let mut pixmap = tiny_skia::Pixmap::new(w as u32, h as u32)
            .ok_or_else(|| SimError::Render(format!("cannot make a {w} × {h} px image")))?;
        pixmap.fill(tiny_skia::Color::WHITE);
        let transform = tiny_skia::Transform::from_scale(px_per_mm as f32, px_per_mm as f32);
        let stroke = tiny_skia::Stroke {
            width: (2.0 / px_per_mm).max(0.3) as f32,
            line_cap: tiny_skia::LineCap::Round,
            line_join: tiny_skia::LineJoin::Round,
            ..Default::default()
        };
        for s in &self.strokes {
            let mut pb = tiny_skia::PathBuilder::new();
            let mut pts = s.points.iter();
            let Some(first) = pts.next() else { continue };
            pb.move_to(first[0] as f32, first[1] as f32);
            for p in pts {
                pb.line_to(p[0] as f32, p[1] as f32);
            }
            // A stroke of one point (or all points equal) makes no path; nothing to draw.
            let Some(path) = pb.finish() else { continue };
            let [r, g, b] = s.kind.rgb();
            let mut paint = tiny_skia::Paint::default();
            paint.set_color_rgba8(r, g, b, 255);
            paint.anti_alias = true;
            pixmap.stroke_path(&path, &paint, &stroke, transform, None);
        }
        pixmap
            .encode_png()
            .map_err(|e| SimError::Render(format!("PNG encoding failed: {e}")))
    }
}

/// Why the simulator could not do something (outside a job).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The rendering was asked for an impossible size.
    #[error("cannot render the simulated cut: {0}")]
    Render(String),
}

/// A handle to what a [`SimCutter`] has cut, readable from any thread while a job runs.
#[derive(Debug, Clone, Default)]
pub struct SimWatch(Arc<Mutex<Option<SimCut>>>);

impl SimWatch {
    /// What the current or last job has cut so far; `None` before the first job.
    pub fn last_cut(&self) -> Option<SimCut> {
        self.0
            .lock()
            .map(|g| g.clone())
            .unwrap_or_else(|poisoned| poisoned.into_inner().clone())
    }

    fn update(&self, f: impl FnOnce(&mut SimCut)) {
        let mut guard = self
            .0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(cut) = guard.as_mut() {
            f(cut);
        }
    }

    fn start(&self, plan: &Plan) {
        let mut guard = self
            .0
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        *guard = Some(SimCut {
            page: plan.page,
            sheet_mm: plan.sheet_mm,
            strokes: Vec::new(),
            complete: false,
        });
    }
}

/// The simulated cutter.
#[derive(Debug, Clone)]
pub struct SimCutter {
    speedup: f64,
    speeds: Speeds,
    max_mm: [f64; 2],
    watch: SimWatch,
    cut_log: Option<PathBuf>,
}

/// A short, stable name of a plan: FNV-1a (64 bit) of its JSON, in hex. Two plans get the same fingerprint
/// only when they are equal (up to hash collisions), so a cut log line names the job it cut.
pub fn plan_fingerprint(plan: &Plan) -> String {
    let text = serde_json::to_string(plan).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Appends one line to the cut log and flushes it to disk.
fn append_line(path: &Path, line: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    f.write_all(format!("{line}\n").as_bytes())?;
    f.sync_data()
}

impl Default for SimCutter {
    fn default() -> Self {
        SimCutter::new(1.0)
    }
}

impl SimCutter {
    /// A simulator that runs `speedup` times faster than [`SIM_SPEEDS`] (1 = real time; `f64::INFINITY` or any
    /// huge value = at once). A speed-up that is not a positive number is taken as 1.
    pub fn new(speedup: f64) -> Self {
        let speedup = if speedup > 0.0 && !speedup.is_nan() {
            speedup
        } else {
            1.0
        };
        SimCutter {
            speedup,
            speeds: SIM_SPEEDS,
            max_mm: [304.8, 609.6],
            watch: SimWatch::default(),
            cut_log: None,
        }
    }

    /// The same simulator appending a line to `path` (created if missing) at the start and at the end of every
    /// cut, each flushed to disk before the cut goes on (see the module documentation).
    pub fn with_cut_log(mut self, path: impl Into<PathBuf>) -> Self {
        self.cut_log = Some(path.into());
        self
    }

    fn log(&self, line: &str) -> Result<(), CutError> {
        match &self.cut_log {
            None => Ok(()),
            Some(path) => append_line(path, line).map_err(|e| {
                CutError::Device(format!(
                    "cannot write the simulator's cut log {}: {e}",
                    path.display()
                ))
            }),
        }
    }

    /// The same simulator with other machine speeds.
    pub fn with_speeds(mut self, speeds: Speeds) -> Self {
        self.speeds = speeds;
        self
    }

    /// The speed-up in use.
    pub fn speedup(&self) -> f64 {
        self.speedup
    }

    /// The machine speeds in use.
    pub fn speeds(&self) -> Speeds {
        self.speeds
    }

    /// A handle to what this simulator cuts (shared: it sees later jobs too).
    pub fn watch(&self) -> SimWatch {
        self.watch.clone()
    }

    /// What the current or last job has cut so far; `None` before the first job.
    pub fn last_cut(&self) -> Option<SimCut> {
        self.watch.last_cut()
    }

    /// Simulated (unscaled) seconds of one stroke: travel from `from`, lift and lower, pen-down length.
    fn stroke_time(&self, kind: PathKind, from: Point2, points: &[Point2]) -> f64 {
        let travel = points.first().map_or(0.0, |p| dist(from, *p));
        travel / self.speeds.travel_mm_s.max(1e-6)
            + polyline_length(points) / self.speeds.down_mm_s[kind_index(kind)].max(1e-6)
            + self.speeds.lift_s
    }

    /// Wall-clock duration of `sim_s` simulated seconds, `None` when it is too short to wait for.
    fn wall(&self, sim_s: f64) -> Option<Duration> {
        let s = sim_s / self.speedup;
        (s.is_finite() && s > 1e-4).then(|| Duration::from_secs_f64(s.min(1e6)))
    }
}

impl Cutter for SimCutter {
    fn info(&self) -> DeviceInfo {
        DeviceInfo {
            id: "sim".into(),
            model: "simulated".into(),
            max_mm: self.max_mm,
        }
    }

    fn run(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<CutReport, CutError> {
        let fingerprint = self.cut_log.as_ref().map(|_| plan_fingerprint(&job.plan));
        if let Some(f) = &fingerprint {
            self.log(&format!(
                "start {f} page={} strokes={}",
                job.plan.page,
                job.plan.stroke_count()
            ))?;
        }
        let result = self.cut(job, control, progress);
        if let Some(f) = &fingerprint {
            let how = if result.is_ok() {
                "complete"
            } else {
                "cancelled"
            };
            self.log(&format!("end {f} {how}"))?;
        }
        result
    }
}

impl SimCutter {
    fn cut(
        &mut self,
        job: &CutJob,
        control: &CutControl,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<CutReport, CutError> {
        let started = Instant::now();
        let plan = &job.plan;
        self.watch.start(plan);
        let total_sim = plan.estimate_s(&self.speeds).max(0.0);
        let strokes_total = plan.stroke_count();
        let mut done_sim = 0.0;
        let mut at: Point2 = [0.0, 0.0];
        let report = |done_sim: f64,
                      strokes_done: usize,
                      paused: bool,
                      progress: &mut dyn FnMut(&Progress)| {
            let left = (total_sim - done_sim).max(0.0);
            progress(&Progress {
                fraction: if total_sim > 0.0 {
                    (done_sim / total_sim).clamp(0.0, 1.0)
                } else {
                    1.0
                },
                strokes_done,
                strokes_total,
                bytes_sent: 0,
                seconds_left: left / self.speedup,
                paused,
            });
        };
        report(0.0, 0, false, progress);
        for (index, (kind, stroke)) in plan.strokes().enumerate() {
            let t = self.stroke_time(kind, at, &stroke.points);
            let mut elapsed = 0.0;
            let mut last_report = Instant::now();
            if let Some(wall) = self.wall(t) {
                let begin = Instant::now();
                let mut paused_for = Duration::ZERO;
                loop {
                    if control.is_cancelled() {
                        let frac = elapsed / t;
                        let cut = partial(&stroke.points, at, frac, self, kind);
                        self.watch.update(|c| {
                            if cut.len() >= 2 {
                                c.strokes.push(SimStroke { kind, points: cut });
                            }
                        });
                        return Err(CutError::Cancelled);
                    }
                    if control.is_paused() {
                        report(done_sim + elapsed, index, true, progress);
                        let pause_start = Instant::now();
                        while control.is_paused() {
                            std::thread::sleep(TICK);
                        }
                        paused_for += pause_start.elapsed();
                        continue;
                    }
                    let run = begin.elapsed().saturating_sub(paused_for);
                    if run >= wall {
                        break;
                    }
                    elapsed = t * run.as_secs_f64() / wall.as_secs_f64();
                    if last_report.elapsed() >= REPORT_EVERY {
                        report(done_sim + elapsed, index, false, progress);
                        last_report = Instant::now();
                    }
                    std::thread::sleep(TICK.min(wall - run));
                }
            } else {
                if control.is_cancelled() {
                    return Err(CutError::Cancelled);
                }
                if control.is_paused() {
                    report(done_sim, index, true, progress);
                    while control.is_paused() {
                        std::thread::sleep(TICK);
                    }
                    if control.is_cancelled() {
                        return Err(CutError::Cancelled);
                    }
                }
            }
            done_sim += t;
            self.watch.update(|c| {
                c.strokes.push(SimStroke {
                    kind,
                    points: stroke.points.clone(),
                })
            });
            if let Some(last) = stroke.points.last() {
                at = *last;
            }
            report(done_sim, index + 1, false, progress);
        }
        self.watch.update(|c| c.complete = true);
        report(total_sim, strokes_total, false, progress);
        Ok(CutReport {
            bytes_sent: 0,
            strokes: strokes_total,
            seconds: started.elapsed().as_secs_f64(),
        })
    }
}

/// The part of a stroke cut after `frac` of its simulated time (travel and lift come first, then the line).
fn partial(
    points: &[Point2],
    from: Point2,
    frac: f64,
    sim: &SimCutter,
    kind: PathKind,
) -> Vec<Point2> {
    let t_total = sim.stroke_time(kind, from, points);
    let t_before = points.first().map_or(0.0, |p| dist(from, *p))
        / sim.speeds.travel_mm_s.max(1e-6)
        + sim.speeds.lift_s;
    let down_s = t_total - t_before;
    if down_s <= 0.0 {
        return Vec::new();
    }
    let into = ((frac * t_total - t_before) / down_s).clamp(0.0, 1.0) * polyline_length(points);
    if into <= 0.0 {
        return Vec::new();
    }
    let mut out = vec![points[0]];
    let mut left = into;
    for w in points.windows(2) {
        let d = dist(w[0], w[1]);
        if d >= left {
            let t = if d > 0.0 { left / d } else { 0.0 };
            out.push([
                w[0][0] + (w[1][0] - w[0][0]) * t,
                w[0][1] + (w[1][1] - w[0][1]) * t,
            ]);
            return out;
        }
        out.push(w[1]);
        left -= d;
    }
    out
}

fn polyline_length(points: &[Point2]) -> f64 {
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

fn dist(a: Point2, b: Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cutter::ToolSettings;
    use foldmold_core::plan::{Pass, Stroke};

    fn tool() -> ToolSettings {
        ToolSettings {
            holder: 1,
            speed: 5.0,
            force: Some(10),
            depth: None,
            power_pct: None,
            passes: 1,
            air_assist: false,
        }
    }

    fn job() -> CutJob {
        let square =
            |x: f64, y: f64, s: f64| vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s], [x, y]];
        let plan = Plan {
            page: 0,
            sheet_mm: [100.0, 80.0],
            passes: vec![
                Pass {
                    kind: PathKind::Score,
                    strokes: vec![Stroke {
                        points: vec![[20.0, 10.0], [20.0, 50.0]],
                        piece: None,
                    }],
                },
                Pass {
                    kind: PathKind::Cut,
                    strokes: vec![
                        Stroke {
                            points: square(10.0, 10.0, 40.0),
                            piece: None,
                        },
                        Stroke {
                            points: square(60.0, 10.0, 20.0),
                            piece: None,
                        },
                    ],
                },
            ],
        };
        CutJob {
            plan,
            draw: tool(),
            score: tool(),
            cut: tool(),
        }
    }

    #[test]
    fn instant_run_records_every_stroke_by_kind() {
        let mut sim = SimCutter::new(f64::INFINITY);
        let mut reports = Vec::new();
        let report = sim
            .run(&job(), &CutControl::new(), &mut |p| reports.push(p.clone()))
            .unwrap();
        assert_eq!(report.strokes, 3);
        let cut = sim.last_cut().unwrap();
        assert!(cut.complete);
        assert_eq!(cut.of_kind(PathKind::Score).count(), 1);
        assert_eq!(cut.of_kind(PathKind::Cut).count(), 2);
        let len = cut.down_length_mm();
        assert!((len[1] - 40.0).abs() < 1e-9);
        assert!((len[2] - 240.0).abs() < 1e-9);
        let last = reports.last().unwrap();
        assert_eq!(last.fraction, 1.0);
        assert_eq!(last.strokes_done, 3);
        assert_eq!(last.seconds_left, 0.0);
        // Fractions never go backwards.
        assert!(reports.windows(2).all(|w| w[0].fraction <= w[1].fraction));
    }

    #[test]
    fn cancel_stops_the_job_and_keeps_what_was_cut() {
        let mut sim = SimCutter::new(f64::INFINITY);
        let control = CutControl::new();
        let c2 = control.clone();
        let result = sim.run(&job(), &control, &mut |p| {
            if p.strokes_done == 1 {
                c2.cancel();
            }
        });
        assert_eq!(result, Err(CutError::Cancelled));
        let cut = sim.last_cut().unwrap();
        assert!(!cut.complete);
        assert_eq!(cut.strokes.len(), 1);
        assert_eq!(cut.strokes[0].kind, PathKind::Score);
    }

    #[test]
    fn pause_holds_until_resumed_and_reports_paused() {
        let mut sim = SimCutter::new(f64::INFINITY);
        let control = CutControl::new();
        let c2 = control.clone();
        let mut saw_paused = false;
        let mut requested = false;
        let resumer = std::thread::spawn({
            let c = control.clone();
            move || {
                while !c.is_paused() {
                    std::thread::yield_now();
                }
                std::thread::sleep(Duration::from_millis(30));
                c.resume();
            }
        });
        let result = sim.run(&job(), &control, &mut |p| {
            if p.strokes_done == 1 && !requested {
                requested = true;
                c2.pause();
            }
            if p.paused {
                saw_paused = true;
            }
        });
        resumer.join().unwrap();
        assert!(result.is_ok());
        assert!(saw_paused);
        assert_eq!(sim.last_cut().unwrap().strokes.len(), 3);
    }

    #[test]
    fn slow_run_is_cut_short_by_cancel_mid_stroke() {
        // Real time at 1 mm/s: the first stroke alone would take 40 s; cancel after 100 ms.
        let mut sim = SimCutter::new(1.0).with_speeds(Speeds {
            down_mm_s: [1.0; 3],
            travel_mm_s: 1e9,
            lift_s: 0.0,
        });
        let control = CutControl::new();
        let c2 = control.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            c2.cancel();
        });
        let result = sim.run(&job(), &control, &mut |_| {});
        assert_eq!(result, Err(CutError::Cancelled));
        let cut = sim.last_cut().unwrap();
        // 40 mm of score at 1 mm/s takes 40 s: cancelled inside it, with a part of it recorded.
        assert!(cut.strokes.len() <= 1);
        if let Some(s) = cut.strokes.first() {
            assert!(polyline_length(&s.points) < 40.0);
        }
    }

    #[test]
    fn the_cut_log_names_each_cut_at_its_start_and_end() {
        let dir = std::env::temp_dir().join(format!("foldmold-sim-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cuts.log");
        let _ = std::fs::remove_file(&path);
        let mut sim = SimCutter::new(f64::INFINITY).with_cut_log(&path);
        sim.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
        let control = CutControl::new();
        control.cancel();
        assert_eq!(
            sim.run(&job(), &control, &mut |_| {}),
            Err(CutError::Cancelled)
        );
        let f = plan_fingerprint(&job().plan);
        assert_eq!(f.len(), 16);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let start = format!("start {f} page=0 strokes=3");
        assert_eq!(
            lines,
            [
                start.as_str(),
                &format!("end {f} complete"),
                start.as_str(),
                &format!("end {f} cancelled")
            ]
        );
        let mut other = job();
        other.plan.page = 1;
        assert_ne!(plan_fingerprint(&other.plan), f);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_cut_log_that_cannot_be_written_stops_the_cut_before_it_starts() {
        let mut sim = SimCutter::new(f64::INFINITY).with_cut_log("/nonexistent-dir/cuts.log");
        let err = sim
            .run(&job(), &CutControl::new(), &mut |_| {})
            .unwrap_err();
        assert!(err.to_string().contains("cut log"), "{err}");
        assert!(sim.last_cut().is_none(), "nothing was cut");
    }

    #[test]
    fn renders_a_png_of_the_sheet_size() {
        let mut sim = SimCutter::new(f64::INFINITY);
        sim.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
        let png = sim.last_cut().unwrap().render_png(2.0).unwrap();
        let pixmap = tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!((pixmap.width(), pixmap.height()), (200, 160));
        // A pixel on the big square's top edge (y = 10 mm, x = 30 mm) is red; the middle is white.
        let px = pixmap.pixel(60, 20).unwrap();
        assert_eq!((px.red(), px.green(), px.blue()), (255, 0, 0));
        let px = pixmap.pixel(60, 60).unwrap();
        assert_eq!((px.red(), px.green(), px.blue()), (255, 255, 255));
        // The score line at x = 20 mm is green.
        let px = pixmap.pixel(40, 60).unwrap();
        assert_eq!((px.red(), px.green(), px.blue()), (0, 255, 0));
        assert!(sim.last_cut().unwrap().render_png(1000.0).is_err());
    }
}
