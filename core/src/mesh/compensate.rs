//! Cavity compensation: offset the surface outward so the cast comes out the size of the model.
//!
//! The mesh is the cavity to cast; the paper sits outside it. The pattern's `xyz` are the paper's mid-surface,
//! so the paper's inner face lies half a thickness inside them, and the wax coat another layer further in. To
//! keep the cavity the model's size, every face plane moves outward (along its outward normal) by half the
//! material's thickness plus the wax coat.
//!
//! Each vertex is refitted to the least-squares intersection of its faces' moved planes: with `n_i` the unit
//! normals and `d_i` the offsets, the displacement `δ` solves `(Σ n_i n_iᵀ) δ = Σ d_i n_i`. Directions in which
//! the normals do not constrain the vertex (a flat or a cylindrical neighbourhood) get no displacement (the
//! minimum-norm solution); an ill-conditioned fit that would move the vertex more than [`MAX_STRETCH`] times
//! its offset falls back to the offset along the mean normal. A vertex with three faces lands exactly on all
//! three planes; where more faces meet, a polygon that is then non-planar by more than [`PLANAR_MM`] is split
//! into triangles (each part keeps the face's `source`).
//!
//! Where the full offset would turn faces over (concave details finer than the offset, slivers, folds tighter
//! than the paper), the surface is offset as much as the geometry allows: each vertex moves a fraction of its
//! displacement, halved around every face that turns over or shrinks to a sliver until none does (at worst a
//! vertex stays where it was, and the unmoved surface turns nothing over). [`Compensation`] says how much of the
//! surface got less than the full offset and by how much.

use super::{Mesh, MeshFace};
use crate::fast_hash::FastMap;
use glam::{DMat3, DVec3};

/// Largest displacement of a vertex, as a multiple of its largest face offset.
pub const MAX_STRETCH: f64 = 4.0;
/// A compensated polygon whose corners leave its best plane by more than this (mm) is split into triangles.
pub const PLANAR_MM: f64 = 0.002;

/// What compensation did.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensation {
    /// Enclosed volume of the model, mm³ (open borders closed by flat lids).
    pub model_volume: f64,
    /// Enclosed volume of the compensated surface, mm³.
    pub cavity_volume: f64,
    /// Largest face offset, mm.
    pub max_offset: f64,
    /// Polygons split into triangles because their corners no longer shared a plane.
    pub split_faces: usize,
    /// Vertices whose fit was ill-conditioned and fell back to the mean normal.
    pub fallbacks: usize,
    /// Faces that would have turned over (their normal pointing inward) with the full offset: concave details
    /// smaller than the offset. They were given less (see `reduced_faces`); none is turned over in the result.
    pub flipped: usize,
    /// Faces that got less than their full offset (a corner moved less than all the way).
    pub reduced_faces: usize,
    /// Their share of the surface's area, 0–1.
    pub reduced_share: f64,
    /// The largest shortfall: how much less than its offset a face moved outward, mm (0 when all got it).
    pub max_shortfall: f64,
}

/// A face whose area falls under this share of its area before the offset counts as collapsing (a sliver the
/// offset squeezes), like one that turns over.
const MIN_AREA_RATIO: f64 = 0.2;

/// Rounds of halving the displacements around faces that turn over, before those vertices stay put.
const REDUCE_ROUNDS: usize = 12;

/// Offsets every face outward by `offsets[face]` mm and refits the vertices, as far as the geometry allows; the
/// mesh keeps its vertex indices (and so `input_vertex` and `conflict_edges`).
pub fn compensate(mesh: &Mesh, offsets: &[f64]) -> (Mesh, Compensation) {
    let (full, fallbacks) = displacements(mesh, offsets);
    let (positions, scale, flipped) = limit(mesh, &full);
    let mut faces = Vec::with_capacity(mesh.faces.len());
    let mut split_faces = 0;
    for f in &mesh.faces {
        if f.verts.len() > 3 && !planar(&positions, &f.verts) {
            split_faces += 1;
            for i in 1..f.verts.len() - 1 {
                faces.push(MeshFace {
                    verts: vec![f.verts[0], f.verts[i], f.verts[i + 1]],
                    ..f.clone()
                });
            }
        } else {
            faces.push(f.clone());
        }
    }
    // Shortfall per face: its offset less how far its corners moved along its normal, on average.
    let (mut reduced_faces, mut reduced_area, mut total_area, mut max_shortfall) =
        (0, 0.0, 0.0, 0.0f64);
    for (fi, f) in mesh.faces.iter().enumerate() {
        let area = mesh.face_area(fi);
        total_area += area;
        if f.verts.iter().all(|&v| scale[v as usize] >= 1.0) {
            continue;
        }
        reduced_faces += 1;
        reduced_area += area;
        let n0 = mesh.normal(fi);
        let moved = f
            .verts
            .iter()
            .map(|&v| (positions[v as usize] - mesh.positions[v as usize]).dot(n0))
            .sum::<f64>()
            / f.verts.len() as f64;
        let wanted = offsets.get(fi).copied().unwrap_or(0.0);
        max_shortfall = max_shortfall.max(wanted - moved);
    }
    let model_volume = volume(mesh);
    let out = Mesh {
        file: mesh.file.clone(),
        positions,
        faces,
        groups: mesh.groups.clone(),
        materials: mesh.materials.clone(),
        input_vertex: mesh.input_vertex.clone(),
        input_faces: mesh.input_faces,
        scale: mesh.scale,
        conflict_edges: mesh.conflict_edges.clone(),
    };
    let report = Compensation {
        model_volume,
        cavity_volume: volume(&out),
        max_offset: offsets.iter().fold(0.0f64, |m, d| m.max(*d)),
        split_faces,
        fallbacks,
        flipped,
        reduced_faces,
        reduced_share: if total_area > 0.0 {
            reduced_area / total_area
        } else {
            0.0
        },
        max_shortfall: max_shortfall.max(0.0),
    };
    (out, report)
}

/// Whether face `f` (unit normal `n0` before the offset, area `a0`) is turned over or squeezed to a sliver with
/// its corners at `positions`.
fn collapses(mesh: &Mesh, f: usize, positions: &[DVec3], n0: DVec3, a0: f64) -> bool {
    if n0 == DVec3::ZERO {
        return false;
    }
    let nn = super::newell_at(positions, &mesh.faces[f].verts);
    // Newell's vector is twice the area times the normal: its part along the old normal is the area that faces
    // the old way.
    nn.dot(n0) * 0.5 <= MIN_AREA_RATIO * a0
}

/// The vertices moved by a fraction of their full displacements: 1 everywhere, halved around every face that
/// collapses, for [`REDUCE_ROUNDS`] rounds, then 0 for what still collapses. Returns the positions, each
/// vertex's fraction and how many faces collapsed with the full offset.
fn limit(mesh: &Mesh, full: &[DVec3]) -> (Vec<DVec3>, Vec<f64>, usize) {
    let n = mesh.positions.len();
    let normals: Vec<DVec3> = (0..mesh.faces.len()).map(|f| mesh.normal(f)).collect();
    let areas: Vec<f64> = (0..mesh.faces.len()).map(|f| mesh.face_area(f)).collect();
    let mut scale = vec![1.0f64; n];
    let place = |v: usize, scale: &[f64]| mesh.positions[v] + full[v] * scale[v];
    let mut positions: Vec<DVec3> = (0..n).map(|v| place(v, &scale)).collect();
    // Faces that collapsed before the original surface did (a degenerate face of the input) are not ours to fix.
    let broken: Vec<bool> = (0..mesh.faces.len())
        .map(|f| collapses(mesh, f, &mesh.positions, normals[f], areas[f]))
        .collect();
    let fails = |f: usize, positions: &[DVec3]| {
        !broken[f] && collapses(mesh, f, positions, normals[f], areas[f])
    };
    let mut failing: Vec<usize> = (0..mesh.faces.len())
        .filter(|&f| fails(f, &positions))
        .collect();
    let flipped = failing.len();
    if failing.is_empty() {
        return (positions, scale, flipped);
    }
    // The faces around each vertex: after a round only the faces at a vertex that moved can change.
    let mut start = vec![0u32; n + 1];
    for f in &mesh.faces {
        for &v in &f.verts {
            start[v as usize + 1] += 1;
        }
    }
    for v in 0..n {
        start[v + 1] += start[v];
    }
    let mut fill = start.clone();
    let mut around = vec![0u32; start[n] as usize];
    for (fi, f) in mesh.faces.iter().enumerate() {
        for &v in &f.verts {
            around[fill[v as usize] as usize] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    let mut touched = vec![false; n];
    let mut seen = vec![false; mesh.faces.len()];
    let mut round = 0;
    while !failing.is_empty() {
        let factor = if round < REDUCE_ROUNDS { 0.5 } else { 0.0 };
        let mut moved: Vec<usize> = Vec::new();
        for &f in &failing {
            for &v in &mesh.faces[f].verts {
                let s = &mut scale[v as usize];
                *s = if *s < 0.01 { 0.0 } else { *s * factor };
                if !touched[v as usize] {
                    touched[v as usize] = true;
                    moved.push(v as usize);
                }
            }
        }
        // Every failing face has its corners among `moved`, so the faces around them are all that may fail now.
        let mut check: Vec<usize> = Vec::new();
        for &v in &moved {
            touched[v] = false;
            positions[v] = place(v, &scale);
            for &f in &around[start[v] as usize..start[v + 1] as usize] {
                if !seen[f as usize] {
                    seen[f as usize] = true;
                    check.push(f as usize);
                }
            }
        }
        check.sort_unstable();
        for &f in &check {
            seen[f] = false;
        }
        failing = check
            .into_iter()
            .filter(|&f| fails(f, &positions))
            .collect();
        round += 1;
        if round > REDUCE_ROUNDS + 64 {
            // Cannot happen (every vertex reaches 0, where nothing collapses that did not before), but never loop.
            break;
        }
    }
    (positions, scale, flipped)
}

/// The volume the surface would enclose offset by `offsets[face]` mm (see [`compensate`]), without making the
/// offset mesh: the same number as `volume(&compensate(mesh, offsets).0)` (the triangles a split polygon
/// becomes are the fan [`volume`] sums over anyway).
pub fn offset_volume(mesh: &Mesh, offsets: &[f64]) -> f64 {
    let (full, _) = displacements(mesh, offsets);
    volume_at(mesh, &limit(mesh, &full).0)
}

/// Each vertex's full displacement, refitted to its faces' planes moved by `offsets`, and how many vertices fell
/// back to the mean normal.
fn displacements(mesh: &Mesh, offsets: &[f64]) -> (Vec<DVec3>, usize) {
    let n = mesh.positions.len();
    let mut a = vec![DMat3::ZERO; n];
    let mut b = vec![DVec3::ZERO; n];
    let mut sum_n = vec![DVec3::ZERO; n];
    let mut max_d = vec![0.0f64; n];
    for (fi, f) in mesh.faces.iter().enumerate() {
        let nrm = mesh.normal(fi);
        let d = offsets.get(fi).copied().unwrap_or(0.0);
        if nrm == DVec3::ZERO {
            continue;
        }
        let outer = DMat3::from_cols(nrm * nrm.x, nrm * nrm.y, nrm * nrm.z);
        for &v in &f.verts {
            let v = v as usize;
            a[v] += outer;
            b[v] += nrm * d;
            sum_n[v] += nrm;
            max_d[v] = max_d[v].max(d.abs());
        }
    }
    let mut moves = vec![DVec3::ZERO; n];
    let mut fallbacks = 0;
    for v in 0..n {
        if max_d[v] == 0.0 {
            continue;
        }
        let delta = match solve_min_norm(a[v], b[v]) {
            Some(d) if d.length() <= MAX_STRETCH * max_d[v] => d,
            _ => {
                fallbacks += 1;
                let m = sum_n[v].normalize_or_zero();
                m * (b[v].dot(m) / a[v].mul_vec3(m).dot(m).max(1e-12))
                    .clamp(-MAX_STRETCH * max_d[v], MAX_STRETCH * max_d[v])
            }
        };
        moves[v] = delta;
    }
    (moves, fallbacks)
}

/// The minimum-norm least-squares solution of `a x = b` for a symmetric positive semi-definite `a`: directions
/// with an eigenvalue under 1e-3 of the largest are left out. None when `a` is zero.
fn solve_min_norm(a: DMat3, b: DVec3) -> Option<DVec3> {
    let (vals, vecs) = sym_eigen(a);
    let top = vals.iter().fold(0.0f64, |m, v| m.max(*v));
    if top <= 0.0 {
        return None;
    }
    let mut x = DVec3::ZERO;
    for i in 0..3 {
        if vals[i] > 1e-3 * top {
            x += vecs[i] * (vecs[i].dot(b) / vals[i]);
        }
    }
    Some(x)
}

/// Eigenvalues and unit eigenvectors of a symmetric 3×3 matrix (cyclic Jacobi rotations).
fn sym_eigen(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m.to_cols_array_2d();
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..32 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (rp, rq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * rp[k] - s * rq[k];
                a[q][k] = s * rp[k] + c * rq[k];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let col = |i: usize| DVec3::new(v[0][i], v[1][i], v[2][i]);
    ([a[0][0], a[1][1], a[2][2]], [col(0), col(1), col(2)])
}

/// Whether a polygon's corners lie within [`PLANAR_MM`] of its Newell plane.
fn planar(positions: &[DVec3], verts: &[u32]) -> bool {
    let pts: Vec<DVec3> = verts.iter().map(|&v| positions[v as usize]).collect();
    let nrm = super::newell(&pts).normalize_or_zero();
    let c = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
    pts.iter().all(|p| (*p - c).dot(nrm).abs() <= PLANAR_MM)
}

/// The volume a mesh encloses, mm³: the divergence theorem over its faces, with every open border loop closed
/// by a fan around the loop's centroid (a cup's opening gets a lid). Positive when faces wind outward.
pub fn volume(mesh: &Mesh) -> f64 {
    volume_at(mesh, &mesh.positions)
}

/// [`volume`] of the mesh's faces with the vertices at `positions`.
fn volume_at(mesh: &Mesh, positions: &[DVec3]) -> f64 {
    let p = positions;
    let mut vol = 0.0;
    let mut directed: FastMap<(u32, u32), usize> = FastMap::default();
    for f in &mesh.faces {
        let k = f.verts.len();
        for i in 1..k.saturating_sub(1) {
            let (a, b, c) = (
                p[f.verts[0] as usize],
                p[f.verts[i] as usize],
                p[f.verts[i + 1] as usize],
            );
            vol += a.dot(b.cross(c));
        }
        for i in 0..k {
            *directed
                .entry((f.verts[i], f.verts[(i + 1) % k]))
                .or_default() += 1;
        }
    }
    // Border half-edges: used once, with no opposite. Each lid edge runs the other way.
    let mut next: std::collections::BTreeMap<u32, u32> = std::collections::BTreeMap::new();
    for (&(a, b), &count) in &directed {
        if count == 1 && !directed.contains_key(&(b, a)) {
            next.insert(b, a);
        }
    }
    while let Some((&start, _)) = next.iter().next() {
        let mut loop_ = vec![start];
        let mut cur = start;
        while let Some(n) = next.remove(&cur) {
            if n == start {
                break;
            }
            loop_.push(n);
            cur = n;
        }
        if loop_.len() < 3 {
            continue;
        }
        let c = loop_.iter().map(|&v| p[v as usize]).sum::<DVec3>() / loop_.len() as f64;
        for i in 0..loop_.len() {
            let (a, b) = (
                p[loop_[i] as usize],
                p[loop_[(i + 1) % loop_.len()] as usize],
            );
            vol += c.dot(a.cross(b));
        }
    }
    vol / 6.0
}
