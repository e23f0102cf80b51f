"""Independent checks of `linkage layers` and `linkage export` on one mechanism.

usage: fab_check.py LINKAGE MECH TMPDIR
Layers: every pair of parts sharing a layer is tested for intersection at every sample
with a separate polygon test (the parts' capsules as inscribed convex polygons,
separating-axis theorem); pins must not cross a part on a layer strictly between the
parts they join, except those the summary lists as unresolved. Export: DXF read with
ezdxf, SVG parsed as XML, binary STL watertight with consistent orientation and volume
= sum(area) x thickness, areas measured by sampling a grid over the parts' shapes.
Prints "ok NAME" / "FAIL NAME: why" lines."""
import json, math, struct, subprocess, sys, xml.etree.ElementTree as ET
from collections import Counter

L, mech, tmp = sys.argv[1:4]
tag = mech.rsplit('/', 1)[-1].replace('.json', '')

def report(ok, name, why=''):
    print(("ok " if ok else "FAIL ") + f"{name}-{tag}" + ("" if ok else f": {why}"))

def run(*args):
    return subprocess.run([L, *args], capture_output=True)

# ---------------------------------------------------------------- geometry (independent)

def capsule_poly(a, b, r, n=16):
    """Convex polygon inside the capsule a-b of radius r (counter-clockwise)."""
    ang = math.atan2(b[1] - a[1], b[0] - a[0]) if a != b else 0.0
    pts = []
    for k in range(n + 1):  # half circle around b, then around a
        t = ang - math.pi / 2 + math.pi * k / n
        pts.append((b[0] + r * math.cos(t), b[1] + r * math.sin(t)))
    for k in range(n + 1):
        t = ang + math.pi / 2 + math.pi * k / n
        pts.append((a[0] + r * math.cos(t), a[1] + r * math.sin(t)))
    return pts

def convex_intersect(P, Q, tol):
    """Separating-axis test for two convex polygons: True when they overlap by > tol."""
    for poly in (P, Q):
        for i in range(len(poly)):
            x0, y0 = poly[i]; x1, y1 = poly[(i + 1) % len(poly)]
            nx, ny = y1 - y0, x0 - x1
            ln = math.hypot(nx, ny)
            if ln == 0:
                continue
            nx /= ln; ny /= ln
            pa = [nx * x + ny * y for x, y in P]
            pb = [nx * x + ny * y for x, y in Q]
            if max(pa) < min(pb) + tol or max(pb) < min(pa) + tol:
                return False
    return True

def xf(s, p):
    c, sn = math.cos(s[0]), math.sin(s[0])
    return (c * p[0] - sn * p[1] + s[1], sn * p[0] + c * p[1] + s[2])

# ---------------------------------------------------------------- layers

lay = f"{tmp}/{tag}-layers.json"
p = run('layers', mech, '--list', '-o', lay)
if p.returncode not in (0, 1):
    report(False, 'layers-run', p.stderr.decode())
    sys.exit(0)
summary = json.loads(p.stdout)
doc = json.load(open(lay))
layer = {c['id']: c.get('layer') for c in doc['components']}
report(all(isinstance(v, int) and v >= 0 for v in layer.values()), 'layers-field', str(layer))
report(doc.get('layering', {}).get('count') == summary['layers'] == len(set(layer.values())),
       'layers-count', f"{summary['layers']} vs {sorted(set(layer.values()))}")
report(summary['overlaps'] > 0 and summary['layers'] >= 2, 'layers-needed', str(summary))
report((p.returncode == 1) == bool(summary['unresolved']), 'layers-exit', str(p.returncode))

parts = f"{tmp}/{tag}-parts.json"
p = run('export', lay, '--format', 'json', '-o', parts)
report(p.returncode == 0, 'export-json', p.stderr.decode())
pj = json.load(open(parts))
motion = f"{tmp}/{tag}-motion.json"
run('simulate', lay, '-o', motion)
mo = json.load(open(motion))
shapes = {}
for part in pj['parts']:
    shapes[part['id']] = [capsule_poly(tuple(c['a']), tuple(c['b']), c['r']) for c in part['capsules']]
outline = {c['id']: c.get('outline') for c in doc['components']}
ids = list(layer)
tol = 1e-6 * pj['bar_width']
bad, checked = [], 0
unres_pins = {(u['pin'], u['part']) for u in summary['unresolved'] if u['kind'] == 'pin'}
unres_pairs = {frozenset((u['a'], u['b'])) for u in summary['unresolved'] if u['kind'] == 'overlap'}
pins = {q['id']: q for q in doc['pins']}
pin_bad = []
pr = summary['pin_radius']
for s in range(mo['solved']):
    world = {}
    for cid in ids:
        st = mo['states'][cid][s]
        polys = [[xf(st, q) for q in P] for P in shapes[cid]]
        if outline[cid]:
            # a convex outline only (the characters' bodies are rectangles)
            polys.append([xf(st, q) for q in outline[cid]])
        world[cid] = polys
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            if layer[a] != layer[b] or frozenset((a, b)) in unres_pairs:
                continue
            checked += 1
            if any(convex_intersect(P, Q, tol) for P in world[a] for Q in world[b]):
                bad.append((s, a, b))
    for pid, q in pins.items():
        lo, hi = sorted((layer[q['a']], layer[q['b']]))
        c0 = xf(mo['states'][q['a']][s], q['qa'])
        disc = capsule_poly(c0, c0, pr * math.cos(math.pi / 32), 16)
        for cid in ids:
            if lo < layer[cid] < hi and (pid, cid) not in unres_pins:
                if any(convex_intersect(disc, P, tol) for P in world[cid]):
                    pin_bad.append((s, pid, cid))
report(not bad, 'layers-no-overlap', f"{len(bad)} overlaps on one layer, first {bad[:3]}")
report(not pin_bad, 'layers-pins-clear', f"{len(pin_bad)} pins crossed, first {pin_bad[:3]}")
print(f"info layers-{tag}: {summary['layers']} layers (lower bound {summary['lower_bound']}, "
      f"exact {summary['exact']}), {summary['components']} parts, {summary['overlaps']} overlapping "
      f"pairs, {summary['pin_conflicts']} pin conflicts, {len(summary['unresolved'])} unresolved, "
      f"{checked} same-layer pair-samples checked")

# ---------------------------------------------------------------- areas by sampling

def point_seg(p, a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    l2 = dx * dx + dy * dy
    t = 0 if l2 == 0 else max(0, min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)

def in_poly(p, poly):
    inside = False
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[i - 1]
        if (y0 > p[1]) != (y1 > p[1]) and p[0] < (x1 - x0) * (p[1] - y0) / (y1 - y0) + x0:
            inside = not inside
    return inside

def sampled_area(part, out):
    """Material area by a grid of spacing W/25 over the part (numpy, same rules as a
    point-by-point test: inside the outline, a bar of half width W/2, a disc or a bar's
    end circle, and outside every pin hole)."""
    import numpy as np
    W = pj['bar_width']
    bars = [c for c in part['capsules'] if c['a'] != c['b']]
    discs = [c for c in part['capsules'] if c['a'] == c['b']]
    xs = [v for c in part['capsules'] for v in (c['a'][0] - c['r'], c['b'][0] + c['r'], c['a'][0] + c['r'], c['b'][0] - c['r'])]
    ys = [v for c in part['capsules'] for v in (c['a'][1] - c['r'], c['b'][1] + c['r'], c['a'][1] + c['r'], c['b'][1] - c['r'])]
    if out:
        xs += [q[0] for q in out]; ys += [q[1] for q in out]
    h = W / 25
    gx = np.arange(min(xs) + h / 2, max(xs), h)
    gy = np.arange(min(ys) + h / 2, max(ys), h)
    X, Y = np.meshgrid(gx, gy)
    inside = np.zeros(X.shape, dtype=bool)

    def window(x0, y0, x1, y1):
        """The grid slice covering the box, with its coordinates."""
        i0, i1 = np.searchsorted(gy, y0), np.searchsorted(gy, y1, 'right')
        j0, j1 = np.searchsorted(gx, x0), np.searchsorted(gx, x1, 'right')
        return (slice(i0, i1), slice(j0, j1)), X[i0:i1, j0:j1], Y[i0:i1, j0:j1]

    if out is not None:
        for i in range(len(out)):
            (x0, y0), (x1, y1) = out[i], out[i - 1]
            if y1 == y0:
                continue
            cross = ((y0 > Y) != (y1 > Y)) & (X < (x1 - x0) * (Y - y0) / (y1 - y0) + x0)
            inside ^= cross
    for c in bars + discs:
        (ax, ay), (bx, by), r = c['a'], c['b'], c['r']
        w, x, y = window(min(ax, bx) - r, min(ay, by) - r, max(ax, bx) + r, max(ay, by) + r)
        dx, dy = bx - ax, by - ay
        l2 = dx * dx + dy * dy
        hit = (np.hypot(x - ax, y - ay) < r) | (np.hypot(x - bx, y - by) < r)
        if l2:
            t = np.clip(((x - ax) * dx + (y - ay) * dy) / l2, 0, 1)
            hit |= np.hypot(x - ax - t * dx, y - ay - t * dy) < W / 2
        inside[w] |= hit
    for hl in part['holes']:
        r = hl['d'] / 2
        w, x, y = window(hl['at'][0] - r, hl['at'][1] - r, hl['at'][0] + r, hl['at'][1] + r)
        inside[w] &= ~(np.hypot(x - hl['at'][0], y - hl['at'][1]) < r)
    return int(inside.sum()) * h * h

area = {}
worst = 0
for part in pj['parts']:
    area[part['id']] = sampled_area(part, outline[part['id']])
    worst = max(worst, abs(part['area'] - area[part['id']]) / area[part['id']])
report(worst < 0.02, 'export-areas', f"worst relative area difference {worst:.4f}")

# ---------------------------------------------------------------- DXF, SVG, STL

n_holes = sum(len(part['holes']) for part in pj['parts'])
want_holes = len({(q['a'], tuple(q['qa'])) for q in doc['pins']} | {(q['b'], tuple(q['qb'])) for q in doc['pins']})
report(n_holes == want_holes, 'export-hole-count', f"{n_holes} vs {want_holes}")
opts = ['--hole', '3', '--clearance', '0.2', '--thickness', '4', '--sheet', '500x300']
for fmt in ('dxf', 'svg', 'stl'):
    p = run('export', lay, '--format', fmt, *opts, '-o', f"{tmp}/{tag}.{fmt}")
    report(p.returncode == 0, f'export-{fmt}-run', p.stderr.decode())
try:
    import ezdxf
    d = ezdxf.readfile(f"{tmp}/{tag}.dxf")
    msp = d.modelspace()
    by = Counter((e.dxftype(), e.dxf.layer) for e in msp)
    report(by[('CIRCLE', 'HOLES')] == want_holes, 'dxf-holes', str(by))
    radii = {round(e.dxf.radius, 6) for e in msp if e.dxftype() == 'CIRCLE'}
    report(radii == {1.6}, 'dxf-hole-diameter', str(radii))
    n_cut = sum(len([l for l in part['loops']]) for part in pj['parts'])
    report(by[('POLYLINE', 'CUT')] == n_cut, 'dxf-outlines', f"{by[('POLYLINE', 'CUT')]} vs {n_cut}")
    closed = all(e.is_closed for e in msp if e.dxftype() == 'POLYLINE')
    report(closed, 'dxf-closed')
    texts = ' '.join(e.dxf.text for e in msp if e.dxftype() == 'TEXT')
    report(all(f"{cid} L{layer[cid]}" in texts for cid in ids), 'dxf-labels', texts[:200])
    report(all(f"layer {k}:" in texts for k in set(layer.values())), 'dxf-layer-list')
    report({'CUT', 'HOLES', 'LABELS'} <= {l.dxf.name for l in d.layers}, 'dxf-layers')
except ImportError:
    report(False, 'dxf-ezdxf', 'python3-ezdxf is not installed (apt-get install -y python3-ezdxf)')

ns = {'s': 'http://www.w3.org/2000/svg'}
root = ET.parse(f"{tmp}/{tag}.svg").getroot()
circles = root.findall('.//s:circle', ns)
report(len(circles) == want_holes and all(abs(float(c.get('r')) - 1.6) < 1e-9 for c in circles),
       'svg-holes', f"{len(circles)} circles vs {want_holes}")
groups = root.findall(".//s:g[@class='part']", ns)
report(sorted(g.get('id') for g in groups) == sorted('part-' + c for c in ids), 'svg-parts')
labels = [t.text for t in root.findall('.//s:text', ns)]
report(all(any(t and t.startswith(cid + ' L') for t in labels) for cid in ids), 'svg-labels')
# parts lie inside their sheet and their boxes do not overlap
boxes = []
sheets = {g.get('id'): g for g in root.findall("s:g", ns) if (g.get('id') or '').startswith('sheet-')}
ok_inside = True
for sid, sg in sheets.items():
    r = sg.find('s:rect', ns)
    x0, y0, w, h = (float(r.get(k)) for k in ('x', 'y', 'width', 'height'))
    for g in sg.findall("s:g[@class='part']", ns):
        d = g.find('s:path', ns).get('d').replace('M', ' ').replace('L', ' ').replace('Z', ' ').split()
        xs, ys = list(map(float, d[0::2])), list(map(float, d[1::2]))
        bx = (min(xs), min(ys), max(xs), max(ys))
        ok_inside &= x0 <= bx[0] and bx[2] <= x0 + w and y0 <= bx[1] and bx[3] <= y0 + h
        boxes.append((sid, bx))
overl = [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:] if a[0] == b[0] and
         a[1][0] < b[1][2] and b[1][0] < a[1][2] and a[1][1] < b[1][3] and b[1][1] < a[1][3]]
report(ok_inside and not overl, 'svg-layout', f"inside {ok_inside}, overlapping boxes {overl[:2]}")

data = open(f"{tmp}/{tag}.stl", 'rb').read()
nt = struct.unpack_from('<I', data, 80)[0]
report(len(data) == 84 + 50 * nt, 'stl-size', f"{len(data)} bytes for {nt} triangles")
edges = Counter()
vol = 0.0
for k in range(nt):
    v = struct.unpack_from('<12f', data, 84 + 50 * k)[3:]
    P = [tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9])]
    for e in range(3):
        edges[(P[e], P[(e + 1) % 3])] += 1
    a, b, c = P
    vol += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
            a[2] * (b[0] * c[1] - b[1] * c[0])) / 6
directed_once = all(n == 1 for n in edges.values())
paired = all(edges.get((b, a), 0) == 1 for (a, b) in edges)
report(directed_once and paired, 'stl-watertight',
       f"{sum(1 for n in edges.values() if n != 1)} repeated directed edges, "
       f"{sum(1 for (a, b) in edges if (b, a) not in edges)} unpaired")
# the plate's volume against the parts' sampled areas (with the 3.2 mm holes of this export)
p = run('export', lay, '--format', 'json', *opts, '-o', f"{tmp}/{tag}-parts2.json")
pj = json.load(open(f"{tmp}/{tag}-parts2.json"))
want = sum(sampled_area(part, outline[part['id']]) for part in pj['parts']) * 4


def ngon(r, n):
    """Area of the regular n-gon of circumradius r (the prisms' cross-section)."""
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


hw = pj['hardware']
report(len(hw) == len(doc['pins']), 'stl-hardware-count',
       f"{len(hw)} pins with spacers for {len(doc['pins'])} pins")
layer_of = {c['id']: c.get('layer', 0) for c in doc['components']}
spans_ok = all(h['length'] == (abs(layer_of[p['a']] - layer_of[p['b']]) + 1) * 4 and
               h['spacers'] == max(0, abs(layer_of[p['a']] - layer_of[p['b']]) - 1)
               for h, p in zip(hw, doc['pins']))
report(spans_ok, 'stl-hardware-sized', "pin lengths and spacers follow the layer stack")
want_hw = sum(ngon(h['diameter'] / 2, h['segments']) * h['length'] + h['spacers'] *
              (ngon(h['spacer_outer'], h['segments']) - ngon(h['spacer_inner'], h['segments'])) *
              h['spacer_height'] for h in hw)
want += want_hw
report(abs(vol - want) / want < 0.02, 'stl-volume',
       f"volume {vol:.1f} vs parts area x thickness + pins and spacers {want:.1f}")
print(f"info export-{tag}: {len(pj['parts'])} parts on {pj['sheets']} sheet(s), {nt} STL triangles, "
      f"volume {vol:.1f}")
