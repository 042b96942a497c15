//! Sheet materials: thickness, bending limits, wax coat and suggested cutter settings per line kind.
//!
//! The presets live in `core/data/materials.toml` (embedded). A maker's own file of the same shape adds
//! materials or overrides single fields of a preset ([`Materials::with_file`]); the command line reads the file,
//! this module parses its text. Drivers get plain numbers per machine family and line kind from
//! [`Material::cutter_settings`] and map them onto their own tool settings.

use crate::pattern::PathKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The embedded preset file.
pub const PRESETS_TOML: &str = include_str!("../data/materials.toml");

/// Why a material file or name is unusable.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MaterialError {
    /// The file is not TOML, or a material in it has a missing, unknown or out-of-range field.
    #[error("{file}: {message}")]
    File {
        /// The file's name (`materials.toml` for the presets).
        file: String,
        /// What is wrong and where.
        message: String,
    },
    /// No material has this name.
    #[error("unknown material {name:?}: use one of {}", known.join(", "))]
    Unknown {
        /// The name asked for.
        name: String,
        /// Every known name, sorted.
        known: Vec<String>,
    },
}

/// A machine family, for cutter settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Machine {
    /// A Silhouette Cameo (blade, force, speed, AutoBlade depth).
    Cameo,
    /// A GRBL laser (power, feed speed).
    Laser,
}

/// Cameo settings of one line kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameoTool {
    /// Tool holder, 1 or 2 (draws usually use a pen in holder 2).
    #[serde(default = "one")]
    pub holder: u32,
    /// Force, 1–33.
    pub force: u32,
    /// Speed, 1–30 (the machine's units; older models stop at 10).
    pub speed: u32,
    /// AutoBlade depth 0–10 (absent for a pen).
    #[serde(default)]
    pub depth: Option<u32>,
    /// Times each path is followed, 1–20.
    #[serde(default = "one")]
    pub passes: u32,
}

/// Laser settings of one line kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserTool {
    /// Power, % of the machine's maximum (0–100].
    pub power_pct: f64,
    /// Feed speed, mm/min.
    pub speed: f64,
    /// Times each path is followed, 1–20.
    #[serde(default = "one")]
    pub passes: u32,
    /// Air assist on.
    #[serde(default)]
    pub air_assist: bool,
}

fn one() -> u32 {
    1
}

/// Settings for each line kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerKind<T> {
    /// Draw paths (labels).
    pub draw: T,
    /// Score paths (folds).
    pub score: T,
    /// Cut paths.
    pub cut: T,
}

impl<T> PerKind<T> {
    /// The settings of one kind.
    pub fn get(&self, kind: PathKind) -> &T {
        match kind {
            PathKind::Draw => &self.draw,
            PathKind::Score => &self.score,
            PathKind::Cut => &self.cut,
        }
    }
}

/// One sheet material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Its name (the table's key in the file).
    #[serde(skip)]
    pub name: String,
    /// What it is, for people.
    #[serde(default)]
    pub description: String,
    /// Sheet thickness, mm.
    pub thickness: f64,
    /// The smallest radius the sheet bends to without cracking, mm.
    pub min_bend_radius: f64,
    /// The sharpest fold a score takes, as the dihedral turn in degrees (180 = folds flat).
    pub max_fold_angle: f64,
    /// The default wax coat on the inside of the mold, mm.
    pub wax_coat: f64,
    /// The narrowest face that still folds and scores cleanly by hand, mm; default five thicknesses. The
    /// default face resolution never makes faces smaller than this on average.
    #[serde(default)]
    pub min_face: Option<f64>,
    /// Silhouette Cameo settings per line kind.
    pub cameo: PerKind<CameoTool>,
    /// Laser settings per line kind.
    pub laser: PerKind<LaserTool>,
}

/// Cutter settings of one line kind on one machine family, as plain numbers (the shape of the drivers'
/// `ToolSettings`: a Cameo uses holder, speed, force, depth; a laser uses speed in mm/min, power, air assist).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutterSettings {
    /// Cameo tool holder (1 for a laser).
    pub holder: u32,
    /// Cameo: speed 1–30; laser: mm/min.
    pub speed: f64,
    /// Cameo force 1–33 (None for a laser).
    pub force: Option<u32>,
    /// Cameo AutoBlade depth 0–10 (None for a pen or a laser).
    pub depth: Option<u32>,
    /// Laser power % (None for a Cameo).
    pub power_pct: Option<f64>,
    /// Times each path is followed.
    pub passes: u32,
    /// Laser air assist (false for a Cameo).
    pub air_assist: bool,
}

impl Material {
    /// The suggested settings of one line kind on one machine family.
    pub fn cutter_settings(&self, machine: Machine, kind: PathKind) -> CutterSettings {
        match machine {
            Machine::Cameo => {
                let t = self.cameo.get(kind);
                CutterSettings {
                    holder: t.holder,
                    speed: t.speed as f64,
                    force: Some(t.force),
                    depth: t.depth,
                    power_pct: None,
                    passes: t.passes,
                    air_assist: false,
                }
            }
            Machine::Laser => {
                let t = self.laser.get(kind);
                CutterSettings {
                    holder: 1,
                    speed: t.speed,
                    force: None,
                    depth: None,
                    power_pct: Some(t.power_pct),
                    passes: t.passes,
                    air_assist: t.air_assist,
                }
            }
        }
    }

    /// The narrowest face that folds by hand, mm ([`Material::min_face`]'s field, or five thicknesses).
    pub fn min_face(&self) -> f64 {
        self.min_face.unwrap_or(5.0 * self.thickness)
    }

    /// The outward offset that compensates for this material: half its thickness plus `wax_coat` (mm).
    pub fn offset(&self, wax_coat: f64) -> f64 {
        self.thickness * 0.5 + wax_coat
    }

    fn check(&self) -> Result<(), String> {
        let range = |what: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(format!("{what} is {v}; it must be from {lo} to {hi}"))
            }
        };
        if !(self.thickness.is_finite() && self.thickness > 0.0 && self.thickness <= 20.0) {
            return Err(format!(
                "thickness is {}; it must be above 0 and at most 20 mm",
                self.thickness
            ));
        }
        range("min_bend_radius", self.min_bend_radius, 0.0, 1000.0)?;
        range("max_fold_angle", self.max_fold_angle, 1.0, 180.0)?;
        range("wax_coat", self.wax_coat, 0.0, 10.0)?;
        if let Some(f) = self.min_face {
            range("min_face", f, 0.0, 1000.0)?;
        }
        for kind in [PathKind::Draw, PathKind::Score, PathKind::Cut] {
            let k = kind.as_str();
            let c = self.cameo.get(kind);
            range(&format!("cameo.{k}.holder"), c.holder as f64, 1.0, 2.0)?;
            range(&format!("cameo.{k}.force"), c.force as f64, 1.0, 33.0)?;
            range(&format!("cameo.{k}.speed"), c.speed as f64, 1.0, 30.0)?;
            if let Some(d) = c.depth {
                range(&format!("cameo.{k}.depth"), d as f64, 0.0, 10.0)?;
            }
            range(&format!("cameo.{k}.passes"), c.passes as f64, 1.0, 20.0)?;
            let l = self.laser.get(kind);
            if !(l.power_pct.is_finite() && l.power_pct > 0.0 && l.power_pct <= 100.0) {
                return Err(format!(
                    "laser.{k}.power_pct is {}; it must be above 0 and at most 100",
                    l.power_pct
                ));
            }
            range(&format!("laser.{k}.speed"), l.speed, 1.0, 100_000.0)?;
            range(&format!("laser.{k}.passes"), l.passes as f64, 1.0, 20.0)?;
        }
        Ok(())
    }
}

/// A catalogue of materials by name (sorted).
#[derive(Debug, Clone, PartialEq)]
pub struct Materials {
    tables: toml::Table,
    list: BTreeMap<String, Material>,
}

impl Default for Materials {
    /// The presets.
    fn default() -> Self {
        Materials::builtin()
    }
}

/// Lower case, `_` and spaces as `-`.
fn normalise(name: &str) -> String {
    name.trim().to_ascii_lowercase().replace(['_', ' '], "-")
}

fn merge(into: &mut toml::Table, from: toml::Table) {
    for (k, v) in from {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

impl Materials {
    /// The presets of `core/data/materials.toml`.
    pub fn builtin() -> Materials {
        // The embedded file is ours and a test parses it; an empty catalogue is the only fallback.
        Materials::from_toml(PRESETS_TOML, "materials.toml").unwrap_or_else(|_| Materials {
            tables: toml::Table::new(),
            list: BTreeMap::new(),
        })
    }

    /// Parses a catalogue from TOML text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Materials, MaterialError> {
        let mut m = Materials {
            tables: toml::Table::new(),
            list: BTreeMap::new(),
        };
        m.add(text, file)?;
        Ok(m)
    }

    /// This catalogue with a maker's file added: new names are added, fields given for a known name replace
    /// that material's fields (the rest stay). `file` names the file in errors.
    pub fn with_file(mut self, text: &str, file: &str) -> Result<Materials, MaterialError> {
        self.add(text, file)?;
        Ok(self)
    }

    fn add(&mut self, text: &str, file: &str) -> Result<(), MaterialError> {
        let err = |message: String| MaterialError::File {
            file: file.to_string(),
            message,
        };
        let parsed: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| err(e.to_string().trim_end().replace('\n', " ")))?;
        if parsed.is_empty() {
            return Err(err(
                "no materials: give one table per material, e.g. [my-card] with thickness = 0.4"
                    .into(),
            ));
        }
        let mut tables = self.tables.clone();
        let mut changed = Vec::new();
        for (name, value) in parsed {
            let key = normalise(&name);
            if key.is_empty()
                || key.len() > 64
                || !key
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '.')
            {
                return Err(err(format!(
                    "{name:?} is not a material name: use letters, digits and dashes (1 to 64)"
                )));
            }
            let toml::Value::Table(t) = value else {
                return Err(err(format!(
                    "{name:?} must be a table of fields ([{name}] with thickness = ...), not a single value"
                )));
            };
            match tables.get_mut(&key) {
                Some(toml::Value::Table(old)) => merge(old, t),
                _ => {
                    tables.insert(key.clone(), toml::Value::Table(t));
                }
            }
            changed.push(key);
        }
        let mut list = self.list.clone();
        for key in changed {
            let value = tables
                .get(&key)
                .cloned()
                .unwrap_or(toml::Value::Boolean(false));
            let mut material: Material = value.try_into().map_err(|e: toml::de::Error| {
                err(format!("material {key:?}: {}", e.message().trim_end()))
            })?;
            material.name = key.clone();
            material
                .check()
                .map_err(|m| err(format!("material {key:?}: {m}")))?;
            list.insert(key, material);
        }
        self.tables = tables;
        self.list = list;
        Ok(())
    }

    /// The material of a name (case-insensitive, `_` or `-`), or an error listing every known name.
    pub fn get(&self, name: &str) -> Result<&Material, MaterialError> {
        self.list
            .get(&normalise(name))
            .ok_or_else(|| MaterialError::Unknown {
                name: name.to_string(),
                known: self.names(),
            })
    }

    /// Every material's name, sorted.
    pub fn names(&self) -> Vec<String> {
        self.list.keys().cloned().collect()
    }

    /// Every material, by name.
    pub fn iter(&self) -> impl Iterator<Item = &Material> {
        self.list.values()
    }
}

/// A preset by name (a shortcut for `Materials::builtin().get(name)`).
pub fn preset(name: &str) -> Result<Material, MaterialError> {
    Materials::builtin().get(name).cloned()
}
