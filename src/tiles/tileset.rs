//! [`TileSet`]: what every tile of one pyramid shares, fixed once, and the tiles.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use glam::{DVec2, Vec3};

use super::dem::{default_zooms, dem_geometry, from_wgs84, hf_level, lonlat_bounds, DemGeometry};
use super::pyramid::{self, Scheme, TileId, TileRange};
use crate::colormap::ColorMap;
use crate::data::Field;
use crate::error::{Error, Result};
use crate::model::{LegendPlace, Named};
use crate::pipeline::LayerKey;
use crate::raster::level::{LevelChoice, MAX_LEVEL};
use crate::raster::{Raster, ReadOptions};
use crate::settings::{Chosen, Origin, Settings, SurfaceKind};
use crate::shade::{ColorRule, Lighting, Material};
use crate::surface::{HeightField, Source, Surface};

crate::named_enum! {
    /// Which tile scheme a pyramid is asked for (`--scheme`).
    pub enum SchemeKind ("tile scheme") {
        /// Web Mercator XYZ tiles (EPSG:3857), what web maps show: needs a georeference.
        Mercator = "mercator",
        /// The DEM's own grid (a pixel is one cell at the deepest zoom), for any DEM.
        Grid = "grid",
    }
}

/// What a pyramid is asked for.
#[derive(Clone, Debug)]
pub struct TileOptions {
    /// Tile side, pixels: 256 or 512.
    pub tile_size: u32,
    /// Zoom levels `(min, max)`; `None`: from the zoom at which the DEM fits one tile to
    /// the zoom whose pixels are its cells.
    pub zoom: Option<(u8, u8)>,
    /// The scheme; `None`: Web Mercator for a georeferenced DEM, else its own grid.
    pub scheme: Option<SchemeKind>,
    /// Samples per pixel along each axis (1..8); `None`: each zoom's quality plan
    /// decides ([`crate::tiles::ZoomPlan`]).
    pub supersample: Option<u32>,
    /// Most tiles the pyramid may have.
    pub max_tiles: u64,
}

impl Default for TileOptions {
    fn default() -> Self {
        TileOptions {
            tile_size: 256,
            zoom: None,
            scheme: None,
            supersample: None,
            max_tiles: pyramid::DEFAULT_MAX_TILES,
        }
    }
}

/// What writing one tile did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TileOutcome {
    /// The tile was rendered and written.
    Written,
    /// The tile was there already (a resumed run) and was left alone.
    Kept,
    /// No sample of the tile falls on the terrain: nothing was written (web maps show
    /// a missing tile as empty).
    Empty,
}

/// Time spent in each stage of the tiles rendered so far, summed over every thread
/// (CPU seconds of the thread that ran the stage, `budget::ThreadCpu`, not wall time):
/// where a pyramid's time goes.
#[derive(Debug, Default)]
pub struct StageTimes {
    nanos: [std::sync::atomic::AtomicU64; 5],
}

/// The stages [`StageTimes`] counts, in pipeline order.
pub const STAGES: [&str; 5] = ["project", "read", "spots", "shade", "encode"];

impl StageTimes {
    /// Adds `d` to stage `k` (an index into [`STAGES`]).
    pub fn add(&self, k: usize, d: std::time::Duration) {
        self.nanos[k].fetch_add(d.as_nanos() as u64, std::sync::atomic::Ordering::Relaxed);
    }

    /// Each stage's name and summed time, seconds.
    pub fn seconds(&self) -> Vec<(&'static str, f64)> {
        STAGES
            .iter()
            .zip(&self.nanos)
            .map(|(n, t)| (*n, t.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9))
            .collect()
    }
}

/// One layer as tiles shade it.
pub(super) struct TileLayer {
    /// Its spots, mapping, the bounds the mapping found over the whole DEM, and gain.
    pub key: LayerKey,
    /// Its data.
    pub field: Field,
}

/// The data-driven colour as tiles shade it.
pub(super) struct TileColor {
    /// Its data.
    pub field: Field,
    /// Data value to colour-map t, with the bounds found over the whole DEM.
    pub rule: ColorRule,
    /// The colour map.
    pub map: ColorMap,
}

/// One pyramid: the scene fixed once for all its tiles ([`TileSet::open`]), its zooms
/// and scheme; [`TileSet::render`] renders any tile of it.
pub struct TileSet {
    /// The tile scheme.
    pub scheme: Scheme,
    /// Tile side, pixels.
    pub tile_size: u32,
    /// Samples per pixel along each axis given (`--supersample`); `None`: each zoom's
    /// plan decides ([`TileSet::zoom_plan`]).
    pub supersample: Option<u32>,
    /// Zoom levels `(min, max)`.
    pub zooms: (u8, u8),
    /// The scene's name (the page's title).
    pub name: String,
    /// The DEM's extent as longitude/latitude `[west, south, east, north]` (Web Mercator
    /// pyramids only).
    pub bounds_lonlat: Option<[f64; 4]>,
    /// The legend, drawn once (`None` where the scene has none).
    pub legend: Option<crate::legend::Panel>,
    /// Lines for `-v`: what was fixed, and how.
    pub notes: Vec<String>,
    /// Lines printed without `-v`: layers whose spots no zoom shows, sigmas too close.
    pub warnings: Vec<String>,
    /// Every spot on the DEM with the value it shows (a GeoJSON FeatureCollection,
    /// [`crate::spot_list`]): `spots.geojson` beside the tiles, the page's hover.
    pub spot_list: serde_json::Value,
    /// Where `--spots` (or `output.spots`) asks for that list too.
    pub spots_path: Option<std::path::PathBuf>,
    /// Where the tiles' time went, stage by stage.
    pub times: StageTimes,
    pub(super) dem: DemGeometry,
    pub(super) layers: Vec<TileLayer>,
    pub(super) color: Option<TileColor>,
    pub(super) material: Material,
    /// The lights in world space.
    pub(super) lighting: Lighting,
    /// Unit vector to the eye (straight up).
    pub(super) eye: Vec3,
    /// The relief contrast curve every tile goes through, measured once on the DEM
    /// (every zoom and tile the same: the pyramid stays seamless).
    pub(super) tone: Option<crate::display::Tone>,
    /// The whole DEM at a coarse level: made-up fields and rasters read their UV on it.
    pub(super) surface: Surface,
    /// Whole levels already read, for DEMs read whole.
    levels: Mutex<HashMap<u32, Arc<Raster>>>,
    /// Each zoom's projection lattice step, once decided ([`TileSet::lattice_step`]).
    pub(super) lattice_steps: Mutex<HashMap<u8, u64>>,
    /// Each zoom's shading plan, once decided ([`TileSet::zoom_plan`]).
    pub(super) zoom_plans: Mutex<HashMap<u8, super::zoom_plan::ZoomPlan>>,
    /// The quality level the zoom plans are made for.
    pub(super) quality: crate::model::Quality,
    /// The layers as the plans see them (sigmas, relief, gain, truncation).
    pub(super) layer_settings: Vec<crate::settings::LayerSettings>,
    /// Texels per sigma the scene or a flag gives, which every plan keeps.
    pub(super) texels_per_sigma_given: Option<f64>,
}

/// Ground metres per tile pixel at zoom `z`: Web Mercator's at the DEM's middle
/// latitude, or the DEM grid's (one cell a pixel at its native zoom).
pub(crate) fn metres_per_pixel(
    scheme: Scheme,
    dem: &DemGeometry,
    bounds_lonlat: Option<[f64; 4]>,
    z: u8,
    tile_size: u32,
) -> f64 {
    match scheme {
        Scheme::Mercator => {
            let lat = bounds_lonlat.map_or(0.0, |b| 0.5 * (b[1] + b[3]));
            2.0 * std::f64::consts::PI * 6_378_137.0 * lat.to_radians().cos()
                / (f64::from(tile_size) * 2f64.powi(i32::from(z)))
        }
        Scheme::Grid { native } => dem.cell_m.0.max(dem.cell_m.1) * 2f64.powi(i32::from(native) - i32::from(z)),
    }
}

/// For `-v`, the zoom from which each layer's spots read (sigma of at least
/// [`crate::pipeline::readability::MIN_SIGMA_PX`] pixels); the warnings for layers no
/// zoom of the pyramid shows, and for sigmas too close to tell apart.
fn readable_zooms(
    settings: &Settings,
    scheme: Scheme,
    dem: &DemGeometry,
    bounds_lonlat: Option<[f64; 4]>,
    zooms: (u8, u8),
    tile_size: u32,
    notes: &mut Vec<String>,
) -> Vec<String> {
    use crate::pipeline::readability::{close_sigmas, MIN_SIGMA_PX};
    let layers = settings.layer_list();
    let mut warnings = Vec::new();
    for l in layers {
        let px = |z: u8| l.spots.sigma / metres_per_pixel(scheme, dem, bounds_lonlat, z, tile_size);
        let first = (zooms.0..=zooms.1).find(|&z| px(z) >= MIN_SIGMA_PX);
        let per_zoom: Vec<String> = (zooms.0..=zooms.1).map(|z| format!("{z}: {:.1}", px(z))).collect();
        notes.push(format!(
            "layer {:?}: sigma {} m is, in pixels by zoom, {}",
            l.name,
            crate::numbers::rounded(l.spots.sigma, 4),
            per_zoom.join(", ")
        ));
        if first.is_none() {
            let need = (zooms.1..=30).find(|&z| px(z) >= MIN_SIGMA_PX).unwrap_or(30);
            warnings.push(format!(
                "layer {:?}: its spots (sigma {} m) are {:.2} px at zoom {}, the deepest asked for, too small to read: they read from zoom {need} (--zoom {}-{need}), or give it a sigma of at least {:.0} m",
                l.name,
                crate::numbers::rounded(l.spots.sigma, 4),
                px(zooms.1),
                zooms.1,
                zooms.0,
                MIN_SIGMA_PX * metres_per_pixel(scheme, dem, bounds_lonlat, zooms.1, tile_size)
            ));
        }
    }
    warnings.extend(close_sigmas(layers));
    warnings
}

/// Side of the whole-DEM render [`TileSet::open`] fixes the scene from, pixels.
const PLAN_SIDE: u32 = 512;

/// Most texels a side of the whole-DEM pass's layer grids, whose data samples give each
/// mapping its bounds.
const PLAN_TEXELS: usize = 1024;

impl TileSet {
    /// Loads the settings' DEM and fixes what every tile shares: the layers' sigmas and
    /// truncation, each mapping's bounds over the whole DEM (from the level a
    /// [`PLAN_SIDE`]-pixel render reads), the colour's, the lights; the scheme, zooms and
    /// legend. Refuses what tiles cannot show (a mesh, a DEM with no place on the Earth
    /// for Web Mercator, data-driven ka/kd/ks/n/Os, an oblique camera) and a pyramid of
    /// more than `opts.max_tiles` tiles.
    pub fn open(settings: &Settings, opts: &TileOptions) -> Result<TileSet> {
        if opts.tile_size != 256 && opts.tile_size != 512 {
            return Err(Error::Usage(format!(
                "--tile-size {}: tiles are 256 or 512 pixels",
                opts.tile_size
            )));
        }
        if let Some(n) = opts.supersample.filter(|n| !(1..=8).contains(n)) {
            return Err(Error::Usage(format!(
                "--supersample {n}: must be within 1..8 for tiles"
            )));
        }
        if settings.surface.window.is_some() {
            return Err(settings.error_at(
                &crate::key!["surface", "window"],
                "a tile pyramid covers the whole DEM (its zooms pick the cells each tile reads)",
            ));
        }
        // the plan kernel shades every tile, in the heightfield's own frames
        if settings.dem_renderer != crate::image::DemRenderer::Auto {
            return Err(Error::Usage(format!(
                "--dem-renderer {}: map tiles are shaded by the plan kernel alone (the other renderers are for comparing plan views: drape render)",
                settings.dem_renderer.name()
            )));
        }
        let frames = settings.surface.frames;
        if frames.given && frames.value != crate::surface::tangent::FrameMethod::Analytic {
            return Err(Error::Usage(format!(
                "--tangent-frames {}: map tiles are of a DEM, shaded in its analytic frames (the others are for meshes)",
                frames.value.name()
            )));
        }
        let (path, embedded) = match &settings.surface.kind {
            SurfaceKind::Dem(d) => (d.path.clone(), d.embedded),
            SurfaceKind::MeshFile(p) => {
                return Err(Error::input(
                    p,
                    "is a mesh: map tiles are plan views of a DEM (a surface z(x, y)); use drape render for meshes",
                ))
            }
            SurfaceKind::Shape(k) => {
                return Err(settings.error_at(
                    &crate::key!["surface", "shape"],
                    format!("{:?} is a generated mesh: map tiles are plan views of a DEM", k.kind),
                ))
            }
        };
        // the whole-DEM pass: a PLAN_SIDE-pixel plan view at one sample a pixel (the
        // level a --dem-level flag fixes is for images, not this pass); it needs the
        // mappings' bounds, not maps for every spot: at most PLAN_TEXELS texels a side
        let mut global = settings.clone();
        global.output.size = (PLAN_SIDE, 0);
        global.output.supersample = Chosen::given(1);
        if matches!(
            settings.origins.of(&settings.scene, &crate::key!["surface", "level"]),
            Origin::Flag(_)
        ) {
            global.surface.level = Chosen::default(crate::raster::level::DemLevel::Auto);
        }
        global.maps.max_texels = global.maps.max_texels.min(PLAN_TEXELS);
        let prepared = crate::pipeline::build(global)?;
        let Source::HeightField(hf) = &prepared.surface.source else {
            return Err(Error::Internal("a DEM gave no heightfield".into()));
        };
        let shading = &prepared.shading;
        if shading.vary.is_some() || shading.specular_color.is_some() {
            return Err(settings.error_at(
                &crate::key!["material", "vary"],
                "map tiles do not yet drive ka, kd, ks, n, roughness or Os from data; drape render does",
            ));
        }
        let down = prepared.camera.forward;
        if down.y > -0.999_999 {
            return Err(settings.error_at(
                &crate::key!["camera"],
                "map tiles are plan views: the camera must look straight down (camera.elevation = 90)",
            ));
        }
        let dem = dem_geometry(settings, hf, &path, embedded)?;
        let scheme = match (opts.scheme, dem.referenced) {
            (Some(SchemeKind::Mercator), false) => {
                return Err(Error::input(
                    &path,
                    "has no georeference, so it has no place in Web Mercator: use --scheme grid (tiles of its own grid), or give it a georeference",
                ))
            }
            (Some(SchemeKind::Grid), _) | (None, false) => Scheme::Grid {
                native: pyramid::grid_native_zoom(dem.cells, opts.tile_size),
            },
            (Some(SchemeKind::Mercator), true) | (None, true) => Scheme::Mercator,
        };
        let mut notes = Vec::new();
        let bounds_lonlat = match scheme {
            Scheme::Mercator => Some(lonlat_bounds(settings, hf, &dem, &mut notes)?),
            Scheme::Grid { .. } => None,
        };
        let mut dem = dem;
        if scheme == Scheme::Mercator {
            dem.from_wgs84 = from_wgs84(settings, hf)?;
        }
        let zooms = opts
            .zoom
            .unwrap_or_else(|| default_zooms(scheme, &dem, bounds_lonlat, opts.tile_size));
        let mut layers = Vec::new();
        for i in 0..prepared.settings.layer_list().len() {
            let (field, _) = crate::pipeline::layer_field(&prepared.settings, &prepared.surface, i)?;
            let key = prepared.keys[i].clone();
            notes.push(format!(
                "layer {:?}: sigma {} m, truncated at {} sigma, data {} .. {}{} over the whole DEM (level {} of it) for every tile",
                key.name,
                crate::numbers::rounded(key.spots.sigma, 4),
                key.spots.truncate,
                crate::numbers::rounded(key.stats.lo, 4),
                crate::numbers::rounded(key.stats.hi, 4),
                if key.units.is_empty() { String::new() } else { format!(" {}", key.units) },
                hf_level(hf, &dem)
            ));
            layers.push(TileLayer { key, field });
        }
        let color = match (
            &shading.color,
            crate::pipeline::color_data_field(&prepared.settings, &prepared.surface)?,
        ) {
            (Some(c), Some(field)) => Some(TileColor {
                field,
                rule: c
                    .rule
                    .ok_or_else(|| Error::Internal("a data colour without its rule".into()))?,
                map: c.map.clone(),
            }),
            _ => None,
        };
        let legend = match prepared.settings.output.legend {
            LegendPlace::None => None,
            _ => crate::legend::legend_of(crate::legend::LegendInputs {
                place: LegendPlace::Right,
                camera: &prepared.camera,
                bounds: prepared.surface.bounds(),
                keys: &prepared.keys,
                shading,
                georeferenced: false,
                exaggeration: prepared.surface.exaggeration(),
                tone: prepared.tone.as_ref(),
            })
            .map(|mut l| {
                // sized to its content, sigma per zoom
                let scales = (zooms.0..=zooms.1)
                    .map(|z| {
                        (
                            z,
                            1.0 / metres_per_pixel(scheme, &dem, bounds_lonlat, z, opts.tile_size),
                        )
                    })
                    .collect();
                crate::legend::at_zooms(&mut l, scales, shading);
                crate::legend::draw(&l, (0, 0))
            })
            .transpose()?,
        };
        let place = crate::spot_list::MapPlace::of(&prepared.settings, &prepared.surface)?;
        let (listed, unlisted) = listed_spots(&prepared.keys, &prepared.surface);
        notes.push(format!(
            "spots: {} listed (spots.geojson), each layer's values measured once on the whole DEM at level {}",
            listed.len(),
            hf_level(hf, &dem)
        ));
        let spot_list = crate::spot_list::feature_collection(&listed, &prepared.keys, &place);
        let mut warnings = readable_zooms(
            &prepared.settings,
            scheme,
            &dem,
            bounds_lonlat,
            zooms,
            opts.tile_size,
            &mut notes,
        );
        warnings.extend(unlisted);
        let set = TileSet {
            warnings,
            spot_list,
            spots_path: settings.output.spots.clone(),
            scheme,
            tile_size: opts.tile_size,
            supersample: opts.supersample,
            zooms,
            name: settings.scene.name.clone(),
            bounds_lonlat,
            legend,
            notes,
            times: StageTimes::default(),
            material: shading.material,
            lighting: shading.lighting_world(&prepared.camera),
            eye: prepared.camera.to_eye(Vec3::ZERO),
            tone: prepared.tone.clone(),
            layers,
            color,
            dem,
            surface: prepared.surface,
            levels: Mutex::new(HashMap::new()),
            lattice_steps: Mutex::new(HashMap::new()),
            zoom_plans: Mutex::new(HashMap::new()),
            quality: settings.quality,
            layer_settings: prepared.settings.layer_list().to_vec(),
            texels_per_sigma_given: settings
                .maps
                .texels_per_sigma
                .given
                .then_some(settings.maps.texels_per_sigma.value),
        };
        let count = set.tile_count();
        if count > opts.max_tiles {
            return Err(Error::Usage(format!(
                "zooms {}..{} of {} make {count} tiles of {} px, more than the limit of {}; narrow --zoom or pass --max-tiles {count}",
                zooms.0,
                zooms.1,
                path.display(),
                opts.tile_size,
                opts.max_tiles
            )));
        }
        Ok(set)
    }

    /// The layers' names, in the scene's order.
    pub fn layer_names(&self) -> Vec<String> {
        self.layers.iter().map(|l| l.key.name.clone()).collect()
    }

    /// The tiles of zoom `z` that touch the DEM.
    pub fn range(&self, z: u8) -> TileRange {
        match self.scheme {
            Scheme::Mercator => pyramid::mercator_tiles(z, self.bounds_lonlat.unwrap_or([0.0; 4])),
            Scheme::Grid { native } => pyramid::grid_tiles(z, native, self.tile_size, self.dem.cells),
        }
    }

    /// Every tile of the pyramid, zoom after zoom.
    pub fn tiles(&self) -> Vec<TileId> {
        (self.zooms.0..=self.zooms.1)
            .flat_map(|z| self.range(z).tiles().collect::<Vec<_>>())
            .collect()
    }

    /// Number of tiles over the pyramid's zooms.
    pub fn tile_count(&self) -> u64 {
        (self.zooms.0..=self.zooms.1).map(|z| self.range(z).count()).sum()
    }

    /// The DEM level zoom `z` reads: the coarsest whose cells are no larger than a
    /// sample (at the DEM's centre, for Web Mercator), keeping at least 2 x 2 cells.
    pub fn level_for_zoom(&self, z: u8) -> u32 {
        let ss = self.zoom_plan(z).samples as f64;
        let sample_cells = match self.scheme {
            Scheme::Grid { native } => pyramid::grid_pixel_cells(z, native) / ss,
            Scheme::Mercator => {
                let lat = self.bounds_lonlat.map_or(0.0, |b| 0.5 * (b[1] + b[3]));
                let ground = pyramid::mercator_pixel_m(z, self.tile_size) * lat.to_radians().cos() / ss;
                ground / self.dem.cell_m.0.min(self.dem.cell_m.1)
            }
        };
        let wanted = if sample_cells >= 2.0 {
            (sample_cells.log2().floor() as u32).min(MAX_LEVEL)
        } else {
            0
        };
        LevelChoice::Fixed(wanted).choose(self.dem.cells.0, self.dem.cells.1)
    }

    /// Level `l`'s cells `cols x rows` (level cell indices, within the level) as a
    /// heightfield with the pyramid's cell size and exaggeration: a window read alone
    /// from a georeferenced GeoTIFF, else cut from the whole level (read once).
    pub(super) fn read_cells(
        &self,
        l: u32,
        cols: std::ops::Range<usize>,
        rows: std::ops::Range<usize>,
    ) -> Result<HeightField> {
        let d = &self.dem;
        let f = 1usize << l;
        let (lg, (lw, lh)) = d.level(l);
        let cut = |r: &Raster, c0: usize, r0: usize| -> Result<HeightField> {
            let (c, w) = (cols.start - c0, cols.len());
            let (j, h) = (rows.start - r0, rows.len());
            if c + w > r.width || j + h > r.height {
                return Err(Error::Internal(format!(
                    "level {l} window {cols:?} x {rows:?} is outside the {} x {} cells read",
                    r.width, r.height
                )));
            }
            let values = crate::raster::crop(&r.values, r.width, c..c + w, j..j + h);
            let raster = Raster {
                width: w,
                height: h,
                values,
                georef: None,
                geokeys: None,
                factor: f,
                full_size: (w * f, h * f),
                file_size: d.cells,
                file_georef: None,
                prj: None,
                // the DEM's cells are metres (a DEM past single precision is refused)
                unit: 1.0,
            };
            Ok(HeightField::from_raster(
                raster,
                lg.dx * d.per_unit.0,
                lg.dy * d.per_unit.1,
                d.exaggeration as f64,
            ))
        };
        if d.windowed && cols.len() * rows.len() < lw * lh {
            // whole full-resolution cells, a quarter cell inside the window's edges, so
            // the reader's rounding picks exactly these level cells
            let g = &d.georef;
            let window = [
                g.west + ((cols.start * f) as f64 + 0.25) * g.dx,
                g.north - (((rows.end * f).min(d.cells.1)) as f64 - 0.25) * g.dy,
                g.west + (((cols.end * f).min(d.cells.0)) as f64 - 0.25) * g.dx,
                g.north - ((rows.start * f) as f64 + 0.25) * g.dy,
            ];
            let opts = ReadOptions {
                level: LevelChoice::Fixed(l),
                window: Some(window),
                ..d.read.clone()
            };
            let r = match d.embedded {
                Some(bytes) => crate::raster::read_raster_bytes_maybe_empty(&d.path, bytes, &opts)?,
                None => crate::raster::read_raster_maybe_empty(&d.path, &opts)?,
            };
            let at = r
                .georef
                .map(|rg| ((rg.west - lg.west) / lg.dx, (lg.north - rg.north) / lg.dy));
            let aligned = r.factor == f
                && at
                    .is_some_and(|(x, y)| (x - cols.start as f64).abs() < 1e-6 && (y - rows.start as f64).abs() < 1e-6);
            if aligned {
                return cut(&r, cols.start, rows.start);
            }
            // a reader that rounded otherwise: the whole level is always right
        }
        let whole = self.whole_level(l)?;
        cut(&whole, 0, 0)
    }

    /// Level `l` of the whole DEM, read once and kept.
    fn whole_level(&self, l: u32) -> Result<Arc<Raster>> {
        if let Some(r) = self.levels.lock().unwrap_or_else(|e| e.into_inner()).get(&l) {
            return Ok(r.clone());
        }
        let d = &self.dem;
        let opts = ReadOptions {
            level: LevelChoice::Fixed(l),
            window: None,
            ..d.read.clone()
        };
        let r = Arc::new(match d.embedded {
            Some(bytes) => crate::raster::read_raster_bytes(&d.path, bytes, &opts)?,
            None => crate::raster::read_raster(&d.path, &opts)?,
        });
        if r.factor != 1 << l {
            return Err(Error::Internal(format!(
                "level {l} of {} read as 1/{}",
                d.path.display(),
                r.factor
            )));
        }
        self.levels
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(l, r.clone());
        Ok(r)
    }

    /// Where tile `id` goes under `dir`: `dir/z/x/y.png`, a column past the world's last
    /// (east of the antimeridian) at its wrapped column.
    pub fn tile_path(dir: &Path, id: TileId) -> PathBuf {
        let columns = 1u64 << id.z.min(pyramid::MAX_ZOOM);
        dir.join(id.z.to_string())
            .join((id.x as u64 % columns).to_string())
            .join(format!("{}.png", id.y))
    }

    /// Renders tile `id` and writes it to [`TileSet::tile_path`] under `dir` (a
    /// temporary name, then renamed: a reader never sees half a tile); with `resume`, a
    /// tile already there is kept. A tile with no terrain is not written.
    pub fn write_tile(&self, dir: &Path, id: TileId, resume: bool) -> Result<TileOutcome> {
        let path = Self::tile_path(dir, id);
        if resume && complete_png(&path) {
            return Ok(TileOutcome::Kept);
        }
        let rgba = self.render(id)?;
        if rgba.chunks_exact(4).all(|p| p[3] == 0) {
            return Ok(TileOutcome::Empty);
        }
        let t = crate::budget::ThreadCpu::start();
        crate::output::write_rgba8(&path, &rgba, self.tile_size, self.tile_size, None)?;
        self.times.add(4, t.elapsed());
        Ok(TileOutcome::Written)
    }

    /// Removes the temporary files (`.Y.png.tmp-PID`) that a writer killed mid-tile left
    /// in `dir`'s tile folders, and returns how many: only while no other writer is at
    /// work on `dir` (at the end of a run). They never look like tiles to a reader.
    pub fn remove_temporaries(&self, dir: &Path) -> Result<usize> {
        let mut removed = 0;
        for z in self.zooms.0..=self.zooms.1 {
            let zdir = dir.join(z.to_string());
            let Ok(columns) = std::fs::read_dir(&zdir) else {
                continue;
            };
            for col in columns.flatten() {
                let Ok(files) = std::fs::read_dir(col.path()) else {
                    continue;
                };
                for f in files.flatten() {
                    let name = f.file_name().to_string_lossy().into_owned();
                    if name.starts_with('.') && name.contains(".png.tmp-") {
                        std::fs::remove_file(f.path()).map_err(|e| Error::io(f.path(), e))?;
                        removed += 1;
                    }
                }
            }
        }
        Ok(removed)
    }

    /// Tile `id` as 8-bit sRGB RGBA, `tile_size`² pixels, row 0 at the top; alpha is the
    /// fraction of samples on the terrain.
    pub fn render(&self, id: TileId) -> Result<Vec<u8>> {
        let n = self.tile_size;
        let side = 1u64 << id.z.min(pyramid::MAX_ZOOM);
        // columns past the last are the world's again east of the antimeridian, where a
        // pyramid across it lists them ([`pyramid::mercator_tiles`])
        let wrapped = id.z <= pyramid::MAX_ZOOM && {
            let r = self.range(id.z);
            (r.x0..r.x1).contains(&id.x)
        };
        if id.z > pyramid::MAX_ZOOM
            || (self.scheme == Scheme::Mercator && ((id.x as u64 >= side && !wrapped) || id.y as u64 >= side))
        {
            return Err(Error::Usage(format!(
                "tile {id}: zoom {} has {side} x {side} tiles (0..{} each way), and the deepest zoom is {}",
                id.z,
                side - 1,
                pyramid::MAX_ZOOM
            )));
        }
        self.render_block(id.z, (id.x as u64 * n as u64, id.y as u64 * n as u64), (n, n))
    }
}

impl TileSet {
    /// World position (metres, the frame spots are placed in) of DEM georeference point
    /// `(x, y)`.
    #[inline]
    pub(super) fn world(&self, x: f64, y: f64) -> DVec2 {
        DVec2::new(x * self.dem.per_unit.0, -y * self.dem.per_unit.1)
    }
}

/// Most spots `spots.geojson` (and `--spots`) lists for a pyramid: past it the finest
/// layers' spots are left out, whole layers at a time (a list of millions is neither
/// read nor hovered, and its JSON took gigabytes: 14 M spots of a 40 m sigma over a
/// 600 km DEM ran out of 24 GB).
pub const MAX_LISTED_SPOTS: usize = 500_000;

/// The spots a pyramid lists (those centred on the DEM), the largest-sigma layers' first
/// up to [`MAX_LISTED_SPOTS`] in all, in the layers' order; and a warning for each layer
/// left out.
fn listed_spots(
    keys: &[LayerKey],
    surface: &crate::surface::Surface,
) -> (Vec<crate::spot_list::ListedSpot>, Vec<String>) {
    let lo = surface.spot_frame.anchor;
    let hi = lo + surface.uv_extent.as_dvec2();
    let counts: Vec<usize> = keys.iter().map(|k| k.spot_values.shown(lo, hi).count()).collect();
    let mut order: Vec<usize> = (0..keys.len()).collect();
    order.sort_by(|&a, &b| keys[b].spots.sigma.total_cmp(&keys[a].spots.sigma));
    let (mut keep, mut total) = (vec![false; keys.len()], 0usize);
    for i in order {
        if total + counts[i] <= MAX_LISTED_SPOTS {
            keep[i] = true;
            total += counts[i];
        }
    }
    let listed = keys
        .iter()
        .zip(&keep)
        .filter(|(_, &k)| k)
        .flat_map(|(k, _)| crate::spot_list::spots_in(std::slice::from_ref(k), lo, hi))
        .collect();
    let unlisted = keys
        .iter()
        .zip(&keep)
        .zip(&counts)
        .filter(|((_, &k), _)| !k)
        .map(|((k, _), n)| {
            format!(
                "layer {:?}: its {n} spots over the DEM are not listed in spots.geojson (it lists at most {MAX_LISTED_SPOTS}, the largest spots' layers first); a larger sigma lists them",
                k.name
            )
        })
        .collect();
    (listed, unlisted)
}

/// True when `path` is a whole PNG file: its signature first and its IEND chunk last (a
/// resumed run keeps such a tile; a 0-byte or cut-short one is written again).
pub fn complete_png(path: &Path) -> bool {
    use std::io::{Read as _, Seek as _, SeekFrom};
    const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    const IEND: [u8; 12] = [0, 0, 0, 0, b'I', b'E', b'N', b'D', 0xae, 0x42, 0x60, 0x82];
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let (mut head, mut tail) = ([0u8; 8], [0u8; 12]);
    f.read_exact(&mut head).is_ok()
        && head == SIGNATURE
        && f.seek(SeekFrom::End(-12)).is_ok()
        && f.read_exact(&mut tail).is_ok()
        && tail == IEND
}
