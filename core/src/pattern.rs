//! The pattern document, `foldmold.pattern/1` (see `shared/docs/pattern-format.md`).
//!
//! These types serialise to exactly the JSON the format describes. They are the exchange type between the
//! unfolder, the exporters, the tool-path planner, the drivers and the daemon. All lengths are millimetres on
//! the sheet; the origin is the sheet's top-left corner, x to the right, y down.

use serde::{Deserialize, Serialize};

/// The schema tag written into every pattern document.
pub const SCHEMA: &str = "foldmold.pattern/1";

/// A point on a page, in mm: `[x, y]` with y down.
pub type Point2 = [f64; 2];
/// A point in model space after scaling, in mm.
pub type Point3 = [f64; 3];

/// A whole pattern: pieces placed on sheets, and the paths a cutter follows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pattern {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Always `"mm"`.
    pub units: String,
    /// What mesh the pattern was made from.
    pub mesh: MeshInfo,
    /// The sheet every page is cut from.
    pub sheet: SheetInfo,
    /// The material of the sheets.
    pub material: MaterialInfo,
    /// Number of pages (sheets) used.
    pub pages: usize,
    /// Every cuttable piece.
    pub pieces: Vec<Piece>,
    /// Exactly what the cutter does, in order.
    pub paths: Vec<Path>,
    /// Conditions the maker should know of before cutting.
    #[serde(default)]
    pub warnings: Vec<Warning>,
}

/// The source mesh of a pattern.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshInfo {
    /// The mesh's file name (no directories).
    pub file: String,
    /// Vertex count after welding.
    pub vertices: usize,
    /// Face count of the unfolded mesh.
    pub faces: usize,
    /// Factor applied to the file's coordinates: `xyz = file × scale`.
    pub scale: f64,
    /// Outward offset of the surface in mm (cavity compensation), 0 when none.
    #[serde(default)]
    pub offset: f64,
    /// The input's face count when the mesh was simplified or refined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simplified_from: Option<usize>,
    /// The largest distance of the simplified surface from the input's, in mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deviation: Option<f64>,
}

/// The sheet (page) size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SheetInfo {
    /// Preset name, or `"custom"`.
    pub name: String,
    /// Width in mm.
    pub width: f64,
    /// Height in mm.
    pub height: f64,
    /// Nothing is placed closer than this to a sheet edge, in mm.
    pub margin: f64,
}

/// The sheet material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MaterialInfo {
    /// Preset name.
    pub name: String,
    /// Thickness in mm.
    pub thickness: f64,
}

/// What a piece is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PieceKind {
    /// Fold-connected faces of the mesh, with their joinery.
    Island,
    /// A support rib.
    Rib,
}

/// One cuttable piece on a page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    /// Unique name (`A`, `B`, ... for islands).
    pub id: String,
    /// Island or rib.
    pub kind: PieceKind,
    /// The page (0-based) the piece is on.
    pub page: usize,
    /// The closed outer cut outline with joinery, no repeated last point; a simple polygon.
    pub outline: Vec<Point2>,
    /// Closed polygons cut inside the outline (slots, holes).
    #[serde(default)]
    pub holes: Vec<Vec<Point2>>,
    /// The mesh faces on this piece (islands only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faces: Vec<Face>,
    /// Mesh edges inside and on the border of this piece (islands only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub edges: Vec<Edge>,
    /// Rib plane axis (ribs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<Axis>,
    /// Rib plane offset in model space, mm (ribs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    /// Where a rib lies in model space (ribs only): `[a, b, c, d, e, f]` takes a point `(x, y)` of the page to
    /// the rib's plane, `u = a·x + b·y + c`, `v = d·x + e·y + f`, where `(u, v)` are the model coordinates along
    /// the plane's other two axes in order (`y, z` for an `x` rib, `x, z` for `y`, `x, y` for `z`) and the third
    /// is `offset`. So the outline and holes can be shown in 3D where the rib goes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_model: Option<[f64; 6]>,
    /// The name printed on the piece.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The piece's material when the mold uses several (every page holds one material); absent: the
    /// pattern's `material`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
}

/// A model axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The X axis.
    X,
    /// The Y axis.
    Y,
    /// The Z axis.
    Z,
}

/// A mesh face placed on a page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Face {
    /// Index of the face in the input file (0-based, file order).
    pub source: usize,
    /// Corners in model space after scaling.
    pub xyz: Vec<Point3>,
    /// The same corners, in the same order, on the page.
    pub uv: Vec<Point2>,
}

/// What a mesh edge of an island is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeKind {
    /// Stays connected; scored when it bends.
    Fold,
    /// A seam between pieces (or a free border of the mesh).
    Joint,
}

/// The joinery on a seam.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Two outward tabs glued together.
    GlueTab,
    /// Interlocking teeth and gaps.
    Sawtooth,
    /// Pins on one edge, slots on the other.
    Pin,
    /// No feature.
    Plain,
}

impl JointKind {
    /// The name used in settings and in the pattern file.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::GlueTab => "glue_tab",
            JointKind::Sawtooth => "sawtooth",
            JointKind::Pin => "pin",
            JointKind::Plain => "plain",
        }
    }
}

/// A mesh edge of an island, by mesh vertex index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    /// First vertex (mesh index after welding).
    pub a: usize,
    /// Second vertex.
    pub b: usize,
    /// Fold or joint.
    pub kind: EdgeKind,
    /// Dihedral fold angle in degrees, positive = mountain as seen from the printed side (folds only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<f64>,
    /// The joinery (joints only): `glue_tab`, `sawtooth`, `pin`, `plain`, or another joint kind of the tile set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<String>,
    /// The piece on the other side of the seam (joints only; absent on a free border).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mate: Option<String>,
    /// The number printed on both mating edges.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

/// The kind of a path, which is also its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Blue `#0000ff`: labels and marks drawn as single-stroke lines.
    Draw,
    /// Green `#00ff00`: cut partway, for folds and bend lines.
    Score,
    /// Red `#ff0000`: cut through.
    Cut,
}

impl PathKind {
    /// The colour of the kind as `#rrggbb`.
    pub fn colour(self) -> &'static str {
        match self {
            PathKind::Cut => "#ff0000",
            PathKind::Score => "#00ff00",
            PathKind::Draw => "#0000ff",
        }
    }
    /// The colour as RGB bytes.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            PathKind::Cut => [255, 0, 0],
            PathKind::Score => [0, 255, 0],
            PathKind::Draw => [0, 0, 255],
        }
    }
    /// The name used in the pattern file and in settings (`cut`, `score`, `draw`).
    pub fn as_str(self) -> &'static str {
        match self {
            PathKind::Cut => "cut",
            PathKind::Score => "score",
            PathKind::Draw => "draw",
        }
    }
}

/// One path the cutter follows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// The page it is on.
    pub page: usize,
    /// Cut, score or draw.
    pub kind: PathKind,
    /// The piece it belongs to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piece: Option<String>,
    /// Whether the last point joins the first.
    pub closed: bool,
    /// The points, in mm on the page.
    pub points: Vec<Point2>,
}

/// A condition the maker should know of before cutting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// A stable kebab-case word (`several-components`, `tab-shortened`, ...).
    pub code: String,
    /// The piece it concerns, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piece: Option<String>,
    /// What is wrong and what to do, in plain words.
    pub message: String,
}

impl Warning {
    /// A warning not tied to a piece.
    pub fn new(code: &str, message: impl Into<String>) -> Self {
        Warning {
            code: code.to_string(),
            piece: None,
            message: message.into(),
        }
    }
    /// A warning about one piece.
    pub fn for_piece(code: &str, piece: &str, message: impl Into<String>) -> Self {
        Warning {
            code: code.to_string(),
            piece: Some(piece.to_string()),
            message: message.into(),
        }
    }
}

/// Why a pattern document could not be read.
#[derive(Debug, thiserror::Error)]
pub enum PatternError {
    /// Not JSON, or not the shape of a pattern.
    #[error("not a FoldMold pattern: {0}")]
    Json(#[from] serde_json::Error),
    /// A pattern of another schema.
    #[error("unsupported pattern schema {found:?}: this FoldMold reads {SCHEMA:?}")]
    Schema {
        /// The schema the document declares.
        found: String,
    },
    /// A path or piece that refers to a page the pattern does not have, or a non-finite number.
    #[error("invalid pattern: {0}")]
    Invalid(String),
}

impl Pattern {
    /// Reads a pattern document from JSON, checking its schema and that its paths are usable.
    pub fn from_json(text: &str) -> Result<Pattern, PatternError> {
        let pattern: Pattern = serde_json::from_str(text)?;
        if pattern.schema != SCHEMA {
            return Err(PatternError::Schema {
                found: pattern.schema,
            });
        }
        for (i, path) in pattern.paths.iter().enumerate() {
            if path.page >= pattern.pages {
                return Err(PatternError::Invalid(format!(
                    "path {i} is on page {} but the pattern has {} pages",
                    path.page, pattern.pages
                )));
            }
            if path.points.iter().flatten().any(|c| !c.is_finite()) {
                return Err(PatternError::Invalid(format!(
                    "path {i} has a coordinate that is not a finite number"
                )));
            }
        }
        if !(pattern.sheet.width.is_finite() && pattern.sheet.height.is_finite())
            || pattern.sheet.width <= 0.0
            || pattern.sheet.height <= 0.0
        {
            return Err(PatternError::Invalid(
                "the sheet size must be positive".into(),
            ));
        }
        Ok(pattern)
    }

    /// Writes the pattern as pretty JSON.
    ///
    /// The text is exactly the bytes [`Pattern::write_json`] streams, so a file written either way is the same.
    pub fn to_json(&self) -> String {
        let mut bytes = Vec::with_capacity(128);
        // Serialising plain data with string keys into memory cannot fail, and serde_json writes only UTF-8.
        if self.write_json(&mut bytes).is_err() {
            return String::new();
        }
        String::from_utf8(bytes).unwrap_or_default()
    }

    /// Streams the pattern as pretty JSON into `w`, the same bytes as [`Pattern::to_json`], without building the
    /// whole text in memory first (a 100,000-face pattern is over 130 MB of JSON).
    ///
    /// `w` gets many small writes: give it a [`std::io::BufWriter`] over a file or socket. The writer is not
    /// flushed here. The error is the writer's own I/O error (disk full, broken pipe, ...); serialising the
    /// pattern's plain data cannot fail otherwise.
    pub fn write_json<W: std::io::Write>(&self, w: W) -> std::io::Result<()> {
        let mut ser = serde_json::Serializer::with_formatter(w, Pretty::default());
        self.serialize(&mut ser).map_err(std::io::Error::from)
    }

    /// Paths on one page, in cutting order.
    pub fn paths_on(&self, page: usize) -> impl Iterator<Item = &Path> {
        self.paths.iter().filter(move |p| p.page == page)
    }

    /// Total length of the paths of one kind, in mm.
    pub fn length_of(&self, kind: PathKind) -> f64 {
        self.paths
            .iter()
            .filter(|p| p.kind == kind)
            .map(path_length)
            .sum()
    }
}

/// serde_json's pretty form (two spaces a level), byte for byte, written with one `write_all` for each line
/// break and its indent instead of one for the break and one for every level: a pattern's JSON is mostly short
/// lines of one number several levels deep, and the per-level writes were a third of the time it took to write.
#[derive(Default)]
struct Pretty {
    depth: usize,
    has_value: bool,
}

/// A comma, a line break and the indent of [`INDENT_LEVELS`] levels; the indent of fewer levels is a prefix.
const BREAKS: &[u8; 2 + 2 * INDENT_LEVELS] = &{
    let mut b = [b' '; 2 + 2 * INDENT_LEVELS];
    b[0] = b',';
    b[1] = b'\n';
    b
};
/// How deep an indent [`BREAKS`] holds; deeper ones are written in steps (no pattern nests that deep).
const INDENT_LEVELS: usize = 32;

impl Pretty {
    /// A line break (after a comma when `comma`) and the indent of the current depth.
    #[inline]
    fn line<W: ?Sized + std::io::Write>(&self, w: &mut W, comma: bool) -> std::io::Result<()> {
        let from = usize::from(!comma);
        if self.depth <= INDENT_LEVELS {
            w.write_all(&BREAKS[from..2 + 2 * self.depth])
        } else {
            w.write_all(&BREAKS[from..])?;
            for _ in INDENT_LEVELS..self.depth {
                w.write_all(b"  ")?;
            }
            Ok(())
        }
    }

    /// Opens an array or object with its `bracket`, one level deeper.
    #[inline]
    fn open<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        bracket: &[u8],
    ) -> std::io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(bracket)
    }

    /// Closes an array or object with its `bracket`, on a line of its own when it held anything.
    #[inline]
    fn close<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        bracket: &[u8],
    ) -> std::io::Result<()> {
        self.depth -= 1;
        if self.has_value {
            self.line(w, false)?;
        }
        w.write_all(bracket)
    }
}

impl serde_json::ser::Formatter for Pretty {
    #[inline]
    fn begin_array<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.open(w, b"[")
    }

    #[inline]
    fn end_array<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.close(w, b"]")
    }

    #[inline]
    fn begin_array_value<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        self.line(w, !first)
    }

    #[inline]
    fn end_array_value<W: ?Sized + std::io::Write>(&mut self, _w: &mut W) -> std::io::Result<()> {
        self.has_value = true;
        Ok(())
    }

    #[inline]
    fn begin_object<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.open(w, b"{")
    }

    #[inline]
    fn end_object<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        self.close(w, b"}")
    }

    #[inline]
    fn begin_object_key<W: ?Sized + std::io::Write>(
        &mut self,
        w: &mut W,
        first: bool,
    ) -> std::io::Result<()> {
        self.line(w, !first)
    }

    #[inline]
    fn begin_object_value<W: ?Sized + std::io::Write>(&mut self, w: &mut W) -> std::io::Result<()> {
        w.write_all(b": ")
    }

    #[inline]
    fn end_object_value<W: ?Sized + std::io::Write>(&mut self, _w: &mut W) -> std::io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

/// The length of a path in mm, closing it when it is closed.
pub fn path_length(path: &Path) -> f64 {
    let mut len: f64 = path.points.windows(2).map(|w| dist(w[0], w[1])).sum();
    if path.closed && path.points.len() > 2 {
        len += dist(path.points[path.points.len() - 1], path.points[0]);
    }
    len
}

fn dist(a: Point2, b: Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::uv_sphere;
    use crate::settings::Settings;

    #[test]
    fn streamed_json_is_byte_for_byte_the_json_text() {
        let obj = uv_sphere(40.0, 16, 10).to_obj("sphere");
        let made = crate::generate("sphere.obj", obj.as_bytes(), &Settings::default()).unwrap();
        let text = made.pattern.to_json();
        let mut streamed = Vec::new();
        made.pattern.write_json(&mut streamed).unwrap();
        assert_eq!(streamed, text.as_bytes());
        assert!(text.starts_with("{\n  \"schema\": \"foldmold.pattern/1\","));
        assert_eq!(
            text,
            serde_json::to_string_pretty(&made.pattern).unwrap(),
            "the text is serde_json's pretty form, as before"
        );
        assert_eq!(Pattern::from_json(&text).unwrap(), made.pattern);
    }

    #[test]
    fn the_line_at_a_time_formatter_writes_serde_jsons_pretty_form() {
        // Nested past the indent table, with empty arrays and objects, strings, numbers and nulls.
        let mut v = serde_json::json!({"a": [], "b": {}, "c": [1.5, -0.0, 1e300, "x\"y", null, {"d": [[]]}]});
        for k in 0..40 {
            v = serde_json::json!({ "k": k, "v": [v.clone(), [k, {"e": {}}]], "w": {} });
        }
        let mut ours = Vec::new();
        let mut ser = serde_json::Serializer::with_formatter(&mut ours, Pretty::default());
        v.serialize(&mut ser).unwrap();
        assert_eq!(
            String::from_utf8(ours).unwrap(),
            serde_json::to_string_pretty(&v).unwrap()
        );
        // Some lines are indented deeper than the table holds.
        let deep = format!("\n{}\"", "  ".repeat(INDENT_LEVELS + 10));
        assert!(serde_json::to_string_pretty(&v).unwrap().contains(&deep));
    }

    #[test]
    fn a_failing_writer_gives_its_own_io_error() {
        struct Full;
        impl std::io::Write for Full {
            fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
                Err(std::io::Error::new(
                    std::io::ErrorKind::StorageFull,
                    "disk full",
                ))
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let obj = crate::primitives::cube(20.0).to_obj("cube");
        let made = crate::generate("cube.obj", obj.as_bytes(), &Settings::default()).unwrap();
        let err = made.pattern.write_json(Full).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::StorageFull);
    }
}
