//! Live news for `/events`: a wake-up for every stored event, and progress notes that are not stored.
//!
//! Streams read stored events from the store in id order after each wake-up, so a client sees every event
//! once and in order, whether it was live or replayed.

use serde::Serialize;
use tokio::sync::broadcast;

/// What goes out to live listeners.
#[derive(Debug, Clone)]
pub enum Live {
    /// A new event was stored: read the store from the last id seen.
    Stored,
    /// Progress of a generating or cutting job (not history, sent without an id).
    Progress(ProgressNote),
    /// A token was revoked: streams check that theirs still holds.
    Revoked,
}

/// The progress of one job.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct ProgressNote {
    /// The job.
    pub job: i64,
    /// The device cutting it, if any.
    pub device: Option<String>,
    /// 0–1 of the whole job.
    pub progress: f64,
    /// Whether the cut is paused.
    pub paused: bool,
    /// Estimated seconds left of the running page, if known.
    pub seconds_left: Option<f64>,
    /// The sheet being cut, from 1 ("sheet 2 of 8").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sheet: Option<i64>,
    /// The job's sheets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sheets: Option<i64>,
    /// 0–1 of the running sheet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sheet_progress: Option<f64>,
    /// Estimated seconds left of the whole job: this sheet's time left, plus each sheet still to cut after it at
    /// this sheet's pace.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub job_seconds_left: Option<f64>,
}

/// The broadcaster.
#[derive(Debug, Clone)]
pub struct Bus {
    tx: broadcast::Sender<Live>,
}

impl Default for Bus {
    fn default() -> Self {
        Bus {
            tx: broadcast::channel(1024).0,
        }
    }
}

impl Bus {
    /// Tells listeners that events were stored.
    pub fn stored(&self) {
        let _ = self.tx.send(Live::Stored);
    }
    /// Tells listeners that a token was revoked.
    pub fn revoked(&self) {
        let _ = self.tx.send(Live::Revoked);
    }
    /// Sends a progress note.
    pub fn progress(&self, note: ProgressNote) {
        let _ = self.tx.send(Live::Progress(note));
    }
    /// A new listener.
    pub fn subscribe(&self) -> broadcast::Receiver<Live> {
        self.tx.subscribe()
    }
}
