//! `/jobs/{id}`: one job's sheets, counts, warnings, history and downloads, with the controls its viewer may use;
//! the sheet previews and downloads behind the cookie.

use super::page::{
    html_response, is_operator, job_name, job_progress, state_badge, time_tag, Page, PageError,
    Section,
};
use super::session::Viewer;
use super::tools;
use crate::api::State;
use crate::devices::DeviceView;
use crate::error::Error;
use crate::export::Format;
use crate::model::{Event, Job, JobState, Person};
use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use foldmold_core::pattern::Pattern;
use maud::{html, Markup};

/// Resolution of the sheet previews.
const PREVIEW_DPI: f64 = 60.0;

/// A job id from the path (a 404 when it is not a number).
pub fn job_id(text: &str) -> Result<i64, Error> {
    text.parse::<i64>()
        .map_err(|_| Error::NotFound(format!("there is no job {text:?}: job ids are numbers")))
}

fn setting<'a>(job: &'a Job, key: &str) -> Option<&'a serde_json::Value> {
    job.settings.get(key).filter(|v| !v.is_null())
}

fn setting_text(job: &Job, key: &str) -> String {
    match setting(job, key) {
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(serde_json::Value::Array(a)) => a
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" × "),
        Some(v) => v.to_string(),
        None => "—".into(),
    }
}

/// The job's material name (its settings', or the default for a pattern upload).
pub fn material_of(job: &Job) -> String {
    match setting(job, "material") {
        Some(serde_json::Value::String(s)) => s.clone(),
        _ => foldmold_core::settings::Settings::default().material,
    }
}

fn ribs_text(job: &Job) -> String {
    match setting(job, "ribs").and_then(|v| v.as_array()) {
        Some(a) if a.iter().all(|v| v.as_u64() == Some(0)) => "none".into(),
        Some(a) => {
            let n: Vec<String> = a.iter().map(|v| v.to_string()).collect();
            format!("{} (x, y, z)", n.join(", "))
        }
        None => "—".into(),
    }
}

fn warning_list(job: &Job) -> Markup {
    html! {
        @if job.warnings.is_empty() {
            @if job.pages.is_some() { p { "No warnings." } }
        } @else {
            ul.warnings {
                @for w in &job.warnings {
                    li {
                        @if let Some(code) = w.get("code").and_then(|c| c.as_str()) { code { (code) } " " }
                        (w.get("message").and_then(|m| m.as_str()).unwrap_or(""))
                        @if let Some(piece) = w.get("piece").and_then(|p| p.as_str()) { " (piece " (piece) ")" }
                    }
                }
            }
        }
    }
}

fn event_text(e: &Event) -> String {
    let mut text = match (e.kind.as_str(), &e.from, &e.to) {
        ("state", Some(from), Some(to)) => format!("{from} → {to}"),
        ("created", _, Some(to)) => format!("submitted ({to})"),
        (kind, _, _) => kind.replace('_', " "),
    };
    if let Some(m) = &e.message {
        text.push_str(": ");
        text.push_str(m);
    }
    text
}

fn history(events: &[Event]) -> Markup {
    html! {
        table.history {
            caption { "Who did what" }
            thead { tr { th scope="col" { "When" } th scope="col" { "Who" } th scope="col" { "What" } } }
            tbody {
                @for e in events {
                    tr { td { (time_tag(&e.at)) } td { (e.actor) } td { (event_text(e)) } }
                }
            }
        }
    }
}

fn start_forms(job: &Job, devices: &[DeviceView]) -> Markup {
    let material = material_of(job);
    let pages = job.pages.unwrap_or(0);
    let next = job.pages_cut.min(pages.saturating_sub(1)) + 1;
    let sheet = setting_text(job, "sheet");
    html! {
        section #start aria-labelledby="start-h" {
            h2 #start-h { "Start the cut" }
            p { "Sheet " strong { (next) } " of " (pages) " is next. Load a " strong { (sheet) } " sheet of "
                strong { (material) } ", then start it on a device. A busy device keeps it in its queue until its turn." }
            div.devices {
                @for view in devices {
                    @let id = format!("start-{}", view.id);
                    @let waiting_here = view.queue.iter().position(|j| *j == job.id);
                    @let now = view.state == "idle" && view.queue.first().is_none_or(|j| *j == job.id);
                    section.device id=(id) aria-labelledby={ (id) "-h" } {
                        h3 id={ (id) "-h" } { "On " (view.id) " " (state_badge(&view.state)) }
                        p.model { (view.model) @if !view.queue.is_empty() { " · " (view.queue.len()) " waiting" } }
                        @if matches!(view.state.as_str(), "offline" | "error") {
                            p { (view.id) " is " (view.state) "; an operator resets it on the Devices page." }
                        } @else if now {
                            form.op-action.stack method="post" action={ "/jobs/" (job.id) "/cut" } {
                                input type="hidden" name="device" value=(view.id);
                                (tools::table_for(&material, view))
                                details {
                                    summary { "The device's own defaults" }
                                    (tools::table(&view.tools, "Device defaults"))
                                    label.check {
                                        input type="checkbox" name="device_defaults" value="1";
                                        "Use the device's defaults instead of the material's"
                                    }
                                }
                                label.check {
                                    input type="checkbox" name="material_loaded" value="1" required;
                                    "The " (material) " sheet is loaded on " (view.id) " and aligned"
                                }
                                div.actions { button type="submit" { "Start on " (view.id) } }
                            }
                        } @else if let Some(at) = waiting_here {
                            p { "Waiting in " (view.id) "'s queue: " strong { "number " (at + 1) } " of " (view.queue.len()) "." }
                            (action_button(job.id, "unqueue", "Take it out of the queue", "secondary", &format!("/jobs/{}", job.id)))
                        } @else {
                            form.op-action.stack method="post" action={ "/jobs/" (job.id) "/cut" } {
                                input type="hidden" name="device" value=(view.id);
                                (tools::table_for(&material, view))
                                p { (view.id) " is busy; the job waits as number " (view.queue.len() + 1) " in its queue, and you start it when its turn comes." }
                                div.actions { button.secondary type="submit" { "Queue on " (view.id) } }
                            }
                        }
                    }
                }
            }
        }
    }
}

fn controls(job: &Job, viewer: &Person, devices: &[DeviceView]) -> Markup {
    let operator = is_operator(viewer);
    let back = format!("/jobs/{}", job.id);
    let cancellable = matches!(
        job.state,
        JobState::Queued | JobState::Generating | JobState::Ready | JobState::Interrupted
    ) && (operator || job.owner == viewer.name);
    html! {
        @if operator && job.state == JobState::Cutting {
            div.actions.op-controls aria-label="Cut controls" {
                @if job.paused {
                    (action_button(job.id, "resume", "Resume", "", &back))
                } @else {
                    (action_button(job.id, "pause", "Pause", "secondary", &back))
                }
                (action_button(job.id, "cancel", "Cancel the cut", "danger", &back))
            }
        }
        @if cancellable {
            div.actions {
                form.inline method="post" action={ "/jobs/" (job.id) "/cancel" } {
                    input type="hidden" name="back" value=(back);
                    button.secondary type="submit" { "Cancel this job" }
                }
            }
        }
        @if operator && matches!(job.state, JobState::Ready | JobState::Interrupted) && job.pages.unwrap_or(0) > 0 {
            (start_forms(job, devices))
        }
    }
}

/// A one-button form posting an operator action.
pub fn action_button(job: i64, action: &str, label: &str, class: &str, back: &str) -> Markup {
    html! {
        form.inline.op-action method="post" action={ "/jobs/" (job) "/" (action) } {
            input type="hidden" name="back" value=(back);
            button type="submit" class=(class) data-action=(action) { (label) }
        }
    }
}

fn body(job: &Job, events: &[Event], viewer: &Person, devices: &[DeviceView]) -> Markup {
    let islands = job
        .report
        .as_ref()
        .and_then(|r| r.get("islands"))
        .and_then(|v| v.as_u64());
    let pages = job.pages.unwrap_or(0);
    html! {
        div.job-head {
            h1 { "Job " (job.id) ": " (job_name(job)) }
            (state_badge(job.state.as_str()))
            @if job.paused { span.badge.s-paused { "paused" } }
        }
        dl.facts {
            div { dt { "Owner" } dd { (job.owner) } }
            div { dt { "Sheets" } dd #sheets-count { @if let Some(p) = job.pages { (p) } @else { "—" } } }
            div { dt { "Islands" } dd #islands-count { @if let Some(n) = islands { (n) } @else { "—" } } }
            div { dt { "Cut" } dd { (job.pages_cut) " of " @if let Some(p) = job.pages { (p) } @else { "—" } } }
            div { dt { "Device" } dd { (job.device.as_deref().unwrap_or("—")) } }
            div { dt { "Sheet" } dd { (setting_text(job, "sheet")) } }
            div { dt { "Material" } dd { (material_of(job)) } }
            div { dt { "Joint" } dd { (setting_text(job, "joint")) } }
            div { dt { "Ribs" } dd { (ribs_text(job)) } }
            div { dt { "Submitted" } dd { (time_tag(&job.created_at)) } }
        }
        (job_progress(job))
        @if let Some(slot) = &job.queue {
            div.alert.warn role="status" { strong { "Waiting for " (slot.device) } "Number " (slot.position) " in its cut queue." }
        }
        @if let Some(e) = &job.error {
            div.alert.error role="alert" { strong { "Error" } (e) }
        }
        (controls(job, viewer, devices))
        div.two {
            section aria-labelledby="sheets-h" {
                h2 #sheets-h { "Sheets" }
                @if pages > 0 {
                    div.sheets {
                        @for p in 1..=pages {
                            figure {
                                img src={ "/jobs/" (job.id) "/sheets/" (p) } alt={ "Preview of sheet " (p) " of " (pages) }
                                    loading="lazy";
                                figcaption { "Sheet " (p) " of " (pages) @if p <= job.pages_cut { " · cut" } }
                            }
                        }
                    }
                } @else if matches!(job.state, JobState::Queued | JobState::Generating) {
                    p { "The pattern is being made; its sheets appear here when it is ready." }
                } @else {
                    p { "This job has no pattern." }
                }
            }
            div {
                section aria-labelledby="warnings-h" {
                    h2 #warnings-h { "Warnings" }
                    (warning_list(job))
                }
                @if pages > 0 {
                    section aria-labelledby="downloads-h" {
                        h2 #downloads-h { "Downloads" }
                        ul {
                            li { a href={ "/jobs/" (job.id) "/files/pattern.pdf" } download { "PDF" } " (print and cut by hand)" }
                            li { a href={ "/jobs/" (job.id) "/files/pattern.svg" } download { "SVG" } " (every sheet)" }
                            li { a href={ "/jobs/" (job.id) "/files/pattern.json" } download { "JSON" } " (the pattern file)" }
                        }
                    }
                }
            }
        }
        section aria-labelledby="history-h" {
            h2 #history-h { "History" }
            (history(events))
        }
    }
}

async fn load(app: &State, id: &str) -> Result<(Job, Vec<Event>), PageError> {
    let job = app.job(job_id(id)?).await?;
    let events = app.store.job_events(job.id).await?;
    Ok((job, events))
}

/// The job's page.
pub async fn page(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    let after = app.store.last_event_id().await?;
    let (job, events) = load(&app, &id).await?;
    let live = format!("/dashboard/fragments/jobs/{}", job.id);
    let on = format!("job:{}", job.id);
    let devices = super::devices::views(&app).await?;
    let content = html! {
        p { a href="/" { "← The queue" } }
        div #job data-live=(live) data-live-on=(on) { (body(&job, &events, &viewer.0, &devices)) }
    };
    Ok(html_response(
        StatusCode::OK,
        Page {
            title: format!("Job {}: {}", job.id, job_name(&job)),
            viewer: Some(&viewer.0),
            section: Section::Job,
            after: Some(after),
            body: content,
        }
        .render(),
    ))
}

/// The job's content alone, for the live region.
pub async fn fragment(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    let (job, events) = load(&app, &id).await?;
    let devices = super::devices::views(&app).await?;
    Ok(html_response(
        StatusCode::OK,
        body(&job, &events, &viewer.0, &devices),
    ))
}

async fn pattern_of(app: &State, id: &str) -> Result<(Job, String), PageError> {
    let job = app.job(job_id(id)?).await?;
    let sha = job.pattern_sha256.clone().ok_or_else(|| {
        Error::Conflict(format!(
            "job {} has no pattern yet: it is {}",
            job.id, job.state
        ))
    })?;
    let text = app.files.pattern(&sha).map_err(Error::from)?;
    Ok((job, text))
}

async fn render(text: String, format: Format) -> Result<crate::export::Exported, PageError> {
    let done = tokio::task::spawn_blocking(move || {
        let pattern = Pattern::from_json(&text)
            .map_err(|e| Error::Internal(format!("the stored pattern is unreadable: {e}")))?;
        crate::export::export(&pattern, format).map_err(|e| match e {
            foldmold_core::export::ExportError::NoSuchPage { .. } => Error::NotFound(e.to_string()),
            other => Error::Conflict(other.to_string()),
        })
    })
    .await
    .map_err(|e| Error::Internal(e.to_string()))??;
    Ok(done)
}

/// A preview of one sheet (1-based), as PNG.
pub async fn sheet(
    _viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path((id, sheet)): Path<(String, String)>,
) -> Result<Response, PageError> {
    let n = sheet
        .parse::<usize>()
        .ok()
        .filter(|n| *n >= 1)
        .ok_or_else(|| {
            Error::NotFound(format!(
                "there is no sheet {sheet:?}: sheets are numbered from 1"
            ))
        })?;
    let job = app.job(job_id(&id)?).await?;
    let sha = job.pattern_sha256.clone().ok_or_else(|| {
        Error::Conflict(format!(
            "job {} has no pattern yet: it is {}",
            job.id, job.state
        ))
    })?;
    // Drawn as the API's renders are: cached, bounded, in a process of its own.
    let png = app
        .render_png(&sha, Some(n - 1), PREVIEW_DPI)
        .await
        .map_err(|e| match e {
            Error::Invalid { field, message } if field == "page" => Error::NotFound(message),
            other => other,
        })?;
    Ok((
        [
            (header::CONTENT_TYPE, "image/png"),
            // A job's pattern never changes once made.
            (header::CACHE_CONTROL, "private, max-age=86400"),
        ],
        png,
    )
        .into_response())
}

/// A download of the pattern: `pattern.pdf`, `pattern.svg` or `pattern.json`.
pub async fn download(
    _viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, PageError> {
    let format = match file.as_str() {
        "pattern.json" => None,
        "pattern.svg" => Some(Format::Svg),
        "pattern.pdf" => Some(Format::Pdf),
        _ => {
            return Err(Error::NotFound(format!(
                "no {file:?} here: try pattern.pdf, pattern.svg or pattern.json"
            ))
            .into())
        }
    };
    let (job, text) = pattern_of(&app, &id).await?;
    let stem = job_name(&job);
    let stem = stem.rsplit_once('.').map_or(stem.as_str(), |(s, _)| s);
    let safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let ext = file.rsplit_once('.').map_or("bin", |(_, e)| e);
    let disposition = format!("attachment; filename=\"job{}-{safe}.{ext}\"", job.id);
    let (bytes, content_type) = match format {
        None => (text.into_bytes(), "application/json"),
        Some(f) => {
            let e = render(text, f).await?;
            (e.bytes, e.content_type)
        }
    };
    Ok((
        [
            (header::CONTENT_TYPE, content_type.to_string()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        bytes,
    )
        .into_response())
}
