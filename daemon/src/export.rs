//! The one place the daemon calls the pattern exporters of `foldmold-core`.

use foldmold_core::export::{dxf, pdf, png, svg, ExportError};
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
    /// DXF, every page, layers cut, score and draw.
    Dxf,
    /// PDF, one page per sheet.
    Pdf,
    /// PNG at a resolution: one page, or every page side by side.
    Png {
        /// Dots per inch.
        dpi: f64,
        /// One page (0-based), or all.
        page: Option<usize>,
    },
}

/// Renders a pattern. Blocking: call it from a blocking thread. The error says what to change (a resolution, a
/// page number).
pub fn export(pattern: &Pattern, format: Format) -> Result<Exported, ExportError> {
    Ok(match format {
        Format::Svg => Exported {
            bytes: svg::document(pattern).into_bytes(),
            content_type: "image/svg+xml",
        },
        Format::Dxf => Exported {
            bytes: dxf::document(pattern).into_bytes(),
            content_type: "image/vnd.dxf",
        },
        Format::Pdf => Exported {
            bytes: pdf::document(pattern),
            content_type: "application/pdf",
        },
        Format::Png { dpi, page } => {
            let bytes = match page {
                Some(p) => png::page_png(pattern, p, dpi),
                None => png::render(pattern, dpi),
            }?;
            Exported {
                bytes,
                content_type: "image/png",
            }
        }
    })
}
