#!/usr/bin/env bash
# Writes a fixed set of drape's outputs with binary BIN into OUTDIR and their SHA-256 into
# OUTDIR.sha, so a refactor can show it changed no output: run it on the builds before
# and after and diff the two .sha files.
#
#   tools/output_hashes.sh BIN OUTDIR
#
# The set: every scene in scenes/ on both backends (shading, normals, 2x2 supersampling),
# the embedded default, a DEM by flags alone (PNG plan view, GeoTIFF, bare relief,
# normals), overlays, a mesh by flags alone, shape analysis, both exports, a tile
# pyramid. EXR files are hashed by their decoded channels (names, sizes, float bits)
# when python3 has OpenEXR and numpy (EXR_PYTHON, default python3): an EXR writer may
# order its chunks differently for the same image (drape's own writes them in order).
set -u
BIN=$(realpath "$1"); OUT=$(realpath -m "$2"); rm -rf "$OUT"; mkdir -p "$OUT"
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
run() { "$BIN" "$@" >/dev/null 2>>"$OUT/stderr.txt" || echo "FAIL $*"; }
for s in scenes/*.toml; do
  n=$(basename "$s" .toml)
  for b in cpu gpu; do
    run render "$s" --backend $b -o "$OUT/${n}_$b.png"
    run render "$s" --backend $b --aov normal -o "$OUT/${n}_${b}_n.exr"
    run render "$s" --backend $b --supersample 2 --size 256x0 -o "$OUT/${n}_${b}_ss2.png"
  done
done
dem=scenes/data/jacksboro.tif
run render -o "$OUT/embedded.png"
run render --backend cpu --dem "$dem" -o "$OUT/dem_plan.png"
run render --backend cpu --dem "$dem" -o "$OUT/dem_plan.tif"
run render --backend cpu --dem "$dem" --no-layers --quality fixed -o "$OUT/dem_bare.png"
run render --backend cpu --dem "$dem" --aov normal --size 256x0 -o "$OUT/dem_normal.exr"
run render --dem tests/data/gdal_i16_tiled16_lzw_pred2.tif --backend cpu -o "$OUT/dem_cli.png"
run render --overlay shape-index --backend cpu -o "$OUT/overlay_cpu.png"
run render --overlay curvedness --backend gpu -o "$OUT/overlay_gpu.png"
run render --mesh scenes/data/teapot.obj --backend cpu --size 400x0 -o "$OUT/teapot_cli.png"
run shape -o "$OUT/shape_default"
run shape scenes/sphere.toml --estimator shape-operator -o "$OUT/shape_sphere"
run export gltf -o "$OUT/default.glb"
run export gltf scenes/suzanne.toml -o "$OUT/suzanne.gltf"
run export mitsuba -o "$OUT/mi_default" --size 256x0 --reference
run export mitsuba scenes/suzanne.toml -o "$OUT/mi_suzanne" --size 256x0 --reference
run tiles -o "$OUT/tiles" --zoom 10..11
exr_hash='
import hashlib, sys, OpenEXR
h = hashlib.sha256()
for part in OpenEXR.File(sys.argv[1]).parts:
    for name, ch in sorted(part.channels.items()):
        h.update(name.encode()); h.update(str(ch.pixels.shape).encode()); h.update(ch.pixels.tobytes())
print(h.hexdigest())'
cd "$OUT" && find . -type f ! -name stderr.txt | LC_ALL=C sort | while read -r f; do
  case "$f" in
    *.exr) if h=$("${EXR_PYTHON:-python3}" -c "$exr_hash" "$f" 2>/dev/null); then echo "$h  $f (pixels)"; else sha256sum "$f"; fi ;;
    *) sha256sum "$f" ;;
  esac
done >"$OUT.sha"
wc -l <"$OUT.sha" | xargs echo "outputs hashed:"
