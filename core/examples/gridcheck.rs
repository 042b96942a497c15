//! `cargo run --release -p foldmold-core --example gridcheck -- STEP FILE.json...`: per pattern, the faults of
//! its closed cuts on a cutter's grid of STEP mm, rounded point by point and as `Plan::snapped` puts them, and
//! the time snapping took.
use foldmold_core::pattern::{PathKind, Pattern};
use foldmold_core::plan::{Plan, PlanOptions};
use foldmold_core::snap::{grid_faults, GridPoint};

fn closed_cuts(plan: &Plan, step: f64) -> Vec<Vec<GridPoint>> {
    let mut out = Vec::new();
    for (kind, s) in plan.strokes() {
        let p = &s.points;
        if kind != PathKind::Cut || p.len() < 4 {
            continue;
        }
        let g: Vec<GridPoint> = p
            .iter()
            .map(|q| [(q[0] / step).round() as i64, (q[1] / step).round() as i64])
            .collect();
        // The ring: the points repeat with its length (passes), up to the overcut's last point.
        let n = p.len();
        if let Some(k) = (3..n).find(|&k| p[k] == p[0] && (0..n - 1).all(|q| p[q] == p[q % k])) {
            out.push(g[..k].to_vec());
        }
    }
    out
}

fn main() {
    let mut args = std::env::args().skip(1);
    let step: f64 = args
        .next()
        .and_then(|s| s.parse().ok())
        .expect("STEP in mm");
    for file in args {
        let text = std::fs::read_to_string(&file).expect("readable file");
        let pattern = Pattern::from_json(&text).expect("a pattern");
        let (mut naive, mut snapped, mut ms) = (0, 0, 0.0);
        for plan in Plan::build_all(&pattern, &PlanOptions::default()) {
            naive += grid_faults(&closed_cuts(&plan, step));
            let t = std::time::Instant::now();
            let (on, left) = plan.snapped(step);
            ms += t.elapsed().as_secs_f64() * 1e3;
            let check = grid_faults(&closed_cuts(&on, step));
            assert_eq!(check, left, "the count agrees with a fresh check");
            snapped += left;
        }
        println!("{file}: step {step}: faults rounded {naive}, snapped {snapped}, {ms:.1} ms");
    }
}
