//! drape's Python package (`python/`: PyO3 + maturin) installed from the repository into
//! `tests/python/.venv` (made on first use from tests/python/requirements.txt: maturin,
//! numpy, Dask distributed, xarray, rioxarray), then `tests/python/check.py`: images from
//! scenes, numpy arrays and xarray DataArrays (projected and geographic, on their own grid,
//! `to_xarray()` written back out by rioxarray), the legend, errors as `drape.DrapeError`
//! with drape's messages, one tile the
//! bytes `drape tiles` writes, and `drape.dask` on a `LocalCluster` of two worker
//! processes: the same bytes as `drape tiles`, resumable, and whole after a worker is
//! killed mid-run. Without python3-venv or PyPI it says SKIPPED; `DRAPE_REQUIRE_PYTHON=1`
//! (CI) makes that a failure.

use std::path::PathBuf;
use std::process::Command;

use crate::tiles::{scene, write_asc, UTM16N};
use crate::util::{repo, repo_file, skip};

/// The venv's Python with the package built from `python/` just now, or why not.
fn python_with_drape() -> Result<PathBuf, String> {
    let dir = repo_file("tests/python");
    let py = dir.join(".venv/bin/python");
    let has_deps = |py: &PathBuf| {
        Command::new(py)
            .args(["-c", "import maturin, numpy, distributed, xarray, rioxarray"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !has_deps(&py) {
        eprintln!("setting up tests/python/.venv (maturin, numpy, dask[distributed], xarray, rioxarray)");
        let made = Command::new("python3")
            .args(["-m", "venv"])
            .arg(dir.join(".venv"))
            .status()
            .is_ok_and(|s| s.success());
        let installed = made
            && Command::new(dir.join(".venv/bin/pip"))
                .args(["install", "-q", "--disable-pip-version-check", "-r"])
                .arg(dir.join("requirements.txt"))
                .status()
                .is_ok_and(|s| s.success());
        if !(installed && has_deps(&py)) {
            return Err("cannot make tests/python/.venv (python3-venv and PyPI are needed)".into());
        }
    }
    // the package from this checkout, built by maturin (cargo, release, this target dir)
    let path = format!(
        "{}:{}",
        dir.join(".venv/bin").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = Command::new(dir.join(".venv/bin/pip"))
        .env("PATH", path)
        .args([
            "install",
            "-q",
            "--disable-pip-version-check",
            "--no-build-isolation",
            "--no-deps",
            "--force-reinstall",
        ])
        .arg(repo().join("python"))
        .output()
        .map_err(|e| format!("pip: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "pip install ./python failed:\n{}",
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    Ok(py)
}

#[test]
fn the_python_package_renders_and_runs_tiles_on_a_local_dask_cluster() {
    let py = match python_with_drape() {
        Ok(p) => p,
        Err(why) => {
            skip("PYTHON", &why);
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let asc = d.join("utm.asc");
    write_asc(&asc, (420, 300), 740_000.0, 3_980_000.0, 30.0);
    scene(d, &asc, Some(UTM16N));
    let o = Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(["tiles", "scene.toml", "-o", "cli"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("cli/tiles.json")).unwrap()).unwrap();
    let (z0, z1) = (doc["minzoom"].to_string(), doc["maxzoom"].to_string());
    let o = Command::new(&py)
        .arg(repo_file("tests/python/check.py"))
        .arg(d.join("scene.toml"))
        .arg(d.join("cli"))
        .arg(d)
        .args([&z0, &z1])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "check.py failed:\n{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let facts: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or("{}")).unwrap();
    eprintln!("python package: {facts}");
    // nothing from EGL or Wayland about the session's runtime folder (the package gives
    // itself one, as the command line does)
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "the package let EGL complain:\n{err}");
    assert!(facts["tiles"].as_u64().unwrap() >= 4, "{facts}");
}
