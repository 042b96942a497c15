//! The SQLite store: one database file in WAL mode, migrations embedded in the binary.

use super::{
    CutAsk, DeviceRow, JobFilter, JobUpdate, NewEvent, NewJob, QueuedCut, Store, StoreError,
};
use crate::model::{
    now, Event, Job, JobState, MeshRef, Person, QueueSlot, Role, Stop, Timings, SYSTEM,
};
use async_trait::async_trait;
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteRow, SqliteSynchronous,
};
use sqlx::{Row, Sqlite, SqlitePool, Transaction};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// An owner's jobs queued, generating or ready (what the job limit counts).
const OPEN_JOBS_OF: &str =
    "SELECT COUNT(*) FROM jobs WHERE owner = ? AND state IN ('queued', 'generating', 'ready')";

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations/sqlite");

/// The SQLite implementation of [`Store`].
#[derive(Debug, Clone)]
pub struct SqliteStore {
    /// Connections for reads (WAL lets them run beside the writer).
    pool: SqlitePool,
    /// The one connection every write goes through, so writers queue in order inside the daemon instead of
    /// meeting SQLite's lock and its busy handler, which sleeps in steps of up to 100 ms.
    writer: SqlitePool,
    /// Flushes the WAL to disk after commits, one `fsync` for all commits waiting at the time.
    wal: Arc<WalSync>,
}

/// Group commit for the write-ahead log.
///
/// The connections run with `synchronous = NORMAL`, so a commit does not flush the WAL itself; each write then
/// waits in [`WalSync::flush`] until an `fsync` of the WAL file that started after its commit has finished. That
/// is as durable as `synchronous = FULL` (a write is on disk before it is answered), but concurrent writers share
/// one `fsync` instead of queueing one each behind the write lock: under 20 concurrent submissions these
/// `fsync`s, one after the other, were most of a submission's latency.
#[derive(Debug)]
struct WalSync {
    /// The `-wal` file.
    path: PathBuf,
    /// Commits that asked for a flush so far.
    asked: AtomicU64,
    /// Held while flushing; the number of commits known to be on disk.
    flushed: tokio::sync::Mutex<u64>,
}

impl WalSync {
    /// Returns once every commit made before this call is on disk.
    async fn flush(&self) -> Result<(), StoreError> {
        let ticket = self.asked.fetch_add(1, Ordering::SeqCst) + 1;
        let mut flushed = self.flushed.lock().await;
        if *flushed >= ticket {
            return Ok(());
        }
        // Every commit that has asked so far finished before this fsync starts.
        let upto = self.asked.load(Ordering::SeqCst);
        let path = self.path.clone();
        let synced = tokio::task::spawn_blocking(move || match std::fs::File::open(&path) {
            Ok(f) => f.sync_data(),
            // No WAL: the last connection closed and checkpointed it into the database, synced.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(e),
        })
        .await
        .map_err(|e| StoreError::Database(sqlx::Error::Io(std::io::Error::other(e.to_string()))))?;
        synced.map_err(|e| StoreError::Database(sqlx::Error::Io(e)))?;
        *flushed = upto;
        Ok(())
    }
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

impl SqliteStore {
    /// The connection pool (for tests and tools).
    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// Opens (creating if needed) the database at `path` and applies the migrations.
    pub async fn open(path: &Path) -> Result<SqliteStore, StoreError> {
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(10));
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(options.clone())
            .await?;
        MIGRATOR.run(&writer).await?;
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .connect_with(options)
            .await?;
        let mut wal = path.as_os_str().to_owned();
        wal.push("-wal");
        let wal = Arc::new(WalSync {
            path: PathBuf::from(wal),
            asked: AtomicU64::new(0),
            flushed: tokio::sync::Mutex::new(0),
        });
        Ok(SqliteStore { pool, writer, wal })
    }

    /// A write transaction that takes the lock at once (`BEGIN IMMEDIATE`), so a read inside it never has to be
    /// upgraded (which WAL refuses without waiting when another writer got in first).
    async fn write(&self) -> Result<Transaction<'static, Sqlite>, sqlx::Error> {
        self.writer.begin_with("BEGIN IMMEDIATE").await
    }

    /// Commits a write transaction and waits until it is on disk.
    async fn commit(&self, tx: Transaction<'static, Sqlite>) -> Result<(), StoreError> {
        tx.commit().await?;
        self.wal.flush().await
    }

    async fn append(tx: &mut Transaction<'_, Sqlite>, e: &NewEvent) -> Result<Event, StoreError> {
        let at = now();
        let row = sqlx::query(&format!(
            "INSERT INTO events (at, actor, subject, subject_id, kind, from_state, to_state, message) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?) RETURNING {EVENT_COLUMNS}"
        ))
        .bind(&at)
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

    async fn job_in(tx: &mut Transaction<'_, Sqlite>, id: i64) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?"))
            .bind(id)
            .fetch_optional(&mut **tx)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    async fn enqueue_in(
        tx: &mut Transaction<'_, Sqlite>,
        ask: CutAsk,
    ) -> Result<(QueuedCut, Event), StoreError> {
        let job = Self::job_in(tx, ask.job)
            .await?
            .ok_or(StoreError::NoJob(ask.job))?;
        if !QUEUEABLE.contains(&job.state) {
            return Err(StoreError::Conflict {
                id: ask.job,
                current: job.state,
                wanted: "queued for cutting".into(),
            });
        }
        let stays = job
            .queue
            .as_ref()
            .is_some_and(|q| q.device == ask.device && !ask.front);
        let seq: i64 = if stays {
            sqlx::query_scalar("SELECT seq FROM cut_queue WHERE job_id = ?")
                .bind(ask.job)
                .fetch_one(&mut **tx)
                .await?
        } else if ask.front {
            sqlx::query_scalar(
                "SELECT COALESCE(MIN(seq), 1) - 1 FROM cut_queue WHERE device = ? AND job_id <> ?",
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
             VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT (job_id) DO UPDATE SET device = excluded.device, \
             seq = excluded.seq, page = excluded.page, overrides = excluded.overrides, \
             requested_by = excluded.requested_by, requested_at = excluded.requested_at",
        )
        .bind(ask.job)
        .bind(&ask.device)
        .bind(seq)
        .bind(ask.page)
        .bind(json_text(&ask.overrides))
        .bind(&ask.actor)
        .bind(&at)
        .execute(&mut **tx)
        .await?;
        sqlx::query("UPDATE jobs SET device = ?, updated_at = ? WHERE id = ?")
            .bind(&ask.device)
            .bind(&at)
            .bind(ask.job)
            .execute(&mut **tx)
            .await?;
        let position: i64 =
            sqlx::query_scalar("SELECT COUNT(*) FROM cut_queue WHERE device = ? AND seq <= ?")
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

fn json_text(v: &serde_json::Value) -> String {
    v.to_string()
}

fn job_from_row(row: &SqliteRow) -> Result<Job, StoreError> {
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
        paused: row.try_get::<i64, _>("paused")? != 0,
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

fn event_from_row(row: &SqliteRow) -> Result<Event, StoreError> {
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

fn person_from_row(row: &SqliteRow) -> Result<Person, StoreError> {
    let role_text: String = row.try_get("role")?;
    Ok(Person {
        name: row.try_get("name")?,
        role: Role::parse(&role_text)
            .ok_or_else(|| StoreError::Corrupt(format!("role {role_text:?}")))?,
        created_at: row.try_get("created_at")?,
        revoked_at: row.try_get("revoked_at")?,
    })
}

fn in_list(n: usize) -> String {
    vec!["?"; n.max(1)].join(", ")
}

/// Applies the optional fields of an update, one statement each (columns are fixed names, values bound).
async fn apply_update(
    tx: &mut Transaction<'_, Sqlite>,
    id: i64,
    u: &JobUpdate,
) -> Result<(), sqlx::Error> {
    macro_rules! set {
        ($col:literal, $val:expr) => {
            sqlx::query(concat!("UPDATE jobs SET ", $col, " = ? WHERE id = ?"))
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
        set!("paused", v as i64);
    }
    if let Some(p) = &u.pattern {
        set!("pattern_sha256", &p.sha256);
        set!("pages", p.pages);
        set!(
            "warnings",
            json_text(&serde_json::Value::Array(p.warnings.clone()))
        );
    }
    if let Some(v) = &u.report {
        set!("report", json_text(v));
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
        set!(
            "cut_s",
            sqlx::query_scalar::<_, Option<f64>>("SELECT cut_s FROM jobs WHERE id = ?")
                .bind(id)
                .fetch_one(&mut **tx)
                .await?
                .unwrap_or(0.0)
                + v
        );
    }
    Ok(())
}

#[async_trait]
impl Store for SqliteStore {
    async fn create_person(
        &self,
        name: &str,
        role: Role,
        token_sha256: &str,
    ) -> Result<Person, StoreError> {
        let mut tx = self.write().await?;
        let existing = sqlx::query("SELECT revoked_at FROM people WHERE name = ?")
            .bind(name)
            .fetch_optional(&mut *tx)
            .await?;
        if let Some(row) = existing {
            if row.try_get::<Option<String>, _>("revoked_at")?.is_none() {
                return Err(StoreError::PersonExists(name.to_string()));
            }
            sqlx::query("DELETE FROM people WHERE name = ?")
                .bind(name)
                .execute(&mut *tx)
                .await?;
        }
        let row = sqlx::query(
            "INSERT INTO people (name, role, token_sha256, created_at) VALUES (?, ?, ?, ?) \
             RETURNING name, role, created_at, revoked_at",
        )
        .bind(name)
        .bind(role.as_str())
        .bind(token_sha256)
        .bind(now())
        .fetch_one(&mut *tx)
        .await?;
        self.commit(tx).await?;
        person_from_row(&row)
    }

    async fn revoke_person(&self, name: &str) -> Result<bool, StoreError> {
        let done =
            sqlx::query("UPDATE people SET revoked_at = ? WHERE name = ? AND revoked_at IS NULL")
                .bind(now())
                .bind(name)
                .execute(&self.writer)
                .await?;
        self.wal.flush().await?;
        Ok(done.rows_affected() == 1)
    }

    async fn person_by_token(&self, token_sha256: &str) -> Result<Option<Person>, StoreError> {
        let row = sqlx::query(
            "SELECT name, role, created_at, revoked_at FROM people WHERE token_sha256 = ? AND revoked_at IS NULL",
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
        let mut tx = self.write().await?;
        if job.open_limit.is_some() {
            // The one writer connection serialises this count with every other insert.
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
             pattern_sha256, pages, warnings, progress) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 0) RETURNING id",
        )
        .bind(job.state.as_str())
        .bind(&job.owner)
        .bind(&at)
        .bind(&at)
        .bind(job.mesh.as_ref().map(|m| m.file.clone()))
        .bind(job.mesh.as_ref().map(|m| m.sha256.clone()))
        .bind(job.mesh.as_ref().map(|m| m.bytes))
        .bind(json_text(&job.settings))
        .bind(pattern_sha)
        .bind(pages)
        .bind(json_text(&warnings))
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
        let stored = Self::job_in(&mut tx, id)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        self.commit(tx).await?;
        Ok((stored, event))
    }

    async fn job(&self, id: i64) -> Result<Option<Job>, StoreError> {
        let row = sqlx::query(&format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = ?"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    async fn jobs(&self, filter: &JobFilter) -> Result<(Vec<Job>, i64), StoreError> {
        let mut clauses = Vec::new();
        if !filter.states.is_empty() {
            clauses.push(format!("state IN ({})", in_list(filter.states.len())));
        }
        if filter.owner.is_some() {
            clauses.push("owner = ?".to_string());
        }
        if filter.device.is_some() {
            clauses.push("device = ?".to_string());
        }
        let where_sql = if clauses.is_empty() {
            String::new()
        } else {
            format!(" WHERE {}", clauses.join(" AND "))
        };
        let list_sql =
            format!("SELECT {JOB_COLUMNS} FROM jobs{where_sql} ORDER BY id LIMIT ? OFFSET ?");
        let count_sql = format!("SELECT COUNT(*) FROM jobs{where_sql}");
        let mut list = sqlx::query(&list_sql);
        let mut count = sqlx::query_scalar::<_, i64>(&count_sql);
        for s in &filter.states {
            list = list.bind(s.as_str());
            count = count.bind(s.as_str());
        }
        if let Some(o) = &filter.owner {
            list = list.bind(o);
            count = count.bind(o);
        }
        if let Some(d) = &filter.device {
            list = list.bind(d);
            count = count.bind(d);
        }
        let rows = list
            .bind(filter.limit)
            .bind(filter.offset)
            .fetch_all(&self.pool)
            .await?;
        let total = count.fetch_one(&self.pool).await?;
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
        let mut tx = self.write().await?;
        let before = Self::job_in(&mut tx, id)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        if !from.contains(&before.state) {
            return Err(StoreError::Conflict {
                id,
                current: before.state,
                wanted: to.as_str().into(),
            });
        }
        let sql = format!(
            "UPDATE jobs SET state = ?, updated_at = ? WHERE id = ? AND state IN ({})",
            in_list(from.len())
        );
        let mut q = sqlx::query(&sql).bind(to.as_str()).bind(now()).bind(id);
        for s in from {
            q = q.bind(s.as_str());
        }
        if q.execute(&mut *tx).await?.rows_affected() != 1 {
            return Err(StoreError::Conflict {
                id,
                current: before.state,
                wanted: to.as_str().into(),
            });
        }
        apply_update(&mut tx, id, &update).await?;
        if !QUEUEABLE.contains(&to) {
            sqlx::query("DELETE FROM cut_queue WHERE job_id = ?")
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        let event =
            Self::append(&mut tx, &state_event(id, actor, before.state, to, message)).await?;
        if let (Some(device), true) = (&update.queue_first, QUEUEABLE.contains(&to)) {
            let ask = CutAsk {
                job: id,
                device: device.clone(),
                page: None,
                overrides: serde_json::json!({}),
                actor: SYSTEM.into(),
                front: true,
            };
            Self::enqueue_in(&mut tx, ask).await?;
        }
        let job = Self::job_in(&mut tx, id)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        self.commit(tx).await?;
        Ok((job, event))
    }

    async fn claim_queued(&self) -> Result<Option<(Job, Event)>, StoreError> {
        loop {
            let next: Option<i64> = sqlx::query_scalar(
                "SELECT id FROM jobs WHERE state = 'queued' ORDER BY id LIMIT 1",
            )
            .fetch_optional(&self.pool)
            .await?;
            let Some(id) = next else { return Ok(None) };
            let update = JobUpdate {
                generation_started_at: Some(now()),
                progress: Some(0.0),
                ..JobUpdate::default()
            };
            match self
                .transition(
                    id,
                    &[JobState::Queued],
                    JobState::Generating,
                    SYSTEM,
                    None,
                    update,
                )
                .await
            {
                Ok(done) => return Ok(Some(done)),
                // Someone else changed it (cancelled it) in between: try the next one.
                Err(StoreError::Conflict { .. }) | Err(StoreError::NoJob(_)) => continue,
                Err(e) => return Err(e),
            }
        }
    }

    async fn set_progress(&self, id: i64, progress: f64, paused: bool) -> Result<(), StoreError> {
        sqlx::query("UPDATE jobs SET progress = ?, paused = ? WHERE id = ?")
            .bind(progress)
            .bind(paused as i64)
            .bind(id)
            .execute(&self.writer)
            .await?;
        self.wal.flush().await?;
        Ok(())
    }

    async fn delete_job(&self, id: i64, actor: &str) -> Result<Event, StoreError> {
        let mut tx = self.write().await?;
        let job = Self::job_in(&mut tx, id)
            .await?
            .ok_or(StoreError::NoJob(id))?;
        if job.state == JobState::Cutting {
            return Err(StoreError::Conflict {
                id,
                current: job.state,
                wanted: "deleted".into(),
            });
        }
        let done = sqlx::query("DELETE FROM jobs WHERE id = ? AND state <> 'cutting'")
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
        self.commit(tx).await?;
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
            sqlx::query_scalar("SELECT COUNT(*) FROM jobs WHERE owner = ? AND state = 'failed'")
                .bind(owner)
                .fetch_one(&self.pool)
                .await?,
        )
    }

    async fn file_in_use(&self, sha256: &str) -> Result<bool, StoreError> {
        let n: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM jobs WHERE mesh_sha256 = ? OR pattern_sha256 = ?",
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

    async fn recover(&self) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, state, device FROM jobs WHERE state IN ('generating', 'cutting') ORDER BY id",
        )
        .fetch_all(&self.pool)
        .await?;
        let mut events = Vec::new();
        for row in rows {
            let id: i64 = row.try_get("id")?;
            let state: String = row.try_get("state")?;
            let device: Option<String> = row.try_get("device")?;
            let (from, to, update, message) = if state == "generating" {
                let crashes: i64 = sqlx::query_scalar(super::CRASH_REQUEUES_SQLITE)
                    .bind(id.to_string())
                    .bind(super::STOPPED_DURING_GENERATION)
                    .fetch_one(&self.pool)
                    .await?;
                let (to, u, poisoned) = super::after_crash(crashes);
                (
                    JobState::Generating,
                    to,
                    u,
                    poisoned.unwrap_or("the daemon restarted during generation; queued again"),
                )
            } else {
                let msg = "the daemon stopped during the cut; check the material, then cut again or cancel";
                // The sheet of an interrupted cut is still on its device: that job is the device's next decision
                // (cut again or cancel), so it waits first in line.
                let u = JobUpdate {
                    paused: Some(false),
                    error: Some(Some(msg.into())),
                    finished_at: Some(now()),
                    queue_first: device,
                    ..JobUpdate::default()
                };
                (JobState::Cutting, JobState::Interrupted, u, msg)
            };
            match self
                .transition(id, &[from], to, SYSTEM, Some(message.into()), update)
                .await
            {
                Ok((_, e)) => events.push(e),
                Err(StoreError::Conflict { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(events)
    }

    async fn record(&self, event: NewEvent) -> Result<Event, StoreError> {
        let mut tx = self.write().await?;
        let e = Self::append(&mut tx, &event).await?;
        self.commit(tx).await?;
        Ok(e)
    }

    async fn events_after(&self, after_id: i64, limit: i64) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(&format!(
            "SELECT {EVENT_COLUMNS} FROM events WHERE id > ? ORDER BY id LIMIT ?"
        ))
        .bind(after_id)
        .bind(limit)
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(event_from_row).collect()
    }

    async fn job_events(&self, id: i64) -> Result<Vec<Event>, StoreError> {
        let rows = sqlx::query(&format!(
            "SELECT {EVENT_COLUMNS} FROM events WHERE subject = 'job' AND subject_id = ? ORDER BY id"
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
        let mut tx = self.write().await?;
        let done = Self::enqueue_in(&mut tx, ask).await?;
        self.commit(tx).await?;
        Ok(done)
    }

    async fn dequeue_cut(&self, job: i64, actor: &str) -> Result<Option<Event>, StoreError> {
        let mut tx = self.write().await?;
        let device: Option<String> =
            sqlx::query_scalar("DELETE FROM cut_queue WHERE job_id = ? RETURNING device")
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
        self.commit(tx).await?;
        Ok(Some(event))
    }

    async fn device_queue(&self, device: &str) -> Result<Vec<QueuedCut>, StoreError> {
        let rows = sqlx::query(
            "SELECT job_id, device, page, overrides, requested_by, requested_at FROM cut_queue \
             WHERE device = ? ORDER BY seq",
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
            "INSERT INTO devices (id, model, state, current_job, last_error, updated_at) VALUES (?, ?, ?, ?, ?, ?) \
             ON CONFLICT (id) DO UPDATE SET model = excluded.model, state = excluded.state, \
             current_job = excluded.current_job, last_error = excluded.last_error, updated_at = excluded.updated_at",
        )
        .bind(&d.id)
        .bind(&d.model)
        .bind(&d.state)
        .bind(d.current_job)
        .bind(&d.last_error)
        .bind(now())
        .execute(&self.writer)
        .await?;
        self.wal.flush().await?;
        Ok(())
    }
}
