//! Planner benchmark: pen-up travel of the planned order against the pattern's own order, and planning time.
//!
//! `cargo bench -p foldmold-drivers --bench planner` unfolds every mesh in `shared/meshes` (or
//! `$FOLDMOLD_MESHES`) and the repository's `examples/`, fitted to 150 mm, plans every page both ways and prints
//! a Markdown table; then it times the planner on scattered layouts of 250 to 4000 paths.

use foldmold_core::pattern::{MaterialInfo, MeshInfo, Path, PathKind, Pattern, SheetInfo, SCHEMA};
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::settings::Settings;
use std::path::PathBuf;
use std::time::Instant;

fn mesh_dirs() -> Vec<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut dirs = Vec::new();
    match std::env::var_os("FOLDMOLD_MESHES") {
        Some(d) => dirs.push(PathBuf::from(d)),
        None => {
            for d in [
                root.join("../shared/meshes"),
                PathBuf::from("/work/shared/meshes"),
            ] {
                if d.is_dir() {
                    dirs.push(d);
                    break;
                }
            }
        }
    }
    dirs.push(root.join("examples"));
    dirs
}

fn meshes() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for d in mesh_dirs() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let ext = p
                .extension()
                .and_then(|e| e.to_str())
                .unwrap_or("")
                .to_ascii_lowercase();
            if ["obj", "stl", "ply"].contains(&ext.as_str()) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Median wall time of `f` over `runs` runs, in ms.
fn time_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn scattered(n: usize) -> Pattern {
    let mut seed: u64 = 987654321;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let paths = (0..n)
        .map(|i| {
            let (x, y) = (next() * 280.0 + 5.0, next() * 580.0 + 5.0);
            let (dx, dy) = (next() * 15.0, next() * 15.0);
            let kind = if i % 3 == 0 {
                PathKind::Cut
            } else {
                PathKind::Score
            };
            let closed = kind == PathKind::Cut;
            let points = if closed {
                vec![
                    [x, y],
                    [x + dx + 2.0, y],
                    [x + dx + 2.0, y + dy + 2.0],
                    [x, y + dy + 2.0],
                ]
            } else {
                vec![[x, y], [x + dx, y + dy]]
            };
            Path {
                page: 0,
                kind,
                piece: Some(format!("P{i}")),
                closed,
                points,
            }
        })
        .collect();
    Pattern {
        schema: SCHEMA.into(),
        units: "mm".into(),
        mesh: MeshInfo {
            file: "scattered".into(),
            vertices: 0,
            faces: 0,
            scale: 1.0,
            offset: 0.0,
            simplified_from: None,
            deviation: None,
        },
        sheet: SheetInfo {
            name: "cameo-12x24".into(),
            width: 304.8,
            height: 609.6,
            margin: 5.0,
        },
        material: MaterialInfo {
            name: "card".into(),
            thickness: 0.3,
        },
        pages: 1,
        pieces: vec![],
        paths,
        warnings: vec![],
    }
}

fn main() {
    let planned = PlanOptions::default();
    let kept = PlanOptions {
        optimize: false,
        ..PlanOptions::default()
    };
    println!("| mesh | pages | paths | travel, pattern order (mm) | travel, planned (mm) | saved | plan time (ms) |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let settings = Settings {
        fit_size: Some(150.0),
        ..Settings::default()
    };
    for mesh in meshes() {
        let name = mesh
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("?")
            .to_string();
        let Ok(bytes) = std::fs::read(&mesh) else {
            continue;
        };
        let pattern = match foldmold_core::generate(&name, &bytes, &settings) {
            Ok(g) => g.pattern,
            Err(e) => {
                println!("| {name} | – | – | unfold failed: {e} | | | |");
                continue;
            }
        };
        let (mut before, mut after) = (0.0, 0.0);
        for page in 0..pattern.pages {
            before += Plan::build(&pattern, page, &kept).travel_mm();
            after += Plan::build(&pattern, page, &planned).travel_mm();
        }
        let ms = time_ms(5, || {
            for page in 0..pattern.pages {
                std::hint::black_box(Plan::build(&pattern, page, &planned));
            }
        });
        println!(
            "| {name} | {} | {} | {before:.0} | {after:.0} | {:.0} % | {ms:.1} |",
            pattern.pages,
            pattern.paths.len(),
            100.0 * (1.0 - after / before.max(1e-9))
        );
    }
    println!();
    println!("| scattered paths (1/3 closed cuts) | travel, pattern order (mm) | travel, planned (mm) | saved | plan time (ms) |");
    println!("|---:|---:|---:|---:|---:|");
    for n in [250, 1000, 4000] {
        let p = scattered(n);
        let before = Plan::build(&p, 0, &kept).travel_mm();
        let after = Plan::build(&p, 0, &planned).travel_mm();
        let ms = time_ms(3, || {
            std::hint::black_box(Plan::build(&p, 0, &planned));
        });
        println!(
            "| {n} | {before:.0} | {after:.0} | {:.0} % | {ms:.1} |",
            100.0 * (1.0 - after / before)
        );
    }
}
