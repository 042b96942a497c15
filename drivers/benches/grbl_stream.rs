//! Streaming throughput to the mock GRBL over a pseudo-terminal: character counting vs send-and-wait, with an
//! acknowledgement delay of 0 and 8 ms. Motion is instant, so the link and the protocol are what is measured.
//!
//! `cargo bench -p foldmold-drivers --bench grbl_stream` prints a Markdown table (lines per second, from the
//! first line sent to the last `ok`).

use foldmold_core::pattern::PathKind;
use foldmold_core::plan::{Pass, Plan, Stroke};
use foldmold_drivers::grbl::{GrblCutter, GrblOptions, StreamMode};
use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutJob, ToolSettings};
use std::time::{Duration, Instant};

fn job(segments: usize) -> CutJob {
    let pts = (0..=segments)
        .map(|i| {
            [
                10.0 + (i % 200) as f64 * 0.5,
                10.0 + (i / 200) as f64 + (i % 2) as f64,
            ]
        })
        .collect();
    let plan = Plan {
        page: 0,
        sheet_mm: [200.0, 200.0],
        passes: vec![Pass {
            kind: PathKind::Cut,
            strokes: vec![Stroke {
                points: pts,
                piece: None,
            }],
        }],
    };
    let t = ToolSettings {
        holder: 1,
        speed: 3000.0,
        force: None,
        depth: None,
        power_pct: Some(60.0),
        passes: 1,
        air_assist: false,
    };
    CutJob {
        plan,
        draw: t.clone(),
        score: t.clone(),
        cut: t,
    }
}

fn measure(mode: StreamMode, delay_ms: u64, segments: usize) -> (usize, f64, usize) {
    let cfg = MockConfig {
        motion_speedup: f64::INFINITY,
        ack_delay: Duration::from_millis(delay_ms),
        ..MockConfig::default()
    };
    let mock = MockGrbl::pty(cfg).expect("pty");
    let link = SerialLink::open(
        mock.port_name().expect("pty name"),
        &SerialConfig::default(),
    )
    .expect("open");
    let opts = GrblOptions {
        stream: mode,
        poll_interval: Duration::from_millis(250),
        ..GrblOptions::default()
    };
    let mut cutter = GrblCutter::connect(link, opts).expect("connect");
    let job = job(segments);
    let mut first: Option<Instant> = None;
    let mut last: Option<(Instant, usize)> = None;
    cutter
        .run_with(&job, &CutControl::new(), &mut |p| {
            first.get_or_insert_with(Instant::now);
            if p.lines_acked == p.lines_total && last.is_none() {
                last = Some((Instant::now(), p.lines_total));
            }
        })
        .expect("job");
    let (end, lines) = last.expect("all acknowledged");
    let secs = end.duration_since(first.expect("started")).as_secs_f64();
    assert_eq!(mock.overrun_bytes(), 0);
    (lines, secs, mock.max_rx_used())
}

fn main() {
    // `cargo test` runs benches with --bench absent; only measure when asked to.
    if std::env::args().any(|a| a == "--list" || a == "--test") {
        return;
    }
    println!("| protocol | ack delay | lines | seconds | lines/s | max RX bytes used |");
    println!("|---|---|---|---|---|---|");
    for delay in [0u64, 8] {
        for (name, mode) in [
            ("character counting", StreamMode::CharacterCounting),
            ("send-and-wait", StreamMode::SendAndWait),
        ] {
            let segments = if delay == 0 { 5000 } else { 600 };
            let mut best: Option<(usize, f64, usize)> = None;
            for _ in 0..3 {
                let r = measure(mode, delay, segments);
                if best.is_none_or(|b| r.1 < b.1) {
                    best = Some(r);
                }
            }
            let (lines, secs, rx) = best.expect("ran");
            println!(
                "| {name} | {delay} ms | {lines} | {secs:.3} | {:.0} | {rx} |",
                lines as f64 / secs
            );
        }
    }
}
