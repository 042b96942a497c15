//! DXF export at true size, in millimetres, for Silhouette Studio's basic edition, LaserGRBL and LightBurn.
//!
//! The file is AutoCAD R12 ASCII DXF (`$ACADVER` `AC1009`), the version every cutter program reads, with
//! `$INSUNITS` 4 (millimetres) and `$MEASUREMENT` 1 (metric), so one drawing unit is one millimetre. It has three
//! layers, `draw` (colour 5, blue), `score` (colour 3, green) and `cut` (colour 1, red), the colours of
//! [`PathKind::colour`]; every entity is a `POLYLINE` (closed with flag 1 when the path is closed) on its kind's
//! layer, with `BYLAYER` colour, drawn draws first and cuts last, as [`PAINT_ORDER`] says.
//!
//! DXF's y axis points up where the pattern's points down: a point `[x, y]` of page `p` is written at
//! `(x, Y0(p) + height − y)`, where sheets are stacked top to bottom as in the SVG, [`SHEET_GAP_MM`] apart (sheet 1
//! on top: `Y0(p) = (pages − 1 − p) × (height + gap)`). A single page alone has `Y0 = 0`, so its sheet is the
//! rectangle from `(0, 0)` to `(width, height)`. Numbers have at most 4 decimals; the output depends only on the
//! pattern.

use super::{drawable, push_num, PAINT_ORDER, SHEET_GAP_MM};
use crate::pattern::{Path, PathKind, Pattern};

/// The AutoCAD colour index (ACI) of a kind: 1 red, 3 green, 5 blue.
pub fn aci(kind: PathKind) -> u8 {
    match kind {
        PathKind::Cut => 1,
        PathKind::Score => 3,
        PathKind::Draw => 5,
    }
}

/// All sheets of the pattern in one DXF drawing, sheet 1 on top.
pub fn document(p: &Pattern) -> String {
    let step = p.sheet.height + SHEET_GAP_MM;
    let pages: Vec<(usize, f64)> = (0..p.pages)
        .map(|page| (page, (p.pages - 1 - page) as f64 * step))
        .collect();
    write(p, &pages)
}

/// One sheet (0-based) alone, its sheet from `(0, 0)` to `(width, height)`. A page the pattern does not have
/// gives a drawing without entities.
pub fn page(p: &Pattern, page: usize) -> String {
    if page >= p.pages {
        return write(p, &[]);
    }
    write(p, &[(page, 0.0)])
}

fn pair(out: &mut String, code: u16, value: &str) {
    out.push_str(&format!("{code:>3}\n{value}\n"));
}

fn coord(out: &mut String, code: u16, v: f64) {
    out.push_str(&format!("{code:>3}\n"));
    push_num(out, v);
    out.push('\n');
}

fn write(p: &Pattern, pages: &[(usize, f64)]) -> String {
    let mut out = String::new();
    let (w, h) = (p.sheet.width, p.sheet.height);
    let total_h = if pages.len() > 1 {
        pages.len() as f64 * h + (pages.len() - 1) as f64 * SHEET_GAP_MM
    } else {
        h
    };
    // Header: version, units, extents.
    pair(&mut out, 0, "SECTION");
    pair(&mut out, 2, "HEADER");
    pair(&mut out, 9, "$ACADVER");
    pair(&mut out, 1, "AC1009");
    pair(&mut out, 9, "$INSUNITS");
    pair(&mut out, 70, "4");
    pair(&mut out, 9, "$MEASUREMENT");
    pair(&mut out, 70, "1");
    pair(&mut out, 9, "$EXTMIN");
    coord(&mut out, 10, 0.0);
    coord(&mut out, 20, 0.0);
    pair(&mut out, 9, "$EXTMAX");
    coord(&mut out, 10, w);
    coord(&mut out, 20, total_h);
    pair(&mut out, 0, "ENDSEC");
    // The three layers.
    pair(&mut out, 0, "SECTION");
    pair(&mut out, 2, "TABLES");
    pair(&mut out, 0, "TABLE");
    pair(&mut out, 2, "LAYER");
    pair(&mut out, 70, &PAINT_ORDER.len().to_string());
    for kind in PAINT_ORDER {
        pair(&mut out, 0, "LAYER");
        pair(&mut out, 2, kind.as_str());
        pair(&mut out, 70, "0");
        pair(&mut out, 62, &aci(kind).to_string());
        pair(&mut out, 6, "CONTINUOUS");
    }
    pair(&mut out, 0, "ENDTAB");
    pair(&mut out, 0, "ENDSEC");
    // The paths.
    pair(&mut out, 0, "SECTION");
    pair(&mut out, 2, "ENTITIES");
    for kind in PAINT_ORDER {
        for &(page, y0) in pages {
            for path in drawable(p, page, kind) {
                polyline(&mut out, path, y0 + h);
            }
        }
    }
    pair(&mut out, 0, "ENDSEC");
    pair(&mut out, 0, "EOF");
    out
}

/// One path as a `POLYLINE` with its `VERTEX`es; `top` is the DXF y of the sheet's top edge.
fn polyline(out: &mut String, path: &Path, top: f64) {
    let layer = path.kind.as_str();
    pair(out, 0, "POLYLINE");
    pair(out, 8, layer);
    pair(out, 66, "1");
    coord(out, 10, 0.0);
    coord(out, 20, 0.0);
    coord(out, 30, 0.0);
    pair(out, 70, if path.closed { "1" } else { "0" });
    for [x, y] in &path.points {
        pair(out, 0, "VERTEX");
        pair(out, 8, layer);
        coord(out, 10, *x);
        coord(out, 20, top - *y);
        coord(out, 30, 0.0);
    }
    pair(out, 0, "SEQEND");
    pair(out, 8, layer);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_are_the_kinds_colours() {
        assert_eq!(aci(PathKind::Cut), 1);
        assert_eq!(aci(PathKind::Score), 3);
        assert_eq!(aci(PathKind::Draw), 5);
    }
}
