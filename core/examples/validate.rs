//! Checks pattern files against `pattern-format.md`'s rules: `cargo run --release -p foldmold-core --example
//! validate -- FILE.json ...` prints every problem of each file (nothing for a valid one) and exits 1 if any.

fn main() -> std::process::ExitCode {
    let mut bad = false;
    for path in std::env::args().skip(1) {
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("{path}: {e}");
                bad = true;
                continue;
            }
        };
        match foldmold_core::pattern::Pattern::from_json(&text) {
            Ok(p) => {
                let problems = foldmold_core::validate::check(&p);
                println!("{path}: {} problem(s)", problems.len());
                for m in &problems {
                    println!("  {m}");
                }
                bad |= !problems.is_empty();
            }
            Err(e) => {
                println!("{path}: not a pattern: {e}");
                bad = true;
            }
        }
    }
    if bad {
        std::process::ExitCode::FAILURE
    } else {
        std::process::ExitCode::SUCCESS
    }
}
