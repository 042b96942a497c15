//! The dashboard in a real browser: Debian's chromium, headless, driven through chromedriver over WebDriver.
//!
//! A maker logs in with a token, submits a mesh through the form and watches its row go to `ready` without the
//! page reloading; the maker sees no operator buttons; an operator logs in, starts the cut on the simulated
//! device from the device panel (ticking "material loaded"), watches the progress bar move and the row reach
//! `done`. Screenshots of the queue, a job and the device panel go to `target/screenshots/`.
//!
//! Without chromium and chromedriver the test is skipped (it says so), unless `CI` is set: then it fails.

use fantoccini::{Client, ClientBuilder, Locator};
use foldmold_daemon::model::Role;
use foldmold_tests::{box_obj, Options, TestDaemon};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long any one thing may take to show in the browser.
const PATIENCE: Duration = Duration::from_secs(30);

fn find_program(env: &str, candidates: &[&str]) -> Option<PathBuf> {
    match std::env::var_os(env) {
        Some(p) => Some(PathBuf::from(p)).filter(|p| p.exists()),
        None => candidates.iter().map(PathBuf::from).find(|p| p.exists()),
    }
}

fn screenshots_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("target")
        .join("screenshots");
    std::fs::create_dir_all(&dir).expect("screenshots dir");
    dir
}

/// chromedriver on a free port of 127.0.0.1, stopped when dropped.
struct Driver {
    child: Child,
    url: String,
}

impl Driver {
    fn start(program: &Path) -> Driver {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("free port")
            .port();
        let child = Command::new(program)
            .arg(format!("--port={port}"))
            .arg("--allowed-ips=127.0.0.1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", program.display()));
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                start.elapsed() < PATIENCE,
                "chromedriver did not listen on port {port}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Driver {
            child,
            url: format!("http://127.0.0.1:{port}"),
        }
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

async fn browser(driver: &Driver, chromium: &Path, profile: &Path) -> Client {
    let args = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1280,900",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("--user-data-dir={}", profile.display())])
    .collect::<Vec<_>>();
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({ "binary": chromium.display().to_string(), "args": args }),
    );
    ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&driver.url)
        .await
        .expect("a chromium session through chromedriver")
}

/// Runs `script` (a function body returning a value) until it returns something truthy; returns that.
async fn wait_js(c: &Client, what: &str, script: &str) -> Value {
    let start = Instant::now();
    loop {
        let last = match c.execute(script, vec![]).await {
            Ok(v) if !matches!(&v, Value::Null | Value::Bool(false)) => return v,
            Ok(v) => v,
            Err(e) => Value::String(e.to_string()),
        };
        assert!(
            start.elapsed() < PATIENCE,
            "waited {PATIENCE:?} for {what}; last answer: {last}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn js(c: &Client, script: &str) -> Value {
    c.execute(script, vec![]).await.expect("script")
}

async fn shoot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("screenshot");
    std::fs::write(screenshots_dir().join(name), png).expect("write screenshot");
}

async fn log_in(c: &Client, base: &str, token: &str) {
    c.goto(&format!("{base}/"))
        .await
        .expect("open the dashboard");
    let url = c.current_url().await.expect("url");
    shoot(c, "login.png").await;
    assert_eq!(
        url.path(),
        "/login",
        "without a cookie the queue sends people to the login page"
    );
    c.find(Locator::Css("#token"))
        .await
        .expect("token field")
        .send_keys(token)
        .await
        .expect("type the token");
    c.find(Locator::Css("form[action='/login'] button[type=submit]"))
        .await
        .expect("log in button")
        .click()
        .await
        .expect("log in");
    wait_js(
        c,
        "the queue after logging in",
        "return location.pathname === '/' && document.querySelector('h1')?.textContent === 'Cut queue';",
    )
    .await;
}

async fn log_out(c: &Client) {
    c.find(Locator::Css("form[action='/logout'] button"))
        .await
        .expect("log out button")
        .click()
        .await
        .expect("log out");
    wait_js(
        c,
        "the login page",
        "return location.pathname === '/login';",
    )
    .await;
}

/// Marks the page, so a later check can tell it was not reloaded.
fn step(started: Instant, what: &str) {
    eprintln!("{:>6.1} s  {what}", started.elapsed().as_secs_f64());
}

async fn mark(c: &Client) {
    js(c, "window.__fm_mark = 'unreloaded'; return true;").await;
}

async fn still_marked(c: &Client) -> bool {
    js(c, "return window.__fm_mark === 'unreloaded';").await == Value::Bool(true)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_maker_submits_and_an_operator_cuts_in_a_real_browser() {
    let chromium = find_program(
        "CHROMIUM",
        &["/usr/bin/chromium", "/usr/bin/chromium-browser"],
    );
    let chromedriver = find_program("CHROMEDRIVER", &["/usr/bin/chromedriver"]);
    let (Some(chromium), Some(chromedriver)) = (chromium, chromedriver) else {
        let msg = "the browser test needs chromium and chromedriver (apt-get install chromium chromium-driver, \
                   or set CHROMIUM and CHROMEDRIVER)";
        if std::env::var_os("CI").is_some() {
            panic!("{msg}; CI is set, so a missing browser is a failure");
        }
        eprintln!("SKIPPED a_maker_submits_and_an_operator_cuts_in_a_real_browser: {msg}");
        return;
    };
    let started = Instant::now();
    // One simulated cutter, slowed so a one-sheet cut takes several seconds and its bar can be seen moving.
    let d = TestDaemon::start(Options {
        sims: vec![("sim".into(), 5.0)],
        ..Options::default()
    })
    .await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let bo = d.client(&d.token("bo", Role::Maker).await);
    let profile = tempfile::tempdir().expect("profile dir");
    let mesh_dir = tempfile::tempdir().expect("mesh dir");
    let mesh = mesh_dir.path().join("cube.obj");
    std::fs::write(&mesh, box_obj(40.0, 40.0, 40.0)).expect("mesh file");
    let driver = Driver::start(&chromedriver);
    let c = browser(&driver, &chromium, profile.path()).await;

    step(started, "browser up");
    // The maker logs in and submits a mesh through the form. Someone else's slow jobs hold the one generation
    // worker first, so the maker's job is still waiting when the queue opens.
    log_in(&c, &d.base, &ana).await;
    // The first blocker is a 25,600-face sphere, so the worker stays busy for seconds even on a fast machine.
    let sphere = foldmold_core::primitives::uv_sphere(50.0, 160, 80)
        .to_obj("blocker")
        .into_bytes();
    let blockers = [
        (sphere, r#"{"fit_size": 150}"#),
        (
            box_obj(40.0, 40.0, 40.0),
            r#"{"subdivide": 4, "fit_size": 150, "sheet": "a4"}"#,
        ),
        (
            box_obj(40.0, 40.0, 40.0),
            r#"{"subdivide": 4, "fit_size": 150, "sheet": "a4"}"#,
        ),
    ];
    for (mesh, settings) in blockers {
        let r = bo.submit_mesh("blocker.obj", mesh, settings).await;
        assert_eq!(r.status, 202, "{:?}", r.json);
    }
    c.goto(&format!("{}/submit", d.base))
        .await
        .expect("submit page");
    c.find(Locator::Css("#mesh"))
        .await
        .expect("mesh field")
        .send_keys(&mesh.display().to_string())
        .await
        .expect("choose the mesh");
    js(
        &c,
        "document.querySelector('#sheet').value = 'a4';
         document.querySelector('#material').value = 'cardstock';
         document.querySelector('#joint').value = 'glue_tab';
         for (const a of ['x', 'y', 'z']) document.querySelector('#ribs_' + a).value = '0';
         return true;",
    )
    .await;
    shoot(&c, "submit.png").await;
    c.find(Locator::Css("form[action='/submit'] button[type=submit]"))
        .await
        .expect("submit button")
        .click()
        .await
        .expect("submit");
    let id = wait_js(
        &c,
        "the new job's page",
        "const m = location.pathname.match(/^\\/jobs\\/(\\d+)$/); return m ? Number(m[1]) : null;",
    )
    .await
    .as_i64()
    .expect("job id");

    step(started, "submitted");
    // The queue shows the job waiting, then `ready`, without a reload.
    c.goto(&format!("{}/", d.base)).await.expect("queue");
    let row = format!("document.querySelector('tr[data-job=\"{id}\"]')");
    let first = wait_js(
        &c,
        "the job's row",
        &format!("return {row}?.dataset.state;"),
    )
    .await;
    assert!(
        first == "queued" || first == "generating",
        "the job should still be waiting for the worker when the queue opens, it is {first}"
    );
    mark(&c).await;
    wait_js(
        &c,
        "the row to turn ready",
        &format!("return {row}?.dataset.state === 'ready';"),
    )
    .await;
    assert!(
        still_marked(&c).await,
        "the row changed without reloading the page"
    );
    let owner = js(
        &c,
        &format!("return {row}.querySelector('[data-label=Owner]').textContent;"),
    )
    .await;
    assert_eq!(owner, "ana");
    let mine = js(
        &c,
        "return document.querySelectorAll('tr[data-job]').length;",
    )
    .await;
    assert_eq!(mine, 4, "ana's job and bo's three");
    c.goto(&format!("{}/?mine=1", d.base))
        .await
        .expect("my jobs");
    let rows = js(
        &c,
        "return [...document.querySelectorAll('tr[data-job]')].map(r => Number(r.dataset.job));",
    )
    .await;
    assert_eq!(rows, json!([id]), "the mine filter keeps only ana's job");
    shoot(&c, "queue-maker.png").await;

    step(started, "ready live");
    // The job's page: its sheet, counts, warnings, downloads; and no operator buttons for a maker.
    c.goto(&format!("{}/jobs/{id}", d.base))
        .await
        .expect("job page");
    wait_js(
        &c,
        "the sheet previews to load",
        "const imgs = [...document.querySelectorAll('.sheets img')];
         return imgs.length > 0 && imgs.every(i => i.complete && i.naturalWidth > 0);",
    )
    .await;
    let sheets = js(
        &c,
        "return document.querySelector('#sheets-count').textContent;",
    )
    .await;
    assert_eq!(sheets, "1");
    let downloads = js(
        &c,
        "return [...document.querySelectorAll('a[download]')].map(a => a.textContent);",
    )
    .await;
    assert_eq!(downloads, json!(["PDF", "SVG", "JSON"]));
    shoot(&c, "job.png").await;
    for path in [format!("/jobs/{id}"), "/devices".into(), "/".into()] {
        c.goto(&format!("{}{path}", d.base)).await.expect("page");
        let buttons = js(
            &c,
            "return document.querySelectorAll('.op-action, .op-controls, form[action$=\"/cut\"], [data-action]').length;",
        )
        .await;
        assert_eq!(buttons, 0, "a maker sees no operator buttons on {path}");
    }
    log_out(&c).await;

    step(started, "maker done");
    // The operator starts the cut from the device panel, confirming the material is loaded.
    log_in(&c, &d.base, &olga).await;
    c.goto(&format!("{}/devices", d.base))
        .await
        .expect("devices");
    c.find(Locator::Css(&format!(
        "section[data-device='sim'] a[data-start-job='{id}']"
    )))
    .await
    .expect("a start link for the ready job on the idle device")
    .click()
    .await
    .expect("open the start form");
    wait_js(
        &c,
        "the job's start form",
        &format!(
            "return location.pathname === '/jobs/{id}' && document.readyState === 'complete';"
        ),
    )
    .await;
    let form = "form[action$='/cut']:has(input[name=device][value=sim])";
    let shown = js(
        &c,
        &format!("return document.querySelector(\"{form} table.tools caption\").textContent;"),
    )
    .await;
    assert_eq!(
        shown,
        "Tool settings: the cardstock preset for a blade cutter"
    );
    js(
        &c,
        "document.querySelector('#start').scrollIntoView(); return true;",
    )
    .await;
    shoot(&c, "start.png").await;
    // The browser refuses to send the form until the material is confirmed.
    c.find(Locator::Css(&format!("{form} button[type=submit]")))
        .await
        .expect("start button")
        .click()
        .await
        .expect("click start");
    let job_state = foldmold_tests::Api::new(&d.base, Some(&olga)).job(id).await;
    assert_eq!(
        job_state["state"], "ready",
        "nothing starts without the material confirmed"
    );
    c.find(Locator::Css(&format!("{form} input[name=material_loaded]")))
        .await
        .expect("material loaded checkbox")
        .click()
        .await
        .expect("tick material loaded");
    c.find(Locator::Css(&format!("{form} button[type=submit]")))
        .await
        .expect("start button")
        .click()
        .await
        .expect("start");

    wait_js(
        &c,
        "the job page to show the cut",
        &format!(
            "return location.pathname === '/jobs/{id}' && document.querySelector('.job-head [data-state]')?.dataset.state === 'cutting';"
        ),
    )
    .await;
    step(started, "cut started");
    // One of bo's jobs is asked for on the busy device: it waits in the device's queue.
    let blocker = id - 1;
    c.goto(&format!("{}/jobs/{blocker}", d.base))
        .await
        .expect("blocker job");
    wait_js(
        &c,
        "the page to load",
        "return document.readyState === 'complete';",
    )
    .await;
    c.find(Locator::Css(
        "form[action$='/cut']:has(input[name=device][value=sim]) button[type=submit]",
    ))
    .await
    .expect("a queue button for the busy device")
    .click()
    .await
    .expect("queue it");
    wait_js(
        &c,
        "the job page to say it waits in the device's queue",
        "return document.querySelector('#start-sim [data-action=unqueue]') !== null;",
    )
    .await;

    // The device panel shows the cut with its bar and the queue; the queue's bar moves and the row reaches `done`.
    c.goto(&format!("{}/devices", d.base))
        .await
        .expect("devices");
    let queued = js(
        &c,
        "return [...document.querySelectorAll(\"section[data-device='sim'] [data-queued-job]\")]
             .map(l => Number(l.dataset.queuedJob));",
    )
    .await;
    assert_eq!(
        queued,
        json!([blocker]),
        "the device's queue is on the panel"
    );
    wait_js(
        &c,
        "the device to show the running cut",
        &format!(
            "const b = document.querySelector(\"section[data-device='sim'] [data-progress-job='{id}']\");
             return b && Number(b.dataset.progress) > 0;"
        ),
    )
    .await;
    let buttons = js(
        &c,
        "return [...document.querySelectorAll('[data-action]')].map(b => b.dataset.action);",
    )
    .await;
    assert_eq!(
        buttons,
        json!(["pause", "cancel", "unqueue"]),
        "an operator gets pause and cancel for a running cut, and can take the waiting job out of the queue"
    );
    shoot(&c, "operator.png").await;

    step(started, "operator panel shown");
    c.goto(&format!("{}/", d.base)).await.expect("queue");
    mark(&c).await;
    let progress = format!(
        "return Number({row}?.querySelector('[data-progress-job]')?.dataset.progress ?? -1);"
    );
    let a = wait_js(
        &c,
        "a progress note in the queue",
        &format!("const p = (() => {{ {progress} }})(); return p > 0 && p < 1 ? p : null;"),
    )
    .await
    .as_f64()
    .expect("progress");
    shoot(&c, "queue.png").await;
    let b = wait_js(
        &c,
        "the progress bar to move",
        &format!("const p = (() => {{ {progress} }})(); return p > {a} && p <= 1 ? p : (({row})?.dataset.state === 'done' ? 'done' : null);"),
    )
    .await;
    assert!(
        b.as_f64().is_some(),
        "the bar should move before the row is done, it went from {a} to {b}"
    );
    wait_js(
        &c,
        "the row to reach done",
        &format!("return {row}?.dataset.state === 'done';"),
    )
    .await;
    assert!(
        still_marked(&c).await,
        "the queue followed the cut without reloading"
    );
    let cut = d.sim("sim").last_cut().expect("the simulated cutter cut");
    assert!(
        cut.complete && !cut.strokes.is_empty(),
        "the sheet was cut to its end"
    );

    step(started, "done");
    // And on a phone.
    c.set_window_size(390, 844).await.expect("phone size");
    c.goto(&format!("{}/devices", d.base))
        .await
        .expect("devices");
    shoot(&c, "devices-phone.png").await;
    c.goto(&format!("{}/", d.base)).await.expect("queue");
    shoot(&c, "queue-phone.png").await;

    c.close().await.expect("close the browser");
    drop(driver);
    let _ = d.stop().await;
    eprintln!("browser test took {:.1} s", started.elapsed().as_secs_f64());
}
