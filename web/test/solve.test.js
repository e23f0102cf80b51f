import { test } from 'node:test';
import assert from 'node:assert/strict';
import { simulate, solveLinear, characteristicLength, constraints } from '../geom/solve.js';
import { parseAssembly } from '../model/assembly.js';
import { applyCandidate, candidateView } from '../model/candidate.js';
import { transform } from '../geom/vec.js';
import { example, near, nearPoint, readJson } from './helpers.js';

/* A Grashof crank-rocker: crank 1, coupler 3.5, rocker 3, ground 4 (s + l = 5 < 6.5). */
const r2 = 1, r3 = 3.5, r4 = 3, d = 4, N = 36;

/* The coupler-rocker joint B for crank angle theta, on the upper branch. */
function jointB(theta) {
    const A = [r2 * Math.cos(theta), r2 * Math.sin(theta)];
    const O = [d, 0];
    const dx = O[0] - A[0], dy = O[1] - A[1];
    const D = Math.hypot(dx, dy);
    const a = (r3 * r3 - r4 * r4 + D * D) / (2 * D);
    const h = Math.sqrt(r3 * r3 - a * a);
    const m = [A[0] + (a * dx) / D, A[1] + (a * dy) / D];
    /* Upper branch: B to the left of A->O. */
    return { A, B: [m[0] - (h * dy) / D, m[1] + (h * dx) / D] };
}

function fourBarDoc() {
    const { A, B } = jointB(0);
    return {
        format: 'linkage-assembly', version: 1, samples: N, driver: 'drive',
        components: [
            { id: 'ground', state: [0, 0, 0], fixed: true, role: 'body' },
            { id: 'crank', state: [0, 0, 0], role: 'driver', segment: [[0, 0], [r2, 0]] },
            { id: 'coupler', state: [Math.atan2(B[1] - A[1], B[0] - A[0]), A[0], A[1]], segment: [[0, 0], [r3, 0]] },
            { id: 'rocker', state: [Math.atan2(B[1], B[0] - d), d, 0], segment: [[0, 0], [r4, 0]] },
        ],
        pins: [
            { id: 'axle', a: 'ground', qa: [0, 0], b: 'crank', qb: [0, 0] },
            { id: 'A', a: 'crank', qa: [r2, 0], b: 'coupler', qb: [0, 0] },
            { id: 'B', a: 'coupler', qa: [r3, 0], b: 'rocker', qb: [r4, 0] },
            { id: 'pivot', a: 'ground', qa: [d, 0], b: 'rocker', qb: [0, 0] },
        ],
        motors: [{ id: 'drive', pin: 'axle', speed: 1, offset: 0 }],
        markers: [{ id: 'B', component: 'coupler', q: [r3, 0] }],
    };
}

test('solveLinear: a 3x3 system that needs a pivot swap, and a singular one', () => {
    /* A x = b with x = (1, 2, 3); A[0][0] = 0 forces a row swap. */
    const x = solveLinear([Float64Array.from([0, 2, 1]), Float64Array.from([1, 1, 0]),
        Float64Array.from([2, 0, 3])], [7, 3, 11]);
    [1, 2, 3].forEach((v, i) => near(x[i], v, 1e-12, `x[${i}]`));
    assert.equal(solveLinear([Float64Array.from([1, 2]), Float64Array.from([2, 4])], [1, 2]), null);
});

test('the constraint Jacobian matches finite differences', () => {
    const m = parseAssembly(fourBarDoc());
    const s = [0.1, 0.01, -0.02, 0.3, 0.9, 0.2, -0.5, 4.1, 0.05, 1.9, 4.0, 0.1].slice(0, 12);
    const { C, J } = constraints(m, s, 3);
    assert.equal(C.length, 12);
    const h = 1e-7;
    for (let k = 0; k < s.length; k++) {
        const sp = s.slice(); sp[k] += h;
        const sm = s.slice(); sm[k] -= h;
        const cp = constraints(m, sp, 3).C, cm = constraints(m, sm, 3).C;
        for (let r = 0; r < C.length; r++) near(J[r][k], (cp[r] - cm[r]) / (2 * h), 1e-6, `J[${r}][${k}]`);
    }
});

test('a four-bar follows the closed-form circle intersection over a cycle', () => {
    const m = parseAssembly(fourBarDoc());
    const mo = simulate(m);
    assert.equal(mo.valid, true);
    assert.equal(mo.solved, N);
    for (let j = 0; j < N; j++) {
        const th = (2 * Math.PI * j) / N;
        const { A, B } = jointB(th);
        nearPoint(transform(mo.states.crank[j], [r2, 0]), A, 1e-8, `A at ${j}`);
        nearPoint(mo.markers.B[j], B, 1e-8, `B at ${j}`);
        nearPoint(transform(mo.states.rocker[j], [r4, 0]), B, 1e-8, `rocker tip at ${j}`);
        near(mo.states.crank[j][0], th, 1e-9, `crank angle at ${j}`);
    }
});

test('characteristic length is the RMS pin distance from the centroid', () => {
    const m = parseAssembly(fourBarDoc());
    const { B } = jointB(0);
    const pts = [[0, 0], [r2, 0], B, [d, 0]];
    const cx = pts.reduce((a, p) => a + p[0], 0) / 4, cy = pts.reduce((a, p) => a + p[1], 0) / 4;
    const L = Math.sqrt(pts.reduce((a, p) => a + (p[0] - cx) ** 2 + (p[1] - cy) ** 2, 0) / 4);
    near(characteristicLength(m), L, 1e-12);
});

test('replacing a joint motor by the missing link recovers the four-bar exactly', () => {
    /* The motorized dyad: crank + coupler with a joint motor that plays the four-bar. */
    const full = fourBarDoc();
    const angles = [...Array(N)].map((_, j) => {
        const th = (2 * Math.PI * j) / N;
        const { A, B } = jointB(th);
        return Math.atan2(B[1] - A[1], B[0] - A[0]) - th;
    });
    const dyad = {
        ...full,
        components: full.components.slice(0, 3),
        pins: full.pins.slice(0, 2),
        motors: [...full.motors, { id: 'elbow', pin: 'A', angles }],
    };
    const cand = { motor: 'elbow', a: 'ground', qa: [d, 0], b: 'coupler', qb: [r3, 0], length: r4 };
    const { doc, link, pins } = applyCandidate(dyad, cand);
    assert.equal(link, 'link');
    assert.deepEqual(pins, ['link-ground', 'link-coupler']);
    assert.deepEqual(doc.motors.map((m) => m.id), ['drive']);
    assert.equal(doc.components.length, 4);
    /* The input document is untouched. */
    assert.equal(dyad.motors.length, 2);
    const v = candidateView(dyad, cand);
    assert.equal(v.preview, true);
    assert.equal(v.motion.valid, true);
    for (let j = 0; j < N; j++) nearPoint(v.motion.markers.B[j], jointB((2 * Math.PI * j) / N).B, 1e-8, `B at ${j}`);
});

test('the preview of a satyr-leg candidate matches the core\'s motion of it', () => {
    const doc = example('satyr-leg');
    const fx = readJson('fixtures/satyr-shin-candidates.json');
    for (const c of fx.candidates) {
        const core = c.motion;
        const { motion: _, ...bare } = c;
        const v = candidateView(doc, bare);
        assert.equal(v.preview, true);
        assert.equal(v.motion.valid, true, `${c.a}-${c.b} valid`);
        const L = core.characteristic_length;
        let worst = 0;
        for (let j = 0; j < core.samples; j++) {
            const p = v.motion.markers['foot-tip'][j], q = core.markers['foot-tip'][j];
            worst = Math.max(worst, Math.hypot(p[0] - q[0], p[1] - q[1]) / L);
        }
        assert.ok(worst < 1e-6, `${c.a}-${c.b}: marker differs by ${worst} L`);
        /* With the motion in the answer, it is used as sent. */
        assert.equal(candidateView(doc, c).preview, false);
    }
});

test('an unknown component in a candidate is refused', () => {
    assert.throws(() => applyCandidate(example('satyr-leg'), { motor: 'shin-joint', a: 'x', b: 'foot', qa: [0, 0], qb: [0, 0], length: 1 }));
});
