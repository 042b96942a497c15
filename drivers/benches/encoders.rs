//! Tool path planning and the two encoders: `cargo bench -p foldmold-drivers --bench encoders`.
//!
//! Patterns made here (A 12 × 12 in Cameo sheet, fitted to 150 mm): the repository's `grip` (1,152 faces) and a
//! 5,000-face torus. For every page of each: `Plan::build` with the default options (nearest neighbour, then
//! windowed 2-opt and Or-opt), the GPGL encoder (`gpgl::encode` for a Cameo 4, its defaults) and the G-code
//! generator (`grbl::gcode::program` with the default options, a laser at 80 % for cuts).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::primitives;
use foldmold_core::settings::Settings;
use foldmold_drivers::gpgl::encode::default_settings;
use foldmold_drivers::grbl::gcode::program;
use foldmold_drivers::grbl::GcodeOptions;
use foldmold_drivers::{CutJob, ToolSettings};
use std::hint::black_box;
use std::time::Duration;

fn patterns() -> Vec<(&'static str, Pattern)> {
    let settings = Settings {
        fit_size: Some(150.0),
        ..Settings::default()
    };
    [
        ("grip", primitives::grip()),
        ("torus-5k", primitives::torus(70.0, 30.0, 100, 50)),
    ]
    .into_iter()
    .map(|(name, mesh)| {
        let bytes = mesh.to_obj(name);
        let made = foldmold_core::generate("m.obj", bytes.as_bytes(), &settings)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        (name, made.pattern)
    })
    .collect()
}

fn laser(power: f64, speed: f64) -> ToolSettings {
    ToolSettings {
        holder: 1,
        speed,
        force: None,
        depth: None,
        power_pct: Some(power),
        passes: 1,
        air_assist: false,
    }
}

/// Points in all strokes of the plans.
fn points(plans: &[Plan]) -> u64 {
    plans
        .iter()
        .flat_map(|p| &p.passes)
        .flat_map(|p| &p.strokes)
        .map(|s| s.points.len() as u64)
        .sum()
}

fn benches(c: &mut Criterion) {
    let options = PlanOptions::default();
    let cameo = foldmold_drivers::gpgl::by_name("cameo4").expect("the model table has a Cameo 4");
    let [draw, score, cut] = default_settings(cameo);
    let gcode = GcodeOptions::default();
    for (name, pattern) in patterns() {
        let plans = Plan::build_all(&pattern, &options);
        let n = points(&plans);
        eprintln!(
            "{name}: {} pages, {} paths, {n} points planned",
            pattern.pages,
            pattern.paths.len()
        );
        let mut group = c.benchmark_group("drivers");
        group.sample_size(20);
        group.measurement_time(Duration::from_secs(5));
        group.throughput(Throughput::Elements(n));
        group.bench_function(BenchmarkId::new("plan", name), |b| {
            b.iter(|| Plan::build_all(black_box(&pattern), &options))
        });
        let cameo_jobs: Vec<CutJob> = plans
            .iter()
            .map(|p| CutJob {
                plan: p.clone(),
                draw: draw.clone(),
                score: score.clone(),
                cut: cut.clone(),
            })
            .collect();
        group.bench_function(BenchmarkId::new("gpgl", name), |b| {
            b.iter(|| {
                for job in &cameo_jobs {
                    let encoded = foldmold_drivers::gpgl::encode(cameo, black_box(job)).unwrap();
                    black_box(encoded.to_bytes());
                }
            })
        });
        let laser_jobs: Vec<CutJob> = plans
            .iter()
            .map(|p| CutJob {
                plan: p.clone(),
                draw: laser(5.0, 3000.0),
                score: laser(20.0, 1500.0),
                cut: laser(80.0, 400.0),
            })
            .collect();
        group.bench_function(BenchmarkId::new("gcode", name), |b| {
            b.iter(|| {
                for job in &laser_jobs {
                    let p = program(black_box(job), &gcode).unwrap();
                    black_box(p.text());
                }
            })
        });
        group.finish();
    }
}

criterion_group!(drivers, benches);
criterion_main!(drivers);
