//! `--spots FILE.geojson` (issue 29, item 2) and the readability warning (item 7), as a
//! user runs them.

use std::process::Command;

use serde_json::Value;

use crate::util::{drape, repo_file, required, skip, stderr};

/// The test DEM most cases render.
const JACKSBORO: &str = "scenes/data/jacksboro.tif";

fn read(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Runs `ogrinfo` on `path` where GDAL is here: its feature count.
fn ogr_feature_count(path: &std::path::Path) -> Option<u64> {
    let o = Command::new("ogrinfo")
        .args(["-ro", "-al", "-so"])
        .arg(path)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "ogrinfo {}: {text}{}",
        path.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    text.lines()
        .find_map(|l| l.trim().strip_prefix("Feature Count: "))
        .map(|n| n.trim().parse().unwrap())
}

/// `drape render --dem DEM ARGS...` in `dir`, DEM relative to the repository.
fn render_dem(dir: &std::path::Path, dem: &str, args: &[&str]) -> std::process::Output {
    let dem = repo_file(dem);
    let mut all = vec!["render", "--dem", dem.to_str().unwrap()];
    all.extend_from_slice(args);
    drape(dir, &all)
}

#[test]
fn spots_geojson_lists_every_spot_with_its_value_on_a_geographic_dem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = render_dem(
        d,
        JACKSBORO,
        &[
            "-o",
            "j.png",
            "--spots",
            "j.geojson",
            "--size",
            "256x0",
            "--backend",
            "cpu",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("spots: "), "{}", stderr(&o));
    let fc = read(&d.join("j.geojson"));
    assert_eq!(fc["type"], "FeatureCollection");
    assert_eq!(fc["crs"]["properties"]["name"], "urn:ogc:def:crs:OGC:1.3:CRS84");
    let features = fc["features"].as_array().unwrap();
    let count = |layer: &str| features.iter().filter(|f| f["properties"]["layer"] == layer).count();
    // the default layers: slope (sigma short side / 70) and northness (/ 185)
    assert!(
        count("slope") > 200 && count("northness") > 5 * count("slope"),
        "{} {}",
        count("slope"),
        count("northness")
    );
    for f in features {
        let p = &f["properties"];
        let xy = f["geometry"]["coordinates"].as_array().unwrap();
        let (x, y) = (xy[0].as_f64().unwrap(), xy[1].as_f64().unwrap());
        // the DEM's extent (gdalinfo: -84.41375 .. -84.07792, 36.44625 .. 36.73292)
        assert!(
            (-84.41375..=-84.07792).contains(&x) && (36.44625..=36.73292).contains(&y),
            "{f}"
        );
        assert!(
            (p["lon"].as_f64().unwrap() - x).abs() < 1e-6 && (p["lat"].as_f64().unwrap() - y).abs() < 1e-6,
            "{f}"
        );
        let v = p["value"].as_f64().unwrap();
        let hgt = p["height"].as_f64().unwrap();
        assert!(p["sigma"].as_f64().unwrap() > 100.0, "{f}");
        assert!((-1.001..=1.001).contains(&hgt), "{f}");
        match p["layer"].as_str().unwrap() {
            "slope" => {
                assert_eq!(p["units"], "°");
                assert!((0.0..90.0).contains(&v) && hgt >= 0.0, "{f}");
            }
            _ => {
                assert_eq!(p["units"], "cos(aspect)");
                // a fixed -1..1 map, signed: the height is the value
                assert!((v.clamp(-1.0, 1.0) - hgt).abs() < 1e-3, "{f}");
            }
        }
    }
    match ogr_feature_count(&d.join("j.geojson")) {
        Some(n) => assert_eq!(n as usize, features.len()),
        None if required("GDAL") => panic!("ogrinfo is missing"),
        None => skip("GDAL", "ogrinfo is missing: the spot list was not read back by GDAL"),
    }
}

#[test]
fn spots_geojson_of_a_projected_dem_names_its_crs_and_gives_lon_lat() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = render_dem(
        d,
        "tests/data/webmercator.tif",
        &[
            "-o",
            "w.png",
            "--spots",
            "w.geojson",
            "--size",
            "128x0",
            "--backend",
            "cpu",
            "--modulation",
            "point",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let fc = read(&d.join("w.geojson"));
    assert_eq!(fc["crs"]["properties"]["name"], "urn:ogc:def:crs:EPSG::3857");
    let f = &fc["features"].as_array().unwrap()[0];
    let xy = f["geometry"]["coordinates"].as_array().unwrap();
    let (x, y) = (xy[0].as_f64().unwrap(), xy[1].as_f64().unwrap());
    let (lon, lat) = (
        f["properties"]["lon"].as_f64().unwrap(),
        f["properties"]["lat"].as_f64().unwrap(),
    );
    // spherical Web Mercator, by hand
    let r = 6_378_137.0f64;
    assert!((lon - (x / r).to_degrees()).abs() < 1e-6, "{f}");
    let lat_expected = (2.0 * (y / r).exp().atan() - std::f64::consts::FRAC_PI_2).to_degrees();
    assert!((lat - lat_expected).abs() < 1e-6, "{f}");
}

#[test]
fn a_spot_list_that_cannot_be_written_leaves_nothing_and_a_bad_name_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = render_dem(d, JACKSBORO, &["-o", "j.png", "--spots", "j.txt"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--spots") && stderr(&o).contains(".geojson"),
        "{}",
        stderr(&o)
    );
    // the list's folder is a file: neither the image nor the list is written
    std::fs::write(d.join("blocker"), b"x").unwrap();
    let o = render_dem(
        d,
        JACKSBORO,
        &["-o", "j.png", "--spots", "blocker/j.geojson", "--size", "128x0"],
    );
    assert_ne!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("blocker"), "{}", stderr(&o));
    let mut left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["blocker"]);
}

#[test]
fn spots_too_small_or_too_alike_to_read_are_warned_about_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dem = repo_file(JACKSBORO);
    // at 64 px the default northness spots (sigma = short side / 185) are 0.3 px
    let o = render_dem(d, JACKSBORO, &["-o", "s.png", "--size", "64x0", "--backend", "cpu"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("warning: layer \"northness\""))
        .collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("too small to read")
            && lines[0].contains("(sigma 162.1 m) are 0.35 px at 64 x 68")
            && lines[0].contains("--size 278x0"),
        "{err}"
    );
    // at 1024 px they read: no warning
    let o = render_dem(d, JACKSBORO, &["-o", "s.png", "--size", "1024x0", "--backend", "cpu"]);
    assert!(
        o.status.success() && !stderr(&o).contains("too small"),
        "{}",
        stderr(&o)
    );
    // two layers of sigmas 400 and 450 m
    let scene = format!(
        "[surface]\ndem = \"{}\"\n[[layers]]\nname = \"a\"\nsource = \"slope\"\nsigma = 400\n[[layers]]\nname = \"b\"\nsource = \"northness\"\nsigma = 450\n[output]\nsize = [256, 0]\n",
        dem.display()
    );
    std::fs::write(d.join("close.toml"), scene).unwrap();
    let o = drape(d, &["render", "close.toml", "-o", "c.png", "--backend", "cpu"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("layers \"a\" and \"b\": sigmas 400 and 450 (ratio 1.12)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn tiles_list_their_spots_beside_them() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = drape(d, &["tiles", "-o", "t", "--zoom", "9..10", "--spots", "all.geojson"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let beside = read(&d.join("t/spots.geojson"));
    let copy = read(&d.join("all.geojson"));
    assert_eq!(beside, copy);
    assert!(beside["features"].as_array().unwrap().len() > 100);
    let page = std::fs::read_to_string(d.join("t/spots.js")).unwrap();
    assert!(
        page.starts_with("window.drapeSpots = [[") && page.contains("slope: "),
        "{}",
        &page[..200.min(page.len())]
    );
}
