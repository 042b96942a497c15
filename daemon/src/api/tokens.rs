//! `/api/v1/tokens` (admin): make, list and revoke people's tokens.

use super::error::parse_json;
use super::{Caller, State};
use crate::app::require;
use crate::error::Error;
use crate::model::{Person, Role};
use axum::body::Bytes;
use axum::extract::Path;
use axum::http::StatusCode;
use axum::Json;
use serde::{Deserialize, Serialize};

/// A token to make.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewToken {
    /// The person's name (letters, digits, `-`, `_`, `.`; 1–64).
    pub name: String,
    /// Their role.
    pub role: Role,
}

/// A made token: shown once.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct MadeToken {
    /// The person.
    pub person: Person,
    /// The token; only its hash is kept.
    pub token: String,
}

/// Everyone.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct PersonList {
    /// By name.
    pub people: Vec<Person>,
}

/// Checks a person's name.
pub fn check_name(name: &str) -> Result<(), Error> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "name",
            "use 1 to 64 letters, digits, `-`, `_` or `.`",
        ))
    }
}

/// Make a token (admin).
#[utoipa::path(post, path = "/api/v1/tokens", tag = "people", request_body = NewToken,
    responses((status = 201, body = MadeToken), (status = 403, body = super::ErrorBody), (status = 409, body = super::ErrorBody),
        (status = 422, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn create(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    body: Bytes,
) -> Result<(StatusCode, Json<MadeToken>), Error> {
    require(&caller.0, Role::Admin, "make tokens")?;
    let req: NewToken = parse_json(&body)?;
    check_name(&req.name)?;
    let token = crate::auth::new_token();
    let person = app
        .store
        .create_person(&req.name, req.role, &crate::auth::hash_token(&token))
        .await?;
    Ok((StatusCode::CREATED, Json(MadeToken { person, token })))
}

/// List people (admin).
#[utoipa::path(get, path = "/api/v1/tokens", tag = "people",
    responses((status = 200, body = PersonList), (status = 403, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn list(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
) -> Result<Json<PersonList>, Error> {
    require(&caller.0, Role::Admin, "list tokens")?;
    Ok(Json(PersonList {
        people: app.store.people().await?,
    }))
}

/// Revoke a person's token (admin).
#[utoipa::path(delete, path = "/api/v1/tokens/{name}", tag = "people", params(("name" = String, Path)),
    responses((status = 204), (status = 403, body = super::ErrorBody), (status = 404, body = super::ErrorBody)),
    security(("bearer" = [])))]
pub async fn revoke(
    caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    Path(name): Path<String>,
) -> Result<StatusCode, Error> {
    require(&caller.0, Role::Admin, "revoke tokens")?;
    if app.store.revoke_person(&name).await? {
        // Their open event streams end now.
        app.bus.revoked();
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(Error::NotFound(format!("{name} has no live token")))
    }
}
