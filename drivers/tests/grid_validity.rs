//! Real models at default settings, as the machines are sent them: every closed cut of every sheet, read back
//! from the GPGL bytes (0.05 mm steps) and from the G-code text (three decimals), is a simple polygon apart from
//! every other closed cut of its sheet, judged with exact integer tests.

use foldmold_core::pattern::PathKind;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::settings::Settings;
use foldmold_core::snap::GridPoint;
use foldmold_core::{generate, Generated};
use foldmold_drivers::grbl::gcode::{program, GcodeOptions, Program};
use foldmold_drivers::{gpgl, CutJob, ToolSettings};
use std::path::PathBuf;

fn tool(power: Option<f64>) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed: if power.is_some() { 600.0 } else { 5.0 },
        force: power.is_none().then_some(10),
        depth: None,
        power_pct: power,
        passes: 1,
        air_assist: false,
    }
}

fn pattern_of(path: PathBuf, sheet: &str, fit: bool) -> Generated {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let settings = Settings {
        sheet: sheet.into(),
        fit_size: fit.then_some(150.0),
        ..Settings::default()
    };
    generate(&name, &bytes, &settings).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The closed paths among polylines: a polyline that comes back to its first point, up to that point.
fn rings(polylines: Vec<Vec<GridPoint>>) -> Vec<Vec<GridPoint>> {
    polylines
        .into_iter()
        .filter_map(|p| {
            (3..p.len())
                .find(|&k| p[k] == p[0])
                .map(|k| p[..k].to_vec())
        })
        .collect()
}

/// The polylines of the cut block of a GPGL job, in steps, read from its `M` and `D` commands.
fn gpgl_cuts(encoded: &gpgl::Encoded) -> Vec<Vec<GridPoint>> {
    let mut out: Vec<Vec<GridPoint>> = Vec::new();
    for block in encoded.blocks.iter().filter(|b| b.kind == PathKind::Cut) {
        for command in block.strokes.iter().flatten() {
            let text = std::str::from_utf8(command)
                .unwrap()
                .trim_end_matches('\u{3}');
            let (letter, numbers) = text.split_at(1);
            let (y, x) = numbers.split_once(',').unwrap();
            let p = [x.parse().unwrap(), y.parse().unwrap()];
            match letter {
                "M" => out.push(vec![p]),
                "D" => out.last_mut().unwrap().push(p),
                other => panic!("a stroke command {other}"),
            }
        }
    }
    out
}

/// The polylines a G-code program burns at power `s` (the cut's), in micrometres, read from the text of its
/// `G0`/`G1` lines; a stroke that starts where the one before it ended has no `G0` before it, so the line that
/// ends each stroke is taken from the program too.
fn gcode_burns(program: &Program, s: f64) -> Vec<Vec<GridPoint>> {
    let mut out: Vec<Vec<GridPoint>> = Vec::new();
    let mut at: GridPoint = [0, 0];
    let mut power = 0.0;
    let mut burning = false;
    for line in &program.lines {
        let words: Vec<&str> = line.text.split_whitespace().collect();
        let motion = words.iter().find(|w| **w == "G0" || **w == "G1").copied();
        let mut to = at;
        for w in &words {
            let um = |v: &str| (v.parse::<f64>().unwrap() * 1000.0).round() as i64;
            if let Some(v) = w.strip_prefix('X') {
                to[0] = um(v);
            } else if let Some(v) = w.strip_prefix('Y') {
                to[1] = um(v);
            } else if let Some(v) = w.strip_prefix('S') {
                power = v.parse::<f64>().unwrap();
            }
        }
        match motion {
            Some("G1") if power == s => {
                if !burning {
                    out.push(vec![at]);
                    burning = true;
                }
                out.last_mut().unwrap().push(to);
            }
            Some(_) => burning = false,
            None => {}
        }
        if line.ends_stroke.is_some() {
            burning = false;
        }
        at = to;
    }
    out
}

/// The sign of the turn a → b → c.
fn turn(a: GridPoint, b: GridPoint, c: GridPoint) -> i128 {
    let cross = (b[0] - a[0]) as i128 * (c[1] - a[1]) as i128
        - (b[1] - a[1]) as i128 * (c[0] - a[0]) as i128;
    cross.signum()
}

/// Whether closed segments a–b and c–d share a point (exact).
fn meet(a: GridPoint, b: GridPoint, c: GridPoint, d: GridPoint) -> bool {
    let within = |p: GridPoint, q: GridPoint, r: GridPoint| {
        r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    let (t1, t2, t3, t4) = (turn(a, b, c), turn(a, b, d), turn(c, d, a), turn(c, d, b));
    (t1 * t2 < 0 && t3 * t4 < 0)
        || (t1 == 0 && within(a, b, c))
        || (t2 == 0 && within(a, b, d))
        || (t3 == 0 && within(c, d, a))
        || (t4 == 0 && within(c, d, b))
}

/// Where the closed cuts of one sheet are not simple polygons apart from each other: every pair of edges that
/// meet, other than two neighbours along a ring at their shared corner (unless the ring turns straight back
/// there), and every ring of fewer than three points. Checked pair by pair, independently of `core::snap`.
fn faults(rings: &[Vec<GridPoint>]) -> Vec<String> {
    let mut out = Vec::new();
    // (ring, index, from, to) of every edge, consecutive repeated points dropped.
    let mut edges = Vec::new();
    for (r, ring) in rings.iter().enumerate() {
        let mut pts = ring.clone();
        pts.dedup();
        while pts.len() > 1 && pts.first() == pts.last() {
            pts.pop();
        }
        if pts.len() < 3 {
            out.push(format!("ring {r} has {} points", pts.len()));
            continue;
        }
        let n = pts.len();
        for i in 0..n {
            edges.push((r, i, n, pts[i], pts[(i + 1) % n], pts[(i + 2) % n]));
        }
    }
    edges.sort_by_key(|e| e.3[0].min(e.4[0]));
    for (k, &(r, i, n, a, b, after)) in edges.iter().enumerate() {
        // The edge after this one along the ring: a turn straight back overlaps it.
        let back = (b[0] - a[0]) as i128 * ((after[0] - b[0]) as i128)
            + (b[1] - a[1]) as i128 * ((after[1] - b[1]) as i128);
        if turn(a, b, after) == 0 && back < 0 {
            out.push(format!("ring {r} turns straight back at {b:?}"));
        }
        let right = a[0].max(b[0]);
        for &(s, j, _, c, d, _) in &edges[k + 1..] {
            if c[0].min(d[0]) > right {
                break;
            }
            let neighbours = r == s && (j == (i + 1) % n || i == (j + 1) % n);
            if !neighbours && meet(a, b, c, d) {
                out.push(format!(
                    "ring {r} edge {i} meets ring {s} edge {j} near {a:?}"
                ));
            }
        }
    }
    out
}

/// How many closed cuts (outlines and holes) the pattern has on a page.
fn closed_cuts(generated: &Generated, page: usize) -> usize {
    generated
        .pattern
        .paths_on(page)
        .filter(|p| p.kind == PathKind::Cut && p.closed)
        .count()
}

fn check(path: PathBuf, fit: bool) {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let cameo = gpgl::by_name("cameo4").unwrap();
    let on_cameo = pattern_of(path.clone(), "cameo-12x12", fit);
    for plan in Plan::build_all(&on_cameo.pattern, &PlanOptions::default()) {
        let page = plan.page;
        let job = CutJob {
            plan,
            draw: tool(None),
            score: tool(None),
            cut: tool(None),
        };
        let encoded = gpgl::encode(cameo, &job).unwrap();
        let cuts = rings(gpgl_cuts(&encoded));
        assert_eq!(
            cuts.len(),
            closed_cuts(&on_cameo, page),
            "{name} sheet {page}"
        );
        let found = faults(&cuts);
        assert!(
            found.is_empty(),
            "{name} sheet {page} as sent to a Cameo: {found:?}"
        );
    }
    let on_a4 = pattern_of(path, "a4", fit);
    for plan in Plan::build_all(&on_a4.pattern, &PlanOptions::default()) {
        let page = plan.page;
        let job = CutJob {
            plan,
            draw: tool(Some(5.0)),
            score: tool(Some(20.0)),
            cut: tool(Some(90.0)),
        };
        let sent = program(&job, &GcodeOptions::default()).unwrap();
        let cuts = rings(gcode_burns(&sent, 900.0));
        assert_eq!(cuts.len(), closed_cuts(&on_a4, page), "{name} sheet {page}");
        let found = faults(&cuts);
        assert!(
            found.is_empty(),
            "{name} sheet {page} as sent to GRBL: {found:?}"
        );
    }
}

fn real(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/meshes/real")
        .join(file)
}

fn example(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(file)
}

macro_rules! sent {
    ($($test:ident: $path:expr, $fit:expr;)*) => {$(
        #[test]
        fn $test() {
            check($path, $fit);
        }
    )*};
}

sent! {
    spot_as_sent: real("spot.obj"), true;
    fandisk_as_sent: real("fandisk.obj"), true;
    rocker_arm_as_sent: real("rocker-arm.obj"), true;
    cheburashka_as_sent: real("cheburashka.obj"), true;
    homer_as_sent: real("homer.obj"), true;
    beetle_as_sent: real("beetle.obj"), true;
    ogre_as_sent: real("ogre.obj"), true;
    cup_as_sent: example("cup.obj"), false;
    grip_as_sent: example("grip.obj"), false;
    planter_as_sent: example("planter.obj"), false;
}
