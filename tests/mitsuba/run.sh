#!/usr/bin/env bash
# The Mitsuba 3 cross-check of one scene, for people and CI:
#   tests/mitsuba/run.sh [SCENE.toml | --dem FILE | --mesh FILE] [drape export flags, e.g. --size 512x0]
#   MITSUBA_CHECK_ARGS="--converged 16 --budget 0.5" tests/mitsuba/run.sh --size 256x0   (a quality level
#   against Mitsuba's converged box-filtered pixels)
# Creates tests/mitsuba/.venv on first use (tests/mitsuba/requirements.txt), builds drape
# unless DRAPE_BIN names a binary, exports the scene with drape's reference renders
# (`drape export mitsuba --reference`) into MITSUBA_CHECK_DIR (default: a fresh temporary
# folder), runs Mitsuba on it and compares (tests/mitsuba/check.py). Exits non-zero when a
# tolerance is exceeded.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import mitsuba" 2>/dev/null; then
  echo "creating $venv (mitsuba 3.9.1, drjit 1.5.0, numpy)" >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r "$here/requirements.txt"
fi
# Mitsuba's llvm_ad_rgb variant needs LLVM >= 16 (LLVM 15 aborts; docs/design.md §10): prefer 19.
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
  for lib in /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 /usr/lib/x86_64-linux-gnu/libLLVM-19.so /usr/lib/llvm-19/lib/libLLVM.so; do
    if [ -e "$lib" ]; then export DRJIT_LIBLLVM_PATH="$lib"; break; fi
  done
fi
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
  # an older LLVM (Debian's 15) would be picked up and abort: hide it, use scalar_rgb
  echo "no libLLVM 19 found (apt-get install libllvm19): using the slower scalar_rgb variant" >&2
  export DRJIT_LIBLLVM_PATH=/nonexistent/libLLVM.so
fi
if [ -z "${DRAPE_BIN:-}" ]; then
  (cd "$root" && cargo build --release --quiet)
  DRAPE_BIN="$root/target/release/drape"
fi
out="${MITSUBA_CHECK_DIR:-$(mktemp -d)/scene}"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp}"
"$DRAPE_BIN" export mitsuba "$@" --reference -o "$out"
# MITSUBA_CHECK_ARGS: check.py's own flags, e.g. "--converged 16 --budget 0.5" (issue 30)
# shellcheck disable=SC2086
"$venv/bin/python" "$here/check.py" "$out" ${MITSUBA_CHECK_ARGS:-}
