#!/usr/bin/env python3
"""Crash test: power losses at random points of the daemon's file I/O.

build/linkaged-crashvfs is the daemon linked with tests/faults/crashvfs.c, a SQLite VFS
that models the page cache and, at its LK_CRASHVFS_AT-th write or sync, lets a random
subset of the writes not yet synced reach the disk (in a random order, some torn) and
exits at once. Each iteration copies a prepared database, starts the crash daemon with
its own crash point, VFS seed and checkpoint rhythm (a PASSIVE checkpoint every 1 to 10
WAL syncs, run by the VFS: the daemon's own checkpoint thread runs once a second, longer
than a scenario), runs a random scenario of writes (designs, renames, projects and their
deletion, members, candidate searches and commits, checkouts, queued and cancelled jobs,
API tokens) and records every request answered 2xx, until the daemon dies (or is killed
-9, or sometimes stopped with SIGTERM, when the scenario ends first), maybe deletes the
-shm file (a power loss loses it), and then requires

  - PRAGMA integrity_check = ok and an empty PRAGMA foreign_key_check, on a copy (Python
    closing the last connection would checkpoint and delete the WAL);
  - the normal daemon, started on the database, shows through the API exactly the state
    that the acknowledged requests made (the stored candidate searches, which no route
    reads back, are read with SQL): the one request in flight at the crash may have
    happened or not, but as a whole; API tokens still authenticate, revoked ones do not;
  - a fresh write works.

A self-check first runs one iteration with a VFS that lies about durability (xSync
applies nothing, and the crash loses every unsynced write): the iteration must fail.

Usage: crash.py [--iterations N] [--seed S] [--parallel P] [--no-self-check] [--lie N]
[--verbose] [--keep]; N defaults to LK_CRASH_ITERATIONS or 1000, P to 2 (iterations run
at once). --lie N runs N more iterations with the lying VFS (random fates) and reports
how many were caught. Prints a line per 100 iterations, the counts, and closes with
"crash: N passed, N failed, 0 skipped". Deterministic for a seed, except where the daemon's threads
and clock come in: its own checkpoint thread, once a second, and the refresh of the
session's last use, once a minute, add writes that move the crash point.
"""
import argparse
import concurrent.futures
import copy
import http.client
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from faultkit import BUILD, ROOT, SATYR, Report, listening_line

DAEMON = os.path.join(ROOT, BUILD, "linkaged")
CRASHD = os.path.join(ROOT, BUILD, "linkaged-crashvfs")
CRASH_EXIT = 86
NOT_BEFORE = "2099-01-01T00:00:00Z"  # queued jobs never run: no optimizer CPU
ROLES = ["owner", "editor", "viewer"]


class Down(Exception):
    """The daemon is gone: connection refused, reset or closed without an answer."""


class Failure(Exception):
    pass


# ---------------------------------------------------------------------------------------
# The daemon and its API
# ---------------------------------------------------------------------------------------

class Daemon:
    def __init__(self, binary, db, log, env=None):
        self.binary, self.db, self.log, self.env = binary, db, log, env or {}
        self.proc = None
        self.port = None

    def start(self):
        """Start and return the port, or None when the process died while starting."""
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", LINKAGED_LOG_LEVEL="warn")
        env.update(self.env)
        with open(self.log, "ab") as log:
            self.proc = subprocess.Popen(
                [self.binary, "--port", "0", "--db", self.db, "--web",
                 os.path.join(ROOT, "web"), "--migrations", os.path.join(ROOT, "migrations"),
                 "--workers", "1", "--threads", "2"],
                stdout=subprocess.PIPE, stderr=log, env=env)
        self.port, line = listening_line(self.proc, 30)
        if self.port is None:
            if self.proc.poll() is not None or self.wait(5) is not None:
                return None
            raise Failure("daemon did not start: %r" % line)
        return self.port

    def wait(self, timeout):
        try:
            return self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def signal(self, sig):
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def kill(self):
        if self.proc:
            self.signal(signal.SIGKILL)
            self.proc.wait()
            self.proc.stdout.close()

    def term(self):
        self.signal(signal.SIGTERM)
        if self.wait(30) is None:
            self.kill()
            raise Failure("daemon did not stop on SIGTERM")
        self.proc.stdout.close()


def call(port, method, path, body=None, token=None, timeout=20):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    hdrs = {"Content-Type": "application/json"}
    if token:
        hdrs["Authorization"] = "Bearer " + token
    try:
        conn.request(method, path, body=json.dumps(body).encode() if body is not None
                     else None, headers=hdrs)
        r = conn.getresponse()
        raw = r.read()
    except TimeoutError:
        raise Failure("%s %s: no answer within %d s" % (method, path, timeout))
    except (ConnectionError, http.client.HTTPException, OSError) as e:
        raise Down("%s %s: %s" % (method, path, e))
    finally:
        conn.close()
    try:
        doc = json.loads(raw) if raw else {}
    except ValueError:
        doc = {"raw": raw[:200].decode("utf-8", "replace")}
    return r.status, doc


def get(port, path, token):
    st, r = call(port, "GET", path, token=token)
    if st != 200:
        raise Failure("GET %s: %d %s" % (path, st, r))
    return r


# ---------------------------------------------------------------------------------------
# The model: the state the acknowledged writes made, in the form observe() reads it
# ---------------------------------------------------------------------------------------
#
# projects {pid: name}; designs {did: {project, name, version, step, steps {sid: [parent,
# kind]}}}; members {uid: role}; jobs {jid: [design, step, state, evals, seed]}; tokens
# {tid: name} (active API tokens); searches {"did/sid": [motor, candidates]}. Compared
# only where known: assemblies {"did/sid": document} of current steps. Not compared,
# for choosing the next write: motors {"did/sid": [...]}, secrets {tid: secret},
# revoked {tid: secret}.

COMPARED = ("projects", "designs", "members", "jobs", "tokens", "searches")


def key(d, s):
    return "%s/%s" % (d, s)


def ids(dct):
    return sorted(dct, key=int)


def observe(port, token, team, db):
    """The state as the daemon shows it, plus the searches as the database holds them."""
    o = {k: {} for k in COMPARED}
    o["current_assembly"] = {}
    for p in get(port, "/api/v1/teams/%s/projects" % team, token)["projects"]:
        o["projects"][p["id"]] = p["name"]
        for d in get(port, "/api/v1/projects/%s/designs" % p["id"], token)["designs"]:
            des = get(port, "/api/v1/designs/%s" % d["id"], token)["design"]
            steps = get(port, "/api/v1/designs/%s/steps" % d["id"], token)["steps"]
            o["designs"][des["id"]] = {
                "project": des["project"], "name": des["name"], "version": des["version"],
                "step": des["step"],
                "steps": {s["id"]: [s["parent"], s["kind"]] for s in steps}}
            o["current_assembly"][des["id"]] = des["assembly"]
    for m in get(port, "/api/v1/teams/%s" % team, token)["team"]["members"]:
        o["members"][m["user"]] = m["role"]
    for j in get(port, "/api/v1/jobs", token)["jobs"]:
        o["jobs"][j["id"]] = [j["design"], j["step"], j["state"], j["evals"], j["seed"]]
    for t in get(port, "/api/v1/tokens", token)["tokens"]:
        o["tokens"][t["id"]] = t["name"]
    con = sqlite3.connect(db)
    try:
        for d, s, motor, cands in con.execute(
                "SELECT design_id, step_id, motor, candidates FROM searches"):
            o["searches"][key(d, s)] = [motor, json.loads(cands)]
    finally:
        con.close()
    return o


def same_value(a, b):
    if isinstance(a, float) or isinstance(b, float):
        try:
            return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(a)))
        except (TypeError, ValueError):
            return False
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    return a == b


def same_search(answered, stored):
    """The stored candidate list is what the search answered, less the previews."""
    (m1, c1), (m2, c2) = answered, stored
    if m1 != m2 or len(c1) != len(c2):
        return False
    for a, s in zip(c1, c2):
        for k, v in s.items():
            if k in a and not same_value(a[k], v):
                return False
    return True


def differences(o, m):
    out = []
    for part in COMPARED:
        want, have = m[part], o[part]
        for k in sorted(set(want) | set(have)):
            if k not in have:
                out.append("%s %s missing (expected %s)" % (part, k, short(want[k])))
            elif k not in want:
                out.append("%s %s unexpected (%s)" % (part, k, short(have[k])))
            elif part == "searches":
                if not same_search(want[k], have[k]):
                    out.append("searches %s differs" % k)
            elif want[k] != have[k]:
                out.append("%s %s is %s, expected %s" % (part, k, short(have[k]),
                                                         short(want[k])))
    for did, des in m["designs"].items():
        doc = m["assemblies"].get(key(did, des["step"]))
        if doc is not None and did in o["current_assembly"] and \
                not same_value(doc, o["current_assembly"][did]):
            out.append("design %s: the assembly of step %s differs" % (did, des["step"]))
    return out


def short(v):
    s = json.dumps(v, sort_keys=True)
    return s if len(s) < 120 else s[:117] + "..."


def drop_design(m, did):
    del m["designs"][did]
    for part in ("searches", "assemblies", "motors"):
        for k in [k for k in m[part] if k.split("/")[0] == did]:
            del m[part][k]
    for j in [j for j, v in m["jobs"].items() if v[0] == did]:
        del m["jobs"][j]


# ---------------------------------------------------------------------------------------
# Writes: choosing one, its effect when acknowledged, its effect if it was in flight
# ---------------------------------------------------------------------------------------

class Op:
    def __init__(self, kind, method, path, body, expect, **args):
        self.kind, self.method, self.path, self.body, self.expect = \
            kind, method, path, body, expect
        self.args = args

    def __repr__(self):
        return "%s %s %s" % (self.method, self.path, short(self.body) if self.body else "")


def choose(rng, m, base, budget):
    """A write that should succeed on state `m`."""
    team, satyr = base["team"], base["satyr"]
    projects = ids(m["projects"])
    designs = ids(m["designs"])
    cur = {d: m["designs"][d]["step"] for d in designs}
    choices = [(2, "create_project"), (1, "create_token")]
    if projects:
        choices += [(3, "create_design"), (2, "rename_project")]
    if any(p != base["project"] for p in projects):
        choices.append((1, "delete_project"))
    searchable = [d for d in designs if m["motors"].get(key(d, cur[d]))
                  and key(d, cur[d]) not in m["searches"]]
    if searchable and budget["searches"] > 0:
        choices.append((3, "search"))
    committable = [d for d in designs if key(d, cur[d]) in m["searches"] and
                   any(c.get("valid") for c in m["searches"][key(d, cur[d])][1])]
    if committable:
        choices.append((6, "commit"))
    if any(len(m["designs"][d]["steps"]) > 1 for d in designs):
        choices.append((2, "checkout"))
    if any(m["designs"][d]["steps"][cur[d]][1] != "input" for d in designs):
        choices.append((2, "enqueue"))
    if any(v[2] == "queued" for v in m["jobs"].values()):
        choices.append((1, "cancel"))
    others = [u for u, _ in base["users"] if u != base["user"]]
    if any(u not in m["members"] for u in others):
        choices.append((1, "add_member"))
    if any(u in m["members"] for u in others):
        choices += [(1, "set_role"), (1, "remove_member")]
    if m["tokens"]:
        choices.append((1, "revoke_token"))
    total = sum(w for w, _ in choices)
    x = rng.uniform(0, total)
    for w, kind in choices:
        x -= w
        if x <= 0:
            break
    name = "%s-%d" % (kind.split("_")[-1], rng.randrange(1 << 30))
    if kind == "create_project":
        return Op(kind, "POST", "/api/v1/teams/%s/projects" % team, {"name": name}, 201,
                  name=name)
    if kind == "rename_project":
        p = rng.choice(projects)
        return Op(kind, "PATCH", "/api/v1/projects/%s" % p, {"name": name}, 200, project=p,
                  name=name)
    if kind == "delete_project":
        p = rng.choice([p for p in projects if p != base["project"]])
        return Op(kind, "DELETE", "/api/v1/projects/%s" % p, None, 204, project=p)
    if kind == "create_design":
        p = rng.choice(projects)
        return Op(kind, "POST", "/api/v1/projects/%s/designs" % p,
                  {"name": name, "assembly": satyr}, 201, project=p, name=name)
    if kind == "search":
        budget["searches"] -= 1
        d = rng.choice(searchable)
        motor = rng.choice(m["motors"][key(d, cur[d])])
        return Op(kind, "POST", "/api/v1/designs/%s/candidates" % d,
                  {"motor": motor, "count": 2}, 200, design=d, step=cur[d], motor=motor)
    if kind == "commit":
        d = rng.choice(committable)
        valid = [c["index"] for c in m["searches"][key(d, cur[d])][1] if c.get("valid")]
        return Op(kind, "POST", "/api/v1/designs/%s/steps" % d,
                  {"version": m["designs"][d]["version"], "candidate": rng.choice(valid)},
                  201, design=d, parent=cur[d])
    if kind == "checkout":
        d = rng.choice([d for d in designs if len(m["designs"][d]["steps"]) > 1])
        s = rng.choice([s for s in ids(m["designs"][d]["steps"]) if s != cur[d]])
        return Op(kind, "POST", "/api/v1/designs/%s/checkout" % d,
                  {"version": m["designs"][d]["version"], "step": s}, 200, design=d, step=s)
    if kind == "enqueue":
        d = rng.choice([d for d in designs if m["designs"][d]["steps"][cur[d]][1] != "input"])
        evals, seed = rng.randrange(1, 10 ** 6), rng.randrange(1 << 31)
        return Op(kind, "POST", "/api/v1/designs/%s/optimize" % d,
                  {"evals": evals, "seed": seed, "not_before": NOT_BEFORE}, 202, design=d,
                  step=cur[d], evals=evals, seed=seed)
    if kind == "cancel":
        j = rng.choice([j for j in ids(m["jobs"]) if m["jobs"][j][2] == "queued"])
        return Op(kind, "POST", "/api/v1/jobs/%s/cancel" % j, None, 200, job=j)
    if kind == "add_member":
        u = rng.choice([u for u in others if u not in m["members"]])
        role = rng.choice(ROLES)
        return Op(kind, "POST", "/api/v1/teams/%s/members" % team,
                  {"email": dict(base["users"])[u], "role": role}, 201, user=u, role=role)
    if kind == "set_role":
        u = rng.choice([u for u in others if u in m["members"]])
        role = rng.choice(ROLES)
        return Op(kind, "PATCH", "/api/v1/teams/%s/members/%s" % (team, u), {"role": role},
                  200, user=u, role=role)
    if kind == "remove_member":
        u = rng.choice([u for u in others if u in m["members"]])
        return Op(kind, "DELETE", "/api/v1/teams/%s/members/%s" % (team, u), None, 204,
                  user=u)
    if kind == "create_token":
        return Op(kind, "POST", "/api/v1/tokens", {"name": name}, 201, name=name)
    t = rng.choice(ids(m["tokens"]))
    return Op("revoke_token", "DELETE", "/api/v1/tokens/%s" % t, None, 204, token=t)


def set_design(m, des, parent=None, kind=None):
    """Record the design `des` as a write answered it."""
    did, sid = des["id"], des["step"]
    rec = m["designs"].setdefault(did, {"project": des["project"], "name": des["name"],
                                        "steps": {}})
    rec["version"], rec["step"] = des["version"], sid
    if kind:
        rec["steps"][sid] = [parent, kind]
    m["assemblies"][key(did, sid)] = des["assembly"]
    m["motors"][key(did, sid)] = des["motors_remaining"]


def apply(m, op, r):
    """The effect of `op`, answered `r`, on the model `m`."""
    a = op.args
    k = op.kind
    if k == "create_project":
        m["projects"][r["project"]["id"]] = a["name"]
    elif k == "rename_project":
        m["projects"][a["project"]] = a["name"]
    elif k == "delete_project":
        del m["projects"][a["project"]]
        for d in [d for d, v in m["designs"].items() if v["project"] == a["project"]]:
            drop_design(m, d)
    elif k == "create_design":
        des = r["design"]
        if des["step"] != des["root_step"] or des["version"] != 1:
            raise Failure("a new design answered %s" % short(des))
        set_design(m, des, None, "input")
    elif k == "search":
        if r["step"] != a["step"]:
            raise Failure("search on step %s answered step %s" % (a["step"], r["step"]))
        m["searches"][key(a["design"], a["step"])] = [a["motor"], r["candidates"]]
    elif k == "commit":
        des = r["design"]
        if des["version"] != op.body["version"] + 1:
            raise Failure("commit answered version %s after %s" % (des["version"],
                                                                  op.body["version"]))
        set_design(m, des, a["parent"], "candidate")
    elif k == "checkout":
        des = r["design"]
        if des["step"] != a["step"] or des["version"] != op.body["version"] + 1:
            raise Failure("checkout answered %s" % short(des))
        set_design(m, des)
    elif k == "enqueue":
        j = r["job"]
        m["jobs"][j["id"]] = [a["design"], a["step"], "queued", a["evals"], a["seed"]]
    elif k == "cancel":
        m["jobs"][a["job"]][2] = r["job"]["state"]
    elif k in ("add_member", "set_role"):
        m["members"][a["user"]] = a["role"]
    elif k == "remove_member":
        del m["members"][a["user"]]
    elif k == "create_token":
        t = r["api_token"]["id"]
        m["tokens"][t] = a["name"]
        m["secrets"][t] = r["token"]
    elif k == "revoke_token":
        del m["tokens"][a["token"]]
        m["revoked"][a["token"]] = m["secrets"].pop(a["token"])


def apply_in_flight(m, op, o):
    """The model had `op` (unanswered) happened, its new ids read from the observed `o`;
    None when `o` shows no way it could have."""
    m = copy.deepcopy(m)
    a = op.args
    k = op.kind

    def new(part):
        fresh = [x for x in o[part] if x not in m[part]]
        return fresh[0] if len(fresh) == 1 else None

    # Operations that add one object whose id only the observed state can tell.
    adds = {"create_project": ("projects", lambda: a["name"]),
            "enqueue": ("jobs", lambda: [a["design"], a["step"], "queued", a["evals"],
                                         a["seed"]]),
            "create_token": ("tokens", lambda: a["name"])}
    if k in adds:
        part, value = adds[k]
        x = new(part)
        if x is None:
            return None
        m[part][x] = value()
    elif k == "create_design":
        d = new("designs")
        if d is None:
            return None
        steps = o["designs"][d]["steps"]
        if len(steps) != 1:
            return None
        root = list(steps)[0]
        m["designs"][d] = {"project": a["project"], "name": a["name"], "version": 1,
                           "step": root, "steps": {root: [None, "input"]}}
        m["assemblies"][key(d, root)] = m["root_assembly"]
    elif k == "search":
        got = o["searches"].get(key(a["design"], a["step"]))
        if not got or got[0] != a["motor"]:
            return None
        m["searches"][key(a["design"], a["step"])] = got
    elif k == "commit":
        d = a["design"]
        if d not in o["designs"]:
            return None
        s = o["designs"][d]["step"]
        rec = m["designs"][d]
        if s in rec["steps"]:
            return None
        rec["steps"][s] = [a["parent"], "candidate"]
        rec["step"], rec["version"] = s, rec["version"] + 1
    elif k == "checkout":
        rec = m["designs"][a["design"]]
        rec["step"], rec["version"] = a["step"], rec["version"] + 1
    elif k == "cancel":
        m["jobs"][a["job"]][2] = "cancelled"
    else:  # the answered effect needs nothing from an answer
        apply(m, op, {})
    return m


# ---------------------------------------------------------------------------------------
# Preparation, calibration, one iteration
# ---------------------------------------------------------------------------------------

def prepare(tmp):
    """The base database: users, a session, a team, a project, a design one step in."""
    os.makedirs(os.path.join(tmp, "base"))
    db = os.path.join(tmp, "base", "l.db")
    d = Daemon(DAEMON, db, os.path.join(tmp, "base", "stderr.log"))
    port = d.start()
    if port is None:
        raise Failure("the daemon did not start on a fresh database")
    satyr = json.load(open(SATYR))
    try:
        users = []
        for k in range(1, 6):
            email = "u%d@example.com" % k
            st, r = call(port, "POST", "/api/v1/users",
                         {"email": email, "password": "crash test pass", "name": "u%d" % k})
            if st != 201:
                raise Failure("sign-up: %d %s" % (st, r))
            users.append((r["user"]["id"], email))
        st, r = call(port, "POST", "/api/v1/sessions",
                     {"email": users[0][1], "password": "crash test pass"})
        token = r["token"]
        st, r = call(port, "POST", "/api/v1/teams", {"name": "crash"}, token)
        team = r["team"]["id"]
        st, r = call(port, "POST", "/api/v1/teams/%s/projects" % team, {"name": "P"}, token)
        project = r["project"]["id"]
        base = {"token": token, "team": team, "project": project, "users": users,
                "user": users[0][0], "satyr": satyr, "db": db}
        m = {k: {} for k in COMPARED + ("assemblies", "motors", "secrets", "revoked")}
        m["projects"][project] = "P"
        m["members"][users[0][0]] = "owner"
        st, r = call(port, "POST", "/api/v1/projects/%s/designs" % project,
                     {"name": "D0", "assembly": satyr}, token)
        if st != 201:
            raise Failure("design create: %d %s" % (st, r))
        set_design(m, r["design"], None, "input")
        m["root_assembly"] = r["design"]["assembly"]
        rng = random.Random(0)
        # A search, a commit (a step to optimize), a search on it (a commit to make).
        for want in ("search", "commit", "search"):
            op = choose(rng, m, base, {"searches": 1})
            while op.kind != want:
                op = choose(rng, m, base, {"searches": 1})
            st, r = call(port, op.method, op.path, op.body, token)
            if st != op.expect:
                raise Failure("%r: %d %s" % (op, st, r))
            apply(m, op, r)
        d.term()
    except BaseException:
        d.kill()
        raise
    return base, m


def crash_env(p, report, lie=None):
    env = {"LK_CRASHVFS_SEED": str(p["vfs_seed"]),
           "LK_CRASHVFS_CHECKPOINT_EVERY": str(p["every"]),
           "LK_CRASHVFS_CHECKPOINT_MID": "1" if p["mid"] else "0",
           "LK_CRASHVFS_REPORT": report, "LK_CRASHVFS_CHEAP_HASH": "1"}
    at = p["at"]
    if at:
        env["LK_CRASHVFS_AT"] = str(at)
    if lie:  # xSync a no-op; "none": the crash loses every write, "random": some
        env["LK_CRASHVFS_NOSYNC"] = "1"
        env["LK_CRASHVFS_FATE"] = lie
    return env


def plan(seed, i, per_op):
    """The iteration's parameters, from its own seed: the crash lands anywhere in the
    events that `ops` writes cause, `per_op` each on average (shutdown included)."""
    rng = random.Random("%d:%d" % (seed, i))
    ops = rng.randint(8, 20)
    term = rng.random() < 0.15  # SIGTERM at the end: crashes in the final checkpoint
    return {"rng": rng, "ops": ops, "term": term,
            "at": rng.randint(1, max(2, int(ops * per_op * (1.4 if term else 1)))),
            "vfs_seed": rng.randrange(1 << 31), "every": rng.choice([1, 2, 3, 4, 6, 10]),
            "mid": rng.random() < 0.25, "drop_shm": rng.random() < 0.5,
            "searches": rng.choice([0, 1, 1, 2])}


def read_report(path):
    try:
        line = open(path).read().strip()
    except OSError:
        return {}
    fields = dict(kv.split("=", 1) for kv in line.split()[1:] if "=" in kv)
    fields["what"] = line.split()[0] if line else ""
    return fields


def calibrate(tmp, base, model, seed, runs=4):
    """Events (writes and syncs) per write of a scenario, the daemon's shutdown included."""
    events = ops = 0
    for k in range(runs):
        p = plan(seed, -1 - k, 1)
        p["at"], p["term"] = 0, True
        res = iteration(tmp, base, model, -1 - k, p, verify=False)
        if res["error"]:
            raise Failure("calibration: %s" % res["error"])
        events += int(res["report"].get("events", 0))
        ops += res["acked"]
        shutil.rmtree(res["work"], ignore_errors=True)
    if events == 0:
        raise Failure("calibration: the crash daemon reported no events")
    return events / ops


def iteration(tmp, base, model, i, p, lie=None, verify=True):
    """One crash and its check; a dict of what happened, "error" set on failure."""
    work = os.path.join(tmp, "it-%d" % i)
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(os.path.join(work, "d"))
    os.makedirs(os.path.join(work, "check"))
    db = os.path.join(work, "d", "l.db")
    shutil.copy(base["db"], db)
    report = os.path.join(work, "report")
    res = {"i": i, "acked": 0, "verified": 0, "kind": "none", "report": {}, "work": work,
           "error": None}
    rng, token = p["rng"], base["token"]
    m = copy.deepcopy(model)
    ops = []
    in_flight = None
    d = Daemon(CRASHD, db, os.path.join(work, "stderr.log"),
               crash_env(p, report, lie))
    try:
        port = d.start()
        if port is not None:
            budget = {"searches": p["searches"]}
            for _ in range(p["ops"]):
                op = choose(rng, m, base, budget)
                try:
                    st, r = call(port, op.method, op.path, op.body, token)
                except Down:
                    in_flight = op
                    break
                if st != op.expect:
                    raise Failure("%r answered %d %s" % (op, st, short(r)))
                apply(m, op, r)
                ops.append(op)
            if in_flight is None:
                if p["term"]:
                    d.signal(signal.SIGTERM)
                    if d.wait(30) is None:
                        raise Failure("the crash daemon did not stop on SIGTERM")
                else:
                    d.kill()
        rc = d.wait(10)
        if rc is None:
            raise Failure("a request failed but the daemon is still running")
        d.kill()
        res["acked"] = len(ops)
        res["report"] = rep = read_report(report)
        if rc == CRASH_EXIT:
            if rep.get("what") != "crash":
                raise Failure("exit %d without a crash report" % rc)
            if in_flight is None and p["term"] and len(ops) == p["ops"]:
                res["kind"] = "shutdown"  # after SIGTERM: the final checkpoint
            elif rep["file"] == "db" or rep.get("checkpointer") == "1":
                res["kind"] = "checkpoint"
            else:
                res["kind"] = "wal-" + rep["op"]  # a commit writing or syncing the WAL
        elif in_flight is not None:
            raise Failure("%r: connection lost, daemon exit %s" % (in_flight, rc))
        elif port is None:
            raise Failure("the crash daemon exited %s while starting" % rc)
        elif rc != (0 if p["term"] else -signal.SIGKILL):
            raise Failure("the crash daemon exited %s after the scenario" % rc)
        if not verify:
            return res

        # A power loss loses the -shm file; a crash of the process alone keeps it.
        if p["drop_shm"] and os.path.exists(db + "-shm"):
            os.unlink(db + "-shm")
        check = os.path.join(work, "check", "l.db")
        for suffix in ("", "-wal", "-shm"):
            if os.path.exists(db + suffix):
                shutil.copy(db + suffix, check + suffix)
        try:
            con = sqlite3.connect(check)
            integrity = con.execute("PRAGMA integrity_check").fetchall()
            fk = con.execute("PRAGMA foreign_key_check").fetchall()
            con.close()
        except sqlite3.Error as e:
            raise Failure("opening the database after the crash: %s" % e)
        if integrity != [("ok",)]:
            raise Failure("integrity_check: %s" % short([r[0] for r in integrity]))
        if fk:
            raise Failure("foreign_key_check: %s" % short(fk))

        v = Daemon(DAEMON, db, os.path.join(work, "stderr.log"))
        vport = v.start()
        if vport is None:
            raise Failure("the daemon does not start on the database after the crash")
        try:
            o = observe(vport, token, base["team"], check)
            diff = differences(o, m)
            if diff and in_flight is not None:
                m1 = apply_in_flight(m, in_flight, o)
                if m1 is not None and not differences(o, m1):
                    m, diff = m1, []
            if diff:
                raise Failure("after %d acknowledged writes%s: %s" % (
                    len(ops), " and %r in flight" % in_flight if in_flight else "",
                    "; ".join(diff[:4]) + (" (%d more)" % (len(diff) - 4)
                                           if len(diff) > 4 else "")))
            for t, secret in sorted(m["secrets"].items()):
                if t in m["tokens"] and call(vport, "GET", "/api/v1/me", None, secret)[0] \
                        != 200:
                    raise Failure("API token %s no longer authenticates" % t)
            for t, secret in sorted(m["revoked"].items()):
                if call(vport, "GET", "/api/v1/me", None, secret)[0] != 401:
                    raise Failure("revoked API token %s authenticates again" % t)
            st, r = call(vport, "POST", "/api/v1/teams/%s/projects" % base["team"],
                         {"name": "fresh"}, token)
            if st != 201 or get(vport, "/api/v1/projects/%s" % r["project"]["id"],
                                token)["project"]["name"] != "fresh":
                raise Failure("a fresh write after the crash: %d %s" % (st, short(r)))
        finally:
            v.kill()
        res["verified"] = len(ops)
        shutil.rmtree(work, ignore_errors=True)
    except (Failure, Down) as e:
        res["error"] = str(e)
        res["ops"] = ops
        res["in_flight"] = in_flight
        d.kill()
    return res


# ---------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int,
                    default=int(os.environ.get("LK_CRASH_ITERATIONS", "1000")))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--parallel", type=int, default=2)
    ap.add_argument("--no-self-check", action="store_true")
    ap.add_argument("--lie", type=int, default=0,
                    help="run N iterations with a VFS that lies about fsync")
    ap.add_argument("--keep", action="store_true", help="keep the work directory")
    ap.add_argument("--verbose", action="store_true", help="a line per iteration")
    args = ap.parse_args()
    for prog in (DAEMON, CRASHD):
        if not os.access(prog, os.X_OK):
            print("crash: %s is missing (make %s)" % (prog, os.path.relpath(prog, ROOT)))
            print("crash: 0 passed, 1 failed, 0 skipped")
            return 1
    t0 = time.time()
    tmp = tempfile.mkdtemp(prefix="lk-crash-")
    base, model = prepare(tmp)
    per_op = calibrate(tmp, base, model, args.seed)
    print("crash: %d iterations, seed %d; a write causes %.1f file writes and syncs"
          % (args.iterations, args.seed, per_op), flush=True)
    report = Report("crash")

    if not args.no_self_check:
        # The lying VFS: nothing the scenario wrote survives the crash, which lands late
        # (another scenario if one had no acknowledged write to lose).
        for k in range(5):
            p = plan(args.seed, -100 - k, per_op)
            p["at"], p["term"] = max(2, int(p["ops"] * per_op * 3 / 4)), False
            res = iteration(tmp, base, model, -100 - k, p, lie="none")
            shutil.rmtree(res["work"], ignore_errors=True)
            if res["acked"]:
                break
        if res["error"] and res["acked"]:
            report.ok("self-check: with xSync a no-op the test fails (%s)" % res["error"][:100])
        else:
            report.bad("self-check", "a VFS that loses synced writes went unnoticed "
                       "(%d writes acknowledged)" % res["acked"])

    if args.lie:
        caught = losing = 0
        for k in range(args.lie):
            p = plan(args.seed, -200 - k, per_op)
            res = iteration(tmp, base, model, -200 - k, p, lie="random")
            caught += bool(res["error"])
            losing += res["acked"] > 0
            print("lie %d: %d acknowledged, %s" % (k, res["acked"],
                                                  (res["error"] or "passed")[:150]))
            shutil.rmtree(res["work"], ignore_errors=True)
        print("crash: the lying VFS was caught in %d of %d iterations (%d had acknowledged"
              " writes to lose)" % (caught, args.lie, losing))

    kinds = {}
    acked = verified = 0
    vfs = {"pending": 0, "applied": 0, "dropped": 0, "torn": 0, "reordered": 0}
    failures = []
    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.parallel)) as ex:
        futs = [ex.submit(iteration, tmp, base, model, i, plan(args.seed, i, per_op))
                for i in range(args.iterations)]
        for f in futs:
            res = f.result()
            done += 1
            kinds[res["kind"]] = kinds.get(res["kind"], 0) + 1
            acked += res["acked"]
            verified += res["verified"]
            for k in vfs:
                vfs[k] += int(res["report"].get(k, 0))
            if res["error"]:
                failures.append(res)
                report.bad("iteration %d (crash at event %s, %s)"
                           % (res["i"], res["report"].get("event", "-"), res["kind"]),
                           "%s\n     (kept in %s)" % (res["error"], res["work"]))
            else:
                report.passed += 1
            if args.verbose:
                rep = res["report"]
                print("  %d: %s at event %s of %s, %d acknowledged; pending %s, applied %s,"
                      " torn %s" % (res["i"], res["kind"], rep.get("event", "-"),
                                    rep.get("file", "-"), res["acked"], rep.get("pending", 0),
                                    rep.get("applied", 0), rep.get("torn", 0)), flush=True)
            if done % 100 == 0 or done == args.iterations:
                print("crash: %d/%d iterations, %d failed, %.0f s" % (
                    done, args.iterations, len(failures), time.time() - t0), flush=True)
    crashed = sum(n for k, n in kinds.items() if k != "none")
    print("crash: %d crashes (%s), %d killed -9 or stopped without one; %d writes "
          "acknowledged, %d verified; unsynced writes at the crashes: %d, of which %d "
          "applied (%d out of order, %d torn) and %d dropped; %.0f s" % (
              crashed, ", ".join("%d %s" % (n, k) for k, n in sorted(kinds.items())
                                 if k != "none"),
              kinds.get("none", 0), acked, verified, vfs["pending"], vfs["applied"],
              vfs["reordered"], vfs["torn"], vfs["dropped"], time.time() - t0))
    return report.finish(tmp, args.keep or bool(failures))


if __name__ == "__main__":
    sys.exit(main())
