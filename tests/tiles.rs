//! Map tiles (`drape tiles`, docs/design.md §20): a block of tiles rendered one by one is bit
//! for bit the block rendered as one image, in Web Mercator over a geographic GeoTIFF
//! (windows read alone), a data raster in another CRS as layer and colour, a UTM grid
//! read whole, a tiled UTM GeoTIFF at a reduced level
//! (needs gdal_translate: `DRAPE_REQUIRE_GDAL=1` makes its absence a failure) and in the
//! DEM-grid scheme; the projection lattice errs by at most 0.01 px; the CLI writes what tiles.json lists, resumes, and refuses bad
//! input; the page shows the tiles in headless Chromium (`DRAPE_REQUIRE_NODE=1`).

use std::path::{Path, PathBuf};
use std::process::Command;

use drape::scene::LoadedScene;
use drape::settings::Flags;
use drape::tiles::{TileId, TileOptions, TileSet};

use crate::util::{repo_file, skip};

pub const UTM16N: &str = "EPSG:32616";

/// A rolling terrain with a hole: `w x h` cells, elevations in metres.
fn terrain(i: usize, j: usize) -> f64 {
    let (x, y) = (i as f64, j as f64);
    if (x - 150.0).hypot(y - 90.0) < 12.0 {
        return -9999.0;
    }
    300.0 + 80.0 * (x / 37.0).sin() * (y / 23.0).cos() + 0.4 * x - 0.2 * y + 15.0 * ((x + y) / 7.0).sin()
}

/// Writes an ESRI ASCII grid of [`terrain`] (`cell` metres, corner `west, south`).
pub fn write_asc(path: &Path, size: (usize, usize), west: f64, south: f64, cell: f64) {
    crate::reproject::write_asc(path, size, west, south, cell, terrain, None);
}

/// A scene over `dem` with two layers (slope, northness) and elevation as colour.
pub fn scene(dir: &Path, dem: &Path, crs: Option<&str>) -> LoadedScene {
    let crs = crs.map(|c| format!("crs = {c:?}\n")).unwrap_or_default();
    let s = format!(
        r#"[surface]
dem = {:?}
{crs}
[[layers]]
name = "slope"
source = "slope"
sigma = 90.0
[[layers]]
name = "northness"
source = "northness"
sigma = 40.0
map = {{ mode = "fixed", lo = -1.0, hi = 1.0, range = "signed" }}
[material.color]
source = "elevation"
colormap = "terrain"
"#,
        dem.display().to_string()
    );
    let p = dir.join("scene.toml");
    std::fs::write(&p, s).unwrap();
    LoadedScene::load(&p).unwrap()
}

/// Renders up to 3 x 3 tiles of zoom `z` one by one and as one image; asserts the
/// bytes are equal and that the block shows terrain in more than one tile.
fn assert_seamless(set: &TileSet, z: u8, label: &str) {
    let r = set.range(z);
    let n = set.tile_size;
    let (x0, y0) = (r.x0, r.y0);
    let (nx, ny) = ((r.x1 - r.x0).min(3), (r.y1 - r.y0).min(3));
    assert!(nx * ny >= 2, "{label}: zoom {z} has only {} tile(s)", nx * ny);
    let (bw, bh) = (nx * n, ny * n);
    let block = set
        .render_block(z, (x0 as u64 * n as u64, y0 as u64 * n as u64), (bw, bh))
        .unwrap();
    let mut with_terrain = 0;
    let mut differing = 0u64;
    for ty in 0..ny {
        for tx in 0..nx {
            let id = TileId {
                z,
                x: x0 + tx,
                y: y0 + ty,
            };
            let tile = set.render(id).unwrap();
            if tile.chunks_exact(4).any(|p| p[3] > 0) {
                with_terrain += 1;
            }
            for row in 0..n {
                let t = &tile[(row * n * 4) as usize..((row + 1) * n * 4) as usize];
                let at = (((ty * n + row) * bw + tx * n) * 4) as usize;
                let b = &block[at..at + (n * 4) as usize];
                differing += t.iter().zip(b).filter(|(a, b)| a != b).count() as u64;
            }
        }
    }
    assert!(with_terrain >= 2, "{label}: only {with_terrain} tile(s) show terrain");
    assert_eq!(
        differing, 0,
        "{label}: zoom {z}: {differing} bytes differ between the tiles and the block"
    );
    eprintln!(
        "{label}: zoom {z} (DEM level {}), {nx} x {ny} tiles: bit-identical to the block",
        set.level_for_zoom(z)
    );
}

fn open(scene: &LoadedScene, flags: Flags, opts: TileOptions) -> TileSet {
    TileSet::open(&drape::settings::Settings::resolve(scene, &flags).unwrap(), &opts).unwrap()
}

#[test]
fn tiles_join_without_seams() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // the embedded default (a geographic GeoTIFF read window by window, colour from
    // elevation): full resolution and one level down
    let default = LoadedScene::embedded_default();
    let set = open(&default, Flags::default(), TileOptions::default());
    assert_eq!(set.scheme, drape::tiles::Scheme::Mercator);
    assert_seamless(&set, 11, "default scene");
    assert_seamless(&set, 10, "default scene");
    // a data raster in another CRS (geographic .asc + .prj) as a layer and as the colour
    // over the default DEM: read once, sampled at each sample's UV on the whole DEM
    let raster = d.join("rain.asc");
    crate::reproject::write_asc(
        &raster,
        (100, 80),
        -84.5,
        36.4,
        0.005,
        |i, j| 100.0 + 40.0 * (i as f64 / 9.0).sin() + 2.0 * j as f64,
        Some(crate::reproject::WGS84_WKT),
    );
    let toml = d.join("rain.toml");
    std::fs::write(
        &toml,
        format!(
            "[surface]\ndem = {:?}\n[[layers]]\nname = \"rain\"\nsource = \"raster\"\npath = \"rain.asc\"\nsigma = 300.0\n[material.color]\nlayer = \"rain\"\ncolormap = \"viridis\"\n",
            repo_file("scenes/data/jacksboro.tif").display().to_string()
        ),
    )
    .unwrap();
    let rain = LoadedScene::load(&toml).unwrap();
    let set = open(&rain, Flags::default(), TileOptions::default());
    assert_seamless(&set, 11, "raster layer and colour");
    // a UTM grid (.asc, read whole once per level) with a hole
    let asc = d.join("utm.asc");
    write_asc(&asc, (420, 300), 740_000.0, 3_980_000.0, 30.0);
    let utm = scene(d, &asc, Some(UTM16N));
    let set = open(&utm, Flags::default(), TileOptions::default());
    for z in [set.zooms.1, set.zooms.1 - 2] {
        assert_seamless(&set, z, "UTM grid");
    }
    // one sample a pixel: a zoom that reads a reduced level and still has two tiles
    let set = open(
        &utm,
        Flags::default(),
        TileOptions {
            supersample: Some(1),
            ..TileOptions::default()
        },
    );
    let reduced = (set.zooms.0..=set.zooms.1)
        .rev()
        .find(|&z| set.level_for_zoom(z) >= 1 && set.range(z).count() >= 2)
        .expect("a zoom at a reduced level with two tiles");
    assert_seamless(&set, reduced, "UTM grid, reduced level");
    // 512-pixel tiles, magnified past the cells
    let set = open(
        &utm,
        Flags::default(),
        TileOptions {
            tile_size: 512,
            supersample: Some(1),
            ..TileOptions::default()
        },
    );
    assert_seamless(&set, set.zooms.1 + 1, "UTM grid, 512 px");
    // no georeference: the DEM's own grid
    let png = d.join("plain.png");
    let img = image::ImageBuffer::from_fn(500, 380, |i, j| {
        image::Luma([(terrain(i as usize, j as usize).max(0.0) * 100.0).min(65535.0) as u16])
    });
    img.save(&png).unwrap();
    let plain_toml = d.join("plain.toml");
    std::fs::write(
        &plain_toml,
        format!(
            "[surface]\ndem = {:?}\ncell_size = 20.0\nelevation_scale = 0.01\n[[layers]]\nsource = \"slope\"\nsigma = 60.0\n",
            png.display().to_string()
        ),
    )
    .unwrap();
    let plain = LoadedScene::load(&plain_toml).unwrap();
    let set = open(&plain, Flags::default(), TileOptions::default());
    assert!(matches!(set.scheme, drape::tiles::Scheme::Grid { native: 1 }));
    assert_seamless(&set, 1, "DEM grid");
    // a tiled GeoTIFF in UTM, read window by window at a reduced level
    if Command::new("gdal_translate").arg("--version").output().is_err() {
        skip(
            "GDAL",
            "gdal_translate (Debian gdal-bin) is missing: the tiled GeoTIFF case of the seam test did not run",
        );
        return;
    }
    let tif = d.join("utm_tiled.tif");
    let o = Command::new("gdal_translate")
        .args(["-q", "-a_srs", UTM16N, "-a_nodata", "-9999", "-co", "TILED=YES"])
        .args(["-co", "BLOCKXSIZE=64", "-co", "BLOCKYSIZE=64"])
        .arg(&asc)
        .arg(&tif)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let geotiff = scene(d, &tif, None);
    let set = open(&geotiff, Flags::default(), TileOptions::default());
    for z in [set.zooms.1, set.zooms.1 - 1, set.zooms.1 - 2] {
        assert_seamless(&set, z, "tiled UTM GeoTIFF");
    }
    // the same tiles from the .asc and from the GeoTIFF: one DEM, two readers
    let from_asc = open(&utm, Flags::default(), TileOptions::default());
    let id = {
        let r = set.range(set.zooms.1);
        TileId {
            z: set.zooms.1,
            x: r.x0 + 1,
            y: r.y0 + 1,
        }
    };
    assert_eq!(set.render(id).unwrap(), from_asc.render(id).unwrap(), "tile {id}");
}

fn drape() -> Command {
    Command::new(env!("CARGO_BIN_EXE_drape"))
}

fn run(args: &[&str], dir: &Path) -> std::process::Output {
    drape().args(args).current_dir(dir).output().unwrap()
}

/// Every `z/x/y.png` under `dir`.
fn tile_files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = walk(dir)
        .into_iter()
        .filter(|p| p.extension().is_some_and(|x| x == "png") && p.parent() != Some(dir))
        .collect();
    out.sort();
    out
}

#[test]
fn the_cli_writes_the_pyramid_tilejson_and_page_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let asc = d.join("utm.asc");
    write_asc(&asc, (420, 300), 740_000.0, 3_980_000.0, 30.0);
    scene(d, &asc, Some(UTM16N));
    let out = d.join("tiles");
    let o = run(&["tiles", "scene.toml", "-o", "tiles", "-v"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("tiles.json")).unwrap()).unwrap();
    assert_eq!(doc["tilejson"], "3.0.0");
    assert_eq!(doc["tiles"][0], "{z}/{x}/{y}.png");
    let (z0, z1) = (doc["minzoom"].as_u64().unwrap(), doc["maxzoom"].as_u64().unwrap());
    assert!(z0 <= z1 && z1 >= 12, "zooms {z0}..{z1}");
    let b: Vec<f64> = doc["bounds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // the grid lies near 84.3 W, 36.0 N (UTM 16N, 240 km east of its meridian, 87 W)
    assert!(
        b[0] > -84.4 && b[2] < -84.1 && b[1] > 35.9 && b[3] < 36.1,
        "bounds {b:?}"
    );
    let files = tile_files(&out);
    assert!(files.len() >= 4, "{} tiles", files.len());
    for f in &files {
        let rel = f.strip_prefix(&out).unwrap();
        let z: u64 = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_str()
            .unwrap()
            .parse()
            .unwrap();
        assert!((z0..=z1).contains(&z), "{} outside the zooms", rel.display());
        let img = image::open(f).unwrap();
        assert_eq!((img.width(), img.height()), (256, 256));
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("leaflet.js") && html.contains("L.tileLayer"));
    assert!(out.join("leaflet.js").is_file() && out.join("legend.png").is_file());
    // the tile legend is sized to its content and gives sigma per zoom, not for one image
    let legend = image::open(out.join("legend.png")).unwrap();
    assert_eq!(legend.width(), drape::legend::BLOCK_WIDTH);
    assert!(
        legend.height() < 480,
        "a legend of {} px for two layers and a colour bar",
        legend.height()
    );
    // a rerun keeps every tile; --overwrite renders them again, to the same bytes
    let before: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    let o = run(&["tiles", "scene.toml", "-o", "tiles"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && err.contains(&format!("wrote 0 tiles, kept {}", files.len())),
        "{err}"
    );
    std::fs::remove_file(&files[0]).unwrap();
    let o = run(&["tiles", "scene.toml", "-o", "tiles"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("wrote 1 tiles, kept {}", files.len() - 1)),
        "{err}"
    );
    let o = run(&["tiles", "scene.toml", "-o", "tiles", "--overwrite"], d);
    assert!(o.status.success());
    let after: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    assert!(before == after, "a second run wrote other bytes");
    // no temporary file is left
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains(".tmp")))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// The tile columns (folder names) a pyramid in `dir` wrote, sorted.
fn tile_columns(dir: &Path) -> Vec<String> {
    let columns: std::collections::BTreeSet<String> = tile_files(dir)
        .iter()
        .filter_map(|p| p.parent()?.file_name().map(|c| c.to_string_lossy().into_owned()))
        .collect();
    columns.into_iter().collect()
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn bad_tile_requests_are_refused_with_reasons() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let asc = d.join("utm.asc");
    write_asc(&asc, (420, 300), 740_000.0, 3_980_000.0, 30.0);
    scene(d, &asc, Some(UTM16N));
    // too many tiles: the count, the limit and the flag that allows it
    let o = run(
        &[
            "tiles",
            "scene.toml",
            "-o",
            "t",
            "--zoom",
            "0..20",
            "--max-tiles",
            "100",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--max-tiles") && err.contains("more than the limit of 100"),
        "{err}"
    );
    assert!(!d.join("t").exists(), "nothing is written for a refused pyramid");
    // Web Mercator for a DEM with no place on the Earth
    let png = d.join("plain.png");
    image::ImageBuffer::from_fn(64, 64, |i, j| image::Luma([(i * 100 + j * 50) as u16]))
        .save(&png)
        .unwrap();
    let o = run(&["tiles", "--dem", "plain.png", "-o", "t", "--scheme", "mercator"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("plain.png") && err.contains("--scheme grid"),
        "{err}"
    );
    // a projected DEM that names no CRS
    let o = run(&["tiles", "--dem", "utm.asc", "-o", "t"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("utm.asc") && err.contains("surface.crs"),
        "{err}"
    );
    // a mesh, bad zooms, bad tile size
    let o = run(&["tiles", "--mesh", "x.obj", "-o", "t"], d);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("x.obj"));
    let o = run(&["tiles", "scene.toml", "-o", "t", "--zoom", "9..3"], d);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("zoom"));
    let o = run(&["tiles", "scene.toml", "-o", "t", "--tile-size", "300"], d);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("256 or 512"));
    // flags tiles would ignore are refused by name (and not offered in the help)
    for (flag, value) in [("--dem-renderer", "tracer"), ("--tangent-frames", "mitsuba")] {
        let o = run(&["tiles", "scene.toml", "-o", "t", flag, value], d);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(2) && err.contains(flag), "{flag}: {err}");
        assert!(!d.join("t").exists(), "{flag}: nothing written");
    }
    let help = String::from_utf8_lossy(&run(&["tiles", "--help"], d).stdout).to_string();
    for flag in ["--mesh", "--dem-renderer", "--tangent-frames"] {
        assert!(!help.contains(flag), "tiles --help offers {flag}");
    }
}

#[test]
fn a_full_disk_fails_naming_the_tile_and_leaves_no_partial_tile() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let asc = d.join("utm.asc");
    write_asc(&asc, (420, 300), 740_000.0, 3_980_000.0, 30.0);
    scene(d, &asc, Some(UTM16N));
    // 256 KiB: the page and a few tiles fit, the pyramid does not
    let Some(small) = crate::util::small_tmpfs(d, "small", "256k", "the full-disk case of drape tiles") else {
        return;
    };
    let o = run(&["tiles", "scene.toml", "-o", "small", "--zoom", "10..15"], d);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let files = walk(&small);
    // every tile there is a whole PNG (read before the tmpfs goes)
    let broken: Vec<String> = files
        .iter()
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .filter_map(|f| image::open(f).err().map(|e| format!("{}: {e}", f.display())))
        .collect();
    let _ = Command::new("umount").arg(&small).status();
    assert!(broken.is_empty(), "{broken:?}");
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("small/") && err.to_lowercase().contains("no space"),
        "{err}"
    );
    let temporary = |p: &PathBuf| p.file_name().is_some_and(|n| n.to_string_lossy().contains(".tmp"));
    assert!(!files.iter().any(temporary), "{files:?}");
}

#[test]
fn the_page_shows_the_tiles_in_chromium() {
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let modules = repo_file("tests/gltf/node_modules/puppeteer-core").is_dir();
    let browser = Path::new("/usr/bin/chromium").exists() || std::env::var_os("CHROMIUM").is_some();
    if !(node && modules && browser) {
        skip(
            "NODE",
            &format!(
                "the tile page check needs node ({node}), tests/gltf/node_modules ({modules}) and chromium ({browser})"
            ),
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(&["tiles", "-o", "tiles", "--zoom", "9..11"], d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shot = d.join("page.png");
    let o = Command::new("node")
        .arg(repo_file("tests/gltf/tiles_page.mjs"))
        .arg(d.join("tiles/index.html"))
        .arg(&shot)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or("{}")).unwrap();
    assert!(report["loaded"].as_u64().unwrap() >= 2, "{report}");
    assert_eq!(report["errors"].as_array().unwrap().len(), 0, "{report}");
    assert!(report["legend"].as_u64().unwrap() > 100, "{report}");
    // a spot's layer, value and units show on hover
    assert!(report["spots"].as_u64().unwrap() > 100, "{report}");
    let hover = report["hover"].as_str().unwrap_or("");
    assert!(
        (hover.starts_with("slope: ") && hover.ends_with(" °")) || hover.starts_with("northness: "),
        "{report}"
    );
    // the screenshot shows terrain where the tiles are: not the page's background
    let img = image::open(&shot).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    let c = img.get_pixel(w / 2, h / 2);
    assert!(*c != image::Rgb([0xd9, 0xde, 0xe3]), "the map's centre shows no tile");
}

/// Issue 33: coarse zooms, whose tiles span far more than the DEM, lay spots only where
/// the DEM is (they were refused: "limit 16000000 ... use a larger sigma"), and a run
/// that fails in a folder it made leaves no folder (no page, no tiles.json).
#[test]
fn coarse_zooms_render_and_a_failed_run_leaves_no_page() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dem = repo_file("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    let o = run(&["tiles", "--dem", dem, "-o", "coarse", "--zoom", "0-3"], d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tiles = tile_files(&d.join("coarse"));
    assert!(!tiles.is_empty(), "no tiles at zooms 0-3");
    assert!(d.join("coarse/index.html").exists() && d.join("coarse/tiles.json").exists());
    // a failure before any tile (a DEM with no CRS in Web Mercator) leaves nothing
    std::fs::write(
        d.join("nocrs.asc"),
        "ncols 3\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 30\n1 2 3\n4 5 6\n7 8 9\n",
    )
    .unwrap();
    let o = run(&["tiles", "--dem", "nocrs.asc", "-o", "failed"], d);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!d.join("failed").exists(), "a failed run left its folder");
}

/// Issue 33, item 3: a resumed run writes again a tile an interrupted one left empty or
/// cut short (only whole PNGs are kept), and two runs on one folder do not meet: a
/// folder whose lock a live process holds is refused, a lock left by a dead run is
/// taken over.
#[test]
fn a_resumed_run_rewrites_broken_tiles_and_one_run_holds_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dem = repo_file("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    let args = ["tiles", "--dem", dem, "-o", "t", "--zoom", "9-10"];
    let o = run(&args, d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tiles = tile_files(&d.join("t"));
    assert!(tiles.len() >= 4);
    let whole = std::fs::read(&tiles[0]).unwrap();
    std::fs::write(&tiles[0], b"").unwrap();
    std::fs::write(&tiles[1], &std::fs::read(&tiles[1]).unwrap()[..100]).unwrap();
    let o = run(&args, d);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success() && err.contains("wrote 2 tiles"), "{err}");
    assert_eq!(
        std::fs::read(&tiles[0]).unwrap(),
        whole,
        "the empty tile was not written again"
    );
    assert!(drape::tiles::complete_png(&tiles[1]));
    assert!(!d.join("t/.drape-tiles.lock").exists(), "the lock outlived the run");
    // a live holder (this test's own process) refuses the folder, untouched
    let lock = d.join("t/.drape-tiles.lock");
    std::fs::write(&lock, std::process::id().to_string()).unwrap();
    std::fs::remove_file(&tiles[0]).unwrap();
    let o = run(&args, d);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("another drape tiles run") && err.contains(".drape-tiles.lock"),
        "{err}"
    );
    assert!(!tiles[0].exists(), "a refused run wrote a tile");
    // a dead holder's lock is taken over
    std::fs::write(&lock, "4000000000").unwrap();
    let o = run(&args, d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(tiles[0].exists() && !lock.exists());
}

/// A geographic DEM across the antimeridian keeps both halves: the tiles east of 180
/// degrees are the columns past the last, rendered from the DEM's longitudes past 180
/// and written at their wrapped column (0, 1, ...), bit-identical to the block across
/// the seam; a DEM given wholly past 180 degrees lands in the western columns.
#[test]
fn a_dem_across_the_antimeridian_keeps_both_halves() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let wgs84 = Some(crate::reproject::WGS84_WKT);
    let hills = |i: usize, j: usize| 200.0 + 60.0 * (i as f64 / 7.0).sin() * (j as f64 / 5.0).cos();
    crate::reproject::write_asc(&d.join("across.asc"), (60, 40), 179.5, -17.0, 0.02, hills, wgs84);
    crate::reproject::write_asc(&d.join("past.asc"), (60, 40), 180.3, -17.0, 0.02, hills, wgs84);
    let opts = TileOptions {
        zoom: Some((8, 8)),
        ..TileOptions::default()
    };
    // spots of the DEM's scale (2 km cells)
    let scene_of = |dem: &str| {
        let p = d.join(format!("{dem}.toml"));
        std::fs::write(
            &p,
            format!(
                "[surface]\ndem = \"{dem}\"\n[[layers]]\nsource = \"slope\"\nsigma = 9000.0\n\
                 [[layers]]\nsource = \"elevation\"\nsigma = 4000.0\n"
            ),
        )
        .unwrap();
        LoadedScene::load(&p).unwrap()
    };
    let set = open(&scene_of("across.asc"), Flags::default(), opts.clone());
    let r = set.range(8);
    assert_eq!((r.x0, r.x1), (255, 257), "{r:?}");
    assert_seamless(&set, 8, "across the antimeridian");
    let o = run(&["tiles", "--dem", "across.asc", "--zoom", "8", "-o", "t"], d);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let columns = tile_columns(&d.join("t"));
    assert_eq!(columns, ["0", "255"], "{columns:?}");
    // wholly past 180: the columns from 0
    let set = open(&scene_of("past.asc"), Flags::default(), opts);
    let r = set.range(8);
    assert!(r.x0 == 0 && r.x1 <= 2, "{r:?}");
    let shown = (r.x0..r.x1).any(|x| {
        set.render(TileId { z: 8, x, y: r.y0 })
            .unwrap()
            .chunks_exact(4)
            .any(|p| p[3] > 0)
    });
    assert!(shown, "no terrain in the western columns");
    // a projected DEM across it (UTM zone 60 south, 700 .. 940 km east at 17 S): the
    // same two columns, not the whole row of the world's (its edges come back from the
    // CRS at 179 and -179 degrees)
    crate::reproject::write_asc(
        &d.join("utm.asc"),
        (120, 80),
        700_000.0,
        8_040_000.0,
        2000.0,
        hills,
        None,
    );
    let p = d.join("utm.toml");
    std::fs::write(
        &p,
        "[surface]\ndem = \"utm.asc\"\ncrs = \"EPSG:32760\"\n[[layers]]\nsource = \"slope\"\nsigma = 9000.0\n\
         [[layers]]\nsource = \"elevation\"\nsigma = 4000.0\n",
    )
    .unwrap();
    let utm = LoadedScene::load(&p).unwrap();
    let set = open(
        &utm,
        Flags::default(),
        TileOptions {
            zoom: Some((8, 8)),
            ..TileOptions::default()
        },
    );
    let r = set.range(8);
    assert_eq!((r.x0, r.x1), (255, 257), "{r:?}");
    assert_seamless(&set, 8, "a UTM DEM across the antimeridian");
    let o = run(&["tiles", "utm.toml", "--zoom", "8", "-o", "u"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("0 with no terrain"), "{err}");
    let columns = tile_columns(&d.join("u"));
    assert_eq!(columns, ["0", "255"], "{columns:?}");
}

/// One renderer: a DEM-grid tile at the native zoom (a pixel a cell) is, pixel for pixel,
/// `drape render`'s plan view of the same cells on the DEM's grid (the plan kernel,
/// one sample a pixel, no layers, the radiance as computed), the same bytes;
/// with layers they agree closely (tiles filter the spots from a lattice of nodes, the
/// render from its maps' texels) and the tile's zoom plan says what it used.
#[test]
fn a_grid_tile_is_the_plan_view_of_its_cells() {
    use drape::display::Contrast;
    use drape::image::Aov;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let asc = d.join("grid.asc");
    crate::reproject::write_asc(&asc, (256, 256), 0.0, 0.0, 30.0, terrain, None);
    let compare = |no_layers: bool| -> (u64, u64, u8, f64) {
        let flags = Flags {
            dem: Some(asc.clone()),
            no_layers,
            contrast: Some(Contrast::None),
            output: Some(d.join("plan.tif")),
            ..Flags::default()
        };
        let scene = LoadedScene::embedded_default();
        let settings = drape::settings::Settings::resolve(&scene, &flags).unwrap();
        let p = drape::pipeline::build(settings.clone()).unwrap();
        assert_eq!(
            (p.camera.width, p.camera.height),
            (256, 256),
            "the plan view is on the DEM's grid"
        );
        let image = crate::util::render(&p, drape::render::Backend::Cpu);
        let set = TileSet::open(
            &settings,
            &TileOptions {
                scheme: Some(drape::tiles::SchemeKind::Grid),
                ..TileOptions::default()
            },
        )
        .unwrap();
        assert!(matches!(set.scheme, drape::tiles::Scheme::Grid { native: 0 }));
        let tile = set.render(TileId { z: 0, x: 0, y: 0 }).unwrap();
        let (mut covered, mut within_one, mut worst, mut sum) = (0u64, 0u64, 0u8, 0u64);
        for (px, t) in image.pixels.iter().zip(tile.chunks_exact(4)) {
            let r = drape::output::png_pixel(*px, Aov::Shading);
            if r[3] == 255 && t[3] == 255 {
                covered += 1;
                let diff = (0..3).map(|c| r[c].abs_diff(t[c])).max().unwrap();
                worst = worst.max(diff);
                sum += diff as u64;
                within_one += u64::from(diff <= 1);
            }
        }
        eprintln!(
            "{}: {covered} pixels covered in both, {within_one} within one level, largest difference {worst}; the tile's plan: {}",
            if no_layers { "bare" } else { "default layers" },
            set.zoom_plan(0).describe(&set.layer_names())
        );
        (covered, within_one, worst, sum as f64 / covered.max(1) as f64)
    };
    let (covered, within_one, worst, _) = compare(true);
    assert!(covered > 250 * 250, "{covered} pixels covered");
    assert_eq!(
        within_one, covered,
        "bare: every covered pixel within one level (largest {worst})"
    );
    assert_eq!(worst, 0, "bare: the same bytes");
    let (covered, within_one, _, mean) = compare(false);
    assert!(covered > 250 * 250);
    assert!(
        within_one as f64 >= 0.99 * covered as f64 && mean < 0.5,
        "with layers: {within_one} of {covered} within one level, mean difference {mean:.3} levels"
    );
}

/// The projection lattice's error (issue 34, item 2), measured, not predicted: at 2000
/// pseudo-random sample positions of every zoom (default zooms and two overzoomed past
/// them), the DEM position a tile render takes ([`TileSet::lattice_point`]) is within
/// 0.01 output pixels of the exact projection ([`TileSet::dem_point`]), the difference
/// mapped through the projection's local Jacobian; on a UTM 16N grid across the zone's
/// eastern edge (84 W) and a polar stereographic (EPSG:3031) grid reaching the Web
/// Mercator pyramid's southern edge. Some zoom must project through a lattice (step > 1),
/// else the test would measure exact projection against itself.
#[test]
fn the_projection_lattice_stays_within_a_hundredth_of_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hills = |i: usize, j: usize| 200.0 + 50.0 * (i as f64 / 17.0).sin() * (j as f64 / 11.0).cos();
    // UTM 16N at 36 N: 84 W lies near easting 770 km
    let utm = d.join("edge.asc");
    crate::reproject::write_asc(&utm, (700, 300), 740_000.0, 3_980_000.0, 90.0, hills, None);
    // EPSG:3031: 500..1100 km from the pole along x, +-300 km along y (79.7 to 85.5 S,
    // longitudes spanning about 60 degrees)
    let polar = d.join("polar.asc");
    crate::reproject::write_asc(&polar, (600, 600), 500_000.0, -300_000.0, 1000.0, hills, None);
    let mut lattices = 0;
    for (label, dem, crs) in [
        ("UTM 16N across 84 W", &utm, UTM16N),
        ("EPSG:3031", &polar, "EPSG:3031"),
    ] {
        // bare terrain: the lattice maps positions whatever is shaded there
        let toml = d.join("bare.toml");
        std::fs::write(
            &toml,
            format!("[surface]\ndem = {:?}\ncrs = {crs:?}\n", dem.display().to_string()),
        )
        .unwrap();
        let sc = LoadedScene::load(&toml).unwrap();
        let base = open(&sc, Flags::default(), TileOptions::default());
        let (z0, z1) = base.zooms;
        let set = open(
            &sc,
            Flags::default(),
            TileOptions {
                zoom: Some((z0, z1 + 2)),
                ..TileOptions::default()
            },
        );
        let n = f64::from(set.tile_size);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for z in z0..=z1 + 2 {
            let r = set.range(z);
            let step = set.lattice_step(z);
            lattices += usize::from(step > 1);
            let (mut worst, mut measured) = (0.0f64, 0);
            for _ in 0..2000 {
                let x = (f64::from(r.x0) + next() * f64::from(r.x1 - r.x0)) * n;
                let y = (f64::from(r.y0) + next() * f64::from(r.y1 - r.y0)) * n;
                let (Some(exact), Some(approx)) = (set.dem_point(z, x, y), set.lattice_point(z, x, y)) else {
                    continue;
                };
                let e = set
                    .pixel_error(z, (x, y), exact, approx)
                    .unwrap_or_else(|| panic!("{label}: zoom {z}: no Jacobian at pixel ({x}, {y})"));
                worst = worst.max(e);
                measured += 1;
            }
            eprintln!("{label}: zoom {z}, lattice step {step} px: worst error {worst:.5} px over {measured} samples");
            assert!(
                measured >= 1000,
                "{label}: zoom {z}: only {measured} samples have a position"
            );
            assert!(
                worst <= drape::tiles::LATTICE_TOLERANCE_PX,
                "{label}: zoom {z}, step {step}: the lattice errs by {worst} px"
            );
        }
    }
    assert!(lattices > 0, "no zoom projects through a lattice");
}

/// A hostile neighbour (issue 33): a sigma far below the DEM's cells (40 m spots on a
/// 300 km DEM of 1 km cells, 3.5 M spots) ran for minutes measuring each spot's data on a
/// stencil finer than a cell, then ran out of 24 GB listing every spot as GeoJSON. It
/// now finishes: a stencil inside a quarter of a cell reads the data once, the list
/// stops at `MAX_LISTED_SPOTS` (the finest layers left out, with a warning naming them),
/// and the too-small spots are warned about.
#[test]
fn spots_far_below_the_cells_finish_and_say_why_they_are_not_listed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let hills = |i: usize, j: usize| 200.0 + 50.0 * (i as f64 / 17.0).sin() * (j as f64 / 11.0).cos();
    crate::reproject::write_asc(
        &d.join("coarse.asc"),
        (300, 300),
        500_000.0,
        3_900_000.0,
        1000.0,
        hills,
        None,
    );
    std::fs::write(
        d.join("tiny.toml"),
        format!(
            "[surface]\ndem = \"coarse.asc\"\ncrs = {UTM16N:?}\n[[layers]]\nname = \"tiny\"\nsource = \"northness\"\nsigma = 40.0\n[[layers]]\nname = \"wide\"\nsource = \"slope\"\nsigma = 9000.0\n"
        ),
    )
    .unwrap();
    let o = run(&["tiles", "tiny.toml", "-o", "t"], d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("layer \"tiny\": its") && err.contains("spots over the DEM are not listed"),
        "no warning about the unlisted spots: {err}"
    );
    assert!(!tile_files(&d.join("t")).is_empty());
    let list: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("t/spots.geojson")).unwrap()).unwrap();
    let features = list["features"].as_array().unwrap();
    assert!(!features.is_empty() && features.len() <= drape::tiles::MAX_LISTED_SPOTS);
    assert!(
        features.iter().all(|f| f["properties"]["layer"] == "wide"),
        "the finest layer is left out whole"
    );
}
