//! CPU time of the ribs of a whole run (`ribs::attach`: build, pack, labels) and of compensation, one thread,
//! for profiling: `RAYON_NUM_THREADS=1 cargo run --release -p foldmold-core --example ribtime FILE [RUNS]`.
//! Same settings as `foldmold unfold FILE --fit-size 150 --sheet a4` (default ribs and compensation).
use foldmold_core::layout::LayoutOptions;
use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::settings::Settings;
use glam::DVec2;
use std::hint::black_box;

/// The process's CPU time (user + system), seconds, from `/proc/self/stat` (clock ticks of 10 ms).
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = after
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(0.0))
        .collect();
    (f.get(11).copied().unwrap_or(0.0) + f.get(12).copied().unwrap_or(0.0)) / 100.0
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("a mesh file");
    let runs: usize = args.next().map_or(20, |r| r.parse().expect("RUNS"));
    let bytes = std::fs::read(&path).expect("read");
    let settings = Settings {
        fit_size: Some(150.0),
        sheet: "a4".into(),
        ..Settings::default()
    };
    let (mesh, _) =
        import(&path, &bytes, &ImportOptions::from_settings(&settings)).expect("import");
    let bare = Settings {
        ribs: [0, 0, 0],
        ..settings.clone()
    };
    let g = foldmold_core::generate_from_mesh(&mesh, &bare, vec![]).expect("generate");
    let clearance = g.report.offset_mm + settings.material().expect("material").thickness;
    let sheet = settings.sheet_size().expect("sheet");
    let layout = LayoutOptions {
        sheet: DVec2::new(sheet.width, sheet.height),
        margin: settings.margin,
        spacing: settings.spacing,
    };
    let mut parts = 0;
    let t = cpu_s();
    for _ in 0..runs {
        let mut p = g.pattern.clone();
        foldmold_core::ribs::attach(&mut p, &mesh, &settings, clearance, &layout).expect("ribs");
        parts = p.pieces.len() - g.pattern.pieces.len();
        black_box(p);
    }
    let ribs = (cpu_s() - t) / runs as f64;
    let offsets = vec![g.report.offset_mm; mesh.faces.len()];
    let t = cpu_s();
    for _ in 0..runs {
        black_box(foldmold_core::mesh::compensate::compensate(&mesh, &offsets));
    }
    let comp = (cpu_s() - t) / runs as f64;
    println!(
        "{path}: {} faces, clearance {clearance:.2} mm: ribs::attach {:.1} ms CPU ({parts} rib parts), compensate {:.1} ms CPU (mean of {runs})",
        mesh.faces.len(),
        ribs * 1e3,
        comp * 1e3
    );
}
