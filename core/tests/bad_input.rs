//! Broken and odd meshes give clear errors or valid patterns, never a panic.

use foldmold_core::mesh::MeshError;
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate, Error};

fn err(name: &str, bytes: &[u8]) -> String {
    match generate(name, bytes, &Settings::default()) {
        Ok(_) => panic!("{name}: expected an error"),
        Err(e) => e.to_string(),
    }
}

fn ok(name: &str, bytes: &[u8]) -> foldmold_core::Generated {
    let out = generate(name, bytes, &Settings::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let problems = validate::check(&out.pattern);
    assert!(problems.is_empty(), "{name}: {problems:?}");
    out
}

const CUBE: &str =
    "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

#[test]
fn an_empty_file_says_it_is_empty() {
    assert!(err("a.obj", b"").contains("a.obj: the file is empty"));
    assert!(err("a.stl", b"").contains("empty"));
}

#[test]
fn a_truncated_binary_stl_says_how_long_it_should_be() {
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&10u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 120]); // 10 triangles need 500 bytes
    let e = err("t.stl", &stl);
    assert!(
        e.contains("declaring 10 triangles must be 584 bytes long") && e.contains("has 204 bytes"),
        "{e}"
    );
}

#[test]
fn a_two_gigabyte_triangle_count_in_a_tiny_stl_is_refused_at_once() {
    let mut stl = vec![b' '; 80];
    stl.extend_from_slice(&u32::MAX.to_le_bytes());
    stl.extend_from_slice(&[0u8; 50]);
    assert!(err("huge.stl", &stl).contains("declaring 4294967295 triangles"));
}

#[test]
fn garbage_bytes_are_not_a_mesh() {
    let junk: Vec<u8> = (0..300u32).map(|i| (i * 7919 % 251) as u8).collect();
    assert!(err("g.obj", &junk).contains("not text"));
    assert!(err("g.stl", &junk).contains("g.stl"));
    assert!(err("g.ply", &junk).contains("end_header"));
    assert!(err("g.xyz", &junk).contains("unknown mesh format"));
}

#[test]
fn an_obj_face_index_out_of_range_names_the_line() {
    let e = err("f.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    assert!(
        e.contains("line 4") && e.contains("vertex index 9 is out of range"),
        "{e}"
    );
    let e = err("f.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
    assert!(e.contains("line 4") && e.contains("-4"), "{e}");
    let e = err("f.obj", b"v 0 0 0\nf 0 1 2\n");
    assert!(e.contains("index 0 does not exist"), "{e}");
}

#[test]
fn negative_obj_indices_count_back_from_the_last_vertex() {
    let out = ok("n.obj", b"v 0 0 0\nv 50 0 0\nv 0 50 0\nf -3 -2 -1\n");
    assert_eq!(out.report.faces, 1);
}

#[test]
fn nan_and_infinite_coordinates_name_the_line() {
    let e = err("n.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(
        e.contains("line 2") && e.contains("not a finite number"),
        "{e}"
    );
    let e = err("n.obj", b"v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(e.contains("line 2"), "{e}");
}

#[test]
fn a_ply_whose_header_lies_about_its_counts_is_refused() {
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
    let e = err("l.ply", ply);
    assert!(e.contains("declares 100000000 `vertex` elements"), "{e}");
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n";
    assert!(matches!(
        generate("a.ply", ascii, &Settings::default()),
        Err(Error::Mesh(MeshError::Parse { .. }))
    ));
}

#[test]
fn faces_without_area_and_meshes_without_faces_are_explained() {
    assert!(err("p.obj", b"v 0 0 0\nv 1 0 0\nv 2 0 0\n").contains("no faces"));
    let e = err(
        "c.obj",
        b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n",
    );
    assert!(e.contains("no area"), "{e}");
    assert!(err("s.obj", b"v 5 5 5\nv 5 5 5\nv 5 5 5\nf 1 2 3\n").contains("one point"));
}

#[test]
fn a_model_a_kilometre_across_is_a_units_mistake() {
    let e = err("big.obj", b"v 0 0 0\nv 1e12 0 0\nv 0 1e12 0\nf 1 2 3\n");
    assert!(e.contains("--units"), "{e}");
}

#[test]
fn a_face_larger_than_the_sheet_says_by_how_much() {
    let e = err("wide.obj", b"v 0 0 0\nv 600 0 0\nv 0 600 0\nf 1 2 3\n");
    assert!(
        e.contains("larger than the usable sheet") && e.contains("--scale"),
        "{e}"
    );
}

#[test]
fn one_face_gives_one_piece() {
    let out = ok("one.obj", b"v 0 0 0\nv 50 0 0\nv 0 50 0\nf 1 2 3\n");
    assert_eq!((out.report.islands, out.report.seams), (1, 0));
}

#[test]
fn duplicate_faces_are_dropped_with_a_warning() {
    let text = format!("{CUBE}f 1 4 3 2\nf 2 1 4 3\n");
    let out = ok("d.obj", text.as_bytes());
    assert_eq!(out.report.faces, 6);
    assert!(out
        .pattern
        .warnings
        .iter()
        .any(|w| w.code == "duplicate-faces"));
}

#[test]
fn flipped_and_inconsistent_normals_are_turned_outward() {
    // Every face reversed: the whole cube inside out.
    let flipped: String = CUBE
        .lines()
        .map(|l| {
            if let Some(r) = l.strip_prefix("f ") {
                format!("f {}\n", r.split(' ').rev().collect::<Vec<_>>().join(" "))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let out = ok("flip.obj", flipped.as_bytes());
    assert!(out
        .pattern
        .warnings
        .iter()
        .any(|w| w.code == "flipped-normals"));
    // Folds of a convex cube are mountains seen from outside, whatever the file's winding.
    let folds: Vec<f64> = out
        .pattern
        .pieces
        .iter()
        .flat_map(|p| &p.edges)
        .filter_map(|e| e.angle)
        .collect();
    assert!(folds.iter().all(|a| *a > 89.0), "{folds:?}");
    // One face reversed.
    let one = CUBE.replace("f 5 6 7 8", "f 8 7 6 5");
    let out = ok("one.obj", one.as_bytes());
    assert!(out
        .pattern
        .warnings
        .iter()
        .any(|w| w.code == "inconsistent-winding"));
}

#[test]
fn an_open_box_and_a_non_manifold_fan_still_unfold() {
    let open = CUBE.replace("f 5 6 7 8\n", "");
    let out = ok("open.obj", open.as_bytes());
    assert_eq!(out.report.faces, 5);
    // Three faces on one edge.
    let fan = "v 0 0 0\nv 0 0 40\nv 40 0 0\nv 0 40 0\nv -40 -40 0\nf 1 2 3\nf 2 1 4\nf 1 2 5\n";
    let out = ok("fan.obj", fan.as_bytes());
    assert!(
        out.pattern
            .warnings
            .iter()
            .any(|w| w.code == "non-manifold-edges"),
        "{:?}",
        out.pattern.warnings
    );
}

#[test]
fn several_parts_are_each_unfolded_with_a_warning() {
    let two = "v 0 0 0\nv 50 0 0\nv 0 50 0\nv 100 0 0\nv 150 0 0\nv 100 50 0\nf 1 2 3\nf 4 5 6\n";
    let out = ok("two.obj", two.as_bytes());
    assert_eq!(out.report.islands, 2);
    assert!(out
        .pattern
        .warnings
        .iter()
        .any(|w| w.code == "several-components"));
}

#[test]
fn bad_settings_name_the_field() {
    let s = Settings {
        sheet: "banana".into(),
        ..Settings::default()
    };
    let e = generate("c.obj", CUBE.as_bytes(), &s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("setting `sheet`"), "{e}");
    let e = Settings::from_json(r#"{"fit_size": "big"}"#).unwrap_err();
    assert_eq!(e.field, "fit_size");
    let e = Settings::from_json(r#"{"colour": 3}"#).unwrap_err();
    assert_eq!(e.field, "colour");
    let s = Settings {
        cut_edges: vec![[0, 99]],
        ..Settings::default()
    };
    let e = generate("c.obj", CUBE.as_bytes(), &s)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("cut_edges") && e.contains("vertex 99 does not exist"),
        "{e}"
    );
}
