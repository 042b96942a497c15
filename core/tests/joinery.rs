//! Joinery from tiles: every joint kind keeps patterns valid, and mating features register once folded.

use foldmold_core::joinery::TileSet;
use foldmold_core::pattern::{Pattern, PieceKind};
use foldmold_core::primitives;
use foldmold_core::settings::Settings;
use foldmold_core::{generate, generate_with_tiles, validate, Generated};
use glam::{DVec2, DVec3};

fn run(mesh: &primitives::Polyhedron, joint: &str) -> Generated {
    let s = Settings {
        joint: joint.into(),
        ..Settings::default()
    };
    let out = generate("m.obj", mesh.to_obj("").as_bytes(), &s)
        .unwrap_or_else(|e| panic!("{joint}: {e}"));
    let problems = validate::check(&out.pattern);
    assert!(problems.is_empty(), "{joint}: {problems:?}");
    out
}

/// Every seam-edge segment on the pages: (page, a, b in page mm, its 3D ends).
fn seam_segments(p: &Pattern, _joint: &str) -> Vec<(usize, DVec2, DVec2, DVec3, DVec3)> {
    let mut out = Vec::new();
    for piece in p.pieces.iter().filter(|x| x.kind == PieceKind::Island) {
        for f in &piece.faces {
            let n = f.uv.len();
            for i in 0..n {
                let (ua, ub) = (DVec2::from(f.uv[i]), DVec2::from(f.uv[(i + 1) % n]));
                let (xa, xb) = (DVec3::from(f.xyz[i]), DVec3::from(f.xyz[(i + 1) % n]));
                out.push((piece.page, ua, ub, xa, xb));
            }
        }
    }
    out
}

type Key = [i64; 6];

/// The 3D point of a page point on (or beside) a seam: its projection on the nearest face edge, carried to the
/// model; with the model edge it lies on (rounded ends, sorted) as a key.
fn to_model(page: usize, q: DVec2, segs: &[(usize, DVec2, DVec2, DVec3, DVec3)]) -> (DVec3, Key) {
    let mut best = (f64::INFINITY, DVec3::ZERO, [0i64; 6]);
    for (pg, a, b, xa, xb) in segs {
        if *pg != page {
            continue;
        }
        let ab = *b - *a;
        let t = ((q - *a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        let d = (*a + ab * t).distance(q);
        if d < best.0 {
            let r = |v: DVec3| {
                [
                    (v.x * 100.0).round() as i64,
                    (v.y * 100.0).round() as i64,
                    (v.z * 100.0).round() as i64,
                ]
            };
            let (ka, kb) = (r(*xa), r(*xb));
            let (lo, hi) = if ka <= kb { (ka, kb) } else { (kb, ka) };
            best = (
                d,
                xa.lerp(*xb, t),
                [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]],
            );
        }
    }
    (best.1, best.2)
}

/// Features: runs of consecutive outline points standing off the piece's faces by more than `min` mm. Each is
/// given by the two outline points where it leaves and rejoins the edge (both on the edge itself), and its
/// centre on the page.
fn raised(
    outline: &[[f64; 2]],
    off: &dyn Fn(DVec2) -> f64,
    min: f64,
) -> Vec<(DVec2, DVec2, DVec2)> {
    let pts: Vec<DVec2> = outline.iter().map(|q| DVec2::from(*q)).collect();
    let n = pts.len();
    let start = (0..n).find(|&i| off(pts[i]) <= min).unwrap_or(0);
    let mut out = Vec::new();
    let mut cur: Vec<DVec2> = Vec::new();
    let mut before = pts[start];
    for k in 1..=n {
        let q = pts[(start + k) % n];
        if off(q) > min {
            cur.push(q);
        } else {
            if !cur.is_empty() {
                out.push((
                    before,
                    q,
                    cur.iter().copied().sum::<DVec2>() / cur.len() as f64,
                ));
                cur.clear();
            }
            before = q;
        }
    }
    out
}

fn distance_to_faces(p: &Pattern, page: usize, q: DVec2) -> f64 {
    let mut best = f64::INFINITY;
    for piece in p.pieces.iter().filter(|x| x.page == page) {
        for f in &piece.faces {
            let n = f.uv.len();
            for i in 0..n {
                let (a, b) = (DVec2::from(f.uv[i]), DVec2::from(f.uv[(i + 1) % n]));
                let ab = b - a;
                let t = ((q - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                best = best.min((a + ab * t).distance(q));
            }
        }
    }
    best
}

#[test]
fn every_joint_kind_keeps_cube_and_cylinder_patterns_valid() {
    for joint in ["glue_tab", "sawtooth", "pin", "plain", "auto"] {
        for mesh in [
            primitives::cube(60.0),
            primitives::cylinder(40.0, 100.0, 64),
            primitives::cup(),
        ] {
            let out = run(&mesh, joint);
            let used: Vec<&str> = out
                .pattern
                .pieces
                .iter()
                .flat_map(|p| &p.edges)
                .filter_map(|e| e.joint.as_deref())
                .collect();
            if joint != "auto" {
                assert!(
                    used.contains(&joint) || used.iter().all(|j| *j == "glue_tab" || *j == "plain"),
                    "{joint}: {used:?}"
                );
            }
        }
    }
}

/// Each feature's place along its seam once folded: the middle of where it meets the edge, in the model.
fn feature_places(p: &Pattern, joint: &str, min: f64) -> Vec<(usize, DVec2, DVec3, Key)> {
    let segs = seam_segments(p, joint);
    let mut out = Vec::new();
    for piece in &p.pieces {
        for (a, b, centre) in raised(
            &piece.outline,
            &|q| distance_to_faces(p, piece.page, q),
            min,
        ) {
            let ((pa, ka), (pb, _)) = (
                to_model(piece.page, a, &segs),
                to_model(piece.page, b, &segs),
            );
            // The middle of the chord, back on the (curved) model edge.
            let mid = (pa + pb) * 0.5;
            let on_edge = segs
                .iter()
                .map(|s| {
                    let ab = s.4 - s.3;
                    let t = ((mid - s.3).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                    s.3 + ab * t
                })
                .min_by(|x, y| x.distance(mid).total_cmp(&y.distance(mid)))
                .unwrap_or(mid);
            out.push((piece.page, centre, on_edge, ka));
        }
    }
    out
}

#[test]
fn pins_on_a_cylinders_caps_meet_the_slots_of_the_mating_edge() {
    let out = run(&primitives::cylinder(40.0, 100.0, 64), "pin");
    let p = &out.pattern;
    let features = feature_places(p, "pin", 0.05);
    let holes: Vec<(usize, DVec2)> = p
        .pieces
        .iter()
        .flat_map(|x| {
            x.holes.iter().map(move |h| {
                (
                    x.page,
                    h.iter().map(|q| DVec2::from(*q)).sum::<DVec2>() / h.len() as f64,
                )
            })
        })
        .collect();
    assert!(
        holes.len() >= 10,
        "a 64-sided cylinder's seams take many pins: {}",
        holes.len()
    );
    for (page, h) in holes {
        // The slot's flap is the feature nearest the hole on the page; a pin must meet the edge at the same place.
        let flap = features
            .iter()
            .filter(|f| f.0 == page)
            .min_by(|a, b| a.1.distance(h).total_cmp(&b.1.distance(h)))
            .expect("a flap around every slot");
        let pin = features
            .iter()
            .filter(|f| f.1.distance(flap.1) > 1.0)
            .map(|f| f.2.distance(flap.2))
            .fold(f64::INFINITY, f64::min);
        assert!(
            pin < 0.05,
            "the slot at {} has no pin within 0.05 mm once folded (nearest {pin:.4} mm)",
            flap.2
        );
    }
}

#[test]
fn sawtooth_teeth_of_mating_edges_interleave_once_folded() {
    let out = run(&primitives::cube(60.0), "sawtooth");
    let teeth = feature_places(&out.pattern, "sawtooth", 0.05);
    assert!(teeth.len() >= 20, "{}", teeth.len());
    // Folded, every tooth has a neighbour on the same edge (from the mating side) exactly one pitch away, and no
    // two teeth sit on the same spot.
    for (i, t) in teeth.iter().enumerate() {
        let nearest = teeth
            .iter()
            .enumerate()
            .filter(|(j, q)| *j != i && q.3 == t.3)
            .map(|(_, q)| q.2.distance(t.2))
            .fold(f64::INFINITY, f64::min);
        assert!(
            (nearest - 10.0).abs() < 0.05,
            "tooth at {}: nearest other tooth on its edge {nearest:.3} mm away",
            t.2
        );
    }
}

#[test]
fn a_new_joint_kind_comes_from_a_toml_entry_alone() {
    let toml = format!(
        "{}\n[zipper]\nsequence = [\"tooth\", \"tooth\", \"gap\", \"gap\"]\nmate = [\"gap\", \"gap\", \"tooth\", \"tooth\"]\npitch = 8.0\n",
        foldmold_tiles::JOINTS
    );
    let files = foldmold_tiles::TILES
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()));
    let tiles = TileSet::from_sources(files, &toml).unwrap();
    let s = Settings {
        joint: "zipper".into(),
        ..Settings::default()
    };
    let out = generate_with_tiles(
        "c.obj",
        primitives::cube(60.0).to_obj("").as_bytes(),
        &s,
        &tiles,
    )
    .unwrap();
    assert!(validate::check(&out.pattern).is_empty());
    let zipper = out
        .pattern
        .pieces
        .iter()
        .flat_map(|p| &p.edges)
        .filter(|e| e.joint.as_deref() == Some("zipper"))
        .count();
    assert_eq!(zipper, 7, "every seam of the cube's net is a zipper");
}

#[test]
fn bad_tile_files_name_the_file_and_the_problem() {
    let joints = "[j]\nsequence = [\"t\"]\nmate = [\"t\"]\n";
    let cases = [
        ("<svg xmlns='http://www.w3.org/2000/svg'><path id='outline' d='M0,0 L10,0'/></svg>", "no path with id=\"edge\""),
        ("this is not svg", "not a valid SVG"),
        (
            "<svg xmlns='http://www.w3.org/2000/svg'><path id='edge' d='M0,0 L10,0' stroke='#000'/><path id='outline' d='M0,0 L5,5 L10,0' stroke='#000'/></svg>",
            "goes inside the piece",
        ),
        (
            "<svg xmlns='http://www.w3.org/2000/svg'><path id='edge' d='M0,0 L10,0' stroke='#000'/><path id='outline' d='M1,0 L5,-5 L10,0' stroke='#000'/></svg>",
            "must start at the edge's start",
        ),
    ];
    for (svg, says) in cases {
        let e = TileSet::from_sources([("t".to_string(), svg.to_string())], joints)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.svg") && e.contains(says), "{e}");
    }
    let ok = foldmold_tiles::TILES
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()));
    let e = TileSet::from_sources(ok, "[j]\nsequence = [\"nope\"]\nmate = [\"gap\"]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("no nope.svg"), "{e}");
    let e = generate(
        "c.obj",
        primitives::cube(60.0).to_obj("").as_bytes(),
        &Settings {
            joint: "rivet".into(),
            ..Settings::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("setting `joint`") && e.contains("sawtooth"),
        "{e}"
    );
}

#[test]
fn folds_sharper_than_the_material_allows_are_warned_about() {
    // A tetrahedron folds by about 109.5° at every edge: fine for chipboard, too sharp for a board that takes 90°.
    let tetra = primitives::tetrahedron(80.0).to_obj("");
    let stiff = foldmold_core::material::Materials::builtin()
        .with_file("[cardboard]\nmax_fold_angle = 90\n", "stiff.toml")
        .unwrap();
    let s = Settings {
        material: "cardboard".into(),
        materials: stiff,
        ..Settings::default()
    };
    let out = generate("t.obj", tetra.as_bytes(), &s).unwrap();
    let w = out
        .pattern
        .warnings
        .iter()
        .find(|w| w.code == "fold-too-sharp")
        .expect("a fold-too-sharp warning");
    assert!(
        w.message.contains("3 fold(s)") && w.message.contains("90°"),
        "{}",
        w.message
    );
    let out = generate("t.obj", tetra.as_bytes(), &Settings::default()).unwrap();
    assert!(out
        .pattern
        .warnings
        .iter()
        .all(|w| w.code != "fold-too-sharp"));
}

#[test]
fn bend_scores_run_along_the_cylinder_across_its_side_faces() {
    let mesh = primitives::cylinder(40.0, 100.0, 16).to_obj("");
    let plain = generate("c.obj", mesh.as_bytes(), &Settings::default()).unwrap();
    let s = Settings {
        score_density: 3,
        ..Settings::default()
    };
    let out = generate("c.obj", mesh.as_bytes(), &s).unwrap();
    assert!(validate::check(&out.pattern).is_empty());
    let scores = |p: &Pattern| {
        p.paths
            .iter()
            .filter(|x| x.kind == foldmold_core::pattern::PathKind::Score)
            .count()
    };
    // Three lines on each of the 16 side faces; none on the caps, which the axis (found: along Z) crosses.
    assert_eq!(scores(&out.pattern), scores(&plain.pattern) + 48);
    // Each extra line is as long as the cylinder is high (with the cavity compensation): it runs along the axis.
    let height = 100.0 + 2.0 * out.pattern.mesh.offset;
    let long = out
        .pattern
        .paths
        .iter()
        .filter(|x| x.kind == foldmold_core::pattern::PathKind::Score)
        .filter(|x| {
            (DVec2::from(x.points[0]).distance(DVec2::from(x.points[x.points.len() - 1])) - height)
                .abs()
                < 0.05
        })
        .count();
    assert!(
        long >= 48 + 15,
        "48 bend lines and the 15 side folds run the full height: {long}"
    );
    let e = Settings::from_json(r#"{"score_axis": "w"}"#).unwrap_err();
    assert_eq!(e.field, "score_axis");
}

#[test]
fn labels_never_cross_a_score_or_a_cut() {
    let s = Settings {
        score_density: 4,
        joint: "auto".into(),
        ..Settings::default()
    };
    let out = generate("c.obj", primitives::cup().to_obj("").as_bytes(), &s).unwrap();
    let seg = |p: &foldmold_core::pattern::Path| -> Vec<(DVec2, DVec2)> {
        let mut v: Vec<DVec2> = p.points.iter().map(|q| DVec2::from(*q)).collect();
        if p.closed {
            v.push(v[0]);
        }
        v.windows(2).map(|w| (w[0], w[1])).collect()
    };
    let cross = |a: (DVec2, DVec2), b: (DVec2, DVec2)| {
        let o = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
        o(a.0, a.1, b.0) * o(a.0, a.1, b.1) < 0.0 && o(b.0, b.1, a.0) * o(b.0, b.1, a.1) < 0.0
    };
    use foldmold_core::pattern::PathKind;
    let draws: Vec<_> = out
        .pattern
        .paths
        .iter()
        .filter(|p| p.kind == PathKind::Draw)
        .flat_map(|p| seg(p).into_iter().map(move |s| (p.page, s)))
        .collect();
    let lines: Vec<_> = out
        .pattern
        .paths
        .iter()
        .filter(|p| p.kind != PathKind::Draw)
        .flat_map(|p| seg(p).into_iter().map(move |s| (p.page, s)))
        .collect();
    assert!(draws.len() > 50, "labels are drawn: {}", draws.len());
    for (pd, d) in &draws {
        for (pl, l) in &lines {
            assert!(
                !(pd == pl && cross(*d, *l)),
                "a label stroke {d:?} crosses {l:?}"
            );
        }
    }
}

#[test]
fn a_group_boundary_can_take_its_own_joint() {
    // A box whose bottom is its own OBJ group: pins where the walls meet the base, glue tabs elsewhere.
    let obj =
        "v 0 0 0\nv 60 0 0\nv 60 60 0\nv 0 60 0\nv 0 0 60\nv 60 0 60\nv 60 60 60\nv 0 60 60\n\
g base\nf 1 4 3 2\ng walls\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    let s = Settings {
        joint_groups: vec![foldmold_core::settings::JointGroups {
            groups: ["walls".into(), "base".into()],
            joint: "pin".into(),
        }],
        ..Settings::default()
    };
    let out = generate("g.obj", obj.as_bytes(), &s).unwrap();
    assert!(validate::check(&out.pattern).is_empty());
    let joints: Vec<(usize, usize, &str)> = out
        .pattern
        .pieces
        .iter()
        .flat_map(|p| &p.edges)
        .filter(|e| e.kind == foldmold_core::pattern::EdgeKind::Joint)
        .map(|e| (e.a, e.b, e.joint.as_deref().unwrap_or("")))
        .collect();
    // The base's four edges join vertices 0–3 (all at z = 0).
    for (a, b, j) in &joints {
        let on_base = *a < 4 && *b < 4;
        assert_eq!(*j == "pin", on_base, "edge {a}-{b} is {j}");
    }
    let bad = Settings {
        joint_groups: vec![foldmold_core::settings::JointGroups {
            groups: ["walls".into(), "lid".into()],
            joint: "pin".into(),
        }],
        ..Settings::default()
    };
    let e = generate("g.obj", obj.as_bytes(), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint_groups") && e.contains("\"lid\""), "{e}");
}

#[test]
fn valley_folds_are_named_and_mountain_folds_are_not() {
    // A cube has only mountain folds seen from outside; the cup's inner wall meets its floor in valleys.
    let cube = generate(
        "c.obj",
        primitives::cube(60.0).to_obj("").as_bytes(),
        &Settings::default(),
    )
    .unwrap();
    assert!(cube
        .pattern
        .warnings
        .iter()
        .all(|w| w.code != "valley-folds"));
    let cup = generate(
        "c.obj",
        primitives::cup().to_obj("").as_bytes(),
        &Settings::default(),
    )
    .unwrap();
    let valleys = cup
        .pattern
        .pieces
        .iter()
        .flat_map(|p| &p.edges)
        .filter(|e| {
            e.kind == foldmold_core::pattern::EdgeKind::Fold && e.angle.is_some_and(|a| a < -1.0)
        })
        .count();
    assert_eq!(
        cup.pattern
            .warnings
            .iter()
            .any(|w| w.code == "valley-folds"),
        valleys > 0
    );
}

#[test]
fn a_sliver_cut_free_on_two_sides_is_a_piece_too_thin() {
    // A 60 mm triangle with a 1 mm tall sliver along one side, hinged to it by one edge.
    let obj = "v 0 0 0\nv 60 0 0\nv 30 50 0\nv 30 -1 0\nf 1 2 3\nf 2 1 4\n";
    let out = generate(
        "s.obj",
        obj.as_bytes(),
        &Settings {
            ribs: [0, 0, 0],
            ..Settings::default()
        },
    )
    .unwrap();
    assert!(
        out.pattern
            .warnings
            .iter()
            .any(|w| w.code == "piece-too-thin"),
        "{:?}",
        out.pattern.warnings
    );
    let cube = generate(
        "c.obj",
        primitives::cube(60.0).to_obj("").as_bytes(),
        &Settings::default(),
    )
    .unwrap();
    assert!(cube
        .pattern
        .warnings
        .iter()
        .all(|w| w.code != "piece-too-thin"));
}
