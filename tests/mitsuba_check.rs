//! The Mitsuba 3 cross-check (tests/mitsuba/run.sh) on the default terrain, the Figure 2.23
//! dimples scene and a real mesh (suzanne): normals within 0.01 degrees at the 99.9th
//! percentile, radiance RMSE at most 1e-5 (CPU; 1e-4 GPU) and 99.9th percentile at most 1/255, from drape's
//! CPU and GPU renderers, at pixel centres (`--quality fixed`); and what users get (the
//! default scene at the default quality, a 1 m lidar-like DEM at balanced and draft)
//! against Mitsuba's converged box-filtered pixels, within the level's budget. Needs python3 (the script makes its venv with mitsuba 3.9.1) and,
//! for speed, Debian's libllvm19; without a usable Python it says SKIPPED, and
//! `DRAPE_REQUIRE_MITSUBA=1` (set by CI) makes that a failure.

use std::process::Command;

use crate::util::{repo, required, skip};

/// True when tests/mitsuba/.venv has Mitsuba, making it (tests/mitsuba/requirements.txt)
/// on first use when python3 can; says SKIPPED otherwise (a failure with
/// DRAPE_REQUIRE_MITSUBA=1).
fn can_run() -> bool {
    let dir = repo().join("tests/mitsuba");
    let python = dir.join(".venv/bin/python");
    let works = || {
        Command::new(&python)
            .args(["-c", "import mitsuba"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !works() {
        eprintln!("setting up tests/mitsuba/.venv (mitsuba 3.9.1, drjit 1.5.0, numpy)");
        let _ = Command::new("python3")
            .args(["-m", "venv"])
            .arg(dir.join(".venv"))
            .status()
            .is_ok_and(|s| s.success())
            && Command::new(dir.join(".venv/bin/pip"))
                .args(["install", "-q", "--disable-pip-version-check", "-r"])
                .arg(dir.join("requirements.txt"))
                .status()
                .is_ok_and(|s| s.success());
    }
    let ok = works();
    if !ok {
        let msg = "the Mitsuba check needs tests/mitsuba/.venv with mitsuba 3.9.1 (could not make it: needs python3-venv and PyPI)";
        skip("MITSUBA", msg);
    }
    ok
}

#[test]
fn drape_agrees_with_mitsuba_on_terrain_dimples_and_a_mesh() {
    if !can_run() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let lidar = lidar_like_scene(tmp.path());
    let lidar = lidar.to_str().unwrap();
    // issue 30: what users get (the default quality and draft) against Mitsuba's
    // converged box-filtered pixels (N x N stratified, its own error printed), within the
    // level's budget; radiance reported beside it
    let converged: [(&str, Vec<&str>, &str); 3] = [
        (
            "default_balanced",
            vec!["--size", "192x0"],
            "--converged 32 --budget 0.5",
        ),
        (
            "lidar_balanced",
            vec![lidar, "--size", "192x0"],
            "--converged 32 --budget 0.5",
        ),
        (
            "lidar_draft",
            vec![lidar, "--size", "192x0", "--quality", "draft"],
            "--converged 16 --budget 2",
        ),
    ];
    let scenes: [(&str, &[&str]); 5] = [
        // pixel centres, as Mitsuba's check renders them (one sample a pixel)
        ("default", &["--size", "256x0", "--quality", "fixed"]),
        (
            "fig2_23",
            &["scenes/fig2_23_gradient.toml", "--size", "256x0", "--quality", "fixed"],
        ),
        (
            "suzanne",
            &["scenes/suzanne.toml", "--size", "256x0", "--quality", "fixed"],
        ),
        // the seed's Figure 2.25 BRDF with its roughness and F0 from data
        (
            "cook_torrance",
            &["scenes/cook_torrance.toml", "--size", "256x0", "--quality", "fixed"],
        ),
        // ka, kd, ks, n, Od and Os from data
        (
            "lighting_parameters",
            &[
                "scenes/lighting_parameters.toml",
                "--size",
                "256x0",
                "--quality",
                "fixed",
            ],
        ),
    ];
    let mut failed = Vec::new();
    let runs = scenes
        .iter()
        .map(|(name, args)| (*name, args.to_vec(), ""))
        .chain(converged);
    for (name, args, check_args) in runs {
        let dir = tmp.path().join(name);
        let o = Command::new(repo().join("tests/mitsuba/run.sh"))
            .args(args)
            .current_dir(repo())
            .env("DRAPE_BIN", env!("CARGO_BIN_EXE_drape"))
            .env("MITSUBA_CHECK_DIR", &dir)
            .env("MITSUBA_CHECK_ARGS", check_args)
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout);
        eprintln!(
            "== {name}\n{}",
            out.lines()
                .filter(|l| !l.starts_with("wrote "))
                .collect::<Vec<_>>()
                .join("\n")
        );
        if !o.status.success() {
            eprintln!("{}", String::from_utf8_lossy(&o.stderr));
            failed.push(name);
            continue;
        }
        let report: String = std::fs::read_to_string(dir.join("check_report.json")).unwrap();
        assert!(report.contains("\"cpu\": {"), "{name}: no CPU comparison");
        if required("GPU") {
            assert!(report.contains("\"gpu\": {"), "{name}: no GPU comparison");
        }
    }
    assert!(failed.is_empty(), "Mitsuba check failed on {failed:?}");
}

/// A 1 m DEM like a lidar product's (smooth hills and ridges, 240 x 240 cells, metres
/// to the millimetre) and a scene with slope and northness spots of 5 and 2.2 m on it,
/// written into `dir`; the scene's path.
fn lidar_like_scene(dir: &std::path::Path) -> std::path::PathBuf {
    let n = 240;
    let mut asc = format!("ncols {n}\nnrows {n}\nxllcorner 300000\nyllcorner 5000000\ncellsize 1\n");
    for j in 0..n {
        let row: Vec<String> = (0..n)
            .map(|i| {
                let (x, y) = (i as f64 - 120.0, j as f64 - 120.0);
                let z = 50.0
                    + 18.0 * (-(x * x + 0.5 * y * y) / 2500.0).exp()
                    + 3.0 * (0.07 * x + 0.05 * y).sin()
                    + 1.5 * (0.11 * y - 0.03 * x).cos();
                format!("{z:.3}")
            })
            .collect();
        asc += &(row.join(" ") + "\n");
    }
    std::fs::write(dir.join("lidar.asc"), asc).unwrap();
    let scene = dir.join("lidar.toml");
    std::fs::write(
        &scene,
        "[surface]\ndem = \"lidar.asc\"\n\
         [[layers]]\nname = \"slope\"\nsource = \"slope\"\nsigma = 5.0\n\
         [[layers]]\nname = \"northness\"\nsource = \"northness\"\nsigma = 2.2\n\
         map = { mode = \"fixed\", lo = -1, hi = 1, range = \"signed\" }\n",
    )
    .unwrap();
    scene
}
