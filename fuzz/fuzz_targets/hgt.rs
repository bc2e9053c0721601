#![no_main]
//! Fuzzes the SRTM reader, which takes the tile's position from its name: the input is the
//! file name, a newline, then the file's bytes.

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let split = data.iter().position(|&b| b == b'\n').unwrap_or(0);
    let (name, bytes) = (&data[..split], &data[(split + 1).min(data.len())..]);
    let name: String = String::from_utf8_lossy(name)
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(16)
        .collect();
    drape_fuzz::raster(&format!("{name}.hgt"), bytes, false)
});
