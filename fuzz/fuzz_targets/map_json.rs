#![no_main]
//! Fuzz target: loading a map file (JSON, digest, machine check, rebuild) on arbitrary text.

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let machine = pkcal_core::Scissor::paper_2015().to_nominal();
        let _ = pkcal_io::map::load_map("fuzz", text, &machine);
    }
});
