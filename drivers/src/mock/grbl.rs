//! A strict mock GRBL 1.1 laser controller.
//!
//! It runs on a thread of its own and talks over a real pseudo-terminal ([`MockGrbl::pty`], the driver opens
//! [`MockGrbl::port_name`] like any serial port) or over an in-process [`Link`] ([`MockGrbl::in_process`]).
//!
//! What it models, after Grbl 1.1h:
//! - a 128-byte serial RX buffer: bytes arriving while it is full are **dropped** and counted
//!   ([`MockGrbl::overrun_bytes`]), so a driver that sends more than the buffer holds is caught;
//! - real-time bytes (`?`, `!`, `~`, 0x18, overrides) taken out of the stream on arrival;
//! - a line parser with the real `error:N` codes for bad G-code (long lines, bad words, modal conflicts,
//!   missing feed, unsupported commands, G-code during an alarm), `$` commands (`$$`, `$I`, `$G`, `$#`, `$X`,
//!   `$H`, `$n=v`);
//! - a 15-block planner that executes moves at their feed rate (times [`MockConfig::motion_speedup`]); `ok`
//!   means queued, and spindle/coolant changes and `G4` wait for the planner to empty, as on the firmware;
//! - laser mode (`$32`), `M3`/`M4`, `S` clamped to `$31..$30`, `G0` never firing in laser mode, the laser off
//!   in a feed hold;
//! - soft limits (`$20=1`): a move beyond the travel gives `ALARM:2` in place of its `ok`, which comes after
//!   the next soft reset, before the banner;
//! - after any `ALARM:N` the firmware's 500 ms pause (nothing parsed, status requests and a reset answered
//!   only after it); after a hard or soft limit (`ALARM:1`/`ALARM:2`) then `[MSG:Reset to continue]`, every reset
//!   received before that message thrown away, and no status report until a new reset;
//! - soft reset (`ALARM:3` when moving), the banner and `[MSG:]` lines, 1.1 status reports, with `WCO:` only
//!   in every 10th report when idle and every 30th when busy, and in the first after a reset or a change of
//!   offset ([`MockConfig::wco_countdown`] for a controller opened in the middle of its count);
//! - the work coordinate systems G54–G59 (`G10 L2`/`L20`, `G54`…`G59`, `$#`), and `$13=1` inch reports (status
//!   and `$#`);
//! - faults on demand: an alarm, an error, a reboot, the port closing, the replies stopping or garbled into line
//!   noise at line N; slow acknowledgements.
//!
//! It records every laser-on segment with its power, in work coordinates (mm).
//!
//! - motion as Grbl plans it: trapezoidal velocity profiles with the accelerations `$120`/`$121`, corner speeds
//!   from the junction deviation `$11`, feeds and rapids limited by `$110`/`$111`, re-planned over the blocks
//!   held each time one is added (stopping at the end of the last), moves without length dropped; status reports
//!   give the actual feed ([`MockGrbl::motion_seconds`] is the machine time spent moving).
//!
//! Not modelled: arcs (`G2`/`G3` give `error:20`), jogging (`$J=`), check mode (`$C`), startup lines (`$N`),
//! the deceleration of a feed hold (the head stops at once), Z acceleration, the safety door.

use crate::grbl::planner::{along, junction_speed_sqr, Motion};
use crate::grbl::response::machine_range;
use crate::link::{Link, LinkError};
use std::collections::{BTreeMap, VecDeque};
use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How the mock behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct MockConfig {
    /// Serial RX buffer size in bytes (Grbl: 128).
    pub rx_buffer: usize,
    /// Planner blocks (Grbl: 15).
    pub planner_blocks: usize,
    /// The `$n` settings (see [`MockConfig::default_settings`]).
    pub settings: BTreeMap<u16, f64>,
    /// The option letters of `[OPT:]` (`V` = variable spindle; add `Z` for a build whose homing sets the origin).
    pub options: String,
    /// The work coordinate offset (G54), mm: work = machine − WCO.
    pub wco: [f64; 3],
    /// How many status reports go by without `WCO:` before the first that carries it. Grbl counts down from
    /// 0 after a reset (so a board that reboots on open sends it in its first report); a controller that was
    /// talking to another program before the driver opened the port is anywhere in its cycle of 10 (idle) or
    /// 30 (busy) reports.
    pub wco_countdown: u32,
    /// The machine position at start, mm.
    pub start_mpos: [f64; 3],
    /// How much faster than real time moves run (1 = real time; `f64::INFINITY` = instant).
    pub motion_speedup: f64,
    /// Every line the mock sends arrives this much later (a slow USB link or a slow controller); the mock
    /// goes on reading and parsing meanwhile.
    pub ack_delay: Duration,
    /// Send the banner when the mock starts (a board that reboots on open); otherwise stay silent until asked.
    pub banner_on_open: bool,
    /// Send boot noise (garbage bytes, `error:7`, part of a settings dump) before the first banner.
    pub boot_noise: bool,
    /// Start in alarm, as after power-up with the homing lock.
    pub start_in_alarm: bool,
    /// The banner line (`Grbl 1.1h ['$' for help]`).
    pub banner: String,
    /// Faults on demand.
    pub faults: Faults,
}

/// Faults the mock produces at a G-code line (counted from 1 over the G-code lines it received, `$` commands
/// and empty lines not counted).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Faults {
    /// `(line, code)`: the line is accepted, then `ALARM:code` fires (as a limit switch would): motion stops,
    /// the laser goes off; codes 1 and 2 lock the controller until a soft reset.
    pub alarm_at_line: Option<(usize, u16)>,
    /// `(line, code)`: the line is answered with `error:code` instead of being executed.
    pub error_at_line: Option<(usize, u16)>,
    /// The mock closes the port when it receives this line.
    pub close_at_line: Option<usize>,
    /// The controller reboots (laser off, planner lost, banner) when it receives this line.
    pub reset_at_line: Option<usize>,
    /// From this line on the controller sends nothing at all (no `ok`, no status report, as when a USB-serial
    /// bridge's output dies); it still takes in and runs what it receives, this line included.
    pub stall_at_line: Option<usize>,
    /// This line's `ok` arrives garbled into line noise (bytes that are no GRBL message, as from a noisy cable);
    /// the line itself is executed.
    pub garble_ok_at_line: Option<usize>,
    /// From this line on every line the controller sends arrives garbled into noise (a broken cable, a wrong
    /// baud rate); the controller itself goes on working.
    pub noise_from_line: Option<usize>,
    /// A command that waits for the planner to empty (`M5`, a lone `S`, `M8`, …) is answered this long after the
    /// motion ended; status reports meanwhile say Idle (on the firmware the report can come just before the
    /// `ok`).
    pub sync_ok_delay: Option<std::time::Duration>,
}

/// What a garbled line turns into: high bytes, a NUL and an escape around the remains of the text.
const NOISE: &[u8] = &[0xfe, 0x9c, b'o', 0x00, 0x1b, b'#', 0xff, b'\r', b'\n'];

impl MockConfig {
    /// Grbl 1.1h defaults for a 400 × 300 mm laser: laser mode on, `$30=1000`, soft limits and homing on, MPos
    /// reports.
    pub fn default_settings() -> BTreeMap<u16, f64> {
        let pairs: [(u16, f64); 34] = [
            (0, 10.0),
            (1, 25.0),
            (2, 0.0),
            (3, 0.0),
            (4, 0.0),
            (5, 0.0),
            (6, 0.0),
            (10, 1.0),
            (11, 0.01),
            (12, 0.002),
            (13, 0.0),
            (20, 1.0),
            (21, 0.0),
            (22, 1.0),
            (23, 0.0),
            (24, 25.0),
            (25, 500.0),
            (26, 250.0),
            (27, 1.0),
            (30, 1000.0),
            (31, 0.0),
            (32, 1.0),
            (100, 80.0),
            (101, 80.0),
            (102, 250.0),
            (110, 6000.0),
            (111, 6000.0),
            (112, 500.0),
            (120, 500.0),
            (121, 500.0),
            (122, 10.0),
            (130, 400.0),
            (131, 300.0),
            (132, 10.0),
        ];
        pairs.into_iter().collect()
    }
}

impl Default for MockConfig {
    fn default() -> Self {
        MockConfig {
            rx_buffer: 128,
            planner_blocks: 15,
            settings: MockConfig::default_settings(),
            options: "V".into(),
            // Homed machine (0, 0) is the back-right corner; the work origin is the bed's front-left corner,
            // where the head starts.
            wco: [-400.0, -300.0, 0.0],
            start_mpos: [-400.0, -300.0, 0.0],
            wco_countdown: 0,
            motion_speedup: 1.0,
            ack_delay: Duration::ZERO,
            banner_on_open: true,
            boot_noise: false,
            start_in_alarm: false,
            banner: BANNER.into(),
            faults: Faults::default(),
        }
    }
}

/// One laser-on segment, in work coordinates (mm).
#[derive(Debug, Clone, PartialEq)]
pub struct Burn {
    /// Where the segment started.
    pub from: [f64; 2],
    /// Where it ended.
    pub to: [f64; 2],
    /// The S value in force (clamped to `$31..$30`).
    pub s: f64,
    /// `true` for `M3` (constant), `false` for `M4` (dynamic).
    pub constant: bool,
    /// `true` when the move was a `G0` (only possible with laser mode off).
    pub rapid: bool,
}

/// Consecutive burns that join end to start at the same power, as one polyline.
#[derive(Debug, Clone, PartialEq)]
pub struct BurnPath {
    /// The points in work coordinates (mm).
    pub points: Vec<[f64; 2]>,
    /// The S value.
    pub s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Spindle {
    Off,
    Cw,
    Ccw,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Modal {
    rapid: bool,
    absolute: bool,
    inches: bool,
    feed: f64,
    s: f64,
    spindle: Spindle,
    flood: bool,
    /// The work coordinate system: 0 = G54 … 5 = G59.
    coord: usize,
}

impl Modal {
    fn reset() -> Modal {
        Modal {
            rapid: true,
            absolute: true,
            inches: false,
            feed: 0.0,
            s: 0.0,
            spindle: Spindle::Off,
            flood: false,
            coord: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum St {
    Idle,
    Run,
    /// Feed hold; the time when the deceleration is over (`Hold:1` until then, `Hold:0` after).
    Hold(Instant),
    Alarm,
}

#[derive(Debug, Clone, Copy)]
struct Block {
    target: [f64; 3],
    rapid: bool,
    s: f64,
    spindle: Spindle,
    /// Length, mm.
    len: f64,
    /// Direction in the XY plane.
    unit: [f64; 2],
    /// The speed it cruises at: the feed, at most what the axes allow, mm/s.
    nominal: f64,
    /// The acceleration the axes allow along it, mm/s².
    accel: f64,
    /// The most its entry speed² may be: the corner's junction speed and both nominal speeds, (mm/s)².
    entry_max: f64,
    /// The entry speed² the planner gives it now, (mm/s)².
    entry: f64,
}

#[derive(Debug, Clone, Copy)]
struct Exec {
    block: Block,
    start: [f64; 3],
    seg_start: [f64; 3],
    len: f64,
    done: f64,
    /// The speed now, mm/s.
    v: f64,
}

/// An alarm's delay (see [`Sim::lock`]).
#[derive(Debug, Clone, Copy)]
struct Lock {
    until: Instant,
    critical: bool,
    status_asked: bool,
    reset_asked: bool,
}

/// A parsed G-code line, applied when the planner allows.
#[derive(Debug, Clone)]
struct Cmd {
    modal: Modal,
    motion_target: Option<[f64; 3]>,
    dwell_s: Option<f64>,
    sync: bool,
    fault_alarm: Option<u16>,
    /// `G10 L2`/`L20`: the coordinate system (0 = G54) and its new values per axis (mm); with L20 the values are
    /// where the current position is to be in that system.
    set_coord: Option<(usize, [Option<f64>; 3], bool)>,
}

enum Pending {
    Cmd(Cmd),
    Dwell(Instant),
    /// A command whose wait for the planner ended; applied at that time.
    Synced(Cmd, Instant),
}

struct Sim {
    cfg: MockConfig,
    settings: BTreeMap<u16, f64>,
    rx: VecDeque<u8>,
    overrun: usize,
    max_rx: usize,
    max_planner: usize,
    out: VecDeque<(Instant, Vec<u8>)>,
    state: St,
    critical: bool,
    /// The 500 ms Grbl waits after printing `ALARM:N` (it sits in a delay: nothing is parsed, no status is
    /// answered, a soft reset is remembered, or for a hard or soft limit thrown away).
    lock: Option<Lock>,
    ok_owed: bool,
    /// The work coordinate systems G54–G59, mm.
    coords: [[f64; 3]; 6],
    /// Status reports left before the next that carries `WCO:`.
    wco_counter: u32,
    pos: [f64; 3],
    plan_pos: [f64; 3],
    modal: Modal,
    planner: VecDeque<Block>,
    current: Option<Exec>,
    pending: Option<Pending>,
    burns: Vec<Burn>,
    /// The speed a finished block left the machine at, for the next, mm/s.
    v_carry: f64,
    /// Seconds of simulated motion so far.
    motion_s: f64,
    lines: Vec<String>,
    gcode_count: usize,
    resets: usize,
    closed: bool,
    hung_up: bool,
    last_tick: Instant,
    /// Output is thrown away (a stall).
    mute: bool,
    /// The next `ok` is garbled.
    garble_ok: bool,
    /// Every line sent is garbled.
    noise: bool,
}

const BANNER: &str = "Grbl 1.1h ['$' for help]";

/// The longest step the motion is integrated in, seconds of machine time.
const MOTION_STEP_S: f64 = 0.0005;

/// Moves the running block on by at most `dt` seconds: accelerating towards its nominal speed, cruising, or
/// decelerating so as to reach the entry speed of `next` (a stop when there is none) exactly at its end.
/// Returns the time used (less than `dt` when the block ends within it).
fn step_motion(e: &mut Exec, next: Option<&Block>, dt: f64) -> f64 {
    let b = e.block;
    let left = e.len - e.done;
    if left <= 1e-9 {
        // What is left is rounding: the block is done.
        e.done = e.len;
        return 0.0;
    }
    let exit = next.map_or(0.0, |n| n.entry.sqrt()).min(b.nominal);
    let v = e.v;
    let stop_d = (v * v - exit * exit) / (2.0 * b.accel);
    let a = if stop_d >= left - 1e-9 {
        // Brake so as to arrive at `exit` right at the end.
        -(v * v - exit * exit).max(0.0) / (2.0 * left)
    } else if v < b.nominal {
        b.accel
    } else {
        0.0
    };
    let mut v1 = v + a * dt;
    if a > 0.0 {
        v1 = v1.min(b.nominal);
    } else if a < 0.0 {
        v1 = v1.max(exit).max(0.0);
    }
    let d = 0.5 * (v + v1) * dt;
    if d >= left || (v1 <= 1e-9 && a < 0.0) {
        // The block ends within this step: the time to cover what is left at the mean speed.
        let mean = (0.5 * (v + v1)).max(1e-9);
        let t = (left / mean).min(dt);
        e.done = e.len;
        e.v = if a < 0.0 { exit } else { v1 };
        return t;
    }
    e.done += d;
    e.v = v1;
    dt
}

/// How long Grbl 1.1h pauses after printing `ALARM:N`.
const ALARM_DELAY: Duration = Duration::from_millis(500);

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn fmt3(v: f64) -> String {
    format!("{v:.3}")
}

impl Sim {
    fn new(cfg: MockConfig, now: Instant) -> Sim {
        let mut sim = Sim {
            settings: cfg.settings.clone(),
            rx: VecDeque::new(),
            overrun: 0,
            max_rx: 0,
            max_planner: 0,
            out: VecDeque::new(),
            state: if cfg.start_in_alarm {
                St::Alarm
            } else {
                St::Idle
            },
            critical: false,
            lock: None,
            ok_owed: false,
            coords: {
                let mut c = [[0.0; 3]; 6];
                c[0] = cfg.wco;
                c
            },
            wco_counter: cfg.wco_countdown,
            pos: cfg.start_mpos,
            plan_pos: cfg.start_mpos,
            modal: Modal::reset(),
            planner: VecDeque::new(),
            current: None,
            pending: None,
            burns: Vec::new(),
            v_carry: 0.0,
            motion_s: 0.0,
            lines: Vec::new(),
            gcode_count: 0,
            resets: 0,
            closed: false,
            hung_up: false,
            last_tick: now,
            mute: false,
            garble_ok: false,
            noise: false,
            cfg,
        };
        if sim.cfg.boot_noise {
            sim.out.push_back((now, vec![0xfe, 0x00, b'\r', b'\n']));
            sim.say("error:7", now);
            sim.say("$0=10", now);
            sim.say("$1=25", now);
        }
        if sim.cfg.banner_on_open {
            sim.banner(now);
        }
        sim
    }

    fn setting(&self, n: u16) -> f64 {
        self.settings.get(&n).copied().unwrap_or(0.0)
    }

    fn laser_mode(&self) -> bool {
        self.setting(32) != 0.0
    }

    fn say(&mut self, text: &str, now: Instant) {
        let release = now + self.cfg.ack_delay;
        let release = self.out.back().map_or(release, |(t, _)| release.max(*t));
        let garbled = self.noise || (self.garble_ok && text == "ok");
        if self.garble_ok && text == "ok" {
            self.garble_ok = false;
        }
        let bytes = if garbled {
            NOISE.to_vec()
        } else {
            let mut bytes = text.as_bytes().to_vec();
            bytes.extend_from_slice(b"\r\n");
            bytes
        };
        self.out.push_back((release, bytes));
    }

    fn banner(&mut self, now: Instant) {
        self.say("", now);
        let banner = self.cfg.banner.clone();
        self.say(&banner, now);
        if self.state == St::Alarm {
            self.say("[MSG:'$H'|'$X' to unlock]", now);
        }
    }

    fn wpos(&self, m: [f64; 3]) -> [f64; 2] {
        let w = self.wco();
        [m[0] - w[0], m[1] - w[1]]
    }

    /// The offset of the work coordinate system in use.
    fn wco(&self) -> [f64; 3] {
        self.coords[self.modal.coord.min(5)]
    }

    /// A length as `$13` reports it: mm, or inches with 4 decimals.
    fn report_len(&self, v: f64) -> String {
        if self.setting(13) != 0.0 {
            format!("{:.4}", v / 25.4)
        } else {
            fmt3(v)
        }
    }

    fn report_xyz(&self, p: [f64; 3]) -> String {
        format!(
            "{},{},{}",
            self.report_len(p[0]),
            self.report_len(p[1]),
            self.report_len(p[2])
        )
    }

    /// Whether the laser emits at this moment.
    fn firing(&self) -> bool {
        let on = self.modal.spindle != Spindle::Off && self.effective_s(self.modal.s) > 0.0;
        if !self.laser_mode() {
            return on;
        }
        matches!(self.state, St::Run)
            && self.current.is_some_and(|e| {
                !e.block.rapid && e.block.spindle != Spindle::Off && e.block.s > 0.0
            })
    }

    fn effective_s(&self, s: f64) -> f64 {
        if s <= 0.0 {
            return 0.0;
        }
        s.clamp(self.setting(31), self.setting(30).max(self.setting(31)))
    }

    // ---- input ----

    fn feed(&mut self, bytes: &[u8], now: Instant) {
        for &b in bytes {
            match b {
                b'?' => self.status(now),
                b'!' => self.hold(now),
                b'~' => self.resume(now),
                0x18 => match &mut self.lock {
                    // Grbl clears any reset that came in while it printed a limit alarm.
                    Some(lock) if lock.critical => {}
                    Some(lock) => lock.reset_asked = true,
                    None => self.soft_reset(now),
                },
                0x80..=0xff => {} // real-time overrides and unknown high bytes: taken out of the stream
                _ => {
                    if self.rx.len() >= self.cfg.rx_buffer {
                        self.overrun += 1;
                    } else {
                        self.rx.push_back(b);
                        self.max_rx = self.max_rx.max(self.rx.len());
                    }
                }
            }
        }
    }

    fn status(&mut self, now: Instant) {
        if self.critical {
            return;
        }
        if let Some(lock) = &mut self.lock {
            lock.status_asked = true;
            return;
        }
        let state = match self.state {
            St::Idle => "Idle".to_string(),
            St::Run => "Run".to_string(),
            St::Hold(t) => format!("Hold:{}", if now >= t { 0 } else { 1 }),
            St::Alarm => "Alarm".to_string(),
        };
        let mpos = self.current_pos();
        let mask = self.setting(10) as u32;
        let w = self.wco();
        let (name, p) = if mask & 1 != 0 {
            ("MPos", mpos)
        } else {
            ("WPos", [mpos[0] - w[0], mpos[1] - w[1], mpos[2] - w[2]])
        };
        let mut r = format!("<{state}|{name}:{}", self.report_xyz(p));
        if mask & 2 != 0 {
            let blocks = self.cfg.planner_blocks - self.planner.len().min(self.cfg.planner_blocks);
            r.push_str(&format!(
                "|Bf:{blocks},{}",
                self.cfg.rx_buffer - self.rx.len()
            ));
        }
        let feed = if self.state == St::Run {
            self.current.map_or(0.0, |e| e.v * 60.0)
        } else {
            0.0
        };
        let s = if self.firing() {
            self.effective_s(self.modal.s)
        } else {
            0.0
        };
        let feed = if self.setting(13) != 0.0 {
            format!("{:.1}", feed / 25.4)
        } else {
            format!("{}", feed.round())
        };
        r.push_str(&format!("|FS:{feed},{}", s.round()));
        // Grbl counts reports down and puts the offset into the one that reaches 0, then starts again from 9 when
        // idle or 29 when busy (moving, in a hold); a change of offset sets the count to 0.
        if self.wco_counter > 0 {
            self.wco_counter -= 1;
        } else {
            self.wco_counter = if matches!(self.state, St::Run | St::Hold(_)) {
                29
            } else {
                9
            };
            r.push_str(&format!("|WCO:{}", self.report_xyz(w)));
        }
        let mut acc = String::new();
        match self.modal.spindle {
            Spindle::Cw => acc.push('S'),
            Spindle::Ccw => acc.push('C'),
            Spindle::Off => {}
        }
        if self.modal.flood {
            acc.push('F');
        }
        if !acc.is_empty() {
            r.push_str(&format!("|A:{acc}"));
        }
        r.push('>');
        self.say(&r, now);
    }

    fn current_pos(&self) -> [f64; 3] {
        match self.current {
            Some(e) => lerp(
                e.start,
                e.block.target,
                if e.len > 0.0 { e.done / e.len } else { 1.0 },
            ),
            None => self.pos,
        }
    }

    /// Records the laser-on part of the current move up to now and starts a new segment there.
    fn cut_segment(&mut self) {
        let laser = self.laser_mode();
        let s_now = self.current.map(|e| self.effective_s(e.block.s));
        if let (Some(mut e), Some(s)) = (self.current, s_now) {
            let here = lerp(
                e.start,
                e.block.target,
                if e.len > 0.0 { e.done / e.len } else { 1.0 },
            );
            let fires = e.block.spindle != Spindle::Off && s > 0.0 && (!laser || !e.block.rapid);
            if fires && dist3(e.seg_start, here) > 1e-9 {
                let from = self.wpos(e.seg_start);
                self.burns.push(Burn {
                    from,
                    to: self.wpos(here),
                    s,
                    constant: e.block.spindle == Spindle::Cw,
                    rapid: e.block.rapid,
                });
            }
            e.seg_start = here;
            self.current = Some(e);
        }
    }

    fn hold(&mut self, now: Instant) {
        match self.state {
            St::Run => {
                self.cut_segment();
                // The deceleration is not modelled: the head stands still from here, and starts again from rest.
                if let Some(e) = &mut self.current {
                    e.v = 0.0;
                }
                self.v_carry = 0.0;
                let decel =
                    Duration::from_secs_f64((0.05 / self.cfg.motion_speedup.max(1e-3)).min(0.05));
                self.state = St::Hold(now + decel);
            }
            St::Idle => self.state = St::Hold(now),
            St::Hold(_) | St::Alarm => {}
        }
    }

    fn resume(&mut self, now: Instant) {
        if let St::Hold(_) = self.state {
            if self.laser_mode() && self.modal.spindle != Spindle::Off {
                self.say("[MSG:Restoring spindle]", now);
            }
            self.state = if self.current.is_some() || !self.planner.is_empty() {
                St::Run
            } else {
                St::Idle
            };
        }
    }

    fn stop_motion(&mut self) {
        self.cut_segment();
        self.pos = self.current_pos();
        self.current = None;
        self.v_carry = 0.0;
        self.planner.clear();
        self.pending = None;
        self.plan_pos = self.pos;
    }

    fn soft_reset(&mut self, now: Instant) {
        let moving = matches!(self.state, St::Run) || matches!(self.state, St::Hold(t) if now < t);
        self.stop_motion();
        self.rx.clear();
        self.modal = Modal::reset();
        self.resets += 1;
        if moving {
            self.state = St::Alarm;
            self.say("ALARM:3", now);
            // The 500 ms pause after an alarm line, before the reset goes on.
            self.out.push_back((now + ALARM_DELAY, Vec::new()));
        } else if self.state != St::Alarm {
            self.state = St::Idle;
        }
        if self.ok_owed {
            self.say("ok", now);
            self.ok_owed = false;
        }
        self.critical = false;
        self.lock = None;
        self.wco_counter = 0;
        self.banner(now);
    }

    fn reboot(&mut self, now: Instant) {
        self.stop_motion();
        self.rx.clear();
        self.modal = Modal::reset();
        self.resets += 1;
        self.critical = false;
        self.lock = None;
        self.ok_owed = false;
        self.wco_counter = 0;
        self.state = if self.setting(22) != 0.0 {
            St::Alarm
        } else {
            St::Idle
        };
        self.banner(now);
    }

    fn alarm(&mut self, code: u16, now: Instant) {
        self.stop_motion();
        self.modal.spindle = Spindle::Off;
        self.modal.flood = false;
        self.state = St::Alarm;
        self.say(&format!("ALARM:{code}"), now);
        // Grbl waits 500 ms after the alarm line (so that it leaves the serial buffer) before anything else.
        self.lock = Some(Lock {
            until: now + ALARM_DELAY,
            critical: code == 1 || code == 2,
            status_asked: false,
            reset_asked: false,
        });
    }

    /// Ends the alarm's delay when it is over: a hard or soft limit then asks for a reset and blocks until a new
    /// one comes (no status reports meanwhile); any other alarm answers what was asked during the delay.
    fn end_lock(&mut self, now: Instant) {
        let Some(lock) = self.lock else { return };
        if now < lock.until {
            return;
        }
        self.lock = None;
        if lock.critical {
            self.critical = true;
            self.say("[MSG:Reset to continue]", now);
            return;
        }
        if lock.status_asked {
            self.status(now);
        }
        if lock.reset_asked {
            self.soft_reset(now);
        }
    }

    // ---- time ----

    fn tick(&mut self, now: Instant) {
        let dt = now.saturating_duration_since(self.last_tick).as_secs_f64();
        self.last_tick = now;
        self.advance(dt);
        self.end_lock(now);
        // Parse and queue what the buffers allow; several lines per tick.
        for _ in 0..64 {
            if !self.step_parser(now) {
                break;
            }
        }
    }

    fn advance_to(&mut self, now: Instant) {
        let dt = now.saturating_duration_since(self.last_tick).as_secs_f64();
        self.last_tick = now;
        self.advance(dt);
    }

    /// Runs the machine for `dt` seconds of real time (times the speed-up). Each block follows a trapezoidal
    /// profile: it accelerates at its acceleration up to its nominal speed and decelerates in time to enter the
    /// next block at the speed the planner gave it (or to stop at the end of the last block held), integrated in
    /// steps of at most [`MOTION_STEP_S`].
    fn advance(&mut self, dt: f64) {
        if self.state != St::Run {
            return;
        }
        let mut budget = dt * self.cfg.motion_speedup;
        loop {
            if self.current.is_none() {
                let Some(block) = self.planner.pop_front() else {
                    break;
                };
                self.current = Some(Exec {
                    block,
                    start: self.pos,
                    seg_start: self.pos,
                    len: block.len,
                    done: 0.0,
                    v: self.v_carry,
                });
            }
            let Some(mut e) = self.current else { break };
            if budget.is_infinite() {
                e.done = e.len;
            } else {
                while budget > 0.0 && e.done < e.len {
                    let used = step_motion(&mut e, self.planner.front(), budget.min(MOTION_STEP_S));
                    budget -= used;
                    self.motion_s += used;
                }
            }
            if e.len - e.done <= 1e-9 {
                e.done = e.len;
                self.current = Some(e);
                self.cut_segment();
                self.pos = e.block.target;
                self.v_carry = e.v;
                self.current = None;
            } else {
                self.current = Some(e);
                break;
            }
        }
        if self.current.is_none() && self.planner.is_empty() {
            self.state = St::Idle;
            self.v_carry = 0.0;
        }
    }

    /// Plans the blocks held as Grbl does on every new block: backwards from a stop at the end of the last one,
    /// each entry speed at most its corner's and what decelerating through it allows; then forwards from the
    /// block running now, at most what accelerating allows.
    fn replan(&mut self) {
        let mut exit = 0.0f64;
        for b in self.planner.iter_mut().rev() {
            b.entry = b.entry_max.min(exit + 2.0 * b.accel * b.len);
            exit = b.entry;
        }
        let mut reach = match &self.current {
            Some(e) => e.v * e.v + 2.0 * e.block.accel * (e.len - e.done),
            None => self.v_carry * self.v_carry,
        };
        for b in self.planner.iter_mut() {
            b.entry = b.entry.min(reach);
            reach = b.entry + 2.0 * b.accel * b.len;
        }
    }

    /// The machine's motion settings as the planner uses them.
    fn motion(&self) -> Motion {
        let positive = |n: u16, fallback: f64| {
            let v = self.setting(n);
            if v > 0.0 {
                v
            } else {
                fallback
            }
        };
        Motion {
            accel_mm_s2: [positive(120, 10.0), positive(121, 10.0)],
            max_rate_mm_min: [positive(110, 500.0), positive(111, 500.0)],
            junction_deviation_mm: self.setting(11).max(0.0),
            blocks: self.cfg.planner_blocks,
        }
    }

    fn motion_idle(&self) -> bool {
        self.current.is_none()
            && self.planner.is_empty()
            && matches!(self.state, St::Idle | St::Alarm)
    }

    /// One parser step; `false` when nothing more can be done now.
    fn step_parser(&mut self, now: Instant) -> bool {
        if self.critical || self.lock.is_some() {
            return false;
        }
        if let Some(p) = self.pending.take() {
            match p {
                Pending::Dwell(until) => {
                    if now < until {
                        self.pending = Some(Pending::Dwell(until));
                        return false;
                    }
                    self.say("ok", now);
                    return true;
                }
                Pending::Synced(cmd, at) => {
                    if now < at {
                        self.pending = Some(Pending::Synced(cmd, at));
                        return false;
                    }
                    self.apply(cmd, now);
                    return true;
                }
                Pending::Cmd(cmd) => {
                    if cmd.sync && !self.motion_idle() {
                        self.pending = Some(Pending::Cmd(cmd));
                        return false;
                    }
                    if let (true, Some(delay)) = (cmd.sync, self.cfg.faults.sync_ok_delay) {
                        self.pending = Some(Pending::Synced(cmd, now + delay));
                        return false;
                    }
                    if cmd.motion_target.is_some() && self.planner.len() >= self.cfg.planner_blocks
                    {
                        self.pending = Some(Pending::Cmd(cmd));
                        return false;
                    }
                    self.apply(cmd, now);
                    return true;
                }
            }
        }
        let Some(end) = self.rx.iter().position(|&b| b == b'\n' || b == b'\r') else {
            return false;
        };
        let raw: Vec<u8> = self.rx.drain(..=end).collect();
        let line = String::from_utf8_lossy(&raw[..raw.len() - 1]).to_string();
        self.line(&line, now);
        true
    }

    fn line(&mut self, raw: &str, now: Instant) {
        let cleaned = clean(raw);
        if cleaned.is_empty() {
            self.say("ok", now);
            return;
        }
        if cleaned.len() > 79 {
            self.say("error:11", now);
            return;
        }
        if cleaned.starts_with('$') {
            self.system(&cleaned, now);
            return;
        }
        self.gcode_count += 1;
        let n = self.gcode_count;
        let f = self.cfg.faults.clone();
        if f.close_at_line == Some(n) {
            self.closed = true;
            return;
        }
        if f.reset_at_line == Some(n) {
            self.reboot(now);
            return;
        }
        if f.stall_at_line == Some(n) {
            self.mute = true;
        }
        if f.garble_ok_at_line == Some(n) {
            self.garble_ok = true;
        }
        if f.noise_from_line == Some(n) {
            self.noise = true;
        }
        if let Some((_, code)) = f.error_at_line.filter(|(l, _)| *l == n) {
            self.say(&format!("error:{code}"), now);
            return;
        }
        if self.state == St::Alarm {
            self.say("error:9", now);
            return;
        }
        match parse_gcode(&cleaned, &self.modal) {
            Err(code) => self.say(&format!("error:{code}"), now),
            Ok(mut cmd) => {
                cmd.fault_alarm = f.alarm_at_line.filter(|(l, _)| *l == n).map(|(_, c)| c);
                self.lines.push(cleaned);
                self.pending = Some(Pending::Cmd(cmd));
            }
        }
    }

    fn apply(&mut self, cmd: Cmd, now: Instant) {
        if cmd.modal.coord != self.modal.coord {
            self.wco_counter = 0;
        }
        if let Some((system, values, l20)) = cmd.set_coord {
            let here = self.plan_pos;
            for (k, v) in values.iter().enumerate() {
                if let Some(v) = v {
                    self.coords[system][k] = if l20 { here[k] - v } else { *v };
                }
            }
            if system == cmd.modal.coord {
                self.wco_counter = 0;
            }
        }
        if let Some(t) = cmd.motion_target {
            let mut m = self.plan_pos;
            for k in 0..3 {
                if !t[k].is_nan() {
                    m[k] = if cmd.modal.absolute {
                        t[k] + self.coords[cmd.modal.coord][k]
                    } else {
                        self.plan_pos[k] + t[k]
                    };
                }
            }
            if self.setting(20) != 0.0 && !self.within_travel(m) {
                self.modal = cmd.modal;
                self.ok_owed = true;
                self.alarm(2, now);
                return;
            }
            self.modal = cmd.modal;
            let len = dist3(self.plan_pos, m);
            // Grbl drops a move without a single step.
            if len > 1e-6 {
                let motion = self.motion();
                let d = [m[0] - self.plan_pos[0], m[1] - self.plan_pos[1]];
                let xy = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let unit = if xy > 1e-9 {
                    [d[0] / xy, d[1] / xy]
                } else {
                    [0.0, 0.0]
                };
                let rapid = along(motion.max_rate_mm_min, unit) / 60.0;
                let nominal = if cmd.modal.rapid {
                    rapid
                } else {
                    (cmd.modal.feed / 60.0).min(rapid)
                };
                let accel = along(motion.accel_mm_s2, unit).max(1e-3);
                // The corner with the block before, when the machine is still moving or has blocks queued.
                let prev = self
                    .planner
                    .back()
                    .copied()
                    .or(self.current.map(|e| e.block));
                let entry_max = match prev {
                    Some(p) => junction_speed_sqr(&motion, p.unit, unit)
                        .min(p.nominal * p.nominal)
                        .min(nominal * nominal),
                    None => 0.0,
                };
                self.plan_pos = m;
                self.max_planner = self.max_planner.max(self.planner.len() + 1);
                self.planner.push_back(Block {
                    target: m,
                    rapid: cmd.modal.rapid,
                    s: cmd.modal.s,
                    spindle: cmd.modal.spindle,
                    len,
                    unit,
                    nominal,
                    accel,
                    entry_max,
                    entry: 0.0,
                });
                self.replan();
                if self.state == St::Idle {
                    self.state = St::Run;
                }
            }
        } else {
            self.modal = cmd.modal;
        }
        if let Some(p) = cmd.dwell_s {
            let secs = p / self.cfg.motion_speedup.max(1e-3);
            self.pending = Some(Pending::Dwell(
                now + Duration::from_secs_f64(secs.min(3600.0)),
            ));
            return;
        }
        self.say("ok", now);
        if let Some(code) = cmd.fault_alarm {
            self.alarm(code, now);
        }
    }

    fn within_travel(&self, m: [f64; 3]) -> bool {
        let force = self.cfg.options.contains('Z');
        let mask = self.setting(23) as u32;
        (0..3).all(|i| {
            let travel = self.setting(130 + i as u16);
            if i == 2 && travel == 0.0 {
                return true;
            }
            let r = machine_range(travel, force, mask & (1 << i) != 0);
            m[i] >= r[0] - 1e-6 && m[i] <= r[1] + 1e-6
        })
    }

    fn system(&mut self, cmd: &str, now: Instant) {
        let busy = !matches!(self.state, St::Idle | St::Alarm) || !self.motion_idle();
        match cmd {
            "$" => {
                self.say(
                    "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]",
                    now,
                );
                self.say("ok", now);
            }
            _ if busy => self.say("error:8", now),
            "$$" => {
                let dump: Vec<String> = self
                    .settings
                    .iter()
                    .map(|(n, v)| {
                        if v.fract() == 0.0 && *n < 100 && !matches!(n, 11 | 12 | 24..=27 | 30 | 31)
                        {
                            format!("${n}={}", *v as i64)
                        } else {
                            format!("${n}={}", fmt3(*v))
                        }
                    })
                    .collect();
                for l in dump {
                    self.say(&l, now);
                }
                self.say("ok", now);
            }
            "$I" => {
                self.say("[VER:1.1h.20190830:]", now);
                let opt = format!(
                    "[OPT:{},{},{}]",
                    self.cfg.options, self.cfg.planner_blocks, self.cfg.rx_buffer
                );
                self.say(&opt, now);
                self.say("ok", now);
            }
            "$G" => {
                let m = self.modal;
                let gc = format!(
                    "[GC:{} G{} G17 {} {} G94 {} {} T0 F{} S{}]",
                    if m.rapid { "G0" } else { "G1" },
                    54 + m.coord,
                    if m.inches { "G20" } else { "G21" },
                    if m.absolute { "G90" } else { "G91" },
                    match m.spindle {
                        Spindle::Off => "M5",
                        Spindle::Cw => "M3",
                        Spindle::Ccw => "M4",
                    },
                    if m.flood { "M8" } else { "M9" },
                    m.feed.round(),
                    m.s.round()
                );
                self.say(&gc, now);
                self.say("ok", now);
            }
            "$#" => {
                // In the units of `$13`, like the status reports.
                let zero = self.report_xyz([0.0; 3]);
                for (i, name) in ["G54", "G55", "G56", "G57", "G58", "G59"]
                    .iter()
                    .enumerate()
                {
                    let v = self.report_xyz(self.coords[i]);
                    self.say(&format!("[{name}:{v}]"), now);
                }
                for name in ["G28", "G30", "G92"] {
                    self.say(&format!("[{name}:{zero}]"), now);
                }
                let tlo = self.report_len(0.0);
                self.say(&format!("[TLO:{tlo}]"), now);
                self.say(&format!("[PRB:{zero}:0]"), now);
                self.say("ok", now);
            }
            "$X" => {
                if self.state == St::Alarm {
                    self.state = St::Idle;
                    self.say("[MSG:Caution: Unlocked]", now);
                }
                self.say("ok", now);
            }
            "$H" => {
                if self.setting(22) == 0.0 {
                    self.say("error:5", now);
                } else {
                    self.pos = [0.0, 0.0, 0.0];
                    self.plan_pos = self.pos;
                    self.state = St::Idle;
                    self.say("ok", now);
                }
            }
            _ => {
                let Some((n, v)) = cmd[1..].split_once('=') else {
                    self.say("error:3", now);
                    return;
                };
                let (Ok(n), Ok(v)) = (n.parse::<u16>(), v.parse::<f64>()) else {
                    self.say(
                        if n.parse::<u16>().is_ok() {
                            "error:2"
                        } else {
                            "error:3"
                        },
                        now,
                    );
                    return;
                };
                if !self.settings.contains_key(&n) {
                    self.say("error:3", now);
                } else if v < 0.0 {
                    self.say("error:4", now);
                } else if n == 20 && v != 0.0 && self.setting(22) == 0.0 {
                    self.say("error:10", now);
                } else {
                    self.settings.insert(n, v);
                    self.say("ok", now);
                }
            }
        }
    }

    fn take_due(&mut self, now: Instant) -> Vec<u8> {
        let mut out = Vec::new();
        if self.mute {
            self.out.retain(|(t, _)| *t > now);
            return out;
        }
        while let Some((t, _)) = self.out.front() {
            if *t > now {
                break;
            }
            if let Some((_, b)) = self.out.pop_front() {
                out.extend(b);
            }
        }
        out
    }

    fn next_wakeup(&self, now: Instant) -> Duration {
        let mut wait = Duration::from_millis(2);
        if let Some(lock) = &self.lock {
            wait = wait.min(lock.until.saturating_duration_since(now));
        }
        if let Some((t, _)) = self.out.front() {
            wait = wait.min(t.saturating_duration_since(now));
        }
        wait
    }
}

fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// What Grbl keeps of a line: no spaces, no comments, upper case.
fn clean(raw: &str) -> String {
    let mut out = String::new();
    let mut paren = false;
    for c in raw.chars() {
        match c {
            '(' => paren = true,
            ')' if paren => paren = false,
            _ if paren => {}
            ';' => break,
            c if c.is_whitespace() || c.is_control() => {}
            c => out.push(c.to_ascii_uppercase()),
        }
    }
    out
}

/// Parses one cleaned G-code line against the modal state, with Grbl's error codes.
fn parse_gcode(line: &str, modal: &Modal) -> Result<Cmd, u16> {
    let b = line.as_bytes();
    let mut i = 0;
    let mut m = *modal;
    let mut seen_words = 0u32;
    let mut motion: Option<bool> = None; // Some(rapid)
    let mut dwell = false;
    let mut units: Option<bool> = None;
    let mut distance: Option<bool> = None;
    let mut spindle: Option<Spindle> = None;
    let mut coolant: Option<bool> = None;
    let mut program_end = false;
    let mut coord_data = false;
    let mut coord_select: Option<usize> = None;
    let mut xyz: [Option<f64>; 3] = [None; 3];
    let (mut f, mut s, mut p, mut l) = (None, None, None, None);
    while i < b.len() {
        let letter = b[i] as char;
        if !letter.is_ascii_uppercase() {
            return Err(1);
        }
        i += 1;
        let start = i;
        if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
            i += 1;
        }
        while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
            i += 1;
        }
        let text = &line[start..i];
        let value: f64 = text.parse().map_err(|_| 2u16)?;
        match letter {
            'G' => {
                if value.fract() != 0.0 {
                    return Err(20);
                }
                match value as i64 {
                    0 | 1 => {
                        if motion.is_some() {
                            return Err(24);
                        }
                        motion = Some(value == 0.0);
                    }
                    4 | 10 => {
                        if dwell || coord_data {
                            return Err(21);
                        }
                        if value == 4.0 {
                            dwell = true;
                        } else {
                            coord_data = true;
                        }
                    }
                    54..=59 => {
                        if coord_select.is_some() {
                            return Err(21);
                        }
                        coord_select = Some(value as usize - 54);
                    }
                    20 | 21 => {
                        if units.is_some() {
                            return Err(21);
                        }
                        units = Some(value == 20.0);
                    }
                    90 | 91 => {
                        if distance.is_some() {
                            return Err(21);
                        }
                        distance = Some(value == 90.0);
                    }
                    17 | 94 => {}
                    _ => return Err(20),
                }
            }
            'M' => {
                if value.fract() != 0.0 {
                    return Err(20);
                }
                match value as i64 {
                    3..=5 => {
                        if spindle.is_some() {
                            return Err(21);
                        }
                        spindle = Some(match value as i64 {
                            3 => Spindle::Cw,
                            4 => Spindle::Ccw,
                            _ => Spindle::Off,
                        });
                    }
                    8 | 9 => {
                        if coolant.is_some() {
                            return Err(21);
                        }
                        coolant = Some(value == 8.0);
                    }
                    2 | 30 => program_end = true,
                    _ => return Err(20),
                }
            }
            'X' | 'Y' | 'Z' | 'F' | 'S' | 'P' | 'N' | 'T' | 'L' => {
                let bit = 1u32 << (letter as u32 - 'A' as u32);
                if seen_words & bit != 0 {
                    return Err(25);
                }
                seen_words |= bit;
                if matches!(letter, 'F' | 'S' | 'P' | 'N' | 'T' | 'L') && value < 0.0 {
                    return Err(4);
                }
                match letter {
                    'X' => xyz[0] = Some(value),
                    'Y' => xyz[1] = Some(value),
                    'Z' => xyz[2] = Some(value),
                    'F' => f = Some(value),
                    'S' => s = Some(value),
                    'P' => p = Some(value),
                    'L' => l = Some(value),
                    _ => {}
                }
            }
            _ => return Err(20),
        }
    }
    if let Some(inch) = units {
        m.inches = inch;
    }
    if let Some(abs) = distance {
        m.absolute = abs;
    }
    let scale = if m.inches { 25.4 } else { 1.0 };
    if let Some(f) = f {
        m.feed = f * scale;
    }
    let s_changed = s.is_some_and(|s| s != m.s);
    if let Some(s) = s {
        m.s = s;
    }
    if let Some(r) = motion {
        m.rapid = r;
    }
    let has_axes = xyz.iter().any(Option::is_some);
    let scale_now = scale;
    let set_coord = if coord_data {
        let (Some(l), Some(p)) = (l, p) else {
            return Err(28);
        };
        if l != 2.0 && l != 20.0 {
            return Err(20);
        }
        if p.fract() != 0.0 {
            return Err(23);
        }
        if p > 6.0 {
            return Err(29);
        }
        if !has_axes {
            return Err(26);
        }
        let system = if p == 0.0 { m.coord } else { p as usize - 1 };
        Some((
            system,
            [
                xyz[0].map(|v| v * scale_now),
                xyz[1].map(|v| v * scale_now),
                xyz[2].map(|v| v * scale_now),
            ],
            l == 20.0,
        ))
    } else {
        if l.is_some() {
            return Err(36);
        }
        None
    };
    if dwell && p.is_none() {
        return Err(28);
    }
    if !dwell && !coord_data && p.is_some() {
        return Err(36);
    }
    if coord_data && motion.is_some() && has_axes {
        return Err(24);
    }
    let coord_change = coord_select.is_some_and(|c| c != modal.coord);
    if let Some(c) = coord_select {
        m.coord = c;
    }
    if dwell && motion.is_some() && has_axes {
        return Err(24);
    }
    if has_axes && !dwell && !coord_data && !m.rapid && m.feed <= 0.0 {
        return Err(22);
    }
    let spindle_change = spindle.is_some_and(|sp| sp != modal.spindle);
    if let Some(sp) = spindle {
        m.spindle = sp;
    }
    let coolant_change = coolant.is_some_and(|c| c != modal.flood);
    if let Some(c) = coolant {
        m.flood = c;
    }
    if program_end {
        m.spindle = Spindle::Off;
        m.flood = false;
    }
    let moves = has_axes && !dwell && !coord_data;
    let s_sync = s_changed && !moves && m.spindle != Spindle::Off;
    // Axis words in mm; a missing axis is NaN and keeps its position when the move is planned.
    let target = moves.then(|| {
        let word = |v: Option<f64>| v.map_or(f64::NAN, |v| v * scale);
        [word(xyz[0]), word(xyz[1]), word(xyz[2])]
    });
    Ok(Cmd {
        modal: m,
        motion_target: target,
        dwell_s: if dwell { p } else { None },
        sync: spindle_change
            || coolant_change
            || dwell
            || program_end
            || s_sync
            || coord_data
            || coord_change,
        fault_alarm: None,
        set_coord,
    })
}

// ---- transports ----

trait SimPort: Send {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    fn write(&mut self, bytes: &[u8]) -> io::Result<()>;
}

struct PtyPort(serialport::TTYPort);

impl SimPort for PtyPort {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        use serialport::SerialPort;
        self.0
            .set_timeout(timeout.max(Duration::from_micros(200)))?;
        match self.0.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }
    fn write(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.0.write_all(bytes)
    }
}

struct ChannelPort {
    rx: Receiver<Vec<u8>>,
    tx: Sender<Vec<u8>>,
    spill: VecDeque<u8>,
}

impl SimPort for ChannelPort {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.spill.is_empty() {
            match self.rx.recv_timeout(timeout) {
                Ok(bytes) => self.spill.extend(bytes),
                Err(RecvTimeoutError::Timeout) => return Ok(0),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(io::Error::new(
                        io::ErrorKind::BrokenPipe,
                        "the driver closed",
                    ))
                }
            }
        }
        // Everything waiting arrives together, as on a serial line read after a pause.
        while let Ok(more) = self.rx.try_recv() {
            self.spill.extend(more);
        }
        let n = self.spill.len().min(buf.len());
        for (slot, b) in buf.iter_mut().zip(self.spill.drain(..n)) {
            *slot = b;
        }
        Ok(n)
    }
    fn write(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.tx
            .send(bytes.to_vec())
            .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "the driver closed"))
    }
}

/// The driver's end of an in-process mock: a [`Link`] without a pty.
pub struct MockLink {
    tx: Sender<Vec<u8>>,
    rx: Receiver<Vec<u8>>,
    spill: VecDeque<u8>,
}

impl Link for MockLink {
    fn write_all(&mut self, bytes: &[u8], _timeout: Duration) -> Result<(), LinkError> {
        for chunk in bytes.chunks(READ_BUF) {
            self.tx
                .send(chunk.to_vec())
                .map_err(|_| LinkError::Disconnected("the mock GRBL closed the port".into()))?;
        }
        Ok(())
    }
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, LinkError> {
        if self.spill.is_empty() {
            match self.rx.recv_timeout(timeout) {
                Ok(bytes) => self.spill.extend(bytes),
                Err(RecvTimeoutError::Timeout) => return Ok(0),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(LinkError::Disconnected(
                        "the mock GRBL closed the port".into(),
                    ))
                }
            }
        }
        let n = self.spill.len().min(buf.len());
        for (i, b) in self.spill.drain(..n).enumerate() {
            buf[i] = b;
        }
        Ok(n)
    }
}

const READ_BUF: usize = 4096;

fn pair_lock() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A running mock GRBL. Dropping it stops the simulator and closes its end of the port.
pub struct MockGrbl {
    sim: Arc<Mutex<Sim>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    port_name: Option<String>,
    _slave: Option<serialport::TTYPort>,
}

impl MockGrbl {
    /// Starts a mock on a new pseudo-terminal; the driver opens [`MockGrbl::port_name`].
    pub fn pty(config: MockConfig) -> io::Result<MockGrbl> {
        let (master, slave) = {
            let _guard = pair_lock();
            serialport::TTYPort::pair().map_err(io::Error::from)?
        };
        let name = slave.name_path();
        let mut mock = MockGrbl::start(config, Box::new(PtyPort(master)));
        mock.port_name = name;
        // Keeping an fd of the slave side open keeps the pty alive while the driver opens and closes it.
        mock._slave = Some(slave);
        Ok(mock)
    }

    /// Starts a mock behind an in-process [`Link`] (no pty).
    pub fn in_process(config: MockConfig) -> (MockGrbl, MockLink) {
        let (to_sim, sim_rx) = mpsc::channel();
        let (sim_tx, from_sim) = mpsc::channel();
        let mock = MockGrbl::start(
            config,
            Box::new(ChannelPort {
                rx: sim_rx,
                tx: sim_tx,
                spill: VecDeque::new(),
            }),
        );
        (
            mock,
            MockLink {
                tx: to_sim,
                rx: from_sim,
                spill: VecDeque::new(),
            },
        )
    }

    fn start(config: MockConfig, mut port: Box<dyn SimPort>) -> MockGrbl {
        let now = Instant::now();
        let sim = Arc::new(Mutex::new(Sim::new(config, now)));
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, stop2) = (sim.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let mut buf = vec![0u8; READ_BUF];
            loop {
                if stop2.load(Ordering::SeqCst) {
                    break;
                }
                let wait = lock(&s2).next_wakeup(Instant::now());
                let n = match port.read(&mut buf, wait) {
                    Ok(n) => n,
                    Err(_) => {
                        lock(&s2).hung_up = true;
                        break;
                    }
                };
                let out = {
                    let mut sim = lock(&s2);
                    let now = Instant::now();
                    sim.feed(&buf[..n], now);
                    sim.tick(now);
                    if sim.closed {
                        drop(sim);
                        drop(port);
                        run_out(&s2, &stop2);
                        return;
                    }
                    sim.take_due(now)
                };
                if !out.is_empty() && port.write(&out).is_err() {
                    lock(&s2).hung_up = true;
                    break;
                }
            }
            // Dropping the port here closes the simulator's end.
        });
        MockGrbl {
            sim,
            stop,
            thread: Some(thread),
            port_name: None,
            _slave: None,
        }
    }

    fn sim(&self) -> MutexGuard<'_, Sim> {
        lock(&self.sim)
    }

    /// The pty path the driver opens (`/dev/pts/N`); `None` for an in-process mock.
    pub fn port_name(&self) -> Option<&str> {
        self.port_name.as_deref()
    }

    /// Every laser-on segment so far, in order.
    pub fn burns(&self) -> Vec<Burn> {
        self.sim().burns.clone()
    }

    /// The burns joined into polylines (consecutive segments that meet, at the same power).
    pub fn burn_paths(&self) -> Vec<BurnPath> {
        join_burns(&self.burns())
    }

    /// Seconds of machine time the head has been moving so far (the simulated time, not the wall clock).
    pub fn motion_seconds(&self) -> f64 {
        self.sim().motion_s
    }

    /// Bytes dropped because the RX buffer was full (0 for a correct driver).
    pub fn overrun_bytes(&self) -> usize {
        self.sim().overrun
    }

    /// The most bytes the RX buffer ever held.
    pub fn max_rx_used(&self) -> usize {
        self.sim().max_rx
    }

    /// The most blocks the planner ever held (it holds [`MockConfig::planner_blocks`] at most).
    pub fn max_planner_used(&self) -> usize {
        self.sim().max_planner
    }

    /// The G-code lines accepted by the parser (cleaned: no spaces, upper case), in order.
    pub fn gcode_lines(&self) -> Vec<String> {
        self.sim().lines.clone()
    }

    /// G-code lines received so far (accepted or refused; `$` commands and empty lines not counted).
    pub fn lines_received(&self) -> usize {
        self.sim().gcode_count
    }

    /// Whether the laser is emitting now.
    pub fn laser_firing(&self) -> bool {
        self.sim().firing()
    }

    /// Whether the spindle / laser output is enabled (`M3`/`M4`) with a non-zero S.
    pub fn laser_enabled(&self) -> bool {
        let s = self.sim();
        s.modal.spindle != Spindle::Off && s.effective_s(s.modal.s) > 0.0
    }

    /// Whether air assist (`M8`) is on.
    pub fn air_assist(&self) -> bool {
        self.sim().modal.flood
    }

    /// The machine state as a status report would name it (`Idle`, `Run`, `Hold:0`, `Alarm`).
    pub fn state(&self) -> String {
        let s = self.sim();
        match s.state {
            St::Idle => "Idle".into(),
            St::Run => "Run".into(),
            St::Hold(t) => format!("Hold:{}", if Instant::now() >= t { 0 } else { 1 }),
            St::Alarm => "Alarm".into(),
        }
    }

    /// The work position now, mm.
    pub fn work_position(&self) -> [f64; 2] {
        let s = self.sim();
        s.wpos(s.current_pos())
    }

    /// Soft resets and reboots so far.
    pub fn resets(&self) -> usize {
        self.sim().resets
    }

    /// A `$n` setting's current value.
    pub fn setting(&self, n: u16) -> Option<f64> {
        self.sim().settings.get(&n).copied()
    }

    /// Whether the planner is empty and nothing moves.
    pub fn is_still(&self) -> bool {
        let s = self.sim();
        s.current.is_none() && s.planner.is_empty()
    }

    /// Waits until nothing moves, at most `timeout`; `true` when it got there.
    pub fn wait_still(&self, timeout: Duration) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if self.is_still() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        self.is_still()
    }

    /// Changes the acknowledgement delay from now on.
    pub fn set_ack_delay(&self, delay: Duration) {
        self.sim().cfg.ack_delay = delay;
    }

    /// Stops every reply from now on (see [`Faults::stall_at_line`]).
    pub fn stall_replies(&self) {
        self.sim().mute = true;
    }

    /// Closes the simulator's end of the port now (a cable pulled).
    pub fn close_port(&self) {
        self.sim().closed = true;
    }

    /// Reboots the controller now (banner, laser off, planner lost).
    pub fn reboot(&self) {
        self.sim().reboot(Instant::now());
    }
}

/// With the port gone the controller still runs the moves it had queued, then stands still.
fn run_out(sim: &Mutex<Sim>, stop: &AtomicBool) {
    let end = Instant::now() + Duration::from_secs(30);
    while Instant::now() < end && !stop.load(Ordering::SeqCst) {
        {
            let mut s = lock(sim);
            s.pending = None;
            s.advance_to(Instant::now());
            if s.current.is_none() && s.planner.is_empty() {
                return;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn lock(sim: &Mutex<Sim>) -> MutexGuard<'_, Sim> {
    sim.lock().unwrap_or_else(|e| e.into_inner())
}

impl Drop for MockGrbl {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Joins consecutive burns that meet end to start at the same power into polylines.
pub fn join_burns(burns: &[Burn]) -> Vec<BurnPath> {
    let mut out: Vec<BurnPath> = Vec::new();
    for b in burns {
        if let Some(last) = out.last_mut() {
            let end = last.points[last.points.len() - 1];
            if last.s == b.s
                && (end[0] - b.from[0]).abs() < 1e-6
                && (end[1] - b.from[1]).abs() < 1e-6
            {
                last.points.push(b.to);
                continue;
            }
        }
        out.push(BurnPath {
            points: vec![b.from, b.to],
            s: b.s,
        });
    }
    out
}

trait NamePath {
    fn name_path(&self) -> Option<String>;
}

impl NamePath for serialport::TTYPort {
    fn name_path(&self) -> Option<String> {
        use serialport::SerialPort;
        self.name()
    }
}
