//! Pattern JSON (`foldmold.pattern/1`) as the daemon reads a submitted pattern: `Pattern::from_json`, then the
//! validity rules of `core::validate` and a JSON round trip.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        foldmold_fuzz::pattern(text);
    }
});
