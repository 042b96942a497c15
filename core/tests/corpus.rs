//! Real models at default settings: every model of `../shared/meshes/real/` and `../shared/meshes/` (fitted to
//! 150 mm, as a maker would) and the examples (as they are), on A4 and on the Cameo's 12 × 12 in sheet, with glue
//! tabs and with `joint: auto`, give a pattern that passes [`validate::check`] as read back from its JSON file
//! (the rounded numbers as written), with no weak or unslidable ribs, and whose closed cuts stay simple and
//! apart on the grids of a Cameo (0.05 mm) and of a GRBL laser (0.001 mm) as the drivers send them
//! ([`Plan::snapped`]).
//!
//! The real models are also run at their full resolution (`detail: as_modelled`, A4, glue tabs). Three of them
//! are not valid yet there and are listed in `NOT_YET_VALID_AS_MODELLED` with the reason; their runs still have
//! to succeed (compensation never refuses), and the test fails if one of them starts passing, so the list is
//! kept honest.

use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::settings::{Detail, Settings};
use foldmold_core::{generate, validate};
use std::path::PathBuf;

/// Models whose full-resolution patterns are not valid yet: needles of paper a few micrometres wide (ogre's
/// sub-mm faces) whose sides cross once rounded, face corners that stand a few micrometres outside an outline
/// cleaned of micrometre edges (ogre, rocker-arm), and outlines of the CAD part's long needle triangles that run
/// along themselves (fandisk). The default face resolution removes them.
const NOT_YET_VALID_AS_MODELLED: [&str; 3] = ["ogre.obj", "fandisk.obj", "rocker-arm.obj"];

fn shared() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/meshes")
}

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples")
}

/// Every problem of one model's runs (each sheet × joint), as read back from the JSON written.
fn problems(path: &PathBuf, runs: &[(&str, &str)], base: &Settings) -> Vec<String> {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::new();
    for &(sheet, joint) in runs {
        let settings = Settings {
            sheet: sheet.into(),
            joint: joint.into(),
            ..base.clone()
        };
        let generated = match generate(&name, &bytes, &settings) {
            Ok(g) => g,
            Err(e) => {
                out.push(format!("{name} {sheet} {joint}: refused: {e}"));
                continue;
            }
        };
        let mut json = Vec::new();
        generated.pattern.write_json(&mut json).unwrap();
        let back = Pattern::from_json(std::str::from_utf8(&json).unwrap()).unwrap();
        for p in validate::check(&back).into_iter().take(5) {
            out.push(format!("{name} {sheet} {joint}: {p}"));
        }
        // As a Cameo (0.05 mm steps) and a GRBL laser (three decimals) are sent it.
        for plan in Plan::build_all(&back, &PlanOptions::default()) {
            for step in [0.05, 0.001] {
                let (_, faults) = plan.snapped(step);
                if faults > 0 {
                    out.push(format!(
                        "{name} {sheet} {joint}: sheet {}: {faults} fault(s) on a {step} mm grid",
                        plan.page
                    ));
                }
            }
        }
        for w in &back.warnings {
            if w.code == "rib-too-weak" || w.code == "rib-not-slidable" {
                out.push(format!(
                    "{name} {sheet} {joint}: warning {}: {}",
                    w.code, w.message
                ));
            }
        }
    }
    out
}

/// The default settings (fitted to 150 mm when `fit`) on both sheets with both joints: no problem at all.
fn check(path: PathBuf, fit: bool) {
    let runs = [
        ("a4", "glue_tab"),
        ("a4", "auto"),
        ("cameo-12x12", "glue_tab"),
        ("cameo-12x12", "auto"),
    ];
    let base = Settings {
        fit_size: fit.then_some(150.0),
        ..Settings::default()
    };
    let found = problems(&path, &runs, &base);
    assert!(found.is_empty(), "{found:#?}");
    if path.parent() == Some(real().as_path()) {
        check_as_modelled(&path);
    }
}

/// Every face as modelled, on A4 with glue tabs: never refused, and valid but for the known exceptions.
fn check_as_modelled(path: &PathBuf) {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let base = Settings {
        fit_size: Some(150.0),
        detail: Detail::AsModelled,
        ..Settings::default()
    };
    let found = problems(path, &[("a4", "glue_tab")], &base);
    if NOT_YET_VALID_AS_MODELLED.contains(&name.as_str()) {
        assert!(found.iter().all(|p| !p.contains("refused")), "{found:#?}");
        assert!(
            !found.is_empty(),
            "{name} is valid as modelled now: take it off NOT_YET_VALID_AS_MODELLED"
        );
    } else {
        assert!(found.is_empty(), "{name} as modelled: {found:#?}");
    }
}

macro_rules! corpus {
    ($($test:ident: $dir:ident / $file:literal, $fit:expr;)*) => {$(
        #[test]
        fn $test() {
            check($dir().join($file), $fit);
        }
    )*};
}

fn real() -> PathBuf {
    shared().join("real")
}

corpus! {
    spot_at_default_settings: real / "spot.obj", true;
    fandisk_at_default_settings: real / "fandisk.obj", true;
    rocker_arm_at_default_settings: real / "rocker-arm.obj", true;
    cheburashka_at_default_settings: real / "cheburashka.obj", true;
    homer_at_default_settings: real / "homer.obj", true;
    beetle_at_default_settings: real / "beetle.obj", true;
    ogre_at_default_settings: real / "ogre.obj", true;
    box_quad_at_default_settings: shared / "box_quad.obj", true;
    cylinder_at_default_settings: shared / "cylinder.obj", true;
    sphere_with_hole_at_default_settings: shared / "sphere_with_hole.stl", true;
    cube_quad_ascii_at_default_settings: shared / "cube_quad_ascii.ply", true;
    cube_tri_binary_at_default_settings: shared / "cube_tri_binary.ply", true;
    cup_example_as_it_is: examples / "cup.obj", false;
    grip_example_as_it_is: examples / "grip.obj", false;
    planter_example_as_it_is: examples / "planter.obj", false;
}
