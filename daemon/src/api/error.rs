//! Errors as JSON `{error, message, field?}` with their HTTP status: the one place statuses are chosen.

use crate::error::Error;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// The body of every error response.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    /// A stable code: `bad_request`, `unauthorized`, `forbidden`, `not_found`, `conflict`, `too_large`,
    /// `invalid`, `too_many_jobs`, `device_busy`, `device_unavailable`, `unsupported_media_type`, `busy`, `internal`.
    pub error: &'static str,
    /// What is wrong and what to do.
    pub message: String,
    /// The field (or multipart part, or query parameter) at fault.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl Error {
    /// The status and code of an error.
    pub fn status(&self) -> (StatusCode, &'static str) {
        match self {
            Error::BadRequest(_) => (StatusCode::BAD_REQUEST, "bad_request"),
            Error::Unauthorized => (StatusCode::UNAUTHORIZED, "unauthorized"),
            Error::Forbidden(_) => (StatusCode::FORBIDDEN, "forbidden"),
            Error::NotFound(_) => (StatusCode::NOT_FOUND, "not_found"),
            Error::Conflict(_) => (StatusCode::CONFLICT, "conflict"),
            Error::TooLarge(_) => (StatusCode::PAYLOAD_TOO_LARGE, "too_large"),
            Error::UnsupportedMediaType(_) => {
                (StatusCode::UNSUPPORTED_MEDIA_TYPE, "unsupported_media_type")
            }
            Error::Invalid { .. } => (StatusCode::UNPROCESSABLE_ENTITY, "invalid"),
            Error::TooMany(_) => (StatusCode::TOO_MANY_REQUESTS, "too_many_jobs"),
            Error::DeviceUnavailable(_) => (StatusCode::SERVICE_UNAVAILABLE, "device_unavailable"),
            Error::Busy(_) => (StatusCode::SERVICE_UNAVAILABLE, "busy"),
            Error::Internal(_) => (StatusCode::INTERNAL_SERVER_ERROR, "internal"),
        }
    }
}

impl IntoResponse for Error {
    fn into_response(self) -> Response {
        let (status, code) = self.status();
        if status == StatusCode::INTERNAL_SERVER_ERROR {
            tracing::error!("{self}");
        }
        let field = match &self {
            Error::Invalid { field, .. } => Some(field.clone()),
            _ => None,
        };
        // Whatever the message quotes of the request, a short excerpt of it at most.
        let body = ErrorBody {
            error: code,
            message: crate::limits::excerpt(&self.to_string()),
            field,
        };
        let mut response = (status, axum::Json(body)).into_response();
        if status == StatusCode::UNAUTHORIZED {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        if matches!(self, Error::DeviceUnavailable(_)) {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from_static("30"));
        }
        response
    }
}

/// Reads a JSON body: a syntax error is a 400, a wrong or unknown field a 422 naming it.
pub fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, Error> {
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() || inner.is_io() {
            return Error::BadRequest(format!("the body is not JSON: {inner}"));
        }
        let text = inner.to_string();
        let named = || {
            let name = foldmold_core::settings::unknown_field_name(&text)
                .or_else(|| {
                    let rest = text.strip_prefix("missing field `")?;
                    rest.rfind('`').map(|end| &rest[..end])
                })
                .unwrap_or("");
            if name.is_empty() { "body" } else { name }.to_string()
        };
        let field = if path != "." && !path.is_empty() {
            path
        } else if text.starts_with("unknown field") || text.starts_with("missing field") {
            named()
        } else {
            "body".to_string()
        };
        Error::invalid(&field, text)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Body {
        device: String,
        #[serde(default)]
        page: Option<i64>,
    }

    #[test]
    fn json_errors_name_the_field() {
        match parse_json::<Body>(br#"{"device": "sim", "pgae": 1}"#).unwrap_err() {
            Error::Invalid { field, .. } => assert_eq!(field, "pgae"),
            e => panic!("{e:?}"),
        }
        match parse_json::<Body>(br#"{"device": "sim", "page": "one"}"#).unwrap_err() {
            Error::Invalid { field, .. } => assert_eq!(field, "page"),
            e => panic!("{e:?}"),
        }
        match parse_json::<Body>(br#"{"device": "sim", "a`b`c": 1}"#).unwrap_err() {
            Error::Invalid { field, .. } => assert_eq!(field, "a`b`c"),
            e => panic!("{e:?}"),
        }
        match parse_json::<Body>(br#"{}"#).unwrap_err() {
            Error::Invalid { field, .. } => assert_eq!(field, "device"),
            e => panic!("{e:?}"),
        }
        assert!(matches!(
            parse_json::<Body>(b"{nope").unwrap_err(),
            Error::BadRequest(_)
        ));
    }

    #[test]
    fn client_errors_are_never_500() {
        let all = [
            Error::BadRequest(String::new()),
            Error::Unauthorized,
            Error::Forbidden(String::new()),
            Error::NotFound(String::new()),
            Error::Conflict(String::new()),
            Error::TooLarge(String::new()),
            Error::invalid("x", ""),
            Error::TooMany(String::new()),
            Error::DeviceUnavailable(String::new()),
        ];
        let codes: Vec<u16> = all.iter().map(|e| e.status().0.as_u16()).collect();
        assert_eq!(codes, [400, 401, 403, 404, 409, 413, 422, 429, 503]);
    }
}
