//! The GRBL time estimate against the mock's motion model (trapezoidal profiles with `$120`/`$121`, junction
//! deviation `$11`, rapids at `$110`/`$111`, 15-block look-ahead), for long moves, short moves and page 1 of a
//! real model's pattern, next to the old constant-speed estimate (length / feed, rapids at 3000 mm/min).
//!
//! `cargo bench -p foldmold-drivers --bench grbl_estimate` prints a Markdown table. The mock runs at a speed-up
//! low enough for the driver to keep its planner full, so the table takes a minute or two.

use foldmold_core::pattern::PathKind;
use foldmold_core::plan::{Pass, Plan, PlanOptions, Stroke};
use foldmold_drivers::grbl::gcode::Program;
use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutJob, Cutter, ToolSettings};
use std::time::Duration;

fn tool(speed: f64) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed,
        force: None,
        depth: None,
        power_pct: Some(60.0),
        passes: 1,
        air_assist: false,
    }
}

fn job(strokes: Vec<Vec<[f64; 2]>>, sheet: [f64; 2], speed: f64) -> CutJob {
    CutJob {
        plan: Plan {
            page: 0,
            sheet_mm: sheet,
            passes: vec![Pass {
                kind: PathKind::Cut,
                strokes: strokes
                    .into_iter()
                    .map(|points| Stroke {
                        points,
                        piece: None,
                    })
                    .collect(),
            }],
        },
        draw: tool(speed),
        score: tool(speed),
        cut: tool(speed),
    }
}

fn ring(x: f64, y: f64, w: f64, h: f64) -> Vec<[f64; 2]> {
    vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h], [x, y]]
}

/// Long moves: nested rectangles, 40–300 mm sides.
fn long_job(speed: f64) -> CutJob {
    let rings = (0..6)
        .map(|i| {
            let d = i as f64 * 20.0;
            ring(20.0 + d, 20.0 + d, 300.0 - 2.0 * d, 200.0 - 2.0 * d)
        })
        .collect();
    job(rings, [380.0, 280.0], speed)
}

/// Short moves: a circle of 0.5 mm chords (gentle corners) and a zig-zag of 0.5 mm steps (sharp ones).
fn short_job(speed: f64) -> CutJob {
    let n = 600;
    let r = n as f64 * 0.5 / std::f64::consts::TAU;
    let circle = (0..=n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            [150.0 + r * a.cos(), 120.0 + r * a.sin()]
        })
        .collect();
    let zigzag = (0..=600)
        .map(|i| [20.0 + i as f64 * 0.25, 20.0 + (i % 2) as f64 * 0.5])
        .collect();
    job(vec![circle, zigzag], [300.0, 250.0], speed)
}

/// Page 1 of a real model's pattern (the cow "spot", without thickness compensation), as `foldmold cut` plans it.
fn real_job(speed: f64) -> Result<CutJob, String> {
    let path = "/work/shared/meshes/real/spot.obj";
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    // Its small concave details do not survive the paper-and-wax offset: unfold it as it is.
    let settings = foldmold_core::settings::Settings {
        no_compensation: true,
        ..foldmold_core::settings::Settings::default()
    };
    let generated = foldmold_core::generate("spot.obj", &bytes, &settings)
        .map_err(|e| format!("unfolding {path}: {e}"))?;
    let mut plan = Plan::build(&generated.pattern, 0, &PlanOptions::default());
    // The first 150 strokes of each pass keep the run to a minute or so.
    for pass in &mut plan.passes {
        pass.strokes.truncate(150);
    }
    Ok(CutJob {
        plan,
        draw: tool(speed),
        score: tool(speed),
        cut: tool(speed),
    })
}

/// Length / feed and travel / 3000 mm/min: the estimate before acceleration was modelled.
fn constant_speed(p: &Program) -> f64 {
    let mut at = [0.0, 0.0];
    let mut feed = 0.0;
    let mut t = 0.0;
    for l in &p.lines {
        let Some(to) = l.to else { continue };
        let d = ((to[0] - at[0]).powi(2) + (to[1] - at[1]).powi(2)).sqrt();
        if let Some(f) = l.text.split_whitespace().find_map(|w| w.strip_prefix('F')) {
            feed = f.parse().unwrap_or(feed);
        }
        t += if l.text.starts_with("G0") {
            d / 50.0
        } else {
            d / (feed / 60.0)
        };
        at = to;
    }
    t
}

fn measure(name: &str, job: &CutJob, speedup: f64) {
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: speedup,
        ..MockConfig::default()
    })
    .expect("pty");
    let link = SerialLink::open(
        mock.port_name().expect("pty name"),
        &SerialConfig::default(),
    )
    .expect("open the pty");
    let mut cutter = GrblCutter::connect(
        link,
        GrblOptions {
            banner_wait: Duration::from_millis(300),
            poll_interval: Duration::from_millis(50),
            ..GrblOptions::default()
        },
    )
    .expect("connect");
    let program = cutter.program(job).expect("program");
    let estimate = program.estimate_s();
    let old = constant_speed(&program);
    cutter
        .run(job, &CutControl::new(), &mut |_| {})
        .expect("the job runs");
    let machine = mock.motion_seconds();
    let moves = program.lines.iter().filter(|l| l.to.is_some()).count();
    println!(
        "| {name} | {moves} | {:.1} | {machine:.1} | {estimate:.1} | {:+.1} % | {old:.1} | {:+.1} % | {} |",
        program
            .lines
            .iter()
            .filter(|l| l.to.is_some())
            .map(|l| l.estimate_s)
            .sum::<f64>()
            / moves.max(1) as f64
            * 1000.0,
        (estimate - machine) / machine * 100.0,
        (old - machine) / machine * 100.0,
        mock.max_planner_used(),
    );
}

fn main() {
    println!("| job | moves | mean ms per move (estimate) | machine s (mock) | estimate s | error | constant-speed s | its error | most planner blocks held |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for speed in [1500.0, 6000.0] {
        measure(
            &format!("long moves, {speed} mm/min"),
            &long_job(speed),
            20.0,
        );
        measure(
            &format!("short moves, {speed} mm/min"),
            &short_job(speed),
            4.0,
        );
    }
    match real_job(3000.0) {
        Ok(job) => measure(
            "spot.obj page 1 (first 150 strokes per kind), 3000 mm/min",
            &job,
            8.0,
        ),
        Err(e) => eprintln!("the real pattern is left out: {e}"),
    }
}
