//! The whole pattern run, file bytes to packed pattern: `cargo bench -p foldmold-core --bench pipeline`.
//!
//! Each case is `foldmold_core::generate` on an OBJ file's bytes (import, clean, unfold, tabs, labels, packing:
//! what `foldmold unfold` and the daemon do) with the settings of `bench/compare-blender.sh`: A4, 5 mm
//! margin, the model fitted to 150 mm, every face as modelled (`--faces all`: the unfold of the whole mesh, not of
//! a simplified one), no ribs, no compensation, defaults otherwise. Two families of meshes,
//! made here:
//!
//! - `torus`: a smooth torus of near-square quads (`n = 2k` segments), 98 to 199,712 faces;
//! - `scan`: [`primitives::scan_blob`], an irregular lumpy triangle mesh like a scan, 100 to 200,000 faces.
//!
//! What is measured is the CPU time of the process (user + system, all threads: `CLOCK_PROCESS_CPUTIME_ID`), not
//! the wall clock, so that the numbers mean something on a shared, loaded machine (set `FOLDMOLD_BENCH_CLOCK=wall`
//! for the wall clock). Criterion prints it as "time".
//!
//! `bench/scaling.py` reads criterion's estimates and fits the exponent of cost against faces between sizes.
//! Set `FOLDMOLD_BENCH_MAX_FACES` (e.g. `20000`) to leave out the larger meshes.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput};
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

/// The settings of `bench/compare-blender.sh`: every face, no support ribs and no offset for the paper's thickness (a
/// separate feature each, which Export Paper Model does not have; `bench/README.md` times ribs on their own).
pub fn settings() -> Settings {
    Settings {
        sheet: "a4".into(),
        margin: 5.0,
        fit_size: Some(150.0),
        ribs: [0, 0, 0],
        no_compensation: true,
        detail: foldmold_core::settings::Detail::AsModelled,
        ..Settings::default()
    }
}

/// The process's CPU time (user + system, all threads) as a criterion measurement, in nanoseconds; or the
/// wall clock when `FOLDMOLD_BENCH_CLOCK=wall`.
struct Clock {
    wall: WallTime,
    cpu: bool,
}

fn process_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant the kernel knows.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_PROCESS_CPUTIME_ID) failed");
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl Measurement for Clock {
    type Intermediate = (u64, std::time::Instant);
    type Value = u64;
    fn start(&self) -> Self::Intermediate {
        (process_cpu_ns(), std::time::Instant::now())
    }
    fn end(&self, (cpu, wall): Self::Intermediate) -> u64 {
        if self.cpu {
            process_cpu_ns() - cpu
        } else {
            wall.elapsed().as_nanos() as u64
        }
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        // Nanoseconds, as the wall clock's.
        self.wall.formatter()
    }
}

fn pipeline(c: &mut Criterion<Clock>) {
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

fn benches() {
    let cpu = std::env::var("FOLDMOLD_BENCH_CLOCK").map_or(true, |v| v != "wall");
    let mut c = Criterion::default()
        .with_measurement(Clock {
            wall: WallTime,
            cpu,
        })
        .configure_from_args();
    pipeline(&mut c);
}

criterion_main!(benches);
