//! The whole run: bytes and settings in, a placed [`Pattern`] and a report out.

use crate::joinery::TileSet;
use crate::layout::{pack, LayoutError, LayoutOptions};
use crate::material::Material;
use crate::mesh::{compensate, import, resolution, ImportOptions, Mesh, MeshError};
use crate::pattern::{
    self, MaterialInfo, MeshInfo, Path, PathKind, Pattern, Piece, PieceKind, SheetInfo, Warning,
};
use crate::settings::{Grouping, Settings, SettingsError};
use crate::shape::{self, Shape, ShapeOptions};
use crate::unfold::{unfold, EdgeClass, UnfoldError, UnfoldOptions, Unfolding};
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
    /// Seconds choosing the face resolution (simplifying or subdividing, and measuring the deviation).
    pub resolution_s: f64,
    /// Seconds offsetting the surface for the material (cavity compensation).
    pub compensation_s: f64,
    /// Seconds making the ribs.
    pub ribs_s: f64,
    /// Volume the model encloses, mm³ (open borders closed by flat lids).
    pub model_volume_mm3: f64,
    /// Volume the pattern's surface (`xyz`, the paper's mid-surface) encloses, mm³.
    pub pattern_volume_mm3: f64,
    /// Volume left for the cast inside the paper and the wax coat, mm³ (about the model's when compensated).
    pub cavity_volume_mm3: f64,
    /// Outward offset applied to the main material's faces, mm (0 with no compensation).
    pub offset_mm: f64,
    /// Share of the surface (0–1) that got less than the full offset: concave details finer than it.
    pub offset_reduced_share: f64,
    /// The largest shortfall of the offset there, mm (0 when every face got all of it).
    pub offset_shortfall_mm: f64,
    /// The imported mesh's face count when the face resolution was changed.
    pub simplified_from: Option<usize>,
    /// Largest distance between the resolved and the imported surface, mm, when the resolution was changed.
    pub deviation_mm: Option<f64>,
    /// The materials used, main first; each has its own sheets.
    pub materials: Vec<String>,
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
    warnings: Vec<Warning>,
    tiles: &TileSet,
) -> Result<Generated, Error> {
    settings.validate()?;
    match generate_once(mesh, settings, warnings.clone(), tiles) {
        // The offset grew a piece past the sheet: compensation must never make a pattern that cannot be
        // laid out when it could without it (unless the user asked for the exact offset).
        Err(e @ (Error::Unfold(_) | Error::Layout(_)))
            if !settings.no_compensation && !settings.exact_offset =>
        {
            let bare = Settings {
                no_compensation: true,
                ..settings.clone()
            };
            let mut generated =
                generate_once(mesh, &bare, warnings, tiles).map_err(|_| e.clone())?;
            generated.pattern.warnings.push(Warning::new(
                "compensation-dropped",
                format!(
                    "with the compensation offset a piece did not fit the sheet ({e}); the pattern is made \
                     without it, so the cast comes out smaller by the paper and wax (about {:.2} mm a side): use a \
                     larger sheet or a smaller fit size to keep it",
                    settings.offset_for(&settings.material()?)
                ),
            ));
            Ok(generated)
        }
        other => other,
    }
}

/// One run of [`generate_from_mesh_with`], as the settings say.
fn generate_once(
    mesh: &Mesh,
    settings: &Settings,
    mut warnings: Vec<Warning>,
    tiles: &TileSet,
) -> Result<Generated, Error> {
    let imported = mesh;
    let sheet = settings.sheet_size()?;
    let usable = DVec2::new(sheet.width, sheet.height) - DVec2::splat(2.0 * settings.margin);
    let reserve = 2.0 * settings.tab_height + settings.spacing;
    let max_size = (usable - DVec2::splat(reserve)).max(usable * 0.5);
    let mut prepared = prepare_mesh(imported, settings, max_size, &mut warnings)?;
    let t1 = Instant::now();
    let (unfolding, w) = match prepared.unfolded.take() {
        Some(u) => u,
        None => unfold(
            &prepared.mesh,
            &unfold_options(&prepared.mesh, settings, &prepared.face_material, max_size)?,
        )?,
    };
    let mesh = &prepared.mesh;
    warnings.extend(w);
    if unfolding.islands.len() > MANY_PIECES {
        warnings.push(Warning::new(
            "many-pieces",
            format!(
                "{} pieces to fold and glue{}: choose less detail (detail coarse, or a larger max_deviation) \
                 for fewer, larger pieces",
                unfolding.islands.len(),
                if settings.detail == crate::settings::Detail::AsModelled {
                    " with every face as modelled"
                } else {
                    ""
                }
            ),
        ));
    }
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
    // Each material on sheets of its own: pack one material after the other, pages numbered on.
    let island_material: Vec<usize> = unfolding
        .islands
        .iter()
        .map(|isl| {
            isl.faces
                .first()
                .map_or(0, |&f| prepared.face_material[f as usize])
        })
        .collect();
    let mut placements = Vec::new();
    let mut pages = 0;
    for m in 0..prepared.materials.len() {
        let these: Vec<usize> = order
            .iter()
            .copied()
            .filter(|&i| island_material[i] == m)
            .collect();
        if these.is_empty() {
            continue;
        }
        let (mut placed, n) = pack(&shapes, &these, &layout)?;
        if placements.is_empty() {
            placements = placed.clone();
        }
        for &i in &these {
            placed[i].page += pages;
            placements[i] = placed[i];
        }
        pages += n;
    }
    let layout_s = t2.elapsed().as_secs_f64();
    for (s, p) in shapes.iter_mut().zip(&placements) {
        s.transform(&p.motion);
        if settings.labels {
            s.add_labels();
        }
    }
    island_size_warning(&shapes, &mut warnings);
    let page_of: Vec<usize> = placements.iter().map(|p| p.page).collect();
    let outline_area: f64 = shapes.iter().map(Shape::area).sum();
    let seams = unfolding
        .edges
        .iter()
        .filter(|e| e.class == crate::unfold::EdgeClass::Seam)
        .count();
    let piece_material: Vec<Option<String>> = island_material
        .iter()
        .map(|&m| (prepared.materials.len() > 1).then(|| prepared.materials[m].name.clone()))
        .collect();
    let mut pattern = assemble(mesh, settings, &sheet, shapes, &page_of, pages, warnings);
    for (piece, m) in pattern.pieces.iter_mut().zip(piece_material) {
        piece.material = m;
    }
    pattern.material = MaterialInfo {
        name: prepared.materials[0].name.clone(),
        thickness: prepared.materials[0].thickness,
    };
    pattern.mesh.offset = prepared.offset;
    pattern.mesh.simplified_from = prepared.simplified_from;
    pattern.mesh.deviation = prepared.deviation.map(r6);
    // Support ribs: their own material, on pages after the islands'. They fit around the model's surface
    // with the paper (and any compensation offset) in between.
    let clearance = prepared.offset + prepared.materials[0].thickness;
    let t3 = Instant::now();
    // Around the surface the paper takes (the simplified one when the resolution was lowered: the paper does not
    // follow the finer original, and the ribs must not cut into the paper where it stands out of it).
    let around = prepared.simplified.as_ref().unwrap_or(imported);
    crate::ribs::attach(&mut pattern, around, settings, clearance, &layout)?;
    let ribs_s = t3.elapsed().as_secs_f64();
    let report = Report {
        faces: mesh.faces.len(),
        islands: unfolding.islands.len(),
        seams,
        sheets: pattern.pages,
        utilisation: outline_area / (pages as f64 * usable.x * usable.y),
        cut_mm: pattern.length_of(PathKind::Cut),
        score_mm: pattern.length_of(PathKind::Score),
        unfold_attempts: unfolding.attempts,
        import_s: 0.0,
        unfold_s,
        layout_s,
        resolution_s: prepared.resolution_s,
        compensation_s: prepared.compensation_s,
        ribs_s,
        model_volume_mm3: prepared.model_volume,
        pattern_volume_mm3: prepared.pattern_volume,
        cavity_volume_mm3: prepared.cavity_volume,
        offset_mm: prepared.offset,
        offset_reduced_share: prepared.offset_reduced_share,
        offset_shortfall_mm: r6(prepared.offset_shortfall_mm),
        simplified_from: prepared.simplified_from,
        deviation_mm: prepared.deviation,
        materials: prepared.materials.iter().map(|m| m.name.clone()).collect(),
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
    // Joints by group boundary: every edge between a face of one group and a face of the other.
    if !settings.joint_groups.is_empty() {
        let group_of = |name: &str| mesh.groups.iter().position(|g| g == name).map(|i| i as u32);
        let mut pairs = Vec::new();
        for jg in &settings.joint_groups {
            if !known(&jg.joint) || jg.joint == "auto" {
                return Err(SettingsError {
                    field: "joint_groups".into(),
                    message: format!("{:?} is not a joint: use one of {}", jg.joint, names()),
                }
                .into());
            }
            match (group_of(&jg.groups[0]), group_of(&jg.groups[1])) {
                (Some(a), Some(b)) => pairs.push((a.min(b), a.max(b), jg.joint.clone())),
                _ => {
                    return Err(SettingsError {
                        field: "joint_groups".into(),
                        message: format!(
                            "the mesh has no group {:?} or {:?}; its groups are {}",
                            jg.groups[0],
                            jg.groups[1],
                            mesh.groups
                                .iter()
                                .filter(|g| !g.is_empty())
                                .cloned()
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    }
                    .into())
                }
            }
        }
        let mut first: std::collections::BTreeMap<[u32; 2], u32> =
            std::collections::BTreeMap::new();
        for f in &mesh.faces {
            let n = f.verts.len();
            for i in 0..n {
                let (a, b) = (f.verts[i], f.verts[(i + 1) % n]);
                let k = [a.min(b), a.max(b)];
                match first.get(&k) {
                    Some(&g) if g != f.group => {
                        let (lo, hi) = (g.min(f.group), g.max(f.group));
                        if let Some((_, _, j)) = pairs.iter().find(|p| p.0 == lo && p.1 == hi) {
                            joint_edges.push((k, j.clone()));
                        }
                    }
                    Some(_) => {}
                    None => {
                        first.insert(k, f.group);
                    }
                }
            }
        }
    }
    Ok(ShapeOptions {
        tab_height: settings.tab_height,
        joint: settings.joint.clone(),
        joint_edges,
        tiles: Some(tiles.clone()),
        max_fold_deg: settings.material()?.max_fold_angle,
        bend: crate::shape::BendScores {
            per_face: settings.score_density,
            groups: settings.score_groups.clone(),
            axis: match settings.score_axis.as_str() {
                "x" => Some(glam::DVec3::X),
                "y" => Some(glam::DVec3::Y),
                "z" => Some(glam::DVec3::Z),
                _ => None,
            },
        },
        fit: crate::joinery::Fit {
            pitch: settings.tile_pitch.unwrap_or(0.0),
            interference: settings.fit_interference,
            slot_width: settings.material()?.thickness + 0.2,
            every: settings.joint_every.max(1),
        },
    })
}

/// The mesh that is unfolded: the imported one at the chosen face resolution, offset for the material.
struct Prepared<'a> {
    /// The mesh to unfold: the imported one itself when nothing changed it.
    mesh: std::borrow::Cow<'a, Mesh>,
    /// The simplified surface before the compensation offset, when the resolution was lowered.
    simplified: Option<Mesh>,
    /// Materials used, the main one first, then by name.
    materials: Vec<Material>,
    /// Per face of `mesh`, its index into `materials`.
    face_material: Vec<usize>,
    offset: f64,
    offset_reduced_share: f64,
    offset_shortfall_mm: f64,
    model_volume: f64,
    pattern_volume: f64,
    cavity_volume: f64,
    simplified_from: Option<usize>,
    deviation: Option<f64>,
    resolution_s: f64,
    compensation_s: f64,
    /// `mesh` unfolded already, when the face resolution was chosen by unfolding it.
    unfolded: Option<Unfolded>,
}

/// An unfolding and the unfolder's warnings.
type Unfolded = (Unfolding, Vec<Warning>);

/// The face resolution chosen when none is given (see [`Settings::detail`]): of a few simplifications within
/// the deviation budget, the one that unfolds into the fewest pieces (then the fewest seams), its faces on
/// average no smaller than the material's `min_face`. `None` keeps the mesh as it is: every face is wanted, or
/// the mesh is coarse already (or would lose less than a quarter of its faces). `unfolded` unfolds a candidate
/// as the pattern would be made of it (`None` when it cannot be): the chosen one's unfolding comes back with it
/// unless the material's limit put another mesh in its place.
fn default_resolution(
    imported: &Mesh,
    settings: &Settings,
    warnings: &mut Vec<Warning>,
    unfolded: &(dyn Fn(&Mesh) -> Option<Unfolded> + Sync),
) -> Result<Option<(resolution::Budgeted, Option<Unfolded>)>, Error> {
    use rayon::prelude::*;
    let (lo, hi) = imported.bounds();
    let size = (hi - lo).max_element();
    let budget = match (settings.max_deviation, settings.detail.share()) {
        (_, None) => return Ok(None),
        (Some(mm), _) => mm,
        (None, Some(share)) => share * size,
    };
    // A coarse mesh is left as it is: its faces average 4 % of its size across already (a sphere of fewer
    // than about 4,500 triangles); only scans and sculpts are finer than that.
    let facet = (imported.area()
        / (resolution::triangle_count(imported).max(1) as f64)
        / (3f64.sqrt() / 4.0))
        .sqrt();
    if budget.is_nan() || budget <= 0.0 || facet >= COARSE_FACET_SHARE * size {
        return Ok(None);
    }
    let locked = locked_vertices(imported, settings);
    let min_face = settings.material()?.min_face();
    let pieces = |(u, _): &Unfolded| {
        let seams = u
            .edges
            .iter()
            .filter(|e| e.class == EdgeClass::Seam)
            .count();
        (u.islands.len(), seams)
    };
    // Each candidate without what paper cannot make of it (fins folded flat where thin features collapsed,
    // separate parts too small to fold), judged by the pieces of what is left; side by side, then taken in
    // the candidates' order, so the choice is the same whatever the threads.
    let judged: Vec<_> = resolution::simplify_within(imported, budget, &locked)
        .into_par_iter()
        .filter_map(|b| {
            let (b, parts) = match resolution::without_unmakeable(&b.mesh, min_face) {
                Some((mesh, parts)) => (
                    resolution::Budgeted {
                        mesh,
                        deviation: b.deviation,
                    },
                    Some(parts),
                ),
                None => (b, None),
            };
            unfolded(&b.mesh).map(|u| (pieces(&u), b, u, parts))
        })
        .collect();
    let (mut chosen, mut left_out) = judged
        .into_iter()
        .min_by_key(|(pieces, b, _, _)| (*pieces, b.mesh.faces.len()))
        .map_or((None, None), |(_, b, u, parts)| (Some((b, Some(u))), parts));
    // Never finer than the material folds: at most the faces of `min_face` across, whatever the budget.
    let most = resolution::faces_for_facet_size(imported, min_face);
    let faces = chosen
        .as_ref()
        .map_or(imported.faces.len(), |(b, _)| b.mesh.faces.len());
    if faces > most {
        let mesh = resolution::simplify(imported, most, &locked);
        let deviation = resolution::deviation(&mesh, imported);
        if deviation <= MATERIAL_DEVIATION_SHARE * size {
            warnings.push(Warning::new(
                "detail-limited",
                format!(
                    "the model has more detail than {} folds by hand (faces under {min_face} mm across): it was \
                     simplified to {} faces, {deviation:.2} mm from the model, beyond the {budget:.2} mm asked for",
                    settings.material,
                    mesh.faces.len()
                ),
            ));
            chosen = Some((resolution::Budgeted { mesh, deviation }, None));
            left_out = None;
        } else {
            // Faces that large would lose the shape itself: the model is small for this material.
            warnings.push(Warning::new(
                "detail-too-fine",
                format!(
                    "{faces} faces of about {:.1} mm: finer than {} folds by hand ({min_face} mm); scale the model \
                     up (fit_size) or use a thinner material",
                    (imported.area() / faces as f64 / (3f64.sqrt() / 4.0)).sqrt(),
                    settings.material
                ),
            ));
        }
    }
    // Simplifying is worth it only when it takes away a quarter of the faces at least.
    let chosen = chosen.filter(|(b, _)| b.mesh.faces.len() * 4 <= imported.faces.len() * 3);
    if let (Some(_), Some(left)) = (&chosen, left_out) {
        if left.flat_faces > 0 {
            warnings.push(Warning::new(
                "flat-fins-left-out",
                format!(
                    "{} face(s) that lay back to back on one another were left out: where simplifying collapsed a \
                     thin feature to nothing (a ridge, a fin, an eyeball) they fold flat and enclose nothing to \
                     cast (a finer `detail`, or `as_modelled`, keeps such features)",
                    left.flat_faces
                ),
            ));
        }
        if left.small_parts > 0 {
            warnings.push(Warning::new(
                "small-parts-left-out",
                format!(
                    "{} separate part(s) of the model under {min_face} mm across (the largest {:.1} mm) were left \
                     out: {} cannot fold a part that small (choose `detail: as_modelled` to keep them)",
                    left.small_parts, left.largest, settings.material
                ),
            ));
        }
    }
    Ok(chosen)
}

/// More pieces than this is a long day of gluing: the pattern says so.
const MANY_PIECES: usize = 40;
/// A mesh whose faces average this share of its largest dimension across is coarse: left as it is.
const COARSE_FACET_SHARE: f64 = 0.04;
/// The material's face floor is kept only while it stays this close to the model (share of its size).
const MATERIAL_DEVIATION_SHARE: f64 = 0.05;

/// The vertices simplification must keep: the ends of the edges the user named.
fn locked_vertices(imported: &Mesh, settings: &Settings) -> Vec<u32> {
    settings
        .cut_edges
        .iter()
        .chain(&settings.keep_edges)
        .flatten()
        .filter_map(|&v| imported.input_vertex.get(v).copied())
        .collect()
}

/// The materials of a job, the main one first, then by name; and per group of the mesh, its material's index.
fn materials_of(
    imported: &Mesh,
    settings: &Settings,
    warnings: &mut Vec<Warning>,
) -> Result<(Vec<Material>, Vec<usize>), Error> {
    // Materials: per face by its group; the main material first.
    let main = settings.material()?;
    let mut materials = vec![main];
    let mut by_group: Vec<usize> = Vec::with_capacity(imported.groups.len());
    let mut named: std::collections::BTreeMap<String, Material> = std::collections::BTreeMap::new();
    for g in &imported.groups {
        if settings.group_materials.contains_key(g) {
            let m = settings.material_of_group(g)?;
            named.entry(m.name.clone()).or_insert(m);
        }
    }
    for (name, m) in named {
        if name != materials[0].name {
            materials.push(m);
        }
    }
    for g in &imported.groups {
        let i = if settings.group_materials.contains_key(g) {
            let name = settings.material_of_group(g)?.name;
            materials.iter().position(|m| m.name == name).unwrap_or(0)
        } else {
            0
        };
        by_group.push(i);
    }
    for g in settings.group_materials.keys() {
        if !imported.groups.contains(g) {
            warnings.push(Warning::new(
                "unknown-group",
                {
                    let names: Vec<String> = imported
                        .groups
                        .iter()
                        .filter(|n| !n.is_empty())
                        .map(|n| format!("{n:?}"))
                        .collect();
                    if names.is_empty() {
                        format!("group_materials names the group {g:?}, but the mesh has no named groups (OBJ `g` or `o` lines)")
                    } else {
                        format!(
                            "group_materials names the group {g:?}, which the mesh does not have (its groups: {})",
                            names.join(", ")
                        )
                    }
                },
            ));
        }
    }
    Ok((materials, by_group))
}

/// Face resolution (simplify or subdivide), then cavity compensation (see `mesh::compensate`).
fn prepare_mesh<'a>(
    imported: &'a Mesh,
    settings: &Settings,
    max_size: DVec2,
    warnings: &mut Vec<Warning>,
) -> Result<Prepared<'a>, Error> {
    use std::borrow::Cow;
    let (materials, by_group) = materials_of(imported, settings, warnings)?;
    let t0 = Instant::now();
    let target = match (settings.faces, settings.facet_size) {
        (Some(n), _) => Some(n),
        (None, Some(s)) => Some(resolution::faces_for_facet_size(imported, s)),
        _ if settings.subdivide > 0 => Some(usize::MAX),
        _ => None,
    };
    let mut simplified_from = None;
    let mut deviation = None;
    let mut unfolded = None;
    let mesh = match target {
        Some(n) if n < imported.faces.len() => {
            let m = resolution::simplify(imported, n, &locked_vertices(imported, settings));
            if m.faces.len() > n {
                warnings.push(Warning::new(
                    "faces-not-reached",
                    format!(
                        "the mesh was simplified to {} faces, not {n}: its open borders and the boundaries between \
                         groups and materials are kept, which leaves too few faces to merge",
                        m.faces.len()
                    ),
                ));
            }
            simplified_from = Some(imported.faces.len());
            deviation = Some(resolution::deviation(&m, imported));
            Cow::Owned(m)
        }
        _ if settings.subdivide > 0 => {
            simplified_from = Some(imported.faces.len());
            deviation = Some(0.0);
            Cow::Owned(resolution::subdivide(imported, settings.subdivide))
        }
        Some(_) => Cow::Borrowed(imported),
        None => match default_resolution(imported, settings, warnings, &|m: &Mesh| {
            let face_material: Vec<usize> = m
                .faces
                .iter()
                .map(|f| by_group.get(f.group as usize).copied().unwrap_or(0))
                .collect();
            // The pieces of the surface that is unfolded: offset for the material, as below.
            let compensated;
            let m = if settings.no_compensation {
                m
            } else {
                let physical: Vec<f64> = face_material
                    .iter()
                    .map(|&k| materials[k].offset(materials[k].wax_coat))
                    .collect();
                compensated = compensate::compensate(m, &physical).0;
                &compensated
            };
            let options = unfold_options(m, settings, &face_material, max_size).ok()?;
            unfold(m, &options).ok()
        })? {
            Some((b, u)) => {
                simplified_from = Some(imported.faces.len());
                deviation = Some(b.deviation);
                unfolded = u;
                Cow::Owned(b.mesh)
            }
            None => Cow::Borrowed(imported),
        },
    };
    let resolution_s = t0.elapsed().as_secs_f64();
    let face_material: Vec<usize> = mesh
        .faces
        .iter()
        .map(|f| by_group.get(f.group as usize).copied().unwrap_or(0))
        .collect();
    // The physical offset (half the paper plus the wax) of each face, and the one applied.
    let physical: Vec<f64> = face_material
        .iter()
        .map(|&m| materials[m].offset(materials[m].wax_coat))
        .collect();
    let t1 = Instant::now();
    let model_volume = compensate::volume(&mesh);
    let (mut offset_reduced_share, mut offset_shortfall_mm) = (0.0, 0.0);
    // A simplified surface is kept for the ribs (subdivision does not move the surface: they use the input's).
    let simplified =
        (simplified_from.is_some() && settings.subdivide == 0).then(|| mesh.clone().into_owned());
    let (mesh, offset, pattern_volume) = if settings.no_compensation {
        (mesh, 0.0, model_volume)
    } else {
        let (m, c) = compensate::compensate(&mesh, &physical);
        offset_reduced_share = c.reduced_share;
        offset_shortfall_mm = c.max_shortfall;
        if c.reduced_faces > 0 {
            if settings.exact_offset {
                return Err(Error::Mesh(MeshError::Invalid {
                    file: imported.file.clone(),
                    message: format!(
                        "{} face(s) cannot be offset by the full {:.2} mm (up to {:.2} mm less): the model has \
                         concave details finer than the paper and wax; allow a smaller offset there (leave \
                         exact_offset off), simplify the model (faces, facet_size) or turn compensation off",
                        c.reduced_faces, c.max_offset, c.max_shortfall
                    ),
                }));
            }
            warnings.push(Warning::new(
                "compensation-reduced",
                format!(
                    "{} of the surface ({} face(s), concave details finer than the {:.2} mm offset) was offset \
                     less, by up to {:.2} mm: the cast comes out up to that much larger there",
                    if c.reduced_share < 0.001 {
                        "under 0.1 %".to_string()
                    } else {
                        format!("{:.1} %", 100.0 * c.reduced_share)
                    },
                    c.reduced_faces,
                    c.max_offset,
                    c.max_shortfall
                ),
            ));
        }
        // The compensated surface's volume (what `compensate` calls the cavity: the volume it encloses).
        (
            Cow::Owned(m),
            settings.offset_for(&materials[0]),
            c.cavity_volume,
        )
    };
    // The cavity: the pattern's surface less half the paper and the wax, inward.
    let inward: Vec<f64> = mesh
        .faces
        .iter()
        .map(|f| {
            let m = by_group.get(f.group as usize).copied().unwrap_or(0);
            -materials[m].offset(materials[m].wax_coat)
        })
        .collect();
    let cavity_volume = compensate::offset_volume(&mesh, &inward);
    let compensation_s = t1.elapsed().as_secs_f64();
    let face_material = mesh
        .faces
        .iter()
        .map(|f| by_group.get(f.group as usize).copied().unwrap_or(0))
        .collect();
    Ok(Prepared {
        mesh,
        simplified,
        materials,
        face_material,
        offset,
        offset_reduced_share,
        offset_shortfall_mm,
        model_volume,
        pattern_volume,
        cavity_volume,
        simplified_from,
        deviation,
        resolution_s,
        compensation_s,
        unfolded,
    })
}

/// The unfolder's options for a mesh: the user's seams and folds, every boundary between materials cut.
fn unfold_options(
    mesh: &Mesh,
    settings: &Settings,
    face_material: &[usize],
    max_size: DVec2,
) -> Result<UnfoldOptions, Error> {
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
    let mut cut_edges: Vec<[u32; 2]> = cut_edges;
    cut_edges.extend(material_seams(mesh, face_material));
    Ok(UnfoldOptions {
        max_size,
        seam_angle: settings.seam_angle,
        seams_from_groups: settings.seams_from_groups,
        cut_edges,
        keep_edges,
    })
}

/// Edges between faces of different materials: always cut, so no island mixes materials.
fn material_seams(mesh: &Mesh, face_material: &[usize]) -> Vec<[u32; 2]> {
    // One material (nearly every mold): no boundary to look for among the edges.
    if face_material.windows(2).all(|w| w[0] == w[1]) {
        return Vec::new();
    }
    let mut first: std::collections::BTreeMap<[u32; 2], usize> = std::collections::BTreeMap::new();
    let mut out = std::collections::BTreeSet::new();
    for (fi, f) in mesh.faces.iter().enumerate() {
        let n = f.verts.len();
        for i in 0..n {
            let (a, b) = (f.verts[i], f.verts[(i + 1) % n]);
            let k = [a.min(b), a.max(b)];
            match first.get(&k) {
                Some(&m) if m != face_material[fi] => {
                    out.insert(k);
                }
                Some(_) => {}
                None => {
                    first.insert(k, face_material[fi]);
                }
            }
        }
    }
    out.into_iter().collect()
}

/// Warns when one island is much larger than the others (hard to handle, and often a sign that seams would help).
fn island_size_warning(shapes: &[Shape], warnings: &mut Vec<Warning>) {
    if shapes.len() < 3 {
        return;
    }
    let mut areas: Vec<(f64, &str)> = shapes.iter().map(|s| (s.area(), s.id.as_str())).collect();
    areas.sort_by(|a, b| a.0.total_cmp(&b.0));
    let median = areas[areas.len() / 2].0;
    let (largest, id) = areas[areas.len() - 1];
    if largest > 8.0 * median.max(1e-9) {
        warnings.push(Warning::for_piece(
            "island-much-larger",
            id,
            format!("piece {id} is {:.0} times the size of a typical piece: it is hard to fold; consider more seams", largest / median),
        ));
    }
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
        for sl in &s.slits {
            paths.push(Path {
                page,
                kind: PathKind::Cut,
                piece: piece.clone(),
                closed: false,
                points: sl.iter().map(|p| pt(*p)).collect(),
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
            to_model: None,
            label: Some(s.id),
            material: None,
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
            thickness: settings.thickness.unwrap_or(0.0),
        },
        pages,
        pieces,
        paths,
        warnings,
    }
}
