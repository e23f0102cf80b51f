import { test } from 'node:test';
import assert from 'node:assert/strict';
import * as M from '../model/motion.js';
import { parseAssembly } from '../model/assembly.js';
import { example, near, nearPoint, readJson } from './helpers.js';

test('unwrapMotion accepts the document or {motion}', () => {
    const doc = { format: 'linkage-motion', samples: 2, states: { a: [[0, 0, 0], [1, 1, 1]] } };
    assert.equal(M.unwrapMotion(doc).samples, 2);
    assert.equal(M.unwrapMotion({ motion: doc }).samples, 2);
    assert.equal(M.unwrapMotion({ motion: { states: { a: [[0, 0, 0]] } } }).samples, 1);
    assert.equal(M.unwrapMotion({ error: {} }), null);
    assert.equal(M.unwrapMotion(null), null);
});

test('stateAt interpolates between samples and wraps periodically', () => {
    const n = 4;
    /* A crank turning one full cycle: alpha = 2 pi j / n, centre fixed. */
    const states = { c: [...Array(n)].map((_, j) => [2 * Math.PI * j / n, j, 0]) };
    const m = { samples: n, states };
    const s = M.stateAt(m, 'c', 1.5);
    near(s[0], 2 * Math.PI * 1.5 / n, 1e-12, 'alpha');
    near(s[1], 1.5, 1e-12, 'x');
    /* From the last sample to the first the angle goes forward, not back round. */
    const w = M.stateAt(m, 'c', 3.5);
    near(w[0], 2 * Math.PI * 3.5 / n, 1e-12, 'alpha across the wrap');
    near(w[1], 1.5, 1e-12, 'x across the wrap');
    assert.deepEqual(M.stateAt(m, 'c', -1), states.c[3]);
    assert.deepEqual(M.stateAt(m, 'c', 8), states.c[0]);
    assert.equal(M.stateAt(m, 'nope', 0), null);
    assert.equal(M.wrapTime(-0.5, 4), 3.5);
});

test('poseAt falls back to rest states; marker paths and target paths', () => {
    const model = parseAssembly(example('satyr-leg'));
    const motion = readJson('fixtures/satyr-motion.json');
    const pose = M.poseAt(model, motion, 10);
    assert.deepEqual(pose.get('thigh'), motion.states.thigh[10]);
    const rest = M.poseAt(model, null, 10);
    assert.deepEqual(rest.get('thigh'), model.compById.get('thigh').state);
    assert.equal(M.markerPath(motion, 'foot-tip').length, 100);
    nearPoint(M.markerAt(motion, 'foot-tip', 10.5), [
        (motion.markers['foot-tip'][10][0] + motion.markers['foot-tip'][11][0]) / 2,
        (motion.markers['foot-tip'][10][1] + motion.markers['foot-tip'][11][1]) / 2], 1e-12);
    /* Without a target the design's own motion is its target. */
    assert.equal(M.targetPaths(model, motion), motion.markers);
    const withTarget = parseAssembly({ ...example('satyr-leg'), target: { markers: { 'foot-tip': [[1, 2]] } } });
    assert.deepEqual(M.targetPaths(withTarget, motion), { 'foot-tip': [[1, 2]] });
});

test('motion bounds hold every marker point', () => {
    const model = parseAssembly(example('satyr-leg'));
    const motion = readJson('fixtures/satyr-motion.json');
    const b = M.motionBounds(model, motion);
    for (const p of motion.markers['foot-tip']) {
        assert.ok(p[0] >= b.minX && p[0] <= b.maxX && p[1] >= b.minY && p[1] <= b.maxY);
    }
    /* The body outline reaches x = 140. */
    assert.ok(b.maxX >= 140);
});

test('lowPoints finds the minima of a periodic curve, lowest first', () => {
    const n = 100;
    /* Two dips: at j = 25 (depth 0.5) and j = 75 (depth 0.8). */
    const v = [...Array(n)].map((_, j) => 1 - 0.5 * Math.exp(-((j - 25) ** 2) / 20) -
        0.8 * Math.exp(-((j - 75) ** 2) / 20));
    assert.deepEqual(M.lowPoints(v).map((p) => p.index), [75, 25]);
    assert.deepEqual(M.lowPoints(v, 1).map((p) => p.index), [75]);
    /* cos has one minimum per period: at j = n/2 for cos(2 pi j/n). */
    const c = [...Array(n)].map((_, j) => 2 + Math.cos(2 * Math.PI * j / n));
    assert.deepEqual(M.lowPoints(c), [{ index: 50, value: 1 }]);
    /* A minimum across the wrap at j = 0. */
    const w = [...Array(n)].map((_, j) => 2 - Math.cos(2 * Math.PI * j / n));
    assert.equal(M.lowPoints(w)[0].index, 0);
    /* A plateau counts once, at its first sample. */
    assert.deepEqual(M.lowPoints([3, 1, 1, 1, 3, 4]), [{ index: 1, value: 1 }]);
    assert.deepEqual(M.lowPoints([2, 2, 2]), [{ index: 0, value: 2 }]);
    assert.deepEqual(M.lowPoints([]), []);
    /* Only dips below the fraction of the mean, but always the lowest. */
    assert.deepEqual(M.lowPoints(v, 3, 0.5).map((p) => p.index), [75]);
});

test('minimum ignores non-finite values', () => {
    assert.deepEqual(M.minimum([3, null, 0.5, NaN, 2]), { index: 2, value: 0.5 });
    assert.equal(M.minimum([]), null);
});
