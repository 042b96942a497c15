//! The daemon's configuration: defaults, a TOML file and `FOLDMOLD_` environment variables, in that order.
//!
//! Nested keys in the environment use a double underscore: `FOLDMOLD_LIMITS__MAX_QUEUED_JOBS=5`.

use crate::model::Role;
use figment::providers::{Env, Format, Serialized, Toml};
use figment::Figment;
use foldmold_drivers::ToolSettings;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// Everything the daemon is configured with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Address and port to listen on.
    pub listen: SocketAddr,
    /// Directory of the database, uploads and patterns.
    pub data_dir: PathBuf,
    /// Logging.
    pub log: LogConfig,
    /// The cutters this daemon drives.
    pub devices: Vec<DeviceConfig>,
    /// Limits on work and people.
    pub limits: Limits,
    /// Tokens given in the configuration (as SHA-256 hashes), added to the store at start.
    pub tokens: Vec<TokenConfig>,
    /// The database URL: `sqlite:PATH` or `postgres://USER:PASSWORD@HOST:PORT/DB`. Absent means SQLite in the data
    /// directory (`DATA_DIR/foldmold.db`). Several daemons sharing one PostgreSQL database share one queue.
    pub database: Option<String>,
    /// This daemon's id among the daemons sharing a database (default: the host name and a hash of the data
    /// directory, e.g. `shop-pc-1a2b3c4d`).
    pub daemon_id: Option<String>,
    /// Seconds a daemon's device registration lasts without a heartbeat (heartbeats come every third of it).
    /// When it runs out, the other daemons show its devices offline and mark its cutting jobs interrupted.
    pub lease_seconds: f64,
    /// The program that makes patterns, one child process per job (`PROGRAM __generate ...`); default: this
    /// `foldmold` executable itself. Tests that run the daemon inside their own process name a helper here.
    pub generator: Option<PathBuf>,
}

/// Which database the daemon keeps its state in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Database {
    /// A SQLite file.
    Sqlite(PathBuf),
    /// A PostgreSQL server (the URL as given).
    Postgres(String),
}

impl Database {
    /// Reads a database URL: `sqlite:PATH` (also `sqlite://PATH`) or `postgres://...` (`postgresql://...`).
    pub fn parse(url: &str) -> Result<Database, String> {
        let url = url.trim();
        if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            return Ok(Database::Postgres(url.to_string()));
        }
        if let Some(rest) = url.strip_prefix("sqlite:") {
            let path = rest.strip_prefix("//").unwrap_or(rest);
            let path = path.split('?').next().unwrap_or("");
            if path.is_empty() {
                return Err(format!(
                    "the database URL {url:?} names no file; write sqlite:/var/lib/foldmold/foldmold.db"
                ));
            }
            return Ok(Database::Sqlite(PathBuf::from(path)));
        }
        Err(format!(
            "the database URL {:?} is neither sqlite:PATH nor postgres://USER:PASSWORD@HOST/DB",
            redact(url)
        ))
    }
}

/// A database URL with its password replaced by `***`, for messages and logs.
pub fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let Some((auth, host)) = rest.split_once('@') else {
        return url.to_string();
    };
    match auth.split_once(':') {
        Some((user, _)) => format!("{scheme}://{user}:***@{host}"),
        None => url.to_string(),
    }
}

impl Default for Config {
    fn default() -> Self {
        Config {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            data_dir: PathBuf::from("foldmold-data"),
            log: LogConfig::default(),
            devices: vec![DeviceConfig::default()],
            limits: Limits::default(),
            tokens: Vec::new(),
            database: None,
            daemon_id: None,
            lease_seconds: 15.0,
            generator: None,
        }
    }
}

/// How logs are written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// `human` (the default) or `json` (one object a line).
    pub format: LogFormat,
    /// A tracing filter (`info`, `foldmold_daemon=debug,info`); `RUST_LOG` wins when set.
    pub level: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        LogConfig {
            format: LogFormat::Human,
            level: "info".into(),
        }
    }
}

/// The log line format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    /// Readable lines.
    Human,
    /// JSON lines.
    Json,
}

/// Which kind of cutter a device is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// The simulated cutter (no hardware).
    Sim,
    /// A Silhouette Cameo over USB.
    Cameo,
    /// A GRBL laser over a serial port.
    Grbl,
}

/// One cutter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    /// What it is.
    pub kind: DeviceKind,
    /// The id shown in the API (defaults to the driver's id, e.g. `sim`, `cameo:SERIAL`).
    #[serde(default)]
    pub id: Option<String>,
    /// Sim: how many times faster than a real machine it runs.
    #[serde(default)]
    pub speedup: Option<f64>,
    /// Sim: a file to which the simulator appends a line, flushed to disk, at the start and at the end of every
    /// cut (`start <plan fingerprint> page=N strokes=N`, `end <plan fingerprint> complete|cancelled`); for tests
    /// that check which cuts really ran, across crashes.
    #[serde(default)]
    pub cut_log: Option<PathBuf>,
    /// Cameo: the USB serial number (the first Cameo found when absent).
    #[serde(default)]
    pub serial: Option<String>,
    /// GRBL: the serial port (`/dev/ttyUSB0`).
    #[serde(default)]
    pub port: Option<String>,
    /// GRBL: the baud rate (115200 when absent).
    #[serde(default)]
    pub baud: Option<u32>,
    /// Default tool settings per line kind (the operator may override them per cut).
    #[serde(default)]
    pub tools: Option<ToolDefaults>,
}

impl Default for DeviceConfig {
    fn default() -> Self {
        DeviceConfig {
            kind: DeviceKind::Sim,
            id: None,
            speedup: None,
            cut_log: None,
            serial: None,
            port: None,
            baud: None,
            tools: None,
        }
    }
}

/// Tool settings for each line kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ToolDefaults {
    /// Draw paths.
    #[schema(value_type = Object)]
    pub draw: ToolSettings,
    /// Score paths.
    #[schema(value_type = Object)]
    pub score: ToolSettings,
    /// Cut paths.
    #[schema(value_type = Object)]
    pub cut: ToolSettings,
}

fn tool(speed: f64, force: Option<u32>, power_pct: Option<f64>) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed,
        force,
        depth: None,
        power_pct,
        passes: 1,
        air_assist: false,
    }
}

impl ToolDefaults {
    /// Settings that suit a model: a Cameo (speed 1–10, force 1–33), a laser (mm/min and power) or anything else.
    pub fn for_model(model: &str) -> ToolDefaults {
        let m = model.to_ascii_lowercase();
        if m.contains("grbl") || m.contains("laser") {
            ToolDefaults {
                draw: tool(3000.0, None, Some(5.0)),
                score: tool(1500.0, None, Some(20.0)),
                cut: tool(400.0, None, Some(80.0)),
            }
        } else {
            ToolDefaults {
                draw: tool(5.0, Some(8), None),
                score: tool(5.0, Some(10), None),
                cut: tool(3.0, Some(20), None),
            }
        }
    }
}

/// Limits on work and people.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Jobs a person may have queued, generating or ready at once.
    pub max_queued_jobs: u32,
    /// Largest upload a person may send, in MiB.
    pub max_upload_mib: u64,
    /// Generation workers running at once.
    pub generation_workers: usize,
    /// Threads (cores) each generation process spreads its work over (its `RAYON_NUM_THREADS`); 0 gives each
    /// worker an equal share of the machine's cores (at least one).
    pub generation_threads: usize,
    /// Seconds one generation may take before it is failed.
    pub generation_seconds: u64,
    /// Faces of the mesh to unfold, after subdivision: a submission over it is refused before any work.
    pub max_faces: u64,
    /// Corners of one face of a mesh file (a polygon's cleaning costs the square of its corners).
    pub max_face_corners: u64,
    /// Paths of a pattern (submitted or made).
    pub max_pattern_paths: u64,
    /// Points of one path of a pattern.
    pub max_path_points: u64,
    /// Points of all the paths of a pattern together.
    pub max_pattern_points: u64,
    /// Pixels of one PNG render (all pages together).
    pub max_render_pixels: u64,
    /// PNG renders running at once (each holds its pixels in memory).
    pub max_renders: usize,
    /// Bytes of the `settings` of a submission.
    pub max_settings_bytes: u64,
    /// Bytes of one message stored or sent back (an error quoting its input quotes a short excerpt of it).
    pub max_message_bytes: usize,
    /// Address space of one generation process, MiB: past it the generation fails, the daemon goes on.
    pub generation_memory_mib: u64,
    /// Failed jobs a person may keep; past it the oldest failed job is deleted when a new one fails.
    pub max_failed_jobs: u32,
    /// Everything a person's jobs keep stored (uploads and patterns, each counted once per person), MiB.
    pub max_stored_mib: u64,
    /// Seconds one request may take to be answered (an upload included); past it the answer is 408.
    pub request_seconds: u64,
    /// Seconds a client may leave between two pieces of a request's body; past it the request is dropped.
    pub body_idle_seconds: u64,
    /// Seconds a client has to send a request's headers, from opening its connection (or from the end of the
    /// previous answer on a kept-alive one); past it the connection is closed.
    pub header_read_seconds: u64,
    /// Requests handled at once; past it a request is answered 503 at once (open event streams do not count).
    pub max_requests: usize,
    /// Per-person overrides, by name.
    pub people: BTreeMap<String, PersonLimits>,
}

impl Limits {
    /// The threads one generation process gets: `generation_threads`, or when 0 the machine's cores shared
    /// equally among the `generation_workers` (at least one each).
    pub fn threads_per_generation(&self) -> usize {
        if self.generation_threads > 0 {
            return self.generation_threads;
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        (cores / self.generation_workers.max(1)).max(1)
    }
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_queued_jobs: 20,
            max_upload_mib: 64,
            generation_workers: 1,
            generation_threads: 0,
            generation_seconds: 300,
            max_faces: 250_000,
            max_face_corners: 1_000,
            max_pattern_paths: 250_000,
            max_path_points: 100_000,
            max_pattern_points: 5_000_000,
            max_render_pixels: 100_000_000,
            max_renders: 2,
            max_settings_bytes: 64 << 10,
            max_message_bytes: 1_000,
            generation_memory_mib: 3_072,
            max_failed_jobs: 20,
            max_stored_mib: 512,
            request_seconds: 300,
            body_idle_seconds: 30,
            header_read_seconds: 20,
            max_requests: 512,
            people: BTreeMap::new(),
        }
    }
}

/// One person's limits (unset fields take the general limit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PersonLimits {
    /// Jobs queued, generating or ready at once.
    #[serde(default)]
    pub max_queued_jobs: Option<u32>,
    /// Largest upload, in MiB.
    #[serde(default)]
    pub max_upload_mib: Option<u64>,
    /// Everything their jobs keep stored, in MiB.
    #[serde(default)]
    pub max_stored_mib: Option<u64>,
}

impl Limits {
    /// How many open jobs `name` may have.
    pub fn queued_jobs_of(&self, name: &str) -> u32 {
        self.people
            .get(name)
            .and_then(|p| p.max_queued_jobs)
            .unwrap_or(self.max_queued_jobs)
    }
    /// The largest upload of `name`, in bytes.
    pub fn upload_bytes_of(&self, name: &str) -> u64 {
        self.people
            .get(name)
            .and_then(|p| p.max_upload_mib)
            .unwrap_or(self.max_upload_mib)
            .saturating_mul(1 << 20)
    }
    /// What `name`'s jobs may keep stored, in bytes.
    pub fn stored_bytes_of(&self, name: &str) -> u64 {
        self.people
            .get(name)
            .and_then(|p| p.max_stored_mib)
            .unwrap_or(self.max_stored_mib)
            .saturating_mul(1 << 20)
    }
    /// The largest upload of anyone, in bytes.
    pub fn largest_upload_bytes(&self) -> u64 {
        let most = self
            .people
            .values()
            .filter_map(|p| p.max_upload_mib)
            .max()
            .unwrap_or(0)
            .max(self.max_upload_mib);
        most.saturating_mul(1 << 20)
    }
}

/// A token given in the configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TokenConfig {
    /// The person.
    pub name: String,
    /// Their role.
    pub role: Role,
    /// SHA-256 of the token, hex (`printf %s TOKEN | sha256sum`).
    pub sha256: String,
}

/// Why the configuration could not be read.
#[derive(Debug, thiserror::Error)]
#[error("configuration: {0}")]
pub struct ConfigError(#[from] Box<figment::Error>);

const TOP_LEVEL: [&str; 10] = [
    "listen",
    "data_dir",
    "log",
    "devices",
    "limits",
    "tokens",
    "database",
    "daemon_id",
    "lease_seconds",
    "generator",
];

impl Config {
    /// Reads the defaults, then `file` (when given), then `FOLDMOLD_*` variables.
    pub fn load(file: Option<&Path>) -> Result<Config, ConfigError> {
        let mut figment = Figment::from(Serialized::defaults(Config::default()));
        if let Some(path) = file {
            figment = figment.merge(Toml::file_exact(path));
        }
        let env = Env::prefixed("FOLDMOLD_").split("__").filter(|key| {
            let first = key
                .as_str()
                .split('.')
                .next()
                .unwrap_or("")
                .to_ascii_lowercase();
            TOP_LEVEL.contains(&first.as_str())
        });
        figment = figment.merge(env);
        figment.extract().map_err(|e| ConfigError(Box::new(e)))
    }

    /// Reads a configuration from TOML text alone (no environment).
    pub fn from_toml(text: &str) -> Result<Config, ConfigError> {
        Figment::from(Serialized::defaults(Config::default()))
            .merge(Toml::string(text))
            .extract()
            .map_err(|e| ConfigError(Box::new(e)))
    }

    /// The SQLite database file of the data directory (used when `database` is not set).
    pub fn database_path(&self) -> PathBuf {
        self.data_dir.join("foldmold.db")
    }

    /// The database in force: `database` when set, else SQLite in the data directory.
    pub fn database(&self) -> Result<Database, String> {
        match &self.database {
            Some(url) => Database::parse(url).map_err(|e| format!("`database`: {e}")),
            None => Ok(Database::Sqlite(self.database_path())),
        }
    }

    /// This daemon's id: `daemon_id` when set, else the host name and a hash of the (absolute) data directory.
    pub fn daemon_id(&self) -> String {
        if let Some(id) = &self.daemon_id {
            return id.clone();
        }
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "foldmold".into());
        let dir = std::path::absolute(&self.data_dir).unwrap_or_else(|_| self.data_dir.clone());
        let hash = crate::files::sha256_hex(dir.to_string_lossy().as_bytes());
        format!("{host}-{}", &hash[..8])
    }

    /// How long a device registration lasts without a heartbeat (at least 1 s).
    pub fn lease(&self) -> std::time::Duration {
        std::time::Duration::from_secs_f64(if self.lease_seconds.is_finite() {
            self.lease_seconds.max(1.0)
        } else {
            15.0
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_generation_gets_the_threads_configured_or_a_share_of_the_cores() {
        let c = Config::from_toml("[limits]\ngeneration_threads = 3\n").unwrap();
        assert_eq!(c.limits.threads_per_generation(), 3);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let shared = Config::from_toml("[limits]\ngeneration_workers = 1\n").unwrap();
        assert_eq!(shared.limits.generation_threads, 0);
        assert_eq!(shared.limits.threads_per_generation(), cores);
        // More workers than cores: one thread each, never none.
        let many =
            Config::from_toml(&format!("[limits]\ngeneration_workers = {}\n", cores * 4)).unwrap();
        assert_eq!(many.limits.threads_per_generation(), 1);
    }

    #[test]
    fn defaults_listen_on_loopback_with_one_sim_cutter() {
        let c = Config::from_toml("").unwrap();
        assert_eq!(c.listen.to_string(), "127.0.0.1:8080");
        assert_eq!(c.data_dir, PathBuf::from("foldmold-data"));
        assert_eq!(c.devices.len(), 1);
        assert_eq!(c.devices[0].kind, DeviceKind::Sim);
        assert_eq!(c.limits.upload_bytes_of("anyone"), 64 << 20);
    }

    #[test]
    fn toml_sets_devices_and_person_limits() {
        let c = Config::from_toml(
            r#"
            listen = "0.0.0.0:9000"
            [[devices]]
            kind = "grbl"
            port = "/dev/ttyUSB0"
            baud = 115200
            [limits]
            max_queued_jobs = 3
            [limits.people.ana]
            max_upload_mib = 1
            "#,
        )
        .unwrap();
        assert_eq!(c.listen.port(), 9000);
        assert_eq!(c.devices[0].kind, DeviceKind::Grbl);
        assert_eq!(c.devices[0].port.as_deref(), Some("/dev/ttyUSB0"));
        assert_eq!(c.limits.queued_jobs_of("ana"), 3);
        assert_eq!(c.limits.upload_bytes_of("ana"), 1 << 20);
        assert_eq!(c.limits.upload_bytes_of("bo"), 64 << 20);
        assert_eq!(c.devices[0].cut_log, None);
    }

    #[test]
    fn a_sim_device_may_name_a_cut_log() {
        let c = Config::from_toml(
            "[[devices]]\nkind = \"sim\"\nspeedup = 50\ncut_log = \"/tmp/cuts.log\"\n",
        )
        .unwrap();
        assert_eq!(c.devices[0].cut_log, Some(PathBuf::from("/tmp/cuts.log")));
    }

    #[test]
    fn the_example_configuration_reads() {
        let c = Config::from_toml(include_str!("../../systemd/foldmold.toml")).unwrap();
        let kinds: Vec<DeviceKind> = c.devices.iter().map(|d| d.kind).collect();
        assert_eq!(kinds, [DeviceKind::Cameo, DeviceKind::Grbl]);
        let laser = c.devices[1].tools.as_ref().unwrap();
        assert_eq!(
            (laser.cut.passes, laser.cut.power_pct, laser.cut.air_assist),
            (2, Some(80.0), true)
        );
        assert_eq!(c.data_dir, PathBuf::from("/var/lib/foldmold"));
    }

    #[test]
    fn the_database_url_picks_the_backend() {
        let c = Config::from_toml("data_dir = \"/srv/fm\"").unwrap();
        assert_eq!(
            c.database().unwrap(),
            Database::Sqlite(PathBuf::from("/srv/fm/foldmold.db"))
        );
        let c = Config::from_toml("database = \"sqlite:/tmp/x.db\"").unwrap();
        assert_eq!(
            c.database().unwrap(),
            Database::Sqlite(PathBuf::from("/tmp/x.db"))
        );
        let url = "postgres://fm:secret@10.0.0.2:5432/workshop";
        let c = Config::from_toml(&format!("database = \"{url}\"")).unwrap();
        assert_eq!(c.database().unwrap(), Database::Postgres(url.into()));
        let err = Database::parse("mysql://fm:secret@db/x").unwrap_err();
        assert!(
            err.contains("neither sqlite") && !err.contains("secret"),
            "{err}"
        );
        assert_eq!(redact(url), "postgres://fm:***@10.0.0.2:5432/workshop");
    }

    #[test]
    fn the_default_daemon_id_is_the_host_and_a_hash_of_the_data_dir() {
        let a = Config::from_toml("data_dir = \"/srv/a\"").unwrap();
        let b = Config::from_toml("data_dir = \"/srv/b\"").unwrap();
        assert_ne!(a.daemon_id(), b.daemon_id());
        assert_eq!(a.daemon_id(), a.clone().daemon_id());
        let named = Config::from_toml("daemon_id = \"bench-2\"\nlease_seconds = 3").unwrap();
        assert_eq!(named.daemon_id(), "bench-2");
        assert_eq!(named.lease(), std::time::Duration::from_secs(3));
    }

    #[test]
    fn a_misspelt_key_is_an_error_naming_it() {
        let err = Config::from_toml("[limits]\nmax_queued = 3\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("max_queued"), "{err}");
    }
}
