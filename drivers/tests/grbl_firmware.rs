//! The driver against the firmware behaviour issue 17 found missing from the mock: `WCO:` only in every 10th
//! (idle) or 30th (busy) status report, inch reports (`$13=1`), and the 500 ms lock-out after a limit alarm.

mod grbl_support;

use foldmold_drivers::grbl::GrblCutter;
use foldmold_drivers::mock::grbl::{Faults, MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutError, Cutter};
use grbl_support::*;
use std::time::Duration;

/// A board that does not reboot on open (the driver probes), opened `countdown` reports before its next `WCO:`.
fn connect_mid_cycle(mock: &MockGrbl) -> GrblCutter<SerialLink> {
    let link = SerialLink::open(mock.port_name().unwrap(), &SerialConfig::default()).unwrap();
    GrblCutter::connect(
        link,
        GrblOptions {
            banner_wait: Duration::from_millis(150),
            ..options("grbl:pty")
        },
    )
    .unwrap()
}

use foldmold_drivers::grbl::GrblOptions;

#[test]
fn the_soft_limit_check_is_made_even_when_no_report_so_far_carried_wco() {
    // Work origin 100 mm from the machine's far end: the 140 mm wide job would run past it.
    let mock = MockGrbl::pty(MockConfig {
        wco: [-100.0, -300.0, 0.0],
        banner_on_open: false,
        wco_countdown: 7,
        ..fast_mock()
    })
    .unwrap();
    let mut cutter = connect_mid_cycle(&mock);
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::TooLarge(m) if m.contains("machine x") && m.contains("G54 offset x = -100")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0, "refused before anything was sent");
    assert_eq!(mock.state(), "Idle");
}

#[test]
fn a_job_that_fits_runs_on_a_machine_opened_mid_cycle() {
    let mock = MockGrbl::pty(MockConfig {
        banner_on_open: false,
        wco_countdown: 25,
        ..fast_mock()
    })
    .unwrap();
    let mut cutter = connect_mid_cycle(&mock);
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(cutter.machine().wco, Some([-400.0, -300.0, 0.0]));
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
}

#[test]
fn inch_reports_are_read_as_inches() {
    let mut cfg = fast_mock();
    cfg.settings.insert(13, 1.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let mut last_position = None;
    cutter
        .run_with(&job(), &CutControl::new(), &mut |p| {
            last_position = p.work_position.or(last_position)
        })
        .unwrap();
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
    let wco = cutter.machine().wco.unwrap();
    assert!(
        (wco[0] + 400.0).abs() < 0.01 && (wco[1] + 300.0).abs() < 0.01,
        "{wco:?}"
    );
    // The job parks at the work origin; the position is in mm.
    let p = last_position.unwrap();
    assert!(p[0].abs() < 0.01 && p[1].abs() < 0.01, "{p:?}");
}

#[test]
fn a_job_outside_the_travel_is_refused_with_inch_reports_too() {
    let mut cfg = MockConfig {
        wco: [-100.0, -300.0, 0.0],
        ..fast_mock()
    };
    cfg.settings.insert(13, 1.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::TooLarge(m) if m.contains("G54 offset x = -100")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0);
}

/// A limit alarm at line 20: the driver must wait for `[MSG:Reset to continue]`, then reset, so that the
/// controller talks again.
fn limit_alarm_is_recovered(code: u16) {
    let cfg = MockConfig {
        faults: Faults {
            alarm_at_line: Some((20, code)),
            ..Faults::default()
        },
        ..fast_mock()
    };
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, CutError::Device(_)), "{e:?}");
    assert!(
        msg.contains(&format!("ALARM:{code}")) && msg.contains("laser is off"),
        "{msg}"
    );
    assert!(!msg.contains("failed"), "{msg}");
    assert!(
        msg.contains("was reset") && msg.contains("$X"),
        "says what to do: {msg}"
    );
    assert_eq!(mock.resets(), 1, "one reset, after the message");
    assert_eq!(mock.lines_received(), 20);
    assert_eq!(mock.state(), "Alarm");
    // The controller answers again: the next job is refused for the alarm, with its code.
    let again = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&again, CutError::NotReady(m) if m.contains(&format!("ALARM:{code}")) && m.contains("$X")),
        "{again:?}"
    );
    assert_eq!(mock.resets(), 1);
}

#[test]
fn after_a_hard_limit_alarm_the_driver_resets_once_grbl_asks_for_it() {
    limit_alarm_is_recovered(1);
}

#[test]
fn after_a_soft_limit_alarm_the_driver_resets_once_grbl_asks_for_it() {
    limit_alarm_is_recovered(2);
}
