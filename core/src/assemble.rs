//! The whole run: bytes and settings in, a placed [`Pattern`] and a report out.

use crate::joinery::TileSet;
use crate::layout::{pack, LayoutError, LayoutOptions};
use crate::mesh::{import, ImportOptions, Mesh, MeshError};
use crate::pattern::{
    self, MaterialInfo, MeshInfo, Path, PathKind, Pattern, Piece, PieceKind, SheetInfo, Warning,
};
use crate::settings::{Grouping, Settings, SettingsError};
use crate::shape::{self, Shape, ShapeOptions};
use crate::unfold::{unfold, UnfoldError, UnfoldOptions};
use glam::DVec2;
use std::time::Instant;

/// Why a pattern could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A setting is wrong.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The mesh file is broken or empty.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A face cannot be unfolded onto the sheet.
    #[error(transparent)]
    Unfold(#[from] UnfoldError),
    /// A piece does not fit the sheet.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The joinery tiles are broken.
    #[error(transparent)]
    Tiles(#[from] crate::joinery::TileError),
}

/// What a run found, for people.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Report {
    /// Faces unfolded.
    pub faces: usize,
    /// Islands made.
    pub islands: usize,
    /// Seams (cut edges between faces).
    pub seams: usize,
    /// Sheets used.
    pub sheets: usize,
    /// Area of the outlines over the usable sheet area, 0–1.
    pub utilisation: f64,
    /// Total cut length, mm.
    pub cut_mm: f64,
    /// Total score length, mm.
    pub score_mm: f64,
    /// Priority orders the unfolder tried.
    pub unfold_attempts: usize,
    /// Seconds spent importing, unfolding, packing.
    pub import_s: f64,
    /// Seconds unfolding.
    pub unfold_s: f64,
    /// Seconds packing.
    pub layout_s: f64,
}

/// A pattern and its report.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// The pattern.
    pub pattern: Pattern,
    /// The report.
    pub report: Report,
}

/// Makes a pattern from a mesh file's bytes (`file_name` picks the format by its extension), with the built-in
/// joinery tiles.
pub fn generate(file_name: &str, bytes: &[u8], settings: &Settings) -> Result<Generated, Error> {
    generate_with_tiles(file_name, bytes, settings, &builtin_tiles()?)
}

/// Like [`generate`], with a tile set of your own (see [`crate::joinery::TileSet::from_sources`]).
pub fn generate_with_tiles(
    file_name: &str,
    bytes: &[u8],
    settings: &Settings,
    tiles: &TileSet,
) -> Result<Generated, Error> {
    settings.validate()?;
    let t0 = Instant::now();
    let (mesh, warnings) = import(file_name, bytes, &ImportOptions::from_settings(settings))?;
    let import_s = t0.elapsed().as_secs_f64();
    let mut out = generate_from_mesh_with(&mesh, settings, warnings, tiles)?;
    out.report.import_s = import_s;
    Ok(out)
}

fn builtin_tiles() -> Result<TileSet, Error> {
    Ok(TileSet::builtin()?)
}

/// Makes a pattern from an imported mesh; `warnings` are the import's.
pub fn generate_from_mesh(
    mesh: &Mesh,
    settings: &Settings,
    warnings: Vec<Warning>,
) -> Result<Generated, Error> {
    generate_from_mesh_with(mesh, settings, warnings, &builtin_tiles()?)
}

/// Like [`generate_from_mesh`], with a tile set of your own.
pub fn generate_from_mesh_with(
    mesh: &Mesh,
    settings: &Settings,
    mut warnings: Vec<Warning>,
    tiles: &TileSet,
) -> Result<Generated, Error> {
    settings.validate()?;
    let sheet = settings.sheet_size()?;
    let usable = DVec2::new(sheet.width, sheet.height) - DVec2::splat(2.0 * settings.margin);
    let reserve = 2.0 * settings.tab_height + settings.spacing;
    let max_size = (usable - DVec2::splat(reserve)).max(usable * 0.5);
    let map = |e: &[usize; 2], field: &str| -> Result<[u32; 2], SettingsError> {
        let get = |v: usize| {
            mesh.input_vertex
                .get(v)
                .copied()
                .ok_or_else(|| SettingsError {
                    field: field.into(),
                    message: format!(
                        "vertex {v} does not exist: the mesh has {} vertices (0-based)",
                        mesh.input_vertex.len()
                    ),
                })
        };
        Ok([get(e[0])?, get(e[1])?])
    };
    let cut_edges = settings
        .cut_edges
        .iter()
        .map(|e| map(e, "cut_edges"))
        .collect::<Result<_, _>>()?;
    let keep_edges = settings
        .keep_edges
        .iter()
        .map(|e| map(e, "keep_edges"))
        .collect::<Result<_, _>>()?;
    let options = UnfoldOptions {
        max_size,
        seam_angle: settings.seam_angle,
        seams_from_groups: settings.seams_from_groups,
        cut_edges,
        keep_edges,
    };
    let t1 = Instant::now();
    let (unfolding, w) = unfold(mesh, &options)?;
    warnings.extend(w);
    let (mut shapes, w) = shape::build(mesh, &unfolding, &shape_options(settings, mesh, tiles)?);
    warnings.extend(w);
    let unfold_s = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let order = packing_order(&shapes, settings.group);
    let layout = LayoutOptions {
        sheet: DVec2::new(sheet.width, sheet.height),
        margin: settings.margin,
        spacing: settings.spacing,
    };
    let (placements, pages) = pack(&shapes, &order, &layout)?;
    let layout_s = t2.elapsed().as_secs_f64();
    for (s, p) in shapes.iter_mut().zip(&placements) {
        s.transform(&p.motion);
        if settings.labels {
            s.add_labels();
        }
    }
    let page_of: Vec<usize> = placements.iter().map(|p| p.page).collect();
    let outline_area: f64 = shapes.iter().map(Shape::area).sum();
    let seams = unfolding
        .edges
        .iter()
        .filter(|e| e.class == crate::unfold::EdgeClass::Seam)
        .count();
    let pattern = assemble(mesh, settings, &sheet, shapes, &page_of, pages, warnings);
    let report = Report {
        faces: mesh.faces.len(),
        islands: unfolding.islands.len(),
        seams,
        sheets: pages,
        utilisation: outline_area / (pages as f64 * usable.x * usable.y),
        cut_mm: pattern.length_of(PathKind::Cut),
        score_mm: pattern.length_of(PathKind::Score),
        unfold_attempts: unfolding.attempts,
        import_s: 0.0,
        unfold_s,
        layout_s,
    };
    Ok(Generated { pattern, report })
}

/// The shape options of a job: tab height, joints and tiles.
fn shape_options(settings: &Settings, mesh: &Mesh, tiles: &TileSet) -> Result<ShapeOptions, Error> {
    let known =
        |k: &str| matches!(k, "glue_tab" | "plain" | "auto") || tiles.joints.contains_key(k);
    let names = || {
        let mut n: Vec<String> = ["glue_tab", "plain", "auto"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        n.extend(tiles.joints.keys().cloned());
        n.join(", ")
    };
    if !known(&settings.joint) {
        return Err(SettingsError {
            field: "joint".into(),
            message: format!(
                "{:?} is not a joint: use one of {}",
                settings.joint,
                names()
            ),
        }
        .into());
    }
    let mut joint_edges = Vec::new();
    for je in &settings.joint_edges {
        if !known(&je.joint) || je.joint == "auto" {
            return Err(SettingsError {
                field: "joint_edges".into(),
                message: format!("{:?} is not a joint: use one of {}", je.joint, names()),
            }
            .into());
        }
        let get = |v: usize| {
            mesh.input_vertex
                .get(v)
                .copied()
                .ok_or_else(|| SettingsError {
                    field: "joint_edges".into(),
                    message: format!(
                        "vertex {v} does not exist: the mesh has {} vertices (0-based)",
                        mesh.input_vertex.len()
                    ),
                })
        };
        let (a, b) = (get(je.edge[0])?, get(je.edge[1])?);
        joint_edges.push(([a.min(b), a.max(b)], je.joint.clone()));
    }
    Ok(ShapeOptions {
        tab_height: settings.tab_height,
        joint: settings.joint.clone(),
        joint_edges,
        tiles: Some(tiles.clone()),
        fit: crate::joinery::Fit {
            pitch: settings.tile_pitch.unwrap_or(0.0),
            interference: settings.fit_interference,
            slot_width: settings.thickness + 0.2,
            every: settings.joint_every.max(1),
        },
    })
}

/// Largest first, or islands that join each other one after the other (breadth first from the largest).
fn packing_order(shapes: &[Shape], group: Grouping) -> Vec<usize> {
    let mut by_area: Vec<usize> = (0..shapes.len()).collect();
    by_area.sort_by(|&a, &b| {
        shapes[b]
            .area()
            .total_cmp(&shapes[a].area())
            .then(a.cmp(&b))
    });
    if group == Grouping::Size {
        return by_area;
    }
    let mut seen = vec![false; shapes.len()];
    let mut out = Vec::with_capacity(shapes.len());
    for &start in &by_area {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let mut queue = std::collections::VecDeque::from([start]);
        while let Some(i) = queue.pop_front() {
            out.push(i);
            let mut next: Vec<(usize, f64)> = shapes[i]
                .neighbours
                .iter()
                .copied()
                .filter(|n| !seen[n.0])
                .collect();
            next.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            for (n, _) in next {
                if !seen[n] {
                    seen[n] = true;
                    queue.push_back(n);
                }
            }
        }
    }
    out
}

fn r4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn pt(p: DVec2) -> pattern::Point2 {
    [r4(p.x), r4(p.y)]
}

fn assemble(
    mesh: &Mesh,
    settings: &Settings,
    sheet: &crate::settings::SheetSize,
    shapes: Vec<Shape>,
    page_of: &[usize],
    pages: usize,
    warnings: Vec<Warning>,
) -> Pattern {
    let mut pieces = Vec::with_capacity(shapes.len());
    let mut paths = Vec::new();
    let mut order: Vec<usize> = (0..shapes.len()).collect();
    order.sort_by_key(|&i| (page_of[i], i));
    for &i in &order {
        let s = &shapes[i];
        let page = page_of[i];
        let piece = Some(s.id.clone());
        for d in &s.draws {
            paths.push(Path {
                page,
                kind: PathKind::Draw,
                piece: piece.clone(),
                closed: false,
                points: d.iter().map(|p| pt(*p)).collect(),
            });
        }
        for sc in &s.scores {
            paths.push(Path {
                page,
                kind: PathKind::Score,
                piece: piece.clone(),
                closed: false,
                points: sc.iter().map(|p| pt(*p)).collect(),
            });
        }
        for h in &s.holes {
            paths.push(Path {
                page,
                kind: PathKind::Cut,
                piece: piece.clone(),
                closed: true,
                points: h.iter().map(|p| pt(*p)).collect(),
            });
        }
        paths.push(Path {
            page,
            kind: PathKind::Cut,
            piece: piece.clone(),
            closed: true,
            points: s.outline.iter().map(|p| pt(*p)).collect(),
        });
    }
    for s in shapes {
        let page = page_of[pieces.len()];
        pieces.push(Piece {
            id: s.id.clone(),
            kind: PieceKind::Island,
            page,
            outline: s.outline.iter().map(|p| pt(*p)).collect(),
            holes: s
                .holes
                .iter()
                .map(|h| h.iter().map(|p| pt(*p)).collect())
                .collect(),
            faces: s
                .faces
                .into_iter()
                .map(|(source, xyz, uv)| pattern::Face {
                    source,
                    xyz: xyz
                        .into_iter()
                        .map(|p| [r6(p[0]), r6(p[1]), r6(p[2])])
                        .collect(),
                    uv: uv.into_iter().map(pt).collect(),
                })
                .collect(),
            edges: s.edges,
            axis: None,
            offset: None,
            label: Some(s.id),
        });
    }
    Pattern {
        schema: pattern::SCHEMA.into(),
        units: "mm".into(),
        mesh: MeshInfo {
            file: mesh
                .file
                .rsplit(['/', '\\'])
                .next()
                .unwrap_or(&mesh.file)
                .to_string(),
            vertices: mesh.positions.len(),
            faces: mesh.faces.len(),
            scale: mesh.scale,
            offset: 0.0,
            simplified_from: None,
            deviation: None,
        },
        sheet: SheetInfo {
            name: sheet.name.clone(),
            width: sheet.width,
            height: sheet.height,
            margin: settings.margin,
        },
        material: MaterialInfo {
            name: settings.material.clone(),
            thickness: settings.thickness,
        },
        pages,
        pieces,
        paths,
        warnings,
    }
}
