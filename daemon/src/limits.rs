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
    let paths = pattern.paths.len() as u64;
    if paths > limits.max_pattern_paths {
        return Err(refuse(
            "pattern",
            format!(
                "the pattern has {paths} paths; the limit is {} paths (limits.max_pattern_paths)",
                limits.max_pattern_paths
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
                    "path {i} has {n} points; the limit is {} points a path (limits.max_path_points): simplify \
                     the path",
                    limits.max_path_points
                ),
            ));
        }
        total += n;
    }
    if total > limits.max_pattern_points {
        return Err(refuse(
            "pattern",
            format!(
                "the pattern has {total} points in all; the limit is {} points (limits.max_pattern_points)",
                limits.max_pattern_points
            ),
        ));
    }
    Ok(())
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
}
