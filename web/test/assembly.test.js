import { test } from 'node:test';
import assert from 'node:assert/strict';
import * as A from '../model/assembly.js';
import { example, near, nearPoint } from './helpers.js';

test('parse satyr-leg: index, motors on pins, joint motors, driver', () => {
    const m = A.parseAssembly(example('satyr-leg'));
    assert.equal(m.name, 'satyr-leg');
    assert.equal(m.units, 'mm');
    assert.equal(m.samples, 100);
    assert.deepEqual(m.components.map((c) => c.id), ['body', 'thigh', 'shin', 'foot', 'crank']);
    assert.equal(m.compById.get('body').fixed, true);
    assert.equal(m.compById.get('thigh').fixed, false);
    assert.deepEqual(A.jointMotorIds(m), ['thigh-joint', 'shin-joint', 'foot-joint']);
    assert.equal(m.driver, 'driver');
    assert.equal(m.motorById.get('driver').kind, 'driver');
    assert.equal(A.motorOnPin(m, 'crank-axle').id, 'driver');
    assert.equal(A.motorOnPin(m, 'knee'), null);
    assert.equal(A.driverInfo(m).crank, 'crank');
    assert.equal(A.driverInfo(m).base, 'body');
    assert.equal(m.markers[0].component, 'foot');
});

test('world positions of pins at rest agree on both sides', () => {
    const m = A.parseAssembly(example('satyr-leg'));
    const pose = A.restPose(m);
    for (const p of m.pins) {
        const w = A.pinWorld(m, pose, p);
        nearPoint(w.a, w.b, 1e-9, p.id);
    }
    /* The thigh hangs from the origin at -100 degrees: the knee is 100 mm along it. */
    const knee = A.pinWorld(m, pose, m.pinById.get('shin-joint')).a;
    nearPoint(knee, [100 * Math.cos(-1.7453292519943295), 100 * Math.sin(-1.7453292519943295)], 1e-9);
});

test('component shapes: segment, outline, pin polyline, point', () => {
    const doc = {
        format: 'linkage-assembly', version: 1, samples: 8,
        components: [
            { id: 'g', state: [0, 0, 0], fixed: true, outline: [[0, 0], [1, 0], [0, 1]] },
            { id: 's', state: [Math.PI / 2, 1, 2], segment: [[0, 0], [3, 0]] },
            { id: 'l', state: [0, 5, 5] },
            { id: 'lonely', state: [0, 9, 9] },
        ],
        pins: [
            { id: 'p1', a: 's', qa: [3, 0], b: 'l', qb: [0, 0] },
            { id: 'p2', a: 'l', qa: [4, 0], b: 'g', qb: [0, 0] },
        ],
        motors: [],
    };
    const m = A.parseAssembly(doc);
    assert.equal(A.componentShape(m, m.compById.get('g')).kind, 'outline');
    const s = A.componentWorld(m, m.compById.get('s'), m.compById.get('s').state);
    assert.equal(s.kind, 'segment');
    nearPoint(s.points[1], [1, 5], 1e-12);
    assert.deepEqual(A.componentShape(m, m.compById.get('l')), { kind: 'polyline', points: [[0, 0], [4, 0]] });
    assert.deepEqual(A.componentShape(m, m.compById.get('lonely')), { kind: 'point', points: [[0, 0]] });
});

test('scene geometry puts motors on their pins and markers on their components', () => {
    const m = A.parseAssembly(example('lanternino'));
    const g = A.sceneGeometry(m, A.restPose(m));
    assert.equal(g.components.length, 11);
    assert.equal(g.motors.length, 10);
    assert.equal(g.markers.length, 5);
    for (const mo of g.motors) {
        const pin = g.pins.find((p) => p.id === mo.pin);
        assert.deepEqual(mo.at, pin.at);
    }
    const tip = m.markerById.get('head-tip');
    const st = m.compById.get(tip.component).state;
    const x = Math.cos(st[0]) * tip.q[0] - Math.sin(st[0]) * tip.q[1] + st[1];
    near(g.markers.find((k) => k.id === 'head-tip').at[0], x, 1e-12);
});

test('every bundled example parses', () => {
    for (const n of ['arm-wave', 'dragon-neck', 'dragon-tail', 'dragon-wing', 'lanternino', 'satyr-leg'])
        assert.ok(A.parseAssembly(example(n)).components.length > 2, n);
});

test('bad documents are refused with the field named', () => {
    const good = example('arm-wave');
    const cases = [
        [null, '$'],
        [{ ...good, format: 'linkage-motion' }, 'format'],
        [{ ...good, version: 2 }, 'version'],
        [{ ...good, samples: 4 }, 'samples'],
        [{ ...good, components: [] }, 'components'],
        [{ ...good, pins: [{ ...good.pins[0], a: 'nowhere' }] }, 'pins[0].a'],
        [{ ...good, components: [good.components[0], good.components[0]] }, 'components[1].id'],
        [{ ...good, motors: [{ ...good.motors[0], pin: 'x' }] }, 'motors[0].pin'],
        [{ ...good, motors: [{ ...good.motors[0], angles: [1, 2] }] }, 'motors[0].angles'],
        [{ ...good, driver: 'nope' }, 'driver'],
        [{ ...good, markers: [{ id: 'm', component: 'foo', q: [0, 0] }] }, 'markers[0].component'],
        [{ ...good, components: [{ ...good.components[0], state: [0, 0] }, ...good.components.slice(1)] }, 'components[0].state'],
    ];
    for (const [doc, path] of cases) {
        assert.throws(() => A.parseAssembly(doc), (e) => e instanceof A.AssemblyError && e.path === path,
            `expected an error at ${path}`);
    }
});

test('the model keeps the document untouched (unknown fields survive)', () => {
    const doc = { ...example('arm-wave'), x_custom: { keep: true } };
    const m = A.parseAssembly(doc);
    assert.equal(m.doc, doc);
    assert.deepEqual(m.doc.x_custom, { keep: true });
});
