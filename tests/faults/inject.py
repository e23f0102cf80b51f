#!/usr/bin/env python3
"""Fault injection over the whole API: the test daemon build-inject/linkaged-inject
(ASan and UBSan, tests/faults/inject.c) fails the N-th allocation or SQLite I/O call of
a request that asks for it with the header X-Lk-Fault, and says how many it counted in
X-Lk-Fault-Calls. For every route of the route table (GET /api/openapi.json lists them;
a route without a sample request here is a failure, so a new route cannot be forgotten)
a valid sample request is sent, for each kind

    alloc  every allocation of our code, jansson and SQLite;
    io     SQLite xRead/xWrite/xSync/xTruncate (SQLITE_IOERR_*);
    full   SQLite xWrite/xTruncate (SQLITE_FULL),

and each mode

    once   only the N-th call fails;
    from   the N-th and every later call fails (kinds alloc and io),

with N = 1, 2, ... until X-Lk-Fault-Calls < N (nothing was injected any more). Every
answer must be

  - a 5xx JSON error {"error": {"code", "message"}} with code "internal" (500) or
    "storage_unavailable" / "unavailable" (503), never a dropped connection, or
  - exactly the fault-free answer (status, body and the headers that carry meaning,
    ids and timestamps of new objects aside), never a 4xx that blames the client and
    never a 2xx with another body.

After a write answered with a 5xx the database row counts are either untouched or moved
exactly as by a successful request (a change is all or nothing; "committed, answer
lost" is counted and listed), and the same request without a fault then succeeds.
Requests with many counted calls are swept exhaustively up to --exhaustive calls
(default 400 for mode "once", --exhaustive-from 60 for "from"; the heavy samples -
candidate search, commit, shape, the simulation of a new design - 40 to 200, unless
--no-limits), and past that --samples values of N (default 60) are spread over the
rest with a stride whose offset comes from a random generator seeded with --seed
(default 1) and the sample's name, so a run is reproducible; N then goes on one by one
past the count. `--exhaustive 100000 --no-limits --modes once --kinds alloc` sweeps
every N of every sample (about an hour here).
At the end the daemon gets SIGTERM and must exit 0 with no AddressSanitizer,
LeakSanitizer or UBSan report on its stderr; first of all a daemon that leaks on purpose
(X-Lk-Fault: leak 1) must be reported, so a LeakSanitizer that cannot run here fails
the test instead of passing it.

The world is made fault-free: users (sign-ups from 127.0.0.N, a new N every 90, under
the per-address limit), a team with sixteen editors taking turns at the rate-limited
candidate search, projects, designs (one with a stored search to commit from, one with
a motor replaced for shape, export and jobs). Jobs are queued with not_before in 2099,
so no worker runs them; the job-run routes get jobs written into the database as
running under a lease, with a known job-run token, as the Slurm executor leaves them.
Writes that change what the next request needs are undone after each success (checkout
back, member removed, job resumed...). The test daemon hashes passwords at argon2's
smallest cost (tests/faults/inject.c), or the sweep would spend its time hashing.

Usage: inject.py [--only SUBSTRING ...] [--kinds alloc,io,full] [--modes once,from]
[--exhaustive N] [--exhaustive-from N] [--samples N] [--seed S] [--keep] [--count].
LK_INJECT_TRACE=1 makes the daemon print the stack of every failing call to its stderr
(kept with --keep). Closes with "inject: N passed, N failed, 0 skipped"; one check passes or fails
per sample, kind and mode, plus the leak check, the route coverage and the clean
shutdown.
"""
import argparse
import base64
import hashlib
import http.client
import json
import os
import pathlib
import random
import re
import sqlite3
import subprocess
import sys
import tempfile
import time
from faultkit import ROOT, SATYR, SHARED, Report, listening_line, terminate

BUILD = os.environ.get("INJECT_BUILD", "build-inject")
DAEMON = os.path.join(ROOT, BUILD, "linkaged-inject")
BVH = os.path.join(SHARED, "data", "bvh", "jumping_jacks.bvh")
CHARACTER = os.path.join(ROOT, "web", "examples", "dragon.character.json")
PASSWORD = "inject password"
FUTURE = "2099-01-01T00:00:00Z"
SANITIZER = re.compile(r"ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:|"
                       r"SUMMARY: (AddressSanitizer|UndefinedBehaviorSanitizer)")

# ---------------------------------------------------------------------------------------
# The daemon and requests
# ---------------------------------------------------------------------------------------


class Daemon:
    def __init__(self, tmp):
        self.tmp = tmp
        self.db = os.path.join(tmp, "db", "l.db")
        self.log = os.path.join(tmp, "stderr.log")
        self.proc = None
        self.port = None

    def start(self):
        web = os.path.join(self.tmp, "web")
        os.makedirs(web, exist_ok=True)
        with open(os.path.join(web, "index.html"), "w") as f:
            f.write("<!doctype html><title>inject</title><p>static file</p>\n")
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1",
                   ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1",
                   UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
        self.errf = open(self.log, "a")
        self.proc = subprocess.Popen(
            [DAEMON, "--port", "0", "--db", self.db, "--web", web,
             "--migrations", os.path.join(ROOT, "migrations"), "--threads", "1",
             "--workers", "1", "--log-level", "error"],
            stdout=subprocess.PIPE, stderr=self.errf, env=env)
        self.port, line = listening_line(self.proc, 60)
        if self.port is None:
            raise RuntimeError("daemon did not start: %r; stderr: %s"
                               % (line, self.stderr()[-3000:]))

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def stop(self):
        rc = terminate(self.proc, 120)
        self.errf.close()
        self.proc = None
        return rc

    def stderr(self):
        return pathlib.Path(self.log).read_text(errors="replace")


def json_body(headers, body):
    """The parsed body of a JSON answer, else None."""
    if not (headers.get("content-type", "").startswith("application/json") and body):
        return None
    try:
        return json.loads(body)
    except ValueError:
        return None


class Resp:
    """An answer: status, headers (lower-case names), body, its JSON, and the fault
    counters the inject build reports."""

    def __init__(self, status, headers, body):
        self.status, self.headers, self.body = status, headers, body
        self.json = json_body(headers, body)
        self.calls = int(headers.get("x-lk-fault-calls", "-1"))
        self.injected = int(headers.get("x-lk-fault-injected", "0"))

    def error_code(self):
        try:
            return self.json["error"]["code"]
        except (TypeError, KeyError):
            return None

    def __repr__(self):
        return "<%d %s>" % (self.status, self.body[:300])


class Req:
    """One request: method, path, JSON body (or raw bytes), bearer token, headers."""

    def __init__(self, method, path, body=None, token=None, headers=None, src=None,
                 raw=None):
        self.method = method
        self.path = path
        self.body = body
        self.token = token
        self.headers = headers or {}
        self.src = src
        self.raw = raw


STATS = {"requests": 0}


def send(d, rq, fault=None):
    h = {"Connection": "close"}
    data = rq.raw
    if data is None and rq.body is not None:
        data = json.dumps(rq.body).encode()
    if data is not None:
        h["Content-Type"] = "application/json"
    if rq.token:
        h["Authorization"] = "Bearer " + rq.token
    if fault:
        h["X-Lk-Fault"] = fault
    h.update(rq.headers)
    conn = http.client.HTTPConnection("127.0.0.1", d.port, timeout=600,
                                      source_address=(rq.src, 0) if rq.src else None)
    STATS["requests"] += 1
    try:
        conn.request(rq.method, rq.path, body=data, headers=h)
        r = conn.getresponse()
        body = r.read()
        headers = {}
        for k, v in r.getheaders():
            k = k.lower()
            headers[k] = headers[k] + "\n" + v if k in headers else v
        return Resp(r.status, headers, body)
    except (http.client.HTTPException, OSError) as e:
        return Resp(0, {}, ("connection: %s" % e).encode())
    finally:
        conn.close()


class Fail(Exception):
    pass


def ok_req(d, rq, status=None):
    """A fault-free request that must succeed (setup and restoring)."""
    for _ in range(100):
        r = send(d, rq)
        if r.status == 429:
            time.sleep(float(r.headers.get("retry-after", "1")))
            continue
        break
    if (status is not None and r.status != status) or not 200 <= r.status < 300:
        raise Fail("%s %s: %r" % (rq.method, rq.path, r))
    return r


# ---------------------------------------------------------------------------------------
# Comparing answers
# ---------------------------------------------------------------------------------------

TIME_KEYS = {"created_at", "updated_at", "added_at", "last_used_at", "expires_at",
             "started_at", "finished_at", "elapsed_ms"}
ID_KEYS = {"id", "user", "team", "project", "design", "step", "root_step", "current",
           "root", "parent", "created_by", "job", "result_step", "token", "version",
           "lease"}
# Headers whose presence and value are part of the answer.
HEADERS = ("etag", "location", "set-cookie", "content-disposition", "retry-after",
           "www-authenticate", "allow", "content-type")
TOKEN = re.compile(r"lk[stj]_[A-Za-z0-9_-]{43}")
NUMBER = re.compile(r"\d+")


def normalise(v, ids, mask=()):
    """`v` with timestamps (and with `ids`, the ids of new objects) masked."""
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if k in mask:
                out[k] = "<masked>"
            elif k in TIME_KEYS and isinstance(x, (str, int, float)):
                out[k] = "<t>"
            elif ids and k in ID_KEYS and isinstance(x, (str, int)) and not isinstance(x, bool):
                out[k] = "<id>"
            else:
                out[k] = normalise(x, ids, mask)
        return out
    if isinstance(v, list):
        return [normalise(x, ids, mask) for x in v]
    if isinstance(v, str):
        v = TOKEN.sub("<secret>", v)
        if ids and re.fullmatch(r"inject-\d+-\d+@example\.com", v):
            return "<email>"
    return v


def header_view(r, ids):
    out = {}
    for k in HEADERS:
        if k in r.headers:
            v = TOKEN.sub("<secret>", r.headers[k])
            if ids and k in ("etag", "location", "content-disposition"):
                v = NUMBER.sub("#", v)
            out[k] = v
    return out


def metrics_keys(body):
    keys = set()
    for line in body.decode("utf-8", "replace").splitlines():
        if line and not line.startswith("#"):
            keys.add(line.rsplit(" ", 1)[0])
    return keys


def view(r, ids, kind, mask=()):
    """What must equal between an answer and the fault-free one."""
    if kind == "metrics":
        return (r.status, header_view(r, ids), r.body.endswith(b"\n"))
    if r.json is not None:
        body = normalise(r.json, ids, mask)
    else:
        body = r.body
        if ids:
            body = TOKEN.sub("<secret>", body.decode("latin-1")).encode("latin-1")
    return (r.status, header_view(r, ids), body)


def same_answer(r, expected, ids, kind, mask=()):
    if kind == "metrics":
        return (view(r, ids, kind) == expected[0] and
                metrics_keys(r.body) >= expected[1])
    return view(r, ids, kind, mask) == expected


def expectation(r, ids, kind, mask=()):
    if kind == "metrics":
        return (view(r, ids, kind), metrics_keys(r.body))
    return view(r, ids, kind, mask)


def diff_hint(r, expected, ids, kind, mask=()):
    got = view(r, ids, kind, mask)
    want = expected[0] if kind == "metrics" else expected
    if got[0] != want[0]:
        return "status %d, want %d" % (got[0], want[0])
    if got[1] != want[1]:
        return "headers %r, want %r" % (got[1], want[1])
    g = json.dumps(got[2], sort_keys=True, default=str)
    w = json.dumps(want[2], sort_keys=True, default=str)
    n = min(len(g), len(w))
    i = next((k for k in range(n) if g[k] != w[k]), n)
    return "body differs at %d: got ...%s..., want ...%s..." % (i, g[max(0, i - 80):i + 80],
                                                                 w[max(0, i - 80):i + 80])


def good_error(r):
    """A 5xx JSON error the client can act on."""
    if r.status not in (500, 503) or not isinstance(r.json, dict):
        return False
    e = r.json.get("error")
    if not isinstance(e, dict) or not isinstance(e.get("message"), str) or not e["message"]:
        return False
    return (r.status, e.get("code")) in ((500, "internal"), (503, "storage_unavailable"),
                                         (503, "unavailable"))


# ---------------------------------------------------------------------------------------
# The database, read directly
# ---------------------------------------------------------------------------------------

TABLES = ("users", "tokens", "teams", "members", "projects", "designs", "steps",
          "searches", "jobs")


class Db:
    def __init__(self, path):
        self.path = path
        self.con = None

    def connect(self):
        if not self.con:
            self.con = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        return self.con

    def counts(self):
        return self.connect().execute(
            "SELECT " + ", ".join("(SELECT count(*) FROM %s)" % t for t in TABLES)).fetchone()

    def execute(self, sql, args=()):
        con = self.connect()
        for _ in range(50):
            try:
                return con.execute(sql, args).fetchall()
            except sqlite3.OperationalError as e:
                if "locked" not in str(e) and "busy" not in str(e):
                    raise
                time.sleep(0.1)
        raise Fail("database stays locked: " + sql)

    def close(self):
        if self.con:
            self.con.close()
            self.con = None


# ---------------------------------------------------------------------------------------
# The world: users, teams, projects, designs, jobs
# ---------------------------------------------------------------------------------------


class World:
    def __init__(self, d, db):
        self.d = d
        self.db = db
        self.n = 0
        self.ip = 2  # source address 127.0.0.N of sign-ups (100 per address at once)
        self.signups = 0
        self.satyr = json.load(open(SATYR))
        self.tokens = {}
        self.ids = {}
        self.emails = {}
        # Editors take turns at the candidate search (rate limited per user).
        self.editors = ["e%d" % i for i in range(16)]
        for u in ["owner", "m1", "m2", "s1", "tk", "tc"] + self.editors:
            self.emails[u], self.ids[u] = self.sign_up(u)
            self.tokens[u] = self.sign_in(u)
        own = self.tokens["owner"]
        self.team = self.post("/api/v1/teams", {"name": "Team T"}, own)["team"]["id"]
        for u, role in [(e, "editor") for e in self.editors] + [("m2", "viewer")]:
            self.post("/api/v1/teams/%s/members" % self.team,
                      {"email": self.emails[u], "role": role}, own)
        self.team2 = self.post("/api/v1/teams", {"name": "Team 2"}, own)["team"]["id"]
        self.project = self.post("/api/v1/teams/%s/projects" % self.team,
                                 {"name": "Legs"}, own)["project"]["id"]
        self.project2 = self.post("/api/v1/teams/%s/projects" % self.team2,
                                  {"name": "Scratch"}, own)["project"]["id"]
        self.project_r = self.post("/api/v1/teams/%s/projects" % self.team2,
                                   {"name": "renamed"}, own)["project"]["id"]
        self.api_token = self.post("/api/v1/tokens", {"name": "owner ci"}, own)
        self.design = self.new_design(self.project, "satyr")
        self.design_k = self.new_design(self.project, "checkout")
        self.design_c = self.new_design(self.project, "commits")
        self.design_r = self.new_design(self.project, "runner")
        # The commit design: a stored search on its root step, and a valid pick.
        c = self.post("/api/v1/designs/%s/candidates" % self.design_c["id"],
                      {"motor": "thigh-joint", "count": 3, "seed": 1}, own)
        self.pick = [x["index"] for x in c["candidates"] if x["valid"]][0]
        # The linked design: one motor replaced (shape, fabrication export, jobs).
        self.linked = self.new_design(self.project, "linked")
        c = self.post("/api/v1/designs/%s/candidates" % self.linked["id"],
                      {"motor": "thigh-joint", "count": 3, "seed": 1}, own)
        pick = [x["index"] for x in c["candidates"] if x["valid"]][0]
        self.linked = self.post("/api/v1/designs/%s/steps" % self.linked["id"],
                                {"version": self.linked["version"], "candidate": pick},
                                own)["design"]
        self.job = self.optimize()
        self.job_p = self.optimize()
        self.runner = self.runner_job()
        self.runner_r = self.runner_job()
        self.step_assembly = self.get("/api/v1/designs/%s/export?format=json"
                                      % self.design_r["id"], own)

    # Plain requests -------------------------------------------------------------------

    def post(self, path, body, token, status=None):
        return ok_req(self.d, Req("POST", path, body, token), status).json

    def get(self, path, token):
        return ok_req(self.d, Req("GET", path, None, token)).json

    def email(self):
        self.n += 1
        return "inject-%d-%d@example.com" % (os.getpid(), self.n)

    def src(self):
        """A source address for one sign-up: a new one every 90."""
        self.signups += 1
        if self.signups % 90 == 0:
            self.ip += 1
        return "127.0.0.%d" % self.ip

    def sign_up(self, name):
        email = self.email()
        r = ok_req(self.d, Req("POST", "/api/v1/users",
                               {"email": email, "password": PASSWORD, "name": name},
                               src=self.src()), 201)
        return email, r.json["user"]["id"]

    def sign_in(self, who):
        r = ok_req(self.d, Req("POST", "/api/v1/sessions",
                               {"email": self.emails[who], "password": PASSWORD}), 200)
        return r.json["token"]

    def new_design(self, project, name):
        return self.post("/api/v1/projects/%s/designs" % project,
                         {"name": name, "assembly": self.satyr}, self.tokens["owner"])["design"]

    def version(self, design):
        return self.get("/api/v1/designs/%s" % design, self.tokens["owner"])["design"]["version"]

    def optimize(self):
        return self.post("/api/v1/designs/%s/optimize" % self.linked["id"],
                         {"evals": 20, "seed": 1, "not_before": FUTURE},
                         self.tokens["owner"])["job"]["id"]

    def runner_job(self):
        """A job 'running' under a lease of its batch run, its job-run token known."""
        d = self.design_r
        now = int(time.time())
        self.db.execute(
            "INSERT INTO jobs (team_id, user_id, design_id, step_id, state, evals, seed,"
            " lease_owner, lease_token, lease_expires, created_at, updated_at, started_at)"
            " VALUES (?, ?, ?, ?, 'running', 20, 1, 'inject', 1, ?, ?, ?, ?)",
            (int(self.team), int(self.ids["owner"]), int(d["id"]), int(d["step"]),
             now + 86400, now, now, now))
        job = self.db.execute("SELECT max(id) FROM jobs")[0][0]
        return self.arm_runner(job)

    def arm_runner(self, job):
        """(Re)start `job` as running under a lease with a fresh job-run token."""
        secret = "lkj_" + base64.urlsafe_b64encode(os.urandom(32)).decode().rstrip("=")
        now = int(time.time())
        self.db.execute(
            "UPDATE jobs SET state = 'running', lease_owner = 'inject', lease_expires = ?,"
            " runner_hash = ?, result_step = NULL, finished_at = NULL, error = NULL"
            " WHERE id = ?", (now + 86400, hashlib.sha256(secret.encode()).digest(), job))
        lease = self.db.execute("SELECT lease_token FROM jobs WHERE id = ?", (job,))[0][0]
        return {"id": str(job), "token": secret, "lease": lease}

    def job_state(self, job):
        return self.get("/api/v1/jobs/%s" % job, self.tokens["owner"])["job"]["state"]

    def member(self, who):
        t = self.get("/api/v1/teams/%s" % self.team, self.tokens["owner"])["team"]
        return any(m["user"] == self.ids[who] for m in t["members"])


# ---------------------------------------------------------------------------------------
# Samples: one or more valid requests per route
# ---------------------------------------------------------------------------------------


class Sample:
    """
    A sample request of route (`method`, `pattern`). `build(w)` makes the request (fresh
    each time: versions re-read, objects to delete made); `prepare(w)` sets up what it
    needs and `restore(w)` undoes a success, both fault-free; `probe(w)` returns state
    that a failed write must leave as it was. `ids`: compare with the ids of new objects
    masked. `kind`: "json" or "metrics". `mask`: members whose value may differ
    (alternating writes). `nsamples`: instead of --samples. The class attributes are the
    defaults of the keyword options.
    """
    write = ids = rate_limited = False
    prepare = restore = probe = limit = nsamples = None
    kind = "json"
    mask = frozenset()

    def __init__(self, name, method, pattern, build, **options):
        unknown = [k for k in options if not hasattr(Sample, k) or k.startswith("_")]
        if unknown:
            raise TypeError("Sample: unknown options %s" % unknown)
        vars(self).update(options, name=name, method=method, pattern=pattern, build=build)
        self.mask = set(self.mask)


def samples(w):
    own = w.tokens["owner"]
    T, T2, P, P2 = w.team, w.team2, w.project, w.project2
    D, DK, DC, DR, L = (w.design["id"], w.design_k["id"], w.design_c["id"],
                        w.design_r["id"], w.linked["id"])
    editors = w.editors
    turn = [0]

    def editor():
        turn[0] += 1
        return w.tokens[editors[turn[0] % len(editors)]]

    def flip(values):
        """Another of `values` each time: a write that changes something."""
        turn[0] += 1
        return values[turn[0] % len(values)]

    def fresh_session(_):
        w.session = w.sign_in("s1")

    def fresh_token(_):
        w.tk_token = w.post("/api/v1/tokens", {"name": "to delete"},
                            w.tokens["tk"])["api_token"]["id"]

    def no_member(_):
        if w.member("m1"):
            ok_req(w.d, Req("DELETE", "/api/v1/teams/%s/members/%s" % (T, w.ids["m1"]),
                            token=own), 204)

    def is_member(_):
        if not w.member("m1"):
            w.post("/api/v1/teams/%s/members" % T, {"email": w.emails["m1"],
                                                    "role": "editor"}, own)

    def fresh_project(_):
        w.doomed = w.post("/api/v1/teams/%s/projects" % T2, {"name": "doomed"},
                          own)["project"]["id"]

    def back_to(design, step):
        def restore(_):
            v = w.version(design)
            ok_req(w.d, Req("POST", "/api/v1/designs/%s/checkout" % design,
                            {"version": v, "step": step}, own))
        return restore

    def fresh_design(_):
        w.fresh = w.new_design(P2, "fresh")["id"]

    def fresh_job(_):
        w.doomed_job = w.optimize()

    def job_in(state):
        def prepare(_):
            s = w.job_state(w.job_p)
            if s != state:
                verb = "pause" if state == "paused" else "resume"
                ok_req(w.d, Req("POST", "/api/v1/jobs/%s/%s" % (w.job_p, verb), token=own))
        return prepare

    def rearm(_):
        w.runner_r = w.arm_runner(int(w.runner_r["id"]))

    def design_probe(design):
        def probe(_):
            g = w.get("/api/v1/designs/%s" % design, own)["design"]
            return g["version"], g["step"]
        return probe

    team_probe = lambda _: w.get("/api/v1/teams/%s" % T, own)
    runner = lambda: {"Authorization": "Bearer " + w.runner["token"]}
    bvh = open(BVH).read()
    character = json.load(open(CHARACTER))

    S = Sample
    return [
        # Service.
        S("healthz", "GET", "/healthz", lambda _: Req("GET", "/healthz")),
        S("metrics", "GET", "/metrics", lambda _: Req("GET", "/metrics"), kind="metrics"),
        S("openapi", "GET", "/api/openapi.json", lambda _: Req("GET", "/api/openapi.json")),
        S("static file", "GET", None, lambda _: Req("GET", "/index.html")),
        # Accounts.
        S("sign up", "POST", "/api/v1/users",
          lambda _: Req("POST", "/api/v1/users", {"email": w.email(), "password": PASSWORD,
                                                  "name": "signup"}, src=w.src()),
          write=True, ids=True, rate_limited=True),
        S("sign in", "POST", "/api/v1/sessions",
          lambda _: Req("POST", "/api/v1/sessions", {"email": w.emails["s1"],
                                                     "password": PASSWORD}),
          write=True, ids=True, rate_limited=True),
        S("sign out", "DELETE", "/api/v1/sessions/current",
          lambda _: Req("DELETE", "/api/v1/sessions/current", token=w.session),
          write=True, prepare=fresh_session, ids=True),
        S("me", "GET", "/api/v1/me", lambda _: Req("GET", "/api/v1/me", token=own)),
        S("token create", "POST", "/api/v1/tokens",
          lambda _: Req("POST", "/api/v1/tokens", {"name": "ci", "expires_in_days": 30},
                        w.tokens["tk"]), write=True, ids=True),
        S("token list", "GET", "/api/v1/tokens",
          lambda _: Req("GET", "/api/v1/tokens", token=own)),
        S("token delete", "DELETE", "/api/v1/tokens/{token}",
          lambda _: Req("DELETE", "/api/v1/tokens/%s" % w.tk_token, token=w.tokens["tk"]),
          write=True, prepare=fresh_token, ids=True),
        # Teams and members.
        S("team create", "POST", "/api/v1/teams",
          lambda _: Req("POST", "/api/v1/teams", {"name": "new team"}, w.tokens["tc"]),
          write=True, ids=True),
        S("team list", "GET", "/api/v1/teams", lambda _: Req("GET", "/api/v1/teams",
                                                             token=own)),
        S("team get", "GET", "/api/v1/teams/{team}",
          lambda _: Req("GET", "/api/v1/teams/%s" % T, token=own)),
        S("member add", "POST", "/api/v1/teams/{team}/members",
          lambda _: Req("POST", "/api/v1/teams/%s/members" % T,
                        {"email": w.emails["m1"], "role": "editor"}, own),
          write=True, prepare=no_member, probe=team_probe, ids=True),
        S("member update", "PATCH", "/api/v1/teams/{team}/members/{user}",
          lambda _: Req("PATCH", "/api/v1/teams/%s/members/%s" % (T, w.ids["m2"]),
                        {"role": flip(("viewer", "editor"))}, own), write=True,
          probe=team_probe, ids=True, mask=("role",)),
        S("member delete", "DELETE", "/api/v1/teams/{team}/members/{user}",
          lambda _: Req("DELETE", "/api/v1/teams/%s/members/%s" % (T, w.ids["m1"]),
                        token=own), write=True, prepare=is_member, probe=team_probe),
        # Projects.
        S("project create", "POST", "/api/v1/teams/{team}/projects",
          lambda _: Req("POST", "/api/v1/teams/%s/projects" % T2, {"name": "new"}, own),
          write=True, ids=True),
        S("project list", "GET", "/api/v1/teams/{team}/projects",
          lambda _: Req("GET", "/api/v1/teams/%s/projects" % T, token=own)),
        S("project get", "GET", "/api/v1/projects/{project}",
          lambda _: Req("GET", "/api/v1/projects/%s" % P, token=own)),
        S("project rename", "PATCH", "/api/v1/projects/{project}",
          lambda _: Req("PATCH", "/api/v1/projects/%s" % w.project_r,
                        {"name": flip(("renamed", "named again"))}, own),
          write=True, ids=True, mask=("name",)),
        S("project delete", "DELETE", "/api/v1/projects/{project}",
          lambda _: Req("DELETE", "/api/v1/projects/%s" % w.doomed, token=own),
          write=True, prepare=fresh_project),
        # Designs.
        S("design create", "POST", "/api/v1/projects/{project}/designs",
          lambda _: Req("POST", "/api/v1/projects/%s/designs" % P2,
                        {"name": "satyr", "assembly": w.satyr}, own), write=True, ids=True),
        S("design list", "GET", "/api/v1/projects/{project}/designs",
          lambda _: Req("GET", "/api/v1/projects/%s/designs" % P, token=own)),
        S("design get", "GET", "/api/v1/designs/{design}",
          lambda _: Req("GET", "/api/v1/designs/%s" % D, token=own)),
        S("motion (cached)", "GET", "/api/v1/designs/{design}/motion",
          lambda _: Req("GET", "/api/v1/designs/%s/motion" % D, token=own)),
        S("motion (simulated)", "GET", "/api/v1/designs/{design}/motion",
          lambda _: Req("GET", "/api/v1/designs/%s/motion" % w.fresh, token=own),
          prepare=fresh_design, limit=150),
        S("step tree", "GET", "/api/v1/designs/{design}/steps",
          lambda _: Req("GET", "/api/v1/designs/%s/steps" % D, token=own)),
        S("checkout", "POST", "/api/v1/designs/{design}/checkout",
          lambda _: Req("POST", "/api/v1/designs/%s/checkout" % DK,
                        {"version": w.version(DK), "step": w.design_k["step"]}, own),
          write=True, probe=design_probe(DK), ids=True),
        S("export json", "GET", "/api/v1/designs/{design}/export",
          lambda _: Req("GET", "/api/v1/designs/%s/export?format=json" % L, token=own)),
        S("export svg", "GET", "/api/v1/designs/{design}/export",
          lambda _: Req("GET", "/api/v1/designs/%s/export?format=svg&hole=3" % L,
                        token=own)),
        S("export stl", "GET", "/api/v1/designs/{design}/export",
          lambda _: Req("GET", "/api/v1/designs/%s/export?format=stl&thickness=4" % L,
                        token=own)),
        S("candidates (one pair)", "POST", "/api/v1/designs/{design}/candidates",
          lambda _: Req("POST", "/api/v1/designs/%s/candidates" % D,
                        {"motor": "thigh-joint", "a": "foot", "b": "crank", "count": 3,
                         "seed": 1}, editor()),
          write=True, rate_limited=True, limit=200),
        S("candidates (all pairs, 2 threads)", "POST",
          "/api/v1/designs/{design}/candidates",
          lambda _: Req("POST", "/api/v1/designs/%s/candidates" % D,
                        {"motor": "thigh-joint", "count": 3, "seed": 1}, editor()),
          write=True, rate_limited=True, limit=40, nsamples=20),
        S("commit candidate", "POST", "/api/v1/designs/{design}/steps",
          lambda _: Req("POST", "/api/v1/designs/%s/steps" % DC,
                        {"version": w.version(DC), "candidate": w.pick}, own),
          write=True, restore=back_to(DC, w.design_c["step"]), probe=design_probe(DC),
          ids=True, limit=200),
        S("shape", "POST", "/api/v1/designs/{design}/shape",
          lambda _: Req("POST", "/api/v1/designs/%s/shape" % L,
                        {"version": w.version(L), "tension": 1}, own),
          write=True, restore=back_to(L, w.linked["step"]), probe=design_probe(L),
          ids=True, limit=200),
        S("design from bvh", "POST", "/api/v1/projects/{project}/designs/bvh",
          lambda _: Req("POST", "/api/v1/projects/%s/designs/bvh" % P2,
                        {"name": "jacks", "bvh": bvh,
                         "chain": ["LeftShoulder", "LeftElbow", "LeftWrist"],
                         "plane": "frontal", "frames": [57, 88], "samples": 24}, own),
          write=True, ids=True),
        S("character motion", "POST", "/api/v1/characters/motion",
          lambda _: Req("POST", "/api/v1/characters/motion", {"character": character}, own)),
        # Jobs.
        S("job list", "GET", "/api/v1/jobs",
          lambda _: Req("GET", "/api/v1/jobs?design=%s" % L, token=own)),
        S("job get", "GET", "/api/v1/jobs/{job}",
          lambda _: Req("GET", "/api/v1/jobs/%s" % w.job, token=own)),
        S("job events", "GET", "/api/v1/jobs/{job}/events",
          lambda _: Req("GET", "/api/v1/jobs/%s/events" % w.job, token=own)),
        S("optimize", "POST", "/api/v1/designs/{design}/optimize",
          lambda _: Req("POST", "/api/v1/designs/%s/optimize" % L,
                        {"evals": 20, "seed": 1, "not_before": FUTURE}, own),
          write=True, ids=True),
        S("job cancel", "POST", "/api/v1/jobs/{job}/cancel",
          lambda _: Req("POST", "/api/v1/jobs/%s/cancel" % w.doomed_job, token=own),
          write=True, prepare=fresh_job, ids=True),
        S("job pause", "POST", "/api/v1/jobs/{job}/pause",
          lambda _: Req("POST", "/api/v1/jobs/%s/pause" % w.job_p, token=own),
          write=True, prepare=job_in("queued"), ids=True),
        S("job resume", "POST", "/api/v1/jobs/{job}/resume",
          lambda _: Req("POST", "/api/v1/jobs/%s/resume" % w.job_p, token=own),
          write=True, prepare=job_in("paused"), ids=True),
        # Job-run (a batch run's token).
        S("job spec", "GET", "/api/v1/jobs/{job}/spec",
          lambda _: Req("GET", "/api/v1/jobs/%s/spec" % w.runner["id"], headers=runner())),
        S("job progress", "POST", "/api/v1/jobs/{job}/progress",
          lambda _: Req("POST", "/api/v1/jobs/%s/progress" % w.runner["id"],
                        {"lease": w.runner["lease"], "checkpoint": "",
                         "progress": {"generation": flip(range(1, 1 << 30)),
                                      "evaluations": 60, "best": 1.5,
                                      "mean": 2.5, "sigma": 0.1}}, headers=runner()),
          write=True),
        S("job result", "POST", "/api/v1/jobs/{job}/result",
          lambda _: Req("POST", "/api/v1/jobs/%s/result" % w.runner_r["id"],
                        {"lease": w.runner_r["lease"], "assembly": w.step_assembly,
                         "summary": {"evaluations": 20, "seed": 1}},
                        headers={"Authorization": "Bearer " + w.runner_r["token"]}),
          write=True, restore=rearm, ids=True),
    ]


# ---------------------------------------------------------------------------------------
# The sweep
# ---------------------------------------------------------------------------------------


class Totals:
    def __init__(self):
        self.injected = {}  # kind -> requests with at least one injected failure
        self.faults = {}    # kind -> failing calls injected
        self.errors = 0     # answered with a 5xx JSON error
        self.correct = 0    # answered exactly right despite an injected failure
        self.lost = []      # (sample, kind, N): committed, but answered 5xx
        self.rate_waits = 0


def schedule(calls, exhaustive, nsamples, rnd):
    """N = 1..exhaustive, then `nsamples` values spread over the rest by a seeded stride,
    then one past the count (the request with nothing injected)."""
    for n in range(1, min(calls, exhaustive) + 1):
        yield n
    if calls > exhaustive:
        span = calls - exhaustive
        stride = max(1, span // max(1, nsamples))
        n = exhaustive + rnd.randint(1, stride)
        while n <= calls:
            yield n
            n += stride
    n = max(calls, 0) + 1
    while True:  # the count may differ from the first run: go on until Calls < N
        yield n
        n += 1


class Sweep:
    def __init__(self, d, w, db, args, totals):
        self.d, self.w, self.db, self.args, self.t = d, w, db, args, totals

    def attempt(self, s, fault, prepared=False):
        """prepare (unless `prepared`), build, send (retrying 429s of rate-limited
        routes)."""
        if s.prepare and not prepared:
            s.prepare(self.w)
        rq = s.build(self.w)
        for _ in range(200):
            r = send(self.d, rq, fault)
            if r.status == 429 and s.rate_limited:
                self.t.rate_waits += 1
                time.sleep(float(r.headers.get("retry-after", "1")))
                if s.prepare:
                    s.prepare(self.w)
                rq = s.build(self.w)
                continue
            return r
        raise Fail("%s: rate limited for good" % s.name)

    def state(self, s):
        return (self.db.counts() if s.write else None,
                s.probe(self.w) if s.probe else None)

    def baseline(self, s, kind):
        """The fault-free answer, its counted calls and what a success changes."""
        if s.prepare:
            s.prepare(self.w)
        before = self.state(s)
        r = self.attempt(s, "%s 0" % kind, prepared=True)
        if not 200 <= r.status < 300 or r.calls < 0:
            raise Fail("%s: fault-free answer %r" % (s.name, r))
        after = self.state(s)
        if s.restore:
            s.restore(self.w)
        return r, expectation(r, s.ids, s.kind, s.mask), (before, after)

    def run(self, s, kind, mode):
        """Sweep one sample; None when it passed, else the first failure."""
        r0, expected, (b0, a0) = self.baseline(s, kind)
        delta = tuple(y - x for x, y in zip(b0[0], a0[0])) if s.write else None
        rnd = random.Random("%s/%s/%s/%d" % (s.name, kind, mode, self.args.seed))
        exhaustive = self.args.exhaustive if mode == "once" else self.args.exhaustive_from
        if s.limit and not self.args.no_limits:
            exhaustive = min(exhaustive, s.limit)
        suffix = "+" if mode == "from" else ""
        tried = 0
        nsamples = s.nsamples if s.nsamples is not None else self.args.samples
        for n in schedule(r0.calls, exhaustive, nsamples, rnd):
            if s.prepare:
                s.prepare(self.w)
            before = self.state(s) if s.write else None
            r = self.attempt(s, "%s %d%s" % (kind, n, suffix), prepared=True)
            tried += 1
            where = "%s %d%s (of %d)" % (kind, n, suffix, r.calls)
            if not self.d.alive():
                return "the daemon died at %s" % where
            if r.injected:
                self.t.injected[kind] = self.t.injected.get(kind, 0) + 1
                self.t.faults[kind] = self.t.faults.get(kind, 0) + r.injected
            if same_answer(r, expected, s.ids, s.kind, s.mask):
                if r.injected:
                    self.t.correct += 1
                if s.restore:
                    s.restore(self.w)
            elif good_error(r) and r.injected:
                self.t.errors += 1
                if s.write:
                    msg = self.after_error(s, before, delta, where)
                    if msg:
                        return msg
            else:
                if good_error(r):
                    return "%s: %r without an injected failure" % (where, r)
                return "%s: %s: %r" % (where, diff_hint(r, expected, s.ids, s.kind, s.mask), r)
            if 0 <= r.calls < n:
                return None
            if tried > 100000:
                return "no end at %s" % where
        return None

    def after_error(self, s, before, delta, where):
        """A write failed with a 5xx: all or nothing, then it works without a fault."""
        after = self.state(s)
        moved = tuple(y - x for x, y in zip(before[0], after[0]))
        if after != before:
            if moved == delta and any(delta):
                self.t.lost.append("%s %s" % (s.name, where))
                if s.restore:
                    s.restore(self.w)
            elif moved == delta and not any(delta) and before[1] is not None:
                self.t.lost.append("%s %s" % (s.name, where))
                if s.restore:
                    s.restore(self.w)
            else:
                return "%s: a failed write changed the database by %s (a success: %s)" % (
                    where, dict(zip(TABLES, moved)), dict(zip(TABLES, delta)))
        r = self.attempt(s, None)
        if not 200 <= r.status < 300:
            return "%s: the same request without a fault then answered %r" % (where, r)
        if s.restore:
            s.restore(self.w)
        return None


# ---------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------


def routes_of(d):
    r = send(d, Req("GET", "/api/openapi.json"))
    out = set()
    for path, item in r.json["paths"].items():
        for method in item:
            out.add((method.upper(), path))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", action="append", default=[])
    ap.add_argument("--kinds", default="alloc,io,full")
    ap.add_argument("--modes", default="once,from")
    ap.add_argument("--exhaustive", type=int, default=400)
    ap.add_argument("--exhaustive-from", type=int, default=60)
    ap.add_argument("--samples", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", action="store_true")
    ap.add_argument("--no-limits", action="store_true",
                    help="sweep heavy samples as far as the others (--exhaustive)")
    ap.add_argument("--count", action="store_true",
                    help="only print the counted calls of each sample and kind")
    args = ap.parse_args()
    if not os.access(DAEMON, os.X_OK):
        print("inject: %s is missing (make build-inject/linkaged-inject)" % DAEMON)
        print("inject: 0 passed, 1 failed, 0 skipped")
        return 1
    t0 = time.time()
    tmp = tempfile.mkdtemp(prefix="lk-inject-")
    report = Report("inject")
    ok, bad = report.ok, report.bad

    # LeakSanitizer works here: a deliberate leak is reported at exit.
    os.makedirs(os.path.join(tmp, "leak"))
    d = Daemon(os.path.join(tmp, "leak"))
    d.start()
    send(d, Req("GET", "/healthz"), "leak 1")
    rc = d.stop()
    if rc != 0 and "ERROR: LeakSanitizer: detected memory leaks" in d.stderr():
        ok("LeakSanitizer reports a deliberate leak (exit %d)" % rc)
    else:
        bad("leak check", "a deliberate leak went unreported (exit %d): %s"
            % (rc, d.stderr()[-2000:]))
    d = Daemon(tmp)
    d.start()
    db = Db(d.db)

    try:
        w = World(d, db)
        fresh = samples(w)
        w.session = w.fresh = w.doomed = w.doomed_job = w.tk_token = None
        routes = routes_of(d)
        have = {(s.method, s.pattern) for s in fresh if s.pattern}
        missing = sorted(routes - have)
        unknown = sorted(have - routes)
        if missing or unknown:
            bad("route coverage", "no sample for %s; samples of unknown routes %s"
                % (missing, unknown))
        else:
            ok("route coverage: %d routes, %d samples" % (len(routes), len(fresh)))
        totals = Totals()
        sweep = Sweep(d, w, db, args, totals)
        kinds = args.kinds.split(",")
        modes = args.modes.split(",")
        for s in fresh:
            if args.only and not any(o in s.name for o in args.only):
                continue
            for mode in modes:
                for kind in kinds:
                    if mode == "from" and kind == "full":
                        continue
                    name = "%s %s %s %s (%s)" % (s.method, s.pattern or "/index.html", kind,
                                                 mode, s.name)
                    if args.count:
                        t = time.time()
                        r0 = sweep.baseline(s, kind)[0]
                        print("%-24s %-6s %7d calls %6.3f s" % (s.name, kind, r0.calls,
                                                               time.time() - t), flush=True)
                        continue
                    t = time.time()
                    try:
                        why = sweep.run(s, kind, mode)
                    except Fail as e:
                        why = str(e)
                    if why:
                        bad(name, why)
                    else:
                        ok("%s %.1fs" % (name, time.time() - t))
                    if not d.alive():
                        raise Fail("the daemon died")
        print("inject: %d routes, %d samples, %d requests; injected into %s requests "
              "(%s failing calls); %d answered 5xx, %d answered exactly right; "
              "%d rate-limit waits; %.0f s"
              % (len(routes), len(fresh), STATS["requests"],
                 ", ".join("%s %d" % kv for kv in sorted(totals.injected.items())),
                 ", ".join("%s %d" % kv for kv in sorted(totals.faults.items())),
                 totals.errors, totals.correct, totals.rate_waits, time.time() - t0))
        if totals.lost:
            print("inject: %d writes committed but answered 5xx (all or nothing held): %s"
                  % (len(totals.lost), "; ".join(totals.lost[:20])))
    except Fail as e:
        bad("sweep", str(e))
    finally:
        db.close()
        if d.alive():
            rc = d.stop()
            log = d.stderr()
            reports = [l for l in log.splitlines() if SANITIZER.search(l)]
            if rc == 0 and not reports:
                ok("clean exit, no sanitizer report")
            else:
                bad("exit", "status %d; %s" % (rc, "\n".join(reports[:10]) or log[-2000:]))
        else:
            bad("exit", "the daemon died: %s" % d.stderr()[-4000:])
    return report.finish(tmp, args.keep)


if __name__ == "__main__":
    sys.exit(main())
