//! The one place the daemon calls the pattern exporters of `foldmold-core`.

use foldmold_core::pattern::Pattern;

/// An exported file: its bytes and media type.
#[derive(Debug, Clone)]
pub struct Exported {
    /// The file's content.
    pub bytes: Vec<u8>,
    /// Its media type.
    pub content_type: &'static str,
}

/// The formats a pattern can be downloaded in besides its JSON.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Format {
    /// SVG, every page.
    Svg,
    /// PDF, one page per sheet.
    Pdf,
    /// PNG at a resolution.
    Png {
        /// Dots per inch.
        dpi: f64,
    },
}

/// Renders a pattern. Blocking: call it from a blocking thread.
pub fn export(pattern: &Pattern, format: Format) -> Result<Exported, String> {
    let _ = (pattern, format);
    Err(
        "this build of FoldMold has no pattern exporters yet (foldmold_core::export is missing)"
            .to_string(),
    )
}
