//! `/api/v1/events`: a client that reconnects with `Last-Event-ID` gets everything it missed, once, in order.

use foldmold_daemon::model::Role;
use foldmold_tests::{squares_pattern, Frame, Options, TestDaemon};
use serde_json::json;
use std::time::Duration;

fn ids(frames: &[Frame]) -> Vec<i64> {
    frames.iter().filter_map(|f| f.id).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reconnecting_with_last_event_id_misses_nothing() {
    reconnecting_misses_nothing(Options::default()).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reconnecting_with_last_event_id_misses_nothing_on_postgres() {
    let test = "reconnecting_with_last_event_id_misses_nothing_on_postgres";
    if let Some((options, _db)) = foldmold_tests::on_postgres(test, Options::default()).await {
        reconnecting_misses_nothing(options).await;
    }
}

async fn reconnecting_misses_nothing(options: Options) {
    let d = TestDaemon::start(options).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);

    let mut first = ana.events(Some(0)).await;
    let a = ana.submit_pattern(squares_pattern(1, 40.0)).await.json["id"]
        .as_i64()
        .unwrap();
    let seen_first = first
        .until("job a created", |f| f.iter().any(|e| e.is_about(a)))
        .await;
    let last_seen = *ids(&seen_first).last().unwrap();
    drop(first);

    // While nobody listens: more jobs, a cut, a cancel.
    let b = ana.submit_pattern(squares_pattern(1, 40.0)).await.json["id"]
        .as_i64()
        .unwrap();
    op.post(
        &format!("/api/v1/jobs/{a}/cut"),
        json!({"device": "sim-a", "material_loaded": true}),
    )
    .await;
    op.wait_state(a, "done").await;
    ana.post(&format!("/api/v1/jobs/{b}/cancel"), json!({}))
        .await;

    let mut again = ana.events(Some(last_seen)).await;
    let seen_again = again
        .until("job b cancelled", |f| {
            f.iter()
                .any(|e| e.is_about(b) && e.data["to"] == "cancelled")
        })
        .await;
    // The replay, then live ones: one stream of consecutive ids with nothing twice.
    let mut all = ids(&seen_first);
    all.extend(ids(&seen_again));
    let mut full = ana.events(Some(0)).await;
    let everything = full
        .until("as many as seen", |f| f.len() >= all.len())
        .await;
    assert_eq!(
        all,
        ids(&everything),
        "first + after reconnect = everything stored"
    );
    assert!(
        all.windows(2).all(|w| w[1] == w[0] + 1),
        "no gaps, no repeats: {all:?}"
    );
    assert_eq!(ids(&seen_again)[0], last_seen + 1);
    let kinds: Vec<(String, String)> = seen_again
        .iter()
        .filter(|f| f.is_about(a))
        .map(|f| {
            (
                f.event.clone(),
                f.data["to"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    assert!(
        kinds.contains(&("job".into(), "cutting".into()))
            && kinds.contains(&("job".into(), "done".into())),
        "{kinds:?}"
    );
    assert!(
        seen_again
            .iter()
            .any(|f| f.event == "device" && f.data["subject_id"] == "sim-a"),
        "device changes too"
    );

    // A live listener also gets progress notes while a job cuts.
    let c = ana.submit_pattern(squares_pattern(1, 150.0)).await.json["id"]
        .as_i64()
        .unwrap();
    op.post(
        &format!("/api/v1/jobs/{c}/cut"),
        json!({"device": "sim-b", "material_loaded": true}),
    )
    .await;
    let mut progress = None;
    for _ in 0..200 {
        match again.next(Duration::from_secs(2)).await {
            Some(f) if f.event == "progress" && f.data["job"] == c => {
                progress = Some(f);
                break;
            }
            Some(_) => {}
            None => break,
        }
    }
    let p = progress.expect("a progress note");
    assert!(p.id.is_none(), "progress is not history");
    assert_eq!(p.data["device"], "sim-b");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_last_event_id_is_a_422() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let r = ana
        .http
        .get(format!("{}/api/v1/events", d.base))
        .bearer_auth(d.token("bo", Role::Maker).await)
        .header("Last-Event-ID", "yesterday")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let _ = ana;
    let _ = d.stop().await;
}
