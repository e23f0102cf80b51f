#!/usr/bin/env python3
"""Writes the malformed linkage-assembly fixtures invalid/<case>/input.json, each a small
mutation of the satyr-leg character. The expected message of each case lives beside it in
invalid/<case>/error and was reviewed by hand; this script never writes those."""
import copy, json, os, sys

here = os.path.dirname(os.path.abspath(__file__))
shared = os.environ.get("LK_SHARED", os.path.join(here, "../../../../shared"))
base = json.load(open(os.path.join(shared, "characters/satyr-leg.json")))

def doc(f):
    d = copy.deepcopy(base)
    f(d)
    return json.dumps(d)

def drop(key):
    return lambda d: d.pop(key)

def setk(path, value):
    def f(d):
        o = d
        for k in path[:-1]:
            o = o[k]
        o[path[-1]] = value
    return f

raw = {
    "empty-file": "",
    "not-json": "hello linkage\n",
    "truncated": json.dumps(base)[:500],
    "array-document": "[1, 2, 3]",
    "empty-object": "{}",
    "deep-nesting": "{\"format\":" + "[" * 40 + "]" * 40 + "}",
    "number-overflow": json.dumps(base).replace("\"samples\": 100", "\"samples\": 1e400"),
    "huge-integer": json.dumps(base).replace("\"samples\": 100", "\"samples\": 99999999999999999999"),
    "duplicate-key": json.dumps(base).replace("\"samples\": 100", "\"samples\": 100, \"samples\": 50"),
    "nul-escape": json.dumps(base).replace("\"satyr-leg\"", "\"satyr\\u0000leg\"", 1),
}
cases = {
    "missing-format": drop("format"),
    "wrong-format": setk(["format"], "linkage-motion"),
    "version-2": setk(["version"], 2),
    "missing-samples": drop("samples"),
    "samples-too-few": setk(["samples"], 4),
    "samples-string": setk(["samples"], "100"),
    "missing-components": drop("components"),
    "components-object": setk(["components"], {"thigh": {}}),
    "component-not-object": setk(["components", 2], "shin"),
    "component-missing-id": lambda d: d["components"][1].pop("id"),
    "component-empty-id": setk(["components", 1, "id"], ""),
    "duplicate-component": setk(["components", 2, "id"], "thigh"),
    "state-two-numbers": setk(["components", 1, "state"], [0.0, 1.0]),
    "state-string": setk(["components", 3, "state"], [0.0, "x", 1.0]),
    "unknown-role": setk(["components", 1, "role"], "bnoe"),
    "fixed-not-boolean": setk(["components", 0, "fixed"], "yes"),
    "segment-malformed": setk(["components", 1, "segment"], [[0, 0]]),
    "outline-point-malformed": setk(["components", 0, "outline", 2], [140.0]),
    "pin-unknown-component": setk(["pins", 1, "a"], "thig"),
    "pin-self": setk(["pins", 2, "b"], "shin"),
    "pin-missing-qa": lambda d: d["pins"][0].pop("qa"),
    "duplicate-pin": setk(["pins", 3, "id"], "shin-joint"),
    "motor-unknown-pin": setk(["motors", 1, "pin"], "shin-jiont"),
    "motor-angle-count": lambda d: d["motors"][0]["angles"].pop(),
    "motor-angle-string": setk(["motors", 2, "angles", 17], "0.5"),
    "motor-angles-and-speed": setk(["motors", 0, "speed"], 1),
    "motor-no-kind": lambda d: d["motors"][1].pop("angles"),
    "two-motors-one-pin": setk(["motors", 1, "pin"], "thigh-joint"),
    "duplicate-motor": setk(["motors", 2, "id"], "thigh-joint"),
    "missing-driver": drop("driver"),
    "driver-unknown": setk(["driver"], "crank"),
    "driver-joint-motor": setk(["driver"], "shin-joint"),
    "driver-speed-zero": setk(["motors", 3, "speed"], 0),
    "dof-unbalanced": lambda d: d["motors"].pop(1),
    "marker-unknown-component": setk(["markers", 0, "component"], "toe"),
    "marker-missing-q": lambda d: d["markers"][0].pop("q"),
    "target-wrong-samples": setk(["target"], {"samples": 100, "characteristic_length": 90.0,
                                             "markers": {"foot-tip": [[0, 0]] * 99}}),
    "target-negative-length": setk(["target"], {"samples": 100, "characteristic_length": -1}),
    "name-not-string": setk(["name"], 42),
}
out = os.path.join(here, "invalid")
for name, text in list(raw.items()) + [(k, doc(f)) for k, f in cases.items()]:
    os.makedirs(os.path.join(out, name), exist_ok=True)
    with open(os.path.join(out, name, "input.json"), "w") as fh:
        fh.write(text)
print(len(raw) + len(cases), "cases")
