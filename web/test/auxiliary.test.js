import { test } from 'node:test';
import assert from 'node:assert/strict';
import { defaultJoint, planDyad, dyadJoint, pinCentroid } from '../model/auxiliary.js';
import { parseAssembly } from '../model/assembly.js';
import { example, near, nearPoint } from './helpers.js';

test('the default joint is the right-angle corner away from the centroid', () => {
    /* a-b along x from (0,0) to (2,0): the corner is (1, 1) or (1, -1). */
    nearPoint(defaultJoint([0, 0], [2, 0], [1, -5]), [1, 1], 1e-15);
    nearPoint(defaultJoint([0, 0], [2, 0], [1, 5]), [1, -1], 1e-15);
});

test('dyadJoint: a 3-4-5 triangle on either side, and out of reach', () => {
    nearPoint(dyadJoint([0, 0], [5, 0], 3, 4, 1), [1.8, 2.4], 1e-12);
    nearPoint(dyadJoint([0, 0], [5, 0], 3, 4, -1), [1.8, -2.4], 1e-12);
    /* Rotated: the same triangle stands on the segment (0,0)-(0,5). */
    nearPoint(dyadJoint([0, 0], [0, 5], 3, 4, 1), [-2.4, 1.8], 1e-12);
    assert.equal(dyadJoint([0, 0], [8, 0], 3, 4, 1), null);
    assert.equal(dyadJoint([0, 0], [0.5, 0], 3, 4, 1), null);
});

test('planDyad on satyr-leg: equal links, and the joint found again at rest', () => {
    const m = parseAssembly(example('satyr-leg'));
    const d = planDyad(m, 'thigh', [50, 0], 'shin', [50, 0]);
    near(d.la, d.lb, 1e-9);
    near(d.la, Math.hypot(d.wb[0] - d.wa[0], d.wb[1] - d.wa[1]) / Math.SQRT2, 1e-9);
    nearPoint(dyadJoint(d.wa, d.wb, d.la, d.lb, d.side), d.joint, 1e-9);
    const c = pinCentroid(m);
    const mid = [(d.wa[0] + d.wb[0]) / 2, (d.wa[1] + d.wb[1]) / 2];
    assert.ok((d.joint[0] - mid[0]) * (mid[0] - c[0]) + (d.joint[1] - mid[1]) * (mid[1] - c[1]) >= 0,
        'the joint points away from the centroid');
});
