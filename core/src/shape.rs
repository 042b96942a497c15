//! From flat islands to cuttable shapes: the outline with its glue tabs, holes, fold scores and the pattern's
//! face and edge records, in an island's own page frame (y down, before placement on a sheet).

use crate::geom::{signed_area2, Aabb, Rigid};
use crate::mesh::Mesh;
use crate::pattern::{Edge, EdgeKind, JointKind, Warning};
use crate::tabs::{fit_tab, Obstacles, TabFit};
use crate::unfold::{EdgeClass, FlatIsland, HalfEdge, Unfolding};
use glam::DVec2;
use std::collections::HashMap;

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
}

impl Shape {
    /// Moves every point of the shape.
    pub fn transform(&mut self, t: &Rigid) {
        let f = |p: &mut DVec2| *p = t.apply(*p);
        self.outline.iter_mut().for_each(f);
        self.holes.iter_mut().flatten().for_each(f);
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
}

/// Consecutive seam edges along a boundary join one tab run (and one seam label) while they turn less than this.
const RUN_TURN_DEG: f64 = 20.0;

/// The boundaries of all islands: where each boundary half-edge is, what is across it.
struct Boundaries<'a> {
    unfolding: &'a Unfolding,
    mesh: &'a Mesh,
    edge_of: HashMap<(u32, u32), usize>,
    /// Island, loop and index of every boundary half-edge.
    pos: HashMap<(u32, u32), (usize, usize, usize)>,
}

impl<'a> Boundaries<'a> {
    fn new(mesh: &'a Mesh, unfolding: &'a Unfolding) -> Self {
        let mut edge_of = HashMap::new();
        for (i, e) in unfolding.edges.iter().enumerate() {
            for s in &e.sides {
                edge_of.insert(*s, i);
            }
        }
        let mut pos = HashMap::new();
        for (ii, isl) in unfolding.islands.iter().enumerate() {
            for (l, lp) in isl.loops.iter().enumerate() {
                for (k, h) in lp.iter().enumerate() {
                    pos.insert((h.face, h.corner), (ii, l, k));
                }
            }
        }
        Boundaries {
            unfolding,
            mesh,
            edge_of,
            pos,
        }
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

    /// Seam labels per edge: one number for each smooth run of seam edges between the same two pieces.
    fn labels(&self) -> Vec<usize> {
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
                    }
                    current = label[e];
                }
            }
        }
        label
    }
}

/// Builds every island's shape; seams are numbered along the islands' boundaries.
pub fn build(
    mesh: &Mesh,
    unfolding: &Unfolding,
    options: &ShapeOptions,
) -> (Vec<Shape>, Vec<Warning>) {
    let mut warnings = Vec::new();
    let bounds = Boundaries::new(mesh, unfolding);
    let seam_label = bounds.labels();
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
    sizes.sort_by(f64::total_cmp);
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
    for lp in &isl.loops {
        let n = lp.len();
        let k0 = bd.start_of(lp);
        let mut ring = Vec::with_capacity(n);
        let mut k = k0;
        while k < k0 + n {
            let h = &lp[k % n];
            if !bd.is_seam(h) || options.tab_height <= 0.0 {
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
                if !bd.continues(prev, next) || seam_label[bd.edge(next)] != label {
                    break;
                }
                base.push(end(next));
                len += point(next).distance(end(next));
                count += 1;
            }
            let fit = fit_tab(&base, options.tab_height, &mut obstacles);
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
        rings.push(ring);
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
    let holes: Vec<Vec<DVec2>> = rings.collect();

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
                        joint: Some(JointKind::GlueTab),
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
                        joint: Some(JointKind::Plain),
                        mate: None,
                        label: None,
                    });
                }
            }
        }
    }
    neighbours.sort_by_key(|n| n.0);
    Shape {
        id,
        outline,
        holes,
        scores,
        draws: Vec::new(),
        faces,
        edges,
        neighbours,
        tabs,
    }
}

/// Largest and smallest label heights, mm.
const LABEL_MAX_MM: f64 = 3.0;
const LABEL_MIN_MM: f64 = 1.2;
const NAME_MAX_MM: f64 = 6.0;

/// The seam numbers on their tabs and the piece's name on its largest face, as single-stroke draw paths that
/// stay inside the tab or face (so they never cross a cut or a score).
fn labels(shape: &Shape) -> Vec<Vec<DVec2>> {
    use crate::text::{box_inside_polygon, stroke_text, text_box, Align};
    let arr = |p: DVec2| [p.x, p.y];
    let mut out = Vec::new();
    let mut place = |text: &str, centre: DVec2, mut angle: f64, max_h: f64, area: &[DVec2]| {
        // Keep text upright on the page.
        if angle.cos() < -1e-9 {
            angle += std::f64::consts::PI;
        }
        let poly: Vec<[f64; 2]> = area.iter().map(|p| arr(*p)).collect();
        let mut h = max_h;
        while h >= LABEL_MIN_MM {
            let corners = text_box(text, arr(centre), h, angle, Align::Middle);
            if box_inside_polygon(&corners, &poly) {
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
