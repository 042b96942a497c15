//! Closed cut paths rounded to a cutter's step without losing their shape's validity.
//!
//! A cutter takes whole steps: a Cameo moves in 0.05 mm units, a GRBL laser is sent three decimals. Rounded
//! point by point, two parts of an outline that pass within a step of each other (the two sides of a narrow
//! gap between glue tabs, a slit opened by a few micrometres) can land on one grid line and touch or cross,
//! and then the polygon the machine is sent is no longer the simple polygon the pattern holds.
//!
//! [`snap_rings`] rounds every point to the nearest grid point and then, wherever two edges meet that should
//! not (any two edges of the page's rings but the neighbours along one ring, which share only their corner),
//! moves one of their corners to another grid point nearby, the one that removes the most meetings, until none
//! are left. No point moves by more than [`MAX_MOVE_STEPS`] steps in either axis from where it was, a tenth of
//! a millimetre on a Cameo. Every test is exact, in integer grid units.

use crate::fast_hash::{FastMap, FastSet};
use crate::pattern::Point2;

/// A point on the grid, in steps.
pub type GridPoint = [i64; 2];

/// How far (in steps, along each axis) a point may move from its exact position to part two edges.
pub const MAX_MOVE_STEPS: f64 = 2.0;

/// The rings on the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapped {
    /// Per ring given, per point given: its grid point. Consecutive points may share one.
    pub rings: Vec<Vec<GridPoint>>,
    /// Meetings of two edges that no move within [`MAX_MOVE_STEPS`] could part, and rings that shrank to fewer
    /// than three grid points. Zero when every ring is a simple polygon, apart from all the others.
    pub unresolved: usize,
}

/// Rounds closed rings (no repeated last point) to a grid of `step` (mm per step, above zero), keeping each a
/// simple polygon and apart from every other ring: see the module documentation.
pub fn snap_rings(rings: &[Vec<Point2>], step: f64) -> Snapped {
    let mut s = State::new(rings, step);
    s.repair();
    let unresolved = s.conflicts().len() + s.degenerate;
    let out = rings
        .iter()
        .enumerate()
        .map(|(r, ring)| (0..ring.len()).map(|i| s.pos[s.vertex_of[r][i]]).collect())
        .collect();
    Snapped {
        rings: out,
        unresolved,
    }
}

/// Whether grid rings (no repeated last point, consecutive duplicates allowed) are simple polygons, each apart
/// from all the others: the number of meetings of two edges that should not meet plus the rings of fewer than
/// three distinct points. Zero when valid.
pub fn grid_faults(rings: &[Vec<GridPoint>]) -> usize {
    let as_points: Vec<Vec<Point2>> = rings
        .iter()
        .map(|r| r.iter().map(|p| [p[0] as f64, p[1] as f64]).collect())
        .collect();
    let s = State::new(&as_points, 1.0);
    s.conflicts().len() + s.degenerate
}

/// Rounds of repair; each moves every corner it can improve once.
const ROUNDS: usize = 16;

struct State {
    /// Per vertex (consecutive input points that round to one grid point share one): its grid point.
    pos: Vec<GridPoint>,
    /// Per vertex: its exact position in steps (of its first input point).
    exact: Vec<[f64; 2]>,
    /// Per vertex: the vertex before and after it on its ring.
    prev: Vec<usize>,
    next: Vec<usize>,
    /// Per input ring and point: its vertex.
    vertex_of: Vec<Vec<usize>>,
    /// Per vertex: whether its ring takes part (three vertices or more).
    live: Vec<bool>,
    /// Rings that rounded to fewer than three vertices.
    degenerate: usize,
    /// Segment `v` runs from vertex `v` to `next[v]`. Grid of cells to the segments whose box reaches them.
    cells: FastMap<[i64; 2], Vec<usize>>,
    cell: i64,
}

impl State {
    fn new(rings: &[Vec<Point2>], step: f64) -> State {
        let mut s = State {
            pos: Vec::new(),
            exact: Vec::new(),
            prev: Vec::new(),
            next: Vec::new(),
            vertex_of: Vec::with_capacity(rings.len()),
            live: Vec::new(),
            degenerate: 0,
            cells: FastMap::default(),
            cell: 1,
        };
        for ring in rings {
            let first = s.pos.len();
            let mut of = Vec::with_capacity(ring.len());
            for p in ring {
                let e = [p[0] / step, p[1] / step];
                let g = [e[0].round() as i64, e[1].round() as i64];
                if s.pos.len() > first && s.pos.last() == Some(&g) {
                    of.push(s.pos.len() - 1);
                    continue;
                }
                of.push(s.pos.len());
                s.pos.push(g);
                s.exact.push(e);
            }
            // The ring's last vertex and its first may be one grid point.
            if s.pos.len() > first + 1 && s.pos.last() == s.pos.get(first) {
                let last = s.pos.len() - 1;
                for v in of.iter_mut().filter(|v| **v == last) {
                    *v = first;
                }
                s.pos.pop();
                s.exact.pop();
            }
            let n = s.pos.len() - first;
            let live = n >= 3;
            if !live && !ring.is_empty() {
                s.degenerate += 1;
            }
            for k in 0..n {
                s.prev.push(first + (k + n - 1) % n);
                s.next.push(first + (k + 1) % n);
                s.live.push(live);
            }
            s.vertex_of.push(of);
        }
        // Cells about as large as a typical segment.
        let mut lengths: Vec<i64> = (0..s.pos.len())
            .filter(|&v| s.live[v])
            .map(|v| {
                let (a, b) = (s.pos[v], s.pos[s.next[v]]);
                (a[0] - b[0]).abs().max((a[1] - b[1]).abs())
            })
            .collect();
        if !lengths.is_empty() {
            let mid = lengths.len() / 2;
            s.cell = (*lengths.select_nth_unstable(mid).1).max(8);
        }
        for v in 0..s.pos.len() {
            if s.live[v] {
                s.register(v);
            }
        }
        s
    }

    /// The cells a segment from `a` to `b` passes through: per column of cells it crosses, the rows between
    /// its lowest and highest point in that column.
    fn cells_of(&self, a: GridPoint, b: GridPoint) -> impl Iterator<Item = [i64; 2]> {
        let c = self.cell;
        let (a, b) = if a[0] <= b[0] { (a, b) } else { (b, a) };
        let (x0, x1) = (a[0].div_euclid(c), b[0].div_euclid(c));
        let dx = (b[0] - a[0]) as f64;
        let y_at = move |x: i64| {
            if dx == 0.0 {
                a[1] as f64
            } else {
                a[1] as f64 + (b[1] - a[1]) as f64 * ((x - a[0]) as f64 / dx)
            }
        };
        (x0..=x1).flat_map(move |col| {
            // The part of the segment in this column (and a hair of the next: its points between two grid
            // lines belong here too).
            let left = (col * c).max(a[0]);
            let right = ((col + 1) * c).min(b[0]);
            let (ya, yb) = if dx == 0.0 {
                (a[1] as f64, b[1] as f64)
            } else {
                (y_at(left), y_at(right))
            };
            let lo = (ya.min(yb).floor() as i64).div_euclid(c);
            let hi = (ya.max(yb).ceil() as i64).div_euclid(c);
            (lo..=hi).map(move |row| [col, row])
        })
    }

    fn register(&mut self, seg: usize) {
        let (a, b) = (self.pos[seg], self.pos[self.next[seg]]);
        let cells: Vec<[i64; 2]> = self.cells_of(a, b).collect();
        for c in cells {
            self.cells.entry(c).or_default().push(seg);
        }
    }

    fn unregister(&mut self, seg: usize) {
        let (a, b) = (self.pos[seg], self.pos[self.next[seg]]);
        let cells: Vec<[i64; 2]> = self.cells_of(a, b).collect();
        for c in cells {
            if let Some(list) = self.cells.get_mut(&c) {
                list.retain(|&s| s != seg);
            }
        }
    }

    /// Whether segments `s` and `t` meet where they should not.
    fn conflict(&self, s: usize, t: usize) -> bool {
        if s == t {
            return false;
        }
        let (a, b) = (self.pos[s], self.pos[self.next[s]]);
        let (c, d) = (self.pos[t], self.pos[self.next[t]]);
        if self.next[s] == t {
            // a → b → d: only a turn straight back (b's edges overlapping) is a meeting.
            return folds_back(a, b, d);
        }
        if self.next[t] == s {
            return folds_back(c, d, b);
        }
        segments_meet(a, b, c, d)
    }

    /// Every pair of segments that meet where they should not.
    fn conflicts(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        // A pair of segments can share several cells only if both reach over more than one.
        let mut wide = vec![false; self.pos.len()];
        let mut cells_per_segment: FastMap<usize, usize> = FastMap::default();
        for list in self.cells.values() {
            for &s in list {
                *cells_per_segment.entry(s).or_default() += 1;
            }
        }
        for (s, n) in cells_per_segment {
            wide[s] = n > 1;
        }
        let mut seen = FastSet::default();
        for list in self.cells.values() {
            for (i, &s) in list.iter().enumerate() {
                for &t in &list[i + 1..] {
                    let key = (s.min(t), s.max(t));
                    if wide[s] && wide[t] && !seen.insert(key) {
                        continue;
                    }
                    if self.conflict(s, t) {
                        out.push(key);
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// How many meetings the two segments at vertex `v` take part in (each pair once).
    fn meetings_at(&self, v: usize) -> usize {
        let (sp, sn) = (self.prev[v], v);
        let mut count = usize::from(self.conflict(sp, sn));
        let mut seen = FastSet::default();
        for seg in [sp, sn] {
            let (a, b) = (self.pos[seg], self.pos[self.next[seg]]);
            for c in self.cells_of(a, b) {
                let Some(list) = self.cells.get(&c) else {
                    continue;
                };
                for &t in list {
                    if t == sp || t == sn || !seen.insert((seg, t)) {
                        continue;
                    }
                    count += usize::from(self.conflict(seg, t));
                }
            }
        }
        count
    }

    /// Moves vertex `v` to `to`, keeping the cells current.
    fn move_to(&mut self, v: usize, to: GridPoint) {
        let sp = self.prev[v];
        self.unregister(sp);
        self.unregister(v);
        self.pos[v] = to;
        self.register(sp);
        self.register(v);
    }

    /// How many meetings vertex `v` would take part in at `to` (the cells are looked up for the moved
    /// segments; the other segments are where they are).
    fn meetings_if(&mut self, v: usize, to: GridPoint) -> usize {
        let from = self.pos[v];
        self.pos[v] = to;
        // The moved segments are still filed under their old cells: look them up at the new ones, and skip them
        // where they are found.
        let n = self.meetings_at(v);
        self.pos[v] = from;
        n
    }

    /// The grid points vertex `v` may move to, nearest its exact position first.
    fn candidates(&self, v: usize) -> Vec<GridPoint> {
        let e = self.exact[v];
        let r = MAX_MOVE_STEPS;
        let mut out: Vec<(f64, GridPoint)> = Vec::new();
        for x in (e[0] - r).ceil() as i64..=(e[0] + r).floor() as i64 {
            for y in (e[1] - r).ceil() as i64..=(e[1] + r).floor() as i64 {
                let g = [x, y];
                if g == self.pos[v] || g == self.pos[self.prev[v]] || g == self.pos[self.next[v]] {
                    continue;
                }
                let d = (x as f64 - e[0]).powi(2) + (y as f64 - e[1]).powi(2);
                out.push((d, g));
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out.into_iter().map(|(_, g)| g).collect()
    }

    /// Moves corners of meeting segments until no meeting is left or no move helps.
    fn repair(&mut self) {
        for _ in 0..ROUNDS {
            let found = self.conflicts();
            if found.is_empty() {
                return;
            }
            let mut moved = false;
            for (s, t) in found {
                if !self.conflict(s, t) {
                    continue;
                }
                let mut corners = vec![s, self.next[s], t, self.next[t]];
                corners.sort_unstable();
                corners.dedup();
                // The best single move: most meetings removed, then the shortest move.
                let mut best: Option<(usize, usize, GridPoint)> = None;
                for &v in &corners {
                    let now = self.meetings_at(v);
                    for to in self.candidates(v) {
                        let then = self.meetings_if(v, to);
                        if then < now && best.is_none_or(|(gain, _, _)| now - then > gain) {
                            best = Some((now - then, v, to));
                        }
                    }
                }
                if let Some((_, v, to)) = best {
                    self.move_to(v, to);
                    moved = true;
                }
            }
            if !moved {
                return;
            }
        }
    }
}

/// The sign of the turn a → b → c: positive left, negative right, zero straight.
fn orient(a: GridPoint, b: GridPoint, c: GridPoint) -> i128 {
    let (ux, uy) = ((b[0] - a[0]) as i128, (b[1] - a[1]) as i128);
    let (vx, vy) = ((c[0] - a[0]) as i128, (c[1] - a[1]) as i128);
    (ux * vy - uy * vx).signum()
}

/// Whether `c`, on the line through `a` and `b`, lies on the segment between them.
fn on_segment(a: GridPoint, b: GridPoint, c: GridPoint) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

/// Whether closed segments a–b and c–d share any point.
fn segments_meet(a: GridPoint, b: GridPoint, c: GridPoint, d: GridPoint) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    if o1 * o2 < 0 && o3 * o4 < 0 {
        return true;
    }
    (o1 == 0 && on_segment(a, b, c))
        || (o2 == 0 && on_segment(a, b, d))
        || (o3 == 0 && on_segment(c, d, a))
        || (o4 == 0 && on_segment(c, d, b))
}

/// Whether the path a → b → c turns straight back at `b`, so that its two edges overlap.
fn folds_back(a: GridPoint, b: GridPoint, c: GridPoint) -> bool {
    if orient(a, b, c) != 0 {
        return false;
    }
    let (u, w) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
    (u[0] as i128 * w[0] as i128 + u[1] as i128 * w[1] as i128) < 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64, side: f64) -> Vec<Point2> {
        vec![[x, y], [x + side, y], [x + side, y + side], [x, y + side]]
    }

    fn moved_most(given: &[Vec<Point2>], out: &Snapped, step: f64) -> f64 {
        let mut most: f64 = 0.0;
        for (r, ring) in given.iter().enumerate() {
            for (p, g) in ring.iter().zip(&out.rings[r]) {
                most = most
                    .max((p[0] / step - g[0] as f64).abs())
                    .max((p[1] / step - g[1] as f64).abs());
            }
        }
        most
    }

    /// A ring that rounded point by point to a 0.05 mm grid touches or crosses itself, and is valid snapped,
    /// with no point moved further than allowed.
    fn faulty_rounded_valid_snapped(ring: Vec<Point2>) {
        let step = 0.05;
        let naive: Vec<GridPoint> = ring
            .iter()
            .map(|p| [(p[0] / step).round() as i64, (p[1] / step).round() as i64])
            .collect();
        assert!(grid_faults(std::slice::from_ref(&naive)) > 0);
        let out = snap_rings(std::slice::from_ref(&ring), step);
        assert_eq!(out.unresolved, 0);
        assert_eq!(grid_faults(&out.rings), 0);
        assert!(moved_most(std::slice::from_ref(&ring), &out, step) <= MAX_MOVE_STEPS);
    }

    #[test]
    fn a_ring_far_from_everything_is_rounded_point_by_point() {
        let ring = vec![[1.02, 1.01], [9.97, 1.04], [5.01, 7.49]];
        let out = snap_rings(std::slice::from_ref(&ring), 0.05);
        assert_eq!(out.unresolved, 0);
        assert_eq!(out.rings[0], vec![[20, 20], [199, 21], [100, 150]]);
    }

    #[test]
    fn a_slit_two_micrometres_wide_is_opened_to_a_step() {
        // The outline goes out along a tab's taper to (10, 5) and back 2 µm beside itself: rounded to 0.05 mm
        // both sides land on one line and overlap.
        let ring = vec![
            [0.0, 0.0],
            [5.0, 0.0],
            [10.0, 5.0],
            [5.0, 0.002],
            [20.0, 0.0],
            [20.0, 20.0],
            [0.0, 20.0],
        ];
        faulty_rounded_valid_snapped(ring);
    }

    #[test]
    fn a_corner_fifteen_micrometres_from_another_edge_is_kept_off_it() {
        // A notch whose one side passes 15 µm from the other side's corner (spot's piece A at default settings).
        let ring = vec![
            [82.8099, 158.7662],
            [79.378, 154.5707],
            [85.6157, 149.373],
            [79.6568, 154.8881],
            [83.5917, 158.6157],
            [90.0, 165.0],
            [75.0, 165.0],
        ];
        faulty_rounded_valid_snapped(ring);
    }

    #[test]
    fn rings_that_would_touch_once_rounded_are_kept_apart() {
        // Two pieces 0.02 mm apart: on a 0.05 mm grid their facing edges fall on one line.
        let rings = vec![square(0.0, 0.0, 10.0), square(10.02, 0.0, 10.0)];
        let out = snap_rings(&rings, 0.05);
        assert_eq!(out.unresolved, 0);
        assert_eq!(grid_faults(&out.rings), 0);
        assert!(moved_most(&rings, &out, 0.05) <= MAX_MOVE_STEPS);
    }

    #[test]
    fn grid_faults_finds_crossings_touches_and_spikes() {
        let bowtie = vec![[0, 0], [10, 10], [10, 0], [0, 10]];
        assert_eq!(grid_faults(&[bowtie]), 1);
        let pinch = vec![[0, 0], [10, 0], [5, 5], [10, 10], [0, 10], [5, 5]];
        assert!(grid_faults(&[pinch]) > 0);
        let spike = vec![[0, 0], [10, 0], [20, 0], [10, 0], [10, 10], [0, 10]];
        assert!(grid_faults(&[spike]) > 0);
        let two_points = vec![[0, 0], [10, 0], [0, 0]];
        assert_eq!(grid_faults(&[two_points]), 1);
        let fine = vec![[0, 0], [10, 0], [10, 10], [0, 10]];
        assert_eq!(grid_faults(&[fine]), 0);
    }
}
