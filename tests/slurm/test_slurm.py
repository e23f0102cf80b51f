#!/usr/bin/env python3
"""The Slurm executor against a real single-node Slurm, which tests/slurm/run.sh starts
(munged, slurmctld, slurmd; partition "lktest"). Each test drives the real daemon
(`--executor slurm` on a loopback port) through its API and compares with the local
executor (a second daemon, the same design built the same way, the same seed).

`python3 tests/slurm/test_slurm.py [FILTER...]` runs the tests whose names contain a
filter and closes with "slurm: N passed, N failed". BUILD (default "build") names the
build directory. The daemon, client and design helpers come from tests/http/test_api.py.
"""

import hashlib
import os
import re
import socket
import sqlite3
import subprocess
import sys
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "http"))
import test_api as T  # noqa: E402 - the HTTP suite's helpers; its tests do not run

LINKAGE = os.path.join(T.ROOT, T.BUILD, "linkage")
PARTITION = "lktest"
# Batch run logs go to the scratch folder: SBATCH_OUTPUT in the daemon's environment
# overrides the generated script's #SBATCH --output, as docs/DEPLOY.md says.
LOGS = os.environ.get("LK_SLURM_DIR") or T.TMP
TESTS = []
DAEMONS = []
Fail, check, eq, expect = T.Fail, T.check, T.eq, T.expect


def test(fn):
    TESTS.append(fn)
    return fn


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def slurm_daemon(name, port=None, db=None, extra=()):
    args = ["--executor", "slurm", "--slurm-partition", PARTITION, "--slurm-linkage",
            LINKAGE, "--slurm-poll", "1"] + list(extra)
    if port:
        args += ["--port", str(port)]
    d = T.Daemon(name, db=db, args=args,
                 env={"SBATCH_OUTPUT": os.path.join(LOGS, "linkage-job-%j.log")}).start()
    DAEMONS.append(d)
    return d


def batch_log(slurm_id):
    with open(os.path.join(LOGS, "linkage-job-%s.log" % slurm_id), errors="replace") as f:
        return f.read()


def local_daemon(name):
    d = T.Daemon(name, args=["--workers", "1"]).start()
    DAEMONS.append(d)
    return d


class Session:
    """A user with a team and a project on daemon `d`."""

    def __init__(self, d, tag):
        anon = d.client()
        self.email, _ = T.sign_up(anon, tag)
        self.c = d.client(T.sign_in(anon, self.email))
        team = expect(self.c.post("/api/v1/teams", {"name": tag}), 201).json["team"]["id"]
        self.project = expect(self.c.post("/api/v1/teams/%s/projects" % team, {"name": "P"}),
                              201).json["project"]["id"]

    def queue(self, evals, seed, motors=3):
        did = T.finished_design(self.c, self.project, motors=motors)
        r = expect(self.c.post("/api/v1/designs/%s/optimize" % did,
                               {"evals": evals, "seed": seed}), 202)
        return did, r.json["job"]["id"]

    def job(self, job):
        return expect(self.c.get("/api/v1/jobs/" + job), 200).json["job"]

    def result(self, did, j):
        return T.result_assembly(self.c, did, j["result_step"])


def pins(a):
    return [(p["id"], p["qa"], p["qb"]) for p in a["pins"]]


def squeue_state(slurm_id):
    p = subprocess.run(["squeue", "-h", "-j", str(slurm_id), "-o", "%T"],
                       capture_output=True, text=True, timeout=30)
    return p.stdout.strip() if p.returncode == 0 else ""


def wait_for(what, fn, timeout=60, every=0.1):
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(every)
    raise Fail("%s: not within %ss" % (what, timeout))


def job_token(slurm_id):
    """The job-run token in the batch script slurmctld keeps for `slurm_id`."""
    p = subprocess.run(["scontrol", "write", "batch_script", str(slurm_id), "-"],
                       capture_output=True, text=True, timeout=30)
    m = re.search(r"^LINKAGE_JOB_TOKEN=(lkj_[A-Za-z0-9_-]{43}); export LINKAGE_JOB_TOKEN$",
                  p.stdout, re.M)
    check(m, "no token in the batch script of %s: %r %r" % (slurm_id, p.stdout, p.stderr))
    return m.group(1), p.stdout


def db_row(d, job, cols):
    con = sqlite3.connect(d.db)
    try:
        return con.execute("SELECT %s FROM jobs WHERE id = ?" % cols, (int(job),)).fetchone()
    finally:
        con.close()


# Reference results of the local executor, by (evals, seed), computed once.
LOCAL = {}


def local_result(evals, seed):
    if (evals, seed) not in LOCAL:
        d = local_daemon("local-%d-%d" % (evals, seed))
        s = Session(d, "local")
        did, job = s.queue(evals, seed)
        j = T.wait_job(s.c, job, {"done", "failed"}, timeout=180)
        eq(j["state"], "done", "local job (%s)" % j.get("error"))
        LOCAL[(evals, seed)] = (j, s.result(did, j))
        d.stop()
    return LOCAL[(evals, seed)]


# ---------------------------------------------------------------------------------------
# Tests
# ---------------------------------------------------------------------------------------

@test
def flags_and_job_run_usage():
    p = subprocess.run([T.DAEMON, "--help"], capture_output=True, text=True, timeout=10)
    for word in ("--executor", "LINKAGED_EXECUTOR", "--slurm-partition",
                 "LINKAGED_SLURM_PARTITION", "--slurm-api-url", "LINKAGED_SLURM_API_URL",
                 "--slurm-sbatch", "LINKAGED_SLURM_SBATCH"):
        check(word in p.stdout, "linkaged --help does not mention " + word)
    for args in (["--executor", "pbs"], ["--executor", "slurm", "--slurm-sbatch", "/nope"],
                 ["--executor", "slurm", "--slurm-api-url", "https://x"]):
        p = subprocess.run([T.DAEMON] + args, capture_output=True, text=True, timeout=10)
        eq(p.returncode, 2, "exit status of %s (%s)" % (args, p.stderr.strip()))
    p = subprocess.run([LINKAGE, "job-run", "--help"], capture_output=True, text=True,
                       timeout=10)
    eq(p.returncode, 0, "linkage job-run --help")
    p = subprocess.run([LINKAGE, "job-run", "--api", "http://127.0.0.1:1", "--job", "1",
                        "--token", "lkj_x", "--retry-for", "0"],
                       capture_output=True, text=True, timeout=30)
    eq(p.returncode, 3, "job-run against nothing: %s" % p.stderr.strip())


@test
def slurm_job_matches_the_local_executor():
    evals, seed = 1500, 9
    d = slurm_daemon("slurm-a")
    s = Session(d, "slurm")
    did, job = s.queue(evals, seed)
    before = expect(s.c.get("/api/v1/designs/" + did), 200).json["design"]
    j = wait_for("a Slurm job id", lambda: s.job(job).get("slurm"), timeout=30)
    slurm_id = j["job"]
    j = T.wait_job(s.c, job, {"done", "failed", "cancelled"}, timeout=180)
    eq(j["state"], "done", "job end state (%s)" % j.get("error"))
    eq(j["slurm"]["job"], slurm_id, "one batch run")
    eq(j["slurm"]["failures"], 0, "no failures")
    check(j["progress"]["evaluations"] >= evals, "budget spent: %r" % j["progress"])
    steps = {x["id"]: x for x in expect(s.c.get("/api/v1/designs/%s/steps" % did),
                                        200).json["steps"]}
    res = steps[j["result_step"]]
    eq(res["kind"], "optimize", "result step kind")
    eq(res["parent"], before["step"], "result parent is the job's step")
    eq(res["summary"].get("executor"), "slurm", "summary executor")
    eq(res["summary"].get("slurm_job"), int(slurm_id), "summary slurm_job")
    after = expect(s.c.get("/api/v1/designs/" + did), 200).json["design"]
    eq(after["step"], j["result_step"], "the result became current")
    eq(after["version"], before["version"] + 1, "the result bumped the version")
    ref_job, ref = local_result(evals, seed)
    eq(j["progress"]["evaluations"], ref_job["progress"]["evaluations"], "evaluations")
    eq(pins(s.result(did, j)), pins(ref), "pins of the result, bit for bit")
    eq(db_row(d, job, "runner_hash"), (None,), "the job-run token is revoked")
    check("submitted to Slurm as job %s" % slurm_id in d.stderr(), "submission log")
    log = batch_log(slurm_id)
    check("done: step" in log and "from the start" in log, "batch run log: %r" % log[-500:])
    d.stop()


@test
def job_token_is_scoped_and_revoked_pause_resume_cancel():
    d = slurm_daemon("slurm-b")
    s = Session(d, "scope")
    did, job = s.queue(10000000, 2, motors=1)
    _, other = s.queue(10000000, 3, motors=1)
    j = wait_for("progress", lambda: (lambda x: x if x.get("slurm") and
                                      x["progress"].get("generation", 0) >= 2 else None)
                 (s.job(job)), timeout=60)
    slurm_id = j["slurm"]["job"]
    # The daemon learns the state from its next squeue poll, which may come after the
    # first progress posts.
    j = wait_for("squeue RUNNING", lambda: (lambda x: x if x.get("slurm", {}).get("state") ==
                                            "RUNNING" else None)(s.job(job)), timeout=60)
    eq(j["slurm"]["state"], "RUNNING", "squeue state in the job")
    token, script = job_token(slurm_id)
    check("#SBATCH --partition=%s" % PARTITION in script, "partition in the script")
    check(re.search(r"^exec '%s' job-run --api 'http://127\.0\.0\.1:%d' --job %s$"
                    % (re.escape(LINKAGE), d.port, job), script, re.M),
          "the job-run line: %r" % script)
    # The token is in the batch run's environment, not on its command line.
    runs = []
    for pid in os.listdir("/proc"):
        try:
            with open("/proc/%s/cmdline" % pid, "rb") as f:
                argv = f.read().split(b"\0")
        except OSError:
            continue
        if b"job-run" in argv and str(job).encode() in argv:
            runs.append(argv)
            check(token.encode() not in b" ".join(argv), "the token is on a command line")
    check(runs, "no job-run process found")
    # Only the SHA-256 is stored.
    eq(db_row(d, job, "runner_hash")[0], hashlib.sha256(token.encode()).digest(),
       "stored hash")
    for f in (d.db, d.db + "-wal"):
        if os.path.exists(f):
            with open(f, "rb") as fh:
                check(token.encode() not in fh.read(), "the token itself is in " + f)
    tc = d.client(token)
    spec = expect(tc.get("/api/v1/jobs/%s/spec" % job), 200).json
    for k in ("lease", "evals", "seed", "assembly", "checkpoint", "step"):
        check(k in spec, "spec lacks " + k)
    eq(spec["evals"], 10000000, "spec evals")
    check(isinstance(spec["checkpoint"], str) and spec["checkpoint"], "spec checkpoint")
    # Scoped: not another job's routes, not the user routes, not a stale lease.
    expect(tc.get("/api/v1/jobs/%s/spec" % other), 401, "invalid_token")
    expect(tc.get("/api/v1/me"), 401)
    expect(tc.get("/api/v1/jobs/" + job), 401)
    expect(s.c.get("/api/v1/jobs/%s/spec" % job), 401, "invalid_token")
    expect(tc.post("/api/v1/jobs/%s/progress" % job,
                   {"lease": spec["lease"] - 1, "progress": {}, "checkpoint": ""}), 409,
           "lease_lost")
    expect(tc.post("/api/v1/jobs/%s/result" % job, {"lease": spec["lease"]}), 422,
           "invalid_field")
    # Pause: the batch run is scancel'ed, the token revoked.
    expect(s.c.post("/api/v1/jobs/%s/pause" % job), 200)
    j = T.wait_job(s.c, job, {"paused"}, timeout=30)
    g = j["progress"]["generation"]
    wait_for("the paused run gone from squeue", lambda: squeue_state(slurm_id) == "",
             timeout=30)
    expect(tc.get("/api/v1/jobs/%s/spec" % job), 401, "invalid_token")
    eq(db_row(d, job, "runner_hash"), (None,), "token revoked on pause")
    # Resume: a new batch run from the checkpoint.
    expect(s.c.post("/api/v1/jobs/%s/resume" % job), 200)
    j = wait_for("resumed progress", lambda: (lambda x: x if x.get("slurm") and
                                              x["slurm"]["job"] != slurm_id and
                                              x["progress"].get("generation", 0) > g
                                              else None)(s.job(job)), timeout=60)
    check(j["progress"]["generation"] > g, "went on from generation %d: %r" % (g, j))
    second = j["slurm"]["job"]
    check("resumes after generation %d" % g in batch_log(second), "resumed from the checkpoint")
    # Cancel: scancel, cancelled, revoked.
    expect(s.c.post("/api/v1/jobs/%s/cancel" % job), 200)
    eq(T.wait_job(s.c, job, {"cancelled"}, timeout=30)["state"], "cancelled", "cancelled")
    if s.job(other)["state"] == "running":  # it may have converged already
        expect(s.c.post("/api/v1/jobs/%s/cancel" % other), 200)
    T.wait_job(s.c, other, {"cancelled", "done"}, timeout=30)
    wait_for("the cancelled run gone from squeue", lambda: squeue_state(second) == "",
             timeout=30)
    eq(db_row(d, job, "runner_hash"), (None,), "token revoked on cancel")
    check("cancelled (Slurm job %s cancelled)" % second in d.stderr(), "cancel log")
    d.stop()


@test
def scancel_behind_the_back_resumes_from_the_checkpoint():
    evals, seed = 3000, 5
    d = slurm_daemon("slurm-c")
    s = Session(d, "killed")
    did, job = s.queue(evals, seed)
    j = wait_for("generation 15", lambda: (lambda x: x if x.get("slurm") and
                                           x["progress"].get("generation", 0) >= 15
                                           else None)(s.job(job)), timeout=90, every=0.05)
    first = j["slurm"]["job"]
    subprocess.run(["scancel", str(first)], check=True, timeout=30)
    g = s.job(job)["progress"]["generation"]
    low = [g]

    def resubmitted():
        x = s.job(job)
        low[0] = min(low[0], x["progress"].get("generation", 0))
        return x if x.get("slurm") and x["slurm"]["job"] != first else None
    j = wait_for("a resubmission", resubmitted, timeout=60, every=0.05)
    second = j["slurm"]["job"]
    while j["state"] == "running":
        low[0] = min(low[0], j["progress"].get("generation", 0))
        time.sleep(0.05)
        j = s.job(job)
    eq(j["state"], "done", "job end (%s)" % j.get("error"))
    check(low[0] >= g, "progress went back from generation %d to %d" % (g, low[0]))
    eq(j["slurm"]["failures"], 0, "the dead run's count is reset by the progress after it")
    eq(j["slurm"]["job"], second, "the second run finished it")
    m = re.search(r"Slurm job %s ended without a result \(([^)]*)\); resubmitting from its "
                  r"checkpoint \(generation (\d+)\)" % first, d.stderr())
    check(m, "resubmission log")
    check("CANCELLED" in m.group(1), "the end state is reported: %r" % m.group(1))
    check(int(m.group(2)) >= g, "resubmitted from generation %s, killed at %d"
          % (m.group(2), g))
    check("resumes after generation %s" % m.group(2) in batch_log(second),
          "second run resumed")
    ref_job, ref = local_result(evals, seed)
    eq(j["progress"]["evaluations"], ref_job["progress"]["evaluations"], "evaluations")
    eq(pins(s.result(did, j)), pins(ref), "pins after the resubmission, bit for bit")
    d.stop()


@test
def a_restarted_daemon_adopts_its_batch_run():
    evals, seed = 1500, 9  # as in slurm_job_matches_the_local_executor
    port = free_port()
    d = slurm_daemon("slurm-d", port=port)
    s = Session(d, "restart")
    did, job = s.queue(evals, seed)
    j = wait_for("generation 5", lambda: (lambda x: x if x.get("slurm") and
                                          x["progress"].get("generation", 0) >= 5
                                          else None)(s.job(job)), timeout=60, every=0.05)
    slurm_id = j["slurm"]["job"]
    eq(d.stop(), 0, "daemon exit")
    check(squeue_state(slurm_id) in ("RUNNING", "COMPLETING", ""), "state after stop")
    eq(db_row(d, job, "state, lease_owner"), ("running", None), "lease given up, running")
    time.sleep(1)
    d2 = slurm_daemon("slurm-d2", port=port, db=d.db)
    s.c = d2.client(T.sign_in(d2.client(), s.email))
    j = T.wait_job(s.c, job, {"done", "failed", "cancelled"}, timeout=180)
    eq(j["state"], "done", "job end (%s)" % j.get("error"))
    # The batch run waited for the API (it does not run ahead of its last checkpoint
    # post) and the new daemon took it over instead of starting it again.
    check("adopted its Slurm job %s" % slurm_id in d2.stderr(), "adoption log")
    eq(j["slurm"]["job"], slurm_id, "the same batch run finished it")
    eq(j["slurm"]["failures"], 0, "no failure")
    check("resubmitting" not in d2.stderr(), "resubmitted after the restart")
    check("retrying" in batch_log(slurm_id), "the batch run retried while the API was down")
    ref_job, ref = local_result(evals, seed)
    eq(pins(s.result(did, j)), pins(ref), "pins after the restart, bit for bit")
    d2.stop()


def main(argv):
    filters = argv[1:]
    T.make_web()
    passed = failed = 0
    t0 = time.time()
    try:
        for fn in TESTS:
            if filters and not any(f in fn.__name__ for f in filters):
                continue
            start = time.time()
            try:
                fn()
                passed += 1
                print("ok   %-55s %6.2fs" % (fn.__name__, time.time() - start), flush=True)
            except Exception as e:  # noqa: BLE001 - a test's failure of any kind
                failed += 1
                detail = str(e) if isinstance(e, Fail) else traceback.format_exc()
                print("FAIL %s: %s" % (fn.__name__, detail), flush=True)
    finally:
        for d in DAEMONS:
            if d.proc:
                try:
                    d.stop()
                except Fail as e:
                    failed += 1
                    print("FAIL stopping %s: %s" % (d.name, e))
        # Sanitizer reports (BUILD=build-san) in the daemons' and the batch runs' logs.
        san = []
        for top in {T.TMP, LOGS}:
            for dirpath, _, names in os.walk(top):
                for n in names:
                    if n == "stderr.log" or n.startswith("linkage-job-"):
                        with open(os.path.join(dirpath, n), errors="replace") as f:
                            text = f.read()
                        if "Sanitizer" in text or "runtime error:" in text:
                            san.append(os.path.join(dirpath, n))
        if san:
            failed += 1
            print("FAIL sanitizer reports in: %s" % san)
        if failed == 0 and not os.environ.get("LK_KEEP"):
            T.shutil.rmtree(T.TMP, ignore_errors=True)
        else:
            print("(daemon logs kept in %s)" % T.TMP)
    t_all = os.environ.get("LK_SLURM_T0")
    print("(%.1fs of tests%s)" % (time.time() - t0, ", %ds with the cluster start"
                                  % (time.time() - int(t_all)) if t_all else ""))
    print("slurm: %d passed, %d failed, 0 skipped" % (passed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
