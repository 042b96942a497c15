//! The smaller points of issue 17: the version without a banner, silence is not "nonsense", the laser-mode
//! refusal names the option, a vanished port says where the job was, no zero-length moves, and one Idle report
//! right before an `ok` is no lost line.

mod grbl_support;

use foldmold_drivers::grbl::gcode::{self, GcodeOptions};
use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
use foldmold_drivers::mock::grbl::{Faults, MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutError, Cutter, LinkError};
use grbl_support::*;
use std::time::Duration;

#[test]
fn without_a_banner_the_version_comes_from_dollar_i() {
    let mock = MockGrbl::pty(MockConfig {
        banner_on_open: false,
        ..fast_mock()
    })
    .unwrap();
    let link = SerialLink::open(mock.port_name().unwrap(), &SerialConfig::default()).unwrap();
    let cutter = GrblCutter::connect(
        link,
        GrblOptions {
            banner_wait: Duration::from_millis(150),
            ..options("grbl:pty")
        },
    )
    .unwrap();
    assert_eq!(cutter.machine().version, "1.1h");
    assert_eq!(cutter.info().model, "grbl-1.1h");
}

#[test]
fn a_controller_that_falls_silent_is_not_said_to_answer_nonsense() {
    let cfg = MockConfig {
        faults: Faults {
            stall_at_line: Some(10),
            ..Faults::default()
        },
        ..fast_mock()
    };
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(
        &mock,
        GrblOptions {
            silence_timeout: Duration::from_millis(600),
            ..options("grbl:pty")
        },
    );
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(matches!(e, CutError::Silent(_)), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.starts_with("the device stopped answering: ") && !msg.contains("nonsense"),
        "{msg}"
    );
}

#[test]
fn the_laser_mode_refusal_names_the_option_that_switches_it_on() {
    let mut cfg = fast_mock();
    cfg.settings.insert(32, 0.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::NotReady(m) if m.contains("--enable-laser-mode")),
        "{e:?}"
    );
}

#[test]
fn a_vanished_port_says_the_page_and_the_lines_done() {
    let cfg = MockConfig {
        faults: Faults {
            close_at_line: Some(30),
            ..Faults::default()
        },
        ..fast_mock()
    };
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let mut job = job();
    job.plan.page = 2;
    let total = cutter.program(&job).unwrap().lines.len();
    let mut acked = 0;
    let e = cutter
        .run_with(&job, &CutControl::new(), &mut |p| acked = p.lines_acked)
        .unwrap_err();
    let CutError::Link(LinkError::Disconnected(m)) = &e else {
        panic!("{e:?}");
    };
    assert!(
        m.contains("vanished") && m.contains(&format!("page 3 after {acked} of {total} lines")),
        "{m}"
    );
    assert!(acked > 0 && acked < 30, "{acked}");
}

#[test]
fn no_line_is_a_move_of_zero_length() {
    // Points closer than the 0.001 mm the program writes, a stroke starting where the last ended, and one that
    // starts at the origin where the head already is.
    let mut job = job();
    let cut = &mut job.plan.passes[2].strokes;
    cut[0].points.insert(1, [30.0004, 30.0]);
    cut[0].points.insert(2, [30.0002, 30.0001]);
    let end = *cut[1].points.last().unwrap();
    cut[2].points.insert(0, end);
    job.plan.passes[0].strokes[0]
        .points
        .insert(0, [0.0, job.plan.sheet_mm[1]]);
    let p = gcode::program(&job, &GcodeOptions::default()).unwrap();
    let mut at = [0.0, 0.0];
    for l in &p.lines {
        if let Some(to) = l.to {
            assert!(to != at, "`{}` goes nowhere", l.text);
            at = to;
        }
    }
    assert_eq!(p.strokes, 7);
}

#[test]
fn an_idle_report_right_before_a_late_ok_is_no_lost_line() {
    // One 2.5 s score line, then `S0` and `M5` that wait for it; their `ok` comes 300 ms after the machine
    // stopped, with Idle reports before it. The driver gives up only when Idle lasts 2 s without an `ok`.
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: 1.0,
        faults: Faults {
            sync_ok_delay: Some(Duration::from_millis(300)),
            ..Faults::default()
        },
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let mut job = zigzag(1);
    job.plan.passes[0].strokes[0].points = vec![[1.0, 1.0], [26.0, 1.0]];
    job.cut.speed = 600.0;
    cutter.run(&job, &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(mock.burn_paths().len(), 1);
    assert!(!mock.laser_enabled());
}
