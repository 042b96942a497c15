//! Face resolution and cavity compensation on a scan-sized mesh: `cargo bench -p foldmold-core --bench resolution`.
//!
//! A UV sphere of radius 60 mm triangulated to 74 528 triangles (the size of the paper's scanned models), simplified
//! to 1 000 faces, measured, and offset; prints the best of 3 runs; numbers go in `bench/README.md`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use foldmold_core::mesh::compensate::compensate;
use foldmold_core::mesh::resolution::{deviation, simplify};
use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::primitives::uv_sphere;
use foldmold_core::settings::Settings;

fn best<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = black_box(f());
        best = best.min(t.elapsed());
        out = Some(r);
    }
    (best, out.expect("at least one run"))
}

fn main() {
    let obj = uv_sphere(60.0, 274, 137).to_obj("sphere");
    let (quads, _) = import("s.obj", obj.as_bytes(), &ImportOptions::default()).expect("sphere");
    // Every face as triangles, like a scan: simplifying to more faces than it has only triangulates.
    let mesh = simplify(&quads, usize::MAX / 4, &[]);
    println!("input: {} triangles", mesh.faces.len());
    let (t, small) = best(3, || simplify(&mesh, 1000, &[]));
    println!(
        "simplify to 1000: {:.1} ms ({} faces)",
        t.as_secs_f64() * 1e3,
        small.faces.len()
    );
    let (t, dev) = best(3, || deviation(&small, &mesh));
    println!("deviation: {:.1} ms ({dev:.3} mm)", t.as_secs_f64() * 1e3);
    let offsets = vec![0.5; mesh.faces.len()];
    let (t, _) = best(3, || compensate(&mesh, &offsets));
    println!("compensate 74k triangles: {:.1} ms", t.as_secs_f64() * 1e3);
    let settings = Settings {
        faces: Some(1000),
        ..Settings::default()
    };
    let (t, out) = best(3, || {
        foldmold_core::generate("s.obj", obj.as_bytes(), &settings).expect("pattern")
    });
    println!(
        "generate --faces 1000 (import, simplify, measure, compensate, unfold, pack): {:.0} ms, {} islands, {} sheets",
        t.as_secs_f64() * 1e3,
        out.report.islands,
        out.report.sheets
    );
}
