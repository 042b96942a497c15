//! Rib statistics on mesh files at default rib settings, fitted to 150 mm: parts, warnings by code and the
//! time of `ribs::build` (best of 5), for clearances of the paper alone and the paper plus a 0.5 mm offset:
//! `cargo run --release -p foldmold-core --example ribstat FILE...`.
use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::ribs::{self, RibOptions};
use foldmold_core::settings::Settings;
use std::collections::BTreeMap;
use std::time::Instant;

fn main() {
    for path in std::env::args().skip(1) {
        let Ok(bytes) = std::fs::read(&path) else {
            eprintln!("{path}: cannot read");
            continue;
        };
        let s = Settings {
            fit_size: Some(150.0),
            ..Settings::default()
        };
        let mesh = match import(&path, &bytes, &ImportOptions::from_settings(&s)) {
            Ok((m, _)) => m,
            Err(e) => {
                eprintln!("{path}: {e}");
                continue;
            }
        };
        for clearance in [0.6, 1.1] {
            let opts = RibOptions {
                clearance,
                ..RibOptions::from_settings(&s)
            };
            let mut best = f64::INFINITY;
            let mut out = None;
            for _ in 0..5 {
                let t = Instant::now();
                let r = ribs::build(&mesh, &opts);
                best = best.min(t.elapsed().as_secs_f64());
                out = Some(r);
            }
            let Some((ribs, warnings)) = out else {
                continue;
            };
            let parts: usize = ribs.iter().map(|r| r.parts.len()).sum();
            let mut codes: BTreeMap<&str, usize> = BTreeMap::new();
            for w in &warnings {
                *codes.entry(w.code.as_str()).or_default() += 1;
            }
            println!(
                "{path} c={clearance}: {} faces, {} ribs, {parts} parts, {:.1} ms; {codes:?}",
                mesh.faces.len(),
                ribs.len(),
                best * 1e3
            );
            if std::env::var_os("RIBSTAT_VERBOSE").is_some() {
                for w in &warnings {
                    println!("    {}: {}", w.code, w.message);
                }
            }
        }
    }
}
