//! `foldmold cut --device grbl:PORT[@BAUD]`: stream a job to a GRBL laser, or write the program it would stream.

use anyhow::Context;
use foldmold_drivers::grbl::gcode::{self, GcodeOptions};
use foldmold_drivers::grbl::{GrblCutter, GrblOptions, GrblProgress};
use foldmold_drivers::serial::{SerialConfig, SerialLink};
use foldmold_drivers::{CutControl, CutJob};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::Mutex;

/// The job Ctrl-C stops: the first press cancels it (feed hold, reset, laser off), a second one exits at once.
static RUNNING: Mutex<Option<CutControl>> = Mutex::new(None);

fn install_ctrl_c() {
    static INSTALLED: std::sync::Once = std::sync::Once::new();
    INSTALLED.call_once(|| {
        let result = ctrlc::set_handler(|| {
            let current = RUNNING.lock().ok().and_then(|mut r| r.take());
            match current {
                Some(control) => {
                    eprintln!(
                        "\nstopping: feed hold, reset, laser off (Ctrl-C again to quit at once)"
                    );
                    control.cancel();
                }
                None => std::process::exit(130),
            }
        });
        if let Err(e) = result {
            eprintln!("warning: Ctrl-C will not stop the laser cleanly: {e}");
        }
    });
}

/// Connects to the GRBL laser at `port`.
fn connect(port: &str, baud: u32) -> anyhow::Result<GrblCutter<SerialLink>> {
    let link = SerialLink::open(
        port,
        &SerialConfig {
            baud,
            ..SerialConfig::default()
        },
    )?;
    let options = GrblOptions {
        id: format!("grbl:{port}"),
        ..GrblOptions::default()
    };
    let cutter =
        GrblCutter::connect(link, options).with_context(|| format!("connecting to grbl:{port}"))?;
    let m = cutter.machine();
    eprintln!(
        "GRBL {} on {port}: bed {}, S max {}, laser mode {}",
        m.version,
        m.settings.travel_xy().map_or("unknown".into(), |t| format!(
            "{} × {} mm",
            gcode::num(t[0]),
            gcode::num(t[1])
        )),
        m.settings.s_max().map_or("unknown".into(), gcode::num),
        match m.settings.laser_mode() {
            Some(true) => "on",
            Some(false) => "off",
            None => "unknown",
        }
    );
    Ok(cutter)
}

/// Traces the box around `job`'s strokes on the laser at `port` at `speed` mm/min, with the laser off, or at
/// `power_pct` (at most 5 %) so the box shows on the material.
#[cfg_attr(not(test), allow(dead_code))]
pub fn frame_grbl(
    job: &CutJob,
    port: &str,
    baud: u32,
    power_pct: Option<f64>,
    speed: f64,
) -> anyhow::Result<()> {
    let mut cutter = connect(port, baud)?;
    cutter
        .frame(job, power_pct, speed)
        .with_context(|| format!("framing on grbl:{port}"))?;
    eprintln!("framed the job's box");
    Ok(())
}

/// Cuts `job` on the GRBL laser at `port` (`baud` 8N1), showing a progress bar; or, with `dry_run_output`,
/// writes the G-code it would stream to that file without a device, for a machine with `$30 = s_max` and a
/// bed of `bed_mm` (width × height; no bed check when `None`). On a device, the machine's own `$30` and travel
/// are used, and `bed_mm`, when given, is checked as well.
// Wired into `foldmold cut` by the lead; until then only the tests call it.
#[cfg_attr(not(test), allow(dead_code))]
pub fn cut_grbl(
    job: &CutJob,
    port: &str,
    baud: u32,
    dry_run_output: Option<&Path>,
    s_max: f64,
    bed_mm: Option<[f64; 2]>,
) -> anyhow::Result<()> {
    if let Some(out) = dry_run_output {
        let options = GcodeOptions {
            s_max,
            ..GcodeOptions::default()
        };
        let program = gcode::dry_run(job, &options, bed_mm)?;
        std::fs::write(out, program.text())
            .with_context(|| format!("cannot write {}", out.display()))?;
        let size = program.size_mm();
        eprintln!(
            "wrote {} ({} lines, {} strokes, {} × {} mm, about {:.0} s of motion, S max {})",
            out.display(),
            program.lines.len(),
            program.strokes,
            gcode::num(size[0]),
            gcode::num(size[1]),
            program.estimate_s(),
            gcode::num(s_max)
        );
        return Ok(());
    }
    if let Some(bed) = bed_mm {
        // The machine's $30 is not known yet; the layout does not depend on it.
        let program = gcode::program(job, &GcodeOptions::default())?;
        gcode::check_bed(&program, bed)?;
    }
    let mut cutter = connect(port, baud)?;
    let bar = ProgressBar::new(1);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} lines  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let control = CutControl::new();
    install_ctrl_c();
    if let Ok(mut r) = RUNNING.lock() {
        *r = Some(control.clone());
    }
    let result = cutter.run_with(job, &control, &mut |p: &GrblProgress| {
        bar.set_length(p.lines_total as u64);
        bar.set_position(p.lines_acked as u64);
        bar.set_message(progress_message(p));
    });
    if let Ok(mut r) = RUNNING.lock() {
        *r = None;
    }
    match result {
        Ok(report) => {
            bar.finish_with_message(format!(
                "done: {} strokes, {} bytes in {:.1} s",
                report.strokes, report.bytes_sent, report.seconds
            ));
            Ok(())
        }
        Err(e) => {
            bar.abandon();
            Err(e).with_context(|| format!("cutting on grbl:{port}"))
        }
    }
}

/// Reads a `--device` value `grbl:PORT[@BAUD]` (the `grbl:` prefix is optional): the port and the baud rate,
/// 115200 when none is given.
#[cfg_attr(not(test), allow(dead_code))]
pub fn parse_grbl_device(spec: &str) -> anyhow::Result<(String, u32)> {
    let rest = spec.strip_prefix("grbl:").unwrap_or(spec);
    let (port, baud) = match rest.rsplit_once('@') {
        Some((port, baud)) => {
            let baud: u32 = baud.parse().ok().filter(|b| *b > 0).ok_or_else(|| {
                anyhow::anyhow!("{spec:?}: the baud rate after `@` must be a positive number, e.g. grbl:/dev/ttyUSB0@115200")
            })?;
            (port, baud)
        }
        None => (rest, 115_200),
    };
    if port.is_empty() {
        anyhow::bail!("{spec:?} names no serial port: use grbl:PORT[@BAUD], e.g. grbl:/dev/ttyUSB0 or grbl:COM3@115200");
    }
    Ok((port.to_string(), baud))
}

fn progress_message(p: &GrblProgress) -> String {
    let state = p.state.map_or("?".to_string(), |s| s.as_text());
    let pos = p.work_position.map_or(String::new(), |w| {
        format!(" at {}, {}", gcode::num(w[0]), gcode::num(w[1]))
    });
    format!(
        "{state}{pos}  strokes {}/{}  ~{:.0} s left",
        p.progress.strokes_done, p.progress.strokes_total, p.progress.seconds_left
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use foldmold_core::pattern::PathKind;
    use foldmold_core::plan::{Pass, Plan, Stroke};
    use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl};
    use foldmold_drivers::ToolSettings;

    fn job() -> CutJob {
        let t = |p: f64| ToolSettings {
            holder: 1,
            speed: 1000.0,
            force: None,
            depth: None,
            power_pct: Some(p),
            passes: 1,
            air_assist: false,
        };
        let plan = Plan {
            page: 0,
            sheet_mm: [100.0, 50.0],
            passes: vec![
                Pass {
                    kind: PathKind::Score,
                    strokes: vec![Stroke {
                        points: vec![[10.0, 5.0], [10.0, 45.0]],
                        piece: None,
                    }],
                },
                Pass {
                    kind: PathKind::Cut,
                    strokes: vec![Stroke {
                        points: vec![
                            [5.0, 5.0],
                            [95.0, 5.0],
                            [95.0, 45.0],
                            [5.0, 45.0],
                            [5.0, 5.0],
                        ],
                        piece: None,
                    }],
                },
            ],
        };
        CutJob {
            plan,
            draw: t(5.0),
            score: t(20.0),
            cut: t(80.0),
        }
    }

    #[test]
    fn dry_run_writes_the_program_for_the_given_s_max() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("job.gcode");
        cut_grbl(&job(), "unused", 115_200, Some(&out), 255.0, None).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.starts_with("G21 G90 G94\nM5 S0\nM4 S0\n"), "{text}");
        assert!(text.contains("G1 X10 Y5 F1000 S51\n"), "{text}");
        assert!(text.contains("F1000 S204\n"), "{text}");
        assert!(text.ends_with("S0\nM5\nG0 X0 Y0 S0\n"), "{text}");
    }

    #[test]
    fn dry_run_refuses_a_bed_too_small() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("job.gcode");
        let e = cut_grbl(
            &job(),
            "unused",
            115_200,
            Some(&out),
            1000.0,
            Some([80.0, 80.0]),
        )
        .unwrap_err();
        assert!(e.to_string().contains("80 × 80"), "{e:#}");
        assert!(!out.exists());
    }

    #[test]
    fn streams_to_a_serial_port() {
        let mock = MockGrbl::pty(MockConfig {
            motion_speedup: 500.0,
            ..MockConfig::default()
        })
        .unwrap();
        cut_grbl(
            &job(),
            mock.port_name().unwrap(),
            115_200,
            None,
            1000.0,
            None,
        )
        .unwrap();
        let burns = mock.burn_paths();
        assert_eq!(
            burns.iter().map(|b| b.s).collect::<Vec<_>>(),
            vec![200.0, 800.0]
        );
    }

    #[test]
    fn device_specs_give_port_and_baud() {
        assert_eq!(
            parse_grbl_device("grbl:/dev/ttyUSB0").unwrap(),
            ("/dev/ttyUSB0".into(), 115_200)
        );
        assert_eq!(
            parse_grbl_device("grbl:COM3@9600").unwrap(),
            ("COM3".into(), 9600)
        );
        assert!(parse_grbl_device("grbl:/dev/ttyACM0@fast")
            .unwrap_err()
            .to_string()
            .contains("baud"));
        assert!(parse_grbl_device("grbl:")
            .unwrap_err()
            .to_string()
            .contains("no serial port"));
    }

    #[test]
    fn frame_traces_the_box_without_burning() {
        let mock = MockGrbl::pty(MockConfig {
            motion_speedup: 500.0,
            ..MockConfig::default()
        })
        .unwrap();
        frame_grbl(&job(), mock.port_name().unwrap(), 115_200, None, 3000.0).unwrap();
        assert!(mock.burns().is_empty());
        assert!(
            mock.gcode_lines().contains(&"G1X95Y5F3000S0".to_string()),
            "{:?}",
            mock.gcode_lines()
        );
    }

    #[test]
    fn a_missing_port_is_a_clear_error() {
        let e = cut_grbl(
            &job(),
            "/dev/does-not-exist-grbl",
            115_200,
            None,
            1000.0,
            None,
        )
        .unwrap_err();
        assert!(
            format!("{e:#}").contains("/dev/does-not-exist-grbl"),
            "{e:#}"
        );
    }
}
