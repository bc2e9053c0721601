//! DEM levels (docs/design.md §7): a GeoTIFF read at level L streams its chunks once and
//! gives the block means of its full-resolution cells (holes skipped), with the extent
//! kept; a file with overviews gives its overview's cells; `auto` picks the coarsest
//! level whose cells are no larger than a sample, and exports stay at full resolution.

use std::path::Path;
use std::process::Command;

use drape::raster::level::{self, LevelChoice};
use drape::raster::{read_raster, read_raster_bytes, ReadOptions};

use crate::util::{drape, repo, repo_file, skip};

fn read_at(path: &Path, l: u32) -> drape::raster::Raster {
    let opts = ReadOptions {
        level: LevelChoice::Fixed(l),
        ..ReadOptions::default()
    };
    read_raster(path, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn same_cells(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
}

#[test]
fn a_streamed_level_is_the_block_mean_of_the_full_resolution_cells() {
    let mut n = 0;
    for e in std::fs::read_dir(repo_file("tests/data")).unwrap().flatten() {
        let path = e.path();
        if path.extension().is_none_or(|x| x != "tif") {
            continue;
        }
        let full = read_at(&path, 0);
        assert_eq!((full.factor, full.full_size), (1, (full.width, full.height)));
        for l in 1..=3 {
            let lvl = read_at(&path, l);
            let f = 1usize << l;
            let (w, h, want) = level::reduce(&full.values, full.width, full.height, f);
            assert_eq!((lvl.width, lvl.height), (w, h), "{}", path.display());
            assert_eq!((lvl.factor, lvl.full_size), (f, (full.width, full.height)));
            assert!(same_cells(&lvl.values, &want), "{} level {l}", path.display());
            // the same from the bytes in memory (the embedded-scene path)
            let bytes = std::fs::read(&path).unwrap();
            let opts = ReadOptions {
                level: LevelChoice::Fixed(l),
                ..ReadOptions::default()
            };
            let mem = read_raster_bytes(&path, &bytes, &opts).unwrap();
            assert!(
                same_cells(&mem.values, &want),
                "{} level {l} from memory",
                path.display()
            );
            if let (Some(g), Some(g0)) = (lvl.georef, full.georef) {
                let extent = |g: drape::raster::GeoRef, w: usize, h: usize| (g.dx * w as f64, g.dy * h as f64);
                let (a, b) = (extent(g, w, h), extent(g0, full.width, full.height));
                assert!((a.0 - b.0).abs() < 1e-9 * b.0 && (a.1 - b.1).abs() < 1e-9 * b.1);
                assert_eq!((g.west, g.north), (g0.west, g0.north));
            }
            n += 1;
        }
    }
    assert!(n >= 20, "{n} levels checked");
}

fn gdal(tool: &str, args: &[&str]) -> bool {
    match Command::new(tool).args(args).output() {
        Ok(o) if o.status.success() => true,
        Ok(o) => panic!("{tool} {args:?}: {}", String::from_utf8_lossy(&o.stderr)),
        Err(_) => false,
    }
}

#[test]
fn the_files_own_overviews_are_read_when_it_has_them() {
    let dir = tempfile::tempdir().unwrap();
    let src = repo_file("tests/data/gdal_i16_tiled16_lzw_pred2.tif");
    let dem = dir.path().join("ovr.tif");
    std::fs::copy(&src, &dem).unwrap();
    let d = dem.to_str().unwrap();
    // nearest-neighbour overviews differ from block means: reading them is visible
    if !gdal("gdaladdo", &["-q", "-r", "nearest", d, "2", "4"]) {
        return skip("GDAL", "gdaladdo (Debian gdal-bin) is not installed");
    }
    for (l, ovr) in [(1u32, "0"), (2, "1")] {
        let out = dir.path().join(format!("ovr{ovr}.tif"));
        assert!(gdal("gdal_translate", &["-q", "-ovr", ovr, d, out.to_str().unwrap()]));
        let lvl = read_at(&dem, l);
        let want = read_at(&out, 0);
        assert_eq!((lvl.width, lvl.height), (want.width, want.height), "level {l}");
        assert!(same_cells(&lvl.values, &want.values), "level {l} is overview {ovr}");
        let streamed = read_at(&src, l);
        assert!(
            !same_cells(&lvl.values, &streamed.values),
            "level {l}: nearest, not means"
        );
    }
    // a level past the coarsest overview reduces that overview further
    let l3 = read_at(&dem, 3);
    let ovr1 = read_at(&dir.path().join("ovr1.tif"), 0);
    let (w, h, want) = level::reduce(&ovr1.values, ovr1.width, ovr1.height, 2);
    assert_eq!((l3.width, l3.height), (w, h));
    assert!(same_cells(&l3.values, &want));
}

#[test]
fn auto_reads_the_level_the_view_needs_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    // stderr of `drape render --dem DEM ARGS -v -o OUT` (fixed quality unless ARGS give
    // one: the samples a pixel are the flags')
    let run = |args: &str, out: &str| {
        let mut all = vec!["render", "--dem", dem, "-v", "-o", out];
        if !args.contains("--quality") {
            all.extend(["--quality", "fixed"]);
        }
        all.extend(args.split_whitespace());
        if args.starts_with("export") {
            all = vec!["export", "gltf", "--dem", dem, "-v", "-o", out];
        }
        let o = drape(dir.path(), &all);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // 403 x 344 cells in 96 px: about 4 cells a pixel, level 2
    let e = run("--size 96x0", "a.png");
    assert!(
        e.contains("level 2 of the DEM (101 x 86 of its 403 x 344 cells)"),
        "{e}"
    );
    // supersampling asks for a finer level
    let e = run("--size 96x0 --supersample 2", "b.png");
    assert!(e.contains("level 1 of the DEM"), "{e}");
    // and so do the samples a quality level picks: the default layers' spots are half a
    // pixel at 96 px, balanced plans 14 x 14 samples (the prefiltered rule, issue 34) and
    // refines per pixel on a lattice of centres and corners, which reads the level of
    // half-pixel cells (issue 30)
    let e = run("--size 96x0 --quality balanced", "b2.png");
    assert!(e.contains("14x14 samples") && e.contains("level 1 of the DEM"), "{e}");
    // with the samples given, the level they need: every cell
    let e = run("--size 96x0 --quality balanced --supersample 16", "b3.png");
    assert!(!e.contains("of the DEM ("), "{e}");
    // a fixed level, and full resolution, as asked
    let e = run("--size 96x0 --dem-level 0", "c.png");
    assert!(!e.contains("of the DEM ("), "{e}");
    let e = run("--dem-level 1", "d.png");
    assert!(e.contains("level 1 of the DEM (202 x 172"), "{e}");
    // an image at least as large as the DEM reads it whole
    let e = run("", "e.png");
    assert!(!e.contains("of the DEM ("), "{e}");
    // exports write the surface, not a view: full resolution unless asked
    let e = run("export", "f.glb");
    assert!(!e.contains("of the DEM ("), "{e}");
    // shape analysis asks for its grid's side, not the image's
    let shape = |max_side: &str| {
        let o = drape(
            dir.path(),
            &["shape", "--dem", dem, "--max-side", max_side, "-v", "-o", "sh"],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = shape("100");
    assert!(e.contains("level 2 of the DEM (101 x 86"), "{e}");
    let e = shape("4096");
    assert!(!e.contains("of the DEM ("), "{e}");
    let o = drape(dir.path(), &["render", "--dem", dem, "--dem-level", "x", "-o", "g.png"]);
    assert_eq!(o.status.code(), Some(2), "bad level is bad usage");
}

/// `read_at` with a window in CRS units.
fn read_window(path: &Path, l: u32, window: [f64; 4]) -> drape::raster::Raster {
    let opts = ReadOptions {
        level: LevelChoice::Fixed(l),
        window: Some(window),
        ..ReadOptions::default()
    };
    read_raster(path, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The windowed reads of every georeferenced test DEM (tiles, strips, planes, the tiff
/// crate's fallback, and a copy with overviews) against the whole file read at the same
/// level and cut to the window's cells: the same cells, the same georeference.
#[test]
fn a_window_reads_the_cells_the_whole_file_has_there() {
    let dir = tempfile::tempdir().unwrap();
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(repo_file("tests/data"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "tif"))
        .collect();
    let ovr = dir.path().join("ovr.tif");
    std::fs::copy(repo_file("tests/data/gdal_i16_tiled16_lzw_pred2.tif"), &ovr).unwrap();
    if gdal("gdaladdo", &["-q", "-r", "average", ovr.to_str().unwrap(), "2", "4"]) {
        files.push(ovr);
    } else if std::env::var_os("DRAPE_REQUIRE_GDAL").is_some() {
        panic!("gdaladdo (Debian gdal-bin) is required (DRAPE_REQUIRE_GDAL)");
    }
    let mut n = 0;
    for path in &files {
        let full0 = read_at(path, 0);
        let Some(g) = full0.georef else { continue };
        let (w, h) = (full0.width as f64, full0.height as f64);
        // fractions of the extent: inside, across an edge, one cell, the whole
        for [a, b, c, d] in [
            [0.21, 0.13, 0.67, 0.58],
            [-0.5, 0.4, 0.3, 1.7],
            [0.5, 0.5, 0.5 + 0.4 / w, 0.5 + 0.4 / h],
            [-1.0, -1.0, 2.0, 2.0],
        ] {
            let window = [
                g.west + a * g.dx * w,
                g.north - d * g.dy * h,
                g.west + c * g.dx * w,
                g.north - b * g.dy * h,
            ];
            let (cols, rows) =
                drape::raster::pixel_window(path, Some(&g), (full0.width, full0.height), window).unwrap();
            for l in 0..=2u32 {
                // the level a window this size has (a tiny window has fewer levels)
                let lw = LevelChoice::Fixed(l).choose(cols.len(), rows.len());
                let f = 1usize << lw;
                let full = read_at(path, lw);
                let lc = cols.start / f..cols.end.div_ceil(f);
                let lr = rows.start / f..rows.end.div_ceil(f);
                let want = drape::raster::crop(&full.values, full.width, lc.clone(), lr.clone());
                let got = read_window(path, l, window);
                let what = format!("{} window {window:?} level {lw}", path.display());
                assert_eq!((got.width, got.height), (lc.len(), lr.len()), "{what}");
                assert_eq!(got.factor, f, "{what}");
                assert!(same_cells(&got.values, &want), "{what}: cells differ");
                let (gw, gf) = (got.georef.unwrap(), full.georef.unwrap());
                assert!(
                    (gw.west - (gf.west + lc.start as f64 * gf.dx)).abs() < 1e-9 * gf.dx.max(1.0),
                    "{what}"
                );
                assert!(
                    (gw.north - (gf.north - lr.start as f64 * gf.dy)).abs() < 1e-9 * gf.dy.max(1.0),
                    "{what}"
                );
                assert_eq!((gw.dx, gw.dy), (gf.dx, gf.dy), "{what}");
                n += 1;
            }
        }
        // a window off the raster names the file
        let off = [
            g.west - 10.0 * g.dx * w,
            g.north,
            g.west - 9.0 * g.dx * w,
            g.north + g.dy,
        ];
        let opts = ReadOptions {
            window: Some(off),
            ..ReadOptions::default()
        };
        let err = read_raster(path, &opts)
            .expect_err("a window off the raster is refused")
            .to_string();
        assert!(
            err.contains(&*path.to_string_lossy()) && err.contains("does not overlap"),
            "{err}"
        );
    }
    assert!(n >= 100, "{n} windows checked");
}

#[test]
fn a_window_renders_its_part_of_the_dem_georeferenced_or_is_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    let full = read_at(Path::new(dem), 0);
    let g = full.georef.unwrap();
    let (w, h) = (full.width as f64, full.height as f64);
    // the middle third of the DEM
    let window = [
        g.west + g.dx * w / 3.0,
        g.north - g.dy * h * 2.0 / 3.0,
        g.west + g.dx * w * 2.0 / 3.0,
        g.north - g.dy * h / 3.0,
    ];
    let arg = format!("--window={},{},{},{}", window[0], window[1], window[2], window[3]);
    let o = drape(
        dir.path(),
        &["render", "--dem", dem, &arg, "--no-layers", "-v", "-o", "w.tif"],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    let (cols, rows) =
        drape::raster::pixel_window(Path::new(dem), Some(&g), (full.width, full.height), window).unwrap();
    assert!(
        e.contains(&format!("surface: {} x {} cells", cols.len(), rows.len())),
        "{e}"
    );
    // the written plan view lies over the window (its margin around it)
    let out = read_at(&dir.path().join("w.tif"), 0);
    let og = out.georef.unwrap();
    let (cx, cy) = (
        og.west + og.dx * out.width as f64 / 2.0,
        og.north - og.dy * out.height as f64 / 2.0,
    );
    let (wx, wy) = ((window[0] + window[2]) / 2.0, (window[1] + window[3]) / 2.0);
    assert!(
        (cx - wx).abs() < 2.0 * g.dx && (cy - wy).abs() < 2.0 * g.dy,
        "centre {cx},{cy} vs {wx},{wy}"
    );
    // bad windows: malformed, inverted, off the DEM, a DEM without georeference
    for (args, want) in [
        (vec!["--window=1,2,3"], "needs 4 numbers"),
        (vec!["--window=3,2,1,4"], "west < east"),
        (vec!["--window=0,0,1,1"], "does not overlap"),
    ] {
        let mut all = vec!["render", "--dem", dem, "-o", "bad.png"];
        all.extend(args);
        let o = drape(dir.path(), &all);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(want), "{e}");
        assert!(!dir.path().join("bad.png").exists());
    }
    let png = repo().join("scenes/data/flat.png");
    let o = drape(
        dir.path(),
        &[
            "render",
            "--dem",
            png.to_str().unwrap(),
            "--window=0,0,1,1",
            "-o",
            "bad.png",
        ],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("flat.png") && e.contains("no georeference"),
        "{e}"
    );
}

/// Spots are placed in world units by a global hash (docs/design.md §4): a window of a
/// DEM gets the default layers of the whole DEM (their sigmas scale with the whole file)
/// and the spots the whole DEM has there, so each layer's perturbation at a ground point
/// is the whole DEM's, to within the two texel grids' bilinear sampling (the window's
/// maps are its own grid over its own extent), here at 24 texels per sigma: spots
/// placed anywhere else would differ by tens of degrees.
#[test]
fn a_window_is_draped_with_the_whole_dems_spots() {
    use drape::pipeline::prepare;
    use drape::scene::LoadedScene;
    use drape::settings::Flags;
    for dem in ["scenes/data/jacksboro.tif", "tests/data/webmercator.tif"] {
        let path = repo().join(dem);
        let full = read_at(&path, 0);
        let g = full.georef.unwrap();
        let (w, h) = (full.width as f64, full.height as f64);
        // a window of whole cells, off-centre, and its cells' edges
        let (c0, c1, r0, r1) = (
            (w * 0.3).floor(),
            (w * 0.8).floor(),
            (h * 0.2).floor(),
            (h * 0.6).floor(),
        );
        let window = [
            g.west + g.dx * (c0 + 0.25),
            g.north - g.dy * (r1 - 0.25),
            g.west + g.dx * (c1 - 0.25),
            g.north - g.dy * (r0 + 0.25),
        ];
        // fixed quality: a window's pixel is smaller than the whole DEM's at one image
        // size, so the default quality would prefilter its spots less (issue 34)
        let ov = |window| Flags {
            dem: Some(path.clone()),
            dem_level: Some(level::DemLevel::Level(0)),
            window,
            quality: Some(drape::pipeline::quality::Quality::Fixed),
            ..Flags::default()
        };
        let mut scene = LoadedScene::empty("w");
        scene.spec.perturbation.texels_per_sigma = Some(24.0);
        let whole = prepare(&scene, &ov(None)).unwrap();
        let part = prepare(&scene, &ov(Some(window))).unwrap();
        let sigmas = |p: &drape::pipeline::Prepared| {
            p.settings
                .layer_list()
                .iter()
                .map(|l| l.spots.sigma)
                .collect::<Vec<_>>()
        };
        assert_eq!(sigmas(&whole), sigmas(&part), "{dem}: the default layers' sigmas");
        let (fw, fp) = (whole.surface.spot_frame, part.surface.spot_frame);
        let (lw, lp) = (whole.surface.uv_extent.as_dvec2(), part.surface.uv_extent.as_dvec2());
        // the window's corner is c0 x r0 cells into the whole DEM
        let cell = lw / glam::DVec2::new(w, h);
        let off = fp.anchor - fw.anchor;
        assert!(
            (off - glam::DVec2::new(c0, r0) * cell).abs().max_element() < 1e-6 * lw.max_element(),
            "{dem}: {off}"
        );
        let mut worst = 0.0f64;
        let mut errs = Vec::new();
        let n = 60;
        for (lw_maps, lp_maps) in whole.stack.layers().iter().zip(part.stack.layers()) {
            assert_eq!(lw_maps.sigma, lp_maps.sigma);
            for j in 0..n {
                for i in 0..n {
                    // ground points inside the window, two cells off its edges
                    let q = glam::DVec2::new(
                        2.0 * cell.x + (lp.x - 4.0 * cell.x) * i as f64 / (n - 1) as f64,
                        2.0 * cell.y + (lp.y - 4.0 * cell.y) * j as f64 / (n - 1) as f64,
                    );
                    let uv_p = (q / lp).as_vec2();
                    let uv_w = ((q + off) / lw).as_vec2();
                    let (_, dp) = lp_maps.sample(uv_p);
                    let (_, dw) = lw_maps.sample(uv_w);
                    let nrm = |d: glam::Vec2| glam::Vec3::new(d.x, d.y, (1.0 - d.length_squared()).max(0.0).sqrt());
                    let e = crate::util::angle_deg(nrm(dp), nrm(dw));
                    worst = worst.max(e);
                    errs.push(e);
                }
            }
        }
        errs.sort_by(f64::total_cmp);
        let p99 = errs[errs.len() * 99 / 100];
        eprintln!(
            "{dem}: window {c0}..{c1} x {r0}..{r1}: perturbation differs by p99 {p99:.3} deg, max {worst:.3} deg"
        );
        assert!(p99 < 0.1 && worst < 0.3, "{dem}: p99 {p99} max {worst} degrees");
    }
}
