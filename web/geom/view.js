/*
 * The world <-> screen transform of a canvas: world coordinates (FORMAT.md units, y up)
 * map to CSS pixels (y down) by screen = (ox + scale * x, oy - scale * y). A view is a
 * plain frozen object {scale, ox, oy, width, height, dpr}; every operation returns a new
 * one, so the editor can keep the old view for undoable camera moves and tests can check
 * values. `dpr` is the device pixel ratio: the canvas backing store is width * dpr by
 * height * dpr pixels and drawing uses the pixelTransform, so lines stay sharp on
 * high-DPI screens while all the geometry here is in CSS pixels.
 */

export const MIN_SCALE = 1e-4;
export const MAX_SCALE = 1e4;

function make(scale, ox, oy, width, height, dpr) {
    return Object.freeze({ scale, ox, oy, width, height, dpr });
}

function clampScale(s) {
    return Math.min(MAX_SCALE, Math.max(MIN_SCALE, s));
}

/* A view of a `width` x `height` CSS-pixel canvas with the world origin at its centre. */
export function createView(width, height, dpr = 1, scale = 1) {
    return make(clampScale(scale), width / 2, height / 2, width, height, dpr > 0 ? dpr : 1);
}

/* World point `p` in CSS pixels. */
export function toScreen(v, p) {
    return [v.ox + v.scale * p[0], v.oy - v.scale * p[1]];
}

/* CSS-pixel point `q` in world coordinates. */
export function toWorld(v, q) {
    return [(q[0] - v.ox) / v.scale, (v.oy - q[1]) / v.scale];
}

/* A world length in CSS pixels, and back. */
export function toScreenLength(v, d) {
    return d * v.scale;
}

export function toWorldLength(v, d) {
    return d / v.scale;
}

/* The view moved by (`dx`, `dy`) CSS pixels, as when the canvas is dragged. */
export function pan(v, dx, dy) {
    return make(v.scale, v.ox + dx, v.oy + dy, v.width, v.height, v.dpr);
}

/*
 * The view zoomed by `factor` about CSS-pixel point `at`: the world point under `at`
 * stays under it. The scale is clamped to [MIN_SCALE, MAX_SCALE]; the effective factor
 * is used for the origin so the fixed point holds even when clamped.
 */
export function zoomAt(v, factor, at) {
    const s = clampScale(v.scale * factor);
    const f = s / v.scale;
    return make(s, at[0] - (at[0] - v.ox) * f, at[1] - (at[1] - v.oy) * f, v.width,
        v.height, v.dpr);
}

/* The zoom factor of one wheel event: a notch (100 px of deltaY) is a factor 1.2. */
export function wheelFactor(deltaY, deltaMode = 0) {
    const px = deltaMode === 1 ? deltaY * 16 : deltaMode === 2 ? deltaY * 400 : deltaY;
    return Math.pow(1.2, -px / 100);
}

/*
 * The view after a two-finger pinch moved touch points `a0`, `b0` to `a1`, `b1` (CSS
 * pixels): zoomed by the change of their distance about their old midpoint, then moved
 * with the midpoint.
 */
export function pinch(v, a0, b0, a1, b1) {
    const d0 = Math.hypot(b0[0] - a0[0], b0[1] - a0[1]);
    const d1 = Math.hypot(b1[0] - a1[0], b1[1] - a1[1]);
    const m0 = [(a0[0] + b0[0]) / 2, (a0[1] + b0[1]) / 2];
    const m1 = [(a1[0] + b1[0]) / 2, (a1[1] + b1[1]) / 2];
    const z = d0 > 0 && d1 > 0 ? zoomAt(v, d1 / d0, m0) : v;
    return pan(z, m1[0] - m0[0], m1[1] - m0[1]);
}

/*
 * The view that shows world bounds `b` ({minX, minY, maxX, maxY}) centred, as large as
 * fits with `margin` CSS pixels on every side. Degenerate bounds (a point, a line) are
 * treated as at least `minSize` world units wide and high.
 */
export function fit(v, b, margin = 24, minSize = 1) {
    if (!b) return v;
    const bw = Math.max(b.maxX - b.minX, minSize);
    const bh = Math.max(b.maxY - b.minY, minSize);
    const aw = Math.max(v.width - 2 * margin, 1);
    const ah = Math.max(v.height - 2 * margin, 1);
    const s = clampScale(Math.min(aw / bw, ah / bh));
    const cx = (b.minX + b.maxX) / 2;
    const cy = (b.minY + b.maxY) / 2;
    return make(s, v.width / 2 - s * cx, v.height / 2 + s * cy, v.width, v.height, v.dpr);
}

/*
 * The view for a canvas resized to `width` x `height` CSS pixels at `dpr`: the world point
 * at the old centre moves to the new centre and the scale is kept.
 */
export function resize(v, width, height, dpr = v.dpr) {
    const c = toWorld(v, [v.width / 2, v.height / 2]);
    return make(v.scale, width / 2 - v.scale * c[0], height / 2 + v.scale * c[1], width,
        height, dpr > 0 ? dpr : 1);
}

/* The backing-store size of the canvas in device pixels. */
export function backingSize(v) {
    return { width: Math.max(1, Math.round(v.width * v.dpr)),
        height: Math.max(1, Math.round(v.height * v.dpr)) };
}

/* The arguments of ctx.setTransform() that make one unit one CSS pixel. */
export function pixelTransform(v) {
    return [v.dpr, 0, 0, v.dpr, 0, 0];
}

/* The world bounds the view shows. */
export function visibleBounds(v) {
    const a = toWorld(v, [0, v.height]);
    const b = toWorld(v, [v.width, 0]);
    return { minX: a[0], minY: a[1], maxX: b[0], maxY: b[1] };
}
