//! Exporters: a [`Pattern`] rendered as SVG (for Inkscape, Silhouette Studio, LightBurn), DXF (for Silhouette
//! Studio basic, LaserGRBL, LightBurn), PDF (for printing at
//! true size) and PNG (a preview). Each takes a `&Pattern` and returns the file's bytes; none reads or writes
//! files.
//!
//! All exporters show the same thing: on each sheet, the paths of one page in their kind's colour
//! (`draw` blue, `score` green, `cut` red), painted in that order so cuts are on top. Paths with fewer than two
//! points or with a non-finite coordinate, and paths on a page the pattern does not have, are left out
//! ([`Pattern::from_json`] already refuses the latter two).

use crate::pattern::{Path, PathKind, Pattern, Point2};

pub mod dxf;
pub mod pdf;
pub mod png;
pub mod svg;

/// The gap between two sheets laid out in one image or document, in mm.
pub const SHEET_GAP_MM: f64 = 10.0;

/// The order in which the kinds are painted (and laid out as layers): draws, then scores, then cuts on top.
pub const PAINT_ORDER: [PathKind; 3] = [PathKind::Draw, PathKind::Score, PathKind::Cut];

/// Why a pattern could not be exported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// A resolution outside the range the exporter supports.
    #[error("resolution {dpi} dpi is outside the supported {min}–{max} dpi; choose a resolution in that range")]
    Dpi {
        /// The resolution asked for.
        dpi: f64,
        /// The smallest resolution accepted.
        min: f64,
        /// The largest resolution accepted.
        max: f64,
    },
    /// The image would be too large to render in memory.
    #[error(
        "the image would be {width} × {height} px, more than the limit of {max_side} px a side or {max_megapixels} \
         megapixels; lower the resolution or render one page at a time"
    )]
    TooLarge {
        /// Width the image would have, in pixels.
        width: u64,
        /// Height the image would have, in pixels.
        height: u64,
        /// The largest side accepted, in pixels.
        max_side: u64,
        /// The largest area accepted, in megapixels.
        max_megapixels: u64,
    },
    /// A page number the pattern does not have.
    #[error("page {page} does not exist: the pattern has {pages} page(s), numbered from 0")]
    NoSuchPage {
        /// The page asked for (0-based).
        page: usize,
        /// The pattern's page count.
        pages: usize,
    },
    /// A pattern without pages has nothing to render.
    #[error("the pattern has no pages to render")]
    NoPages,
    /// A sheet size that is not a positive finite number.
    #[error(
        "the sheet size {width} × {height} mm is not a positive size; fix the pattern's sheet"
    )]
    BadSheet {
        /// Sheet width in mm.
        width: f64,
        /// Sheet height in mm.
        height: f64,
    },
    /// The image encoder failed.
    #[error("could not encode the image: {0}")]
    Encode(String),
}

/// The paths of one kind on one page that can be drawn, in pattern order.
pub(crate) fn drawable<'a>(
    p: &'a Pattern,
    page: usize,
    kind: PathKind,
) -> impl Iterator<Item = &'a Path> + 'a {
    p.paths_on(page)
        .filter(move |path| path.kind == kind && is_drawable(&path.points))
}

/// At least two points, all finite.
pub(crate) fn is_drawable(points: &[Point2]) -> bool {
    points.len() >= 2 && points.iter().flatten().all(|c| c.is_finite())
}

/// Whether the sheet has a positive finite size.
pub(crate) fn sheet_ok(p: &Pattern) -> bool {
    let (w, h) = (p.sheet.width, p.sheet.height);
    w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0
}

/// A number with at most 4 decimals, without trailing zeros, `-0` written as `0`, non-finite as `0`.
pub(crate) fn num(v: f64) -> String {
    let mut s = String::new();
    push_num(&mut s, v);
    s
}

/// Appends [`num`]`(v)` to `out` without allocating.
pub(crate) fn push_num(out: &mut String, v: f64) {
    use std::fmt::Write;
    if !v.is_finite() {
        out.push('0');
        return;
    }
    let scaled = (v * 1e4).round();
    if scaled.abs() < 1e18 {
        // Fixed point in ten-thousandths: integer formatting is several times faster than `{:.4}`.
        let n = scaled as i64;
        if n < 0 {
            out.push('-');
        }
        let (int, frac) = (n.unsigned_abs() / 10_000, n.unsigned_abs() % 10_000);
        let _ = write!(out, "{int}");
        if frac != 0 {
            let mut digits = frac;
            let mut width = 4;
            while digits % 10 == 0 {
                digits /= 10;
                width -= 1;
            }
            let _ = write!(out, ".{digits:0width$}");
        }
    } else {
        let _ = write!(out, "{v:.0}");
    }
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn numbers_have_at_most_four_decimals_and_no_negative_zero() {
        assert_eq!(num(1.0), "1");
        assert_eq!(num(304.8), "304.8");
        assert_eq!(num(1.234_56), "1.2346");
        assert_eq!(num(-0.000_01), "0");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(100.0), "100");
        assert_eq!(num(f64::NAN), "0");
        assert_eq!(num(-0.5), "-0.5");
        assert_eq!(num(0.0001), "0.0001");
        assert_eq!(num(-12.03), "-12.03");
        assert_eq!(num(0.999_96), "1");
        assert_eq!(num(1e20), "100000000000000000000");
    }
}
