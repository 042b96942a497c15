//! Helpers shared by the end-to-end tests: a daemon on a free port with a temporary data directory and simulated
//! cutters, tokens, an HTTP client, an SSE reader, and small meshes and patterns.
//!
//! The same helpers serve the tests that run the real `foldmold` binary (`daemon/tests/`), which include this
//! file's HTTP parts by path.
#![deny(missing_docs)]

use foldmold_daemon::model::Role;
use foldmold_daemon::{Config, Store};
use foldmold_drivers::sim::{SimCutter, SimWatch};
use futures::StreamExt;
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// How long a helper waits for something before failing the test.
pub const PATIENCE: Duration = Duration::from_secs(30);

/// A daemon running in this process.
pub struct TestDaemon {
    /// `http://127.0.0.1:PORT`.
    pub base: String,
    /// The data directory (removed when dropped).
    pub dir: tempfile::TempDir,
    /// The simulated cutters by id, with a handle on what each cut.
    pub sims: Vec<(String, SimWatch)>,
    /// The mock Cameo 4 (device id `cameo`), when asked for.
    pub cameo: Option<foldmold_drivers::mock::cameo::MockCameo>,
    /// The mock GRBL laser (device id `laser`), when asked for.
    pub grbl: Option<foldmold_drivers::mock::grbl::MockGrbl>,
    /// The configuration it runs with.
    pub config: Config,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: Option<tokio::task::JoinHandle<Result<(), foldmold_daemon::ServeError>>>,
}

/// How to start a test daemon.
#[derive(Debug, Clone)]
pub struct Options {
    /// Simulated cutters: id and speed-up.
    pub sims: Vec<(String, f64)>,
    /// TOML for the rest of the configuration (limits, ...); `data_dir` and devices are set by the helper.
    pub toml: String,
    /// Add a strict mock GRBL laser as device `laser` (a 400 × 300 mm bed, moves 200 times real speed).
    pub grbl: bool,
    /// Add a strict mock Cameo 4 as device `cameo` (runs 1000 times real speed).
    pub cameo: bool,
    /// Faults the mock GRBL produces.
    pub grbl_faults: foldmold_drivers::mock::grbl::Faults,
    /// The database URL (`postgres://...`); SQLite in the data directory when `None`.
    pub database: Option<String>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            sims: vec![("sim-a".into(), 20.0), ("sim-b".into(), 20.0)],
            toml: String::new(),
            grbl: false,
            cameo: false,
            grbl_faults: Default::default(),
            database: None,
        }
    }
}

impl TestDaemon {
    /// Starts a daemon on a free port of 127.0.0.1 with a new data directory.
    pub async fn start(options: Options) -> TestDaemon {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut config = Config::from_toml(&options.toml).expect("test configuration");
        config.data_dir = dir.path().to_path_buf();
        if config.generator.is_none() {
            config.generator = Some(generator());
        }
        if options.database.is_some() {
            config.database = options.database.clone();
        }
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind");
        let base = format!("http://{}", listener.local_addr().expect("addr"));
        let mut sims = Vec::new();
        let mut cutters: Vec<(String, Box<dyn foldmold_drivers::Cutter>)> = Vec::new();
        for (id, speedup) in options.sims {
            let sim = SimCutter::new(speedup);
            sims.push((id.clone(), sim.watch()));
            cutters.push((id, Box::new(sim)));
        }
        let mut cameo = None;
        if options.cameo {
            use foldmold_drivers::gpgl::GpglOptions;
            use foldmold_drivers::mock::cameo::{MockCameo, MockConfig};
            let model = foldmold_drivers::gpgl::model::by_name("cameo4").expect("cameo4 model");
            let mock = MockCameo::new(model, MockConfig::default());
            let options = GpglOptions {
                poll_interval: Duration::from_millis(5),
                write_timeout: Duration::from_secs(5),
                status_timeout: Duration::from_secs(1),
                query_timeout: Duration::from_millis(200),
                idle_timeout: Duration::from_secs(20),
                chunk_bytes: 1024,
            };
            cutters.push(("cameo".into(), Box::new(mock.cutter(options))));
            cameo = Some(mock);
        }
        let mut grbl = None;
        if options.grbl {
            use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
            use foldmold_drivers::mock::grbl::{MockConfig, MockGrbl};
            let (mock, link) = MockGrbl::in_process(MockConfig {
                motion_speedup: 200.0,
                faults: options.grbl_faults.clone(),
                ..MockConfig::default()
            });
            let options = GrblOptions {
                id: "laser".into(),
                banner_wait: Duration::from_millis(400),
                poll_interval: Duration::from_millis(40),
                ..GrblOptions::default()
            };
            let cutter = tokio::task::spawn_blocking(move || GrblCutter::connect(link, options))
                .await
                .expect("connect thread")
                .expect("the mock GRBL answers");
            cutters.push(("laser".into(), Box::new(cutter)));
            grbl = Some(mock);
        }
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(foldmold_daemon::serve_with_cutters(
            listener,
            config.clone(),
            cutters,
            async move {
                let _ = rx.await;
            },
        ));
        let daemon = TestDaemon {
            base,
            dir,
            sims,
            cameo,
            grbl,
            config,
            stop: Some(tx),
            task: Some(task),
        };
        wait_healthy(&daemon.base).await;
        daemon
    }

    /// Makes a token for a person in the daemon's store.
    pub async fn token(&self, name: &str, role: Role) -> String {
        if self.config.database.is_none() {
            return make_token(self.dir.path(), name, role).await;
        }
        let store = foldmold_daemon::open_store(&self.config)
            .await
            .expect("store");
        let token = foldmold_daemon::auth::new_token();
        store
            .create_person(name, role, &foldmold_daemon::auth::hash_token(&token))
            .await
            .expect("person");
        token
    }

    /// A client that sends `token`.
    pub fn client(&self, token: &str) -> Api {
        Api::new(&self.base, Some(token))
    }

    /// What a simulated cutter has cut.
    pub fn sim(&self, id: &str) -> &SimWatch {
        &self
            .sims
            .iter()
            .find(|(i, _)| i == id)
            .expect("no such sim")
            .1
    }

    /// Stops the daemon as SIGTERM would, waits for it and hands back its data directory.
    pub async fn stop(mut self) -> tempfile::TempDir {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(task) = self.task.take() {
            task.await
                .expect("daemon task")
                .expect("daemon stopped cleanly");
        }
        self.dir
    }
}

/// The pattern maker a daemon running inside a test (or tool) process runs for each job: `generate-child` (this
/// crate's binary) or `foldmold`, found next to the running executable (`target/PROFILE/` or its `deps/`).
pub fn generator() -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    let dirs: Vec<&std::path::Path> = exe.ancestors().skip(1).take(2).collect();
    for dir in &dirs {
        for name in ["generate-child", "foldmold"] {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return candidate;
            }
        }
    }
    panic!(
        "no generate-child or foldmold binary next to {}: build them (cargo build -p foldmold-tests --bins)",
        exe.display()
    )
}

/// Makes a token directly in the store of a data directory.
pub async fn make_token(data_dir: &std::path::Path, name: &str, role: Role) -> String {
    let store = foldmold_daemon::SqliteStore::open(&data_dir.join("foldmold.db"))
        .await
        .expect("store");
    let token = foldmold_daemon::auth::new_token();
    store
        .create_person(name, role, &foldmold_daemon::auth::hash_token(&token))
        .await
        .expect("person");
    token
}

/// The options of a test on PostgreSQL: `options` with a fresh database (dropped with the guard) on the server
/// `FOLDMOLD_TEST_POSTGRES` names; `None` means the test is skipped (it panics instead when `CI` is set).
pub async fn on_postgres(
    test: &str,
    options: Options,
) -> Option<(Options, foldmold_daemon::store::test_db::TestDatabase)> {
    let db = foldmold_daemon::store::test_db::TestDatabase::create(test).await?;
    Some((
        Options {
            database: Some(db.url.clone()),
            ..options
        },
        db,
    ))
}

/// Waits until `/healthz` answers.
pub async fn wait_healthy(base: &str) {
    let client = reqwest::Client::new();
    let start = Instant::now();
    loop {
        if let Ok(r) = client.get(format!("{base}/healthz")).send().await {
            if r.status() == 200 {
                return;
            }
        }
        assert!(
            start.elapsed() < PATIENCE,
            "the daemon at {base} did not come up"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// A JSON API client.
#[derive(Debug, Clone)]
pub struct Api {
    /// The underlying client.
    pub http: reqwest::Client,
    /// `http://127.0.0.1:PORT`.
    pub base: String,
    token: Option<String>,
}

/// A response: status, headers and body (JSON when it parses).
#[derive(Debug, Clone)]
pub struct Reply {
    /// HTTP status.
    pub status: u16,
    /// The `Location` header.
    pub location: Option<String>,
    /// The content type.
    pub content_type: String,
    /// The body as JSON (`Null` when it is not JSON).
    pub json: Value,
    /// The raw body.
    pub bytes: Vec<u8>,
}

impl Reply {
    /// The body's `error` code.
    pub fn code(&self) -> &str {
        self.json["error"].as_str().unwrap_or("")
    }
}

impl Api {
    /// A client for `base`, sending `token` if given.
    pub fn new(base: &str, token: Option<&str>) -> Api {
        Api {
            http: reqwest::Client::new(),
            base: base.to_string(),
            token: token.map(str::to_string),
        }
    }

    fn req(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let r = self.http.request(method, format!("{}{path}", self.base));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    async fn send(r: reqwest::RequestBuilder) -> Reply {
        let resp = r.send().await.expect("request");
        let status = resp.status().as_u16();
        let location = resp
            .headers()
            .get("location")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let content_type = resp
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        let bytes = resp.bytes().await.expect("body").to_vec();
        let json = serde_json::from_slice(&bytes).unwrap_or(Value::Null);
        Reply {
            status,
            location,
            content_type,
            json,
            bytes,
        }
    }

    /// `GET path`.
    pub async fn get(&self, path: &str) -> Reply {
        Self::send(self.req(reqwest::Method::GET, path)).await
    }

    /// `DELETE path`.
    pub async fn delete(&self, path: &str) -> Reply {
        Self::send(self.req(reqwest::Method::DELETE, path)).await
    }

    /// `POST path` with a JSON body.
    pub async fn post(&self, path: &str, body: Value) -> Reply {
        Self::send(self.req(reqwest::Method::POST, path).json(&body)).await
    }

    /// `POST path` with a raw body and content type.
    pub async fn post_raw(&self, path: &str, content_type: &str, body: Vec<u8>) -> Reply {
        Self::send(
            self.req(reqwest::Method::POST, path)
                .header("content-type", content_type)
                .body(body),
        )
        .await
    }

    /// Submits a mesh with settings JSON (multipart).
    pub async fn submit_mesh(&self, file_name: &str, bytes: Vec<u8>, settings: &str) -> Reply {
        let form = reqwest::multipart::Form::new()
            .part(
                "mesh",
                reqwest::multipart::Part::bytes(bytes).file_name(file_name.to_string()),
            )
            .text("settings", settings.to_string());
        Self::send(
            self.req(reqwest::Method::POST, "/api/v1/jobs")
                .multipart(form),
        )
        .await
    }

    /// Submits a ready pattern as JSON.
    pub async fn submit_pattern(&self, pattern: Value) -> Reply {
        self.post("/api/v1/jobs", json!({ "pattern": pattern }))
            .await
    }

    /// A job.
    pub async fn job(&self, id: i64) -> Value {
        let r = self.get(&format!("/api/v1/jobs/{id}")).await;
        assert_eq!(r.status, 200, "GET job {id}: {:?}", r.json);
        r.json
    }

    /// Waits until a job is in `state` (fails on any end state that is not it).
    pub async fn wait_state(&self, id: i64, state: &str) -> Value {
        let start = Instant::now();
        loop {
            let job = self.job(id).await;
            let now = job["state"].as_str().unwrap_or("").to_string();
            if now == state {
                return job;
            }
            let end = ["done", "failed", "cancelled", "interrupted"];
            assert!(
                !end.contains(&now.as_str()),
                "job {id} ended {now} while waiting for {state}: {job}"
            );
            assert!(
                start.elapsed() < PATIENCE,
                "job {id} is still {now}, not {state}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits until a condition on a job holds.
    pub async fn wait_job(&self, id: i64, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let job = self.job(id).await;
            if ok(&job) {
                return job;
            }
            assert!(
                start.elapsed() < PATIENCE,
                "job {id}: {what} never happened: {job}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Opens `/api/v1/events`, replaying after `last_event_id` when given.
    pub async fn events(&self, last_event_id: Option<i64>) -> Events {
        let mut r = self.req(reqwest::Method::GET, "/api/v1/events");
        if let Some(id) = last_event_id {
            r = r.header("Last-Event-ID", id.to_string());
        }
        let resp = r.send().await.expect("events");
        assert_eq!(resp.status(), 200, "GET /api/v1/events");
        Events {
            stream: Box::pin(resp.bytes_stream()),
            buffer: String::new(),
        }
    }
}

/// One server-sent event.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Its id (stored events only).
    pub id: Option<i64>,
    /// Its name: `job`, `device` or `progress`.
    pub event: String,
    /// Its data as JSON.
    pub data: Value,
}

impl Frame {
    /// Whether this is an event of job `id`.
    pub fn is_about(&self, id: i64) -> bool {
        self.data["subject"] == "job"
            && self.data["subject_id"].as_str() == Some(id.to_string().as_str())
    }
}

type ByteStream =
    std::pin::Pin<Box<dyn futures::Stream<Item = reqwest::Result<bytes::Bytes>> + Send>>;

/// A reader of an event stream.
pub struct Events {
    stream: ByteStream,
    buffer: String,
}

impl Events {
    /// The next event (keep-alive comments skipped), or `None` when the stream ends or nothing comes in time.
    pub async fn next(&mut self, within: Duration) -> Option<Frame> {
        let deadline = tokio::time::Instant::now() + within;
        loop {
            if let Some(end) = self.buffer.find("\n\n") {
                let block: String = self.buffer.drain(..end + 2).collect();
                let mut frame = Frame {
                    id: None,
                    event: "message".into(),
                    data: Value::Null,
                };
                let mut data = String::new();
                for line in block.lines() {
                    if let Some(v) = line.strip_prefix("id:") {
                        frame.id = v.trim().parse().ok();
                    } else if let Some(v) = line.strip_prefix("event:") {
                        frame.event = v.trim().to_string();
                    } else if let Some(v) = line.strip_prefix("data:") {
                        data.push_str(v.trim_start());
                    }
                }
                if data.is_empty() && frame.id.is_none() {
                    continue;
                }
                frame.data = serde_json::from_str(&data).unwrap_or(Value::String(data));
                return Some(frame);
            }
            match tokio::time::timeout_at(deadline, self.stream.next()).await {
                Ok(Some(Ok(chunk))) => self.buffer.push_str(&String::from_utf8_lossy(&chunk)),
                _ => return None,
            }
        }
    }

    /// Reads stored events until `done` holds for the ones read (progress notes skipped); returns them all.
    pub async fn until(&mut self, what: &str, done: impl Fn(&[Frame]) -> bool) -> Vec<Frame> {
        let mut seen = Vec::new();
        let start = Instant::now();
        while !done(&seen) {
            assert!(
                start.elapsed() < PATIENCE,
                "never saw {what}; saw {seen:#?}"
            );
            if let Some(f) = self.next(Duration::from_secs(1)).await {
                if f.id.is_some() {
                    seen.push(f);
                }
            }
        }
        seen
    }
}

/// Whether the frames include job `id` reaching `state`.
pub fn reached(frames: &[Frame], id: i64, state: &str) -> bool {
    frames
        .iter()
        .any(|f| f.event == "job" && f.is_about(id) && f.data["to"] == state)
}

/// An axis-aligned box as a quad OBJ, `x × y × z` mm.
pub fn box_obj(x: f64, y: f64, z: f64) -> Vec<u8> {
    let mut s = String::from("# box\n");
    for (a, b, c) in [
        (0., 0., 0.),
        (x, 0., 0.),
        (x, y, 0.),
        (0., y, 0.),
        (0., 0., z),
        (x, 0., z),
        (x, y, z),
        (0., y, z),
    ] {
        s.push_str(&format!("v {a} {b} {c}\n"));
    }
    for f in [
        "1 4 3 2", "5 6 7 8", "1 2 6 5", "2 3 7 6", "3 4 8 7", "4 1 5 8",
    ] {
        s.push_str(&format!("f {f}\n"));
    }
    s.into_bytes()
}

/// A ready pattern with one square piece per page (scored across, cut around).
pub fn squares_pattern(pages: usize, side_mm: f64) -> Value {
    let mut pieces = Vec::new();
    let mut paths = Vec::new();
    for page in 0..pages {
        let (a, b) = (20.0, 20.0 + side_mm);
        let outline = json!([[a, a], [b, a], [b, b], [a, b]]);
        let id = format!("P{page}");
        pieces.push(
            json!({ "id": id, "kind": "island", "page": page, "outline": outline, "holes": [] }),
        );
        paths.push(json!({ "page": page, "kind": "score", "piece": id, "closed": false, "points": [[a, (a + b) / 2.0], [b, (a + b) / 2.0]] }));
        paths.push(
            json!({ "page": page, "kind": "cut", "piece": id, "closed": true, "points": outline }),
        );
    }
    json!({
        "schema": "foldmold.pattern/1",
        "units": "mm",
        "mesh": { "file": "squares", "vertices": 0, "faces": 0, "scale": 1.0, "offset": 0.0 },
        "sheet": { "name": "cameo-12x12", "width": 304.8, "height": 304.8, "margin": 5.0 },
        "material": { "name": "chipboard", "thickness": 0.6 },
        "pages": pages,
        "pieces": pieces,
        "paths": paths,
        "warnings": [{ "code": "test-warning", "message": "made by the tests" }]
    })
}
