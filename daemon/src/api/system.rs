//! `/healthz`, `/metrics`, `/api/v1/me` and the fallback.

use super::{Caller, State};
use crate::devices::state_name;
use crate::error::Error;
use crate::model::Person;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;

/// Liveness: answers without a token.
#[utoipa::path(get, path = "/healthz", tag = "system", responses((status = 200, description = "`ok`")))]
pub async fn healthz() -> &'static str {
    "ok\n"
}

/// Prometheus (OpenMetrics) text: jobs by state, generation and cut time, device states.
#[utoipa::path(get, path = "/metrics", tag = "system",
    responses((status = 200, description = "Prometheus text format"), (status = 401, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn metrics(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
) -> Result<impl IntoResponse, Error> {
    let jobs = app.store.count_by_state().await?;
    let devices: Vec<(String, &'static str)> = app
        .devices
        .iter()
        .map(|d| (d.id.clone(), state_name(d.state())))
        .collect();
    let text = app.metrics.render(&jobs, &devices);
    Ok(([(header::CONTENT_TYPE, crate::metrics::CONTENT_TYPE)], text))
}

/// Who the token belongs to.
#[utoipa::path(get, path = "/api/v1/me", tag = "system",
    responses((status = 200, body = Person), (status = 401, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn me(caller: Caller) -> Json<Person> {
    Json(caller.0)
}

/// Unknown paths.
pub async fn not_found(uri: axum::http::Uri) -> Error {
    Error::NotFound(format!(
        "there is nothing at {}; the API is under /api/v1 (see /api/v1/openapi.json)",
        uri.path()
    ))
}
