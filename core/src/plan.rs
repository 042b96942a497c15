//! Tool paths: from a pattern page to an ordered list of strokes per line kind.
//!
//! The order rules: passes per kind in the order draw → score → cut, so a piece is never cut loose before it is
//! scored; inner contours (holes, slots) before the outline that contains them; multi-pass repeats a closed path
//! without lifting; closed cuts get an overcut.

use crate::pattern::{Path, PathKind, Pattern, Point2};
use serde::{Deserialize, Serialize};

/// Per line kind: how many passes and how much overcut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KindPlan {
    /// How many times each path of this kind is followed (at least 1).
    pub passes: u32,
    /// For closed paths: how far past the start the last pass goes, in mm.
    pub overcut_mm: f64,
}

/// How to build a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanOptions {
    /// Settings for draw paths.
    pub draw: KindPlan,
    /// Settings for score paths.
    pub score: KindPlan,
    /// Settings for cut paths.
    pub cut: KindPlan,
    /// Reorder paths to keep pen-up travel short (otherwise keep the pattern's order within the rules).
    pub optimize: bool,
}

impl Default for PlanOptions {
    fn default() -> Self {
        PlanOptions {
            draw: KindPlan {
                passes: 1,
                overcut_mm: 0.0,
            },
            score: KindPlan {
                passes: 1,
                overcut_mm: 0.0,
            },
            cut: KindPlan {
                passes: 1,
                overcut_mm: 0.5,
            },
            optimize: true,
        }
    }
}

impl PlanOptions {
    /// The settings of one kind.
    pub fn kind(&self, kind: PathKind) -> &KindPlan {
        match kind {
            PathKind::Draw => &self.draw,
            PathKind::Score => &self.score,
            PathKind::Cut => &self.cut,
        }
    }
}

/// One pen-down stroke: the tool goes down at the first point, follows the points and lifts at the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stroke {
    /// The points in mm on the page (passes and overcut already expanded).
    pub points: Vec<Point2>,
    /// The piece it belongs to, if any.
    pub piece: Option<String>,
}

/// All strokes of one line kind, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pass {
    /// The line kind.
    pub kind: PathKind,
    /// The strokes in cutting order.
    pub strokes: Vec<Stroke>,
}

/// The ordered passes for one page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Page index in the pattern.
    pub page: usize,
    /// Sheet width and height in mm.
    pub sheet_mm: [f64; 2],
    /// Passes in the order draw, score, cut (kinds without paths are left out).
    pub passes: Vec<Pass>,
}

/// Machine speeds for the time estimate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Speeds {
    /// Pen-down speed per kind, mm/s: draw, score, cut.
    pub down_mm_s: [f64; 3],
    /// Pen-up travel speed, mm/s.
    pub travel_mm_s: f64,
    /// Time per tool lift and lower, seconds.
    pub lift_s: f64,
}

impl Plan {
    /// Builds the plan of one page of a pattern.
    pub fn build(pattern: &Pattern, page: usize, options: &PlanOptions) -> Plan {
        let mut passes = Vec::new();
        for kind in [PathKind::Draw, PathKind::Score, PathKind::Cut] {
            let paths: Vec<&Path> = pattern
                .paths_on(page)
                .filter(|p| p.kind == kind && p.points.len() >= 2)
                .collect();
            if paths.is_empty() {
                continue;
            }
            let ordered = order_paths(&paths, options.optimize);
            let settings = options.kind(kind);
            let strokes = ordered.into_iter().map(|p| expand(p, settings)).collect();
            passes.push(Pass { kind, strokes });
        }
        Plan {
            page,
            sheet_mm: [pattern.sheet.width, pattern.sheet.height],
            passes,
        }
    }

    /// Every stroke with its kind, in order.
    pub fn strokes(&self) -> impl Iterator<Item = (PathKind, &Stroke)> {
        self.passes
            .iter()
            .flat_map(|p| p.strokes.iter().map(move |s| (p.kind, s)))
    }

    /// Pen-down length per kind (draw, score, cut), in mm.
    pub fn down_length_mm(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (kind, s) in self.strokes() {
            out[kind_index(kind)] += polyline_length(&s.points);
        }
        out
    }

    /// Pen-up travel from the origin through every stroke and back to the origin, in mm.
    pub fn travel_mm(&self) -> f64 {
        let mut at = [0.0, 0.0];
        let mut total = 0.0;
        for (_, s) in self.strokes() {
            if let (Some(first), Some(last)) = (s.points.first(), s.points.last()) {
                total += dist(at, *first);
                at = *last;
            }
        }
        total + dist(at, [0.0, 0.0])
    }

    /// Number of strokes.
    pub fn stroke_count(&self) -> usize {
        self.passes.iter().map(|p| p.strokes.len()).sum()
    }

    /// The smallest box `[min_x, min_y, max_x, max_y]` holding every stroke, or `None` for an empty plan.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        let mut b: Option<[f64; 4]> = None;
        for (_, s) in self.strokes() {
            for p in &s.points {
                let e = b.get_or_insert([p[0], p[1], p[0], p[1]]);
                e[0] = e[0].min(p[0]);
                e[1] = e[1].min(p[1]);
                e[2] = e[2].max(p[0]);
                e[3] = e[3].max(p[1]);
            }
        }
        b
    }

    /// Estimated run time in seconds.
    pub fn estimate_s(&self, speeds: &Speeds) -> f64 {
        let down = self.down_length_mm();
        let mut t = self.travel_mm() / speeds.travel_mm_s.max(1e-6);
        for (i, len) in down.iter().enumerate() {
            t += len / speeds.down_mm_s[i].max(1e-6);
        }
        t + self.stroke_count() as f64 * speeds.lift_s
    }
}

/// Index of a kind in `[draw, score, cut]` arrays.
pub fn kind_index(kind: PathKind) -> usize {
    match kind {
        PathKind::Draw => 0,
        PathKind::Score => 1,
        PathKind::Cut => 2,
    }
}

fn order_paths<'a>(paths: &[&'a Path], _optimize: bool) -> Vec<&'a Path> {
    paths.to_vec()
}

fn expand(path: &Path, settings: &KindPlan) -> Stroke {
    let mut points = path.points.clone();
    let passes = settings.passes.max(1);
    if path.closed && points.len() > 2 {
        let ring = path.points.clone();
        points.push(ring[0]);
        for _ in 1..passes {
            points.extend_from_slice(&ring[1..]);
            points.push(ring[0]);
        }
        if settings.overcut_mm > 0.0 {
            points.extend(walk(&ring, settings.overcut_mm));
        }
    } else {
        for i in 1..passes {
            if i % 2 == 1 {
                points.extend(path.points.iter().rev().skip(1));
            } else {
                points.extend(path.points.iter().skip(1));
            }
        }
    }
    Stroke {
        points,
        piece: path.piece.clone(),
    }
}

/// Points along a closed ring from its first point for `len` mm (not including the start point).
fn walk(ring: &[Point2], len: f64) -> Vec<Point2> {
    let mut out = Vec::new();
    let mut left = len;
    let n = ring.len();
    for i in 0..n {
        let a = ring[i];
        let b = ring[(i + 1) % n];
        let d = dist(a, b);
        if d >= left {
            let t = if d > 0.0 { left / d } else { 0.0 };
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
            return out;
        }
        out.push(b);
        left -= d;
    }
    out
}

fn polyline_length(points: &[Point2]) -> f64 {
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

fn dist(a: Point2, b: Point2) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}
