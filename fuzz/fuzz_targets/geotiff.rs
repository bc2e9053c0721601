#![no_main]
//! Fuzzes the geotiff reader: see `drape_fuzz::raster`.

libfuzzer_sys::fuzz_target!(|data: &[u8]| drape_fuzz::raster("fuzz.tif", data, true));
