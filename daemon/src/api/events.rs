//! `/api/v1/events`: server-sent events for every job and device change.
//!
//! Stored events carry their id (`id:`) and are named by subject (`event: job` or `event: device`); a client
//! that reconnects with `Last-Event-ID` (or `?after=ID`) first gets every stored event after that id, then the live
//! ones, each once and in order. Progress notes (`event: progress`) have no id: they are not history.

use super::{Caller, State};
use crate::bus::Live;
use crate::error::Error;
use crate::model::Event;
use axum::http::HeaderMap;
use axum::response::sse::{Event as SseEvent, KeepAlive, Sse};
use futures::Stream;
use std::collections::BTreeMap;
use std::convert::Infallible;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::mpsc;

const BATCH: i64 = 500;

fn stored(e: &Event) -> SseEvent {
    let data = serde_json::to_string(e).unwrap_or_else(|_| "{}".into());
    SseEvent::default()
        .id(e.id.to_string())
        .event(e.subject.as_str())
        .data(data)
}

/// The event stream.
#[utoipa::path(get, path = "/api/v1/events", tag = "events",
    params(("Last-Event-ID" = Option<i64>, Header, description = "Replay every event after this id"),
           ("after" = Option<i64>, Query, description = "The same as Last-Event-ID, for clients that cannot set headers")),
    responses((status = 200, description = "text/event-stream of `job`, `device` and `progress` events", body = Event),
        (status = 401, body = super::ErrorBody)), security(("bearer" = [])))]
pub async fn stream(
    _caller: Caller,
    axum::extract::State(app): axum::extract::State<State>,
    headers: HeaderMap,
    axum::extract::Query(q): axum::extract::Query<BTreeMap<String, String>>,
) -> Result<Sse<impl Stream<Item = Result<SseEvent, Infallible>>>, Error> {
    let token = headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(crate::auth::bearer)
        .ok_or(Error::Unauthorized)?;
    let sha = crate::auth::hash_token(token);
    open(app, &headers, &q, sha).await
}

/// How often an open stream checks that its token still holds (a revocation here is seen at once; one made by
/// `foldmold token revoke` or another daemon within this).
const TOKEN_CHECK: std::time::Duration = std::time::Duration::from_secs(5);

/// The event stream of `/api/v1/events` for a caller already let in (the dashboard's cookie-authenticated
/// `/dashboard/events` uses it too): replays after `Last-Event-ID` (or `?after=`), then goes live.
pub(crate) async fn open(
    app: State,
    headers: &HeaderMap,
    q: &BTreeMap<String, String>,
    token_sha256: String,
) -> Result<Sse<impl Stream<Item = Result<SseEvent, Infallible>>>, Error> {
    let given = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .map(str::to_string)
        .or_else(|| q.get("after").cloned());
    let after = match given {
        Some(text) => text
            .trim()
            .parse::<i64>()
            .map_err(|_| Error::invalid("Last-Event-ID", format!("{text:?} is not an event id")))?,
        None => app.store.last_event_id().await?,
    };
    // Listen before reading the store, so nothing stored in between is missed.
    let mut live = app.bus.subscribe();
    let (tx, rx) = mpsc::channel::<Result<SseEvent, Infallible>>(64);
    let app = app.clone();
    tokio::spawn(async move {
        let mut last = after;
        let mut check = tokio::time::interval(TOKEN_CHECK);
        check.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        check.tick().await;
        loop {
            loop {
                let batch = match app.store.events_after(last, BATCH).await {
                    Ok(b) => b,
                    Err(e) => {
                        tracing::error!("events stream: {e}");
                        return;
                    }
                };
                for e in &batch {
                    if tx.send(Ok(stored(e))).await.is_err() {
                        return;
                    }
                    last = e.id;
                }
                if (batch.len() as i64) < BATCH {
                    break;
                }
            }
            tokio::select! {
                msg = live.recv() => match msg {
                    Ok(Live::Stored) | Err(RecvError::Lagged(_)) => {}
                    Ok(Live::Progress(note)) => {
                        let data = serde_json::to_string(&note).unwrap_or_else(|_| "{}".into());
                        if tx.send(Ok(SseEvent::default().event("progress").data(data))).await.is_err() {
                            return;
                        }
                    }
                    Ok(Live::Revoked) => {
                        if !still_holds(&app, &token_sha256).await {
                            return;
                        }
                    }
                    Err(RecvError::Closed) => return,
                },
                _ = check.tick() => {
                    if !still_holds(&app, &token_sha256).await {
                        return;
                    }
                }
                _ = app.shutdown.cancelled() => return,
                _ = tx.closed() => return,
            }
        }
    });
    Ok(Sse::new(tokio_stream::wrappers::ReceiverStream::new(rx)).keep_alive(KeepAlive::default()))
}

/// Whether the token of a stream still lets its holder in (a store error keeps the stream: it is not a
/// revocation).
async fn still_holds(app: &State, token_sha256: &str) -> bool {
    match app.store.person_by_token(token_sha256).await {
        Ok(person) => person.is_some(),
        Err(e) => {
            tracing::warn!("events stream: could not check its token: {e}");
            true
        }
    }
}
