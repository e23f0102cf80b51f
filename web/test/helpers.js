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

/* A fake 2D context for the drawing tests: `log` records fills (and the arcs in them, with
 * the fill colour in force), strokes with their colour, width and path, and texts. */
export function recorder() {
    const log = { arcs: [], fills: [], strokes: [], lines: [], texts: [] };
    let state = { fillStyle: '#000', strokeStyle: '#000', lineWidth: 1, globalAlpha: 1 };
    const stack = [];
    let path = [];
    const ctx = {
        get fillStyle() { return state.fillStyle; }, set fillStyle(v) { state.fillStyle = v; },
        get strokeStyle() { return state.strokeStyle; }, set strokeStyle(v) { state.strokeStyle = v; },
        get lineWidth() { return state.lineWidth; }, set lineWidth(v) { state.lineWidth = v; },
        get globalAlpha() { return state.globalAlpha; }, set globalAlpha(v) { state.globalAlpha = v; },
        lineCap: 'butt', lineJoin: 'miter', font: '', textAlign: 'left', textBaseline: 'alphabetic',
        save() { stack.push({ ...state }); }, restore() { state = stack.pop(); },
        beginPath() { path = []; }, closePath() {},
        moveTo(x, y) { path.push(['M', x, y]); }, lineTo(x, y) { path.push(['L', x, y]); },
        arc(x, y, r) { path.push(['A', x, y, r]); },
        fill() { log.fills.push({ color: state.fillStyle, path: [...path] }); for (const p of path) if (p[0] === 'A') log.arcs.push({ x: p[1], y: p[2], r: p[3], color: state.fillStyle }); },
        stroke() { log.strokes.push({ color: state.strokeStyle, width: state.lineWidth, path: [...path] }); },
        fillRect() {}, setLineDash() {}, fillText(t, x, y) { log.texts.push({ t, x, y }); },
        setTransform() {}, clearRect() {},
    };
    return { ctx, log };
}
