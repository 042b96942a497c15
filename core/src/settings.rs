//! Everything a pattern job asks for, validated once at the edge.
//!
//! Field names are the long options of `foldmold unfold` in snake_case, so the daemon's JSON `settings` and the
//! command line share one definition. Unknown fields are rejected.

use crate::material::{Material, Materials};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Length units of the input mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Millimetres (the default).
    #[default]
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
    /// Inches.
    In,
}

impl Units {
    /// Millimetres per unit.
    pub fn mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
            Units::In => 25.4,
        }
    }
}

/// Which faces are left out as the pour opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OpenFaces {
    /// Keep every face.
    #[default]
    None,
    /// Leave out the largest flat region facing +Z.
    Top,
}

/// How pieces are ordered on the sheets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Grouping {
    /// Largest pieces first, for the fewest sheets.
    #[default]
    Size,
    /// Islands that join each other are placed near each other.
    Assembly,
}

/// How closely the unfolded surface follows the model when no face count or facet size is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detail {
    /// Every face as modelled: no simplification.
    AsModelled,
    /// Within 0.5 % of the model's largest dimension.
    Fine,
    /// Within 1 % of the model's largest dimension (1.5 mm at 150 mm).
    #[default]
    Standard,
    /// Within 2 % of the model's largest dimension.
    Coarse,
}

impl Detail {
    /// The deviation budget as a share of the model's largest dimension (`None`: keep every face).
    pub fn share(self) -> Option<f64> {
        match self {
            Detail::AsModelled => None,
            Detail::Fine => Some(0.005),
            Detail::Standard => Some(0.01),
            Detail::Coarse => Some(0.02),
        }
    }

    /// Its name in settings and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Detail::AsModelled => "as_modelled",
            Detail::Fine => "fine",
            Detail::Standard => "standard",
            Detail::Coarse => "coarse",
        }
    }
}

/// The settings of one pattern job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Units of the mesh file.
    pub units: Units,
    /// Extra scale factor applied after the units.
    pub scale: f64,
    /// Scale so the Z extent is this many mm.
    pub fit_height: Option<f64>,
    /// Scale so the largest dimension is this many mm.
    pub fit_size: Option<f64>,
    /// Sheet preset (`cameo-12x12`, `cameo-12x24`, `a4`, `a3`, `letter`) or `WxH` in mm.
    pub sheet: String,
    /// Nothing is placed closer than this to a sheet edge, mm.
    pub margin: f64,
    /// Gap between pieces, mm.
    pub spacing: f64,
    /// Glue tab height, mm.
    pub tab_height: f64,
    /// Every edge whose faces meet at more than this angle (degrees) becomes a seam.
    pub seam_angle: Option<f64>,
    /// Every boundary between OBJ groups or materials becomes a seam.
    pub seams_from_groups: bool,
    /// Edges that must be cut, as pairs of vertex indices of the input file (0-based).
    pub cut_edges: Vec<[usize; 2]>,
    /// Edges that must stay folded, as pairs of vertex indices of the input file (0-based).
    pub keep_edges: Vec<[usize; 2]>,
    /// The pour opening.
    pub open_faces: OpenFaces,
    /// How pieces are grouped on the sheets.
    pub group: Grouping,
    /// Material name: a preset of `core/data/materials.toml` or of [`Settings::materials`].
    pub material: String,
    /// Material thickness in mm; default: the material's.
    pub thickness: Option<f64>,
    /// Wax coat inside the mold, mm; default: the material's.
    pub wax_coat: Option<f64>,
    /// Do not offset the surface for the paper's thickness and the wax coat.
    pub no_compensation: bool,
    /// Refuse the job when the compensation offset cannot be had everywhere (by default, concave details finer
    /// than the offset get less of it, and the report says how much).
    pub exact_offset: bool,
    /// Face resolution when neither `faces` nor `facet_size` nor `subdivide` is given: a fine mesh is
    /// simplified to the coarsest surface within this detail's deviation budget (never to faces smaller than
    /// the material's `min_face` on average), without the faces it leaves back to back and its separate parts
    /// smaller than `min_face` across; a coarse one is left alone.
    pub detail: Detail,
    /// The deviation budget of `detail`, in mm instead of a share of the model's size.
    pub max_deviation: Option<f64>,
    /// Simplify the mesh to at most this many faces (triangles) before unfolding.
    pub faces: Option<usize>,
    /// Simplify the mesh to faces of about this size, mm.
    pub facet_size: Option<f64>,
    /// Split every face this many times (0 = not at all) before unfolding.
    pub subdivide: u32,
    /// Material per OBJ group (`group name → material name`); other faces take `material`.
    pub group_materials: BTreeMap<String, String>,
    /// The materials names resolve in: the presets, plus a maker's file (`--material-file`, see
    /// [`Materials::with_file`]). Not part of the JSON settings.
    #[serde(skip)]
    pub materials: Materials,
    /// Print seam numbers (`true`) or not.
    pub labels: bool,
    /// The joint on every seam: `glue_tab`, `sawtooth`, `pin`, `plain`, `auto`, or a joint kind of the tiles.
    pub joint: String,
    /// Joints for chosen edges (file vertex indices), overriding `joint`.
    pub joint_edges: Vec<JointEdge>,
    /// Joints for the seams between two OBJ groups, overriding `joint`.
    pub joint_groups: Vec<JointGroups>,
    /// Along a run of seam edges, only every Nth edge gets joint features (1 = every edge).
    pub joint_every: usize,
    /// Length of one joint tile, mm (default: the joint kind's own pitch).
    pub tile_pitch: Option<f64>,
    /// Teeth are this much wider than their gaps, slots this much shorter than their pins' flanges, mm.
    pub fit_interference: f64,
    /// Extra score lines across each chosen face, so the paper bends smoothly (0 = none).
    pub score_density: usize,
    /// The groups whose faces get bend scores (empty = every face).
    pub score_groups: Vec<String>,
    /// The direction of the bend scores: `x`, `y`, `z` or `auto` (the direction of least curvature).
    pub score_axis: String,
    /// Support ribs evenly spaced along X, Y and Z (counts; `[0, 0, 0]` for none). Ignored when `rib_planes`
    /// lists planes.
    pub ribs: [u32; 3],
    /// Ribs at these planes instead of the evenly spaced ones.
    pub rib_planes: Vec<RibPlane>,
    /// Border of a rib around the mold's bounding box, mm.
    pub rib_border: f64,
    /// Rib material name (recorded on the rib pieces).
    pub rib_material: String,
    /// Rib material thickness in mm (the width of the slots where ribs cross, less their play).
    pub rib_thickness: f64,
}

/// A joint chosen for every seam between two groups.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointGroups {
    /// The two OBJ group (or object) names.
    pub groups: [String; 2],
    /// The joint kind.
    pub joint: String,
}

/// A joint chosen for one edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointEdge {
    /// The edge's two vertex indices in the file (0-based).
    pub edge: [usize; 2],
    /// The joint kind.
    pub joint: String,
}

/// One rib plane: `axis = offset` in model space (mm, after scaling), its rectangle turned by `rotation`
/// degrees about the plane's normal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RibPlane {
    /// The axis the plane is normal to.
    pub axis: crate::pattern::Axis,
    /// Where the plane cuts the axis, mm.
    pub offset: f64,
    /// Rotation of the rib's rectangle about the plane's normal, degrees.
    #[serde(default)]
    pub rotation: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            units: Units::Mm,
            scale: 1.0,
            fit_height: None,
            fit_size: None,
            sheet: "cameo-12x12".into(),
            margin: 5.0,
            spacing: 2.0,
            tab_height: 6.0,
            seam_angle: None,
            seams_from_groups: false,
            cut_edges: Vec::new(),
            keep_edges: Vec::new(),
            open_faces: OpenFaces::None,
            group: Grouping::Size,
            material: "chipboard".into(),
            thickness: None,
            wax_coat: None,
            no_compensation: false,
            exact_offset: false,
            detail: Detail::Standard,
            max_deviation: None,
            faces: None,
            facet_size: None,
            subdivide: 0,
            group_materials: BTreeMap::new(),
            materials: Materials::builtin(),
            labels: true,
            joint: "glue_tab".into(),
            joint_edges: Vec::new(),
            joint_groups: Vec::new(),
            joint_every: 1,
            tile_pitch: None,
            fit_interference: 0.15,
            score_density: 0,
            score_groups: Vec::new(),
            score_axis: "auto".into(),
            ribs: [3, 3, 2],
            rib_planes: Vec::new(),
            rib_border: 15.0,
            rib_material: "cardboard".into(),
            rib_thickness: 1.5,
        }
    }
}

/// A setting with a bad value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("setting `{field}`: {message}")]
pub struct SettingsError {
    /// The field's name (snake_case, as in the JSON and the long option).
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// The key a serde "unknown field `KEY`, expected one of ..." message names, whole even when the key holds
/// backticks itself.
pub fn unknown_field_name(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("unknown field `")?;
    let end = rest
        .rfind("`, expected")
        .or_else(|| rest.rfind("`, there are no fields"))?;
    Some(&rest[..end])
}

fn bad(field: &str, message: impl Into<String>) -> SettingsError {
    SettingsError {
        field: field.into(),
        message: message.into(),
    }
}

/// A sheet size in mm.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetSize {
    /// Preset name or `custom`.
    pub name: String,
    /// Width, mm.
    pub width: f64,
    /// Height, mm.
    pub height: f64,
}

/// The sheet presets: name, width, height (mm).
pub const SHEET_PRESETS: [(&str, f64, f64); 5] = [
    ("cameo-12x12", 304.8, 304.8),
    ("cameo-12x24", 304.8, 609.6),
    ("a4", 210.0, 297.0),
    ("a3", 297.0, 420.0),
    ("letter", 215.9, 279.4),
];

/// Parses a sheet preset name or `WxH` (mm).
pub fn parse_sheet(text: &str) -> Result<SheetSize, SettingsError> {
    let t = text.trim().to_ascii_lowercase();
    if let Some((name, w, h)) = SHEET_PRESETS.iter().find(|(n, _, _)| *n == t) {
        return Ok(SheetSize {
            name: (*name).into(),
            width: *w,
            height: *h,
        });
    }
    let names: Vec<&str> = SHEET_PRESETS.iter().map(|p| p.0).collect();
    let err = || {
        bad(
            "sheet",
            format!(
                "{text:?} is not a sheet: use one of {} or WxH in mm, e.g. 300x200",
                names.join(", ")
            ),
        )
    };
    let (w, h) = t.split_once('x').ok_or_else(err)?;
    let w: f64 = w.trim().parse().map_err(|_| err())?;
    let h: f64 = h.trim().parse().map_err(|_| err())?;
    if !(w.is_finite() && h.is_finite()) || w < 20.0 || h < 20.0 || w > 10_000.0 || h > 10_000.0 {
        return Err(bad(
            "sheet",
            format!("{text:?}: width and height must be between 20 and 10000 mm"),
        ));
    }
    Ok(SheetSize {
        name: "custom".into(),
        width: w,
        height: h,
    })
}

fn positive(field: &str, v: f64, max: f64) -> Result<(), SettingsError> {
    if !v.is_finite() || v <= 0.0 || v > max {
        return Err(bad(
            field,
            format!("{v} must be a number above 0 and at most {max}"),
        ));
    }
    Ok(())
}

fn non_negative(field: &str, v: f64, max: f64) -> Result<(), SettingsError> {
    if !v.is_finite() || v < 0.0 || v > max {
        return Err(bad(field, format!("{v} must be a number from 0 to {max}")));
    }
    Ok(())
}

impl Settings {
    /// Checks every value; the error names the first bad field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        positive("scale", self.scale, 1e6)?;
        if let Some(h) = self.fit_height {
            positive("fit_height", h, 10_000.0)?;
        }
        if let Some(s) = self.fit_size {
            positive("fit_size", s, 10_000.0)?;
        }
        if self.fit_height.is_some() && self.fit_size.is_some() {
            return Err(bad("fit_size", "give fit_height or fit_size, not both"));
        }
        let sheet = parse_sheet(&self.sheet)?;
        non_negative("margin", self.margin, 100.0)?;
        if 2.0 * self.margin >= sheet.width.min(sheet.height) - 10.0 {
            return Err(bad(
                "margin",
                format!(
                    "{} mm leaves no room on a {} × {} mm sheet",
                    self.margin, sheet.width, sheet.height
                ),
            ));
        }
        non_negative("spacing", self.spacing, 50.0)?;
        non_negative("tab_height", self.tab_height, 50.0)?;
        if let Some(a) = self.seam_angle {
            if !a.is_finite() || !(0.0..=180.0).contains(&a) {
                return Err(bad(
                    "seam_angle",
                    format!("{a} must be an angle from 0 to 180 degrees"),
                ));
            }
        }
        if self.joint_every == 0 || self.joint_every > 1000 {
            return Err(bad(
                "joint_every",
                format!("{} must be from 1 to 1000", self.joint_every),
            ));
        }
        if let Some(p) = self.tile_pitch {
            if !p.is_finite() || !(2.0..=200.0).contains(&p) {
                return Err(bad("tile_pitch", format!("{p} must be from 2 to 200 mm")));
            }
        }
        non_negative("fit_interference", self.fit_interference, 2.0)?;
        if self.score_density > 50 {
            return Err(bad(
                "score_density",
                format!(
                    "{} lines per face is too many: at most 50",
                    self.score_density
                ),
            ));
        }
        if !matches!(self.score_axis.as_str(), "x" | "y" | "z" | "auto") {
            return Err(bad(
                "score_axis",
                format!("{:?}: use x, y, z or auto", self.score_axis),
            ));
        }
        if let Some(t) = self.thickness {
            positive("thickness", t, 20.0)?;
        }
        if self.material.trim().is_empty() || self.material.len() > 64 {
            return Err(bad(
                "material",
                "give a material name of 1 to 64 characters",
            ));
        }
        self.materials
            .get(&self.material)
            .map_err(|e| bad("material", e.to_string()))?;
        for (group, name) in &self.group_materials {
            if group.trim().is_empty() {
                return Err(bad(
                    "group_materials",
                    "a group name is empty: use GROUP=MATERIAL",
                ));
            }
            self.materials
                .get(name)
                .map_err(|e| bad("group_materials", format!("group {group:?}: {e}")))?;
        }
        if let Some(w) = self.wax_coat {
            non_negative("wax_coat", w, 10.0)?;
        }
        if let Some(n) = self.faces {
            if !(4..=10_000_000).contains(&n) {
                return Err(bad("faces", format!("{n} must be from 4 to 10000000")));
            }
        }
        if let Some(s) = self.facet_size {
            positive("facet_size", s, 10_000.0)?;
        }
        if let Some(d) = self.max_deviation {
            positive("max_deviation", d, 1000.0)?;
            if self.detail == Detail::AsModelled {
                return Err(bad(
                    "max_deviation",
                    "detail as_modelled keeps every face: give max_deviation or as_modelled, not both",
                ));
            }
        }
        if self.faces.is_some() && self.facet_size.is_some() {
            return Err(bad("facet_size", "give faces or facet_size, not both"));
        }
        if self.subdivide > 4 {
            return Err(bad(
                "subdivide",
                format!(
                    "{} rounds is too many: each round makes 3 to 4 times the faces; use 0 to 4",
                    self.subdivide
                ),
            ));
        }
        if self.subdivide > 0 && (self.faces.is_some() || self.facet_size.is_some()) {
            return Err(bad(
                "subdivide",
                "give subdivide or faces/facet_size, not both: one refines, the other simplifies",
            ));
        }
        if let Some(n) = self.ribs.iter().find(|&&n| n > 20) {
            return Err(bad(
                "ribs",
                format!("{n} ribs along one axis: give 0 to 20"),
            ));
        }
        if self.rib_planes.len() > 60 {
            return Err(bad(
                "rib_planes",
                format!("{} planes: give at most 60", self.rib_planes.len()),
            ));
        }
        for p in &self.rib_planes {
            if !p.offset.is_finite() || p.offset.abs() > 1e6 {
                return Err(bad(
                    "rib_planes",
                    format!("offset {} must be a finite number of mm", p.offset),
                ));
            }
            if !p.rotation.is_finite() || p.rotation.abs() > 360.0 {
                return Err(bad(
                    "rib_planes",
                    format!("rotation {} must be from -360 to 360 degrees", p.rotation),
                ));
            }
        }
        if !self.rib_border.is_finite() || !(3.0..=200.0).contains(&self.rib_border) {
            return Err(bad(
                "rib_border",
                format!("{} must be from 3 to 200 mm", self.rib_border),
            ));
        }
        positive("rib_thickness", self.rib_thickness, 20.0)?;
        if self.rib_material.trim().is_empty() || self.rib_material.len() > 64 {
            return Err(bad(
                "rib_material",
                "give a material name of 1 to 64 characters",
            ));
        }
        Ok(())
    }

    /// The main material, with `thickness` and `wax_coat` applied when given.
    pub fn material(&self) -> Result<Material, SettingsError> {
        let mut m = self
            .materials
            .get(&self.material)
            .map_err(|e| bad("material", e.to_string()))?
            .clone();
        if let Some(t) = self.thickness {
            m.thickness = t;
        }
        if let Some(w) = self.wax_coat {
            m.wax_coat = w;
        }
        Ok(m)
    }

    /// The material of the faces of an OBJ group (the main material when the group has none of its own);
    /// `wax_coat` applies to every material, `thickness` only to the main one.
    pub fn material_of_group(&self, group: &str) -> Result<Material, SettingsError> {
        let Some(name) = self.group_materials.get(group) else {
            return self.material();
        };
        let mut m = self
            .materials
            .get(name)
            .map_err(|e| bad("group_materials", format!("group {group:?}: {e}")))?
            .clone();
        if let Some(w) = self.wax_coat {
            m.wax_coat = w;
        }
        Ok(m)
    }

    /// The outward offset of cavity compensation for a material, mm (0 with `no_compensation`).
    pub fn offset_for(&self, m: &Material) -> f64 {
        if self.no_compensation {
            0.0
        } else {
            m.offset(m.wax_coat)
        }
    }

    /// The sheet size (validated).
    pub fn sheet_size(&self) -> Result<SheetSize, SettingsError> {
        parse_sheet(&self.sheet)
    }

    /// Reads settings from JSON, rejecting unknown fields and bad values with the field's name.
    pub fn from_json(text: &str) -> Result<Settings, SettingsError> {
        Settings::from_json_with(text, Materials::builtin())
    }

    /// Reads settings from JSON whose material names resolve in `materials` (presets plus a maker's file).
    pub fn from_json_with(text: &str, materials: Materials) -> Result<Settings, SettingsError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let mut s: Settings = serde_path_to_error::deserialize(de).map_err(|e| {
            let inner = e.inner().to_string();
            let path = e.path().to_string();
            let field = if inner.starts_with("unknown field") {
                match unknown_field_name(&inner) {
                    Some(name) if !name.is_empty() => name.to_string(),
                    _ => "settings".to_string(),
                }
            } else if path == "." || path.is_empty() {
                "settings".to_string()
            } else {
                path
            };
            bad(&field, inner)
        })?;
        s.materials = materials;
        s.validate()?;
        Ok(s)
    }
}
