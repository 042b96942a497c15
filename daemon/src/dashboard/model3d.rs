//! The model the job page's 3D view draws (`GET /jobs/{id}/model.bin`): every piece of the pattern as triangles
//! in model space, islands from their faces' `xyz` and ribs from their outline at their plane
//! (`foldmold_core::ribs::piece_in_model`), with the sheet each is on.
//!
//! Sent in a compact binary form so large models get a view too: corners as 16-bit steps of the model's box
//! (0.0015 % of its size: 5 µm on a 300 mm model), 18 bytes a triangle instead of ~60 in JSON. Above
//! [`DISPLAY_TRIANGLES`] the display mesh is thinned for viewing by vertex clustering, each piece on its own so
//! every piece keeps its colour and its link to its sheet (a piece that would vanish keeps its largest triangle).
//!
//! Layout, little-endian: `FM3D`, u32 version (1), u32 length of a JSON header, the header (UTF-8, padded with
//! spaces to a multiple of 4 bytes), then per piece in the header's order its `tris` triangles, 9 × u16 each
//! (x, y, z of three corners; `lo + q / 65535 × (hi - lo)`). Header:
//! `{"lo": [x, y, z], "hi": [x, y, z], "faces": N, "triangles": n, "thinned": bool,
//!   "pieces": [{"id", "kind": "island" | "rib", "sheet" (from 1), "tris"}]}`.

use foldmold_core::pattern::{Pattern, PieceKind, Point3};
use std::collections::HashMap;

/// The most triangles the view is sent; a larger model is thinned to about this many.
pub const DISPLAY_TRIANGLES: usize = 150_000;

/// One piece of the display mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayPiece {
    /// The piece's id.
    pub id: String,
    /// Whether it is a rib.
    pub rib: bool,
    /// Its sheet, from 1.
    pub sheet: usize,
    /// Its triangles in model space, mm.
    pub tris: Vec<[Point3; 3]>,
}

/// The display mesh of a pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Display {
    /// Every piece with something to show, islands first, in the pattern's order.
    pub pieces: Vec<DisplayPiece>,
    /// The model's triangles before any thinning.
    pub faces: usize,
    /// Whether the triangles were thinned for viewing.
    pub thinned: bool,
}

impl Display {
    /// How many triangles are shown.
    pub fn triangles(&self) -> usize {
        self.pieces.iter().map(|p| p.tris.len()).sum()
    }
}

/// The pattern's pieces as triangles, thinned to at most about `budget` triangles.
pub fn display(pattern: &Pattern, budget: usize) -> Display {
    let mut pieces = Vec::new();
    for p in &pattern.pieces {
        let tris: Vec<[Point3; 3]> = match p.kind {
            PieceKind::Island => p
                .faces
                .iter()
                .flat_map(|f| {
                    (1..f.xyz.len().saturating_sub(1))
                        .map(move |k| [f.xyz[0], f.xyz[k], f.xyz[k + 1]])
                })
                .collect(),
            PieceKind::Rib => foldmold_core::ribs::piece_in_model(p).unwrap_or_default(),
        };
        let finite = tris
            .into_iter()
            .filter(|t| t.iter().flatten().all(|v| v.is_finite()))
            .collect::<Vec<_>>();
        if !finite.is_empty() {
            pieces.push(DisplayPiece {
                id: p.id.clone(),
                rib: p.kind == PieceKind::Rib,
                sheet: p.page + 1,
                tris: finite,
            });
        }
    }
    // Islands first, then ribs, each in the pattern's order.
    pieces.sort_by_key(|p| p.rib);
    let faces = pieces.iter().map(|p| p.tris.len()).sum();
    let mut shown = Display {
        pieces,
        faces,
        thinned: false,
    };
    if faces > budget {
        shown = thin(shown, budget);
    }
    shown
}

/// The bounding box of the display mesh (a unit box at the origin when it is empty).
fn bounds(d: &Display) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for c in d.pieces.iter().flat_map(|p| p.tris.iter().flatten()) {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    if lo[0] > hi[0] {
        return ([0.0; 3], [1.0; 3]);
    }
    (lo, hi)
}

fn area(t: &[Point3; 3]) -> f64 {
    let u = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
    let v = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() / 2.0
}

/// Vertex clustering on a grid over the whole model (so neighbouring pieces still meet): each corner moves to
/// the first corner seen in its cell; triangles with two corners in one cell, and repeats, are dropped. The cell
/// grows until the mesh is within `budget`.
fn thin(d: Display, budget: usize) -> Display {
    let (lo, hi) = bounds(&d);
    let size = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max).max(1e-9);
    // About `budget` triangles need about budget / 2 vertices on the surface: start from a grid that fine.
    let mut cells = ((budget as f64 / 2.0).sqrt() * 1.5).max(4.0);
    loop {
        let out = cluster(&d, lo, size / cells);
        if out.triangles() <= budget || cells <= 4.0 {
            return out;
        }
        cells *= 0.8;
    }
}

fn cluster(d: &Display, lo: [f64; 3], cell: f64) -> Display {
    let mut first: HashMap<[i64; 3], Point3> = HashMap::new();
    let key = |p: &Point3| {
        [
            ((p[0] - lo[0]) / cell).floor() as i64,
            ((p[1] - lo[1]) / cell).floor() as i64,
            ((p[2] - lo[2]) / cell).floor() as i64,
        ]
    };
    let mut pieces = Vec::with_capacity(d.pieces.len());
    for p in &d.pieces {
        let mut seen = std::collections::HashSet::new();
        let mut tris = Vec::new();
        for t in &p.tris {
            let k = t.map(|c| key(&c));
            if k[0] == k[1] || k[1] == k[2] || k[0] == k[2] {
                continue;
            }
            let mut sorted = k;
            sorted.sort_unstable();
            if !seen.insert(sorted) {
                continue;
            }
            tris.push([0, 1, 2].map(|i| *first.entry(k[i]).or_insert(t[i])));
        }
        if tris.is_empty() {
            // Too small to keep a shape at this scale: its largest triangle, so it can still be seen and picked.
            if let Some(t) = p.tris.iter().max_by(|a, b| area(a).total_cmp(&area(b))) {
                tris.push(*t);
            }
        }
        pieces.push(DisplayPiece {
            id: p.id.clone(),
            rib: p.rib,
            sheet: p.sheet,
            tris,
        });
    }
    Display {
        pieces,
        faces: d.faces,
        thinned: true,
    }
}

/// The binary form (see the module's documentation).
pub fn encode(d: &Display) -> Vec<u8> {
    let (lo, hi) = bounds(d);
    let header = serde_json::json!({
        "lo": lo,
        "hi": hi,
        "faces": d.faces,
        "triangles": d.triangles(),
        "thinned": d.thinned,
        "pieces": d.pieces.iter().map(|p| serde_json::json!({
            "id": p.id,
            "kind": if p.rib { "rib" } else { "island" },
            "sheet": p.sheet,
            "tris": p.tris.len(),
        })).collect::<Vec<_>>(),
    })
    .to_string();
    let mut header = header.into_bytes();
    while !header.len().is_multiple_of(4) {
        header.push(b' ');
    }
    let mut out = Vec::with_capacity(12 + header.len() + d.triangles() * 18);
    out.extend_from_slice(b"FM3D");
    out.extend_from_slice(&1u32.to_le_bytes());
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(&header);
    let span: Vec<f64> = (0..3).map(|k| (hi[k] - lo[k]).max(1e-9)).collect();
    for p in &d.pieces {
        for c in p.tris.iter().flatten() {
            for k in 0..3 {
                let q = ((c[k] - lo[k]) / span[k] * 65535.0)
                    .round()
                    .clamp(0.0, 65535.0) as u16;
                out.extend_from_slice(&q.to_le_bytes());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use foldmold_core::pattern::{Face, MaterialInfo, MeshInfo, Piece, SheetInfo};

    fn island(id: &str, page: usize, faces: Vec<[Point3; 3]>) -> Piece {
        Piece {
            id: id.into(),
            kind: PieceKind::Island,
            page,
            outline: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
            holes: Vec::new(),
            faces: faces
                .into_iter()
                .enumerate()
                .map(|(i, t)| Face {
                    source: i,
                    xyz: t.to_vec(),
                    uv: vec![[0.0, 0.0]; 3],
                })
                .collect(),
            edges: Vec::new(),
            axis: None,
            offset: None,
            to_model: None,
            label: None,
            material: None,
        }
    }

    fn pattern(pieces: Vec<Piece>) -> Pattern {
        Pattern {
            schema: foldmold_core::pattern::SCHEMA.into(),
            units: "mm".into(),
            mesh: MeshInfo {
                file: "t.obj".into(),
                vertices: 0,
                faces: 0,
                scale: 1.0,
                offset: 0.0,
                simplified_from: None,
                deviation: None,
            },
            sheet: SheetInfo {
                name: "a4".into(),
                width: 210.0,
                height: 297.0,
                margin: 10.0,
            },
            material: MaterialInfo {
                name: "cardstock".into(),
                thickness: 0.3,
            },
            pages: 2,
            pieces,
            paths: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// A grid of `n × n` squares (two triangles each) over `[x0, x0 + 100] × [0, 100]` at z = `z`.
    fn grid(n: usize, x0: f64, z: f64) -> Vec<[Point3; 3]> {
        let s = 100.0 / n as f64;
        let mut out = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (x0 + i as f64 * s, j as f64 * s);
                let (a, b, c, d) = ([x, y, z], [x + s, y, z], [x + s, y + s, z], [x, y + s, z]);
                out.push([a, b, c]);
                out.push([a, c, d]);
            }
        }
        out
    }

    #[test]
    fn a_large_model_is_thinned_within_the_budget_keeping_every_piece_and_its_sheet() {
        // Two pieces of 80,000 triangles each, and a tiny one of one triangle on sheet 2.
        let tiny = vec![[[50.0, 50.0, 5.0], [50.1, 50.0, 5.0], [50.0, 50.1, 5.0]]];
        let p = pattern(vec![
            island("A", 0, grid(200, 0.0, 0.0)),
            island("B", 0, grid(200, 100.0, 0.0)),
            island("C", 1, tiny.clone()),
        ]);
        let d = display(&p, 20_000);
        assert!(d.thinned);
        assert_eq!(d.faces, 160_001);
        let n = d.triangles();
        assert!((5_000..=20_000).contains(&n), "{n} triangles");
        let ids: Vec<(&str, usize)> = d.pieces.iter().map(|p| (p.id.as_str(), p.sheet)).collect();
        assert_eq!(ids, [("A", 1), ("B", 1), ("C", 2)]);
        assert_eq!(
            d.pieces[2].tris, tiny,
            "the tiny piece keeps its one triangle"
        );
        // The thinned surface covers the same ground: the area shown is the area modelled, near enough.
        for piece in &d.pieces[..2] {
            let a: f64 = piece.tris.iter().map(area).sum();
            assert!((a - 10_000.0).abs() < 1_500.0, "{}: {a} mm²", piece.id);
        }
        // A model under the budget is sent as it is.
        let d = display(&p, 200_000);
        assert!(!d.thinned);
        assert_eq!(d.triangles(), 160_001);
    }

    #[test]
    fn the_binary_form_reads_back_to_the_triangles_within_its_step() {
        let p = pattern(vec![
            island("A", 0, grid(3, 0.0, 0.0)),
            island("B", 1, grid(2, 100.0, 40.0)),
        ]);
        let d = display(&p, DISPLAY_TRIANGLES);
        let bytes = encode(&d);
        assert_eq!(&bytes[..4], b"FM3D");
        assert_eq!(u32::from_le_bytes(bytes[4..8].try_into().unwrap()), 1);
        let len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
        assert!(len.is_multiple_of(4));
        let header: serde_json::Value = serde_json::from_slice(&bytes[12..12 + len]).unwrap();
        assert_eq!(header["lo"], serde_json::json!([0.0, 0.0, 0.0]));
        assert_eq!(header["hi"], serde_json::json!([200.0, 100.0, 40.0]));
        assert_eq!(header["pieces"][0]["tris"], 18);
        assert_eq!(header["pieces"][1]["sheet"], 2);
        assert_eq!(header["pieces"][1]["kind"], "island");
        let body = &bytes[12 + len..];
        assert_eq!(body.len(), (18 + 8) * 18);
        let q: Vec<u16> = body
            .chunks(2)
            .map(|c| u16::from_le_bytes([c[0], c[1]]))
            .collect();
        let span = [200.0, 100.0, 40.0];
        let back: Vec<f64> = q
            .iter()
            .enumerate()
            .map(|(i, v)| *v as f64 / 65535.0 * span[i % 3])
            .collect();
        let sent: Vec<f64> = d
            .pieces
            .iter()
            .flat_map(|p| p.tris.iter().flatten().flatten().copied())
            .collect();
        for (a, b) in back.iter().zip(&sent) {
            assert!((a - b).abs() <= 200.0 / 65535.0, "{a} vs {b}");
        }
    }
}
