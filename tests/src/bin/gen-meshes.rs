//! Writes FoldMold's example meshes (`examples/*.obj`) and, with `--bench DIR`, the benchmark meshes.
//!
//! `cargo run -p foldmold-tests --bin gen-meshes` regenerates `examples/cup.obj`, `planter.obj` and `grip.obj`.
//! The bench meshes include `scan-5800`, an irregular blobby triangle mesh standing in for a scanned animal.

use foldmold_core::primitives;
use std::path::PathBuf;

fn main() -> std::io::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    if let Some(i) = args.iter().position(|a| a == "--bench") {
        let dir = PathBuf::from(
            args.get(i + 1)
                .map(String::as_str)
                .unwrap_or("target/bench-meshes"),
        );
        std::fs::create_dir_all(&dir)?;
        for (name, mesh) in bench_meshes() {
            std::fs::write(dir.join(format!("{name}.obj")), mesh.to_obj(name))?;
            println!("{}: {} faces", name, mesh.face_count());
        }
        return Ok(());
    }
    let dir = root.join("examples");
    std::fs::create_dir_all(&dir)?;
    let examples = [
        ("cup", primitives::cup(), "The paper's ice cup: 73 mm across, 76 mm high, a 10 mm wall, hollow inside."),
        ("planter", primitives::planter(), "The paper's planter: an angular, flared, hollow octagonal pot, 180 mm across, 190 mm high."),
        ("grip", primitives::grip(), "The paper's curved kitchen grip: a bent, rounded sleeve about 170 x 110 x 100 mm."),
    ];
    for (name, mesh, about) in examples {
        let text = mesh.to_obj(&format!(
            "{about}\nMade by `cargo run -p foldmold-tests --bin gen-meshes`; units: mm."
        ));
        std::fs::write(dir.join(format!("{name}.obj")), text)?;
        println!("examples/{name}.obj: {} faces", mesh.face_count());
    }
    Ok(())
}

/// Meshes of about 100, 200, 1,000, 5,000, 10,000, 20,000, 75,000 and 100,000 faces, and the scan-like blobs of
/// 1,000, 5,800 (`scan-5800`), 10,000 and 100,000 faces.
fn bench_meshes() -> Vec<(&'static str, primitives::Polyhedron)> {
    vec![
        ("sphere-100", primitives::uv_sphere(80.0, 10, 10)),
        ("sphere-200", primitives::uv_sphere(80.0, 20, 10)),
        ("sphere-1k", primitives::uv_sphere(80.0, 40, 25)),
        ("torus-5k", primitives::torus(70.0, 30.0, 100, 50)),
        ("sphere-10k", primitives::uv_sphere(80.0, 125, 80)),
        ("torus-20k", primitives::torus(70.0, 30.0, 200, 100)),
        ("scan-5800", primitives::scan_blob(0x5eed_f01d, 58, 51)),
        ("sphere-75k", primitives::uv_sphere(80.0, 375, 200)),
        ("sphere-100k", primitives::uv_sphere(80.0, 400, 250)),
        ("scan-1k", primitives::scan_blob(0x5eed_f01d, 25, 21)),
        ("scan-10k", primitives::scan_blob(0x5eed_f01d, 100, 51)),
        ("scan-100k", primitives::scan_blob(0x5eed_f01d, 250, 201)),
    ]
}
