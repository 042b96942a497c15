//! Where jobs, people and events live: the [`Store`] trait and its SQLite implementation.
//!
//! Every job state change goes through [`Store::transition`]: a guarded update from the expected states that
//! appends an [`Event`] in the same transaction, so the history and the jobs never disagree. A job that leaves
//! `ready` and `interrupted` leaves its device's cut queue in the same transaction.

mod sqlite;

pub use sqlite::SqliteStore;

use crate::model::{Event, Job, JobState, Person, Role};
use async_trait::async_trait;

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
    /// A stored row that cannot be read back.
    #[error("corrupt record: {0}")]
    Corrupt(String),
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
}
