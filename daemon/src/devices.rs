//! The cutters this daemon drives: opening them from the configuration and their live status.

use crate::config::{DeviceConfig, DeviceKind, ToolDefaults};
use foldmold_drivers::{CutControl, Cutter, DeviceInfo, DeviceState};
use serde::Serialize;
use std::sync::{Arc, Mutex};

/// Device state names, in the order `/metrics` lists them.
pub const STATE_NAMES: [&str; 5] = ["idle", "cutting", "paused", "offline", "error"];

/// The name of a device state.
pub fn state_name(s: DeviceState) -> &'static str {
    match s {
        DeviceState::Idle => "idle",
        DeviceState::Cutting => "cutting",
        DeviceState::Paused => "paused",
        DeviceState::Offline => "offline",
        DeviceState::Error => "error",
    }
}

/// How much faster than a real machine the default simulated cutter runs, so a job cuts in seconds.
pub const DEFAULT_SIM_SPEEDUP: f64 = 20.0;

/// Opens the cutter a configuration entry names.
pub fn open(config: &DeviceConfig) -> Result<Box<dyn Cutter>, String> {
    match config.kind {
        DeviceKind::Sim => {
            let sim = foldmold_drivers::sim::SimCutter::new(
                config.speedup.unwrap_or(DEFAULT_SIM_SPEEDUP),
            );
            Ok(Box::new(match &config.cut_log {
                Some(path) => sim.with_cut_log(path),
                None => sim,
            }))
        }
        DeviceKind::Cameo => {
            let options = foldmold_drivers::gpgl::GpglOptions::default();
            let cutter = foldmold_drivers::usb::cameo_cutter(config.serial.as_deref(), options)
                .map_err(|e| e.to_string())?;
            Ok(Box::new(cutter))
        }
        DeviceKind::Grbl => {
            use foldmold_drivers::grbl::{GrblCutter, GrblOptions};
            use foldmold_drivers::serial::{SerialConfig, SerialLink};
            let port = config
                .port
                .as_deref()
                .ok_or("set `port` (e.g. \"/dev/ttyUSB0\") for a GRBL device")?;
            let serial = SerialConfig {
                baud: config.baud.unwrap_or(115_200),
                ..SerialConfig::default()
            };
            let link =
                SerialLink::open(port, &serial).map_err(|e| format!("cannot open {port}: {e}"))?;
            let options = GrblOptions {
                id: format!("grbl:{port}"),
                ..GrblOptions::default()
            };
            let cutter = GrblCutter::connect(link, options).map_err(|e| format!("{port}: {e}"))?;
            Ok(Box::new(cutter))
        }
    }
}

/// A device as the API shows it.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct DeviceView {
    /// Stable id.
    pub id: String,
    /// Model name.
    pub model: String,
    /// `idle`, `cutting`, `paused`, `offline` or `error`.
    pub state: String,
    /// The job it is cutting.
    pub current_job: Option<i64>,
    /// The last error it reported (cleared by a reset).
    pub last_error: Option<String>,
    /// Largest material, width × height in mm.
    pub max_mm: [f64; 2],
    /// Progress of the running page, 0–1.
    pub progress: Option<f64>,
    /// The default tool settings per line kind.
    pub tools: ToolDefaults,
    /// The jobs waiting for it, next first. The next one starts when an operator confirms its sheet is loaded.
    pub queue: Vec<i64>,
    /// The daemon driving it, when several daemons share one database (absent with SQLite).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub daemon: Option<String>,
}

/// What a device is doing.
#[derive(Debug)]
pub struct Status {
    /// Its state.
    pub state: DeviceState,
    /// The job on it.
    pub current_job: Option<i64>,
    /// The last error.
    pub last_error: Option<String>,
    /// The running job's control.
    pub control: Option<CutControl>,
    /// Progress of the running page.
    pub progress: Option<f64>,
    /// Who asked to stop the running job (or only its sheet), and why.
    pub cancel_by: Option<StopAsk>,
}

/// A request to stop the running cut: who asked, why, and whether only the sheet stops (the job stays, interrupted)
/// or the whole job is cancelled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StopAsk {
    /// Who asked.
    pub by: String,
    /// Why, in their words.
    pub reason: Option<String>,
    /// Only the running sheet: the job becomes `interrupted` rather than `cancelled`.
    pub only_sheet: bool,
}

/// One device: what it is, its cutter and its status.
pub struct Device {
    /// Stable id.
    pub id: String,
    /// What it is.
    pub info: Mutex<DeviceInfo>,
    /// Default tool settings.
    pub tools: ToolDefaults,
    /// Its status.
    pub status: Mutex<Status>,
    /// The cutter, taken by the thread running a job; `None` when it could not be opened.
    pub cutter: Arc<Mutex<Option<Box<dyn Cutter>>>>,
    /// How to open it again, for devices from the configuration.
    pub config: Option<DeviceConfig>,
    /// Held while deciding whether a cut starts now or waits in the device's queue, so two operators' requests
    /// cannot both take the device.
    pub turn: tokio::sync::Mutex<()>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

impl Device {
    /// A device around an open cutter.
    pub fn new(
        cutter: Box<dyn Cutter>,
        id: Option<String>,
        tools: Option<ToolDefaults>,
        config: Option<DeviceConfig>,
    ) -> Device {
        let info = cutter.info();
        let id = id.unwrap_or_else(|| info.id.clone());
        let tools = tools.unwrap_or_else(|| ToolDefaults::for_model(&info.model));
        Device {
            id,
            info: Mutex::new(info),
            tools,
            status: Mutex::new(Status {
                state: DeviceState::Idle,
                current_job: None,
                last_error: None,
                control: None,
                progress: None,
                cancel_by: None,
            }),
            cutter: Arc::new(Mutex::new(Some(cutter))),
            config,
            turn: tokio::sync::Mutex::new(()),
        }
    }

    /// A configured device that could not be opened: shown offline with the reason.
    pub fn offline(config: DeviceConfig, reason: String) -> Device {
        let (id, model) = match config.kind {
            DeviceKind::Sim => ("sim".to_string(), "simulated"),
            DeviceKind::Cameo => (
                config
                    .serial
                    .as_ref()
                    .map_or("cameo".into(), |s| format!("cameo:{s}")),
                "cameo",
            ),
            DeviceKind::Grbl => (
                config
                    .port
                    .as_ref()
                    .map_or("grbl".into(), |p| format!("grbl:{p}")),
                "grbl",
            ),
        };
        let id = config.id.clone().unwrap_or(id);
        let tools = config
            .tools
            .clone()
            .unwrap_or_else(|| ToolDefaults::for_model(model));
        Device {
            info: Mutex::new(DeviceInfo {
                id: id.clone(),
                model: model.into(),
                max_mm: [0.0, 0.0],
            }),
            id,
            tools,
            status: Mutex::new(Status {
                state: DeviceState::Offline,
                current_job: None,
                last_error: Some(reason),
                control: None,
                progress: None,
                cancel_by: None,
            }),
            cutter: Arc::new(Mutex::new(None)),
            config: Some(config),
            turn: tokio::sync::Mutex::new(()),
        }
    }

    /// Opens a configured device, or shows it offline.
    pub fn from_config(config: DeviceConfig) -> Device {
        match open(&config) {
            Ok(cutter) => Device::new(
                cutter,
                config.id.clone(),
                config.tools.clone(),
                Some(config),
            ),
            Err(reason) => Device::offline(config, reason),
        }
    }

    /// The API view, with the queue as the store has it.
    pub fn view(&self, queue: Vec<i64>) -> DeviceView {
        let info = self
            .info
            .lock()
            .map(|i| i.clone())
            .unwrap_or_else(|p| p.into_inner().clone());
        let status = self.status.lock().unwrap_or_else(|p| p.into_inner());
        DeviceView {
            id: self.id.clone(),
            model: info.model,
            state: state_name(status.state).into(),
            current_job: status.current_job,
            last_error: status.last_error.clone(),
            max_mm: info.max_mm,
            progress: status.progress,
            tools: self.tools.clone(),
            queue,
            daemon: None,
        }
    }

    /// The state now.
    pub fn state(&self) -> DeviceState {
        self.status
            .lock()
            .map(|s| s.state)
            .unwrap_or(DeviceState::Error)
    }

    /// Locks the status.
    pub fn status(&self) -> std::sync::MutexGuard<'_, Status> {
        self.status.lock().unwrap_or_else(|p| p.into_inner())
    }
}
