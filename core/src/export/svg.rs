//! SVG export at true size, in millimetres, with Inkscape layers.
//!
//! The document is `width="…mm" height="…mm"` with a viewBox in mm, so one user unit is one millimetre and it
//! prints and imports at true size. Each sheet is an Inkscape layer (`inkscape:label="Sheet 1"`, …) holding a
//! thin grey border of the sheet and three sub-layers, in this order: `draw` (blue), `score` (green) and `cut`
//! (red). Sheets are laid out one below the other, [`SHEET_GAP_MM`] apart; a layer's `transform` moves it down.
//! Strokes are 0.1 mm hairlines without fill. Numbers have at most 4 decimals; the output depends only on the
//! pattern.

use rayon::prelude::*;
use std::fmt::Write;

use super::{drawable, num, push_num, PAINT_ORDER, SHEET_GAP_MM};
use crate::pattern::{Path, PathKind, Pattern};

/// Stroke width of every path, in mm.
pub const STROKE_MM: f64 = 0.1;
/// Colour of the sheet border: grey, so no cutter mistakes it for a red, green or blue path.
pub const BORDER_COLOUR: &str = "#999999";

/// All sheets of the pattern in one SVG document, one below the other.
///
/// The document is as wide as a sheet and `pages × height + (pages − 1) × 10 mm` tall.
pub fn document(p: &Pattern) -> String {
    let pages = p.pages;
    let (w, h) = (p.sheet.width, p.sheet.height);
    let total_h = if pages == 0 {
        0.0
    } else {
        pages as f64 * h + (pages - 1) as f64 * SHEET_GAP_MM
    };
    let mut out = header(p, w, total_h);
    // The sheets side by side (the rayon pool the caller runs in), joined in page order.
    let layers: Vec<String> = (0..pages)
        .into_par_iter()
        .map(|page| {
            let mut layer = String::new();
            sheet_layer(&mut layer, p, page, page as f64 * (h + SHEET_GAP_MM));
            layer
        })
        .collect();
    for layer in layers {
        out.push_str(&layer);
    }
    out.push_str("</svg>\n");
    out
}

/// One sheet of the pattern alone, as an SVG document the size of the sheet.
///
/// `page` is 0-based; the layer is labelled `Sheet {page + 1}`. A page the pattern does not have gives an
/// empty sheet (check `page < p.pages` first to tell the user).
pub fn page(p: &Pattern, page: usize) -> String {
    let mut out = header(p, p.sheet.width, p.sheet.height);
    sheet_layer(&mut out, p, page, 0.0);
    out.push_str("</svg>\n");
    out
}

fn header(p: &Pattern, w: f64, h: f64) -> String {
    let (w, h) = (num(w), num(h));
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"no\"?>\n");
    let _ = writeln!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" \
         xmlns:inkscape=\"http://www.inkscape.org/namespaces/inkscape\" version=\"1.1\" \
         width=\"{w}mm\" height=\"{h}mm\" viewBox=\"0 0 {w} {h}\">"
    );
    let _ = writeln!(
        out,
        "  <title>FoldMold pattern {} on {} ({} mm)</title>",
        escape(&p.mesh.file),
        escape(&p.sheet.name),
        escape(&format!("{} × {}", num(p.sheet.width), num(p.sheet.height)))
    );
    out
}

fn sheet_layer(out: &mut String, p: &Pattern, page: usize, y_offset: f64) {
    let n = page + 1;
    let transform = if y_offset == 0.0 {
        String::new()
    } else {
        format!(" transform=\"translate(0,{})\"", num(y_offset))
    };
    let _ = writeln!(out, "  <g inkscape:groupmode=\"layer\" inkscape:label=\"Sheet {n}\" id=\"sheet-{n}\"{transform}>");
    let _ = writeln!(
        out,
        "    <rect x=\"0\" y=\"0\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"{BORDER_COLOUR}\" \
         stroke-width=\"{}\"/>",
        num(p.sheet.width),
        num(p.sheet.height),
        num(STROKE_MM)
    );
    for kind in PAINT_ORDER {
        kind_layer(out, p, page, kind);
    }
    out.push_str("  </g>\n");
}

fn kind_layer(out: &mut String, p: &Pattern, page: usize, kind: PathKind) {
    let (n, name) = (page + 1, kind.as_str());
    let _ = writeln!(
        out,
        "    <g inkscape:groupmode=\"layer\" inkscape:label=\"Sheet {n} {name}\" id=\"sheet-{n}-{name}\" \
         fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" stroke-linecap=\"round\" stroke-linejoin=\"round\">",
        kind.colour(),
        num(STROKE_MM)
    );
    for path in drawable(p, page, kind) {
        out.push_str("      <path");
        if let Some(piece) = &path.piece {
            let _ = write!(out, " data-piece=\"{}\"", escape(piece));
        }
        let _ = writeln!(out, " d=\"{}\"/>", path_data(path));
    }
    out.push_str("    </g>\n");
}

/// The `d` attribute of a path: `M x y L x y …`, with `Z` when closed.
fn path_data(path: &Path) -> String {
    let mut d = String::new();
    for (i, [x, y]) in path.points.iter().enumerate() {
        if i > 0 {
            d.push(' ');
        }
        d.push(if i == 0 { 'M' } else { 'L' });
        push_num(&mut d, *x);
        d.push(' ');
        push_num(&mut d, *y);
    }
    if path.closed {
        d.push_str(" Z");
    }
    d
}

/// Escapes text for XML content and attribute values.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' && c != '\r' => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::escape;

    #[test]
    fn markup_and_control_characters_are_escaped() {
        assert_eq!(escape("a<b>&\"c'\u{1}"), "a&lt;b&gt;&amp;&quot;c&apos;");
    }
}
