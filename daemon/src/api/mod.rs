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
use axum::http::{header, HeaderValue};
use axum::routing::{get, post};
use axum::Router;
use std::sync::Arc;
use tower_http::set_header::SetResponseHeaderLayer;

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
    let limits = app.config.limits.clone();
    Router::new()
        .route("/healthz", get(system::healthz))
        .route("/metrics", get(system::metrics))
        .nest("/api/v1", v1)
        .merge(crate::dashboard::router(&app))
        .fallback(system::not_found)
        .with_state(app)
        .layer(bounds(&limits))
        // Headers on every answer: pages only load what the daemon serves and are never framed, and no answer is
        // sniffed for another type than it says.
        .layer(SetResponseHeaderLayer::if_not_present(
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_static(
                "default-src 'self'; img-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; \
                 frame-ancestors 'none'",
            ),
        ))
        .layer(SetResponseHeaderLayer::if_not_present(
            header::X_CONTENT_TYPE_OPTIONS,
            HeaderValue::from_static("nosniff"),
        ))
        .layer(SetResponseHeaderLayer::if_not_present(
            header::X_FRAME_OPTIONS,
            HeaderValue::from_static("DENY"),
        ))
}

/// The bounds of every request, from tower and tower-http: at most `limits.max_requests` handled at once (the
/// rest answered 503 at once), each answered within `limits.request_seconds` (else 408), and a client that leaves
/// more than `limits.body_idle_seconds` between two pieces of its body dropped.
fn bounds(
    limits: &crate::config::Limits,
) -> tower::ServiceBuilder<
    impl tower::Layer<
            axum::routing::Route,
            Service = impl tower::Service<
                axum::extract::Request,
                Response = axum::response::Response,
                Error = std::convert::Infallible,
                Future = impl Send + 'static,
            > + Clone
                          + Send
                          + Sync
                          + 'static,
        > + Clone,
> {
    use axum::error_handling::HandleErrorLayer;
    use axum::http::StatusCode;
    use axum::response::IntoResponse;
    use std::time::Duration;
    tower::ServiceBuilder::new()
        .layer(HandleErrorLayer::new(|_: tower::BoxError| async {
            Error::Busy(
                "the daemon is answering as many requests as it may at once; try again in a moment"
                    .into(),
            )
            .into_response()
        }))
        .load_shed()
        .concurrency_limit(limits.max_requests.max(1))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            Duration::from_secs(limits.request_seconds.max(1)),
        ))
        .layer(tower_http::timeout::RequestBodyTimeoutLayer::new(
            Duration::from_secs(limits.body_idle_seconds.max(1)),
        ))
        .map_request(
            |r: axum::http::Request<tower_http::timeout::TimeoutBody<axum::body::Body>>| {
                r.map(axum::body::Body::new)
            },
        )
}
