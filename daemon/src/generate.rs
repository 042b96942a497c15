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
    let _ = (file_name, bytes, settings);
    Err("this build of FoldMold cannot make patterns from meshes yet (foldmold_core::generate is missing); \
         submit a ready pattern as JSON instead"
        .to_string())
}
