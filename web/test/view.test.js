import { test } from 'node:test';
import assert from 'node:assert/strict';
import * as V from '../geom/view.js';
import { near, nearPoint } from './helpers.js';

test('a new view puts the world origin at the centre, y up', () => {
    const v = V.createView(800, 600, 2, 4);
    assert.deepEqual(V.toScreen(v, [0, 0]), [400, 300]);
    assert.deepEqual(V.toScreen(v, [10, 5]), [440, 280]);
    assert.deepEqual(V.toWorld(v, [440, 280]), [10, 5]);
    assert.equal(V.toScreenLength(v, 2.5), 10);
    assert.equal(V.toWorldLength(v, 10), 2.5);
});

test('toWorld inverts toScreen after pans and zooms', () => {
    let v = V.createView(640, 480, 1.5, 0.7);
    v = V.pan(v, 33, -12);
    v = V.zoomAt(v, 3.1, [100, 50]);
    const p = [-17.25, 42.5];
    nearPoint(V.toWorld(v, V.toScreen(v, p)), p, 1e-12);
});

test('pan moves the screen image of every world point by the drag', () => {
    const v = V.createView(500, 500, 1, 2);
    const w = V.pan(v, 15, -7);
    const p = [3, 4];
    const a = V.toScreen(v, p), b = V.toScreen(w, p);
    assert.deepEqual([b[0] - a[0], b[1] - a[1]], [15, -7]);
});

test('zoomAt keeps the world point under the cursor fixed', () => {
    const v = V.createView(800, 600, 1, 1);
    const at = [123, 456];
    const before = V.toWorld(v, at);
    const z = V.zoomAt(v, 2.5, at);
    near(z.scale, 2.5, 1e-15, 'scale');
    nearPoint(V.toWorld(z, at), before, 1e-12, 'fixed point');
    /* Distances scale by the factor. */
    const d0 = V.toScreen(v, [1, 0])[0] - V.toScreen(v, [0, 0])[0];
    const d1 = V.toScreen(z, [1, 0])[0] - V.toScreen(z, [0, 0])[0];
    near(d1 / d0, 2.5, 1e-12, 'ratio');
});

test('zoomAt clamps the scale and still keeps the fixed point', () => {
    const v = V.createView(100, 100, 1, V.MAX_SCALE / 2);
    const z = V.zoomAt(v, 10, [10, 20]);
    assert.equal(z.scale, V.MAX_SCALE);
    nearPoint(V.toWorld(z, [10, 20]), V.toWorld(v, [10, 20]), 1e-9);
});

test('wheel factor: one notch down zooms out by 1.2, up zooms in', () => {
    near(V.wheelFactor(100), 1 / 1.2, 1e-15);
    near(V.wheelFactor(-100), 1.2, 1e-15);
    near(V.wheelFactor(-1, 1), Math.pow(1.2, 0.16), 1e-15);
    assert.equal(V.wheelFactor(0), 1);
});

test('pinch: spreading two fingers to twice the distance doubles the scale', () => {
    const v = V.createView(400, 400, 1, 1);
    const z = V.pinch(v, [150, 200], [250, 200], [100, 200], [300, 200]);
    near(z.scale, 2, 1e-15);
    /* The midpoint did not move, so the world point under it stays. */
    nearPoint(V.toWorld(z, [200, 200]), V.toWorld(v, [200, 200]), 1e-12);
    /* Moving both fingers pans. */
    const p = V.pinch(v, [150, 200], [250, 200], [160, 230], [260, 230]);
    near(p.scale, 1, 1e-15);
    nearPoint(V.toScreen(p, [0, 0]), [210, 230], 1e-12);
});

test('fit centres the bounds and fills the tighter direction', () => {
    const v = V.createView(800, 600, 2);
    const b = { minX: -50, minY: 0, maxX: 150, maxY: 100 };
    const f = V.fit(v, b, 20);
    /* Width 200 into 760 px -> 3.8; height 100 into 560 px -> 5.6; the smaller wins. */
    near(f.scale, 3.8, 1e-12, 'scale');
    nearPoint(V.toScreen(f, [50, 50]), [400, 300], 1e-9, 'centre');
    nearPoint(V.toScreen(f, [-50, 50]), [20, 300], 1e-9, 'left edge');
    assert.equal(f.dpr, 2);
    /* A single point is fitted as a minimum-size box. */
    const g = V.fit(v, { minX: 5, minY: 5, maxX: 5, maxY: 5 }, 0, 10);
    near(g.scale, 60, 1e-12);
    assert.equal(V.fit(v, null), v);
});

test('resize keeps the centre world point and the scale', () => {
    let v = V.pan(V.createView(800, 600, 1, 3), 40, 10);
    const c = V.toWorld(v, [400, 300]);
    const r = V.resize(v, 1000, 500, 2);
    assert.equal(r.scale, 3);
    nearPoint(V.toWorld(r, [500, 250]), c, 1e-12);
    assert.equal(r.dpr, 2);
});

test('high-DPI: backing store in device pixels, drawing in CSS pixels', () => {
    const v = V.createView(801, 600, 1.5);
    assert.deepEqual(V.backingSize(v), { width: 1202, height: 900 });
    assert.deepEqual(V.pixelTransform(v), [1.5, 0, 0, 1.5, 0, 0]);
    assert.equal(V.createView(10, 10, 0).dpr, 1);
});

test('visibleBounds is the world rectangle of the canvas', () => {
    const v = V.createView(200, 100, 1, 2);
    assert.deepEqual(V.visibleBounds(v), { minX: -50, minY: -25, maxX: 50, maxY: 25 });
});
