//! Glue tabs: a tapered tab on each side of every seam, folding outward, shortened or dropped where it would
//! overlap anything of its own piece.

use crate::geom::{convex_overlap, shrunk, signed_area2, Aabb};
use glam::DVec2;
use std::collections::HashMap;

/// The side angle of a tab against its base line, from the base (45° keeps neighbouring tabs apart at corners).
pub const TAPER_DEG: f64 = 45.0;

/// Tabs never go below this height; a tab that does not fit at this height is dropped.
pub const MIN_TAB_MM: f64 = 1.5;

/// A tab's corners: base start, top start, top end, base end (the base runs from `p` to `q` along the island's
/// boundary, the tab stands on its right side, outside the island).
pub fn tab_polygon(p: DVec2, q: DVec2, height: f64) -> Option<[DVec2; 4]> {
    let len = p.distance(q);
    let d = (q - p) / len;
    let right = DVec2::new(d.y, -d.x);
    let inset = height / TAPER_DEG.to_radians().tan();
    if !(len.is_finite() && len > 0.0) || len - 2.0 * inset < 0.2 * len {
        return None;
    }
    Some([
        p,
        p + d * inset + right * height,
        q - d * inset + right * height,
        q,
    ])
}

/// The largest height up to `wanted` that leaves the top of a tab on a base of `len` mm at least a fifth of it.
pub fn fitting_height(len: f64, wanted: f64) -> f64 {
    wanted.min(0.4 * len * TAPER_DEG.to_radians().tan())
}

/// A spatial index of convex polygons (shrunk for overlap tests) that tabs must not overlap.
pub struct Obstacles {
    cell: f64,
    polys: Vec<Vec<DVec2>>,
    grid: HashMap<(i64, i64), Vec<u32>>,
}

impl Obstacles {
    /// An empty index with the given cell size (mm).
    pub fn new(cell: f64) -> Self {
        Obstacles {
            cell: cell.max(1e-3),
            polys: Vec::new(),
            grid: HashMap::new(),
        }
    }

    fn cells(&self, b: &Aabb) -> impl Iterator<Item = (i64, i64)> {
        let c = self.cell;
        let (x0, x1) = ((b.min.x / c).floor() as i64, (b.max.x / c).floor() as i64);
        let (y0, y1) = ((b.min.y / c).floor() as i64, (b.max.y / c).floor() as i64);
        (x0..=x1).flat_map(move |x| (y0..=y1).map(move |y| (x, y)))
    }

    /// Adds a convex polygon (any winding).
    pub fn add(&mut self, poly: &[DVec2]) {
        let mut p = shrunk(poly);
        if signed_area2(&p) < 0.0 {
            p.reverse();
        }
        let id = self.polys.len() as u32;
        let cells: Vec<_> = self.cells(&Aabb::of(p.iter().copied())).collect();
        for c in cells {
            self.grid.entry(c).or_default().push(id);
        }
        self.polys.push(p);
    }

    /// Whether a convex polygon overlaps any polygon in the index.
    pub fn hits(&self, poly: &[DVec2]) -> bool {
        let mut p = shrunk(poly);
        if signed_area2(&p) < 0.0 {
            p.reverse();
        }
        let mut seen = Vec::new();
        for c in self.cells(&Aabb::of(p.iter().copied())) {
            for &id in self.grid.get(&c).into_iter().flatten() {
                if !seen.contains(&id) {
                    seen.push(id);
                    if convex_overlap(&p, &self.polys[id as usize]) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Outcome of fitting one tab.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TabFit {
    /// Placed at the wanted height (or the highest its base allows).
    Full([DVec2; 4]),
    /// Placed lower, to overlap nothing.
    Shortened([DVec2; 4]),
    /// No room.
    Dropped,
}

/// Fits a tab on base `p → q`: the wanted height, else lower heights, else none. A placed tab is added to the
/// obstacles so later tabs avoid it.
pub fn fit_tab(p: DVec2, q: DVec2, wanted: f64, obstacles: &mut Obstacles) -> TabFit {
    let first = fitting_height(p.distance(q), wanted);
    let mut h = first;
    while h >= MIN_TAB_MM {
        if let Some(poly) = tab_polygon(p, q, h) {
            if !obstacles.hits(&poly) {
                obstacles.add(&poly);
                return if h == first {
                    TabFit::Full(poly)
                } else {
                    TabFit::Shortened(poly)
                };
            }
        }
        h *= 0.6;
    }
    TabFit::Dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tab_stands_on_the_right_of_its_base_with_tapered_ends() {
        let t = tab_polygon(DVec2::new(0.0, 0.0), DVec2::new(20.0, 0.0), 6.0).unwrap();
        assert!((t[1] - DVec2::new(6.0, -6.0)).length() < 1e-12);
        assert!((t[2] - DVec2::new(14.0, -6.0)).length() < 1e-12);
        assert!(tab_polygon(DVec2::new(0.0, 0.0), DVec2::new(10.0, 0.0), 6.0).is_none());
        assert!((fitting_height(10.0, 6.0) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn a_tab_over_an_obstacle_is_shortened_then_dropped() {
        let mut obs = Obstacles::new(5.0);
        // A square 3 mm below the base line (on the tab's side).
        obs.add(&[
            DVec2::new(5.0, -5.0),
            DVec2::new(15.0, -5.0),
            DVec2::new(15.0, -4.0),
            DVec2::new(5.0, -4.0),
        ]);
        match fit_tab(DVec2::new(0.0, 0.0), DVec2::new(20.0, 0.0), 6.0, &mut obs) {
            TabFit::Shortened(t) => assert!(t[1].y > -4.0 && t[1].y < -1.5, "{t:?}"),
            other => panic!("{other:?}"),
        }
        let mut wall = Obstacles::new(5.0);
        wall.add(&[
            DVec2::new(-5.0, -1.0),
            DVec2::new(25.0, -1.0),
            DVec2::new(25.0, -0.5),
            DVec2::new(-5.0, -0.5),
        ]);
        assert_eq!(
            fit_tab(DVec2::new(0.0, 0.0), DVec2::new(20.0, 0.0), 6.0, &mut wall),
            TabFit::Dropped
        );
    }
}
