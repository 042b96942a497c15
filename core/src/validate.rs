//! The validity rules of `foldmold.pattern/1` (the end of `pattern-format.md`), as a checker.
//!
//! Used by the test suite on every pattern it makes, and by anyone who receives a pattern from outside.
//! Tolerances follow the format: corner distances within 0.05 mm or 0.1 %; geometric tests allow 2 µm for the
//! 0.1 µm rounding of page coordinates, except for the outlines and holes: those must be simple polygons in the
//! coordinates exactly as given (see [`crate::rings`]), as GEOS's validity test judges them.

use crate::geom::{signed_area2, Aabb};
use crate::pattern::{PathKind, Pattern, PieceKind};
use crate::rings::{self, Meeting};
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

/// Whether a point lies inside a closed polygon or within `slack` of its boundary.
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

/// Where a fault is, for a message.
fn at(q: DVec2) -> String {
    format!("({:.4}, {:.4})", q.x, q.y)
}

/// Outlines and holes: each a simple polygon in the coordinates as given (exact predicates: no crossing, no
/// touching, no spike), holes inside their outline and apart from it and from each other, pieces apart, every
/// outline inside the sheet less its margin and around its faces.
fn outlines(p: &Pattern, out: &mut Vec<String>) {
    let m = p.sheet.margin;
    let (lo, hi) = (
        DVec2::splat(m - SLACK_MM),
        DVec2::new(p.sheet.width - m + SLACK_MM, p.sheet.height - m + SLACK_MM),
    );
    for piece in &p.pieces {
        if piece.page >= p.pages {
            out.push(format!(
                "piece {} is on page {} of {}",
                piece.id, piece.page, p.pages
            ));
        }
        let outline = v2(&piece.outline);
        if outline
            .iter()
            .any(|q| q.x < lo.x || q.y < lo.y || q.x > hi.x || q.y > hi.y)
        {
            out.push(format!(
                "piece {} leaves the sheet less its margin",
                piece.id
            ));
        }
        if let Some(d) = rings::degenerate(&outline) {
            out.push(format!(
                "the outline of piece {} {}",
                piece.id,
                degenerate_words(d)
            ));
            continue;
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
        for (k, hole) in piece.holes.iter().enumerate() {
            if let Some(d) = rings::degenerate(&v2(hole)) {
                out.push(format!(
                    "hole {k} of piece {} {} (a slit is an open cut path, not a hole)",
                    piece.id,
                    degenerate_words(d)
                ));
            }
        }
    }
    for page in used_pages(p) {
        // The page's rings: each piece's outline, then its holes; (piece, hole number or None).
        let mut owner: Vec<(usize, Option<usize>)> = Vec::new();
        let mut rings_on: Vec<Vec<DVec2>> = Vec::new();
        for (i, piece) in p.pieces.iter().enumerate().filter(|(_, x)| x.page == page) {
            owner.push((i, None));
            rings_on.push(v2(&piece.outline));
            for (k, h) in piece.holes.iter().enumerate() {
                owner.push((i, Some(k)));
                rings_on.push(v2(h));
            }
        }
        let refs: Vec<&[DVec2]> = rings_on.iter().map(Vec::as_slice).collect();
        let name = |r: usize| {
            let (i, hole) = owner[r];
            match hole {
                None => format!("the outline of piece {}", p.pieces[i].id),
                Some(k) => format!("hole {k} of piece {}", p.pieces[i].id),
            }
        };
        let mut reported = std::collections::BTreeSet::new();
        for f in rings::faults(&refs, 1000) {
            if !reported.insert((f.a, f.b)) || reported.len() > 20 {
                continue;
            }
            let (pa, pb) = (owner[f.a].0, owner[f.b].0);
            out.push(match f.kind {
                Meeting::Spike => format!(
                    "{} turns straight back on itself at {} (a zero-width spike or slit)",
                    name(f.a),
                    at(f.at)
                ),
                kind => {
                    let verb = if kind == Meeting::Cross {
                        "crosses"
                    } else {
                        "touches"
                    };
                    if f.a == f.b {
                        format!("{} {verb} itself at {}", name(f.a), at(f.at))
                    } else if pa == pb {
                        format!("{} {verb} {} at {}", name(f.a), name(f.b), at(f.at))
                    } else {
                        format!(
                            "pieces {} and {} {} at {}",
                            p.pieces[pa].id,
                            p.pieces[pb].id,
                            if kind == Meeting::Cross {
                                "cross"
                            } else {
                                "touch"
                            },
                            at(f.at)
                        )
                    }
                }
            });
        }
        // Nesting, exact; with no two rings meeting, one corner of a ring tells where all of it is.
        let usable: Vec<usize> = (0..rings_on.len())
            .filter(|&r| rings::degenerate(&rings_on[r]).is_none())
            .collect();
        for &r in &usable {
            let (piece, hole) = owner[r];
            let q = rings_on[r][0];
            if hole.is_some() {
                let outline = usable
                    .iter()
                    .find(|&&s| owner[s] == (piece, None))
                    .map(|&s| &rings_on[s]);
                if outline.is_some_and(|o| !rings::strictly_inside(q, o)) {
                    out.push(format!("{} lies outside its outline", name(r)));
                }
                for &s in &usable {
                    if s != r
                        && owner[s].0 == piece
                        && owner[s].1.is_some()
                        && rings::strictly_inside(q, &rings_on[s])
                    {
                        out.push(format!("{} lies inside {}", name(r), name(s)));
                    }
                }
                continue;
            }
            for &s in &usable {
                let (other, other_hole) = owner[s];
                if other == piece
                    || other_hole.is_some()
                    || !rings::strictly_inside(q, &rings_on[s])
                {
                    continue;
                }
                // Inside another piece, and not inside one of its holes (a piece cut from a hole's waste).
                let in_hole = usable.iter().any(|&h| {
                    owner[h].0 == other
                        && owner[h].1.is_some()
                        && rings::strictly_inside(q, &rings_on[h])
                });
                if !in_hole {
                    out.push(format!(
                        "piece {} lies inside piece {}",
                        p.pieces[piece].id, p.pieces[other].id
                    ));
                }
            }
        }
    }
}

fn degenerate_words(d: rings::Degenerate) -> String {
    match d {
        rings::Degenerate::TooFewPoints(n) => {
            format!("has {n} distinct point(s): a closed polygon needs at least 3")
        }
        rings::Degenerate::NoArea => "has all its points on one line: it encloses nothing".into(),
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
