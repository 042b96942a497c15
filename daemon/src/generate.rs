//! The one place the daemon calls the pattern maker of `foldmold-core`: in a child process (`foldmold
//! __generate`), one per job, mesh check and PNG render, with an address-space and a CPU-time limit and killed
//! at its wall-clock limit, so that no input can take the daemon's memory or its workers.

use crate::limits::{Refusal, WorkLimits};
use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Duration;

/// What a generation process is asked, as one JSON line on its standard input; the mesh's bytes follow.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ChildRequest {
    /// Only check the mesh against the limits (a submission), or make the pattern (a job).
    pub mode: ChildMode,
    /// The mesh file's name (its extension picks the format).
    pub file: String,
    /// The job's settings (JSON).
    pub settings: serde_json::Value,
    /// The bounds of the work.
    pub limits: WorkLimits,
    /// Generate, render: the temporary file to write to (the daemon puts it in place, or removes it).
    pub out: Option<PathBuf>,
    /// Render: what to draw.
    #[serde(default)]
    pub render: Option<RenderAsk>,
}

/// A PNG render of a stored pattern.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RenderAsk {
    /// The pattern file.
    pub pattern: PathBuf,
    /// One page (0-based), or all side by side.
    pub page: Option<usize>,
    /// Dots per inch.
    pub dpi: f64,
    /// `limits.max_render_pixels`.
    pub max_pixels: u64,
}

/// What a generation process does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChildMode {
    /// Parse the mesh and check it against the limits.
    Check,
    /// Make the pattern.
    Generate,
    /// Draw a stored pattern as PNG.
    Render,
}

/// A generation process's answer, one JSON line on its standard output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChildAnswer {
    /// The mesh is within the limits: this many faces are unfolded.
    Checked {
        /// Faces after subdivision.
        faces: u64,
    },
    /// The pattern was written to `out`.
    Made {
        /// Its SHA-256.
        sha256: String,
        /// Its length, bytes.
        bytes: u64,
        /// Its pages.
        pages: i64,
        /// Its warnings (JSON).
        warnings: Vec<serde_json::Value>,
        /// The generation report (JSON).
        report: serde_json::Value,
    },
    /// The PNG was written to `out`.
    Rendered {
        /// Its length, bytes.
        bytes: u64,
    },
    /// Over a limit, or a bad mesh or setting: the field and the message.
    Refused(Refusal),
}

/// The resources one generation process may use.
#[derive(Debug, Clone)]
pub struct ChildLimits {
    /// The program (run as `PROGRAM __generate`).
    pub program: PathBuf,
    /// Its address space, bytes.
    pub memory_bytes: u64,
    /// Its CPU time, seconds (the kernel stops it past this, a little after `wall`).
    pub cpu_seconds: u64,
    /// The wall-clock time it is killed at.
    pub wall: Duration,
    /// The threads it may use (`RAYON_NUM_THREADS` of the process).
    pub threads: usize,
}

/// How a generation process ended without an answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChildError {
    /// It ran past the wall-clock limit and was killed.
    #[error("making the pattern took longer than the limit of {0} s and was stopped; try a simpler mesh (fewer faces) or ask for a larger limits.generation_seconds")]
    TimedOut(u64),
    /// It ran out of its memory limit.
    #[error("making the pattern needed more memory than the limit of {0} MiB and was stopped; try a simpler mesh (fewer faces, less subdivision) or ask for a larger limits.generation_memory_mib")]
    OutOfMemory(u64),
    /// It used up its CPU time.
    #[error("making the pattern used more than its {0} s of CPU time and was stopped; try a simpler mesh")]
    CpuTime(u64),
    /// It died otherwise (a signal, a crash).
    #[error("making the pattern crashed ({0}); this is a bug in FoldMold, please report it with the mesh")]
    Crashed(String),
    /// It could not be started.
    #[error("could not start the pattern maker {program}: {reason}")]
    Spawn {
        /// The program.
        program: String,
        /// Why.
        reason: String,
    },
}

/// The most a generation process may answer, bytes (its report and warnings).
const MAX_ANSWER_BYTES: u64 = 16 << 20;
/// How much of a generation process's standard error is kept for the message.
const MAX_STDERR_BYTES: u64 = 16 << 10;

/// Runs one generation process on `mesh` and waits for its answer, within `limits`. Dropping the future kills
/// the process (so a shutdown or a cancelled job stops it at once).
pub async fn run_child(
    request: &ChildRequest,
    mesh: &[u8],
    limits: &ChildLimits,
) -> Result<ChildAnswer, ChildError> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut cmd = tokio::process::Command::new(&limits.program);
    cmd.arg("__generate")
        .env("RAYON_NUM_THREADS", limits.threads.max(1).to_string())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .kill_on_drop(true);
    let (memory, cpu) = (limits.memory_bytes, limits.cpu_seconds);
    // SAFETY: between fork and exec only async-signal-safe calls (setrlimit, setpriority) on the child itself.
    unsafe {
        cmd.pre_exec(move || {
            bound_process(memory, cpu);
            Ok(())
        });
    }
    let mut child = cmd.spawn().map_err(|e| ChildError::Spawn {
        program: limits.program.display().to_string(),
        reason: e.to_string(),
    })?;
    let mut header = serde_json::to_vec(request).map_err(|e| ChildError::Crashed(e.to_string()))?;
    header.push(b'\n');
    let stdin = child.stdin.take();
    let stdout = child.stdout.take();
    let stderr = child.stderr.take();
    let write = async move {
        if let Some(mut stdin) = stdin {
            // A process that stops reading (it refused the mesh, or died) makes these fail: its answer or its
            // end says why.
            if stdin.write_all(&header).await.is_ok() {
                let _ = stdin.write_all(mesh).await;
            }
        }
    };
    let read_out = async move {
        let mut out = Vec::new();
        if let Some(stdout) = stdout {
            let mut limited = stdout.take(MAX_ANSWER_BYTES);
            let _ = limited.read_to_end(&mut out).await;
            let mut rest = limited.into_inner();
            let _ = tokio::io::copy(&mut rest, &mut tokio::io::sink()).await;
        }
        out
    };
    let read_err = async move {
        let mut err = Vec::new();
        if let Some(stderr) = stderr {
            let mut limited = stderr.take(MAX_STDERR_BYTES);
            let _ = limited.read_to_end(&mut err).await;
            let mut rest = limited.into_inner();
            let _ = tokio::io::copy(&mut rest, &mut tokio::io::sink()).await;
        }
        err
    };
    let all = async {
        let ((), out, err) = tokio::join!(write, read_out, read_err);
        let status = child.wait().await;
        (out, err, status)
    };
    let (out, err, status) = match tokio::time::timeout(limits.wall, all).await {
        Ok(done) => done,
        Err(_) => {
            let _ = child.start_kill();
            let _ = child.wait().await;
            return Err(ChildError::TimedOut(limits.wall.as_secs()));
        }
    };
    let err = String::from_utf8_lossy(&err);
    let status = status.map_err(|e| ChildError::Crashed(e.to_string()))?;
    if let Some(answer) = std::str::from_utf8(&out)
        .ok()
        .and_then(|t| t.lines().find(|l| !l.trim().is_empty()))
        .and_then(|l| serde_json::from_str::<ChildAnswer>(l).ok())
    {
        if status.success() {
            return Ok(answer);
        }
    }
    Err(why_it_died(status, &err, limits))
}

fn why_it_died(status: std::process::ExitStatus, stderr: &str, limits: &ChildLimits) -> ChildError {
    use std::os::unix::process::ExitStatusExt;
    let mib = limits.memory_bytes >> 20;
    if stderr.contains("memory allocation of") || stderr.contains("out of memory") {
        return ChildError::OutOfMemory(mib);
    }
    match status.signal() {
        Some(libc::SIGXCPU) => ChildError::CpuTime(limits.cpu_seconds),
        Some(libc::SIGKILL) => ChildError::Crashed(
            "it was killed by the system, most likely for memory: the service's MemoryMax or the kernel's \
             out-of-memory killer"
                .into(),
        ),
        Some(sig) => ChildError::Crashed(format!(
            "signal {sig}{}",
            last_line(stderr).map(|l| format!(": {l}")).unwrap_or_default()
        )),
        None => ChildError::Crashed(format!(
            "it ended with {status} and no answer{}",
            last_line(stderr).map(|l| format!(": {l}")).unwrap_or_default()
        )),
    }
}

fn last_line(text: &str) -> Option<String> {
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(|l| crate::limits::excerpt_to(l.trim(), 300))
}

/// Sets the calling process's address-space and CPU-time limits and lowers its priority (nice 10). Called in
/// a freshly forked child before it runs the pattern maker: only async-signal-safe system calls.
fn bound_process(memory_bytes: u64, cpu_seconds: u64) {
    // SAFETY: plain system calls on the calling process with values on the stack.
    unsafe {
        let memory = libc::rlimit {
            rlim_cur: memory_bytes as libc::rlim_t,
            rlim_max: memory_bytes as libc::rlim_t,
        };
        libc::setrlimit(libc::RLIMIT_AS, &memory);
        // The kernel sends SIGXCPU at the soft limit and SIGKILL at the hard one.
        let cpu = libc::rlimit {
            rlim_cur: cpu_seconds as libc::rlim_t,
            rlim_max: cpu_seconds.saturating_add(5) as libc::rlim_t,
        };
        libc::setrlimit(libc::RLIMIT_CPU, &cpu);
        libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

/// The generation process (`foldmold __generate`): reads a [`ChildRequest`] line and the mesh from standard
/// input, does it, and writes one [`ChildAnswer`] line to standard output. A panic is a crash (no answer).
pub fn child_main() -> std::process::ExitCode {
    use std::io::{BufRead, Read, Write};
    let stdin = std::io::stdin();
    let mut input = stdin.lock();
    let mut line = Vec::new();
    // The request line holds the settings, which the daemon bounds.
    if (&mut input)
        .take(16 << 20)
        .read_until(b'\n', &mut line)
        .is_err()
    {
        eprintln!("could not read the request");
        return std::process::ExitCode::FAILURE;
    }
    let request: ChildRequest = match serde_json::from_slice(&line) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("the request is not one: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut mesh = Vec::new();
    if let Err(e) = input.read_to_end(&mut mesh) {
        eprintln!("could not read the mesh: {e}");
        return std::process::ExitCode::FAILURE;
    }
    crate::limits::set_message_bytes(request.limits.max_message_bytes);
    let answer = child_work(&request, &mesh);
    let mut text = match serde_json::to_vec(&answer) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("could not write the answer: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    text.push(b'\n');
    let mut out = std::io::stdout().lock();
    if out.write_all(&text).and_then(|()| out.flush()).is_err() {
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::SUCCESS
}

fn refused(field: &str, message: impl Into<String>) -> ChildAnswer {
    ChildAnswer::Refused(Refusal {
        field: field.into(),
        message: crate::limits::excerpt(&message.into()),
    })
}

/// Draws a stored pattern as PNG into `out`. A refusal's field is `page` or `dpi` (a bad request), `render` (over
/// the pixel limit), `pattern` (a pattern that cannot be drawn) or `internal`.
fn render_work(ask: &RenderAsk, out: &std::path::Path) -> ChildAnswer {
    use foldmold_core::export::png::pixels;
    use foldmold_core::export::ExportError;
    let text = match std::fs::read_to_string(&ask.pattern) {
        Ok(t) => t,
        Err(e) => return refused("internal", format!("the pattern could not be read: {e}")),
    };
    let pattern = match Pattern::from_json(&text) {
        Ok(p) => p,
        Err(e) => return refused("internal", format!("the stored pattern is unreadable: {e}")),
    };
    drop(text);
    // Checked before a pixel is allocated: the image's size is known from the sheet and the pages.
    let gap = foldmold_core::export::SHEET_GAP_MM;
    let (w_mm, h_mm) = match ask.page {
        Some(_) => (pattern.sheet.width, pattern.sheet.height),
        None => {
            let n = pattern.pages as f64;
            (
                n * pattern.sheet.width + (n + 1.0) * gap,
                pattern.sheet.height + 2.0 * gap,
            )
        }
    };
    let area = pixels(w_mm, ask.dpi).max(0.0) * pixels(h_mm, ask.dpi).max(0.0);
    if area.is_finite() && area > ask.max_pixels as f64 {
        return refused(
            "render",
            format!(
                "the image would be {:.0} × {:.0} px, {:.0} megapixels; the limit is {} megapixels a render \
                 (limits.max_render_pixels): lower the dpi or ask for one page (?page=N)",
                pixels(w_mm, ask.dpi),
                pixels(h_mm, ask.dpi),
                area / 1e6,
                ask.max_pixels / 1_000_000
            ),
        );
    }
    let format = crate::export::Format::Png {
        dpi: ask.dpi,
        page: ask.page,
    };
    let exported = match crate::export::export(&pattern, format) {
        Ok(e) => e,
        Err(e @ ExportError::NoSuchPage { .. }) => return refused("page", e.to_string()),
        Err(e @ (ExportError::NoPages | ExportError::BadSheet { .. })) => {
            return refused("pattern", e.to_string())
        }
        Err(e @ ExportError::Encode(_)) => return refused("internal", e.to_string()),
        Err(e) => return refused("dpi", e.to_string()),
    };
    drop(pattern);
    match std::fs::write(out, &exported.bytes) {
        Ok(()) => ChildAnswer::Rendered {
            bytes: exported.bytes.len() as u64,
        },
        Err(e) => refused("internal", format!("could not write the render: {e}")),
    }
}

/// Checks the joint names of the settings against the joints there are (the built-in ones and the tiles'), as
/// the pattern maker would only after the unfolding.
fn check_joints(settings: &Settings) -> Result<(), Refusal> {
    let tiles = foldmold_core::joinery::TileSet::builtin().map_err(|e| Refusal {
        field: "joint".into(),
        message: format!("the joinery tiles are broken: {e}"),
    })?;
    let known =
        |k: &str| matches!(k, "glue_tab" | "plain" | "auto") || tiles.joints.contains_key(k);
    let names = || {
        let mut n: Vec<String> = ["glue_tab", "plain", "auto"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        n.extend(tiles.joints.keys().cloned());
        n.join(", ")
    };
    let bad = |field: &str, joint: &str| Refusal {
        field: field.into(),
        message: crate::limits::excerpt(&format!(
            "{joint:?} is not a joint: use one of {}",
            names()
        )),
    };
    if !known(&settings.joint) {
        return Err(bad("joint", &settings.joint));
    }
    if let Some(je) = settings
        .joint_edges
        .iter()
        .find(|j| !known(&j.joint) || j.joint == "auto")
    {
        return Err(bad("joint_edges", &je.joint));
    }
    if let Some(jg) = settings
        .joint_groups
        .iter()
        .find(|j| !known(&j.joint) || j.joint == "auto")
    {
        return Err(bad("joint_groups", &jg.joint));
    }
    Ok(())
}

fn child_work(request: &ChildRequest, bytes: &[u8]) -> ChildAnswer {
    use foldmold_core::mesh::{import, parse, resolution, ImportOptions};
    if request.mode == ChildMode::Render {
        return match (&request.render, &request.out) {
            (Some(ask), Some(out)) => render_work(ask, out),
            _ => refused("internal", "a render needs a pattern and an output file"),
        };
    }
    let settings: Settings = match serde_json::from_value(request.settings.clone()) {
        Ok(s) => s,
        Err(e) => return refused("settings", format!("the settings are unreadable: {e}")),
    };
    if let Err(e) = settings.validate() {
        return refused(&e.field, e.to_string());
    }
    if let Err(r) = check_joints(&settings) {
        return ChildAnswer::Refused(r);
    }
    // Checked on the file as parsed, before any cleaning: a polygon's cleaning costs the square of its corners.
    let faces = match parse(&request.file, bytes) {
        Ok(raw) => match crate::limits::check_mesh(&raw, settings.subdivide, &request.limits) {
            Ok(faces) => faces,
            Err(r) => return ChildAnswer::Refused(r),
        },
        Err(e) => return refused("mesh", e.to_string()),
    };
    if request.mode == ChildMode::Check {
        return ChildAnswer::Checked { faces };
    }
    let Some(out) = &request.out else {
        return refused("out", "no output file was given");
    };
    let t0 = std::time::Instant::now();
    let (mesh, warnings) = match import(
        &request.file,
        bytes,
        &ImportOptions::from_settings(&settings),
    ) {
        Ok(m) => m,
        Err(e) => return refused("mesh", e.to_string()),
    };
    let import_s = t0.elapsed().as_secs_f64();
    // Cleaning may split polygons into triangles: the count that matters is the cleaned mesh's.
    if settings.faces.is_none() && settings.facet_size.is_none() {
        let after = resolution::faces_after_subdivision(
            mesh.faces.iter().map(|f| f.verts.len()),
            settings.subdivide,
        );
        if let Err(r) =
            crate::limits::check_faces(after, mesh.faces.len(), settings.subdivide, &request.limits)
        {
            return ChildAnswer::Refused(r);
        }
    }
    let mut made = match foldmold_core::generate_from_mesh(&mesh, &settings, warnings) {
        Ok(m) => m,
        Err(e) => return refused("mesh", e.to_string()),
    };
    drop(mesh);
    made.report.import_s = import_s;
    if let Err(r) = crate::limits::check_made_pattern(&made.pattern, &request.limits) {
        return ChildAnswer::Refused(r);
    }
    let written = crate::files::Files::write_pattern_to(out, |w| made.pattern.write_json(w));
    let (sha256, len) = match written {
        Ok(w) => w,
        Err(e) => return refused("pattern", format!("could not save the pattern: {e}")),
    };
    ChildAnswer::Made {
        sha256,
        bytes: len,
        pages: made.pattern.pages as i64,
        warnings: made
            .pattern
            .warnings
            .iter()
            .filter_map(|w| serde_json::to_value(w).ok())
            .collect(),
        report: serde_json::to_value(&made.report).unwrap_or(serde_json::Value::Null),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(program: &str) -> ChildLimits {
        ChildLimits {
            program: program.into(),
            memory_bytes: 1 << 30,
            cpu_seconds: 10,
            wall: Duration::from_secs(5),
            threads: 1,
        }
    }

    fn request() -> ChildRequest {
        ChildRequest {
            mode: ChildMode::Check,
            file: "cube.obj".into(),
            settings: serde_json::json!({}),
            limits: WorkLimits::from(&crate::config::Limits::default()),
            out: None,
            render: None,
        }
    }

    #[tokio::test]
    async fn a_child_that_runs_past_its_time_is_killed_and_one_that_dies_is_a_crash() {
        // Stand-ins for the pattern maker: one that never answers, one that dies of a signal.
        let dir = tempfile::tempdir().unwrap();
        let sleeper = dir.path().join("sleeper");
        std::fs::write(&sleeper, "#!/bin/sh\nexec sleep 30\n").unwrap();
        let crasher = dir.path().join("crasher");
        std::fs::write(&crasher, "#!/bin/sh\nkill -SEGV $$\n").unwrap();
        let oom = dir.path().join("oom");
        std::fs::write(
            &oom,
            "#!/bin/sh\necho 'memory allocation of 1342177280 bytes failed' >&2\nkill -ABRT $$\n",
        )
        .unwrap();
        for f in [&sleeper, &crasher, &oom] {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(f, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let mut l = limits(sleeper.to_str().unwrap());
        l.wall = Duration::from_millis(300);
        let started = std::time::Instant::now();
        assert_eq!(
            run_child(&request(), b"", &l).await,
            Err(ChildError::TimedOut(0))
        );
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "killed at its limit, not waited for"
        );
        match run_child(&request(), b"", &limits(crasher.to_str().unwrap())).await {
            Err(ChildError::Crashed(why)) => assert!(why.contains("signal 11"), "{why}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            run_child(&request(), b"", &limits(oom.to_str().unwrap())).await,
            Err(ChildError::OutOfMemory(1024))
        );
        let missing = run_child(&request(), b"", &limits("/nonexistent/foldmold")).await;
        assert!(
            matches!(missing, Err(ChildError::Spawn { .. })),
            "{missing:?}"
        );
    }

    #[tokio::test]
    async fn a_child_gets_the_threads_configured_for_it() {
        // A stand-in that answers with the RAYON_NUM_THREADS it was given as its face count.
        let dir = tempfile::tempdir().unwrap();
        let echo = dir.path().join("echo-threads");
        std::fs::write(
            &echo,
            "#!/bin/sh\ncat >/dev/null\necho \"{\\\"checked\\\":{\\\"faces\\\":$RAYON_NUM_THREADS}}\"\n",
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&echo, std::fs::Permissions::from_mode(0o755)).unwrap();
        for threads in [1, 3] {
            let l = ChildLimits {
                threads,
                ..limits(echo.to_str().unwrap())
            };
            assert_eq!(
                run_child(&request(), b"", &l).await,
                Ok(ChildAnswer::Checked {
                    faces: threads as u64
                })
            );
        }
    }
}
