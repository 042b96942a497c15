//! The store's tests, each run once per backend: SQLite in a temporary directory, and PostgreSQL in a database of
//! its own on the server named by `FOLDMOLD_TEST_POSTGRES` (see [`super::test_db`]).

use super::test_db::TestDatabase;
use super::*;
use crate::model::{QueueSlot, SYSTEM};

/// A fresh store of one backend, with what keeps it alive.
enum TestStore {
    Sqlite(SqliteStore, #[allow(dead_code)] tempfile::TempDir),
    Postgres(PgStore, #[allow(dead_code)] TestDatabase),
}

impl TestStore {
    async fn sqlite() -> TestStore {
        let dir = tempfile::tempdir().unwrap();
        let s = SqliteStore::open(&dir.path().join("t.db")).await.unwrap();
        TestStore::Sqlite(s, dir)
    }

    async fn postgres(test: &str) -> Option<TestStore> {
        let db = TestDatabase::create(test).await?;
        let s = PgStore::open(&db.url, "daemon-a").await.unwrap();
        Some(TestStore::Postgres(s, db))
    }

    fn s(&self) -> &dyn Store {
        match self {
            TestStore::Sqlite(s, _) => s,
            TestStore::Postgres(s, _) => s,
        }
    }

    async fn exec(&self, sql: &str) -> Result<u64, sqlx::Error> {
        match self {
            TestStore::Sqlite(s, _) => {
                Ok(sqlx::query(sql).execute(s.pool()).await?.rows_affected())
            }
            TestStore::Postgres(s, _) => {
                Ok(sqlx::query(sql).execute(s.pool()).await?.rows_affected())
            }
        }
    }
}

/// Runs each named check once per backend, as tests `NAME::sqlite` and `NAME::postgres`.
macro_rules! on_both {
    ($($name:ident),* $(,)?) => {$(
        mod $name {
            #[tokio::test]
            async fn sqlite() {
                super::$name(super::TestStore::sqlite().await).await;
            }
            #[tokio::test]
            async fn postgres() {
                if let Some(t) = super::TestStore::postgres(concat!(stringify!($name), "::postgres")).await {
                    super::$name(t).await;
                }
            }
        }
    )*};
}

on_both!(
    a_transition_from_the_wrong_state_is_a_conflict_and_records_nothing,
    events_cannot_be_changed_or_deleted,
    recovery_requeues_generation_and_interrupts_cuts,
    jobs_are_listed_by_state_owner_and_device_in_pages,
    a_revoked_person_can_be_given_a_new_token,
    deleting_records_who_did_and_spares_a_cutting_job,
    devices_are_saved_and_updated,
    cut_queues_keep_their_order_per_device,
    an_interrupted_cut_waits_first_for_its_device_after_a_restart,
    concurrent_submissions_never_pass_the_job_limit,
    a_job_generating_during_two_crashes_in_a_row_is_not_tried_again,
    files_in_use_and_failed_jobs_are_counted,
    who_stopped_a_job_and_why_is_kept_and_cleared,
);

async fn who_stopped_a_job_and_why_is_kept_and_cleared(t: TestStore) {
    let s = t.s();
    let id = ready_id(s, "ana").await;
    assert_eq!(s.job(id).await.unwrap().unwrap().stop, None);
    let stop = crate::model::Stop {
        by: "olga".into(),
        reason: Some("blade dull".into()),
        at: crate::model::now(),
        scope: "sheet".into(),
    };
    let (job, _) = s
        .transition(
            id,
            &[JobState::Ready],
            JobState::Interrupted,
            "olga",
            Some("sheet 1 stopped".into()),
            JobUpdate {
                stop: Some(Some(stop.clone())),
                ..JobUpdate::default()
            },
        )
        .await
        .unwrap();
    assert_eq!(job.stop.as_ref(), Some(&stop));
    assert_eq!(s.job(id).await.unwrap().unwrap().stop, Some(stop.clone()));
    let listed = s
        .jobs(&JobFilter {
            limit: 10,
            ..JobFilter::default()
        })
        .await
        .unwrap()
        .0;
    assert_eq!(
        listed
            .iter()
            .find(|j| j.id == id)
            .and_then(|j| j.stop.clone()),
        Some(stop)
    );
    // A new cut clears it.
    let (job, _) = s
        .transition(
            id,
            &[JobState::Interrupted],
            JobState::Cutting,
            "olga",
            None,
            JobUpdate {
                stop: Some(None),
                ..JobUpdate::default()
            },
        )
        .await
        .unwrap();
    assert_eq!(job.stop, None);
    assert_eq!(s.job(id).await.unwrap().unwrap().stop, None);
}

async fn a_job_generating_during_two_crashes_in_a_row_is_not_tried_again(t: TestStore) {
    let s = t.s();
    let (a, _) = s.insert_job(new_job("ana")).await.unwrap();
    let (b, _) = s.insert_job(new_job("bo")).await.unwrap();
    // a: generating, then a crash: queued again.
    assert_eq!(s.claim_queued().await.unwrap().unwrap().0.id, a.id);
    s.recover().await.unwrap();
    assert_eq!(s.job(a.id).await.unwrap().unwrap().state, JobState::Queued);
    // b: generating, then a clean stop (the daemon queues it itself): that is no crash.
    assert_eq!(s.claim_queued().await.unwrap().unwrap().0.id, a.id);
    assert_eq!(s.claim_queued().await.unwrap().unwrap().0.id, b.id);
    s.transition(
        b.id,
        &[JobState::Generating],
        JobState::Queued,
        SYSTEM,
        Some(crate::store::STOPPED_DURING_GENERATION.into()),
        JobUpdate::default(),
    )
    .await
    .unwrap();
    // The second crash while a is generating: a is failed for good, saying why.
    let events = s.recover().await.unwrap();
    assert_eq!(events.len(), 1);
    let a = s.job(a.id).await.unwrap().unwrap();
    assert_eq!(a.state, JobState::Failed);
    assert_eq!(a.error.as_deref(), Some(crate::store::POISONED));
    assert!(a.timings.finished_at.is_some());
    // b, stopped cleanly once, crashes once: queued again.
    assert_eq!(s.claim_queued().await.unwrap().unwrap().0.id, b.id);
    s.recover().await.unwrap();
    assert_eq!(s.job(b.id).await.unwrap().unwrap().state, JobState::Queued);
}

async fn files_in_use_and_failed_jobs_are_counted(t: TestStore) {
    let s = t.s();
    let sha = "ab".repeat(32);
    assert!(!s.file_in_use(&sha).await.unwrap());
    let (r, _) = s.insert_job(ready_job("ana", 1)).await.unwrap();
    assert!(s.file_in_use(&sha).await.unwrap());
    assert!(!s.file_in_use(&"cd".repeat(32)).await.unwrap());
    s.delete_job(r.id, "ana").await.unwrap();
    assert!(!s.file_in_use(&sha).await.unwrap());
    let (q, _) = s.insert_job(new_job("ana")).await.unwrap();
    s.claim_queued().await.unwrap();
    assert_eq!(s.failed_jobs_of("ana").await.unwrap(), 0);
    s.transition(
        q.id,
        &[JobState::Generating],
        JobState::Failed,
        SYSTEM,
        None,
        JobUpdate::default(),
    )
    .await
    .unwrap();
    assert_eq!(s.failed_jobs_of("ana").await.unwrap(), 1);
    assert_eq!(s.failed_jobs_of("bo").await.unwrap(), 0);
}

fn new_job(owner: &str) -> NewJob {
    NewJob {
        state: JobState::Queued,
        owner: owner.into(),
        mesh: None,
        settings: serde_json::json!({"fit_size": 150}),
        pattern: None,
        open_limit: None,
    }
}

fn ready_job(owner: &str, pages: i64) -> NewJob {
    NewJob {
        state: JobState::Ready,
        owner: owner.into(),
        mesh: None,
        settings: serde_json::json!({}),
        pattern: Some(PatternRef {
            sha256: "ab".repeat(32),
            pages,
            warnings: vec![serde_json::json!({"code": "thin", "message": "a thin strip"})],
        }),
        open_limit: None,
    }
}

async fn a_transition_from_the_wrong_state_is_a_conflict_and_records_nothing(t: TestStore) {
    let s = t.s();
    let (job, created) = s.insert_job(new_job("ana")).await.unwrap();
    assert_eq!(
        (created.kind.as_str(), created.to.as_deref()),
        ("created", Some("queued"))
    );
    assert_eq!(job.settings["fit_size"], 150);
    let err = s
        .transition(
            job.id,
            &[JobState::Ready],
            JobState::Cutting,
            "olga",
            None,
            JobUpdate::default(),
        )
        .await
        .unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::Conflict {
                current: JobState::Queued,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(s.job_events(job.id).await.unwrap().len(), 1);
    let (moved, e) = s.claim_queued().await.unwrap().unwrap();
    assert_eq!(
        (moved.state, e.from.as_deref(), e.to.as_deref()),
        (JobState::Generating, Some("queued"), Some("generating"))
    );
    assert!(moved.timings.generation_started_at.is_some());
    assert!(
        s.claim_queued().await.unwrap().is_none(),
        "nothing else queued"
    );
    assert!(matches!(
        s.transition(
            99,
            &[JobState::Queued],
            JobState::Failed,
            "x",
            None,
            JobUpdate::default()
        )
        .await,
        Err(StoreError::NoJob(99))
    ));
}

async fn events_cannot_be_changed_or_deleted(t: TestStore) {
    t.s().insert_job(new_job("ana")).await.unwrap();
    assert!(t.exec("UPDATE events SET actor = 'mallory'").await.is_err());
    assert!(t.exec("DELETE FROM events").await.is_err());
    assert_eq!(t.s().events_after(0, 10).await.unwrap()[0].actor, "ana");
}

async fn recovery_requeues_generation_and_interrupts_cuts(t: TestStore) {
    let s = t.s();
    let (a, _) = s.insert_job(new_job("ana")).await.unwrap();
    let (b, _) = s.insert_job(new_job("bo")).await.unwrap();
    let (c, _) = s.insert_job(new_job("cy")).await.unwrap();
    s.claim_queued().await.unwrap();
    s.claim_queued().await.unwrap();
    s.save_device(&DeviceRow {
        id: "sim".into(),
        model: "simulated".into(),
        state: "cutting".into(),
        current_job: Some(b.id),
        last_error: None,
    })
    .await
    .unwrap();
    s.transition(
        b.id,
        &[JobState::Generating],
        JobState::Ready,
        SYSTEM,
        None,
        JobUpdate::default(),
    )
    .await
    .unwrap();
    s.transition(
        b.id,
        &[JobState::Ready],
        JobState::Cutting,
        "olga",
        None,
        JobUpdate {
            device: Some(Some("sim".into())),
            ..JobUpdate::default()
        },
    )
    .await
    .unwrap();
    let events = s.recover().await.unwrap();
    assert_eq!(events.len(), 2);
    assert_eq!(s.job(a.id).await.unwrap().unwrap().state, JobState::Queued);
    let b = s.job(b.id).await.unwrap().unwrap();
    assert_eq!(b.state, JobState::Interrupted);
    assert!(b.error.unwrap().contains("check the material"));
    assert_eq!(s.job(c.id).await.unwrap().unwrap().state, JobState::Queued);
    assert!(
        s.recover().await.unwrap().is_empty(),
        "recovery is idempotent"
    );
    let counts = s.count_by_state().await.unwrap();
    assert_eq!(
        counts
            .iter()
            .find(|(st, _)| *st == JobState::Queued)
            .unwrap()
            .1,
        2
    );
    assert_eq!(counts.len(), JobState::ALL.len());
}

async fn jobs_are_listed_by_state_owner_and_device_in_pages(t: TestStore) {
    let s = t.s();
    for owner in ["ana", "bo", "ana", "cy", "ana"] {
        s.insert_job(ready_job(owner, 2)).await.unwrap();
    }
    s.insert_job(new_job("ana")).await.unwrap();
    let (all, total) = s
        .jobs(&JobFilter {
            limit: 10,
            ..JobFilter::default()
        })
        .await
        .unwrap();
    assert_eq!((all.len(), total), (6, 6));
    assert!(all.windows(2).all(|w| w[0].id < w[1].id), "oldest first");
    let ready_of_ana = JobFilter {
        states: vec![JobState::Ready],
        owner: Some("ana".into()),
        limit: 2,
        offset: 1,
        ..JobFilter::default()
    };
    let (page, total) = s.jobs(&ready_of_ana).await.unwrap();
    assert_eq!(total, 3);
    assert_eq!(page.len(), 2);
    assert_eq!(page[0].id, all[2].id);
    assert_eq!(page[0].pages, Some(2));
    assert_eq!(page[0].warnings[0]["code"], "thin");
    s.transition(
        all[1].id,
        &[JobState::Ready],
        JobState::Cutting,
        "olga",
        None,
        JobUpdate {
            device: Some(Some("laser".into())),
            add_cut_s: Some(1.5),
            ..JobUpdate::default()
        },
    )
    .await
    .unwrap();
    let (on_laser, n) = s
        .jobs(&JobFilter {
            device: Some("laser".into()),
            limit: 10,
            ..JobFilter::default()
        })
        .await
        .unwrap();
    assert_eq!(
        (n, on_laser[0].id, on_laser[0].owner.as_str()),
        (1, all[1].id, "bo")
    );
    assert_eq!(on_laser[0].timings.cut_s, Some(1.5));
    let (both, n) = s
        .jobs(&JobFilter {
            states: vec![JobState::Queued, JobState::Cutting],
            limit: 10,
            ..JobFilter::default()
        })
        .await
        .unwrap();
    assert_eq!(n, 2);
    assert_eq!(both[1].state, JobState::Queued);
    assert_eq!(s.open_jobs_of("ana").await.unwrap(), 4);
}

async fn a_revoked_person_can_be_given_a_new_token(t: TestStore) {
    let s = t.s();
    let ana = s.create_person("ana", Role::Maker, "11").await.unwrap();
    assert_eq!((ana.role, ana.revoked_at), (Role::Maker, None));
    assert!(matches!(
        s.create_person("ana", Role::Admin, "22").await,
        Err(StoreError::PersonExists(_))
    ));
    assert_eq!(s.person_by_token("11").await.unwrap().unwrap().name, "ana");
    assert!(s.revoke_person("ana").await.unwrap());
    assert!(!s.revoke_person("ana").await.unwrap(), "already revoked");
    assert!(s.person_by_token("11").await.unwrap().is_none());
    let again = s.create_person("ana", Role::Operator, "33").await.unwrap();
    assert_eq!(again.role, Role::Operator);
    s.create_person("bo", Role::Admin, "44").await.unwrap();
    let names: Vec<String> = s
        .people()
        .await
        .unwrap()
        .into_iter()
        .map(|p| p.name)
        .collect();
    assert_eq!(names, ["ana", "bo"]);
}

async fn deleting_records_who_did_and_spares_a_cutting_job(t: TestStore) {
    let s = t.s();
    let (a, _) = s.insert_job(ready_job("ana", 1)).await.unwrap();
    let (b, _) = s.insert_job(ready_job("bo", 1)).await.unwrap();
    s.transition(
        b.id,
        &[JobState::Ready],
        JobState::Cutting,
        "olga",
        None,
        JobUpdate::default(),
    )
    .await
    .unwrap();
    let e = s.delete_job(a.id, "ana").await.unwrap();
    assert_eq!(
        (e.kind.as_str(), e.from.as_deref(), e.actor.as_str()),
        ("deleted", Some("ready"), "ana")
    );
    assert!(s.job(a.id).await.unwrap().is_none());
    assert!(matches!(
        s.delete_job(b.id, "olga").await,
        Err(StoreError::Conflict {
            current: JobState::Cutting,
            ..
        })
    ));
    assert!(matches!(
        s.delete_job(a.id, "ana").await,
        Err(StoreError::NoJob(_))
    ));
    let ids: Vec<i64> = s
        .events_after(0, 100)
        .await
        .unwrap()
        .iter()
        .map(|e| e.id)
        .collect();
    assert_eq!(ids.len(), 4);
    assert!(ids.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(s.last_event_id().await.unwrap(), *ids.last().unwrap());
    assert_eq!(s.events_after(ids[1], 1).await.unwrap()[0].id, ids[2]);
}

async fn devices_are_saved_and_updated(t: TestStore) {
    let s = t.s();
    let mut row = DeviceRow {
        id: "laser".into(),
        model: "grbl".into(),
        state: "idle".into(),
        current_job: None,
        last_error: None,
    };
    s.save_device(&row).await.unwrap();
    row.state = "error".into();
    row.last_error = Some("alarm 2".into());
    s.save_device(&row).await.unwrap();
    assert_eq!(
        t.exec("UPDATE devices SET model = model WHERE state = 'error' AND last_error = 'alarm 2'")
            .await
            .unwrap(),
        1
    );
    let e = s
        .record(NewEvent {
            actor: SYSTEM.into(),
            subject: "device",
            subject_id: "laser".into(),
            kind: "device",
            from: None,
            to: Some("error".into()),
            message: Some("alarm 2".into()),
        })
        .await
        .unwrap();
    assert_eq!(
        (e.subject.as_str(), e.to.as_deref()),
        ("device", Some("error"))
    );
}

// The cut queue (from the SQLite store's tests, now run on both).

async fn ready_id(s: &dyn Store, owner: &str) -> i64 {
    let (job, _) = s
        .insert_job(NewJob {
            state: JobState::Ready,
            ..new_job(owner)
        })
        .await
        .unwrap();
    job.id
}

fn ask(job: i64, device: &str, front: bool) -> CutAsk {
    CutAsk {
        job,
        device: device.into(),
        page: None,
        overrides: serde_json::json!({}),
        actor: "olga".into(),
        front,
    }
}

async fn queue_of(s: &dyn Store, device: &str) -> Vec<i64> {
    s.device_queue(device)
        .await
        .unwrap()
        .iter()
        .map(|q| q.job)
        .collect()
}

async fn cut_queues_keep_their_order_per_device(t: TestStore) {
    let s = t.s();
    let (a, b, c) = (
        ready_id(s, "ana").await,
        ready_id(s, "bo").await,
        ready_id(s, "cy").await,
    );
    let (qa, event) = s.enqueue_cut(ask(a, "cameo", false)).await.unwrap();
    assert_eq!((qa.position, event.kind.as_str()), (1, "queued"));
    assert_eq!(
        s.enqueue_cut(ask(b, "cameo", false))
            .await
            .unwrap()
            .0
            .position,
        2
    );
    assert_eq!(
        s.enqueue_cut(ask(c, "laser", false))
            .await
            .unwrap()
            .0
            .position,
        1
    );
    assert_eq!(queue_of(s, "cameo").await, [a, b]);
    let job_b = s.job(b).await.unwrap().unwrap();
    assert_eq!(
        (job_b.queue, job_b.device.as_deref()),
        (
            Some(QueueSlot {
                device: "cameo".into(),
                position: 2
            }),
            Some("cameo")
        )
    );

    // Asking again for the same device keeps the place; another device moves the job to its back.
    let again = ask(a, "cameo", false);
    assert_eq!(s.enqueue_cut(again).await.unwrap().0.position, 1);
    assert_eq!(
        s.enqueue_cut(ask(a, "laser", false))
            .await
            .unwrap()
            .0
            .position,
        2
    );
    assert_eq!(queue_of(s, "cameo").await, [b]);
    assert_eq!(queue_of(s, "laser").await, [c, a]);
    // `front` puts a job first.
    assert_eq!(
        s.enqueue_cut(ask(a, "laser", true))
            .await
            .unwrap()
            .0
            .position,
        1
    );
    assert_eq!(queue_of(s, "laser").await, [a, c]);

    // Starting a cut, cancelling or deleting takes the job out of its queue.
    s.transition(
        a,
        &[JobState::Ready],
        JobState::Cutting,
        "olga",
        None,
        JobUpdate::default(),
    )
    .await
    .unwrap();
    assert_eq!(queue_of(s, "laser").await, [c]);
    assert_eq!(s.job(a).await.unwrap().unwrap().queue, None);
    s.transition(
        c,
        &[JobState::Ready],
        JobState::Cancelled,
        "cy",
        None,
        JobUpdate::default(),
    )
    .await
    .unwrap();
    assert!(queue_of(s, "laser").await.is_empty());
    s.delete_job(b, "bo").await.unwrap();
    assert!(queue_of(s, "cameo").await.is_empty());

    // Only ready or interrupted jobs wait for a device.
    let err = s.enqueue_cut(ask(a, "cameo", false)).await.unwrap_err();
    assert!(
        matches!(
            err,
            StoreError::Conflict {
                current: JobState::Cutting,
                ..
            }
        ),
        "{err}"
    );
    let d = ready_id(s, "di").await;
    s.enqueue_cut(ask(d, "cameo", false)).await.unwrap();
    let out = s.dequeue_cut(d, "olga").await.unwrap().unwrap();
    assert_eq!(out.kind, "unqueued");
    assert!(s.dequeue_cut(d, "olga").await.unwrap().is_none());
}

async fn an_interrupted_cut_waits_first_for_its_device_after_a_restart(t: TestStore) {
    let s = t.s();
    // This daemon's device (a shared store recovers only the cuts of its own daemon's devices).
    s.save_device(&DeviceRow {
        id: "cameo".into(),
        model: "cameo".into(),
        state: "cutting".into(),
        current_job: None,
        last_error: None,
    })
    .await
    .unwrap();
    let (a, b) = (ready_id(s, "ana").await, ready_id(s, "bo").await);
    s.enqueue_cut(ask(b, "cameo", false)).await.unwrap();
    let update = JobUpdate {
        device: Some(Some("cameo".into())),
        ..JobUpdate::default()
    };
    s.transition(
        a,
        &[JobState::Ready],
        JobState::Cutting,
        "olga",
        None,
        update,
    )
    .await
    .unwrap();
    assert_eq!(s.recover().await.unwrap().len(), 1);
    let history = s.job_events(a).await.unwrap();
    let kinds: Vec<&str> = history.iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds, ["created", "state", "state", "queued"]);
    assert_eq!(
        s.job(a).await.unwrap().unwrap().state,
        JobState::Interrupted
    );
    assert_eq!(queue_of(s, "cameo").await, [a, b]);
}

mod workshop;

async fn concurrent_submissions_never_pass_the_job_limit(t: TestStore) {
    let s = t.s();
    // Another maker's jobs do not count; a cut one frees a place.
    s.insert_job(new_job("bo")).await.unwrap();
    let limited = || NewJob {
        open_limit: Some(3),
        ..new_job("ana")
    };
    let tries: Vec<_> = (0..12).map(|_| s.insert_job(limited())).collect();
    let results = futures::future::join_all(tries).await;
    let stored = results.iter().filter(|r| r.is_ok()).count();
    assert_eq!(stored, 3, "{results:?}");
    for r in results.iter().filter(|r| r.is_err()) {
        match r {
            Err(StoreError::TooManyJobs { owner, open, limit }) => {
                assert_eq!((owner.as_str(), *open, *limit), ("ana", 3, 3));
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(s.open_jobs_of("ana").await.unwrap(), 3);
    assert_eq!(s.open_jobs_of("bo").await.unwrap(), 1);
    t.exec("UPDATE jobs SET state = 'done' WHERE owner = 'ana' AND id = (SELECT MIN(id) FROM jobs WHERE owner = 'ana')")
        .await
        .unwrap();
    s.insert_job(limited()).await.unwrap();
    assert!(matches!(
        s.insert_job(limited()).await,
        Err(StoreError::TooManyJobs { .. })
    ));
}
