//! `drape._drape`: drape's Python bindings (PyO3). Renders scenes, DEM files and numpy
//! elevation arrays to numpy RGBA images, renders map tiles and reads the legend; the
//! Python package `drape` (beside this crate) wraps these with type hints and
//! `drape.dask`. Errors are `drape.DrapeError` with the messages the command line
//! prints. Rendering releases the GIL, so threads (and Dask workers) run in parallel.

use std::path::PathBuf;

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3, PyReadonlyArray2};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

use drape::pipeline::build;
use drape::render::Backend;
use drape::scene::LoadedScene;
use drape::settings::{Flags, Settings};
use drape::tiles::{SchemeKind, TileId, TileOptions, TileOutcome, TileSet};

// module `drape` (where the package exports it): a `DrapeError` raised in a Dask worker
// is pickled by that name and arrives in the caller as `drape.DrapeError` (as
// `_drape.DrapeError` it could not be unpickled: issue 33)
create_exception!(
    drape,
    DrapeError,
    PyException,
    "An error from drape: bad input (the message names the file or scene key and what is wrong) or a render that failed."
);

fn py_err(e: drape::Error) -> PyErr {
    DrapeError::new_err(e.to_string())
}

/// The settings a call asks for: the scene it names (a scene file, else a scene of
/// flags alone for a DEM given alone, else the embedded default: the command line's rule,
/// [`LoadedScene::for_command`]) with `flags` over it, checked as the command line's are.
fn settings(scene: Option<&PathBuf>, flags: &Flags) -> Result<Settings, drape::Error> {
    let s = LoadedScene::for_command(scene.map(PathBuf::as_path), flags.dem.as_deref(), None)?;
    Settings::resolve(&s, flags)
}

/// A named choice given as text (`backend="cpu"`), parsed as the command line parses it.
fn choice<T: drape::model::Named>(text: &str) -> Result<T, drape::Error> {
    T::parse_name(text).map_err(drape::Error::Usage)
}

/// `rgba` (`w x h` pixels, 4 bytes each) as a `(h, w, 4)` uint8 array.
fn image_array(py: Python<'_>, rgba: Vec<u8>, w: u32, h: u32) -> PyResult<Bound<'_, PyArray3<u8>>> {
    let a = Array3::from_shape_vec((h as usize, w as usize, 4), rgba)
        .map_err(|e| DrapeError::new_err(format!("internal: image shape: {e}")))?;
    Ok(a.into_pyarray(py))
}

/// Where a plan view's pixels lie: GDAL's geotransform of its pixel corners and its
/// CRS (`EPSG:n`, else a proj string; `None` when the DEM names none).
type Georef = ([f64; 6], Option<String>);

/// An 8-bit sRGB RGBA image, its size, and its georeference where it is a plan view of a
/// georeferenced DEM.
type Rendered = (Vec<u8>, u32, u32, Option<Georef>);

/// The georeference of `p`'s image ([`drape::plan_geotiff::geotags`]: what a GeoTIFF of
/// it would say), `None` for any view that is not a plan view of a georeferenced DEM.
fn georef_of(p: &drape::pipeline::Prepared) -> Option<Georef> {
    let tags = drape::plan_geotiff::geotags(p, std::path::Path::new("the image")).ok()?;
    let crs = tags
        .keys
        .as_ref()
        .and_then(|k| drape::raster::crs::Crs::from_geokeys(k).ok().flatten())
        .map(|c| c.epsg.map_or(c.proj4.clone(), |e| format!("EPSG:{e}")));
    Some((tags.transform, crs))
}

/// Builds and renders `settings` on `backend`, to 8-bit sRGB RGBA with its georeference.
fn render_rgba(settings: Settings, backend: Backend) -> Result<Rendered, drape::Error> {
    let p = build(settings)?;
    let mut r = drape::render::render(&p, backend)?;
    if let (drape::image::Aov::Shading, Some(tone)) = (p.settings.output.aov, &p.tone) {
        tone.apply_pixels(&mut r.image.pixels);
    }
    let mut rgba = vec![0u8; r.image.pixels.len() * 4];
    drape::output::rgba8_into(&r.image.pixels, p.settings.output.aov, &mut rgba);
    Ok((rgba, r.image.width, r.image.height, georef_of(&p)))
}

/// A rendered image for Python: the `(h, w, 4)` array, its geotransform and its CRS.
type PyRendered<'py> = (Bound<'py, PyArray3<u8>>, Option<[f64; 6]>, Option<String>);

/// `r` as a [`PyRendered`].
fn py_rendered(py: Python<'_>, r: Rendered) -> PyResult<PyRendered<'_>> {
    let (rgba, w, h, georef) = r;
    let (transform, crs) = match georef {
        Some((t, c)) => (Some(t), c),
        None => (None, None),
    };
    Ok((image_array(py, rgba, w, h)?, transform, crs))
}

/// The flags' output set to a GeoTIFF name when `on_dem_grid`, so that a plan view of a
/// georeferenced DEM is framed on the DEM's own grid (or an integer decimation of it,
/// within `size`), as `drape render -o OUT.tif` frames it; nothing is written there.
fn on_grid(flags: Flags, on_dem_grid: bool) -> Flags {
    Flags {
        output: on_dem_grid.then(|| PathBuf::from("on-the-dem-grid.tif")),
        ..flags
    }
}

/// The flags the keyword arguments ask for.
fn flags(dem: Option<PathBuf>, size: Option<(u32, u32)>, supersample: Option<u32>, no_layers: bool) -> Flags {
    Flags {
        dem,
        size,
        supersample,
        no_layers,
        ..Flags::default()
    }
}

/// The look keyword arguments, as the command line's flags (`--quality`, `--colormap`,
/// `--sun`, `--view`, `--layer`) take them.
#[derive(Default)]
struct Look {
    quality: Option<String>,
    colormap: Option<String>,
    sun: Option<Vec<(f64, f64)>>,
    view: Option<String>,
    layers: Option<Vec<String>>,
}

impl Look {
    /// These over `flags`, each parsed and checked as the command line's flag is (an
    /// error names the keyword).
    fn over(self, flags: Flags) -> Result<Flags, drape::Error> {
        use drape::settings::flags::{parse_sun, LayerFlag};
        let usage = |kw: &str, m: String| drape::Error::Usage(format!("{kw}=: {m}"));
        let quality = match &self.quality {
            Some(q) => Some(choice::<drape::model::Quality>(q)?),
            None => None,
        };
        let suns = self
            .sun
            .unwrap_or_default()
            .into_iter()
            .map(|(az, alt)| parse_sun(&format!("{az},{alt}")).map_err(|m| usage("sun", m)))
            .collect::<Result<Vec<_>, _>>()?;
        let view = match &self.view {
            Some(v) => Some(drape::settings::ViewFlag::parse(v).map_err(|m| usage("view", m))?),
            None => None,
        };
        let layers = self
            .layers
            .unwrap_or_default()
            .iter()
            .map(|l| LayerFlag::parse(l).map_err(|m| usage("layers", m)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Flags {
            quality: quality.or(flags.quality),
            colormap: self.colormap,
            suns,
            view,
            layers,
            ..flags
        })
    }
}

/// Renders a scene file (or the DEM `dem` with default layers, or the embedded default
/// scene) to a `(height, width, 4)` uint8 sRGB RGBA array (alpha: terrain coverage).
#[pyfunction]
#[pyo3(signature = (scene=None, *, dem=None, size=None, supersample=None, no_layers=false, backend="auto", quality=None, colormap=None, sun=None, view=None, layers=None, on_dem_grid=false))]
#[allow(clippy::too_many_arguments)]
fn render<'py>(
    py: Python<'py>,
    scene: Option<PathBuf>,
    dem: Option<PathBuf>,
    size: Option<(u32, u32)>,
    supersample: Option<u32>,
    no_layers: bool,
    backend: &str,
    quality: Option<String>,
    colormap: Option<String>,
    sun: Option<Vec<(f64, f64)>>,
    view: Option<String>,
    layers: Option<Vec<String>>,
    on_dem_grid: bool,
) -> PyResult<PyRendered<'py>> {
    let look = Look {
        quality,
        colormap,
        sun,
        view,
        layers,
    };
    let r = py
        .detach(|| {
            let backend = choice::<Backend>(backend)?;
            let f = look.over(on_grid(flags(dem, size, supersample, no_layers), on_dem_grid))?;
            render_rgba(settings(scene.as_ref(), &f)?, backend)
        })
        .map_err(py_err)?;
    py_rendered(py, r)
}

/// Renders an elevation array (`(rows, columns)`, row 0 north, metres; NaN for no data)
/// placed by a GDAL geotransform `(west, dx, 0, north, 0, -dy)` in `crs` (or with square
/// cells of `cell_size` metres and no place on the Earth), with a scene's layers or the
/// default ones, to a `(height, width, 4)` uint8 array.
#[pyfunction]
#[pyo3(signature = (elevation, *, geotransform=None, crs=None, cell_size=None, scene=None, size=None, supersample=None, no_layers=false, backend="auto", quality=None, colormap=None, sun=None, view=None, layers=None, on_dem_grid=false))]
#[allow(clippy::too_many_arguments)]
fn render_array<'py>(
    py: Python<'py>,
    elevation: PyReadonlyArray2<'py, f64>,
    geotransform: Option<[f64; 6]>,
    crs: Option<String>,
    cell_size: Option<f64>,
    scene: Option<PathBuf>,
    size: Option<(u32, u32)>,
    supersample: Option<u32>,
    no_layers: bool,
    backend: &str,
    quality: Option<String>,
    colormap: Option<String>,
    sun: Option<Vec<(f64, f64)>>,
    view: Option<String>,
    layers: Option<Vec<String>>,
    on_dem_grid: bool,
) -> PyResult<PyRendered<'py>> {
    let look = Look {
        quality,
        colormap,
        sun,
        view,
        layers,
    };
    let a = elevation.as_array();
    let (h, w) = a.dim();
    let values: Vec<f64> = a.iter().copied().collect();
    let r = py
        .detach(|| -> Result<_, String> {
            let dir = tempfile::tempdir().map_err(|e| format!("a temporary folder: {e}"))?;
            let path = dir.path().join("elevation.tif");
            let result = (|| -> Result<_, drape::Error> {
                let georef = match geotransform {
                    None => None,
                    Some([west, dx, rx, north, ry, dy]) => {
                        let north_up = [west, dx, north, dy].iter().all(|v| v.is_finite())
                            && rx == 0.0
                            && ry == 0.0
                            && dx > 0.0
                            && dy < 0.0;
                        if !north_up {
                            return Err(drape::Error::Usage(format!(
                                "geotransform {:?}: drape takes north-up rasters, finite (west, dx > 0, 0, north, 0, dy < 0)",
                                [west, dx, rx, north, ry, dy]
                            )));
                        }
                        let geographic = match &crs {
                            Some(c) => drape::raster::crs::Crs::from_user(c)
                                .map_err(|m| drape::Error::Usage(format!("crs {c:?}: {m}")))?
                                .is_geographic(),
                            None => false,
                        };
                        Some((west, north, dx, -dy, geographic))
                    }
                };
                if w < 2 || h < 2 {
                    return Err(drape::Error::Usage(format!(
                        "an elevation array of {h} x {w} cells: needs at least 2 x 2"
                    )));
                }
                let spec = drape::raster::tiff_writer::TiffSpec {
                    georef,
                    ..Default::default()
                };
                let bytes = drape::raster::tiff_writer::encode(w, h, &values, &spec);
                std::fs::write(&path, bytes).map_err(|e| drape::Error::io(&path, e))?;
                let s = match &scene {
                    Some(p) => LoadedScene::load(p)?,
                    None => LoadedScene::empty("array"),
                };
                let f = look.over(on_grid(
                    Flags {
                        cell_size,
                        crs: crs.clone(),
                        ..flags(Some(path.clone()), size, supersample, no_layers)
                    },
                    on_dem_grid,
                ))?;
                let (rgba, w, h, georef) = render_rgba(Settings::resolve(&s, &f)?, choice::<Backend>(backend)?)?;
                // the array's CRS is the one given (the temporary file holds no keys)
                let georef = georef.map(|(t, c)| (t, c.or_else(|| crs.clone())));
                Ok((rgba, w, h, georef))
            })();
            // the temporary file is the array: say so in messages
            result.map_err(|e| {
                e.to_string()
                    .replace(&path.display().to_string(), "the elevation array")
            })
        })
        .map_err(DrapeError::new_err)?;
    py_rendered(py, r)
}

/// The legend panel a render of the scene (or DEM) shows, as a `(height, width, 4)`
/// uint8 array, or `None` where it has none.
#[pyfunction]
#[pyo3(signature = (scene=None, *, dem=None, no_layers=false, size=None))]
fn legend<'py>(
    py: Python<'py>,
    scene: Option<PathBuf>,
    dem: Option<PathBuf>,
    no_layers: bool,
    size: Option<(u32, u32)>,
) -> PyResult<Option<Bound<'py, PyArray3<u8>>>> {
    let panel = py
        .detach(|| -> Result<_, drape::Error> {
            // the legend of a render of `size` (as `render(size=...)` takes it): laid out
            // beside an image that tall, its spot sizes in that image's pixels
            let p = build(settings(scene.as_ref(), &flags(dem, size, None, no_layers))?)?;
            drape::legend::legend(&p)
                .map(|l| drape::legend::draw(&l, (p.camera.width, p.camera.height)))
                .transpose()
        })
        .map_err(py_err)?;
    panel.map(|p| image_array(py, p.rgba, p.width, p.height)).transpose()
}

/// A map tile pyramid of a scene or DEM (`drape tiles`): the scene fixed once, then any
/// tile rendered or written on demand, the same bytes as the command line's.
#[pyclass(frozen, module = "drape._drape")]
struct TilePyramid {
    set: TileSet,
}

#[pymethods]
impl TilePyramid {
    #[new]
    #[pyo3(signature = (scene=None, *, dem=None, zoom=None, tile_size=256, supersample=None, scheme=None, max_tiles=drape::tiles::pyramid::DEFAULT_MAX_TILES, no_layers=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: Option<PathBuf>,
        dem: Option<PathBuf>,
        zoom: Option<(u8, u8)>,
        tile_size: u32,
        supersample: Option<u32>,
        scheme: Option<String>,
        max_tiles: u64,
        no_layers: bool,
    ) -> PyResult<TilePyramid> {
        let scheme = scheme
            .as_deref()
            .map(choice::<SchemeKind>)
            .transpose()
            .map_err(py_err)?;
        if let Some((a, b)) = zoom {
            if a > b || b > drape::tiles::pyramid::MAX_ZOOM {
                return Err(DrapeError::new_err(format!(
                    "zoom ({a}, {b}): needs min <= max <= {}",
                    drape::tiles::pyramid::MAX_ZOOM
                )));
            }
        }
        let opts = TileOptions {
            tile_size,
            zoom,
            scheme,
            supersample,
            max_tiles,
        };
        let set = py
            .detach(|| TileSet::open(&settings(scene.as_ref(), &flags(dem, None, None, no_layers))?, &opts))
            .map_err(py_err)?;
        Ok(TilePyramid { set })
    }

    /// Tile `(z, x, y)` as a `(tile_size, tile_size, 4)` uint8 sRGB RGBA array.
    fn render_tile<'py>(&self, py: Python<'py>, z: u8, x: u32, y: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let rgba = py.detach(|| self.set.render(TileId { z, x, y })).map_err(py_err)?;
        image_array(py, rgba, self.set.tile_size, self.set.tile_size)
    }

    /// Renders tile `(z, x, y)` into `directory/z/x/y.png` (a temporary name, then
    /// renamed); with `resume`, a tile already there is kept. Returns "written", "kept"
    /// or "empty" (no terrain: nothing written).
    #[pyo3(signature = (directory, z, x, y, resume=true))]
    fn write_tile(
        &self,
        py: Python<'_>,
        directory: PathBuf,
        z: u8,
        x: u32,
        y: u32,
        resume: bool,
    ) -> PyResult<&'static str> {
        let outcome = py
            .detach(|| self.set.write_tile(&directory, TileId { z, x, y }, resume))
            .map_err(py_err)?;
        Ok(match outcome {
            TileOutcome::Written => "written",
            TileOutcome::Kept => "kept",
            TileOutcome::Empty => "empty",
        })
    }

    /// Writes tiles.json, index.html, Leaflet and legend.png into `directory`.
    fn write_metadata(&self, py: Python<'_>, directory: PathBuf) -> PyResult<()> {
        std::fs::create_dir_all(&directory).map_err(|e| py_err(drape::Error::io(&directory, e)))?;
        py.detach(|| self.set.write_metadata(&directory)).map_err(py_err)
    }

    /// Removes temporary tile files a killed writer left under `directory` (call it when
    /// no writer is at work there); returns how many.
    fn remove_temporaries(&self, py: Python<'_>, directory: PathBuf) -> PyResult<usize> {
        py.detach(|| self.set.remove_temporaries(&directory)).map_err(py_err)
    }

    /// Every tile of the pyramid as `(z, x, y)`, zoom after zoom, row after row.
    fn tiles(&self) -> Vec<(u8, u32, u32)> {
        self.set.tiles().into_iter().map(|t| (t.z, t.x, t.y)).collect()
    }

    /// The pyramid's zoom levels `(min, max)`.
    #[getter]
    fn zooms(&self) -> (u8, u8) {
        self.set.zooms
    }

    /// Tile side, pixels.
    #[getter]
    fn tile_size(&self) -> u32 {
        self.set.tile_size
    }

    /// "mercator" (Web Mercator XYZ) or "grid" (the DEM's own grid).
    #[getter]
    fn scheme(&self) -> &'static str {
        match self.set.scheme {
            drape::tiles::Scheme::Mercator => "mercator",
            drape::tiles::Scheme::Grid { .. } => "grid",
        }
    }

    /// The DEM's extent `(west, south, east, north)` in degrees (Web Mercator only).
    #[getter]
    fn bounds(&self) -> Option<(f64, f64, f64, f64)> {
        self.set.bounds_lonlat.map(|b| (b[0], b[1], b[2], b[3]))
    }

    /// The TileJSON document, as JSON text.
    fn tilejson(&self) -> String {
        self.set.tilejson().to_string()
    }

    /// The DEM level zoom `z` reads.
    fn level_for_zoom(&self, z: u8) -> u32 {
        self.set.level_for_zoom(z)
    }
}

/// drape's native module.
#[pymodule]
fn _drape(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DrapeError", m.py().get_type::<DrapeError>())?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(render_array, m)?)?;
    m.add_function(wrap_pyfunction!(legend, m)?)?;
    m.add_class::<TilePyramid>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
