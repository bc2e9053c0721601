#!/usr/bin/env bash
# drape's terrain renders against `gdaldem hillshade` on the same DEM, in one run: wall
# time, CPU time / wall time and peak memory (medians of N runs, whole process), drape's
# stages (load, pyramid, layers, render, write) of the median run, and the ratios. Makes
# the DEMs when missing: the source upsampled with gdal_translate (float32, tiled,
# Deflate, predictor 3) to SIDE² and to 32768², and a copy of the latter with overviews
# (gdaladdo -r average). Needs Debian gdal-bin.
# Usage: tools/bench_gdaldem.sh [SIDE (8000)] [RUNS (3)] [SRC_DEM] [BIG (32768, 0 skips)]
set -euo pipefail
cd "$(dirname "$0")/.."
SIDE=${1:-8000}; RUNS=${2:-3}; SRC=${3:-scenes/data/jacksboro.tif}; BIG=${4:-32768}
WORK=${BENCH_DIR:-/tmp/drape_bench}; mkdir -p "$WORK"
DRAPE=${DRAPE:-target/release/drape}
[ -x "$DRAPE" ] || cargo build --release
make_dem() { # side, path
  [ -e "$2" ] || gdal_translate -q -ot Float32 -outsize "$1" "$1" -r bilinear -co TILED=YES -co COMPRESS=DEFLATE \
    -co PREDICTOR=3 -co BIGTIFF=IF_SAFER "$SRC" "$2"
}
DEM="$WORK/dem_${SIDE}.tif"; make_dem "$SIDE" "$DEM"
if [ "$BIG" != 0 ]; then
  BIGDEM="$WORK/dem_${BIG}.tif"; make_dem "$BIG" "$BIGDEM"
  OVR="$WORK/dem_${BIG}_ovr.tif"
  if [ ! -e "$OVR" ]; then cp "$BIGDEM" "$OVR.tmp" && gdaladdo -q -r average "$OVR.tmp" 2 4 8 16 32 && mv "$OVR.tmp" "$OVR"; fi
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
# a perspective scene with the two default layers over DEM $1
persp() {
  cat > "$WORK/persp_$2.toml" <<TOML
[surface]
dem = "$1"
[[layers]]
name = "slope"
source = "slope"
sigma = 450.0
map = { mode = "percentile", lo = 2, hi = 98, range = "unsigned" }
[[layers]]
name = "northness"
source = "northness"
sigma = 170.0
map = { mode = "fixed", lo = -1, hi = 1, range = "signed" }
[camera]
projection = "perspective"
azimuth = 200
elevation = 35
[output]
size = [1920, 1080]
TOML
  echo "$WORK/persp_$2.toml"
}
# one run: prints "wall cpu peak_mb" and keeps its output in $WORK/out_<name>.txt
measure() {
  local name=$1; shift
  /usr/bin/time -f "%e %U %S %M" -o "$WORK/time.txt" "$@" >"$WORK/out.txt" 2>&1 || { cat "$WORK/out.txt"; exit 1; }
  awk '{printf "%.3f %.3f %.0f\n", $1, ($2+$3), $4/1024}' "$WORK/time.txt"
  cp "$WORK/out.txt" "$WORK/out_${name}_$(awk '{print $1}' "$WORK/time.txt").txt"
}
# medians over RUNS of wall, cpu/wall, peak; the median run's drape stages
row() {
  local name=$1; shift
  for _ in $(seq "$RUNS"); do measure "$name" "$@"; done | sort -n | awk -v n="$name" -v r="$RUNS" \
    '{w[NR]=$1; c[NR]=$2/$1; m[NR]=$3} END {k=int((r+1)/2); printf "%-26s wall %7.3f s  cpu/wall %4.2f  peak %6.0f MB\n", n, w[k], c[k], m[k]; print w[k] > "/dev/stderr"}' \
    2>"$WORK/$name.med"
  local med; med=$(cat "$WORK/$name.med")
  local f; f=$(ls "$WORK"/out_"${name}"_*.txt | while read -r x; do t=${x##*_}; t=${t%.txt}; awk -v a="$t" -v b="$med" 'BEGIN{d=a-b; if (d<0) d=-d; printf "%f %s\n", d, ARGV[1]}' "$x"; done | sort -n | head -1 | cut -d' ' -f2)
  local stages; stages=$(grep -E "^time +[a-z]+:" "$f" | grep -v total | awk '{printf "%s %s  ", $2, $3}' || true)
  local level; level=$(grep -oE "level [0-9]+ of the DEM \([0-9]+ x [0-9]+" "$f" | head -1 || true)
  [ -n "$stages" ] && echo "    stages: $stages${level:+ [$level]}"
  rm -f "$WORK"/out_"${name}"_*.txt
}
ratio() { awk -v n="$1" -v a="$(cat "$WORK/$2.med")" -v b="$(cat "$WORK/$3.med")" 'BEGIN {printf "ratio %-44s %6.2f\n", n, a/b}'; }
# one sample at each cell centre, as gdaldem shades (the default quality would supersample
# the layers' spots)
R="$DRAPE render --backend cpu --quality fixed --legend none --timings -v"
echo "DEM: $DEM (${SIDE} x ${SIDE} float32); medians of $RUNS runs; $(nproc) cores"
row gdaldem gdaldem hillshade -q -s 111120 "$DEM" "$WORK/hillshade.tif"
# the same output kind as drape's GeoTIFF: compressed (Deflate at its fastest level)
row gdaldem_deflate gdaldem hillshade -q -s 111120 -co COMPRESS=DEFLATE -co ZLEVEL=1 "$DEM" "$WORK/hillshade_z.tif"
# what drape writes: a Cloud-Optimized GeoTIFF (tiles, overviews, Deflate at its fastest)
row gdaldem_cog gdaldem hillshade -q -s 111120 -of COG -co COMPRESS=DEFLATE -co LEVEL=1 "$DEM" "$WORK/hillshade_cog.tif"
row plan_nolayers_tif $R --dem "$DEM" --no-layers --size "${SIDE}x${SIDE}" -o "$WORK/plan.tif"
row plan_nolayers_png $R --dem "$DEM" --no-layers --size "${SIDE}x${SIDE}" -o "$WORK/plan.png"
row plan_layers_tif $R --dem "$DEM" --size "${SIDE}x${SIDE}" -o "$WORK/plan_layers.tif"
row plan_1024 $R --dem "$DEM" -o "$WORK/plan_1024.png"
row plan_1024_level0 $R --dem "$DEM" --dem-level 0 -o "$WORK/plan_1024_l0.png"
row triangles_1024 $R --dem "$DEM" --dem-renderer triangles -o "$WORK/tri_1024.png"
P=$(persp "$DEM" mid)
row persp_tracer $R "$P" -o "$WORK/persp_tracer.png"
row persp_triangles $R "$P" --dem-renderer triangles -o "$WORK/persp_triangles.png"
row embedded_default $DRAPE render --timings -o "$WORK/default.png"
# a window of a sixteenth of the DEM (its middle): drape reads the tiles under it;
# gdaldem reads the same window through a VRT (gdal_translate -projwin)
read -r W S E N < <(gdalinfo -json "$DEM" | python3 -c '
import json, sys
j = json.load(sys.stdin); (x0, dx, _, y0, _, dy) = j["geoTransform"]; (w, h) = j["size"]
print(x0 + dx * w * 3 / 8, y0 + dy * h * 5 / 8, x0 + dx * w * 5 / 8, y0 + dy * h * 3 / 8)')
gdal_translate -q -of VRT -projwin "$W" "$N" "$E" "$S" "$DEM" "$WORK/window.vrt"
row gdaldem_window gdaldem hillshade -q -s 111120 "$WORK/window.vrt" "$WORK/hillshade_window.tif"
row plan_window $R --dem "$DEM" --window="$W,$S,$E,$N" --no-layers -o "$WORK/plan_window.tif"
ratio "plan, no layers, GeoTIFF / gdaldem" plan_nolayers_tif gdaldem
ratio "plan, no layers, GeoTIFF / gdaldem Deflate" plan_nolayers_tif gdaldem_deflate
ratio "plan, no layers, COG / gdaldem COG" plan_nolayers_tif gdaldem_cog
ratio "plan, two layers, COG / gdaldem COG" plan_layers_tif gdaldem_cog
ratio "plan, no layers, PNG / gdaldem" plan_nolayers_png gdaldem
ratio "plan, two layers, GeoTIFF / gdaldem Deflate" plan_layers_tif gdaldem_deflate
ratio "1/16 window, no layers / gdaldem on the window" plan_window gdaldem_window
ratio "plan, two layers, GeoTIFF / gdaldem" plan_layers_tif gdaldem
ratio "1024 px, two layers / gdaldem" plan_1024 gdaldem
ratio "1024 px, auto level / full resolution" plan_1024 plan_1024_level0
ratio "1024 px, plan kernel / triangles" plan_1024 triangles_1024
ratio "1920x1080 perspective, triangles / tracer" persp_triangles persp_tracer
if [ "$BIG" != 0 ]; then
  echo "DEM: $BIGDEM (${BIG} x ${BIG} float32), and with overviews: $OVR"
  row big_plan $R --dem "$BIGDEM" --size 1920x1080 -o "$WORK/big_plan.png"
  row big_persp $R "$(persp "$BIGDEM" big)" -o "$WORK/big_persp.png"
  row big_plan_ovr $R --dem "$OVR" --size 1920x1080 -o "$WORK/big_plan_ovr.png"
  row big_persp_ovr $R "$(persp "$OVR" ovr)" -o "$WORK/big_persp_ovr.png"
fi
