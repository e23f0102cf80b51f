#!/usr/bin/env bash
# Tests of the `linkage` command as a script would use it: exit codes, output shape,
# error messages. Prints "cli: N passed, N failed, 0 skipped".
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

# ---- topology design
SATYR="$SHARED/characters/satyr-leg.json"
expect cand-unknown-motor 2 "$L" candidates "$SATYR" --motor knee &&
    grep -q "unknown motor 'knee' (joint motors: thigh-joint, shin-joint, foot-joint)" "$tmp/err" &&
    ok cand-unknown-motor || bad cand-unknown-motor "$(cat "$tmp/err")"
expect cand-driver 2 "$L" candidates "$SATYR" --motor driver &&
    grep -q "is the phase driver" "$tmp/err" && ok cand-driver || bad cand-driver "$(cat "$tmp/err")"
expect cand-same 2 "$L" candidates "$SATYR" --motor foot-joint --a shin --b shin &&
    grep -q "same component 'shin'" "$tmp/err" && ok cand-same || bad cand-same "$(cat "$tmp/err")"
expect cand-pinned 2 "$L" candidates "$SATYR" --motor foot-joint --a shin --b foot &&
    grep -q "already pinned together" "$tmp/err" && ok cand-pinned || bad cand-pinned "$(cat "$tmp/err")"
expect cand-together 2 "$L" candidates "$SATYR" --motor foot-joint --a thigh --b crank &&
    grep -q "move together when motor 'foot-joint' turns" "$tmp/err" && ok cand-together ||
    bad cand-together "$(cat "$tmp/err")"
expect cand-only-a 2 "$L" candidates "$SATYR" --motor foot-joint --a thigh && ok cand-only-a
expect cand-unknown-comp 2 "$L" candidates "$SATYR" --motor foot-joint --a thigh --b toe &&
    grep -q "\-\-b: unknown component 'toe'" "$tmp/err" && ok cand-unknown-comp ||
    bad cand-unknown-comp "$(cat "$tmp/err")"

# Same seed, same candidates, whatever the threads; and the document is consistent with
# itself: the best --count of its minima, valid ones first, ranked by marker error.
"$L" candidates "$SATYR" --motor thigh-joint --seed 7 --threads 1 -o "$tmp/c1.json" 2>/dev/null
"$L" candidates "$SATYR" --motor thigh-joint --seed 7 --threads 2 -o "$tmp/c2.json" 2>/dev/null
v=$(python3 - "$tmp/c1.json" "$tmp/c2.json" "$SATYR" <<'PY'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
ids = {c["id"] for c in json.load(open(sys.argv[3]))["components"]}
for d in (a, b):
    d.pop("elapsed_ms")
c = a["candidates"]
valid = [x for x in c if x["valid"]]
checks = {
    "threads 1 and 2 identical": a == b,
    "format": a["format"] == "linkage-candidates" and a["motor"] == "thigh-joint",
    "pairs >= 1, valid <= minima": a["pairs"] >= 1 and 0 <= a["valid"] <= a["minima"],
    "kept min(6, minima)": len(c) == min(6, a["minima"]) and len(c) >= 1,
    "valid first, min(6, valid) of them": c[:len(valid)] == valid and
        len(valid) == min(6, a["valid"]),
    "within reach first, then ranked by marker_rms":
        all(("beyond_reach" in p, p["marker_rms"]) <= ("beyond_reach" in q, q["marker_rms"])
            for p, q in zip(valid, valid[1:])),
    "reach measured, beyond the limit said why":
        all(x["reach"] >= 0 and (x["reach"] > 1.0) == ("beyond_reach" in x) for x in valid),
    "each one of the motor, two known components":
        all(x["motor"] == "thigh-joint" and x["a"] in ids and x["b"] in ids and
            x["a"] != x["b"] and x["length"] > 0 for x in c),
    "valid ones measured": all(0 <= x["marker_rms"] <= x["marker_max"] and
                               x["sigma_min_min"] > 0 and x["assembly"]["format"] ==
                               "linkage-assembly" for x in valid),
    "at least one valid": len(valid) >= 1,
}
bad = [k for k, v in checks.items() if not v]
print("True" if not bad else "failed: " + "; ".join(bad))
PY
)
[ "$v" = True ] && ok cand-threads || bad cand-threads "$v"

# Commit candidates until one motor is left, as a designer would.
cur="$SATYR"
for step in 1 2; do
    m=$(python3 -c "import json; print([m['id'] for m in json.load(open('$cur'))['motors'] if 'angles' in m][0])")
    "$L" candidates "$cur" --motor "$m" -o "$tmp/s$step.json" 2>/dev/null
    expect "apply-$step" 0 "$L" apply "$cur" "$tmp/s$step.json" --pick 0 -o "$tmp/step$step.json" &&
        v=$(json_get "$tmp/out" "len(d['motors_remaining']), d['valid'], d['done']") &&
        [ "$v" = "$((3 - step)) True False" -o "$v" = "($((3 - step)), True, False)" ] &&
        ok "apply-$step" || bad "apply-$step" "$v $(cat "$tmp/err")"
    cur="$tmp/step$step.json"
done
expect apply-wrong-file 2 "$L" apply "$SATYR" "$tmp/s2.json" --pick 0 -o "$tmp/x.json" &&
    grep -q "computed for another assembly" "$tmp/err" && ok apply-wrong-file ||
    bad apply-wrong-file "$(cat "$tmp/err")"
expect apply-range 2 "$L" apply "$tmp/step1.json" "$tmp/s2.json" --pick 99 -o "$tmp/x.json" &&
    grep -q "\-\-pick 99: the list has" "$tmp/err" && ok apply-range || bad apply-range "$(cat "$tmp/err")"

expect auxiliary 0 "$L" auxiliary "$tmp/step2.json" --a thigh --qa 50,0 --b shin --qb 40,0 --no-optimize -o "$tmp/aux.json" &&
    v=$(json_get "$tmp/aux.json" "sorted(c['id'] for c in d['components'] if c.get('role') == 'auxiliary'), [c.get('optimize') for c in d['components'] if c.get('role') == 'auxiliary']") &&
    [ "$v" = "['aux', 'aux-2'] [False, False]" ] && ok auxiliary || bad auxiliary "$v"
expect auxiliary-bad-point 2 "$L" auxiliary "$SATYR" --a thigh --qa 50 --b shin --qb 40,0 -o "$tmp/x.json" &&
    grep -q "\-\-qa takes U,V" "$tmp/err" && ok auxiliary-bad-point || bad auxiliary-bad-point "$(cat "$tmp/err")"
expect crank 0 "$L" crank "$SATYR" --on body --at 0,40 --speed -1 --offset 0.5 -o "$tmp/crank.json" &&
    v=$(json_get "$tmp/crank.json" "[(m['id'], m['speed'], m['offset']) for m in d['motors'] if 'speed' in m]") &&
    [ "$v" = "[('driver', 1.0, 0.0), ('crank-2-axle', -1.0, 0.5)]" ] && ok crank || bad crank "$v"
expect design-auto 0 "$L" design --auto "$SHARED/characters/arm-wave.json" -o "$tmp/arm-mech.json" &&
    "$L" check "$tmp/arm-mech.json" >"$tmp/chk" 2>&1 &&
    v=$(json_get "$tmp/chk" "d['valid'] and d['joint_motors'] == 0 and d['motors'] == 1") &&
    [ "$v" = True ] && ok design-auto || bad design-auto "$v $(cat "$tmp/err")"
expect finished 2 "$L" candidates "$tmp/arm-mech.json" --motor driver &&
    grep -q "the design is finished" "$tmp/err" && ok finished || bad finished "$(cat "$tmp/err")"

# ---- global optimization: Ctrl-C writes the checkpoint, --resume ends like the uninterrupted run
MECH="$tmp/arm-mech.json"
expect optimize 0 "$L" optimize "$MECH" --evals 3000 --seed 3 -o "$tmp/full.json" &&
    v=$(json_get "$tmp/out" "d['after']['total'] <= d['before']['total'] and d['evaluations'] >= 3000 and d['stop'] == 'maxevals'") &&
    [ "$v" = True ] && ok optimize || bad optimize "$(cat "$tmp/out" "$tmp/err")"
"$L" optimize "$MECH" --evals 3000 --seed 3 --checkpoint "$tmp/ck.bin" -o "$tmp/part.json" \
    >"$tmp/out" 2>"$tmp/err" &
opid=$!
for _ in $(seq 500); do [ -s "$tmp/ck.bin" ] && break; sleep 0.01; done
sleep 0.2
kill -INT $opid
wait $opid
rc=$?
if [ $rc -eq 130 ] && [ -s "$tmp/ck.bin" ] && [ ! -e "$tmp/part.json" ] &&
    grep -q "resume" "$tmp/err"; then ok optimize-interrupt
else bad optimize-interrupt "exit $rc: $(cat "$tmp/err")"; fi
expect optimize-resume 0 "$L" optimize "$MECH" --evals 3000 --seed 3 --resume "$tmp/ck.bin" -o "$tmp/res.json" &&
    v=$(python3 -c "
import json
a, b = (json.load(open('$tmp/%s.json' % n)) for n in ('full', 'res'))
print([(p['qa'], p['qb']) for p in a['pins']] == [(p['qa'], p['qb']) for p in b['pins']])") &&
    [ "$v" = True ] && ok optimize-resume || bad optimize-resume "$v $(cat "$tmp/err")"
expect optimize-wrong-checkpoint 2 "$L" optimize "$SATYR" --resume "$tmp/ck.bin" -o "$tmp/x.json" &&
    grep -q "nothing to optimize\|another mechanism" "$tmp/err" && ok optimize-wrong-checkpoint ||
    bad optimize-wrong-checkpoint "$(cat "$tmp/err")"
expect robustness 0 "$L" robustness "$tmp/full.json" --tolerance 0.005L --trials 40 \
    --trials-out "$tmp/trials.json" &&
    v=$(json_get "$tmp/out" "d['trials'] == 40 and d['locked'] + d['flipped'] + d['ok'] == 40 and abs(d['failure_share'] - (d['locked'] + d['flipped']) / 40) < 1e-12 and d['drift']['median'] <= d['drift']['p95'] <= d['drift']['max'] and abs(d['tolerance_over_L0'] - 0.005) < 1e-12") &&
    [ "$v" = True ] && ok robustness || bad robustness "$(cat "$tmp/out")"
# The same trials re-simulated by an independent solver (numpy) give the same outcomes
# and the same drift.
NPY=python3 # the Python that has numpy: Debian's, when another one comes first on PATH
for c in python3 /usr/bin/python3; do "$c" -c 'import numpy' 2>/dev/null && NPY=$c && break; done
v=$("$NPY" tests/cli/robustness_check.py "$tmp/full.json" "$tmp/trials.json" 2>&1 |
    python3 -c "import json,sys; d=json.load(sys.stdin); print(d['agree'] == d['trials'] == 40 and d['max_drift_difference'] < 1e-9)" 2>&1)
[ "$v" = True ] && ok robustness-independent || bad robustness-independent "$v"
expect robustness-bad-tol 2 "$L" robustness "$tmp/full.json" --tolerance 2xL &&
    grep -q "fraction of the input's L0" "$tmp/err" && ok robustness-bad-tol || bad robustness-bad-tol "$(cat "$tmp/err")"
expect robustness-flip-gone 2 "$L" robustness "$tmp/full.json" --tolerance 0.005L --flip 0.05L &&
    grep -q "jump to another assembly branch" "$tmp/err" && ok robustness-flip-gone ||
    bad robustness-flip-gone "$(cat "$tmp/err")"

. tests/cli/output.sh
. tests/cli/jobrun.sh

echo "cli: $pass passed, $fail failed, 0 skipped"
[ "$fail" -eq 0 ]
