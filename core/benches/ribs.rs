//! Rib building speed: `cargo bench -p foldmold-core --bench ribs`.
//!
//! Prints the best of a few runs of `ribs::build` (slice, conform, slot, split; 3 + 3 + 2 ribs) and of the whole
//! `generate_from_mesh` with and without ribs, and `compensate` of spot; numbers go in `bench/README.md`.
//! It runs in the global rayon pool: `RAYON_NUM_THREADS=1` for one core.

use std::hint::black_box;
use std::time::{Duration, Instant};

use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::primitives;
use foldmold_core::ribs::{self, RibOptions};
use foldmold_core::settings::Settings;

fn best(runs: usize, mut f: impl FnMut()) -> Duration {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap_or_default()
}

fn main() {
    let with = Settings::default();
    let without = Settings {
        ribs: [0, 0, 0],
        ..Settings::default()
    };
    let mut cases: Vec<(String, foldmold_core::mesh::Mesh)> = [
        ("cube", primitives::cube(100.0)),
        ("cup (48 sides)", primitives::cup()),
        ("planter", primitives::planter()),
        ("grip (1 152 faces)", primitives::grip()),
    ]
    .into_iter()
    .map(|(name, p)| {
        let mesh = import("m.obj", p.to_obj("").as_bytes(), &ImportOptions::default())
            .unwrap()
            .0;
        (name.to_string(), mesh)
    })
    .collect();
    // The real 5,856-face model of issue 20, fitted to 150 mm as `--fit-size 150` does.
    let spot =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/meshes/real/spot.obj");
    if let Ok(bytes) = std::fs::read(&spot) {
        let options = ImportOptions {
            fit_size: Some(150.0),
            ..ImportOptions::default()
        };
        let mesh = import("spot.obj", &bytes, &options).unwrap().0;
        let offsets = vec![0.5; mesh.faces.len()];
        let t = best(10, || {
            black_box(foldmold_core::mesh::compensate::compensate(&mesh, &offsets));
        });
        println!(
            "spot (5 856 faces): compensate by 0.5 mm {:.2} ms",
            t.as_secs_f64() * 1e3
        );
        cases.push(("spot (5 856 faces)".to_string(), mesh));
    }
    for (name, mesh) in cases {
        let opts = RibOptions::from_settings(&with);
        let build = best(5, || {
            black_box(ribs::build(&mesh, &opts));
        });
        let gen_with = best(3, || {
            black_box(foldmold_core::generate_from_mesh(&mesh, &with, vec![]).unwrap());
        });
        let gen_without = best(3, || {
            black_box(foldmold_core::generate_from_mesh(&mesh, &without, vec![]).unwrap());
        });
        println!(
            "{name}: ribs::build {:.1} ms; generate {:.1} ms with ribs, {:.1} ms without",
            build.as_secs_f64() * 1e3,
            gen_with.as_secs_f64() * 1e3,
            gen_without.as_secs_f64() * 1e3
        );
    }
}
