"""Type hints of drape's native module (PyO3)."""

from typing import List, Optional, Tuple

import numpy as np

__version__: str

ArrayLayer = Tuple[str, np.ndarray, List[float], Optional[str], Optional[float]]
"""A layer given as an array: name, values (rows, columns; float64), GDAL geotransform,
CRS (None: the DEM's), sigma in metres (None: picked)."""

class DrapeError(Exception):
    """An error from drape, with the message the command line prints."""

def render(
    scene: Optional[str] = None,
    *,
    dem: Optional[str] = None,
    size: Optional[Tuple[int, int]] = None,
    supersample: Optional[int] = None,
    no_layers: bool = False,
    backend: str = "auto",
    quality: Optional[str] = None,
    colormap: Optional[str] = None,
    sun: Optional[List[Tuple[float, float]]] = None,
    view: Optional[str] = None,
    layers: Optional[List[str]] = None,
    array_layers: Optional[List[ArrayLayer]] = None,
    on_dem_grid: bool = False,
    legend: bool = False,
) -> Tuple[np.ndarray, Optional[Tuple[float, float, float, float, float, float]], Optional[str]]: ...
def render_array(
    elevation: np.ndarray,
    *,
    geotransform: Optional[List[float]] = None,
    crs: Optional[str] = None,
    cell_size: Optional[float] = None,
    scene: Optional[str] = None,
    size: Optional[Tuple[int, int]] = None,
    supersample: Optional[int] = None,
    no_layers: bool = False,
    backend: str = "auto",
    quality: Optional[str] = None,
    colormap: Optional[str] = None,
    sun: Optional[List[Tuple[float, float]]] = None,
    view: Optional[str] = None,
    layers: Optional[List[str]] = None,
    array_layers: Optional[List[ArrayLayer]] = None,
    on_dem_grid: bool = False,
    legend: bool = False,
) -> Tuple[np.ndarray, Optional[Tuple[float, float, float, float, float, float]], Optional[str]]: ...
def shape(
    scene: Optional[str] = None,
    *,
    dem: Optional[str] = None,
    elevation: Optional[np.ndarray] = None,
    geotransform: Optional[List[float]] = None,
    crs: Optional[str] = None,
    cell_size: Optional[float] = None,
    no_layers: bool = False,
    quality: Optional[str] = None,
    layers: Optional[List[str]] = None,
    array_layers: Optional[List[ArrayLayer]] = None,
    estimator: str = "walking",
    walk: str = "forward",
    directions: Optional[int] = None,
    step: float = 1.0,
    flat_epsilon: float = 1e-4,
    max_side: int = 4096,
) -> Tuple[np.ndarray, np.ndarray, Optional[Tuple[float, float, float, float, float, float]], Optional[str]]: ...
def legend(
    scene: Optional[str] = None, *, dem: Optional[str] = None, no_layers: bool = False, size: Optional[Tuple[int, int]] = None
) -> Optional[np.ndarray]: ...

class TilePyramid:
    """A map tile pyramid of a scene or DEM: the scene fixed once, any tile on demand."""

    def __init__(
        self,
        scene: Optional[str] = None,
        *,
        dem: Optional[str] = None,
        zoom: Optional[Tuple[int, int]] = None,
        tile_size: int = 256,
        supersample: Optional[int] = None,
        scheme: Optional[str] = None,
        max_tiles: int = 50000,
        no_layers: bool = False,
    ) -> None: ...
    def render_tile(self, z: int, x: int, y: int) -> np.ndarray:
        """Tile ``z/x/y`` as a ``(tile_size, tile_size, 4)`` uint8 array."""
    def write_tile(self, directory: str, z: int, x: int, y: int, resume: bool = True) -> str:
        """Writes ``directory/z/x/y.png`` atomically; returns "written", "kept" or "empty"."""
    def write_metadata(self, directory: str) -> None:
        """Writes tiles.json, index.html, Leaflet and legend.png."""
    def remove_temporaries(self, directory: str) -> int:
        """Removes temporary tile files a killed writer left; returns how many."""
    def tiles(self) -> List[Tuple[int, int, int]]:
        """Every tile ``(z, x, y)`` of the pyramid."""
    def tilejson(self) -> str:
        """The TileJSON document as JSON text."""
    def level_for_zoom(self, z: int) -> int:
        """The DEM level zoom ``z`` reads."""
    @property
    def zooms(self) -> Tuple[int, int]: ...
    @property
    def tile_size(self) -> int: ...
    @property
    def scheme(self) -> str: ...
    @property
    def bounds(self) -> Optional[Tuple[float, float, float, float]]: ...
