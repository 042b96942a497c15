//! The one place the daemon calls the pattern maker of `foldmold-core`.

use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;

/// A made pattern and the report of its making.
#[derive(Debug, Clone)]
pub struct Made {
    /// The pattern.
    pub pattern: Pattern,
    /// The generation report as JSON (islands, sheets, utilisation, seconds, ...).
    pub report: serde_json::Value,
}

/// Makes the pattern of a mesh file. Blocking and CPU-bound: call it from a blocking thread.
pub fn generate(file_name: &str, bytes: &[u8], settings: &Settings) -> Result<Made, String> {
    let made = foldmold_core::generate(file_name, bytes, settings).map_err(|e| e.to_string())?;
    let report = serde_json::to_value(&made.report).unwrap_or(serde_json::Value::Null);
    Ok(Made {
        pattern: made.pattern,
        report,
    })
}
