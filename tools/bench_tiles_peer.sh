#!/usr/bin/env bash
# drape tiles against gdaldem hillshade + gdal2tiles.py on one DEM, same run, runs
# interleaved: Web Mercator XYZ tiles of 256 px over zooms ZOOMS; the peer is
# `gdaldem hillshade -compute_edges` (-s 111120 for a DEM in degrees) then
# `gdal2tiles.py --xyz --processes=2`. Medians of RUNS runs of wall and CPU seconds
# (user + system) and the largest peak RSS, from /usr/bin/time; ratios against the peer.
#
# usage: tools/bench_tiles_peer.sh DEM [ZOOMS [RUNS]]   e.g. an SRTM 1x1 degree tile, 9-13
set -euo pipefail
cd "$(dirname "$0")/.."
dem=$(realpath "$1")
zooms=${2:-9-13}
runs=${3:-3}
drape=$(realpath target/release/drape)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scale=()
gdalinfo "$dem" | grep -q 'GEOGCRS\|GEOGCS' && scale=(-s 111120)
peer() {
  rm -rf "$work/peer"; mkdir -p "$work/peer"
  gdaldem hillshade -q -compute_edges "${scale[@]}" "$dem" "$work/peer/hs.tif"
  gdal2tiles.py -q --xyz -z "$zooms" --processes=2 "$work/peer/hs.tif" "$work/peer/tiles" >/dev/null
}
bare() { rm -rf "$work/bare"; "$drape" tiles --dem "$dem" --zoom "$zooms" --no-layers -o "$work/bare" 2>/dev/null; }
layers() { rm -rf "$work/layers"; "$drape" tiles --dem "$dem" --zoom "$zooms" -o "$work/layers" 2>/dev/null; }
export -f peer bare layers
export dem zooms drape work
export scale_flags="${scale[*]}"
timed() { # label: one line "label wall cpu maxrss_kb"
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" bash -c "scale=(\$scale_flags); $1" >/dev/null 2>&1
  read -r wall user sys rss <"$work/time"
  echo "$1 $wall $(echo "$user + $sys" | bc) $rss"
}
results=()
for r in $(seq "$runs"); do
  for k in peer bare layers; do results+=("$(timed $k)"); done
done
count() { find "$1" -name '*.png' -path '*/[0-9]*/[0-9]*/*' | wc -l; }
echo "tiles: peer $(count "$work/peer/tiles"), drape bare $(count "$work/bare"), drape layers $(count "$work/layers") (zooms $zooms)"
"$drape" tiles --dem "$dem" --zoom "$zooms" -o "$work/v" -v 2>&1 | grep '^zoom' | sed 's/^/  /'
printf '%s\n' "${results[@]}" | python3 -c '
import sys, statistics as st
rows = {}
for line in sys.stdin:
    k, w, c, m = line.split()
    rows.setdefault(k, []).append((float(w), float(c), int(m)))
med = {k: (st.median(x[0] for x in v), st.median(x[1] for x in v), max(x[2] for x in v)) for k, v in rows.items()}
names = {"peer": "gdaldem hillshade + gdal2tiles.py (2 processes)", "bare": "drape tiles --no-layers", "layers": "drape tiles (default layers, colour)"}
pw, pc, pm = med["peer"]
print("%-50s %7s %7s %8s %9s %9s" % ("run", "wall s", "CPU s", "peak MB", "wall/peer", "CPU/peer"))
for k in ["peer", "bare", "layers"]:
    w, c, m = med[k]
    print(f"{names[k]:<50} {w:7.2f} {c:7.2f} {m / 1e3:8.0f} {w / pw:9.2f} {c / pc:9.2f}")
'
