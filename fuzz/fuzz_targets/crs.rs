#![no_main]
//! Fuzzes CRS text as scenes' `crs` and `.prj` files give it (EPSG codes, proj strings,
//! WKT): it either becomes a CRS that transforms points without panicking, or an error.

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    use drape::raster::crs::{Crs, CrsTransform};
    let Ok(crs) = Crs::from_user(text) else { return };
    let geo = Crs::from_epsg(4326).expect("EPSG:4326 is bundled");
    for (x, y) in [
        (0.0, 0.0),
        (15.0, 45.0),
        (500_000.0, 5_000_000.0),
        (f64::NAN, 0.0),
        (1e308, -1e308),
    ] {
        let _ = CrsTransform::new(&crs, &geo).apply(x, y);
        let _ = CrsTransform::new(&geo, &crs).apply(x, y);
    }
});
