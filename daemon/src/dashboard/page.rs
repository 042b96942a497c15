//! The page shell (head, top bar, navigation) and the small pieces every page shares: state badges, progress bars,
//! error pages.

use crate::error::Error;
use crate::model::{Job, JobState, Person, Role};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use maud::{html, Markup, DOCTYPE};

/// Which part of the site a page belongs to (its navigation item is marked current).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Section {
    /// The queue.
    Queue,
    /// Submitting a mold.
    Submit,
    /// The devices.
    Devices,
    /// A job's page (no navigation item).
    Job,
    /// The login page.
    Login,
}

/// A whole page.
pub struct Page<'a> {
    /// The `<title>` and the first heading's text.
    pub title: String,
    /// Who is looking (absent on the login page).
    pub viewer: Option<&'a Person>,
    /// The navigation item.
    pub section: Section,
    /// For live pages: the last stored event id when the page was made, where its event stream starts.
    pub after: Option<i64>,
    /// The content of `<main>`.
    pub body: Markup,
}

impl Page<'_> {
    /// The HTML.
    pub fn render(self) -> Markup {
        let nav = [
            (Section::Queue, "/", "Queue"),
            (Section::Submit, "/submit", "Submit a mold"),
            (Section::Devices, "/devices", "Devices"),
        ];
        html! {
            (DOCTYPE)
            html lang="en" {
                head {
                    meta charset="utf-8";
                    meta name="viewport" content="width=device-width, initial-scale=1";
                    meta name="color-scheme" content="light";
                    title { (self.title) " · FoldMold" }
                    link rel="stylesheet" href="/dashboard/assets/app.css";
                    link rel="icon" type="image/svg+xml" href="/dashboard/assets/icon.svg";
                }
                body data-after=[self.after] {
                    a.skip href="#main" { "Skip to the content" }
                    header.top {
                        div.in {
                            a.brand href="/" { "Fold" span { "Mold" } }
                            @if let Some(p) = self.viewer {
                                nav aria-label="Main" {
                                    ul {
                                        @for (section, href, label) in nav {
                                            li { a href=(href) aria-current=[(section == self.section).then_some("page")] { (label) } }
                                        }
                                    }
                                }
                                div.who {
                                    span { strong { (p.name) } " · " (p.role) }
                                    form.inline method="post" action="/logout" {
                                        button.secondary type="submit" { "Log out" }
                                    }
                                }
                            }
                        }
                    }
                    main #main { (self.body) }
                    script src="/dashboard/assets/app.js" defer {}
                }
            }
        }
    }
}

/// An HTML response with a status.
pub fn html_response(status: StatusCode, markup: Markup) -> Response {
    (
        status,
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        markup.into_string(),
    )
        .into_response()
}

/// A page that only says something (an error, a refusal).
pub fn message(status: StatusCode, title: &str, text: &str) -> Response {
    let page = Page {
        title: title.to_string(),
        viewer: None,
        section: Section::Job,
        after: None,
        body: html! {
            h1 { (title) }
            div.alert.error role="alert" { p { (text) } }
            p.actions {
                a.button href="/" { "Back to the queue" }
                a.button.secondary href="/login" { "Log in as someone else" }
            }
        },
    };
    html_response(status, page.render())
}

/// An error of a dashboard request, shown as a page with the error's status (403 for a role that may not, 404, ...).
#[derive(Debug)]
pub struct PageError(pub Error);

impl From<Error> for PageError {
    fn from(e: Error) -> Self {
        PageError(e)
    }
}

impl From<crate::store::StoreError> for PageError {
    fn from(e: crate::store::StoreError) -> Self {
        PageError(e.into())
    }
}

impl IntoResponse for PageError {
    fn into_response(self) -> Response {
        let (status, _) = self.0.status();
        if status == StatusCode::INTERNAL_SERVER_ERROR {
            tracing::error!("dashboard: {}", self.0);
        }
        let title = match status {
            StatusCode::FORBIDDEN => "Not allowed",
            StatusCode::NOT_FOUND => "Not found",
            StatusCode::CONFLICT => "Not now",
            StatusCode::PAYLOAD_TOO_LARGE => "Too large",
            StatusCode::SERVICE_UNAVAILABLE => "Device not available",
            StatusCode::TOO_MANY_REQUESTS => "Too many jobs",
            StatusCode::UNAUTHORIZED => "Log in first",
            s if s.is_server_error() => "Something went wrong",
            _ => "That did not work",
        };
        message(status, title, &self.0.to_string())
    }
}

/// A job state as a badge: a colour, a symbol and the name.
pub fn state_badge(state: &str) -> Markup {
    html! { span class={ "badge s-" (state) } data-state=(state) { (state) } }
}

/// What the queue and the job page call a job: its mesh's file name.
pub fn job_name(job: &Job) -> String {
    match &job.mesh {
        Some(m) => m.file.clone(),
        None => "pattern upload".to_string(),
    }
}

/// The sheet (1-based) a cutting job is on and how far into it, from its overall progress.
pub fn sheet_at(job: &Job) -> (i64, i64, f64) {
    let pages = job.pages.unwrap_or(1).max(1);
    let done = job.progress.clamp(0.0, 1.0) * pages as f64;
    let page = (done.floor() as i64).clamp(0, pages - 1);
    (page + 1, pages, (done - page as f64).clamp(0.0, 1.0))
}

/// A progress bar for a generating or cutting job (updated live by the page's script), or nothing. A cut shows
/// the sheet it is on ("Sheet 2 of 8"), how far into that sheet, and the time left for the sheet and for the job.
pub fn job_progress(job: &Job) -> Markup {
    match job.state {
        JobState::Generating => html! {
            div.progress.generating data-progress-job=(job.id) {
                progress aria-label={ "Making the pattern of job " (job.id) } { "making the pattern" }
                span.left { "making the pattern…" }
            }
        },
        JobState::Cutting => {
            let (sheet, sheets, fraction) = sheet_at(job);
            let pct = (fraction * 100.0).round();
            let overall = (job.progress.clamp(0.0, 1.0) * 100.0).round();
            html! {
                div.progress data-progress-job=(job.id) data-progress=(job.progress) {
                    div.bar-row {
                        span.sheet-of { "Sheet " span.sheet-n { (sheet) } " of " (sheets) }
                        progress max="1" value=(fraction) aria-label={ "Progress of the sheet being cut, job " (job.id) } { (pct) "%" }
                        span.pct { (pct) "%" }
                    }
                    div.times {
                        span.left { @if job.paused { "paused" } @else { "" } }
                        span.job-left { "job " span.job-pct { (overall) "%" } }
                    }
                }
            }
        }
        _ => html! {},
    }
}

/// A destructive action behind a confirmation: a button that opens a short form saying what will happen, asking
/// why (kept in the job's history) and for a tick, then the real button. Without the tick the browser does not
/// send it, and the server asks again.
pub struct Confirm<'a> {
    /// The form's target (`/jobs/12/cancel`).
    pub action: String,
    /// Where to go afterwards.
    pub back: &'a str,
    /// The opening button's words ("Cancel the job…").
    pub open: &'a str,
    /// `data-action` of the opening button (`cancel`, `stop-sheet`).
    pub name: &'a str,
    /// What will happen, in plain words.
    pub consequence: String,
    /// The tick box's words.
    pub tick: String,
    /// The final button's words.
    pub button: String,
    /// Extra hidden fields.
    pub hidden: &'a [(&'a str, &'a str)],
    /// Whether this is an operator-only action (marked `op-action`).
    pub operator: bool,
    /// Whether to ask why (kept with the job).
    pub ask_why: bool,
}

impl Confirm<'_> {
    /// The markup.
    pub fn render(&self, open: bool) -> Markup {
        html! {
            details.confirm data-confirm=(self.name) open[open] {
                summary.button.danger role="button" data-action=[self.operator.then_some(self.name)]
                    data-owner-action=[(!self.operator).then_some(self.name)] { (self.open) }
                form.stack.confirm-form.op-action[self.operator] method="post" action=(self.action) {
                    input type="hidden" name="back" value=(self.back);
                    input type="hidden" name="confirm_form" value="1";
                    @for (k, v) in self.hidden { input type="hidden" name=(k) value=(v); }
                    p { (self.consequence) }
                    @if self.ask_why { div.field {
                        label for={ "why-" (self.name) } { "Why? " span.hint { "(shown on the job's page and in its history)" } }
                        input #{ "why-" (self.name) } type="text" name="reason" maxlength="500" autocomplete="off";
                    } }
                    label.check {
                        input type="checkbox" name="confirm" value="1" required;
                        (self.tick)
                    }
                    div.actions { button.danger type="submit" data-confirmed=(self.name) { (self.button) } }
                }
            }
        }
    }
}

/// Whether the person is an operator (or above).
pub fn is_operator(p: &Person) -> bool {
    p.role >= Role::Operator
}

/// A timestamp as `YYYY-MM-DD HH:MM:SS` (UTC).
pub fn when(ts: &str) -> String {
    let t = ts.replace('T', " ");
    t.split('.')
        .next()
        .unwrap_or(&t)
        .trim_end_matches('Z')
        .to_string()
        + " UTC"
}

/// The `<time>` of a timestamp.
pub fn time_tag(ts: &str) -> Markup {
    html! { time datetime=(ts) { (when(ts)) } }
}
