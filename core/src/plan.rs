//! Tool paths: from a pattern page to an ordered list of strokes per line kind.
//!
//! The order rules: passes per kind in the order draw → score → cut, so a piece is never cut loose before it is
//! scored; inner contours (holes, slots) before the outline that contains them; multi-pass repeats a closed path
//! without lifting; closed cuts get an overcut.

use crate::pattern::{Path, PathKind, Pattern, Point2};
use serde::{Deserialize, Serialize};

/// Per line kind: how many passes and how much overcut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KindPlan {
    /// How many times each path of this kind is followed (at least 1).
    pub passes: u32,
    /// For closed paths: how far past the start the last pass goes, in mm.
    pub overcut_mm: f64,
}

/// How to build a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanOptions {
    /// Settings for draw paths.
    pub draw: KindPlan,
    /// Settings for score paths.
    pub score: KindPlan,
    /// Settings for cut paths.
    pub cut: KindPlan,
    /// Reorder paths to keep pen-up travel short (otherwise keep the pattern's order within the rules).
    pub optimize: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            draw: KindPlan {
                passes: 1,
                overcut_mm: 0.0,
            },
            score: KindPlan {
                passes: 1,
                overcut_mm: 0.0,
            },
            cut: KindPlan {
                passes: 1,
                overcut_mm: 0.5,
            },
            optimize: true,
        }
    }
}

impl PlanOptions {
    /// The settings of one kind.
    pub fn kind(&self, kind: PathKind) -> &KindPlan {
        match kind {
            PathKind::Draw => &self.draw,
            PathKind::Score => &self.score,
            PathKind::Cut => &self.cut,
        }
    }
}

/// One pen-down stroke: the tool goes down at the first point, follows the points and lifts at the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    /// The points in mm on the page (passes and overcut already expanded).
    pub points: Vec<Point2>,
    /// The piece it belongs to, if any.
    pub piece: Option<String>,
}

/// All strokes of one line kind, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pass {
    /// The line kind.
    pub kind: PathKind,
    /// The strokes in cutting order.
    pub strokes: Vec<Stroke>,
}

/// The ordered passes for one page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Page index in the pattern.
    pub page: usize,
    /// Sheet width and height in mm.
    pub sheet_mm: [f64; 2],
    /// Passes in the order draw, score, cut (kinds without paths are left out).
    pub passes: Vec<Pass>,
}

/// Machine speeds for the time estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Speeds {
    /// Pen-down speed per kind, mm/s: draw, score, cut.
    pub down_mm_s: [f64; 3],
    /// Pen-up travel speed, mm/s.
    pub travel_mm_s: f64,
    /// Time per tool lift and lower, seconds.
    pub lift_s: f64,
}

impl Plan {
    /// Builds the plan of one page of a pattern.
    ///
    /// Passes come in the order draw → score → cut. Within the cut pass, a path that lies inside a closed path of
    /// the same piece (a hole, a slot, or an open slit into the piece) comes before it. With `options.optimize`, the order within
    /// these rules, the vertex where each closed path starts and the direction of each open path are chosen to
    /// keep the pen-up travel short (nearest neighbour, then 2-opt and Or-opt moves and a re-choice of start
    /// vertices); each pass starts where the one before it ended. Without it, the pattern's order is kept as far
    /// as the rules allow and every path starts at its first point. Paths with fewer than two points are left
    /// out. The result depends only on the input.
    pub fn build(pattern: &Pattern, page: usize, options: &PlanOptions) -> Plan {
        let mut passes = Vec::new();
        let mut at: Point2 = [0.0, 0.0];
        for kind in [PathKind::Draw, PathKind::Score, PathKind::Cut] {
            let paths: Vec<&Path> = pattern
                .paths_on(page)
                .filter(|p| p.kind == kind && p.points.len() >= 2)
                .collect();
            if paths.is_empty() {
                continue;
            }
            let settings = options.kind(kind);
            let items: Vec<Item> = paths
                .iter()
                .map(|p| Item::new(p, settings.passes.max(1)))
                .collect();
            let inner_first = kind == PathKind::Cut;
            let before = if inner_first {
                containment(&items, &paths)
            } else {
                vec![Vec::new(); items.len()]
            };
            let tour = if options.optimize {
                order::optimise(&items, &before, at)
            } else {
                order::pattern_order(&items, &before)
            };
            let strokes: Vec<Stroke> = tour
                .iter()
                .map(|&(i, opt)| expand(paths[i], &items[i], opt, settings))
                .collect();
            if let Some(last) = strokes.last().and_then(|s| s.points.last()) {
                at = *last;
            }
            passes.push(Pass { kind, strokes });
        }
        Plan {
            page,
            sheet_mm: [pattern.sheet.width, pattern.sheet.height],
            passes,
        }
    }

    /// The plans of every page of a pattern, in page order.
    pub fn build_all(pattern: &Pattern, options: &PlanOptions) -> Vec<Plan> {
        (0..pattern.pages)
            .map(|page| Plan::build(pattern, page, options))
            .collect()
    }

    /// The plan as a cutter with a grid of `step` mm is sent it, and how many faults were left.
    ///
    /// Every closed cut (an outline or a hole, followed once or more and overcut) is put on the grid together
    /// with the page's other closed cuts by [`snap::snap_rings`](crate::snap::snap_rings), so that each stays a
    /// simple polygon apart from all the others once rounded; every other point is rounded to the nearest grid
    /// point. The count is [`Snapped::unresolved`](crate::snap::Snapped::unresolved): zero when the closed
    /// cuts are valid on the grid.
    pub fn snapped(&self, step: f64) -> (Plan, usize) {
        let round = |p: Point2| [(p[0] / step).round() * step, (p[1] / step).round() * step];
        let mut rings: Vec<Vec<Point2>> = Vec::new();
        // (pass, stroke, ring length) of every closed cut.
        let mut closed: Vec<(usize, usize, usize)> = Vec::new();
        for (i, pass) in self.passes.iter().enumerate() {
            if pass.kind != PathKind::Cut {
                continue;
            }
            for (j, stroke) in pass.strokes.iter().enumerate() {
                if let Some(k) = ring_length(&stroke.points) {
                    rings.push(stroke.points[..k].to_vec());
                    closed.push((i, j, k));
                }
            }
        }
        let grid = crate::snap::snap_rings(&rings, step);
        let mut out = self.clone();
        for pass in &mut out.passes {
            for stroke in &mut pass.strokes {
                for p in &mut stroke.points {
                    *p = round(*p);
                }
            }
        }
        let mm = |g: crate::snap::GridPoint| [g[0] as f64 * step, g[1] as f64 * step];
        for (r, &(i, j, k)) in closed.iter().enumerate() {
            let given = &self.passes[i].strokes[j].points;
            let on = &grid.rings[r];
            let points = &mut out.passes[i].strokes[j].points;
            for (q, p) in given.iter().enumerate() {
                points[q] = if *p == given[q % k] {
                    mm(on[q % k])
                } else {
                    // The overcut's end, partway along an edge: the same share of the edge on the grid.
                    let (a, b) = (given[(q + k - 1) % k], given[q % k]);
                    let len = dist(a, b);
                    let t = if len > 0.0 { dist(a, *p) / len } else { 0.0 };
                    let (ga, gb) = (mm(on[(q + k - 1) % k]), mm(on[q % k]));
                    round([ga[0] + (gb[0] - ga[0]) * t, ga[1] + (gb[1] - ga[1]) * t])
                };
            }
        }
        (out, grid.unresolved)
    }

    /// Every stroke with its kind, in order.
    pub fn strokes(&self) -> impl Iterator<Item = (PathKind, &Stroke)> {
        self.passes
            .iter()
            .flat_map(|p| p.strokes.iter().map(move |s| (p.kind, s)))
    }

    /// Pen-down length per kind (draw, score, cut), in mm.
    pub fn down_length_mm(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (kind, s) in self.strokes() {
            out[kind_index(kind)] += polyline_length(&s.points);
        }
        out
    }

    /// Pen-up travel from the origin through every stroke and back to the origin, in mm.
    pub fn travel_mm(&self) -> f64 {
        let mut at = [0.0, 0.0];
        let mut total = 0.0;
        for (_, s) in self.strokes() {
            if let (Some(first), Some(last)) = (s.points.first(), s.points.last()) {
                total += dist(at, *first);
                at = *last;
            }
        }
        total + dist(at, [0.0, 0.0])
    }

    /// Number of strokes.
    pub fn stroke_count(&self) -> usize {
        self.passes.iter().map(|p| p.strokes.len()).sum()
    }

    /// The smallest box `[min_x, min_y, max_x, max_y]` holding every stroke, or `None` for an empty plan.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        let mut b: Option<[f64; 4]> = None;
        for (_, s) in self.strokes() {
            for p in &s.points {
                let e = b.get_or_insert([p[0], p[1], p[0], p[1]]);
                e[0] = e[0].min(p[0]);
                e[1] = e[1].min(p[1]);
                e[2] = e[2].max(p[0]);
                e[3] = e[3].max(p[1]);
            }
        }
        b
    }

    /// Estimated run time in seconds.
    pub fn estimate_s(&self, speeds: &Speeds) -> f64 {
        let down = self.down_length_mm();
        let mut t = self.travel_mm() / speeds.travel_mm_s.max(1e-6);
        for (i, len) in down.iter().enumerate() {
            t += len / speeds.down_mm_s[i].max(1e-6);
        }
        t + self.stroke_count() as f64 * speeds.lift_s
    }
}

/// Index of a kind in `[draw, score, cut]` arrays.
pub fn kind_index(kind: PathKind) -> usize {
    match kind {
        PathKind::Draw => 0,
        PathKind::Score => 1,
        PathKind::Cut => 2,
    }
}

/// A path as the orderer sees it: its points and where the tool can enter and leave it.
struct Item {
    /// The points; for a closed path, the ring without a repeated last point.
    pts: Vec<Point2>,
    /// A closed ring (at least three distinct points); the tool may enter at any vertex.
    closed: bool,
    /// The tool leaves where it entered (a closed ring, or an open path followed an even number of times).
    returns: bool,
}

impl Item {
    fn new(path: &Path, passes: u32) -> Item {
        let mut pts = path.points.clone();
        if path.closed {
            while pts.len() > 1 && pts.first() == pts.last() {
                pts.pop();
            }
        }
        let closed = path.closed && pts.len() >= 3;
        if !closed && path.closed && pts.len() == 2 {
            // A "closed" path of two points is a line there and back.
            let first = pts[0];
            pts.push(first);
        }
        let returns = closed || passes & 1 == 0;
        Item {
            pts,
            closed,
            returns,
        }
    }

    /// How many ways in: every vertex of a ring, either end of an open path.
    fn options(&self) -> usize {
        if self.closed {
            self.pts.len()
        } else {
            2
        }
    }

    fn entry(&self, opt: usize) -> Point2 {
        if self.closed || opt == 0 {
            self.pts[opt.min(self.pts.len() - 1)]
        } else {
            self.pts[self.pts.len() - 1]
        }
    }

    fn exit(&self, opt: usize) -> Point2 {
        if self.returns {
            self.entry(opt)
        } else if opt == 0 {
            self.pts[self.pts.len() - 1]
        } else {
            self.pts[0]
        }
    }

    /// The way in that runs this item backwards (entry and exit swapped).
    fn reversed(&self, opt: usize) -> usize {
        if self.returns {
            opt
        } else {
            1 - opt
        }
    }
}

/// For each item, the items that must come before it: the closed items of the same piece that lie inside it.
fn containment(items: &[Item], paths: &[&Path]) -> Vec<Vec<usize>> {
    let n = items.len();
    let boxes: Vec<[f64; 4]> = items.iter().map(|it| bbox(&it.pts)).collect();
    let areas: Vec<f64> = items.iter().map(|it| ring_area(&it.pts).abs()).collect();
    let mut before = vec![Vec::new(); n];
    for outer in 0..n {
        if !items[outer].closed {
            continue;
        }
        for inner in 0..n {
            // Holes and slots, and slits (open cuts into the piece): before the outline around them.
            if inner == outer || paths[inner].piece != paths[outer].piece {
                continue;
            }
            let (bi, bo) = (boxes[inner], boxes[outer]);
            let in_box = bi[0] >= bo[0] && bi[1] >= bo[1] && bi[2] <= bo[2] && bi[3] <= bo[3];
            if !in_box || areas[inner] >= areas[outer] {
                continue;
            }
            let inside = items[inner]
                .pts
                .iter()
                .filter(|p| point_in_ring(**p, &items[outer].pts))
                .count();
            // A slit starts on the outline: half its points inside is enough.
            let enough = if items[inner].closed {
                2 * inside > items[inner].pts.len()
            } else {
                2 * inside >= items[inner].pts.len()
            };
            if enough {
                before[outer].push(inner);
            }
        }
    }
    before
}

fn bbox(pts: &[Point2]) -> [f64; 4] {
    pts.iter().fold(
        [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        },
    )
}

fn ring_area(pts: &[Point2]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1])
        .sum::<f64>()
        / 2.0
}

/// Even-odd point in polygon.
fn point_in_ring(p: Point2, ring: &[Point2]) -> bool {
    let n = ring.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Ordering of the items of one pass: a tour is a list of `(item, way in)`.
mod order {
    use super::{dist, Item, Point2};

    /// How far apart (in tour positions) the ends of a 2-opt or Or-opt move may be.
    const WINDOW: usize = 120;
    /// The longest run of items an Or-opt move carries.
    const OR_LEN: usize = 3;
    /// The most rounds of local improvement.
    const ROUNDS: usize = 50;
    /// Improvements smaller than this (mm) are not taken, so the search ends.
    const EPS: f64 = 1e-9;

    /// The pattern's order, except that an item waits until the items that must come before it are done.
    pub(super) fn pattern_order(items: &[Item], before: &[Vec<usize>]) -> Vec<(usize, usize)> {
        let n = items.len();
        let mut done = vec![false; n];
        let mut tour = Vec::with_capacity(n);
        while tour.len() < n {
            let next = (0..n).find(|&i| !done[i] && before[i].iter().all(|&b| done[b]));
            // A cycle cannot occur (containment is strict), but never loop forever: take the first left.
            let i = next.or_else(|| (0..n).find(|&i| !done[i])).unwrap_or(0);
            done[i] = true;
            tour.push((i, 0));
        }
        tour
    }

    /// Nearest neighbour from `start`, then 2-opt, Or-opt and re-chosen ways in until nothing improves.
    pub(super) fn optimise(
        items: &[Item],
        before: &[Vec<usize>],
        start: Point2,
    ) -> Vec<(usize, usize)> {
        let mut after = vec![Vec::new(); items.len()];
        for (i, b) in before.iter().enumerate() {
            for &j in b {
                after[j].push(i);
            }
        }
        let mut t = Tour {
            items,
            before,
            after: &after,
            start,
            seq: nearest_neighbour(items, before, start),
            pos: vec![],
        };
        t.reindex();
        for _ in 0..ROUNDS {
            let mut better = t.two_opt();
            better |= t.or_opt();
            better |= t.rechoose();
            if !better {
                break;
            }
        }
        t.seq
    }

    /// Greedy: always go to the nearest way in of an item whose inner items are done.
    pub(super) fn nearest_neighbour(
        items: &[Item],
        before: &[Vec<usize>],
        start: Point2,
    ) -> Vec<(usize, usize)> {
        let n = items.len();
        let mut pending: Vec<usize> = before.iter().map(Vec::len).collect();
        let mut after = vec![Vec::new(); n];
        for (i, b) in before.iter().enumerate() {
            for &j in b {
                after[j].push(i);
            }
        }
        let mut done = vec![false; n];
        let mut at = start;
        let mut seq = Vec::with_capacity(n);
        for _ in 0..n {
            let mut best: Option<(f64, usize, usize)> = None;
            for (i, item) in items.iter().enumerate() {
                if done[i] || pending[i] > 0 {
                    continue;
                }
                for opt in 0..item.options() {
                    let d = dist(at, item.entry(opt));
                    if best.is_none_or(|b| d < b.0) {
                        best = Some((d, i, opt));
                    }
                }
            }
            // Nothing available only if constraints form a cycle, which containment cannot make.
            let (_, i, opt) =
                best.unwrap_or_else(|| (0.0, (0..n).find(|&i| !done[i]).unwrap_or(0), 0));
            done[i] = true;
            for &a in &after[i] {
                pending[a] = pending[a].saturating_sub(1);
            }
            at = items[i].exit(opt);
            seq.push((i, opt));
        }
        seq
    }

    /// Pen-up travel of a tour from `start` (not counting the way back).
    #[cfg(test)]
    pub(super) fn travel(items: &[Item], seq: &[(usize, usize)], start: Point2) -> f64 {
        let mut at = start;
        let mut total = 0.0;
        for &(i, opt) in seq {
            total += dist(at, items[i].entry(opt));
            at = items[i].exit(opt);
        }
        total
    }

    struct Tour<'a> {
        items: &'a [Item],
        before: &'a [Vec<usize>],
        after: &'a [Vec<usize>],
        start: Point2,
        seq: Vec<(usize, usize)>,
        /// Position in `seq` of each item.
        pos: Vec<usize>,
    }

    impl Tour<'_> {
        fn reindex(&mut self) {
            self.pos = vec![0; self.items.len()];
            for (p, &(i, _)) in self.seq.iter().enumerate() {
                self.pos[i] = p;
            }
        }

        fn entry(&self, p: usize) -> Point2 {
            let (i, opt) = self.seq[p];
            self.items[i].entry(opt)
        }

        fn exit(&self, p: usize) -> Point2 {
            let (i, opt) = self.seq[p];
            self.items[i].exit(opt)
        }

        /// Where the tool is before position `p`.
        fn exit_before(&self, p: usize) -> Point2 {
            if p == 0 {
                self.start
            } else {
                self.exit(p - 1)
            }
        }

        /// Where the tool goes after position `p`, if anywhere.
        fn entry_after(&self, p: usize) -> Option<Point2> {
            (p + 1 < self.seq.len()).then(|| self.entry(p + 1))
        }

        /// Reverses segments `i..=j` when that shortens the travel and keeps inner items first.
        fn two_opt(&mut self) -> bool {
            let n = self.seq.len();
            let mut improved = false;
            for i in 0..n {
                let a = self.exit_before(i);
                let mut j = i;
                while j + 1 < n && j < i + WINDOW {
                    j += 1;
                    // The segment i..=j must not hold an item and one that has to come before it.
                    let (item, _) = self.seq[j];
                    let clash = self.before[item].iter().chain(&self.after[item]).any(|&o| {
                        let p = self.pos[o];
                        p >= i && p < j
                    });
                    if clash {
                        break;
                    }
                    let b = self.entry_after(j);
                    let old = dist(a, self.entry(i)) + b.map_or(0.0, |b| dist(self.exit(j), b));
                    let new = dist(a, self.exit(j)) + b.map_or(0.0, |b| dist(self.entry(i), b));
                    if new < old - EPS {
                        self.seq[i..=j].reverse();
                        for p in i..=j {
                            let (it, opt) = self.seq[p];
                            self.seq[p] = (it, self.items[it].reversed(opt));
                            self.pos[it] = p;
                        }
                        improved = true;
                    }
                }
            }
            improved
        }

        /// Moves runs of up to [`OR_LEN`] items (forwards or backwards) to where they shorten the travel.
        fn or_opt(&mut self) -> bool {
            let n = self.seq.len();
            let mut improved = false;
            for len in 1..=OR_LEN.min(n.saturating_sub(1)) {
                let mut i = 0;
                while i + len <= n {
                    if self.try_move(i, len) {
                        improved = true;
                    }
                    i += 1;
                }
            }
            improved
        }

        /// Tries every place within the window for the run `i..i+len`; makes the best move if it helps.
        fn try_move(&mut self, i: usize, len: usize) -> bool {
            let n = self.seq.len();
            let last = i + len - 1;
            let a = self.exit_before(i);
            let b = self.entry_after(last);
            let (first_in, last_out) = (self.entry(i), self.exit(last));
            // Reversed, the run is entered at its last item's exit and left at its first item's entry.
            let internal_clash = (i..=last).any(|p| {
                let (it, _) = self.seq[p];
                self.before[it]
                    .iter()
                    .any(|&o| self.pos[o] >= i && self.pos[o] <= last)
            });
            let gain = dist(a, first_in) + b.map_or(0.0, |b| dist(last_out, b))
                - b.map_or(0.0, |b| dist(a, b));
            // (gain, insert before position k in the tour without the run, reversed)
            let mut best: Option<(f64, usize, bool)> = None;
            let lo = i.saturating_sub(WINDOW);
            let hi = (last + 1 + WINDOW).min(n);
            for k in lo..=hi {
                // Insert between positions k-1 and k of the current tour, outside the run.
                if k >= i && k <= last + 1 {
                    continue;
                }
                let c = if k == 0 { self.start } else { self.exit(k - 1) };
                let e = (k < n).then(|| self.entry(k));
                if !self.move_keeps_order(i, last, k) {
                    continue;
                }
                for rev in [false, true] {
                    if rev && internal_clash {
                        continue;
                    }
                    let (sin, sout) = if rev {
                        (last_out, first_in)
                    } else {
                        (first_in, last_out)
                    };
                    let add = dist(c, sin) + e.map_or(0.0, |e| dist(sout, e))
                        - e.map_or(0.0, |e| dist(c, e));
                    let delta = add - gain;
                    if delta < -EPS && best.is_none_or(|b| delta < b.0) {
                        best = Some((delta, k, rev));
                    }
                }
            }
            let Some((_, k, rev)) = best else {
                return false;
            };
            let mut run: Vec<(usize, usize)> = self.seq.drain(i..=last).collect();
            if rev {
                run.reverse();
                for r in &mut run {
                    r.1 = self.items[r.0].reversed(r.1);
                }
            }
            let at = if k > last { k - len } else { k };
            self.seq.splice(at..at, run);
            self.reindex();
            true
        }

        /// Whether moving the run `i..=last` to just before position `k` keeps every inner item first.
        fn move_keeps_order(&self, i: usize, last: usize, k: usize) -> bool {
            (i..=last).all(|p| {
                let (it, _) = self.seq[p];
                if k < i {
                    // Items at k..i come after the run now: none of them may have to come before it.
                    self.before[it]
                        .iter()
                        .all(|&o| !(self.pos[o] >= k && self.pos[o] < i))
                } else {
                    // Items at last+1..k come before the run now: none of them may have to come after it.
                    self.after[it]
                        .iter()
                        .all(|&o| !(self.pos[o] > last && self.pos[o] < k))
                }
            })
        }

        /// Picks for every item the way in that is best between its neighbours.
        fn rechoose(&mut self) -> bool {
            let mut improved = false;
            for p in 0..self.seq.len() {
                let a = self.exit_before(p);
                let b = self.entry_after(p);
                let (it, cur) = self.seq[p];
                let item = &self.items[it];
                let cost = |opt: usize| {
                    dist(a, item.entry(opt)) + b.map_or(0.0, |b| dist(item.exit(opt), b))
                };
                let mut best = (cost(cur), cur);
                for opt in 0..item.options() {
                    let c = cost(opt);
                    if c < best.0 - EPS {
                        best = (c, opt);
                    }
                }
                if best.1 != cur {
                    self.seq[p].1 = best.1;
                    improved = true;
                }
            }
            improved
        }
    }
}

/// One stroke of a path entered at way in `opt`, with its passes and overcut.
fn expand(path: &Path, item: &Item, opt: usize, settings: &KindPlan) -> Stroke {
    let passes = settings.passes.max(1);
    let mut points;
    if item.closed {
        let n = item.pts.len();
        let ring: Vec<Point2> = (0..n).map(|k| item.pts[(opt + k) % n]).collect();
        points = ring.clone();
        points.push(ring[0]);
        for _ in 1..passes {
            points.extend_from_slice(&ring[1..]);
            points.push(ring[0]);
        }
        if settings.overcut_mm > 0.0 {
            points.extend(walk(&ring, settings.overcut_mm));
        }
    } else {
        let line: Vec<Point2> = if opt == 0 {
            item.pts.clone()
        } else {
            item.pts.iter().rev().copied().collect()
        };
        points = line.clone();
        for i in 1..passes {
            if i % 2 == 1 {
                points.extend(line.iter().rev().skip(1));
            } else {
                points.extend(line.iter().skip(1));
            }
        }
    }
    Stroke {
        points,
        piece: path.piece.clone(),
    }
}

/// Points along a closed ring from its first point for `len` mm (not including the start point).
fn walk(ring: &[Point2], len: f64) -> Vec<Point2> {
    let mut out = Vec::new();
    let mut left = len;
    let n = ring.len();
    for i in 0..n {
        let a = ring[i];
        let b = ring[(i + 1) % n];
        let d = dist(a, b);
        if d >= left {
            let t = if d > 0.0 { left / d } else { 0.0 };
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            return out;
        }
        out.push(b);
        left -= d;
    }
    out
}

/// The length of the ring a closed stroke follows (its points are the ring, its first point again, then repeats
/// and the overcut along the same ring), or `None` for an open stroke.
fn ring_length(points: &[Point2]) -> Option<usize> {
    let n = points.len();
    (3..n).find(|&k| points[k] == points[0] && (0..n - 1).all(|q| points[q] == points[q % k]))
}

fn polyline_length(points: &[Point2]) -> f64 {
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

fn dist(a: Point2, b: Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::{MaterialInfo, MeshInfo, SheetInfo};

    fn pattern(paths: Vec<Path>) -> Pattern {
        Pattern {
            schema: crate::pattern::SCHEMA.into(),
            units: "mm".into(),
            mesh: MeshInfo {
                file: "test".into(),
                vertices: 0,
                faces: 0,
                scale: 1.0,
                offset: 0.0,
                simplified_from: None,
                deviation: None,
            },
            sheet: SheetInfo {
                name: "custom".into(),
                width: 200.0,
                height: 200.0,
                margin: 5.0,
            },
            material: MaterialInfo {
                name: "paper".into(),
                thickness: 0.2,
            },
            pages: 1,
            pieces: vec![],
            paths,
            warnings: vec![],
        }
    }

    fn square(kind: PathKind, piece: &str, x: f64, y: f64, s: f64) -> Path {
        Path {
            page: 0,
            kind,
            piece: Some(piece.into()),
            closed: true,
            points: vec![[x, y], [x + s, y], [x + s, y + s], [x, y + s]],
        }
    }

    fn line(kind: PathKind, piece: &str, a: Point2, b: Point2) -> Path {
        Path {
            page: 0,
            kind,
            piece: Some(piece.into()),
            closed: false,
            points: vec![a, b],
        }
    }

    #[test]
    fn snapped_puts_closed_cuts_on_the_grid_apart_and_keeps_passes_and_overcut_on_them() {
        // Two pieces 0.02 mm apart, cut twice with an overcut, and a score: on a 0.05 mm grid the facing edges
        // would fall on one line.
        let paths = vec![
            square(PathKind::Cut, "A", 10.0, 10.0, 20.0),
            square(PathKind::Cut, "B", 30.02, 10.0, 20.0),
            line(PathKind::Score, "A", [10.01, 20.01], [29.99, 20.01]),
        ];
        let options = PlanOptions {
            cut: KindPlan {
                passes: 2,
                overcut_mm: 0.5,
            },
            ..PlanOptions::default()
        };
        let plan = Plan::build(&pattern(paths), 0, &options);
        let (on, faults) = plan.snapped(0.05);
        assert_eq!(faults, 0);
        let steps = |p: Point2| [p[0] / 0.05, p[1] / 0.05];
        let mut rings = Vec::new();
        for (kind, stroke) in on.strokes() {
            for p in &stroke.points {
                let s = steps(*p);
                assert!((s[0] - s[0].round()).abs() < 1e-9 && (s[1] - s[1].round()).abs() < 1e-9);
            }
            if kind == PathKind::Cut {
                // Ring, start again, ring again, start again, then 0.5 mm of overcut along the first edge.
                let k = ring_length(&stroke.points).expect("a closed cut stays closed");
                assert_eq!(k, 4);
                assert_eq!(stroke.points.len(), 2 * k + 2);
                let last = *stroke.points.last().unwrap();
                assert!(dist(last, stroke.points[1]) < dist(stroke.points[0], stroke.points[1]));
                rings.push(
                    stroke.points[..k]
                        .iter()
                        .map(|p| [steps(*p)[0].round() as i64, steps(*p)[1].round() as i64])
                        .collect::<Vec<_>>(),
                );
            }
        }
        assert_eq!(rings.len(), 2);
        assert_eq!(crate::snap::grid_faults(&rings), 0);
        // Naively rounded, the two squares touch.
        let naive: Vec<Vec<crate::snap::GridPoint>> = plan
            .strokes()
            .filter(|(kind, _)| *kind == PathKind::Cut)
            .map(|(_, s)| {
                s.points[..4]
                    .iter()
                    .map(|p| [steps(*p)[0].round() as i64, steps(*p)[1].round() as i64])
                    .collect()
            })
            .collect();
        assert!(crate::snap::grid_faults(&naive) > 0);
    }

    fn no_overcut() -> PlanOptions {
        PlanOptions {
            cut: KindPlan {
                passes: 1,
                overcut_mm: 0.0,
            },
            ..PlanOptions::default()
        }
    }

    #[test]
    fn travel_of_three_squares_is_the_shortest_tour() {
        // Squares listed far, near, middle; each starts at its top-left corner.
        let p = pattern(vec![
            square(PathKind::Cut, "C", 90.0, 10.0, 10.0),
            square(PathKind::Cut, "A", 10.0, 10.0, 10.0),
            square(PathKind::Cut, "B", 50.0, 10.0, 10.0),
        ]);
        let planned = Plan::build(&p, 0, &no_overcut());
        // Origin → A's corner (20,10) → B's (50,10) → C's (90,10) → back to the origin: entering A at its
        // top-right corner costs 8.2 mm more than at (10,10) but saves 10 mm on the way to B.
        let expect = 500f64.sqrt() + 30.0 + 40.0 + 8200f64.sqrt();
        assert!(
            (planned.travel_mm() - expect).abs() < 1e-9,
            "{}",
            planned.travel_mm()
        );
        let pieces: Vec<_> = planned
            .strokes()
            .map(|(_, s)| s.piece.clone().unwrap())
            .collect();
        assert_eq!(pieces, ["A", "B", "C"]);

        let kept = Plan::build(
            &p,
            0,
            &PlanOptions {
                optimize: false,
                ..no_overcut()
            },
        );
        let expect = 8200f64.sqrt() + 80.0 + 40.0 + 2600f64.sqrt();
        assert!(
            (kept.travel_mm() - expect).abs() < 1e-9,
            "{}",
            kept.travel_mm()
        );
    }

    #[test]
    fn closed_paths_start_at_the_nearest_vertex() {
        // The square's first point is far from the origin; its corner (10,10) is the nearest.
        let mut sq = square(PathKind::Cut, "A", 10.0, 10.0, 30.0);
        sq.points.rotate_left(2); // now starts at (40,40)
        let plan = Plan::build(&pattern(vec![sq]), 0, &no_overcut());
        let s = &plan.passes[0].strokes[0];
        assert_eq!(s.points.first(), Some(&[10.0, 10.0]));
        assert_eq!(s.points.last(), Some(&[10.0, 10.0]));
        assert_eq!(s.points.len(), 5);
        assert!((plan.down_length_mm()[2] - 120.0).abs() < 1e-9);
    }

    #[test]
    fn open_paths_run_from_their_nearer_end() {
        let plan = Plan::build(
            &pattern(vec![line(PathKind::Score, "A", [100.0, 100.0], [5.0, 0.0])]),
            0,
            &PlanOptions::default(),
        );
        assert_eq!(
            plan.passes[0].strokes[0].points,
            vec![[5.0, 0.0], [100.0, 100.0]]
        );
    }

    #[test]
    fn holes_are_cut_before_the_outline_around_them() {
        // The outline's corner is nearest the origin, so travel alone would cut it first.
        let outline = square(PathKind::Cut, "A", 10.0, 10.0, 100.0);
        let hole = square(PathKind::Cut, "A", 80.0, 80.0, 10.0);
        let other_piece = square(PathKind::Cut, "B", 130.0, 10.0, 20.0);
        let p = pattern(vec![outline, other_piece, hole]);
        for optimize in [true, false] {
            let plan = Plan::build(
                &p,
                0,
                &PlanOptions {
                    optimize,
                    ..PlanOptions::default()
                },
            );
            let order: Vec<_> = plan.passes[0]
                .strokes
                .iter()
                .map(|s| (s.piece.clone().unwrap(), s.points[0]))
                .collect();
            let hole_at = order
                .iter()
                .position(|(_, p)| p[0] >= 80.0 && p[0] <= 90.0 && p[1] >= 80.0)
                .unwrap();
            let outline_at = order
                .iter()
                .position(|(pc, p)| pc == "A" && (p[0] < 80.0 || p[1] < 80.0))
                .unwrap();
            assert!(hole_at < outline_at, "optimize={optimize}: {order:?}");
        }
    }

    #[test]
    fn a_slit_into_a_piece_is_cut_before_its_outline() {
        // The slit runs from the outline's far edge into the piece; travel alone would cut the outline first.
        let outline = square(PathKind::Cut, "A", 10.0, 10.0, 100.0);
        let slit = line(PathKind::Cut, "A", [110.0, 60.0], [80.0, 60.0]);
        let p = pattern(vec![outline, slit]);
        for optimize in [true, false] {
            let plan = Plan::build(
                &p,
                0,
                &PlanOptions {
                    optimize,
                    ..PlanOptions::default()
                },
            );
            let strokes = &plan.passes[0].strokes;
            assert_eq!(strokes.len(), 2);
            assert!(
                strokes[0].points.iter().all(|q| q[1] == 60.0),
                "optimize={optimize}: the slit first, got {:?}",
                strokes[0].points
            );
        }
    }

    #[test]
    fn a_square_of_another_piece_is_not_a_hole() {
        // Piece B's square sits inside A's outline box but belongs to B: no constraint, so the nearest goes first.
        let paths = vec![
            square(PathKind::Cut, "A", 0.0, 0.0, 100.0),
            square(PathKind::Cut, "B", 80.0, 80.0, 10.0),
        ];
        let items: Vec<Item> = paths.iter().map(|p| Item::new(p, 1)).collect();
        let refs: Vec<&Path> = paths.iter().collect();
        assert_eq!(
            containment(&items, &refs),
            vec![Vec::<usize>::new(), vec![]]
        );
        let mut same = paths.clone();
        same[1].piece = Some("A".into());
        let refs: Vec<&Path> = same.iter().collect();
        assert_eq!(containment(&items, &refs), vec![vec![1], vec![]]);
    }

    #[test]
    fn scores_and_draws_come_before_cuts() {
        let p = pattern(vec![
            square(PathKind::Cut, "A", 10.0, 10.0, 50.0),
            line(PathKind::Score, "A", [35.0, 10.0], [35.0, 60.0]),
            line(PathKind::Draw, "A", [20.0, 20.0], [25.0, 20.0]),
        ]);
        let plan = Plan::build(&p, 0, &PlanOptions::default());
        let kinds: Vec<_> = plan.passes.iter().map(|p| p.kind).collect();
        assert_eq!(kinds, [PathKind::Draw, PathKind::Score, PathKind::Cut]);
        // The score pass starts from where the draw ended, so it enters the score line at its top end.
        assert_eq!(plan.passes[1].strokes[0].points[0], [35.0, 10.0]);
    }

    #[test]
    fn overcut_runs_half_a_millimetre_past_the_start() {
        let p = pattern(vec![square(PathKind::Cut, "A", 10.0, 10.0, 20.0)]);
        let plan = Plan::build(&p, 0, &PlanOptions::default());
        let s = &plan.passes[0].strokes[0];
        assert!((plan.down_length_mm()[2] - 80.5).abs() < 1e-9);
        assert_eq!(s.points.first(), Some(&[10.0, 10.0]));
        assert_eq!(s.points.last(), Some(&[10.5, 10.0]));
    }

    #[test]
    fn passes_repeat_a_closed_path_without_lifting() {
        let p = pattern(vec![square(PathKind::Cut, "A", 10.0, 10.0, 20.0)]);
        let opts = PlanOptions {
            cut: KindPlan {
                passes: 3,
                overcut_mm: 1.0,
            },
            ..PlanOptions::default()
        };
        let plan = Plan::build(&p, 0, &opts);
        assert_eq!(plan.stroke_count(), 1);
        assert!((plan.down_length_mm()[2] - (3.0 * 80.0 + 1.0)).abs() < 1e-9);
        // Open paths go back and forth: two passes end where they began.
        let p = pattern(vec![line(PathKind::Score, "A", [0.0, 10.0], [40.0, 10.0])]);
        let opts = PlanOptions {
            score: KindPlan {
                passes: 2,
                overcut_mm: 0.0,
            },
            ..PlanOptions::default()
        };
        let plan = Plan::build(&p, 0, &opts);
        assert_eq!(
            plan.passes[0].strokes[0].points,
            vec![[0.0, 10.0], [40.0, 10.0], [0.0, 10.0]]
        );
    }

    #[test]
    fn time_estimate_adds_cutting_travel_and_lifts() {
        let p = pattern(vec![square(PathKind::Cut, "A", 30.0, 40.0, 10.0)]);
        let plan = Plan::build(&p, 0, &no_overcut());
        let speeds = Speeds {
            down_mm_s: [1.0, 1.0, 10.0],
            travel_mm_s: 50.0,
            lift_s: 0.5,
        };
        // 40 mm at 10 mm/s, 2 × 50 mm of travel at 50 mm/s, one lift.
        assert!((plan.estimate_s(&speeds) - (4.0 + 2.0 + 0.5)).abs() < 1e-9);
    }

    /// A scattered layout: `n` short score lines at pseudo-random places, listed in random order.
    fn scattered(n: usize) -> Pattern {
        let mut seed: u64 = 12345;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let paths = (0..n)
            .map(|_| {
                let (x, y) = (next() * 180.0, next() * 180.0);
                let (dx, dy) = (next() * 10.0, next() * 10.0);
                line(PathKind::Score, "A", [x, y], [x + dx, y + dy])
            })
            .collect();
        pattern(paths)
    }

    #[test]
    fn local_search_beats_nearest_neighbour_and_pattern_order() {
        let p = scattered(150);
        let paths: Vec<&Path> = p.paths.iter().collect();
        let items: Vec<Item> = paths.iter().map(|p| Item::new(p, 1)).collect();
        let none = vec![Vec::new(); items.len()];
        let nn = order::travel(
            &items,
            &order::nearest_neighbour(&items, &none, [0.0, 0.0]),
            [0.0, 0.0],
        );
        let best = order::travel(
            &items,
            &order::optimise(&items, &none, [0.0, 0.0]),
            [0.0, 0.0],
        );
        let kept = order::travel(&items, &order::pattern_order(&items, &none), [0.0, 0.0]);
        assert!(
            best < nn * 0.97,
            "optimised {best:.1} mm vs nearest neighbour {nn:.1} mm"
        );
        assert!(
            best < kept * 0.2,
            "optimised {best:.1} mm vs pattern order {kept:.1} mm"
        );
        // Every path is cut exactly once.
        let plan = Plan::build(&p, 0, &PlanOptions::default());
        assert_eq!(plan.stroke_count(), 150);
        assert!((plan.down_length_mm()[1] - p.length_of(PathKind::Score)).abs() < 1e-6);
    }

    #[test]
    fn plans_are_deterministic() {
        let p = scattered(80);
        assert_eq!(
            Plan::build(&p, 0, &PlanOptions::default()),
            Plan::build(&p, 0, &PlanOptions::default())
        );
    }
}
