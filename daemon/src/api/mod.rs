//! The HTTP API: `/healthz`, `/metrics` and the JSON API under `/api/v1`, described by `/api/v1/openapi.json`.

mod devices;
mod error;
pub(crate) mod events;
mod jobs;
mod openapi;
mod system;
mod tokens;
pub(crate) mod upload;

pub use error::ErrorBody;
pub(crate) use jobs::base_name;
pub use tokens::check_name;

use crate::app::App;
use crate::auth;
use crate::error::Error;
use crate::model::Person;
use axum::extract::{DefaultBodyLimit, FromRequestParts};
use axum::http::request::Parts;
use axum::routing::{get, post};
use axum::Router;
use std::sync::Arc;

/// The state every handler gets.
pub type State = Arc<App>;

/// The person making a request, from their bearer token.
#[derive(Debug, Clone)]
pub struct Caller(pub Person);

impl FromRequestParts<State> for Caller {
    type Rejection = Error;

    async fn from_request_parts(parts: &mut Parts, app: &State) -> Result<Self, Self::Rejection> {
        let header = parts
            .headers
            .get(axum::http::header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok());
        let token = header.and_then(auth::bearer).ok_or(Error::Unauthorized)?;
        let person = app
            .store
            .person_by_token(&auth::hash_token(token))
            .await?
            .ok_or(Error::Unauthorized)?;
        Ok(Caller(person))
    }
}

/// The whole router.
pub fn router(app: State) -> Router {
    let upload_limit = app
        .config
        .limits
        .largest_upload_bytes()
        .saturating_add(1 << 20);
    let upload_limit = usize::try_from(upload_limit).unwrap_or(usize::MAX);
    let v1 = Router::new()
        .route("/openapi.json", get(openapi::document))
        .route("/me", get(system::me))
        .route(
            "/jobs",
            get(jobs::list)
                .post(jobs::submit)
                .layer(DefaultBodyLimit::max(upload_limit)),
        )
        .route("/jobs/{id}", get(jobs::show).delete(jobs::delete))
        .route("/jobs/{id}/events", get(jobs::history))
        .route("/jobs/{id}/cut", post(jobs::cut).delete(jobs::unqueue))
        .route("/jobs/{id}/pause", post(jobs::pause))
        .route("/jobs/{id}/resume", post(jobs::resume))
        .route("/jobs/{id}/cancel", post(jobs::cancel))
        .route("/jobs/{id}/{file}", get(jobs::download))
        .route("/devices", get(devices::list))
        .route("/devices/{id}", get(devices::show))
        .route("/devices/{id}/reset", post(devices::reset))
        .route("/events", get(events::stream))
        .route("/tokens", get(tokens::list).post(tokens::create))
        .route("/tokens/{name}", axum::routing::delete(tokens::revoke))
        .fallback(system::not_found);
    Router::new()
        .route("/healthz", get(system::healthz))
        .route("/metrics", get(system::metrics))
        .nest("/api/v1", v1)
        .merge(crate::dashboard::router(&app))
        .fallback(system::not_found)
        .with_state(app)
}
