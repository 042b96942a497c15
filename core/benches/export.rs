//! Export speed on a large synthetic pattern: `cargo bench -p foldmold-core --bench export`.
//!
//! Prints the best of a few runs for each exporter; numbers go in `bench/README.md`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use foldmold_core::export::{pdf, png, svg};
use foldmold_core::pattern::{
    MaterialInfo, MeshInfo, Path, PathKind, Pattern, Piece, PieceKind, SheetInfo, SCHEMA,
};
use foldmold_core::text::{stroke_text, Align};

/// `pages` sheets of 304.8 mm, each with a 6 × 6 grid of 64-gon pieces, a score across each and a label in each.
fn pattern(pages: usize) -> Pattern {
    let mut pieces = Vec::new();
    let mut paths = Vec::new();
    for page in 0..pages {
        for i in 0..36 {
            let (cx, cy) = (30.0 + 48.0 * (i % 6) as f64, 30.0 + 48.0 * (i / 6) as f64);
            let outline: Vec<[f64; 2]> = (0..64)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 64.0;
                    [cx + 20.0 * a.cos(), cy + 20.0 * a.sin()]
                })
                .collect();
            let id = format!("P{page}-{i}");
            for stroke in stroke_text(&format!("{i}A"), [cx, cy + 8.0], 4.0, 0.0, Align::Center) {
                paths.push(Path {
                    page,
                    kind: PathKind::Draw,
                    piece: Some(id.clone()),
                    closed: false,
                    points: stroke,
                });
            }
            paths.push(Path {
                page,
                kind: PathKind::Score,
                piece: Some(id.clone()),
                closed: false,
                points: vec![[cx - 19.0, cy], [cx + 19.0, cy]],
            });
            paths.push(Path {
                page,
                kind: PathKind::Cut,
                piece: Some(id.clone()),
                closed: true,
                points: outline.clone(),
            });
            pieces.push(Piece {
                id,
                kind: PieceKind::Island,
                page,
                outline,
                holes: vec![],
                faces: vec![],
                edges: vec![],
                axis: None,
                offset: None,
                to_model: None,
                label: None,
                material: None,
            });
        }
    }
    Pattern {
        schema: SCHEMA.into(),
        units: "mm".into(),
        mesh: MeshInfo {
            file: "bench".into(),
            vertices: 0,
            faces: 0,
            scale: 1.0,
            offset: 0.0,
            simplified_from: None,
            deviation: None,
        },
        sheet: SheetInfo {
            name: "cameo-12x12".into(),
            width: 304.8,
            height: 304.8,
            margin: 5.0,
        },
        material: MaterialInfo {
            name: "chipboard".into(),
            thickness: 0.6,
        },
        pages,
        pieces,
        paths,
        warnings: vec![],
    }
}

fn best<T>(name: &str, runs: usize, mut f: impl FnMut() -> T) {
    let mut best = Duration::MAX;
    for _ in 0..runs {
        let start = Instant::now();
        black_box(f());
        best = best.min(start.elapsed());
    }
    println!("{name:<40} {:>10.3} ms", best.as_secs_f64() * 1e3);
}

fn main() {
    let p = pattern(4);
    let points: usize = p.paths.iter().map(|q| q.points.len()).sum();
    println!(
        "pattern: {} pages, {} paths, {} points",
        p.pages,
        p.paths.len(),
        points
    );
    best("svg::document", 10, || svg::document(&p).len());
    best("pdf::document", 10, || pdf::document(&p).len());
    best("png::render 96 dpi (4 sheets)", 5, || {
        png::render(&p, 96.0).map(|b| b.len())
    });
    best("png::page_png 150 dpi", 5, || {
        png::page_png(&p, 0, 150.0).map(|b| b.len())
    });
    best("png::page_png 600 dpi", 3, || {
        png::page_png(&p, 0, 600.0).map(|b| b.len())
    });
    best("text::stroke_text (10 chars)", 1000, || {
        stroke_text("A12-B34.#5", [0.0, 0.0], 3.0, 0.3, Align::Center)
    });
}
