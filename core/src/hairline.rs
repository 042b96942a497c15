//! Outlines that run back along themselves with no paper between, split into an outline, holes and slits.
//!
//! An island cut open along a seam to reach a hole in it (an anchor's eye, the inside of a ring) has one
//! boundary loop that walks out along the cut and back along its other side. A CAD mesh's T-junction (one
//! face's long edge against a row of shorter edges it is not joined to) does the same along the long edge. The
//! two passes are one line: cut as one ring, the cutter goes over it twice and, once the pattern's coordinates
//! are rounded, the two passes cross. Such a stretch is cut once, as a slit, and the ring it held together
//! comes apart into the outline and the holes it reached: the paper is the same, and the cuts are simple
//! polygons and open paths.
//!
//! Notches that are narrow but open (sides apart by more than a hairline) are [`crate::notch`]'s to zip; this
//! works on the finished ring, tabs included.

use crate::geom::signed_area2;
use crate::notch::HAIRLINE_MM;
use glam::DVec2;

/// A ring taken apart at its hairline stretches.
#[derive(Debug, Clone, PartialEq)]
pub struct Split {
    /// The loops left. Split from an outline: the outline first, then the holes it reached. Split from a hole:
    /// holes.
    pub rings: Vec<Vec<DVec2>>,
    /// The stretches that were walked twice, each to be cut once: open polylines.
    pub slits: Vec<Vec<DVec2>>,
}

/// Splits a closed ring where it runs back along itself within [`HAIRLINE_MM`]: two edges that are not
/// neighbours, antiparallel and overlapping by more than that. (Neighbours that turn straight back, a spike,
/// are left to the outline's clean-up, which opens them: a spike can be the tip of a needle face, and cutting
/// it off would cut paper off the face.)
///
/// `outline` says whether the ring is a piece's outline (the split must leave exactly one loop turning its
/// way, which stays the outline; loops turning the other way are holes) or a hole (every loop left must turn
/// its way). `None` when the ring has no such stretch, or when splitting it would not leave that: a piece that
/// hung together only by a hairline is left as it is.
pub fn split(ring: &[DVec2], outline: bool) -> Option<Split> {
    let first = find_pair(ring)?;
    let sign = signed_area2(ring).signum();
    let (a, b, slit) = cut(ring, &first);
    let mut work = vec![a, b];
    let mut done: Vec<Vec<DVec2>> = Vec::new();
    let mut segments: Vec<[DVec2; 2]> = vec![slit];
    // Each cut takes more than a hairline of doubled length away, so this is never reached on a real ring.
    let mut budget = 4 * ring.len() + 16;
    while let Some(r) = work.pop() {
        let pair = if budget > 0 { find_pair(&r) } else { None };
        match pair {
            Some(p) => {
                budget -= 1;
                let (a, b, slit) = cut(&r, &p);
                work.push(a);
                work.push(b);
                segments.push(slit);
            }
            None => done.push(r),
        }
    }
    let (mut same, mut other) = (Vec::new(), Vec::new());
    for r in done {
        let r = dedup(r);
        if r.len() < 3 {
            // Out to a point and back (what is left of a spike between two cuts): cut once.
            if let [a, b] = r[..] {
                segments.push([a, b]);
            }
            continue;
        }
        if let Some(cuts) = crate::shape::hole_as_slits(&r) {
            // Nothing left inside it: a hair-thin loop the pairs did not catch; its edges are cut once.
            segments.extend(cuts.iter().flat_map(|c| c.windows(2).map(|w| [w[0], w[1]])));
            continue;
        }
        if signed_area2(&r).signum() == sign {
            same.push(r);
        } else {
            other.push(r);
        }
    }
    let fits = if outline {
        same.len() == 1
    } else {
        other.is_empty() && !same.is_empty()
    };
    if !fits {
        return None;
    }
    same.extend(other);
    Some(Split {
        rings: same,
        slits: chain(segments),
    })
}

/// Two edges that run back along each other: `e` < `f`, and the ends of the stretch they share, on each.
#[derive(Debug, Clone, Copy)]
struct Pair {
    e: usize,
    f: usize,
    /// On edge `e`, where the shared stretch starts and ends (in `e`'s direction).
    e1: DVec2,
    e2: DVec2,
    /// On edge `f`, where it starts and ends (in `f`'s direction: `f1` is by `e2`, `f2` by `e1`).
    f1: DVec2,
    f2: DVec2,
}

/// The stretch edges `e` and `f` of the ring share, if they run back along each other for more than a hairline.
fn overlap(ring: &[DVec2], e: usize, f: usize) -> Option<Pair> {
    let n = ring.len();
    let (p, q) = (ring[e], ring[(e + 1) % n]);
    let (r, s) = (ring[f], ring[(f + 1) % n]);
    let len = p.distance(q);
    let d = s - r;
    // Edges no longer than the distance between two sides (a loop's closing step across them) are no stretch.
    if len <= HAIRLINE_MM || d.length() <= HAIRLINE_MM {
        return None;
    }
    let u = (q - p) / len;
    let (tr, ts) = ((r - p).dot(u), (s - p).dot(u));
    if ts >= tr {
        return None;
    }
    let (lo, hi) = (ts.max(0.0), tr.min(len));
    if hi - lo <= HAIRLINE_MM {
        return None;
    }
    // Where the stretch ends at a corner, the corner itself (not a copy a rounding error away).
    let on_e = |t: f64| {
        if t == 0.0 {
            p
        } else if t == len {
            q
        } else {
            p + u * t
        }
    };
    let on_f = |t: f64| {
        if t == tr {
            r
        } else if t == ts {
            s
        } else {
            r + d * ((tr - t) / (tr - ts))
        }
    };
    let (e1, e2) = (on_e(lo), on_e(hi));
    let (f1, f2) = (on_f(hi), on_f(lo));
    (e1.distance(f2) <= HAIRLINE_MM && e2.distance(f1) <= HAIRLINE_MM).then_some(Pair {
        e,
        f,
        e1,
        e2,
        f1,
        f2,
    })
}

/// The first pair of edges of the ring (lowest `e`, then lowest `f`) that run back along each other.
fn find_pair(ring: &[DVec2]) -> Option<Pair> {
    let n = ring.len();
    if n < 3 {
        return None;
    }
    let mut lengths: Vec<f64> = (0..n)
        .map(|i| ring[i].distance(ring[(i + 1) % n]))
        .collect();
    lengths.sort_unstable_by(f64::total_cmp);
    let size = lengths[n / 2].max(0.05);
    let cell = |p: DVec2| ((p.x / size).floor() as i64, (p.y / size).floor() as i64);
    let cells_of = |i: usize| {
        let (p, q) = (ring[i], ring[(i + 1) % n]);
        let grow = DVec2::splat(HAIRLINE_MM);
        let (a, b) = (cell(p.min(q) - grow), cell(p.max(q) + grow));
        (a.0..=b.0).flat_map(move |x| (a.1..=b.1).map(move |y| (x, y)))
    };
    let mut grid: crate::fast_hash::FastMap<(i64, i64), Vec<usize>> = Default::default();
    for i in 0..n {
        for c in cells_of(i) {
            grid.entry(c).or_default().push(i);
        }
    }
    (0..n).find_map(|e| {
        let mut candidates: Vec<usize> = cells_of(e)
            .filter_map(|c| grid.get(&c))
            .flatten()
            .copied()
            .filter(|&f| f > e + 1 && !(e == 0 && f == n - 1))
            .collect();
        candidates.sort_unstable();
        candidates.dedup();
        candidates.into_iter().find_map(|f| overlap(ring, e, f))
    })
}

/// Takes the shared stretch of a pair out of the ring: the two loops it held together and the slit along its
/// middle (from the stretch's end by `e`'s start to the end by `e`'s end). The loops keep every point of the
/// ring where it was (each face corner stays where the faces put it), with the stretch's ends added on each
/// edge; each loop closes across the few micrometres between the two sides.
fn cut(ring: &[DVec2], pair: &Pair) -> (Vec<DVec2>, Vec<DVec2>, [DVec2; 2]) {
    let n = ring.len();
    let (e, f) = (pair.e, pair.f);
    // From the stretch's far end on e along the ring to edge f, to the stretch's end on f.
    let mut a = vec![pair.e2];
    a.extend_from_slice(&ring[e + 1..=f]);
    a.push(pair.f1);
    // From the stretch's start on f round to edge e, to the stretch's start on e.
    let mut b = vec![pair.f2];
    b.extend((f + 1..n).chain(0..=e).map(|i| ring[i]));
    b.push(pair.e1);
    let mid = |p: DVec2, q: DVec2| (p + q) * 0.5;
    (a, b, [mid(pair.e1, pair.f2), mid(pair.e2, pair.f1)])
}

/// Drops every point within a hairline of the one kept before it (and the last if it is that near the first).
fn dedup(ring: Vec<DVec2>) -> Vec<DVec2> {
    let mut out: Vec<DVec2> = Vec::with_capacity(ring.len());
    for p in ring {
        if out.last().is_none_or(|q| q.distance(p) > HAIRLINE_MM) {
            out.push(p);
        }
    }
    while out.len() > 1 && out[0].distance(out[out.len() - 1]) <= HAIRLINE_MM {
        out.pop();
    }
    out
}

/// Joins segments that meet end to end (within [`HAIRLINE_MM`]) into polylines.
fn chain(mut segments: Vec<[DVec2; 2]>) -> Vec<Vec<DVec2>> {
    let near = |a: DVec2, b: DVec2| a.distance(b) <= HAIRLINE_MM;
    let mut out = Vec::new();
    while let Some([a, b]) = segments.pop() {
        let mut line = std::collections::VecDeque::from([a, b]);
        loop {
            let (head, tail) = (line[0], line[line.len() - 1]);
            let Some(k) = segments.iter().position(|s| {
                near(s[0], tail) || near(s[1], tail) || near(s[0], head) || near(s[1], head)
            }) else {
                break;
            };
            let [s0, s1] = segments.swap_remove(k);
            if near(s0, tail) {
                line.push_back(s1);
            } else if near(s1, tail) {
                line.push_back(s0);
            } else if near(s1, head) {
                line.push_front(s0);
            } else {
                line.push_front(s1);
            }
        }
        out.push(line.into_iter().collect());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(points: &[[f64; 2]]) -> Vec<DVec2> {
        points.iter().map(|p| DVec2::from_array(*p)).collect()
    }

    /// Whether no two edges of the ring that are not neighbours meet, and neighbours meet only at their corner.
    fn simple(ring: &[DVec2]) -> bool {
        let rings = [ring];
        crate::rings::faults(&rings, 1).is_empty()
    }

    #[test]
    fn a_square_with_a_hole_reached_by_a_cut_becomes_an_outline_a_hole_and_a_slit() {
        // A 10 mm square (counter-clockwise) whose boundary walks in from (5, 0) to the 4 mm hole's corner
        // (5, 3) and back: the island of a ring of faces cut open at one seam.
        let ring = v(&[
            [0.0, 0.0],
            [5.0, 0.0],
            [5.0, 3.0],
            [3.0, 3.0],
            [3.0, 7.0],
            [7.0, 7.0],
            [7.0, 3.0],
            [5.0, 3.0],
            [5.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
        ]);
        assert!(!simple(&ring), "the ring as it was walks the cut twice");
        let s = split(&ring, true).expect("a hairline stretch");
        assert_eq!(s.rings.len(), 2);
        let (outline, hole) = (&s.rings[0], &s.rings[1]);
        assert!((signed_area2(outline) * 0.5 - 100.0).abs() < 1e-9);
        assert!(
            (signed_area2(hole) * 0.5 + 16.0).abs() < 1e-9,
            "the hole turns the other way"
        );
        assert!(simple(outline) && simple(hole));
        assert_eq!(s.slits, vec![v(&[[5.0, 0.0], [5.0, 3.0]])]);
    }

    #[test]
    fn a_long_edge_against_a_row_of_short_ones_is_cut_once() {
        // A T-junction: the lower face's long edge runs back from (8, 2) to (0, 2), and the upper faces' three
        // short edges run forward over its first 3 mm before the outline turns up.
        let ring = v(&[
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 2.0],
            [8.0, 2.0],
            [0.0, 2.0],
            [1.0, 2.0],
            [2.0, 2.0],
            [3.0, 2.0],
            [3.0, 5.0],
            [-2.0, 5.0],
            [-2.0, 0.0],
        ]);
        assert!(!simple(&ring));
        let s = split(&ring, true).expect("a hairline stretch");
        assert_eq!(s.rings.len(), 1);
        assert!(simple(&s.rings[0]));
        // The paper is all there: the lower 10 × 2, the upper 5 × 3 and the 2 × 2 at the lower left.
        assert!((signed_area2(&s.rings[0]).abs() * 0.5 - (20.0 + 15.0 + 4.0)).abs() < 1e-9);
        assert_eq!(s.slits.len(), 1);
        let slit = &s.slits[0];
        let ends = [slit[0], slit[slit.len() - 1]];
        assert!(ends.contains(&DVec2::new(0.0, 2.0)) && ends.contains(&DVec2::new(3.0, 2.0)));
    }

    #[test]
    fn sides_a_fraction_of_a_micrometre_apart_either_way_are_one_cut() {
        for g in [1e-4, 4e-4, -4e-4] {
            let s = split(&keyhole(g), true).expect("a doubled stretch");
            assert_eq!(s.rings.len(), 2, "{g}");
            assert!(s.rings.iter().all(|r| simple(r)), "{g}: {:?}", s.rings);
            // Every corner of the ring is still there, where it was (or one a hairline from it: one of two
            // corners 0.1 µm apart), none moved to the slit's middle.
            for q in keyhole(g) {
                let kept = s
                    .rings
                    .iter()
                    .flatten()
                    .any(|p| p.distance(q) <= HAIRLINE_MM);
                assert!(kept, "{g}: {q} moved");
            }
        }
        assert_eq!(split(&keyhole(0.002), true), None, "2 µm apart: two cuts");
    }

    /// The square with a hole reached by a cut, the cut's two sides `g` mm apart.
    fn keyhole(g: f64) -> Vec<DVec2> {
        v(&[
            [0.0, 0.0],
            [5.0, 0.0],
            [5.0 + g, 3.0],
            [3.0, 3.0],
            [3.0, 7.0],
            [7.0, 7.0],
            [7.0, 3.0],
            [5.0 - g, 3.0],
            [5.0 - g, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
        ])
    }

    #[test]
    fn rings_with_paper_between_their_sides_are_left_alone() {
        // A notch 0.03 mm wide: narrow, but open (the notch zipper's business, not this).
        let ring = v(&[
            [0.0, 0.0],
            [5.0, 0.0],
            [5.0, 3.0],
            [5.03, 3.0],
            [5.03, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
        ]);
        assert_eq!(split(&ring, true), None);
        let square = v(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        assert_eq!(split(&square, true), None);
    }

    #[test]
    fn two_pieces_held_by_a_hairline_are_not_split() {
        // Two squares side by side joined by a doubled line: cutting it once would leave two pieces.
        let ring = v(&[
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [5.0, 1.0],
            [5.0, 0.0],
            [7.0, 0.0],
            [7.0, 2.0],
            [5.0, 2.0],
            [5.0, 1.0],
            [2.0, 1.0],
            [2.0, 2.0],
            [0.0, 2.0],
        ]);
        assert_eq!(split(&ring, true), None);
    }

    #[test]
    fn a_spike_is_left_to_the_clean_up() {
        let ring = v(&[
            [0.0, 0.0],
            [4.0, 0.0],
            [4.0, 2.0],
            [2.0, 2.0],
            [2.0, 5.0],
            [2.0, 2.0],
            [0.0, 2.0],
        ]);
        assert_eq!(split(&ring, true), None);
    }
}
