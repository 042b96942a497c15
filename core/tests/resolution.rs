//! Face resolution: simplification to a face budget with a measured deviation, and subdivision.

use foldmold_core::mesh::resolution::{
    closest_on_triangle, deviation, faces_for_facet_size, simplify, subdivide, without_unmakeable,
    TriangleGrid,
};
use foldmold_core::mesh::{import, ImportOptions, Mesh};
use foldmold_core::primitives::{self, Polyhedron};
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};
use glam::DVec3;

fn mesh(p: &Polyhedron) -> Mesh {
    import("m.obj", p.to_obj("m").as_bytes(), &ImportOptions::default())
        .unwrap()
        .0
}

/// Exact distance from a point to a mesh, by looking at every triangle.
fn brute_distance(m: &Mesh, q: DVec3) -> f64 {
    let mut best = f64::INFINITY;
    for f in 0..m.faces.len() {
        let p: Vec<DVec3> = m.corners(f).collect();
        for i in 1..p.len() - 1 {
            best = best.min(closest_on_triangle(q, p[0], p[i], p[i + 1]).distance(q));
        }
    }
    best
}

#[test]
fn the_triangle_grid_finds_the_nearest_triangle() {
    let m = mesh(&primitives::torus(60.0, 20.0, 24, 12));
    let grid = TriangleGrid::new(&m);
    for i in 0..200 {
        let t = i as f64;
        let q = DVec3::new(
            (t * 0.37).sin() * 95.0,
            (t * 0.71).cos() * 95.0,
            (t * 0.13).sin() * 40.0,
        );
        let (a, b) = (grid.distance(q), brute_distance(&m, q));
        assert!((a - b).abs() < 1e-9, "{q}: grid {a}, brute {b}");
    }
}

#[test]
fn a_simplified_sphere_keeps_the_face_budget_and_a_bounding_deviation() {
    let input = mesh(&primitives::uv_sphere(60.0, 64, 32));
    assert_eq!(input.faces.len(), 64 * 32);
    let n = 300;
    let s = simplify(&input, n, &[]);
    assert!(
        s.faces.len() <= n && s.faces.len() > n / 2,
        "{} faces",
        s.faces.len()
    );
    assert!(s
        .faces
        .iter()
        .enumerate()
        .all(|(i, f)| f.source == i && f.verts.len() == 3));
    let dev = deviation(&s, &input);
    // A sphere of radius 60 on 300 triangles of about 19 mm: an even tessellation would stand off about 1 mm;
    // quadric decimation spreads its faces less evenly (measured: 3.1 mm), still within 6 % of the radius.
    assert!(dev > 0.5 && dev < 0.06 * 60.0, "{dev}");
    // Every corner lies on the input (the simplifier keeps a subset of the vertices) ...
    for p in &s.positions {
        assert!(brute_distance(&input, *p) <= dev);
    }
    // ... and so does every point of the simplified faces, within the measured deviation (off-sample points).
    for f in 0..s.faces.len() {
        let p: Vec<DVec3> = s.corners(f).collect();
        for (u, v) in [(0.21, 0.33), (0.47, 0.05), (0.11, 0.8)] {
            let q = p[0] + (p[1] - p[0]) * u + (p[2] - p[0]) * v;
            let d = brute_distance(&input, q);
            assert!(d <= dev * 1.02 + 1e-9, "face {f}: {d} > {dev}");
        }
    }
    // The simplified sphere is watertight: every edge has two faces.
    let mut count = std::collections::BTreeMap::new();
    for f in &s.faces {
        for i in 0..3 {
            let (a, b) = (f.verts[i], f.verts[(i + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    assert!(count.values().all(|&c| c == 2));
}

#[test]
fn the_faces_setting_reaches_the_pattern() {
    let obj = primitives::uv_sphere(60.0, 64, 32).to_obj("sphere");
    let s = Settings {
        faces: Some(400),
        no_compensation: true,
        ..Settings::default()
    };
    let out = generate("sphere.obj", obj.as_bytes(), &s).unwrap();
    let p = &out.pattern;
    assert!(validate::check(p).is_empty(), "{:?}", validate::check(p));
    assert_eq!(p.mesh.simplified_from, Some(2048));
    assert!(p.mesh.faces <= 400 && p.mesh.faces == out.report.faces);
    let dev = p.mesh.deviation.unwrap();
    assert!(dev > 0.0 && dev < 0.06 * 60.0, "{dev}");
    let faces: Vec<usize> = p
        .pieces
        .iter()
        .flat_map(|x| &x.faces)
        .map(|f| f.source)
        .collect();
    let mut sorted = faces.clone();
    sorted.sort_unstable();
    assert_eq!(
        sorted,
        (0..p.mesh.faces).collect::<Vec<_>>(),
        "source indexes the simplified faces"
    );
    // Every xyz corner within the deviation of the input (here: on it, up to the 1e-6 rounding).
    let input = mesh(&primitives::uv_sphere(60.0, 64, 32));
    let grid = TriangleGrid::new(&input);
    for f in p.pieces.iter().flat_map(|x| &x.faces) {
        for q in &f.xyz {
            assert!(grid.distance(DVec3::from(*q)) <= dev + 1e-5);
        }
    }
    // With compensation too, corners lie about offset + deviation out.
    let out = generate(
        "sphere.obj",
        obj.as_bytes(),
        &Settings {
            faces: Some(400),
            ..Settings::default()
        },
    )
    .unwrap();
    assert!(validate::check(&out.pattern).is_empty());
    assert!(validate::check_area(&out.pattern, validate::xyz_area(&out.pattern)).is_none());
}

#[test]
fn facet_size_picks_the_face_count_from_the_area() {
    let input = mesh(&primitives::uv_sphere(60.0, 64, 32));
    let n = faces_for_facet_size(&input, 15.0);
    // Area ≈ 4π·60² ≈ 45 000 mm², an equilateral triangle of 15 mm ≈ 97 mm²: about 460 faces.
    assert!((440..=480).contains(&n), "{n}");
    let obj = primitives::uv_sphere(60.0, 64, 32).to_obj("sphere");
    let out = generate(
        "sphere.obj",
        obj.as_bytes(),
        &Settings {
            facet_size: Some(15.0),
            ..Settings::default()
        },
    )
    .unwrap();
    assert!(out.pattern.mesh.faces <= n);
    assert!(validate::check(&out.pattern).is_empty());
}

#[test]
fn open_borders_are_kept_when_simplifying() {
    // The shared sphere with a hole: the hole's rim stays exactly where it was.
    let mut p = primitives::uv_sphere(60.0, 64, 32);
    p.faces
        .retain(|f| f.iter().any(|&v| p.positions[v][2] < 50.0));
    let input = mesh(&p);
    let border = |m: &Mesh| -> f64 {
        let mut count = std::collections::BTreeMap::new();
        for f in &m.faces {
            let k = f.verts.len();
            for i in 0..k {
                let (a, b) = (f.verts[i], f.verts[(i + 1) % k]);
                *count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        count
            .iter()
            .filter(|(_, &c)| c == 1)
            .map(|((a, b), _)| m.positions[*a as usize].distance(m.positions[*b as usize]))
            .sum()
    };
    let s = simplify(&input, 300, &[]);
    assert!(s.faces.len() < input.faces.len() / 2);
    assert!(
        (border(&s) - border(&input)).abs() < 1e-9,
        "{} vs {}",
        border(&s),
        border(&input)
    );
}

#[test]
fn subdividing_splits_every_face_without_moving_the_surface() {
    let cube = mesh(&primitives::cube(50.0));
    let s = subdivide(&cube, 2);
    assert_eq!(
        s.faces.len(),
        6 * 16,
        "each quad makes four quads per round"
    );
    assert!((s.area() - cube.area()).abs() < 1e-9);
    assert_eq!(deviation(&s, &cube), 0.0);
    let tet = mesh(&primitives::tetrahedron(80.0));
    assert_eq!(subdivide(&tet, 1).faces.len(), 16);
    let obj = primitives::cube(50.0).to_obj("cube");
    let out = generate(
        "cube.obj",
        obj.as_bytes(),
        &Settings {
            subdivide: 1,
            ..Settings::default()
        },
    )
    .unwrap();
    assert_eq!(
        (out.pattern.mesh.faces, out.pattern.mesh.simplified_from),
        (24, Some(6))
    );
    assert_eq!(out.pattern.mesh.deviation, Some(0.0));
    assert!(validate::check(&out.pattern).is_empty());
    // The offset cube is still 51 mm across: the new vertices on flat faces move straight out.
    assert!((out.report.pattern_volume_mm3 - 51f64.powi(3)).abs() < 1e-6);
}

#[test]
fn bad_resolution_settings_name_the_field() {
    for (s, field) in [
        (
            Settings {
                faces: Some(2),
                ..Settings::default()
            },
            "faces",
        ),
        (
            Settings {
                facet_size: Some(-1.0),
                ..Settings::default()
            },
            "facet_size",
        ),
        (
            Settings {
                faces: Some(100),
                facet_size: Some(5.0),
                ..Settings::default()
            },
            "facet_size",
        ),
        (
            Settings {
                subdivide: 9,
                ..Settings::default()
            },
            "subdivide",
        ),
        (
            Settings {
                subdivide: 1,
                faces: Some(100),
                ..Settings::default()
            },
            "subdivide",
        ),
        (
            Settings {
                wax_coat: Some(-0.1),
                ..Settings::default()
            },
            "wax_coat",
        ),
    ] {
        assert_eq!(s.validate().unwrap_err().field, field);
    }
}

#[test]
fn fins_folded_flat_and_separate_parts_smaller_than_a_size_are_left_out_and_the_faces_numbered_afresh(
) {
    // A 1 mm tetrahedron first in the file, then a 20 mm cube.
    let mut obj = String::from(
        "v 50 50 50\nv 51 50 50\nv 50 51 50\nv 50 50 51\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    );
    for (x, y, z) in [
        (0, 0, 0),
        (20, 0, 0),
        (20, 20, 0),
        (0, 20, 0),
        (0, 0, 20),
        (20, 0, 20),
        (20, 20, 20),
        (0, 20, 20),
    ] {
        obj.push_str(&format!("v {x} {y} {z}\n"));
    }
    for f in [
        "5 7 6", "5 8 7", "9 10 11", "9 11 12", "5 6 10", "5 10 9", "6 7 11", "6 11 10", "7 8 12",
        "7 12 11", "8 5 9", "8 9 12",
    ] {
        obj.push_str(&format!("f {f}\n"));
    }
    let m = import("two.obj", obj.as_bytes(), &ImportOptions::default())
        .unwrap()
        .0;
    assert_eq!(m.faces.len(), 16);
    let (kept, left) = without_unmakeable(&m, 3.0).expect("the tetrahedron is left out");
    assert_eq!(left.small_parts, 1);
    assert_eq!(left.flat_faces, 0);
    assert!((left.largest - 1.0).abs() < 1e-9, "{}", left.largest);
    assert_eq!(kept.faces.len(), 12);
    assert_eq!(kept.positions.len(), 8);
    assert!(kept.faces.iter().enumerate().all(|(i, f)| f.source == i));
    assert!(kept.positions.iter().all(|p| p.max_element() <= 20.0));
    // The cube's area is all that is left.
    assert!((kept.area() - 2400.0).abs() < 1e-6, "{}", kept.area());
    // Nothing that small, or everything that small: nothing is left out.
    assert!(without_unmakeable(&m, 0.5).is_none());
    assert!(without_unmakeable(&m, 100.0).is_none());

    // A fin on one of the cube's edges, as simplifying a thin ridge leaves it: two triangles back to back on
    // the edge and a corner 2 mm out. It goes, and the cube stays whole.
    let mut finned = kept.clone();
    let (a, b) = (finned.faces[0].verts[0], finned.faces[0].verts[1]);
    let tip = finned.positions.len() as u32;
    let out =
        (finned.positions[a as usize] + finned.positions[b as usize]) * 0.5 + glam::DVec3::Z * -2.0;
    finned.positions.push(out);
    for verts in [vec![a, b, tip], vec![b, a, tip]] {
        let next = finned.faces.len();
        finned.faces.push(foldmold_core::mesh::MeshFace {
            verts,
            source: next,
            ..finned.faces[0].clone()
        });
    }
    let (unfinned, left) = without_unmakeable(&finned, 3.0).expect("the fin is left out");
    assert_eq!(left.flat_faces, 2);
    assert_eq!(left.small_parts, 0);
    assert_eq!(unfinned.faces.len(), 12);
    assert_eq!(unfinned.positions.len(), 8);
    assert!(
        (unfinned.area() - 2400.0).abs() < 1e-6,
        "{}",
        unfinned.area()
    );
    // Back to back over more than 5 % of the area, it is a thin plate brought together, not a sliver: it stays.
    finned.positions[tip as usize] += glam::DVec3::Z * -98.0;
    assert!(without_unmakeable(&finned, 3.0).is_none());
}
