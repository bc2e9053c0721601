//! Plan views written as GeoTIFF are their DEM's own grid, as Cloud-Optimized GeoTIFFs:
//! `gdalinfo` (Debian gdal-bin) reads back the DEM's size, geotransform and CRS exactly
//! (geographic, projected and PixelIsPoint DEMs), RGBA8 bands (float32 for normals); a
//! smaller `--size` gives an integer decimation of that grid with the same origin; GDAL's
//! `validate_cloud_optimized_geotiff.py` (python3-gdal) passes the files, overviews and
//! all; nodata cells stay transparent. Views that cannot be georeferenced are refused
//! before anything is written. Without gdalinfo the test says SKIPPED;
//! `DRAPE_REQUIRE_GDAL=1` (CI) makes that a failure.

use std::path::Path;
use std::process::Command;

use crate::util::{drape, repo_file, skip};

fn gdalinfo(path: &Path) -> Option<serde_json::Value> {
    let o = Command::new("gdalinfo").arg("-json").arg(path).output().ok()?;
    assert!(
        o.status.success(),
        "gdalinfo {}: {}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    Some(serde_json::from_slice(&o.stdout).expect("gdalinfo -json gives JSON"))
}

/// The python3 that has GDAL's bindings (Debian's python3-gdal), for the COG validator.
fn gdal_python() -> Option<&'static str> {
    ["/usr/bin/python3", "python3"].into_iter().find(|py| {
        Command::new(py)
            .args(["-c", "import osgeo_utils.samples.validate_cloud_optimized_geotiff"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// GDAL's COG validator on `path` (full check: leaders, trailers, block order).
fn validate_cog(py: &str, path: &Path) {
    let o = Command::new(py)
        .args([
            "-m",
            "osgeo_utils.samples.validate_cloud_optimized_geotiff",
            "--full-check=yes",
        ])
        .arg(path)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.contains("is a valid cloud optimized GeoTIFF"),
        "{}: {out}{}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `Some(the COG validator's python, if there is one)` when gdalinfo runs, else `None`
/// after saying SKIPPED (a failure under `DRAPE_REQUIRE_GDAL=1`); the validator's absence
/// says SKIPPED too.
fn gdal_tools(what: &str) -> Option<Option<&'static str>> {
    if Command::new("gdalinfo").arg("--version").output().is_err() {
        skip("GDAL", &format!("{what} needs gdalinfo (Debian gdal-bin)"));
        return None;
    }
    let py = gdal_python();
    if py.is_none() {
        skip(
            "GDAL",
            "the COG check needs GDAL's Python bindings (Debian python3-gdal) for validate_cloud_optimized_geotiff.py",
        );
    }
    Some(py)
}

/// Georeferenced DEMs of each kind: geographic, projected (Web Mercator), PixelIsPoint.
const DEMS: [&str; 3] = [
    "scenes/data/jacksboro.tif",
    "tests/data/webmercator.tif",
    "tests/data/gdal_u16_point_deflate.tif",
];

/// A DEM's path, `gdalinfo -json`, geotransform and size.
fn dem_facts(dem: &str) -> (std::path::PathBuf, serde_json::Value, Vec<f64>, (u64, u64)) {
    let src = repo_file(dem);
    let info = gdalinfo(&src).unwrap();
    let d = geo_transform(&info);
    let size = info["size"].as_array().unwrap();
    let wh = (size[0].as_u64().unwrap(), size[1].as_u64().unwrap());
    (src, info, d, wh)
}

#[test]
fn plan_views_written_as_geotiff_are_their_dems_grid_as_cogs() {
    let Some(py) = gdal_tools("the GeoTIFF output test") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for dem in DEMS {
        let (src, dem_info, d, (w, h)) = dem_facts(dem);
        let s = src.to_str().unwrap();
        // no size: the DEM's grid, shading and normals
        for (out, aov, band) in [("out.tif", "shading", "Byte"), ("normal.tif", "normal", "Float32")] {
            let o = drape(dir.path(), &["render", "--dem", s, "--aov", aov, "-o", out]);
            assert!(o.status.success(), "{dem}: {}", String::from_utf8_lossy(&o.stderr));
            let said = String::from_utf8_lossy(&o.stdout);
            assert!(said.contains(&format!("({w} x {h}: the DEM's grid")), "{dem}: {said}");
            let info = gdalinfo(&dir.path().join(out)).unwrap();
            assert_eq!(info["size"], dem_info["size"], "{dem}: the DEM's size");
            assert_eq!(geo_transform(&info), d, "{dem}: the DEM's geotransform, exactly");
            assert_eq!(
                info["coordinateSystem"]["wkt"], dem_info["coordinateSystem"]["wkt"],
                "{dem}: the DEM's CRS"
            );
            let bands: Vec<&str> = info["bands"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| b["type"].as_str().unwrap())
                .collect();
            assert_eq!(bands, [band; 4], "{dem}: {aov}");
            assert_eq!(
                info["metadata"]["IMAGE_STRUCTURE"]["LAYOUT"], "COG",
                "{dem}: GDAL's COG layout"
            );
            if aov == "shading" {
                assert_eq!(info["bands"][3]["colorInterpretation"], "Alpha");
            }
            if let Some(py) = py {
                validate_cog(py, &dir.path().join(out));
            }
        }
        // a smaller size: the smallest integer decimation that fits, origin exact
        let o = drape(dir.path(), &["render", "--dem", s, "--size", "30x0", "-o", "small.tif"]);
        assert!(o.status.success(), "{dem}: {}", String::from_utf8_lossy(&o.stderr));
        let f = w.div_ceil(30);
        let said = String::from_utf8_lossy(&o.stdout);
        assert!(
            said.contains(&format!("the DEM's grid decimated by {f}")),
            "{dem}: {said}"
        );
        let info = gdalinfo(&dir.path().join("small.tif")).unwrap();
        let got = info["size"].as_array().unwrap();
        assert_eq!(
            (got[0].as_u64().unwrap(), got[1].as_u64().unwrap()),
            (w.div_ceil(f), h.div_ceil(f)),
            "{dem}: decimated by {f}"
        );
        let t = geo_transform(&info);
        assert_eq!(
            (t[0], t[3], t[2], t[4]),
            (d[0], d[3], 0.0, 0.0),
            "{dem}: the DEM's origin"
        );
        for (a, b) in [(t[1], d[1]), (t[5], d[5])] {
            assert!(
                (a - f as f64 * b).abs() <= 1e-12 * b.abs(),
                "{dem}: cells of {f} x the DEM's: {t:?} {d:?}"
            );
        }
    }
    // larger than a tile: overviews; a block of nodata stays transparent
    let (w, h) = (1300usize, 1100usize);
    let z: Vec<f64> = (0..w * h)
        .map(|k| {
            let (x, y) = ((k % w) as f64, (k / w) as f64);
            if (200..260).contains(&(k % w)) && (300..340).contains(&(k / w)) {
                -9999.0
            } else {
                300.0 + 40.0 * (x / 90.0).sin() * (y / 70.0).cos() + 0.05 * x
            }
        })
        .collect();
    let spec = drape::raster::tiff_writer::TiffSpec {
        georef: Some((500000.0, 4001100.0, 10.0, 10.0, false)),
        nodata: Some("-9999".into()),
        tile: Some(256),
        ..Default::default()
    };
    let big = dir.path().join("big_dem.tif");
    std::fs::write(&big, drape::raster::tiff_writer::encode(w, h, &z, &spec)).unwrap();
    let o = drape(dir.path(), &["render", "--dem", big.to_str().unwrap(), "-o", "big.tif"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let info = gdalinfo(&dir.path().join("big.tif")).unwrap();
    assert_eq!(info["size"], serde_json::json!([w, h]));
    assert_eq!(geo_transform(&info), [500000.0, 10.0, 0.0, 4001100.0, 0.0, -10.0]);
    let overviews = info["bands"][0]["overviews"].as_array().map_or(0, |o| o.len());
    assert_eq!(overviews, 2, "1300 x 1100 -> 650 x 550 -> 325 x 275");
    if let Some(py) = py {
        validate_cog(py, &dir.path().join("big.tif"));
    }
    let bytes = std::fs::read(dir.path().join("big.tif")).unwrap();
    let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(bytes)).unwrap();
    let rgba = match dec.read_image().unwrap() {
        tiff::decoder::DecodingResult::U8(v) => v,
        other => panic!("{other:?}"),
    };
    let alpha = |x: usize, y: usize| rgba[(y * w + x) * 4 + 3];
    for (x, y) in [(200, 300), (259, 339), (230, 320)] {
        assert_eq!(alpha(x, y), 0, "nodata cell ({x}, {y}) stays nodata");
    }
    for (x, y) in [(100, 100), (262, 320), (230, 342), (650, 550)] {
        assert_eq!(alpha(x, y), 255, "valid cell ({x}, {y}) covered");
    }
    // views that cannot be georeferenced are refused, and nothing is written
    for args in [
        vec!["render", "scenes/suzanne.toml", "-o", "x.tif"],
        vec!["render", "scenes/volcano.toml", "-o", "x.tif"],
    ] {
        let mut a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        a[1] = repo_file(&a[1]).to_string_lossy().into_owned();
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = drape(dir.path(), &a);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stderr).contains("plan views of georeferenced DEMs"));
        assert!(!dir.path().join("x.tif").exists());
    }
}

/// `drape shape` on a georeferenced DEM writes S and C as float32 COGs in the DEM's CRS
/// over the DEM's extent (the analysis grid's texels splitting it evenly), NaN as nodata,
/// readable by GDAL with the EXR's values; a mesh writes none.
#[test]
fn shape_maps_of_a_dem_are_float_cogs_over_its_extent() {
    let Some(py) = gdal_tools("the shape GeoTIFF test") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for dem in DEMS {
        let (src, dem_info, d, (w, h)) = dem_facts(dem);
        let (w, h) = (w as f64, h as f64);
        let out = dir.path().join("shape");
        let o = drape(
            dir.path(),
            &[
                "shape",
                "--dem",
                src.to_str().unwrap(),
                "--max-side",
                "300",
                "-o",
                "shape",
            ],
        );
        assert!(o.status.success(), "{dem}: {}", String::from_utf8_lossy(&o.stderr));
        for name in ["shape_index.tif", "curvedness.tif"] {
            let path = out.join(name);
            let info = gdalinfo(&path).unwrap();
            let t = geo_transform(&info);
            let got = info["size"].as_array().unwrap();
            let (gw, gh) = (got[0].as_f64().unwrap(), got[1].as_f64().unwrap());
            assert!(gw.max(gh) <= 300.0, "{dem}: {name} within --max-side");
            // the DEM's corner and extent, split into the grid's texels
            assert_eq!((t[0], t[3]), (d[0], d[3]), "{dem}: {name}: the DEM's corner");
            assert!(
                (t[1] * gw - d[1] * w).abs() <= 1e-9 * (d[1] * w).abs(),
                "{dem}: {name}: width {t:?} vs {d:?}"
            );
            assert!(
                (t[5] * gh - d[5] * h).abs() <= 1e-9 * (d[5] * h).abs(),
                "{dem}: {name}: height {t:?} vs {d:?}"
            );
            assert_eq!((t[2], t[4]), (0.0, 0.0));
            assert_eq!(
                info["coordinateSystem"]["wkt"], dem_info["coordinateSystem"]["wkt"],
                "{dem}: the CRS"
            );
            let band = &info["bands"][0];
            assert_eq!(band["type"], "Float32", "{dem}: {name}");
            assert_eq!(band["noDataValue"], "NaN", "{dem}: {name}: NaN is nodata");
            assert_eq!(info["metadata"]["IMAGE_STRUCTURE"]["LAYOUT"], "COG", "{dem}: {name}");
            if let Some(py) = py {
                validate_cog(py, &path);
            }
        }
        // the values: S within -1..1 where GDAL reads one
        let o = Command::new("gdalinfo")
            .args(["-json", "-stats"])
            .arg(out.join("shape_index.tif"))
            .output()
            .unwrap();
        let stats: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let b = &stats["bands"][0];
        let (lo, hi) = (b["minimum"].as_f64().unwrap(), b["maximum"].as_f64().unwrap());
        assert!(
            (-1.0..=1.0).contains(&lo) && (-1.0..=1.0).contains(&hi) && lo < hi,
            "{dem}: S {lo}..{hi}"
        );
        std::fs::remove_dir_all(&out).unwrap();
    }
    // a mesh has no place on the Earth: PNG and EXR only
    let sphere = repo_file("scenes/sphere.toml");
    let o = drape(
        dir.path(),
        &["shape", "--max-side", "64", "-o", "mesh", sphere.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("mesh/shape_index.exr").exists());
    assert!(!dir.path().join("mesh/shape_index.tif").exists());
}

/// The six numbers of a `gdalinfo -json` geotransform.
fn geo_transform(info: &serde_json::Value) -> Vec<f64> {
    info["geoTransform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}
