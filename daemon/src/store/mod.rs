//! Where jobs, people and events live: the [`Store`] trait and its two implementations, SQLite (one daemon, the
//! default) and PostgreSQL (one or several daemons sharing a queue, see [`Workshop`]).
//!
//! Every job state change goes through [`Store::transition`]: a guarded update from the expected states that
//! appends an [`Event`] in the same transaction, so the history and the jobs never disagree. A job that leaves
//! `ready` and `interrupted` leaves its device's cut queue in the same transaction.

mod postgres;
mod sqlite;
pub mod test_db;
#[cfg(test)]
mod tests;

pub use postgres::PgStore;
pub use sqlite::SqliteStore;

use crate::model::{Event, Job, JobState, Person, Role};
use async_trait::async_trait;
use std::time::Duration;

/// The message of a job put back in the queue because its daemon was stopped (not crashed) while it was
/// generating: such a stop does not count towards [`POISONED`].
pub const STOPPED_DURING_GENERATION: &str =
    "the daemon was stopped during generation; queued again";

/// The message of a job that was generating during two crashes of its daemon in a row: not tried again.
pub const POISONED: &str = "the daemon stopped twice while this pattern was being made (a crash or a kill each \
     time), so it is not tried again: simplify the mesh or its settings and submit it again, and please report it";

/// What a job put back in the queue after a crash needs: the job's earlier crash requeues (`crashes`, events
/// `generating → queued` other than a clean stop's) decide between queued again and [`POISONED`].
pub(crate) fn after_crash(crashes: i64) -> (JobState, JobUpdate, Option<&'static str>) {
    if crashes >= 1 {
        let update = JobUpdate {
            error: Some(Some(POISONED.into())),
            finished_at: Some(crate::model::now()),
            ..JobUpdate::default()
        };
        (JobState::Failed, update, Some(POISONED))
    } else {
        let update = JobUpdate {
            progress: Some(0.0),
            ..JobUpdate::default()
        };
        (JobState::Queued, update, None)
    }
}

/// Counts a job's earlier crash requeues (see [`after_crash`]); `?`-style placeholders become `$n` for
/// PostgreSQL.
pub(crate) const CRASH_REQUEUES_SQLITE: &str = "SELECT COUNT(*) FROM events WHERE subject = 'job' AND \
     subject_id = ? AND from_state = 'generating' AND to_state = 'queued' AND COALESCE(message, '') <> ?";
/// [`CRASH_REQUEUES_SQLITE`] for PostgreSQL.
pub(crate) const CRASH_REQUEUES_PG: &str = "SELECT COUNT(*) FROM events WHERE subject = 'job' AND \
     subject_id = $1 AND from_state = 'generating' AND to_state = 'queued' AND COALESCE(message, '') <> $2";

/// Why a store call failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database failed (disk, corruption, lock).
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    /// The migrations could not be applied.
    #[error("database migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// No such job.
    #[error("no job {0}")]
    NoJob(i64),
    /// The job is not in a state the change is allowed from.
    #[error("job {id} is {current}, so it cannot be {wanted}")]
    Conflict {
        /// The job.
        id: i64,
        /// Its state now.
        current: JobState,
        /// What was asked (a state name or an action).
        wanted: String,
    },
    /// A person of that name already has a live token.
    #[error("{0} already has a token; revoke it first")]
    PersonExists(String),
    /// The owner already has as many open jobs as [`NewJob::open_limit`] allows.
    #[error("{owner} has {open} jobs queued or ready, the limit is {limit}: wait for some to be cut or cancel some")]
    TooManyJobs {
        /// Who submitted.
        owner: String,
        /// Their open jobs.
        open: i64,
        /// The limit.
        limit: u32,
    },
    /// A stored row that cannot be read back.
    #[error("corrupt record: {0}")]
    Corrupt(String),
    /// Another live daemon already drives a device of that id.
    #[error(
        "the device id {device:?} is already used by daemon {daemon:?}, which is running; give each device of the \
         workshop its own `id`"
    )]
    DeviceTaken {
        /// The device id.
        device: String,
        /// The daemon driving it.
        daemon: String,
    },
}

/// A new job.
#[derive(Debug, Clone)]
pub struct NewJob {
    /// Its first state: `queued` (a mesh to generate) or `ready` (a pattern given).
    pub state: JobState,
    /// Who submits it.
    pub owner: String,
    /// Uploaded mesh: file name, content hash, size.
    pub mesh: Option<crate::model::MeshRef>,
    /// Settings as JSON.
    pub settings: serde_json::Value,
    /// For a given pattern: its hash, pages and warnings.
    pub pattern: Option<PatternRef>,
    /// Refuse the job (with [`StoreError::TooManyJobs`]) when the owner already has this many jobs queued,
    /// generating or ready: counted and inserted in one transaction, so concurrent submissions cannot pass it.
    pub open_limit: Option<u32>,
}

impl NewJob {
    /// Refuses the job when its owner, who has `open` open jobs, is at its [`NewJob::open_limit`].
    pub(crate) fn within_limit(&self, open: i64) -> Result<(), StoreError> {
        match self.open_limit {
            Some(limit) if open >= i64::from(limit) => Err(StoreError::TooManyJobs {
                owner: self.owner.clone(),
                open,
                limit,
            }),
            _ => Ok(()),
        }
    }
}

/// A stored pattern file and what the job shows of it.
#[derive(Debug, Clone)]
pub struct PatternRef {
    /// SHA-256 of the pattern file.
    pub sha256: String,
    /// Pages of the pattern.
    pub pages: i64,
    /// Its warnings.
    pub warnings: Vec<serde_json::Value>,
}

/// Fields set together with a state change. `None` leaves a field as it is.
#[derive(Debug, Clone, Default)]
pub struct JobUpdate {
    /// The device.
    pub device: Option<Option<String>>,
    /// The error text (`Some(None)` clears it).
    pub error: Option<Option<String>>,
    /// The progress.
    pub progress: Option<f64>,
    /// The paused flag.
    pub paused: Option<bool>,
    /// Who stopped the job or its sheet (`Some(None)` clears it).
    pub stop: Option<Option<crate::model::Stop>>,
    /// The made pattern.
    pub pattern: Option<PatternRef>,
    /// The generation report.
    pub report: Option<serde_json::Value>,
    /// Pages cut so far.
    pub pages_cut: Option<i64>,
    /// Generation start time.
    pub generation_started_at: Option<String>,
    /// Generation end time.
    pub generated_at: Option<String>,
    /// Generation duration.
    pub generation_s: Option<f64>,
    /// Cut start time.
    pub cut_started_at: Option<String>,
    /// End time.
    pub finished_at: Option<String>,
    /// Seconds to add to the cutting time.
    pub add_cut_s: Option<f64>,
    /// Puts the job first in this device's cut queue (recording it), in the same transaction: the next sheet of a
    /// job that has just cut one, or an interrupted cut whose sheet is still on the device. Only for a change to
    /// `ready` or `interrupted`.
    pub queue_first: Option<String>,
}

/// Which jobs to list.
#[derive(Debug, Clone, Default)]
pub struct JobFilter {
    /// Only these states (any when empty).
    pub states: Vec<JobState>,
    /// Only this owner.
    pub owner: Option<String>,
    /// Only this device.
    pub device: Option<String>,
    /// Page size.
    pub limit: i64,
    /// Jobs to skip.
    pub offset: i64,
}

/// A device as last recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceRow {
    /// Stable id.
    pub id: String,
    /// Model name.
    pub model: String,
    /// State name.
    pub state: String,
    /// The job on it.
    pub current_job: Option<i64>,
    /// The last error it reported.
    pub last_error: Option<String>,
}

/// A cut asked for on a device, waiting its turn.
#[derive(Debug, Clone, PartialEq)]
pub struct QueuedCut {
    /// The job.
    pub job: i64,
    /// The device it waits for.
    pub device: String,
    /// 1 for the next cut of the device.
    pub position: i64,
    /// The page asked for (the next uncut one when `None`).
    pub page: Option<i64>,
    /// Tool settings asked for (JSON of the API's `overrides`).
    pub overrides: serde_json::Value,
    /// Who asked.
    pub requested_by: String,
    /// When.
    pub requested_at: String,
}

/// A cut to put in a device's queue.
#[derive(Debug, Clone)]
pub struct CutAsk {
    /// The job: must be `ready` or `interrupted`.
    pub job: i64,
    /// The device.
    pub device: String,
    /// The page asked for.
    pub page: Option<i64>,
    /// Tool settings asked for.
    pub overrides: serde_json::Value,
    /// Who asks.
    pub actor: String,
    /// Put it first (the next sheet of a job that has just cut one, or an interrupted cut) instead of last.
    pub front: bool,
}

/// A record of something that happened, before it gets its id.
#[derive(Debug, Clone)]
pub struct NewEvent {
    /// Who.
    pub actor: String,
    /// `job` or `device`.
    pub subject: &'static str,
    /// Job number or device id.
    pub subject_id: String,
    /// What happened.
    pub kind: &'static str,
    /// State before.
    pub from: Option<String>,
    /// State after.
    pub to: Option<String>,
    /// Details.
    pub message: Option<String>,
}

/// The daemon's storage. One implementation per database; SQLite now.
#[async_trait]
pub trait Store: Send + Sync {
    /// Adds a person with the hash of their token.
    async fn create_person(
        &self,
        name: &str,
        role: Role,
        token_sha256: &str,
    ) -> Result<Person, StoreError>;
    /// Revokes a person's token; whether there was a live one.
    async fn revoke_person(&self, name: &str) -> Result<bool, StoreError>;
    /// The person holding a live token with this hash.
    async fn person_by_token(&self, token_sha256: &str) -> Result<Option<Person>, StoreError>;
    /// Everyone, by name.
    async fn people(&self) -> Result<Vec<Person>, StoreError>;

    /// Adds a job and its `created` event.
    async fn insert_job(&self, job: NewJob) -> Result<(Job, Event), StoreError>;
    /// One job.
    async fn job(&self, id: i64) -> Result<Option<Job>, StoreError>;
    /// Jobs matching a filter, oldest first, and how many match in all.
    async fn jobs(&self, filter: &JobFilter) -> Result<(Vec<Job>, i64), StoreError>;
    /// Moves a job from one of `from` to `to`, setting `update`, and records the change by `actor`.
    async fn transition(
        &self,
        id: i64,
        from: &[JobState],
        to: JobState,
        actor: &str,
        message: Option<String>,
        update: JobUpdate,
    ) -> Result<(Job, Event), StoreError>;
    /// Takes the oldest queued job for generation (`queued → generating`).
    async fn claim_queued(&self) -> Result<Option<(Job, Event)>, StoreError>;
    /// Sets progress (no event: progress is not history).
    async fn set_progress(&self, id: i64, progress: f64, paused: bool) -> Result<(), StoreError>;
    /// Deletes a job that is not cutting, recording who did.
    async fn delete_job(&self, id: i64, actor: &str) -> Result<Event, StoreError>;
    /// Jobs of `owner` in `queued`, `generating` or `ready`.
    async fn open_jobs_of(&self, owner: &str) -> Result<i64, StoreError>;
    /// Jobs of `owner` in `failed`.
    async fn failed_jobs_of(&self, owner: &str) -> Result<i64, StoreError>;
    /// Whether any job names this upload or pattern (by its SHA-256).
    async fn file_in_use(&self, sha256: &str) -> Result<bool, StoreError>;
    /// Number of jobs in each state (every state listed).
    async fn count_by_state(&self) -> Result<Vec<(JobState, i64)>, StoreError>;
    /// After a crash or restart: `generating → queued`, `cutting → interrupted`. Returns the events.
    async fn recover(&self) -> Result<Vec<Event>, StoreError>;

    /// Appends an event that is not a job state change.
    async fn record(&self, event: NewEvent) -> Result<Event, StoreError>;
    /// Events after `after_id`, oldest first, at most `limit`.
    async fn events_after(&self, after_id: i64, limit: i64) -> Result<Vec<Event>, StoreError>;
    /// The events of one job, oldest first.
    async fn job_events(&self, id: i64) -> Result<Vec<Event>, StoreError>;
    /// The newest event id (0 when none).
    async fn last_event_id(&self) -> Result<i64, StoreError>;

    /// Puts a `ready` or `interrupted` job in a device's cut queue and records it. A job already waiting for that
    /// device keeps its place (its page and overrides are replaced) unless `front` moves it first; one waiting for
    /// another device moves to this one.
    async fn enqueue_cut(&self, ask: CutAsk) -> Result<(QueuedCut, Event), StoreError>;
    /// Takes a job out of its device's queue, recording who did; `None` when it was not waiting.
    async fn dequeue_cut(&self, job: i64, actor: &str) -> Result<Option<Event>, StoreError>;
    /// The cuts waiting for a device, next first.
    async fn device_queue(&self, device: &str) -> Result<Vec<QueuedCut>, StoreError>;

    /// Records a device's state.
    async fn save_device(&self, device: &DeviceRow) -> Result<(), StoreError>;

    /// The multi-daemon side of the store, when several daemons may share it (PostgreSQL); `None` for SQLite.
    fn workshop(&self) -> Option<&dyn Workshop> {
        None
    }
}

/// A device of the workshop as the shared store has it.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkshopDevice {
    /// State as last recorded.
    pub row: DeviceRow,
    /// The daemon that drives it.
    pub daemon: Option<String>,
    /// Whether that daemon's lease is running (false once it stopped heartbeating).
    pub daemon_live: bool,
    /// The full API view the daemon last published (JSON), if any.
    pub view: Option<serde_json::Value>,
}

/// A notification from the shared store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Notice {
    /// An event was stored (by any daemon).
    Event(i64),
    /// A device request was made or changed: for `daemon`, its id, its new state.
    Request {
        /// The daemon the request is for.
        daemon: String,
        /// The request id.
        id: i64,
        /// `pending`, `taken`, `answered` or `expired`.
        state: String,
    },
    /// Progress of a cut on another daemon (not stored): that daemon's id and the note as JSON.
    Progress {
        /// The daemon cutting.
        daemon: String,
        /// The progress note.
        note: serde_json::Value,
    },
    /// The connection was lost and made again: notifications may have been missed.
    Reconnected,
}

/// A request to the daemon driving a device: cut, pause, resume or cancel a job on it.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceRequest {
    /// Its id.
    pub id: i64,
    /// The daemon that should do it.
    pub daemon: String,
    /// The device.
    pub device: String,
    /// `cut`, `pause`, `resume` or `cancel`.
    pub action: String,
    /// The job.
    pub job: i64,
    /// Who asked (name and role as JSON of [`Person`]).
    pub person: serde_json::Value,
    /// The action's details (the cut request).
    pub body: serde_json::Value,
}

/// The answer to a device request: an HTTP-like status and a JSON body (the job, or an error body).
#[derive(Debug, Clone, PartialEq)]
pub struct RequestAnswer {
    /// 200 when done, else the error's status.
    pub status: u16,
    /// The job, or `{error, message, field?}`.
    pub body: serde_json::Value,
}

/// What several daemons sharing one database need of it: leases, the workshop's devices, content-addressed files,
/// notifications, and requests to the daemon that drives a device. Every call acts as [`Workshop::daemon_id`].
#[async_trait]
pub trait Workshop: Send + Sync {
    /// The id of the daemon this store acts for.
    fn daemon_id(&self) -> &str;
    /// Renews this daemon's lease for `lease` (database clock). Returns true when the daemon had been marked down
    /// (its lease ran out and another daemon took its devices offline), so it should publish its devices again.
    async fn heartbeat(&self, lease: Duration) -> Result<bool, StoreError>;
    /// Records a device of this daemon: its row, its full view, and this daemon as its driver. Fails with
    /// [`StoreError::DeviceTaken`] when another live daemon drives a device of that id.
    async fn publish_device(
        &self,
        row: &DeviceRow,
        view: &serde_json::Value,
    ) -> Result<(), StoreError>;
    /// Every device of the workshop, by id.
    async fn workshop_devices(&self) -> Result<Vec<WorkshopDevice>, StoreError>;
    /// For every other daemon whose lease has run out (each handled once): its devices go offline, its cutting
    /// jobs `interrupted`, its generating jobs back to `queued`, each change with its event. Returns the events.
    async fn sweep_expired(&self) -> Result<Vec<Event>, StoreError>;
    /// Notifications of events and requests, from a dedicated connection (it reconnects by itself).
    async fn listen(&self) -> Result<futures::stream::BoxStream<'static, Notice>, StoreError>;
    /// Stores a file by its SHA-256 (once per content).
    async fn put_blob(&self, sha256: &str, bytes: &[u8]) -> Result<(), StoreError>;
    /// A stored file.
    async fn blob(&self, sha256: &str) -> Result<Option<Vec<u8>>, StoreError>;
    /// Asks the daemon driving `device` to do something; returns the request id.
    async fn send_request(
        &self,
        daemon: &str,
        device: &str,
        action: &str,
        job: i64,
        person: &serde_json::Value,
        body: &serde_json::Value,
    ) -> Result<i64, StoreError>;
    /// Takes the pending requests for this daemon (each taken by one daemon once), oldest first.
    async fn take_requests(&self) -> Result<Vec<DeviceRequest>, StoreError>;
    /// Answers a taken request.
    async fn answer_request(&self, id: i64, answer: &RequestAnswer) -> Result<(), StoreError>;
    /// The answer to a request, once there is one.
    async fn request_answer(&self, id: i64) -> Result<Option<RequestAnswer>, StoreError>;
    /// Withdraws a request nobody took yet; false when it was already taken (then wait for its answer).
    async fn withdraw_request(&self, id: i64) -> Result<bool, StoreError>;
    /// Tells every daemon of a cut's progress (not stored).
    async fn notify_progress(&self, note: &serde_json::Value) -> Result<(), StoreError>;
}
