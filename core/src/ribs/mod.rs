//! Support ribs: sheets of cardboard in axis planes that hold a large or heavy mold and keep its parts in
//! register (the paper's 3.2 and 4.1.4).
//!
//! Each rib is the mold's bounding-box section in its plane plus a border, less the mesh's cross-section
//! grown by the paper's thickness ([`slice`], [`region`]). Evenly spaced ribs may move by up to 9 % of the
//! mold's extent along their axis, to the place nearest the even spacing where a straight or stepped split
//! lets the halves slide apart; planes the user placed stay where they are. Ribs that cross get half-depth
//! slots so they interlock: of two crossing ribs, the one of the lower axis (X before Y before Z) is slotted
//! from the far end of each stretch they share, the other from the near end, both to the middle (or, where
//! that would cut a half apart, to the nearest point that keeps both halves whole). A rib encloses the mold,
//! so it is split so that each part slides on from its own side ([`split`]): X and Y ribs across Z when they
//! can (halves from below and from above, the way their slots engage), Z ribs in the direction with the most
//! room. The halves meet on a straight line, or, where the mold is in the way of every straight line (a
//! flared pot), at the mold in its columns and on the line outside them; they carry matching tongues and
//! notches where they meet. Where parts of the mold stand one behind the other, what they hold between them
//! goes on in parts of their own, each sliding in from the direction that frees it (what no direction frees
//! is left out, as the pockets the mold closes in are). Every part is then made strong: opened by a little
//! more than half of [`MIN_LIGAMENT_MM`] (spikes, wedge tips and strips thinner than that go, corners are
//! rounded), parted where it would hang together by a thinner neck, and left out if it is a sliver. Every
//! part is made a simple polygon with room to spare for the rounding of page coordinates ([`simple`]); a
//! part too thin to cut is left out with a `rib-degenerate` warning. Rib parts are labelled `X1a`, `X1b`,
//! ... and packed onto their own pages after the islands.

pub mod region;
pub mod simple;
pub mod slice;
pub mod split;

use crate::layout::{pack, LayoutError, LayoutOptions};
use crate::mesh::Mesh;
use crate::pattern::{self, Axis, Path, PathKind, Pattern, Piece, PieceKind, Warning};
use crate::settings::{RibPlane, Settings};
use crate::shape::Shape;
use glam::DVec2;
use rayon::prelude::*;
use region::{Region, P2};
pub use split::Split;

/// The clearance when the settings name no known material, mm.
const DEFAULT_CLEARANCE_MM: f64 = 0.6;
/// Play added to the rib thickness in every slot, mm.
pub const SLOT_PLAY_MM: f64 = 0.2;
/// A rib part with a neck thinner than this gets a `rib-too-weak` warning, mm.
pub const MIN_LIGAMENT_MM: f64 = 3.0;
/// How far the rib's inner outline may stray from the grown cross-section, mm.
const SIMPLIFY_MM: f64 = 0.01;
/// Crossings shorter than this get no slots, mm.
const MIN_CROSSING_MM: f64 = 2.0;

/// What ribs to make, from a job's [`Settings`].
#[derive(Debug, Clone, PartialEq)]
pub struct RibOptions {
    /// Evenly spaced ribs along X, Y and Z (used when `planes` is empty).
    pub counts: [u32; 3],
    /// Explicit planes.
    pub planes: Vec<RibPlane>,
    /// Border around the mold's bounding-box section, mm.
    pub border: f64,
    /// Gap kept between the mesh's surface and a rib: the mold paper's thickness, mm.
    pub clearance: f64,
    /// Rib material thickness, mm.
    pub thickness: f64,
}

impl RibOptions {
    /// The rib options of a job.
    pub fn from_settings(s: &Settings) -> Self {
        RibOptions {
            counts: s.ribs,
            planes: s.rib_planes.clone(),
            border: s.rib_border,
            clearance: s.material().map_or(DEFAULT_CLEARANCE_MM, |m| m.thickness),
            thickness: s.rib_thickness,
        }
    }
}

/// A half-depth slot cut into a rib where another rib crosses it.
#[derive(Debug, Clone, PartialEq)]
pub struct Slot {
    /// The crossing rib's name (`Y2`).
    pub other: String,
    /// The model axis the slot runs along (the axis of neither rib's plane).
    pub along: Axis,
    /// Where the slot's centre line is: the crossing rib's offset (model mm on the crossing rib's axis).
    pub at: f64,
    /// Start and end of the slot along `along`, model mm (the end at the rib's edge is the edge).
    pub from: f64,
    /// See `from`.
    pub to: f64,
    /// Slot width, mm.
    pub width: f64,
}

/// One cuttable part of a rib.
#[derive(Debug, Clone, PartialEq)]
pub struct RibPart {
    /// The label printed on it (`X1a`).
    pub label: String,
    /// Its shape in the rib's plane frame: one outer contour, then holes.
    pub contours: Vec<Vec<P2>>,
}

/// A rib in its plane's own 2D frame (see [`slice::frame`]), mm.
#[derive(Debug, Clone, PartialEq)]
pub struct Rib {
    /// The rib's name (`X1`).
    pub name: String,
    /// The plane's axis.
    pub axis: Axis,
    /// The plane's offset, model mm.
    pub offset: f64,
    /// The rectangle turned by this about the plane's normal, degrees.
    pub rotation: f64,
    /// The rectangle (bounding-box section plus border).
    pub rect: Vec<P2>,
    /// The mesh's cross-section loops.
    pub section: Vec<Vec<P2>>,
    /// The rectangle less the grown cross-section (pockets closed in by the mold dropped).
    pub conformed: Region,
    /// Slots where other ribs cross.
    pub slots: Vec<Slot>,
    /// `conformed` less the slots.
    pub full: Region,
    /// How it is split.
    pub split: Split,
    /// The parts, half `a` first.
    pub parts: Vec<RibPart>,
}

/// The rib planes of a mesh: the explicit ones, or evenly spaced over its bounding box; named per axis in
/// order of offset.
pub fn planes(mesh: &Mesh, options: &RibOptions) -> Vec<(String, RibPlane)> {
    let (lo, hi) = mesh.bounds();
    let mut list: Vec<RibPlane> = if options.planes.is_empty() {
        let mut v = Vec::new();
        for (k, axis) in [Axis::X, Axis::Y, Axis::Z].into_iter().enumerate() {
            let n = options.counts[k];
            for i in 0..n {
                let f = (i + 1) as f64 / (n + 1) as f64;
                v.push(RibPlane {
                    axis,
                    offset: lo[k] + f * (hi[k] - lo[k]),
                    rotation: 0.0,
                });
            }
        }
        v
    } else {
        options.planes.clone()
    };
    list.sort_by(|a, b| {
        slice::index(a.axis)
            .cmp(&slice::index(b.axis))
            .then(a.offset.total_cmp(&b.offset))
    });
    let mut count = [0usize; 3];
    list.into_iter()
        .map(|p| {
            let k = slice::index(p.axis);
            count[k] += 1;
            (format!("{}{}", ["X", "Y", "Z"][k], count[k]), p)
        })
        .collect()
}

fn rotate(p: P2, c: P2, a: f64) -> P2 {
    let (s, co) = a.sin_cos();
    let (x, y) = (p[0] - c[0], p[1] - c[1]);
    [c[0] + co * x - s * y, c[1] + s * x + co * y]
}

/// The rib's rectangle: the bounding box's section, turned by `rotation`, grown by `border`.
fn rectangle(mesh: &Mesh, axis: Axis, rotation: f64, border: f64) -> Vec<P2> {
    let (lo, hi) = mesh.bounds();
    let (iu, iv) = slice::frame(axis);
    let c = [(lo[iu] + hi[iu]) / 2.0, (lo[iv] + hi[iv]) / 2.0];
    let a = rotation.to_radians();
    let corners = [
        [lo[iu], lo[iv]],
        [hi[iu], lo[iv]],
        [hi[iu], hi[iv]],
        [lo[iu], hi[iv]],
    ];
    let turned: Vec<P2> = corners.iter().map(|p| rotate(*p, c, -a)).collect();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &turned {
        (x0, y0, x1, y1) = (x0.min(p[0]), y0.min(p[1]), x1.max(p[0]), y1.max(p[1]));
    }
    let (x0, y0, x1, y1) = (x0 - border, y0 - border, x1 + border, y1 + border);
    [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        .iter()
        .map(|p| rotate(*p, c, a))
        .collect()
}

/// Builds every rib of a mesh, with its slots, split and parts; and the warnings about them.
pub fn build(mesh: &Mesh, options: &RibOptions) -> (Vec<Rib>, Vec<Warning>) {
    let mut warnings = Vec::new();
    let mut ribs = Vec::new();
    // Evenly spaced ribs may move a little along their axis to where they go on better; planes the user
    // placed stay where they are.
    let auto = options.planes.is_empty();
    let (lo, hi) = mesh.bounds();
    // Each plane's place is found on its own (side by side in the rayon pool the caller runs in), then the ribs
    // are taken in the planes' order.
    let chosen: Vec<(String, RibPlane, Option<Placed>)> = planes(mesh, options)
        .into_par_iter()
        .map(|(name, plane)| {
            let c = place(mesh, &plane, options, auto, lo, hi);
            (name, plane, c)
        })
        .collect();
    for (name, plane, c) in chosen {
        let k = slice::index(plane.axis);
        let Some((c, split)) = c else { continue };
        let axis_name = ["x", "y", "z"][k];
        if c.section.loops.is_empty() {
            warnings.push(Warning::new(
                "rib-misses-mold",
                format!(
                    "rib {name} (plane {axis_name} = {:.2} mm) misses the mold and is left out; move it onto the mold",
                    c.offset
                ),
            ));
            continue;
        }
        if c.section.closed_open_chains > 0 {
            warnings.push(Warning::new(
                "rib-open-section",
                format!(
                    "the mesh is open where rib {name} cuts it: {} open outline(s) were closed with a straight line",
                    c.section.closed_open_chains
                ),
            ));
        }
        let mut rib = Rib {
            name,
            axis: plane.axis,
            offset: c.offset,
            rotation: plane.rotation,
            rect: c.rect,
            section: c.section.loops,
            full: c.pieces.clone(),
            conformed: c.pieces,
            slots: Vec::new(),
            split,
            parts: Vec::new(),
        };
        if rib.split.margin < -split::SLIDE_TOLERANCE_MM {
            // Where obstacles stand one behind the other, the halves part at the obstacles (each takes what
            // is free on its side) and the material held between them makes parts of its own
            // ([`make_parts`]).
            rib.split.straight = false;
        }
        ribs.push(rib);
    }
    cut_slots(&mut ribs, options.thickness + SLOT_PLAY_MM);
    let parts_warnings: Vec<Vec<Warning>> = ribs
        .par_iter_mut()
        .map(|rib| {
            let mut w = Vec::new();
            make_parts(rib, &mut w);
            w
        })
        .collect();
    warnings.extend(parts_warnings.into_iter().flatten());
    (ribs, warnings)
}

/// Where a rib plane goes: evenly spaced ones (`auto`) may move by up to three steps either way, to the first
/// place (nearest the even spacing) where the halves slide apart, else the best place tried; with its split.
fn place(
    mesh: &Mesh,
    plane: &RibPlane,
    options: &RibOptions,
    auto: bool,
    lo: glam::DVec3,
    hi: glam::DVec3,
) -> Option<Placed> {
    let k = slice::index(plane.axis);
    let step = SHIFT_STEP * (hi[k] - lo[k]);
    let shifts: &[f64] = if auto {
        &[0.0, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0]
    } else {
        &[0.0]
    };
    let mut best: Option<(Candidate, (bool, usize, usize))> = None;
    for &shift in shifts {
        let offset = plane.offset + shift * step;
        let c = conform(mesh, plane, offset, options);
        let key = c.score();
        if best.as_ref().is_none_or(|(_, b)| key < *b) {
            best = Some((c, key));
        }
        // The first place (nearest the even spacing) where the halves slide apart will do.
        if !key.0 {
            break;
        }
    }
    // Only the place taken needs its split chosen; the others were judged by whether any split frees them.
    best.map(|(c, _)| {
        let split = c.split();
        (c, split)
    })
}

/// A rib plane's place taken, with its split.
type Placed = (Candidate, Split);

/// How far an evenly spaced rib moves per step when it looks for a better place, as a share of the mold's
/// extent along its axis (up to three steps either way).
const SHIFT_STEP: f64 = 0.03;

/// A rib plane's section and conformed rectangle, before slots, and whether any split frees its halves.
struct Candidate {
    offset: f64,
    section: slice::Section,
    rect: Vec<P2>,
    pieces: Region,
    /// The rib's holes (the grown section) and whether it stands on the table (an X or Y rib).
    holes: Region,
    upright: bool,
    /// Whether no split lets both halves slide free ([`split::blocked`]).
    blocked: bool,
}

impl Candidate {
    /// Lower is better: whether the halves cannot slide apart along a straight split, how many separate
    /// obstacles the rib goes round (each may hold material between it and the next), how many open outlines
    /// had to be closed.
    fn score(&self) -> (bool, usize, usize) {
        if self.section.loops.is_empty() {
            return (true, usize::MAX, usize::MAX);
        }
        let holes = self.pieces.iter().map(|s| s.len().saturating_sub(1)).sum();
        (self.blocked, holes, self.section.closed_open_chains)
    }

    /// The split of the rib: X and Y ribs (standing on the table) split across Z when they can, so their
    /// halves go on from below and from above and their slots engage in the same motion; when no straight
    /// split frees both halves, they are halved left and right like the paper's.
    fn split(&self) -> Split {
        if self.section.loops.is_empty() {
            return Split {
                dir: [1.0, 0.0],
                at: 0.0,
                margin: 0.0,
                straight: true,
            };
        }
        split::choose(
            &self.holes,
            self.upright.then_some([0.0, 1.0]),
            self.upright.then_some([1.0, 0.0]),
        )
    }
}

fn conform(mesh: &Mesh, plane: &RibPlane, offset: f64, options: &RibOptions) -> Candidate {
    let section = slice::slice(mesh, plane.axis, offset);
    let rect = rectangle(mesh, plane.axis, plane.rotation, options.border);
    if section.loops.is_empty() {
        return Candidate {
            offset,
            section,
            rect,
            pieces: Vec::new(),
            holes: Vec::new(),
            upright: false,
            blocked: true,
        };
    }
    // Simplified within SIMPLIFY_MM: far fewer points for every boolean after.
    let grown = region::simplify(
        &region::offset(&region::from_loops(&section.loops), options.clearance),
        SIMPLIFY_MM,
    );
    let mut pieces = region::difference(&region::polygon(&rect), &grown);
    // Keep the part around the mold; pockets the mold closes in cannot be put in place.
    pieces.sort_by(|a, b| {
        region::signed_area2(&b[0])
            .abs()
            .total_cmp(&region::signed_area2(&a[0]).abs())
    });
    pieces.truncate(1);
    let holes = holes_of_region(&pieces);
    let upright = plane.axis != Axis::Z;
    let blocked = split::blocked(&holes, upright.then_some([0.0, 1.0]));
    Candidate {
        offset,
        section,
        rect,
        pieces,
        holes,
        upright,
        blocked,
    }
}

/// In rib `r`'s frame: the line where the plane of `other` crosses it, as (origin, direction, the model axis
/// the line runs along); the parameter along the line is the model coordinate on that axis.
fn crossing_line(r: &Rib, other: &Rib) -> (P2, P2, Axis) {
    let (iu, _) = slice::frame(r.axis);
    let k = 3 - slice::index(r.axis) - slice::index(other.axis);
    let along = [Axis::X, Axis::Y, Axis::Z][k];
    if slice::index(other.axis) == iu {
        ([other.offset, 0.0], [0.0, 1.0], along)
    } else {
        ([0.0, other.offset], [1.0, 0.0], along)
    }
}

fn slot_rect(origin: P2, dir: P2, from: f64, to: f64, width: f64) -> Region {
    let n = [-dir[1], dir[0]];
    let p = |t: f64, w: f64| {
        [
            origin[0] + t * dir[0] + w * n[0],
            origin[1] + t * dir[1] + w * n[1],
        ]
    };
    let h = width / 2.0;
    region::polygon(&[p(from, -h), p(to, -h), p(to, h), p(from, h)])
}

/// How far a rib reaches from its frame's origin, mm (a bound for half-plane regions).
fn reach(rib: &Rib) -> f64 {
    rib.rect
        .iter()
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(0.0, f64::max)
        * 2.0
        + 10.0
}

/// The pieces of a region worth counting: those over 1 mm².
fn pieces(r: &Region) -> usize {
    r.iter()
        .filter(|s| region::signed_area2(&s[0]).abs() > 2.0)
        .count()
}

/// Which sides of a rib's split a cut (a convex polygon) may reach: (side `a`, side `b`). Only a straight split
/// is sure: its sides are the half-planes beyond and before its line, and a cut clear of one leaves that side's
/// pieces as they were.
fn sides_reached(split: &Split, cut: &Region) -> (bool, bool) {
    if !split.straight {
        return (true, true);
    }
    let ts = cut
        .iter()
        .flatten()
        .flatten()
        .map(|p| p[0] * split.dir[0] + p[1] * split.dir[1] - split.at);
    let (lo, hi) = ts.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    (hi > -1e-6, lo < 1e-6)
}

/// A rib's material on each side of its split, with the pieces it falls into there: what a slot may not add to.
#[derive(Clone)]
struct BySide {
    a: (Region, usize),
    b: (Region, usize),
}

impl BySide {
    fn of(full: &Region, sides: &(Region, Region)) -> BySide {
        let side = |s: &Region| {
            let r = region::intersection(full, s);
            let n = pieces(&r);
            (r, n)
        };
        BySide {
            a: side(&sides.0),
            b: side(&sides.1),
        }
    }

    fn total(&self) -> usize {
        self.a.1 + self.b.1
    }

    /// The material on each side once `cut` is cut from the rib: a side the cut does not reach stays as it is.
    /// (The rib less the cut, on a side, is the side's material less the cut: half the outline to cut from.)
    fn after(&self, split: &Split, cut: &Region) -> BySide {
        let (ra, rb) = sides_reached(split, cut);
        let side = |(r, n): &(Region, usize), reached: bool| {
            if reached {
                let r = region::difference(r, cut);
                let n = pieces(&r);
                (r, n)
            } else {
                (r.clone(), *n)
            }
        };
        BySide {
            a: side(&self.a, ra),
            b: side(&self.b, rb),
        }
    }
}

/// Cuts the slots of every crossing, one crossing after the other. The two slots of a crossing meet at the
/// middle of the stretch both ribs share, or, when that would cut a half of either rib apart, at the point
/// nearest the middle that keeps both whole.
fn cut_slots(ribs: &mut [Rib], width: f64) {
    let ext = width / 2.0 + 1.0;
    // Each rib's material on either side of its split; a slot may not add pieces to it.
    let mut by_side: Vec<BySide> = ribs
        .par_iter()
        .map(|r| BySide::of(&r.full, &split::sides(&r.split, &holes_of(r), reach(r))))
        .collect();
    for i in 0..ribs.len() {
        for j in i + 1..ribs.len() {
            if ribs[i].axis == ribs[j].axis {
                continue;
            }
            // Ribs are sorted X, Y, Z: `i` has the lower axis.
            let (oi, di, along) = crossing_line(&ribs[i], &ribs[j]);
            let (oj, dj, _) = crossing_line(&ribs[j], &ribs[i]);
            let pi = region::line_intervals(&ribs[i].conformed, oi, di);
            let pj = region::line_intervals(&ribs[j].conformed, oj, dj);
            for &(p0, p1) in &pi {
                for &(q0, q1) in &pj {
                    let (t0, t1) = (p0.max(q0), p1.min(q1));
                    if t1 - t0 < MIN_CROSSING_MM {
                        continue;
                    }
                    let mid = (t0 + t1) / 2.0;
                    let room = (t1 - t0) / 2.0 - MIN_CROSSING_MM / 2.0;
                    let candidates = std::iter::once(mid).chain((1..=4).flat_map(|k| {
                        let d = room * k as f64 / 4.0;
                        [mid + d, mid - d]
                    }));
                    let mut chosen = None;
                    for m in candidates {
                        let cut_a = slot_rect(oi, di, m, p1 + ext, width);
                        let a = by_side[i].after(&ribs[i].split, &cut_a);
                        // A place that cuts rib `i` apart is not taken unless it is the first tried (kept if
                        // no place keeps both whole): rib `j`'s cut need not be tried there.
                        if chosen.is_some() && a.total() > by_side[i].total() {
                            continue;
                        }
                        let cut_b = slot_rect(oj, dj, q0 - ext, m, width);
                        let b = by_side[j].after(&ribs[j].split, &cut_b);
                        let whole =
                            a.total() <= by_side[i].total() && b.total() <= by_side[j].total();
                        if chosen.is_none() || whole {
                            chosen = Some((m, cut_a, cut_b, a, b));
                        }
                        if whole {
                            break;
                        }
                    }
                    let Some((m, cut_a, cut_b, a, b)) = chosen else {
                        continue;
                    };
                    ribs[i].full = region::difference(&ribs[i].full, &cut_a);
                    ribs[j].full = region::difference(&ribs[j].full, &cut_b);
                    (by_side[i], by_side[j]) = (a, b);
                    let (ni, nj) = (ribs[i].name.clone(), ribs[j].name.clone());
                    let (ai, aj) = (ribs[i].offset, ribs[j].offset);
                    ribs[i].slots.push(Slot {
                        other: nj,
                        along,
                        at: aj,
                        from: m,
                        to: p1,
                        width,
                    });
                    ribs[j].slots.push(Slot {
                        other: ni,
                        along,
                        at: ai,
                        from: q0,
                        to: m,
                        width,
                    });
                }
            }
        }
    }
}

/// The mold's grown cross-section as the rib sees it: the holes of the conformed rib.
fn holes_of(rib: &Rib) -> Region {
    holes_of_region(&rib.conformed)
}

fn holes_of_region(conformed: &Region) -> Region {
    conformed
        .iter()
        .flat_map(|s| s.iter().skip(1))
        .map(|h| vec![h.clone()])
        .collect()
}

/// The directions a part may slide on in, every 15°, those across `dir` first.
fn slide_directions(dir: P2) -> Vec<P2> {
    let base = dir[1].atan2(dir[0]) + std::f64::consts::FRAC_PI_2;
    let mut steps: Vec<i32> = (0..24).collect();
    // 0 and 12 are across `dir`; then the nearest to them.
    steps.sort_by_key(|&k| {
        let m = k % 12;
        (m.min(12 - m), k)
    });
    steps
        .into_iter()
        .map(|k| {
            let a = base + (k as f64 * 15.0).to_radians();
            [a.cos(), a.sin()]
        })
        .collect()
}

/// Parts of `held` (material the obstacles hold in between them along the split's direction) that each slide
/// on free of the obstacles in a direction of their own: every piece takes what is free in the direction that
/// frees most of it, up to six times. Returns the parts and the area no direction frees, mm².
fn free_parts(held: Region, holes: &Region, dir: P2, len: f64) -> (Vec<Region>, f64) {
    let dirs = slide_directions(dir);
    let mut blocked: Vec<Option<Region>> = vec![None; dirs.len()];
    let mut out = Vec::new();
    let mut lost = 0.0;
    for shape in held {
        let mut rest = vec![shape];
        for _ in 0..6 {
            let total = region::area(&rest);
            if total < SLIVER_MM2 {
                break;
            }
            let mut best: Option<(f64, usize, Region)> = None;
            for (k, v) in dirs.iter().enumerate() {
                // A point is stopped going along `v` when an obstacle lies ahead of it.
                let stop =
                    blocked[k].get_or_insert_with(|| split::sweep(holes, [-v[0], -v[1]], len));
                let free = region::difference(&rest, stop);
                let fa = region::area(&free);
                if best.as_ref().is_none_or(|b| fa > b.0 + 0.5) {
                    best = Some((fa, k, free));
                }
                if fa >= total - 0.5 {
                    break;
                }
            }
            let Some((fa, k, free)) = best else { break };
            if fa < 0.5 {
                break;
            }
            out.push(free);
            if let Some(stop) = &blocked[k] {
                rest = region::intersection(&rest, stop);
            }
        }
        lost += region::area(&rest);
    }
    (out, lost)
}

/// The labels' letters: `a` to `z`, then `aa`, `ab`, ...
fn letters(mut k: usize) -> String {
    let mut s = Vec::new();
    loop {
        s.push(b'a' + (k % 26) as u8);
        if k < 26 {
            break;
        }
        k = k / 26 - 1;
    }
    s.reverse();
    String::from_utf8(s).unwrap_or_default()
}

fn make_parts(rib: &mut Rib, warnings: &mut Vec<Warning>) {
    let holes = holes_of(rib);
    let reach = reach(rib);
    let (mut a, mut b) = split::halves(&rib.full, &holes, &rib.split, reach);
    let mut held_parts = Vec::new();
    let mut lost = 0.0;
    // What stops each half (a slides off along `dir`, b against it), where the halves part at the obstacles.
    let mut stops: Option<(Region, Region)> = None;
    if !rib.split.straight {
        let d = rib.split.dir;
        let stop_a = split::sweep(&holes, [-d[0], -d[1]], 4.0 * reach);
        let stop_b = split::sweep(&holes, d, 4.0 * reach);
        // Half b slides off against `dir`; what an obstacle holds from that side is held between two of them
        // (half a took everything free on its side) and goes on in parts of its own.
        // (And anything of a that an obstacle would stop, which only the rounding of its columns' edges can
        // leave there.)
        let held = region::union(
            &region::intersection(&b, &stop_b),
            &region::intersection(&a, &stop_a),
        );
        a = region::difference(&a, &stop_a);
        b = region::difference(&b, &stop_b);
        if region::area(&held) > 0.5 {
            let (free, stuck) = free_parts(held, &holes, d, 4.0 * reach);
            held_parts = free;
            lost = stuck;
        }
        stops = Some((stop_a, stop_b));
    }
    // A scrap that came off a half (a tongue whose root a slot took) goes to the other half it touches, if
    // nothing stops it sliding on with that half.
    let (stop_a, stop_b) = match &stops {
        Some((x, y)) => (Some(x), Some(y)),
        None => (None, None),
    };
    let (a, b) = give_scraps(a, b, stop_b);
    let (b, a) = give_scraps(b, a, stop_a);
    let mut groups = vec![a, b];
    groups.extend(held_parts);
    // What no direction frees is left out, as the pockets the mold closes in are: it could not be put in
    // place. Only when that is a large share of the rib is it worth a word.
    let area = region::area(&rib.full);
    if lost > LOST_SHARE * area {
        warnings.push(Warning::for_piece(
            "rib-not-slidable",
            &format!("{}a", rib.name),
            format!(
                "{lost:.0} mm² of rib {} ({:.0} %) lies between parts of the mold where no part could slide in, and is left out; move the rib",
                rib.name,
                100.0 * lost / area
            ),
        ));
    }
    let mut parts = Vec::new();
    // Parts whose neck the strengthening could not be sure of.
    let mut unsure = Vec::new();
    let mut dropped = 0;
    for group in groups {
        let mut shapes: Vec<(Vec<Vec<P2>>, bool)> = Vec::new();
        for (shape, strong) in strengthen(group) {
            for s in simple_shapes(vec![shape], &mut dropped) {
                shapes.push((s, strong));
            }
        }
        shapes.sort_by(|x, y| {
            region::area(&vec![y.0.clone()]).total_cmp(&region::area(&vec![x.0.clone()]))
        });
        for (shape, strong) in shapes {
            unsure.push(!strong);
            parts.push(RibPart {
                label: format!("{}{}", rib.name, letters(parts.len())),
                contours: shape,
            });
        }
    }
    if dropped > 0 {
        warnings.push(Warning::new(
            "rib-degenerate",
            format!(
                "rib {}: {dropped} piece(s) thinner than {:.1} mm (too thin to cut) were left out; move the rib or make the border wider (rib_border)",
                rib.name,
                2.0 * OPEN_MM
            ),
        ));
    }
    for (part, _) in parts.iter().zip(&unsure).filter(|(_, &u)| u) {
        if weak(&part.contours) {
            warnings.push(Warning::for_piece(
                "rib-too-weak",
                &part.label,
                format!(
                    "rib part {} has a neck narrower than {MIN_LIGAMENT_MM} mm; make the border wider (rib_border) or move the rib",
                    part.label
                ),
            ));
        }
    }
    rib.parts = parts;
}

/// Whether a part has a neck narrower than [`MIN_LIGAMENT_MM`]: shrunk by half that, it falls apart.
pub fn weak(contours: &[Vec<P2>]) -> bool {
    region::offset_coarse(&vec![contours.to_vec()], -MIN_LIGAMENT_MM / 2.0).len() != 1
}

/// A rib that loses more than this share of its area because no part could slide in there is warned about.
const LOST_SHARE: f64 = 0.1;
/// Rib parts smaller than this are left out: slivers that hold nothing, mm².
const SLIVER_MM2: f64 = 150.0;
/// A small part no wider than twice this anywhere is a fragment (a strip a slot or the split cut off), mm.
const FRAGMENT_HALF_WIDTH_MM: f64 = 3.0;
/// Parts smaller than this may be fragments, mm².
const FRAGMENT_MM2: f64 = 400.0;

/// Whether a shape is too small to keep: a sliver, or a small narrow strip that holds nothing.
fn fragment(s: &[Vec<P2>]) -> bool {
    let one = vec![s.to_vec()];
    let area = region::area(&one);
    area < SLIVER_MM2
        || (area < FRAGMENT_MM2 && region::offset_coarse(&one, -FRAGMENT_HALF_WIDTH_MM).is_empty())
}

/// Radius of the opening that makes parts strong: every feature narrower than twice this goes, mm.
const STRENGTH_MM: f64 = MIN_LIGAMENT_MM / 2.0 + 0.1;
/// Gap left between two parts parted at a neck, mm.
const KERF_MM: f64 = 0.5;

/// The shapes of a region made strong: opened by [`STRENGTH_MM`] (spikes, wedge tips and strips narrower than
/// a neck may be cut off; corners rounded), parted at the necks where it would fall apart so (each piece a
/// part of its own, [`KERF_MM`] from the others), slivers and small strips ([`fragment`]) left out.
fn strengthen(r: Region) -> Vec<(Vec<Vec<P2>>, bool)> {
    let mut out = Vec::new();
    // Each shape with its depth of parting and whether it is open already (a core grown back, which the
    // opening would give back as it is: a shape grown by a disc is its own opening by that disc).
    let mut todo: Vec<(Vec<Vec<P2>>, u32, bool)> = r.into_iter().map(|s| (s, 0, false)).collect();
    while let Some((shape, depth, open)) = todo.pop() {
        let one = vec![shape];
        if region::area(&one) < SLIVER_MM2 {
            continue;
        }
        if open {
            // Its one core grown back: strong.
            out.extend(one.into_iter().filter(|s| !fragment(s)).map(|s| (s, true)));
            continue;
        }
        let mut cores = region::offset_coarse(&one, -STRENGTH_MM);
        if cores.len() <= 1 || depth >= 3 {
            // One core grown back has no neck narrower than twice STRENGTH_MM; several (given up on) may.
            let strong = cores.len() <= 1;
            out.extend(
                region::offset_coarse(&cores, STRENGTH_MM)
                    .into_iter()
                    .filter(|s| !fragment(s))
                    .map(|s| (s, strong)),
            );
            continue;
        }
        // Parted at the necks: the largest piece first, each later one kept clear of those before.
        cores.sort_by(|x, y| {
            region::area(&vec![y.clone()]).total_cmp(&region::area(&vec![x.clone()]))
        });
        let mut taken: Region = Vec::new();
        for c in cores {
            let mut piece = region::offset_coarse(&vec![c], STRENGTH_MM);
            // The first piece is a core grown back; a later one is cut clear of those before, which may leave
            // new necks, so it is opened again.
            let open = taken.is_empty();
            if !open {
                piece = region::difference(&piece, &region::offset_coarse(&taken, KERF_MM));
            }
            taken = region::union(&taken, &piece);
            todo.extend(piece.into_iter().map(|s| (s, depth + 1, open)));
        }
    }
    out
}

/// Radius of the closing and opening that mend a shape that pinches, mm: cracks and necks thinner than twice
/// this go.
const OPEN_MM: f64 = 0.1;

/// The shapes of a half as simple polygons that keep [`simple::CLEARANCE_MM`] from themselves and each other.
/// Specks and spikes below [`simple::MAX_LOBE_MM`] are cut off; a shape that pinches (a crack or neck of no
/// width, a hole touching its outline) is closed and opened by [`OPEN_MM`] (grown by it, shrunk by twice it,
/// grown again), which fills such cracks and parts it at such necks; what still is not simple, or vanishes,
/// is counted in `dropped`.
fn simple_shapes(half: Region, dropped: &mut usize) -> Region {
    let mut out = Vec::with_capacity(half.len());
    for shape in half {
        match simple::shape(&shape) {
            Ok(s) => out.push(s),
            Err(simple::Degenerate::Vanished) => *dropped += 1,
            Err(simple::Degenerate::Pinched) => {
                // Closed (cracks of no width filled) and opened (spikes and necks of no width cut).
                let grown = region::offset(&vec![shape], OPEN_MM);
                let opened = region::offset(&region::offset(&grown, -2.0 * OPEN_MM), OPEN_MM);
                if opened.is_empty() {
                    *dropped += 1;
                }
                for s in opened {
                    match simple::shape(&s) {
                        Ok(s) => out.push(s),
                        Err(_) => *dropped += 1,
                    }
                }
            }
        }
    }
    out
}

/// Parts of `from` smaller than this go to the other half when they touch it, mm².
const SCRAP_MM2: f64 = 200.0;

fn give_scraps(from: Region, to: Region, stop: Option<&Region>) -> (Region, Region) {
    let (mut keep, mut to) = (Vec::new(), to);
    let largest = from
        .iter()
        .map(|s| region::area(&vec![s.clone()]))
        .fold(0.0, f64::max);
    for shape in from {
        let one = vec![shape];
        let area = region::area(&one);
        let free = || stop.is_none_or(|st| region::area(&region::intersection(&one, st)) < 0.5);
        if area < SCRAP_MM2 && area < largest && free() {
            let merged = region::union(&to, &one);
            if merged.len() <= to.len() {
                to = merged;
                continue;
            }
        }
        keep.extend(one);
    }
    (keep, to)
}

/// Label height range on rib parts, mm.
const LABEL_MAX_MM: f64 = 10.0;
const LABEL_MIN_MM: f64 = 3.0;

fn label_strokes(text: &str, outline: &[DVec2], holes: &[Vec<DVec2>]) -> Vec<Vec<DVec2>> {
    use crate::text::{box_fits_piece, stroke_text, text_box, Align};
    let arr = |p: &DVec2| [p.x, p.y];
    let poly: Vec<[f64; 2]> = outline.iter().map(arr).collect();
    let hs: Vec<Vec<[f64; 2]>> = holes.iter().map(|h| h.iter().map(arr).collect()).collect();
    let b = crate::geom::Aabb::of(outline.iter().copied());
    let centre = (b.min + b.max) / 2.0;
    let step = 2.0;
    let mut spots: Vec<DVec2> = Vec::new();
    let (nx, ny) = (
        (b.size().x / step) as usize + 1,
        (b.size().y / step) as usize + 1,
    );
    for i in 0..nx {
        for j in 0..ny {
            spots.push(b.min + DVec2::new(i as f64 * step, j as f64 * step));
        }
    }
    spots.sort_by(|p, q| {
        p.distance_squared(centre)
            .total_cmp(&q.distance_squared(centre))
    });
    // Places whose box reaches surely outside the outline are passed over without testing every edge.
    let mask = crate::text::OutsideMask::new(&poly, 1.0);
    let mut h = LABEL_MAX_MM;
    while h >= LABEL_MIN_MM {
        for s in &spots {
            let corners = text_box(text, arr(s), h * 1.2, 0.0, Align::Middle);
            if !mask.box_surely_not_inside(&corners) && box_fits_piece(&corners, &poly, &hs) {
                return stroke_text(text, arr(s), h, 0.0, Align::Middle)
                    .into_iter()
                    .map(|st| st.into_iter().map(|p| DVec2::new(p[0], p[1])).collect())
                    .collect();
            }
        }
        h *= 0.8;
    }
    Vec::new()
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

fn pt(p: &DVec2) -> pattern::Point2 {
    [round4(p.x), round4(p.y)]
}

/// The map from the page back to a rib's plane (`Piece::to_model`): the part was put on the page as `(u, -v)`
/// moved by `motion`, so `(u, -v) = R⁻¹ (p - shift)`.
fn page_to_plane(motion: &crate::geom::Rigid) -> [f64; 6] {
    let (c, s) = (motion.rot.x, motion.rot.y);
    let t = motion.shift;
    // Rounded (1e-9 for the turn, 1e-6 mm for the shift) so the numbers read back from the JSON exactly.
    let turn = |v: f64| (v * 1e9).round() / 1e9;
    let mm = |v: f64| (v * 1e6).round() / 1e6;
    [
        turn(c),
        turn(s),
        mm(-(c * t.x + s * t.y)),
        turn(s),
        turn(-c),
        mm(c * t.y - s * t.x),
    ]
}

/// A rib piece of a pattern as triangles where it goes in model space (for a 3D view): its outline less its
/// holes, triangulated on the page (constrained Delaunay) and taken through `to_model`. `None` for an island, or
/// a rib without `to_model` (a pattern written before it was recorded).
pub fn piece_in_model(piece: &Piece) -> Option<Vec<[pattern::Point3; 3]>> {
    use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};
    if piece.kind != PieceKind::Rib {
        return None;
    }
    let m = piece.to_model?;
    let axis = piece.axis?;
    let offset = piece.offset?;
    let (iu, iv) = slice::frame(axis);
    let ia = slice::index(axis);
    let rings: Vec<&Vec<pattern::Point2>> = std::iter::once(&piece.outline)
        .chain(piece.holes.iter())
        .filter(|r| r.len() >= 3)
        .collect();
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
    for ring in &rings {
        let mut handles = Vec::with_capacity(ring.len());
        for p in ring.iter() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return None;
            }
            handles.push(cdt.insert(Point2::new(p[0], p[1])).ok()?);
        }
        for k in 0..handles.len() {
            let (a, b) = (handles[k], handles[(k + 1) % handles.len()]);
            if a != b && cdt.can_add_constraint(a, b) {
                cdt.add_constraint(a, b);
            }
        }
    }
    let inside = |x: f64, y: f64| {
        rings
            .iter()
            .filter(|ring| {
                let mut odd = false;
                for k in 0..ring.len() {
                    let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                    if (a[1] > y) != (b[1] > y)
                        && x < a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
                    {
                        odd = !odd;
                    }
                }
                odd
            })
            .count()
            % 2
            == 1
    };
    let to_model = |x: f64, y: f64| {
        let mut q = [0.0; 3];
        q[iu] = m[0] * x + m[1] * y + m[2];
        q[iv] = m[3] * x + m[4] * y + m[5];
        q[ia] = offset;
        q
    };
    let mut out = Vec::new();
    for f in cdt.inner_faces() {
        let v = f.vertices().map(|v| v.position());
        let (cx, cy) = (
            (v[0].x + v[1].x + v[2].x) / 3.0,
            (v[0].y + v[1].y + v[2].y) / 3.0,
        );
        if inside(cx, cy) {
            out.push(v.map(|p| to_model(p.x, p.y)));
        }
    }
    Some(out)
}

/// Builds the ribs of the mesh the job asks for and adds them to the pattern: their parts packed onto pages
/// of their own after the pattern's, with cut paths for outlines and holes and the labels as draw paths.
/// `clearance` is the gap from the mesh's surface to a rib (the paper and any compensation offset), mm.
pub fn attach(
    pattern: &mut Pattern,
    mesh: &Mesh,
    settings: &Settings,
    clearance: f64,
    layout: &LayoutOptions,
) -> Result<(), LayoutError> {
    let options = RibOptions {
        clearance,
        ..RibOptions::from_settings(settings)
    };
    if options.planes.is_empty() && options.counts.iter().all(|&n| n == 0) {
        return Ok(());
    }
    let (ribs, warnings) = build(mesh, &options);
    pattern.warnings.extend(warnings);
    let mut shapes = Vec::new();
    let mut meta = Vec::new();
    for rib in &ribs {
        for part in &rib.parts {
            // The plane's (u, v) onto the page with v up.
            let to_page = |c: &Vec<P2>| {
                c.iter()
                    .map(|p| DVec2::new(p[0], -p[1]))
                    .collect::<Vec<_>>()
            };
            let mut rings = part.contours.iter().map(to_page);
            shapes.push(Shape {
                id: part.label.clone(),
                outline: rings.next().unwrap_or_default(),
                holes: rings.collect(),
                slits: Vec::new(),
                scores: Vec::new(),
                draws: Vec::new(),
                faces: Vec::new(),
                edges: Vec::new(),
                neighbours: Vec::new(),
                tabs: Vec::new(),
                edge_labels: Vec::new(),
            });
            meta.push((rib.axis, rib.offset));
        }
    }
    if shapes.is_empty() {
        return Ok(());
    }
    let mut order: Vec<usize> = (0..shapes.len()).collect();
    order.sort_by(|&a, &b| {
        shapes[b]
            .area()
            .total_cmp(&shapes[a].area())
            .then(a.cmp(&b))
    });
    let (placements, pages) = pack(&shapes, &order, layout)?;
    let first = pattern.pages;
    let mut idx: Vec<usize> = (0..shapes.len()).collect();
    idx.sort_by_key(|&i| (placements[i].page, i));
    for i in idx {
        let s = &mut shapes[i];
        s.transform(&placements[i].motion);
        let page = first + placements[i].page;
        if settings.labels {
            s.draws = label_strokes(&s.id, &s.outline, &s.holes);
        }
        let piece = Some(s.id.clone());
        for d in &s.draws {
            pattern.paths.push(Path {
                page,
                kind: PathKind::Draw,
                piece: piece.clone(),
                closed: false,
                points: d.iter().map(pt).collect(),
            });
        }
        for ring in s.holes.iter().chain(std::iter::once(&s.outline)) {
            pattern.paths.push(Path {
                page,
                kind: PathKind::Cut,
                piece: piece.clone(),
                closed: true,
                points: ring.iter().map(pt).collect(),
            });
        }
        pattern.pieces.push(Piece {
            id: s.id.clone(),
            kind: PieceKind::Rib,
            page,
            outline: s.outline.iter().map(pt).collect(),
            holes: s.holes.iter().map(|h| h.iter().map(pt).collect()).collect(),
            faces: Vec::new(),
            edges: Vec::new(),
            axis: Some(meta[i].0),
            offset: Some((meta[i].1 * 1e6).round() / 1e6),
            to_model: Some(page_to_plane(&placements[i].motion)),
            label: Some(s.id.clone()),
            material: Some(settings.rib_material.clone()),
        });
    }
    pattern.pages = first + pages;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shape_with_a_crack_of_no_width_is_mended_not_dropped() {
        // A 20 mm square with a cut 5 mm deep and 0.01 µm wide into its bottom edge.
        let c = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 5.0],
            [10.000_01, 0.0],
            [20.0, 0.0],
            [20.0, 20.0],
            [0.0, 20.0],
        ];
        assert_eq!(
            simple::shape(std::slice::from_ref(&c)),
            Err(simple::Degenerate::Pinched)
        );
        let mut dropped = 0;
        let out = simple_shapes(vec![vec![c]], &mut dropped);
        assert_eq!((out.len(), dropped), (1, 0));
        assert!(simple::shape(&out[0]).is_ok());
        // Only the corners are rounded (by 0.1 mm).
        assert!(
            (region::area(&out) - 400.0).abs() < 0.05,
            "{}",
            region::area(&out)
        );
    }

    #[test]
    fn a_shape_pinched_to_a_point_is_parted_into_two() {
        // Two 10 mm squares whose corners meet within 0.1 µm, as one contour.
        let c = vec![
            [0.0, 0.0],
            [10.0, 0.0],
            [10.0, 10.0],
            [20.0, 10.0],
            [20.0, 20.0],
            [10.0, 20.0],
            [10.000_1, 10.0],
            [0.0, 10.0],
        ];
        let mut dropped = 0;
        let out = simple_shapes(vec![vec![c]], &mut dropped);
        assert_eq!((out.len(), dropped), (2, 0));
        for s in &out {
            assert!((region::area(&vec![s.clone()]) - 100.0).abs() < 0.1);
            assert!(simple::shape(s).is_ok());
        }
    }
}
