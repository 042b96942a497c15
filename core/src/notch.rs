//! Narrow notches in an island's boundary, zipped shut into slits.
//!
//! Where the unfolded surface nearly closes around a vertex (a scan's almost flat region, a CAD part's flat
//! faces), the island's boundary runs into the piece and straight back out along a notch that may be only
//! micrometres wide: cut as it is, the two lines tear the paper between them, and rounded to the pattern's
//! precision they cross. Such a notch is *zipped*: the outline steps across its mouth, and the notch becomes an
//! open cut path (a slit) along its middle, from the mouth to its bottom. The paper on either side keeps at most
//! half the notch's width, which no fold notices.
//!
//! A notch is zipped from its bottom (a corner where the boundary turns back by more than
//! `180° − NOTCH_DEG`, or a short bottom of a few edges, no longer than [`MIN_GAP_MM`] together, between two
//! such turns) outward for as long
//! as each side stays within [`MIN_GAP_MM`] of the other.

use crate::geom::signed_area2;
use glam::DVec2;

/// The narrowest gap the outline keeps open: notches narrower than this are zipped into slits, and glue tabs
/// keep at least this far from everything but their own base (mm).
pub const MIN_GAP_MM: f64 = 0.3;

/// A corner where the boundary turns back within this angle (degrees) of straight back can start a zip.
const NOTCH_DEG: f64 = 25.0;

/// Sides nearer each other than this (mm) are one line: the unfolder lets faces touch, so the two sides of a
/// notch that has closed up completely can lie on either side of each other by rounding error. Such a notch is
/// zipped whichever way its bottom turns and whatever the sign of its (hair-thin) area.
pub const HAIRLINE_MM: f64 = 1e-3;

/// The most by which a notch's two sides may overlap on average (mm) and still be zipped: the unfolder lets
/// faces that share a vertex touch, and where the angles round that vertex add up to a little more than a full
/// turn the two sides of the seam between them lie a few micrometres over each other.
const OVERLAP_MM: f64 = 5e-3;

/// The zips of one boundary loop.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Zips {
    /// Per edge of the loop (edge `k` from point `k` to point `k + 1`): whether it lies inside a zipped notch.
    pub zipped: Vec<bool>,
    /// Per point of the loop: whether the zipped outline still visits it (a notch's mouth corners, and every
    /// point of an edge that is not zipped).
    pub visited: Vec<bool>,
    /// The slits: open cut paths from a notch's mouth to its bottom.
    pub slits: Vec<Vec<DVec2>>,
}

impl Zips {
    /// Whether any edge was zipped.
    pub fn any(&self) -> bool {
        self.zipped.iter().any(|z| *z)
    }
}

/// Finds and zips the narrow notches of a closed boundary loop whose inside (the piece) is on the left of each
/// edge. `points[k]` is where edge `k` starts. Notches inside notches are zipped too: each pass works on the
/// boundary the passes before left.
pub fn zip(points: &[DVec2]) -> Zips {
    let n = points.len();
    let mut out = Zips {
        zipped: vec![false; n],
        visited: vec![true; n],
        slits: Vec::new(),
    };
    // The points the outline still visits, in order.
    let mut alive: Vec<usize> = (0..n).collect();
    for _pass in 0..MAX_PASSES {
        // A pass sees one point for every cluster within a hairline of each other (a notch's bottom can be a
        // knot of micrometre edges pointing anywhere, as a notch zipped inside it leaves behind); the points
        // it passes over stay in the outline unless a zip steps over them.
        let mut kept: Vec<usize> = Vec::with_capacity(alive.len());
        for &i in &alive {
            if kept
                .last()
                .is_none_or(|&q| points[q].distance(points[i]) > HAIRLINE_MM)
            {
                kept.push(i);
            }
        }
        while kept.len() > 1
            && points[kept[0]].distance(points[kept[kept.len() - 1]]) <= HAIRLINE_MM
        {
            kept.pop();
        }
        let m = kept.len();
        if m < 4 {
            break;
        }
        let ring: Vec<DVec2> = kept.iter().map(|&i| points[i]).collect();
        let mut used = vec![false; m];
        // Points of this ring strictly inside a zipped run: the outline no longer visits them.
        let mut inside = vec![false; m];
        let mut found = false;
        for k in 0..m {
            if used[k] || used[(k + m - 1) % m] {
                continue;
            }
            let Some((bottom, i, j)) = notch_at(&ring, k, &used) else {
                continue;
            };
            let k = k as isize;
            let first = k - i as isize;
            for e in 0..i + bottom + j {
                used[(first + e as isize).rem_euclid(m as isize) as usize] = true;
                if e > 0 {
                    inside[(first + e as isize).rem_euclid(m as isize) as usize] = true;
                }
            }
            let p = |q: isize| ring[q.rem_euclid(m as isize) as usize];
            out.slits.push(slit(&p, k, bottom, i, j));
            found = true;
        }
        if !found {
            break;
        }
        // Every original edge under a used edge of this ring is zipped, and the points strictly inside a zipped
        // run (with those the ring passed over there) are no longer visited.
        for e in 0..m {
            if inside[e] {
                out.visited[kept[e]] = false;
            }
            if used[e] {
                let (from, to) = (kept[e], kept[(e + 1) % m]);
                let mut q = from;
                while q != to {
                    out.zipped[q] = true;
                    if q != from {
                        out.visited[q] = false;
                    }
                    q = (q + 1) % n;
                }
            }
        }
        alive.retain(|&q| out.visited[q]);
    }
    out
}

/// The most edges a notch's short bottom may have (see `notch_at`).
const MAX_BOTTOM_EDGES: usize = 4;

/// Passes of zipping (notches inside notches inside notches ...).
const MAX_PASSES: usize = 8;

/// Whether a notch has its bottom at point `k` of the ring: the bottom's edge count (0 for a corner, at most
/// [`MAX_BOTTOM_EDGES`]) and how many edges
/// of its left and right sides can be zipped (never an edge already `used`).
fn notch_at(ring: &[DVec2], k: usize, used: &[bool]) -> Option<(usize, usize, usize)> {
    let n = ring.len();
    let p = |q: isize| ring[q.rem_euclid(n as isize) as usize];
    let k = k as isize;
    let cos_notch = NOTCH_DEG.to_radians().cos();
    let antiparallel = |d1: DVec2, d2: DVec2| {
        let (l1, l2) = (d1.length(), d2.length());
        l1 > 0.0 && l2 > 0.0 && -d1.dot(d2) >= cos_notch * l1 * l2
    };
    // Whether the boundary turns right (into the piece) from d1 to d2, or so nearly straight back that the
    // shorter arm's end lies within a hairline of the longer arm's line.
    let turns_in =
        |d1: DVec2, d2: DVec2| d1.perp_dot(d2) <= HAIRLINE_MM * d1.length().max(d2.length());
    // A sharp corner at k that turns back to the right (into the piece), or a short bottom between two right
    // turns whose sides run back antiparallel: one edge, or a few (up to MAX_BOTTOM_EDGES, no longer than
    // MIN_GAP_MM together) judged by the chord across them, since edges of micrometres point anywhere.
    let bottom = if antiparallel(p(k) - p(k - 1), p(k + 1) - p(k))
        && turns_in(p(k) - p(k - 1), p(k + 1) - p(k))
    {
        0
    } else {
        let mut length = 0.0;
        (1..=MAX_BOTTOM_EDGES.min(n.saturating_sub(3)))
            .take_while(|&b| {
                let b = b as isize;
                length += p(k + b - 1).distance(p(k + b));
                length <= MIN_GAP_MM
            })
            .find(|&b| {
                let b = b as isize;
                let (before, chord, after) =
                    (p(k) - p(k - 1), p(k + b) - p(k), p(k + b + 1) - p(k + b));
                antiparallel(before, after) && turns_in(before, chord) && turns_in(chord, after)
            })?
    };
    let (mut i, mut j) = widen(&p, k, bottom, n, &|e: isize| {
        used[e.rem_euclid(n as isize) as usize]
    })?;
    // The step across the mouth must meet nothing but the ring at its own two ends: narrow the zip until it
    // does (a side that curls round could put something in the way).
    loop {
        let (from, to) = (k - i as isize, k + (bottom + j) as isize);
        if clear_jump(ring, from, to) && keeps_sides(ring, from, to) {
            return Some((bottom, i, j));
        }
        if i + j <= 1 {
            return None;
        }
        if i >= j {
            i -= 1
        } else {
            j -= 1
        }
    }
}

/// Whether the segment from ring point `from` to ring point `to` (going forward from `from` over the zipped
/// edges) meets the edges the zipped ring keeps only where it must: its neighbours at its two ends.
fn clear_jump(ring: &[DVec2], from: isize, to: isize) -> bool {
    let n = ring.len() as isize;
    let at = |q: isize| ring[q.rem_euclid(n) as usize];
    let (a, b) = (at(from), at(to));
    if to - from >= n - 1 {
        return false;
    }
    let bounds = crate::geom::Aabb::of([a, b]);
    // The kept edges: from `to` round to `from`.
    for e in to..from + n {
        let (p, q) = (at(e), at(e + 1));
        if bounds.apart(&crate::geom::Aabb::of([p, q])) {
            continue;
        }
        if crate::rings::meet(a, b, p, q).is_some() {
            // The neighbours share an end with the jump; they may not fold back along it.
            let neighbour = if e == to {
                Some((b, q, a))
            } else if e + 1 == from + n {
                Some((a, p, b))
            } else {
                None
            };
            match neighbour {
                Some((shared, other, far))
                    if crate::geom::orient(a, b, other) != 0.0
                        || (other - shared).dot(far - shared) <= 0.0 => {}
                _ => return false,
            }
        }
    }
    true
}

/// Whether the step from ring point `from` to ring point `to` keeps every point it skips on the piece's side
/// (its left), or within [`HAIRLINE_MM`] of it: a side that bulges out past the mouth (a face's corner beside
/// a notch that closes up to a wedge) would otherwise be cut off.
fn keeps_sides(ring: &[DVec2], from: isize, to: isize) -> bool {
    let n = ring.len() as isize;
    let at = |q: isize| ring[q.rem_euclid(n) as usize];
    let (a, b) = (at(from), at(to));
    let length = a.distance(b);
    length <= HAIRLINE_MM
        || (from + 1..to).all(|e| crate::geom::orient(a, b, at(e)) >= -HAIRLINE_MM * length)
}

/// How far a notch with its bottom at `k` (of `bottom` edges) can be zipped: the number of edges on its left
/// and right sides, or `None` when not even one step keeps both sides within [`MIN_GAP_MM`] of each other and
/// the zipped pocket outside the piece.
fn widen(
    p: &impl Fn(isize) -> DVec2,
    k: isize,
    bottom: usize,
    n: usize,
    used: &dyn Fn(isize) -> bool,
) -> Option<(usize, usize)> {
    let left = |i: usize| p(k - i as isize);
    let right = |j: usize| p(k + (bottom + j) as isize);
    // The edge a side's step would zip: left step i+1 zips edge k-i-1, right step j+1 zips edge k+bottom+j.
    let left_edge = |i: usize| k - i as isize - 1;
    let right_edge = |j: usize| k + (bottom + j) as isize;
    // Distance from q to the polyline of one side's points 0..=upto.
    let to_side = |q: DVec2, side: &dyn Fn(usize) -> DVec2, upto: usize| {
        (0..upto)
            .map(|s| dist_to_segment(q, side(s), side(s + 1)))
            .fold(q.distance(side(0)), f64::min)
    };
    // Whether the pocket zipped so far lies outside the piece: it winds clockwise, or its sides overlap by no
    // more than OVERLAP_MM on average (sides that closed up and cross by rounding error, or faces round a
    // vertex whose angles add up to a little more than a full turn). A needle of paper is not a pocket even
    // when that thin: its tip lies beyond the mouth, which `keeps_sides` refuses.
    let pocket_outside = |i: usize, j: usize| {
        let mut pocket: Vec<DVec2> = (0..=i).rev().map(left).collect();
        pocket.extend((0..=j).map(right).skip(usize::from(bottom == 0)));
        let perimeter: f64 = (0..pocket.len())
            .map(|a| pocket[a].distance(pocket[(a + 1) % pocket.len()]))
            .sum();
        // Twice the area against twice (half the perimeter times the overlap).
        signed_area2(&pocket) <= OVERLAP_MM * perimeter
    };
    if (0..bottom).any(|e| used(k + e as isize)) {
        return None;
    }
    let (mut i, mut j) = (0usize, 0usize);
    // Never zip more than half the loop.
    let most = n.saturating_sub(bottom + 2) / 2;
    loop {
        let can_left =
            i < most && !used(left_edge(i)) && to_side(left(i + 1), &right, j + 1) <= MIN_GAP_MM;
        let can_right =
            j < most && !used(right_edge(j)) && to_side(right(j + 1), &left, i + 1) <= MIN_GAP_MM;
        match (can_left, can_right) {
            (false, false) => break,
            (true, false) => i += 1,
            (false, true) => j += 1,
            // The side whose next point is nearer the bottom goes first, so the two keep level.
            (true, true) => {
                let base = (left(0) + right(0)) * 0.5;
                if left(i + 1).distance(base) <= right(j + 1).distance(base) {
                    i += 1
                } else {
                    j += 1
                }
            }
        }
    }
    // The mouth must be narrow too, and the pocket outside the piece: step back the side that ran ahead,
    // the one that is longer from the bottom (the two sides of a seam are copies of the same edges, so they
    // stay level even where they curl round).
    let arc = |side: &dyn Fn(usize) -> DVec2, upto: usize| -> f64 {
        (0..upto).map(|s| side(s).distance(side(s + 1))).sum()
    };
    let (mut left_arc, mut right_arc) = (arc(&left, i), arc(&right, j));
    while i + j > 0 && (left(i).distance(right(j)) > MIN_GAP_MM || !pocket_outside(i, j)) {
        if i > 0 && (j == 0 || left_arc >= right_arc) {
            left_arc -= left(i - 1).distance(left(i));
            i -= 1
        } else {
            right_arc -= right(j - 1).distance(right(j));
            j -= 1
        }
    }
    (i + j > 0).then_some((i, j))
}

/// The slit along the middle of a zipped notch, from its mouth to its bottom.
fn slit(p: &impl Fn(isize) -> DVec2, k: isize, bottom: usize, i: usize, j: usize) -> Vec<DVec2> {
    let left = |a: usize| p(k - a as isize);
    let right = |b: usize| p(k + (bottom + b) as isize);
    // Walk both sides from the mouth to the bottom, pairing each point with the nearest point of the other side.
    let mut mids = Vec::new();
    let (mut a, mut b) = (i, j);
    loop {
        mids.push((left(a) + right(b)) * 0.5);
        if a == 0 && b == 0 {
            break;
        }
        if b == 0 || (a > 0 && left(a - 1).distance(right(b)) <= left(a).distance(right(b - 1))) {
            a -= 1;
        } else {
            b -= 1;
        }
    }
    mids.dedup();
    if mids.len() == 1 {
        mids.push(mids[0]);
    }
    mids
}

/// The distance from `q` to the segment from `a` to `b`.
pub(crate) fn dist_to_segment(q: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t = ((q - a).dot(ab) / ab.length_squared().max(1e-300)).clamp(0.0, 1.0);
    (a + ab * t).distance(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> DVec2 {
        DVec2::new(x, y)
    }

    /// The 10 × 10 mm square (counter-clockwise, the piece inside) with `notch` between the ends of its bottom
    /// edge.
    fn notched(notch: &[DVec2]) -> Vec<DVec2> {
        let mut ring = vec![v(0.0, 0.0)];
        ring.extend_from_slice(notch);
        ring.extend([v(10.0, 0.0), v(10.0, 10.0), v(0.0, 10.0)]);
        ring
    }

    #[test]
    fn a_hairline_notch_is_zipped_into_a_slit_from_its_mouth_to_its_bottom() {
        // A 10 × 10 square (counter-clockwise) with a notch 5 mm deep and 2 µm wide into its bottom edge.
        let ring = notched(&[v(4.999, 0.0), v(5.0, 5.0), v(5.001, 0.0)]);
        let z = zip(&ring);
        assert_eq!(z.zipped, [false, true, true, false, false, false, false]);
        assert_eq!(z.visited, [true, true, false, true, true, true, true]);
        assert_eq!(z.slits.len(), 1);
        let s = &z.slits[0];
        assert!((s[0] - v(5.0, 0.0)).length() < 1e-9, "{s:?}");
        assert!((s[s.len() - 1] - v(5.0, 5.0)).length() < 1e-9, "{s:?}");
    }

    #[test]
    fn a_notch_whose_sides_cross_by_rounding_error_is_zipped_too() {
        // The notch has closed up near its bottom: there its sides cross by a micrometre, so the bottom turns
        // (barely) left and the deep part of the pocket winds the wrong way.
        let ring = notched(&[
            v(4.99, 0.0),
            v(5.000_000_5, 4.0),
            v(5.0, 5.0),
            v(4.999_999_5, 4.0),
            v(5.01, 0.0),
        ]);
        let z = zip(&ring);
        assert_eq!(
            z.zipped,
            [false, true, true, true, true, false, false, false, false]
        );
        assert_eq!(z.slits.len(), 1);
        // A needle of paper a whole 0.2 mm wide is paper, not a closed-up notch: left alone.
        let needle = notched(&[v(4.9, 0.0), v(5.0, -5.0), v(5.1, 0.0)]);
        assert!(!zip(&needle).any());
    }

    #[test]
    fn a_notch_wider_than_the_gap_and_a_needle_of_the_piece_are_left_alone() {
        // The notch opens 2 mm at the mouth.
        let wide = notched(&[v(4.0, 0.0), v(5.0, 5.0), v(6.0, 0.0)]);
        assert!(!zip(&wide).any());
        // A thin spike of the piece itself (it turns back to the left): not a notch.
        let needle = [
            v(0.0, 0.0),
            v(10.0, 0.0),
            v(10.0, 10.0),
            v(5.001, 10.0),
            v(5.0, 15.0),
            v(4.999, 10.0),
            v(0.0, 10.0),
        ];
        assert!(!zip(&needle).any());
    }

    #[test]
    fn a_notch_with_a_short_flat_bottom_and_uneven_sides_is_zipped_to_its_mouth() {
        // Left side in one edge, right side in three; the bottom is a 0.1 mm edge.
        let ring = notched(&[
            v(4.95, 0.0),
            v(4.95, 6.0),
            v(5.05, 6.0),
            v(5.06, 4.0),
            v(5.04, 2.0),
            v(5.05, 0.0),
        ]);
        let z = zip(&ring);
        assert_eq!(
            z.zipped,
            [false, true, true, true, true, true, false, false, false, false]
        );
        let s = &z.slits[0];
        assert!((s[0] - v(5.0, 0.0)).length() < 1e-9, "{s:?}");
        assert!((s[s.len() - 1] - v(5.0, 6.0)).length() < 1e-9, "{s:?}");
    }

    #[test]
    fn a_zip_stops_short_of_a_corner_that_bulges_out_past_its_mouth() {
        // A wedge 5 mm deep whose right side ends 3 µm below the bottom edge's line and then runs on to (5.2, 0),
        // within the gap of the left side: stepping from (4.999, 0) straight to (5.2, 0) would cut that corner
        // (a face's corner, on rocker-arm at every face) off the piece.
        let ring = notched(&[v(4.999, 0.0), v(5.0, 5.0), v(5.002, -0.003), v(5.2, 0.0)]);
        let z = zip(&ring);
        assert_eq!(
            z.zipped,
            [false, true, true, false, false, false, false, false]
        );
        assert_eq!(z.visited, [true, true, false, true, true, true, true, true]);
        assert_eq!(z.slits.len(), 1);
    }

    #[test]
    fn a_notch_whose_bottom_is_a_knot_of_micrometre_edges_is_zipped() {
        // A 5 mm slit whose bottom is three edges of under a micrometre pointing every way (what zipping a
        // notch inside its bottom leaves behind; fandisk at every face): no single corner or short edge there
        // turns straight back, but the cluster does.
        let ring = notched(&[
            v(4.999, 0.0),
            v(5.0, 5.0),
            v(5.0004, 4.9998),
            v(4.9999, 4.9997),
            v(5.0003, 4.9995),
            v(5.001, 0.0),
        ]);
        let z = zip(&ring);
        assert_eq!(
            z.zipped,
            [false, true, true, true, true, true, false, false, false, false]
        );
        assert_eq!(
            z.visited,
            [true, true, false, false, false, false, true, true, true, true]
        );
        assert_eq!(z.slits.len(), 1);
    }

    #[test]
    fn a_notch_with_a_bottom_of_two_short_edges_is_zipped() {
        // A seam notch 5 mm deep whose sides run 20 µm apart and meet in two edges of 3 and 12 µm (rocker-arm
        // at every face): on a Cameo's 0.05 mm grid its sides would land on one line.
        let ring = notched(&[
            v(4.99, 0.0),
            v(4.99, 5.0),
            v(4.992, 5.002),
            v(5.01, 5.0),
            v(5.01, 0.0),
        ]);
        let z = zip(&ring);
        assert_eq!(
            z.zipped,
            [false, true, true, true, true, false, false, false, false]
        );
        assert_eq!(z.slits.len(), 1);
        let s = &z.slits[0];
        assert!((s[0] - v(5.0, 0.0)).length() < 1e-9, "{s:?}");
    }

    #[test]
    fn a_seam_whose_sides_curl_round_is_zipped_with_its_sides_level() {
        // One boundary loop of an ogre island at every face (sub-millimetre faces, in the island's frame): a
        // seam from (0.7800, -0.2871) to a corner at (0.8866, -0.5197) and back, whose two copies lie 0.1 µm
        // apart and whose neighbours curl round. Stepping back from the widest zip by distance to the bottom
        // left one side behind and kept a zip of the right side alone; level by length, both edges are zipped.
        let ring = [
            v(1.5088818, 0.5346109),
            v(1.2200623, 0.1413885),
            v(0.8650434, 0.4735041),
            v(1.3502492, 0.5037450),
            v(0.9693743, 0.8086629),
            v(0.9994961, 0.9537809),
            v(0.7426166, 0.9506289),
            v(0.4784306, 1.2510711),
            v(0.3940926, 1.0807895),
            v(0.3870065, 0.8530199),
            v(0.5925821, 0.6746980),
            v(0.3299346, 0.7459463),
            v(0.2792359, 0.9681148),
            v(0.1278180, 0.9830156),
            v(-0.0146289, 0.9830473),
            v(-0.2352820, 0.9854885),
            v(-0.2578636, 0.7595762),
            v(-0.0752133, 0.7855734),
            v(0.1164843, 0.8056803),
            v(-0.0751371, 0.7848594),
            v(-0.2577888, 0.7588725),
            v(-0.2724733, 0.6717207),
            v(-0.1290178, 0.6644011),
            v(0.1109656, 0.6164631),
            v(0.3829770, 0.5608769),
            v(0.5570954, 0.5259637),
            v(0.3796102, 0.5200349),
            v(0.1059481, 0.4732473),
            v(-0.1345446, 0.4279334),
            v(-0.2750592, 0.3981221),
            v(-0.3608927, 0.4191861),
            v(-0.3442603, 0.0019503),
            v(-0.1881021, -0.0365056),
            v(0.0000000, -0.0000000),
            v(0.1934546, -0.0000000),
            v(0.3787974, 0.0654641),
            v(0.5426299, 0.1457170),
            v(0.6561311, 0.0333818),
            v(0.5287406, -0.0084548),
            v(0.6288548, -0.0538690),
            v(0.8418601, -0.0723968),
            v(0.7800394, -0.2870683),
            v(0.8865934, -0.5197411),
            v(0.7799126, -0.2871264),
            v(0.7047311, -0.0767615),
            v(0.6505970, -0.1142369),
            v(0.6166848, -0.0578023),
            v(0.4460364, -0.1866188),
            v(0.6173647, -0.1797572),
            v(0.7282847, -0.2869396),
            v(0.7850218, -0.5694062),
            v(0.9989385, -0.8131617),
            v(1.2689465, -1.0543232),
            v(1.2726729, -0.7053839),
            v(1.2768708, -0.4977641),
            v(1.2736573, -0.0857488),
            v(1.3503079, -0.4905841),
            v(1.3667334, -0.6975957),
            v(1.4743464, -0.7326655),
            v(1.6067104, -0.7874119),
            v(1.7227736, -0.6828929),
            v(1.8484767, -0.5778897),
            v(1.9998485, -0.6330457),
            v(2.1606790, -0.6886361),
            v(2.2958407, -0.5840673),
            v(2.4202751, -0.4854948),
            v(2.5746091, -0.5498251),
            v(2.7343521, -0.6109275),
            v(2.8551617, -0.5307286),
            v(2.9513449, -0.4785991),
            v(2.8885044, -0.2891545),
            v(2.7334601, -0.2091061),
            v(2.6779789, -0.2010234),
            v(2.5536290, -0.2079957),
            v(2.3789175, -0.2597252),
            v(2.2109836, -0.2411875),
            v(2.0884368, -0.2592169),
            v(1.8967382, -0.2812199),
            v(1.7985678, -0.2947683),
            v(1.7062946, -0.3165419),
            v(1.5204478, -0.3669808),
            v(1.4792691, -0.3836240),
            v(1.4350324, -0.0962937),
            v(1.5606577, -0.3520774),
            v(1.6229210, 0.1048782),
            v(1.6646122, 0.2997717),
            v(1.6560163, 0.5167783),
        ];
        let z = zip(&ring);
        assert!(z.zipped[41] && z.zipped[42], "{:?}", &z.zipped[36..48]);
        assert!(!z.visited[42]);
    }
}
