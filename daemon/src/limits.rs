//! The bounds every piece of work is checked against before it starts (the `[limits]` of the configuration):
//! faces after subdivision, corners per face, paths and points per pattern, pixels per render, settings size,
//! and the length of every message the daemon stores or sends back.

use crate::config::Limits;
use crate::error::Error;
use foldmold_core::mesh::RawMesh;
use foldmold_core::pattern::Pattern;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The bounds of work, as given to a generation process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WorkLimits {
    /// `limits.max_faces`.
    pub max_faces: u64,
    /// `limits.max_face_corners`.
    pub max_face_corners: u64,
    /// `limits.max_pattern_paths`.
    pub max_pattern_paths: u64,
    /// `limits.max_path_points`.
    pub max_path_points: u64,
    /// `limits.max_pattern_points`.
    pub max_pattern_points: u64,
    /// `limits.max_message_bytes`.
    pub max_message_bytes: usize,
}

impl From<&Limits> for WorkLimits {
    fn from(l: &Limits) -> Self {
        WorkLimits {
            max_faces: l.max_faces,
            max_face_corners: l.max_face_corners,
            max_pattern_paths: l.max_pattern_paths,
            max_path_points: l.max_path_points,
            max_pattern_points: l.max_pattern_points,
            max_message_bytes: l.max_message_bytes,
        }
    }
}

/// A refusal of a limit: the field it is about and the message naming the limit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Refusal {
    /// The field (`mesh`, `subdivide`, `pattern`, `settings`, ...).
    pub field: String,
    /// What is over which limit and what to do.
    pub message: String,
}

impl From<Refusal> for Error {
    fn from(r: Refusal) -> Self {
        Error::invalid(&r.field, r.message)
    }
}

fn refuse(field: &str, message: String) -> Refusal {
    Refusal {
        field: field.into(),
        message,
    }
}

/// Checks a parsed mesh file before any work on it: corners per face, and faces after `subdivide` rounds.
pub fn check_mesh(raw: &RawMesh, subdivide: u32, limits: &WorkLimits) -> Result<u64, Refusal> {
    if let Some((i, f)) = raw
        .faces
        .iter()
        .enumerate()
        .find(|(_, f)| f.verts.len() as u64 > limits.max_face_corners)
    {
        return Err(refuse(
            "mesh",
            format!(
                "face {} has {} corners; the limit is {} corners a face (limits.max_face_corners): split it \
                 into smaller polygons or triangulate the mesh",
                i + 1,
                f.verts.len(),
                limits.max_face_corners
            ),
        ));
    }
    let corners = raw.faces.iter().map(|f| f.verts.len());
    let faces = foldmold_core::mesh::resolution::faces_after_subdivision(corners, subdivide);
    check_faces(faces, raw.faces.len(), subdivide, limits)?;
    Ok(faces)
}

/// Checks the number of faces a mesh of `input` faces has after `subdivide` rounds (`faces`).
pub fn check_faces(
    faces: u64,
    input: usize,
    subdivide: u32,
    limits: &WorkLimits,
) -> Result<(), Refusal> {
    if faces <= limits.max_faces {
        return Ok(());
    }
    if subdivide == 0 {
        return Err(refuse(
            "mesh",
            format!(
                "the mesh has {faces} faces; the limit is {} faces (limits.max_faces): simplify it with \
                 \"faces\" or \"facet_size\", or decimate it before uploading",
                limits.max_faces
            ),
        ));
    }
    Err(refuse(
        "subdivide",
        format!(
            "subdividing the {input} faces of the mesh {subdivide} times makes {faces} faces; the limit is {} \
             faces (limits.max_faces): ask for fewer rounds of \"subdivide\" or upload a simpler mesh",
            limits.max_faces
        ),
    ))
}

/// Checks a pattern's size before it is stored or planned: paths, points per path, points in all.
pub fn check_pattern(pattern: &Pattern, limits: &WorkLimits) -> Result<(), Refusal> {
    pattern_within(pattern, limits, None)
}

/// What to do about a pattern the daemon made that is over a limit: the same mesh with less detail makes fewer,
/// larger pieces (so fewer paths and points), or the workshop raises the limit.
const MADE_TOO_LARGE: &str =
    "choose less detail (detail coarse, or a larger max_deviation) for fewer, larger \
                              pieces, or ask whoever runs the daemon to raise";

/// [`check_pattern`] for a pattern made from a mesh: a refusal says what to choose instead.
pub fn check_made_pattern(pattern: &Pattern, limits: &WorkLimits) -> Result<(), Refusal> {
    pattern_within(pattern, limits, Some(MADE_TOO_LARGE))
}

/// The checks of [`check_pattern`]; `made` is the advice for a pattern made from a mesh (else a submitted
/// pattern's).
fn pattern_within(
    pattern: &Pattern,
    limits: &WorkLimits,
    made: Option<&str>,
) -> Result<(), Refusal> {
    let advice = |key: &str, submitted: &str| match made {
        Some(m) => format!(": {m} {key}"),
        None => submitted.to_string(),
    };
    let paths = pattern.paths.len() as u64;
    if paths > limits.max_pattern_paths {
        return Err(refuse(
            "pattern",
            format!(
                "the pattern has {paths} paths; the limit is {} paths (limits.max_pattern_paths){}",
                limits.max_pattern_paths,
                advice("limits.max_pattern_paths", "")
            ),
        ));
    }
    let mut total = 0u64;
    for (i, p) in pattern.paths.iter().enumerate() {
        let n = p.points.len() as u64;
        if n > limits.max_path_points {
            return Err(refuse(
                "pattern",
                format!(
                    "path {i} has {n} points; the limit is {} points a path (limits.max_path_points){}",
                    limits.max_path_points,
                    advice("limits.max_path_points", ": simplify the path")
                ),
            ));
        }
        total += n;
    }
    if total > limits.max_pattern_points {
        return Err(refuse(
            "pattern",
            format!(
                "the pattern has {total} points in all; the limit is {} points (limits.max_pattern_points){}",
                limits.max_pattern_points,
                advice("limits.max_pattern_points", "")
            ),
        ));
    }
    Ok(())
}

/// Checks a submitted pattern document (`{"pattern": {...}}`, as JSON bytes) against the limits on paths, points
/// and pieces *before* it is parsed: one pass over the text that keeps nothing but counts, and stops at the first
/// count past its limit, so a document of 300,000 paths costs its bytes (already bounded by the upload limit)
/// and no more. Anything else wrong with the document (not JSON, wrong types) is left to the real parse, which
/// says what: only a limit is refused here.
///
/// Bounded: paths (`max_pattern_paths`), points of one path (`max_path_points`), points of all paths
/// (`max_pattern_points`); pieces (no more than paths, `max_pattern_paths`: every piece is cut by a path of its
/// own) and what the pieces hold in all (outline and hole points, faces and their corners, edges:
/// `max_pattern_points`).
pub fn prescan_submission(json: &[u8], limits: &WorkLimits) -> Result<(), Refusal> {
    use serde::de::DeserializeSeed;
    let scan = scan::Scan::new(limits);
    let mut de = serde_json::Deserializer::from_slice(json);
    match scan::Submission(&scan).deserialize(&mut de) {
        Ok(()) => Ok(()),
        Err(_) => scan.refused.into_inner().map_or(Ok(()), Err),
    }
}

/// The visitors of [`prescan_submission`]: each knows where in the document it is and ignores (without keeping)
/// everything but the arrays it counts.
mod scan {
    use super::{refuse, Refusal, WorkLimits};
    use serde::de::{DeserializeSeed, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};
    use std::cell::{Cell, RefCell};
    use std::fmt;

    pub(super) struct Scan<'a> {
        limits: &'a WorkLimits,
        pub(super) refused: RefCell<Option<Refusal>>,
        path_points: Cell<u64>,
        piece_items: Cell<u64>,
    }

    impl<'a> Scan<'a> {
        pub(super) fn new(limits: &'a WorkLimits) -> Self {
            Scan {
                limits,
                refused: RefCell::new(None),
                path_points: Cell::new(0),
                piece_items: Cell::new(0),
            }
        }

        /// Records the refusal and gives the error that stops the parse.
        fn stop<E: serde::de::Error>(&self, message: String) -> E {
            *self.refused.borrow_mut() = Some(refuse("pattern", message));
            E::custom("over a limit")
        }

        fn add_piece_items<E: serde::de::Error>(&self, n: u64) -> Result<(), E> {
            let total = self.piece_items.get() + n;
            self.piece_items.set(total);
            if total > self.limits.max_pattern_points {
                return Err(self.stop(format!(
                    "the pieces of the pattern hold more than {} points, faces and edges in all; the limit is {} \
                     (limits.max_pattern_points)",
                    self.limits.max_pattern_points, self.limits.max_pattern_points
                )));
            }
            Ok(())
        }
    }

    /// A key, compared without being kept.
    struct Key(bool);

    struct KeyIs(&'static str);

    impl<'de> DeserializeSeed<'de> for KeyIs {
        type Value = Key;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Key, D::Error> {
            d.deserialize_str(self)
        }
    }

    impl Visitor<'_> for KeyIs {
        type Value = Key;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a key")
        }
        fn visit_str<E>(self, v: &str) -> Result<Key, E> {
            Ok(Key(v == self.0))
        }
    }

    /// A key that is one of `names` (its index), or another.
    struct KeyOf(&'static [&'static str]);

    impl<'de> DeserializeSeed<'de> for KeyOf {
        type Value = Option<usize>;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Option<usize>, D::Error> {
            d.deserialize_str(self)
        }
    }

    impl Visitor<'_> for KeyOf {
        type Value = Option<usize>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a key")
        }
        fn visit_str<E>(self, v: &str) -> Result<Option<usize>, E> {
            Ok(self.0.iter().position(|n| *n == v))
        }
    }

    /// `{"pattern": PATTERN}`.
    pub(super) struct Submission<'s, 'a>(pub(super) &'s Scan<'a>);

    impl<'de> DeserializeSeed<'de> for Submission<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_map(self)
        }
    }

    impl<'de> Visitor<'de> for Submission<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(Key(is)) = map.next_key_seed(KeyIs("pattern"))? {
                if is {
                    map.next_value_seed(PatternDoc(self.0))?;
                } else {
                    map.next_value::<IgnoredAny>()?;
                }
            }
            Ok(())
        }
    }

    /// The pattern: its `paths` and `pieces` counted, the rest ignored.
    struct PatternDoc<'s, 'a>(&'s Scan<'a>);

    impl<'de> DeserializeSeed<'de> for PatternDoc<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_map(self)
        }
    }

    impl<'de> Visitor<'de> for PatternDoc<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a pattern")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(key) = map.next_key_seed(KeyOf(&["paths", "pieces"]))? {
                match key {
                    Some(0) => map.next_value_seed(Items {
                        scan: self.0,
                        what: Counted::Paths,
                    })?,
                    Some(_) => map.next_value_seed(Items {
                        scan: self.0,
                        what: Counted::Pieces,
                    })?,
                    None => {
                        map.next_value::<IgnoredAny>()?;
                    }
                }
            }
            Ok(())
        }
    }

    /// What an array holds.
    #[derive(Clone, Copy)]
    enum Counted {
        /// `pattern.paths`.
        Paths,
        /// The points of the path of this index.
        PathPoints(u64),
        /// `pattern.pieces`.
        Pieces,
    }

    struct Items<'s, 'a> {
        scan: &'s Scan<'a>,
        what: Counted,
    }

    impl<'de> DeserializeSeed<'de> for Items<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_seq(self)
        }
    }

    impl<'de> Visitor<'de> for Items<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
            let (scan, l) = (self.scan, self.scan.limits);
            let mut n = 0u64;
            loop {
                let more = match self.what {
                    Counted::Paths => seq.next_element_seed(PathDoc { scan, index: n })?,
                    Counted::Pieces => seq.next_element_seed(PieceDoc(scan))?,
                    Counted::PathPoints(_) => seq.next_element::<IgnoredAny>()?.map(|_| ()),
                };
                if more.is_none() {
                    return Ok(());
                }
                n += 1;
                match self.what {
                    Counted::Paths if n > l.max_pattern_paths => {
                        return Err(scan.stop(format!(
                            "the pattern has more than {} paths; the limit is {} paths (limits.max_pattern_paths)",
                            l.max_pattern_paths, l.max_pattern_paths
                        )))
                    }
                    Counted::Pieces if n > l.max_pattern_paths => {
                        return Err(scan.stop(format!(
                            "the pattern has more than {} pieces; the limit is {} pieces, as for paths \
                             (limits.max_pattern_paths)",
                            l.max_pattern_paths, l.max_pattern_paths
                        )))
                    }
                    Counted::PathPoints(i) => {
                        if n > l.max_path_points {
                            return Err(scan.stop(format!(
                                "path {i} has more than {} points; the limit is {} points a path \
                                 (limits.max_path_points): simplify the path",
                                l.max_path_points, l.max_path_points
                            )));
                        }
                        let total = scan.path_points.get() + 1;
                        scan.path_points.set(total);
                        if total > l.max_pattern_points {
                            return Err(scan.stop(format!(
                                "the paths of the pattern have more than {} points in all; the limit is {} points \
                                 (limits.max_pattern_points)",
                                l.max_pattern_points, l.max_pattern_points
                            )));
                        }
                    }
                    Counted::Paths | Counted::Pieces => {}
                }
            }
        }
    }

    /// One path: its `points` counted.
    struct PathDoc<'s, 'a> {
        scan: &'s Scan<'a>,
        index: u64,
    }

    impl<'de> DeserializeSeed<'de> for PathDoc<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_map(self)
        }
    }

    impl<'de> Visitor<'de> for PathDoc<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a path")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(Key(is)) = map.next_key_seed(KeyIs("points"))? {
                if is {
                    map.next_value_seed(Items {
                        scan: self.scan,
                        what: Counted::PathPoints(self.index),
                    })?;
                } else {
                    map.next_value::<IgnoredAny>()?;
                }
            }
            Ok(())
        }
    }

    /// One piece: the elements of its arrays counted, at every depth but the coordinates of a point.
    struct PieceDoc<'s, 'a>(&'s Scan<'a>);

    impl<'de> DeserializeSeed<'de> for PieceDoc<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_map(self)
        }
    }

    impl<'de> Visitor<'de> for PieceDoc<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a piece")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while map.next_key::<IgnoredAny>()?.is_some() {
                map.next_value_seed(Nested(self.0))?;
            }
            Ok(())
        }
    }

    /// Any value inside a piece: an array's elements count (a point's two or three numbers do not), an object's
    /// values are looked into, anything else is ignored.
    struct Nested<'s, 'a>(&'s Scan<'a>);

    impl<'de> DeserializeSeed<'de> for Nested<'_, '_> {
        type Value = ();
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for Nested<'_, '_> {
        type Value = ();
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a value")
        }
        fn visit_bool<E>(self, _: bool) -> Result<(), E> {
            Ok(())
        }
        fn visit_i64<E>(self, _: i64) -> Result<(), E> {
            Ok(())
        }
        fn visit_u64<E>(self, _: u64) -> Result<(), E> {
            Ok(())
        }
        fn visit_f64<E>(self, _: f64) -> Result<(), E> {
            Ok(())
        }
        fn visit_str<E>(self, _: &str) -> Result<(), E> {
            Ok(())
        }
        fn visit_unit<E>(self) -> Result<(), E> {
            Ok(())
        }
        fn visit_none<E>(self) -> Result<(), E> {
            Ok(())
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
            // A number is an element of a point, not an item: only arrays of arrays or objects count.
            while let Some(counts) = seq.next_element_seed(CountedElement(self.0))? {
                if counts {
                    self.0.add_piece_items(1)?;
                }
            }
            Ok(())
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while map.next_key::<IgnoredAny>()?.is_some() {
                map.next_value_seed(Nested(self.0))?;
            }
            Ok(())
        }
    }

    /// An element of an array inside a piece: looked into, and whether it counts (an array or an object).
    struct CountedElement<'s, 'a>(&'s Scan<'a>);

    impl<'de> DeserializeSeed<'de> for CountedElement<'_, '_> {
        type Value = bool;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<bool, D::Error> {
            d.deserialize_any(self)
        }
    }

    impl<'de> Visitor<'de> for CountedElement<'_, '_> {
        type Value = bool;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a value")
        }
        fn visit_bool<E>(self, _: bool) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_i64<E>(self, _: i64) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_u64<E>(self, _: u64) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_f64<E>(self, _: f64) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_str<E>(self, _: &str) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_unit<E>(self) -> Result<bool, E> {
            Ok(false)
        }
        fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<bool, A::Error> {
            Nested(self.0).visit_seq(seq).map(|()| true)
        }
        fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<bool, A::Error> {
            Nested(self.0).visit_map(map).map(|()| true)
        }
    }
}

/// Checks the size of a submission's settings text.
pub fn check_settings_size(bytes: usize, limits: &Limits) -> Result<(), Error> {
    if bytes as u64 > limits.max_settings_bytes {
        return Err(Error::invalid(
            "settings",
            format!(
                "the settings are {bytes} bytes; the limit is {} bytes (limits.max_settings_bytes)",
                limits.max_settings_bytes
            ),
        ));
    }
    Ok(())
}

static MESSAGE_BYTES: AtomicUsize = AtomicUsize::new(1_000);

/// Sets the length every message is cut to ([`excerpt`]); the daemon sets it from `limits.max_message_bytes`.
pub fn set_message_bytes(bytes: usize) {
    MESSAGE_BYTES.store(bytes.max(80), Ordering::Relaxed);
}

/// The message length in force.
pub fn message_bytes() -> usize {
    MESSAGE_BYTES.load(Ordering::Relaxed)
}

/// `text` cut to at most [`message_bytes`] bytes: its start and its end (where messages say what to do), with
/// what was left out said in between. Short texts come back as they are.
pub fn excerpt(text: &str) -> String {
    excerpt_to(text, message_bytes())
}

/// `text` cut to at most `max` bytes (at least 80), as [`excerpt`].
pub fn excerpt_to(text: &str, max: usize) -> String {
    let max = max.max(80);
    if text.len() <= max {
        return text.to_string();
    }
    let marker_room = 40;
    let keep = max - marker_room;
    let head_len = floor_boundary(text, keep * 2 / 3);
    let tail_start = ceil_boundary(text, text.len() - (keep - head_len));
    let left_out = tail_start - head_len;
    let mut out = String::with_capacity(max);
    out.push_str(&text[..head_len]);
    out.push_str(&format!(" […{left_out} bytes left out…] "));
    out.push_str(&text[tail_start..]);
    out
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn ceil_boundary(s: &str, mut i: usize) -> usize {
    while i < s.len() && !s.is_char_boundary(i) {
        i += 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;
    use foldmold_core::mesh::RawFace;

    fn limits() -> WorkLimits {
        WorkLimits::from(&Limits::default())
    }

    fn raw(corners: &[usize]) -> RawMesh {
        RawMesh {
            positions: vec![[0.0; 3]; 4],
            faces: corners
                .iter()
                .map(|&k| RawFace {
                    verts: (0..k).collect(),
                    group: 0,
                    material: 0,
                })
                .collect(),
            groups: vec![String::new()],
            materials: vec![String::new()],
        }
    }

    #[test]
    fn a_long_message_keeps_its_start_and_its_end_within_the_limit() {
        let long = format!(
            "line 3: {} is not a number; fix the file",
            "9".repeat(20_000_000)
        );
        let cut = excerpt_to(&long, 1000);
        assert!(cut.len() <= 1000, "{}", cut.len());
        assert!(cut.starts_with("line 3: 999"), "{cut}");
        assert!(cut.ends_with("is not a number; fix the file"), "{cut}");
        assert!(cut.contains("bytes left out"), "{cut}");
        let multibyte = "é".repeat(5000);
        let cut = excerpt_to(&multibyte, 101);
        assert!(cut.len() <= 101 && cut.contains("left out"));
        assert_eq!(excerpt_to("short", 1000), "short");
    }

    fn submission(paths: usize, points: usize, pieces: usize) -> Vec<u8> {
        let point = serde_json::json!([1.0, 2.0]);
        let path = serde_json::json!({ "page": 0, "kind": "cut", "closed": false, "points": vec![point; points] });
        let piece = serde_json::json!({ "id": "A", "kind": "island", "page": 0,
            "outline": [[0, 0], [1, 0], [1, 1]], "holes": [[[0.2, 0.2], [0.4, 0.2], [0.3, 0.4]]],
            "faces": [{ "source": 0, "xyz": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "uv": [[0, 0], [1, 0], [0, 1]] }] });
        serde_json::to_vec(&serde_json::json!({ "pattern": {
            "schema": "foldmold.pattern/1", "pages": 1,
            "paths": vec![path; paths], "pieces": vec![piece; pieces] } }))
        .unwrap()
    }

    #[test]
    fn a_submitted_pattern_is_counted_before_it_is_parsed_and_refused_at_the_first_count_past_a_limit(
    ) {
        let l = WorkLimits {
            max_pattern_paths: 10,
            max_path_points: 5,
            max_pattern_points: 30,
            ..limits()
        };
        assert_eq!(prescan_submission(&submission(10, 3, 2), &l), Ok(()));
        let err = prescan_submission(&submission(11, 1, 0), &l).unwrap_err();
        assert_eq!(err.field, "pattern");
        assert!(
            err.message.contains("more than 10 paths")
                && err.message.contains("limits.max_pattern_paths"),
            "{}",
            err.message
        );
        let err = prescan_submission(&submission(1, 6, 0), &l).unwrap_err();
        assert!(
            err.message.contains("path 0 has more than 5 points")
                && err.message.contains("limits.max_path_points"),
            "{}",
            err.message
        );
        let err = prescan_submission(&submission(7, 5, 0), &l).unwrap_err();
        assert!(
            err.message.contains("more than 30 points in all")
                && err.message.contains("limits.max_pattern_points"),
            "{}",
            err.message
        );
        let roomy = WorkLimits {
            max_pattern_points: 1000,
            ..l
        };
        let err = prescan_submission(&submission(1, 1, 11), &roomy).unwrap_err();
        assert!(
            err.message.contains("more than 10 pieces"),
            "{}",
            err.message
        );
        // Each piece above holds 3 outline points, 1 hole of 3 points, 1 face of 3 + 3 corners: 14 items.
        let err = prescan_submission(&submission(1, 1, 3), &l).unwrap_err();
        assert!(
            err.message
                .contains("pieces of the pattern hold more than 30")
                && err.message.contains("limits.max_pattern_points"),
            "{}",
            err.message
        );
        // The counting stops at the limit: what follows is never read (here, a cut-off document).
        let mut cut = submission(11, 1, 0);
        cut.truncate(cut.len() - 10);
        assert!(prescan_submission(&cut, &l).is_err());
        // Anything but a limit is left to the parse that says what is wrong.
        for other in [
            &b"not json"[..],
            b"[1, 2]",
            b"{\"pattern\": {\"paths\": 3}}",
            b"{\"pattern\": {\"paths\": [1, 2",
        ] {
            assert_eq!(prescan_submission(other, &l), Ok(()));
        }
    }

    #[test]
    fn subdivision_past_the_face_limit_is_refused_naming_the_limit() {
        let l = limits();
        let tris = raw(&[3; 1000]);
        assert_eq!(check_mesh(&tris, 0, &l), Ok(1000));
        let err = check_mesh(&tris, 4, &l).unwrap_err();
        assert_eq!(err.field, "subdivide");
        assert!(
            err.message.contains("256000 faces") && err.message.contains("limits.max_faces"),
            "{}",
            err.message
        );
        let err = check_mesh(&raw(&[3, 5000]), 0, &l).unwrap_err();
        assert_eq!(err.field, "mesh");
        assert!(
            err.message.contains("face 2 has 5000 corners")
                && err.message.contains("max_face_corners")
        );
    }

    #[test]
    fn a_made_pattern_over_a_limit_says_to_choose_less_detail_a_submitted_one_does_not() {
        let cube =
            "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
                    f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
        let made = foldmold_core::generate("cube.obj", cube.as_bytes(), &Default::default())
            .expect("a cube");
        let paths = made.pattern.paths.len() as u64;
        assert!(paths > 10, "{paths}");
        let l = WorkLimits {
            max_pattern_paths: 10,
            ..limits()
        };
        let err = check_made_pattern(&made.pattern, &l).unwrap_err();
        assert_eq!(err.field, "pattern");
        assert_eq!(
            err.message,
            format!(
                "the pattern has {paths} paths; the limit is 10 paths (limits.max_pattern_paths): choose less \
                 detail (detail coarse, or a larger max_deviation) for fewer, larger pieces, or ask whoever runs \
                 the daemon to raise limits.max_pattern_paths"
            )
        );
        let err = check_pattern(&made.pattern, &l).unwrap_err();
        assert_eq!(
            err.message,
            format!(
                "the pattern has {paths} paths; the limit is 10 paths (limits.max_pattern_paths)"
            )
        );
        let few_points = WorkLimits {
            max_path_points: 2,
            ..limits()
        };
        let err = check_made_pattern(&made.pattern, &few_points).unwrap_err();
        assert!(
            err.message.ends_with("(limits.max_path_points): choose less detail (detail coarse, or a larger \
                                   max_deviation) for fewer, larger pieces, or ask whoever runs the daemon to \
                                   raise limits.max_path_points"),
            "{}",
            err.message
        );
        assert!(check_pattern(&made.pattern, &few_points)
            .unwrap_err()
            .message
            .ends_with(": simplify the path"));
        // The defaults take it.
        assert_eq!(check_made_pattern(&made.pattern, &limits()), Ok(()));
    }
}
