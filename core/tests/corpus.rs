//! Real models at default settings: every model of `../shared/meshes/real/` and `../shared/meshes/` (fitted to
//! 150 mm, as a maker would) and the examples (as they are), on A4 and on the Cameo's 12 × 12 in sheet, with glue
//! tabs and with `joint: auto`, give a pattern that passes [`validate::check`] as read back from its JSON file
//! (the rounded numbers as written), with no weak or unslidable ribs, and whose closed cuts stay simple and
//! apart on the grids of a Cameo (0.05 mm) and of a GRBL laser (0.001 mm) as the drivers send them
//! ([`Plan::snapped`]).
//!
//! The real models are also run at their full resolution (`detail: as_modelled`, A4, glue tabs): valid too. Three
//! of them (`NOT_YET_ON_THE_CAMEO_GRID_AS_MODELLED`) keep a few meetings on the Cameo's grid there; the test
//! fails if one of them loses them, so the list is kept honest.
//!
//! CGAL's 33 test meshes (`CGAL_MESHES`, unpacked by `.ci/run` from Debian's `libcgal-demo`) go through the
//! same four runs at default settings.

use foldmold_core::pattern::Pattern;
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::settings::{Detail, Settings};
use foldmold_core::{generate, validate};
use std::path::PathBuf;

/// Models whose full-resolution patterns are valid as written and on a laser's grid but not yet on the Cameo's
/// 0.05 mm grid, where `Plan::snapped` cannot part every meeting: an island that almost closes round a region of
/// other pieces, its two copies of a seam 20–60 µm apart on either side of a channel into that region
/// (rocker-arm), two edges 3 µm apart at a point (fandisk), and ogre's sub-millimetre faces.
const NOT_YET_ON_THE_CAMEO_GRID_AS_MODELLED: [&str; 3] =
    ["fandisk.obj", "ogre.obj", "rocker-arm.obj"];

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
    problems_of(&name, &bytes, runs, base)
}

/// The problems of a model's patterns, one per run (sheet and joint), as read back from the JSON written.
fn problems_of(name: &str, bytes: &[u8], runs: &[(&str, &str)], base: &Settings) -> Vec<String> {
    let mut out = Vec::new();
    for &(sheet, joint) in runs {
        let settings = Settings {
            sheet: sheet.into(),
            joint: joint.into(),
            ..base.clone()
        };
        let generated = match generate(name, bytes, &settings) {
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

/// Both sheets with both joints.
const RUNS: [(&str, &str); 4] = [
    ("a4", "glue_tab"),
    ("a4", "auto"),
    ("cameo-12x12", "glue_tab"),
    ("cameo-12x12", "auto"),
];

/// The default settings (fitted to 150 mm when `fit`) on both sheets with both joints: no problem at all.
fn check(path: PathBuf, fit: bool) {
    let base = Settings {
        fit_size: fit.then_some(150.0),
        ..Settings::default()
    };
    let found = problems(&path, &RUNS, &base);
    assert!(found.is_empty(), "{found:#?}");
    if path.parent() == Some(real().as_path()) {
        check_as_modelled(&path);
    }
}

/// Every face as modelled, on A4 with glue tabs: valid, and on both grids but for the known exceptions.
fn check_as_modelled(path: &PathBuf) {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let base = Settings {
        fit_size: Some(150.0),
        detail: Detail::AsModelled,
        ..Settings::default()
    };
    let mut found = problems(path, &[("a4", "glue_tab")], &base);
    if NOT_YET_ON_THE_CAMEO_GRID_AS_MODELLED.contains(&name.as_str()) {
        let cameo = |p: &String| p.contains("on a 0.05 mm grid");
        assert!(
            found.iter().any(cameo),
            "{name} is valid on the Cameo's grid as modelled now: take it off NOT_YET_ON_THE_CAMEO_GRID_AS_MODELLED"
        );
        found.retain(|p| !cameo(p));
    }
    assert!(found.is_empty(), "{name} as modelled: {found:#?}");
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

/// CGAL's test meshes (Debian's `libcgal-demo`, `data/meshes`): scans, sculpts, CAD parts, an airliner with
/// T-junctions, meshes with holes and several parts. Not in this repository (their licences vary): `.ci/run`
/// installs the package and unpacks them into the directory `FOLDMOLD_CGAL_MESHES` names.
const CGAL_MESHES: [&str; 33] = [
    "ChineseDragon-10kv",
    "anchor_dense",
    "armadillo",
    "bear",
    "blade",
    "boeing",
    "bones",
    "bull",
    "bunny00",
    "cactus",
    "camel",
    "couplingdown",
    "cow",
    "dino",
    "diplodocus",
    "elephant",
    "elephant-with-holes",
    "elk",
    "fandisk_large",
    "femur",
    "hand",
    "head",
    "holes",
    "knot1",
    "lion-head",
    "man",
    "mannequin-devil",
    "mech-holes-shark",
    "mushroom",
    "pig",
    "rotor_small",
    "triceratops",
    "turbine",
];

/// An OFF file (CGAL's format) as OBJ text: the vertices, then each face's corners (1-based).
fn off_to_obj(text: &str) -> String {
    let mut lines = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty());
    let first = lines.next().expect("an OFF header");
    let mut counts: Vec<usize> = first
        .trim_start_matches(|c: char| c.is_ascii_alphabetic())
        .split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect();
    if counts.len() < 2 {
        counts = lines
            .next()
            .expect("OFF counts")
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
    }
    let (vertices, faces) = (counts[0], counts[1]);
    let mut obj = String::new();
    for _ in 0..vertices {
        let xyz: Vec<&str> = lines
            .next()
            .expect("a vertex")
            .split_whitespace()
            .take(3)
            .collect();
        obj += &format!("v {}\n", xyz.join(" "));
    }
    for _ in 0..faces {
        let f: Vec<usize> = lines
            .next()
            .expect("a face")
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        let corners: Vec<String> = f[1..=f[0]].iter().map(|i| (i + 1).to_string()).collect();
        obj += &format!("f {}\n", corners.join(" "));
    }
    obj
}

#[test]
fn cgal_test_meshes_at_default_settings() {
    use rayon::prelude::*;
    let Some(dir) = std::env::var_os("FOLDMOLD_CGAL_MESHES").map(PathBuf::from) else {
        // CI always has them (`.ci/run`); on a workstation: install libcgal-demo and run as `.ci/run` does.
        assert!(
            std::env::var_os("CI").is_none(),
            "FOLDMOLD_CGAL_MESHES is not set: .ci/run unpacks CGAL's meshes and sets it"
        );
        eprintln!("skipped: FOLDMOLD_CGAL_MESHES is not set (see .ci/run)");
        return;
    };
    let base = Settings {
        fit_size: Some(150.0),
        ..Settings::default()
    };
    let found: Vec<String> = CGAL_MESHES
        .par_iter()
        .flat_map_iter(|name| {
            let path = dir.join(format!("{name}.off"));
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            problems_of(
                &format!("{name}.obj"),
                off_to_obj(&text).as_bytes(),
                &RUNS,
                &base,
            )
        })
        .collect();
    assert!(found.is_empty(), "{found:#?}");
}
