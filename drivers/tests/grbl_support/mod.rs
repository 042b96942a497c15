//! Hand-built jobs and helpers shared by the GRBL tests.
#![allow(dead_code)]

use foldmold_core::pattern::{PathKind, Point2};
use foldmold_core::plan::{Pass, Plan, Stroke};
use foldmold_drivers::grbl::gcode::{stroke_passes, to_work, GcodeOptions};
use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
use foldmold_drivers::mock::grbl::{BurnPath, MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutJob, ToolSettings};
use std::time::Duration;

pub fn laser(power: f64, speed: f64, passes: u32) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed,
        force: None,
        depth: None,
        power_pct: Some(power),
        passes,
        air_assist: false,
    }
}

/// A closed square ring from its corner, with the start repeated at the end.
pub fn ring(x: f64, y: f64, w: f64, h: f64) -> Vec<Point2> {
    vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h], [x, y]]
}

/// Two pieces: squares with a hole each, a fold score across each, a drawn label mark; cuts with overcut.
pub fn job() -> CutJob {
    let mut outer_a = ring(20.0, 20.0, 60.0, 50.0);
    outer_a.push([20.5, 20.0]); // overcut
    let mut outer_b = ring(100.0, 20.0, 40.0, 40.0);
    outer_b.push([100.5, 20.0]);
    let s = |points: Vec<Point2>, piece: &str| Stroke {
        points,
        piece: Some(piece.into()),
    };
    let plan = Plan {
        page: 0,
        sheet_mm: [200.0, 120.0],
        passes: vec![
            Pass {
                kind: PathKind::Draw,
                strokes: vec![s(vec![[30.0, 60.0], [36.0, 60.0], [36.0, 64.0]], "A")],
            },
            Pass {
                kind: PathKind::Score,
                strokes: vec![
                    s(vec![[50.0, 22.0], [50.0, 68.0]], "A"),
                    s(vec![[102.0, 40.0], [138.0, 40.0]], "B"),
                ],
            },
            Pass {
                kind: PathKind::Cut,
                strokes: vec![
                    s(ring(30.0, 30.0, 10.0, 10.0), "A"),
                    s(outer_a, "A"),
                    s(ring(115.0, 45.0, 8.0, 8.0), "B"),
                    s(outer_b, "B"),
                ],
            },
        ],
    };
    CutJob {
        plan,
        draw: laser(5.0, 3000.0, 1),
        score: laser(25.0, 1500.0, 2),
        cut: laser(90.0, 600.0, 1),
    }
}

/// A job of many short segments (for streaming-heavy tests): a zig-zag of `n` segments.
pub fn zigzag(n: usize) -> CutJob {
    let mut pts = Vec::new();
    for i in 0..=n {
        pts.push([
            10.0 + (i as f64) * 0.5,
            if i % 2 == 0 { 10.0 } else { 12.0 },
        ]);
    }
    let plan = Plan {
        page: 0,
        sheet_mm: [200.0, 120.0],
        passes: vec![Pass {
            kind: PathKind::Cut,
            strokes: vec![Stroke {
                points: pts,
                piece: None,
            }],
        }],
    };
    CutJob {
        plan,
        draw: laser(5.0, 3000.0, 1),
        score: laser(20.0, 3000.0, 1),
        cut: laser(70.0, 3000.0, 1),
    }
}

/// The burns a job must produce, in work coordinates, with their S (for `$30 = s_max`).
pub fn expected_burns(job: &CutJob, s_max: f64) -> Vec<BurnPath> {
    let o = GcodeOptions::default();
    let mut out = Vec::new();
    for (kind, stroke) in job.plan.strokes() {
        let settings = job.settings(kind);
        let pts: Vec<[f64; 2]> = stroke
            .points
            .iter()
            .map(|p| to_work(*p, job.plan.sheet_mm[1], &o))
            .collect();
        let pts = stroke_passes(&pts, settings.passes);
        out.push(BurnPath {
            points: pts,
            s: settings.power_pct.unwrap() / 100.0 * s_max,
        });
    }
    out
}

/// Drops points where a polyline goes straight on (a move split by a hold), keeping reversals.
pub fn simplify(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for p in points {
        if let Some(last) = out.last() {
            if (last[0] - p[0]).abs() < 1e-9 && (last[1] - p[1]).abs() < 1e-9 {
                continue;
            }
        }
        if out.len() >= 2 {
            let a = out[out.len() - 2];
            let b = out[out.len() - 1];
            let (u, v) = ([b[0] - a[0], b[1] - a[1]], [p[0] - b[0], p[1] - b[1]]);
            let cross = u[0] * v[1] - u[1] * v[0];
            let dot = u[0] * v[0] + u[1] * v[1];
            if cross.abs() < 1e-6 && dot > 0.0 {
                out.pop();
            }
        }
        out.push(*p);
    }
    out
}

/// Asserts the recorded burns equal the expected ones within 0.05 mm, with the same S.
pub fn assert_burns_match(actual: &[BurnPath], expected: &[BurnPath]) {
    assert_eq!(
        actual.len(),
        expected.len(),
        "burn paths: got {actual:?}\nwanted {expected:?}"
    );
    for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert!(
            (a.s - e.s).abs() < 1e-6,
            "path {i}: S {} instead of {}",
            a.s,
            e.s
        );
        let (pa, pe) = (simplify(&a.points), simplify(&e.points));
        assert_eq!(pa.len(), pe.len(), "path {i}: {pa:?}\nwanted {pe:?}");
        for (p, q) in pa.iter().zip(&pe) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            assert!(d <= 0.05, "path {i}: point {p:?} is {d} mm from {q:?}");
        }
    }
}

pub fn fast_mock() -> MockConfig {
    MockConfig {
        motion_speedup: 200.0,
        ..MockConfig::default()
    }
}

pub fn options(id: &str) -> GrblOptions {
    GrblOptions {
        id: id.into(),
        banner_wait: Duration::from_millis(400),
        reply_timeout: Duration::from_secs(3),
        poll_interval: Duration::from_millis(40),
        ..GrblOptions::default()
    }
}

/// Opens the mock's pty as a serial port and connects the driver.
pub fn connect_pty(mock: &MockGrbl, options: GrblOptions) -> GrblCutter<SerialLink> {
    let link = SerialLink::open(mock.port_name().unwrap(), &SerialConfig::default()).unwrap();
    GrblCutter::connect(link, options).unwrap()
}
