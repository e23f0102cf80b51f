#!/usr/bin/env python3
"""Seed corpora and dictionaries for the libFuzzer harnesses of tests/fuzz.

usage: make_corpus.py OUTDIR [SHARED]

Writes OUTDIR/<harness>/seed-* (existing seeds are overwritten, other files kept, so the
corpus libFuzzer grew in OUTDIR survives) and OUTDIR/<harness>.dict. SHARED (default
../shared next to the repository) holds characters/*.json and data/bvh/*.bvh.
Seeds: the example characters and the assembly fixtures (tests/data/assembly); small
slices of the BVH files (the whole hierarchy, a few frames, and one limb alone); one
request per route with the fake store's credentials (tests/fuzz/fake_backend.h), the
bodies of every route, and a few hostile ones (413, chunked, CSRF, traversal).
"""

import glob
import json
import os
import re
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

SESSION = "lks_fuzzsession"
API = "lkt_fuzzapitoken"
EMAIL = "fuzz@example.com"
PASSWORD = "correct horse"


def write(outdir, harness, name, data):
    d = os.path.join(outdir, harness)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, "seed-" + name), "wb") as f:
        f.write(data)


def dictionary(outdir, harness, words):
    with open(os.path.join(outdir, harness + ".dict"), "w") as f:
        for w in words:
            f.write('"%s"\n' % "".join(
                c if 0x20 <= ord(c) < 0x7f and c not in '"\\' else "\\x%02x" % ord(c)
                for c in w))


# --------------------------------------------------------------------------- assembly

def assembly_seeds(outdir, shared):
    files = sorted(glob.glob(os.path.join(shared, "characters", "*.json")))
    files += sorted(glob.glob(os.path.join(ROOT, "tests/data/assembly/**/*.json"),
                              recursive=True))
    chars = []
    for path in files:
        with open(path, "rb") as f:
            data = f.read()
        rel = os.path.relpath(path, ROOT if path.startswith(ROOT) else shared)
        name = re.sub(r"[^A-Za-z0-9.-]+", "_", rel)
        write(outdir, "fuzz_assembly", name, data)
        if path.startswith(shared):
            chars.append((name, data))
    dictionary(outdir, "fuzz_assembly", [
        '"format"', '"linkage-assembly"', '"version"', '"samples"', '"components"',
        '"pins"', '"motors"', '"markers"', '"driver"', '"target"', '"id"', '"state"',
        '"role"', '"fixed"', '"segment"', '"outline"', '"optimize"', '"a"', '"b"',
        '"qa"', '"qb"', '"pin"', '"angles"', '"speed"', '"offset"', '"component"',
        '"q"', '"characteristic_length"', '"states"', '"name"', '"units"', '"body"',
        '"bone"', '"link"', '"auxiliary"', 'true', 'false', 'null', '1e308', '-0',
        '1e-320', '9223372036854775807', '\\u0000', '[0,0,0]', '[0,0]'])
    return chars


# --------------------------------------------------------------------------- BVH

def bvh_slice(text, frames):
    head, _, motion = text.partition("MOTION")
    lines = [l for l in motion.splitlines() if l.strip()]
    data = lines[2:2 + frames]
    return "%sMOTION\nFrames: %d\n%s\n%s\n" % (head, len(data), lines[1], "\n".join(data))


def bvh_parse(text):
    """The hierarchy as nodes {name, kind, offset, channels, children, col}."""
    head = text.split("MOTION")[0].split()
    pos, col = 1, 0
    nodes = []

    def node(kind, name):
        nonlocal pos, col
        n = {"kind": kind, "name": name, "offset": [], "channels": [], "children": [],
             "col": col}
        assert head[pos] == "{"
        pos += 1
        while head[pos] != "}":
            t = head[pos]
            if t == "OFFSET":
                n["offset"] = head[pos + 1:pos + 4]
                pos += 4
            elif t == "CHANNELS":
                k = int(head[pos + 1])
                n["channels"] = head[pos + 2:pos + 2 + k]
                n["col"] = col
                col += k
                pos += 2 + k
            elif t == "JOINT":
                pos += 2
                n["children"].append(node("JOINT", head[pos - 1]))
            elif t == "End":
                pos += 2
                n["children"].append(node("End Site", ""))
            else:
                raise ValueError(t)
        pos += 1
        nodes.append(n)
        return n

    assert head[0] == "HIERARCHY" and head[pos] == "ROOT"
    pos += 2
    return node("ROOT", head[pos - 1])


def bvh_limb(text, frames, branch):
    """The root and one chain below it (child `branch` at the first fork, first
    children elsewhere), with only their channel columns: a file of a few KiB."""
    root = bvh_parse(text)
    chain, n, branched = [], root, False
    while n is not None:
        chain.append(n)
        kids = n["children"]
        if len(kids) > 1 and not branched:
            branched = True
            n = kids[branch % len(kids)]
        else:
            n = kids[0] if kids else None
    out, cols = ["HIERARCHY"], []
    for depth, n in enumerate(chain):
        ind = "  " * depth
        out.append(ind + (n["kind"] + " " + n["name"]).strip())
        out.append(ind + "{")
        out.append(ind + "  OFFSET " + " ".join(n["offset"]))
        if n["channels"]:
            out.append(ind + "  CHANNELS %d %s" % (len(n["channels"]),
                                                   " ".join(n["channels"])))
            cols += range(n["col"], n["col"] + len(n["channels"]))
    for depth in reversed(range(len(chain))):
        out.append("  " * depth + "}")
    lines = [l for l in text.split("MOTION")[1].splitlines() if l.strip()]
    rows = [l.split() for l in lines[2:2 + frames]]
    out += ["MOTION", "Frames: %d" % len(rows), lines[1].strip()]
    out += [" ".join(r[c] for c in cols) for r in rows]
    return "\n".join(out) + "\n"


def bvh_seeds(outdir, shared):
    paths = sorted(glob.glob(os.path.join(shared, "data", "bvh", "*.bvh")))
    if not paths:
        sys.exit("make_corpus: no %s/data/bvh/*.bvh for the fuzz_bvh corpus (set LK_SHARED)"
                 % shared)
    for path in paths:
        with open(path, errors="replace") as f:
            text = f.read()
        base = os.path.basename(path)[:-4]
        # The whole hierarchy with one frame, and single limbs with enough frames for
        # the importer's cycle search (12 at least).
        write(outdir, "fuzz_bvh", "%s-1" % base, bvh_slice(text, 1))
        for branch in range(3):
            write(outdir, "fuzz_bvh", "%s-limb%d" % (base, branch),
                  bvh_limb(text, 30, branch))
    import math
    # A small hand-written arm (an explicit, cyclic motion), CRLF line ends.
    rows = []
    for k in range(24):
        a = 40 * math.sin(2 * math.pi * k / 12)
        rows.append("0 0 0 0 0 %.3f 0 0 %.3f 0 0 %.3f" % (a, a / 2, -a / 3))
    arm = ("HIERARCHY\r\nROOT Shoulder\r\n{\r\n OFFSET 0 0 0\r\n CHANNELS 6 Xposition "
           "Yposition Zposition Zrotation Xrotation Yrotation\r\n JOINT Elbow\r\n {\r\n"
           "  OFFSET 0 -10 0\r\n  CHANNELS 3 Zrotation Xrotation Yrotation\r\n  JOINT Wrist"
           "\r\n  {\r\n   OFFSET 0 -8 0\r\n   CHANNELS 3 Zrotation Xrotation Yrotation\r\n"
           "   End Site\r\n   {\r\n    OFFSET 0 -3 0\r\n   }\r\n  }\r\n }\r\n}\r\nMOTION\r\n"
           "Frames: 24\r\nFrame Time: 0.0333\r\n" + "\r\n".join(rows) + "\r\n")
    write(outdir, "fuzz_bvh", "arm-crlf", arm)
    dictionary(outdir, "fuzz_bvh", [
        "HIERARCHY", "ROOT", "JOINT", "End Site", "OFFSET", "CHANNELS", "{", "}",
        "Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation",
        "MOTION", "Frames:", "Frame Time:", "\r\n", "1e308", "nan", "inf", "-0",
        "0x10", "CHANNELS 0", "CHANNELS 6"])


# --------------------------------------------------------------------------- HTTP

def routes():
    """(method, pattern, schema fields) from server/http/http_routes.c."""
    src = open(os.path.join(ROOT, "server/http/http_routes.c")).read()
    schemas = {}
    for m in re.finditer(r"SCHEMA\((\w+),\s*\"\w+\",(.*?)\);", src, re.S):
        schemas[m.group(1)] = re.findall(r"\{\"(\w+)\", HTTP_F_(\w+), (\d)", m.group(2))
    out = []
    for m in re.finditer(r"\{HTTP_(GET|POST|PATCH|DELETE|PUT), \"([^\"]+)\",\s*\w+,\s*"
                         r"[^,]+,\s*HTTP_AUTH_\w+,\s*(NULL|&\w+)", src):
        body = None if m.group(3) == "NULL" else schemas.get(m.group(3)[1:], [])
        out.append((m.group(1), m.group(2), body))
    return out


SAMPLE = {"STRING": "name", "ID": "12", "INT": 3, "NUMBER": 0.5, "BOOL": True,
          "OBJECT": {}, "ARRAY": []}


def body_for(fields, pattern, character):
    body = {}
    for name, typ, req in fields:
        v = SAMPLE[typ]
        if name == "email":
            v = EMAIL
        elif name == "password":
            v = PASSWORD
        elif name == "role":
            v = "editor"
        elif name == "not_before":
            v = "2026-12-14T02:00:00Z"
        elif name == "assembly" and character is not None:
            v = character
        elif name == "auxiliary":
            v = {"a": "thigh", "qa": [0, 0], "b": "shin", "qb": [1, 0]}
        body[name] = v
    return body


def request(method, path, headers=(), body=b""):
    if isinstance(body, str):
        body = body.encode()
    head = "%s %s HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n" % (method, path)
    for h in headers:
        head += h + "\r\n"
    if body:
        head += "Content-Type: application/json\r\nContent-Length: %d\r\n" % len(body)
    return head.encode() + b"\r\n" + body


def http_seeds(outdir, chars):
    character = json.loads(chars[0][1]) if chars else None
    small = min(chars, key=lambda c: len(c[1])) if chars else None
    if small:
        character = json.loads(small[1])
    n = 0
    for method, pattern, fields in routes():
        path = re.sub(r"\{\w+\}", "12", pattern)
        write(outdir, "fuzz_http_route", "%02d" % n, "%s\n%s" % (method, path))
        write(outdir, "fuzz_http_route", "%02d-405" % n, "PUT\n%s" % path)
        body = b""
        if fields is not None:
            body = json.dumps(body_for(fields, pattern, character)).encode()
            write(outdir, "fuzz_http_json", "%02d" % n, body)
        auth = ["Authorization: Bearer " + API]
        write(outdir, "fuzz_http_request", "%02d-bearer" % n,
              request(method, path, auth, body))
        cookie = ["Cookie: theme=dark; lk_session=" + SESSION, "X-Requested-With: fetch",
                  "Origin: http://127.0.0.1:8080", "Sec-Fetch-Site: same-origin"]
        write(outdir, "fuzz_http_request", "%02d-cookie" % n,
              request(method, path, cookie, body))
        n += 1
    write(outdir, "fuzz_http_route", "static", "GET\n/app.js")
    write(outdir, "fuzz_http_route", "deep", "GET\n" + "/a" * 14)
    for name, text in [
            ("nested", "{\"a\":" * 32 + "1" + "}" * 32),
            ("too-deep", "{\"a\":" * 33 + "1" + "}" * 33),
            ("dup", '{"name":"a","name":"b"}'),
            ("nul", '{"name":"a\\u0000b"}'),
            ("big-number", '{"evals":1e400,"seed":99999999999999999999}'),
            ("utf8", '{"name":"\xc3\xa9t\xc3\xa9 \xe2\x9c\x93"}'),
            ("control", '{"name":"a\\nb\\u001b[31m"}'),
            ("email", '{"email":"Fuzz@Example.COM","password":"x"}'),
    ]:
        write(outdir, "fuzz_http_json", name, text)
    hostile = {
        "signin": request("POST", "/api/v1/sessions", (),
                          json.dumps({"email": EMAIL, "password": PASSWORD})),
        "signin-wrong": request("POST", "/api/v1/sessions", (),
                                json.dumps({"email": EMAIL, "password": "nope"})),
        "signup": request("POST", "/api/v1/users", (),
                          json.dumps({"email": "new@example.com", "password": PASSWORD,
                                      "name": "New"})),
        "healthz": request("GET", "/healthz"),
        "metrics": request("GET", "/metrics"),
        "openapi": request("HEAD", "/api/openapi.json"),
        "index": request("GET", "/"),
        "sub": request("GET", "/sub"),
        "css": request("GET", "/sub/style.css?v=1&x"),
        "traversal": request("GET", "/%2e%2e/%2e%2e/etc/passwd"),
        "symlink": request("GET", "/out/passwd"),
        "hidden": request("GET", "/.hidden"),
        "fifo": request("GET", "/fifo"),
        "no-csrf": request("POST", "/api/v1/teams", ["Cookie: lk_session=" + SESSION],
                           '{"name":"t"}'),
        "cross-origin": request("POST", "/api/v1/teams",
                                ["Cookie: lk_session=" + SESSION, "X-Requested-With: x",
                                 "Origin: https://evil.example"], '{"name":"t"}'),
        "basic-auth": request("GET", "/api/v1/me", ["Authorization: Basic Zm9vOmJhcg=="]),
        "bad-token": request("GET", "/api/v1/me", ["Authorization: Bearer lks_nope"]),
        "413": b"POST /api/v1/teams HTTP/1.1\r\nAuthorization: Bearer " + API.encode() +
               b"\r\nContent-Length: 999999\r\n\r\n{}",
        "chunked": b"POST /api/v1/teams HTTP/1.1\r\nAuthorization: Bearer " + API.encode() +
                   b"\r\nTransfer-Encoding: chunked\r\nContent-Type: application/json\r\n\r\n"
                   b"{\"name\":\"" + b"x" * 5000 + b"\"}",
        "body-on-get": request("GET", "/api/v1/me", ["Authorization: Bearer " + API], "{}"),
        "wrong-type": b"POST /api/v1/teams HTTP/1.1\r\nAuthorization: Bearer " +
                      API.encode() + b"\r\nContent-Type: text/plain\r\n"
                      b"Content-Length: 12\r\n\r\n{\"name\":\"t\"}",
        "export": request("GET", "/api/v1/designs/7/export?format=json&step=3",
                          ["Authorization: Bearer " + API]),
        "jobs": request("GET", "/api/v1/jobs?design=0012", ["Authorization: Bearer " + API]),
    }
    for name, data in hostile.items():
        write(outdir, "fuzz_http_request", name, data)
    words = ["GET", "POST", "PATCH", "DELETE", "PUT", "HEAD", "OPTIONS", " HTTP/1.1\r\n",
             "\r\n", "Content-Length: ", "Content-Type: application/json",
             "Transfer-Encoding: chunked", "Authorization: Bearer ", API, SESSION,
             "Cookie: lk_session=", "X-Requested-With: x", "Origin: http://",
             "Sec-Fetch-Site: cross-site", "Sec-Fetch-Site: same-origin", "Host: ",
             "If-Match: \"3\"", "/api/v1/", "/healthz", "/metrics", "/api/openapi.json",
             "%2e", "%2f", "%00", "..", "?format=json", "&design=", EMAIL, PASSWORD]
    for _, pattern, _ in routes():
        words += [w for w in pattern.split("/") if w and "{" not in w]
    dictionary(outdir, "fuzz_http_request", sorted(set(words)))
    dictionary(outdir, "fuzz_http_route", sorted(set(
        w for w in words if w.startswith("/") or w.isalpha() or w.isupper())))
    dictionary(outdir, "fuzz_http_json", [
        '"email"', '"password"', '"name"', '"assembly"', '"version"', '"step"',
        '"candidate"', '"auxiliary"', '"motor"', '"count"', '"seed"', '"evals"',
        '"priority"', '"not_before"', '"role"', '"expires_in_days"', '"format"',
        '"linkage-assembly"', '"components"', '"pins"', '"motors"', '"driver"', 'null',
        'true', 'false', '1e400', '9223372036854775808', '-9223372036854775809',
        '\\u0000', '\\ud800', '{', '}', '[', ']'])


def main(argv):
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    outdir = argv[1]
    shared = os.path.abspath(argv[2] if len(argv) > 2 else os.path.join(ROOT, "..", "shared"))
    os.makedirs(outdir, exist_ok=True)
    chars = assembly_seeds(outdir, shared)
    bvh_seeds(outdir, shared)
    http_seeds(outdir, chars)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
