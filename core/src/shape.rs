//! From flat islands to cuttable shapes: the outline with its glue tabs, holes, fold scores and the pattern's
//! face and edge records, in an island's own page frame (y down, before placement on a sheet).

use crate::geom::{signed_area2, Aabb, Rigid};
use crate::mesh::Mesh;
use crate::pattern::{Edge, EdgeKind, JointKind, Warning};
use crate::tabs::{fit_tab, Obstacles, TabFit};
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

/// Builds every island's shape; the seam labels are numbered in edge order.
pub fn build(
    mesh: &Mesh,
    unfolding: &Unfolding,
    options: &ShapeOptions,
) -> (Vec<Shape>, Vec<Warning>) {
    let mut warnings = Vec::new();
    // Seam numbers, in edge order.
    let mut seam_label = vec![0usize; unfolding.edges.len()];
    let mut n = 0;
    for (i, e) in unfolding.edges.iter().enumerate() {
        if e.class == EdgeClass::Seam {
            n += 1;
            seam_label[i] = n;
        }
    }
    // Which edge each half-edge is.
    let mut edge_of: std::collections::HashMap<(u32, u32), usize> =
        std::collections::HashMap::new();
    for (i, e) in unfolding.edges.iter().enumerate() {
        for s in &e.sides {
            edge_of.insert(*s, i);
        }
    }
    let names: Vec<String> = (0..unfolding.islands.len()).map(piece_name).collect();
    let mut shapes = Vec::with_capacity(unfolding.islands.len());
    for (ii, isl) in unfolding.islands.iter().enumerate() {
        let mut shape = island_shape(
            mesh,
            unfolding,
            ii,
            isl,
            &names,
            &seam_label,
            &edge_of,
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
        shapes.push(shape);
    }
    (shapes, warnings)
}

#[allow(clippy::too_many_arguments)]
fn island_shape(
    mesh: &Mesh,
    unfolding: &Unfolding,
    ii: usize,
    isl: &FlatIsland,
    names: &[String],
    seam_label: &[usize],
    edge_of: &std::collections::HashMap<(u32, u32), usize>,
    options: &ShapeOptions,
    warnings: &mut Vec<Warning>,
) -> Shape {
    let id = names[ii].clone();
    let local = |f: u32| unfolding.place[f as usize].1 as usize;
    let point = |h: &HalfEdge| isl.corners[local(h.face)][h.corner as usize];
    let end = |h: &HalfEdge| {
        let c = &isl.corners[local(h.face)];
        c[(h.corner as usize + 1) % c.len()]
    };
    // Obstacles for tabs: the island's faces.
    let size = isl.bounds().size().max_element().max(1.0);
    let mut obstacles = Obstacles::new((size / 32.0).max(options.tab_height));
    for c in &isl.corners {
        obstacles.add(c);
    }
    let (mut shortened, mut dropped) = (0usize, 0usize);
    let mut scores = Vec::new();
    let mut rings: Vec<Vec<DVec2>> = Vec::new();
    for lp in &isl.loops {
        let mut ring = Vec::with_capacity(lp.len());
        for h in lp {
            ring.push(point(h));
            let e = edge_of[&(h.face, h.corner)];
            if unfolding.edges[e].class != EdgeClass::Seam || options.tab_height <= 0.0 {
                continue;
            }
            let (p, q) = (point(h), end(h));
            let fit = fit_tab(p, q, options.tab_height, &mut obstacles);
            match fit {
                TabFit::Full(t) | TabFit::Shortened(t) => {
                    if matches!(fit, TabFit::Shortened(_)) {
                        shortened += 1;
                    }
                    ring.push(t[1]);
                    ring.push(t[2]);
                    scores.push(vec![p, q]);
                }
                TabFit::Dropped => dropped += 1,
            }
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
    }
}

fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}
