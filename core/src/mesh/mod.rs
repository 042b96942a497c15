//! Mesh import: OBJ, STL and PLY into a welded, validated, consistently oriented [`Mesh`].
//!
//! The steps: parse the file ([`obj`], [`stl`], [`ply`]), check the numbers, scale to millimetres, weld
//! coincident vertices (tolerance relative to the bounding box), drop exact duplicate and degenerate faces,
//! split non-planar or concave polygons into triangles (keeping each part's `source`), orient every component
//! consistently with its outside outward, and report what it found in plain words.

mod clean;
pub mod compensate;
pub mod obj;
pub mod ply;
pub mod resolution;
pub mod stl;

use crate::pattern::Warning;
use crate::settings::{OpenFaces, Settings};
use glam::DVec3;

/// A mesh file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ.
    Obj,
    /// STL, ASCII or binary.
    Stl,
    /// PLY, ASCII or binary.
    Ply,
}

impl Format {
    /// The format of a file name by its extension.
    pub fn from_name(name: &str) -> Option<Format> {
        let ext = name.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "obj" => Some(Format::Obj),
            "stl" => Some(Format::Stl),
            "ply" => Some(Format::Ply),
            _ => None,
        }
    }
}

/// Why a mesh could not be imported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// The file name has no known extension.
    #[error("{file}: unknown mesh format; use a file ending in .obj, .stl or .ply")]
    UnknownFormat {
        /// The file name.
        file: String,
    },
    /// The file is broken.
    #[error("{file}: at {at}: {message}")]
    Parse {
        /// The file name.
        file: String,
        /// Where: `line N`, `byte N`, `face N`, ...
        at: String,
        /// What is wrong.
        message: String,
    },
    /// The file parsed but holds nothing to unfold.
    #[error("{file}: {message}")]
    Invalid {
        /// The file name.
        file: String,
        /// What is wrong and what to do.
        message: String,
    },
}

/// A face of a parsed file, before cleaning.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFace {
    /// Vertex indices into the file's vertices.
    pub verts: Vec<usize>,
    /// Index into [`RawMesh::groups`].
    pub group: u32,
    /// Index into [`RawMesh::materials`].
    pub material: u32,
}

/// A mesh as the file has it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RawMesh {
    /// Vertex positions in file units.
    pub positions: Vec<[f64; 3]>,
    /// Faces in file order.
    pub faces: Vec<RawFace>,
    /// Group names (index 0 is the unnamed group).
    pub groups: Vec<String>,
    /// Material names (index 0 is no material).
    pub materials: Vec<String>,
}

/// A face of the cleaned mesh: a planar, convex polygon wound counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshFace {
    /// Corner vertex indices into [`Mesh::positions`].
    pub verts: Vec<u32>,
    /// The face's index in the input file (0-based, file order).
    pub source: usize,
    /// Group index.
    pub group: u32,
    /// Material index.
    pub material: u32,
}

/// A welded, validated, oriented mesh in millimetres.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// The file name it came from.
    pub file: String,
    /// Welded vertex positions in mm (file × scale).
    pub positions: Vec<DVec3>,
    /// The faces.
    pub faces: Vec<MeshFace>,
    /// Group names.
    pub groups: Vec<String>,
    /// Material names.
    pub materials: Vec<String>,
    /// For each vertex of the file, its welded index.
    pub input_vertex: Vec<u32>,
    /// Number of faces in the file.
    pub input_faces: usize,
    /// The factor applied to the file's coordinates.
    pub scale: f64,
    /// Edges whose two faces could not be oriented consistently (a non-orientable surface): always cut.
    pub conflict_edges: Vec<[u32; 2]>,
}

/// Import options, a subset of [`Settings`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// Millimetres per file unit times the extra scale.
    pub unit_scale: f64,
    /// Scale so the Z extent is this, mm.
    pub fit_height: Option<f64>,
    /// Scale so the largest dimension is this, mm.
    pub fit_size: Option<f64>,
    /// Leave out the top opening.
    pub open_faces: OpenFaces,
}

impl ImportOptions {
    /// The import options of a job's settings.
    pub fn from_settings(s: &Settings) -> Self {
        ImportOptions {
            unit_scale: s.units.mm() * s.scale,
            fit_height: s.fit_height,
            fit_size: s.fit_size,
            open_faces: s.open_faces,
        }
    }
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            unit_scale: 1.0,
            fit_height: None,
            fit_size: None,
            open_faces: OpenFaces::None,
        }
    }
}

/// Parses a mesh file's bytes by the file name's extension.
pub fn parse(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    if bytes.is_empty() {
        return Err(MeshError::Invalid {
            file: file.into(),
            message: "the file is empty".into(),
        });
    }
    match Format::from_name(file) {
        Some(Format::Obj) => obj::parse(file, bytes),
        Some(Format::Stl) => stl::parse(file, bytes),
        Some(Format::Ply) => ply::parse(file, bytes),
        None => Err(MeshError::UnknownFormat { file: file.into() }),
    }
}

/// Parses and cleans a mesh file: the [`Mesh`] and the warnings about it.
pub fn import(
    file: &str,
    bytes: &[u8],
    options: &ImportOptions,
) -> Result<(Mesh, Vec<Warning>), MeshError> {
    let raw = parse(file, bytes)?;
    clean::clean(file, raw, options)
}

impl Mesh {
    /// The corner positions of a face.
    pub fn corners(&self, face: usize) -> impl Iterator<Item = DVec3> + '_ {
        self.faces[face]
            .verts
            .iter()
            .map(|&v| self.positions[v as usize])
    }

    /// The (Newell) normal of a face, of length twice... normalised.
    pub fn normal(&self, face: usize) -> DVec3 {
        self.newell(face).normalize_or_zero()
    }

    /// The area of a face in mm².
    pub fn face_area(&self, face: usize) -> f64 {
        self.newell(face).length() * 0.5
    }

    /// [`newell`] of a face's corners, read in place.
    fn newell(&self, face: usize) -> DVec3 {
        let verts = &self.faces[face].verts;
        let at = |i: usize| self.positions[verts[i % verts.len()] as usize];
        (0..verts.len())
            .map(|i| newell_term(at(i), at(i + 1)))
            .sum()
    }

    /// The total surface area in mm².
    pub fn area(&self) -> f64 {
        (0..self.faces.len()).map(|f| self.face_area(f)).sum()
    }

    /// The bounding box `(min, max)`.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for p in &self.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        (lo, hi)
    }
}

/// Newell's normal of a polygon: its direction is the normal, its length twice the area.
pub fn newell(points: &[DVec3]) -> DVec3 {
    let n = points.len();
    (0..n)
        .map(|i| newell_term(points[i], points[(i + 1) % n]))
        .sum()
}

/// [`newell`] of the polygon `verts` with its corners at `positions`, without gathering them (the same sum).
pub(crate) fn newell_at(positions: &[DVec3], verts: &[u32]) -> DVec3 {
    let n = verts.len();
    (0..n)
        .map(|i| {
            newell_term(
                positions[verts[i] as usize],
                positions[verts[(i + 1) % n] as usize],
            )
        })
        .sum()
}

/// One edge's term of [`newell`].
fn newell_term(a: DVec3, b: DVec3) -> DVec3 {
    DVec3::new(
        (a.y - b.y) * (a.z + b.z),
        (a.z - b.z) * (a.x + b.x),
        (a.x - b.x) * (a.y + b.y),
    )
}
