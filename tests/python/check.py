"""Checks of drape's Python package (run by tests/python.rs with the venv's Python).

usage: python check.py SCENE.toml CLI_TILES_DIR WORK_DIR MIN_ZOOM MAX_ZOOM

CLI_TILES_DIR holds `drape tiles SCENE.toml --zoom MIN..MAX`'s output. Prints one JSON
line of facts; any failed check raises.
"""

import json
import os
import signal
import sys
import threading
import time

import numpy as np

import drape
import drape.dask


def tile_files(root):
    out = {}
    for dirpath, _, names in os.walk(root):
        for n in names:
            rel = os.path.relpath(os.path.join(dirpath, n), root)
            if n.endswith(".png") and os.sep in rel:
                with open(os.path.join(dirpath, n), "rb") as f:
                    out[rel] = f.read()
    return out


def temporaries(root):
    return [n for _, _, names in os.walk(root) for n in names if ".tmp" in n]


def same_tiles(a, b, what):
    assert set(a) == set(b), f"{what}: tile sets differ: {sorted(set(a) ^ set(b))[:5]}"
    bad = [k for k in a if a[k] != b[k]]
    assert not bad, f"{what}: {len(bad)} tiles differ in bytes, e.g. {bad[:3]}"


def expect_error(call, needle):
    try:
        call()
    except drape.DrapeError as e:
        assert needle in str(e), f"{needle!r} not in {e}"
    else:
        raise AssertionError(f"no error for {needle}")


def xarray_checks(work, facts):
    """DataArrays in (projected with rioxarray's CRS, geographic from lon/lat alone, a
    Dataset's variable), Images out: on the input's own grid, their transform and CRS,
    to_xarray() written back out by rioxarray, _repr_png_, __array__, pickling."""
    import pickle
    import struct
    import zlib

    import rioxarray  # noqa: F401
    import xarray as xr

    rng = np.random.default_rng(11)
    z = 200 + rng.normal(size=(90, 120)).cumsum(0).cumsum(1)
    # projected: UTM 16N, 30 m cells, x/y at cell centres, the CRS from rioxarray
    x = 740015.0 + 30.0 * np.arange(120)
    y = 3988985.0 - 30.0 * np.arange(90)
    utm = xr.DataArray(z, dims=("y", "x"), coords={"x": x, "y": y}).rio.write_crs("EPSG:32616")
    img = drape.render(utm, quality="fixed")
    assert isinstance(img, drape.Image) and isinstance(img, np.ndarray), type(img)
    assert img.shape == (90, 120, 4), f"not on the DataArray's grid: {img.shape}"
    assert img.crs == "EPSG:32616", img.crs
    want = (740000.0, 30.0, 0.0, 3989000.0, 0.0, -30.0)
    assert np.allclose(img.transform, want, rtol=0, atol=1e-6), img.transform
    # the same cells as a numpy array with its geotransform: the same pixels
    same = drape.render_array(z, geotransform=want, crs="EPSG:32616", quality="fixed", on_dem_grid=True)
    assert np.array_equal(np.asarray(img), np.asarray(same)), "DataArray and array renders differ"
    # a south-up DataArray (y ascending) is the same terrain
    flipped = drape.render(utm.isel(y=slice(None, None, -1)), quality="fixed")
    assert np.array_equal(np.asarray(flipped), np.asarray(img)), "a south-up DataArray rendered otherwise"
    # out: a georeferenced DataArray rioxarray writes back out on the same grid
    out = img.to_xarray()
    assert out.dims == ("band", "y", "x") and out.shape == (4, 90, 120), out.shape
    assert np.allclose(out.x.values, x) and np.allclose(out.y.values, y)
    assert out.rio.crs.to_epsg() == 32616, out.rio.crs
    tif = os.path.join(work, "xarray_out.tif")
    out.rio.to_raster(tif)
    back = rioxarray.open_rasterio(tif)
    assert back.rio.crs.to_epsg() == 32616 and np.allclose(back.rio.transform().to_gdal(), want), back.rio.transform()
    assert np.array_equal(back.values, out.values)
    # notebooks: a PNG of the right size; numpy: a plain array; Dask: pickled whole
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", png[16:24]) == (120, 90), png[:24]
    idat = struct.unpack(">I", png[33:37])[0]
    assert png[37:41] == b"IDAT" and len(zlib.decompress(png[41 : 41 + idat])) == 90 * (1 + 120 * 4)
    plain = np.asarray(img)
    assert type(plain) is np.ndarray and plain.shape == img.shape
    again = pickle.loads(pickle.dumps(img))
    assert isinstance(again, drape.Image) and again.transform == img.transform and again.crs == img.crs
    assert np.array_equal(np.asarray(again), plain)
    # geographic: lon/lat coordinates with no CRS are WGS 84 (CF); 3 arc-second cells
    step = 1.0 / 1200
    lon = -84.0 + step * (np.arange(120) + 0.5)
    lat = 37.0 - step * (np.arange(90) + 0.5)
    geo = xr.DataArray(z, dims=("lat", "lon"), coords={"lon": lon, "lat": lat})
    gimg = drape.render(geo, quality="fixed")
    assert gimg.shape == (90, 120, 4) and gimg.crs == "EPSG:4326", (gimg.shape, gimg.crs)
    assert np.allclose(gimg.transform, (-84.0, step, 0.0, 37.0, 0.0, -step), rtol=0, atol=1e-9), gimg.transform
    gout = gimg.to_xarray()
    assert gout.rio.crs.to_epsg() == 4326 and np.allclose(gout.x.values, lon) and np.allclose(gout.y.values, lat)
    # a smaller size: an integer decimation of the grid
    half = drape.render(utm, size=(60, 0), quality="fixed")
    assert half.shape[:2] == (45, 60) and np.allclose(half.transform[1], 60.0), (half.shape, half.transform)
    # a Dataset: its one variable, or the one var= names; refused when it cannot tell
    ds = xr.Dataset({"elevation": utm, "other": utm * 0})
    assert drape.render(ds, var="elevation", quality="fixed").shape == (90, 120, 4)
    assert drape.render(ds[["elevation"]], quality="fixed").shape == (90, 120, 4)
    expect_error(lambda: drape.render(ds), "var=")
    expect_error(lambda: drape.render(ds, var="nosuch"), "nosuch")
    # no usable coordinates: refused unless cell_size= (never a silent 1 m)
    bare = xr.DataArray(z, dims=("row", "col"))
    expect_error(lambda: drape.render(bare), "cell_size=")
    unplaced = drape.render(bare, cell_size=30.0, size=(120, 0), quality="fixed")
    assert unplaced.shape[1] == 120 and unplaced.transform is None and unplaced.crs is None
    facts["xarray"] = {"projected": list(img.transform), "geographic": list(gimg.transform)}


def layer_and_shape_checks(work, facts):
    """Layers given as DataArrays (placed by their coordinates and CRS, reprojected like a
    raster file, the same pixels as that file gives), and drape.shape on DataArrays and
    files: georeferenced S and C, to_xarray() written back out by rioxarray."""
    import rioxarray
    import xarray as xr

    rng = np.random.default_rng(5)
    z = 300 + rng.normal(size=(90, 120)).cumsum(0).cumsum(1)
    x = 740015.0 + 30.0 * np.arange(120)
    y = 3988985.0 - 30.0 * np.arange(90)
    utm = xr.DataArray(z, dims=("y", "x"), coords={"x": x, "y": y}).rio.write_crs("EPSG:32616")
    want = (740000.0, 30.0, 0.0, 3989000.0, 0.0, -30.0)
    # a data layer on its own coarser grid (UTM too), and the same raster as a file
    rain = xr.DataArray(
        rng.uniform(0, 50, size=(30, 40)),
        dims=("y", "x"),
        coords={"x": 740045.0 + 90.0 * np.arange(40), "y": 3988955.0 - 90.0 * np.arange(30)},
    ).rio.write_crs("EPSG:32616")
    rain_tif = os.path.join(work, "rain.tif")
    rain.rio.to_raster(rain_tif)
    by_array = drape.render(utm, layers=[("rain", rain, 240.0)], quality="fixed")
    by_file = drape.render(utm, layers=[f"rain={rain_tif}:240"], quality="fixed")
    assert np.array_equal(np.asarray(by_array), np.asarray(by_file)), "a DataArray layer differs from its file"
    assert not np.array_equal(np.asarray(by_array), np.asarray(drape.render(utm, quality="fixed"))), "the layer changed nothing"
    as_dict = drape.render(utm, layers={"rain": (rain, 240.0)}, quality="fixed")
    assert np.array_equal(np.asarray(as_dict), np.asarray(by_array)), "the dict form differs"
    # in another CRS (lon/lat, WGS 84): reprojected onto the DEM, as a file would be
    lon = np.linspace(-84.345, -84.290, 40)
    lat = np.linspace(36.022, 35.985, 30)
    geo_rain = xr.DataArray(rng.uniform(0, 1, size=(30, 40)), dims=("lat", "lon"), coords={"lon": lon, "lat": lat})
    geo_tif = os.path.join(work, "geo_rain.tif")
    geo_rain.rio.set_spatial_dims("lon", "lat").rio.write_crs("EPSG:4326").rio.to_raster(geo_tif)
    g_array = drape.render(utm, layers=[("wet", geo_rain, 240.0)], quality="fixed")
    g_file = drape.render(utm, layers=[f"wet={geo_tif}:240"], quality="fixed")
    assert np.array_equal(np.asarray(g_array), np.asarray(g_file)), "a lon/lat DataArray layer differs from its file"
    # refused, naming the layer
    expect_error(lambda: drape.render(utm, layers=[("bare", xr.DataArray(z, dims=("r", "c")))]), "layer 'bare'")
    expect_error(lambda: drape.render(utm, layers=[("np", z)]), "layer 'np'")
    expect_error(lambda: drape.render(utm, layers=[("neg", rain, -5.0)]), "sigma")
    # shape: S and C over the DEM's extent, georeferenced (finer than its cells where the
    # layers' maps are, as drape shape analyses them), the bare terrain on its own grid
    lay = drape.shape(utm, max_side=600)
    h, w = lay.shape_index.shape
    t = lay.transform
    assert max(h, w) <= 600 and lay.crs == "EPSG:32616", (lay.shape_index.shape, lay.crs)
    assert np.allclose([t[0], t[3], t[1] * w, t[5] * h], [740000.0, 3989000.0, 3600.0, -2700.0], rtol=1e-9), t
    sm = drape.shape(utm, no_layers=True)
    assert isinstance(sm, drape.ShapeMaps), type(sm)
    assert sm.shape_index.shape == (90, 120) and sm.shape_index.dtype == np.float32, sm.shape_index.shape
    assert sm.crs == "EPSG:32616" and np.allclose(sm.transform, want, rtol=0, atol=1e-6), (sm.crs, sm.transform)
    s = sm.shape_index[np.isfinite(sm.shape_index)]
    assert s.size > 0.9 * sm.shape_index.size and s.min() >= -1 and s.max() <= 1, (s.size, s.min(), s.max())
    # the same DEM as a file: the same maps
    dem_tif = os.path.join(work, "utm_dem.tif")
    utm.rio.to_raster(dem_tif)
    from_file = drape.shape(dem=dem_tif, no_layers=True)
    assert np.array_equal(from_file.shape_index, sm.shape_index, equal_nan=True), "shape of the file differs"
    assert np.array_equal(from_file.curvedness, sm.curvedness, equal_nan=True)
    assert from_file.crs == "EPSG:32616" and np.allclose(from_file.transform, want, rtol=0, atol=1e-6)
    # the estimator and its settings, a layer given as a DataArray
    op = drape.shape(utm, no_layers=True, estimator="shape-operator")
    assert op.shape_index.shape == (90, 120) and not np.array_equal(op.shape_index, sm.shape_index, equal_nan=True)
    rained = drape.shape(utm, layers=[("rain", rain, 240.0)], max_side=600)
    assert rained.shape_index.shape == lay.shape_index.shape and not np.array_equal(rained.shape_index, lay.shape_index, equal_nan=True)
    expect_error(lambda: drape.shape(utm, directions=2), "--directions")
    expect_error(lambda: drape.shape(utm, estimator="guess"), "guess")
    # out: a Dataset rioxarray writes back out on the same grid
    ds = sm.to_xarray()
    assert set(ds.data_vars) == {"shape_index", "curvedness"} and ds.rio.crs.to_epsg() == 32616
    out = os.path.join(work, "shape_index_out.tif")
    ds.shape_index.rio.to_raster(out)
    back = rioxarray.open_rasterio(out)
    assert np.allclose(back.rio.transform().to_gdal(), want) and np.array_equal(back.values[0], sm.shape_index, equal_nan=True)
    # a geographic DataArray: its lon/lat grid
    step = 1.0 / 1200
    geo = xr.DataArray(z, dims=("lat", "lon"), coords={"lon": -84.0 + step * (np.arange(120) + 0.5), "lat": 37.0 - step * (np.arange(90) + 0.5)})
    gs = drape.shape(geo, no_layers=True)
    assert gs.crs == "EPSG:4326" and np.allclose(gs.transform, (-84.0, step, 0.0, 37.0, 0.0, -step), rtol=0, atol=1e-9), gs.transform
    # a numpy array with a geotransform, and unplaced with cell_size
    ns = drape.shape(z, geotransform=want, crs="EPSG:32616", no_layers=True)
    assert np.array_equal(ns.shape_index, sm.shape_index, equal_nan=True)
    assert drape.shape(z, cell_size=30.0, no_layers=True).transform is None
    facts["shape"] = {"texels": list(sm.shape_index.shape), "finite": int(s.size)}


def main():
    scene, cli_dir, work, z0, z1 = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
    facts = {}
    # the API: images, arrays, legend, errors
    img = drape.render(scene, size=(200, 0))
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] == 200 and img.shape[2] == 4, img.shape
    assert img[..., 3].max() == 255
    rng = np.random.default_rng(7)
    z = rng.normal(size=(120, 160)).cumsum(0).cumsum(1)
    a = drape.render_array(z, geotransform=(740000, 30, 0, 3989000, 0, -30), crs="EPSG:32616", size=(160, 0))
    assert a.shape == (120, 160, 4), a.shape
    b = drape.render_array(z.astype(np.float32), cell_size=30.0, size=(160, 0))
    assert b.shape == (120, 160, 4)
    # the command line's look keywords: the same image as the flags give, errors naming them
    look = drape.render(scene, size=(120, 0), quality="fixed", colormap="magma", sun=(315, 45), view="plan", layers=["e=elevation:900"])
    assert look.shape[1] == 120 and look[..., 3].max() == 255, look.shape
    facts["look_mean"] = float(look[..., :3].mean())
    plain = drape.render(scene, size=(120, 0), quality="fixed")
    assert not np.array_equal(look, plain), "the look keywords changed nothing"
    for kw, needle in [
        (dict(view="sideways"), "view=:"),
        (dict(sun=(10, 95)), "sun=:"),
        (dict(layers=["nothing"]), "layers=:"),
        (dict(quality="superb"), "superb"),
        (dict(colormap="nosuch"), "nosuch"),
    ]:
        try:
            drape.render(scene, size=(64, 0), **kw)
        except drape.DrapeError as e:
            assert needle in str(e), f"{needle!r} not in {e}"
        else:
            raise AssertionError(f"no error for {kw}")
    # the CLI's PNG composition: the map, its legend panel beside it
    framed = drape.render(scene, size=(200, 0), legend=True)
    h0 = img.shape[0]
    assert framed.shape[1] > 200 and framed.shape[0] >= h0 and framed.transform is None, framed.shape
    assert np.array_equal(np.asarray(framed)[:h0, :200], np.asarray(img)), "the map beside the legend differs"
    # typed, readable signatures: no default shows as Ellipsis
    import inspect

    for f in (drape.render, drape.render_array, drape.shape, drape.legend, drape.TilePyramid):
        sig = str(inspect.signature(f))
        assert "Ellipsis" not in sig, f"{f.__name__}{sig}"
    assert "max_tiles=50000" in str(inspect.signature(drape.TilePyramid)), inspect.signature(drape.TilePyramid)
    leg = drape.legend(scene)
    assert leg is not None and leg.shape[2] == 4 and leg.shape[0] > 50
    # the legend of a render of a given size: beside an image that tall
    tall = drape.legend(scene, size=(300, 900))
    assert tall is not None and tall.shape[0] == 900, (tall.shape, leg.shape)
    assert isinstance(tall, drape.Image) and tall._repr_png_()[:4] == b"\x89PNG"
    for call, needle in [
        (lambda: drape.render(os.path.join(work, "missing.toml")), "missing.toml"),
        (lambda: drape.render_array(np.zeros((4, 4)), geotransform=(0, 1, 0.5, 0, 0, -1)), "north-up"),
        (lambda: drape.render_array(np.zeros(5)), "2 dimensions"),
        (lambda: drape.TilePyramid(scene, zoom=(0, 20), max_tiles=10), "--max-tiles"),
        (lambda: drape.render_array(np.full((8, 8), np.nan)), "the elevation array"),
    ]:
        expect_error(call, needle)
    xarray_checks(work, facts)
    layer_and_shape_checks(work, facts)
    # one tile, in memory and written, the CLI's bytes
    cli = tile_files(cli_dir)
    p = drape.TilePyramid(scene, zoom=(z0, z1))
    assert len(p.tiles()) >= len(cli), (len(p.tiles()), len(cli))
    first = sorted(cli)[0]
    tz, tx, ty = (int(v) for v in first[:-4].split(os.sep))
    try:
        p.render_tile(3, 9, 0)
    except drape.DrapeError as e:
        assert "8 x 8 tiles" in str(e), e
    else:
        raise AssertionError("no error for a tile outside its zoom")
    t = p.render_tile(tz, tx, ty)
    assert t.shape == (256, 256, 4) and t[..., 3].max() == 255
    one = os.path.join(work, "one")
    assert p.write_tile(one, tz, tx, ty) == "written"
    assert p.write_tile(one, tz, tx, ty) == "kept"
    with open(os.path.join(one, first), "rb") as f:
        assert f.read() == cli[first], "TilePyramid.write_tile wrote other bytes than drape tiles"
    # the pyramid on a LocalCluster of 2 worker processes: the CLI's bytes
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, Client(cluster) as client:
        facts["dashboard"] = client.dashboard_link
        out = os.path.join(work, "dask")
        r = drape.dask.render_pyramid(out, scene, zoom=(z0, z1), client=client, block=2, progress=False)
        same_tiles(tile_files(out), cli, "LocalCluster")
        assert r["written"] == len(cli) and r["written"] + r["empty"] == len(p.tiles()), r
        assert os.path.isfile(os.path.join(out, "tiles.json")) and os.path.isfile(os.path.join(out, "index.html"))
        facts["cluster"] = r
        # an error in a worker arrives in the caller as drape.DrapeError, message intact
        try:
            client.submit(drape.render, os.path.join(work, "missing_on_worker.toml")).result()
        except drape.DrapeError as e:
            assert type(e).__module__ == "drape" and "missing_on_worker.toml" in str(e), (type(e), e)
        else:
            raise AssertionError("no error from the worker")
        # progress off a terminal (a log): at most a line per tenth of the tasks
        import contextlib
        import io

        log = io.StringIO()
        with contextlib.redirect_stdout(log):
            logged = drape.dask.render_pyramid(os.path.join(work, "logged"), scene, zoom=(z0, z1), client=client, block=1)
        lines = [l for l in log.getvalue().splitlines() if l.strip()]
        assert 1 <= len(lines) <= 10 and "\r" not in log.getvalue(), lines
        assert lines[-1].startswith("drape tiles: 100 %") and f"of {logged['tasks']} tasks" in lines[-1], lines
        facts["progress_lines"] = len(lines)
        # resumable: a rerun writes nothing
        r2 = drape.dask.render_pyramid(out, scene, zoom=(z0, z1), client=client, progress=False)
        assert r2["written"] == 0 and r2["kept"] == len(cli), r2
        # a worker killed mid-run: its tasks run again elsewhere, no tile is lost or torn
        killed = os.path.join(work, "killed")
        pids = list(client.run(os.getpid).values())
        done = {}
        run = threading.Thread(
            target=lambda: done.update(
                drape.dask.render_pyramid(killed, scene, zoom=(z0, z1), client=client, block=1, progress=False)
            )
        )
        run.start()
        deadline = time.time() + 60
        while time.time() < deadline and len(tile_files(killed)) < 2:
            time.sleep(0.01)
        written_before = len(tile_files(killed))
        os.kill(pids[0], signal.SIGKILL)
        run.join(timeout=300)
        assert not run.is_alive(), "the run did not finish after a worker was killed"
        assert done, "the run failed after a worker was killed"
        same_tiles(tile_files(killed), cli, "after a killed worker")
        assert not temporaries(killed), temporaries(killed)
        facts["killed_after_tiles"] = written_before
        facts["tiles"] = len(cli)
    print(json.dumps(facts))


if __name__ == "__main__":
    main()
