#!/usr/bin/env bash
# The front end's tests, in two parts (both without an argument):
#   web/test/run.sh unit      node's own runner for the unit tests (geometry, view,
#                             hit-testing, model, history, drawing with a recording
#                             context); closes with "web: N passed, N failed, N skipped"
#   web/test/run.sh browser   the browser tests (Chromium via playwright-core against a
#                             real linkaged); closes with "browser: N passed, N failed,
#                             N skipped"
# The browser part installs web/'s npm dev dependencies when they are missing and Chromium
# when it is missing and we are root. Each part exits non-zero on any failure; the skips
# node reports are counted and printed (tests/run.sh counts them as failures).
set -u -o pipefail
here=$(cd "$(dirname "$0")" && pwd)
web=$(cd "$here/.." && pwd)
cd "$web" || exit 3

tap=$(mktemp)
trap 'rm -f "$tap"' EXIT

# part NAME FILES...: one node --test run, spec output here, the TAP summary counted;
# prints NAME's summary line and returns non-zero on any failure.
part() {
    local name=$1 extra=$2 p f c s
    shift 2
    echo "== web $name"
    : >"$tap"
    node --test --test-concurrency=1 \
        --test-reporter=spec --test-reporter-destination=stdout \
        --test-reporter=tap --test-reporter-destination="$tap" "$@"
    local rc=$?
    p=$(grep -E '^# pass [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    f=$(grep -E '^# fail [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    c=$(grep -E '^# cancelled [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    s=$(grep -E '^# skipped [0-9]+' "$tap" | tail -n 1 | awk '{print $3}')
    p=${p:-0}; f=${f:-0}; c=${c:-0}; s=${s:-0}
    if ! grep -qE '^# pass' "$tap"; then
        echo "$name: the runner printed no summary (exit $rc)"
        f=$((f + 1))
    elif [ "$rc" -ne 0 ] && [ "$f" -eq 0 ] && [ "$c" -eq 0 ]; then
        echo "$name: exited $rc"
        f=1
    fi
    f=$((f + c + extra))
    [ "$s" -gt 0 ] && echo "$name: $s skipped (see the reasons above)"
    echo "$name: $p passed, $f failed, $s skipped"
    [ "$f" -eq 0 ]
}

unit() {
    part web 0 "$here"/vec.test.js "$here"/view.test.js "$here"/hit.test.js \
        "$here"/assembly.test.js "$here"/motion.test.js "$here"/history.test.js \
        "$here"/solve.test.js "$here"/draw.test.js "$here"/auxiliary.test.js \
        "$here"/shape.test.js "$here"/bvh.test.js "$here"/orbit.test.js
}

browser() {
    local fail_extra=0
    if [ ! -f node_modules/playwright-core/package.json ]; then
        echo "browser: installing npm dev dependencies"
        if ! npm ci --no-audit --no-fund --loglevel=error; then
            npm install --no-audit --no-fund --loglevel=error || fail_extra=1
        fi
    fi
    if [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ] && [ "$(id -u)" = 0 ] &&
        command -v apt-get >/dev/null; then
        echo "browser: installing chromium"
        export DEBIAN_FRONTEND=noninteractive
        apt-get install -y -qq chromium >/dev/null 2>&1 ||
            { apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq chromium >/dev/null 2>&1; }
    fi
    part browser "$fail_extra" "$here"/browser.test.js
}

rc=0
for p in "${@:-unit browser}"; do
    for q in $p; do
        case $q in
        unit) unit || rc=1 ;;
        browser) browser || rc=1 ;;
        *)
            echo "web/test/run.sh: unknown part '$q' (unit, browser)"
            rc=2
            ;;
        esac
    done
done
exit $rc
