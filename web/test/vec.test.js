import { test } from 'node:test';
import assert from 'node:assert/strict';
import * as v from '../geom/vec.js';
import { near, nearPoint } from './helpers.js';

test('basic vector algebra', () => {
    assert.deepEqual(v.add([1, 2], [3, 5]), [4, 7]);
    assert.deepEqual(v.sub([1, 2], [3, 5]), [-2, -3]);
    assert.deepEqual(v.scale([1, -2], 3), [3, -6]);
    assert.equal(v.dot([1, 2], [3, 4]), 11);
    assert.equal(v.cross([1, 0], [0, 1]), 1);
    assert.equal(v.cross([0, 1], [1, 0]), -1);
    assert.equal(v.length([3, 4]), 5);
    assert.equal(v.distance([1, 1], [4, 5]), 5);
    assert.deepEqual(v.normalize([0, 0]), [0, 0]);
    nearPoint(v.normalize([3, 4]), [0.6, 0.8], 1e-15);
    assert.deepEqual(v.perp([2, 3]), [-3, 2]);
    assert.deepEqual(v.lerp([0, 0], [10, -4], 0.25), [2.5, -1]);
});

test('rotate by a quarter and by 30 degrees', () => {
    nearPoint(v.rotate([1, 0], Math.PI / 2), [0, 1], 1e-15);
    nearPoint(v.rotate([2, 0], Math.PI / 6), [Math.sqrt(3), 1], 1e-15);
});

test('transform is R(alpha) q + t and untransform inverts it', () => {
    const s = [Math.PI / 2, 10, 20];
    nearPoint(v.transform(s, [3, 0]), [10, 23], 1e-12);
    nearPoint(v.transform(s, [0, 3]), [7, 20], 1e-12);
    const s2 = [-1.234, 5.5, -7];
    const q = [12.5, -3.25];
    nearPoint(v.untransform(s2, v.transform(s2, q)), q, 1e-12);
});

test('angleDelta wraps into (-pi, pi]', () => {
    near(v.angleDelta(0.1, 2 * Math.PI - 0.1), -0.2, 1e-12);
    near(v.angleDelta(3, -3), 2 * Math.PI - 6, 1e-12);
    near(v.angleDelta(0, Math.PI), Math.PI, 1e-15);
    near(v.angleDelta(0, -Math.PI), Math.PI, 1e-15);
});

test('bounds and union', () => {
    assert.equal(v.bounds([]), null);
    assert.deepEqual(v.bounds([[1, 2], [-3, 5], [0, -1]]), { minX: -3, minY: -1, maxX: 1, maxY: 5 });
    assert.deepEqual(v.bounds([[NaN, 1], [2, 3]]), { minX: 2, minY: 3, maxX: 2, maxY: 3 });
    assert.deepEqual(v.unionBounds(null, { minX: 0, minY: 0, maxX: 1, maxY: 1 }),
        { minX: 0, minY: 0, maxX: 1, maxY: 1 });
    assert.deepEqual(v.unionBounds({ minX: 0, minY: 0, maxX: 1, maxY: 1 },
        { minX: -1, minY: 0.5, maxX: 0.5, maxY: 3 }), { minX: -1, minY: 0, maxX: 1, maxY: 3 });
});
