"""The port a starting linkaged announces: shared by the fault-test drivers."""
import re
import select
import time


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
