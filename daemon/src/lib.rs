//! The FoldMold workshop daemon as a library.
//!
//! Makers submit molds over HTTP, workers turn meshes into patterns off the async threads, an operator starts
//! each cut on a device, and everyone watches the queue live over server-sent events. State lives in a [`Store`]
//! (SQLite with WAL by default, or PostgreSQL, which several daemons may share: see [`workshop`]), every job state change is a guarded update recorded in an append-only event table, and after a
//! crash jobs are put in the state the rules give (`generating → queued`, `cutting → interrupted`).
//!
//! [`serve`] takes an already bound listener, a [`Config`] and a shutdown signal, so tests bind port 0 and run
//! the daemon in-process; [`serve_with_cutters`] does the same with cutters the caller made (mocks).
#![deny(missing_docs)]

pub mod api;
pub mod app;
pub mod auth;
pub mod bus;
pub mod config;
pub mod dashboard;
pub mod devices;
pub mod error;
pub mod export;
pub mod files;
pub mod generate;
pub mod limits;
pub mod metrics;
pub mod model;
pub mod server;
pub mod store;
pub mod workshop;

pub use config::Config;
pub use store::{PgStore, SqliteStore, Store};

use app::App;
use devices::Device;
use foldmold_drivers::Cutter;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

/// Why the daemon could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The data directory could not be made or used.
    #[error("data directory {path}: {source}")]
    DataDir {
        /// The directory.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The store could not be opened or migrated.
    #[error(transparent)]
    Store(#[from] store::StoreError),
    /// The configuration cannot be used.
    #[error("configuration: {0}")]
    Config(String),
    /// Two devices with one id.
    #[error("two devices have the id {0:?}; give each [[devices]] entry its own `id`")]
    DuplicateDevice(String),
    /// The server failed.
    #[error("server: {0}")]
    Io(#[from] std::io::Error),
}

/// Opens the configured store and applies its migrations: SQLite (by default in the data directory, created if
/// needed) or PostgreSQL, acting as this daemon ([`Config::daemon_id`]).
pub async fn open_store(config: &Config) -> Result<Arc<dyn Store>, ServeError> {
    match config.database().map_err(ServeError::Config)? {
        config::Database::Sqlite(path) => {
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(&config.data_dir)
                .to_path_buf();
            std::fs::create_dir_all(&dir)
                .map_err(|source| ServeError::DataDir { path: dir, source })?;
            let store = SqliteStore::open(&path).await?;
            // The database holds token hashes and everyone's jobs: not for other users, whatever the umask.
            let beside = |suffix: &str| {
                let mut name = path.clone().into_os_string();
                name.push(suffix);
                std::path::PathBuf::from(name)
            };
            for file in [path.clone(), beside("-wal"), beside("-shm")] {
                if file.exists() {
                    files::private(&file).map_err(|source| ServeError::DataDir {
                        path: file.clone(),
                        source,
                    })?;
                }
            }
            Ok(Arc::new(store))
        }
        config::Database::Postgres(url) => {
            let store = PgStore::open(&url, &config.daemon_id())
                .await
                .map_err(|e| {
                    ServeError::Config(format!(
                        "cannot open the PostgreSQL database {}: {e}",
                        config::redact(&url)
                    ))
                })?;
            Ok(Arc::new(store))
        }
    }
}

/// Runs the daemon with the devices of the configuration until `shutdown` resolves.
pub async fn serve(
    listener: tokio::net::TcpListener,
    config: Config,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let configs = config.devices.clone();
    let devices = tokio::task::spawn_blocking(move || {
        configs
            .into_iter()
            .map(Device::from_config)
            .collect::<Vec<_>>()
    })
    .await
    .map_err(|e| ServeError::Io(std::io::Error::other(e.to_string())))?;
    run(listener, config, devices, shutdown).await
}

/// Runs the daemon with the given cutters, by id, in place of the configured devices, until `shutdown` resolves.
pub async fn serve_with_cutters(
    listener: tokio::net::TcpListener,
    config: Config,
    cutters: Vec<(String, Box<dyn Cutter>)>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let devices = cutters
        .into_iter()
        .map(|(id, c)| Device::new(c, Some(id), None, None))
        .collect();
    run(listener, config, devices, shutdown).await
}

async fn run(
    listener: tokio::net::TcpListener,
    config: Config,
    devices: Vec<Device>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let mut ids = std::collections::BTreeSet::new();
    for d in &devices {
        if !ids.insert(d.id.clone()) {
            return Err(ServeError::DuplicateDevice(d.id.clone()));
        }
    }
    let store = open_store(&config).await?;
    let files = files::Files::open(&config.data_dir).map_err(|source| ServeError::DataDir {
        path: config.data_dir.clone(),
        source,
    })?;
    let recovered = store.recover().await?;
    for e in &recovered {
        tracing::warn!(job = %e.subject_id, "recovered: {} → {}", e.from.as_deref().unwrap_or("?"), e.to.as_deref().unwrap_or("?"));
    }
    for t in &config.tokens {
        match store
            .create_person(&t.name, t.role, &t.sha256.to_ascii_lowercase())
            .await
        {
            Ok(_) | Err(store::StoreError::PersonExists(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let app = Arc::new(App::new(
        config,
        store,
        files,
        devices.into_iter().map(Arc::new).collect(),
    ));
    app.join_workshop().await?;
    app.announce_devices().await;
    tokio::spawn(app.clone().generation_loop());

    let addr = listener.local_addr()?;
    tracing::info!(%addr, devices = app.devices.len(), "FoldMold daemon ready");
    notify_ready();

    let token = app.shutdown.clone();
    tokio::spawn(async move {
        shutdown.await;
        token.cancel();
    });
    let stopping = app.clone();
    tokio::spawn(async move {
        stopping.shutdown.cancelled().await;
        tracing::info!("stopping: running cuts are being stopped safely");
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
        stopping.stop_cuts(Duration::from_secs(30)).await;
    });
    let router = api::router(app.clone());
    let header_read = Duration::from_secs(app.config.limits.header_read_seconds.max(1));
    let server = server::serve(listener, router, header_read, app.shutdown.clone());
    // Open requests get a few seconds to finish once the daemon is stopping, never more: the stop must end within
    // systemd's TimeoutStopSec whatever a client does.
    let drained = async {
        app.shutdown.cancelled().await;
        tokio::time::sleep(REQUEST_DRAIN).await;
    };
    tokio::select! {
        () = server => {}
        () = drained => tracing::warn!(
            "requests were still open {} s after the stop began; they are dropped",
            REQUEST_DRAIN.as_secs()
        ),
    }
    app.stop_cuts(Duration::from_secs(30)).await;
    // Generation processes are killed as their tasks see the stop; their jobs go back to the queue.
    app.generations.close();
    if tokio::time::timeout(Duration::from_secs(5), app.generations.wait())
        .await
        .is_err()
    {
        tracing::warn!("a generation task did not end within 5 s of the stop");
    }
    // Whatever is still generating or cutting now goes where a restart would put it.
    app.store.recover().await?;
    app.leave_workshop().await;
    tracing::info!("stopped");
    Ok(())
}

/// How long open requests may go on once the daemon is stopping.
const REQUEST_DRAIN: Duration = Duration::from_secs(5);

/// Tells systemd (when it started us with `Type=notify`) that we are ready, and pings its watchdog.
fn notify_ready() {
    let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
    let mut usec = 0u64;
    if sd_notify::watchdog_enabled(false, &mut usec) && usec > 0 {
        let every = Duration::from_micros(usec / 2);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(every);
            loop {
                tick.tick().await;
                let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Watchdog]);
            }
        });
    }
}
