/* Shared helpers of the unit tests: tolerance asserts that print both sides, fixtures. */
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const here = path.dirname(fileURLToPath(import.meta.url));
export const webDir = path.resolve(here, '..');

export function near(actual, expected, tol, what = 'value') {
    assert.ok(Number.isFinite(actual) && Math.abs(actual - expected) <= tol,
        `${what}: got ${actual}, expected ${expected} (tol ${tol})`);
}

export function nearPoint(actual, expected, tol, what = 'point') {
    near(actual[0], expected[0], tol, `${what}.x`);
    near(actual[1], expected[1], tol, `${what}.y`);
}

export function readJson(rel) {
    return JSON.parse(fs.readFileSync(path.resolve(here, rel), 'utf8'));
}

export function example(name) {
    return readJson(`../examples/${name}.json`);
}
