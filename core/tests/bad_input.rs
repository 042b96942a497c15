//! Broken and odd meshes give clear errors or valid patterns, never a panic, an endless run or unbounded memory.
//!
//! One test per kind of bad input of the list in issue 9. A "clear error" test asserts what the message says; a
//! "valid pattern" test asserts `validate::check` finds nothing wrong. Inputs that declare huge counts are
//! tiny files: the tests assert the error that is given from the header alone, before anything is allocated
//! for the declared count.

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

fn warned(out: &foldmold_core::Generated, code: &str) -> bool {
    out.pattern.warnings.iter().any(|w| w.code == code)
}

const CUBE: &str =
    "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";

/// A binary STL: an 80-byte header, a declared count, and the triangles given.
fn binary_stl(header: &[u8; 80], declared: u32, triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut stl = header.to_vec();
    stl.extend_from_slice(&declared.to_le_bytes());
    for t in triangles {
        stl.extend_from_slice(&[0u8; 12]); // normal
        for p in t {
            for c in p {
                stl.extend_from_slice(&c.to_le_bytes());
            }
        }
        stl.extend_from_slice(&[0u8; 2]);
    }
    stl
}

/// A binary little-endian PLY of float vertices and `uchar`/`int` faces.
fn binary_ply(vertices: &[[f32; 3]], faces: &[&[i32]]) -> Vec<u8> {
    let mut ply = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        vertices.len(),
        faces.len()
    )
    .into_bytes();
    for v in vertices {
        for c in v {
            ply.extend_from_slice(&c.to_le_bytes());
        }
    }
    for f in faces {
        ply.push(f.len() as u8);
        for i in *f {
            ply.extend_from_slice(&i.to_le_bytes());
        }
    }
    ply
}

#[test]
fn an_empty_file_says_it_is_empty() {
    assert!(err("a.obj", b"").contains("a.obj: the file is empty"));
    assert!(err("a.stl", b"").contains("a.stl: the file is empty"));
    assert!(err("a.ply", b"").contains("a.ply: the file is empty"));
}

#[test]
fn a_mesh_with_zero_faces_says_it_has_no_faces() {
    let e = err("p.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n");
    assert!(e.contains("the file has no faces"), "{e}");
    let e = err("c.obj", b"# only a comment\n\n");
    assert!(e.contains("no faces"), "{e}");
    let e = err("z.stl", &binary_stl(&[b' '; 80], 0, &[]));
    assert!(e.contains("z.stl: the file has no faces"), "{e}");
    let e = err("z.ply", &binary_ply(&[[0., 0., 0.], [1., 0., 0.]], &[]));
    assert!(e.contains("z.ply: the file has no faces"), "{e}");
}

#[test]
fn one_face_gives_one_valid_piece() {
    let out = ok("one.obj", b"v 0 0 0\nv 50 0 0\nv 0 50 0\nf 1 2 3\n");
    assert_eq!((out.report.islands, out.report.seams), (1, 0));
    let stl = binary_stl(
        &[b' '; 80],
        1,
        &[[[0., 0., 0.], [50., 0., 0.], [0., 50., 0.]]],
    );
    assert_eq!(ok("one.stl", &stl).report.islands, 1);
}

#[test]
fn nan_and_infinite_coordinates_name_the_line() {
    let e = err("n.obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
    assert!(
        e.contains("line 2") && e.contains("\"nan\" is not a finite number"),
        "{e}"
    );
    let e = err("n.obj", b"v 0 0 0\nv 0 -inf 0\nv 0 1 0\nf 1 2 3\n");
    assert!(
        e.contains("line 2") && e.contains("\"-inf\" is not a finite number"),
        "{e}"
    );
}

#[test]
fn nan_and_infinite_coordinates_in_binary_files_name_the_vertex() {
    let tri = [[0., 0., 0.], [f32::NAN, 0., 0.], [0., 50., 0.]];
    let e = err("n.stl", &binary_stl(&[b' '; 80], 1, &[tri]));
    assert!(
        e.contains("vertex 2 has a coordinate that is not a finite number"),
        "{e}"
    );
    let ply = binary_ply(
        &[[0., 0., 0.], [50., 0., 0.], [0., f32::INFINITY, 0.]],
        &[&[0, 1, 2]],
    );
    let e = err("n.ply", &ply);
    assert!(
        e.contains("vertex 3 has a coordinate that is not a finite number"),
        "{e}"
    );
}

#[test]
fn coordinates_of_1e12_are_called_a_units_mistake() {
    let e = err("big.obj", b"v 0 0 0\nv 1e12 0 0\nv 0 1e12 0\nf 1 2 3\n");
    assert!(
        e.contains("more than a kilometre") && e.contains("--units"),
        "{e}"
    );
    // So large that the extent itself overflows: still a units mistake, not "one point".
    let e = err(
        "huge.obj",
        b"v -1e308 0 0\nv 1e308 0 0\nv 0 1e308 0\nf 1 2 3\n",
    );
    assert!(e.contains("too large") && e.contains("--units"), "{e}");
}

#[test]
fn a_small_model_1e12_and_1e15_mm_from_the_origin_unfolds_into_a_valid_pattern() {
    // Welding once overflowed its grid cell numbers here (they counted from the origin).
    for offset in [1e12, 1e15] {
        let far: String = CUBE
            .lines()
            .map(|l| match l.strip_prefix("v ") {
                Some(r) => {
                    let c: Vec<f64> = r.split(' ').map(|w| w.parse().unwrap()).collect();
                    format!("v {} {} {}\n", c[0] + offset, c[1], c[2])
                }
                None => format!("{l}\n"),
            })
            .collect();
        let out = ok("far.obj", far.as_bytes());
        assert_eq!(out.report.faces, 6, "{offset}");
        assert_eq!(out.report.islands, 1, "{offset}");
    }
}

#[test]
fn all_points_on_one_line_is_a_surface_without_area() {
    let e = err(
        "c.obj",
        b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n",
    );
    assert!(
        e.contains("all 2 faces have no area") && e.contains("collinear"),
        "{e}"
    );
    let line = [[0., 0., 0.], [10., 10., 10.], [20., 20., 20.]];
    let e = err("c.stl", &binary_stl(&[b' '; 80], 1, &[line]));
    assert!(e.contains("no area"), "{e}");
}

#[test]
fn all_points_at_one_point_is_no_surface() {
    let e = err("s.obj", b"v 5 5 5\nv 5 5 5\nv 5 5 5\nf 1 2 3\n");
    assert!(e.contains("all vertices are at one point"), "{e}");
}

#[test]
fn duplicate_faces_are_dropped_with_a_warning() {
    let text = format!("{CUBE}f 1 4 3 2\nf 2 1 4 3\nf 5 6 7 8\n");
    let out = ok("d.obj", text.as_bytes());
    assert_eq!(out.report.faces, 6);
    let w = out
        .pattern
        .warnings
        .iter()
        .find(|w| w.code == "duplicate-faces")
        .expect("a duplicate-faces warning");
    assert!(w.message.contains("3 duplicate face(s)"), "{}", w.message);
}

#[test]
fn a_non_manifold_fan_unfolds_with_a_warning() {
    // Three faces on one edge.
    let fan = "v 0 0 0\nv 0 0 40\nv 40 0 0\nv 0 40 0\nv -40 -40 0\nf 1 2 3\nf 2 1 4\nf 1 2 5\n";
    let out = ok("fan.obj", fan.as_bytes());
    assert!(
        warned(&out, "non-manifold-edges"),
        "{:?}",
        out.pattern.warnings
    );
    assert_eq!(out.report.faces, 3);
    // Six faces around one edge.
    let mut wide = String::from("v 0 0 0\nv 0 0 40\n");
    for k in 0..6 {
        let a = f64::from(k) * std::f64::consts::PI / 3.0;
        wide.push_str(&format!("v {} {} 20\n", 40.0 * a.cos(), 40.0 * a.sin()));
    }
    for k in 0..6 {
        wide.push_str(&format!("f 1 2 {}\n", k + 3));
    }
    let out = ok("wide.obj", wide.as_bytes());
    assert!(warned(&out, "non-manifold-edges"));
    assert_eq!(out.report.faces, 6);
}

#[test]
fn an_open_box_unfolds_into_a_valid_pattern() {
    let open = CUBE.replace("f 5 6 7 8\n", "");
    let out = ok("open.obj", open.as_bytes());
    assert_eq!(out.report.faces, 5);
    // Only two faces left, at right angles.
    let two = "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40 0 40\nf 1 4 3 2\nf 1 2 6 5\n";
    let out = ok("two.obj", two.as_bytes());
    assert_eq!((out.report.faces, out.report.islands), (2, 1));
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
    assert!(warned(&out, "flipped-normals"));
    // Folds of a convex cube are mountains seen from outside, whatever the file's winding.
    let folds: Vec<f64> = out
        .pattern
        .pieces
        .iter()
        .flat_map(|p| &p.edges)
        .filter_map(|e| e.angle)
        .collect();
    assert!(
        !folds.is_empty() && folds.iter().all(|a| *a > 89.0),
        "{folds:?}"
    );
    // One face reversed.
    let one = CUBE.replace("f 5 6 7 8", "f 8 7 6 5");
    let out = ok("one.obj", one.as_bytes());
    assert!(warned(&out, "inconsistent-winding"));
}

#[test]
fn a_two_gigabyte_triangle_count_in_a_tiny_stl_is_refused_from_the_header() {
    // The error comes from comparing the declared count with the file's length, before any triangle is read
    // or any space is reserved for them.
    let mut tri = [[0.0f32; 3]; 3];
    tri[1][0] = 1.0;
    tri[2][1] = 1.0;
    let stl = binary_stl(&[b' '; 80], u32::MAX, &[tri]);
    let e = err("huge.stl", &stl);
    assert!(
        e.contains("declaring 4294967295 triangles must be 214748364834 bytes long")
            && e.contains("has 134 bytes"),
        "{e}"
    );
    // The same with a header that starts like ASCII STL and a count whose bytes are valid text.
    let mut header = [b' '; 80];
    header[..11].copy_from_slice(b"solid trick");
    let stl = binary_stl(&header, 0x7f7f_7f7f, &[tri]);
    let e = err("trick.stl", &stl);
    assert!(e.contains("trick.stl"), "{e}");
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
fn a_ply_whose_header_lies_about_its_counts_is_refused() {
    // A hundred million vertices declared, four bytes given: refused from the header.
    let ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 100000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0";
    let e = err("l.ply", ply);
    assert!(
        e.contains("declares 100000000 `vertex` elements, which need at least 1200000000 bytes")
            && e.contains("the header lies"),
        "{e}"
    );
    // A count beyond 64 bits.
    let ply = b"ply\nformat ascii 1.0\nelement vertex 99999999999999999999999\nproperty float x\nend_header\n0\n";
    let e = err("n.ply", ply);
    assert!(
        e.contains("element count") && e.contains("is not a number"),
        "{e}"
    );
    // One face declared, none given.
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n";
    assert!(matches!(
        generate("a.ply", ascii, &Settings::default()),
        Err(Error::Mesh(MeshError::Parse { .. }))
    ));
}

#[test]
fn a_ply_face_list_longer_than_the_file_is_refused() {
    // The face's list says 2^31 - 1 corners in a file of a few dozen bytes.
    let mut ply = binary_ply(&[[0., 0., 0.], [50., 0., 0.], [0., 50., 0.]], &[]);
    let text = String::from_utf8_lossy(&ply).replace(
        "element face 0\nproperty list uchar int",
        "element face 1\nproperty list int int",
    );
    let header_end = text.find("end_header\n").unwrap() + "end_header\n".len();
    ply = text.as_bytes()[..header_end].to_vec();
    for v in [[0f32, 0., 0.], [50., 0., 0.], [0., 50., 0.]] {
        for c in v {
            ply.extend_from_slice(&c.to_le_bytes());
        }
    }
    ply.extend_from_slice(&i32::MAX.to_le_bytes());
    ply.extend_from_slice(&0i32.to_le_bytes());
    let e = err("list.ply", &ply);
    assert!(
        e.contains("list.ply") && e.contains("not a valid PLY file"),
        "{e}"
    );
}

#[test]
fn ply_face_indices_out_of_range_name_the_face() {
    let ply = binary_ply(
        &[[0., 0., 0.], [50., 0., 0.], [0., 50., 0.]],
        &[&[0, 1, 2], &[0, 2, 7]],
    );
    let e = err("r.ply", &ply);
    assert!(
        e.contains("face 1 uses vertex 7, but the file has 3 vertices"),
        "{e}"
    );
    let ply = binary_ply(
        &[[0., 0., 0.], [50., 0., 0.], [0., 50., 0.]],
        &[&[0, -1, 2]],
    );
    assert!(err("m.ply", &ply).contains("face 0 uses vertex -1"));
}

#[test]
fn an_obj_face_index_out_of_range_names_the_line() {
    let e = err("f.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    assert!(
        e.contains("line 4") && e.contains("vertex index 9 is out of range"),
        "{e}"
    );
    let e = err("f.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
    assert!(
        e.contains("line 4") && e.contains("vertex index -4 is out of range"),
        "{e}"
    );
    let e = err("f.obj", b"v 0 0 0\nf 0 1 2\n");
    assert!(e.contains("index 0 does not exist"), "{e}");
    // Beyond 64 bits either way.
    let e = err(
        "f.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n",
    );
    assert!(
        e.contains("line 4") && e.contains("\"99999999999999999999\" is not a vertex index"),
        "{e}"
    );
    let e = err(
        "f.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775808\n",
    );
    assert!(e.contains("line 4") && e.contains("out of range"), "{e}");
    // A face that refers to a vertex defined after it.
    let e = err("f.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n");
    assert!(
        e.contains("line 3") && e.contains("only 2 vertices are defined before this line"),
        "{e}"
    );
}

#[test]
fn negative_obj_indices_count_back_from_the_last_vertex() {
    let out = ok("n.obj", b"v 0 0 0\nv 50 0 0\nv 0 50 0\nf -3 -2 -1\n");
    assert_eq!(out.report.faces, 1);
    let mixed = ok("m.obj", b"v 0 0 0\nv 50 0 0\nv 0 50 0\nf 1 -2 3\n");
    assert_eq!(mixed.report.faces, 1);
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
fn a_hundred_thousand_group_names_import_in_one_pass() {
    // Each group name is looked up once; a list search per name would take minutes on this file.
    let mut obj = String::from(CUBE);
    for g in 0..100_000 {
        obj.push_str(&format!("g part{g}\nusemtl m{g}\n"));
    }
    let (mesh, _) = foldmold_core::mesh::import("g.obj", obj.as_bytes(), &Default::default())
        .expect("a cube with many empty groups");
    assert_eq!(mesh.faces.len(), 6);
    assert_eq!(mesh.groups.len(), 100_001);
    assert_eq!(mesh.groups[100_000], "part99999");
    assert_eq!(mesh.materials.len(), 100_001);
}

#[test]
fn a_face_larger_than_the_sheet_says_how_large_and_the_fit_size_that_works() {
    // A 600 mm right triangle on the default Cameo 12 × 12 in sheet: 304.8 mm less 5 mm margins each side and
    // 14 mm for tabs and spacing leaves 280.8 mm for a piece. It fits at 280.8 / 600 of its size; less 3 % and
    // rounded down to ten millimetres, a fit size of 270 mm.
    let wide = b"v 0 0 0\nv 600 0 0\nv 0 600 0\nf 1 2 3\n";
    let e = err("wide.obj", wide);
    assert_eq!(
        e,
        "the model is too large for the sheet: it is 600 × 600 × 0 mm, and one of its faces alone (face 1 of the \
         file) is 600 × 600 mm, more than the 281 × 281 mm a piece can take on this sheet (the sheet less its \
         margins and room for glue tabs). Scale the model down to a fit size of at most 270 mm (--fit-size), or \
         use a larger sheet (--sheet)"
    );
    assert!(!e.contains("face 0"), "{e}");
    // The fit size it names works.
    let fitted = Settings {
        fit_size: Some(270.0),
        ..Settings::default()
    };
    let out = generate("wide.obj", wide, &fitted).expect("the suggested fit size fits");
    assert_eq!(out.report.sheets, 1);
    // So does a larger sheet than the face: an 800 mm square one.
    let large = Settings {
        sheet: "800x800".into(),
        ..Settings::default()
    };
    generate("wide.obj", wide, &large).expect("a larger sheet fits");
}

#[test]
fn several_parts_are_each_unfolded_with_a_warning() {
    let two = "v 0 0 0\nv 50 0 0\nv 0 50 0\nv 100 0 0\nv 150 0 0\nv 100 50 0\nf 1 2 3\nf 4 5 6\n";
    let out = ok("two.obj", two.as_bytes());
    assert_eq!(out.report.islands, 2);
    assert!(warned(&out, "several-components"));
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

#[test]
fn huge_numbers_in_settings_are_refused_naming_the_field() {
    for (json, field) in [
        (r#"{"scale": 1e300}"#, "scale"),
        (r#"{"fit_size": 1e20}"#, "fit_size"),
        (r#"{"margin": 1e9}"#, "margin"),
        (r#"{"subdivide": 4294967295}"#, "subdivide"),
        (r#"{"faces": 18446744073709551615}"#, "faces"),
        (r#"{"joint_every": 18446744073709551615}"#, "joint_every"),
        (r#"{"score_density": 1000000}"#, "score_density"),
        (r#"{"ribs": [4000000000, 0, 0]}"#, "ribs"),
        (r#"{"sheet": "1e9x1e9"}"#, "sheet"),
        (r#"{"subdivide": 1e400}"#, "subdivide"),
        (r#"{"faces": 99999999999999999999999}"#, "faces"),
    ] {
        let e = Settings::from_json(json).unwrap_err();
        assert_eq!(e.field, field, "{json}: {e}");
        assert!(!e.message.is_empty());
    }
}

#[test]
fn an_unknown_settings_key_holding_backticks_is_named_whole() {
    // Found by fuzz/settings_json: the field was cut at the key's first backtick (here: empty).
    let e = Settings::from_json(
        r#"{"fit_size": 150150, "sheet": "d", "open_faces": "top", "`heet": "d", "open_faces": "top"}"#,
    )
    .unwrap_err();
    assert_eq!(e.field, "`heet", "{e}");
    let e = Settings::from_json(r#"{"a`b`c": 1}"#).unwrap_err();
    assert_eq!(e.field, "a`b`c", "{e}");
    let e = Settings::from_json(r#"{"": 1}"#).unwrap_err();
    assert_eq!(e.field, "settings", "{e}");
    assert!(e.message.contains("unknown field ``"), "{e}");
}

/// A one-square pattern document whose second piece's outline (and faces) sit at `far` mm, over `pages` pages.
fn far_pattern(far: f64, pages: u64) -> String {
    let square = |x: f64| {
        format!(
            "[[{x}, 20.0], [{}, 20.0], [{}, 60.0], [{x}, 60.0]]",
            x + 40.0,
            x + 40.0
        )
    };
    let face = |x: f64| {
        format!(
            r#"{{"source": 0, "uv": {}, "xyz": [[0,0,0],[40,0,0],[40,40,0],[0,40,0]]}}"#,
            square(x)
        )
    };
    format!(
        r#"{{"schema": "foldmold.pattern/1", "units": "mm",
        "mesh": {{"file": "far", "vertices": 0, "faces": 0, "scale": 1.0, "offset": 0.0}},
        "sheet": {{"name": "cameo-12x12", "width": 304.8, "height": 304.8, "margin": 5.0}},
        "material": {{"name": "chipboard", "thickness": 0.6}}, "pages": {pages},
        "pieces": [
          {{"id": "P0", "kind": "island", "page": 0, "outline": {}, "holes": [], "faces": [{}]}},
          {{"id": "P1", "kind": "island", "page": 0, "outline": {}, "holes": [], "faces": [{}]}}],
        "paths": [{{"page": 0, "kind": "cut", "piece": "P0", "closed": true, "points": {}}}],
        "warnings": []}}"#,
        square(20.0),
        face(20.0),
        square(far),
        face(far),
        square(20.0)
    )
}

#[test]
fn a_pattern_with_a_piece_4e21_mm_away_is_checked_without_visiting_every_grid_cell() {
    // Found by fuzz/pattern_json: the crossing test walked every 5 mm cell of the piece's box (~10^21 cells).
    let p = foldmold_core::pattern::Pattern::from_json(&far_pattern(4.1e21, 1)).unwrap();
    let problems = validate::check(&p);
    assert!(
        problems
            .iter()
            .any(|m| m == "piece P1 leaves the sheet less its margin"),
        "{problems:?}"
    );
    assert!(
        problems
            .iter()
            .any(|m| m == "piece P1: no closed cut path follows its outline"),
        "{problems:?}"
    );
    // The piece near the sheet is still checked in full.
    assert!(
        !problems.iter().any(|m| m.contains("piece P0")),
        "{problems:?}"
    );
}

#[test]
fn a_pattern_declaring_usize_max_pages_is_checked_page_by_used_page() {
    let p = foldmold_core::pattern::Pattern::from_json(&far_pattern(100.0, u64::MAX)).unwrap();
    assert_eq!(p.pages, usize::MAX);
    let problems = validate::check(&p);
    assert!(
        problems
            .iter()
            .any(|m| m == "piece P1: no closed cut path follows its outline"),
        "{problems:?}"
    );
    // P0 at 20..60 and P1 at 100..140 on one page: apart, so no overlap or crossing is reported.
    assert!(
        !problems
            .iter()
            .any(|m| m.contains("overlap") || m.contains("cross")),
        "{problems:?}"
    );
}

#[test]
fn fuzzed_mesh_with_an_open_top_gives_ribs_whose_outlines_do_not_cross() {
    // fuzz/findings/unfold/crash-05fe81a1…: a cube whose top corner is pulled out, with degenerate faces.
    let obj =
        "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 44 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
               f 1 4 3 2\nf 5 6 1 1\nf 8 2 6\nf 2 2 3\nf 6 2 3\nf 8 7 2 4\n";
    let settings = Settings {
        open_faces: foldmold_core::settings::OpenFaces::Top,
        ..Settings::default()
    };
    let out = generate("rib.obj", obj.as_bytes(), &settings).expect("a pattern");
    let problems = validate::check(&out.pattern);
    assert!(problems.is_empty(), "{problems:?}");
}
