//! Helpers every test area shares: paths into the repository, angles and percentiles,
//! rendering through the library's one entry, and the one require-or-skip rule.

use std::path::PathBuf;

use drape::image::Image;
use drape::pipeline::Prepared;
use drape::render::Backend;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A path inside the repository.
pub fn repo_file(p: &str) -> PathBuf {
    repo().join(p)
}

pub use drape::angle::angle_deg;

/// The `q` quantile (0..1) of `v`, nearest rank; sorts `v`.
pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Runs the `drape` binary with `args` in `dir` (XDG_RUNTIME_DIR set, as CI sets it).
pub fn drape(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("runs drape")
}

/// What a run printed on stderr.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Renders `p` on `backend` through [`drape::render::render`].
pub fn render(p: &Prepared, backend: Backend) -> Image {
    drape::render::render(p, backend)
        .unwrap_or_else(|e| panic!("{e}"))
        .image
}

/// True when `DRAPE_REQUIRE_<TOOL>=1`: a missing tool is then a failure, not a skip.
/// The one rule for every `DRAPE_REQUIRE_*` variable (CI sets them all to 1).
pub fn required(tool: &str) -> bool {
    std::env::var(format!("DRAPE_REQUIRE_{tool}")).is_ok_and(|v| v == "1")
}

/// Reports a test that cannot run because `tool` is missing (`why`): a failure when
/// [`required`], else a loud SKIPPED line.
pub fn skip(tool: &str, why: &str) {
    if required(tool) {
        panic!("{why}; DRAPE_REQUIRE_{tool}=1, so this is a failure");
    }
    eprintln!("SKIPPED: {why}");
}

/// A fresh folder `name` in `dir` with a tmpfs of `size` (mount's `size=`, e.g. `64k`)
/// mounted on it, for full-disk cases (unmount it with `umount`); `None` after [`skip`]
/// (tool `TMPFS`) where it cannot be mounted (not root), `what` naming the cases skipped.
pub fn small_tmpfs(dir: &std::path::Path, name: &str, size: &str, what: &str) -> Option<std::path::PathBuf> {
    let small = dir.join(name);
    std::fs::create_dir(&small).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
        .arg(&small)
        .output()
        .is_ok_and(|o| o.status.success());
    if !mounted {
        skip(
            "TMPFS",
            &format!("cannot mount a small tmpfs (needs root): {what} did not run"),
        );
        return None;
    }
    Some(small)
}

/// A GPU device for `what`, or `None` after [`skip`] (tool `GPU`).
pub fn gpu_context(what: &str) -> Option<drape::gpu::GpuContext> {
    match drape::gpu::GpuContext::new() {
        Ok(c) => {
            // CI runs the GPU tests again with WGPU_BACKEND=gl: they must run on GL then
            if std::env::var("WGPU_BACKEND").is_ok_and(|b| b.eq_ignore_ascii_case("gl")) {
                assert_eq!(
                    c.info.backend,
                    wgpu::Backend::Gl,
                    "WGPU_BACKEND=gl gave {}",
                    c.describe()
                );
            }
            Some(c)
        }
        Err(why) => {
            skip(
                "GPU",
                &format!("{what} need a GPU adapter ({why}); install mesa-vulkan-drivers (lavapipe, Vulkan) or libegl1 libgl1-mesa-dri (Mesa GL)"),
            );
            None
        }
    }
}
