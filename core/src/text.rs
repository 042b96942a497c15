//! A single-stroke font for labels, so that every exporter and every machine can draw text without fonts.
//!
//! Labels become `draw` paths (polylines) in a pattern: a pen or a light laser pass follows each stroke once.
//! The font covers the digits `0`–`9`, the capitals `A`–`Z`, `-`, `.`, `/`, `#` and the space. Lowercase
//! letters are drawn as small capitals (the capital at 70 % height), so `X1a` stays distinct from `X1A`. Any
//! other character is drawn as a small box, so a label never silently loses a character.
//!
//! Geometry: `height_mm` is the capital height. Every character advances by [`ADVANCE`] × height; a glyph is
//! [`GLYPH_WIDTH`] × height wide and sits between the baseline and the capital height (no descenders), so
//! [`text_box`] bounds every stroke exactly. Coordinates are page millimetres with y down. The text's
//! baseline runs along `(cos angle, sin angle)` and its "up" along `(sin angle, −cos angle)`: with `angle = 0`
//! the text reads left to right, upright; a positive angle turns it clockwise as seen on the page.
//!
//! Placing labels: [`text_box`] gives a label's four corners; [`box_fits_piece`] (with [`box_inside_polygon`]
//! and [`box_outside_polygon`]) checks it lies in a piece clear of its holes; [`fit_height`] finds the largest
//! height that fits; [`along_edge`] puts a joint number along an edge, inside the piece, never upside down.

use std::ops::RangeInclusive;

use crate::pattern::Point2;

/// The width of a glyph, as a fraction of the capital height.
pub const GLYPH_WIDTH: f64 = 5.0 / 8.0;
/// The distance from one character's start to the next, as a fraction of the capital height.
pub const ADVANCE: f64 = 7.0 / 8.0;

/// Glyph design grid: capitals are 8 units tall and 5 wide, y up from the baseline.
const GRID_HEIGHT: f64 = 8.0;
const GRID_WIDTH: f64 = 5.0;
/// Scale of lowercase letters (drawn as small capitals).
const SMALL_CAPS: f64 = 0.7;

/// Where the origin of a label is, along its baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Align {
    /// The origin is the start of the baseline (left end, for upright text).
    #[default]
    Left,
    /// The origin is the middle of the baseline.
    Center,
    /// The origin is the end of the baseline.
    Right,
    /// The origin is the centre of the label's box (half way along and half way up): handy to centre a label
    /// on a point such as a face's centroid.
    Middle,
}

/// Each glyph: strokes separated by `|`, points `x,y` on the 5 × 8 grid, y up from the baseline.
const GLYPHS: &[(char, &str)] = &[
    ('0', "1,0 4,0 5,1 5,7 4,8 1,8 0,7 0,1 1,0|0,1 5,7"),
    ('1', "1,6 3,8 3,0|1,0 5,0"),
    ('2', "0,7 1,8 4,8 5,7 5,5 0,0 5,0"),
    ('3', "0,7 1,8 4,8 5,7 5,5 4,4 2,4|4,4 5,3 5,1 4,0 1,0 0,1"),
    ('4', "4,0 4,8 0,2 5,2"),
    ('5', "5,8 0,8 0,4 4,4 5,3 5,1 4,0 1,0 0,1"),
    ('6', "4,8 2,8 0,6 0,1 1,0 4,0 5,1 5,3 4,4 0,4"),
    ('7', "0,8 5,8 5,7 2,0"),
    (
        '8',
        "1,4 0,5 0,7 1,8 4,8 5,7 5,5 4,4 1,4 0,3 0,1 1,0 4,0 5,1 5,3 4,4",
    ),
    ('9', "5,4 1,4 0,5 0,7 1,8 4,8 5,7 5,2 3,0 1,0"),
    ('A', "0,0 0,6 2,8 3,8 5,6 5,0|0,3 5,3"),
    ('B', "0,0 0,8 4,8 5,7 5,5 4,4 0,4|4,4 5,3 5,1 4,0 0,0"),
    ('C', "5,7 4,8 1,8 0,7 0,1 1,0 4,0 5,1"),
    ('D', "0,0 0,8 3,8 5,6 5,2 3,0 0,0"),
    ('E', "5,8 0,8 0,0 5,0|0,4 3.5,4"),
    ('F', "5,8 0,8 0,0|0,4 3.5,4"),
    ('G', "5,7 4,8 1,8 0,7 0,1 1,0 4,0 5,1 5,4 3,4"),
    ('H', "0,0 0,8|5,0 5,8|0,4 5,4"),
    ('I', "1,8 4,8|2.5,8 2.5,0|1,0 4,0"),
    ('J', "2,8 5,8|5,8 5,1 4,0 1,0 0,1 0,2"),
    ('K', "0,0 0,8|5,8 0,3|1.5,4.5 5,0"),
    ('L', "0,8 0,0 5,0"),
    ('M', "0,0 0,8 2.5,4 5,8 5,0"),
    ('N', "0,0 0,8 5,0 5,8"),
    ('O', "2,0 3,0 5,2 5,6 3,8 2,8 0,6 0,2 2,0"),
    ('P', "0,0 0,8 4,8 5,7 5,5 4,4 0,4"),
    ('Q', "2,0 3,0 5,2 5,6 3,8 2,8 0,6 0,2 2,0|3,2 5,0"),
    ('R', "0,0 0,8 4,8 5,7 5,5 4,4 0,4|2,4 5,0"),
    ('S', "5,7 4,8 1,8 0,7 0,5 1,4 4,4 5,3 5,1 4,0 1,0 0,1"),
    ('T', "0,8 5,8|2.5,8 2.5,0"),
    ('U', "0,8 0,1 1,0 4,0 5,1 5,8"),
    ('V', "0,8 2.5,0 5,8"),
    ('W', "0,8 1,0 2.5,5 4,0 5,8"),
    ('X', "0,0 5,8|0,8 5,0"),
    ('Y', "0,8 2.5,4 5,8|2.5,4 2.5,0"),
    ('Z', "0,8 5,8 0,0 5,0"),
    ('-', "1,4 4,4"),
    ('.', "2.1,0 2.9,0 2.9,0.8 2.1,0.8 2.1,0"),
    ('/', "0,0 5,8"),
    ('#', "1.5,1 1.5,7|3.5,1 3.5,7|0,3 5,3|0,5 5,5"),
    (' ', ""),
];

/// What a character without a glyph is drawn as: a small box.
const MISSING: &str = "0.5,0 4.5,0 4.5,6 0.5,6 0.5,0";

/// The strokes of one glyph on the design grid, or `None` when the font has no such character.
fn glyph(c: char) -> Option<&'static str> {
    GLYPHS.iter().find(|(g, _)| *g == c).map(|(_, s)| *s)
}

/// Parses a glyph description into strokes on the design grid; malformed points are skipped.
fn parse_strokes(spec: &str) -> Vec<Vec<[f64; 2]>> {
    spec.split('|')
        .map(|stroke| {
            stroke
                .split_whitespace()
                .filter_map(|pt| {
                    let (x, y) = pt.split_once(',')?;
                    Some([x.parse().ok()?, y.parse().ok()?])
                })
                .collect::<Vec<[f64; 2]>>()
        })
        .filter(|s| s.len() >= 2)
        .collect()
}

/// The strokes of a character in text units (capital height 1, y up from the baseline, x from the character's
/// start).
fn char_strokes(c: char) -> Vec<Vec<[f64; 2]>> {
    let (spec, scale) = match glyph(c) {
        Some(spec) => (spec, 1.0),
        None if c.is_lowercase() => match c.to_uppercase().next().and_then(glyph) {
            Some(spec) if c.to_uppercase().count() == 1 => (spec, SMALL_CAPS),
            _ => (MISSING, 1.0),
        },
        None => (MISSING, 1.0),
    };
    let shift = GRID_WIDTH * (1.0 - scale) / 2.0;
    parse_strokes(spec)
        .into_iter()
        .map(|s| {
            s.into_iter()
                .map(|[x, y]| [(x * scale + shift) / GRID_HEIGHT, y * scale / GRID_HEIGHT])
                .collect()
        })
        .collect()
}

/// The width of a label in mm: from the left edge of its first glyph to the right edge of its last.
/// Zero for an empty text or a height that is not a positive number.
pub fn text_width(text: &str, height_mm: f64) -> f64 {
    if !valid_height(height_mm) {
        return 0.0;
    }
    let n = text.chars().count();
    if n == 0 {
        return 0.0;
    }
    ((n - 1) as f64 * ADVANCE + GLYPH_WIDTH) * height_mm
}

fn valid_height(h: f64) -> bool {
    h.is_finite() && h > 0.0
}

/// A placed label: maps text units (x along the baseline from the label's left end, y up, both in mm) to
/// page mm.
struct Frame {
    start: Point2,
    along: [f64; 2],
    up: [f64; 2],
}

impl Frame {
    fn new(text: &str, origin: Point2, height_mm: f64, angle_rad: f64, align: Align) -> Frame {
        let along = [angle_rad.cos(), angle_rad.sin()];
        let up = [angle_rad.sin(), -angle_rad.cos()];
        let w = text_width(text, height_mm);
        let (back, down) = match align {
            Align::Left => (0.0, 0.0),
            Align::Center => (w / 2.0, 0.0),
            Align::Right => (w, 0.0),
            Align::Middle => (w / 2.0, height_mm / 2.0),
        };
        let start = [
            origin[0] - back * along[0] - down * up[0],
            origin[1] - back * along[1] - down * up[1],
        ];
        Frame { start, along, up }
    }

    fn place(&self, x: f64, y: f64) -> Point2 {
        [
            self.start[0] + x * self.along[0] + y * self.up[0],
            self.start[1] + x * self.along[1] + y * self.up[1],
        ]
    }
}

/// The strokes of a label as polylines in page mm (y down), ready to become `draw` paths.
///
/// `height_mm` is the capital height, `angle_rad` the direction of the baseline (0 = reading left to right,
/// upright; positive turns clockwise on the page), `align` says where `origin` is on the baseline. Every point
/// lies inside [`text_box`] of the same arguments. A height that is not a positive number, or a non-finite
/// origin or angle, gives no strokes.
pub fn stroke_text(
    text: &str,
    origin: Point2,
    height_mm: f64,
    angle_rad: f64,
    align: Align,
) -> Vec<Vec<Point2>> {
    if !valid_height(height_mm) || !origin.iter().all(|c| c.is_finite()) || !angle_rad.is_finite() {
        return Vec::new();
    }
    let frame = Frame::new(text, origin, height_mm, angle_rad, align);
    let mut out = Vec::new();
    for (i, c) in text.chars().enumerate() {
        let x0 = i as f64 * ADVANCE;
        for stroke in char_strokes(c) {
            out.push(
                stroke
                    .into_iter()
                    .map(|[x, y]| frame.place((x0 + x) * height_mm, y * height_mm))
                    .collect(),
            );
        }
    }
    out
}

/// The box a label occupies on the page, as its four corners in page mm: baseline start, baseline end, top end,
/// top start (for upright text: bottom-left, bottom-right, top-right, top-left). Same arguments as
/// [`stroke_text`]; every stroke lies inside it. Use [`box_inside_polygon`] to check that a label fits in a
/// piece. A degenerate label (empty text, bad height) gives four copies of its start point.
pub fn text_box(
    text: &str,
    origin: Point2,
    height_mm: f64,
    angle_rad: f64,
    align: Align,
) -> [Point2; 4] {
    if !valid_height(height_mm) || !angle_rad.is_finite() {
        return [origin; 4];
    }
    let frame = Frame::new(text, origin, height_mm, angle_rad, align);
    let w = text_width(text, height_mm);
    let h = if w > 0.0 { height_mm } else { 0.0 };
    [
        frame.place(0.0, 0.0),
        frame.place(w, 0.0),
        frame.place(w, h),
        frame.place(0.0, h),
    ]
}

/// Whether a convex box (such as a [`text_box`]) lies inside a simple polygon (any winding): every corner is
/// inside (or on the border of) the polygon and no polygon edge crosses into the box. For a piece with holes,
/// use [`box_fits_piece`].
pub fn box_inside_polygon(corners: &[Point2; 4], polygon: &[Point2]) -> bool {
    if polygon.len() < 3 {
        return false;
    }
    if !corners.iter().all(|c| point_in_polygon(*c, polygon)) {
        return false;
    }
    // A polygon vertex strictly inside the box means the outline pokes into it (a notch).
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if strictly_inside_convex(a, corners) {
            return false;
        }
        for k in 0..4 {
            if segments_cross(a, b, corners[k], corners[(k + 1) % 4]) {
                return false;
            }
        }
    }
    true
}

/// Whether a convex box (such as a [`text_box`]) and a simple polygon (such as a hole) share no area: no corner
/// of the box is strictly inside the polygon, no vertex of the polygon strictly inside the box and no edges
/// cross. Touching along a border is fine.
pub fn box_outside_polygon(corners: &[Point2; 4], polygon: &[Point2]) -> bool {
    if polygon.len() < 3 {
        return true;
    }
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if strictly_inside_convex(a, corners) {
            return false;
        }
        for k in 0..4 {
            if segments_cross(a, b, corners[k], corners[(k + 1) % 4]) {
                return false;
            }
        }
    }
    // No crossings: the box is wholly inside, wholly outside, or around the polygon. A corner strictly inside
    // means inside; the centre inside (with all corners on the border) too.
    let centre = [
        corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
        corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
    ];
    let mut probes = corners.iter().chain(std::iter::once(&centre));
    !probes.any(|c| point_in_polygon(*c, polygon) && !on_border(*c, polygon))
}

/// Whether a box (such as a [`text_box`]) lies inside a piece: inside its outline and clear of all its holes.
pub fn box_fits_piece(corners: &[Point2; 4], outline: &[Point2], holes: &[Vec<Point2>]) -> bool {
    box_inside_polygon(corners, outline) && holes.iter().all(|h| box_outside_polygon(corners, h))
}

/// The largest capital height in `heights` (tried from its end down to its start in steps of 10 %) at which
/// the label placed as by [`stroke_text`] fits the piece (see [`box_fits_piece`]); `None` when even the
/// smallest does not fit, or the range is not of positive heights.
pub fn fit_height(
    text: &str,
    origin: Point2,
    angle_rad: f64,
    align: Align,
    outline: &[Point2],
    holes: &[Vec<Point2>],
    heights: RangeInclusive<f64>,
) -> Option<f64> {
    let (min, max) = (*heights.start(), *heights.end());
    if !valid_height(min) || !valid_height(max) || min > max || text.is_empty() {
        return None;
    }
    let mut h = max;
    loop {
        let h_try = h.max(min);
        if box_fits_piece(
            &text_box(text, origin, h_try, angle_rad, align),
            outline,
            holes,
        ) {
            return Some(h_try);
        }
        if h_try <= min {
            return None;
        }
        h *= 0.9;
    }
}

/// Where to put a label that runs along the edge `a`–`b` on the side of the point `inside` (say, the centroid
/// of the face the edge belongs to): returns the origin for [`Align::Center`] and the angle for
/// [`stroke_text`]. The text is centred on the edge's midpoint, reads along the edge and is never upside down
/// (its angle is within (−90°, 90°]); its box keeps `gap_mm` away from the edge's line, on the inside. A
/// degenerate edge gives the midpoint and angle 0.
pub fn along_edge(
    a: Point2,
    b: Point2,
    inside: Point2,
    height_mm: f64,
    gap_mm: f64,
) -> (Point2, f64) {
    let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    if !(len > 0.0 && len.is_finite()) {
        return (mid, 0.0);
    }
    let mut angle = dy.atan2(dx);
    if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    } else if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    }
    // The text's "up" in page coordinates, and the unit normal of the edge towards `inside`.
    let up = [angle.sin(), -angle.cos()];
    let mut normal = [-dy / len, dx / len];
    if (inside[0] - mid[0]) * normal[0] + (inside[1] - mid[1]) * normal[1] < 0.0 {
        normal = [-normal[0], -normal[1]];
    }
    let up_is_inward = up[0] * normal[0] + up[1] * normal[1] > 0.0;
    // The baseline lies `gap` inside when the text grows inward, else `gap + height` inside so its top does.
    let depth = if up_is_inward {
        gap_mm
    } else {
        gap_mm + height_mm.max(0.0)
    };
    (
        [mid[0] + depth * normal[0], mid[1] + depth * normal[1]],
        angle,
    )
}

fn on_border(p: Point2, polygon: &[Point2]) -> bool {
    let n = polygon.len();
    (0..n).any(|i| on_segment(p, polygon[i], polygon[(i + 1) % n]))
}

/// Whether two boxes (such as [`text_box`]es, or a box and a hole's bounding corners) overlap with positive
/// area.
pub fn boxes_overlap(a: &[Point2; 4], b: &[Point2; 4]) -> bool {
    // Separating axis theorem on the edge normals of both boxes.
    for quad in [a, b] {
        for k in 0..4 {
            let (p, q) = (quad[k], quad[(k + 1) % 4]);
            let axis = [q[1] - p[1], p[0] - q[0]];
            let proj = |c: &Point2| c[0] * axis[0] + c[1] * axis[1];
            let (amin, amax) = min_max(a.iter().map(proj));
            let (bmin, bmax) = min_max(b.iter().map(proj));
            let eps = 1e-9 * (axis[0].abs() + axis[1].abs()).max(1.0);
            if amax <= bmin + eps || bmax <= amin + eps {
                return false;
            }
        }
    }
    true
}

fn min_max(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    })
}

fn cross(o: Point2, a: Point2, b: Point2) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// A grid over a polygon that knows, for the cells no edge comes near, which are outside it: a quick "no" for
/// [`box_inside_polygon`] when a box corner falls in such a cell, so that searching many places for a label
/// (as the ribs do) tests the polygon's edges only for places near or inside it. Only a sure answer is given:
/// where an edge passes within a margin of a cell, or the point is inside, the full test decides.
pub struct OutsideMask {
    min: Point2,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Per cell (row by row): no edge within the margin and the cell's centre outside the polygon.
    outside: Vec<bool>,
}

impl OutsideMask {
    /// The mask of `polygon` in cells of about `cell` mm (at most 512 a side).
    pub fn new(polygon: &[Point2], cell: f64) -> OutsideMask {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in polygon {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if polygon.len() < 3
            || cell.is_nan()
            || cell <= 0.0
            || !lo.iter().chain(&hi).all(|v| v.is_finite())
        {
            return OutsideMask {
                min: [0.0; 2],
                cell: 1.0,
                nx: 0,
                ny: 0,
                outside: Vec::new(),
            };
        }
        let cell = cell.max((hi[0] - lo[0]).max(hi[1] - lo[1]) / 510.0);
        // One cell of room on every side.
        let min = [lo[0] - cell, lo[1] - cell];
        let nx = ((hi[0] - min[0]) / cell) as usize + 2;
        let ny = ((hi[1] - min[1]) / cell) as usize + 2;
        // Far more than the rounding of `point_in_polygon`'s and `on_segment`'s arithmetic.
        let scale = lo.iter().chain(&hi).fold(1.0f64, |m, v| m.max(v.abs()));
        let margin = 1e-6 * scale;
        let col = |x: f64| ((x - min[0]) / cell).floor().clamp(0.0, (nx - 1) as f64) as usize;
        let row = |y: f64| ((y - min[1]) / cell).floor().clamp(0.0, (ny - 1) as f64) as usize;
        let mut near = vec![false; nx * ny];
        let n = polygon.len();
        for i in 0..n {
            let (a, b) = (polygon[i], polygon[(i + 1) % n]);
            let (x0, x1) = (a[0].min(b[0]) - margin, a[0].max(b[0]) + margin);
            for c in col(x0)..=col(x1) {
                // The edge's stretch of y over this column (widened by the margin).
                let (cx0, cx1) = (
                    (min[0] + c as f64 * cell).max(x0),
                    (min[0] + (c + 1) as f64 * cell).min(x1),
                );
                let y_at = |x: f64| {
                    if (b[0] - a[0]).abs() < 1e-300 {
                        None
                    } else {
                        let t = ((x - a[0]) / (b[0] - a[0])).clamp(0.0, 1.0);
                        Some(a[1] + t * (b[1] - a[1]))
                    }
                };
                let (y0, y1) = match (y_at(cx0), y_at(cx1)) {
                    (Some(p), Some(q)) => (p.min(q), p.max(q)),
                    _ => (a[1].min(b[1]), a[1].max(b[1])),
                };
                for r in row(y0 - margin)..=row(y1 + margin) {
                    near[r * nx + c] = true;
                }
            }
        }
        let mut outside = vec![false; nx * ny];
        let mut xs = Vec::new();
        for r in 0..ny {
            // Where the row's middle line crosses the edges, by `point_in_polygon`'s own rule and arithmetic.
            let y = min[1] + (r as f64 + 0.5) * cell;
            xs.clear();
            for i in 0..n {
                let (a, b) = (polygon[i], polygon[(i + 1) % n]);
                if (a[1] > y) != (b[1] > y) {
                    xs.push(a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for c in 0..nx {
                if near[r * nx + c] {
                    continue;
                }
                let x = min[0] + (c as f64 + 0.5) * cell;
                let beyond = xs.len() - xs.partition_point(|&v| v <= x);
                outside[r * nx + c] = beyond % 2 == 0;
            }
        }
        OutsideMask {
            min,
            cell,
            nx,
            ny,
            outside,
        }
    }

    /// Whether `p` is surely outside the polygon (then `point_in_polygon` says so too); `false` when unsure.
    pub fn surely_outside(&self, p: Point2) -> bool {
        if self.nx == 0 || !p[0].is_finite() || !p[1].is_finite() {
            return false;
        }
        let (fx, fy) = (
            ((p[0] - self.min[0]) / self.cell).floor(),
            ((p[1] - self.min[1]) / self.cell).floor(),
        );
        if fx < 0.0 || fy < 0.0 || fx >= self.nx as f64 || fy >= self.ny as f64 {
            // Beyond the grid: a cell or more from the polygon's bounding box.
            return true;
        }
        self.outside[fy as usize * self.nx + fx as usize]
    }

    /// Whether some corner of a box is surely outside the polygon: then [`box_inside_polygon`] is false.
    pub fn box_surely_not_inside(&self, corners: &[Point2; 4]) -> bool {
        corners.iter().any(|c| self.surely_outside(*c))
    }
}

/// Even-odd point in polygon; points on the border count as inside.
fn point_in_polygon(p: Point2, polygon: &[Point2]) -> bool {
    let n = polygon.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if on_segment(p, a, b) {
            return true;
        }
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if x > p[0] {
                inside = !inside;
            }
        }
    }
    inside
}

fn on_segment(p: Point2, a: Point2, b: Point2) -> bool {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let tol = 1e-9 * len.max(1.0);
    cross(a, b, p).abs() <= tol * len.max(1e-12)
        && p[0] >= a[0].min(b[0]) - tol
        && p[0] <= a[0].max(b[0]) + tol
        && p[1] >= a[1].min(b[1]) - tol
        && p[1] <= a[1].max(b[1]) + tol
}

/// Whether `p` is strictly inside a convex quadrilateral (not on its border).
fn strictly_inside_convex(p: Point2, quad: &[Point2; 4]) -> bool {
    let signs: Vec<f64> = (0..4)
        .map(|k| cross(quad[k], quad[(k + 1) % 4], p))
        .collect();
    signs.iter().all(|s| *s > 1e-12) || signs.iter().all(|s| *s < -1e-12)
}

/// Whether two segments cross at a single point inside both (touching at an end or along a line is not a
/// crossing).
fn segments_cross(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_outside_mask_is_only_sure_where_a_point_is_outside() {
        // A spiky star with a notch; points on a fine grid over and around it, some on its edges and corners.
        let star: Vec<Point2> = (0..60)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 60.0;
                let r = if k % 2 == 0 { 40.0 } else { 17.3 };
                [r * a.cos() + 5.0, r * a.sin() - 2.0]
            })
            .collect();
        for cell in [0.5, 1.0, 3.7] {
            let mask = OutsideMask::new(&star, cell);
            let (mut sure, mut outside) = (0, 0);
            for i in -130..130 {
                for j in -130..130 {
                    let p = [i as f64 * 0.37, j as f64 * 0.37];
                    let inside = point_in_polygon(p, &star);
                    outside += usize::from(!inside);
                    if mask.surely_outside(p) {
                        assert!(
                            !inside,
                            "{p:?} is inside, the mask (cell {cell}) says outside"
                        );
                        sure += 1;
                    }
                }
            }
            for p in &star {
                assert!(!mask.surely_outside(*p), "corner {p:?}");
            }
            // It is of use: most of the outside is known without the edges (less with cells as coarse as the
            // star's spikes are wide).
            let tenths = if cell < 2.0 { 7 } else { 5 };
            assert!(
                sure * 10 > outside * tenths,
                "cell {cell}: {sure} of {outside}"
            );
        }
        // Boxes: a corner surely outside means the box does not fit.
        let mask = OutsideMask::new(&star, 1.0);
        for i in -40..40 {
            for j in -40..40 {
                let b = text_box("X1a", [i as f64, j as f64], 6.0, 0.0, Align::Middle);
                if mask.box_surely_not_inside(&b) {
                    assert!(!box_inside_polygon(&b, &star));
                }
            }
        }
        assert!(!OutsideMask::new(&[[0.0, 0.0], [1.0, 0.0]], 1.0).surely_outside([5.0, 5.0]));
    }

    #[test]
    fn every_glyph_parses_completely_within_its_grid() {
        for (c, spec) in GLYPHS.iter().copied().chain([('?', MISSING)]) {
            let points: usize = spec.split('|').map(|s| s.split_whitespace().count()).sum();
            let strokes = parse_strokes(spec);
            let parsed: usize = strokes.iter().map(Vec::len).sum();
            assert_eq!(points, parsed, "glyph {c:?} has a malformed point");
            for [x, y] in strokes.into_iter().flatten() {
                assert!(
                    (0.0..=GRID_WIDTH).contains(&x) && (0.0..=GRID_HEIGHT).contains(&y),
                    "glyph {c:?} leaves grid"
                );
            }
        }
    }

    #[test]
    fn every_supported_character_has_its_own_glyph() {
        let supported = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ-./#";
        for c in supported.chars() {
            let strokes = char_strokes(c);
            assert!(!strokes.is_empty(), "{c:?} has no strokes");
            assert_ne!(
                strokes,
                char_strokes('\u{2603}'),
                "{c:?} is drawn as the missing box"
            );
        }
        assert!(char_strokes(' ').is_empty());
    }

    #[test]
    fn lowercase_is_a_smaller_capital() {
        let small = char_strokes('a');
        let big = char_strokes('A');
        assert_eq!(small.len(), big.len());
        let top = small.iter().flatten().map(|p| p[1]).fold(0.0, f64::max);
        assert!((top - SMALL_CAPS).abs() < 1e-12);
    }

    #[test]
    fn a_notch_into_the_box_is_detected() {
        let corners = [[2.0, 2.0], [8.0, 2.0], [8.0, 4.0], [2.0, 4.0]];
        let square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        assert!(box_inside_polygon(&corners, &square));
        // A V-shaped notch from the top edge reaching down into the box, all box corners still inside.
        let notched = [
            [0.0, 0.0],
            [4.0, 0.0],
            [5.0, 3.0],
            [6.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [0.0, 10.0],
        ];
        assert!(!box_inside_polygon(&corners, &notched));
        let far = [[20.0, 2.0], [28.0, 2.0], [28.0, 4.0], [20.0, 4.0]];
        assert!(!box_inside_polygon(&far, &square));
    }

    #[test]
    fn a_box_over_a_hole_does_not_fit_the_piece() {
        let square = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let hole = vec![vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]]];
        let clear = [[1.0, 1.0], [9.0, 1.0], [9.0, 3.0], [1.0, 3.0]];
        let over = [[1.0, 3.0], [9.0, 3.0], [9.0, 5.0], [1.0, 5.0]];
        let around = [[3.0, 3.0], [7.0, 3.0], [7.0, 7.0], [3.0, 7.0]];
        let within = [[4.5, 4.5], [5.5, 4.5], [5.5, 5.5], [4.5, 5.5]];
        assert!(box_fits_piece(&clear, &square, &hole));
        assert!(!box_fits_piece(&over, &square, &hole));
        assert!(!box_fits_piece(&around, &square, &hole));
        assert!(!box_fits_piece(&within, &square, &hole));
        assert!(
            box_outside_polygon(&[[6.0, 4.0], [8.0, 4.0], [8.0, 6.0], [6.0, 6.0]], &hole[0]),
            "touching"
        );
    }

    #[test]
    fn fit_height_shrinks_a_label_until_it_fits() {
        let piece = [[0.0, 0.0], [20.0, 0.0], [20.0, 10.0], [0.0, 10.0]];
        let fit = |text: &str, heights| {
            fit_height(text, [10.0, 5.0], 0.0, Align::Middle, &piece, &[], heights)
        };
        // Width at height h is (3 × 7/8 + 5/8) h = 3.25 h ≤ 20, and h ≤ 10.
        let h = fit("AB12", 1.0..=8.0).unwrap();
        assert!(h <= 20.0 / 3.25 && h > 0.9 * 20.0 / 3.25, "{h}");
        assert_eq!(fit("AB12", 1.0..=3.0), Some(3.0));
        assert_eq!(fit("ABCDEFGHIJ", 4.0..=8.0), None);
    }

    #[test]
    fn edge_labels_read_along_the_edge_inside_and_never_upside_down() {
        // The bottom edge of a square (y down), walked right to left; the inside is above it (smaller y).
        let (a, b, inside) = ([10.0, 0.0], [0.0, 0.0], [5.0, -5.0]);
        let (origin, angle) = along_edge(a, b, inside, 2.0, 0.5);
        assert!(angle.abs() < 1e-12, "upright, not upside down: {angle}");
        assert_eq!(origin, [5.0, -0.5]);
        let corners = text_box("7", origin, 2.0, angle, Align::Center);
        assert!(
            corners
                .iter()
                .all(|c| c[1] <= -0.5 + 1e-12 && c[1] >= -2.5 - 1e-12),
            "{corners:?}"
        );
        // The top edge with the inside below: the baseline goes gap + height inside so the text's top keeps the gap.
        let (origin, angle) = along_edge([0.0, 0.0], [10.0, 0.0], [5.0, 5.0], 2.0, 0.5);
        assert!(angle.abs() < 1e-12);
        assert_eq!(origin, [5.0, 2.5]);
        // A vertical edge: the text turns by ±90°, its box stays on the inside.
        let (origin, angle) = along_edge([0.0, 0.0], [0.0, 10.0], [5.0, 5.0], 2.0, 0.5);
        assert!(
            (angle.abs() - std::f64::consts::FRAC_PI_2).abs() < 1e-12
                && angle > -std::f64::consts::FRAC_PI_2
        );
        let corners = text_box("12", origin, 2.0, angle, Align::Center);
        assert!(
            corners
                .iter()
                .all(|c| c[0] >= 0.5 - 1e-9 && c[0] <= 2.5 + 1e-9),
            "{corners:?}"
        );
    }

    #[test]
    fn overlapping_boxes_are_found_and_touching_ones_are_not() {
        let a = [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]];
        let b = [[3.0, 1.0], [6.0, 1.0], [6.0, 3.0], [3.0, 3.0]];
        let c = [[4.0, 0.0], [6.0, 0.0], [6.0, 2.0], [4.0, 2.0]];
        assert!(boxes_overlap(&a, &b));
        assert!(!boxes_overlap(&a, &c));
    }
}
