#!/usr/bin/env bash
# Fabrication tests against the `linkage` command: BVH import checked by an independent
# forward kinematics (bvh_check.py), layering checked by an independent polygon test and
# the SVG / DXF (ezdxf) / STL exports checked by independent readers (fab_check.py), on
# mechanisms made with `linkage design --auto`. Prints "fab: N passed, N failed, 0 skipped".
# Needs python3 with numpy and ezdxf (Debian: python3-numpy python3-ezdxf).
set -u
BUILD=${BUILD:-build}
L="$(pwd)/$BUILD/linkage"
SHARED=${LK_SHARED:-../shared}
BVH="$SHARED/data/bvh"
HERE=$(dirname "$0")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0

# The Python that has numpy and ezdxf: Debian's, when another one comes first on PATH.
PY=python3
for c in python3 /usr/bin/python3; do
    if "$c" -c 'import numpy, ezdxf' 2>/dev/null; then PY=$c; break; fi
done

ok() { pass=$((pass + 1)); echo "ok   $1"; }
bad() { fail=$((fail + 1)); echo "FAIL $1: $2"; }

# Count the "ok"/"FAIL" lines a checker prints; show its info lines.
tally() {
    while IFS= read -r line; do
        case "$line" in
        ok\ *) ok "${line#ok }" ;;
        FAIL\ *) rest=${line#FAIL }; bad "${rest%%:*}" "${rest#*: }" ;;
        info\ *) echo "     ${line#info }" ;;
        *) [ -n "$line" ] && bad checker "$line" ;;
        esac
    done
}

# --- BVH import: documented chains, named planes with the documented cycles, and auto.
LEG=CC_Base_L_Thigh,CC_Base_L_Calf,CC_Base_L_Foot,CC_Base_L_ToeBase
while read -r file chain plane frames; do
    tally < <("$PY" "$HERE/bvh_check.py" "$L" "$BVH/$file" "$chain" "$plane" "$frames" "$tmp" 2>&1)
done <<EOF2
cmu_07_01_walk.bvh $LEG sagittal 1:65
cmu_07_01_walk.bvh $LEG auto auto
cmu_07_01_walk.bvh CC_Base_R_Thigh,CC_Base_R_Calf,CC_Base_R_Foot,CC_Base_R_ToeBase auto auto
cmu_02_03_run.bvh $LEG sagittal 22:67
cmu_02_03_run.bvh $LEG auto auto
jumping_jacks.bvh LeftShoulder,LeftElbow,LeftWrist frontal 57:88
jumping_jacks.bvh LeftShoulder,LeftElbow,LeftWrist auto auto
jumping_jacks.bvh RightShoulder,RightElbow,RightWrist auto auto
jumping_jacks.bvh LeftHip,LeftKnee,LeftAnkle frontal 57:88
cmu_13_26_wave_trimmed.bvh RightArm,RightForeArm,RightHand auto 133:204
cmu_13_26_wave_trimmed.bvh RightArm,RightForeArm,RightHand auto auto
EOF2

# --- Malformed BVH: exit 2 and the line number in the message.
W="$BVH/cmu_13_26_wave_trimmed.bvh"
bvh_bad() { # NAME WANT-IN-STDERR FILE [CHAIN]
    local chain=${4:-RightArm,RightForeArm,RightHand}
    "$L" import-bvh "$3" --chain "$chain" -o "$tmp/bad.json" >"$tmp/out" 2>"$tmp/err"
    local rc=$?
    if [ "$rc" -eq 2 ] && grep -qF -- "$2" "$tmp/err"; then ok "bvh-bad-$1"; else
        bad "bvh-bad-$1" "exit $rc: $(head -c 300 "$tmp/err")"; fi
}
head -c 200000 "$W" >"$tmp/truncated.bvh"
bvh_bad truncated "the file ends inside frame 260 (43 of 96 values; truncated?)" "$tmp/truncated.bvh"
head -n 300 "$W" >"$tmp/truncated2.bvh"
bvh_bad truncated-lines "line 301: the file ends after 113 of 360 frames" "$tmp/truncated2.bvh"
sed '5s/CHANNELS 6/CHANNELS 5/' "$W" >"$tmp/channels.bvh"
bvh_bad channel-count "line 5: CHANNELS 5 lists 6 channel names" "$tmp/channels.bvh"
sed '200s/^\([-0-9.]*\) /\1 x1y /' "$W" >"$tmp/nonnum.bvh"
bvh_bad non-numeric "line 200: frame 12, channel 2: 'x1y' is not a number" "$tmp/nonnum.bvh"
bvh_bad unknown-joint "no joint named 'RightElbow'" "$W" RightArm,RightElbow
sed '9s/JOINT LHipJoint/JOINTS LHipJoint/; 6s/JOINT LHipJoint/JOINTX LHipJoint/' "$W" >"$tmp/kw.bvh"
bvh_bad keyword "line 6: unexpected 'JOINTX'" "$tmp/kw.bvh"
awk 'NR==190{$0=$0" 1.5"}1' "$W" >"$tmp/long.bvh"
bvh_bad row-length "line 190: frame 2 has 97 values, the hierarchy has 96 channels" "$tmp/long.bvh"

# --- Layers and exports on automatic designs of the shared characters.
for c in satyr-leg arm-wave dragon-wing dragon-tail; do
    if "$L" design --auto "$SHARED/characters/$c.json" -o "$tmp/$c-mech.json" >"$tmp/out" 2>"$tmp/err"; then
        tally < <("$PY" "$HERE/fab_check.py" "$L" "$tmp/$c-mech.json" "$tmp" 2>&1)
    else
        bad "design-$c" "$(tail -c 300 "$tmp/err")"
    fi
done

# --- Shaped links (linkage shape): less tangent change than straight bars, then the same
# independent layer and export checks on the curved parts.
for c in satyr-leg arm-wave; do
    M="$tmp/$c-mech.json"
    S="$tmp/$c-shaped.json"
    if "$L" shape "$M" --tension 1.2 -o "$S" >"$tmp/out" 2>"$tmp/err" &&
        "$PY" -c 'import json, sys
s = json.load(open(sys.argv[1]))
d = json.load(open(sys.argv[2]))
shaped = [c for c in d["components"] if "shape" in c]
assert s["after"]["mean"] < s["before"]["mean"] and s["after"]["cost"] < s["before"]["cost"], s
assert len(shaped) == s["links"] >= 4 and d["shaping"]["tension"] == 1.2, (len(shaped), s)
assert all(len(c["shape"]["pins"]) == len(c["shape"]["tangents"]) >= 2 for c in shaped)' \
            "$tmp/out" "$S" 2>"$tmp/err"; then
        ok "shape-$c"
        echo "     shape-$c: $(cat "$tmp/out")"
        tally < <("$PY" "$HERE/fab_check.py" "$L" "$S" "$tmp" 2>&1)
    else
        bad "shape-$c" "$(tail -c 300 "$tmp/err")"
    fi
done
"$L" shape "$M" --link nosuch=1 -o "$tmp/x.json" 2>"$tmp/err"
rc=$?; [ $rc -eq 2 ] && grep -q "no component 'nosuch'" "$tmp/err" && ok shape-bad-link ||
    bad shape-bad-link "exit $rc: $(cat "$tmp/err")"

# --- Export errors: a hole larger than its boss, a sheet smaller than a part.
M="$tmp/satyr-leg-mech.json"
"$L" export "$M" --format svg --bar-width 4 --boss 4 --hole 9 -o "$tmp/x.svg" 2>"$tmp/err"
rc=$?; [ $rc -eq 2 ] && grep -q "does not fit in the boss" "$tmp/err" && ok export-hole-too-big ||
    bad export-hole-too-big "exit $rc: $(cat "$tmp/err")"
"$L" export "$M" --format dxf --sheet 100x100 -o "$tmp/x.dxf" 2>"$tmp/err"
rc=$?; [ $rc -eq 2 ] && grep -q "does not fit on a 100.0 x 100.0 sheet" "$tmp/err" && ok export-sheet-too-small ||
    bad export-sheet-too-small "exit $rc: $(cat "$tmp/err")"
"$L" export "$M" --format pdf -o "$tmp/x.pdf" 2>"$tmp/err"
rc=$?; [ $rc -eq 2 ] && ok export-bad-format || bad export-bad-format "exit $rc"

echo "fab: $pass passed, $fail failed, 0 skipped"
[ "$fail" -eq 0 ]
