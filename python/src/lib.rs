//! `drape._drape`: drape's Python bindings (PyO3). Renders scenes, DEM files and numpy
//! elevation arrays to numpy RGBA images, renders map tiles and reads the legend; the
//! Python package `drape` (beside this crate) wraps these with type hints and
//! `drape.dask`. Errors are `drape.DrapeError` with the messages the command line
//! prints. Rendering releases the GIL, so threads (and Dask workers) run in parallel.

use std::path::PathBuf;

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2};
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
    Some(georef_of_tags(&tags))
}

/// What GeoTIFF tags say of where a grid lies, as a [`Georef`].
fn georef_of_tags(tags: &drape::raster::tiff_writer::GeoTags) -> Georef {
    let crs = tags
        .keys
        .as_ref()
        .and_then(|k| drape::raster::crs::Crs::from_geokeys(k).ok().flatten())
        .map(|c| c.epsg.map_or(c.proj4.clone(), |e| format!("EPSG:{e}")));
    (tags.transform, crs)
}

/// The scene an array is rendered or analysed with: `scene`'s layers, colour and lights
/// (its DEM replaced by the array), or none.
fn array_scene(scene: Option<&PathBuf>) -> Result<LoadedScene, drape::Error> {
    match scene {
        Some(p) => LoadedScene::load(p),
        None => Ok(LoadedScene::empty("array")),
    }
}

/// Builds and renders `settings` on `backend`, to 8-bit sRGB RGBA with its georeference;
/// `with_legend`: with the legend panel beside it, as the command line's PNG has it (a
/// picture, then, not a map: no georeference).
fn render_rgba(settings: Settings, backend: Backend, with_legend: bool) -> Result<Rendered, drape::Error> {
    let p = build(settings)?;
    let mut r = drape::render::render(&p, backend)?;
    if let (drape::image::Aov::Shading, Some(tone)) = (p.settings.output.aov, &p.tone) {
        tone.apply_pixels(&mut r.image.pixels);
    }
    let (w, h) = (r.image.width, r.image.height);
    let mut rgba = vec![0u8; r.image.pixels.len() * 4];
    drape::output::rgba8_into(&r.image.pixels, p.settings.output.aov, &mut rgba);
    let legend = match drape::legend::legend(&p) {
        Some(l) if with_legend && p.settings.output.aov == drape::image::Aov::Shading => Some(l),
        _ => None,
    };
    if let Some(l) = legend {
        let panel = drape::legend::draw(&l, (w, h))?;
        let mut composer = drape::legend::Composer::new((w, h), &panel, l.place);
        let (cw, ch) = composer.size();
        let mut all = composer.rows(&rgba);
        all.extend(composer.rest());
        return Ok((all, cw, ch, None));
    }
    Ok((rgba, w, h, georef_of(&p)))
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
#[pyo3(signature = (scene=None, *, dem=None, size=None, supersample=None, no_layers=false, backend="auto", quality=None, colormap=None, sun=None, view=None, layers=None, array_layers=None, on_dem_grid=false, legend=false))]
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
    array_layers: Option<Vec<PyArrayLayer<'py>>>,
    on_dem_grid: bool,
    legend: bool,
) -> PyResult<PyRendered<'py>> {
    let look = Look {
        quality,
        colormap,
        sun,
        view,
        layers,
    };
    let extra = owned_layers(array_layers);
    let r = py
        .detach(|| {
            with_arrays(None, &extra, |_, added| {
                let backend = choice::<Backend>(backend)?;
                let mut f = look.over(on_grid(flags(dem, size, supersample, no_layers), on_dem_grid))?;
                f.layers.extend(added);
                render_rgba(settings(scene.as_ref(), &f)?, backend, legend)
            })
        })
        .map_err(DrapeError::new_err)?;
    py_rendered(py, r)
}

/// An elevation or data array handed over from Python: `(rows, columns)` values, row 0
/// north, NaN for no data, owned so it can cross into the threads that render it.
struct OwnedArray {
    values: Vec<f64>,
    width: usize,
    height: usize,
}

impl OwnedArray {
    fn of(a: &PyReadonlyArray2<'_, f64>) -> OwnedArray {
        let a = a.as_array();
        let (height, width) = a.dim();
        OwnedArray {
            values: a.iter().copied().collect(),
            width,
            height,
        }
    }
}

/// A layer given as an array (a DataArray on the Python side): its name, values,
/// GDAL geotransform, CRS (`None`: the DEM's) and spot sigma in metres (`None`: picked).
type PyArrayLayer<'py> = (
    String,
    PyReadonlyArray2<'py, f64>,
    [f64; 6],
    Option<String>,
    Option<f64>,
);

/// [`PyArrayLayer`], owned.
struct ArrayLayer {
    name: String,
    data: OwnedArray,
    geotransform: [f64; 6],
    crs: Option<String>,
    sigma: Option<f64>,
}

fn owned_layers(layers: Option<Vec<PyArrayLayer<'_>>>) -> Vec<ArrayLayer> {
    layers
        .unwrap_or_default()
        .into_iter()
        .map(|(name, a, geotransform, crs, sigma)| ArrayLayer {
            name,
            data: OwnedArray::of(&a),
            geotransform,
            crs,
            sigma,
        })
        .collect()
}

/// The cell-edge georeference `(west, north, dx, dy, geographic)` of a north-up GDAL
/// geotransform in `crs`, or a usage error naming `what`.
fn north_up(
    what: &str,
    [west, dx, rx, north, ry, dy]: [f64; 6],
    crs: Option<&str>,
) -> Result<(f64, f64, f64, f64, bool), drape::Error> {
    let ok = [west, dx, north, dy].iter().all(|v| v.is_finite()) && rx == 0.0 && ry == 0.0 && dx > 0.0 && dy < 0.0;
    if !ok {
        return Err(drape::Error::Usage(format!(
            "{what}: geotransform {:?}: drape takes north-up rasters, finite (west, dx > 0, 0, north, 0, dy < 0)",
            [west, dx, rx, north, ry, dy]
        )));
    }
    let geographic = match crs {
        Some(c) => drape::raster::crs::Crs::from_user(c)
            .map_err(|m| drape::Error::Usage(format!("{what}: crs {c:?}: {m}")))?
            .is_geographic(),
        None => false,
    };
    Ok((west, north, dx, -dy, geographic))
}

/// Writes `a` as a GeoTIFF at `path` (`sample` precision, placed by `georef`).
fn write_array(
    what: &str,
    path: &std::path::Path,
    a: &OwnedArray,
    georef: Option<(f64, f64, f64, f64, bool)>,
    sample: drape::raster::tiff_writer::TiffSample,
) -> Result<(), drape::Error> {
    if a.width < 2 || a.height < 2 {
        return Err(drape::Error::Usage(format!(
            "{what} of {} x {} cells: needs at least 2 x 2",
            a.height, a.width
        )));
    }
    let spec = drape::raster::tiff_writer::TiffSpec {
        georef,
        sample,
        ..Default::default()
    };
    let bytes = drape::raster::tiff_writer::encode(a.width, a.height, &a.values, &spec);
    std::fs::write(path, bytes).map_err(|e| drape::Error::io(path, e))
}

/// An elevation array with its geotransform and CRS, as the caller gave them.
type PlacedArray<'a> = (&'a OwnedArray, Option<[f64; 6]>, Option<&'a str>);

/// Runs `work` with the arrays written to GeoTIFFs in a temporary folder: the elevation
/// array's path (if one is given) and a `--layer` for each array layer (its own CRS,
/// values kept in float64). In messages the temporary names become what they hold
/// ("the elevation array", "the layer array \"rain\"").
fn with_arrays<T>(
    elevation: Option<PlacedArray<'_>>,
    layers: &[ArrayLayer],
    work: impl FnOnce(Option<PathBuf>, Vec<drape::settings::flags::LayerFlag>) -> Result<T, drape::Error>,
) -> Result<T, String> {
    use drape::raster::tiff_writer::TiffSample;
    use drape::settings::flags::{LayerFlag, LayerFlagSource};
    let dir = tempfile::tempdir().map_err(|e| format!("a temporary folder: {e}"))?;
    let mut names: Vec<(PathBuf, String)> = Vec::new();
    let result = (|| -> Result<T, drape::Error> {
        let dem = match elevation {
            Some((a, gt, crs)) => {
                let path = dir.path().join("elevation.tif");
                names.push((path.clone(), "the elevation array".into()));
                let georef = gt.map(|t| north_up("the elevation array", t, crs)).transpose()?;
                write_array("an elevation array", &path, a, georef, TiffSample::F32)?;
                Some(path)
            }
            None => None,
        };
        let mut flags = Vec::new();
        for (k, l) in layers.iter().enumerate() {
            let what = format!("the layer array {:?}", l.name);
            if l.name.is_empty() {
                return Err(drape::Error::Usage("a layer array needs a name".into()));
            }
            if let Some(s) = l.sigma.filter(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(drape::Error::Usage(format!(
                    "{what}: sigma {s}: must be a positive number of metres"
                )));
            }
            let path = dir.path().join(format!("layer{k}.tif"));
            names.push((path.clone(), what.clone()));
            let georef = north_up(&what, l.geotransform, l.crs.as_deref())?;
            write_array(&what, &path, &l.data, Some(georef), TiffSample::F64)?;
            flags.push(LayerFlag {
                name: l.name.clone(),
                source: LayerFlagSource::Raster(path),
                sigma: l.sigma,
                crs: l.crs.clone(),
                text: format!("{}=<array>", l.name),
            });
        }
        work(dem, flags)
    })();
    result.map_err(|e| {
        let mut m = e.to_string();
        for (path, name) in &names {
            m = m.replace(&path.display().to_string(), name);
        }
        m
    })
}

/// Renders an elevation array (`(rows, columns)`, row 0 north, metres; NaN for no data)
/// placed by a GDAL geotransform `(west, dx, 0, north, 0, -dy)` in `crs` (or with square
/// cells of `cell_size` metres and no place on the Earth), with a scene's layers or the
/// default ones, to a `(height, width, 4)` uint8 array.
#[pyfunction]
#[pyo3(signature = (elevation, *, geotransform=None, crs=None, cell_size=None, scene=None, size=None, supersample=None, no_layers=false, backend="auto", quality=None, colormap=None, sun=None, view=None, layers=None, array_layers=None, on_dem_grid=false, legend=false))]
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
    array_layers: Option<Vec<PyArrayLayer<'py>>>,
    on_dem_grid: bool,
    legend: bool,
) -> PyResult<PyRendered<'py>> {
    let look = Look {
        quality,
        colormap,
        sun,
        view,
        layers,
    };
    let dem = OwnedArray::of(&elevation);
    let extra = owned_layers(array_layers);
    let r = py
        .detach(|| {
            with_arrays(Some((&dem, geotransform, crs.as_deref())), &extra, |path, added| {
                let s = array_scene(scene.as_ref())?;
                let mut f = look.over(on_grid(
                    Flags {
                        cell_size,
                        crs: crs.clone(),
                        ..flags(path, size, supersample, no_layers)
                    },
                    on_dem_grid,
                ))?;
                f.layers.extend(added);
                let (rgba, w, h, georef) =
                    render_rgba(Settings::resolve(&s, &f)?, choice::<Backend>(backend)?, legend)?;
                // the array's CRS is the one given (the temporary file holds no keys)
                let georef = georef.map(|(t, c)| (t, c.or_else(|| crs.clone())));
                Ok((rgba, w, h, georef))
            })
        })
        .map_err(DrapeError::new_err)?;
    py_rendered(py, r)
}

/// Shape index S and curvedness C of the final shading normals (`drape shape`): two
/// `(rows, columns)` float32 arrays on the analysis grid (NaN off the surface; S NaN and
/// C -inf on flat points), with that grid's geotransform and CRS on a georeferenced DEM.
type PyShape<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Option<[f64; 6]>,
    Option<String>,
);

/// The shape analysis of a scene file, a DEM file or an elevation array (the inputs
/// [`render`] and [`render_array`] take), with `drape shape`'s settings.
#[pyfunction]
#[pyo3(signature = (scene=None, *, dem=None, elevation=None, geotransform=None, crs=None, cell_size=None, no_layers=false, quality=None, layers=None, array_layers=None, estimator="walking", walk="forward", directions=None, step=1.0, flat_epsilon=1e-4, max_side=4096))]
#[allow(clippy::too_many_arguments)]
fn shape<'py>(
    py: Python<'py>,
    scene: Option<PathBuf>,
    dem: Option<PathBuf>,
    elevation: Option<PyReadonlyArray2<'py, f64>>,
    geotransform: Option<[f64; 6]>,
    crs: Option<String>,
    cell_size: Option<f64>,
    no_layers: bool,
    quality: Option<String>,
    layers: Option<Vec<String>>,
    array_layers: Option<Vec<PyArrayLayer<'py>>>,
    estimator: &str,
    walk: &str,
    directions: Option<u32>,
    step: f32,
    flat_epsilon: f32,
    max_side: u64,
) -> PyResult<PyShape<'py>> {
    let look = Look {
        quality,
        layers,
        ..Look::default()
    };
    let array = elevation.as_ref().map(OwnedArray::of);
    let extra = owned_layers(array_layers);
    if array.is_some() && dem.is_some() {
        return Err(DrapeError::new_err("give either an elevation array or dem=, not both"));
    }
    let analysed = py
        .detach(|| {
            let elevation = array.as_ref().map(|a| (a, geotransform, crs.as_deref()));
            with_arrays(elevation, &extra, |path, added| {
                let args = drape::cli::ShapeArgs {
                    estimator: choice(estimator)?,
                    walk: choice(walk)?,
                    directions,
                    step,
                    flat_epsilon,
                    c_range: None,
                    max_side,
                };
                let base = Flags {
                    purpose: drape::settings::Purpose::Analysis { side: args.max_side() },
                    ..flags(path.or(dem), None, None, no_layers)
                };
                let placed = array.is_some();
                let base = if placed {
                    Flags {
                        cell_size,
                        crs: crs.clone(),
                        ..base
                    }
                } else {
                    base
                };
                let mut f = look.over(base)?;
                f.layers.extend(added);
                let settings = if placed {
                    Settings::resolve(&array_scene(scene.as_ref())?, &f)?
                } else {
                    settings(scene.as_ref(), &f)?
                };
                let params = args.checked_params(settings.quality)?;
                let p = build(settings)?;
                let maps = drape::shape::analyse_surface(&p.surface, &p.stack, &params, args.max_side());
                let georef = match &p.surface.source {
                    drape::surface::Source::HeightField(hf) => {
                        drape::plan_geotiff::surface_grid_geotags(hf, (maps.width, maps.height)).map(|tags| {
                            // an array's CRS is the one given (its temporary file holds no keys)
                            let (t, named) = georef_of_tags(&tags);
                            (t, named.or_else(|| crs.clone()))
                        })
                    }
                    drape::surface::Source::Mesh(_) => None,
                };
                Ok((maps, georef))
            })
        })
        .map_err(DrapeError::new_err)?;
    let (mut maps, georef) = analysed;
    let dims = (maps.height, maps.width);
    let grid = |v: Vec<f32>| -> PyResult<Bound<'py, PyArray2<f32>>> {
        let a = numpy::ndarray::Array2::from_shape_vec(dims, v)
            .map_err(|e| DrapeError::new_err(format!("internal: shape map: {e}")))?;
        Ok(a.into_pyarray(py))
    };
    let (transform, crs) = match georef {
        Some((t, c)) => (Some(t), c),
        None => (None, None),
    };
    Ok((
        grid(std::mem::take(&mut maps.shape_index))?,
        grid(std::mem::take(&mut maps.curvedness))?,
        transform,
        crs,
    ))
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

// the Python default of `TilePyramid(max_tiles=...)` is `drape tiles --max-tiles`'s
const _: () = assert!(drape::tiles::pyramid::DEFAULT_MAX_TILES == 50_000);

/// A map tile pyramid of a scene or DEM (`drape tiles`): the scene fixed once, then any
/// tile rendered or written on demand, the same bytes as the command line's.
#[pyclass(frozen, module = "drape._drape")]
struct TilePyramid {
    set: TileSet,
}

#[pymethods]
impl TilePyramid {
    #[new]
    // max_tiles as a literal, so that Python's signature shows the number (a path there
    // shows as `Ellipsis`); the assertion below keeps it the command line's default
    #[pyo3(signature = (scene=None, *, dem=None, zoom=None, tile_size=256, supersample=None, scheme=None, max_tiles=50_000, no_layers=false))]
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
    m.add_function(wrap_pyfunction!(shape, m)?)?;
    m.add_class::<TilePyramid>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
