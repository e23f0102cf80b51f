#!/usr/bin/env bash
# Tests of the `linkage` command as a script would use it: exit codes, output shape,
# error messages. Prints "cli: N passed, N failed".
set -u
BUILD=${BUILD:-build}
L="$BUILD/linkage"
SHARED=${LK_SHARED:-../shared}
DATA=tests/data/assembly
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0

ok() { pass=$((pass + 1)); echo "ok   $1"; }
bad() { fail=$((fail + 1)); echo "FAIL $1: $2"; }

# expect NAME WANT_RC CMD...: run CMD, check its exit code; stdout in $tmp/out, stderr $tmp/err
expect() {
    local name=$1 want=$2
    shift 2
    "$@" >"$tmp/out" 2>"$tmp/err"
    local rc=$?
    if [ "$rc" -ne "$want" ]; then
        bad "$name" "exit $rc, want $want; stderr: $(head -c 300 "$tmp/err")"
        return 1
    fi
    return 0
}

# json_get FILE EXPR: evaluate a Python expression on the parsed JSON `d`
json_get() { python3 -c "import json,sys; d=json.load(open('$1')); print($2)"; }

expect help 0 "$L" --help && grep -q "simulate" "$tmp/out" && ok help || bad help "no command list"
for c in simulate check; do
    expect "help-$c" 0 "$L" "$c" --help && grep -q "usage: linkage $c" "$tmp/out" &&
        ok "help-$c" || bad "help-$c" "no usage"
done
expect no-args 2 "$L" && ok no-args
expect unknown-command 2 "$L" simulat && grep -q "unknown command 'simulat'" "$tmp/err" &&
    ok unknown-command || bad unknown-command "message"

for f in "$SHARED"/characters/*.json; do
    n=$(basename "$f" .json)
    if expect "check-$n" 0 "$L" check "$f"; then
        v=$(json_get "$tmp/out" "d['valid'] and d['dof_ok'] and d['closure'] < 1e-9 and d['sigma_min_min'] > 0.01 and d['marker_rms'] == 0")
        [ "$v" = True ] && ok "check-$n" || bad "check-$n" "$(cat "$tmp/out")"
    fi
done

expect simulate-satyr 0 "$L" simulate "$SHARED/characters/satyr-leg.json" --samples 50 -o "$tmp/m.json" &&
    v=$(json_get "$tmp/m.json" "d['format']=='linkage-motion' and d['samples']==50 and len(d['states']['foot'])==50 and len(d['markers']['foot-tip'])==50 and len(d['sigma_min'])==50 and d['valid']") &&
    [ "$v" = True ] && ok simulate-satyr || bad simulate-satyr "motion document"

expect check-toggle 1 "$L" check "$DATA/valid/parallelogram-toggle.json" &&
    v=$(json_get "$tmp/out" "[(e['sample'], e['kind']) for e in d['events']]") &&
    [ "$v" = "[(46, 'branch-jump'), (96, 'branch-jump')]" ] && ok check-toggle || bad check-toggle "$v"
expect check-lock 1 "$L" check "$DATA/valid/nongrashof-lock.json" &&
    v=$(json_get "$tmp/out" "[(e['sample'], e['kind']) for e in d['events']]") &&
    [ "$v" = "[(9, 'lock')]" ] && ok check-lock || bad check-lock "$v"
expect simulate-lock 1 "$L" simulate "$DATA/valid/nongrashof-lock.json" -o "$tmp/l.json" &&
    v=$(json_get "$tmp/l.json" "d['solved'], d['valid'], len(d['states']['crank'])") &&
    [ "$v" = "9 False 9" ] && ok simulate-lock || bad simulate-lock "$v"

# --target: a perturbed copy against the original's motion has a positive marker error.
python3 - "$SHARED/characters/satyr-leg.json" "$tmp/perturbed.json" <<'PY'
import json, math, sys
d = json.load(open(sys.argv[1]))
for m in d["motors"]:
    if "angles" in m:
        m["angles"] = [a + 0.05 * math.sin(2 * math.pi * j / len(m["angles"])) for j, a in enumerate(m["angles"])]
json.dump(d, open(sys.argv[2], "w"))
PY
expect check-target 0 "$L" check "$tmp/perturbed.json" --target "$SHARED/characters/satyr-leg.json" &&
    v=$(json_get "$tmp/out" "0.001 < d['marker_rms'] < d['marker_max'] < 1") &&
    [ "$v" = True ] && ok check-target || bad check-target "$(cat "$tmp/out")"

# Malformed input: exit 2 and the path in the message.
expect malformed 2 "$L" check "$DATA/invalid/pin-unknown-component/input.json" &&
    grep -q "pin-unknown-component/input.json: \$.pins\[1\].a: unknown component 'thig'" "$tmp/err" &&
    ok malformed || bad malformed "$(cat "$tmp/err")"
expect missing-file 2 "$L" check "$tmp/nope.json" && grep -q "cannot open" "$tmp/err" &&
    ok missing-file || bad missing-file "$(cat "$tmp/err")"
expect dof 2 "$L" check "$DATA/invalid/dof-unbalanced/input.json" &&
    v=$(json_get "$tmp/out" "d['dof_ok']") && [ "$v" = False ] &&
    grep -q "14 equations, but 5 components have 15 unknowns" "$tmp/err" && ok dof ||
    bad dof "$(cat "$tmp/err")"
expect bad-option 2 "$L" simulate "$SHARED/characters/satyr-leg.json" --sample 20 &&
    grep -q "unknown option '--sample'" "$tmp/err" && ok bad-option || bad bad-option "$(cat "$tmp/err")"
expect bad-samples 2 "$L" simulate "$SHARED/characters/satyr-leg.json" --samples 3 &&
    grep -q "from 8 to" "$tmp/err" && ok bad-samples || bad bad-samples "$(cat "$tmp/err")"
expect missing-value 2 "$L" simulate "$SHARED/characters/satyr-leg.json" -o &&
    grep -q "\-o needs a value" "$tmp/err" && ok missing-value || bad missing-value "$(cat "$tmp/err")"

echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
