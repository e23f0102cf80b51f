#!/usr/bin/env python3
"""Fill a fresh linkaged for the HTTP benchmarks and writes the Lua globals wrk scripts use.

populate.py PORT ASSEMBLY OUT.lua [--shared N] [--owned]

Signs up 64 users (they share one team as editors, one project), creates N shared designs
of ASSEMBLY owned by the first user and, with --owned, one more design per user, and
writes to OUT.lua:
    tokens = {"lks_...", ...}                  the 64 session tokens
    reads  = {"ID", ...}                       the shared designs
    writes = {{id="ID",root="STEP",version=V,user=K}, ...}   the per-user designs
and, with --owned, the per-user designs' ids to OUT.lua.writes (one line).
"""
import json
import sys
import urllib.request


def main():
    port, assembly_path, out = sys.argv[1:4]
    shared = int(sys.argv[sys.argv.index("--shared") + 1]) if "--shared" in sys.argv else 1
    owned = "--owned" in sys.argv

    def call(method, path, body=None, token=None):
        req = urllib.request.Request("http://127.0.0.1:%s%s" % (port, path), method=method,
                                     data=json.dumps(body).encode() if body is not None else None)
        req.add_header("Content-Type", "application/json")
        if token:
            req.add_header("Authorization", "Bearer " + token)
        with urllib.request.urlopen(req) as r:
            return json.loads(r.read() or b"{}")

    assembly = json.load(open(assembly_path))
    tokens = []
    for i in range(64):
        e = "bench%d@example.com" % i
        call("POST", "/api/v1/users", {"email": e, "password": "benchmark pass", "name": "b"})
        tokens.append(call("POST", "/api/v1/sessions",
                           {"email": e, "password": "benchmark pass"})["token"])
    t = call("POST", "/api/v1/teams", {"name": "bench"}, tokens[0])["team"]["id"]
    for i in range(1, 64):
        call("POST", "/api/v1/teams/%s/members" % t,
             {"email": "bench%d@example.com" % i, "role": "editor"}, tokens[0])
    p = call("POST", "/api/v1/teams/%s/projects" % t, {"name": "p"}, tokens[0])["project"]["id"]

    def design(name, token):
        return call("POST", "/api/v1/projects/%s/designs" % p,
                    {"name": name, "assembly": assembly}, token)["design"]

    reads = [design("shared %d" % i, tokens[0])["id"] for i in range(shared)]
    writes = [design("own %d" % i, tokens[i]) for i in range(64)] if owned else []
    with open(out, "w") as f:
        f.write("tokens = {%s}\n" % ",".join('"%s"' % x for x in tokens))
        f.write("reads = {%s}\n" % ",".join('"%s"' % x for x in reads))
        f.write("writes = {%s}\n" % ",".join('{id="%s",root="%s",version=%d,user=%d}'
                                              % (w["id"], w["step"], w["version"], i + 1)
                                              for i, w in enumerate(writes)))
    if owned:
        with open(out + ".writes", "w") as f:
            f.write(" ".join(w["id"] for w in writes) + "\n")


if __name__ == "__main__":
    main()
