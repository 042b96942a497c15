//! The whole pattern run, file bytes to packed pattern: `cargo bench -p foldmold-core --bench pipeline`.
//!
//! Each case is `foldmold_core::generate` on an OBJ file's bytes (import, clean, unfold, tabs, labels, packing:
//! what `foldmold unfold` and the daemon do) with the settings of `bench/compare-blender.sh`: A4, 5 mm
//! margin, the model fitted to 150 mm, no ribs, no compensation, defaults otherwise. Two families of meshes,
//! made here:
//!
//! - `torus`: a smooth torus of near-square quads (`n = 2k` segments), 98 to 199,712 faces;
//! - `scan`: [`primitives::scan_blob`], an irregular lumpy triangle mesh like a scan, 100 to 200,000 faces.
//!
//! `bench/scaling.py` reads criterion's estimates and fits the exponent of cost against faces between sizes.
//! Set `FOLDMOLD_BENCH_MAX_FACES` (e.g. `20000`) to leave out the larger meshes.

use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use foldmold_core::primitives::{self, Polyhedron};
use foldmold_core::settings::Settings;
use std::hint::black_box;
use std::time::Duration;

/// The `foldmold` binary's allocator, so the numbers are the CLI's and the daemon's.
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The meshes: (family, nominal faces, mesh).
fn meshes() -> Vec<(&'static str, usize, Polyhedron)> {
    let max: usize = std::env::var("FOLDMOLD_BENCH_MAX_FACES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(usize::MAX);
    let torus = |k: usize| primitives::torus(70.0, 30.0, 2 * k, k);
    let scan = |seg: usize, rings: usize| primitives::scan_blob(0x5eed_f01d, seg, rings);
    vec![
        ("torus", 100, torus(7)),
        ("torus", 1_000, torus(22)),
        ("torus", 10_000, torus(71)),
        ("torus", 100_000, torus(224)),
        ("torus", 200_000, torus(316)),
        ("scan", 100, scan(10, 6)),
        ("scan", 1_000, scan(25, 21)),
        ("scan", 10_000, scan(100, 51)),
        ("scan", 100_000, scan(250, 201)),
        ("scan", 200_000, scan(500, 201)),
    ]
    .into_iter()
    .filter(|(_, n, _)| *n <= max)
    .collect()
}

/// The settings of `bench/compare-blender.sh`: no support ribs and no offset for the paper's thickness (a
/// separate feature each, which Export Paper Model does not have; `bench/README.md` times ribs on their own).
pub fn settings() -> Settings {
    Settings {
        sheet: "a4".into(),
        margin: 5.0,
        fit_size: Some(150.0),
        ribs: [0, 0, 0],
        no_compensation: true,
        ..Settings::default()
    }
}

fn pipeline(c: &mut Criterion) {
    let settings = settings();
    let mut group = c.benchmark_group("pipeline");
    group.sampling_mode(SamplingMode::Flat);
    for (family, nominal, mesh) in meshes() {
        let faces = mesh.face_count();
        let bytes = mesh.to_obj(&format!("{family} {faces}"));
        // One run first: the case must make a pattern, and the table wants its islands and sheets.
        let made = foldmold_core::generate("mesh.obj", bytes.as_bytes(), &settings)
            .unwrap_or_else(|e| panic!("{family} {faces}: {e}"));
        eprintln!(
            "pipeline/{family}/{nominal}: {faces} faces, {} islands, {} sheets",
            made.report.islands, made.report.sheets
        );
        let (samples, time) = match nominal {
            n if n >= 100_000 => (10, 30),
            n if n >= 10_000 => (10, 15),
            _ => (20, 5),
        };
        group.sample_size(samples);
        group.measurement_time(Duration::from_secs(time));
        group.warm_up_time(Duration::from_millis(500));
        group.throughput(Throughput::Elements(faces as u64));
        group.bench_with_input(BenchmarkId::new(family, nominal), &bytes, |b, bytes| {
            b.iter(|| {
                foldmold_core::generate("mesh.obj", black_box(bytes.as_bytes()), &settings).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
