#!/usr/bin/env bash
# The install test (what CI runs instead of building the Docker image): `make install
# PREFIX=<tmp>/prefix` from the repository root, then the INSTALLED daemon is started
# from a directory outside the repository with the installed front end and migrations,
# must print "listening on", answer GET /healthz with 200 and the schema version of the
# installed migrations, serve the installed index.html at /, and exit 0 on SIGTERM. The
# installed systemd unit and sample configuration must exist and name the prefix, and
# the daemon must also start from the sample configuration's variables alone.
# Closes with "install: N passed, N failed, 0 skipped"; exits non-zero on failures.
#
#   tests/install/run.sh          INSTALL_KEEP=1 keeps the temporary prefix
set -u -o pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
TMP=$(mktemp -d /tmp/lk-install-XXXXXX)
PREFIX=$TMP/prefix
pass=0
fail=0
pid=

cleanup() {
    if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
        kill -KILL "$pid" 2>/dev/null
    fi
    if [ -n "${INSTALL_KEEP:-}" ]; then
        echo "install: kept $TMP"
    else
        rm -rf "$TMP"
    fi
}
trap cleanup EXIT

ok() {
    echo "ok   $1"
    pass=$((pass + 1))
}
bad() {
    echo "FAIL $1${2:+: $2}"
    fail=$((fail + 1))
}
check() { # check NAME COMMAND...
    local name=$1
    shift
    if "$@" >/dev/null 2>&1; then ok "$name"; else bad "$name"; fi
}
finish() {
    echo "install: $pass passed, $fail failed, 0 skipped"
    [ "$fail" -eq 0 ]
    exit
}

# ------------------------------------------------------------------- make install
echo "== make install PREFIX=$PREFIX"
# The plain build: a BUILD=build-san or SANITIZE exported by tests/run.sh must not leak in.
if env -u BUILD -u SANITIZE make -C "$ROOT" install PREFIX="$PREFIX" >"$TMP/make.log" 2>&1
then
    ok "make install"
else
    tail -n 30 "$TMP/make.log"
    bad "make install" "see the log above"
    finish
fi

check "bin/linkaged installed and executable" test -x "$PREFIX/bin/linkaged"
check "bin/linkage installed and executable" test -x "$PREFIX/bin/linkage"
nmig=$(find "$PREFIX/share/linkage/migrations" -name '[0-9][0-9][0-9][0-9]*.sql' 2>/dev/null |
    wc -l)
repo_mig=$(find "$ROOT/migrations" -name '[0-9][0-9][0-9][0-9]*.sql' | wc -l)
if [ "$nmig" -gt 0 ] && [ "$nmig" -eq "$repo_mig" ]; then
    ok "share/linkage/migrations holds the $nmig migrations"
else
    bad "share/linkage/migrations" "$nmig installed, $repo_mig in the repository"
fi
schema=$(find "$PREFIX/share/linkage/migrations" -name '[0-9][0-9][0-9][0-9]*.sql' \
    -printf '%f\n' 2>/dev/null | sed -E 's/^0*([0-9]+).*/\1/' | sort -n | tail -n 1)
WEB=$PREFIX/share/linkage/web
check "share/linkage/web/index.html installed" cmp "$ROOT/web/index.html" "$WEB/index.html"
leftovers=$(cd "$WEB" 2>/dev/null && ls -d node_modules test package.json \
    package-lock.json 2>/dev/null | tr '\n' ' ')
if [ -z "$leftovers" ]; then
    ok "no development files in share/linkage/web"
else
    bad "no development files in share/linkage/web" "found $leftovers"
fi

UNIT=$PREFIX/lib/systemd/system/linkaged.service
CONF=$PREFIX/etc/linkage/linkaged.conf.sample
check "systemd unit installed" test -f "$UNIT"
check "unit starts the installed daemon" grep -qx "ExecStart=$PREFIX/bin/linkaged" "$UNIT"
check "unit reads the installed configuration" \
    grep -qx "EnvironmentFile=-$PREFIX/etc/linkage/linkaged.conf" "$UNIT"
check "sample configuration installed" test -f "$CONF"
check "sample configuration names the installed web directory" \
    grep -qx "LINKAGED_WEB=$PREFIX/share/linkage/web" "$CONF"
check "sample configuration names the installed migrations" \
    grep -qx "LINKAGED_MIGRATIONS=$PREFIX/share/linkage/migrations" "$CONF"
if grep -q '@[A-Z]*@' "$UNIT" "$CONF" 2>/dev/null; then
    bad "no unreplaced @PLACEHOLDERS@" "$(grep -h '@[A-Z]*@' "$UNIT" "$CONF" | head -n 3)"
else
    ok "no unreplaced @PLACEHOLDERS@"
fi
if ! command -v systemd-analyze >/dev/null 2>&1; then
    bad "systemd-analyze verify" "systemd-analyze is missing (apt-get install -y systemd)"
elif systemd-analyze verify "$UNIT" >"$TMP/verify.log" 2>&1; then
    ok "systemd-analyze verify"
else
    bad "systemd-analyze verify" "$(head -n 3 "$TMP/verify.log")"
fi
check "installed linkaged --self-test" "$PREFIX/bin/linkaged" --self-test

# ------------------------------------------------------------------- the installed daemon
# HTTP GET: prints the status code; the body goes to $3.
get() {
    curl -s -o "$3" -w '%{http_code}' --max-time 10 "http://127.0.0.1:$1$2" 2>/dev/null ||
        echo 000
}

# Start the installed daemon (arguments: the daemon's flags) from $TMP, outside the
# repository; sets pid and port.
start() {
    local out=$TMP/stdout.$1
    shift
    : >"$out"
    (cd "$TMP" && exec "$PREFIX/bin/linkaged" "$@" >"$out" 2>>"$TMP/stderr.log") &
    pid=$!
    port=
    for _ in $(seq 1 200); do
        port=$(sed -nE 's|^listening on http://127\.0\.0\.1:([0-9]+)$|\1|p' "$out")
        [ -n "$port" ] && return 0
        kill -0 "$pid" 2>/dev/null || return 1
        sleep 0.1
    done
    return 1
}

# SIGTERM; sets rc to the exit code ("timeout" after 30 s). Not in a subshell: only the
# shell that started the daemon can wait for it.
stop() {
    kill -TERM "$pid"
    rc=timeout
    for _ in $(seq 1 300); do
        if ! kill -0 "$pid" 2>/dev/null; then
            wait "$pid"
            rc=$?
            break
        fi
        sleep 0.1
    done
    [ "$rc" = timeout ] && kill -KILL "$pid" 2>/dev/null
    pid=
}

serve_checks() { # serve_checks LABEL
    local label=$1 st
    st=$(get "$port" /healthz "$TMP/healthz.json")
    if [ "$st" = 200 ] && grep -q '"status" *: *"ok"' "$TMP/healthz.json"; then
        ok "$label: GET /healthz answers 200 ok"
    else
        bad "$label: GET /healthz" "status $st, body $(head -c 200 "$TMP/healthz.json")"
    fi
    if grep -qE "\"schema_version\" *: *$schema([^0-9]|$)" "$TMP/healthz.json"; then
        ok "$label: schema_version is the installed migrations' $schema"
    else
        bad "$label: schema_version" "want $schema, got $(head -c 200 "$TMP/healthz.json")"
    fi
    st=$(get "$port" / "$TMP/index.html")
    if [ "$st" = 200 ] && cmp -s "$TMP/index.html" "$WEB/index.html"; then
        ok "$label: GET / serves the installed index.html"
    else
        bad "$label: GET /" "status $st"
    fi
}

# installed TAG LABEL [FLAGS...]: start the installed daemon with FLAGS, run serve_checks
# (and for the flags, that the database is under --db), then SIGTERM must exit 0.
installed() {
    local tag=$1 label=$2
    shift 2
    if start "$tag" "$@"; then
        ok "$label: the installed daemon prints 'listening on' (port $port)"
        serve_checks "$label"
        [ "$tag" = flags ] && check "database created under --db" test -f "$TMP/db/linkage.db"
        stop
        if [ "$rc" = 0 ]; then ok "$label: SIGTERM: exit code 0"; else bad "$label: SIGTERM" "exit $rc"; fi
    else
        bad "$label: the installed daemon prints 'listening on'" "$(tail -n 5 "$TMP/stderr.log")"
        [ -n "$pid" ] && kill -KILL "$pid" 2>/dev/null
        pid=
    fi
}

echo "== the installed daemon"
installed flags flags --port 0 --db "$TMP/db/linkage.db" --web "$WEB" \
    --migrations "$PREFIX/share/linkage/migrations"

echo "== the installed daemon from the sample configuration"
# The sample's variables as systemd's EnvironmentFile would set them, with a free port
# and a temporary database instead of /var/lib/linkage.
if (
    set -a
    # shellcheck disable=SC1090
    . "$CONF"
    set +a
    env | grep -q '^LINKAGED_WEB='
) 2>/dev/null; then
    set -a
    # shellcheck disable=SC1090
    . "$CONF"
    set +a
    export LINKAGED_PORT=0 LINKAGED_BIND=127.0.0.1 LINKAGED_DB=$TMP/db2/linkage.db
    installed conf "sample configuration"
    unset LINKAGED_PORT LINKAGED_BIND LINKAGED_DB LINKAGED_WEB LINKAGED_MIGRATIONS
else
    bad "sample configuration is a shell-readable environment file"
fi
finish
