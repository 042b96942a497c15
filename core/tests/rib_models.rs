//! The default ribs of real models (scans, CAD parts, character sculpts: `../shared/meshes/real/`), the shared
//! test meshes and the examples are strong and go on: no part with a neck under 3 mm or a spike, every part
//! free to slide onto the mold in some direction, no `rib-too-weak` or `rib-not-slidable` warning; and on the
//! page (A4 and Cameo 12 × 12 in), every rib outline and hole is a simple polygon in the coordinates as written
//! (0.1 µm), judged exactly on those numbers, with no two pieces touching.
//!
//! The ribs are built from the mesh as imported (fitted to 150 mm like `foldmold unfold MODEL --fit-size 150`;
//! the examples also at their own size, as with no options), with the clearance of the default paper alone
//! (`--no-compensation`) and with the default 0.5 mm compensation offset on top. The sheet and the joint do
//! not change the ribs, only how their parts are packed, so both sheets are packed from one build.

use foldmold_core::layout::LayoutOptions;
use foldmold_core::mesh::{import, ImportOptions, Mesh};
use foldmold_core::pattern::{Pattern, PieceKind, Point2};
use foldmold_core::ribs::{self, region, Rib, RibOptions};
use foldmold_core::settings::Settings;
use glam::DVec2;

/// The default paper's thickness, and that plus the default compensation offset, mm.
const CLEARANCES: [f64; 2] = [0.6, 1.1];

fn read(path: &str) -> Vec<u8> {
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&full).unwrap_or_else(|e| panic!("{full}: {e}"))
}

fn load(path: &str, fit: Option<f64>) -> Mesh {
    let s = Settings {
        fit_size: fit,
        ..Settings::default()
    };
    import(path, &read(path), &ImportOptions::from_settings(&s))
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .0
}

/// The grown cross-section a rib goes round: its conformed region's holes.
fn obstacles(rib: &Rib) -> region::Region {
    rib.conformed
        .iter()
        .flat_map(|s| s[1..].iter().map(|h| vec![h.clone()]))
        .collect()
}

/// Points along a part's contours, at most 1 mm apart.
fn boundary_points(contours: &[Vec<[f64; 2]>]) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for c in contours {
        for i in 0..c.len() {
            let (a, b) = (c[i], c[(i + 1) % c.len()]);
            let n = ((b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize).max(1);
            for k in 0..n {
                let f = k as f64 / n as f64;
                out.push([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]);
            }
        }
    }
    out
}

/// Whether every boundary point of a part can travel to infinity along `dir` without running into the mold
/// (a point exactly in line with the mold's side grazes it: it counts as stopped only if the mold lies ahead
/// just beside it on both sides).
fn slides_along(points: &[[f64; 2]], holes: &region::Region, dir: [f64; 2]) -> bool {
    let n = [-dir[1], dir[0]];
    points.iter().all(|p| {
        let t = p[0] * dir[0] + p[1] * dir[1];
        let hits = [-0.02, 0.02].map(|side| {
            let origin = [
                p[0] - t * dir[0] + side * n[0],
                p[1] - t * dir[1] + side * n[1],
            ];
            region::line_intervals(holes, origin, dir)
                .into_iter()
                .any(|(t0, t1)| t1 > t + 0.05 && t1 - t0 > 0.05)
        });
        !(hits[0] && hits[1])
    })
}

/// Checks the ribs of one mesh at one clearance; returns how many parts they have.
fn check_ribs(name: &str, mesh: &Mesh, clearance: f64, problems: &mut Vec<String>) -> usize {
    let opts = RibOptions {
        clearance,
        ..RibOptions::from_settings(&Settings::default())
    };
    let (ribs, warnings) = ribs::build(mesh, &opts);
    let tag = format!("{name} (clearance {clearance})");
    for w in &warnings {
        if w.code == "rib-too-weak" || w.code == "rib-not-slidable" || w.code == "rib-degenerate" {
            problems.push(format!("{tag}: {}: {}", w.code, w.message));
        }
    }
    let mut parts = 0;
    for rib in &ribs {
        assert!(
            !rib.parts.is_empty(),
            "{tag}: rib {} has no parts",
            rib.name
        );
        let holes = obstacles(rib);
        let dirs: Vec<[f64; 2]> = (0..24)
            .map(|k| {
                let a = (k as f64 * 15.0).to_radians();
                [a.cos(), a.sin()]
            })
            .collect();
        for part in &rib.parts {
            parts += 1;
            let one = vec![part.contours.clone()];
            let area = region::area(&one);
            // No neck: shrunk by 1.5 mm, the part stays in one piece.
            let core = region::offset(&one, -ribs::MIN_LIGAMENT_MM / 2.0);
            if core.len() != 1 {
                problems.push(format!(
                    "{tag}: {} has a neck under 3 mm ({} pieces at 1.5 mm in)",
                    part.label,
                    core.len()
                ));
            }
            // No spike, wedge tip or strip narrower than 2.9 mm: opening by 1.45 mm takes off next to nothing.
            let opened = region::offset(&region::offset(&one, -1.45), 1.45);
            let lost = area - region::area(&opened);
            if lost > 0.5 {
                problems.push(format!(
                    "{tag}: {} has spikes or strips narrower than 2.9 mm ({lost:.2} mm² of them)",
                    part.label
                ));
            }
            if area < 100.0 {
                problems.push(format!(
                    "{tag}: {} is a sliver of {area:.0} mm²",
                    part.label
                ));
            }
            let points = boundary_points(&part.contours);
            if !dirs.iter().any(|&d| slides_along(&points, &holes, d)) {
                let d = rib.split.dir;
                let stuck: Vec<_> = points
                    .iter()
                    .filter(|p| !slides_along(&[**p], &holes, d))
                    .take(3)
                    .collect();
                let counts: Vec<usize> = dirs
                    .iter()
                    .map(|&v| {
                        points
                            .iter()
                            .filter(|p| !slides_along(&[**p], &holes, v))
                            .count()
                    })
                    .collect();
                problems.push(format!(
                    "{tag}: {} ({area:.0} mm², {} points) cannot slide onto the mold in any direction (split {:?}; stopped along it at {stuck:?}; stopped points by direction {counts:?})",
                    part.label, points.len(), rib.split
                ));
            }
        }
    }
    parts
}

/// A point in the file's units (0.1 µm).
type Fixed = (i64, i64);

/// A point of the page in the file's units (0.1 µm), exactly.
fn fixed(p: Point2) -> (i64, i64) {
    ((p[0] * 1e4).round() as i64, (p[1] * 1e4).round() as i64)
}

fn orient(a: (i64, i64), b: (i64, i64), c: (i64, i64)) -> i128 {
    (b.0 - a.0) as i128 * (c.1 - a.1) as i128 - (b.1 - a.1) as i128 * (c.0 - a.0) as i128
}

/// Whether `p` lies on the closed segment `ab` (exactly).
fn on_segment(p: (i64, i64), a: (i64, i64), b: (i64, i64)) -> bool {
    orient(a, b, p) == 0
        && p.0 >= a.0.min(b.0)
        && p.0 <= a.0.max(b.0)
        && p.1 >= a.1.min(b.1)
        && p.1 <= a.1.max(b.1)
}

/// Whether two closed segments share a point (exactly).
fn meet(a: (i64, i64), b: (i64, i64), c: (i64, i64), d: (i64, i64)) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    if o1.signum() * o2.signum() < 0 && o3.signum() * o4.signum() < 0 {
        return true;
    }
    on_segment(c, a, b) || on_segment(d, a, b) || on_segment(a, c, d) || on_segment(b, c, d)
}

/// Every ring of the rib pieces as written: rings are simple (no repeated point, no edge meeting another one
/// but its neighbours at their shared end, no two consecutive edges folding back), rings of one piece and
/// rings of two pieces on one page do not meet, and no piece lies inside another.
fn written_flaws(pattern: &Pattern, tag: &str) -> Vec<String> {
    // (piece, ring, points)
    let mut rings: Vec<(usize, usize, Vec<Fixed>)> = Vec::new();
    let pieces: Vec<_> = pattern
        .pieces
        .iter()
        .filter(|p| p.kind == PieceKind::Rib)
        .collect();
    for (k, piece) in pieces.iter().enumerate() {
        for (r, ring) in std::iter::once(&piece.outline)
            .chain(&piece.holes)
            .enumerate()
        {
            rings.push((k, r, ring.iter().map(|&p| fixed(p)).collect()));
        }
    }
    let mut out = Vec::new();
    // Edges with their ring, swept by lowest x.
    let mut edges: Vec<(usize, usize, Fixed, Fixed)> = Vec::new();
    for (ri, (_, _, pts)) in rings.iter().enumerate() {
        let n = pts.len();
        if n < 3 {
            out.push(format!("{tag}: a ring of {} points", n));
            continue;
        }
        for i in 0..n {
            edges.push((ri, i, pts[i], pts[(i + 1) % n]));
            if pts[i] == pts[(i + 1) % n] {
                out.push(format!("{tag}: repeated point {:?}", pts[i]));
            }
        }
    }
    edges.sort_by_key(|e| e.2 .0.min(e.3 .0));
    let page = |ri: usize| pieces[rings[ri].0].page;
    for (k, e) in edges.iter().enumerate() {
        let hi = e.2 .0.max(e.3 .0);
        for f in edges[k + 1..]
            .iter()
            .take_while(|f| f.2 .0.min(f.3 .0) <= hi)
        {
            if page(e.0) != page(f.0) {
                continue;
            }
            if e.2 .1.max(e.3 .1) < f.2 .1.min(f.3 .1) || f.2 .1.max(f.3 .1) < e.2 .1.min(e.3 .1) {
                continue;
            }
            if e.0 == f.0 {
                let n = rings[e.0].2.len();
                let next = (e.1 + 1) % n == f.1;
                let prev = (f.1 + 1) % n == e.1;
                if next || prev {
                    // Neighbours share one end; they must not overlap beyond it (fold back).
                    let (shared, a, b) = if next {
                        (e.3, e.2, f.3)
                    } else {
                        (e.2, e.3, f.2)
                    };
                    let folds = orient(a, shared, b) == 0
                        && ((a.0 - shared.0) as i128 * (b.0 - shared.0) as i128
                            + (a.1 - shared.1) as i128 * (b.1 - shared.1) as i128)
                            > 0;
                    if folds {
                        out.push(format!("{tag}: ring folds back at {shared:?}"));
                    }
                    continue;
                }
            }
            if meet(e.2, e.3, f.2, f.3) {
                let (pa, pb) = (&pieces[rings[e.0].0].id, &pieces[rings[f.0].0].id);
                out.push(format!(
                    "{tag}: ring {} of {pa} meets ring {} of {pb} near {:?}",
                    rings[e.0].1, rings[f.0].1, e.2
                ));
            }
        }
    }
    // No piece inside another on its page (its rings meet none of the other's, so one point tells).
    let inside = |p: (i64, i64), ring: &[(i64, i64)]| {
        let mut c = false;
        for i in 0..ring.len() {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            if (a.1 > p.1) != (b.1 > p.1) {
                let o = orient(a, b, p);
                if (o > 0) == (b.1 > a.1) {
                    c = !c;
                }
            }
        }
        c
    };
    for (i, a) in pieces.iter().enumerate() {
        for (j, b) in pieces.iter().enumerate() {
            if i != j && a.page == b.page {
                let p = fixed(a.outline[0]);
                let outline: Vec<(i64, i64)> = b.outline.iter().map(|&q| fixed(q)).collect();
                let in_hole = b.holes.iter().any(|h| {
                    let h: Vec<(i64, i64)> = h.iter().map(|&q| fixed(q)).collect();
                    inside(p, &h)
                });
                if inside(p, &outline) && !in_hole {
                    out.push(format!("{tag}: {} lies inside {}", a.id, b.id));
                }
            }
        }
    }
    out
}

/// Packs the default ribs of `mesh` as the pipeline does, onto A4 and Cameo 12 × 12 in pages, and checks the
/// written coordinates; returns the number of rib pages on A4.
fn check_written(name: &str, mesh: &Mesh, clearance: f64, problems: &mut Vec<String>) -> usize {
    // A pattern of nothing but ribs: the cube's, emptied, so the ribs start on page 0.
    let cube = foldmold_core::primitives::cube(20.0).to_obj("");
    let base = foldmold_core::generate(
        "cube.obj",
        cube.as_bytes(),
        &Settings {
            ribs: [0, 0, 0],
            ..Settings::default()
        },
    )
    .expect("a cube unfolds")
    .pattern;
    let mut sheets = 0;
    for sheet in ["a4", "cameo-12x12"] {
        let settings = Settings {
            sheet: sheet.into(),
            ..Settings::default()
        };
        let size = settings.sheet_size().expect("a preset sheet");
        let layout = LayoutOptions {
            sheet: DVec2::new(size.width, size.height),
            margin: settings.margin,
            spacing: settings.spacing,
        };
        let mut pattern = base.clone();
        pattern.pieces.clear();
        pattern.paths.clear();
        pattern.warnings.clear();
        pattern.pages = 0;
        ribs::attach(&mut pattern, mesh, &settings, clearance, &layout)
            .unwrap_or_else(|e| panic!("{name} on {sheet}: {e}"));
        problems.extend(written_flaws(
            &pattern,
            &format!("{name} (clearance {clearance}, {sheet})"),
        ));
        if sheet == "a4" {
            sheets = pattern.pages;
        }
    }
    sheets
}

fn check_model(path: &str, fit: Option<f64>) {
    let mesh = load(path, fit);
    let mut problems = Vec::new();
    for clearance in CLEARANCES {
        let parts = check_ribs(path, &mesh, clearance, &mut problems);
        assert!(parts >= 16, "{path}: only {parts} rib parts");
        let sheets = check_written(path, &mesh, clearance, &mut problems);
        assert!(sheets >= 1, "{path}: no rib sheets");
    }
    assert!(problems.is_empty(), "{path}: {problems:#?}");
}

#[test]
fn the_examples_get_strong_ribs_that_go_on_at_their_own_size_and_at_150_mm() {
    for name in ["cup", "grip", "planter"] {
        let path = format!("../examples/{name}.obj");
        check_model(&path, None);
        check_model(&path, Some(150.0));
    }
}

#[test]
fn the_shared_meshes_get_strong_ribs_that_go_on() {
    for name in [
        "box_quad.obj",
        "cylinder.obj",
        "sphere_with_hole.stl",
        "cube_quad_ascii.ply",
        "cube_tri_binary.ply",
    ] {
        check_model(&format!("../../shared/meshes/{name}"), Some(150.0));
    }
}

#[test]
fn a_cow_and_a_cad_part_get_strong_ribs_that_go_on() {
    for name in ["spot.obj", "fandisk.obj", "rocker-arm.obj"] {
        check_model(&format!("../../shared/meshes/real/{name}"), Some(150.0));
    }
}

#[test]
fn character_sculpts_get_strong_ribs_that_go_on() {
    for name in ["cheburashka.obj", "homer.obj", "beetle.obj", "ogre.obj"] {
        check_model(&format!("../../shared/meshes/real/{name}"), Some(150.0));
    }
}

#[test]
fn the_exact_check_finds_a_crossing_a_touch_and_a_fold_back() {
    // The written-coordinates check must fail where it should: a bow tie, a hole touching its outline, and
    // two pieces touching on one page.
    let cube = foldmold_core::primitives::cube(20.0).to_obj("");
    let p = foldmold_core::generate("cube.obj", cube.as_bytes(), &Settings::default())
        .expect("a cube unfolds")
        .pattern;
    let rib = p
        .pieces
        .iter()
        .position(|x| x.kind == PieceKind::Rib)
        .expect("default ribs");
    assert!(
        written_flaws(&p, "cube").is_empty(),
        "{:?}",
        written_flaws(&p, "cube")
    );
    let mut bow = p.clone();
    bow.pieces[rib].outline = vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]];
    assert!(written_flaws(&bow, "bow")
        .iter()
        .any(|f| f.contains("meets")));
    let mut touch = p.clone();
    touch.pieces[rib].outline = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    touch.pieces[rib].holes = vec![vec![[2.0, 0.000_01], [4.0, 2.0], [6.0, 2.0]]];
    // 0.1 µm from the outline rounds onto it.
    assert!(written_flaws(&touch, "touch")
        .iter()
        .any(|f| f.contains("meets")));
    let mut fold = p.clone();
    fold.pieces[rib].outline = vec![[0.0, 0.0], [10.0, 0.0], [5.0, 0.0], [5.0, 10.0]];
    assert!(!written_flaws(&fold, "fold").is_empty());
    let mut pair = p.clone();
    let other = p
        .pieces
        .iter()
        .rposition(|x| x.kind == PieceKind::Rib && x.page == p.pieces[rib].page)
        .filter(|&o| o != rib)
        .expect("two rib pieces on a page");
    pair.pieces[rib].outline = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    pair.pieces[rib].holes.clear();
    pair.pieces[other].outline = vec![[10.0, 5.0], [20.0, 5.0], [20.0, 15.0]];
    pair.pieces[other].holes.clear();
    assert!(written_flaws(&pair, "pair")
        .iter()
        .any(|f| f.contains("meets")));
}

#[test]
fn each_rib_on_the_page_maps_back_onto_its_place_in_the_model() {
    // The cup fitted to 150 mm, its default ribs packed onto A4: every corner of a rib's outline and holes, taken
    // back through `to_model`, is the corner of the part as built in its plane (within the 0.1 µm the page is
    // written to), and lies in the plane `axis = offset` inside the mesh's box grown by the rib's border.
    let mesh = load("../examples/cup.obj", Some(150.0));
    let settings = Settings::default();
    let clearance = 0.6;
    let (ribs, _) = ribs::build(
        &mesh,
        &RibOptions {
            clearance,
            ..RibOptions::from_settings(&settings)
        },
    );
    let base = foldmold_core::generate(
        "cube.obj",
        foldmold_core::primitives::cube(20.0).to_obj("").as_bytes(),
        &Settings {
            ribs: [0, 0, 0],
            ..Settings::default()
        },
    )
    .expect("a cube unfolds")
    .pattern;
    let mut pattern = base.clone();
    pattern.pieces.clear();
    pattern.paths.clear();
    pattern.pages = 0;
    let size = settings.sheet_size().expect("a preset sheet");
    let layout = LayoutOptions {
        sheet: DVec2::new(size.width, size.height),
        margin: settings.margin,
        spacing: settings.spacing,
    };
    ribs::attach(&mut pattern, &mesh, &settings, clearance, &layout).expect("the ribs fit A4");
    let (lo, hi) = mesh.bounds();
    let mut checked = 0;
    for piece in &pattern.pieces {
        assert_eq!(piece.kind, PieceKind::Rib);
        let m = piece.to_model.expect("every rib says where it goes");
        let part = ribs
            .iter()
            .flat_map(|r| r.parts.iter().map(move |p| (r, p)))
            .find(|(_, p)| p.label == piece.id);
        let (rib, part) = part.unwrap_or_else(|| panic!("no built part {}", piece.id));
        assert_eq!(Some(rib.axis), piece.axis);
        // Its triangles in 3D cover the outline less the holes, on the rib's plane.
        let tris = ribs::piece_in_model(piece).expect("a rib with to_model has triangles");
        let ia = ribs::slice::index(rib.axis);
        let mut area3 = 0.0;
        for t in &tris {
            let [a, b, c] = t.map(glam::DVec3::from_array);
            area3 += (b - a).cross(c - a).length() / 2.0;
            for p in t {
                assert!(
                    (p[ia] - rib.offset).abs() < 1e-5,
                    "{}: {p:?} off the plane",
                    piece.id
                );
            }
        }
        let ring_area = |r: &Vec<Point2>| {
            (0..r.len())
                .map(|k| {
                    let (a, b) = (r[k], r[(k + 1) % r.len()]);
                    a[0] * b[1] - b[0] * a[1]
                })
                .sum::<f64>()
                .abs()
                / 2.0
        };
        let flat = ring_area(&piece.outline) - piece.holes.iter().map(ring_area).sum::<f64>();
        assert!(
            (area3 - flat).abs() < 1e-3 * flat.max(1.0),
            "{}: the triangles cover {area3} mm², the piece {flat} mm²",
            piece.id
        );
        let rings = std::iter::once(&piece.outline).chain(piece.holes.iter());
        assert_eq!(rings.clone().count(), part.contours.len(), "{}", piece.id);
        for (ring, built) in rings.zip(&part.contours) {
            assert_eq!(ring.len(), built.len(), "{}", piece.id);
            for (p, q) in ring.iter().zip(built) {
                let u = m[0] * p[0] + m[1] * p[1] + m[2];
                let v = m[3] * p[0] + m[4] * p[1] + m[5];
                assert!(
                    (u - q[0]).abs() < 1e-3 && (v - q[1]).abs() < 1e-3,
                    "{}: page {p:?} maps to ({u}, {v}), built at {q:?}",
                    piece.id
                );
                let (iu, iv) = ribs::slice::frame(rib.axis);
                let border = 60.0;
                assert!(
                    u > lo[iu] - border
                        && u < hi[iu] + border
                        && v > lo[iv] - border
                        && v < hi[iv] + border,
                    "{}: ({u}, {v}) is far outside the model",
                    piece.id
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 100, "only {checked} corners");
}
