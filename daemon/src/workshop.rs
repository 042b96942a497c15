//! Several daemons sharing one PostgreSQL database: one queue, one set of people, one dashboard.
//!
//! Each daemon has an id ([`crate::Config::daemon_id`]) and holds a lease in the store that its heartbeat renews
//! every third of `lease_seconds`. Generation is claimed by any daemon; a cut runs only on the daemon that drives
//! the device, so an operator asking daemon A to cut, pause, resume or cancel on daemon B's device makes a request
//! row that B takes (woken by NOTIFY), does and answers; A waits for the answer and gives it back as its own.
//! Every stored event is NOTIFYed, and each daemon feeds what it hears to its live bus, so `/api/v1/events` on any
//! daemon streams the whole workshop. When a daemon's lease runs out, the first other daemon to notice takes its
//! devices offline and its cutting jobs to `interrupted` (once, with events).
//!
//! With SQLite none of this runs: one daemon, its own devices.

use crate::app::App;
use crate::devices::DeviceView;
use crate::error::Error;
use crate::model::{Job, Person, SYSTEM};
use crate::store::{DeviceRequest, DeviceRow, NewEvent, Notice, RequestAnswer};
use futures::StreamExt;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::Notify;

/// How long a daemon waits for another daemon to take a request for one of its devices.
const TAKE_WAIT: Duration = Duration::from_secs(10);
/// How long it waits, once taken, for the answer.
const ANSWER_WAIT: Duration = Duration::from_secs(30);

/// Wake-ups between the listener and the tasks that wait on other daemons.
#[derive(Debug, Default)]
pub struct Remote {
    /// A request for this daemon was made.
    requests: Notify,
    /// A request was answered (or withdrawn).
    answers: Notify,
}

impl App {
    /// A local device's view as the API shows it (with this daemon's id when the store is shared).
    pub(crate) fn shown(&self, mut view: DeviceView) -> DeviceView {
        view.daemon = self.store.workshop().map(|w| w.daemon_id().to_string());
        view
    }

    /// Every device: this daemon's in configuration order, then (with a shared store) the other daemons' by id,
    /// as they last published them; a device whose daemon stopped is shown offline.
    pub async fn device_views(&self) -> Result<Vec<DeviceView>, Error> {
        let mut views = Vec::with_capacity(self.devices.len());
        for d in &self.devices {
            views.push(self.device_view(d).await?);
        }
        if let Some(w) = self.store.workshop() {
            for d in w.workshop_devices().await? {
                if views.iter().any(|v| v.id == d.row.id) {
                    continue;
                }
                let queue = self.store.device_queue(&d.row.id).await?;
                let mut view = remote_view(d);
                view.queue = queue.into_iter().map(|q| q.job).collect();
                views.push(view);
            }
        }
        Ok(views)
    }

    /// One device, of this daemon or (with a shared store) of another.
    pub async fn any_device_view(&self, id: &str) -> Result<DeviceView, Error> {
        match self.device(id) {
            Ok(d) => self.device_view(&d.clone()).await,
            Err(missing) => {
                let views = self.device_views().await?;
                views.into_iter().find(|v| v.id == id).ok_or(missing)
            }
        }
    }

    /// Stores a file for the other daemons too (with a shared store; nothing to do with SQLite).
    pub async fn share(&self, sha256: &str, bytes: &[u8]) -> Result<(), Error> {
        if let Some(w) = self.store.workshop() {
            w.put_blob(sha256, bytes).await?;
        }
        Ok(())
    }

    /// Why a device of another daemon cannot be reset from here (or `missing` when no daemon drives it).
    pub(crate) async fn driven_elsewhere(&self, id: &str, missing: Error) -> Error {
        let Some(w) = self.store.workshop() else {
            return missing;
        };
        match w.workshop_devices().await {
            Ok(devices) => match devices.into_iter().find(|d| d.row.id == id) {
                Some(d) => Error::Conflict(format!(
                    "device {id} is driven by daemon {}: reset it through that daemon, on the machine it is \
                     attached to",
                    d.daemon.as_deref().unwrap_or("?")
                )),
                None => missing,
            },
            Err(e) => e.into(),
        }
    }

    /// Tells the other daemons' dashboards of a cut's progress here (with a shared store).
    pub(crate) async fn share_progress(&self, note: &crate::bus::ProgressNote) {
        if let Some(w) = self.store.workshop() {
            let value = serde_json::to_value(note).unwrap_or_default();
            if let Err(e) = w.notify_progress(&value).await {
                tracing::debug!(job = note.job, "could not share progress: {e}");
            }
        }
    }

    /// Shares a pattern file made here.
    pub(crate) async fn share_pattern(&self, sha256: &str) -> Result<(), Error> {
        if self.store.workshop().is_some() {
            let text = self.files.pattern(sha256)?;
            self.share(sha256, text.as_bytes()).await?;
        }
        Ok(())
    }

    /// A pattern file: from the data directory, else (shared store) from the store, kept locally after.
    pub async fn pattern_text(&self, sha256: &str) -> Result<String, Error> {
        match self.files.pattern(sha256) {
            Ok(text) => Ok(text),
            Err(e) => {
                let bytes = self.fetch(sha256, e).await?;
                let text = String::from_utf8(bytes).map_err(|_| {
                    Error::Internal(format!("the stored pattern {sha256} is not text"))
                })?;
                self.files.put_pattern(&text)?;
                Ok(text)
            }
        }
    }

    /// An uploaded mesh: from the data directory, else (shared store) from the store, kept locally after.
    pub async fn upload_bytes(&self, sha256: &str) -> Result<Vec<u8>, Error> {
        match self.files.upload(sha256) {
            Ok(bytes) => Ok(bytes),
            Err(e) => {
                let bytes = self.fetch(sha256, e).await?;
                self.files.put_upload(&bytes)?;
                Ok(bytes)
            }
        }
    }

    async fn fetch(&self, sha256: &str, missing: std::io::Error) -> Result<Vec<u8>, Error> {
        match self.store.workshop() {
            Some(w) => w.blob(sha256).await?.ok_or_else(|| {
                Error::Internal(format!(
                    "the file {sha256} is neither here nor in the shared store"
                ))
            }),
            None => Err(missing.into()),
        }
    }

    /// Asks the daemon driving `device` to do `action` on job `job` and waits for its answer. `missing` is the
    /// error to give when no daemon of the workshop drives such a device.
    pub(crate) async fn forward(
        &self,
        person: &Person,
        job: i64,
        device: &str,
        action: &str,
        body: serde_json::Value,
        missing: Error,
    ) -> Result<Job, Error> {
        let Some(w) = self.store.workshop() else {
            return Err(missing);
        };
        let devices = w.workshop_devices().await?;
        let Some(d) = devices.iter().find(|d| d.row.id == device) else {
            let ids: Vec<&str> = devices.iter().map(|d| d.row.id.as_str()).collect();
            return Err(Error::NotFound(format!(
                "there is no device {device:?} in the workshop; the devices are: {}",
                ids.join(", ")
            )));
        };
        let daemon = d.daemon.clone().unwrap_or_default();
        if daemon == w.daemon_id() || daemon.is_empty() {
            return Err(missing);
        }
        if !d.daemon_live {
            return Err(Error::DeviceUnavailable(format!(
                "device {device} is driven by daemon {daemon}, which is not running (it stopped renewing its lease); \
                 start it again, or use another device"
            )));
        }
        let who = serde_json::to_value(person).map_err(|e| Error::Internal(e.to_string()))?;
        let id = w
            .send_request(&daemon, device, action, job, &who, &body)
            .await?;
        tracing::info!(job, device, daemon = %daemon, action, "asked the device's daemon");
        let started = tokio::time::Instant::now();
        let mut taken = false;
        loop {
            let woken = self.remote.answers.notified();
            if let Some(answer) = w.request_answer(id).await? {
                return from_answer(answer);
            }
            if !taken && started.elapsed() >= TAKE_WAIT {
                if w.withdraw_request(id).await? {
                    return Err(Error::DeviceUnavailable(format!(
                        "daemon {daemon}, which drives device {device}, did not take the request within {} s; it may \
                         be stopping or overloaded: try again",
                        TAKE_WAIT.as_secs()
                    )));
                }
                taken = true;
            }
            if started.elapsed() >= TAKE_WAIT + ANSWER_WAIT {
                return Err(Error::DeviceUnavailable(format!(
                    "daemon {daemon} took the request for device {device} but did not answer within {} s; look at \
                     job {job} and the device before trying again",
                    (TAKE_WAIT + ANSWER_WAIT).as_secs()
                )));
            }
            tokio::select! {
                _ = woken => {}
                _ = tokio::time::sleep(Duration::from_millis(250)) => {}
            }
        }
    }

    /// Pause, resume or cancel a job cutting on another daemon's device (`here` is why it is not cut here).
    pub(crate) async fn forward_running(
        &self,
        person: &Person,
        job: &Job,
        action: &str,
        body: serde_json::Value,
        here: Error,
    ) -> Result<Job, Error> {
        match (&job.device, self.store.workshop()) {
            (Some(device), Some(_)) if self.device(device).is_err() => {
                self.forward(person, job.id, device, action, body, here)
                    .await
            }
            _ => Err(here),
        }
    }

    async fn do_request(self: Arc<Self>, r: DeviceRequest) {
        let outcome = match serde_json::from_value::<Person>(r.person.clone()) {
            Err(e) => Err(Error::BadRequest(format!(
                "a request without a valid person: {e}"
            ))),
            Ok(person) => match r.action.as_str() {
                "cut" => match serde_json::from_value::<crate::app::CutRequest>(r.body.clone()) {
                    Ok(req) => self.start_cut(&person, r.job, req).await,
                    Err(e) => Err(Error::BadRequest(format!(
                        "a cut request that does not read: {e}"
                    ))),
                },
                "pause" => self.pause(&person, r.job, true).await,
                "resume" => self.pause(&person, r.job, false).await,
                "cancel" => {
                    match serde_json::from_value::<crate::app::CancelRequest>(r.body.clone()) {
                        Ok(req) => self.stop(&person, r.job, &req).await,
                        Err(e) => Err(Error::BadRequest(format!(
                            "a cancel request that does not read: {e}"
                        ))),
                    }
                }
                other => Err(Error::BadRequest(format!(
                    "unknown device request {other:?}"
                ))),
            },
        };
        let answer = match outcome {
            Ok(job) => RequestAnswer {
                status: 200,
                body: serde_json::to_value(&job).unwrap_or_default(),
            },
            Err(e) => {
                let (status, code) = e.status();
                let field = match &e {
                    Error::Invalid { field, .. } => Some(field.clone()),
                    _ => None,
                };
                RequestAnswer {
                    status: status.as_u16(),
                    body: serde_json::json!({"error": code, "message": e.to_string(), "field": field}),
                }
            }
        };
        if let Some(w) = self.store.workshop() {
            if let Err(e) = w.answer_request(r.id, &answer).await {
                tracing::error!(request = r.id, "could not answer a device request: {e}");
            }
        }
    }

    /// Joins the workshop: renews the lease, claims this daemon's device ids (an id another running daemon
    /// drives is an error) and starts the heartbeat, listener and request tasks. Nothing with SQLite.
    pub async fn join_workshop(self: &Arc<Self>) -> Result<(), crate::store::StoreError> {
        let Some(w) = self.store.workshop() else {
            return Ok(());
        };
        w.heartbeat(self.config.lease()).await?;
        for d in &self.devices {
            let view = self.shown(d.view(Vec::new()));
            let row = DeviceRow {
                id: view.id.clone(),
                model: view.model.clone(),
                state: view.state.clone(),
                current_job: view.current_job,
                last_error: view.last_error.clone(),
            };
            w.publish_device(&row, &serde_json::to_value(&view).unwrap_or_default())
                .await?;
        }
        tracing::info!(daemon = %w.daemon_id(), lease_s = self.config.lease().as_secs_f64(), "joined the workshop");
        tokio::spawn(self.clone().heartbeats());
        tokio::spawn(self.clone().listen());
        tokio::spawn(self.clone().take_requests());
        Ok(())
    }

    /// Leaves the workshop after a clean stop: this daemon's devices are shown offline and its lease ends now.
    pub async fn leave_workshop(&self) {
        let Some(w) = self.store.workshop() else {
            return;
        };
        let reason = format!("daemon {} was stopped", w.daemon_id());
        for d in &self.devices {
            let mut view = self.shown(d.view(Vec::new()));
            view.state = "offline".into();
            view.current_job = None;
            view.progress = None;
            view.last_error = Some(reason.clone());
            let row = DeviceRow {
                id: view.id.clone(),
                model: view.model.clone(),
                state: view.state.clone(),
                current_job: None,
                last_error: view.last_error.clone(),
            };
            let shown = serde_json::to_value(&view).unwrap_or_default();
            if let Err(e) = w.publish_device(&row, &shown).await {
                tracing::warn!(device = %d.id, "could not show the device offline: {e}");
                continue;
            }
            let event = NewEvent {
                actor: SYSTEM.into(),
                subject: "device",
                subject_id: d.id.clone(),
                kind: "device",
                from: None,
                to: Some("offline".into()),
                message: Some(reason.clone()),
            };
            if let Err(e) = self.store.record(event).await {
                tracing::warn!(device = %d.id, "could not record the device going offline: {e}");
            }
        }
        if let Err(e) = w.heartbeat(Duration::ZERO).await {
            tracing::warn!("could not end the lease: {e}");
        }
    }

    async fn heartbeats(self: Arc<Self>) {
        let Some(w) = self.store.workshop() else {
            return;
        };
        let lease = self.config.lease();
        let mut tick = tokio::time::interval(lease / 3);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = self.shutdown.cancelled() => return,
            }
            match w.heartbeat(lease).await {
                Ok(true) => {
                    tracing::warn!("this daemon's lease had run out (the others took its devices offline); showing them again");
                    self.announce_devices().await;
                }
                Ok(false) => {}
                Err(e) => tracing::error!("could not renew this daemon's lease: {e}"),
            }
            match w.sweep_expired().await {
                Ok(events) if !events.is_empty() => self.bus.stored(),
                Ok(_) => {}
                Err(e) => tracing::error!("could not check the other daemons' leases: {e}"),
            }
        }
    }

    async fn listen(self: Arc<Self>) {
        let Some(w) = self.store.workshop() else {
            return;
        };
        let me = w.daemon_id().to_string();
        loop {
            let mut notices = match w.listen().await {
                Ok(n) => n,
                Err(e) => {
                    tracing::error!("cannot listen to the database: {e}; trying again");
                    tokio::select! {
                        _ = tokio::time::sleep(Duration::from_secs(1)) => continue,
                        _ = self.shutdown.cancelled() => return,
                    }
                }
            };
            loop {
                let notice = tokio::select! {
                    n = notices.next() => n,
                    _ = self.shutdown.cancelled() => return,
                };
                match notice {
                    Some(Notice::Event(_)) => {
                        self.bus.stored();
                        self.wake_generation();
                    }
                    Some(Notice::Request { daemon, state, .. }) => {
                        if daemon == me && state == "pending" {
                            self.remote.requests.notify_one();
                        }
                        self.remote.answers.notify_waiters();
                    }
                    Some(Notice::Progress { daemon, note }) => {
                        if daemon != me {
                            if let Ok(note) = serde_json::from_value(note) {
                                self.bus.progress(note);
                            }
                        }
                    }
                    Some(Notice::Reconnected) => {
                        self.bus.stored();
                        self.wake_generation();
                        self.remote.requests.notify_one();
                        self.remote.answers.notify_waiters();
                    }
                    None => break,
                }
            }
        }
    }

    async fn take_requests(self: Arc<Self>) {
        let Some(w) = self.store.workshop() else {
            return;
        };
        loop {
            let woken = self.remote.requests.notified();
            match w.take_requests().await {
                Ok(requests) => {
                    for r in requests {
                        tracing::info!(request = r.id, job = r.job, device = %r.device, action = %r.action, "a request from another daemon");
                        tokio::spawn(self.clone().do_request(r));
                    }
                }
                Err(e) => tracing::error!("could not take device requests: {e}"),
            }
            tokio::select! {
                _ = woken => {}
                _ = tokio::time::sleep(Duration::from_secs(2)) => {}
                _ = self.shutdown.cancelled() => return,
            }
        }
    }
}

/// Another daemon's device as it last published it; offline when that daemon stopped.
fn remote_view(d: crate::store::WorkshopDevice) -> DeviceView {
    let mut view = d
        .view
        .and_then(|v| serde_json::from_value::<DeviceView>(v).ok())
        .unwrap_or_else(|| DeviceView {
            id: d.row.id.clone(),
            model: d.row.model.clone(),
            state: d.row.state.clone(),
            current_job: d.row.current_job,
            last_error: d.row.last_error.clone(),
            max_mm: [0.0, 0.0],
            progress: None,
            tools: crate::config::ToolDefaults::for_model(&d.row.model),
            queue: Vec::new(),
            daemon: None,
        });
    view.daemon = d.daemon.clone();
    if !d.daemon_live && view.state != "offline" {
        view.state = "offline".into();
        view.current_job = None;
        view.progress = None;
        view.last_error = Some(format!(
            "its daemon {} is not running",
            d.daemon.as_deref().unwrap_or("?")
        ));
    }
    view
}

/// The answer of another daemon as this daemon's own result.
fn from_answer(answer: RequestAnswer) -> Result<Job, Error> {
    if answer.status == 200 {
        return serde_json::from_value(answer.body).map_err(|e| {
            Error::Internal(format!(
                "another daemon answered with a job that does not read: {e}"
            ))
        });
    }
    let b = &answer.body;
    let message = b["message"]
        .as_str()
        .unwrap_or("the device's daemon refused without saying why")
        .to_string();
    Err(match b["error"].as_str().unwrap_or("") {
        "bad_request" => Error::BadRequest(message),
        "forbidden" | "unauthorized" => Error::Forbidden(message),
        "not_found" => Error::NotFound(message),
        "conflict" => Error::Conflict(message),
        "invalid" => Error::Invalid {
            field: b["field"].as_str().unwrap_or("").to_string(),
            message,
        },
        "too_many_jobs" => Error::TooMany(message),
        "device_unavailable" => Error::DeviceUnavailable(message),
        _ => Error::Internal(message),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_daemons_refusal_keeps_its_status_and_field() {
        let refused = from_answer(RequestAnswer {
            status: 422,
            body: serde_json::json!({"error": "invalid", "message": "page 9 is not one", "field": "page"}),
        })
        .unwrap_err();
        assert!(matches!(&refused, Error::Invalid { field, .. } if field == "page"));
        assert_eq!(refused.status().0.as_u16(), 422);
        let offline = from_answer(RequestAnswer {
            status: 503,
            body: serde_json::json!({"error": "device_unavailable", "message": "cutting job 3"}),
        })
        .unwrap_err();
        assert_eq!(
            (offline.status().1, offline.to_string().as_str()),
            ("device_unavailable", "cutting job 3")
        );
    }
}
