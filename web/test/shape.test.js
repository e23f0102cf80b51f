/*
 * Shaped links and depth layers in the front end: the curve math (geom/shape.js), the
 * model's reading of "shape" and "layer" fields (model/assembly.js), drawing by layer
 * colour and in layer order (draw/links.js), hit-testing curves, and the curve the page
 * draws against the fabricated part of the service (build/linkage export --format json:
 * the capsules of a shaped part follow its curve), which fails without build/linkage.
 */
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { spanBezier, bezierPoint, curvePolyline, nearestOnPolyline } from '../geom/shape.js';
import { parseAssembly, restPose, sceneGeometry, componentShape, modelLayers, shapedCount }
    from '../model/assembly.js';
import { distToShape, hitTest } from '../geom/hit.js';
import { drawComponents } from '../draw/links.js';
import { layerStyle, roleStyle } from '../draw/style.js';
import { near, nearPoint, readJson, recorder, here, webDir } from './helpers.js';

const root = path.resolve(webDir, '..');
const linkage = path.resolve(root, process.env.BUILD || 'build', 'linkage');

test('a span is a cubic through its two points with tangents tension x chord', () => {
    const pts = [[0, 0], [10, 0]];
    const theta = [0.5, -0.3];
    for (const tau of [0, 0.5, 1, 2]) {
        const c = spanBezier(pts, theta, tau, 0);
        nearPoint(bezierPoint(c, 0), pts[0], 1e-12);
        nearPoint(bezierPoint(c, 1), pts[1], 1e-12);
        /* B'(0) = 3 (c1 - c0) = tau * L * u(theta0). */
        near(3 * (c[1][0] - c[0][0]), tau * 10 * Math.cos(0.5), 1e-12);
        near(3 * (c[1][1] - c[0][1]), tau * 10 * Math.sin(0.5), 1e-12);
        near(3 * (c[3][0] - c[2][0]), tau * 10 * Math.cos(-0.3), 1e-12);
    }
    /* Straight tangents make the chord itself. */
    const poly = curvePolyline([[0, 0], [4, 3], [8, 6]], [Math.atan2(3, 4), Math.atan2(3, 4), Math.atan2(3, 4)], 1.5, 8);
    assert.equal(poly.length, 17);
    for (const p of poly) near(p[0] * 3 - p[1] * 4, 0, 1e-9, 'on the line');
    nearPoint(poly[8], [4, 3], 0);
    const n = nearestOnPolyline(poly, [0, 5]);
    near(n.distance, 4, 1e-9);
});

test('the model reads shapes and layers; a shape that does not fit is ignored', () => {
    const doc = readJson('fixtures/satyr-shaped.json');
    const m = parseAssembly(doc);
    assert.equal(shapedCount(m), 7);
    assert.deepEqual(modelLayers(m), [0, 1, 2, 3]);
    assert.equal(m.compById.get('body').shape, null);
    const foot = m.compById.get('foot');
    const s = componentShape(m, foot);
    assert.equal(s.kind, 'curve');
    /* The foot's toe (its segment end) is off the curve: a spur joins it. */
    assert.equal(s.spurs.length, 1);
    nearPoint(s.spurs[0][1], foot.segment[1], 0);
    /* The curve starts and ends at the link's pins and passes through every one. */
    for (const c of m.components.filter((x) => x.shape)) {
        const pts = c.shape.points;
        const sh = componentShape(m, c);
        nearPoint(sh.points[0], pts[0], 0);
        nearPoint(sh.points[sh.points.length - 1], pts[pts.length - 1], 0);
        for (const p of pts) assert.ok(sh.points.some((q) => q[0] === p[0] && q[1] === p[1]), `${c.id} passes its pins`);
    }
    /* World geometry: the curve moves with its component; layers come along. */
    const g = sceneGeometry(m, restPose(m));
    const link = g.components.find((c) => c.id === 'link');
    assert.equal(link.kind, 'curve');
    assert.equal(link.layer, 1);
    /* Bad shapes fall back to the straight drawing. */
    const bad = JSON.parse(JSON.stringify(doc));
    bad.components.find((c) => c.id === 'thigh').shape.pins[0] = 'nope';
    bad.components.find((c) => c.id === 'shin').shape.tangents.pop();
    bad.components.find((c) => c.id === 'foot').shape.tension = -1;
    bad.components.find((c) => c.id === 'crank').layer = 'x';
    const mb = parseAssembly(bad);
    assert.equal(shapedCount(mb), 4);
    assert.equal(componentShape(mb, mb.compById.get('thigh')).kind, 'segment');
    assert.equal(mb.compById.get('crank').layer, null);
    /* A file without the fields: no curves, no layers. */
    const plain = parseAssembly(readJson('../examples/satyr-leg.json'));
    assert.equal(shapedCount(plain), 0);
    assert.deepEqual(modelLayers(plain), []);
});

test('hit-testing finds a curve where it bulges, not along its chord', () => {
    const m = parseAssembly(readJson('fixtures/satyr-shaped.json'));
    const g = sceneGeometry(m, restPose(m));
    const link = g.components.find((c) => c.id === 'link');
    const mid = link.points[Math.floor(link.points.length / 2)];
    near(distToShape(mid, link), 0, 1e-9);
    const hit = hitTest(g, mid, 1, ['component']);
    assert.equal(hit && hit.id, 'link');
    /* The straight chord between the end pins is far from the curve somewhere. */
    const a = link.points[0], b = link.points[link.points.length - 1];
    let far = 0;
    for (let k = 1; k < 10; k++) {
        const p = [a[0] + (b[0] - a[0]) * k / 10, a[1] + (b[1] - a[1]) * k / 10];
        far = Math.max(far, distToShape(p, link));
    }
    assert.ok(far > 20, `the curve leaves the chord (${far.toFixed(1)})`);
});

test('with layers on, parts are drawn back to front in their layer colours', () => {
    const m = parseAssembly(readJson('fixtures/satyr-shaped.json'));
    const g = sceneGeometry(m, restPose(m));
    const view = { scale: 1, ox: 0, oy: 0, width: 800, height: 600, dpr: 1 };
    const { ctx, log: { strokes } } = recorder();
    drawComponents(ctx, view, g.components, { layers: true });
    const bars = strokes.filter((s) => s.path.length > 2);
    const order = [];
    for (const s of bars) {
        const L = [0, 1, 2, 3].find((k) => s.color === layerStyle(k).stroke);
        if (L !== undefined && order[order.length - 1] !== L) order.push(L);
    }
    assert.deepEqual(order, [0, 1, 2, 3], 'parts by layer, back first');
    /* Without layers, role colours. */
    const r = recorder();
    drawComponents(r.ctx, view, g.components, {});
    assert.ok(r.log.strokes.some((s) => s.color === roleStyle('link').stroke));
    assert.ok(!r.log.strokes.some((s) => s.color === layerStyle(3).stroke && layerStyle(3).stroke !== roleStyle('link').stroke &&
        layerStyle(3).stroke !== roleStyle('bone').stroke));
    /* A curve is stroked along its polyline, with a move to each spur. */
    const foot = g.components.find((c) => c.id === 'foot');
    const fs0 = r.log.strokes.find((s) => s.path.length === foot.points.length + 2);
    assert.ok(fs0, 'the foot: its curve and one spur');
    assert.equal(fs0.path.filter((x) => x[0] === 'M').length, 2);
});

test('the page draws the curve the service cuts', () => {
    assert.ok(fs.existsSync(linkage), `${linkage} is missing (build it with make)`);
    const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'lk-shape-'));
    try {
        const out = path.join(tmp, 'parts.json');
        execFileSync(linkage, ['export', path.join(here, 'fixtures/satyr-shaped.json'), '--format', 'json', '-o', out],
            { stdio: ['ignore', 'ignore', 'inherit'] });
        const parts = JSON.parse(fs.readFileSync(out, 'utf8'));
        const m = parseAssembly(readJson('fixtures/satyr-shaped.json'));
        let checked = 0;
        for (const c of m.components.filter((x) => x.shape)) {
            const part = parts.parts.find((p) => p.id === c.id);
            const bars = part.capsules.filter((k) => k.a[0] !== k.b[0] || k.a[1] !== k.b[1]);
            const axis = bars.flatMap((k) => [k.a, k.b]);
            for (const p of componentShape(m, c).points) {
                /* Every point the page draws lies on the part's capsule chain (within W/50). */
                let d = Infinity;
                for (const k of bars) d = Math.min(d, nearestOnPolyline([k.a, k.b], p).distance);
                assert.ok(d < parts.bar_width / 50, `${c.id}: drawn point ${p} is ${d} from the part`);
                checked++;
            }
            assert.ok(axis.length > 4, `${c.id} is cut as a chain of bars`);
        }
        assert.ok(checked > 100);
    } finally {
        fs.rmSync(tmp, { recursive: true, force: true });
    }
});
