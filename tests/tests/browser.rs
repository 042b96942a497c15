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
    // WebGL on the CPU (SwiftShader), for the job page's 3D view.
    browser_with(
        driver,
        chromium,
        profile,
        &["--enable-unsafe-swiftshader", "--use-angle=swiftshader"],
    )
    .await
}

/// A chromium session with `extra` flags besides the usual headless ones.
async fn browser_with(driver: &Driver, chromium: &Path, profile: &Path, extra: &[&str]) -> Client {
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
    .chain(extra)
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

/// Asserts that the page is no wider than the window (no sideways scrolling on a phone).
async fn no_overflow(c: &Client, what: &str) {
    let sizes = js(
        c,
        "return [document.documentElement.scrollWidth, document.body.scrollWidth, window.innerWidth];",
    )
    .await;
    let n = |i: usize| sizes[i].as_f64().unwrap_or(f64::MAX);
    assert!(
        n(0) <= n(2) && n(1) <= n(2),
        "{what}: the page is {} px wide (body {}) on a {} px window",
        n(0),
        n(1),
        n(2)
    );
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
/// Fills in a confirmation form (`confirm` selects it): the reason, the tick, then its submit button.
async fn confirm_with_reason(c: &Client, confirm: &str, reason: &str) {
    c.find(Locator::Css(&format!("{confirm} input[name=reason]")))
        .await
        .expect("reason field")
        .send_keys(reason)
        .await
        .expect("type the reason");
    c.find(Locator::Css(&format!("{confirm} input[name=confirm]")))
        .await
        .expect("tick")
        .click()
        .await
        .expect("tick");
    c.find(Locator::Css(&format!("{confirm} button[type=submit]")))
        .await
        .expect("submit button")
        .click()
        .await
        .expect("submit");
}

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
    assert_eq!(downloads, json!(["PDF", "SVG", "DXF", "JSON"]));
    let caption = js(
        &c,
        "return document.querySelector('.sheets figure[data-sheet=\"1\"] .material').textContent;",
    )
    .await;
    assert_eq!(caption, "cardstock", "each sheet says its material");
    let small = js(
        &c,
        "return [...document.querySelectorAll('a[download]')].map(a => { const r = a.getBoundingClientRect(); return Math.min(r.width, r.height); }).filter(s => s < 44).length;",
    )
    .await;
    assert_eq!(small, 0, "every download link is at least 44 px both ways");
    // The 3D view: the model drawn coloured by piece, linked both ways with the sheets.
    let view = wait_js(
        &c,
        "the 3D view to draw (or say it cannot)",
        "const b = document.querySelector('#model3d');
         if (b?.dataset.noWebgl) return 'no-webgl';
         return b?.querySelector('canvas[data-drawn]') && window.__foldmold3d ? 'drawn' : null;",
    )
    .await;
    assert_eq!(
        view, "drawn",
        "headless chromium has WebGL through SwiftShader"
    );
    let pieces = js(&c, "return window.__foldmold3d.pieces;").await;
    let islands: usize = js(
        &c,
        "return document.querySelector('#islands-count').textContent;",
    )
    .await
    .as_str()
    .and_then(|t| t.parse().ok())
    .expect("the islands count");
    assert_eq!(
        pieces.as_array().map(Vec::len),
        Some(islands),
        "one coloured piece per island: {pieces}"
    );
    let drawn = js(
        &c,
        "const cv = document.querySelector('#model3d canvas');
         const c2 = document.createElement('canvas'); c2.width = cv.width; c2.height = cv.height;
         const x = c2.getContext('2d'); x.drawImage(cv, 0, 0);
         const d = x.getImageData(0, 0, c2.width, c2.height).data; let ink = 0;
         for (let i = 0; i < d.length; i += 4) if (d[i] < 240 || d[i + 1] < 240 || d[i + 2] < 240) ink++;
         const w = cv.clientWidth, h = cv.clientHeight, seen = new Set();
         for (let i = 1; i < 12; i++) for (let j = 1; j < 12; j++) { const p = window.__foldmold3d.pieceAt(w * i / 12, h * j / 12); if (p) seen.add(p); }
         return [ink / (d.length / 4), [...seen]];",
    )
    .await;
    let share = drawn[0].as_f64().unwrap_or(0.0);
    assert!(share > 0.05, "the model covers part of the view: {drawn}");
    let seen = drawn[1].as_array().cloned().unwrap_or_default();
    assert!(
        !seen.is_empty() && seen.iter().all(|p| pieces.as_array().unwrap().contains(p)),
        "{drawn}"
    );
    // Tap a face: its piece is picked and its sheet marked; pick a piece on a sheet: the model shows it.
    let centre = js(
        &c,
        "const cv = document.querySelector('#model3d canvas'); const r = cv.getBoundingClientRect();
         const id = window.__foldmold3d.pieceAt(r.width / 2, r.height / 2);
         return id;",
    )
    .await;
    if let Some(id3) = centre.as_str() {
        js(
            &c,
            &format!("window.__foldmold3d.select('{id3}', true); return true;"),
        )
        .await;
        let marked = js(
            &c,
            "return document.querySelectorAll('.sheets figure[data-selected]').length;",
        )
        .await;
        assert_eq!(marked, 1, "the sheet of the picked face is marked");
        let pressed = js(
            &c,
            "return document.querySelector('button.piece[aria-pressed=true]')?.dataset.piece;",
        )
        .await;
        assert_eq!(pressed, id3);
    }
    let first = js(
        &c,
        "return document.querySelector('button.piece').dataset.piece;",
    )
    .await;
    c.find(Locator::Css("button.piece"))
        .await
        .expect("a piece button")
        .click()
        .await
        .expect("pick a piece on a sheet");
    let selected = js(&c, "return window.__foldmold3d.selected();").await;
    assert_eq!(
        selected, first,
        "picking a piece on a sheet shows it on the model"
    );
    shoot(&c, "job-3d.png").await;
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
    // A ready job that is not the device's next: its start link leads to its page's start form.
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
    let form = format!("#start-sim form[data-start-form='{id}']");
    let shown = js(
        &c,
        &format!("return document.querySelector(\"{form} table.tools caption\").textContent;"),
    )
    .await;
    assert_eq!(
        shown,
        "Tool settings: the cardstock preset for a blade cutter"
    );
    let load = js(
        &c,
        &format!("return document.querySelector(\"{form} .load\").textContent;"),
    )
    .await;
    assert_eq!(load, "Load an A4 sheet of cardstock");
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
    let sheet_of = js(
        &c,
        &format!(
            "return document.querySelector(\"[data-progress-job='{id}'] .sheet-of\").textContent;"
        ),
    )
    .await;
    assert_eq!(sheet_of, "Sheet 1 of 1");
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
        json!(["pause", "stop-sheet", "cancel", "unqueue"]),
        "an operator gets pause, stop this sheet and cancel the job for a running cut, and can take the waiting \
         job out of the queue"
    );
    let left = wait_js(
        &c,
        "the time left for the sheet and the job",
        &format!("const b = document.querySelector(\"[data-progress-job='{id}']\");
             const l = b?.querySelector('.left')?.textContent || '', j = b?.querySelector('.job-left')?.textContent || '';
             return l.includes('left for this sheet') && j.includes('left for the job') ? [l, j] : null;"),
    )
    .await;
    eprintln!("progress words: {left}");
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
    // The state counts follow the live updates too (they once said "ready 1" with two ready rows).
    let counts = wait_js(
        &c,
        "the counts to match the rows",
        "const rows = {}; for (const r of document.querySelectorAll('tr[data-job]')) rows[r.dataset.state] = (rows[r.dataset.state] || 0) + 1;
         const shown = {}; for (const li of document.querySelectorAll('[data-count-state]')) shown[li.dataset.countState] = Number(li.querySelector('.n').textContent);
         const same = JSON.stringify(Object.entries(rows).sort()) === JSON.stringify(Object.entries(shown).sort());
         return same && rows.done === 1 ? shown : null;",
    )
    .await;
    assert_eq!(counts["done"], 1, "{counts}");
    assert!(
        still_marked(&c).await,
        "the counts changed without reloading"
    );
    let cut = d.sim("sim").last_cut().expect("the simulated cutter cut");
    assert!(
        cut.complete && !cut.strokes.is_empty(),
        "the sheet was cut to its end"
    );

    step(started, "done");
    // On a phone: the waiting job is next on the idle device; start it from the panel, then stop its sheet, which
    // asks first, records who and why, and leaves the job interrupted with the sheet partly cut.
    c.set_window_size(390, 844).await.expect("phone size");
    c.goto(&format!("{}/devices", d.base))
        .await
        .expect("devices");
    let form = format!("section[data-device='sim'] form[data-start-form='{blocker}']");
    wait_js(
        &c,
        "the next job's start form on the panel",
        &format!("return document.querySelector(\"{form}\") !== null;"),
    )
    .await;
    c.find(Locator::Css(&format!("{form} input[name=material_loaded]")))
        .await
        .expect("material loaded checkbox")
        .click()
        .await
        .expect("tick");
    c.find(Locator::Css(&format!("{form} button[type=submit]")))
        .await
        .expect("start")
        .click()
        .await
        .expect("start");
    wait_js(
        &c,
        "the blocker cutting",
        &format!("return document.querySelector(\"section[data-device='sim'] [data-progress-job='{blocker}']\") !== null;"),
    )
    .await;
    no_overflow(&c, "/devices while cutting").await;
    shoot(&c, "devices-phone.png").await;
    c.find(Locator::Css(
        "section[data-device='sim'] summary[data-action='stop-sheet']",
    ))
    .await
    .expect("stop this sheet")
    .click()
    .await
    .expect("open the stop confirmation");
    let confirm = "section[data-device='sim'] details[data-confirm='stop-sheet'] form";
    wait_js(
        &c,
        "the stop confirmation",
        &format!("return document.querySelector(\"{confirm}\")?.offsetParent !== null;"),
    )
    .await;
    shoot(&c, "stop-confirm-phone.png").await;
    // Not without the tick.
    c.find(Locator::Css(&format!("{confirm} button[type=submit]")))
        .await
        .expect("stop button")
        .click()
        .await
        .expect("click stop");
    let api = foldmold_tests::Api::new(&d.base, Some(&olga));
    assert_eq!(
        api.job(blocker).await["state"],
        "cutting",
        "nothing stops without the tick"
    );
    // And a post without the confirmation (an old page, a script) only asks again.
    let asked = js(
        &c,
        &format!("return fetch('/jobs/{blocker}/cancel', {{ method: 'POST', body: new URLSearchParams({{ back: '/devices' }}) }})
             .then(r => r.text()).then(t => t.includes('Are you sure?'));"),
    )
    .await;
    assert_eq!(asked, true);
    assert_eq!(api.job(blocker).await["state"], "cutting");
    confirm_with_reason(&c, confirm, "blade dull").await;
    let waited = Instant::now();
    let stopped = loop {
        let j = api.job(blocker).await;
        if j["state"] == "interrupted" {
            break j;
        }
        assert!(
            waited.elapsed() < PATIENCE,
            "the job should be interrupted after its sheet was stopped: {j}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(stopped["stop"]["by"], "olga");
    assert_eq!(stopped["stop"]["reason"], "blade dull");
    assert_eq!(stopped["stop"]["scope"], "sheet");
    c.goto(&format!("{}/jobs/{blocker}", d.base))
        .await
        .expect("job page");
    let said = js(
        &c,
        "return [document.querySelector('[data-interrupted]')?.textContent || '', document.querySelector('.stopped-by')?.textContent || ''];",
    )
    .await;
    let said = format!("{said}");
    assert!(
        said.contains("is partly cut") && said.contains("What to do"),
        "{said}"
    );
    assert!(
        said.contains("Stopped by olga") && said.contains("blade dull"),
        "{said}"
    );
    no_overflow(&c, "an interrupted job").await;
    shoot(&c, "job-interrupted-phone.png").await;
    // Then cancel the whole job, with a reason.
    c.find(Locator::Css("summary[data-action='cancel']"))
        .await
        .expect("cancel the job")
        .click()
        .await
        .expect("open");
    let confirm = "details[data-confirm='cancel'] form";
    confirm_with_reason(&c, confirm, "not needed any more").await;
    let cancelled = wait_js(
        &c,
        "the job page to say who cancelled and why",
        "const s = document.querySelector('.status.cancelled'); return s ? s.textContent : null;",
    )
    .await;
    let cancelled = format!("{cancelled}");
    assert!(
        cancelled.contains("Cancelled by olga") && cancelled.contains("not needed any more"),
        "{cancelled}"
    );
    shoot(&c, "job-cancelled-phone.png").await;

    // No page is wider than the screen, from 360 to 430 px.
    let pages = [
        "/".to_string(),
        "/?state=done".into(),
        "/submit".into(),
        "/devices".into(),
        format!("/jobs/{id}"),
        format!("/jobs/{blocker}"),
        format!("/jobs/{}", blocker - 1),
    ];
    for width in [360u32, 390, 430] {
        c.set_window_size(width, 844).await.expect("phone size");
        for path in &pages {
            c.goto(&format!("{}{path}", d.base)).await.expect("page");
            wait_js(&c, "the page", "return document.readyState === 'complete';").await;
            no_overflow(&c, &format!("{path} at {width} px")).await;
        }
    }
    c.set_window_size(390, 844).await.expect("phone size");
    c.goto(&format!("{}/", d.base)).await.expect("queue");
    shoot(&c, "queue-phone.png").await;
    c.goto(&format!("{}/jobs/{id}", d.base)).await.expect("job");
    shoot(&c, "job-phone.png").await;

    // The daemon goes away: the live page says so instead of freezing.
    c.goto(&format!("{}/devices", d.base))
        .await
        .expect("devices");
    wait_js(
        &c,
        "the live stream",
        "return document.body.dataset.liveReady === '1';",
    )
    .await;
    let stopping = tokio::spawn(d.stop());
    let banner = wait_js(
        &c,
        "the connection-lost banner",
        "const b = document.querySelector('#connection');
         return document.body.dataset.connection === 'lost' && b && !b.hidden && b.offsetHeight > 0 ? b.textContent : null;",
    )
    .await;
    assert!(format!("{banner}").contains("reconnecting"), "{banner}");
    shoot(&c, "connection-lost-phone.png").await;
    let _ = stopping.await;

    c.close().await.expect("close the browser");
    drop(driver);
    eprintln!("browser test took {:.1} s", started.elapsed().as_secs_f64());
}

/// The touch-target check: every visible interactive element (links, buttons, summaries, selects, inputs; a
/// checkbox or radio together with its labels) has a hit area of at least 44 × 44 CSS px: each point of a 44 px
/// square centred on it (on its label, for a tick box) hits the element itself, as `elementFromPoint` finds. The
/// page's `<details>` are opened first, so what they hold is checked too. Returns the elements that fall short.
const SMALL_TARGETS: &str = r#"
for (const d of document.querySelectorAll('details')) d.open = true;
const S = 44, bad = [];
const name = e => (e.tagName.toLowerCase() + (e.id ? '#' + e.id : '') + (e.className && typeof e.className === 'string' ? '.' + e.className.trim().split(/\s+/).join('.') : '')
  + ' "' + (e.textContent || e.value || e.name || '').trim().replace(/\s+/g, ' ').slice(0, 40) + '"');
const hits = (t, owner) => {
  t.scrollIntoView({ block: 'center', inline: 'center' });
  const r = t.getBoundingClientRect();
  if (r.width < S - 0.5 || r.height < S - 0.5) return `${Math.round(r.width)}×${Math.round(r.height)} px`;
  const cx = r.left + r.width / 2, cy = r.top + r.height / 2;
  // The centre, the middles of the square's sides (1 px in) and its corners (3 px in, for rounded corners).
  for (const dx of [-1, 0, 1]) for (const dy of [-1, 0, 1]) {
    const inset = dx && dy ? 3 : 1, x = cx + dx * (S / 2 - inset), y = cy + dy * (S / 2 - inset);
    if (x < 0 || y < 0 || x >= innerWidth || y >= innerHeight) return `off the screen at ${Math.round(x)},${Math.round(y)}`;
    const at = document.elementFromPoint(x, y);
    if (!at || !(t.contains(at) || owner.contains(at))) return `covered at ${Math.round(x - r.left)},${Math.round(y - r.top)} by ${at ? name(at) : 'nothing'}`;
  }
  return null;
};
const all = document.querySelectorAll('a[href], button, summary, select, textarea, input:not([type=hidden])');
for (const e of all) {
  if (e.getClientRects().length === 0 || getComputedStyle(e).visibility === 'hidden') continue;
  // A link kept off the screen until it has the focus (the skip link) is measured with the focus.
  const focusFirst = e.getBoundingClientRect().right < 0;
  if (focusFirst) e.focus();
  const targets = [e];
  if ((e.type === 'checkbox' || e.type === 'radio') && e.labels) targets.push(...e.labels);
  const why = targets.map(t => hits(t, e));
  if (focusFirst) e.blur();
  if (why.every(w => w !== null)) bad.push(name(e) + ': ' + why[0]);
}
scrollTo(0, 0);
return bad;
"#;

/// Asserts that every interactive element of the page has a 44 × 44 px hit area ([`SMALL_TARGETS`]).
async fn touch_targets(c: &Client, what: &str) -> Vec<String> {
    let bad = js(c, SMALL_TARGETS).await;
    bad.as_array()
        .map(|a| {
            a.iter()
                .map(|s| format!("{what}: {}", s.as_str().unwrap_or("?")))
                .collect()
        })
        .unwrap_or_else(|| vec![format!("{what}: the check gave {bad}")])
}

/// Chromium and chromedriver, or `None` when the test is to be skipped (it says so; with `CI` set it fails).
fn programs(test: &str) -> Option<(PathBuf, PathBuf)> {
    let chromium = find_program(
        "CHROMIUM",
        &["/usr/bin/chromium", "/usr/bin/chromium-browser"],
    );
    let chromedriver = find_program("CHROMEDRIVER", &["/usr/bin/chromedriver"]);
    match (chromium, chromedriver) {
        (Some(a), Some(b)) => Some((a, b)),
        _ => {
            let msg = "the browser test needs chromium and chromedriver (apt-get install chromium chromium-driver, \
                       or set CHROMIUM and CHROMEDRIVER)";
            if std::env::var_os("CI").is_some() {
                panic!("{msg}; CI is set, so a missing browser is a failure");
            }
            eprintln!("SKIPPED {test}: {msg}");
            None
        }
    }
}

/// Waits until job `id` is in one of `states` (through the API); returns the job.
async fn wait_state(api: &foldmold_tests::Api, id: i64, states: &[&str]) -> Value {
    let start = Instant::now();
    loop {
        let j = api.job(id).await;
        if states.iter().any(|s| j["state"] == *s) {
            return j;
        }
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "job {id} should reach {states:?}: {j}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Opens a page and waits for it.
async fn open(c: &Client, base: &str, path: &str) {
    c.goto(&format!("{base}{path}")).await.expect("open a page");
    wait_js(
        c,
        "the page (and its 3D view, if it has one)",
        "const b = document.querySelector('#model3d');
         return document.readyState === 'complete'
             && (!b || b.dataset.noWebgl || b.dataset.noModel || b.querySelector('canvas[data-drawn]'));",
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_webgl_the_job_page_says_so_and_keeps_its_flat_previews() {
    let Some((chromium, chromedriver)) =
        programs("without_webgl_the_job_page_says_so_and_keeps_its_flat_previews")
    else {
        return;
    };
    let d = TestDaemon::start(Options::default()).await;
    let maker = d.token("ana", Role::Maker).await;
    let ana = d.client(&maker);
    let r = ana
        .submit_mesh(
            "cube.obj",
            box_obj(40.0, 40.0, 40.0),
            r#"{"sheet": "a4", "ribs": [0, 0, 1]}"#,
        )
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let id = r.json["id"].as_i64().expect("job id");
    let j = wait_state(&ana, id, &["ready", "failed"]).await;
    assert_eq!(j["state"], "ready", "{j}");
    let profile = tempfile::tempdir().expect("profile dir");
    let driver = Driver::start(&chromedriver);
    // No WebGL at all (a browser without it, or with it turned off).
    let c = browser_with(
        &driver,
        &chromium,
        profile.path(),
        &["--disable-webgl", "--disable-3d-apis"],
    )
    .await;
    c.set_window_size(390, 844).await.expect("phone size");
    log_in(&c, &d.base, &maker).await;
    open(&c, &d.base, &format!("/jobs/{id}")).await;
    let seen = wait_js(
        &c,
        "the sheet previews",
        "const imgs = [...document.querySelectorAll('.sheets img')];
         if (!imgs.length || !imgs.every(i => i.complete && i.naturalWidth > 0)) return null;
         const b = document.querySelector('#model3d');
         return [b.dataset.noWebgl || '', b.hidden, document.querySelector('.no3d')?.textContent || '', imgs.length,
                 !!window.__foldmold3d, document.querySelectorAll('button.piece').length];",
    )
    .await;
    assert_eq!(seen[0], "1", "{seen}");
    assert_eq!(seen[1], true, "no empty 3D box: {seen}");
    assert!(
        seen[2]
            .as_str()
            .is_some_and(|t| t.contains("no WebGL") && t.contains("sheet previews")),
        "{seen}"
    );
    assert_eq!(seen[3], j["pages"], "every sheet's preview: {seen}");
    assert_eq!(seen[4], false, "{seen}");
    assert!(
        seen[5].as_u64().unwrap_or(0) > 0,
        "the pieces are still named: {seen}"
    );
    // A piece's button does nothing harmful without the view.
    c.find(Locator::Css("button.piece"))
        .await
        .expect("a piece button")
        .click()
        .await
        .expect("tap it");
    no_overflow(&c, "the job page without WebGL").await;
    shoot(&c, "job-no-webgl-phone.png").await;
    c.close().await.expect("close the browser");
    drop(driver);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_page_has_touch_targets_of_44_px_on_a_phone() {
    let Some((chromium, chromedriver)) =
        programs("every_page_has_touch_targets_of_44_px_on_a_phone")
    else {
        return;
    };
    // A slow cutter, so a cut is still running while its pages are looked at, and a quick one to finish one.
    let d = TestDaemon::start(Options {
        sims: vec![("sim".into(), 2.0), ("quick".into(), 500.0)],
        ..Options::default()
    })
    .await;
    let maker = d.token("ana", Role::Maker).await;
    let operator = d.token("olga", Role::Operator).await;
    let ana = d.client(&maker);
    let olga = d.client(&operator);
    let cube = || box_obj(40.0, 40.0, 40.0);
    let submit = |settings: &'static str| {
        let ana = &ana;
        async move {
            let r = ana.submit_mesh("cube.obj", cube(), settings).await;
            assert_eq!(r.status, 202, "{:?}", r.json);
            r.json["id"].as_i64().expect("job id")
        }
    };
    // With ribs (their own sheets), too large for its sheet (fails), one to cancel, one to cut to its end.
    let ribbed = submit(r#"{"fit_size": 120, "sheet": "a4", "ribs": [1, 1, 0]}"#).await;
    let failed = submit(r#"{"fit_size": 2000, "sheet": "a4"}"#).await;
    let cancelled = submit(r#"{"sheet": "a4", "ribs": [0, 0, 0]}"#).await;
    let done = submit(r#"{"sheet": "a4", "ribs": [0, 0, 0]}"#).await;
    for id in [ribbed, cancelled, done] {
        wait_state(&olga, id, &["ready"]).await;
    }
    wait_state(&olga, failed, &["failed"]).await;
    let r = olga
        .post(
            &format!("/api/v1/jobs/{cancelled}/cancel"),
            json!({"reason": "not needed"}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    let r = olga
        .post(
            &format!("/api/v1/jobs/{done}/cut"),
            json!({"device": "quick", "material_loaded": true}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    wait_state(&olga, done, &["done"]).await;

    let profile = tempfile::tempdir().expect("profile dir");
    let driver = Driver::start(&chromedriver);
    let c = browser(&driver, &chromium, profile.path()).await;
    c.set_window_size(390, 844).await.expect("phone size");
    let mut small = Vec::new();
    open(&c, &d.base, "/login").await;
    small.extend(touch_targets(&c, "/login").await);
    log_in(&c, &d.base, &maker).await;
    for path in [
        "/".to_string(),
        "/?mine=1".into(),
        "/?state=failed".into(),
        "/submit".into(),
        format!("/submit?from={failed}"),
        format!("/jobs/{ribbed}"),
        format!("/jobs/{failed}"),
        "/devices".into(),
    ] {
        open(&c, &d.base, &path).await;
        small.extend(touch_targets(&c, &format!("{path} (maker)")).await);
    }
    // A form sent back with an error (past the browser's own checks): it names the field by its label.
    open(&c, &d.base, "/submit").await;
    js(
        &c,
        "const f = document.querySelector(\"form[action='/submit']\"); f.noValidate = true;
         document.querySelector('#fit_size').value = '-5'; f.requestSubmit(); return true;",
    )
    .await;
    let said = wait_js(
        &c,
        "the form's error",
        "return document.readyState === 'complete' && document.querySelector('.alert.error')?.textContent;",
    )
    .await;
    let said = said.as_str().unwrap_or_default();
    assert!(
        said.contains("Fit to size (mm)") && !said.contains("fit_size"),
        "the error names the field by its label: {said}"
    );
    small.extend(touch_targets(&c, "/submit with an error").await);
    log_out(&c).await;

    log_in(&c, &d.base, &operator).await;
    let r = olga
        .post(
            &format!("/api/v1/jobs/{ribbed}/cut"),
            json!({"device": "sim", "material_loaded": true}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    wait_state(&olga, ribbed, &["cutting"]).await;
    for path in [
        "/".to_string(),
        "/devices".into(),
        format!("/jobs/{ribbed}"),
        format!("/jobs/{failed}"),
        format!("/jobs/{cancelled}"),
        format!("/jobs/{done}"),
    ] {
        open(&c, &d.base, &path).await;
        small.extend(touch_targets(&c, &format!("{path} (operator, cutting)")).await);
    }
    let r = olga
        .post(
            &format!("/api/v1/jobs/{ribbed}/cancel"),
            json!({"reason": "blade dull", "only_sheet": true}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    wait_state(&olga, ribbed, &["interrupted"]).await;
    for path in ["/devices".to_string(), format!("/jobs/{ribbed}")] {
        open(&c, &d.base, &path).await;
        small.extend(touch_targets(&c, &format!("{path} (operator, interrupted)")).await);
    }
    c.close().await.expect("close the browser");
    drop(driver);
    assert!(
        small.is_empty(),
        "{} interactive elements have less than a 44 × 44 px hit area at 390 × 844:\n{}",
        small.len(),
        small.join("\n")
    );
}

/// A file of the repository or of the shared meshes.
fn model_path(rel: &str) -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    path.canonicalize()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Submits `mesh` through the form (the form's defaults, then `setup`, a script run before sending); returns the
/// new job's id from the page it lands on.
async fn submit_form(c: &Client, base: &str, mesh: &Path, setup: &str) -> i64 {
    open(c, base, "/submit").await;
    c.find(Locator::Css("#mesh"))
        .await
        .expect("mesh field")
        .send_keys(&mesh.display().to_string())
        .await
        .expect("choose the mesh");
    js(c, &format!("{setup}; return true;")).await;
    c.find(Locator::Css("form[action='/submit'] button[type=submit]"))
        .await
        .expect("submit button")
        .click()
        .await
        .expect("submit");
    wait_js(
        c,
        "the new job's page",
        "const m = location.pathname.match(/^\\/jobs\\/(\\d+)$/); return m ? Number(m[1]) : null;",
    )
    .await
    .as_i64()
    .expect("job id")
}

/// A job's page at the laptop's and the phone's size: the 3D view drawn, no sideways scrolling and 44 px targets
/// on the phone, a screenshot of each (`walk-NAME-laptop.png`, `walk-NAME-phone.png`).
async fn both_sizes(c: &Client, base: &str, path: &str, name: &str, small: &mut Vec<String>) {
    c.set_window_size(1280, 800).await.expect("laptop size");
    open(c, base, path).await;
    shoot(c, &format!("walk-{name}-laptop.png")).await;
    let view = js(
        c,
        "const b = document.querySelector('#model3d canvas'); if (b) b.scrollIntoView({ block: 'center' }); return !!b;",
    )
    .await;
    if view == json!(true) {
        shoot(c, &format!("walk-{name}-3d-laptop.png")).await;
    }
    c.set_window_size(390, 844).await.expect("phone size");
    open(c, base, path).await;
    no_overflow(c, &format!("{path} ({name}) on a phone")).await;
    // The downloads come right after the job's state and numbers (they were once ~7,500 px down, after the
    // warnings): within the first two screens.
    let pdf = js(
        c,
        "const a = document.querySelector('a[download]'); return a ? a.getBoundingClientRect().top + scrollY : null;",
    )
    .await;
    if let Some(top) = pdf.as_f64() {
        assert!(
            top < 2.0 * 844.0,
            "{path} ({name}): the downloads are {top} px down"
        );
    }
    shoot(c, &format!("walk-{name}-phone.png")).await;
    small.extend(touch_targets(c, &format!("{path} ({name})")).await);
    if name == "spot" {
        // The page's first three screens at once: its state, numbers, downloads and the 3D view (for the README).
        c.set_window_size(390, 1540).await.expect("a tall phone");
        open(c, base, path).await;
        turn_3d(c, -60.0, 45.0, 2).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        shoot(c, &format!("walk-{name}-phone-tall.png")).await;
    }
    c.set_window_size(1280, 800).await.expect("laptop size");
}

/// Asserts that the submit form's fields line up: in each row of a `.grid-form`, the labels' tops, the boxes' tops
/// and the boxes' heights are the same.
async fn form_lines_up(c: &Client, what: &str) {
    let rows = js(
        c,
        "const rows = [];
         for (const g of document.querySelectorAll('.grid-form')) {
           // Fields side by side overlap vertically: they are one row of the grid.
           const fields = [...g.querySelectorAll(':scope > .field')].map(f => [f, f.getBoundingClientRect()]).sort((a, b) => a[1].top - b[1].top);
           let row = null, bottom = -Infinity;
           for (const [f, r] of fields) {
             if (r.top >= bottom - 1) { row = []; rows.push(row); }
             bottom = Math.max(bottom, r.bottom);
             const box = f.querySelector('select, input').getBoundingClientRect();
             row.push([f.querySelector('label').textContent, Math.round(box.top), Math.round(box.height)]);
           }
         }
         return rows;",
    )
    .await;
    let rows = rows.as_array().expect("rows").clone();
    assert!(rows.len() >= 2, "{what}: {rows:?}");
    let mut wide = false;
    for row in &rows {
        let row = row.as_array().expect("a row");
        wide |= row.len() > 1;
        for f in row {
            assert!(
                (f[1].as_i64().unwrap_or(0) - row[0][1].as_i64().unwrap_or(0)).abs() <= 1
                    && f[2] == row[0][2],
                "{what}: the fields of a row do not line up: {row:?}"
            );
        }
    }
    // On a laptop several fields share a row (so the check above compares something).
    if what == "laptop" {
        assert!(wide, "{what}: one field a row: {rows:?}");
    }
}

/// The 3D view's canvas as a short fingerprint: its share of non-white pixels and a sum of their positions.
const CANVAS_INK: &str = "const cv = document.querySelector('#model3d canvas');
     const c2 = document.createElement('canvas'); c2.width = cv.width; c2.height = cv.height;
     const x = c2.getContext('2d'); x.drawImage(cv, 0, 0);
     const d = x.getImageData(0, 0, c2.width, c2.height).data; let ink = 0, at = 0;
     for (let i = 0; i < d.length; i += 4) if (d[i] < 240 || d[i + 1] < 240 || d[i + 2] < 240) { ink++; at += (i / 4) % 997; }
     return [ink, at];";

/// Drags across the 3D view by `(dx, dy)` CSS px from its centre (turning the model), then zooms in `zoom_in`
/// wheel steps.
async fn turn_3d(c: &Client, dx: f64, dy: f64, zoom_in: u32) {
    js(
        c,
        &format!(
            "const cv = document.querySelector('#model3d canvas'); const r = cv.getBoundingClientRect();
             const x = r.left + r.width / 2, y = r.top + r.height / 2;
             const o = (cx, cy) => ({{ clientX: cx, clientY: cy, pointerId: 9, bubbles: true, isPrimary: true }});
             cv.dispatchEvent(new PointerEvent('pointerdown', o(x, y)));
             for (let k = 1; k <= 10; k++) cv.dispatchEvent(new PointerEvent('pointermove', o(x + {dx} * k / 10, y + {dy} * k / 10)));
             cv.dispatchEvent(new PointerEvent('pointerup', o(x + {dx}, y + {dy})));
             for (let k = 0; k < {zoom_in}; k++) cv.dispatchEvent(new WheelEvent('wheel', {{ deltaY: -100, bubbles: true, cancelable: true }}));
             return true;"
        ),
    )
    .await;
}

/// Dispatches a tap (pointer down and up) at `(x, y)` CSS px from the 3D view's top-left.
async fn tap_3d(c: &Client, x: f64, y: f64) {
    js(
        c,
        &format!(
            "const cv = document.querySelector('#model3d canvas'); const r = cv.getBoundingClientRect();
             const o = {{ clientX: r.left + {x}, clientY: r.top + {y}, pointerId: 7, bubbles: true, isPrimary: true }};
             cv.dispatchEvent(new PointerEvent('pointerdown', o)); cv.dispatchEvent(new PointerEvent('pointerup', o));
             return true;"
        ),
    )
    .await;
}

/// Starts job `job`'s next sheet on `device` from the device panel: with `first`, through the panel's "Ready to
/// cut" link and the job page's start form; otherwise in one step, with the start form the panel shows for the
/// device's next sheet. Checks the sheet's words and takes a screenshot (`shot`) of the form.
async fn start_from_panel(c: &Client, base: &str, device: &str, job: i64, first: bool, shot: &str) {
    open(c, base, "/devices").await;
    let form = if first {
        c.find(Locator::Css(&format!(
            "section[data-device='{device}'] a[data-start-job='{job}']"
        )))
        .await
        .expect("the job in the panel's ready list")
        .click()
        .await
        .expect("open its start form");
        wait_js(
            c,
            "the job's start form",
            &format!(
                "return location.pathname === '/jobs/{job}' && document.readyState === 'complete';"
            ),
        )
        .await;
        format!("#start-{device} form[data-start-form='{job}']")
    } else {
        format!("section[data-device='{device}'] form[data-start-form='{job}']")
    };
    let words = wait_js(
        c,
        "the next sheet's words",
        &format!(
            "const f = document.querySelector(\"{form}\");
             return f ? [f.querySelector('.next-sheet').textContent, f.querySelector('.load').textContent] : null;"
        ),
    )
    .await;
    let load = words[1].as_str().unwrap_or_default();
    assert!(
        words[0].as_str().is_some_and(|t| t.contains(" is next.")),
        "{words}"
    );
    assert!(load.starts_with("Load a"), "{words}");
    assert!(!load.contains(" a a") && !load.contains(" a4 "), "{words}");
    no_overflow(c, &format!("the start form of job {job} on {device}")).await;
    shoot(c, shot).await;
    click_fresh(c, &format!("{form} input[name=material_loaded]")).await;
    // Ticked, the form stays as it is while the panel follows the workshop live.
    assert_eq!(
        js(
            c,
            &format!(
                "return document.querySelector(\"{form} input[name=material_loaded]\").checked;"
            )
        )
        .await,
        true
    );
    click_fresh(c, &format!("{form} button[type=submit]")).await;
}

/// Clicks what `css` finds; when a live update replaced it between finding and clicking (a person's click would
/// have landed on the new one), finds it again.
async fn click_fresh(c: &Client, css: &str) {
    for _ in 0..5 {
        let e = c
            .find(Locator::Css(css))
            .await
            .unwrap_or_else(|e| panic!("{css}: {e}"));
        match e.click().await {
            Ok(_) => return,
            Err(e) if format!("{e:?}").contains("StaleElementReference") => {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            Err(e) => panic!("click {css}: {e}"),
        }
    }
    panic!("{css} was replaced five times in a row");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_workshop_day_with_the_examples_and_real_models_on_a_laptop_and_a_phone() {
    let test = "a_workshop_day_with_the_examples_and_real_models_on_a_laptop_and_a_phone";
    let Some((chromium, chromedriver)) = programs(test) else {
        return;
    };
    let started = Instant::now();
    // A quick cutter for sheet after sheet, and a slow one whose cut is still running when it is stopped.
    let d = TestDaemon::start(Options {
        sims: vec![("cutter".into(), 400.0), ("slow".into(), 3.0)],
        // The default limits: the ogre with every face (117,918 paths) is within them.
        ..Options::default()
    })
    .await;
    let maker = d.token("ana", Role::Maker).await;
    let operator = d.token("olga", Role::Operator).await;
    let ana = d.client(&maker);
    let olga = d.client(&operator);
    // A large model first (124,008 faces, every face kept): its 3D view is over the old 60,000-face limit.
    let ogre = std::fs::read(model_path("../shared/meshes/real/ogre.obj")).expect("ogre.obj");
    let r = ana
        .submit_mesh(
            "ogre.obj",
            ogre,
            r#"{"fit_size": 150, "detail": "as_modelled", "ribs": [0, 0, 0], "sheet": "a3"}"#,
        )
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let ogre = r.json["id"].as_i64();
    let profile = tempfile::tempdir().expect("profile dir");
    let driver = Driver::start(&chromedriver);
    let c = browser(&driver, &chromium, profile.path()).await;
    c.set_window_size(1280, 800).await.expect("laptop size");
    let mut small = Vec::new();

    // The maker, on a laptop: the examples and two real models through the form.
    log_in(&c, &d.base, &maker).await;
    // The form's fields line up, row by row (their boxes side by side, whether a field has a hint under it or not),
    // at a laptop's, a tablet's and a phone's width.
    for (w, h, name) in [
        (1280, 800, "laptop"),
        (820, 1180, "tablet"),
        (390, 844, "phone"),
    ] {
        c.set_window_size(w, h).await.expect("size");
        open(&c, &d.base, "/submit").await;
        form_lines_up(&c, name).await;
        no_overflow(&c, &format!("the submit form on a {name}")).await;
        shoot(&c, &format!("walk-submit-{name}.png")).await;
    }
    c.set_window_size(1280, 800).await.expect("laptop size");
    if let Some(id) = ogre {
        // While the large model is being made, its bar moves (it is not an empty bar).
        open(&c, &d.base, &format!("/jobs/{id}")).await;
        let bar = wait_js(
            &c,
            "the generating bar",
            "const p = document.querySelector('.progress.generating progress');
             if (!p) return null; const s = getComputedStyle(p);
             return [p.hasAttribute('value'), s.animationName, s.backgroundImage.includes('gradient'), p.getBoundingClientRect().width];",
        )
        .await;
        assert_eq!(bar[0], false, "making a pattern has no measure: {bar}");
        assert_eq!(bar[1], "making", "the bar moves: {bar}");
        assert_eq!(bar[2], true, "the bar is striped, not empty: {bar}");
        assert!(bar[3].as_f64().unwrap_or(0.0) > 40.0, "{bar}");
        shoot(&c, "walk-generating-laptop.png").await;
    }
    let cup = submit_form(&c, &d.base, &model_path("examples/cup.obj"), "").await;
    let grip = submit_form(&c, &d.base, &model_path("examples/grip.obj"), "").await;
    let spot = submit_form(
        &c,
        &d.base,
        &model_path("../shared/meshes/real/spot.obj"),
        "document.querySelector('#fit_size').value = '150'",
    )
    .await;
    let beetle = submit_form(
        &c,
        &d.base,
        &model_path("../shared/meshes/real/beetle.obj"),
        "document.querySelector('#fit_size').value = '150'",
    )
    .await;
    // Too large for its sheet: it fails, in the form's words, with the model's size.
    let big = submit_form(
        &c,
        &d.base,
        &model_path("examples/cup.obj"),
        "document.querySelector('#fit_size').value = '2000'",
    )
    .await;
    step(started, "submitted");
    for id in [cup, grip, spot, beetle] {
        let j = wait_state(&ana, id, &["ready", "failed"]).await;
        assert_eq!(j["state"], "ready", "{j}");
    }
    wait_state(&ana, big, &["failed"]).await;
    step(started, "made");
    for (id, name) in [
        (cup, "cup"),
        (grip, "grip"),
        (spot, "spot"),
        (beetle, "beetle"),
    ] {
        both_sizes(&c, &d.base, &format!("/jobs/{id}"), name, &mut small).await;
        let view = js(
            &c,
            "const b = document.querySelector('#model3d'); return b.dataset.noWebgl ? 'no-webgl' : (window.__foldmold3d ? 'drawn' : 'none');",
        )
        .await;
        assert_eq!(view, "drawn", "{name}");
    }

    // The cow in 3D on a laptop: a drag turns it (to face the front: the scans stand on Y), the wheel zooms; the
    // README's picture of the 3D view, with the sheets' previews loaded under it.
    c.set_window_size(1280, 1250)
        .await
        .expect("a tall laptop window");
    open(&c, &d.base, &format!("/jobs/{spot}")).await;
    let before = js(&c, CANVAS_INK).await;
    turn_3d(&c, -60.0, 45.0, 4).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let after = js(&c, CANVAS_INK).await;
    assert_ne!(before, after, "a drag turns the model");
    js(
        &c,
        "document.querySelector('#model3d').scrollIntoView({ block: 'start' }); scrollBy(0, -60); return true;",
    )
    .await;
    wait_js(
        &c,
        "the previews in view to load",
        "return [...document.querySelectorAll('.sheets img')].filter(i => i.getBoundingClientRect().top < innerHeight)
             .every(i => i.complete && i.naturalWidth > 0);",
    )
    .await;
    shoot(&c, "walk-spot-3d-front-laptop.png").await;

    // The cup's ribs in 3D: a rib picked on its sheet is shown on the model, a rib tapped on the model marks its
    // sheet.
    open(&c, &d.base, &format!("/jobs/{cup}")).await;
    let ribs = js(
        &c,
        &format!(
            "return fetch('/jobs/{cup}/files/pattern.json').then(r => r.json())
                 .then(p => p.pieces.filter(x => x.kind === 'rib').map(x => [x.id, x.page + 1]));"
        ),
    )
    .await;
    let ribs: Vec<(String, i64)> = ribs
        .as_array()
        .expect("ribs")
        .iter()
        .map(|r| {
            (
                r[0].as_str().unwrap_or("").to_string(),
                r[1].as_i64().unwrap_or(0),
            )
        })
        .collect();
    assert!(ribs.len() >= 4, "the cup has ribs by default: {ribs:?}");
    let shown = js(&c, "return window.__foldmold3d.ribs;").await;
    let mut names: Vec<&str> = ribs.iter().map(|(n, _)| n.as_str()).collect();
    names.sort_unstable();
    let mut shown: Vec<String> = serde_json::from_value(shown).expect("rib ids");
    shown.sort_unstable();
    assert_eq!(shown, names, "every rib is in the 3D view");
    let ticked = "return document.querySelector('#model3d-ribs').checked;";
    assert_eq!(js(&c, ticked).await, false, "the ribs are hidden at first");
    let (rib, rib_sheet) = &ribs[0];
    c.find(Locator::Css(&format!("button.piece[data-piece='{rib}']")))
        .await
        .expect("the rib's button on its sheet")
        .click()
        .await
        .expect("pick the rib");
    assert_eq!(
        js(&c, "return window.__foldmold3d.selected();").await,
        json!(rib)
    );
    assert_eq!(js(&c, ticked).await, true, "picking a rib shows the ribs");
    // Tap the model where a rib is: the rib is picked and its sheet marked.
    let at = js(
        &c,
        "const cv = document.querySelector('#model3d canvas'), w = cv.clientWidth, h = cv.clientHeight, ribs = window.__foldmold3d.ribs;
         for (let i = 1; i < 24; i++) for (let j = 1; j < 24; j++) {
           const p = window.__foldmold3d.pieceAt(w * i / 24, h * j / 24);
           if (p && ribs.includes(p)) return [w * i / 24, h * j / 24, p];
         }
         return null;",
    )
    .await;
    let (x, y) = (
        at[0].as_f64().expect("a rib in view"),
        at[1].as_f64().unwrap_or(0.0),
    );
    let tapped = at[2].as_str().unwrap_or("").to_string();
    js(&c, "window.__foldmold3d.select('', false); return true;").await;
    tap_3d(&c, x, y).await;
    assert_eq!(
        js(&c, "return window.__foldmold3d.selected();").await,
        json!(tapped)
    );
    let sheet = ribs.iter().find(|(n, _)| *n == tapped).map(|(_, s)| *s);
    let marked = js(
        &c,
        "return [...document.querySelectorAll('.sheets figure[data-selected]')].map(f => Number(f.dataset.sheet));",
    )
    .await;
    assert_eq!(marked, json!([sheet]), "the tapped rib's sheet is marked");
    let pressed = js(
        &c,
        "return document.querySelector('button.piece[aria-pressed=true]')?.dataset.piece;",
    )
    .await;
    assert_eq!(pressed, json!(tapped));
    js(
        &c,
        "document.querySelector('#model3d').scrollIntoView({ block: 'start' }); return true;",
    )
    .await;
    shoot(&c, "walk-cup-rib-3d-laptop.png").await;
    // With the ribs hidden, the same point is the cup (or nothing), never a rib.
    c.find(Locator::Css("#model3d-ribs"))
        .await
        .expect("the ribs' tick box")
        .click()
        .await
        .expect("hide the ribs");
    let under = js(
        &c,
        &format!("return window.__foldmold3d.pieceAt({x}, {y});"),
    )
    .await;
    assert!(
        !ribs.iter().any(|(n, _)| under == json!(n)),
        "hidden ribs are not picked: {under}"
    );
    shoot(&c, "walk-cup-no-ribs-laptop.png").await;
    let _ = rib_sheet;

    // The failed job: plain words, the model's size, then edit and resubmit with the upload kept.
    both_sizes(&c, &d.base, &format!("/jobs/{big}"), "failed", &mut small).await;
    let said = js(
        &c,
        "return document.querySelector('.status')?.textContent || '';",
    )
    .await;
    let said = said.as_str().unwrap_or_default().to_string();
    assert!(!said.contains("--"), "no command-line words: {said}");
    assert!(said.contains("The model as uploaded is"), "{said}");
    // What is too large and what to do, in the form's words (not "face 0 of the mesh").
    assert!(
        said.contains("The model is too large for the sheet: it is ")
            && said.contains("a piece can take on this sheet")
            && said.contains("Scale the model down to a fit size of at most ")
            && said.contains("mm (\u{201c}Fit to size (mm)\u{201d}), or use a larger sheet (\u{201c}Sheet\u{201d})")
            && !said.contains("face 0"),
        "{said}"
    );
    c.find(Locator::Css("a[data-owner-action=edit]"))
        .await
        .expect("edit and resubmit")
        .click()
        .await
        .expect("edit");
    wait_js(
        &c,
        "the form, filled in",
        &format!("return location.pathname === '/submit' && document.querySelector('input[name=from_job]')?.value === '{big}';"),
    )
    .await;
    assert_eq!(
        js(&c, "return document.querySelector('#fit_size').value;").await,
        "2000"
    );
    shoot(&c, "walk-edit-laptop.png").await;
    js(
        &c,
        "document.querySelector('#fit_size').value = '120'; return true;",
    )
    .await;
    c.find(Locator::Css("form[action='/submit'] button[type=submit]"))
        .await
        .expect("submit button")
        .click()
        .await
        .expect("resubmit");
    let again = wait_js(
        &c,
        "the resubmitted job's page",
        &format!("const m = location.pathname.match(/^\\/jobs\\/(\\d+)$/); return m && Number(m[1]) !== {big} ? Number(m[1]) : null;"),
    )
    .await
    .as_i64()
    .expect("job id");
    let j = wait_state(&ana, again, &["ready", "failed"]).await;
    assert_eq!(j["state"], "ready", "{j}");
    assert_eq!(j["mesh"]["file"], "cup.obj");
    assert_eq!(j["settings"]["fit_size"], 120.0);
    both_sizes(
        &c,
        &d.base,
        &format!("/jobs/{again}"),
        "resubmitted",
        &mut small,
    )
    .await;
    // Times read as "just now", the exact time in the title.
    let when = js(
        &c,
        "const t = document.querySelector('.details time'); return [t.textContent, t.title];",
    )
    .await;
    assert!(
        when[0] == "just now" || when[0].as_str().is_some_and(|t| t.ends_with("min ago")),
        "{when}"
    );
    assert!(
        when[1].as_str().is_some_and(|t| t.contains("UTC")),
        "{when}"
    );
    log_out(&c).await;
    step(started, "maker done");

    // The operator, on a phone: the grip sheet after sheet from the device panel. The first sheet from the
    // panel's "Ready to cut" list (through the job's start form); after it, the grip's next sheet is the
    // device's next, started on the panel in one step.
    c.set_window_size(390, 844).await.expect("phone size");
    log_in(&c, &d.base, &operator).await;
    let sheets = olga.job(grip).await["pages"].as_i64().expect("pages");
    assert!(sheets >= 3, "the grip takes several sheets: {sheets}");
    for n in 1..=3 {
        start_from_panel(
            &c,
            &d.base,
            "cutter",
            grip,
            n == 1,
            &format!("walk-next-sheet-{n}-phone.png"),
        )
        .await;
        let waited = Instant::now();
        loop {
            let j = olga.job(grip).await;
            if j["pages_cut"].as_i64() == Some(n) && j["state"] != "cutting" {
                break;
            }
            assert!(
                waited.elapsed() < Duration::from_secs(120),
                "sheet {n}: {j}"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    step(started, "three sheets of the grip");
    // The cow on the slow cutter: started, its sheet stopped, then the job cancelled.
    start_from_panel(&c, &d.base, "slow", spot, true, "walk-start-cow-phone.png").await;
    wait_state(&olga, spot, &["cutting"]).await;
    open(&c, &d.base, "/devices").await;
    wait_js(
        &c,
        "the cow cutting",
        &format!("return document.querySelector(\"section[data-device='slow'] [data-progress-job='{spot}']\") !== null;"),
    )
    .await;
    no_overflow(&c, "/devices while the cow is cut").await;
    small.extend(touch_targets(&c, "/devices (cutting)").await);
    open(&c, &d.base, "/devices").await;
    shoot(&c, "walk-cutting-phone.png").await;
    // The queue on a laptop while the cow is cut, its bar moving (the README's picture of the dashboard: a
    // window tall enough for every row).
    c.set_window_size(1280, 1330).await.expect("laptop size");
    open(&c, &d.base, "/").await;
    wait_js(
        &c,
        "the cow's bar and time left in the queue",
        &format!(
            "const b = document.querySelector(\"tr[data-job='{spot}'] [data-progress-job]\");
             return b && Number(b.dataset.progress) > 0.02 && (b.querySelector('.left')?.textContent || '').includes('left');"
        ),
    )
    .await;
    no_overflow(&c, "the queue while the cow is cut").await;
    shoot(&c, "walk-queue-cutting-laptop.png").await;
    c.set_window_size(390, 844).await.expect("phone size");
    open(&c, &d.base, "/devices").await;
    c.find(Locator::Css(
        "section[data-device='slow'] summary[data-action='stop-sheet']",
    ))
    .await
    .expect("stop this sheet")
    .click()
    .await
    .expect("open");
    let confirm = "section[data-device='slow'] details[data-confirm='stop-sheet'] form";
    shoot(&c, "walk-stop-confirm-phone.png").await;
    confirm_with_reason(&c, confirm, "paper jammed").await;
    let j = wait_state(&olga, spot, &["interrupted"]).await;
    assert_eq!(j["stop"]["reason"], "paper jammed");
    both_sizes(
        &c,
        &d.base,
        &format!("/jobs/{spot}"),
        "interrupted",
        &mut small,
    )
    .await;
    let said = js(
        &c,
        "return document.querySelector('[data-interrupted]').textContent;",
    )
    .await;
    let said = said.as_str().unwrap_or_default();
    assert!(
        said.contains("load a Cameo 12 × 12 in sheet of chipboard, then start sheet 1 again"),
        "the sheet's name keeps its capitals: {said}"
    );
    assert!(
        !said.contains("was stopped by"),
        "who stopped it is said once, below: {said}"
    );
    c.set_window_size(390, 844).await.expect("phone size");
    open(&c, &d.base, &format!("/jobs/{spot}")).await;
    c.find(Locator::Css("summary[data-action='cancel']"))
        .await
        .expect("cancel the job")
        .click()
        .await
        .expect("open");
    confirm_with_reason(&c, "details[data-confirm='cancel'] form", "cow not needed").await;
    let cancelled = wait_js(
        &c,
        "who cancelled and why",
        "const s = document.querySelector('.status.cancelled'); return s ? s.textContent : null;",
    )
    .await;
    assert!(
        format!("{cancelled}").contains("Cancelled by olga")
            && format!("{cancelled}").contains("cow not needed"),
        "{cancelled}"
    );
    shoot(&c, "walk-cancelled-phone.png").await;
    step(started, "stopped and cancelled");

    // The queue: open jobs first, newest first, then the finished ones (failed, cancelled, done), newest first.
    for (size, name) in [((1280, 800), "laptop"), ((390, 844), "phone")] {
        c.set_window_size(size.0, size.1).await.expect("size");
        open(&c, &d.base, "/").await;
        no_overflow(&c, &format!("the queue on a {name}")).await;
        // The ogre is on one sheet: "0 of 1 sheet cut", not "sheets".
        let text = js(&c, "return document.querySelector('main').textContent;").await;
        let text = text.as_str().unwrap_or_default();
        assert!(
            text.contains("0 of 1 sheet cut") && !text.contains(" of 1 sheets"),
            "{text}"
        );
        shoot(&c, &format!("walk-queue-{name}.png")).await;
        open(&c, &d.base, "/devices").await;
        no_overflow(&c, &format!("the panel on a {name}")).await;
        shoot(&c, &format!("walk-devices-{name}.png")).await;
    }
    small.extend(touch_targets(&c, "/devices (operator)").await);
    open(&c, &d.base, "/").await;
    small.extend(touch_targets(&c, "/ (operator)").await);

    // The large model's 3D view: every face, coloured by piece.
    if let Some(id) = ogre {
        let j = wait_state(&ana, id, &["ready", "failed"]).await;
        assert_eq!(j["state"], "ready", "{j}");
        let faces = j["report"]["faces"].as_u64().unwrap_or(0);
        assert!(faces > 60_000, "{faces}");
        c.set_window_size(1280, 800).await.expect("laptop size");
        open(&c, &d.base, &format!("/jobs/{id}")).await;
        let seen = js(
            &c,
            "const v = window.__foldmold3d; return v ? [v.triangles, v.faces, v.thinned, v.pieces.length, document.querySelector('#islands-count').textContent] : null;",
        )
        .await;
        assert_eq!(seen[0], json!(faces), "every face is drawn: {seen}");
        assert_eq!(seen[2], false, "{seen}");
        assert_eq!(
            seen[3].as_u64().map(|n| n.to_string()),
            seen[4].as_str().map(str::to_string),
            "one piece per island: {seen}"
        );
        let ink = js(
            &c,
            "const cv = document.querySelector('#model3d canvas');
             const c2 = document.createElement('canvas'); c2.width = cv.width; c2.height = cv.height;
             const x = c2.getContext('2d'); x.drawImage(cv, 0, 0);
             const d = x.getImageData(0, 0, c2.width, c2.height).data; let ink = 0;
             for (let i = 0; i < d.length; i += 4) if (d[i] < 240 || d[i + 1] < 240 || d[i + 2] < 240) ink++;
             return ink / (d.length / 4);",
        )
        .await;
        js(
            &c,
            "document.querySelector('#model3d').scrollIntoView({ block: 'start' }); return true;",
        )
        .await;
        shoot(&c, "walk-ogre-laptop.png").await;
        assert!(
            ink.as_f64().unwrap_or(0.0) > 0.02,
            "the ogre covers part of the view: {ink}"
        );
        step(started, "ogre shown");
    }
    c.close().await.expect("close the browser");
    drop(driver);
    assert!(
        small.is_empty(),
        "{} interactive elements have less than a 44 × 44 px hit area at 390 × 844:\n{}",
        small.len(),
        small.join("\n")
    );
    eprintln!("walkthrough took {:.1} s", started.elapsed().as_secs_f64());
}
