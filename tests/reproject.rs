//! Data rasters in another CRS than the DEM, reprojected onto it (design §17), checked
//! against gdalwarp (Debian gdal-bin) on a geographic raster over a UTM DEM and a UTM
//! raster over a geographic DEM: positions within a tenth of a cell, values within the
//! resampling tolerance, classes by nearest neighbour, nodata kept. Without gdalwarp the
//! comparison says SKIPPED; `DRAPE_REQUIRE_GDAL=1` (CI) makes that a failure. The bad-input
//! cases need no GDAL.

use std::path::{Path, PathBuf};
use std::process::Command;

use drape::data::Field;
use drape::pipeline::{layer_field, prepare};
use drape::raster::{read_raster, ReadOptions};
use drape::scene::LoadedScene;
use drape::settings::Flags;
use glam::Vec2;

use crate::util::skip;

pub const WGS84_WKT: &str = r#"GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4326"]]"#;
const NODATA: f64 = -9999.0;

/// Writes an ESRI ASCII grid (cell-corner origin, square cells, row 0 north), with a
/// `.prj` of `wkt` beside it when given.
pub fn write_asc(
    path: &Path,
    (w, h): (usize, usize),
    west: f64,
    south: f64,
    cell: f64,
    f: impl Fn(usize, usize) -> f64,
    wkt: Option<&str>,
) {
    let mut s =
        format!("ncols {w}\nnrows {h}\nxllcorner {west}\nyllcorner {south}\ncellsize {cell}\nNODATA_value {NODATA}\n");
    for j in 0..h {
        let row: Vec<String> = (0..w).map(|i| format!("{}", f(i, j))).collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
    if let Some(wkt) = wkt {
        std::fs::write(path.with_extension("prj"), wkt).unwrap();
    }
}

fn gdal(tool: &str, args: &[&str]) {
    let o = Command::new(tool).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "{tool} {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A scene over `dem` with one raster layer per `(name, path, extra)`.
fn scene(dir: &Path, dem: &Path, layers: &[(&str, &Path, &str)]) -> LoadedScene {
    let mut s = format!("[surface]\ndem = {:?}\n", dem.display().to_string());
    for (k, (name, path, extra)) in layers.iter().enumerate() {
        s.push_str(&format!(
            "[[layers]]\nname = {name:?}\nsource = \"raster\"\npath = {:?}\nsigma = {}\n{extra}\n",
            path.display().to_string(),
            50.0 + k as f64
        ));
    }
    let p = dir.join("scene.toml");
    std::fs::write(&p, s).unwrap();
    LoadedScene::load(&p).unwrap()
}

/// drape's value of layer `k` at the centre of every DEM cell (`w x h`).
fn drape_on_dem(scene: &LoadedScene, k: usize, w: usize, h: usize) -> (Vec<f32>, Vec<String>) {
    let p = prepare(scene, &Flags::default()).unwrap();
    let (field, warnings) = layer_field(&p.settings, &p.surface, k).unwrap();
    assert!(matches!(field, Field::Raster { .. }));
    let mut v = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let uv = Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
            v.push(field.sample(&p.surface, uv));
        }
    }
    (v, warnings)
}

/// gdalwarp of `src` onto the DEM's grid, read back.
fn warped(dir: &Path, src: &Path, grid: &DemGrid, method: &str, name: &str) -> Vec<f32> {
    let out = dir.join(format!("{name}.tif"));
    let (w, s, e, n) = grid.bounds;
    gdal(
        "gdalwarp",
        &[
            "-q",
            "-overwrite",
            "-t_srs",
            grid.epsg,
            "-te",
            &w.to_string(),
            &s.to_string(),
            &e.to_string(),
            &n.to_string(),
            "-ts",
            &grid.w.to_string(),
            &grid.h.to_string(),
            "-r",
            method,
            // the exact transform at every pixel (the default approximates within 0.125 px)
            "-et",
            "0",
            "-srcnodata",
            &NODATA.to_string(),
            "-dstnodata",
            &NODATA.to_string(),
            "-ot",
            "Float32",
            src.to_str().unwrap(),
            out.to_str().unwrap(),
        ],
    );
    read_raster(&out, &ReadOptions::default()).unwrap().values
}

struct DemGrid {
    w: usize,
    h: usize,
    bounds: (f64, f64, f64, f64),
    epsg: &'static str,
}

/// Source raster fields: x and y positions in source cells (linear, so bilinear reads
/// back the exact position sampled), a smooth field with a nodata hole, and classes.
fn pos_x(i: usize, _: usize) -> f64 {
    i as f64 + 0.5
}
fn pos_y(_: usize, j: usize) -> f64 {
    j as f64 + 0.5
}
fn smooth(i: usize, j: usize) -> f64 {
    if (40..48).contains(&i) && (20..28).contains(&j) {
        return NODATA;
    }
    let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
    10.0 * (x / 9.0).sin() * (y / 7.0).cos() + 0.05 * x
}
/// Largest gradient of `smooth`, per source cell.
const SMOOTH_SLOPE: f64 = 10.0 / 7.0 + 10.0 / 9.0 + 0.05;
fn class(i: usize, j: usize) -> f64 {
    (10 * (1 + (i / 13) % 3) + (j / 11) % 2) as f64
}
const CLASSES: &str = "[layers.classes]\n10 = -1.0\n11 = -0.5\n20 = 0.0\n21 = 0.25\n30 = 0.5\n31 = { value = 1.0, label = \"thirty-one\" }\n";
fn class_value(code: f32) -> f32 {
    match code as i32 {
        10 => -1.0,
        11 => -0.5,
        20 => 0.0,
        21 => 0.25,
        30 => 0.5,
        31 => 1.0,
        c => panic!("class {c}"),
    }
}

/// Compares drape and gdalwarp on one DEM grid for the four source fields in `srcs`.
fn compare(dir: &Path, dem: &Path, grid: &DemGrid, srcs: [&Path; 4], label: &str) {
    let sc = scene(
        dir,
        dem,
        &[
            ("x", srcs[0], ""),
            ("y", srcs[1], ""),
            ("smooth", srcs[2], ""),
            ("classes", srcs[3], CLASSES),
            ("x exact", srcs[0], "warp = \"exact\""),
        ],
    );
    let n = grid.w * grid.h;
    let (dx, warn) = drape_on_dem(&sc, 0, grid.w, grid.h);
    assert!(warn.is_empty(), "{warn:?}");
    let (dy, _) = drape_on_dem(&sc, 1, grid.w, grid.h);
    let (ds, _) = drape_on_dem(&sc, 2, grid.w, grid.h);
    let (dc, _) = drape_on_dem(&sc, 3, grid.w, grid.h);
    let (dx_exact, _) = drape_on_dem(&sc, 4, grid.w, grid.h);
    let gx = warped(dir, srcs[0], grid, "bilinear", "gx");
    let gy = warped(dir, srcs[1], grid, "bilinear", "gy");
    let gs = warped(dir, srcs[2], grid, "bilinear", "gs");
    let gc = warped(dir, srcs[3], grid, "near", "gc");
    // positions, in source cells
    let (mut worst, mut worst_lattice, mut compared) = (0.0f64, 0.0f64, 0usize);
    for k in 0..n {
        assert!(
            dx[k].is_finite() && gx[k].is_finite(),
            "{label}: the source covers the DEM (cell {k})"
        );
        let d = ((dx[k] - gx[k]) as f64).hypot((dy[k] - gy[k]) as f64);
        worst = worst.max(d);
        worst_lattice = worst_lattice.max((dx[k] - dx_exact[k]).abs() as f64);
        compared += 1;
    }
    eprintln!("{label}: {compared} cells, position vs gdalwarp at most {worst:.4} source cells, lattice vs exact {worst_lattice:.2e}");
    assert!(worst <= 0.1, "{label}: positions {worst} cells from gdalwarp's");
    assert!(
        worst_lattice <= 0.011,
        "{label}: the lattice is {worst_lattice} cells from the exact transform"
    );
    // values: bilinear at positions `worst` apart differ by at most the slope times that
    let tol = SMOOTH_SLOPE * worst + 1e-3;
    let (mut worst_v, mut both, mut only_one) = (0.0f64, 0usize, Vec::new());
    for k in 0..n {
        match (ds[k].is_finite(), gs[k].is_finite()) {
            (true, true) => {
                both += 1;
                worst_v = worst_v.max((ds[k] - gs[k]).abs() as f64);
            }
            (false, false) => {}
            _ => only_one.push(k),
        }
    }
    let drape_only = only_one.iter().filter(|&&k| ds[k].is_finite()).count();
    eprintln!(
        "{label}: values within {worst_v:.4} (tolerance {tol:.4}) on {both} cells; nodata disagrees on {} cells ({drape_only} where only drape has data)",
        only_one.len()
    );
    assert!(
        worst_v <= tol,
        "{label}: value {worst_v} from gdalwarp's (tolerance {tol})"
    );
    assert!(both > n / 2);
    let hole = ds.iter().filter(|v| v.is_nan()).count();
    assert!(hole > 0, "{label}: the nodata hole must stay no data");
    // where one has data and the other not, the point is at the hole's rim (within one
    // source cell of a missing cell)
    for &k in &only_one {
        let (x, y) = (dx[k] as f64, dy[k] as f64);
        assert!(
            (39.0..49.0).contains(&x) && (19.0..29.0).contains(&y),
            "{label}: nodata differs at source ({x:.2}, {y:.2}), away from the hole"
        );
    }
    // classes: nearest cell, mapped by the table
    let agree = (0..n).filter(|&k| dc[k] == class_value(gc[k])).count();
    eprintln!("{label}: classes agree on {agree} of {n} cells");
    assert!(
        agree as f64 >= 0.995 * n as f64,
        "{label}: classes agree on only {agree} of {n}"
    );
    for k in (0..n).filter(|&k| dc[k] != class_value(gc[k])) {
        // a disagreement is where the sampled point is within the position error of a
        // class boundary (every 13 columns, 11 rows)
        let (x, y) = (dx[k] as f64, dy[k] as f64);
        let near = |p: f64, period: f64| {
            let r = p.rem_euclid(period);
            r.min(period - r) <= 2.0 * worst + 1e-3
        };
        assert!(
            near(x, 13.0) || near(y, 11.0),
            "{label}: class differs at source ({x:.3}, {y:.3})"
        );
    }
}

#[test]
fn reprojection_matches_gdalwarp() {
    if Command::new("gdalwarp").arg("--version").output().is_err() {
        skip(
            "GDAL",
            "the reprojection test needs gdalwarp and gdal_translate (Debian gdal-bin)",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let path = |n: &str| -> PathBuf { d.join(n) };

    // A: a UTM 33N DEM (GeoTIFF keys) under geographic rasters (.asc + .prj WKT)
    let (w, h, cell, west, north) = (160usize, 120usize, 30.0, 480_000.0, 4_990_000.0);
    write_asc(
        &path("dem_utm.asc"),
        (w, h),
        west,
        north - h as f64 * cell,
        cell,
        |i, j| 500.0 + i as f64 - 0.5 * j as f64,
        None,
    );
    gdal(
        "gdal_translate",
        &[
            "-q",
            "-a_srs",
            "EPSG:32633",
            path("dem_utm.asc").to_str().unwrap(),
            path("dem_utm.tif").to_str().unwrap(),
        ],
    );
    let geo = |n: &str, f: fn(usize, usize) -> f64| {
        // 0.001 degree cells (79 x 111 m) covering the DEM with a margin
        write_asc(&path(n), (150, 80), 14.70, 45.00, 0.001, f, Some(WGS84_WKT));
        path(n)
    };
    let srcs = [
        geo("gx.asc", pos_x),
        geo("gy.asc", pos_y),
        geo("gs.asc", smooth),
        geo("gc.asc", class),
    ];
    let grid = DemGrid {
        w,
        h,
        bounds: (west, north - h as f64 * cell, west + w as f64 * cell, north),
        epsg: "EPSG:32633",
    };
    compare(
        d,
        &path("dem_utm.tif"),
        &grid,
        [&srcs[0], &srcs[1], &srcs[2], &srcs[3]],
        "geographic over UTM",
    );

    // B: a geographic DEM (.asc + .prj) under UTM rasters (GeoTIFF keys, 100 m cells)
    let (w, h, cell, west, south) = (150usize, 100usize, 0.0005, 14.74, 45.02);
    write_asc(
        &path("dem_geo.asc"),
        (w, h),
        west,
        south,
        cell,
        |i, j| 300.0 + (i + j) as f64,
        Some(WGS84_WKT),
    );
    let utm = |n: &str, f: fn(usize, usize) -> f64| {
        let asc = path(&format!("{n}.asc"));
        write_asc(&asc, (110, 90), 476_000.0, 4_984_000.0, 100.0, f, None);
        let tif = path(&format!("{n}.tif"));
        gdal(
            "gdal_translate",
            &[
                "-q",
                "-a_srs",
                "EPSG:32633",
                asc.to_str().unwrap(),
                tif.to_str().unwrap(),
            ],
        );
        tif
    };
    let srcs = [utm("ux", pos_x), utm("uy", pos_y), utm("us", smooth), utm("uc", class)];
    let grid = DemGrid {
        w,
        h,
        bounds: (west, south, west + w as f64 * cell, south + h as f64 * cell),
        epsg: "EPSG:4326",
    };
    compare(
        d,
        &path("dem_geo.asc"),
        &grid,
        [&srcs[0], &srcs[1], &srcs[2], &srcs[3]],
        "UTM over geographic",
    );
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_drape")).args(args).output().unwrap()
}

/// A UTM DEM (.asc + .prj) and a scene with one raster layer `layer` (TOML lines).
fn bad_case(d: &Path, layer: &str) -> (PathBuf, PathBuf) {
    let utm_wkt = r#"PROJCS["WGS 84 / UTM zone 33N",GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563]]],PROJECTION["Transverse_Mercator"],PARAMETER["central_meridian",15],PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],UNIT["metre",1],AUTHORITY["EPSG","32633"]]"#;
    write_asc(
        &d.join("dem.asc"),
        (40, 30),
        480_000.0,
        4_989_100.0,
        30.0,
        |i, _| i as f64,
        Some(utm_wkt),
    );
    let s = format!("[surface]\ndem = \"dem.asc\"\n[[layers]]\nsource = \"raster\"\nsigma = 60\n{layer}\n");
    let scene = d.join("scene.toml");
    std::fs::write(&scene, s).unwrap();
    (scene, d.join("out.png"))
}

#[test]
fn bad_rasters_and_crs_say_which_file_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let go = |layer: &str| {
        let (scene, out) = bad_case(d, layer);
        let o = run(&[
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--size",
            "64x0",
        ]);
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
            out.exists(),
        )
    };
    // a raster with no CRS in the DEM's units: assumed to be the DEM's, with a warning
    write_asc(
        &d.join("nocrs.asc"),
        (10, 10),
        480_000.0,
        4_989_100.0,
        120.0,
        |i, _| i as f64,
        None,
    );
    let (code, err, wrote) = go("path = \"nocrs.asc\"");
    assert_eq!(code, Some(0), "{err}");
    assert!(wrote);
    assert!(
        err.contains("nocrs.asc names no CRS: assumed to be") && err.contains("EPSG:32633"),
        "{err}"
    );
    let _ = std::fs::remove_file(d.join("out.png"));
    // ... in degrees over a projected DEM: it cannot be placed
    write_asc(
        &d.join("nocrs_deg.asc"),
        (10, 10),
        14.7,
        45.0,
        0.01,
        |i, _| i as f64,
        None,
    );
    let (code, err, wrote) = go("path = \"nocrs_deg.asc\"");
    assert_eq!(code, Some(1), "{err}");
    assert!(!wrote);
    assert!(
        err.contains("nocrs_deg.asc") && err.contains("names no CRS") && err.contains("layers[0].crs"),
        "{err}"
    );
    // a CRS the crate cannot handle: named at the scene key
    let (code, err, _) = go("path = \"nocrs.asc\"\ncrs = \"+proj=igh +ellps=WGS84\"");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("scene.toml") && err.contains("crs") && err.contains("igh"),
        "{err}"
    );
    let (code, err, _) = go("path = \"nocrs.asc\"\ncrs = \"EPSG:1\"");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("EPSG:1 is not in the bundled EPSG definitions"), "{err}");
    // a .prj the converter cannot read: named
    write_asc(
        &d.join("badprj.asc"),
        (10, 10),
        14.7,
        45.0,
        0.01,
        |i, _| i as f64,
        Some("PROJCS[\"mystery\",UNKNOWN[1]]"),
    );
    let (code, err, _) = go("path = \"badprj.asc\"");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("badprj.prj"), "{err}");
    // a raster far from the DEM
    write_asc(
        &d.join("far.asc"),
        (10, 10),
        100.0,
        -30.0,
        0.01,
        |i, _| i as f64,
        Some(WGS84_WKT),
    );
    let (code, err, wrote) = go("path = \"far.asc\"");
    assert_eq!(code, Some(1), "{err}");
    assert!(!wrote);
    assert!(err.contains("far.asc") && err.contains("does not overlap"), "{err}");
    // a class table missing classes
    write_asc(
        &d.join("cls.asc"),
        (10, 10),
        14.7,
        45.0,
        0.01,
        |i, _| (i % 3) as f64,
        Some(WGS84_WKT),
    );
    let (code, err, _) = go("path = \"cls.asc\"\n[layers.classes]\n0 = 1.0\n");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("cls.asc")
            && err.contains("class 1 (")
            && err.contains("2 (")
            && err.contains("layers[0].classes"),
        "{err}"
    );
    // a class raster that is not categorical
    write_asc(
        &d.join("frac.asc"),
        (10, 10),
        14.7,
        45.0,
        0.01,
        |i, _| i as f64 + 0.5,
        Some(WGS84_WKT),
    );
    let (code, err, _) = go("path = \"frac.asc\"\n[layers.classes]\n0 = 1.0\n");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("frac.asc") && err.contains("not a whole class code"),
        "{err}"
    );
    // class codes and values are checked where they enter
    let (code, err, _) = go("path = \"cls.asc\"\n[layers.classes]\nforest = 1.0\n");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("scene.toml") && err.contains("not a whole number"),
        "{err}"
    );
    let (code, err, _) = go("path = \"cls.asc\"\n[layers.classes]\n0 = nan\n1 = 0\n2 = 0\n");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("finite"), "{err}");
    let (code, err, _) = go("path = \"cls.asc\"\nresample = \"bilinear\"\n[layers.classes]\n0 = 1\n1 = 0\n2 = 0\n");
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("nearest"), "{err}");
    // and a good class table renders
    let (code, err, wrote) =
        go("path = \"cls.asc\"\n[layers.classes]\n0 = 1\n1 = 0\n2 = { value = -1, label = \"low\" }\n");
    assert_eq!(code, Some(0), "{err}");
    assert!(wrote);
}
