//! `foldmold serve`: runs the workshop daemon until SIGTERM or Ctrl-C.

use anyhow::Context;
use foldmold_daemon::config::LogFormat;
use foldmold_daemon::Config;
use std::net::SocketAddr;
use std::path::PathBuf;

/// Arguments of `foldmold serve`.
#[derive(clap::Args)]
pub struct Args {
    /// The configuration file (TOML); `FOLDMOLD_*` environment variables override it.
    #[arg(long, env = "FOLDMOLD_CONFIG")]
    pub config: Option<PathBuf>,
    /// Address and port to listen on (default 127.0.0.1:8080).
    #[arg(long, value_name = "ADDR:PORT")]
    pub listen: Option<SocketAddr>,
    /// Directory of the database, uploads and patterns (default ./foldmold-data).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// The database: `sqlite:PATH` or `postgres://USER:PASSWORD@HOST:PORT/DB` (default: SQLite in the data
    /// directory). Daemons given one PostgreSQL database share one queue.
    #[arg(long, value_name = "URL")]
    pub database: Option<String>,
}

/// Reads the configuration with the command-line overrides.
pub fn load(config: Option<&std::path::Path>, data_dir: Option<PathBuf>) -> anyhow::Result<Config> {
    let mut c = Config::load(config)?;
    if let Some(dir) = data_dir {
        c.data_dir = dir;
    }
    Ok(c)
}

fn init_logs(config: &Config) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(&config.log.level))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match config.log.format {
        LogFormat::Json => builder.json().init(),
        LogFormat::Human => builder.init(),
    }
}

/// Runs `foldmold serve`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config = load(args.config.as_deref(), args.data_dir)?;
    if let Some(listen) = args.listen {
        config.listen = listen;
    }
    if let Some(url) = args.database {
        foldmold_daemon::config::Database::parse(&url)
            .map_err(|e| anyhow::anyhow!("--database: {e}"))?;
        config.database = Some(url);
    }
    init_logs(&config);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let served = runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(config.listen)
            .await
            .with_context(|| {
                format!(
                    "cannot listen on {}; is another daemon running there?",
                    config.listen
                )
            })?;
        foldmold_daemon::serve(listener, config, stop_signal()).await?;
        Ok(())
    });
    // Blocking work still running (a render, a plan left behind by a cancel) is not waited for: the stop must
    // end within the service's stop timeout.
    runtime.shutdown_timeout(std::time::Duration::from_secs(1));
    served
}

async fn stop_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    match signal(SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM"),
                _ = tokio::signal::ctrl_c() => tracing::info!("interrupted"),
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
