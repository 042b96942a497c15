//! `/api/v1/devices`: the cutters, their state, the job on them, their last error.

use super::{Caller, State};
use crate::devices::DeviceView;
use crate::error::Error;
use axum::extract::Path;
use axum::Json;
use serde::Serialize;

/// Every device.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct DeviceList {
    /// This daemon's in configuration order, then (several daemons on one database) the others' by id.
    pub devices: Vec<DeviceView>,
}

/// List devices.
#[utoipa::path(get, path = "/api/v1/devices", tag = "devices",
    responses((status = 200, body = DeviceList), (status = 401, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn list(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
) -> Result<Json<DeviceList>, Error> {
    Ok(Json(DeviceList {
        devices: app.device_views().await?,
    }))
}

/// One device.
#[utoipa::path(get, path = "/api/v1/devices/{id}", tag = "devices", params(("id" = String, Path)),
    responses((status = 200, body = DeviceView), (status = 404, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn show(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<DeviceView>, Error> {
    Ok(Json(app.any_device_view(&id).await?))
}

/// Clear a device's error, reopening it if it was offline (operator).
#[utoipa::path(post, path = "/api/v1/devices/{id}/reset", tag = "devices", params(("id" = String, Path)),
    responses((status = 200, body = DeviceView), (status = 403, body = super::ErrorBody), (status = 404, body = super::ErrorBody),
        (status = 409, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn reset(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(id): Path<String>,
) -> Result<Json<DeviceView>, Error> {
    Ok(Json(app.reset_device(&caller.0, &id).await?))
}
