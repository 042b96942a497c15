//! Material presets, a maker's material file, and molds of several materials.

use foldmold_core::material::{preset, Machine, MaterialError, Materials};
use foldmold_core::pattern::PathKind;
use foldmold_core::primitives;
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};
use std::collections::{BTreeMap, BTreeSet};

#[test]
fn presets_load_with_the_thicknesses_makers_expect() {
    let all = Materials::builtin();
    let t = |n: &str| all.get(n).unwrap().thickness;
    assert_eq!(t("chipboard"), 0.6);
    assert_eq!(t("cardstock"), 0.3);
    assert_eq!(t("cardboard"), 1.5);
    assert_eq!(t("kraft-board"), 0.5);
    assert_eq!(
        t("Kraft_Board"),
        0.5,
        "names are case- and dash-insensitive"
    );
    assert!(all.names().len() >= 6, "{:?}", all.names());
    for m in all.iter() {
        // Thicker sheets bend less tightly; every preset cuts harder than it scores.
        assert!(m.min_bend_radius >= m.thickness, "{}", m.name);
        for machine in [Machine::Cameo, Machine::Laser] {
            let score = m.cutter_settings(machine, PathKind::Score);
            let cut = m.cutter_settings(machine, PathKind::Cut);
            let effort = |s: &foldmold_core::material::CutterSettings| {
                s.force.unwrap_or(0) as f64 * s.passes as f64
                    + s.power_pct.unwrap_or(0.0) * s.passes as f64 / s.speed
            };
            assert!(effort(&cut) > effort(&score), "{} {machine:?}", m.name);
        }
    }
}

#[test]
fn cutter_settings_come_as_plain_numbers_per_machine_and_kind() {
    let m = preset("chipboard").unwrap();
    let cut = m.cutter_settings(Machine::Cameo, PathKind::Cut);
    assert_eq!(
        (
            cut.holder,
            cut.speed,
            cut.force,
            cut.depth,
            cut.power_pct,
            cut.passes
        ),
        (1, 1.0, Some(33), Some(10), None, 3)
    );
    let draw = m.cutter_settings(Machine::Cameo, PathKind::Draw);
    assert_eq!((draw.holder, draw.depth), (2, None), "a pen in holder 2");
    let laser = m.cutter_settings(Machine::Laser, PathKind::Cut);
    assert_eq!(
        (
            laser.speed,
            laser.force,
            laser.power_pct,
            laser.passes,
            laser.air_assist
        ),
        (600.0, None, Some(80.0), 2, true)
    );
}

#[test]
fn an_unknown_material_lists_the_known_names() {
    let e = preset("balsa").unwrap_err();
    assert!(matches!(e, MaterialError::Unknown { .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("\"balsa\"") && msg.contains("cardstock") && msg.contains("chipboard"),
        "{msg}"
    );
    let s = Settings {
        material: "balsa".into(),
        ..Settings::default()
    };
    let err = s.validate().unwrap_err();
    assert_eq!(err.field, "material");
    assert!(err.message.contains("kraft-board"), "{}", err.message);
}

#[test]
fn a_material_file_adds_materials_and_overrides_single_fields() {
    let file = r#"
[chipboard]
thickness = 0.7

[my-card]
description = "Mat board"
thickness = 1.2
min_bend_radius = 3
max_fold_angle = 120
wax_coat = 0.15
cameo.draw = { holder = 2, force = 10, speed = 5 }
cameo.score = { force = 18, speed = 2, depth = 5 }
cameo.cut = { force = 33, speed = 1, depth = 10, passes = 6 }
laser.draw = { power_pct = 10, speed = 3000 }
laser.score = { power_pct = 30, speed = 1000 }
laser.cut = { power_pct = 90, speed = 400, passes = 3 }
"#;
    let all = Materials::builtin().with_file(file, "mine.toml").unwrap();
    let chip = all.get("chipboard").unwrap();
    assert_eq!(chip.thickness, 0.7);
    assert_eq!(chip.wax_coat, 0.2, "fields not given stay the preset's");
    assert_eq!(chip.cameo.cut.passes, 3);
    let mine = all.get("my-card").unwrap();
    assert_eq!((mine.thickness, mine.cameo.cut.passes), (1.2, 6));
    // Settings resolve the name in that catalogue and apply their own thickness and wax coat.
    let s = Settings {
        material: "my-card".into(),
        wax_coat: Some(0.4),
        materials: all,
        ..Settings::default()
    };
    s.validate().unwrap();
    let m = s.material().unwrap();
    assert_eq!((m.thickness, m.wax_coat), (1.2, 0.4));
    assert!((s.offset_for(&m) - 1.0).abs() < 1e-12, "0.6 + 0.4 mm");
}

#[test]
fn a_bad_material_file_says_which_file_and_what_is_wrong() {
    let cases = [
        ("[chipboard\nthickness = 1", "line 1"),
        ("[x]\nthickness = 0.4\n", "missing field"),
        ("[chipboard]\nthicknes = 0.4\n", "unknown field `thicknes`"),
        (
            "[chipboard]\ncameo.cut.force = 40\n",
            "cameo.cut.force is 40",
        ),
        ("[chipboard]\nthickness = -1\n", "thickness is -1"),
        ("chipboard = 3\n", "must be a table"),
        ("", "no materials"),
    ];
    for (text, says) in cases {
        let e = Materials::builtin()
            .with_file(text, "mine.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("mine.toml: ") && e.contains(says),
            "{text:?}: {e}"
        );
    }
}

#[test]
fn the_material_sets_thickness_and_offset_of_the_pattern() {
    let obj = primitives::cube(50.0).to_obj("cube");
    let s = Settings {
        material: "cardboard".into(),
        ..Settings::default()
    };
    let out = generate("cube.obj", obj.as_bytes(), &s).unwrap();
    assert_eq!(out.pattern.material.name, "cardboard");
    assert_eq!(out.pattern.material.thickness, 1.5);
    // Half of 1.5 mm plus cardboard's 0.3 mm wax coat.
    assert!((out.pattern.mesh.offset - 1.05).abs() < 1e-12);
    assert!(validate::check(&out.pattern).is_empty());
    let s = Settings {
        material: "cardboard".into(),
        thickness: Some(2.0),
        wax_coat: Some(0.0),
        ..Settings::default()
    };
    let out = generate("cube.obj", obj.as_bytes(), &s).unwrap();
    assert_eq!(out.pattern.material.thickness, 2.0);
    assert!((out.pattern.mesh.offset - 1.0).abs() < 1e-12);
}

/// A 60 mm box in group `box` with a lid (the top face) in group `lid`, and a second box beside it in `lid`.
fn two_group_obj() -> String {
    let cube = primitives::cube(60.0);
    let mut s = String::new();
    for p in &cube.positions {
        s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
    }
    let top = cube
        .faces
        .iter()
        .position(|f| f.iter().all(|&v| cube.positions[v][2] > 59.0))
        .unwrap();
    s += "g box\n";
    for (i, f) in cube.faces.iter().enumerate() {
        if i != top {
            s += &format!(
                "f {}\n",
                f.iter()
                    .map(|v| (v + 1).to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
    }
    s += "g lid\n";
    let f = &cube.faces[top];
    s += &format!(
        "f {}\n",
        f.iter()
            .map(|v| (v + 1).to_string())
            .collect::<Vec<_>>()
            .join(" ")
    );
    s
}

#[test]
fn each_material_gets_its_own_islands_and_its_own_pages() {
    let obj = two_group_obj();
    let mut groups = BTreeMap::new();
    groups.insert("lid".to_string(), "cardstock".to_string());
    let s = Settings {
        group_materials: groups,
        ..Settings::default()
    };
    let out = generate("box.obj", obj.as_bytes(), &s).unwrap();
    let p = &out.pattern;
    let problems = validate::check(p);
    assert!(problems.is_empty(), "{problems:?}");
    assert_eq!(
        p.material.name, "chipboard",
        "the main material stays on top"
    );
    assert_eq!(out.report.materials, vec!["chipboard", "cardstock"]);
    // The lid is one island of one face; the box's five faces fold together without it.
    let lid: Vec<_> = p
        .pieces
        .iter()
        .filter(|x| x.material.as_deref() == Some("cardstock"))
        .collect();
    let body: Vec<_> = p
        .pieces
        .iter()
        .filter(|x| x.material.as_deref() == Some("chipboard"))
        .collect();
    assert_eq!(lid.len() + body.len(), p.pieces.len());
    assert_eq!(lid.iter().map(|x| x.faces.len()).sum::<usize>(), 1);
    assert_eq!(body.iter().map(|x| x.faces.len()).sum::<usize>(), 5);
    let pages = |xs: &[&foldmold_core::pattern::Piece]| -> BTreeSet<usize> {
        xs.iter().map(|x| x.page).collect()
    };
    assert!(
        pages(&lid).is_disjoint(&pages(&body)),
        "a page holds one material"
    );
    assert_eq!(p.pages, 2);
    // The lid (cardstock, 0.15 + 0.2 mm) moves up less than the walls (chipboard, 0.3 + 0.2 mm) move out.
    let lid_z = lid[0].faces[0].xyz[0][2];
    assert!((lid_z - 60.35).abs() < 1e-4, "{lid_z}");
    let xs: Vec<f64> = body
        .iter()
        .flat_map(|x| &x.faces)
        .flat_map(|f| &f.xyz)
        .map(|q| q[0])
        .collect();
    let max_x = xs.iter().cloned().fold(f64::MIN, f64::max);
    assert!((max_x - 60.5).abs() < 1e-4, "{max_x}");
}

#[test]
fn a_group_material_from_json_settings_works_like_the_flag() {
    let s = Settings::from_json(r#"{"group_materials": {"lid": "kraft-board"}}"#).unwrap();
    let out = generate("box.obj", two_group_obj().as_bytes(), &s).unwrap();
    assert!(out
        .pattern
        .pieces
        .iter()
        .any(|x| x.material.as_deref() == Some("kraft-board")));
    let e = Settings::from_json(r#"{"group_materials": {"lid": "balsa"}}"#).unwrap_err();
    assert_eq!(e.field, "group_materials");
    assert!(e.message.contains("\"lid\"") && e.message.contains("cardstock"));
}
