//! Small 2D geometry: rigid motions, convex overlap with exact predicates, hulls, fitting in a rectangle.

use glam::DVec2;

/// A rigid motion of the plane (rotation then translation); never a reflection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid {
    /// cos and sin of the rotation.
    pub rot: DVec2,
    /// Translation.
    pub shift: DVec2,
}

impl Rigid {
    /// The identity.
    pub const IDENTITY: Rigid = Rigid {
        rot: DVec2::X,
        shift: DVec2::ZERO,
    };

    /// A rotation by `angle` radians about the origin.
    pub fn rotation(angle: f64) -> Rigid {
        Rigid {
            rot: DVec2::from_angle(angle),
            shift: DVec2::ZERO,
        }
    }

    /// The motion taking segment `a0 b0` onto the line of `a1 b1`, `a0` onto `a1`.
    pub fn align(a0: DVec2, b0: DVec2, a1: DVec2, b1: DVec2) -> Rigid {
        let d0 = (b0 - a0).normalize_or_zero();
        let d1 = (b1 - a1).normalize_or_zero();
        // Rotation taking d0 to d1: (cos, sin) = (d0·d1, d0×d1).
        let rot = DVec2::new(d0.dot(d1), d0.perp_dot(d1)).normalize_or(DVec2::X);
        let shift = a1 - rot.rotate(a0);
        Rigid { rot, shift }
    }

    /// Applies the motion to a point.
    #[inline]
    pub fn apply(&self, p: DVec2) -> DVec2 {
        self.rot.rotate(p) + self.shift
    }

    /// The motion doing `self` after `first`.
    pub fn after(&self, first: &Rigid) -> Rigid {
        Rigid {
            rot: self.rot.rotate(first.rot),
            shift: self.apply(first.shift),
        }
    }

    /// The inverse motion.
    pub fn inverse(&self) -> Rigid {
        let rot = DVec2::new(self.rot.x, -self.rot.y);
        Rigid {
            rot,
            shift: -rot.rotate(self.shift),
        }
    }
}

/// Twice the signed area (positive = counter-clockwise with y up).
pub fn signed_area2(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum()
}

/// Exact orientation of `c` relative to the directed line `a b`: > 0 left, < 0 right, 0 on it.
#[inline]
pub fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    robust::orient2d(
        robust::Coord { x: a.x, y: a.y },
        robust::Coord { x: b.x, y: b.y },
        robust::Coord { x: c.x, y: c.y },
    )
}

/// How much a polygon is shrunk toward its centroid before overlap tests, relative to its size: touching along
/// an edge (with rounding noise of ~1e-13) becomes a clear gap, while any real crossing stays a crossing.
pub const SHRINK: f64 = 1e-7;

/// The polygon shrunk toward its vertex centroid by [`SHRINK`].
pub fn shrunk(poly: &[DVec2]) -> Vec<DVec2> {
    let c = poly.iter().copied().sum::<DVec2>() / poly.len() as f64;
    poly.iter().map(|p| c + (*p - c) * (1.0 - SHRINK)).collect()
}

/// Whether the interiors of two convex counter-clockwise polygons overlap (separating axis, exact signs).
/// Polygons that only touch do not overlap.
pub fn convex_overlap(a: &[DVec2], b: &[DVec2]) -> bool {
    !(separates(a, b) || separates(b, a))
}

/// Whether an edge of `a` has all of `b` on or right of it.
fn separates(a: &[DVec2], b: &[DVec2]) -> bool {
    let n = a.len();
    (0..n).any(|i| {
        let (p, q) = (a[i], a[(i + 1) % n]);
        b.iter().all(|&c| orient(p, q, c) <= 0.0)
    })
}

/// Axis-aligned box `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: DVec2,
    /// Upper corner.
    pub max: DVec2,
}

impl Aabb {
    /// The empty box.
    pub const EMPTY: Aabb = Aabb {
        min: DVec2::splat(f64::INFINITY),
        max: DVec2::splat(f64::NEG_INFINITY),
    };
    /// The box of some points.
    pub fn of(points: impl IntoIterator<Item = DVec2>) -> Aabb {
        let mut b = Aabb::EMPTY;
        for p in points {
            b.add(p);
        }
        b
    }
    /// Grows the box to hold `p`.
    pub fn add(&mut self, p: DVec2) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    /// The cells `(column, row)` of a square grid of side `cell` that the box covers.
    pub fn cells(&self, cell: f64) -> impl Iterator<Item = (i64, i64)> {
        let (x0, x1) = (
            (self.min.x / cell).floor() as i64,
            (self.max.x / cell).floor() as i64,
        );
        let (y0, y1) = (
            (self.min.y / cell).floor() as i64,
            (self.max.y / cell).floor() as i64,
        );
        (x0..=x1).flat_map(move |x| (y0..=y1).map(move |y| (x, y)))
    }

    /// Whether the two boxes are strictly apart (a gap between them along x or y).
    #[inline]
    pub fn apart(&self, other: &Aabb) -> bool {
        self.max.x < other.min.x
            || other.max.x < self.min.x
            || self.max.y < other.min.y
            || other.max.y < self.min.y
    }

    /// Width and height.
    pub fn size(&self) -> DVec2 {
        (self.max - self.min).max(DVec2::ZERO)
    }
}

/// Convex hull, counter-clockwise, without collinear points (Andrew's monotone chain).
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    // By x, then y, in `f64::total_cmp`'s order, sorting integer keys with that order (twice as fast as
    // comparing the floats). The order is total, so an unstable sort gives the one order.
    let mut keys: Vec<(i64, i64)> = points.iter().map(|p| (total_key(p.x), total_key(p.y))).collect();
    keys.sort_unstable();
    let mut pts: Vec<DVec2> = keys
        .into_iter()
        .map(|(x, y)| DVec2::new(from_total_key(x), from_total_key(y)))
        .collect();
    hull_of_sorted(&mut pts)
}

/// An integer that orders like `f64::total_cmp` (the same bit trick).
fn total_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ (((bits >> 63) as u64) >> 1) as i64
}

/// The float of a [`total_key`] (the trick undoes itself).
fn from_total_key(key: i64) -> f64 {
    f64::from_bits((key ^ (((key >> 63) as u64) >> 1) as i64) as u64)
}

/// Andrew's monotone chain over points sorted by x, then y (duplicates are dropped here).
fn hull_of_sorted(pts: &mut Vec<DVec2>) -> Vec<DVec2> {
    pts.dedup();
    if pts.len() < 3 {
        return std::mem::take(pts);
    }
    let mut hull: Vec<DVec2> = Vec::with_capacity(pts.len() * 2);
    let chain = |p: DVec2, hull: &mut Vec<DVec2>, start: usize| {
        while hull.len() >= start + 2
            && (hull[hull.len() - 1] - hull[hull.len() - 2]).perp_dot(p - hull[hull.len() - 2])
                <= 0.0
        {
            hull.pop();
        }
        hull.push(p);
    };
    for &p in pts.iter() {
        chain(p, &mut hull, 0);
    }
    hull.pop();
    let start = hull.len();
    for &p in pts.iter().rev() {
        chain(p, &mut hull, start);
    }
    hull.pop();
    hull
}

/// The extent (width, height) of points rotated by `angle`.
pub fn extent_at(hull: &[DVec2], angle: f64) -> DVec2 {
    let r = Rigid::rotation(angle);
    Aabb::of(hull.iter().map(|p| r.apply(*p))).size()
}

/// The step of the fine fan of candidate angles: 2°.
const FAN_STEP: f64 = std::f64::consts::FRAC_PI_2 / 45.0;

/// Candidate orientations for a hull: every hull edge laid along the x axis (the minimum-area box has a side on
/// a hull edge), plus a fine fan of angles.
pub fn candidate_angles(hull: &[DVec2]) -> Vec<f64> {
    let n = hull.len();
    let mut out: Vec<f64> = (0..n)
        .map(|i| {
            let d = hull[(i + 1) % n] - hull[i];
            (-d.y.atan2(d.x)).rem_euclid(std::f64::consts::FRAC_PI_2)
        })
        .collect();
    out.extend((0..45).map(|k| k as f64 * FAN_STEP));
    out.sort_unstable_by(f64::total_cmp);
    out.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    out
}

/// How far the hull is from fitting in `w × h` in its best orientation: `<= 0` when it fits. Returns the excess
/// and the best angle.
pub fn fit_excess(hull: &[DVec2], w: f64, h: f64) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    for a in candidate_angles(hull) {
        let excess = excess_at(hull, w, h, a);
        if excess < best.0 {
            best = (excess, a);
        }
    }
    if best.0 <= 0.0 {
        return best;
    }
    refine(hull, w, h, best)
}

/// An angle at which the hull fits in `w × h`, if any: fits exactly when [`fit_excess`] says so, but stops at
/// the first angle that fits instead of looking for the best one, and finds the extents at the candidate angles
/// with rotating calipers (linear in the hull's size, not quadratic: islands near the sheet's size have hulls of
/// a thousand corners and more).
pub fn fitting_angle(hull: &[DVec2], w: f64, h: f64) -> Option<f64> {
    if !may_fit(hull, w, h) {
        return None;
    }
    let angles = candidate_angles(hull);
    let mut best = (f64::INFINITY, 0.0);
    let mut calipers = Calipers::new(hull);
    for a in angles {
        let e = calipers.extent_at(a);
        let excess = (e.x - w).max(e.y - h).min((e.y - w).max(e.x - h));
        if excess <= 0.0 {
            return Some(a);
        }
        if excess < best.0 {
            best = (excess, a);
        }
    }
    // Refining looks within one fan step of the best angle, and turning a hull by `d` radians changes its
    // extents (so the excess) by at most its diameter × `d`: when even that cannot bring the excess to zero,
    // there is nothing to refine (the common case of a join that makes an island far too large).
    let diameter = Aabb::of(hull.iter().copied()).size().length();
    if best.0 > diameter * FAN_STEP * 1.01 + 1e-9 {
        return None;
    }
    let (excess, angle) = refine(hull, w, h, best);
    (excess <= 0.0).then_some(angle)
}

/// The candidate angle (see [`candidate_angles`]) at which a convex counter-clockwise hull's box has the least
/// area: the first of them on a tie. Linear in the hull's size for each angle's extents (rotating calipers)
/// instead of a pass over the hull per angle.
pub fn min_area_angle(hull: &[DVec2]) -> f64 {
    let mut calipers = Calipers::new(hull);
    let mut best: Option<(f64, f64)> = None;
    for a in candidate_angles(hull) {
        let e = calipers.extent_at(a);
        let area = e.x * e.y;
        if best.is_none_or(|(b, _)| area.total_cmp(&b).is_lt()) {
            best = Some((area, a));
        }
    }
    best.map_or(0.0, |(_, a)| a)
}

/// Quick necessary conditions for a convex hull to fit in `w × h` in some rotation, each linear in the hull and
/// without trigonometry: its area at most the box's, and its extent along each of four directions (a lower
/// bound of its diameter) at most the box's diagonal. A relative margin keeps rounding from ruling out a fit.
fn may_fit(hull: &[DVec2], w: f64, h: f64) -> bool {
    let slack = 1.0 + 1e-9;
    if signed_area2(hull).abs() * 0.5 > w * h * slack {
        return false;
    }
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let dirs = [DVec2::X, DVec2::Y, DVec2::new(s, s), DVec2::new(s, -s)];
    let diagonal = (w * w + h * h).sqrt() * slack;
    dirs.iter().all(|d| {
        let (lo, hi) = hull
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let x = p.dot(*d);
                (lo.min(x), hi.max(x))
            });
        hi - lo <= diagonal
    })
}

/// The extents of a convex counter-clockwise hull at angles asked in ascending order: four support corners
/// (largest and smallest x and y after the turn) followed around the hull as the angle grows.
struct Calipers<'a> {
    hull: &'a [DVec2],
    /// Support corners: largest x, smallest x, largest y, smallest y; none before the first angle.
    support: Option<[usize; 4]>,
}

impl<'a> Calipers<'a> {
    fn new(hull: &'a [DVec2]) -> Self {
        Calipers {
            hull,
            support: None,
        }
    }

    /// The extent (width, height) of the hull turned by `angle`: the same as [`extent_at`].
    fn extent_at(&mut self, angle: f64) -> DVec2 {
        let n = self.hull.len();
        if n < 4 {
            return extent_at(self.hull, angle);
        }
        let r = Rigid::rotation(angle);
        let at = |i: usize| r.apply(self.hull[i]);
        // The value each support corner maximises.
        let key = |k: usize, p: DVec2| match k {
            0 => p.x,
            1 => -p.x,
            2 => p.y,
            _ => -p.y,
        };
        let support = self.support.get_or_insert_with(|| {
            let mut s = [0usize; 4];
            for (k, best) in s.iter_mut().enumerate() {
                *best = (0..n)
                    .max_by(|&i, &j| key(k, at(i)).total_cmp(&key(k, at(j))).then(j.cmp(&i)))
                    .unwrap_or(0);
            }
            s
        });
        // Each corner's value is unimodal around a convex hull: climb to the top, either way.
        for (k, i) in support.iter_mut().enumerate() {
            let mut v = key(k, at(*i));
            for step in [n - 1, 1] {
                loop {
                    let j = (*i + step) % n;
                    let vj = key(k, at(j));
                    if vj > v {
                        (*i, v) = (j, vj);
                    } else {
                        break;
                    }
                }
            }
        }
        let [xmax, xmin, ymax, ymin] = *support;
        DVec2::new(at(xmax).x - at(xmin).x, at(ymax).y - at(ymin).y).max(DVec2::ZERO)
    }
}

/// How far the hull turned by `angle` is from fitting in `w × h`, either way round.
fn excess_at(hull: &[DVec2], w: f64, h: f64, angle: f64) -> f64 {
    let e = extent_at(hull, angle);
    (e.x - w).max(e.y - h).min((e.y - w).max(e.x - h))
}

/// Refines the best of the candidate angles between the fan's neighbours (golden-section search).
fn refine(hull: &[DVec2], w: f64, h: f64, mut best: (f64, f64)) -> (f64, f64) {
    let (mut lo, mut hi) = (best.1 - FAN_STEP, best.1 + FAN_STEP);
    let g = 0.618_033_988_749_895;
    for _ in 0..40 {
        let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
        if excess_at(hull, w, h, a) < excess_at(hull, w, h, b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let mid = 0.5 * (lo + hi);
    let e = excess_at(hull, w, h, mid);
    if e < best.0 {
        best = (e, mid);
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq(x: f64, y: f64, s: f64) -> Vec<DVec2> {
        vec![
            DVec2::new(x, y),
            DVec2::new(x + s, y),
            DVec2::new(x + s, y + s),
            DVec2::new(x, y + s),
        ]
    }

    #[test]
    fn a_strip_that_fits_only_aslant_is_found_and_one_longer_than_the_diagonal_is_not() {
        let strip = |len: f64| {
            convex_hull(&[
                DVec2::new(0.0, 0.0),
                DVec2::new(len, 0.0),
                DVec2::new(len, 2.0),
                DVec2::new(0.0, 2.0),
            ])
        };
        // 105 mm does not fit a 100 × 50 box straight, but does at about 20°.
        let fits = strip(105.0);
        let angle = fitting_angle(&fits, 100.0, 50.0).expect("fits aslant");
        let e = extent_at(&fits, angle);
        assert!(
            (e.x <= 100.0 && e.y <= 50.0) || (e.y <= 100.0 && e.x <= 50.0),
            "{e:?}"
        );
        assert!(fit_excess(&fits, 100.0, 50.0).0 <= 0.0);
        // 115 mm is longer than the box's diagonal (111.8 mm).
        assert_eq!(fitting_angle(&strip(115.0), 100.0, 50.0), None);
        assert!(fit_excess(&strip(115.0), 100.0, 50.0).0 > 0.0);
    }

    #[test]
    fn squares_sharing_an_edge_do_not_overlap_but_crossing_ones_do() {
        let a = shrunk(&sq(0.0, 0.0, 1.0));
        assert!(!convex_overlap(&a, &shrunk(&sq(1.0, 0.0, 1.0))));
        assert!(!convex_overlap(&a, &shrunk(&sq(1.0, 1.0, 1.0))));
        assert!(convex_overlap(&a, &shrunk(&sq(0.999, 0.0, 1.0))));
        assert!(convex_overlap(&a, &shrunk(&sq(0.25, 0.25, 0.5))));
    }

    #[test]
    fn rigid_align_maps_segment_onto_segment_without_mirroring() {
        let r = Rigid::align(
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(5.0, 5.0),
            DVec2::new(5.0, 6.0),
        );
        assert!((r.apply(DVec2::new(1.0, 0.0)) - DVec2::new(5.0, 6.0)).length() < 1e-12);
        // A point left of the first segment stays left of the second.
        assert!((r.apply(DVec2::new(0.0, 1.0)) - DVec2::new(4.0, 5.0)).length() < 1e-12);
        let back = r.inverse().after(&r);
        assert!((back.apply(DVec2::new(3.0, 7.0)) - DVec2::new(3.0, 7.0)).length() < 1e-12);
    }

    #[test]
    fn calipers_give_the_extents_of_a_round_hull_at_every_candidate_angle() {
        // A 300-gon, slightly squashed, off the origin: the calipers walk must match the full scan.
        let pts: Vec<DVec2> = (0..300)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 300.0;
                DVec2::new(40.0 + 90.0 * a.cos(), -7.0 + 35.0 * a.sin())
            })
            .collect();
        let hull = convex_hull(&pts);
        let mut calipers = Calipers::new(&hull);
        for a in candidate_angles(&hull) {
            let (fast, full) = (calipers.extent_at(a), extent_at(&hull, a));
            assert!(
                (fast - full).abs().max_element() < 1e-12,
                "{a}: {fast} vs {full}"
            );
        }
        assert_eq!(
            fitting_angle(&hull, 200.0, 80.0).is_some(),
            fit_excess(&hull, 200.0, 80.0).0 <= 0.0
        );
        assert_eq!(fitting_angle(&hull, 150.0, 60.0), None);
        assert!(fit_excess(&hull, 150.0, 60.0).0 > 0.0);
    }

    #[test]
    fn a_long_thin_rectangle_fits_diagonally_only_when_turned() {
        let hull = convex_hull(&[
            DVec2::new(0.0, 0.0),
            DVec2::new(100.0, 0.0),
            DVec2::new(100.0, 10.0),
            DVec2::new(0.0, 10.0),
        ]);
        assert_eq!(hull.len(), 4);
        let (excess, _) = fit_excess(&hull, 20.0, 120.0);
        assert!(excess <= 0.0);
        // 100 x 10 does not fit 90 x 90 axis-aligned, but does turned by about 45° (extent 77.8 mm).
        let (excess, angle) = fit_excess(&hull, 90.0, 90.0);
        assert!(
            excess <= 0.0 && (angle - std::f64::consts::FRAC_PI_4).abs() < 0.3,
            "{excess} at {angle}"
        );
        let (excess, _) = fit_excess(&hull, 70.0, 70.0);
        assert!(excess > 7.0 && excess < 8.5, "{excess}");
    }
}
