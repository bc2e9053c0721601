#!/usr/bin/env bash
# Tiles per second of `drape tiles` on one process (all cores, and one core) against
# drape.dask on a LocalCluster of 1 and of 2 worker processes (one thread each), on one synthetic
# UTM DEM (a tiled Deflate GeoTIFF), in the same run; medians of RUNS runs, wall and CPU
# time and peak memory from /usr/bin/time, the CLI's stage times from --timings.
#
# usage: tools/bench_tiles.sh [SIDE_CELLS [RUNS]]   (needs gdal_translate and
#        tests/python/.venv with the package: cargo test --release python:: makes it)
set -euo pipefail
cd "$(dirname "$0")/.."
side=${1:-2000}
runs=${2:-3}
py=tests/python/.venv/bin/python
drape=target/release/drape
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$py" - "$work" "$side" <<'PY'
import sys, numpy as np
work, n = sys.argv[1], int(sys.argv[2])
y, x = np.mgrid[0:n, 0:n].astype(np.float64)
z = 300 + 80 * np.sin(x / 97) * np.cos(y / 61) + 0.05 * x - 0.02 * y + 15 * np.sin((x + y) / 17)
with open(f"{work}/dem.asc", "w") as f:
    f.write(f"ncols {n}\nnrows {n}\nxllcorner 700000\nyllcorner 3960000\ncellsize 10\nNODATA_value -9999\n")
    np.savetxt(f, z, fmt="%.2f")
PY
gdal_translate -q -a_srs EPSG:32616 -co TILED=YES -co COMPRESS=DEFLATE "$work/dem.asc" "$work/dem.tif"
cat > "$work/scene.toml" <<TOML
[surface]
dem = "dem.tif"
[[layers]]
name = "slope"
source = "slope"
sigma = 120.0
[[layers]]
name = "northness"
source = "northness"
sigma = 45.0
map = { mode = "fixed", lo = -1.0, hi = 1.0, range = "signed" }
[material.color]
source = "elevation"
colormap = "terrain"
TOML
timed() { # label, command...: one line "label wall cpu maxrss_kb"
  local label=$1; shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" >"$work/out" 2>"$work/err" || { cat "$work/err"; exit 1; }
  read -r wall user sys rss <"$work/time"
  echo "$label $wall $(echo "$user + $sys" | bc) $rss"
}
results=()
for r in $(seq "$runs"); do
  results+=("$(timed cli2 "$drape" tiles "$work/scene.toml" -o "$work/cli" --overwrite --timings)")
  [ "$r" = 1 ] && grep -E "tiles of|time|peak|wrote" "$work/err" | sed 's/^/  /'
  results+=("$(RAYON_NUM_THREADS=1 timed cli1 "$drape" tiles "$work/scene.toml" -o "$work/cli1" --overwrite)")
  results+=("$(timed dask1 "$py" -m drape.dask "$work/dask1" "$work/scene.toml" --workers 1 --overwrite)")
  results+=("$(timed dask2 "$py" -m drape.dask "$work/dask" "$work/scene.toml" --workers 2 --overwrite)")
  [ "$r" = 1 ] && sed 's/^/  /' "$work/out" | tail -1
done
tiles=$(find "$work/cli" -name '*.png' -path '*/[0-9]*/*' | wc -l)
bytes=$(find "$work/cli" -name '*.png' -path '*/[0-9]*/*' -printf '%s\n' | awk '{s+=$1} END {print s}')
cmp <(cd "$work/cli" && find . -path './[0-9]*' -name '*.png' -exec md5sum {} + | sort -k2) \
    <(cd "$work/dask" && find . -path './[0-9]*' -name '*.png' -exec md5sum {} + | sort -k2) \
  && echo "dask tiles: the same bytes as drape tiles ($tiles tiles, $((bytes / tiles)) bytes a tile on average)"
printf '%s\n' "${results[@]}" | "$py" -c '
import sys, statistics as st
rows = {}
for line in sys.stdin:
    k, w, c, m = line.split()
    rows.setdefault(k, []).append((float(w), float(c), int(m)))
tiles = int(sys.argv[1])
med = {k: (st.median(x[0] for x in v), st.median(x[1] for x in v), max(x[2] for x in v)) for k, v in rows.items()}
names = {"cli2": "drape tiles, one process, 2 threads", "cli1": "drape tiles, one process, 1 thread",
         "dask1": "drape.dask, LocalCluster 1 worker x 1 thread (incl. cluster start)",
         "dask2": "drape.dask, LocalCluster 2 workers x 1 thread (incl. cluster start)"}
for k, (w, c, m) in med.items():
    print(f"{names[k]:<70} {w:7.2f} s wall {c:7.2f} s CPU  CPU/wall {c / w:4.2f}  {tiles / w:6.1f} tiles/s  {c / tiles * 1e3:6.1f} CPU ms/tile  peak {m / 1e3:6.0f} MB")
d1, d2, c2, c1 = med["dask1"][0], med["dask2"][0], med["cli2"][0], med["cli1"][0]
print(f"ratios (wall): dask2 / cli2 = {d2 / c2:.2f}, dask1 / cli1 = {d1 / c1:.2f} (what batching costs), dask1 / dask2 = {d1 / d2:.2f} (scale-out), cli1 / cli2 = {c1 / c2:.2f}")
' "$tiles"
