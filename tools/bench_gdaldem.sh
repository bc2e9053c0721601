#!/usr/bin/env bash
# drape's plan views against `gdaldem hillshade` on one DEM, in one run: wall time, CPU
# time / wall time and peak memory, medians of N runs, and the ratios. Makes the DEM (a
# GeoTIFF upsampled with gdal_translate, tiled, Deflate, predictor 3) when it is missing.
# Needs Debian gdal-bin. Usage: tools/bench_gdaldem.sh [SIDE (8000)] [RUNS (3)] [SRC_DEM]
set -euo pipefail
cd "$(dirname "$0")/.."
SIDE=${1:-8000}; RUNS=${2:-3}; SRC=${3:-scenes/data/jacksboro.tif}
WORK=${BENCH_DIR:-/tmp/drape_bench}; mkdir -p "$WORK"
DEM="$WORK/dem_${SIDE}.tif"
DRAPE=${DRAPE:-target/release/drape}
[ -x "$DRAPE" ] || cargo build --release
if [ ! -e "$DEM" ]; then
  gdal_translate -q -ot Float32 -outsize "$SIDE" "$SIDE" -r bilinear -co TILED=YES -co COMPRESS=DEFLATE -co PREDICTOR=3 "$SRC" "$DEM"
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
# one run: prints "wall cpu peak_mb"
measure() {
  /usr/bin/time -f "%e %U %S %M" -o "$WORK/time.txt" "$@" >/dev/null 2>"$WORK/err.txt" || { cat "$WORK/err.txt"; exit 1; }
  awk '{printf "%.3f %.3f %.0f\n", $1, ($2+$3), $4/1024}' "$WORK/time.txt"
}
# median over RUNS of: wall, cpu/wall, peak
median_of() {
  local name=$1; shift
  for _ in $(seq "$RUNS"); do measure "$@"; done | sort -n | awk -v n="$name" -v r="$RUNS" '{w[NR]=$1; c[NR]=$2/$1; m[NR]=$3} END {k=int((r+1)/2); printf "%-34s wall %7.3f s  cpu/wall %4.2f  peak %6.0f MB\n", n, w[k], c[k], m[k]; print w[k] > "/dev/stderr"}'
}
row() { local name=$1; shift; median_of "$name" "$@" 2>"$WORK/$name.med"; }
echo "DEM: $DEM (${SIDE} x ${SIDE} float32); medians of $RUNS runs"
row gdaldem gdaldem hillshade -q -s 111120 "$DEM" "$WORK/hillshade.tif"
row plan_nolayers "$DRAPE" render --dem "$DEM" --no-layers --size "${SIDE}x${SIDE}" --backend cpu -o "$WORK/plan.png"
row plan_layers "$DRAPE" render --dem "$DEM" --size "${SIDE}x${SIDE}" --backend cpu -o "$WORK/plan_layers.png"
row plan_1024 "$DRAPE" render --dem "$DEM" --backend cpu -o "$WORK/plan_1024.png"
row triangles_1024 "$DRAPE" render --dem "$DEM" --backend cpu --dem-renderer triangles -o "$WORK/tri_1024.png"
g=$(cat "$WORK/gdaldem.med")
for r in plan_nolayers plan_layers plan_1024 triangles_1024; do
  awk -v n="$r" -v a="$(cat "$WORK/$r.med")" -v g="$g" 'BEGIN {printf "ratio %-20s %5.2fx gdaldem wall time\n", n, a/g}'
done
awk -v a="$(cat "$WORK/plan_1024.med")" -v b="$(cat "$WORK/triangles_1024.med")" 'BEGIN {printf "ratio plan kernel / triangles at 1024 px: %.2f\n", a/b}'
"$DRAPE" render --dem "$DEM" --no-layers --size "${SIDE}x${SIDE}" --backend cpu --timings -o "$WORK/plan.png" 2>&1 | grep time
