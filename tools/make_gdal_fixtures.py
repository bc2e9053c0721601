#!/usr/bin/env python3
"""Write small GeoTIFFs with GDAL itself (Debian python3-gdal), as mapping agencies' tools
do: tiled, compressed, predictors, half nodata. Each NAME.tif gets NAME.f32, the expected
cells as raw little-endian float32 (NaN = nodata), row 0 north.

    python3 tools/make_gdal_fixtures.py scenes/data/jacksboro.tif tests/data
"""
import sys
from pathlib import Path

import numpy as np
from osgeo import gdal

gdal.UseExceptions()


def write(dst, name, arr, dtype, nodata, options, gt, srs, point=False):
    drv = gdal.GetDriverByName('GTiff')
    h, w = arr.shape
    ds = drv.Create(str(dst / f'{name}.tif'), w, h, 1, dtype, options=options)
    ds.SetGeoTransform(gt)
    ds.SetProjection(srs)
    if point:
        ds.SetMetadataItem('AREA_OR_POINT', 'Point')
    band = ds.GetRasterBand(1)
    if nodata is not None:
        band.SetNoDataValue(nodata)
    band.WriteArray(arr)
    ds = None
    expect = arr.astype(np.float32)
    if nodata is not None:
        expect[arr == np.array(nodata).astype(arr.dtype)] = np.nan
    expect.astype('<f4').tofile(dst / f'{name}.f32')


def main(src, dst):
    dst = Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    ds = gdal.Open(src)
    full = ds.GetRasterBand(1).ReadAsArray()
    gt0 = ds.GetGeoTransform()
    srs = ds.GetProjection()
    # a 70 x 53 window, the south-east half set to nodata
    y0, x0, h, w = 100, 120, 53, 70
    win = full[y0:y0 + h, x0:x0 + w].astype(np.int16)
    gt = (gt0[0] + x0 * gt0[1], gt0[1], 0.0, gt0[3] + y0 * gt0[5], 0.0, gt0[5])
    jj, ii = np.mgrid[0:h, 0:w]
    half = (ii / w + jj / h) > 1.0
    # The whole DEM in 16 px LZW tiles: tiff 0.11.3 fails on this one ("no lzw end code
    # found"), the case docs/design.md section 11 describes.
    fh, fw = full.shape
    fj, fi = np.mgrid[0:fh, 0:fw]
    i16 = full.astype(np.int16).copy()
    i16[(fi / fw + fj / fh) > 1.0] = -32768
    write(dst, 'gdal_i16_tiled16_lzw_pred2', i16, gdal.GDT_Int16, -32768,
          ['TILED=YES', 'BLOCKXSIZE=16', 'BLOCKYSIZE=16', 'COMPRESS=LZW', 'PREDICTOR=2'], gt0, srs)
    f32 = win.astype(np.float32) + 0.25
    f32[half] = np.float32(-3.4028234663852886e+38)
    write(dst, 'gdal_f32_tiled32_deflate_pred3', f32, gdal.GDT_Float32, -3.4028234663852886e+38,
          ['TILED=YES', 'BLOCKXSIZE=32', 'BLOCKYSIZE=32', 'COMPRESS=DEFLATE', 'PREDICTOR=3'], gt, srs)
    write(dst, 'gdal_f32_strips_lzw_pred3', f32, gdal.GDT_Float32, -3.4028234663852886e+38,
          ['COMPRESS=LZW', 'PREDICTOR=3', 'BLOCKYSIZE=5'], gt, srs)
    u16 = (win.astype(np.int32) + 1000).astype(np.uint16)
    write(dst, 'gdal_u16_point_deflate', u16, gdal.GDT_UInt16, None,
          ['COMPRESS=DEFLATE'], gt, srs, point=True)
    for interleave in ('PIXEL', 'BAND'):
        drv = gdal.GetDriverByName('GTiff')
        name = f'gdal_two_bands_{interleave.lower()}'
        two = drv.Create(str(dst / f'{name}.tif'), w, h, 2, gdal.GDT_Int16,
                         options=[f'INTERLEAVE={interleave}', 'COMPRESS=DEFLATE'])
        two.SetGeoTransform(gt)
        two.SetProjection(srs)
        two.GetRasterBand(1).WriteArray(win)
        two.GetRasterBand(2).WriteArray(np.full_like(win, 255))
        two = None
        win.astype('<f4').tofile(dst / f'{name}.f32')
    i32 = win.astype(np.int32) * 1000
    write(dst, 'gdal_i32_zstd', i32, gdal.GDT_Int32, None, ['COMPRESS=ZSTD', 'TILED=YES'], gt, srs)


if __name__ == '__main__':
    main(sys.argv[1], sys.argv[2])
