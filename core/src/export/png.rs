//! PNG preview: the sheets drawn with tiny-skia.
//!
//! [`render`] lays every sheet side by side, [`SHEET_GAP_MM`] apart and with the same margin around, white on a
//! light grey background. On each sheet, pieces are filled very lightly (islands cream, ribs pale blue; holes
//! left white), then the paths are stroked in their kind's colour, draws first and cuts on top. Lines are at
//! least one pixel wide (0.25 mm at high resolution), anti-aliased, so labels stay readable at 96–150 dpi.
//! `x px = x mm × dpi / 25.4` from the image's (for [`page_png`]) or the sheet's top-left corner.
//!
//! The image size is checked before anything is allocated: see [`MAX_SIDE_PX`], [`MAX_PIXELS`] and the dpi
//! range [`MIN_DPI`]–[`MAX_DPI`].

use tiny_skia::{
    Color, FillRule, LineCap, LineJoin, Paint, PathBuilder, Pixmap, Rect, Stroke, Transform,
};

use super::{drawable, sheet_ok, ExportError, PAINT_ORDER, SHEET_GAP_MM};
use crate::pattern::{Pattern, PieceKind, Point2};

/// The lowest resolution accepted, in dots per inch.
pub const MIN_DPI: f64 = 10.0;
/// The highest resolution accepted, in dots per inch.
pub const MAX_DPI: f64 = 1200.0;
/// The largest image side accepted, in pixels.
pub const MAX_SIDE_PX: u64 = 16_000;
/// The largest image area accepted, in pixels (200 megapixels).
pub const MAX_PIXELS: u64 = 200_000_000;
/// The preferred line width in mm; lines are never thinner than one pixel.
pub const LINE_MM: f64 = 0.25;

const BACKGROUND: [u8; 3] = [0xe0, 0xe0, 0xe0];
const SHEET: [u8; 3] = [0xff, 0xff, 0xff];
const ISLAND_FILL: [u8; 3] = [0xfb, 0xf4, 0xe2];
const RIB_FILL: [u8; 3] = [0xe8, 0xf0, 0xfb];

/// All sheets side by side on a light grey background, as PNG bytes.
///
/// The image is `(pages × width + (pages + 1) × 10 mm) × (height + 2 × 10 mm)` at `dpi`. Errors: a dpi outside
/// [`MIN_DPI`]–[`MAX_DPI`], an image above [`MAX_SIDE_PX`] a side or [`MAX_PIXELS`], a pattern without pages or
/// with a sheet that is not a positive size.
pub fn render(p: &Pattern, dpi: f64) -> Result<Vec<u8>, ExportError> {
    check(p, dpi)?;
    if p.pages == 0 {
        return Err(ExportError::NoPages);
    }
    let n = p.pages as f64;
    let w_mm = n * p.sheet.width + (n + 1.0) * SHEET_GAP_MM;
    let h_mm = p.sheet.height + 2.0 * SHEET_GAP_MM;
    let mut pixmap = canvas(w_mm, h_mm, dpi)?;
    fill(&mut pixmap, BACKGROUND);
    for page in 0..p.pages {
        let left = SHEET_GAP_MM + page as f64 * (p.sheet.width + SHEET_GAP_MM);
        draw_sheet(&mut pixmap, p, page, [left, SHEET_GAP_MM], dpi);
    }
    encode(&pixmap)
}

/// One sheet alone, as PNG bytes exactly the sheet's size at `dpi` (`page` is 0-based).
///
/// Errors as for [`render`], and [`ExportError::NoSuchPage`] for a page the pattern does not have.
pub fn page_png(p: &Pattern, page: usize, dpi: f64) -> Result<Vec<u8>, ExportError> {
    check(p, dpi)?;
    if page >= p.pages {
        return Err(ExportError::NoSuchPage {
            page,
            pages: p.pages,
        });
    }
    let mut pixmap = canvas(p.sheet.width, p.sheet.height, dpi)?;
    draw_sheet(&mut pixmap, p, page, [0.0, 0.0], dpi);
    encode(&pixmap)
}

/// The size in pixels of `mm` at `dpi`, rounded up (a size within a millionth of a pixel of a whole number is
/// that number).
pub fn pixels(mm: f64, dpi: f64) -> f64 {
    (mm * dpi / 25.4 - 1e-6).ceil()
}

fn check(p: &Pattern, dpi: f64) -> Result<(), ExportError> {
    if !(MIN_DPI..=MAX_DPI).contains(&dpi) {
        return Err(ExportError::Dpi {
            dpi,
            min: MIN_DPI,
            max: MAX_DPI,
        });
    }
    if !sheet_ok(p) {
        return Err(ExportError::BadSheet {
            width: p.sheet.width,
            height: p.sheet.height,
        });
    }
    Ok(())
}

/// A blank image of the given size in mm, after checking the limits.
fn canvas(w_mm: f64, h_mm: f64, dpi: f64) -> Result<Pixmap, ExportError> {
    let (w, h) = (pixels(w_mm, dpi), pixels(h_mm, dpi));
    let too_large = || ExportError::TooLarge {
        width: w.min(u64::MAX as f64) as u64,
        height: h.min(u64::MAX as f64) as u64,
        max_side: MAX_SIDE_PX,
        max_megapixels: MAX_PIXELS / 1_000_000,
    };
    if !(w.is_finite() && h.is_finite())
        || w > MAX_SIDE_PX as f64
        || h > MAX_SIDE_PX as f64
        || w * h > MAX_PIXELS as f64
    {
        return Err(too_large());
    }
    Pixmap::new((w as u32).max(1), (h as u32).max(1)).ok_or_else(too_large)
}

fn colour([r, g, b]: [u8; 3]) -> Color {
    Color::from_rgba8(r, g, b, 255)
}

fn fill(pixmap: &mut Pixmap, rgb: [u8; 3]) {
    pixmap.fill(colour(rgb));
}

fn paint(rgb: [u8; 3]) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(colour(rgb));
    paint.anti_alias = true;
    paint
}

/// Draws one page with its sheet's top-left corner at `at` (mm in the image).
fn draw_sheet(pixmap: &mut Pixmap, p: &Pattern, page: usize, at: Point2, dpi: f64) {
    let scale = dpi / 25.4;
    let transform = Transform::from_row(
        scale as f32,
        0.0,
        0.0,
        scale as f32,
        (at[0] * scale) as f32,
        (at[1] * scale) as f32,
    );
    if let Some(rect) = Rect::from_xywh(0.0, 0.0, p.sheet.width as f32, p.sheet.height as f32) {
        pixmap.fill_rect(rect, &paint(SHEET), transform, None);
    }
    for piece in p.pieces.iter().filter(|piece| piece.page == page) {
        let mut pb = PathBuilder::new();
        for ring in std::iter::once(&piece.outline).chain(&piece.holes) {
            add_polyline(&mut pb, ring, true);
        }
        if let Some(path) = pb.finish() {
            let rgb = match piece.kind {
                PieceKind::Island => ISLAND_FILL,
                PieceKind::Rib => RIB_FILL,
            };
            pixmap.fill_path(&path, &paint(rgb), FillRule::EvenOdd, transform, None);
        }
    }
    let stroke = Stroke {
        width: (LINE_MM.max(25.4 / dpi)) as f32,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        ..Stroke::default()
    };
    for kind in PAINT_ORDER {
        let mut pb = PathBuilder::new();
        for path in drawable(p, page, kind) {
            add_polyline(&mut pb, &path.points, path.closed);
        }
        if let Some(path) = pb.finish() {
            pixmap.stroke_path(&path, &paint(kind.rgb()), &stroke, transform, None);
        }
    }
}

/// Adds a polyline (closed when asked and it has three points or more) unless it has a non-finite point.
fn add_polyline(pb: &mut PathBuilder, points: &[Point2], closed: bool) {
    if points.len() < 2 || !points.iter().flatten().all(|c| c.is_finite()) {
        return;
    }
    pb.move_to(points[0][0] as f32, points[0][1] as f32);
    for [x, y] in &points[1..] {
        pb.line_to(*x as f32, *y as f32);
    }
    if closed && points.len() > 2 {
        pb.close();
    }
}

fn encode(pixmap: &Pixmap) -> Result<Vec<u8>, ExportError> {
    pixmap
        .encode_png()
        .map_err(|e| ExportError::Encode(e.to_string()))
}
