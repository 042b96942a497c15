//! Job settings JSON as the daemon reads a `settings` part: any text is refused naming a field, or gives settings
//! that validate and survive the daemon's store round trip.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        foldmold_fuzz::settings(text);
    }
});
