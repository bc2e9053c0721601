//! `drape bench --suite`: the quick suite's cheapest families run through the CLI and
//! write what they promise (results.csv with every point, a PNG and an SVG chart per
//! family, the table), and an unknown family is refused.

use std::process::Command;

/// The fields of a CSV row (double-quoted fields may hold commas).
fn fields(row: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for c in row.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[test]
fn the_suite_writes_its_table_csv_and_charts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("suite");
    let o = Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(["bench", "--suite", "--quick", "--family", "perturbation,frames", "-o"])
        .arg(&out)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("## perturbation") && stdout.contains("## frames"),
        "{stdout}"
    );
    assert!(!stdout.contains("## shape"), "only the families asked for");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    // 3 methods x 2 truncations x 5 densities, 2 methods x 2 shapes x 3 meshes
    assert_eq!(
        rows.iter().filter(|r| r.starts_with("perturbation,")).count(),
        30,
        "{csv}"
    );
    assert_eq!(rows.iter().filter(|r| r.starts_with("frames,")).count(), 12, "{csv}");
    for r in &rows {
        let f = fields(r);
        assert_eq!(f.len(), 8, "{r}");
        let y: f64 = f[3].parse().unwrap();
        assert!(y.is_finite() && y >= 0.0, "{r}");
    }
    // the analytic map's error falls as its density grows (truncation 4): the chart's point
    let analytic: Vec<f64> = rows
        .iter()
        .map(|r| fields(r))
        .filter(|f| f[1] == "Analytic, truncate 4")
        .map(|f| f[3].parse().unwrap())
        .collect();
    assert!(analytic.windows(2).all(|w| w[1] < w[0]), "{analytic:?}");
    assert!(*analytic.last().unwrap() < 1.0, "8 texels per sigma: {analytic:?}");
    for f in ["perturbation", "frames"] {
        let png = image::open(out.join(format!("{f}.png"))).unwrap();
        assert_eq!((png.width(), png.height()), (900, 560));
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("Pareto front"), "{f}.svg");
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(["bench", "--suite", "--family", "nonsense", "-o"])
        .arg(dir.path().join("bad"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && e.contains("nonsense") && e.contains("perturbation"),
        "{e}"
    );
}

#[test]
fn drape_set_to_gdaldems_model_gives_gdaldems_hillshade() {
    // gdaldem has no --version (it prints its usage and fails); that it starts is enough
    let has_gdaldem = Command::new("gdaldem").output().is_ok();
    if !has_gdaldem {
        return crate::util::skip("GDAL", "gdaldem (Debian gdal-bin) is needed for the terrain family");
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("suite");
    let o = Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(["bench", "--suite", "--quick", "--family", "terrain", "-o"])
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let y = |method: &str| -> f64 {
        csv.lines()
            .map(fields)
            .find(|f| f[0] == "terrain" && f[1] == method)
            .unwrap_or_else(|| panic!("no {method} in {csv}"))[3]
            .parse()
            .unwrap()
    };
    // drape's float shade is the exact Lambert cosine to f32 rounding; gdaldem's
    // ZevenbergenThorne is the same to its 8-bit rounding (half a level), Horn's 3x3
    // gradient is a different, smoother one
    assert!(y("drape plan kernel, Lambert (exr written)") < 0.01, "{csv}");
    assert!(y("drape plan kernel, Lambert (tif written)") < 1.5, "{csv}");
    assert!(y("gdaldem hillshade, ZevenbergenThorne") <= 0.5 + 1e-9, "{csv}");
    assert!(y("gdaldem hillshade, Horn (default)") > 1.0, "{csv}");
    assert!(
        stdout.contains("drape against gdaldem ZevenbergenThorne") && stdout.contains("within 1 level 100.00 %"),
        "{stdout}"
    );
    assert!(out.join("terrain.png").exists() && out.join("terrain.svg").exists());
}
