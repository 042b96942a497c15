//! Two real `foldmold serve` processes sharing one PostgreSQL database, each with its own simulated cutter: jobs
//! submitted to either are generated once and cut on the device they were sent to (through either daemon), both
//! daemons' `/api/v1/events` streams show the whole workshop, and SIGKILLing one mid-cut leaves its job
//! `interrupted` (marked by the other once the lease runs out) while the other keeps serving.
//!
//! The server comes from `FOLDMOLD_TEST_POSTGRES`; each run makes and drops its own database. Without the variable
//! the test is skipped (it fails when `CI` is set).

#[allow(dead_code)]
#[path = "../../tests/src/lib.rs"]
mod support;

use foldmold_daemon::store::test_db::TestDatabase;
use serde_json::{json, Value};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use support::{box_obj, reached, squares_pattern, wait_healthy, Api, Events, Frame};

const BIN: &str = env!("CARGO_BIN_EXE_foldmold");

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A token made with `foldmold token create` in the shared database (given by `FOLDMOLD_DATABASE`).
fn token(url: &str, dir: &Path, name: &str, role: &str) -> String {
    let out = Command::new(BIN)
        .args([
            "token",
            "create",
            "--name",
            name,
            "--role",
            role,
            "--data-dir",
        ])
        .arg(dir)
        .env_remove("FOLDMOLD_CONFIG")
        .env("FOLDMOLD_DATABASE", url)
        .output()
        .expect("run foldmold token");
    assert!(
        out.status.success(),
        "token create: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines().last().unwrap().trim().to_string()
}

/// One `foldmold serve` with a data directory of its own, one sim cutter, and a 2 s lease.
struct Daemon {
    child: Child,
    base: String,
    _dir: tempfile::TempDir,
}

impl Daemon {
    async fn start(url: &str, daemon_id: &str, device: &str, speedup: f64) -> Daemon {
        let dir = tempfile::tempdir().unwrap();
        let port = free_port();
        let config = dir.path().join("foldmold.toml");
        std::fs::write(
            &config,
            format!(
                "listen = \"127.0.0.1:{port}\"\ndaemon_id = \"{daemon_id}\"\nlease_seconds = 2\n[log]\nformat = \"json\"\n\
                 [[devices]]\nkind = \"sim\"\nid = \"{device}\"\nspeedup = {speedup}\n"
            ),
        )
        .unwrap();
        let child = Command::new(BIN)
            .args(["serve", "--config"])
            .arg(&config)
            .arg("--data-dir")
            .arg(dir.path())
            .args(["--database", url])
            .env_remove("FOLDMOLD_CONFIG")
            .env_remove("FOLDMOLD_DATABASE")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.path().join("serve.log")).unwrap())
            .spawn()
            .expect("spawn foldmold serve");
        let base = format!("http://127.0.0.1:{port}");
        wait_healthy(&base).await;
        Daemon {
            child,
            base,
            _dir: dir,
        }
    }

    /// SIGKILL: no chance to clean up, no last heartbeat.
    fn kill9(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn id_of(reply: &support::Reply) -> i64 {
    assert_eq!(reply.status, 202, "{:?}", reply.json);
    reply.json["id"].as_i64().unwrap()
}

async fn history(api: &Api, id: i64) -> Vec<Value> {
    api.get(&format!("/api/v1/jobs/{id}/events")).await.json["events"]
        .as_array()
        .unwrap()
        .clone()
}

fn device_frame(frames: &[Frame], device: &str, text: &str) -> bool {
    frames.iter().any(|f| {
        f.event == "device"
            && f.data["subject_id"] == device
            && f.data["message"].as_str().is_some_and(|m| m.contains(text))
    })
}

async fn wait_until(what: &str, mut ok: impl AsyncFnMut() -> bool) {
    let start = Instant::now();
    while !ok().await {
        assert!(start.elapsed() < support::PATIENCE, "{what} never happened");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_daemons_share_one_queue_and_survive_each_other() {
    let Some(db) = TestDatabase::create("two_daemons_share_one_queue_and_survive_each_other").await
    else {
        return;
    };
    let tokens = tempfile::tempdir().unwrap();
    let maker = token(&db.url, tokens.path(), "ana", "maker");
    let operator = token(&db.url, tokens.path(), "olga", "operator");
    // Both sims run 20-50 times real speed: small sheets cut in a moment, a 280 mm square takes seconds.
    let a = Daemon::start(&db.url, "bench-a", "a-sim", 50.0).await;
    let mut b = Daemon::start(&db.url, "bench-b", "b-sim", 20.0).await;
    let (ana_a, ana_b) = (
        Api::new(&a.base, Some(&maker)),
        Api::new(&b.base, Some(&maker)),
    );
    let (op_a, op_b) = (
        Api::new(&a.base, Some(&operator)),
        Api::new(&b.base, Some(&operator)),
    );
    let mut sse_a: Events = op_a.events(Some(0)).await;
    let mut sse_b: Events = op_b.events(Some(0)).await;

    // Every daemon lists the whole workshop, each device with its daemon.
    let devices = op_a.get("/api/v1/devices").await.json;
    let shown: Vec<(String, String, String)> = devices["devices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            let s = |k: &str| d[k].as_str().unwrap_or("").to_string();
            (s("id"), s("daemon"), s("state"))
        })
        .collect();
    let expect = |first: &str| {
        let mut v = vec![
            (
                "a-sim".to_string(),
                "bench-a".to_string(),
                "idle".to_string(),
            ),
            (
                "b-sim".to_string(),
                "bench-b".to_string(),
                "idle".to_string(),
            ),
        ];
        if first == "b-sim" {
            v.reverse();
        }
        v
    };
    assert_eq!(shown, expect("a-sim"), "{devices}");
    let from_b: Vec<(String, String, String)> = op_b.get("/api/v1/devices").await.json["devices"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            let s = |k: &str| d[k].as_str().unwrap_or("").to_string();
            (s("id"), s("daemon"), s("state"))
        })
        .collect();
    assert_eq!(from_b, expect("b-sim"), "its own devices first");

    // Meshes submitted to either daemon are generated once, by one of them (the upload reaches the other
    // through the database).
    let m1 = id_of(
        &ana_a
            .submit_mesh("box.obj", box_obj(30.0, 20.0, 10.0), "{\"fit_size\": 40}")
            .await,
    );
    let m2 = id_of(
        &ana_b
            .submit_mesh("box.obj", box_obj(25.0, 25.0, 15.0), "{\"fit_size\": 40}")
            .await,
    );
    for id in [m1, m2] {
        op_b.wait_state(id, "ready").await;
        let claims = history(&op_a, id)
            .await
            .iter()
            .filter(|e| e["to"] == "generating")
            .count();
        assert_eq!(claims, 1, "job {id} generated once");
    }

    // Each cut is asked of the other daemon, naming a device: it runs on that device.
    let cut_on = |api: &Api, id: i64, device: &str| {
        let (api, device) = (api.clone(), device.to_string());
        async move {
            api.post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": device, "material_loaded": true}),
            )
            .await
        }
    };
    // Every sheet of each job, each asked of the daemon that does not drive the device.
    for (api, id, device) in [(&op_b, m1, "a-sim"), (&op_a, m2, "b-sim")] {
        loop {
            let before = api.job(id).await;
            if before["state"] == "done" {
                break;
            }
            let r = cut_on(api, id, device).await;
            assert_eq!(
                (r.status, r.json["state"].as_str()),
                (202, Some("cutting")),
                "{:?}",
                r.json
            );
            let cut = before["pages_cut"].as_i64().unwrap();
            api.wait_job(id, "a sheet cut", |j| {
                j["pages_cut"].as_i64().unwrap() > cut && j["state"] != "cutting"
            })
            .await;
        }
    }
    for (id, device) in [(m1, "a-sim"), (m2, "b-sim")] {
        let done = op_a.wait_state(id, "done").await;
        assert_eq!(done["device"], device);
        let starts: Vec<Value> = history(&op_b, id)
            .await
            .into_iter()
            .filter(|e| e["to"] == "cutting")
            .collect();
        assert_eq!(
            starts.len() as i64,
            done["pages"].as_i64().unwrap(),
            "one cut per sheet"
        );
        for started in starts {
            assert_eq!(started["actor"], "olga");
            assert!(started["message"]
                .as_str()
                .unwrap()
                .ends_with(&format!("on {device}")));
        }
    }

    // Both dashboards saw the whole workshop: both jobs made, cut on their devices, done.
    for (name, sse) in [("a", &mut sse_a), ("b", &mut sse_b)] {
        let frames = sse
            .until(&format!("both cuts on daemon {name}'s stream"), |f| {
                reached(f, m1, "done")
                    && reached(f, m2, "done")
                    && device_frame(f, "a-sim", &format!("cutting job {m1}"))
                    && device_frame(f, "b-sim", &format!("cutting job {m2}"))
            })
            .await;
        assert!(reached(&frames, m1, "ready") && reached(&frames, m2, "ready"));
        let ids: Vec<i64> = frames.iter().filter_map(|f| f.id).collect();
        assert!(
            ids.windows(2).all(|w| w[0] < w[1]),
            "in order on {name}: {ids:?}"
        );
    }

    // A long cut on b's device, asked of a; then b dies mid-cut.
    let long = id_of(&ana_a.submit_pattern(squares_pattern(1, 280.0)).await);
    let r = cut_on(&op_a, long, "b-sim").await;
    assert_eq!(
        (r.status, r.json["state"].as_str()),
        (202, Some("cutting")),
        "{:?}",
        r.json
    );
    op_a.wait_job(long, "cutting progress", |j| {
        j["progress"].as_f64().unwrap_or(0.0) > 0.0
    })
    .await;
    // a's dashboard shows the progress of b's cut (notes without ids, not stored).
    let start = Instant::now();
    loop {
        assert!(
            start.elapsed() < support::PATIENCE,
            "no progress of job {long} on a's stream"
        );
        if let Some(f) = sse_a.next(Duration::from_secs(1)).await {
            if f.event == "progress" && f.data["job"] == long {
                assert_eq!((f.id, f.data["device"].as_str()), (None, Some("b-sim")));
                break;
            }
        }
    }
    b.kill9();
    let killed = Instant::now();

    let interrupted = op_a
        .wait_job(long, "interrupted by a", |j| j["state"] != "cutting")
        .await;
    assert_eq!(interrupted["state"], "interrupted", "{interrupted}");
    assert!(
        interrupted["error"]
            .as_str()
            .unwrap()
            .contains("bench-b stopped answering"),
        "{interrupted}"
    );
    let waited = killed.elapsed();
    assert!(
        waited < Duration::from_secs(20),
        "a noticed the dead daemon within its lease and a heartbeat, not {waited:?}"
    );
    let changes: Vec<Value> = history(&op_a, long)
        .await
        .into_iter()
        .filter(|e| e["kind"] == "state")
        .collect();
    let last = changes.last().unwrap();
    assert_eq!(
        (
            last["actor"].as_str(),
            last["from"].as_str(),
            last["to"].as_str()
        ),
        (Some("system"), Some("cutting"), Some("interrupted"))
    );
    assert_eq!(
        history(&op_a, long)
            .await
            .iter()
            .filter(|e| e["to"] == "interrupted")
            .count(),
        1,
        "marked once"
    );
    wait_until("b-sim shown offline on a", async || {
        let d = op_a.get("/api/v1/devices/b-sim").await.json;
        d["state"] == "offline" && d["daemon"] == "bench-b"
    })
    .await;
    let frames = sse_a
        .until("the interruption on a's stream", |f| {
            reached(f, long, "interrupted") && device_frame(f, "b-sim", "stopped answering")
        })
        .await;
    assert!(!frames.is_empty());

    // A cut on the dead daemon's device is refused clearly; a keeps serving on its own device.
    let again = cut_on(&op_a, long, "b-sim").await;
    assert_eq!(
        (again.status, again.code()),
        (503, "device_unavailable"),
        "{:?}",
        again.json
    );
    assert!(
        again.json["message"].as_str().unwrap().contains("bench-b"),
        "{:?}",
        again.json
    );
    let after = id_of(&ana_a.submit_pattern(squares_pattern(1, 30.0)).await);
    let r = cut_on(&op_a, after, "a-sim").await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let done = op_a.wait_state(after, "done").await;
    assert_eq!(done["device"], "a-sim");
    let mesh = id_of(
        &ana_a
            .submit_mesh("box.obj", box_obj(20.0, 20.0, 20.0), "{}")
            .await,
    );
    op_a.wait_state(mesh, "ready").await;
    let reset = op_a.post("/api/v1/devices/b-sim/reset", json!({})).await;
    assert_eq!(reset.status, 409, "{:?}", reset.json);
    assert!(
        reset.json["message"]
            .as_str()
            .unwrap()
            .contains("daemon bench-b"),
        "{:?}",
        reset.json
    );
    drop(db);
}

#[test]
fn a_bad_or_unreachable_database_is_a_clear_error_without_the_password() {
    let dir = tempfile::tempdir().unwrap();
    let serve = |url: &str| {
        let out = Command::new(BIN)
            .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
            .arg(dir.path())
            .args(["--database", url])
            .env_remove("FOLDMOLD_CONFIG")
            .env_remove("FOLDMOLD_DATABASE")
            .output()
            .expect("run foldmold serve");
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).to_string()
    };
    let wrong = serve("mysql://fm:hunter2@127.0.0.1/x");
    assert!(
        wrong.contains("--database") && wrong.contains("neither sqlite:PATH nor postgres://"),
        "{wrong}"
    );
    assert!(!wrong.contains("hunter2"), "{wrong}");
    let port = free_port();
    let away = serve(&format!("postgres://fm:hunter2@127.0.0.1:{port}/x"));
    assert!(
        away.contains(&format!(
            "cannot open the PostgreSQL database postgres://fm:***@127.0.0.1:{port}/x"
        )),
        "{away}"
    );
    assert!(!away.contains("hunter2"), "{away}");
}

/// A dashboard post from `base`'s own origin with the maker's cookie; returns the status and `Location`.
async fn dashboard_post(
    base: &str,
    token: &str,
    path: &str,
    form: reqwest::multipart::Form,
) -> (u16, String, String) {
    let http = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let r = http
        .post(format!("{base}{path}"))
        .header("cookie", format!("foldmold_token={token}"))
        .header("origin", base)
        .multipart(form)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    let location = r
        .headers()
        .get("location")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    (status, location, r.text().await.unwrap_or_default())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_job_is_edited_and_resubmitted_and_retried_through_another_daemon() {
    let test = "a_failed_job_is_edited_and_resubmitted_and_retried_through_another_daemon";
    let Some(db) = TestDatabase::create(test).await else {
        return;
    };
    let tokens = tempfile::tempdir().unwrap();
    let maker = token(&db.url, tokens.path(), "ana", "maker");
    let a = Daemon::start(&db.url, "bench-a", "a-sim", 50.0).await;
    let b = Daemon::start(&db.url, "bench-b", "b-sim", 50.0).await;
    let (ana_a, ana_b) = (
        Api::new(&a.base, Some(&maker)),
        Api::new(&b.base, Some(&maker)),
    );
    // Submitted to daemon a, too large for its sheet: it fails. Daemon b has never seen the upload.
    let failed = id_of(
        &ana_a
            .submit_mesh(
                "cube.obj",
                box_obj(40.0, 40.0, 40.0),
                r#"{"fit_size": 2000, "sheet": "a4", "ribs": [0, 0, 0]}"#,
            )
            .await,
    );
    ana_a.wait_state(failed, "failed").await;
    // Daemon b's job page gives the model's size, read from the store's copy of the upload.
    let http = reqwest::Client::new();
    let page = http
        .get(format!("{}/jobs/{failed}", b.base))
        .header("cookie", format!("foldmold_token={maker}"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        page.contains("The model as uploaded is 40.0 × 40.0 × 40.0"),
        "{page}"
    );
    // Edit and resubmit through daemon b, with no file chosen: the upload is the store's.
    let form = reqwest::multipart::Form::new()
        .part(
            "mesh",
            reqwest::multipart::Part::bytes(Vec::new()).file_name(""),
        )
        .text("from_job", failed.to_string())
        .text("sheet", "a4")
        .text("material", "cardstock")
        .text("joint", "glue_tab")
        .text("ribs_x", "0")
        .text("ribs_y", "0")
        .text("ribs_z", "0")
        .text("fit_size", "80");
    let (status, location, body) = dashboard_post(&b.base, &maker, "/submit", form).await;
    assert_eq!(status, 303, "{body}");
    let again: i64 = location
        .strip_prefix("/jobs/")
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("a job page: {location:?}"));
    let job = ana_b.wait_state(again, "ready").await;
    assert_eq!(job["mesh"]["file"], "cube.obj");
    assert_eq!(job["settings"]["fit_size"], 80.0);
    // "Try again as it was" through daemon b too: the same upload and settings, so it fails the same way.
    let (status, location, body) = dashboard_post(
        &b.base,
        &maker,
        &format!("/jobs/{failed}/retry"),
        reqwest::multipart::Form::new(),
    )
    .await;
    assert_eq!(status, 303, "{body}");
    let retried: i64 = location
        .strip_prefix("/jobs/")
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("a job page: {location:?}"));
    assert_ne!(retried, failed);
    let job = ana_b.wait_state(retried, "failed").await;
    assert_eq!(
        job["mesh"]["sha256"],
        ana_a.job(failed).await["mesh"]["sha256"]
    );
}
