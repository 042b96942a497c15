//! The pattern does not depend on the number of threads: the same mesh and settings made inside a rayon pool of
//! one thread and one of four give byte-for-byte the same JSON, SVG and PDF (the unfold's attempts, the ribs'
//! planes and parts and the sheets' export run side by side in the pool they are called in).

use foldmold_core::export::{pdf, svg};
use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::settings::Settings;
use foldmold_core::{generate, generate_from_mesh, primitives, Generated};
use std::path::PathBuf;

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// JSON, SVG and PDF of a generated pattern.
fn outputs(g: &Generated) -> (String, String, Vec<u8>) {
    (
        g.pattern.to_json(),
        svg::document(&g.pattern),
        pdf::document(&g.pattern),
    )
}

fn same_with_1_and_4_threads(name: &str, make: impl Fn() -> Generated + Sync) {
    let one = in_pool(1, || {
        assert_eq!(rayon::current_num_threads(), 1);
        let g = make();
        let o = outputs(&g);
        (g, o)
    });
    let four = in_pool(4, || {
        assert_eq!(rayon::current_num_threads(), 4);
        let g = make();
        let o = outputs(&g);
        (g, o)
    });
    let (g, a) = one;
    let (_, b) = four;
    // The runs exercise what runs side by side: several sheets, rib parts, more than one unfold attempt.
    assert!(g.pattern.pages >= 2, "{name}: {} pages", g.pattern.pages);
    assert!(
        g.pattern.pieces.iter().any(|p| p.id.starts_with('X')),
        "{name}: no rib parts"
    );
    assert!(
        a.0 == b.0,
        "{name}: the JSON differs between 1 and 4 threads"
    );
    assert!(
        a.1 == b.1,
        "{name}: the SVG differs between 1 and 4 threads"
    );
    assert!(
        a.2 == b.2,
        "{name}: the PDF differs between 1 and 4 threads"
    );
}

#[test]
fn grip_and_planter_are_the_same_with_one_thread_and_four() {
    for (name, p) in [
        ("grip", primitives::grip()),
        ("planter", primitives::planter()),
    ] {
        let mesh = import("m.obj", p.to_obj("").as_bytes(), &ImportOptions::default())
            .expect("primitive imports")
            .0;
        same_with_1_and_4_threads(name, || {
            generate_from_mesh(&mesh, &Settings::default(), vec![]).expect("pattern")
        });
    }
}

#[test]
fn spot_is_the_same_with_one_thread_and_four() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/meshes/real/spot.obj");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let settings = Settings {
        fit_size: Some(150.0),
        sheet: "a4".into(),
        ..Settings::default()
    };
    same_with_1_and_4_threads("spot", || {
        let g = generate("spot.obj", &bytes, &settings).expect("pattern");
        assert!(g.report.unfold_attempts > 1, "spot: one unfold attempt");
        g
    });
}
