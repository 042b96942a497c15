//! `/api/v1/jobs`: submit, list, show, download, cut, pause, resume, cancel, delete.

use super::error::parse_json;
use super::{upload, Caller, State};
use crate::app::{require, CutRequest};
use crate::error::Error;
use crate::export::Format;
use crate::limits::WorkLimits;
use crate::model::{Event, Job, JobState, Role};
use crate::store::{JobFilter, NewJob, PatternRef};
use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Path, Query, Request};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use foldmold_core::export::ExportError;
use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A page of jobs.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct JobList {
    /// The jobs, oldest first.
    pub jobs: Vec<Job>,
    /// How many match in all.
    pub total: i64,
    /// Page size.
    pub limit: i64,
    /// Jobs skipped.
    pub offset: i64,
}

/// A job's history.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct EventList {
    /// Oldest first.
    pub events: Vec<Event>,
}

/// A ready pattern submitted as JSON.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PatternSubmission {
    /// A `foldmold.pattern/1` document.
    #[schema(value_type = Object)]
    pub pattern: serde_json::Value,
}

const MESH_EXTENSIONS: [&str; 3] = ["obj", "stl", "ply"];

fn accepted(job: Job) -> Response {
    let location = format!("/api/v1/jobs/{}", job.id);
    (
        StatusCode::ACCEPTED,
        [(header::LOCATION, location)],
        Json(job),
    )
        .into_response()
}

/// Submit a mold.
#[utoipa::path(post, path = "/api/v1/jobs", tag = "jobs",
    request_body(description = "multipart/form-data with a `mesh` file part (OBJ, STL or PLY) and a `settings` JSON part \
        (the long options of `foldmold unfold` in snake_case; `{}` for the defaults), or application/json \
        `{\"pattern\": {...}}` with a ready pattern", content = PatternSubmission),
    responses(
        (status = 202, description = "Queued (or ready, for a pattern); `Location` names the job", body = Job),
        (status = 400, body = super::ErrorBody), (status = 401, body = super::ErrorBody),
        (status = 413, body = super::ErrorBody), (status = 422, description = "A bad setting, named in `field`", body = super::ErrorBody),
        (status = 429, description = "Over the person's queued-jobs limit", body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn submit(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    request: Request,
) -> Result<Response, Error> {
    let person = caller.0;
    let content_type = request
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_ascii_lowercase();
    let limit = app.config.limits.upload_bytes_of(&person.name);
    let too_large = || {
        Error::TooLarge(format!(
            "the upload is larger than {} MiB, the limit for {} (limits.max_upload_mib); simplify or decimate \
             the mesh",
            limit >> 20,
            person.name
        ))
    };
    let request = upload::admit(&app, &person, request, limit, too_large).await?;

    if content_type.starts_with("application/json") {
        let bytes = Bytes::from_request(request, &app).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                too_large()
            } else {
                Error::BadRequest(e.body_text())
            }
        })?;
        if bytes.len() as u64 > limit {
            return Err(too_large());
        }
        // Counted before anything is built from it: a hostile document costs its bytes, not its parse.
        let limits = WorkLimits::from(&app.config.limits);
        crate::limits::prescan_submission(&bytes, &limits)?;
        let submission: PatternSubmission = parse_json(&bytes)?;
        drop(bytes);
        let text = submission.pattern.to_string();
        let pattern =
            Pattern::from_json(&text).map_err(|e| Error::invalid("pattern", e.to_string()))?;
        check_pattern(&submission.pattern, &pattern)?;
        crate::limits::check_pattern(&pattern, &limits)?;
        let json = pattern.to_json();
        app.check_storage(
            &person,
            &crate::files::sha256_hex(json.as_bytes()),
            json.len() as u64,
        )
        .await?;
        let gate = app.file_gate.clone().lock_owned().await;
        let files = app.files.clone();
        let (sha, json) =
            tokio::task::spawn_blocking(move || files.put_pattern(&json).map(|sha| (sha, json)))
                .await
                .map_err(|e| Error::Internal(e.to_string()))??;
        app.share(&sha, json.as_bytes()).await?;
        let warnings = pattern
            .warnings
            .iter()
            .filter_map(|w| serde_json::to_value(w).ok())
            .collect();
        let job = app
            .submit(NewJob {
                state: JobState::Ready,
                owner: person.name.clone(),
                mesh: None,
                settings: serde_json::json!({}),
                pattern: Some(PatternRef {
                    sha256: sha.clone(),
                    pages: pattern.pages as i64,
                    warnings,
                }),
                open_limit: Some(app.config.limits.queued_jobs_of(&person.name)),
            })
            .await;
        if job.is_err() {
            app.forget_unused(&[sha]).await;
        }
        drop(gate);
        return Ok(accepted(job?));
    }
    if !content_type.starts_with("multipart/form-data") {
        return Err(Error::UnsupportedMediaType(
            "send multipart/form-data with `mesh` and `settings` parts, or application/json with a `pattern`".into(),
        ));
    }
    let mut multipart = Multipart::from_request(request, &app)
        .await
        .map_err(|e| Error::BadRequest(e.body_text()))?;
    let form = mesh_form(&mut multipart, limit, &too_large).await;
    if form.is_err() {
        // Let the client finish sending, so it reads the answer.
        upload::drain_parts(&mut multipart).await;
    }
    let ((file, bytes), settings_text) = form?;
    let text = settings_text.unwrap_or_else(|| "{}".into());
    crate::limits::check_settings_size(text.len(), &app.config.limits)?;
    match serde_json::from_str::<serde_json::Value>(&text) {
        Ok(serde_json::Value::Object(_)) => {}
        Ok(_) if text.trim().is_empty() => {}
        Ok(_) => {
            return Err(Error::invalid(
                "settings",
                "the settings part must be a JSON object, e.g. {\"fit_size\": 150}",
            ))
        }
        Err(_) if text.trim().is_empty() => {}
        Err(e) => {
            return Err(Error::invalid(
                "settings",
                format!("the settings part is not JSON: {e}"),
            ))
        }
    }
    let settings = Settings::from_json(if text.trim().is_empty() { "{}" } else { &text })
        .map_err(|e| Error::invalid(&e.field, e.to_string()))?;
    let job = app.submit_mesh(&person, file, bytes, &settings).await?;
    Ok(accepted(job))
}

/// Reads the `mesh` and `settings` parts of a submission, together within the person's upload `limit`.
async fn mesh_form(
    multipart: &mut Multipart,
    limit: u64,
    too_large: &(dyn Fn() -> Error + Sync),
) -> Result<((String, Vec<u8>), Option<String>), Error> {
    let mut mesh: Option<(String, Vec<u8>)> = None;
    let mut settings_text: Option<String> = None;
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => return Err(too_large()),
            Err(e) => {
                return Err(Error::BadRequest(format!(
                    "the multipart body is broken: {}",
                    e.body_text()
                )))
            }
        };
        let name = field.name().unwrap_or("").to_string();
        match name.as_str() {
            "mesh" if mesh.is_some() => {
                return Err(Error::invalid(
                    "mesh",
                    "the body has two `mesh` parts: send one mesh a submission",
                ));
            }
            "settings" if settings_text.is_some() => {
                return Err(Error::invalid(
                    "settings",
                    "the body has two `settings` parts: send one",
                ));
            }
            "mesh" => {
                let file = field.file_name().map(base_name).unwrap_or_default();
                if file.is_empty() {
                    return Err(Error::invalid(
                        "mesh",
                        "the mesh part needs a file name (e.g. cup.obj)",
                    ));
                }
                let ext = file
                    .rsplit_once('.')
                    .map(|(_, e)| e.to_ascii_lowercase())
                    .unwrap_or_default();
                if !MESH_EXTENSIONS.contains(&ext.as_str()) {
                    return Err(Error::invalid(
                        "mesh",
                        format!("{file:?} is not an OBJ, STL or PLY file (by its extension)"),
                    ));
                }
                let used = settings_text.as_ref().map_or(0, String::len) as u64;
                let bytes = upload::read_part(
                    field,
                    limit.saturating_sub(used),
                    "the mesh part",
                    too_large,
                )
                .await?;
                if bytes.is_empty() {
                    return Err(Error::invalid("mesh", format!("{file} is empty")));
                }
                mesh = Some((file, bytes));
            }
            "settings" => {
                // The settings count towards the person's upload limit with the mesh.
                let used = mesh.as_ref().map_or(0, |(_, m)| m.len()) as u64;
                let bytes = upload::read_part(
                    field,
                    limit.saturating_sub(used),
                    "the settings part",
                    too_large,
                )
                .await?;
                let text = String::from_utf8(bytes).map_err(|_| {
                    Error::invalid("settings", "the settings part is not UTF-8 text")
                })?;
                settings_text = Some(text);
            }
            other => {
                return Err(Error::invalid(
                    other,
                    format!("unknown part {other:?}: send a `mesh` file and `settings` JSON"),
                ));
            }
        }
    }
    let mesh = mesh.ok_or_else(|| {
        Error::invalid(
            "mesh",
            "the `mesh` part (the OBJ, STL or PLY file) is missing",
        )
    })?;
    Ok((mesh, settings_text))
}

/// The most pages a submitted pattern may have.
const MAX_PATTERN_PAGES: usize = 1000;

/// The largest sheet side a submitted pattern may have, mm (as for the `sheet` setting).
const MAX_SHEET_MM: f64 = 10_000.0;

/// What [`Pattern::from_json`] lets through but a stored job must not hold: fields the format does not have (they
/// would be dropped without a word), sheets and points beyond any cutter, and more pages than anyone cuts.
fn check_pattern(sent: &serde_json::Value, read: &Pattern) -> Result<(), Error> {
    let written = serde_json::to_value(read).map_err(|e| Error::Internal(e.to_string()))?;
    if let Some(path) = unknown_key(sent, &written, "pattern") {
        return Err(Error::invalid(
            "pattern",
            format!("{path} is not a field of a foldmold.pattern/1 document: remove it or check its spelling"),
        ));
    }
    let (w, h) = (read.sheet.width, read.sheet.height);
    if w > MAX_SHEET_MM || h > MAX_SHEET_MM {
        return Err(Error::invalid(
            "pattern",
            format!("the sheet is {w} × {h} mm; sheets of at most {MAX_SHEET_MM} mm a side are accepted"),
        ));
    }
    // Every point on its sheet: a cutter cannot reach past it (the Cameo would clamp the path to the edge, a
    // distorted cut). A hundredth of a millimetre of rounding is let through.
    let slack = 0.01;
    for (i, p) in read.paths.iter().enumerate() {
        if let Some(pt) = p.points.iter().find(|pt| {
            !(pt[0].is_finite()
                && pt[1].is_finite()
                && (-slack..=w + slack).contains(&pt[0])
                && (-slack..=h + slack).contains(&pt[1]))
        }) {
            return Err(Error::invalid(
                "pattern",
                format!(
                    "path {i} has a point at ({}, {}) mm, off its {w} × {h} mm sheet: every point must be within \
                     0–{w} mm across and 0–{h} mm down",
                    pt[0], pt[1]
                ),
            ));
        }
    }
    if read.pages > MAX_PATTERN_PAGES {
        return Err(Error::invalid(
            "pattern",
            format!(
                "the pattern declares {} pages; at most {MAX_PATTERN_PAGES} are accepted",
                read.pages
            ),
        ));
    }
    Ok(())
}

/// The path of the first key of `sent` that did not survive reading (is absent from `read`, the document
/// written back), skipping what a writer leaves out anyway: nulls and empty lists.
fn unknown_key(sent: &serde_json::Value, read: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value;
    match (sent, read) {
        (Value::Object(s), Value::Object(r)) => s.iter().find_map(|(k, v)| match r.get(k) {
            Some(rv) => unknown_key(v, rv, &format!("{path}.{k}")),
            None if v.is_null() || v.as_array().is_some_and(Vec::is_empty) => None,
            None => Some(format!("{path}.{k}")),
        }),
        (Value::Array(s), Value::Array(r)) => s
            .iter()
            .zip(r)
            .enumerate()
            .find_map(|(i, (sv, rv))| unknown_key(sv, rv, &format!("{path}[{i}]"))),
        _ => None,
    }
}

/// The longest stored mesh file name, in characters.
const MAX_NAME_CHARS: usize = 120;

/// The name an uploaded mesh is stored and shown under: the last component of what the client sent (no
/// directories, Unix or Windows style), without control characters (NUL included), at most
/// [`MAX_NAME_CHARS`] characters with its extension kept. Empty when nothing usable is left. The name is only
/// ever data (uploads are stored by content hash), but it is shown in lists and messages.
pub(crate) fn base_name(name: &str) -> String {
    let last = name.rsplit(['/', '\\']).next().unwrap_or("");
    // Control characters, and the bidirectional controls that make a shown name read other than it is
    // (U+202E turns `cup\u{202e}jbo.exe` into `cupexe.obj` on screen).
    let clean: String = last
        .chars()
        .filter(|c| !c.is_control() && !is_bidi_control(*c))
        .collect();
    let clean = clean.trim();
    if clean == "." || clean == ".." {
        return String::new();
    }
    if clean.chars().count() <= MAX_NAME_CHARS {
        return clean.to_string();
    }
    let (stem, ext) = clean
        .rsplit_once('.')
        .filter(|(_, e)| e.chars().count() <= 8)
        .unwrap_or((clean, ""));
    if ext.is_empty() {
        return stem.chars().take(MAX_NAME_CHARS).collect();
    }
    let keep = MAX_NAME_CHARS - ext.chars().count() - 1;
    let stem: String = stem.chars().take(keep).collect();
    format!("{stem}.{ext}")
}

/// The invisible characters that reorder text around them (bidirectional embeddings, overrides, isolates and
/// marks).
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{061c}' | '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
}

fn query_i64(
    q: &BTreeMap<String, String>,
    key: &str,
    default: i64,
    min: i64,
    max: i64,
) -> Result<i64, Error> {
    match q.get(key) {
        None => Ok(default),
        Some(v) => match v.parse::<i64>() {
            Ok(n) if (min..=max).contains(&n) => Ok(n),
            _ => Err(Error::invalid(
                key,
                format!("{v:?} must be a whole number from {min} to {max}"),
            )),
        },
    }
}

/// List jobs.
#[utoipa::path(get, path = "/api/v1/jobs", tag = "jobs",
    params(("state" = Option<String>, Query, description = "Comma-separated states"),
           ("owner" = Option<String>, Query), ("device" = Option<String>, Query),
           ("limit" = Option<i64>, Query, description = "1–500, default 100"), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = JobList), (status = 401, body = super::ErrorBody), (status = 422, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn list(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Result<Json<JobList>, Error> {
    for key in q.keys() {
        if !["state", "owner", "device", "limit", "offset"].contains(&key.as_str()) {
            return Err(Error::invalid(
                key,
                format!("unknown parameter {key:?}: use state, owner, device, limit, offset"),
            ));
        }
    }
    let mut states = Vec::new();
    if let Some(text) = q.get("state") {
        for s in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let names: Vec<&str> = JobState::ALL.iter().map(|s| s.as_str()).collect();
            states.push(JobState::parse(s).ok_or_else(|| {
                Error::invalid(
                    "state",
                    format!("{s:?} is not a state: {}", names.join(", ")),
                )
            })?);
        }
    }
    let limit = query_i64(&q, "limit", 100, 1, 500)?;
    let offset = query_i64(&q, "offset", 0, 0, i64::MAX)?;
    let filter = JobFilter {
        states,
        owner: q.get("owner").cloned(),
        device: q.get("device").cloned(),
        limit,
        offset,
    };
    let (jobs, total) = app.store.jobs(&filter).await?;
    Ok(Json(JobList {
        jobs,
        total,
        limit,
        offset,
    }))
}

fn job_id(text: &str) -> Result<i64, Error> {
    text.parse::<i64>()
        .map_err(|_| Error::NotFound(format!("there is no job {text:?}: job ids are numbers")))
}

/// One job.
#[utoipa::path(get, path = "/api/v1/jobs/{id}", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 200, body = Job), (status = 401, body = super::ErrorBody), (status = 404, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn show(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<Job>, Error> {
    Ok(Json(app.job(job_id(&id)?).await?))
}

/// A job's history (who did what, when).
#[utoipa::path(get, path = "/api/v1/jobs/{id}/events", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 200, body = EventList), (status = 404, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn history(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<EventList>, Error> {
    let id = job_id(&id)?;
    let events = app.store.job_events(id).await?;
    if events.is_empty() {
        return Err(Error::NotFound(format!("there is no job {id}")));
    }
    Ok(Json(EventList { events }))
}

/// Delete a job (its owner or an operator; not while cutting).
#[utoipa::path(delete, path = "/api/v1/jobs/{id}", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 204), (status = 403, body = super::ErrorBody), (status = 404, body = super::ErrorBody),
        (status = 409, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn delete(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<StatusCode, Error> {
    app.delete(&caller.0, job_id(&id)?).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// Download the pattern: `pattern.json`, `pattern.svg`, `pattern.dxf`, `pattern.pdf` or `pattern.png` (`?dpi=`).
#[utoipa::path(get, path = "/api/v1/jobs/{id}/{file}", tag = "jobs",
    params(("id" = i64, Path), ("file" = String, Path, description = "pattern.json, pattern.svg, pattern.dxf, pattern.pdf or pattern.png"),
           ("dpi" = Option<f64>, Query, description = "PNG resolution, 10–1200, default 96"),
           ("page" = Option<usize>, Query, description = "PNG: one page (0-based) instead of all")),
    responses((status = 200, description = "The file"), (status = 404, body = super::ErrorBody),
        (status = 409, description = "No pattern yet", body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn download(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path((id, file)): Path<(String, String)>,
    Query(q): Query<BTreeMap<String, String>>,
) -> Result<Response, Error> {
    let format = match file.as_str() {
        "pattern.json" => None,
        "pattern.svg" => Some(Format::Svg),
        "pattern.dxf" => Some(Format::Dxf),
        "pattern.pdf" => Some(Format::Pdf),
        "pattern.png" => {
            let dpi = match q.get("dpi") {
                None => 96.0,
                Some(v) => match v.parse::<f64>() {
                    Ok(d) if (10.0..=1200.0).contains(&d) => d,
                    _ => {
                        return Err(Error::invalid(
                            "dpi",
                            format!("{v:?} must be a number from 10 to 1200"),
                        ))
                    }
                },
            };
            let page =
                match q.get("page") {
                    None => None,
                    Some(v) => Some(v.parse::<usize>().map_err(|_| {
                        Error::invalid("page", format!("{v:?} is not a page number"))
                    })?),
                };
            Some(Format::Png { dpi, page })
        }
        _ => {
            return Err(Error::NotFound(format!(
                "no {file:?} here: try pattern.json, pattern.svg, pattern.dxf, pattern.pdf or pattern.png"
            )))
        }
    };
    let job = app.job(job_id(&id)?).await?;
    let sha = job.pattern_sha256.clone().ok_or_else(|| {
        Error::Conflict(format!(
            "job {} has no pattern yet: it is {}",
            job.id, job.state
        ))
    })?;
    if let Some(Format::Png { dpi, page }) = format {
        let bytes = app.render_png(&sha, page, dpi).await?;
        return Ok(([(header::CONTENT_TYPE, "image/png")], bytes).into_response());
    }
    let text = app.pattern_text(&sha).await?;
    let Some(format) = format else {
        return Ok(([(header::CONTENT_TYPE, "application/json")], text).into_response());
    };
    let exported = tokio::task::spawn_blocking(move || {
        let pattern = Pattern::from_json(&text)
            .map_err(|e| Error::Internal(format!("the stored pattern is unreadable: {e}")))?;
        crate::export::export(&pattern, format).map_err(|e| match e {
            ExportError::NoSuchPage { .. } => Error::invalid("page", e.to_string()),
            ExportError::NoPages | ExportError::BadSheet { .. } => Error::Conflict(e.to_string()),
            ExportError::Encode(_) => Error::Internal(e.to_string()),
            other => Error::invalid("dpi", other.to_string()),
        })
    })
    .await
    .map_err(|e| Error::Internal(e.to_string()))??;
    Ok((
        [(header::CONTENT_TYPE, exported.content_type)],
        exported.bytes,
    )
        .into_response())
}

/// Cut a job on a device (operator): `{device, material_loaded, page?, overrides?}`. When the device is free and the
/// job is next in its queue (or the queue is empty), `material_loaded: true` starts the cut and the job comes back
/// `cutting`. Otherwise the job waits in the device's queue, in order, and comes back with its `queue` place; ask
/// again with `material_loaded: true` when it is first and the device is free.
#[utoipa::path(post, path = "/api/v1/jobs/{id}/cut", tag = "cutting", params(("id" = i64, Path)), request_body = CutRequest,
    responses((status = 202, description = "Cutting, or waiting in the device's queue", body = Job),
        (status = 403, body = super::ErrorBody), (status = 404, body = super::ErrorBody),
        (status = 409, body = super::ErrorBody), (status = 422, body = super::ErrorBody),
        (status = 503, description = "The device is offline or in error", body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn cut(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    body: Bytes,
) -> Result<Response, Error> {
    require(&caller.0, Role::Operator, "start a cut")?;
    let id = job_id(&id)?;
    let req: CutRequest = parse_json(&body)?;
    let job = app.start_cut(&caller.0, id, req).await?;
    Ok((StatusCode::ACCEPTED, Json(job)).into_response())
}

/// Take a job out of its device's cut queue (operator); it stays ready.
#[utoipa::path(delete, path = "/api/v1/jobs/{id}/cut", tag = "cutting", params(("id" = i64, Path)),
    responses((status = 200, body = Job), (status = 403, body = super::ErrorBody), (status = 404, body = super::ErrorBody),
        (status = 409, description = "The job is not waiting for a device", body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn unqueue(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<Job>, Error> {
    Ok(Json(app.unqueue(&caller.0, job_id(&id)?).await?))
}

/// Pause a running cut (operator).
#[utoipa::path(post, path = "/api/v1/jobs/{id}/pause", tag = "cutting", params(("id" = i64, Path)),
    responses((status = 200, body = Job), (status = 403, body = super::ErrorBody), (status = 409, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn pause(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<Job>, Error> {
    Ok(Json(app.pause(&caller.0, job_id(&id)?, true).await?))
}

/// Resume a paused cut (operator).
#[utoipa::path(post, path = "/api/v1/jobs/{id}/resume", tag = "cutting", params(("id" = i64, Path)),
    responses((status = 200, body = Job), (status = 403, body = super::ErrorBody), (status = 409, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn resume(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<Job>, Error> {
    Ok(Json(app.pause(&caller.0, job_id(&id)?, false).await?))
}

/// Cancel: a job before cutting (its owner or an operator) or a running cut (operator; the job becomes
/// `cancelled` once the cutter has stopped safely, announced on `/events`). The optional body gives the reason,
/// and `only_sheet: true` stops only the running sheet: the job becomes `interrupted` and can be cut again.
#[utoipa::path(post, path = "/api/v1/jobs/{id}/cancel", tag = "cutting", params(("id" = i64, Path)),
    request_body(content = Option<crate::app::CancelRequest>, description = "Optional: why, and whether only the running sheet stops"),
    responses((status = 202, body = Job), (status = 403, body = super::ErrorBody), (status = 409, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn cancel(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    body: Bytes,
) -> Result<Response, Error> {
    let req: crate::app::CancelRequest = if body.iter().all(u8::is_ascii_whitespace) {
        crate::app::CancelRequest::default()
    } else {
        parse_json(&body)?
    };
    let job = app.stop(&caller.0, job_id(&id)?, &req).await?;
    Ok((StatusCode::ACCEPTED, Json(job)).into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stored_mesh_names_lose_directories_control_characters_and_excess_length() {
        assert_eq!(base_name("../../etc/passwd.obj"), "passwd.obj");
        assert_eq!(base_name("/etc/passwd.obj"), "passwd.obj");
        assert_eq!(base_name("C:\\Users\\ana\\..\\cup.stl"), "cup.stl");
        assert_eq!(base_name("cu\0p\r\n.ply"), "cup.ply");
        assert_eq!(base_name("models/.."), "");
        assert_eq!(base_name("  \u{7f} "), "");
        let long = format!("{}.obj", "é".repeat(5000));
        let stored = base_name(&long);
        assert_eq!(stored.chars().count(), MAX_NAME_CHARS);
        assert!(stored.ends_with("é.obj"), "{stored}");
        assert_eq!(base_name(&"x".repeat(300)).len(), MAX_NAME_CHARS);
        assert_eq!(base_name("cup\u{202e}jbo.exe"), "cupjbo.exe");
        assert_eq!(base_name("\u{2066}a\u{2069}\u{200f}.obj"), "a.obj");
    }
}
