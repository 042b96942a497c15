//! Support ribs on a cube, a cylinder and a cup: conformed to the cross-section, interlocking slots that line
//! up, halves that join back to the whole rib, and valid patterns.

use foldmold_core::mesh::{import, ImportOptions, Mesh};
use foldmold_core::pattern::{Axis, PieceKind};
use foldmold_core::primitives::{self, Polyhedron};
use foldmold_core::ribs::{self, region, slice, Rib, RibOptions};
use foldmold_core::settings::{RibPlane, Settings};
use foldmold_core::{generate_from_mesh, validate};

fn mesh(p: &Polyhedron) -> Mesh {
    import("m.obj", p.to_obj("").as_bytes(), &ImportOptions::default())
        .unwrap()
        .0
}

fn solids() -> Vec<(&'static str, Polyhedron)> {
    vec![
        ("cube", primitives::cube(100.0)),
        ("cylinder", primitives::cylinder(40.0, 90.0, 48)),
        ("cup", primitives::cup()),
    ]
}

fn options() -> RibOptions {
    RibOptions::from_settings(&Settings::default())
}

/// The cross-section of a polyhedron's faces by a plane, as segments in the plane's frame, computed face by
/// face (fan triangles) without any chaining.
fn section_segments(p: &Polyhedron, axis: Axis, offset: f64) -> Vec<[[f64; 2]; 2]> {
    let a = slice::index(axis);
    let (iu, iv) = slice::frame(axis);
    let mut out = Vec::new();
    for f in &p.faces {
        for k in 1..f.len() - 1 {
            let tri = [p.positions[f[0]], p.positions[f[k]], p.positions[f[k + 1]]];
            let mut hits = Vec::new();
            for e in 0..3 {
                let (x, y) = (tri[e], tri[(e + 1) % 3]);
                let (dx, dy) = (x[a] - offset, y[a] - offset);
                if (dx < 0.0) != (dy < 0.0) {
                    let t = dx / (dx - dy);
                    hits.push([x[iu] + t * (y[iu] - x[iu]), x[iv] + t * (y[iv] - x[iv])]);
                }
            }
            if let [s, e] = hits[..] {
                out.push([s, e]);
            }
        }
    }
    out
}

fn distance(q: [f64; 2], segs: &[[[f64; 2]; 2]]) -> f64 {
    segs.iter()
        .map(|[a, b]| {
            let ab = [b[0] - a[0], b[1] - a[1]];
            let l2 = (ab[0] * ab[0] + ab[1] * ab[1]).max(1e-300);
            let t = (((q[0] - a[0]) * ab[0] + (q[1] - a[1]) * ab[1]) / l2).clamp(0.0, 1.0);
            (q[0] - a[0] - t * ab[0]).hypot(q[1] - a[1] - t * ab[1])
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn every_rib_follows_the_cross_section_at_the_clearance() {
    let clearance = options().clearance;
    assert_eq!(clearance, Settings::default().material().unwrap().thickness);
    for (name, p) in solids() {
        let (ribs, warnings) = ribs::build(&mesh(&p), &options());
        assert_eq!(ribs.len(), 8, "{name}: 3 + 3 + 2 ribs");
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
        for rib in &ribs {
            let segs = section_segments(&p, rib.axis, rib.offset);
            assert!(!segs.is_empty());
            // The inner boundary: the holes of the conformed rib (its outer contour is the rectangle).
            let holes: Vec<&Vec<[f64; 2]>> = rib.conformed.iter().flat_map(|s| &s[1..]).collect();
            assert!(!holes.is_empty(), "{name} {}: encloses the mold", rib.name);
            let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
            for h in holes {
                for i in 0..h.len() {
                    let (a, b) = (h[i], h[(i + 1) % h.len()]);
                    for q in [a, [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0]] {
                        let d = distance(q, &segs);
                        lo = lo.min(d);
                        hi = hi.max(d);
                    }
                }
            }
            assert!(
                (lo - clearance).abs() <= 0.1 && (hi - clearance).abs() <= 0.1,
                "{name} {}: inner boundary {lo:.3}..{hi:.3} mm from the section, clearance {clearance}",
                rib.name
            );
        }
    }
}

/// A point of a rib's frame from model coordinates (the rib's own axis ignored).
fn in_frame(rib: &Rib, model: [f64; 3]) -> [f64; 2] {
    let (iu, iv) = slice::frame(rib.axis);
    [model[iu], model[iv]]
}

#[test]
fn slots_of_crossing_ribs_line_up_and_have_the_rib_thickness_plus_play() {
    let width = Settings::default().rib_thickness + ribs::SLOT_PLAY_MM;
    for (name, p) in solids() {
        let (ribs, _) = ribs::build(&mesh(&p), &options());
        let find = |n: &str| ribs.iter().find(|r| r.name == n).unwrap();
        let mut pairs = 0;
        for rib in &ribs {
            assert!(!rib.slots.is_empty(), "{name} {}", rib.name);
            for s in &rib.slots {
                let other = find(&s.other);
                assert_eq!(
                    s.at, other.offset,
                    "{name} {}: slot on {}'s plane",
                    rib.name, s.other
                );
                assert!((s.width - width).abs() < 1e-12);
                // The matching slot in the other rib: on this rib's plane, the same crossing line, meeting this
                // one at the middle of the stretch both ribs share.
                let mate: Vec<_> = other
                    .slots
                    .iter()
                    .filter(|m| m.other == rib.name && m.along == s.along)
                    .filter(|m| (m.from - s.to).abs() < 1e-9 || (m.to - s.from).abs() < 1e-9)
                    .collect();
                assert_eq!(mate.len(), 1, "{name} {} / {}", rib.name, s.other);
                assert_eq!(mate[0].at, rib.offset);
                pairs += 1;
                // The slot is really cut: its centre line is open, material stays beside it.
                let k = slice::index(s.along);
                let (ka, ko) = (slice::index(rib.axis), slice::index(other.axis));
                let at = |along: f64, side: f64| {
                    let mut m = [0.0; 3];
                    m[k] = along;
                    m[ka] = rib.offset;
                    m[ko] = s.at + side;
                    in_frame(rib, m)
                };
                let inside = (s.from + s.to) / 2.0;
                assert!(region::contains(&rib.conformed, at(inside, 0.0)));
                assert!(
                    !region::contains(&rib.full, at(inside, 0.0)),
                    "{name} {}",
                    rib.name
                );
                assert!(!region::contains(&rib.full, at(inside, 0.45 * width)));
                for side in [-0.5 * width - 0.3, 0.5 * width + 0.3] {
                    let q = at(inside, side);
                    if region::contains(&rib.conformed, q)
                        && rib.slots.iter().all(|o| (o.at - s.at - side).abs() > width)
                    {
                        assert!(
                            region::contains(&rib.full, q),
                            "{name} {}: beside the slot",
                            rib.name
                        );
                    }
                }
            }
        }
        // X–Y: 3 × 3 crossings, X–Z and Y–Z: 3 × 2 each, on each side of the mold: twice.
        assert_eq!(pairs, 2 * 2 * (9 + 6 + 6), "{name}");
    }
}

#[test]
fn the_halves_of_a_rib_join_back_to_nearly_the_full_rib() {
    for (name, p) in solids() {
        let (ribs, _) = ribs::build(&mesh(&p), &options());
        for rib in &ribs {
            // Two halves, not more: where a slot in the middle of a shared stretch would cut a half apart
            // (the cup's band above its hollow), the slots meet elsewhere.
            assert_eq!(rib.parts.len(), 2, "{name} {}", rib.name);
            assert_eq!(rib.parts[0].label, format!("{}a", rib.name));
            assert_eq!(rib.parts[1].label, format!("{}b", rib.name));
            let full = region::area(&rib.full);
            let mut joined: region::Region = Vec::new();
            let mut sum = 0.0;
            for part in &rib.parts {
                let r = vec![part.contours.clone()];
                sum += region::area(&r);
                assert!(region::area(&region::intersection(&joined, &r)) < 0.01);
                joined = region::union(&joined, &r);
            }
            // The parts are made strong (corners rounded by 1.6 mm, nothing narrower than a neck kept): they
            // lie within the rib (but for the µm the arcs of the rounding reach past an inner corner) and leave
            // out little of it.
            let missing = region::area(&region::difference(&rib.full, &joined));
            let extra = region::area(&region::difference(&joined, &rib.full));
            assert!(sum <= full + 0.01, "{name} {}: {sum} vs {full}", rib.name);
            assert!(
                missing < 0.01 * full && extra < 0.05,
                "{name} {}: {missing} of {full} mm² left out, {extra} mm² outside",
                rib.name
            );
        }
    }
}

#[test]
fn the_cube_splits_along_its_middle_and_each_half_slides_on() {
    let (ribs, _) = ribs::build(&mesh(&primitives::cube(100.0)), &options());
    for rib in &ribs {
        // A square section lets the halves slide apart with room to spare; the split crosses the middle.
        assert!(rib.split.margin > 99.0, "{}: {:?}", rib.name, rib.split);
        assert!(
            (rib.split.at.abs() - 50.0).abs() < 1e-6,
            "{}: {:?}",
            rib.name,
            rib.split
        );
        let areas: Vec<f64> = rib
            .parts
            .iter()
            .map(|p| region::area(&vec![p.contours.clone()]))
            .collect();
        assert_eq!(areas.len(), 2);
        assert!(
            (areas[0] - areas[1]).abs() < 0.05 * areas[0],
            "{}: {areas:?}",
            rib.name
        );
    }
}

#[test]
fn ribbed_patterns_are_valid_with_ribs_on_their_own_cardboard_pages() {
    for (name, p) in solids() {
        let m = mesh(&p);
        let g = generate_from_mesh(&m, &Settings::default(), vec![]).unwrap();
        let problems = validate::check(&g.pattern);
        assert!(problems.is_empty(), "{name}: {problems:?}");
        let ribs: Vec<_> = g
            .pattern
            .pieces
            .iter()
            .filter(|x| x.kind == PieceKind::Rib)
            .collect();
        let islands: Vec<_> = g
            .pattern
            .pieces
            .iter()
            .filter(|x| x.kind == PieceKind::Island)
            .collect();
        assert!(ribs.len() >= 16, "{name}: {}", ribs.len());
        let last_island_page = islands.iter().map(|x| x.page).max().unwrap();
        for r in &ribs {
            assert!(
                r.page > last_island_page,
                "{name}: {} shares a page with islands",
                r.id
            );
            assert!(r.axis.is_some() && r.offset.is_some());
            assert_eq!(r.label.as_deref(), Some(r.id.as_str()));
            assert_eq!(r.material.as_deref(), Some("cardboard"));
        }
        assert_eq!(g.report.sheets, g.pattern.pages);
        // Labels are drawn on every rib part.
        for r in &ribs {
            assert!(
                g.pattern
                    .paths
                    .iter()
                    .any(|x| x.piece.as_deref() == Some(&r.id)
                        && x.kind == foldmold_core::pattern::PathKind::Draw),
                "{name}: {} has no label",
                r.id
            );
        }
    }
}

#[test]
fn no_ribs_with_counts_of_zero_and_a_warning_for_a_plane_off_the_mold() {
    let m = mesh(&primitives::cube(100.0));
    let none = Settings {
        ribs: [0, 0, 0],
        ..Settings::default()
    };
    let g = generate_from_mesh(&m, &none, vec![]).unwrap();
    assert!(g.pattern.pieces.iter().all(|x| x.kind == PieceKind::Island));
    let off = Settings {
        rib_planes: vec![
            RibPlane {
                axis: Axis::X,
                offset: 500.0,
                rotation: 0.0,
            },
            RibPlane {
                axis: Axis::Z,
                offset: 40.0,
                rotation: 0.0,
            },
        ],
        ..Settings::default()
    };
    let g = generate_from_mesh(&m, &off, vec![]).unwrap();
    assert!(g
        .pattern
        .warnings
        .iter()
        .any(|w| w.code == "rib-misses-mold"));
    let labels: Vec<_> = g
        .pattern
        .pieces
        .iter()
        .filter(|x| x.kind == PieceKind::Rib)
        .map(|x| x.id.clone())
        .collect();
    assert_eq!(labels, ["Z1a", "Z1b"]);
    assert!(validate::check(&g.pattern).is_empty());
}

#[test]
fn a_turned_rib_keeps_its_plane_and_clearance() {
    let p = primitives::cube(100.0);
    let m = mesh(&p);
    let opts = RibOptions {
        planes: vec![RibPlane {
            axis: Axis::Y,
            offset: 30.0,
            rotation: 30.0,
        }],
        ..options()
    };
    let (ribs, _) = ribs::build(&m, &opts);
    let rib = &ribs[0];
    // The rectangle is turned by 30° in the plane and still holds the whole section with its border.
    let e = [
        rib.rect[1][0] - rib.rect[0][0],
        rib.rect[1][1] - rib.rect[0][1],
    ];
    assert!((e[1].atan2(e[0]).to_degrees() - 30.0).abs() < 1e-9);
    for c in [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]] {
        assert!(region::contains(&region::polygon(&rib.rect), c));
    }
    let g = generate_from_mesh(
        &m,
        &Settings {
            rib_planes: opts.planes.clone(),
            ..Settings::default()
        },
        vec![],
    )
    .unwrap();
    assert!(validate::check(&g.pattern).is_empty());
}

#[test]
fn vertices_on_the_plane_still_give_one_closed_loop() {
    // An octahedron: the planes x = 0 and z = 0 run through four of its vertices each.
    let mut o = Polyhedron {
        positions: vec![
            [50.0, 0.0, 0.0],
            [-50.0, 0.0, 0.0],
            [0.0, 50.0, 0.0],
            [0.0, -50.0, 0.0],
            [0.0, 0.0, 50.0],
            [0.0, 0.0, -50.0],
        ],
        faces: Vec::new(),
    };
    for (a, b) in [(0, 2), (2, 1), (1, 3), (3, 0)] {
        o.faces.push(vec![a, b, 4]);
        o.faces.push(vec![b, a, 5]);
    }
    let m = mesh(&o);
    for axis in [Axis::X, Axis::Z] {
        let s = slice::slice(&m, axis, 0.0);
        assert_eq!(s.loops.len(), 1, "{axis:?}: {:?}", s.loops);
        assert_eq!(s.closed_open_chains, 0);
        assert!((region::signed_area2(&s.loops[0]).abs() / 2.0 - 5000.0).abs() < 1e-6);
    }
}

#[test]
fn rib_settings_are_checked_and_errors_name_the_field() {
    for (json, field) in [
        (r#"{"rib_border": 1}"#, "rib_border"),
        (r#"{"ribs": [3, 30, 2]}"#, "ribs"),
        (r#"{"rib_thickness": 0}"#, "rib_thickness"),
        (r#"{"rib_material": ""}"#, "rib_material"),
        (
            r#"{"rib_planes": [{"axis": "x", "offset": 1e300}]}"#,
            "rib_planes",
        ),
    ] {
        let e = Settings::from_json(json).unwrap_err();
        assert_eq!(e.field, field, "{json}: {e}");
    }
    let e = Settings::from_json(r#"{"rib_planes": [{"axis": "w", "offset": 1}]}"#).unwrap_err();
    assert!(e.field.starts_with("rib_planes"), "{e}");
    let s = Settings::from_json(r#"{"rib_planes": [{"axis": "z", "offset": 12.5}]}"#).unwrap();
    assert_eq!(
        s.rib_planes,
        vec![RibPlane {
            axis: Axis::Z,
            offset: 12.5,
            rotation: 0.0
        }]
    );
}

/// Whether every corner of a part can travel to infinity along `dir` without meeting the grown section.
fn slides_free(rib: &Rib, part: usize, dir: [f64; 2]) -> Result<(), String> {
    let holes: region::Region = rib
        .conformed
        .iter()
        .flat_map(|s| s[1..].iter().map(|h| vec![h.clone()]))
        .collect();
    let n = [-dir[1], dir[0]];
    for c in &rib.parts[part].contours {
        for p in c {
            let t = p[0] * dir[0] + p[1] * dir[1];
            // A corner on the mold's side edge, exactly in line with it, grazes it: look just beside, both ways.
            let hits = [-0.02, 0.02].map(|side| {
                let origin = [
                    p[0] - t * dir[0] + side * n[0],
                    p[1] - t * dir[1] + side * n[1],
                ];
                region::line_intervals(&holes, origin, dir)
                    .into_iter()
                    .find(|&(t0, t1)| t1 > t + 0.05 && t1 - t0 > 0.05)
            });
            if let [Some((t0, t1)), Some(_)] = hits {
                return Err(format!(
                    "{}: corner {p:?} meets the mold at {t0:.2}..{t1:.2} (it is at {t:.2})",
                    rib.parts[part].label
                ));
            }
        }
    }
    Ok(())
}

#[test]
fn each_half_slides_onto_the_mold_from_its_own_side_even_on_a_flared_pot() {
    let mut all = solids();
    all.push(("planter", primitives::planter()));
    for (name, p) in all {
        let (ribs, warnings) = ribs::build(&mesh(&p), &options());
        assert!(warnings.is_empty(), "{name}: {warnings:?}");
        for rib in &ribs {
            assert_eq!(rib.parts.len(), 2, "{name} {}", rib.name);
            let d = rib.split.dir;
            slides_free(rib, 0, d).unwrap_or_else(|e| panic!("{name}: {e}"));
            slides_free(rib, 1, [-d[0], -d[1]]).unwrap_or_else(|e| panic!("{name}: {e}"));
            // ... and not the other way, through the mold.
            assert!(
                slides_free(rib, 0, [-d[0], -d[1]]).is_err(),
                "{name} {}",
                rib.name
            );
            assert!(slides_free(rib, 1, d).is_err(), "{name} {}", rib.name);
        }
        // The planter flares: no straight line frees its X and Y halves, they part at the pot's wall.
        if name == "planter" {
            assert!(ribs
                .iter()
                .filter(|r| r.axis != Axis::Z)
                .all(|r| !r.split.straight));
        }
    }
}
