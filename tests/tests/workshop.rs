//! The workshop story over real HTTP: two makers submit molds, watch them become ready over SSE, an operator
//! cuts them on two devices, pauses, resumes and cancels, and the cutters' records match the patterns.

use foldmold_core::pattern::{PathKind, Pattern};
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_daemon::model::Role;
use foldmold_daemon::Store;
use foldmold_tests::{box_obj, reached, Options, TestDaemon};
use serde_json::json;
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_makers_submit_and_an_operator_cuts_pauses_resumes_and_cancels() {
    workshop_story(Options::default()).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_makers_submit_and_an_operator_cuts_pauses_resumes_and_cancels_on_postgres() {
    let test = "two_makers_submit_and_an_operator_cuts_pauses_resumes_and_cancels_on_postgres";
    if let Some((options, _db)) = foldmold_tests::on_postgres(test, Options::default()).await {
        workshop_story(options).await;
    }
}

async fn workshop_story(options: Options) {
    let d = TestDaemon::start(options).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let bo = d.client(&d.token("bo", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let mut events = ana.events(None).await;

    let a = ana
        .submit_mesh(
            "box.obj",
            box_obj(60.0, 40.0, 30.0),
            r#"{"fit_size": 80, "sheet": "cameo-12x12"}"#,
        )
        .await;
    assert_eq!(a.status, 202, "{:?}", a.json);
    let a_id = a.json["id"].as_i64().unwrap();
    assert_eq!(
        a.location.as_deref(),
        Some(format!("/api/v1/jobs/{a_id}").as_str())
    );
    assert_eq!(a.json["owner"], "ana");
    assert_eq!(a.json["state"], "queued");
    assert_eq!(a.json["mesh"]["file"], "box.obj");
    assert_eq!(a.json["settings"]["fit_size"], 80.0);
    let cube = std::fs::read("/work/shared/meshes/cube_quad_ascii.ply")
        .unwrap_or_else(|_| box_obj(30.0, 30.0, 30.0));
    let name = if cube.starts_with(b"ply") {
        "cube.ply"
    } else {
        "cube.obj"
    };
    let b = bo.submit_mesh(name, cube, "{}").await;
    assert_eq!(b.status, 202, "{:?}", b.json);
    let b_id = b.json["id"].as_i64().unwrap();

    // Both reach `ready`, and the stream tells of every step on the way.
    let seen = events
        .until("both jobs ready", |f| {
            reached(f, a_id, "ready") && reached(f, b_id, "ready")
        })
        .await;
    for id in [a_id, b_id] {
        assert!(
            reached(&seen, id, "queued") && reached(&seen, id, "generating"),
            "{seen:#?}"
        );
    }
    let ids: Vec<i64> = seen.iter().filter_map(|f| f.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids increase: {ids:?}");
    let job_a = ana.job(a_id).await;
    let pages_a = job_a["pages"].as_i64().unwrap();
    assert!(pages_a >= 1);
    assert!(job_a["report"]["islands"].as_u64().unwrap() >= 1);
    assert!(job_a["timings"]["generation_s"].as_f64().unwrap() > 0.0);

    // The maker cannot start a cut; the operator can.
    let body = json!({"device": "sim-a", "material_loaded": true});
    assert_eq!(
        ana.post(&format!("/api/v1/jobs/{a_id}/cut"), body.clone())
            .await
            .status,
        403
    );
    let started = op.post(&format!("/api/v1/jobs/{a_id}/cut"), body).await;
    assert_eq!(started.status, 202, "{:?}", started.json);
    assert_eq!(started.json["state"], "cutting");
    assert_eq!(started.json["device"], "sim-a");

    // Pause holds the cutter; resume lets it go on.
    let paused = op
        .post(&format!("/api/v1/jobs/{a_id}/pause"), json!({}))
        .await;
    assert_eq!(paused.status, 200, "{:?}", paused.json);
    assert_eq!(paused.json["paused"], true);
    let dev = op.get("/api/v1/devices/sim-a").await;
    assert_eq!(dev.json["state"], "paused");
    assert_eq!(dev.json["current_job"], a_id);
    tokio::time::sleep(Duration::from_millis(150)).await;
    let held = d.sim("sim-a").last_cut().map_or(0, |c| c.strokes.len());
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        d.sim("sim-a").last_cut().map_or(0, |c| c.strokes.len()),
        held,
        "no strokes while paused"
    );
    assert_eq!(
        op.post(&format!("/api/v1/jobs/{a_id}/pause"), json!({}))
            .await
            .status,
        409,
        "already paused"
    );
    let resumed = op
        .post(&format!("/api/v1/jobs/{a_id}/resume"), json!({}))
        .await;
    assert_eq!(resumed.status, 200, "{:?}", resumed.json);
    assert_eq!(resumed.json["paused"], false);

    // Meanwhile job B goes on the other device, and is cancelled mid-cut.
    let started_b = op
        .post(
            &format!("/api/v1/jobs/{b_id}/cut"),
            json!({"device": "sim-b", "material_loaded": true}),
        )
        .await;
    assert_eq!(started_b.status, 202, "{:?}", started_b.json);
    assert_eq!(
        bo.post(&format!("/api/v1/jobs/{b_id}/cancel"), json!({}))
            .await
            .status,
        403,
        "makers cannot stop a cut"
    );
    let cancel = op
        .post(&format!("/api/v1/jobs/{b_id}/cancel"), json!({}))
        .await;
    assert_eq!(cancel.status, 202, "{:?}", cancel.json);
    let b_end = op
        .wait_job(b_id, "cancelled", |j| j["state"] == "cancelled")
        .await;
    assert!(b_end["timings"]["finished_at"].is_string());
    let b_cut = d.sim("sim-b").last_cut().expect("sim-b cut something");
    assert!(!b_cut.complete, "the cancelled cut stopped early");

    // Every page of A gets cut, one sheet at a time.
    for page in 0..pages_a {
        if page > 0 {
            op.wait_state(a_id, "ready").await;
            let next = op
                .post(
                    &format!("/api/v1/jobs/{a_id}/cut"),
                    json!({"device": "sim-a", "material_loaded": true}),
                )
                .await;
            assert_eq!(next.status, 202, "{:?}", next.json);
        }
        let j = op
            .wait_job(a_id, "page cut", |j| {
                j["pages_cut"].as_i64() == Some(page + 1)
            })
            .await;
        assert_eq!(j["pages_cut"], page + 1);
    }
    let done = op.wait_state(a_id, "done").await;
    assert_eq!(done["progress"], 1.0);
    assert!(done["timings"]["cut_s"].as_f64().unwrap() > 0.0);

    // The simulator cut exactly the plan of the last page: scores before cuts, every stroke.
    let text = String::from_utf8(
        op.get(&format!("/api/v1/jobs/{a_id}/pattern.json"))
            .await
            .bytes,
    )
    .unwrap();
    let pattern = Pattern::from_json(&text).unwrap();
    let plan = Plan::build(&pattern, (pages_a - 1) as usize, &PlanOptions::default());
    let cut = d.sim("sim-a").last_cut().unwrap();
    assert!(cut.complete);
    assert_eq!(cut.page, (pages_a - 1) as usize);
    assert_eq!(cut.strokes.len(), plan.stroke_count());
    let kinds: Vec<PathKind> = cut.strokes.iter().map(|s| s.kind).collect();
    let first_cut = kinds.iter().position(|k| *k == PathKind::Cut).unwrap();
    assert!(
        kinds[first_cut..].iter().all(|k| *k == PathKind::Cut),
        "scores come before cuts: {kinds:?}"
    );

    // The history of A says who did what.
    let history = op.get(&format!("/api/v1/jobs/{a_id}/events")).await.json;
    let steps: Vec<(String, String, String)> = history["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["actor"].as_str().unwrap().into(),
                e["kind"].as_str().unwrap().into(),
                e["to"].as_str().unwrap_or("").into(),
            )
        })
        .collect();
    assert_eq!(steps[0], ("ana".into(), "created".into(), "queued".into()));
    assert!(
        steps.contains(&("olga".into(), "paused".into(), String::new())),
        "{steps:?}"
    );
    assert!(
        steps.contains(&("olga".into(), "resumed".into(), String::new())),
        "{steps:?}"
    );
    assert!(
        steps.contains(&("olga".into(), "state".into(), "cutting".into())),
        "{steps:?}"
    );
    assert_eq!(
        steps.last().unwrap(),
        &("system".into(), "state".into(), "done".into())
    );

    // Downloads in every format.
    for (file, kind) in [
        ("pattern.svg", "image/svg+xml"),
        ("pattern.pdf", "application/pdf"),
        ("pattern.png", "image/png"),
    ] {
        let r = ana.get(&format!("/api/v1/jobs/{a_id}/{file}")).await;
        assert_eq!((r.status, r.content_type.as_str()), (200, kind), "{file}");
        assert!(r.bytes.len() > 100);
    }

    // Metrics count the jobs by state and the devices.
    let m = String::from_utf8(op.get("/metrics").await.bytes).unwrap();
    assert!(m.contains("foldmold_jobs{state=\"done\"} 1"), "{m}");
    assert!(m.contains("foldmold_jobs{state=\"cancelled\"} 1"), "{m}");
    assert!(m.contains("foldmold_generation_seconds_count 2"), "{m}");
    assert!(
        m.contains("foldmold_device_state{device=\"sim-a\",state=\"idle\"} 1"),
        "{m}"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_ready_pattern_can_be_submitted_as_json_and_a_busy_device_queues_its_cuts_in_order() {
    busy_device_queues(Options::default()).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_busy_device_queues_its_cuts_in_order_on_postgres() {
    let test = "a_busy_device_queues_its_cuts_in_order_on_postgres";
    if let Some((options, _db)) = foldmold_tests::on_postgres(test, Options::default()).await {
        busy_device_queues(options).await;
    }
}

async fn busy_device_queues(options: Options) {
    let d = TestDaemon::start(Options {
        sims: vec![("sim-a".into(), 2.0)],
        ..options
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let one = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 100.0))
        .await;
    assert_eq!(one.status, 202, "{:?}", one.json);
    assert_eq!(one.json["state"], "ready");
    assert_eq!(one.json["pages"], 1);
    assert_eq!(one.json["warnings"][0]["code"], "test-warning");
    let mut ids = vec![one.json["id"].as_i64().unwrap()];
    for side in [50.0, 60.0] {
        let r = ana
            .submit_pattern(foldmold_tests::squares_pattern(1, side))
            .await;
        ids.push(r.json["id"].as_i64().unwrap());
    }
    let [one, two, three] = ids[..] else {
        unreachable!()
    };
    let cut = |id: i64, loaded: bool| {
        let op = &op;
        async move {
            op.post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": "sim-a", "material_loaded": loaded}),
            )
            .await
        }
    };

    let started = cut(one, true).await;
    assert_eq!(started.status, 202, "{:?}", started.json);
    assert_eq!(started.json["state"], "cutting");
    assert_eq!(started.json["queue"], serde_json::Value::Null);
    // The device is busy: the next cuts wait for it, in the order they were asked for.
    let queued = cut(two, true).await;
    assert_eq!(queued.status, 202, "{:?}", queued.json);
    assert_eq!(queued.json["state"], "ready");
    assert_eq!(
        queued.json["queue"],
        json!({"device": "sim-a", "position": 1})
    );
    let queued = cut(three, false).await;
    assert_eq!(
        queued.json["queue"],
        json!({"device": "sim-a", "position": 2})
    );
    let device = op.get("/api/v1/devices/sim-a").await.json;
    assert_eq!(device["queue"], json!([two, three]));
    assert_eq!(device["current_job"], one);
    let listed = op.get("/api/v1/jobs?device=sim-a&state=ready").await.json;
    assert_eq!(listed["total"], 2, "a queued job shows under its device");

    let del = ana.delete(&format!("/api/v1/jobs/{one}")).await;
    assert_eq!(del.status, 409, "not while cutting: {:?}", del.json);
    op.post(&format!("/api/v1/jobs/{one}/cancel"), json!({}))
        .await;
    op.wait_state(one, "cancelled").await;
    // Nothing starts by itself: the next job needs its sheet loaded and confirmed.
    assert_eq!(op.job(two).await["state"], "ready");
    // Job three is not first: asking for it again keeps it waiting behind two.
    let early = cut(three, true).await;
    assert_eq!(early.status, 202, "{:?}", early.json);
    assert_eq!(early.json["state"], "ready");
    assert_eq!(early.json["queue"]["position"], 2);
    // Two is first, but the operator must confirm the sheet.
    let unconfirmed = cut(two, false).await;
    assert_eq!(
        (unconfirmed.status, unconfirmed.json["field"].as_str()),
        (422, Some("material_loaded")),
        "{:?}",
        unconfirmed.json
    );
    let started = cut(two, true).await;
    assert_eq!(started.json["state"], "cutting", "{:?}", started.json);
    assert_eq!(
        op.get("/api/v1/devices/sim-a").await.json["queue"],
        json!([three])
    );
    op.wait_state(two, "done").await;
    // An operator can take a job out of the queue; it stays ready.
    let out = op.delete(&format!("/api/v1/jobs/{three}/cut")).await;
    assert_eq!(out.status, 200, "{:?}", out.json);
    assert_eq!(
        (out.json["state"].as_str(), &out.json["queue"]),
        (Some("ready"), &serde_json::Value::Null)
    );
    assert_eq!(
        op.delete(&format!("/api/v1/jobs/{three}/cut")).await.status,
        409
    );
    let kinds: Vec<String> = op.get(&format!("/api/v1/jobs/{three}/events")).await.json["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["kind"].as_str().unwrap_or_default().to_string())
        .collect();
    assert_eq!(kinds, ["created", "queued", "queued", "unqueued"]);
    op.post(&format!("/api/v1/jobs/{three}/cancel"), json!({}))
        .await;
    assert_eq!(ana.delete(&format!("/api/v1/jobs/{one}")).await.status, 204);
    assert_eq!(ana.get(&format!("/api/v1/jobs/{one}")).await.status, 404);
    let listed = ana.get("/api/v1/jobs?state=cancelled").await.json;
    assert_eq!(listed["total"], 1);
    assert_eq!(listed["jobs"][0]["id"], three);
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_next_sheet_of_a_job_comes_before_other_jobs_on_its_device() {
    let d = TestDaemon::start(Options {
        sims: vec![("sim-a".into(), 50.0)],
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let two_sheets = ana
        .submit_pattern(foldmold_tests::squares_pattern(2, 80.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let other = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 80.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let body = json!({"device": "sim-a", "material_loaded": true});
    let first = op
        .post(&format!("/api/v1/jobs/{two_sheets}/cut"), body.clone())
        .await;
    assert_eq!(first.json["state"], "cutting", "{:?}", first.json);
    let waiting = op.post(&format!("/api/v1/jobs/{other}/cut"), body).await;
    assert_eq!(waiting.json["queue"]["position"], 1);
    let after_one = op
        .wait_job(two_sheets, "one sheet cut", |j| j["pages_cut"] == 1)
        .await;
    assert_eq!(after_one["state"], "ready");
    assert_eq!(
        after_one["queue"],
        json!({"device": "sim-a", "position": 1})
    );
    assert_eq!(op.job(other).await["queue"]["position"], 2);
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stopping_the_daemon_mid_cut_leaves_the_job_interrupted() {
    let d = TestDaemon::start(Options {
        sims: vec![("sim-a".into(), 1.0)],
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let id = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 200.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    assert_eq!(
        op.post(
            &format!("/api/v1/jobs/{id}/cut"),
            json!({"device": "sim-a", "material_loaded": true})
        )
        .await
        .status,
        202
    );
    op.wait_job(id, "progress", |j| {
        j["progress"].as_f64().unwrap_or(0.0) > 0.0
    })
    .await;
    let watch = d.sim("sim-a").clone();
    let dir = d.stop().await;
    assert!(
        !watch.last_cut().unwrap().complete,
        "the cut was stopped, not finished"
    );
    let store = foldmold_daemon::SqliteStore::open(&dir.path().join("foldmold.db"))
        .await
        .unwrap();
    let job = store.job(id).await.unwrap().unwrap();
    assert_eq!(job.state.as_str(), "interrupted");
    assert!(job.error.unwrap().contains("stopped"));
    let events = store.job_events(id).await.unwrap();
    let last = events.iter().rfind(|e| e.kind == "state").unwrap();
    assert_eq!(
        (last.actor.as_str(), last.to.as_deref()),
        ("system", Some("interrupted"))
    );
    assert_eq!(
        events.last().unwrap().kind,
        "queued",
        "the interrupted job waits first for its device"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cut_on_the_mock_grbl_burns_the_pattern_and_a_cancel_leaves_the_laser_off() {
    let d = TestDaemon::start(Options {
        sims: Vec::new(),
        grbl: true,
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let devices = op.get("/api/v1/devices").await.json;
    assert_eq!(devices["devices"][0]["id"], "laser");
    assert_eq!(
        devices["devices"][0]["tools"]["cut"]["power_pct"], 80.0,
        "laser defaults for a GRBL model"
    );

    let small = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 40.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let r = op
        .post(
            &format!("/api/v1/jobs/{small}/cut"),
            json!({"device": "laser", "material_loaded": true}),
        )
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    op.wait_state(small, "done").await;
    let mock = d.grbl.as_ref().unwrap();
    let paths = mock.burn_paths();
    assert!(!mock.laser_firing(), "the laser is off after the job");
    // The 40 mm square's outline (cut at 80 % power) and its score line (20 %) were burnt, in that order of kinds.
    let s_max = mock.setting(30).unwrap();
    let powers: Vec<f64> = paths
        .iter()
        .map(|p| (p.s / s_max * 100.0).round())
        .collect();
    assert!(
        powers.contains(&20.0) && powers.contains(&80.0),
        "{powers:?}"
    );
    let first_cut = powers.iter().position(|p| *p == 80.0).unwrap();
    assert!(
        powers[..first_cut].iter().all(|p| *p == 20.0),
        "scores before cuts: {powers:?}"
    );
    let cut_len: f64 = paths
        .iter()
        .filter(|p| (p.s / s_max * 100.0).round() == 80.0)
        .flat_map(|p| {
            p.points
                .windows(2)
                .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        })
        .sum();
    assert!(
        (cut_len - 160.0).abs() < 2.0,
        "the outline is 160 mm (plus a short overcut): {cut_len}"
    );

    // A big square, cancelled mid-cut: the job is cancelled and the laser off.
    let big = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 250.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let r = op
        .post(
            &format!("/api/v1/jobs/{big}/cut"),
            json!({"device": "laser", "material_loaded": true,
                   "overrides": {"cut": {"speed": 100, "power_pct": 80}}}),
        )
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    op.wait_job(big, "progress", |j| {
        j["progress"].as_f64().unwrap_or(0.0) > 0.0
    })
    .await;
    // Pause is a feed hold: the head comes to rest with the laser off, and nothing more is burnt.
    let mock = d.grbl.as_ref().unwrap();
    assert_eq!(
        op.post(&format!("/api/v1/jobs/{big}/pause"), json!({}))
            .await
            .status,
        200
    );
    let start = std::time::Instant::now();
    while !mock.state().starts_with("Hold:0") {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no hold: {}",
            mock.state()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(!mock.laser_firing());
    let held = mock.burns().len();
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(mock.burns().len(), held, "nothing burnt while held");
    assert_eq!(
        op.get("/api/v1/devices/laser").await.json["state"],
        "paused"
    );
    assert_eq!(
        op.post(&format!("/api/v1/jobs/{big}/resume"), json!({}))
            .await
            .status,
        200
    );
    let start = std::time::Instant::now();
    while mock.burns().len() == held {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "resume did not go on: {}",
            mock.state()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    op.post(&format!("/api/v1/jobs/{big}/cancel"), json!({}))
        .await;
    op.wait_state(big, "cancelled").await;
    assert!(!mock.laser_firing(), "cancel leaves the laser off");
    assert_eq!(op.get("/api/v1/devices/laser").await.json["state"], "idle");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_device_that_errors_is_shown_in_error_until_an_operator_resets_it() {
    let faults = foldmold_drivers::mock::grbl::Faults {
        alarm_at_line: Some((6, 1)),
        ..Default::default()
    };
    let d = TestDaemon::start(Options {
        sims: Vec::new(),
        grbl: true,
        grbl_faults: faults,
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let id = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 40.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let other = ana
        .submit_pattern(foldmold_tests::squares_pattern(1, 40.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    op.post(
        &format!("/api/v1/jobs/{id}/cut"),
        json!({"device": "laser", "material_loaded": true}),
    )
    .await;
    let job = op
        .wait_job(id, "the cut to end", |j| j["state"] != "cutting")
        .await;
    assert_eq!(job["state"], "interrupted", "{job}");
    assert!(
        job["error"].as_str().unwrap().contains("the cut stopped"),
        "{job}"
    );
    let dev = op.get("/api/v1/devices/laser").await.json;
    assert_eq!(dev["state"], "error", "{dev}");
    assert!(!dev["last_error"].as_str().unwrap().is_empty());
    let r = op
        .post(
            &format!("/api/v1/jobs/{other}/cut"),
            json!({"device": "laser", "material_loaded": true}),
        )
        .await;
    assert_eq!(
        (r.status, r.code()),
        (503, "device_unavailable"),
        "{:?}",
        r.json
    );
    let reset = op.post("/api/v1/devices/laser/reset", json!({})).await;
    assert_eq!(
        (reset.status, reset.json["state"].as_str()),
        (200, Some("idle")),
        "{:?}",
        reset.json
    );
    assert!(reset.json["last_error"].is_null());
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mesh_is_cut_page_by_page_on_the_mock_cameo_exactly_as_planned() {
    let d = TestDaemon::start(Options {
        sims: Vec::new(),
        cameo: true,
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let dev = op.get("/api/v1/devices/cameo").await.json;
    assert_eq!(
        (dev["model"].as_str(), dev["state"].as_str()),
        (Some("cameo4"), Some("idle")),
        "{dev}"
    );
    let id = ana
        .submit_mesh("box.obj", box_obj(60.0, 40.0, 30.0), r#"{"fit_size": 80}"#)
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let job = op.wait_state(id, "ready").await;
    let pages = job["pages"].as_i64().unwrap();
    let text = String::from_utf8(
        op.get(&format!("/api/v1/jobs/{id}/pattern.json"))
            .await
            .bytes,
    )
    .unwrap();
    let pattern = Pattern::from_json(&text).unwrap();
    let mock = d.cameo.as_ref().unwrap();
    for page in 0..pages {
        mock.clear_records();
        let r = op
            .post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": "cameo", "material_loaded": true}),
            )
            .await;
        assert_eq!(r.status, 202, "{:?}", r.json);
        op.wait_job(id, "page cut", |j| {
            j["pages_cut"].as_i64() == Some(page + 1) && j["state"] != "cutting"
        })
        .await;
        let plan = Plan::build(&pattern, page as usize, &PlanOptions::default());
        let cuts = mock.cuts();
        assert_eq!(
            cuts.len(),
            plan.stroke_count(),
            "page {page}: one polyline per planned stroke"
        );
        for (cut, (_, stroke)) in cuts.iter().zip(plan.strokes()) {
            let (a, b) = (cut.points[0], stroke.points[0]);
            assert!(
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() < 0.1,
                "starts where planned"
            );
        }
        assert!(mock.violations().is_empty(), "{:?}", mock.violations());
    }
    assert_eq!(op.job(id).await["state"], "done");
    assert!(mock.is_idle());
    let _ = d.stop().await;
}
