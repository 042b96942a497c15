//! Making a rib part's contours simple polygons with room to spare, so that moving them onto a page (a rigid
//! motion) and rounding to the pattern's 0.1 µm cannot make them cross or touch.
//!
//! The polygon booleans give contours that are simple on their own integer grid but can hold features far below
//! anything cuttable: a spike of a few µm where a split line passes a hole's tangent point, the tip of a cusp
//! where two boundaries meet tangentially (a sweep's edge along a hole's arc, a slot edge along a hole), points
//! a fraction of a µm apart. Such a feature brings a vertex within a µm of an edge it does not belong to, and
//! rounded, the two can cross. [`shape`] cuts every such small lobe off (the part changes by less than
//! [`MAX_LOBE_MM`] there) and refuses a shape whose contours come that close anywhere else (a neck of no
//! width, a hole touching the outline): the caller opens those up or leaves them out.

use super::region::P2;
use std::collections::HashMap;

/// The least distance kept between a vertex and any edge it is not an end of, mm: twenty times the 0.1 µm
/// rounding of page coordinates.
pub const CLEARANCE_MM: f64 = 2e-3;
/// The largest feature (bounding box side) cut off where a contour comes within [`CLEARANCE_MM`] of itself,
/// mm: far below the width of a cut.
pub const MAX_LOBE_MM: f64 = 0.25;
/// Grid cell for the proximity search, mm.
const CELL_MM: f64 = 2.0;

/// Why a shape could not be made simple.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Degenerate {
    /// The outer contour shrank to nothing: the whole shape is smaller than [`MAX_LOBE_MM`].
    Vanished,
    /// Two stretches of its contours larger than [`MAX_LOBE_MM`] come within [`CLEARANCE_MM`] of each other
    /// (a neck of no width, a hole touching the outline or another hole).
    Pinched,
}

fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dist_to_segment(p: P2, a: P2, b: P2) -> f64 {
    let (ab, ap) = (sub(b, a), sub(p, a));
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// Where segments `ab` and `cd` cross at a point interior to both.
fn proper_crossing(a: P2, b: P2, c: P2, d: P2) -> Option<P2> {
    let (o1, o2) = (cross(sub(b, a), sub(c, a)), cross(sub(b, a), sub(d, a)));
    let (o3, o4) = (cross(sub(d, c), sub(a, c)), cross(sub(d, c), sub(b, c)));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        let f = o1 / (o1 - o2);
        Some([c[0] + f * (d[0] - c[0]), c[1] + f * (d[1] - c[1])])
    } else {
        None
    }
}

fn cell_of(p: P2) -> (i64, i64) {
    (
        (p[0] / CELL_MM).floor() as i64,
        (p[1] / CELL_MM).floor() as i64,
    )
}

/// The edges of some contours (contour, edge index) by the grid cells their boxes, grown by the clearance, touch.
struct Grid {
    cells: HashMap<(i64, i64), Vec<(usize, usize)>>,
}

impl Grid {
    fn new(contours: &[&[P2]]) -> Self {
        let mut cells: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
        for (k, c) in contours.iter().enumerate() {
            let n = c.len();
            for i in 0..n {
                let (a, b) = (c[i], c[(i + 1) % n]);
                let lo = cell_of([a[0].min(b[0]) - CLEARANCE_MM, a[1].min(b[1]) - CLEARANCE_MM]);
                let hi = cell_of([a[0].max(b[0]) + CLEARANCE_MM, a[1].max(b[1]) + CLEARANCE_MM]);
                for x in lo.0..=hi.0 {
                    for y in lo.1..=hi.1 {
                        cells.entry((x, y)).or_default().push((k, i));
                    }
                }
            }
        }
        Grid { cells }
    }

    /// The edges whose grown boxes touch the cell of `p` (in the order they were added).
    fn near(&self, p: P2) -> &[(usize, usize)] {
        self.cells.get(&cell_of(p)).map_or(&[], |v| v.as_slice())
    }

    /// The edges that may come near the edge `ab` (those sharing a cell with it), each once, in order.
    fn along(&self, a: P2, b: P2) -> Vec<(usize, usize)> {
        let lo = cell_of([a[0].min(b[0]), a[1].min(b[1])]);
        let hi = cell_of([a[0].max(b[0]), a[1].max(b[1])]);
        let mut out: Vec<(usize, usize)> = Vec::new();
        for x in lo.0..=hi.0 {
            for y in lo.1..=hi.1 {
                if let Some(v) = self.cells.get(&(x, y)) {
                    out.extend(v);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// Where one contour comes too near itself: a vertex near an edge it is not an end of, or two edges crossing.
enum Flaw {
    /// Vertex `j` within the clearance of edge `i` (from vertex `i` to `i + 1`).
    Near { j: usize, i: usize },
    /// Edges `i` and `k` cross at `at`.
    Cross { i: usize, k: usize, at: P2 },
}

fn find_flaw(c: &[P2]) -> Option<Flaw> {
    let n = c.len();
    let grid = Grid::new(&[c]);
    for (j, &p) in c.iter().enumerate() {
        for &(_, i) in grid.near(p) {
            if j != i && j != (i + 1) % n && dist_to_segment(p, c[i], c[(i + 1) % n]) < CLEARANCE_MM
            {
                return Some(Flaw::Near { j, i });
            }
        }
    }
    for i in 0..n {
        let (a, b) = (c[i], c[(i + 1) % n]);
        for (_, k) in grid.along(a, b) {
            if k <= i || k == (i + 1) % n || (k + 1) % n == i {
                continue;
            }
            if let Some(at) = proper_crossing(a, b, c[k], c[(k + 1) % n]) {
                return Some(Flaw::Cross { i, k, at });
            }
        }
    }
    None
}

/// The larger side of the bounding box of the `len` vertices from `start` (cyclic) and `also`.
fn extent(c: &[P2], start: usize, len: usize, also: P2) -> f64 {
    let (mut lo, mut hi) = (also, also);
    for m in 0..len {
        let p = c[(start + m) % c.len()];
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    (hi[0] - lo[0]).max(hi[1] - lo[1])
}

/// `c` without its `len` vertices from `start` (cyclic), with `insert` where they were.
fn cut(c: &[P2], start: usize, len: usize, insert: Option<P2>) -> Vec<P2> {
    let n = c.len();
    let mut out: Vec<P2> = (0..n - len).map(|m| c[(start + len + m) % n]).collect();
    out.extend(insert);
    out
}

/// One contour with every lobe smaller than [`MAX_LOBE_MM`] that comes within [`CLEARANCE_MM`] of the rest
/// cut off; `Ok(None)` when nothing is left of it.
pub fn contour(c: &[P2]) -> Result<Option<Vec<P2>>, Degenerate> {
    let mut c = c.to_vec();
    loop {
        let n = c.len();
        if n < 3 {
            return Ok(None);
        }
        let Some(flaw) = find_flaw(&c) else {
            return Ok(Some(c));
        };
        // The two ways to part the contour at the flaw: (first removed vertex, count, vertex put in their place,
        // the point the lobe closes at).
        let options = match flaw {
            Flaw::Near { j, i } => [
                (i + 1, (j + n - i - 1) % n, None, c[j]),
                ((j + 1) % n, (i + n - j) % n, None, c[j]),
            ],
            Flaw::Cross { i, k, at } => [
                (i + 1, (k + n - i) % n, Some(at), at),
                ((k + 1) % n, (i + n - k) % n, Some(at), at),
            ],
        };
        let sized =
            options.map(|(s, len, ins, close)| (extent(&c, s % n, len, close), s % n, len, ins));
        let (size, start, len, insert) = if sized[0].0 <= sized[1].0 {
            sized[0]
        } else {
            sized[1]
        };
        if size > MAX_LOBE_MM {
            return Err(Degenerate::Pinched);
        }
        if n - len + usize::from(insert.is_some()) < 3 {
            return Ok(None);
        }
        c = cut(&c, start, len, insert);
    }
}

/// Twice the signed area of a contour.
fn area2(c: &[P2]) -> f64 {
    let n = c.len();
    (0..n).map(|i| cross(c[i], c[(i + 1) % n])).sum()
}

/// A shape (outer contour, then holes) whose contours are simple and keep [`CLEARANCE_MM`] from each other
/// and from themselves: small lobes cut off, holes that vanish dropped. Contours that still come that close
/// (a pinch) or an outer contour that vanishes give an error.
pub fn shape(s: &[Vec<P2>]) -> Result<Vec<Vec<P2>>, Degenerate> {
    let mut out: Vec<Vec<P2>> = Vec::with_capacity(s.len());
    for (k, c) in s.iter().enumerate() {
        // Holes wind the other way from the outer contour; one left winding its outer contour's way was a lobe
        // of no area.
        let wanted = out.first().map_or(1.0, |o| -area2(o).signum());
        match contour(c)? {
            Some(c) if k == 0 && area2(&c).abs() > 1e-9 => out.push(c),
            Some(c) if area2(&c) * wanted > 1e-9 => out.push(c),
            _ if k == 0 => return Err(Degenerate::Vanished),
            _ => {}
        }
    }
    // Between contours: no vertex near another contour's edge, no crossing.
    let refs: Vec<&[P2]> = out.iter().map(|c| c.as_slice()).collect();
    let grid = Grid::new(&refs);
    for (a, c) in out.iter().enumerate() {
        let n = c.len();
        for (j, &p) in c.iter().enumerate() {
            for &(b, i) in grid.near(p) {
                let d = &out[b];
                if b != a && dist_to_segment(p, d[i], d[(i + 1) % d.len()]) < CLEARANCE_MM {
                    return Err(Degenerate::Pinched);
                }
            }
            let q = c[(j + 1) % n];
            for (b, i) in grid.along(p, q) {
                let d = &out[b];
                if b != a && proper_crossing(p, q, d[i], d[(i + 1) % d.len()]).is_some() {
                    return Err(Degenerate::Pinched);
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, s: f64) -> Vec<P2> {
        vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]]
    }

    #[test]
    fn a_two_micron_spike_is_cut_off_and_the_rest_kept() {
        // A 10 mm square with a spike 2 µm long and 0.05 µm wide standing off its top edge, as a split line
        // passing a hole's tangent point leaves.
        let c = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [5.0, 10.0],
            [5.000_05, 10.002],
            [4.999_95, 10.0],
            [0.0, 10.0],
        ];
        let out = contour(&c).unwrap().unwrap();
        assert!(out.iter().all(|p| p[1] <= 10.0), "{out:?}");
        assert!((area2(&out) / 2.0 - 100.0).abs() < 1e-3);
    }

    #[test]
    fn a_spike_folding_back_over_its_own_edge_is_cut_off() {
        // The fuzz finding's shape: down an edge to a tip, 2 µm back up the way it came (0.05 µm to the side),
        // then off at a right angle.
        let c = vec![
            [0.000_05, 0.002],
            [10.0, 0.002],
            [10.0, 10.0],
            [0.0, 10.0],
            [0.0, 0.0],
        ];
        let out = contour(&c).unwrap().unwrap();
        assert!(find_flaw(&out).is_none());
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|p| p[1] >= 0.002), "{out:?}");
    }

    #[test]
    fn a_tiny_loop_where_an_edge_crosses_back_is_cut_at_the_crossing() {
        // Along the top edge, a 10 µm loop whose third edge crosses the first.
        let c = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [5.0, 10.0],
            [5.01, 10.01],
            [5.01, 9.99],
            [0.0, 10.0],
        ];
        let out = contour(&c).unwrap().unwrap();
        assert!(find_flaw(&out).is_none());
        assert!(out.iter().all(|p| p[1] <= 10.0 + 1e-12), "{out:?}");
        assert!(out
            .iter()
            .any(|p| (p[0] - 5.01).abs() < 1e-9 && (p[1] - 10.0).abs() < 1e-9));
        // The square less the input's 10 µm deep wedge down to (0, 10).
        assert!((area2(&out) / 2.0 - (100.0 - 0.005 * 5.01)).abs() < 1e-6);
    }

    #[test]
    fn points_a_fraction_of_a_micron_apart_become_one() {
        let mut c = square(0.0, 0.0, 10.0);
        c.insert(2, [10.0, 10.0 - 3e-4]);
        let out = contour(&c).unwrap().unwrap();
        assert_eq!(out.len(), 4);
    }

    #[test]
    fn a_neck_of_no_width_between_two_large_lobes_is_refused() {
        // Two 10 mm squares meeting at one corner, as one contour.
        let c = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [20.0, 10.0],
            [20.0, 20.0],
            [10.0, 20.0],
            [10.0 + 1e-4, 10.0],
            [0.0, 10.0],
        ];
        assert_eq!(contour(&c), Err(Degenerate::Pinched));
    }

    #[test]
    fn a_hole_touching_the_outline_is_refused_and_a_clear_one_kept() {
        let outer = square(0.0, 0.0, 10.0);
        let mut touching = square(2.0, 1e-3, 3.0);
        touching.reverse();
        assert_eq!(shape(&[outer.clone(), touching]), Err(Degenerate::Pinched));
        let mut clear = square(2.0, 2.0, 3.0);
        clear.reverse();
        assert_eq!(
            shape(&[outer.clone(), clear.clone()]),
            Ok(vec![outer, clear])
        );
    }

    #[test]
    fn a_shape_smaller_than_a_lobe_vanishes() {
        assert_eq!(shape(&[square(0.0, 0.0, 1e-3)]), Err(Degenerate::Vanished));
    }
}
