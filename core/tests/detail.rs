//! The default face resolution (`Settings::detail`, `max_deviation`): fine meshes are simplified to the
//! coarsest surface within the deviation budget that unfolds into the fewest pieces, coarse ones are left
//! alone, and the material's smallest foldable face is a floor.

use foldmold_core::generate;
use foldmold_core::settings::{Detail, Settings};
use std::path::PathBuf;

fn real(name: &str) -> (String, Vec<u8>) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/meshes/real")
        .join(name);
    (name.to_string(), std::fs::read(&path).unwrap())
}

fn fitted() -> Settings {
    Settings {
        fit_size: Some(150.0),
        sheet: "a4".into(),
        ribs: [0, 0, 0],
        no_compensation: true,
        ..Settings::default()
    }
}

#[test]
fn a_scan_is_simplified_within_one_percent_of_its_size_into_fewer_pieces() {
    let (name, bytes) = real("spot.obj");
    let simplified = generate(&name, &bytes, &fitted()).unwrap();
    let full = generate(
        &name,
        &bytes,
        &Settings {
            detail: Detail::AsModelled,
            ..fitted()
        },
    )
    .unwrap();
    let r = &simplified.report;
    assert_eq!(r.simplified_from, Some(5856));
    let deviation = r.deviation_mm.unwrap();
    assert!(deviation > 0.5 && deviation <= 1.5, "{deviation}");
    assert!(r.faces < 5856 / 2, "{}", r.faces);
    assert_eq!(simplified.pattern.mesh.simplified_from, Some(5856));
    assert_eq!(full.report.faces, 5856);
    assert_eq!(full.report.simplified_from, None);
    assert!(
        r.islands * 2 < full.report.islands,
        "{} islands simplified, {} as modelled",
        r.islands,
        full.report.islands
    );
    assert!(r.islands <= 15, "{} islands", r.islands);
    // Every face as modelled: the unfolder shares small islands out among their neighbours (56 islands
    // before that at `compare-blender.sh`'s settings, where Blender's Export Paper Model makes 64).
    assert!(
        full.report.islands <= 50,
        "{} islands as modelled",
        full.report.islands
    );
}

#[test]
fn max_deviation_sets_the_budget_in_mm() {
    let (name, bytes) = real("spot.obj");
    let tight = generate(
        &name,
        &bytes,
        &Settings {
            max_deviation: Some(1.0),
            ..fitted()
        },
    )
    .unwrap();
    let coarse = generate(
        &name,
        &bytes,
        &Settings {
            detail: Detail::Coarse,
            ..fitted()
        },
    )
    .unwrap();
    assert!(tight.report.deviation_mm.unwrap() <= 1.0);
    assert!(coarse.report.deviation_mm.unwrap() <= 3.0);
    assert!(coarse.report.deviation_mm.unwrap() > 1.0);
    assert!(tight.report.faces > coarse.report.faces);
}

#[test]
fn coarse_meshes_are_left_as_they_are() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/grip.obj");
    let bytes = std::fs::read(path).unwrap();
    let g = generate("grip.obj", &bytes, &Settings::default()).unwrap();
    assert_eq!(g.report.faces, 1200);
    assert_eq!(g.report.simplified_from, None);
    assert_eq!(g.report.deviation_mm, None);
}

#[test]
fn the_material_sets_the_smallest_face() {
    // Spot at 80 mm in cardboard (faces no smaller than 8 mm): the budget (0.8 mm) would keep far smaller
    // faces, so the material's floor simplifies further and says so; at 4 mm the floor would lose the shape,
    // so it is kept and the warning says the model is too small for the material.
    let (name, bytes) = real("spot.obj");
    let small = Settings {
        fit_size: Some(80.0),
        material: "cardboard".into(),
        ..fitted()
    };
    let g = generate(&name, &bytes, &small).unwrap();
    let codes: Vec<&str> = g.pattern.warnings.iter().map(|w| w.code.as_str()).collect();
    assert!(codes.contains(&"detail-limited"), "{codes:?}");
    let area = 2.0 * 80.0 * 80.0; // well above spot's surface at 80 mm
    let most = (area / (3f64.sqrt() / 4.0 * 64.0)).ceil() as usize;
    assert!(g.report.faces <= most, "{} faces", g.report.faces);
    let tiny = Settings {
        fit_size: Some(4.0),
        ..small
    };
    let g = generate(&name, &bytes, &tiny).unwrap();
    let codes: Vec<&str> = g.pattern.warnings.iter().map(|w| w.code.as_str()).collect();
    assert!(codes.contains(&"detail-too-fine"), "{codes:?}");
}

#[test]
fn contradicting_resolution_settings_are_refused() {
    let s = Settings {
        detail: Detail::AsModelled,
        max_deviation: Some(1.0),
        ..Settings::default()
    };
    assert_eq!(s.validate().unwrap_err().field, "max_deviation");
    for bad in [0.0, -1.0, f64::NAN, 5000.0] {
        let s = Settings {
            max_deviation: Some(bad),
            ..Settings::default()
        };
        assert_eq!(s.validate().unwrap_err().field, "max_deviation", "{bad}");
    }
    let json = r#"{"detail": "as_modelled"}"#;
    let s: Settings = serde_json::from_str(json).unwrap();
    assert_eq!(s.detail, Detail::AsModelled);
    assert!(serde_json::from_str::<Settings>(r#"{"detail": "rough"}"#).is_err());
}

#[test]
fn the_scans_at_default_settings_meet_the_piece_targets_within_the_budget() {
    // Issue 18's targets at 150 mm on A4, with compensation as by default (ribs do not change the pieces).
    for (model, most) in [
        ("spot.obj", 15),
        ("fandisk.obj", 15),
        ("rocker-arm.obj", 20),
        ("cheburashka.obj", 15),
        ("homer.obj", 15),
        ("ogre.obj", 60),
    ] {
        let (name, bytes) = real(model);
        let settings = Settings {
            fit_size: Some(150.0),
            sheet: "a4".into(),
            ribs: [0, 0, 0],
            ..Settings::default()
        };
        let r = generate(&name, &bytes, &settings).unwrap().report;
        let deviation = r.deviation_mm.unwrap();
        assert!(deviation <= 1.5, "{model}: {deviation} mm");
        assert!(r.islands <= most, "{model}: {} islands", r.islands);
    }
}

#[test]
fn fins_and_parts_too_small_to_fold_are_left_out_of_a_simplified_scan_and_said() {
    // Ogre at 150 mm: the simplifier leaves thin features (eyeballs, ridges) as triangles back to back, and
    // two of its 44 parts are under chipboard's 3 mm smallest face.
    let (name, bytes) = real("ogre.obj");
    let settings = Settings {
        fit_size: Some(150.0),
        sheet: "a4".into(),
        ribs: [0, 0, 0],
        ..Settings::default()
    };
    let g = generate(&name, &bytes, &settings).unwrap();
    let said = |code: &str| {
        g.pattern
            .warnings
            .iter()
            .find(|w| w.code == code)
            .map(|w| w.message.clone())
            .unwrap_or_default()
    };
    assert!(
        said("small-parts-left-out").starts_with("2 separate part(s)"),
        "{}",
        said("small-parts-left-out")
    );
    assert!(
        said("flat-fins-left-out").starts_with("42 face(s)"),
        "{}",
        said("flat-fins-left-out")
    );
    // No two faces of the pattern lie on the same corners.
    let mut corners: Vec<Vec<[i64; 3]>> = g
        .pattern
        .pieces
        .iter()
        .flat_map(|p| p.faces.iter())
        .map(|f| {
            let mut c: Vec<[i64; 3]> = f
                .xyz
                .iter()
                .map(|q| q.map(|x| (x * 1e4).round() as i64))
                .collect();
            c.sort_unstable();
            c
        })
        .collect();
    let faces = corners.len();
    corners.sort_unstable();
    corners.dedup();
    assert_eq!(corners.len(), faces);
    // The pattern's faces are numbered afresh: every face of the resolved mesh once.
    let mut sources: Vec<usize> = g
        .pattern
        .pieces
        .iter()
        .flat_map(|p| p.faces.iter().map(|f| f.source))
        .collect();
    sources.sort_unstable();
    sources.dedup();
    assert_eq!(sources.len(), g.pattern.mesh.faces);
    assert_eq!(sources.last(), Some(&(g.pattern.mesh.faces - 1)));
}
