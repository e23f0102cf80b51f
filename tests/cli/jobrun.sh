# `linkage job-run` against a stand-in for the daemon's API (tests/cli/stub_api.py),
# sourced by tests/cli/run.sh (uses its L, SHARED, tmp, expect, ok, bad): usage errors,
# retries on 5xx, a final 4xx, a chunked spec, and a run to its end or to a cancel.

J="$tmp/jobrun"
mkdir -p "$J"
"$L" design --auto "$SHARED/characters/arm-wave.json" -o "$J/mech.json" >/dev/null 2>&1

for url in https://127.0.0.1:1 http://127.0.0.1:0 http://127.0.0.1:/x "http://127.0.0.1:1/x?y=1" \
    127.0.0.1:1 http:// http://u@127.0.0.1:1; do
    expect "jobrun-url-$url" 2 "$L" job-run --api "$url" --job 1 --token lkj_x &&
        grep -q "is not an http://host\[:port\]\[/prefix\] URL" "$tmp/err" &&
        ok "jobrun-url $url" || bad "jobrun-url $url" "$(cat "$tmp/err")"
done
expect jobrun-token 2 "$L" job-run --api http://127.0.0.1:1 --job 1 --token 'a b' &&
    grep -q "not a job-run token" "$tmp/err" && ok jobrun-token || bad jobrun-token "$(cat "$tmp/err")"
expect jobrun-unreachable 3 "$L" job-run --api http://127.0.0.1:1 --job 1 --token lkj_x --retry-for 0 &&
    grep -q "job 1: GET /api/v1/jobs/1/spec: .*127.0.0.1.* (for 0 s, 1 attempts)" "$tmp/err" &&
    ok jobrun-unreachable || bad jobrun-unreachable "$(cat "$tmp/err")"

python3 tests/cli/stub_api.py "$J/port" "$J/log" "$J/mech.json" &
stub=$!
for _ in $(seq 300); do [ -s "$J/port" ] && break; sleep 0.05; done
api="http://127.0.0.1:$(cat "$J/port")/prefix/"
# requests JOB EXPR: evaluate a Python expression on the list `r` of the requests the stub
# got for job JOB.
requests() {
    python3 -c "import json; r=[x for x in map(json.loads, open('$J/log')) if '/jobs/$1/' in x['path']]; print($2)"
}

LINKAGE_JOB_TOKEN=lkj_env expect jobrun-retry 1 "$L" job-run --api "$api" --job 1 --retry-for 30 &&
    grep -q "the spec was refused (404): no such job" "$tmp/err" &&
    [ "$(grep -c "answered 503; retrying" "$tmp/err")" = 1 ] &&
    [ "$(requests 1 "len(r), {x['auth'] for x in r}, {x['agent'] for x in r}")" = \
        "3 {'Bearer lkj_env'} {'linkage-job-run'}" ] &&
    ok jobrun-retry || bad jobrun-retry "$(cat "$tmp/err")"

expect jobrun-cancel 0 "$L" job-run --api "$api" --job 2 --token lkj_x --retry-for 5 &&
    grep -q "job 2: stopping on request (cancel)" "$tmp/err" &&
    [ "$(requests 2 "[(x['method'], x['path']) for x in r]")" = \
        "[('GET', '/prefix/api/v1/jobs/2/spec'), ('POST', '/prefix/api/v1/jobs/2/progress')]" ] &&
    [ "$(requests 2 "r[1]['body']['lease'], r[1]['body']['progress']['generation'], len(r[1]['body']['checkpoint']) > 100, r[1]['type']")" = \
        "42 1 True application/json" ] &&
    ok jobrun-cancel || bad jobrun-cancel "$(cat "$tmp/err")"

expect jobrun-finish 0 "$L" job-run --api "$api" --job 3 --token lkj_x --retry-for 5 --threads 2 &&
    grep -q "job 3 done: step step-9" "$tmp/err" &&
    [ "$(requests 3 "r[-1]['path'], r[-1]['body']['lease'], r[-1]['body']['summary']['evaluations'] >= 30, 'pins' in r[-1]['body']['assembly'], len(r) > 3")" = \
        "/prefix/api/v1/jobs/3/result 42 True True True" ] &&
    ok jobrun-finish || bad jobrun-finish "$(cat "$tmp/err")"
kill $stub
wait $stub 2>/dev/null
