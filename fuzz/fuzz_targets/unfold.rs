//! The whole unfold (import, unfold, tabs, layout, assemble) on small meshes made from the fuzz bytes: the
//! pattern must pass `core::validate`, or a clear error come back.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    foldmold_fuzz::unfold(data);
});
