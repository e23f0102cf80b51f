"""Independent re-simulation of `linkage robustness --trials-out` trials (numpy only).

Each trial's perturbed mechanism is assembled at t = 0 by continuation in the pin
coordinates from the unperturbed pose, then stepped through the cycle by Newton with
sub-steps; a lock is a step that cannot be followed, a flip a sign change of det J, a
correction much larger than the step's prediction, or a turn that does not close."""
import json, math, sys
import numpy as np

mech = json.load(open(sys.argv[1])); trials = json.load(open(sys.argv[2]))
comps = [c['id'] for c in mech['components']]; ci = {c: i for i, c in enumerate(comps)}
n = len(comps); N = mech['samples']
pins = [(ci[p['a']], ci[p['b']]) for p in mech['pins']]
pin_index = {p['id']: k for k, p in enumerate(mech['pins'])}
motors = []
for m in mech['motors']:
    k = pin_index[m['pin']]
    if 'angles' in m: motors.append((k, 'a', np.array(m['angles'])))
    else: motors.append((k, 's', (m.get('speed', 1), m.get('offset', 0))))
fixed = [i for i, c in enumerate(mech['components']) if c.get('fixed')]
fix0 = {i: np.array(mech['components'][i]['state']) for i in fixed}

def motor_angle(m, t):
    k, kind, v = m
    if kind == 's': return v[1] + 2 * math.pi * v[0] * t
    a = v; nn = len(a); ext = 2 * a[-1] - a[-2]; wind = 2 * math.pi * round((ext - a[0]) / (2 * math.pi))
    turns = math.floor(t); u = (t - turns) * nn; j = min(int(math.floor(u)), nn - 1); u -= j
    p = []
    for kk in range(4):
        idx = j - 1 + kk; sh = 0
        while idx < 0: idx += nn; sh -= wind
        while idx >= nn: idx -= nn; sh += wind
        p.append(a[idx] + sh)
    a0 = p[1]; a1 = .5 * (p[2] - p[0]); a2 = .5 * (2 * p[0] - 5 * p[1] + 4 * p[2] - p[3]); a3 = .5 * (-p[0] + 3 * p[1] - 3 * p[2] + p[3])
    return a0 + u * (a1 + u * (a2 + u * a3)) + turns * wind

def C_and_J(s, q, t):
    m = 3 * n; C = np.zeros(m); J = np.zeros((m, m)); r = 0
    for k, (a, b) in enumerate(pins):
        qa, qb = q[k, :2], q[k, 2:]
        ca, sa = math.cos(s[3*a]), math.sin(s[3*a]); cb, sb = math.cos(s[3*b]), math.sin(s[3*b])
        ra = np.array([ca*qa[0]-sa*qa[1], sa*qa[0]+ca*qa[1]]); rb = np.array([cb*qb[0]-sb*qb[1], sb*qb[0]+cb*qb[1]])
        C[r:r+2] = ra + s[3*a+1:3*a+3] - rb - s[3*b+1:3*b+3]
        J[r, 3*a] = -ra[1]; J[r+1, 3*a] = ra[0]; J[r, 3*a+1] = 1; J[r+1, 3*a+2] = 1
        J[r, 3*b] = rb[1]; J[r+1, 3*b] = -rb[0]; J[r, 3*b+1] = -1; J[r+1, 3*b+2] = -1
        r += 2
    for m_ in motors:
        a, b = pins[m_[0]]; C[r] = s[3*b] - s[3*a] - motor_angle(m_, t); J[r, 3*b] = 1; J[r, 3*a] = -1; r += 1
    for i in fixed:
        C[r:r+3] = s[3*i:3*i+3] - fix0[i]; J[r:r+3, 3*i:3*i+3] = np.eye(3); r += 3
    return C, J

def newton(s, q, t, iters=15):
    for _ in range(iters):
        C, J = C_and_J(s, q, t)
        if np.max(np.abs(C)) < 1e-11: return s, J, True
        try: s = s - np.linalg.solve(J, C)
        except np.linalg.LinAlgError: return s, J, False
    C, J = C_and_J(s, q, t)
    return s, J, np.max(np.abs(C)) < 1e-11

def follow(s, q0, q1, t0, t1, sign):
    """Continue the pose from (q0, t0) to (q1, t1): 'ok', 'lock' or 'flip'."""
    lam, h = 0.0, 1.0
    while lam < 1 - 1e-15:
        h = min(h, 1 - lam)
        s_new, J, ok = newton(s.copy(), q0 + (lam + h) * (q1 - q0), t0 + (lam + h) * (t1 - t0))
        move = np.max(np.abs(s_new - s)) if ok else np.inf
        if ok and np.sign(np.linalg.det(J)) == sign and move < 0.35 * L:
            s, lam, h = s_new, lam + h, min(2 * h, 1.0)
            continue
        h /= 2
        if h < 2 ** -14:
            if not ok: return s, 'lock'
            return s, 'flip'
    return s, 'ok'

q_ref = np.array([p['qa'] + p['qb'] for p in mech['pins']], float)
s0 = np.array([v for c in mech['components'] for v in c['state']], float)
xs = []
L = 1.0
s0, J0, ok = newton(s0, q_ref, 0.0, 50)
assert ok, "unperturbed pose"
pos = [s0[3*i+1:3*i+3] for i in range(n)]
L = 1.0
def markers(s):
    out = []
    for mk in mech['markers']:
        c = ci[mk['component']]; a = s[3*c]; q = mk['q']
        out.append((math.cos(a)*q[0]-math.sin(a)*q[1]+s[3*c+1], math.sin(a)*q[0]+math.cos(a)*q[1]+s[3*c+2]))
    return np.array(out)
def cycle(s, q):
    sign = np.sign(np.linalg.det(C_and_J(s, q, 0.0)[1])); traj = [markers(s)]; start = s.copy()
    for j in range(1, N + 1):
        s, res = follow(s, q, q, (j - 1) / N, j / N, sign)
        if res != 'ok': return res, None
        if j < N: traj.append(markers(s))
    d = start - s; d[0::3] = (d[0::3] + math.pi) % (2 * math.pi) - math.pi
    if np.max(np.abs(d[0::3])) > 1e-6 or np.max(np.abs(np.delete(d, np.s_[0::3]))) > 1e-6 * Lc: return 'flip', None
    return 'ok', np.array(traj)
Lc = mech['target']['characteristic_length'] if 'target' in mech else 1.0
L = Lc
res0, ref = cycle(s0.copy(), q_ref)
assert res0 == 'ok', res0
counts = {'ok': 0, 'lock': 0, 'flip': 0}; agree = 0; drift_diff = 0
for tr in trials['trials']:
    q = np.array(tr['pins'], float)
    sign = np.sign(np.linalg.det(J0))
    s, res = follow(s0.copy(), q_ref, q, 0.0, 0.0, sign)
    if res == 'ok': res, traj = cycle(s, q)
    counts[res] += 1
    mine = {'ok': 'ok', 'locked': 'lock', 'flipped': 'flip'}[tr['outcome']]
    agree += mine == res
    if res == 'ok' and mine == 'ok':
        d = np.max(np.linalg.norm(traj - ref, axis=2)) / Lc
        drift_diff = max(drift_diff, abs(d - tr['drift']))
print(json.dumps({"trials": len(trials['trials']), "independent": counts, "agree": agree, "max_drift_difference": drift_diff}))
