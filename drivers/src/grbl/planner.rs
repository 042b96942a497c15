//! How long a program takes on the machine, planned the way Grbl 1.1 plans motion.
//!
//! Grbl runs every move on a trapezoidal velocity profile: it accelerates at the acceleration the axes allow in
//! the move's direction (`$120`, `$121`), cruises at the feed rate (at most the axes' `$110`/`$111`; rapids at
//! those rates), and decelerates so that it enters the next move no faster than the corner allows. The corner
//! speed comes from the junction deviation `$11`: the speed at which a circle of that deviation tangent to both
//! moves can be followed at the junction's acceleration. The planner looks ahead only over the blocks it holds
//! (15 on an Uno), and always plans to be able to stop at the end of the last one, so short moves never reach a
//! high feed. Commands that empty the planner (`M3`/`M4`/`M5`, coolant, a lone `S` change) stop the machine.

use super::response::GrblSettings;

/// The machine's motion limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion {
    /// X and Y acceleration, mm/s² (`$120`, `$121`).
    pub accel_mm_s2: [f64; 2],
    /// X and Y maximum rate, mm/min (`$110`, `$111`); rapids run at these.
    pub max_rate_mm_min: [f64; 2],
    /// Junction deviation, mm (`$11`).
    pub junction_deviation_mm: f64,
    /// Planner blocks, the look-ahead (`[OPT:…,15,…]`).
    pub blocks: usize,
}

impl Default for Motion {
    /// A typical diode or CO₂ hobby laser: 6000 mm/min, 500 mm/s², junction deviation 0.01 mm, 15 blocks.
    fn default() -> Self {
        Motion {
            accel_mm_s2: [500.0, 500.0],
            max_rate_mm_min: [6000.0, 6000.0],
            junction_deviation_mm: 0.01,
            blocks: 15,
        }
    }
}

impl Motion {
    /// The limits from a `$$` dump and the planner size; a setting that is missing or not above 0 keeps its
    /// [`Motion::default`] value (the second element says which were missing, for a warning).
    pub fn from_settings(s: &GrblSettings, blocks: u32) -> (Motion, Vec<u16>) {
        let d = Motion::default();
        let mut missing = Vec::new();
        let mut get = |n: u16, fallback: f64, allow_zero: bool| match s.get(n) {
            Some(v) if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) => v,
            _ => {
                missing.push(n);
                fallback
            }
        };
        let m = Motion {
            accel_mm_s2: [
                get(120, d.accel_mm_s2[0], false),
                get(121, d.accel_mm_s2[1], false),
            ],
            max_rate_mm_min: [
                get(110, d.max_rate_mm_min[0], false),
                get(111, d.max_rate_mm_min[1], false),
            ],
            junction_deviation_mm: get(11, d.junction_deviation_mm, true),
            blocks: (blocks as usize).max(1),
        };
        (m, missing)
    }

    /// The rapid rate along a direction, mm/s.
    pub fn rapid_mm_s(&self, unit: [f64; 2]) -> f64 {
        along(self.max_rate_mm_min, unit) / 60.0
    }
}

/// The largest value of a per-axis limit along a unit direction: no axis may exceed its own limit.
pub fn along(limit: [f64; 2], unit: [f64; 2]) -> f64 {
    let mut v = f64::INFINITY;
    for k in 0..2 {
        if unit[k].abs() > 1e-12 {
            v = v.min(limit[k] / unit[k].abs());
        }
    }
    if v.is_finite() {
        v
    } else {
        limit[0].min(limit[1])
    }
}

/// The highest speed², (mm/s)², at the corner from direction `prev` to direction `next` (unit vectors), by the
/// junction deviation: 0 for a full reversal, unlimited when straight on.
pub fn junction_speed_sqr(motion: &Motion, prev: [f64; 2], next: [f64; 2]) -> f64 {
    let cos = -(prev[0] * next[0] + prev[1] * next[1]);
    if cos > 0.999_999 {
        return 0.0;
    }
    if cos < -0.999_999 {
        return f64::INFINITY;
    }
    let d = [next[0] - prev[0], next[1] - prev[1]];
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let a = along(motion.accel_mm_s2, [d[0] / n, d[1] / n]);
    let sin_half = (0.5 * (1.0 - cos)).sqrt();
    (a * motion.junction_deviation_mm * sin_half / (1.0 - sin_half)).max(0.0)
}

/// One step of a program as the planner sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// A straight move to a point (work mm): at a feed (mm/min) or, with `None`, a rapid.
    Move {
        /// The end point.
        to: [f64; 2],
        /// The feed rate, or `None` for `G0`.
        feed_mm_min: Option<f64>,
    },
    /// A command that waits for the planner to empty: the machine comes to a stop.
    Stop,
    /// Anything else (no motion, no wait).
    Other,
}

/// One planned move.
#[derive(Debug, Clone, Copy)]
struct Block {
    step: usize,
    len: f64,
    nominal: f64,
    accel: f64,
    /// The most the entry speed² may be (corner, both nominal speeds; 0 after a stop).
    entry_max: f64,
}

/// The time of a trapezoidal (or triangular) profile over `len` mm from `v0` to `v1` mm/s, cruising at most at
/// `vn`, accelerating at `a`.
pub fn profile_time(len: f64, v0: f64, v1: f64, vn: f64, a: f64) -> f64 {
    if len <= 0.0 {
        return 0.0;
    }
    let (v0, v1) = (v0.min(vn), v1.min(vn));
    let accel_d = (vn * vn - v0 * v0) / (2.0 * a);
    let decel_d = (vn * vn - v1 * v1) / (2.0 * a);
    if accel_d + decel_d <= len {
        (vn - v0) / a + (vn - v1) / a + (len - accel_d - decel_d) / vn
    } else {
        let peak = ((2.0 * a * len + v0 * v0 + v1 * v1) / 2.0).sqrt();
        ((peak - v0) / a + (peak - v1) / a).max(0.0)
    }
}

/// The time of every step, seconds, starting at rest at `start` (work mm). Zero-length moves take no time, as
/// Grbl drops them.
pub fn step_times(motion: &Motion, start: [f64; 2], steps: &[Step]) -> Vec<f64> {
    let mut times = vec![0.0; steps.len()];
    let mut blocks: Vec<Block> = Vec::new();
    // Runs of blocks between stops are planned on their own: each starts and ends at rest.
    let mut at = start;
    let mut prev: Option<(usize, [f64; 2], f64)> = None; // index in `blocks`, unit, nominal
    let mut runs: Vec<(usize, usize)> = Vec::new();
    let mut run_start = 0usize;
    for (i, step) in steps.iter().enumerate() {
        match *step {
            Step::Move { to, feed_mm_min } => {
                let d = [to[0] - at[0], to[1] - at[1]];
                let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
                if len < 1e-6 {
                    continue;
                }
                let unit = [d[0] / len, d[1] / len];
                let rapid = motion.rapid_mm_s(unit);
                let nominal = match feed_mm_min {
                    Some(f) if f > 0.0 => (f / 60.0).min(rapid),
                    _ => rapid,
                };
                let accel = along(motion.accel_mm_s2, unit).max(1e-6);
                let entry_max = match prev {
                    None => 0.0,
                    Some((_, pu, pn)) => junction_speed_sqr(motion, pu, unit)
                        .min(pn * pn)
                        .min(nominal * nominal),
                };
                prev = Some((blocks.len(), unit, nominal));
                blocks.push(Block {
                    step: i,
                    len,
                    nominal,
                    accel,
                    entry_max,
                });
                at = to;
            }
            Step::Stop => {
                if prev.is_some() {
                    runs.push((run_start, blocks.len()));
                    run_start = blocks.len();
                }
                prev = None;
            }
            Step::Other => {}
        }
    }
    if run_start < blocks.len() {
        runs.push((run_start, blocks.len()));
    }
    let window = motion.blocks.max(2);
    for (first, end) in runs {
        let run = &blocks[first..end];
        let n = run.len();
        // entry[j]: the speed² the machine enters block j with.
        let mut entry = vec![0.0f64; n + 1];
        for j in 1..n {
            // When block j−1 runs, the planner holds j−1 .. j−1+window−1 and can stop at the end of the last.
            let last = (j - 1 + window - 1).min(n - 1);
            let mut exit = 0.0f64;
            for k in (j..=last).rev() {
                exit = run[k].entry_max.min(exit + 2.0 * run[k].accel * run[k].len);
            }
            // And it can only be reached by accelerating through block j−1 from its own entry.
            let reach = entry[j - 1] + 2.0 * run[j - 1].accel * run[j - 1].len;
            entry[j] = exit.min(reach).min(run[j].entry_max);
        }
        for j in 0..n {
            let b = &run[j];
            times[b.step] = profile_time(
                b.len,
                entry[j].sqrt(),
                entry[j + 1].sqrt(),
                b.nominal,
                b.accel,
            );
        }
    }
    times
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mv(x: f64, y: f64, f: f64) -> Step {
        Step::Move {
            to: [x, y],
            feed_mm_min: Some(f),
        }
    }

    #[test]
    fn a_long_move_accelerates_cruises_and_stops() {
        let m = Motion::default();
        // 100 mm at 50 mm/s with 500 mm/s²: 0.1 s to speed over 2.5 mm, the same to stop, 95 mm cruising.
        let t = step_times(&m, [0.0, 0.0], &[mv(100.0, 0.0, 3000.0)]);
        assert!((t[0] - (0.1 + 0.1 + 95.0 / 50.0)).abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn a_short_move_never_reaches_its_feed() {
        let m = Motion::default();
        // 1 mm from rest to rest at 500 mm/s²: a triangle peaking at sqrt(500) mm/s, 2 × sqrt(1/500) s.
        let t = step_times(&m, [0.0, 0.0], &[mv(1.0, 0.0, 6000.0)]);
        assert!((t[0] - 2.0 * (1.0f64 / 500.0).sqrt()).abs() < 1e-9, "{t:?}");
    }

    #[test]
    fn straight_on_keeps_the_speed_and_a_reversal_stops() {
        let m = Motion::default();
        let on = step_times(
            &m,
            [0.0, 0.0],
            &[mv(50.0, 0.0, 3000.0), mv(100.0, 0.0, 3000.0)],
        );
        let one = step_times(&m, [0.0, 0.0], &[mv(100.0, 0.0, 3000.0)]);
        assert!((on[0] + on[1] - one[0]).abs() < 1e-9, "{on:?} {one:?}");
        let back = step_times(
            &m,
            [0.0, 0.0],
            &[mv(50.0, 0.0, 3000.0), mv(0.0, 0.0, 3000.0)],
        );
        let half = step_times(&m, [0.0, 0.0], &[mv(50.0, 0.0, 3000.0)]);
        assert!((back[0] - half[0]).abs() < 1e-9 && (back[1] - half[0]).abs() < 1e-9);
    }

    #[test]
    fn a_right_angle_corner_slows_by_the_junction_deviation() {
        let m = Motion::default();
        // 90°: sin(θ/2) = 0.7071; v² = a·δ·s/(1−s) with the acceleration along the diagonal (500·√2).
        let v2 = junction_speed_sqr(&m, [1.0, 0.0], [0.0, 1.0]);
        let s = (0.5f64).sqrt();
        assert!(
            (v2 - 500.0 * 2f64.sqrt() * 0.01 * s / (1.0 - s)).abs() < 1e-9,
            "{v2}"
        );
        assert_eq!(junction_speed_sqr(&m, [1.0, 0.0], [-1.0, 0.0]), 0.0);
    }

    #[test]
    fn a_stop_between_moves_brings_the_machine_to_rest() {
        let m = Motion::default();
        let joined = step_times(
            &m,
            [0.0, 0.0],
            &[mv(50.0, 0.0, 3000.0), mv(100.0, 0.0, 3000.0)],
        );
        let stopped = step_times(
            &m,
            [0.0, 0.0],
            &[mv(50.0, 0.0, 3000.0), Step::Stop, mv(100.0, 0.0, 3000.0)],
        );
        // Braking to rest and starting again cost 0.05 s each over cruising (0.1 s for 2.5 mm instead of 0.05 s).
        let extra = stopped[0] + stopped[2] - joined[0] - joined[1];
        assert!((extra - 0.1).abs() < 1e-9, "{extra}");
        assert_eq!(stopped[1], 0.0);
    }

    #[test]
    fn the_look_ahead_limits_the_speed_of_many_tiny_moves() {
        let m = Motion {
            blocks: 3,
            ..Motion::default()
        };
        let steps: Vec<Step> = (1..=200).map(|i| mv(i as f64 * 0.1, 0.0, 6000.0)).collect();
        let short = step_times(&m, [0.0, 0.0], &steps).iter().sum::<f64>();
        let long = step_times(&Motion::default(), [0.0, 0.0], &steps)
            .iter()
            .sum::<f64>();
        // With 3 blocks it must be able to stop within the next two: it enters each at sqrt(2·500·0.2) ≈ 14.1
        // mm/s and peaks at sqrt(250) ≈ 15.8 mm/s inside it.
        assert!(short > 20.0 / 15.9 && short < 20.0 / 14.1, "{short}");
        assert!(long < short, "{long} {short}");
    }

    #[test]
    fn rapids_run_at_the_axis_rates_and_missing_settings_fall_back() {
        let mut s = GrblSettings::default();
        s.apply(110, "3000");
        s.apply(111, "6000");
        s.apply(120, "100");
        s.apply(121, "0");
        let (m, missing) = Motion::from_settings(&s, 15);
        assert_eq!(missing, vec![121, 11]);
        assert_eq!(m.max_rate_mm_min, [3000.0, 6000.0]);
        assert!((m.rapid_mm_s([1.0, 0.0]) - 50.0).abs() < 1e-9);
        assert!((m.rapid_mm_s([0.0, 1.0]) - 100.0).abs() < 1e-9);
    }
}
