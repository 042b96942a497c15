//! The cross-section of a mesh in an axis plane, as closed loops in the plane's own coordinates.
//!
//! A vertex exactly on the plane counts as above it (symbolic perturbation), so every face meets the plane in
//! zero or two edge crossings and no segment is counted twice. Segments are chained by the mesh edge they
//! cross, not by comparing coordinates, so the loops close exactly.

use super::region::P2;
use crate::mesh::Mesh;
use crate::pattern::Axis;
use std::collections::BTreeMap;

/// The model axes `(u, v)` of an axis plane's 2D frame: X planes use (y, z), Y planes (x, z), Z planes (x, y).
pub fn frame(axis: Axis) -> (usize, usize) {
    match axis {
        Axis::X => (1, 2),
        Axis::Y => (0, 2),
        Axis::Z => (0, 1),
    }
}

/// The index of an axis.
pub fn index(axis: Axis) -> usize {
    match axis {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::Z => 2,
    }
}

/// A cross-section: closed loops, and the chains that could not close (an open mesh) closed straight.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Section {
    /// The loops, in the plane's (u, v) frame.
    pub loops: Vec<Vec<P2>>,
    /// How many of them were open chains closed with a straight segment.
    pub closed_open_chains: usize,
}

/// Slices the mesh by the plane `axis = offset`.
pub fn slice(mesh: &Mesh, axis: Axis, offset: f64) -> Section {
    let a = index(axis);
    let (iu, iv) = frame(axis);
    let above: Vec<bool> = mesh
        .positions
        .iter()
        .map(|p| p[a] - offset >= 0.0)
        .collect();
    let mut point: BTreeMap<(u32, u32), P2> = BTreeMap::new();
    let mut segments: Vec<[(u32, u32); 2]> = Vec::new();
    for f in &mesh.faces {
        let n = f.verts.len();
        let mut hits = Vec::new();
        for k in 0..n {
            let (p, q) = (f.verts[k], f.verts[(k + 1) % n]);
            if above[p as usize] != above[q as usize] {
                let key = (p.min(q), p.max(q));
                point.entry(key).or_insert_with(|| {
                    let (x, y) = (
                        mesh.positions[key.0 as usize],
                        mesh.positions[key.1 as usize],
                    );
                    let (dx, dy) = (x[a] - offset, y[a] - offset);
                    let t = dx / (dx - dy);
                    [x[iu] + t * (y[iu] - x[iu]), x[iv] + t * (y[iv] - x[iv])]
                });
                hits.push(key);
            }
        }
        for pair in hits.chunks(2) {
            if let [s, e] = pair {
                segments.push([*s, *e]);
            }
        }
    }
    // Chain segments through their shared edge keys.
    let mut at: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
    for (i, s) in segments.iter().enumerate() {
        at.entry(s[0]).or_default().push(i);
        at.entry(s[1]).or_default().push(i);
    }
    let mut used = vec![false; segments.len()];
    let mut out = Section::default();
    let next_from = |key: (u32, u32), used: &[bool]| -> Option<usize> {
        at.get(&key)?.iter().copied().find(|&j| !used[j])
    };
    for start in 0..segments.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let mut keys = vec![segments[start][0], segments[start][1]];
        let mut closed = false;
        // Forward.
        loop {
            let last = keys[keys.len() - 1];
            if last == keys[0] && keys.len() > 2 {
                keys.pop();
                closed = true;
                break;
            }
            match next_from(last, &used) {
                Some(j) => {
                    used[j] = true;
                    let s = segments[j];
                    keys.push(if s[0] == last { s[1] } else { s[0] });
                }
                None => break,
            }
        }
        if !closed {
            // Backward from the start, for an open chain.
            while let Some(j) = next_from(keys[0], &used) {
                used[j] = true;
                let s = segments[j];
                keys.insert(0, if s[0] == keys[0] { s[1] } else { s[0] });
            }
            out.closed_open_chains += 1;
        }
        let mut pts: Vec<P2> = Vec::with_capacity(keys.len());
        for k in &keys {
            let p = point[k];
            if pts
                .last()
                .is_none_or(|q: &P2| (q[0] - p[0]).hypot(q[1] - p[1]) > 1e-9)
            {
                pts.push(p);
            }
        }
        while pts.len() > 1 && {
            let (a, b) = (pts[0], pts[pts.len() - 1]);
            (a[0] - b[0]).hypot(a[1] - b[1]) <= 1e-9
        } {
            pts.pop();
        }
        if pts.len() >= 3 {
            out.loops.push(pts);
        } else if !closed {
            out.closed_open_chains -= 1;
        }
    }
    out
}
