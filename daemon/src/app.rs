//! The daemon's shared state and what people can ask of it: submit, cut, pause, resume, cancel, delete.
//!
//! The HTTP layer (`api`) only parses requests and calls these; every rule about who may do what and which
//! state a job must be in lives here.

use crate::bus::{Bus, ProgressNote};
use crate::config::{Config, ToolDefaults};
use crate::devices::{state_name, Device, StopAsk};
use crate::error::Error;
use crate::files::Files;
use crate::generate::{run_child, ChildAnswer, ChildError, ChildLimits, ChildMode, ChildRequest};
use crate::limits::WorkLimits;
use crate::metrics::Metrics;
use crate::model::{now, Event, Job, JobState, Person, Role, Stop, SYSTEM};
use crate::store::{
    CutAsk, DeviceRow, JobUpdate, NewEvent, NewJob, PatternRef, Store, StoreError,
    STOPPED_DURING_GENERATION,
};
use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_drivers::{CutControl, CutError, CutJob, DeviceState, Progress, ToolSettings};
use serde::Deserialize;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::{Notify, Semaphore};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

/// Everything the request handlers and workers share.
pub struct App {
    /// The configuration in force.
    pub config: Config,
    /// The store.
    pub store: Arc<dyn Store>,
    /// Uploads and patterns.
    pub files: Files,
    /// Live news.
    pub bus: Bus,
    /// The devices, in configuration order.
    pub devices: Vec<Arc<Device>>,
    /// Measurements.
    pub metrics: Metrics,
    /// Cancelled when the daemon is stopping.
    pub shutdown: CancellationToken,
    wake_generation: Notify,
    cuts: TaskTracker,
    /// Generation tasks, waited for at shutdown (their processes are killed).
    pub(crate) generations: TaskTracker,
    /// Mesh checks running at once.
    checks: Semaphore,
    /// PNG renders running at once.
    pub(crate) renders: Semaphore,
    /// Held while a file is stored and the job naming it is recorded, and while an unused file is removed: a file
    /// is never removed between the two.
    pub(crate) file_gate: Arc<tokio::sync::Mutex<()>>,
    /// Wake-ups of the multi-daemon tasks (see `workshop`).
    pub(crate) remote: crate::workshop::Remote,
}

/// What an operator sends to start a cut.
#[derive(Debug, Clone, Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CutRequest {
    /// The device id.
    pub device: String,
    /// Confirms that the sheet is loaded; must be `true`.
    #[serde(default)]
    pub material_loaded: bool,
    /// The page to cut (0-based); the next uncut page when absent.
    #[serde(default)]
    pub page: Option<i64>,
    /// Tool settings that replace the device's defaults for this cut.
    #[serde(default)]
    pub overrides: Overrides,
}

/// What a cancel asks (the body of `POST /api/v1/jobs/{id}/cancel`, optional): the whole job or only its running
/// sheet, and why.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CancelRequest {
    /// Why, in plain words: shown on the job's page and kept in its history.
    #[serde(default)]
    pub reason: Option<String>,
    /// Stop only the sheet being cut: the job becomes `interrupted` (the sheet partly cut) and can be cut again;
    /// only for a job that is cutting.
    #[serde(default)]
    pub only_sheet: bool,
}

impl CancelRequest {
    /// The reason, trimmed, without control characters, at most 500 characters; `None` when empty.
    pub fn clean_reason(&self) -> Option<String> {
        let text: String = self
            .reason
            .as_deref()
            .unwrap_or("")
            .chars()
            .map(|c| if c.is_control() { ' ' } else { c })
            .take(500)
            .collect();
        let text = text.trim();
        (!text.is_empty()).then(|| text.to_string())
    }
}

/// Per-kind tool settings for one cut.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Overrides {
    /// Draw paths.
    #[schema(value_type = Option<Object>)]
    pub draw: Option<ToolSettings>,
    /// Score paths.
    #[schema(value_type = Option<Object>)]
    pub score: Option<ToolSettings>,
    /// Cut paths.
    #[schema(value_type = Option<Object>)]
    pub cut: Option<ToolSettings>,
}

impl App {
    /// The shared state.
    pub fn new(
        config: Config,
        store: Arc<dyn Store>,
        files: Files,
        devices: Vec<Arc<Device>>,
    ) -> App {
        crate::limits::set_message_bytes(config.limits.max_message_bytes);
        let checks = Semaphore::new(config.limits.generation_workers.max(1) + 1);
        let renders = Semaphore::new(config.limits.max_renders.max(1));
        App {
            config,
            store,
            files,
            bus: Bus::default(),
            devices,
            metrics: Metrics::default(),
            shutdown: CancellationToken::new(),
            wake_generation: Notify::new(),
            cuts: TaskTracker::new(),
            generations: TaskTracker::new(),
            checks,
            renders,
            file_gate: Arc::new(tokio::sync::Mutex::new(())),
            remote: crate::workshop::Remote::default(),
        }
    }

    /// Wakes a generation worker (a job may have been queued, here or by another daemon).
    pub(crate) fn wake_generation(&self) {
        self.wake_generation.notify_one();
    }

    /// A device by id.
    pub fn device(&self, id: &str) -> Result<&Arc<Device>, Error> {
        self.devices.iter().find(|d| d.id == id).ok_or_else(|| {
            let ids: Vec<&str> = self.devices.iter().map(|d| d.id.as_str()).collect();
            Error::NotFound(format!(
                "there is no device {id:?}; the devices are: {}",
                ids.join(", ")
            ))
        })
    }

    /// A job by id.
    pub async fn job(&self, id: i64) -> Result<Job, Error> {
        self.store
            .job(id)
            .await?
            .ok_or_else(|| Error::NotFound(format!("there is no job {id}")))
    }

    fn stored(&self) {
        self.bus.stored();
    }

    /// Stores a new job and wakes the generation workers.
    pub async fn submit(&self, job: NewJob) -> Result<Job, Error> {
        let (job, _) = self.store.insert_job(job).await?;
        self.stored();
        if job.state == JobState::Queued {
            self.wake_generation.notify_one();
        }
        Ok(job)
    }

    /// Stores an uploaded mesh (by content hash, shared with the other daemons of a workshop) and queues a job
    /// to make its pattern. The API and the dashboard both submit through here.
    pub async fn submit_mesh(
        &self,
        person: &Person,
        file: String,
        bytes: Vec<u8>,
        settings: &foldmold_core::settings::Settings,
    ) -> Result<Job, Error> {
        let size = bytes.len() as i64;
        // Bounded before anything is stored or queued: corners per face, faces after subdivision.
        self.check_mesh(&file, &bytes, settings).await?;
        self.check_storage(
            person,
            &crate::files::sha256_hex(&bytes),
            bytes.len() as u64,
        )
        .await?;
        let gate = self.file_gate.lock().await;
        let files = self.files.clone();
        let (sha, bytes) =
            tokio::task::spawn_blocking(move || files.put_upload(&bytes).map(|sha| (sha, bytes)))
                .await
                .map_err(|e| Error::Internal(e.to_string()))??;
        self.share(&sha, &bytes).await?;
        let settings =
            serde_json::to_value(settings).map_err(|e| Error::Internal(e.to_string()))?;
        let submitted = self
            .submit(NewJob {
                state: JobState::Queued,
                owner: person.name.clone(),
                mesh: Some(crate::model::MeshRef {
                    file,
                    sha256: sha.clone(),
                    bytes: size,
                }),
                settings,
                pattern: None,
                // Checked again as the job is stored: the early check before the upload cannot see
                // submissions running at the same time.
                open_limit: Some(self.config.limits.queued_jobs_of(&person.name)),
            })
            .await;
        if submitted.is_err() {
            self.forget_unused(&[sha]).await;
        }
        drop(gate);
        submitted
    }

    /// Checks that what `person`'s jobs keep stored (uploads and patterns, each file once), with a new file of
    /// `adding` bytes (`sha256`, not counted when they already have it), stays within their storage quota.
    pub async fn check_storage(
        &self,
        person: &Person,
        sha256: &str,
        adding: u64,
    ) -> Result<(), Error> {
        let (stored, files) = self.stored_by(&person.name).await?;
        let adding = if files.contains(sha256) { 0 } else { adding };
        let quota = self.config.limits.stored_bytes_of(&person.name);
        if stored.saturating_add(adding) > quota {
            return Err(Error::TooLarge(format!(
                "{}'s jobs keep {:.1} MiB of meshes and patterns; with this {:.1} MiB that is over the quota of \
                 {} MiB (limits.max_stored_mib): delete jobs you no longer need",
                person.name,
                stored as f64 / 1048576.0,
                adding as f64 / 1048576.0,
                quota >> 20
            )));
        }
        Ok(())
    }

    /// The bytes `owner`'s jobs keep stored (each upload and pattern once) and those files' hashes.
    pub async fn stored_by(
        &self,
        owner: &str,
    ) -> Result<(u64, std::collections::BTreeSet<String>), Error> {
        let mut seen = std::collections::BTreeSet::new();
        let mut total = 0u64;
        let mut offset = 0;
        loop {
            let filter = crate::store::JobFilter {
                states: Vec::new(),
                owner: Some(owner.to_string()),
                device: None,
                limit: 500,
                offset,
            };
            let (jobs, all) = self.store.jobs(&filter).await?;
            for job in &jobs {
                if let Some(m) = &job.mesh {
                    if seen.insert(m.sha256.clone()) {
                        total = total.saturating_add(m.bytes.max(0) as u64);
                    }
                }
                if let Some(p) = &job.pattern_sha256 {
                    if seen.insert(p.clone()) {
                        total = total.saturating_add(self.files.pattern_len(p));
                    }
                }
            }
            offset += jobs.len() as i64;
            if jobs.is_empty() || offset >= all {
                break;
            }
        }
        Ok((total, seen))
    }

    /// Removes the files of `shas` no job names any more (uploads, patterns and their renders). The caller
    /// holds the file gate.
    pub(crate) async fn forget_unused(&self, shas: &[String]) {
        for sha in shas {
            match self.store.file_in_use(sha).await {
                Ok(false) => {
                    let files = self.files.clone();
                    let sha = sha.clone();
                    let removed = tokio::task::spawn_blocking(move || {
                        files.remove_upload(&sha)?;
                        files.remove_pattern(&sha)
                    })
                    .await;
                    if !matches!(removed, Ok(Ok(()))) {
                        tracing::warn!("could not remove an unused file: {removed:?}");
                    }
                }
                Ok(true) => {}
                Err(e) => tracing::warn!("could not tell whether a file is still used: {e}"),
            }
        }
    }

    /// Checks the person's queued-jobs limit.
    pub async fn check_job_limit(&self, person: &Person) -> Result<(), Error> {
        let open = self.store.open_jobs_of(&person.name).await?;
        let limit = self.config.limits.queued_jobs_of(&person.name);
        if open >= i64::from(limit) {
            return Err(Error::TooMany(format!(
                "{} has {open} jobs queued or ready, the limit is {limit}: wait for some to be cut or cancel some",
                person.name
            )));
        }
        let failed = self.store.failed_jobs_of(&person.name).await?;
        let most = self.config.limits.max_failed_jobs;
        if failed >= i64::from(most) {
            return Err(Error::TooMany(format!(
                "{} has {failed} failed jobs kept, the limit is {most} (limits.max_failed_jobs): read why they \
                 failed, then delete them (DELETE /api/v1/jobs/ID or the job's page)",
                person.name
            )));
        }
        Ok(())
    }

    /// A device as the API shows it, with its queue (and, with a shared store, this daemon's id).
    pub async fn device_view(&self, device: &Device) -> Result<crate::devices::DeviceView, Error> {
        let queue = self.store.device_queue(&device.id).await?;
        Ok(self.shown(device.view(queue.into_iter().map(|q| q.job).collect())))
    }

    pub(crate) async fn device_event(&self, device: &Device, actor: &str, message: Option<String>) {
        let view = device.view(Vec::new());
        let row = DeviceRow {
            id: view.id.clone(),
            model: view.model.clone(),
            state: view.state.clone(),
            current_job: view.current_job,
            last_error: view.last_error.clone(),
        };
        let saved = match self.store.workshop() {
            // Shared: the whole view goes to the store too, so the other daemons can show this device.
            Some(w) => {
                let shown = serde_json::to_value(self.shown(view.clone())).unwrap_or_default();
                w.publish_device(&row, &shown).await
            }
            None => self.store.save_device(&row).await,
        };
        if let Err(e) = saved {
            tracing::error!(device = %device.id, "could not save the device state: {e}");
        }
        let event = NewEvent {
            actor: actor.to_string(),
            subject: "device",
            subject_id: device.id.clone(),
            kind: "device",
            from: None,
            to: Some(view.state),
            message,
        };
        match self.store.record(event).await {
            Ok(_) => self.stored(),
            Err(e) => tracing::error!(device = %device.id, "could not record a device event: {e}"),
        }
    }

    /// Records every device's state at start.
    pub async fn announce_devices(&self) {
        for d in &self.devices {
            let msg = d.status().last_error.clone();
            self.device_event(d, SYSTEM, msg).await;
        }
    }

    async fn transition(
        &self,
        id: i64,
        from: &[JobState],
        to: JobState,
        actor: &str,
        message: Option<String>,
        update: JobUpdate,
    ) -> Result<Job, StoreError> {
        // Stored, listed and sent with every event: never more than an excerpt of what it quotes.
        let message = message.map(|m| crate::limits::excerpt(&m));
        let mut update = update;
        if let Some(Some(error)) = &update.error {
            update.error = Some(Some(crate::limits::excerpt(error)));
        }
        let (job, _) = self
            .store
            .transition(id, from, to, actor, message, update)
            .await?;
        self.stored();
        Ok(job)
    }

    /// Asks for a cut of a ready (or interrupted) job on a device. The cut starts now when the device is free,
    /// the job is first in the device's queue (or the queue is empty) and the operator confirms the sheet is
    /// loaded; otherwise the job waits in the device's queue, in order, and an operator starts it when its turn
    /// comes. The answer is the job: `cutting`, or `ready`/`interrupted` with its `queue` place.
    pub async fn start_cut(
        self: &Arc<Self>,
        person: &Person,
        id: i64,
        req: CutRequest,
    ) -> Result<Job, Error> {
        require(person, Role::Operator, "start a cut")?;
        check_overrides(&req.overrides)?;
        let job = self.job(id).await?;
        if !matches!(job.state, JobState::Ready | JobState::Interrupted) {
            return Err(Error::Conflict(format!(
                "job {id} is {}; only a ready or interrupted job can be cut",
                job.state
            )));
        }
        let device = match self.device(&req.device) {
            Ok(d) => d.clone(),
            // Another daemon's device: it does the cut (it checks everything again).
            Err(missing) => {
                let body =
                    serde_json::to_value(&req).map_err(|e| Error::Internal(e.to_string()))?;
                return self
                    .forward(person, id, &req.device, "cut", body, missing)
                    .await;
            }
        };
        let pages = job.pages.unwrap_or(0);
        if let Some(page) = req.page {
            if page < 0 || page >= pages {
                return Err(Error::invalid(
                    "page",
                    format!("job {id} has pages 0 to {}; {page} is not one", pages - 1),
                ));
            }
        }
        let _turn = device.turn.lock().await;
        {
            let status = device.status();
            if matches!(status.state, DeviceState::Offline | DeviceState::Error) {
                return Err(Error::DeviceUnavailable(format!(
                    "device {} is {}: {}; fix it, then an operator resets it (POST /api/v1/devices/{}/reset)",
                    device.id,
                    state_name(status.state),
                    status.last_error.clone().unwrap_or_default(),
                    device.id
                )));
            }
        }
        let queue = self.store.device_queue(&device.id).await?;
        let first = queue.first();
        let free = device.state() == DeviceState::Idle;
        if free && first.is_none_or(|q| q.job == id) {
            if !req.material_loaded {
                return Err(Error::invalid(
                    "material_loaded",
                    format!(
                        "job {id} is next on {}: load its sheet on the device, then confirm it with \
                         \"material_loaded\": true",
                        device.id
                    ),
                ));
            }
            // What was asked when the job was queued, unless this request says otherwise.
            let asked = first.filter(|q| q.job == id);
            let page = req
                .page
                .or(asked.and_then(|q| q.page))
                .unwrap_or(job.pages_cut.min(pages.saturating_sub(1)));
            let stored: Overrides = asked
                .and_then(|q| serde_json::from_value(q.overrides.clone()).ok())
                .unwrap_or_default();
            let overrides = Overrides {
                draw: req.overrides.draw.or(stored.draw),
                score: req.overrides.score.or(stored.score),
                cut: req.overrides.cut.or(stored.cut),
            };
            return self
                .begin_cut(person, &job, device.clone(), page, &overrides)
                .await;
        }
        let ask = CutAsk {
            job: id,
            device: device.id.clone(),
            page: req.page,
            overrides: overrides_json(&req.overrides),
            actor: person.name.clone(),
            front: false,
        };
        self.store.enqueue_cut(ask).await?;
        self.stored();
        self.job(id).await
    }

    /// Takes a job out of its device's queue (operator); it stays `ready` or `interrupted`.
    pub async fn unqueue(&self, person: &Person, id: i64) -> Result<Job, Error> {
        require(person, Role::Operator, "take a job out of a cut queue")?;
        let job = self.job(id).await?;
        if self.store.dequeue_cut(id, &person.name).await?.is_none() {
            return Err(Error::Conflict(format!(
                "job {id} is not waiting for a device (it is {})",
                job.state
            )));
        }
        self.stored();
        self.job(id).await
    }

    /// Starts cutting `page` of `job` on a free device (the caller holds the device's turn).
    async fn begin_cut(
        self: &Arc<Self>,
        person: &Person,
        job: &Job,
        device: Arc<Device>,
        page: i64,
        overrides: &Overrides,
    ) -> Result<Job, Error> {
        let id = job.id;
        let pages = job.pages.unwrap_or(0);
        if page < 0 || page >= pages {
            return Err(Error::invalid(
                "page",
                format!("job {id} has pages 0 to {}; {page} is not one", pages - 1),
            ));
        }
        let sha = job
            .pattern_sha256
            .clone()
            .ok_or_else(|| Error::Conflict(format!("job {id} has no pattern")))?;
        let tools = merge_tools(&device.tools, overrides);

        let control = CutControl::new();
        {
            let mut status = device.status();
            if status.state != DeviceState::Idle {
                return Err(Error::Conflict(format!(
                    "device {} is {}; ask again when it is idle",
                    device.id,
                    state_name(status.state)
                )));
            }
            status.state = DeviceState::Cutting;
            status.current_job = Some(id);
            status.control = Some(control.clone());
            status.progress = Some(0.0);
            status.cancel_by = None;
        }
        let update = JobUpdate {
            device: Some(Some(device.id.clone())),
            error: Some(None),
            paused: Some(false),
            cut_started_at: Some(now()),
            stop: Some(None),
            ..JobUpdate::default()
        };
        let message = Some(format!("page {} of {pages} on {}", page + 1, device.id));
        let job = match self
            .transition(
                id,
                &[JobState::Ready, JobState::Interrupted],
                JobState::Cutting,
                &person.name,
                message,
                update,
            )
            .await
        {
            Ok(job) => job,
            Err(e) => {
                release(&device, None);
                return Err(e.into());
            }
        };
        self.device_event(&device, &person.name, Some(format!("cutting job {id}")))
            .await;
        let app = self.clone();
        self.cuts.spawn(async move {
            app.run_cut(
                device,
                JobPage {
                    job: id,
                    page,
                    pages,
                    pages_cut: job.pages_cut,
                },
                (sha, tools),
                control,
            )
            .await
        });
        Ok(job)
    }

    async fn run_cut(
        self: Arc<Self>,
        device: Arc<Device>,
        at: JobPage,
        (sha, tools): (String, ToolDefaults),
        control: CutControl,
    ) {
        let started = Instant::now();
        // Planned here, off the request and off every lock: a cancel or a stop ends the wait at once.
        let outcome = match self.plan_cut(&sha, at.page, &control).await {
            Ok(plan) => {
                let job = CutJob {
                    plan,
                    draw: tools.draw,
                    score: tools.score,
                    cut: tools.cut,
                };
                self.drive_cut(&device, at, job, &control).await
            }
            Err(e) => Ok(Err(e)),
        };
        self.end_cut(device, at, outcome, started).await
    }

    /// Reads, checks and plans a page of a stored pattern on a thread of its own (the plan's cost grows faster
    /// than its paths); `Cancelled` as soon as the cut is cancelled or the daemon stops, leaving the thread to
    /// finish on its own (its work is bounded by the pattern limits).
    async fn plan_cut(&self, sha: &str, page: i64, control: &CutControl) -> Result<Plan, CutError> {
        let text = self
            .pattern_text(sha)
            .await
            .map_err(|e| CutError::NotReady(format!("the pattern could not be read: {e}")))?;
        let limits = WorkLimits::from(&self.config.limits);
        let (tx, mut rx) = tokio::sync::oneshot::channel();
        std::thread::Builder::new()
            .name("foldmold-plan".into())
            .spawn(move || {
                let planned = std::panic::catch_unwind(move || {
                    let pattern = Pattern::from_json(&text)
                        .map_err(|e| format!("the stored pattern is unreadable: {e}"))?;
                    drop(text);
                    crate::limits::check_pattern(&pattern, &limits).map_err(|r| r.message)?;
                    Ok::<_, String>(Plan::build(
                        &pattern,
                        page as usize,
                        &PlanOptions::default(),
                    ))
                });
                let _ = tx.send(planned);
            })
            .map_err(|e| CutError::NotReady(format!("could not start planning: {e}")))?;
        loop {
            tokio::select! {
                planned = &mut rx => {
                    return match planned {
                        Ok(Ok(Ok(plan))) => Ok(plan),
                        Ok(Ok(Err(message))) => Err(CutError::NotReady(message)),
                        Ok(Err(_)) | Err(_) => Err(CutError::NotReady(
                            "planning the cut crashed (a bug in FoldMold, please report it)".into(),
                        )),
                    };
                }
                _ = tokio::time::sleep(Duration::from_millis(50)) => {
                    if control.is_cancelled() || self.shutdown.is_cancelled() {
                        return Err(CutError::Cancelled);
                    }
                }
            }
        }
    }

    /// Runs a planned cut on the device, passing its progress on.
    async fn drive_cut(
        self: &Arc<Self>,
        device: &Arc<Device>,
        at: JobPage,
        job: CutJob,
        control: &CutControl,
    ) -> Result<Result<foldmold_drivers::CutReport, CutError>, tokio::task::JoinError> {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<Progress>();
        let cutter = device.cutter.clone();
        let ctl = control.clone();
        let handle = tokio::task::spawn_blocking(move || {
            let mut guard = cutter.lock().unwrap_or_else(|p| p.into_inner());
            let Some(c) = guard.as_mut() else {
                return Err(CutError::NotReady("the device is not open".into()));
            };
            let mut send = |p: &Progress| {
                let _ = tx.send(p.clone());
            };
            c.run(&job, &ctl, &mut send)
        });
        let mut last_saved: Option<Instant> = None;
        // The sheets still to cut after this one: every uncut sheet but this.
        let after_this =
            (at.pages - at.pages_cut - i64::from(at.page >= at.pages_cut)).max(0) as f64;
        let sheet_started = Instant::now();
        while let Some(p) = rx.recv().await {
            let fraction = p.fraction.clamp(0.0, 1.0);
            let overall = (at.page as f64 + fraction) / at.pages.max(1) as f64;
            let paused = control.is_paused();
            device.status().progress = Some(fraction);
            let sheet_left = p.seconds_left.max(0.0);
            let sheet_total = sheet_started.elapsed().as_secs_f64() + sheet_left;
            let note = ProgressNote {
                job: at.job,
                device: Some(device.id.clone()),
                progress: overall,
                paused,
                seconds_left: Some(p.seconds_left),
                sheet: Some(at.page + 1),
                sheets: Some(at.pages),
                sheet_progress: Some(fraction),
                job_seconds_left: Some(sheet_left + after_this * sheet_total),
            };
            self.bus.progress(note.clone());
            if last_saved.is_none_or(|t| t.elapsed() >= Duration::from_millis(500)) {
                last_saved = Some(Instant::now());
                // Under the device's turn, as a pause or resume writes it, so a late progress write never
                // undoes their `paused`.
                let turn = device.turn.lock().await;
                let paused = control.is_paused();
                let saved = self.store.set_progress(at.job, overall, paused).await;
                drop(turn);
                if let Err(e) = saved {
                    tracing::warn!(job = at.job, "could not save progress: {e}");
                }
                // The other daemons' dashboards get it at the same pace.
                self.share_progress(&note).await;
            }
        }
        handle.await
    }

    /// Records the end of a cut (or of its planning) and frees the device.
    async fn end_cut(
        self: Arc<Self>,
        device: Arc<Device>,
        at: JobPage,
        outcome: Result<Result<foldmold_drivers::CutReport, CutError>, tokio::task::JoinError>,
        started: Instant,
    ) {
        let seconds = started.elapsed().as_secs_f64();
        let cancel_by = device.status().cancel_by.clone();
        // The link failed or the driver crashed: the cutter must be opened again before it is used.
        let link_lost = matches!(outcome, Ok(Err(CutError::Link(_))) | Err(_));
        let (to, update, message, device_error) = match outcome {
            Ok(Ok(report)) => {
                self.metrics.cut(seconds);
                let pages_cut = at.pages_cut.max(at.page + 1).min(at.pages);
                let finished = pages_cut >= at.pages;
                let update = JobUpdate {
                    pages_cut: Some(pages_cut),
                    progress: Some(pages_cut as f64 / at.pages.max(1) as f64),
                    paused: Some(false),
                    add_cut_s: Some(seconds),
                    finished_at: finished.then(now),
                    ..JobUpdate::default()
                };
                let msg = format!(
                    "page {} of {} cut: {} strokes, {} bytes",
                    at.page + 1,
                    at.pages,
                    report.strokes,
                    report.bytes_sent
                );
                let to = if finished {
                    JobState::Done
                } else {
                    JobState::Ready
                };
                (to, update, msg, None)
            }
            Ok(Err(CutError::Cancelled)) if self.shutdown.is_cancelled() => {
                let msg = "the daemon was stopped during the cut; the cutter was stopped safely. Check the material, \
                           then cut again or cancel"
                    .to_string();
                let update = JobUpdate {
                    error: Some(Some(msg.clone())),
                    paused: Some(false),
                    add_cut_s: Some(seconds),
                    ..JobUpdate::default()
                };
                (JobState::Interrupted, update, msg, None)
            }
            Ok(Err(CutError::Cancelled)) => {
                let ask = cancel_by.clone().unwrap_or(StopAsk {
                    by: SYSTEM.into(),
                    reason: None,
                    only_sheet: false,
                });
                let because = ask
                    .reason
                    .as_deref()
                    .map(|r| format!(" ({r})"))
                    .unwrap_or_default();
                let stop = Some(Some(Stop {
                    by: ask.by.clone(),
                    reason: ask.reason.clone(),
                    at: now(),
                    scope: if ask.only_sheet { "sheet" } else { "job" }.into(),
                }));
                if ask.only_sheet {
                    let msg = format!(
                        "sheet {} of {} was stopped by {}{because}; it is partly cut. Take it off the device, load a \
                         fresh sheet and cut sheet {} again, or cancel the job",
                        at.page + 1,
                        at.pages,
                        ask.by,
                        at.page + 1
                    );
                    let update = JobUpdate {
                        error: Some(Some(msg.clone())),
                        paused: Some(false),
                        add_cut_s: Some(seconds),
                        stop,
                        ..JobUpdate::default()
                    };
                    (JobState::Interrupted, update, msg, None)
                } else {
                    let update = JobUpdate {
                        paused: Some(false),
                        add_cut_s: Some(seconds),
                        finished_at: Some(now()),
                        stop,
                        ..JobUpdate::default()
                    };
                    (
                        JobState::Cancelled,
                        update,
                        format!(
                            "the job was cancelled by {}{because}; the cutter was left safe",
                            ask.by
                        ),
                        None,
                    )
                }
            }
            Ok(Err(e @ (CutError::Setting(_) | CutError::NotReady(_) | CutError::TooLarge(_)))) => {
                let msg = format!("the cut did not start, nothing was sent: {e}");
                let update = JobUpdate {
                    error: Some(Some(msg.clone())),
                    paused: Some(false),
                    ..JobUpdate::default()
                };
                (JobState::Ready, update, msg, None)
            }
            Ok(Err(e)) => {
                let msg = format!("the cut stopped: {e}. Check the device and the material, then cut again or cancel");
                let update = JobUpdate {
                    error: Some(Some(msg.clone())),
                    paused: Some(false),
                    add_cut_s: Some(seconds),
                    ..JobUpdate::default()
                };
                (JobState::Interrupted, update, msg, Some(e.to_string()))
            }
            Err(join) => {
                let msg = format!(
                    "the driver crashed during the cut ({join}); check the device and the material"
                );
                let update = JobUpdate {
                    error: Some(Some(msg.clone())),
                    paused: Some(false),
                    ..JobUpdate::default()
                };
                (JobState::Interrupted, update, msg, Some(join.to_string()))
            }
        };
        let actor =
            if cancel_by.is_some() && matches!(to, JobState::Cancelled | JobState::Interrupted) {
                cancel_by.map(|c| c.by).unwrap_or_else(|| SYSTEM.into())
            } else {
                SYSTEM.into()
            };
        let mut update = update;
        if matches!(to, JobState::Ready | JobState::Interrupted) {
            // The job's next sheet (or the decision about the interrupted one) comes before other jobs.
            update.queue_first = Some(device.id.clone());
        }
        // The device is free before the job's end is recorded (so whoever sees the job end sees the device free),
        // and nobody can start a cut on it until both are done.
        let turn = device.turn.lock().await;
        if link_lost && device.config.is_some() {
            // The port behind the cutter is dead (unplugged, closed, not reading): close it, so that a reset
            // opens the port again rather than showing a dead link idle. Done before the device is released,
            // so a reset never sees the error with the dead cutter still in place.
            *device.cutter.lock().unwrap_or_else(|p| p.into_inner()) = None;
        }
        release(&device, device_error.clone());
        if let Err(e) = self
            .transition(
                at.job,
                &[JobState::Cutting],
                to,
                &actor,
                Some(message),
                update,
            )
            .await
        {
            tracing::error!(job = at.job, "could not record the end of the cut: {e}");
        }
        drop(turn);
        let mut note = device_error
            .map(|e| format!("error: {e}"))
            .unwrap_or_else(|| format!("finished job {}", at.job));
        match self.store.device_queue(&device.id).await {
            Ok(queue) => {
                if let Some(next) = queue.first() {
                    note.push_str(&format!(
                        "; next: job {} (load its sheet, then start it)",
                        next.job
                    ));
                }
            }
            Err(e) => tracing::warn!(device = %device.id, "could not read the queue: {e}"),
        }
        self.device_event(&device, SYSTEM, Some(note)).await;
    }

    fn cutting_device(&self, job: &Job) -> Result<Arc<Device>, Error> {
        if job.state != JobState::Cutting {
            return Err(Error::Conflict(format!(
                "job {} is {}, not cutting",
                job.id, job.state
            )));
        }
        self.devices
            .iter()
            .find(|d| d.status().current_job == Some(job.id))
            .cloned()
            .ok_or_else(|| {
                Error::Conflict(format!(
                    "job {} is not on any device of this daemon",
                    job.id
                ))
            })
    }

    /// Pauses (`pause = true`) or resumes a running cut.
    pub async fn pause(&self, person: &Person, id: i64, pause: bool) -> Result<Job, Error> {
        require(
            person,
            Role::Operator,
            if pause { "pause a cut" } else { "resume a cut" },
        )?;
        let job = self.job(id).await?;
        let device = match self.cutting_device(&job) {
            Ok(d) => d,
            Err(e) => {
                let action = if pause { "pause" } else { "resume" };
                return self
                    .forward_running(person, &job, action, serde_json::json!({}), e)
                    .await;
            }
        };
        let turn = device.turn.lock().await;
        {
            let mut status = device.status();
            let Some(control) = status.control.clone() else {
                return Err(Error::Conflict(format!(
                    "job {id} is not running on {}",
                    device.id
                )));
            };
            match (pause, status.state) {
                (true, DeviceState::Cutting) => {
                    control.pause();
                    status.state = DeviceState::Paused;
                }
                (false, DeviceState::Paused) => {
                    control.resume();
                    status.state = DeviceState::Cutting;
                }
                (true, _) => return Err(Error::Conflict(format!("job {id} is already paused"))),
                (false, _) => return Err(Error::Conflict(format!("job {id} is not paused"))),
            }
        }
        self.store.set_progress(id, job.progress, pause).await?;
        drop(turn);
        let kind = if pause { "paused" } else { "resumed" };
        self.store
            .record(NewEvent {
                actor: person.name.clone(),
                subject: "job",
                subject_id: id.to_string(),
                kind,
                from: None,
                to: None,
                message: Some(format!("{kind} on {}", device.id)),
            })
            .await?;
        self.stored();
        self.device_event(&device, &person.name, Some(format!("{kind} job {id}")))
            .await;
        self.job(id).await
    }

    /// Cancels a job: before cutting by its owner or an operator, a running cut by an operator.
    pub async fn cancel(&self, person: &Person, id: i64) -> Result<Job, Error> {
        self.stop(person, id, &CancelRequest::default()).await
    }

    /// Cancels a job, or with `only_sheet` stops only its running sheet (the job becomes `interrupted`), recording
    /// who and why.
    pub async fn stop(&self, person: &Person, id: i64, req: &CancelRequest) -> Result<Job, Error> {
        let job = self.job(id).await?;
        let reason = req.clean_reason();
        let because = reason
            .as_deref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default();
        if job.state == JobState::Cutting {
            let what = if req.only_sheet {
                "stop a running sheet"
            } else {
                "cancel a running cut"
            };
            require(person, Role::Operator, what)?;
            let device = match self.cutting_device(&job) {
                Ok(d) => d,
                Err(e) => {
                    let body =
                        serde_json::to_value(req).map_err(|e| Error::Internal(e.to_string()))?;
                    return self.forward_running(person, &job, "cancel", body, e).await;
                }
            };
            {
                let mut status = device.status();
                status.cancel_by = Some(StopAsk {
                    by: person.name.clone(),
                    reason: reason.clone(),
                    only_sheet: req.only_sheet,
                });
                if let Some(c) = &status.control {
                    c.cancel();
                }
            }
            let message = if req.only_sheet {
                format!("stopping this sheet on {}{because}", device.id)
            } else {
                format!(
                    "stopping the cut on {} to cancel the job{because}",
                    device.id
                )
            };
            self.store
                .record(NewEvent {
                    actor: person.name.clone(),
                    subject: "job",
                    subject_id: id.to_string(),
                    kind: "cancel_requested",
                    from: None,
                    to: None,
                    message: Some(message),
                })
                .await?;
            self.stored();
            return self.job(id).await;
        }
        if req.only_sheet {
            return Err(Error::Conflict(format!(
                "job {id} is {}, not cutting: there is no running sheet to stop",
                job.state
            )));
        }
        if job.owner != person.name {
            require(person, Role::Operator, "cancel someone else's job")?;
        }
        let from = [
            JobState::Queued,
            JobState::Generating,
            JobState::Ready,
            JobState::Interrupted,
        ];
        if !from.contains(&job.state) {
            return Err(Error::Conflict(format!(
                "job {id} is {}; it cannot be cancelled",
                job.state
            )));
        }
        let update = JobUpdate {
            finished_at: Some(now()),
            stop: Some(Some(Stop {
                by: person.name.clone(),
                reason: reason.clone(),
                at: now(),
                scope: "job".into(),
            })),
            ..JobUpdate::default()
        };
        let message = reason.map(|r| format!("cancelled: {r}"));
        Ok(self
            .transition(
                id,
                &from,
                JobState::Cancelled,
                &person.name,
                message,
                update,
            )
            .await?)
    }

    /// Deletes a job (owner or operator; not while cutting).
    pub async fn delete(&self, person: &Person, id: i64) -> Result<Event, Error> {
        let job = self.job(id).await?;
        if job.owner != person.name {
            require(person, Role::Operator, "delete someone else's job")?;
        }
        if job.state == JobState::Cutting {
            return Err(Error::Conflict(format!(
                "job {id} is cutting; cancel the cut first"
            )));
        }
        let gate = self.file_gate.lock().await;
        let event = self.store.delete_job(id, &person.name).await?;
        let shas: Vec<String> = job
            .mesh
            .iter()
            .map(|m| m.sha256.clone())
            .chain(job.pattern_sha256.clone())
            .collect();
        // Its upload and pattern go with it, unless another job has the same content.
        self.forget_unused(&shas).await;
        drop(gate);
        self.stored();
        Ok(event)
    }

    /// Clears a device's error, reopening it when it was offline or its link failed (operator). A configured
    /// device that cannot be opened is shown `offline` with the reason.
    pub async fn reset_device(
        &self,
        person: &Person,
        id: &str,
    ) -> Result<crate::devices::DeviceView, Error> {
        require(person, Role::Operator, "reset a device")?;
        let device = match self.device(id) {
            Ok(d) => d.clone(),
            Err(missing) => return Err(self.driven_elsewhere(id, missing).await),
        };
        let state = device.state();
        if matches!(state, DeviceState::Cutting | DeviceState::Paused) {
            return Err(Error::Conflict(format!(
                "device {id} is cutting; cancel the cut first"
            )));
        }
        let has_cutter = device.cutter.lock().map(|c| c.is_some()).unwrap_or(false);
        let mut message = "reset".to_string();
        if !has_cutter {
            if let Some(config) = device.config.clone() {
                let opened = tokio::task::spawn_blocking(move || crate::devices::open(&config))
                    .await
                    .map_err(|e| Error::Internal(e.to_string()))?;
                match opened {
                    Ok(cutter) => {
                        if let Ok(mut info) = device.info.lock() {
                            *info = cutter.info();
                        }
                        *device.cutter.lock().unwrap_or_else(|p| p.into_inner()) = Some(cutter);
                    }
                    Err(reason) => {
                        let reason = format!(
                            "{reason}. Check that the device is plugged in and switched on, then reset it again"
                        );
                        let mut status = device.status();
                        status.state = DeviceState::Offline;
                        status.last_error = Some(reason.clone());
                        message = format!("still offline: {reason}");
                    }
                }
            }
        }
        let has_cutter = device.cutter.lock().map(|c| c.is_some()).unwrap_or(false);
        if has_cutter {
            let mut status = device.status();
            status.state = DeviceState::Idle;
            status.last_error = None;
        }
        self.device_event(&device, &person.name, Some(message))
            .await;
        self.device_view(&device).await
    }

    /// Runs generation workers until shutdown: at most `limits.generation_workers` at once, each within the time
    /// limit, on blocking threads.
    pub async fn generation_loop(self: Arc<Self>) {
        let permits = Arc::new(Semaphore::new(self.config.limits.generation_workers.max(1)));
        loop {
            let permit = tokio::select! {
                p = permits.clone().acquire_owned() => match p { Ok(p) => p, Err(_) => return },
                _ = self.shutdown.cancelled() => return,
            };
            match self.store.claim_queued().await {
                Ok(Some((job, _))) => {
                    self.stored();
                    let app = self.clone();
                    self.generations
                        .spawn(async move { app.generate_one(job, permit).await });
                }
                Ok(None) => {
                    drop(permit);
                    tokio::select! {
                        _ = self.wake_generation.notified() => {}
                        _ = tokio::time::sleep(Duration::from_secs(5)) => {}
                        _ = self.shutdown.cancelled() => return,
                    }
                }
                Err(e) => {
                    drop(permit);
                    tracing::error!("could not take a queued job: {e}");
                    tokio::time::sleep(Duration::from_secs(1)).await;
                }
            }
        }
    }

    async fn generate_one(self: Arc<Self>, job: Job, permit: tokio::sync::OwnedSemaphorePermit) {
        // The permit is held until the process has ended: the worker is free when its process is gone.
        let _permit = permit;
        let started = Instant::now();
        tracing::info!(job = job.id, "generating");
        let outcome = tokio::select! {
            o = self.make_pattern(&job) => o,
            _ = self.shutdown.cancelled() => {
                // The process is killed as its future is dropped; the job is made again after the restart.
                let update = JobUpdate { progress: Some(0.0), ..JobUpdate::default() };
                if let Err(e) = self
                    .transition(job.id, &[JobState::Generating], JobState::Queued, SYSTEM,
                        Some(STOPPED_DURING_GENERATION.into()), update)
                    .await
                {
                    tracing::warn!(job = job.id, "could not queue the job again: {e}");
                }
                return;
            }
        };
        let seconds = started.elapsed().as_secs_f64();
        self.metrics.generation(seconds);
        // A pattern put in place is named by its job before any removal of unused files may look at it.
        let (outcome, gate) = match outcome {
            Ok((made, gate)) => (Ok(made), gate),
            Err(e) => (Err(e), self.file_gate.clone().lock_owned().await),
        };
        // The pattern made, to remove if no job ends up naming it.
        let made_sha = outcome.as_ref().ok().map(|m| m.sha256.clone());
        let outcome = match outcome {
            Ok(made) => match self.share_pattern(&made.sha256).await {
                Ok(()) => Ok(made),
                Err(e) => Err(format!(
                    "could not share the pattern with the other daemons: {e}"
                )),
            },
            Err(e) => Err(e),
        };
        let result = match outcome {
            Ok(made) => {
                let update = JobUpdate {
                    pattern: Some(PatternRef {
                        sha256: made.sha256,
                        pages: made.pages,
                        warnings: made.warnings,
                    }),
                    report: Some(made.report),
                    generated_at: Some(now()),
                    generation_s: Some(seconds),
                    progress: Some(0.0),
                    ..JobUpdate::default()
                };
                let msg = format!("{} pages", made.pages);
                self.transition(
                    job.id,
                    &[JobState::Generating],
                    JobState::Ready,
                    SYSTEM,
                    Some(msg),
                    update,
                )
                .await
            }
            Err(message) => {
                let message = crate::limits::excerpt(&message);
                tracing::info!(job = job.id, "generation failed: {message}");
                let update = JobUpdate {
                    error: Some(Some(message.clone())),
                    generation_s: Some(seconds),
                    finished_at: Some(now()),
                    ..JobUpdate::default()
                };
                self.transition(
                    job.id,
                    &[JobState::Generating],
                    JobState::Failed,
                    SYSTEM,
                    Some(message),
                    update,
                )
                .await
            }
        };
        let named = matches!(&result, Ok(j) if j.pattern_sha256.is_some());
        match result {
            Ok(_) | Err(StoreError::Conflict { .. }) | Err(StoreError::NoJob(_)) => {}
            Err(e) => tracing::error!(job = job.id, "could not record the generation: {e}"),
        }
        if !named {
            // Cancelled or deleted meanwhile, or not shared: a pattern made for nobody is not kept.
            if let Some(sha) = made_sha {
                self.forget_unused(&[sha]).await;
            }
        }
        drop(gate);
    }

    /// The resources of one generation process.
    pub fn child_limits(&self, wall: Duration) -> ChildLimits {
        let l = &self.config.limits;
        let program = self.config.generator.clone().unwrap_or_else(|| {
            // The running executable even when it was replaced on disk since (an upgrade).
            let own = std::path::PathBuf::from("/proc/self/exe");
            if own.exists() {
                own
            } else {
                std::env::current_exe().unwrap_or_else(|_| "foldmold".into())
            }
        });
        let threads = l.threads_per_generation();
        ChildLimits {
            program,
            memory_bytes: l.generation_memory_mib.max(64).saturating_mul(1 << 20),
            // CPU time counts every thread: each may be busy for the whole wall-clock limit.
            cpu_seconds: wall
                .as_secs()
                .saturating_add(5)
                .saturating_mul(threads as u64),
            wall,
            threads,
        }
    }

    /// Checks an uploaded mesh against the limits before it is stored (in a process of its own: parsing a
    /// hostile file must not cost the daemon its memory): a 422 naming the limit it is over.
    pub async fn check_mesh(
        &self,
        file: &str,
        bytes: &[u8],
        settings: &foldmold_core::settings::Settings,
    ) -> Result<u64, Error> {
        let _turn = self
            .checks
            .acquire()
            .await
            .map_err(|_| Error::Internal("the daemon is stopping".into()))?;
        let request = ChildRequest {
            mode: ChildMode::Check,
            file: file.to_string(),
            settings: serde_json::to_value(settings).map_err(|e| Error::Internal(e.to_string()))?,
            limits: WorkLimits::from(&self.config.limits),
            out: None,
            render: None,
        };
        let wall = Duration::from_secs(self.config.limits.generation_seconds.clamp(1, 60));
        match run_child(&request, bytes, &self.child_limits(wall)).await {
            Ok(ChildAnswer::Checked { faces }) => Ok(faces),
            Ok(ChildAnswer::Refused(r)) => Err(r.into()),
            Ok(other) => Err(Error::Internal(format!(
                "the mesh check answered {other:?}"
            ))),
            Err(e @ ChildError::Spawn { .. }) => Err(Error::Internal(e.to_string())),
            Err(e) => Err(Error::invalid(
                "mesh",
                format!("reading the mesh went past its limits: {e}"),
            )),
        }
    }

    /// The PNG of a stored pattern (one page, or all) at `dpi`: from the render cache, else drawn in a process of
    /// its own, at most `limits.max_renders` at once, within the pixel and memory limits. Dropping the future (the
    /// client went away) stops the drawing.
    pub async fn render_png(
        &self,
        sha256: &str,
        page: Option<usize>,
        dpi: f64,
    ) -> Result<Vec<u8>, Error> {
        let cached = self.files.render_path(sha256, page, dpi)?;
        if let Ok(bytes) = tokio::fs::read(&cached).await {
            return Ok(bytes);
        }
        let pattern = self.files.pattern_file(sha256)?;
        if !pattern.exists() {
            // Made by another daemon of the workshop: fetched and kept here.
            self.pattern_text(sha256).await?;
        }
        let _turn = self
            .renders
            .acquire()
            .await
            .map_err(|_| Error::Internal("the daemon is stopping".into()))?;
        if let Ok(bytes) = tokio::fs::read(&cached).await {
            return Ok(bytes);
        }
        let tmp = TempFile(self.files.temp_path()?);
        let request = ChildRequest {
            mode: ChildMode::Render,
            file: String::new(),
            settings: serde_json::json!({}),
            limits: WorkLimits::from(&self.config.limits),
            out: Some(tmp.0.clone()),
            render: Some(crate::generate::RenderAsk {
                pattern,
                page,
                dpi,
                max_pixels: self.config.limits.max_render_pixels,
            }),
        };
        let wall = Duration::from_secs(self.config.limits.generation_seconds.clamp(1, 120));
        // Dropped with this future when the client goes away (the process is killed with it): counted abandoned.
        let running = self.metrics.render_started();
        let answer = run_child(&request, &[], &self.child_limits(wall)).await;
        running.finished();
        match answer {
            Ok(ChildAnswer::Rendered { .. }) => {
                let bytes = tokio::fs::read(&tmp.0).await?;
                if let Err(e) = tokio::fs::rename(&tmp.0, &cached).await {
                    tracing::warn!("could not cache a render: {e}");
                }
                Ok(bytes)
            }
            Ok(ChildAnswer::Refused(r)) => Err(match r.field.as_str() {
                "pattern" => Error::Conflict(r.message),
                "internal" => Error::Internal(r.message),
                _ => r.into(),
            }),
            Ok(other) => Err(Error::Internal(format!("the render answered {other:?}"))),
            Err(e @ ChildError::Spawn { .. }) => Err(Error::Internal(e.to_string())),
            Err(e) => Err(Error::invalid(
                "dpi",
                format!("the render went past its limits: {e}; lower the dpi or ask for one page"),
            )),
        }
    }

    /// Makes a job's pattern in a generation process and puts it in place; the message when it could not.
    async fn make_pattern(
        &self,
        job: &Job,
    ) -> Result<(MadePattern, tokio::sync::OwnedMutexGuard<()>), String> {
        let mesh = job.mesh.clone().ok_or("the job has no mesh")?;
        let bytes = self
            .upload_bytes(&mesh.sha256)
            .await
            .map_err(|e| format!("the uploaded mesh is missing: {e}"))?;
        let tmp = TempFile(
            self.files
                .temp_path()
                .map_err(|e| format!("no room for the pattern: {e}"))?,
        );
        let request = ChildRequest {
            mode: ChildMode::Generate,
            file: mesh.file,
            settings: job.settings.clone(),
            limits: WorkLimits::from(&self.config.limits),
            out: Some(tmp.0.clone()),
            render: None,
        };
        let wall = Duration::from_secs(self.config.limits.generation_seconds.max(1));
        let answer = run_child(&request, &bytes, &self.child_limits(wall)).await;
        drop(bytes);
        match answer {
            Ok(ChildAnswer::Made {
                sha256,
                pages,
                warnings,
                report,
                ..
            }) => {
                let gate = self.file_gate.clone().lock_owned().await;
                let files = self.files.clone();
                let path = tmp.0.clone();
                let sha = sha256.clone();
                tokio::task::spawn_blocking(move || files.adopt_pattern(&path, &sha))
                    .await
                    .map_err(|e| e.to_string())?
                    .map_err(|e| format!("could not save the pattern: {e}"))?;
                let made = MadePattern {
                    sha256,
                    pages,
                    warnings,
                    report,
                };
                Ok((made, gate))
            }
            Ok(ChildAnswer::Refused(r)) => Err(r.message),
            Ok(other) => Err(format!("the pattern maker answered {other:?}")),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Stops every running cut safely and waits (at most `wait`) for the cutters to return.
    pub async fn stop_cuts(&self, wait: Duration) {
        for d in &self.devices {
            if let Some(c) = &d.status().control {
                c.cancel();
            }
        }
        self.cuts.close();
        if tokio::time::timeout(wait, self.cuts.wait()).await.is_err() {
            tracing::warn!("a cutter did not stop within {} s", wait.as_secs());
        }
    }
}

/// A pattern a generation process made, in place under its hash.
struct MadePattern {
    sha256: String,
    pages: i64,
    warnings: Vec<serde_json::Value>,
    report: serde_json::Value,
}

/// A temporary file removed when dropped (a generation's output when it is not kept).
struct TempFile(std::path::PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Where a running cut is.
#[derive(Debug, Clone, Copy)]
struct JobPage {
    job: i64,
    page: i64,
    pages: i64,
    pages_cut: i64,
}

fn release(device: &Device, error: Option<String>) {
    let mut status = device.status();
    status.control = None;
    status.current_job = None;
    status.progress = None;
    status.cancel_by = None;
    match error {
        Some(e) => {
            status.state = DeviceState::Error;
            status.last_error = Some(e);
        }
        None => status.state = DeviceState::Idle,
    }
}

fn overrides_json(o: &Overrides) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for (kind, tools) in [("draw", &o.draw), ("score", &o.score), ("cut", &o.cut)] {
        if let Some(t) = tools.as_ref().and_then(|t| serde_json::to_value(t).ok()) {
            map.insert(kind.into(), t);
        }
    }
    serde_json::Value::Object(map)
}

/// The most passes a cut may ask for.
const MAX_PASSES: u32 = 10;

/// Checks what every device needs of a cut's tool settings, before any device sees them (the simulator checks
/// nothing, and a cut of zero passes would end `done` with nothing cut): at least one pass and at most
/// [`MAX_PASSES`], a speed that is a positive number, a power from 0 to 100 %. Each driver checks its machine's own
/// ranges on top.
pub fn check_overrides(o: &Overrides) -> Result<(), Error> {
    for (kind, tools) in [("draw", &o.draw), ("score", &o.score), ("cut", &o.cut)] {
        let Some(t) = tools else { continue };
        if !(1..=MAX_PASSES).contains(&t.passes) {
            return Err(Error::invalid(
                &format!("overrides.{kind}.passes"),
                format!("{} passes: give 1 to {MAX_PASSES}", t.passes),
            ));
        }
        if !(t.speed.is_finite() && t.speed > 0.0) {
            return Err(Error::invalid(
                &format!("overrides.{kind}.speed"),
                format!("speed {}: give a positive number", t.speed),
            ));
        }
        if let Some(p) = t.power_pct {
            if !(p.is_finite() && (0.0..=100.0).contains(&p)) {
                return Err(Error::invalid(
                    &format!("overrides.{kind}.power_pct"),
                    format!("power {p} %: give 0 to 100"),
                ));
            }
        }
    }
    Ok(())
}

fn merge_tools(defaults: &ToolDefaults, o: &Overrides) -> ToolDefaults {
    ToolDefaults {
        draw: o.draw.clone().unwrap_or_else(|| defaults.draw.clone()),
        score: o.score.clone().unwrap_or_else(|| defaults.score.clone()),
        cut: o.cut.clone().unwrap_or_else(|| defaults.cut.clone()),
    }
}

/// Fails with 403 unless the person's role is at least `role`.
pub fn require(person: &Person, role: Role, action: &str) -> Result<(), Error> {
    if person.role >= role {
        Ok(())
    } else {
        Err(Error::Forbidden(format!(
            "{} is a {}; only an {role} or above may {action}",
            person.name, person.role
        )))
    }
}
