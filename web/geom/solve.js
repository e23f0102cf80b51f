/*
 * A small kinematic solver for previews: it steps an assembly (model/assembly.js) through
 * one cycle, sample by sample, solving the constraints of FORMAT.md (pins, motors, fixed
 * components) for the component states with Newton's method, warm-started from the last
 * two samples. The service's core is the reference; the editor uses this only to animate
 * a candidate whose motion the service did not send, so it favours small and plain over
 * fast: dense Gaussian elimination with partial pivoting on the square system, and a
 * damped least-squares step where that system is singular.
 */
import { transform } from './vec.js';

const TWO_PI = 2 * Math.PI;

/* The motor angle alpha_b - alpha_a of `motor` at sample `j` of `n`. */
export function motorAngle(motor, j, n) {
    if (motor.kind === 'joint') return motor.angles[((j % n) + n) % n];
    return motor.offset + TWO_PI * motor.speed * (j / n);
}

/*
 * The constraint system of `model` compiled into flat arrays once, so that each Newton
 * iteration evaluates residuals and Jacobian into preallocated buffers.
 */
export function compileSystem(model) {
    const n = model.components.length;
    const idx = (id) => model.compById.get(id).index;
    const pins = model.pins.map((p) => [idx(p.a), p.qa[0], p.qa[1], idx(p.b), p.qb[0], p.qb[1]]);
    const motors = model.motors.map((m) => {
        const p = model.pinById.get(m.pin);
        return { ia: idx(p.a), ib: idx(p.b), motor: m };
    });
    const fixed = model.components.filter((c) => c.fixed);
    const rows = 2 * pins.length + motors.length + 3 * fixed.length;
    return { n, cols: 3 * n, rows, pins, motors, fixed, samples: model.samples,
        nLen: 2 * pins.length, C: new Float64Array(rows), J: new Float64Array(rows * 3 * n) };
}

/*
 * Evaluate the residuals sys.C and Jacobian sys.J (row-major, rows x 3n) at state vector
 * `s` (alpha, x, y per component in model order) for sample `j`: pins first, then
 * motors, then fixed components, as FORMAT.md stacks them.
 */
export function evaluate(sys, s, j) {
    const { C, J, cols } = sys;
    J.fill(0);
    let r = 0;
    for (const [ia, ua, va, ib, ub, vb] of sys.pins) {
        const ca = Math.cos(s[3 * ia]), sa = Math.sin(s[3 * ia]);
        const cb = Math.cos(s[3 * ib]), sb = Math.sin(s[3 * ib]);
        const ax = ca * ua - sa * va, ay = sa * ua + ca * va;
        const bx = cb * ub - sb * vb, by = sb * ub + cb * vb;
        C[r] = ax + s[3 * ia + 1] - bx - s[3 * ib + 1];
        C[r + 1] = ay + s[3 * ia + 2] - by - s[3 * ib + 2];
        /* d(R q)/d alpha = perp(R q). */
        const o0 = r * cols, o1 = (r + 1) * cols;
        J[o0 + 3 * ia] += -ay;
        J[o0 + 3 * ia + 1] += 1;
        J[o0 + 3 * ib] -= -by;
        J[o0 + 3 * ib + 1] -= 1;
        J[o1 + 3 * ia] += ax;
        J[o1 + 3 * ia + 2] += 1;
        J[o1 + 3 * ib] -= bx;
        J[o1 + 3 * ib + 2] -= 1;
        r += 2;
    }
    for (const { ia, ib, motor } of sys.motors) {
        C[r] = s[3 * ib] - s[3 * ia] - motorAngle(motor, j, sys.samples);
        J[r * cols + 3 * ib] += 1;
        J[r * cols + 3 * ia] -= 1;
        r++;
    }
    for (const c of sys.fixed) {
        for (let k = 0; k < 3; k++) {
            C[r] = s[3 * c.index + k] - c.state[k];
            J[r * cols + 3 * c.index + k] = 1;
            r++;
        }
    }
}

/*
 * Residuals C (array) and Jacobian J (array of rows) of `model`'s constraints at `s` for
 * sample `j`; the convenient form of evaluate() for tests and one-off use.
 */
export function constraints(model, s, j) {
    const sys = compileSystem(model);
    evaluate(sys, s, j);
    const J = [];
    for (let r = 0; r < sys.rows; r++) J.push(sys.J.slice(r * sys.cols, (r + 1) * sys.cols));
    return { C: [...sys.C], J };
}

/*
 * Solve the square system A x = b by Gaussian elimination with partial pivoting. `A` is
 * an array of rows or a flat row-major Float64Array of n * n; both `A` and `b` are
 * overwritten. Returns x, or null when a pivot is below `eps` times the largest entry
 * (singular to working precision).
 */
export function solveLinear(A, b, eps = 1e-12) {
    const n = b.length;
    const M = A instanceof Float64Array ? A : Float64Array.from(A.flatMap((r) => [...r]));
    let amax = 0;
    for (let i = 0; i < M.length; i++) amax = Math.max(amax, Math.abs(M[i]));
    if (amax === 0) return null;
    for (let k = 0; k < n; k++) {
        let p = k;
        for (let i = k + 1; i < n; i++) if (Math.abs(M[i * n + k]) > Math.abs(M[p * n + k])) p = i;
        if (Math.abs(M[p * n + k]) <= eps * amax) return null;
        if (p !== k) {
            for (let c = 0; c < n; c++) {
                const t = M[p * n + c];
                M[p * n + c] = M[k * n + c];
                M[k * n + c] = t;
            }
            const t = b[p];
            b[p] = b[k];
            b[k] = t;
        }
        const piv = M[k * n + k];
        for (let i = k + 1; i < n; i++) {
            const f = M[i * n + k] / piv;
            if (f === 0) continue;
            for (let c = k; c < n; c++) M[i * n + c] -= f * M[k * n + c];
            b[i] -= f * b[k];
        }
    }
    const x = new Float64Array(n);
    for (let i = n - 1; i >= 0; i--) {
        let v = b[i];
        for (let c = i + 1; c < n; c++) v -= M[i * n + c] * x[c];
        x[i] = v / M[i * n + i];
    }
    return x;
}

/* The damped least-squares step (J^T J + mu I) dx = -J^T C for a non-square system. */
function dampedStep(sys, mu) {
    const { C, J, cols, rows } = sys;
    const A = new Float64Array(cols * cols);
    const b = new Float64Array(cols);
    for (let r = 0; r < rows; r++) {
        const o = r * cols;
        for (let i = 0; i < cols; i++) {
            const v = J[o + i];
            if (v === 0) continue;
            b[i] -= v * C[r];
            for (let k = 0; k < cols; k++) A[i * cols + k] += v * J[o + k];
        }
    }
    for (let i = 0; i < cols; i++) A[i * cols + i] += mu;
    return solveLinear(A, b, 0);
}

/* The largest residual, lengths measured in units of `L`. */
function residualNorm(sys, L) {
    const { C, nLen } = sys;
    const nm = sys.motors.length;
    let r = 0;
    for (let i = 0; i < C.length; i++) {
        const isLength = i < nLen || (i >= nLen + nm && (i - nLen - nm) % 3 !== 0);
        r = Math.max(r, Math.abs(isLength ? C[i] / L : C[i]));
    }
    return r;
}

/*
 * Newton iterations on sample `j` from state vector `s` (changed in place), with the
 * step halved while it does not lower the residual. Converged when every pin residual is
 * below tol * L (L: the characteristic length) and every angle residual below tol.
 * `sys` is compileSystem(model), or a model. Returns {ok, residual, iterations}.
 */
export function solveSample(sys, s, j, L = 1, tol = 1e-10, maxIter = 40) {
    if (!sys.pins || !sys.J) sys = compileSystem(sys);
    const { cols, rows } = sys;
    evaluate(sys, s, j);
    let res = residualNorm(sys, L);
    const trial = new Float64Array(cols);
    for (let it = 0; it < maxIter; it++) {
        if (res < tol) return { ok: true, residual: res, iterations: it };
        let dx = rows === cols
            ? solveLinear(Float64Array.from(sys.J), Float64Array.from(sys.C, (v) => -v)) : null;
        if (!dx) dx = dampedStep(sys, 1e-9 * L * L);
        if (!dx) return { ok: false, residual: res, iterations: it };
        let t = 1;
        for (let k = 0; k < 12; k++) {
            for (let i = 0; i < cols; i++) trial[i] = s[i] + t * dx[i];
            evaluate(sys, trial, j);
            const r = residualNorm(sys, L);
            if (r < res || k === 11) {
                res = r;
                break;
            }
            t /= 2;
        }
        for (let i = 0; i < cols; i++) s[i] = trial[i];
    }
    return { ok: res < tol, residual: res, iterations: maxIter };
}

/* The characteristic length of FORMAT.md: RMS distance of the pins (side a) at t = 0. */
export function characteristicLength(model) {
    const pts = model.pins.map((p) => transform(model.compById.get(p.a).state, p.qa));
    if (!pts.length) return 1;
    const cx = pts.reduce((a, p) => a + p[0], 0) / pts.length;
    const cy = pts.reduce((a, p) => a + p[1], 0) / pts.length;
    const L = Math.sqrt(pts.reduce((a, p) => a + (p[0] - cx) ** 2 + (p[1] - cy) ** 2, 0) /
        pts.length);
    return L > 0 ? L : 1;
}

/*
 * Simulate `model` over its samples. Returns a linkage-motion-shaped object {format,
 * samples, solved, valid, characteristic_length, states: {id: [[alpha, x, y]...]},
 * markers: {id: [[x, y]...]}, events, source: 'preview'}; `solved` counts the samples
 * solved before the first failure (the rest repeat the last good pose, `valid` false).
 */
export function simulate(model, options = {}) {
    const n = model.components.length;
    const N = model.samples;
    const L = characteristicLength(model);
    const sys = compileSystem(model);
    const s = new Float64Array(3 * n);
    model.components.forEach((c, i) => {
        s[3 * i] = c.state[0];
        s[3 * i + 1] = c.state[1];
        s[3 * i + 2] = c.state[2];
    });
    const states = Object.fromEntries(model.components.map((c) => [c.id, []]));
    const events = [];
    let solved = 0;
    let prev = null, prev2 = null;
    for (let j = 0; j < N; j++) {
        if (prev && prev2) for (let i = 0; i < s.length; i++) s[i] = 2 * prev[i] - prev2[i];
        else if (prev) for (let i = 0; i < s.length; i++) s[i] = prev[i];
        let r = solveSample(sys, s, j, L, options.tol || 1e-10);
        if (!r.ok && prev) {
            /* Retry from the last pose without extrapolation. */
            for (let i = 0; i < s.length; i++) s[i] = prev[i];
            r = solveSample(sys, s, j, L, options.tol || 1e-10);
        }
        if (!r.ok) {
            events.push({ sample: j, kind: 'no_convergence',
                detail: `residual ${r.residual.toExponential(2)}` });
            break;
        }
        solved++;
        prev2 = prev;
        prev = s.slice();
        model.components.forEach((c, i) => states[c.id].push([s[3 * i], s[3 * i + 1], s[3 * i + 2]]));
    }
    for (let j = solved; j < N && solved > 0; j++)
        for (const c of model.components) states[c.id].push(states[c.id][solved - 1]);
    const markers = {};
    for (const m of model.markers)
        markers[m.id] = states[m.component].map((st) => transform(st, m.q));
    return { format: 'linkage-motion', version: 1, samples: N, solved,
        valid: solved === N, characteristic_length: L, states, markers, events,
        source: 'preview' };
}
