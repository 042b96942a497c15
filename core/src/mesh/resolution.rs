//! Face resolution: simplify a dense mesh (quadric error decimation) or refine a coarse one before unfolding.
//!
//! [`simplify`] triangulates the faces and decimates them with meshoptimizer's quadric simplifier, one region
//! of equal group and material at a time with its border locked, so the mesh's open borders and the boundaries
//! between groups and materials stay exactly where they were (and regions still meet edge to edge). Vertices
//! named by the user's seams are locked too. The simplifier keeps a subset of the input's vertices, so every
//! corner lies on the input surface; the surfaces between the corners are measured by [`deviation`].
//!
//! [`subdivide`] splits every polygon without moving the surface: a triangle into four by its edge midpoints,
//! any other polygon into one quadrilateral per corner (corner, edge midpoints, centroid), so faces stay
//! planar and convex and the mesh stays watertight.
//!
//! The resulting mesh numbers its faces afresh: `source` is the face's index in the resolved mesh.

use super::{Mesh, MeshFace};
use glam::DVec3;
use std::collections::{BTreeMap, HashMap};

/// The face count that gives faces of about `size` mm across (equilateral triangles of that side).
pub fn faces_for_facet_size(mesh: &Mesh, size: f64) -> usize {
    let tri = 3f64.sqrt() / 4.0 * size * size;
    ((mesh.area() / tri.max(1e-12)).ceil() as usize).max(4)
}

/// The number of triangles a mesh's faces make.
pub fn triangle_count(mesh: &Mesh) -> usize {
    mesh.faces.iter().map(|f| f.verts.len() - 2).sum()
}

/// Decimates the mesh to at most about `target` triangles; `locked` vertices stay. Returns the simplified
/// mesh (all triangles). A region whose locked border leaves too few collapsible vertices keeps more.
pub fn simplify(mesh: &Mesh, target: usize, locked: &[u32]) -> Mesh {
    simplify_with(mesh, target, None, locked)
}

/// How a simplification within a deviation budget went (see [`simplify_within`]).
#[derive(Debug, Clone)]
pub struct Budgeted {
    /// The simplified mesh (the input itself, triangulated, when nothing could be merged within the budget).
    pub mesh: Mesh,
    /// Its measured [`deviation`] from the input, mm.
    pub deviation: f64,
}

/// Simplifications of `mesh` whose measured [`deviation`] from it stays within `budget` mm: the coarsest the
/// quadric simplifier finds, by itself and with meshopt's light regularisation (rounder triangles, which often
/// unfold into fewer pieces), coarsest first. Empty when none stays within the budget.
///
/// Dense meshes are also brought to a base at a fifth of the budget (one run over every face; the simplifier's
/// cost is in that first run), and candidates are simplified from the base too: much cheaper, and the base's
/// flatter quadrics often merge more (fewer faces and pieces at the same measured deviation). Very dense meshes
/// (over 60,000 triangles) are simplified from the base only, unless that finds nothing within the budget or
/// only a candidate far inside it (under 70 % of it): then from the input too. Every candidate's deviation is
/// measured against the input itself, never against the base.
///
/// The simplifier stops at the first collapse whose quadric error would pass its error limit. That error
/// tracks the real distance between the surfaces closely but not one to one (the distance is about twice the
/// error on scans), so each run is measured: the first at half the budget gives the ratio, the next aims just
/// under the budget by it, and while a result is over the budget the limit is lowered and it runs again (at
/// most three runs a setting).
pub fn simplify_within(mesh: &Mesh, budget: f64, locked: &[u32]) -> Vec<Budgeted> {
    let grid = TriangleGrid::new(mesh);
    let triangles = triangle_count(mesh);
    let dense = triangles > BASE_ONLY_TRIANGLES;
    let mut out = candidates(
        mesh,
        &grid,
        budget,
        locked,
        !dense,
        triangles > BASE_MIN_TRIANGLES,
    );
    // The base took too much of the budget (nothing within it, or only a candidate far inside it, which the
    // search found by lowering the limit): simplify from the input itself as well, whatever it costs.
    if dense && out.first().is_none_or(|b| b.deviation < 0.7 * budget) {
        out.extend(candidates(mesh, &grid, budget, locked, true, false));
        out.sort_by_key(|b| b.mesh.faces.len());
    }
    out
}

/// The candidates of [`simplify_within`] simplified from the input (`from_input`) and from a base (`from_base`).
fn candidates(
    mesh: &Mesh,
    grid: &TriangleGrid,
    budget: f64,
    locked: &[u32],
    from_input: bool,
    from_base: bool,
) -> Vec<Budgeted> {
    use rayon::prelude::*;
    // The meshes the candidates are simplified from, with their locked vertices.
    let mut sources: Vec<(std::borrow::Cow<Mesh>, Vec<u32>)> = Vec::new();
    if from_input {
        sources.push((std::borrow::Cow::Borrowed(mesh), locked.to_vec()));
    }
    if from_base {
        let (b, remap) = simplify_mapped(
            mesh,
            4,
            Some((BASE_SHARE * budget, meshopt::SimplifyOptions::None)),
            locked,
        );
        let l: Vec<u32> = locked
            .iter()
            .filter_map(|&v| remap.get(v as usize).copied().filter(|&r| r != u32::MAX))
            .collect();
        sources.push((std::borrow::Cow::Owned(b), l));
    }
    let coarsest = |(source, options): (usize, meshopt::SimplifyOptions)| {
        let (base, base_locked) = &sources[source];
        let run = |limit: f64| {
            let m = simplify_with(base, 4, Some((limit, options)), base_locked);
            let deviation = deviation_from(&m, mesh, grid);
            Budgeted { mesh: m, deviation }
        };
        let mut limit = 0.5 * budget;
        let mut best: Option<Budgeted> = None;
        for _ in 0..3 {
            let b = run(limit);
            let ratio = b.deviation / limit;
            let within = b.deviation <= budget;
            let coarser = best
                .as_ref()
                .is_none_or(|k| b.mesh.faces.len() < k.mesh.faces.len());
            let done = within && best.is_some();
            if within && coarser {
                best = Some(b);
            }
            if done || ratio.is_nan() || ratio <= 0.0 {
                break;
            }
            // Aim at 97 % of the budget by the ratio measured; lower when over it.
            limit = 0.97 * budget / ratio * if within { 1.0 } else { 0.9 };
        }
        best
    };
    // Every source with both settings, side by side; the results do not depend on the order they finish in.
    let runs: Vec<(usize, meshopt::SimplifyOptions)> = (0..sources.len())
        .flat_map(|s| {
            [
                (s, meshopt::SimplifyOptions::None),
                (s, meshopt::SimplifyOptions::RegularizeLight),
            ]
        })
        .collect();
    let mut out: Vec<Budgeted> = runs.into_par_iter().filter_map(coarsest).collect();
    out.sort_by_key(|b| b.mesh.faces.len());
    out
}

/// Meshes of more triangles than this are also simplified from a base (see [`simplify_within`]).
const BASE_MIN_TRIANGLES: usize = 2_000;
/// Meshes of more triangles than this are simplified from the base only (the input's own runs cost too much).
const BASE_ONLY_TRIANGLES: usize = 60_000;
/// The base's error limit, as a share of the budget.
const BASE_SHARE: f64 = 0.2;

/// [`simplify`] with an optional error limit in mm (meshopt's quadric error, absolute) and extra options.
fn simplify_with(
    mesh: &Mesh,
    target: usize,
    error_limit: Option<(f64, meshopt::SimplifyOptions)>,
    locked: &[u32],
) -> Mesh {
    simplify_mapped(mesh, target, error_limit, locked).0
}

/// [`simplify_with`], and each old vertex's index in the new mesh (`u32::MAX`: gone).
fn simplify_mapped(
    mesh: &Mesh,
    target: usize,
    error_limit: Option<(f64, meshopt::SimplifyOptions)>,
    locked: &[u32],
) -> (Mesh, Vec<u32>) {
    let total = triangle_count(mesh).max(1);
    let positions: Vec<[f32; 3]> = mesh
        .positions
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let mut lock = vec![false; positions.len()];
    for &v in locked {
        if let Some(l) = lock.get_mut(v as usize) {
            *l = true;
        }
    }
    for e in &mesh.conflict_edges {
        for &v in e {
            if let Some(l) = lock.get_mut(v as usize) {
                *l = true;
            }
        }
    }
    let mut regions: BTreeMap<(u32, u32), Vec<u32>> = BTreeMap::new();
    for f in &mesh.faces {
        let r = regions.entry((f.group, f.material)).or_default();
        for i in 1..f.verts.len() - 1 {
            r.extend([f.verts[0], f.verts[i], f.verts[i + 1]]);
        }
    }
    let mut tris: Vec<([u32; 3], u32, u32)> = Vec::new();
    for (&(group, material), indices) in &regions {
        let count = indices.len() / 3;
        let want = ((target as f64 * count as f64 / total as f64).floor() as usize).max(1);
        let out = if want >= count {
            indices.clone()
        } else {
            let (error, options) = match error_limit {
                Some((mm, extra)) => (
                    mm as f32,
                    meshopt::SimplifyOptions::LockBorder
                        | meshopt::SimplifyOptions::ErrorAbsolute
                        | extra,
                ),
                None => (1.0, meshopt::SimplifyOptions::LockBorder),
            };
            meshopt::simplify_with_locks_decoder(
                indices,
                &positions,
                &lock,
                want * 3,
                error,
                options,
                None,
            )
        };
        for t in out.chunks_exact(3) {
            if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                tris.push(([t[0], t[1], t[2]], group, material));
            }
        }
    }
    with_faces(mesh, &tris)
}

/// A mesh of `faces` (corner vertices of `mesh`, group, material), numbered afresh, that keeps the vertices
/// they use in their old order; with the map from `mesh`'s vertices to the new ones (`u32::MAX` for those
/// left out).
fn with_faces<V: AsRef<[u32]>>(mesh: &Mesh, faces: &[(V, u32, u32)]) -> (Mesh, Vec<u32>) {
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    for (verts, _, _) in faces {
        for &v in verts.as_ref() {
            remap[v as usize] = 0;
        }
    }
    let mut positions = Vec::new();
    for (v, r) in remap.iter_mut().enumerate() {
        if *r == 0 {
            *r = positions.len() as u32;
            positions.push(mesh.positions[v]);
        }
    }
    let map = |v: u32| remap.get(v as usize).copied().unwrap_or(u32::MAX);
    let faces = faces
        .iter()
        .enumerate()
        .map(|(i, (verts, group, material))| MeshFace {
            verts: verts.as_ref().iter().map(|&v| map(v)).collect(),
            source: i,
            group: *group,
            material: *material,
        })
        .collect();
    let m = Mesh {
        positions,
        faces,
        input_vertex: mesh.input_vertex.iter().map(|&v| map(v)).collect(),
        conflict_edges: mesh
            .conflict_edges
            .iter()
            .map(|e| [map(e[0]), map(e[1])])
            .filter(|e| e[0] != u32::MAX && e[1] != u32::MAX)
            .collect(),
        // (Not `..mesh.clone()`: that would copy every face and position to throw them away.)
        file: mesh.file.clone(),
        groups: mesh.groups.clone(),
        materials: mesh.materials.clone(),
        input_faces: mesh.input_faces,
        scale: mesh.scale,
    };
    (m, remap)
}

/// The most of a surface's area that [`without_unmakeable`] leaves out as faces back to back.
const MAX_FLAT_SHARE: f64 = 0.05;

/// What [`without_unmakeable`] left out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeftOut {
    /// Separate parts smaller than the size asked for.
    pub small_parts: usize,
    /// The largest of them across (the longest side of its box), mm.
    pub largest: f64,
    /// Faces that lay back to back on the same corners as another face (fins and flattened parts).
    pub flat_faces: usize,
}

/// The mesh without what paper cannot make of it, as simplifying a scan leaves it:
/// - faces on the same corners as another face: the simplifier collapses a thin feature (a ridge, an ear, an
///   eyeball) until its two sides meet, and leaves two triangles back to back, a fin folded flat that encloses
///   nothing to cast and is a piece of its own (unless such faces are more than 5 % of the area: then the
///   simplifier has brought the two sides of a thin plate together, and they stay);
/// - separate parts (faces joined by shared vertices) smaller than `min_size` mm across (the longest side of
///   their box): paper cannot fold a part smaller than its narrowest face.
///
/// `None` when there is nothing to leave out, or when that would be everything (then the model is small for
/// the material, which the caller says otherwise). Faces are numbered afresh, as [`simplify`] numbers them.
pub fn without_unmakeable(mesh: &Mesh, min_size: f64) -> Option<(Mesh, LeftOut)> {
    // Faces on the same corners as another.
    let corners: Vec<Vec<u32>> = mesh
        .faces
        .iter()
        .map(|f| {
            let mut k = f.verts.clone();
            k.sort_unstable();
            k
        })
        .collect();
    let mut faces_on: HashMap<&[u32], u32> = HashMap::new();
    for k in &corners {
        *faces_on.entry(k).or_default() += 1;
    }
    let mut flat: Vec<bool> = corners.iter().map(|k| faces_on[k.as_slice()] > 1).collect();
    // Fins are slivers of a surface. Where much of it lies back to back (a thin plate whose two sides the
    // simplifier brought together), leaving them out would leave the model out: they stay.
    let flat_area: f64 = (0..mesh.faces.len())
        .filter(|&f| flat[f])
        .map(|f| mesh.face_area(f))
        .sum();
    if flat_area > MAX_FLAT_SHARE * mesh.area() {
        flat.iter_mut().for_each(|f| *f = false);
    }
    // Separate parts of the rest.
    let mut parent: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            let up = parent[parent[v as usize] as usize];
            parent[v as usize] = up;
            v = up;
        }
        v
    }
    for (f, _) in mesh.faces.iter().zip(&flat).filter(|(_, flat)| !**flat) {
        for w in f.verts.windows(2) {
            let (a, b) = (root(&mut parent, w[0]), root(&mut parent, w[1]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let part_of: Vec<u32> = mesh
        .faces
        .iter()
        .map(|f| root(&mut parent, f.verts.first().copied().unwrap_or(0)))
        .collect();
    let mut boxes: HashMap<u32, (DVec3, DVec3)> = HashMap::new();
    for ((f, &r), _) in mesh
        .faces
        .iter()
        .zip(&part_of)
        .zip(&flat)
        .filter(|(_, flat)| !**flat)
    {
        let b = boxes
            .entry(r)
            .or_insert((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)));
        for &v in &f.verts {
            let p = mesh.positions[v as usize];
            b.0 = b.0.min(p);
            b.1 = b.1.max(p);
        }
    }
    let small: HashMap<u32, f64> = boxes
        .iter()
        .map(|(&r, (lo, hi))| (r, (*hi - *lo).max_element()))
        .filter(|&(_, size)| size < min_size)
        .collect();
    let left = LeftOut {
        small_parts: small.len(),
        largest: small.values().copied().fold(0.0, f64::max),
        flat_faces: flat.iter().filter(|f| **f).count(),
    };
    if (left.small_parts == 0 && left.flat_faces == 0) || small.len() == boxes.len() {
        return None;
    }
    let kept: Vec<(&[u32], u32, u32)> = mesh
        .faces
        .iter()
        .zip(&part_of)
        .zip(&flat)
        .filter(|((_, r), flat)| !**flat && !small.contains_key(r))
        .map(|((f, _), _)| (f.verts.as_slice(), f.group, f.material))
        .collect();
    let (out, _) = with_faces(mesh, &kept);
    Some((out, left))
}

/// Splits every face `rounds` times without moving the surface (see the module's documentation).
pub fn subdivide(mesh: &Mesh, rounds: u32) -> Mesh {
    let mut m = mesh.clone();
    for _ in 0..rounds {
        m = subdivide_once(&m);
    }
    m
}

/// How many faces [`subdivide`] makes of faces with these corner counts in `rounds` rounds, without making them
/// (saturating): a bound to check before the work. A triangle becomes 4 triangles, a polygon of `k` corners `k`
/// quads, and every later round multiplies by 4.
pub fn faces_after_subdivision(corners: impl IntoIterator<Item = usize>, rounds: u32) -> u64 {
    if rounds == 0 {
        return corners.into_iter().count() as u64;
    }
    let later = 4u64.saturating_pow(rounds - 1);
    corners
        .into_iter()
        .map(|k| if k == 3 { 4u64 } else { k as u64 }.saturating_mul(later))
        .fold(0u64, u64::saturating_add)
}

fn subdivide_once(mesh: &Mesh) -> Mesh {
    let mut positions = mesh.positions.clone();
    let mut mid: HashMap<[u32; 2], u32> = HashMap::new();
    let mut midpoint = |a: u32, b: u32, positions: &mut Vec<DVec3>| -> u32 {
        let k = if a < b { [a, b] } else { [b, a] };
        *mid.entry(k).or_insert_with(|| {
            positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
            (positions.len() - 1) as u32
        })
    };
    let mut faces = Vec::new();
    let push = |verts: Vec<u32>, f: &MeshFace, faces: &mut Vec<MeshFace>| {
        faces.push(MeshFace {
            verts,
            source: faces.len(),
            group: f.group,
            material: f.material,
        });
    };
    for f in &mesh.faces {
        let v = &f.verts;
        let k = v.len();
        let m: Vec<u32> = (0..k)
            .map(|i| midpoint(v[i], v[(i + 1) % k], &mut positions))
            .collect();
        if k == 3 {
            push(vec![v[0], m[0], m[2]], f, &mut faces);
            push(vec![m[0], v[1], m[1]], f, &mut faces);
            push(vec![m[2], m[1], v[2]], f, &mut faces);
            push(vec![m[0], m[1], m[2]], f, &mut faces);
        } else {
            let c = v.iter().map(|&i| positions[i as usize]).sum::<DVec3>() / k as f64;
            positions.push(c);
            let ci = (positions.len() - 1) as u32;
            for i in 0..k {
                push(vec![v[i], m[i], ci, m[(i + k - 1) % k]], f, &mut faces);
            }
        }
    }
    let conflict_edges = mesh
        .conflict_edges
        .iter()
        .flat_map(|e| {
            let k = if e[0] < e[1] { *e } else { [e[1], e[0]] };
            match mid.get(&k) {
                Some(&m) => vec![[e[0], m], [m, e[1]]],
                None => vec![*e],
            }
        })
        .collect();
    Mesh {
        positions,
        faces,
        conflict_edges,
        ..mesh.clone()
    }
}

/// The largest distance between two surfaces, mm, measured both ways: points sampled on every face of `a`
/// (corners, and a barycentric grid no coarser than 1/200 of the bounding box, at most 16 steps an edge)
/// against `b`, and `b`'s corners against `a`.
pub fn deviation(a: &Mesh, b: &Mesh) -> f64 {
    deviation_from(a, b, &TriangleGrid::new(b))
}

/// [`deviation`] with `b`'s grid built already (to measure several meshes against one).
///
/// The same figure as measuring every sample's distance, found faster: the largest distance is all that is
/// wanted, so a sample's search stops at the first triangle nearer than the largest distance found so far (that
/// sample cannot raise it); only samples farther than every one before them are measured to the end. The
/// nearest triangle of the sample before is tried first (samples come face by face, side by side).
pub(crate) fn deviation_from(a: &Mesh, b: &Mesh, grid_b: &TriangleGrid) -> f64 {
    use rayon::prelude::*;
    // `b`'s corners against `a` first: the largest of those distances is a floor for the whole, so every
    // sample on `a` after it is measured only until it is found nearer than that (the corners are the cheaper
    // half: `a` is the simplified mesh, its grid small).
    let grid_a = TriangleGrid::new(a);
    let mut used = vec![false; b.positions.len()];
    for f in &b.faces {
        for &v in &f.verts {
            used[v as usize] = true;
        }
    }
    let from_b = b
        .positions
        .par_iter()
        .zip(&used)
        .filter(|(_, u)| **u)
        .fold(
            || (0.0f64, u32::MAX),
            |(worst2, hint), (p, _)| {
                let (d2, tri) = grid_a.search(*p, worst2, hint);
                (worst2.max(d2), tri)
            },
        )
        .map(|(w, _)| w)
        .reduce(|| 0.0, f64::max);
    let (lo, hi) = a.bounds();
    let step = ((hi - lo).length() / 200.0).max(1e-6);
    // The largest of many distances: the same whatever the order, so the faces are measured side by side.
    let from_a = (0..a.faces.len())
        .into_par_iter()
        .fold(
            || (from_b, u32::MAX),
            |(mut worst2, mut hint), f| {
                let verts = &a.faces[f].verts;
                let p0 = a.positions[verts[0] as usize];
                for i in 1..verts.len() - 1 {
                    let (p1, p2) = (
                        a.positions[verts[i] as usize],
                        a.positions[verts[i + 1] as usize],
                    );
                    let longest = p0.distance(p1).max(p1.distance(p2)).max(p2.distance(p0));
                    let k = ((longest / step).ceil() as usize).clamp(1, 16);
                    for s in 0..=k {
                        for t in 0..=k - s {
                            let (u, v) = (s as f64 / k as f64, t as f64 / k as f64);
                            let q = p0 + (p1 - p0) * u + (p2 - p0) * v;
                            let (d2, tri) = grid_b.search(q, worst2, hint);
                            worst2 = worst2.max(d2);
                            hint = tri;
                        }
                    }
                }
                (worst2, hint)
            },
        )
        .map(|(w, _)| w)
        .reduce(|| 0.0, f64::max);
    from_a.max(from_b).sqrt()
}

/// Triangles of a mesh in a uniform grid, for nearest-point queries.
pub struct TriangleGrid {
    tris: Vec<[DVec3; 3]>,
    /// Each triangle's bounding box, to skip triangles farther than the best one found.
    boxes: Vec<[DVec3; 2]>,
    lo: DVec3,
    cell: f64,
    dims: [i64; 3],
    /// Where each cell's triangles start in `items` (cell `x + dims.x · (y + dims.y · z)`), and one past the last.
    start: Vec<u32>,
    /// Triangle indices, cell after cell.
    items: Vec<u32>,
}

impl TriangleGrid {
    /// Builds the grid of a mesh's (fan-triangulated) faces.
    pub fn new(mesh: &Mesh) -> TriangleGrid {
        let mut tris = Vec::with_capacity(triangle_count(mesh));
        for f in &mesh.faces {
            let v = &f.verts;
            let p0 = mesh.positions[v[0] as usize];
            for i in 1..v.len().saturating_sub(1) {
                tris.push([
                    p0,
                    mesh.positions[v[i] as usize],
                    mesh.positions[v[i + 1] as usize],
                ]);
            }
        }
        let (lo, hi) = mesh.bounds();
        let size = (hi - lo).max(DVec3::splat(1e-9));
        // About eight cells a triangle: cells about a triangle's size across, so a search that must look
        // beyond its own cell goes through a few triangles a cell.
        let target_cells = (8.0 * tris.len() as f64).clamp(1.0, 4_000_000.0);
        let cell = ((size.x * size.y * size.z) / target_cells)
            .cbrt()
            .max(size.max_element() / 128.0)
            .max(1e-9);
        let dims = [
            (size.x / cell).floor() as i64 + 1,
            (size.y / cell).floor() as i64 + 1,
            (size.z / cell).floor() as i64 + 1,
        ];
        let boxes: Vec<[DVec3; 2]> = tris
            .iter()
            .map(|t| [t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])])
            .collect();
        let top = glam::I64Vec3::new(dims[0] - 1, dims[1] - 1, dims[2] - 1);
        let span = |b: &[DVec3; 2]| {
            let a = ((b[0] - lo) / cell)
                .floor()
                .as_i64vec3()
                .clamp(glam::I64Vec3::ZERO, top);
            let z = ((b[1] - lo) / cell)
                .floor()
                .as_i64vec3()
                .clamp(glam::I64Vec3::ZERO, top);
            (a, z)
        };
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        // Two passes: count each cell's triangles, then place them (one array, no list per cell).
        let mut start = vec![0u32; n + 1];
        for b in &boxes {
            let (a, z) = span(b);
            for x in a.x..=z.x {
                for y in a.y..=z.y {
                    for zz in a.z..=z.z {
                        start[(x + dims[0] * (y + dims[1] * zz)) as usize + 1] += 1;
                    }
                }
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[n] as usize];
        for (i, b) in boxes.iter().enumerate() {
            let (a, z) = span(b);
            for x in a.x..=z.x {
                for y in a.y..=z.y {
                    for zz in a.z..=z.z {
                        let c = (x + dims[0] * (y + dims[1] * zz)) as usize;
                        items[fill[c] as usize] = i as u32;
                        fill[c] += 1;
                    }
                }
            }
        }
        TriangleGrid {
            tris,
            boxes,
            lo,
            cell,
            dims,
            start,
            items,
        }
    }

    /// The distance from a point to the nearest triangle, mm (infinite for an empty mesh).
    pub fn distance(&self, p: DVec3) -> f64 {
        self.search(p, -1.0, u32::MAX).0.sqrt()
    }

    /// The squared distance from `p` to the nearest triangle and that triangle, except that the search stops at
    /// the first triangle no farther than `enough` (squared): then that triangle's squared distance, at most
    /// `enough`. `hint`, a triangle likely to be near, is tried first (`u32::MAX`: none).
    pub(crate) fn search(&self, p: DVec3, enough: f64, hint: u32) -> (f64, u32) {
        let mut best = f64::INFINITY;
        let mut best_tri = u32::MAX;
        // True when the search can stop.
        let visit = |t: u32, best: &mut f64, best_tri: &mut u32| -> bool {
            let [lo, hi] = self.boxes[t as usize];
            let gap = (lo - p).max(p - hi).max(DVec3::ZERO);
            if gap.length_squared() < *best {
                let tri = &self.tris[t as usize];
                let d = closest_on_triangle(p, tri[0], tri[1], tri[2]).distance_squared(p);
                if d < *best {
                    *best = d;
                    *best_tri = t;
                }
            }
            *best <= enough
        };
        if (hint as usize) < self.tris.len() && visit(hint, &mut best, &mut best_tri) {
            return (best, best_tri);
        }
        let rel = (p - self.lo) / self.cell;
        let c = rel.floor().as_i64vec3();
        // How far p is inside its own cell from the nearest cell wall, in cells.
        let frac = rel - rel.floor();
        let inner = frac.min(DVec3::ONE - frac).min_element().max(0.0);
        let c = [c.x, c.y, c.z];
        let d = self.dims;
        let cell = |x: i64, y: i64, z: i64, best: &mut f64, best_tri: &mut u32| -> bool {
            if (0..d[2]).contains(&z) {
                let i = (x + d[0] * (y + d[1] * z)) as usize;
                if i + 1 < self.start.len() {
                    let (s, e) = (self.start[i] as usize, self.start[i + 1] as usize);
                    for &t in &self.items[s..e] {
                        if visit(t, best, best_tri) {
                            return true;
                        }
                    }
                }
            }
            false
        };
        let max_ring = d.iter().copied().max().unwrap_or(1) + 2;
        let mut settled = false;
        'rings: for ring in 0..=max_ring {
            // Every triangle not yet seen lies outside the cube of rings searched so far, this far at least.
            let reach = ((ring - 1) as f64 + inner) * self.cell;
            if ring > 0 && best <= reach * reach {
                settled = true;
                break;
            }
            // The cells on the shell of the cube `ring` cells out: whole columns on its four sides, the top and
            // bottom cell of the columns inside.
            for x in (c[0] - ring).max(0)..=(c[0] + ring).min(d[0] - 1) {
                for y in (c[1] - ring).max(0)..=(c[1] + ring).min(d[1] - 1) {
                    if ring == 0 || (x - c[0]).abs() == ring || (y - c[1]).abs() == ring {
                        for z in (c[2] - ring).max(0)..=(c[2] + ring).min(d[2] - 1) {
                            if cell(x, y, z, &mut best, &mut best_tri) {
                                return (best, best_tri);
                            }
                        }
                    } else if cell(x, y, c[2] - ring, &mut best, &mut best_tri)
                        || cell(x, y, c[2] + ring, &mut best, &mut best_tri)
                    {
                        return (best, best_tri);
                    }
                }
            }
            if ring == max_ring {
                break 'rings;
            }
        }
        if !settled {
            // Far outside the grid: look at everything.
            for t in 0..self.tris.len() as u32 {
                if visit(t, &mut best, &mut best_tri) {
                    break;
                }
            }
        }
        (best, best_tri)
    }
}

/// The point of triangle `abc` nearest to `p` (by the triangle's Voronoi regions).
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom.abs() < 1e-300 {
        // Degenerate triangle: the nearest of its edges' end points.
        return [a, b, c]
            .into_iter()
            .min_by(|x, y| x.distance(p).total_cmp(&y.distance(p)))
            .unwrap_or(a);
    }
    let (v, w) = (vb / denom, vc / denom);
    a + ab * v + ac * w
}

#[cfg(test)]
mod subdivision_count_tests {
    use super::*;

    #[test]
    fn the_face_count_after_subdivision_is_the_count_subdivide_makes() {
        let mesh = Mesh {
            file: "t.obj".into(),
            positions: vec![
                DVec3::ZERO,
                DVec3::X,
                DVec3::Y,
                DVec3::new(1.0, 1.0, 0.0),
                DVec3::new(2.0, 0.5, 0.0),
            ],
            faces: vec![
                MeshFace {
                    verts: vec![0, 1, 2],
                    source: 0,
                    group: 0,
                    material: 0,
                },
                MeshFace {
                    verts: vec![1, 4, 3, 2],
                    source: 1,
                    group: 0,
                    material: 0,
                },
            ],
            groups: vec![String::new()],
            materials: vec![String::new()],
            input_vertex: vec![0, 1, 2, 3, 4],
            input_faces: 2,
            scale: 1.0,
            conflict_edges: Vec::new(),
        };
        for rounds in 0..4 {
            let made = subdivide(&mesh, rounds).faces.len() as u64;
            let counted = faces_after_subdivision(mesh.faces.iter().map(|f| f.verts.len()), rounds);
            assert_eq!(counted, made, "{rounds} rounds");
        }
        assert_eq!(
            faces_after_subdivision(std::iter::repeat_n(3, 100_000), 4),
            25_600_000
        );
        assert_eq!(faces_after_subdivision([usize::MAX], 40), u64::MAX);
    }
}
