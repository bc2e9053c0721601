"""drape: several spatial variables on one terrain at once, as data-driven bumps.

DDS bump-mapping (A. Bokinsky, *Multivariate data visualization with data-driven
spots*, 2003): each data layer gets Gaussian spots of its own size, its data raises them
as bumps or sinks them as dimples, and the layers add up on the terrain, lit by two
lights with Phong's model.

- :func:`render` renders a scene file, a DEM file or the embedded default scene;
- :func:`render_array` renders a numpy elevation array placed by a geotransform;
- :func:`legend` returns the legend panel a render shows;
- :class:`TilePyramid` renders map tiles (Web Mercator XYZ or the DEM's own grid),
  the same bytes as ``drape tiles``;
- :mod:`drape.dask` builds a whole pyramid on a Dask cluster.

Images are ``(height, width, 4)`` uint8 sRGB RGBA arrays, row 0 at the top (north);
alpha is the fraction of each pixel's samples that fall on the terrain. Errors are
:class:`DrapeError`, with the messages the command line prints.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple, Union
import os

import numpy as np

from ._drape import DrapeError, TilePyramid, __version__
from . import _drape

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["DrapeError", "TilePyramid", "render", "render_array", "legend", "render_tile", "__version__"]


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


def render(
    scene: Optional[PathLike] = None,
    *,
    dem: Optional[PathLike] = None,
    size: Optional[Tuple[int, int]] = None,
    supersample: Optional[int] = None,
    no_layers: bool = False,
    backend: str = "auto",
    quality: Optional[str] = None,
    colormap: Optional[str] = None,
    sun: Union[None, Sun, Sequence[Sun]] = None,
    view: Optional[str] = None,
    layers: Optional[Sequence[str]] = None,
) -> np.ndarray:
    """Render a scene to an image.

    :param scene: a scene file (TOML); ``None`` with no ``dem``: the embedded default scene.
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
    :param layers: layers to add, each ``"NAME=SOURCE[:SIGMA]"`` as ``--layer`` takes it.
    :returns: ``(height, width, 4)`` uint8 sRGB RGBA.
    :raises DrapeError: bad input or a failed render, with drape's message.
    """
    return _drape.render(
        _path(scene),
        dem=_path(dem),
        size=size,
        supersample=supersample,
        no_layers=no_layers,
        backend=backend,
        quality=quality,
        colormap=colormap,
        sun=_suns(sun),
        view=view,
        layers=None if layers is None else list(layers),
    )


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
    layers: Optional[Sequence[str]] = None,
) -> np.ndarray:
    """Render an elevation array (the look keywords as :func:`render` takes them).

    :param elevation: ``(rows, columns)`` elevations in metres, row 0 north; NaN where there
        is no data.
    :param geotransform: GDAL's six numbers ``(west, dx, 0, north, 0, -dy)`` in ``crs`` units;
        ``None``: no place on the Earth, square cells of ``cell_size`` metres (default 1).
    :param crs: the geotransform's CRS: ``"EPSG:n"``, a PROJ string or WKT.
    :param scene: a scene file whose layers, colour and lights to use (its DEM is replaced
        by the array); ``None``: the default layers.
    :returns: ``(height, width, 4)`` uint8 sRGB RGBA.
    :raises DrapeError: bad input, with drape's message (the array is named "the elevation array").
    """
    z = np.ascontiguousarray(elevation, dtype=np.float64)
    if z.ndim != 2:
        raise DrapeError(f"an elevation array must have 2 dimensions (rows, columns), got shape {z.shape}")
    gt = None if geotransform is None else [float(v) for v in geotransform]
    if gt is not None and len(gt) != 6:
        raise DrapeError(f"a geotransform has 6 numbers, got {len(gt)}")
    return _drape.render_array(
        z,
        geotransform=gt,
        crs=crs,
        cell_size=cell_size,
        scene=_path(scene),
        size=size,
        supersample=supersample,
        no_layers=no_layers,
        backend=backend,
        quality=quality,
        colormap=colormap,
        sun=_suns(sun),
        view=view,
        layers=None if layers is None else list(layers),
    )


def legend(scene: Optional[PathLike] = None, *, dem: Optional[PathLike] = None, no_layers: bool = False) -> Optional[np.ndarray]:
    """The legend a render of the scene shows (each layer's sample spots and size, the
    colour bar), as a ``(height, width, 4)`` uint8 array; ``None`` where it has none."""
    return _drape.legend(_path(scene), dem=_path(dem), no_layers=no_layers)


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
