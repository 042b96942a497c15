//! The time estimate against the mock's own motion (trapezoidal profiles, junction deviation, a 15-block
//! look-ahead), and the time left counted from where the head is, not from the lines acknowledged.

mod grbl_support;

use foldmold_core::pattern::PathKind;
use foldmold_core::plan::{Pass, Plan, Stroke};
use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl};
use foldmold_drivers::{CutControl, CutJob, Cutter};
use grbl_support::*;

/// Long moves: 8 sides of two 300 × 200 mm rectangles at 3000 mm/min.
fn long_moves() -> CutJob {
    let plan = Plan {
        page: 0,
        sheet_mm: [380.0, 280.0],
        passes: vec![Pass {
            kind: PathKind::Cut,
            strokes: vec![
                Stroke {
                    points: ring(20.0, 20.0, 300.0, 200.0),
                    piece: None,
                },
                Stroke {
                    points: ring(30.0, 30.0, 280.0, 180.0),
                    piece: None,
                },
            ],
        }],
    };
    CutJob {
        plan,
        draw: laser(5.0, 3000.0, 1),
        score: laser(20.0, 3000.0, 1),
        cut: laser(70.0, 3000.0, 1),
    }
}

/// Runs `job` on a mock at `speedup` and gives (estimate, the mock's machine time), seconds.
fn estimate_and_machine(job: &CutJob, speedup: f64) -> (f64, f64) {
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: speedup,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let estimate = cutter.program(job).unwrap().estimate_s();
    cutter.run(job, &CutControl::new(), &mut |_| {}).unwrap();
    (estimate, mock.motion_seconds())
}

#[test]
fn the_estimate_is_within_10_percent_of_the_machine_on_long_moves() {
    let (estimate, machine) = estimate_and_machine(&long_moves(), 20.0);
    // 1,960 mm of cut at 50 mm/s is 39.2 s at constant speed; corners of 90° cost each about 0.2 s more.
    assert!(machine > 39.2, "{machine}");
    let error = (estimate - machine).abs() / machine;
    assert!(
        error < 0.10,
        "estimate {estimate:.2} s, machine {machine:.2} s"
    );
}

#[test]
fn the_estimate_is_within_10_percent_of_the_machine_on_short_moves() {
    // 600 segments of about 0.54 mm with sharp turns: acceleration, not the feed, sets the pace.
    let job = zigzag(600);
    let (estimate, machine) = estimate_and_machine(&job, 4.0);
    let constant_speed: f64 = 600.0 * (0.25f64 + 4.0).sqrt() / 50.0;
    assert!(
        machine > 1.5 * constant_speed,
        "acceleration slows short moves: {machine} vs {constant_speed}"
    );
    let error = (estimate - machine).abs() / machine;
    assert!(
        error < 0.10,
        "estimate {estimate:.2} s, machine {machine:.2} s"
    );
}

#[test]
fn the_time_left_counts_from_where_the_head_is_not_from_the_lines_acknowledged() {
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: 20.0,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let job = long_moves();
    let program = cutter.program(&job).unwrap();
    let total = program.estimate_s();
    // The line after the last move: `S0`, which waits for the planner to empty.
    let last_move = program
        .lines
        .iter()
        .rposition(|l| l.text.starts_with("G1"))
        .unwrap();
    let mut when_all_acked = None;
    let mut lefts = Vec::new();
    cutter
        .run_with(&job, &CutControl::new(), &mut |p| {
            lefts.push(p.progress.seconds_left);
            if p.lines_acked > last_move && when_all_acked.is_none() {
                when_all_acked = Some(p.progress.seconds_left);
            }
        })
        .unwrap();
    // All ten moves fit the planner at once: acknowledged long before they have run.
    let left = when_all_acked.unwrap();
    assert!(
        left > 0.8 * total,
        "{left} s left of {total} s when every move was acknowledged"
    );
    assert_eq!(*lefts.last().unwrap(), 0.0);
    // It goes down as the head moves, and never jumps up by more than a report's worth of rounding.
    for w in lefts.windows(2) {
        assert!(w[1] <= w[0] + 0.05, "{lefts:?}");
    }
    let mid = lefts
        .iter()
        .filter(|l| **l > 0.3 * total && **l < 0.7 * total)
        .count();
    assert!(mid > 5, "it passes through the middle: {lefts:?}");
}
