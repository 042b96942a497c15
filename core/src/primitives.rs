//! Simple solids as polygon meshes, written as OBJ text: for tests, benchmarks and the example molds.
//!
//! Every solid is closed and wound counter-clockwise seen from outside.

use std::f64::consts::TAU;
use std::fmt::Write;

/// A polygon mesh: positions and faces (indices into positions).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Polyhedron {
    /// Vertex positions, mm.
    pub positions: Vec<[f64; 3]>,
    /// Faces as vertex index lists, counter-clockwise seen from outside.
    pub faces: Vec<Vec<usize>>,
}

impl Polyhedron {
    /// The mesh as OBJ text.
    pub fn to_obj(&self, comment: &str) -> String {
        let mut s = String::new();
        for line in comment.lines() {
            let _ = writeln!(s, "# {line}");
        }
        for p in &self.positions {
            let _ = writeln!(s, "v {} {} {}", fmt(p[0]), fmt(p[1]), fmt(p[2]));
        }
        for f in &self.faces {
            let idx: Vec<String> = f.iter().map(|i| (i + 1).to_string()).collect();
            let _ = writeln!(s, "f {}", idx.join(" "));
        }
        s
    }

    fn add(&mut self, p: [f64; 3]) -> usize {
        self.positions.push(p);
        self.positions.len() - 1
    }

    /// Adds a ring of points; returns the index of its first point.
    fn ring(&mut self, points: impl IntoIterator<Item = [f64; 3]>) -> usize {
        let start = self.positions.len();
        self.positions.extend(points);
        start
    }

    /// Quads between two rings of `n` points (ring `a` below `b` for an outward wall when `outward`).
    fn band(&mut self, a: usize, b: usize, n: usize, outward: bool) {
        for i in 0..n {
            let j = (i + 1) % n;
            if outward {
                self.faces.push(vec![a + i, a + j, b + j, b + i]);
            } else {
                self.faces.push(vec![a + i, b + i, b + j, a + j]);
            }
        }
    }

    /// A polygon over a ring, facing up (`true`) or down.
    fn cap(&mut self, a: usize, n: usize, up: bool) {
        let mut f: Vec<usize> = (a..a + n).collect();
        if !up {
            f.reverse();
        }
        self.faces.push(f);
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The signed volume (positive when the faces wind counter-clockwise seen from outside).
    pub fn signed_volume(&self) -> f64 {
        let p = |i: usize| glam::DVec3::from(self.positions[i]);
        self.faces
            .iter()
            .map(|f| {
                (1..f.len() - 1)
                    .map(|k| p(f[0]).dot(p(f[k]).cross(p(f[k + 1]))))
                    .sum::<f64>()
                    / 6.0
            })
            .sum()
    }

    /// Turns every face round when the solid is wound inside out.
    fn outward(mut self) -> Self {
        if self.signed_volume() < 0.0 {
            self.faces.iter_mut().for_each(|f| f.reverse());
        }
        self
    }
}

fn fmt(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}

fn circle(r: f64, z: f64, n: usize, phase: f64) -> impl Iterator<Item = [f64; 3]> {
    (0..n).map(move |i| {
        let a = phase + TAU * i as f64 / n as f64;
        [r * a.cos(), r * a.sin(), z]
    })
}

/// A cube of side `s` with one corner at the origin.
pub fn cube(s: f64) -> Polyhedron {
    let mut m = Polyhedron::default();
    let b = m.ring([[0.0, 0.0, 0.0], [s, 0.0, 0.0], [s, s, 0.0], [0.0, s, 0.0]]);
    let t = m.ring([[0.0, 0.0, s], [s, 0.0, s], [s, s, s], [0.0, s, s]]);
    m.cap(b, 4, false);
    m.cap(t, 4, true);
    m.band(b, t, 4, true);
    m
}

/// A regular tetrahedron with edges of length `s`.
pub fn tetrahedron(s: f64) -> Polyhedron {
    let h = s * (2.0f64 / 3.0).sqrt();
    let r = s / 3.0f64.sqrt();
    let mut m = Polyhedron::default();
    let b = m.ring(circle(r, 0.0, 3, 0.0));
    let top = m.add([0.0, 0.0, h]);
    m.cap(b, 3, false);
    for i in 0..3 {
        m.faces.push(vec![b + i, b + (i + 1) % 3, top]);
    }
    m
}

/// A cylinder of radius `r` and height `h` with `n` sides and `n`-gon caps.
pub fn cylinder(r: f64, h: f64, n: usize) -> Polyhedron {
    frustum(r, r, h, n)
}

/// A cone frustum: bottom radius `r0`, top radius `r1`, height `h`, `n` sides.
pub fn frustum(r0: f64, r1: f64, h: f64, n: usize) -> Polyhedron {
    let mut m = Polyhedron::default();
    let b = m.ring(circle(r0, 0.0, n, 0.0));
    let t = m.ring(circle(r1, h, n, 0.0));
    m.cap(b, n, false);
    m.cap(t, n, true);
    m.band(b, t, n, true);
    m
}

/// A cone of base radius `r`, height `h`, `n` sides.
pub fn cone(r: f64, h: f64, n: usize) -> Polyhedron {
    let mut m = Polyhedron::default();
    let b = m.ring(circle(r, 0.0, n, 0.0));
    let top = m.add([0.0, 0.0, h]);
    m.cap(b, n, false);
    for i in 0..n {
        m.faces.push(vec![b + i, b + (i + 1) % n, top]);
    }
    m
}

/// A UV sphere of radius `r` with `seg` segments around and `rings` rings from pole to pole.
pub fn uv_sphere(r: f64, seg: usize, rings: usize) -> Polyhedron {
    let mut m = Polyhedron::default();
    let south = m.add([0.0, 0.0, -r]);
    let mut starts = Vec::new();
    for k in 1..rings {
        let phi = std::f64::consts::PI * k as f64 / rings as f64;
        starts.push(m.ring(circle(r * phi.sin(), -r * phi.cos(), seg, 0.0)));
    }
    let north = m.add([0.0, 0.0, r]);
    for i in 0..seg {
        m.faces
            .push(vec![south, starts[0] + (i + 1) % seg, starts[0] + i]);
    }
    for w in starts.windows(2) {
        m.band(w[0], w[1], seg, true);
    }
    let last = starts[starts.len() - 1];
    for i in 0..seg {
        m.faces.push(vec![last + i, last + (i + 1) % seg, north]);
    }
    m
}

/// A torus: ring radius `big`, tube radius `small`, `n` segments around the ring, `k` around the tube.
pub fn torus(big: f64, small: f64, n: usize, k: usize) -> Polyhedron {
    let mut m = Polyhedron::default();
    for i in 0..n {
        let a = TAU * i as f64 / n as f64;
        for j in 0..k {
            let b = TAU * j as f64 / k as f64;
            let r = big + small * b.cos();
            m.positions
                .push([r * a.cos(), r * a.sin(), small * b.sin()]);
        }
    }
    for i in 0..n {
        for j in 0..k {
            let (i1, j1) = ((i + 1) % n, (j + 1) % k);
            m.faces
                .push(vec![i * k + j, i1 * k + j, i1 * k + j1, i * k + j1]);
        }
    }
    m
}

/// A hollow vessel: outer wall from radius `r0` at the bottom to `r1` at the top, height `h`, wall and floor
/// thickness `wall`, `n` sides. The cavity to cast is the vessel itself (a cup, a pot).
pub fn vessel(r0: f64, r1: f64, h: f64, wall: f64, n: usize, phase: f64) -> Polyhedron {
    let mut m = Polyhedron::default();
    let slope = (r1 - r0) / h;
    let ob = m.ring(circle(r0, 0.0, n, phase));
    let ot = m.ring(circle(r1, h, n, phase));
    let ib = m.ring(circle(r0 + slope * wall - wall, wall, n, phase));
    let it = m.ring(circle(r1 - wall, h, n, phase));
    m.cap(ob, n, false);
    m.band(ob, ot, n, true);
    // The rim: an annulus of quads between the outer and inner top rings, facing up.
    for i in 0..n {
        let j = (i + 1) % n;
        m.faces.push(vec![ot + i, ot + j, it + j, it + i]);
    }
    m.band(ib, it, n, false);
    m.cap(ib, n, true);
    m
}

/// The paper's ice cup: 73 mm across, 76 mm high, a 10 mm wall, hollow inside; 48 sides.
pub fn cup() -> Polyhedron {
    vessel(36.5, 36.5, 76.0, 10.0, 48, 0.0)
}

/// The paper's planter: an angular, flared, hollow octagonal pot about 180 mm across and 190 mm high.
pub fn planter() -> Polyhedron {
    vessel(65.0, 90.0, 190.0, 12.0, 8, TAU / 16.0)
}

/// The paper's kitchen grip: a bent, rounded sleeve about 170 × 110 × 100 mm, open at both ends.
pub fn grip() -> Polyhedron {
    // A rounded-rectangle section swept along an arc; the sleeve has an outer and an inner skin joined at the ends.
    let (n_path, n_sec) = (24usize, 24usize);
    let (bend_r, sweep) = (120.0, 1.3); // path radius, swept angle in radians
    let section = |scale: f64| -> Vec<[f64; 2]> {
        (0..n_sec)
            .map(|j| {
                let t = TAU * j as f64 / n_sec as f64;
                // A superellipse: rounded rectangle 100 × 100 mm outside.
                let (c, s) = (t.cos(), t.sin());
                let e = 0.5;
                [
                    scale * 50.0 * c.signum() * c.abs().powf(e),
                    scale * 50.0 * s.signum() * s.abs().powf(e),
                ]
            })
            .collect()
    };
    let mut m = Polyhedron::default();
    let mut outer = Vec::new();
    let mut inner = Vec::new();
    for skin in [1.0, 0.8] {
        let sec = section(skin);
        for i in 0..=n_path {
            let a = -sweep / 2.0 + sweep * i as f64 / n_path as f64;
            let ring = sec.iter().map(|q| {
                let r = bend_r + q[0];
                [r * a.sin(), bend_r - r * a.cos(), q[1]]
            });
            let start = m.ring(ring);
            if skin == 1.0 {
                outer.push(start)
            } else {
                inner.push(start)
            }
        }
    }
    for i in 0..n_path {
        m.band(outer[i], outer[i + 1], n_sec, true);
        m.band(inner[i], inner[i + 1], n_sec, false);
    }
    // End rings join the skins.
    for (o, inn, start) in [
        (outer[0], inner[0], true),
        (outer[n_path], inner[n_path], false),
    ] {
        for j in 0..n_sec {
            let k = (j + 1) % n_sec;
            if start {
                m.faces.push(vec![o + j, inn + j, inn + k, o + k]);
            } else {
                m.faces.push(vec![o + j, o + k, inn + k, inn + j]);
            }
        }
    }
    m.outward()
}

/// A closed triangle mesh of `2 × seg × (rings − 1)` faces that looks like a rough scan rather than a primitive: a
/// lumpy, stretched blob (a body with a few limb-like bumps) whose triangles vary in size and shape, with a little
/// radial noise. `scan_blob(seed, 58, 51)` is the 5,800-face `scan-5800` of the benchmarks.
///
/// It is a triangulated UV sphere (`seg` segments, `rings` rings) whose grid is warped (ring spacing varies 4:1,
/// segment spacing 2:1), jittered by up to 0.35 of a cell, split along pseudo-random diagonals, and pushed out along
/// each direction by a smooth positive radius function. The radius is a function of direction, so the surface is
/// star-shaped around the origin and cannot cross itself. Deterministic for a given `seed`.
pub fn scan_blob(seed: u64, seg: usize, rings: usize) -> Polyhedron {
    use std::f64::consts::PI;
    let (seg, rings) = (seg.max(3), rings.max(3));
    let mut rng = SplitMix(seed);
    // Bumps: (unit direction, height relative to the radius, angular width).
    let bumps: Vec<([f64; 3], f64, f64)> = (0..9)
        .map(|_| {
            let z = rng.range(-1.0, 1.0);
            let a = rng.range(0.0, TAU);
            let s = (1.0 - z * z).sqrt();
            (
                [s * a.cos(), s * a.sin(), z],
                rng.range(0.08, 0.45),
                rng.range(0.05, 0.3),
            )
        })
        .collect();
    let radius = |d: [f64; 3], noise: f64| {
        let lump: f64 = bumps
            .iter()
            .map(|(c, h, w)| {
                let cos = d[0] * c[0] + d[1] * c[1] + d[2] * c[2];
                h * (-(1.0 - cos) / w).exp()
            })
            .sum();
        60.0 * (1.0 + lump) * (1.0 + noise)
    };
    let mut m = Polyhedron::default();
    let mut point = |theta: f64, phi: f64, noise: f64| {
        let d = [phi.sin() * theta.cos(), phi.sin() * theta.sin(), -phi.cos()];
        let r = radius(d, noise);
        // Stretched like a body: longer along x, flatter along z.
        m.positions.push([1.5 * r * d[0], r * d[1], 0.8 * r * d[2]]);
        m.positions.len() - 1
    };
    let south = point(0.0, 0.0, 0.0);
    let mut grid = Vec::with_capacity(rings - 1);
    for k in 1..rings {
        let row: Vec<usize> = (0..seg)
            .map(|i| {
                let v = (k as f64 + rng.range(-0.35, 0.35)) / rings as f64 * PI;
                let phi = v - 0.3 * (2.0 * v).sin();
                let u = (i as f64 + rng.range(-0.35, 0.35)) / seg as f64 * TAU;
                let theta = u + 0.35 * u.sin() + 0.3 * phi.sin();
                point(theta, phi, rng.range(-0.01, 0.01))
            })
            .collect();
        grid.push(row);
    }
    let north = point(0.0, PI, 0.0);
    let (first, last) = (&grid[0], &grid[rings - 2]);
    for i in 0..seg {
        m.faces.push(vec![south, first[(i + 1) % seg], first[i]]);
        m.faces.push(vec![last[i], last[(i + 1) % seg], north]);
    }
    for w in grid.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for i in 0..seg {
            let j = (i + 1) % seg;
            if rng.next() & 1 == 0 {
                m.faces.push(vec![a[i], a[j], b[j]]);
                m.faces.push(vec![a[i], b[j], b[i]]);
            } else {
                m.faces.push(vec![a[i], a[j], b[i]]);
                m.faces.push(vec![a[j], b[j], b[i]]);
            }
        }
    }
    m
}

/// SplitMix64: a tiny seeded generator, so the meshes are the same on every machine and run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in `lo..hi`.
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod scan_tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn scan_blob_is_a_closed_consistently_wound_5800_triangle_mesh() {
        let m = scan_blob(0x5eed_f01d, 58, 51);
        assert_eq!(m.face_count(), 5800);
        assert!(m.faces.iter().all(|f| f.len() == 3));
        // Every directed edge appears once and its reverse once: closed, manifold, consistently wound.
        let mut directed = BTreeMap::new();
        for f in &m.faces {
            for k in 0..3 {
                *directed.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "edge {a}-{b} used {n} times in one direction");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}-{b} has no mate");
        }
        assert!(m.signed_volume() > 0.0, "wound inward");
    }

    #[test]
    fn scan_blob_triangles_vary_in_size_and_none_is_degenerate() {
        let m = scan_blob(0x5eed_f01d, 58, 51);
        let mut areas: Vec<f64> = m
            .faces
            .iter()
            .map(|f| {
                let [a, b, c] = [m.positions[f[0]], m.positions[f[1]], m.positions[f[2]]];
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
            })
            .collect();
        areas.sort_by(f64::total_cmp);
        let (p5, p95) = (areas[areas.len() / 20], areas[areas.len() * 19 / 20]);
        assert!(areas[0] > 1e-3, "smallest triangle {} mm²", areas[0]);
        assert!(p95 / p5 > 20.0, "sizes too uniform: p5 {p5}, p95 {p95}");
    }

    #[test]
    fn scan_blob_is_the_same_for_the_same_seed() {
        assert_eq!(scan_blob(7, 58, 51), scan_blob(7, 58, 51));
        assert_ne!(
            scan_blob(7, 58, 51).positions,
            scan_blob(8, 58, 51).positions
        );
    }
}
