//! Rib parts are simple polygons on the page, whatever odd mesh they support: no outline or hole crosses
//! itself or another ring of its piece, and no vertex comes within a µm of an edge it is not an end of.
//!
//! The meshes are the kind that gave ribs with µm-scale spikes, cusps and slivers (the `unfold` fuzz findings:
//! pulled-out cube corners, degenerate faces, open tops): cubes with one corner pulled by various amounts,
//! small lumpy scans, and the shared meshes; each with the default settings (ribs on) and with an open top.

use foldmold_core::pattern::{PieceKind, Point2};
use foldmold_core::primitives;
use foldmold_core::settings::{OpenFaces, Settings};
use foldmold_core::{generate, validate};

/// Vertices of a piece's rings closer than this to an edge they are not an end of count as touching it, mm:
/// the ribs keep 2 µm, less the 0.1 µm rounding of page coordinates.
const TOUCH_MM: f64 = 1e-3;

fn shared(name: &str) -> Vec<u8> {
    let path = format!("{}/../../shared/meshes/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn orient(a: Point2, b: Point2, c: Point2) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn dist_to_segment(p: Point2, a: Point2, b: Point2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// What is wrong with a piece's rings (outline and holes) as simple polygons apart from each other.
fn ring_flaws(id: &str, rings: &[&Vec<Point2>]) -> Vec<String> {
    // Every edge as (ring, index, from, to), swept by its lowest x.
    let mut edges: Vec<(usize, usize, Point2, Point2)> = Vec::new();
    for (r, ring) in rings.iter().enumerate() {
        let n = ring.len();
        for i in 0..n {
            edges.push((r, i, ring[i], ring[(i + 1) % n]));
        }
    }
    edges.sort_by(|x, y| x.2[0].min(x.3[0]).total_cmp(&y.2[0].min(y.3[0])));
    let adjacent = |x: &(usize, usize, Point2, Point2), y: &(usize, usize, Point2, Point2)| {
        let n = rings[x.0].len();
        x.0 == y.0 && (x.1 == y.1 || (x.1 + 1) % n == y.1 || (y.1 + 1) % n == x.1)
    };
    let mut out = Vec::new();
    for (k, e) in edges.iter().enumerate() {
        let hi = e.2[0].max(e.3[0]) + TOUCH_MM;
        for f in edges[k + 1..]
            .iter()
            .take_while(|f| f.2[0].min(f.3[0]) <= hi)
        {
            let (ylo, yhi) = (e.2[1].min(e.3[1]), e.2[1].max(e.3[1]));
            if f.2[1].max(f.3[1]) < ylo - TOUCH_MM || f.2[1].min(f.3[1]) > yhi + TOUCH_MM {
                continue;
            }
            if adjacent(e, f) {
                continue;
            }
            let crosses = orient(e.2, e.3, f.2) * orient(e.2, e.3, f.3) < 0.0
                && orient(f.2, f.3, e.2) * orient(f.2, f.3, e.3) < 0.0;
            let touches = [
                dist_to_segment(e.2, f.2, f.3),
                dist_to_segment(e.3, f.2, f.3),
                dist_to_segment(f.2, e.2, e.3),
                dist_to_segment(f.3, e.2, e.3),
            ]
            .iter()
            .any(|&d| d < TOUCH_MM);
            if crosses || touches {
                out.push(format!(
                    "piece {id}: ring {} edge {} {} ring {} edge {} near {:?}",
                    e.0,
                    e.1,
                    if crosses { "crosses" } else { "touches" },
                    f.0,
                    f.1,
                    e.2
                ));
            }
        }
    }
    out
}

/// The pattern of `obj` passes every validity rule and its rib pieces are simple; returns how many rib pieces
/// it has.
fn ribs_are_simple(name: &str, obj: &[u8], settings: &Settings) -> usize {
    let out = generate(name, obj, settings).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut problems = validate::check(&out.pattern);
    let mut ribs = 0;
    for piece in out
        .pattern
        .pieces
        .iter()
        .filter(|p| p.kind == PieceKind::Rib)
    {
        ribs += 1;
        let rings: Vec<&Vec<Point2>> = std::iter::once(&piece.outline)
            .chain(&piece.holes)
            .collect();
        problems.extend(ring_flaws(&piece.id, &rings));
    }
    assert!(
        problems.is_empty(),
        "{name} ({:?}): {problems:?}",
        settings.open_faces
    );
    ribs
}

fn both_openings(name: &str, obj: &[u8]) -> usize {
    let open = Settings {
        open_faces: OpenFaces::Top,
        ..Settings::default()
    };
    ribs_are_simple(name, obj, &Settings::default()) + ribs_are_simple(name, obj, &open)
}

/// A 40 mm cube (quads) whose top corner at (40, 0, 40) is pulled to (40 + dx, -dy, 40 + dz).
fn pulled_cube(dx: f64, dy: f64, dz: f64) -> String {
    format!(
        "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv {} {} {}\nv 40 40 40\nv 0 40 40\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
        40.0 + dx,
        -dy,
        40.0 + dz
    )
}

#[test]
fn the_unfold_fuzz_findings_give_simple_ribs() {
    // fuzz/findings/unfold/crash-*: a cube with its top corner pulled out and degenerate faces (05fe81a1); a
    // crumpled wedge (2bfcb39b); a sliver of three faces (6c7f1b3a).
    let findings = [
        "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 44 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
         f 1 4 3 2\nf 5 6 1 1\nf 8 2 6\nf 2 2 3\nf 6 2 3\nf 8 7 2 4\n",
        "v 0 0 0\nv 40 124 124\nv 4 4 20\nv 4 4 16\nv 0 4 8\nv 24 20 4\nv 8 40 40\nv 40 40 4\n\
         f 7 6 2\nf 3 3 3\nf 1 3 3\nf 2 4 3\nf 8 8 2 2\nf 2 6 5\nf 2 3 5 8\n",
        "v 124 124 124\nv 124 124 8\nv 0 12 12\nv 8 4 4\nv 16 72 24\nv 28 4 0\nv 4 20 16\nv 12 4 48\n\
         f 7 6 2\nf 8 8 7 2\nf 1 3 5 8\n",
    ];
    let mut ribs = 0;
    for (k, obj) in findings.iter().enumerate() {
        ribs += both_openings(&format!("finding{k}.obj"), obj.as_bytes());
    }
    // The findings' own settings too: a seam angle without compensation (2bfcb39b), everything on (6c7f1b3a).
    let seam = Settings {
        seam_angle: Some(36.0),
        no_compensation: true,
        ..Settings::default()
    };
    ribs += ribs_are_simple("finding1.obj", findings[1].as_bytes(), &seam);
    let all = Settings {
        open_faces: OpenFaces::Top,
        no_compensation: true,
        seam_angle: Some(180.0),
        ..Settings::default()
    };
    ribs += ribs_are_simple("finding2.obj", findings[2].as_bytes(), &all);
    assert!(ribs >= 40, "only {ribs} rib pieces: the ribs went missing");
}

#[test]
fn cubes_with_a_corner_pulled_by_various_amounts_give_simple_ribs() {
    let mut ribs = 0;
    for (dx, dy, dz) in [
        (4.0, 0.0, 0.0),
        (0.6, 0.0, 0.0),
        (1.0, 1.0, 0.0),
        (2.5, 0.0, 6.0),
        (0.0, 7.0, -3.0),
        (13.0, 5.0, 2.0),
    ] {
        let obj = pulled_cube(dx, dy, dz);
        ribs += both_openings(&format!("pulled-{dx}-{dy}-{dz}.obj"), obj.as_bytes());
    }
    assert!(ribs >= 12 * 8, "only {ribs} rib pieces");
}

#[test]
fn small_lumpy_scans_give_simple_ribs() {
    let mut ribs = 0;
    for seed in 1..=4 {
        let obj = primitives::scan_blob(seed, 8, 6).to_obj("a small lumpy scan");
        ribs += both_openings(&format!("scan-{seed}.obj"), obj.as_bytes());
    }
    assert!(ribs >= 8 * 8, "only {ribs} rib pieces");
}

#[test]
fn the_shared_meshes_give_simple_ribs() {
    let mut ribs = 0;
    for name in ["box_quad.obj", "cube_tri_binary.ply", "cylinder.obj"] {
        ribs += both_openings(name, &shared(name));
    }
    assert!(ribs >= 6 * 8, "only {ribs} rib pieces");
}
