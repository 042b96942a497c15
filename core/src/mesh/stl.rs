//! STL, ASCII and binary, with `stl_io`.

use super::{MeshError, RawFace, RawMesh};
use std::io::Cursor;

/// Parses STL bytes (binary or ASCII).
pub fn parse(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let err = |at: String, message: String| MeshError::Parse {
        file: file.into(),
        at,
        message,
    };
    let binary_size = |n: u64| 84 + 50 * n;
    let declared = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let is_binary = declared.is_some_and(|n| binary_size(n) == bytes.len() as u64);
    let looks_ascii =
        bytes.trim_ascii_start().starts_with(b"solid") && std::str::from_utf8(bytes).is_ok();
    let mesh = if is_binary {
        // A binary file whose 80-byte header starts with "solid" would be taken for ASCII by stl_io: blank it.
        let mut copy = bytes.to_vec();
        copy[..5].copy_from_slice(b"     ");
        stl_io::read_stl(&mut Cursor::new(copy))
            .map_err(|e| err("byte 84".into(), e.to_string()))?
    } else if looks_ascii {
        let text = String::from_utf8_lossy(bytes);
        // stl_io wants exactly "solid " with a name.
        let fixed = if text.trim_start().starts_with("solid ") {
            text.trim_start().to_string()
        } else {
            text.trim_start().replacen("solid", "solid mesh", 1)
        };
        stl_io::read_stl(&mut Cursor::new(fixed.into_bytes()))
            .map_err(|e| err("its text".into(), format!("not a valid ASCII STL: {e}")))?
    } else if let Some(n) = declared {
        return Err(err(
            format!("byte {}", bytes.len()),
            format!(
                "a binary STL declaring {n} triangles must be {} bytes long, but the file has {} bytes: it is truncated or not an STL file",
                binary_size(n),
                bytes.len()
            ),
        ));
    } else {
        return Err(err(
            format!("byte {}", bytes.len()),
            "too short for a binary STL (84 bytes at least) and not ASCII STL".into(),
        ));
    };
    let positions = mesh
        .vertices
        .iter()
        .map(|v| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let faces = mesh
        .faces
        .iter()
        .map(|f| RawFace {
            verts: f.vertices.to_vec(),
            group: 0,
            material: 0,
        })
        .collect();
    Ok(RawMesh {
        positions,
        faces,
        groups: vec![String::new()],
        materials: vec![String::new()],
    })
}
