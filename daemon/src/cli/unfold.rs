//! `foldmold unfold MESH -o OUT`: a mesh in, a pattern file out (JSON, SVG, DXF, PDF or PNG by OUT's extension).

use anyhow::{bail, Context};
use foldmold_core::export;
use foldmold_core::material::Materials;
use foldmold_core::settings::{Detail, Grouping, OpenFaces, Settings, Units};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `foldmold unfold`. Every setting has the name of its field in the daemon's JSON settings.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The mesh: .obj, .stl or .ply.
    pub mesh: PathBuf,
    /// Where to write: .json (foldmold.pattern/1), .svg, .dxf, .pdf or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Settings as a JSON file (the daemon's `settings`); flags given here override it.
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Units of the mesh file.
    #[arg(long, value_parser = ["mm", "cm", "m", "in"])]
    pub units: Option<String>,
    /// Extra scale factor.
    #[arg(long)]
    pub scale: Option<f64>,
    /// Scale so the model is this tall (Z), mm.
    #[arg(long, conflicts_with = "fit_size")]
    pub fit_height: Option<f64>,
    /// Scale so the model's largest dimension is this, mm.
    #[arg(long)]
    pub fit_size: Option<f64>,
    /// Sheet: cameo-12x12, cameo-12x24, a4, a3, letter, or WxH in mm.
    #[arg(long)]
    pub sheet: Option<String>,
    /// Free border on every sheet edge, mm.
    #[arg(long)]
    pub margin: Option<f64>,
    /// Gap between pieces, mm.
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Glue tab height, mm.
    #[arg(long)]
    pub tab_height: Option<f64>,
    /// Cut every edge whose faces meet at more than this angle, degrees.
    #[arg(long)]
    pub seam_angle: Option<f64>,
    /// Cut along every boundary between OBJ groups or materials.
    #[arg(long)]
    pub seams_from_groups: bool,
    /// An edge that must be cut, as two vertex indices of the file (0-based): `--cut-edge 3,7`. Repeatable.
    #[arg(long = "cut-edge", value_parser = parse_pair)]
    pub cut_edges: Vec<[usize; 2]>,
    /// An edge that must stay folded: `--keep-edge 3,7`. Repeatable.
    #[arg(long = "keep-edge", value_parser = parse_pair)]
    pub keep_edges: Vec<[usize; 2]>,
    /// Leave out the top (the largest flat region facing +Z) as the pour opening.
    #[arg(long, value_parser = ["none", "top"])]
    pub open_faces: Option<String>,
    /// `assembly` keeps islands that join each other near each other.
    #[arg(long, value_parser = ["size", "assembly"])]
    pub group: Option<String>,
    /// Material: a preset (chipboard, cardstock, cardboard, kraft-board, ...) or one of --material-file.
    #[arg(long)]
    pub material: Option<String>,
    /// A TOML file of materials (the shape of core/data/materials.toml): adds materials, overrides fields.
    #[arg(long)]
    pub material_file: Option<PathBuf>,
    /// Material thickness, mm (default: the material's).
    #[arg(long)]
    pub thickness: Option<f64>,
    /// Wax coat inside the mold, mm (default: the material's).
    #[arg(long)]
    pub wax_coat: Option<f64>,
    /// Do not offset the surface for the paper's thickness and the wax coat.
    #[arg(long)]
    pub no_compensation: bool,
    /// Refuse when the compensation offset cannot be had everywhere (by default, details finer than the offset
    /// get less of it, and the report says how much).
    #[arg(long)]
    pub exact_offset: bool,
    /// The material of an OBJ group's faces: `--group-material lid=cardstock`. Repeatable.
    #[arg(long = "group-material", value_parser = parse_group_material)]
    pub group_materials: Vec<(String, String)>,
    /// Simplify the mesh to at most this many faces before unfolding, or `all` to keep every face as modelled.
    /// By default a fine mesh (a scan, a sculpt) is simplified within `--detail`'s deviation budget.
    #[arg(long, conflicts_with = "facet_size", value_parser = parse_faces)]
    pub faces: Option<Faces>,
    /// Simplify the mesh to faces of about this size, mm.
    #[arg(long)]
    pub facet_size: Option<f64>,
    /// How closely a fine mesh's simplified surface follows the model: fine (0.5 % of its size), standard
    /// (1 %, the default), coarse (2 %) or as-modelled (every face).
    #[arg(long, value_parser = ["fine", "standard", "coarse", "as-modelled"])]
    pub detail: Option<String>,
    /// The deviation budget of `--detail` in mm instead of a share of the model's size.
    #[arg(long)]
    pub max_deviation: Option<f64>,
    /// Split every face this many times before unfolding (finer facets, same surface).
    #[arg(long)]
    pub subdivide: Option<u32>,
    /// Seam numbers and piece names: all or none.
    #[arg(long, value_parser = ["all", "none"])]
    pub labels: Option<String>,
    /// The joint on every seam: glue_tab, sawtooth, pin, plain, auto (pins on curved seams, sawtooth on long
    /// straight ones, glue tabs elsewhere), or a joint kind of the tiles.
    #[arg(long)]
    pub joint: Option<String>,
    /// A joint for one edge: `--joint-edge 3,7=pin` (file vertex indices, 0-based). Repeatable.
    #[arg(long = "joint-edge", value_parser = parse_joint_edge)]
    pub joint_edges: Vec<foldmold_core::settings::JointEdge>,
    /// A joint for the seams between two OBJ groups: `--joint-groups wall,base=pin`. Repeatable.
    #[arg(long = "joint-groups", value_parser = parse_joint_groups)]
    pub joint_groups: Vec<foldmold_core::settings::JointGroups>,
    /// Only every Nth tile of a seam carries its feature (thins joints along a curve).
    #[arg(long)]
    pub joint_every: Option<usize>,
    /// Length of one joint tile, mm.
    #[arg(long)]
    pub tile_pitch: Option<f64>,
    /// How much wider teeth are than their gaps (and slots shorter than pin flanges), mm.
    #[arg(long)]
    pub fit_interference: Option<f64>,
    /// Extra score lines across each chosen face, so the paper bends smoothly.
    #[arg(long)]
    pub score_density: Option<usize>,
    /// Groups whose faces get bend scores (comma-separated; default every face).
    #[arg(long, value_delimiter = ',')]
    pub score_groups: Vec<String>,
    /// Direction of the bend scores: x, y, z or auto (least curvature).
    #[arg(long, value_parser = ["x", "y", "z", "auto"])]
    pub score_axis: Option<String>,
    /// A folder of tile SVG files and a joints.toml that replace or add to the built-in ones.
    #[arg(long)]
    pub tiles: Option<PathBuf>,
    /// Support ribs along X, Y and Z, evenly spaced: `--ribs 3,3,2` (the default), or `--ribs 0` for none.
    #[arg(long, value_parser = parse_ribs)]
    pub ribs: Option<[u32; 3]>,
    /// A rib at a plane instead of the evenly spaced ones: `--rib x=40`, `--rib z=12.5@30` (turned 30° about
    /// its normal). Repeatable.
    #[arg(long = "rib", value_parser = parse_rib)]
    pub rib_planes: Vec<foldmold_core::settings::RibPlane>,
    /// Border of the ribs around the mold's bounding box, mm.
    #[arg(long)]
    pub rib_border: Option<f64>,
    /// Resolution of a PNG preview.
    #[arg(long, default_value_t = 150.0)]
    pub dpi: f64,
    /// Threads to spread the work over (the unfold's attempts, the ribs, the sheets): all cores by default
    /// (or RAYON_NUM_THREADS). The pattern is the same whatever the number.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
}

fn parse_joint_edge(s: &str) -> Result<foldmold_core::settings::JointEdge, String> {
    let (edge, joint) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: give A,B=JOINT, e.g. 3,7=pin"))?;
    Ok(foldmold_core::settings::JointEdge {
        edge: parse_pair(edge)?,
        joint: joint.trim().to_string(),
    })
}

/// The built-in tiles, with the files of `dir` (its `*.svg` and `joints.toml`) replacing or adding to them.
fn tiles_from(dir: &Path) -> anyhow::Result<foldmold_core::joinery::TileSet> {
    let mut files: std::collections::BTreeMap<String, String> = foldmold_tiles::TILES
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()))
        .collect();
    let mut joints = foldmold_tiles::JOINTS.to_string();
    for entry in
        std::fs::read_dir(dir).with_context(|| format!("reading tiles from {}", dir.display()))?
    {
        let path = entry?.path();
        let name = path
            .file_stem()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => {
                files.insert(
                    name,
                    std::fs::read_to_string(&path)
                        .with_context(|| format!("reading {}", path.display()))?,
                );
            }
            Some("toml") if name == "joints" => {
                joints = std::fs::read_to_string(&path)
                    .with_context(|| format!("reading {}", path.display()))?;
            }
            _ => {}
        }
    }
    Ok(foldmold_core::joinery::TileSet::from_sources(
        files, &joints,
    )?)
}

fn parse_joint_groups(s: &str) -> Result<foldmold_core::settings::JointGroups, String> {
    let err = || format!("{s:?}: give GROUP_A,GROUP_B=JOINT, e.g. wall,base=pin");
    let (groups, joint) = s.split_once('=').ok_or_else(err)?;
    let (a, b) = groups.split_once(',').ok_or_else(err)?;
    Ok(foldmold_core::settings::JointGroups {
        groups: [a.trim().to_string(), b.trim().to_string()],
        joint: joint.trim().to_string(),
    })
}

/// `--faces`: a face count, or every face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Faces {
    /// Keep every face as modelled.
    All,
    /// Simplify to at most this many.
    Count(usize),
}

fn parse_faces(s: &str) -> Result<Faces, String> {
    if s.eq_ignore_ascii_case("all") {
        return Ok(Faces::All);
    }
    s.parse()
        .map(Faces::Count)
        .map_err(|_| format!("{s:?}: give a face count (e.g. 2000) or `all` to keep every face"))
}

fn parse_group_material(s: &str) -> Result<(String, String), String> {
    let (g, m) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: give GROUP=MATERIAL, e.g. lid=cardstock"))?;
    Ok((g.trim().to_string(), m.trim().to_string()))
}

fn parse_ribs(s: &str) -> Result<[u32; 3], String> {
    let n = |t: &str| {
        t.trim()
            .parse::<u32>()
            .map_err(|_| format!("{t:?} is not a rib count"))
    };
    match s.split(',').collect::<Vec<_>>()[..] {
        [one] if n(one)? == 0 => Ok([0, 0, 0]),
        [x, y, z] => Ok([n(x)?, n(y)?, n(z)?]),
        _ => Err(format!(
            "{s:?}: give three counts X,Y,Z (e.g. 3,3,2) or 0 for no ribs"
        )),
    }
}

fn parse_rib(s: &str) -> Result<foldmold_core::settings::RibPlane, String> {
    use foldmold_core::pattern::Axis;
    let err = || format!("{s:?}: give a plane as AXIS=OFFSET[@DEGREES], e.g. x=40 or z=12.5@30");
    let (axis, rest) = s.split_once('=').ok_or_else(err)?;
    let axis = match axis.trim().to_ascii_lowercase().as_str() {
        "x" => Axis::X,
        "y" => Axis::Y,
        "z" => Axis::Z,
        _ => return Err(err()),
    };
    let (offset, rotation) = rest.split_once('@').unwrap_or((rest, "0"));
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(err)
    };
    Ok(foldmold_core::settings::RibPlane {
        axis,
        offset: num(offset)?,
        rotation: num(rotation)?,
    })
}

fn parse_pair(s: &str) -> Result<[usize; 2], String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("{s:?}: give two vertex indices as A,B"))?;
    let n = |t: &str| {
        t.trim()
            .parse::<usize>()
            .map_err(|_| format!("{t:?} is not a vertex index"))
    };
    Ok([n(a)?, n(b)?])
}

impl Args {
    /// The job's settings: the file's, then the flags.
    pub fn settings(&self) -> anyhow::Result<Settings> {
        let mut materials = Materials::builtin();
        if let Some(path) = &self.material_file {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            materials = materials
                .with_file(&text, &path.display().to_string())
                .map_err(|e| anyhow::anyhow!("--material-file: {e}"))?;
        }
        let mut s = match &self.settings {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading {}", path.display()))?;
                Settings::from_json_with(&text, materials)
                    .with_context(|| format!("in {}", path.display()))?
            }
            None => Settings {
                materials,
                ..Settings::default()
            },
        };
        if let Some(u) = &self.units {
            s.units = match u.as_str() {
                "cm" => Units::Cm,
                "m" => Units::M,
                "in" => Units::In,
                _ => Units::Mm,
            };
        }
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = &self.$f { s.$f = v.clone(); } )* };
        }
        set!(scale, sheet, margin, spacing, tab_height, material);
        if self.thickness.is_some() {
            s.thickness = self.thickness;
        }
        if self.wax_coat.is_some() {
            s.wax_coat = self.wax_coat;
        }
        s.no_compensation |= self.no_compensation;
        s.exact_offset |= self.exact_offset;
        for (g, m) in &self.group_materials {
            s.group_materials.insert(g.clone(), m.clone());
        }
        match self.faces {
            Some(Faces::All) => {
                s.detail = Detail::AsModelled;
                s.faces = None;
                s.facet_size = None;
                s.max_deviation = None;
            }
            Some(Faces::Count(n)) => {
                s.faces = Some(n);
                s.facet_size = None;
            }
            None => {}
        }
        if let Some(d) = &self.detail {
            s.detail = match d.as_str() {
                "fine" => Detail::Fine,
                "coarse" => Detail::Coarse,
                "as-modelled" => Detail::AsModelled,
                _ => Detail::Standard,
            };
        }
        if self.max_deviation.is_some() {
            s.max_deviation = self.max_deviation;
        }
        if self.facet_size.is_some() {
            s.facet_size = self.facet_size;
            s.faces = None;
        }
        if let Some(n) = self.subdivide {
            s.subdivide = n;
        }
        if self.fit_height.is_some() {
            s.fit_height = self.fit_height;
            s.fit_size = None;
        }
        if self.fit_size.is_some() {
            s.fit_size = self.fit_size;
            s.fit_height = None;
        }
        if self.seam_angle.is_some() {
            s.seam_angle = self.seam_angle;
        }
        s.seams_from_groups |= self.seams_from_groups;
        s.cut_edges.extend(self.cut_edges.iter().copied());
        s.keep_edges.extend(self.keep_edges.iter().copied());
        if let Some(o) = &self.open_faces {
            s.open_faces = if o == "top" {
                OpenFaces::Top
            } else {
                OpenFaces::None
            };
        }
        if let Some(g) = &self.group {
            s.group = if g == "assembly" {
                Grouping::Assembly
            } else {
                Grouping::Size
            };
        }
        if let Some(r) = self.ribs {
            s.ribs = r;
        }
        s.rib_planes.extend(self.rib_planes.iter().cloned());
        if let Some(b) = self.rib_border {
            s.rib_border = b;
        }
        if let Some(l) = &self.labels {
            s.labels = l == "all";
        }
        if let Some(j) = &self.joint {
            s.joint = j.clone();
        }
        s.joint_edges.extend(self.joint_edges.iter().cloned());
        s.joint_groups.extend(self.joint_groups.iter().cloned());
        if let Some(n) = self.joint_every {
            s.joint_every = n;
        }
        if self.tile_pitch.is_some() {
            s.tile_pitch = self.tile_pitch;
        }
        if let Some(f) = self.fit_interference {
            s.fit_interference = f;
        }
        if let Some(n) = self.score_density {
            s.score_density = n;
        }
        s.score_groups.extend(self.score_groups.iter().cloned());
        if let Some(a) = &self.score_axis {
            s.score_axis = a.clone();
        }
        s.validate()
            .map_err(|e| anyhow::anyhow!("--{}: {}", e.field.replace('_', "-"), e.message))?;
        Ok(s)
    }
}

/// The output kinds, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// foldmold.pattern/1 JSON.
    Json,
    /// SVG, one layer per sheet.
    Svg,
    /// DXF (R12), layers cut, score and draw, true size in mm.
    Dxf,
    /// PDF, one page per sheet.
    Pdf,
    /// PNG preview.
    Png,
}

/// The output kind of a path.
pub fn output_kind(path: &Path) -> anyhow::Result<OutputKind> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    Ok(match ext.as_deref() {
        Some("json") => OutputKind::Json,
        Some("svg") => OutputKind::Svg,
        Some("dxf") => OutputKind::Dxf,
        Some("pdf") => OutputKind::Pdf,
        Some("png") => OutputKind::Png,
        _ => bail!(
            "{}: write to a file ending in .json, .svg, .dxf, .pdf or .png",
            path.display()
        ),
    })
}

/// Runs `foldmold unfold`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(usize::from(n))
            .build_global()
            .context("cannot start the worker threads (--threads)")?;
    }
    let settings = args.settings()?;
    let kind = output_kind(&args.output)?;
    let name = args
        .mesh
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("mesh")
        .to_string();
    let bytes =
        std::fs::read(&args.mesh).with_context(|| format!("reading {}", args.mesh.display()))?;
    let spinner = progress(&format!("unfolding {name}"));
    let start = Instant::now();
    let tiles = match &args.tiles {
        Some(dir) => tiles_from(dir)?,
        None => foldmold_core::joinery::TileSet::builtin()?,
    };
    let generated = foldmold_core::generate_with_tiles(&name, &bytes, &settings, &tiles);
    spinner.finish_and_clear();
    // Nothing after needs the file's bytes.
    drop(bytes);
    let generated =
        generated.with_context(|| format!("cannot make a pattern of {}", args.mesh.display()))?;
    let pattern = &generated.pattern;
    // JSON is streamed into the file (a 100,000-face pattern is over 130 MB of text); the other exporters give
    // their document whole, which is written as it is, without another copy.
    match kind {
        OutputKind::Json => write_atomically(&args.output, |w| pattern.write_json(w))?,
        OutputKind::Svg => {
            let svg = export::svg::document(pattern);
            write_atomically(&args.output, |w| w.write_all(svg.as_bytes()))?
        }
        OutputKind::Dxf => {
            let dxf = export::dxf::document(pattern);
            write_atomically(&args.output, |w| w.write_all(dxf.as_bytes()))?
        }
        OutputKind::Pdf => {
            let pdf = export::pdf::document(pattern);
            write_atomically(&args.output, |w| w.write_all(&pdf))?
        }
        OutputKind::Png => {
            let png = export::png::render(pattern, args.dpi)?;
            write_atomically(&args.output, |w| w.write_all(&png))?
        }
    }
    let r = &generated.report;
    eprintln!(
        "{name}: {} faces → {} islands on {} sheet(s) ({}), utilisation {:.0} %",
        r.faces,
        r.islands,
        r.sheets,
        pattern.sheet.name,
        r.utilisation * 100.0
    );
    eprintln!(
        "cut {:.0} mm, score {:.0} mm, {} seams; {:.0} ms (import {:.0}, resolution {:.0}, compensation {:.0}, \
         unfold {:.0}, pack {:.0}, ribs {:.0})",
        r.cut_mm,
        r.score_mm,
        r.seams,
        start.elapsed().as_secs_f64() * 1e3,
        r.import_s * 1e3,
        r.resolution_s * 1e3,
        r.compensation_s * 1e3,
        r.unfold_s * 1e3,
        r.layout_s * 1e3,
        r.ribs_s * 1e3
    );
    if r.offset_mm > 0.0 {
        eprintln!(
            "offset {:.2} mm outward for {}: model {:.1} mL, pattern {:.1} mL, cavity {:.1} mL",
            r.offset_mm,
            pattern.material.name,
            r.model_volume_mm3 / 1e3,
            r.pattern_volume_mm3 / 1e3,
            r.cavity_volume_mm3 / 1e3
        );
        if r.offset_shortfall_mm > 0.0 {
            eprintln!(
                "offset reduced on {:.1} % of the surface (concave details finer than it), by up to {:.2} mm",
                100.0 * r.offset_reduced_share,
                r.offset_shortfall_mm
            );
        }
    } else {
        eprintln!(
            "no compensation: model {:.1} mL, cavity inside the paper {:.1} mL",
            r.model_volume_mm3 / 1e3,
            r.cavity_volume_mm3 / 1e3
        );
    }
    if let (Some(from), Some(dev)) = (r.simplified_from, r.deviation_mm) {
        eprintln!(
            "face resolution: {from} → {} faces, largest deviation {dev:.2} mm",
            r.faces
        );
    }
    for w in &pattern.warnings {
        eprintln!("warning [{}]: {}", w.code, w.message);
    }
    eprintln!("wrote {}", args.output.display());
    Ok(())
}

/// A spinner on stderr when it is a terminal (nothing otherwise).
fn progress(message: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new_spinner().with_message(message.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    bar
}

/// Writes a file through a temporary file in the same folder, so a reader never sees half a file: `write` gets a
/// buffered writer over the temporary file, which is renamed over `path` once everything is written. On any
/// error the temporary file is removed, `path` is left as it was, and the error names `path` and says what to do.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("out")
    ));
    let cannot = |e: std::io::Error| {
        anyhow::anyhow!(
            "cannot write {}: {e}; check that the folder {} exists, that you may write in it and that the disk \
             has room, or give another -o",
            path.display(),
            dir.display()
        )
    };
    let file = File::create(&tmp).map_err(cannot)?;
    let mut out = BufWriter::with_capacity(1 << 16, file);
    let written = write(&mut out).and_then(|()| out.flush());
    drop(out);
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(cannot(e));
    }
    Ok(())
}
