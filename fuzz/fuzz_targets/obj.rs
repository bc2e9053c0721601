#![no_main]
//! Fuzzes the obj reader: see `drape_fuzz::mesh`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| drape_fuzz::mesh("fuzz.obj", data));
