/*
 * The linkage-motion document (states, markers and sigma_min per sample over one cycle)
 * as the editor plays it: unwrapping the service's answer, the pose at any fractional
 * sample time (periodic, interpolated between samples so animation is smooth at any
 * speed), marker paths, the target paths a design must reproduce, the bounds a fit
 * needs, and the low points of the sigma_min curve.
 */
import { angleDelta, bounds, unionBounds } from '../geom/vec.js';
import { componentShape } from './assembly.js';
import { transform } from '../geom/vec.js';

/*
 * The motion document inside an API answer: {"motion": {...}} or the document itself.
 * Returns null when `x` holds no linkage-motion.
 */
export function unwrapMotion(x) {
    if (!x || typeof x !== 'object') return null;
    const m = x.format === 'linkage-motion' ? x : x.motion;
    if (!m || typeof m !== 'object' || !m.states || typeof m.states !== 'object')
        return null;
    const samples = Number.isInteger(m.samples) ? m.samples
        : Math.max(0, ...Object.values(m.states).map((s) => s.length));
    return { ...m, samples };
}

/* `t` wrapped into [0, n). */
export function wrapTime(t, n) {
    const r = t % n;
    return r < 0 ? r + n : r;
}

/*
 * The state of component `id` at fractional sample time `t` (periodic in the motion's
 * sample count): linear between samples, the angle along its shorter way round, so a
 * crank that turns a full cycle keeps turning forward from the last sample to the first.
 * Null when the motion has no states for `id`.
 */
export function stateAt(motion, id, t) {
    const s = motion && motion.states[id];
    if (!s || !s.length) return null;
    const n = s.length;
    const u = wrapTime(t, n);
    const j = Math.floor(u);
    const f = u - j;
    const a = s[j];
    if (f === 0) return [a[0], a[1], a[2]];
    const b = s[(j + 1) % n];
    return [a[0] + angleDelta(a[0], b[0]) * f, a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f];
}

/* The pose (Map id -> state) of every component of `model` at time `t`. */
export function poseAt(model, motion, t) {
    const pose = new Map();
    for (const c of model.components) {
        const s = motion ? stateAt(motion, c.id, t) : null;
        pose.set(c.id, s || c.state);
    }
    return pose;
}

/* Marker `id`'s path in `motion` ([[x, y], ...]), or null. */
export function markerPath(motion, id) {
    const p = motion && motion.markers && motion.markers[id];
    return Array.isArray(p) && p.length ? p : null;
}

/* The world point of marker `id` at fractional time `t` along its path, or null. */
export function markerAt(motion, id, t) {
    const p = markerPath(motion, id);
    if (!p) return null;
    const n = p.length;
    const u = wrapTime(t, n);
    const j = Math.floor(u);
    const f = u - j;
    const a = p[j], b = p[(j + 1) % n];
    return [a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f];
}

/*
 * The target paths of the design: the document's target markers (FORMAT.md "target"),
 * else, for a document without one, its own motion's markers. {id: [[x, y], ...]}.
 */
export function targetPaths(model, motion) {
    const t = model.target && model.target.markers;
    if (t && typeof t === 'object') return t;
    return (motion && motion.markers) || {};
}

/*
 * World bounds of everything a motion shows: every component shape at every sample (or
 * at rest without a motion), marker paths and target paths.
 */
export function motionBounds(model, motion, extraPaths = []) {
    const pts = [];
    const n = motion ? motion.samples : 1;
    const step = Math.max(1, Math.floor(n / 50));
    for (const c of model.components) {
        const shape = componentShape(model, c);
        for (let j = 0; j < n; j += step) {
            const s = (motion && stateAt(motion, c.id, j)) || c.state;
            for (const q of shape.points) pts.push(transform(s, q));
        }
    }
    let b = bounds(pts);
    const paths = [...Object.values((motion && motion.markers) || {}),
        ...Object.values(targetPaths(model, motion)), ...extraPaths];
    for (const p of paths) if (Array.isArray(p)) b = unionBounds(b, bounds(p));
    return b;
}

/*
 * The low points of a periodic curve `values` (sigma_min per sample): the local minima,
 * lowest first, at most `count`, keeping only those below `fraction` of the curve's
 * mean (the global minimum is always kept). Plateaus count once, at their first sample.
 * Returns [{index, value}].
 */
export function lowPoints(values, count = 3, fraction = 1) {
    const v = (values || []).map((x) => (Number.isFinite(x) ? x : Infinity));
    const n = v.length;
    if (!n) return [];
    const finite = v.filter(Number.isFinite);
    if (!finite.length) return [];
    const mean = finite.reduce((a, b) => a + b, 0) / finite.length;
    const mins = [];
    for (let i = 0; i < n; i++) {
        if (!Number.isFinite(v[i])) continue;
        let l = (i - 1 + n) % n;
        while (l !== i && v[l] === v[i]) l = (l - 1 + n) % n;
        if (l === i) return [{ index: 0, value: v[0] }]; /* constant curve */
        if (l !== (i - 1 + n) % n) continue; /* inside a plateau: counted at its start */
        let r = (i + 1) % n;
        while (v[r] === v[i]) r = (r + 1) % n;
        if (v[l] > v[i] && v[r] > v[i]) mins.push({ index: i, value: v[i] });
    }
    mins.sort((a, b) => a.value - b.value || a.index - b.index);
    return mins.filter((m, k) => k === 0 || m.value < fraction * mean).slice(0, count);
}

/* The smallest finite value of `values` and its index, or null. */
export function minimum(values) {
    let best = null;
    (values || []).forEach((x, i) => {
        if (Number.isFinite(x) && (!best || x < best.value)) best = { index: i, value: x };
    });
    return best;
}
