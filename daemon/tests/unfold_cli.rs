//! `foldmold unfold` writes every output kind and fails cleanly on broken input.

use std::path::{Path, PathBuf};
use std::process::Command;

fn foldmold() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foldmold"))
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name)
}

#[test]
fn unfold_writes_json_svg_pdf_and_png_of_the_cup() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["json", "svg", "pdf", "png"] {
        let out = dir.path().join(format!("cup.{ext}"));
        let run = foldmold()
            .arg("unfold")
            .arg(example("cup.obj"))
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{ext}: {stderr}");
        assert!(
            stderr.contains("islands") && stderr.contains("utilisation"),
            "{stderr}"
        );
        let bytes = std::fs::read(&out).unwrap();
        match ext {
            "json" => {
                let p = foldmold_core::pattern::Pattern::from_json(
                    std::str::from_utf8(&bytes).unwrap(),
                )
                .unwrap();
                assert!(foldmold_core::validate::check(&p).is_empty());
                assert_eq!(p.mesh.file, "cup.obj");
            }
            "svg" => assert!(String::from_utf8_lossy(&bytes).contains("#ff0000")),
            "pdf" => assert!(bytes.starts_with(b"%PDF")),
            _ => assert!(bytes.starts_with(b"\x89PNG")),
        }
    }
}

#[test]
fn unfold_writes_a_dxf_the_dxf_crate_reads_with_the_patterns_paths() {
    let dir = tempfile::tempdir().unwrap();
    let (json, dxf_path) = (dir.path().join("cup.json"), dir.path().join("cup.dxf"));
    for out in [&json, &dxf_path] {
        let run = foldmold()
            .arg("unfold")
            .arg(example("cup.obj"))
            .arg("-o")
            .arg(out)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let p = foldmold_core::pattern::Pattern::from_json(&std::fs::read_to_string(&json).unwrap())
        .unwrap();
    let drawing = dxf::Drawing::load_file(dxf_path.to_str().unwrap()).expect("a readable DXF");
    let mut per_layer = std::collections::BTreeMap::<String, usize>::new();
    let mut max_x: f64 = 0.0;
    for e in drawing.entities() {
        assert!(matches!(e.specific, dxf::entities::EntityType::Polyline(_)));
        *per_layer.entry(e.common.layer.clone()).or_default() += 1;
        if let dxf::entities::EntityType::Polyline(pl) = &e.specific {
            for v in pl.vertices() {
                max_x = max_x.max(v.location.x);
            }
        }
    }
    for kind in [
        foldmold_core::pattern::PathKind::Cut,
        foldmold_core::pattern::PathKind::Score,
        foldmold_core::pattern::PathKind::Draw,
    ] {
        let expected = p
            .paths
            .iter()
            .filter(|q| q.kind == kind && q.points.len() >= 2)
            .count();
        assert_eq!(
            per_layer.get(kind.as_str()).copied().unwrap_or(0),
            expected,
            "{kind:?}"
        );
    }
    // True size: the pieces reach across the sheet in mm, not in inches or points.
    assert!(max_x > 100.0 && max_x <= p.sheet.width, "{max_x}");
    assert_eq!(
        drawing.header.default_drawing_units,
        dxf::enums::Units::Millimeters
    );
}

#[test]
fn settings_flags_reach_the_pattern() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.json");
    let run = foldmold()
        .args(["unfold"])
        .arg(example("planter.obj"))
        .args([
            "--sheet",
            "a3",
            "--margin",
            "8",
            "--open-faces",
            "top",
            "--labels",
            "none",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let p = foldmold_core::pattern::Pattern::from_json(&std::fs::read_to_string(&out).unwrap())
        .unwrap();
    assert_eq!(
        (
            p.sheet.name.as_str(),
            p.sheet.width,
            p.sheet.height,
            p.sheet.margin
        ),
        ("a3", 297.0, 420.0, 8.0)
    );
    assert!(p.warnings.iter().any(|w| w.code == "top-opening"));
    assert!(p
        .paths
        .iter()
        .all(|x| x.kind != foldmold_core::pattern::PathKind::Draw));
}

#[test]
fn broken_inputs_fail_with_a_message_and_no_panic() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[u8], &str); 4] = [
        ("empty.obj", b"", "empty"),
        ("trunc.stl", &[0u8; 90], "truncated"),
        (
            "index.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n",
            "line 4",
        ),
        (
            "nan.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
            "not a finite number",
        ),
    ];
    for (name, bytes, says) in cases {
        let mesh = dir.path().join(name);
        std::fs::write(&mesh, bytes).unwrap();
        let out = dir.path().join("out.json");
        let run = foldmold()
            .arg("unfold")
            .arg(&mesh)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{name}: {stderr}");
        assert!(
            stderr.contains(says) && !stderr.contains("panicked"),
            "{name}: {stderr}"
        );
        assert!(!out.exists(), "{name}: nothing is written on failure");
    }
    let run = foldmold()
        .arg("unfold")
        .arg(example("cup.obj"))
        .args(["--sheet", "9x9", "-o", "x.json"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&run.stderr).contains("--sheet"));
    let run = foldmold()
        .arg("unfold")
        .arg(example("cup.obj"))
        .args(["-o", "x.docx"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&run.stderr).contains(".json, .svg, .dxf, .pdf or .png"));
}

#[test]
fn a_model_far_too_large_for_its_sheet_says_how_large_and_what_fit_size_works() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cup.json");
    let run = foldmold()
        .arg("unfold")
        .arg(example("cup.obj"))
        .args(["--fit-size", "2000", "--sheet", "a4", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{stderr}");
    assert!(!out.exists(), "nothing is written on failure");
    assert!(
        stderr.contains("the model is too large for the sheet: it is ")
            && !stderr.contains("face 0"),
        "{stderr}"
    );
    // The fit size it names, then the sheet's own size, both work.
    let said = stderr
        .split("a fit size of at most ")
        .nth(1)
        .and_then(|t| {
            t.split(" mm (--fit-size), or use a larger sheet (--sheet)")
                .next()
        })
        .unwrap_or_else(|| panic!("no fit size in {stderr}"));
    let fit: f64 = said.parse().unwrap_or_else(|_| panic!("{said}: {stderr}"));
    assert!(fit > 100.0 && fit < 2000.0, "{stderr}");
    let run = foldmold()
        .arg("unfold")
        .arg(example("cup.obj"))
        .args(["--fit-size", &fit.to_string(), "--sheet", "a4", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "at the fit size it named ({fit} mm): {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn a_file_that_cannot_be_written_is_named_with_what_to_do_and_nothing_is_left_behind() {
    let dir = tempfile::tempdir().unwrap();
    // A folder where the file should go: the pattern is written to the temporary file, the rename fails.
    let taken = dir.path().join("taken.json");
    std::fs::create_dir(&taken).unwrap();
    // A file where a folder should be: the temporary file cannot even be created.
    let not_a_folder = dir.path().join("plain");
    std::fs::write(&not_a_folder, b"x").unwrap();
    for out in [taken.clone(), not_a_folder.join("p.json")] {
        let run = foldmold()
            .arg("unfold")
            .arg(example("cup.obj"))
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{}: {stderr}", out.display());
        assert!(
            stderr.contains(&format!("cannot write {}", out.display()))
                && stderr.contains("that you may write in it")
                && !stderr.contains("panicked"),
            "{stderr}"
        );
    }
    let mut left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    left.sort();
    assert_eq!(left, ["plain", "taken.json"], "no temporary file is left");
    assert_eq!(std::fs::read_dir(&taken).unwrap().count(), 0);
}
