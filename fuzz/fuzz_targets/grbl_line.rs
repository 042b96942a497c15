//! GRBL line classification (`grbl::response::parse_line`) on any line, with the settings and `[OPT:]` readers
//! the driver applies to what it returns.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    foldmold_fuzz::grbl_line(data);
});
