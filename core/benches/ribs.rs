//! Rib building speed: `cargo bench -p foldmold-core --bench ribs`.
//!
//! Prints the best of a few runs of `ribs::build` (slice, conform, slot, split; 3 + 3 + 2 ribs) and of the whole
//! `generate_from_mesh` with and without ribs; numbers go in `bench/README.md`.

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
    for (name, p) in [
        ("cube", primitives::cube(100.0)),
        ("cup (48 sides)", primitives::cup()),
        ("planter", primitives::planter()),
        ("grip (1 152 faces)", primitives::grip()),
    ] {
        let mesh = import("m.obj", p.to_obj("").as_bytes(), &ImportOptions::default())
            .unwrap()
            .0;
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
