//! The daemon's shared state and what people can ask of it: submit, cut, pause, resume, cancel, delete.
//!
//! The HTTP layer (`api`) only parses requests and calls these; every rule about who may do what and which
//! state a job must be in lives here.

use crate::bus::{Bus, ProgressNote};
use crate::config::{Config, ToolDefaults};
use crate::devices::{state_name, Device};
use crate::error::Error;
use crate::files::Files;
use crate::metrics::Metrics;
use crate::model::{now, Event, Job, JobState, Person, Role, SYSTEM};
use crate::store::{CutAsk, DeviceRow, JobUpdate, NewEvent, NewJob, PatternRef, Store, StoreError};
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
        let files = self.files.clone();
        let (sha, bytes) =
            tokio::task::spawn_blocking(move || files.put_upload(&bytes).map(|sha| (sha, bytes)))
                .await
                .map_err(|e| Error::Internal(e.to_string()))??;
        self.share(&sha, &bytes).await?;
        let settings =
            serde_json::to_value(settings).map_err(|e| Error::Internal(e.to_string()))?;
        self.submit(NewJob {
            state: JobState::Queued,
            owner: person.name.clone(),
            mesh: Some(crate::model::MeshRef {
                file,
                sha256: sha,
                bytes: size,
            }),
            settings,
            pattern: None,
        })
        .await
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
        let text = self.pattern_text(&sha).await?;
        let pattern = Pattern::from_json(&text)
            .map_err(|e| Error::Internal(format!("the stored pattern is unreadable: {e}")))?;
        let tools = merge_tools(&device.tools, overrides);
        let plan = Plan::build(&pattern, page as usize, &PlanOptions::default());
        let cut_job = CutJob {
            plan,
            draw: tools.draw,
            score: tools.score,
            cut: tools.cut,
        };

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
                cut_job,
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
        job: CutJob,
        control: CutControl,
    ) {
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<Progress>();
        let cutter = device.cutter.clone();
        let ctl = control.clone();
        let started = Instant::now();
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
        while let Some(p) = rx.recv().await {
            let fraction = p.fraction.clamp(0.0, 1.0);
            let overall = (at.page as f64 + fraction) / at.pages.max(1) as f64;
            let paused = control.is_paused();
            device.status().progress = Some(fraction);
            let note = ProgressNote {
                job: at.job,
                device: Some(device.id.clone()),
                progress: overall,
                paused,
                seconds_left: Some(p.seconds_left),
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
        let outcome = handle.await;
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
                let update = JobUpdate {
                    paused: Some(false),
                    add_cut_s: Some(seconds),
                    finished_at: Some(now()),
                    ..JobUpdate::default()
                };
                (
                    JobState::Cancelled,
                    update,
                    "the cut was cancelled; the cutter was left safe".to_string(),
                    None,
                )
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
        let actor = if to == JobState::Cancelled {
            cancel_by.unwrap_or_else(|| SYSTEM.into())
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
                return self.forward_running(person, &job, action, e).await;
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
        let job = self.job(id).await?;
        if job.state == JobState::Cutting {
            require(person, Role::Operator, "cancel a running cut")?;
            let device = match self.cutting_device(&job) {
                Ok(d) => d,
                Err(e) => return self.forward_running(person, &job, "cancel", e).await,
            };
            {
                let mut status = device.status();
                status.cancel_by = Some(person.name.clone());
                if let Some(c) = &status.control {
                    c.cancel();
                }
            }
            self.store
                .record(NewEvent {
                    actor: person.name.clone(),
                    subject: "job",
                    subject_id: id.to_string(),
                    kind: "cancel_requested",
                    from: None,
                    to: None,
                    message: Some(format!("stopping the cut on {}", device.id)),
                })
                .await?;
            self.stored();
            return self.job(id).await;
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
            ..JobUpdate::default()
        };
        Ok(self
            .transition(id, &from, JobState::Cancelled, &person.name, None, update)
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
        let event = self.store.delete_job(id, &person.name).await?;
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
                    tokio::spawn(async move { app.generate_one(job, permit).await });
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
        let started = Instant::now();
        let limit = Duration::from_secs(self.config.limits.generation_seconds.max(1));
        let files = self.files.clone();
        let (mesh, settings) = (job.mesh.clone(), job.settings.clone());
        tracing::info!(job = job.id, "generating");
        let upload = match &mesh {
            Some(m) => Some(
                self.upload_bytes(&m.sha256)
                    .await
                    .map_err(|e| format!("the uploaded mesh is missing: {e}")),
            ),
            None => None,
        };
        let work = crate::generate::in_background(move || {
            // The permit is held by the thread, so a job past its time limit still counts until it ends.
            let _permit = permit;
            let mesh = mesh.ok_or("the job has no mesh")?;
            let bytes = upload.ok_or("the job has no mesh")??;
            let settings: foldmold_core::settings::Settings = serde_json::from_value(settings)
                .map_err(|e| format!("the stored settings are unreadable: {e}"))?;
            let made = crate::generate::generate(&mesh.file, &bytes, &settings)?;
            // Streamed into its file: the document's text is never held whole.
            let sha = files
                .write_pattern(|w| made.pattern.write_json(w))
                .map_err(|e| format!("could not save the pattern: {e}"))?;
            Ok::<_, String>((made, sha))
        });
        let outcome = match tokio::time::timeout(limit, work).await {
            Err(_) => Err(format!(
                "making the pattern took longer than the limit of {} s; try a simpler mesh (fewer faces) or ask for a \
                 larger limits.generation_seconds",
                limit.as_secs()
            )),
            Ok(Err(crash)) => Err(format!("making the pattern crashed (a bug in FoldMold, please report it): {crash}")),
            Ok(Ok(r)) => r,
        };
        let seconds = started.elapsed().as_secs_f64();
        self.metrics.generation(seconds);
        let outcome = match outcome {
            Ok((made, sha)) => match self.share_pattern(&sha).await {
                Ok(()) => Ok((made, sha)),
                Err(e) => Err(format!(
                    "could not share the pattern with the other daemons: {e}"
                )),
            },
            Err(e) => Err(e),
        };
        let result = match outcome {
            Ok((made, sha)) => {
                let warnings = made
                    .pattern
                    .warnings
                    .iter()
                    .filter_map(|w| serde_json::to_value(w).ok())
                    .collect();
                let update = JobUpdate {
                    pattern: Some(PatternRef {
                        sha256: sha,
                        pages: made.pattern.pages as i64,
                        warnings,
                    }),
                    report: Some(made.report),
                    generated_at: Some(now()),
                    generation_s: Some(seconds),
                    progress: Some(0.0),
                    ..JobUpdate::default()
                };
                let msg = format!("{} pages", made.pattern.pages);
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
        match result {
            Ok(_) | Err(StoreError::Conflict { .. }) | Err(StoreError::NoJob(_)) => {}
            Err(e) => tracing::error!(job = job.id, "could not record the generation: {e}"),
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
