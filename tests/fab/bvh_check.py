"""Independent check of `linkage import-bvh`: a separate BVH parser and forward kinematics
(numpy), the body frame of docs/FABRICATION.md, the plane, and the planar joint angles,
compared with the motor angles of the written character at the sampled frames.

usage: bvh_check.py LINKAGE FILE.bvh CHAIN PLANE FRAMES|auto TMPDIR
prints one line per check: "ok NAME" or "FAIL NAME: why"."""
import json, math, subprocess, sys
import numpy as np

def parse(path):
    text = open(path, 'rb').read().decode('latin-1')
    toks = []
    for ln, line in enumerate(text.replace('\r\n', '\n').replace('\r', '\n').split('\n')):
        toks.append(line.split())
    joints, stack, i = [], [], 0
    while True:
        t = toks[i]; i += 1
        if not t:
            continue
        k = t[0]
        if k in ('ROOT', 'JOINT'):
            joints.append({'name': t[1], 'parent': stack[-1] if stack else -1, 'ch': []})
        elif k == 'End':
            p = stack[-1]
            joints.append({'name': joints[p]['name'] + ':end', 'parent': p, 'ch': []})
        elif k == '{':
            stack.append(len(joints) - 1)
        elif k == '}':
            stack.pop()
        elif k == 'OFFSET':
            joints[stack[-1]]['off'] = np.array([float(x) for x in t[1:4]])
        elif k == 'CHANNELS':
            joints[stack[-1]]['ch'] = t[2:2 + int(t[1])]
        elif k == 'MOTION':
            break
    nf = int(toks[i][1]); i += 2
    rows = [list(map(float, t)) for t in toks[i:] if t][:nf]
    return joints, np.array(rows)

def rot(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == 'X':
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 'Y':
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

def fk(joints, row):
    pos, rw, col = [], [], 0
    for j in joints:
        t = j['off'].copy()
        r = np.eye(3)
        for ch in j['ch']:
            v = row[col]; col += 1
            if ch.endswith('position'):
                t['XYZ'.index(ch[0])] += v
            else:
                r = r @ rot(ch[0], v)
        if j['parent'] < 0:
            pos.append(t); rw.append(r)
        else:
            p = j['parent']
            pos.append(pos[p] + rw[p] @ t); rw.append(rw[p] @ r)
    return pos, rw

def body_coords(joints, data, chain):
    idx = [next(k for k, j in enumerate(joints) if j['name'] == n) for n in chain]
    root = idx[0]
    while joints[root]['parent'] >= 0:
        root = joints[root]['parent']
    out = np.zeros((len(data), len(chain), 3))
    up = np.array([0.0, 1.0, 0.0])
    for f, row in enumerate(data):
        pos, rw = fk(joints, row)
        lat = rw[root] @ np.array([1.0, 0, 0]); lat[1] = 0; lat /= np.linalg.norm(lat)
        fwd = np.cross(lat, up)
        for i, k in enumerate(idx):
            d = pos[k] - pos[root]
            out[f, i] = [d @ fwd, d @ lat, d @ up]
    return out

NAMED = {'sagittal': ([1, 0, 0], [0, 0, 1]), 'frontal': ([0, 1, 0], [0, 0, 1]),
         'transverse': ([1, 0, 0], [0, 1, 0])}

def axes_for(plane, Q, f0, f1):
    if plane != 'auto':
        x, y = map(np.array, NAMED[plane])
        return x.astype(float), y.astype(float), np.cross(x, y)
    u = (Q[f0:f1 + 1, 1:] - Q[f0:f1 + 1, :-1]).reshape(-1, 3)
    u = u / np.linalg.norm(u, axis=1)[:, None]
    w, v = np.linalg.eigh(u.T @ u)
    n = v[:, 0]
    best = max(NAMED, key=lambda p: abs(n @ np.cross(*map(np.array, NAMED[p]))))
    x0, y0 = map(np.array, NAMED[best])
    if n @ np.cross(x0, y0) < 0:
        n = -n
    x = x0 - (x0 @ n) * n; x /= np.linalg.norm(x)
    return x, np.cross(n, x), n

def angles(Q, ax):
    x, y, _ = ax
    P = np.stack([Q @ x, Q @ y], axis=-1)
    d = P[:, 1:] - P[:, :-1]
    a = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=0)
    rel = a.copy(); rel[:, 1:] -= a[:, :-1]
    return rel

def main():
    L, path, chain, plane, frames, tmp = sys.argv[1:7]
    chain = chain.split(',')
    name = path.rsplit('/', 1)[-1]
    joints, data = parse(path)
    Q = body_coords(joints, data, chain)
    out = f"{tmp}/{name}.{plane}.json"
    args = [L, 'import-bvh', path, '--chain', ','.join(chain), '--plane', plane, '-o', out]
    if frames != 'auto':
        a, b = map(int, frames.split(':'))
        args += ['--frames', frames, '--samples', str(b - a + 1)]
    p = subprocess.run(args, capture_output=True, text=True)
    tag = f"{name}-{plane}-{frames}"
    if p.returncode != 0:
        print(f"FAIL bvh-{tag}: exit {p.returncode}: {p.stderr.strip()}")
        return
    s = json.loads(p.stdout)
    a, b = s['cycle']
    P = b - a + 1
    c = subprocess.run([L, 'check', out], capture_output=True, text=True)
    ck = json.loads(c.stdout) if c.stdout else {}
    print(("ok" if c.returncode == 0 and ck.get('valid') else "FAIL") + f" bvh-valid-{tag}" +
          ("" if c.returncode == 0 else f": {c.stdout} {c.stderr}"))
    ax = axes_for(plane, Q, a, b)
    if plane == 'auto':
        dn = abs(np.dot(ax[2], s['axes'][2]))
        print(("ok" if dn > 0.9999 else "FAIL") + f" bvh-plane-{tag}" + ("" if dn > 0.9999 else f": |n.n'| = {dn}"))
    rel = angles(Q, ax)
    doc = json.load(open(out))
    N = doc['samples']
    motors = [m for m in doc['motors'] if 'angles' in m]
    worst = 0.0
    for i, m in enumerate(motors):
        v = rel[:, i]
        vend = v[a + P] if a + P < len(v) else 2 * v[a + P - 1] - v[a + P - 2]
        delta = vend - v[a]
        delta -= 2 * math.pi * round(delta / (2 * math.pi))
        for j in range(N):
            x = P * j / N
            k = int(math.floor(x)); s_ = x - k
            # the test's own reference: the frames around the sample, seam spread linearly
            def w(q):
                q %= P
                return v[a + q] - delta * q / P
            ref = (1 - s_) * w(k) + s_ * w(k + 1)
            d = (m['angles'][j] - ref + math.pi) % (2 * math.pi) - math.pi
            tol = 1e-6 if s_ == 0 else 0.05
            worst = max(worst, abs(d) / tol)
    ok = worst <= 1
    print(("ok" if ok else "FAIL") + f" bvh-angles-{tag}" + ("" if ok else f": worst error {worst:.3g} x tolerance"))
    if frames == 'auto':
        print(f"info bvh-{tag}: cycle {a}..{b} ({P} frames), mismatch {s['loop_mismatch']:.3g}, "
              f"out-of-plane {s['out_of_plane']:.3f}, {s['seconds'] * 1000:.1f} ms")

main()
