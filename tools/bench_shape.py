"""Times drape's two shape-analysis estimators against scikit-image's shape_index on the
same 4096 x 4096 height field, in one run, and prints medians and ratios.

usage: tests/shape/.venv/bin/python tools/bench_shape.py [--size N] [--repeat R]

The field is smooth synthetic terrain (a sum of 40 Gaussian hills) written as a 16-bit
PNG (0.01 m per grey level, 10 m cells), which drape reads with --elevation-scale and
--cell-size; scikit-image gets the same grey levels as float64 (its shape index does not
depend on the height scale). drape's figure is its own "time analyse" (field sampling +
estimator, all cores), not process start-up or file writing.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from PIL import Image
from skimage.feature import shape_index


def field(n: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    y, x = np.mgrid[0:n, 0:n].astype(np.float64) / n
    z = np.zeros((n, n))
    for _ in range(40):
        cx, cy, s, a = rng.random(), rng.random(), 0.02 + 0.1 * rng.random(), rng.random()
        z += a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
    return np.round(z / z.max() * 60000).astype(np.uint16)


def drape_time(exe: str, png: str, out: str, args: list[str]) -> float:
    cmd = [exe, "shape", "--dem", png, "--no-layers", "--cell-size", "10", "--elevation-scale", "0.01",
           "--max-side", "4096", "--timings", "-o", out] + args
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    for line in r.stderr.splitlines():
        if line.startswith("time analyse:"):
            return float(line.split()[2])
    raise RuntimeError(f"no analyse time in: {r.stderr}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--drape", default=os.path.join(os.path.dirname(__file__), "..", "target", "release", "drape"))
    a = ap.parse_args()
    z = field(a.size)
    with tempfile.TemporaryDirectory() as tmp:
        png = os.path.join(tmp, "field.png")
        Image.fromarray(z).save(png)
        configs = [("walking forward, 8 dirs", ["--directions", "8"]),
                   ("walking forward, 16 dirs", ["--directions", "16"]),
                   ("walking forward, 32 dirs", ["--directions", "32"]),
                   ("walking central, 16 dirs", ["--walk", "central", "--directions", "16"]),
                   ("shape operator", ["--estimator", "shape-operator"])]
        times = {name: [] for name, _ in configs}
        times["skimage shape_index (sigma 1)"] = []
        zf = z.astype(np.float64)
        for _ in range(a.repeat):  # interleaved, so machine load hits every method alike
            for name, args in configs:
                times[name].append(drape_time(a.drape, png, os.path.join(tmp, "out"), args))
            t = time.perf_counter()
            shape_index(zf, sigma=1.0, mode="nearest")
            times["skimage shape_index (sigma 1)"].append(time.perf_counter() - t)
    sk = statistics.median(times["skimage shape_index (sigma 1)"])
    print(f"{a.size} x {a.size} field, median of {a.repeat}, {os.cpu_count()} cores")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"  {name:<32} {m:7.2f} s   {m / sk:5.2f} x skimage")
    return 0


if __name__ == "__main__":
    sys.exit(main())
