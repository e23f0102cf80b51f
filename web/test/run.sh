#!/usr/bin/env bash
# The front end's tests: node's own runner for the unit tests (geometry, view, hit-testing,
# model, history, drawing with a recording context), then the browser tests (Chromium via
# playwright-core against a real linkaged). Installs web/'s npm dev dependencies when they
# are missing and Chromium when it is missing and we are root. Ends with the one line
# "web: N passed, N failed" and exits non-zero on any failure.
set -u -o pipefail
here=$(cd "$(dirname "$0")" && pwd)
web=$(cd "$here/.." && pwd)
cd "$web"

fail_extra=0
if [ ! -f node_modules/playwright-core/package.json ]; then
    echo "web: installing npm dev dependencies"
    if ! npm ci --no-audit --no-fund --loglevel=error; then
        npm install --no-audit --no-fund --loglevel=error || fail_extra=1
    fi
fi
if [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "web: installing chromium"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1 ||
        { apt-get update -qq >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1; }
fi

tap=$(mktemp)
trap 'rm -f "$tap"' EXIT
pass=0
fail=0
skipped=0

# run NAME FILES...: one node --test run, spec output here, TAP summary counted.
run() {
    local name=$1
    shift
    echo "== web $name"
    : >"$tap"
    node --test --test-concurrency=1 \
        --test-reporter=spec --test-reporter-destination=stdout \
        --test-reporter=tap --test-reporter-destination="$tap" "$@"
    local rc=$?
    local p f c s
    p=$(grep -E '^# pass [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    f=$(grep -E '^# fail [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    c=$(grep -E '^# cancelled [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    s=$(grep -E '^# skipped [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    p=${p:-0}; f=${f:-0}; c=${c:-0}; s=${s:-0}
    if [ -z "$(grep -E '^# pass' "$tap")" ]; then
        echo "web $name: the runner printed no summary (exit $rc)"
        f=$((f + 1))
    elif [ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && [ "$c" -eq 0 ]; then
        echo "web $name: exited $rc"
        f=1
    fi
    pass=$((pass + p))
    fail=$((fail + f + c))
    skipped=$((skipped + s))
}

run unit "$here"/vec.test.js "$here"/view.test.js "$here"/hit.test.js "$here"/assembly.test.js \
    "$here"/motion.test.js "$here"/history.test.js "$here"/solve.test.js "$here"/draw.test.js \
    "$here"/auxiliary.test.js "$here"/shape.test.js "$here"/bvh.test.js "$here"/orbit.test.js
run browser "$here"/browser.test.js

fail=$((fail + fail_extra))
[ "$skipped" -gt 0 ] && echo "web: $skipped skipped (see the reasons above)"
echo "web: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
