//! From flat islands to cuttable shapes: the outline with its glue tabs, holes, fold scores and the pattern's
//! face and edge records, in an island's own page frame (y down, before placement on a sheet).

use crate::fast_hash::FastMap;
use crate::geom::{signed_area2, Aabb, Rigid};
use crate::joinery::{self, Fit, Role, TileSet};
use crate::mesh::Mesh;
use crate::pattern::{Edge, EdgeKind, Warning};
use crate::tabs::{corner_taper, fit_tab, Obstacles, TabFit};
use crate::unfold::{EdgeClass, FlatIsland, HalfEdge, Unfolding};
use glam::DVec2;

/// Folds flatter than this are not scored, degrees.
pub const SCORE_MIN_ANGLE_DEG: f64 = 1.0;

/// A piece before placement: everything in its own page frame, mm, y down.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// Piece id (`A`, `B`, ...).
    pub id: String,
    /// The outer cut outline.
    pub outline: Vec<DVec2>,
    /// Holes cut inside it.
    pub holes: Vec<Vec<DVec2>>,
    /// Slits: open cut polylines inside the piece (zipped notches, see [`crate::notch`]).
    pub slits: Vec<Vec<DVec2>>,
    /// Score polylines (folds, tab fold lines).
    pub scores: Vec<Vec<DVec2>>,
    /// Draw polylines (labels).
    pub draws: Vec<Vec<DVec2>>,
    /// The mesh faces: source, model corners and page corners.
    pub faces: Vec<(usize, Vec<[f64; 3]>, Vec<DVec2>)>,
    /// The pattern's edge records.
    pub edges: Vec<Edge>,
    /// Ids of the pieces it shares seams with, with the shared length (mm).
    pub neighbours: Vec<(usize, f64)>,
    /// Glue tabs placed, with the seam label they carry.
    pub tabs: Vec<TabMark>,
    /// Seams with tiled joints: the face along the edge, the edge's ends and the seam label (printed in the face).
    pub edge_labels: Vec<(Vec<DVec2>, DVec2, DVec2, String)>,
}

impl Shape {
    /// Moves every point of the shape.
    pub fn transform(&mut self, t: &Rigid) {
        let f = |p: &mut DVec2| *p = t.apply(*p);
        self.outline.iter_mut().for_each(f);
        self.holes.iter_mut().flatten().for_each(f);
        self.slits.iter_mut().flatten().for_each(f);
        self.scores.iter_mut().flatten().for_each(f);
        self.draws.iter_mut().flatten().for_each(f);
        self.faces
            .iter_mut()
            .flat_map(|x| x.2.iter_mut())
            .for_each(f);
        self.tabs
            .iter_mut()
            .flat_map(|x| x.polygon.iter_mut())
            .for_each(f);
        for (face, a, b, _) in &mut self.edge_labels {
            face.iter_mut().for_each(f);
            f(a);
            f(b);
        }
    }

    /// Adds the labels (seam numbers on the tabs, the piece's name on its largest face) as draw paths, upright
    /// on the page: call it once the shape is placed.
    pub fn add_labels(&mut self) {
        self.draws = labels(self);
    }

    /// The outline's area, mm².
    pub fn area(&self) -> f64 {
        signed_area2(&self.outline).abs() * 0.5
    }

    /// The outline's bounding box.
    pub fn bounds(&self) -> Aabb {
        Aabb::of(self.outline.iter().copied())
    }
}

/// A glue tab on a shape.
#[derive(Debug, Clone, PartialEq)]
pub struct TabMark {
    /// The tab's polygon: the base run, then the top backwards.
    pub polygon: Vec<DVec2>,
    /// How many points of the polygon are the base run.
    pub base_len: usize,
    /// The seam label it carries.
    pub label: String,
}

/// The least width of a slit in an outline: where two tabs touch along their tapers (at a right-angled corner
/// both tapers lie on one line), the outline goes out to the corner and straight back. Kept exactly collinear,
/// the pattern's 0.1 µm rounding can make such a slit cross itself; opened this much it cannot, and no cutter
/// sees the difference.
pub const SLIT_GAP_MM: f64 = 0.002;

/// Opens every slit of a closed outline (a corner where the outline turns straight back) to [`SLIT_GAP_MM`]:
/// the shorter arm's far end moves across, to the side where the outline goes on from it.
fn open_slits(ring: &mut [DVec2]) {
    let n = ring.len();
    if n < 4 {
        return;
    }
    for i in 0..n {
        let at = |k: isize| (i as isize + k).rem_euclid(n as isize) as usize;
        let (a, b, c) = (ring[at(-1)], ring[i], ring[at(1)]);
        if (b - a).dot(c - b) >= 0.0 {
            continue;
        }
        // The shorter arm's end moves; the longer arm is the line it keeps clear of.
        let (from, moving, next, k) = if c.distance(b) <= a.distance(b) {
            (a, c, ring[at(2)], at(1))
        } else {
            (c, a, ring[at(-2)], at(-1))
        };
        let normal = (b - from).normalize_or_zero().perp();
        if normal == DVec2::ZERO || moving.distance(b) <= SLIT_GAP_MM {
            continue;
        }
        let off = (moving - from).dot(normal);
        if off.abs() >= SLIT_GAP_MM {
            continue;
        }
        let beyond = (next - from).dot(normal);
        let side = if beyond != 0.0 {
            beyond.signum()
        } else if off != 0.0 {
            off.signum()
        } else {
            1.0
        };
        ring[k] = moving + normal * (side * SLIT_GAP_MM - off);
    }
}

/// Edges of an outline shorter than this (mm) are dropped before it is cleaned up: the unfolded copies of one
/// vertex that a fan of faces brings round can land a micrometre apart, and such an edge, pointing anywhere,
/// makes its neighbours cross.
const MICRO_EDGE_MM: f64 = 2e-3;

/// Drops every point within `tolerance` of the point kept before it (and the last if it is that near the
/// first), keeping at least three.
fn drop_short_edges(ring: &mut Vec<DVec2>, tolerance: f64) {
    if ring.len() <= 3 {
        return;
    }
    let mut out: Vec<DVec2> = Vec::with_capacity(ring.len());
    for &p in ring.iter() {
        if out.last().is_none_or(|q| q.distance(p) > tolerance) {
            out.push(p);
        }
    }
    while out.len() > 3 && out[0].distance(out[out.len() - 1]) <= tolerance {
        out.pop();
    }
    if out.len() >= 3 {
        *ring = out;
    }
}

/// How far back from a point where an outline touches itself the cut trims each side of a corner (mm, at most;
/// never more than 40 % of either side): fifteen times the pattern's rounding, so the parted outline stays parted
/// as written, and less than the 2 µm by which a face may stand outside its outline ([`crate::validate`]), so
/// every face stays whole.
pub const TOUCH_TRIM_MM: f64 = 1.5e-3;

/// Points of one outline nearer each other (or a point nearer an edge) than this (mm) touch.
const TOUCH_MM: f64 = 1e-3;

/// How far a point that touches an edge of its own outline is pushed off it (mm, at most; never more than 40 %
/// of either of its sides): as far as [`TOUCH_TRIM_MM`], for the same reasons.
const TOUCH_PUSH_MM: f64 = TOUCH_TRIM_MM;

/// Parts an outline that touches itself, so the cutter never passes one point twice and no piece hangs by a
/// point. The paper is on the left of the ring.
/// - Where it passes the same point (within [`TOUCH_MM`]) more than once, as where two fans of faces round one
///   vertex meet only there, every visit but the one with the widest paper corner has its corner trimmed back
///   by [`TOUCH_TRIM_MM`]: a trimmed corner is narrower than a half turn, so the trim only takes paper away, a
///   sliver at a corner that no fold notices.
/// - Where a point touches one of its outline's other edges, it is pushed off it by [`TOUCH_PUSH_MM`].
fn part_touches(ring: &mut Vec<DVec2>) {
    let n = ring.len();
    if n < 4 {
        return;
    }
    let same = |a: DVec2, b: DVec2| a.distance(b) <= TOUCH_MM;
    // Points in cells of a micrometre; a point's visit group is the first earlier point within TOUCH_MM.
    let cell = |p: DVec2| ((p.x * 1e3).floor() as i64, (p.y * 1e3).floor() as i64);
    let mut cells: FastMap<(i64, i64), Vec<usize>> = FastMap::default();
    let mut visits: FastMap<usize, Vec<usize>> = FastMap::default();
    for (i, p) in ring.iter().enumerate() {
        // A repeated point right after itself is one visit.
        if same(*p, ring[(i + n - 1) % n]) {
            continue;
        }
        let (cx, cy) = cell(*p);
        let first = (cx - 1..=cx + 1)
            .flat_map(|x| (cy - 1..=cy + 1).map(move |y| (x, y)))
            .filter_map(|c| cells.get(&c))
            .flatten()
            .copied()
            .filter(|&j| same(ring[j], *p))
            .min();
        cells.entry((cx, cy)).or_default().push(i);
        visits.entry(first.unwrap_or(i)).or_default().push(i);
    }
    // The paper corner at point i: the turn from the outgoing to the incoming side, counter-clockwise, (0, 2π].
    let corner = |i: usize| {
        let b = ring[i];
        let prev = (1..n)
            .map(|s| ring[(i + n - s) % n])
            .find(|q| !same(*q, b))
            .unwrap_or(b);
        let next = (1..n)
            .map(|s| ring[(i + s) % n])
            .find(|q| !same(*q, b))
            .unwrap_or(b);
        let (u_in, u_out) = (prev - b, next - b);
        let a = u_out.perp_dot(u_in).atan2(u_out.dot(u_in));
        let a = if a <= 0.0 {
            a + std::f64::consts::TAU
        } else {
            a
        };
        (a, prev, next)
    };
    let mut trims: Vec<(usize, DVec2, DVec2)> = Vec::new();
    for at in visits.values().filter(|v| v.len() > 1) {
        let widest = at
            .iter()
            .copied()
            .max_by(|&a, &b| corner(a).0.total_cmp(&corner(b).0).then(b.cmp(&a)));
        for &i in at {
            let (angle, prev, next) = corner(i);
            if Some(i) == widest || angle >= std::f64::consts::PI {
                continue;
            }
            let b = ring[i];
            let d = TOUCH_TRIM_MM
                .min(0.4 * b.distance(prev))
                .min(0.4 * b.distance(next));
            if d <= 0.0 {
                continue;
            }
            let along = |q: DVec2| b + (q - b).normalize_or_zero() * d;
            trims.push((i, along(prev), along(next)));
        }
    }
    // A point that touches an edge of the ring elsewhere (not its own two) is pushed off it.
    let length = |i: usize| ring[i].distance(ring[(i + 1) % n]);
    let mut lengths: Vec<f64> = (0..n).map(length).collect();
    lengths.sort_unstable_by(f64::total_cmp);
    let size = lengths[n / 2].max(0.05);
    let grid_cell = |p: DVec2| ((p.x / size).floor() as i64, (p.y / size).floor() as i64);
    let mut segments: FastMap<(i64, i64), Vec<usize>> = FastMap::default();
    for i in 0..n {
        // Indexed by its box grown by the touch distance, so a point just across a cell's border finds it.
        let (p, q) = (ring[i], ring[(i + 1) % n]);
        let grow = DVec2::splat(TOUCH_MM);
        let (a, b) = (grid_cell(p.min(q) - grow), grid_cell(p.max(q) + grow));
        for x in a.0.min(b.0)..=a.0.max(b.0) {
            for y in a.1.min(b.1)..=a.1.max(b.1) {
                segments.entry((x, y)).or_default().push(i);
            }
        }
    }
    let trimmed: std::collections::BTreeSet<usize> = trims.iter().map(|t| t.0).collect();
    for i in 0..n {
        if trimmed.contains(&i) {
            continue;
        }
        let p = ring[i];
        let touches = segments.get(&grid_cell(p)).is_some_and(|near| {
            near.iter().any(|&e| {
                let (a, b) = (ring[e], ring[(e + 1) % n]);
                e != i
                    && (e + 1) % n != i
                    && !same(a, p)
                    && !same(b, p)
                    && crate::notch::dist_to_segment(p, a, b) <= TOUCH_MM
            })
        });
        if !touches {
            continue;
        }
        // Pushed into its own paper along the middle of its corner: that only takes paper away, and the edge
        // it touched has its paper on the other side.
        let (angle, prev, next) = corner(i);
        // A corner wider than a half turn touches the edge from the edge's own paper side (a neck of paper):
        // it is pushed out of its paper instead, which widens the neck.
        let out_dir = (next - p).normalize_or_zero();
        let mut half = DVec2::from_angle(angle * 0.5).rotate(out_dir);
        if angle > std::f64::consts::PI {
            half = -half;
        }
        let d = TOUCH_PUSH_MM
            .min(0.4 * p.distance(prev))
            .min(0.4 * p.distance(next));
        if d > 0.0 && half != DVec2::ZERO {
            let q = p + half * d;
            trims.push((i, q, q));
        }
    }
    if trims.is_empty() {
        return;
    }
    trims.sort_unstable_by_key(|t| t.0);
    let mut out = Vec::with_capacity(n + trims.len());
    let mut t = trims.iter().peekable();
    for (i, p) in ring.iter().enumerate() {
        match t.peek() {
            Some(&&(k, a, b)) if k == i => {
                out.push(a);
                if b != a {
                    out.push(b);
                }
                t.next();
            }
            _ => out.push(*p),
        }
    }
    *ring = out;
}

/// A hole that encloses no paper (at most a hairline wide on average: an edge cut inside a piece whose two
/// sides lie together, walked out and back) is not a hole but slits: its edges, each cut once, as open paths.
pub(crate) fn hole_as_slits(ring: &[DVec2]) -> Option<Vec<Vec<DVec2>>> {
    let n = ring.len();
    let perimeter: f64 = (0..n).map(|i| ring[i].distance(ring[(i + 1) % n])).sum();
    if n >= 3 && signed_area2(ring).abs() > crate::notch::HAIRLINE_MM * perimeter {
        return None;
    }
    let key = |p: DVec2| ((p.x * 1e4).round() as i64, (p.y * 1e4).round() as i64);
    let mut cut: std::collections::HashSet<((i64, i64), (i64, i64))> = Default::default();
    let mut slits: Vec<Vec<DVec2>> = Vec::new();
    let mut open = false;
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        let (ka, kb) = (key(a), key(b));
        if ka == kb || !cut.insert((ka.min(kb), ka.max(kb))) {
            open = false;
            continue;
        }
        match slits.last_mut() {
            Some(s) if open => s.push(b),
            _ => slits.push(vec![a, b]),
        }
        open = true;
    }
    Some(slits)
}

/// Piece names: A, B, ..., Z, AA, AB, ...
pub fn piece_name(mut i: usize) -> String {
    let mut s = Vec::new();
    loop {
        s.push(b'A' + (i % 26) as u8);
        if i < 26 {
            break;
        }
        i = i / 26 - 1;
    }
    s.reverse();
    String::from_utf8(s).unwrap_or_default()
}

/// Options for shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeOptions {
    /// Glue tab height, mm (0 = no tabs).
    pub tab_height: f64,
    /// The joint of every seam by rule: `glue_tab`, `plain`, `auto`, or a joint kind of `tiles`.
    pub joint: String,
    /// Per-edge choices (sorted vertex pairs) that override `joint`.
    pub joint_edges: Vec<([u32; 2], String)>,
    /// The tiles and joint kinds.
    pub tiles: Option<TileSet>,
    /// Folds sharper than this (degrees from flat) get a warning: the material may crack.
    pub max_fold_deg: f64,
    /// Extra bend scores across faces, for smooth curves.
    pub bend: BendScores,
    /// Feature sizes.
    pub fit: Fit,
}

impl Default for ShapeOptions {
    fn default() -> Self {
        ShapeOptions {
            tab_height: 6.0,
            joint: "glue_tab".into(),
            joint_edges: Vec::new(),
            tiles: None,
            max_fold_deg: 180.0,
            bend: BendScores::default(),
            fit: Fit {
                pitch: 0.0,
                interference: 0.15,
                slot_width: 0.8,
                every: 1,
            },
        }
    }
}

/// Extra score lines across faces so the paper bends smoothly instead of in facets.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BendScores {
    /// Lines across each chosen face (0 = none).
    pub per_face: usize,
    /// The groups whose faces get them (empty = every face).
    pub groups: Vec<String>,
    /// The direction the lines run in the model; `None` = the direction of least curvature (found from the
    /// folds of the chosen faces).
    pub axis: Option<glam::DVec3>,
}

/// The direction of least curvature of some faces: the principal direction of their fold edges, weighted by how
/// much each folds (a surface bends along lines parallel to its folds).
fn least_curvature(
    mesh: &Mesh,
    unfolding: &Unfolding,
    chosen: &dyn Fn(usize) -> bool,
) -> Option<glam::DVec3> {
    let mut m = [[0.0f64; 3]; 3];
    for e in &unfolding.edges {
        if e.class == EdgeClass::Border || !e.sides.iter().all(|s| chosen(s.0 as usize)) {
            continue;
        }
        let d = mesh.positions[e.key[1] as usize] - mesh.positions[e.key[0] as usize];
        let w = e.angle.abs();
        let d = d.to_array();
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += w * d[i] * d[j];
            }
        }
    }
    // Power iteration for the largest eigenvector.
    let mut v = glam::DVec3::new(0.577, 0.577, 0.578);
    for _ in 0..50 {
        let a = v.to_array();
        let next = glam::DVec3::new(
            m[0][0] * a[0] + m[0][1] * a[1] + m[0][2] * a[2],
            m[1][0] * a[0] + m[1][1] * a[1] + m[1][2] * a[2],
            m[2][0] * a[0] + m[2][1] * a[1] + m[2][2] * a[2],
        );
        if next.length() < 1e-12 {
            return None;
        }
        v = next.normalize();
    }
    Some(v)
}

/// Score lines across one face (corners in the island frame, counter-clockwise) running along `axis`.
fn bend_lines(
    mesh: &Mesh,
    face: usize,
    corners: &[DVec2],
    axis: glam::DVec3,
    count: usize,
) -> Vec<Vec<DVec2>> {
    let pts: Vec<glam::DVec3> = mesh.corners(face).collect();
    let n = mesh.normal(face);
    let along = axis - n * n.dot(axis);
    if along.length() < 0.2 || pts.len() < 3 {
        return Vec::new();
    }
    // The face's own frame maps to the island frame by a rotation: e1 → d1, n × e1 → perp(d1).
    let e1 = (pts[1] - pts[0]).normalize_or_zero();
    let e2 = n.cross(e1);
    let d1 = (corners[1] - corners[0]).normalize_or_zero();
    let d2 = d1.perp();
    let u = (d1 * along.dot(e1) + d2 * along.dot(e2)).normalize_or_zero();
    let w = u.perp();
    let (lo, hi) = corners
        .iter()
        .map(|c| c.dot(w))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| {
            (a.0.min(x), a.1.max(x))
        });
    let mut out = Vec::new();
    for k in 0..count {
        let c = lo + (hi - lo) * (k as f64 + 0.5) / count as f64;
        // Where the line w = c crosses the (convex) face.
        let mut hits = Vec::new();
        for i in 0..corners.len() {
            let (a, b) = (corners[i], corners[(i + 1) % corners.len()]);
            let (fa, fb) = (a.dot(w) - c, b.dot(w) - c);
            if (fa < 0.0) != (fb < 0.0) {
                hits.push(a + (b - a) * (fa / (fa - fb)));
            }
        }
        if let [p, q] = hits[..] {
            if p.distance(q) > 0.5 {
                out.push(vec![p, q]);
            }
        }
    }
    out
}

/// Consecutive seam edges along a boundary join one tab run (and one seam label) while they turn less than this.
const RUN_TURN_DEG: f64 = 20.0;

/// The boundaries of all islands: where each boundary half-edge is, what is across it.
struct Boundaries<'a> {
    unfolding: &'a Unfolding,
    mesh: &'a Mesh,
    edge_of: FastMap<(u32, u32), usize>,
    /// Island, loop and index of every boundary half-edge.
    pos: FastMap<(u32, u32), (usize, usize, usize)>,
    /// The joint of every edge (meaningful on seams).
    joint: Vec<String>,
    /// Per seam label, the cells (along the 3D edge) whose features are left out for lack of room.
    skip: FastMap<usize, std::collections::BTreeSet<usize>>,
    /// Boundary half-edges inside a zipped notch (see [`crate::notch`]): no joinery, no outline of their own;
    /// with whether the zipped outline still visits the half-edge's start (a notch's first corner).
    zipped: FastMap<(u32, u32), bool>,
    /// Per island, the slits of its zipped notches (open cut paths, island frame).
    slits: Vec<Vec<Vec<DVec2>>>,
}

impl<'a> Boundaries<'a> {
    fn new(mesh: &'a Mesh, unfolding: &'a Unfolding) -> Self {
        let mut edge_of = FastMap::default();
        for (i, e) in unfolding.edges.iter().enumerate() {
            for s in &e.sides {
                edge_of.insert(*s, i);
            }
        }
        let mut pos = FastMap::default();
        for (ii, isl) in unfolding.islands.iter().enumerate() {
            for (l, lp) in isl.loops.iter().enumerate() {
                for (k, h) in lp.iter().enumerate() {
                    pos.insert((h.face, h.corner), (ii, l, k));
                }
            }
        }
        let joint = vec!["glue_tab".to_string(); unfolding.edges.len()];
        // Narrow notches zipped shut: their edges get no joinery and the outline steps across their mouths.
        let mut zipped = FastMap::default();
        let mut slits = Vec::with_capacity(unfolding.islands.len());
        for isl in &unfolding.islands {
            let mut mine = Vec::new();
            for lp in &isl.loops {
                let local = |f: u32| unfolding.place[f as usize].1 as usize;
                let points: Vec<DVec2> = lp
                    .iter()
                    .map(|h| isl.corners[local(h.face)][h.corner as usize])
                    .collect();
                let z = crate::notch::zip(&points);
                for (k, h) in lp.iter().enumerate() {
                    if z.zipped[k] {
                        zipped.insert((h.face, h.corner), z.visited[k]);
                    }
                }
                mine.extend(z.slits);
            }
            slits.push(mine);
        }
        Boundaries {
            unfolding,
            mesh,
            edge_of,
            pos,
            joint,
            skip: FastMap::default(),
            zipped,
            slits,
        }
    }

    /// Whether a boundary half-edge lies inside a zipped notch.
    fn is_zipped(&self, h: &HalfEdge) -> bool {
        self.zipped.contains_key(&(h.face, h.corner))
    }

    /// Whether the outline visits the start of a zipped half-edge.
    fn zipped_visits(&self, h: &HalfEdge) -> bool {
        self.zipped
            .get(&(h.face, h.corner))
            .copied()
            .unwrap_or(true)
    }

    /// Whether either side of an edge lies inside a zipped notch.
    fn edge_zipped(&self, e: usize) -> bool {
        self.unfolding.edges[e]
            .sides
            .iter()
            .any(|s| self.zipped.contains_key(s))
    }

    fn edge(&self, h: &HalfEdge) -> usize {
        self.edge_of[&(h.face, h.corner)]
    }

    fn is_seam(&self, h: &HalfEdge) -> bool {
        self.unfolding.edges[self.edge(h)].class == EdgeClass::Seam
    }

    /// The half-edge on the other side of a seam.
    fn other(&self, h: &HalfEdge) -> Option<HalfEdge> {
        let e = &self.unfolding.edges[self.edge(h)];
        e.sides
            .iter()
            .find(|s| (s.0, s.1) != (h.face, h.corner))
            .map(|s| HalfEdge {
                face: s.0,
                corner: s.1,
            })
    }

    fn ends(&self, h: &HalfEdge) -> (DVec2, DVec2) {
        let (ii, k) = self.unfolding.place[h.face as usize];
        let c = &self.unfolding.islands[ii as usize].corners[k as usize];
        (c[h.corner as usize], c[(h.corner as usize + 1) % c.len()])
    }

    /// Whether seam half-edge `b` carries on the seam of `a` (the one before it on the boundary): the same mate
    /// piece, little turning, and the mates consecutive on the mate's boundary too.
    fn continues(&self, a: &HalfEdge, b: &HalfEdge) -> bool {
        if !(self.is_seam(a) && self.is_seam(b)) {
            return false;
        }
        let (Some(oa), Some(ob)) = (self.other(a), self.other(b)) else {
            return false;
        };
        let (Some(pa), Some(pb)) = (
            self.pos.get(&(oa.face, oa.corner)),
            self.pos.get(&(ob.face, ob.corner)),
        ) else {
            return false;
        };
        let len = self.unfolding.islands[pa.0].loops[pa.1].len();
        if pa.0 != pb.0 || pa.1 != pb.1 || (pb.2 + 1) % len != pa.2 {
            return false;
        }
        let (a0, a1) = self.ends(a);
        let (b0, b1) = self.ends(b);
        let turn = (a1 - a0).angle_to(b1 - b0).abs().to_degrees();
        // Also in the model: a run may curve gently, not turn a corner.
        let dir = |h: &HalfEdge| {
            let f = &self.mesh.faces[h.face as usize].verts;
            let (p, q) = (f[h.corner as usize], f[(h.corner as usize + 1) % f.len()]);
            self.mesh.positions[q as usize] - self.mesh.positions[p as usize]
        };
        let turn3 = dir(a).angle_between(dir(b)).to_degrees();
        turn <= RUN_TURN_DEG && turn3 <= RUN_TURN_DEG
    }

    /// The index in a loop where a run starts (so runs are not split by the loop's start).
    fn start_of(&self, lp: &[HalfEdge]) -> usize {
        let n = lp.len();
        (0..n)
            .find(|&k| !self.continues(&lp[(k + n - 1) % n], &lp[k]))
            .unwrap_or(0)
    }

    /// Seam labels per edge (one number for each smooth run of seam edges between the same two pieces), and each
    /// edge's place in its run.
    fn labels(&self) -> (Vec<usize>, Vec<usize>) {
        let mut order = vec![0usize; self.unfolding.edges.len()];
        let mut run_len: FastMap<usize, usize> = FastMap::default();
        let mut label = vec![0usize; self.unfolding.edges.len()];
        let mut next = 0;
        for isl in &self.unfolding.islands {
            for lp in &isl.loops {
                let (n, k0) = (lp.len(), self.start_of(lp));
                let mut current = 0;
                for k in k0..k0 + n {
                    let h = &lp[k % n];
                    if !self.is_seam(h) {
                        current = 0;
                        continue;
                    }
                    let e = self.edge(h);
                    if label[e] == 0 {
                        if current != 0 && self.continues(&lp[(k + n - 1) % n], h) {
                            label[e] = current;
                        } else {
                            next += 1;
                            label[e] = next;
                        }
                        let count = run_len.entry(label[e]).or_insert(0);
                        order[e] = *count;
                        *count += 1;
                    }
                    current = label[e];
                }
            }
        }
        (label, order)
    }

    /// Runs of consecutive seam half-edges of one loop with the same label and a tiled joint: (start, count),
    /// starting from the loop's `start_of`.
    fn tiled_runs(&self, lp: &[HalfEdge], label: &[usize], tiles: &TileSet) -> Vec<(usize, usize)> {
        let (n, k0) = (lp.len(), self.start_of(lp));
        let tiled = |h: &HalfEdge| {
            self.is_seam(h)
                && !self.is_zipped(h)
                && tiles.joints.contains_key(&self.joint[self.edge(h)])
        };
        let mut runs = Vec::new();
        let mut k = k0;
        while k < k0 + n {
            let h = &lp[k % n];
            if !tiled(h) {
                k += 1;
                continue;
            }
            let l = label[self.edge(h)];
            let mut count = 1;
            while count < n && k + count < k0 + n {
                let (prev, next) = (&lp[(k + count - 1) % n], &lp[(k + count) % n]);
                if !tiled(next) || label[self.edge(next)] != l || !self.continues(prev, next) {
                    break;
                }
                count += 1;
            }
            runs.push((k % n, count));
            k += count;
        }
        runs
    }

    /// The base polyline of a run and its role: the side whose run starts earlier (by island, loop, position)
    /// than its mate's carries the sequence.
    fn run_base(&self, lp: &[HalfEdge], start: usize, count: usize) -> (Vec<DVec2>, Role) {
        let n = lp.len();
        let mut base = vec![self.ends(&lp[start]).0];
        for i in 0..count {
            base.push(self.ends(&lp[(start + i) % n]).1);
        }
        let first = &lp[start];
        let last = &lp[(start + count - 1) % n];
        let mine = self.pos.get(&(first.face, first.corner));
        let theirs = self
            .other(last)
            .and_then(|o| self.pos.get(&(o.face, o.corner)));
        let role = if mine <= theirs {
            Role::Sequence
        } else {
            Role::Mate
        };
        (base, role)
    }

    /// Whether a run of seam edges curves (its edges turn in the model): pins suit it best.
    fn curved(&self, label: &[usize]) -> Vec<bool> {
        let mut dirs: FastMap<usize, Vec<glam::DVec3>> = FastMap::default();
        for (i, e) in self.unfolding.edges.iter().enumerate() {
            if label[i] != 0 {
                let d =
                    self.mesh.positions[e.key[1] as usize] - self.mesh.positions[e.key[0] as usize];
                dirs.entry(label[i])
                    .or_default()
                    .push(d.normalize_or_zero());
            }
        }
        let curved_run: FastMap<usize, bool> = dirs
            .into_iter()
            .map(|(l, ds)| {
                let turn = ds
                    .iter()
                    .map(|d| d.abs().angle_between(ds[0].abs()).to_degrees())
                    .fold(0.0, f64::max);
                (l, ds.len() >= 3 && turn > 3.0)
            })
            .collect();
        label
            .iter()
            .map(|l| *l != 0 && curved_run.get(l).copied().unwrap_or(false))
            .collect()
    }

    /// Decides the joint of every seam, and places the tiled ones on both sides in a first pass: a seam whose
    /// features do not fit (too short, or overlapping the piece) falls back to glue tabs on both sides.
    fn choose_joints(
        &mut self,
        options: &ShapeOptions,
        label: &[usize],
        warnings: &mut Vec<Warning>,
    ) {
        let curved = self.curved(label);
        let tiles = options.tiles.as_ref();
        let known = |k: &str| tiles.is_some_and(|t| t.joints.contains_key(k));
        let pitch_of = |k: &str| {
            if options.fit.pitch > 0.0 {
                options.fit.pitch
            } else {
                tiles
                    .and_then(|t| t.joints.get(k))
                    .map_or(10.0, |j| j.pitch)
            }
        };
        for (i, e) in self.unfolding.edges.iter().enumerate() {
            if e.class != EdgeClass::Seam {
                continue;
            }
            let len = self.mesh.positions[e.key[0] as usize]
                .distance(self.mesh.positions[e.key[1] as usize]);
            let mut j = options.joint.clone();
            if let Some((_, k)) = options.joint_edges.iter().find(|(k, _)| *k == e.key) {
                j = k.clone();
            }
            if self.edge_zipped(i) {
                // One side lies in a zipped notch: no tiles fit there; the other side gets a glue tab.
                j = "glue_tab".into();
            }
            if j == "auto" {
                j = if curved[i] && known("pin") {
                    "pin".into()
                } else if !curved[i] && len >= 3.0 * pitch_of("sawtooth") && known("sawtooth") {
                    "sawtooth".into()
                } else {
                    "glue_tab".into()
                };
            }
            self.joint[i] = j;
        }
        let Some(tiles) = tiles else { return };
        let (mut short, mut blocked) = (0usize, 0usize);
        let mut failed_labels = std::collections::BTreeSet::new();
        let none = std::collections::BTreeSet::new();
        for isl in &self.unfolding.islands {
            let mut obstacles = Obstacles::new(5.0);
            for c in &isl.corners {
                obstacles.add(c);
            }
            for lp in &isl.loops {
                for (start, count) in self.tiled_runs(lp, label, tiles) {
                    let e = self.edge(&lp[start]);
                    if failed_labels.contains(&label[e]) {
                        continue;
                    }
                    let (base, role) = self.run_base(lp, start, count);
                    match joinery::place(tiles, &self.joint[e], role, &base, &options.fit, &none) {
                        None => {
                            failed_labels.insert(label[e]);
                            short += count;
                        }
                        Some(placed) => {
                            // A feature with no room is left out on both sides; the rest stay.
                            let skip = self.skip.entry(label[e]).or_default();
                            for (j, poly) in &placed.features {
                                if obstacles.hits(poly) {
                                    skip.insert(*j);
                                } else {
                                    obstacles.add(poly);
                                }
                            }
                            if !placed.features.is_empty()
                                && placed.features.iter().all(|(j, _)| skip.contains(j))
                            {
                                failed_labels.insert(label[e]);
                                blocked += count;
                            }
                        }
                    }
                }
            }
        }
        let skipped: usize = self.skip.values().map(|s| s.len()).sum();
        if skipped > 0 {
            warnings.push(Warning::new(
                "joint-features-left-out",
                format!("{skipped} joint feature(s) had no room and were left out (their seams keep the others)"),
            ));
        }
        let fallback: Vec<bool> = label
            .iter()
            .map(|l| *l != 0 && failed_labels.contains(l))
            .collect();
        for (i, f) in fallback.iter().enumerate() {
            if *f {
                self.joint[i] = "glue_tab".into();
            }
        }
        if short > 0 {
            warnings.push(Warning::new(
                "joint-too-short",
                format!("{short} seam edge(s) are too short for one joint feature; they have glue tabs instead"),
            ));
        }
        if blocked > 0 {
            warnings.push(Warning::new(
                "joint-fallback",
                format!("{blocked} seam edge(s) had no room for their joint features; they have glue tabs instead"),
            ));
        }
    }
}

/// Builds every island's shape; seams are numbered along the islands' boundaries.
pub fn build(
    mesh: &Mesh,
    unfolding: &Unfolding,
    options: &ShapeOptions,
) -> (Vec<Shape>, Vec<Warning>) {
    let mut warnings = Vec::new();
    let mut bounds = Boundaries::new(mesh, unfolding);
    let (seam_label, _order) = bounds.labels();
    bounds.choose_joints(options, &seam_label, &mut warnings);
    let names: Vec<String> = (0..unfolding.islands.len()).map(piece_name).collect();
    let mut shapes = Vec::with_capacity(unfolding.islands.len());
    for (ii, isl) in unfolding.islands.iter().enumerate() {
        let mut shape = island_shape(
            &bounds,
            ii,
            isl,
            &names,
            &seam_label,
            options,
            &mut warnings,
        );
        // To the page frame: y down. Seen from the printed side (the mold's outside), faces keep their shape.
        let flip = |p: &mut DVec2| p.y = -p.y;
        shape.outline.iter_mut().for_each(flip);
        shape.holes.iter_mut().flatten().for_each(flip);
        shape.slits.iter_mut().flatten().for_each(flip);
        shape.scores.iter_mut().flatten().for_each(flip);
        shape.draws.iter_mut().flatten().for_each(flip);
        shape
            .faces
            .iter_mut()
            .flat_map(|x| x.2.iter_mut())
            .for_each(flip);
        shape
            .tabs
            .iter_mut()
            .flat_map(|t| t.polygon.iter_mut())
            .for_each(flip);
        for (face, a, b, _) in &mut shape.edge_labels {
            face.iter_mut().for_each(flip);
            flip(a);
            flip(b);
        }
        shapes.push(shape);
    }
    (shapes, warnings)
}

fn island_shape(
    bd: &Boundaries,
    ii: usize,
    isl: &FlatIsland,
    names: &[String],
    seam_label: &[usize],
    options: &ShapeOptions,
    warnings: &mut Vec<Warning>,
) -> Shape {
    let (mesh, unfolding) = (bd.mesh, bd.unfolding);
    let id = names[ii].clone();
    let local = |f: u32| unfolding.place[f as usize].1 as usize;
    let point = |h: &HalfEdge| isl.corners[local(h.face)][h.corner as usize];
    let end = |h: &HalfEdge| bd.ends(h).1;
    let edge_of = &bd.edge_of;
    // Obstacles for tabs: the island's faces.
    // Cells about the size of the faces (or the tabs, whichever is larger).
    let mut sizes: Vec<f64> = isl
        .corners
        .iter()
        .map(|c| {
            crate::geom::Aabb::of(c.iter().copied())
                .size()
                .max_element()
        })
        .collect();
    sizes.sort_unstable_by(f64::total_cmp);
    let median = sizes.get(sizes.len() / 2).copied().unwrap_or(1.0);
    let mut obstacles = Obstacles::new(median.max(options.tab_height).max(0.5));
    for c in &isl.corners {
        obstacles.add(c);
    }
    let (mut shortened, mut dropped) = (0usize, 0usize);
    let mut scores = Vec::new();
    let mut tabs = Vec::new();
    let mut rings: Vec<Vec<DVec2>> = Vec::new();
    let run_limit = 4.0 * options.tab_height;
    // Tiled joint features first, so the glue tabs keep clear of them: by the run's first half-edge.
    let mut features: FastMap<(u32, u32), (joinery::Placed, usize)> = FastMap::default();
    if let Some(tiles) = options.tiles.as_ref() {
        for lp in &isl.loops {
            for (start, count) in bd.tiled_runs(lp, seam_label, tiles) {
                let h = &lp[start];
                let (base, role) = bd.run_base(lp, start, count);
                let label = seam_label[bd.edge(h)];
                let skip = bd.skip.get(&label).cloned().unwrap_or_default();
                if let Some(placed) = joinery::place(
                    tiles,
                    &bd.joint[bd.edge(h)],
                    role,
                    &base,
                    &options.fit,
                    &skip,
                ) {
                    obstacles.add(&placed.line);
                    features.insert((h.face, h.corner), (placed, count));
                }
            }
        }
    }
    let mut holes_from_joints: Vec<Vec<DVec2>> = Vec::new();
    let mut hairline_slits: Vec<Vec<DVec2>> = Vec::new();
    let mut edge_labels: Vec<(Vec<DVec2>, DVec2, DVec2, String)> = Vec::new();
    for lp in &isl.loops {
        let n = lp.len();
        let k0 = bd.start_of(lp);
        let mut ring = Vec::with_capacity(n);
        let mut k = k0;
        while k < k0 + n {
            let h = &lp[k % n];
            if bd.is_zipped(h) {
                // Inside a zipped notch: the outline steps from the notch's first corner across its mouth.
                if bd.zipped_visits(h) {
                    ring.push(point(h));
                }
                k += 1;
                continue;
            }
            if let Some((placed, count)) = features.get(&(h.face, h.corner)) {
                ring.extend(placed.line[..placed.line.len() - 1].iter().copied());
                holes_from_joints.extend(placed.holes.iter().cloned());
                scores.extend(placed.scores.iter().map(|s| s.to_vec()));
                // The seam number beside the run's middle edge.
                let mid = &lp[(k + count / 2) % n];
                let face = isl.corners[local(mid.face)].clone();
                edge_labels.push((
                    face,
                    point(mid),
                    end(mid),
                    seam_label[bd.edge(mid)].to_string(),
                ));
                k += count;
                continue;
            }
            if !bd.is_seam(h) || options.tab_height <= 0.0 || bd.joint[bd.edge(h)] != "glue_tab" {
                ring.push(point(h));
                k += 1;
                continue;
            }
            // A run of seam edges carrying one label, up to about four tab heights long.
            let label = seam_label[bd.edge(h)];
            let mut base = vec![point(h), end(h)];
            let mut len = point(h).distance(end(h));
            let mut count = 1;
            while k + count < k0 + n && len < run_limit {
                let (prev, next) = (&lp[(k + count - 1) % n], &lp[(k + count) % n]);
                if !bd.continues(prev, next)
                    || bd.is_zipped(next)
                    || seam_label[bd.edge(next)] != label
                    || bd.joint[bd.edge(next)] != "glue_tab"
                {
                    break;
                }
                base.push(end(next));
                len += point(next).distance(end(next));
                count += 1;
            }
            // Steeper sides where the outline turns in, so the tabs of two edges meeting there leave a notch.
            let (before, after) = (point(&lp[(k + n - 1) % n]), end(&lp[(k + count) % n]));
            let m = base.len();
            let tapers = [
                corner_taper(before, base[0], base[1]),
                corner_taper(base[m - 2], base[m - 1], after),
            ];
            let fit = fit_tab(&base, options.tab_height, tapers, &mut obstacles);
            if matches!(fit, TabFit::Shortened(_)) {
                shortened += count;
            }
            match fit {
                TabFit::Full(t) | TabFit::Shortened(t) => {
                    ring.push(base[0]);
                    ring.extend(t.top.iter().copied());
                    tabs.push(TabMark {
                        polygon: t.polygon(),
                        base_len: t.base.len(),
                        label: label.to_string(),
                    });
                    scores.push(base.clone());
                }
                TabFit::Dropped => {
                    dropped += count;
                    ring.extend(base[..base.len() - 1].iter().copied());
                }
            }
            k += count;
        }
        drop_short_edges(&mut ring, MICRO_EDGE_MM);
        // Where the ring runs back along itself (a cut into a hole, a T-junction), that stretch is cut once.
        let parts = match crate::hairline::split(&ring, rings.is_empty()) {
            Some(split) => {
                hairline_slits.extend(split.slits);
                split.rings
            }
            None => vec![ring],
        };
        for mut ring in parts {
            open_slits(&mut ring);
            drop_short_edges(&mut ring, TOUCH_MM);
            part_touches(&mut ring);
            rings.push(ring);
        }
    }
    if shortened > 0 {
        warnings.push(Warning::for_piece(
            "tab-shortened",
            &id,
            format!("{shortened} glue tab(s) of piece {id} were made lower than asked so they overlap nothing"),
        ));
    }
    if dropped > 0 {
        warnings.push(Warning::for_piece(
            "tab-dropped",
            &id,
            format!("{dropped} seam edge(s) of piece {id} have no glue tab (no room, or the edge is too short); close them with tape or wax"),
        ));
    }
    let mut rings = rings.into_iter();
    let outline = rings.next().unwrap_or_default();
    let mut slits = bd.slits[ii].clone();
    slits.extend(hairline_slits);
    let mut holes: Vec<Vec<DVec2>> = Vec::new();
    for ring in rings {
        match hole_as_slits(&ring) {
            Some(cuts) => slits.extend(cuts),
            None => holes.push(ring),
        }
    }
    holes.extend(holes_from_joints);

    // Faces and edges.
    let faces = isl
        .faces
        .iter()
        .zip(&isl.corners)
        .map(|(&f, uv)| {
            let face = &mesh.faces[f as usize];
            let xyz = face
                .verts
                .iter()
                .map(|&v| mesh.positions[v as usize].to_array())
                .collect();
            (face.source, xyz, uv.clone())
        })
        .collect();
    let mut edges = Vec::new();
    let mut neighbours: Vec<(usize, f64)> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut too_sharp = 0usize;
    let mut valleys = 0usize;
    for &f in &isl.faces {
        let nv = mesh.faces[f as usize].verts.len() as u32;
        for c in 0..nv {
            let e = edge_of[&(f, c)];
            if !seen.insert(e) {
                continue;
            }
            let me = &unfolding.edges[e];
            let (a, b) = (me.key[0] as usize, me.key[1] as usize);
            match me.class {
                EdgeClass::Fold => {
                    edges.push(Edge {
                        a,
                        b,
                        kind: EdgeKind::Fold,
                        angle: Some(round(me.angle, 3)),
                        joint: None,
                        mate: None,
                        label: None,
                    });
                    if me.angle.abs() > SCORE_MIN_ANGLE_DEG {
                        let h = HalfEdge { face: f, corner: c };
                        scores.push(vec![point(&h), end(&h)]);
                    }
                    if me.angle.abs() > options.max_fold_deg {
                        too_sharp += 1;
                    }
                    if me.angle < -SCORE_MIN_ANGLE_DEG {
                        valleys += 1;
                    }
                }
                EdgeClass::Seam => {
                    let other = me
                        .sides
                        .iter()
                        .find(|s| unfolding.place[s.0 as usize].0 as usize != ii);
                    let mate_island =
                        other.map_or(ii, |s| unfolding.place[s.0 as usize].0 as usize);
                    let len = mesh.positions[a].distance(mesh.positions[b]);
                    match neighbours.iter_mut().find(|n| n.0 == mate_island) {
                        Some(n) => n.1 += len,
                        None if mate_island != ii => neighbours.push((mate_island, len)),
                        None => {}
                    }
                    edges.push(Edge {
                        a,
                        b,
                        kind: EdgeKind::Joint,
                        angle: Some(round(me.angle, 3)),
                        joint: Some(bd.joint[e].clone()),
                        mate: Some(names[mate_island].clone()),
                        label: Some(seam_label[e].to_string()),
                    });
                }
                EdgeClass::Border => {
                    edges.push(Edge {
                        a,
                        b,
                        kind: EdgeKind::Joint,
                        angle: None,
                        joint: Some("plain".into()),
                        mate: None,
                        label: None,
                    });
                }
            }
        }
    }
    neighbours.sort_by_key(|n| n.0);
    // Bend scores across the chosen faces.
    if options.bend.per_face > 0 {
        let chosen = |f: usize| {
            options.bend.groups.is_empty()
                || mesh
                    .groups
                    .get(mesh.faces[f].group as usize)
                    .is_some_and(|g| options.bend.groups.contains(g))
        };
        if let Some(axis) = options
            .bend
            .axis
            .or_else(|| least_curvature(mesh, unfolding, &chosen))
        {
            for (&f, corners) in isl.faces.iter().zip(&isl.corners) {
                if chosen(f as usize) {
                    scores.extend(bend_lines(
                        mesh,
                        f as usize,
                        corners,
                        axis,
                        options.bend.per_face,
                    ));
                }
            }
        }
    }
    // Slivers: faces narrower than a cutter can leave whole, cut free on two or more sides.
    let thin = isl
        .faces
        .iter()
        .zip(&isl.corners)
        .filter(|(&f, c)| {
            let n = c.len();
            let longest = (0..n)
                .map(|i| c[i].distance(c[(i + 1) % n]))
                .fold(0.0, f64::max);
            let height = crate::geom::signed_area2(c).abs() / longest.max(1e-9);
            let free = (0..n as u32)
                .filter(|&k| unfolding.edges[edge_of[&(f, k)]].class != EdgeClass::Fold)
                .count();
            height < THIN_MM && free >= 2
        })
        .count();
    if thin > 0 {
        warnings.push(Warning::for_piece(
            "piece-too-thin",
            &id,
            format!(
                "piece {id} has {thin} sliver(s) narrower than {THIN_MM} mm cut free on two sides: they may tear when cut; simplify the mesh (--faces) or add seams"
            ),
        ));
    }
    if valleys > 0 {
        warnings.push(Warning::for_piece(
            "valley-folds",
            &id,
            format!(
                "{valleys} fold(s) of piece {id} are valley folds seen from the printed side: the cutter scores them on the inside of the fold; fold them gently, or score them by hand from the back"
            ),
        ));
    }
    if too_sharp > 0 {
        warnings.push(Warning::for_piece(
            "fold-too-sharp",
            &id,
            format!(
                "{too_sharp} fold(s) of piece {id} bend more than the material allows ({:.0}°): they may crack; cut them as seams (--seam-angle) or use a thinner material",
                options.max_fold_deg
            ),
        ));
    }
    Shape {
        id,
        outline,
        holes,
        slits,
        scores,
        draws: Vec::new(),
        faces,
        edges,
        neighbours,
        tabs,
        edge_labels,
    }
}

/// Faces narrower than this (mm) and cut free on two sides are slivers that may tear.
const THIN_MM: f64 = 1.5;

/// Largest and smallest label heights, mm.
const LABEL_MAX_MM: f64 = 3.0;
const LABEL_MIN_MM: f64 = 1.2;
const NAME_MAX_MM: f64 = 6.0;

/// The score lines' segments in a grid of cells, so a label's box is tested only against those near it.
struct ScoreIndex {
    cell: f64,
    segments: Vec<(DVec2, DVec2)>,
    grid: FastMap<(i64, i64), Vec<u32>>,
}

impl ScoreIndex {
    /// Cell side, mm: about a label's size.
    const CELL_MM: f64 = 8.0;

    fn new(scores: &[Vec<DVec2>]) -> ScoreIndex {
        let mut index = ScoreIndex {
            cell: Self::CELL_MM,
            segments: Vec::new(),
            grid: FastMap::default(),
        };
        for w in scores.iter().flat_map(|line| line.windows(2)) {
            let id = index.segments.len() as u32;
            for c in Aabb::of([w[0], w[1]]).cells(index.cell) {
                index.grid.entry(c).or_default().push(id);
            }
            index.segments.push((w[0], w[1]));
        }
        index
    }

    /// Whether any score line enters a label's box (touching its border does not count).
    fn crosses(&self, corners: &[[f64; 2]; 4]) -> bool {
        let b: Vec<DVec2> = corners.iter().map(|c| DVec2::new(c[0], c[1])).collect();
        let bounds = Aabb::of(b.iter().copied());
        let s = crate::geom::signed_area2(&b).signum();
        let inside =
            |p: DVec2| (0..4).all(|i| crate::geom::orient(b[i], b[(i + 1) % 4], p) * s > 0.0);
        let cross = |p: DVec2, q: DVec2, r: DVec2, t: DVec2| {
            let (o1, o2) = (crate::geom::orient(p, q, r), crate::geom::orient(p, q, t));
            let (o3, o4) = (crate::geom::orient(r, t, p), crate::geom::orient(r, t, q));
            o1 * o2 < 0.0 && o3 * o4 < 0.0
        };
        // A segment whose box is apart from the label's can neither end inside it nor cross its border.
        bounds.cells(self.cell).any(|c| {
            self.grid.get(&c).is_some_and(|ids| {
                ids.iter().any(|&id| {
                    let (p, q) = self.segments[id as usize];
                    !bounds.apart(&Aabb::of([p, q]))
                        && (inside(p)
                            || inside(q)
                            || (0..4).any(|i| cross(p, q, b[i], b[(i + 1) % 4])))
                })
            })
        })
    }
}

/// The seam numbers on their tabs and the piece's name on its largest face, as single-stroke draw paths that
/// stay inside the tab or face (so they never cross a cut or a score).
fn labels(shape: &Shape) -> Vec<Vec<DVec2>> {
    use crate::text::{box_inside_polygon, stroke_text, text_box, Align};
    let arr = |p: DVec2| [p.x, p.y];
    let mut out = Vec::new();
    let scores = ScoreIndex::new(&shape.scores);
    let mut place = |text: &str, centre: DVec2, mut angle: f64, max_h: f64, area: &[DVec2]| {
        // Keep text upright on the page.
        if angle.cos() < -1e-9 {
            angle += std::f64::consts::PI;
        }
        let poly: Vec<[f64; 2]> = area.iter().map(|p| arr(*p)).collect();
        let mut h = max_h;
        while h >= LABEL_MIN_MM {
            let corners = text_box(text, arr(centre), h, angle, Align::Middle);
            if box_inside_polygon(&corners, &poly) && !scores.crosses(&corners) {
                for stroke in stroke_text(text, arr(centre), h, angle, Align::Middle) {
                    out.push(stroke.into_iter().map(|p| DVec2::new(p[0], p[1])).collect());
                }
                return;
            }
            h *= 0.8;
        }
    };
    for tab in &shape.tabs {
        let (t, label) = (&tab.polygon, &tab.label);
        let d = (t[tab.base_len - 1] - t[0]).normalize_or_zero();
        let height = t
            .iter()
            .map(|p| d.perp_dot(*p - t[0]).abs())
            .fold(0.0, f64::max);
        let centre = t.iter().copied().sum::<DVec2>() / t.len() as f64;
        place(
            label,
            centre,
            d.y.atan2(d.x),
            (0.6 * height).min(LABEL_MAX_MM),
            t,
        );
    }
    // Seam numbers of tiled joints inside the face, beside the edge.
    for (face, a, b, label) in &shape.edge_labels {
        let d = (*b - *a).normalize_or_zero();
        let centroid = face.iter().copied().sum::<DVec2>() / face.len() as f64;
        let mut inward = DVec2::new(-d.y, d.x);
        if inward.dot(centroid - *a) < 0.0 {
            inward = -inward;
        }
        let h = LABEL_MAX_MM;
        let centre = (*a + *b) * 0.5 + inward * (1.0 + h);
        place(label, centre, d.y.atan2(d.x), h, face);
    }
    // The piece's name on its largest face.
    let largest = shape.faces.iter().max_by(|a, b| {
        signed_area2(&a.2)
            .abs()
            .total_cmp(&signed_area2(&b.2).abs())
    });
    if let Some((_, _, uv)) = largest {
        let centre = uv.iter().copied().sum::<DVec2>() / uv.len() as f64;
        place(&shape.id, centre, 0.0, NAME_MAX_MM, uv);
    }
    out
}

fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

#[cfg(test)]
mod tests {
    use super::*;

    fn simple(ring: &[DVec2]) -> bool {
        crate::rings::degenerate(ring).is_none() && crate::rings::faults(&[ring], 10).is_empty()
    }

    #[test]
    fn an_outline_that_touches_itself_at_a_point_is_parted_by_trimming_the_narrower_corner() {
        let v = DVec2::new;
        // Two 10 mm squares meeting at their corners (10, 10), joined by a strip round the right: the ring
        // passes (10, 10) twice, both times at a right-angled corner of paper.
        let mut ring = vec![
            v(0.0, 0.0),
            v(22.0, 0.0),
            v(22.0, 20.0),
            v(10.0, 20.0),
            v(10.0, 10.0),
            v(20.0, 10.0),
            v(20.0, 2.0),
            v(10.0, 2.0),
            v(10.0, 10.0),
            v(0.0, 10.0),
        ];
        assert!(!simple(&ring));
        let before = signed_area2(&ring);
        part_touches(&mut ring);
        assert!(simple(&ring), "{ring:?}");
        assert_eq!(ring.len(), 11, "one corner became two points: {ring:?}");
        // One of the two (the second visit, the lower square's) was trimmed, 1.5 µm back along both sides.
        let t = TOUCH_TRIM_MM;
        assert!(
            ring.contains(&v(10.0, 10.0 - t)) && ring.contains(&v(10.0 - t, 10.0)),
            "{ring:?}"
        );
        let lost = (before - signed_area2(&ring)) * 0.5;
        assert!((lost - t * t * 0.5).abs() < 1e-12, "{lost}");
    }

    #[test]
    fn a_point_that_touches_an_edge_of_its_own_outline_is_pushed_off_it() {
        let v = DVec2::new;
        // A C open to the right, with a tooth hanging from its top arm whose tip (5, 1.0004) touches the
        // bottom arm's edge from outside: paper meets paper at a point. The tip is pushed into its own paper.
        let mut tooth = vec![
            v(0.0, 0.0),
            v(10.0, 0.0),
            v(10.0, 1.0),
            v(1.0, 1.0),
            v(1.0, 9.0),
            v(4.0, 9.0),
            v(5.0, 1.0004),
            v(6.0, 9.0),
            v(10.0, 9.0),
            v(10.0, 10.0),
            v(0.0, 10.0),
        ];
        // The same C moved down so that the edge (y = -0.0002) and the tip (y = 0.0002) lie in different cells of
        // the search grid: the touch is found all the same.
        let mut shifted: Vec<DVec2> = tooth.iter().map(|p| *p - v(0.0, 1.0002)).collect();
        part_touches(&mut tooth);
        assert_eq!(tooth.len(), 11);
        part_touches(&mut shifted);
        assert!(
            (shifted[6].y - (0.0002 + TOUCH_PUSH_MM)).abs() < 1e-9,
            "{:?}",
            shifted[6]
        );
        let t = TOUCH_PUSH_MM;
        assert!(
            (tooth[6].y - (1.0004 + t)).abs() < 1e-9 && (tooth[6].x - 5.0).abs() < 1e-9,
            "{:?}",
            tooth[6]
        );
        // A notch whose bottom (5, 0.0004) almost cuts through the piece's bottom edge: a neck of paper a
        // fraction of a micrometre wide. The bottom is pushed back out of the paper, widening the neck.
        let mut notch = vec![
            v(0.0, 0.0),
            v(10.0, 0.0),
            v(10.0, 10.0),
            v(6.0, 10.0),
            v(5.0, 0.0004),
            v(4.0, 10.0),
            v(0.0, 10.0),
        ];
        part_touches(&mut notch);
        assert!(
            (notch[4].y - (0.0004 + t)).abs() < 1e-9 && (notch[4].x - 5.0).abs() < 1e-9,
            "{:?}",
            notch[4]
        );
        // A ring that touches nothing is left alone.
        let mut square = vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
        part_touches(&mut square);
        assert_eq!(square, [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    }

    #[test]
    fn a_hole_that_encloses_no_paper_is_cut_as_slits() {
        let v = DVec2::new;
        assert_eq!(
            hole_as_slits(&[v(1.0, 1.0), v(3.0, 1.0)]),
            Some(vec![vec![v(1.0, 1.0), v(3.0, 1.0)]])
        );
        // Out along a bent cut and back: one open path, each edge cut once.
        let out_and_back = [v(0.0, 0.0), v(2.0, 0.0), v(3.0, 1.0), v(2.0, 0.0)];
        assert_eq!(
            hole_as_slits(&out_and_back),
            Some(vec![vec![v(0.0, 0.0), v(2.0, 0.0), v(3.0, 1.0)]])
        );
        // A real hole stays a hole.
        assert_eq!(
            hole_as_slits(&[v(0.0, 0.0), v(0.0, 1.0), v(1.0, 1.0), v(1.0, 0.0)]),
            None
        );
    }

    #[test]
    fn edges_shorter_than_the_tolerance_are_dropped() {
        let v = DVec2::new;
        let mut ring = vec![
            v(0.0, 0.0),
            v(1.0, 0.0),
            v(1.0005, 0.0005),
            v(1.0, 1.0),
            v(0.0, 1.0),
            v(0.0, 0.0004),
        ];
        drop_short_edges(&mut ring, MICRO_EDGE_MM);
        assert_eq!(ring, [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)]);
    }

    #[test]
    fn a_slit_is_opened_by_the_gap_towards_where_the_outline_goes_on() {
        let v = DVec2::new;
        // Out along y = 0 to (10, 0), straight back to (6, 0), then on below the line.
        let mut ring = vec![
            v(0.0, 0.0),
            v(10.0, 0.0),
            v(6.0, 0.0),
            v(3.0, -5.0),
            v(0.0, -5.0),
        ];
        open_slits(&mut ring);
        assert_eq!(ring[1], v(10.0, 0.0), "the slit's end stays");
        assert!(
            (ring[2] - v(6.0, -SLIT_GAP_MM)).length() < 1e-12,
            "{:?}",
            ring[2]
        );
        // A corner that does not turn back is left alone.
        let mut square = vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
        let before = square.clone();
        open_slits(&mut square);
        assert_eq!(square, before);
    }
}
