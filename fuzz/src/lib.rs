//! What must hold of FoldMold's answer to any input: the fuzz targets in `fuzz_targets/` feed bytes in, these
//! functions check the answer and panic (a finding) when it is wrong. A clean error is always a right answer.

use foldmold_core::mesh::{import, ImportOptions};
use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;
use foldmold_core::{generate, validate};
use foldmold_drivers::gpgl::reply::{parse_pair, parse_status, read_reply};
use foldmold_drivers::gpgl::Firmware;
use foldmold_drivers::grbl::response::{
    parse_line, parse_status as grbl_parse_status, BuildInfo, GrblSettings, Response, Status,
};
use foldmold_drivers::{Link, LinkError};
use std::time::Duration;

/// Imports `data` as `file`: an error must carry a message; a mesh must be finite, indexed in range and have
/// faces of at least three corners.
pub fn mesh(file: &str, data: &[u8], options: &ImportOptions) {
    match import(file, data, options) {
        Err(e) => assert!(!e.to_string().trim().is_empty(), "an empty error message"),
        Ok((mesh, _warnings)) => {
            assert!(!mesh.faces.is_empty(), "a mesh without faces was accepted");
            assert!(
                mesh.positions.iter().all(|p| p.is_finite()),
                "a position is not finite"
            );
            for f in &mesh.faces {
                assert!(f.verts.len() >= 3, "a face with {} corners", f.verts.len());
                assert!(
                    f.verts.iter().all(|&v| (v as usize) < mesh.positions.len()),
                    "a face refers to a vertex that does not exist"
                );
                assert!(
                    f.source < mesh.input_faces,
                    "a face's source is out of range"
                );
            }
        }
    }
}

/// Reads a `settings` part as the daemon does (a JSON object, or nothing, then [`Settings::from_json`]): a
/// refusal names a field; accepted settings validate and read back the same from the JSON the daemon stores.
pub fn settings(text: &str) -> Option<Settings> {
    let text = if text.trim().is_empty() { "{}" } else { text };
    match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(_)) => {}
        _ => return None,
    }
    match Settings::from_json(text) {
        Err(e) => {
            assert!(!e.field.is_empty(), "a settings error without a field: {e}");
            assert!(!e.message.is_empty(), "a settings error without a message");
            None
        }
        Ok(s) => {
            assert!(s.validate().is_ok(), "accepted settings do not validate");
            let stored = serde_json::to_value(&s).expect("settings serialise");
            let back: Settings = serde_json::from_value(stored.clone())
                .unwrap_or_else(|e| panic!("stored settings do not read back: {e}: {stored}"));
            assert_eq!(
                serde_json::to_value(&back).expect("settings serialise"),
                stored,
                "settings change in the store round trip"
            );
            Some(s)
        }
    }
}

/// Reads a pattern document: a refusal has a message; an accepted pattern can be checked against the validity
/// rules (which must end, whatever they find), written and read back to the same document. Numbers may move by
/// an ulp or two: serde_json's default float parsing is best-effort, not correctly rounded.
pub fn pattern(text: &str) {
    match Pattern::from_json(text) {
        Err(e) => assert!(!e.to_string().is_empty()),
        Ok(p) => {
            let _problems = validate::check(&p);
            let json = p.to_json();
            let back = Pattern::from_json(&json)
                .unwrap_or_else(|e| panic!("a written pattern does not read back: {e}"));
            let (a, b): (serde_json::Value, serde_json::Value) = (
                serde_json::from_str(&json).expect("written JSON"),
                serde_json::from_str(&back.to_json()).expect("written JSON"),
            );
            assert!(same(&a, &b), "the pattern changes in a round trip:\n{json}");
        }
    }
}

/// Equal JSON, numbers within a relative 1e-15.
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || (x - y).abs() <= 1e-15 * x.abs().max(y.abs()),
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

fn finite_status(s: &Status) {
    for p in [s.mpos, s.wpos, s.wco].into_iter().flatten() {
        assert!(
            p.iter().all(|c| c.is_finite()),
            "a status position is not finite: {p:?}"
        );
    }
    if let Some((f, sv)) = s.feed_s {
        assert!(
            f.is_finite() && sv.is_finite(),
            "a status feed or S is not finite"
        );
    }
}

/// Classifies a line as the GRBL driver does (lossy UTF-8, trimmed) and applies settings and `[OPT:]` lines:
/// nothing but `ok` is an acknowledgement, and every number taken is finite.
pub fn grbl_line(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let line = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
    let r = parse_line(line);
    match &r {
        Response::Ok => assert_eq!(line.trim(), "ok"),
        Response::Error(_) => assert!(line.trim().starts_with("error:")),
        Response::Status(s) => finite_status(s),
        Response::Setting(n, v) => {
            let mut settings = GrblSettings::default();
            if settings.apply(*n, v) {
                assert!(settings.get(*n).is_some_and(f64::is_finite));
            }
        }
        Response::Feedback { name, value } if name == "OPT" => {
            let mut info = BuildInfo::default();
            if info.apply_opt(value) {
                assert!(info.blocks > 0 && info.rx_bytes >= 16);
            }
        }
        _ => {}
    }
}

/// Parses a status report from any bytes (wrapped in `<…>` when the first byte is odd, so most inputs reach
/// the field parsers): refused, or every number finite.
pub fn grbl_status(data: &[u8]) {
    let line = match data.split_first() {
        Some((b, rest)) if b % 2 == 1 => format!("<{}>", String::from_utf8_lossy(rest)),
        _ => String::from_utf8_lossy(data).into_owned(),
    };
    if let Some(s) = grbl_parse_status(&line) {
        finite_status(&s);
    }
}

/// A link that sends given bytes in given chunk sizes, then nothing.
struct Replay<'a> {
    data: &'a [u8],
    chunks: std::slice::Iter<'a, u8>,
}

impl Link for Replay<'_> {
    fn write_all(&mut self, _bytes: &[u8], _timeout: Duration) -> Result<(), LinkError> {
        Ok(())
    }
    fn read(&mut self, buf: &mut [u8], _timeout: Duration) -> Result<usize, LinkError> {
        if self.data.is_empty() {
            // The device went quiet: end the read here instead of waiting out the timeout.
            return Err(LinkError::Disconnected("the fuzz input ended".into()));
        }
        let want = self
            .chunks
            .next()
            .map_or(buf.len(), |&c| usize::from(c) + 1);
        let n = want.min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

/// GPGL replies: status and pair parsers, the `FG` parser, and [`read_reply`] over a link that sends the bytes
/// after the first 8 in chunks whose sizes the first 8 give. A reply read is at most 256 bytes plus one read.
pub fn gpgl_reply(data: &[u8]) {
    let _ = parse_status(data);
    let _ = parse_pair(data);
    if let Some(fw) = Firmware::parse(data) {
        assert!(!fw.model.is_empty() || fw.version.is_some());
        let _ = fw.family();
    }
    let (sizes, body) = data.split_at(data.len().min(8));
    let mut link = Replay {
        data: body,
        chunks: sizes.iter(),
    };
    match read_reply(&mut link, Duration::from_secs(5), "the fuzz question") {
        Ok(reply) => {
            assert!(reply.len() <= 256 + 64, "a reply of {} bytes", reply.len());
            assert_eq!(
                reply.last(),
                Some(&0x03),
                "a reply that does not end on ETX"
            );
            let _ = parse_status(&reply);
            let _ = parse_pair(&reply);
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

/// A small mesh from fuzz bytes, as OBJ text: byte 0 gives 3–12 vertices, byte 1 the settings, then three
/// bytes per vertex on a 4 mm grid (so points coincide, line up and share planes often), then faces of 3 or 4
/// corners (at most 16).
pub fn small_obj(data: &[u8]) -> Option<(String, u8)> {
    let (&n, rest) = data.split_first()?;
    let (&knobs, rest) = rest.split_first()?;
    let nv = 3 + usize::from(n % 10);
    if rest.len() < nv * 3 {
        return None;
    }
    let (coords, mut faces) = rest.split_at(nv * 3);
    let mut obj = String::new();
    for c in coords.chunks(3) {
        let at = |b: u8| f64::from(b % 32) * 4.0;
        obj.push_str(&format!("v {} {} {}\n", at(c[0]), at(c[1]), at(c[2])));
    }
    let mut count = 0;
    while let Some((&head, tail)) = faces.split_first() {
        let corners = 3 + usize::from(head % 2);
        if tail.len() < corners || count == 16 {
            break;
        }
        obj.push('f');
        for &v in &tail[..corners] {
            obj.push_str(&format!(" {}", usize::from(v) % nv + 1));
        }
        obj.push('\n');
        faces = &tail[corners..];
        count += 1;
    }
    Some((obj, knobs))
}

/// Settings chosen by one byte: the pour opening, labels, compensation, a seam angle, fit to a size.
pub fn knob_settings(knobs: u8) -> Settings {
    let mut s = Settings::default();
    if knobs & 1 != 0 {
        s.open_faces = foldmold_core::settings::OpenFaces::Top;
    }
    s.labels = knobs & 2 != 0;
    s.no_compensation = knobs & 4 != 0;
    if knobs & 8 != 0 {
        s.seam_angle = Some(f64::from(knobs >> 4) * 12.0);
    }
    if knobs & 16 != 0 && knobs & 8 == 0 {
        s.fit_size = Some(60.0);
    }
    s
}

/// The whole generate path on [`small_obj`]: a clear error, or a pattern with no broken validity rule.
pub fn unfold(data: &[u8]) {
    let Some((obj, knobs)) = small_obj(data) else {
        return;
    };
    let settings = knob_settings(knobs);
    match generate("fuzz.obj", obj.as_bytes(), &settings) {
        Err(e) => assert!(!e.to_string().trim().is_empty(), "an empty error"),
        Ok(out) => {
            let problems = validate::check(&out.pattern);
            assert!(
                problems.is_empty(),
                "the pattern breaks validity rules: {problems:?}\nmesh:\n{obj}settings: {settings:?}"
            );
        }
    }
}
