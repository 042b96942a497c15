//! The mock GRBL itself, driven by raw bytes over its in-process link: it must behave like Grbl 1.1h.

use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl, MockLink};
use foldmold_drivers::Link;
use std::time::{Duration, Instant};

struct Raw {
    link: MockLink,
    buf: Vec<u8>,
}

impl Raw {
    fn start(cfg: MockConfig) -> (MockGrbl, Raw) {
        let (mock, link) = MockGrbl::in_process(cfg);
        let mut raw = Raw {
            link,
            buf: Vec::new(),
        };
        let banner = raw.until(|l| l.starts_with("Grbl "));
        assert!(banner.last().unwrap().starts_with("Grbl 1.1h"));
        (mock, raw)
    }
    fn send(&mut self, bytes: &[u8]) {
        self.link.write_all(bytes, Duration::from_secs(1)).unwrap();
    }
    /// Lines up to and including the first that satisfies `stop`.
    fn until(&mut self, stop: impl Fn(&str) -> bool) -> Vec<String> {
        let end = Instant::now() + Duration::from_secs(5);
        let mut lines = Vec::new();
        while Instant::now() < end {
            while let Some(at) = self.buf.iter().position(|&b| b == b'\n') {
                let raw: Vec<u8> = self.buf.drain(..=at).collect();
                let l = String::from_utf8_lossy(&raw).trim().to_string();
                if l.is_empty() {
                    continue;
                }
                let done = stop(&l);
                lines.push(l);
                if done {
                    return lines;
                }
            }
            let mut b = [0u8; 512];
            let n = self.link.read(&mut b, Duration::from_millis(20)).unwrap();
            self.buf.extend_from_slice(&b[..n]);
        }
        panic!("timed out; got {lines:?}");
    }
    /// Sends a line and returns its answer (`ok`, `error:N` or `ALARM:N`) after any pushes.
    fn answer(&mut self, line: &str) -> String {
        self.send(format!("{line}\n").as_bytes());
        let got = self.until(|l| l == "ok" || l.starts_with("error:") || l.starts_with("ALARM:"));
        got.last().unwrap().clone()
    }
}

fn instant() -> MockConfig {
    MockConfig {
        motion_speedup: f64::INFINITY,
        ..MockConfig::default()
    }
}

#[test]
fn bad_gcode_gets_the_real_error_codes() {
    let (_mock, mut g) = Raw::start(instant());
    assert_eq!(g.answer("G1 X1 F0"), "error:22");
    assert_eq!(g.answer("G1 G0 X1"), "error:24");
    assert_eq!(g.answer("Q1"), "error:20");
    assert_eq!(g.answer("M7"), "error:20");
    assert_eq!(g.answer("G2 X1 Y1 I1"), "error:20");
    assert_eq!(g.answer("G20 G21"), "error:21");
    assert_eq!(g.answer("G0 X1 X2"), "error:25");
    assert_eq!(g.answer("G4"), "error:28");
    assert_eq!(g.answer("G1 X1 F-5"), "error:4");
    assert_eq!(g.answer("G0 X"), "error:2");
    assert_eq!(g.answer("1G0"), "error:1");
    assert_eq!(g.answer(&format!("G0 X{}", "1".repeat(80))), "error:11");
    assert_eq!(g.answer("$99=1"), "error:3");
    assert_eq!(g.answer("$Q"), "error:3");
    assert_eq!(g.answer("G0 X1 F1000"), "ok");
    assert_eq!(g.answer("g1 x2 f500 (comment) ; more"), "ok");
}

#[test]
fn crlf_line_endings_give_two_oks() {
    let (_mock, mut g) = Raw::start(instant());
    g.send(b"G21\r\n");
    let first = g.until(|l| l == "ok");
    assert_eq!(first, vec!["ok"]);
    assert_eq!(g.until(|l| l == "ok"), vec!["ok"]);
}

#[test]
fn realtime_characters_act_even_inside_a_comment() {
    let (_mock, mut g) = Raw::start(instant());
    g.send(b"G21 (what?)\n");
    let got = g.until(|l| l == "ok");
    assert!(
        got[0].starts_with("<Idle|MPos:-400.000,-300.000,0.000|FS:0,0|WCO:-400.000,-300.000,0.000"),
        "{got:?}"
    );
}

#[test]
fn settings_build_info_and_parser_state_are_reported() {
    let (_mock, mut g) = Raw::start(MockConfig::default());
    g.send(b"$$\n");
    let dump = g.until(|l| l == "ok");
    assert!(
        dump.contains(&"$32=1".to_string()) && dump.contains(&"$130=400.000".to_string()),
        "{dump:?}"
    );
    g.send(b"$I\n");
    let info = g.until(|l| l == "ok");
    assert_eq!(info, vec!["[VER:1.1h.20190830:]", "[OPT:V,15,128]", "ok"]);
    g.send(b"$G\n");
    assert_eq!(
        g.until(|l| l == "ok")[0],
        "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"
    );
    assert_eq!(g.answer("$30=255"), "ok");
    assert_eq!(g.answer("$20=1"), "ok");
}

#[test]
fn a_move_beyond_the_travel_is_a_soft_limit_alarm_whose_ok_follows_the_reset() {
    let (mock, mut g) = Raw::start(instant());
    assert_eq!(g.answer("G0 X10 Y10"), "ok");
    g.send(b"G0 X500\n");
    let got = g.until(|l| l == "[MSG:Reset to continue]");
    assert_eq!(got, vec!["ALARM:2", "[MSG:Reset to continue]"]);
    assert_eq!(mock.work_position(), [10.0, 10.0], "the position is kept");
    g.send(b"?");
    g.send(&[0x18]);
    let after = g.until(|l| l.starts_with("[MSG:'$H'"));
    assert_eq!(
        after,
        vec![
            "ok",
            "Grbl 1.1h ['$' for help]",
            "[MSG:'$H'|'$X' to unlock]"
        ],
        "no status while locked"
    );
    assert_eq!(g.answer("G0 X1"), "error:9");
    g.send(b"$X\n");
    assert_eq!(
        g.until(|l| l == "ok"),
        vec!["[MSG:Caution: Unlocked]", "ok"]
    );
    assert_eq!(g.answer("G0 X1"), "ok");
}

#[test]
fn reset_while_moving_is_alarm_3_and_clears_the_planner() {
    let (mock, mut g) = Raw::start(MockConfig {
        motion_speedup: 1.0,
        ..MockConfig::default()
    });
    assert_eq!(g.answer("G1 X100 F600"), "ok");
    std::thread::sleep(Duration::from_millis(100));
    g.send(&[0x18]);
    let got = g.until(|l| l.starts_with("[MSG:'$H'"));
    assert_eq!(got[0], "ALARM:3");
    assert!(mock.is_still());
    let x = mock.work_position()[0];
    assert!(x > 0.0 && x < 100.0, "stopped part way: x = {x}");
}

#[test]
fn feed_hold_stops_and_switches_the_laser_off_until_resumed() {
    let (mock, mut g) = Raw::start(MockConfig {
        motion_speedup: 1.0,
        ..MockConfig::default()
    });
    assert_eq!(g.answer("M4 S500"), "ok");
    assert_eq!(g.answer("G1 X100 F6000"), "ok");
    std::thread::sleep(Duration::from_millis(50));
    assert!(mock.laser_firing());
    g.send(b"!");
    // Hold:1 while decelerating, then Hold:0.
    let st = loop {
        g.send(b"?");
        let st = g.until(|l| l.starts_with('<'));
        if !st[0].starts_with("<Hold:1|") {
            break st;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(st[0].starts_with("<Hold:0|"), "{st:?}");
    assert!(st[0].contains("|FS:0,0"), "no power in a hold: {st:?}");
    assert!(!mock.laser_firing());
    let x = mock.work_position()[0];
    g.send(b"~");
    assert_eq!(
        g.until(|l| l.starts_with("[MSG:")),
        vec!["[MSG:Restoring spindle]"]
    );
    assert!(mock.wait_still(Duration::from_secs(10)));
    assert_eq!(mock.work_position(), [100.0, 0.0]);
    let burns = mock.burn_paths();
    assert_eq!(burns.len(), 1, "{burns:?}");
    assert_eq!(burns[0].points, vec![[0.0, 0.0], [x, 0.0], [100.0, 0.0]]);
    assert_eq!(burns[0].s, 500.0);
}

#[test]
fn laser_mode_decides_whether_travel_burns() {
    let (mock, mut g) = Raw::start(instant());
    for l in ["M4 S300", "G0 X10", "G1 X20 F1000", "S0", "G0 X0"] {
        assert_eq!(g.answer(l), "ok", "{l}");
    }
    assert!(mock.wait_still(Duration::from_secs(2)));
    assert_eq!(mock.burn_paths().len(), 1);
    assert_eq!(mock.burn_paths()[0].points, vec![[10.0, 0.0], [20.0, 0.0]]);
    let mut off = instant();
    off.settings.insert(32, 0.0);
    let (mock, mut g) = Raw::start(off);
    for l in ["M4 S300", "G0 X10", "G1 X20 F1000"] {
        assert_eq!(g.answer(l), "ok");
    }
    assert!(mock.wait_still(Duration::from_secs(2)));
    let b = mock.burns();
    assert_eq!(
        b.len(),
        2,
        "without laser mode the beam stays on during G0: {b:?}"
    );
    assert!(b[0].rapid && !b[1].rapid);
}

#[test]
fn s_is_clamped_to_the_machine_range() {
    let (mock, mut g) = Raw::start(instant());
    for l in ["M3 S5000", "G1 X5 F1000"] {
        assert_eq!(g.answer(l), "ok");
    }
    assert!(mock.wait_still(Duration::from_secs(2)));
    let b = mock.burns();
    assert_eq!((b[0].s, b[0].constant), (1000.0, true));
}

#[test]
fn spindle_changes_wait_for_the_planner_to_empty() {
    let (mock, mut g) = Raw::start(MockConfig {
        motion_speedup: 1.0,
        ..MockConfig::default()
    });
    assert_eq!(g.answer("G1 X6 F1200"), "ok");
    assert!(
        !mock.is_still(),
        "G1 is acknowledged when queued, while it moves"
    );
    assert_eq!(g.answer("M4"), "ok");
    assert!(
        mock.is_still(),
        "M4 is acknowledged only after the move ended"
    );
    assert_eq!(mock.work_position(), [6.0, 0.0]);
}

#[test]
fn an_overfilling_sender_loses_bytes() {
    let (mock, mut g) = Raw::start(MockConfig {
        motion_speedup: 1.0,
        ..MockConfig::default()
    });
    // A long move keeps the planner busy; 20 more moves in one burst are far more than 128 bytes.
    let mut burst = String::from("G1 X100 F100\n");
    for i in 0..20 {
        burst.push_str(&format!("G1 X{} Y{}\n", 100 + i, i));
    }
    g.send(burst.as_bytes());
    std::thread::sleep(Duration::from_millis(100));
    assert!(mock.overrun_bytes() > 0);
    assert_eq!(mock.max_rx_used(), 128);
}

#[test]
fn in_alarm_at_power_up_gcode_is_locked_until_unlocked() {
    let (_mock, mut g) = {
        let (mock, link) = MockGrbl::in_process(MockConfig {
            start_in_alarm: true,
            ..instant()
        });
        let mut raw = Raw {
            link,
            buf: Vec::new(),
        };
        let got = raw.until(|l| l.starts_with("[MSG:"));
        assert_eq!(
            got,
            vec!["Grbl 1.1h ['$' for help]", "[MSG:'$H'|'$X' to unlock]"]
        );
        (mock, raw)
    };
    assert_eq!(g.answer("G0 X1"), "error:9");
    assert_eq!(g.answer("$H"), "ok");
    assert_eq!(g.answer("G0 X1"), "ok");
}

#[test]
fn the_driver_runs_a_job_over_the_in_process_link_too() {
    use foldmold_core::pattern::PathKind;
    use foldmold_core::plan::{Pass, Plan, Stroke};
    use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
    use foldmold_drivers::{CutControl, CutJob, Cutter, ToolSettings};
    let (mock, link) = MockGrbl::in_process(MockConfig {
        motion_speedup: 500.0,
        ..MockConfig::default()
    });
    let opts = GrblOptions {
        poll_interval: Duration::from_millis(30),
        ..GrblOptions::default()
    };
    let mut cutter = GrblCutter::connect(link, opts).unwrap();
    let tool = |p: f64| ToolSettings {
        holder: 1,
        speed: 1200.0,
        force: None,
        depth: None,
        power_pct: Some(p),
        passes: 1,
        air_assist: true,
    };
    let square = vec![
        [10.0, 10.0],
        [30.0, 10.0],
        [30.0, 30.0],
        [10.0, 30.0],
        [10.0, 10.0],
    ];
    let plan = Plan {
        page: 0,
        sheet_mm: [100.0, 100.0],
        passes: vec![Pass {
            kind: PathKind::Cut,
            strokes: vec![Stroke {
                points: square,
                piece: None,
            }],
        }],
    };
    let job = CutJob {
        plan,
        draw: tool(5.0),
        score: tool(10.0),
        cut: tool(60.0),
    };
    let report = cutter.run(&job, &CutControl::new(), &mut |_| {}).unwrap();
    assert_eq!(report.strokes, 1);
    let b = mock.burn_paths();
    assert_eq!(b.len(), 1);
    assert_eq!(b[0].s, 600.0);
    assert_eq!(
        b[0].points,
        vec![
            [10.0, 90.0],
            [30.0, 90.0],
            [30.0, 70.0],
            [10.0, 70.0],
            [10.0, 90.0]
        ]
    );
    assert!(!mock.air_assist(), "M9 at the end");
    assert!(mock.gcode_lines().contains(&"M8".to_string()));
}

impl Raw {
    /// Asks for one status report and returns it.
    fn report(&mut self) -> String {
        self.send(b"?");
        self.until(|l| l.starts_with('<')).pop().unwrap()
    }
    /// Whatever arrives within `wait`.
    fn quiet(&mut self, wait: Duration) -> Vec<String> {
        let end = Instant::now() + wait;
        let mut lines = Vec::new();
        while Instant::now() < end {
            let mut b = [0u8; 512];
            let n = self.link.read(&mut b, Duration::from_millis(10)).unwrap();
            self.buf.extend_from_slice(&b[..n]);
            while let Some(at) = self.buf.iter().position(|&b| b == b'\n') {
                let raw: Vec<u8> = self.buf.drain(..=at).collect();
                let l = String::from_utf8_lossy(&raw).trim().to_string();
                if !l.is_empty() {
                    lines.push(l);
                }
            }
        }
        lines
    }
}

/// The indices of the reports that carry `WCO:`.
fn with_wco(reports: &[String]) -> Vec<usize> {
    reports
        .iter()
        .enumerate()
        .filter(|(_, r)| r.contains("|WCO:"))
        .map(|(i, _)| i)
        .collect()
}

#[test]
fn wco_comes_in_every_10th_report_when_idle_and_every_30th_when_busy() {
    let (_mock, mut g) = Raw::start(MockConfig {
        motion_speedup: 1.0,
        ..MockConfig::default()
    });
    // Right after the reset of power-up the count is 0: the first report carries the offset.
    let idle: Vec<String> = (0..21).map(|_| g.report()).collect();
    assert_eq!(with_wco(&idle), vec![0, 10, 20], "{idle:?}");
    assert!(
        idle[0].ends_with("|WCO:-400.000,-300.000,0.000>"),
        "{}",
        idle[0]
    );
    // A 20 s move: the report at 30 (the count from the idle one at 20) carries it and starts a count of 30.
    assert_eq!(g.answer("G1 X200 F600"), "ok");
    let busy: Vec<String> = (0..45).map(|_| g.report()).collect();
    assert!(busy.iter().all(|r| r.starts_with("<Run|")), "{busy:?}");
    assert_eq!(with_wco(&busy), vec![9, 39], "{busy:?}");
}

#[test]
fn a_controller_opened_mid_cycle_sends_wco_only_when_its_count_runs_out() {
    let (_mock, link) = MockGrbl::in_process(MockConfig {
        banner_on_open: false,
        wco_countdown: 6,
        ..instant()
    });
    let mut g = Raw {
        link,
        buf: Vec::new(),
    };
    let reports: Vec<String> = (0..17).map(|_| g.report()).collect();
    assert_eq!(with_wco(&reports), vec![6, 16], "{reports:?}");
}

#[test]
fn a_change_of_offset_is_in_the_next_report_and_in_dollar_hash() {
    let (mock, mut g) = Raw::start(instant());
    g.report(); // the one with the offset
    assert!(!g.report().contains("WCO:"));
    assert_eq!(g.answer("G10 L2 P1 X-350 Y-250"), "ok");
    let r = g.report();
    assert!(r.ends_with("|WCO:-350.000,-250.000,0.000>"), "{r}");
    assert!(!g.report().contains("WCO:"));
    g.send(b"$#\n");
    let params = g.until(|l| l == "ok");
    assert_eq!(params[0], "[G54:-350.000,-250.000,0.000]", "{params:?}");
    assert_eq!(params[1], "[G55:0.000,0.000,0.000]", "{params:?}");
    assert!(params.contains(&"[G92:0.000,0.000,0.000]".to_string()));
    assert!(params.contains(&"[TLO:0.000]".to_string()));
    // Work coordinates follow the new offset.
    assert_eq!(g.answer("G0 X10 Y20"), "ok");
    assert!(mock.wait_still(Duration::from_secs(2)));
    assert!(g
        .report()
        .starts_with("<Idle|MPos:-340.000,-230.000,0.000|"));
    // L20: the current position becomes the given work position.
    assert_eq!(g.answer("G10 L20 P1 X0 Y0"), "ok");
    assert!(g.report().ends_with("|WCO:-340.000,-230.000,0.000>"));
    assert_eq!(mock.work_position(), [0.0, 0.0]);
    // Another system: selecting it is a change of offset too.
    assert_eq!(g.answer("G10 L2 P2 X-100 Y-100"), "ok");
    assert!(!g.report().contains("WCO:"), "G55 is not in use yet");
    assert_eq!(g.answer("G55"), "ok");
    assert!(g.report().ends_with("|WCO:-100.000,-100.000,0.000>"));
    assert_eq!(g.answer("G10 L2 P7 X1"), "error:29");
    assert_eq!(g.answer("G10 P1 X1"), "error:28");
    assert_eq!(g.answer("G10 L2 P1"), "error:26");
}

#[test]
fn inch_reports_give_positions_and_offsets_in_inches() {
    let (_mock, mut g) = Raw::start(instant());
    assert_eq!(g.answer("$13=1"), "ok");
    let r = g.report();
    assert_eq!(
        r,
        "<Idle|MPos:-15.7480,-11.8110,0.0000|FS:0.0,0|WCO:-15.7480,-11.8110,0.0000>"
    );
    g.send(b"$#\n");
    assert_eq!(g.until(|l| l == "ok")[0], "[G54:-15.7480,-11.8110,0.0000]");
    // G-code still takes mm under G21: $13 is only about reports.
    assert_eq!(g.answer("G0 X25.4"), "ok");
    std::thread::sleep(Duration::from_millis(50));
    assert!(g
        .report()
        .starts_with("<Idle|MPos:-14.7480,-11.8110,0.0000|"));
}

/// A limit alarm: `ALARM:N` at once, 500 ms of nothing, then `[MSG:Reset to continue]`; a reset sent before the
/// message is thrown away and no status request is answered until a new reset.
fn limit_alarm_lock_out(code: u16) {
    let cfg = MockConfig {
        faults: foldmold_drivers::mock::grbl::Faults {
            alarm_at_line: (code == 1).then_some((2, 1)),
            ..Default::default()
        },
        ..instant()
    };
    let (mock, mut g) = Raw::start(cfg);
    assert_eq!(g.answer("G0 X10 Y10"), "ok");
    g.send(if code == 1 {
        b"G1 X20 F600\n"
    } else {
        b"G0 X500\n"
    });
    let got = g.until(|l| l.starts_with("ALARM:"));
    assert_eq!(got.last().unwrap(), &format!("ALARM:{code}"));
    let alarm_at = Instant::now();
    // A driver that resets at once and asks for the status.
    g.send(&[0x18]);
    g.send(b"?");
    let msg = g.until(|l| l.starts_with('[') || l.starts_with('<') || l.starts_with("Grbl"));
    let waited = alarm_at.elapsed();
    assert_eq!(msg, vec!["[MSG:Reset to continue]"], "ALARM:{code}");
    assert!(
        waited >= Duration::from_millis(400),
        "the message came {waited:?} after the alarm"
    );
    assert_eq!(mock.resets(), 0, "the early reset was thrown away");
    g.send(b"?");
    assert_eq!(
        g.quiet(Duration::from_millis(300)),
        Vec::<String>::new(),
        "locked: no status, no banner"
    );
    assert_eq!(mock.state(), "Alarm");
    g.send(&[0x18]);
    let after = g.until(|l| l.starts_with("[MSG:'$H'"));
    assert_eq!(mock.resets(), 1);
    assert!(
        after.contains(&"Grbl 1.1h ['$' for help]".to_string()),
        "{after:?}"
    );
    assert!(
        g.report().starts_with("<Alarm|"),
        "answers again, still in alarm"
    );
}

#[test]
fn a_soft_limit_alarm_locks_out_resets_for_500_ms_then_waits_for_a_new_one() {
    limit_alarm_lock_out(2);
}

#[test]
fn a_hard_limit_alarm_locks_out_resets_for_500_ms_then_waits_for_a_new_one() {
    limit_alarm_lock_out(1);
}

#[test]
fn other_alarms_answer_after_their_500_ms_and_keep_a_reset_sent_meanwhile() {
    let cfg = MockConfig {
        faults: foldmold_drivers::mock::grbl::Faults {
            alarm_at_line: Some((1, 9)),
            ..Default::default()
        },
        ..instant()
    };
    let (mock, mut g) = Raw::start(cfg);
    g.send(b"G1 X20 F600\n");
    assert_eq!(g.until(|l| l.starts_with("ALARM:")), vec!["ok", "ALARM:9"]);
    g.send(b"?");
    g.send(&[0x18]);
    let rest = g.until(|l| l.starts_with("Grbl "));
    assert!(rest[0].starts_with("<Alarm|"), "{rest:?}");
    assert_eq!(mock.resets(), 1);
}
