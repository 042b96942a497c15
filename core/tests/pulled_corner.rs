//! A cube with one top corner pulled out a fraction of a millimetre unfolds into islands whose outlines do not
//! cross. Found while testing the ribs on such cubes: at the cube's right-angled corners two glue tabs touch
//! along their 45° tapers, so the outline runs out to the corner and straight back; nearly collinear after the
//! pull (and the compensation offset), the 0.1 µm rounding of the pattern made that slit cross itself.

use foldmold_core::settings::{OpenFaces, Settings};
use foldmold_core::{generate, validate};

/// A 40 mm cube whose top corner (40, 0, 40) is moved by `pull`.
fn pulled_cube(pull: [f64; 3]) -> String {
    let [x, y, z] = pull;
    format!(
        "v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv {} {} {}\nv 40 40 40\nv 0 40 40\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
        40.0 + x,
        y,
        40.0 + z
    )
}

fn problems(obj: &str, settings: &Settings) -> Vec<String> {
    let out = generate("pulled.obj", obj.as_bytes(), settings).expect("a pattern");
    validate::check(&out.pattern)
}

#[test]
fn a_cube_with_a_corner_pulled_0_3_mm_gives_islands_whose_outlines_do_not_cross() {
    let settings = Settings::default();
    for pull in [[0.3, 0.0, 0.0], [0.0, -0.3, 0.0]] {
        let found = problems(&pulled_cube(pull), &settings);
        assert!(found.is_empty(), "pulled by {pull:?}: {found:?}");
    }
    let open = Settings {
        open_faces: OpenFaces::Top,
        ..Settings::default()
    };
    let found = problems(&pulled_cube([0.0, 0.0, 0.7]), &open);
    assert!(found.is_empty(), "raised 0.7 mm, open top: {found:?}");
}

#[test]
fn cubes_pulled_by_small_amounts_every_way_give_valid_patterns() {
    let plain = Settings {
        ribs: [0, 0, 0],
        no_compensation: true,
        ..Settings::default()
    };
    let ribs_off = Settings {
        ribs: [0, 0, 0],
        ..Settings::default()
    };
    for amount in [0.01, 0.05, 0.1, 0.2, 0.45, 0.8] {
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                let mut pull = [0.0; 3];
                pull[axis] = sign * amount;
                for settings in [&plain, &ribs_off] {
                    let found = problems(&pulled_cube(pull), settings);
                    assert!(found.is_empty(), "pulled by {pull:?}: {found:?}");
                }
            }
        }
    }
}
