//! One pattern run of a mesh file, for profilers and memory meters: `cargo bench -p foldmold-core --bench one_run
//! -- MESH [--ribs] [--compensate]` (or the built binary under `target/release/deps/one_run-*` directly, e.g. under
//! `valgrind --tool=callgrind`).
//!
//! Runs `foldmold_core::generate` once with the settings of `bench/compare-blender.sh` (A4, 5 mm margin, fitted
//! to 150 mm), without ribs and compensation unless asked, and prints the report's counts and seconds. With
//! `--defaults` it uses the CLI's defaults instead (`foldmold unfold MESH --fit-size 150 --sheet a4`); `--faces-all` keeps every face as modelled. With
//! `--json OUT` it also writes the pattern, to check that a speed change changed no output (`cmp`).

use foldmold_core::settings::Settings;

/// The `foldmold` binary's allocator, so the numbers are the CLI's and the daemon's.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json_out = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1));
    let Some(path) = args
        .iter()
        .find(|a| !a.starts_with("--") && Some(*a) != json_out)
    else {
        eprintln!("usage: one_run MESH [--ribs] [--compensate] [--json OUT]");
        std::process::exit(2);
    };
    let defaults = args.iter().any(|a| a == "--defaults");
    let settings = if defaults {
        // The CLI's `foldmold unfold MESH --fit-size 150 --sheet a4`: every other setting at its default.
        Settings {
            sheet: "a4".into(),
            fit_size: Some(150.0),
            ..Settings::default()
        }
    } else {
        Settings {
            sheet: "a4".into(),
            margin: 5.0,
            fit_size: Some(150.0),
            ribs: if args.iter().any(|a| a == "--ribs") {
                [3, 3, 2]
            } else {
                [0, 0, 0]
            },
            no_compensation: !args.iter().any(|a| a == "--compensate"),
            ..Settings::default()
        }
    };
    // `--faces-all`: every face as modelled (`foldmold unfold --faces all`).
    let settings = if args.iter().any(|a| a == "--faces-all") {
        Settings {
            detail: foldmold_core::settings::Detail::AsModelled,
            ..settings
        }
    } else {
        settings
    };
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let t = std::time::Instant::now();
    let made = foldmold_core::generate(path, &bytes, &settings).unwrap_or_else(|e| panic!("{e}"));
    let r = &made.report;
    println!(
        "{path}: {} faces, {} islands, {} seams, {} sheets, deviation {}, {:.1} ms (import {:.1}, resolution {:.1}, \
         compensation {:.1}, unfold {:.1}, pack {:.1}, ribs {:.1}), {} attempts",
        r.faces,
        r.islands,
        r.seams,
        r.sheets,
        r.deviation_mm.map_or("-".to_string(), |d| format!("{d:.3} mm")),
        t.elapsed().as_secs_f64() * 1e3,
        r.import_s * 1e3,
        r.resolution_s * 1e3,
        r.compensation_s * 1e3,
        r.unfold_s * 1e3,
        r.layout_s * 1e3,
        r.ribs_s * 1e3,
        r.unfold_attempts
    );
    if let Some(out) = json_out {
        std::fs::write(out, made.pattern.to_json()).unwrap_or_else(|e| panic!("{out}: {e}"));
    }
}
