//! Counters for `/metrics`, written as Prometheus text.

use std::fmt::Write;
use std::sync::Mutex;

/// A histogram of durations in seconds.
#[derive(Debug)]
struct Histogram {
    bounds: &'static [f64],
    counts: Vec<u64>,
    sum: f64,
    count: u64,
}

impl Histogram {
    fn new(bounds: &'static [f64]) -> Self {
        Histogram {
            bounds,
            counts: vec![0; bounds.len()],
            sum: 0.0,
            count: 0,
        }
    }

    fn observe(&mut self, v: f64) {
        for (i, b) in self.bounds.iter().enumerate() {
            if v <= *b {
                self.counts[i] += 1;
            }
        }
        self.sum += v;
        self.count += 1;
    }

    fn write(&self, out: &mut String, name: &str, help: &str) {
        let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} histogram");
        for (b, c) in self.bounds.iter().zip(&self.counts) {
            let _ = writeln!(out, "{name}_bucket{{le=\"{b}\"}} {c}");
        }
        let _ = writeln!(
            out,
            "{name}_bucket{{le=\"+Inf\"}} {}\n{name}_sum {}\n{name}_count {}",
            self.count, self.sum, self.count
        );
    }
}

/// The daemon's measurements since it started.
#[derive(Debug)]
pub struct Metrics {
    generation: Mutex<Histogram>,
    cut: Mutex<Histogram>,
}

const GENERATION_BOUNDS: &[f64] = &[0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0];
const CUT_BOUNDS: &[f64] = &[
    1.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0, 1800.0, 3600.0,
];

impl Default for Metrics {
    fn default() -> Self {
        Metrics {
            generation: Mutex::new(Histogram::new(GENERATION_BOUNDS)),
            cut: Mutex::new(Histogram::new(CUT_BOUNDS)),
        }
    }
}

impl Metrics {
    /// Records one pattern generation.
    pub fn generation(&self, seconds: f64) {
        if let Ok(mut h) = self.generation.lock() {
            h.observe(seconds);
        }
    }
    /// Records one page cut.
    pub fn cut(&self, seconds: f64) {
        if let Ok(mut h) = self.cut.lock() {
            h.observe(seconds);
        }
    }

    /// The Prometheus text: jobs by state, generation and cut time, device states.
    pub fn render(
        &self,
        jobs: &[(crate::model::JobState, i64)],
        devices: &[(String, &'static str)],
    ) -> String {
        let mut out = String::new();
        out.push_str(
            "# HELP foldmold_jobs Jobs in the store by state.\n# TYPE foldmold_jobs gauge\n",
        );
        for (state, n) in jobs {
            let _ = writeln!(out, "foldmold_jobs{{state=\"{state}\"}} {n}");
        }
        if let Ok(h) = self.generation.lock() {
            h.write(
                &mut out,
                "foldmold_generation_seconds",
                "Time to make a pattern.",
            );
        }
        if let Ok(h) = self.cut.lock() {
            h.write(&mut out, "foldmold_cut_seconds", "Time to cut one page.");
        }
        out.push_str("# HELP foldmold_device_state 1 for the state each device is in.\n# TYPE foldmold_device_state gauge\n");
        for (id, state) in devices {
            for s in crate::devices::STATE_NAMES {
                let v = u8::from(*state == s);
                let _ = writeln!(
                    out,
                    "foldmold_device_state{{device=\"{}\",state=\"{s}\"}} {v}",
                    escape(id)
                );
            }
        }
        out
    }
}

fn escape(label: &str) -> String {
    label
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::JobState;

    #[test]
    fn histograms_count_into_every_bucket_above_the_value() {
        let m = Metrics::default();
        m.generation(0.3);
        m.generation(7.0);
        let text = m.render(&[(JobState::Ready, 2)], &[("sim".into(), "idle")]);
        assert!(text.contains("foldmold_jobs{state=\"ready\"} 2"));
        assert!(text.contains("foldmold_generation_seconds_bucket{le=\"0.1\"} 0"));
        assert!(text.contains("foldmold_generation_seconds_bucket{le=\"0.5\"} 1"));
        assert!(text.contains("foldmold_generation_seconds_bucket{le=\"10\"} 2"));
        assert!(text.contains("foldmold_generation_seconds_count 2"));
        assert!(text.contains("foldmold_device_state{device=\"sim\",state=\"idle\"} 1"));
        assert!(text.contains("foldmold_device_state{device=\"sim\",state=\"cutting\"} 0"));
    }
}
