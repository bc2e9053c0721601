//! The legend: its geometry at the image's scale on a plan view of a DEM with a known cell
//! size, its sample spots against a render of the same value, and what the CLI writes.

use std::path::Path;

use drape::image::Aov;
use drape::model::LegendPlace;
use drape::pipeline::prepare;
use drape::scene::LoadedScene;
use drape::settings::Flags;

/// A flat ESRI ASCII grid of `cols x rows` cells of `cell` metres, its south-west corner
/// at the origin.
fn flat_asc(path: &Path, cols: usize, rows: usize, cell: f64) {
    let mut s = format!("ncols {cols}\nnrows {rows}\nxllcorner 0\nyllcorner 0\ncellsize {cell}\nNODATA_value -9999\n");
    let row = vec!["100"; cols].join(" ");
    for _ in 0..rows {
        s += &row;
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

/// A scene on `dem` with one constant layer of `value`, sigma 3 m, spots 40 m apart
/// without jitter (centres on whole metres, no spot reaching another's patch), at `size`
/// pixels wide.
fn constant_scene(dir: &Path, dem: &str, value: f64, size: u32) -> LoadedScene {
    let toml = format!(
        "quality = \"fixed\"\n[surface]\ndem = \"{dem}\"\n[perturbation]\ntexels_per_sigma = 24\n\
         [[layers]]\nname = \"const\"\nsource = \"constant\"\nvalue = {value}\nsigma = 3.0\nspacing = 40.0\njitter = 0.0\n\
         map = {{ mode = \"fixed\", lo = -1, hi = 1, range = \"signed\" }}\n[output]\nsize = [{size}, 0]\n"
    );
    let path = dir.join(format!("const_{size}.toml"));
    std::fs::write(&path, toml).unwrap();
    LoadedScene::load(&path).unwrap()
}

#[test]
fn spots_and_the_scale_bar_are_drawn_at_the_image_scale() {
    let dir = tempfile::tempdir().unwrap();
    // 200 x 100 cells of 30 m: 6 km across, drawn 400 px wide
    flat_asc(&dir.path().join("dem.asc"), 200, 100, 30.0);
    let scene = constant_scene(dir.path(), "dem.asc", 0.5, 400);
    let p = prepare(&scene, &Flags::default()).unwrap();
    assert_eq!(
        p.settings.output.legend,
        LegendPlace::Right,
        "terrain gets a legend by default"
    );
    let legend = drape::legend::legend(&p).expect("a legend");
    let per_metre = 400.0 / 6000.0;
    assert!(
        (legend.pixels_per_metre - per_metre).abs() < 1e-3 * per_metre,
        "{} px a metre, {per_metre} expected",
        legend.pixels_per_metre
    );
    // the spot's sigma on the image: 3 m at 1/15 px a metre
    let (key, samples) = &legend.layers[0];
    assert!((key.spots.sigma * legend.pixels_per_metre - 0.2).abs() < 1e-3);
    assert_eq!(samples.iter().map(|s| s.value).collect::<Vec<_>>(), [-1.0, 0.0, 1.0]);
    assert_eq!(
        samples.iter().map(|s| s.modulation).collect::<Vec<_>>(),
        [-1.0, 0.0, 1.0]
    );
    // a quarter of 6 km is 1.5 km: the bar is 1 km, 66.7 px
    let bar = legend.scale_bar.expect("a scale bar on a georeferenced plan view");
    assert_eq!(bar.label(), "1 km");
    assert!((bar.pixels - 1000.0 * per_metre).abs() < 0.01 * bar.pixels, "{bar:?}");
    let north = legend.north.expect("north");
    assert!(north.y < -0.999, "north is up the image: {north:?}");
    let panel = drape::legend::draw(&legend, (400, 200)).unwrap();
    assert_eq!(panel.width, drape::legend::BLOCK_WIDTH);
    assert!(panel.height >= 200);
    // the bar's pixels are black, its length the label's
    let row: Vec<bool> = (0..panel.width)
        .map(|x| {
            let y = (0..panel.height).find(|&y| {
                let i = ((y * panel.width + x) * 4) as usize;
                panel.rgba[i] == 0 && panel.rgba[i + 1] == 0 && panel.rgba[i + 2] == 0 && {
                    // a run of black more than 40 px long at this row is the bar
                    (x..(x + 40).min(panel.width)).all(|xx| panel.rgba[((y * panel.width + xx) * 4) as usize] == 0)
                }
            });
            y.is_some()
        })
        .collect();
    let drawn = row.iter().filter(|&&b| b).count() as f64;
    assert!(
        (drawn + 39.0 - bar.pixels).abs() <= 2.0,
        "bar {drawn} + 39 px against {}",
        bar.pixels
    );
}

#[test]
fn sample_spots_equal_a_render_of_their_value() {
    let dir = tempfile::tempdir().unwrap();
    // 1 m cells drawn 1 px each: spot centres at whole metres are pixel corners
    flat_asc(&dir.path().join("dem.asc"), 200, 200, 1.0);
    for value in [1.0, -0.6] {
        let scene = constant_scene(dir.path(), "dem.asc", value, 200);
        let p = prepare(&scene, &Flags::default()).unwrap();
        let img = crate::util::render(&p, drape::render::Backend::Cpu);
        let legend = drape::legend::legend(&p).expect("a legend");
        assert!((legend.pixels_per_metre - 1.0).abs() < 1e-6);
        let spot = drape::legend::sample_spot(&legend.layers[0].0, value, 1.0, &p.shading);
        // a spot's centre: spacing 40 from the grid's north-west corner, (k + 0.5) * 40 m
        let (cx, cy) = (100i64, 100i64);
        let half = i64::from(spot.side) / 2;
        let mut worst = 0i32;
        for j in 0..spot.side as i64 {
            for i in 0..spot.side as i64 {
                let (x, y) = (cx - half + i, cy - half + j);
                let got = img.pixels[(y * 200 + x) as usize];
                let want = spot.pixels[(j * spot.side as i64 + i) as usize];
                let a = drape::output::png_pixel(got, Aov::Shading);
                let b = drape::output::png_pixel(glam::Vec4::new(want.x, want.y, want.z, 1.0), Aov::Shading);
                for k in 0..3 {
                    worst = worst.max((i32::from(a[k]) - i32::from(b[k])).abs());
                }
            }
        }
        assert!(
            worst <= 1,
            "value {value}: the sample spot differs from the render by {worst} levels"
        );
    }
}

#[test]
fn the_cli_draws_the_legend_into_pngs_only_and_none_turns_it_off() {
    let dir = tempfile::tempdir().unwrap();
    flat_asc(&dir.path().join("dem.asc"), 120, 60, 10.0);
    constant_scene(dir.path(), "dem.asc", 0.7, 240);
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_drape"))
            .current_dir(dir.path())
            .args(args)
            .env("XDG_RUNTIME_DIR", "/tmp")
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    };
    let size = |name: &str| image::image_dimensions(dir.path().join(name)).unwrap();
    // render const_240.toml with `extra` flags to `out`
    let render = |extra: &[&str], out: &str| {
        let mut args = vec!["render", "const_240.toml", "--backend", "cpu", "-o", out];
        args.extend_from_slice(extra);
        run(&args);
    };
    render(&[], "right.png");
    let (w, h) = size("right.png");
    assert!(w == 240 + drape::legend::BLOCK_WIDTH && h >= 120, "{w} x {h}");
    render(&["--legend", "none"], "none.png");
    assert_eq!(size("none.png"), (240, 120));
    render(&["--legend", "bottom"], "bottom.png");
    let (w, h) = size("bottom.png");
    assert!(w == drape::legend::BLOCK_WIDTH && h > 120, "{w} x {h}");
    // a GeoTIFF's pixels are the map, on the DEM's grid (the scene's 240 px wide fits
    // the grid's 120 cells undecimated): no legend
    render(&[], "map.tif");
    let tif = std::fs::File::open(dir.path().join("map.tif")).unwrap();
    assert_eq!(
        tiff::decoder::Decoder::new(tif).unwrap().dimensions().unwrap(),
        (120, 60)
    );
    // the legend's left part is the render itself
    let a = image::open(dir.path().join("right.png")).unwrap().to_rgba8();
    let b = image::open(dir.path().join("none.png")).unwrap().to_rgba8();
    for y in 0..120 {
        for x in 0..240 {
            assert_eq!(a.get_pixel(x, y), b.get_pixel(x, y), "pixel {x}, {y}");
        }
    }
}

#[test]
fn data_driven_colour_gets_a_colour_bar_over_its_data_range() {
    let scene = LoadedScene::load(&crate::util::repo().join("scenes/volcano.toml")).unwrap();
    let p = prepare(
        &scene,
        &Flags {
            size: Some((200, 0)),
            quality: Some(drape::pipeline::quality::Quality::Fixed),
            ..Flags::default()
        },
    )
    .unwrap();
    let legend = drape::legend::legend(&p).expect("terrain gets a legend");
    let (key, _) = legend.color.as_ref().expect("a colour bar for the elevation colour");
    assert_eq!(key.name, "elevation");
    // minmax over the volcano's elevations (94 .. 195 m)
    assert!(
        key.range.0 < key.range.1 && key.range.0 > 50.0 && key.range.1 < 300.0,
        "{key:?}"
    );
    let panel = drape::legend::draw(&legend, (200, 150)).unwrap();
    // the bar's colours are the map's: its two ends and middle are in the panel
    let (_, map) = legend.color.as_ref().unwrap();
    let bar = drape::legend::COLOR_BAR as f32;
    for t in [0.5 / bar, 0.5, 1.0 - 0.5 / bar] {
        let c = map.eval(t);
        let want = drape::output::png_pixel(glam::Vec4::new(c.x, c.y, c.z, 1.0), Aov::Shading);
        assert!(
            panel.rgba.chunks_exact(4).any(|p| p == want),
            "no pixel of the colour map's {want:?} at t = {t}"
        );
    }
}

/// True where two boxes `[x0, y0, x1, y1]` (exclusive ends) share a pixel.
fn overlap(a: [i32; 4], b: [i32; 4]) -> bool {
    a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
}

/// Significant digits of a label's number (`-0.045` has 2, `1200` has 2).
fn significant(label: &str) -> usize {
    let number: String = label
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    let digits = number.replace(['-', '.'], "");
    digits.trim_start_matches('0').trim_end_matches('0').len()
}

#[test]
fn the_legend_reads_at_every_width_and_placement() {
    let scene = LoadedScene::load(&crate::util::repo().join("scenes/default.toml")).unwrap();
    let p = prepare(
        &scene,
        &Flags {
            size: Some((256, 0)),
            quality: Some(drape::pipeline::quality::Quality::Fixed),
            ..Flags::default()
        },
    )
    .unwrap();
    // a long name, a negative gain, an exaggeration and the relief contrast: the lines
    // that grow
    assert!(p.tone.is_some(), "the default look has a relief contrast curve");
    let mut keys = p.keys.clone();
    keys[0].name =
        "slope of the terrain, smoothed over three cells and then resampled to the grid, as a user names it".into();
    keys[1].gain = -1.0;
    for width in [256u32, 512, 1024, 2048, 4096, 8192] {
        for place in [LegendPlace::Right, LegendPlace::Bottom] {
            let mut camera = p.camera;
            camera.height = (u64::from(p.camera.height) * u64::from(width) / u64::from(p.camera.width)) as u32;
            camera.width = width;
            let legend = drape::legend::legend_of(drape::legend::LegendInputs {
                place,
                camera: &camera,
                bounds: p.surface.bounds(),
                keys: &keys,
                shading: &p.shading,
                georeferenced: true,
                exaggeration: 2.5,
                tone: p.tone.as_ref(),
            })
            .expect("a legend");
            let at = format!("{width} px, {place:?}");
            assert!(legend.scale_bar.is_some() && legend.north.is_some(), "{at}");
            let panel = drape::legend::draw(&legend, (camera.width, camera.height)).unwrap();
            let (w, h) = (panel.width as i32, panel.height as i32);
            let els = &panel.elements;
            assert!(els.len() > 15, "{at}: {} elements", els.len());
            for (k, e) in els.iter().enumerate() {
                let r = e.rect;
                assert!(
                    r[0] >= 0 && r[1] >= 0 && r[2] <= w && r[3] <= h && r[0] < r[2] && r[1] < r[3],
                    "{at}: {:?} {r:?} leaves the {w} x {h} panel",
                    e.what
                );
                for f in &els[k + 1..] {
                    assert!(
                        !overlap(r, f.rect),
                        "{at}: {:?} {r:?} overlaps {:?} {:?}",
                        e.what,
                        f.what,
                        f.rect
                    );
                }
            }
            // what is drawn lies in the boxes: no ink outside an element
            for y in 0..h {
                for x in 0..w {
                    let i = ((y * w + x) * 4) as usize;
                    let px = &panel.rgba[i..i + 3];
                    if px.iter().all(|&c| c >= 250) {
                        continue;
                    }
                    assert!(
                        els.iter()
                            .any(|e| x >= e.rect[0] && x < e.rect[2] && y >= e.rect[1] && y < e.rect[3]),
                        "{at}: ink at {x}, {y} outside every element"
                    );
                }
            }
            // round values: sample spots and the colour bar's ticks
            let texts: Vec<&str> = els.iter().map(|e| e.what.as_str()).collect();
            for (key, samples) in &legend.layers {
                for s in samples {
                    let label = drape::legend::tick_label(s.value);
                    assert!(significant(&label) <= 3, "{at}: {} sample {label}", key.name);
                    assert!(texts.iter().any(|t| t.starts_with(&label)), "{at}: no label {label}");
                }
            }
            for t in &texts {
                assert!(!t.contains("deg") && !t.contains("raster units"), "{at}: {t}");
            }
            let bar = legend.scale_bar.unwrap();
            let lead = bar.metres / 10f64.powf(bar.metres.log10().floor());
            assert!([1.0, 2.0, 5.0].iter().any(|m| (lead - m).abs() < 1e-9), "{at}: {bar:?}");
            assert!(texts.contains(&"relief exaggerated 2.5x"), "{at}: {texts:?}");
            // the long title is cut short with an ellipsis, not run off the block
            assert!(
                texts.iter().any(|t| t.starts_with("slope of the") && t.ends_with('…')),
                "{at}: {texts:?}"
            );
        }
    }
}
