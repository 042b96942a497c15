//! The boundary loops of an island, found by walking around each vertex across fold edges.

use super::{EdgeClass, MeshEdge};
use crate::geom::signed_area2;
use crate::mesh::Mesh;
use glam::DVec2;

/// The edge of a face from corner `corner` to the next corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct HalfEdge {
    /// The face.
    pub face: u32,
    /// The corner the edge starts at.
    pub corner: u32,
}

/// For every half-edge, the half-edge on the other side of a fold (or none).
pub(super) struct Twins {
    offset: Vec<u32>,
    twin: Vec<Option<HalfEdge>>,
}

impl Twins {
    pub(super) fn new(mesh: &Mesh, edges: &[MeshEdge]) -> Twins {
        let mut offset = Vec::with_capacity(mesh.faces.len() + 1);
        let mut total = 0u32;
        for f in &mesh.faces {
            offset.push(total);
            total += f.verts.len() as u32;
        }
        offset.push(total);
        let mut twin = vec![None; total as usize];
        for e in edges {
            if e.class == EdgeClass::Fold && e.sides.len() == 2 {
                let (a, b) = (e.sides[0], e.sides[1]);
                twin[(offset[a.0 as usize] + a.1) as usize] = Some(HalfEdge {
                    face: b.0,
                    corner: b.1,
                });
                twin[(offset[b.0 as usize] + b.1) as usize] = Some(HalfEdge {
                    face: a.0,
                    corner: a.1,
                });
            }
        }
        Twins { offset, twin }
    }

    pub(super) fn of(&self, h: HalfEdge) -> Option<HalfEdge> {
        self.twin[(self.offset[h.face as usize] + h.corner) as usize]
    }
}

/// The boundary loops of the island made of `faces`: the outer loop first (counter-clockwise), then holes.
pub(super) fn loops(
    mesh: &Mesh,
    faces: &[u32],
    pos: impl Fn(u32, u32) -> DVec2,
    twins: &Twins,
) -> Vec<Vec<HalfEdge>> {
    let corners = |f: u32| mesh.faces[f as usize].verts.len() as u32;
    let mut boundary: Vec<HalfEdge> = Vec::new();
    for &f in faces {
        for c in 0..corners(f) {
            let h = HalfEdge { face: f, corner: c };
            if twins.of(h).is_none() {
                boundary.push(h);
            }
        }
    }
    boundary.sort_unstable();
    let mut used = vec![false; boundary.len()];
    let index = |h: HalfEdge| boundary.binary_search(&h).ok();
    let next = |h: HalfEdge| -> HalfEdge {
        let mut cur = HalfEdge {
            face: h.face,
            corner: (h.corner + 1) % corners(h.face),
        };
        // Turn around the end vertex across folds until a boundary edge comes.
        for _ in 0..100_000 {
            match twins.of(cur) {
                None => return cur,
                Some(t) => {
                    cur = HalfEdge {
                        face: t.face,
                        corner: (t.corner + 1) % corners(t.face),
                    }
                }
            }
        }
        cur
    };
    let mut out: Vec<Vec<HalfEdge>> = Vec::new();
    for start in 0..boundary.len() {
        if used[start] {
            continue;
        }
        let mut lp = Vec::new();
        let mut h = boundary[start];
        while let Some(i) = index(h) {
            if used[i] {
                break;
            }
            used[i] = true;
            lp.push(h);
            h = next(h);
        }
        out.push(lp);
    }
    let point = |h: &HalfEdge| pos(h.face, h.corner);
    let area = |l: &Vec<HalfEdge>| signed_area2(&l.iter().map(point).collect::<Vec<_>>());
    // The outer loop has the largest (positive) area.
    if let Some(outer) =
        (0..out.len()).max_by(|&a, &b| area(&out[a]).total_cmp(&area(&out[b])).then(b.cmp(&a)))
    {
        out.swap(0, outer);
    }
    out
}
