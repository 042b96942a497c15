//! `/login` and `/logout`: a token in, a cookie out.

use super::page::{html_response, Page, PageError, Section};
use super::session::{self, SameOrigin};
use crate::api::State;
use axum::extract::Query;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};
use axum::Form;
use maud::html;
use serde::Deserialize;
use std::collections::BTreeMap;

/// What the login form sends.
#[derive(Debug, Deserialize)]
pub struct LoginForm {
    /// The token.
    #[serde(default)]
    pub token: String,
    /// Where to go after logging in.
    #[serde(default)]
    pub next: Option<String>,
}

fn page(next: &str, error: Option<&str>) -> maud::Markup {
    Page {
        title: "Log in".into(),
        viewer: None,
        section: Section::Login,
        after: None,
        body: html! {
            div.login.card {
                h1 { "Log in to the workshop" }
                p.lede { "Paste the token you were given. It is kept in this browser as a cookie until you log out." }
                @if let Some(e) = error {
                    div.alert.error role="alert" id="login-error" { strong { "Not logged in" } (e) }
                }
                form.stack method="post" action="/login" {
                    input type="hidden" name="next" value=(next);
                    div.field {
                        label for="token" { "Token" }
                        input #token.mono type="password" name="token" required autocomplete="current-password"
                            spellcheck="false" autocapitalize="off" placeholder="fm_…"
                            aria-describedby="token-hint" aria-invalid=[error.map(|_| "true")];
                        span.hint #token-hint {
                            "An operator or admin makes one with "
                            code { "foldmold token create --name YOU --role maker" }
                            "; it is the last line that command prints."
                        }
                    }
                    button type="submit" { "Log in" }
                }
            }
        },
    }
    .render()
}

/// The login form.
pub async fn show(Query(q): Query<BTreeMap<String, String>>) -> Response {
    let next = session::local_path(q.get("next").map(String::as_str));
    html_response(StatusCode::OK, page(&next, None))
}

/// Checks the token: on success sets the cookie and goes on; otherwise the form again with the reason (401).
pub async fn submit(
    _same: SameOrigin,
    axum::extract::State(app): axum::extract::State<State>,
    headers: HeaderMap,
    Form(form): Form<LoginForm>,
) -> Result<Response, PageError> {
    let next = session::local_path(form.next.as_deref());
    let token = form.token.trim();
    let error = if token.is_empty() {
        Some("Paste your token in the box (it starts with fm_).".to_string())
    } else if token.bytes().any(|b| !b.is_ascii_graphic()) {
        Some(
            "That is not a token: a token is one word of letters and digits starting with fm_."
                .to_string(),
        )
    } else {
        match session::person(&app, token).await? {
            Some(person) => {
                tracing::info!(person = %person.name, "logged in to the dashboard");
                let mut r = Redirect::to(&next).into_response();
                let cookie = HeaderValue::from_str(&session::login_cookie(token, &headers))
                    .map_err(|e| crate::error::Error::Internal(e.to_string()))?;
                r.headers_mut().insert(header::SET_COOKIE, cookie);
                return Ok(r);
            }
            None => Some(
                "That token is not valid: it may be mistyped or revoked. Ask an admin for a new one \
                 (foldmold token create)."
                    .to_string(),
            ),
        }
    };
    Ok(html_response(
        StatusCode::UNAUTHORIZED,
        page(&next, error.as_deref()),
    ))
}

/// Forgets the cookie and goes to the login page.
pub async fn logout(_same: SameOrigin, headers: HeaderMap) -> Response {
    let mut r = Redirect::to("/login").into_response();
    if let Ok(v) = HeaderValue::from_str(&session::logout_cookie(&headers)) {
        r.headers_mut().insert(header::SET_COOKIE, v);
    }
    r
}
