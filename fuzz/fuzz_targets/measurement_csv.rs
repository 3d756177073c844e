#![no_main]
//! Fuzz target: the CSV readers (measurements, poses, commands) on arbitrary text.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = pkcal_io::points::parse_measurements("fuzz", text);
        let _ = pkcal_io::points::parse_poses("fuzz", text);
        let _ = pkcal_io::points::parse_commands("fuzz", text);
    }
});
