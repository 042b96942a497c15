//! A cube with one top corner pulled out a fraction of a millimetre unfolds into islands whose outlines do not
//! cross (found while testing the ribs on such cubes; an open bug in the unfolder, not the ribs).

use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};

#[test]
#[ignore = "open bug outside core/src/ribs: island A's outline crosses itself for a cube corner pulled 0.3 mm \
            (also 0.3 mm along y, and with --open-faces top and the corner raised 0.7 mm); see the ribfix report"]
fn a_cube_with_a_corner_pulled_0_3_mm_gives_islands_whose_outlines_do_not_cross() {
    let obj =
        "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40.3 0 40\nv 40 40 40\nv 0 40 40\n\
               f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n";
    let out = generate("pulled.obj", obj.as_bytes(), &Settings::default()).expect("a pattern");
    let problems = validate::check(&out.pattern);
    assert!(problems.is_empty(), "{problems:?}");
}
