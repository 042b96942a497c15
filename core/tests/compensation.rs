//! Cavity compensation: the surface moves outward by half the paper plus the wax, faces stay planar.

use foldmold_core::mesh::compensate::{compensate, volume};
use foldmold_core::mesh::{import, newell, ImportOptions, Mesh};
use foldmold_core::primitives::{self, Polyhedron};
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};
use glam::DVec3;

fn mesh(p: &Polyhedron) -> Mesh {
    import("m.obj", p.to_obj("m").as_bytes(), &ImportOptions::default())
        .unwrap()
        .0
}

/// The largest distance of a face's corners from its own plane, mm.
fn non_planarity(m: &Mesh) -> f64 {
    (0..m.faces.len())
        .map(|f| {
            let pts: Vec<DVec3> = m.corners(f).collect();
            let n = newell(&pts).normalize();
            let c = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
            pts.iter()
                .map(|p| (*p - c).dot(n).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_cube_of_side_50_offset_by_d_has_side_50_plus_2d_and_flat_faces() {
    let cube = mesh(&primitives::cube(50.0));
    for d in [0.25, 0.5, 1.05] {
        let (out, report) = compensate(&cube, &vec![d; cube.faces.len()]);
        let (lo, hi) = out.bounds();
        let side = hi - lo;
        for s in side.to_array() {
            assert!((s - (50.0 + 2.0 * d)).abs() < 1e-9, "d {d}: side {side}");
        }
        assert_eq!(
            out.faces.len(),
            6,
            "three planes meet at every corner: no split"
        );
        assert!(non_planarity(&out) < 1e-9);
        assert!((report.model_volume - 125_000.0).abs() < 1e-6);
        assert!((report.cavity_volume - (50.0 + 2.0 * d).powi(3)).abs() < 1e-6);
        assert_eq!(report.fallbacks, 0);
    }
}

#[test]
fn a_cylinder_keeps_its_height_ratio_and_its_faces_move_by_exactly_d() {
    let n = 64;
    let cyl = mesh(&primitives::cylinder(40.0, 100.0, n));
    let d = 0.5;
    let (out, _) = compensate(&cyl, &vec![d; cyl.faces.len()]);
    // Every face plane moved out by d: the distance between matching face planes is d.
    for f in 0..cyl.faces.len() {
        let (n0, n1) = (cyl.normal(f), out.normal(f));
        assert!(n0.dot(n1) > 1.0 - 1e-12, "face {f} keeps its direction");
        let p0 = cyl.corners(f).next().unwrap();
        for q in out.corners(f) {
            assert!(((q - p0).dot(n0) - d).abs() < 1e-9, "face {f}");
        }
    }
    let (lo, hi) = out.bounds();
    let (lo0, hi0) = cyl.bounds();
    assert!(((hi.z - lo.z) - (hi0.z - lo0.z) - 2.0 * d).abs() < 1e-9);
    // A side vertex moves radially by d / cos(π/n): the flat sides' apothem grows by d.
    let r0 = hi0.x;
    let expect = r0 + d / (std::f64::consts::PI / n as f64).cos();
    assert!((hi.x - expect).abs() < 1e-9, "{} vs {expect}", hi.x);
}

#[test]
fn a_sphere_of_quads_stays_planar_by_splitting_what_bends() {
    let s = mesh(&primitives::uv_sphere(60.0, 32, 16));
    let d = 0.5;
    let (out, report) = compensate(&s, &vec![d; s.faces.len()]);
    assert!(non_planarity(&out) <= foldmold_core::mesh::compensate::PLANAR_MM + 1e-12);
    assert_eq!(out.faces.len(), s.faces.len() + report.split_faces);
    // The surface grows by about d all round: volume ≈ model + area × d.
    let grown = report.model_volume + s.area() * d;
    assert!(
        (report.cavity_volume - grown).abs() < 0.01 * grown,
        "{} vs {grown}",
        report.cavity_volume
    );
}

#[test]
fn the_report_shows_compensation_restoring_the_cavity() {
    let obj = primitives::cube(50.0).to_obj("cube");
    let on = generate("cube.obj", obj.as_bytes(), &Settings::default()).unwrap();
    // chipboard: 0.3 mm half thickness + 0.2 mm wax.
    let r = &on.report;
    assert_eq!(r.offset_mm, 0.5);
    assert_eq!(on.pattern.mesh.offset, 0.5);
    assert!((r.model_volume_mm3 - 125_000.0).abs() < 1e-6);
    assert!((r.pattern_volume_mm3 - 51f64.powi(3)).abs() < 1e-6);
    assert!((r.cavity_volume_mm3 - 125_000.0).abs() < 1e-6);
    // The pattern's corners are the compensated cube's: 51 mm apart.
    let xs: Vec<f64> = on.pattern.pieces[0]
        .faces
        .iter()
        .flat_map(|f| &f.xyz)
        .map(|q| q[0])
        .collect();
    let span =
        xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!((span - 51.0).abs() < 1e-5, "{span}");
    assert!(validate::check(&on.pattern).is_empty());
    assert!(validate::check_area(&on.pattern, 6.0 * 51.0 * 51.0).is_none());

    let off = generate(
        "cube.obj",
        obj.as_bytes(),
        &Settings {
            no_compensation: true,
            ..Settings::default()
        },
    )
    .unwrap();
    let r = &off.report;
    assert_eq!((r.offset_mm, off.pattern.mesh.offset), (0.0, 0.0));
    // Uncompensated, the cast loses 0.5 mm on every side: 49³ of 50³, 5.9 % less.
    assert!((r.cavity_volume_mm3 - 49f64.powi(3)).abs() < 1e-6);
    assert!(validate::check_area(&off.pattern, 6.0 * 2500.0).is_none());
}

#[test]
fn an_open_cup_is_measured_with_a_lid_and_compensated_outward() {
    // A cylinder without its top cap: the opening is closed by a flat lid for the volume.
    let mut p = primitives::cylinder(30.0, 60.0, 48);
    let top = p
        .faces
        .iter()
        .position(|f| f.len() == 48 && f.iter().all(|&v| p.positions[v][2] > 59.0))
        .unwrap();
    p.faces.remove(top);
    let m = mesh(&p);
    let closed = mesh(&primitives::cylinder(30.0, 60.0, 48));
    assert!((volume(&m) - volume(&closed)).abs() < 1e-6 * volume(&closed));
    let d = 0.35;
    let (out, report) = compensate(&m, &vec![d; m.faces.len()]);
    // The rim does not rise (no face above it), the floor drops by d, the wall moves out.
    let (lo, hi) = out.bounds();
    assert!((hi.z - 60.0).abs() < 1e-9 && (lo.z + d).abs() < 1e-9);
    assert!(report.cavity_volume > report.model_volume);
}

#[test]
fn an_offset_larger_than_a_concave_detail_is_reduced_there_and_reported() {
    // A pot whose hole is 0.2 mm across at the bottom: the full offset would make the inner wall cross the axis.
    let pot = primitives::vessel(5.0, 5.0, 20.0, 4.8, 8, 0.0);
    let m = mesh(&pot);
    let (out, report) = compensate(&m, &vec![0.5; pot.faces.len()]);
    assert!(report.flipped > 0, "the full offset turns faces over");
    assert!(report.reduced_faces > 0 && report.reduced_faces < m.faces.len());
    assert!(
        report.max_shortfall > 0.0 && report.max_shortfall <= 0.5 + 1e-9,
        "{report:?}"
    );
    assert!(report.reduced_share > 0.0 && report.reduced_share < 1.0);
    // No face of the result is turned over, and the outer wall still got its full offset.
    for f in 0..m.faces.len() {
        let before = m.normal(f);
        let pts: Vec<DVec3> = m.faces[f]
            .verts
            .iter()
            .map(|&v| out.positions[v as usize])
            .collect();
        assert!(newell(&pts).dot(before) > 0.0, "face {f} turned over");
    }
    let (lo, hi) = out.bounds();
    assert!(
        (hi.x - 5.5).abs() < 0.05 && (lo.z + 0.5).abs() < 1e-6,
        "{lo} {hi}"
    );
    assert!(report.cavity_volume > report.model_volume);

    // By default the job goes through, saying what was reduced; the pattern is valid.
    let out = generate(
        "pot.obj",
        pot.to_obj("pot").as_bytes(),
        &Settings::default(),
    )
    .unwrap();
    let w = out
        .pattern
        .warnings
        .iter()
        .find(|w| w.code == "compensation-reduced")
        .expect("a compensation-reduced warning");
    assert!(w.message.contains("offset less"), "{}", w.message);
    assert!(out.pattern.mesh.offset > 0.0);
    assert!(out.report.offset_shortfall_mm > 0.0);
    // Asked for the exact offset, it is refused with advice.
    let e = generate(
        "pot.obj",
        pot.to_obj("pot").as_bytes(),
        &Settings {
            exact_offset: true,
            ..Settings::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("cannot be offset by the full") && e.contains("exact_offset"),
        "{e}"
    );
}

/// A box `x × y × z` mm as OBJ text, faces outward.
fn box_obj(x: f64, y: f64, z: f64) -> String {
    let v = [
        (0.0, 0.0, 0.0),
        (x, 0.0, 0.0),
        (x, y, 0.0),
        (0.0, y, 0.0),
        (0.0, 0.0, z),
        (x, 0.0, z),
        (x, y, z),
        (0.0, y, z),
    ];
    let f = [
        [1, 4, 3, 2],
        [5, 6, 7, 8],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 4, 8, 7],
        [4, 1, 5, 8],
    ];
    let mut s = String::new();
    for (a, b, c) in v {
        s += &format!("v {a} {b} {c}\n");
    }
    for q in f {
        s += &format!("f {} {} {} {}\n", q[0], q[1], q[2], q[3]);
    }
    s
}

#[test]
fn compensation_never_makes_a_pattern_too_large_that_fits_without_it() {
    // A4's usable sheet leaves 186 mm for a face: 185.5 mm fits, 186.5 mm (with 0.5 mm of offset each side)
    // does not. The pattern is made without the offset and says so; the exact offset is refused.
    let obj = box_obj(185.5, 185.5, 20.0);
    let a4 = Settings {
        sheet: "a4".into(),
        ribs: [0, 0, 0],
        ..Settings::default()
    };
    let g = generate("wide.obj", obj.as_bytes(), &a4).unwrap();
    assert_eq!(g.report.offset_mm, 0.0);
    let dropped: Vec<_> = g
        .pattern
        .warnings
        .iter()
        .filter(|w| w.code == "compensation-dropped")
        .collect();
    assert_eq!(dropped.len(), 1, "{:?}", g.pattern.warnings);
    assert!(
        dropped[0].message.contains("0.50 mm"),
        "{}",
        dropped[0].message
    );
    assert!(validate::check(&g.pattern).is_empty());
    let exact = Settings {
        exact_offset: true,
        ..a4.clone()
    };
    let e = generate("wide.obj", obj.as_bytes(), &exact).unwrap_err();
    assert!(
        e.to_string()
            .contains("the model is too large for the sheet"),
        "{e}"
    );
    // A box that fits with the offset keeps it.
    let small = box_obj(150.0, 150.0, 20.0);
    let g = generate("small.obj", small.as_bytes(), &a4).unwrap();
    assert_eq!(g.report.offset_mm, 0.5);
    assert!(g
        .pattern
        .warnings
        .iter()
        .all(|w| w.code != "compensation-dropped"));
}
