//! Bad requests get JSON errors `{error, message, field?}` with the right status, never a 500.

use foldmold_daemon::model::Role;
use foldmold_tests::{box_obj, squares_pattern, Options, TestDaemon};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_submissions_name_what_is_wrong() {
    let toml = "[limits]\nmax_queued_jobs = 3\n[limits.people.ana]\nmax_upload_mib = 1\n";
    let d = TestDaemon::start(Options {
        toml: toml.into(),
        ..Options::default()
    })
    .await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let bo = d.client(&d.token("bo", Role::Maker).await);
    let mesh = || box_obj(10.0, 10.0, 10.0);

    let cases = [
        (r#"{"fit_size": 150, "colour": "red"}"#, "colour"),
        (r#"{"fit_size": -3}"#, "fit_size"),
        (r#"{"sheet": "napkin"}"#, "sheet"),
        (r#"{"joint": 7, "units": "furlong"}"#, "joint"),
        (r#"{"units": "furlong"}"#, "units"),
        ("[1, 2", "settings"),
    ];
    for (settings, field) in cases {
        let r = ana.submit_mesh("box.obj", mesh(), settings).await;
        assert_eq!(
            (r.status, r.code(), r.json["field"].as_str()),
            (422, "invalid", Some(field)),
            "{settings}: {:?}",
            r.json
        );
        assert!(!r.json["message"].as_str().unwrap().is_empty());
    }
    let r = ana.submit_mesh("box.docx", mesh(), "{}").await;
    assert_eq!((r.status, r.json["field"].as_str()), (422, Some("mesh")));
    let r = ana.submit_mesh("empty.obj", Vec::new(), "{}").await;
    assert_eq!((r.status, r.json["field"].as_str()), (422, Some("mesh")));
    let form = reqwest::multipart::Form::new().text("settings", "{}");
    let r = ana
        .http
        .post(format!("{}/api/v1/jobs", d.base))
        .bearer_auth(ana_token(&d).await)
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422, "no mesh part");
    let r = ana
        .post_raw("/api/v1/jobs", "text/plain", b"hello".to_vec())
        .await;
    assert_eq!(r.status, 415);
    let r = ana
        .post_raw(
            "/api/v1/jobs",
            "application/json",
            b"{\"pattern\": ".to_vec(),
        )
        .await;
    assert_eq!((r.status, r.code()), (400, "bad_request"));
    let r = ana
        .submit_pattern(json!({"schema": "foldmold.pattern/9"}))
        .await;
    assert_eq!((r.status, r.json["field"].as_str()), (422, Some("pattern")));
    let r = ana
        .post_raw(
            "/api/v1/jobs",
            "multipart/form-data; boundary=xyz",
            b"--xyz\r\nbroken".to_vec(),
        )
        .await;
    assert_eq!(r.status, 400, "{:?}", r.json);

    // Ana's uploads are limited to 1 MiB; Bo has the general 64 MiB.
    let big = vec![b'#'; 3 << 20];
    let r = ana.submit_mesh("big.obj", big.clone(), "{}").await;
    assert_eq!((r.status, r.code()), (413, "too_large"), "{:?}", r.json);
    let r = bo.submit_mesh("big.obj", big, "{}").await;
    assert_eq!(
        r.status, 202,
        "within Bo's limit (it fails later as a mesh): {:?}",
        r.json
    );
    let failed = bo
        .wait_job(r.json["id"].as_i64().unwrap(), "failed", |j| {
            j["state"] == "failed"
        })
        .await;
    assert!(!failed["error"].as_str().unwrap().is_empty());

    // Three open jobs each at most.
    for _ in 0..3 {
        assert_eq!(
            ana.submit_pattern(squares_pattern(1, 30.0)).await.status,
            202
        );
    }
    let r = ana.submit_pattern(squares_pattern(1, 30.0)).await;
    assert_eq!((r.status, r.code()), (429, "too_many_jobs"), "{:?}", r.json);
    assert_eq!(
        bo.submit_pattern(squares_pattern(1, 30.0)).await.status,
        202,
        "the limit is per person"
    );
    let _ = d.stop().await;
}

async fn ana_token(d: &TestDaemon) -> String {
    d.token("ana2", Role::Maker).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_on_jobs_and_devices_get_4xx() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let id = ana.submit_pattern(squares_pattern(2, 40.0)).await.json["id"]
        .as_i64()
        .unwrap();
    let path = format!("/api/v1/jobs/{id}/cut");
    let cut = |body| op.post(&path, body);

    let r = cut(json!({"device": "sim-a"})).await;
    assert_eq!(
        (r.status, r.json["field"].as_str()),
        (422, Some("material_loaded"))
    );
    let r = cut(json!({"device": "sim-a", "material_loaded": true, "speed": 3})).await;
    assert_eq!((r.status, r.json["field"].as_str()), (422, Some("speed")));
    let r = cut(json!({"device": "sim-a", "material_loaded": true, "page": 2})).await;
    assert_eq!((r.status, r.json["field"].as_str()), (422, Some("page")));
    let r = cut(json!({"device": "laser-9", "material_loaded": true})).await;
    assert_eq!((r.status, r.code()), (404, "not_found"));
    let r = op
        .post_raw(
            &format!("/api/v1/jobs/{id}/cut"),
            "application/json",
            b"{\"device\":".to_vec(),
        )
        .await;
    assert_eq!(r.status, 400);
    let r = cut(json!({"device": "sim-a", "material_loaded": true, "overrides": {"cut": {"speed": "fast"}}})).await;
    assert_eq!(
        (r.status, r.json["field"].as_str()),
        (422, Some("overrides.cut.speed")),
        "{:?}",
        r.json
    );

    assert_eq!(
        op.post(&format!("/api/v1/jobs/{id}/pause"), json!({}))
            .await
            .status,
        409,
        "not cutting"
    );
    assert_eq!(op.get("/api/v1/jobs/999").await.status, 404);
    assert_eq!(op.get("/api/v1/jobs/abc").await.status, 404);
    assert_eq!(
        op.get(&format!("/api/v1/jobs/{id}/pattern.docx"))
            .await
            .status,
        404
    );
    assert_eq!(
        op.get(&format!("/api/v1/jobs/{id}/pattern.png?dpi=100000"))
            .await
            .json["field"],
        "dpi"
    );
    assert_eq!(
        op.get(&format!("/api/v1/jobs/{id}/pattern.png?page=7"))
            .await
            .json["field"],
        "page"
    );
    assert_eq!(
        op.get("/api/v1/jobs?state=lost").await.json["field"],
        "state"
    );
    assert_eq!(op.get("/api/v1/jobs?limit=0").await.json["field"], "limit");
    assert_eq!(op.get("/api/v1/devices/nope").await.status, 404);
    assert_eq!(op.get("/api/v1/nothing-here").await.status, 404);

    // A job that is done cannot be cut again or cancelled.
    let cancelled = op
        .post(&format!("/api/v1/jobs/{id}/cancel"), json!({}))
        .await;
    assert_eq!(cancelled.json["state"], "cancelled");
    let r = cut(json!({"device": "sim-a", "material_loaded": true})).await;
    assert_eq!((r.status, r.code()), (409, "conflict"));
    assert_eq!(
        op.post(&format!("/api/v1/jobs/{id}/cancel"), json!({}))
            .await
            .status,
        409
    );
    let _ = d.stop().await;
}
