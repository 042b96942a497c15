//! The greedy join: faces start as islands of their own and join across edges in priority order.

use super::boundary::{self, Twins};
use super::{flatten_face, EdgeClass, FlatIsland, MeshEdge, UnfoldError, UnfoldOptions, Unfolding};
use crate::fast_hash::FastMap;
use crate::geom::{
    convex_hull, convex_overlap, extent_at, fit_excess, fitting_angle, shrunk, Aabb, Rigid,
};
use crate::mesh::Mesh;
use crate::pattern::Warning;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::collections::BTreeSet;

/// A candidate fold: an edge with exactly two consistently oriented faces.
#[derive(Debug, Clone)]
struct Candidate {
    edge: usize,
    f: u32,
    g: u32,
    /// Corner of `f` where the edge starts, corner of `g` where it starts.
    cf: u32,
    cg: u32,
    keep: bool,
    length: f64,
    angle: f64,
}

/// Priority weights of one attempt: cost = angle_weight × angle/π − length_weight × length/longest.
const PRIORITIES: [(f64, f64); 4] = [(1.0, 0.25), (1.0, 1.0), (0.3, 1.0), (1.0, 0.05)];

/// Above this many faces the attempts run one after the other whatever the threads: each holds ~1 KiB a face
/// while it runs, and two at once would take a 124,000-face model's run from ~190 MB to ~330 MB (see
/// `bench/README.md`).
const PARALLEL_ATTEMPTS_MAX_FACES: usize = 50_000;

/// One attempt's state, its folded edges and priority order, and its score (islands, cut length).
type Attempt<'a> = (State<'a>, (Vec<bool>, Vec<usize>), (usize, f64));

pub(super) fn unfold(
    mesh: &Mesh,
    options: &UnfoldOptions,
) -> Result<(Unfolding, Vec<Warning>), UnfoldError> {
    let flat: Vec<Vec<DVec2>> = (0..mesh.faces.len())
        .map(|f| flatten_face(mesh, f))
        .collect();
    check_faces_fit(mesh, &flat, options)?;
    let (mut edges, candidates) = classify_edges(mesh, options);
    let longest = candidates
        .iter()
        .map(|c| c.length)
        .fold(0.0, f64::max)
        .max(1e-12);
    let cell = cell_size(&flat);
    let faces = FlatFaces::new(&flat, mesh);

    let attempt = |(wa, wl): (f64, f64)| {
        let cost: Vec<f64> = candidates
            .iter()
            .map(|c| {
                if c.keep {
                    f64::NEG_INFINITY
                } else {
                    wa * c.angle.abs() / 180.0 - wl * c.length / longest
                }
            })
            .collect();
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        // Ties by index: the order is total, so an unstable sort gives the one order.
        order.sort_unstable_by(|&a, &b| cost[a].total_cmp(&cost[b]).then(a.cmp(&b)));
        let mut state = State::new(&faces, cell);
        let folded = state.run(&candidates, &order, options.max_size);
        let score = (
            state.island_count(),
            cut_length(&candidates, &folded, &edges, mesh),
        );
        (state, (folded, order), score)
    };
    // With more than one thread the attempts run side by side, as many at once as the pool (the caller's) has
    // threads, so that no more of them are held at once than run; the choice is the one of trying them one after
    // the other: attempts after a single island are made but not looked at.
    let at_once = if mesh.faces.len() <= PARALLEL_ATTEMPTS_MAX_FACES {
        rayon::current_num_threads().clamp(1, PRIORITIES.len())
    } else {
        1
    };
    let mut best: Option<Attempt> = None;
    let mut attempts = 0;
    'tries: for chunk in PRIORITIES.chunks(at_once) {
        if best.as_ref().is_some_and(|b| b.2 .0 == 1) {
            break;
        }
        let made: Vec<_> = if at_once > 1 {
            chunk.par_iter().map(|&w| attempt(w)).collect()
        } else {
            chunk.iter().map(|&w| attempt(w)).collect()
        };
        for next in made {
            let Some(b) = &best else {
                best = Some(next);
                attempts = 1;
                continue;
            };
            // A single island cannot be beaten.
            if b.2 .0 == 1 {
                break 'tries;
            }
            attempts += 1;
            if next.2 .0 < b.2 .0 || (next.2 .0 == b.2 .0 && next.2 .1 < b.2 .1 - 1e-9) {
                best = Some(next);
            }
        }
    }
    // (PRIORITIES is not empty: there is a best.)
    let (mut state, (mut folded, order), _) = best.unwrap_or_else(|| attempt(PRIORITIES[0]));
    // The chosen attempt's small islands are shared out among their neighbours where they fit.
    let mut rank = vec![0u32; candidates.len()];
    for (r, &ci) in order.iter().enumerate() {
        rank[ci] = r as u32;
    }
    state.dissolve_small(&candidates, &rank, options.max_size, &mut folded);
    let mut warnings = Vec::new();
    let failed_keeps = candidates
        .iter()
        .zip(&folded)
        .filter(|(c, f)| c.keep && !**f)
        .count();
    if failed_keeps > 0 {
        warnings.push(Warning::new(
            "keep-edge-impossible",
            format!("{failed_keeps} edge(s) asked to stay folded had to be cut: folding them would overlap or exceed the sheet"),
        ));
    }
    for (c, f) in candidates.iter().zip(&folded) {
        edges[c.edge].class = if *f { EdgeClass::Fold } else { EdgeClass::Seam };
    }
    let twins = Twins::new(mesh, &edges);
    let islands = state.into_islands(mesh, &twins);
    let mut place = vec![(0u32, 0u32); mesh.faces.len()];
    for (i, isl) in islands.iter().enumerate() {
        for (k, &f) in isl.faces.iter().enumerate() {
            place[f as usize] = (i as u32, k as u32);
        }
    }
    Ok((
        Unfolding {
            islands,
            edges,
            place,
            attempts,
        },
        warnings,
    ))
}

fn check_faces_fit(
    mesh: &Mesh,
    flat: &[Vec<DVec2>],
    options: &UnfoldOptions,
) -> Result<(), UnfoldError> {
    for (f, pts) in flat.iter().enumerate() {
        let size = Aabb::of(pts.iter().copied()).size();
        if size.length() <= options.max_size.min_element() {
            continue;
        }
        let hull = convex_hull(pts);
        let (w, h) = (options.max_size.x, options.max_size.y);
        let (excess, angle) = fit_excess(&hull, w, h);
        if excess > 0.0 {
            let e = extent_at(&hull, angle);
            let mut lo = DVec3::splat(f64::INFINITY);
            let mut hi = DVec3::splat(f64::NEG_INFINITY);
            for p in &mesh.positions {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            let model = (hi - lo).max(DVec3::ZERO);
            return Err(UnfoldError::FaceTooLarge {
                face: mesh.faces[f].source,
                excess,
                face_size: [e.x.max(e.y), e.x.min(e.y)],
                room: [w.max(h), w.min(h)],
                model: model.to_array(),
                fit_size: fitting_size(&hull, w, h, model.max_element()),
            });
        }
    }
    Ok(())
}

/// A fit size (the model's largest dimension, mm) at which a face whose flat hull is `hull` fits `w × h`, now
/// that the model's largest dimension is `largest`: the largest scale that fits, found by bisection, less 3 % for
/// what scaling changes around it (the compensation offset, the tabs), rounded down to whole millimetres (to ten
/// from 100 mm). 0 when there is none.
fn fitting_size(hull: &[DVec2], w: f64, h: f64, largest: f64) -> f64 {
    if !largest.is_finite() || largest <= 0.0 {
        return 0.0;
    }
    let fits = |s: f64| {
        let scaled: Vec<DVec2> = hull.iter().map(|p| *p * s).collect();
        fit_excess(&scaled, w, h).0 <= 0.0
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if fits(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let size = largest * lo * 0.97;
    if size >= 100.0 {
        (size / 10.0).floor() * 10.0
    } else {
        size.floor()
    }
}

/// The faces on an edge, each with the corner where its side of the edge starts.
type Sides = Vec<(u32, u32)>;

/// Every mesh edge with its sides; the candidates for folding among them.
fn classify_edges(mesh: &Mesh, options: &UnfoldOptions) -> (Vec<MeshEdge>, Vec<Candidate>) {
    let key = |e: &[u32; 2]| if e[0] < e[1] { *e } else { [e[1], e[0]] };
    let forced: BTreeSet<[u32; 2]> = options
        .cut_edges
        .iter()
        .chain(&mesh.conflict_edges)
        .map(key)
        .collect();
    let keep: BTreeSet<[u32; 2]> = options.keep_edges.iter().map(key).collect();
    let mut sides: FastMap<[u32; 2], Sides> = FastMap::default();
    for (fi, f) in mesh.faces.iter().enumerate() {
        let n = f.verts.len();
        for i in 0..n {
            sides
                .entry(key(&[f.verts[i], f.verts[(i + 1) % n]]))
                .or_default()
                .push((fi as u32, i as u32));
        }
    }
    let mut list: Vec<([u32; 2], Sides)> = sides.into_iter().collect();
    list.sort_unstable_by_key(|(k, _)| *k);
    let mut edges = Vec::with_capacity(list.len());
    let mut candidates = Vec::new();
    for (k, s) in list {
        let idx = edges.len();
        let mut class = EdgeClass::Border;
        let mut angle = 0.0;
        if s.len() == 2 {
            let (f, cf) = s[0];
            let (g, cg) = s[1];
            let vf = &mesh.faces[f as usize].verts;
            let vg = &mesh.faces[g as usize].verts;
            // Consistent orientation: the two faces run the edge in opposite directions.
            let consistent = vf[cf as usize] == vg[(cg as usize + 1) % vg.len()];
            angle = dihedral(mesh, f as usize, cf as usize, g as usize);
            class = EdgeClass::Seam;
            let by_angle = options.seam_angle.is_some_and(|a| angle.abs() > a);
            let face_f = &mesh.faces[f as usize];
            let face_g = &mesh.faces[g as usize];
            let by_group = options.seams_from_groups
                && (face_f.group != face_g.group || face_f.material != face_g.material);
            let kept = keep.contains(&k);
            if consistent && (kept || !(forced.contains(&k) || by_angle || by_group)) {
                let length = mesh.positions[k[0] as usize].distance(mesh.positions[k[1] as usize]);
                candidates.push(Candidate {
                    edge: idx,
                    f,
                    g,
                    cf,
                    cg,
                    keep: kept,
                    length,
                    angle,
                });
            }
        }
        edges.push(MeshEdge {
            key: k,
            sides: s,
            class,
            angle,
        });
    }
    (edges, candidates)
}

/// Signed dihedral angle in degrees between face `f` (edge starting at corner `cf`) and face `g`: 0 when flat,
/// positive when the surface is convex there.
fn dihedral(mesh: &Mesh, f: usize, cf: usize, g: usize) -> f64 {
    let nf = mesh.normal(f);
    let ng = mesh.normal(g);
    let angle = nf.dot(ng).clamp(-1.0, 1.0).acos().to_degrees();
    let vf = &mesh.faces[f].verts;
    let a = mesh.positions[vf[cf] as usize];
    let b = mesh.positions[vf[(cf + 1) % vf.len()] as usize];
    // The corner of g farthest from the edge line tells which way g bends.
    let far = mesh
        .corners(g)
        .map(|p| {
            let d = p - a;
            let along = (b - a).normalize_or_zero();
            d - along * d.dot(along)
        })
        .max_by(|x, y| x.length_squared().total_cmp(&y.length_squared()))
        .unwrap_or_default();
    if far.dot(nf) > 0.0 {
        -angle
    } else {
        angle
    }
}

/// Total length of the edges that end up cut.
fn cut_length(candidates: &[Candidate], folded: &[bool], edges: &[MeshEdge], mesh: &Mesh) -> f64 {
    let mut is_fold = vec![false; edges.len()];
    for (c, f) in candidates.iter().zip(folded) {
        is_fold[c.edge] = *f;
    }
    edges
        .iter()
        .zip(&is_fold)
        .filter(|(_, f)| !**f)
        .map(|(e, _)| mesh.positions[e.key[0] as usize].distance(mesh.positions[e.key[1] as usize]))
        .sum()
}

/// Spatial hash cell size: about the median face size.
fn cell_size(flat: &[Vec<DVec2>]) -> f64 {
    let mut sizes: Vec<f64> = flat
        .iter()
        .map(|p| Aabb::of(p.iter().copied()).size().max_element())
        .collect();
    sizes.sort_unstable_by(f64::total_cmp);
    sizes.get(sizes.len() / 2).copied().unwrap_or(1.0).max(1e-6) * 1.5
}

type Cell = (i64, i64);

/// Islands of at most this many faces have no spatial index: their faces are tested one by one.
const SMALL_ISLAND: usize = 24;

/// Every face's corners in one array: face `f` is `pts[start[f]..start[f + 1]]`.
struct FlatFaces {
    start: Vec<u32>,
    pos: Vec<DVec2>,
    /// The same corners shrunk by [`crate::geom::SHRINK`], for the overlap tests.
    shr: Vec<DVec2>,
    /// Each face's mesh vertices, in corner order (the same ranges).
    verts: Vec<u32>,
}

impl FlatFaces {
    fn new(flat: &[Vec<DVec2>], mesh: &Mesh) -> FlatFaces {
        let verts = mesh
            .faces
            .iter()
            .flat_map(|f| f.verts.iter().copied())
            .collect();
        let mut start = Vec::with_capacity(flat.len() + 1);
        let (mut pos, mut shr) = (Vec::new(), Vec::new());
        for f in flat {
            start.push(pos.len() as u32);
            pos.extend_from_slice(f);
            shr.extend(shrunk(f));
        }
        start.push(pos.len() as u32);
        FlatFaces {
            start,
            pos,
            shr,
            verts,
        }
    }

    fn range(&self, f: u32) -> std::ops::Range<usize> {
        self.start[f as usize] as usize..self.start[f as usize + 1] as usize
    }
}

#[derive(Clone)]
struct Island {
    faces: Vec<u32>,
    grid: FastMap<Cell, Vec<u32>>,
    /// Points whose convex hull is the island's: the hull itself after a fit check, else the last hull plus the
    /// hulls joined since (the hull is only made when the size check needs it, or when the points pile up).
    hull: Vec<DVec2>,
    /// How many points `hull` had when it was last made a hull.
    hull_len: usize,
    bounds: Aabb,
    version: u32,
    /// The last rotation found to fit the sheet (tried first next time).
    fit_angle: f64,
}

impl Island {
    /// Face `f` alone, as laid flat.
    fn single(faces: &FlatFaces, f: u32) -> Island {
        let pts = &faces.pos[faces.range(f)];
        Island {
            faces: vec![f],
            grid: FastMap::default(),
            // Faces are convex: a face is its own hull.
            hull: pts.to_vec(),
            hull_len: pts.len(),
            fit_angle: 0.0,
            bounds: Aabb::of(pts.iter().copied()),
            version: 0,
        }
    }
}

/// How two islands join (see [`State::check_join`]).
struct Join {
    keep: u32,
    moving: u32,
    t: Rigid,
    moved_hull: Vec<DVec2>,
    bounds: Aabb,
    hull: Option<Vec<DVec2>>,
    fit_angle: Option<f64>,
}

/// Islands and their faces' corners as they were (see [`State::restore`]).
struct Snapshot {
    slots: Vec<(u32, Option<Island>)>,
    /// Each face of those islands and the island it was in.
    faces: Vec<(u32, u32)>,
    /// Their corners, then the shrunk corners, face after face.
    corners: Vec<DVec2>,
}

/// Islands of at most this many faces are taken apart to share their faces out (see
/// [`State::dissolve_small`]).
const DISSOLVE_MAX_FACES: usize = 40;

/// How far (mm) faces shared out from a small island stay from faces they share no vertex with.
const DISSOLVE_CLEARANCE: f64 = 0.3;

/// The state of one greedy run.
struct State<'a> {
    /// Where each face's corners are in `pos` and `shr`.
    faces: &'a FlatFaces,
    /// Every face's corners in its island's frame.
    pos: Vec<DVec2>,
    /// The same, shrunk.
    shr: Vec<DVec2>,
    island_of: Vec<u32>,
    islands: Vec<Option<Island>>,
    cell: f64,
    failed: FastMap<(u32, u32, u32, u32), u8>,
    scratch: Scratch,
    /// The last island version given out.
    next_version: u32,
}

/// Reused buffers of the overlap test.
struct Scratch {
    cell: f64,
    /// The tick at which each face was last tested (each pair once per moved face).
    stamp: Vec<u32>,
    tick: u32,
    /// A moved face.
    moved: Vec<DVec2>,
}

/// The shrunk corners of every face.
#[derive(Clone, Copy)]
struct Faces<'a> {
    at: &'a FlatFaces,
    shr: &'a [DVec2],
}

impl Faces<'_> {
    fn shr(&self, f: u32) -> &[DVec2] {
        &self.shr[self.at.range(f)]
    }
}

/// Whether any face of island `m`, moved by `t`, overlaps a face of island `k`.
fn overlaps(faces: Faces, k: &Island, m: &Island, t: &Rigid, s: &mut Scratch) -> bool {
    s.tick = s.tick.wrapping_add(1);
    for &h in &m.faces {
        s.moved.clear();
        s.moved.extend(faces.shr(h).iter().map(|p| t.apply(*p)));
        let b = Aabb::of(s.moved.iter().copied());
        // Convex faces whose boxes are apart cannot overlap: the exact test only for the others.
        let hit = |other: u32| {
            let o = faces.shr(other);
            !b.apart(&Aabb::of(o.iter().copied())) && convex_overlap(&s.moved, o)
        };
        if k.faces.len() <= SMALL_ISLAND {
            // Few faces: test them all (no index yet).
            if k.faces.iter().any(|&other| hit(other)) {
                return true;
            }
            continue;
        }
        for cell in cells(&b, s.cell) {
            let Some(list) = k.grid.get(&cell) else {
                continue;
            };
            for &other in list {
                if s.stamp[other as usize] == s.tick {
                    continue;
                }
                s.stamp[other as usize] = s.tick;
                if hit(other) {
                    return true;
                }
            }
        }
        s.tick = s.tick.wrapping_add(1);
    }
    false
}

impl<'a> State<'a> {
    fn new(faces: &'a FlatFaces, cell: f64) -> State<'a> {
        let n = faces.start.len() - 1;
        let islands = (0..n as u32)
            .map(|f| Some(Island::single(faces, f)))
            .collect();
        State {
            faces,
            pos: faces.pos.clone(),
            shr: faces.shr.clone(),
            island_of: (0..n as u32).collect(),
            islands,
            cell,
            failed: FastMap::default(),
            scratch: Scratch {
                cell,
                stamp: vec![0; n],
                tick: 0,
                moved: Vec::new(),
            },
            next_version: 0,
        }
    }

    fn pos(&self, f: u32) -> &[DVec2] {
        &self.pos[self.faces.range(f)]
    }

    fn island_count(&self) -> usize {
        self.islands.iter().filter(|i| i.is_some()).count()
    }

    /// Tries every candidate in order; returns which were folded.
    fn run(&mut self, candidates: &[Candidate], order: &[usize], max: DVec2) -> Vec<bool> {
        let mut folded = vec![false; candidates.len()];
        for &ci in order {
            let c = &candidates[ci];
            let (a, b) = (self.island_of[c.f as usize], self.island_of[c.g as usize]);
            if a == b {
                // Both faces already in one island: the edge is a fold if the two copies of it coincide.
                folded[ci] = self.coincide(c);
                continue;
            }
            if self.try_join(c, max) {
                folded[ci] = true;
            }
        }
        folded
    }

    fn edge_points(&self, face: u32, corner: u32) -> (DVec2, DVec2) {
        let p = self.pos(face);
        (p[corner as usize], p[(corner as usize + 1) % p.len()])
    }

    fn coincide(&self, c: &Candidate) -> bool {
        let (fa, fb) = self.edge_points(c.f, c.cf);
        let (ga, gb) = self.edge_points(c.g, c.cg);
        let tol = 1e-7 * (1.0 + fa.distance(fb));
        fa.distance(gb) <= tol && fb.distance(ga) <= tol
    }

    fn try_join(&mut self, c: &Candidate, max: DVec2) -> bool {
        match self.check_join(c, max) {
            Some(j) => {
                self.apply_join(j);
                true
            }
            None => false,
        }
    }

    /// Whether the islands of the edge's two faces can join across it (no overlap, fitting the sheet); how.
    fn check_join(&mut self, c: &Candidate, max: DVec2) -> Option<Join> {
        let (ia, ib) = (self.island_of[c.f as usize], self.island_of[c.g as usize]);
        let (fa, fb) = self.edge_points(c.f, c.cf);
        let (ga, gb) = self.edge_points(c.g, c.cg);
        let size = |i: u32| {
            self.islands[i as usize]
                .as_ref()
                .map_or(0, |x| x.faces.len())
        };
        // Move the smaller island onto the larger one. Face g runs the edge from fb to fa.
        let (keep, moving, t) = if size(ia) >= size(ib) {
            (ia, ib, Rigid::align(ga, gb, fb, fa))
        } else {
            (ib, ia, Rigid::align(fa, fb, gb, ga))
        };
        let (Some(k), Some(m)) = (&self.islands[keep as usize], &self.islands[moving as usize])
        else {
            return None;
        };
        let key = (keep.min(moving), keep.max(moving), k.version, m.version);
        if self.failed.get(&key).copied().unwrap_or(0) >= 3 {
            return None;
        }
        // Size: the joined island must fit the sheet in some rotation.
        let moved_hull: Vec<DVec2> = m.hull.iter().map(|p| t.apply(*p)).collect();
        let mut bounds = k.bounds;
        for p in &moved_hull {
            bounds.add(*p);
        }
        let mut hull = None;
        let mut fit_angle = None;
        let size = bounds.size();
        let fits_as_is =
            (size.x <= max.x && size.y <= max.y) || (size.x <= max.y && size.y <= max.x);
        if !fits_as_is && size.length() > max.min_element() {
            let mut pts = k.hull.clone();
            pts.extend_from_slice(&moved_hull);
            let h = convex_hull(&pts);
            let e = extent_at(&h, k.fit_angle);
            if !(e.x <= max.x && e.y <= max.y) {
                let Some(angle) = fitting_angle(&h, max.x, max.y) else {
                    *self.failed.entry(key).or_insert(0) += 1;
                    return None;
                };
                fit_angle = Some(angle);
            }
            hull = Some(h);
        }
        // Overlap: every moved face against the faces of the kept island near it.
        let clash = overlaps(
            Faces {
                at: self.faces,
                shr: &self.shr,
            },
            k,
            m,
            &t,
            &mut self.scratch,
        );
        if clash {
            *self.failed.entry(key).or_insert(0) += 1;
            return None;
        }
        Some(Join {
            keep,
            moving,
            t,
            moved_hull,
            bounds,
            hull,
            fit_angle,
        })
    }

    /// Joins two islands as [`State::check_join`] found they can.
    fn apply_join(&mut self, j: Join) {
        let Join {
            keep,
            moving,
            t,
            moved_hull,
            bounds,
            hull,
            fit_angle,
        } = j;
        let Some(mut m) = self.islands[moving as usize].take() else {
            return;
        };
        let cell = self.cell;
        let Some(k) = self.islands[keep as usize].as_mut() else {
            self.islands[moving as usize] = Some(m);
            return;
        };
        for &h in &m.faces {
            let r = self.faces.range(h);
            for p in self.pos[r.clone()].iter_mut().chain(&mut self.shr[r]) {
                *p = t.apply(*p);
            }
            self.island_of[h as usize] = keep;
        }
        let grown = k.faces.len() + m.faces.len();
        if grown > SMALL_ISLAND {
            // Index the faces that are not indexed yet: all of them when the island first grows large.
            let new: Vec<u32> = if k.faces.len() <= SMALL_ISLAND {
                k.faces.iter().chain(&m.faces).copied().collect()
            } else {
                m.faces.clone()
            };
            for h in new {
                let b = Aabb::of(self.pos[self.faces.range(h)].iter().copied());
                for c in cells(&b, cell) {
                    k.grid.entry(c).or_default().push(h);
                }
            }
        }
        k.faces.append(&mut m.faces);
        match hull {
            Some(h) => {
                k.hull_len = h.len();
                k.hull = h;
            }
            None => {
                k.hull.extend_from_slice(&moved_hull);
                if k.hull.len() > 2 * k.hull_len.max(16) {
                    k.hull = convex_hull(&k.hull);
                    k.hull_len = k.hull.len();
                }
            }
        }
        k.bounds = bounds;
        // Versions are never used twice (an island put back by [`State::undo`] keeps its old one).
        self.next_version += 1;
        k.version = self.next_version;
        if let Some(a) = fit_angle {
            k.fit_angle = a;
        }
    }

    /// Whether the faces a join moves keep [`DISSOLVE_CLEARANCE`] from every face of the kept island that
    /// shares no vertex with them. The greedy join lets faces touch; the faces shared out from a small island
    /// are squeezed into the gaps along other islands' outlines, where touching outlines are common, so they
    /// are kept clear of them.
    fn clear(&self, j: &Join) -> bool {
        let (Some(k), Some(m)) = (
            &self.islands[j.keep as usize],
            &self.islands[j.moving as usize],
        ) else {
            return false;
        };
        let mut grown = Vec::new();
        for &h in &m.faces {
            let r = self.faces.range(h);
            let moved: Vec<DVec2> = self.pos[r.clone()].iter().map(|p| j.t.apply(*p)).collect();
            let centre = moved.iter().copied().sum::<DVec2>() / moved.len() as f64;
            grown.clear();
            grown.extend(
                moved
                    .iter()
                    .map(|p| *p + (*p - centre).normalize_or_zero() * DISSOLVE_CLEARANCE),
            );
            let b = Aabb::of(grown.iter().copied());
            let vh = &self.faces.verts[r];
            let near = |other: u32| {
                let ro = self.faces.range(other);
                let o = &self.pos[ro.clone()];
                !self.faces.verts[ro].iter().any(|v| vh.contains(v))
                    && !b.apart(&Aabb::of(o.iter().copied()))
                    && convex_overlap(&grown, o)
            };
            if k.faces.len() <= SMALL_ISLAND {
                if k.faces.iter().any(|&o| near(o)) {
                    return false;
                }
                continue;
            }
            for cell in cells(&b, self.cell) {
                if k.grid
                    .get(&cell)
                    .is_some_and(|l| l.iter().any(|&o| near(o)))
                {
                    return false;
                }
            }
        }
        true
    }

    /// What [`State::restore`] needs to put these islands and their faces back as they are now.
    fn snapshot(&self, slots: &[u32]) -> Snapshot {
        let mut faces = Vec::new();
        let mut corners = Vec::new();
        let mut saved = Vec::with_capacity(slots.len());
        for &s in slots {
            let isl = self.islands[s as usize].clone();
            if let Some(i) = &isl {
                for &f in &i.faces {
                    faces.push((f, self.island_of[f as usize]));
                    let r = self.faces.range(f);
                    corners.extend_from_slice(&self.pos[r.clone()]);
                    corners.extend_from_slice(&self.shr[r]);
                }
            }
            saved.push((s, isl));
        }
        Snapshot {
            slots: saved,
            faces,
            corners,
        }
    }

    fn restore(&mut self, snap: Snapshot) {
        // Every face of the snapshot's islands first leaves whatever island holds it now (the caller restores
        // snapshots newest first, so the islands they were taken into are put back too).
        for (s, isl) in snap.slots {
            self.islands[s as usize] = isl;
        }
        let mut at = 0;
        for (f, island) in snap.faces {
            self.island_of[f as usize] = island;
            let r = self.faces.range(f);
            let n = r.len();
            self.pos[r.clone()].copy_from_slice(&snap.corners[at..at + n]);
            self.shr[r].copy_from_slice(&snap.corners[at + n..at + 2 * n]);
            at += 2 * n;
        }
    }

    /// Tries to share out the faces of each small island among the islands around it: the island is taken
    /// apart into its faces, each face joins a neighbouring island across one of its edges where it fits
    /// (faces that joined let their neighbours follow), and what is left joins up again and tries the same.
    /// When every face found a place the island is gone; otherwise everything is put back as it was.
    /// Islands are tried smallest first; `rank` orders each face's edges (the attempt's priority).
    ///
    /// `folded` is updated: an edge with a face of a dissolved island is a fold exactly when a join was made
    /// across it.
    fn dissolve_small(
        &mut self,
        candidates: &[Candidate],
        rank: &[u32],
        max: DVec2,
        folded: &mut [bool],
    ) {
        let n = self.island_of.len();
        // Each face's candidate edges, best first.
        let mut of_face: Vec<Vec<u32>> = vec![Vec::new(); n];
        for (ci, c) in candidates.iter().enumerate() {
            of_face[c.f as usize].push(ci as u32);
            of_face[c.g as usize].push(ci as u32);
        }
        for list in &mut of_face {
            list.sort_unstable_by_key(|&ci| rank[ci as usize]);
        }
        let mut small: Vec<(usize, u32)> = self
            .islands
            .iter()
            .enumerate()
            .filter_map(|(i, isl)| {
                let isl = isl.as_ref()?;
                (isl.faces.len() <= DISSOLVE_MAX_FACES).then_some((isl.faces.len(), i as u32))
            })
            .collect();
        small.sort_unstable();
        let mut in_s = vec![false; n];
        for (_, slot) in small {
            let Some(isl) = self.islands[slot as usize].as_ref() else {
                continue;
            };
            if isl.faces.len() > DISSOLVE_MAX_FACES {
                continue;
            }
            let members = isl.faces.clone();
            for &f in &members {
                in_s[f as usize] = true;
            }
            let joined = self.dissolve(&members, &in_s, candidates, &of_face, max);
            for &f in &members {
                in_s[f as usize] = false;
            }
            if let Some(joined) = joined {
                for &f in &members {
                    for &ci in &of_face[f as usize] {
                        folded[ci as usize] = false;
                    }
                }
                for ci in joined {
                    folded[ci as usize] = true;
                }
            }
        }
    }

    /// [`State::dissolve_small`] for one island of faces `members` (marked in `in_s`): when it is gone, the
    /// edges joined across.
    fn dissolve(
        &mut self,
        members: &[u32],
        in_s: &[bool],
        candidates: &[Candidate],
        of_face: &[Vec<u32>],
        max: DVec2,
    ) -> Option<Vec<u32>> {
        let mut log: Vec<Snapshot> = Vec::new();
        let mut joined = Vec::new();
        // Take the island apart: every face an island of its own again, as laid flat at first.
        log.push(self.snapshot(&[self.island_of[members[0] as usize]]));
        let whole = self.island_of[members[0] as usize];
        self.islands[whole as usize] = None;
        for &f in members {
            let r = self.faces.range(f);
            self.pos[r.clone()].copy_from_slice(&self.faces.pos[r.clone()]);
            self.shr[r.clone()].copy_from_slice(&self.faces.shr[r]);
            self.island_of[f as usize] = f;
            self.islands[f as usize] = Some(Island::single(self.faces, f));
        }
        // An island made of the dissolved faces only.
        let own = |st: &State, i: u32| {
            st.islands[i as usize]
                .as_ref()
                .is_some_and(|isl| isl.faces.iter().all(|&f| in_s[f as usize]))
        };
        loop {
            let mut progress = false;
            // Out: a face of a piece of the dissolved island joins an island around it.
            for &f in members {
                let fi = self.island_of[f as usize];
                if !own(self, fi) {
                    continue;
                }
                for &ci in &of_face[f as usize] {
                    let c = &candidates[ci as usize];
                    let other = if c.f == f { c.g } else { c.f };
                    let oi = self.island_of[other as usize];
                    if oi == fi || own(self, oi) {
                        continue;
                    }
                    if let Some(j) = self.check_join(c, max).filter(|j| self.clear(j)) {
                        log.push(self.snapshot(&[j.keep, j.moving]));
                        self.apply_join(j);
                        joined.push(ci);
                        progress = true;
                        break;
                    }
                }
            }
            if !members
                .iter()
                .any(|&f| own(self, self.island_of[f as usize]))
            {
                return Some(joined);
            }
            if progress {
                continue;
            }
            // Together: the pieces left join one another, then try to go out again.
            for &f in members {
                for &ci in &of_face[f as usize] {
                    let c = &candidates[ci as usize];
                    let (a, b) = (self.island_of[c.f as usize], self.island_of[c.g as usize]);
                    if a == b || !in_s[c.f as usize] || !in_s[c.g as usize] {
                        continue;
                    }
                    if !own(self, a) || !own(self, b) {
                        continue;
                    }
                    if let Some(j) = self.check_join(c, max).filter(|j| self.clear(j)) {
                        log.push(self.snapshot(&[j.keep, j.moving]));
                        self.apply_join(j);
                        joined.push(ci);
                        progress = true;
                    }
                }
            }
            if !progress {
                break;
            }
        }
        // Some faces found no place: everything back as it was, newest first.
        while let Some(snap) = log.pop() {
            self.restore(snap);
        }
        // The faces' own slots, filled when the island was taken apart, were empty before.
        for &f in members {
            if f != whole {
                self.islands[f as usize] = None;
            }
        }
        None
    }

    fn into_islands(self, mesh: &Mesh, twins: &Twins) -> Vec<FlatIsland> {
        let mut out: Vec<FlatIsland> = Vec::new();
        let (at, pos) = (self.faces, &self.pos);
        let pos = |f: u32| &pos[at.range(f)];
        for isl in self.islands.into_iter().flatten() {
            let mut faces = isl.faces;
            faces.sort_unstable();
            let corners = faces.iter().map(|&f| pos(f).to_vec()).collect();
            let loops = boundary::loops(mesh, &faces, |f, c| pos(f)[c as usize], twins);
            out.push(FlatIsland {
                faces,
                corners,
                loops,
            });
        }
        out.sort_by_key(|i| i.faces[0]);
        out
    }
}

/// The grid cells a box covers.
fn cells(b: &Aabb, cell: f64) -> impl Iterator<Item = Cell> {
    b.cells(cell)
}
