//! G-code for a GRBL 1.1 laser in laser mode: one program per sheet plan.
//!
//! The program switches dynamic power (`M4`) on once with `S0`, sets the power with `S` on the first `G1` of each
//! stroke, travels with `G0 … S0` and ends with `S0`, `M5` (and `M9` when air assist was used), so the laser is
//! off before, between and after the strokes even on a machine whose laser mode is off. Every line is sanitised
//! for GRBL's parser: `\n` endings, no comments, no real-time characters, at most 79 characters.

use super::planner::{step_times, Motion, Step};
use crate::cutter::{CutError, CutJob, ToolSettings};
use foldmold_core::pattern::{PathKind, Point2};

/// The longest line GRBL's 80-byte line buffer takes, without its `\n`.
pub const MAX_LINE: usize = 79;

/// How the program is laid out on the machine.
#[derive(Debug, Clone, PartialEq)]
pub struct GcodeOptions {
    /// The machine's `$30`: the S value of 100 % power.
    pub s_max: f64,
    /// Flip the page's y-down coordinates so the sheet's bottom-left corner is the work origin (y up, the usual
    /// laser frame; the cut then looks like the pattern when seen from above). Off: machine y = page y.
    pub flip_y: bool,
    /// Where the page's origin goes in work coordinates, mm (added after the flip).
    pub origin_mm: [f64; 2],
    /// End with a `G0` back to the work origin.
    pub park: bool,
    /// The machine's motion limits, for the time estimate only (the driver takes them from `$$`).
    pub motion: Motion,
}

impl Default for GcodeOptions {
    fn default() -> Self {
        GcodeOptions {
            s_max: 1000.0,
            flip_y: true,
            origin_mm: [0.0, 0.0],
            park: true,
            motion: Motion::default(),
        }
    }
}

/// One program line with what the driver needs for progress.
#[derive(Debug, Clone, PartialEq)]
pub struct GcodeLine {
    /// The sanitised text, without line ending.
    pub text: String,
    /// Set on the last line of a stroke (all its passes): the stroke's index in the plan's order.
    pub ends_stroke: Option<usize>,
    /// Estimated motion time of this line, seconds, as the machine plans it (see [`super::planner`]).
    pub estimate_s: f64,
    /// Where a motion line ends, in work coordinates (mm); `None` for other lines.
    pub to: Option<[f64; 2]>,
}

/// A whole program.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// The lines in order.
    pub lines: Vec<GcodeLine>,
    /// Number of strokes.
    pub strokes: usize,
    /// The box `[min_x, min_y, max_x, max_y]` of every point the program visits (burns, travel and the
    /// park position), in work coordinates; `None` for a program without motion.
    pub bounds: Option<[f64; 4]>,
}

impl Program {
    /// The program as text, one `\n`-terminated line each.
    pub fn text(&self) -> String {
        let mut s = String::with_capacity(self.lines.len() * 24);
        for l in &self.lines {
            s.push_str(&l.text);
            s.push('\n');
        }
        s
    }
    /// Total estimated motion time, seconds.
    pub fn estimate_s(&self) -> f64 {
        self.lines.iter().map(|l| l.estimate_s).sum()
    }
    /// The size of the box the program moves in, mm.
    pub fn size_mm(&self) -> [f64; 2] {
        self.bounds
            .map(|b| [b[2] - b[0], b[3] - b[1]])
            .unwrap_or([0.0, 0.0])
    }
}

/// Makes a line safe for GRBL: drops comments (`(…)` and `;…`), real-time characters (`? ! ~`), control
/// characters and non-ASCII bytes, spaces at the ends; upper-cases. Fails when the rest is longer than
/// [`MAX_LINE`].
pub fn sanitize(line: &str) -> Result<String, String> {
    let mut out = String::with_capacity(line.len());
    let mut in_paren = false;
    for c in line.chars() {
        match c {
            '(' => in_paren = true,
            ')' if in_paren => in_paren = false,
            _ if in_paren => {}
            ';' => break,
            '?' | '!' | '~' => {}
            c if !c.is_ascii() || c.is_ascii_control() => {}
            c => out.push(c.to_ascii_uppercase()),
        }
    }
    let out = out.trim().to_string();
    if out.len() > MAX_LINE {
        return Err(format!(
            "the G-code line {out:?} is {} characters long; GRBL takes at most {MAX_LINE}",
            out.len()
        ));
    }
    Ok(out)
}

/// A number as GRBL reads it: at most 3 decimals, no trailing zeros, never `-0`.
pub fn num(v: f64) -> String {
    let mut s = format!("{v:.3}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

/// Checks the laser settings of one kind; the error says which value is wrong and what is allowed.
pub fn check_settings(kind: PathKind, s: &ToolSettings) -> Result<(), CutError> {
    let name = kind.as_str();
    let pct = s.power_pct.ok_or_else(|| {
        CutError::Setting(format!(
            "{name}: a laser needs power_pct (1–100 % of the machine's $30) for {name} lines"
        ))
    })?;
    if !pct.is_finite() || pct <= 0.0 || pct > 100.0 {
        return Err(CutError::Setting(format!(
            "{name}: power_pct {pct} must be above 0 and at most 100"
        )));
    }
    if !s.speed.is_finite() || s.speed < 1.0 || s.speed > 100_000.0 {
        return Err(CutError::Setting(format!(
            "{name}: speed {} must be a laser feed rate in mm/min from 1 to 100000",
            s.speed
        )));
    }
    if s.passes == 0 || s.passes > 100 {
        return Err(CutError::Setting(format!(
            "{name}: passes {} must be from 1 to 100",
            s.passes
        )));
    }
    Ok(())
}

struct Builder {
    lines: Vec<GcodeLine>,
    steps: Vec<Step>,
    at: [f64; 2],
    bounds: Option<[f64; 4]>,
    /// Whether the laser output is enabled (`M3`/`M4`), so that a lone `S` waits for the planner.
    spindle_on: bool,
}

impl Builder {
    fn new(start: [f64; 2]) -> Builder {
        Builder {
            lines: Vec::new(),
            steps: Vec::new(),
            at: start,
            bounds: None,
            spindle_on: false,
        }
    }
    /// A line without motion. GRBL empties its planner (the machine stops) before a spindle or coolant change
    /// and before a lone `S` change while the laser is enabled.
    fn push(&mut self, text: String) -> Result<(), CutError> {
        let text = sanitize(&text).map_err(CutError::Setting)?;
        let words: Vec<&str> = text.split_whitespace().collect();
        let spindle = words
            .iter()
            .find(|w| matches!(**w, "M3" | "M4" | "M5"))
            .map(|w| *w != "M5");
        let coolant = words.iter().any(|w| matches!(*w, "M7" | "M8" | "M9"));
        let lone_s = words.iter().all(|w| w.starts_with('S')) && !words.is_empty();
        let stops = (spindle.is_some() && spindle != Some(self.spindle_on))
            || coolant
            || (lone_s && self.spindle_on);
        if let Some(on) = spindle {
            self.spindle_on = on;
        }
        self.steps
            .push(if stops { Step::Stop } else { Step::Other });
        self.lines.push(GcodeLine {
            text,
            ends_stroke: None,
            estimate_s: 0.0,
            to: None,
        });
        Ok(())
    }
    fn push_move(&mut self, text: String, to: [f64; 2], feed: Option<f64>) -> Result<(), CutError> {
        let text = sanitize(&text).map_err(CutError::Setting)?;
        self.steps.push(Step::Move {
            to,
            feed_mm_min: feed,
        });
        self.lines.push(GcodeLine {
            text,
            ends_stroke: None,
            estimate_s: 0.0,
            to: Some(to),
        });
        Ok(())
    }
    /// Fills in every line's time, planned from `start` as `motion` allows.
    fn finish(mut self, start: [f64; 2], motion: &Motion, strokes: usize) -> Program {
        let times = step_times(motion, start, &self.steps);
        for (l, t) in self.lines.iter_mut().zip(times) {
            l.estimate_s = t;
        }
        Program {
            lines: self.lines,
            strokes,
            bounds: self.bounds,
        }
    }
    fn visit(&mut self, p: [f64; 2]) {
        let b = self.bounds.get_or_insert([p[0], p[1], p[0], p[1]]);
        b[0] = b[0].min(p[0]);
        b[1] = b[1].min(p[1]);
        b[2] = b[2].max(p[0]);
        b[3] = b[3].max(p[1]);
    }
    /// A rapid to `p`; none when the head is there already (GRBL would take the line but plan no move).
    fn travel(&mut self, p: [f64; 2]) -> Result<(), CutError> {
        let p = on_grid(p);
        if p == self.at {
            return Ok(());
        }
        self.push_move(format!("G0 X{} Y{} S0", num(p[0]), num(p[1])), p, None)?;
        self.at = p;
        self.visit(p);
        Ok(())
    }
    /// A burn to `p`, with the power when `s` is given (the first move of a stroke, which always gets a line so
    /// that the power is set).
    fn burn(&mut self, p: [f64; 2], feed: f64, s: Option<f64>) -> Result<(), CutError> {
        let p = on_grid(p);
        if p == self.at && s.is_none() {
            return Ok(());
        }
        let text = match s {
            Some(s) => format!(
                "G1 X{} Y{} F{} S{}",
                num(p[0]),
                num(p[1]),
                num(feed),
                num(s)
            ),
            None => format!("G1 X{} Y{}", num(p[0]), num(p[1])),
        };
        self.push_move(text, p, Some(feed))?;
        self.at = p;
        self.visit(p);
        Ok(())
    }
}

/// The step of the numbers GRBL is sent (three decimals), mm.
pub const GRID_MM: f64 = 0.001;

/// A point on the 0.001 mm grid the program writes, so that what is compared is what GRBL reads.
fn on_grid(p: [f64; 2]) -> [f64; 2] {
    let r = |v: f64| {
        let v = (v * 1000.0).round() / 1000.0;
        if v == 0.0 {
            0.0
        } else {
            v
        }
    };
    [r(p[0]), r(p[1])]
}

/// Maps a page point to work coordinates.
pub fn to_work(p: Point2, sheet_height: f64, options: &GcodeOptions) -> [f64; 2] {
    let y = if options.flip_y {
        sheet_height - p[1]
    } else {
        p[1]
    };
    [p[0] + options.origin_mm[0], y + options.origin_mm[1]]
}

/// Maps a work point back to the page (the inverse of [`to_work`]).
pub fn to_page(p: [f64; 2], sheet_height: f64, options: &GcodeOptions) -> Point2 {
    let x = p[0] - options.origin_mm[0];
    let y = p[1] - options.origin_mm[1];
    [x, if options.flip_y { sheet_height - y } else { y }]
}

/// The S value of a power in % of `s_max`.
pub fn s_value(power_pct: f64, s_max: f64) -> f64 {
    (power_pct / 100.0 * s_max * 1000.0).round() / 1000.0
}

/// The points a stroke is burnt along with `passes` passes: repeats alternate direction so the beam never
/// travels between passes.
pub fn stroke_passes(points: &[Point2], passes: u32) -> Vec<Point2> {
    let mut out: Vec<Point2> = points.to_vec();
    for i in 1..passes.max(1) {
        if i % 2 == 1 {
            out.extend(points.iter().rev().skip(1));
        } else {
            out.extend(points.iter().skip(1));
        }
    }
    out
}

/// Builds the laser program of a job. Fails with [`CutError::Setting`] when a kind in the plan has no valid
/// power, speed or pass count, or `s_max` is not positive.
pub fn program(job: &CutJob, options: &GcodeOptions) -> Result<Program, CutError> {
    if !options.s_max.is_finite() || options.s_max <= 0.0 {
        return Err(CutError::Setting(format!(
            "the machine's $30 (S max) is {}; it must be above 0",
            options.s_max
        )));
    }
    for pass in &job.plan.passes {
        if !pass.strokes.is_empty() {
            check_settings(pass.kind, job.settings(pass.kind))?;
        }
    }
    let air_any = job
        .plan
        .passes
        .iter()
        .any(|p| job.settings(p.kind).air_assist);
    // The head starts where the last job parked it.
    let start = on_grid(options.origin_mm);
    let mut b = Builder::new(start);
    b.push("G21 G90 G94".into())?;
    b.push("M5 S0".into())?;
    b.push("M4 S0".into())?;
    let mut air_on = false;
    let sheet_h = job.plan.sheet_mm[1];
    // The closed cuts on the three decimals GRBL is sent, each a simple polygon apart from the others.
    let (plan, faults) = job.plan.snapped(GRID_MM);
    if faults > 0 {
        tracing::warn!(
            page = job.plan.page,
            faults,
            "some outlines of this sheet still touch or cross themselves on the 0.001 mm grid"
        );
    }
    let mut index = 0usize;
    for pass in &plan.passes {
        let settings = job.settings(pass.kind);
        if settings.air_assist != air_on {
            b.push(if settings.air_assist { "M8" } else { "M9" }.into())?;
            air_on = settings.air_assist;
        }
        let s = s_value(settings.power_pct.unwrap_or(0.0), options.s_max);
        for stroke in &pass.strokes {
            let pts: Vec<[f64; 2]> = stroke
                .points
                .iter()
                .map(|p| to_work(*p, sheet_h, options))
                .collect();
            let mut pts: Vec<[f64; 2]> = stroke_passes(&pts, settings.passes)
                .into_iter()
                .map(on_grid)
                .collect();
            pts.dedup();
            if pts.len() >= 2 {
                b.travel(pts[0])?;
                for (i, p) in pts[1..].iter().enumerate() {
                    b.burn(*p, settings.speed, (i == 0).then_some(s))?;
                }
                if let Some(last) = b.lines.last_mut() {
                    last.ends_stroke = Some(index);
                }
            }
            index += 1;
        }
    }
    b.push("S0".into())?;
    b.push("M5".into())?;
    if air_any {
        b.push("M9".into())?;
    }
    if options.park {
        b.travel(options.origin_mm)?;
    }
    Ok(b.finish(start, &options.motion, index))
}

/// Checks that a program fits a bed of `bed_mm` (width × height) with the work origin at the bed's corner:
/// every point in `[0, W] × [0, H]`.
pub fn check_bed(program: &Program, bed_mm: [f64; 2]) -> Result<(), CutError> {
    let Some(b) = program.bounds else {
        return Ok(());
    };
    let eps = 1e-6;
    if b[0] < -eps || b[1] < -eps || b[2] > bed_mm[0] + eps || b[3] > bed_mm[1] + eps {
        return Err(CutError::TooLarge(format!(
            "the job spans x {}..{} mm and y {}..{} mm but the bed is {} × {} mm",
            num(b[0]),
            num(b[2]),
            num(b[1]),
            num(b[3]),
            num(bed_mm[0]),
            num(bed_mm[1])
        )));
    }
    Ok(())
}

/// The program `foldmold cut --dry-run` writes: the job's program for a machine with `$30 = options.s_max`,
/// checked against `bed_mm` when given.
pub fn dry_run(
    job: &CutJob,
    options: &GcodeOptions,
    bed_mm: Option<[f64; 2]>,
) -> Result<Program, CutError> {
    let p = program(job, options)?;
    if let Some(bed) = bed_mm {
        check_bed(&p, bed)?;
    }
    Ok(p)
}

/// A program that traces a box `[min_x, min_y, max_x, max_y]` (work coordinates) at `feed` mm/min: with the laser
/// off (`M5`, `S0`) when `power_s` is 0, else with dynamic power at S = `power_s`. It ends with the laser off.
/// The time estimate assumes [`Motion::default`]; see [`frame_program_for`].
pub fn frame_program(bounds: [f64; 4], feed: f64, power_s: f64) -> Result<Program, CutError> {
    frame_program_for(bounds, feed, power_s, &Motion::default())
}

/// [`frame_program`] with the time estimate for a machine's `motion`.
pub fn frame_program_for(
    bounds: [f64; 4],
    feed: f64,
    power_s: f64,
    motion: &Motion,
) -> Result<Program, CutError> {
    if !feed.is_finite() || feed < 1.0 {
        return Err(CutError::Setting(format!(
            "frame speed {feed} must be at least 1 mm/min"
        )));
    }
    // Where the head is is not known; the box's first corner is the start of the estimate.
    let start = on_grid([bounds[0], bounds[1]]);
    let mut b = Builder::new([f64::NAN, f64::NAN]);
    b.push("G21 G90 G94".into())?;
    b.push("M5 S0".into())?;
    let s = if power_s > 0.0 {
        b.push("M4 S0".into())?;
        power_s
    } else {
        0.0
    };
    let corners = [
        [bounds[0], bounds[1]],
        [bounds[2], bounds[1]],
        [bounds[2], bounds[3]],
        [bounds[0], bounds[3]],
    ];
    b.travel(corners[0])?;
    for (i, p) in corners[1..]
        .iter()
        .chain(std::iter::once(&corners[0]))
        .enumerate()
    {
        b.burn(*p, feed, (i == 0).then_some(s))?;
    }
    b.push("S0".into())?;
    b.push("M5".into())?;
    Ok(b.finish(start, motion, 0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use foldmold_core::plan::{Pass, Plan, Stroke};

    fn settings(power: f64, speed: f64, passes: u32, air: bool) -> ToolSettings {
        ToolSettings {
            holder: 1,
            speed,
            force: None,
            depth: None,
            power_pct: Some(power),
            passes,
            air_assist: air,
        }
    }

    fn job() -> CutJob {
        let square = vec![
            [10.0, 10.0],
            [60.0, 10.0],
            [60.0, 60.0],
            [10.0, 60.0],
            [10.0, 10.0],
        ];
        let plan = Plan {
            page: 0,
            sheet_mm: [200.0, 100.0],
            passes: vec![
                Pass {
                    kind: PathKind::Score,
                    strokes: vec![Stroke {
                        points: vec![[10.0, 35.0], [60.0, 35.0]],
                        piece: None,
                    }],
                },
                Pass {
                    kind: PathKind::Cut,
                    strokes: vec![Stroke {
                        points: square,
                        piece: None,
                    }],
                },
            ],
        };
        CutJob {
            plan,
            draw: settings(5.0, 3000.0, 1, false),
            score: settings(20.0, 1500.0, 2, false),
            cut: settings(80.0, 400.0, 1, true),
        }
    }

    #[test]
    fn program_scores_then_cuts_with_power_in_percent_of_s_max() {
        let p = program(
            &job(),
            &GcodeOptions {
                s_max: 255.0,
                ..GcodeOptions::default()
            },
        )
        .unwrap();
        let text = p.text();
        let expect = "G21 G90 G94\nM5 S0\nM4 S0\n\
G0 X10 Y65 S0\nG1 X60 Y65 F1500 S51\nG1 X10 Y65\n\
M8\nG0 X10 Y90 S0\nG1 X60 Y90 F400 S204\nG1 X60 Y40\nG1 X10 Y40\nG1 X10 Y90\n\
S0\nM5\nM9\nG0 X0 Y0 S0\n";
        assert_eq!(text, expect);
        assert_eq!(p.strokes, 2);
        assert_eq!(
            p.lines
                .iter()
                .filter_map(|l| l.ends_stroke)
                .collect::<Vec<_>>(),
            vec![0, 1]
        );
        assert_eq!(p.bounds, Some([0.0, 0.0, 60.0, 90.0]));
    }

    #[test]
    fn every_line_is_short_clean_and_without_realtime_bytes() {
        let p = program(&job(), &GcodeOptions::default()).unwrap();
        for l in &p.lines {
            assert!(l.text.len() <= MAX_LINE);
            assert!(!l.text.contains(['?', '!', '~', '(', ';', '\r', '\n']));
        }
    }

    #[test]
    fn sanitize_strips_comments_and_realtime_characters() {
        assert_eq!(
            sanitize("g1 x1 (what? now!) y2 ; feed ~").unwrap(),
            "G1 X1  Y2"
        );
        assert_eq!(sanitize("G0 X1\r\n").unwrap(), "G0 X1");
        assert_eq!(sanitize("G0 Xé1").unwrap(), "G0 X1");
        assert!(sanitize(&format!("G1 X{}", "1".repeat(80))).is_err());
    }

    #[test]
    fn numbers_have_at_most_three_decimals_and_no_negative_zero() {
        assert_eq!(num(12.0), "12");
        assert_eq!(num(0.12345), "0.123");
        assert_eq!(num(-0.0001), "0");
        assert_eq!(num(-2.5), "-2.5");
    }

    #[test]
    fn missing_or_bad_power_is_refused_with_the_kind() {
        let mut j = job();
        j.cut.power_pct = None;
        let e = program(&j, &GcodeOptions::default()).unwrap_err();
        assert!(
            matches!(&e, CutError::Setting(m) if m.starts_with("cut: a laser needs power_pct")),
            "{e}"
        );
        let mut j = job();
        j.score.power_pct = Some(150.0);
        assert!(
            matches!(program(&j, &GcodeOptions::default()), Err(CutError::Setting(m)) if m.contains("at most 100"))
        );
        let mut j = job();
        j.score.speed = 0.0;
        assert!(
            matches!(program(&j, &GcodeOptions::default()), Err(CutError::Setting(m)) if m.contains("mm/min"))
        );
    }

    #[test]
    fn dry_run_refuses_a_job_larger_than_the_bed() {
        let e = dry_run(&job(), &GcodeOptions::default(), Some([50.0, 50.0])).unwrap_err();
        assert!(
            matches!(&e, CutError::TooLarge(m) if m.contains("50 × 50")),
            "{e}"
        );
        assert!(dry_run(&job(), &GcodeOptions::default(), Some([100.0, 100.0])).is_ok());
    }

    #[test]
    fn frame_without_power_keeps_the_laser_disabled() {
        let p = frame_program([1.0, 2.0, 11.0, 12.0], 2000.0, 0.0).unwrap();
        let text = p.text();
        assert!(!text.contains("M4") && !text.contains("M3"));
        assert!(text.contains("G1 X11 Y2 F2000 S0"));
        assert!(text.ends_with("S0\nM5\n"));
        let lit = frame_program([1.0, 2.0, 11.0, 12.0], 2000.0, 5.0)
            .unwrap()
            .text();
        assert!(lit.contains("M4 S0") && lit.contains("S5"));
    }

    #[test]
    fn page_and_work_coordinates_round_trip() {
        let o = GcodeOptions {
            origin_mm: [5.0, 7.0],
            ..GcodeOptions::default()
        };
        let w = to_work([12.5, 30.0], 100.0, &o);
        assert_eq!(w, [17.5, 77.0]);
        assert_eq!(to_page(w, 100.0, &o), [12.5, 30.0]);
    }
}
