//! Unfolding: split the surface into islands of fold-connected faces that lie flat without overlap.
//!
//! Every face keeps its exact shape: it is laid flat by a rigid motion of its own plane, seen from the outside
//! (counter-clockwise with y up), and islands grow by joining neighbours across an edge with the rigid motion
//! that makes the shared edge coincide. A join is refused when it would make any two faces overlap (exact
//! orientation predicates on faces shrunk by a relative 1e-7, so touching is not overlapping but any real
//! crossing is) or the island too large for the sheet in every rotation.
//!
//! The joins are tried greedily in the order of a priority (edges the user keeps first, then flat and long
//! edges), several priorities are tried, and the result with the fewest islands (then the shortest cut) wins.
//! Its small islands are then taken apart and their faces shared out among the islands around them where they
//! fit (an island is gone only when every one of its faces found a place).

mod boundary;
mod greedy;

use crate::geom::Aabb;
use crate::mesh::Mesh;
use crate::pattern::Warning;
use glam::{DVec2, DVec3};

pub use boundary::HalfEdge;

/// What the unfolder is asked for.
#[derive(Debug, Clone, PartialEq)]
pub struct UnfoldOptions {
    /// The largest island (width, height) in mm that fits the sheet, in some rotation.
    pub max_size: DVec2,
    /// Edges whose faces meet at more than this angle (degrees) are cut.
    pub seam_angle: Option<f64>,
    /// Cut along every boundary between groups or materials.
    pub seams_from_groups: bool,
    /// Edges that must be cut (welded vertex pairs).
    pub cut_edges: Vec<[u32; 2]>,
    /// Edges that must stay folded (welded vertex pairs).
    pub keep_edges: Vec<[u32; 2]>,
}

/// How a mesh edge ends up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeClass {
    /// Both faces in one island, connected.
    Fold,
    /// Cut between two faces: joinery goes here.
    Seam,
    /// A free border of the surface (one face), or an edge shared by more than two faces.
    Border,
}

/// A mesh edge and what became of it.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshEdge {
    /// Its vertices, lower index first.
    pub key: [u32; 2],
    /// The faces using it, with the corner index at which each face's edge starts.
    pub sides: Vec<(u32, u32)>,
    /// What it became.
    pub class: EdgeClass,
    /// Dihedral fold angle in degrees (0 = flat), positive where the surface is convex (a mountain seen from
    /// outside). Zero for borders.
    pub angle: f64,
}

/// One island laid flat in its own frame (y up, faces counter-clockwise).
#[derive(Debug, Clone, PartialEq)]
pub struct FlatIsland {
    /// Its faces, in ascending order.
    pub faces: Vec<u32>,
    /// Each face's corners in the island frame, in the face's corner order.
    pub corners: Vec<Vec<DVec2>>,
    /// Boundary loops: the outer loop first (counter-clockwise), then holes (clockwise).
    pub loops: Vec<Vec<HalfEdge>>,
}

impl FlatIsland {
    /// The island's bounding box.
    pub fn bounds(&self) -> Aabb {
        Aabb::of(self.corners.iter().flatten().copied())
    }
}

/// The result of unfolding.
#[derive(Debug, Clone, PartialEq)]
pub struct Unfolding {
    /// The islands, in a deterministic order (by their lowest face).
    pub islands: Vec<FlatIsland>,
    /// Every edge of the mesh, sorted by key.
    pub edges: Vec<MeshEdge>,
    /// Which island each face is in, and its position in that island's `faces`.
    pub place: Vec<(u32, u32)>,
    /// How many priority orders were tried.
    pub attempts: usize,
}

/// Why unfolding failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnfoldError {
    /// A single face is larger than the sheet: the model is too large for it.
    #[error(
        "the model is too large for the sheet: it is {} mm, and one of its faces alone (face {} of the file) is \
         {:.0} × {:.0} mm, more than the {:.0} × {:.0} mm a piece can take on this sheet (the sheet less its margins \
         and room for glue tabs){}",
        dims(model),
        face + 1,
        face_size[0],
        face_size[1],
        room[0],
        room[1],
        what_to_do(*fit_size)
    )]
    FaceTooLarge {
        /// The face's source index (0-based, file order).
        face: usize,
        /// By how much, mm.
        excess: f64,
        /// The face's extent in its best rotation, mm, the longer side first.
        face_size: [f64; 2],
        /// The room a piece has on the sheet, mm, the longer side first.
        room: [f64; 2],
        /// The model's size as it was unfolded (x, y, z), mm.
        model: [f64; 3],
        /// A fit size (largest dimension, mm) at which this face fits, rounded down; 0 when none is found.
        fit_size: f64,
    },
}

/// `120 × 80 × 40`, whole millimetres.
fn dims(v: &[f64; 3]) -> String {
    format!("{:.0} × {:.0} × {:.0}", v[0], v[1], v[2])
}

fn what_to_do(fit_size: f64) -> String {
    if fit_size >= 1.0 {
        format!(
            ". Scale the model down to a fit size of at most {fit_size:.0} mm (--fit-size), or use a larger sheet \
             (--sheet)"
        )
    } else {
        ". Scale the model down (--fit-size), or use a larger sheet (--sheet)".into()
    }
}

/// Lays one face flat in its own plane: corners counter-clockwise seen from outside, first corner at the origin.
pub fn flatten_face(mesh: &Mesh, face: usize) -> Vec<DVec2> {
    let pts: Vec<DVec3> = mesh.corners(face).collect();
    let n = mesh.normal(face);
    let o = pts[0];
    let u = (pts[1] - pts[0]).normalize_or_zero();
    let v = n.cross(u);
    pts.iter()
        .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(v)))
        .collect()
}

/// Unfolds a mesh into islands; warnings for joins that were asked for but impossible.
pub fn unfold(
    mesh: &Mesh,
    options: &UnfoldOptions,
) -> Result<(Unfolding, Vec<Warning>), UnfoldError> {
    greedy::unfold(mesh, options)
}
