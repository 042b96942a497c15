//! Bad requests get JSON errors `{error, message, field?}` with the right status, never a 500.

use foldmold_daemon::model::Role;
use foldmold_tests::{box_obj, squares_pattern, Options, TestDaemon};
use serde_json::json;

mod common {
    pub mod browser_upload;
}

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

// ---- Bad input over HTTP: the right 4xx with the JSON error body, and nothing stored. ----

use foldmold_daemon::store::JobFilter;
use foldmold_daemon::Store;
use foldmold_tests::{Api, Reply};

/// What the daemon holds: the job list as the API shows it, the store's job count and last event, and every
/// file of the data directory (but the database's own files) with its size.
#[derive(Debug, Clone, PartialEq)]
struct Held {
    listed: Vec<(i64, String)>,
    total: i64,
    store_jobs: i64,
    last_event: i64,
    files: Vec<(String, u64)>,
}

async fn held(d: &TestDaemon, op: &Api) -> Held {
    let list = op.get("/api/v1/jobs?limit=500").await;
    assert_eq!(list.status, 200, "{:?}", list.json);
    let listed = list.json["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| {
            (
                j["id"].as_i64().unwrap(),
                j["state"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let store = foldmold_daemon::SqliteStore::open(&d.dir.path().join("foldmold.db"))
        .await
        .unwrap();
    let (_, store_jobs) = store
        .jobs(&JobFilter {
            limit: 1000,
            ..JobFilter::default()
        })
        .await
        .unwrap();
    let last_event = store.last_event_id().await.unwrap();
    let mut files = Vec::new();
    walk(d.dir.path(), d.dir.path(), &mut files);
    files.sort();
    Held {
        listed,
        total: list.json["total"].as_i64().unwrap(),
        store_jobs,
        last_event,
        files,
    }
}

fn walk(root: &std::path::Path, dir: &std::path::Path, out: &mut Vec<(String, u64)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let path = entry.path();
        let name = path
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        if name.starts_with("foldmold.db") {
            continue;
        }
        if path.is_dir() {
            out.push((format!("{name}/"), 0));
            walk(root, &path, out);
        } else {
            out.push((name, entry.metadata().unwrap().len()));
        }
    }
}

/// A 4xx with `{error, message}` as JSON (and `field` when given).
#[track_caller]
fn refused(r: &Reply, status: u16, code: &str, field: Option<&str>, what: &str) {
    assert_eq!(
        (r.status, r.code()),
        (status, code),
        "{what}: {}",
        String::from_utf8_lossy(&r.bytes)
    );
    assert!(
        r.content_type.starts_with("application/json"),
        "{what}: {}",
        r.content_type
    );
    let message = r.json["message"].as_str().unwrap_or("");
    assert!(message.len() > 10, "{what}: message {message:?}");
    if let Some(f) = field {
        assert_eq!(r.json["field"].as_str(), Some(f), "{what}: {:?}", r.json);
    }
}

/// A multipart body made by hand, so file names reach the daemon exactly as written (clients would escape them).
/// One part of a hand-made multipart body: its name, its file name if any, its bytes.
type PartSpec<'a> = (&'a str, Option<&'a [u8]>, &'a [u8]);

fn multipart(parts: &[PartSpec]) -> (String, Vec<u8>) {
    let boundary = "fmBoundary7MA4YWxkTrZu0gW";
    let mut body = Vec::new();
    for (name, file_name, data) in parts {
        body.extend_from_slice(format!("--{boundary}\r\n").as_bytes());
        body.extend_from_slice(
            format!("Content-Disposition: form-data; name=\"{name}\"").as_bytes(),
        );
        if let Some(f) = file_name {
            body.extend_from_slice(b"; filename=\"");
            body.extend_from_slice(f);
            body.extend_from_slice(b"\"");
        }
        body.extend_from_slice(b"\r\n\r\n");
        body.extend_from_slice(data);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), body)
}

/// Waits until no job is queued or generating, so the data dir and the job list stand still.
async fn wait_until_generated(op: &Api) {
    let start = std::time::Instant::now();
    loop {
        let r = op.get("/api/v1/jobs?state=queued,generating").await;
        if r.json["total"] == 0 {
            return;
        }
        assert!(
            start.elapsed() < foldmold_tests::PATIENCE,
            "jobs still generating: {:?}",
            r.json
        );
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

/// A daemon with one job, and clients for Ana (a maker limited to 1 MiB; her token too) and Olga (an operator).
async fn start() -> (TestDaemon, Api, Api, String) {
    let d = TestDaemon::start(Options {
        // Ana may send 1 MiB; the daemon reads up to 4 MiB of a refused upload, so she gets the answer.
        toml: "[limits]\nmax_upload_mib = 4\n[limits.people.ana]\nmax_upload_mib = 1\n".into(),
        ..Options::default()
    })
    .await;
    let ana_token = d.token("ana", Role::Maker).await;
    let ana = d.client(&ana_token);
    let op = d.client(&d.token("olga", Role::Operator).await);
    // One job already there, so "unchanged" is about something.
    assert_eq!(
        ana.submit_pattern(squares_pattern(1, 30.0)).await.status,
        202
    );
    (d, ana, op, ana_token)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_uploads_get_413_and_nothing_is_stored() {
    let (d, ana, op, ana_token) = start().await;
    let before = held(&d, &op).await;
    let big = vec![b'#'; (1 << 20) + 4096];

    let r = ana.submit_mesh("big.obj", big.clone(), "{}").await;
    refused(&r, 413, "too_large", None, "multipart over the limit");
    assert!(r.json["message"].as_str().unwrap().contains("1 MiB"));

    // Far over the limit: refused from Content-Length.
    let r = ana.submit_mesh("huge.obj", vec![b'#'; 3 << 20], "{}").await;
    refused(&r, 413, "too_large", None, "declared length over the limit");

    // Sent without a length (chunked): refused while reading.
    let chunks: Vec<Result<Vec<u8>, std::io::Error>> =
        (0..40).map(|_| Ok(vec![b'#'; 64 << 10])).collect();
    let part =
        reqwest::multipart::Part::stream(reqwest::Body::wrap_stream(futures::stream::iter(chunks)))
            .file_name("stream.obj");
    let form = reqwest::multipart::Form::new().part("mesh", part);
    let resp = ana
        .http
        .post(format!("{}/api/v1/jobs", d.base))
        .bearer_auth(&ana_token)
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 413, "chunked upload over the limit");

    // A pattern as JSON over the limit.
    let mut pattern = squares_pattern(1, 30.0);
    pattern["warnings"][0]["message"] = json!("x".repeat((1 << 20) + 10));
    let r = ana.submit_pattern(pattern).await;
    refused(&r, 413, "too_large", None, "JSON over the limit");

    // A settings part over the limit.
    let (ct, body) = multipart(&[
        ("mesh", Some(b"box.obj"), &box_obj(10.0, 10.0, 10.0)),
        ("settings", None, &vec![b' '; (1 << 20) + 10]),
    ]);
    let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
    refused(&r, 413, "too_large", None, "settings over the limit");

    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_content_types_get_415_and_nothing_is_stored() {
    let (d, ana, op, ana_token) = start().await;
    let before = held(&d, &op).await;
    let mesh = box_obj(10.0, 10.0, 10.0);
    for ct in [
        "text/plain",
        "application/xml",
        "application/octet-stream",
        "application/x-www-form-urlencoded",
        "multipart/mixed; boundary=x",
        "image/png",
    ] {
        let r = ana.post_raw("/api/v1/jobs", ct, mesh.clone()).await;
        refused(&r, 415, "unsupported_media_type", None, ct);
        assert!(r.json["message"]
            .as_str()
            .unwrap()
            .contains("multipart/form-data"));
    }
    // No content type at all.
    let resp = ana
        .http
        .post(format!("{}/api/v1/jobs", d.base))
        .bearer_auth(&ana_token)
        .body(mesh.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 415, "no content type");
    // JSON that is a mesh, not a pattern submission.
    let r = ana
        .post_raw("/api/v1/jobs", "application/json", mesh.clone())
        .await;
    refused(&r, 400, "bad_request", None, "an OBJ sent as JSON");
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn broken_multipart_bodies_get_400_and_nothing_is_stored() {
    let (d, ana, op, _) = start().await;
    let before = held(&d, &op).await;
    let mesh = box_obj(10.0, 10.0, 10.0);
    let (ct, whole) = multipart(&[("mesh", Some(b"box.obj"), &mesh), ("settings", None, b"{}")]);
    let cases: Vec<(&str, String, Vec<u8>)> = vec![
        (
            "no boundary parameter",
            "multipart/form-data".into(),
            whole.clone(),
        ),
        (
            "another boundary than the body's",
            "multipart/form-data; boundary=elsewhere".into(),
            whole.clone(),
        ),
        (
            "cut off in the mesh part",
            ct.clone(),
            whole[..whole.len() / 2].to_vec(),
        ),
        (
            "no closing boundary",
            ct.clone(),
            whole[..whole.len() - 32].to_vec(),
        ),
        ("empty body", ct.clone(), Vec::new()),
        (
            "garbage",
            ct.clone(),
            (0..2000u32).map(|i| (i * 7919 % 251) as u8).collect(),
        ),
        (
            "a part without headers",
            ct.clone(),
            b"--fmBoundary7MA4YWxkTrZu0gW\r\n\r\nv 0 0 0\r\n--fmBoundary7MA4YWxkTrZu0gW--\r\n"
                .to_vec(),
        ),
    ];
    for (what, ct, body) in cases {
        let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
        assert!(
            r.status == 400 || r.status == 422,
            "{what}: {} {:?}",
            r.status,
            r.json
        );
        refused(&r, r.status, r.code(), None, what);
    }
    // Settings that are not JSON, and a mesh part that is empty.
    let (ct, body) = multipart(&[
        ("mesh", Some(b"box.obj"), &mesh),
        ("settings", None, b"{\"fit_size\": "),
    ]);
    let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
    refused(&r, 422, "invalid", Some("settings"), "settings not JSON");
    let (ct, body) = multipart(&[("mesh", Some(b"box.obj"), b""), ("settings", None, b"{}")]);
    let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
    refused(&r, 422, "invalid", Some("mesh"), "an empty mesh part");
    let (ct, body) = multipart(&[("mesh", None, &mesh)]);
    let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
    refused(
        &r,
        422,
        "invalid",
        Some("mesh"),
        "a mesh part with no file name",
    );
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_fields_get_422_naming_them_and_nothing_is_stored() {
    let (d, ana, op, _) = start().await;
    let before = held(&d, &op).await;
    let mesh = || box_obj(10.0, 10.0, 10.0);
    for (settings, field) in [
        (r#"{"colour": "red"}"#, "colour"),
        (r#"{"fit_size": 100, "fitsize": 100}"#, "fitsize"),
        (
            r#"{"rib_planes": [{"axis": "x", "offset": 1, "spin": 3}]}"#,
            "spin",
        ),
        (
            r#"{"joint_edges": [{"edge": [0, 1], "joint": "glue_tab", "depth": 2}]}"#,
            "depth",
        ),
    ] {
        let r = ana.submit_mesh("box.obj", mesh(), settings).await;
        refused(&r, 422, "invalid", Some(field), settings);
    }
    let r = ana
        .post(
            "/api/v1/jobs",
            json!({"pattern": squares_pattern(1, 30.0), "priority": 1}),
        )
        .await;
    refused(
        &r,
        422,
        "invalid",
        Some("priority"),
        "unknown submission field",
    );
    let mut pattern = squares_pattern(1, 30.0);
    pattern["colour"] = json!("red");
    let r = ana.submit_pattern(pattern).await;
    refused(&r, 422, "invalid", Some("pattern"), "unknown pattern field");
    let (ct, body) = multipart(&[
        ("mesh", Some(b"box.obj"), &mesh()),
        ("thumbnail", Some(b"t.png"), b"\x89PNG"),
    ]);
    let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
    refused(&r, 422, "invalid", Some("thumbnail"), "unknown part");
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn huge_numbers_get_422_naming_the_field_and_nothing_is_stored() {
    let (d, ana, op, _) = start().await;
    let before = held(&d, &op).await;
    let mesh = || box_obj(10.0, 10.0, 10.0);
    for (settings, field) in [
        (r#"{"scale": 1e300}"#, "scale"),
        (r#"{"fit_size": 1e20}"#, "fit_size"),
        (r#"{"margin": 1e9}"#, "margin"),
        (r#"{"tab_height": 1e15}"#, "tab_height"),
        (r#"{"subdivide": 4294967296}"#, "subdivide"),
        (r#"{"subdivide": 4294967295}"#, "subdivide"),
        (r#"{"faces": 18446744073709551615}"#, "faces"),
        (r#"{"faces": 1e30}"#, "faces"),
        (r#"{"joint_every": 18446744073709551615}"#, "joint_every"),
        (r#"{"score_density": 1000000000}"#, "score_density"),
        (r#"{"ribs": [4000000000, 0, 0]}"#, "ribs"),
        (r#"{"sheet": "1e9x1e9"}"#, "sheet"),
        (
            r#"{"cut_edges": [[0, 18446744073709551616]]}"#,
            "cut_edges[0][1]",
        ),
        (r#"{"fit_size": 1e400}"#, "settings"),
    ] {
        let r = ana.submit_mesh("box.obj", mesh(), settings).await;
        refused(&r, 422, "invalid", Some(field), settings);
    }
    // A pattern declaring more pages than anyone could cut, or a sheet a kilometre wide.
    for (key, value) in [
        ("pages", json!(1e30)),
        ("pages", json!(18446744073709551615u64)),
        ("pages", json!(4000000000u64)),
    ] {
        let mut pattern = squares_pattern(1, 30.0);
        pattern[key] = value.clone();
        let r = ana.submit_pattern(pattern).await;
        refused(
            &r,
            422,
            "invalid",
            Some("pattern"),
            &format!("{key}: {value}"),
        );
    }
    let mut pattern = squares_pattern(1, 30.0);
    pattern["sheet"]["width"] = json!(1e12);
    let r = ana.submit_pattern(pattern).await;
    refused(&r, 422, "invalid", Some("pattern"), "a 1e12 mm sheet");
    let mut pattern = squares_pattern(1, 30.0);
    pattern["paths"][0]["points"][0] = json!([1e300, 5.0]);
    let r = ana.submit_pattern(pattern).await;
    refused(&r, 422, "invalid", Some("pattern"), "a point at 1e300 mm");
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn path_tricks_in_file_names_are_sanitized_and_nothing_is_written_outside_the_data_dir() {
    let (d, ana, op, _) = start().await;
    let outside = [
        std::path::PathBuf::from("/etc/passwd.obj"),
        d.dir.path().join("../etc/passwd.obj"),
        d.dir.path().join("../passwd.obj"),
        d.dir.path().join("../../passwd.obj"),
    ];
    let existed: Vec<bool> = outside.iter().map(|p| p.exists()).collect();
    let long = format!("{}.obj", "a".repeat(10_000));
    let cases: Vec<(Vec<u8>, String)> = vec![
        (b"../../etc/passwd.obj".to_vec(), "passwd.obj".into()),
        (b"/etc/passwd.obj".to_vec(), "passwd.obj".into()),
        (b"..\\..\\Windows\\cup.obj".to_vec(), "cup.obj".into()),
        (b"C:\\models\\cup.obj".to_vec(), "cup.obj".into()),
        (b"uploads/../../x.obj".to_vec(), "x.obj".into()),
        (b"  spaced  .obj ".to_vec(), "spaced  .obj".into()),
        (
            long.clone().into_bytes(),
            format!("{}.obj", "a".repeat(116)),
        ),
    ];
    for (i, (sent, stored)) in cases.iter().enumerate() {
        let before = held(&d, &op).await;
        // Each upload differs, so each adds exactly one file under uploads/.
        let mut mesh = box_obj(10.0, 10.0, 10.0);
        mesh.extend_from_slice(format!("# {i}\n").as_bytes());
        let (ct, body) = multipart(&[("mesh", Some(sent), &mesh), ("settings", None, b"{}")]);
        let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
        let what = String::from_utf8_lossy(&sent[..sent.len().min(40)]).into_owned();
        assert_eq!(r.status, 202, "{what}: {:?}", r.json);
        assert_eq!(
            r.json["mesh"]["file"].as_str(),
            Some(stored.as_str()),
            "{what}"
        );
        let sha = r.json["mesh"]["sha256"].as_str().unwrap().to_string();
        let after = held(&d, &op).await;
        assert_eq!(after.store_jobs, before.store_jobs + 1);
        // New files: the upload, stored by its hash, and patterns the daemon made (or is writing) meanwhile.
        let new: Vec<_> = after
            .files
            .iter()
            .filter(|f| {
                !before.files.contains(f)
                    && !f.0.starts_with("patterns/")
                    && !f.0.starts_with("tmp/")
            })
            .collect();
        assert_eq!(
            new,
            [&(format!("uploads/{sha}"), mesh.len() as u64)],
            "{what}: only the upload, stored by its hash"
        );
    }
    wait_until_generated(&op).await;
    let files = held(&d, &op).await.files;
    for (name, _) in &files {
        let hashed = |dir: &str, ext: &str| {
            name.strip_prefix(dir)
                .and_then(|n| n.strip_suffix(ext))
                .is_some_and(|h| h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit()))
        };
        assert!(
            ["uploads/", "patterns/", "tmp/", "renders/"].contains(&name.as_str())
                || hashed("uploads/", "")
                || hashed("patterns/", ".json"),
            "an unexpected file in the data dir: {name}"
        );
    }
    for (p, existed) in outside.iter().zip(existed) {
        assert_eq!(p.exists(), existed, "{} was written", p.display());
    }
    let tmp: Vec<_> = std::fs::read_dir(d.dir.path().join("tmp"))
        .unwrap()
        .collect();
    assert!(tmp.is_empty(), "temporary files left: {tmp:?}");

    // Names that are nothing but a directory, or that no file name may hold.
    let before = held(&d, &op).await;
    let mesh = box_obj(10.0, 10.0, 10.0);
    for (sent, status) in [
        (&b"../.."[..], 422),
        (b"etc/", 422),
        (b"passwd", 422),
        (b"passwd.obj.exe", 422),
        // A NUL cannot be in a header; a line break ends the name before it is closed.
        (b"cup\0.obj", 400),
        (b"cup.obj\r\nContent-Type: text/html", 422),
    ] {
        let (ct, body) = multipart(&[("mesh", Some(sent), &mesh)]);
        let r = ana.post_raw("/api/v1/jobs", &ct, body).await;
        let what = String::from_utf8_lossy(sent).into_owned();
        let code = if status == 400 {
            "bad_request"
        } else {
            "invalid"
        };
        refused(&r, status, code, None, &what);
        if status == 422 {
            assert_eq!(r.json["field"], "mesh", "{what}");
        }
    }
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missing_and_forged_tokens_get_401_and_nothing_is_stored() {
    let (d, _ana, op, _) = start().await;
    let admin = d.client(&d.token("root", Role::Admin).await);
    let made = admin
        .post("/api/v1/tokens", json!({"name": "gone", "role": "maker"}))
        .await;
    let revoked = made.json["token"].as_str().unwrap().to_string();
    assert_eq!(admin.delete("/api/v1/tokens/gone").await.status, 204);
    let before = held(&d, &op).await;
    let valid_looking = format!("fm_{}", "0".repeat(64));
    let headers = [
        None,
        Some("".to_string()),
        Some("Bearer".to_string()),
        Some("Bearer ".to_string()),
        Some(format!("Bearer {valid_looking}")),
        Some(format!("Bearer {revoked}")),
        Some(format!("Basic {revoked}")),
        Some(format!("Bearer {revoked}x")),
        Some(format!("Bearer {}", "f".repeat(8000))),
        Some("Bearer ../../etc/passwd".to_string()),
    ];
    let (ct, body) = multipart(&[("mesh", Some(b"box.obj"), &box_obj(10.0, 10.0, 10.0))]);
    for header in &headers {
        for (ct, body) in [
            (ct.clone(), body.clone()),
            (
                "application/json".to_string(),
                serde_json::to_vec(&json!({"pattern": squares_pattern(1, 30.0)})).unwrap(),
            ),
        ] {
            let mut req = op
                .http
                .post(format!("{}/api/v1/jobs", d.base))
                .header("content-type", ct)
                .body(body);
            if let Some(h) = header {
                req = req.header("authorization", h);
            }
            let resp = req.send().await.unwrap();
            let status = resp.status().as_u16();
            let challenge = resp
                .headers()
                .get("www-authenticate")
                .map(|v| v.to_str().unwrap().to_string());
            let json: serde_json::Value = resp.json().await.unwrap();
            let what = header.as_deref().unwrap_or("no header");
            let what = &what[..what.len().min(40)];
            assert_eq!(
                (status, json["error"].as_str()),
                (401, Some("unauthorized")),
                "{what}"
            );
            assert_eq!(challenge.as_deref(), Some("Bearer"), "{what}");
            assert!(!json["message"].as_str().unwrap().is_empty());
        }
    }
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_makers_token_on_each_operator_endpoint_gets_403_and_changes_nothing() {
    let (d, ana, op, _) = start().await;
    let id = op.get("/api/v1/jobs").await.json["jobs"][0]["id"]
        .as_i64()
        .unwrap();
    let before = held(&d, &op).await;
    let job_before = op.job(id).await;
    let device_before = op.get("/api/v1/devices/sim-a").await.json;
    let cut = json!({"device": "sim-a", "material_loaded": true});
    let posts = [
        (format!("/api/v1/jobs/{id}/cut"), cut.clone()),
        (format!("/api/v1/jobs/{id}/pause"), json!({})),
        (format!("/api/v1/jobs/{id}/resume"), json!({})),
        ("/api/v1/devices/sim-a/reset".to_string(), json!({})),
        ("/api/v1/devices/sim-b/reset".to_string(), json!({})),
        (
            "/api/v1/tokens".to_string(),
            json!({"name": "eve", "role": "operator"}),
        ),
    ];
    for (path, body) in &posts {
        let r = ana.post(path, body.clone()).await;
        refused(&r, 403, "forbidden", None, path);
    }
    let r = ana.get("/api/v1/tokens").await;
    refused(&r, 403, "forbidden", None, "GET /api/v1/tokens");
    let r = ana.delete("/api/v1/tokens/olga").await;
    refused(&r, 403, "forbidden", None, "DELETE /api/v1/tokens/olga");
    assert_eq!(held(&d, &op).await, before, "nothing stored");
    assert_eq!(op.job(id).await, job_before, "the job is unchanged");
    assert_eq!(
        op.get("/api/v1/devices/sim-a").await.json,
        device_before,
        "the device is unchanged"
    );
    assert!(d.sim("sim-a").last_cut().is_none(), "nothing was cut");
    assert_eq!(
        op.get("/api/v1/me").await.status,
        200,
        "olga's token still works"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_the_job_limit_a_large_upload_is_answered_429_and_not_stored() {
    let d = TestDaemon::start(Options {
        toml: "[limits]\nmax_queued_jobs = 1\n".into(),
        ..Options::default()
    })
    .await;
    let token = d.token("ana", Role::Maker).await;
    let ana = d.client(&token);
    assert_eq!(
        ana.submit_pattern(squares_pattern(1, 30.0)).await.status,
        202
    );
    // Within the upload limit, and far more than the sockets buffer, so the answer must wait for the body.
    let big = box_obj(10.0, 10.0, 10.0)
        .into_iter()
        .chain(std::iter::repeat_n(b'#', 24 << 20))
        .collect::<Vec<u8>>();
    let r = ana.submit_mesh("big.obj", big, "{}").await;
    assert_eq!((r.status, r.code()), (429, "too_many_jobs"), "{:?}", r.json);
    // Sent as a browser sends it, the whole body before reading the answer.
    let sent = common::browser_upload::post_form(
        &d.base,
        "/api/v1/jobs",
        &[format!("Authorization: Bearer {token}")],
        "big.obj",
        vec![b'#'; 24 << 20],
        &[("settings", "{}")],
    )
    .await
    .expect("the client reads the answer, not a reset connection");
    assert_eq!(sent.status, 429, "{}", sent.body);
    assert!(sent.body.contains("too_many_jobs"), "{}", sent.body);
    assert_eq!(ana.get("/api/v1/jobs").await.json["total"], 1);
    assert_eq!(
        std::fs::read_dir(d.dir.path().join("uploads"))
            .unwrap()
            .count(),
        0,
        "the mesh was not stored"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn many_submissions_at_once_never_pass_the_job_limit() {
    let d = TestDaemon::start(Options {
        toml: "[limits]\nmax_queued_jobs = 3\n".into(),
        ..Options::default()
    })
    .await;
    let token = d.token("ana", Role::Maker).await;
    // Twelve at once, meshes and patterns mixed: each passes the early check before any is stored.
    let sends = (0..12).map(|i| {
        let ana = d.client(&token);
        async move {
            if i % 2 == 0 {
                ana.submit_mesh(
                    &format!("box{i}.obj"),
                    box_obj(10.0 + i as f64, 10.0, 10.0),
                    "{}",
                )
                .await
            } else {
                ana.submit_pattern(squares_pattern(1, 30.0)).await
            }
        }
    });
    let answers = futures::future::join_all(sends).await;
    let accepted = answers.iter().filter(|r| r.status == 202).count();
    let refused = answers
        .iter()
        .filter(|r| (r.status, r.code()) == (429, "too_many_jobs"))
        .count();
    assert_eq!(
        (accepted, refused),
        (3, 9),
        "{:?}",
        answers.iter().map(|r| r.status).collect::<Vec<_>>()
    );
    assert_eq!(d.client(&token).get("/api/v1/jobs").await.json["total"], 3);
    let _ = d.stop().await;
}
