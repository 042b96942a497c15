//! Turning a [`CutJob`] into GPGL commands for one model: checked settings, setup, tool blocks, data, end.
//!
//! Every command is ASCII and ends with ETX (0x03); coordinates are in SU (20 per mm), Y (feed) first. Nothing
//! here talks to a device, so `foldmold cut --dry-run` writes exactly what [`Encoded::to_bytes`] gives.

use super::model::{Family, Model, SU_PER_MM};
use crate::cutter::{CutError, CutJob, ToolSettings};
use foldmold_core::pattern::{PathKind, Point2};

/// End of text: ends every command.
pub const ETX: u8 = 0x03;
/// Escape: starts the two-byte escape commands.
pub const ESC: u8 = 0x1B;
/// `ESC ENQ`: status query, answered by one digit and ETX.
pub const STATUS: [u8; 2] = [ESC, 0x05];
/// `ESC EOT`: initialise, no reply.
pub const INIT: [u8; 2] = [ESC, 0x04];
/// `ESC NAK`: tool query (Cameo 4 line).
pub const TOOL_QUERY: [u8; 2] = [ESC, 0x15];
/// Blade offset of the standard blades in SU (0.9 mm).
pub const BLADE_OFFSET_SU: u32 = 18;

/// One command with its ETX.
pub fn cmd(text: &str) -> Vec<u8> {
    let mut v = Vec::with_capacity(text.len() + 1);
    v.extend_from_slice(text.as_bytes());
    v.push(ETX);
    v
}

/// Tool settings of one line kind, checked for one model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tool {
    /// The line kind.
    pub kind: PathKind,
    /// Holder 1 or 2.
    pub holder: u32,
    /// Speed (`!`).
    pub speed: u32,
    /// Force (`FX`).
    pub force: u32,
    /// Blade offset in SU (`FC`): 0 for a pen (draw), [`BLADE_OFFSET_SU`] for blades.
    pub offset_su: u32,
    /// AutoBlade depth (`TF`), if set.
    pub depth: Option<u32>,
}

/// The default force of a kind when the settings give none.
pub fn default_force(kind: PathKind) -> u32 {
    match kind {
        PathKind::Draw => 10,
        PathKind::Score => 8,
        PathKind::Cut => 20,
    }
}

/// Default tool settings per kind (draw, score, cut) for a model, before material presets and overrides.
pub fn default_settings(model: &Model) -> [ToolSettings; 3] {
    let fast = if model.family == Family::Cameo4 {
        10.0
    } else {
        8.0
    };
    let mk = |speed: f64, force: u32| ToolSettings {
        holder: 1,
        speed,
        force: Some(force),
        depth: None,
        power_pct: None,
        passes: 1,
        air_assist: false,
    };
    [
        mk(fast, default_force(PathKind::Draw)),
        mk(5.0, default_force(PathKind::Score)),
        mk(5.0, default_force(PathKind::Cut)),
    ]
}

/// Checks the settings of one kind against the model's ranges; the error names the value and the range.
pub fn check_tool(model: &Model, kind: PathKind, s: &ToolSettings) -> Result<Tool, CutError> {
    let k = kind.as_str();
    let on = model.display;
    let bad = |msg: String| Err(CutError::Setting(msg));
    let max_holder = if model.has_holder_params() {
        model.holders
    } else {
        1
    };
    if s.holder < 1 || s.holder > max_holder {
        return bad(format!(
            "{k}.holder = {} but the {on} has {} (use 1–{max_holder})",
            s.holder,
            plural(max_holder)
        ));
    }
    if !(s.speed.is_finite()
        && s.speed.fract() == 0.0
        && s.speed >= 1.0
        && s.speed <= model.max_speed as f64)
    {
        return bad(format!(
            "{k}.speed = {} is outside the {on}'s range: use a whole number 1–{}",
            s.speed, model.max_speed
        ));
    }
    let force = s.force.unwrap_or_else(|| default_force(kind));
    if force < 1 || force > model.max_force {
        return bad(format!(
            "{k}.force = {force} is outside the {on}'s range: use 1–{}",
            model.max_force
        ));
    }
    if let Some(d) = s.depth {
        if !model.has_autoblade() {
            return bad(format!(
                "{k}.depth = {d} but the {on} has no AutoBlade: leave depth unset"
            ));
        }
        if s.holder != 1 {
            return bad(format!(
                "{k}.depth = {d} needs the AutoBlade in holder 1, but {k}.holder = {}",
                s.holder
            ));
        }
        if d > 10 {
            return bad(format!(
                "{k}.depth = {d} is outside the AutoBlade's range: use 0–10"
            ));
        }
    }
    if s.passes < 1 || s.passes > 8 {
        return bad(format!("{k}.passes = {} is outside 1–8", s.passes));
    }
    let offset_su = if kind == PathKind::Draw {
        0
    } else {
        BLADE_OFFSET_SU
    };
    Ok(Tool {
        kind,
        holder: s.holder,
        speed: s.speed as u32,
        force,
        offset_su,
        depth: s.depth,
    })
}

fn plural(n: u32) -> String {
    if n == 1 {
        "one tool holder".into()
    } else {
        format!("{n} tool holders")
    }
}

/// The commands of a job, grouped so the driver can send them in order and report progress.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoded {
    /// Setup for the family: media or mat, orientation, clip window.
    pub setup: Vec<Vec<u8>>,
    /// One block per pass, in the plan's order.
    pub blocks: Vec<Block>,
    /// The end sequence: lifts, returns to the origin, deselects the tool (`L0 \0,0 M0,0 J0 FN0 TB50,0`).
    pub end: Vec<Vec<u8>>,
    /// The clip window in SU: `[y, x]` of the lower-right corner (the upper-left is `0,0`).
    pub window_su: [i64; 2],
}

/// The commands of one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// The line kind.
    pub kind: PathKind,
    /// The checked tool settings.
    pub tool: Tool,
    /// The tool block (`L0` first in every block after the first, then `J`, speed, force, offset, ...).
    pub setup: Vec<Vec<u8>>,
    /// Per stroke of the plan, its commands (`M` then `D`s; a stroke clipped in parts has several `M`).
    pub strokes: Vec<Vec<Vec<u8>>>,
}

impl Encoded {
    /// Every command in sending order, with `ESC EOT` first: the bytes of a dry run.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = INIT.to_vec();
        for c in self.commands() {
            out.extend_from_slice(c);
        }
        out
    }

    /// Every command after the device checks, in sending order.
    pub fn commands(&self) -> impl Iterator<Item = &Vec<u8>> {
        self.setup
            .iter()
            .chain(
                self.blocks
                    .iter()
                    .flat_map(|b| b.setup.iter().chain(b.strokes.iter().flatten())),
            )
            .chain(self.end.iter())
    }

    /// Bytes of all commands after the device checks.
    pub fn len_bytes(&self) -> u64 {
        self.commands().map(|c| c.len() as u64).sum()
    }
}

/// Checks a job against a model and encodes it. Nothing is sent; an error names what does not fit.
///
/// The closed cuts are put on the machine's 0.05 mm grid so that each stays a simple polygon apart from the
/// others ([`Plan::snapped`](foldmold_core::plan::Plan::snapped)).
pub fn encode(model: &Model, job: &CutJob) -> Result<Encoded, CutError> {
    let (snapped, faults) = job.plan.snapped(1.0 / SU_PER_MM);
    if faults > 0 {
        tracing::warn!(
            page = job.plan.page,
            faults,
            "some outlines of this sheet still touch or cross themselves on the 0.05 mm grid"
        );
    }
    let plan = &snapped;
    let [sheet_w, sheet_h] = plan.sheet_mm;
    if !(sheet_w.is_finite() && sheet_h.is_finite() && sheet_w > 0.0 && sheet_h > 0.0) {
        return Err(CutError::TooLarge(format!(
            "the sheet size {sheet_w} × {sheet_h} mm is not a size"
        )));
    }
    if sheet_w > model.width_mm + 0.01 {
        return Err(CutError::TooLarge(format!(
            "the sheet is {sheet_w} mm wide but the {} cuts at most {} mm across",
            model.display, model.width_mm
        )));
    }
    if sheet_h > model.max_length_mm {
        return Err(CutError::TooLarge(format!(
            "the sheet is {sheet_h} mm long but the {} feeds at most {} mm",
            model.display, model.max_length_mm
        )));
    }
    let mut tools = Vec::new();
    for pass in &plan.passes {
        tools.push(check_tool(model, pass.kind, job.settings(pass.kind))?);
    }
    let mat = model.mat_for(sheet_w, sheet_h);
    let [lim_y, lim_x] = model.limits_su();
    let window_su = [
        ((sheet_h * SU_PER_MM).floor() as i64).min(lim_y),
        ((sheet_w * SU_PER_MM).floor() as i64).min(lim_x),
    ];

    let mut setup = Vec::new();
    match model.family {
        Family::Legacy => setup.push(cmd("FW300")),
        _ => setup.push(cmd(&format!("TG{}", mat.map_or(0, |m| m.code)))),
    }
    setup.push(cmd("FN0"));
    setup.push(cmd("TB50,0"));
    setup.push(cmd("\\0,0"));
    setup.push(cmd(&format!("Z{},{}", window_su[0], window_su[1])));

    let window_mm = [
        window_su[1] as f64 / SU_PER_MM,
        window_su[0] as f64 / SU_PER_MM,
    ];
    let mut blocks = Vec::new();
    for (i, (pass, tool)) in plan.passes.iter().zip(&tools).enumerate() {
        let mut b = tool_block(model, tool);
        if i > 0 {
            b.insert(0, cmd("L0"));
        }
        let strokes = pass
            .strokes
            .iter()
            .map(|s| stroke_commands(&s.points, window_mm))
            .collect();
        blocks.push(Block {
            kind: pass.kind,
            tool: *tool,
            setup: b,
            strokes,
        });
    }
    Ok(Encoded {
        setup,
        blocks,
        end: end_sequence(model),
        window_su,
    })
}

/// The tool block of one kind for the model's family (gpgl.md §4).
pub fn tool_block(model: &Model, t: &Tool) -> Vec<Vec<u8>> {
    let n = t.holder;
    let pen = t.offset_su == 0;
    let mut out = Vec::new();
    let ff = |out: &mut Vec<Vec<u8>>| {
        if pen {
            out.push(cmd(&format!("FF0,0,{n}")));
            out.push(cmd(&format!("FF0,0,{n}")));
        } else {
            out.push(cmd(&format!("FF1,0,{n}")));
            out.push(cmd(&format!("FF1,1,{n}")));
        }
    };
    match model.family {
        Family::Legacy => {
            out.push(cmd(&format!("!{}", t.speed)));
            out.push(cmd(&format!("FX{}", t.force)));
            out.push(cmd(&format!("FC{}", t.offset_su)));
            out.push(cmd("FE0,0"));
            out.push(cmd("FF0,0,0"));
        }
        Family::Cameo3 => {
            out.push(cmd(&format!("J{n}")));
            out.push(cmd(&format!("!{},{n}", t.speed)));
            out.push(cmd(&format!("FX{},{n}", t.force)));
            out.push(cmd(&format!("FE0,{n}")));
            ff(&mut out);
            out.push(cmd(&format!("FC0,1,{n}")));
            if !pen {
                out.push(cmd(&format!("FC{},1,{n}", t.offset_su)));
            }
        }
        Family::Cameo4 => {
            if model.sends_j() {
                out.push(cmd(&format!("J{n}")));
            }
            out.push(cmd(&format!("FX{},{n}", t.force)));
            out.push(cmd("TJ0"));
            out.push(cmd(&format!("!{},{n}", t.speed)));
            out.push(cmd(&format!("FC0,1,{n}")));
            out.push(cmd(&format!("FE0,{n}")));
            ff(&mut out);
            out.push(cmd(&format!("FX{},{n}", t.force)));
            out.push(cmd("TJ3"));
            if !pen {
                out.push(cmd(&format!("FC{},1,{n}", t.offset_su)));
            }
        }
    }
    if let (Some(d), true) = (t.depth, model.has_autoblade()) {
        out.push(cmd(&format!("TF{d},1")));
    }
    out
}

/// The end sequence: lift, clip window back to the origin, park at 0,0, no tool, portrait.
pub fn end_sequence(model: &Model) -> Vec<Vec<u8>> {
    let mut out = vec![cmd("L0"), cmd("\\0,0"), cmd("M0,0")];
    if model.sends_j() {
        out.push(cmd("J0"));
    }
    out.push(cmd("FN0"));
    out.push(cmd("TB50,0"));
    out
}

/// A point in mm as `(y, x)` in SU.
pub fn to_su(p: Point2) -> (i64, i64) {
    (
        (p[1] * SU_PER_MM).round() as i64,
        (p[0] * SU_PER_MM).round() as i64,
    )
}

/// The `M`/`D` commands of one polyline, clipped to the window `[width, height]` mm from the origin.
pub fn stroke_commands(points: &[Point2], window_mm: [f64; 2]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for part in clip_polyline(points, window_mm) {
        let mut last: Option<(i64, i64)> = None;
        let mut cmds = Vec::new();
        for p in part {
            let su = to_su(p);
            if last == Some(su) {
                continue;
            }
            let letter = if last.is_none() { 'M' } else { 'D' };
            cmds.push(cmd(&format!("{letter}{},{}", su.0, su.1)));
            last = Some(su);
        }
        // A part that rounds to a single point cuts nothing.
        if cmds.len() >= 2 {
            out.extend(cmds);
        }
    }
    out
}

/// The pieces of a polyline inside the rectangle `0 ≤ x ≤ w`, `0 ≤ y ≤ h` (Liang–Barsky on each segment).
pub fn clip_polyline(points: &[Point2], [w, h]: [f64; 2]) -> Vec<Vec<Point2>> {
    let inside = |p: Point2| p[0] >= 0.0 && p[0] <= w && p[1] >= 0.0 && p[1] <= h;
    let mut parts: Vec<Vec<Point2>> = Vec::new();
    let mut current: Vec<Point2> = Vec::new();
    if points.len() == 1 && inside(points[0]) {
        return vec![points.to_vec()];
    }
    for seg in points.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [(-dx, a[0]), (dx, w - a[0]), (-dy, a[1]), (dy, h - a[1])] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                    break;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 {
            if !current.is_empty() {
                parts.push(std::mem::take(&mut current));
            }
            continue;
        }
        let start = if t0 > 0.0 {
            [a[0] + dx * t0, a[1] + dy * t0]
        } else {
            a
        };
        let end = if t1 < 1.0 {
            [a[0] + dx * t1, a[1] + dy * t1]
        } else {
            b
        };
        if current.is_empty() {
            current.push(start);
        } else if t0 > 0.0 {
            parts.push(std::mem::take(&mut current));
            current.push(start);
        }
        current.push(end);
        if t1 < 1.0 {
            parts.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        parts.push(current);
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gpgl::model::by_name;

    #[test]
    fn coordinates_are_twenty_units_per_mm_y_first() {
        assert_eq!(to_su([10.0, 2.5]), (50, 200));
        let c = stroke_commands(&[[10.0, 2.5], [12.0, 2.5]], [100.0, 100.0]);
        assert_eq!(c, vec![cmd("M50,200"), cmd("D50,240")]);
    }

    #[test]
    fn strokes_leaving_the_window_are_clipped_into_parts() {
        let parts = clip_polyline(
            &[[-10.0, 5.0], [10.0, 5.0], [10.0, 20.0], [20.0, 20.0]],
            [15.0, 15.0],
        );
        assert_eq!(parts, vec![vec![[0.0, 5.0], [10.0, 5.0], [10.0, 15.0]]]);
        let parts = clip_polyline(
            &[[5.0, 5.0], [5.0, 20.0], [8.0, 20.0], [8.0, 5.0]],
            [10.0, 10.0],
        );
        assert_eq!(
            parts,
            vec![vec![[5.0, 5.0], [5.0, 10.0]], vec![[8.0, 10.0], [8.0, 5.0]]]
        );
        assert!(clip_polyline(&[[20.0, 20.0], [30.0, 30.0]], [10.0, 10.0]).is_empty());
    }

    #[test]
    fn settings_outside_the_model_name_the_value() {
        let c3 = by_name("cameo3").unwrap();
        let mut s = default_settings(c3)[2].clone();
        s.speed = 20.0;
        let e = check_tool(c3, PathKind::Cut, &s).unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid setting: cut.speed = 20 is outside the Silhouette Cameo 3's range: use a whole number 1–10"
        );
        let c4 = by_name("cameo4").unwrap();
        assert_eq!(check_tool(c4, PathKind::Cut, &s).unwrap().speed, 20);
        s.force = Some(34);
        assert!(check_tool(c4, PathKind::Cut, &s)
            .unwrap_err()
            .to_string()
            .contains("cut.force = 34"));
        s.force = Some(40);
        assert_eq!(
            check_tool(by_name("cameo5-alpha").unwrap(), PathKind::Cut, &s)
                .unwrap()
                .force,
            40
        );
        s.force = None;
        s.holder = 2;
        let p3 = by_name("portrait3").unwrap();
        assert!(check_tool(p3, PathKind::Cut, &s)
            .unwrap_err()
            .to_string()
            .contains("cut.holder = 2"));
        s.depth = Some(3);
        assert!(check_tool(c4, PathKind::Cut, &s)
            .unwrap_err()
            .to_string()
            .contains("holder 1"));
    }

    #[test]
    fn cameo4_tool_block_matches_the_captured_order() {
        let c4 = by_name("cameo4").unwrap();
        let t = Tool {
            kind: PathKind::Cut,
            holder: 1,
            speed: 5,
            force: 20,
            offset_su: 18,
            depth: Some(3),
        };
        let text: Vec<String> = tool_block(c4, &t)
            .iter()
            .map(|c| String::from_utf8_lossy(&c[..c.len() - 1]).into())
            .collect();
        assert_eq!(
            text,
            [
                "J1", "FX20,1", "TJ0", "!5,1", "FC0,1,1", "FE0,1", "FF1,0,1", "FF1,1,1", "FX20,1",
                "TJ3", "FC18,1,1", "TF3,1"
            ]
        );
        let p3 = by_name("portrait3").unwrap();
        assert!(!tool_block(p3, &t).iter().any(|c| c[0] == b'J'));
        assert!(!end_sequence(p3).iter().any(|c| c[0] == b'J'));
    }
}
