//! The real `foldmold` binary as a child process: `foldmold token`, SIGKILL during generation and during a cut,
//! SIGTERM during a cut, and the systemd unit.
//!
//! These live in the `foldmold` package (not the `foldmold-tests` crate) because only here does Cargo build the
//! binary and name it (`CARGO_BIN_EXE_foldmold`). The HTTP helpers are the `foldmold-tests` ones, included by path.

#[allow(dead_code)]
#[path = "../../tests/src/lib.rs"]
mod support;

use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::{squares_pattern, wait_healthy, Api};

const BIN: &str = env!("CARGO_BIN_EXE_foldmold");

fn foldmold(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env_remove("FOLDMOLD_CONFIG")
        .output()
        .expect("run foldmold")
}

fn token(dir: &Path, name: &str, role: &str) -> String {
    let out = foldmold(&[
        "token",
        "create",
        "--name",
        name,
        "--role",
        role,
        "--data-dir",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "token create: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines().last().unwrap().trim().to_string()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A `foldmold serve` child with a config file in its data directory.
struct Daemon {
    child: Child,
    base: String,
}

impl Daemon {
    async fn start(dir: &Path, speedup: f64) -> Daemon {
        let port = free_port();
        let config = dir.join("foldmold.toml");
        std::fs::write(
            &config,
            format!(
                "listen = \"127.0.0.1:{port}\"\n[log]\nformat = \"json\"\n[[devices]]\nkind = \"sim\"\nid = \"sim\"\nspeedup = {speedup}\n"
            ),
        )
        .unwrap();
        let child = Command::new(BIN)
            .args([
                "serve",
                "--config",
                config.to_str().unwrap(),
                "--data-dir",
                dir.to_str().unwrap(),
            ])
            .env_remove("FOLDMOLD_CONFIG")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.join(format!("serve-{port}.log"))).unwrap())
            .spawn()
            .expect("spawn foldmold serve");
        let base = format!("http://127.0.0.1:{port}");
        wait_healthy(&base).await;
        Daemon { child, base }
    }

    /// SIGKILL: no chance to clean up.
    fn kill9(mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    /// SIGTERM, and the exit status.
    fn term(mut self) -> std::process::ExitStatus {
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: sending a signal to our own child process.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            assert!(
                start.elapsed() < Duration::from_secs(40),
                "the daemon did not stop on SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A UV sphere OBJ with `rings × segments × 2` triangles: slow enough to unfold that a kill lands mid-generation.
fn sphere_obj(rings: usize, segments: usize) -> Vec<u8> {
    let mut s = String::new();
    for i in 0..=rings {
        let t = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let p = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            s.push_str(&format!(
                "v {:.5} {:.5} {:.5}\n",
                50.0 * t.sin() * p.cos(),
                50.0 * t.sin() * p.sin(),
                50.0 * t.cos()
            ));
        }
    }
    let at = |i: usize, j: usize| i * segments + j % segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            s.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
        }
    }
    s.into_bytes()
}

async fn history(api: &Api, id: i64) -> Vec<(String, String, String)> {
    let h = api.get(&format!("/api/v1/jobs/{id}/events")).await.json;
    h["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let s = |k: &str| e[k].as_str().unwrap_or("").to_string();
            (s("actor"), s("from"), s("to"))
        })
        .collect()
}

#[test]
fn token_create_prints_the_token_last_and_revoke_stops_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = foldmold(&[
        "token",
        "create",
        "--name",
        "ana",
        "--role",
        "maker",
        "--data-dir",
        d,
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let last = text.lines().last().unwrap();
    assert!(last.starts_with("fm_") && last.len() == 67, "{text}");
    assert!(!last.contains(' '), "the token alone on its line");

    let again = foldmold(&[
        "token",
        "create",
        "--name",
        "ana",
        "--role",
        "maker",
        "--data-dir",
        d,
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("revoke it first"));
    let bad = foldmold(&[
        "token",
        "create",
        "--name",
        "bo",
        "--role",
        "boss",
        "--data-dir",
        d,
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("maker, operator or admin"));

    let listed = String::from_utf8(foldmold(&["token", "list", "--data-dir", d]).stdout).unwrap();
    assert!(listed.starts_with("ana\tmaker\tlive"), "{listed}");
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let daemon = Daemon::start(dir.path(), 20.0).await;
        let api = Api::new(&daemon.base, Some(last));
        assert_eq!(api.get("/api/v1/me").await.json["name"], "ana");
        let out = foldmold(&["token", "revoke", "ana", "--data-dir", d]);
        assert!(out.status.success());
        assert_eq!(
            api.get("/api/v1/me").await.status,
            401,
            "revoked at once, even while running"
        );
        assert!(!foldmold(&["token", "revoke", "ana", "--data-dir", d])
            .status
            .success());
        daemon.term();
    });
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_sigkill_generating_jobs_are_queued_again_and_cutting_jobs_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let maker = token(dir.path(), "ana", "maker");
    let operator = token(dir.path(), "olga", "operator");
    // Real-time sim: a 200 mm square takes many seconds, so the kill lands mid-cut.
    let daemon = Daemon::start(dir.path(), 1.0).await;
    let ana = Api::new(&daemon.base, Some(&maker));
    let op = Api::new(&daemon.base, Some(&operator));

    let cut = ana.submit_pattern(squares_pattern(1, 200.0)).await.json["id"]
        .as_i64()
        .unwrap();
    assert_eq!(
        op.post(
            &format!("/api/v1/jobs/{cut}/cut"),
            json!({"device": "sim", "material_loaded": true})
        )
        .await
        .status,
        202
    );
    op.wait_job(cut, "cutting progress", |j| {
        j["progress"].as_f64().unwrap_or(0.0) > 0.0
    })
    .await;
    let slow = ana
        .submit_mesh("sphere.obj", sphere_obj(40, 80), "{}")
        .await;
    assert_eq!(slow.status, 202, "{:?}", slow.json);
    let gen = slow.json["id"].as_i64().unwrap();
    let waiting = ana
        .submit_mesh("box.obj", support::box_obj(30.0, 20.0, 10.0), "{}")
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let ready = ana.submit_pattern(squares_pattern(1, 30.0)).await.json["id"]
        .as_i64()
        .unwrap();
    op.wait_state(gen, "generating").await;
    assert_eq!(
        op.job(waiting).await["state"],
        "queued",
        "one generation worker"
    );
    daemon.kill9();

    let daemon = Daemon::start(dir.path(), 20.0).await;
    let op = Api::new(&daemon.base, Some(&operator));
    let jobs = op.get("/api/v1/jobs").await.json;
    assert_eq!(jobs["total"], 4, "no job lost: {jobs}");
    // cutting → interrupted, by the system, and never restarted by itself.
    let interrupted = op.job(cut).await;
    assert_eq!(interrupted["state"], "interrupted", "{interrupted}");
    assert!(interrupted["error"]
        .as_str()
        .unwrap()
        .contains("check the material"));
    let changes: Vec<_> = history(&op, cut)
        .await
        .into_iter()
        .filter(|(_, from, _)| !from.is_empty())
        .collect();
    assert_eq!(
        changes.last().unwrap(),
        &("system".into(), "cutting".into(), "interrupted".into())
    );
    // Its sheet is still on the device, so it is that device's next decision: first in its queue.
    assert_eq!(
        interrupted["queue"],
        serde_json::json!({"device": "sim", "position": 1})
    );
    let device = op.get("/api/v1/devices/sim").await.json;
    assert_eq!(
        (device["state"].as_str(), device["current_job"].as_i64()),
        (Some("idle"), None)
    );
    assert_eq!(device["queue"], serde_json::json!([cut]));
    // generating → queued (then generated again), and the others as they were.
    assert!(history(&op, gen).await.contains(&(
        "system".into(),
        "generating".into(),
        "queued".into()
    )));
    assert_eq!(op.job(ready).await["state"], "ready");
    op.wait_state(waiting, "ready").await;
    op.wait_state(gen, "ready").await;
    assert_eq!(
        op.job(cut).await["state"],
        "interrupted",
        "still waiting for an operator"
    );
    // The operator decides: cut it again.
    let again = op
        .post(
            &format!("/api/v1/jobs/{cut}/cut"),
            json!({"device": "sim", "material_loaded": true}),
        )
        .await;
    assert_eq!(
        (again.status, again.json["state"].as_str()),
        (202, Some("cutting")),
        "{:?}",
        again.json
    );
    op.wait_state(cut, "done").await;
    assert!(daemon.term().success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_stops_a_running_cut_safely_and_marks_it_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let operator = token(dir.path(), "olga", "operator");
    let daemon = Daemon::start(dir.path(), 1.0).await;
    let op = Api::new(&daemon.base, Some(&operator));
    let id = op.submit_pattern(squares_pattern(1, 200.0)).await.json["id"]
        .as_i64()
        .unwrap();
    op.post(
        &format!("/api/v1/jobs/{id}/cut"),
        json!({"device": "sim", "material_loaded": true}),
    )
    .await;
    op.wait_job(id, "cutting progress", |j| {
        j["progress"].as_f64().unwrap_or(0.0) > 0.0
    })
    .await;
    let started = Instant::now();
    let status = daemon.term();
    assert!(status.success(), "clean exit: {status:?}");
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "the cut was stopped, not finished"
    );

    let daemon = Daemon::start(dir.path(), 20.0).await;
    let op = Api::new(&daemon.base, Some(&operator));
    let job = op.job(id).await;
    assert_eq!(job["state"], "interrupted");
    assert!(
        job["error"].as_str().unwrap().contains("stopped safely"),
        "{job}"
    );
    let log: String = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("serve-"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(
        log.contains("\"SIGTERM\""),
        "JSON logs name the signal: {log}"
    );
    daemon.term();
}

fn unit_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../systemd/foldmold.service")
}

#[test]
fn the_systemd_unit_passes_systemd_analyze_verify() {
    let unit = std::fs::read_to_string(unit_path()).unwrap();
    for needed in [
        "Type=notify",
        "WatchdogSec=",
        "ProtectSystem=strict",
        "NoNewPrivileges=yes",
        "SupplementaryGroups=dialout plugdev",
        "StateDirectory=foldmold",
        "MemoryMax=",
        "MemoryHigh=",
        "SystemCallFilter=setrlimit prlimit64 setpriority",
    ] {
        assert!(unit.contains(needed), "the unit has {needed}");
    }
    assert!(
        !unit
            .lines()
            .any(|l| l.trim_start().starts_with("PrivateDevices")),
        "PrivateDevices would hide the cutters"
    );
    let has = Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        println!("skipped: systemd-analyze is not installed here, so the unit was only checked for its key lines");
        return;
    }
    // Verify a copy whose ExecStart is the binary just built (verify checks that the program exists).
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("foldmold.service");
    std::fs::write(&copy, unit.replace("/usr/local/bin/foldmold", BIN)).unwrap();
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&copy)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let complaints: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("foldmold.service"))
        .collect();
    assert!(
        out.status.success() && complaints.is_empty(),
        "systemd-analyze verify: {stderr}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn flags_and_foldmold_environment_variables_configure_a_daemon_without_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let maker = token(dir.path(), "ana", "maker");
    let port = free_port();
    let log = dir.path().join("serve.log");
    let child = Command::new(BIN)
        .args([
            "serve",
            "--listen",
            &format!("127.0.0.1:{port}"),
            "--data-dir",
            dir.path().to_str().unwrap(),
        ])
        .env_remove("FOLDMOLD_CONFIG")
        .env("FOLDMOLD_LIMITS__MAX_QUEUED_JOBS", "1")
        .env("FOLDMOLD_LOG__FORMAT", "json")
        .env("FOLDMOLD_LISTEN", "127.0.0.1:1")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let base = format!("http://127.0.0.1:{port}");
    wait_healthy(&base).await;
    let daemon = Daemon { child, base };
    let ana = Api::new(&daemon.base, Some(&maker));
    let devices = ana.get("/api/v1/devices").await.json;
    assert_eq!(
        devices["devices"][0]["id"], "sim",
        "one simulated cutter by default"
    );
    assert_eq!(devices["devices"][0]["state"], "idle");
    assert_eq!(
        ana.submit_pattern(squares_pattern(1, 30.0)).await.status,
        202
    );
    assert_eq!(
        ana.submit_pattern(squares_pattern(1, 30.0)).await.status,
        429,
        "FOLDMOLD_LIMITS__MAX_QUEUED_JOBS=1"
    );
    assert!(daemon.term().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let first = text.lines().next().unwrap();
    assert!(
        serde_json::from_str::<serde_json::Value>(first).is_ok(),
        "JSON log lines: {first}"
    );
}

#[test]
fn a_broken_config_file_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bad.toml");
    std::fs::write(
        &config,
        "listen = \"127.0.0.1:0\"\n[limits]\nmax_jobs = 3\n",
    )
    .unwrap();
    let out = foldmold(&["serve", "--config", config.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("max_jobs"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_generation_past_its_time_limit_fails_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let maker = token(dir.path(), "ana", "maker");
    let port = free_port();
    let child = Command::new(BIN)
        .args([
            "serve",
            "--listen",
            &format!("127.0.0.1:{port}"),
            "--data-dir",
            dir.path().to_str().unwrap(),
        ])
        .env_remove("FOLDMOLD_CONFIG")
        .env("FOLDMOLD_LIMITS__GENERATION_SECONDS", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let base = format!("http://127.0.0.1:{port}");
    wait_healthy(&base).await;
    let daemon = Daemon { child, base };
    let ana = Api::new(&daemon.base, Some(&maker));
    // Far more faces than can be unfolded in a second, every one of them kept (the default would simplify
    // the sphere to a few hundred faces, done in about a second).
    let id = ana
        .submit_mesh(
            "sphere.obj",
            sphere_obj(100, 200),
            r#"{"detail": "as_modelled"}"#,
        )
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let job = ana
        .wait_job(id, "failure", |j| j["state"] == "failed")
        .await;
    let error = job["error"].as_str().unwrap();
    assert!(error.contains("longer than the limit of 1 s"), "{error}");
    // The worker thread may still be busy: SIGKILL frees the CPU at once.
    daemon.kill9();
}

#[test]
fn two_devices_with_one_id_are_refused_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("two.toml");
    std::fs::write(
        &config,
        "listen = \"127.0.0.1:0\"\n[[devices]]\nkind = \"sim\"\n[[devices]]\nkind = \"sim\"\n",
    )
    .unwrap();
    let out = foldmold(&[
        "serve",
        "--config",
        config.to_str().unwrap(),
        "--data-dir",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("two devices have the id \"sim\""), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn systemd_hears_ready_then_watchdog_pings_then_stopping() {
    let dir = tempfile::tempdir().unwrap();
    let socket_path = dir.path().join("notify.sock");
    let socket = std::os::unix::net::UnixDatagram::bind(&socket_path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_secs(15)))
        .unwrap();
    let port = free_port();
    // `exec` keeps the shell's pid, so WATCHDOG_PID names the daemon as systemd would.
    let script = format!(
        "WATCHDOG_PID=$$ exec '{BIN}' serve --listen 127.0.0.1:{port} --data-dir '{}'",
        dir.path().display()
    );
    let child = Command::new("sh")
        .args(["-c", &script])
        .env_remove("FOLDMOLD_CONFIG")
        .env("NOTIFY_SOCKET", &socket_path)
        .env("WATCHDOG_USEC", "200000")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let daemon = Daemon {
        child,
        base: format!("http://127.0.0.1:{port}"),
    };
    let mut heard = Vec::new();
    let mut buf = [0u8; 512];
    while !(heard.iter().any(|m: &String| m.contains("READY=1"))
        && heard.iter().filter(|m| m.contains("WATCHDOG=1")).count() >= 2)
    {
        let n = socket.recv(&mut buf).expect("a notification within 15 s");
        heard.push(String::from_utf8_lossy(&buf[..n]).to_string());
    }
    assert!(heard[0].contains("READY=1"), "ready comes first: {heard:?}");
    // Ready means bound and recovered: the API answers at once.
    assert_eq!(
        reqwest::get(format!("{}/healthz", daemon.base))
            .await
            .unwrap()
            .status(),
        200
    );
    assert!(daemon.term().success());
    let mut stopping = false;
    socket
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    while let Ok(n) = socket.recv(&mut buf) {
        stopping |= String::from_utf8_lossy(&buf[..n]).contains("STOPPING=1");
    }
    assert!(stopping, "systemd is told the daemon is stopping");
}
