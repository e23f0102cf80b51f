/*
 * Drawing without a browser: a recording context stands in for CanvasRenderingContext2D
 * and the tests check where and in which colour things were drawn.
 */
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { drawScene, crankHandle, drawMotors, drawSigmaPlot, plotArea, sampleToX, xToSample,
    niceMax, valueToY, gridSpacing, drawPath } from '../draw/index.js';
import { colors } from '../draw/style.js';
import { parseAssembly, restPose, sceneGeometry } from '../model/assembly.js';
import { createView, fit, toScreen } from '../geom/view.js';
import { motionBounds, poseAt, lowPoints } from '../model/motion.js';
import { example, near, nearPoint, readJson, recorder } from './helpers.js';

test('every joint motor of satyr-leg is a red dot at its pin on screen', () => {
    const m = parseAssembly(example('satyr-leg'));
    const motion = readJson('fixtures/satyr-motion.json');
    const pose = poseAt(m, motion, 30);
    const view = fit(createView(800, 600, 2), motionBounds(m, motion));
    const { ctx, log } = recorder();
    const g = drawScene(ctx, view, { model: m, pose, motionPaths: motion.markers, targetPaths: motion.markers });
    const red = log.arcs.filter((a) => a.color === colors.motor);
    assert.equal(red.length, 3);
    for (const mo of g.motors.filter((x) => x.kind === 'joint')) {
        const q = toScreen(view, mo.at);
        assert.ok(red.some((a) => Math.hypot(a.x - q[0], a.y - q[1]) < 1e-9), `${mo.id} drawn at its pin`);
    }
    /* The design colour traces the foot path; the target is green, drawn before it. */
    const green = log.strokes.findIndex((s) => s.color === colors.target);
    const blue = log.strokes.findIndex((s) => s.color === colors.design && s.path.length === 100);
    assert.ok(green >= 0 && blue > green);
    nearPoint(log.strokes[blue].path[0].slice(1), toScreen(view, motion.markers['foot-tip'][0]), 1e-9);
});

test('a selected motor gets the selection halo, the driver is not red', () => {
    const { ctx, log } = recorder();
    const view = createView(100, 100);
    drawMotors(ctx, view, [{ id: 'a', at: [0, 0], kind: 'joint' }, { id: 'd', at: [10, 0], kind: 'driver' }], { selected: 'a' });
    assert.deepEqual(log.arcs.map((a) => a.color), [colors.selection, colors.motor, '#ffffff']);
    assert.ok(log.arcs[0].r > log.arcs[1].r);
});

test('the crank handle is the crank end farthest from the axle and turns with the driver', () => {
    const m = parseAssembly(example('satyr-leg'));
    const motion = readJson('fixtures/satyr-motion.json');
    const c0 = crankHandle(m, poseAt(m, motion, 0));
    nearPoint(c0.axle, [70, 30], 1e-6);
    nearPoint(c0.handle, [95, 30], 1e-6);
    const c25 = crankHandle(m, poseAt(m, motion, 25));
    /* A quarter turn counter-clockwise: the handle is above the axle. */
    nearPoint(c25.handle, [70, 55], 1e-6);
    assert.equal(c25.direction, 1);
});

test('sample <-> x mapping of the plots inverts, axis maxima are nice', () => {
    const a = plotArea(600, 80);
    assert.deepEqual(a, { x0: 44, x1: 590, y0: 18, y1: 72 });
    near(sampleToX(a, 50, 100), 44 + 273, 1e-12);
    near(xToSample(a, sampleToX(a, 37.25, 100), 100), 37.25, 1e-9);
    assert.equal(xToSample(a, -100, 100), 0);
    assert.ok(xToSample(a, 1e6, 100) < 100);
    assert.equal(niceMax(0.23), 0.5);
    assert.equal(niceMax(0.2), 0.2);
    assert.equal(niceMax(7), 10);
    assert.equal(niceMax(0), 1);
    assert.equal(valueToY(a, 0, 0, 1), 72);
    assert.equal(valueToY(a, 1, 0, 1), 18);
});

test('the sigma plot marks its low points in red at their samples', () => {
    const n = 100;
    const v = [...Array(n)].map((_, j) => 0.3 + 0.2 * Math.cos((4 * Math.PI * j) / n) + 0.01 * Math.sin((2 * Math.PI * j) / n));
    const lows = lowPoints(v, 2);
    const { ctx, log } = recorder();
    const area = drawSigmaPlot(ctx, 600, 80, v, lows, 10);
    const red = log.arcs.filter((a) => a.color === colors.motor);
    assert.equal(red.length, 2);
    for (const l of lows) assert.ok(red.some((r) => Math.abs(r.x - sampleToX(area, l.index, n)) < 1e-9));
    assert.ok(log.texts.some((t) => t.t.startsWith('σ ')));
});

test('grid spacing is a power of ten at least minPx apart', () => {
    const v = createView(100, 100, 1, 2); /* 2 px per unit: 24 px = 12 units -> 100 */
    assert.equal(gridSpacing(v, 24), 100);
    assert.equal(gridSpacing(createView(100, 100, 1, 30), 24), 1);
});

test('drawPath closes the cycle and skips degenerate paths', () => {
    const { ctx, log } = recorder();
    drawPath(ctx, createView(10, 10), [[0, 0]], {});
    assert.equal(log.strokes.length, 0);
    drawPath(ctx, createView(10, 10), [[0, 0], [1, 0], [1, 1]], { color: '#123456' });
    assert.equal(log.strokes[0].color, '#123456');
    assert.equal(log.strokes[0].path.length, 3);
});

test('the rest pose of lanternino draws all 9 joint motors red', () => {
    const m = parseAssembly(example('lanternino'));
    const { ctx, log } = recorder();
    drawScene(ctx, fit(createView(400, 300), motionBounds(m, null)), { model: m, pose: restPose(m), geometry: sceneGeometry(m, restPose(m)) });
    assert.equal(log.arcs.filter((a) => a.color === colors.motor).length, 9);
});
