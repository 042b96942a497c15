//! The daemon's records: jobs and their states, people and roles, events.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The life of a job. `queued → generating → ready → cutting → done`, and `failed`, `cancelled`, `interrupted`.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Waiting for a generation worker.
    Queued,
    /// A worker is making its pattern.
    Generating,
    /// The pattern is made; waiting for an operator to cut it.
    Ready,
    /// On a device.
    Cutting,
    /// Every page is cut.
    Done,
    /// Generation failed (see `error`).
    Failed,
    /// Cancelled by its owner or an operator.
    Cancelled,
    /// A cut stopped by a crash, a shutdown or a device failure; an operator decides what next.
    Interrupted,
}

impl JobState {
    /// Every state, in life order.
    pub const ALL: [JobState; 8] = [
        JobState::Queued,
        JobState::Generating,
        JobState::Ready,
        JobState::Cutting,
        JobState::Done,
        JobState::Failed,
        JobState::Cancelled,
        JobState::Interrupted,
    ];

    /// The name stored and shown.
    pub fn as_str(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Generating => "generating",
            JobState::Ready => "ready",
            JobState::Cutting => "cutting",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
            JobState::Interrupted => "interrupted",
        }
    }

    /// Reads a state name.
    pub fn parse(text: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// States that count against a person's queued-jobs limit.
    pub const OPEN: [JobState; 3] = [JobState::Queued, JobState::Generating, JobState::Ready];
}

impl std::fmt::Display for JobState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a person may do. Each role may do everything the ones before it may.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Submits molds, sees every job, cancels and deletes their own jobs before they are cut.
    Maker,
    /// Starts, pauses, resumes and cancels cuts; manages devices.
    Operator,
    /// Manages people's tokens.
    Admin,
}

impl Role {
    /// The name stored and shown.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Maker => "maker",
            Role::Operator => "operator",
            Role::Admin => "admin",
        }
    }

    /// Reads a role name.
    pub fn parse(text: &str) -> Option<Role> {
        [Role::Maker, Role::Operator, Role::Admin]
            .into_iter()
            .find(|r| r.as_str() == text)
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A person with a token.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Person {
    /// Unique name.
    pub name: String,
    /// What they may do.
    pub role: Role,
    /// When the token was made (RFC 3339, UTC).
    pub created_at: String,
    /// When the token was revoked, if it was.
    pub revoked_at: Option<String>,
}

/// The uploaded mesh of a job.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct MeshRef {
    /// The file name as uploaded (no directories).
    pub file: String,
    /// SHA-256 of the content (hex); the upload is stored under it.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: i64,
}

/// Who stopped a job or its running sheet, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Stop {
    /// The person's name (or `system`).
    pub by: String,
    /// Why, in their words (absent when they gave no reason).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// When (RFC 3339, UTC).
    pub at: String,
    /// `job`: the whole job was cancelled; `sheet`: only the running sheet was stopped, the job is `interrupted`.
    pub scope: String,
}

/// When things happened to a job (RFC 3339, UTC) and how long they took.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Timings {
    /// Generation started.
    pub generation_started_at: Option<String>,
    /// The pattern was made.
    pub generated_at: Option<String>,
    /// Seconds spent making the pattern.
    pub generation_s: Option<f64>,
    /// The last cut started.
    pub cut_started_at: Option<String>,
    /// The job reached an end state.
    pub finished_at: Option<String>,
    /// Seconds spent cutting, all pages.
    pub cut_s: Option<f64>,
}

/// One mold request and where it stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Job {
    /// Job number.
    pub id: i64,
    /// Where it is in its life.
    pub state: JobState,
    /// Who submitted it.
    pub owner: String,
    /// When it was submitted.
    pub created_at: String,
    /// When it last changed.
    pub updated_at: String,
    /// The uploaded mesh (absent for a job submitted as a ready pattern).
    pub mesh: Option<MeshRef>,
    /// The pattern settings (as `foldmold unfold` takes them).
    #[schema(value_type = Object)]
    pub settings: serde_json::Value,
    /// The device it is cutting on or was last cut on.
    pub device: Option<String>,
    /// 0–1: of generation while generating, of all pages while cutting.
    pub progress: f64,
    /// Whether the running cut is paused.
    pub paused: bool,
    /// Pages (sheets) of the pattern, once made.
    pub pages: Option<i64>,
    /// Pages already cut.
    pub pages_cut: i64,
    /// The pattern's warnings (`{code, piece?, message}`).
    #[schema(value_type = Vec<Object>)]
    pub warnings: Vec<serde_json::Value>,
    /// The generation report (islands, sheets, utilisation, seconds, ...).
    #[schema(value_type = Option<Object>)]
    pub report: Option<serde_json::Value>,
    /// Why it failed, was interrupted or why its last cut did not start.
    pub error: Option<String>,
    /// Timestamps and durations.
    pub timings: Timings,
    /// Where it waits in a device's cut queue, if it does.
    pub queue: Option<QueueSlot>,
    /// Who stopped the job (cancelled it) or its running sheet, when and why; absent when nobody did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop: Option<Stop>,
    /// SHA-256 of the pattern file, once made.
    #[serde(skip)]
    pub pattern_sha256: Option<String>,
}

/// A job's place in a device's cut queue.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct QueueSlot {
    /// The device it waits for.
    pub device: String,
    /// 1 for the next cut of that device.
    pub position: i64,
}

/// One entry of the append-only history; also what `/events` sends.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct Event {
    /// Increasing id (the SSE id).
    pub id: i64,
    /// When (RFC 3339, UTC).
    pub at: String,
    /// Who: a person's name, or `system`.
    pub actor: String,
    /// `job` or `device`.
    pub subject: String,
    /// The job number or device id.
    pub subject_id: String,
    /// What happened: `created`, `state`, `queued`, `unqueued`, `paused`, `resumed`, `cancel_requested`, `deleted`,
    /// `device`.
    pub kind: String,
    /// The state before (state changes).
    pub from: Option<String>,
    /// The state after (state changes).
    pub to: Option<String>,
    /// Details in plain words.
    pub message: Option<String>,
}

/// The actor name used for changes the daemon makes by itself.
pub const SYSTEM: &str = "system";

/// The current UTC time as RFC 3339 with milliseconds (sorts as text).
pub fn now() -> String {
    let t = time::OffsetDateTime::now_utc();
    let fmt = time::macros::format_description!(
        "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
    );
    t.format(&fmt)
        .unwrap_or_else(|_| t.unix_timestamp().to_string())
}

/// Seconds between two timestamps made by [`now`], if both parse.
pub fn seconds_between(from: &str, to: &str) -> Option<f64> {
    let parse = |s: &str| {
        time::OffsetDateTime::parse(s, &time::format_description::well_known::Rfc3339).ok()
    };
    let (a, b) = (parse(from)?, parse(to)?);
    Some((b - a).as_seconds_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_names_round_trip() {
        for s in JobState::ALL {
            assert_eq!(JobState::parse(s.as_str()), Some(s));
            assert_eq!(
                serde_json::to_value(s).unwrap(),
                serde_json::Value::String(s.as_str().into())
            );
        }
        assert_eq!(JobState::parse("paused"), None);
    }

    #[test]
    fn roles_are_ordered_by_power() {
        assert!(Role::Maker < Role::Operator && Role::Operator < Role::Admin);
        assert_eq!(Role::parse("operator"), Some(Role::Operator));
        assert_eq!(Role::parse("root"), None);
    }

    #[test]
    fn timestamps_measure_durations() {
        let d = seconds_between("2026-01-01T00:00:00.000Z", "2026-01-01T00:01:01.500Z").unwrap();
        assert!((d - 61.5).abs() < 1e-9);
        assert_eq!(now().len(), "2026-01-01T00:00:00.000Z".len());
    }
}
