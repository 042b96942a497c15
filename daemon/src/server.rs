//! The HTTP server under the router: what `axum::serve` does (accepting connections, HTTP/1 with upgrades
//! through hyper-util, a graceful stop that lets open requests finish), plus a time limit on reading a request's
//! headers (`limits.header_read_seconds`) that `axum::serve` has no way to set: a client that opens a connection
//! and trickles its headers, or never sends them, is dropped at the limit instead of holding a connection (and
//! its memory) for as long as it likes. The same limit closes a kept-alive connection that sends no further
//! request.

use axum::body::Body;
use axum::extract::Request;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::service::TowerToHyperService;
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tower::ServiceExt;

/// Serves `router` on `listener` until `stop` is cancelled, then stops accepting, lets each connection finish
/// the request it is answering, and returns once every connection is closed. Each connection has
/// `header_read_timeout` to send a request's headers (from its opening, or from the end of the previous answer).
pub async fn serve(
    listener: tokio::net::TcpListener,
    router: Router,
    header_read_timeout: Duration,
    stop: CancellationToken,
) {
    // axum's `Listener` for a TCP listener: an accept error (too many open files, ...) is logged and waited out
    // instead of ending the server.
    use axum::serve::Listener;
    let mut listener = listener;
    let connections = TaskTracker::new();
    loop {
        let (io, remote) = tokio::select! {
            accepted = Listener::accept(&mut listener) => accepted,
            () = stop.cancelled() => break,
        };
        let service = TowerToHyperService::new(
            router
                .clone()
                .map_request(|r: Request<Incoming>| r.map(Body::new)),
        );
        let stop = stop.clone();
        connections.spawn(async move {
            let mut builder = Builder::new(TokioExecutor::new());
            builder
                .http1()
                .timer(TokioTimer::new())
                .header_read_timeout(header_read_timeout);
            let conn = builder.serve_connection_with_upgrades(TokioIo::new(io), service);
            let mut conn = std::pin::pin!(conn);
            let ended = tokio::select! {
                ended = conn.as_mut() => ended,
                () = stop.cancelled() => {
                    conn.as_mut().graceful_shutdown();
                    conn.await
                }
            };
            if let Err(e) = ended {
                tracing::debug!(%remote, "connection ended: {e}");
            }
        });
    }
    drop(listener);
    connections.close();
    connections.wait().await;
}
