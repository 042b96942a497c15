//! GPGL replies: the status and pair parsers, the `FG` firmware parser and `read_reply` over a link that sends
//! the fuzzed bytes in fuzzed chunks.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    foldmold_fuzz::gpgl_reply(data);
});
