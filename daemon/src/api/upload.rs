//! Reading uploads within a person's limits, for the API's `POST /api/v1/jobs` and the dashboard's `POST /submit`.
//!
//! A request that is refused while the client is still sending it (too large, over the person's job limit, a bad
//! part) is read to its end before the answer goes out, up to the route's body limit: a server that answers and
//! closes with bytes unread makes the client see a broken connection instead of the answer.

use crate::app::App;
use crate::error::Error;
use crate::model::Person;
use axum::body::Body;
use axum::extract::multipart::{Field, Multipart};
use axum::extract::Request;
use axum::http::{header, StatusCode};

/// How far a declared `Content-Length` may exceed the person's upload limit (the multipart framing and the
/// settings) before the request is refused unread.
const FRAMING_SLACK: u64 = 64 << 10;

/// Lets a submission in, or refuses it before reading it: with `too_large()` when its declared length is over
/// `limit` (the person's upload limit), with 429 when the person has as many open jobs as they may. A refused
/// body is read and dropped first, so the client gets the answer. Nothing is stored either way.
pub(crate) async fn admit(
    app: &App,
    person: &Person,
    request: Request,
    limit: u64,
    too_large: impl Fn() -> Error,
) -> Result<Request, Error> {
    let declared = request
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    let refusal = if declared.is_some_and(|n| n > limit.saturating_add(FRAMING_SLACK)) {
        too_large()
    } else {
        match app.check_job_limit(person).await {
            Ok(()) => return Ok(request),
            Err(e) => e,
        }
    };
    drain(
        request.into_body(),
        app.config.limits.largest_upload_bytes(),
    )
    .await;
    Err(refusal)
}

/// Reads one part of a multipart body whole, when it fits in `budget` bytes (what the person may still upload
/// after the parts already read). Over the budget the part's remaining bytes are read and dropped and the error is
/// `too_large()`; the caller then reads the rest of the body with [`drain_parts`] before answering. `what` names
/// the part in the message of a broken one (`"the mesh part"`).
pub(crate) async fn read_part(
    mut field: Field<'_>,
    budget: u64,
    what: &str,
    too_large: impl Fn() -> Error,
) -> Result<Vec<u8>, Error> {
    let mut bytes = Vec::new();
    loop {
        match field.chunk().await {
            Ok(Some(chunk)) => {
                if (bytes.len() + chunk.len()) as u64 > budget {
                    while let Ok(Some(_)) = field.chunk().await {}
                    return Err(too_large());
                }
                bytes.extend_from_slice(&chunk);
            }
            Ok(None) => return Ok(bytes),
            Err(e) if e.status() == StatusCode::PAYLOAD_TOO_LARGE => return Err(too_large()),
            Err(e) => {
                return Err(Error::BadRequest(format!(
                    "{what} is broken: {}",
                    e.body_text()
                )))
            }
        }
    }
}

/// Reads and drops the rest of a multipart body (it ends at the route's body limit or at a broken part).
pub(crate) async fn drain_parts(multipart: &mut Multipart) {
    while let Ok(Some(mut field)) = multipart.next_field().await {
        while let Ok(Some(_)) = field.chunk().await {}
    }
}

/// Reads and drops a request body, up to `max` bytes.
pub(crate) async fn drain(body: Body, max: u64) {
    use futures::StreamExt;
    let mut stream = body.into_data_stream();
    let mut seen = 0u64;
    while let Some(Ok(chunk)) = stream.next().await {
        seen += chunk.len() as u64;
        if seen > max {
            break;
        }
    }
}
