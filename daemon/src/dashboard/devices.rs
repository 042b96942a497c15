//! `/devices`: the operator's panel, readable from across the workshop. Per device: its state, the job on it with a
//! progress bar and time left, its error; for operators the pause, resume, cancel and reset buttons, and the jobs
//! waiting to be cut, each a link to its start form.

use super::job::{action_button, sheet_material, sheet_name, start_form, stop_controls};
use super::page::{
    html_response, is_operator, job_name, job_progress, state_badge, Page, PageError, Section,
};
use super::session::Viewer;
use super::sheets::{self, Summary};
use crate::api::State;
use crate::devices::DeviceView;
use crate::model::{Job, JobState, Person};
use crate::store::JobFilter;
use axum::http::StatusCode;
use axum::response::Response;
use maud::{html, Markup};
use std::collections::BTreeMap;
use std::sync::Arc;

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

/// A queue row's or a waiting job's sheet size and material: `A4 · cardstock`.
fn sheet_words(job: &Job, summary: Option<&Summary>) -> String {
    let size = sheets::sheet_label(&sheet_name(job, summary));
    let page = sheets::next_page(job);
    let material = sheet_material(job, summary, page);
    match job.pages {
        Some(p) if p > 0 => format!("{size} · {material} · sheet {} of {p}", page + 1),
        _ => format!("{size} · {material}"),
    }
}

async fn panel(app: &State, viewer: &Person) -> Result<Markup, PageError> {
    let operator = is_operator(viewer);
    let waiting = waiting(app).await?;
    let views = views(app).await?;
    // The jobs on and waiting for the devices, by id, with their sheets.
    let mut on: BTreeMap<i64, (Job, Option<Arc<Summary>>)> = BTreeMap::new();
    for v in &views {
        for id in v.current_job.iter().chain(v.queue.iter()) {
            if let Some(job) = app.store.job(*id).await? {
                let summary = sheets::of_job(app, &job).await;
                on.insert(*id, (job, summary));
            }
        }
    }
    let mut unqueued: Vec<(&Job, Option<Arc<Summary>>)> = Vec::new();
    for j in waiting.iter().filter(|j| j.queue.is_none()) {
        unqueued.push((j, sheets::of_job(app, j).await));
    }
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
                    @if let Some((job, summary)) = view.current_job.and_then(|id| on.get(&id)) {
                        p.on-it { "Job " a href={ "/jobs/" (job.id) } { "#" (job.id) " " (job_name(job)) } " for " (job.owner) }
                        p.sheet-words { (sheet_words(job, summary.as_deref())) }
                        (job_progress(job))
                        @if operator && job.state == JobState::Cutting {
                            div.actions.op-controls {
                                @if job.paused {
                                    (action_button(job.id, "resume", "Resume", "", "/devices"))
                                } @else {
                                    (action_button(job.id, "pause", "Pause", "secondary", "/devices"))
                                }
                            }
                            (stop_controls(job, viewer, "/devices", None))
                        }
                    } @else if view.state == "idle" {
                        p.on-it { "Free" }
                    }
                    @if operator && matches!(view.state.as_str(), "error" | "offline") {
                        form.op-action method="post" action={ "/devices/" (view.id) "/reset" } {
                            button type="submit" data-action="reset" { "Reset " (view.id) }
                        }
                    }
                    // With nothing queued, the next sheet of a job this device has begun comes before any other job.
                    @let first_ready = (view.queue.is_empty() && operator).then(|| {
                        unqueued.iter()
                            .find(|(j, _)| j.device.as_deref() == Some(view.id.as_str()) && j.pages_cut > 0)
                            .or_else(|| unqueued.first())
                    }).flatten()
                        .map(|(j, s)| (*j, s.clone()));
                    @let next_up = view.queue.first().and_then(|id| on.get(id)).map(|(j, s)| (j, s.clone())).or(first_ready);
                    @if let Some((job, summary)) = next_up {
                        @if view.state == "idle" {
                            div.next-up data-next-job=(job.id) {
                                h3 { "Next: job #" (job.id) " " (job_name(job)) }
                                @if job.state == JobState::Interrupted {
                                    p.interrupted { span.badge.s-interrupted { "interrupted" } " "
                                        "Sheet " (sheets::next_page(job) + 1) " is partly cut: take it off, load a fresh sheet." }
                                }
                                @if operator {
                                    (start_form(job, summary.as_deref(), view, "/devices", false))
                                } @else {
                                    p { (sheet_words(job, summary.as_deref())) }
                                }
                            }
                        }
                    }
                    @if !view.queue.is_empty() {
                        h3 { "Queue (" (view.queue.len()) ")" }
                        ol.queue-list {
                            @for id in &view.queue {
                                li data-queued-job=(id) {
                                    @if let Some((job, summary)) = on.get(id) {
                                        a href={ "/jobs/" (id) } { "#" (id) " " (job_name(job)) } " (" (job.owner) ")"
                                        @if job.state == JobState::Interrupted { " " span.badge.s-interrupted { "interrupted" } }
                                        br;
                                        span.sheet-words { (sheet_words(job, summary.as_deref())) }
                                    } @else {
                                        a href={ "/jobs/" (id) } { "#" (id) }
                                    }
                                    @if operator {
                                        " "
                                        (action_button(*id, "unqueue", "Take out", "secondary", "/devices"))
                                    }
                                }
                            }
                        }
                    }
                    @if operator && !matches!(view.state.as_str(), "error" | "offline") && !unqueued.is_empty() {
                        h3 { "Ready to cut" }
                        ol {
                            @for (job, summary) in &unqueued {
                                li {
                                    a.op-action href={ "/jobs/" (job.id) "#start-" (view.id) } data-start-job=(job.id) {
                                        @if view.state == "idle" && view.queue.is_empty() { "Start" } @else { "Queue" }
                                        " #" (job.id) " " (job_name(job))
                                    }
                                    " (" (job.owner) ")"
                                    @if job.state == JobState::Interrupted { " " span.badge.s-interrupted { "interrupted" } }
                                    br;
                                    span.sheet-words { (sheet_words(job, summary.as_deref())) }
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
