//! Legibility: can a reader get each spot's value back from the image? (issue 29, item 3;
//! docs/design.md §4.3.)
//!
//! For a DEM-derived layer (slope) and a raster layer (a roughness raster as `gdaldem
//! roughness` makes it: the 3x3 window's largest minus smallest elevation), on
//! stair-stepped terrain as SRTM is (the Jacksboro DEM from `../shared/data`, by way of
//! `scenes/data/jacksboro.tif`, taken at every second cell, resampled back bilinearly
//! and rounded to whole metres) and on a smooth DEM (the same DEM smoothed): render the
//! normal AOV with and without the layer, at the default quality, and take the
//! difference of the two surfaces' slopes per pixel. Fit one bump template per listed
//! spot (`spot_list::spots_on`, what `--spots` writes) to it: the spot's own
//! perturbation, grad h / sqrt(1 + |grad h|²) with h = relief sigma G, which a spot of
//! modulation f turns into f times that; jointly, by Gauss-Seidel sweeps. Then the rank
//! correlation between each spot's fitted amplitude and its listed value, and the share
//! of the slope difference the fitted templates explain. The default (`spot`) must reach
//! 0.95 and 75 %; `point` (the seed's texel-by-texel product) is reported beside it.

use std::fmt::Write as _;
use std::path::Path;

use drape::model::Modulation;
use drape::pipeline::{prepare, Prepared};
use drape::render::Backend;
use drape::scene::LoadedScene;
use drape::settings::Flags;
use glam::{DVec2, Vec2, Vec3};

use crate::util::{render, repo_file};

/// A DEM grid: width, height, cell values (row 0 north).
struct Dem {
    width: usize,
    height: usize,
    z: Vec<f32>,
}

impl Dem {
    fn at(&self, i: isize, j: isize) -> f32 {
        let i = i.clamp(0, self.width as isize - 1) as usize;
        let j = j.clamp(0, self.height as isize - 1) as usize;
        self.z[j * self.width + i]
    }
}

/// The Jacksboro DEM as drape reads it.
fn jacksboro() -> Dem {
    let r = drape::raster::read_raster(
        &repo_file("scenes/data/jacksboro.tif"),
        &drape::raster::ReadOptions::default(),
    )
    .unwrap();
    Dem {
        width: r.width,
        height: r.height,
        z: r.values,
    }
}

/// SRTM-like stair steps: every second cell, resampled back bilinearly, whole metres.
fn stair_stepped(d: &Dem) -> Dem {
    let (cw, ch) = (d.width.div_ceil(2), d.height.div_ceil(2));
    let coarse = |i: usize, j: usize| d.at((2 * i.min(cw - 1)) as isize, (2 * j.min(ch - 1)) as isize);
    let mut z = Vec::with_capacity(d.width * d.height);
    for j in 0..d.height {
        for i in 0..d.width {
            let (x, y) = (i as f32 / 2.0, j as f32 / 2.0);
            let (i0, j0) = (x.floor() as usize, y.floor() as usize);
            let (fx, fy) = (x - i0 as f32, y - j0 as f32);
            let v = coarse(i0, j0) * (1.0 - fx) * (1.0 - fy)
                + coarse(i0 + 1, j0) * fx * (1.0 - fy)
                + coarse(i0, j0 + 1) * (1.0 - fx) * fy
                + coarse(i0 + 1, j0 + 1) * fx * fy;
            z.push(v.round());
        }
    }
    Dem {
        width: d.width,
        height: d.height,
        z,
    }
}

/// A smooth DEM: a binomial blur of radius 3 cells, twice.
fn smooth(d: &Dem) -> Dem {
    let w = [1.0f32, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0];
    let mut cur = Dem {
        width: d.width,
        height: d.height,
        z: d.z.clone(),
    };
    for _ in 0..2 {
        for axis in 0..2 {
            let mut z = vec![0.0; cur.z.len()];
            for j in 0..cur.height {
                for i in 0..cur.width {
                    let mut s = 0.0;
                    for (k, wk) in w.iter().enumerate() {
                        let o = k as isize - 3;
                        let (ii, jj) = if axis == 0 {
                            (i as isize + o, j as isize)
                        } else {
                            (i as isize, j as isize + o)
                        };
                        s += wk * cur.at(ii, jj);
                    }
                    z[j * cur.width + i] = s / 64.0;
                }
            }
            cur.z = z;
        }
    }
    cur
}

/// `gdaldem roughness`: the 3x3 window's largest minus smallest value.
fn roughness(d: &Dem) -> Dem {
    let mut z = Vec::with_capacity(d.z.len());
    for j in 0..d.height as isize {
        for i in 0..d.width as isize {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for dj in -1..=1 {
                for di in -1..=1 {
                    let v = d.at(i + di, j + dj);
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            z.push(hi - lo);
        }
    }
    Dem {
        width: d.width,
        height: d.height,
        z,
    }
}

/// Cell size of the test DEMs, metres (3 arc-seconds, as SRTM).
const CELL: f64 = 90.0;

/// Writes `d` as an ESRI ASCII grid of [`CELL`]-metre cells.
fn write_asc(path: &Path, d: &Dem) {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcorner 500000\nyllcorner 4000000\ncellsize {CELL}\nNODATA_value -9999\n",
        d.width, d.height
    );
    for row in d.z.chunks(d.width) {
        for v in row {
            write!(s, "{v} ").unwrap();
        }
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// The slope of the surface whose unit normal is `n` (+Y up): (dh/dx, dh/dz).
fn slope(n: Vec3) -> Option<DVec2> {
    (n.y > 0.05).then(|| DVec2::new(-(n.x / n.y) as f64, -(n.z / n.y) as f64))
}

/// Ranks (1-based, ties averaged).
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        for &k in &idx[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation.
fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

/// What the decoder reads from one render.
#[derive(Debug)]
struct Decoded {
    spots: usize,
    rank_correlation: f64,
    explained: f64,
}

/// The prepared scene of `dem` with one layer (`layer` TOML lines), or bare.
fn prepared(dir: &Path, dem: &str, layer: &str, bare: bool) -> Prepared {
    let text = format!(
        "[surface]\ndem = \"{dem}\"\n\n[[layers]]\n{layer}\n\n[camera]\nprojection = \"orthographic\"\nazimuth = 180\nelevation = 90\n\n[output]\nsize = [640, 0]\naov = \"normal\"\n\n[legend]\nplace = \"none\"\n"
    );
    let path = dir.join("decode.toml");
    std::fs::write(&path, &text).unwrap();
    let scene = LoadedScene::load(&path).unwrap();
    let flags = Flags {
        no_layers: bare,
        ..Flags::default()
    };
    prepare(&scene, &flags).unwrap_or_else(|e| panic!("{text}: {e}"))
}

/// Decodes one layer's spots from the renders with and without it.
fn decode(with: &Prepared, bare: &Prepared) -> Decoded {
    let (a, b) = (render(with, Backend::Cpu), render(bare, Backend::Cpu));
    let cam = &with.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    // the slope difference per pixel, where both cover the terrain
    let d: Vec<Option<DVec2>> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| {
            if p.w < 1.0 || q.w < 1.0 {
                return None;
            }
            Some(slope(p.truncate().normalize())? - slope(q.truncate().normalize())?)
        })
        .collect();
    let key = &with.keys[0];
    let listed = drape::spot_list::spots_on(&with.keys, &with.surface);
    let surface = &with.surface;
    let half = surface.uv_extent.as_dvec2() * 0.5;
    let anchor = surface.spot_frame.anchor;
    // the world (x, z) of a spot centre, and of a pixel centre
    let world = |c: DVec2| c - anchor - half;
    let pixel_world = |i: usize, j: usize| {
        let r = cam.ray(Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
        DVec2::new(r.origin.x as f64, r.origin.z as f64)
    };
    let sigma = key.spots.sigma;
    let relief = key.spots.relief * sigma;
    // one spot's own perturbation at world offset o from its centre
    let template = |o: DVec2| {
        let g = (-o.length_squared() / (2.0 * sigma * sigma)).exp();
        let grad = -o / (sigma * sigma) * g * relief;
        grad / (1.0 + grad.length_squared()).sqrt()
    };
    // each spot's pixels within 3 sigma, with its template there
    let reach = 3.0 * sigma;
    let centre_px = |c: DVec2| cam.to_pixel(Vec3::new(c.x as f32, 0.0, c.y as f32)).unwrap();
    let px_per_m = (centre_px(DVec2::new(1000.0, 0.0)).x - centre_px(DVec2::ZERO).x).abs() as f64 / 1000.0;
    let r_px = (reach * px_per_m).ceil() as isize;
    let support: Vec<Vec<(usize, DVec2)>> = listed
        .iter()
        .map(|s| {
            let c = world(s.world);
            let p = centre_px(c);
            let mut out = Vec::new();
            for j in (p.y as isize - r_px)..=(p.y as isize + r_px) {
                for i in (p.x as isize - r_px)..=(p.x as isize + r_px) {
                    if i < 0 || j < 0 || i >= w as isize || j >= h as isize {
                        continue;
                    }
                    let (i, j) = (i as usize, j as usize);
                    let o = pixel_world(i, j) - c;
                    if o.length() <= reach && d[j * w + i].is_some() {
                        out.push((j * w + i, template(o)));
                    }
                }
            }
            out
        })
        .collect();
    // joint least squares by Gauss-Seidel: residual r = d - sum a_m T_m
    let mut resid: Vec<DVec2> = d.iter().map(|v| v.unwrap_or(DVec2::ZERO)).collect();
    let mut amp = vec![0.0f64; listed.len()];
    for _ in 0..6 {
        for (m, sup) in support.iter().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for (k, t) in sup {
                num += (resid[*k] + amp[m] * *t).dot(*t);
                den += t.dot(*t);
            }
            if den <= 0.0 {
                continue;
            }
            let new = num / den;
            for (k, t) in sup {
                resid[*k] -= (new - amp[m]) * *t;
            }
            amp[m] = new;
        }
    }
    let (mut total, mut left) = (0.0, 0.0);
    for (v, r) in d.iter().zip(&resid) {
        if let Some(v) = v {
            total += v.length_squared();
            left += r.length_squared();
        }
    }
    let fitted: Vec<(f64, f64)> = listed
        .iter()
        .zip(&amp)
        .zip(&support)
        .filter(|(_, s)| s.len() > 8)
        .map(|((s, a), _)| (*a, s.value))
        .collect();
    let (a, v): (Vec<f64>, Vec<f64>) = fitted.into_iter().unzip();
    let sign = if key.gain < 0.0 { -1.0 } else { 1.0 };
    let a: Vec<f64> = a.iter().map(|x| x * sign).collect();
    if std::env::var_os("DRAPE_DECODE_DEBUG").is_some() {
        eprintln!("{:?} values {:?} amplitudes {:?}", key.name, &v[..5], &a[..5]);
    }
    Decoded {
        spots: a.len(),
        rank_correlation: spearman(&a, &v),
        explained: 1.0 - left / total,
    }
}

#[test]
fn every_spot_decodes_to_its_listed_value_on_stair_stepped_and_smooth_terrain() {
    let dir = tempfile::tempdir().unwrap();
    let base = jacksboro();
    let dems = [("stair-stepped", stair_stepped(&base)), ("smooth", smooth(&base))];
    let mut report = String::new();
    let mut failures = Vec::new();
    for (name, dem) in &dems {
        let file = format!("{}.asc", name.replace('-', "_"));
        write_asc(&dir.path().join(&file), dem);
        let rough = format!("rough_{file}");
        write_asc(&dir.path().join(&rough), &roughness(dem));
        // spots of about 9 px sigma at 640 px
        let sigma = 1.4 * CELL * dem.width as f64 / 100.0;
        for (layer, lines) in [
            (
                "slope",
                format!("name = \"slope\"\nsource = \"slope\"\nsigma = {sigma}"),
            ),
            (
                "roughness",
                format!(
                    "name = \"roughness\"\nsource = \"raster\"\npath = \"{rough}\"\nunits = \"m\"\nsigma = {sigma}"
                ),
            ),
        ] {
            for modulation in [Modulation::Spot, Modulation::Point] {
                let m = match modulation {
                    Modulation::Spot => "spot",
                    Modulation::Point => "point",
                };
                let lines = format!("{lines}\nmodulation = \"{m}\"");
                let with = prepared(dir.path(), &file, &lines, false);
                let bare = prepared(dir.path(), &file, &lines, true);
                let got = decode(&with, &bare);
                writeln!(
                    report,
                    "{name:>13} {layer:>9} {m:>5}: {} spots, rank correlation {:.3}, explained {:.1} %",
                    got.spots,
                    got.rank_correlation,
                    100.0 * got.explained
                )
                .unwrap();
                if modulation == Modulation::Spot && !(got.rank_correlation >= 0.95 && got.explained >= 0.75) {
                    failures.push(format!("{name} {layer}: {got:?}"));
                }
            }
        }
    }
    eprintln!("decode:\n{report}");
    assert!(
        failures.is_empty(),
        "spots that do not decode:\n{failures:#?}\n{report}"
    );
}

/// CIE L* of linear RGB `c` (drape's own, `display::lstar`).
fn lstar(c: Vec3) -> f64 {
    drape::display::lstar(f64::from(drape::display::luminance(c)))
}

/// Mean and standard deviation of `v`.
fn mean_std(v: &[f64]) -> (f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (
        m,
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt(),
    )
}

/// The spots' L* signal over the bare map's L* spread: std(L*_spots - L*_bare) /
/// std(L*_bare), from shaded renders of `scene` (TOML, with its layers) and the same
/// without them, as the 8-bit image shows them (through the relief contrast curve).
fn lightness_signal(dir: &Path, scene: &str) -> f64 {
    let path = dir.join("look.toml");
    std::fs::write(&path, scene).unwrap();
    let loaded = LoadedScene::load(&path).unwrap();
    let with = prepare(&loaded, &Flags::default()).unwrap();
    let bare = prepare(
        &loaded,
        &Flags {
            no_layers: true,
            ..Flags::default()
        },
    )
    .unwrap();
    let (mut a, mut b) = (render(&with, Backend::Cpu), render(&bare, Backend::Cpu));
    for (image, p) in [(&mut a, &with), (&mut b, &bare)] {
        if let Some(t) = &p.tone {
            t.apply_pixels(&mut image.pixels);
        }
    }
    let (mut d, mut l) = (Vec::new(), Vec::new());
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        if p.w >= 1.0 && q.w >= 1.0 {
            let (lp, lq) = (lstar(p.truncate()), lstar(q.truncate()));
            d.push(lp - lq);
            l.push(lq);
        }
    }
    mean_std(&d).1 / mean_std(&l).1
}

#[test]
fn the_default_colour_keeps_the_spots_lightness_signal() {
    let dir = tempfile::tempdir().unwrap();
    write_asc(&dir.path().join("stair.asc"), &stair_stepped(&jacksboro()));
    // the default scene's layers and colour, on stair-stepped terrain
    let default = drape::scene::DEFAULT_SCENE_TOML;
    let body = default
        .replace("data/jacksboro.tif", "stair.asc")
        .replace("size = [1024, 0]", "size = [512, 0]");
    let grey = body.split("[material.color]").next().unwrap().to_string() + &body[body.find("[camera]").unwrap()..];
    let (g, c) = (lightness_signal(dir.path(), &grey), lightness_signal(dir.path(), &body));
    let terrain = lightness_signal(dir.path(), &body.replace("\"terrain_hue\"", "\"terrain\""));
    eprintln!(
        "spots' L* signal over the bare map's spread: grey {g:.3}, terrain_hue {c:.3} ({:.2}x), terrain {terrain:.3} ({:.2}x)",
        c / g,
        terrain / g
    );
    assert!(c >= 0.6 * g, "the default colour keeps {:.2}x of grey's signal", c / g);
    // and the measure can fail: a lightness ramp hides the spots
    assert!(terrain < 0.6 * g, "terrain keeps {:.2}x", terrain / g);
}

#[test]
fn a_bare_dem_flag_gets_the_default_scenes_look_and_no_layers_stays_grey() {
    let dem = repo_file("scenes/data/jacksboro.tif");
    let scene = LoadedScene::for_command(None, Some(&dem), None).unwrap();
    let flags = |no_layers| Flags {
        dem: Some(dem.clone()),
        no_layers,
        size: Some((128, 0)),
        ..Flags::default()
    };
    let look = prepare(&scene, &flags(false)).unwrap();
    let default = prepare(&LoadedScene::embedded_default(), &Flags::default()).unwrap();
    let name = |p: &Prepared| p.settings.color.as_ref().map(|c| c.colormap.name.clone());
    assert_eq!(name(&look), Some("terrain_hue".into()));
    assert_eq!(name(&look), name(&default));
    assert_eq!(name(&prepare(&scene, &flags(true)).unwrap()), None);
}

/// (mean, standard deviation) of the CIE L* of a PNG's opaque pixels (8-bit sRGB).
fn png_lightness(path: &Path) -> (f64, f64) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgba8();
    let lin = |c: u8| drape::colormap::srgb_to_linear(f32::from(c) / 255.0);
    let l: Vec<f64> = img
        .pixels()
        .filter(|p| p.0[3] == 255)
        .map(|p| lstar(Vec3::new(lin(p.0[0]), lin(p.0[1]), lin(p.0[2]))))
        .collect();
    mean_std(&l)
}

/// Issue 29, item 6: the bare relief (grey, the default look of `drape render --dem`
/// with `--no-layers`) has at least the L* spread of `gdaldem hillshade` (315°, 45°, at
/// true scale) of the same DEM at the same size, on the Jacksboro DEM, its stair-stepped
/// and smoothed forms, and the same relief 5x steeper and 5x flatter: the curve is
/// measured on each, nothing was fitted to them. With `--contrast none` (the seed's
/// radiance) it is far below, so the check can fail. The spots' decode (the test above)
/// reads the normal AOV, which no curve touches, and the default colour's signal (the
/// test above it) is measured through the curve.
#[test]
fn the_bare_relief_reads_at_least_as_strongly_as_gdaldems_hillshade() {
    let dir = tempfile::tempdir().unwrap();
    if std::process::Command::new("gdaldem").arg("--version").output().is_err() {
        return crate::util::skip("GDAL", "the relief contrast test needs gdaldem (Debian gdal-bin)");
    }
    let base = jacksboro();
    let scaled = |k: f32| Dem {
        width: base.width,
        height: base.height,
        z: base.z.iter().map(|z| z * k).collect(),
    };
    let dems = [
        ("jacksboro", scaled(1.0)),
        ("stair-stepped", stair_stepped(&base)),
        ("smooth", smooth(&base)),
        ("steep", scaled(5.0)),
        ("flat", scaled(0.2)),
    ];
    let mut report = String::new();
    let mut failures = Vec::new();
    for (name, dem) in &dems {
        let file = format!("{}.asc", name.replace('-', "_"));
        write_asc(&dir.path().join(&file), dem);
        let hillshade = format!("{name}_hs.png");
        let out = std::process::Command::new("gdaldem")
            .args(["hillshade", "-q", "-compute_edges", "-of", "PNG", &file, &hillshade])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "gdaldem: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let size = format!("{}x0", dem.width);
        let mut spreads = Vec::new();
        for contrast in ["relief", "none"] {
            let png = format!("{name}_{contrast}.png");
            let o = crate::util::drape(
                dir.path(),
                &[
                    "render",
                    "--dem",
                    &file,
                    "--no-layers",
                    "--legend",
                    "none",
                    "--size",
                    &size,
                    "--contrast",
                    contrast,
                    "-o",
                    &png,
                ],
            );
            assert!(o.status.success(), "{}", crate::util::stderr(&o));
            spreads.push(png_lightness(&dir.path().join(&png)).1);
        }
        let (_, peer) = png_lightness(&dir.path().join(&hillshade));
        writeln!(
            report,
            "{name:>13}: L* spread drape {:.2} ({:.2}x gdaldem's), --contrast none {:.2} ({:.2}x), gdaldem hillshade {peer:.2}",
            spreads[0],
            spreads[0] / peer,
            spreads[1],
            spreads[1] / peer
        )
        .unwrap();
        // within 3 %: the curve is measured on up to 256² points of the surface, the
        // image shows every pixel
        if spreads[0] < 0.97 * peer {
            failures.push(format!("{name}: {:.2} against {peer:.2}", spreads[0]));
        }
        if *name == "jacksboro" {
            assert!(
                spreads[1] < 0.6 * peer,
                "without the curve the measure should fail: {report}"
            );
        }
    }
    eprintln!("bare relief against gdaldem hillshade:\n{report}");
    assert!(
        failures.is_empty(),
        "relief weaker than gdaldem's:\n{failures:#?}\n{report}"
    );
}
