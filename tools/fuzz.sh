#!/usr/bin/env bash
# Coverage-guided fuzzing of every reader with libFuzzer on the stable toolchain.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET [RUNS_PER_TARGET [TARGET...]]]
#
# cargo-fuzz instruments with -Cpasses=sancov-module and the -Cllvm-args sanitizer-coverage
# options, all stable rustc flags; only its sanitizers (-Zsanitizer) need nightly, so the
# targets are built with `-s none` (a panic is the crash signal; libfuzzer-sys aborts on
# any panic, caught or not). Each target starts from fuzz/seeds/TARGET and grows
# fuzz/corpus/TARGET (not committed); a crash is written to fuzz/artifacts/TARGET and makes
# this script fail. Ends with one summary line per target: executions, edges covered,
# features, corpus size, crashes. FUZZ_PROFILE=dev builds unoptimised (about 4 minutes
# against 8, and 5-20x fewer executions a second): what CI's short runs use.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-30}"
runs="${2:-1000000}"
shift $(( $# > 2 ? 2 : $# ))
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(geotiff ascii_grid hgt png obj gltf scene crs)

if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked --version 0.13.2
fi
echo "== building the fuzz targets (stable $(rustc --version | cut -d' ' -f2), no sanitizer)"
profile="${FUZZ_PROFILE:-release}"
# a unit's time limit: unoptimised code parses a pathological header 10x slower
timeout=10
[ "$profile" = dev ] && timeout=60
case "$profile" in
  release) (cd fuzz && cargo fuzz build -s none -O) ;;
  dev) (cd fuzz && cargo fuzz build -s none --dev) ;;
  *) echo "FUZZ_PROFILE must be release or dev, got $profile" >&2; exit 2 ;;
esac
bin="fuzz/target/x86_64-unknown-linux-gnu/${profile/dev/debug}"

# one thread: the readers' rayon pools would otherwise spread one input over both cores
export RAYON_NUM_THREADS=1
# the mesh and GeoTIFF targets write each input to a scratch file: in memory, and gone
# when this script ends
DRAPE_FUZZ_SCRATCH=$(mktemp -d -p /dev/shm drape-fuzz.XXXXXX 2>/dev/null || mktemp -d)
export DRAPE_FUZZ_SCRATCH
trap 'rm -rf "$DRAPE_FUZZ_SCRATCH"' EXIT
summary=()
failed=0
for t in "${targets[@]}"; do
  mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
  log="fuzz/artifacts/$t/last.log"
  echo "== $t: up to $runs executions or $seconds s"
  set +e
  "$bin/$t" "fuzz/corpus/$t" "fuzz/seeds/$t" -artifact_prefix="fuzz/artifacts/$t/" \
    -runs="$runs" -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 \
    -timeout="$timeout" -max_len=65536 -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  execs=$(grep -oP 'stat::number_of_executed_units:\s*\K[0-9]+' "$log" || echo "?")
  cov=$(grep -oP 'cov: \K[0-9]+' <<<"$last" || echo "?")
  ft=$(grep -oP 'ft: \K[0-9]+' <<<"$last" || echo "?")
  corp=$(ls "fuzz/corpus/$t" | wc -l)
  crashes=$(find "fuzz/artifacts/$t" -type f ! -name last.log | wc -l)
  summary+=("$(printf '%-11s executions %9s  edges %5s  features %6s  corpus %5s  crashes %s  (exit %s)' "$t" "$execs" "$cov" "$ft" "$corp" "$crashes" "$rc")")
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    failed=1
    tail -40 "$log"
  fi
done
echo "== fuzzing summary"
printf '%s\n' "${summary[@]}"
exit "$failed"
