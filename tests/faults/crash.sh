#!/bin/sh
# Power-loss crash test (tests/faults/crash.py): LK_CRASH_ITERATIONS crashes (default
# 1000) of build/linkaged-crashvfs at random points of its file I/O, each followed by
# integrity checks and a check through the API that every acknowledged write survived.
# Builds the test daemon first; BUILD names the build directory (default build).
set -e
cd "$(dirname "$0")/../.."
BUILD=${BUILD:-build}
export BUILD
export OPENBLAS_NUM_THREADS=1
# The sanitizer build directory holds sanitizer objects only.
if [ "$BUILD" = build-san ] && [ -z "${SANITIZE:-}" ]; then
    SANITIZE=1
    export SANITIZE
fi
log="${TMPDIR:-/tmp}/lk-crash-make.$$"
if ! make --no-print-directory BUILD="$BUILD" "$BUILD/linkaged" \
    "$BUILD/linkaged-crashvfs" >"$log" 2>&1; then
    cat "$log"
    rm -f "$log"
    echo "crash: 0 passed, 1 failed, 0 skipped"
    exit 1
fi
rm -f "$log"
exec python3 tests/faults/crash.py --iterations "${LK_CRASH_ITERATIONS:-1000}" "$@"
