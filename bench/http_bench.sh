#!/usr/bin/env bash
# HTTP benchmark of linkaged with wrk from another process: requests per second and
# p50/p99 latency of GET /api/v1/designs/{id} and of candidate search on satyr-leg at
# 1, 16 and 64 connections, and the daemon's resident memory at idle and after load.
# Candidate searches rotate over 64 users so the per-user search limit does not bind.
set -euo pipefail
BUILD=${BUILD:-build}
SHARED=${LK_SHARED:-../shared}
DUR=${LK_BENCH_SECONDS:-8}
tmp=$(mktemp -d)
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; [ -n "${LK_KEEP:-}" ] || rm -rf "$tmp"' EXIT
"$BUILD/linkaged" --port 0 --db "$tmp/db/l.db" --web web --workers 1 --per-ip-connections 256 \
    >"$tmp/out" 2>"$tmp/log" &
pid=$!
for _ in $(seq 100); do grep -q listening "$tmp/out" && break; sleep 0.1; done
port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out")
rss() { awk '/VmRSS/ { printf "%.1f MiB\n", $2 / 1024 }' /proc/$pid/status; }
echo "  daemon RSS at start: $(rss)"

python3 bench/populate.py "$port" "$SHARED/characters/satyr-leg.json" "$tmp/tokens.lua"
design=$(sed -n 's/^reads = {"\([0-9]*\)"}$/\1/p' "$tmp/tokens.lua")
cat "$tmp/tokens.lua" > "$tmp/get.lua"
cat >> "$tmp/get.lua" <<'LUA'
local n = 0
request = function()
  n = n + 1
  return wrk.format("GET", wrk.path, {["Authorization"] = "Bearer " .. tokens[n % #tokens + 1]})
end
done = function(summary, latency, requests)
  io.write(string.format("RESULT %.1f %.2f %.2f %d %d\n", summary.requests / (summary.duration / 1e6),
    latency:percentile(50) / 1000, latency:percentile(99) / 1000,
    summary.errors.status + summary.errors.connect + summary.errors.read + summary.errors.write + summary.errors.timeout,
    summary.requests))
end
LUA
sed 's/wrk.format("GET", wrk.path, {/wrk.format("POST", wrk.path, {["Content-Type"] = "application\/json", /; s/ end$/ end/' "$tmp/get.lua" > "$tmp/post.lua"
sed -i 's|tokens\[n % #tokens + 1\]})|tokens[n % #tokens + 1]}, "{\\"motor\\":\\"thigh-joint\\",\\"count\\":6}")|' "$tmp/post.lua"

echo "  daemon RSS idle, after 64 sign-ups (argon2id 19 MiB each): $(rss)"
printf "  %-34s %5s %10s %9s %9s %7s\n" route conns req/s p50_ms p99_ms errors
for c in 1 16 64; do
    for kind in get post; do
        path=/api/v1/designs/$design
        [ $kind = post ] && path=$path/candidates
        t=$(( c < 2 ? 1 : 2 ))
        out=$(wrk -t$t -c$c -d${DUR}s --latency -s "$tmp/$kind.lua" "http://127.0.0.1:$port$path" 2>&1 | grep RESULT)
        read -r _ rps p50 p99 errs total <<<"$out"
        label="GET /designs/{id}"
        [ $kind = post ] && label="POST /designs/{id}/candidates"
        printf "  %-34s %5d %10s %9s %9s %7s\n" "$label" $c "$rps" "$p50" "$p99" "$errs"
    done
done
echo "  daemon RSS after load: $(rss)"
echo "  target: candidate search p95 < 150 ms for satyr-leg (p99 shown above bounds it)"
