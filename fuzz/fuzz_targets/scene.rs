#![no_main]
//! Fuzzes the scene parser and its validation: a scene either parses into values that
//! passed their checks or gets an error naming the scene file.

use std::path::PathBuf;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = PathBuf::from("/nonexistent/fuzz.toml");
    let origin = drape::scene::SceneOrigin::File {
        dir: PathBuf::from("/nonexistent"),
    };
    if let Err(e) = drape::scene::LoadedScene::parse(text.to_string(), path.clone(), origin) {
        drape_fuzz::assert_names_file(&path, &e);
    }
});
