//! `/jobs/{id}`: one job's sheets, counts, warnings, history and downloads, with the controls its viewer may use;
//! the sheet previews and downloads behind the cookie.

use super::page::{
    self, html_response, is_operator, job_name, job_progress, state_badge, time_tag, Confirm, Page,
    PageError, Section,
};
use super::session::Viewer;
use super::sheets::{self, Summary};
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
/// Resolution of an enlarged sheet.
const LARGE_DPI: f64 = 150.0;

/// A job id from the path (a 404 when it is not a number).
pub fn job_id(text: &str) -> Result<i64, Error> {
    text.parse::<i64>()
        .map_err(|_| Error::NotFound(format!("there is no job {text:?}: job ids are numbers")))
}

fn setting<'a>(job: &'a Job, key: &str) -> Option<&'a serde_json::Value> {
    job.settings.get(key).filter(|v| !v.is_null())
}

/// The job's sheet: the one its settings asked for, or for a submitted pattern the pattern's own; `—` when
/// neither is known.
pub fn sheet_name(job: &Job, summary: Option<&Summary>) -> String {
    match (setting(job, "sheet"), summary) {
        (Some(serde_json::Value::String(s)), _) => s.clone(),
        (_, Some(s)) if !s.sheet.is_empty() => s.sheet.clone(),
        _ => "\u{2014}".into(),
    }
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

/// A warning code in plain words, as a group heading.
fn warning_heading(code: &str) -> String {
    let known = match code {
        "tab-shortened" => "Glue tabs made shorter to fit",
        "tab-dropped" => "Glue tabs left out",
        "joint-too-short" => "Seams too short for their joinery",
        "joint-features-left-out" => "Joinery left out on some seams",
        "joint-fallback" => "Simpler joinery used on some seams",
        "fold-too-sharp" => "Folds sharper than the material bends well",
        "valley-folds" => "Valley folds (fold away from the printed side)",
        "piece-too-thin" => "Pieces thin enough to tear",
        "island-much-larger" => "One piece much larger than the rest",
        "split-faces" => "Faces split between pieces",
        "several-components" => "The model is in several parts",
        "non-manifold-edges" => "Edges shared by more than two faces",
        "non-orientable" => "A surface with no inside and outside",
        "inconsistent-winding" | "flipped-normals" => "Faces turned inside out (fixed)",
        "duplicate-faces" => "Duplicate faces (removed)",
        "degenerate-faces" => "Faces without area (removed)",
        "compensation-reduced" => "Less cavity compensation than asked in places",
        "top-opening" | "no-top-opening" => "The opening to pour through",
        "keep-edge-impossible" => "Edges that could not stay uncut",
        "rib-not-slidable" => "Ribs that do not slide into their slots",
        "rib-degenerate" | "rib-open-section" => "Ribs left out",
        "rib-too-weak" => "Weak ribs",
        "rib-misses-mold" => "Ribs that miss the mold",
        "faces-not-reached" => "Fewer faces merged than asked",
        "many-pieces" => "Many pieces to glue",
        "detail-limited" => "Simplified further than asked, for the material",
        "detail-too-fine" => "Faces smaller than the material folds",
        "small-parts-left-out" => "Parts too small to fold left out",
        "flat-fins-left-out" => "Flat fins left out",
        "compensation-dropped" => "Made without cavity compensation",
        "unknown-group" => "Unknown material groups",
        _ => "",
    };
    if !known.is_empty() {
        return known.to_string();
    }
    let words = code.replace(['-', '_'], " ");
    let mut c = words.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => "Other".into(),
    }
}

/// The warnings grouped by kind, each group a heading in plain words with its count; the messages inside.
fn warning_list(job: &Job) -> Markup {
    let mut groups: Vec<(String, Vec<&serde_json::Value>)> = Vec::new();
    for w in &job.warnings {
        let code = w.get("code").and_then(|c| c.as_str()).unwrap_or("");
        match groups.iter_mut().find(|(c, _)| c == code) {
            Some((_, items)) => items.push(w),
            None => groups.push((code.to_string(), vec![w])),
        }
    }
    // What changes the whole mold comes first.
    let first = |code: &str| {
        !matches!(
            code,
            "many-pieces" | "compensation-dropped" | "detail-too-fine"
        )
    };
    groups.sort_by_key(|(code, _)| first(code));
    html! {
        @if job.warnings.is_empty() {
            @if job.pages.is_some() { p { "No warnings." } }
        } @else {
            div.warnings {
                @for (code, items) in &groups {
                    details.warning-group data-code=(code) open[groups.len() == 1] {
                        summary { (warning_heading(code)) " " span.count { "(" (items.len()) ")" } }
                        ul {
                            @for w in items {
                                li {
                                    @if let Some(piece) = w.get("piece").and_then(|p| p.as_str()) { strong { "Piece " (piece) ": " } }
                                    (form_words(w.get("message").and_then(|m| m.as_str()).unwrap_or("")))
                                }
                            }
                        }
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
        div.scroll {
            table.history {
                caption { "Who did what" }
                thead { tr { th scope="col" { "When" } th scope="col" { "Who" } th scope="col" { "What" } } }
                tbody {
                    @for e in events.iter().rev() {
                        tr { td { (time_tag(&e.at)) } td { (e.actor) } td { (event_text(e)) } }
                    }
                }
            }
        }
    }
}

/// The sheet a job cuts next (0-based): the one it asked for in a queue, otherwise the first uncut one.
fn next_page(job: &Job) -> i64 {
    sheets::next_page(job)
}

/// The material of the job's sheet `page` (0-based): the pattern's, sheet by sheet, or the job's own.
pub fn sheet_material(job: &Job, summary: Option<&Summary>, page: i64) -> String {
    match summary {
        Some(s) => s.material_of(page).to_string(),
        None => material_of(job),
    }
}

/// The start form of one device (an idle one whose turn the job is): the sheet's material, its preset settings,
/// the "material loaded" tick and the start button. Used on the job page and inline on the device panel.
pub fn start_form(
    job: &Job,
    summary: Option<&Summary>,
    view: &DeviceView,
    back: &str,
    settings_open: bool,
) -> Markup {
    let pages = job.pages.unwrap_or(0);
    let page = next_page(job);
    let material = sheet_material(job, summary, page);
    let sheet = sheet_name(job, summary);
    html! {
        form.op-action.stack.start-form method="post" action={ "/jobs/" (job.id) "/cut" } data-start-form=(job.id) {
            input type="hidden" name="device" value=(view.id);
            input type="hidden" name="back" value=(back);
            p.next-sheet { "Sheet " strong { (page + 1) } " of " (pages) " is next. "
                strong.load { (sheets::load_words(&sheet, &material)) } "." }
            details open[settings_open] {
                summary { "Cutter settings for " (material) }
                (tools::table_for(&material, view))
                label.check {
                    input type="checkbox" name="device_defaults" value="1";
                    "Use the device's defaults instead of the material's"
                }
                (tools::table(&view.tools, "Device defaults"))
            }
            label.check.loaded {
                input type="checkbox" name="material_loaded" value="1" required;
                "The " (material) " sheet is loaded on " (view.id) " and aligned"
            }
            div.actions { button type="submit" { "Start sheet " (page + 1) " on " (view.id) } }
        }
    }
}

fn start_forms(job: &Job, summary: Option<&Summary>, devices: &[DeviceView]) -> Markup {
    let page = next_page(job);
    let material = sheet_material(job, summary, page);
    let back = format!("/jobs/{}", job.id);
    html! {
        section #start aria-labelledby="start-h" {
            h2 #start-h { "Start the cut" }
            p { "A busy device keeps the job in its queue until its turn." }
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
                            (start_form(job, summary, view, &back, true))
                        } @else if let Some(at) = waiting_here {
                            p { "Waiting in " (view.id) "'s queue: " strong { "number " (at + 1) } " of " (view.queue.len()) "." }
                            (action_button(job.id, "unqueue", "Take it out of the queue", "secondary", &back))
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

/// The confirmations of "stop this sheet" and "cancel the job" for a job, as the viewer may use them.
pub fn stop_controls(job: &Job, viewer: &Person, back: &str, open: Option<&str>) -> Markup {
    let operator = is_operator(viewer);
    let pages = job.pages.unwrap_or(0);
    let cut = job.pages_cut;
    let action = format!("/jobs/{}/cancel", job.id);
    let cut_words = if pages > 0 {
        let are = if pages == 1 { "sheet is" } else { "sheets are" };
        format!(" {cut} of {pages} {are} cut; they stay cut, the rest will not be.")
    } else {
        String::new()
    };
    let cancellable = matches!(
        job.state,
        JobState::Queued | JobState::Generating | JobState::Ready | JobState::Interrupted
    ) && (operator || job.owner == viewer.name);
    html! {
        @if operator && job.state == JobState::Cutting {
            @let (sheet, sheets, _) = page::sheet_at(job);
            (Confirm {
                action: action.clone(),
                back,
                open: "Stop this sheet…",
                name: "stop-sheet",
                consequence: format!("The cutter stops sheet {sheet} of {sheets} and lifts its tool. The sheet is left partly cut; the job stays, and you cut sheet {sheet} again on a fresh sheet, or cancel the job then."),
                tick: format!("Yes, stop sheet {sheet} of job {}", job.id),
                button: format!("Stop sheet {sheet}"),
                hidden: &[("only_sheet", "1")],
                operator: true,
                ask_why: true,
            }.render(open == Some("stop-sheet")))
            (Confirm {
                action: action.clone(),
                back,
                open: "Cancel the job…",
                name: "cancel",
                consequence: format!("The cutter stops now and the whole job {} is cancelled: it cannot be cut again without submitting it again.{cut_words}", job.id),
                tick: format!("Yes, cancel all of job {}", job.id),
                button: format!("Cancel job {}", job.id),
                hidden: &[],
                operator: true,
                ask_why: true,
            }.render(open == Some("cancel")))
        }
        @if cancellable {
            (Confirm {
                action: action.clone(),
                back,
                open: "Cancel this job…",
                name: "cancel",
                consequence: format!("Job {} is cancelled: nothing more is made or cut of it.{cut_words}", job.id),
                tick: format!("Yes, cancel job {}", job.id),
                button: format!("Cancel job {}", job.id),
                hidden: &[],
                operator,
                ask_why: true,
            }.render(open == Some("cancel")))
        }
    }
}

fn controls(
    job: &Job,
    viewer: &Person,
    devices: &[DeviceView],
    summary: Option<&Summary>,
) -> Markup {
    let operator = is_operator(viewer);
    let back = format!("/jobs/{}", job.id);
    html! {
        div.actions.job-actions {
            @if operator && job.state == JobState::Cutting {
                div.actions.op-controls aria-label="Cut controls" {
                    @if job.paused {
                        (action_button(job.id, "resume", "Resume", "", &back))
                    } @else {
                        (action_button(job.id, "pause", "Pause", "secondary", &back))
                    }
                }
            }
            (stop_controls(job, viewer, &back, None))
        }
        @if (operator || job.owner == viewer.name) && matches!(job.state, JobState::Failed | JobState::Cancelled | JobState::Done) {
            div.actions.after-actions {
                @if job.mesh.is_some() {
                    a.button href={ "/submit?from=" (job.id) } data-owner-action="edit" { "Edit the settings and submit again" }
                    @if job.state == JobState::Failed {
                        form.inline method="post" action={ "/jobs/" (job.id) "/retry" } {
                            button.secondary type="submit" data-owner-action="retry" { "Try again as it was" }
                        }
                    }
                }
                (Confirm {
                    action: format!("/jobs/{}/delete", job.id),
                    back: "/",
                    open: "Delete this job…",
                    name: "delete",
                    consequence: format!("Job {} and its files are deleted for good; its history stays in the workshop's log.", job.id),
                    tick: format!("Yes, delete job {}", job.id),
                    button: format!("Delete job {}", job.id),
                    hidden: &[],
                    operator: false,
                    ask_why: false,
                }.render(false))
            }
        }
        @if operator && matches!(job.state, JobState::Ready | JobState::Interrupted) && job.pages.unwrap_or(0) > 0 {
            (start_forms(job, summary, devices))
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

/// What the job's state means for the maker and operator, in one plain statement with what to do.
fn status(job: &Job, summary: Option<&Summary>, size: Option<[f64; 3]>) -> Markup {
    let pages = job.pages.unwrap_or(0);
    let sheet = sheet_name(job, summary);
    html! {
        @match job.state {
            JobState::Queued => { div.alert.status role="status" { strong { "Waiting for a pattern maker" } "It starts as soon as one is free." } }
            JobState::Generating => { div.alert.status role="status" { strong { "Making the pattern" } "This takes from seconds to a few minutes." (job_progress(job)) } }
            JobState::Cutting => {
                @let (n, m, _) = page::sheet_at(job);
                div.alert.status.cutting role="status" {
                    strong { "Cutting sheet " (n) " of " (m) @if let Some(d) = &job.device { " on " (d) } @if job.paused { " (paused)" } }
                    (job_progress(job))
                }
            }
            JobState::Ready if job.pages_cut > 0 => {
                @let page = next_page(job);
                div.alert.ok.status role="status" {
                    strong { (job.pages_cut) " of " (pages) " sheets cut; sheet " (page + 1) " is next" }
                    (sheets::load_words(&sheet, &sheet_material(job, summary, page))) ", then start it."
                }
            }
            JobState::Ready => {
                div.alert.ok.status role="status" {
                    strong { "Ready to cut: " (pages) " " @if pages == 1 { "sheet" } @else { "sheets" } }
                    "An operator starts it on a device."
                }
            }
            JobState::Interrupted => {
                @let page = next_page(job);
                div.alert.warn.status role="alert" data-interrupted="1" {
                    strong { "Interrupted: sheet " (page + 1) " of " (pages) " is partly cut" }
                    // A stop by someone is said below (who, when, why); other interruptions say what happened.
                    @if let (Some(e), None) = (&job.error, &job.stop) { p { (e) } }
                    p { "What to do: take the partly cut sheet off the device, " (lower_first(&sheets::load_words(&sheet, &sheet_material(job, summary, page))))
                        ", then start sheet " (page + 1) " again below; or cancel the job."
                        @if let Some(slot) = &job.queue { " It keeps its place: number " (slot.position) " in " (slot.device) "'s queue." } }
                }
            }
            JobState::Done => { div.alert.ok.status role="status" { strong { @if pages == 1 { "The sheet is cut" } @else { "All " (pages) " sheets are cut" } } "Fold and glue the pieces; the 3D view and the sheet previews show where each goes." } }
            JobState::Failed => {
                div.alert.error.status role="alert" {
                    strong { "The pattern could not be made" }
                    @if let Some(e) = &job.error { p.error-words { (upper_first(&form_words(e))) } }
                    @if let Some([x, y, z]) = size {
                        @let fit = setting(job, "fit_size").and_then(|v| v.as_f64());
                        p.model-size { "The model as uploaded is " (format!("{x:.1} × {y:.1} × {z:.1}")) " (file units, read as mm)"
                            @if let Some(f) = fit { ", fitted to " (f) " mm" } @else { ", with no \u{201c}Fit to size\u{201d}" } "."
                            @if fit.is_none() && x.max(y).max(z) < 30.0 { " That is very small for a mold: submit it again with a \u{201c}Fit to size (mm)\u{201d}, e.g. 150." } }
                    }
                }
            }
            JobState::Cancelled => {
                div.alert.status.cancelled role="status" data-stopped-by=[job.stop.as_ref().map(|s| s.by.as_str())] {
                    @if let Some(stop) = &job.stop {
                        strong { "Cancelled by " (stop.by) " " (time_tag(&stop.at)) }
                        @if let Some(r) = &stop.reason { p.reason { "Why: " (r) } } @else { p.reason { "No reason given." } }
                    } @else {
                        strong { "Cancelled" }
                    }
                    @if pages > 0 { p { (job.pages_cut) " of " (pages) @if pages == 1 { " sheet had" } @else { " sheets had" } " been cut." } }
                }
            }
        }
        @if let (Some(stop), JobState::Interrupted) = (&job.stop, job.state) {
            p.stopped-by data-stopped-by=(stop.by) { "Stopped by " strong { (stop.by) } " " (time_tag(&stop.at))
                @if let Some(r) = &stop.reason { ": " (r) } }
        }
        // An interrupted job keeps its place in its device's queue: its own statement says what to do, once.
        @if let (Some(slot), false) = (&job.queue, job.state == JobState::Interrupted) {
            div.alert.warn role="status" { strong { "Waiting for " (slot.device) } "Number " (slot.position) " in its cut queue." }
        }
        @if job.state == JobState::Ready {
            @if let Some(e) = &job.error { div.alert.error role="alert" { strong { "The last cut did not start" } (e) } }
        }
    }
}

/// `the model is …` → `The model is …`: a message from the pattern maker as a sentence on the page.
fn upper_first(text: &str) -> String {
    let mut c = text.chars();
    c.next().map_or_else(String::new, |f| {
        f.to_uppercase().collect::<String>() + c.as_str()
    })
}

/// `Load an A4 sheet` → `load an A4 sheet`: only the first letter (the sheet's name keeps its capitals).
fn lower_first(text: &str) -> String {
    let mut c = text.chars();
    c.next().map_or_else(String::new, |f| {
        f.to_lowercase().collect::<String>() + c.as_str()
    })
}

/// A pattern maker's error in the words of the submit form: the command line's flags, which the form does not
/// have, become what to do on the form.
pub fn form_words(message: &str) -> String {
    const WORDS: [(&str, &str); 12] = [
        (
            "detail coarse, or a larger max_deviation",
            "\u{201c}Detail\u{201d}: coarse",
        ),
        ("fit_size", "\u{201c}Fit to size (mm)\u{201d}"),
        ("--fit-size", "\u{201c}Fit to size (mm)\u{201d}"),
        ("--fit-height", "\u{201c}Fit to size (mm)\u{201d}"),
        ("--scale", "\u{201c}Fit to size (mm)\u{201d}"),
        ("--units", "\u{201c}Fit to size (mm)\u{201d}"),
        ("--faces", "a coarser \u{201c}Detail\u{201d}"),
        ("--facet-size", "a coarser \u{201c}Detail\u{201d}"),
        ("--no-compensation", "a thinner material"),
        ("--seam-angle", "another joint choice"),
        ("--open-faces", "a closed mesh"),
        ("--sheet", "\u{201c}Sheet\u{201d}"),
    ];
    let mut out = message.to_string();
    for (flag, words) in WORDS {
        out = out.replace(&format!("({flag})"), &format!("({words})"));
        out = out.replace(&format!("`{flag}`"), words);
        out = out.replace(flag, words);
    }
    // Several flags become the same words: say them once ("(--scale, --fit-size)" → "(“Fit to size (mm)”)").
    for (_, words) in WORDS {
        for sep in [", ", " or "] {
            let twice = format!("{words}{sep}{words}");
            while out.contains(&twice) {
                out = out.replace(&twice, words);
            }
        }
    }
    out
}

/// The size of the uploaded model in its file's units, `x × y × z`, for a failed job's page (the size is often
/// why: a mesh in metres read as millimetres is a 2 mm mold).
async fn model_size(app: &State, job: &Job) -> Option<[f64; 3]> {
    let mesh = job.mesh.clone()?;
    if mesh.bytes > 64 << 20 {
        return None;
    }
    let bytes = app.upload_bytes(&mesh.sha256).await.ok()?;
    tokio::task::spawn_blocking(move || {
        let raw = foldmold_core::mesh::parse(&mesh.file, &bytes).ok()?;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &raw.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let size = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        size.iter().all(|v| v.is_finite()).then_some(size)
    })
    .await
    .ok()?
}

fn number(v: Option<f64>) -> Option<f64> {
    v.filter(|v| v.is_finite())
}

/// The materials of a pattern's sheets, each once: `kraft-board, cardboard`.
fn materials_of(s: &Summary) -> String {
    let mut names: Vec<&str> = Vec::new();
    for sheet in &s.sheets {
        if !names.contains(&sheet.material.as_str()) {
            names.push(&sheet.material);
        }
    }
    names.join(", ")
}

/// The numbers a maker cares about: sheets, cut, cavity volume, cut length, paper use.
fn key_numbers(job: &Job, summary: Option<&Summary>) -> Markup {
    let report = job.report.as_ref();
    let get = |k: &str| number(report.and_then(|r| r.get(k)).and_then(|v| v.as_f64()));
    let cavity = get("cavity_volume_mm3");
    let cut_mm = get("cut_mm").or(summary.map(|s| s.cut_mm));
    let score_mm = get("score_mm").or(summary.map(|s| s.score_mm));
    let used = get("utilisation");
    let pages = job.pages;
    html! {
        dl.facts.key {
            div { dt { "Sheets" } dd #sheets-count { @if let Some(p) = pages { (p) } @else { "—" } } }
            div { dt { "Cut so far" } dd #cut-count { (job.pages_cut) " of " @if let Some(p) = pages { (p) } @else { "—" } } }
            div { dt { "Cavity volume" } dd #cavity { @if let Some(v) = cavity { (format!("{:.0}", v / 1000.0)) " ml" } @else { "—" } } }
            div { dt { "Cut length" } dd #cut-length { @if let Some(v) = cut_mm { (format!("{:.1}", v / 1000.0)) " m" } @else { "—" }
                @if let Some(v) = score_mm { span.sub { " + " (format!("{:.1}", v / 1000.0)) " m scored" } } } }
            div { dt { "Paper use" } dd #paper-use { @if let Some(u) = used { (format!("{:.0}", u * 100.0)) " % of the sheets" } @else { "—" } } }
            div { dt { "Material" } dd { @match summary {
                Some(s) if s.mixed() => (materials_of(s)),
                _ => (material_of(job)),
            } } }
        }
    }
}

fn downloads(job: &Job) -> Markup {
    html! {
        section.downloads aria-labelledby="downloads-h" {
            h2 #downloads-h { "Downloads" }
            ul.download-list {
                li { a.button.secondary href={ "/jobs/" (job.id) "/files/pattern.pdf" } download { "PDF" } span.hint { "print at true size" } }
                li { a.button.secondary href={ "/jobs/" (job.id) "/files/pattern.svg" } download { "SVG" } span.hint { "Inkscape, Cricut, LightBurn" } }
                li { a.button.secondary href={ "/jobs/" (job.id) "/files/pattern.dxf" } download { "DXF" } span.hint { "Silhouette Studio, LaserGRBL, LightBurn" } }
                li { a.button.secondary href={ "/jobs/" (job.id) "/files/pattern.json" } download { "JSON" } span.hint { "the pattern file" } }
            }
        }
    }
}

fn sheet_list(job: &Job, summary: Option<&Summary>) -> Markup {
    let pages = job.pages.unwrap_or(0);
    let next = (matches!(
        job.state,
        JobState::Ready | JobState::Interrupted | JobState::Cutting
    ))
    .then(|| next_page(job) + 1);
    html! {
        div.sheets {
            @for p in 1..=pages {
                @let info = summary.and_then(|s| s.sheets.get((p - 1) as usize));
                @let material = sheet_material(job, summary, p - 1);
                @let cut = p <= job.pages_cut;
                figure.sheet data-sheet=(p) data-material=(material) data-cut[cut] data-next[next == Some(p)] {
                    a.enlarge href={ "/jobs/" (job.id) "/sheets/" (p) "?large=1" } target="_blank" aria-label={ "Sheet " (p) " large" } {
                        @let [w, h] = summary.map_or([210.0, 297.0], |s| s.sheet_mm);
                        img src={ "/jobs/" (job.id) "/sheets/" (p) } alt={ "Preview of sheet " (p) " of " (pages) } loading="lazy"
                            width=(w.round().max(1.0)) height=(h.round().max(1.0));
                    }
                    figcaption {
                        span.sheet-title { "Sheet " (p) " of " (pages) }
                        @if cut { " " span.badge.s-done { "cut" } }
                        @else if next == Some(p) { " " span.badge.s-ready { "next" } }
                        br;
                        span.material { (material) }
                        @if let Some(i) = info {
                            span.pieces {
                                " · "
                                @if i.islands > 0 { (i.islands) @if i.islands == 1 { " skin piece" } @else { " skin pieces" } }
                                @if i.islands > 0 && i.ribs > 0 { ", " }
                                @if i.ribs > 0 { (i.ribs) @if i.ribs == 1 { " rib" } @else { " ribs" } }
                            }
                            @if !i.pieces.is_empty() {
                                br;
                                span.piece-ids {
                                    @for (k, id) in i.pieces.iter().enumerate() {
                                        @if k > 0 { " " }
                                        button.piece type="button" data-piece=(id) { (id) }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}

fn body(
    job: &Job,
    events: &[Event],
    viewer: &Person,
    devices: &[DeviceView],
    summary: Option<&Summary>,
    size: Option<[f64; 3]>,
) -> Markup {
    let pages = job.pages.unwrap_or(0);
    let islands = job
        .report
        .as_ref()
        .and_then(|r| r.get("islands"))
        .and_then(|v| v.as_u64());
    html! {
        div.job-head {
            h1 { "Job " (job.id) ": " (job_name(job)) }
            (state_badge(job.state.as_str()))
            @if job.paused { span.badge.s-paused { "paused" } }
        }
        (status(job, summary, size))
        (key_numbers(job, summary))
        @if pages > 0 { (downloads(job)) }
        (controls(job, viewer, devices, summary))
        section aria-labelledby="sheets-h" {
            h2 #sheets-h { "Sheets" }
            @if pages > 0 {
                div #model3d.model3d data-job=(job.id) hidden {}
                (sheet_list(job, summary))
            } @else if matches!(job.state, JobState::Queued | JobState::Generating) {
                p { "The pattern is being made; its sheets appear here when it is ready." }
            } @else {
                p { "This job has no pattern." }
            }
        }
        section aria-labelledby="warnings-h" {
            h2 #warnings-h { "Warnings" @if !job.warnings.is_empty() { " (" (job.warnings.len()) ")" } }
            (warning_list(job))
        }
        section aria-labelledby="details-h" {
            h2 #details-h { "Details" }
            dl.facts.details {
                div { dt { "Owner" } dd { (job.owner) } }
                div { dt { "Islands" } dd #islands-count { @if let Some(n) = islands { (n) } @else { "—" } } }
                div { dt { "Device" } dd { (job.device.as_deref().unwrap_or("—")) } }
                div { dt { "Sheet size" } dd { (sheets::sheet_label(&sheet_name(job, summary))) } }
                div { dt { "Joint" } dd { (setting_text(job, "joint").replace('_', " ")) } }
                div { dt { "Ribs" } dd { (ribs_text(job)) } }
                div { dt { "Submitted" } dd { (time_tag(&job.created_at)) } }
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
    let summary = sheets::of_job(&app, &job).await;
    let size = if job.state == JobState::Failed {
        model_size(&app, &job).await
    } else {
        None
    };
    let content = html! {
        p { a href="/" { "← The queue" } }
        div #job data-live=(live) data-live-on=(on) { (body(&job, &events, &viewer.0, &devices, summary.as_deref(), size)) }
        script src="/dashboard/assets/model3d.js" defer {}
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
    let summary = sheets::of_job(&app, &job).await;
    let size = if job.state == JobState::Failed {
        model_size(&app, &job).await
    } else {
        None
    };
    Ok(html_response(
        StatusCode::OK,
        body(&job, &events, &viewer.0, &devices, summary.as_deref(), size),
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
    // From this daemon's files, else (a shared store) the store's.
    let text = app.pattern_text(&sha).await?;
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

/// A preview of one sheet (1-based), as PNG; `?large=1` for the enlarged one a preview links to.
pub async fn sheet(
    _viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path((id, sheet)): Path<(String, String)>,
    axum::extract::Query(q): axum::extract::Query<std::collections::BTreeMap<String, String>>,
) -> Result<Response, PageError> {
    let dpi = if q.contains_key("large") {
        LARGE_DPI
    } else {
        PREVIEW_DPI
    };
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
        .render_png(&sha, Some(n - 1), dpi)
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

/// The model for the 3D view, in the compact binary form of [`super::model3d`]: every island and rib as
/// triangles in model space with its sheet; thinned for viewing above [`super::model3d::DISPLAY_TRIANGLES`].
pub async fn model(
    _viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    let (_job, text) = pattern_of(&app, &id).await?;
    let body = tokio::task::spawn_blocking(move || -> Result<Vec<u8>, Error> {
        let pattern = Pattern::from_json(&text)
            .map_err(|e| Error::Internal(format!("the stored pattern is unreadable: {e}")))?;
        drop(text);
        let shown = super::model3d::display(&pattern, super::model3d::DISPLAY_TRIANGLES);
        Ok(super::model3d::encode(&shown))
    })
    .await
    .map_err(|e| Error::Internal(e.to_string()))??;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream"),
            (header::CACHE_CONTROL, "private, max-age=86400"),
        ],
        body,
    )
        .into_response())
}

/// A download of the pattern: `pattern.pdf`, `pattern.svg`, `pattern.dxf` or `pattern.json`.
pub async fn download(
    _viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, PageError> {
    let format = match file.as_str() {
        "pattern.json" => None,
        "pattern.svg" => Some(Format::Svg),
        "pattern.dxf" => Some(Format::Dxf),
        "pattern.pdf" => Some(Format::Pdf),
        _ => {
            return Err(Error::NotFound(format!(
                "no {file:?} here: try pattern.pdf, pattern.svg, pattern.dxf or pattern.json"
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_speak_the_forms_words_not_the_command_lines() {
        let cow = "piece C has 3 sliver(s) narrower than 1 mm cut free on two sides: they may tear when cut; \
                   simplify the mesh (--faces) or add seams; or use --fit-size";
        let said = form_words(cow);
        assert!(!said.contains("--"), "{said}");
        assert!(
            said.contains("(a coarser \u{201c}Detail\u{201d})"),
            "{said}"
        );
        let many = "90 pieces to fold and glue: choose less detail (detail coarse, or a larger max_deviation) for \
                    fewer, larger pieces";
        assert_eq!(
            form_words(many),
            "90 pieces to fold and glue: choose less detail (\u{201c}Detail\u{201d}: coarse) for fewer, larger pieces"
        );
        assert!(said.contains("\u{201c}Fit to size (mm)\u{201d}"), "{said}");
        assert_eq!(form_words("nothing to change"), "nothing to change");
        // Two flags with the same words on the form are said once.
        assert_eq!(
            form_words("too large: scale the model down (--scale, --fit-size) or use a larger sheet"),
            "too large: scale the model down (\u{201c}Fit to size (mm)\u{201d}) or use a larger sheet"
        );
    }

    #[test]
    fn a_model_too_large_for_its_sheet_is_told_in_the_forms_words() {
        // The core's message for a face larger than the sheet (core/tests/bad_input.rs makes it).
        let core = "the model is too large for the sheet: it is 600 × 600 × 0 mm, and one of its faces alone \
                    (face 1 of the file) is 600 × 600 mm, more than the 281 × 281 mm a piece can take on this \
                    sheet (the sheet less its margins and room for glue tabs). Scale the model down to a fit size \
                    of at most 270 mm (--fit-size), or use a larger sheet (--sheet)";
        let said = form_words(core);
        assert!(!said.contains("--"), "{said}");
        assert!(
            said.ends_with(
                "Scale the model down to a fit size of at most 270 mm (\u{201c}Fit to size (mm)\u{201d}), or use \
                 a larger sheet (\u{201c}Sheet\u{201d})"
            ),
            "{said}"
        );
        // A pattern over the daemon's limit on paths (limits::check_made_pattern says it).
        let paths = "the pattern has 117918 paths; the limit is 100000 paths (limits.max_pattern_paths): choose \
                     less detail (detail coarse, or a larger max_deviation) for fewer, larger pieces, or ask \
                     whoever runs the daemon to raise limits.max_pattern_paths";
        assert!(
            form_words(paths).contains(
                "choose less detail (\u{201c}Detail\u{201d}: coarse) for fewer, larger pieces, or ask whoever"
            ),
            "{}",
            form_words(paths)
        );
        // A piece too large for the sheet names the fields too.
        let piece = "piece C is 300 × 120 mm with its tabs, 5.2 mm too large for the usable sheet (294.8 × 294.8 \
                     mm) in every rotation: scale the model down (--fit-size), use a larger sheet (--sheet), or \
                     add seams (--seam-angle)";
        assert_eq!(
            form_words(piece),
            "piece C is 300 × 120 mm with its tabs, 5.2 mm too large for the usable sheet (294.8 × 294.8 mm) in \
             every rotation: scale the model down (\u{201c}Fit to size (mm)\u{201d}), use a larger sheet \
             (\u{201c}Sheet\u{201d}), or add seams (another joint choice)"
        );
    }

    #[test]
    fn warning_codes_read_as_plain_words() {
        assert_eq!(
            warning_heading("tab-shortened"),
            "Glue tabs made shorter to fit"
        );
        assert_eq!(warning_heading("some-new-code"), "Some new code");
        assert_eq!(warning_heading("many-pieces"), "Many pieces to glue");
    }
}
