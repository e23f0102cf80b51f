#!/usr/bin/env bash
# Runs every test suite of the project and closes with the total "N passed, N failed".
# Each suite prints its own "<suite>: N passed, N failed" line; a suite that crashes or
# prints no such line counts as one failure.
# BUILD (default build) names the build directory; LK_SKIP_BROWSER and LK_SKIP_INJECT skip
# the browser and the fault-injection suites, LK_CRASH_ITERATIONS sizes the crash test.
set -u -o pipefail
BUILD=${BUILD:-build}
export BUILD
total_pass=0
total_fail=0
out=$(mktemp)
trap 'rm -f "$out"' EXIT

suite() {
    name=$1; shift
    echo "== $name"
    "$@" 2>&1 | tee "$out"
    rc=$?
    line=$(grep -E '^[a-z-]+: [0-9]+ passed, [0-9]+ failed' "$out" | tail -n 1)
    if [ -z "$line" ]; then
        echo "$name: no summary line (exit $rc)"
        total_fail=$((total_fail + 1))
        return
    fi
    p=$(echo "$line" | sed -E 's/.*: ([0-9]+) passed.*/\1/')
    f=$(echo "$line" | sed -E 's/.* ([0-9]+) failed.*/\1/')
    total_pass=$((total_pass + p))
    [ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && f=1 && echo "$name: exited $rc"
    total_fail=$((total_fail + f))
}

suite unit "$BUILD/test_unit"
for s in tests/cli/run.sh tests/http/run.sh tests/fab/run.sh tests/faults/run.sh \
    tests/faults/crash.sh tests/faults/inject.sh tests/install/run.sh web/test/run.sh; do
    [ -x "$s" ] || continue
    if [ "$s" = web/test/run.sh ] && [ -n "${LK_SKIP_BROWSER:-}" ]; then
        echo "== $s skipped (LK_SKIP_BROWSER)"
        continue
    fi
    # The fault-injection daemon is always its own ASan build: once per CI run is enough.
    if [ "$s" = tests/faults/inject.sh ] && [ -n "${LK_SKIP_INJECT:-}" ]; then
        echo "== $s skipped (LK_SKIP_INJECT)"
        continue
    fi
    suite "$s" "$s"
done
echo "total: $total_pass passed, $total_fail failed"
[ "$total_fail" -eq 0 ]
