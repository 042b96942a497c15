//! Wavefront OBJ: vertices, polygon faces, groups (`g`, `o`) and materials (`usemtl`) per face.
//!
//! A small line parser of our own rather than `tobj`: tobj renumbers vertices per object (we need the file's
//! vertex indices for user-chosen seams), reports errors without a line number, and drops `usemtl` names unless
//! the `.mtl` file is loaded (we only need the names).

use super::{MeshError, RawFace, RawMesh};
use std::collections::HashMap;

/// Parses OBJ text.
pub fn parse(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let text = std::str::from_utf8(bytes).map_err(|e| MeshError::Parse {
        file: file.into(),
        at: format!("byte {}", e.valid_up_to()),
        message: "the file is not text (not UTF-8); is it really an OBJ file?".into(),
    })?;
    let mut raw = RawMesh::default();
    raw.groups.push(String::new());
    raw.materials.push(String::new());
    let mut group = 0u32;
    let mut material = 0u32;
    let mut group_index = HashMap::from([(String::new(), 0u32)]);
    let mut material_index = HashMap::from([(String::new(), 0u32)]);
    let err = |line: usize, message: String| MeshError::Parse {
        file: file.into(),
        at: format!("line {line}"),
        message,
    };
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        let mut words = line.split_whitespace();
        let Some(tag) = words.next() else { continue };
        match tag {
            "v" => {
                let mut p = [0.0f64; 3];
                for (i, c) in p.iter_mut().enumerate() {
                    let w = words.next().ok_or_else(|| {
                        err(line_no, format!("a vertex needs 3 coordinates, found {i}"))
                    })?;
                    *c = w
                        .parse()
                        .map_err(|_| err(line_no, format!("{w:?} is not a number")))?;
                    if !c.is_finite() {
                        return Err(err(
                            line_no,
                            format!("coordinate {w:?} is not a finite number"),
                        ));
                    }
                }
                raw.positions.push(p);
            }
            "f" => {
                let mut verts = Vec::with_capacity(4);
                for w in words {
                    let idx = w.split('/').next().unwrap_or("");
                    let i: i64 = idx
                        .parse()
                        .map_err(|_| err(line_no, format!("{w:?} is not a vertex index")))?;
                    let count = raw.positions.len() as i64;
                    let resolved = if i > 0 {
                        i - 1
                    } else if i < 0 {
                        count + i
                    } else {
                        return Err(err(
                            line_no,
                            "vertex index 0 does not exist: OBJ indices start at 1".into(),
                        ));
                    };
                    if resolved < 0 || resolved >= count {
                        return Err(err(
                            line_no,
                            format!("vertex index {i} is out of range: only {count} vertices are defined before this line"),
                        ));
                    }
                    verts.push(resolved as usize);
                }
                if verts.len() < 3 {
                    return Err(err(
                        line_no,
                        format!("a face needs at least 3 vertices, found {}", verts.len()),
                    ));
                }
                raw.faces.push(RawFace {
                    verts,
                    group,
                    material,
                });
            }
            "g" | "o" => {
                let name = words.collect::<Vec<_>>().join(" ");
                group = intern(&mut raw.groups, &mut group_index, name);
            }
            "usemtl" => {
                let name = words.collect::<Vec<_>>().join(" ");
                material = intern(&mut raw.materials, &mut material_index, name);
            }
            _ => {}
        }
    }
    Ok(raw)
}

/// The index of `name` in `names` (looked up in `index`), added at the end when new: one lookup per name, so a
/// file with very many group or material names stays linear.
fn intern(names: &mut Vec<String>, index: &mut HashMap<String, u32>, name: String) -> u32 {
    if let Some(&i) = index.get(&name) {
        return i;
    }
    let i = names.len() as u32;
    index.insert(name.clone(), i);
    names.push(name);
    i
}
