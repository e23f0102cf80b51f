#!/usr/bin/env bash
# Load test of linkaged with wrk: a mix of reads, candidate searches and commits.
#
# 64 users share a team. Eight read-only designs take the reads (GET the design, its
# motion, its steps); each user owns one more design that cycles through the design
# loop a person drives: search candidates for the thigh motor, commit the best one
# (POST steps with the version the search answered), check out the input step again
# (undo), and so on. The Lua script keeps each design's version from the answers, so a
# commit never conflicts; a design searches at most once every 3 s (the per-user search
# limit is 20 at once then one every 2 s, and staying under it keeps 429s out of the mix).
#
# Settings: LK_LOAD_SECONDS (300), LK_LOAD_CONNECTIONS (64), LK_LOAD_DELAY_MS (0: closed
# loop; a delay per request gives a moderate, steady load), LK_LOAD_RSS_EVERY (10 s).
# Prints throughput, p50/p90/p99, the errors by kind, the searches, commits and undos
# acknowledged, and the daemon's RSS curve. Afterwards the database is checked: the
# number of committed candidate steps is at least the commits acknowledged with 201 and
# at most that plus the designs (a commit in flight when wrk stops may have landed), and
# PRAGMA integrity_check is ok. Exit status 1 if anything failed.
set -euo pipefail
BUILD=${BUILD:-build}
SHARED=${LK_SHARED:-../shared}
DUR=${LK_LOAD_SECONDS:-300}
CONNS=${LK_LOAD_CONNECTIONS:-64}
DELAY=${LK_LOAD_DELAY_MS:-0}
EVERY=${LK_LOAD_RSS_EVERY:-10}
THREADS=2
[ "$CONNS" -lt 2 ] && THREADS=1
tmp=$(mktemp -d)
pid=
trap '[ -n "$pid" ] && kill $pid 2>/dev/null; wait 2>/dev/null; rm -rf "$tmp"' EXIT
"$BUILD/linkaged" --port 0 --db "$tmp/db/l.db" --web web --workers 1 \
    --per-ip-connections 256 --log-level warn >"$tmp/out" 2>"$tmp/log" &
pid=$!
for _ in $(seq 100); do grep -q listening "$tmp/out" && break; sleep 0.1; done
port=$(sed -n 's/.*:\([0-9]*\)$/\1/p' "$tmp/out")
rss() { awk '/VmRSS/ { printf "%.1f", $2 / 1024 }' /proc/$pid/status; }

python3 bench/populate.py "$port" "$SHARED/characters/satyr-leg.json" "$tmp/mix.lua" \
    --shared 8 --owned
cat >>"$tmp/mix.lua" <<LUA
local nthreads, delay_ms = $THREADS, $DELAY
LUA
cat >>"$tmp/mix.lua" <<'LUA'
-- Each wrk thread has its own Lua state; thread i drives the write designs i, i+n, ...
local threads, counter = {}, 0
function setup(thread)
  counter = counter + 1
  thread:set("tid", counter)
  table.insert(threads, thread)
end

local mine, by_id, ready, n = {}, {}, {}, 0
searches, commits, undos, write_errors = 0, 0, 0, 0
function init(args)
  for i, w in ipairs(writes) do
    if (i - 1) % nthreads == tid - 1 then
      w.op, w.next_search = "search", 0
      table.insert(mine, w)
      by_id[w.id] = w
      table.insert(ready, w)
    end
  end
end

local function hdr(token, json)
  local h = {["Authorization"] = "Bearer " .. token}
  if json then h["Content-Type"] = "application/json" end
  return h
end

local function write_request(w)
  local base = "/api/v1/designs/" .. w.id
  local h = hdr(tokens[w.user], true)
  if w.op == "search" then
    w.next_search = os.time() + 3
    return wrk.format("POST", base .. "/candidates", h, '{"motor":"thigh-joint","count":6}')
  elseif w.op == "commit" then
    return wrk.format("POST", base .. "/steps", h,
                      string.format('{"version":%d,"candidate":0}', w.version))
  else
    return wrk.format("POST", base .. "/checkout", h,
                      string.format('{"version":%d,"step":"%s"}', w.version, w.root))
  end
end

function request()
  n = n + 1
  if n % 3 == 0 then
    local now = os.time()
    for i, w in ipairs(ready) do
      if w.op ~= "search" or w.next_search <= now then
        table.remove(ready, i)
        return write_request(w)
      end
    end
  end
  local d = "/api/v1/designs/" .. reads[n % #reads + 1]
  local h = hdr(tokens[n % #tokens + 1], false)
  local k = n % 5
  if k == 0 then return wrk.format("GET", d .. "/motion", h)
  elseif k == 1 then return wrk.format("GET", d .. "/steps", h)
  else return wrk.format("GET", d, h) end
end

if delay_ms > 0 then
  function delay() return delay_ms end
end

-- Reads go to the read designs only, so every answer naming a write design is the answer
-- to that design's write: a search ({"design":"ID","step":..,"version":V,"motor"..}) or a
-- commit or undo ({"design":{"id":"ID",..,"version":V,..,"step_kind":K}).
function response(status, headers, body)
  local id, v = body:match('^{"design":"(%d+)","step":"%d+","version":(%d+),"motor"')
  local w = id and by_id[id]
  if w and w.op == "search" then
    searches = searches + 1
    w.op, w.version = "commit", tonumber(v)
    table.insert(ready, w)
    return
  end
  id, v = body:match('^{"design":{"id":"(%d+)","project":"%d+","name":"[^"]*","version":(%d+)')
  w = id and by_id[id]
  if w and tonumber(v) > w.version then
    local kind = body:match('"step_kind":"(%a+)"')
    if w.op == "commit" and kind == "candidate" then
      commits = commits + 1
      w.op = "undo"
    elseif w.op == "undo" and kind == "input" then
      undos = undos + 1
      w.op = "search"
    else
      write_errors = write_errors + 1
    end
    w.version = tonumber(v)
    table.insert(ready, w)
    return
  end
  if status >= 400 and body:find('"code"') then
    -- A failed write leaves its design out of the rotation; counted in errors.status.
    io.stderr:write("non-2xx " .. status .. ": " .. body:sub(1, 200) .. "\n")
  end
end

function done(s, lat, req)
  local sr, cm, ud, we = 0, 0, 0, 0
  for _, t in ipairs(threads) do
    sr = sr + t:get("searches"); cm = cm + t:get("commits")
    ud = ud + t:get("undos"); we = we + t:get("write_errors")
  end
  io.write(string.format("RESULT %.1f %.2f %.2f %.2f %d %d %d %d %d %d %d %d %d %d\n",
    s.requests / (s.duration / 1e6), lat:percentile(50) / 1000, lat:percentile(90) / 1000,
    lat:percentile(99) / 1000, s.requests, s.errors.status, s.errors.connect,
    s.errors.read, s.errors.write, s.errors.timeout, sr, cm, ud, we))
end
LUA

echo "  RSS at start (after 64 sign-ups, 72 designs): $(rss) MiB"
wrk -t$THREADS -c$CONNS -d${DUR}s --timeout 10s --latency -s "$tmp/mix.lua" \
    "http://127.0.0.1:$port/" >"$tmp/wrk" 2>"$tmp/wrk.err" &
wpid=$!
curve=""
start=$(rss)
peak=$start
while kill -0 $wpid 2>/dev/null; do
    r=$(rss); curve="$curve $r"
    peak=$(awk -v a="$peak" -v b="$r" 'BEGIN { print (b > a ? b : a) }')
    sleep "$EVERY"
done
wait $wpid || true
end=$(rss)
if ! grep -q RESULT "$tmp/wrk"; then
    cat "$tmp/wrk" "$tmp/wrk.err"
    echo "load: wrk printed no result"; exit 1
fi
read -r _ rps p50 p90 p99 total status econn eread ewrite etime searches commits undos werr \
    <<<"$(grep RESULT "$tmp/wrk")"
echo "  mix at $CONNS connections for ${DUR}s (delay ${DELAY} ms): two reads in three" \
     "(GET design 60%, motion 20%, steps 20%), the rest search, commit, undo"
echo "  requests $total, $rps req/s, p50 $p50 ms, p90 $p90 ms, p99 $p99 ms"
echo "  errors: non-2xx $status, connect $econn, read $eread, write $ewrite, timeout $etime," \
     "unexpected write answers $werr"
echo "  acknowledged: searches $searches, commits $commits, undos $undos"
echo "  RSS MiB every ${EVERY} s:$curve"
echo "  RSS start $start MiB, peak $peak MiB, end $end MiB"
head -n 5 "$tmp/wrk.err" | sed 's/^/  wrk: /'
kill $pid; wait $pid 2>/dev/null || true
pid=
python3 - "$tmp/db/l.db" "$commits" $(cat "$tmp/mix.lua.writes") <<'PY'
import sqlite3, sys
db, acked, ids = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
con = sqlite3.connect(db)
ok = con.execute("PRAGMA integrity_check").fetchone()[0]
q = "SELECT count(*) FROM steps WHERE kind = 'candidate' AND design_id IN (%s)" % ",".join("?" * len(ids))
steps = con.execute(q, ids).fetchone()[0]
print("  database: integrity_check %s, candidate steps %d for %d commits acknowledged" % (ok, steps, acked))
sys.exit(0 if ok == "ok" and acked <= steps <= acked + len(ids) else 1)
PY
fails=$(( status + econn + eread + ewrite + etime + werr ))
if [ "$fails" -ne 0 ] || [ "$commits" -eq 0 ]; then
    echo "load: FAILED ($fails errors, $commits commits)"; exit 1
fi
echo "load: ok"
