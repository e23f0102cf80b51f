#!/usr/bin/env bash
# Load and soak test of linkaged: wrk at 64 connections for LK_SOAK_SECONDS (default 300)
# on a mix of reads (GET the design, its motion, its steps) and candidate searches,
# rotating over 64 users; the daemon's RSS sampled every 10 s. Prints throughput, p50/p99,
# errors, and the RSS curve (start, every sample, end).
set -euo pipefail
BUILD=${BUILD:-build}
SHARED=${LK_SHARED:-../shared}
DUR=${LK_SOAK_SECONDS:-300}
tmp=$(mktemp -d)
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; rm -rf "$tmp"' EXIT
"$BUILD/linkaged" --port 0 --db "$tmp/db/l.db" --web web --workers 1 \
    --per-ip-connections 256 --log-level warn >"$tmp/out" 2>"$tmp/log" &
pid=$!
for _ in $(seq 100); do grep -q listening "$tmp/out" && break; sleep 0.1; done
port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out")
rss() { awk '/VmRSS/ { printf "%.1f", $2 / 1024 }' /proc/$pid/status; }
python3 - "$port" "$SHARED/characters/satyr-leg.json" "$tmp" <<'PY'
import json, sys, urllib.request
port, satyr, tmp = sys.argv[1:4]
def call(method, path, body=None, token=None):
    req = urllib.request.Request("http://127.0.0.1:%s%s" % (port, path), method=method,
                                 data=json.dumps(body).encode() if body is not None else None)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", "Bearer " + token)
    with urllib.request.urlopen(req) as r:
        return json.loads(r.read() or b"{}")
tokens = []
for i in range(64):
    e = "soak%d@example.com" % i
    call("POST", "/api/v1/users", {"email": e, "password": "soak test pass", "name": "s"})
    tokens.append(call("POST", "/api/v1/sessions", {"email": e, "password": "soak test pass"})["token"])
t = call("POST", "/api/v1/teams", {"name": "soak"}, tokens[0])["team"]["id"]
for i in range(1, 64):
    call("POST", "/api/v1/teams/%s/members" % t, {"email": "soak%d@example.com" % i, "role": "editor"}, tokens[0])
p = call("POST", "/api/v1/teams/%s/projects" % t, {"name": "p"}, tokens[0])["project"]["id"]
d = call("POST", "/api/v1/projects/%s/designs" % p, {"name": "satyr", "assembly": json.load(open(satyr))}, tokens[0])["design"]["id"]
with open(tmp + "/mix.lua", "w") as f:
    f.write("tokens = {" + ",".join('"%s"' % x for x in tokens) + "}\n")
    f.write('local d = "/api/v1/designs/%s"\n' % d)
    f.write('''
local n = 0
request = function()
  n = n + 1
  local h = {["Authorization"] = "Bearer " .. tokens[n % #tokens + 1]}
  local k = n % 10
  if k == 0 then
    h["Content-Type"] = "application/json"
    return wrk.format("POST", d .. "/candidates", h, '{"motor":"thigh-joint","count":6}')
  elseif k < 4 then return wrk.format("GET", d .. "/motion", h)
  elseif k < 6 then return wrk.format("GET", d .. "/steps", h)
  else return wrk.format("GET", d, h) end
end
done = function(s, lat, req)
  io.write(string.format("RESULT %.1f %.2f %.2f %d %d %d\\n", s.requests / (s.duration / 1e6),
    lat:percentile(50) / 1000, lat:percentile(99) / 1000,
    s.errors.status, s.errors.connect + s.errors.read + s.errors.write + s.errors.timeout, s.requests))
end
''')
PY
echo "  RSS at start (after 64 sign-ups): $(rss) MiB"
wrk -t2 -c64 -d${DUR}s --latency -s "$tmp/mix.lua" "http://127.0.0.1:$port/" >"$tmp/wrk" 2>&1 &
wpid=$!
curve=""
while kill -0 $wpid 2>/dev/null; do curve="$curve $(rss)"; sleep 10; done
read -r _ rps p50 p99 status other total <<<"$(grep RESULT "$tmp/wrk")"
echo "  mix (40% GET design, 30% motion, 20% steps, 10% candidate searches) at 64 connections for ${DUR}s"
echo "  requests $total, $rps req/s, p50 ${p50} ms, p99 ${p99} ms, non-2xx $status, socket errors $other"
echo "  RSS MiB every 10 s:$curve"
echo "  RSS at end: $(rss) MiB"
