//! `/`: the queue. Every job with its owner, mesh, state, device, progress and time left, filtered by mine, state
//! and device; the table is a live region the page's script refreshes on every stored event.

use super::page::{
    html_response, job_name, job_progress, state_badge, time_tag, Page, PageError, Section,
};
use super::session::{encode, Viewer};
use crate::api::State;
use crate::model::{Job, JobState};
use crate::store::JobFilter;
use axum::extract::Query;
use axum::http::StatusCode;
use axum::response::Response;
use maud::{html, Markup};
use std::collections::BTreeMap;

/// The most jobs the table shows (the newest of them).
const SHOWN: i64 = 200;

/// The states the "open" filter means: everything not finished.
const OPEN: [JobState; 5] = [
    JobState::Queued,
    JobState::Generating,
    JobState::Ready,
    JobState::Cutting,
    JobState::Interrupted,
];

/// The queue's filters, as the form sends them.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Filters {
    /// Only the viewer's jobs.
    pub mine: bool,
    /// `""` (all), `open`, or a state name.
    pub state: String,
    /// `""` (all) or a device id.
    pub device: String,
}

impl Filters {
    fn read(q: &BTreeMap<String, String>) -> Filters {
        let state = q
            .get("state")
            .map(|s| s.trim().to_string())
            .unwrap_or_default();
        let state = if state == "open" || JobState::parse(&state).is_some() {
            state
        } else {
            String::new()
        };
        Filters {
            mine: q
                .get("mine")
                .is_some_and(|v| v == "1" || v == "on" || v == "true"),
            state,
            device: q
                .get("device")
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
        }
    }

    /// The filters as a query string (`mine=1&state=ready`), empty when none.
    fn query(&self) -> String {
        let mut parts = Vec::new();
        if self.mine {
            parts.push("mine=1".to_string());
        }
        if !self.state.is_empty() {
            parts.push(format!("state={}", encode(&self.state)));
        }
        if !self.device.is_empty() {
            parts.push(format!("device={}", encode(&self.device)));
        }
        parts.join("&")
    }

    fn store_filter(&self, viewer: &str) -> JobFilter {
        let states = match self.state.as_str() {
            "" => Vec::new(),
            "open" => OPEN.to_vec(),
            s => JobState::parse(s).into_iter().collect(),
        };
        JobFilter {
            states,
            owner: self.mine.then(|| viewer.to_string()),
            device: (!self.device.is_empty()).then(|| self.device.clone()),
            limit: SHOWN,
            offset: 0,
        }
    }
}

/// The newest jobs matching the filters, and how many match in all.
async fn jobs(app: &State, filters: &Filters, viewer: &str) -> Result<(Vec<Job>, i64), PageError> {
    let mut filter = filters.store_filter(viewer);
    let (first, total) = app.store.jobs(&filter).await?;
    if total <= SHOWN {
        return Ok((first, total));
    }
    filter.offset = total - SHOWN;
    let (jobs, total) = app.store.jobs(&filter).await?;
    Ok((jobs, total))
}

/// The jobs by state, as badges with their counts (part of the live region, so they follow the table).
fn counts(counts: &[(JobState, i64)]) -> Markup {
    html! {
        ul.counts aria-label="Jobs by state" {
            @for (state, n) in counts {
                @if *n > 0 { li data-count-state=(state.as_str()) { (state_badge(state.as_str())) " " span.n { (n) } } }
            }
        }
    }
}

/// The live region's content: the counts and the table, from the same moment.
async fn region(app: &State, filters: &Filters, viewer: &str) -> Result<Markup, PageError> {
    let (jobs, total) = jobs(app, filters, viewer).await?;
    let by_state = app.store.count_by_state().await?;
    Ok(html! {
        (counts(&by_state))
        (table(&jobs, total, filters))
    })
}

/// The jobs in the order the table shows them: the ones not finished first, then the finished ones (done,
/// failed, cancelled), each newest first.
fn in_order(jobs: &[Job]) -> Vec<&Job> {
    let mut sorted: Vec<&Job> = jobs.iter().collect();
    sorted.sort_by_key(|j| (!OPEN.contains(&j.state), std::cmp::Reverse(j.id)));
    sorted
}

/// The table of jobs.
fn table(jobs: &[Job], total: i64, filters: &Filters) -> Markup {
    let filtered = *filters != Filters::default();
    let jobs = in_order(jobs);
    html! {
        @if jobs.is_empty() {
            p.empty { @if filtered { "No job matches these filters." } @else { "No jobs yet. " a href="/submit" { "Submit a mold" } "." } }
        } @else {
            table.queue {
                caption {
                    @if total > jobs.len() as i64 { "The newest " (jobs.len()) " of " (total) " jobs" } @else { (total) " jobs" }
                }
                thead { tr {
                    th scope="col" { "Job" } th scope="col" { "Mesh" } th scope="col" { "Owner" } th scope="col" { "State" }
                    th scope="col" { "Device" } th scope="col" { "Progress" } th scope="col" { "Submitted" }
                } }
                tbody {
                    @for job in &jobs {
                        tr data-job=(job.id) data-state=(job.state.as_str()) {
                            td.num data-label="Job" { a href={ "/jobs/" (job.id) } { "#" (job.id) } }
                            td.mesh data-label="Mesh" {
                                a href={ "/jobs/" (job.id) } { (job_name(job)) }
                                span.sheet-words { (sheet_words(job)) }
                            }
                            td data-label="Owner" { (job.owner) }
                            td data-label="State" {
                                (state_badge(job.state.as_str()))
                                @if job.paused { " " span.badge.s-paused { "paused" } }
                            }
                            td data-label="Device" {
                                @if let Some(slot) = &job.queue {
                                    "waiting for " (slot.device) " (number " (slot.position) ")"
                                } @else {
                                    (job.device.as_deref().unwrap_or("—"))
                                }
                            }
                            td data-label="Progress" {
                                @match job.state {
                                    JobState::Generating | JobState::Cutting => (job_progress(job)),
                                    JobState::Ready | JobState::Interrupted => {
                                        @if let Some(p) = job.pages { (job.pages_cut) " of " (p) @if p == 1 { " sheet cut" } @else { " sheets cut" } }
                                    }
                                    JobState::Done => { @if let Some(p) = job.pages { @if p == 1 { "the sheet is cut" } @else { "all " (p) " sheets cut" } } }
                                    _ => { "—" }
                                }
                            }
                            td data-label="Submitted" { (time_tag(&job.created_at)) }
                        }
                    }
                }
            }
        }
    }
}

/// A job's sheet size and material, for its row: `A4 · cardstock, 3 sheets`.
fn sheet_words(job: &Job) -> String {
    let size = job
        .settings
        .get("sheet")
        .and_then(|v| v.as_str())
        .map(super::sheets::sheet_label);
    let mut words = match size {
        Some(s) => format!("{s} · {}", super::job::material_of(job)),
        None => super::job::material_of(job),
    };
    if let Some(p) = job.pages {
        words.push_str(&format!(
            ", {p} {}",
            if p == 1 { "sheet" } else { "sheets" }
        ));
    }
    words
}

/// The live region's URL for these filters.
fn fragment_url(filters: &Filters) -> String {
    let q = filters.query();
    if q.is_empty() {
        "/dashboard/fragments/queue".into()
    } else {
        format!("/dashboard/fragments/queue?{q}")
    }
}

/// The queue page.
pub async fn page(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Result<Response, PageError> {
    let person = &viewer.0;
    let filters = Filters::read(&q);
    let after = app.store.last_event_id().await?;
    let content = region(&app, &filters, &person.name).await?;
    let device_ids: Vec<&str> = app.devices.iter().map(|d| d.id.as_str()).collect();
    let body = html! {
        h1 { "Cut queue" }
        form.filters method="get" action="/" aria-label="Filter the jobs" {
            label.check for="f-mine" {
                input #f-mine type="checkbox" name="mine" value="1" checked[filters.mine];
                "Only my jobs"
            }
            div.field {
                label for="f-state" { "State" }
                select #f-state name="state" {
                    option value="" selected[filters.state.is_empty()] { "Any state" }
                    option value="open" selected[filters.state == "open"] { "Not finished" }
                    @for s in JobState::ALL {
                        option value=(s.as_str()) selected[filters.state == s.as_str()] { (s.as_str()) }
                    }
                }
            }
            div.field {
                label for="f-device" { "Device" }
                select #f-device name="device" {
                    option value="" selected[filters.device.is_empty()] { "Any device" }
                    @for id in &device_ids {
                        option value=(id) selected[filters.device == *id] { (id) }
                    }
                }
            }
            button.secondary type="submit" { "Apply" }
            @if filters != Filters::default() { a href="/" { "Clear the filters" } }
        }
        div #queue data-live=(fragment_url(&filters)) {
            (content)
        }
    };
    Ok(html_response(
        StatusCode::OK,
        Page {
            title: "Cut queue".into(),
            viewer: Some(person),
            section: Section::Queue,
            after: Some(after),
            body,
        }
        .render(),
    ))
}

/// The table alone, for the live region.
pub async fn fragment(
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Result<Response, PageError> {
    let filters = Filters::read(&q);
    Ok(html_response(
        StatusCode::OK,
        region(&app, &filters, &viewer.0.name).await?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_read_and_write_the_same_query() {
        let q: BTreeMap<String, String> = [("mine", "on"), ("state", "ready"), ("device", "sim a")]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        let f = Filters::read(&q);
        assert_eq!(f.query(), "mine=1&state=ready&device=sim%20a");
        let filter = f.store_filter("ana");
        assert_eq!(filter.states, [JobState::Ready]);
        assert_eq!(filter.owner.as_deref(), Some("ana"));
        let nonsense: BTreeMap<String, String> = [("state".to_string(), "<b>".to_string())].into();
        assert_eq!(Filters::read(&nonsense), Filters::default());
    }
}
