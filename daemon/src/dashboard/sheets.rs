//! What the dashboard says about each sheet of a job: its material (a rib sheet is often cardboard while the skin
//! is kraft-board), its pieces, its cut length; read from the stored pattern once and kept in a small cache by the
//! pattern's hash (a pattern never changes under its hash).

use crate::api::State;
use crate::model::Job;
use foldmold_core::pattern::{path_length, PathKind, Pattern, PieceKind};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// The most patterns' summaries kept.
const CACHED: usize = 64;

/// One sheet of a pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Sheet {
    /// The material the sheet is cut from.
    pub material: String,
    /// Its pieces' names, in pattern order.
    pub pieces: Vec<String>,
    /// How many of them are islands (skin).
    pub islands: usize,
    /// How many of them are ribs.
    pub ribs: usize,
    /// Total length of its cut paths, mm.
    pub cut_mm: f64,
}

/// The sheets of a pattern.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// One entry per page.
    pub sheets: Vec<Sheet>,
    /// Total cut length, mm.
    pub cut_mm: f64,
    /// Total score length, mm.
    pub score_mm: f64,
    /// The pattern's main material.
    pub material: String,
    /// The sheet's width and height, mm (so a preview keeps its place before it loads).
    pub sheet_mm: [f64; 2],
    /// The sheet's name in the pattern (`a4`, `cameo-12x12`, `300x200`).
    pub sheet: String,
}

impl Summary {
    /// The summary of a pattern.
    pub fn of(pattern: &Pattern) -> Summary {
        let main = pattern.material.name.clone();
        let mut sheets: Vec<Sheet> = (0..pattern.pages)
            .map(|_| Sheet {
                material: String::new(),
                pieces: Vec::new(),
                islands: 0,
                ribs: 0,
                cut_mm: 0.0,
            })
            .collect();
        for piece in &pattern.pieces {
            let Some(sheet) = sheets.get_mut(piece.page) else {
                continue;
            };
            let material = piece.material.clone().unwrap_or_else(|| main.clone());
            if sheet.material.is_empty() {
                sheet.material = material;
            } else if !sheet.material.split(" + ").any(|m| m == material) {
                sheet.material = format!("{} + {material}", sheet.material);
            }
            sheet.pieces.push(piece.id.clone());
            match piece.kind {
                PieceKind::Island => sheet.islands += 1,
                PieceKind::Rib => sheet.ribs += 1,
            }
        }
        for path in &pattern.paths {
            if path.kind == PathKind::Cut {
                if let Some(sheet) = sheets.get_mut(path.page) {
                    sheet.cut_mm += path_length(path);
                }
            }
        }
        for sheet in &mut sheets {
            if sheet.material.is_empty() {
                sheet.material = main.clone();
            }
        }
        Summary {
            sheets,
            cut_mm: pattern.length_of(PathKind::Cut),
            score_mm: pattern.length_of(PathKind::Score),
            material: main,
            sheet_mm: [pattern.sheet.width, pattern.sheet.height],
            sheet: pattern.sheet.name.clone(),
        }
    }

    /// The material of sheet `page` (0-based), or the main material for a sheet the pattern does not have.
    pub fn material_of(&self, page: i64) -> &str {
        usize::try_from(page)
            .ok()
            .and_then(|p| self.sheets.get(p))
            .map_or(self.material.as_str(), |s| s.material.as_str())
    }

    /// Whether the sheets use more than one material.
    pub fn mixed(&self) -> bool {
        self.sheets.iter().any(|s| s.material != self.material)
    }
}

fn cache() -> &'static Mutex<HashMap<String, Arc<Summary>>> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<Summary>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// The summary of a job's pattern, or `None` when it has none or it cannot be read (the page then shows the job's
/// own material, and says nothing per sheet).
pub async fn of_job(app: &State, job: &Job) -> Option<Arc<Summary>> {
    let sha = job.pattern_sha256.clone()?;
    if let Some(s) = cache().lock().ok()?.get(&sha) {
        return Some(s.clone());
    }
    let text = match app.pattern_text(&sha).await {
        Ok(t) => t,
        Err(e) => {
            tracing::warn!(
                job = job.id,
                "the dashboard could not read the pattern: {e}"
            );
            return None;
        }
    };
    let summary = tokio::task::spawn_blocking(move || {
        Pattern::from_json(&text).ok().map(|p| Summary::of(&p))
    })
    .await
    .ok()??;
    let summary = Arc::new(summary);
    if let Ok(mut c) = cache().lock() {
        if c.len() >= CACHED {
            c.clear();
        }
        c.insert(sha, summary.clone());
    }
    Some(summary)
}

/// The sheet a job cuts next (0-based): the one waiting in a queue when it asked for one, otherwise the first uncut.
pub fn next_page(job: &Job) -> i64 {
    let pages = job.pages.unwrap_or(0);
    job.pages_cut.min(pages.saturating_sub(1)).max(0)
}

/// "a sheet of kraft-board" style words for loading a sheet: `Load an A4 sheet of cardboard`.
pub fn load_words(sheet: &str, material: &str) -> String {
    let size = sheet_label(sheet);
    if size.is_empty() || size == "\u{2014}" {
        return format!("Load a sheet of {material}");
    }
    let article = match size.chars().next() {
        Some(c) if "AEIOUaeiou8".contains(c) => "an",
        _ => "a",
    };
    format!("Load {article} {size} sheet of {material}")
}

/// A sheet preset's name as people write it: `a4` → `A4`, `cameo-12x12` → `Cameo 12 × 12 in`, `letter` →
/// `Letter`; a custom `WxH` (mm) → `W × H mm`.
pub fn sheet_label(sheet: &str) -> String {
    let s = sheet.trim();
    if let Some(size) = s.strip_prefix("cameo-") {
        if let Some((w, h)) = size.split_once('x') {
            return format!("Cameo {w} × {h} in");
        }
    }
    if s == "letter" || s == "legal" || s == "tabloid" {
        let mut c = s.chars();
        return c.next().map_or_else(String::new, |f| {
            f.to_ascii_uppercase().to_string() + c.as_str()
        });
    }
    if let Some((w, h)) = s.split_once('x') {
        if w.parse::<f64>().is_ok() && h.parse::<f64>().is_ok() {
            return format!("{w} × {h} mm");
        }
    }
    let mut chars = s.chars();
    match (chars.next(), chars.as_str()) {
        (Some(c), rest)
            if (c == 'a' || c == 'b')
                && !rest.is_empty()
                && rest.chars().all(|d| d.is_ascii_digit()) =>
        {
            format!("{}{rest}", c.to_ascii_uppercase())
        }
        _ => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foldmold_core::pattern::{MaterialInfo, MeshInfo, Path, Piece, SheetInfo, SCHEMA};

    fn piece(id: &str, kind: PieceKind, page: usize, material: Option<&str>) -> Piece {
        Piece {
            id: id.into(),
            kind,
            page,
            outline: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]],
            holes: Vec::new(),
            faces: Vec::new(),
            edges: Vec::new(),
            axis: None,
            offset: None,
            to_model: None,
            label: None,
            material: material.map(str::to_string),
        }
    }

    #[test]
    fn a_rib_sheet_has_the_ribs_material_and_the_skin_sheets_the_patterns() {
        let pattern = Pattern {
            schema: SCHEMA.into(),
            units: "mm".into(),
            mesh: MeshInfo {
                file: "pig.obj".into(),
                vertices: 3,
                faces: 1,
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
                name: "kraft-board".into(),
                thickness: 0.5,
            },
            pages: 2,
            pieces: vec![
                piece("A", PieceKind::Island, 0, None),
                piece("R1", PieceKind::Rib, 1, Some("cardboard")),
                piece("R2", PieceKind::Rib, 1, Some("cardboard")),
            ],
            paths: vec![Path {
                page: 1,
                kind: PathKind::Cut,
                piece: Some("R1".into()),
                closed: true,
                points: vec![[0.0, 0.0], [30.0, 0.0], [30.0, 40.0]],
            }],
            warnings: Vec::new(),
        };
        let s = Summary::of(&pattern);
        assert_eq!(s.material_of(0), "kraft-board");
        assert_eq!(s.material_of(1), "cardboard");
        assert_eq!(s.sheets[1].pieces, ["R1", "R2"]);
        assert_eq!((s.sheets[1].islands, s.sheets[1].ribs), (0, 2));
        assert!((s.sheets[1].cut_mm - 120.0).abs() < 1e-9);
        assert_eq!(s.sheets[0].cut_mm, 0.0);
        assert!(s.mixed());
        assert_eq!(s.material_of(7), "kraft-board");
    }

    #[test]
    fn load_words_read_as_english() {
        assert_eq!(
            load_words("a4", "cardstock"),
            "Load an A4 sheet of cardstock"
        );
        assert_eq!(
            load_words("letter", "kraft-board"),
            "Load a Letter sheet of kraft-board"
        );
        assert_eq!(
            load_words("cameo-12x12", "cardboard"),
            "Load a Cameo 12 × 12 in sheet of cardboard"
        );
        assert_eq!(
            load_words("800x500", "cardboard"),
            "Load an 800 × 500 mm sheet of cardboard"
        );
        assert_eq!(sheet_label("cameo-12x24"), "Cameo 12 × 24 in");
    }
}
