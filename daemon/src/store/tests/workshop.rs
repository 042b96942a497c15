//! What only a shared (PostgreSQL) store does: two daemons' stores on one database.

use super::super::test_db::TestDatabase;
use super::super::*;
use crate::model::SYSTEM;
use futures::StreamExt;
use std::collections::BTreeSet;

async fn two(test: &str) -> Option<(TestDatabase, PgStore, PgStore)> {
    let db = TestDatabase::create(test).await?;
    let a = PgStore::open(&db.url, "daemon-a").await.unwrap();
    let b = PgStore::open(&db.url, "daemon-b").await.unwrap();
    Some((db, a, b))
}

fn queued(owner: &str) -> NewJob {
    NewJob {
        state: JobState::Queued,
        owner: owner.into(),
        mesh: None,
        settings: serde_json::json!({}),
        pattern: None,
        open_limit: None,
    }
}

fn device(id: &str, state: &str, job: Option<i64>) -> DeviceRow {
    DeviceRow {
        id: id.into(),
        model: "simulated".into(),
        state: state.into(),
        current_job: job,
        last_error: None,
    }
}

#[tokio::test]
async fn each_queued_job_is_claimed_by_exactly_one_daemon() {
    let Some((_db, a, b)) = two("each_queued_job_is_claimed_by_exactly_one_daemon").await else {
        return;
    };
    let mut ids = BTreeSet::new();
    for i in 0..24 {
        ids.insert(a.insert_job(queued(&format!("p{i}"))).await.unwrap().0.id);
    }
    let drain = |s: PgStore| async move {
        let mut got = Vec::new();
        while let Some((job, _)) = s.claim_queued().await.unwrap() {
            got.push(job.id);
        }
        got
    };
    let (ga, gb) = tokio::join!(
        tokio::spawn(drain(a.clone())),
        tokio::spawn(drain(b.clone()))
    );
    let (ga, gb) = (ga.unwrap(), gb.unwrap());
    let mut all: Vec<i64> = ga.iter().chain(gb.iter()).copied().collect();
    all.sort();
    assert_eq!(
        all,
        ids.iter().copied().collect::<Vec<_>>(),
        "every job claimed once"
    );
    let claimed_by_b: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE claimed_by = 'daemon-b'")
            .fetch_one(a.pool())
            .await
            .unwrap();
    assert_eq!(claimed_by_b as usize, gb.len());
    for id in ids {
        let events = a.job_events(id).await.unwrap();
        let claims = events
            .iter()
            .filter(|e| e.to.as_deref() == Some("generating"))
            .count();
        assert_eq!(claims, 1, "job {id}: {events:?}");
    }
}

#[tokio::test]
async fn a_reader_sees_every_event_of_concurrent_writers_in_order() {
    let Some((_db, a, b)) = two("a_reader_sees_every_event_of_concurrent_writers_in_order").await
    else {
        return;
    };
    let write = |s: PgStore, who: &'static str| async move {
        for i in 0..40 {
            s.record(NewEvent {
                actor: who.into(),
                subject: "device",
                subject_id: format!("{who}-{i}"),
                kind: "device",
                from: None,
                to: Some("idle".into()),
                message: None,
            })
            .await
            .unwrap();
        }
    };
    let reader = {
        let r = a.clone();
        tokio::spawn(async move {
            let mut seen = Vec::new();
            let mut last = 0;
            while seen.len() < 80 {
                for e in r.events_after(last, 7).await.unwrap() {
                    last = e.id;
                    seen.push(e.id);
                }
            }
            seen
        })
    };
    let (x, y) = tokio::join!(
        tokio::spawn(write(a.clone(), "a")),
        tokio::spawn(write(b.clone(), "b"))
    );
    x.unwrap();
    y.unwrap();
    let seen = reader.await.unwrap();
    let all: Vec<i64> = a
        .events_after(0, 1000)
        .await
        .unwrap()
        .iter()
        .map(|e| e.id)
        .collect();
    assert_eq!(
        seen, all,
        "the reader, reading while they wrote, missed none"
    );
}

#[tokio::test]
async fn a_dead_daemon_has_its_cuts_interrupted_and_its_devices_offline_once() {
    let Some((_db, a, b)) =
        two("a_dead_daemon_has_its_cuts_interrupted_and_its_devices_offline_once").await
    else {
        return;
    };
    a.heartbeat(Duration::from_secs(60)).await.unwrap();
    assert!(!b.heartbeat(Duration::from_secs(60)).await.unwrap());
    let view =
        serde_json::json!({"id": "b-sim", "state": "cutting", "current_job": 1, "progress": 0.4});
    b.publish_device(&device("b-sim", "cutting", Some(1)), &view)
        .await
        .unwrap();
    a.publish_device(
        &device("a-sim", "idle", None),
        &serde_json::json!({"id": "a-sim"}),
    )
    .await
    .unwrap();
    let (cut, _) = b.insert_job(queued("ana")).await.unwrap();
    let (gen, _) = b.insert_job(queued("bo")).await.unwrap();
    b.claim_queued().await.unwrap();
    b.claim_queued().await.unwrap();
    for (from, to) in [
        (JobState::Generating, JobState::Ready),
        (JobState::Ready, JobState::Cutting),
    ] {
        b.transition(
            cut.id,
            &[from],
            to,
            "olga",
            None,
            JobUpdate {
                device: Some(Some("b-sim".into())),
                ..JobUpdate::default()
            },
        )
        .await
        .unwrap();
    }
    assert!(
        a.sweep_expired().await.unwrap().is_empty(),
        "b's lease runs"
    );
    // b stops heartbeating: a lease of zero has run out at once.
    b.heartbeat(Duration::ZERO).await.unwrap();
    let events = a.sweep_expired().await.unwrap();
    let summary: Vec<(String, Option<String>)> = events
        .iter()
        .map(|e| (e.subject_id.clone(), e.to.clone()))
        .collect();
    assert_eq!(
        summary,
        [
            (cut.id.to_string(), Some("interrupted".into())),
            (gen.id.to_string(), Some("queued".into())),
            ("b-sim".into(), Some("offline".into())),
        ]
    );
    let job = a.job(cut.id).await.unwrap().unwrap();
    assert_eq!(job.state, JobState::Interrupted);
    assert!(job.error.unwrap().contains("daemon-b stopped answering"));
    assert!(a.sweep_expired().await.unwrap().is_empty(), "done once");
    assert!(
        b.sweep_expired().await.unwrap().is_empty(),
        "and by one daemon"
    );
    let devices = a.workshop_devices().await.unwrap();
    let shown: Vec<(&str, &str, Option<&str>, bool)> = devices
        .iter()
        .map(|d| {
            (
                d.row.id.as_str(),
                d.row.state.as_str(),
                d.daemon.as_deref(),
                d.daemon_live,
            )
        })
        .collect();
    assert_eq!(
        shown,
        [
            ("a-sim", "idle", Some("daemon-a"), true),
            ("b-sim", "offline", Some("daemon-b"), false)
        ]
    );
    let b_view = devices[1].view.as_ref().unwrap();
    assert_eq!(
        (b_view["state"].as_str(), b_view["current_job"].is_null()),
        (Some("offline"), true)
    );
    // b comes back: it learns it was marked down, and may drive its device again.
    assert!(b.heartbeat(Duration::from_secs(60)).await.unwrap());
    assert!(!b.heartbeat(Duration::from_secs(60)).await.unwrap());
    assert!(
        b.recover().await.unwrap().is_empty(),
        "nothing left for b to recover"
    );
}

#[tokio::test]
async fn recovery_leaves_the_other_daemons_work_alone() {
    let Some((_db, a, b)) = two("recovery_leaves_the_other_daemons_work_alone").await else {
        return;
    };
    let (j, _) = b.insert_job(queued("ana")).await.unwrap();
    b.claim_queued().await.unwrap();
    assert!(
        a.recover().await.unwrap().is_empty(),
        "a restarting does not touch b's generation"
    );
    assert_eq!(
        a.job(j.id).await.unwrap().unwrap().state,
        JobState::Generating
    );
    assert_eq!(b.recover().await.unwrap().len(), 1);
    assert_eq!(a.job(j.id).await.unwrap().unwrap().state, JobState::Queued);
}

#[tokio::test]
async fn a_device_id_belongs_to_one_live_daemon() {
    let Some((_db, a, b)) = two("a_device_id_belongs_to_one_live_daemon").await else {
        return;
    };
    a.heartbeat(Duration::from_secs(60)).await.unwrap();
    let v = serde_json::json!({});
    a.publish_device(&device("sim", "idle", None), &v)
        .await
        .unwrap();
    let err = b
        .publish_device(&device("sim", "idle", None), &v)
        .await
        .unwrap_err();
    assert!(
        matches!(&err, StoreError::DeviceTaken { device, daemon } if device == "sim" && daemon == "daemon-a"),
        "{err}"
    );
    assert!(err.to_string().contains("its own `id`"));
    a.heartbeat(Duration::ZERO).await.unwrap();
    b.publish_device(&device("sim", "idle", None), &v)
        .await
        .unwrap();
    let d = &b.workshop_devices().await.unwrap()[0];
    assert_eq!(d.daemon.as_deref(), Some("daemon-b"));
}

#[tokio::test]
async fn a_request_is_taken_once_by_its_daemon_and_answered() {
    let Some((_db, a, b)) = two("a_request_is_taken_once_by_its_daemon_and_answered").await else {
        return;
    };
    let person = serde_json::json!({"name": "olga", "role": "operator"});
    let id = a
        .send_request(
            "daemon-b",
            "b-sim",
            "cut",
            7,
            &person,
            &serde_json::json!({"device": "b-sim"}),
        )
        .await
        .unwrap();
    assert!(
        a.take_requests().await.unwrap().is_empty(),
        "not a's to take"
    );
    let b2 = b.clone();
    let (x, y) = tokio::join!(b.take_requests(), b2.take_requests());
    let taken: Vec<DeviceRequest> = x.unwrap().into_iter().chain(y.unwrap()).collect();
    assert_eq!(taken.len(), 1, "taken once");
    assert_eq!(
        (taken[0].id, taken[0].action.as_str(), taken[0].job),
        (id, "cut", 7)
    );
    assert_eq!(taken[0].person["name"], "olga");
    assert!(a.request_answer(id).await.unwrap().is_none());
    assert!(
        !a.withdraw_request(id).await.unwrap(),
        "too late to withdraw"
    );
    let answer = RequestAnswer {
        status: 200,
        body: serde_json::json!({"id": 7, "state": "cutting"}),
    };
    b.answer_request(id, &answer).await.unwrap();
    assert_eq!(a.request_answer(id).await.unwrap(), Some(answer));
    let late = a
        .send_request(
            "daemon-b",
            "b-sim",
            "pause",
            7,
            &person,
            &serde_json::json!({}),
        )
        .await
        .unwrap();
    assert!(a.withdraw_request(late).await.unwrap());
    assert!(
        b.take_requests().await.unwrap().is_empty(),
        "a withdrawn request is not done"
    );
}

#[tokio::test]
async fn every_daemon_hears_of_events_and_requests() {
    let Some((_db, a, b)) = two("every_daemon_hears_of_events_and_requests").await else {
        return;
    };
    let mut heard = a.listen().await.unwrap();
    let (_, e) = b.insert_job(queued("ana")).await.unwrap();
    let next = tokio::time::timeout(Duration::from_secs(10), heard.next())
        .await
        .unwrap();
    assert_eq!(next, Some(Notice::Event(e.id)));
    let id = b
        .send_request(
            "daemon-a",
            "a-sim",
            "cancel",
            1,
            &serde_json::json!({}),
            &serde_json::json!({}),
        )
        .await
        .unwrap();
    let next = tokio::time::timeout(Duration::from_secs(10), heard.next())
        .await
        .unwrap();
    assert_eq!(
        next,
        Some(Notice::Request {
            daemon: "daemon-a".into(),
            id,
            state: "pending".into()
        })
    );
}

#[tokio::test]
async fn files_are_shared_by_content_hash() {
    let Some((_db, a, b)) = two("files_are_shared_by_content_hash").await else {
        return;
    };
    let sha = "cd".repeat(32);
    assert!(b.blob(&sha).await.unwrap().is_none());
    a.put_blob(&sha, b"v 0 0 0\n").await.unwrap();
    a.put_blob(&sha, b"v 0 0 0\n").await.unwrap();
    assert_eq!(
        b.blob(&sha).await.unwrap().as_deref(),
        Some(&b"v 0 0 0\n"[..])
    );
}

#[tokio::test]
async fn a_sqlite_store_is_not_shared() {
    let dir = tempfile::tempdir().unwrap();
    let s = SqliteStore::open(&dir.path().join("t.db")).await.unwrap();
    assert!(s.workshop().is_none());
    let _ = SYSTEM;
}
