"""Tile pyramids computed by a Dask distributed cluster (``pip install 'drape[dask]'``).

One task per block of ``block x block`` neighbouring tiles of one zoom; every task
opens the pyramid once per worker process (the scene fixed as ``drape tiles`` fixes it,
so the tiles are the same bytes) and writes its tiles into a directory every worker can
reach (a shared or network file system, or the local disk for a ``LocalCluster``). Each
tile is written under a temporary name and renamed, so a reader never sees half a tile;
a worker that dies mid-block loses nothing but its block, which Dask runs again on
another worker, and a rerun skips the tiles already written (``resume``). Progress shows
on Dask's dashboard (the task stream of ``drape-tiles``) and as Dask's progress bar on a
terminal or in a notebook; in logs, one line per tenth of the tasks.

Works with any scheduler: pass a ``distributed.Client``, a scheduler ``address``
(``"tcp://host:8786"``, e.g. from dask-jobqueue or the Dask Kubernetes operator), or
neither for a ``LocalCluster`` on this machine.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Dict, List, Optional, Tuple, Union

from . import TilePyramid

Tile = Tuple[int, int, int]
_Key = Tuple[Optional[str], Optional[str], Optional[Tuple[int, int]], int, Optional[int], Optional[str], int, bool]

# per process: the pyramid of each argument set, opened once
_PYRAMIDS: Dict[_Key, TilePyramid] = {}


def _pyramid(key: _Key) -> TilePyramid:
    p = _PYRAMIDS.get(key)
    if p is None:
        scene, dem, zoom, tile_size, supersample, scheme, max_tiles, no_layers = key
        p = TilePyramid(
            scene,
            dem=dem,
            zoom=zoom,
            tile_size=tile_size,
            supersample=supersample,
            scheme=scheme,
            max_tiles=max_tiles,
            no_layers=no_layers,
        )
        _PYRAMIDS[key] = p
    return p


def _write_block(key: _Key, directory: str, tiles: List[Tile], resume: bool) -> Dict[str, int]:
    """A task: writes `tiles` into `directory`; returns how many were written, kept, empty."""
    p = _pyramid(key)
    counts = {"written": 0, "kept": 0, "empty": 0}
    for z, x, y in tiles:
        counts[p.write_tile(directory, z, x, y, resume)] += 1
    return counts


def blocks_of(tiles: List[Tile], block: int) -> List[List[Tile]]:
    """`tiles` grouped into blocks of up to `block x block` neighbouring tiles of one zoom."""
    groups: Dict[Tuple[int, int, int], List[Tile]] = {}
    for z, x, y in tiles:
        groups.setdefault((z, x // block, y // block), []).append((z, x, y))
    return [groups[k] for k in sorted(groups)]


def _interactive(stream: Any) -> bool:
    """True on a terminal or in a Jupyter kernel, where a progress bar redraws in place."""
    shell = sys.modules.get("IPython")
    if shell is not None:
        ip = getattr(shell, "get_ipython", lambda: None)()
        if ip is not None and type(ip).__name__ == "ZMQInteractiveShell":
            return True
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _show_progress(futures: list, bar: Any, stream: Any = None) -> None:
    """Waits for `futures`, showing Dask's own bar (`bar`) on a terminal or in a notebook;
    elsewhere (logs, CI) one line each time another tenth of the tasks is done."""
    from dask.distributed import as_completed

    stream = sys.stdout if stream is None else stream
    if _interactive(stream):
        bar(futures)
        print(file=stream)
        return
    started = time.perf_counter()
    total, done, next_tenth = len(futures), 0, 1
    for _ in as_completed(futures):
        done += 1
        if done * 10 >= next_tenth * total:
            print(f"drape tiles: {100 * done // total} % ({done} of {total} tasks, {time.perf_counter() - started:.1f} s)", file=stream, flush=True)
            next_tenth = done * 10 // total + 1


def render_pyramid(
    directory: Union[str, "os.PathLike[str]"],
    scene: Optional[Union[str, "os.PathLike[str]"]] = None,
    *,
    dem: Optional[Union[str, "os.PathLike[str]"]] = None,
    zoom: Optional[Tuple[int, int]] = None,
    tile_size: int = 256,
    supersample: Optional[int] = None,
    scheme: Optional[str] = None,
    max_tiles: int = 50_000,
    no_layers: bool = False,
    client=None,
    address: Optional[str] = None,
    block: int = 4,
    resume: bool = True,
    progress: bool = True,
) -> Dict[str, float]:
    """Render a whole tile pyramid on a Dask cluster: the tiles, tiles.json, index.html.

    :param directory: where the pyramid goes; every worker must reach it at this path.
    :param scene, dem, zoom, tile_size, supersample, scheme, max_tiles, no_layers: as
        ``drape tiles`` (files must be at the same path on every worker).
    :param client: a ``distributed.Client``; else one for ``address``; else a ``LocalCluster``.
    :param block: tiles per task along each axis (1: one task per tile).
    :param resume: keep tiles already written (a rerun finishes an interrupted pyramid).
    :param progress: show progress: Dask's own bar on a terminal or in a notebook, else
        (logs, CI) a line each time another tenth of the tasks is done.
    :returns: counts of tiles ``written``, ``kept`` and ``empty``, ``tasks``, ``seconds``.
    :raises DrapeError: bad input, before any task runs.
    """
    from dask.distributed import Client, LocalCluster
    from dask.distributed import progress as dask_progress

    directory = os.path.abspath(os.fspath(directory))
    absolute = lambda p: None if p is None else os.path.abspath(os.fspath(p))
    key: _Key = (absolute(scene), absolute(dem), None if zoom is None else (int(zoom[0]), int(zoom[1])),
                 int(tile_size), None if supersample is None else int(supersample), scheme, int(max_tiles), bool(no_layers))
    started = time.perf_counter()
    pyramid = _pyramid(key)  # refuses bad input here, on the client
    os.makedirs(directory, exist_ok=True)
    pyramid.write_metadata(directory)
    tiles = pyramid.tiles()
    kept = 0
    if resume:
        todo = [t for t in tiles if not os.path.isfile(os.path.join(directory, str(t[0]), str(t[1]), f"{t[2]}.png"))]
        kept = len(tiles) - len(todo)
        tiles = todo
    groups = blocks_of(tiles, max(1, int(block)))
    own = None
    if client is None:
        own = Client(address) if address else Client(LocalCluster(processes=True, threads_per_worker=1))
        client = own
    try:
        futures = client.map(
            _write_block,
            [key] * len(groups),
            [directory] * len(groups),
            groups,
            [resume] * len(groups),
            key=[f"drape-tiles-{g[0][0]}-{g[0][1]}-{g[0][2]}" for g in groups],
            pure=False,
        )
        if progress and futures:
            _show_progress(futures, dask_progress)
        results = client.gather(futures)
    finally:
        if own is not None:
            cluster = getattr(own, "cluster", None)
            own.close()
            if cluster is not None:
                cluster.close()
    counts = {"written": 0, "kept": kept, "empty": 0}
    for r in results:
        for k, v in r.items():
            counts[k] += v
    pyramid.remove_temporaries(directory)
    return {**counts, "tasks": len(groups), "seconds": time.perf_counter() - started}


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m drape.dask OUT_DIR [SCENE] [--dem FILE] [--zoom MIN..MAX] [--scheduler ADDRESS]``."""
    import argparse

    from . import DrapeError

    ap = argparse.ArgumentParser(prog="python -m drape.dask", description=__doc__.split("\n\n")[0])
    ap.add_argument("output")
    ap.add_argument("scene", nargs="?")
    ap.add_argument("--dem")
    ap.add_argument("--zoom", help="MIN..MAX")
    ap.add_argument("--tile-size", type=int, default=256)
    ap.add_argument("--supersample", type=int, default=None)
    ap.add_argument("--scheme", choices=["mercator", "grid"])
    ap.add_argument("--max-tiles", type=int, default=50_000)
    ap.add_argument("--block", type=int, default=4)
    ap.add_argument("--scheduler", help="a Dask scheduler address; default: a LocalCluster")
    ap.add_argument("--workers", type=int, help="LocalCluster workers (default: one per core)")
    ap.add_argument("--overwrite", action="store_true")
    a = ap.parse_args(argv)
    zoom = None
    if a.zoom:
        lo, _, hi = a.zoom.partition("..")
        zoom = (int(lo), int(hi or lo))
    client = None
    if a.scheduler is None and a.workers:
        from dask.distributed import Client, LocalCluster

        client = Client(LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True))
    try:
        r = render_pyramid(a.output, a.scene, dem=a.dem, zoom=zoom, tile_size=a.tile_size, supersample=a.supersample,
                           scheme=a.scheme, max_tiles=a.max_tiles, client=client, address=a.scheduler,
                           block=a.block, resume=not a.overwrite)
    except DrapeError as e:
        print(f"error: {e}")
        return 1
    finally:
        if client is not None:
            client.close()
    print(f"wrote {r['written']} tiles, kept {r['kept']}, {r['empty']} empty, {r['tasks']} tasks, {r['seconds']:.2f} s")
    return 0


if __name__ == "__main__":
    # run as `python -m drape.dask`: this file is `__main__` then; the tasks must come
    # from the importable module, which every worker has
    from drape.dask import main as _main

    raise SystemExit(_main())
