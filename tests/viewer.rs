//! The interactive viewer under Xvfb: `drape view --frames N --screenshot` must produce
//! the headless GPU render of the same view, within the parity tolerance (1/255).
//! Needs `xvfb-run` and a GPU adapter (lavapipe counts); without them the test says
//! SKIPPED, and `DRAPE_REQUIRE_GPU=1` (set by CI) makes that a failure.

use std::process::Command;

#[test]
fn viewer_screenshot_equals_headless_render() {
    if Command::new("xvfb-run").arg("--help").output().is_err() {
        crate::util::skip("GPU", "the viewer test needs xvfb-run (Debian xvfb xauth)");
        return;
    }
    if crate::util::gpu_context("the viewer test").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_drape");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/suzanne.toml");
    let shot = dir.path().join("shot.png");
    let headless = dir.path().join("headless.png");
    let o = Command::new("xvfb-run")
        .args([
            "-a",
            "-s",
            "-screen 0 1280x800x24",
            exe,
            "view",
            scene,
            "--size",
            "320x240",
            "--quality",
            "fixed",
            "--frames",
            "3",
            "--screenshot",
        ])
        .arg(&shot)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "viewer failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = Command::new(exe)
        .arg("render")
        .arg(scene)
        .args(["--size", "320x240", "--quality", "fixed", "--backend", "gpu", "-o"])
        .arg(&headless)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "render failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let a = image::open(&shot).unwrap().to_rgba8();
    let b = image::open(&headless).unwrap().to_rgba8();
    assert_eq!(a.dimensions(), b.dimensions());
    let worst = a
        .pixels()
        .zip(b.pixels())
        .map(|(p, q)| (0..4).map(|k| (p[k] as i32 - q[k] as i32).abs()).max().unwrap())
        .max()
        .unwrap();
    assert!(
        worst <= 1,
        "viewer screenshot differs from the headless render by {worst}/255"
    );
    let covered = a.pixels().filter(|p| p[3] == 255).count();
    assert!(
        covered > 320 * 240 / 10,
        "the screenshot shows the surface ({covered} pixels)"
    );
}
