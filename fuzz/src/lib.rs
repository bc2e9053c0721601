//! What every fuzz target checks: the reader returns a value that keeps its invariants or
//! an error that names the file; it never panics (libfuzzer-sys turns any panic, caught or
//! not, into a crash) and never allocates past libFuzzer's `-rss_limit_mb`, because every
//! raster is read under a 256 MB budget.

use std::path::{Path, PathBuf};

use drape::raster::{level::LevelChoice, ReadOptions};

/// The budget a fuzzed raster is read under, bytes: a header may promise any size, and the
/// budget must refuse it before anything that large is allocated.
pub const RASTER_BUDGET: u64 = 256 << 20;

/// Panics unless `error` names `path`'s file: an error must blame the input it came from.
pub fn assert_names_file(path: &Path, error: &drape::Error) {
    let name = path.file_name().unwrap().to_string_lossy();
    let text = error.to_string();
    assert!(text.contains(name.as_ref()), "the error does not name {name}: {text}");
}

/// A scratch file of this process, for the readers that take a path; `name` gives the
/// extension or tile name the reader dispatches on. Under `DRAPE_FUZZ_SCRATCH` (which
/// tools/fuzz.sh makes and removes), else /dev/shm where it exists, else the temp dir.
pub fn scratch_file(name: &str, bytes: &[u8]) -> PathBuf {
    let base = match std::env::var_os("DRAPE_FUZZ_SCRATCH") {
        Some(d) => PathBuf::from(d),
        None if Path::new("/dev/shm").is_dir() => PathBuf::from("/dev/shm"),
        None => std::env::temp_dir(),
    };
    let dir = base.join(format!("drape-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Reads `bytes` as the raster file `name` at full resolution and at level 1 and checks
/// each result: values finite or NaN, as many as the size says, at least one valid, a
/// finite georeference with positive cells; an error must name the file. With `via_file`
/// the file is also read from disk (the GeoTIFF reader streams its chunks from the open
/// file) and must give exactly what the in-memory read gave.
pub fn raster(name: &str, bytes: &[u8], via_file: bool) {
    let path = PathBuf::from(name);
    let full = ReadOptions {
        max_bytes: Some(RASTER_BUDGET),
        ..Default::default()
    };
    let in_memory = drape::raster::read_raster_bytes(&path, bytes, &full);
    match &in_memory {
        Ok(r) => check_raster(r),
        Err(e) => assert_names_file(&path, e),
    }
    if via_file {
        let file = scratch_file(name, bytes);
        let from_disk = drape::raster::read_raster(&file, &full);
        match (&in_memory, &from_disk) {
            (Ok(a), Ok(b)) => {
                assert_eq!((a.width, a.height), (b.width, b.height));
                assert!(a.values.iter().zip(&b.values).all(|(x, y)| x.to_bits() == y.to_bits()));
                assert_eq!(a.georef, b.georef);
            }
            (Err(_), Err(e)) => assert_names_file(&file, e),
            (a, b) => panic!(
                "the file and the bytes read differently: {:?} vs {:?}",
                a.is_ok(),
                b.is_ok()
            ),
        }
    }
    if in_memory.is_ok() {
        let reduced = ReadOptions {
            level: LevelChoice::Fixed(1),
            ..full
        };
        match drape::raster::read_raster_bytes(&path, bytes, &reduced) {
            Ok(r) => check_raster(&r),
            Err(e) => assert_names_file(&path, &e),
        }
    }
}

fn check_raster(r: &drape::raster::Raster) {
    assert!(r.width >= 1 && r.height >= 1, "{} x {}", r.width, r.height);
    assert_eq!(r.values.len(), r.width * r.height);
    assert!(r.values.iter().all(|v| v.is_finite() || v.is_nan()));
    assert!(
        r.values.iter().any(|v| v.is_finite()),
        "a raster with no valid cell was accepted"
    );
    if let Some(g) = &r.georef {
        for v in [g.west, g.north, g.dx, g.dy, g.ground_scale] {
            assert!(v.is_finite(), "non-finite georeference {g:?}");
        }
        assert!(g.dx > 0.0 && g.dy > 0.0, "cells must be positive: {g:?}");
    }
}

/// Reads `bytes` as the mesh file `name` and checks the mesh: finite positions, indices
/// in range, normals and UVs one per vertex; an error must name the file.
pub fn mesh(name: &str, bytes: &[u8]) {
    let path = scratch_file(name, bytes);
    match drape::surface::mesh_io::read_mesh(&path) {
        Ok(m) => {
            let n = m.positions.len();
            assert!(n > 0 && !m.triangles.is_empty());
            assert!(m.positions.iter().all(|p| p.is_finite()));
            assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < n));
            if let Some(v) = &m.normals {
                assert_eq!(v.len(), n);
            }
            if let Some(v) = &m.uvs {
                assert_eq!(v.len(), n);
                assert!(v.iter().all(|u| u.is_finite()));
            }
        }
        Err(e) => assert_names_file(&path, &e),
    }
}
