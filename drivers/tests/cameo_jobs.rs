//! Whole jobs on the strict mock Cameo: what it cuts equals the plan, in range for the model, faults end cleanly.

use foldmold_core::pattern::{MaterialInfo, MeshInfo, Path, PathKind, Pattern, SheetInfo, SCHEMA};
use foldmold_core::plan::{KindPlan, Plan, PlanOptions};
use foldmold_drivers::gpgl::{self, model, GpglCutter, GpglOptions, Opener};
use foldmold_drivers::mock::{MockCameo, MockConfig, MockCut, MockUsbDevice};
use foldmold_drivers::usb::UsbLink;
use foldmold_drivers::{CutControl, CutError, CutJob, Cutter, LinkError, Progress, ToolSettings};
use std::time::Duration;

fn pattern(width: f64, height: f64, paths: Vec<Path>) -> Pattern {
    Pattern {
        schema: SCHEMA.into(),
        units: "mm".into(),
        mesh: MeshInfo {
            file: "hand".into(),
            vertices: 0,
            faces: 0,
            scale: 1.0,
            offset: 0.0,
            simplified_from: None,
            deviation: None,
        },
        sheet: SheetInfo {
            name: "custom".into(),
            width,
            height,
            margin: 5.0,
        },
        material: MaterialInfo {
            name: "card".into(),
            thickness: 0.3,
        },
        pages: 1,
        pieces: vec![],
        paths,
        warnings: vec![],
    }
}

fn closed(kind: PathKind, piece: &str, pts: Vec<[f64; 2]>) -> Path {
    Path {
        page: 0,
        kind,
        piece: Some(piece.into()),
        closed: true,
        points: pts,
    }
}

fn square(piece: &str, x: f64, y: f64, s: f64) -> Path {
    closed(
        PathKind::Cut,
        piece,
        vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s]],
    )
}

fn score(piece: &str, a: [f64; 2], b: [f64; 2]) -> Path {
    Path {
        page: 0,
        kind: PathKind::Score,
        piece: Some(piece.into()),
        closed: false,
        points: vec![a, b],
    }
}

/// Three squares, two with holes (a square slot and a triangle), score lines across two of them.
fn squares_with_holes(scale: f64) -> Pattern {
    let s = |v: f64| v * scale;
    pattern(
        s(200.0),
        s(280.0),
        vec![
            square("A", s(20.0), s(20.0), s(60.0)),
            square("B", s(110.0), s(20.0), s(60.0)),
            score("A", [s(50.0), s(20.0)], [s(50.0), s(80.0)]),
            square("A", s(30.0), s(30.0), s(10.0)),
            closed(
                PathKind::Cut,
                "B",
                vec![
                    [s(120.0), s(60.0)],
                    [s(160.0), s(60.0)],
                    [s(140.0), s(33.5)],
                ],
            ),
            square("C", s(40.0), s(150.0), s(100.0)),
            score("C", [s(40.0), s(200.0)], [s(140.0), s(200.0)]),
            score("B", [s(110.0), s(72.25)], [s(170.0), s(72.25)]),
        ],
    )
}

fn circle(kind: PathKind, piece: &str, c: [f64; 2], r: f64, n: usize) -> Path {
    let pts = (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect();
    closed(kind, piece, pts)
}

/// A longer job (about 12 KB): six discs of 72 vertices, each with a round hole and a score line.
fn discs() -> Pattern {
    let mut paths = Vec::new();
    for i in 0..6 {
        let c = [60.0 + 90.0 * (i % 3) as f64, 60.0 + 100.0 * (i / 3) as f64];
        let piece = format!("D{i}");
        paths.push(circle(PathKind::Cut, &piece, c, 35.0, 72));
        paths.push(circle(PathKind::Cut, &piece, [c[0] + 10.0, c[1]], 8.0, 36));
        paths.push(score(
            &piece,
            [c[0] - 30.0, c[1] - 10.0],
            [c[0] + 30.0, c[1] - 10.0],
        ));
    }
    pattern(300.0, 300.0, paths)
}

fn tool(speed: f64, force: u32) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed,
        force: Some(force),
        depth: None,
        power_pct: None,
        passes: 1,
        air_assist: false,
    }
}

fn job_for(p: &Pattern, score_force: u32, cut_force: u32) -> CutJob {
    let plan = Plan::build(p, 0, &PlanOptions::default());
    CutJob {
        plan,
        draw: tool(5.0, 10),
        score: tool(3.0, score_force),
        cut: tool(5.0, cut_force),
    }
}

fn fast() -> GpglOptions {
    GpglOptions {
        poll_interval: Duration::from_millis(2),
        write_timeout: Duration::from_secs(5),
        status_timeout: Duration::from_secs(1),
        query_timeout: Duration::from_millis(200),
        idle_timeout: Duration::from_secs(20),
        chunk_bytes: 1024,
    }
}

fn opener(mock: &MockCameo) -> Opener<UsbLink<MockUsbDevice>> {
    let m = mock.clone();
    Box::new(move || Ok((m.connect()?, Some(m.model()))))
}

fn cutter(mock: &MockCameo) -> GpglCutter<UsbLink<MockUsbDevice>> {
    let c = mock.cutter(fast());
    assert_eq!(c.info().id, "cameo:MOCK0001");
    c
}

fn mock(name: &str, config: MockConfig) -> MockCameo {
    MockCameo::new(model::by_name(name).unwrap(), config)
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The mock's cuts equal the plan's strokes, point by point, within 0.05 mm.
fn assert_cuts_match_plan(cuts: &[MockCut], job: &CutJob) {
    let strokes: Vec<_> = job.plan.strokes().collect();
    assert_eq!(
        cuts.len(),
        strokes.len(),
        "one pen-down polyline per stroke"
    );
    for (i, (cut, (kind, stroke))) in cuts.iter().zip(&strokes).enumerate() {
        assert_eq!(
            cut.points.len(),
            stroke.points.len(),
            "stroke {i} ({kind:?}) point count"
        );
        for (a, b) in cut.points.iter().zip(&stroke.points) {
            assert!(
                dist(*a, *b) <= 0.05,
                "stroke {i}: cut {a:?} vs planned {b:?}"
            );
        }
        let s = job.settings(*kind);
        assert_eq!(
            (cut.speed, cut.force, cut.holder),
            (s.speed as u32, s.force.unwrap(), s.holder),
            "stroke {i} settings"
        );
    }
}

/// Every numeric parameter the mock received is within the model's ranges (the mock rejects others, and a
/// rejection fails the job, so a clean run with no violations proves it; this restates the main ones).
fn assert_in_range(mock: &MockCameo) {
    assert_eq!(mock.violations(), vec![]);
    let m = mock.model();
    for c in mock.received() {
        let num = |prefix: &str| {
            c.strip_prefix(prefix)
                .and_then(|r| r.split(',').next())
                .and_then(|v| v.parse::<u32>().ok())
        };
        if let Some(s) = num("!") {
            assert!((1..=m.max_speed).contains(&s), "{c}");
        }
        if let Some(f) = num("FX") {
            assert!((1..=m.max_force).contains(&f), "{c}");
        }
        if m.holders == 1 {
            assert!(!c.starts_with('J'), "{c}: no J on {}", m.name);
        }
    }
}

fn run_whole_job(model_name: &str, scale: f64) {
    let mock = mock(model_name, MockConfig::default());
    let p = squares_with_holes(scale);
    let job = job_for(&p, 7, 21);
    let mut reports: Vec<Progress> = Vec::new();
    let report = cutter(&mock)
        .run(&job, &CutControl::new(), &mut |p| reports.push(p.clone()))
        .unwrap();
    assert_eq!(report.strokes, job.plan.stroke_count());
    let cuts = mock.cuts();
    assert_cuts_match_plan(&cuts, &job);
    // Scores (force 7) all come before the first cut (force 21).
    let first_cut = cuts.iter().position(|c| c.force == 21).unwrap();
    assert!(
        cuts[..first_cut].iter().all(|c| c.force == 7)
            && cuts[first_cut..].iter().all(|c| c.force == 21)
    );
    assert_eq!(cuts[..first_cut].len(), 3);
    assert_in_range(&mock);
    // Parked at the origin and idle; the end sequence was sent last.
    assert_eq!(mock.position_mm(), [0.0, 0.0]);
    assert!(mock.is_idle());
    let rx = mock.received();
    let rx: Vec<&str> = rx
        .iter()
        .map(String::as_str)
        .filter(|r| !r.starts_with("ESC"))
        .collect();
    let tail = &rx[rx.len() - 6..];
    let end_j = if model::by_name(model_name).unwrap().holders == 2 {
        vec!["J0"]
    } else {
        vec![]
    };
    let mut expect = vec!["L0", "\\0,0", "M0,0"];
    expect.extend(end_j);
    expect.extend(["FN0", "TB50,0"]);
    assert_eq!(&tail[tail.len() - expect.len()..], expect.as_slice());
    let last = reports.last().unwrap();
    assert_eq!(
        (last.fraction, last.strokes_done, last.paused),
        (1.0, job.plan.stroke_count(), false)
    );
}

#[test]
fn cameo3_cuts_exactly_the_plan() {
    run_whole_job("cameo3", 1.0);
}

#[test]
fn cameo4_cuts_exactly_the_plan() {
    run_whole_job("cameo4", 1.0);
}

#[test]
fn portrait3_cuts_exactly_the_plan() {
    run_whole_job("portrait3", 0.7);
}

#[test]
fn holes_are_cut_before_their_outline_on_the_machine() {
    let mock = mock("cameo4", MockConfig::default());
    let p = squares_with_holes(1.0);
    let job = job_for(&p, 7, 21);
    cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    let cuts: Vec<MockCut> = mock.cuts().into_iter().filter(|c| c.force == 21).collect();
    let starts_in = |c: &MockCut, x0: f64, x1: f64, y0: f64, y1: f64| {
        c.points
            .iter()
            .all(|p| p[0] >= x0 - 0.6 && p[0] <= x1 + 0.6 && p[1] >= y0 - 0.6 && p[1] <= y1 + 0.6)
    };
    let hole_a = cuts
        .iter()
        .position(|c| starts_in(c, 30.0, 40.0, 30.0, 40.0))
        .unwrap();
    let outline_a = cuts
        .iter()
        .position(|c| starts_in(c, 20.0, 80.0, 20.0, 80.0) && !starts_in(c, 30.0, 40.0, 30.0, 40.0))
        .unwrap();
    assert!(hole_a < outline_a);
}

#[test]
fn no_media_is_a_clear_error_and_nothing_is_sent() {
    let mock = mock("cameo4", MockConfig::default());
    mock.set_media(false);
    let job = job_for(&squares_with_holes(1.0), 7, 21);
    let err = cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(err, CutError::NotReady(ref m) if m.contains("no media")),
        "{err}"
    );
    // Only the status query and FG went out: no setup, no data.
    assert_eq!(
        mock.received(),
        vec!["ESC 0x05".to_string(), "FG".to_string()]
    );
    assert!(mock.cuts().is_empty());
    assert_eq!(mock.violations(), vec![]);
}

#[test]
fn settings_out_of_range_fail_before_anything_is_sent() {
    let mock = mock("cameo3", MockConfig::default());
    let mut job = job_for(&squares_with_holes(1.0), 7, 21);
    job.cut.speed = 30.0; // fine on a Cameo 4, not on a Cameo 3
    let err = cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid setting: cut.speed = 30 is outside the Silhouette Cameo 3's range: use a whole number 1–10"
    );
    assert!(mock.received().is_empty());
    let mut job = job_for(&squares_with_holes(1.0), 7, 21);
    job.score.force = Some(34);
    let err = cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(err.to_string().contains("score.force = 34"), "{err}");
    // A sheet wider than the Portrait 3 cuts.
    let p3 = self::mock("portrait3", MockConfig::default());
    let err = cutter(&p3)
        .run(
            &job_for(&squares_with_holes(1.2), 7, 21),
            &CutControl::new(),
            &mut |_| {},
        )
        .unwrap_err();
    assert!(
        matches!(err, CutError::TooLarge(ref m) if m.contains("240 mm wide")),
        "{err}"
    );
    assert!(mock.received().is_empty() && p3.received().is_empty());
}

#[test]
fn pause_stops_sending_reports_paused_and_resumes() {
    // A long job (many strokes, small buffer) so that a pause lands mid-job.
    let mock = mock(
        "cameo4",
        MockConfig {
            buffer_bytes: 2048,
            time_scale: 200.0,
            ..MockConfig::default()
        },
    );
    let p = squares_with_holes(1.0);
    let mut job = job_for(&p, 7, 21);
    job.plan = Plan::build(
        &p,
        0,
        &PlanOptions {
            cut: KindPlan {
                passes: 8,
                overcut_mm: 0.5,
            },
            ..PlanOptions::default()
        },
    );
    let control = CutControl::new();
    let c = control.clone();
    let m = mock.clone();
    let mut paused_reports = 0;
    let mut received_at_pause = None;
    let mut resumed = false;
    let result = cutter(&mock).run(&job, &control, &mut |p| {
        if p.strokes_done >= 2 && received_at_pause.is_none() {
            c.pause();
            received_at_pause = Some(usize::MAX);
        }
        if p.paused {
            paused_reports += 1;
            let n = m
                .received()
                .iter()
                .filter(|r| !r.starts_with("ESC"))
                .count();
            match received_at_pause {
                Some(usize::MAX) => received_at_pause = Some(n),
                Some(before) if paused_reports == 5 => {
                    // Nothing but status polls went out while paused.
                    assert_eq!(n, before);
                    c.resume();
                    resumed = true;
                }
                _ => {}
            }
        }
    });
    assert!(result.is_ok(), "{result:?}");
    assert!(resumed && paused_reports >= 5);
    assert_cuts_match_plan(&mock.cuts(), &job);
    assert_eq!(mock.violations(), vec![]);
}

#[test]
fn a_pause_on_the_panel_holds_the_job_and_shows_as_paused() {
    let mock = mock(
        "cameo3",
        MockConfig {
            time_scale: 100.0,
            buffer_bytes: 1024,
            ..MockConfig::default()
        },
    );
    let p = squares_with_holes(1.0);
    let job = job_for(&p, 7, 21);
    let m = mock.clone();
    let mut seen_paused = 0;
    let mut pressed = false;
    let result = cutter(&mock).run(&job, &CutControl::new(), &mut |p| {
        if p.strokes_done >= 1 && !pressed {
            m.set_panel_paused(true);
            pressed = true;
        }
        if p.paused {
            seen_paused += 1;
            if seen_paused == 3 {
                m.set_panel_paused(false);
            }
        }
    });
    assert!(result.is_ok(), "{result:?}");
    assert!(seen_paused >= 3);
    assert!(mock.statuses().contains(&b'3'));
    assert_cuts_match_plan(&mock.cuts(), &job);
}

#[test]
fn cancel_leaves_the_machine_idle_and_parked() {
    let mock = mock(
        "cameo4",
        MockConfig {
            buffer_bytes: 1024,
            time_scale: 200.0,
            ..MockConfig::default()
        },
    );
    let job = job_for(&discs(), 7, 21);
    let control = CutControl::new();
    let c = control.clone();
    let result = cutter(&mock).run(&job, &control, &mut |p| {
        if p.strokes_done >= 2 {
            c.cancel();
        }
    });
    assert_eq!(result.unwrap_err(), CutError::Cancelled);
    assert!(mock.is_idle());
    assert_eq!(mock.position_mm(), [0.0, 0.0]);
    assert_eq!(mock.violations(), vec![], "the end sequence was sent");
    let cut = mock.cuts().len();
    assert!(
        cut >= 2 && cut < job.plan.stroke_count(),
        "{cut} strokes cut"
    );
    // The next job runs in full.
    mock.clear_records();
    cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    assert_cuts_match_plan(&mock.cuts(), &job);
}

#[test]
fn unplugging_mid_job_fails_cleanly_and_the_next_job_runs() {
    let mock = mock("cameo3", MockConfig::default());
    let job = job_for(&discs(), 7, 21);
    let mut cutter = cutter(&mock);
    mock.unplug_after(5000);
    let err = cutter
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(err, CutError::Link(LinkError::Disconnected(_))),
        "{err}"
    );
    assert!(!mock.is_plugged());
    // While unplugged, a job fails at once with the same clear error.
    let err = cutter
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(err, CutError::Link(LinkError::Disconnected(_))),
        "{err}"
    );
    mock.replug();
    mock.clear_records();
    cutter.run(&job, &CutControl::new(), &mut |_| {}).unwrap();
    assert_cuts_match_plan(&mock.cuts(), &job);
    assert_eq!(mock.violations(), vec![]);
}

#[test]
fn a_full_buffer_stalls_writes_without_breaking_the_job() {
    // A 256-byte buffer and a slow machine: most chunk writes have to wait for room.
    let mock = mock(
        "cameo4",
        MockConfig {
            buffer_bytes: 256,
            time_scale: 2000.0,
            ..MockConfig::default()
        },
    );
    let job = job_for(&discs(), 7, 21);
    cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    assert!(mock.stalls() > 3, "{} stalls", mock.stalls());
    assert!(mock.max_buffered() <= 256);
    assert_cuts_match_plan(&mock.cuts(), &job);
    assert_eq!(mock.violations(), vec![]);
}

#[test]
fn a_machine_that_stops_taking_data_times_out_with_a_clear_error() {
    let mock = mock(
        "cameo4",
        MockConfig {
            buffer_bytes: 256,
            time_scale: 400.0,
            ..MockConfig::default()
        },
    );
    let job = job_for(&discs(), 7, 21);
    let m = mock.clone();
    let mut jammed = false;
    let options = GpglOptions {
        write_timeout: Duration::from_millis(200),
        ..fast()
    };
    let mut c = GpglCutter::new("cameo:MOCK0001", mock.model(), opener(&mock), options);
    let err = c
        .run(&job, &CutControl::new(), &mut |p| {
            if p.strokes_done >= 1 && !jammed {
                // Jammed: still "busy", but it works off nothing, so the full buffer takes no more data.
                m.set_time_scale(0.0);
                jammed = true;
            }
        })
        .unwrap_err();
    assert!(
        matches!(err, CutError::Device(ref msg) if msg.contains("took no data")),
        "{err}"
    );
}

#[test]
fn a_pause_on_the_panel_can_be_cancelled_from_the_host() {
    let mock = mock(
        "cameo4",
        MockConfig {
            buffer_bytes: 256,
            time_scale: 400.0,
            ..MockConfig::default()
        },
    );
    let job = job_for(&discs(), 7, 21);
    let (m, control) = (mock.clone(), CutControl::new());
    let c = control.clone();
    let mut paused_seen = 0;
    let err = cutter(&mock)
        .run(&job, &control, &mut |p| {
            if p.strokes_done >= 1 && paused_seen == 0 {
                m.set_panel_paused(true);
            }
            if p.paused {
                paused_seen += 1;
                if paused_seen == 3 {
                    // Cancelled while paused; the machine is resumed so it can park.
                    c.cancel();
                    m.set_panel_paused(false);
                }
            }
        })
        .unwrap_err();
    assert_eq!(err, CutError::Cancelled);
    assert_eq!(mock.position_mm(), [0.0, 0.0]);
    assert_eq!(mock.violations(), vec![]);
}

#[test]
fn data_flows_in_chunks_of_at_most_1k_without_waiting_for_idle() {
    // Record what went out per write by wrapping the link.
    struct Spy<L> {
        inner: L,
        writes: std::sync::Arc<std::sync::Mutex<Vec<Vec<u8>>>>,
    }
    impl<L: foldmold_drivers::Link> foldmold_drivers::Link for Spy<L> {
        fn write_all(&mut self, b: &[u8], t: Duration) -> Result<(), LinkError> {
            self.writes.lock().unwrap().push(b.to_vec());
            self.inner.write_all(b, t)
        }
        fn read(&mut self, buf: &mut [u8], t: Duration) -> Result<usize, LinkError> {
            self.inner.read(buf, t)
        }
    }
    let mock = mock(
        "cameo4",
        MockConfig {
            time_scale: 20.0,
            ..MockConfig::default()
        },
    );
    let job = job_for(&discs(), 7, 21);
    let writes = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let (m, w) = (mock.clone(), writes.clone());
    let open: Opener<Spy<UsbLink<MockUsbDevice>>> = Box::new(move || {
        Ok((
            Spy {
                inner: m.connect()?,
                writes: w.clone(),
            },
            Some(m.model()),
        ))
    });
    GpglCutter::new("cameo:MOCK0001", mock.model(), open, fast())
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    let writes = writes.lock().unwrap();
    let data: Vec<&Vec<u8>> = writes.iter().filter(|w| w.len() > 2).collect();
    assert!(data
        .iter()
        .all(|w| w.len() <= 1024 && w.last() == Some(&0x03)));
    let sizes: Vec<usize> = data.iter().map(|w| w.len()).collect();
    assert!(
        data.iter().filter(|w| w.len() > 900).count() >= 3,
        "several full chunks: {sizes:?}"
    );
    // The machine never ran dry between data chunks: only once, at the end of the data, before the end sequence
    // (a driver that waited for idle after every chunk would starve it once per chunk, 7 times here).
    assert!(mock.underruns() <= 2, "{} underruns", mock.underruns());
    assert!(
        mock.statuses().contains(&b'1'),
        "polled while the machine was busy"
    );
    let encoded = gpgl::encode(mock.model(), &job).unwrap();
    let sent: Vec<u8> = writes
        .iter()
        .filter(|w| w.as_slice() != [0x1b, 0x05])
        .flatten()
        .copied()
        .collect();
    assert!(sent.ends_with(&encoded.to_bytes()[encoded.to_bytes().len() - 40..]));
}

#[test]
fn legacy_cameo2_cuts_exactly_the_plan() {
    let mock = mock("cameo2", MockConfig::default());
    let job = job_for(&squares_with_holes(1.0), 7, 21);
    cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    assert_cuts_match_plan(&mock.cuts(), &job);
    assert_in_range(&mock);
    let rx = mock.received();
    assert!(
        rx.contains(&"FW300".to_string())
            && !rx.iter().any(|c| c.starts_with('J') || c.starts_with("TG"))
    );
}

#[test]
fn the_model_comes_from_fg_when_the_product_id_is_unknown() {
    for name in ["cameo3", "portrait3", "cameo4-pro"] {
        let mock = mock(name, MockConfig::default());
        let s = gpgl::Session::start(mock.connect().unwrap(), None, fast()).unwrap();
        assert_eq!(s.model.name, name);
        assert_eq!(
            s.firmware.as_ref().unwrap().version.as_deref(),
            Some("1.60")
        );
    }
    // The product id wins over FG when both are known.
    let mock = mock("cameo4", MockConfig::default());
    let s = gpgl::Session::start(
        mock.connect().unwrap(),
        model::by_name("cameo4-plus"),
        fast(),
    )
    .unwrap();
    assert_eq!(s.model.name, "cameo4-plus");
}

#[test]
fn the_simulated_and_mock_cuts_agree() {
    // The simulator records the same polylines as the mock for the same job.
    let job = job_for(&discs(), 7, 21);
    let mock = mock("cameo4", MockConfig::default());
    cutter(&mock)
        .run(&job, &CutControl::new(), &mut |_| {})
        .unwrap();
    let mut sim = foldmold_drivers::sim::SimCutter::new(f64::INFINITY);
    sim.run(&job, &CutControl::new(), &mut |_| {}).unwrap();
    let simulated = sim.last_cut().unwrap();
    let cuts = mock.cuts();
    assert_eq!(simulated.strokes.len(), cuts.len());
    for (s, c) in simulated.strokes.iter().zip(&cuts) {
        assert!(s
            .points
            .iter()
            .zip(&c.points)
            .all(|(a, b)| dist(*a, *b) <= 0.05));
    }
}
