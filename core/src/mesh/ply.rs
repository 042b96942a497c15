//! PLY, ASCII and binary, with `ply-rs-bw`.

use super::{MeshError, RawFace, RawMesh};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};

/// Parses PLY bytes.
pub fn parse(file: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let err = |at: &str, message: String| MeshError::Parse {
        file: file.into(),
        at: at.into(),
        message,
    };
    check_header_counts(bytes).map_err(|m| err("the header", m))?;
    let parser = Parser::<DefaultElement>::new();
    let ply = parser
        .read_ply(&mut &bytes[..])
        .map_err(|e| err("its data", format!("not a valid PLY file: {e}")))?;
    let vertices = ply
        .payload
        .get("vertex")
        .ok_or_else(|| err("the header", "no `vertex` element".into()))?;
    let mut positions = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.iter().enumerate() {
        let mut p = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            p[k] = v.get(*name).and_then(scalar).ok_or_else(|| {
                err(
                    &format!("vertex {i}"),
                    format!("vertex {i} has no numeric `{name}`"),
                )
            })?;
        }
        positions.push(p);
    }
    let mut faces = Vec::new();
    if let Some(list) = ply.payload.get("face") {
        for (i, f) in list.iter().enumerate() {
            let idx = f
                .get("vertex_indices")
                .or_else(|| f.get("vertex_index"))
                .and_then(indices)
                .ok_or_else(|| {
                    err(
                        &format!("face {i}"),
                        format!("face {i} has no `vertex_indices` list"),
                    )
                })?;
            let mut verts = Vec::with_capacity(idx.len());
            for v in idx {
                if v < 0 || v as usize >= positions.len() {
                    return Err(err(
                        &format!("face {i}"),
                        format!(
                            "face {i} uses vertex {v}, but the file has {} vertices",
                            positions.len()
                        ),
                    ));
                }
                verts.push(v as usize);
            }
            if verts.len() < 3 {
                return Err(err(
                    &format!("face {i}"),
                    format!("face {i} has {} vertices; a face needs 3", verts.len()),
                ));
            }
            faces.push(RawFace {
                verts,
                group: 0,
                material: 0,
            });
        }
    }
    Ok(RawMesh {
        positions,
        faces,
        groups: vec![String::new()],
        materials: vec![String::new()],
    })
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match p {
        Property::Float(v) => *v as f64,
        Property::Double(v) => *v,
        Property::Char(v) => *v as f64,
        Property::UChar(v) => *v as f64,
        Property::Short(v) => *v as f64,
        Property::UShort(v) => *v as f64,
        Property::Int(v) => *v as f64,
        Property::UInt(v) => *v as f64,
        _ => return None,
    })
}

fn indices(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

/// Refuses headers whose element counts cannot fit in the file, before anything is allocated for them.
fn check_header_counts(bytes: &[u8]) -> Result<(), String> {
    let Some(end) = find(bytes, b"end_header") else {
        return Err("no `end_header` line: not a PLY file, or a broken header".into());
    };
    let header = String::from_utf8_lossy(&bytes[..end]);
    let binary = header.lines().any(|l| l.starts_with("format binary"));
    let data = bytes.len().saturating_sub(end + b"end_header".len()) as u64;
    let mut total_min = 0u64;
    let mut current: Option<(String, u64, u64)> = None; // name, count, min bytes per element
    let mut elements = Vec::new();
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first() {
            Some(&"element") if w.len() >= 3 => {
                elements.extend(current.take());
                let count: u64 = w[2]
                    .parse()
                    .map_err(|_| format!("element count {:?} is not a number", w[2]))?;
                current = Some((w[1].to_string(), count, 0));
            }
            Some(&"property") => {
                if let Some(c) = current.as_mut() {
                    c.2 += if !binary {
                        2
                    } else if w.get(1) == Some(&"list") {
                        w.get(2).map_or(1, |t| type_size(t))
                    } else {
                        w.get(1).map_or(1, |t| type_size(t))
                    };
                }
            }
            _ => {}
        }
    }
    elements.extend(current);
    for (name, count, per) in &elements {
        total_min = total_min.saturating_add(count.saturating_mul((*per).max(1)));
        if total_min > data {
            return Err(format!(
                "the header declares {count} `{name}` elements, which need at least {total_min} bytes, but only {data} bytes follow the header: the header lies or the file is truncated"
            ));
        }
    }
    Ok(())
}

fn type_size(t: &str) -> u64 {
    match t {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => 1,
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}
