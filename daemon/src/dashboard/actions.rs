//! The form posts that change things: start, pause, resume and cancel a cut, cancel a job, reset a device.
//!
//! Each checks the origin, then calls the same `App` method the JSON API calls, so the rules about who may do what
//! are the API's: a maker's cookie is refused an operator action with a 403 page and nothing changes.

use super::job::{job_id, material_of};
use super::page::PageError;
use super::session::{local_path, SameOrigin, Viewer};
use super::tools;
use crate::api::State;
use crate::app::{require, CutRequest, Overrides};
use crate::model::Role;
use axum::extract::Path;
use axum::response::{IntoResponse, Redirect, Response};
use axum::Form;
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
    let overrides = if form.device_defaults.is_some() {
        Overrides::default()
    } else {
        match tools::material_tools(&material_of(&job), tools::machine_of(&model)) {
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
    Ok(Redirect::to(&format!("/jobs/{id}")).into_response())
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

/// Cancels a job or its running cut.
pub async fn cancel(
    _same: SameOrigin,
    viewer: Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
    Form(form): Form<BackForm>,
) -> Result<Response, PageError> {
    let id = job_id(&id)?;
    app.cancel(&viewer.0, id).await?;
    Ok(back(&form, id))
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
