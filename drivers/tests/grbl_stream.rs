//! Whole jobs streamed to the mock GRBL over a pseudo-terminal, through the serial link, and every fault.

mod grbl_support;

use foldmold_drivers::grbl::response::MachineState;
use foldmold_drivers::grbl::{GrblCutter, StreamMode};
use foldmold_drivers::mock::grbl::{Faults, MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutError, Cutter, LinkError};
use grbl_support::*;
use std::time::Duration;

#[test]
fn whole_job_burns_match_the_plan_with_the_power_of_each_kind() {
    let mock = MockGrbl::pty(fast_mock()).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    assert_eq!(cutter.info().model, "grbl-1.1h");
    assert_eq!(cutter.info().max_mm, [400.0, 300.0]);
    let job = job();
    let mut last = None;
    let report = cutter
        .run(&job, &CutControl::new(), &mut |p| last = Some(p.clone()))
        .unwrap();
    assert_eq!(report.strokes, 7);
    let last = last.unwrap();
    assert_eq!(
        (last.fraction, last.strokes_done, last.strokes_total),
        (1.0, 7, 7)
    );
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job, 1000.0));
    assert_eq!(mock.overrun_bytes(), 0);
    assert!(
        mock.max_rx_used() <= 127,
        "{} bytes in the RX buffer",
        mock.max_rx_used()
    );
    assert!(
        mock.max_rx_used() > 60,
        "character counting keeps the buffer busy: {}",
        mock.max_rx_used()
    );
    assert!(!mock.laser_enabled() && !mock.laser_firing());
    assert_eq!(mock.state(), "Idle");
    assert_eq!(mock.work_position(), [0.0, 0.0]);
}

#[test]
fn scores_and_draws_burn_before_any_cut() {
    let mock = MockGrbl::pty(fast_mock()).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let mut states = Vec::new();
    cutter
        .run_with(&job(), &CutControl::new(), &mut |p| states.push(p.state))
        .unwrap();
    assert!(
        states.contains(&Some(MachineState::Run)),
        "status polled while running"
    );
    assert_eq!(states.last(), Some(&Some(MachineState::Idle)));
    let s: Vec<f64> = mock.burn_paths().iter().map(|b| b.s).collect();
    assert_eq!(s, vec![50.0, 250.0, 250.0, 900.0, 900.0, 900.0, 900.0]);
}

#[test]
fn machine_s_max_scales_the_power() {
    let mut cfg = fast_mock();
    cfg.settings.insert(30, 255.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 255.0));
}

#[test]
fn long_jobs_fill_a_full_planner_without_overrunning_the_buffer() {
    // Real-time-ish motion makes the planner fill up, so the RX buffer backs up: character counting must hold.
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: 5.0,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let job = zigzag(80);
    cutter.run(&job, &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(mock.max_planner_used(), 15, "the planner was full");
    assert!(
        mock.max_rx_used() > 100,
        "the RX buffer backed up: {}",
        mock.max_rx_used()
    );
    assert_eq!(mock.overrun_bytes(), 0);
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job, 1000.0));
}

#[test]
fn a_larger_rx_buffer_from_opt_is_used() {
    let mock = MockGrbl::pty(MockConfig {
        rx_buffer: 256,
        motion_speedup: 20.0,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    assert_eq!(cutter.machine().build.rx_bytes, 256);
    cutter
        .run(&zigzag(120), &CutControl::new(), &mut |_| {})
        .unwrap();
    assert_eq!(mock.overrun_bytes(), 0);
    assert!(
        mock.max_rx_used() > 128,
        "only {} bytes used",
        mock.max_rx_used()
    );
}

#[test]
fn send_and_wait_gives_the_same_burns_with_one_line_in_flight() {
    let mock = MockGrbl::pty(fast_mock()).unwrap();
    let mut cutter = connect_pty(
        &mock,
        GrblOptions {
            stream: StreamMode::SendAndWait,
            ..options("grbl:pty")
        },
    );
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
    assert!(mock.max_rx_used() <= 30, "{}", mock.max_rx_used());
}

use foldmold_drivers::grbl::GrblOptions;

#[test]
fn slow_acknowledgements_still_give_the_exact_job() {
    let mock = MockGrbl::pty(MockConfig {
        ack_delay: Duration::from_millis(8),
        ..fast_mock()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
    assert_eq!(mock.overrun_bytes(), 0);
}

#[test]
fn alarm_mid_job_stops_streaming_at_once_with_its_meaning() {
    let cfg = MockConfig {
        faults: Faults {
            alarm_at_line: Some((20, 1)),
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
        msg.contains("ALARM:1") && msg.contains("hard limit") && msg.contains("laser is off"),
        "{msg}"
    );
    assert_eq!(
        mock.lines_received(),
        20,
        "nothing was parsed after the alarm"
    );
    assert!(!mock.laser_enabled() && !mock.laser_firing());
    assert_eq!(mock.state(), "Alarm");
    // The driver remembers: the next job is refused until the machine is unlocked.
    let again = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&again, CutError::NotReady(m) if m.contains("alarm")),
        "{again:?}"
    );
}

#[test]
fn error_mid_job_holds_resets_and_names_the_error() {
    let cfg = MockConfig {
        faults: Faults {
            error_at_line: Some((15, 33)),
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
    assert!(
        msg.contains("line 15") && msg.contains("error:33") && msg.contains("invalid target"),
        "{msg}"
    );
    assert!(msg.contains("held and reset"), "{msg}");
    assert_eq!(mock.resets(), 1);
    assert!(!mock.laser_enabled() && !mock.laser_firing());
    assert_eq!(mock.state(), "Idle", "held before the reset, so no ALARM:3");
    assert_eq!(mock.gcode_lines().last().map(String::as_str), Some("M5S0"));
}

#[test]
fn laser_mode_off_is_refused_before_anything_is_sent() {
    let mut cfg = fast_mock();
    cfg.settings.insert(32, 0.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::NotReady(m) if m.contains("$32=0")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0);
    assert!(mock.burns().is_empty());
}

#[test]
fn laser_mode_is_switched_on_when_the_settings_allow_it() {
    let mut cfg = fast_mock();
    cfg.settings.insert(32, 0.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(
        &mock,
        GrblOptions {
            allow_enable_laser_mode: true,
            ..options("grbl:pty")
        },
    );
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(mock.setting(32), Some(1.0));
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
}

#[test]
fn a_job_larger_than_the_bed_is_refused_before_anything_is_sent() {
    let mut cfg = fast_mock();
    cfg.settings.insert(130, 120.0);
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::TooLarge(m) if m.contains("120 × 300")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0);
}

#[test]
fn a_job_outside_the_soft_limits_is_refused_with_the_offset_to_fix() {
    // Work origin 100 mm from the machine's far end: the 140 mm wide job would run past it.
    let mock = MockGrbl::pty(MockConfig {
        wco: [-100.0, -300.0, 0.0],
        ..fast_mock()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::TooLarge(m) if m.contains("machine x") && m.contains("work origin")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0);
}

#[test]
fn a_machine_in_alarm_is_refused() {
    let mock = MockGrbl::pty(MockConfig {
        start_in_alarm: true,
        ..fast_mock()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::NotReady(m) if m.contains("$X")),
        "{e:?}"
    );
    assert_eq!(mock.lines_received(), 0);
}

#[test]
fn a_port_that_closes_mid_job_is_a_clear_link_error() {
    let cfg = MockConfig {
        faults: Faults {
            close_at_line: Some(30),
            ..Faults::default()
        },
        ..fast_mock()
    };
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::Link(LinkError::Disconnected(m)) if m.contains("vanished")),
        "{e:?}"
    );
    assert!(mock.wait_still(Duration::from_secs(5)));
    assert!(
        !mock.laser_firing(),
        "the queued moves ran out and the beam is off"
    );
}

#[test]
fn a_controller_reset_mid_job_forgets_what_was_in_flight_and_fails() {
    let cfg = MockConfig {
        faults: Faults {
            reset_at_line: Some(25),
            ..Faults::default()
        },
        ..fast_mock()
    };
    let mock = MockGrbl::pty(cfg).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let e = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&e, CutError::Device(m) if m.contains("restarted") && m.contains("laser is off")),
        "{e:?}"
    );
    assert!(!mock.laser_enabled() && !mock.laser_firing());
    // The reboot left the homing lock: the driver saw it and refuses the next job.
    let again = cutter
        .run(&job(), &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(matches!(&again, CutError::NotReady(_)), "{again:?}");
}

#[test]
fn pause_holds_and_resume_finishes_the_same_burns() {
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: 50.0,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let control = CutControl::new();
    let c2 = control.clone();
    let mut saw_hold = false;
    let mut resumer = None;
    cutter
        .run_with(&job(), &control, &mut |p| {
            if p.lines_acked >= 12 && resumer.is_none() {
                c2.pause();
                let c3 = c2.clone();
                resumer = Some(std::thread::spawn(move || {
                    std::thread::sleep(Duration::from_millis(400));
                    c3.resume();
                }));
            }
            if matches!(p.state, Some(MachineState::Hold(_))) {
                saw_hold = true;
                assert!(p.progress.paused);
            }
        })
        .unwrap();
    resumer.unwrap().join().unwrap();
    assert!(saw_hold, "the machine reported a feed hold while paused");
    assert_burns_match(&mock.burn_paths(), &expected_burns(&job(), 1000.0));
}

#[test]
fn cancel_holds_resets_and_leaves_the_laser_off() {
    let mock = MockGrbl::pty(MockConfig {
        motion_speedup: 20.0,
        ..MockConfig::default()
    })
    .unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    let control = CutControl::new();
    let c2 = control.clone();
    let e = cutter
        .run(&job(), &control, &mut |p| {
            if p.strokes_done >= 2 {
                c2.cancel();
            }
        })
        .unwrap_err();
    assert_eq!(e, CutError::Cancelled);
    assert_eq!(mock.resets(), 1);
    assert_eq!(
        mock.state(),
        "Idle",
        "held to rest before the reset: no ALARM:3"
    );
    assert!(!mock.laser_enabled() && !mock.laser_firing());
    assert!(mock.burn_paths().len() < 7);
}

#[test]
fn a_controller_without_banner_is_found_by_probing() {
    let mock = MockGrbl::pty(MockConfig {
        banner_on_open: false,
        ..fast_mock()
    })
    .unwrap();
    let link = SerialLink::open(mock.port_name().unwrap(), &SerialConfig::default()).unwrap();
    let mut cutter = GrblCutter::connect(
        link,
        GrblOptions {
            banner_wait: Duration::from_millis(150),
            ..options("p")
        },
    )
    .unwrap();
    assert_eq!(cutter.machine().settings.s_max(), Some(1000.0));
    cutter.run(&job(), &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(mock.burn_paths().len(), 7);
}

#[test]
fn boot_noise_before_the_banner_is_ignored() {
    let mock = MockGrbl::pty(MockConfig {
        boot_noise: true,
        ..fast_mock()
    })
    .unwrap();
    let cutter = connect_pty(&mock, options("grbl:pty"));
    let m = cutter.machine();
    assert_eq!((m.build.blocks, m.build.rx_bytes), (15, 128));
    assert_eq!(m.settings.travel_xy(), Some([400.0, 300.0]));
    assert!(m.parser_state.starts_with("G0 G54"), "{}", m.parser_state);
    assert_eq!(m.wco, Some([-400.0, -300.0, 0.0]));
}

#[test]
fn frame_traces_the_job_box_with_the_laser_off_or_at_a_tiny_power() {
    let mock = MockGrbl::pty(fast_mock()).unwrap();
    let mut cutter = connect_pty(&mock, options("grbl:pty"));
    cutter.frame(&job(), None, 3000.0).unwrap();
    assert!(mock.burns().is_empty());
    let lines = mock.gcode_lines();
    // Page box x 20..140, y 20..70 on a 120 mm sheet: work y 50..100.
    assert!(lines.contains(&"G0X20Y50S0".to_string()), "{lines:?}");
    assert!(lines.contains(&"G1X140Y50F3000S0".to_string()), "{lines:?}");
    cutter.frame(&job(), Some(1.0), 3000.0).unwrap();
    let b = mock.burn_paths();
    assert_eq!(b.len(), 1);
    assert_eq!(b[0].s, 10.0);
    assert_eq!(
        b[0].points,
        vec![
            [20.0, 50.0],
            [140.0, 50.0],
            [140.0, 100.0],
            [20.0, 100.0],
            [20.0, 50.0]
        ]
    );
    assert!(matches!(
        cutter.frame(&job(), Some(30.0), 3000.0),
        Err(CutError::Setting(_))
    ));
    assert!(!mock.laser_enabled());
}

#[test]
fn an_old_grbl_is_refused_with_what_to_do() {
    let mock = MockGrbl::pty(MockConfig {
        banner: "Grbl 0.9j ['$' for help]".into(),
        ..fast_mock()
    })
    .unwrap();
    let link = SerialLink::open(mock.port_name().unwrap(), &SerialConfig::default()).unwrap();
    let e = GrblCutter::connect(link, options("grbl:old"))
        .err()
        .unwrap();
    assert!(
        matches!(&e, CutError::NotReady(m) if m.contains("0.9j") && m.contains("update")),
        "{e:?}"
    );
}
