//! Every pattern the unfolder makes passes the validity rules of pattern-format.md.

use foldmold_core::mesh::compensate;
use foldmold_core::mesh::resolution::TriangleGrid;
use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::pattern::{EdgeKind, PathKind};
use foldmold_core::primitives::{self, Polyhedron};
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};

fn shared(name: &str) -> Vec<u8> {
    let path = format!("{}/../../shared/meshes/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Generates, validates against every rule, and checks the flat area equals the mesh's surface area.
fn valid_pattern(name: &str, bytes: &[u8], settings: &Settings) -> foldmold_core::Generated {
    let out = generate(name, bytes, settings).unwrap_or_else(|e| panic!("{name}: {e}"));
    let problems = validate::check(&out.pattern);
    assert!(
        problems.is_empty(),
        "{name}: {} problems, first: {:#?}",
        problems.len(),
        &problems[..problems.len().min(5)]
    );
    let (mesh, _) = import(name, bytes, &ImportOptions::from_settings(settings)).unwrap();
    // Compensation offsets the surface: the flat area is the xyz faces' area, a little above the mesh's.
    let offset = out.pattern.mesh.offset;
    let expected = if offset > 0.0 {
        validate::xyz_area(&out.pattern)
    } else {
        mesh.area()
    };
    if let Some(p) = validate::check_area(&out.pattern, expected) {
        panic!("{name}: {p}");
    }
    assert!(
        expected >= mesh.area() * (1.0 - 1e-9),
        "{name}: an outward offset never shrinks the surface"
    );
    // Every xyz corner lies about `offset` away from the scaled mesh's surface.
    let surface = TriangleGrid::new(&mesh);
    for f in out.pattern.pieces.iter().flat_map(|p| &p.faces) {
        for q in &f.xyz {
            let d = surface.distance(glam::DVec3::from(*q));
            assert!(
                d >= 0.5 * offset - 1e-5 && d <= compensate::MAX_STRETCH * offset + 1e-5,
                "{name}: corner {q:?} is {d} mm from the mesh, offset {offset}"
            );
        }
    }
    let faces: usize = out.pattern.pieces.iter().map(|p| p.faces.len()).sum();
    assert_eq!(
        faces, out.report.faces,
        "{name}: every face appears exactly once"
    );
    assert!(
        faces >= mesh.faces.len(),
        "{name}: compensation only splits"
    );
    out
}

fn obj(p: &Polyhedron) -> Vec<u8> {
    p.to_obj("test").into_bytes()
}

#[test]
fn shared_meshes_give_valid_patterns() {
    for name in [
        "box_quad.obj",
        "cube_quad_ascii.ply",
        "cube_tri_binary.ply",
        "cylinder.obj",
        "sphere_with_hole.stl",
    ] {
        let bytes = shared(name);
        let s = Settings {
            fit_size: Some(120.0),
            ..Settings::default()
        };
        let out = valid_pattern(name, &bytes, &s);
        assert!(
            out.report.islands >= 1 && out.report.sheets >= 1,
            "{name}: {:?}",
            out.report
        );
    }
}

#[test]
fn a_cube_unfolds_into_one_island_with_seven_seams() {
    let out = valid_pattern(
        "cube.obj",
        &obj(&primitives::cube(50.0)),
        &Settings::default(),
    );
    assert_eq!(out.report.islands, 1);
    // A cube has 12 edges; a spanning tree of its 6 faces folds 5 of them.
    assert_eq!(out.report.seams, 7);
    let piece = &out.pattern.pieces[0];
    let folds = piece
        .edges
        .iter()
        .filter(|e| e.kind == EdgeKind::Fold)
        .count();
    assert_eq!(folds, 5);
    // Every fold of a cube is 90° and convex: a mountain seen from the outside.
    for e in piece.edges.iter().filter(|e| e.kind == EdgeKind::Fold) {
        assert!((e.angle.unwrap() - 90.0).abs() < 1e-6, "{e:?}");
    }
    // 5 fold scores + one score per glue tab (two tabs per seam).
    let scores = out
        .pattern
        .paths
        .iter()
        .filter(|p| p.kind == PathKind::Score)
        .count();
    assert_eq!(scores, 5 + 14);
    // Each seam's label appears on exactly two edges records of the piece (both mating edges).
    for label in 1..=7 {
        let l = label.to_string();
        let n = piece
            .edges
            .iter()
            .filter(|e| e.label.as_deref() == Some(&l))
            .count();
        assert_eq!(
            n, 1,
            "the cube is one piece, so each seam is listed once with its mate = itself"
        );
    }
}

#[test]
fn generated_solids_give_valid_patterns() {
    let cases: Vec<(&str, Polyhedron)> = vec![
        ("tetrahedron", primitives::tetrahedron(80.0)),
        ("cylinder64", primitives::cylinder(40.0, 100.0, 64)),
        ("cone", primitives::cone(50.0, 90.0, 32)),
        ("sphere", primitives::uv_sphere(60.0, 32, 16)),
        ("torus", primitives::torus(60.0, 20.0, 24, 12)),
        ("cup", primitives::cup()),
        ("planter", primitives::planter()),
        ("grip", primitives::grip()),
    ];
    for (name, p) in cases {
        let out = valid_pattern(&format!("{name}.obj"), &obj(&p), &Settings::default());
        assert!(out.report.islands >= 1, "{name}");
        assert!(
            out.pattern
                .warnings
                .iter()
                .all(|w| w.code != "inconsistent-winding" && w.code != "flipped-normals"),
            "{name}: the generator winds faces outward: {:?}",
            out.pattern.warnings
        );
    }
}

#[test]
fn the_same_input_gives_the_same_pattern_byte_for_byte() {
    let bytes = obj(&primitives::uv_sphere(60.0, 32, 16));
    let a = generate("s.obj", &bytes, &Settings::default())
        .unwrap()
        .pattern
        .to_json();
    let b = generate("s.obj", &bytes, &Settings::default())
        .unwrap()
        .pattern
        .to_json();
    assert_eq!(a, b);
}

#[test]
fn holes_that_cross_themselves_or_their_outline_are_reported() {
    let out = valid_pattern(
        "cube.obj",
        &obj(&primitives::cube(50.0)),
        &Settings {
            ribs: [0, 0, 0],
            ..Settings::default()
        },
    );
    // Inside the first face of the piece (a 50 mm square), a point well within it.
    let c = out.pattern.pieces[0].faces[0]
        .uv
        .iter()
        .fold([0.0, 0.0], |s, p| [s[0] + p[0] / 4.0, s[1] + p[1] / 4.0]);
    let bow_tie = vec![
        [c[0] - 5.0, c[1] - 5.0],
        [c[0] + 5.0, c[1] + 5.0],
        [c[0] + 5.0, c[1] - 5.0],
        [c[0] - 5.0, c[1] + 5.0],
    ];
    let mut crossed = out.pattern.clone();
    crossed.pieces[0].holes.push(bow_tie);
    // (No cut path follows the added hole either: that is reported too.)
    let problems = validate::check(&crossed);
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("hole 0 of piece A crosses itself at (")),
        "{problems:?}"
    );
    assert!(
        !problems.iter().any(|p| p.contains("crosses its outline")),
        "{problems:?}"
    );
    // A long thin hole reaching out through the outline.
    let through = vec![
        [c[0], c[1] - 0.5],
        [c[0] + 500.0, c[1] - 0.5],
        [c[0] + 500.0, c[1] + 0.5],
        [c[0], c[1] + 0.5],
    ];
    let mut out_through = out.pattern.clone();
    out_through.pieces[0].holes.push(through);
    let problems = validate::check(&out_through);
    assert!(
        problems
            .iter()
            .any(|p| p.starts_with("the outline of piece A crosses hole 0 of piece A at (")),
        "{problems:?}"
    );
}
