//! Packing pieces onto as few sheets as possible.
//!
//! Each piece is tried in four orientations (its minimum-area box laid along the sheet, and turned by 90°,
//! 180° and 270°) and placed at the first free spot, scanning from the top-left, of the first sheet where it
//! fits. Occupancy is a bitmap of cells; a piece covers every cell its true outline touches (conservative), and
//! placed pieces are grown by the spacing, so true shapes nest while never coming closer than `spacing`.

use crate::geom::{convex_hull, extent_at, fit_excess, min_area_angle, Aabb, Rigid};
use crate::shape::Shape;
use glam::DVec2;

/// Where pieces go.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutOptions {
    /// Sheet width and height, mm.
    pub sheet: DVec2,
    /// Free border on every sheet edge, mm.
    pub margin: f64,
    /// Smallest gap between pieces, mm.
    pub spacing: f64,
}

/// A piece's place: page and the motion from its own frame onto the page.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// The page (0-based).
    pub page: usize,
    /// The motion onto the page.
    pub motion: Rigid,
}

/// Why packing failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// A piece is larger than the usable sheet in every rotation.
    #[error("piece {piece} is {:.0} × {:.0} mm with its tabs, {excess:.1} mm too large for the usable sheet ({w:.1} × {h:.1} mm) in every rotation: scale the model down (--fit-size), use a larger sheet (--sheet), or add seams (--seam-angle)", size[0], size[1])]
    TooLarge {
        /// The piece.
        piece: String,
        /// Its extent in its best rotation, mm, the longer side first.
        size: [f64; 2],
        /// By how much, mm.
        excess: f64,
        /// Usable width, mm.
        w: f64,
        /// Usable height, mm.
        h: f64,
    },
}

/// A box's sides, the longer first.
fn longer_first(e: DVec2) -> [f64; 2] {
    [e.x.max(e.y), e.x.min(e.y)]
}

/// A bitmap of cells, row by row.
#[derive(Clone)]
struct Bitmap {
    w: usize,
    h: usize,
    words: usize,
    bits: Vec<u64>,
    /// Per row, the longest run of free cells (kept up to date by `stamp`).
    free_run: Vec<usize>,
}

impl Bitmap {
    fn new(w: usize, h: usize) -> Bitmap {
        let words = w.div_ceil(64).max(1);
        Bitmap {
            w,
            h,
            words,
            bits: vec![0; words * h],
            free_run: vec![w; h],
        }
    }
    fn set(&mut self, x: usize, y: usize) {
        if x < self.w && y < self.h {
            self.bits[y * self.words + x / 64] |= 1 << (x % 64);
        }
    }
    /// Whether `piece` placed with its cell (0, 0) at (`ox`, `oy`) hits anything set. On a hit, returns the
    /// smallest `ox` further right that could be free (the colliding runs of set cells no longer overlap), and
    /// moves the colliding row to `first_row` so the next test starts there.
    fn collides(
        &self,
        piece: &Bitmap,
        ox: usize,
        oy: usize,
        first_row: &mut usize,
    ) -> Option<usize> {
        let h = piece.h;
        let start = if *first_row < h { *first_row } else { 0 };
        let (word, shift) = (ox / 64, (ox % 64) as u32);
        for i in 0..h {
            let y = if start + i < h {
                start + i
            } else {
                start + i - h
            };
            let prow = &piece.bits[y * piece.words..(y + 1) * piece.words];
            let srow = &self.row(oy + y)[word.min(self.words)..];
            for (k, &pw) in prow.iter().enumerate() {
                if pw == 0 {
                    continue;
                }
                // 64 cells of the sheet row from column ox + 64 k (cells past the row's end are free).
                let lo = srow.get(k).map_or(0, |w| w >> shift);
                let hi = match (shift, srow.get(k + 1)) {
                    (0, _) | (_, None) => 0,
                    (s, Some(w)) => w << (64 - s),
                };
                let hit = (lo | hi) & pw;
                if hit != 0 {
                    *first_row = y;
                    let c = k * 64 + hit.trailing_zeros() as usize;
                    let s = piece.run_start(c, y);
                    let e = self.run_end(ox + c, oy + y);
                    return Some((e + 1).saturating_sub(s).max(ox + 1));
                }
            }
        }
        None
    }
    fn row(&self, y: usize) -> &[u64] {
        &self.bits[y * self.words..(y + 1) * self.words]
    }
    /// The first column at or after `x` in row `y` whose cell is set (`set`) or free (`!set`), or `w`.
    fn next(&self, x: usize, y: usize, set: bool) -> usize {
        if x >= self.w {
            return self.w;
        }
        let row = self.row(y);
        let flip = if set { 0 } else { !0 };
        let mut i = x / 64;
        let mut word = (row[i] ^ flip) & (!0u64 << (x % 64));
        while word == 0 {
            i += 1;
            if i == self.words {
                return self.w;
            }
            word = row[i] ^ flip;
        }
        (i * 64 + word.trailing_zeros() as usize).min(self.w)
    }
    /// The first column `c >= x` of row `y` with cells `c..c + len` all free, if any.
    fn free_from(&self, x: usize, y: usize, len: usize) -> Option<usize> {
        let mut start = self.next(x, y, false);
        while start + len <= self.w {
            let end = self.next(start, y, true);
            if end - start >= len {
                return Some(start);
            }
            start = self.next(end, y, false);
        }
        None
    }

    /// The last free column before `x` in row `y`, if any.
    fn prev_free(&self, x: usize, y: usize) -> Option<usize> {
        let j = x.checked_sub(1)?;
        let row = self.row(y);
        let mut i = j / 64;
        let keep = j % 64;
        let mask = if keep == 63 {
            !0
        } else {
            (1u64 << (keep + 1)) - 1
        };
        let mut word = !row[i] & mask;
        while word == 0 {
            i = i.checked_sub(1)?;
            word = !row[i];
        }
        Some(i * 64 + 63 - word.leading_zeros() as usize)
    }
    /// The first column of the run of set cells that holds `x` in row `y`.
    fn run_start(&self, x: usize, y: usize) -> usize {
        self.prev_free(x, y).map_or(0, |f| f + 1)
    }
    /// The last column of the run of set cells that holds `x` in row `y`.
    fn run_end(&self, x: usize, y: usize) -> usize {
        self.next(x, y, false).saturating_sub(1).max(x)
    }
    /// The runs of set cells of row `y`, as `[start, end)`.
    fn set_runs(&self, y: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let mut x = self.next(0, y, true);
        std::iter::from_fn(move || {
            if x >= self.w {
                return None;
            }
            let end = self.next(x, y, false);
            let run = (x, end);
            x = self.next(end, y, true);
            Some(run)
        })
    }
    /// The longest run of free cells in row `y`.
    fn longest_free(&self, y: usize) -> usize {
        let (mut best, mut at) = (0, 0);
        for (s, e) in self.set_runs(y) {
            best = best.max(s - at);
            at = e;
        }
        best.max(self.w - at)
    }
    /// The longest run of set cells in row `y`: it needs a free run at least as long.
    fn span(&self, y: usize) -> usize {
        self.set_runs(y).map(|(s, e)| e - s).max().unwrap_or(0)
    }
    /// Number of set cells.
    fn count(&self) -> usize {
        self.bits.iter().map(|w| w.count_ones() as usize).sum()
    }
    /// ORs `piece` in at (`ox`, `oy`), grown by `grow` cells in every direction.
    fn stamp(&mut self, piece: &Bitmap, ox: usize, oy: usize, grow: usize) {
        let mut grown = vec![0u64; self.words];
        let last = self.w.saturating_sub(1);
        for y in 0..piece.h {
            grown.iter_mut().for_each(|w| *w = 0);
            let mut any = false;
            for (s, e) in piece.set_runs(y) {
                any = true;
                let (x0, x1) = ((ox + s).saturating_sub(grow), (ox + e - 1 + grow).min(last));
                fill(&mut grown, x0, x1);
            }
            if !any {
                continue;
            }
            let (y0, y1) = (
                (oy + y).saturating_sub(grow),
                (oy + y + grow).min(self.h.saturating_sub(1)),
            );
            for yy in y0..=y1 {
                let row = &mut self.bits[yy * self.words..(yy + 1) * self.words];
                for (r, g) in row.iter_mut().zip(&grown) {
                    *r |= g;
                }
            }
        }
        let (y0, y1) = (oy.saturating_sub(grow), (oy + piece.h + grow).min(self.h));
        for yy in y0..y1 {
            self.free_run[yy] = self.longest_free(yy);
        }
    }
}

/// Sets bits `x0..=x1` of a row.
fn fill(row: &mut [u64], x0: usize, x1: usize) {
    if x0 > x1 {
        return;
    }
    let (i0, i1) = (x0 / 64, x1 / 64);
    let lo = !0u64 << (x0 % 64);
    let hi = if x1 % 64 == 63 {
        !0
    } else {
        (1u64 << (x1 % 64 + 1)) - 1
    };
    if i0 == i1 {
        row[i0] |= lo & hi;
        return;
    }
    row[i0] |= lo;
    row[i0 + 1..i1].iter_mut().for_each(|w| *w = !0);
    row[i1] |= hi;
}

/// The first and last cell index touched by the closed interval `[lo, hi]` of cell coordinates (a bound on a
/// cell border touches the cell before it too), clamped to `0..len`.
fn cell_span(lo: f64, hi: f64, len: usize) -> (usize, usize) {
    let first = if lo.fract() == 0.0 {
        lo - 1.0
    } else {
        lo.floor()
    };
    let last = (hi.floor().max(0.0) as usize).min(len.saturating_sub(1));
    ((first.max(0.0) as usize).min(last), last)
}

/// Sets every cell the segment from `a` to `c` (cell coordinates) touches: column by column, the cells between
/// the segment's lowest and highest point within the column.
fn mark_segment(bm: &mut Bitmap, a: DVec2, c: DVec2) {
    let (l, r) = if a.x <= c.x { (a, c) } else { (c, a) };
    let y_at = |x: f64| {
        if r.x == l.x {
            l.y
        } else {
            l.y + (r.y - l.y) * ((x - l.x) / (r.x - l.x))
        }
    };
    let (first_col, last_col) = cell_span(l.x, r.x, bm.w);
    for col in first_col..=last_col {
        // The part of the segment over this column (the column's closed strip [col, col + 1]).
        let (x0, x1) = (l.x.max(col as f64), r.x.min(col as f64 + 1.0));
        let (y0, y1) = if r.x == l.x {
            (l.y.min(r.y), l.y.max(r.y))
        } else {
            let (p, q) = (y_at(x0), y_at(x1));
            (p.min(q), p.max(q))
        };
        let (first_row, last_row) = cell_span(y0, y1, bm.h);
        for row in first_row..=last_row {
            bm.set(col, row);
        }
    }
}

/// The cells a polygon touches, with the polygon's box corner at cell (0, 0).
fn rasterize(poly: &[DVec2], cell: f64) -> Bitmap {
    let b = Aabb::of(poly.iter().copied());
    let size = b.size();
    let w = (size.x / cell).floor() as usize + 1;
    let h = (size.y / cell).floor() as usize + 1;
    let mut bm = Bitmap::new(w, h);
    let to = |p: DVec2| (p - b.min) / cell;
    // Boundary: every cell a segment touches (a point on a cell border touches the cells on both sides).
    let n = poly.len();
    for i in 0..n {
        let (a, c) = (to(poly[i]), to(poly[(i + 1) % n]));
        mark_segment(&mut bm, a, c);
    }
    // Interior: cells whose centre is inside (scanlines over the edges spanning each row).
    let pts: Vec<DVec2> = poly.iter().map(|p| to(*p)).collect();
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); h];
    for i in 0..n {
        let (a, c) = (pts[i], pts[(i + 1) % n]);
        let (lo, hi) = (a.y.min(c.y), a.y.max(c.y));
        let first = (lo - 0.5).ceil().max(0.0) as usize;
        let last = ((hi - 0.5).floor().max(-1.0) + 1.0) as usize;
        for row in rows.iter_mut().take(last.min(h)).skip(first) {
            row.push(i);
        }
    }
    let mut xs: Vec<f64> = Vec::new();
    for (y, edges) in rows.iter().enumerate() {
        let yc = y as f64 + 0.5;
        xs.clear();
        for &i in edges {
            let (a, c) = (pts[i], pts[(i + 1) % n]);
            if (a.y > yc) != (c.y > yc) {
                xs.push(a.x + (yc - a.y) / (c.y - a.y) * (c.x - a.x));
            }
        }
        xs.sort_unstable_by(f64::total_cmp);
        for pair in xs.chunks(2) {
            if let [x0, x1] = pair {
                let from = (x0 - 0.5).ceil().max(0.0) as usize;
                let to = (((x1 - 0.5).floor().max(-1.0) + 1.0) as usize).min(w);
                if from < to {
                    let words = bm.words;
                    fill(&mut bm.bits[y * words..(y + 1) * words], from, to - 1);
                }
            }
        }
    }
    bm
}

/// One orientation of a piece ready for packing.
struct Oriented {
    rot: Rigid,
    min: DVec2,
    size: DVec2,
    mask: Bitmap,
    cells: usize,
    /// A few rows of the mask with their longest runs: a sheet row with a shorter free run cannot take them.
    probes: Vec<(usize, usize)>,
    /// The mask's longest run of set cells: its row, first column and length. A place where that run does not
    /// land on free cells is skipped without testing the rest of the mask.
    widest: (usize, usize, usize),
}

/// Packs shapes onto sheets in the given order; returns each shape's placement and the number of pages.
pub fn pack(
    shapes: &[Shape],
    order: &[usize],
    options: &LayoutOptions,
) -> Result<(Vec<Placement>, usize), LayoutError> {
    let usable = options.sheet - DVec2::splat(2.0 * options.margin);
    let cell = (options.sheet.max_element() / 400.0).max(0.25);
    // One cell more than the usable size holds: a piece as large as the usable area still fits in cells.
    let (gw, gh) = (
        (usable.x / cell).floor() as usize + 1,
        (usable.y / cell).floor() as usize + 1,
    );
    let grow = (options.spacing / cell).ceil() as usize;
    let mut sheets: Vec<Bitmap> = Vec::new();
    let mut placements = vec![
        Placement {
            page: 0,
            motion: Rigid::IDENTITY
        };
        shapes.len()
    ];
    for &i in order {
        let shape = &shapes[i];
        let orientations = orientations(&shape.outline, usable, cell);
        if orientations.is_empty() {
            let hull = convex_hull(&shape.outline);
            let (excess, angle) = fit_excess(&hull, usable.x, usable.y);
            return Err(LayoutError::TooLarge {
                piece: shape.id.clone(),
                size: longer_first(extent_at(&hull, angle)),
                excess,
                w: usable.x,
                h: usable.y,
            });
        }
        let mut placed = None;
        for (page, sheet) in sheets.iter().enumerate() {
            if let Some(spot) = best_spot(sheet, &orientations, cell, usable) {
                placed = Some((page, spot));
                break;
            }
        }
        let (page, (o, ox, oy)) = match placed {
            Some(p) => p,
            None => {
                sheets.push(Bitmap::new(gw, gh));
                let page = sheets.len() - 1;
                match best_spot(&sheets[page], &orientations, cell, usable) {
                    Some(spot) => (page, spot),
                    None => {
                        let hull = convex_hull(&shape.outline);
                        let (excess, angle) = fit_excess(&hull, usable.x, usable.y);
                        return Err(LayoutError::TooLarge {
                            piece: shape.id.clone(),
                            size: longer_first(extent_at(&hull, angle)),
                            excess: excess.max(0.0),
                            w: usable.x,
                            h: usable.y,
                        });
                    }
                }
            }
        };
        let or = &orientations[o];
        sheets[page].stamp(&or.mask, ox, oy, grow);
        let target = DVec2::new(
            options.margin + ox as f64 * cell,
            options.margin + oy as f64 * cell,
        );
        let motion = Rigid {
            rot: or.rot.rot,
            shift: target - or.min,
        };
        placements[i] = Placement { page, motion };
    }
    Ok((placements, sheets.len().max(1)))
}

/// The first free spot for each orientation; the one whose bottom is highest (then leftmost) wins.
fn best_spot(
    sheet: &Bitmap,
    orientations: &[Oriented],
    cell: f64,
    usable: DVec2,
) -> Option<(usize, usize, usize)> {
    let free = sheet.w * sheet.h - sheet.count();
    let mut best: Option<(usize, usize, usize, usize)> = None; // (bottom, x, orientation, y)
    for (k, o) in orientations.iter().enumerate() {
        // The piece's true extent must stay inside the usable area.
        let room = (usable - o.size) / cell + DVec2::splat(1e-9);
        if room.x < 0.0 || room.y < 0.0 || o.cells > free {
            continue;
        }
        let (max_x, max_y) = (room.x.floor() as usize, room.y.floor() as usize);
        let limit = best.map_or(max_y, |b| b.0.saturating_sub(o.mask.h).min(max_y));
        let mut first_row = 0;
        'rows: for oy in 0..=limit {
            if o.probes
                .iter()
                .any(|&(y, span)| sheet.free_run[oy + y] < span)
            {
                continue;
            }
            let (wy, wx, wlen) = o.widest;
            let mut ox = 0;
            // Each time, the first place from here where the mask's longest run lands on free cells.
            while let Some(x) = sheet.free_from(ox + wx, oy + wy, wlen) {
                ox = x - wx;
                if ox > max_x {
                    break;
                }
                match sheet.collides(&o.mask, ox, oy, &mut first_row) {
                    Some(next) => ox = next,
                    None => {
                        let cand = (oy + o.mask.h, ox, k, oy);
                        if best.is_none_or(|b| (cand.0, cand.1) < (b.0, b.1)) {
                            best = Some(cand);
                        }
                        break 'rows;
                    }
                }
            }
        }
    }
    best.map(|b| (b.2, b.1, b.3))
}

/// The orientations of an outline that fit the usable sheet.
fn orientations(outline: &[DVec2], usable: DVec2, cell: f64) -> Vec<Oriented> {
    let hull = convex_hull(outline);
    let base = min_area_angle(&hull);
    let mut angles: Vec<f64> = (0..4)
        .map(|k| base + k as f64 * std::f64::consts::FRAC_PI_2)
        .collect();
    let fits = |a: f64| {
        let e = extent_at(&hull, a);
        e.x <= usable.x && e.y <= usable.y
    };
    if !angles.iter().any(|&a| fits(a)) {
        // Only some skew angle fits: use it.
        let (excess, fit_angle) = fit_excess(&hull, usable.x, usable.y);
        if excess <= 0.0 {
            angles.push(fit_angle);
            angles.push(fit_angle + std::f64::consts::FRAC_PI_2);
        }
    }
    let mut out = Vec::new();
    for a in angles {
        let rot = Rigid::rotation(a);
        let pts: Vec<DVec2> = outline.iter().map(|p| rot.apply(*p)).collect();
        let b = Aabb::of(pts.iter().copied());
        let size = b.size();
        if size.x > usable.x + 1e-9 || size.y > usable.y + 1e-9 {
            continue;
        }
        let mask = rasterize(&pts, cell);
        let cells = mask.count();
        let spans: Vec<usize> = (0..mask.h).map(|y| mask.span(y)).collect();
        let widest = (0..mask.h)
            .max_by_key(|&y| (spans[y], std::cmp::Reverse(y)))
            .unwrap_or(0);
        let last = mask.h - 1;
        let mut probes = vec![(widest, spans[widest]), (0, spans[0]), (last, spans[last])];
        probes.dedup();
        let run = mask
            .set_runs(widest)
            .find(|(s, e)| e - s == spans[widest])
            .map_or(0, |(s, _)| s);
        out.push(Oriented {
            rot,
            min: b.min,
            size,
            mask,
            cells,
            probes,
            widest: (widest, run, spans[widest]),
        });
    }
    out.retain(|o| o.size.x <= usable.x && o.size.y <= usable.y);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(id: &str, s: f64) -> Shape {
        Shape {
            id: id.into(),
            outline: vec![
                DVec2::new(0.0, 0.0),
                DVec2::new(s, 0.0),
                DVec2::new(s, s),
                DVec2::new(0.0, s),
            ],
            holes: vec![],
            slits: vec![],
            scores: vec![],
            draws: vec![],
            faces: vec![],
            edges: vec![],
            neighbours: vec![],
            tabs: vec![],
            edge_labels: vec![],
        }
    }

    #[test]
    fn every_cell_the_outline_passes_through_is_covered() {
        // A sliver and a star with edges at awkward angles, cutting cell corners; 0.7 mm cells.
        let star: Vec<DVec2> = (0..14)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 14.0 + 0.1;
                let r = if i % 2 == 0 { 9.3 } else { 3.1 };
                DVec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let sliver = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(13.37, 2.1),
            DVec2::new(0.2, 0.45),
        ];
        let cell = 0.7;
        for poly in [star, sliver] {
            let bm = rasterize(&poly, cell);
            let b = Aabb::of(poly.iter().copied());
            let n = poly.len();
            for i in 0..n {
                let (p, q) = (poly[i], poly[(i + 1) % n]);
                for s in 0..=2000 {
                    let c = (p + (q - p) * (s as f64 / 2000.0) - b.min) / cell;
                    let (x, y) = (c.x.floor() as usize, c.y.floor() as usize);
                    let set = bm.bits[y * bm.words + x / 64] >> (x % 64) & 1 == 1;
                    assert!(set, "cell ({x}, {y}) on edge {i} is not covered");
                }
            }
        }
    }

    #[test]
    fn four_squares_share_one_sheet_and_keep_the_spacing() {
        let shapes: Vec<Shape> = (0..4).map(|i| square(&i.to_string(), 90.0)).collect();
        let opts = LayoutOptions {
            sheet: DVec2::new(200.0, 200.0),
            margin: 5.0,
            spacing: 2.0,
        };
        let (places, pages) = pack(&shapes, &[0, 1, 2, 3], &opts).unwrap();
        assert_eq!(pages, 1);
        let boxes: Vec<Aabb> = shapes
            .iter()
            .zip(&places)
            .map(|(s, p)| Aabb::of(s.outline.iter().map(|q| p.motion.apply(*q))))
            .collect();
        for b in &boxes {
            assert!(
                b.min.x >= 5.0 - 1e-9
                    && b.min.y >= 5.0 - 1e-9
                    && b.max.x <= 195.0 + 1e-9
                    && b.max.y <= 195.0 + 1e-9,
                "{b:?}"
            );
        }
        for i in 0..4 {
            for j in i + 1..4 {
                let (a, b) = (boxes[i], boxes[j]);
                let gap = (b.min.x - a.max.x)
                    .max(a.min.x - b.max.x)
                    .max(b.min.y - a.max.y)
                    .max(a.min.y - b.max.y);
                assert!(gap >= 2.0 - 1e-9, "pieces {i} and {j} are {gap} mm apart");
            }
        }
    }

    #[test]
    fn a_fifth_square_opens_a_second_sheet_and_a_huge_one_is_an_error() {
        let shapes: Vec<Shape> = (0..5).map(|i| square(&i.to_string(), 90.0)).collect();
        let opts = LayoutOptions {
            sheet: DVec2::new(200.0, 200.0),
            margin: 5.0,
            spacing: 2.0,
        };
        let (places, pages) = pack(&shapes, &[0, 1, 2, 3, 4], &opts).unwrap();
        assert_eq!(pages, 2);
        assert_eq!(places[4].page, 1);
        let err = pack(&[square("Z", 300.0)], &[0], &opts).unwrap_err();
        assert!(err.to_string().contains("piece Z"), "{err}");
    }
}
