#![no_main]
//! Fuzz target: the scissor machine file (`pkcal_io::parse_machine`) and the machine file of
//! any kind (`pkcal_io::machine_file::parse_any_machine`) on arbitrary text.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = pkcal_io::parse_machine("fuzz", text);
        let _ = pkcal_io::machine_file::parse_any_machine("fuzz", text);
    }
});
