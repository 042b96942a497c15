//! Kill -9 soak: the real `foldmold serve` binary is SIGKILLed at random points of 50 jobs and restarted each
//! time; nothing may be lost, duplicated or cut twice.
//!
//! Three makers submit meshes and ready patterns, an operator starts cuts on every `ready` and `interrupted` job
//! on two fast simulated cutters, and the daemon is killed (seeded RNG; the seed is printed, set `SOAK_SEED` to
//! replay one) during an upload, during a generation, during a cut, right after a stored transition, or at a
//! random moment. Each simulated cutter appends a line to a cut log, fsynced, at the start and end of each cut
//! (`cut_log` in its device configuration), which survives the kills.
//!
//! While the daemon is dead the store is opened read-only and checked: `PRAGMA integrity_check`, every job a
//! `202` answered exists once with the content sent, nothing exists that was refused, event ids increase and
//! every event seen before is still there unchanged, every job's last state event names its state, and every
//! cut started in the last run matches an operator's cut request of that run (device, job, page). After each
//! restart: jobs that were `generating` went back to `queued` (or, generating at an earlier kill too, are
//! `failed` as poison jobs, not tried a third time), jobs that were `cutting` are `interrupted`, and no cut
//! started by itself. At the end every job but the poison jobs is `done` and no page was started again after it
//! was cut whole.
//!
//! It lives in the `foldmold` package because only here does Cargo name the binary (`CARGO_BIN_EXE_foldmold`).

#[allow(dead_code)]
#[path = "../../tests/src/lib.rs"]
mod support;

use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_daemon::files::sha256_hex;
use foldmold_daemon::model::Role;
use foldmold_drivers::sim::plan_fingerprint;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use sqlx::sqlite::SqliteConnectOptions;
use sqlx::{Connection, Row};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_foldmold");
/// Accepted submissions to reach.
const JOBS: usize = 50;
/// SIGKILLs before the last run, which drives every job to `done`.
const KILLS: usize = 12;
const DEVICES: [&str; 2] = ["sim-a", "sim-b"];
const MAKERS: [&str; 3] = ["ana", "bo", "cy"];
/// The whole soak must end within this (it takes about a minute on 2 busy cores).
const BUDGET: Duration = Duration::from_secs(110);

// ---- the daemon process ----

struct Daemon {
    child: Child,
    base: String,
}

impl Daemon {
    async fn start(dir: &Path) -> Daemon {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let mut toml = format!(
            "listen = \"127.0.0.1:{port}\"\n[log]\nformat = \"json\"\n[limits]\nmax_queued_jobs = 500\n"
        );
        for d in DEVICES {
            toml.push_str(&format!(
                "[[devices]]\nkind = \"sim\"\nid = \"{d}\"\nspeedup = 200\ncut_log = \"{}\"\n",
                cut_log(dir, d).display()
            ));
        }
        let config = dir.join("foldmold.toml");
        std::fs::write(&config, toml).unwrap();
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("serve.log"))
            .unwrap();
        let child = Command::new(BIN)
            .args(["serve", "--config", config.to_str().unwrap()])
            .args(["--data-dir", dir.to_str().unwrap()])
            .env_remove("FOLDMOLD_CONFIG")
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("spawn foldmold serve");
        let base = format!("http://127.0.0.1:{port}");
        support::wait_healthy(&base).await;
        Daemon { child, base }
    }

    fn kill9(mut self) {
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

fn cut_log(dir: &Path, device: &str) -> PathBuf {
    dir.join(format!("cuts-{device}.log"))
}

// ---- what the clients did ----

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Sent, no answer yet (an answer lost to a kill leaves it so: it may or may not have happened).
    Pending,
    /// `202`.
    Accepted,
    /// Any other status: it did not happen.
    Refused(u16),
}

#[derive(Debug, Clone)]
struct Submission {
    /// SHA-256 of the mesh bytes, or of the stored pattern document.
    key: String,
    owner: String,
    is_mesh: bool,
    id: Option<i64>,
    outcome: Outcome,
}

#[derive(Debug, Clone)]
struct CutRequest {
    run: usize,
    device: String,
    job: i64,
    page: i64,
    outcome: Outcome,
}

#[derive(Debug, Default)]
struct Ledger {
    submissions: Vec<Submission>,
    cuts: Vec<CutRequest>,
}

type Shared = Arc<Mutex<Ledger>>;

fn ledger(l: &Shared) -> std::sync::MutexGuard<'_, Ledger> {
    l.lock().unwrap_or_else(|p| p.into_inner())
}

fn http() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(20))
        .build()
        .unwrap()
}

async fn answer(r: reqwest::RequestBuilder) -> Result<(u16, Value), reqwest::Error> {
    let resp = r.send().await?;
    let status = resp.status().as_u16();
    let body = resp.bytes().await?;
    Ok((status, serde_json::from_slice(&body).unwrap_or(Value::Null)))
}

/// What a maker sends.
enum Work {
    Mesh {
        name: String,
        bytes: Vec<u8>,
        settings: String,
    },
    Pattern(Value),
}

impl Work {
    fn key(&self) -> String {
        match self {
            Work::Mesh { bytes, .. } => sha256_hex(bytes),
            Work::Pattern(p) => {
                let stored = Pattern::from_json(&p.to_string()).unwrap().to_json();
                sha256_hex(stored.as_bytes())
            }
        }
    }
}

/// Job `n`'s work: mostly small boxes (each a different size) and one-page square patterns.
fn small_work(n: usize) -> Work {
    if n % 3 == 2 {
        Work::Pattern(support::squares_pattern(1, 20.0 + n as f64))
    } else {
        let mut bytes =
            support::box_obj(20.0 + n as f64, 15.0 + (n % 7) as f64, 8.0 + (n % 5) as f64);
        bytes.extend_from_slice(format!("# soak job {n}\n").as_bytes());
        Work::Mesh {
            name: format!("box-{n}.obj"),
            bytes,
            settings: "{}".into(),
        }
    }
}

/// A sphere slow enough to generate that a kill lands during it.
fn slow_work(n: usize) -> Work {
    let mut bytes = sphere_obj(30, 60);
    bytes.extend_from_slice(format!("# soak job {n}\n").as_bytes());
    Work::Mesh {
        name: format!("sphere-{n}.obj"),
        bytes,
        settings: format!("{{\"fit_size\": {}}}", 40 + n),
    }
}

/// A small box padded with comment lines to several MiB, so a kill lands during its upload.
fn big_upload(n: usize) -> Work {
    let mut bytes = support::box_obj(25.0 + n as f64, 12.0, 9.0);
    bytes.extend_from_slice(format!("# soak job {n}\n").as_bytes());
    let pad = format!("# {}\n", "x".repeat(1000));
    for _ in 0..6000 {
        bytes.extend_from_slice(pad.as_bytes());
    }
    Work::Mesh {
        name: format!("padded-{n}.obj"),
        bytes,
        settings: "{}".into(),
    }
}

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

/// Sends one submission, writing it in the ledger before it goes out and its answer when it comes.
async fn submit(base: &str, token: &str, owner: &str, work: Work, ledger_: &Shared) {
    let slot = {
        let mut l = ledger(ledger_);
        l.submissions.push(Submission {
            key: work.key(),
            owner: owner.into(),
            is_mesh: matches!(work, Work::Mesh { .. }),
            id: None,
            outcome: Outcome::Pending,
        });
        l.submissions.len() - 1
    };
    let req = http()
        .post(format!("{base}/api/v1/jobs"))
        .bearer_auth(token);
    let req = match work {
        Work::Mesh {
            name,
            bytes,
            settings,
        } => req.multipart(
            reqwest::multipart::Form::new()
                .part(
                    "mesh",
                    reqwest::multipart::Part::bytes(bytes).file_name(name),
                )
                .text("settings", settings),
        ),
        Work::Pattern(p) => req.json(&json!({ "pattern": p })),
    };
    if let Ok((status, body)) = answer(req).await {
        let mut l = ledger(ledger_);
        let s = &mut l.submissions[slot];
        if status == 202 {
            s.outcome = Outcome::Accepted;
            s.id = body["id"].as_i64();
            assert!(s.id.is_some(), "a 202 names the job: {body}");
        } else {
            s.outcome = Outcome::Refused(status);
        }
    }
}

fn accepted(l: &Shared) -> usize {
    ledger(l)
        .submissions
        .iter()
        .filter(|s| s.outcome == Outcome::Accepted)
        .count()
}

/// Submits small jobs, one every 30–150 ms, until `JOBS` are accepted.
async fn makers(
    base: String,
    tokens: Vec<(String, String)>,
    next: Arc<Mutex<usize>>,
    l: Shared,
    seed: u64,
) {
    let mut rng = StdRng::seed_from_u64(seed);
    while accepted(&l) < JOBS {
        let n = {
            let mut g = next.lock().unwrap();
            *g += 1;
            *g
        };
        let (owner, token) = &tokens[rng.random_range(0..tokens.len())];
        submit(&base, token, owner, small_work(n), &l).await;
        tokio::time::sleep(Duration::from_millis(rng.random_range(30..150))).await;
    }
}

/// The operator: starts a cut on every idle device for each ready or interrupted job, oldest first.
async fn operator(base: String, token: String, run: usize, l: Shared) {
    let client = http();
    loop {
        tokio::time::sleep(Duration::from_millis(25)).await;
        let Ok((200, jobs)) = answer(
            client
                .get(format!("{base}/api/v1/jobs?limit=500"))
                .bearer_auth(&token),
        )
        .await
        else {
            continue;
        };
        let Ok((200, devices)) = answer(
            client
                .get(format!("{base}/api/v1/devices"))
                .bearer_auth(&token),
        )
        .await
        else {
            continue;
        };
        // A request that met a busy device waits in its queue (202, not cutting): the head of an idle device's
        // queue goes first, as an operator would take it; other idle devices take the oldest waiting job.
        let mut idle: Vec<String> = Vec::new();
        let mut picks: Vec<(String, i64)> = Vec::new();
        for d in devices["devices"].as_array().unwrap() {
            if d["state"] != "idle" {
                continue;
            }
            let id = d["id"].as_str().unwrap().to_string();
            match d["queue"]
                .as_array()
                .and_then(|q| q.first())
                .and_then(|j| j.as_i64())
            {
                Some(head) => picks.push((id, head)),
                None => idle.push(id),
            }
        }
        let queued: BTreeSet<i64> = devices["devices"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|d| d["queue"].as_array().cloned().unwrap_or_default())
            .filter_map(|j| j.as_i64())
            .collect();
        for job in jobs["jobs"].as_array().unwrap() {
            let id = job["id"].as_i64().unwrap();
            if !(job["state"] == "ready" || job["state"] == "interrupted") || queued.contains(&id) {
                continue;
            }
            let Some(device) = idle.pop() else { break };
            picks.push((device, id));
        }
        for (device, id) in picks {
            let Some(job) = jobs["jobs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|j| j["id"] == id)
            else {
                continue;
            };
            if !(job["state"] == "ready" || job["state"] == "interrupted") {
                continue;
            }
            let pages = job["pages"].as_i64().unwrap_or(1);
            let page = job["pages_cut"].as_i64().unwrap_or(0).min(pages - 1);
            let slot = {
                let mut g = ledger(&l);
                g.cuts.push(CutRequest {
                    run,
                    device: device.clone(),
                    job: id,
                    page,
                    outcome: Outcome::Pending,
                });
                g.cuts.len() - 1
            };
            let sent = answer(
                client
                    .post(format!("{base}/api/v1/jobs/{id}/cut"))
                    .bearer_auth(&token)
                    .json(&json!({"device": device, "material_loaded": true, "page": page})),
            )
            .await;
            if let Ok((status, _)) = sent {
                ledger(&l).cuts[slot].outcome = if status == 202 {
                    Outcome::Accepted
                } else {
                    Outcome::Refused(status)
                };
            }
        }
    }
}

// ---- the store, read while the daemon is dead ----

#[derive(Debug, Clone, PartialEq)]
struct StoredJob {
    id: i64,
    state: String,
    owner: String,
    key: Option<String>,
    pattern: Option<String>,
    pages: Option<i64>,
    pages_cut: i64,
    error: Option<String>,
}

impl StoredJob {
    /// Failed for having been generating during two crashes of the daemon (a poison job, not tried again).
    fn poisoned(&self) -> bool {
        self.state == "failed" && self.error.as_deref() == Some(foldmold_daemon::store::POISONED)
    }
}

type StoredEvent = (
    i64,
    String,
    String,
    String,
    String,
    Option<String>,
    Option<String>,
);

struct Snapshot {
    jobs: Vec<StoredJob>,
    events: Vec<StoredEvent>,
}

async fn read_store(dir: &Path) -> Snapshot {
    let options = SqliteConnectOptions::new()
        .filename(dir.join("foldmold.db"))
        .read_only(true);
    let mut db = sqlx::SqliteConnection::connect_with(&options)
        .await
        .expect("open the store read-only");
    let check: Vec<String> = sqlx::query("PRAGMA integrity_check")
        .fetch_all(&mut db)
        .await
        .unwrap()
        .iter()
        .map(|r| r.get(0))
        .collect();
    assert_eq!(check, ["ok"], "PRAGMA integrity_check");
    let jobs = sqlx::query(
        "SELECT id, state, owner, mesh_sha256, pattern_sha256, pages, pages_cut, error FROM jobs ORDER BY id",
    )
    .fetch_all(&mut db)
    .await
    .unwrap()
    .iter()
    .map(|r| {
        let mesh: Option<String> = r.get("mesh_sha256");
        let pattern: Option<String> = r.get("pattern_sha256");
        StoredJob {
            id: r.get("id"),
            state: r.get("state"),
            owner: r.get("owner"),
            key: mesh.or_else(|| pattern.clone()),
            pattern,
            pages: r.get("pages"),
            pages_cut: r.get("pages_cut"),
            error: r.get("error"),
        }
    })
    .collect();
    let events = sqlx::query(
        "SELECT id, at, actor, subject, subject_id, kind, to_state FROM events ORDER BY rowid",
    )
    .fetch_all(&mut db)
    .await
    .unwrap()
    .iter()
    .map(|r| {
        (
            r.get("id"),
            r.get("at"),
            r.get("actor"),
            r.get("subject"),
            r.get("subject_id"),
            r.get("kind"),
            r.get("to_state"),
        )
    })
    .collect();
    db.close().await.unwrap();
    Snapshot { jobs, events }
}

/// One line of a cut log.
#[derive(Debug, Clone, PartialEq)]
struct LogLine {
    start: bool,
    fingerprint: String,
    complete: bool,
}

fn read_cut_log(dir: &Path, device: &str) -> Vec<LogLine> {
    let text = std::fs::read_to_string(cut_log(dir, device)).unwrap_or_default();
    text.lines()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            assert!(
                w.len() >= 3 && (w[0] == "start" || w[0] == "end"),
                "cut log line {l:?}"
            );
            LogLine {
                start: w[0] == "start",
                fingerprint: w[1].to_string(),
                complete: w[0] == "end" && w[2] == "complete",
            }
        })
        .collect()
}

/// The fingerprint of the plan the daemon builds for a page of a stored pattern.
fn fingerprint(dir: &Path, pattern_sha: &str, page: i64) -> String {
    let text = std::fs::read_to_string(dir.join("patterns").join(format!("{pattern_sha}.json")))
        .expect("the pattern file of a job that was cut");
    let pattern = Pattern::from_json(&text).unwrap();
    plan_fingerprint(&Plan::build(
        &pattern,
        page as usize,
        &PlanOptions::default(),
    ))
}

/// The checks made while the daemon is dead; returns the snapshot.
fn check_store(snap: &Snapshot, before: Option<&Snapshot>, l: &Ledger) {
    // Jobs: every 202 exactly once with its content and owner; nothing refused; no content twice.
    let mut by_key: BTreeMap<&str, Vec<i64>> = BTreeMap::new();
    for j in &snap.jobs {
        let key = j.key.as_deref().expect("every job has a mesh or a pattern");
        by_key.entry(key).or_default().push(j.id);
    }
    for (key, ids) in &by_key {
        assert_eq!(
            ids.len(),
            1,
            "content {key} is stored as jobs {ids:?}: duplicated"
        );
    }
    let ids: BTreeSet<i64> = snap.jobs.iter().map(|j| j.id).collect();
    assert_eq!(ids.len(), snap.jobs.len(), "job ids are unique");
    for s in &l.submissions {
        let stored = snap
            .jobs
            .iter()
            .find(|j| j.key.as_deref() == Some(s.key.as_str()));
        match s.outcome {
            Outcome::Accepted => {
                let j = stored.unwrap_or_else(|| panic!("accepted job {:?} was lost", s.id));
                assert_eq!((Some(j.id), j.owner.as_str()), (s.id, s.owner.as_str()));
            }
            Outcome::Refused(status) => {
                assert!(
                    stored.is_none(),
                    "a submission answered {status} was stored: {stored:?}"
                )
            }
            Outcome::Pending => {}
        }
    }
    for j in &snap.jobs {
        assert!(
            l.submissions
                .iter()
                .any(|s| Some(s.key.as_str()) == j.key.as_deref()
                    && !matches!(s.outcome, Outcome::Refused(_))),
            "job {} was never submitted",
            j.id
        );
    }
    // Events: increasing ids and times, nothing seen before lost or changed, last state event = state.
    for w in snap.events.windows(2) {
        assert!(
            w[0].0 < w[1].0,
            "event ids increase: {:?} then {:?}",
            w[0],
            w[1]
        );
        assert!(
            w[0].1 <= w[1].1,
            "event times do not go back: {:?} then {:?}",
            w[0],
            w[1]
        );
    }
    if let Some(before) = before {
        assert!(
            snap.events.len() >= before.events.len()
                && snap.events[..before.events.len()] == before.events[..],
            "the events stored before the last run are all still there, unchanged"
        );
    }
    for j in &snap.jobs {
        let last = snap
            .events
            .iter()
            .rev()
            .find(|e| e.3 == "job" && e.4 == j.id.to_string() && e.6.is_some())
            .unwrap_or_else(|| panic!("job {} has no event", j.id));
        assert_eq!(
            last.6.as_deref(),
            Some(j.state.as_str()),
            "job {}: last event {last:?}",
            j.id
        );
    }
}

/// Every cut start in the cut logs since `from` (line counts per device) matches a cut request of `run` that
/// was answered 202 or lost to the kill: same device, job and page; each request starts at most one cut.
fn check_cut_starts(
    dir: &Path,
    snap: &Snapshot,
    l: &Ledger,
    run: usize,
    from: &BTreeMap<String, usize>,
) -> usize {
    let mut starts = 0;
    for d in DEVICES {
        let log = read_cut_log(dir, d);
        let mut wanted: Vec<String> = l
            .cuts
            .iter()
            .filter(|c| c.run == run && c.device == d && !matches!(c.outcome, Outcome::Refused(_)))
            .filter_map(|c| {
                let j = snap.jobs.iter().find(|j| j.id == c.job)?;
                Some(fingerprint(dir, j.pattern.as_deref()?, c.page))
            })
            .collect();
        for line in log
            .iter()
            .skip(from.get(d).copied().unwrap_or(0))
            .filter(|x| x.start)
        {
            starts += 1;
            let at = wanted
                .iter()
                .position(|f| *f == line.fingerprint)
                .unwrap_or_else(|| {
                    panic!(
                        "device {d} started cut {} in run {run} with no operator request for it",
                        line.fingerprint
                    )
                });
            wanted.swap_remove(at);
        }
    }
    starts
}

fn log_lengths(dir: &Path) -> BTreeMap<String, usize> {
    DEVICES
        .iter()
        .map(|d| (d.to_string(), read_cut_log(dir, d).len()))
        .collect()
}

async fn history(base: &str, token: &str, id: i64) -> Vec<(i64, String, String, String)> {
    let (status, h) = answer(
        http()
            .get(format!("{base}/api/v1/jobs/{id}/events"))
            .bearer_auth(token),
    )
    .await
    .unwrap();
    assert_eq!(status, 200);
    h["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            let s = |k: &str| e[k].as_str().unwrap_or("").to_string();
            (e["id"].as_i64().unwrap(), s("actor"), s("from"), s("to"))
        })
        .collect()
}

async fn any_job_in(base: &str, token: &str, state: &str) -> bool {
    match answer(
        http()
            .get(format!("{base}/api/v1/jobs?state={state}&limit=1"))
            .bearer_auth(token),
    )
    .await
    {
        Ok((200, v)) => v["jobs"].as_array().is_some_and(|a| !a.is_empty()),
        _ => false,
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum KillAt {
    Upload,
    Generation,
    Cut,
    Transition,
    Random,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_at_random_points_loses_duplicates_and_recuts_nothing() {
    let started = Instant::now();
    let seed = std::env::var("SOAK_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_millis() as u64
        });
    println!("soak seed {seed} (SOAK_SEED={seed} replays it)");
    let mut rng = StdRng::seed_from_u64(seed);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut makers_tokens = Vec::new();
    for m in MAKERS {
        makers_tokens.push((
            m.to_string(),
            support::make_token(dir, m, Role::Maker).await,
        ));
    }
    let op = support::make_token(dir, "olga", Role::Operator).await;
    let l: Shared = Arc::default();
    let next = Arc::new(Mutex::new(0usize));
    let mut before: Option<Snapshot> = None;
    let mut lengths = log_lengths(dir);
    let mut kills: BTreeMap<KillAt, (usize, usize)> = BTreeMap::new();
    let (mut recovered_generating, mut recovered_cutting, mut cut_starts) = (0, 0, 0);
    let mut poisoned = 0;

    for run in 0..=KILLS {
        let daemon = Daemon::start(dir).await;
        let base = daemon.base.clone();
        // Recovery: what the last kill left generating is queued again, what it left cutting is interrupted.
        if let Some(snap) = &before {
            let last_event = snap.events.last().map_or(0, |e| e.0);
            for j in &snap.jobs {
                if j.state == "generating" {
                    recovered_generating += 1;
                    let h = history(&base, &op, j.id).await;
                    // Queued again, unless it was generating during an earlier crash too: then it is a poison
                    // job, failed and not tried a third time.
                    let crashed_before = h.iter().any(|e| {
                        e.0 <= last_event
                            && e.1 == "system"
                            && e.2 == "generating"
                            && e.3 == "queued"
                    });
                    let to = if crashed_before { "failed" } else { "queued" };
                    assert!(
                        h.iter().any(|e| e.0 > last_event
                            && e.1 == "system"
                            && e.2 == "generating"
                            && e.3 == to),
                        "job {} was generating at the kill (and {}at an earlier one): {h:?}",
                        j.id,
                        if crashed_before { "" } else { "not " }
                    );
                    if crashed_before {
                        poisoned += 1;
                    }
                }
                if j.state == "cutting" {
                    recovered_cutting += 1;
                    let h = history(&base, &op, j.id).await;
                    // The last state change (later events without one, e.g. queue notes, do not count).
                    let last = h.iter().rev().find(|e| !e.3.is_empty()).unwrap();
                    assert!(
                        last.0 > last_event
                            && (last.1.as_str(), last.2.as_str(), last.3.as_str())
                                == ("system", "cutting", "interrupted"),
                        "job {} was cutting at the kill: {h:?}",
                        j.id
                    );
                }
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
            assert_eq!(
                log_lengths(dir),
                lengths,
                "no cut started by itself after the restart"
            );
        }
        let m = tokio::spawn(makers(
            base.clone(),
            makers_tokens.clone(),
            next.clone(),
            l.clone(),
            seed ^ run as u64,
        ));
        let o = tokio::spawn(operator(base.clone(), op.clone(), run, l.clone()));

        if run == KILLS {
            println!(
                "run {run}: the last, after {:.1} s: every job is cut to the end",
                started.elapsed().as_secs_f64()
            );
            // The last run: everything accepted (and whatever a kill left behind) is cut to the end.
            let deadline = Instant::now() + BUDGET.saturating_sub(started.elapsed());
            loop {
                let (_, list) = answer(
                    http()
                        .get(format!("{base}/api/v1/jobs?limit=500"))
                        .bearer_auth(&op),
                )
                .await
                .unwrap();
                let jobs = list["jobs"].as_array().unwrap();
                let open: Vec<String> = jobs
                    .iter()
                    .filter(|j| {
                        j["state"] != "done"
                            && !(j["state"] == "failed"
                                && j["error"] == foldmold_daemon::store::POISONED)
                    })
                    .map(|j| format!("{} {}", j["id"], j["state"]))
                    .collect();
                if accepted(&l) >= JOBS && open.is_empty() {
                    break;
                }
                assert!(
                    Instant::now() < deadline,
                    "seed {seed}: not done in time: {open:?}"
                );
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            m.abort();
            o.abort();
            daemon.kill9();
        } else {
            let kind = match rng.random_range(0..5) {
                0 => KillAt::Upload,
                1 => KillAt::Generation,
                2 => KillAt::Cut,
                3 => KillAt::Transition,
                _ => KillAt::Random,
            };
            // Let the run get going, then wait for the kill point (at most 6 s).
            tokio::time::sleep(Duration::from_millis(rng.random_range(50..400))).await;
            let until = Instant::now() + Duration::from_secs(6);
            let hit = match kind {
                KillAt::Upload => {
                    let n = {
                        let mut g = next.lock().unwrap();
                        *g += 1;
                        *g
                    };
                    let (owner, token) = makers_tokens[n % MAKERS.len()].clone();
                    let (b, l2) = (base.clone(), l.clone());
                    tokio::spawn(
                        async move { submit(&b, &token, &owner, big_upload(n), &l2).await },
                    );
                    tokio::time::sleep(Duration::from_millis(rng.random_range(5..60))).await;
                    true
                }
                KillAt::Generation => {
                    let n = {
                        let mut g = next.lock().unwrap();
                        *g += 1;
                        *g
                    };
                    let (owner, token) = makers_tokens[n % MAKERS.len()].clone();
                    let (b, l2) = (base.clone(), l.clone());
                    tokio::spawn(
                        async move { submit(&b, &token, &owner, slow_work(n), &l2).await },
                    );
                    let mut hit = false;
                    while Instant::now() < until {
                        if any_job_in(&base, &op, "generating").await {
                            hit = true;
                            break;
                        }
                        tokio::time::sleep(Duration::from_millis(5)).await;
                    }
                    tokio::time::sleep(Duration::from_millis(rng.random_range(0..150))).await;
                    hit
                }
                KillAt::Cut => {
                    let mut hit = false;
                    while Instant::now() < until {
                        if any_job_in(&base, &op, "cutting").await {
                            hit = true;
                            break;
                        }
                        tokio::time::sleep(Duration::from_millis(5)).await;
                    }
                    tokio::time::sleep(Duration::from_millis(rng.random_range(0..60))).await;
                    hit
                }
                KillAt::Transition => {
                    let mut events = support::Api::new(&base, Some(&op)).events(None).await;
                    let mut hit = false;
                    while Instant::now() < until {
                        if let Some(f) = events.next(Duration::from_millis(500)).await {
                            if f.event == "job" && f.data["to"].is_string() {
                                hit = true;
                                break;
                            }
                        }
                    }
                    hit
                }
                KillAt::Random => {
                    tokio::time::sleep(Duration::from_millis(rng.random_range(0..1500))).await;
                    true
                }
            };
            daemon.kill9();
            m.abort();
            o.abort();
            println!(
                "run {run}: killed at {kind:?} (point reached: {hit}) after {:.1} s, {} accepted",
                started.elapsed().as_secs_f64(),
                accepted(&l)
            );
            let slot = kills.entry(kind).or_default();
            slot.0 += 1;
            slot.1 += usize::from(hit);
        }
        // The daemon is dead: check the store and the cut logs.
        let snap = read_store(dir).await;
        let l_now = ledger(&l);
        check_store(&snap, before.as_ref(), &l_now);
        cut_starts += check_cut_starts(dir, &snap, &l_now, run, &lengths);
        drop(l_now);
        lengths = log_lengths(dir);
        before = Some(snap);
    }

    // The end: every job done, every page of it cut whole, and no page started again once cut whole.
    let snap = before.unwrap();
    let l_end = ledger(&l);
    // A page may be cut whole twice only when a kill fell between the cutter's end and the daemon storing it: the
    // restart then marks the job interrupted and the operator cuts it again. Each extra whole cut needs such an
    // interruption of its job.
    let mut whole: BTreeMap<String, usize> = BTreeMap::new();
    for d in DEVICES {
        for line in read_cut_log(dir, d).into_iter().filter(|x| x.complete) {
            *whole.entry(line.fingerprint).or_default() += 1;
        }
    }
    let complete: usize = whole.values().sum();
    let mut recut = 0;
    for j in &snap.jobs {
        let interruptions = snap
            .events
            .iter()
            .filter(|e| {
                e.3 == "job"
                    && e.4 == j.id.to_string()
                    && e.2 == "system"
                    && e.6.as_deref() == Some("interrupted")
            })
            .count();
        let mut extra = 0;
        for page in 0..j.pages.unwrap_or(0) {
            let f = fingerprint(dir, j.pattern.as_deref().unwrap(), page);
            extra += whole.get(&f).copied().unwrap_or(0).saturating_sub(1);
        }
        assert!(
            extra <= interruptions,
            "job {} had {extra} pages cut whole again but was interrupted {interruptions} times",
            j.id
        );
        recut += extra;
    }
    let all_whole: BTreeSet<String> = whole.keys().cloned().collect();
    let mut pages = 0;
    for j in snap.jobs.iter().filter(|j| !j.poisoned()) {
        assert_eq!(j.state, "done", "job {} ends done", j.id);
        assert_eq!(Some(j.pages_cut), j.pages);
        for page in 0..j.pages.unwrap() {
            pages += 1;
            let f = fingerprint(dir, j.pattern.as_deref().unwrap(), page);
            assert!(
                all_whole.contains(&f),
                "job {} page {page} was cut whole",
                j.id
            );
        }
    }
    let lost = l_end
        .submissions
        .iter()
        .filter(|s| s.outcome == Outcome::Pending)
        .count();
    let lost_stored = l_end
        .submissions
        .iter()
        .filter(|s| {
            s.outcome == Outcome::Pending
                && snap.jobs.iter().any(|j| j.key.as_deref() == Some(&s.key))
        })
        .count();
    let meshes = snap
        .jobs
        .iter()
        .filter(|j| {
            l_end
                .submissions
                .iter()
                .any(|s| s.is_mesh && j.key.as_deref() == Some(&s.key))
        })
        .count();
    let refused = l_end
        .submissions
        .iter()
        .filter(|s| matches!(s.outcome, Outcome::Refused(_)))
        .count();
    // Every poison job is one the recovery checks saw generating at two kills; every other job is done (above).
    assert_eq!(
        snap.jobs.iter().filter(|j| j.poisoned()).count(),
        poisoned,
        "poison jobs"
    );
    println!(
        "soak seed {seed}: {} jobs ({meshes} meshes, {} patterns), {} accepted, {lost} answers lost to a kill \
         ({lost_stored} of them stored), {refused} refused; kills (at: tried, hit) {kills:?}; recovered {recovered_generating} \
         generating ({poisoned} of them poison jobs, failed at a second crash), {recovered_cutting} cutting → interrupted; {} cut requests, {cut_starts} cut starts, \
         {complete} cuts complete for {pages} pages ({recut} cut again after a kill hid their end); {} events; {:.1} s",
        snap.jobs.len(),
        snap.jobs.len() - meshes,
        l_end.submissions.iter().filter(|s| s.outcome == Outcome::Accepted).count(),
        l_end.cuts.len(),
        snap.events.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(
        started.elapsed() < BUDGET + Duration::from_secs(10),
        "the soak stays within its time budget"
    );
}
