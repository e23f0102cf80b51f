/*
 * Two-dimensional vectors as plain [x, y] arrays, and the rigid transform of FORMAT.md:
 * a component state [alpha, x, y] maps a local point q = [u, v] to the world point
 * R(alpha) q + (x, y). Every function is pure and returns a new array.
 */

export function add(a, b) {
    return [a[0] + b[0], a[1] + b[1]];
}

export function sub(a, b) {
    return [a[0] - b[0], a[1] - b[1]];
}

export function scale(a, s) {
    return [a[0] * s, a[1] * s];
}

export function dot(a, b) {
    return a[0] * b[0] + a[1] * b[1];
}

/* The z component of the cross product: positive when `b` is counter-clockwise of `a`. */
export function cross(a, b) {
    return a[0] * b[1] - a[1] * b[0];
}

export function length(a) {
    return Math.hypot(a[0], a[1]);
}

export function distance(a, b) {
    return Math.hypot(a[0] - b[0], a[1] - b[1]);
}

/* `a` scaled to unit length; the zero vector stays zero. */
export function normalize(a) {
    const n = Math.hypot(a[0], a[1]);
    return n > 0 ? [a[0] / n, a[1] / n] : [0, 0];
}

/* `a` turned by `angle` radians counter-clockwise. */
export function rotate(a, angle) {
    const c = Math.cos(angle);
    const s = Math.sin(angle);
    return [c * a[0] - s * a[1], s * a[0] + c * a[1]];
}

/* `a` turned a quarter counter-clockwise. */
export function perp(a) {
    return [-a[1], a[0]];
}

export function lerp(a, b, t) {
    return [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
}

/* The world position of local point `q` on a component in `state` = [alpha, x, y]. */
export function transform(state, q) {
    const c = Math.cos(state[0]);
    const s = Math.sin(state[0]);
    return [c * q[0] - s * q[1] + state[1], s * q[0] + c * q[1] + state[2]];
}

/* The local point of world point `p` on a component in `state`: the inverse of transform. */
export function untransform(state, p) {
    const dx = p[0] - state[1];
    const dy = p[1] - state[2];
    const c = Math.cos(state[0]);
    const s = Math.sin(state[0]);
    return [c * dx + s * dy, -s * dx + c * dy];
}

/* The angle `b - a` wrapped into (-pi, pi]. */
export function angleDelta(a, b) {
    let d = (b - a) % (2 * Math.PI);
    if (d > Math.PI) d -= 2 * Math.PI;
    if (d <= -Math.PI) d += 2 * Math.PI;
    return d;
}

/* Bounds {minX, minY, maxX, maxY} of a list of points; null for an empty list. */
export function bounds(points) {
    if (!points.length) return null;
    let minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
    for (const p of points) {
        if (!Number.isFinite(p[0]) || !Number.isFinite(p[1])) continue;
        if (p[0] < minX) minX = p[0];
        if (p[0] > maxX) maxX = p[0];
        if (p[1] < minY) minY = p[1];
        if (p[1] > maxY) maxY = p[1];
    }
    return minX <= maxX ? { minX, minY, maxX, maxY } : null;
}

/* The smallest bounds holding both `a` and `b` (either may be null). */
export function unionBounds(a, b) {
    if (!a) return b;
    if (!b) return a;
    return {
        minX: Math.min(a.minX, b.minX),
        minY: Math.min(a.minY, b.minY),
        maxX: Math.max(a.maxX, b.maxX),
        maxY: Math.max(a.maxY, b.maxY),
    };
}
