//! Device faults during cuts, on the strict mock GRBL laser and the strict mock Cameo: an unplugged cable, an
//! alarm (GRBL) or a jam (Cameo), an error (GRBL) or the media taken out (Cameo), replies that stop, and replies
//! garbled into line noise.
//!
//! For each fault: the job ends `failed` or `interrupted` with a message that says what happened, within a bounded
//! time (the drivers' timeouts, set short here); the laser is off at the end; a cut started at the same time on a
//! second device (a simulated cutter) reaches `done`; the daemon keeps serving; and the device shows the error in
//! `GET /devices` until an operator resets it.

use foldmold_daemon::model::Role;
use foldmold_daemon::Config;
use foldmold_drivers::gpgl::GpglOptions;
use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
use foldmold_drivers::mock::cameo::{self, MockCameo};
use foldmold_drivers::mock::grbl::{self, Faults, MockGrbl};
use foldmold_drivers::sim::{SimCutter, SimWatch};
use foldmold_tests::{make_token, squares_pattern, wait_healthy, Api};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// How long a faulty cut may take to end, at most: the longest driver timeout here is 3 s.
const BOUND: Duration = Duration::from_secs(15);

/// Which faulty device a rig has.
enum Faulty {
    Grbl(Faults),
    Cameo,
}

/// A daemon in this process with a simulated cutter `sim` and one mock device (`laser` or `cameo`) whose driver
/// timeouts are short.
struct Rig {
    _dir: tempfile::TempDir,
    base: String,
    op: Api,
    maker: Api,
    sim: SimWatch,
    grbl: Option<MockGrbl>,
    cameo: Option<MockCameo>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<Result<(), foldmold_daemon::ServeError>>,
}

impl Rig {
    async fn start(faulty: Faulty) -> Rig {
        let dir = tempfile::tempdir().unwrap();
        let mut config = Config::from_toml("").unwrap();
        config.data_dir = dir.path().to_path_buf();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        // The second device: a 60 mm square takes about 2 s here.
        let sim = SimCutter::new(3.0);
        let watch = sim.watch();
        let mut cutters: Vec<(String, Box<dyn foldmold_drivers::Cutter>)> =
            vec![("sim".into(), Box::new(sim))];
        let (mut grbl_mock, mut cameo_mock) = (None, None);
        match faulty {
            Faulty::Grbl(faults) => {
                let (mock, link) = MockGrbl::in_process(grbl::MockConfig {
                    motion_speedup: 40.0,
                    faults,
                    ..grbl::MockConfig::default()
                });
                let options = GrblOptions {
                    id: "laser".into(),
                    banner_wait: Duration::from_millis(400),
                    reply_timeout: Duration::from_secs(1),
                    poll_interval: Duration::from_millis(40),
                    hold_timeout: Duration::from_secs(2),
                    silence_timeout: Duration::from_millis(1500),
                    lost_ack_timeout: Duration::from_secs(1),
                    ..GrblOptions::default()
                };
                let cutter =
                    tokio::task::spawn_blocking(move || GrblCutter::connect(link, options))
                        .await
                        .unwrap()
                        .expect("the mock GRBL answers");
                cutters.push(("laser".into(), Box::new(cutter)));
                grbl_mock = Some(mock);
            }
            Faulty::Cameo => {
                let model = foldmold_drivers::gpgl::by_name("cameo4").unwrap();
                // 20 simulated seconds per second: the grid takes a few seconds, so faults land mid-cut.
                let mock = MockCameo::new(
                    model,
                    cameo::MockConfig {
                        time_scale: 20.0,
                        ..cameo::MockConfig::default()
                    },
                );
                let options = GpglOptions {
                    poll_interval: Duration::from_millis(5),
                    write_timeout: Duration::from_secs(2),
                    status_timeout: Duration::from_millis(500),
                    query_timeout: Duration::from_millis(200),
                    idle_timeout: Duration::from_secs(3),
                    chunk_bytes: 256,
                };
                cutters.push(("cameo".into(), Box::new(mock.cutter(options))));
                cameo_mock = Some(mock);
            }
        }
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(foldmold_daemon::serve_with_cutters(
            listener,
            config,
            cutters,
            async move {
                let _ = rx.await;
            },
        ));
        wait_healthy(&base).await;
        let op = Api::new(
            &base,
            Some(&make_token(dir.path(), "olga", Role::Operator).await),
        );
        let maker = Api::new(
            &base,
            Some(&make_token(dir.path(), "ana", Role::Maker).await),
        );
        Rig {
            _dir: dir,
            base,
            op,
            maker,
            sim: watch,
            grbl: grbl_mock,
            cameo: cameo_mock,
            stop: Some(tx),
            task,
        }
    }

    async fn submit(&self, pattern: Value) -> i64 {
        let r = self.maker.submit_pattern(pattern).await;
        assert_eq!(r.status, 202, "{:?}", r.json);
        r.json["id"].as_i64().unwrap()
    }

    async fn cut(&self, id: i64, device: &str) {
        let r = self
            .op
            .post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": device, "material_loaded": true}),
            )
            .await;
        assert_eq!(r.status, 202, "cut {id} on {device}: {:?}", r.json);
    }

    /// Starts the faulty device's job and the sim's job together; returns (faulty job, sim job).
    async fn start_both(&self, device: &str) -> (i64, i64) {
        let faulty = self.submit(grid_pattern(5, 18.0)).await;
        let other = self.submit(squares_pattern(1, 60.0)).await;
        self.cut(faulty, device).await;
        self.cut(other, "sim").await;
        (faulty, other)
    }

    /// Waits for the faulty job to leave `cutting`; it must end failed or interrupted within [`BOUND`].
    async fn ended(&self, id: i64, since: Instant) -> Value {
        let job = self
            .op
            .wait_job(id, "the faulty cut to end", |j| j["state"] != "cutting")
            .await;
        let took = since.elapsed();
        assert!(took < BOUND, "the faulty cut ended after {took:?}");
        assert!(
            job["state"] == "interrupted" || job["state"] == "failed",
            "the faulty cut ends interrupted or failed: {job}"
        );
        println!(
            "job {id} ended {} after {took:.1?}: {}",
            job["state"], job["error"]
        );
        job
    }

    /// The rest of the workshop is fine: the other cut is done, the daemon answers, the device shows its error
    /// until an operator resets it.
    async fn check_the_rest(&self, device: &str, other: i64, words: &str) {
        let done = self.op.wait_state(other, "done").await;
        assert_eq!(done["pages_cut"], 1);
        assert!(
            self.sim.last_cut().unwrap().complete,
            "the sim cut its whole page"
        );
        let health = reqwest::get(format!("{}/healthz", self.base))
            .await
            .unwrap();
        assert_eq!(health.status(), 200);
        let list = self.op.get("/api/v1/jobs").await;
        assert_eq!(
            (list.status, list.json["total"].as_i64()),
            (200, Some(2)),
            "{:?}",
            list.json
        );
        let devices = self.op.get("/api/v1/devices").await.json;
        let dev = devices["devices"]
            .as_array()
            .unwrap()
            .iter()
            .find(|d| d["id"] == device)
            .unwrap()
            .clone();
        assert_eq!(dev["state"], "error", "{dev}");
        let error = dev["last_error"].as_str().unwrap_or("");
        assert!(
            error.contains(words),
            "{device}'s last error says {words:?}: {error}"
        );
        // Still shown a while later: only an operator clears it.
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(
            self.op.get(&format!("/api/v1/devices/{device}")).await.json["state"],
            "error"
        );
        let reset = self
            .op
            .post(&format!("/api/v1/devices/{device}/reset"), json!({}))
            .await;
        assert_eq!(
            (reset.status, reset.json["state"].as_str()),
            (200, Some("idle")),
            "{:?}",
            reset.json
        );
        assert!(reset.json["last_error"].is_null());
    }

    /// The mock laser stands still and does not burn (and, when `disabled`, its output is off too: M5/S0).
    fn laser_is_off(&self, disabled: bool) {
        let mock = self.grbl.as_ref().unwrap();
        assert!(
            mock.wait_still(Duration::from_secs(10)),
            "the laser comes to rest"
        );
        assert!(!mock.laser_firing(), "the laser is not firing");
        if disabled {
            assert!(!mock.laser_enabled(), "the laser output is off (M5 or S0)");
        }
    }

    async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        let _ = tokio::time::timeout(Duration::from_secs(40), &mut self.task).await;
    }
}

/// One page of `n × n` squares of `side` mm, each cut around: many strokes, so a fault lands mid-cut.
fn grid_pattern(n: usize, side: f64) -> Value {
    let mut pieces = Vec::new();
    let mut paths = Vec::new();
    for i in 0..n * n {
        let (x, y) = (
            20.0 + (i % n) as f64 * (side + 6.0),
            20.0 + (i / n) as f64 * (side + 6.0),
        );
        let outline = json!([[x, y], [x + side, y], [x + side, y + side], [x, y + side]]);
        let id = format!("P{i}");
        pieces.push(
            json!({ "id": id, "kind": "island", "page": 0, "outline": outline, "holes": [] }),
        );
        paths.push(
            json!({ "page": 0, "kind": "cut", "piece": id, "closed": true, "points": outline }),
        );
    }
    json!({
        "schema": "foldmold.pattern/1",
        "units": "mm",
        "mesh": { "file": "grid", "vertices": 0, "faces": 0, "scale": 1.0, "offset": 0.0 },
        "sheet": { "name": "cameo-12x12", "width": 304.8, "height": 304.8, "margin": 5.0 },
        "material": { "name": "chipboard", "thickness": 0.6 },
        "pages": 1,
        "pieces": pieces,
        "paths": paths,
        "warnings": []
    })
}

fn error_of(job: &Value) -> String {
    job["error"].as_str().unwrap_or("").to_string()
}

/// The G-code line a GRBL fault fires at: well into the grid (about 5 lines a square), past the header.
const FAULT_LINE: usize = 40;

async fn grbl_fault(faults: Faults) -> (Rig, Value, i64) {
    let rig = Rig::start(Faulty::Grbl(faults)).await;
    let since = Instant::now();
    let (faulty, other) = rig.start_both("laser").await;
    let job = rig.ended(faulty, since).await;
    let mock = rig.grbl.as_ref().unwrap();
    assert!(
        !mock.burns().is_empty(),
        "the laser had burnt part of the job when the fault came"
    );
    (rig, job, other)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_unplugged_mid_cut_interrupts_the_job_and_the_laser_stops() {
    let (rig, job, other) = grbl_fault(Faults {
        close_at_line: Some(FAULT_LINE),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("vanished") && e.contains("the material"), "{e}");
    // Nobody can talk to an unplugged controller: it runs out what it had queued, then stands still, unlit.
    rig.laser_is_off(false);
    rig.check_the_rest("laser", other, "vanished").await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_alarm_mid_cut_interrupts_the_job_with_the_alarm_and_the_laser_off() {
    let (rig, job, other) = grbl_fault(Faults {
        alarm_at_line: Some((FAULT_LINE, 1)),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("ALARM:1") && e.contains("laser is off"), "{e}");
    rig.laser_is_off(true);
    rig.check_the_rest("laser", other, "ALARM:1").await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_error_mid_cut_holds_and_resets_the_machine_and_names_the_line() {
    let (rig, job, other) = grbl_fault(Faults {
        error_at_line: Some((FAULT_LINE, 33)),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(
        e.contains(&format!("line {FAULT_LINE}")) && e.contains("error:33"),
        "{e}"
    );
    rig.laser_is_off(true);
    assert!(
        rig.grbl.as_ref().unwrap().resets() >= 1,
        "the driver reset the controller"
    );
    rig.check_the_rest("laser", other, "error:33").await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_replies_that_stop_end_the_job_after_the_silence_timeout() {
    let (rig, job, other) = grbl_fault(Faults {
        stall_at_line: Some(FAULT_LINE),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(
        e.contains("sent nothing for") && e.contains("soft reset"),
        "{e}"
    );
    // The driver's blind feed hold and soft reset reached the controller, which still listened.
    rig.laser_is_off(true);
    rig.check_the_rest("laser", other, "sent nothing").await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_an_ok_garbled_into_noise_stops_the_job_as_lost_bytes_with_the_laser_off() {
    let (rig, job, other) = grbl_fault(Faults {
        garble_ok_at_line: Some(FAULT_LINE),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("never acknowledged"), "{e}");
    rig.laser_is_off(true);
    rig.check_the_rest("laser", other, "never acknowledged")
        .await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grbl_replies_that_turn_to_noise_end_the_job_in_bounded_time() {
    let (rig, job, other) = grbl_fault(Faults {
        noise_from_line: Some(FAULT_LINE),
        ..Faults::default()
    })
    .await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("only noise") && e.contains("baud rate"), "{e}");
    rig.laser_is_off(true);
    rig.check_the_rest("laser", other, "only noise").await;
    rig.stop().await;
}

/// Starts the Cameo's job and the sim's, waits until the Cameo has cut a few strokes, then injects the fault.
async fn cameo_fault(inject: impl FnOnce(&MockCameo)) -> (Rig, Value, i64, Instant) {
    let rig = Rig::start(Faulty::Cameo).await;
    let (faulty, other) = rig.start_both("cameo").await;
    let mock = rig.cameo.as_ref().unwrap();
    let start = Instant::now();
    while mock.cuts().len() < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the Cameo never started cutting"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let since = Instant::now();
    inject(mock);
    let job = rig.ended(faulty, since).await;
    assert!(
        mock.cuts().len() < 25,
        "the fault came before the end of the job"
    );
    (rig, job, other, since)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameo_unplugged_mid_cut_interrupts_the_job_and_cuts_again_once_replugged_and_reset() {
    let (rig, job, other, _) = cameo_fault(|m| m.unplug()).await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(
        e.contains("disconnected") && e.contains("the material"),
        "{e}"
    );
    rig.check_the_rest("cameo", other, "disconnected").await;
    // Plugged back in and reset, the Cameo cuts the interrupted job again, to the end.
    let mock = rig.cameo.as_ref().unwrap();
    mock.replug();
    mock.clear_records();
    rig.cut(job["id"].as_i64().unwrap(), "cameo").await;
    rig.op.wait_state(job["id"].as_i64().unwrap(), "done").await;
    assert_eq!(mock.cuts().len(), 25, "all 25 squares cut");
    assert!(mock.violations().is_empty(), "{:?}", mock.violations());
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameo_media_taken_out_mid_cut_interrupts_the_job_saying_so() {
    let (rig, job, other, _) = cameo_fault(|m| m.set_media(false)).await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("media was unloaded"), "{e}");
    rig.check_the_rest("cameo", other, "media was unloaded")
        .await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameo_jammed_mid_cut_ends_the_job_after_its_timeout() {
    // A jam: the machine stops working off its buffer but still says busy.
    let (rig, job, other, _) = cameo_fault(|m| m.set_time_scale(0.0)).await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("the cutter stayed busy for 3s"), "{e}");
    rig.check_the_rest("cameo", other, "the cutter stayed busy")
        .await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameo_replies_that_stop_end_the_job_after_the_status_timeout() {
    let (rig, job, other, _) = cameo_fault(|m| m.stall_replies(true)).await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("no answer to the status query"), "{e}");
    rig.check_the_rest("cameo", other, "no answer").await;
    rig.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameo_replies_garbled_into_noise_end_the_job_as_nonsense() {
    let (rig, job, other, _) = cameo_fault(|m| m.garble_replies(1000)).await;
    assert_eq!(job["state"], "interrupted");
    let e = error_of(&job);
    assert!(e.contains("nonsense") && e.contains("status reply"), "{e}");
    rig.check_the_rest("cameo", other, "status reply").await;
    rig.stop().await;
}

/// A configured GRBL laser (`[[devices]] kind = "grbl"`) on a serial port named by a stable link, as udev's
/// `/dev/serial/by-id/...`: the mock controller sits behind a pty, and "plugging it in" points the link at it.
struct ConfiguredLaser {
    dir: tempfile::TempDir,
    port: std::path::PathBuf,
    mock: Option<MockGrbl>,
}

impl ConfiguredLaser {
    fn new() -> ConfiguredLaser {
        let dir = tempfile::tempdir().unwrap();
        let port = dir.path().join("ttyLASER");
        ConfiguredLaser {
            dir,
            port,
            mock: None,
        }
    }

    /// A controller plugged in; it closes its port (the cable pulled) when it receives G-code line `close_at`.
    fn plug_in(&mut self, close_at: Option<usize>) {
        let mock = MockGrbl::pty(grbl::MockConfig {
            motion_speedup: 40.0,
            faults: Faults {
                close_at_line: close_at,
                ..Faults::default()
            },
            ..grbl::MockConfig::default()
        })
        .unwrap();
        let _ = std::fs::remove_file(&self.port);
        std::os::unix::fs::symlink(mock.port_name().unwrap(), &self.port).unwrap();
        self.mock = Some(mock);
    }

    /// The controller gone: its port no longer exists.
    fn unplug(&mut self) {
        std::fs::remove_file(&self.port).unwrap();
        self.mock = None;
    }

    fn mock(&self) -> &MockGrbl {
        self.mock.as_ref().unwrap()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_configured_grbl_unplugged_mid_cut_stays_offline_until_plugged_in_then_resets_and_cuts() {
    let mut laser = ConfiguredLaser::new();
    laser.plug_in(Some(FAULT_LINE));
    let data = tempfile::tempdir().unwrap();
    let mut config = Config::from_toml(&format!(
        "[[devices]]\nkind = \"grbl\"\nid = \"laser\"\nport = {:?}\n",
        laser.port.to_str().unwrap()
    ))
    .unwrap();
    config.data_dir = data.path().to_path_buf();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let task = tokio::spawn(foldmold_daemon::serve(listener, config, async move {
        let _ = rx.await;
    }));
    wait_healthy(&base).await;
    let op = Api::new(
        &base,
        Some(&make_token(data.path(), "olga", Role::Operator).await),
    );
    let maker = Api::new(
        &base,
        Some(&make_token(data.path(), "ana", Role::Maker).await),
    );
    let device = |reply: &foldmold_tests::Reply| {
        (
            reply.json["state"].as_str().unwrap_or("").to_string(),
            reply.json["last_error"].as_str().unwrap_or("").to_string(),
        )
    };
    assert_eq!(
        device(&op.get("/api/v1/devices/laser").await),
        ("idle".to_string(), String::new()),
        "the configured laser was opened at start"
    );
    let submitted = maker.submit_pattern(grid_pattern(5, 18.0)).await;
    assert_eq!(submitted.status, 202, "{:?}", submitted.json);
    let id = submitted.json["id"].as_i64().unwrap();
    let cut = |op: &Api| {
        let op = op.clone();
        async move {
            op.post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": "laser", "material_loaded": true}),
            )
            .await
        }
    };
    assert_eq!(cut(&op).await.status, 202);

    // The cable is pulled mid-cut: the job is interrupted saying so, the device shows the error.
    let since = Instant::now();
    let job = op
        .wait_job(id, "the unplugged cut to end", |j| j["state"] != "cutting")
        .await;
    assert!(since.elapsed() < BOUND, "ended after {:?}", since.elapsed());
    assert_eq!(job["state"], "interrupted", "{job}");
    let e = error_of(&job);
    assert!(e.contains("vanished") && e.contains("the material"), "{e}");
    assert!(!laser.mock().burns().is_empty(), "the fault came mid-cut");
    let (state, error) = device(&op.get("/api/v1/devices/laser").await);
    assert_eq!(state, "error");
    assert!(error.contains("vanished"), "{error}");

    // Reset while it is still unplugged: the port is opened again, which fails, so the laser is offline with a
    // message saying to plug it in, never idle on a dead link; a cut is refused.
    laser.unplug();
    let reset = op.post("/api/v1/devices/laser/reset", json!({})).await;
    assert_eq!(reset.status, 200, "{:?}", reset.json);
    let (state, error) = device(&reset);
    assert_eq!(state, "offline", "{:?}", reset.json);
    assert!(
        error.contains("ttyLASER")
            && error.contains("plugged in")
            && error.contains("reset it again"),
        "{error}"
    );
    assert_eq!(
        device(&op.get("/api/v1/devices/laser").await),
        (state, error),
        "still shown offline"
    );
    let refused = cut(&op).await;
    assert_eq!(refused.status, 503, "{:?}", refused.json);
    assert!(
        refused.json["message"]
            .as_str()
            .is_some_and(|m| m.contains("offline")),
        "{:?}",
        refused.json
    );

    // Plugged in again (a controller that works) and reset: idle, and the interrupted job cuts to the end.
    laser.plug_in(None);
    let reset = op.post("/api/v1/devices/laser/reset", json!({})).await;
    assert_eq!(
        (reset.status, device(&reset)),
        (200, ("idle".to_string(), String::new())),
        "{:?}",
        reset.json
    );
    assert_eq!(cut(&op).await.status, 202);
    let done = op.wait_state(id, "done").await;
    assert_eq!(done["pages_cut"], 1);
    let mock = laser.mock();
    assert!(
        mock.lines_received() > FAULT_LINE,
        "the whole page went to the new controller: {} lines",
        mock.lines_received()
    );
    assert!(mock.wait_still(Duration::from_secs(10)));
    assert!(!mock.laser_firing());
    assert_eq!(device(&op.get("/api/v1/devices/laser").await).0, "idle");
    let _ = tx.send(());
    let _ = tokio::time::timeout(Duration::from_secs(40), task).await;
    drop(laser.dir);
}
