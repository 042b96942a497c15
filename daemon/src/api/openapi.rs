//! The OpenAPI document of the API.

use super::{devices, events, jobs, system, tokens, Caller};
use axum::Json;
use utoipa::openapi::security::{Http, HttpAuthScheme, SecurityScheme};
use utoipa::{Modify, OpenApi};

struct Bearer;

impl Modify for Bearer {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)),
        );
    }
}

/// The API description.
#[derive(OpenApi)]
#[openapi(
    info(title = "FoldMold workshop daemon", description = "Submit paper molds, queue and run cuts, watch it live."),
    paths(
        jobs::submit, jobs::list, jobs::show, jobs::history, jobs::delete, jobs::download, jobs::cut, jobs::unqueue, jobs::pause,
        jobs::resume, jobs::cancel, devices::list, devices::show, devices::reset, events::stream, tokens::create,
        tokens::list, tokens::revoke, system::healthz, system::metrics, system::me
    ),
    components(schemas(
        crate::model::Job, crate::model::JobState, crate::model::Event, crate::model::Person, crate::model::Role,
        crate::model::MeshRef, crate::model::Timings, crate::model::QueueSlot, crate::model::Stop, crate::app::CutRequest, crate::app::CancelRequest, crate::app::Overrides,
        crate::devices::DeviceView, crate::bus::ProgressNote, super::ErrorBody, jobs::JobList, jobs::EventList,
        jobs::PatternSubmission, devices::DeviceList, tokens::NewToken, tokens::MadeToken, tokens::PersonList
    )),
    modifiers(&Bearer)
)]
pub struct ApiDoc;

/// `/api/v1/openapi.json`.
pub async fn document(_caller: Caller) -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
