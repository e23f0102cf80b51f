#!/usr/bin/env python3
"""The layer check of `make check`: the sources keep the direction of the layer map.

The map is tests/check/layers.txt (README.md quotes it; this check fails when the quote
differs). From the tree it reads

  - the include graph: every `#include "..."` of server/ and include/lk/, and every
    `#include <lib...>` named by a "lib" line of the map;
  - the call graph: `nm` on the daemon's and the command's objects under BUILD/obj/server,
    which file defines a symbol and which files use it (calls, and references to data or
    to a function's address, as a route table makes).

A source file belongs to the layer of the longest map entry that contains it; a public
header (include/lk/*.h) to the layer of the objects that define the functions it
declares (a header that declares no defined function is core, one whose functions are
defined in two layers is reported). It fails on:

  - an include or a use of a symbol from a layer that the map does not let it use
    (upward, or sideways between layers that do not use each other);
  - a cycle between files of one layer: .c files that use each other's symbols in a
    circle, or headers that include each other in a circle (each cycle is printed);
  - a source file in no layer, a header whose functions are defined in two layers, and a
    README whose quote of the map differs from the map.

Usage: tests/check/layers.py [--build DIR] [--root DIR]. Prints every problem, then
"layers: N passed, N failed, 0 skipped" (one check per kind); exit 1 on any problem.
"""
import argparse
import collections
import os
import re
import subprocess
import sys

sys.dont_write_bytecode = True  # nothing of the check lands in the tree
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from report import Report  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


# --------------------------------------------------------------------------- the map

class LayerMap:
    def __init__(self, path):
        self.path = path
        self.order = []  # layer names, lowest first
        self.sources = []  # (prefix, layer)
        self.uses = {}  # layer -> set of layers it may use
        self.libs = []  # (header prefix, lowest layer)
        self.lines = []  # the map's lines without comments, as README quotes them
        with open(path) as f:
            for n, raw in enumerate(f, 1):
                line = raw.split("#", 1)[0].rstrip()
                if not line.strip():
                    continue
                self.lines.append(raw.rstrip("\n"))
                w = line.split()
                if w[0] == "lib":
                    if len(w) != 3:
                        sys.exit("%s:%d: want 'lib HEADER LAYER'" % (path, n))
                    self.libs.append((w[1], w[2]))
                    continue
                if len(w) < 3:
                    sys.exit("%s:%d: want 'LAYER SOURCES USES...' ('-' for none)" % (path, n))
                layer, srcs, uses = w[0], w[1], [u for u in w[2:] if u != "-"]
                self.order.append(layer)
                for s in srcs.split(","):
                    self.sources.append((s.rstrip("/"), layer))
                self.uses[layer] = set(uses)
        for layer, uses in self.uses.items():
            for u in uses:
                if u not in self.uses:
                    sys.exit("%s: layer %s uses unknown layer %s" % (path, layer, u))
        for h, layer in self.libs:
            if layer not in self.uses:
                sys.exit("%s: lib %s names unknown layer %s" % (path, h, layer))

    def layer_of_path(self, rel):
        best = None
        for prefix, layer in self.sources:
            if rel == prefix or rel.startswith(prefix + "/"):
                if best is None or len(prefix) > len(best[0]):
                    best = (prefix, layer)
        return best[1] if best else None

    def may_use(self, a, b):
        return a == b or b in self.uses.get(a, ())

    def lib_layer(self, header):
        for prefix, layer in self.libs:
            if header == prefix or (prefix.endswith("/") and header.startswith(prefix)):
                return layer
        return None


# --------------------------------------------------------------------------- the tree

INCLUDE_RE = re.compile(r'^\s*#\s*include\s*([<"])([^">]+)[">]', re.M)
COMMENT_RE = re.compile(r"/\*.*?\*/|//[^\n]*", re.S)
PROTO_RE = re.compile(r"\b([A-Za-z_]\w*)\s*\([^;{)]*(?:\([^)]*\)[^;{)]*)*\)\s*;")


def sources(root):
    out = []
    for top in ("server", os.path.join("include", "lk")):
        for dirpath, _, names in os.walk(os.path.join(root, top)):
            for n in names:
                if n.endswith((".c", ".h")):
                    out.append(os.path.relpath(os.path.join(dirpath, n), root))
    return sorted(out)


def resolve(root, including, name):
    """The repository path of a quoted include, as the compiler (-Iinclude -Iserver) finds it."""
    for base in (os.path.dirname(including), "include", "server"):
        p = os.path.normpath(os.path.join(base, name))
        if os.path.isfile(os.path.join(root, p)):
            return p
    return None


def declared_functions(text):
    """Names of the functions a header declares (prototypes ending in ';')."""
    text = COMMENT_RE.sub(" ", text)
    text = re.sub(r"^\s*#.*(?:\\\n.*)*", " ", text, flags=re.M)  # macros
    return {m.group(1) for m in PROTO_RE.finditer(text)
            if m.group(1) not in ("if", "while", "for", "return", "sizeof", "switch")}


def object_symbols(root, build):
    """{source: (defined, used)} from nm on BUILD/obj/server/**/*.o."""
    objdir = os.path.join(root, build, "obj")
    objs = []
    for dirpath, _, names in os.walk(os.path.join(objdir, "server")):
        objs += [os.path.join(dirpath, n) for n in names if n.endswith(".o")]
    # An object whose source is gone (a file moved or deleted since the last build) is
    # not part of the tree.
    objs = [o for o in objs
            if os.path.exists(os.path.join(root, os.path.relpath(o, objdir)[:-2] + ".c"))]
    if not objs:
        return None
    res = subprocess.run(["nm", "-P", "-A"] + sorted(objs), capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit("layers: nm failed: %s" % res.stderr.strip())
    syms = collections.defaultdict(lambda: (set(), set()))
    for line in res.stdout.splitlines():
        obj, _, rest = line.partition(": ")
        w = rest.split()
        if len(w) < 2:
            continue
        name, kind = w[0], w[1]
        src = os.path.relpath(obj, objdir)[:-2] + ".c"
        if kind == "U":
            syms[src][1].add(name)
        elif kind in "TDBRCVWGS" and kind.isupper():
            syms[src][0].add(name)
    return syms


# --------------------------------------------------------------------------- cycles

def sccs(nodes, edges):
    """Tarjan's strongly connected components of more than one node."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def shortest_cycle(start, comp, edges):
    """A shortest cycle through `start` inside `comp`, as a list of nodes."""
    prev, queue, seen = {}, collections.deque([start]), {start}
    while queue:
        v = queue.popleft()
        for w in sorted(edges.get(v, ())):
            if w not in comp:
                continue
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [start] + path[::-1][1:] + [start] if len(path) > 1 else [start, v, start]
            if w not in seen:
                seen.add(w)
                prev[w] = v
                queue.append(w)
    return [start]


def cycle_report(comp, edges, why):
    """Cycles that together pass through every file of `comp`, each edge with its reason."""
    lines, covered = [], set()
    for start in comp:
        if start in covered:
            continue
        cyc = shortest_cycle(start, set(comp), edges)
        covered.update(cyc)
        steps = [cyc[0]]
        for a, b in zip(cyc, cyc[1:]):
            steps.append("-> %s (%s)" % (b, why(a, b)))
        lines.append("      " + " ".join(steps))
    return lines


# --------------------------------------------------------------------------- the check

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", default=os.environ.get("BUILD", "build"))
    ap.add_argument("--root", default=os.path.dirname(os.path.dirname(HERE)))
    ap.add_argument("--map", default=os.path.join(HERE, "layers.txt"))
    args = ap.parse_args()
    root = args.root
    lmap = LayerMap(args.map)
    problems = collections.OrderedDict((k, []) for k in (
        "map quoted in README.md", "every file in a layer", "public headers in one layer",
        "includes follow the map", "calls follow the map", "no cycle within a layer"))

    # The README quotes the map.
    readme = os.path.join(root, "README.md")
    text = open(readme).read() if os.path.exists(readme) else ""
    quoted = [l for l in lmap.lines if l not in text.splitlines()]
    if quoted:
        problems["map quoted in README.md"].append(
            "README.md does not quote these lines of %s: %s"
            % (os.path.relpath(args.map, root), "; ".join(quoted)))

    syms = object_symbols(root, args.build)
    if syms is None:
        print("layers: no objects under %s/obj/server (build first: make)" % args.build)
        print("layers: 0 passed, 1 failed, 0 skipped")
        return 1
    files = sources(root)
    definer = {}
    for src, (defined, _) in syms.items():
        for s in defined:
            definer.setdefault(s, src)

    layer = {}
    for f in files:
        if f.endswith(".c") or not f.startswith("include/"):
            layer[f] = lmap.layer_of_path(f)
            if layer[f] is None:
                problems["every file in a layer"].append(
                    "%s is in no layer of the map" % f)
    for f in files:
        if f in layer:
            continue
        fns = declared_functions(open(os.path.join(root, f), errors="replace").read())
        by = collections.defaultdict(list)
        for fn in sorted(fns):
            if fn in definer and layer.get(definer[fn]):
                by[layer[definer[fn]]].append(fn)
        if not by:
            layer[f] = lmap.order[0]
            continue
        ranked = sorted(by, key=lmap.order.index)
        layer[f] = ranked[-1]
        if len(ranked) > 1:
            problems["public headers in one layer"].append(
                "%s declares functions of %s: %s" % (f, " and ".join(ranked), "; ".join(
                    "%s: %s" % (l, ", ".join(by[l][:6]) + (" ..." if len(by[l]) > 6 else ""))
                    for l in ranked)))

    # Includes.
    inc_edges = collections.defaultdict(set)
    for f in files:
        if layer.get(f) is None:
            continue
        text = open(os.path.join(root, f), errors="replace").read()
        for m in INCLUDE_RE.finditer(text):
            kind, name = m.group(1), m.group(2)
            if kind == "<":
                target, tl = "<%s>" % name, lmap.lib_layer(name)
                if tl is None:
                    continue
            else:
                target = resolve(root, f, name)
                if target is None or layer.get(target) is None:
                    continue
                tl = layer[target]
                if target.endswith(".h") and f.endswith(".h") and tl == layer[f]:
                    inc_edges[f].add(target)
            if not lmap.may_use(layer[f], tl):
                problems["includes follow the map"].append(
                    "%s (%s) includes %s (%s)" % (f, layer[f], target, tl))

    # Calls and references.
    call_edges = collections.defaultdict(dict)  # a -> {b: [symbols]}
    for src, (_, used) in sorted(syms.items()):
        if layer.get(src) is None:
            if src not in layer:
                problems["every file in a layer"].append("%s is in no layer of the map" % src)
            continue
        ups = collections.defaultdict(list)
        for s in sorted(used):
            d = definer.get(s)
            if d is None or d == src or layer.get(d) is None:
                continue
            if layer[d] == layer[src]:
                call_edges[src].setdefault(d, []).append(s)
            elif not lmap.may_use(layer[src], layer[d]):
                ups[d].append(s)
        for d, ss in sorted(ups.items()):
            problems["calls follow the map"].append(
                "%s (%s) uses %s of %s (%s)" % (src, layer[src], ", ".join(ss[:5]) +
                                               (" and %d more" % (len(ss) - 5) if len(ss) > 5 else ""),
                                               d, layer[d]))

    # Cycles within a layer.
    def call_why(a, b):
        ss = call_edges[a][b]
        return ", ".join(ss[:3]) + (" ..." if len(ss) > 3 else "")

    for comp in sccs(set(call_edges) | {b for v in call_edges.values() for b in v},
                     {a: set(b) for a, b in call_edges.items()}):
        problems["no cycle within a layer"].append(
            "calls in a circle in %s (%d files: %s):" % (layer[comp[0]], len(comp), " ".join(comp)))
        problems["no cycle within a layer"] += cycle_report(comp, call_edges, call_why)
    for comp in sccs(set(inc_edges), inc_edges):
        problems["no cycle within a layer"].append(
            "includes in a circle in %s (%d headers: %s):" % (layer[comp[0]], len(comp), " ".join(comp)))
        problems["no cycle within a layer"] += cycle_report(comp, inc_edges, lambda a, b: "#include")

    report = Report("layers")
    for kind, lines in problems.items():
        report.check(kind, lines)
    return report.finish()


if __name__ == "__main__":
    sys.exit(main())
