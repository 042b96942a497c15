//! Who is looking: the token cookie, the login redirect, and the same-origin check on form posts.
//!
//! The dashboard keeps the person's token in a cookie, `HttpOnly; SameSite=Strict; Path=/` (and `Secure` when the
//! request came through a TLS proxy that says so with `X-Forwarded-Proto: https`). Every dashboard route but the
//! login page and the static assets needs it; without a valid one a page redirects to `/login`. Form posts must also
//! come from the dashboard's own origin: their `Origin` (or, lacking it, `Referer`) must name the host the request
//! was sent to.

use super::page::PageError;
use crate::api::State;
use crate::auth;
use crate::model::Person;
use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};

/// The cookie holding the token.
pub const COOKIE: &str = "foldmold_token";

/// How long the cookie lasts (the token is checked on every request, and revoking it ends the session at once).
const MAX_AGE_S: u64 = 30 * 24 * 3600;

/// The person whose cookie came with a request.
#[derive(Debug, Clone)]
pub struct Viewer(pub Person);

/// The token in a request's cookies, if any.
pub fn token(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|pair| pair.trim().split_once('='))
        .find(|(name, _)| *name == COOKIE)
        .map(|(_, value)| value.trim().trim_matches('"').to_string())
        .filter(|t| !t.is_empty())
}

/// The person holding `token`, if it is live.
pub async fn person(app: &State, token: &str) -> Result<Option<Person>, crate::error::Error> {
    Ok(app.store.person_by_token(&auth::hash_token(token)).await?)
}

/// Whether the request came over TLS, as a proxy in front of the daemon tells it.
fn behind_tls(headers: &HeaderMap) -> bool {
    let proto = headers
        .get("x-forwarded-proto")
        .and_then(|v| v.to_str().ok())
        .map(|v| {
            v.split(',')
                .next()
                .unwrap_or("")
                .trim()
                .eq_ignore_ascii_case("https")
        });
    let forwarded = headers
        .get(header::FORWARDED)
        .and_then(|v| v.to_str().ok())
        .map(|v| v.to_ascii_lowercase().contains("proto=https"));
    proto.unwrap_or(false) || forwarded.unwrap_or(false)
}

/// The `Set-Cookie` value that logs in with `token`.
pub fn login_cookie(token: &str, headers: &HeaderMap) -> String {
    let secure = if behind_tls(headers) { "; Secure" } else { "" };
    format!("{COOKIE}={token}; HttpOnly; SameSite=Strict; Path=/; Max-Age={MAX_AGE_S}{secure}")
}

/// The `Set-Cookie` value that logs out.
pub fn logout_cookie(headers: &HeaderMap) -> String {
    let secure = if behind_tls(headers) { "; Secure" } else { "" };
    format!("{COOKIE}=; HttpOnly; SameSite=Strict; Path=/; Max-Age=0{secure}")
}

/// Where a login sends the person back to: a path of this site, nothing else. Only visible ASCII is kept
/// (anything else arrives percent-encoded from a real link): browsers drop tabs and line breaks from a
/// `Location`, so `/\t/evil.example` would be `//evil.example`, another site, and a control character cannot be
/// put in a header at all.
pub fn local_path(next: Option<&str>) -> String {
    match next {
        Some(p)
            if p.starts_with('/')
                && p.bytes().all(|b| b.is_ascii_graphic())
                && !p.starts_with("//")
                && !p.contains('\\')
                && !p.contains("://") =>
        {
            p.to_string()
        }
        _ => "/".to_string(),
    }
}

fn login_redirect(parts: &Parts) -> Response {
    let here = parts
        .uri
        .path_and_query()
        .map(|p| p.as_str())
        .unwrap_or("/");
    let target = if parts.method == axum::http::Method::GET
        && here != "/"
        && !here.starts_with("/dashboard/")
    {
        format!("/login?next={}", encode(here))
    } else {
        "/login".to_string()
    };
    Redirect::to(&target).into_response()
}

/// Percent-encodes a query value.
pub fn encode(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for b in text.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~/".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

impl FromRequestParts<State> for Viewer {
    type Rejection = Response;

    async fn from_request_parts(parts: &mut Parts, app: &State) -> Result<Self, Self::Rejection> {
        let Some(token) = token(&parts.headers) else {
            return Err(login_redirect(parts));
        };
        match person(app, &token).await {
            Ok(Some(p)) => Ok(Viewer(p)),
            Ok(None) => {
                // A revoked or mistyped token: forget it and ask again.
                let mut r = login_redirect(parts);
                if let Ok(v) = HeaderValue::from_str(&logout_cookie(&parts.headers)) {
                    r.headers_mut().insert(header::SET_COOKIE, v);
                }
                Err(r)
            }
            Err(e) => Err(PageError(e).into_response()),
        }
    }
}

/// A form post from the dashboard's own origin.
#[derive(Debug, Clone, Copy)]
pub struct SameOrigin;

/// The host a request was sent to: its `Host` header alone. `X-Forwarded-Host` is not read: anyone can send it,
/// and a proxy in front of the daemon passes the browser's `Host` on (nginx: `proxy_set_header Host $host`).
fn request_host(headers: &HeaderMap) -> Option<String> {
    headers
        .get(header::HOST)
        .and_then(|v| v.to_str().ok())
        .map(|h| {
            h.split(',')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        })
        .filter(|h| !h.is_empty())
}

/// `host[:port]` of an origin or URL.
fn authority(url: &str) -> Option<String> {
    let rest = url
        .strip_prefix("http://")
        .or_else(|| url.strip_prefix("https://"))?;
    let end = rest.find(['/', '?', '#']).unwrap_or(rest.len());
    let a = &rest[..end];
    (!a.is_empty()).then(|| a.to_ascii_lowercase())
}

/// Why a post is refused as cross-origin, or `None` when it comes from this site.
pub fn cross_origin(headers: &HeaderMap) -> Option<String> {
    let Some(host) = request_host(headers) else {
        return Some(
            "the form came without a Host header, so where it was sent cannot be checked; send it from the \
             dashboard's own page"
                .into(),
        );
    };
    let origin = headers
        .get(header::ORIGIN)
        .and_then(|v| v.to_str().ok())
        .filter(|v| !v.trim().is_empty());
    let referer = headers.get(header::REFERER).and_then(|v| v.to_str().ok());
    let (what, source) = match (origin, referer) {
        (Some(o), _) => ("Origin", o),
        (None, Some(r)) => ("Referer", r),
        (None, None) => {
            return Some(
                "the form came without an Origin or Referer header; send it from the dashboard's own page".into(),
            )
        }
    };
    match authority(source) {
        Some(a) if a == host => None,
        _ => Some(format!(
            "the form was sent from {source:?} ({what}), not from this dashboard ({host}); forms are only taken from \
             the dashboard's own pages"
        )),
    }
}

impl<S: Send + Sync> FromRequestParts<S> for SameOrigin {
    type Rejection = Response;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        match cross_origin(&parts.headers) {
            None => Ok(SameOrigin),
            Some(why) => {
                tracing::warn!(
                    "refused a cross-origin form post to {}: {why}",
                    parts.uri.path()
                );
                Err(super::page::message(
                    StatusCode::FORBIDDEN,
                    "Refused: not from this dashboard",
                    &why,
                )
                .into_response())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn headers(pairs: &[(&str, &str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.append(
                axum::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
                HeaderValue::from_str(v).unwrap(),
            );
        }
        h
    }

    #[test]
    fn the_token_is_read_from_among_other_cookies() {
        let h = headers(&[("cookie", "theme=dark; foldmold_token=fm_abc ; x=1")]);
        assert_eq!(token(&h).as_deref(), Some("fm_abc"));
        let h = headers(&[("cookie", "a=1"), ("cookie", "foldmold_token=fm_2")]);
        assert_eq!(token(&h).as_deref(), Some("fm_2"));
        assert_eq!(token(&headers(&[("cookie", "foldmold_token=")])), None);
        assert_eq!(token(&headers(&[("cookie", "my_foldmold_token=x")])), None);
    }

    #[test]
    fn the_cookie_is_http_only_strict_and_secure_only_behind_tls() {
        let plain = login_cookie("fm_1", &HeaderMap::new());
        assert_eq!(
            plain,
            "foldmold_token=fm_1; HttpOnly; SameSite=Strict; Path=/; Max-Age=2592000"
        );
        let tls = login_cookie("fm_1", &headers(&[("x-forwarded-proto", "https")]));
        assert!(tls.ends_with("; Secure"), "{tls}");
        assert!(logout_cookie(&HeaderMap::new()).contains("Max-Age=0"));
    }

    #[test]
    fn only_posts_from_the_same_host_pass() {
        let ok = headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:8080"),
        ]);
        assert_eq!(cross_origin(&ok), None);
        let by_referer = headers(&[
            ("host", "shop:8080"),
            ("referer", "http://shop:8080/jobs/3?x=1"),
        ]);
        assert_eq!(cross_origin(&by_referer), None);
        for bad in [
            headers(&[
                ("host", "127.0.0.1:8080"),
                ("origin", "http://evil.example"),
            ]),
            headers(&[
                ("host", "127.0.0.1:8080"),
                ("origin", "http://127.0.0.1:9999"),
            ]),
            headers(&[("host", "127.0.0.1:8080"), ("origin", "null")]),
            headers(&[
                ("host", "127.0.0.1:8080"),
                ("referer", "http://127.0.0.1:8080.evil.example/"),
            ]),
            headers(&[("host", "127.0.0.1:8080")]),
            // No Host: nothing to compare the origin with.
            headers(&[("origin", "http://127.0.0.1:8080")]),
            // A forwarded host the client chose is not believed.
            headers(&[
                ("host", "127.0.0.1:8080"),
                ("x-forwarded-host", "evil.example"),
                ("origin", "http://evil.example"),
            ]),
        ] {
            assert!(cross_origin(&bad).is_some(), "{bad:?}");
        }
    }

    #[test]
    fn logins_only_send_people_back_to_this_site() {
        assert_eq!(local_path(Some("/jobs/3")), "/jobs/3");
        assert_eq!(local_path(Some("//evil.example/")), "/");
        assert_eq!(local_path(Some("https://evil.example/")), "/");
        assert_eq!(local_path(Some("/\\evil")), "/");
        assert_eq!(local_path(None), "/");
        // What a browser makes of these is another site, or they cannot be a header at all.
        for bad in [
            "/\t/evil.example",
            "/\n/evil.example",
            "/\r\nSet-Cookie: x=1",
            "/a\0b",
            "/ /evil",
            "/jobs/é",
        ] {
            assert_eq!(local_path(Some(bad)), "/", "{bad:?}");
        }
        assert_eq!(
            local_path(Some("/jobs?state=ready&x=%09")),
            "/jobs?state=ready&x=%09"
        );
    }
}
