//! The validity rules of `foldmold.pattern/1` (the end of `pattern-format.md`), as a checker.
//!
//! Used by the test suite on every pattern it makes, and by anyone who receives a pattern from outside.
//! Tolerances follow the format: corner distances within 0.05 mm or 0.1 %; geometric tests allow 2 µm for the
//! 0.1 µm rounding of page coordinates.

use crate::geom::{orient, signed_area2, Aabb};
use crate::pattern::{PathKind, Pattern, PieceKind};
use glam::{DVec2, DVec3};
use std::collections::HashMap;

/// Slack for geometric tests on rounded coordinates, mm.
pub const SLACK_MM: f64 = 2e-3;

/// Every rule the pattern breaks, in plain words (empty when valid).
pub fn check(p: &Pattern) -> Vec<String> {
    let mut out = Vec::new();
    congruence_and_winding(p, &mut out);
    faces_do_not_overlap(p, &mut out);
    outlines(p, &mut out);
    paths(p, &mut out);
    out
}

/// Checks that the flat faces add up to `expected_mm2` (the mesh's surface area × scale²) within 0.1 %.
pub fn check_area(p: &Pattern, expected_mm2: f64) -> Option<String> {
    let flat: f64 = p
        .pieces
        .iter()
        .flat_map(|x| &x.faces)
        .map(|f| signed_area2(&v2(&f.uv)).abs() * 0.5)
        .sum();
    ((flat - expected_mm2).abs() > 1e-3 * expected_mm2.max(1e-9)).then(|| {
        format!("the faces' flat area is {flat:.3} mm² but the surface's is {expected_mm2:.3} mm²")
    })
}

/// The total area of the faces' `xyz` polygons, mm²: what the flat area equals when the surface was offset
/// (`mesh.offset` > 0) or its resolution changed; pass it to [`check_area`].
pub fn xyz_area(p: &Pattern) -> f64 {
    p.pieces
        .iter()
        .flat_map(|x| &x.faces)
        .map(|f| {
            let pts: Vec<DVec3> = f.xyz.iter().map(|q| DVec3::from(*q)).collect();
            crate::mesh::newell(&pts).length() * 0.5
        })
        .sum()
}

fn v2(points: &[[f64; 2]]) -> Vec<DVec2> {
    points.iter().map(|p| DVec2::new(p[0], p[1])).collect()
}

fn congruence_and_winding(p: &Pattern, out: &mut Vec<String>) {
    let mut sign = 0.0f64;
    for piece in &p.pieces {
        for (k, f) in piece.faces.iter().enumerate() {
            if f.uv.len() != f.xyz.len() || f.uv.len() < 3 {
                out.push(format!(
                    "piece {} face {k}: {} uv corners for {} xyz corners",
                    piece.id,
                    f.uv.len(),
                    f.xyz.len()
                ));
                continue;
            }
            let uv = v2(&f.uv);
            let xyz: Vec<DVec3> = f.xyz.iter().map(|q| DVec3::from(*q)).collect();
            for i in 0..uv.len() {
                for j in i + 1..uv.len() {
                    let (d2, d3) = (uv[i].distance(uv[j]), xyz[i].distance(xyz[j]));
                    if (d2 - d3).abs() > 0.05f64.max(1e-3 * d3) {
                        out.push(format!(
                            "piece {} face {k} (source {}): corners {i}–{j} are {d2:.4} mm apart flat but {d3:.4} mm in the model",
                            piece.id, f.source
                        ));
                    }
                }
            }
            let a = signed_area2(&uv);
            if sign == 0.0 {
                sign = a.signum();
            } else if a.signum() != sign {
                out.push(format!(
                    "piece {} face {k} (source {}) is mirrored: it winds the other way",
                    piece.id, f.source
                ));
            }
        }
    }
}

/// A convex polygon shrunk inward by `d` mm (toward its centroid).
fn inset(poly: &[DVec2], d: f64) -> Vec<DVec2> {
    let c = poly.iter().copied().sum::<DVec2>() / poly.len() as f64;
    poly.iter()
        .map(|q| {
            let r = q.distance(c);
            if r <= d {
                c
            } else {
                c + (*q - c) * ((r - d) / r)
            }
        })
        .collect()
}

/// The pages that hold pieces, in order (a pattern from outside may declare any number of pages).
fn used_pages(p: &Pattern) -> std::collections::BTreeSet<usize> {
    p.pieces.iter().map(|x| x.page).collect()
}

/// Most grid cells across the items of one page: coordinates far off the sheet (possible in a pattern from
/// outside) make the cells coarser instead of too many to visit.
const MAX_CELLS_ACROSS: f64 = 256.0;

/// `base`, or coarser so the boxes' span has at most [`MAX_CELLS_ACROSS`] cells a side.
fn cell_size<'a>(base: f64, boxes: impl Iterator<Item = &'a Aabb>) -> f64 {
    let mut all = Aabb::EMPTY;
    for b in boxes {
        all.add(b.min);
        all.add(b.max);
    }
    let span = all.size().max_element();
    if span.is_finite() {
        base.max(span / MAX_CELLS_ACROSS)
    } else {
        f64::MAX
    }
}

fn faces_do_not_overlap(p: &Pattern, out: &mut Vec<String>) {
    for page in used_pages(p) {
        let mut polys: Vec<(String, Vec<DVec2>)> = Vec::new();
        for piece in p.pieces.iter().filter(|x| x.page == page) {
            for (k, f) in piece.faces.iter().enumerate() {
                let mut q = inset(&v2(&f.uv), SLACK_MM);
                if signed_area2(&q) < 0.0 {
                    q.reverse();
                }
                polys.push((format!("piece {} face {k}", piece.id), q));
            }
        }
        let boxes: Vec<Aabb> = polys
            .iter()
            .map(|(_, q)| Aabb::of(q.iter().copied()))
            .collect();
        let cell = cell_size(10.0, boxes.iter());
        let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (i, b) in boxes.iter().enumerate() {
            for c in cells(b, cell) {
                grid.entry(c).or_default().push(i);
            }
        }
        let mut reported = 0;
        let mut pairs = std::collections::HashSet::new();
        for list in grid.values() {
            for (x, &i) in list.iter().enumerate() {
                for &j in &list[x + 1..] {
                    if pairs.insert((i.min(j), i.max(j)))
                        && crate::geom::convex_overlap(&polys[i].1, &polys[j].1)
                        && reported < 10
                    {
                        reported += 1;
                        out.push(format!(
                            "page {page}: {} overlaps {}",
                            polys[i].0, polys[j].0
                        ));
                    }
                }
            }
        }
    }
}

fn cells(b: &Aabb, cell: f64) -> impl Iterator<Item = (i64, i64)> {
    b.cells(cell)
}

/// Whether two segments cross at a point interior to both (touching is not crossing).
fn proper_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    o1 * o2 < 0.0 && o3 * o4 < 0.0
}

/// Distance from a point to a closed polygon's boundary, and whether it is inside.
fn inside_or_near(q: DVec2, poly: &[DVec2], slack: f64) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let ab = b - a;
        let t = ((q - a).dot(ab) / ab.length_squared().max(1e-300)).clamp(0.0, 1.0);
        if (a + ab * t).distance(q) <= slack {
            return true;
        }
        if (a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

fn outlines(p: &Pattern, out: &mut Vec<String>) {
    let m = p.sheet.margin;
    let (lo, hi) = (
        DVec2::splat(m - SLACK_MM),
        DVec2::new(p.sheet.width - m + SLACK_MM, p.sheet.height - m + SLACK_MM),
    );
    let mut rings: Vec<(usize, String, Vec<DVec2>)> = Vec::new();
    // Every piece's holes: the ring of its outline in `rings`, and the hole.
    let mut holes: Vec<(usize, Vec<DVec2>)> = Vec::new();
    for piece in &p.pieces {
        if piece.page >= p.pages {
            out.push(format!(
                "piece {} is on page {} of {}",
                piece.id, piece.page, p.pages
            ));
        }
        let outline = v2(&piece.outline);
        if outline.len() < 3 {
            out.push(format!(
                "piece {} has an outline of {} points",
                piece.id,
                outline.len()
            ));
            continue;
        }
        if outline
            .iter()
            .any(|q| q.x < lo.x || q.y < lo.y || q.x > hi.x || q.y > hi.y)
        {
            out.push(format!(
                "piece {} leaves the sheet less its margin",
                piece.id
            ));
        }
        if piece.kind == PieceKind::Island {
            for f in &piece.faces {
                for q in v2(&f.uv) {
                    if !inside_or_near(q, &outline, SLACK_MM) {
                        out.push(format!(
                            "piece {}: a corner of face {} lies outside its outline",
                            piece.id, f.source
                        ));
                        break;
                    }
                }
            }
        }
        rings.push((piece.page, piece.id.clone(), outline));
        for hole in &piece.holes {
            if hole.len() >= 3 {
                holes.push((rings.len() - 1, v2(hole)));
            }
        }
    }
    // Self-crossings and crossings between outlines and holes, on a grid of segments. Ring `r` is outline `r`
    // below `rings.len()`, else hole `r - rings.len()`.
    let piece_of = |r: usize| {
        if r < rings.len() {
            r
        } else {
            holes[r - rings.len()].0
        }
    };
    for page in used_pages(p) {
        let mut segs: Vec<(usize, DVec2, DVec2)> = Vec::new();
        let all = rings
            .iter()
            .map(|(pg, _, ring)| (*pg, ring))
            .chain(holes.iter().map(|(r, ring)| (rings[*r].0, ring)));
        for (r, (pg, ring)) in all.enumerate() {
            if pg == page {
                for i in 0..ring.len() {
                    segs.push((r, ring[i], ring[(i + 1) % ring.len()]));
                }
            }
        }
        let boxes: Vec<Aabb> = segs.iter().map(|(_, a, b)| Aabb::of([*a, *b])).collect();
        let cell = cell_size(5.0, boxes.iter());
        let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (s, b) in boxes.iter().enumerate() {
            for c in cells(b, cell) {
                grid.entry(c).or_default().push(s);
            }
        }
        let mut found = std::collections::BTreeSet::new();
        for list in grid.values() {
            for (x, &i) in list.iter().enumerate() {
                for &j in &list[x + 1..] {
                    let (si, sj) = (&segs[i], &segs[j]);
                    if proper_cross(si.1, si.2, sj.1, sj.2) {
                        found.insert((si.0.min(sj.0), si.0.max(sj.0)));
                    }
                }
            }
        }
        for (a, b) in found.into_iter().take(10) {
            let (pa, pb) = (piece_of(a), piece_of(b));
            let id = &rings[pa].1;
            out.push(match (a == b, pa == pb, a < rings.len(), b < rings.len()) {
                (true, _, true, _) => format!("the outline of piece {id} crosses itself"),
                (true, _, false, _) => format!("a hole of piece {id} crosses itself"),
                (false, true, true, _) | (false, true, _, true) => {
                    format!("a hole of piece {id} crosses its outline")
                }
                (false, true, false, false) => format!("two holes of piece {id} cross"),
                (false, false, ..) => {
                    format!("the outlines of pieces {} and {} cross", id, rings[pb].1)
                }
            });
        }
        // One outline wholly inside another.
        let on_page: Vec<&(usize, String, Vec<DVec2>)> =
            rings.iter().filter(|r| r.0 == page).collect();
        for a in &on_page {
            for b in &on_page {
                if a.1 != b.1
                    && inside_or_near(a.2[0], &b.2, -1.0)
                    && Aabb::of(a.2.iter().copied()).size().x > 0.0
                {
                    let inside_hole = p.pieces.iter().find(|x| x.id == b.1).is_some_and(|x| {
                        x.holes
                            .iter()
                            .any(|h| inside_or_near(a.2[0], &v2(h), SLACK_MM))
                    });
                    if !inside_hole {
                        out.push(format!("piece {} lies inside piece {}", a.1, b.1));
                    }
                }
            }
        }
    }
}

fn paths(p: &Pattern, out: &mut Vec<String>) {
    let key = |pts: &[[f64; 2]]| {
        let mut v: Vec<(i64, i64)> = pts
            .iter()
            .map(|q| ((q[0] * 1e3).round() as i64, (q[1] * 1e3).round() as i64))
            .collect();
        v.sort_unstable();
        v
    };
    let cuts: Vec<(usize, Vec<(i64, i64)>)> = p
        .paths
        .iter()
        .filter(|x| x.kind == PathKind::Cut && x.closed)
        .map(|x| (x.page, key(&x.points)))
        .collect();
    for piece in &p.pieces {
        for (what, ring) in std::iter::once(("outline", &piece.outline))
            .chain(piece.holes.iter().map(|h| ("hole", h)))
        {
            let k = key(ring);
            if !cuts.iter().any(|c| c.0 == piece.page && c.1 == k) {
                out.push(format!(
                    "piece {}: no closed cut path follows its {what}",
                    piece.id
                ));
            }
        }
    }
    for (i, path) in p.paths.iter().enumerate() {
        if path.kind == PathKind::Cut {
            continue;
        }
        let Some(piece) = path
            .piece
            .as_ref()
            .and_then(|id| p.pieces.iter().find(|x| &x.id == id))
        else {
            out.push(format!(
                "path {i} ({}) belongs to no piece",
                path.kind.as_str()
            ));
            continue;
        };
        let outline = v2(&piece.outline);
        if path.page != piece.page
            || path
                .points
                .iter()
                .any(|q| !inside_or_near(DVec2::new(q[0], q[1]), &outline, SLACK_MM))
        {
            out.push(format!(
                "path {i} ({}) leaves its piece {}",
                path.kind.as_str(),
                piece.id
            ));
        }
    }
}
