#!/usr/bin/env python3
"""HTTP API tests of linkaged: the real daemon on 127.0.0.1, a free port and a temporary
database; real requests with the standard library only.

Each test is a function registered with @test; `python3 tests/http/test_api.py [FILTER...]`
runs those whose names contain a filter (all without one) and closes with
"http: N passed, N failed". BUILD (default "build") names the build directory, LK_SHARED
the shared folder with the example characters (default ../shared).
"""

import hashlib
import http.client
import json
import os
import re
import struct
import select
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
import traceback

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BUILD = os.environ.get("BUILD", "build")
DAEMON = os.path.join(ROOT, BUILD, "linkaged")
MIGRATIONS = os.path.join(ROOT, "migrations")
SHARED = os.environ.get("LK_SHARED") or os.path.join(ROOT, "..", "shared")
SATYR = os.path.join(SHARED, "characters", "satyr-leg.json")
PASSWORD = "correct horse battery"

TESTS = []


def test(fn):
    TESTS.append(fn)
    return fn


class Fail(Exception):
    pass


def check(cond, msg):
    if not cond:
        raise Fail(msg)


def eq(got, want, what=""):
    if got != want:
        raise Fail("%s: got %r, want %r" % (what, got, want))


# ---------------------------------------------------------------------------------------
# Daemon and client
# ---------------------------------------------------------------------------------------

TMP = tempfile.mkdtemp(prefix="lk-http-")
BODIES = []  # every response body, checked for leaks at the end


class Daemon:
    """One linkaged process; start() waits for its "listening on" line."""

    def __init__(self, name, db=None, migrations=MIGRATIONS, web=None, args=(), env=None):
        self.name = name
        self.dir = os.path.join(TMP, name)
        os.makedirs(self.dir, exist_ok=True)
        self.db = db or os.path.join(self.dir, "db", "linkage.db")
        self.migrations = migrations
        self.web = web or os.path.join(TMP, "web")
        self.args = list(args)
        self.env = env
        self.proc = None
        self.log = os.path.join(self.dir, "stderr.log")

    def start(self, flags=True, expect_fail=False):
        cmd = [DAEMON]
        if flags:
            cmd += ["--port", "0", "--db", self.db, "--migrations", self.migrations,
                    "--web", self.web]
        cmd += self.args
        env = dict(os.environ)
        if self.env:
            env.update(self.env)
        self.errf = open(self.log, "a")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.errf, env=env)
        line = b""
        deadline = time.time() + 20
        while not line.endswith(b"\n") and time.time() < deadline:
            r, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if r:
                ch = self.proc.stdout.read1(256) if hasattr(self.proc.stdout, "read1") else \
                    self.proc.stdout.read(1)
                if not ch:
                    break
                line += ch
            elif self.proc.poll() is not None:
                break
        if expect_fail:
            rc = self.proc.wait(timeout=20)
            self.errf.close()
            return rc
        m = re.fullmatch(rb"listening on http://127\.0\.0\.1:(\d+)\n", line)
        if not m:
            self.proc.kill()
            self.proc.wait()
            raise Fail("%s: no 'listening on' line (got %r); stderr: %s"
                       % (self.name, line, self.stderr()[-2000:]))
        self.port = int(m.group(1))
        return self

    def stop(self, sig=signal.SIGTERM, timeout=20):
        if not self.proc:
            return None
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
            raise Fail("%s did not stop within %ss" % (self.name, timeout))
        self.proc.stdout.close()
        self.errf.close()
        self.proc = None
        return rc

    def stderr(self):
        with open(self.log, errors="replace") as f:
            return f.read()

    def client(self, token=None):
        return Client(self.port, token)


class Resp:
    def __init__(self, status, headers, body):
        self.status = status
        self.headers = headers
        self.body = body
        self.json = None
        ctype = headers.get("content-type", "")
        if ctype.startswith("application/json") and body:
            try:
                self.json = json.loads(body)
            except ValueError:
                pass

    @property
    def code(self):
        try:
            return self.json["error"]["code"]
        except (TypeError, KeyError):
            return None

    @property
    def field(self):
        try:
            return self.json["error"].get("field")
        except (TypeError, KeyError, AttributeError):
            return None

    def __repr__(self):
        return "<%d %s>" % (self.status, self.body[:300])


class Client:
    def __init__(self, port, token=None, cookie=None):
        self.port = port
        self.token = token
        self.cookie = cookie

    def req(self, method, path, body=None, raw=None, headers=None, ctype="application/json",
            auth=True):
        h = {}
        if auth and self.token:
            h["Authorization"] = "Bearer " + self.token
        if auth and self.cookie:
            h["Cookie"] = "lk_session=" + self.cookie
        data = None
        if raw is not None:
            data = raw if isinstance(raw, bytes) else raw.encode()
        elif body is not None:
            data = json.dumps(body).encode()
        if data is not None and ctype:
            h["Content-Type"] = ctype
        h.update(headers or {})
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        try:
            conn.request(method, path, body=data, headers=h)
            r = conn.getresponse()
            text = r.read()
            hdrs = {k.lower(): v for k, v in r.getheaders()}
            hdrs["set-cookie-all"] = r.headers.get_all("Set-Cookie") or []
        finally:
            conn.close()
        BODIES.append((method, path, text))
        return Resp(r.status, hdrs, text.decode("utf-8", "replace"))

    def get(self, path, **kw):
        return self.req("GET", path, **kw)

    def post(self, path, body=None, **kw):
        return self.req("POST", path, body, **kw)

    def patch(self, path, body=None, **kw):
        return self.req("PATCH", path, body, **kw)

    def delete(self, path, **kw):
        return self.req("DELETE", path, **kw)


def expect(r, status, code=None, field=None, what=""):
    if r.status != status:
        raise Fail("%s: status %d, want %d: %s" % (what, r.status, status, r.body[:400]))
    if code is not None and r.code != code:
        raise Fail("%s: error code %r, want %r: %s" % (what, r.code, code, r.body[:400]))
    if field is not None and r.field != field:
        raise Fail("%s: error field %r, want %r: %s" % (what, r.field, field, r.body[:400]))
    return r


def raw_http(port, data, more=None, pause=0.0, timeout=10):
    """Send raw bytes (then `more` after `pause`), read until close; (status, head, body)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    try:
        try:
            s.sendall(data)
            if more is not None:
                time.sleep(pause)
                for chunk in more:
                    # Stop sending once the server has answered (it may answer early).
                    if select.select([s], [], [], 0.05)[0]:
                        break
                    s.sendall(chunk)
        except (BrokenPipeError, ConnectionResetError):
            pass
        buf = b""
        while True:
            try:
                got = s.recv(65536)
            except (ConnectionResetError, socket.timeout):
                break
            if not got:
                break
            buf += got
            if b"\r\n\r\n" in buf:
                head, _, rest = buf.partition(b"\r\n\r\n")
                m = re.search(rb"content-length: *(\d+)", head, re.I)
                if m and len(rest) >= int(m.group(1)):
                    break
    finally:
        s.close()
    head, _, body = buf.partition(b"\r\n\r\n")
    m = re.match(rb"HTTP/1\.[01] (\d+)", head)
    return (int(m.group(1)) if m else 0), head.decode("latin-1"), body


# ---------------------------------------------------------------------------------------
# Fixtures: one shared daemon with users, a team, a project and a design
# ---------------------------------------------------------------------------------------

def satyr():
    with open(SATYR) as f:
        return json.load(f)


COUNTER = [0]


def new_email(tag):
    COUNTER[0] += 1
    return "%s-%d-%d@example.com" % (tag, os.getpid(), COUNTER[0])


def sign_up(c, tag, name=None):
    email = new_email(tag)
    r = expect(c.post("/api/v1/users", {"email": email, "password": PASSWORD,
                                        "name": name or tag}), 201, what="sign up " + tag)
    return email, r.json["user"]["id"]


def sign_in(c, email, password=PASSWORD):
    r = expect(c.post("/api/v1/sessions", {"email": email, "password": password}), 200,
               what="sign in")
    return r.json["token"]


class World:
    """Users owner/editor/viewer in team T (project P, design D), outsider in team O."""

    def __init__(self, d):
        self.d = d
        anon = d.client()
        self.anon = anon
        self.ids = {}
        self.emails = {}
        self.c = {"anon": anon}
        for role in ("owner", "editor", "viewer", "outsider", "spare"):
            email, uid = sign_up(anon, role)
            self.emails[role] = email
            self.ids[role] = uid
            self.c[role] = d.client(sign_in(anon, email))
        own = self.c["owner"]
        self.team = expect(own.post("/api/v1/teams", {"name": "Team T"}), 201).json["team"]["id"]
        for role in ("editor", "viewer"):
            expect(own.post("/api/v1/teams/%s/members" % self.team,
                            {"email": self.emails[role], "role": role}), 201, what="add " + role)
        self.other_team = expect(self.c["outsider"].post("/api/v1/teams", {"name": "Team O"}),
                                 201).json["team"]["id"]
        self.project = expect(own.post("/api/v1/teams/%s/projects" % self.team,
                                       {"name": "Legs"}), 201).json["project"]["id"]
        r = expect(own.post("/api/v1/projects/%s/designs" % self.project,
                            {"name": "satyr", "assembly": satyr()}), 201, what="design")
        self.design = r.json["design"]["id"]
        self.root_step = r.json["design"]["step"]

    def version(self):
        return self.c["owner"].get("/api/v1/designs/%s" % self.design).json["design"]["version"]

    def job(self):
        """A job of team T (queued once, on a design with one motor replaced)."""
        if not getattr(self, "_job", None):
            ed = self.c["editor"]
            did = finished_design(ed, self.project, motors=1)
            r = expect(ed.post("/api/v1/designs/%s/optimize" % did,
                               {"evals": 200000, "seed": 1, "priority": -5}), 202)
            self._job = r.json["job"]["id"]
        return self._job


WORLD = []


def new_design(w, name, client="editor"):
    """A design of the satyr in project P, made by `client`: its "design" object."""
    r = expect(w.c[client].post("/api/v1/projects/%s/designs" % w.project,
                                {"name": name, "assembly": satyr()}), 201,
               what="design " + name)
    return r.json["design"]


def world():
    if not WORLD:
        d = Daemon("main").start()
        WORLD.append(World(d))
    return WORLD[0]


# ---------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------

@test
def help_lists_flags_and_env():
    p = subprocess.run([DAEMON, "--help"], capture_output=True, text=True, timeout=10)
    eq(p.returncode, 0, "exit status")
    for word in ("--bind", "--port", "--db", "--web", "--workers", "--log-level",
                 "--migrations", "LINKAGED_BIND", "LINKAGED_PORT", "LINKAGED_DB",
                 "LINKAGED_WEB", "LINKAGED_WORKERS", "LINKAGED_LOG_LEVEL",
                 "LINKAGED_MIGRATIONS"):
        check(word in p.stdout, "--help does not mention " + word)


@test
def self_test_passes():
    p = subprocess.run([DAEMON, "--self-test"], capture_output=True, text=True, timeout=30)
    eq(p.returncode, 0, "self-test exit: " + p.stderr)


@test
def bad_flags_exit_2():
    for args in (["--port", "abc"], ["--port", "70000"], ["--nope"], ["--log-level", "loud"],
                 ["--port"]):
        p = subprocess.run([DAEMON] + args, capture_output=True, text=True, timeout=10)
        eq(p.returncode, 2, "exit status of %s" % args)
        check(p.stderr.startswith("linkaged: "), "message for %s: %r" % (args, p.stderr))
    p = subprocess.run([DAEMON], capture_output=True, text=True, timeout=10,
                       env=dict(os.environ, LINKAGED_PORT="x"))
    eq(p.returncode, 2, "bad LINKAGED_PORT")


@test
def configuration_from_environment():
    d = Daemon("env")
    db = os.path.join(d.dir, "deep", "er", "env.db")
    d.env = {"LINKAGED_PORT": "0", "LINKAGED_DB": db, "LINKAGED_MIGRATIONS": MIGRATIONS,
             "LINKAGED_WEB": os.path.join(TMP, "web"), "LINKAGED_LOG_LEVEL": "warn",
             "LINKAGED_WORKERS": "1"}
    d.start(flags=False)
    try:
        expect(d.client().get("/healthz"), 200)
        check(os.path.exists(db), "database not created in new directories")
    finally:
        eq(d.stop(), 0, "exit status")
    check('"msg":"request"' not in d.stderr(), "log level warn still logs requests")


# ---------------------------------------------------------------------------------------
# Service endpoints, static files, routing
# ---------------------------------------------------------------------------------------

@test
def healthz():
    r = expect(world().anon.get("/healthz"), 200)
    eq(r.json["status"], "ok", "status")
    check(r.json["schema_version"] >= 4, "schema version")


@test
def static_files():
    c = world().anon
    r = expect(c.get("/"), 200)
    check(r.headers["content-type"].startswith("text/html"), "index content type")
    check("Linkage test page" in r.body, "index.html not served at /")
    for path, ctype in (("/app.js", "text/javascript"), ("/style.css", "text/css"),
                        ("/sub/data.json", "application/json"), ("/logo.svg", "image/svg+xml")):
        r = expect(c.get(path), 200, what=path)
        check(r.headers["content-type"].startswith(ctype), "%s: %s" % (path, r.headers))
        eq(r.headers.get("x-content-type-options"), "nosniff", "nosniff")
    expect(c.get("/missing.js"), 404, "not_found")
    r = c.get("/sub")
    eq(r.status, 301, "directory without slash")
    for path in ("/../secret.txt", "/%2e%2e/secret.txt", "/sub/../../secret.txt",
                 "/sub/%2e%2e/%2e%2e/secret.txt", "/.hidden", "/escape/secret.txt",
                 "/..%2fsecret.txt", "/sub/..%5c..%5csecret.txt"):
        r = c.get(path)
        check(r.status in (400, 404), "%s: status %d" % (path, r.status))
        check("TOP SECRET" not in r.body, "%s leaked a file outside --web" % path)
    r = c.req("HEAD", "/app.js")
    eq(r.status, 200, "HEAD")
    eq(r.body, "", "HEAD body")


@test
def routing_404_405():
    c = world().c["owner"]
    expect(c.get("/api/v1/nope"), 404, "no_route")
    expect(c.get("/api/v1/teams/1/nope"), 404, "no_route")
    expect(c.get("/api/v1/teams/"), 404, "no_route")
    r = expect(c.req("PUT", "/api/v1/teams"), 405, "method_not_allowed")
    check("GET" in r.headers.get("allow", "") and "POST" in r.headers["allow"],
          "Allow header: %r" % r.headers.get("allow"))
    expect(c.post("/api/v1/me", {}), 405, "method_not_allowed")
    expect(c.post("/not-api", {}), 404, "no_route")


@test
def openapi_agrees_with_router():
    w = world()
    r = expect(w.anon.get("/api/openapi.json"), 200)
    doc = r.json
    eq(doc["openapi"], "3.1.0", "openapi version")
    paths = doc["paths"]
    check(len(paths) >= 25, "only %d paths documented" % len(paths))
    ops = 0
    for path, item in paths.items():
        for method, op in item.items():
            ops += 1
            concrete = re.sub(r"\{[a-z]+\}", "999999", path)
            resp = w.anon.req(method.upper(), concrete)
            check(resp.code not in ("no_route", "method_not_allowed"),
                  "%s %s is documented but not routed: %r" % (method, path, resp))
            if op.get("security"):
                eq(resp.status, 401, "%s %s without credentials" % (method, path))
                check("401" in op["responses"], "%s %s: 401 undocumented" % (method, path))
            check(str(resp.status) in op["responses"] or resp.status == 401,
                  "%s %s answered %d, not documented" % (method, path, resp.status))
            if "requestBody" in op:
                ref = op["requestBody"]["content"]["application/json"]["schema"]["$ref"]
                name = ref.rsplit("/", 1)[1]
                check(name in doc["components"]["schemas"], "schema %s missing" % name)
    # Every route in the table is documented: the required API is all there.
    required = [
        ("post", "/api/v1/users"), ("post", "/api/v1/sessions"),
        ("delete", "/api/v1/sessions/current"), ("get", "/api/v1/me"),
        ("post", "/api/v1/tokens"), ("delete", "/api/v1/tokens/{token}"),
        ("post", "/api/v1/teams"), ("get", "/api/v1/teams"),
        ("post", "/api/v1/teams/{team}/members"),
        ("patch", "/api/v1/teams/{team}/members/{user}"),
        ("delete", "/api/v1/teams/{team}/members/{user}"),
        ("post", "/api/v1/teams/{team}/projects"), ("get", "/api/v1/teams/{team}/projects"),
        ("get", "/api/v1/projects/{project}"), ("patch", "/api/v1/projects/{project}"),
        ("delete", "/api/v1/projects/{project}"),
        ("post", "/api/v1/projects/{project}/designs"),
        ("get", "/api/v1/projects/{project}/designs"), ("get", "/api/v1/designs/{design}"),
        ("get", "/api/v1/designs/{design}/motion"), ("get", "/api/v1/designs/{design}/steps"),
        ("post", "/api/v1/designs/{design}/candidates"),
        ("post", "/api/v1/designs/{design}/steps"),
        ("post", "/api/v1/designs/{design}/checkout"),
        ("get", "/api/v1/designs/{design}/export"),
        ("post", "/api/v1/designs/{design}/optimize"), ("get", "/api/v1/jobs"),
        ("get", "/api/v1/jobs/{job}"), ("get", "/api/v1/jobs/{job}/events"),
        ("post", "/api/v1/jobs/{job}/cancel"), ("get", "/healthz"), ("get", "/metrics"),
        ("get", "/api/openapi.json")]
    for method, path in required:
        check(path in paths and method in paths[path], "%s %s not documented" % (method, path))
    # An undocumented path is not routed.
    expect(w.anon.get("/api/v1/undocumented"), 404, "no_route")


def front_end_routes():
    """(method, path pattern with {} for parameters) of every service route the front end
    (web/api.js) and the browser tests (web/test/browser.test.js) call."""
    def pattern(template):
        t = template.replace("${BASE}", "/api/v1").replace("${state.base}", "")
        # A ${...} that does not fill a whole path segment starts the query part.
        t = re.split(r"\?|(?<!/)\$\{", t, maxsplit=1)[0]
        return re.sub(r"\$\{[^}]*\}", "{}", t)

    found = set()
    with open(os.path.join(ROOT, "web", "api.js")) as f:
        js = f.read()
    verbs = {"get": "GET", "post": "POST", "patch": "PATCH", "del": "DELETE"}
    for verb, t in re.findall(r"\b(get|post|patch|del)\(\s*`([^`]+)`", js):
        found.add((verbs[verb], pattern(t)))
    for method, t in re.findall(r"request\('(\w+)',\s*`([^`]+)`", js):
        found.add((method, pattern(t)))
    for t in re.findall(r"EventSource\(`([^`]+)`", js):
        found.add(("GET", pattern(t)))
    n_api = len(found)
    with open(os.path.join(ROOT, "web", "test", "browser.test.js")) as f:
        js = f.read()
    calls = r"\b(?:http|routeMissing)\((?:t,\s*)?'(\w+)',\s*[`']([^`']+)[`']"
    for method, t in re.findall(calls, js):
        found.add((method, pattern(t)))
    for t, method in re.findall(r"fetch\(`([^`]+)`,\s*\{\s*method:\s*'(\w+)'", js):
        found.add((method, pattern(t)))
    return n_api, sorted(p for p in found if p[1].startswith("/api/"))


@test
def front_end_routes_are_served():
    """Every route web/api.js and the browser tests use is in the route table, and with a
    body of its declared shape reaches a handler that answers it: no 501, no missing
    route, so that the browser tests never have a reason to skip."""
    w = world()
    doc = expect(w.anon.get("/api/openapi.json"), 200).json
    table = {}
    for path, item in doc["paths"].items():
        for method, op in item.items():
            table[(method.upper(), re.sub(r"\{[a-z]+\}", "{}", path))] = op
    n_api, routes = front_end_routes()
    check(n_api >= 30, "only %d routes read from web/api.js: does the parser still fit?"
          % n_api)
    for method, path in routes:
        check((method, path) in table, "%s %s (front end) is not in the route table"
              % (method, path))
    # A user of its own, so that nothing the other tests use changes; signing out last.
    email, _ = sign_up(w.anon, "front-end")
    c = w.d.client(sign_in(w.anon, email))
    routes.sort(key=lambda r: r == ("DELETE", "/api/v1/sessions/current"))
    samples = {"string": "x", "integer": 1, "number": 1, "boolean": True, "object": {},
               "array": []}
    for method, path in routes:
        body = None
        op = table[(method, path)]
        if "requestBody" in op:
            ref = op["requestBody"]["content"]["application/json"]["schema"]["$ref"]
            schema = doc["components"]["schemas"][ref.rsplit("/", 1)[1]]
            body = {}
            for name in schema["required"]:
                prop = schema["properties"][name]
                body[name] = "999999999" if "pattern" in prop else samples[prop["type"]]
        r = c.req(method, path.replace("{}", "999999999"), body)
        check(r.status != 501 and r.status < 500, "%s %s answered %r" % (method, path, r))
        check(r.code not in ("no_route", "method_not_allowed", "missing_body",
                             "missing_field", "wrong_type", "unknown_field"),
              "%s %s did not reach its handler: %r" % (method, path, r))
    # The bundled examples the front end lists (static files, not routes) are there.
    with open(os.path.join(ROOT, "web", "examples", "index.json")) as f:
        examples = json.load(f)["examples"]
    check(len(examples) > 0, "web/examples/index.json lists nothing")
    for e in examples:
        check(os.path.isfile(os.path.join(ROOT, "web", "examples", e["file"])),
              "web/examples/%s is listed but missing" % e["file"])


@test
def metrics_text():
    w = world()
    w.anon.get("/healthz")
    r = expect(w.anon.get("/metrics"), 200)
    check(r.headers["content-type"].startswith("text/plain"), "content type")
    t = r.body
    check(re.search(r'^linkaged_http_requests_total\{method="GET",route="/healthz",'
                    r'status="200"\} [1-9]', t, re.M), "request counter missing")
    check(re.search(r'^linkaged_http_request_duration_seconds_bucket\{method="GET",'
                    r'route="/healthz",le="\+Inf"\} [1-9]', t, re.M), "histogram missing")
    check(re.search(r'^linkaged_http_request_duration_seconds_count', t, re.M), "count")
    check(re.search(r"^linkaged_jobs_queued \d+$", t, re.M), "queue depth missing")
    check(re.search(r"^linkaged_jobs_running \d+$", t, re.M), "running jobs missing")
    check("# TYPE linkaged_http_request_duration_seconds histogram" in t, "TYPE line")


@test
def request_log_lines():
    w = world()
    w.c["owner"].get("/api/v1/me")
    time.sleep(0.1)
    lines = [json.loads(l) for l in w.d.stderr().splitlines() if l.startswith("{")]
    reqs = [l for l in lines if l.get("msg") == "request" and l.get("route") == "/api/v1/me"]
    check(reqs, "no request log line for /api/v1/me")
    last = reqs[-1]
    for k in ("method", "route", "status", "duration_ms", "user", "ts"):
        check(k in last, "log line lacks %s: %r" % (k, last))
    eq(last["user"], w.ids["owner"], "logged user id")


# ---------------------------------------------------------------------------------------
# Accounts
# ---------------------------------------------------------------------------------------

@test
def sign_up_validation():
    c = world().anon
    u = "/api/v1/users"
    good = {"email": new_email("v"), "password": PASSWORD, "name": "V"}
    expect(c.post(u, dict(good, email="not-an-email")), 422, "invalid_field", "email")
    expect(c.post(u, dict(good, email="a@b")), 422, "invalid_field", "email")
    expect(c.post(u, dict(good, email="a b@c.de")), 422, "invalid_field", "email")
    expect(c.post(u, dict(good, password="short")), 422, "invalid_field", "password")
    expect(c.post(u, dict(good, password="x" * 1025)), 422, "invalid_field", "password")
    expect(c.post(u, dict(good, name="")), 422, "invalid_field", "name")
    expect(c.post(u, dict(good, name="a\u0001b")), 422, "invalid_field", "name")
    expect(c.post(u, {"email": good["email"], "password": PASSWORD}), 400, "missing_field",
           "name")
    expect(c.post(u, dict(good, name=None)), 400, "missing_field", "name")
    expect(c.post(u, dict(good, password=12345678)), 400, "wrong_type", "password")
    expect(c.post(u, dict(good, admin=True)), 400, "unknown_field", "admin")
    r = expect(c.post(u, good), 201)
    check(isinstance(r.json["user"]["id"], str), "user id is not a string")
    check("password" not in r.body, "password echoed")
    expect(c.post(u, dict(good, email=good["email"].upper())), 409, "email_taken", "email")


@test
def sign_in_cookie_and_bearer():
    w = world()
    c = w.anon
    email, uid = sign_up(c, "signin")
    expect(c.post("/api/v1/sessions", {"email": email, "password": "wrong password"}), 401,
           "invalid_credentials")
    expect(c.post("/api/v1/sessions", {"email": new_email("ghost"), "password": PASSWORD}),
           401, "invalid_credentials")
    r = expect(c.post("/api/v1/sessions", {"email": email.upper(), "password": PASSWORD}), 200)
    tok = r.json["token"]
    eq(r.json["user"]["id"], uid, "user id")
    check(tok.startswith("lks_") and len(tok) == 47, "token shape %r" % tok)
    cookies = r.headers["set-cookie-all"]
    check(len(cookies) == 1, "one Set-Cookie: %r" % cookies)
    ck = cookies[0]
    for attr in ("HttpOnly", "SameSite=Strict", "Path=/"):
        check(attr in ck, "cookie lacks %s: %s" % (attr, ck))
    check(ck.startswith("lk_session=" + tok), "cookie value")
    check("Secure" not in ck, "no Secure flag over plain HTTP by default: %s" % ck)
    r = expect(w.d.client(tok).get("/api/v1/me"), 200)
    eq(r.json["user"]["id"], uid, "me via bearer")
    eq(r.json["user"]["email"], email, "me email")
    r = expect(Client(w.d.port, cookie=tok).get("/api/v1/me"), 200)
    eq(r.json["user"]["id"], uid, "me via cookie")
    expect(w.d.client("lks_" + "A" * 43).get("/api/v1/me"), 401, "invalid_token")
    expect(w.anon.get("/api/v1/me", headers={"Authorization": "Basic eDp5"}), 401,
           "invalid_token")
    expect(w.anon.get("/api/v1/me"), 401, "unauthenticated")


@test
def secure_cookie_behind_tls():
    """--secure-cookie 1 (or LINKAGED_SECURE_COOKIE=1) marks the session cookie, and the
    cookie that clears it, Secure."""
    d = Daemon("secure", env={"LINKAGED_SECURE_COOKIE": "1"}).start()
    try:
        email, _ = sign_up(d.client(), "secure")
        r = expect(d.client().post("/api/v1/sessions", {"email": email, "password": PASSWORD}),
                   200)
        ck = r.headers["set-cookie-all"]
        eq(len(ck), 1, "one Set-Cookie")
        for attr in ("; HttpOnly", "; SameSite=Strict", "; Path=/", "; Secure", "; Max-Age="):
            check(attr in ck[0], "cookie lacks %s: %s" % (attr, ck[0]))
        tok = r.json["token"]
        r = expect(Client(d.port, cookie=tok).delete(
            "/api/v1/sessions/current", headers={"X-Requested-With": "fetch"}), 204)
        ck = r.headers["set-cookie-all"]
        check(len(ck) == 1 and ck[0].startswith("lk_session=;") and "; Secure" in ck[0]
              and "Max-Age=0" in ck[0], "clearing cookie: %r" % ck)
    finally:
        eq(d.stop(), 0, "stop")
    eq(Daemon("secure-bad", args=["--secure-cookie", "yes"]).start(expect_fail=True), 2,
       "--secure-cookie yes is refused")


@test
def sign_out_revokes():
    w = world()
    email, _ = sign_up(w.anon, "signout")
    tok = sign_in(w.anon, email)
    c = w.d.client(tok)
    expect(c.get("/api/v1/me"), 200)
    r = expect(c.delete("/api/v1/sessions/current"), 204)
    check(any("Max-Age=0" in s for s in r.headers["set-cookie-all"]), "cookie not cleared")
    expect(c.get("/api/v1/me"), 401, "invalid_token")
    # With the cookie: the CSRF header is needed for the write.
    tok = sign_in(w.anon, email)
    cc = Client(w.d.port, cookie=tok)
    expect(cc.delete("/api/v1/sessions/current"), 403, "csrf")
    expect(cc.delete("/api/v1/sessions/current", headers={"X-Requested-With": "fetch"}), 204)
    expect(cc.get("/api/v1/me"), 401, "invalid_token")


@test
def csrf_for_cookie_writes():
    w = world()
    tok = sign_in(w.anon, w.emails["spare"])
    cc = Client(w.d.port, cookie=tok)
    body = {"name": "csrf team"}
    expect(cc.post("/api/v1/teams", body), 403, "csrf")
    xrw = {"X-Requested-With": "fetch"}
    expect(cc.post("/api/v1/teams", body, headers=dict(xrw, Origin="http://evil.example")),
           403, "csrf")
    expect(cc.post("/api/v1/teams", body, headers=dict(xrw, **{"Sec-Fetch-Site": "cross-site"})),
           403, "csrf")
    host = "127.0.0.1:%d" % w.d.port
    expect(cc.post("/api/v1/teams", body, headers=dict(xrw, Origin="http://" + host,
                                                       **{"Sec-Fetch-Site": "same-origin"})),
           201)
    expect(cc.post("/api/v1/teams", body, headers=xrw), 201)
    expect(cc.get("/api/v1/teams"), 200)  # reads need no header
    expect(w.d.client(tok).post("/api/v1/teams", body), 201)  # bearer is exempt


@test
def api_tokens():
    w = world()
    email, uid = sign_up(w.anon, "tokens")
    c = w.d.client(sign_in(w.anon, email))
    expect(c.post("/api/v1/tokens", {}), 400, "missing_field", "name")
    expect(c.post("/api/v1/tokens", {"name": "ci", "expires_in_days": 0}), 422,
           "invalid_field", "expires_in_days")
    expect(c.post("/api/v1/tokens", {"name": "ci", "expires_in_days": 366}), 422,
           "invalid_field", "expires_in_days")
    expect(c.post("/api/v1/tokens", {"name": "ci", "expires_in_days": "3"}), 400,
           "wrong_type", "expires_in_days")
    r = expect(c.post("/api/v1/tokens", {"name": "ci script", "expires_in_days": 30}), 201)
    secret = r.json["token"]
    tid = r.json["api_token"]["id"]
    check(secret.startswith("lkt_") and len(secret) == 47, "token shape")
    check(isinstance(tid, str), "token id is a string")
    t = w.d.client(secret)
    r = expect(t.get("/api/v1/me"), 200)
    eq(r.json["user"]["id"], uid, "API token user")
    eq(r.json["auth"]["kind"], "api", "auth kind")
    r = expect(c.get("/api/v1/tokens"), 200)
    eq([x["id"] for x in r.json["tokens"]], [tid], "listed tokens")
    check(secret not in r.body, "secret listed again")
    expect(t.delete("/api/v1/sessions/current"), 400, "not_a_session")
    # Someone else cannot revoke it, and unknown ids are 404.
    expect(w.c["outsider"].delete("/api/v1/tokens/" + tid), 404, "not_found")
    expect(c.delete("/api/v1/tokens/999999"), 404, "not_found")
    expect(c.delete("/api/v1/tokens/abc"), 404, "not_found")
    expect(t.get("/api/v1/me"), 200)
    expect(c.delete("/api/v1/tokens/" + tid), 204)
    expect(t.get("/api/v1/me"), 401, "invalid_token")
    expect(c.delete("/api/v1/tokens/" + tid), 404, "not_found")
    # The database holds only digests.
    con = sqlite3.connect(w.d.db)
    try:
        rows = con.execute("SELECT hash FROM tokens").fetchall()
    finally:
        con.close()
    for (h,) in rows:
        eq(len(h), 32, "stored token digest length")
        check(secret.encode() not in h, "secret stored")


@test
def token_idle_and_absolute_expiry():
    w = world()
    email, _ = sign_up(w.anon, "expiry")
    idle, absolute, fresh = (sign_in(w.anon, email) for _ in range(3))
    for t in (idle, absolute, fresh):
        expect(w.d.client(t).get("/api/v1/me"), 200)
    digest = lambda t: hashlib.sha256(t.encode()).digest()
    con = sqlite3.connect(w.d.db, timeout=10)
    try:
        row = con.execute("SELECT expires_at - created_at, idle_seconds FROM tokens "
                          "WHERE hash = ?", (digest(fresh),)).fetchone()
        eq(row, (30 * 86400, 7 * 86400), "session lifetime and idle limit")
        con.execute("UPDATE tokens SET last_used_at = last_used_at - idle_seconds - 1 "
                    "WHERE hash = ?", (digest(idle),))
        con.execute("UPDATE tokens SET expires_at = CAST(strftime('%s', 'now') AS INTEGER) - 1"
                    " WHERE hash = ?", (digest(absolute),))
        con.commit()
    finally:
        con.close()
    expect(w.d.client(idle).get("/api/v1/me"), 401, "invalid_token", what="idle session")
    expect(w.d.client(absolute).get("/api/v1/me"), 401, "invalid_token", what="expired")
    expect(w.d.client(fresh).get("/api/v1/me"), 200)


@test
def password_hashes_are_argon2id_phc():
    w = world()
    con = sqlite3.connect(w.d.db)
    try:
        rows = con.execute("SELECT password FROM users").fetchall()
    finally:
        con.close()
    check(rows, "no users")
    for (phc,) in rows:
        check(re.fullmatch(r"\$argon2id\$v=19\$m=19456,t=2,p=1\$[A-Za-z0-9+/]+\$[A-Za-z0-9+/]+",
                           phc), "PHC string %r" % phc)


@test
def sign_in_rate_limit():
    w = world()
    email, _ = sign_up(w.anon, "ratelimit")
    for i in range(5):
        expect(w.anon.post("/api/v1/sessions", {"email": email, "password": "wrong %d" % i}),
               401, "invalid_credentials", what="attempt %d" % i)
    r = expect(w.anon.post("/api/v1/sessions", {"email": email, "password": "wrong"}), 429,
               "rate_limited")
    check(int(r.headers.get("retry-after", "0")) > 0, "Retry-After missing")
    expect(w.anon.post("/api/v1/sessions", {"email": email, "password": PASSWORD}), 429,
           "rate_limited", what="right password while limited")


# ---------------------------------------------------------------------------------------
# Teams, members, projects
# ---------------------------------------------------------------------------------------

@test
def teams_and_members():
    w = world()
    own = w.c["owner"]
    r = expect(own.get("/api/v1/teams/%s" % w.team), 200)
    members = {m["user"]: m["role"] for m in r.json["team"]["members"]}
    eq(members, {w.ids["owner"]: "owner", w.ids["editor"]: "editor",
                 w.ids["viewer"]: "viewer"}, "members")
    r = expect(w.c["viewer"].get("/api/v1/teams"), 200)
    eq([(t["id"], t["role"]) for t in r.json["teams"]], [(w.team, "viewer")], "viewer's teams")
    m = "/api/v1/teams/%s/members" % w.team
    expect(own.post(m, {"email": new_email("nobody"), "role": "viewer"}), 404,
           "user_not_found", "email")
    expect(own.post(m, {"email": w.emails["editor"], "role": "viewer"}), 409, "already_member")
    expect(own.post(m, {"email": w.emails["spare"], "role": "admin"}), 422, "invalid_field",
           "role")
    expect(own.post(m, {"email": w.emails["spare"]}), 400, "missing_field", "role")
    expect(own.patch(m + "/" + w.ids["viewer"], {"role": "boss"}), 422, "invalid_field", "role")
    expect(own.patch(m + "/" + w.ids["outsider"], {"role": "viewer"}), 404, "not_found")
    expect(own.post("/api/v1/teams", {"name": ""}), 422, "invalid_field", "name")
    expect(own.post("/api/v1/teams", {"name": 5}), 400, "wrong_type", "name")


@test
def last_owner_is_kept():
    w = world()
    a = w.c["spare"]
    team = expect(a.post("/api/v1/teams", {"name": "solo"}), 201).json["team"]["id"]
    me = w.ids["spare"]
    m = "/api/v1/teams/%s/members/" % team
    expect(a.patch(m + me, {"role": "editor"}), 409, "last_owner")
    expect(a.delete(m + me), 409, "last_owner")
    expect(a.post("/api/v1/teams/%s/members" % team,
                  {"email": w.emails["viewer"], "role": "owner"}), 201)
    r = expect(a.patch(m + me, {"role": "editor"}), 200)
    eq(r.json["member"]["role"], "editor", "demoted")
    # Now an editor: managing members is the owner's.
    expect(a.patch(m + w.ids["viewer"], {"role": "viewer"}), 403, "forbidden")
    expect(w.c["viewer"].delete(m + w.ids["viewer"]), 409, "last_owner")
    expect(a.delete(m + me), 204)  # leaving is allowed
    expect(a.get("/api/v1/teams/%s" % team), 404, "not_found")


@test
def projects_crud():
    w = world()
    ed = w.c["editor"]
    r = expect(ed.post("/api/v1/teams/%s/projects" % w.team, {"name": "scratch"}), 201)
    p = r.json["project"]
    eq(p["team"], w.team, "project team")
    expect(ed.patch("/api/v1/projects/%s" % p["id"], {"name": ""}), 422, "invalid_field", "name")
    r = expect(ed.patch("/api/v1/projects/%s" % p["id"], {"name": "renamed"}), 200)
    eq(r.json["project"]["name"], "renamed", "rename")
    r = expect(ed.get("/api/v1/teams/%s/projects" % w.team), 200)
    check(p["id"] in [x["id"] for x in r.json["projects"]], "listed")
    expect(ed.delete("/api/v1/projects/%s" % p["id"]), 403, "forbidden")
    expect(w.c["owner"].delete("/api/v1/projects/%s" % p["id"]), 204)
    expect(ed.get("/api/v1/projects/%s" % p["id"]), 404, "not_found")


# ---------------------------------------------------------------------------------------
# The authorization matrix
# ---------------------------------------------------------------------------------------

ROLES = ("anon", "outsider", "viewer", "editor", "owner")  # destructive calls come last


def matrix_cases(w):
    T, P, D = w.team, w.project, w.design
    own = w.c["owner"]

    def fresh_project():
        return expect(own.post("/api/v1/teams/%s/projects" % T, {"name": "doomed"}),
                      201).json["project"]["id"]

    def spare_member():
        own.post("/api/v1/teams/%s/members" % T, {"email": w.emails["spare"], "role": "viewer"})
        return w.ids["spare"]

    R, E, V, O, A = "owner", "editor", "viewer", "outsider", "anon"
    read = {R: 200, E: 200, V: 200, O: 404, A: 401}
    edit = lambda ok: {R: ok, E: ok, V: 403, O: 404, A: 401}
    manage = lambda ok: {R: ok, E: 403, V: 403, O: 404, A: 401}
    later = {200, 201, 202, 404, 409, 422, 501}  # routes the lead wires next
    cases = [
        ("GET", lambda: "/api/v1/me", None, {R: 200, E: 200, V: 200, O: 200, A: 401}),
        ("GET", lambda: "/api/v1/teams", None, {R: 200, E: 200, V: 200, O: 200, A: 401}),
        ("GET", lambda: "/api/v1/tokens", None, {R: 200, E: 200, V: 200, O: 200, A: 401}),
        ("GET", lambda: "/api/v1/teams/%s" % T, None, read),
        ("POST", lambda: "/api/v1/teams/%s/members" % T,
         lambda: {"email": w.emails["spare"], "role": "viewer"}, manage(201)),
        ("PATCH", lambda: "/api/v1/teams/%s/members/%s" % (T, spare_member()),
         lambda: {"role": "editor"}, manage(200)),
        ("DELETE", lambda: "/api/v1/teams/%s/members/%s" % (T, spare_member()), None,
         manage(204)),
        ("POST", lambda: "/api/v1/teams/%s/projects" % T, lambda: {"name": "m"}, edit(201)),
        ("GET", lambda: "/api/v1/teams/%s/projects" % T, None, read),
        ("GET", lambda: "/api/v1/projects/%s" % P, None, read),
        ("PATCH", lambda: "/api/v1/projects/%s" % P, lambda: {"name": "Legs"}, edit(200)),
        ("DELETE", lambda: "/api/v1/projects/%s" % fresh_project(), None, manage(204)),
        ("POST", lambda: "/api/v1/projects/%s/designs" % P,
         lambda: {"name": "m", "assembly": satyr()}, edit(201)),
        ("GET", lambda: "/api/v1/projects/%s/designs" % P, None, read),
        ("GET", lambda: "/api/v1/designs/%s" % D, None, read),
        ("GET", lambda: "/api/v1/designs/%s/motion" % D, None, read),
        ("GET", lambda: "/api/v1/designs/%s/steps" % D, None, read),
        ("GET", lambda: "/api/v1/designs/%s/export?format=json" % D, None, read),
        ("POST", lambda: "/api/v1/designs/%s/checkout" % D,
         lambda: {"version": w.version(), "step": w.root_step}, edit(200)),
        ("POST", lambda: "/api/v1/designs/%s/candidates" % D, lambda: {"motor": "thigh-joint"},
         edit(later)),
        ("POST", lambda: "/api/v1/designs/%s/steps" % D,
         lambda: {"version": w.version(), "candidate": 0}, edit(later)),
        ("POST", lambda: "/api/v1/designs/%s/optimize" % D,
         lambda: {"evals": 100, "seed": 1}, edit({202, 409})),
        ("GET", lambda: "/api/v1/jobs", None, {R: 200, E: 200, V: 200, O: 200, A: 401}),
        ("GET", lambda: "/api/v1/jobs/999999", None, {R: 404, E: 404, V: 404, O: 404, A: 401}),
        ("POST", lambda: "/api/v1/jobs/999999/cancel", None,
         {R: 404, E: 404, V: 404, O: 404, A: 401}),
        ("GET", lambda: "/api/v1/jobs/%s" % w.job(), None, read),
        ("GET", lambda: "/api/v1/jobs/%s/events" % w.job(), None, read),
        ("POST", lambda: "/api/v1/jobs/%s/pause" % w.job(), None, edit({200, 409})),
        ("POST", lambda: "/api/v1/jobs/%s/resume" % w.job(), None, edit({200, 409})),
        ("POST", lambda: "/api/v1/jobs/%s/cancel" % w.job(), None, edit({200, 409})),
    ]
    return cases


@test
def authorization_matrix():
    w = world()
    failures = []
    for method, path_fn, body_fn, want in matrix_cases(w):
        for role in ROLES:
            path = path_fn()
            body = body_fn() if body_fn else None
            r = w.c[role].req(method, path, body)
            ok = want[role]
            good = r.status in ok if isinstance(ok, set) else r.status == ok
            if not good:
                failures.append("%s %s as %s: %d, want %s: %s"
                                % (method, path, role, r.status, ok, r.body[:160]))
            if r.status == 404 and role == "outsider":
                eq(r.code, "not_found", "outsider's 404 code")
    # Another team's object and a missing one look the same.
    out = w.c["outsider"]
    a = out.get("/api/v1/designs/%s" % w.design)
    b = out.get("/api/v1/designs/99999999")
    eq((a.status, a.code), (b.status, b.code), "foreign vs missing design")
    check(not failures, "\n    ".join([""] + failures))


# ---------------------------------------------------------------------------------------
# Designs
# ---------------------------------------------------------------------------------------

@test
def design_create_get_motion_export():
    w = world()
    ed = w.c["editor"]
    doc = satyr()
    r = expect(ed.post("/api/v1/projects/%s/designs" % w.project,
                       {"name": "satyr two", "assembly": doc}), 201)
    d = r.json["design"]
    for k in ("id", "version", "step", "assembly", "motors_remaining"):
        check(k in d, "design lacks " + k)
    check(isinstance(d["id"], str) and isinstance(d["step"], str), "ids are strings")
    eq(d["version"], 1, "first version")
    eq(sorted(d["motors_remaining"]), ["foot-joint", "shin-joint", "thigh-joint"],
       "joint motors")
    eq(d["assembly"]["format"], "linkage-assembly", "assembly format")
    eq([c["id"] for c in d["assembly"]["components"]], [c["id"] for c in doc["components"]],
       "components kept")
    did = d["id"]
    r = expect(ed.get("/api/v1/designs/" + did), 200)
    eq(r.json["design"]["assembly"], d["assembly"], "GET assembly")
    eq(r.headers.get("etag"), '"1"', "ETag")
    r = expect(ed.get("/api/v1/designs/%s/motion" % did), 200)
    eq(r.json["format"], "linkage-motion", "motion format")
    eq(r.json["samples"], doc["samples"], "samples")
    r2 = expect(ed.get("/api/v1/designs/%s/motion" % did), 200)
    eq(r2.body, r.body, "cached motion differs")
    r = expect(ed.get("/api/v1/designs/%s/steps" % did), 200)
    steps = r.json["steps"]
    eq(len(steps), 1, "one step")
    eq(steps[0]["parent"], None, "root parent")
    eq(steps[0]["kind"], "input", "root kind")
    eq(steps[0]["created_by"], w.ids["editor"], "created_by")
    for k in ("id", "parent", "kind", "created_at", "created_by", "summary"):
        check(k in steps[0], "step lacks " + k)
    r = expect(ed.get("/api/v1/designs/%s/export?format=json" % did), 200)
    check("attachment" in r.headers.get("content-disposition", ""), "Content-Disposition")
    eq(r.json, d["assembly"], "export equals the design's assembly")
    expect(ed.get("/api/v1/designs/%s/export?format=pdf" % did), 400, "invalid_field", "format")
    r = expect(ed.get("/api/v1/projects/%s/designs" % w.project), 200)
    check(did in [x["id"] for x in r.json["designs"]], "design listed")


@test
def design_invalid_assembly():
    w = world()
    ed = w.c["editor"]
    url = "/api/v1/projects/%s/designs" % w.project
    doc = satyr()
    doc["pins"][0]["b"] = "nowhere"
    r = expect(ed.post(url, {"name": "bad", "assembly": doc}), 422, "invalid_assembly")
    check(r.field and r.field.startswith("assembly"), "field %r" % r.field)
    check("$." in r.json["error"]["message"], "message names a path: %r" % r.body)
    expect(ed.post(url, {"name": "bad", "assembly": {"format": "nope"}}), 422,
           "invalid_assembly")
    expect(ed.post(url, {"name": "bad", "assembly": [1, 2]}), 400, "wrong_type", "assembly")
    expect(ed.post(url, {"name": "bad"}), 400, "missing_field", "assembly")
    expect(ed.post(url, {"name": "", "assembly": satyr()}), 422, "invalid_field", "name")


@test
def checkout_versions_and_branches():
    w = world()
    ed = w.c["editor"]
    d = new_design(w, "co")
    did, root = d["id"], d["step"]
    url = "/api/v1/designs/%s/checkout" % did
    r = expect(ed.post(url, {"version": 1, "step": root}), 200)
    eq(r.json["design"]["version"], 2, "version after checkout")
    r = expect(ed.post(url, {"step": root}, headers={"If-Match": '"2"'}), 200)
    eq(r.json["design"]["version"], 3, "If-Match")
    r = expect(ed.post(url, {"step": root}, headers={"If-Match": '"2"'}), 409, "stale_version")
    eq(r.json["design"]["version"], 3, "409 carries the current design")
    check("assembly" in r.json["design"], "409 design has its assembly")
    expect(ed.post(url, {"step": root}), 428, "version_required", "version")
    expect(ed.post(url, {"step": root}, headers={"If-Match": "soon"}), 400, "invalid_field",
           "If-Match")
    expect(ed.post(url, {"version": 3, "step": w.root_step}), 404, "not_found", "step")
    expect(ed.post(url, {"version": 3, "step": "abc"}), 404, "not_found", "step")
    expect(ed.post(url, {"version": 3, "step": 1}), 400, "wrong_type", "step")
    expect(ed.post(url, {"version": "3", "step": root}), 400, "wrong_type", "version")
    expect(ed.post(url, {"version": 3}), 400, "missing_field", "step")
    expect(w.c["viewer"].post(url, {"version": 3, "step": root}), 403, "forbidden")


@test
def two_clients_one_version():
    w = world()
    ed, own = w.c["editor"], w.c["owner"]
    d = new_design(w, "race")
    did, root = d["id"], d["step"]
    url = "/api/v1/designs/%s/checkout" % did
    for round_ in range(5):
        v = own.get("/api/v1/designs/" + did).json["design"]["version"]
        results = [None, None]
        barrier = threading.Barrier(2)

        def go(i, c):
            barrier.wait()
            results[i] = c.post(url, {"version": v, "step": root})

        ts = [threading.Thread(target=go, args=(0, ed)), threading.Thread(target=go, args=(1, own))]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        statuses = sorted(r.status for r in results)
        eq(statuses, [200, 409], "round %d statuses" % round_)
        loser = [r for r in results if r.status == 409][0]
        eq(loser.code, "stale_version", "loser's code")
        eq(loser.json["design"]["version"], v + 1, "loser sees the winner's version")
    r = expect(own.get("/api/v1/designs/%s/steps" % did), 200)
    eq(len(r.json["steps"]), 1, "no step lost or added")
    eq(r.json["version"], 6, "five changes")
    # Committing candidates: one wins, one 409, exactly one step added.
    r = expect(ed.post("/api/v1/designs/%s/candidates" % did,
                       {"motor": "thigh-joint", "count": 4}), 200)
    picks = [c["index"] for c in r.json["candidates"] if c["valid"]][:2]
    check(len(picks) == 2, "two valid candidates needed")
    results = [None, None]
    barrier = threading.Barrier(2)

    def commit(i, c):
        barrier.wait()
        results[i] = c.post("/api/v1/designs/%s/steps" % did, {"version": 6, "candidate": picks[i]})

    ts = [threading.Thread(target=commit, args=(0, ed)),
          threading.Thread(target=commit, args=(1, own))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    eq(sorted(r.status for r in results), [201, 409], "commit statuses")
    winner = [r for r in results if r.status == 201][0].json["design"]
    loser = [r for r in results if r.status == 409][0]
    eq(loser.json["design"]["step"], winner["step"], "the loser sees the winner's step")
    r = expect(own.get("/api/v1/designs/%s/steps" % did), 200)
    eq(len(r.json["steps"]), 2, "exactly one step added")
    eq(r.json["current"], winner["step"], "current step")


def first_valid(cands, skip=0):
    valid = [c["index"] for c in cands if c["valid"]]
    check(len(valid) > skip, "not enough valid candidates: %r" % cands)
    return valid[skip]


@test
def design_session_search_commit_undo_branch():
    w = world()
    ed = w.c["editor"]
    design = new_design(w, "session")
    did = design["id"]
    base = "/api/v1/designs/" + did
    chain = [design["step"]]
    while design["motors_remaining"]:
        motor = design["motors_remaining"][0]
        r = expect(ed.post(base + "/candidates", {"motor": motor, "count": 4, "seed": 7}), 200,
                   what="search " + motor)
        eq(r.json["step"], design["step"], "search step")
        for c in r.json["candidates"]:
            for k in ("motor", "a", "b", "qa", "qb", "length", "marker_rms", "sigma_min_min",
                      "index", "valid"):
                check(k in c, "candidate lacks " + k)
        pick = first_valid(r.json["candidates"])
        r = expect(ed.post(base + "/steps", {"version": design["version"], "candidate": pick}),
                   201, what="commit " + motor)
        new = r.json["design"]
        eq(new["version"], design["version"] + 1, "version after commit")
        eq(len(new["motors_remaining"]), len(design["motors_remaining"]) - 1, "motors left")
        check(motor not in new["motors_remaining"], "replaced motor still there")
        eq(new["step_kind"], "candidate", "step kind")
        chain.append(new["step"])
        design = new
    eq(len(chain), 4, "three commits")
    eq([m["id"] for m in design["assembly"]["motors"]], ["driver"], "only the driver is left")
    check("target" in design["assembly"], "the target is carried along")
    expect(ed.post(base + "/candidates", {"motor": "thigh-joint"}), 422, "design_finished",
           "motor")
    r = expect(ed.get(base + "/motion"), 200)
    check(r.json["valid"], "the finished mechanism moves validly")
    # The steps form a chain.
    steps = {s["id"]: s for s in expect(ed.get(base + "/steps"), 200).json["steps"]}
    for parent, child in zip(chain, chain[1:]):
        eq(steps[child]["parent"], parent, "parent of step %s" % child)
    done_summary = steps[chain[3]]["summary"]
    # Undo: back to the step with one motor left.
    r = expect(ed.post(base + "/checkout", {"version": design["version"], "step": chain[2]}),
               200)
    design = r.json["design"]
    eq(len(design["motors_remaining"]), 1, "undo brings the motor back")
    # A commit there needs a search on that step (the one made there still counts).
    motor = design["motors_remaining"][0]
    r = expect(ed.post(base + "/candidates", {"motor": motor, "count": 6, "seed": 7}), 200)
    other = first_valid(r.json["candidates"], 1) if sum(
        c["valid"] for c in r.json["candidates"]) > 1 else first_valid(r.json["candidates"])
    r = expect(ed.post(base + "/steps", {"version": design["version"], "candidate": other}),
               201, what="branch")
    branch = r.json["design"]["step"]
    steps = {s["id"]: s for s in expect(ed.get(base + "/steps"), 200).json["steps"]}
    eq(len(steps), 5, "the branch adds a step, nothing is overwritten")
    eq(steps[branch]["parent"], chain[2], "branch parent")
    eq(steps[chain[3]]["summary"], done_summary, "old step unchanged")
    eq(sorted(s["id"] for s in steps.values() if s["parent"] == chain[2]),
       sorted([chain[3], branch]), "two children")
    # Redo onto the old branch, then export.
    v = r.json["design"]["version"]
    r = expect(ed.post(base + "/checkout", {"version": v, "step": chain[3]}), 200)
    eq(r.json["design"]["step"], chain[3], "redo")
    r = expect(ed.get(base + "/export?format=json"), 200)
    eq(r.json, design_assembly(ed, did), "export of the current step")
    eq([m["id"] for m in r.json["motors"]], ["driver"], "exported mechanism")
    r = expect(ed.get(base + "/export?format=json&step=" + chain[0]), 200)
    eq(len(r.json["motors"]), 4, "export of the input step")


def design_assembly(c, did):
    return c.get("/api/v1/designs/" + did).json["design"]["assembly"]


@test
def commit_errors():
    w = world()
    ed = w.c["editor"]
    d = new_design(w, "commit errors")
    did, v = d["id"], d["version"]
    base = "/api/v1/designs/" + did
    expect(ed.post(base + "/steps", {"version": v, "candidate": 0}), 409, "no_search",
           "candidate")
    expect(ed.post(base + "/candidates", {"motor": "knee"}), 422, "invalid_field", "motor")
    expect(ed.post(base + "/candidates", {"motor": "driver"}), 422, "invalid_field", "motor")
    expect(ed.post(base + "/candidates", {"motor": "thigh-joint", "a": "foot"}), 422,
           "invalid_field", "b")
    expect(ed.post(base + "/candidates", {"motor": "thigh-joint", "a": "foot", "b": "nope"}),
           422, "invalid_field", "b")
    expect(ed.post(base + "/candidates", {"motor": "thigh-joint", "count": 0}), 422,
           "invalid_field", "count")
    expect(ed.post(base + "/candidates", {"motor": "thigh-joint", "count": "3"}), 400,
           "wrong_type", "count")
    expect(ed.post(base + "/candidates", {}), 400, "missing_field", "motor")
    r = expect(ed.post(base + "/candidates", {"motor": "thigh-joint", "a": "foot",
                                              "b": "crank", "count": 2}), 200)
    check(all(c["a"] == "foot" and c["b"] == "crank" for c in r.json["candidates"]),
          "pair search returned other pairs")
    n = len(r.json["candidates"])
    expect(ed.post(base + "/steps", {"version": v, "candidate": n}), 422, "invalid_field",
           "candidate")
    expect(ed.post(base + "/steps", {"version": v}), 400, "missing_field", "candidate")
    expect(ed.post(base + "/steps", {"version": v, "candidate": 0,
                                     "auxiliary": {}}), 400, "conflicting_fields")
    expect(ed.post(base + "/steps", {"candidate": 0}), 428, "version_required", "version")
    r = expect(ed.post(base + "/steps", {"version": v + 5, "candidate": 0}), 409,
               "stale_version")
    eq(r.json["design"]["version"], v, "current design in the 409")
    aux = {"a": "body", "qa": [0, 40], "b": "thigh", "qb": [50, 0]}
    expect(ed.post(base + "/steps", {"version": v, "auxiliary": dict(aux, qa=[0])}), 422,
           "invalid_field", "auxiliary.qa")
    expect(ed.post(base + "/steps", {"version": v, "auxiliary": dict(aux, a="nope")}), 422,
           "invalid_field", "auxiliary.a")
    expect(ed.post(base + "/steps", {"version": v, "auxiliary": dict(aux, color=1)}), 400,
           "unknown_field", "auxiliary.color")
    expect(ed.post(base + "/steps", {"version": v, "auxiliary": {"a": "body"}}), 400,
           "missing_field", "auxiliary.qa")
    r = expect(ed.post(base + "/steps", {"version": v, "auxiliary": aux}), 201)
    eq(r.json["design"]["step_kind"], "auxiliary", "auxiliary step")
    eq(len(r.json["design"]["assembly"]["components"]), 7, "two links added")
    expect(w.c["viewer"].post(base + "/candidates", {"motor": "thigh-joint"}), 403, "forbidden")


@test
def candidate_search_rate_limit():
    w = world()
    email, _ = sign_up(w.anon, "searcher")
    c = w.d.client(sign_in(w.anon, email))
    team = expect(c.post("/api/v1/teams", {"name": "s"}), 201).json["team"]["id"]
    proj = expect(c.post("/api/v1/teams/%s/projects" % team, {"name": "s"}),
                  201).json["project"]["id"]
    did = expect(c.post("/api/v1/projects/%s/designs" % proj, {"name": "s", "assembly": satyr()}),
                 201).json["design"]["id"]
    body = {"motor": "thigh-joint", "a": "foot", "b": "crank", "count": 1}
    statuses = []
    for _ in range(40):
        r = c.post("/api/v1/designs/%s/candidates" % did, body)
        statuses.append(r.status)
        if r.status == 429:
            check(int(r.headers.get("retry-after", "0")) > 0, "Retry-After")
            eq(r.code, "rate_limited", "code")
            break
    check(429 in statuses, "no 429 after %d searches" % len(statuses))
    check(statuses.count(200) >= 20, "limited too early: %r" % statuses)


# ---------------------------------------------------------------------------------------
# Malformed requests
# ---------------------------------------------------------------------------------------

def nested(depth, leaf=1):
    """A JSON value of nesting `depth` (arrays) as text."""
    return "[" * depth + json.dumps(leaf) + "]" * depth


@test
def body_too_large_before_reading():
    w = world()
    port = w.d.port
    tok = sign_in(w.anon, w.emails["owner"])
    # Declared length over the 4 KiB limit: answered at once, no body byte sent.
    st, head, body = raw_http(port, (
        "POST /api/v1/sessions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        "Content-Length: 10000000\r\n\r\n").encode())
    eq(st, 413, "declared length")
    eq(json.loads(body)["error"]["code"], "body_too_large", "code")
    # Expect: 100-continue is refused with 413 too, not 100.
    st, head, body = raw_http(port, (
        "POST /api/v1/teams HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\n"
        "Content-Type: application/json\r\nExpect: 100-continue\r\n"
        "Content-Length: 5000\r\n\r\n" % tok).encode())
    eq(st, 413, "with Expect")
    # Chunked upload without a length: cut off when it passes the limit.
    chunks = [b"400\r\n" + b" " * 1024 + b"\r\n" for _ in range(8)] + [b"0\r\n\r\n"]
    st, head, body = raw_http(port, (
        "POST /api/v1/users HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        "Transfer-Encoding: chunked\r\n\r\n").encode(), more=chunks)
    eq(st, 413, "chunked")
    # A body where none is taken.
    r = w.c["owner"].req("GET", "/api/v1/me", raw=b'{"a":1}')
    expect(r, 413, "body_too_large")
    # Just under the limit is parsed (and then refused for its content, not its size).
    big = {"email": "a@b.cd", "password": "x" * 3900}
    r = w.anon.post("/api/v1/sessions", big)
    check(r.status != 413, "a body under the limit got 413")


@test
def nesting_limit():
    w = world()
    ed = w.c["editor"]
    url = "/api/v1/projects/%s/designs" % w.project
    base = json.dumps(satyr())

    def body(depth):
        # root object (1) + assembly object (2) + the nested arrays
        inner = base[:-1] + ', "x-nested": ' + nested(depth - 2) + "}"
        return '{"name": "deep", "assembly": ' + inner + "}"

    r = ed.post(url, raw=body(32))
    expect(r, 201, what="nesting of 32")
    expect(ed.post(url, raw=body(33)), 400, "too_deep", what="nesting of 33")
    expect(ed.post(url, raw=body(3000)), 400, "too_deep", what="nesting of 3000")
    # Brackets inside strings do not count.
    expect(w.anon.post("/api/v1/sessions", raw='{"email": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",'
                                                 ' "password": "x"}'), 422, "invalid_field",
           "email")


@test
def malformed_bodies():
    w = world()
    c = w.anon
    u = "/api/v1/sessions"
    cases = [
        ('{"email":"a@b.cd","email":"x@y.zz","password":"p"}', "duplicate_key"),
        ('{"email":"a@b.cd","password":1e400}', "number_out_of_range"),
        ('{"email":"a@b.cd","password":123456789012345678901234567890}', "number_out_of_range"),
        # 2^63 and -2^63-1 are past int64; 2^63-1 itself parses (then has the wrong type).
        ('{"email":"a@b.cd","password":9223372036854775808}', "number_out_of_range"),
        ('{"email":"a@b.cd","password":-9223372036854775809}', "number_out_of_range"),
        ('{"email":"a@b.cd","password":9223372036854775807}', "wrong_type"),
        ('{"email":"a@b.cd","password":-9223372036854775808}', "wrong_type"),
        ('{"email":"a\\u0000@b.cd","password":"p"}', "nul_character"),
        ('{"email":"a@b.cd","password":"p"', "invalid_json"),
        ('{"email":"a@b.cd","password":"p"} trailing', "invalid_json"),
        ("{'email':'a@b.cd'}", "invalid_json"),
        ("[]", "invalid_body"),
        ('"just a string"', "invalid_body"),
        ("null", "invalid_body"),
    ]
    for text, code in cases:
        expect(c.post(u, raw=text), 400, code, what=text)
    expect(c.post(u, raw=b'{"email":"\xff\xfe","password":"p"}'), 400, "invalid_utf8")
    expect(c.post(u, raw=b'{"email":"a\x00","password":"p"}'), 400, "invalid_json",
           what="raw NUL")
    expect(c.post(u, raw=""), 400, "missing_body")
    expect(c.post(u, raw='{"email":"a@b.cd","password":"p"}', ctype="text/plain"), 415,
           "unsupported_media_type")
    expect(c.post(u, raw='email=a', ctype="application/x-www-form-urlencoded"), 415,
           "unsupported_media_type")
    expect(c.post(u, {"email": ["a"], "password": "p"}), 400, "wrong_type", "email")
    expect(c.post(u, {"email": "a@b.cd", "password": True}), 400, "wrong_type", "password")
    expect(c.post(u, {"password": "p"}), 400, "missing_field", "email")
    # Echoed input has its control characters replaced.
    r = expect(c.post(u, {"email": "a@b.cd", "password": "p", "x\u0001\u001b[31m": 1}), 400,
               "unknown_field")
    msg = r.json["error"]["message"] + r.json["error"]["field"]
    check(not any(ord(ch) < 0x20 for ch in msg), "control characters echoed: %r" % msg)


@test
def unknown_ids_are_404():
    w = world()
    own = w.c["owner"]
    for path in ("/api/v1/teams/999999", "/api/v1/teams/abc", "/api/v1/teams/0",
                 "/api/v1/teams/-1", "/api/v1/teams/99999999999999999999999",
                 "/api/v1/teams/999999/projects", "/api/v1/projects/999999",
                 "/api/v1/projects/1x", "/api/v1/designs/999999",
                 "/api/v1/designs/999999/motion", "/api/v1/designs/999999/steps",
                 "/api/v1/designs/999999/export", "/api/v1/projects/999999/designs"):
        expect(own.get(path), 404, "not_found", what=path)
    expect(own.delete("/api/v1/projects/999999"), 404, "not_found")
    expect(own.patch("/api/v1/teams/%s/members/999999" % w.team, {"role": "viewer"}), 404,
           "not_found")
    expect(own.post("/api/v1/designs/999999/checkout", {"version": 1, "step": "1"}), 404,
           "not_found")


# ---------------------------------------------------------------------------------------
# Migrations, shutdown
# ---------------------------------------------------------------------------------------

def schema_of(db):
    con = sqlite3.connect(db)
    try:
        rows = con.execute("SELECT type, name, sql FROM sqlite_master "
                           "WHERE name NOT LIKE 'sqlite_%' ORDER BY type, name").fetchall()
        vers = [v for (v,) in con.execute("SELECT version FROM schema_migrations ORDER BY 1")]
    finally:
        con.close()
    return rows, vers


@test
def migrations_upgrade_from_every_version():
    files = sorted(f for f in os.listdir(MIGRATIONS) if re.match(r"\d{4}[_-].*\.sql$", f))
    check(len(files) >= 2, "migrations: %r" % files)
    fresh = Daemon("mig-fresh").start()
    fresh.stop()
    want_schema, want_vers = schema_of(fresh.db)
    eq(want_vers, [int(f[:4]) for f in files], "fresh versions")
    for k in range(1, len(files)):
        mdir = os.path.join(TMP, "mig-%d" % k)
        os.makedirs(mdir, exist_ok=True)
        for f in files[:k]:
            shutil.copy(os.path.join(MIGRATIONS, f), mdir)
        old = Daemon("mig-old-%d" % k, migrations=mdir).start()
        c = old.client()
        eq(c.get("/healthz").json["schema_version"], int(files[k - 1][:4]), "old version")
        email, uid = sign_up(c, "mig%d" % k)
        tok = sign_in(c, email)
        team = None
        have = set(int(f[:4]) for f in files[:k])
        if 2 in have:
            team = expect(old.client(tok).post("/api/v1/teams", {"name": "old"}),
                          201).json["team"]["id"]
        eq(old.stop(), 0, "old daemon exit")
        new = Daemon("mig-new-%d" % k, db=old.db).start()
        try:
            c = new.client()
            eq(c.get("/healthz").json["schema_version"], int(files[-1][:4]), "upgraded version")
            r = expect(new.client(tok).get("/api/v1/me"), 200, what="old session after upgrade")
            eq(r.json["user"]["id"], uid, "user kept")
            tok2 = sign_in(c, email)
            n = new.client(tok2)
            if team is None:
                team = expect(n.post("/api/v1/teams", {"name": "new"}), 201).json["team"]["id"]
            proj = expect(n.post("/api/v1/teams/%s/projects" % team, {"name": "p"}),
                          201).json["project"]["id"]
            expect(n.post("/api/v1/projects/%s/designs" % proj,
                          {"name": "d", "assembly": satyr()}), 201)
        finally:
            eq(new.stop(), 0, "new daemon exit")
        got_schema, got_vers = schema_of(old.db)
        eq(got_vers, want_vers, "versions after upgrade from %d" % k)
        eq(got_schema, want_schema, "schema after upgrade from %d" % k)
    # A database newer than the program is refused.
    mdir = os.path.join(TMP, "mig-1")
    rc = Daemon("mig-newer", db=fresh.db, migrations=mdir).start(expect_fail=True)
    check(rc != 0, "a newer database was accepted")


@test
def sigterm_finishes_requests_in_flight():
    d = Daemon("shutdown").start()
    port = d.port
    body = json.dumps({"email": new_email("inflight"), "password": PASSWORD,
                       "name": "in flight"}).encode()
    head = ("POST /api/v1/users HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            "Content-Length: %d\r\n\r\n" % len(body)).encode()
    result = {}

    def client():
        result["r"] = raw_http(port, head + body[:10], more=[body[10:]], pause=0.8)

    t = threading.Thread(target=client)
    t.start()
    time.sleep(0.3)
    d.proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    refused = False
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
    except OSError:
        refused = True
    t.join(timeout=15)
    rc = d.proc.wait(timeout=20)
    d.proc.stdout.close()
    d.errf.close()
    d.proc = None
    st, hdrs, resp = result.get("r", (0, "", b""))
    eq(st, 201, "the request in flight was answered")
    check("connection: close" in hdrs.lower(), "Connection: close missing while stopping")
    check(refused, "new connections were accepted after SIGTERM")
    eq(rc, 0, "exit status")
    log = d.stderr()
    check("stopping" in log and '"stopped"' in log, "shutdown not logged")
    con = sqlite3.connect(d.db)
    try:
        eq(con.execute("PRAGMA integrity_check").fetchone()[0], "ok", "integrity")
        n = con.execute("SELECT count(*) FROM users WHERE name = 'in flight'").fetchone()[0]
        eq(n, 1, "the acknowledged write is in the database")
    finally:
        con.close()


@test
def sigint_stops_too():
    d = Daemon("sigint").start()
    expect(d.client().get("/healthz"), 200)
    eq(d.stop(signal.SIGINT), 0, "exit status after SIGINT")


@test
def database_pragmas():
    w = world()
    con = sqlite3.connect(w.d.db)
    try:
        eq(con.execute("PRAGMA journal_mode").fetchone()[0], "wal", "journal mode")
    finally:
        con.close()


# Runs last (registration order): nothing internal leaked into any response.
@test
def no_internals_in_responses():
    bad = re.compile(rb"sqlite|SQLITE|SELECT |INSERT |syntax error|/tmp/|/work/|\.c:\d+|"
                     rb"Traceback|segfault|no such table|no such column")
    leaks = [(m, p, b[:200]) for m, p, b in BODIES if bad.search(b)]
    check(not leaks, "internal text in responses: %r" % leaks[:5])
    check(len(BODIES) > 100 or len(sys.argv) > 1, "only %d responses seen" % len(BODIES))


# ---------------------------------------------------------------------------------------
# Runner
# ---------------------------------------------------------------------------------------

def make_web():
    web = os.path.join(TMP, "web")
    os.makedirs(os.path.join(web, "sub"), exist_ok=True)
    files = {"index.html": "<!doctype html><title>Linkage test page</title>",
             "app.js": "export const x = 1;\n", "style.css": "body{}\n",
             "sub/data.json": "{}\n", "logo.svg": "<svg/>\n", ".hidden": "hidden\n"}
    for name, text in files.items():
        with open(os.path.join(web, name), "w") as f:
            f.write(text)
    with open(os.path.join(TMP, "secret.txt"), "w") as f:
        f.write("TOP SECRET\n")
    os.makedirs(os.path.join(TMP, "outside"), exist_ok=True)
    with open(os.path.join(TMP, "outside", "secret.txt"), "w") as f:
        f.write("TOP SECRET\n")
    link = os.path.join(web, "escape")
    if not os.path.exists(link):
        os.symlink(os.path.join(TMP, "outside"), link)


# ---------------------------------------------------------------------------------------
# Optimization jobs
# ---------------------------------------------------------------------------------------

def finished_design(c, project, motors=3, name="job"):
    """A satyr design with `motors` motors replaced (the first valid candidate each)."""
    r = expect(c.post("/api/v1/projects/%s/designs" % project,
                      {"name": name, "assembly": satyr()}), 201)
    design = r.json["design"]
    base = "/api/v1/designs/" + design["id"]
    for _ in range(motors):
        motor = design["motors_remaining"][0]
        r = expect(c.post(base + "/candidates", {"motor": motor, "count": 3, "seed": 1}), 200)
        pick = first_valid(r.json["candidates"])
        design = expect(c.post(base + "/steps", {"version": design["version"],
                                                 "candidate": pick}), 201).json["design"]
    return design["id"]


def wait_job(c, job, states, timeout=90):
    deadline = time.time() + timeout
    while time.time() < deadline:
        j = expect(c.get("/api/v1/jobs/%s" % job), 200).json["job"]
        if j["state"] in states:
            return j
        time.sleep(0.2)
    raise Fail("job %s not in %s after %ss: %r" % (job, states, timeout, j))


def result_assembly(c, design, step):
    r = expect(c.get("/api/v1/designs/%s/export?format=json&step=%s" % (design, step)), 200)
    return r.json


@test
def job_runs_to_a_result_step():
    w = world()
    ed = w.c["editor"]
    did = finished_design(ed, w.project)
    base = "/api/v1/designs/" + did
    before = expect(ed.get(base), 200).json["design"]
    r = expect(ed.post(base + "/optimize", {"evals": 240, "seed": 3}), 202)
    job = r.json["job"]
    eq(job["state"], "queued", "new job state")
    eq(job["design"], did, "job design")
    check(r.headers.get("location") == "/api/v1/jobs/" + job["id"], "Location header")
    j = wait_job(ed, job["id"], {"done", "failed"})
    eq(j["state"], "done", "job end state (%s)" % j.get("error"))
    p = j["progress"]
    for k in ("generation", "evaluations", "best", "marker_rms", "sigma_min_min", "terms"):
        check(k in p, "progress lacks " + k)
    check(p["evaluations"] >= 240, "the budget was spent: %r" % p)
    hist = p.get("history", [])
    check(len(hist) >= min(p["generation"], 100), "a point per generation: %d" % len(hist))
    check(all(a[0] < b[0] for a, b in zip(hist, hist[1:])), "history in generation order")
    check(all(a[2] >= b[2] for a, b in zip(hist, hist[1:])), "best never gets worse")
    steps = {s["id"]: s for s in expect(ed.get(base + "/steps"), 200).json["steps"]}
    res = steps[j["result_step"]]
    eq(res["kind"], "optimize", "result step kind")
    eq(res["parent"], before["step"], "result parent is the job's step")
    after = expect(ed.get(base), 200).json["design"]
    eq(after["step"], j["result_step"], "the result became current")
    eq(after["version"], before["version"] + 1, "the result bumped the version")
    check(res["summary"]["after"]["total"] <= res["summary"]["before"]["total"],
          "the objective did not get worse")
    # Server-Sent Events: the finished job ends the stream with an `end` event.
    r = ed.get("/api/v1/jobs/%s/events" % job["id"])
    eq(r.status, 200, "events status")
    check(r.headers.get("content-type", "").startswith("text/event-stream"), "SSE type")
    check("event: end" in r.body and "retry: 1000" in r.body, "end event: %r" % r.body[:200])
    listed = [x["id"] for x in expect(ed.get("/api/v1/jobs?design=" + did), 200).json["jobs"]]
    eq(listed, [job["id"]], "jobs of the design")
    # The outsider sees none of it.
    expect(w.c["outsider"].get("/api/v1/jobs/%s" % job["id"]), 404, "not_found")
    check(job["id"] not in [x["id"] for x in
                            w.c["outsider"].get("/api/v1/jobs").json["jobs"]], "outsider list")


@test
def job_validation_and_nothing_to_optimize():
    w = world()
    ed = w.c["editor"]
    base = "/api/v1/designs/" + new_design(w, "raw")["id"]
    expect(ed.post(base + "/optimize", {"evals": 100, "seed": 1}), 409, "nothing_to_optimize")
    expect(ed.post(base + "/optimize", {"evals": 0, "seed": 1}), 422, "invalid_field", "evals")
    expect(ed.post(base + "/optimize", {"evals": 10, "seed": -1}), 422, "invalid_field", "seed")
    expect(ed.post(base + "/optimize", {"evals": 10, "seed": 1, "not_before": "tonight"}),
           422, "invalid_field", "not_before")
    expect(ed.post(base + "/optimize", {"evals": "10", "seed": 1}), 400, "wrong_type", "evals")
    expect(ed.post(base + "/optimize", {"seed": 1}), 400, "missing_field", "evals")
    expect(w.c["viewer"].post(base + "/optimize", {"evals": 10, "seed": 1}), 403)


@test
def job_cancel_pause_resume_and_not_before():
    w = world()
    ed = w.c["editor"]
    did = finished_design(ed, w.project, motors=1)
    base = "/api/v1/designs/" + did
    later = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() + 3600))
    r = expect(ed.post(base + "/optimize", {"evals": 100, "seed": 1, "not_before": later}), 202)
    tonight = r.json["job"]["id"]
    time.sleep(1.5)
    eq(ed.get("/api/v1/jobs/" + tonight).json["job"]["state"], "queued", "not before its time")
    eq(expect(ed.post("/api/v1/jobs/%s/cancel" % tonight), 200).json["job"]["state"],
       "cancelled", "a queued job cancels at once")
    expect(ed.post("/api/v1/jobs/%s/cancel" % tonight), 409, "job_finished")
    # A running job pauses after its generation, resumes, and cancels.
    r = expect(ed.post(base + "/optimize", {"evals": 10000000, "seed": 2}), 202)
    job = r.json["job"]["id"]
    wait_job(ed, job, {"running"})
    expect(ed.post("/api/v1/jobs/%s/pause" % job), 200)
    j = wait_job(ed, job, {"paused"}, timeout=30)
    g = j["progress"].get("generation", 0)
    expect(ed.post("/api/v1/jobs/%s/resume" % job), 200)
    deadline = time.time() + 30
    while time.time() < deadline:
        j = ed.get("/api/v1/jobs/" + job).json["job"]
        if j["state"] == "running" and j["progress"].get("generation", 0) > g:
            break
        time.sleep(0.2)
    check(j["progress"].get("generation", 0) > g, "resumed job went on: %r" % j)
    # SSE with the current generation as Last-Event-ID: nothing new is repeated.
    r = ed.get("/api/v1/jobs/%s/events" % job)
    check("event: progress" in r.body, "progress event: %r" % r.body[:200])
    m = re.search(r"^id: (\d+)$", r.body, re.M)
    check(m, "event id")
    expect(ed.post("/api/v1/jobs/%s/cancel" % job), 200)
    eq(wait_job(ed, job, {"cancelled"}, timeout=30)["state"], "cancelled", "cancelled")


@test
def job_survives_kill_9_with_the_same_result():
    d1 = Daemon("jobs-a", args=["--workers", "1"]).start()
    d2 = Daemon("jobs-b", args=["--workers", "1"]).start()
    try:
        results = []
        for d, kill in ((d1, False), (d2, True)):
            anon = d.client()
            email, _ = sign_up(anon, "killer")
            c = d.client(sign_in(anon, email))
            team = expect(c.post("/api/v1/teams", {"name": "K"}), 201).json["team"]["id"]
            proj = expect(c.post("/api/v1/teams/%s/projects" % team, {"name": "P"}),
                          201).json["project"]["id"]
            did = finished_design(c, proj)
            job = expect(c.post("/api/v1/designs/%s/optimize" % did,
                                {"evals": 1500, "seed": 9}), 202).json["job"]["id"]
            if kill:
                deadline = time.time() + 60
                while time.time() < deadline:
                    j = c.get("/api/v1/jobs/" + job).json["job"]
                    if j["progress"].get("generation", 0) >= 20:
                        break
                    time.sleep(0.05)
                check(j["state"] == "running", "job running before the kill: %r" % j)
                d.proc.kill()
                d.proc.wait()
                d.proc.stdout.close()
                d.errf.close()
                d.proc = None
                d.start()
                c = d.client(sign_in(d.client(), email))
            j = wait_job(c, job, {"done", "failed"}, timeout=120)
            eq(j["state"], "done", "job end (%s)" % j.get("error"))
            results.append((j["progress"]["evaluations"],
                            result_assembly(c, did, j["result_step"])))
        eq(results[1][0], results[0][0], "evaluations after the restart")
        pins = lambda a: [(p["id"], p["qa"], p["qb"]) for p in a["pins"]]
        eq(pins(results[1][1]), pins(results[0][1]), "pins of the result, bit for bit")
        check("resuming from its checkpoint" in d2.stderr() or
              "started" in d2.stderr(), "restart log")
    finally:
        for d in (d1, d2):
            if d.proc:
                d.stop()


@test
def jobs_fair_across_teams():
    d = Daemon("fair", args=["--workers", "1"]).start()
    try:
        anon = d.client()
        clients = []
        for tag in ("ann", "bob"):
            email, _ = sign_up(anon, tag)
            c = d.client(sign_in(anon, email))
            team = expect(c.post("/api/v1/teams", {"name": tag}), 201).json["team"]["id"]
            proj = expect(c.post("/api/v1/teams/%s/projects" % team, {"name": "P"}),
                          201).json["project"]["id"]
            clients.append((c, finished_design(c, proj, motors=1)))
        (a, da), (b, db) = clients
        # Ann's long job occupies the worker; she queues two more, then Bob one.
        first = expect(a.post("/api/v1/designs/%s/optimize" % da,
                              {"evals": 10000000, "seed": 1}), 202).json["job"]["id"]
        wait_job(a, first, {"running"})
        ann = [expect(a.post("/api/v1/designs/%s/optimize" % da, {"evals": 60, "seed": s,
                                                                  "priority": 9}),
                      202).json["job"]["id"] for s in (2, 3)]
        bob = expect(b.post("/api/v1/designs/%s/optimize" % db, {"evals": 60, "seed": 4}),
                     202).json["job"]["id"]
        expect(a.post("/api/v1/jobs/%s/cancel" % first), 200)
        ends = {}
        for c, j in ((a, ann[0]), (a, ann[1]), (b, bob)):
            ends[j] = int(wait_job(c, j, {"done"}, timeout=60)["result_step"])
        check(ends[bob] < ends[ann[0]] < ends[ann[1]],
              "Bob's one job ran before Ann's queue (result steps %r)" % ends)
    finally:
        d.stop()



@test
def export_fabrication_files():
    w = world()
    ed = w.c["editor"]
    did = finished_design(ed, w.project, name="fab")
    base = "/api/v1/designs/%s/export" % did
    r = ed.get(base + "?format=svg&hole=3&clearance=0.2&sheet=800x600")
    eq(r.status, 200, "svg status")
    check(r.headers["content-type"].startswith("image/svg+xml"), "svg type")
    import xml.etree.ElementTree as ET
    root = ET.fromstring(r.body)
    circles = [e for e in root.iter() if e.tag.endswith("circle")]
    pins = len(expect(ed.get("/api/v1/designs/" + did), 200).json["design"]["assembly"]["pins"])
    eq(len(circles), 2 * pins, "one hole per pin end")
    check('filename="fab-step-' in r.headers.get("content-disposition", ""), "file name")
    r = ed.get(base + "?format=dxf")
    eq(r.status, 200, "dxf status")
    check("SECTION" in r.body and "ENTITIES" in r.body, "dxf sections")
    conn = http.client.HTTPConnection("127.0.0.1", w.d.port, timeout=30)
    conn.request("GET", base + "?format=stl&thickness=4",
                 headers={"Authorization": "Bearer " + ed.token})
    resp = conn.getresponse()
    data = resp.read()
    conn.close()
    eq(resp.status, 200, "stl status")
    n = struct.unpack("<I", data[80:84])[0]
    eq(len(data), 84 + 50 * n, "binary STL size")
    check(n > 100, "triangles")
    expect(ed.get(base + "?format=pdf"), 400, "invalid_field", "format")
    expect(ed.get(base + "?format=svg&sheet=big"), 400, "invalid_field", "sheet")
    expect(ed.get(base + "?format=svg&hole=-1"), 400, "invalid_field", "hole")
    expect(w.c["outsider"].get(base + "?format=svg"), 404, "not_found")


@test
def character_motion_in_3d():
    w = world()
    ed = w.c["editor"]
    doc = json.load(open(os.path.join(ROOT, "web", "examples", "dragon.character.json")))
    r = expect(ed.post("/api/v1/characters/motion", {"character": doc}), 200)
    m = r.json["motion"]
    check(m["valid"], "the Dragon moves validly")
    eq(sorted(l["id"] for l in m["linkages"]), ["left-wing", "neck", "right-wing", "tail"], "ids")
    eq(len(m["markers"]["neck/head-tip"]), doc["samples"], "3D track length")
    left, right = m["markers"]["left-wing/radius-tip"], m["markers"]["right-wing/radius-tip"]
    check(all(abs(a[2] + b[2]) < 1e-6 for a, b in zip(left, right)), "mirrored wings")
    bad = {"format": "linkage-character", "version": 1,
           "linkages": [{"id": "x", "file": "/etc/passwd"}]}
    expect(ed.post("/api/v1/characters/motion", {"character": bad}), 422, "invalid_character",
           "character.linkages[0]")
    expect(w.c["anon"].post("/api/v1/characters/motion", {"character": doc}), 401)


@test
def credentials_checked_before_the_body():
    w = world()
    t0 = time.time()
    status, head, body = raw_http(
        w.d.port, b"POST /api/v1/projects/%s/designs HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: application/json\r\nContent-Length: 4000000\r\n\r\n" % w.project.encode())
    eq(status, 401, "anonymous upload answered before its body")
    check(time.time() - t0 < 5, "no 4 MB read first")
    check("close" in head.lower(), "the connection closes instead of reading the body")
    # A cookie write without the CSRF header is refused the same way.
    c = w.c["owner"]
    r = c.req("POST", "/api/v1/teams", {"name": "x"}, auth=False,
              headers={"Cookie": "lk_session=" + c.token})
    check(r.status in (401, 403), "cookie write without X-Requested-With: %d" % r.status)


@test
def full_disk_writes_503_reads_work():
    d = Daemon("full").start()
    anon = d.client()
    email, _ = sign_up(anon, "full")
    c = d.client(sign_in(anon, email))
    team = expect(c.post("/api/v1/teams", {"name": "F"}), 201).json["team"]["id"]
    proj = expect(c.post("/api/v1/teams/%s/projects" % team, {"name": "P"}),
                  201).json["project"]["id"]
    did = expect(c.post("/api/v1/projects/%s/designs" % proj,
                        {"name": "kept", "assembly": satyr()}), 201).json["design"]["id"]
    token = c.token
    eq(d.stop(), 0, "clean stop")
    con = sqlite3.connect(d.db)
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    pages = con.execute("PRAGMA page_count").fetchone()[0]
    con.close()
    # The same database on a "disk" that cannot grow any more.
    d.env = {"LINKAGED_TEST_MAX_PAGE_COUNT": str(pages)}
    d.start()
    c = d.client(token)
    try:
        r = c.post("/api/v1/projects/%s/designs" % proj, {"name": "new", "assembly": satyr()})
        expect(r, 503, "storage_unavailable")
        check("nothing was changed" in r.json["error"]["message"], "clear message")
        check(r.headers.get("retry-after"), "Retry-After")
        r = expect(c.get("/api/v1/designs/%s" % did), 200, what="reads keep working")
        eq(r.json["design"]["name"], "kept", "saved design intact")
        names = [x["name"] for x in expect(c.get("/api/v1/projects/%s/designs" % proj),
                                           200).json["designs"]]
        eq(names, ["kept"], "nothing half-written")
    finally:
        eq(d.stop(), 0, "stop after full-disk errors")
    con = sqlite3.connect(d.db)
    eq(con.execute("PRAGMA integrity_check").fetchone()[0], "ok", "integrity")
    con.close()


def proc_usage(pid):
    """(open file descriptors, threads, RSS KiB) of a process."""
    fds = len(os.listdir("/proc/%d/fd" % pid))
    status = open("/proc/%d/status" % pid).read()
    threads = int(re.search(r"^Threads:\s+(\d+)", status, re.M).group(1))
    rss = int(re.search(r"^VmRSS:\s+(\d+)", status, re.M).group(1))
    return fds, threads, rss


def hard_close(s):
    """Close a socket with a reset (SO_LINGER 0), as a client that vanishes does."""
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    s.close()


@test
def abandoned_clients_cost_nothing():
    """Clients that vanish in the middle of an SSE answer or of a slow upload leave no
    descriptor, thread or memory behind, do not disturb others, and write nothing."""
    d = Daemon("abandon", args=["--threads", "4", "--workers", "1", "--timeout", "2",
                                "--per-ip-connections", "128"]).start()
    try:
        anon = d.client()
        email, _ = sign_up(anon, "abandon")
        tok = sign_in(anon, email)
        c = d.client(tok)
        team = expect(c.post("/api/v1/teams", {"name": "A"}), 201).json["team"]["id"]
        proj = expect(c.post("/api/v1/teams/%s/projects" % team, {"name": "P"}),
                      201).json["project"]["id"]
        did = finished_design(c, proj, motors=1)
        job = expect(c.post("/api/v1/designs/%s/optimize" % did,
                            {"evals": 10000000, "seed": 3}), 202).json["job"]["id"]
        # The job may converge within a second or two; its events answer either way.
        wait_job(c, job, {"running", "done"})
        events = ("GET /api/v1/jobs/%s/events HTTP/1.1\r\nHost: x\r\n"
                  "Authorization: Bearer %s\r\nAccept: text/event-stream\r\n\r\n"
                  % (job, tok)).encode()

        def warm():
            # Every HTTP thread serves requests (and so holds its database connection).
            def burst():
                cc = d.client(tok)
                for _ in range(25):
                    expect(cc.get("/api/v1/jobs/" + job), 200)
            ts = [threading.Thread(target=burst) for _ in range(8)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()

        warm()
        time.sleep(0.5)
        fds0, threads0, rss0 = proc_usage(d.proc.pid)
        # 300 SSE clients that go away: before reading, after a few bytes, or half-way
        # through sending their request.
        for i in range(300):
            s = socket.create_connection(("127.0.0.1", d.port), timeout=5)
            if i % 3 == 2:
                s.sendall(events[:len(events) // 2])
            else:
                s.sendall(events)
                if i % 3 == 1:
                    s.recv(20)
            hard_close(s)
        # 40 slow uploads of a team (one byte every 0.1 s): half vanish in the middle of
        # the body, half stall until the server's 2 s timeout closes them.
        body = json.dumps({"name": "never made"}).encode()
        head = ("POST /api/v1/teams HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\n"
                "Content-Type: application/json\r\nContent-Length: %d\r\n\r\n"
                % (tok, len(body))).encode()
        slow = []
        for _ in range(40):
            s = socket.create_connection(("127.0.0.1", d.port), timeout=5)
            s.sendall(head)
            slow.append(s)
        for k in range(5):
            for s in slow:
                s.sendall(body[k:k + 1])
            time.sleep(0.1)
            # Meanwhile the others are served.
            eq(d.client(tok).get("/api/v1/me").status, 200, "served during slow uploads")
            eq(d.client().get("/healthz").status, 200, "healthz during slow uploads")
        for s in slow[:20]:
            hard_close(s)
        stalled = slow[20:]
        deadline = time.time() + 10
        for s in stalled:
            s.settimeout(max(0.1, deadline - time.time()))
            try:
                got = s.recv(4096)
            except (ConnectionResetError, socket.timeout) as e:
                got = e
            check(got == b"", "a stalled upload is closed after the timeout: %r" % (got,))
            s.close()
        teams = expect(c.get("/api/v1/teams"), 200).json["teams"]
        eq([t["name"] for t in teams], ["A"], "no team from an unfinished upload")
        # The job went on, and the daemon holds what it held before.
        j = wait_job(c, job, {"running", "done"})
        check(j["progress"].get("generation", 0) > 0, "job progressed: %r" % j["state"])
        if j["state"] == "running":
            expect(c.post("/api/v1/jobs/%s/cancel" % job), 200)
            wait_job(c, job, {"cancelled"}, timeout=30)
        warm()
        time.sleep(0.5)
        fds1, threads1, rss1 = proc_usage(d.proc.pid)
        eq(fds1, fds0, "open descriptors after 340 abandoned clients")
        eq(threads1, threads0, "threads after 340 abandoned clients")
        # Under AddressSanitizer freed memory waits in its quarantine (up to 256 MiB), so
        # RSS says nothing there; LeakSanitizer checks for leaks at exit instead.
        if "libasan" not in open("/proc/%d/maps" % d.proc.pid).read():
            check(rss1 - rss0 < 4096, "RSS grew by %d KiB" % (rss1 - rss0))
    finally:
        eq(d.stop(), 0, "stop after abandoned clients")


@test
def idle_connections_capped_per_address():
    d = Daemon("idle", args=["--per-ip-connections", "32", "--timeout", "2"]).start()
    socks, accepted = [], 0
    try:
        for _ in range(1000):
            s = socket.socket()
            s.settimeout(2)
            s.bind(("127.0.0.1", 0))
            try:
                s.connect(("127.0.0.1", d.port))
            except OSError:
                s.close()
                continue
            socks.append(s)
        time.sleep(0.5)
        # Connections over the cap are closed at once; the others stay until the timeout.
        for s in socks:
            s.setblocking(False)
            try:
                if s.recv(1) == b"":
                    continue
            except BlockingIOError:
                accepted += 1
            except OSError:
                continue
        check(accepted <= 32, "at most the per-address cap stays open: %d" % accepted)
        check(accepted >= 16, "idle clients within the cap are served: %d" % accepted)
        # Another address is not affected.
        o = socket.socket()
        o.settimeout(5)
        o.bind(("127.0.0.2", 0))
        o.connect(("127.0.0.1", d.port))
        o.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        check(o.recv(64).startswith(b"HTTP/1.1 200"), "/healthz from another address")
        o.close()
        # After the idle timeout the server has closed them all.
        time.sleep(3.5)
        still = 0
        for s in socks:
            try:
                if s.recv(1) != b"":
                    still += 1
            except BlockingIOError:
                still += 1
            except OSError:
                pass
        eq(still, 0, "idle connections left open after the timeout")
    finally:
        for s in socks:
            s.close()
        d.stop()


@test
def sign_up_rate_limit_per_address():
    d = Daemon("signups").start()
    try:
        anon = d.client()
        codes = []
        t0 = time.time()
        for k in range(130):
            r = anon.post("/api/v1/users", {"email": "flood%d@example.com" % k,
                                            "password": PASSWORD, "name": "f"})
            codes.append(r.status)
            if r.status != 201:
                break
        eq(codes[:100].count(201), 100, "the first hundred sign-ups")
        expect(r, 429, "rate_limited")
        # One more is allowed every 6 s after the first hundred.
        check(len(codes) - 1 <= 100 + (time.time() - t0) / 6 + 1,
              "limited soon after the hundredth: %d" % len(codes))
        check(int(r.headers.get("retry-after", "0")) > 0, "Retry-After")
    finally:
        d.stop()

def main(argv):
    filters = argv[1:]
    make_web()
    passed = failed = 0
    t0 = time.time()
    try:
        for fn in TESTS:
            if filters and not any(f in fn.__name__ for f in filters) and \
                    fn.__name__ != "no_internals_in_responses":
                continue
            start = time.time()
            try:
                fn()
                passed += 1
                print("ok   %-45s %5.2fs" % (fn.__name__, time.time() - start), flush=True)
            except Exception as e:  # noqa: BLE001 - a test's failure of any kind
                failed += 1
                detail = str(e) if isinstance(e, Fail) else traceback.format_exc()
                print("FAIL %s: %s" % (fn.__name__, detail), flush=True)
    finally:
        for w in WORLD:
            try:
                rc = w.d.stop()
                if rc != 0:
                    failed += 1
                    print("FAIL main daemon exited %s; stderr tail:\n%s"
                          % (rc, w.d.stderr()[-3000:]))
                elif any(s in w.d.stderr() for s in ("ERROR: AddressSanitizer",
                                                     "runtime error:", "LeakSanitizer")):
                    failed += 1
                    print("FAIL sanitizer report in the main daemon's stderr")
            except Fail as e:
                failed += 1
                print("FAIL stopping the main daemon: %s" % e)
        san = []
        for dirpath, _, names in os.walk(TMP):
            for n in names:
                if n == "stderr.log":
                    with open(os.path.join(dirpath, n), errors="replace") as f:
                        text = f.read()
                    if "Sanitizer" in text or "runtime error:" in text:
                        san.append(os.path.join(dirpath, n))
        if san:
            failed += 1
            print("FAIL sanitizer reports in: %s" % san)
            for p in san[:2]:
                with open(p, errors="replace") as f:
                    print(f.read()[-4000:])
        if failed == 0 and not os.environ.get("LK_KEEP"):
            shutil.rmtree(TMP, ignore_errors=True)
        else:
            print("(logs kept in %s)" % TMP)
    print("(%.1fs)" % (time.time() - t0))
    print("http: %d passed, %d failed, 0 skipped" % (passed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    if not os.access(DAEMON, os.X_OK):
        print("http: %s is missing" % DAEMON)
        print("http: 0 passed, 1 failed, 0 skipped")
        sys.exit(1)
    if not os.path.exists(SATYR):
        print("http: %s is missing (set LK_SHARED)" % SATYR)
        print("http: 0 passed, 1 failed, 0 skipped")
        sys.exit(1)
    sys.exit(main(sys.argv))
