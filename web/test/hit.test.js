import { test } from 'node:test';
import assert from 'node:assert/strict';
import * as H from '../geom/hit.js';
import { parseAssembly, sceneGeometry, restPose } from '../model/assembly.js';
import { transform } from '../geom/vec.js';
import { example, near } from './helpers.js';

test('distance to a segment: interior, beyond the ends, degenerate', () => {
    near(H.distToSegment([5, 3], [0, 0], [10, 0]), 3, 1e-15);
    near(H.distToSegment([-3, 4], [0, 0], [10, 0]), 5, 1e-15);
    near(H.distToSegment([13, -4], [0, 0], [10, 0]), 5, 1e-15);
    near(H.distToSegment([3, 4], [0, 0], [0, 0]), 5, 1e-15);
    /* Diagonal segment: distance of (0, 2) to the line y = x is sqrt(2). */
    near(H.distToSegment([0, 2], [-5, -5], [5, 5]), Math.SQRT2, 1e-14);
});

test('polyline and polygon distances', () => {
    const sq = [[0, 0], [4, 0], [4, 4], [0, 4]];
    near(H.distToPolyline([2, 5], sq, false), 1, 1e-15); /* open: top edge is 4,4-0,4 */
    near(H.distToPolyline([-1, 2], sq, false), Math.sqrt(5), 1e-15); /* left edge missing when open */
    near(H.distToPolyline([-1, 2], sq, true), 1, 1e-15);
    assert.equal(H.pointInPolygon([2, 2], sq), true);
    assert.equal(H.pointInPolygon([5, 2], sq), false);
    assert.equal(H.distToPolygon([2, 2], sq), 0);
    near(H.distToPolygon([7, 8], sq), 5, 1e-15);
    /* A concave polygon: the notch is outside. */
    const u = [[0, 0], [6, 0], [6, 6], [4, 6], [4, 2], [2, 2], [2, 6], [0, 6]];
    assert.equal(H.pointInPolygon([3, 4], u), false);
    near(H.distToPolygon([3, 4], u), 1, 1e-15);
    assert.equal(H.distToPolyline([0, 0], []), Infinity);
});

const scene = {
    motors: [{ id: 'm1', at: [0, 0] }, { id: 'drv', at: [50, 0], kind: 'driver' }],
    markers: [{ id: 'tip', at: [100, 0] }],
    components: [
        { id: 'body', kind: 'outline', points: [[-20, -20], [120, -20], [120, 20], [-20, 20]] },
        { id: 'bone', kind: 'segment', points: [[0, 0], [100, 0]] },
        { id: 'arm', kind: 'segment', points: [[0, 10], [100, 10]] },
    ],
};

test('a motor wins within tolerance, the nearest one', () => {
    assert.deepEqual(H.hitTest(scene, [1, 1], 3), { kind: 'motor', id: 'm1', distance: Math.SQRT2 });
    const h = H.hitTest(scene, [49, 0], 3);
    assert.equal(h.id, 'drv');
    /* The driver can be excluded; then the bone under it is picked. */
    const g = H.hitTest(scene, [49, 0], 3, undefined, (m) => m.kind !== 'driver');
    assert.deepEqual(g, { kind: 'component', id: 'bone', distance: 0 });
});

test('a marker beats the component it sits on', () => {
    assert.equal(H.hitTest(scene, [99, 1], 3).id, 'tip');
    assert.equal(H.hitTest(scene, [99, 1], 3, ['component']).id, 'bone');
});

test('a bar in front of an outline wins; the outline is hit inside it', () => {
    assert.deepEqual(H.hitTest(scene, [30, 8], 3, ['component']),
        { kind: 'component', id: 'arm', distance: 2 });
    assert.deepEqual(H.hitTest(scene, [30, 5], 3, ['component']),
        { kind: 'component', id: 'body', distance: 0 });
    assert.equal(H.hitTest(scene, [300, 300], 3), null);
    /* Near the outline's edge from outside counts as a bar-like hit. */
    assert.deepEqual(H.hitTest(scene, [130, 0], 11, ['component']),
        { kind: 'component', id: 'body', distance: 10 });
});

test('hit-testing the satyr leg at rest finds its motors and bones', () => {
    const m = parseAssembly(example('satyr-leg'));
    const g = sceneGeometry(m, restPose(m));
    /* The knee (shin-joint) is at the thigh's local (100, 0). */
    const thigh = m.compById.get('thigh');
    const knee = transform(thigh.state, [100, 0]);
    assert.equal(H.hitTest(g, [knee[0] + 1, knee[1]], 4).id, 'shin-joint');
    /* Halfway down the shin is the shin. */
    const shin = m.compById.get('shin');
    const mid = transform(shin.state, [47.5, 0]);
    assert.deepEqual(H.hitTest(g, mid, 4), { kind: 'component', id: 'shin', distance: H.distToSegment(mid, transform(shin.state, [0, 0]), transform(shin.state, [95, 0])) });
    /* Inside the body, away from bars: the body. */
    assert.equal(H.hitTest(g, [120, 40], 4).id, 'body');
});
