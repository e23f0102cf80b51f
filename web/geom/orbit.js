/*
 * An orbit camera for the 3D preview: yaw about the world y axis, then pitch, then an
 * orthographic projection to the screen (x right, y down) with a scale and a centre.
 * Pure math, so it is tested without a browser.
 */

/* A camera: yaw and pitch in radians, scale in pixels per unit, screen centre. */
export function camera(yaw = 0.6, pitch = 0.35, scale = 1, cx = 0, cy = 0, target = [0, 0, 0]) {
    return { yaw, pitch, scale, cx, cy, target };
}

/* View coordinates [x, y, depth] of world point p (depth grows away from the viewer). */
export function view(cam, p) {
    const x = p[0] - cam.target[0], y = p[1] - cam.target[1], z = p[2] - cam.target[2];
    const cyw = Math.cos(cam.yaw), syw = Math.sin(cam.yaw);
    const x1 = cyw * x + syw * z, z1 = -syw * x + cyw * z;
    const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
    const y2 = cp * y - sp * z1, z2 = sp * y + cp * z1;
    return [x1, y2, -z2];
}

/* Screen position [sx, sy] and depth of world point p. */
export function project(cam, p) {
    const v = view(cam, p);
    return [cam.cx + cam.scale * v[0], cam.cy - cam.scale * v[1], v[2]];
}

/* Turn the camera by a drag of (dx, dy) pixels; pitch stays within +-89 degrees. */
export function orbit(cam, dx, dy) {
    const lim = Math.PI / 2 - 0.02;
    return { ...cam, yaw: cam.yaw + dx * 0.01, pitch: Math.max(-lim, Math.min(lim, cam.pitch + dy * 0.01)) };
}

/* A camera that fits `points` (world) into a w x h screen with a margin. */
export function fit(cam, points, w, h, margin = 40) {
    if (!points.length) return { ...cam, cx: w / 2, cy: h / 2 };
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const p of points)
        for (let k = 0; k < 3; k++) {
            lo[k] = Math.min(lo[k], p[k]);
            hi[k] = Math.max(hi[k], p[k]);
        }
    const target = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
    const r = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2 || 1;
    const scale = Math.max(1e-6, (Math.min(w, h) / 2 - margin) / r);
    return { ...cam, target, scale, cx: w / 2, cy: h / 2 };
}
