//! Glue tabs: a tapered tab along each side of every seam, folding outward, shortened or dropped where it would
//! overlap anything of its own piece.
//!
//! A tab stands on a run of boundary edges (a straight edge, or a few edges of a gently curved seam), on the
//! outer side of the island. Its top follows the run at the tab's height (mitred at the run's inner corners)
//! and is tapered at both ends, so tabs of neighbouring edges do not collide at corners.

use crate::fast_hash::FastMap;
use crate::geom::{orient, shrunk, signed_area2, Aabb};
use glam::DVec2;

/// The side angle of a tab against its base line (45° keeps neighbouring tabs apart at corners).
pub const TAPER_DEG: f64 = 45.0;

/// The least opening (degrees) between a tab's side and whatever is beside it at the corner its base starts
/// or ends at: where the outline turns in (a reflex corner of the piece), the tabs of the two edges would stand
/// side by side on one line at 45° and cut as a slit of no width; tapered more steeply, they leave a V notch
/// this wide between them, which cuts cleanly and lets both tabs fold.
pub const NOTCH_OPENING_DEG: f64 = 20.0;

/// The steepest taper a corner can ask for (degrees); a tab on a base that cannot take it is made lower.
const MIN_TAPER_DEG: f64 = 5.0;

/// The taper (degrees) of a tab's side at the corner `b` of the outline `a → b → c` (the piece on the left, the
/// tab on the right of the edge at `b` that it stands on): [`TAPER_DEG`], or less where the room outside the
/// corner is under `2 × TAPER_DEG + NOTCH_OPENING_DEG`, so that the tab's side and its neighbour's stay
/// [`NOTCH_OPENING_DEG`] apart.
pub fn corner_taper(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let (u, w) = (b - a, c - b);
    if u.length_squared() == 0.0 || w.length_squared() == 0.0 {
        return TAPER_DEG;
    }
    // The room outside the corner: a half turn plus the turn to the left.
    let outside = std::f64::consts::PI + u.perp_dot(w).atan2(u.dot(w));
    ((outside.to_degrees() - NOTCH_OPENING_DEG) / 2.0).clamp(MIN_TAPER_DEG, TAPER_DEG)
}

/// Tabs never go below this height; a tab that does not fit at this height is dropped.
pub const MIN_TAB_MM: f64 = 1.5;

/// A placed tab.
#[derive(Debug, Clone, PartialEq)]
pub struct Tab {
    /// The base run, along the island's boundary (scored: the tab folds here).
    pub base: Vec<DVec2>,
    /// The top, from above the base's start to above its end (part of the cut outline).
    pub top: Vec<DVec2>,
}

impl Tab {
    /// The tab as a closed polygon: the base, then the top backwards.
    pub fn polygon(&self) -> Vec<DVec2> {
        let mut p = self.base.clone();
        p.extend(self.top.iter().rev());
        p
    }

    /// The tab's height above its base, mm.
    pub fn height(&self) -> f64 {
        let (a, b) = (self.base[0], self.base[self.base.len() - 1]);
        let d = (b - a).normalize_or_zero();
        self.top
            .iter()
            .map(|t| d.perp_dot(*t - a).abs())
            .fold(0.0, f64::max)
    }
}

/// The largest height up to `wanted` that leaves the top of a tab on a base of `len` mm at least a fifth of it.
pub fn fitting_height(len: f64, wanted: f64) -> f64 {
    fitting_height_tapered(len, wanted, [TAPER_DEG; 2])
}

/// [`fitting_height`] for a tab with the side angles `tapers` (degrees) at its base's start and end.
pub fn fitting_height_tapered(len: f64, wanted: f64, tapers: [f64; 2]) -> f64 {
    let cot = |deg: f64| 1.0 / deg.to_radians().tan();
    wanted.min(0.8 * len / (cot(tapers[0]) + cot(tapers[1])))
}

/// The tab of height `h` on the base polyline (tab on the base's right side), or `None` when the shape would
/// not be a simple polygon (the run is too short or too curved for that height).
pub fn tab_shape(base: &[DVec2], h: f64) -> Option<Tab> {
    tab_shape_tapered(base, h, [TAPER_DEG; 2])
}

/// [`tab_shape`] with the side angles `tapers` (degrees, above 0) at the base's start and end.
pub fn tab_shape_tapered(base: &[DVec2], h: f64, tapers: [f64; 2]) -> Option<Tab> {
    let n = base.len();
    if n < 2 || h.is_nan() || h <= 0.0 {
        return None;
    }
    let right = |i: usize| {
        let d = (base[i + 1] - base[i]).normalize_or_zero();
        DVec2::new(d.y, -d.x)
    };
    // The base offset by h, mitred at inner corners.
    let mut offset = Vec::with_capacity(n);
    offset.push(base[0] + right(0) * h);
    for (i, p) in base.iter().enumerate().take(n - 1).skip(1) {
        let (a, b) = (right(i - 1), right(i));
        let denom = 1.0 + a.dot(b);
        if denom < 0.5 {
            return None;
        }
        offset.push(*p + (a + b) * (h / denom));
    }
    offset.push(base[n - 1] + right(n - 2) * h);
    // Taper: cut each end's inset off the offset line.
    let inset = |deg: f64| h / deg.to_radians().tan();
    let (from, to) = (inset(tapers[0]), inset(tapers[1]));
    let length: f64 = offset.windows(2).map(|w| w[0].distance(w[1])).sum();
    if length - from - to < 0.2 * length {
        return None;
    }
    let top = trim(&offset, from, length - to);
    let tab = Tab {
        base: base.to_vec(),
        top,
    };
    is_simple(&tab.polygon()).then_some(tab)
}

/// The part of a polyline between arc lengths `from` and `to`.
fn trim(line: &[DVec2], from: f64, to: f64) -> Vec<DVec2> {
    let mut out = Vec::new();
    let mut at = 0.0;
    for w in line.windows(2) {
        let len = w[0].distance(w[1]);
        let (s, e) = (at, at + len);
        let lerp = |x: f64| w[0] + (w[1] - w[0]) * ((x - s) / len.max(1e-300));
        if e >= from && s <= to {
            if out.is_empty() {
                out.push(lerp(from.max(s)));
            }
            if e <= to {
                out.push(w[1]);
            } else {
                out.push(lerp(to));
                break;
            }
        }
        at = e;
    }
    out
}

/// Whether a closed polygon has no two edges that cross or touch (other than neighbours at their shared corner).
fn is_simple(poly: &[DVec2]) -> bool {
    let n = poly.len();
    if n < 3 || signed_area2(poly).abs() < 1e-12 {
        return false;
    }
    for i in 0..n {
        for j in i + 1..n {
            if j == i + 1 || (i == 0 && j == n - 1) {
                continue;
            }
            if segments_meet(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]) {
                return false;
            }
        }
    }
    true
}

fn segments_meet(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    // Segments with a common point have boxes that share it.
    if Aabb::of([a, b]).apart(&Aabb::of([c, d])) {
        return false;
    }
    let (o1, o2, o3, o4) = (
        orient(a, b, c),
        orient(a, b, d),
        orient(c, d, a),
        orient(c, d, b),
    );
    o1 * o2 <= 0.0 && o3 * o4 <= 0.0 && !(o1 == 0.0 && o2 == 0.0 && !boxes_touch(a, b, c, d))
}

fn boxes_touch(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let (p, q) = (Aabb::of([a, b]), Aabb::of([c, d]));
    p.min.x <= q.max.x && q.min.x <= p.max.x && p.min.y <= q.max.y && q.min.y <= p.max.y
}

/// Whether the interiors of two simple polygons overlap (after shrinking both by the relative
/// [`crate::geom::SHRINK`], so polygons that only touch do not).
pub fn polygons_overlap(a: &[DVec2], b: &[DVec2]) -> bool {
    shrunk_overlap(&shrunk(a), &shrunk(b))
}

/// [`polygons_overlap`] of polygons already shrunk.
fn shrunk_overlap(a: &[DVec2], b: &[DVec2]) -> bool {
    let (ba, bb) = (Aabb::of(a.iter().copied()), Aabb::of(b.iter().copied()));
    // Only the segments of each polygon that reach into the other's box can cross the other.
    let near = |poly: &[DVec2], other: &Aabb| -> Vec<(DVec2, DVec2, Aabb)> {
        let n = poly.len();
        (0..n)
            .map(|i| (poly[i], poly[(i + 1) % n]))
            .map(|(p, q)| (p, q, Aabb::of([p, q])))
            .filter(|(_, _, b)| !b.apart(other))
            .collect()
    };
    let (sa, sb) = (near(a, &bb), near(b, &ba));
    for &(p, q, pq) in &sa {
        for &(r, s, rs) in &sb {
            // Segments whose boxes are apart cannot cross: the exact signs only for the others.
            if pq.apart(&rs) {
                continue;
            }
            let (o1, o2, o3, o4) = (
                orient(p, q, r),
                orient(p, q, s),
                orient(r, s, p),
                orient(r, s, q),
            );
            if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
                return true;
            }
        }
    }
    // A point outside a polygon's box is not inside it.
    let within = |p: &DVec2, b: &Aabb| b.min.cmple(*p).all() && b.max.cmpge(*p).all();
    a.iter().any(|p| within(p, &bb) && strictly_inside(*p, b))
        || b.iter().any(|p| within(p, &ba) && strictly_inside(*p, a))
}

fn strictly_inside(p: DVec2, poly: &[DVec2]) -> bool {
    let n = poly.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        // On the edge (within its box, and exactly on its line): on the boundary, not inside.
        let edge = Aabb::of([a, b]);
        if edge.min.cmple(p).all() && edge.max.cmpge(p).all() && orient(a, b, p) == 0.0 {
            return false;
        }
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

/// A spatial index of polygons that tabs must not overlap.
pub struct Obstacles {
    cell: f64,
    /// Each polygon's box, its corners shrunk by [`crate::geom::SHRINK`], and whether it is convex and
    /// counter-clockwise (then a polygon clearly outside one of its edges cannot overlap it).
    polys: Vec<(Aabb, Vec<DVec2>, bool)>,
    grid: FastMap<(i64, i64), Vec<u32>>,
}

impl Obstacles {
    /// An empty index with the given cell size (mm).
    pub fn new(cell: f64) -> Self {
        Obstacles {
            cell: cell.max(1e-3),
            polys: Vec::new(),
            grid: FastMap::default(),
        }
    }

    fn cells(&self, b: &Aabb) -> impl Iterator<Item = (i64, i64)> {
        b.cells(self.cell)
    }

    /// Adds a simple polygon (any winding).
    pub fn add(&mut self, poly: &[DVec2]) {
        let id = self.polys.len() as u32;
        let bounds = Aabb::of(poly.iter().copied());
        let cells: Vec<_> = self.cells(&bounds).collect();
        for c in cells {
            self.grid.entry(c).or_default().push(id);
        }
        let shr = shrunk(poly);
        let convex = is_convex_ccw(&shr);
        self.polys.push((bounds, shr, convex));
    }

    /// Whether a simple polygon overlaps any polygon in the index.
    pub fn hits(&self, poly: &[DVec2]) -> bool {
        let bounds = Aabb::of(poly.iter().copied());
        let shr = shrunk(poly);
        let mut seen = Vec::new();
        for c in self.cells(&bounds) {
            for &id in self.grid.get(&c).into_iter().flatten() {
                if !seen.contains(&id) {
                    seen.push(id);
                    let (b, other, convex) = &self.polys[id as usize];
                    let apart = b.min.x > bounds.max.x
                        || bounds.min.x > b.max.x
                        || b.min.y > bounds.max.y
                        || bounds.min.y > b.max.y;
                    // Quick answers first: boxes apart, or clearly outside an edge of a convex polygon.
                    let clear = apart || (*convex && outside_an_edge(&shr, other));
                    if !clear && shrunk_overlap(&shr, other) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Whether a polygon is strictly convex and counter-clockwise (every corner turns left, clearly).
fn is_convex_ccw(poly: &[DVec2]) -> bool {
    let n = poly.len();
    n >= 3
        && (0..n).all(|i| {
            let (a, b, c) = (poly[i], poly[(i + 1) % n], poly[(i + 2) % n]);
            (b - a).perp_dot(c - b) > 1e-9 * (b - a).length() * (c - b).length()
        })
}

/// Whether every corner of `a` lies clearly on the outer side of one edge of the convex counter-clockwise
/// polygon `b`: then their interiors are apart (a quick answer before the exact test; "clearly" is far above the
/// rounding error and far below the gap that shrinking leaves between polygons that touch).
fn outside_an_edge(a: &[DVec2], b: &[DVec2]) -> bool {
    let scale = a
        .iter()
        .chain(b)
        .fold(0.0f64, |m, p| m.max(p.x.abs()).max(p.y.abs()))
        .max(1.0);
    let n = b.len();
    (0..n).any(|i| {
        let (r, s) = (b[i], b[(i + 1) % n]);
        let d = s - r;
        let tol = 1e-10 * d.length() * scale;
        a.iter().all(|p| d.perp_dot(*p - r) < -tol)
    })
}

/// Outcome of fitting one tab.
#[derive(Debug, Clone, PartialEq)]
pub enum TabFit {
    /// Placed at the wanted height (or the highest its base allows).
    Full(Tab),
    /// Placed lower, to overlap nothing.
    Shortened(Tab),
    /// No room.
    Dropped,
}

/// Fits a tab on a base run, with the side angles `tapers` (degrees) at its start and end ([`corner_taper`]):
/// the wanted height, else lower heights, else none. A placed tab is added to the obstacles so later tabs
/// avoid it.
pub fn fit_tab(base: &[DVec2], wanted: f64, tapers: [f64; 2], obstacles: &mut Obstacles) -> TabFit {
    let length: f64 = base.windows(2).map(|w| w[0].distance(w[1])).sum();
    let first = fitting_height_tapered(length, wanted, tapers);
    let mut h = first;
    let mut blocked = false;
    while h >= MIN_TAB_MM {
        if let Some(tab) = tab_shape_tapered(base, h, tapers) {
            let poly = tab.polygon();
            if !obstacles.hits(&poly) {
                obstacles.add(&poly);
                return if blocked {
                    TabFit::Shortened(tab)
                } else {
                    TabFit::Full(tab)
                };
            }
            blocked = true;
        }
        h *= 0.75;
    }
    TabFit::Dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> DVec2 {
        DVec2::new(x, y)
    }

    #[test]
    fn tab_stands_on_the_right_of_its_base_with_tapered_ends() {
        let t = tab_shape(&[v(0.0, 0.0), v(20.0, 0.0)], 6.0).unwrap();
        assert_eq!(t.top.len(), 2);
        assert!((t.top[0] - v(6.0, -6.0)).length() < 1e-12, "{t:?}");
        assert!((t.top[1] - v(14.0, -6.0)).length() < 1e-12, "{t:?}");
        assert!((t.height() - 6.0).abs() < 1e-12);
        assert!(tab_shape(&[v(0.0, 0.0), v(10.0, 0.0)], 6.0).is_none());
        assert!((fitting_height(10.0, 6.0) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn tabs_meeting_at_a_reflex_corner_leave_a_v_notch_between_them() {
        // An L-shaped piece turning in at (10, 0) by a right angle (the piece on the left of a → b → c): the room
        // outside is 90°, so each tab's side is tapered to 35° and the sides stand 20° apart.
        let (a, b, c) = (v(0.0, 0.0), v(10.0, 0.0), v(10.0, -10.0));
        assert!((corner_taper(a, b, c) - 35.0).abs() < 1e-9);
        // Straight on and at a convex corner, the usual 45°.
        assert_eq!(
            corner_taper(v(0.0, 0.0), v(10.0, 0.0), v(20.0, 0.0)),
            TAPER_DEG
        );
        assert_eq!(
            corner_taper(v(0.0, 0.0), v(10.0, 0.0), v(10.0, 10.0)),
            TAPER_DEG
        );
        let t = 35.0;
        let first = tab_shape_tapered(&[a, b], 3.0, [TAPER_DEG, t]).unwrap();
        let second = tab_shape_tapered(&[b, c], 3.0, [t, TAPER_DEG]).unwrap();
        // The sides at the shared corner `b`: from `b` to each tab's top corner next to it.
        let side1 = *first.top.last().unwrap() - b;
        let side2 = second.top[0] - b;
        let opening = side1.angle_to(side2).abs().to_degrees();
        assert!((opening - NOTCH_OPENING_DEG).abs() < 1e-9, "{opening}");
        assert!(!polygons_overlap(&first.polygon(), &second.polygon()));
        // The steeper side takes a longer base for its height.
        assert!(fitting_height_tapered(10.0, 6.0, [TAPER_DEG, t]) < fitting_height(10.0, 6.0));
    }

    #[test]
    fn a_tab_on_a_gently_curved_run_follows_it_at_its_height() {
        // Three edges of a convex arc (the island is on the left, so the tab goes outward, to the right).
        let base: Vec<DVec2> = (0..4)
            .map(|i| {
                let a = 0.3 - 0.1 * i as f64;
                v(60.0 * a.sin(), 60.0 * a.cos())
            })
            .collect();
        let t = tab_shape(&base, 5.0).unwrap();
        for p in &t.top[1..t.top.len() - 1] {
            assert!((p.length() - 60.0 - 5.0).abs() < 0.1, "{}", p.length());
        }
    }

    #[test]
    fn a_tab_over_an_obstacle_is_shortened_then_dropped() {
        let mut obs = Obstacles::new(5.0);
        // A strip 4–5 mm beside the base line (on the tab's side).
        obs.add(&[v(5.0, -5.0), v(15.0, -5.0), v(15.0, -4.0), v(5.0, -4.0)]);
        match fit_tab(&[v(0.0, 0.0), v(20.0, 0.0)], 6.0, [TAPER_DEG; 2], &mut obs) {
            TabFit::Shortened(t) => assert!(t.height() < 4.0 && t.height() >= MIN_TAB_MM, "{t:?}"),
            other => panic!("{other:?}"),
        }
        let mut wall = Obstacles::new(5.0);
        wall.add(&[v(-5.0, -1.0), v(25.0, -1.0), v(25.0, -0.5), v(-5.0, -0.5)]);
        assert_eq!(
            fit_tab(&[v(0.0, 0.0), v(20.0, 0.0)], 6.0, [TAPER_DEG; 2], &mut wall),
            TabFit::Dropped
        );
    }

    #[test]
    fn polygons_that_touch_do_not_overlap_but_crossing_ones_do() {
        let a = [v(0.0, 0.0), v(2.0, 0.0), v(2.0, 2.0), v(0.0, 2.0)];
        let l = [
            v(2.0, 0.0),
            v(4.0, 0.0),
            v(4.0, 1.0),
            v(3.0, 1.0),
            v(3.0, 2.0),
            v(2.0, 2.0),
        ];
        assert!(!polygons_overlap(&a, &l));
        let c = [v(1.0, 1.0), v(3.0, 1.0), v(3.0, 3.0)];
        assert!(polygons_overlap(&a, &c));
    }
}
