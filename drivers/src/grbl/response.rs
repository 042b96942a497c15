//! Parsers for what a GRBL 1.1 controller sends: response lines, status reports, settings and build info.

use std::collections::BTreeMap;

/// The machine state of a status report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineState {
    /// Ready.
    Idle,
    /// Running motion.
    Run,
    /// Feed hold: `0` = stopped, `1` = still decelerating.
    Hold(u8),
    /// Jogging.
    Jog,
    /// In alarm: G-code is locked.
    Alarm,
    /// Safety door state 0–3.
    Door(u8),
    /// `$C` check mode.
    Check,
    /// Homing.
    Home,
    /// Sleeping.
    Sleep,
}

impl MachineState {
    fn parse(text: &str) -> Option<MachineState> {
        let (name, sub) = match text.split_once(':') {
            Some((n, s)) => (n, s.parse::<u8>().ok()),
            None => (text, None),
        };
        Some(match name {
            "Idle" => MachineState::Idle,
            "Run" => MachineState::Run,
            "Hold" => MachineState::Hold(sub.unwrap_or(0)),
            "Jog" => MachineState::Jog,
            "Alarm" => MachineState::Alarm,
            "Door" => MachineState::Door(sub.unwrap_or(0)),
            "Check" => MachineState::Check,
            "Home" => MachineState::Home,
            "Sleep" => MachineState::Sleep,
            _ => return None,
        })
    }

    /// The state as GRBL writes it (`Hold:0`, `Idle`, ...).
    pub fn as_text(&self) -> String {
        match self {
            MachineState::Idle => "Idle".into(),
            MachineState::Run => "Run".into(),
            MachineState::Hold(n) => format!("Hold:{n}"),
            MachineState::Jog => "Jog".into(),
            MachineState::Alarm => "Alarm".into(),
            MachineState::Door(n) => format!("Door:{n}"),
            MachineState::Check => "Check".into(),
            MachineState::Home => "Home".into(),
            MachineState::Sleep => "Sleep".into(),
        }
    }
}

/// One 1.1 status report `<State|MPos:…|Bf:…|FS:…|WCO:…|…>`. Fields the report did not carry are `None`.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    /// The machine state.
    pub state: MachineState,
    /// Machine position, mm.
    pub mpos: Option<[f64; 3]>,
    /// Work position, mm.
    pub wpos: Option<[f64; 3]>,
    /// Work coordinate offset (WPos = MPos − WCO), mm.
    pub wco: Option<[f64; 3]>,
    /// Planner blocks free and RX bytes free.
    pub buffer: Option<(u32, u32)>,
    /// Actual feed rate (mm/min) and spindle / laser S.
    pub feed_s: Option<(f64, f64)>,
    /// Accessory states (`S`, `C`, `F`, `M`) when present.
    pub accessories: Option<String>,
}

/// One line a GRBL controller sends, classified.
#[derive(Debug, Clone, PartialEq)]
pub enum Response {
    /// `ok`: the oldest unacknowledged line was accepted.
    Ok,
    /// `error:N`: the oldest unacknowledged line was rejected.
    Error(u16),
    /// `ALARM:N`, pushed at any time.
    Alarm(u16),
    /// A status report.
    Status(Status),
    /// The start-up banner `Grbl 1.1h ['$' for help]`, with the version word (`1.1h`).
    Banner(String),
    /// `[MSG:…]`, the text inside.
    Message(String),
    /// Any other `[NAME:value]` feedback (`VER`, `OPT`, `GC`, `G54`, ...).
    Feedback {
        /// The name before the colon.
        name: String,
        /// The text after it.
        value: String,
    },
    /// A `$n=value` line of a settings dump.
    Setting(u16, String),
    /// A start-up line echo `>G21:ok`.
    StartupEcho(String),
    /// Nothing this parser knows (boot noise, garbage); never counted as an acknowledgement.
    Other(String),
}

impl Status {
    /// The report of a controller with `$13=1` (positions in inches, feed in inches/min) in mm.
    pub fn in_mm_from_inches(mut self) -> Status {
        let mm = |v: [f64; 3]| v.map(|x| x * 25.4);
        self.mpos = self.mpos.map(mm);
        self.wpos = self.wpos.map(mm);
        self.wco = self.wco.map(mm);
        self.feed_s = self.feed_s.map(|(f, s)| (f * 25.4, s));
        self
    }
}

/// Classifies one line (without its line ending).
pub fn parse_line(line: &str) -> Response {
    let line = line.trim();
    if line == "ok" {
        return Response::Ok;
    }
    if let Some(n) = line.strip_prefix("error:") {
        return n
            .trim()
            .parse()
            .map(Response::Error)
            .unwrap_or_else(|_| Response::Other(line.into()));
    }
    if let Some(n) = line.strip_prefix("ALARM:") {
        return n
            .trim()
            .parse()
            .map(Response::Alarm)
            .unwrap_or_else(|_| Response::Other(line.into()));
    }
    if line.starts_with('<') && line.ends_with('>') {
        return parse_status(line)
            .map(Response::Status)
            .unwrap_or_else(|| Response::Other(line.into()));
    }
    // Boot noise may run into the banner on the same line, so look for it anywhere.
    if let Some(at) = line.find("Grbl ") {
        if !line.starts_with('[') && !line.starts_with('<') {
            let version = line[at + 5..]
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string();
            return Response::Banner(version);
        }
    }
    if line.starts_with('[') && line.ends_with(']') {
        let inner = &line[1..line.len() - 1];
        if let Some(msg) = inner.strip_prefix("MSG:") {
            return Response::Message(msg.to_string());
        }
        if let Some((name, value)) = inner.split_once(':') {
            return Response::Feedback {
                name: name.to_string(),
                value: value.to_string(),
            };
        }
        return Response::Other(line.into());
    }
    if let Some(rest) = line.strip_prefix('$') {
        if let Some((n, v)) = rest.split_once('=') {
            if let Ok(n) = n.parse() {
                return Response::Setting(n, v.to_string());
            }
        }
    }
    if let Some(rest) = line.strip_prefix('>') {
        return Response::StartupEcho(rest.to_string());
    }
    Response::Other(line.to_string())
}

/// A finite number: Rust also reads `inf`, `NaN` and `1e999`, which no controller means.
fn finite(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Reads `x,y[,z…]` (two axes or more; extra axes are ignored, a missing z is 0).
pub fn parse_xyz(text: &str) -> Option<[f64; 3]> {
    let mut out = [0.0; 3];
    let mut n = 0;
    for (i, part) in text.split(',').enumerate() {
        if i < 3 {
            out[i] = finite(part)?;
        }
        n += 1;
    }
    // Two axes (some builds) or three or more; extra axes are ignored.
    (n >= 2).then_some(out)
}

/// Parses a status report `<…>`; `None` when it is not one.
pub fn parse_status(line: &str) -> Option<Status> {
    let inner = line.trim().strip_prefix('<')?.strip_suffix('>')?;
    let mut fields = inner.split('|');
    let state = MachineState::parse(fields.next()?)?;
    let mut status = Status {
        state,
        mpos: None,
        wpos: None,
        wco: None,
        buffer: None,
        feed_s: None,
        accessories: None,
    };
    for field in fields {
        let Some((name, value)) = field.split_once(':') else {
            continue;
        };
        match name {
            // A garbled field makes the whole report garbage: nothing of it is trusted.
            "MPos" => status.mpos = Some(parse_xyz(value)?),
            "WPos" => status.wpos = Some(parse_xyz(value)?),
            "WCO" => status.wco = Some(parse_xyz(value)?),
            "Bf" => {
                let (a, b) = value.split_once(',')?;
                status.buffer = Some((a.parse().ok()?, b.parse().ok()?));
            }
            "FS" => {
                let (a, b) = value.split_once(',')?;
                status.feed_s = Some((finite(a)?, finite(b)?));
            }
            "F" => status.feed_s = Some((finite(value)?, 0.0)),
            "A" => status.accessories = Some(value.to_string()),
            _ => {}
        }
    }
    Some(status)
}

/// The build info from `$I`: `[VER:…]` and `[OPT:flags,blocks,rx_bytes]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildInfo {
    /// The version string of `[VER:]`.
    pub version: String,
    /// The option letters of `[OPT:]` (`V` = variable spindle, `Z` = homing sets the origin, ...).
    pub options: String,
    /// Planner blocks.
    pub blocks: u32,
    /// Serial RX buffer bytes.
    pub rx_bytes: u32,
}

impl Default for BuildInfo {
    fn default() -> Self {
        BuildInfo {
            version: String::new(),
            options: String::new(),
            blocks: 15,
            rx_bytes: 128,
        }
    }
}

impl BuildInfo {
    /// Takes the values of an `[OPT:V,15,128]` feedback; `false` when it is malformed.
    pub fn apply_opt(&mut self, value: &str) -> bool {
        let parts: Vec<&str> = value.split(',').collect();
        if parts.len() < 3 {
            return false;
        }
        match (
            parts[1].trim().parse::<u32>(),
            parts[2].trim().parse::<u32>(),
        ) {
            (Ok(blocks), Ok(rx)) if blocks > 0 && rx >= 16 => {
                self.options = parts[0].to_string();
                self.blocks = blocks;
                self.rx_bytes = rx;
                true
            }
            _ => false,
        }
    }
}

/// The machine's `$$` settings by number.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GrblSettings(pub BTreeMap<u16, f64>);

impl GrblSettings {
    /// A setting's value.
    pub fn get(&self, n: u16) -> Option<f64> {
        self.0.get(&n).copied()
    }
    /// Records one `$n=value` line; `false` when the value is not a number.
    pub fn apply(&mut self, n: u16, value: &str) -> bool {
        // Values may carry a trailing comment in old builds: `$0=10 (step pulse)`.
        let v = value.split_whitespace().next().unwrap_or("");
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() => {
                self.0.insert(n, x);
                true
            }
            _ => false,
        }
    }
    /// `$32`: laser mode on.
    pub fn laser_mode(&self) -> Option<bool> {
        self.get(32).map(|v| v != 0.0)
    }
    /// `$30`: S at 100 % power.
    pub fn s_max(&self) -> Option<f64> {
        self.get(30)
    }
    /// `$130`/`$131`: X and Y travel in mm.
    pub fn travel_xy(&self) -> Option<[f64; 2]> {
        Some([self.get(130)?, self.get(131)?])
    }
    /// `$110`/`$111`: X and Y max rate, mm/min.
    pub fn max_rate_xy(&self) -> Option<[f64; 2]> {
        Some([self.get(110)?, self.get(111)?])
    }
    /// `$20`: soft limits on.
    pub fn soft_limits(&self) -> bool {
        self.get(20).is_some_and(|v| v != 0.0)
    }
    /// `$22`: homing on.
    pub fn homing(&self) -> bool {
        self.get(22).is_some_and(|v| v != 0.0)
    }
    /// `$23`: homing direction mask.
    pub fn homing_dir_mask(&self) -> u32 {
        self.get(23).unwrap_or(0.0) as u32
    }
    /// `$13`: report in inches.
    pub fn report_inches(&self) -> bool {
        self.get(13).is_some_and(|v| v != 0.0)
    }
}

/// The machine-coordinate range of one axis that soft limits allow: `[−travel, 0]`, or with a
/// `HOMING_FORCE_SET_ORIGIN` build (`Z` in `[OPT:]`) `[0, travel]` for axes homing in the negative direction.
pub fn machine_range(travel: f64, force_origin: bool, dir_negative: bool) -> [f64; 2] {
    let t = travel.abs();
    if force_origin && dir_negative {
        [0.0, t]
    } else {
        [-t, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_report_fields_are_read() {
        let s = parse_status(
            "<Hold:1|MPos:14.260,-3.5,0.000|Bf:14,128|FS:3000,600|WCO:-400.000,-300.000,0.000|A:C>",
        )
        .unwrap();
        assert_eq!(s.state, MachineState::Hold(1));
        assert_eq!(s.mpos, Some([14.26, -3.5, 0.0]));
        assert_eq!(s.buffer, Some((14, 128)));
        assert_eq!(s.feed_s, Some((3000.0, 600.0)));
        assert_eq!(s.wco, Some([-400.0, -300.0, 0.0]));
        assert_eq!(s.accessories.as_deref(), Some("C"));
    }

    #[test]
    fn lines_are_classified_and_noise_is_not_an_ack() {
        assert_eq!(parse_line("ok"), Response::Ok);
        assert_eq!(parse_line("error:24"), Response::Error(24));
        assert_eq!(parse_line("ALARM:2"), Response::Alarm(2));
        assert_eq!(
            parse_line("Grbl 1.1h ['$' for help]"),
            Response::Banner("1.1h".into())
        );
        assert_eq!(
            parse_line("\u{fffd}\0Grbl 1.1f ['$' for help]"),
            Response::Banner("1.1f".into())
        );
        assert_eq!(
            parse_line("[MSG:Reset to continue]"),
            Response::Message("Reset to continue".into())
        );
        assert_eq!(
            parse_line("[OPT:V,15,128]"),
            Response::Feedback {
                name: "OPT".into(),
                value: "V,15,128".into()
            }
        );
        assert_eq!(
            parse_line("$130=400.000"),
            Response::Setting(130, "400.000".into())
        );
        assert_eq!(
            parse_line(">G21:ok"),
            Response::StartupEcho("G21:ok".into())
        );
        assert!(matches!(parse_line("\u{fffd}ok?"), Response::Other(_)));
        assert!(matches!(parse_line("error:x"), Response::Other(_)));
    }

    #[test]
    fn opt_gives_buffer_sizes_and_rejects_nonsense() {
        let mut b = BuildInfo::default();
        assert!(b.apply_opt("VZL,31,256"));
        assert_eq!((b.blocks, b.rx_bytes, b.options.as_str()), (31, 256, "VZL"));
        assert!(!b.apply_opt("V,15"));
        assert!(!b.apply_opt("V,0,128"));
    }

    #[test]
    fn settings_values_are_numbers() {
        let mut s = GrblSettings::default();
        assert!(s.apply(32, "1"));
        assert!(s.apply(30, "1000.000"));
        assert!(!s.apply(131, "abc"));
        assert_eq!(s.laser_mode(), Some(true));
        assert_eq!(s.s_max(), Some(1000.0));
        assert_eq!(s.travel_xy(), None);
        assert_eq!(machine_range(300.0, false, true), [-300.0, 0.0]);
        assert_eq!(machine_range(300.0, true, true), [0.0, 300.0]);
    }
}
