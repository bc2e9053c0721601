"""drape: several spatial variables on one terrain at once, as data-driven bumps.

DDS bump-mapping (A. Bokinsky, *Multivariate data visualization with data-driven
spots*, 2003): each data layer gets Gaussian spots of its own size, its data raises them
as bumps or sinks them as dimples, and the layers add up on the terrain, lit by two
lights with Phong's model.

- :func:`render` renders a scene file, a DEM file, an xarray DataArray (or one
  variable of a Dataset) with its coordinates and CRS, or the embedded default scene;
- :func:`render_array` renders a numpy elevation array placed by a geotransform;
- :func:`shape` analyses the shading normals' shape (shape index S and curvedness C,
  georeferenced on a georeferenced DEM: :class:`ShapeMaps`, ``.to_xarray()``);
- :func:`legend` returns the legend panel a render shows;
- :class:`TilePyramid` renders map tiles (Web Mercator XYZ or the DEM's own grid),
  the same bytes as ``drape tiles``;
- :mod:`drape.dask` builds a whole pyramid on a Dask cluster.

Images are :class:`Image`: ``(height, width, 4)`` uint8 sRGB RGBA arrays (a numpy
``ndarray`` subclass), row 0 at the top (north); alpha is the fraction of each pixel's
samples that fall on the terrain. A plan view of a georeferenced DEM carries its
``transform`` (GDAL's geotransform) and ``crs``, and ``.to_xarray()`` gives it as a
georeferenced DataArray; a notebook shows an image as a picture. Errors are
:class:`DrapeError`, with the messages the command line prints.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union
import os
import struct
import zlib

import numpy as np


def _quiet_runtime_dir() -> None:
    """A private ``XDG_RUNTIME_DIR`` where the session has none (a container, a batch job,
    a Dask worker): Mesa's EGL prints "XDG_RUNTIME_DIR is invalid or not set" on every
    GPU probe otherwise. What the command line does; set before the native module
    starts any thread, removed at exit."""
    here = os.environ.get("XDG_RUNTIME_DIR")
    if here and os.path.isdir(here):
        return
    import atexit
    import shutil
    import tempfile

    try:
        made = tempfile.mkdtemp(prefix="drape-runtime-")  # mode 0700
    except OSError:
        return
    os.environ["XDG_RUNTIME_DIR"] = made
    atexit.register(shutil.rmtree, made, True)


_quiet_runtime_dir()

from ._drape import DrapeError, TilePyramid, __version__  # noqa: E402
from . import _drape  # noqa: E402

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["DrapeError", "Image", "LayerArg", "ShapeMaps", "TilePyramid", "render", "render_array", "shape", "legend", "render_tile", "__version__"]


class Image(np.ndarray):
    """A rendered image: a ``(height, width, 4)`` uint8 sRGB RGBA array, with where its
    pixels lie when it is a plan view of a georeferenced DEM.

    :ivar transform: GDAL's geotransform ``(west, dx, 0, north, 0, -dy)`` of the pixel
        corners in ``crs`` units, or ``None``.
    :ivar crs: the CRS (``"EPSG:n"`` or a proj string), or ``None``.
    """

    transform: Optional[Tuple[float, ...]]
    crs: Optional[str]

    def __new__(cls, pixels: np.ndarray, transform: Optional[Sequence[float]] = None, crs: Optional[str] = None) -> "Image":
        obj = np.asarray(pixels).view(cls)
        obj.transform = None if transform is None else tuple(float(v) for v in transform)
        obj.crs = crs
        return obj

    def __array_finalize__(self, obj: Any) -> None:
        self.transform = getattr(obj, "transform", None)
        self.crs = getattr(obj, "crs", None)

    def __reduce__(self) -> Any:
        # pickled (a Dask result) with its georeference
        rebuild, args, state = super().__reduce__()[:3]
        return rebuild, args, (state, self.transform, self.crs)

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, tuple) and len(state) == 3 and isinstance(state[0], tuple):
            state, self.transform, self.crs = state
        super().__setstate__(state)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        """The pixels as a plain ``ndarray``."""
        a = self.view(np.ndarray)
        if dtype is not None and a.dtype != dtype:
            return a.astype(dtype)
        return a.copy() if copy else a

    def _repr_png_(self) -> Optional[bytes]:
        """The image as PNG bytes (what Jupyter shows); ``None`` for anything but an
        RGBA8 image."""
        a = self.view(np.ndarray)
        if a.ndim != 3 or a.shape[2] != 4 or a.dtype != np.uint8:
            return None
        return _png(a)

    def to_xarray(self, name: str = "drape") -> Any:
        """The image as an ``xarray.DataArray`` of dims ``(band, y, x)`` (bands r, g, b,
        alpha; uint8), its ``x`` and ``y`` coordinates the pixel centres in its CRS, with
        ``rio.write_crs`` and ``rio.write_transform`` applied when rioxarray is installed
        (so ``.rio.to_raster(path)`` writes it back out as a GeoTIFF on the same grid), else
        the CRS in ``attrs["crs"]``. Without a georeference (not a plan view of a
        georeferenced DEM) the coordinates are pixel centres.
        """
        import xarray as xr

        a = self.view(np.ndarray)
        x, y = _centres(self.transform, a.shape[:2])
        da = xr.DataArray(
            np.moveaxis(a, 2, 0),
            dims=("band", "y", "x"),
            coords={"band": ["r", "g", "b", "alpha"], "x": x, "y": y},
            name=name,
            attrs={"crs": self.crs} if self.crs else {},
        )
        return _georeferenced(da, self.transform, self.crs)


def _centres(transform: Optional[Tuple[float, ...]], shape: Tuple[int, ...]) -> Tuple[np.ndarray, np.ndarray]:
    """The x and y of a grid's pixel centres under GDAL's ``transform`` (pixel indices
    without one)."""
    h, w = shape[0], shape[1]
    t = transform or (0.0, 1.0, 0.0, 0.0, 0.0, -1.0)
    return t[0] + t[1] * (np.arange(w) + 0.5), t[3] + t[5] * (np.arange(h) + 0.5)


def _georeferenced(obj: Any, transform: Optional[Tuple[float, ...]], crs: Optional[str]) -> Any:
    """An xarray object with ``rio.write_transform`` and ``rio.write_crs`` applied when
    rioxarray is installed and there is a transform (else as it is)."""
    if transform is None:
        return obj
    try:
        import rioxarray  # noqa: F401
        from affine import Affine
    except ImportError:
        return obj
    obj = obj.rio.write_transform(Affine.from_gdal(*transform))
    return obj.rio.write_crs(crs) if crs else obj


def _png(rgba: np.ndarray) -> bytes:
    """``rgba`` (``(h, w, 4)`` uint8) as PNG bytes."""
    h, w = rgba.shape[:2]
    raw = b"".join(b"\x00" + rgba[j].tobytes() for j in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")


def _image(r: Tuple[np.ndarray, Optional[Sequence[float]], Optional[str]]) -> Image:
    pixels, transform, crs = r
    return Image(pixels, transform, crs)


def _is_xarray(obj: Any) -> bool:
    return type(obj).__module__.startswith("xarray.") and hasattr(obj, "dims")


_LON_NAMES = ("lon", "longitude", "long")
_LAT_NAMES = ("lat", "latitude")


def _xarray_elevation(
    obj: Any, var: Optional[str], cell_size: Optional[float], what: str = "an elevation DataArray"
) -> Tuple[np.ndarray, Optional[list], Optional[str]]:
    """A DataArray's (or a Dataset's variable ``var``'s) values, row 0 north, with the
    geotransform its coordinates give and the CRS it names; a DataArray without usable
    coordinates needs ``cell_size``. ``what`` names it in errors."""
    da = obj
    if hasattr(obj, "data_vars"):
        names = list(obj.data_vars)
        if var is None:
            if len(names) != 1:
                raise DrapeError(f"the Dataset holds {len(names)} variables ({', '.join(map(str, names)) or 'none'}): say which is the elevation with var=")
            var = names[0]
        if var not in obj.data_vars:
            raise DrapeError(f"the Dataset has no variable {var!r} (it has {', '.join(map(str, names))})")
        da = obj[var]
    elif var is not None:
        raise DrapeError("var= picks a Dataset's variable; a DataArray is the elevation itself")
    # a single band (rioxarray opens rasters with a band dimension)
    for d in list(da.dims):
        if da.sizes[d] == 1 and len(da.dims) > 2:
            da = da.isel({d: 0})
    if da.ndim != 2:
        raise DrapeError(f"{what} must have 2 dimensions (y, x), got {dict(da.sizes)}")
    ydim, xdim = da.dims
    if str(xdim).lower() in ("y", "lat", "latitude", "northing") or str(ydim).lower() in ("x", "lon", "longitude", "easting"):
        da = da.transpose(xdim, ydim)
        ydim, xdim = xdim, ydim
    z = np.asarray(da.values, dtype=np.float64)
    nodata = None
    try:
        nodata = da.rio.nodata
    except Exception:
        nodata = da.attrs.get("_FillValue", da.encoding.get("_FillValue") if hasattr(da, "encoding") else None)
    if nodata is not None and np.isfinite(nodata):
        z = np.where(z == nodata, np.nan, z)

    def coord(dim: Any) -> Optional[np.ndarray]:
        if dim not in da.coords:
            return None
        c = np.asarray(da.coords[dim].values, dtype=np.float64)
        if c.ndim != 1 or len(c) < 2 or not np.all(np.isfinite(c)):
            return None
        step = (c[-1] - c[0]) / (len(c) - 1)
        if step == 0 or np.max(np.abs(np.diff(c) - step)) > 1e-6 * abs(step):
            return None
        return c

    xs, ys = coord(xdim), coord(ydim)
    crs = _xarray_crs(da)
    if xs is None or ys is None:
        if cell_size is None:
            raise DrapeError(
                f"{what}: its dims {tuple(map(str, da.dims))} have no evenly spaced coordinates to place it by: give cell_size= (metres) to render it unplaced"
            )
        return z, None, None
    dx = (xs[-1] - xs[0]) / (len(xs) - 1)
    dy = (ys[-1] - ys[0]) / (len(ys) - 1)
    if dx < 0:
        z, xs, dx = z[:, ::-1], xs[::-1], -dx
    if dy > 0:
        z, ys, dy = z[::-1, :], ys[::-1], -dy
    if crs is None and str(xdim).lower() in _LON_NAMES and str(ydim).lower() in _LAT_NAMES:
        crs = "EPSG:4326"
    gt = [float(xs[0] - 0.5 * dx), float(dx), 0.0, float(ys[0] - 0.5 * dy), 0.0, float(dy)]
    return np.ascontiguousarray(z), gt, crs


def _xarray_crs(da: Any) -> Optional[str]:
    """The CRS a DataArray names: rioxarray's ``rio.crs``, a ``spatial_ref``/``crs``
    coordinate's ``crs_wkt`` or ``spatial_ref`` attribute (CF), or ``attrs["crs"]``."""
    try:
        c = da.rio.crs
        if c is not None:
            epsg = c.to_epsg()
            return f"EPSG:{epsg}" if epsg else c.to_wkt()
    except Exception:
        pass
    for name in ("spatial_ref", "crs"):
        if name in da.coords:
            attrs = da.coords[name].attrs
            for key in ("crs_wkt", "spatial_ref"):
                if isinstance(attrs.get(key), str):
                    return attrs[key]
    c = da.attrs.get("crs")
    return c if isinstance(c, str) else None


def _path(p: Optional[PathLike]) -> Optional[str]:
    return None if p is None else os.fspath(p)


Sun = Tuple[float, float]


def _suns(sun: Union[None, Sun, Sequence[Sun]]) -> Optional[list]:
    """One ``(azimuth, altitude)`` pair or a list of them, as a list."""
    if sun is None:
        return None
    if len(sun) == 2 and all(isinstance(v, (int, float)) for v in sun):  # type: ignore[arg-type]
        return [tuple(float(v) for v in sun)]  # type: ignore[union-attr]
    return [tuple(float(v) for v in s) for s in sun]  # type: ignore[union-attr]


LayerArg = Union[str, Tuple[str, Any], Tuple[str, Any, float]]
"""A layer to add: ``"NAME=SOURCE[:SIGMA]"`` as ``--layer`` takes it (SOURCE a DEM field
or a raster file), or ``(name, data)`` / ``(name, data, sigma)`` with ``data`` an
``xarray.DataArray`` placed by its coordinates and CRS (reprojected onto the DEM as a
raster file is; no CRS: the DEM's) and ``sigma`` its spots' size in metres."""


def _layers(layers: Union[None, Sequence[LayerArg], Dict[str, Any]]) -> Tuple[Optional[list], Optional[list]]:
    """``layers`` as ``--layer`` texts and array layers ``(name, values, geotransform, crs,
    sigma)`` for the native module."""
    if layers is None:
        return None, None
    items: List[Any] = list(layers.items()) if isinstance(layers, dict) else list(layers)
    texts: List[str] = []
    arrays: List[tuple] = []
    for item in items:
        if isinstance(item, str):
            texts.append(item)
            continue
        if isinstance(item, tuple) and len(item) == 2 and isinstance(item[1], tuple):
            item = (item[0], *item[1])  # a dict's name: (data, sigma)
        if not (isinstance(item, tuple) and len(item) in (2, 3) and isinstance(item[0], str)):
            raise DrapeError(f"a layer is \"NAME=SOURCE[:SIGMA]\", (name, DataArray) or (name, DataArray, sigma), got {item!r:.80}")
        name, data = item[0], item[1]
        sigma = None if len(item) == 2 or item[2] is None else float(item[2])
        if isinstance(data, str):
            texts.append(f"{name}={data}" + ("" if sigma is None else f":{sigma}"))
            continue
        if not _is_xarray(data):
            raise DrapeError(f"layer {name!r}: give an xarray.DataArray (its coordinates place it), got {type(data).__name__}")
        z, gt, crs = _xarray_elevation(data, None, None, what=f"layer {name!r}")
        if gt is None:
            raise DrapeError(f"layer {name!r}: a layer DataArray needs evenly spaced coordinates to place it by")
        arrays.append((name, z, gt, crs, sigma))
    return (texts or None), (arrays or None)


def render(
    scene: Union[None, PathLike, Any] = None,
    *,
    dem: Optional[PathLike] = None,
    var: Optional[str] = None,
    cell_size: Optional[float] = None,
    on_dem_grid: Optional[bool] = None,
    size: Optional[Tuple[int, int]] = None,
    supersample: Optional[int] = None,
    no_layers: bool = False,
    backend: str = "auto",
    quality: Optional[str] = None,
    colormap: Optional[str] = None,
    sun: Union[None, Sun, Sequence[Sun]] = None,
    view: Optional[str] = None,
    layers: Union[None, Sequence[LayerArg], Dict[str, Any]] = None,
    legend: bool = False,
) -> Image:
    """Render a scene to an image.

    :param scene: a scene file (TOML); an ``xarray.DataArray`` of elevations (its ``x``/``y``
        or ``lon``/``lat`` coordinates give the cells and extent, ``rio.crs`` or a
        ``spatial_ref`` coordinate the CRS; rendered as :func:`render_array` renders, on
        its own grid unless ``size`` says otherwise) or an ``xarray.Dataset`` with ``var``;
        ``None`` with no ``dem``: the embedded default scene.
    :param var: the elevation variable of a Dataset.
    :param cell_size: for a DataArray without evenly spaced coordinates: its cells' side,
        metres (it is refused without, never silently given 1 m cells).
    :param on_dem_grid: frame a plan view of a georeferenced DEM on the DEM's own grid (or
        an integer decimation of it within ``size``), as ``drape render -o OUT.tif`` does;
        default: for a DataArray, yes; for files, the command line's PNG framing.
    :param dem: a DEM file (GeoTIFF, ESRI ASCII grid, SRTM ``.hgt``, grayscale PNG): with no
        scene, drawn with the default layers (slope and northness).
    :param size: ``(width, height)`` pixels; a height of 0 follows the surface's aspect.
    :param supersample: samples per pixel along each axis.
    :param no_layers: a plain shaded relief.
    :param backend: ``"auto"`` (the command line's default: the CPU's plan kernel for a
        plan view of a DEM, else a hardware GPU when there is one), ``"cpu"`` or ``"gpu"``.
    :param quality: ``"draft"``, ``"balanced"`` (the default), ``"exact"`` or ``"fixed"``.
    :param colormap: the data colour's map (a DEM with no colour is coloured by elevation).
    :param sun: ``(azimuth, altitude)`` degrees, or a list of them: suns instead of the
        scene's lights.
    :param view: ``"plan"``, ``"oblique"`` or ``"perspective"``, optionally ``",AZ,EL"``.
    :param layers: layers to add: each ``"NAME=SOURCE[:SIGMA]"`` as ``--layer`` takes it,
        or ``(name, DataArray[, sigma])`` (:data:`LayerArg`); or a dict of name to a
        DataArray, ``(DataArray, sigma)`` or a source text.
    :param legend: the legend panel beside the image, as the command line's PNG has it
        (a picture, then: no ``transform``); default: the map alone, whose pixels are
        the terrain's (:func:`legend` gives the panel on its own).
    :returns: an :class:`Image`, ``(height, width, 4)`` uint8 sRGB RGBA.
    :raises DrapeError: bad input or a failed render, with drape's message.
    """
    look = dict(size=size, supersample=supersample, no_layers=no_layers, backend=backend, quality=quality, colormap=colormap, view=view, legend=legend)
    if _is_xarray(scene):
        z, gt, crs = _xarray_elevation(scene, var, cell_size)
        if dem is not None:
            raise DrapeError("give either an elevation DataArray or dem=, not both")
        grid = True if on_dem_grid is None else on_dem_grid
        unplaced = cell_size if gt is None else None
        return render_array(z, geotransform=gt, crs=crs, cell_size=unplaced, sun=sun, layers=layers, on_dem_grid=grid, **look)  # type: ignore[arg-type]
    if var is not None or cell_size is not None:
        raise DrapeError("var= and cell_size= are for xarray input; a file's DEM says its own cells")
    texts, arrays = _layers(layers)
    return _image(_drape.render(_path(scene), dem=_path(dem), sun=_suns(sun), layers=texts, array_layers=arrays, on_dem_grid=bool(on_dem_grid), **look))  # type: ignore[arg-type]


def _placed_array(elevation: "np.typing.ArrayLike", geotransform: Optional[Sequence[float]]) -> Tuple[np.ndarray, Optional[List[float]]]:
    """An elevation array as float64 ``(rows, columns)`` and its geotransform as six
    numbers, each checked."""
    z = np.ascontiguousarray(elevation, dtype=np.float64)
    if z.ndim != 2:
        raise DrapeError(f"an elevation array must have 2 dimensions (rows, columns), got shape {z.shape}")
    gt = None if geotransform is None else [float(v) for v in geotransform]
    if gt is not None and len(gt) != 6:
        raise DrapeError(f"a geotransform has 6 numbers, got {len(gt)}")
    return z, gt


def render_array(
    elevation: "np.typing.ArrayLike",
    *,
    geotransform: Optional[Sequence[float]] = None,
    crs: Optional[str] = None,
    cell_size: Optional[float] = None,
    scene: Optional[PathLike] = None,
    size: Optional[Tuple[int, int]] = None,
    supersample: Optional[int] = None,
    no_layers: bool = False,
    backend: str = "auto",
    quality: Optional[str] = None,
    colormap: Optional[str] = None,
    sun: Union[None, Sun, Sequence[Sun]] = None,
    view: Optional[str] = None,
    layers: Union[None, Sequence[LayerArg], Dict[str, Any]] = None,
    on_dem_grid: bool = False,
    legend: bool = False,
) -> Image:
    """Render an elevation array (the look keywords as :func:`render` takes them).

    :param elevation: ``(rows, columns)`` elevations in metres, row 0 north; NaN where there
        is no data.
    :param geotransform: GDAL's six numbers ``(west, dx, 0, north, 0, -dy)`` in ``crs`` units;
        ``None``: no place on the Earth, square cells of ``cell_size`` metres (default 1).
    :param crs: the geotransform's CRS: ``"EPSG:n"``, a PROJ string or WKT.
    :param scene: a scene file whose layers, colour and lights to use (its DEM is replaced
        by the array); ``None``: the default layers.
    :param on_dem_grid: frame the plan view on the array's own grid (with a geotransform).
    :param legend: the legend panel beside the image, as :func:`render` takes it.
    :returns: an :class:`Image`, ``(height, width, 4)`` uint8 sRGB RGBA.
    :raises DrapeError: bad input, with drape's message (the array is named "the elevation array").
    """
    z, gt = _placed_array(elevation, geotransform)
    look = dict(size=size, supersample=supersample, no_layers=no_layers, backend=backend, quality=quality, colormap=colormap, view=view, legend=legend)
    texts, arrays = _layers(layers)
    placed = dict(geotransform=gt, crs=crs, cell_size=cell_size, scene=_path(scene))
    return _image(_drape.render_array(z, sun=_suns(sun), layers=texts, array_layers=arrays, on_dem_grid=on_dem_grid, **placed, **look))  # type: ignore[arg-type]


class ShapeMaps:
    """The shape analysis of a surface's final shading normals (``drape shape``): shape
    index S (-1 cup .. +1 cap) and curvedness C ((2/π) ln of the rms principal
    curvature in 1/m) on the analysis grid, ``(rows, columns)`` float32, row 0 north.
    Off the surface both are NaN; on flat points S is NaN and C is -inf.

    :ivar shape_index: S.
    :ivar curvedness: C.
    :ivar transform: GDAL's geotransform of the grid's pixel corners in ``crs`` units
        (a georeferenced DEM), else ``None``.
    :ivar crs: the CRS (``"EPSG:n"`` or a proj string), or ``None``.
    """

    def __init__(self, shape_index: np.ndarray, curvedness: np.ndarray, transform: Optional[Sequence[float]], crs: Optional[str]) -> None:
        self.shape_index = shape_index
        self.curvedness = curvedness
        self.transform: Optional[Tuple[float, ...]] = None if transform is None else tuple(float(v) for v in transform)
        self.crs = crs

    def __repr__(self) -> str:
        h, w = self.shape_index.shape
        return f"ShapeMaps({w} x {h} texels, crs={self.crs!r})"

    def to_xarray(self) -> Any:
        """S and C as an ``xarray.Dataset`` (variables ``shape_index`` and ``curvedness``,
        dims ``(y, x)``, coordinates the texel centres in the CRS; flats' C as NaN there,
        as GIS tools expect), with ``rio.write_crs`` and ``rio.write_transform`` applied
        when rioxarray is installed, so ``ds.shape_index.rio.to_raster(path)`` writes a
        GeoTIFF on the same grid."""
        import xarray as xr

        x, y = _centres(self.transform, self.shape_index.shape)
        c = np.where(np.isfinite(self.curvedness), self.curvedness, np.nan).astype(np.float32)
        ds = xr.Dataset(
            {"shape_index": (("y", "x"), self.shape_index), "curvedness": (("y", "x"), c)},
            coords={"x": x, "y": y},
            attrs={"crs": self.crs} if self.crs else {},
        )
        return _georeferenced(ds, self.transform, self.crs)


def shape(
    scene: Union[None, PathLike, Any] = None,
    *,
    dem: Optional[PathLike] = None,
    var: Optional[str] = None,
    geotransform: Optional[Sequence[float]] = None,
    crs: Optional[str] = None,
    cell_size: Optional[float] = None,
    no_layers: bool = False,
    quality: Optional[str] = None,
    layers: Union[None, Sequence[LayerArg], Dict[str, Any]] = None,
    estimator: str = "walking",
    walk: str = "forward",
    directions: Optional[int] = None,
    step: float = 1.0,
    flat_epsilon: float = 1e-4,
    max_side: int = 4096,
) -> ShapeMaps:
    """Shape analysis (``drape shape``): S and C of the final shading normals.

    :param scene: a scene file; an ``xarray.DataArray`` of elevations (or a Dataset with
        ``var``) placed by its coordinates and CRS, as :func:`render` takes it; a numpy
        elevation array placed by ``geotransform`` and ``crs`` (or ``cell_size``), as
        :func:`render_array` takes it; ``None`` with no ``dem``: the embedded default scene.
    :param dem: a DEM file, with the default layers unless ``no_layers``.
    :param layers: layers to add, as :func:`render` takes them.
    :param estimator: ``"walking"`` (the seed's) or ``"shape-operator"``.
    :param walk: ``"forward"`` or ``"central"`` (the walking estimator's walk).
    :param directions: walking directions (4..360; default: what ``quality`` picks).
    :param step: the step, texels (0 < step <= 64).
    :param flat_epsilon: flat where the normal turns less than this many radians a step.
    :param max_side: the analysis grid's longest side, texels (8..16384).
    :returns: a :class:`ShapeMaps`.
    :raises DrapeError: bad input, with drape's message.
    """
    texts, arrays = _layers(layers)
    kw = dict(no_layers=no_layers, quality=quality, layers=texts, array_layers=arrays, estimator=estimator, walk=walk, directions=directions, step=float(step), flat_epsilon=float(flat_epsilon), max_side=int(max_side))
    if _is_xarray(scene) or isinstance(scene, np.ndarray):
        if dem is not None:
            raise DrapeError("give either an elevation array or dem=, not both")
        if _is_xarray(scene):
            z, gt, found = _xarray_elevation(scene, var, cell_size)
            crs = crs or found
            unplaced = cell_size if gt is None else None
        else:
            if var is not None:
                raise DrapeError("var= picks a Dataset's variable")
            z, gt = _placed_array(scene, geotransform)
            unplaced = cell_size
        r = _drape.shape(None, elevation=np.ascontiguousarray(z, dtype=np.float64), geotransform=gt, crs=crs, cell_size=unplaced, **kw)  # type: ignore[arg-type]
    else:
        if var is not None or cell_size is not None or geotransform is not None:
            raise DrapeError("var=, cell_size= and geotransform= are for array input; a file's DEM says its own cells")
        r = _drape.shape(_path(scene), dem=_path(dem), **kw)  # type: ignore[arg-type]
    return ShapeMaps(*r)


def legend(
    scene: Optional[PathLike] = None,
    *,
    dem: Optional[PathLike] = None,
    no_layers: bool = False,
    size: Optional[Tuple[int, int]] = None,
) -> Optional[Image]:
    """The legend a render of the scene shows (each layer's sample spots and size, the
    colour bar), as an :class:`Image`; ``None`` where it has none.

    :param size: the ``(width, height)`` of the render it goes with, as :func:`render`
        takes it (a height of 0 follows the surface): the panel is laid out beside an image
        that tall and gives the spots' sizes in its pixels; default: the scene's size.
    """
    panel = _drape.legend(_path(scene), dem=_path(dem), no_layers=no_layers, size=size)
    return None if panel is None else Image(panel)


def render_tile(
    z: int,
    x: int,
    y: int,
    scene: Optional[PathLike] = None,
    *,
    dem: Optional[PathLike] = None,
    tile_size: int = 256,
    supersample: Optional[int] = None,
    scheme: Optional[str] = None,
) -> np.ndarray:
    """One map tile ``z/x/y`` (Web Mercator XYZ for a georeferenced DEM, else its own
    grid) as a ``(tile_size, tile_size, 4)`` uint8 array: the bytes ``drape tiles`` writes.
    For many tiles, open a :class:`TilePyramid` once instead."""
    p = TilePyramid(_path(scene), dem=_path(dem), zoom=(z, z), tile_size=tile_size, supersample=supersample, scheme=scheme)
    return p.render_tile(z, x, y)
