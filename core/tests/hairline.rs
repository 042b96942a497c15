//! Islands whose boundary runs back along itself with no paper between: cut once, as a slit, and written as
//! simple polygons. Found on CGAL's anchor (the island round the anchor's eye is cut open along one seam, and
//! its boundary walked out and back along it) and on a CAD airliner with T-junctions (one face's long edge
//! against a row of shorter edges it is not joined to): the outline passed the line twice, and the two passes
//! crossed once written to 0.1 µm.

use foldmold_core::pattern::{PathKind, Pattern};
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};

/// Generates, writes the JSON, reads it back and checks it: the problems, and the pattern as read.
fn written(name: &str, obj: &str, settings: &Settings) -> (Vec<String>, Pattern) {
    let out = generate(name, obj.as_bytes(), settings).expect("a pattern");
    let mut json = Vec::new();
    out.pattern.write_json(&mut json).expect("written");
    let back = Pattern::from_json(std::str::from_utf8(&json).expect("utf-8")).expect("read back");
    (validate::check(&back), back)
}

/// A washer of `n` quads between radii 10 and 20 mm (an open mesh with two borders), raised into a cone so
/// shallow (1 in 1,000) that it unfolds round to within a tenth of a micrometre of closing: the unfolder must
/// cut it open at one seam, and the seam's two sides lie along each other.
fn washer(n: usize) -> String {
    let mut s = String::new();
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        let (c, d) = (a.cos(), a.sin());
        s += &format!(
            "v {} {} 0.01\nv {} {} 0.02\n",
            10.0 * c,
            10.0 * d,
            20.0 * c,
            20.0 * d
        );
    }
    for k in 0..n {
        let (i, j) = (2 * k + 1, 2 * ((k + 1) % n) + 1);
        s += &format!("f {} {} {} {}\n", i, j, j + 1, i + 1);
    }
    s
}

/// A flat plate with a crack: the lower strip (0..10 × 0..2) is one quad whose top edge meets, not joined,
/// the bottoms of three 1 mm quads above it (0..3 × 2..5); the two halves are joined only at the left, by a
/// strip 2 mm wide (−2..0), so both sides of the crack lie in one flat island.
fn cracked_plate() -> String {
    let v = [
        (0.0, 0.0),  // 1
        (10.0, 0.0), // 2
        (10.0, 2.0), // 3
        (0.0, 2.0),  // 4
        (1.0, 2.0),  // 5
        (2.0, 2.0),  // 6
        (3.0, 2.0),  // 7
        (0.0, 5.0),  // 8
        (1.0, 5.0),  // 9
        (2.0, 5.0),  // 10
        (3.0, 5.0),  // 11
        (-2.0, 0.0), // 12
        (-2.0, 2.0), // 13
        (-2.0, 5.0), // 14
    ];
    let mut s: String = v
        .iter()
        .map(|(x, y)| format!("v {} {} 0\n", x * 10.0, y * 10.0))
        .collect();
    // Lower strip, the three upper quads, and the left strip (below and above y = 2) joining them.
    s += "f 1 2 3 4\nf 4 5 9 8\nf 5 6 10 9\nf 6 7 11 10\nf 12 1 4 13\nf 13 4 8 14\n";
    s
}

fn bare() -> Settings {
    Settings {
        ribs: [0, 0, 0],
        no_compensation: true,
        ..Settings::default()
    }
}

#[test]
fn a_washer_cut_open_at_one_seam_is_an_outline_a_hole_and_a_slit() {
    for settings in [bare(), Settings::default()] {
        let (problems, p) = written("washer.obj", &washer(24), &settings);
        assert!(problems.is_empty(), "{problems:?}");
        let islands: Vec<_> = p.pieces.iter().filter(|x| !x.faces.is_empty()).collect();
        assert_eq!(islands.len(), 1, "the flat washer is one island");
        let piece = islands[0];
        assert_eq!(
            piece.holes.len(),
            1,
            "the washer's eye is a hole of its piece"
        );
        // The seam it was cut open at is cut once, as an open path of that piece, about 10 mm long.
        let slits: Vec<_> = p
            .paths
            .iter()
            .filter(|x| {
                x.piece.as_deref() == Some(piece.id.as_str())
                    && !x.closed
                    && x.kind == PathKind::Cut
            })
            .collect();
        assert_eq!(slits.len(), 1, "{slits:?}");
        let s = &slits[0].points;
        let (a, b) = (s[0], s[s.len() - 1]);
        let len = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        assert!((len - 10.0).abs() < 0.01, "the slit is {len} mm long");
    }
    // Cut once, not out and back: the two circles (about 188 mm with 24 sides) and the 10 mm seam.
    let (_, p) = written("washer.obj", &washer(24), &bare());
    let cut: f64 = p
        .paths
        .iter()
        .filter(|x| x.kind == PathKind::Cut)
        .map(|x| {
            let n = x.points.len();
            let ends = if x.closed { n } else { n - 1 };
            (0..ends)
                .map(|i| {
                    let (a, b) = (x.points[i], x.points[(i + 1) % n]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
                })
                .sum::<f64>()
        })
        .sum();
    let circles = 24.0 * 2.0 * (10.0 + 20.0) * (std::f64::consts::PI / 24.0).sin();
    assert!((cut - circles - 10.0).abs() < 0.05, "cut {cut} mm");
}

#[test]
fn a_crack_along_a_t_junction_is_cut_once() {
    let (problems, p) = written("plate.obj", &cracked_plate(), &bare());
    assert!(problems.is_empty(), "{problems:?}");
    let island = p
        .pieces
        .iter()
        .find(|x| !x.faces.is_empty())
        .expect("an island");
    assert!(island.holes.is_empty());
    let slits: Vec<_> = p
        .paths
        .iter()
        .filter(|x| {
            x.piece.as_deref() == Some(island.id.as_str()) && !x.closed && x.kind == PathKind::Cut
        })
        .collect();
    // The crack is 30 mm long (the three upper quads' bottoms); the plate unfolds as it lies.
    let length: f64 = slits
        .iter()
        .flat_map(|x| x.points.windows(2))
        .map(|w| ((w[0][0] - w[1][0]).powi(2) + (w[0][1] - w[1][1]).powi(2)).sqrt())
        .sum();
    assert!(
        (length - 30.0).abs() < 0.01,
        "slits {length} mm long: {slits:?}"
    );
}
