#!/usr/bin/env bash
# Renders every scene in scenes/ on both backends (shading, normals, 2x2 supersampling),
# the embedded default, overlays, CLI DEM/mesh renders, shape analysis and both exports
# with drape binary BIN into OUTDIR, and writes OUTDIR.sha (sha256 of every file).
# EXR bytes are not deterministic (parallel compression): compare those with
# tools/compare_exr.py. Usage: tools/output_hashes.sh BIN OUTDIR
set -u
BIN=$(realpath "$1"); OUT=$(realpath -m "$2"); rm -rf "$OUT"; mkdir -p "$OUT"
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR=/tmp
for s in scenes/*.toml; do
  n=$(basename "$s" .toml)
  for b in cpu gpu; do
    $BIN render "$s" --backend $b -o "$OUT/${n}_$b.png" >/dev/null 2>"$OUT/${n}_$b.err" || echo "FAIL render $n $b"
    $BIN render "$s" --backend $b --aov normal -o "$OUT/${n}_${b}_n.exr" >/dev/null 2>>"$OUT/${n}_$b.err" || echo "FAIL normal $n $b"
  done
  $BIN render "$s" --backend cpu --supersample 2 --size 256x0 -o "$OUT/${n}_cpu_ss2.png" >/dev/null 2>&1 || echo "FAIL ss $n"
  $BIN render "$s" --backend gpu --supersample 2 --size 256x0 -o "$OUT/${n}_gpu_ss2.png" >/dev/null 2>&1 || echo "FAIL ss gpu $n"
done
$BIN render -o "$OUT/embedded.png" >/dev/null 2>&1 || echo "FAIL embedded"
$BIN render --overlay shape-index --backend cpu -o "$OUT/overlay_cpu.png" >/dev/null 2>&1 || echo FAIL overlay
$BIN render --overlay curvedness --backend gpu -o "$OUT/overlay_gpu.png" >/dev/null 2>&1 || echo FAIL overlay gpu
$BIN render --dem tests/data/gdal_i16_tiled16_lzw_pred2.tif --backend cpu -o "$OUT/dem_cli.png" >/dev/null 2>&1 || echo FAIL demcli
$BIN render --mesh scenes/data/teapot.obj --backend cpu --size 400x0 -o "$OUT/teapot_cli.png" >/dev/null 2>&1 || echo FAIL teapot
$BIN shape -o "$OUT/shape_default" >/dev/null 2>&1 || echo FAIL shape
$BIN shape scenes/sphere.toml --estimator shape-operator -o "$OUT/shape_sphere" >/dev/null 2>&1 || echo FAIL shape sphere
$BIN export gltf -o "$OUT/default.glb" >/dev/null 2>&1 || echo FAIL gltf
$BIN export gltf scenes/suzanne.toml -o "$OUT/suzanne.gltf" >/dev/null 2>&1 || echo FAIL gltf2
$BIN export mitsuba -o "$OUT/mi_default" --size 256x0 --reference >/dev/null 2>&1 || echo FAIL mitsuba
$BIN export mitsuba scenes/suzanne.toml -o "$OUT/mi_suzanne" --size 256x0 --reference >/dev/null 2>&1 || echo FAIL mitsuba2
cd "$OUT"; find . -type f ! -name '*.err' | sort | xargs sha256sum > "$OUT.sha"
wc -l "$OUT.sha"
