//! Settings resolved once (docs/design.md §1.1): flags over the scene over the defaults,
//! every number checked where it enters, an error naming the key and where its value
//! came from (a flag, the scene file's line, the default, the planner), and the viewer's
//! edits planned as `drape render` plans the same values.

use std::path::{Path, PathBuf};

use drape::model::Quality;
use drape::pipeline::{build, edit_layers, prepare, LayerEdit};
use drape::scene::{LoadedScene, SceneOrigin};
use drape::settings::{Flags, Settings};

use crate::util::{drape, repo, stderr};

/// A scene file `name` in `dir` with `text`, the repository's scenes/data beside it.
fn scene_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn parse(text: &str) -> LoadedScene {
    LoadedScene::parse(
        text.to_string(),
        repo().join("scenes/inline.toml"),
        SceneOrigin::File {
            dir: repo().join("scenes"),
        },
    )
    .unwrap()
}

const TERRAIN: &str = "[surface]\ndem = \"data/jacksboro.tif\"\n\n[[layers]]\nname = \"slope\"\nsource = \"slope\"\nsigma = 450.0\n\n[[layers]]\nname = \"north\"\nsource = \"northness\"\nsigma = 170.0\n";

#[test]
fn an_error_names_the_key_and_where_its_value_came_from() {
    let tmp = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    // a flag: bad usage, named by the flag
    let o = drape(
        tmp.path(),
        &["render", "--dem", dem, "--exaggeration", "1e9", "-o", "x.png"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("error: --exaggeration: must be a number within 0..10000"),
        "{}",
        stderr(&o)
    );
    // the scene file: its line and key
    let text = TERRAIN.replace("sigma = 170.0", "sigma = -3.0");
    let scene = scene_file(tmp.path(), "s.toml", &text.replace("data/jacksboro.tif", dem));
    let o = drape(tmp.path(), &["render", scene.to_str().unwrap(), "-o", "x.png"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("s.toml:12: layers[1].sigma: sigma must be positive"),
        "{}",
        stderr(&o)
    );
    // the default: one sample a pixel over the work limit
    let o = drape(
        tmp.path(),
        &[
            "render",
            "--dem",
            dem,
            "--quality",
            "fixed",
            "--max-samples",
            "1000",
            "-o",
            "x.png",
        ],
    );
    assert_ne!(o.status.code(), Some(0));
    let e = stderr(&o);
    assert!(
        e.contains("<command line>: output.supersample (drape's default): a 1024 x "),
        "{e}"
    );
    // ... and the same given by a flag names the flag
    let o = drape(
        tmp.path(),
        &[
            "render",
            "--dem",
            dem,
            "--supersample",
            "2",
            "--max-samples",
            "1000",
            "-o",
            "x.png",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("error: --supersample: a 1024 x "), "{}", stderr(&o));
    // nothing was written by any of them
    assert!(!tmp.path().join("x.png").exists());
    // the planner: a key it set names it
    let p = prepare(
        &parse(TERRAIN),
        &Flags {
            size: Some((128, 0)),
            ..Flags::default()
        },
    )
    .unwrap();
    let e = p
        .settings
        .error_at(&drape::key!["output", "supersample"], "x")
        .to_string();
    assert!(e.contains("output.supersample (picked by quality balanced): x"), "{e}");
    let e = p
        .settings
        .error_at(&drape::key!["layers", 1usize, "sigma"], "x")
        .to_string();
    assert!(e.contains("inline.toml:12: layers[1].sigma: x"), "{e}");
}

#[test]
fn every_number_is_checked_where_it_enters() {
    for (key, text) in [
        (
            "layers[0].relief",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\nrelief = nan\n",
        ),
        (
            "layers[0].gain",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\ngain = inf\n",
        ),
        (
            "layers[0].jitter",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\njitter = 2.0\n",
        ),
        (
            "layers[0].truncate",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\ntruncate = 0.5\n",
        ),
        (
            "layers[0].spacing",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\nspacing = -1.0\n",
        ),
        (
            "layers[0].value",
            "[[layers]]\nsource = \"constant\"\nsigma = 3.0\nvalue = nan\n",
        ),
        (
            "layers[0].map",
            "[[layers]]\nsource = \"slope\"\nsigma = 3.0\nmap = { lo = 50, hi = 10 }\n",
        ),
        ("material.ka", "[material]\nka = nan\n"),
        ("material.kd", "[material]\nkd = 1.5\n"),
        ("material.od", "[material]\nod = [inf, 0.5, 0.5]\n"),
        ("material.n", "[material]\nn = -1.0\n"),
        ("lights.ambient", "[lights]\nambient = [inf, 1.0, 1.0]\n"),
        ("surface.exaggeration", "[surface]\nexaggeration = nan\n"),
        ("surface.cell_size", "[surface]\ncell_size = 1e300\n"),
        ("surface.crease_angle", "[surface]\ncrease_angle = 400.0\n"),
        ("camera.azimuth", "[camera]\nazimuth = nan\n"),
        ("camera.eye", "[camera]\neye = [0.0, 1.0, 0.0]\n"),
        (
            "perturbation.texels_per_sigma",
            "[perturbation]\ntexels_per_sigma = 0.5\n",
        ),
        ("output.supersample", "[output]\nsupersample = 17\n"),
    ] {
        let surface = if text.starts_with("[surface]") {
            text.replacen("[surface]\n", "[surface]\ndem = \"data/jacksboro.tif\"\n", 1)
        } else {
            format!("[surface]\ndem = \"data/jacksboro.tif\"\n{text}")
        };
        let e = Settings::resolve(&parse(&surface), &Flags::default())
            .err()
            .unwrap_or_else(|| panic!("{key}: {text} was accepted"))
            .to_string();
        assert!(
            e.starts_with("inline.toml:") || e.contains("scenes/inline.toml:"),
            "{key}: {e}"
        );
        assert!(e.contains(&format!(": {key}: ")), "{key}: {e}");
    }
    // two layers with one sigma, two with one name
    let twice = TERRAIN.replace("sigma = 170.0", "sigma = 450.0");
    let e = Settings::resolve(&parse(&twice), &Flags::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("layers[1].sigma") && e.contains("already uses sigma 450"),
        "{e}"
    );
    let named = TERRAIN.replace("name = \"north\"", "name = \"slope\"");
    let e = Settings::resolve(&parse(&named), &Flags::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("layers[1].name"), "{e}");
    // more layers than both renderers draw
    let many: String = (0..=drape::perturb::MAX_LAYERS)
        .map(|k| format!("[[layers]]\nsource = \"slope\"\nsigma = {}.0\n", k + 1))
        .collect();
    let e = Settings::resolve(
        &parse(&format!("[surface]\ndem = \"data/jacksboro.tif\"\n{many}")),
        &Flags::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains(&format!("more than {}", drape::perturb::MAX_LAYERS)), "{e}");
}

#[test]
fn the_quality_is_decided_once_flag_over_scene_over_default() {
    let scene = parse(&format!("quality = \"draft\"\n{TERRAIN}"));
    let from_scene = Settings::resolve(&scene, &Flags::default()).unwrap();
    assert_eq!(from_scene.quality, Quality::Draft);
    let flags = Flags {
        quality: Some(Quality::Exact),
        ..Flags::default()
    };
    let from_flag = Settings::resolve(&scene, &flags).unwrap();
    assert_eq!(from_flag.quality, Quality::Exact);
    // exact reads the DEM at full resolution unless a level is given: decided with it
    assert_eq!(from_flag.surface.level.value, drape::raster::level::DemLevel::Level(0));
    let plain = Settings::resolve(&parse(TERRAIN), &Flags::default()).unwrap();
    assert_eq!(plain.quality, Quality::Balanced);
    // the planner's picks land in the settings the stages read
    let flags = Flags {
        size: Some((256, 0)),
        ..Flags::default()
    };
    let p = prepare(&parse(TERRAIN), &flags).unwrap();
    let plan = p.plan.clone().expect("balanced plans");
    assert_eq!(p.settings.maps.texels_per_sigma.value, plan.texels_per_sigma);
    assert_eq!(p.settings.output.supersample.value, plan.supersample);
    assert_eq!(p.options().supersample, plan.supersample);
    assert!(p
        .settings
        .layer_list()
        .iter()
        .all(|l| l.spots.truncate == plan.truncate));
}

/// The viewer's sigma and gain edits (`pipeline::edit_layers`, what the panel calls) give
/// the texels per sigma and samples `drape render` picks for a scene with those values.
#[test]
fn the_viewer_plans_its_edits_as_drape_render_does() {
    let flags = Flags {
        size: Some((480, 0)),
        ..Flags::default()
    };
    let mut viewed = prepare(&parse(TERRAIN), &flags).unwrap();
    let before = viewed.plan.clone().unwrap();
    // the small spots to half their sigma and a larger gain; the large ones as they are
    let edits = [
        LayerEdit {
            name: "slope".into(),
            sigma: 450.0,
            gain: 1.0,
        },
        LayerEdit {
            name: "north".into(),
            sigma: 85.0,
            gain: 2.0,
        },
    ];
    assert!(
        edit_layers(&mut viewed, &edits).unwrap(),
        "a new sigma rebuilds the maps"
    );
    let edited = TERRAIN.replace("sigma = 170.0", "sigma = 85.0\ngain = 2.0");
    let rendered = prepare(&parse(&edited), &flags).unwrap();
    let (v, r) = (&viewed.settings, &rendered.settings);
    assert_eq!(v.maps.texels_per_sigma.value, r.maps.texels_per_sigma.value);
    assert_eq!(v.output.supersample.value, r.output.supersample.value);
    assert_eq!(viewed.plan, rendered.plan);
    assert_ne!(
        viewed.plan.as_ref().unwrap().supersample,
        before.supersample,
        "the smaller spots need more samples"
    );
    // and the maps the viewer draws are the ones the render builds
    for (a, b) in viewed.stack.layers().iter().zip(rendered.stack.layers()) {
        assert_eq!((a.sigma, a.gain), (b.sigma, b.gain));
        assert_eq!(a.perturbation.data, b.perturbation.data, "{}", a.name);
    }
    // a gain alone keeps the maps, and the settings still follow it
    let gain_only = [LayerEdit {
        name: "slope".into(),
        sigma: 450.0,
        gain: 1.5,
    }];
    let rebuilt = edit_layers(&mut viewed, &gain_only).unwrap();
    let l = viewed.settings.layer_list().iter().find(|l| l.name == "slope").unwrap();
    assert_eq!(l.gain, 1.5);
    assert_eq!(
        rebuilt,
        viewed.settings.maps.texels_per_sigma.value != rendered.settings.maps.texels_per_sigma.value
    );
    // an edit that cannot be (two layers with one sigma) is refused and changes nothing
    let clash = [LayerEdit {
        name: "north".into(),
        sigma: 450.0,
        gain: 1.0,
    }];
    let kept = viewed.settings.layer_list().to_vec();
    assert!(edit_layers(&mut viewed, &clash).is_err());
    assert_eq!(viewed.settings.layer_list().len(), kept.len());
    assert!(viewed
        .settings
        .layer_list()
        .iter()
        .zip(&kept)
        .all(|(a, b)| a.spots == b.spots));
}

/// What a build of the same settings twice gives is the same: building reads the
/// settings and nothing else.
#[test]
fn building_resolved_settings_is_repeatable() {
    let s = Settings::resolve(
        &LoadedScene::embedded_default(),
        &Flags {
            size: Some((128, 0)),
            ..Flags::default()
        },
    )
    .unwrap();
    let (a, b) = (build(s.clone()).unwrap(), build(s).unwrap());
    assert_eq!(a.plan, b.plan);
    let (ia, ib) = (
        crate::util::render(&a, drape::render::Backend::Cpu),
        crate::util::render(&b, drape::render::Backend::Cpu),
    );
    assert_eq!(ia.pixels, ib.pixels);
}

/// The everyday flags change one thing each over the scene: `--colormap` its colour's map
/// (a bare DEM coloured by elevation in it), `--sun` its lights, `--view` its camera (its
/// eye and target dropped); a bad value is refused naming the flag.
#[test]
fn everyday_flags_override_the_scene() {
    use drape::model::ProjectionKind;
    use drape::settings::{LightDirection, ViewFlag};
    let coloured = "[material.color]\nsource = \"elevation\"\ncolormap = \"viridis\"\n";
    let scene = parse(&format!(
        "{TERRAIN}\n{coloured}\n[camera]\neye = [0.0, 9000.0, 100.0]\ntarget = [0.0, 0.0, 0.0]\n"
    ));
    let flags = Flags {
        colormap: Some("cividis".into()),
        suns: vec![(315.0, 45.0), (45.0, 20.0)],
        view: Some(ViewFlag::parse("oblique,200,30").unwrap()),
        ..Flags::default()
    };
    let s = Settings::resolve(&scene, &flags).unwrap();
    assert_eq!(s.color.as_ref().unwrap().colormap.name, "cividis");
    let suns: Vec<_> = s.lights.directional.iter().map(|l| l.toward).collect();
    assert_eq!(
        suns,
        [
            LightDirection::Sun {
                azimuth: 315.0,
                altitude: 45.0
            },
            LightDirection::Sun {
                azimuth: 45.0,
                altitude: 20.0
            }
        ]
    );
    assert_eq!(s.camera.projection, ProjectionKind::Orthographic);
    assert_eq!((s.camera.azimuth, s.camera.elevation), (200.0, 30.0));
    assert!(s.camera.eye_target.is_none(), "--view frames its own view");
    // without the flags: the scene's
    let s = Settings::resolve(&scene, &Flags::default()).unwrap();
    assert_eq!(s.color.as_ref().unwrap().colormap.name, "viridis");
    assert!(s.camera.eye_target.is_some());
    // a DEM with no colour is coloured by elevation in the map asked for
    let s = Settings::resolve(
        &parse(TERRAIN),
        &Flags {
            colormap: Some("magma".into()),
            ..Flags::default()
        },
    )
    .unwrap();
    assert_eq!(s.color.as_ref().unwrap().colormap.name, "magma");
    let plan = Settings::resolve(
        &parse(TERRAIN),
        &Flags {
            view: Some(ViewFlag::parse("plan").unwrap()),
            ..Flags::default()
        },
    )
    .unwrap();
    assert!(plan.camera.straight_down() && plan.camera.north_up());
    assert_eq!(
        ViewFlag::parse("perspective").unwrap().projection,
        Some(ProjectionKind::Perspective)
    );
    for bad in ["sideways", "plan,1", "oblique,a,30", "200,95", ""] {
        assert!(ViewFlag::parse(bad).is_err(), "{bad:?}");
    }
    for (bad, ok) in [
        ("315,45", true),
        ("315", false),
        ("315,91", false),
        ("x,45", false),
        ("-45,-10", true),
    ] {
        assert_eq!(drape::settings::flags::parse_sun(bad).is_ok(), ok, "{bad:?}");
    }
    // the command line: bad values named by their flag, nothing written
    let tmp = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    let bunny = repo().join("scenes/data/bunny.obj");
    for (args, code, want) in [
        (
            vec!["--dem", dem, "--colormap", "nosuch"],
            2,
            "--colormap: unknown colour map \"nosuch\"",
        ),
        (
            vec!["--mesh", bunny.to_str().unwrap(), "--colormap", "viridis"],
            2,
            "--colormap: nothing here is coloured from data",
        ),
        (
            vec!["--dem", dem, "--sun", "315,95"],
            2,
            "altitude 95 is outside -90..90",
        ),
        (
            vec!["--dem", dem, "--view", "sideways"],
            2,
            "give plan, oblique or perspective",
        ),
    ] {
        let mut all = vec!["render", "-o", "x.png", "--size", "64x0"];
        all.extend(args);
        let o = drape(tmp.path(), &all);
        assert_eq!(o.status.code(), Some(code), "{all:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{all:?}: {}", stderr(&o));
        assert!(!tmp.path().join("x.png").exists());
    }
    let o = drape(
        tmp.path(),
        &[
            "render",
            "--dem",
            dem,
            "--colormap",
            "terrain_hue",
            "--sun",
            "315,45",
            "--view",
            "oblique",
            "--size",
            "96x0",
            "-o",
            "look.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `-h` is short and grouped, with the everyday flags; `--help` lists every flag.
#[test]
fn short_help_is_short_and_long_help_complete() {
    let tmp = tempfile::tempdir().unwrap();
    let short = drape(tmp.path(), &["render", "-h"]);
    let short = String::from_utf8_lossy(&short.stdout).to_string();
    let lines = short.lines().count();
    assert!(lines <= 60, "render -h has {lines} lines:\n{short}");
    for everyday in [
        "--dem",
        "--mesh",
        "--output",
        "--size",
        "--quality",
        "--colormap",
        "--sun",
        "--view",
        "--legend",
        "--window",
        "--no-layers",
    ] {
        assert!(short.contains(everyday), "-h lacks {everyday}:\n{short}");
    }
    for heading in ["Input:", "Look:", "Output:", "Quality:"] {
        assert!(short.contains(heading), "-h lacks the {heading} group:\n{short}");
    }
    assert!(
        !short.contains("--flat-epsilon") && !short.contains("--max-samples"),
        "{short}"
    );
    let long = drape(tmp.path(), &["render", "--help"]);
    let long = String::from_utf8_lossy(&long.stdout).to_string();
    for every in [
        "--flat-epsilon",
        "--max-samples",
        "--dem-renderer",
        "--estimator",
        "--aov",
        "--supersample",
    ] {
        assert!(long.contains(every), "--help lacks {every}");
    }
    // tiles take no mesh: their help does not offer one
    let tiles = drape(tmp.path(), &["tiles", "--help"]);
    assert!(!String::from_utf8_lossy(&tiles.stdout).contains("--mesh <FILE>"));
}

/// `--timings` gives the process's CPU seconds from getrusage (what `time` reports, every
/// thread's user plus system time) beside the stages', for renders and tiles.
#[test]
fn timings_report_the_processs_cpu_seconds() {
    let tmp = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/jacksboro.tif");
    let dem = dem.to_str().unwrap();
    let cpu_of = |err: &str| -> f64 {
        let line = err
            .lines()
            .find(|l| l.starts_with("time     cpu:"))
            .unwrap_or_else(|| panic!("no process CPU line:\n{err}"));
        line["time     cpu:".len()..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let o = drape(
        tmp.path(),
        &["render", "--dem", dem, "--size", "200x0", "--timings", "-o", "t.png"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let cpu = cpu_of(&stderr(&o));
    assert!(cpu > 0.0 && cpu < 600.0, "{cpu}");
    let o = drape(
        tmp.path(),
        &["tiles", "--dem", dem, "--zoom", "9", "--timings", "-o", "tiles"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let cpu = cpu_of(&err);
    // each stage's share is of that total, so they add up to at most about all of it
    let shares: f64 = err
        .lines()
        .filter(|l| l.contains("% of the process's"))
        .map(|l| {
            l.split('(')
                .nth(1)
                .unwrap()
                .trim()
                .split('%')
                .next()
                .unwrap()
                .trim()
                .parse::<f64>()
                .unwrap()
        })
        .sum();
    assert!(
        cpu > 0.0 && shares > 0.0 && shares <= 150.0,
        "{shares} % of {cpu} s:\n{err}"
    );
}

/// `--layer NAME=SOURCE[:SIGMA]` adds a layer to the scene's (or the default ones): a DEM
/// field or a raster, its sigma picked apart from the others' when not given; a clash or
/// a malformed flag is refused naming it.
#[test]
fn a_layer_flag_adds_a_layer() {
    use drape::settings::flags::LayerFlag;
    let dem = repo().join("scenes/data/jacksboro.tif");
    let scene = LoadedScene::for_command(None, Some(&dem), None).unwrap();
    let flags = |layers: &[&str]| Flags {
        dem: Some(dem.clone()),
        size: Some((128, 0)),
        layers: layers.iter().map(|l| LayerFlag::parse(l).unwrap()).collect(),
        ..Flags::default()
    };
    let p = prepare(
        &scene,
        &flags(&["aspect=aspect", &format!("elev={}:300", dem.display())]),
    )
    .unwrap();
    let names: Vec<&str> = p.settings.layer_list().iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, ["slope", "northness", "aspect", "elev"]);
    let sigmas: Vec<f64> = p.settings.layer_list().iter().map(|l| l.spots.sigma).collect();
    assert_eq!(sigmas[3], 300.0, "the sigma given");
    // the picked one reads apart from the defaults' (the given one is checked only for
    // equality: a user may want two close sizes)
    for (i, other) in sigmas.iter().enumerate().filter(|(i, _)| *i < 2) {
        let r = sigmas[2].max(*other) / sigmas[2].min(*other);
        assert!(r >= 1.5, "layer 2 against {i}: {sigmas:?}");
    }
    assert_eq!(p.stack.layers().len(), 4);
    // clashes: a name or a sigma another layer has
    let e = prepare(&scene, &flags(&["slope=elevation"])).err().unwrap().to_string();
    assert!(
        e.contains("--layer slope=elevation: a layer is already named \"slope\""),
        "{e}"
    );
    let sigma = p.settings.layer_list()[0].spots.sigma;
    let e = prepare(&scene, &flags(&[&format!("x=elevation:{sigma}")]))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("already uses sigma"), "{e}");
    // --no-layers keeps only the flag's
    let only = prepare(
        &scene,
        &Flags {
            no_layers: true,
            ..flags(&["e=elevation:500"])
        },
    )
    .unwrap();
    assert_eq!(only.settings.layer_list().len(), 1);
    for bad in ["slope", "=slope", "x=", "x=gradient", "x=slope:-3", "x=slope:nan"] {
        assert!(LayerFlag::parse(bad).is_err(), "{bad:?}");
    }
    // the command line: a missing raster named, a bad flag a usage error
    let tmp = tempfile::tempdir().unwrap();
    let d = dem.to_str().unwrap();
    let o = drape(
        tmp.path(),
        &["render", "--dem", d, "--layer", "rain=no_such.tif", "-o", "x.png"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no_such.tif"), "{}", stderr(&o));
    let o = drape(
        tmp.path(),
        &["render", "--dem", d, "--layer", "x=radial", "-o", "x.png"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("write it in a scene"), "{}", stderr(&o));
    assert!(!tmp.path().join("x.png").exists());
    let o = drape(
        tmp.path(),
        &[
            "render",
            "--dem",
            d,
            "--layer",
            &format!("elev={d}:300"),
            "--size",
            "96x0",
            "-v",
            "-o",
            "x.png",
        ],
    );
    assert!(
        o.status.success() && stderr(&o).contains("layer \"elev\""),
        "{}",
        stderr(&o)
    );
}
