//! PDF export: one page per sheet, at true size, with vector paths.
//!
//! Each page's MediaBox is the sheet in points (mm × 72 / 25.4). Page coordinates are flipped (PDF's y runs up)
//! so the page looks like the SVG and the sheet: the pattern's origin is the page's top-left corner. Paths are
//! stroked as 0.25 pt hairlines in their kind's colour, draws first, then scores, then cuts; closed paths are
//! closed. Each kind is also an optional content group (a PDF layer named `draw`, `score` or `cut`), so a
//! viewer or an illustration program can show or hide it. The file is uncompressed and depends only on the
//! pattern (no dates).

use pdf_writer::types::{LineCapStyle, LineJoinStyle};
use pdf_writer::{Content, Finish, Name, Pdf, Rect, Ref, TextStr};
use rayon::prelude::*;

use super::{drawable, PAINT_ORDER};
use crate::pattern::Pattern;

/// Points per millimetre.
pub const PT_PER_MM: f64 = 72.0 / 25.4;
/// Stroke width of every path, in points.
pub const STROKE_PT: f32 = 0.25;

/// The whole pattern as a PDF document with one page per sheet (`p.pages` pages).
pub fn document(p: &Pattern) -> Vec<u8> {
    let catalog = Ref::new(1);
    let tree = Ref::new(2);
    let info = Ref::new(3);
    // One optional content group per kind, in paint order: refs 4, 5, 6.
    let layer_ref = |k: usize| Ref::new(4 + k as i32);
    let layers: Vec<Ref> = (0..PAINT_ORDER.len()).map(layer_ref).collect();
    let first_page = 4 + PAINT_ORDER.len() as i32;
    let page_ref = |i: usize| Ref::new(first_page + 2 * i as i32);
    let content_ref = |i: usize| Ref::new(first_page + 1 + 2 * i as i32);

    let (w_pt, h_pt) = (
        (p.sheet.width * PT_PER_MM) as f32,
        (p.sheet.height * PT_PER_MM) as f32,
    );
    let pages = p.pages.min((i32::MAX - first_page) as usize / 2);

    let mut pdf = Pdf::new();
    {
        let mut cat = pdf.catalog(catalog);
        cat.pages(tree);
        let mut ocp = cat.insert(Name(b"OCProperties")).dict();
        ocp.insert(Name(b"OCGs"))
            .array()
            .items(layers.iter().copied());
        let mut config = ocp.insert(Name(b"D")).dict();
        config
            .insert(Name(b"Order"))
            .array()
            .items(layers.iter().copied());
        config
            .insert(Name(b"ON"))
            .array()
            .items(layers.iter().copied());
    }
    pdf.pages(tree)
        .kids((0..pages).map(page_ref))
        .count(pages as i32);
    let title = format!("FoldMold pattern {} on {}", p.mesh.file, p.sheet.name);
    pdf.document_info(info)
        .title(TextStr(&title))
        .producer(TextStr("FoldMold"));
    for (k, kind) in PAINT_ORDER.iter().enumerate() {
        pdf.indirect(layer_ref(k))
            .dict()
            .pair(Name(b"Type"), Name(b"OCG"))
            .pair(Name(b"Name"), TextStr(kind.as_str()));
    }

    // The pages' content streams side by side (the rayon pool the caller runs in), written in page order.
    let contents: Vec<Vec<u8>> = (0..pages)
        .into_par_iter()
        .map(|page| page_content(p, page))
        .collect();
    for (page, content) in contents.into_iter().enumerate() {
        let mut pg = pdf.page(page_ref(page));
        pg.parent(tree)
            .media_box(Rect::new(0.0, 0.0, w_pt, h_pt))
            .contents(content_ref(page));
        {
            let mut resources = pg.resources();
            let mut props = resources.insert(Name(b"Properties")).dict();
            for (k, kind) in PAINT_ORDER.iter().enumerate() {
                props.pair(Name(kind.as_str().as_bytes()), layer_ref(k));
            }
        }
        pg.finish();
        pdf.stream(content_ref(page), &content);
    }
    pdf.finish()
}

/// The content stream of one page: every drawable path of the page, by kind.
fn page_content(p: &Pattern, page: usize) -> Vec<u8> {
    let height = p.sheet.height;
    let at = |[x, y]: [f64; 2]| ((x * PT_PER_MM) as f32, ((height - y) * PT_PER_MM) as f32);
    let mut c = Content::new();
    c.set_line_width(STROKE_PT);
    c.set_line_cap(LineCapStyle::RoundCap);
    c.set_line_join(LineJoinStyle::RoundJoin);
    for kind in PAINT_ORDER {
        let mut any = false;
        for path in drawable(p, page, kind) {
            if !any {
                c.begin_marked_content_with_properties(Name(b"OC"))
                    .properties_named(Name(kind.as_str().as_bytes()));
                let [r, g, b] = kind.rgb();
                c.set_stroke_rgb(
                    f32::from(r) / 255.0,
                    f32::from(g) / 255.0,
                    f32::from(b) / 255.0,
                );
                any = true;
            }
            let (x, y) = at(path.points[0]);
            c.move_to(x, y);
            for pt in &path.points[1..] {
                let (x, y) = at(*pt);
                c.line_to(x, y);
            }
            if path.closed {
                c.close_path();
            }
        }
        if any {
            c.stroke();
            c.end_marked_content();
        }
    }
    c.finish()
}
