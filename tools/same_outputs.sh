#!/usr/bin/env bash
# Writes a fixed set of drape's outputs into DIR and their SHA-256 into DIR/hashes.txt,
# so a refactor can show it changed no output: run it on the build before and after and
# diff the two hashes.txt files (`diff before/hashes.txt after/hashes.txt`).
#
#   tools/same_outputs.sh DIR [DRAPE]     (DRAPE: the binary, default target/release/drape)
#
# The set: the embedded default scene, a DEM given by flags alone (plan view PNG and
# GeoTIFF, a perspective view, normals as EXR), every scene in scenes/ at 256 px on the
# CPU, a glTF export, a Mitsuba export, a tile pyramid and the shape maps.
set -euo pipefail
dir=${1:?usage: tools/same_outputs.sh DIR [DRAPE]}
drape=${2:-target/release/drape}
cd "$(dirname "$0")/.."
rm -rf "$dir"
mkdir -p "$dir"
run() { "$drape" "$@" >/dev/null 2>>"$dir/stderr.txt"; }
dem=scenes/data/jacksboro.tif
run render -o "$dir/default.png"
run render --backend cpu --dem "$dem" -o "$dir/plan.png"
run render --backend cpu --dem "$dem" -o "$dir/plan.tif"
run render --backend cpu --dem "$dem" --no-layers --quality fixed -o "$dir/plan_bare.png"
run render --backend cpu --dem "$dem" --aov normal --size 256x0 -o "$dir/plan_normal.exr"
for s in scenes/*.toml; do
  n=$(basename "$s" .toml)
  run render "$s" --backend cpu --size 256x0 -o "$dir/scene_$n.png"
done
run export gltf -o "$dir/default.glb"
run export gltf scenes/suzanne.toml -o "$dir/suzanne.glb"
run export mitsuba --size 128x0 -o "$dir/mitsuba"
run tiles -o "$dir/tiles" --zoom 10..11
run shape -o "$dir/shape"
# EXR files are hashed by their decoded channels (names, sizes, float bits), PNG and the
# rest by their bytes: an EXR writer may order its chunks differently for the same image.
# Needs python3 with OpenEXR and numpy (EXR_PYTHON, default python3).
(cd "$dir" && find . -type f ! -name hashes.txt ! -name stderr.txt | LC_ALL=C sort | while read -r f; do
  case "$f" in
    *.exr) echo "$("${EXR_PYTHON:-python3}" -c '
import hashlib, sys, OpenEXR
h = hashlib.sha256()
for part in OpenEXR.File(sys.argv[1]).parts:
    for name, ch in sorted(part.channels.items()):
        h.update(name.encode()); h.update(str(ch.pixels.shape).encode()); h.update(ch.pixels.tobytes())
print(h.hexdigest())' "$f")  $f (pixels)" ;;
    *) sha256sum "$f" ;;
  esac
done) >"$dir/hashes.txt"
wc -l <"$dir/hashes.txt" | xargs echo "outputs hashed:"
