#!/usr/bin/env python3
"""Fault test: kill -9 the daemon at random moments during a mix of commits and running
optimization jobs, restart it each time, and check that

  - PRAGMA integrity_check says ok after every restart;
  - every commit the client was told succeeded (2xx) is in the database;
  - at least one kill landed while a job was running: after the kill, the database (which
    the dead daemon can no longer change) shows a job in state 'running';
  - no job is lost or run twice (every job ends 'done' with exactly one result step);
  - every job's result is bit-identical to an uninterrupted run with the same seed,
    computed independently by `linkage optimize` on the job's step.

The kills come at random moments, except that until one of them has found a job running,
each waits for the database to show a job past its first generation.

Usage: kill9.py [--kills N] [--jobs J] [--evals E] [--seed S]; prints
"faults: N passed, N failed, 0 skipped". Deterministic for a seed except for the kill moments'
interaction with the OS scheduler.
"""
import argparse
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from faultkit import BUILD, ROOT, SATYR, Report, listening_line, terminate

DAEMON = os.path.join(ROOT, BUILD, "linkaged")
LINKAGE = os.path.join(ROOT, BUILD, "linkage")


class Daemon:
    def __init__(self, tmp):
        self.tmp = tmp
        self.db = os.path.join(tmp, "db", "l.db")
        self.proc = None
        self.port = None

    def start(self):
        log = open(os.path.join(self.tmp, "stderr.log"), "a")
        self.proc = subprocess.Popen(
            [DAEMON, "--port", "0", "--db", self.db, "--web", os.path.join(ROOT, "web"),
             "--migrations", os.path.join(ROOT, "migrations"), "--workers", "1"],
            stdout=subprocess.PIPE, stderr=log)
        self.port, line = listening_line(self.proc, 20)
        if self.port is None:
            raise RuntimeError("daemon did not start: %r" % line)

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.proc.stdout.close()
        self.proc = None

    def stop(self):
        if self.proc:
            terminate(self.proc, 30)
            self.proc = None


def call(d, method, path, body=None, token=None, timeout=30):
    req = urllib.request.Request("http://127.0.0.1:%d%s" % (d.port, path), method=method,
                                 data=json.dumps(body).encode() if body is not None else None)
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", "Bearer " + token)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, json.loads(r.read() or b"{}")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


# Jobs the daemon was running, with the evaluations of their last checkpoint.
RUNNING_SQL = ("SELECT id, json_extract(progress, '$.evaluations') FROM jobs "
               "WHERE state = 'running' ORDER BY id")


def wait_for_running_job(db, timeout):
    """Return once the database shows a job running past its first generation (or after
    `timeout` seconds, or when no job is left queued or running)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            con = sqlite3.connect("file:%s?mode=ro" % db, uri=True, timeout=5)
            running = [e for _, e in con.execute(RUNNING_SQL).fetchall() if e]
            left = con.execute("SELECT count(*) FROM jobs WHERE state IN "
                               "('queued', 'running')").fetchone()[0]
            con.close()
            if running or not left:
                return
        except sqlite3.Error:
            pass
        time.sleep(0.02)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=6)
    ap.add_argument("--evals", type=int, default=400)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rnd = random.Random(args.seed)
    tmp = tempfile.mkdtemp(prefix="lk-faults-")
    d = Daemon(tmp)
    report = Report("faults")
    ok, bad = report.ok, report.bad

    d.start()
    _, r = call(d, "POST", "/api/v1/users", {"email": "f@example.com", "password": "faults pass",
                                             "name": "f"})
    _, r = call(d, "POST", "/api/v1/sessions", {"email": "f@example.com",
                                                "password": "faults pass"})
    token = r["token"]
    _, r = call(d, "POST", "/api/v1/teams", {"name": "F"}, token)
    team = r["team"]["id"]
    _, r = call(d, "POST", "/api/v1/teams/%s/projects" % team, {"name": "P"}, token)
    project = r["project"]["id"]
    satyr = json.load(open(SATYR))
    # One design with a motor replaced: jobs optimize it; commits go to another design.
    _, r = call(d, "POST", "/api/v1/projects/%s/designs" % project,
                {"name": "jobs", "assembly": satyr}, token)
    jd = r["design"]
    _, c = call(d, "POST", "/api/v1/designs/%s/candidates" % jd["id"],
                {"motor": "thigh-joint", "count": 2}, token)
    pick = [x["index"] for x in c["candidates"] if x["valid"]][0]
    st, r = call(d, "POST", "/api/v1/designs/%s/steps" % jd["id"],
                 {"version": jd["version"], "candidate": pick}, token)
    job_step = r["design"]["step"]
    _, r = call(d, "POST", "/api/v1/projects/%s/designs" % project,
                {"name": "commits", "assembly": satyr}, token)
    cd = r["design"]
    jobs = []
    for k in range(args.jobs):
        st, r = call(d, "POST", "/api/v1/designs/%s/optimize" % jd["id"],
                     {"evals": args.evals, "seed": 100 + k}, token)
        jobs.append(r["job"]["id"])

    acked = []  # step ids the client was told were committed
    stop = threading.Event()

    def committer():
        while not stop.is_set():
            try:
                st, r = call(d, "GET", "/api/v1/designs/%s" % cd["id"], token=token, timeout=5)
                if st != 200:
                    time.sleep(0.05)
                    continue
                des = r["design"]
                if des["motors_remaining"]:
                    m = des["motors_remaining"][0]
                    st, c = call(d, "POST", "/api/v1/designs/%s/candidates" % cd["id"],
                                 {"motor": m, "count": 2}, token, timeout=10)
                    if st != 200:
                        continue
                    valid = [x["index"] for x in c["candidates"] if x["valid"]]
                    if not valid:
                        continue
                    st, r = call(d, "POST", "/api/v1/designs/%s/steps" % cd["id"],
                                 {"version": des["version"], "candidate": valid[0]}, token,
                                 timeout=10)
                else:
                    st, r = call(d, "POST", "/api/v1/designs/%s/checkout" % cd["id"],
                                 {"version": des["version"], "step": cd["step"]}, token,
                                 timeout=10)
                if st == 201:
                    acked.append(int(r["design"]["step"]))
            except Exception:  # connection refused or reset while the daemon is down
                time.sleep(0.05)

    th = threading.Thread(target=committer, daemon=True)
    th.start()
    hits = []  # (kill, job, evaluations) for each kill that found a job running
    for k in range(args.kills):
        if hits:
            time.sleep(rnd.uniform(0.2, 1.5))
        else:
            # Until one has, a kill waits for a job that has run a generation.
            wait_for_running_job(d.db, 60)
        d.kill9()
        # The daemon is dead: what the database says now is what the kill interrupted.
        try:
            con = sqlite3.connect(d.db)
            res = con.execute("PRAGMA integrity_check").fetchone()[0]
            running = con.execute(RUNNING_SQL).fetchall()
            con.close()
        except sqlite3.Error as e:
            res, running = str(e), []
        hits += [(k + 1, j, e or 0) for j, e in running]
        if res == "ok":
            ok("integrity after kill %d" % (k + 1))
        else:
            bad("integrity after kill %d" % (k + 1), res)
        d.start()
    stop.set()
    th.join(timeout=30)
    landed = sorted({h[0] for h in hits})
    what = ", ".join("kill %d: job %s at %s evaluations" % h for h in hits)
    if landed:
        ok("%d of %d kills landed while a job was running (%s)" % (len(landed), args.kills, what))
    else:
        bad("a kill while a job runs", "none of %d kills found a job in state running in the "
            "database" % args.kills)
    # Every acknowledged commit is there.
    _, r = call(d, "GET", "/api/v1/designs/%s/steps" % cd["id"], token=token)
    have = {int(s["id"]) for s in r["steps"]}
    lost = [s for s in acked if s not in have]
    if acked and not lost:
        ok("%d acknowledged commits all present" % len(acked))
    else:
        bad("acknowledged commits", "lost %r of %d" % (lost, len(acked)))
    # Every job finishes once.
    deadline = time.time() + 60 + args.jobs * args.evals / 100.0
    states = {}
    while time.time() < deadline:
        states = {j: call(d, "GET", "/api/v1/jobs/%s" % j, token=token)[1]["job"] for j in jobs}
        if all(s["state"] in ("done", "failed", "cancelled") for s in states.values()):
            break
        time.sleep(0.5)
    done = [j for j, s in states.items() if s["state"] == "done"]
    if len(done) == len(jobs):
        ok("%d of %d jobs done" % (len(done), len(jobs)))
    else:
        bad("jobs done", {j: s["state"] for j, s in states.items()})
    con = sqlite3.connect(d.db)
    counts = dict(con.execute(
        "SELECT json_extract(summary, '$.job'), COUNT(*) FROM steps WHERE kind = 'optimize'"
        " GROUP BY 1").fetchall())
    con.close()
    twice = {j: n for j, n in counts.items() if n != 1}
    if not twice and len(counts) == len(done):
        ok("no job ran twice (one result step each)")
    else:
        bad("one result each", "counts %r" % counts)
    # Each result equals an uninterrupted run of the CLI with the same seed.
    _, step_doc = call(d, "GET", "/api/v1/designs/%s/export?format=json&step=%s"
                       % (jd["id"], job_step), token=token)
    src = os.path.join(tmp, "step.json")
    json.dump(step_doc, open(src, "w"))
    same = 0
    for k, j in enumerate(jobs):
        s = states[j]
        if s["state"] != "done":
            continue
        out = os.path.join(tmp, "ref-%s.json" % j)
        subprocess.run([LINKAGE, "optimize", src, "--evals", str(args.evals), "--seed",
                        str(100 + k), "-o", out], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        ref = json.load(open(out))
        _, got = call(d, "GET", "/api/v1/designs/%s/export?format=json&step=%s"
                      % (jd["id"], s["result_step"]), token=token)
        pins = lambda a: [(p["id"], p["qa"], p["qb"]) for p in a["pins"]]
        if pins(ref) == pins(got):
            same += 1
        else:
            bad("job %s result" % j, "differs from the uninterrupted CLI run")
    if same == len(done) and done:
        ok("%d results bit-identical to uninterrupted runs" % same)
    d.stop()
    return report.finish(tmp)


if __name__ == "__main__":
    sys.exit(main())
