//! The workshop dashboard: server-rendered HTML pages for makers and the operator, updated live.
//!
//! Pages are made with `maud` on the server; one small embedded script (`daemon/assets/app.js`, no library) keeps
//! them live with an `EventSource` on `/dashboard/events`, the same stored events and progress notes as
//! `/api/v1/events` (with `Last-Event-ID` replay) behind the dashboard's cookie instead of a bearer token. Everything
//! (style, script) is compiled into the binary, so it works offline on the workshop's network.
//!
//! | route | what |
//! | --- | --- |
//! | `GET /login`, `POST /login`, `POST /logout` | a token in, the cookie out ([`session`]) |
//! | `GET /` | the queue, filtered by `mine`, `state`, `device` |
//! | `GET /submit`, `POST /submit` | upload a mesh with sheet, material, joint and ribs |
//! | `GET /jobs/{id}` | a job: sheets, counts, warnings, history, downloads, controls |
//! | `GET /jobs/{id}/sheets/{n}` | sheet `n` (from 1) as PNG |
//! | `GET /jobs/{id}/files/pattern.{pdf,svg,dxf,json}` | downloads |
//! | `GET /jobs/{id}/model.bin` | every piece (islands and ribs) in 3D, compact binary, for the job page's 3D view ([`model3d`]) |
//! | `POST /jobs/{id}/{cut,pause,resume,cancel,unqueue,retry,delete}`, `POST /devices/{id}/reset` | actions |
//! | `GET /devices` | the device panel |
//! | `GET /dashboard/events` | the live stream |
//! | `GET /dashboard/fragments/...` | the live regions' HTML |
//! | `GET /dashboard/assets/{app.css,app.js,model3d.js}` | the embedded style and scripts (no cookie needed); `model3d.js` is a small hand-written WebGL viewer (no library) |

mod actions;
mod devices;
mod job;
mod login;
pub mod model3d;
mod page;
mod queue;
pub mod session;
mod sheets;
mod submit;
mod tools;

use crate::api::State;
use axum::extract::{DefaultBodyLimit, Query};
use axum::http::{header, HeaderMap};
use axum::response::sse::{Event as SseEvent, Sse};
use axum::response::IntoResponse;
use axum::routing::{get, post};
use axum::Router;
use futures::Stream;
use std::collections::BTreeMap;
use std::convert::Infallible;

const CSS: &str = include_str!("../../assets/app.css");
const JS: &str = include_str!("../../assets/app.js");
const MODEL_JS: &str = include_str!("../../assets/model3d.js");

/// The favicon: a folded sheet in the brand's colours.
const ICON: &str = "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 32 32\"><rect width=\"32\" height=\"32\" rx=\"6\" \
     fill=\"#111827\"/><path d=\"M7 25V9l9-4 9 4v16l-9-4z\" fill=\"#93c5fd\"/><path d=\"M16 5v16\" stroke=\"#1d4ed8\" \
     stroke-width=\"2\"/></svg>";

async fn icon() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "image/svg+xml"),
            (header::CACHE_CONTROL, "public, max-age=86400"),
        ],
        ICON,
    )
}

async fn model_js() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "text/javascript; charset=utf-8"),
            (header::CACHE_CONTROL, "public, max-age=300"),
        ],
        MODEL_JS,
    )
}

async fn css() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "text/css; charset=utf-8"),
            (header::CACHE_CONTROL, "public, max-age=300"),
        ],
        CSS,
    )
}

async fn js() -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, "text/javascript; charset=utf-8"),
            (header::CACHE_CONTROL, "public, max-age=300"),
        ],
        JS,
    )
}

/// The live stream: `/api/v1/events`' stored events and progress notes, for a browser with the cookie.
async fn events(
    _viewer: session::Viewer,
    axum::extract::State(app): axum::extract::State<State>,
    headers: HeaderMap,
    Query(q): Query<BTreeMap<String, String>>,
) -> Result<Sse<impl Stream<Item = Result<SseEvent, Infallible>>>, page::PageError> {
    let token = session::token(&headers).ok_or(crate::error::Error::Unauthorized)?;
    let sha = crate::auth::hash_token(&token);
    Ok(crate::api::events::open(app, &headers, &q, sha).await?)
}

/// The dashboard's routes, to merge into the daemon's router.
pub fn router(app: &State) -> Router<State> {
    let upload_limit = app
        .config
        .limits
        .largest_upload_bytes()
        .saturating_add(1 << 20);
    let upload_limit = usize::try_from(upload_limit).unwrap_or(usize::MAX);
    Router::new()
        .route("/", get(queue::page))
        .route("/login", get(login::show).post(login::submit))
        .route("/logout", post(login::logout))
        .route(
            "/submit",
            get(submit::show)
                .post(submit::submit)
                .layer(DefaultBodyLimit::max(upload_limit)),
        )
        .route("/jobs/{id}", get(job::page))
        .route("/jobs/{id}/sheets/{sheet}", get(job::sheet))
        .route("/jobs/{id}/files/{file}", get(job::download))
        .route("/jobs/{id}/model.bin", get(job::model))
        .route("/jobs/{id}/cut", post(actions::cut))
        .route("/jobs/{id}/pause", post(actions::pause))
        .route("/jobs/{id}/resume", post(actions::resume))
        .route("/jobs/{id}/cancel", post(actions::cancel))
        .route("/jobs/{id}/unqueue", post(actions::unqueue))
        .route("/jobs/{id}/retry", post(actions::retry))
        .route("/jobs/{id}/delete", post(actions::delete))
        .route("/devices", get(devices::page))
        .route("/devices/{id}/reset", post(actions::reset))
        .route("/dashboard/events", get(events))
        .route("/dashboard/fragments/queue", get(queue::fragment))
        .route("/dashboard/fragments/jobs/{id}", get(job::fragment))
        .route("/dashboard/fragments/devices", get(devices::fragment))
        .route("/dashboard/assets/app.css", get(css))
        .route("/dashboard/assets/app.js", get(js))
        .route("/dashboard/assets/model3d.js", get(model_js))
        .route("/dashboard/assets/icon.svg", get(icon))
        .route("/favicon.ico", get(icon))
}
