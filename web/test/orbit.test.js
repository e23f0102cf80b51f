import { test } from 'node:test';
import assert from 'node:assert/strict';
import { camera, view, project, orbit, fit } from '../geom/orbit.js';

const near = (a, b, tol = 1e-12) => assert.ok(Math.abs(a - b) <= tol, `${a} vs ${b}`);

test('a camera without yaw and pitch looks down -z: x right, y up', () => {
    const c = camera(0, 0, 2, 100, 50);
    const [sx, sy, d] = project(c, [3, 4, 5]);
    near(sx, 106);
    near(sy, 42);
    near(d, -5);
});

test('yaw by 90 degrees brings +z to the right', () => {
    const v = view(camera(Math.PI / 2, 0), [0, 0, 1]);
    near(v[0], 1);
    near(v[1], 0);
});

test('views preserve distances (a rotation)', () => {
    const c = camera(0.7, -0.4);
    const p = [1, -2, 3], q = [-4, 0.5, 2];
    const a = view(c, p), b = view(c, q);
    near(Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]),
         Math.hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]), 1e-12);
});

test('orbit clamps the pitch', () => {
    let c = camera(0, 0);
    c = orbit(c, 0, 10000);
    assert.ok(c.pitch < Math.PI / 2);
    c = orbit(c, 0, -20000);
    assert.ok(c.pitch > -Math.PI / 2);
});

test('fit puts every point on the screen', () => {
    const pts = [[0, 0, 0], [100, 50, -30], [-20, 80, 60]];
    const c = fit(camera(0.5, 0.3), pts, 800, 600);
    for (const p of pts) {
        const [sx, sy] = project(c, p);
        assert.ok(sx >= 0 && sx <= 800 && sy >= 0 && sy <= 600, `${sx}, ${sy}`);
    }
});
