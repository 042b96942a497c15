//! The hostile corpus: inputs a hostile or careless workshop member sends (all made here, none stored), each
//! answered with the status and message that name the limit, the daemon still answering `/healthz` after it, and
//! the work bounded by the configured limits (refused before it starts, or stopped at its memory or time limit
//! with the worker free again).

use foldmold_daemon::model::Role;
use foldmold_tests::{box_obj, squares_pattern, Api, Options, TestDaemon};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

async fn daemon(toml: &str) -> TestDaemon {
    TestDaemon::start(Options {
        sims: vec![("sim".into(), 200.0)],
        toml: toml.into(),
        ..Options::default()
    })
    .await
}

/// `/healthz` answers 200.
async fn healthy(d: &TestDaemon) {
    let r = Api::new(&d.base, None).get("/healthz").await;
    assert_eq!(
        r.status, 200,
        "/healthz after the hostile input: {:?}",
        r.json
    );
}

/// A flat grid of `n × n` squares, each split into two triangles (`2 n²` faces), as OBJ.
fn grid_obj(n: usize) -> Vec<u8> {
    let mut s = String::new();
    for y in 0..=n {
        for x in 0..=n {
            s.push_str(&format!(
                "v {} {} {}\n",
                x as f64 * 2.0,
                y as f64 * 2.0,
                ((x * 7 + y * 3) % 5) as f64 * 0.1
            ));
        }
    }
    let at = |x: usize, y: usize| y * (n + 1) + x + 1;
    for y in 0..n {
        for x in 0..n {
            s.push_str(&format!(
                "f {} {} {}\n",
                at(x, y),
                at(x + 1, y),
                at(x + 1, y + 1)
            ));
            s.push_str(&format!(
                "f {} {} {}\n",
                at(x, y),
                at(x + 1, y + 1),
                at(x, y + 1)
            ));
        }
    }
    s.into_bytes()
}

fn files_in(d: &TestDaemon, sub: &str) -> usize {
    std::fs::read_dir(d.dir.path().join(sub)).map_or(0, |r| r.count())
}

async fn job_count(api: &Api) -> i64 {
    api.get("/api/v1/jobs").await.json["total"]
        .as_i64()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn subdivision_and_huge_polygons_are_refused_before_any_work_naming_the_limit() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    // 2,000 triangles subdivided 4 times: 512,000 faces, over the default 250,000.
    let r = ana
        .submit_mesh("grid.obj", grid_obj(32), r#"{"subdivide": 4}"#)
        .await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    assert_eq!(r.json["field"], "subdivide");
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("makes 524288 faces")
            && msg.contains("250000")
            && msg.contains("limits.max_faces"),
        "{msg}"
    );
    healthy(&d).await;
    // One face of 100,000 corners (cleaning it costs the square of that).
    let mut obj = String::new();
    let n = 100_000;
    for i in 0..n {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        obj.push_str(&format!("v {} {} 0\n", 50.0 * a.cos(), 50.0 * a.sin()));
    }
    obj.push('f');
    for i in 1..=n {
        obj.push_str(&format!(" {i}"));
    }
    obj.push('\n');
    let r = ana.submit_mesh("disc.obj", obj.into_bytes(), "{}").await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    assert_eq!(r.json["field"], "mesh");
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("face 1 has 100000 corners") && msg.contains("limits.max_face_corners"),
        "{msg}"
    );
    healthy(&d).await;
    // Nothing was stored or queued for either.
    assert_eq!(job_count(&ana).await, 0);
    assert_eq!(files_in(&d, "uploads"), 0);
    // Within the limit, the same grid is made.
    let r = ana
        .submit_mesh("grid.obj", grid_obj(4), r#"{"subdivide": 1}"#)
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    ana.wait_state(r.json["id"].as_i64().unwrap(), "ready")
        .await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_generation_past_its_memory_limit_fails_the_job_and_the_daemon_goes_on() {
    // Faces are let through so that the memory limit is what stops the work. The limit is on address space,
    // which a pattern maker of a few threads reserves 200–250 MiB of before it makes anything (at 256 MiB the
    // small job after it failed now and then): 512 MiB leaves a small job room and the big one none.
    let d = daemon("[limits]\nmax_faces = 100000000\ngeneration_memory_mib = 512\n").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    // 20,000 triangles subdivided 4 times: 5 million faces, far more than 512 MiB.
    let r = ana
        .submit_mesh("grid.obj", grid_obj(100), r#"{"subdivide": 4}"#)
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let id = r.json["id"].as_i64().unwrap();
    let job = ana
        .wait_job(id, "the job to fail", |j| j["state"] == "failed")
        .await;
    let error = job["error"].as_str().unwrap();
    assert!(
        error.contains("more memory than the limit of 512 MiB")
            && error.contains("generation_memory_mib"),
        "{error}"
    );
    healthy(&d).await;
    // The worker is free again: the next job is made.
    let r = ana
        .submit_mesh("box.obj", box_obj(40.0, 30.0, 20.0), "{}")
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    ana.wait_state(r.json["id"].as_i64().unwrap(), "ready")
        .await;
    // Nothing of the stopped generation is left.
    assert_eq!(files_in(&d, "tmp"), 0);
    assert_eq!(files_in(&d, "patterns"), 1);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_generation_past_its_time_is_stopped_its_output_discarded_and_the_worker_freed() {
    let d = daemon("[limits]\nmax_faces = 100000000\ngeneration_seconds = 1\n").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    // 131,072 faces: far more than a second's work.
    let r = ana
        .submit_mesh("grid.obj", grid_obj(32), r#"{"subdivide": 3}"#)
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let slow = r.json["id"].as_i64().unwrap();
    // Queued behind it: made once the slow one is stopped.
    let r = ana
        .submit_mesh("box.obj", box_obj(40.0, 30.0, 20.0), "{}")
        .await;
    let next = r.json["id"].as_i64().unwrap();
    let job = ana
        .wait_job(slow, "the slow job to fail", |j| j["state"] == "failed")
        .await;
    let error = job["error"].as_str().unwrap();
    assert!(
        error.contains("longer than the limit of 1 s and was stopped")
            && error.contains("generation_seconds"),
        "{error}"
    );
    ana.wait_state(next, "ready").await;
    healthy(&d).await;
    // The stopped generation wrote nothing that stays: one pattern, the box's.
    assert_eq!(files_in(&d, "tmp"), 0);
    assert_eq!(files_in(&d, "patterns"), 1);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_patterns_are_refused_before_they_are_stored_or_planned() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    // 300,000 paths (the default limit is 250,000): refused when the count passes the limit, while reading.
    let mut p = squares_pattern(1, 40.0);
    let path = json!({ "page": 0, "kind": "score", "piece": "P0", "closed": false, "points": [[30.0, 30.0], [40.0, 40.0]] });
    p["paths"] = Value::Array(vec![path.clone(); 300_000]);
    let r = ana.submit_pattern(p).await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    assert_eq!(r.json["field"], "pattern");
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("more than 250000 paths") && msg.contains("limits.max_pattern_paths"),
        "{msg}"
    );
    healthy(&d).await;
    // The reading stops at the limit: a document cut off after its 250,001st path is refused for the limit (a
    // parse of the whole text would have said it is cut off).
    let mut p = squares_pattern(1, 40.0);
    p["paths"] = Value::Array(vec![path.clone(); 250_001]);
    let mut body = serde_json::to_vec(&json!({ "pattern": p })).unwrap();
    let cut = body.len() - 200;
    body.truncate(cut);
    let r = ana
        .http
        .post(format!("{}/api/v1/jobs", d.base))
        .bearer_auth(d.token("bo", Role::Maker).await)
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 422);
    let answer: Value = r.json().await.unwrap();
    let msg = answer["message"].as_str().unwrap();
    assert!(msg.contains("limits.max_pattern_paths"), "{msg}");
    // Pieces are bounded as paths are.
    let mut p = squares_pattern(1, 40.0);
    let piece = p["pieces"][0].clone();
    p["pieces"] = Value::Array(vec![piece; 250_001]);
    let r = ana.submit_pattern(p).await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("more than 250000 pieces") && msg.contains("limits.max_pattern_paths"),
        "{msg}"
    );
    healthy(&d).await;
    // One path of a million points.
    let mut p = squares_pattern(1, 40.0);
    let points: Vec<Value> = (0..1_000_000)
        .map(|i| {
            json!([
                30.0 + (i % 100) as f64 * 0.1,
                30.0 + (i / 10_000) as f64 * 0.1
            ])
        })
        .collect();
    p["paths"][0]["points"] = Value::Array(points);
    let r = ana.submit_pattern(p).await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("path 0 has more than 100000 points")
            && msg.contains("limits.max_path_points"),
        "{msg}"
    );
    // A path past its sheet (the Cameo would clamp it to the edge).
    let mut p = squares_pattern(1, 40.0);
    p["paths"][1]["points"][1] = json!([400.0, 20.0]);
    let r = ana.submit_pattern(p).await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("(400, 20) mm, off its 304.8 × 304.8 mm sheet"),
        "{msg}"
    );
    healthy(&d).await;
    assert_eq!(job_count(&ana).await, 0);
    assert_eq!(files_in(&d, "patterns"), 0);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn echoed_input_is_a_short_excerpt_and_large_settings_are_refused() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    // One number of 20 MB.
    let mut obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 ".to_vec();
    obj.extend(std::iter::repeat_n(b'9', 20 << 20));
    obj.extend(b"x\nf 1 2 3\n");
    let r = ana.submit_mesh("big.obj", obj, "{}").await;
    assert_eq!(
        r.status,
        422,
        "{:?}",
        r.json["message"].as_str().map(str::len)
    );
    let msg = r.json["message"].as_str().unwrap();
    assert!(msg.len() <= 1000, "a message of {} bytes", msg.len());
    assert!(
        msg.starts_with("big.obj: at line 4") && msg.contains("bytes left out"),
        "{msg}"
    );
    assert!(r.bytes.len() < 2000, "a body of {} bytes", r.bytes.len());
    healthy(&d).await;
    // 14 MB of settings.
    let settings = format!(r#"{{"sheet": "{}"}}"#, "a".repeat(14 << 20));
    let r = ana
        .submit_mesh("box.obj", box_obj(40.0, 30.0, 20.0), &settings)
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["field"], "settings");
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("limits.max_settings_bytes") && msg.len() < 300,
        "{msg}"
    );
    // An unknown joint is refused at once, not after the unfolding.
    let r = ana
        .submit_mesh(
            "box.obj",
            box_obj(40.0, 30.0, 20.0),
            r#"{"joint": "dovetail-ish"}"#,
        )
        .await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    assert_eq!(r.json["field"], "joint");
    assert!(r.json["message"]
        .as_str()
        .unwrap()
        .contains("\"dovetail-ish\" is not a joint"));
    healthy(&d).await;
    assert_eq!(job_count(&ana).await, 0);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_mesh_parts_and_bidirectional_names_are_not_taken_silently() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let part = |name: &str| {
        reqwest::multipart::Part::bytes(box_obj(40.0, 30.0, 20.0)).file_name(name.to_string())
    };
    let form = reqwest::multipart::Form::new()
        .part("mesh", part("a.obj"))
        .part("mesh", part("b.obj"));
    let r = ana
        .http
        .post(format!("{}/api/v1/jobs", d.base))
        .bearer_auth(d.token("bo", Role::Maker).await)
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status().as_u16(), 422);
    let body: Value = r.json().await.unwrap();
    assert!(
        body["message"]
            .as_str()
            .unwrap()
            .contains("two `mesh` parts"),
        "{body}"
    );
    let r = ana
        .submit_mesh("cup\u{202e}jbo.exe.obj", box_obj(40.0, 30.0, 20.0), "{}")
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    assert_eq!(r.json["mesh"]["file"], "cupjbo.exe.obj");
    healthy(&d).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cut_overrides_out_of_range_are_refused_for_every_device() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olu", Role::Operator).await);
    let r = ana.submit_pattern(squares_pattern(1, 40.0)).await;
    let id = r.json["id"].as_i64().unwrap();
    for (over, field) in [
        (
            json!({"cut": {"speed": 3, "passes": 0}}),
            "overrides.cut.passes",
        ),
        (json!({"score": {"speed": -1}}), "overrides.score.speed"),
        (
            json!({"draw": {"speed": 5, "power_pct": 150}}),
            "overrides.draw.power_pct",
        ),
    ] {
        let r = op
            .post(
                &format!("/api/v1/jobs/{id}/cut"),
                json!({"device": "sim", "material_loaded": true, "overrides": over}),
            )
            .await;
        assert_eq!(r.status, 422, "{over}: {:?}", r.json);
        assert_eq!(r.json["field"], field);
    }
    assert_eq!(ana.job(id).await["state"], "ready");
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_heavy_cut_plan_never_holds_the_request_and_cancel_or_stop_ends_it() {
    let d = daemon("").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olu", Role::Operator).await);
    // 60,000 short cuts on one sheet, within the limits: a long plan.
    let mut p = squares_pattern(1, 40.0);
    let paths: Vec<Value> = (0..60_000)
        .map(|i| {
            let (x, y) = (10.0 + (i % 250) as f64 * 1.1, 10.0 + (i / 250) as f64 * 1.1);
            json!({ "page": 0, "kind": "cut", "piece": "P0", "closed": false, "points": [[x, y], [x + 0.5, y + 0.5]] })
        })
        .collect();
    p["paths"] = Value::Array(paths);
    let r = ana.submit_pattern(p.clone()).await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let id = r.json["id"].as_i64().unwrap();
    let cut = json!({"device": "sim", "material_loaded": true});
    let r = op
        .post(&format!("/api/v1/jobs/{id}/cut"), cut.clone())
        .await;
    assert_eq!(
        (r.status, r.json["state"].as_str()),
        (202, Some("cutting")),
        "{:?}",
        r.json
    );
    // Other requests on the device answer while it plans.
    let r = op.get("/api/v1/devices/sim").await;
    assert_eq!(r.status, 200);
    healthy(&d).await;
    let r = op
        .post(&format!("/api/v1/jobs/{id}/cancel"), json!({}))
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let job = ana
        .wait_job(id, "the cut to end", |j| j["state"] == "cancelled")
        .await;
    assert_eq!(job["pages_cut"], 0);
    // The device is free again.
    op.wait_job(id, "", |_| true).await;
    let r = ana.submit_pattern(p).await;
    let second = r.json["id"].as_i64().unwrap();
    let r = op.post(&format!("/api/v1/jobs/{second}/cut"), cut).await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    // A stop during the planning ends the daemon (as SIGTERM does), the job interrupted, not hanging.
    let dir = d.stop().await;
    let store = foldmold_daemon::SqliteStore::open(&dir.path().join("foldmold.db"))
        .await
        .unwrap();
    use foldmold_daemon::Store;
    let job = store.job(second).await.unwrap().unwrap();
    assert_eq!(job.state.as_str(), "interrupted");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn revoking_a_token_closes_its_open_event_streams() {
    let d = daemon("").await;
    let token = d.token("ana", Role::Maker).await;
    let admin = d.client(&d.token("ada", Role::Admin).await);
    let mut events = d.client(&token).events(None).await;
    let r = admin.delete("/api/v1/tokens/ana").await;
    assert_eq!(r.status, 204, "{:?}", r.json);
    // The stream ends: `next` gives up at its end, long before its 30 s wait (keep-alives come every 15 s).
    let start = Instant::now();
    while events.next(Duration::from_secs(30)).await.is_some() {}
    assert!(
        start.elapsed() < Duration::from_secs(14),
        "the stream stayed open {:?} after the revocation",
        start.elapsed()
    );
    healthy(&d).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn renders_are_bounded_in_pixels_and_cached_per_page_and_dpi() {
    let d = daemon("[limits]\nmax_render_pixels = 20000000\n").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let r = ana.submit_pattern(squares_pattern(3, 40.0)).await;
    let id = r.json["id"].as_i64().unwrap();
    // Three sheets side by side at 1200 dpi: about 50,000 × 15,000 px.
    let r = ana
        .get(&format!("/api/v1/jobs/{id}/pattern.png?dpi=1200"))
        .await;
    assert_eq!(r.status, 422, "{:?}", r.json);
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("limits.max_render_pixels") && msg.contains("20 megapixels"),
        "{msg}"
    );
    healthy(&d).await;
    // One page at 96 dpi is drawn once, then served from the cache.
    let r = ana
        .get(&format!("/api/v1/jobs/{id}/pattern.png?page=1"))
        .await;
    assert_eq!((r.status, r.content_type.as_str()), (200, "image/png"));
    assert_eq!(files_in(&d, "renders"), 1);
    let again = ana
        .get(&format!("/api/v1/jobs/{id}/pattern.png?page=1"))
        .await;
    assert_eq!(again.bytes, r.bytes);
    assert_eq!(files_in(&d, "renders"), 1);
    // Deleting the job removes its pattern and its renders.
    assert_eq!(ana.delete(&format!("/api/v1/jobs/{id}")).await.status, 204);
    assert_eq!(files_in(&d, "renders"), 0);
    assert_eq!(files_in(&d, "patterns"), 0);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_go_with_their_last_job_and_storage_and_failures_are_limited_per_person() {
    let d = daemon("[limits]\nmax_stored_mib = 1\nmax_failed_jobs = 1\n").await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let boxed = box_obj(40.0, 30.0, 20.0);
    let a = ana.submit_mesh("a.obj", boxed.clone(), "{}").await.json["id"]
        .as_i64()
        .unwrap();
    let b = ana.submit_mesh("b.obj", boxed.clone(), "{}").await.json["id"]
        .as_i64()
        .unwrap();
    ana.wait_state(a, "ready").await;
    ana.wait_state(b, "ready").await;
    // One upload (the same content), two patterns (each names its file).
    assert_eq!((files_in(&d, "uploads"), files_in(&d, "patterns")), (1, 2));
    // The same content is kept while a job uses it, and goes with the last.
    assert_eq!(ana.delete(&format!("/api/v1/jobs/{a}")).await.status, 204);
    assert_eq!((files_in(&d, "uploads"), files_in(&d, "patterns")), (1, 1));
    assert_eq!(ana.delete(&format!("/api/v1/jobs/{b}")).await.status, 204);
    assert_eq!((files_in(&d, "uploads"), files_in(&d, "patterns")), (0, 0));
    // The quota counts everything the person's jobs keep: 600 KB, then 600 KB more is over 1 MiB.
    let padded = |tag: &str| {
        let mut m = boxed.clone();
        m.extend(format!("# {tag}\n").bytes());
        m.extend(std::iter::repeat_n(b'#', 600 << 10));
        m.push(b'\n');
        m
    };
    let r = ana.submit_mesh("p.obj", padded("one"), "{}").await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    ana.wait_state(r.json["id"].as_i64().unwrap(), "ready")
        .await;
    let r = ana.submit_mesh("q.obj", padded("two"), "{}").await;
    assert_eq!(r.status, 413, "{:?}", r.json);
    let msg = r.json["message"].as_str().unwrap();
    assert!(
        msg.contains("limits.max_stored_mib") && msg.contains("quota of 1 MiB"),
        "{msg}"
    );
    // Failed jobs count: a mesh that parses but holds nothing to unfold fails; the next submission is refused
    // until it is deleted.
    let empty = b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n".to_vec();
    let r = ana.submit_mesh("flat.obj", empty.clone(), "{}").await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    let failed = r.json["id"].as_i64().unwrap();
    ana.wait_job(failed, "the job to fail", |j| j["state"] == "failed")
        .await;
    let r = ana.submit_mesh("flat.obj", empty, "{}").await;
    assert_eq!(r.status, 429, "{:?}", r.json);
    assert!(r.json["message"]
        .as_str()
        .unwrap()
        .contains("limits.max_failed_jobs"));
    healthy(&d).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pages_carry_a_content_security_policy_and_nosniff() {
    let d = daemon("").await;
    let r = reqwest::get(format!("{}/login", d.base)).await.unwrap();
    let h = r.headers();
    let csp = h
        .get("content-security-policy")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    assert!(
        csp.contains("frame-ancestors 'none'") && csp.contains("default-src 'self'"),
        "{csp}"
    );
    assert_eq!(h.get("x-content-type-options").unwrap(), "nosniff");
    assert_eq!(h.get("x-frame-options").unwrap(), "DENY");
    let r = reqwest::get(format!("{}/healthz", d.base)).await.unwrap();
    assert_eq!(
        r.headers().get("x-content-type-options").unwrap(),
        "nosniff"
    );
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_trickles_or_never_ends_its_headers_is_dropped_at_the_header_limit() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use tokio::net::TcpStream;
    let d = daemon("[limits]\nheader_read_seconds = 2\n").await;
    let addr = d.base.trim_start_matches("http://").to_string();
    let start = Instant::now();
    // Part of a request, then silence.
    let mut silent = TcpStream::connect(&addr).await.unwrap();
    silent
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: foldmold\r\nX-Wait: ")
        .await
        .unwrap();
    // A header trickled a byte every 200 ms, never ended.
    let mut trickler = TcpStream::connect(&addr).await.unwrap();
    let trickle = tokio::spawn(async move {
        trickler
            .write_all(b"GET /healthz HTTP/1.1\r\nHost: foldmold\r\nX-Slow: ")
            .await
            .unwrap();
        let mut buf = [0u8; 64];
        loop {
            tokio::time::sleep(Duration::from_millis(200)).await;
            if trickler.write_all(b"a").await.is_err() {
                return start.elapsed();
            }
            // Closed by the daemon: the read ends (0 bytes) or fails (reset) at once.
            if let Ok(r) =
                tokio::time::timeout(Duration::from_millis(1), trickler.read(&mut buf)).await
            {
                if matches!(r, Ok(0) | Err(_)) {
                    return start.elapsed();
                }
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the trickling client was never dropped"
            );
        }
    });
    // Meanwhile everyone else is answered, and a client whose headers take less than the limit too.
    for _ in 0..4 {
        healthy(&d).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let mut slowish = TcpStream::connect(&addr).await.unwrap();
    for part in [
        &b"GET /healthz HTTP/1.1\r\n"[..],
        b"Host: foldmold\r\n",
        b"Connection: close\r\n\r\n",
    ] {
        slowish.write_all(part).await.unwrap();
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    let mut answer = Vec::new();
    slowish.read_to_end(&mut answer).await.unwrap();
    assert!(
        answer.starts_with(b"HTTP/1.1 200"),
        "{}",
        String::from_utf8_lossy(&answer)
    );
    // The silent one is closed at its limit, with nothing sent back.
    let mut buf = [0u8; 256];
    let read = tokio::time::timeout(Duration::from_secs(15), silent.read(&mut buf))
        .await
        .expect("the connection with unfinished headers was still open 15 s after its 2 s limit");
    let closed_after = start.elapsed();
    assert!(matches!(read, Ok(0) | Err(_)), "{read:?}");
    assert!(
        closed_after >= Duration::from_millis(1500) && closed_after < Duration::from_secs(6),
        "closed after {closed_after:?}, the limit is 2 s"
    );
    let dropped_after = trickle.await.unwrap();
    assert!(
        dropped_after >= Duration::from_millis(1500) && dropped_after < Duration::from_secs(6),
        "the trickling client was dropped after {dropped_after:?}, the limit is 2 s"
    );
    healthy(&d).await;
    d.stop().await;
}
