#![no_main]
//! Fuzzes the gltf reader: see `drape_fuzz::mesh`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| drape_fuzz::mesh("fuzz.glb", data));
