//! `/devices`: the operator's panel, readable from across the workshop. Per device: its state, the job on it with a
//! progress bar and time left, its error; for operators the pause, resume, cancel and reset buttons, and the jobs
//! waiting to be cut, each a link to its start form.

use super::job::action_button;
use super::page::{
    html_response, is_operator, job_name, job_progress, state_badge, Page, PageError, Section,
};
use super::session::Viewer;
use crate::api::State;
use crate::devices::DeviceView;
use crate::model::{Job, JobState, Person};
use crate::store::JobFilter;
use axum::http::StatusCode;
use axum::response::Response;
use maud::{html, Markup};
use std::collections::BTreeMap;

/// Every device as the API shows it, with its queue.
pub async fn views(app: &State) -> Result<Vec<DeviceView>, PageError> {
    let mut views = Vec::with_capacity(app.devices.len());
    for d in &app.devices {
        views.push(app.device_view(d).await?);
    }
    Ok(views)
}

async fn waiting(app: &State) -> Result<Vec<Job>, PageError> {
    let (jobs, _) = app
        .store
        .jobs(&JobFilter {
            states: vec![JobState::Ready, JobState::Interrupted],
            owner: None,
            device: None,
            limit: 50,
            offset: 0,
        })
        .await?;
    Ok(jobs)
}

async fn panel(app: &State, viewer: &Person) -> Result<Markup, PageError> {
    let operator = is_operator(viewer);
    let waiting = waiting(app).await?;
    let views = views(app).await?;
    // The jobs on and waiting for the devices, by id.
    let mut on: BTreeMap<i64, Job> = BTreeMap::new();
    for v in &views {
        for id in v.current_job.iter().chain(v.queue.iter()) {
            if let Some(job) = app.store.job(*id).await? {
                on.insert(*id, job);
            }
        }
    }
    let unqueued: Vec<&Job> = waiting.iter().filter(|j| j.queue.is_none()).collect();
    Ok(html! {
        div.devices {
            @for view in &views {
                @let head = format!("device-{}", view.id);
                section class={ "device is-" (view.state) } aria-labelledby=(head) data-device=(view.id) data-state=(view.state) {
                    h2 #(head) { (view.id) }
                    p.model { (view.model) @if view.max_mm[0] > 0.0 { " · " (view.max_mm[0]) " × " (view.max_mm[1]) " mm" } }
                    (state_badge(&view.state))
                    @if let Some(e) = &view.last_error {
                        div.alert.error role="alert" { strong { "Device error" } (e) }
                    }
                    @if let Some(job) = view.current_job.and_then(|id| on.get(&id)) {
                        p.on-it { "Job " a href={ "/jobs/" (job.id) } { "#" (job.id) " " (job_name(job)) } " for " (job.owner) }
                        (job_progress(job))
                        @if operator && job.state == JobState::Cutting {
                            div.actions.op-controls {
                                @if job.paused {
                                    (action_button(job.id, "resume", "Resume", "", "/devices"))
                                } @else {
                                    (action_button(job.id, "pause", "Pause", "secondary", "/devices"))
                                }
                                (action_button(job.id, "cancel", "Cancel the cut", "danger", "/devices"))
                            }
                        }
                    } @else if view.state == "idle" {
                        p.on-it { "Free" }
                    }
                    @if operator && matches!(view.state.as_str(), "error" | "offline") {
                        form.op-action method="post" action={ "/devices/" (view.id) "/reset" } {
                            button type="submit" data-action="reset" { "Reset " (view.id) }
                        }
                    }
                    @if !view.queue.is_empty() {
                        h3 { "Queue (" (view.queue.len()) ")" }
                        ol.queue-list {
                            @for (i, id) in view.queue.iter().enumerate() {
                                li data-queued-job=(id) {
                                    @if let Some(job) = on.get(id) {
                                        a href={ "/jobs/" (id) } { "#" (id) " " (job_name(job)) } " (" (job.owner) ")"
                                    } @else {
                                        a href={ "/jobs/" (id) } { "#" (id) }
                                    }
                                    @if operator {
                                        " "
                                        @if i == 0 && view.state == "idle" {
                                            a.op-action.button href={ "/jobs/" (id) "#start-" (view.id) } data-start-job=(id) { "Start…" }
                                            " "
                                        }
                                        (action_button(*id, "unqueue", "Take out", "secondary", "/devices"))
                                    }
                                }
                            }
                        }
                    }
                    @if operator && !matches!(view.state.as_str(), "error" | "offline") && !unqueued.is_empty() {
                        h3 { "Ready to cut" }
                        ol {
                            @for job in &unqueued {
                                li {
                                    a.op-action href={ "/jobs/" (job.id) "#start-" (view.id) } data-start-job=(job.id) {
                                        @if view.state == "idle" && view.queue.is_empty() { "Start" } @else { "Queue" }
                                        " #" (job.id) " " (job_name(job))
                                    }
                                    " (" (job.owner) ", " (job.state.as_str()) ")"
                                }
                            }
                        }
                    }
                }
            }
        }
        @if !operator {
            p.lede { "Only an operator starts, pauses and cancels cuts." }
        } @else if unqueued.is_empty() && views.iter().all(|v| v.queue.is_empty()) {
            p.lede { "No job is waiting to be cut." }
        }
    })
}

/// The device panel page.
pub async fn page(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
) -> Result<Response, PageError> {
    let after = app.store.last_event_id().await?;
    let content = panel(&app, &viewer.0).await?;
    let body = html! {
        h1 { "Devices" }
        div #devices data-live="/dashboard/fragments/devices" { (content) }
    };
    Ok(html_response(
        StatusCode::OK,
        Page {
            title: "Devices".into(),
            viewer: Some(&viewer.0),
            section: Section::Devices,
            after: Some(after),
            body,
        }
        .render(),
    ))
}

/// The panel alone, for the live region.
pub async fn fragment(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
) -> Result<Response, PageError> {
    Ok(html_response(StatusCode::OK, panel(&app, &viewer.0).await?))
}
