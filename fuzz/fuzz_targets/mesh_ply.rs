//! PLY import (parse and clean): any bytes give a clear error or a well-formed mesh.
#![no_main]

use foldmold_core::mesh::ImportOptions;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    foldmold_fuzz::mesh("fuzz.ply", data, &ImportOptions::default());
});
