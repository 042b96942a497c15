//! A PNG render whose client goes away is stopped: its process killed, its permit and nothing of it kept. In a
//! file of its own so that the only processes this test process starts are this daemon's.

use foldmold_daemon::model::Role;
use foldmold_tests::{squares_pattern, Api, Options, TestDaemon};
use serde_json::{json, Value};
use std::time::{Duration, Instant};
use tokio::io::AsyncWriteExt;

/// The live (not yet reaped) child processes of this test process.
fn children() -> Vec<u32> {
    let me = std::process::id();
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after its closing parenthesis.
        let Some((_, rest)) = stat.rsplit_once(')') else {
            continue;
        };
        let fields: Vec<&str> = rest.split_whitespace().collect();
        if fields.len() > 1 && fields[1] == me.to_string() && fields[0] != "Z" {
            out.push(pid);
        }
    }
    out
}

async fn metric(api: &Api, name: &str) -> i64 {
    let r = api.get("/metrics").await;
    let text = String::from_utf8_lossy(&r.bytes).to_string();
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {name} in {text}"))
}

/// Polls `what` until it holds, for at most `limit`; how long it took.
async fn until(limit: Duration, what: &str, mut f: impl AsyncFnMut() -> bool) -> Duration {
    let start = Instant::now();
    while !f().await {
        assert!(start.elapsed() < limit, "{what}: not within {limit:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    start.elapsed()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_size_render_whose_client_leaves_is_stopped_and_the_daemon_goes_on() {
    let d = TestDaemon::start(Options {
        sims: vec![("sim".into(), 200.0)],
        ..Options::default()
    })
    .await;
    let token = d.token("ana", Role::Maker).await;
    let ana = d.client(&token);
    let admin = d.client(&d.token("ada", Role::Admin).await);
    // Two full 12 × 12 in sheets of the same heavy drawing: thousands of long strokes each.
    let mut p = squares_pattern(2, 40.0);
    let mut paths: Vec<Value> = Vec::new();
    for page in 0..2 {
        for i in 0..4000 {
            let y = 10.0 + (i % 280) as f64;
            let x = 10.0 + (i / 280) as f64 * 0.5;
            paths.push(
                json!({ "page": page, "kind": "cut", "piece": format!("P{page}"), "closed": false,
                "points": [[x, y], [294.0 - x, 294.0 - y], [x, 294.0 - y], [294.0 - x, y]] }),
            );
        }
    }
    p["paths"] = Value::Array(paths);
    let r = ana.submit_pattern(p).await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let id = r.json["id"].as_i64().unwrap();
    let dpi = 600;
    // What a render of one sheet takes when it is let finish.
    let start = Instant::now();
    let full = ana
        .get(&format!("/api/v1/jobs/{id}/pattern.png?page=0&dpi={dpi}"))
        .await;
    let whole = start.elapsed();
    assert_eq!(
        (full.status, full.content_type.as_str()),
        (200, "image/png"),
        "{:?}",
        full.json
    );
    assert!(children().is_empty(), "{:?}", children());
    // The other sheet, asked for over a bare connection that is then closed.
    let addr = d.base.trim_start_matches("http://").to_string();
    let mut client = tokio::net::TcpStream::connect(&addr).await.unwrap();
    client
        .write_all(
            format!(
                "GET /api/v1/jobs/{id}/pattern.png?page=1&dpi={dpi} HTTP/1.1\r\nHost: foldmold\r\n\
                 Authorization: Bearer {token}\r\n\r\n"
            )
            .as_bytes(),
        )
        .await
        .unwrap();
    until(Duration::from_secs(30), "the render to start", async || {
        metric(&admin, "foldmold_renders_running").await == 1 && children().len() == 1
    })
    .await;
    let render = children()[0];
    drop(client);
    let stopped = until(
        Duration::from_secs(30),
        "the abandoned render to stop",
        async || {
            metric(&admin, "foldmold_renders_running").await == 0 && !children().contains(&render)
        },
    )
    .await;
    println!("a render of one sheet at {dpi} dpi: {whole:?}; an abandoned one stopped {stopped:?} after its client left");
    assert!(
        stopped < whole / 2,
        "the abandoned render stopped {stopped:?} after its client left; a whole render takes {whole:?}"
    );
    assert_eq!(metric(&admin, "foldmold_renders_abandoned_total").await, 1);
    // Nothing of it is kept: no render cached for that sheet, no temporary file.
    let renders =
        |d: &TestDaemon| std::fs::read_dir(d.dir.path().join("renders")).map_or(0, |r| r.count());
    assert_eq!(renders(&d), 1);
    assert_eq!(
        std::fs::read_dir(d.dir.path().join("tmp")).map_or(0, |r| r.count()),
        0
    );
    // The daemon goes on, and its render permit was given back: the same sheet is drawn when asked again.
    let r = Api::new(&d.base, None).get("/healthz").await;
    assert_eq!(r.status, 200);
    let again = ana
        .get(&format!("/api/v1/jobs/{id}/pattern.png?page=1&dpi={dpi}"))
        .await;
    assert_eq!(
        (again.status, again.content_type.as_str()),
        (200, "image/png")
    );
    assert_eq!(renders(&d), 2);
    assert_eq!(metric(&admin, "foldmold_renders_running").await, 0);
    assert_eq!(metric(&admin, "foldmold_renders_abandoned_total").await, 1);
    d.stop().await;
}
