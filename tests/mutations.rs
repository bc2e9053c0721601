//! Property tests of the readers (issue 15): every real input in the repository, mutated
//! at random (bytes flipped, set to 0x00 or 0xFF, cut short, spans repeated or dropped,
//! random bytes inserted), is read without a panic, in bounded time and memory, and
//! either gives a result or an error naming the file. proptest draws the mutations and
//! shrinks a failing one to the smallest that still fails; `PROPTEST_CASES` sets how
//! many per input (default 48: about 900 mutated files in all).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use proptest::prelude::*;

use crate::util::repo;

/// One edit of a file's bytes, positions as fractions of its length (so they shrink
/// toward the start and apply to any file).
#[derive(Clone, Debug)]
enum Edit {
    Flip(f64, u8),
    Set(f64, u8),
    Cut(f64),
    Repeat(f64, usize),
    Drop(f64, usize),
    Insert(f64, Vec<u8>),
}

fn edit() -> impl Strategy<Value = Edit> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (at.clone(), 1..=255u8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (at.clone(), prop_oneof![Just(0u8), Just(0xFF), any::<u8>()]).prop_map(|(a, b)| Edit::Set(a, b)),
        at.clone().prop_map(Edit::Cut),
        (at.clone(), 1..512usize).prop_map(|(a, n)| Edit::Repeat(a, n)),
        (at.clone(), 1..512usize).prop_map(|(a, n)| Edit::Drop(a, n)),
        (at, proptest::collection::vec(any::<u8>(), 1..16)).prop_map(|(a, v)| Edit::Insert(a, v)),
    ]
}

fn apply(bytes: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for e in edits {
        let pos = |f: f64, len: usize| ((f * len as f64) as usize).min(len.saturating_sub(1));
        match e {
            Edit::Flip(f, x) if !b.is_empty() => {
                let p = pos(*f, b.len());
                b[p] ^= x;
            }
            Edit::Set(f, x) if !b.is_empty() => {
                let p = pos(*f, b.len());
                b[p] = *x;
            }
            Edit::Cut(f) => b.truncate(pos(*f, b.len())),
            Edit::Repeat(f, n) if !b.is_empty() => {
                let p = pos(*f, b.len());
                let span: Vec<u8> = b[p..(p + n).min(b.len())].to_vec();
                b.splice(p..p, span);
            }
            Edit::Drop(f, n) if !b.is_empty() => {
                let p = pos(*f, b.len());
                b.drain(p..(p + n).min(b.len()));
            }
            Edit::Insert(f, v) => {
                let p = pos(*f, b.len() + 1);
                b.splice(p..p, v.iter().copied());
            }
            _ => {}
        }
    }
    b
}

/// Longest one read may take (a release build reads every seed in milliseconds).
const SLOW: Duration = Duration::from_secs(10);

fn config() -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(48);
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// Reads `bytes` as the file `name` with `read`, which must not panic nor run past
/// [`SLOW`]; an error must name the file.
fn check(name: &Path, read: impl Fn(&Path) -> Result<(), String>) -> Result<(), TestCaseError> {
    let t = Instant::now();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(name)));
    let took = t.elapsed();
    prop_assert!(took < SLOW, "{}: {took:?}", name.display());
    match r {
        Err(_) => Err(TestCaseError::fail(format!("{}: panicked", name.display()))),
        Ok(Err(e)) => {
            let file = name.file_name().unwrap().to_string_lossy().into_owned();
            prop_assert!(e.contains(&file), "the error does not name {file}: {e}");
            // the glTF reader's last resort, a panic inside the gltf crate caught: each
            // such case is checked before the crate reads it instead
            prop_assert!(!e.contains("reader failed"), "a panic was caught: {e}");
            Ok(())
        }
        Ok(Ok(())) => Ok(()),
    }
}

fn seeds(files: &[&str]) -> Vec<(PathBuf, Vec<u8>)> {
    files
        .iter()
        .map(|f| {
            let p = repo().join(f);
            let b = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, b)
        })
        .collect()
}

#[test]
fn mutated_rasters_are_read_or_refused_never_a_panic() {
    let files = [
        "tests/data/gdal_f32_strips_lzw_pred3.tif",
        "tests/data/gdal_f32_tiled32_deflate_pred3.tif",
        "tests/data/gdal_i32_zstd.tif",
        "tests/data/gdal_two_bands_pixel.tif",
        "tests/data/gdal_u16_point_deflate.tif",
        "tests/data/webmercator.tif",
        "scenes/data/flat.png",
        "scenes/data/volcano.asc",
    ];
    let opts = drape::raster::ReadOptions {
        // a header may promise any size: the budget refuses it before allocating
        max_bytes: Some(256 << 20),
        ..Default::default()
    };
    let (ok, refused) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    for (path, bytes) in seeds(&files) {
        let mut runner = proptest::test_runner::TestRunner::new(config());
        let r = runner.run(&proptest::collection::vec(edit(), 1..4), |edits| {
            let mutated = apply(&bytes, &edits);
            check(&path, |p| {
                let r = drape::raster::read_raster_bytes(p, &mutated, &opts);
                let n = if r.is_ok() { &ok } else { &refused };
                n.set(n.get() + 1);
                r.map(|_| ()).map_err(|e| e.to_string())
            })
        });
        if let Err(e) = r {
            panic!("{}: {e}", path.display());
        }
    }
    let (ok, refused) = (ok.get(), refused.get());
    eprintln!("mutated rasters: {ok} read, {refused} refused (with shrinking runs)");
    assert!(refused > 0, "some mutations must be refused");
}

#[test]
fn mutated_meshes_are_read_or_refused_never_a_panic() {
    let files = [
        "scenes/data/teapot.obj",
        "scenes/data/suzanne.glb",
        "tests/data/suzanne_quantized.glb",
    ];
    let dir = tempfile::tempdir().unwrap();
    for (path, bytes) in seeds(&files) {
        let target = dir.path().join(path.file_name().unwrap());
        let mut runner = proptest::test_runner::TestRunner::new(config());
        let r = runner.run(&proptest::collection::vec(edit(), 1..4), |edits| {
            std::fs::write(&target, apply(&bytes, &edits)).unwrap();
            check(&target, |p| {
                drape::surface::mesh_io::read_mesh(p)
                    .and_then(|m| m.validate(p))
                    .map_err(|e| e.to_string())
            })
        });
        if let Err(e) = r {
            panic!("{}: {e}", path.display());
        }
    }
}

#[test]
fn mutated_scene_files_are_parsed_or_refused_never_a_panic() {
    let files = ["scenes/default.toml", "scenes/volcano.toml", "scenes/bunny.toml"];
    for (path, bytes) in seeds(&files) {
        let mut runner = proptest::test_runner::TestRunner::new(config());
        let r = runner.run(&proptest::collection::vec(edit(), 1..4), |edits| {
            let mutated = apply(&bytes, &edits);
            check(&path, |p| match String::from_utf8(mutated.clone()) {
                // not UTF-8: LoadedScene::load refuses it (a test elsewhere)
                Err(_) => Ok(()),
                Ok(text) => {
                    drape::scene::LoadedScene::parse(text, p.to_path_buf(), drape::scene::SceneOrigin::CommandLine)
                        .map(|_| ())
                        .map_err(|e| e.to_string())
                }
            })
        });
        if let Err(e) = r {
            panic!("{}: {e}", path.display());
        }
    }
}
