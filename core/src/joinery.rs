//! Joinery from tiles: sawtooth teeth, pins and slots, built from the tile designs of `foldmold-tiles`.
//!
//! A joint kind is a sequence of tiles for one mating edge and its mate's sequence (`joints.toml`). A seam of
//! length `L` gets `floor(L / pitch)` cells, centred; cell `j` carries `sequence[j % n]` on the side whose boundary
//! runs along the seam's vertex order and `mate[j % m]` on the other side, so the features of both sides occupy the
//! same stretch of the 3D edge and register once folded.

use glam::DVec2;
use std::collections::BTreeMap;

/// One tile: the feature's cut line from the edge's start to its end, and holes, in mm (x along the edge,
/// y outward).
#[derive(Debug, Clone, PartialEq)]
pub struct Tile {
    /// The tile's name (its file name without `.svg`).
    pub name: String,
    /// Length of the edge cell as drawn, mm.
    pub width: f64,
    /// The cut line from `(0, 0)` to `(width, 0)`; y > 0 is outward (away from the piece).
    pub outline: Vec<DVec2>,
    /// Closed holes.
    pub holes: Vec<Vec<DVec2>>,
}

impl Tile {
    /// Whether the tile stands out beyond the edge (and so folds on a scored base line).
    pub fn protrudes(&self) -> bool {
        self.outline.iter().any(|p| p.y > 1e-9)
    }
}

/// A joint kind: the tiles along one edge and along its mate.
#[derive(Debug, Clone, PartialEq)]
pub struct JointSpec {
    /// Tiles along the edge whose boundary runs in the seam's vertex order.
    pub sequence: Vec<String>,
    /// Tiles along the mating edge.
    pub mate: Vec<String>,
    /// Default cell length, mm.
    pub pitch: f64,
}

/// Why tiles could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TileError {
    /// A tile file is broken.
    #[error("tile file {file}: {message}")]
    Tile {
        /// The file name.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The joint list is broken.
    #[error("joints.toml: {0}")]
    Joints(String),
}

/// Tiles and joint kinds.
#[derive(Debug, Clone, PartialEq)]
pub struct TileSet {
    /// Tiles by name.
    pub tiles: BTreeMap<String, Tile>,
    /// Joint kinds by name (`sawtooth`, `pin`, ...).
    pub joints: BTreeMap<String, JointSpec>,
}

impl TileSet {
    /// The tiles and joints built into FoldMold.
    pub fn builtin() -> Result<TileSet, TileError> {
        TileSet::from_sources(
            foldmold_tiles::TILES
                .iter()
                .map(|(n, t)| (n.to_string(), t.to_string())),
            foldmold_tiles::JOINTS,
        )
    }

    /// Reads tiles (name, SVG text) and a joint list (TOML text).
    pub fn from_sources(
        files: impl IntoIterator<Item = (String, String)>,
        joints_toml: &str,
    ) -> Result<TileSet, TileError> {
        let mut tiles = BTreeMap::new();
        for (name, svg) in files {
            let tile = parse_tile(&name, &svg)?;
            tiles.insert(name, tile);
        }
        let table: toml::Table = joints_toml
            .parse()
            .map_err(|e: toml::de::Error| TileError::Joints(e.to_string()))?;
        let mut joints = BTreeMap::new();
        for (kind, value) in table {
            let get_list = |key: &str| -> Result<Vec<String>, TileError> {
                let list = value.get(key).and_then(|v| v.as_array()).ok_or_else(|| {
                    TileError::Joints(format!("[{kind}] needs `{key} = [\"tile\", ...]`"))
                })?;
                let names: Vec<String> = list
                    .iter()
                    .filter_map(|v| v.as_str().map(str::to_string))
                    .collect();
                if names.is_empty() || names.len() != list.len() {
                    return Err(TileError::Joints(format!(
                        "[{kind}] `{key}` must be a non-empty list of tile names"
                    )));
                }
                for n in &names {
                    if !tiles.contains_key(n) {
                        return Err(TileError::Joints(format!(
                            "[{kind}] uses tile {n:?}, but there is no {n}.svg"
                        )));
                    }
                }
                Ok(names)
            };
            let sequence = get_list("sequence")?;
            let mate = get_list("mate")?;
            let pitch = value
                .get("pitch")
                .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
                .unwrap_or(10.0);
            if !(pitch.is_finite() && (1.0..=200.0).contains(&pitch)) {
                return Err(TileError::Joints(format!(
                    "[{kind}] pitch {pitch} must be between 1 and 200 mm"
                )));
            }
            joints.insert(
                kind,
                JointSpec {
                    sequence,
                    mate,
                    pitch,
                },
            );
        }
        Ok(TileSet { tiles, joints })
    }
}

/// Parses one tile SVG (paths drawn without transforms; user units are mm).
pub fn parse_tile(name: &str, svg: &str) -> Result<Tile, TileError> {
    let err = |message: String| TileError::Tile {
        file: format!("{name}.svg"),
        message,
    };
    let tree = usvg::Tree::from_str(svg, &usvg::Options::default())
        .map_err(|e| err(format!("not a valid SVG: {e}")))?;
    let mut paths: Vec<(String, Vec<Vec<DVec2>>)> = Vec::new();
    collect(tree.root(), &mut paths);
    let find = |id: &str| paths.iter().find(|(i, _)| i == id).map(|(_, p)| p.clone());
    let edge =
        find("edge").ok_or_else(|| err("no path with id=\"edge\" marking the edge line".into()))?;
    let edge = edge
        .first()
        .filter(|e| e.len() >= 2)
        .ok_or_else(|| err("the edge path needs a start and an end".into()))?;
    let (start, end) = (edge[0], edge[edge.len() - 1]);
    if (start.y).abs() > 1e-6 || (end.y).abs() > 1e-6 || start.x.abs() > 1e-6 || end.x <= 0.0 {
        return Err(err(format!("the edge must run along y = 0 from x = 0 to a positive x; it runs from {start} to {end}")));
    }
    let outline = find("outline").ok_or_else(|| err("no path with id=\"outline\"".into()))?;
    let outline = outline.into_iter().next().unwrap_or_default();
    let (first, last) = (outline.first().copied(), outline.last().copied());
    if first.is_none_or(|p| p.distance(start) > 1e-3) || last.is_none_or(|p| p.distance(end) > 1e-3)
    {
        return Err(err(
            "the outline must start at the edge's start and end at its end".into(),
        ));
    }
    let mut holes = Vec::new();
    for (id, subpaths) in &paths {
        if id.starts_with("hole") {
            for h in subpaths {
                if h.len() < 3 {
                    return Err(err(format!("hole {id:?} needs at least 3 corners")));
                }
                holes.push(h.clone());
            }
        }
    }
    // SVG y is down; tiles are drawn with the feature upward (negative y): outward becomes positive y here.
    let flip = |p: &DVec2| DVec2::new(p.x, -p.y);
    let outline: Vec<DVec2> = outline.iter().map(flip).collect();
    if outline.iter().any(|p| p.y < -1e-6) {
        return Err(err(
            "the outline goes inside the piece (below the edge line): features must stand outward"
                .into(),
        ));
    }
    Ok(Tile {
        name: name.into(),
        width: end.x,
        outline,
        holes: holes.iter().map(|h| h.iter().map(flip).collect()).collect(),
    })
}

fn collect(group: &usvg::Group, out: &mut Vec<(String, Vec<Vec<DVec2>>)>) {
    for node in group.children() {
        match node {
            usvg::Node::Group(g) => collect(g, out),
            usvg::Node::Path(p) => out.push((p.id().to_string(), flatten(p.data()))),
            _ => {}
        }
    }
}

/// Subpaths of a path as polylines (curves sampled).
fn flatten(path: &usvg::tiny_skia_path::Path) -> Vec<Vec<DVec2>> {
    use usvg::tiny_skia_path::PathSegment;
    let mut out: Vec<Vec<DVec2>> = Vec::new();
    let mut cur: Vec<DVec2> = Vec::new();
    let v = |p: usvg::tiny_skia_path::Point| DVec2::new(p.x as f64, p.y as f64);
    for seg in path.segments() {
        match seg {
            PathSegment::MoveTo(p) => {
                if cur.len() > 1 {
                    out.push(std::mem::take(&mut cur));
                }
                cur = vec![v(p)];
            }
            PathSegment::LineTo(p) => cur.push(v(p)),
            PathSegment::QuadTo(c, p) => {
                let a = cur.last().copied().unwrap_or_default();
                for i in 1..=8 {
                    let t = i as f64 / 8.0;
                    cur.push(a * (1.0 - t) * (1.0 - t) + v(c) * 2.0 * t * (1.0 - t) + v(p) * t * t);
                }
            }
            PathSegment::CubicTo(c1, c2, p) => {
                let a = cur.last().copied().unwrap_or_default();
                for i in 1..=12 {
                    let t = i as f64 / 12.0;
                    let u = 1.0 - t;
                    cur.push(
                        a * u * u * u
                            + v(c1) * 3.0 * u * u * t
                            + v(c2) * 3.0 * u * t * t
                            + v(p) * t * t * t,
                    );
                }
            }
            PathSegment::Close => {
                if cur.len() > 1 && cur.first() == cur.last() {
                    cur.pop();
                }
            }
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Which side of a seam an edge is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The side whose boundary runs along the seam's vertex order: it carries `sequence`.
    Sequence,
    /// The other side: it carries `mate`.
    Mate,
}

/// How features are sized.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Cell length, mm (0 = the joint's own pitch).
    pub pitch: f64,
    /// Teeth are this much wider than the gaps they go into, slots this much shorter than the flange, mm.
    pub interference: f64,
    /// Slot width across the edge = this (material thickness + clearance), mm.
    pub slot_width: f64,
    /// Only every Nth cell carries its tile's feature (the others stay straight); 1 = all.
    pub every: usize,
}

/// Features placed on one side of a seam, in page (or island) coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Placed {
    /// The cut line from the edge's start to its end, replacing the straight edge (start and end included).
    pub line: Vec<DVec2>,
    /// Holes.
    pub holes: Vec<Vec<DVec2>>,
    /// Base lines of protruding tiles (scored: the features fold outward there).
    pub scores: Vec<[DVec2; 2]>,
    /// Each cell: its tile name and its centre's position along the 3D edge (mm from the seam's first vertex).
    pub cells: Vec<(String, f64)>,
    /// Each raised feature: its cell's index along the 3D edge and its polygon (base and raised part).
    pub features: Vec<(usize, Vec<DVec2>)>,
}

/// A polyline measured by arc length.
struct Run<'a> {
    points: &'a [DVec2],
    at: Vec<f64>,
}

impl<'a> Run<'a> {
    fn new(points: &'a [DVec2]) -> Self {
        let mut at = vec![0.0];
        for w in points.windows(2) {
            at.push(at[at.len() - 1] + w[0].distance(w[1]));
        }
        Run { points, at }
    }
    fn len(&self) -> f64 {
        self.at[self.at.len() - 1]
    }
    /// The point at arc length `t`.
    fn point(&self, t: f64) -> DVec2 {
        let i = self
            .at
            .partition_point(|&a| a <= t)
            .clamp(1, self.points.len() - 1);
        let (a, b) = (self.at[i - 1], self.at[i]);
        let f = if b > a {
            ((t - a) / (b - a)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.points[i - 1].lerp(self.points[i], f)
    }
    /// The run's own corners strictly between arc lengths `t0` and `t1`.
    fn corners_between(&self, t0: f64, t1: f64) -> impl Iterator<Item = DVec2> + '_ {
        self.at
            .iter()
            .zip(self.points)
            .filter(move |(a, _)| **a > t0 + 1e-9 && **a < t1 - 1e-9)
            .map(|(_, p)| *p)
    }
}

/// Places a joint's tiles along one side of a seam: the run of boundary edges `base` (boundary direction; the
/// piece on the left, features on the right). `None` when the run is shorter than one cell.
///
/// Straight stretches of a tile follow the run exactly (through its corners); a tile's raised parts are laid
/// rigidly on the chord of its cell, so a tile on a gently curved seam keeps its shape.
pub fn place(
    set: &TileSet,
    kind: &str,
    role: Role,
    base: &[DVec2],
    fit: &Fit,
    skip: &std::collections::BTreeSet<usize>,
) -> Option<Placed> {
    let spec = set.joints.get(kind)?;
    if base.len() < 2 {
        return None;
    }
    let run = Run::new(base);
    let len = run.len();
    let pitch = if fit.pitch > 0.0 {
        fit.pitch
    } else {
        spec.pitch
    };
    let n = (len / pitch).floor() as usize;
    if n == 0 || len <= 0.0 {
        return None;
    }
    let margin = (len - n as f64 * pitch) / 2.0;
    let mut placed = Placed {
        line: vec![base[0]],
        holes: Vec::new(),
        scores: Vec::new(),
        cells: Vec::new(),
        features: Vec::new(),
    };
    let mut last_t = 0.0;
    for k in 0..n {
        // Cell j along the 3D edge; this side walks the edge forward (Sequence) or backward (Mate).
        let (j, names) = match role {
            Role::Sequence => (k, &spec.sequence),
            Role::Mate => (n - 1 - k, &spec.mate),
        };
        let tile = set.tiles.get(&names[j % names.len()])?;
        let t0 = margin + k as f64 * pitch;
        if (fit.every > 1 && j % fit.every != 0) || skip.contains(&j) {
            continue;
        }
        let line_start = placed.line.len();
        let (c0, c1) = (run.point(t0), run.point(t0 + pitch));
        let d = (c1 - c0).normalize_or_zero();
        let right = DVec2::new(d.y, -d.x);
        let chord = |along: f64, out: f64| c0 + d * along + right * out;
        let sx = pitch / tile.width;
        let centre = tile.width / 2.0;
        let widen = (pitch + fit.interference) / pitch;
        let has_holes = !tile.holes.is_empty();
        let mut on_base = true;
        for v in &tile.outline {
            if v.y.abs() <= 1e-9 {
                // Along the run: through its corners, unless a raised part spans them.
                let t = t0 + v.x * sx;
                if on_base {
                    placed.line.extend(run.corners_between(last_t, t));
                }
                placed.line.push(run.point(t));
                last_t = t;
                on_base = true;
            } else {
                on_base = false;
                // Teeth and pins are widened above their base by the interference (flaps with slots are not).
                let x = if has_holes {
                    v.x
                } else {
                    centre + (v.x - centre) * widen
                };
                placed.line.push(chord(x * sx, v.y));
            }
        }
        for h in &tile.holes {
            let c = h.iter().copied().sum::<DVec2>() / h.len() as f64;
            let b = crate::geom::Aabb::of(h.iter().copied()).size();
            let (ax, ay) = (
                (b.x - fit.interference).max(0.5) / b.x.max(1e-9),
                fit.slot_width / b.y.max(1e-9),
            );
            placed.holes.push(
                h.iter()
                    .map(|v| chord((c.x + (v.x - c.x) * ax) * sx, c.y + (v.y - c.y) * ay))
                    .collect(),
            );
        }
        if tile.protrudes() {
            // The feature's polygon: its cut line, closed back along the run.
            let mut poly = placed.line[line_start.saturating_sub(1)..].to_vec();
            let back: Vec<DVec2> = run.corners_between(t0, t0 + pitch).collect();
            poly.extend(back.into_iter().rev());
            placed.features.push((j, poly));
            let mut line = vec![c0];
            line.extend(run.corners_between(t0, t0 + pitch));
            line.push(c1);
            placed.scores.extend(line.windows(2).map(|w| [w[0], w[1]]));
        }
        let s = t0 + pitch / 2.0;
        placed.cells.push((
            tile.name.clone(),
            if role == Role::Sequence { s } else { len - s },
        ));
    }
    placed.line.extend(run.corners_between(last_t, len));
    placed.line.push(base[base.len() - 1]);
    placed.line.dedup_by(|a, b| a.distance(*b) < 1e-9);
    Some(placed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit() -> Fit {
        Fit {
            pitch: 10.0,
            interference: 0.15,
            slot_width: 0.8,
            every: 1,
        }
    }

    #[test]
    fn builtin_tiles_parse_and_name_their_joints() {
        let set = TileSet::builtin().unwrap();
        assert_eq!(set.joints.keys().collect::<Vec<_>>(), ["pin", "sawtooth"]);
        let tooth = &set.tiles["tooth"];
        assert!((tooth.width - 10.0).abs() < 1e-9 && tooth.protrudes());
        assert_eq!(set.tiles["slot"].holes.len(), 1);
        assert!(!set.tiles["gap"].protrudes());
    }

    #[test]
    fn a_slot_flap_on_a_straight_edge_keeps_its_shape() {
        let set = TileSet::builtin().unwrap();
        let base = [DVec2::new(0.0, 0.0), DVec2::new(20.0, 0.0)];
        let p = place(&set, "pin", Role::Mate, &base, &fit(), &Default::default()).unwrap();
        // Two cells: j = 1 (space) then j = 0 (slot) walking backwards.
        assert_eq!(
            p.cells.iter().map(|c| c.0.as_str()).collect::<Vec<_>>(),
            ["space", "slot"]
        );
        let expect = [
            [0.0, 0.0],
            [10.0, 0.0],
            [11.2, -4.5],
            [18.8, -4.5],
            [20.0, 0.0],
        ];
        assert_eq!(p.line.len(), expect.len(), "{:?}", p.line);
        for (a, b) in p.line.iter().zip(expect) {
            assert!(
                (a.x - b[0]).abs() < 1e-5 && (a.y - b[1]).abs() < 1e-5,
                "{:?}",
                p.line
            );
        }
    }
}
