//! [`Settings::resolve`]: flags over the scene over the defaults, every value checked
//! once as it enters, the key and its origin named when one is wrong. The surface, the
//! camera, the image and the limits are here; the layers and data sources in
//! [`super::resolve_data`], the material and lights in [`super::resolve_shading`].

use std::path::{Path, PathBuf};

use glam::Vec3;

use super::origin::{Chosen, Origin, Origins};
use super::{
    CameraSettings, DemFile, DemGridRequest, Flags, Limits, MapSettings, OutputSettings, Purpose, Settings,
    ShapeSettings, SurfaceKind, SurfaceSettings, CELL_RANGE_M, MAX_EXAGGERATION, MAX_SAMPLES, MAX_SUPERSAMPLE,
};
use crate::camera::MAX_IMAGE_SIDE;
use crate::error::{Error, Result};
use crate::image::Aov;
use crate::key;
use crate::model::{LegendPlace, ProjectionKind, Quality};
use crate::raster::crs::Crs;
use crate::raster::level::DemLevel;
use crate::scene::{KeyPart, LoadedScene, SceneOrigin, DEFAULT_SCENE_DEM, DEFAULT_SCENE_DEM_PATH};
use crate::surface::tangent::FrameMethod;

/// The checks of one resolution: the scene, the flags, and which keys the flags set.
pub(super) struct Resolver<'a> {
    /// The scene file.
    pub scene: &'a LoadedScene,
    /// The flags over it.
    pub flags: &'a Flags,
    /// The keys the flags (and exact quality's DEM level) set.
    pub origins: Origins,
}

impl Resolver<'_> {
    /// An error at `key`, naming its origin.
    pub fn error(&self, key: &[KeyPart], message: impl Into<String>) -> Error {
        self.origins.error_at(&self.scene.source, key, message.into())
    }

    /// `flag` when given (recording that `name` set `key`), else `scene`.
    pub fn pick<T>(&mut self, key: &[KeyPart], flag: Option<T>, name: &'static str, scene: Option<T>) -> Option<T> {
        match flag {
            Some(v) => {
                self.origins.set(key, Origin::Flag(name));
                Some(v)
            }
            None => scene,
        }
    }

    /// Refuses a number that is not finite or not within `range` (`what` says the range).
    pub fn number<T: Into<f64> + Copy + std::fmt::Display>(
        &self,
        key: &[KeyPart],
        v: T,
        range: std::ops::RangeInclusive<f64>,
        what: &str,
    ) -> Result<T> {
        let x: f64 = v.into();
        if x.is_finite() && range.contains(&x) {
            Ok(v)
        } else {
            Err(self.error(key, format!("must be {what}, got {}", shown(x))))
        }
    }

    /// Refuses a vector with a component that is not finite or outside `range`.
    pub fn vector(
        &self,
        key: &[KeyPart],
        v: [f32; 3],
        range: std::ops::RangeInclusive<f32>,
        what: &str,
    ) -> Result<Vec3> {
        if v.iter().all(|x| x.is_finite() && range.contains(x)) {
            Ok(Vec3::from(v))
        } else {
            Err(self.error(key, format!("must be three {what}, got {v:?}")))
        }
    }
}

/// A number for a message: as written for everyday magnitudes, in exponent form for the
/// very large and very small (`1e300`, not three hundred digits).
pub(super) fn shown(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e9).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

impl Settings {
    /// Resolves `scene` with `flags` over it and drape's defaults into checked settings:
    /// every number finite and in its range, names known, the surface, layers, material,
    /// lights, camera and image decided. Errors name the key and where its value came
    /// from. The planner's picks (texels per sigma, truncation, samples) come later, once
    /// the surface is known (`crate::pipeline::prepare`).
    pub fn resolve(scene: &LoadedScene, flags: &Flags) -> Result<Settings> {
        let mut r = Resolver {
            scene,
            flags,
            origins: Origins::default(),
        };
        let quality = r
            .pick(&key!["quality"], flags.quality, "--quality", scene.spec.quality)
            .unwrap_or_default();
        let surface = r.surface(quality)?;
        let mesh = surface.is_mesh();
        let layers = r.layers()?;
        let added_layers = r.added_layers(layers.list().len())?;
        let maps = r.maps()?;
        let (material, color, vary, lights) = r.shading()?;
        let camera = r.camera(mesh)?;
        let mut output = r.output(mesh)?;
        // a GeoTIFF of a north-up plan view the scene does not place: on the DEM's grid
        if !(camera.straight_down() && camera.north_up() && !camera.placed() && flags.purpose == Purpose::Image) {
            output.dem_grid = None;
        }
        let limits = Limits {
            max_memory: flags.max_memory,
            max_samples: flags.max_samples.unwrap_or(MAX_SAMPLES),
            best_effort: flags.best_effort,
        };
        let settings = Settings {
            scene: scene.source.clone(),
            origins: r.origins,
            purpose: flags.purpose,
            quality,
            surface,
            layers,
            added_layers,
            maps,
            material,
            color,
            vary,
            lights,
            camera,
            output,
            limits,
            dem_renderer: flags.dem_renderer.unwrap_or_default(),
        };
        settings.refuse_overwriting_an_input(&settings.output.path)?;
        if let Some(p) = &settings.output.spots {
            settings.refuse_overwriting_an_input(p)?;
        }
        Ok(settings)
    }
}

impl Resolver<'_> {
    /// What the scene drapes on: a mesh flag, else (without a DEM flag) the scene's mesh
    /// or shape, else the flag's or the scene's DEM.
    fn surface_kind(&mut self) -> Result<SurfaceKind> {
        let (scene, flags) = (self.scene, self.flags);
        let s = &scene.spec.surface;
        if let Some(m) = &flags.mesh {
            self.origins.set(&key!["surface", "mesh"], Origin::Flag("--mesh"));
            return Ok(SurfaceKind::MeshFile(m.clone()));
        }
        if let Some(d) = &flags.dem {
            self.origins.set(&key!["surface", "dem"], Origin::Flag("--dem"));
            return Ok(SurfaceKind::Dem(DemFile {
                path: d.clone(),
                embedded: None,
            }));
        }
        let given = [s.dem.is_some(), s.mesh.is_some(), s.shape.is_some()]
            .iter()
            .filter(|&&b| b)
            .count();
        if given > 1 {
            return Err(self.error(&key!["surface"], "give only one of dem, mesh or shape"));
        }
        if let Some(m) = &s.mesh {
            return Ok(SurfaceKind::MeshFile(scene.source.resolve(m)));
        }
        if let Some(kind) = s.shape {
            return self.shape(kind).map(SurfaceKind::Shape);
        }
        match &s.dem {
            Some(d) => Ok(SurfaceKind::Dem(DemFile {
                embedded: (scene.source.origin == SceneOrigin::EmbeddedDefault && d == Path::new(DEFAULT_SCENE_DEM_PATH))
                    .then_some(DEFAULT_SCENE_DEM),
                path: match scene.source.origin {
                    SceneOrigin::EmbeddedDefault => d.clone(),
                    _ => scene.source.resolve(d),
                },
            })),
            None => Err(self.error(
                &key!["surface"],
                "the scene names no surface: set surface.dem, surface.mesh or surface.shape (or pass --dem/--mesh FILE)",
            )),
        }
    }

    /// A generated shape's radii and segments.
    fn shape(&self, kind: crate::model::ShapeKind) -> Result<ShapeSettings> {
        let s = &self.scene.spec.surface;
        let [nu, nv] = s.segments.unwrap_or([192, 96]);
        if !(3..=8192).contains(&nu) || !(2..=8192).contains(&nv) {
            return Err(self.error(
                &key!["surface", "segments"],
                "segments must be within 3..8192 around and 2..8192 along",
            ));
        }
        let radius = self.number(
            &key!["surface", "radius"],
            s.radius.unwrap_or(1.0),
            f64::from(f32::MIN_POSITIVE)..=1e30,
            "a positive radius in metres (up to 1e30)",
        )?;
        let minor_radius = self.number(
            &key!["surface", "minor_radius"],
            s.minor_radius.unwrap_or(0.35),
            f64::from(f32::MIN_POSITIVE)..=1e30,
            "a positive radius in metres (up to 1e30)",
        )?;
        Ok(ShapeSettings {
            kind,
            radius,
            minor_radius,
            segments: [nu, nv],
        })
    }

    /// `[surface]`: the surface and how it is read.
    fn surface(&mut self, quality: Quality) -> Result<SurfaceSettings> {
        let (scene, flags) = (self.scene, self.flags);
        let s = &scene.spec.surface;
        let kind = self.surface_kind()?;
        let at = |k: &str| key!["surface", k];
        let exaggeration = self
            .pick(
                &at("exaggeration"),
                flags.exaggeration,
                "--exaggeration",
                s.exaggeration,
            )
            .unwrap_or(1.0);
        let exaggeration = self.number(
            &at("exaggeration"),
            exaggeration,
            0.0..=MAX_EXAGGERATION,
            &format!("a number within 0..{MAX_EXAGGERATION}"),
        )?;
        let cell_size = self.pick(
            &at("cell_size"),
            flags.cell_size.map(|c| (c, c)),
            "--cell-size",
            s.cell_size.map(|c| c.pair()),
        );
        if let Some((dx, dy)) = cell_size {
            let (lo, hi) = CELL_RANGE_M;
            if ![dx, dy].iter().all(|c| c.is_finite() && (lo..=hi).contains(c)) {
                return Err(self.error(
                    &at("cell_size"),
                    format!("cells of {dx:e} x {dy:e} m are outside {lo:e} .. {hi:e} m"),
                ));
            }
        }
        let elevation_scale = self.pick(
            &at("elevation_scale"),
            flags.elevation_scale,
            "--elevation-scale",
            s.elevation_scale,
        );
        if let Some(v) = elevation_scale {
            self.number(
                &at("elevation_scale"),
                v,
                f64::MIN_POSITIVE..=1e12,
                "a positive number of metres per level",
            )?;
        }
        for (name, v) in [("elevation_offset", s.elevation_offset), ("nodata", s.nodata)] {
            if let Some(v) = v {
                self.number(&at(name), v, f64::MIN..=f64::MAX, "a finite number")?;
            }
        }
        let crs_text = self.pick(&at("crs"), flags.crs.clone(), "crs", s.crs.clone());
        let crs = match crs_text {
            Some(c) => Some(Crs::from_user(&c).map_err(|m| self.error(&at("crs"), m))?),
            None => None,
        };
        let crease_angle = self.number(
            &at("crease_angle"),
            s.crease_angle.unwrap_or(60.0),
            0.0..=180.0,
            "an angle within 0..180 degrees",
        )?;
        let frames = self.pick(&at("frames"), flags.frames, "--tangent-frames", s.frames);
        let frames = match (&kind, frames) {
            (SurfaceKind::MeshFile(_), Some(FrameMethod::Analytic)) => {
                return Err(self.error(
                    &at("frames"),
                    "analytic frames exist only for DEMs and generated shapes; use mikktspace or mitsuba",
                ))
            }
            (SurfaceKind::Dem(_), Some(FrameMethod::Mikktspace)) => {
                return Err(self.error(&at("frames"), "DEMs use analytic (default) or mitsuba frames"))
            }
            (_, Some(f)) => Chosen::given(f),
            (SurfaceKind::MeshFile(_), None) => Chosen::default(FrameMethod::Mikktspace),
            (_, None) => Chosen::default(FrameMethod::Analytic),
        };
        if let Some(n) = s.mesh_resolution {
            if !(2..=1 << 16).contains(&n) {
                return Err(self.error(
                    &at("mesh_resolution"),
                    format!("must be within 2..65536 vertices, got {n}"),
                ));
            }
        }
        let level = self.pick(&at("level"), flags.dem_level, "--dem-level", s.level);
        let level = match level {
            Some(l) => Chosen::given(l),
            // exact quality reads the DEM at full resolution unless a level is given;
            // exports read the surface itself
            None if quality.full_resolution(false) => {
                self.origins.set(&at("level"), Origin::Planner(quality));
                Chosen::default(DemLevel::Level(0))
            }
            None if flags.purpose == Purpose::Export => Chosen::default(DemLevel::Level(0)),
            None => Chosen::default(DemLevel::Auto),
        };
        let window = self.pick(&at("window"), flags.window, "--window", s.window);
        if let Some(w) = window {
            if !w.iter().all(|x| x.is_finite()) || w[0] >= w[2] || w[1] >= w[3] {
                return Err(self.error(
                    &at("window"),
                    format!("{w:?}: needs finite [west, south, east, north] with west < east and south < north"),
                ));
            }
        }
        Ok(SurfaceSettings {
            kind,
            exaggeration,
            cell_size,
            elevation_scale,
            elevation_offset: s.elevation_offset,
            nodata: s.nodata,
            crs,
            projection: s.projection.unwrap_or_default(),
            crease_angle,
            frames,
            mesh_resolution: s.mesh_resolution,
            level,
            window,
        })
    }

    /// `[perturbation]`.
    fn maps(&mut self) -> Result<MapSettings> {
        let p = &self.scene.spec.perturbation;
        let derivative = self
            .pick(
                &key!["perturbation", "derivative"],
                self.flags.derivative,
                "--derivative",
                p.derivative,
            )
            .unwrap_or_default();
        let texels = Chosen::or(p.texels_per_sigma, 6.0);
        self.number(
            &key!["perturbation", "texels_per_sigma"],
            texels.value,
            1.0..=1024.0,
            "at least 1 (and at most 1024)",
        )?;
        let max_texels = p.max_texels.unwrap_or(4096);
        if !(4..=1 << 16).contains(&max_texels) {
            return Err(self.error(
                &key!["perturbation", "max_texels"],
                format!("must be within 4..65536 texels, got {max_texels}"),
            ));
        }
        Ok(MapSettings {
            derivative,
            texels_per_sigma: texels,
            max_texels,
            footprint: 0.0,
            spread: true,
        })
    }

    /// `[camera]`, defaults following the surface: a DEM in plan view, a mesh from a
    /// three-quarter perspective.
    fn camera(&mut self, mesh: bool) -> Result<CameraSettings> {
        let (scene, flags) = (self.scene, self.flags);
        let c = &scene.spec.camera;
        let at = |k: &str| key!["camera", k];
        let default = if mesh {
            ProjectionKind::Perspective
        } else {
            ProjectionKind::Orthographic
        };
        // --view frames the view it names over the scene's camera (its eye, target and
        // view height dropped)
        let view = flags.view.unwrap_or_default();
        let projection = self
            .pick(&at("projection"), view.projection, "--view", c.projection)
            .unwrap_or(default);
        let perspective = projection == ProjectionKind::Perspective;
        let scene_angle = |a: Option<f32>| a.map(f64::from);
        let azimuth = self
            .pick(&at("azimuth"), view.azimuth, "--view", scene_angle(c.azimuth))
            .map_or(if mesh { 160.0 } else { 180.0 }, |a| a as f32);
        let elevation = self
            .pick(&at("elevation"), view.elevation, "--view", scene_angle(c.elevation))
            .map(|e| e as f32);
        let elevation = elevation.unwrap_or(if mesh {
            20.0
        } else if perspective {
            35.0
        } else {
            90.0
        });
        let fov = c.fov.unwrap_or(35.0);
        if !(fov > 0.0 && fov < 179.0) {
            return Err(self.error(
                &at("fov"),
                format!("field of view must be within 0..179 degrees, got {fov}"),
            ));
        }
        // a DEM seen straight down is a map: its extent fills the image (gdaldem's and
        // every GIS's convention); other views keep a little space around the surface
        let plan = !mesh && !perspective && elevation.abs() > 89.0;
        let margin = c.margin.unwrap_or(if plan { 0.0 } else { 0.02 });
        self.number(&at("azimuth"), azimuth, -1e6..=1e6, "a finite angle in degrees")?;
        self.number(&at("elevation"), elevation, -90.0..=90.0, "within -90..90 degrees")?;
        self.number(
            &at("margin"),
            margin,
            0.0..=10.0,
            "a fraction of the framed size within 0..10",
        )?;
        if let Some(vh) = c.view_height {
            self.number(
                &at("view_height"),
                vh,
                f64::from(f32::MIN_POSITIVE)..=1e30,
                "a positive finite height",
            )?;
        }
        let point = |name: &str, v: Option<[f32; 3]>| -> Result<Option<Vec3>> {
            v.map(|v| self.vector(&at(name), v, -1e30..=1e30, "finite numbers"))
                .transpose()
        };
        let (eye, target, up) = (point("eye", c.eye)?, point("target", c.target)?, point("up", c.up)?);
        let eye_target = match (eye, target) {
            _ if flags.view.is_some() => None,
            (Some(e), Some(t)) if (e - t).length_squared() == 0.0 => {
                return Err(self.error(&at("eye"), "eye and target must differ"))
            }
            (Some(e), Some(t)) => Some((e, t)),
            (None, None) => None,
            (Some(_), None) => return Err(self.error(&at("eye"), "an eye needs a target to look at")),
            (None, Some(_)) => return Err(self.error(&at("target"), "a target needs an eye to look from")),
        };
        if up.is_some_and(|u| u.length_squared() == 0.0) {
            return Err(self.error(&at("up"), "must be a non-zero vector"));
        }
        Ok(CameraSettings {
            projection,
            azimuth,
            elevation,
            fov,
            margin,
            eye_target,
            up,
            view_height: if flags.view.is_some() { None } else { c.view_height },
        })
    }

    /// `[output]` and `[legend]`: the image's path, size, samples, content and legend.
    fn output(&mut self, mesh: bool) -> Result<OutputSettings> {
        let (scene, flags) = (self.scene, self.flags);
        let o = &scene.spec.output;
        let given_size = self.pick(
            &key!["output", "size"],
            flags.size,
            "--size",
            o.size.map(|[w, h]| (w, h)),
        );
        let size = given_size.unwrap_or((1024, 0));
        let (w, h) = size;
        if w == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(self.error(
                &key!["output", "size"],
                format!("image size {w} x {h} must be within 1..{MAX_IMAGE_SIDE} per side"),
            ));
        }
        let supersample = self.pick(
            &key!["output", "supersample"],
            flags.supersample,
            "--supersample",
            o.supersample,
        );
        if let Some(n) = supersample {
            if !(1..=MAX_SUPERSAMPLE).contains(&n) {
                return Err(self.error(
                    &key!["output", "supersample"],
                    format!("must be within 1..{MAX_SUPERSAMPLE}, got {n}"),
                ));
            }
        }
        let aov = self
            .pick(&key!["output", "aov"], flags.aov, "--aov", o.aov)
            .unwrap_or_default();
        let path = self.pick(&key!["output", "path"], flags.output.clone(), "-o", o.path.clone());
        let path = path.unwrap_or_else(|| {
            let suffix = if aov == Aov::Normal { "_normal.exr" } else { ".png" };
            PathBuf::from("out").join(format!("{}{suffix}", scene.source.name))
        });
        let on_grid = !mesh && crate::output::kind_for(&path)? == crate::output::ImageKind::GeoTiff;
        let legend = self
            .pick(
                &key!["legend", "place"],
                flags.legend,
                "--legend",
                scene.spec.legend.place,
            )
            .unwrap_or(if mesh { LegendPlace::None } else { LegendPlace::Right });
        let spots = self.pick(
            &key!["output", "spots"],
            flags.spots.clone(),
            "--spots",
            o.spots.clone(),
        );
        if let Some(p) = &spots {
            let ext = p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
            if !matches!(ext.as_deref(), Some("geojson" | "json")) {
                return Err(self.error(
                    &key!["output", "spots"],
                    format!(
                        "{}: the spot list is GeoJSON: give a .geojson (or .json) file",
                        p.display()
                    ),
                ));
            }
            if p == &path {
                return Err(self.error(&key!["output", "spots"], "is the image's own path".to_string()));
            }
        }
        let scene_contrast = match &o.contrast {
            None => None,
            Some(c) => Some(
                match c {
                    crate::scene::spec::ContrastSpec::Name(n) => crate::display::Contrast::parse(n),
                    crate::scene::spec::ContrastSpec::Gain(g) => crate::display::Contrast::gain(*g),
                }
                .map_err(|m| self.error(&key!["output", "contrast"], m))?,
            ),
        };
        let contrast = self
            .pick(
                &key!["output", "contrast"],
                flags.contrast,
                "--contrast",
                scene_contrast,
            )
            .unwrap_or_default();
        Ok(OutputSettings {
            spots,
            contrast,
            path,
            size,
            supersample: Chosen::or(supersample, 1),
            refine: None,
            aov,
            legend,
            dem_grid: on_grid.then_some(DemGridRequest { within: given_size }),
        })
    }
}
