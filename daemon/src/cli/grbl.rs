//! `foldmold cut --device grbl:PORT[@BAUD]`: stream a job to a GRBL laser, or write the program it would stream.

use anyhow::Context;
use foldmold_drivers::grbl::gcode::{self, GcodeOptions};
use foldmold_drivers::grbl::response::{parse_line, GrblSettings, Response};
use foldmold_drivers::grbl::{GrblCutter, GrblOptions, GrblProgress, Motion};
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

/// Connects to the GRBL laser at `port`; `enable_laser_mode` lets the driver write `$32=1` when it is off.
fn connect(
    port: &str,
    baud: u32,
    enable_laser_mode: bool,
) -> anyhow::Result<GrblCutter<SerialLink>> {
    let link = SerialLink::open(
        port,
        &SerialConfig {
            baud,
            ..SerialConfig::default()
        },
    )?;
    let options = GrblOptions {
        id: format!("grbl:{port}"),
        allow_enable_laser_mode: enable_laser_mode,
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
    let mut cutter = connect(port, baud, false)?;
    cutter
        .frame(job, power_pct, speed)
        .with_context(|| format!("framing on grbl:{port}"))?;
    eprintln!("framed the job's box");
    Ok(())
}

/// Reads a saved `$$` dump (what the machine answers to `$$`, one `$n=value` a line; other lines are ignored).
pub fn read_settings_dump(path: &Path) -> anyhow::Result<GrblSettings> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the GRBL settings {}", path.display()))?;
    let mut settings = GrblSettings::default();
    for (i, line) in text.lines().enumerate() {
        if let Response::Setting(n, v) = parse_line(line) {
            if !settings.apply(n, &v) {
                anyhow::bail!(
                    "{} line {}: ${n}={v} is not a number; save the machine's answer to `$$` as it is",
                    path.display(),
                    i + 1
                );
            }
        }
    }
    if settings.0.is_empty() {
        anyhow::bail!(
            "{} has no `$n=value` lines: save what the machine answers to `$$` (e.g. from a terminal) into it",
            path.display()
        );
    }
    Ok(settings)
}

/// Writes the G-code `job` would stream to `out`, without a device, for a machine with `$30 = s_max`, a bed of
/// `bed_mm` (width × height; no bed check when `None`) and `motion` for the time estimate.
pub fn dry_run_grbl(
    job: &CutJob,
    out: &Path,
    s_max: f64,
    bed_mm: Option<[f64; 2]>,
    motion: &Motion,
) -> anyhow::Result<()> {
    let options = GcodeOptions {
        s_max,
        motion: motion.clone(),
        ..GcodeOptions::default()
    };
    let program = gcode::dry_run(job, &options, bed_mm)?;
    std::fs::write(out, program.text())
        .with_context(|| format!("cannot write {}", out.display()))?;
    let size = program.size_mm();
    eprintln!(
        "wrote {} ({} lines, {} strokes, {} × {} mm, about {:.0} s of motion with acceleration, S max {})",
        out.display(),
        program.lines.len(),
        program.strokes,
        gcode::num(size[0]),
        gcode::num(size[1]),
        program.estimate_s(),
        gcode::num(s_max)
    );
    Ok(())
}

/// One sheet of a laser job: the page (0-based) and its job.
pub struct Sheet {
    /// The page, 0-based.
    pub page: usize,
    /// What to cut on it.
    pub job: CutJob,
}

/// Cuts the sheets one at a time on the GRBL laser at `port` (`baud` 8N1), showing a progress bar. Before every
/// sheet but the first, `next_sheet(page, pages)` must say the next sheet is on the bed (a prompt; an error
/// stops there, before anything of that sheet is sent). The machine's own `$30` and travel are used, and
/// `bed_mm`, when given, is checked as well.
pub fn cut_grbl_sheets(
    sheets: &[Sheet],
    pages: usize,
    port: &str,
    baud: u32,
    bed_mm: Option<[f64; 2]>,
    enable_laser_mode: bool,
    next_sheet: &mut dyn FnMut(usize, usize) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    if let Some(bed) = bed_mm {
        for sheet in sheets {
            // The machine's $30 is not known yet; the layout does not depend on it.
            let program = gcode::program(&sheet.job, &GcodeOptions::default())?;
            gcode::check_bed(&program, bed)
                .with_context(|| format!("sheet {} of {pages}", sheet.page + 1))?;
        }
    }
    let mut cutter = connect(port, baud, enable_laser_mode)?;
    for (n, sheet) in sheets.iter().enumerate() {
        if n > 0 {
            next_sheet(sheet.page, pages)?;
        }
        cut_one(&mut cutter, &sheet.job, port)
            .with_context(|| format!("sheet {} of {pages}", sheet.page + 1))?;
        eprintln!("sheet {} of {pages} done", sheet.page + 1);
    }
    Ok(())
}

/// Cuts `job` on the GRBL laser at `port`, or with `dry_run_output` writes its G-code (see [`dry_run_grbl`]).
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
        return dry_run_grbl(job, out, s_max, bed_mm, &Motion::default());
    }
    let sheets = [Sheet {
        page: job.plan.page,
        job: job.clone(),
    }];
    cut_grbl_sheets(&sheets, 1, port, baud, bed_mm, false, &mut |_, _| Ok(()))
}

fn cut_one(cutter: &mut GrblCutter<SerialLink>, job: &CutJob, port: &str) -> anyhow::Result<()> {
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
