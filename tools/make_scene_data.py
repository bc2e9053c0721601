#!/usr/bin/env python3
"""Convert the sample rasters in ../shared/data into the small files under scenes/data.

Run from the repository root (needs numpy and tifffile):
    python3 tools/make_scene_data.py ../shared/data scenes/data

Outputs
- jacksboro.tif: the Jacksboro fault DEM (matplotlib sample data), int16 metres,
  Deflate-compressed GeoTIFF, EPSG:4326, 3 arc-second cells, row 0 north.
  The npz's ymin/ymax keys are swapped (ymin is the north edge).
- topobathy.tif: topography/bathymetry off the Pacific north-west (matplotlib sample
  data), float32 metres, 44% below sea level. Latitude ascends in the npz, so rows are
  flipped to put the north edge first; longitudes 234..238 E become -126..-122.
- volcano.asc: Maunga Whau (Auckland), 10 m grid, ESRI ASCII grid with a local origin.
"""
import json
import sys
from pathlib import Path

import numpy as np
import tifffile

GEOKEYS_WGS84 = [1, 1, 0, 3,
                 1024, 0, 1, 2,      # GTModelTypeGeoKey = geographic
                 1025, 0, 1, 1,      # GTRasterTypeGeoKey = PixelIsArea
                 2048, 0, 1, 4326]   # GeographicTypeGeoKey = WGS 84


def write_geotiff(path, array, west, north, dx, dy, nodata=None):
    tags = [
        (33550, 'd', 3, (dx, dy, 0.0), False),
        (33922, 'd', 6, (0.0, 0.0, 0.0, west, north, 0.0), False),
        (34735, 'H', len(GEOKEYS_WGS84), GEOKEYS_WGS84, False),
    ]
    if nodata is not None:
        tags.append((42113, 's', 0, str(nodata), False))
    tifffile.imwrite(path, array, compression='zlib', predictor=(array.dtype.kind in 'iu'),
                     extratags=tags, photometric='minisblack')


def main(src, dst):
    src, dst = Path(src), Path(dst)
    dst.mkdir(parents=True, exist_ok=True)

    j = np.load(src / 'jacksboro_fault_dem.npz')
    elev = j['elevation'].astype(np.int16)
    north = float(j['ymin'])  # swapped keys: ymin is the north edge
    write_geotiff(dst / 'jacksboro.tif', elev, float(j['xmin']), north,
                  float(j['dx']), float(j['dy']))

    t = np.load(src / 'topobathy.npz')
    topo = t['topo'].astype(np.float32)[::-1, :]
    lon = t['longitude'].astype(np.float64)
    lat = t['latitude'].astype(np.float64)
    dlon = (lon[-1] - lon[0]) / (len(lon) - 1)
    dlat = (lat[-1] - lat[0]) / (len(lat) - 1)
    west = lon[0] - dlon / 2 - 360.0
    north_edge = lat[-1] + dlat / 2
    write_geotiff(dst / 'topobathy.tif', np.ascontiguousarray(topo), west, north_edge,
                  dlon, dlat)

    v = json.load(open(src / 'volcano.json'))
    w, h = v['width'], v['height']
    vals = np.array(v['values'], dtype=np.float64).reshape(h, w)
    with open(dst / 'volcano.asc', 'w') as f:
        f.write(f"ncols {w}\nnrows {h}\nxllcorner 0\nyllcorner 0\ncellsize 10\nNODATA_value -9999\n")
        for row in vals:
            f.write(' '.join(f"{x:g}" for x in row) + '\n')


if __name__ == '__main__':
    main(*(sys.argv[1:3] if len(sys.argv) >= 3 else ('../shared/data', 'scenes/data')))
