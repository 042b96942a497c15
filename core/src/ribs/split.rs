//! Splitting a rib that encloses the mold into two halves that slide on from opposite sides, joined by
//! matching tongues and notches on the split line.

use super::region::{self, Region, P2};

/// Interference below this (mm) still counts as sliding free: the paper gives that much.
pub const SLIDE_TOLERANCE_MM: f64 = 0.05;
/// A split segment shorter than this carries no tongue, mm.
const TONGUE_MIN_SEGMENT_MM: f64 = 12.0;
/// Material left around a notch, mm.
const TONGUE_RIM_MM: f64 = 3.0;
/// Where the split line is not straight, how far outside the obstacles' columns the halves part, mm.
const COLUMN_STEP_MM: f64 = 1.0;
/// How far the strip that moves a column's edge out reaches into the column, mm.
const COLUMN_INSET_MM: f64 = 0.05;
/// A split line this near an obstacle's outermost point (along `dir`) leaves the column's edge where it is:
/// the wedge it leaves is thinner than the rounding, mm.
const CUSP_MIN_MM: f64 = 0.05;
/// How far a tongue's quad reaches over the split line into its own half, mm (less than the rim).
const TONGUE_OVERLAP_MM: f64 = 1.0;

/// Where a rib is split: the halves slide apart along `dir` (half `a` towards `+dir`), the split line is
/// `p · dir = at`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split {
    /// The unit direction half `a` slides off in (half `b` the opposite way).
    pub dir: P2,
    /// Where along `dir` the split line lies.
    pub at: f64,
    /// How far the split line could move and both halves still slide free (negative: they cannot), mm.
    pub margin: f64,
    /// Whether the halves part along the whole straight line; if not, in the obstacles' columns they part at
    /// the obstacles (each half takes what lies on its side of them).
    pub straight: bool,
}

fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn perp(d: P2) -> P2 {
    [-d[1], d[0]]
}

/// How well the obstacles (the rib's holes) allow a split across `dir`: in every line parallel to `dir` (a
/// column) the obstacles must form one interval, with no rib material between two obstacles. Then the half on
/// the `+dir` side takes, in every column through the obstacles, what lies beyond them, and the other half what
/// lies before them; outside those columns the halves meet on the line `p · dir = at`. Returns (margin, at):
/// the margin is how far a straight line could move and still cross every column's interval (0 when no
/// straight line does, which is fine), or minus the widest gap between two obstacles (the halves cannot slide).
fn evaluate(holes: &Region, dir: P2) -> (f64, f64, bool) {
    let columns = columns(holes, dir);
    let (mut max_lo, mut min_hi, mut gap) = (f64::NEG_INFINITY, f64::INFINITY, 0.0f64);
    // The middles of the first and the last column (in the columns' order) the obstacles reach.
    let mut first: Option<(usize, f64)> = None;
    let mut last: Option<(usize, f64)> = None;
    region::parallel_line_intervals_with(holes, dir, &columns, |q, iv| {
        let (Some(lo), Some(hi)) = (iv.first(), iv.last()) else {
            return;
        };
        for pair in iv.windows(2) {
            gap = gap.max(pair[1].0 - pair[0].1);
        }
        max_lo = max_lo.max(lo.0);
        min_hi = min_hi.min(hi.1);
        let mid = (lo.0 + hi.1) / 2.0;
        if first.is_none_or(|(k, _)| q < k) {
            first = Some((q, mid));
        }
        if last.is_none_or(|(k, _)| q > k) {
            last = Some((q, mid));
        }
    });
    let (first_mid, last_mid) = (first.map(|(_, m)| m), last.map_or(0.0, |(_, m)| m));
    if !max_lo.is_finite() {
        return (0.0, 0.0, true);
    }
    if gap > 1e-6 {
        return (-gap, (max_lo + min_hi) / 2.0, true);
    }
    if min_hi >= max_lo - SLIDE_TOLERANCE_MM {
        (min_hi - max_lo, (max_lo + min_hi) / 2.0, true)
    } else {
        // No straight line crosses every column: meet the obstacles at their ends.
        (0.0, (first_mid.unwrap_or(0.0) + last_mid) / 2.0, false)
    }
}

/// Whether rib material lies between two obstacles, by more than [`SLIDE_TOLERANCE_MM`], in some line parallel
/// to `dir`: exactly when [`evaluate`]'s margin is below `-SLIDE_TOLERANCE_MM`, found by a sweep that stops at
/// the first such line.
fn blocked_along(holes: &Region, dir: P2) -> bool {
    let columns = columns(holes, dir);
    region::parallel_line_intervals_until(holes, dir, &columns, |_, iv| {
        iv.windows(2)
            .any(|pair| pair[1].0 - pair[0].1 > SLIDE_TOLERANCE_MM)
    })
}

/// Whether no split [`choose`] could make lets both halves slide free: its split's margin would be below
/// `-SLIDE_TOLERANCE_MM`. That is so exactly when every direction it tries (`prefer` and every 15°) has rib
/// material between two obstacles (the fallback is one of those directions), so it is found without the rest of
/// the search, stopping at the first free direction.
pub fn blocked(holes: &Region, prefer: Option<P2>) -> bool {
    prefer
        .into_iter()
        .chain((0..12).map(|k| {
            let a = (k as f64 * 15.0).to_radians();
            [a.cos(), a.sin()]
        }))
        .all(|d| blocked_along(holes, d))
}

/// The lines [`evaluate`] looks along: just either side of every obstacle corner (across `dir`), and halfway
/// between neighbouring ones.
fn columns(holes: &Region, dir: P2) -> Vec<f64> {
    let w = perp(dir);
    let mut ws: Vec<f64> = holes
        .iter()
        .flatten()
        .flatten()
        .map(|p| dot(*p, w))
        .collect();
    ws.sort_by(f64::total_cmp);
    ws.dedup_by(|a, b| (*a - *b).abs() < 1e-7);
    let mut columns = Vec::with_capacity(ws.len() * 3);
    for (i, &x) in ws.iter().enumerate() {
        columns.push(x - 1e-6);
        columns.push(x + 1e-6);
        if let Some(&y) = ws.get(i + 1) {
            columns.push((x + y) / 2.0);
        }
    }
    columns
}

/// The obstacles swept along `dir` for `len` mm: every point that has an obstacle point behind it.
pub fn sweep(holes: &Region, dir: P2, len: f64) -> Region {
    let mut loops: Vec<Vec<P2>> = Vec::new();
    for c in holes.iter().flatten() {
        let mut own = c.clone();
        if region::signed_area2(&own) < 0.0 {
            own.reverse();
        }
        loops.push(own);
        for i in 0..c.len() {
            let (a, b) = (c[i], c[(i + 1) % c.len()]);
            let shift = |p: P2| [p[0] + len * dir[0], p[1] + len * dir[1]];
            let mut q = vec![a, b, shift(b), shift(a)];
            let area = region::signed_area2(&q);
            if area.abs() < 1e-9 {
                continue;
            }
            if area < 0.0 {
                q.reverse();
            }
            loops.push(q);
        }
    }
    region::fill_nonzero(&loops)
}

/// Chooses the split: `prefer` first when both halves slide free along it, else the direction (every 15°)
/// with the most room; when none lets both halves slide free, `fallback` (through the obstacles' middle) if
/// given.
pub fn choose(holes: &Region, prefer: Option<P2>, fallback: Option<P2>) -> Split {
    // How near the middle of the obstacles a split runs, 0 (at their end) to 0.5 (through the middle).
    let centrality = |d: P2, at: f64| {
        let ts: Vec<f64> = holes
            .iter()
            .flatten()
            .flatten()
            .map(|p| dot(*p, d))
            .collect();
        let lo = ts.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if hi > lo {
            ((at - lo).min(hi - at) / (hi - lo)).max(0.0)
        } else {
            0.5
        }
    };
    let make = |d: P2| {
        let (margin, at, straight) = evaluate(holes, d);
        Split {
            dir: d,
            at,
            margin,
            straight,
        }
    };
    let preferred = prefer.map(make);
    if let Some(p) = preferred {
        if p.margin >= -SLIDE_TOLERANCE_MM && centrality(p.dir, p.at) >= 0.2 {
            return p;
        }
    }
    // Among the directions that free both halves, the split nearest the middle (halves of like size, no
    // sliver along an edge of the mold); the preferred one unless another is clearly more central.
    let candidates: Vec<Split> = (0..12)
        .map(|k| {
            let a = (k as f64 * 15.0).to_radians();
            make([a.cos(), a.sin()])
        })
        .collect();
    let mut free: Option<Split> = None;
    for c in candidates.iter().copied() {
        if c.margin < -SLIDE_TOLERANCE_MM {
            continue;
        }
        // Straight splits first, then the more central (in steps of 5 %), then the most room, then the first.
        let key = |x: &Split| (x.straight, (centrality(x.dir, x.at) * 20.0).floor());
        if free.is_none_or(|f| {
            let (kc, kf) = (key(&c), key(&f));
            kc > kf || (kc == kf && c.margin > f.margin + 0.01)
        }) {
            free = Some(c);
        }
    }
    match (preferred, free) {
        (Some(p), Some(f))
            if p.margin >= -SLIDE_TOLERANCE_MM
                && centrality(f.dir, f.at) <= centrality(p.dir, p.at) + 0.1 =>
        {
            return p
        }
        (Some(p), None) if p.margin >= -SLIDE_TOLERANCE_MM => return p,
        (_, Some(f)) => return f,
        _ => {}
    }
    let mut best: Option<Split> = None;
    for c in candidates {
        if best.is_none_or(|b| c.margin > b.margin + 0.01) {
            best = Some(c);
        }
    }
    let best = best.unwrap_or(Split {
        dir: [1.0, 0.0],
        at: 0.0,
        margin: 0.0,
        straight: true,
    });
    match fallback {
        Some(d) if best.margin < -SLIDE_TOLERANCE_MM => {
            let ts: Vec<f64> = holes
                .iter()
                .flatten()
                .flatten()
                .map(|p| dot(*p, d))
                .collect();
            let lo = ts.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Split {
                dir: d,
                at: (lo + hi) / 2.0,
                margin: evaluate(holes, d).0,
                straight: true,
            }
        }
        _ => best,
    }
}

/// A quad in the split's (t along `dir`, w across it) coordinates.
fn quad(s: &Split, t0: f64, t1: f64, w0: f64, w1: f64) -> Region {
    let (d, n) = (s.dir, perp(s.dir));
    let p = |t: f64, w: f64| [t * d[0] + w * n[0], t * d[1] + w * n[1]];
    region::polygon(&[p(t0, w0), p(t1, w0), p(t1, w1), p(t0, w1)])
}

/// The side of half `a` (before tongues): beyond the split line, and in the obstacles' columns beyond them.
fn side_a(s: &Split, holes: &Region, reach: f64) -> Region {
    let half_a = quad(s, s.at, s.at + 2.0 * reach, -2.0 * reach, 2.0 * reach);
    if s.straight {
        return half_a;
    }
    let len = 4.0 * reach;
    let mut with = region::union(&half_a, &sweep(holes, s.dir, len));
    let mut without = sweep(holes, [-s.dir[0], -s.dir[1]], len);
    // At the obstacles' outermost points across `dir` the columns' edges touch the obstacles: leaving them
    // there, the halves would part along a line tangent to an obstacle, which gives one half a wedge of no
    // angle between the line and the obstacle. Instead the halves part on a line `COLUMN_STEP_MM` further
    // out, reached from the obstacle's outermost point at a right angle: no obstacle lies in those columns, so
    // both halves still slide free.
    let n = perp(s.dir);
    let points = || holes.iter().flatten().flatten().copied();
    let first = |better: fn(f64, f64) -> bool| {
        points().reduce(|m, p| if better(dot(p, n), dot(m, n)) { p } else { m })
    };
    for (p, out) in [(first(|a, b| a < b), -1.0), (first(|a, b| a > b), 1.0)] {
        let Some(p) = p else { continue };
        let (tp, wp) = (dot(p, s.dir), dot(p, n));
        if (s.at - tp).abs() < CUSP_MIN_MM {
            continue;
        }
        let (w0, w1) = (wp + out * COLUMN_STEP_MM, wp - out * COLUMN_INSET_MM);
        // The strip reaches over the split line into the half it joins (no sliver between two lines that
        // should be one) and a little into the obstacle's column (all obstacle or sweep there).
        if s.at > tp {
            with = region::union(&with, &quad(s, tp, s.at + 1.0, w0.min(w1), w0.max(w1)));
        } else {
            without = region::union(&without, &quad(s, s.at - 1.0, tp, w0.min(w1), w0.max(w1)));
        }
    }
    region::difference(&with, &without)
}

/// The two sides of the split as regions (`a`'s first), `reach` mm each way.
pub fn sides(s: &Split, holes: &Region, reach: f64) -> (Region, Region) {
    let a = side_a(s, holes, reach);
    let all = quad(
        s,
        s.at - 2.0 * reach,
        s.at + 2.0 * reach,
        -2.0 * reach,
        2.0 * reach,
    );
    let b = region::difference(&all, &a);
    (a, b)
}

/// The two halves of `full` (half `a` on the `+dir` side), with a tongue on every long enough stretch of the
/// split line, alternately on `a` and on `b`, and the matching notch in the other half. `reach` bounds the
/// rib (mm from the origin).
pub fn halves(full: &Region, holes: &Region, s: &Split, reach: f64) -> (Region, Region) {
    let n = perp(s.dir);
    let origin = [s.at * s.dir[0], s.at * s.dir[1]];
    // In the obstacles' columns the halves part at the obstacles; the split line only runs outside them.
    let ws: Vec<f64> = holes
        .iter()
        .flatten()
        .flatten()
        .map(|p| dot(*p, n))
        .collect();
    let (wmin, wmax) = (
        ws.iter().copied().fold(f64::INFINITY, f64::min),
        ws.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let segments: Vec<(f64, f64)> = region::line_intervals(full, origin, n)
        .into_iter()
        .flat_map(|(w0, w1)| {
            if wmin > wmax || s.straight {
                [(w0, w1), (0.0, 0.0)]
            } else {
                [
                    (w0, w1.min(wmin - COLUMN_STEP_MM)),
                    (w0.max(wmax + COLUMN_STEP_MM), w1),
                ]
            }
        })
        .filter(|(w0, w1)| w1 > w0)
        .collect();
    let mut key = side_a(s, holes, reach);
    let mut owner_a = true;
    for (w0, w1) in segments {
        let len = w1 - w0;
        if len < TONGUE_MIN_SEGMENT_MM {
            continue;
        }
        let (wm, half) = ((w0 + w1) / 2.0, (len / 3.0).min(20.0) / 2.0);
        // A tongue of `a` reaches into `b`'s side (t below the line), one of `b` into `a`'s side.
        let sign = if owner_a { -1.0 } else { 1.0 };
        for depth in [6.0, 4.0] {
            let (t0, t1) = (s.at, s.at + sign * (depth + TONGUE_RIM_MM));
            let room = quad(
                s,
                t0.min(t1),
                t0.max(t1),
                wm - half - TONGUE_RIM_MM,
                wm + half + TONGUE_RIM_MM,
            );
            // And the tongue's root on its own half is whole (no slot there), or it would come off.
            let r1 = s.at - sign * TONGUE_RIM_MM;
            let root = quad(s, s.at.min(r1), s.at.max(r1), wm - half, wm + half);
            let inside =
                |q: &Region| region::area(&region::intersection(full, q)) >= region::area(q) - 0.01;
            if !inside(&room) || !inside(&root) {
                continue;
            }
            // The tongue reaches back over the split line into its own half, so that its edge and the split
            // line (the same line, computed apart) leave no sliver between them.
            let (root_end, end) = (s.at - sign * TONGUE_OVERLAP_MM, s.at + sign * depth);
            let tongue = quad(
                s,
                root_end.min(end),
                root_end.max(end),
                wm - half,
                wm + half,
            );
            key = if owner_a {
                region::union(&key, &tongue)
            } else {
                region::difference(&key, &tongue)
            };
            owner_a = !owner_a;
            break;
        }
    }
    (
        region::intersection(full, &key),
        region::difference(full, &key),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sharpest corner of a region's contours, on the material's side, degrees.
    fn sharpest_corner(r: &Region) -> f64 {
        let mut least = 360.0f64;
        for c in r.iter().flatten() {
            let n = c.len();
            for i in 0..n {
                let (a, b, q) = (c[(i + n - 1) % n], c[i], c[(i + 1) % n]);
                let (u, v) = ([b[0] - a[0], b[1] - a[1]], [q[0] - b[0], q[1] - b[1]]);
                let turn = (u[0] * v[1] - u[1] * v[0]).atan2(dot(u, v));
                least = least.min(180.0 - turn.to_degrees());
            }
        }
        least
    }

    fn circle(c: P2, r: f64, n: usize) -> Vec<P2> {
        (0..n)
            .map(|k| {
                let a = -(k as f64) / n as f64 * std::f64::consts::TAU;
                [c[0] + r * a.cos(), c[1] + r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn blocked_says_what_the_whole_split_search_says() {
        // Three round obstacles at the corners of a triangle, large enough that in every direction some column
        // crosses two of them with rib material between: no split frees the halves. Two of them side by side:
        // splits across the line through them do. One alone, or an oval, or none: always free.
        let tri = |r: f64| -> Region {
            (0..3)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 3.0 + 0.3;
                    vec![circle([20.0 * a.cos(), 20.0 * a.sin()], r, 48)]
                })
                .collect()
        };
        let pair: Region = vec![
            vec![circle([-15.0, 2.0], 6.0, 40)],
            vec![circle([15.0, -1.0], 6.0, 40)],
        ];
        let oval: Region = vec![vec![(0..60)
            .map(|k| {
                let a = -(k as f64) / 60.0 * std::f64::consts::TAU;
                [25.0 * a.cos(), 9.0 * a.sin()]
            })
            .collect()]];
        let cases: Vec<(Region, Option<bool>)> = vec![
            (tri(11.0), Some(true)),
            (tri(3.0), None),
            (pair, Some(false)),
            (oval, Some(false)),
            (vec![vec![circle([0.0, 0.0], 5.0, 32)]], Some(false)),
            (Vec::new(), Some(false)),
        ];
        for (k, (holes, expect)) in cases.iter().enumerate() {
            for prefer in [None, Some([0.0, 1.0])] {
                let fallback = prefer.map(|_| [1.0, 0.0]);
                let whole = choose(holes, prefer, fallback).margin < -SLIDE_TOLERANCE_MM;
                assert_eq!(blocked(holes, prefer), whole, "case {k}, prefer {prefer:?}");
                if let Some(e) = expect {
                    assert_eq!(whole, *e, "case {k}");
                }
            }
        }
    }

    #[test]
    fn halves_parting_at_an_obstacle_meet_it_at_a_right_angle_not_in_a_wedge() {
        // A round obstacle of radius 5 in a 40 mm rib, parted across x with the split line 3 mm beyond the
        // obstacle's middle: in the obstacle's columns the halves part at it, outside them at x = 3.
        let circle: Vec<P2> = (0..64)
            .map(|k| {
                let a = -(k as f64) / 64.0 * std::f64::consts::TAU;
                [5.0 * a.cos(), 5.0 * a.sin()]
            })
            .collect();
        let holes: Region = vec![vec![circle.clone()]];
        let rect = region::polygon(&[[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]]);
        let full = region::difference(&rect, &region::polygon(&circle));
        let s = Split {
            dir: [1.0, 0.0],
            at: 3.0,
            margin: 0.0,
            straight: false,
        };
        let (a, b) = halves(&full, &holes, &s, 40.0);
        // The halves make up the rib.
        assert!((region::area(&a) + region::area(&b) - region::area(&full)).abs() < 0.01);
        // The obstacle's sides, y = ±5, are where the columns' edges touch it: no half has a wedge there.
        for half in [&a, &b] {
            assert!(sharpest_corner(half) > 60.0, "{}", sharpest_corner(half));
        }
        // Half a is what lies beyond x = 3, and in the obstacle's columns beyond it; b the rest.
        assert!(region::contains(&a, [4.0, -10.0]) && region::contains(&b, [2.0, -10.0]));
        assert!(region::contains(&a, [2.0, 4.8]) && region::contains(&b, [-2.0, 4.8]));
        assert!(!region::contains(&a, [-8.0, 0.0]) && region::contains(&b, [-8.0, 0.0]));
    }
}
