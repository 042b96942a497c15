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

/// Meshes of about 100, 1,000, 5,000, 10,000, 20,000, 75,000 and 100,000 faces, and the 5,800-face `scan-5800`.
fn bench_meshes() -> Vec<(&'static str, primitives::Polyhedron)> {
    vec![
        ("sphere-100", primitives::uv_sphere(80.0, 10, 10)),
        ("sphere-1k", primitives::uv_sphere(80.0, 40, 25)),
        ("torus-5k", primitives::torus(70.0, 30.0, 100, 50)),
        ("sphere-10k", primitives::uv_sphere(80.0, 125, 80)),
        ("torus-20k", primitives::torus(70.0, 30.0, 200, 100)),
        ("scan-5800", scanned_blob(0x5eed_f01d)),
        ("sphere-75k", primitives::uv_sphere(80.0, 375, 200)),
        ("sphere-100k", primitives::uv_sphere(80.0, 400, 250)),
    ]
}

/// A closed triangle mesh of 5,800 faces that looks like a rough scan rather than a primitive: a lumpy, stretched
/// blob (a body with a few limb-like bumps) whose triangles vary in size and shape, with a little radial noise.
///
/// It is a triangulated UV sphere (58 segments, 51 rings) whose grid is warped (ring spacing varies 4:1, segment
/// spacing 2:1), jittered by up to 0.35 of a cell, split along pseudo-random diagonals, and pushed out along
/// each direction by a smooth positive radius function. The radius is a function of direction, so the surface is
/// star-shaped around the origin and cannot cross itself. Deterministic for a given `seed`.
fn scanned_blob(seed: u64) -> primitives::Polyhedron {
    use std::f64::consts::{PI, TAU};
    const SEG: usize = 58;
    const RINGS: usize = 51;
    let mut rng = SplitMix(seed);
    // Bumps: (unit direction, height relative to the radius, angular width).
    let bumps: Vec<([f64; 3], f64, f64)> = (0..9)
        .map(|_| {
            let z = rng.range(-1.0, 1.0);
            let a = rng.range(0.0, TAU);
            let s = (1.0 - z * z).sqrt();
            (
                [s * a.cos(), s * a.sin(), z],
                rng.range(0.08, 0.45),
                rng.range(0.05, 0.3),
            )
        })
        .collect();
    let radius = |d: [f64; 3], noise: f64| {
        let lump: f64 = bumps
            .iter()
            .map(|(c, h, w)| {
                let cos = d[0] * c[0] + d[1] * c[1] + d[2] * c[2];
                h * (-(1.0 - cos) / w).exp()
            })
            .sum();
        60.0 * (1.0 + lump) * (1.0 + noise)
    };
    let mut m = primitives::Polyhedron::default();
    let mut point = |theta: f64, phi: f64, noise: f64| {
        let d = [phi.sin() * theta.cos(), phi.sin() * theta.sin(), -phi.cos()];
        let r = radius(d, noise);
        // Stretched like a body: longer along x, flatter along z.
        m.positions.push([1.5 * r * d[0], r * d[1], 0.8 * r * d[2]]);
        m.positions.len() - 1
    };
    let south = point(0.0, 0.0, 0.0);
    let mut rings = Vec::with_capacity(RINGS - 1);
    for k in 1..RINGS {
        let row: Vec<usize> = (0..SEG)
            .map(|i| {
                let v = (k as f64 + rng.range(-0.35, 0.35)) / RINGS as f64 * PI;
                let phi = v - 0.3 * (2.0 * v).sin();
                let u = (i as f64 + rng.range(-0.35, 0.35)) / SEG as f64 * TAU;
                let theta = u + 0.35 * u.sin() + 0.3 * phi.sin();
                point(theta, phi, rng.range(-0.01, 0.01))
            })
            .collect();
        rings.push(row);
    }
    let north = point(0.0, PI, 0.0);
    let (first, last) = (&rings[0], &rings[RINGS - 2]);
    for i in 0..SEG {
        m.faces.push(vec![south, first[(i + 1) % SEG], first[i]]);
        m.faces.push(vec![last[i], last[(i + 1) % SEG], north]);
    }
    for w in rings.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for i in 0..SEG {
            let j = (i + 1) % SEG;
            if rng.next() & 1 == 0 {
                m.faces.push(vec![a[i], a[j], b[j]]);
                m.faces.push(vec![a[i], b[j], b[i]]);
            } else {
                m.faces.push(vec![a[i], a[j], b[i]]);
                m.faces.push(vec![a[j], b[j], b[i]]);
            }
        }
    }
    m
}

/// SplitMix64: a tiny seeded generator, so the meshes are the same on every machine and run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `lo..hi`.
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn scanned_blob_is_a_closed_consistently_wound_5800_triangle_mesh() {
        let m = scanned_blob(0x5eed_f01d);
        assert_eq!(m.face_count(), 5800);
        assert!(m.faces.iter().all(|f| f.len() == 3));
        // Every directed edge appears once and its reverse once: closed, manifold, consistently wound.
        let mut directed = BTreeMap::new();
        for f in &m.faces {
            for k in 0..3 {
                *directed.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} has no mate");
        }
        assert!(m.signed_volume() > 0.0, "wound inward");
    }

    #[test]
    fn scanned_blob_triangles_vary_in_size_and_none_is_degenerate() {
        let m = scanned_blob(0x5eed_f01d);
        let mut areas: Vec<f64> = m
            .faces
            .iter()
            .map(|f| {
                let [a, b, c] = [m.positions[f[0]], m.positions[f[1]], m.positions[f[2]]];
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .collect();
        areas.sort_by(f64::total_cmp);
        let (p5, p95) = (areas[areas.len() / 20], areas[areas.len() * 19 / 20]);
        assert!(areas[0] > 1e-3, "smallest triangle {} mm²", areas[0]);
        assert!(p95 / p5 > 20.0, "sizes too uniform: p5 {p5}, p95 {p95}");
    }

    #[test]
    fn scanned_blob_is_the_same_for_the_same_seed() {
        assert_eq!(scanned_blob(7), scanned_blob(7));
        assert_ne!(scanned_blob(7).positions, scanned_blob(8).positions);
    }
}
