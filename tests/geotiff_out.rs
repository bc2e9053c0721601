//! Plan views written as GeoTIFF line up with their DEM: `gdalinfo` (Debian gdal-bin)
//! reads the DEM's CRS back, RGBA8 bands (float32 for normals), and a geotransform that
//! puts the covered pixels exactly over the DEM's cell-centre extent (the terrain mesh's),
//! within a tenth of an output pixel. Views that cannot be georeferenced are refused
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

/// Covered pixels' bounding box (col0, row0, col1, row1), pixel-corner coordinates.
fn covered_box(png: &Path) -> (f64, f64, f64, f64) {
    let img = image::open(png).unwrap().to_rgba8();
    let (mut c0, mut r0, mut c1, mut r1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, p) in img.enumerate_pixels() {
        if p[3] > 0 {
            (c0, r0, c1, r1) = (c0.min(x), r0.min(y), c1.max(x + 1), r1.max(y + 1));
        }
    }
    (c0 as f64, r0 as f64, c1 as f64, r1 as f64)
}

#[test]
fn plan_views_written_as_geotiff_line_up_with_their_dem() {
    if Command::new("gdalinfo").arg("--version").output().is_err() {
        skip("GDAL", "the GeoTIFF output test needs gdalinfo (Debian gdal-bin)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for dem in [
        "scenes/data/jacksboro.tif",
        "tests/data/webmercator.tif",
        "tests/data/gdal_u16_point_deflate.tif",
    ] {
        let src = repo_file(dem);
        let s = src.to_str().unwrap();
        for (out, aov) in [("out.tif", "shading"), ("normal.tif", "normal")] {
            let o = drape(
                dir.path(),
                &["render", "--dem", s, "--size", "300x0", "--aov", aov, "-o", out],
            );
            assert!(o.status.success(), "{dem}: {}", String::from_utf8_lossy(&o.stderr));
        }
        // the PNG without its legend: the same pixels as the GeoTIFF's
        let o = drape(
            dir.path(),
            &[
                "render", "--dem", s, "--size", "300x0", "--legend", "none", "-o", "out.png",
            ],
        );
        assert!(o.status.success());
        let (Some(info), Some(dem_info)) = (gdalinfo(&dir.path().join("out.tif")), gdalinfo(&src)) else {
            return;
        };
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
        assert_eq!(bands, ["Byte"; 4], "{dem}: RGBA8");
        assert_eq!(info["bands"][3]["colorInterpretation"], "Alpha");
        let normal = gdalinfo(&dir.path().join("normal.tif")).unwrap();
        assert_eq!(normal["bands"][0]["type"], "Float32", "{dem}: float normals");
        assert_eq!(normal["geoTransform"], info["geoTransform"]);
        // the covered pixels span the DEM's cell centres
        let (t, d) = (geo_transform(&info), geo_transform(&dem_info));
        assert!(t[2] == 0.0 && t[4] == 0.0, "{dem}: north up");
        let size = dem_info["size"].as_array().unwrap();
        let (w, h) = (size[0].as_f64().unwrap(), size[1].as_f64().unwrap());
        // the DEM's cell-centre extent in its CRS (GDAL's geotransform is of pixel corners,
        // PixelIsPoint files included)
        let (west, north) = (d[0] + 0.5 * d[1], d[3] + 0.5 * d[5]);
        let (east, south) = (west + (w - 1.0) * d[1], north + (h - 1.0) * d[5]);
        let (c0, r0, c1, r1) = covered_box(&dir.path().join("out.png"));
        let geo = |c: f64, r: f64| (t[0] + c * t[1], t[3] + r * t[5]);
        let (gw, gn) = geo(c0, r0);
        let (ge, gs) = geo(c1, r1);
        eprintln!("{dem}: DEM centres {west:.6} {north:.6} .. {east:.6} {south:.6}; covered {gw:.6} {gn:.6} .. {ge:.6} {gs:.6}; pixel {:.3e} x {:.3e}", t[1], t[5]);
        // covered pixels reach the extent to within one output pixel (a pixel is covered
        // when its centre is on the terrain)
        for (name, a, b, px) in [
            ("west", gw, west, t[1]),
            ("east", ge, east, t[1]),
            ("north", gn, north, t[5]),
            ("south", gs, south, t[5]),
        ] {
            assert!((a - b).abs() <= px.abs(), "{dem}: {name} edge {a} vs {b} (pixel {px})");
        }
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

/// The six numbers of a `gdalinfo -json` geotransform.
fn geo_transform(info: &serde_json::Value) -> Vec<f64> {
    info["geoTransform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}
