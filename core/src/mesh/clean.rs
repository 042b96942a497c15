//! From a parsed file to a clean [`Mesh`]: scale, weld, drop bad faces, split, orient, report.

use super::{newell, ImportOptions, Mesh, MeshError, MeshFace, RawMesh};
use crate::fast_hash::FastSet;
use crate::pattern::Warning;
use crate::settings::OpenFaces;
use glam::{DVec2, DVec3};
use std::collections::HashMap;

pub(super) fn clean(
    file: &str,
    raw: RawMesh,
    options: &ImportOptions,
) -> Result<(Mesh, Vec<Warning>), MeshError> {
    let invalid = |message: String| MeshError::Invalid {
        file: file.into(),
        message,
    };
    if raw.faces.is_empty() {
        return Err(invalid(
            "the file has no faces: a mold needs a surface (is it a point cloud?)".into(),
        ));
    }
    let mut warnings = Vec::new();
    let mut used = vec![false; raw.positions.len()];
    for f in &raw.faces {
        for &v in &f.verts {
            used[v] = true;
        }
    }
    for (i, p) in raw.positions.iter().enumerate() {
        if used[i] && !p.iter().all(|c| c.is_finite()) {
            return Err(invalid(format!(
                "vertex {} has a coordinate that is not a finite number ({:?}); fix or re-export the model",
                i + 1,
                p
            )));
        }
    }
    // Scale.
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for (i, p) in raw.positions.iter().enumerate() {
        if used[i] {
            lo = lo.min(DVec3::from(*p));
            hi = hi.max(DVec3::from(*p));
        }
    }
    let extent = hi - lo;
    let mut scale = options.unit_scale;
    if let Some(h) = options.fit_height {
        if extent.z <= 0.0 {
            return Err(invalid(
                "the model is flat in Z, so it cannot be fitted to a height; use --fit-size".into(),
            ));
        }
        scale = h / extent.z;
    } else if let Some(s) = options.fit_size {
        scale = s / extent.max_element().max(f64::MIN_POSITIVE);
    }
    let diag = extent.length() * scale;
    if diag == 0.0 {
        return Err(invalid(
            "all vertices are at one point: there is no surface to unfold".into(),
        ));
    }
    if !diag.is_finite() {
        return Err(invalid(
            "the model's coordinates are too large to measure (its size overflows a 64-bit number): check \
             --units and --scale, or re-export the model"
                .into(),
        ));
    }
    if diag > 1e6 {
        return Err(invalid(format!(
            "the model is {:.0} mm across after scaling; that is more than a kilometre: check --units and --scale",
            diag
        )));
    }
    let scaled: Vec<DVec3> = raw
        .positions
        .iter()
        .map(|p| DVec3::from(*p) * scale)
        .collect();

    // Weld.
    let tol = diag * 1e-6;
    let (positions, input_vertex) = weld(&scaled, &used, tol);

    // Faces: drop repeated corners, degenerate and duplicate faces; split what is not a planar convex polygon.
    let min_area = diag * diag * 1e-12;
    let plane_tol = diag * 1e-5;
    let mut faces = Vec::with_capacity(raw.faces.len());
    // Faces seen, by their sorted corners (triangles apart: no list to allocate for most faces).
    let mut seen: FastSet<Vec<u32>> = FastSet::default();
    let mut seen3: FastSet<[u32; 3]> = FastSet::default();
    let (mut degenerate, mut duplicate, mut split) = (Vec::new(), 0usize, 0usize);
    for (source, f) in raw.faces.iter().enumerate() {
        let mut verts: Vec<u32> = f.verts.iter().map(|&v| input_vertex[v]).collect();
        verts.dedup();
        while verts.len() > 1 && verts.first() == verts.last() {
            verts.pop();
        }
        let pts: Vec<DVec3> = verts.iter().map(|&v| positions[v as usize]).collect();
        // The corners sorted: a repeated corner sits next to its twin, and the sorted list names the face
        // whatever its winding or starting corner, for the duplicate test.
        let mut key = verts.clone();
        key.sort_unstable();
        let repeats = key.windows(2).any(|w| w[0] == w[1]);
        if verts.len() < 3 || repeats || newell(&pts).length() * 0.5 <= min_area {
            degenerate.push(source);
            continue;
        }
        let fresh = match key[..] {
            [a, b, c] => seen3.insert([a, b, c]),
            _ => seen.insert(key),
        };
        if !fresh {
            duplicate += 1;
            continue;
        }
        let face = MeshFace {
            verts,
            source,
            group: f.group,
            material: f.material,
        };
        if face.verts.len() == 3 || is_planar_convex(&pts, plane_tol) {
            faces.push(face);
        } else {
            split += 1;
            for tri in triangulate(&pts) {
                let verts: Vec<u32> = tri.iter().map(|&i| face.verts[i]).collect();
                let tp: Vec<DVec3> = verts.iter().map(|&v| positions[v as usize]).collect();
                if newell(&tp).length() * 0.5 > min_area {
                    faces.push(MeshFace {
                        verts,
                        ..face.clone()
                    });
                }
            }
        }
    }
    if faces.is_empty() {
        return Err(invalid(format!(
            "all {} faces have no area (their corners are collinear or coincide): there is no surface to unfold",
            raw.faces.len()
        )));
    }
    if !degenerate.is_empty() {
        let list: Vec<String> = degenerate.iter().take(5).map(|s| s.to_string()).collect();
        warnings.push(Warning::new(
            "degenerate-faces",
            format!(
                "left out {} face(s) with no area (file face index {}{})",
                degenerate.len(),
                list.join(", "),
                if degenerate.len() > 5 { ", ..." } else { "" }
            ),
        ));
    }
    if duplicate > 0 {
        warnings.push(Warning::new(
            "duplicate-faces",
            format!("left out {duplicate} duplicate face(s)"),
        ));
    }
    if split > 0 {
        warnings.push(Warning::new(
            "split-faces",
            format!("split {split} non-planar or concave polygon(s) into triangles; each part keeps its source index"),
        ));
    }

    let mut mesh = Mesh {
        file: file.into(),
        positions,
        faces,
        groups: raw.groups,
        materials: raw.materials,
        input_vertex,
        input_faces: raw.faces.len(),
        scale,
        conflict_edges: Vec::new(),
    };
    orient(&mut mesh, &mut warnings);
    if options.open_faces == OpenFaces::Top {
        open_top(&mut mesh, &mut warnings, plane_tol)?;
    }
    Ok((mesh, warnings))
}

/// Welds vertices closer than `tol`; returns the welded positions and the map from input to welded index.
///
/// A point is welded to a point kept before it that it lies within `tol` of (the first the search finds), or is
/// kept itself. The grid's cells are [`WELD_CELL`] tolerances wide, so a point looks at the cells beside
/// its own only on the sides where it lies within `tol` of a cell wall: most points look at one cell. Cells
/// count from the used points' lowest corner, so a small model far from the origin still gets cell numbers of
/// at most about `extent / tol` (the caller keeps that near 10⁶) and no cell arithmetic overflows.
fn weld(points: &[DVec3], used: &[bool], tol: f64) -> (Vec<DVec3>, Vec<u32>) {
    let lo = points
        .iter()
        .zip(used)
        .filter(|(_, &u)| u)
        .fold(DVec3::splat(f64::INFINITY), |lo, (p, _)| lo.min(*p));
    let size = tol * WELD_CELL;
    // How near a cell wall, as a share of the cell, a point must be to look past it (a little more than the
    // tolerance, for the rounding of the division).
    let near = 1.01 / WELD_CELL;
    // Per cell its first and last welded point; `next` chains a cell's points in the order they came.
    let mut grid: crate::fast_hash::FastMap<(i64, i64, i64), (u32, u32)> = Default::default();
    let mut next: Vec<u32> = Vec::new();
    let mut out: Vec<DVec3> = Vec::new();
    let mut map = vec![0u32; points.len()];
    for (i, p) in points.iter().enumerate() {
        if !used[i] {
            continue;
        }
        let rel = (*p - lo) / size;
        let floor = rel.floor();
        let frac = rel - floor;
        let c = (floor.x as i64, floor.y as i64, floor.z as i64);
        let span = |f: f64| (-i64::from(f < near), i64::from(f > 1.0 - near));
        let (sx, sy, sz) = (span(frac.x), span(frac.y), span(frac.z));
        let mut found = None;
        'search: for dx in sx.0..=sx.1 {
            for dy in sy.0..=sy.1 {
                for dz in sz.0..=sz.1 {
                    if let Some(&(first, _)) = grid.get(&(c.0 + dx, c.1 + dy, c.2 + dz)) {
                        let mut j = first;
                        while j != u32::MAX {
                            if out[j as usize].distance(*p) <= tol {
                                found = Some(j);
                                break 'search;
                            }
                            j = next[j as usize];
                        }
                    }
                }
            }
        }
        map[i] = match found {
            Some(j) => j,
            None => {
                out.push(*p);
                next.push(u32::MAX);
                let j = (out.len() - 1) as u32;
                match grid.entry(c) {
                    std::collections::hash_map::Entry::Occupied(mut e) => {
                        let last = e.get().1;
                        next[last as usize] = j;
                        e.get_mut().1 = j;
                    }
                    std::collections::hash_map::Entry::Vacant(e) => {
                        e.insert((j, j));
                    }
                }
                j
            }
        };
    }
    (out, map)
}

/// The weld grid's cell, in tolerances: wide enough that few points lie near a wall, narrow enough that a cell
/// of a dense scan holds a point or two.
const WELD_CELL: f64 = 32.0;

/// A frame of the polygon's plane: origin, two unit axes, normal.
fn plane_frame(pts: &[DVec3]) -> (DVec3, DVec3, DVec3, DVec3) {
    let n = newell(pts).normalize_or_zero();
    let o = pts[0];
    let mut u = (pts[1] - pts[0]).normalize_or_zero();
    u = (u - n * n.dot(u)).normalize_or_zero();
    let v = n.cross(u);
    (o, u, v, n)
}

fn is_planar_convex(pts: &[DVec3], tol: f64) -> bool {
    let (o, u, v, n) = plane_frame(pts);
    if pts.iter().any(|p| (*p - o).dot(n).abs() > tol) {
        return false;
    }
    let q: Vec<DVec2> = pts
        .iter()
        .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(v)))
        .collect();
    let k = q.len();
    (0..k).all(|i| {
        let a = q[i];
        let b = q[(i + 1) % k];
        let c = q[(i + 2) % k];
        (b - a).perp_dot(c - b) >= -tol * (b - a).length().max(tol)
    })
}

/// Triangulates a polygon in its best-fit plane: constrained Delaunay (spade), falling back to a fan.
fn triangulate(pts: &[DVec3]) -> Vec<[usize; 3]> {
    use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
    let (o, u, v, _) = plane_frame(pts);
    let q: Vec<DVec2> = pts
        .iter()
        .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(v)))
        .collect();
    let fan = || {
        (1..pts.len() - 1)
            .map(|i| [0, i, i + 1])
            .collect::<Vec<_>>()
    };
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
    let mut handles = Vec::with_capacity(q.len());
    for p in &q {
        match cdt.insert(Point2::new(p.x, p.y)) {
            Ok(h) => handles.push(h),
            Err(_) => return fan(),
        }
    }
    let index: HashMap<_, usize> = handles.iter().enumerate().map(|(i, h)| (*h, i)).collect();
    if index.len() != q.len() {
        return fan();
    }
    for i in 0..handles.len() {
        let (a, b) = (handles[i], handles[(i + 1) % handles.len()]);
        if !cdt.can_add_constraint(a, b) {
            return fan();
        }
        cdt.add_constraint(a, b);
    }
    let mut tris = Vec::new();
    for f in cdt.inner_faces() {
        let vs = f.vertices();
        let ids = [
            index[&vs[0].fix()],
            index[&vs[1].fix()],
            index[&vs[2].fix()],
        ];
        let c = (q[ids[0]] + q[ids[1]] + q[ids[2]]) / 3.0;
        if point_in_polygon(c, &q) {
            // Keep the polygon's winding (counter-clockwise in the plane frame).
            let (a, b, cc) = (q[ids[0]], q[ids[1]], q[ids[2]]);
            if (b - a).perp_dot(cc - a) >= 0.0 {
                tris.push(ids);
            } else {
                tris.push([ids[0], ids[2], ids[1]]);
            }
        }
    }
    if tris.len() != pts.len() - 2 {
        return fan();
    }
    tris.sort_unstable();
    tris
}

fn point_in_polygon(p: DVec2, poly: &[DVec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

/// Edge key: sorted vertex pair.
pub(crate) fn edge_key(a: u32, b: u32) -> (u32, u32) {
    if a < b {
        (a, b)
    } else {
        (b, a)
    }
}

/// One face's use of an undirected edge: the edge's key, the face, and whether the face runs the edge from the
/// lower to the higher vertex.
type EdgeUse = ((u32, u32), u32, bool);

/// Every use of an undirected edge by a face, sorted by key, then face, so the uses of one edge sit together.
pub(crate) struct EdgeUses(Vec<EdgeUse>);

impl EdgeUses {
    pub(crate) fn of(mesh: &Mesh) -> EdgeUses {
        // Counted out by the key's lower vertex, then each vertex's few uses sorted: the order a sort of the
        // whole list gives, in time linear in the mesh (sorting every use took a fifth of a large scan's import).
        let face_edges = || {
            mesh.faces.iter().enumerate().flat_map(|(fi, f)| {
                let n = f.verts.len();
                (0..n).map(move |i| {
                    let (a, b) = (f.verts[i], f.verts[(i + 1) % n]);
                    (edge_key(a, b), fi as u32, a < b)
                })
            })
        };
        let vertices = face_edges()
            .map(|(k, _, _)| k.0 as usize + 1)
            .max()
            .unwrap_or(0);
        let mut start = vec![0usize; vertices + 1];
        for (k, _, _) in face_edges() {
            start[k.0 as usize + 1] += 1;
        }
        for v in 0..vertices {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut uses = vec![((0, 0), 0, false); start[vertices]];
        for u in face_edges() {
            let slot = &mut fill[u.0 .0 as usize];
            uses[*slot] = u;
            *slot += 1;
        }
        for v in 0..vertices {
            uses[start[v]..start[v + 1]].sort_unstable();
        }
        EdgeUses(uses)
    }

    /// Each edge with its uses, in key order.
    pub(crate) fn edges(&self) -> impl Iterator<Item = ((u32, u32), &[EdgeUse])> {
        self.0
            .chunk_by(|a, b| a.0 == b.0)
            .map(|uses| (uses[0].0, uses))
    }
}

/// Orients every component consistently, outside outward; records edges that cannot be made consistent.
fn orient(mesh: &mut Mesh, warnings: &mut Vec<Warning>) {
    let edges = EdgeUses::of(mesh);
    let nf = mesh.faces.len();
    // Per face, its neighbours across manifold edges: (neighbour, edge, whether this face runs the edge from
    // the lower vertex, whether the neighbour does).
    // One array, face after face, each face's neighbours in the order of the edges' keys.
    type Neighbour = (u32, (u32, u32), bool, bool);
    let mut start = vec![0u32; nf + 1];
    let mut non_manifold = 0usize;
    for (_, uses) in edges.edges() {
        if let [(_, f, _), (_, g, _)] = *uses {
            start[f as usize + 1] += 1;
            start[g as usize + 1] += 1;
        } else if uses.len() > 2 {
            non_manifold += 1;
        }
    }
    for i in 0..nf {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut flat: Vec<Neighbour> = vec![(0, (0, 0), false, false); start[nf] as usize];
    for (k, uses) in edges.edges() {
        if let [(_, f, f_up), (_, g, g_up)] = *uses {
            flat[fill[f as usize] as usize] = (g, k, f_up, g_up);
            fill[f as usize] += 1;
            flat[fill[g as usize] as usize] = (f, k, g_up, f_up);
            fill[g as usize] += 1;
        }
    }
    let adj = |f: usize| &flat[start[f] as usize..start[f + 1] as usize];
    let mut flipped = vec![false; nf];
    let mut component = vec![u32::MAX; nf];
    let mut components = 0u32;
    let mut conflicts = Vec::new();
    let mut fixed = 0usize;
    for start in 0..nf {
        if component[start] != u32::MAX {
            continue;
        }
        component[start] = components;
        let mut stack = vec![start];
        while let Some(f) = stack.pop() {
            for &(g, key, f_up, g_up) in adj(f) {
                // Whether the face, as it will be wound, runs the shared edge from its lower vertex.
                let df = f_up != flipped[f];
                let g = g as usize;
                if component[g] == u32::MAX {
                    component[g] = components;
                    // Neighbours must run the shared edge in opposite directions.
                    flipped[g] = g_up == df;
                    if flipped[g] {
                        fixed += 1;
                    }
                    stack.push(g);
                } else if (g_up != flipped[g]) == df && f < g {
                    conflicts.push([key.0, key.1]);
                }
            }
        }
        components += 1;
    }
    for (f, face) in mesh.faces.iter_mut().enumerate() {
        if flipped[f] {
            face.verts.reverse();
        }
    }
    // Outside outward: the signed volume of each component must be positive.
    let mut volume = vec![0.0f64; components as usize];
    let (lo, hi) = mesh.bounds();
    let centre = (lo + hi) * 0.5;
    for (f, face) in mesh.faces.iter().enumerate() {
        let p = |i: usize| mesh.positions[face.verts[i] as usize] - centre;
        let p0 = p(0);
        for i in 1..face.verts.len() - 1 {
            volume[component[f] as usize] += p0.dot(p(i).cross(p(i + 1))) / 6.0;
        }
    }
    let mut inverted = 0;
    for (f, face) in mesh.faces.iter_mut().enumerate() {
        if volume[component[f] as usize] < 0.0 {
            face.verts.reverse();
        }
    }
    for v in &volume {
        if *v < 0.0 {
            inverted += 1;
        }
    }
    if fixed > 0 {
        warnings.push(Warning::new(
            "inconsistent-winding",
            format!("{fixed} face(s) were wound the other way round from their neighbours; they were turned to match"),
        ));
    }
    if inverted > 0 {
        warnings.push(Warning::new(
            "flipped-normals",
            format!("{inverted} component(s) had their normals pointing inward; they were turned outward"),
        ));
    }
    if !conflicts.is_empty() {
        warnings.push(Warning::new(
            "non-orientable",
            format!(
                "the surface cannot be oriented consistently (like a Möbius strip); {} edge(s) will be cut",
                conflicts.len()
            ),
        ));
    }
    if non_manifold > 0 {
        warnings.push(Warning::new(
            "non-manifold-edges",
            format!("{non_manifold} edge(s) are shared by more than two faces; they will be cut, never folded"),
        ));
    }
    if components > 1 {
        warnings.push(Warning::new(
            "several-components",
            format!("the mesh has {components} separate parts; each is unfolded, check that this is what you want"),
        ));
    }
    mesh.conflict_edges = conflicts;
}

/// Leaves out the largest flat region facing +Z.
fn open_top(mesh: &mut Mesh, warnings: &mut Vec<Warning>, plane_tol: f64) -> Result<(), MeshError> {
    let up: Vec<bool> = (0..mesh.faces.len())
        .map(|f| mesh.normal(f).z > (1f64.to_radians()).cos())
        .collect();
    let edges = EdgeUses::of(mesh);
    let mut region = vec![u32::MAX; mesh.faces.len()];
    let mut best: Option<(f64, u32)> = None;
    let mut next = 0u32;
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); mesh.faces.len()];
    for (_, uses) in edges.edges() {
        if let [(_, f, _), (_, g, _)] = *uses {
            adj[f as usize].push(g);
            adj[g as usize].push(f);
        }
    }
    for start in 0..mesh.faces.len() {
        if !up[start] || region[start] != u32::MAX {
            continue;
        }
        let z = mesh.positions[mesh.faces[start].verts[0] as usize].z;
        let mut area = 0.0;
        let mut stack = vec![start];
        region[start] = next;
        while let Some(f) = stack.pop() {
            area += mesh.face_area(f);
            for &g in &adj[f] {
                let g = g as usize;
                let gz = mesh.positions[mesh.faces[g].verts[0] as usize].z;
                if up[g] && region[g] == u32::MAX && (gz - z).abs() <= plane_tol {
                    region[g] = next;
                    stack.push(g);
                }
            }
        }
        if best.is_none_or(|(a, _)| area > a * (1.0 + 1e-9)) {
            best = Some((area, next));
        }
        next += 1;
    }
    let Some((area, id)) = best else {
        warnings.push(Warning::new(
            "no-top-opening",
            "--open-faces top: no flat region faces +Z; every face is kept",
        ));
        return Ok(());
    };
    let before = mesh.faces.len();
    let mut i = 0;
    mesh.faces.retain(|_| {
        let keep = region[i] != id;
        i += 1;
        keep
    });
    if mesh.faces.is_empty() {
        return Err(MeshError::Invalid {
            file: mesh.file.clone(),
            message: "--open-faces top would leave out every face".into(),
        });
    }
    warnings.push(Warning::new(
        "top-opening",
        format!(
            "left out {} face(s) ({area:.0} mm²) at the top as the pour opening",
            before - mesh.faces.len()
        ),
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mesh of `faces` on enough vertices (the positions do not matter to the edge list).
    fn mesh_of(faces: &[&[u32]]) -> Mesh {
        let vertices = faces
            .iter()
            .flat_map(|f| f.iter())
            .max()
            .map_or(0, |&v| v + 1);
        Mesh {
            file: "test".into(),
            positions: vec![DVec3::ZERO; vertices as usize],
            faces: faces
                .iter()
                .enumerate()
                .map(|(source, f)| MeshFace {
                    verts: f.to_vec(),
                    source,
                    group: 0,
                    material: 0,
                })
                .collect(),
            groups: vec![String::new()],
            materials: vec![String::new()],
            input_vertex: (0..vertices).collect(),
            input_faces: faces.len(),
            scale: 1.0,
            conflict_edges: Vec::new(),
        }
    }

    #[test]
    fn edge_uses_come_in_the_order_of_a_sort_of_all_of_them() {
        // An octahedron's faces in a jumbled order and winding, a quad, and a fin on one edge (three uses).
        let faces: &[&[u32]] = &[
            &[5, 2, 1],
            &[0, 1, 2],
            &[3, 0, 4],
            &[4, 1, 5],
            &[2, 5, 3],
            &[0, 2, 3],
            &[1, 0, 4],
            &[3, 5, 4],
            &[6, 7, 9, 8],
            &[1, 2, 6],
        ];
        let mesh = mesh_of(faces);
        let mut all = Vec::new();
        for (fi, f) in faces.iter().enumerate() {
            for i in 0..f.len() {
                let (a, b) = (f[i], f[(i + 1) % f.len()]);
                all.push((edge_key(a, b), fi as u32, a < b));
            }
        }
        all.sort_unstable();
        let uses = EdgeUses::of(&mesh);
        assert_eq!(uses.0, all);
        let fin: Vec<u32> = uses
            .edges()
            .find(|(k, _)| *k == (1, 2))
            .map(|(_, u)| u.iter().map(|x| x.1).collect())
            .unwrap_or_default();
        assert_eq!(fin, vec![0, 1, 9]);
        assert_eq!(uses.edges().count(), 12 + 4 + 2);
    }

    #[test]
    fn points_within_the_tolerance_weld_across_cell_walls_and_others_do_not() {
        let tol = 1e-3;
        // The grid's walls lie every 32 tolerances from the lowest point (the origin here): 3.2 and 6.4 mm are
        // on walls.
        let points = [
            DVec3::new(0.0, 0.0, 0.0),
            // Within the tolerance, in one cell.
            DVec3::new(0.99e-3, 0.0, 0.0),
            // Within it across a wall along each axis at once: the later point in the cell below, then above.
            DVec3::splat(3.2 - 0.25e-3),
            DVec3::splat(3.2 + 0.25e-3),
            DVec3::splat(6.4 + 0.25e-3),
            DVec3::splat(6.4 - 0.25e-3),
            // Just outside it.
            DVec3::new(20.0, 20.0, 20.0),
            DVec3::new(20.0 + 1.01e-3, 20.0, 20.0),
            // Not used: never welded, never counted.
            DVec3::new(0.0, 0.0, 0.0),
        ];
        let used = [true, true, true, true, true, true, true, true, false];
        let (out, map) = weld(&points, &used, tol);
        assert_eq!(out.len(), 5);
        assert_eq!(&map[..8], &[0, 0, 1, 1, 2, 2, 3, 4]);
        // Every used point lies within the tolerance of the point it was welded to.
        for (i, p) in points.iter().enumerate().take(8) {
            assert!(out[map[i] as usize].distance(*p) <= tol);
        }
    }
}
