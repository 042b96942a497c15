//! Planar regions (polygons with holes) and the boolean operations ribs need, on top of `i_overlay`.

use i_overlay::core::fill_rule::FillRule;
use i_overlay::core::overlay_rule::OverlayRule;
use i_overlay::float::single::SingleFloatOverlay;
use i_overlay::mesh::float::outline::offset::OutlineOffset;
use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};

/// A point of a rib's plane, mm.
pub type P2 = [f64; 2];

/// A region: shapes, each an outer contour (counter-clockwise) followed by its holes (clockwise).
pub type Region = Vec<Vec<Vec<P2>>>;

/// Twice the signed area of a closed polygon (counter-clockwise positive).
pub fn signed_area2(c: &[P2]) -> f64 {
    let n = c.len();
    (0..n)
        .map(|i| {
            let (a, b) = (c[i], c[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

/// The area of a region, mm² (outer contours less their holes).
pub fn area(r: &Region) -> f64 {
    r.iter()
        .map(|shape| {
            let mut it = shape.iter();
            let outer = it.next().map_or(0.0, |c| signed_area2(c).abs());
            outer - it.map(|c| signed_area2(c).abs()).sum::<f64>()
        })
        .sum::<f64>()
        * 0.5
}

/// Whether a point lies inside a region (even-odd over all its contours).
pub fn contains(r: &Region, p: P2) -> bool {
    let mut inside = false;
    for c in r.iter().flatten() {
        let n = c.len();
        for i in 0..n {
            let (a, b) = (c[i], c[(i + 1) % n]);
            if (a[1] > p[1]) != (b[1] > p[1])
                && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            {
                inside = !inside;
            }
        }
    }
    inside
}

/// Drops points within 1 µm of the point before (the integer snapping leaves such pairs; rounded to the
/// pattern's 0.1 µm they would fold the outline onto itself).
fn dedupe(c: Vec<P2>) -> Vec<P2> {
    let near = |a: &P2, b: &P2| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-3;
    let mut out: Vec<P2> = Vec::with_capacity(c.len());
    for p in c {
        if out.last().is_none_or(|q| !near(q, &p)) {
            out.push(p);
        }
    }
    while out.len() > 1 && near(&out[0], &out[out.len() - 1]) {
        out.pop();
    }
    // Zero-width spikes: a point whose neighbours coincide goes, with one of them.
    let mut changed = true;
    while changed && out.len() > 3 {
        changed = false;
        let n = out.len();
        for i in 0..n {
            let (prev, next) = (out[(i + n - 1) % n], out[(i + 1) % n]);
            if near(&prev, &next) {
                let j = (i + 1) % n;
                let (hi, lo) = (i.max(j), i.min(j));
                out.remove(hi);
                out.remove(lo);
                changed = true;
                break;
            }
        }
    }
    out
}

fn clean(r: Region) -> Region {
    // Drop slivers the integer snapping may leave (under 0.01 mm²).
    r.into_iter()
        .map(|s| s.into_iter().map(dedupe).collect::<Vec<_>>())
        .filter(|s| {
            s.first()
                .is_some_and(|c| c.len() >= 3 && signed_area2(c).abs() > 0.02)
        })
        .map(|s| {
            let mut it = s.into_iter();
            let outer = it.next().unwrap_or_default();
            std::iter::once(outer)
                .chain(it.filter(|h| h.len() >= 3 && signed_area2(h).abs() > 0.02))
                .collect()
        })
        .collect()
}

fn op(a: &Region, b: &Region, rule: OverlayRule) -> Region {
    if a.is_empty() && matches!(rule, OverlayRule::Intersect | OverlayRule::Difference) {
        return Vec::new();
    }
    clean(a.overlay(b, rule, FillRule::NonZero))
}

/// `a` less `b`.
pub fn difference(a: &Region, b: &Region) -> Region {
    if b.is_empty() {
        return a.clone();
    }
    op(a, b, OverlayRule::Difference)
}

/// `a` and `b`.
pub fn intersection(a: &Region, b: &Region) -> Region {
    if b.is_empty() {
        return Vec::new();
    }
    op(a, b, OverlayRule::Intersect)
}

/// `a` or `b`.
pub fn union(a: &Region, b: &Region) -> Region {
    if a.is_empty() {
        return b.clone();
    }
    op(a, b, OverlayRule::Union)
}

/// The region the closed loops enclose by the even-odd rule (loops in any direction, nested for holes).
pub fn from_loops(loops: &[Vec<P2>]) -> Region {
    let none: Vec<Vec<P2>> = Vec::new();
    clean(
        loops
            .to_vec()
            .overlay(&none, OverlayRule::Subject, FillRule::EvenOdd),
    )
}

/// The region the loops cover by the non-zero rule (loops counter-clockwise: their union).
pub fn fill_nonzero(loops: &[Vec<P2>]) -> Region {
    let none: Vec<Vec<P2>> = Vec::new();
    clean(
        loops
            .to_vec()
            .overlay(&none, OverlayRule::Subject, FillRule::NonZero),
    )
}

/// The region grown (`d` > 0) or shrunk (`d` < 0) by `d` mm, with round corners.
pub fn offset(r: &Region, d: f64) -> Region {
    if r.is_empty() || d == 0.0 {
        return r.clone();
    }
    // Arc segments at most 0.05 × the radius long: within 0.0003 × d of the true arc.
    let style = OutlineStyle::new(d).line_join(LineJoin::Round(0.05));
    clean(r.outline(&style))
}

/// The region grown or shrunk by `d` mm with round corners of coarser arcs (segments of 0.3 × the radius, within
/// 1.2 % of it): for openings, where the arcs are no outline of the mold.
pub fn offset_coarse(r: &Region, d: f64) -> Region {
    if r.is_empty() || d == 0.0 {
        return r.clone();
    }
    let style = OutlineStyle::new(d).line_join(LineJoin::Round(0.3));
    clean(r.outline(&style))
}

/// Each contour of a region simplified (Douglas–Peucker): no point of the result is more than `tol` mm from the
/// contour, and contours left with fewer than 3 points go. The result is cleaned up by a union, so it is a
/// region again even where a simplified contour came to cross another.
pub fn simplify(r: &Region, tol: f64) -> Region {
    let loops: Vec<Vec<P2>> = r
        .iter()
        .flatten()
        .map(|c| simplify_ring(c, tol))
        .filter(|c| c.len() >= 3)
        .collect();
    if loops.is_empty() {
        return Vec::new();
    }
    let none: Vec<Vec<P2>> = Vec::new();
    clean(loops.overlay(&none, OverlayRule::Subject, FillRule::EvenOdd))
}

fn dist_to_chord(p: P2, a: P2, b: P2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// One closed contour simplified within `tol` mm.
fn simplify_ring(c: &[P2], tol: f64) -> Vec<P2> {
    let n = c.len();
    if n < 4 {
        return c.to_vec();
    }
    // Start at the point farthest from the first, so the two runs between them are open polylines.
    let far = (1..n)
        .max_by(|&i, &j| {
            let d = |k: usize| (c[k][0] - c[0][0]).hypot(c[k][1] - c[0][1]);
            d(i).total_cmp(&d(j))
        })
        .unwrap_or(n / 2);
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[far] = true;
    let mut stack = vec![(0usize, far), (far, n)];
    while let Some((i, j)) = stack.pop() {
        let (a, b) = (c[i], c[j % n]);
        let mut worst = (0.0, 0usize);
        for (k, &p) in c.iter().enumerate().take(j).skip(i + 1) {
            let d = dist_to_chord(p, a, b);
            if d > worst.0 {
                worst = (d, k);
            }
        }
        if worst.0 > tol {
            keep[worst.1] = true;
            stack.push((i, worst.1));
            stack.push((worst.1, j));
        }
    }
    c.iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(p, _)| *p)
        .collect()
}

/// A rectangle (or any convex quad) as a region.
pub fn polygon(points: &[P2]) -> Region {
    let mut c = points.to_vec();
    if signed_area2(&c) < 0.0 {
        c.reverse();
    }
    vec![vec![c]]
}

/// The parameters `t` at which the line `origin + t·dir` enters and leaves a region, as sorted intervals.
pub fn line_intervals(r: &Region, origin: P2, dir: P2) -> Vec<(f64, f64)> {
    let mut ts = Vec::new();
    for c in r.iter().flatten() {
        let n = c.len();
        for i in 0..n {
            if let Some(t) = crossing(c[i], c[(i + 1) % n], origin, dir) {
                ts.push(t);
            }
        }
    }
    intervals(ts)
}

/// Where the edge `ab` crosses the line `origin + t·dir` (the `t`), by the half-open rule: a vertex on the line
/// counts on the positive side.
#[inline]
fn crossing(a: P2, b: P2, origin: P2, dir: P2) -> Option<f64> {
    let normal = [-dir[1], dir[0]];
    let side = |p: P2| (p[0] - origin[0]) * normal[0] + (p[1] - origin[1]) * normal[1];
    let along = |p: P2| (p[0] - origin[0]) * dir[0] + (p[1] - origin[1]) * dir[1];
    let (sa, sb) = (side(a), side(b));
    if (sa >= 0.0) != (sb >= 0.0) {
        let f = sa / (sa - sb);
        Some(along(a) + f * (along(b) - along(a)))
    } else {
        None
    }
}

/// The crossings sorted and paired into intervals.
fn intervals(mut ts: Vec<f64>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    intervals_into(&mut ts, &mut out);
    out
}

/// [`line_intervals`] for many lines parallel to `dir`, the line at `c` running through `c · perp(dir)`
/// (`perp(d) = (-d.y, d.x)`): the same numbers as `line_intervals(r, [c·perp.x, c·perp.y], dir)` for each `c`,
/// found by a sweep across the lines that only looks at the edges reaching each one (n log n rather than
/// lines × edges).
pub fn parallel_line_intervals(r: &Region, dir: P2, cs: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new(); cs.len()];
    parallel_line_intervals_with(r, dir, cs, |q, iv| out[q] = iv.to_vec());
    out
}

/// [`parallel_line_intervals`] without keeping them: `f(q, intervals)` for each line `cs[q]`, in the order of
/// `c` (not of `q`), the intervals in a buffer that is reused.
pub fn parallel_line_intervals_with(
    r: &Region,
    dir: P2,
    cs: &[f64],
    mut f: impl FnMut(usize, &[(f64, f64)]),
) {
    parallel_line_intervals_until(r, dir, cs, |q, iv| {
        f(q, iv);
        false
    });
}

/// [`parallel_line_intervals_with`] that stops at the first line for which `f` says `true`; whether it did.
pub fn parallel_line_intervals_until(
    r: &Region,
    dir: P2,
    cs: &[f64],
    mut f: impl FnMut(usize, &[(f64, f64)]) -> bool,
) -> bool {
    let w = [-dir[1], dir[0]];
    // Each edge with the span of `p · w` it covers; a line can only be crossed by an edge whose span, widened
    // by far more than the rounding of `side` in `crossing`, holds it.
    let mut edges: Vec<(f64, f64, P2, P2)> = Vec::new();
    let mut scale = 1.0f64;
    for c in r.iter().flatten() {
        let n = c.len();
        for i in 0..n {
            let (a, b) = (c[i], c[(i + 1) % n]);
            let (wa, wb) = (a[0] * w[0] + a[1] * w[1], b[0] * w[0] + b[1] * w[1]);
            scale = scale.max(a[0].abs()).max(a[1].abs());
            edges.push((wa.min(wb), wa.max(wb), a, b));
        }
    }
    for &c in cs {
        scale = scale.max(c.abs());
    }
    let eps = 1e-9 * scale;
    edges.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut order: Vec<usize> = (0..cs.len()).collect();
    order.sort_by(|&i, &j| cs[i].total_cmp(&cs[j]));
    let mut active: Vec<usize> = Vec::new();
    let mut next = 0;
    let (mut ts, mut iv) = (Vec::new(), Vec::new());
    for &q in &order {
        let c = cs[q];
        while next < edges.len() && edges[next].0 - eps <= c {
            active.push(next);
            next += 1;
        }
        active.retain(|&e| edges[e].1 + eps >= c);
        let origin = [c * w[0], c * w[1]];
        ts.clear();
        ts.extend(
            active
                .iter()
                .filter_map(|&e| crossing(edges[e].2, edges[e].3, origin, dir)),
        );
        intervals_into(&mut ts, &mut iv);
        if f(q, &iv) {
            return true;
        }
    }
    false
}

/// [`intervals`] into a buffer (`ts` is sorted in place).
fn intervals_into(ts: &mut [f64], out: &mut Vec<(f64, f64)>) {
    ts.sort_by(f64::total_cmp);
    out.clear();
    out.extend(ts.chunks(2).filter_map(|w| match w {
        [a, b] if b - a > 1e-9 => Some((*a, *b)),
        _ => None,
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_lines_give_the_same_intervals_as_one_line_at_a_time() {
        // A star with a hole, holes' vertices on some of the lines, in several directions.
        let star: Vec<P2> = (0..40)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 40.0;
                let r = if k % 2 == 0 { 50.0 } else { 21.5 };
                [r * a.cos() + 3.0, r * a.sin() - 7.0]
            })
            .collect();
        let hole: Vec<P2> = vec![[-5.0, -5.0], [-5.0, 5.0], [5.0, 5.0], [5.0, -5.0]];
        let r: Region = vec![vec![star, hole]];
        for deg in [0.0f64, 15.0, 30.0, 90.0, 137.0] {
            let a = deg.to_radians();
            let dir = [a.cos(), a.sin()];
            let w = [-dir[1], dir[0]];
            let mut cs: Vec<f64> = r
                .iter()
                .flatten()
                .flatten()
                .map(|p| p[0] * w[0] + p[1] * w[1])
                .collect();
            cs.extend((-60..60).map(|k| k as f64 * 0.97));
            let many = parallel_line_intervals(&r, dir, &cs);
            let mut crossed = 0;
            for (c, got) in cs.iter().zip(&many) {
                let one = line_intervals(&r, [c * w[0], c * w[1]], dir);
                assert_eq!(&one, got, "line at {c} in direction {deg}°");
                crossed += usize::from(!one.is_empty());
            }
            assert!(crossed > 100, "{crossed} lines crossed the star");
        }
    }
}
