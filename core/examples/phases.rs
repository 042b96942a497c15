//! Times a whole run (file bytes to packed pattern) on mesh files, best of 5:
//! `cargo run --release -p foldmold-core --example phases FILE...`.
use foldmold_core::settings::Settings;
use std::time::Instant;

fn main() {
    for path in std::env::args().skip(1) {
        let bytes = std::fs::read(&path).expect("read");
        let s = Settings::default();
        let mut best = f64::INFINITY;
        let mut report = None;
        for _ in 0..5 {
            let t = Instant::now();
            let out = foldmold_core::generate(&path, &bytes, &s).expect("generate");
            best = best.min(t.elapsed().as_secs_f64());
            report = Some(out.report);
        }
        let r = report.expect("ran");
        println!(
            "{path}: {:.1} ms best of 5; {} faces, {} islands, {} sheets; import {:.1} unfold {:.1} pack {:.1} ms; {} attempts",
            best * 1e3, r.faces, r.islands, r.sheets, r.import_s * 1e3, r.unfold_s * 1e3, r.layout_s * 1e3, r.unfold_attempts
        );
    }
}
