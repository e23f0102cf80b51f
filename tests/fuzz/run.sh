#!/usr/bin/env bash
# The fuzzing suite: builds the libFuzzer harnesses of tests/fuzz into build-fuzz/ (clang,
# ASan + UBSan), writes the seed corpora, replays every saved regression input
# (tests/fuzz/regressions/<harness>/*) once, then fuzzes each harness for FUZZ_SECONDS
# (default 60; 0 replays only) with -max_total_time, -rss_limit_mb=2048 and -timeout=10.
# Per harness it prints executions, exec/s and crashes; it closes with
# "fuzz: N passed, N failed, 0 skipped" (a harness passes when its regressions replay cleanly and
# fuzzing found nothing) and exits non-zero on any failure.
#
#   tests/fuzz/run.sh [HARNESS...]         e.g. tests/fuzz/run.sh fuzz_bvh
#   FUZZ_SECONDS=600 FUZZ_PARALLEL=2 tests/fuzz/run.sh
#
# Environment: FUZZ_SECONDS, FUZZ_PARALLEL (harnesses at once, default 1), FUZZ_BUILD
# (default build-fuzz), LK_SHARED (default ../shared: characters/, data/bvh/),
# FUZZ_ARGS (more libFuzzer flags). New crash inputs land in
# $FUZZ_BUILD/artifacts/<harness>/; the grown corpus stays in $FUZZ_BUILD/corpus/.
#
# A crash becomes a regression test: reproduce it with `$FUZZ_BUILD/<harness> FILE`,
# minimise it (`$FUZZ_BUILD/<harness> -minimize_crash=1 -max_total_time=60 FILE`, or by
# hand), and save it as tests/fuzz/regressions/<harness>/<what-it-is>; every run of this
# script replays it, and fails until the bug is fixed.
set -u -o pipefail
cd "$(dirname "$0")/../.." || exit 1
SECONDS_EACH=${FUZZ_SECONDS:-60}
PARALLEL=${FUZZ_PARALLEL:-1}
BUILD=${FUZZ_BUILD:-build-fuzz}
SHARED=${LK_SHARED:-../shared}
pass=0
fail=0

if ! command -v clang >/dev/null 2>&1; then
    echo "fuzz: clang is missing (apt-get install clang-14 libclang-rt-14-dev)"
    echo "fuzz: 0 passed, 1 failed, 0 skipped"
    exit 1
fi
echo "== build ($BUILD)"
mkdir -p "$BUILD/logs"
if ! make -s -f tests/fuzz/Makefile BUILD="$BUILD" -j"$(nproc)" >"$BUILD/logs/build.log" 2>&1
then
    tail -n 30 "$BUILD/logs/build.log"
    echo "fuzz: build failed (full log: $BUILD/logs/build.log)"
    echo "fuzz: 0 passed, 1 failed, 0 skipped"
    exit 1
fi
available=$(make -s -f tests/fuzz/Makefile BUILD="$BUILD" list)
if [ $# -gt 0 ]; then
    harnesses="$*"
else
    harnesses=$available
fi
if ! python3 tests/fuzz/make_corpus.py "$BUILD/corpus" "$SHARED"; then
    echo "fuzz: could not write the seed corpora"
    echo "fuzz: 0 passed, 1 failed, 0 skipped"
    exit 1
fi

max_len() {
    case $1 in
    fuzz_assembly) echo 32768 ;;
    fuzz_bvh) echo 65536 ;;
    fuzz_http_route) echo 512 ;;
    *) echo 8192 ;;
    esac
}

# Replay the saved regressions of harness $1, each on its own (libFuzzer stops at the
# first failing file); 0 when all run cleanly.
replay() {
    local h=$1 dir=tests/fuzz/regressions/$1 f bad=0 n=0 log
    [ -d "$dir" ] || return 0
    for f in "$dir"/*; do
        [ -f "$f" ] || continue
        n=$((n + 1))
        log=$BUILD/logs/$h.replay.$(basename "$f").log
        if ! "$BUILD/$h" -rss_limit_mb=2048 -timeout=10 "$f" >"$log" 2>&1; then
            bad=$((bad + 1))
            echo "$h: regression $f fails again (log: $log):"
            grep -E 'ERROR|invariant failed|SUMMARY' "$log" | head -n 3 | cut -c1-200
        fi
    done
    [ "$n" -gt 0 ] && [ "$bad" -eq 0 ] &&
        echo "$h: $n regression input(s) replayed cleanly"
    [ "$bad" -eq 0 ]
}

# Fuzz harness $1 for SECONDS_EACH seconds; writes $BUILD/logs/$1.result.
fuzz_one() {
    local h=$1 log=$BUILD/logs/$1.log art=$BUILD/artifacts/$1
    mkdir -p "$art" "$BUILD/corpus/$h"
    local before after dict=() rc
    before=$(find "$art" -type f | wc -l)
    [ -f "$BUILD/corpus/$h.dict" ] && dict=(-dict="$BUILD/corpus/$h.dict")
    # shellcheck disable=SC2086
    "$BUILD/$h" -max_total_time="$SECONDS_EACH" -rss_limit_mb=2048 -timeout=10 \
        -max_len="$(max_len "$h")" -print_final_stats=1 -artifact_prefix="$art/" \
        "${dict[@]}" ${FUZZ_ARGS:-} "$BUILD/corpus/$h" >"$log" 2>&1
    rc=$?
    after=$(find "$art" -type f | wc -l)
    local execs rate
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
    echo "${execs:-0} ${rate:-0} $((after - before)) $rc" >"$BUILD/logs/$h.result"
}

mkdir -p "$BUILD/logs"
# fuzz_http_request's web directory (made afresh at each start), kept out of /tmp.
export FUZZ_WEB_DIR=$PWD/$BUILD/lkfuzz-web
replay_failed=""
for h in $harnesses; do
    if [ ! -x "$BUILD/$h" ]; then
        echo "$h: not built"
        fail=$((fail + 1))
        continue
    fi
    replay "$h" || replay_failed="$replay_failed $h"
done

if [ "$SECONDS_EACH" -gt 0 ]; then
    echo "== fuzzing each harness for ${SECONDS_EACH}s (${PARALLEL} at a time)"
    running=0
    for h in $harnesses; do
        [ -x "$BUILD/$h" ] || continue
        rm -f "$BUILD/logs/$h.result"
        fuzz_one "$h" &
        running=$((running + 1))
        if [ "$running" -ge "$PARALLEL" ]; then
            wait -n
            running=$((running - 1))
        fi
    done
    wait
fi

for h in $harnesses; do
    [ -x "$BUILD/$h" ] || continue
    ok=1
    case " $replay_failed " in *" $h "*) ok=0 ;; esac
    if [ "$SECONDS_EACH" -gt 0 ]; then
        if [ -f "$BUILD/logs/$h.result" ]; then
            read -r execs rate crashes rc <"$BUILD/logs/$h.result"
        else
            execs=0 rate=0 crashes=0 rc=1
        fi
        printf '%s: %s executions, %s exec/s, %s crashes\n' "$h" "$execs" "$rate" \
            "$crashes"
        if [ "$crashes" -gt 0 ] || [ "$rc" -ne 0 ]; then
            ok=0
            echo "$h: fuzzing failed (exit $rc; log: $BUILD/logs/$h.log)"
            grep -E 'ERROR|invariant failed|SUMMARY|Test unit written' \
                "$BUILD/logs/$h.log" | tail -n 6
        fi
    fi
    if [ "$ok" -eq 1 ]; then pass=$((pass + 1)); else fail=$((fail + 1)); fi
done
rm -rf "$FUZZ_WEB_DIR"
echo "fuzz: $pass passed, $fail failed, 0 skipped"
[ "$fail" -eq 0 ]
