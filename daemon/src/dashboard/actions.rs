//! The form posts that change things: start, pause, resume and cancel a cut, cancel a job, reset a device.
//!
//! Each checks the origin, then calls the same `App` method the JSON API calls, so the rules about who may do what
//! are the API's: a maker's cookie is refused an operator action with a 403 page and nothing changes.

use super::job::{job_id, sheet_material, stop_controls};
use super::page::{html_response, Page, PageError, Section};
use super::session::{local_path, SameOrigin, Viewer};
use super::sheets;
use super::tools;
use crate::api::State;
use crate::app::{require, CancelRequest, CutRequest, Overrides};
use crate::model::{JobState, Role};
use axum::extract::Path;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Redirect, Response};
use axum::Form;
use maud::html;
use serde::Deserialize;

/// What the start form sends.
#[derive(Debug, Deserialize)]
pub struct CutForm {
    /// The device id.
    #[serde(default)]
    pub device: String,
    /// The "material loaded" checkbox.
    #[serde(default)]
    pub material_loaded: Option<String>,
    /// Use the device's defaults rather than the material's preset.
    #[serde(default)]
    pub device_defaults: Option<String>,
    /// The page to go back to (the job's page when absent).
    #[serde(default)]
    pub back: Option<String>,
}

/// What the cancel and stop confirmations send.
#[derive(Debug, Default, Deserialize)]
pub struct CancelForm {
    /// The page to go back to.
    #[serde(default)]
    pub back: Option<String>,
    /// The confirmation tick.
    #[serde(default)]
    pub confirm: Option<String>,
    /// Why.
    #[serde(default)]
    pub reason: Option<String>,
    /// Only the running sheet.
    #[serde(default)]
    pub only_sheet: Option<String>,
}

/// What the other action forms send.
#[derive(Debug, Default, Deserialize)]
pub struct BackForm {
    /// The page to go back to.
    #[serde(default)]
    pub back: Option<String>,
}

/// Starts a cut of the job on the form's device, with the material's preset tool settings unless asked otherwise.
pub async fn cut(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<CutForm>,
) -> Result<Response, PageError> {
    let person = &viewer.0;
    require(person, Role::Operator, "start a cut")?;
    let id = job_id(&id)?;
    let job = app.job(id).await?;
    let model = app.device(&form.device)?.view(Vec::new()).model;
    // The material of the sheet this cut is of: a rib sheet may be another material than the skin.
    let summary = sheets::of_job(&app, &job).await;
    let material = sheet_material(&job, summary.as_deref(), sheets::next_page(&job));
    let overrides = if form.device_defaults.is_some() {
        Overrides::default()
    } else {
        match tools::material_tools(&material, tools::machine_of(&model)) {
            Some(t) => Overrides {
                draw: Some(t.draw),
                score: Some(t.score),
                cut: Some(t.cut),
            },
            None => Overrides::default(),
        }
    };
    let req = CutRequest {
        device: form.device.clone(),
        material_loaded: form.material_loaded.is_some(),
        page: None,
        overrides,
    };
    app.start_cut(person, id, req).await?;
    Ok(back(
        &BackForm {
            back: form.back.clone(),
        },
        id,
    ))
}

fn back(form: &BackForm, id: i64) -> Response {
    let target = match form.back.as_deref() {
        Some(b) => local_path(Some(b)),
        None => format!("/jobs/{id}"),
    };
    Redirect::to(&target).into_response()
}

/// Pauses a running cut.
pub async fn pause(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<BackForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    app.pause(&viewer.0, id, true).await?;
    Ok(back(&form, id))
}

/// Resumes a paused cut.
pub async fn resume(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<BackForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    app.pause(&viewer.0, id, false).await?;
    Ok(back(&form, id))
}

/// Cancels a job, or stops only its running sheet (`only_sheet`), once confirmed: a post without the tick (a
/// script or an old page) gets the confirmation page rather than the action.
pub async fn cancel(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<CancelForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    let only_sheet = form.only_sheet.is_some();
    if form.confirm.is_none() {
        let job = app.job(id).await?;
        // Someone who may not do it is told so at once rather than asked to confirm.
        if job.state == JobState::Cutting || only_sheet {
            require(&viewer.0, Role::Operator, "stop a running cut")?;
        } else if job.owner != viewer.0.name {
            require(&viewer.0, Role::Operator, "cancel someone else's job")?;
        }
        let target = match form.back.as_deref() {
            Some(b) => local_path(Some(b)),
            None => format!("/jobs/{id}"),
        };
        let name = if only_sheet { "stop-sheet" } else { "cancel" };
        let body = html! {
            h1 { "Are you sure?" }
            div.alert.warn role="alert" { p { "Nothing was stopped yet: tick the box to confirm." } }
            (stop_controls(&job, &viewer.0, &target, Some(name)))
            p { a href=(target) { "No, go back" } }
        };
        let page = Page {
            title: format!("Confirm: job {id}"),
            viewer: Some(&viewer.0),
            section: Section::Job,
            after: None,
            body,
        };
        return Ok(html_response(StatusCode::OK, page.render()));
    }
    let req = CancelRequest {
        reason: form.reason.clone(),
        only_sheet,
    };
    app.stop(&viewer.0, id, &req).await?;
    Ok(back(
        &BackForm {
            back: form.back.clone(),
        },
        id,
    ))
}

/// Takes a job out of its device's cut queue.
pub async fn unqueue(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<BackForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    app.unqueue(&viewer.0, id).await?;
    Ok(back(&form, id))
}

/// Clears a device's error.
pub async fn reset(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    app.reset_device(&viewer.0, &id).await?;
    Ok(Redirect::to("/devices").into_response())
}

/// Makes a failed (or cancelled) job's pattern again: a new job with the same upload and settings.
pub async fn retry(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Response, PageError> {
    let person = &viewer.0;
    let job = app.job(job_id(&id)?).await?;
    if job.owner != person.name {
        require(person, Role::Operator, "submit someone else's mesh again")?;
    }
    let mesh = job.mesh.clone().ok_or_else(|| {
        crate::error::Error::Conflict(format!(
            "job {} was submitted as a pattern, not a mesh: there is nothing to make again",
            job.id
        ))
    })?;
    let bytes = app.upload_bytes(&mesh.sha256).await.map_err(|_| {
        crate::error::Error::Conflict(format!(
            "the upload of job {} is no longer stored: submit the file again",
            job.id
        ))
    })?;
    let settings = foldmold_core::settings::Settings::from_json(&job.settings.to_string())
        .map_err(|e| crate::error::Error::invalid(&e.field, e.to_string()))?;
    let new = app.submit_mesh(person, mesh.file, bytes, &settings).await?;
    Ok(Redirect::to(&format!("/jobs/{}", new.id)).into_response())
}

/// Deletes a job and its files, once confirmed (not while it is cutting).
pub async fn delete(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<CancelForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    if form.confirm.is_none() {
        return Err(crate::error::Error::invalid(
            "confirm",
            "tick the box to confirm the deletion; nothing was deleted",
        )
        .into());
    }
    app.delete(&viewer.0, id).await?;
    Ok(Redirect::to("/").into_response())
}
