//! Reading and parsing what a Silhouette answers: one reply per read, ending on ETX.

use super::encode::ETX;
use crate::cutter::CutError;
use crate::link::Link;
use std::time::{Duration, Instant};

/// The answer to `ESC ENQ`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// `0`: ready.
    Ready,
    /// `1`: moving or busy (tool change, AutoBlade depth, cutting).
    Busy,
    /// `2`: no media loaded.
    NoMedia,
    /// `3`: paused on the front panel.
    Paused,
    /// `4`: just powered up.
    PowerUp,
}

/// Parses a status reply (`<digit>` ETX).
pub fn parse_status(reply: &[u8]) -> Result<Status, CutError> {
    match reply {
        [b'0', ETX] => Ok(Status::Ready),
        [b'1', ETX] => Ok(Status::Busy),
        [b'2', ETX] => Ok(Status::NoMedia),
        [b'3', ETX] => Ok(Status::Paused),
        [b'4', ETX] => Ok(Status::PowerUp),
        _ => Err(CutError::Protocol(format!(
            "the status reply {:?} is not a digit 0–4 followed by ETX",
            String::from_utf8_lossy(reply)
        ))),
    }
}

/// Parses a reply of two right-aligned numbers, e.g. `"    0,    0"` (ETX optional).
pub fn parse_pair(reply: &[u8]) -> Option<(i64, i64)> {
    let text = std::str::from_utf8(reply)
        .ok()?
        .trim_end_matches(ETX as char);
    let (a, b) = text.split_once(',')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

/// Reads one reply (up to and including its ETX), waiting at most `timeout` in all. `what` names the question
/// for the error when nothing (or no ETX) comes back.
pub fn read_reply<L: Link + ?Sized>(
    link: &mut L,
    timeout: Duration,
    what: &str,
) -> Result<Vec<u8>, CutError> {
    let deadline = Instant::now() + timeout;
    let mut out = Vec::new();
    let mut buf = [0u8; 64];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let n = link.read(&mut buf, left)?;
        out.extend_from_slice(&buf[..n]);
        if let Some(end) = out.iter().position(|&b| b == ETX) {
            if end + 1 < out.len() {
                return Err(CutError::Protocol(format!(
                    "the answer to {what} has {} bytes after its ETX",
                    out.len() - end - 1
                )));
            }
            return Ok(out);
        }
        if out.len() > 256 {
            return Err(CutError::Protocol(format!(
                "the answer to {what} is over 256 bytes with no ETX"
            )));
        }
        if Instant::now() >= deadline {
            return Err(CutError::Protocol(if out.is_empty() {
                format!("no answer to {what} within {timeout:?}")
            } else {
                format!(
                    "the answer to {what} ({:?}) did not end with ETX",
                    String::from_utf8_lossy(&out)
                )
            }));
        }
    }
}

/// Reads and throws away anything left from an earlier session (a short read that may find nothing).
pub fn drain<L: Link + ?Sized>(link: &mut L) -> Result<usize, CutError> {
    let mut buf = [0u8; 64];
    let mut total = 0;
    for _ in 0..16 {
        let n = link.read(&mut buf, Duration::from_millis(10))?;
        if n == 0 {
            break;
        }
        total += n;
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_digits_and_pairs_parse() {
        assert_eq!(parse_status(b"0\x03").unwrap(), Status::Ready);
        assert_eq!(parse_status(b"2\x03").unwrap(), Status::NoMedia);
        assert!(parse_status(b"0").is_err());
        assert!(parse_status(b"7\x03").is_err());
        assert_eq!(parse_pair(b"    0,    0\x03"), Some((0, 0)));
        assert_eq!(parse_pair(b" 20320,   3840\x03"), Some((20320, 3840)));
        assert_eq!(parse_pair(b"x,1\x03"), None);
    }
}
