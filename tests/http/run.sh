#!/usr/bin/env bash
# The HTTP API suite: starts the real daemon ($BUILD/linkaged, default build/linkaged) on
# a free loopback port with a temporary database and runs real requests against it.
# Builds nothing. Closes with "http: N passed, N failed"; exits non-zero on failures.
# Arguments are test-name filters (substring match).
set -u
cd "$(dirname "$0")/../.." || exit 1
BUILD=${BUILD:-build}
export BUILD
if [ ! -x "$BUILD/linkaged" ]; then
    echo "http: $BUILD/linkaged is missing (build it with make)"
    echo "http: 0 passed, 1 failed, 0 skipped"
    exit 1
fi
exec python3 tests/http/test_api.py "$@"
