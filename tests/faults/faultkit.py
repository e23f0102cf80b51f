"""What the fault-test drivers (crash.py, inject.py, kill9.py) share: the repository's
paths, the port a starting linkaged announces, stopping it, and the report of
tests/report.py."""
import os
import re
import select
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("BUILD", "build")
SHARED = os.environ.get("LK_SHARED") or os.path.join(ROOT, "..", "shared")
SATYR = os.path.join(SHARED, "characters", "satyr-leg.json")

sys.path.insert(0, os.path.join(ROOT, "tests"))
from report import Report  # noqa: E402,F401  (re-exported for the drivers)


def listening_line(proc, timeout):
    """Read the daemon's first stdout line ("listening on http://ADDR:PORT") for up to
    `timeout` seconds, stopping early if the process ends; (port or None, the bytes read)."""
    line = b""
    deadline = time.time() + timeout
    while not line.endswith(b"\n") and time.time() < deadline:
        r, _, _ = select.select([proc.stdout], [], [], 0.2)
        if r:
            ch = proc.stdout.read1(256)
            if not ch:
                break
            line += ch
        elif proc.poll() is not None:
            break
    m = re.search(rb":(\d+)\n$", line)
    return (int(m.group(1)) if m else None), line


def terminate(proc, timeout):
    """SIGTERM, then SIGKILL after `timeout` seconds; the exit status. Closes its stdout."""
    proc.send_signal(signal.SIGTERM)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        rc = proc.wait()
    proc.stdout.close()
    return rc
