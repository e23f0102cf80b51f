# Output paths, sourced by tests/cli/run.sh (uses its L, SHARED, SATYR, tmp, expect, ok,
# bad). Every command that writes a file (-o, --checkpoint, the daemon's --db) is pointed
# at what may already be there, all of it made in a temporary directory: a FIFO and a
# character device stay what they were and get the output, a symbolic link is written
# through, a file keeps its mode, "-" is standard output, and a path that cannot be
# written exits 2 naming the path and the reason. Nothing outside $tmp is touched: the
# device node is a copy of /dev/null's numbers made with mknod in $W.

W="$tmp/w"
mkdir -p "$W"
"$L" design --auto "$SHARED/characters/arm-wave.json" -o "$W/mech.json" >/dev/null 2>&1
"$L" candidates "$SATYR" --motor thigh-joint --starts 2 --count 2 -o "$W/cands.json" 2>/dev/null
"$L" layers "$W/mech.json" -o "$W/layered.json" >/dev/null 2>&1
BVH_IN="$SHARED/data/bvh/jumping_jacks.bvh"
DRAGON=docs/examples/dragon/dragon.json

# NAME|ARGUMENTS with OUT where the output path goes (|SUFFIX: the file written is
# OUT plus SUFFIX, for `character export`, which takes a prefix).
outputs=(
    "simulate|simulate $SATYR --samples 16 -o OUT"
    "candidates|candidates $SATYR --motor thigh-joint --starts 2 --count 2 -o OUT"
    "apply|apply $SATYR $W/cands.json --pick 0 -o OUT"
    "auxiliary|auxiliary $SATYR --a thigh --qa 50,0 --b shin --qb 40,0 -o OUT"
    "crank|crank $SATYR --on body --at 0,40 -o OUT"
    "design|design --auto $SHARED/characters/arm-wave.json -o OUT"
    "optimize|optimize $W/mech.json --evals 40 -o OUT"
    "optimize-checkpoint|optimize $W/mech.json --evals 40 --checkpoint OUT -o $W/opt.json"
    "import-bvh|import-bvh $BVH_IN --chain LeftShoulder,LeftElbow,LeftWrist -o OUT"
    "shape|shape $W/mech.json -o OUT"
    "layers|layers $W/mech.json -o OUT"
    "export|export $W/layered.json --format svg -o OUT"
    "export-stl|export $W/layered.json --format stl -o OUT"
    "character-simulate|character simulate $DRAGON -o OUT"
    "character-export|character export $DRAGON --format dxf -o OUT|-neck.dxf"
)

# run_out SPEC PATH: run the command of SPEC with PATH for OUT; stdout $W/so, stderr $W/se.
run_out() {
    local args=() word
    read -ra words <<<"${1#*|}"
    for word in "${words[@]%%|*}"; do
        [ "$word" = OUT ] && word=$2
        args+=("$word")
    done
    timeout 120 "$L" "${args[@]}" >"$W/so" 2>"$W/se"
}

is_root=0
[ "$(id -u)" = 0 ] && mknod "$W/probe" c 1 3 2>/dev/null && is_root=1 && rm -f "$W/probe"
for spec in "${outputs[@]}"; do
    name=${spec%%|*}
    rest=${spec#*|}
    suffix=""
    case "$rest" in *"|"*) suffix=${rest##*|} ;; esac
    d="$W/$name"
    mkdir -p "$d"
    # A plain new file: the reference exit code and output.
    run_out "$spec" "$d/ref"
    want=$?
    if [ ! -s "$d/ref$suffix" ]; then
        bad "out-$name" "no output in $d/ref$suffix (exit $want): $(head -c 300 "$W/se")"
        continue
    fi
    head -c 64 "$d/ref$suffix" >"$d/head"

    # A symbolic link (relative, to a file not there yet) is written through.
    ln -s target "$d/link$suffix"
    run_out "$spec" "$d/link"
    rc=$?
    if [ $rc -eq "$want" ] && [ -L "$d/link$suffix" ] && [ -s "$d/target" ] &&
        cmp -s -n 64 "$d/target" "$d/head"; then ok "out-$name-link"
    else bad "out-$name-link" "exit $rc; $(ls -l "$d" | tr '\n' ' ')"; fi

    # An existing file keeps its mode.
    echo old >"$d/mode$suffix"
    chmod 640 "$d/mode$suffix"
    run_out "$spec" "$d/mode"
    rc=$?
    if [ $rc -eq "$want" ] && [ "$(stat -c %a "$d/mode$suffix")" = 640 ] &&
        cmp -s -n 64 "$d/mode$suffix" "$d/head"; then ok "out-$name-mode"
    else bad "out-$name-mode" "exit $rc, mode $(stat -c %a "$d/mode$suffix")"; fi

    # A FIFO stays a FIFO and its reader gets the output. (Not a checkpoint: it is
    # opened again every generation, and `cat` reads until the first writer closes.)
    if [ "$name" != optimize-checkpoint ]; then
        mkfifo "$d/fifo$suffix"
        timeout 30 cat "$d/fifo$suffix" >"$d/fifo.got" &
        reader=$!
        run_out "$spec" "$d/fifo"
        rc=$?
        if [ -p "$d/fifo$suffix" ]; then # in case the command never opened it
            exec 3<>"$d/fifo$suffix"
            exec 3>&-
        fi
        wait $reader
        if [ $rc -eq "$want" ] && [ -p "$d/fifo$suffix" ] && cmp -s -n 64 "$d/fifo.got" "$d/head"
        then ok "out-$name-fifo"
        else bad "out-$name-fifo" "exit $rc, $(stat -c %F "$d/fifo$suffix"), $(wc -c <"$d/fifo.got") bytes read"; fi
    fi

    # A character device (ours: mknod in $d) stays one; /dev/null's numbers.
    if [ $is_root = 1 ]; then
        mknod "$d/null$suffix" c 1 3
        run_out "$spec" "$d/null"
        rc=$?
        if [ $rc -eq "$want" ] && [ -c "$d/null$suffix" ] &&
            [ "$(stat -c %t:%T "$d/null$suffix")" = 1:3 ]; then ok "out-$name-device"
        else bad "out-$name-device" "exit $rc, $(stat -c '%F %t:%T' "$d/null$suffix")"; fi
    fi

    # "-" is standard output (for the checkpoint: the state, then the summary line).
    if [ -z "$suffix" ]; then
        run_out "$spec" -
        rc=$?
        if [ "$name" = optimize-checkpoint ]; then # every generation's state, the summary
            [ "$(wc -c <"$W/so")" -gt "$(wc -c <"$d/ref")" ] && cmp -s -n 8 "$W/so" "$d/head"
        else
            cmp -s -n 64 "$W/so" "$d/head"
        fi
        if [ $? -eq 0 ] && [ $rc -eq "$want" ]; then ok "out-$name-stdout"
        else bad "out-$name-stdout" "exit $rc: $(head -c 200 "$W/se")"; fi
    fi

    # A missing directory and a directory: exit 2, the path and the reason.
    run_out "$spec" "$d/nodir/x"
    rc=$?
    if [ $rc -eq 2 ] && grep -q "cannot write .*$d/nodir/x$suffix: No such file or directory" "$W/se"
    then ok "out-$name-nodir"
    else bad "out-$name-nodir" "exit $rc: $(head -c 300 "$W/se")"; fi
    if [ -z "$suffix" ]; then
        mkdir "$d/adir"
        run_out "$spec" "$d/adir"
        rc=$?
        if [ $rc -eq 2 ] && grep -q "cannot write .*$d/adir: Is a directory" "$W/se"
        then ok "out-$name-directory"
        else bad "out-$name-directory" "exit $rc: $(head -c 300 "$W/se")"; fi
    fi

    # No temporary file is left behind.
    left=$(find "$d" -name '*.tmp')
    [ -z "$left" ] && ok "out-$name-no-temporary" || bad "out-$name-no-temporary" "$left"
done

# Permission denied, as a user who may not write the directory (root may write anything).
if [ "$(id -u)" = 0 ] && command -v runuser >/dev/null; then
    P=$(mktemp -d)
    chmod 755 "$P"
    cp "$SATYR" "$P/in.json"
    mkdir "$P/ro"
    chmod 555 "$P/ro"
    runuser -u nobody -- "$L" simulate "$P/in.json" -o "$P/ro/x.json" >/dev/null 2>"$W/se"
    rc=$?
    if [ $rc -eq 2 ] && grep -q "cannot write $P/ro/x.json: Permission denied" "$W/se"; then
        ok out-permission
    else bad out-permission "exit $rc: $(head -c 300 "$W/se")"; fi
    rm -rf "$P"
fi

# ---- the daemon's own file: its SQLite database (--db)
D="${L%/linkage}/linkaged"
# start_daemon DB: start linkaged on a free port; sets $dpid, or returns 1 with its stderr.
start_daemon() {
    "$D" --port 0 --db "$1" --migrations migrations --web web --workers 1 --threads 2 \
        --log-level error >"$W/dout" 2>"$W/derr" &
    dpid=$!
    for _ in $(seq 200); do
        grep -q "^listening on" "$W/dout" && return 0
        kill -0 $dpid 2>/dev/null || return 1
        sleep 0.05
    done
    return 1
}
stop_daemon() { kill -TERM $dpid; wait $dpid; }

mkdir -p "$W/db"
ln -s data/real.db "$W/db/link.db"
mkdir "$W/db/data"
if start_daemon "$W/db/link.db" && stop_daemon && [ -L "$W/db/link.db" ] &&
    [ -f "$W/db/data/real.db" ] && [ -s "$W/db/data/real.db" ]; then ok daemon-db-link
else bad daemon-db-link "$(head -c 300 "$W/derr"); $(ls -l "$W/db" | tr '\n' ' ')"; fi
chmod 640 "$W/db/data/real.db"
if start_daemon "$W/db/link.db" && stop_daemon &&
    [ "$(stat -c %a "$W/db/data/real.db")" = 640 ]; then ok daemon-db-mode
else bad daemon-db-mode "mode $(stat -c %a "$W/db/data/real.db"): $(head -c 300 "$W/derr")"; fi
mkfifo "$W/db/fifo"
mkdir "$W/db/adir"
nodes="fifo|a FIFO
adir|a directory"
if [ $is_root = 1 ]; then
    mknod "$W/db/null" c 1 3
    nodes="$nodes
null|a character device"
fi
while IFS='|' read -r node kind; do
    expect "daemon-db-$node" 2 "$D" --port 0 --db "$W/db/$node" --migrations migrations &&
        grep -q -- "--db $W/db/$node: $kind, not a database file" "$tmp/err" &&
        [ ! -e "$W/db/$node-journal" ] && [ ! -e "$W/db/$node-wal" ] &&
        ok "daemon-db-$node" || bad "daemon-db-$node" "$(cat "$tmp/err"); $(ls "$W/db" | tr '\n' ' ')"
done <<<"$nodes"
expect daemon-db-dash 2 env -C "$W/db" "$(cd "$(dirname "$D")" && pwd)/linkaged" --port 0 --db - &&
    grep -q -- "--db -: standard output, not a database file" "$tmp/err" && [ ! -e "$W/db/-" ] &&
    ok daemon-db-dash || bad daemon-db-dash "$(cat "$tmp/err")"
[ -p "$W/db/fifo" ] && { [ $is_root = 0 ] || [ -c "$W/db/null" ]; } && ok daemon-db-nodes-kept ||
    bad daemon-db-nodes-kept "$(ls -l "$W/db" | tr '\n' ' ')"
