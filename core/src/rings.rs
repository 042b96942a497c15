//! Exact simplicity of closed polygons ("rings"): where rings cross, touch or fold back on themselves, judged with
//! exact orientation predicates on the coordinates as given (so on the rounded numbers of a written pattern,
//! the test GEOS's validity check makes).
//!
//! A set of rings is *clean* when no two segments meet except neighbours of one ring at their shared corner, and
//! no ring turns straight back on itself (a spike: a corner whose two segments overlap). Consecutive repeated
//! points are not a fault (they are skipped); a ring of fewer than three distinct points, or of no area, is.
//! Used by [`crate::validate`] on whole pages and by the shape builder on each outline before it is written.

use crate::geom::{orient, Aabb};
use glam::DVec2;

/// How two rings (or one ring with itself) meet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Meeting {
    /// Two segments cross at a point inside both.
    Cross,
    /// Two segments touch (an end on the other, or along a common stretch) without crossing.
    Touch,
    /// A ring turns straight back at a corner: its two segments there overlap (a zero-width spike or slit).
    Spike,
}

/// One fault: ring `a`'s segment `seg_a` meets ring `b`'s segment `seg_b` (`a <= b`; for a spike, `b == a` and
/// `seg_b` is the segment after `seg_a`), near `at`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// The kind of meeting.
    pub kind: Meeting,
    /// The first ring's index.
    pub a: usize,
    /// Its segment: from point `seg_a` to the next (indices into the ring as given).
    pub seg_a: usize,
    /// The second ring's index.
    pub b: usize,
    /// Its segment.
    pub seg_b: usize,
    /// A point where they meet (a common point, or the corner of a spike).
    pub at: DVec2,
}

/// Why a ring is not a polygon at all.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Degenerate {
    /// Fewer than three distinct consecutive points.
    TooFewPoints(usize),
    /// Its points all lie on one line.
    NoArea,
}

/// A ring's problem on its own, before it meets anything: `None` when it is a polygon.
pub fn degenerate(ring: &[DVec2]) -> Option<Degenerate> {
    let pts = distinct(ring);
    if pts.len() < 3 {
        return Some(Degenerate::TooFewPoints(pts.len()));
    }
    let a = ring[pts[0]];
    let far = pts
        .iter()
        .map(|&i| ring[i])
        .max_by(|p, q| p.distance_squared(a).total_cmp(&q.distance_squared(a)))
        .unwrap_or(a);
    if pts.iter().all(|&i| orient(a, far, ring[i]) == 0.0) {
        return Some(Degenerate::NoArea);
    }
    None
}

/// The indices of a ring's points with consecutive repeats (and a last point equal to the first) left out.
fn distinct(ring: &[DVec2]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::with_capacity(ring.len());
    for (i, p) in ring.iter().enumerate() {
        if out.last().is_none_or(|&j| ring[j] != *p) {
            out.push(i);
        }
    }
    while out.len() > 1 && ring[out[0]] == ring[out[out.len() - 1]] {
        out.pop();
    }
    out
}

/// A segment of a ring: its ring, its index (the point it starts at) and its ends.
#[derive(Clone, Copy)]
struct Seg {
    ring: u32,
    /// Position among the ring's distinct points.
    k: u32,
    /// Index of the start point in the ring as given.
    index: u32,
    p: DVec2,
    q: DVec2,
}

/// Every place where the rings meet (at most `limit`, in a stable order): crossings and touches between any two
/// segments that are not neighbours in one ring, and spikes. Rings that are [`degenerate`] are skipped.
pub fn faults(rings: &[&[DVec2]], limit: usize) -> Vec<Fault> {
    let mut segs: Vec<Seg> = Vec::new();
    // Per ring: the number of distinct points (for the neighbour test).
    let mut sizes: Vec<u32> = Vec::with_capacity(rings.len());
    let mut out = Vec::new();
    for (r, ring) in rings.iter().enumerate() {
        let pts = distinct(ring);
        sizes.push(pts.len() as u32);
        if degenerate(ring).is_some() {
            continue;
        }
        let n = pts.len();
        for k in 0..n {
            let (i, j, l) = (pts[k], pts[(k + 1) % n], pts[(k + 2) % n]);
            let (a, b, c) = (ring[i], ring[j], ring[l]);
            // A spike: the corner at b turns straight back (c lies on the ray from b through a).
            if orient(a, b, c) == 0.0 && (a - b).dot(c - b) > 0.0 && out.len() < limit {
                out.push(Fault {
                    kind: Meeting::Spike,
                    a: r,
                    seg_a: i,
                    b: r,
                    seg_b: j,
                    at: b,
                });
            }
            segs.push(Seg {
                ring: r as u32,
                k: k as u32,
                index: i as u32,
                p: a,
                q: b,
            });
        }
    }
    if segs.is_empty() || out.len() >= limit {
        out.truncate(limit);
        return out;
    }
    let boxes: Vec<Aabb> = segs.iter().map(|s| Aabb::of([s.p, s.q])).collect();
    let mut all = Aabb::EMPTY;
    let mut total = 0.0;
    for (s, b) in segs.iter().zip(&boxes) {
        all.add(b.min);
        all.add(b.max);
        total += s.p.distance(s.q);
    }
    let span = all.size().max_element();
    if !span.is_finite() {
        return out;
    }
    // Cells about twice the mean segment, but never more than 1024 a side.
    let cell = (2.0 * total / segs.len() as f64)
        .max(span / 1024.0)
        .max(1e-9);
    let key = |p: DVec2| {
        (
            ((p.x - all.min.x) / cell).floor() as i64,
            ((p.y - all.min.y) / cell).floor() as i64,
        )
    };
    let mut grid: crate::fast_hash::FastMap<(i64, i64), Vec<u32>> = Default::default();
    for (i, b) in boxes.iter().enumerate() {
        let (lo, hi) = (key(b.min), key(b.max));
        for x in lo.0..=hi.0 {
            for y in lo.1..=hi.1 {
                grid.entry((x, y)).or_default().push(i as u32);
            }
        }
    }
    let mut cells: Vec<(&(i64, i64), &Vec<u32>)> = grid.iter().collect();
    cells.sort_unstable_by_key(|c| *c.0);
    let mut found = Vec::new();
    for (&cell_key, list) in cells {
        for (x, &i) in list.iter().enumerate() {
            for &j in &list[x + 1..] {
                let (si, sj) = (&segs[i as usize], &segs[j as usize]);
                let (bi, bj) = (&boxes[i as usize], &boxes[j as usize]);
                if bi.apart(bj) {
                    continue;
                }
                // Each pair once: in the cell holding the low corner of the boxes' common part.
                if key(bi.min.max(bj.min)) != cell_key {
                    continue;
                }
                if si.ring == sj.ring && neighbours(si.k, sj.k, sizes[si.ring as usize]) {
                    continue;
                }
                if let Some((kind, at)) = meet(si.p, si.q, sj.p, sj.q) {
                    let (s, t) = if (si.ring, si.index) <= (sj.ring, sj.index) {
                        (si, sj)
                    } else {
                        (sj, si)
                    };
                    found.push(Fault {
                        kind,
                        a: s.ring as usize,
                        seg_a: s.index as usize,
                        b: t.ring as usize,
                        seg_b: t.index as usize,
                        at,
                    });
                }
            }
        }
    }
    found.sort_by_key(|x| (x.a, x.seg_a, x.b, x.seg_b));
    out.extend(found);
    out.truncate(limit);
    out
}

/// Whether segments `i` and `j` of a ring of `n` segments share a corner.
fn neighbours(i: u32, j: u32, n: u32) -> bool {
    let d = i.abs_diff(j);
    d == 1 || d + 1 == n
}

/// How two segments meet, if they do, and a common point.
pub(crate) fn meet(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> Option<(Meeting, DVec2)> {
    let s = |v: f64| (v > 0.0) as i8 - (v < 0.0) as i8;
    let (o1, o2) = (s(orient(a, b, c)), s(orient(a, b, d)));
    let (o3, o4) = (s(orient(c, d, a)), s(orient(c, d, b)));
    if o1 == 0 && o2 == 0 {
        // On one line: they meet where their boxes do (the boxes of collinear segments are their extents).
        let (p, q) = (Aabb::of([a, b]), Aabb::of([c, d]));
        if p.apart(&q) {
            return None;
        }
        let lo = p.min.max(q.min);
        let hi = p.max.min(q.max);
        return Some((Meeting::Touch, (lo + hi) * 0.5));
    }
    if o1 * o2 > 0 || o3 * o4 > 0 {
        return None;
    }
    if o1 * o2 < 0 && o3 * o4 < 0 {
        // Where the lines cross (approximately: for the message only).
        let (r, t) = (b - a, d - c);
        let den = r.perp_dot(t);
        let u = if den != 0.0 {
            (c - a).perp_dot(t) / den
        } else {
            0.0
        };
        return Some((Meeting::Cross, a + r * u));
    }
    // One end lies on the other segment.
    let at = if o1 == 0 {
        c
    } else if o2 == 0 {
        d
    } else if o3 == 0 {
        a
    } else {
        b
    };
    Some((Meeting::Touch, at))
}

/// Whether `q` lies strictly inside the ring (exact: on its boundary is not inside). Even-odd rule.
pub fn strictly_inside(q: DVec2, ring: &[DVec2]) -> bool {
    let n = ring.len();
    let mut winding = 0i32;
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        let o = orient(a, b, q);
        if o == 0.0 && Aabb::of([a, b]).min.cmple(q).all() && Aabb::of([a, b]).max.cmpge(q).all() {
            return false;
        }
        if a.y <= q.y {
            if b.y > q.y && o > 0.0 {
                winding += 1;
            }
        } else if b.y <= q.y && o < 0.0 {
            winding -= 1;
        }
    }
    winding != 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> DVec2 {
        DVec2::new(x, y)
    }

    fn square(x: f64, y: f64, s: f64) -> Vec<DVec2> {
        vec![v(x, y), v(x + s, y), v(x + s, y + s), v(x, y + s)]
    }

    #[test]
    fn a_square_is_clean_and_two_apart_are_too() {
        let (a, b) = (square(0.0, 0.0, 1.0), square(2.0, 0.0, 1.0));
        assert!(faults(&[&a, &b], 10).is_empty());
        assert_eq!(degenerate(&a), None);
    }

    #[test]
    fn a_bow_tie_crosses_itself() {
        let r = [v(0.0, 0.0), v(1.0, 1.0), v(1.0, 0.0), v(0.0, 1.0)];
        let f = faults(&[&r], 10);
        assert_eq!(f.len(), 1, "{f:?}");
        assert_eq!(f[0].kind, Meeting::Cross);
        assert!((f[0].at - v(0.5, 0.5)).length() < 1e-12);
    }

    #[test]
    fn a_ring_through_one_point_twice_touches_itself() {
        // Two squares joined at the corner (1, 1): a figure eight.
        let r = [
            v(0.0, 0.0),
            v(1.0, 0.0),
            v(1.0, 1.0),
            v(2.0, 1.0),
            v(2.0, 2.0),
            v(1.0, 2.0),
            v(1.0, 1.0),
            v(0.0, 1.0),
        ];
        let f = faults(&[&r], 10);
        assert!(!f.is_empty());
        assert!(
            f.iter()
                .all(|x| x.kind == Meeting::Touch && x.at == v(1.0, 1.0)),
            "{f:?}"
        );
    }

    #[test]
    fn a_slit_out_and_back_is_a_spike() {
        let r = [
            v(0.0, 0.0),
            v(2.0, 0.0),
            v(2.0, 1.0),
            v(1.0, 1.0),
            v(1.0, 3.0),
            v(1.0, 1.0),
            v(0.0, 1.0),
        ];
        let f = faults(&[&r], 10);
        assert!(
            f.iter()
                .any(|x| x.kind == Meeting::Spike && x.at == v(1.0, 3.0)),
            "{f:?}"
        );
    }

    #[test]
    fn rings_that_share_a_corner_or_an_edge_touch() {
        let (a, b) = (square(0.0, 0.0, 1.0), square(1.0, 1.0, 1.0));
        let f = faults(&[&a, &b], 10);
        assert!(
            !f.is_empty()
                && f.iter()
                    .all(|x| x.kind == Meeting::Touch && (x.a, x.b) == (0, 1))
        );
        let c = square(1.0, 0.25, 0.5);
        assert!(faults(&[&a, &c], 10)
            .iter()
            .all(|x| x.kind == Meeting::Touch));
        assert!(!faults(&[&a, &c], 10).is_empty());
    }

    #[test]
    fn a_crossing_only_one_ulp_deep_is_found() {
        // The second square's corner lies a hair inside the first's right edge.
        let x = 1.0 - f64::EPSILON;
        let (a, b) = (
            square(0.0, 0.0, 1.0),
            vec![v(x, 0.5), v(3.0, 0.4), v(3.0, 0.6)],
        );
        let f = faults(&[&a, &b], 10);
        assert!(f.iter().any(|x| x.kind == Meeting::Cross), "{f:?}");
    }

    #[test]
    fn repeated_points_are_skipped_and_two_point_rings_are_degenerate() {
        let mut a = square(0.0, 0.0, 1.0);
        a.insert(1, a[0]);
        a.push(a[0]);
        assert!(faults(&[&a], 10).is_empty());
        assert_eq!(
            degenerate(&[v(0.0, 0.0), v(1.0, 0.0)]),
            Some(Degenerate::TooFewPoints(2))
        );
        assert_eq!(
            degenerate(&[v(0.0, 0.0), v(1.0, 0.0), v(3.0, 0.0)]),
            Some(Degenerate::NoArea)
        );
    }

    #[test]
    fn inside_is_exact_and_the_boundary_is_not_inside() {
        let a = square(0.0, 0.0, 1.0);
        assert!(strictly_inside(v(0.5, 0.5), &a));
        assert!(!strictly_inside(v(1.0, 0.5), &a));
        assert!(!strictly_inside(v(1.5, 0.5), &a));
        assert!(strictly_inside(v(1.0 - f64::EPSILON, 0.5), &a));
    }
}
