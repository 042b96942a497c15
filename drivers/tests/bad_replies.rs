//! Devices that answer nonsense: the GRBL and GPGL parsers refuse it or take only sane numbers, never panic.
//!
//! Regression tests for what `fuzz/` (targets `grbl_line`, `grbl_status`, `gpgl_reply`) checks.

use foldmold_drivers::gpgl::reply::{parse_pair, parse_status as gpgl_status, read_reply};
use foldmold_drivers::gpgl::Firmware;
use foldmold_drivers::grbl::response::{
    parse_line, parse_status, BuildInfo, GrblSettings, Response,
};
use foldmold_drivers::{Link, LinkError};
use std::time::Duration;

#[test]
fn grbl_status_reports_with_non_finite_numbers_are_refused() {
    for line in [
        "<Idle|MPos:inf,0,0>",
        "<Idle|MPos:0,NaN,0>",
        "<Run|WPos:1,2,-infinity>",
        "<Idle|WCO:1e999,0,0>",
        "<Run|MPos:0,0,0|FS:nan,0>",
        "<Run|MPos:0,0,0|FS:100,inf>",
        "<Run|MPos:0,0,0|F:inf>",
    ] {
        assert_eq!(parse_status(line), None, "{line}");
        assert!(matches!(parse_line(line), Response::Other(_)), "{line}");
    }
    let s = parse_status("<Idle|MPos:1.5,-2,0.25|FS:0,0>").unwrap();
    assert_eq!(s.mpos, Some([1.5, -2.0, 0.25]));
}

#[test]
fn grbl_noise_is_never_an_acknowledgement() {
    for line in [
        "okay", "ok ok", "[MSG:ok]", "<ok>", "error:", "error:x", "ALARM:", "$=", "[", "]", "[]",
        "<>",
    ] {
        let r = parse_line(line);
        assert!(
            !matches!(r, Response::Ok | Response::Error(_)),
            "{line}: {r:?}"
        );
    }
    assert_eq!(parse_line("  ok \r"), Response::Ok);
}

#[test]
fn grbl_settings_and_build_info_refuse_nonsense() {
    let mut s = GrblSettings::default();
    assert!(!s.apply(30, "inf"));
    assert!(!s.apply(30, "NaN (max spindle)"));
    assert!(!s.apply(30, ""));
    assert!(s.apply(30, "1000 (max spindle)"));
    assert_eq!(s.s_max(), Some(1000.0));
    let mut b = BuildInfo::default();
    assert!(!b.apply_opt("V,0,128"));
    assert!(!b.apply_opt("V,15,4"));
    assert!(!b.apply_opt("V,15"));
    assert!(!b.apply_opt("V,99999999999,128"));
    assert!(b.apply_opt("VZL,15,128"));
    assert_eq!((b.blocks, b.rx_bytes), (15, 128));
}

/// Sends given bytes in given chunks, then reports the device gone.
struct Replay(Vec<Vec<u8>>);

impl Link for Replay {
    fn write_all(&mut self, _: &[u8], _: Duration) -> Result<(), LinkError> {
        Ok(())
    }
    fn read(&mut self, buf: &mut [u8], _: Duration) -> Result<usize, LinkError> {
        if self.0.is_empty() {
            return Err(LinkError::Disconnected("replay ended".into()));
        }
        let chunk = self.0.remove(0);
        let n = chunk.len().min(buf.len());
        buf[..n].copy_from_slice(&chunk[..n]);
        if n < chunk.len() {
            self.0.insert(0, chunk[n..].to_vec());
        }
        Ok(n)
    }
}

#[test]
fn gpgl_replies_that_never_end_or_run_on_are_refused() {
    let t = Duration::from_secs(5);
    let e = read_reply(&mut Replay(vec![vec![b'7'; 1000]]), t, "the status").unwrap_err();
    assert!(e.to_string().contains("over 256 bytes with no ETX"), "{e}");
    let e = read_reply(&mut Replay(vec![b"0\x03junk".to_vec()]), t, "the status").unwrap_err();
    assert!(e.to_string().contains("4 bytes after its ETX"), "{e}");
    let r = read_reply(
        &mut Replay(vec![
            b"  10".to_vec(),
            b"0,  2".to_vec(),
            b"00\x03".to_vec(),
        ]),
        t,
        "q",
    )
    .unwrap();
    assert_eq!(parse_pair(&r), Some((100, 200)));
    assert!(gpgl_status(b"9\x03").is_err());
    assert_eq!(parse_pair(b"99999999999999999999,1\x03"), None);
    assert_eq!(Firmware::parse(b"\x00\x01\x02\x03"), None);
    assert_eq!(Firmware::parse(b"\xff\xfeCAMEO\x03"), None);
}
