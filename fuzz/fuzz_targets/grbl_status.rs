//! GRBL status reports (`grbl::response::parse_status`): any `<…>` text is refused or gives finite numbers.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    foldmold_fuzz::grbl_status(data);
});
