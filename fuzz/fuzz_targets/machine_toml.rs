#![no_main]
//! Fuzz target: `pkcal_io::parse_machine` on arbitrary text.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = pkcal_io::parse_machine("fuzz", text);
    }
});
