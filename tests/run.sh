#!/usr/bin/env bash
# Runs the test suites of the project and closes with the total
# "total: N passed, N failed, N skipped".
#
# Each suite prints its own "<suite>: N passed, N failed, N skipped" line. A suite that is
# missing or not executable, crashes, prints no such line or exits non-zero with none
# failed counts as one failure, and every test a suite skipped counts as a failure too:
# a green run means that everything ran. The one way to leave something out is to say so:
#
#   LK_SUITES="unit cli"     run only these suites (the selection is printed first; the
#                            others are not run and not counted)
#   LK_SKIP="browser inject" deliberately skip these suites: each is reported and counted
#                            as one skip, not as a failure
#
# LK_SKIP_BROWSER=1 and LK_SKIP_INJECT=1 are the older spellings of LK_SKIP=browser and
# LK_SKIP=inject. `tests/run.sh --list` prints the suite names. BUILD (default build)
# names the build directory, LK_CRASH_ITERATIONS sizes the crash test.
set -u -o pipefail
cd "$(dirname "$0")/.." || exit 3
BUILD=${BUILD:-build}
export BUILD

# name, then the command (run from the repository root); in the order they run.
SUITES=(
    "unit|$BUILD/test_unit"
    "cli|tests/cli/run.sh"
    "http|tests/http/run.sh"
    "fab|tests/fab/run.sh"
    "faults|tests/faults/run.sh"
    "crash|tests/faults/crash.sh"
    "inject|tests/faults/inject.sh"
    "install|tests/install/run.sh"
    "web|web/test/run.sh unit"
    "browser|web/test/run.sh browser"
)
all_names=$(printf '%s\n' "${SUITES[@]}" | cut -d'|' -f1 | tr '\n' ' ')
if [ "${1:-}" = --list ]; then
    echo "$all_names"
    exit 0
fi

skip_list=" ${LK_SKIP:-} "
[ -n "${LK_SKIP_BROWSER:-}" ] && skip_list="$skip_list browser "
[ -n "${LK_SKIP_INJECT:-}" ] && skip_list="$skip_list inject "
selected=" ${LK_SUITES:-$all_names} "
# A name in LK_SUITES or LK_SKIP that is no suite is a mistake, not a silent no-op.
for n in $selected $skip_list; do
    case " $all_names " in
    *" $n "*) ;;
    *)
        echo "run.sh: unknown suite '$n' (suites: $all_names)"
        echo "total: 0 passed, 1 failed, 0 skipped"
        exit 1
        ;;
    esac
done
echo "suites: $(echo $selected)${LK_SKIP:+; deliberately skipped (LK_SKIP): $(echo $skip_list)}"

total_pass=0
total_fail=0
total_skip=0
out=$(mktemp)
trap 'rm -f "$out"' EXIT

# suite NAME COMMAND...: run one suite and add its summary line to the totals.
suite() {
    local name=$1 rc line p f s
    shift
    echo "== $name"
    if [ ! -x "$1" ]; then
        echo "$name: $1 is missing or not executable"
        total_fail=$((total_fail + 1))
        return
    fi
    "$@" 2>&1 | tee "$out"
    rc=$?
    line=$(grep -E "^$name: [0-9]+ passed, [0-9]+ failed, [0-9]+ skipped\$" "$out" | tail -n 1)
    if [ -z "$line" ]; then
        echo "$name: no summary line \"$name: N passed, N failed, N skipped\" (exit $rc)"
        total_fail=$((total_fail + 1))
        return
    fi
    p=$(echo "$line" | sed -E 's/.*: ([0-9]+) passed.*/\1/')
    f=$(echo "$line" | sed -E 's/.* ([0-9]+) failed.*/\1/')
    s=$(echo "$line" | sed -E 's/.* ([0-9]+) skipped$/\1/')
    if [ "$s" -gt 0 ]; then
        echo "$name: $s skipped count as failures (LK_SKIP=$name skips the whole suite)"
        f=$((f + s))
    fi
    if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then
        echo "$name: exited $rc"
        f=1
    fi
    total_pass=$((total_pass + p))
    total_fail=$((total_fail + f))
    total_skip=$((total_skip + s))
}

for entry in "${SUITES[@]}"; do
    name=${entry%%|*}
    case "$selected" in *" $name "*) ;; *) continue ;; esac
    case "$skip_list" in
    *" $name "*)
        echo "== $name: skipped (LK_SKIP)"
        total_skip=$((total_skip + 1))
        continue
        ;;
    esac
    # shellcheck disable=SC2086
    suite "$name" ${entry#*|}
done
echo "total: $total_pass passed, $total_fail failed, $total_skip skipped"
[ "$total_fail" -eq 0 ]
