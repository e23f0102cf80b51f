#!/usr/bin/env bash
# Fault injection over the whole API (tests/faults/inject.py): builds the test daemon
# build-inject/linkaged-inject (ASan, UBSan, tests/faults/inject.c) when it is missing or
# stale, then fails the N-th allocation or SQLite I/O call of a sample request of every
# route, N from 1 upward. Arguments go to inject.py (--only NAME, --kinds, --modes,
# --exhaustive, --samples, --seed, --keep). Closes with "inject: N passed, N failed";
# exits non-zero on failures.
set -u
cd "$(dirname "$0")/../.." || exit 1
export OPENBLAS_NUM_THREADS=1
log=$(mktemp)
if ! make --no-print-directory build-inject/linkaged-inject >"$log" 2>&1; then
    cat "$log"
    rm -f "$log"
    echo "inject: cannot build build-inject/linkaged-inject"
    echo "inject: 0 passed, 1 failed, 0 skipped"
    exit 1
fi
rm -f "$log"
exec python3 tests/faults/inject.py "$@"
