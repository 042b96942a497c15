//! The PostgreSQL store: one database shared by one or several daemons, migrations embedded in the binary.
//!
//! The same rules as SQLite hold: every job transition is a guarded update (`... WHERE state = ANY(from)`) that
//! appends its event in the same transaction. What several daemons need on top:
//!
//! - Events are appended under a transaction-level advisory lock, taken as the last step of each transaction, so
//!   event ids become visible in increasing order: a stream reading `id > last` never skips a late commit.
//! - Generation is claimed with `FOR UPDATE SKIP LOCKED`, so each queued job goes to exactly one daemon.
//! - A trigger NOTIFYs `foldmold_events` on every event and `foldmold_requests` on every device request, which
//!   each daemon LISTENs to.
//! - Daemons hold leases (database clock); [`Workshop::sweep_expired`] handles a daemon whose lease ran out once.

use super::{
    CutAsk, DeviceRequest, DeviceRow, JobFilter, JobUpdate, NewEvent, NewJob, Notice, QueuedCut,
    RequestAnswer, Store, StoreError, Workshop, WorkshopDevice,
};
use crate::model::{
    now, Event, Job, JobState, MeshRef, Person, QueueSlot, Role, Stop, Timings, SYSTEM,
};
use async_trait::async_trait;
use futures::StreamExt;
use sqlx::postgres::{PgConnectOptions, PgListener, PgPoolOptions, PgRow};
use sqlx::{PgPool, Postgres, Row, Transaction};
use std::str::FromStr;
use std::time::Duration;

/// An owner's jobs queued, generating or ready (what the job limit counts).
const OPEN_JOBS_OF: &str =
    "SELECT COUNT(*) FROM jobs WHERE owner = $1 AND state IN ('queued', 'generating', 'ready')";

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/postgres");

/// The key of the advisory lock that orders event ids.
const EVENT_LOCK: i64 = 0x466f_6c64_4d6f_6c64;

/// The PostgreSQL implementation of [`Store`] and [`Workshop`], acting for one daemon.
#[derive(Debug, Clone)]
pub struct PgStore {
    pool: PgPool,
    daemon: String,
}

const JOB_COLUMNS: &str = "id, state, owner, created_at, updated_at, mesh_file, mesh_sha256, mesh_bytes, settings, \
     pattern_sha256, device, progress, paused, pages, pages_cut, warnings, report, error, generation_started_at, \
     generated_at, generation_s, cut_started_at, finished_at, cut_s, stopped_by, stop_reason, stopped_at, stop_scope, \
     (SELECT q.device FROM cut_queue q WHERE q.job_id = jobs.id) AS queue_device, \
     (SELECT COUNT(*) FROM cut_queue q JOIN cut_queue mine ON mine.job_id = jobs.id \
      WHERE q.device = mine.device AND q.seq <= mine.seq) AS queue_position";

/// The states a job may wait in a cut queue in.
const QUEUEABLE: [JobState; 2] = [JobState::Ready, JobState::Interrupted];

const EVENT_COLUMNS: &str =
    "id, at, actor, subject, subject_id, kind, from_state, to_state, message";

impl PgStore {
    /// Connects to the database at `url`, applies the migrations, and acts as daemon `daemon` from then on.
    pub async fn open(url: &str, daemon: &str) -> Result<PgStore, StoreError> {
        let options = PgConnectOptions::from_str(url)?.application_name("foldmold");
        let pool = PgPoolOptions::new()
            .max_connections(8)
            .acquire_timeout(Duration::from_secs(10))
            .connect_with(options)
            .await?;
        MIGRATOR.run(&pool).await?;
        Ok(PgStore {
            pool,
            daemon: daemon.to_string(),
        })
    }

    /// The connection pool (for tests and tools).
    pub fn pool(&self) -> &PgPool {
        &self.pool
    }

    async fn append(tx: &mut Transaction<'_, Postgres>, e: &NewEvent) -> Result<Event, StoreError> {
        // Held until commit: the next appender gets a larger id only after this one is visible.
        sqlx::query("SELECT pg_advisory_xact_lock($1)")
            .bind(EVENT_LOCK)
            .execute(&mut **tx)
            .await?;
        let row = sqlx::query(&format!(
            "INSERT INTO events (at, actor, subject, subject_id, kind, from_state, to_state, message) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8) RETURNING {EVENT_COLUMNS}"
        ))
        .bind(now())
        .bind(&e.actor)
        .bind(e.subject)
        .bind(&e.subject_id)
        .bind(e.kind)
        .bind(&e.from)
        .bind(&e.to)
        .bind(&e.message)
        .fetch_one(&mut **tx)
        .await?;
        event_from_row(&row)
    }

    async fn job_in(
        tx: &mut Transaction<'_, Postgres>,
        id: i64,
        lock: bool,
    ) -> Result<Option<Job>, StoreError> {
        let sql = format!(
            "SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1{}",
            if lock { " FOR UPDATE OF jobs" } else { "" }
        );
        let row = sqlx::query(&sql).bind(id).fetch_optional(&mut **tx).await?;
        row.as_ref().map(job_from_row).transpose()
    }

    /// A guarded transition inside a transaction: the row is locked, checked and updated; the event is appended.
    async fn transition_in(
        tx: &mut Transaction<'_, Postgres>,
        id: i64,
        from: &[JobState],
        to: JobState,
        actor: &str,
        message: Option<String>,
        update: &JobUpdate,
    ) -> Result<(Job, Event), StoreError> {
        let before = Self::job_in(tx, id, true)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        if !from.contains(&before.state) {
            return Err(StoreError::Conflict {
                id,
                current: before.state,
                wanted: to.as_str().into(),
            });
        }
        let from_names: Vec<String> = from.iter().map(|s| s.as_str().to_string()).collect();
        let done = sqlx::query(
            "UPDATE jobs SET state = $1, updated_at = $2 WHERE id = $3 AND state = ANY($4)",
        )
        .bind(to.as_str())
        .bind(now())
        .bind(id)
        .bind(&from_names)
        .execute(&mut **tx)
        .await?;
        if done.rows_affected() != 1 {
            return Err(StoreError::Conflict {
                id,
                current: before.state,
                wanted: to.as_str().into(),
            });
        }
        apply_update(tx, id, update).await?;
        if !QUEUEABLE.contains(&to) {
            sqlx::query("DELETE FROM cut_queue WHERE job_id = $1")
                .bind(id)
                .execute(&mut **tx)
                .await?;
        }
        let event = Self::append(tx, &state_event(id, actor, before.state, to, message)).await?;
        if let (Some(device), true) = (&update.queue_first, QUEUEABLE.contains(&to)) {
            let ask = CutAsk {
                job: id,
                device: device.clone(),
                page: None,
                overrides: serde_json::json!({}),
                actor: SYSTEM.into(),
                front: true,
            };
            Self::enqueue_in(tx, ask).await?;
        }
        let job = Self::job_in(tx, id, false)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        Ok((job, event))
    }

    /// Puts a job in a device's queue. The job row is locked first; the event lock (taken before the place is
    /// chosen) makes concurrent enqueues on any daemon take distinct, increasing places.
    async fn enqueue_in(
        tx: &mut Transaction<'_, Postgres>,
        ask: CutAsk,
    ) -> Result<(QueuedCut, Event), StoreError> {
        let job = Self::job_in(tx, ask.job, true)
            .await?
            .ok_or(StoreError::NoJob(ask.job))?;
        if !QUEUEABLE.contains(&job.state) {
            return Err(StoreError::Conflict {
                id: ask.job,
                current: job.state,
                wanted: "queued for cutting".into(),
            });
        }
        sqlx::query("SELECT pg_advisory_xact_lock($1)")
            .bind(EVENT_LOCK)
            .execute(&mut **tx)
            .await?;
        let stays = job
            .queue
            .as_ref()
            .is_some_and(|q| q.device == ask.device && !ask.front);
        let seq: i64 = if stays {
            sqlx::query_scalar("SELECT seq FROM cut_queue WHERE job_id = $1")
                .bind(ask.job)
                .fetch_one(&mut **tx)
                .await?
        } else if ask.front {
            sqlx::query_scalar(
                "SELECT COALESCE(MIN(seq), 1) - 1 FROM cut_queue WHERE device = $1 AND job_id <> $2",
            )
            .bind(&ask.device)
            .bind(ask.job)
            .fetch_one(&mut **tx)
            .await?
        } else {
            sqlx::query_scalar("SELECT COALESCE(MAX(seq), 0) + 1 FROM cut_queue")
                .fetch_one(&mut **tx)
                .await?
        };
        let at = now();
        sqlx::query(
            "INSERT INTO cut_queue (job_id, device, seq, page, overrides, requested_by, requested_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7) ON CONFLICT (job_id) DO UPDATE SET device = excluded.device, \
             seq = excluded.seq, page = excluded.page, overrides = excluded.overrides, \
             requested_by = excluded.requested_by, requested_at = excluded.requested_at",
        )
        .bind(ask.job)
        .bind(&ask.device)
        .bind(seq)
        .bind(ask.page)
        .bind(ask.overrides.to_string())
        .bind(&ask.actor)
        .bind(&at)
        .execute(&mut **tx)
        .await?;
        sqlx::query("UPDATE jobs SET device = $1, updated_at = $2 WHERE id = $3")
            .bind(&ask.device)
            .bind(&at)
            .bind(ask.job)
            .execute(&mut **tx)
            .await?;
        let position: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM cut_queue WHERE device = $1 AND seq <= $2")
                .bind(&ask.device)
                .bind(seq)
                .fetch_one(&mut **tx)
                .await?;
        let event = Self::append(
            tx,
            &NewEvent {
                actor: ask.actor.clone(),
                subject: "job",
                subject_id: ask.job.to_string(),
                kind: "queued",
                from: None,
                to: None,
                message: Some(format!("waiting for {}, position {position}", ask.device)),
            },
        )
        .await?;
        let queued = QueuedCut {
            job: ask.job,
            device: ask.device,
            position,
            page: ask.page,
            overrides: ask.overrides,
            requested_by: ask.actor,
            requested_at: at,
        };
        Ok((queued, event))
    }

    /// Moves the job to `to` when it is in `from` (no error when it is not: someone else got there first).
    /// Where a job generating during a crash goes: queued again, or failed the second time in a row.
    async fn crash_outcome(
        tx: &mut Transaction<'_, Postgres>,
        id: i64,
    ) -> Result<(JobState, JobUpdate, Option<&'static str>), StoreError> {
        let crashes: i64 = sqlx::query_scalar(super::CRASH_REQUEUES_PG)
            .bind(id.to_string())
            .bind(super::STOPPED_DURING_GENERATION)
            .fetch_one(&mut **tx)
            .await?;
        Ok(super::after_crash(crashes))
    }

    async fn settle_in(
        tx: &mut Transaction<'_, Postgres>,
        id: i64,
        from: JobState,
        to: JobState,
        message: &str,
        update: &JobUpdate,
    ) -> Result<Option<Event>, StoreError> {
        match Self::transition_in(tx, id, &[from], to, SYSTEM, Some(message.into()), update).await {
            Ok((_, e)) => Ok(Some(e)),
            Err(StoreError::Conflict { .. }) | Err(StoreError::NoJob(_)) => Ok(None),
            Err(e) => Err(e),
        }
    }
}

fn state_event(
    id: i64,
    actor: &str,
    from: JobState,
    to: JobState,
    message: Option<String>,
) -> NewEvent {
    NewEvent {
        actor: actor.to_string(),
        subject: "job",
        subject_id: id.to_string(),
        kind: "state",
        from: Some(from.as_str().into()),
        to: Some(to.as_str().into()),
        message,
    }
}

fn job_from_row(row: &PgRow) -> Result<Job, StoreError> {
    let state_text: String = row.try_get("state")?;
    let state = JobState::parse(&state_text)
        .ok_or_else(|| StoreError::Corrupt(format!("job state {state_text:?}")))?;
    let mesh = match (
        row.try_get::<Option<String>, _>("mesh_file")?,
        row.try_get::<Option<String>, _>("mesh_sha256")?,
    ) {
        (Some(file), Some(sha256)) => Some(MeshRef {
            file,
            sha256,
            bytes: row.try_get::<Option<i64>, _>("mesh_bytes")?.unwrap_or(0),
        }),
        _ => None,
    };
    let parse = |col: &str, text: String| {
        serde_json::from_str::<serde_json::Value>(&text)
            .map_err(|e| StoreError::Corrupt(format!("job {col}: {e}")))
    };
    let settings = parse("settings", row.try_get("settings")?)?;
    let warnings = match parse("warnings", row.try_get("warnings")?)? {
        serde_json::Value::Array(items) => items,
        _ => Vec::new(),
    };
    let report = match row.try_get::<Option<String>, _>("report")? {
        Some(text) => Some(parse("report", text)?),
        None => None,
    };
    Ok(Job {
        id: row.try_get("id")?,
        state,
        owner: row.try_get("owner")?,
        created_at: row.try_get("created_at")?,
        updated_at: row.try_get("updated_at")?,
        mesh,
        settings,
        device: row.try_get("device")?,
        progress: row.try_get("progress")?,
        paused: row.try_get("paused")?,
        pages: row.try_get("pages")?,
        pages_cut: row.try_get("pages_cut")?,
        warnings,
        report,
        error: row.try_get("error")?,
        timings: Timings {
            generation_started_at: row.try_get("generation_started_at")?,
            generated_at: row.try_get("generated_at")?,
            generation_s: row.try_get("generation_s")?,
            cut_started_at: row.try_get("cut_started_at")?,
            finished_at: row.try_get("finished_at")?,
            cut_s: row.try_get("cut_s")?,
        },
        pattern_sha256: row.try_get("pattern_sha256")?,
        stop: match (
            row.try_get::<Option<String>, _>("stopped_by")?,
            row.try_get::<Option<String>, _>("stopped_at")?,
        ) {
            (Some(by), Some(at)) => Some(Stop {
                by,
                at,
                reason: row.try_get("stop_reason")?,
                scope: row
                    .try_get::<Option<String>, _>("stop_scope")?
                    .unwrap_or_else(|| "job".into()),
            }),
            _ => None,
        },
        queue: row
            .try_get::<Option<String>, _>("queue_device")?
            .map(|device| -> Result<QueueSlot, StoreError> {
                Ok(QueueSlot {
                    device,
                    position: row.try_get("queue_position")?,
                })
            })
            .transpose()?,
    })
}

fn event_from_row(row: &PgRow) -> Result<Event, StoreError> {
    Ok(Event {
        id: row.try_get("id")?,
        at: row.try_get("at")?,
        actor: row.try_get("actor")?,
        subject: row.try_get("subject")?,
        subject_id: row.try_get("subject_id")?,
        kind: row.try_get("kind")?,
        from: row.try_get("from_state")?,
        to: row.try_get("to_state")?,
        message: row.try_get("message")?,
    })
}

fn person_from_row(row: &PgRow) -> Result<Person, StoreError> {
    let role_text: String = row.try_get("role")?;
    Ok(Person {
        name: row.try_get("name")?,
        role: Role::parse(&role_text)
            .ok_or_else(|| StoreError::Corrupt(format!("role {role_text:?}")))?,
        created_at: row.try_get("created_at")?,
        revoked_at: row.try_get("revoked_at")?,
    })
}

fn json_value(col: &str, text: Option<String>) -> Result<Option<serde_json::Value>, StoreError> {
    text.map(|t| serde_json::from_str(&t).map_err(|e| StoreError::Corrupt(format!("{col}: {e}"))))
        .transpose()
}

/// Applies the optional fields of an update, one statement each (columns are fixed names, values bound).
async fn apply_update(
    tx: &mut Transaction<'_, Postgres>,
    id: i64,
    u: &JobUpdate,
) -> Result<(), sqlx::Error> {
    macro_rules! set {
        ($col:literal, $val:expr) => {
            sqlx::query(concat!("UPDATE jobs SET ", $col, " = $1 WHERE id = $2"))
                .bind($val)
                .bind(id)
                .execute(&mut **tx)
                .await?;
        };
    }
    if let Some(v) = &u.device {
        set!("device", v);
    }
    if let Some(v) = &u.error {
        set!("error", v);
    }
    if let Some(stop) = &u.stop {
        set!("stopped_by", stop.as_ref().map(|s| s.by.clone()));
        set!("stop_reason", stop.as_ref().and_then(|s| s.reason.clone()));
        set!("stopped_at", stop.as_ref().map(|s| s.at.clone()));
        set!("stop_scope", stop.as_ref().map(|s| s.scope.clone()));
    }
    if let Some(v) = u.progress {
        set!("progress", v);
    }
    if let Some(v) = u.paused {
        set!("paused", v);
    }
    if let Some(p) = &u.pattern {
        set!("pattern_sha256", &p.sha256);
        set!("pages", p.pages);
        set!(
            "warnings",
            serde_json::Value::Array(p.warnings.clone()).to_string()
        );
    }
    if let Some(v) = &u.report {
        set!("report", v.to_string());
    }
    if let Some(v) = u.pages_cut {
        set!("pages_cut", v);
    }
    if let Some(v) = &u.generation_started_at {
        set!("generation_started_at", v);
    }
    if let Some(v) = &u.generated_at {
        set!("generated_at", v);
    }
    if let Some(v) = u.generation_s {
        set!("generation_s", v);
    }
    if let Some(v) = &u.cut_started_at {
        set!("cut_started_at", v);
    }
    if let Some(v) = &u.finished_at {
        set!("finished_at", v);
    }
    if let Some(v) = u.add_cut_s {
        sqlx::query("UPDATE jobs SET cut_s = COALESCE(cut_s, 0) + $1 WHERE id = $2")
            .bind(v)
            .bind(id)
            .execute(&mut **tx)
            .await?;
    }
    Ok(())
}

const REQUEUE: &str = "the daemon restarted during generation; queued again";
const INTERRUPTED: &str =
    "the daemon stopped during the cut; check the material, then cut again or cancel";

/// The sheet of an interrupted cut is still on its device: that job is the device's next decision (cut again or
/// cancel), so it waits first in line.
fn interrupted_update(message: &str, device: Option<String>) -> JobUpdate {
    JobUpdate {
        paused: Some(false),
        error: Some(Some(message.into())),
        finished_at: Some(now()),
        queue_first: device,
        ..JobUpdate::default()
    }
}

#[async_trait]
impl Store for PgStore {
    async fn create_person(
        &self,
        name: &str,
        role: Role,
        token_sha256: &str,
    ) -> Result<Person, StoreError> {
        let mut tx = self.pool.begin().await?;
        let existing = sqlx::query("SELECT revoked_at FROM people WHERE name = $1 FOR UPDATE")
            .bind(name)
            .fetch_optional(&mut *tx)
            .await?;
        if let Some(row) = existing {
            if row.try_get::<Option<String>, _>("revoked_at")?.is_none() {
                return Err(StoreError::PersonExists(name.to_string()));
            }
            sqlx::query("DELETE FROM people WHERE name = $1")
                .bind(name)
                .execute(&mut *tx)
                .await?;
        }
        let row = sqlx::query(
            "INSERT INTO people (name, role, token_sha256, created_at) VALUES ($1, $2, $3, $4) \
             ON CONFLICT (name) DO NOTHING RETURNING name, role, created_at, revoked_at",
        )
        .bind(name)
        .bind(role.as_str())
        .bind(token_sha256)
        .bind(now())
        .fetch_optional(&mut *tx)
        .await?;
        // Another daemon added the same person at the same moment (both starting with one configuration).
        let Some(row) = row else {
            return Err(StoreError::PersonExists(name.to_string()));
        };
        tx.commit().await?;
        person_from_row(&row)
    }

    async fn revoke_person(&self, name: &str) -> Result<bool, StoreError> {
        let done =
            sqlx::query("UPDATE people SET revoked_at = $1 WHERE name = $2 AND revoked_at IS NULL")
                .bind(now())
                .bind(name)
                .execute(&self.pool)
                .await?;
        Ok(done.rows_affected() == 1)
    }

    async fn person_by_token(&self, token_sha256: &str) -> Result<Option<Person>, StoreError> {
        let row = sqlx::query(
            "SELECT name, role, created_at, revoked_at FROM people WHERE token_sha256 = $1 AND revoked_at IS NULL",
        )
        .bind(token_sha256)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(person_from_row).transpose()
    }

    async fn people(&self) -> Result<Vec<Person>, StoreError> {
        let rows =
            sqlx::query("SELECT name, role, created_at, revoked_at FROM people ORDER BY name")
                .fetch_all(&self.pool)
                .await?;
        rows.iter().map(person_from_row).collect()
    }

    async fn insert_job(&self, job: NewJob) -> Result<(Job, Event), StoreError> {
        let mut tx = self.pool.begin().await?;
        if job.open_limit.is_some() {
            // One owner's inserts wait for each other (across every daemon of the workshop) until this
            // transaction ends, so the count stays true until the job is in.
            sqlx::query("SELECT pg_advisory_xact_lock(hashtext('foldmold-jobs-of:' || $1))")
                .bind(&job.owner)
                .execute(&mut *tx)
                .await?;
            let open: i64 = sqlx::query_scalar(OPEN_JOBS_OF)
                .bind(&job.owner)
                .fetch_one(&mut *tx)
                .await?;
            job.within_limit(open)?;
        }
        let at = now();
        let (pattern_sha, pages, warnings) = match &job.pattern {
            Some(p) => (
                Some(p.sha256.clone()),
                Some(p.pages),
                serde_json::Value::Array(p.warnings.clone()),
            ),
            None => (None, None, serde_json::Value::Array(Vec::new())),
        };
        let id: i64 = sqlx::query_scalar(
            "INSERT INTO jobs (state, owner, created_at, updated_at, mesh_file, mesh_sha256, mesh_bytes, settings, \
             pattern_sha256, pages, warnings, progress) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, 0) \
             RETURNING id",
        )
        .bind(job.state.as_str())
        .bind(&job.owner)
        .bind(&at)
        .bind(&at)
        .bind(job.mesh.as_ref().map(|m| m.file.clone()))
        .bind(job.mesh.as_ref().map(|m| m.sha256.clone()))
        .bind(job.mesh.as_ref().map(|m| m.bytes))
        .bind(job.settings.to_string())
        .bind(pattern_sha)
        .bind(pages)
        .bind(warnings.to_string())
        .fetch_one(&mut *tx)
        .await?;
        let event = Self::append(
            &mut tx,
            &NewEvent {
                actor: job.owner.clone(),
                subject: "job",
                subject_id: id.to_string(),
                kind: "created",
                from: None,
                to: Some(job.state.as_str().into()),
                message: job.mesh.as_ref().map(|m| format!("submitted {}", m.file)),
            },
        )
        .await?;
        let stored = Self::job_in(&mut tx, id, false)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        tx.commit().await?;
        Ok((stored, event))
    }

    async fn job(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    async fn jobs(&self, filter: &JobFilter) -> Result<(Vec<Job>, i64), StoreError> {
        let states: Vec<String> = filter
            .states
            .iter()
            .map(|s| s.as_str().to_string())
            .collect();
        // Each condition is off when its parameter is NULL, so one statement serves every filter.
        let where_sql = " WHERE (cardinality($1::text[]) = 0 OR state = ANY($1)) \
             AND ($2::text IS NULL OR owner = $2) AND ($3::text IS NULL OR device = $3)";
        let rows = sqlx::query(&format!(
            "SELECT {JOB_COLUMNS} FROM jobs{where_sql} ORDER BY id LIMIT $4 OFFSET $5"
        ))
        .bind(&states)
        .bind(&filter.owner)
        .bind(&filter.device)
        .bind(filter.limit)
        .bind(filter.offset)
        .fetch_all(&self.pool)
        .await?;
        let total: i64 = sqlx::query_scalar(&format!("SELECT COUNT(*) FROM jobs{where_sql}"))
            .bind(&states)
            .bind(&filter.owner)
            .bind(&filter.device)
            .fetch_one(&self.pool)
            .await?;
        let jobs = rows
            .iter()
            .map(job_from_row)
            .collect::<Result<Vec<_>, _>>()?;
        Ok((jobs, total))
    }

    async fn transition(
        &self,
        id: i64,
        from: &[JobState],
        to: JobState,
        actor: &str,
        message: Option<String>,
        update: JobUpdate,
    ) -> Result<(Job, Event), StoreError> {
        let mut tx = self.pool.begin().await?;
        let done = Self::transition_in(&mut tx, id, from, to, actor, message, &update).await?;
        tx.commit().await?;
        Ok(done)
    }

    async fn claim_queued(&self) -> Result<Option<(Job, Event)>, StoreError> {
        let mut tx = self.pool.begin().await?;
        // A row another daemon is claiming right now is skipped, not waited for: each job goes to one daemon.
        let next: Option<i64> = sqlx::query_scalar(
            "SELECT id FROM jobs WHERE state = 'queued' ORDER BY id LIMIT 1 FOR UPDATE SKIP LOCKED",
        )
        .fetch_optional(&mut *tx)
        .await?;
        let Some(id) = next else { return Ok(None) };
        sqlx::query("UPDATE jobs SET claimed_by = $1 WHERE id = $2")
            .bind(&self.daemon)
            .bind(id)
            .execute(&mut *tx)
            .await?;
        let update = JobUpdate {
            generation_started_at: Some(now()),
            progress: Some(0.0),
            ..JobUpdate::default()
        };
        let done = Self::transition_in(
            &mut tx,
            id,
            &[JobState::Queued],
            JobState::Generating,
            SYSTEM,
            None,
            &update,
        )
        .await?;
        tx.commit().await?;
        Ok(Some(done))
    }

    async fn set_progress(&self, id: i64, progress: f64, paused: bool) -> Result<(), StoreError> {
        sqlx::query("UPDATE jobs SET progress = $1, paused = $2 WHERE id = $3")
            .bind(progress)
            .bind(paused)
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    async fn delete_job(&self, id: i64, actor: &str) -> Result<Event, StoreError> {
        let mut tx = self.pool.begin().await?;
        let job = Self::job_in(&mut tx, id, true)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        if job.state == JobState::Cutting {
            return Err(StoreError::Conflict {
                id,
                current: job.state,
                wanted: "deleted".into(),
            });
        }
        let done = sqlx::query("DELETE FROM jobs WHERE id = $1 AND state <> 'cutting'")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        if done.rows_affected() != 1 {
            return Err(StoreError::Conflict {
                id,
                current: JobState::Cutting,
                wanted: "deleted".into(),
            });
        }
        let event = Self::append(
            &mut tx,
            &NewEvent {
                actor: actor.to_string(),
                subject: "job",
                subject_id: id.to_string(),
                kind: "deleted",
                from: Some(job.state.as_str().into()),
                to: None,
                message: None,
            },
        )
        .await?;
        tx.commit().await?;
        Ok(event)
    }

    async fn open_jobs_of(&self, owner: &str) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar(OPEN_JOBS_OF)
            .bind(owner)
            .fetch_one(&self.pool)
            .await?)
    }

    async fn failed_jobs_of(&self, owner: &str) -> Result<i64, StoreError> {
        Ok(
            sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE owner = $1 AND state = 'failed'")
                .bind(owner)
                .fetch_one(&self.pool)
                .await?,
        )
    }

    async fn file_in_use(&self, sha256: &str) -> Result<bool, StoreError> {
        let n: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM jobs WHERE mesh_sha256 = $1 OR pattern_sha256 = $2",
        )
        .bind(sha256)
        .bind(sha256)
        .fetch_one(&self.pool)
        .await?;
        Ok(n > 0)
    }

    async fn count_by_state(&self) -> Result<Vec<(JobState, i64)>, StoreError> {
        let rows = sqlx::query("SELECT state, COUNT(*) AS n FROM jobs GROUP BY state")
            .fetch_all(&self.pool)
            .await?;
        let mut out: Vec<(JobState, i64)> = JobState::ALL.iter().map(|s| (*s, 0)).collect();
        for row in rows {
            let state: String = row.try_get("state")?;
            if let Some(slot) = out.iter_mut().find(|(s, _)| s.as_str() == state) {
                slot.1 = row.try_get("n")?;
            }
        }
        Ok(out)
    }

    /// Only this daemon's work: the jobs it was generating, and the jobs cutting on its devices. The other
    /// daemons' jobs are theirs to recover (or [`Workshop::sweep_expired`]'s once they are gone).
    async fn recover(&self) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, state, device FROM jobs WHERE (state = 'generating' AND claimed_by = $1) \
             OR (state = 'cutting' AND device IN (SELECT id FROM devices WHERE daemon = $1)) ORDER BY id",
        )
        .bind(&self.daemon)
        .fetch_all(&self.pool)
        .await?;
        let mut events = Vec::new();
        for row in rows {
            let id: i64 = row.try_get("id")?;
            let state: String = row.try_get("state")?;
            let device: Option<String> = row.try_get("device")?;
            let mut tx = self.pool.begin().await?;
            let event = if state == "generating" {
                let (to, update, poisoned) = Self::crash_outcome(&mut tx, id).await?;
                Self::settle_in(
                    &mut tx,
                    id,
                    JobState::Generating,
                    to,
                    poisoned.unwrap_or(REQUEUE),
                    &update,
                )
                .await?
            } else {
                Self::settle_in(
                    &mut tx,
                    id,
                    JobState::Cutting,
                    JobState::Interrupted,
                    INTERRUPTED,
                    &interrupted_update(INTERRUPTED, device),
                )
                .await?
            };
            tx.commit().await?;
            events.extend(event);
        }
        Ok(events)
    }

    async fn record(&self, event: NewEvent) -> Result<Event, StoreError> {
        let mut tx = self.pool.begin().await?;
        let e = Self::append(&mut tx, &event).await?;
        tx.commit().await?;
        Ok(e)
    }

    async fn events_after(&self, after_id: i64, limit: i64) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(&format!(
            "SELECT {EVENT_COLUMNS} FROM events WHERE id > $1 ORDER BY id LIMIT $2"
        ))
        .bind(after_id)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(event_from_row).collect()
    }

    async fn job_events(&self, id: i64) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(&format!(
            "SELECT {EVENT_COLUMNS} FROM events WHERE subject = 'job' AND subject_id = $1 ORDER BY id"
        ))
        .bind(id.to_string())
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(event_from_row).collect()
    }

    async fn last_event_id(&self) -> Result<i64, StoreError> {
        Ok(
            sqlx::query_scalar::<_, Option<i64>>("SELECT MAX(id) FROM events")
                .fetch_one(&self.pool)
                .await?
                .unwrap_or(0),
        )
    }

    async fn enqueue_cut(&self, ask: CutAsk) -> Result<(QueuedCut, Event), StoreError> {
        let mut tx = self.pool.begin().await?;
        let done = Self::enqueue_in(&mut tx, ask).await?;
        tx.commit().await?;
        Ok(done)
    }

    async fn dequeue_cut(&self, job: i64, actor: &str) -> Result<Option<Event>, StoreError> {
        let mut tx = self.pool.begin().await?;
        // The job row first, as every queue change does, so this never waits for a row holding the event lock.
        sqlx::query("SELECT id FROM jobs WHERE id = $1 FOR UPDATE")
            .bind(job)
            .execute(&mut *tx)
            .await?;
        let device: Option<String> =
            sqlx::query_scalar("DELETE FROM cut_queue WHERE job_id = $1 RETURNING device")
                .bind(job)
                .fetch_optional(&mut *tx)
                .await?;
        let Some(device) = device else {
            return Ok(None);
        };
        let event = Self::append(
            &mut tx,
            &NewEvent {
                actor: actor.to_string(),
                subject: "job",
                subject_id: job.to_string(),
                kind: "unqueued",
                from: None,
                to: None,
                message: Some(format!("taken out of the queue of {device}")),
            },
        )
        .await?;
        tx.commit().await?;
        Ok(Some(event))
    }

    async fn device_queue(&self, device: &str) -> Result<Vec<QueuedCut>, StoreError> {
        let rows = sqlx::query(
            "SELECT job_id, device, page, overrides, requested_by, requested_at FROM cut_queue \
             WHERE device = $1 ORDER BY seq",
        )
        .bind(device)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .enumerate()
            .map(|(i, row)| {
                let text: String = row.try_get("overrides")?;
                Ok(QueuedCut {
                    job: row.try_get("job_id")?,
                    device: row.try_get("device")?,
                    position: i as i64 + 1,
                    page: row.try_get("page")?,
                    overrides: serde_json::from_str(&text)
                        .map_err(|e| StoreError::Corrupt(format!("queued cut overrides: {e}")))?,
                    requested_by: row.try_get("requested_by")?,
                    requested_at: row.try_get("requested_at")?,
                })
            })
            .collect()
    }

    async fn save_device(&self, d: &DeviceRow) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO devices (id, model, state, current_job, last_error, updated_at, daemon) \
             VALUES ($1, $2, $3, $4, $5, $6, $7) \
             ON CONFLICT (id) DO UPDATE SET model = excluded.model, state = excluded.state, \
             current_job = excluded.current_job, last_error = excluded.last_error, updated_at = excluded.updated_at, \
             daemon = excluded.daemon",
        )
        .bind(&d.id)
        .bind(&d.model)
        .bind(&d.state)
        .bind(d.current_job)
        .bind(&d.last_error)
        .bind(now())
        .bind(&self.daemon)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    fn workshop(&self) -> Option<&dyn Workshop> {
        Some(self)
    }
}

#[async_trait]
impl Workshop for PgStore {
    fn daemon_id(&self) -> &str {
        &self.daemon
    }

    async fn heartbeat(&self, lease: Duration) -> Result<bool, StoreError> {
        let at = now();
        let was_down: Option<bool> = sqlx::query_scalar(
            "INSERT INTO daemons (id, lease_until, started_at, seen_at) \
             VALUES ($1, clock_timestamp() + make_interval(secs => $2), $3, $3) \
             ON CONFLICT (id) DO UPDATE SET lease_until = excluded.lease_until, seen_at = excluded.seen_at, \
             down_at = NULL \
             RETURNING (SELECT down_at IS NOT NULL FROM daemons WHERE id = $1)",
        )
        .bind(&self.daemon)
        .bind(lease.as_secs_f64())
        .bind(&at)
        .fetch_one(&self.pool)
        .await?;
        Ok(was_down.unwrap_or(false))
    }

    async fn publish_device(
        &self,
        d: &DeviceRow,
        view: &serde_json::Value,
    ) -> Result<(), StoreError> {
        let mut tx = self.pool.begin().await?;
        let owner: Option<(Option<String>, bool)> = sqlx::query_as(
            "SELECT d.daemon, COALESCE(m.down_at IS NULL AND m.lease_until > clock_timestamp(), FALSE) \
             FROM devices d LEFT JOIN daemons m ON m.id = d.daemon WHERE d.id = $1 FOR UPDATE OF d",
        )
        .bind(&d.id)
        .fetch_optional(&mut *tx)
        .await?;
        if let Some((Some(daemon), true)) = owner {
            if daemon != self.daemon {
                return Err(StoreError::DeviceTaken {
                    device: d.id.clone(),
                    daemon,
                });
            }
        }
        sqlx::query(
            "INSERT INTO devices (id, model, state, current_job, last_error, updated_at, daemon, view) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
             ON CONFLICT (id) DO UPDATE SET model = excluded.model, state = excluded.state, \
             current_job = excluded.current_job, last_error = excluded.last_error, updated_at = excluded.updated_at, \
             daemon = excluded.daemon, view = excluded.view",
        )
        .bind(&d.id)
        .bind(&d.model)
        .bind(&d.state)
        .bind(d.current_job)
        .bind(&d.last_error)
        .bind(now())
        .bind(&self.daemon)
        .bind(view.to_string())
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    async fn workshop_devices(&self) -> Result<Vec<WorkshopDevice>, StoreError> {
        let rows = sqlx::query(
            "SELECT d.id, d.model, d.state, d.current_job, d.last_error, d.daemon, d.view, \
             COALESCE(m.down_at IS NULL AND m.lease_until > clock_timestamp(), FALSE) AS live \
             FROM devices d LEFT JOIN daemons m ON m.id = d.daemon ORDER BY d.id",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(WorkshopDevice {
                    row: DeviceRow {
                        id: r.try_get("id")?,
                        model: r.try_get("model")?,
                        state: r.try_get("state")?,
                        current_job: r.try_get("current_job")?,
                        last_error: r.try_get("last_error")?,
                    },
                    daemon: r.try_get("daemon")?,
                    daemon_live: r.try_get("live")?,
                    view: json_value("device view", r.try_get("view")?)?,
                })
            })
            .collect()
    }

    async fn sweep_expired(&self) -> Result<Vec<Event>, StoreError> {
        let mut events = Vec::new();
        // One dead daemon per transaction. Every row it changes is locked before the first event is appended
        // (which takes the event lock), so this never waits for a row while holding the event lock.
        loop {
            let mut tx = self.pool.begin().await?;
            // SKIP LOCKED: when two daemons sweep at once, each dead daemon is handled by one of them.
            let dead: Option<String> = sqlx::query_scalar(
                "SELECT id FROM daemons WHERE down_at IS NULL AND lease_until < clock_timestamp() AND id <> $1 \
                 ORDER BY id LIMIT 1 FOR UPDATE SKIP LOCKED",
            )
            .bind(&self.daemon)
            .fetch_optional(&mut *tx)
            .await?;
            let Some(daemon) = dead else { break };
            sqlx::query("UPDATE daemons SET down_at = $1 WHERE id = $2 AND down_at IS NULL")
                .bind(now())
                .bind(&daemon)
                .execute(&mut *tx)
                .await?;
            let cutting: Vec<(i64, Option<String>)> = sqlx::query_as(
                "SELECT id, device FROM jobs WHERE state = 'cutting' \
                 AND device IN (SELECT id FROM devices WHERE daemon = $1) ORDER BY id FOR UPDATE",
            )
            .bind(&daemon)
            .fetch_all(&mut *tx)
            .await?;
            let generating: Vec<i64> = sqlx::query_scalar(
                "SELECT id FROM jobs WHERE state = 'generating' AND claimed_by = $1 ORDER BY id FOR UPDATE",
            )
            .bind(&daemon)
            .fetch_all(&mut *tx)
            .await?;
            let devices = sqlx::query(
                "SELECT id, view FROM devices WHERE daemon = $1 AND state <> 'offline' ORDER BY id FOR UPDATE",
            )
            .bind(&daemon)
            .fetch_all(&mut *tx)
            .await?;
            sqlx::query(
                "UPDATE device_requests SET state = 'answered', status = 503, answer = $1 \
                 WHERE daemon = $2 AND state IN ('pending', 'taken')",
            )
            .bind(
                serde_json::json!({
                    "error": "device_unavailable",
                    "message": format!("daemon {daemon} stopped answering; its devices are offline"),
                })
                .to_string(),
            )
            .bind(&daemon)
            .execute(&mut *tx)
            .await?;
            let reason = format!("its daemon {daemon} stopped answering (its lease ran out)");
            let mut device_ids = Vec::new();
            for row in devices {
                let id: String = row.try_get("id")?;
                let view = json_value("device view", row.try_get("view")?)?.map(|mut v| {
                    v["state"] = "offline".into();
                    v["current_job"] = serde_json::Value::Null;
                    v["progress"] = serde_json::Value::Null;
                    v["last_error"] = reason.clone().into();
                    v.to_string()
                });
                sqlx::query(
                    "UPDATE devices SET state = 'offline', current_job = NULL, last_error = $1, updated_at = $2, \
                     view = COALESCE($3, view) WHERE id = $4",
                )
                .bind(&reason)
                .bind(now())
                .bind(view)
                .bind(&id)
                .execute(&mut *tx)
                .await?;
                device_ids.push(id);
            }
            let cut_msg = format!(
                "daemon {daemon} stopped answering during the cut (its lease ran out); check the material, then cut \
                 again or cancel"
            );
            for (id, device) in cutting {
                events.extend(
                    Self::settle_in(
                        &mut tx,
                        id,
                        JobState::Cutting,
                        JobState::Interrupted,
                        &cut_msg,
                        &interrupted_update(&cut_msg, device),
                    )
                    .await?,
                );
            }
            let gen_msg =
                format!("daemon {daemon} stopped answering during generation; queued again");
            for id in generating {
                let (to, update, poisoned) = Self::crash_outcome(&mut tx, id).await?;
                events.extend(
                    Self::settle_in(
                        &mut tx,
                        id,
                        JobState::Generating,
                        to,
                        poisoned.unwrap_or(&gen_msg),
                        &update,
                    )
                    .await?,
                );
            }
            for id in device_ids {
                events.push(
                    Self::append(
                        &mut tx,
                        &NewEvent {
                            actor: SYSTEM.into(),
                            subject: "device",
                            subject_id: id,
                            kind: "device",
                            from: None,
                            to: Some("offline".into()),
                            message: Some(reason.clone()),
                        },
                    )
                    .await?,
                );
            }
            tx.commit().await?;
            tracing::warn!(daemon = %daemon, "a daemon's lease ran out: its devices are offline, its cuts interrupted");
        }
        Ok(events)
    }

    async fn listen(&self) -> Result<futures::stream::BoxStream<'static, Notice>, StoreError> {
        let mut listener = PgListener::connect_with(&self.pool).await?;
        listener
            .listen_all(["foldmold_events", "foldmold_requests", "foldmold_progress"])
            .await?;
        let stream = futures::stream::unfold(listener, |mut l| async move {
            loop {
                // `try_recv` answers `None` when the connection dropped; the next call reconnects.
                match l.try_recv().await {
                    Ok(Some(n)) => {
                        let notice = match n.channel() {
                            "foldmold_events" => n.payload().parse().ok().map(Notice::Event),
                            "foldmold_progress" => {
                                serde_json::from_str::<serde_json::Value>(n.payload())
                                    .ok()
                                    .and_then(|v| {
                                        Some(Notice::Progress {
                                            daemon: v["daemon"].as_str()?.to_string(),
                                            note: v["note"].clone(),
                                        })
                                    })
                            }
                            _ => {
                                let mut parts = n.payload().split(' ');
                                match (
                                    parts.next(),
                                    parts.next().and_then(|p| p.parse().ok()),
                                    parts.next(),
                                ) {
                                    (Some(daemon), Some(id), Some(state)) => {
                                        Some(Notice::Request {
                                            daemon: daemon.to_string(),
                                            id,
                                            state: state.to_string(),
                                        })
                                    }
                                    _ => None,
                                }
                            }
                        };
                        if let Some(notice) = notice {
                            return Some((notice, l));
                        }
                    }
                    Ok(None) => return Some((Notice::Reconnected, l)),
                    Err(e) => {
                        tracing::warn!("listening to the database: {e}; trying again");
                        tokio::time::sleep(Duration::from_secs(1)).await;
                        return Some((Notice::Reconnected, l));
                    }
                }
            }
        });
        Ok(stream.boxed())
    }

    async fn put_blob(&self, sha256: &str, bytes: &[u8]) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO blobs (sha256, bytes) VALUES ($1, $2) ON CONFLICT (sha256) DO NOTHING",
        )
        .bind(sha256)
        .bind(bytes)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    async fn blob(&self, sha256: &str) -> Result<Option<Vec<u8>>, StoreError> {
        Ok(
            sqlx::query_scalar("SELECT bytes FROM blobs WHERE sha256 = $1")
                .bind(sha256)
                .fetch_optional(&self.pool)
                .await?,
        )
    }

    async fn send_request(
        &self,
        daemon: &str,
        device: &str,
        action: &str,
        job: i64,
        person: &serde_json::Value,
        body: &serde_json::Value,
    ) -> Result<i64, StoreError> {
        Ok(sqlx::query_scalar(
            "INSERT INTO device_requests (daemon, device, action, job, person, body, created_at) \
             VALUES ($1, $2, $3, $4, $5, $6, $7) RETURNING id",
        )
        .bind(daemon)
        .bind(device)
        .bind(action)
        .bind(job)
        .bind(person.to_string())
        .bind(body.to_string())
        .bind(now())
        .fetch_one(&self.pool)
        .await?)
    }

    async fn take_requests(&self) -> Result<Vec<DeviceRequest>, StoreError> {
        let rows = sqlx::query(
            "UPDATE device_requests SET state = 'taken' WHERE id IN (SELECT id FROM device_requests \
             WHERE daemon = $1 AND state = 'pending' ORDER BY id FOR UPDATE SKIP LOCKED) \
             RETURNING id, daemon, device, action, job, person, body",
        )
        .bind(&self.daemon)
        .fetch_all(&self.pool)
        .await?;
        let mut out = rows
            .iter()
            .map(|r| {
                Ok(DeviceRequest {
                    id: r.try_get("id")?,
                    daemon: r.try_get("daemon")?,
                    device: r.try_get("device")?,
                    action: r.try_get("action")?,
                    job: r.try_get("job")?,
                    person: json_value("request person", r.try_get("person")?)?.unwrap_or_default(),
                    body: json_value("request body", r.try_get("body")?)?.unwrap_or_default(),
                })
            })
            .collect::<Result<Vec<_>, StoreError>>()?;
        out.sort_by_key(|r| r.id);
        Ok(out)
    }

    async fn answer_request(&self, id: i64, answer: &RequestAnswer) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE device_requests SET state = 'answered', status = $1, answer = $2 WHERE id = $3 AND state = 'taken'",
        )
        .bind(i32::from(answer.status))
        .bind(answer.body.to_string())
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    async fn request_answer(&self, id: i64) -> Result<Option<RequestAnswer>, StoreError> {
        let row = sqlx::query(
            "SELECT status, answer FROM device_requests WHERE id = $1 AND state = 'answered'",
        )
        .bind(id)
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else { return Ok(None) };
        let status: Option<i32> = row.try_get("status")?;
        Ok(Some(RequestAnswer {
            status: status.and_then(|s| u16::try_from(s).ok()).unwrap_or(500),
            body: json_value("request answer", row.try_get("answer")?)?.unwrap_or_default(),
        }))
    }

    async fn notify_progress(&self, note: &serde_json::Value) -> Result<(), StoreError> {
        let payload = serde_json::json!({"daemon": self.daemon, "note": note}).to_string();
        sqlx::query("SELECT pg_notify('foldmold_progress', $1)")
            .bind(payload)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    async fn withdraw_request(&self, id: i64) -> Result<bool, StoreError> {
        let done = sqlx::query(
            "UPDATE device_requests SET state = 'expired' WHERE id = $1 AND state = 'pending'",
        )
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(done.rows_affected() == 1)
    }
}
