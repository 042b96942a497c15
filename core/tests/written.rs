//! Real models at default settings, as the SVG and PDF files write them: every closed cut of every sheet, read
//! back from the file's own numbers (SVG path data in mm with four decimals, PDF content streams in points),
//! is a simple polygon apart from every other closed cut of its sheet, judged with exact integer tests on the
//! decimals as written. (The JSON file is judged by `corpus.rs`, the G-code and GPGL bytes by the drivers'
//! `grid_validity.rs`.)

use foldmold_core::export::{pdf, svg};
use foldmold_core::generate;
use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;
use foldmold_core::snap::{grid_faults, GridPoint};
use std::path::PathBuf;

/// A decimal number as written, times 10⁹, exactly (plain decimals; the rare exponent form, for numbers near
/// zero, through `f64`).
fn exact(text: &str) -> i64 {
    if text.contains(['e', 'E']) {
        return (text.parse::<f64>().unwrap() * 1e9).round() as i64;
    }
    let (sign, digits) = match text.strip_prefix('-') {
        Some(rest) => (-1, rest),
        None => (1, text),
    };
    let (int, frac) = digits.split_once('.').unwrap_or((digits, ""));
    assert!(frac.len() <= 9, "{text} has more than 9 decimals");
    let int: i64 = if int.is_empty() {
        0
    } else {
        int.parse().unwrap()
    };
    let frac: i64 = format!("{frac:0<9}").parse().unwrap();
    sign * (int * 1_000_000_000 + frac)
}

fn pattern_of(file: &str) -> Pattern {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/meshes/real")
        .join(file);
    let bytes = std::fs::read(&path).unwrap();
    let settings = Settings {
        fit_size: Some(150.0),
        ..Settings::default()
    };
    generate(file, &bytes, &settings).unwrap().pattern
}

/// Per sheet, the closed paths of the SVG's cut layer (`id="sheet-N-cut"`), from their `d` attributes.
fn svg_cuts(text: &str) -> Vec<Vec<Vec<GridPoint>>> {
    let mut sheets = Vec::new();
    for layer in text.split("id=\"sheet-").skip(1) {
        let Some((head, body)) = layer.split_once('>') else {
            continue;
        };
        if !head.contains("-cut\"") {
            continue;
        }
        let body = &body[..body.find("</g>").unwrap()];
        let mut rings = Vec::new();
        for path in body.split(" d=\"").skip(1) {
            let d = &path[..path.find('"').unwrap()];
            if !d.ends_with('Z') {
                continue;
            }
            let numbers: Vec<i64> = d
                .split(|c: char| c == ' ' || c.is_ascii_alphabetic())
                .filter(|t| !t.is_empty())
                .map(exact)
                .collect();
            rings.push(numbers.chunks(2).map(|c| [c[0], c[1]]).collect());
        }
        sheets.push(rings);
    }
    sheets
}

/// Per page, the closed subpaths (`m`, `l`…, `h`) painted in the PDF's cut colour (`1 0 0 RG`).
fn pdf_cuts(bytes: &[u8]) -> Vec<Vec<Vec<GridPoint>>> {
    let text = String::from_utf8_lossy(bytes);
    let mut pages = Vec::new();
    let mut rest: &str = &text;
    while let Some(start) = rest.find(">>\nstream\n") {
        let stream = &rest[start + ">>\nstream\n".len()..];
        let end = stream.find("endstream").unwrap();
        let content = &stream[..end];
        rest = &stream[end..];
        if !content.contains(" m\n") {
            continue;
        }
        let mut rings = Vec::new();
        let mut cut = false;
        let mut operands: Vec<&str> = Vec::new();
        let mut ring: Vec<GridPoint> = Vec::new();
        for token in content.split_whitespace() {
            match token {
                "RG" => {
                    cut = operands.len() == 3 && operands == ["1", "0", "0"];
                    operands.clear();
                }
                "m" | "l" if operands.len() >= 2 => {
                    let n = operands.len();
                    if token == "m" {
                        ring.clear();
                    }
                    ring.push([exact(operands[n - 2]), exact(operands[n - 1])]);
                    operands.clear();
                }
                "h" => {
                    if cut {
                        rings.push(std::mem::take(&mut ring));
                    }
                    operands.clear();
                }
                t if t.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '.') => {
                    operands.push(t);
                }
                _ => operands.clear(),
            }
        }
        pages.push(rings);
    }
    pages
}

fn check(file: &str) {
    let pattern = pattern_of(file);
    let svg_sheets = svg_cuts(&svg::document(&pattern));
    let pdf_pages = pdf_cuts(&pdf::document(&pattern));
    assert_eq!(svg_sheets.len(), pattern.pages, "{file}: SVG sheets");
    assert_eq!(pdf_pages.len(), pattern.pages, "{file}: PDF pages");
    for page in 0..pattern.pages {
        let closed = pattern
            .paths_on(page)
            .filter(|p| p.closed && p.kind == foldmold_core::pattern::PathKind::Cut)
            .count();
        for (what, rings) in [("SVG", &svg_sheets[page]), ("PDF", &pdf_pages[page])] {
            assert_eq!(
                rings.len(),
                closed,
                "{file} sheet {page}: {what} closed cuts"
            );
            assert_eq!(
                grid_faults(rings),
                0,
                "{file} sheet {page} as the {what} writes it"
            );
        }
    }
}

#[test]
fn spot_as_written_to_svg_and_pdf() {
    check("spot.obj");
}

#[test]
fn ogre_as_written_to_svg_and_pdf() {
    check("ogre.obj");
}

#[test]
fn cheburashka_as_written_to_svg_and_pdf() {
    check("cheburashka.obj");
}

#[test]
fn fandisk_as_written_to_svg_and_pdf() {
    check("fandisk.obj");
}
